"""A bumpless start of :class:`adaptcomp.Controller`: the law's state seated at a given estimate, the
memories that hold a u at the previous controller's u (issue 27, "Bumpless start").

Every law states theta_hat = F(z, y, x^d, ...) (``docs/math.md``).  A start from an estimate theta
seats z where F(z, y0) = theta.  This module knows no law: it reads F through the controller's own
compiled sample (a trial sample, undone), finds the Jacobian dF/dz from 2r + 1 such samples (a small step each
way per component, the side a projection does not clip) and solves
one linear system, z = z0 + J^-1 (theta - F(z0)).  That is exact for the laws whose estimate is affine
in their state (gradient, sg, Huang and the friction observers: theta_hat = c + terms of y), and checked:
a law for which the seated estimate is not theta (to 1e-9 of its size) is refused, as is an estimate
outside the law's projection box, which the sample would clip.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import _validate as check
from ..errors import InputError, NotApplicable

if TYPE_CHECKING:
    from .controller import Controller

__all__ = ["seat"]


def _estimate(ctl: Controller, z: np.ndarray, t: float, law: list[int]) -> np.ndarray:
    """theta_hat at sample 0 from the law's state z (the controller's arrays as they were after it)."""
    saved = [a.copy() for a in (ctl._y, ctl._o, ctl._ym, ctl._dz, ctl._mn)]
    ctl._y[law] = z
    try:
        ctl._step_fn(t, 0, ctl.ts, ctl._given, ctl._skip)
        return ctl._o[ctl._ith : ctl._ith + ctl.r].copy()
    finally:
        for a, b in zip((ctl._y, ctl._o, ctl._ym, ctl._dz, ctl._mn), saved):
            a[:] = b


def seat(ctl: Controller, y0: np.ndarray, t: float, theta_hat, u_prev) -> None:
    """After ``ctl.reset(y0, t)``: z seated at theta_hat (if given), the u memories at u_prev (if given)."""
    loop = ctl.loop
    ctl._yin[:] = y0  # what the trial samples measure
    if u_prev is not None:
        u = check.real("u_prev", u_prev)
        mems = loop.sampled.program.memories
        for j, slot in enumerate(loop.indices("memory")):
            if mems[j].holds_u:
                ctl._y[slot] = u
    if theta_hat is None:
        return
    target = check.vector("theta_hat", theta_hat, ctl.r, what=f"the estimate, {ctl.r} values")
    law = loop.indices("law")
    gate = loop.gate
    if gate is not None:  # the gate's h and f: the estimate held is the start's, and the law adapting (f = 1)
        held = law[gate.own : gate.own + ctl.r]
        ctl._y[held] = target
        ctl._y[law[gate.own + ctl.r]] = 1.0
        law = law[: gate.own]
    if len(law) != ctl.r:
        raise NotApplicable(f"theta_hat: the law {ctl.law.name} has {len(law)} states for {ctl.r} estimates; a start "
                            "from an estimate needs one state per estimate", field="theta_hat")  # fmt: skip
    z0 = ctl._y[law].copy()
    switch = ctl._p[ctl._iadapt] if gate is not None else None
    if switch is not None:  # the trial samples adapt (a frozen law's estimate is h, not of z)
        ctl._p[ctl._iadapt] = 1.0
    try:
        ctl._y[law] = _seated(ctl, z0, t, law, target)
    finally:
        if switch is not None:
            ctl._p[ctl._iadapt] = switch


def _seated(ctl: Controller, z0: np.ndarray, t: float, law: list[int], target: np.ndarray) -> np.ndarray:
    """The law's state z where its estimate at sample 0 is the target: one Newton step from z0, checked."""
    f0 = _estimate(ctl, z0, t, law)
    J = np.empty((ctl.r, ctl.r))
    for j in range(ctl.r):  # a step each way: a projection's face clips one of them, and the other is the slope
        step = np.zeros(ctl.r)
        step[j] = 1e-3 * max(1.0, abs(z0[j]))
        up, down = _estimate(ctl, z0 + step, t, law) - f0, f0 - _estimate(ctl, z0 - step, t, law)
        J[:, j] = (up if np.abs(up).sum() >= np.abs(down).sum() else down) / step[j]
    try:
        z = z0 + np.linalg.solve(J, target - f0)
    except np.linalg.LinAlgError:
        raise NotApplicable(
            f"theta_hat: the law {ctl.law.name}'s estimate does not depend on its state "
            "one-to-one here, so no state gives a chosen estimate",
            field="theta_hat",
        ) from None
    got = _estimate(ctl, z, t, law)
    if not np.all(np.abs(got - target) <= 1e-9 * np.maximum(1.0, np.abs(target))):
        raise InputError(f"theta_hat = {target.tolist()} cannot be seated: the law's estimate there is "
                         f"{got.tolist()} (outside the law's projection box, or not affine in its state)",
                         field="theta_hat")  # fmt: skip
    return z
