"""The compensator's model: the basis phi(x) the law assumes and a nominal theta to judge it by.

When the plant is the truth and differs from the model class (a LuGre plant compensated
with a Coulomb-viscous basis, say), the law is built from the :class:`Model`;
theta_tilde = theta_hat - nominal, and a law's V uses the nominal theta.  Without a
model, the plant's own basis is the model (truth = model, the paper's case).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ..errors import InputError
from .plant import MAX_ORDER, Plant

__all__ = ["Model"]


class Model:
    """What the compensator assumes: a basis and the nominal theta of the truth in that basis.

    Parameters
    ----------
    basis : sequence of str
        The r basis functions phi_i(x) the law uses, e.g. ``["sign(x2)", "x1", "x2"]``.
    nominal : sequence of float
        The theta the estimate is compared with (theta_tilde = theta_hat - nominal),
        e.g. ``[Fc, k, sigma2]`` of a LuGre plant with a spring.
    constants : mapping of str to float, optional
        Named constants the basis uses.
    names : sequence of str, optional
        A name (with its unit) for each parameter, for legends and tables.

    Examples
    --------
    >>> m = Model(basis=["sign(x2)", "x1", "x2"], nominal=[0.3, 0.1, 0.3])
    >>> m.r
    3
    """

    def __init__(self, basis: Sequence[str], nominal: Sequence[float],
                 constants: Mapping[str, float] | None = None, names: Sequence[str] | None = None):  # fmt: skip
        self.basis, self.nominal, self.constants, self.names = basis, nominal, constants, names
        self._plants: dict[int, Plant] = {}
        self.view(MAX_ORDER)  # validates the formulas and the numbers now, where they were given

    @property
    def r(self) -> int:
        return len(self.basis)

    def view(self, order: int) -> Plant:
        """The model as the law sees the plant: a :class:`Plant` of this order with the model's basis."""
        plant = self._plants.get(order)
        if plant is None:
            try:
                plant = Plant(order=order, basis=self.basis, theta=self.nominal, constants=self.constants,
                              names=self.names)  # fmt: skip
            except InputError as exc:
                if exc.field is not None and (exc.field == "theta" or exc.field.startswith("theta[")):
                    exc.field = "nominal" + exc.field[len("theta") :]  # theta[0] is nominal[0]
                    exc.args = (str(exc).replace("theta", "nominal", 1),)
                raise
            self._plants[order] = plant
        return plant

    def structure(self) -> tuple:
        return ("model", tuple(self.basis), tuple(sorted(self.constants or {})))

    def __repr__(self) -> str:
        extra = (f", constants={self.constants!r}" if self.constants else "") + (
            f", names={self.names!r}" if self.names else "")  # fmt: skip
        return f"Model(basis={list(self.basis)!r}, nominal={list(map(float, self.nominal))!r}{extra})"
