"""The plant: a chain of n integrators with a linearly parameterized uncertainty.

    x1' = x2, ..., x_{n-1}' = x_n,   x_n' = u - theta^T phi(x) - f(x)        (1)-(2)

f(x) (``forces``, zero by default) is a known part of the truth that is not in
the compensator's model class: the laws never see it (``docs/math.md``, "Plant").
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp

from . import _validate as check
from .errors import FormulaError, InputError
from .expr import TIME, constant_symbols, parse, state_symbols

MAX_ORDER = 32
MAX_BASIS = 200


class Plant:
    """A plant of order n with r known basis functions phi(x) and a true theta.

    Parameters
    ----------
    order : int
        The number of integrators n, 1 <= n <= 32.
    basis : sequence of str
        The r >= 1 basis functions phi_i(x) as formulas over ``x1..xn`` and the
        named ``constants``, e.g. ``["sign(x2)", "x1", "x2"]``.
    theta : sequence of float
        The true parameter vector (r values).  The laws never see it; it is used
        to simulate the plant and to evaluate Lyapunov functions.
    constants : mapping of str to float, optional
        Named constants the basis and the forces may use; their values can change
        between runs without recompiling.
    forces : sequence of str, optional
        Further forces f_j(x) of the truth, outside the model theta^T phi(x):
        x_n' = u - theta^T phi(x) - sum_j f_j(x).  The laws do not know them, so a
        Lyapunov function of a law no longer has to decrease.
    names : sequence of str, optional
        A name (with its unit) for each parameter, e.g. ``["Coulomb [N]", "spring [N/m]"]``,
        used in legends and tables (``theta1..`` by default).

    Examples
    --------
    >>> plant = Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
    >>> plant.n, plant.r
    (2, 3)
    """

    def __init__(
        self,
        order: int,
        basis: Sequence[str],
        theta: Sequence[float],
        constants: Mapping[str, float] | None = None,
        forces: Sequence[str] | None = None,
        names: Sequence[str] | None = None,
    ):
        self.n = check.integer("order", order, minimum=1, maximum=MAX_ORDER)
        if isinstance(basis, str) or not isinstance(basis, Sequence) or len(basis) == 0:
            raise InputError(
                f"basis must be a non-empty list of formulas such as ['sign(x2)', 'x1'], got {check.show(basis)}",
                field="basis",
            )
        if len(basis) > MAX_BASIS:
            raise InputError(f"basis has {len(basis)} functions; at most {MAX_BASIS} are allowed", field="basis")
        self.basis = list(basis)
        self.r = len(self.basis)
        self.x = state_symbols(self.n)
        states = {f"x{i + 1}" for i in range(self.n)}
        self.constant_symbols = constant_symbols(constants, field="constants", reserved=states | {"t"})
        self.constants = dict(constants or {})
        self.phi: list[sp.Expr] = self._formulas("basis", self.basis, "basis function {i} (phi{i})")
        self.theta = check.vector(
            "theta", theta, self.r, what=f"one per basis function; the basis has {self.r}: {self.basis}"
        )
        if forces is not None and (isinstance(forces, str) or not isinstance(forces, Sequence)):
            raise InputError(
                f"forces must be a list of formulas such as ['0.1*x1'], got {check.show(forces)}", field="forces"
            )
        self.forces = None if forces is None else list(forces)
        self.force_exprs: list[sp.Expr] = self._formulas("forces", self.forces or [], "force {i}")
        self.names = None if names is None else _names(names, self.r)

    def _formulas(self, key: str, texts: list, what: str) -> list[sp.Expr]:
        symbols = {**{f"x{i + 1}": s for i, s in enumerate(self.x)}, **self.constant_symbols}
        out = []
        for i, text in enumerate(texts):
            label = what.format(i=i + 1)
            try:
                expr = parse(text, symbols, what=label)
            except FormulaError as exc:
                if isinstance(text, str) and "unknown name 't'" in str(exc):
                    raise FormulaError(
                        f"{label} {check.show(text)} uses the time t; it may depend only on the state x1..x{self.n} "
                        "(and named constants)",
                        formula=text,
                        field=f"{key}[{i}]",
                    ) from None
                exc.field = f"{key}[{i}]"
                raise
            if TIME in expr.free_symbols:  # pragma: no cover - the parser does not offer t here
                raise InputError(f"{label} may not depend on t", field=f"{key}[{i}]")
            out.append(expr)
        return out

    @property
    def parameter_names(self) -> list[str]:
        """The parameters' names for legends and tables: ``names``, or theta1..thetar."""
        return list(self.names) if self.names else [f"theta{i + 1}" for i in range(self.r)]

    # -- the protocol of a part of the loop ---------------------------------
    def structure(self) -> tuple:
        """What changes the compiled code: n, the formulas and the names of the constants."""
        return ("plant", self.n, tuple(self.basis), tuple(self.forces or ()), tuple(sorted(self.constant_symbols)))

    def parameters(self) -> dict[str, np.ndarray]:
        """The plant's numbers: theta first, then the constants (``plant_c_NAME``)."""
        return {"theta": self.theta, **{f"plant_c_{k}": np.array([float(v)]) for k, v in self.constants.items()}}

    def acceleration(self, u: sp.Expr, theta: Sequence[sp.Expr], phi: Sequence[sp.Expr], consts: Mapping) -> sp.Expr:
        """x_n' of (2) in the symbols of the loop (``consts`` maps constant symbols to parameters)."""
        f = sum((fj.subs(consts) for fj in self.force_exprs), sp.Integer(0))
        return u - sum(theta[i] * phi[i] for i in range(self.r)) - f

    def with_theta(self, theta: Sequence[float]) -> Plant:
        """The same plant with another true theta (no re-parsing, no recompiling)."""
        other = object.__new__(Plant)
        other.__dict__.update(self.__dict__)
        other.theta = check.vector("theta", theta, self.r, what="one per basis function")
        return other

    def __repr__(self) -> str:
        return (
            f"Plant(order={self.n}, basis={self.basis!r}, theta={self.theta.tolist()!r}"
            + (f", constants={self.constants!r}" if self.constants else "")
            + (f", forces={self.forces!r}" if self.forces else "")
            + (f", names={self.names!r}" if self.names else "")
            + ")"
        )


def _names(names, r: int) -> list[str]:
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise InputError(
            f"names must be a list of {r} texts, one per parameter, got {check.show(names)}", field="names"
        )
    for i, name in enumerate(names):
        if not isinstance(name, str) or not name.strip() or len(name) > 60:
            raise InputError(f"names[{i}] must be a non-empty text of at most 60 characters, got {check.show(name)}",
                             field=f"names[{i}]")  # fmt: skip
    if len(names) != r:
        raise InputError(f"names has {len(names)} texts but the basis has {r} functions", field="names")
    return list(names)
