"""The ``sampled`` and ``project`` blocks of a kernel: the sample program's stages
(:mod:`adaptcomp.kernel.program`), the controller's signals and its law's rate, the truth between samples
(its RK4 substeps with u held) and the law's initial state and projection, printed from the loop."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..expr import TIME
from ..settings import CodegenOptions
from .loop import CONTROLLER, TRUTH, ClosedLoop
from .printing import JIT, _assign_lines, _check_inputs, _kept_outputs, _param_symbols, _unpack, code

_STUBS = """
@njit
def measure(k, ts, y, p, ym, mn):
    pass


@njit
def start(ts, y, p, ym):
    pass


@njit
def ctrl(t, ym, y, p, rb, o):
    pass


@njit
def actuate(ts, y, p, ym, o, mn):
    pass


@njit
def law_rate(t, ym, y, p, rb, o, dz):
    pass


@njit
def plant_rhs(t, y, u, p, rb, dy):
    pass


@njit
def plant_substeps(t, h, nsub, y, p, rb, o, K, yt):
    pass


@njit
def init_law(t, ym, y0, p, rb):
    pass


@njit
def remember(y, mn):
    pass
"""


def _bind_controller(loop: ClosedLoop, y: str) -> list[str]:
    """The controller's inputs: x from the measurement ym, the law's and the reference model's states from y.

    The truth's friction states and memory are not bound: the controller cannot see them.
    """
    lines = [f"    {sym.name} = ym[{i}]" for i, sym in enumerate(loop.symbols_of("plant"))]
    lines += [f"    {loop.states[i].name} = {y}[{i}]" for i in loop.indices(*CONTROLLER)]
    return lines


def memory_slot(loop: ClosedLoop, j: int) -> int:
    """The index in y of the program's j-th memory (the memories are the last states)."""
    return loop.indices("memory")[j]


def program_stage(loop: ClosedLoop, stage: str) -> list[tuple[str, sp.Expr]]:
    """The assignments of a stage of the loop's sample program (:mod:`adaptcomp.program`), checked against its inputs:
    the true state (``measure``), the measurement (``start``, ``actuate``), the command (``actuate``), the memories,
    ``k``, ``ts`` and the parameters."""
    prog = loop.sampled.program
    known = set(_param_symbols(loop)) | {prog.k, prog.ts} | {m.symbol for m in prog.memories}
    known |= set(prog.x) if stage == "measure" else set(prog.y)
    if stage == "actuate":
        known.add(prog.u)
    items = [(sym.name, e) for sym, e in prog.stage(stage)]
    _check_inputs(f"the sample's {stage} stage", items, known)
    return items


def _stage_lines(loop: ClosedLoop, stage: str) -> list[str]:
    """A stage's function body: its inputs bound, its assignments, its outputs written to their arrays."""
    prog = loop.sampled.program
    mems = prog.memories
    lines = [f"    {sym.name} = p[{i}]" for i, sym in enumerate(_param_symbols(loop))]
    assigned = {sym for sym, _ in prog.stage(stage)}
    if stage == "measure":
        lines += [f"    {sym.name} = y[{i}]" for i, sym in enumerate(prog.x)]
    else:
        lines += [f"    {sym.name} = ym[{i}]" for i, sym in enumerate(prog.y) if sym not in assigned]
    if stage == "actuate":
        lines.append(f"    {prog.u.name} = o[{loop.sampled.columns['u']}]")
    lines += [f"    {m.symbol.name} = y[{memory_slot(loop, j)}]" for j, m in enumerate(mems) if stage != "start"]
    lines += _assign_lines(program_stage(loop, stage), cse=False)
    if stage == "measure":
        lines += [f"    ym[{i}] = {sym.name}" for i, sym in enumerate(prog.y)]
    if stage == "start":
        lines += [f"    y[{memory_slot(loop, j)}] = {m.symbol.name}" for j, m in enumerate(mems)]
        lines += [f"    ym[{i}] = {sym.name}" for i, sym in enumerate(prog.y) if sym in assigned]
    if stage == "actuate":
        col = loop.sampled.columns
        lines.append(f"    o[{col['u']}] = {prog.applied.name}")
        for i in range(loop.n):
            lines += [f"    o[{col['e1'] + i}] = y[{i}] - o[{col['xd1'] + i}]", f"    o[{col['y1'] + i}] = ym[{i}]"]
    lines += [f"    mn[{j}] = {m.next.name}" for j, m in enumerate(mems) if m.next in assigned]
    return lines


