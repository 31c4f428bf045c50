"""Turn a :class:`~adaptcomp.loop.ClosedLoop` into the source of a numba module.

The module has five generated functions -- ``refs`` (x^d and x1d^(n) at a time
t, into a small buffer ``rb``), ``rhs`` (y' = f(t, y, p) given ``rb``),
``outputs`` (the recorded signals), ``rhs_out`` (both at once) and ``init``
(y(0) from x(0)) -- and the
fixed-step integrators of :mod:`adaptcomp.integrators`, which call them.  The
reference depends on t alone, so the integrators evaluate it once per distinct
time (twice per RK4 step), not once per stage; and the signals recorded at the
end of a step come with the first stage of the next (``rhs_out``), so an RK4
step costs four evaluations of the loop, recording included.  The
source depends only on the loop's structure, so its hash names the compiled
kernel in the disk cache.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from .loop import ClosedLoop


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

    def _print_Abs(self, expr):
        return f"abs({self._print(expr.args[0])})"

    def _print_NaN(self, expr):
        return "math.nan"

    def _print_Exp1(self, expr):
        return "math.e"

    def _print_Pi(self, expr):
        return "math.pi"


_PRINTER = _Printer({"fully_qualified_modules": True, "inline": True, "allow_unknown_functions": False})


def _code(expr) -> str:
    return _PRINTER.doprint(sp.sympify(expr))


def _body(loop: ClosedLoop, assignments, *, with_states: bool) -> list[str]:
    lines = [f"    {sym.name} = rb[{i}]" for i, (sym, _) in enumerate(loop.ref_assignments)]
    for i, sym in enumerate(loop.states[:loop.n] if not with_states else loop.states):
        src = "x0" if not with_states else "y"
        lines.append(f"    {sym.name} = {src}[{i}]")
    i = 0
    for b in loop.blocks:
        for sym in b.symbols:
            lines.append(f"    {sym.name} = p[{i}]")
            i += 1
    for sym, expr in assignments:
        lines.append(f"    {sym.name} = {_code(expr)}")
    return lines


def module_source(loop: ClosedLoop, integrators: str, header: str) -> str:
    out = [header, "import math", "import numpy as np", "from numba import njit, prange", "",
           f"NY = {loop.n + loop.m}", f"NO = {len(loop.outputs)}", ""]
    opts = "cache=True, error_model='numpy', nogil=True"
    out.insert(6, f"NR = {len(loop.ref_assignments)}")
    # refs
    out.append(f"@njit({opts})")
    out.append("def refs(t, p, rb):")
    i = 0
    for b in loop.blocks:
        for sym in b.symbols:
            out.append(f"    {sym.name} = p[{i}]")
            i += 1
    for k, (sym, expr) in enumerate(loop.ref_assignments):
        out.append(f"    {sym.name} = {_code(expr)}")
        out.append(f"    rb[{k}] = {sym.name}")
    out.append("")
    # rhs
    out.append(f"@njit({opts})")
    out.append("def rhs(t, y, p, rb, dy):")
    out += _body(loop, loop.assignments, with_states=True)
    for i, d in enumerate(loop.derivatives):
        out.append(f"    dy[{i}] = {_code(d)}")
    out.append("")
    # rhs_out: the derivative and the recorded signals at one point, computed together
    out.append(f"@njit({opts})")
    out.append("def rhs_out(t, y, p, rb, dy, o):")
    out += _body(loop, loop.assignments, with_states=True)
    for i, d in enumerate(loop.derivatives):
        out.append(f"    dy[{i}] = {_code(d)}")
    for i, o in enumerate(loop.outputs):
        out.append(f"    o[{i}] = {_code(o)}")
    out.append("")
    # outputs
    out.append(f"@njit({opts})")
    out.append("def outputs(t, y, p, rb, o):")
    out += _body(loop, loop.assignments, with_states=True)
    for i, o in enumerate(loop.outputs):
        out.append(f"    o[{i}] = {_code(o)}")
    out.append("")
    # init
    out.append(f"@njit({opts})")
    out.append("def init(t, x0, p, rb, y0):")
    out += _body(loop, loop.init_assignments, with_states=False)
    for i in range(loop.n):
        out.append(f"    y0[{i}] = x0[{i}]")
    for i, z0 in enumerate(loop.z0):
        out.append(f"    y0[{loop.n + i}] = {_code(z0)}")
    out.append("")
    out.append(integrators)
    return "\n".join(out) + "\n"
