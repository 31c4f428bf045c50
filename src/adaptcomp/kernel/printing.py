"""Printing the loop's expressions as the Python a numba kernel is made of (the C backend translates that
Python): the printer, the binding of a function's inputs, the check that every symbol is one, common
subexpressions, and what a kernel specialised to some metrics keeps."""

from __future__ import annotations

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from ..errors import ContractError
from ..settings import CodegenOptions
from .loop import ClosedLoop
from .metrics import layout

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
