"""The discrete controller as C: the expressions of the simulation kernel, printed by sympy's C printer.

:func:`export_c` prints the controller of a sampled-data loop -- the same
:class:`~adaptcomp.loop.ClosedLoop` and the same assignments
(:func:`adaptcomp.kernel.sampled_code.controller_items`, common subexpressions included) as the
numba kernel that :func:`adaptcomp.simulate` and :class:`adaptcomp.Controller` run -- as
C99 with no dynamic memory, no mutable globals and only ``<math.h>``, ``<stdint.h>`` and
``<stddef.h>``: a parameter struct and a state struct that the caller owns, ``reset`` from the
first measurement and ``step`` once per sample.  The measurement, the actuator and the memory are the sample
program's stages (:mod:`adaptcomp.kernel.program`), printed by :mod:`adaptcomp.deploy.cprint`; the skeleton of
``reset`` and ``step`` (:mod:`adaptcomp.deploy.cfiles`) is ``kernel_template.py``'s
``ctl_reset``/``ctl_step`` and names no feature.

``precision="float"`` prints single-precision literals and functions (``sinf``, ``1.0F``)
for an FPU like a Cortex-M4F.  ``example_main.c`` closes the loop around the scenario's
plant (its truth, integrated in double by RK4 substeps with u held) and prints u and
theta_hat.
"""

from __future__ import annotations

import ctypes
import dataclasses

import sympy as sp

from .. import _validate as check
from ..errors import InputError, NotApplicable
from ..expr import TIME
from ..kernel.loop import ClosedLoop
from ..kernel.printing import assignments
from ..kernel.sampled_code import controller_items
from .cfiles import CExport, _example, _header, _readme, _source
from .cprint import _c_lines, _CPrinter, _Emitter, _program_functions, _prune
from .cstate import layout_id

__all__ = ["CExport", "export_c", "export_scenario", "ctypes_structs", "PRECISIONS"]

PRECISIONS = ("double", "float")
MAX_PREFIX = 64  # characters of a prefix: it starts every C name and the files' names


def _field_of(name: str) -> str:
    return "ts" if name == "ctl_ts" else name


_DOC = {
    "k": "the gains k1..kn: u = x1d^(n) - k^T e + theta_hat^T phi(y)",
    "P": "the Lyapunov matrix P (row-major), A^T P + P A = -Q; s = B^T P e uses its last row",
    "theta": "the nominal theta of the model (theta_tilde = theta_hat - theta)",
    "act_u_max": "the saturation level u_max: |u| <= u_max",
    "ts": "the sample period Ts [s] (the law's Euler step, the velocity difference, the rate limit)",
    "adapt": "1: the law adapts; 0: theta_hat is held from the next sample on (z[NZ_LAW..] hold it), and back at 1 "
    "the law's state is re-seated at it, so theta_hat continues without a jump",
}


def _doc(name: str, loop: ClosedLoop) -> str:
    if name in _DOC:
        return _DOC[name]
    if name in loop.sampled.program.docs:
        return loop.sampled.program.docs[name]
    if name.startswith("law_"):
        return f"the law's {name[4:]} ({loop.law_name})"
    for pre, what in (("ref_c_", "the reference's constant"), ("plant_c_", "the basis' constant"),
                      ("model_c_", "the model's constant")):  # fmt: skip
        if name.startswith(pre):
            return f"{what} {name[len(pre) :]}"
    return name


def check_prefix(prefix) -> None:
    """A C identifier short enough to start every C name and file name."""
    if not isinstance(prefix, str) or not prefix.replace("_", "a").isalnum() or not prefix.isascii() or \
            prefix[:1].isdigit():  # fmt: skip
        raise InputError(f"prefix must be a C identifier (letters, digits and _, not starting with a digit), got "
                         f"{check.show(prefix)}", field="prefix")  # fmt: skip
    if len(prefix) > MAX_PREFIX:
        raise InputError(f"prefix is {len(prefix)} characters long; it starts every C name and file name, and holds "
                         f"at most {MAX_PREFIX}", field="prefix")  # fmt: skip


