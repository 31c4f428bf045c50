"""The plant: a chain of n integrators with a linearly parameterized uncertainty.

    x1' = x2, ..., x_{n-1}' = x_n,   x_n' = b u - theta^T phi(x) - f(x, t) - F(v, w) + d(t)     (1)-(2)

f (``forces``, zero by default), a friction model F with internal states w
(``friction``), an input gain b (1 by default) and a disturbance d(t) are parts of the
truth outside the compensator's model class: the laws never see them
(``docs/math.md``, "Plant"; ``docs/realism.md``).  Without them, and without a
separate :class:`~adaptcomp.model.Model`, the plant is the paper's: truth = model.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import FormulaError, InputError
from ..expr import TIME, constant_symbols, parse, state_symbols
from .friction import FrictionModel
from .reference import first_nonfinite, span_passed, span_to_check

MAX_ORDER = 32
MAX_BASIS = 200


class Plant:
    """A plant of order n with r known basis functions phi(x) and a true theta.

    Parameters
    ----------
    order : int
        The number of integrators n, 1 <= n <= 32.
    basis : sequence of str, optional
        The r >= 1 basis functions phi_i(x) as formulas over ``x1..xn`` and the
        named ``constants``, e.g. ``["sign(x2)", "x1", "x2"]``.
    theta : sequence of float, optional
        The true parameter vector (r values).  The laws never see it; it is used
        to simulate the plant and to evaluate Lyapunov functions.
    constants : mapping of str to float, optional
        Named constants the basis and the forces may use; their values can change
        between runs without recompiling.
    forces : sequence of str, optional
        Further forces f_j(x, t) of the truth, outside the model theta^T phi(x):
        x_n' = u - theta^T phi(x) - sum_j f_j(x).  The laws do not know them, so a
        Lyapunov function of a law no longer has to decrease.
    names : sequence of str, optional
        A name (with its unit) for each parameter, e.g. ``["Coulomb [N]", "spring [N/m]"]``,
        used in legends and tables (``theta1..`` by default).
    friction : adaptcomp.friction.FrictionModel, optional
        A friction model of the truth acting on the velocity x2 (Coulomb, Stribeck, LuGre
        with its bristle state, Karnopp), outside the model class: give the compensator's
        basis as a :class:`~adaptcomp.model.Model`.
    b : float, optional
        The true input gain, x_n' = b u - ... (1 by default; the laws assume 1).
    disturbance : str or float, optional
        A disturbance d(t), a formula in t and the constants (not the state: a force of the state is
        one of ``forces``), added to x_n'; it must be finite on the span of a run.

    Examples
    --------
    >>> plant = Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
    >>> plant.n, plant.r
    (2, 3)
    """

    def __init__(
        self,
        order: int,
        basis: Sequence[str] | None = None,
        theta: Sequence[float] | None = None,
        constants: Mapping[str, float] | None = None,
        forces: Sequence[str] | None = None,
        names: Sequence[str] | None = None,
        *,
        friction: FrictionModel | None = None,
        b: float | None = None,
        disturbance: str | None = None,
    ):
        self.n = check.integer("order", order, minimum=1, maximum=MAX_ORDER)
        if friction is not None and not isinstance(friction, FrictionModel):
            raise InputError(f"friction must be a model of adaptcomp.friction (Coulomb, Stribeck, LuGre, Karnopp), "
                             f"got {check.show(friction)}", field="friction")  # fmt: skip
        self.friction = friction
        self.b = None if b is None else check.real("b", b)
        if self.b == 0.0:
            raise InputError("b = 0: the input would not act on the plant; give the input gain b != 0", field="b")
        if basis is None and theta is None:
            basis, theta, self.has_basis = [], [], False
        else:
            self.has_basis = True
        if basis is not None and theta is None:
            raise InputError("theta is missing: give one true value per basis function", field="theta")
        if basis is None:
            raise InputError("basis is missing: theta was given without the basis functions it multiplies",
                             field="basis")  # fmt: skip
        if self.has_basis and (isinstance(basis, str) or not isinstance(basis, Sequence) or len(basis) == 0):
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
        self.force_exprs: list[sp.Expr] = self._formulas("forces", self.forces or [], "force {i}", time=True)
        if disturbance is not None and not isinstance(disturbance, str):
            disturbance = check.real("disturbance", disturbance)
        self.disturbance = None if disturbance is None else str(disturbance)
        self.disturbance_expr = (
            None
            if disturbance is None
            else self._formulas("disturbance", [self.disturbance], "disturbance d(t)", time=True, states=False)[0]
        )
        self.names = None if names is None else _names(names, self.r)

    def _formulas(self, key: str, texts: list, what: str, time: bool = False, states: bool = True) -> list[sp.Expr]:
        symbols = {**({f"x{i + 1}": s for i, s in enumerate(self.x)} if states else {}), **self.constant_symbols}
        if time:
            symbols["t"] = TIME
        out = []
        for i, text in enumerate(texts):
            label = what.format(i=i + 1)
            field = f"{key}[{i}]" if key != "disturbance" else key
            try:
                expr = parse(text, symbols, what=label)
            except FormulaError as exc:
                if isinstance(text, str) and "unknown name 't'" in str(exc):
                    raise FormulaError(
                        f"{label} {check.show(text)} uses the time t; it may depend only on the state x1..x{self.n} "
                        "(and named constants)",
                        formula=text,
                        field=field,
                    ) from None
                state = re.search(r"unknown name '(x\d+)'", str(exc)) if not states else None
                if isinstance(text, str) and state:
                    raise FormulaError(
                        f"{label} {check.show(text)} uses the state {state.group(1)}; d may depend only on the time t "
                        "(and named constants): a force of the state belongs in forces",
                        formula=text,
                        field=field,
                    ) from None
                exc.field = field
                raise
            out.append(expr)
        return out

    def check_span(self, t0: float, t_end: float, samples: int = 2001) -> None:
        """Refuse a disturbance d(t) that is not finite and real on [t0, t_end], as a reference is refused.

        d is evaluated at t0, at t_end and at ``samples`` points between (``log(t - 1)`` before t = 1,
        ``1/(t - 0.5)`` at t = 0.5 are bad inputs, found here rather than as a divergence of x1 or x2).

        Raises
        ------
        InputError
            On ``disturbance``, naming the first time where d is not finite.
        """
        if self.disturbance_expr is None:
            return
        todo = span_to_check(self, t0, t_end, samples)
        if todo is None:
            return
        values, key = todo
        t = first_nonfinite(self.disturbance_expr.subs(values), np.linspace(t0, t_end, samples))
        if t is not None:
            raise InputError(
                f"disturbance d(t) = {check.show(self.disturbance)} is not a finite real number at t = {t:.6g} "
                f"(checked on [{t0:g}, {t_end:g}], the span of the run); choose a disturbance defined there",
                field="disturbance",
            )
        span_passed(self, key)

    @property
    def is_ideal(self) -> bool:
        """Truth = the paper's model class: no friction model, input gain, disturbance or force in t."""
        return (self.friction is None and self.b is None and self.disturbance is None
                and not any(TIME in f.free_symbols for f in self.force_exprs))  # fmt: skip

    @property
    def velocity(self) -> sp.Symbol:
        """The velocity v a friction model acts on: x2 (x1 of a first-order plant)."""
        return self.x[min(1, self.n - 1)]

    @property
    def parameter_names(self) -> list[str]:
        """The parameters' names for legends and tables: ``names``, or theta1..thetar."""
        return list(self.names) if self.names else [f"theta{i + 1}" for i in range(self.r)]

    # -- the protocol of a part of the loop ---------------------------------
    def structure(self) -> tuple:
        """What changes the compiled code: n, the formulas and the names of the constants."""
        base = ("plant", self.n, tuple(self.basis), tuple(self.forces or ()), tuple(sorted(self.constant_symbols)))
        if self.is_ideal:
            return base
        return base + (None if self.friction is None else self.friction.structure(), self.b is not None,
                       self.disturbance)  # fmt: skip

    def parameters(self) -> dict[str, np.ndarray]:
        """The plant's numbers: theta first, then the constants (``plant_c_NAME``), friction and b."""
        out = {"theta": self.theta, **{f"plant_c_{k}": np.array([float(v)]) for k, v in self.constants.items()}}
        if self.friction is not None:
            out.update(self.friction.parameters())
        if self.b is not None:
            out["plant_b"] = np.array([self.b])
        return out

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
            + (f", friction={self.friction!r}" if self.friction is not None else "")
            + (f", b={self.b!r}" if self.b is not None else "")
            + (f", disturbance={self.disturbance!r}" if self.disturbance is not None else "")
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
