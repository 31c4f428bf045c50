"""``adaptcomp export ... --fixed int32|q<m>.<f>``: the exported controller in integer-only C (issue 27, item 8).

The controller is the one :func:`adaptcomp.deploy.export.export_c` prints: the same functions (measure, project,
control, actuate, the law's rate, its Euler step, remember; reset's start and initial state), from the same
assignments, with the parameters as constants.  :mod:`adaptcomp.deploy.cfixed` prints them in fixed point.  The
formats come from the scenario's sampled-data run of the law at this Ts: the run is replayed through
:class:`adaptcomp.Controller` (which gives the run's u bit for bit), and every node of every function is
evaluated on the samples (:class:`~adaptcomp.deploy.cfixed.Evaluator`).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from ..errors import ContractError, InputError, NotApplicable
from ..expr import TIME
from ..kernel.printing import assignments
from ..kernel.sampled_code import controller_items
from .cfixed import Evaluator, FixedFormat, Printer, frac_for, helpers, is_bool, parse_format, to_ir
from .cprint import _prune

__all__ = ["export_fixed", "FixedExport", "fixed_structs", "replay"]


@dataclass
class _Fn:
    """One function of the fixed-point controller: its assignments (target, sympy) and how its symbols are bound."""

    name: str
    items: list[tuple[str, sp.Expr]]
    inputs: dict[str, str]  # symbol -> a slot name (its C text and format are the slot's)
    outputs: dict[str, str]  # target -> a slot name
    env: dict[str, np.ndarray] = field(default_factory=dict)  # the run's values of the inputs (per sample)
    values: dict[str, np.ndarray] = field(default_factory=dict)  # the run's values of every target


@dataclass
class FixedExport:
    """The files and what they hold (a :class:`~adaptcomp.deploy.cfiles.CExport` for a fixed-point controller)."""

    prefix: str
    fmt: FixedFormat
    n: int
    r: int
    n_z: int
    n_law: int
    ts: float
    slots: dict[str, tuple[str, int, float]]  # slot -> (C text, fraction length, largest magnitude in the run)
    memories: list[str]
    files: dict[str, str] = field(default_factory=dict)
    run: dict = field(default_factory=dict)  # the double run the formats come from: u, theta_hat (per sample)
    precision: str = "fixed"

    def write(self, out):
        from .._io import write_set

        return write_set(out, self.files)


def export_fixed(scenario, law: str | None = None, *, ts: float | None = None, fixed: str = "int32",
                 prefix: str = "fc_", every: int | None = None) -> FixedExport:  # fmt: skip
    """The fixed-point C of one law of a scenario, with ``example_main.c`` closing the loop around its plant.

    ``fixed``: ``"int32"`` (each signal's fraction length from its range in the run) or ``"q<m>.<f>"`` (every
    signal that format; refused, naming the signal, where the run overflows it).  The reference is an input
    (x1d and its n derivatives in the header's formats); the scenario's reference must be a formula (for the
    run that gives the ranges and for the example).
    """
    from ..parts.reference import Reference
    from ..settings import steps_of
    from .controller import Controller, controller_loop, pick_law, scenario_settings
    from .export import check_prefix

    fmt = parse_format(fixed)
    check_prefix(prefix)
    spec = pick_law(scenario, law)
    if not isinstance(scenario.reference, Reference):
        raise NotApplicable(f"{scenario.file}: the reference is a reference model; the fixed-point controller takes "
                            "its reference as an input, and its formats come from a run with a reference formula: "
                            "give the scenario x1d = '...'", field="reference")  # fmt: skip
    settings = scenario_settings(scenario, ts)
    ts = settings["ts"]
    sim = scenario.simulation
    try:
        samples = steps_of(sim.t_end, ts, sim.t0)
    except InputError:
        m = (sim.t_end - sim.t0) / ts
        raise InputError(f"Ts = {ts!r} does not divide the scenario's span t_end - t0 = {sim.t_end - sim.t0!r} s "
                         f"({m:.6g} samples)", field="ts") from None  # fmt: skip
    res, Yin, R = sampled_run(scenario, spec, settings, "its ranges cannot scale a controller")
    n = scenario.plant.n

    (loop, values), _ = controller_loop(scenario.control, spec.law, None, **settings)
    ctl = Controller(scenario.control, spec.law, None, **settings)
    law_slots, mem_slots = loop.indices("law"), loop.indices("memory")
    N = res.time.size
    Yb = np.empty((N, loop.n_y))
    Ym = np.empty((N, n))
    U = np.empty(N)
    TH = np.empty((N, loop.r))
    ctl.reset(Yin[0], res.time[0], ref=R[0])
    Yr = ctl._y.copy()
    for k in range(N):
        Yb[k] = ctl._y
        U[k] = ctl.step(res.time[k], Yin[k], ref=R[k])
        Ym[k] = ctl._ym
        TH[k] = ctl.theta_hat
    if not np.allclose(U, res.u, rtol=0, atol=1e-9 * max(1.0, float(np.abs(res.u).max()))):
        raise ContractError("the controller's replay of the run is not the run: the formats would be wrong")

    p_vec = loop.pack(values)
    prog = loop.sampled.program
    adapt = loop.blocks[[b.name for b in loop.blocks].index("adapt")].symbols[0]
    numbers = {sym: sp.Float(float(p_vec[i])) for i, sym in enumerate(s for b in loop.blocks for s in b.symbols)
               if sym != adapt}  # fmt: skip
    numbers[prog.ts] = sp.Float(ts)
    fns = _functions(loop, prog, numbers, adapt)
    # the run's values of every function's inputs
    plant = loop.symbols_of("plant")
    zsyms = loop.symbols_of("law")
    refs = [sym for sym, _ in loop.ref_assignments]
    mems = prog.memories
    ev = Evaluator()
    slot_peak: dict[str, float] = {}

    def seen(slot, v):
        slot_peak[slot] = max(slot_peak.get(slot, 0.0), float(np.abs(np.asarray(v, dtype=float)).max()))

    for i in range(n):
        seen(f"y{i}", Yin[:, i])
    for k in range(n + 1):
        seen(f"ref{k}", R[:, k])

    def evaluate(fn: _Fn, env: dict[str, np.ndarray]):
        fn.env = env
        vals = dict(env)
        memo: dict = {}
        for target, expr in fn.items:
            node = _rename(to_ir(expr, f"{target} of {fn.name}"), fn.name)
            named = {f"{fn.name}__{k}": x for k, x in vals.items()}
            v = np.broadcast_to(ev.run(node, named, f"{target} ({fn.name})", memo), next(iter(env.values())).shape)
            vals[target] = v
            fn.values[target] = v
            if target in fn.outputs and fn.name != "measure0":  # the reset's discarded measurement: not a range
                seen(fn.outputs[target], v)
        return vals

    Z = Yb[:, law_slots]
    for j in range(loop.n_z):
        seen(f"z{j}", Z[:, j])
    for j in range(len(mems)):
        seen(f"m{j}", Yb[:, mem_slots[j]])
    ones = np.ones(N)
    # reset: measure with zero memories, start, the law's initial state, its projection
    env0 = {x.name: Yin[:1, i] for i, x in enumerate(prog.x)} | {m.symbol.name: np.zeros(1) for m in mems}
    v0 = evaluate(fns["measure0"], env0)
    start_env = {y.name: v0[y.name] for y in prog.y} | {m.symbol.name: np.zeros(1) for m in mems}
    vs = evaluate(fns["start"], start_env)
    ym0 = [vs.get(y.name, v0[y.name]) for y in prog.y]
    vi = evaluate(fns["init"], {x.name: ym0[i] for i, x in enumerate(plant)}
                  | {s.name: R[:1, k] for k, s in enumerate(refs)})  # fmt: skip
    z0 = np.column_stack([vi[f"y0[{n + j}]"] for j in range(loop.n_z)])
    if "project0" in fns:
        vp = evaluate(fns["project0"], {x.name: ym0[i] for i, x in enumerate(plant)}
                      | {zs.name: z0[:, j] for j, zs in enumerate(zsyms)})  # fmt: skip
        z0 = np.column_stack([vp[f"new{j}"] for j in range(loop.n_z)])
    _agree(z0[0], Yr[law_slots], "the law's initial state")
    # each sample
    vm = evaluate(fns["measure"], {x.name: Yin[:, i] for i, x in enumerate(prog.x)}
                  | {m.symbol.name: Yb[:, mem_slots[j]] for j, m in enumerate(mems)})  # fmt: skip
    ym = [vm[y.name] for y in prog.y]
    _agree(np.column_stack(ym), Ym, "the measurement")
    zu = Z
    if "project" in fns:
        vp = evaluate(fns["project"], {x.name: ym[i] for i, x in enumerate(plant)}
                      | {zs.name: Z[:, j] for j, zs in enumerate(zsyms)})  # fmt: skip
        zu = np.column_stack([vp[f"new{j}"] for j in range(loop.n_z)])
    vc = evaluate(fns["ctrl"], {x.name: ym[i] for i, x in enumerate(plant)}
                  | {zs.name: zu[:, j] for j, zs in enumerate(zsyms)} | {s.name: R[:, k] for k, s in enumerate(refs)}
                  | {adapt.name: ones})  # fmt: skip
    col = {name: i for i, name in enumerate(loop.output_names)}
    th = np.column_stack([vc[f"o[{col[f'theta_hat{j + 1}']}]"] for j in range(loop.r)])
    _agree(th, TH, "theta_hat")
    zw = zu.copy()
    for t, _ in loop.write_items():
        zw[:, law_slots.index(int(t[2:-1]))] = vc[t]
    ucmd = vc[f"o[{col['u']}]"]
    va = evaluate(fns["actuate"], {y.name: ym[i] for i, y in enumerate(prog.y)} | {prog.u.name: ucmd}
                  | {m.symbol.name: Yb[:, mem_slots[j]] for j, m in enumerate(mems)})  # fmt: skip
    ua = va[prog.applied.name]
    _agree(ua, U, "the applied u")
    vr = evaluate(fns["rate"], {x.name: ym[i] for i, x in enumerate(plant)}
                  | {zs.name: zw[:, j] for j, zs in enumerate(zsyms)} | {s.name: R[:, k] for k, s in enumerate(refs)}
                  | {"u": ua, adapt.name: ones})  # fmt: skip
    dz = np.column_stack([vr[f"dz[{j}]"] for j in range(loop.n_z)]) if loop.n_z else np.zeros((N, 0))
    ve = evaluate(fns["euler"], {f"z{j}": zw[:, j] for j in range(loop.n_z)}
                  | {f"dz{j}": dz[:, j] for j in range(loop.n_z)})  # fmt: skip
    if loop.n_z and N > 1:
        _agree(np.column_stack([ve[f"z[{j}]"] for j in range(loop.n_z)])[:-1], Z[1:], "the law's state")

    # the formats
    slot_frac = {}
    for slot, peak in slot_peak.items():
        slot_frac[slot] = fmt.frac if fmt.frac is not None else frac_for(peak, fmt.margin)
    slot_frac["adapt"] = 0
    if fmt.frac is not None:
        _refuse_overflow(fmt, ev, slot_peak)
    text = _c_source(loop, prog, fns, ev, fmt, slot_frac, prefix, len(mems))
    header = _c_header(loop, prog, fmt, slot_frac, slot_peak, prefix, ts, spec.label, samples)
    fx = FixedExport(prefix=prefix, fmt=fmt, n=n, r=loop.r, n_z=loop.n_z,
                     n_law=loop.n_z if loop.gate is None else loop.gate.own, ts=ts,
                     slots={k: ("", slot_frac[k], slot_peak.get(k, 0.0)) for k in slot_frac},
                     memories=[m.name for m in mems], run={"u": res.u, "theta_hat": res.theta_hat, "time": res.time,
                                                          "e1": res.e[:, 0], "y": Yin, "ref": R})  # fmt: skip
    fx.files[f"{prefix}controller.h"] = header
    fx.files[f"{prefix}controller.c"] = text
    fx.files["example_main.c"] = _example(scenario, spec, fx, every)
    fx.files["README.md"] = _readme(fx, scenario, spec)
    return fx


def sampled_run(scenario, spec, settings: dict, why: str):
    """The scenario's sampled-data run of a law at the controller's Ts (every sample recorded), its measurements y
    (what the drive gives the controller) and its reference (x1d and its n derivatives): (result, Y, R).

    The controller follows its switch p.adapt, not the scenario's schedule: the run always adapts.  A run that
    did not end is refused, ``why`` saying what it was for."""
    from ..parts.sampled import Sampled
    from ..simulate import realism_kwargs, simulate

    ts = settings["ts"]
    rz = scenario.realism
    substeps = rz.controller.substeps if rz.controller is not None else None
    realism = dataclasses.replace(rz, controller=Sampled(ts=ts, substeps=substeps, delay=settings["delay"]),
                                  chosen=None, adaptation=None)  # fmt: skip
    kw = {**realism_kwargs(realism), **scenario.simulation.asdict()}
    kw.update(dt=min(kw.get("dt", 1e-3), ts), record_every=1)
    res = simulate(scenario.plant, scenario.control, spec.law, scenario.reference, x0=scenario.x0,
                   on_divergence="return", **kw)  # fmt: skip
    if res.status != "ok":
        raise InputError(f"the scenario's run of {spec.label} at Ts = {ts!r} {res.status}: {why} ({res.message})",
                         field="ts")  # fmt: skip
    Y = np.column_stack([res.extra[f"y{i + 1}"] for i in range(scenario.plant.n)])
    return res, Y, _ref_values(scenario, res.time)


def _ref_values(scenario, time: np.ndarray) -> np.ndarray:
    """x1d and its n derivatives at the times of a run, from the scenario's reference formula: (m, n + 1)."""
    ref = scenario.reference
    consts = {sym: float(ref.constants[name]) for name, sym in ref.constant_symbols.items()}
    cols = [sp.lambdify(TIME, e.subs(consts), "numpy")(time) for e in ref.derivatives(scenario.plant.n)]
    return np.column_stack([np.broadcast_to(np.asarray(c, dtype=float), time.shape) for c in cols])


def _agree(a, b, what):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or not np.allclose(a, b, rtol=1e-9, atol=1e-9):
        raise ContractError(f"the fixed-point export's evaluation of {what} is not the controller's")


def _rename(node, fn: str):
    """The tree with every symbol named within its function (``ctrl__x1``): the same name is another signal in
    another function (x1: the raw measurement in measure, the measured state in ctrl)."""
    if node[0] == "sym":
        return ("sym", f"{fn}__{node[1]}")
    if node[0] in ("const", "bool"):
        return node
    return (node[0], *[_rename(a, fn) if isinstance(a, tuple) else a for a in node[1:]])


def _functions(loop, prog, numbers: dict, adapt) -> dict[str, _Fn]:
    """Every function of the controller as assignments, the parameters replaced by their numbers."""
    n = loop.n
    items = controller_items(loop)

    def num(pairs, cse):
        out = [(t, sp.sympify(e).xreplace(numbers)) for t, e in pairs]
        for t, e in out:
            if TIME in e.free_symbols:
                raise NotApplicable(f"{t} uses t: the fixed-point controller has no clock (the reference is an input)",
                                    field="fixed")  # fmt: skip
        return assignments(out, cse=cse)

    col = {name: i for i, name in enumerate(loop.output_names)}
    fns: dict[str, _Fn] = {}
    plant = loop.symbols_of("plant")
    zsyms = loop.symbols_of("law")
    refs = [sym for sym, _ in loop.ref_assignments]
    base_in = {x.name: f"ym{i}" for i, x in enumerate(plant)} | {zs.name: f"z{j}" for j, zs in enumerate(zsyms)}
    base_in |= {s.name: f"ref{k}" for k, s in enumerate(refs)} | {adapt.name: "adapt"}
    mems = prog.memories
    for name, stage in (("measure0", "measure"), ("measure", "measure")):
        its = num([(sym.name, e) for sym, e in prog.stage(stage)], cse=False)
        outs = {y.name: f"ym{i}" for i, y in enumerate(prog.y)}
        outs |= {m.next.name: f"m{j}" for j, m in enumerate(mems) if prog.assigns(stage, m.next)}
        ins = {x.name: f"y{i}" for i, x in enumerate(prog.x)} | {m.symbol.name: f"m{j}" for j, m in enumerate(mems)}
        # the reset's measure (from zero memories) is a name of its own: its velocity from a difference is discarded
        # by the start stage, so it does not widen the samples' formats (and its saturations are not counted)
        fns[name] = _Fn(name, its, ins, outs)
    its = num([(sym.name, e) for sym, e in prog.stage("start")], cse=False)
    outs = {m.symbol.name: f"m{j}" for j, m in enumerate(mems)} | {y.name: f"ym{i}" for i, y in enumerate(prog.y)}
    fns["start"] = _Fn("start", its, {y.name: f"ym{i}" for i, y in enumerate(prog.y)}, outs)
    wanted = {f"o[{col[f'theta_hat{j + 1}']}]": f"th{j}" for j in range(loop.r)}
    wanted[f"o[{col['u']}]"] = "ucmd_sat"
    if "u_cmd" in col:
        wanted[f"o[{col['u_cmd']}]"] = "ucmd"
    wanted |= {t: f"z{loop.indices('law').index(int(t[2:-1]))}" for t, _ in loop.write_items()}
    ctrl = _prune(num(items.ctrl, cse=True), set(wanted))
    fns["ctrl"] = _Fn("ctrl", ctrl, base_in, wanted)
    rate = [(f"dzr{t[3:-1]}" if t.startswith("dz[") else t, e) for t, e in items.law_rate]
    rate += [(f"dze{j}", e) for j, (_, e) in enumerate(items.extra)]
    extra = {int(t[3:-1]) for t, _ in items.extra}
    rate += [(f"dz[{j}]", sp.Symbol(f"dzr{j}", real=True) + (sp.Symbol(f"dze{j}", real=True) if j in extra else 0))
             for j in range(loop.n_z)]  # fmt: skip
    rate = _prune(num(rate, cse=True), {f"dz[{j}]" for j in range(loop.n_z)})
    fns["rate"] = _Fn("rate", rate, base_in | {"u": "ua"}, {f"dz[{j}]": f"dz{j}" for j in range(loop.n_z)})
    ts = numbers[prog.ts]
    euler = [(f"z[{j}]", sp.Symbol(f"z{j}", real=True) + ts * sp.Symbol(f"dz{j}", real=True))
             for j in range(loop.n_z)]  # fmt: skip
    fns["euler"] = _Fn("euler", [(t, e) for t, e in euler],
                       {f"z{j}": f"z{j}" for j in range(loop.n_z)} | {f"dz{j}": f"dz{j}" for j in range(loop.n_z)},
                       {f"z[{j}]": f"z{j}" for j in range(loop.n_z)})  # fmt: skip
    init = num(items.init_law, cse=False)
    fns["init"] = _Fn("init", init, base_in, {f"y0[{n + j}]": f"z{j}" for j in range(loop.n_z)})
    if items.project is not None:
        proj = num(items.project, cse=True)
        for name in ("project0", "project"):
            fns[name] = _Fn("project", proj, base_in, {f"new{j}": f"z{j}" for j in range(loop.n_z)})
    its = num([(sym.name, e) for sym, e in prog.stage("actuate")], cse=False)
    outs = {prog.applied.name: "ua"} | {m.next.name: f"m{j}" for j, m in enumerate(mems)
                                         if prog.assigns("actuate", m.next)}  # fmt: skip
    ins = {y.name: f"ym{i}" for i, y in enumerate(prog.y)} | {m.symbol.name: f"m{j}" for j, m in enumerate(mems)}
    fns["actuate"] = _Fn("actuate", its, ins | {prog.u.name: "ucmd_sat"}, outs)
    for fn in fns.values():  # the assignments the function's outputs need: the rest is dead code in C
        fn.items = _prune(fn.items, set(fn.outputs))
    return fns


def _refuse_overflow(fmt: FixedFormat, ev: Evaluator, slot_peak: dict[str, float]) -> None:
    """A signal of the run beyond the format's range: refused, the largest first."""
    limit = 2.0 ** (31 - fmt.frac)
    worst = [(peak, f"the signal {_slot_name(slot)}") for slot, peak in slot_peak.items() if peak >= limit]
    worst += [(peak, f"a term of {ev.owner[node]}") for node, peak in ev.peak.items()
              if node[0] != "const" and peak >= limit and "(measure0)" not in ev.owner[node]]  # fmt: skip
    if worst:
        peak, name = max(worst)
        raise InputError(f"fixed = {fmt.text!r} holds |v| < {limit:g}, but {name} reaches {peak:.6g} in the "
                         "scenario's run; give more integer bits (a format q<m>.<f> with a larger m) or 'int32', "
                         "which scales each signal to its range", field="fixed")  # fmt: skip


_SLOT_NAMES = {"y": "y", "ref": "ref", "z": "z", "m": "memory", "ym": "ym", "th": "theta_hat", "dz": "dz",
               "ucmd_sat": "u", "ucmd": "u_cmd", "ua": "u (applied)"}  # fmt: skip


def _fix(x: float, f: int) -> int:
    """x * 2^f rounded half away from zero and truncated to int32, as the header's FC_FIX does."""
    v = x * 2.0**f
    q = int(math.floor(v + 0.5)) if v >= 0 else -int(math.floor(-v + 0.5))
    return max(-(2**31), min(2**31 - 1, q))


def _slot_name(slot: str) -> str:
    """``th2`` -> ``theta_hat2``: a slot as an error message names it."""
    kind = slot.rstrip("0123456789")
    return _SLOT_NAMES.get(kind, kind) + slot[len(kind) :]


def fixed_structs(fx: FixedExport):
    """ctypes Structures of the fixed-point ``params`` and ``state`` (for driving the compiled C from Python)."""
    import ctypes

    class Params(ctypes.Structure):
        _fields_ = [("adapt", ctypes.c_int32)]

    class State(ctypes.Structure):
        _fields_ = [("z", ctypes.c_int32 * max(fx.n_z, 1)), ("theta_hat", ctypes.c_int32 * fx.r),
                    ("u", ctypes.c_int32), ("u_cmd", ctypes.c_int32), *[(m, ctypes.c_int32) for m in fx.memories],
                    ("saturations", ctypes.c_uint32), ("k", ctypes.c_uint32), ("wraps", ctypes.c_uint32)]  # fmt: skip

    return Params, State


def replay(fx: FixedExport, lib, Y=None, R=None, adapt=None):
    """The compiled fixed-point controller (a ctypes CDLL of its source) over measurements Y and references R (the
    run's, by default), converted to its formats: (u, theta_hat, saturations) in real units.  ``adapt(k)``: the
    switch before sample k."""
    import ctypes

    Y = fx.run["y"] if Y is None else np.asarray(Y, dtype=float)
    R = fx.run["ref"] if R is None else np.asarray(R, dtype=float)
    Params, State = fixed_structs(fx)
    p, s = Params(1), State()
    fy = [fx.slots[f"y{i}"][1] for i in range(fx.n)]
    fr = [fx.slots[f"ref{k}"][1] for k in range(fx.n + 1)]
    fu, fth = fx.slots["ua"][1], [fx.slots[f"th{j}"][1] for j in range(fx.r)]
    y, r, u = (ctypes.c_int32 * fx.n)(), (ctypes.c_int32 * (fx.n + 1))(), ctypes.c_int32()
    U, TH = np.empty(len(Y)), np.empty((len(Y), fx.r))
    step, reset = getattr(lib, f"{fx.prefix}step"), getattr(lib, f"{fx.prefix}reset")
    for k in range(len(Y)):
        for i in range(fx.n):
            y[i] = _fix(Y[k, i], fy[i])
        for i in range(fx.n + 1):
            r[i] = _fix(R[k, i], fr[i])
        if k == 0 and reset(ctypes.byref(s), ctypes.byref(p), y, r) != 0:
            raise ContractError("the fixed-point reset failed")
        if adapt is not None:
            p.adapt = 1 if adapt(k) else 0
        step(ctypes.byref(s), ctypes.byref(p), y, r, ctypes.byref(u))
        U[k] = u.value / 2.0**fu
        TH[k] = [s.theta_hat[j] / 2.0 ** fth[j] for j in range(fx.r)]
    return U, TH, int(s.saturations)


# -- C ------------------------------------------------------------------------------------------------------------

_LVALUE = {"ym": "ym[{}]", "m": "mn[{}]", "z": "z[{}]", "th": "th[{}]", "dz": "dz[{}]"}


def _slot_text(slot: str, fn: str, prog_mem_names: list[str]) -> str:
    """The C of a slot as a function reads it."""
    if slot in ("ucmd_sat", "ucmd", "ua", "adapt"):
        return {"ucmd_sat": "unew", "ucmd": "ucmd", "ua": "ua", "adapt": "p->adapt"}[slot]
    for pre in ("ref", "ym", "dz", "th", "y", "z", "m"):
        if slot.startswith(pre) and slot[len(pre) :].isdigit():
            i = int(slot[len(pre) :])
            if pre == "m":
                return f"s->{prog_mem_names[i]}"
            return f"{pre}[{i}]"
    raise ContractError(f"no C text for the slot {slot}")


def _body(fn: _Fn, ev: Evaluator, fmt: FixedFormat, slot_frac: dict, mem_names: list[str],
          out_text=None) -> list[str]:  # fmt: skip
    """The C lines of a function: every assignment once, each local an int32_t at its own fraction length."""
    sym_frac, names = {}, {}
    lines = []
    used = set()
    for _, e in fn.items:
        used |= {s.name for s in sp.sympify(e).free_symbols}
    for sym, slot in fn.inputs.items():  # each input read once, before any output is written
        if sym not in used:
            continue
        sym_frac[f"{fn.name}__{sym}"] = slot_frac.get(slot, 0)
        names[f"{fn.name}__{sym}"] = f"in_{_c_name(sym)}"
        lines.append(f"    const int32_t in_{_c_name(sym)} = {_slot_text(slot, fn.name, mem_names)};")
    pr = Printer(fmt, ev.peak, sym_frac, names)
    for target, expr in fn.items:
        node = _rename(to_ir(expr, target), fn.name)
        if target in fn.outputs:
            slot = fn.outputs[target]
            lhs = (out_text or {}).get(target) or _out_lvalue(slot, mem_names)
            lines.append(f"    {lhs} = {pr.at(node, slot_frac[slot])};")
            if target in used:  # a later assignment reads it
                local = "v_" + _c_name(target)
                lines.append(f"    const int32_t {local} = {lhs};")
                sym_frac[f"{fn.name}__{target}"] = slot_frac[slot]
                names[f"{fn.name}__{target}"] = local
        else:
            local = "v_" + _c_name(target)
            if is_bool(node):
                lines.append(f"    const int {local} = {pr.natural(node)};")
                sym_frac[f"{fn.name}__{target}"] = 0
            else:
                f = pr.frac(node)
                lines.append(f"    const int32_t {local} = {pr.at(node, f)};  /* 2^-{f} */")
                sym_frac[f"{fn.name}__{target}"] = f
            names[f"{fn.name}__{target}"] = local
    return lines


def _c_name(target: str) -> str:
    return target.replace("[", "_").replace("]", "").replace(".", "_")


def _out_lvalue(slot: str, mem_names: list[str]) -> str:
    if slot in ("ucmd_sat", "ucmd", "ua"):
        return {"ucmd_sat": "*out_u", "ucmd": "*out_ucmd", "ua": "*ua"}[slot]
    for pre, fmt in _LVALUE.items():
        if slot.startswith(pre) and slot[len(pre) :].isdigit():
            return fmt.format(int(slot[len(pre) :]))
    raise ContractError(f"no C output for the slot {slot}")


def _c_source(loop, prog, fns, ev, fmt, slot_frac, P, nm) -> str:
    G = P.upper()
    mem_names = [m.name for m in prog.memories]
    mn = max(nm, 1)
    nz = max(loop.n_z, 1)

    def fn(name, sig, pre=(), post=(), key=None, out_text=None):
        body = _body(fns[key or name], ev, fmt, slot_frac, mem_names, out_text) if (key or name) in fns else []
        return [f"static void {P}{name}({sig})", "{", *pre, *body, *post, "}", ""]

    unused = "    (void)p; (void)s; (void)y; (void)ym; (void)mn; (void)ns;"
    parts = ['#include "' + f"{P}controller.h" + '"', "", "@HELPERS@", ""]
    parts += fn("measure", f"const {P}params *p, const {P}state *s, const int32_t *y, int32_t *ym, int32_t *mn, "
                "uint32_t *ns", [unused])  # fmt: skip
    parts += fn("start", f"{P}state *s, int32_t *ym, uint32_t *ns", ["    (void)s; (void)ym; (void)ns;"],
                out_text={m.symbol.name: f"s->{m.name}" for m in prog.memories})  # fmt: skip
    ctrl_sig = (f"const {P}params *p, const int32_t *ym, int32_t *z, const int32_t *ref, int32_t *th, int32_t *out_u, "
                "int32_t *out_ucmd, uint32_t *ns")  # fmt: skip
    parts += fn("ctrl", ctrl_sig, ["    (void)p; (void)ym; (void)z; (void)ref; (void)th; (void)ns;",
                                   "    *out_ucmd = 0;"], post=([] if "ucmd" in fns["ctrl"].outputs.values() else
                                                                ["    *out_ucmd = *out_u;"]))  # fmt: skip
    parts += fn("actuate", f"const {P}state *s, const int32_t *ym, int32_t unew, int32_t *ua, int32_t *mn, "
                "uint32_t *ns", ["    (void)s; (void)ym; (void)unew; (void)mn; (void)ns;"])  # fmt: skip
    parts += fn("law_rate", f"const {P}params *p, const int32_t *ym, const int32_t *z, int32_t ua, "
                "const int32_t *ref, int32_t *dz, uint32_t *ns",
                ["    (void)p; (void)ym; (void)z; (void)ua; (void)ref; (void)dz; (void)ns;"], key="rate")  # fmt: skip
    parts += fn("euler", "int32_t *z, const int32_t *dz, uint32_t *ns", ["    (void)z; (void)dz; (void)ns;"])
    parts += fn("init_law", f"const {P}params *p, const int32_t *ym, const int32_t *ref, int32_t *z, uint32_t *ns",
                ["    (void)p; (void)ym; (void)ref; (void)z; (void)ns;"], key="init")  # fmt: skip
    has_proj = "project" in fns
    if has_proj:
        parts += fn("project", "const int32_t *ym, int32_t *z, uint32_t *ns", ["    (void)ym; (void)ns;",
                    f"    int32_t zn[{nz}];", "    int i;"],  # fmt: skip
                    post=[f"    for (i = 0; i < {loop.n_z}; ++i)", "        z[i] = zn[i];"],
                    out_text={f"new{j}": f"zn[{j}]" for j in range(loop.n_z)})  # fmt: skip
    proj = f"    {P}project(ym, s->z, &ns);\n" if has_proj else ""
    proj0 = f"    {P}project(ym, z, &ns);\n" if has_proj else ""
    mems_copy = "".join(f"    s->{m} = mn[{j}];\n" for j, m in enumerate(mem_names))
    mems_zero = "".join(f"    w.{m} = 0;\n" for m in mem_names)
    mems_keep = "".join(f"    s->{m} = w.{m};\n" for m in mem_names)
    parts.append(f"""void {P}default_params({P}params *p)
{{
    p->adapt = 1;
}}

int {P}reset({P}state *s, const {P}params *p, const int32_t *y, const int32_t *ref)
{{
    {P}state w;
    int32_t ym[{G}N], mn[{mn}], z[{nz}];
    uint32_t ns = 0, ns0 = 0;
    int i;
    if (!ref)
        return {G}ERR_REFERENCE;
    {{  /* every byte of s, its padding too */
        unsigned char *b = (unsigned char *)&w;
        unsigned k;
        for (k = 0; k < (unsigned)sizeof({P}state); ++k)
            b[k] = 0u;
    }}
{mems_zero}    {P}measure(p, &w, y, ym, mn, &ns0);  /* from zero memories: what start overrides may saturate */
    {P}start(&w, ym, &ns);
    for (i = 0; i < {nz}; ++i)
        z[i] = 0;
    {P}init_law(p, ym, ref, z, &ns);
{proj0}    *s = w;
{mems_keep}    for (i = 0; i < {loop.n_z}; ++i)
        s->z[i] = z[i];
    s->saturations = ns;
    return {G}OK;
}}

int {P}step({P}state *s, const {P}params *p, const int32_t *y, const int32_t *ref, int32_t *u)
{{
    int32_t ym[{G}N], mn[{mn}], th[{G}R], dz[{nz}], unew, ucmd, ua;
    uint32_t ns = 0;
    int i;
    if (!ref)
        return {G}ERR_REFERENCE;
    {P}measure(p, s, y, ym, mn, &ns);
{proj}    {P}ctrl(p, ym, s->z, ref, th, &unew, &ucmd, &ns);
    {P}actuate(s, ym, unew, &ua, mn, &ns);
    {P}law_rate(p, ym, s->z, ua, ref, dz, &ns);
    {P}euler(s->z, dz, &ns);
{mems_copy}    for (i = 0; i < {G}R; ++i)
        s->theta_hat[i] = th[i];
    s->u = ua;
    s->u_cmd = ucmd;
    s->saturations += ns;
    s->k += 1u;  /* unsigned: 2^32 - 1 + 1 is 0, defined */
    if (s->k == 0u)
        s->wraps += 1u;
    *u = ua;
    return {G}OK;
}}
""")
    text = "\n".join(parts)
    return text.replace("@HELPERS@", helpers(text))


def _c_header(loop, prog, fmt, slot_frac, slot_peak, P, ts, label, samples) -> str:
    G = P.upper()
    n, r = loop.n, loop.r
    scale = ("each signal's own fraction length, the longest for which 4 times its largest magnitude in the run "
             "fits" if fmt.frac is None else f"every signal {fmt.text}: 1 sign, {31 - fmt.frac} integer and "
             f"{fmt.frac} fraction bits")  # fmt: skip

    def row(macro, slot, what):
        f = slot_frac.get(slot, 0)
        peak = slot_peak.get(slot, 0.0)
        return f"#define {G}FRAC_{macro} {f}  /* {what}: value * 2^{f}; |value| <= {peak:.4g} in the run */"

    rows = [row(f"Y{i}", f"y{i}", f"y[{i}], the measured x{i + 1}") for i in range(n)]
    rows += [row(f"REF{k}", f"ref{k}", f"ref[{k}], x1d^({k})") for k in range(n + 1)]
    rows += [row("U", "ua", "u, the applied control")]
    rows += [row(f"THETA{j}", f"th{j}", f"theta_hat[{j}]") for j in range(r)]
    names = loop.names_of("law")
    rows += [row(f"Z{j}", f"z{j}", f"z[{j}], {names[j]}") for j in range(loop.n_z)]
    mems = "".join(f"\n    int32_t {m.name};  /* memory: {m.doc} (2^-{slot_frac.get(f'm{j}', 0)}) */"
                   for j, m in enumerate(prog.memories))  # fmt: skip
    return f"""/* {P}controller.h: the adaptive compensator {label} ({loop.law_name}) in fixed point.
 *
 * Generated by adaptcomp from the expressions of its simulation kernel; do not edit.  C99, integer
 * arithmetic only: no floating point, no libm, no dynamic memory, no mutable globals, only <stdint.h>.
 * Every signal is an int32_t holding value * 2^f, f its fraction length ({scale}); every operation
 * rounds half away from zero and saturates at +-(2^31 - 1), and s.saturations counts the saturations (none in
 * the scenario's own run).  sign, the comparisons and the clips are exact.  The gains, P, Gamma and the limits
 * are constants of these formats: export again to change them.  p.adapt = 0 freezes adaptation (theta_hat
 * held exactly), 1 resumes it without a jump.
 *
 * Call order, once per sample period Ts = {ts!r} s:
 *     {P}params p;  {P}state s;  int32_t u;
 *     {P}default_params(&p);
 *     {P}reset(&s, &p, y_0, ref_0);
 *     each sample k = 0, 1, ...:  {P}step(&s, &p, y_k, ref_k, &u);  apply u until t_(k+1)
 *   - y: the measured x1..x{n} ({n} values), ref: x1d, x1d', ..., x1d^({n}) ({n + 1} values, never NULL), both
 *     in the formats below; u in {G}FRAC_U.
 * There is no clock: the reference is an input, so nothing drifts however long it runs.  s.k counts samples
 * modulo 2^32 (a defined wrap, counted in s.wraps), for the caller's bookkeeping only.
 * The formats come from the scenario's sampled-data run of this law at Ts ({samples} samples).
 */
#ifndef {G}CONTROLLER_H
#define {G}CONTROLLER_H

#include <stdint.h>

#define {G}N {n}
#define {G}R {r}
#define {G}NZ {loop.n_z}
#define {G}NZ_LAW {loop.n_z if loop.gate is None else loop.gate.own}
#define {G}NREF {n + 1}
#define {G}TS {ts!r}
#define {G}OK 0
#define {G}ERR_REFERENCE 3
{chr(10).join(rows)}
/* value * 2^f as an int32_t, and back: for the host side (they use double) */
#define {G}FIX(x, f) ((int32_t)((x) * ((f) >= 0 ? (double)(INT64_C(1) << (f)) : 1.0 / (double)(INT64_C(1) << -(f))) \\
                        + ((x) >= 0 ? 0.5 : -0.5)))
#define {G}REAL(q, f) ((double)(q) / ((f) >= 0 ? (double)(INT64_C(1) << (f)) : 1.0 / (double)(INT64_C(1) << -(f))))

typedef struct {{
    int32_t adapt;  /* 1: the law adapts; 0: theta_hat is held from the next sample on */
}} {P}params;

typedef struct {{
    int32_t z[{max(loop.n_z, 1)}];  /* the law's state: {", ".join(names)} */
    int32_t theta_hat[{r}];  /* the estimate that produced the last u */
    int32_t u;           /* the last applied u */
    int32_t u_cmd;       /* the last command before saturation */{mems}
    uint32_t saturations;  /* how many times an operation saturated since the reset */
    uint32_t k;          /* samples since the reset, modulo 2^32 */
    uint32_t wraps;      /* how many times k wrapped */
}} {P}state;

void {P}default_params({P}params *p);
int {P}reset({P}state *s, const {P}params *p, const int32_t *y, const int32_t *ref);
int {P}step({P}state *s, const {P}params *p, const int32_t *y, const int32_t *ref, int32_t *u);

#endif
"""


def _example(scenario, spec, fx: FixedExport, every: int | None) -> str:
    """example_main.c: the double example of the same scenario (its plant, sensors and trajectory), calling the
    fixed-point controller through conversions at its boundary."""
    from .export import export_scenario

    ex = export_scenario(scenario, spec.label, ts=fx.ts, prefix=fx.prefix, reference="input", every=every)
    text = ex.files["example_main.c"]
    P, G = fx.prefix, fx.prefix.upper()
    adapter = f"""
/* the fixed-point controller's boundary: the plant's double signals in its formats, and back */
static const int FRAC_Y[{G}N] = {{{", ".join(f"{G}FRAC_Y{i}" for i in range(fx.n))}}};
static const int FRAC_REF[{G}NREF] = {{{", ".join(f"{G}FRAC_REF{k}" for k in range(fx.n + 1))}}};

static int fixed_call(int first, {P}state *s, const {P}params *p, const double *y, const double *rb, double *u)
{{
    int32_t yq[{G}N], rq[{G}NREF], uq = 0;
    int i, err;
    for (i = 0; i < {G}N; ++i)
        yq[i] = {G}FIX(y[i], FRAC_Y[i]);
    for (i = 0; i < {G}NREF; ++i)
        rq[i] = {G}FIX(rb[i], FRAC_REF[i]);
    if (first && (err = {P}reset(s, p, yq, rq)) != {G}OK)
        return err;
    err = {P}step(s, p, yq, rq, &uq);
    *u = {G}REAL(uq, {G}FRAC_U);
    return err;
}}
"""
    th = ", ".join(f"(double)s.theta_hat[{j}]" for j in range(fx.r))
    th_fixed = ", ".join(f"{G}REAL(s.theta_hat[{j}], {G}FRAC_THETA{j})" for j in range(fx.r))
    reps = [
        (f"{P}real y[{G}N], u = ", f"double y[{G}N], u = "),
        (f"static void trajectory(double t, {P}real *rb)", "static void trajectory(double t, double *rb)"),
        (f"({P}real)(", "(double)("),
        ("int main(void)", adapter + "\nint main(void)"),
        (th, th_fixed),
        (f"{P}step(&s, &p, ({P}real)t, y, rb, &u)", "fixed_call(k == 0, &s, &p, y, rb, &u)"),
        ("    return 0;\n}", '    printf("# saturations %lu\\n", (unsigned long)s.saturations);\n    return 0;\n}'),
        ("-lm && ./example", "-lm && ./example  (the controller itself needs no -lm)"),
    ]
    reset = re.compile(r"        if \(k == 0 && \(err = " + re.escape(P) + r"reset\(.*?\n        }\n", re.S)
    if not reset.search(text):
        raise ContractError("the fixed-point example: the double example's reset is not where it was")
    text = reset.sub("", text, count=1)  # fixed_call resets at k = 0
    for a, b in reps:
        if a not in text:
            raise ContractError(f"the fixed-point example: {a!r} is not in the double example")
        text = text.replace(a, b)
    text = text.replace(f"({P}real)x[i]", "x[i]").replace(f"({P}real)ym[i]", "ym[i]")  # y: the plant's double
    text = text.replace(f"{P}real", "double")
    return text.replace(f"u = {0.0!r}", "u = 0.0")


def _readme(fx: FixedExport, scenario, spec) -> str:
    P = fx.prefix
    return f"""# {spec.label}: a fixed-point controller ({fx.fmt.text})

Generated by `adaptcomp export {scenario.file} --law {spec.label} --ts {fx.ts!r} --fixed {fx.fmt.text}`.

- `{P}controller.h`, `{P}controller.c`: C99, integer arithmetic only (no floating point, no libm), for a part
  without an FPU (Cortex-M0/M3). Every signal is an `int32_t` at its own fraction length; the header lists
  the formats of the inputs (y, ref), the output u, theta_hat and the law's state, with their ranges in the run
  the formats come from.
- `example_main.c`: the scenario's plant (in double) closed around the fixed-point controller, converting at the
  boundary: `cc -std=c99 -O2 -o example example_main.c {P}controller.c -lm && ./example`.

The reference is an input (x1d and its derivatives, in the header's formats): the drive's trajectory generator
gives it. The gains are constants of the formats: export again to change them.
"""