@dataclass
class ControllerItems:
    """The assignments of a sampled-data controller, before printing: the kernel prints them as Python
    (:func:`sampled_source`), :mod:`adaptcomp.export` as C.  Targets are ``o[i]`` (the outputs),
    ``dz[j]`` (the law's rates), ``y0[n + j]`` (the law's initial state), ``new<j>`` (its projection) and ``y[i]``
    (the adaptation gate's state, written by ctrl); the other targets are signals, named as their symbols."""

    ctrl: list[tuple[str, sp.Expr]]  # the signals, then every output but the measured y, then the gate's writes
    law_rate: list[tuple[str, sp.Expr]]  # the signals but u, then z'
    extra: list[tuple[str, sp.Expr]]  # added to z' as they are (a leakage), after it
    init_law: list[tuple[str, sp.Expr]]  # the signals at t0, then z(0)
    project: list[tuple[str, sp.Expr]] | None  # the law's state after the projection


def controller_items(loop: ClosedLoop) -> ControllerItems:
    """The controller's assignments of a sampled-data loop, each checked to use only its function's inputs."""
    params = set(_param_symbols(loop))
    refsyms = {sym for sym, _ in loop.ref_assignments}
    n, nz = loop.n, loop.n_z
    seen = params | refsyms | set(loop.symbols_of("plant", *CONTROLLER)) | {TIME}
    hidden = loop.sampled.truth_only
    signals = [(sym.name, e) for sym, e in loop.assignments if sym not in hidden]
    n_out = len(loop.outputs) - n  # the measured y are written by the fixed code
    outs = [(f"o[{i}]", o) for i, o in enumerate(loop.outputs[:n_out])]
    writes = loop.write_items()  # the adaptation gate's state: the control writes it (a repeated sample is the same)
    _check_inputs("ctrl", signals + outs + writes, seen)

    u = sp.Symbol("u", real=True)
    # u is the applied u here (bound from o); u_cmd is computed again only where a law's u_excess needs it
    skip = {"u"} if any(sym.name == "u_excess" for sym, _ in loop.assignments) else {"u", "u_cmd"}
    law_signals = [(sym.name, e) for sym, e in loop.assignments if sym.name not in skip and sym not in hidden]
    dzs = [(f"dz[{j}]", d) for j, d in enumerate(loop.derivatives[loop.part("law")])]
    _check_inputs("law_rate", law_signals + dzs, seen | {u})
    extra = []
    if loop.dz_extra is not None:
        extra = [(f"dz[{j}]", sp.sympify(e)) for j, e in enumerate(loop.dz_extra)]
        _check_inputs("the law's extra terms", extra, seen | {u} | {sp.Symbol(nm, real=True) for nm, _ in law_signals})

    init_items = [(sym.name, e) for sym, e in loop.init_assignments]
    z0s = [(f"y0[{n + j}]", z0) for j, z0 in enumerate(loop.z0[:nz])]
    _check_inputs("init_law", init_items + z0s, params | refsyms | set(loop.symbols_of("plant")) | {TIME})
    project = None
    if loop.project is not None:
        project = [(f"new{j}", e) for j, e in enumerate(loop.project)]
        _check_inputs("project", project, params | set(loop.symbols_of("plant", "law")) | {TIME})
    return ControllerItems(ctrl=signals + outs + writes, law_rate=law_signals + dzs, extra=extra,
                           init_law=init_items + z0s, project=project)  # fmt: skip


def sampled_source(loop: ClosedLoop, options: CodegenOptions = CodegenOptions()) -> str:
    """The ``sampled`` block: the sample program's stages (measure, start, actuate, remember), ctrl, law_rate,
    plant_rhs, plant_substeps and init_law (stubs for a continuous loop)."""
    if loop.sampled is None:
        return _STUBS
    params = set(_param_symbols(loop))
    refsyms = {sym for sym, _ in loop.ref_assignments}
    nz = loop.n_z
    items = controller_items(loop)
    out = []
    for name, args in (("measure", "k, ts, y, p, ym, mn"), ("start", "ts, y, p, ym"),
                       ("actuate", "ts, y, p, ym, o, mn")):  # fmt: skip
        out += ["", "", JIT, f"def {name}({args}):", *_stage_lines(loop, name)]
    out += ["", "", JIT, "def remember(y, mn):"]
    out += [f"    y[{memory_slot(loop, j)}] = mn[{j}]" for j in range(loop.n_m)] or ["    pass"]
    kept = _kept_outputs(loop, options)
    out += ["", "", JIT, "def ctrl(t, ym, y, p, rb, o):"] + _unpack(loop, refs=True, states=None)
    out += _bind_controller(loop, "y")
    writes = {t for t, _ in loop.write_items()}
    out += _assign_lines(items.ctrl, options.cse, None if kept is None else {f"o[{i}]" for i in kept} | writes)

    u = sp.Symbol("u", real=True)
    out += ["", "", JIT, "def law_rate(t, ym, y, p, rb, o, dz):"] + _unpack(loop, refs=True, states=None)
    out += _bind_controller(loop, "y") + [f"    u = o[{loop.sampled.columns['u']}]"]
    out += _assign_lines(items.law_rate, options.cse)
    out += [f"    {t} = {t} + ({code(e)})" for t, e in items.extra]

    plant_items = [(sym.name, e) for sym, e in loop.sampled.plant_items]
    dys = [(f"dy[{i}]", d) for i, d in enumerate(loop.sampled.plant_derivatives)]
    dys += [(f"dy[{i}]", sp.Integer(0)) for i in range(len(dys), loop.n_y)]
    plant_states = set(loop.symbols_of(*TRUTH))
    uses_refs = any(sp.sympify(e).free_symbols & refsyms for _, e in plant_items + dys)
    _check_inputs("plant_rhs", plant_items + dys,
                  params | plant_states | {TIME, u} | (refsyms if uses_refs else set()))  # fmt: skip
    out += ["", "", JIT, "def plant_rhs(t, y, u, p, rb, dy):"]
    if uses_refs:
        out.append("    refs(t, p, rb)")
    out += _unpack(loop, refs=uses_refs, states=None)
    out += [f"    {sym.name} = y[{i}]" for i, sym in enumerate(loop.states) if sym in plant_states]
    out += _assign_lines(plant_items + dys, options.cse)

    out += _substeps(loop)

    out += ["", "", JIT, "def init_law(t, ym, y0, p, rb):"] + _unpack(loop, refs=True, states=None)
    out += [f"    {sym.name} = ym[{i}]" for i, sym in enumerate(loop.symbols_of("plant"))]
    out += _assign_lines(items.init_law, cse=False)
    if nz == 0:
        out.append("    pass")
    return "\n".join(out) + "\n"


