"""The reference trajectory x1d(t) and its derivatives, derived symbolically."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import sympy as sp

from .errors import FormulaError
from .expr import TIME, constant_symbols, parse


class Reference:
    """A desired position x1d(t) given as a formula in t.

    The desired state x^d = [x1d, x1d', ..., x1d^(n-1)] and the feed-forward
    term x1d^(n) are exact symbolic derivatives of the formula.

    Parameters
    ----------
    x1d : str
        The formula of x1d(t), e.g. ``"cos(t)"`` or ``"A*sin(w*t)"``.
    constants : mapping of str to float, optional
        Named constants of the formula (changeable without recompiling).

    Examples
    --------
    >>> Reference("cos(t)").derivatives(2)
    [cos(t), -sin(t), -cos(t)]
    """

    def __init__(self, x1d: str, constants: Mapping[str, float] | None = None):
        self.x1d = formula = x1d
        self.constants = dict(constants or {})
        self.constant_symbols = constant_symbols(self.constants, field="constants", reserved={"t"})
        try:
            self.expr = parse(formula, {"t": TIME, **self.constant_symbols}, what="reference x1d(t)")
        except FormulaError as exc:
            if "unknown name 'x" in str(exc):
                raise FormulaError(
                    f"reference x1d(t) {formula!r} may depend only on t and named "
                    "constants, not on the state\n" + str(exc),
                    formula=formula,
                    field="x1d",
                ) from None
            exc.field = "x1d"
            raise

    @property
    def formula(self) -> str:
        """The formula of x1d(t) (the setting ``x1d``)."""
        return self.x1d

    def derivatives(self, n: int) -> list[sp.Expr]:
        """[x1d, x1d', ..., x1d^(n)]: n + 1 expressions in t."""
        out = [self.expr]
        for _ in range(n):
            out.append(sp.diff(out[-1], TIME))
        return out

    def structure(self) -> tuple:
        """What changes the compiled code: the formula and the names of its constants."""
        return ("reference", self.formula, tuple(sorted(self.constant_symbols)))

    def parameters(self) -> dict[str, np.ndarray]:
        """The constants' values (``ref_c_NAME``)."""
        return {f"ref_c_{k}": np.array([float(v)]) for k, v in self.constants.items()}

    def __repr__(self) -> str:
        extra = f", constants={self.constants!r}" if self.constants else ""
        return f"Reference({self.formula!r}{extra})"
