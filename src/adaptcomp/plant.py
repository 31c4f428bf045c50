"""The plant: a chain of n integrators with a linearly parameterized uncertainty.

    x1' = x2, ..., x_{n-1}' = x_n,   x_n' = u - theta^T phi(x)        (1)-(2)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import sympy as sp

from . import _validate as check
from .errors import FormulaError, InputError
from .expr import TIME, constant_symbols, parse, state_symbols


class Plant:
    """A plant of order n with r known basis functions phi(x) and a true theta.

    Parameters
    ----------
    order : int
        n >= 1, the number of integrators.
    basis : sequence of str
        The r >= 1 basis functions phi_i(x) as formulas over ``x1..xn`` and the
        named ``constants``, e.g. ``["sign(x2)", "x1", "x2"]``.
    theta : sequence of float
        The true parameter vector (r values).  The laws never see it; it is used
        to simulate the plant and to evaluate Lyapunov functions.
    constants : mapping of str to float, optional
        Named constants the basis may use; their values can change between runs
        without recompiling.

    Examples
    --------
    >>> plant = Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
    >>> plant.n, plant.r
    (2, 3)
    """

    def __init__(self, order: int, basis: Sequence[str], theta: Sequence[float],
                 constants: Mapping[str, float] | None = None):
        self.n = check.integer("order", order, minimum=1)
        if isinstance(basis, str) or not isinstance(basis, Sequence) or len(basis) == 0:
            raise InputError(f"basis must be a non-empty list of formulas such as ['sign(x2)', 'x1'], "
                             f"got {basis!r}", field="basis")
        self.basis = [str(b) if isinstance(b, str) else b for b in basis]
        self.r = len(self.basis)
        self.x = state_symbols(self.n)
        names = {f"x{i + 1}": s for i, s in enumerate(self.x)}
        self.constants = dict(constants or {})
        self.constant_symbols = constant_symbols(self.constants, field="constants",
                                                 reserved=set(names) | {"t"})
        symbols = {**names, **self.constant_symbols}
        self.phi: list[sp.Expr] = []
        for i, text in enumerate(self.basis):
            what = f"basis function {i + 1} (phi{i + 1})"
            try:
                expr = parse(text, symbols, what=what)
            except FormulaError as exc:
                if isinstance(text, str) and "'t'" in str(exc) and "unknown name" in str(exc):
                    raise FormulaError(f"{what} {text!r} uses the time t; a basis function may depend "
                                       f"only on the state x1..x{self.n} (and named constants)",
                                       formula=text, field=f"basis[{i}]") from None
                exc.field = f"basis[{i}]"
                raise
            self.phi.append(expr)
        self.theta = check.vector("theta", theta, self.r,
                                  what=f"one per basis function; the basis has {self.r}: {self.basis}")
        if TIME in set().union(*(p.free_symbols for p in self.phi)):
            raise InputError("a basis function may not depend on t")

    def _structure(self) -> tuple:
        return ("plant", self.n, tuple(self.basis), tuple(sorted(self.constant_symbols)))

    def with_theta(self, theta: Sequence[float]) -> "Plant":
        """The same plant with another true theta (no re-parsing, no recompiling)."""
        other = object.__new__(Plant)
        other.__dict__.update(self.__dict__)
        other.theta = check.vector("theta", theta, self.r, what="one per basis function")
        return other

    def __repr__(self) -> str:
        return (f"Plant(order={self.n}, basis={self.basis!r}, theta={self.theta.tolist()!r}"
                + (f", constants={self.constants!r}" if self.constants else "") + ")")
