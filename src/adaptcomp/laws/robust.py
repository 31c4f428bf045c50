"""The robust modifications of Ioannou & Sun (1996, ch. 8), as pieces the laws compose.

With s the law's error signal and c the state the modification acts on (the estimate of
the gradient law, the integral part c = theta_hat0 - Gamma int phi s_a of the sg law, and
theta_hat itself for Huang's observer), ``docs/math.md`` ("Robust modifications"):

* dead zone ``dead_zone = d``: the law adapts on s_a = sgn(s) max(|s| - d, 0) instead of s
  (the control's k^T e is untouched);
* sigma-modification ``sigma``: a leakage -Gamma sigma c in c' (Huang: -sigma theta_hat);
* e-modification ``e_mod = nu``: a leakage -Gamma nu |s| c (Huang: -nu |s| theta_hat);
* projection ``projection = (lo, hi)``: c is kept in the box [lo, hi] (per component, scalars
  or vectors of r values); the kernel clips it after every step (continuous) and before its
  use at every sample (sampled), and a law whose state is not c resets its state to match;
* anti-windup ``anti_windup = True`` (the laws with an integral part: gradient, sg): conditional
  integration.  While the command is beyond the actuator's limit (delta = u_cmd - sat(u_cmd) != 0),
  each component z_j of the law's state whose motion would drive u further into the limit,
  delta (d u / d z_j) z_j' > 0, stops; the others go on.  Without saturation delta = 0 and the law is
  the unmodified one bit for bit.

Each setting is None (absent: not in the compiled code) or a number (a flag for anti_windup, where
False is absent); a number changes no code, and 0 (sigma, e_mod, dead_zone) gives the unmodified
law's trajectory bit for bit.
"""

from __future__ import annotations

from collections.abc import Mapping
from collections.abc import Set as AbstractSet

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import InputError

__all__ = ["SETTINGS", "ANTI_WINDUP", "MODIFICATIONS", "Robust", "clip", "inside"]

#: the modifications every law that takes modifications takes (gradient, sg, Huang)
SETTINGS = ("sigma", "e_mod", "projection", "dead_zone")
#: conditional integration, taken by the laws with an integral part of u (gradient, sg)
ANTI_WINDUP = "anti_windup"
MODIFICATIONS = (*SETTINGS, ANTI_WINDUP)


