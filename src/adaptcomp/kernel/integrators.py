"""The fixed-step integrators: explicit Runge-Kutta methods given as Butcher tableaux.

A method is data, not code: :class:`ButcherTableau` holds ``c``, ``a`` and ``b``
(as exact fractions where they are rational), is checked when it is made, and
:func:`adaptcomp.codegen.step_source` unrolls it into the ``step`` function of a
kernel module.  The kernel (``kernel_template.py``) calls ``step`` and knows no
method.  Adding a method is one entry in :data:`METHODS`.

What every generated step keeps (the template's invariant): the first stage is
f(t, y) computed at the end of the previous step together with the recorded
signals (``rhs_out``), so an s-stage step costs s evaluations of the loop,
recording included; and the reference is evaluated once per distinct time of a
step, not once per stage.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from .._validate import show
from ..errors import ContractError, InputError

Number = Fraction | float


@dataclass(frozen=True)
class ButcherTableau:
    """An explicit Runge-Kutta method: y_{k+1} = y_k + dt sum_i b_i k_i, k_i = f(t + c_i dt, y + dt sum_j a_ij k_j).

    ``a`` lists the rows below the diagonal (row i has i entries), so the first
    stage is always f(t, y).
    """

    name: str
    order: int
    c: tuple[Number, ...]
    a: tuple[tuple[Number, ...], ...]
    b: tuple[Number, ...]
    description: str = ""

    def __post_init__(self):
        s = len(self.b)
        where = f"the Butcher tableau of {self.name!r}"
        if len(self.c) != s or len(self.a) != s - 1 or any(len(row) != i + 1 for i, row in enumerate(self.a)):
            raise ContractError(f"{where}: c needs {s} entries and a needs rows of 1..{s - 1} entries")
        if self.c[0] != 0:
            raise ContractError(f"{where}: an explicit method starts with c_1 = 0, got {self.c[0]}")
        for i, row in enumerate(self.a):
            if abs(float(sum(row)) - float(self.c[i + 1])) > 1e-14:
                raise ContractError(
                    f"{where}: row {i + 2} of a sums to {float(sum(row))}, not c_{i + 2} = {self.c[i + 1]}"
                )
        if abs(float(sum(self.b)) - 1.0) > 1e-14:
            raise ContractError(f"{where}: the weights b sum to {float(sum(self.b))}, not 1")
        seen_end = False
        for ci in self.c[1:]:
            seen_end = seen_end or ci == 1
            if ci == 0 and seen_end:
                raise ContractError(f"{where}: a stage at c = 0 after one at c = 1 is not supported")

    @property
    def stages(self) -> int:
        """The number of stages s (evaluations of the loop per step)."""
        return len(self.b)


_ = Fraction
METHODS: dict[str, ButcherTableau] = {
    t.name: t
    for t in (
        ButcherTableau(
            "rk4",
            4,
            c=(0, _(1, 2), _(1, 2), 1),
            a=((_(1, 2),), (0, _(1, 2)), (0, 0, 1)),
            b=(_(1, 6), _(1, 3), _(1, 3), _(1, 6)),
            description="the classical 4th-order Runge-Kutta",
        ),
        ButcherTableau("euler", 1, c=(0,), a=(), b=(1,), description="the explicit Euler method"),
        ButcherTableau(
            "heun",
            2,
            c=(0, 1),
            a=((1,),),
            b=(_(1, 2), _(1, 2)),
            description="Heun's method (the explicit trapezoidal rule), 2nd order",
        ),
    )  # fmt: skip
}


def method(name: str, *, field: str = "method") -> ButcherTableau:
    """The tableau of a method by name; an InputError that lists the methods otherwise."""
    if not isinstance(name, str) or name not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {show(name)}", field=field)
    return METHODS[name]
