"""Where a law's Lyapunov proof does not hold: the search for non-smooth derived functions.

Huang's identity V' = -e^T Q e - 2 q (phi^T theta_tilde)^2 differentiates theta_hat_i = z_i - g_i(x)
along solutions with the chain rule, dg_i/dt = sum_j dg_i/dx_j x_j'. z' supplies dg_i/dx_n exactly (the
fundamental theorem of calculus), so x_n may switch freely; but the terms dg_i/dx_j x_{j+1}, j < n, need
every g_i continuously differentiable in x_1..x_{n-1}. Where a g_i jumps in such an x_j (basis sign(x2)
on a third-order plant: g = x3 sign(x2)), theta_hat jumps when the state crosses the surface and V rises
there; where only dg_i/dx_j jumps (a kink, |x1|), the identity is not proven on the surface.

:func:`nonsmooth` finds both symbolically: the functions of a formula that jump (sign, Heaviside, floor,
ceiling, frac, a Piecewise split by an inequality), in the formula or in its derivative in a given state
(a bend: Abs, Min, Max), whose argument names one of the given states.  A Piecewise split only by an
equality (sympy's ``Eq(x1, 0)`` branch of int_0^{x2} cos(x1 xi) dxi) is a removable case and is not
reported; one split by an inequality is reported as a jump even where its branches meet (conservative).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.core.relational import Relational

__all__ = ["ProofWarning", "Gap", "nonsmooth", "gaps"]

JUMPS = (sp.sign, sp.Heaviside, sp.floor, sp.ceiling, sp.frac, sp.DiracDelta)


class ProofWarning(UserWarning):
    """A law's Lyapunov identity does not hold everywhere for this plant: the message says where and why.

    Parameters
    ----------
    message : str
        The law, the derived function, the state it is not smooth in and the surface.
    """

    def __init__(self, message: str):
        super().__init__(message)


@dataclass(frozen=True)
class Gap:
    """One derived function that is not continuously differentiable in a state.

    ``function`` is its name (``g1``), ``state`` the state (``x2``), ``surface`` where (``x2 = 0``) and
    ``jumps`` whether the function itself is discontinuous there (else only its derivative is).
    """

    function: str
    state: str
    surface: str
    jumps: bool

    def __str__(self) -> str:
        what = "is discontinuous" if self.jumps else "is not continuously differentiable"
        return f"{self.function} {what} in {self.state} at {self.surface}"


def _switches(expr: sp.Expr) -> list[tuple[sp.Expr, str]]:
    """The arguments of expr's jumps and the surfaces where expr is discontinuous ("x2 = 0").

    A kink (Abs, Min, Max) is not a jump of expr; it is one of its derivative (sign, Heaviside).
    """
    out = []
    for atom in expr.atoms(*JUMPS):
        arg = atom.args[0]
        integer = isinstance(atom, (sp.floor, sp.ceiling, sp.frac))
        out.append((arg, f"every integer value of {sp.sstr(arg)}" if integer else f"{sp.sstr(arg)} = 0"))
    for pw in expr.atoms(sp.Piecewise):
        for _, cond in pw.args:
            if isinstance(cond, sp.Basic) and cond not in (sp.true, sp.false):
                rels = [cond] if isinstance(cond, Relational) else cond.atoms(Relational)
                splits = [r for r in rels if not isinstance(r, (sp.Eq, sp.Ne))]
                out += [(r.lhs - r.rhs, f"{sp.sstr(r.lhs)} = {sp.sstr(r.rhs)}") for r in splits]
    return out


def nonsmooth(expr: sp.Expr, states: list[sp.Symbol], name: str) -> list[Gap]:
    """Where expr, or its derivative in one of ``states``, switches with one of ``states``.

    Parameters
    ----------
    expr : sympy.Expr
        A derived function (Huang's g_i).
    states : list of sympy.Symbol
        The states it must be continuously differentiable in (x_1..x_{n-1}).
    name : str
        The function's name, for the report.

    Returns
    -------
    list of Gap
        One per state and surface, jumps first; empty where expr is smooth in every state given.

    Examples
    --------
    >>> x1, x2, x3 = sp.symbols("x1:4", real=True)
    >>> [str(g) for g in nonsmooth(x3 * sp.sign(x2), [x1, x2], "g1")]
    ['g1 is discontinuous in x2 at x2 = 0']
    >>> nonsmooth(sp.Abs(x2) + x1 * x2, [x1], "g1")
    []
    """
    found: dict[tuple[str, str], Gap] = {}
    candidates = [(*sw, True) for sw in _switches(expr)]
    for x in states:  # a kink of expr: its derivative jumps (expr itself may be continuous)
        candidates += [(*sw, False) for sw in _switches(sp.diff(expr, x))]
    for arg, surface, jump in candidates:
        for x in states:
            if x in arg.free_symbols:
                key = (str(x), surface)
                gap = Gap(name, str(x), surface, jump)
                if key not in found or (jump and not found[key].jumps):
                    found[key] = gap
    return sorted(found.values(), key=lambda g: (not g.jumps, g.state, g.surface))


def gaps(functions: dict[str, sp.Expr], states: list[sp.Symbol]) -> list[Gap]:
    """:func:`nonsmooth` of each named function, in order."""
    return [gap for name, f in functions.items() for gap in nonsmooth(f, states, name)]