def export_c(control, law, reference=None, *, model, ts: float, delay: bool = False, actuator=None,
             velocity: str = "measured", tau: float | None = None, sensors=None, precision: str = "double",
             prefix: str = "fc_",
             example: dict | None = None) -> CExport:  # fmt: skip
    """The C files of a discrete controller (the arguments of :class:`adaptcomp.Controller`).

    Parameters
    ----------
    precision : {"double", "float"}
        The C type of every number (``fc_real``), its literals and its math functions.
    prefix : str
        The prefix of every C name and file (a C identifier, e.g. ``"fc_"``).
    example : dict, optional
        The closed loop of ``example_main.c``: the plant's loop, parameter vector, x0, t_end,
        substeps and reference (:func:`export_scenario` fills it); without it no example is written.

    Returns
    -------
    CExport
        ``files`` holds ``<prefix>controller.h``, ``<prefix>controller.c`` (and ``example_main.c``,
        ``README.md`` with an example).
    """
    from .controller import controller_loop

    if precision not in PRECISIONS:
        raise InputError(f"precision must be 'double' or 'float', got {check.show(precision)}", field="precision")
    check_prefix(prefix)
    (loop, values), realism = controller_loop(control, law, reference, model, ts=ts, delay=delay, actuator=actuator,
                                              velocity=velocity, tau=tau, sensors=sensors)  # fmt: skip
    pr = _CPrinter(precision == "float")
    P = prefix
    n, nz, r = loop.n, loop.n_z, loop.r
    p_vec = loop.pack(values)
    fields: dict[sp.Symbol, str] = {}
    offsets = loop.offsets()
    for b in loop.blocks:
        f = _field_of(b.name)
        for i, sym in enumerate(b.symbols):
            fields[sym] = "p->ts" if f == "ts" else f"p->{f}[{i}]"
    em = _Emitter(loop, pr, P, fields)
    items = controller_items(loop)
    col = {name: i for i, name in enumerate(loop.output_names)}
    R = "fc_real"

    # ctrl: theta_hat, u (saturated) and u_cmd from ym, z and rb
    outs = {f"o[{col[f'theta_hat{j + 1}']}]": f"th[{j}]" for j in range(r)}
    outs[f"o[{col['u']}]"] = "*out_u"
    if "u_cmd" in col:
        outs[f"o[{col['u_cmd']}]"] = "*out_ucmd"
    outs.update({t: f"z[{int(t[2:-1]) - n}]" for t, _ in loop.write_items()})  # the adaptation gate's state
    ctrl = _prune(assignments(items.ctrl, cse=True), set(outs))
    fn_ctrl = [
        f"static void {P}ctrl(const {P}params *p, {R} t, const {R} *ym, {R} *z, const {R} *rb, "
        f"{R} *th, {R} *out_u, {R} *out_ucmd)",
        "{",
        "    (void)p; (void)t; (void)ym; (void)z; (void)rb;",
    ]
    fn_ctrl += em.body(ctrl, outs, set())
    if "u_cmd" not in col:
        fn_ctrl.append("    *out_ucmd = *out_u;")
    fn_ctrl.append("}")

    # law_rate: z' at the sample, given the applied u
    dzt = {f"dz[{j}]": f"dz[{j}]" for j in range(nz)}
    extra_needed = set()
    for _, e in items.extra:
        extra_needed |= {s.name for s in e.free_symbols}
    rate = _prune(assignments(items.law_rate, cse=True), set(dzt) | extra_needed)
    fn_law = [
        f"static void {P}law_rate(const {P}params *p, {R} t, const {R} *ym, const {R} *z, {R} u, "
        f"const {R} *rb, {R} *dz)",
        "{",
        "    (void)p; (void)t; (void)ym; (void)z; (void)u; (void)rb; (void)dz;",
    ]
    extra = {f"extra_{j}": f"dz[{j}] = dz[{j}] + ({{}})" for j in range(len(items.extra))}
    fn_law += em.body(rate + [(f"extra_{j}", e) for j, (_, e) in enumerate(items.extra)], {**dzt, **extra}, {"u"})
    fn_law.append("}")

    # init_law: z(0) from the first measurement
    zt = {f"y0[{n + j}]": f"z[{j}]" for j in range(nz)}
    init = _prune(assignments(items.init_law, cse=False), set(zt))
    fn_init = [f"static void {P}init_law(const {P}params *p, {R} t, const {R} *ym, const {R} *rb, {R} *z)", "{",
               "    (void)p; (void)t; (void)ym; (void)rb; (void)z;"]  # fmt: skip
    fn_init += em.body(init, zt, set()) + ["}"]

    fn_proj = []
    if items.project is not None:
        pt = {f"new{j}": f"const {R} new{j}" for j in range(nz)}
        proj = assignments(items.project, cse=True)
        fn_proj = [f"static void {P}project(const {P}params *p, const {R} *ym, {R} *z)", "{",
                   "    (void)p; (void)ym;"]  # fmt: skip
        fn_proj += em.body(proj, pt, set())
        fn_proj += [f"    z[{j}] = new{j};" for j in range(nz)] + ["}"]

    generated = reference is not None
    fn_ref = []
    if generated:
        refs = [(sym.name, sp.sympify(e)) for sym, e in loop.ref_assignments]
        rt = {sym.name: f"rb[{k}]" for k, (sym, _) in enumerate(loop.ref_assignments)}
        saved = {s: em.bind.pop(s) for s, _ in loop.ref_assignments}
        # in double whatever the precision, at the controller's double clock (fc_controller.h, "Time")
        rt = {name: f"{target} = ({R})({{}})" for name, target in rt.items()}
        why = "a discrete controller does not have (a state of the plant or of a reference model)"
        lines, used = _c_lines(refs, rt, em.bind, _CPrinter(False), "double", {TIME.name}, why)
        em.used_params |= used & set(em.fields)
        fn_ref = [f"void {P}reference(const {P}params *p, double t, {R} *rb)", "{", "    (void)p; (void)t;"]
        fn_ref += lines + ["}"]
        em.bind.update(saved)

    fn_prog = _program_functions(loop, pr, P, em)
    used_blocks = {"ctl_ts"}
    sym_block = {sym: b.name for b in loop.blocks for sym in b.symbols}
    used_blocks |= {sym_block[s] for s in em.used_params}
    params = []
    for b in loop.blocks:
        if b.name in used_blocks:
            off, size = offsets[b.name]
            vals = p_vec[off : off + size].tolist()
            if b.name == "ctl_ts":
                size, vals = 1, vals[:1]
            params.append((_field_of(b.name), size, vals, _doc(_field_of(b.name), loop)))
    prog = loop.sampled.program
    read = {sym for _, e in prog.measure for sym in e.free_symbols}
    notes = [f"y[{i}] is not read: the sensors compute x{i + 1} ({realism.sensors!r})"
             for i, x in enumerate(prog.x) if x not in read]  # fmt: skip
    notes.append(f"{'; '.join(repr(x) for x in (realism.controller, realism.actuator) if x is not None)}: the laws "
                 "see the applied u")  # fmt: skip
    notes += [] if realism.model is None else realism.model.describe(n)
    ex = CExport(prefix=P, precision=precision, n=n, r=r, n_z=nz, n_law=nz if loop.gate is None else loop.gate.own,
                 ts=realism.controller.ts,
                 generated_reference=generated, params=params, state_names=loop.names_of("law"),
                 memories=[(m.name, m.doc) for m in prog.memories], notes=notes,
                 u_memories=[m.name for m in prog.memories if m.holds_u],
                 project_call=f"{P}project(p, ym, w.z);" if fn_proj else "")  # fmt: skip
    ex.derived = list(em.derived)
    ex.layout = layout_id(ex, loop.structure)
    ex.Q = control.Q.tolist()
    header = _header(ex, loop)
    source = _source(ex, loop, pr, fn_ctrl, fn_law, fn_init, fn_proj, fn_ref, fn_prog)
    ex.files[f"{P}controller.h"] = header
    ex.files[f"{P}controller.c"] = source
    if example is not None:
        ex.files["example_main.c"] = _example(ex, pr, **example)
        ex.files["README.md"] = _readme(ex, example)
    return ex


