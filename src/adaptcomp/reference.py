"""The reference trajectory x1d(t) and its derivatives, derived symbolically."""

from __future__ import annotations

from collections.abc import Mapping

import sympy as sp

from .errors import FormulaError
from .expr import TIME, constant_symbols, parse


class Reference:
    """A desired position x1d(t) given as a formula in t.

    The desired state x^d = [x1d, x1d', ..., x1d^(n-1)] and the feed-forward
    term x1d^(n) are exact symbolic derivatives of the formula.

    Parameters
    ----------
    formula : str
        x1d(t), e.g. ``"cos(t)"`` or ``"A*sin(w*t)"``.
    constants : mapping of str to float, optional
        Named constants of the formula (changeable without recompiling).

    Examples
    --------
    >>> Reference("cos(t)").derivatives(2)
    [cos(t), -sin(t), -cos(t)]
    """

    def __init__(self, formula: str, constants: Mapping[str, float] | None = None):
        self.formula = formula
        self.constants = dict(constants or {})
        self.constant_symbols = constant_symbols(self.constants, field="reference constants",
                                                 reserved={"t"})
        try:
            self.expr = parse(formula, {"t": TIME, **self.constant_symbols}, what="reference x1d(t)")
        except FormulaError as exc:
            if "unknown name 'x" in str(exc):
                raise FormulaError(f"reference x1d(t) {formula!r} may depend only on t and named "
                                   "constants, not on the state\n" + str(exc), formula=formula) from None
            raise

    def derivatives(self, n: int) -> list[sp.Expr]:
        """[x1d, x1d', ..., x1d^(n)]: n + 1 expressions in t."""
        out = [self.expr]
        for _ in range(n):
            out.append(sp.diff(out[-1], TIME))
        return out

    def _structure(self) -> tuple:
        return ("reference", self.formula, tuple(sorted(self.constant_symbols)))

    def __repr__(self) -> str:
        extra = f", constants={self.constants!r}" if self.constants else ""
        return f"Reference({self.formula!r}{extra})"
