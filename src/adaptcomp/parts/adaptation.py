"""When the law adapts: a schedule of adaptation on and off, and the run-time switch of a controller.

Frozen means the estimate is held exactly: theta_hat = h, the value it had when adaptation stopped, and the
law's state z does not move.  When adaptation comes back, the law's state is re-seated where its estimate is h
at the current measurement (Huang: z = h + g(y); the gradient law: z = h; sg: z = Gamma^-1 (theta_hat0 - psi - h)),
so theta_hat continues from h without a jump.  The law states the re-seat itself (``LawEquations.seat``); the
loop's gate (:func:`adaptcomp.kernel.loop`) is the same for every law (``docs/math.md``, "Adaptation on and off").

The schedule is a function of t: on where a formula in t is > 0 (``"10 - t"``: on until t = 10), or on in a
list of windows [t_on, t_off).  In a continuous run the gate switches at the integrator's steps (the first step
at or after the schedule's switch); in a sampled-data run at the samples.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import FormulaError, InputError
from ..expr import TIME, parse

__all__ = ["Adaptation", "adaptation_of"]


class Adaptation:
    """A schedule of adaptation (on/off in t), and the run-time switch of a controller.

    Parameters
    ----------
    schedule : bool, str or sequence of (t_on, t_off)
        ``True``: always on (the default); ``False``: never (theta_hat stays theta_hat0); a formula in t, on
        where it is > 0 (``"10 - t"``); or windows ``[(0, 10), (15, inf)]``, on for t_on <= t < t_off.
    switch : bool
        A run-time switch beside the schedule: a parameter ``adapt`` (1 on, 0 off), as
        :attr:`adaptcomp.Controller.adapt` and the exported C's ``p->adapt[0]`` set it.
    name : str
        What an error message calls the schedule (``"adapt"`` for :func:`adaptcomp.simulate`'s).

    Examples
    --------
    >>> Adaptation([(0, 10)])
    Adaptation([(0.0, 10.0)])
    """

    def __init__(self, schedule=True, *, switch: bool = False, name: str = "schedule"):
        self.switch = bool(switch)
        self.text: str | None = None
        self.windows: list[tuple[float, float]] | None = None
        self.always: bool | None = None
        if isinstance(schedule, (bool, np.bool_)):
            self.always = bool(schedule)
        elif isinstance(schedule, str):
            try:
                parse(schedule, {"t": TIME}, what=name)  # t only (and pi)
            except FormulaError as exc:
                raise InputError(str(exc), field=name) from None
            self.text = schedule
        elif isinstance(schedule, Sequence) and not isinstance(schedule, (bytes, Mapping)):
            self.windows = _windows(schedule, name)
        else:
            raise InputError(
                f"{name} must be true, false, a formula in t (on where it is > 0, e.g. '10 - t') or a list of "
                f"windows [[t_on, t_off], ...], got {check.show(schedule)}",
                field=name,
            )

    def __repr__(self) -> str:
        shown = self.always if self.always is not None else self.text if self.text is not None else self.windows
        return f"Adaptation({shown!r}{', switch=True' if self.switch else ''})"

    @property
    def gated(self) -> bool:
        """Whether the loop needs the gate: a schedule that is not always on, or a switch."""
        return self.switch or self.always is not True

    def structure(self) -> tuple:
        """What the compiled gate depends on (the schedule's formula and windows are code)."""
        return ("adaptation", self.always, self.text, None if self.windows is None else tuple(self.windows),
                self.switch)  # fmt: skip

    def gate(self, block) -> sp.Basic:
        """The condition 'adaptation is on', in t and the switch's parameter (a block ``adapt``)."""
        t = TIME
        if self.always is not None:
            on = sp.true if self.always else sp.false
        elif self.text is not None:
            on = sp.StrictGreaterThan(parse(self.text, {"t": t}, what="adapt"), 0)
        else:
            on = sp.Or(*[sp.And(t >= a, t < b) if math.isfinite(b) else t >= a for a, b in self.windows])
        if self.switch:
            on = sp.And(on, sp.Ne(block("adapt", (1,)).symbols[0], 0))
        return on

    def parameters(self) -> dict[str, np.ndarray]:
        return {"adapt": np.array([1.0])} if self.switch else {}

    def as_value(self):
        """The schedule as a scenario writes it (``[run] adapt``)."""
        if self.always is not None:
            return self.always
        return self.text if self.text is not None else [[a, b] for a, b in self.windows]


def _windows(value, name: str) -> list[tuple[float, float]]:
    out = []
    for i, w in enumerate(value):
        if isinstance(w, (str, bytes, Mapping)) or not isinstance(w, Sequence) or len(w) != 2:
            raise InputError(f"{name}[{i}] must be a window [t_on, t_off], got {check.show(w)}", field=f"{name}[{i}]")
        a = check.real(f"{name}[{i}][0]", w[0])
        b = math.inf if _is_inf(w[1]) else check.real(f"{name}[{i}][1]", w[1])  # inf: on to the end
        if not a < b:
            raise InputError(f"{name}[{i}]: t_on must be < t_off, got [{a!r}, {b!r}]", field=f"{name}[{i}]")
        if out and not a >= out[-1][1]:
            raise InputError(f"{name}[{i}] = [{a!r}, {b!r}] starts before the window before it ends "
                             f"({out[-1][1]!r}): give the windows in order, without overlaps",
                             field=f"{name}[{i}]")  # fmt: skip
        out.append((a, b))
    if not out:
        raise InputError(f"{name}: an empty list of windows; give false for never", field=name)
    return out


def _is_inf(v) -> bool:
    return isinstance(v, (float, np.floating)) and v == math.inf


def adaptation_of(value) -> Adaptation | None:
    """``simulate(adapt=...)``: an :class:`Adaptation`, or None where the law always adapts (no gate)."""
    if value is None or (isinstance(value, (bool, np.bool_)) and value):
        return None
    got = value if isinstance(value, Adaptation) else Adaptation(value, name="adapt")
    return got if got.gated else None
