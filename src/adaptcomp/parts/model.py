"""The compensator's model: the basis phi(x) the law assumes and a nominal theta to judge it by.

When the plant is the truth and differs from the model class (a LuGre plant compensated
with a Coulomb-viscous basis, say), the law is built from the :class:`Model`;
theta_tilde = theta_hat - nominal, and a law's V uses the nominal theta.  Without a
model, the plant's own basis is the model (truth = model, the paper's case).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from .. import _validate as check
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
    b : float, optional
        The compensator's nominal input gain b > 0: its model is x_n' = b u - theta^T phi(x), so u is the
        drive's command (a current, a torque) and not an acceleration.  The control is
        u = (x1d^(n) - k^T e + theta_hat^T phi) / b and the laws see b u where the model's u appears.
        None (the default) is b = 1, today's loop; b = 1 gives the same numbers bit for bit.
    units : mapping, optional
        The units of the states (``x``: n texts), of u (``u``: a text) and of theta (``theta``: r
        texts), e.g. ``{"x": ["rad", "rad/s"], "u": "A", "theta": ["rad/s^2", "1/s^2", "1/s"]}``; any of
        the three may be left out.  They are carried into ``adaptcomp check``, the result's info and
        files, and the exported C's comments and README.

    Examples
    --------
    >>> m = Model(basis=["sign(x2)", "x1", "x2"], nominal=[0.3, 0.1, 0.3])
    >>> m.r
    3
    """

    def __init__(self, basis: Sequence[str], nominal: Sequence[float],
                 constants: Mapping[str, float] | None = None, names: Sequence[str] | None = None,
                 b: float | None = None, units: Mapping[str, object] | None = None):  # fmt: skip
        self.basis, self.nominal, self.constants, self.names = basis, nominal, constants, names
        self.b = None if b is None else check.real("b", b)
        if self.b is not None and not self.b > 0:
            raise InputError(f"b must be > 0 (the compensator's nominal input gain: u acts on x_n with the sign the "
                             f"laws assume), got {self.b!r}; a negative gain is a sign of u to fix in the drive",
                             field="b")  # fmt: skip
        self._plants: dict[int, Plant] = {}
        self.view(MAX_ORDER)  # validates the formulas and the numbers now, where they were given
        self.units = _units(units, len(basis))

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
        return ("model", tuple(self.basis), tuple(sorted(self.constants or {})), self.b is not None)

    def check_order(self, n: int) -> None:
        """The units of x, if given, are one per state of an order-n plant."""
        xs = self.units.get("x")
        if xs is not None and len(xs) != n:
            raise InputError(f"units.x has {len(xs)} units but the plant has order {n} (x1..x{n})", field="units.x")

    def describe(self, n: int) -> list[str]:
        """What ``check``, the exported header and its README say of the input gain and the units (nothing
        without them), for an order-n plant."""
        out = []
        if self.b is not None:
            out.append(f"u is the drive's command: the model is x{n}' = b u - theta^T phi(x) with b = {self.b!r} "
                       "(model_b), so u = (x1d^(n) - k^T e + theta_hat^T phi) / b")  # fmt: skip
        if self.units:
            parts = []
            if "x" in self.units:
                parts.append("y: " + ", ".join(f"x{i + 1} [{v}]" for i, v in enumerate(self.units["x"])))
            if "u" in self.units:
                parts.append(f"u [{self.units['u']}]")
            if "theta" in self.units:
                parts.append("theta_hat: " + ", ".join(f"theta_hat{i + 1} [{v}]"
                                                       for i, v in enumerate(self.units["theta"])))  # fmt: skip
            out.append("units: " + "; ".join(parts))
        return out

    def __repr__(self) -> str:
        extra = (f", constants={self.constants!r}" if self.constants else "") + (
            f", names={self.names!r}" if self.names else "")  # fmt: skip
        extra += (f", b={self.b!r}" if self.b is not None else "") + (f", units={self.units!r}" if self.units else "")
        return f"Model(basis={list(self.basis)!r}, nominal={list(map(float, self.nominal))!r}{extra})"


UNIT_KEYS = ("x", "u", "theta")


def _units(units, r: int) -> dict:
    """units checked: a table of x (a list of texts), u (a text) and theta (r texts), each optional."""
    if units is None:
        return {}
    if not isinstance(units, Mapping):
        raise InputError(f"units must be a table of x, u and theta, e.g. {{u = \"A\"}}, got {check.show(units)}",
                         field="units")  # fmt: skip
    out: dict[str, object] = {}
    for key, value in units.items():
        if key not in UNIT_KEYS:
            raise InputError(f"units has no key {key!r}; the keys are x (the states'), u and theta",
                             field=f"units.{key}")  # fmt: skip
        if key == "u":
            if not isinstance(value, str):
                raise InputError(f"units.u must be a text such as \"A\" or \"N m\", got {check.show(value)}",
                                 field="units.u")  # fmt: skip
            out[key] = value
            continue
        texts = not isinstance(value, (str, bytes)) and isinstance(value, Sequence)
        if not texts or not all(isinstance(v, str) for v in value):
            raise InputError(f"units.{key} must be a list of texts, one per {'state' if key == 'x' else 'parameter'}, "
                             f"got {check.show(value)}", field=f"units.{key}")  # fmt: skip
        if key == "theta" and len(value) != r:
            raise InputError(f"units.theta has {len(value)} units but the basis has {r} functions",
                             field="units.theta")  # fmt: skip
        out[key] = list(value)
    return out
