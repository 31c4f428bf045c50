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
from fractions import Fraction
from importlib import resources
from math import lcm

import sympy as sp

from ..errors import ContractError
from ..expr import TIME
from ..settings import CodegenOptions
from ..status import Status
from .integrators import ButcherTableau
from .loop import ClosedLoop
from .metrics import OPTIONS, layout
from .printing import JIT, _assign_lines, _check_inputs, _kept_outputs, _param_symbols, _unpack, code
from .sampled_code import project_source, sampled_constants, sampled_source

# -- the loop block ------------------------------------------------------------------------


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
    writes = loop.write_items()  # the adaptation gate's state, written where the loop records (a step's end)
    inputs = params | refsyms | set(loop.states) | {TIME}
    _check_inputs("rhs", signals + dys + outs + writes, inputs)
    extra = _extra_lines(loop, "dy", loop.n, inputs | {sym for sym, _ in loop.assignments})
    kept = _kept_outputs(loop, options)
    roots = None if kept is None else ({t for t, _ in dys} | {f"o[{i}]" for i in kept} | _extra_symbols(loop)
                                       | {t for t, _ in writes})  # fmt: skip
    for name, args, items, live in (
        ("rhs", "t, y, p, rb, dy", signals + dys, None),
        ("rhs_out", "t, y, p, rb, dy, o", signals + dys + outs + writes, roots),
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
        if inst.spec.limit:  # |u| / u_max; 0 without the limit
            s = f"abs({s}) / p[{offsets[inst.spec.limit][0]}]" if inst.spec.limit in offsets else "0.0"
        elif inst.spec.minus:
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