def _substeps(loop: ClosedLoop) -> list[str]:
    """plant_substeps: nsub RK4 steps of the truth with u held, over the plant's states only."""
    ranges: list[list[int]] = []
    for i in loop.indices(*TRUTH):  # runs of consecutive indices: one loop each
        if ranges and ranges[-1][1] == i:
            ranges[-1][1] = i + 1
        else:
            ranges.append([i, i + 1])
    lines = ["", "", JIT, "def plant_substeps(t, h, nsub, y, p, rb, o, K, yt):",
             '    """nsub classical RK4 steps of h from t with the applied u held (ZOH); the law and the memory do not '
             'move."""',
             f"    u = o[{loop.sampled.columns['u']}]", "    for j in range(NY):", "        yt[j] = y[j]",
             "    h2 = 0.5 * h", "    h6 = h / 6.0",
             "    for i in range(nsub):", "        tc = t + i * h"]  # fmt: skip

    def each(body):
        out = []
        for a, b in ranges:
            out += [f"        for j in range({a}, {b}):", f"            {body}"]
        return out

    lines += ["        plant_rhs(tc, y, u, p, rb, K[0])", *each("yt[j] = y[j] + h2 * K[0, j]"),
              "        plant_rhs(tc + h2, yt, u, p, rb, K[1])", *each("yt[j] = y[j] + h2 * K[1, j]"),
              "        plant_rhs(tc + h2, yt, u, p, rb, K[2])", *each("yt[j] = y[j] + h * K[2, j]"),
              "        plant_rhs(tc + h, yt, u, p, rb, K[3])",
              *each("y[j] = y[j] + h6 * (K[0, j] + 2.0 * K[1, j] + 2.0 * K[2, j] + K[3, j])")]  # fmt: skip
    return lines


def project_source(loop: ClosedLoop) -> str:
    """The ``project`` block: the law's state after its projection onto the box (a stub without one)."""
    if loop.project is None:
        return f"\n{JIT}\ndef project(t, x, y, p):\n    pass\n"
    slots = loop.indices("law")
    z = loop.symbols_of("law")
    items = [(f"new{j}", e) for j, e in enumerate(loop.project)]
    _check_inputs("project", items, set(_param_symbols(loop)) | set(loop.symbols_of("plant")) | set(z) | {TIME})
    lines = ["", JIT, "def project(t, x, y, p):", '    """The law\'s state after its projection onto the box."""']
    lines += [f"    {sym.name} = p[{i}]" for i, sym in enumerate(_param_symbols(loop))
              if any(sym in sp.sympify(e).free_symbols for e in loop.project)]  # fmt: skip
    lines += [f"    {sym.name} = x[{i}]" for i, sym in enumerate(loop.symbols_of("plant"))]
    lines += [f"    {sym.name} = y[{i}]" for i, sym in zip(slots, z)]
    lines += _assign_lines(items, cse=True)
    lines += [f"    y[{i}] = new{j}" for j, i in enumerate(slots)]
    return "\n".join(lines) + "\n"


def sampled_constants(loop: ClosedLoop) -> list[str]:
    """The sizes of the sampled-data fixed code: the order, the law's states and the program's memories; where
    the sample period and the substeps are in p."""
    ts = loop.offsets()["ctl_ts"][0] if loop.sampled is not None else 0
    return [f"N, NZ, NM = {loop.n}, {loop.n_z}, {loop.n_m}", f"TS_OFF = {ts}"]
