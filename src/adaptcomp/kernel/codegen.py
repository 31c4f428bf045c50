"""Turn a :class:`~adaptcomp.loop.ClosedLoop` and a method into the source of a numba module.

The module is ``kernel_template.py`` with its named blocks filled:

* ``constants``: the sizes (NY, NO, NR, NS, NRB) and the status codes of
  :class:`~adaptcomp.status.Status`;
* ``loop``: ``refs`` (x^d and x1d^(n) at a time t, into a buffer ``rb``), ``rhs``
  (y' = f(t, y, p) given ``rb``), ``rhs_out`` (y' and the recorded signals at once)
  and ``init`` (y(0) from x(0)), printed from the loop's expressions;
* ``step``: one step of an explicit Runge-Kutta method, unrolled from its Butcher
  tableau (:mod:`adaptcomp.integrators`);
* ``metrics``: the on-the-fly accumulation of every declared metric
  (:mod:`adaptcomp.metrics`), for the batched kernel.

Before anything is printed, every free symbol of every expression is checked to
be an input of the function it goes into (t, the states, the parameters, the
reference values and the signals computed before it).  With ``cse=True`` (the
default) common subexpressions of ``rhs``/``rhs_out`` are computed once
(``sympy.cse``).  The
source depends only on the structure, so its hash names the compiled kernel in
the disk cache.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction
from importlib import resources
from math import lcm

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from ..errors import ContractError
from ..expr import TIME
from ..settings import CodegenOptions
from ..status import Status
from .integrators import ButcherTableau
from .loop import CONTROLLER, TRUTH, ClosedLoop
from .metrics import OPTIONS, layout

JIT = "@njit(cache=True, error_model='numpy', nogil=True)"


class _Printer(PythonCodePrinter):
    """Python that numba compiles: math.* functions, every number a double literal."""

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Rational(self, expr):
        return repr(float(expr))

    def _print_Integer(self, expr):
        return str(int(expr)) if abs(int(expr)) < 2**53 else repr(float(expr))

    def _print_Half(self, expr):
        return "0.5"

    def _print_sign(self, expr):
        a = self._print(expr.args[0])
        return f"(0.0 if {a} == 0.0 else math.copysign(1.0, {a}))"

    def _print_Heaviside(self, expr):
        a = self._print(expr.args[0])
        at0 = self._print(expr.args[1]) if len(expr.args) > 1 else "0.5"
        return f"(1.0 if {a} > 0.0 else (0.0 if {a} < 0.0 else {at0}))"

    def _print_Interpolated(self, expr):
        t, off, m, hold = expr.args
        return f"sampled({self._print(t)}, p, {int(off)}, {int(m)}, {int(hold)})"

    def _print_Abs(self, expr):
        return f"abs({self._print(expr.args[0])})"

    def _print_Rint(self, expr):
        return f"np.rint({self._print(expr.args[0])})"

    def _print_Normal(self, expr):
        seed, run, k, ch = (self._print(a) for a in expr.args)
        return f"normal(int({seed}), int({run}), {k}, {ch})"

    def _print_Clip(self, expr):
        x, lo, hi = (self._print(a) for a in expr.args)
        return f"min(max({x}, {lo}), {hi})"

    def _print_NaN(self, expr):
        return "math.nan"

    def _print_Exp1(self, expr):
        return "math.e"

    def _print_Pi(self, expr):
        return "math.pi"


_PRINTER = _Printer({"fully_qualified_modules": True, "inline": True, "allow_unknown_functions": False})


def code(expr) -> str:
    """One expression as numba-compatible Python."""
    return _PRINTER.doprint(sp.sympify(expr))


# -- the loop block ------------------------------------------------------------------------


def _param_symbols(loop: ClosedLoop) -> list[sp.Symbol]:
    return [sym for b in loop.blocks for sym in b.symbols]


def _unpack(loop: ClosedLoop, *, refs: bool, states: str | None) -> list[str]:
    """Lines that bind the inputs of a function to their names: reference, state, parameters."""
    lines = []
    if refs:
        lines += [f"    {sym.name} = rb[{i}]" for i, (sym, _) in enumerate(loop.ref_assignments)]
    if states == "y":
        lines += [f"    {sym.name} = y[{i}]" for i, sym in enumerate(loop.states)]
    elif states == "x0":
        lines += [f"    {sym.name} = x0[{i}]" for i, sym in enumerate(loop.symbols_of("plant"))]
    lines += [f"    {sym.name} = p[{i}]" for i, sym in enumerate(_param_symbols(loop))]
    return lines


def _check_inputs(where: str, items: list[tuple[str, sp.Expr]], known: set[sp.Symbol]) -> None:
    """Every free symbol of each expression, in order, is an input or was assigned before it."""
    known = set(known)
    for target, expr in items:
        missing = sp.sympify(expr).free_symbols - known
        if missing:
            names = ", ".join(sorted(s.name for s in missing))
            raise ContractError(
                f"code generation, {where}: {target} = {sp.sstr(expr)} uses {names}, which is not an input of "
                "the generated function nor a signal computed before it"
            )
        known.add(sp.Symbol(target, real=True))


def assignments(items: list[tuple[str, sp.Expr]], cse: bool) -> list[tuple[str, sp.Expr]]:
    """``(target, expr)`` in order; with cse, shared subexpressions first become temporaries ``cse_<i>``.

    Each temporary goes just before the first expression that needs it (directly or through
    another).  The kernel's Python and the exported C (:mod:`adaptcomp.export`) print these
    same assignments, so that both compute the same operations in the same order.
    """
    if not cse:
        return [(t, sp.sympify(e)) for t, e in items]
    names = sp.numbered_symbols("cse_", real=True)
    repl, reduced = sp.cse([sp.sympify(e) for _, e in items], symbols=names, optimizations="basic")
    temps = {sym for sym, _ in repl}
    first: dict[sp.Symbol, int] = {}
    for j, e in enumerate(reduced):
        for sym in e.free_symbols & temps:
            first.setdefault(sym, j)
    for sym, e in reversed(repl):
        j = first.get(sym, len(reduced))
        for used in e.free_symbols & temps:
            first[used] = min(first.get(used, j), j)
    out: list[tuple[str, sp.Expr]] = []
    pending = list(repl)
    for j, ((target, _), e) in enumerate(zip(items, reduced)):
        now = [(s, v) for s, v in pending if first.get(s, len(reduced)) <= j]
        pending = [(s, v) for s, v in pending if first.get(s, len(reduced)) > j]
        out += [(s.name, v) for s, v in now]
        out.append((target, e))
    return out


def _assign_lines(items: list[tuple[str, sp.Expr]], cse: bool, roots: set[str] | None = None) -> list[str]:
    """``target = expr`` lines of :func:`assignments`; with ``roots``, only those that the targets (and symbol names)
    in roots need, directly or through others (a kernel specialised to some outputs: the same operations on
    what is left, so that what it computes is bit for bit the full kernel's)."""
    assigned = assignments(items, cse)
    if roots is not None:
        live, kept = set(roots), []
        for t, e in reversed(assigned):
            if t in live:
                kept.append((t, e))
                live |= {sym.name for sym in e.free_symbols}
        assigned = kept[::-1]
    return [f"    {t} = {code(e)}" for t, e in assigned]


def _kept_outputs(loop: ClosedLoop, options: CodegenOptions) -> set[int] | None:
    """The outputs a kernel specialised to ``options.metrics`` computes: those its metrics read, and those
    a sampled-data step reads (the command, the reference); None: every output."""
    if options.metrics is None:
        return None
    col = {name: i for i, name in enumerate(loop.output_names)}
    lay = layout(loop.n, loop.r, loop.has_V, frozenset(options.metrics))
    kept = {col[inst.spec.output.format(i=inst.index)] for inst in lay.instances
            if not (inst.spec.needs_V and not loop.has_V)}  # fmt: skip
    if loop.sampled is not None:
        kept |= {col["u"]} | {col[f"xd{i + 1}"] for i in range(loop.n)}
    return kept


def _extra_symbols(loop: ClosedLoop) -> set[str]:
    """The names the law's extra rate terms read (they are printed apart, after the assignments)."""
    return {sym.name for e in (loop.dz_extra or []) for sym in sp.sympify(e).free_symbols}


def _extra_lines(loop: ClosedLoop, array: str, first: int, known: set) -> list[str]:
    """``array[first + j] += term_j``: the law's extra rate terms (a leakage), added as they are, after the
    rest, so that common-subexpression elimination leaves the unmodified law's code untouched."""
    if loop.dz_extra is None:
        return []
    items = [(f"{array}[{first + j}]", e) for j, e in enumerate(loop.dz_extra)]
    _check_inputs("the law's extra terms", items, known)
    return [f"    {t} = {t} + ({code(e)})" for t, e in items]


def loop_source(loop: ClosedLoop, options: CodegenOptions = CodegenOptions()) -> str:
    """The ``loop`` block: refs, rhs, rhs_out and init."""
    params = set(_param_symbols(loop))
    refsyms = {sym for sym, _ in loop.ref_assignments}
    out: list[str] = []

    ref_items = [(sym.name, e) for sym, e in loop.ref_assignments]
    _check_inputs("refs", ref_items, params | {TIME})
    out += ["", JIT, "def refs(t, p, rb):"] + _unpack(loop, refs=False, states=None)
    out += _assign_lines(ref_items, cse=False)
    out += [f"    rb[{k}] = {sym.name}" for k, (sym, _) in enumerate(loop.ref_assignments)]

    signals = [(sym.name, e) for sym, e in loop.assignments]
    dys = [(f"dy[{i}]", d) for i, d in enumerate(loop.derivatives)]
    outs = [(f"o[{i}]", o) for i, o in enumerate(loop.outputs)]
    inputs = params | refsyms | set(loop.states) | {TIME}
    _check_inputs("rhs", signals + dys + outs, inputs)
    extra = _extra_lines(loop, "dy", loop.n, inputs | {sym for sym, _ in loop.assignments})
    kept = _kept_outputs(loop, options)
    roots = None if kept is None else {t for t, _ in dys} | {f"o[{i}]" for i in kept} | _extra_symbols(loop)
    for name, args, items, live in (
        ("rhs", "t, y, p, rb, dy", signals + dys, None),
        ("rhs_out", "t, y, p, rb, dy, o", signals + dys + outs, roots),
    ):
        out += ["", "", JIT, f"def {name}({args}):"] + _unpack(loop, refs=True, states="y")
        out += _assign_lines(items, options.cse, live) + extra

    init_items = [(sym.name, e) for sym, e in loop.init_assignments]
    y0s = [(f"y0[{loop.n + i}]", z0) for i, z0 in enumerate(loop.z0)]
    _check_inputs("init", init_items + y0s, params | refsyms | set(loop.symbols_of("plant")) | {TIME})
    out += ["", "", JIT, "def init(t, x0, p, rb, y0):"] + _unpack(loop, refs=True, states="x0")
    out += _assign_lines(init_items + y0s, cse=False)
    out += [f"    y0[{i}] = x0[{i}]" for i in range(loop.n)]
    if loop.project is not None:
        out.append("    project(t, x0, y0, p)")
    return "\n".join(out) + "\n"


# -- the sampled block ---------------------------------------------------------------------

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
    ``dz[j]`` (the law's rates), ``y0[n + j]`` (the law's initial state) and ``new<j>`` (its projection);
    the other targets are signals, named as their symbols."""

    ctrl: list[tuple[str, sp.Expr]]  # the signals, then every output but the measured y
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
    _check_inputs("ctrl", signals + outs, seen)

    u = sp.Symbol("u", real=True)
    law_signals = [(sym.name, e) for sym, e in loop.assignments if sym.name not in ("u", "u_cmd") and sym not in hidden]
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
    return ControllerItems(ctrl=signals + outs, law_rate=law_signals + dzs, extra=extra, init_law=init_items + z0s,
                           project=project)  # fmt: skip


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
    out += _assign_lines(items.ctrl, options.cse, None if kept is None else {f"o[{i}]" for i in kept})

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


# -- the step block ------------------------------------------------------------------------


def _combination(coeffs, stages: str) -> str | None:
    """dt * sum_j coeffs[j] K[j, :] as code, with a common denominator where the coefficients are rational
    (so that RK4's update reads (dt / 6.0) * (K[0, j] + 2.0 * K[1, j] + 2.0 * K[2, j] + K[3, j]))."""
    terms = [(j, c) for j, c in enumerate(coeffs) if c != 0]
    if not terms:
        return None
    fracs = [Fraction(c).limit_denominator(10**6) if not isinstance(c, Fraction) else c for _, c in terms]
    exact = all(float(f) == float(c) for f, (_, c) in zip(fracs, terms))
    den = lcm(*[f.denominator for f in fracs]) if exact else 1
    parts = []
    for (j, c), f in zip(terms, fracs):
        num = f * den if exact else c
        ref = f"K[{j}, {stages}]"
        if num == 1:
            parts.append(("+", ref))
        elif num == -1:
            parts.append(("-", ref))
        else:
            parts.append(("-" if num < 0 else "+", f"{float(abs(num))!r} * {ref}"))
    text = ("-" if parts[0][0] == "-" else "") + parts[0][1]
    for sign, p in parts[1:]:
        text += f" {sign} {p}"
    scale = "dt" if den == 1 else f"(dt / {float(den)!r})"
    return f"{scale} * ({text})" if len(parts) > 1 else f"{scale} * {text}"


def step_source(tableau: ButcherTableau, project: bool = False) -> tuple[str, int]:
    """The ``step`` block for an explicit method, and how many reference buffers it uses.

    RB[0] holds refs(t) on entry and refs(tn) on return; each other distinct stage
    time t + c dt gets a buffer of its own, filled once per step.
    """
    lines = ["", JIT, "def step(t, tn, dt, y, p, RB, K, yt, o):",
             f'    """One step of {tableau.name} ({tableau.description}), order {tableau.order}."""']  # fmt: skip
    buffers: dict[Fraction | float, int] = {}
    at_end = False
    for i in range(1, tableau.stages):
        c = tableau.c[i]
        if c == 0:
            rb, tc = "RB[0]", "t"
        elif c == 1:
            if not at_end:
                lines.append("    refs(tn, p, RB[0])")
                at_end = True
            rb, tc = "RB[0]", "tn"
        else:
            if c not in buffers:
                buffers[c] = len(buffers) + 1
                lines.append(f"    tc{buffers[c]} = t + {float(c)!r} * dt")
                lines.append(f"    refs(tc{buffers[c]}, p, RB[{buffers[c]}])")
            rb, tc = f"RB[{buffers[c]}]", f"tc{buffers[c]}"
        inc = _combination(tableau.a[i - 1], "j")
        lines += ["    for j in range(NY):", f"        yt[j] = y[j] + {inc}" if inc else "        yt[j] = y[j]"]
        lines.append(f"    rhs({tc}, yt, p, {rb}, K[{i}])")
    inc = _combination(tableau.b, "j")
    lines += ["    for j in range(NY):", f"        y[j] = y[j] + {inc}"]
    if project:  # the law's state back into its box after every step
        lines.append("    project(tn, y, y, p)")
    if not at_end:
        lines.append("    refs(tn, p, RB[0])")
    lines.append("    rhs_out(tn, y, p, RB[0], K[0], o)")
    return "\n".join(lines) + "\n", 1 + len(buffers)


# -- the metrics block -------------------------------------------------------------------------


def metrics_source(loop: ClosedLoop, keep: tuple[str, ...] | None = None) -> tuple[str, int]:
    """The ``metrics`` block: every declared metric (or those of ``keep`` and their inputs) accumulated on the
    fly; and the raw slot count."""
    lay = layout(loop.n, loop.r, loop.has_V, None if keep is None else frozenset(keep))
    col = {name: i for i, name in enumerate(loop.output_names)}
    offsets = loop.offsets()
    after = list(OPTIONS).index("after")
    ws, we = list(OPTIONS).index("window_start"), list(OPTIONS).index("window_end")
    flags = [f"    late = t >= opts[{after}] - 1e-12",
             f"    inwin = t >= opts[{ws}] - 1e-12 and t <= opts[{we}] + 1e-12",
             f"    intail = t >= opts[{list(OPTIONS).index('tail_start')}] - 1e-12"]  # fmt: skip
    start = ["", JIT, "def metrics_start(t, o, p, opts, raw):", *flags]
    step = ["", "", JIT, "def metrics_step(t, h, o, p, opts, raw):", *flags]
    for inst in lay.instances:
        if inst.spec.needs_V and not loop.has_V:
            continue
        out = inst.spec.output.format(i=inst.index)
        s = f"o[{col[out]}]"
        if inst.spec.minus:
            off, _ = offsets[inst.spec.minus]
            q = f"p[{off + inst.index - 1}]"
            s += f" - {q}"
            if inst.spec.relative:
                s = f"({s}) / (abs({q}) if {q} != 0.0 else 1.0)"
        for target, body in ((start, inst.accumulate.start_code(inst.slot)),
                             (step, inst.accumulate.step_code(inst.slot))):  # fmt: skip
            if body:
                target.append(f"    s = {s}  # {inst.name}")
                target += [f"    {line}" for line in body]
    return "\n".join(start + step) + "\n", max(lay.n_raw, 1)


# -- the module -----------------------------------------------------------------------------------

_BLOCK = re.compile(r"^# <<(\w+)\n.*?^# \1>>\n", re.S | re.M)


def template() -> str:
    """The text of ``kernel_template.py``."""
    return resources.files("adaptcomp.kernel").joinpath("kernel_template.py").read_text()


def fill(text: str, blocks: dict[str, str]) -> str:
    """Replace every named block of the template; each must be given, and each given must exist."""
    found = _BLOCK.findall(text)
    if sorted(found) != sorted(blocks):
        raise ContractError(f"the kernel template has the blocks {found}, the generator fills {sorted(blocks)}")
    return _BLOCK.sub(lambda m: f"# -- {m.group(1)} (generated)\n{blocks[m.group(1)]}\n", text)


def kernel_blocks(loop: ClosedLoop, tableau: ButcherTableau,
                  options: CodegenOptions = CodegenOptions()) -> dict[str, str]:  # fmt: skip
    """The generated blocks of a loop's kernel, by name: the numba module (:func:`adaptcomp.engine.source_of`) and the C
    backend (:mod:`adaptcomp.cbackend`) are made of these same blocks."""
    step, nrb = step_source(tableau, project=loop.project is not None)
    metrics, _ = metrics_source(loop, options.metrics)
    constants = "\n".join([
        f"NY = {loop.n_y}", f"NO = {len(loop.outputs)}", f"NR = {len(loop.ref_assignments)}",
        f"NS = {tableau.stages}", f"NRB = {nrb}", *[f"{s.name} = {int(s)}" for s in Status],
        *sampled_constants(loop),
    ])  # fmt: skip
    return {"constants": constants, "loop": loop_source(loop, options), "step": step,
            "sampled": sampled_source(loop, options), "project": project_source(loop), "metrics": metrics}  # fmt: skip