# -- from a scenario -------------------------------------------------------------------------------


def export_scenario(scenario, law: str | None = None, *, ts: float | None = None, precision: str = "double",
                    prefix: str = "fc_", reference: str = "generated",
                    every: int | None = None) -> CExport:  # fmt: skip
    """The C files of one law of a scenario, with ``example_main.c`` around the scenario's plant.

    ``ts`` defaults to the scenario's ``[controller] ts``; it must divide the run's span
    ``t_end - t0``.  ``reference``: ``"generated"`` (x1d(t) and its derivatives printed as C)
    or ``"input"`` (the caller passes them at each step).
    """
    from ..kernel.loop import assemble_with_values
    from ..parts.reference import Reference
    from ..parts.sampled import Sampled
    from ..settings import steps_of
    from .controller import pick_law, scenario_settings

    spec = pick_law(scenario, law)
    if reference not in ("generated", "input"):
        raise InputError(f"reference must be 'generated' or 'input', got {check.show(reference)}", field="reference")
    model_ref = not isinstance(scenario.reference, Reference)
    if model_ref and reference == "generated":
        raise NotApplicable(f"{scenario.file}: the reference is a reference model, which is not a formula the "
                            "controller can generate: export with reference = 'input' (--reference input), and the "
                            "drive's trajectory generator, or the reference model's own block (<prefix>refmodel.c, "
                            "written beside the controller), gives x^d and x1d^(n) at each sample",
                            field="reference")  # fmt: skip
    settings = scenario_settings(scenario, ts)
    ts = settings["ts"]
    sim = scenario.simulation
    span = sim.t_end - sim.t0
    try:
        samples = steps_of(sim.t_end, ts, sim.t0)
    except InputError:
        m = span / ts
        raise InputError(f"Ts = {ts!r} does not divide the scenario's span t_end - t0 = {span!r} s "
                         f"({m:.6g} samples); choose Ts = span / N, e.g. {span / max(1, round(m)):.6g}",
                         field="ts") from None  # fmt: skip
    rz = scenario.realism
    substeps = rz.controller.substeps if rz.controller is not None else 1
    # the example's plant: the scenario's truth under this controller, measured by the scenario's sensors (their
    # noise, seeded as the run's, and their quantization; the velocity estimator is the controller's)
    truth = dataclasses.replace(rz, controller=Sampled(ts=ts, substeps=substeps, delay=settings["delay"]),
                                sensors=_sensed(rz.sensors), chosen=None)  # fmt: skip
    loop, values = assemble_with_values(scenario.plant, scenario.control, spec.law, scenario.reference, truth)
    example = {"loop": loop, "p": loop.pack(values), "x0": scenario.x0, "t_end": span, "substeps": substeps,
               "every": every or max(1, samples // 100), "refmodel": model_ref}  # fmt: skip
    ex = export_c(
        scenario.control,
        spec.law,
        scenario.reference if reference == "generated" else None,
        **settings,
        precision=precision,
        prefix=prefix,
        example=example,
    )
    if model_ref:  # the reference model as a block of its own, for a drive without a trajectory generator
        from .crefmodel import refmodel_files

        ex.files.update(refmodel_files(loop, example["p"], prefix=prefix, ts=ts, substeps=substeps))
    return ex


def _sensed(sensors):
    """The scenario's sensors as the example's plant side applies them: the noise and the encoder, with every
    channel measured (the controller estimates the velocity); None where they add neither."""
    from ..parts.sensors import Sensors

    if sensors is None or (sensors.noise is None and not sensors.quantize):
        return None
    return Sensors(noise=sensors.noise, seed=sensors.seed, run=sensors.run, quantize=sensors.quantize)


def ctypes_structs(ex: CExport):
    """ctypes Structures of the exported ``params`` and ``state`` (for driving the compiled C from Python)."""
    real_t = ctypes.c_float if ex.precision == "float" else ctypes.c_double

    class Params(ctypes.Structure):
        _fields_ = [(f, real_t if (f == "ts" and size == 1) else real_t * size) for f, size, _, _ in ex.params]

    class State(ctypes.Structure):
        _fields_ = [("z", real_t * max(ex.n_z, 1)), ("theta_hat", real_t * ex.r), ("u", real_t), ("u_cmd", real_t),
                    *[(name, real_t) for name, _ in ex.memories],
                    *[f for name, m in ex.derived for f in ((f"d_{name}", real_t), (f"d_{name}_of", real_t * m))],
                    ("t0", ctypes.c_double), ("k", ctypes.c_uint32),
                    ("wraps", ctypes.c_uint32)]  # fmt: skip

    return Params, State