class Robust:
    """The modifications a law was given: validated numbers, and their symbols in a law's equations."""

    def __init__(self, sigma=None, e_mod=None, projection=None, dead_zone=None, anti_windup=None):
        if anti_windup is not None and not isinstance(anti_windup, (bool, np.bool_)):
            raise InputError(f"anti_windup must be true or false, got {check.show(anti_windup)}", field="anti_windup")
        self.anti_windup = True if anti_windup else None  # False: absent, the same code as without it
        self.sigma = None if sigma is None else check.real("sigma", sigma, nonnegative=True)
        self.e_mod = None if e_mod is None else check.real("e_mod", e_mod, nonnegative=True)
        self.dead_zone = None if dead_zone is None else check.real("dead_zone", dead_zone, nonnegative=True)
        self.projection = None
        if projection is not None:
            if (
                isinstance(projection, (str, bytes, Mapping, AbstractSet))
                or not hasattr(projection, "__len__")
                or len(projection) != 2
            ):  # a mapping or a set of two has no first and second bound
                raise InputError(f"projection must be a box (lo, hi), got {check.show(projection)}",
                                 field="projection")  # fmt: skip
            lo, hi = _bound("projection[0]", projection[0]), _bound("projection[1]", projection[1])
            if lo.size != hi.size and min(lo.size, hi.size) != 1:
                raise InputError(f"projection: lo has {lo.size} values and hi {hi.size}", field="projection")
            if not np.all(lo < hi):
                raise InputError(f"projection: every lo must be < hi, got lo = {lo.tolist()}, hi = {hi.tolist()}",
                                 field="projection")  # fmt: skip
            self.projection = (lo, hi)

    def __repr__(self) -> str:
        return f"Robust({', '.join(self.present)})"  # what the compiled code depends on

    @property
    def present(self) -> tuple[str, ...]:
        """The names of the modifications given (what changes the compiled code)."""
        return tuple(k for k in MODIFICATIONS if getattr(self, k) is not None)

    def box(self, r: int) -> tuple[np.ndarray, np.ndarray]:
        """The projection box as two arrays of r values."""
        lo, hi = (np.full(r, b[0]) if b.size == 1 else b for b in self.projection)
        for i, b in enumerate(self.projection):  # the bound that is wrong (a single one stands for all)
            if b.size not in (1, r):
                raise InputError(f"projection[{i}] has {b.size} bounds but the basis has {r} functions (give one "
                                 "bound for all, or one per function)", field="projection")  # fmt: skip
        return lo.astype(float), hi.astype(float)

    def parameters(self, r: int) -> dict[str, np.ndarray]:
        out = {}
        for k in ("sigma", "e_mod", "dead_zone"):
            if getattr(self, k) is not None:
                out[k] = np.array([getattr(self, k)])
        if self.projection is not None:
            lo, hi = self.box(r)
            out["proj_lo"], out["proj_hi"] = lo, hi
        return out

    # -- the pieces of the equations -----------------------------------------------------
    def signal(self, ctx) -> sp.Expr:
        """s_a: s through the dead zone (s itself without one).

        It is a signal of its own, named ``s_a`` (next to ``s`` in sympy's order), so that the
        law's expressions keep their form and d = 0 gives the unmodified law bit for bit.
        """
        if self.dead_zone is None:
            return ctx.s
        d = ctx.param("dead_zone")[0]
        return ctx.signal("s_a", sp.sign(ctx.s) * sp.Max(sp.Abs(ctx.s) - d, 0))

    def leakage(self, ctx) -> sp.Expr | None:
        """lambda = sigma + nu |s| (the leakage rate before the gain), or None without either."""
        terms = []
        if self.sigma is not None:
            terms.append(ctx.param("sigma")[0])
        if self.e_mod is not None:
            terms.append(ctx.param("e_mod")[0] * sp.Abs(ctx.s))
        return sp.Add(*terms) if terms else None

    def conditional(self, ctx, dz: list, theta_hat: list, z: list) -> list:
        """z' with conditional integration (anti-windup): each z_j' stopped where it drives u into the limit.

        The law's part of the command is theta_hat^T phi, so z_j moves u at the rate g_j z_j' with
        g_j = d(theta_hat^T phi)/d z_j (phi_j for the gradient law, -(Gamma^T phi)_j for sg's integral).
        With delta = u_cmd - sat(u_cmd) (:meth:`LawContext.saturation_excess`), z_j' becomes 0 where
        delta g_j z_j' > 0 and is kept as it is elsewhere, so delta = 0 (no saturation) gives z' itself.
        Without the modification, dz is returned as it is.
        """
        if self.anti_windup is None:
            return dz
        delta = ctx.saturation_excess(ANTI_WINDUP)
        part = sum(theta_hat[i] * ctx.phi[i] for i in range(ctx.r))
        out = []
        for j, rate in enumerate(dz):
            dg = delta * sp.diff(part, z[j])  # the rate is kept whole (not multiplied out with delta g), so that
            # delta = 0 computes it in the same operations as the unmodified law
            further = sp.Or(sp.And(dg > 0, rate > 0), sp.And(dg < 0, rate < 0))
            out.append(sp.Piecewise((sp.Integer(0), further), (rate, True)))
        return out

    def bounds(self, ctx) -> tuple[list, list] | None:
        """The symbols of the box (lo_i, hi_i), or None without a projection."""
        if self.projection is None:
            return None
        return list(ctx.param("proj_lo")), list(ctx.param("proj_hi"))


def _bound(name: str, value) -> np.ndarray:
    """A bound of the box: a number or a list of numbers (finite)."""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        return np.array([check.real(name, value)])
    return check.vector(name, value)


def clip(v, lo, hi):
    """min(max(v, lo), hi) as an expression."""
    return sp.Min(sp.Max(v, lo), hi)


def inside(v, lo, hi):
    """lo <= v <= hi as a condition."""
    return sp.And(v >= lo, v <= hi)
