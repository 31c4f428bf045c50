"""What an update law is: a small object that states its equations symbolically.

A law never sees x_n' or the true theta: it may use t, x, x^d, e, s = B^T P e,
phi(x), the applied control u and its own state z.  It states

* ``theta_hat``: the estimate as expressions of those signals and z;
* ``dz``: the derivative of its state z (which may use u and theta_hat);
* ``z0``: the initial state, from x(0), e(0), phi(0) and its settings;
* ``V``: its Lyapunov function from ``design/math.md`` (which may use the
  true theta, for checks only), or None.

Settings go in ``__init__`` and are validated there (scikit-learn style);
numeric settings are returned by :meth:`Law.parameters` so that a change of a
number never changes the generated code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from .. import _validate as check


@dataclass
class LawContext:
    """The signals a law may use, as sympy symbols, and a way to ask for parameters."""

    n: int
    r: int
    t: sp.Symbol
    x: list[sp.Symbol]
    xd: list[sp.Symbol]
    e: list[sp.Symbol]
    s: sp.Symbol
    phi: list[sp.Symbol]
    phi_expr: list[sp.Expr]          # phi as formulas in x, for derivations
    u: sp.Symbol
    theta_hat: list[sp.Symbol]       # the estimate's own symbols (for dz)
    theta: list[sp.Symbol]           # the true theta: for V only
    P: sp.Matrix
    _params: dict[str, np.ndarray] = field(default_factory=dict)
    _symbols: dict[str, sp.Matrix] = field(default_factory=dict)
    _states: list[tuple[str, int]] = field(default_factory=list)

    def param(self, name: str) -> sp.Matrix:
        """The symbols of the law's numeric parameter ``name`` (a column or a matrix)."""
        if name not in self._symbols:
            value = np.atleast_1d(self._params[name])
            shape = value.shape if value.ndim == 2 else (value.size, 1)
            syms = [[sp.Symbol(f"p_law_{name}_{i}_{j}" if shape[1] > 1 else f"p_law_{name}_{i}", real=True)
                     for j in range(shape[1])] for i in range(shape[0])]
            self._symbols[name] = sp.Matrix(syms)
        return self._symbols[name]

    def state(self, name: str, size: int) -> list[sp.Symbol]:
        """Declare ``size`` internal states of the law, named ``name1..``."""
        self._states.append((name, size))
        return [sp.Symbol(f"z_{name}{i + 1}", real=True) for i in range(size)]


@dataclass
class LawEquations:
    theta_hat: list[sp.Expr]
    dz: list[sp.Expr] = field(default_factory=list)
    z0: list[sp.Expr] = field(default_factory=list)
    V: sp.Expr | None = None
    V_text: str = ""                 # the V column of math.md, as text
    Vdot: str = ""                   # the V' column of math.md, as text
    derived: dict[str, Any] = field(default_factory=dict)


class Law:
    """Base class of update laws.  Subclasses set ``name`` and implement
    :meth:`parameters` and :meth:`equations`."""

    name: str = ""
    structural: tuple[str, ...] = ()     # settings that change the equations (not just numbers)
    applies_to: str = "any order n and any basis phi(x)"

    def __init__(self, theta_hat0=None):
        self.theta_hat0 = None if theta_hat0 is None else check.vector("theta_hat0", theta_hat0)

    # -- numbers -----------------------------------------------------------
    def initial_estimate(self, r: int) -> np.ndarray:
        if self.theta_hat0 is None:
            return np.zeros(r)
        if self.theta_hat0.size != r:
            raise check.InputError(f"theta_hat0 has {self.theta_hat0.size} values but the basis has "
                                   f"{r} functions", field="theta_hat0")
        return self.theta_hat0

    def parameters(self, plant) -> dict[str, np.ndarray]:
        """Numeric parameters, validated against the plant (r, n)."""
        return {"theta_hat0": self.initial_estimate(plant.r)}

    def check_plant(self, plant) -> None:
        """Raise an InputError if the law does not apply to this plant."""

    # -- equations ---------------------------------------------------------
    def equations(self, ctx: LawContext) -> LawEquations:  # pragma: no cover - abstract
        raise NotImplementedError

    def _structure(self) -> tuple:
        return (type(self).__module__, type(self).__qualname__) + tuple(
            getattr(self, k) for k in self.structural)

    def get_params(self) -> dict[str, Any]:
        return {k: v for k, v in vars(self).items() if not k.startswith("_")}

    def __repr__(self) -> str:
        def show(v):
            return v.tolist() if isinstance(v, np.ndarray) else v
        args = ", ".join(f"{k}={show(v)!r}" for k, v in self.get_params().items() if v is not None)
        return f"{type(self).__name__}({args})"


def column(values) -> sp.Matrix:
    return sp.Matrix(list(values))


def gain(ctx: LawContext, name: str, diagonal: bool) -> sp.Matrix:
    """A gain matrix parameter: r symbols on the diagonal when it is diagonal, r^2 otherwise,
    so that the generated code does no work for the zeros of a diagonal gain."""
    m = ctx.param(name)
    return sp.diag(*list(m)) if diagonal else m


def gain_values(G: np.ndarray, diagonal: bool) -> np.ndarray:
    return np.diag(G).copy() if diagonal else G
