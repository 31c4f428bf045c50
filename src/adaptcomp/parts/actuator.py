"""The actuator: saturation |u| <= u_max and a rate limit |u_k - u_{k-1}| <= rate_max Ts.

The laws that observe u (Huang, the friction observers) see the applied u, after the
limits.  Saturation applies in both modes; a rate limit needs a sampled-data controller.
"""

from __future__ import annotations

import numpy as np

from .. import _validate as check
from ..errors import InputError
from .part import Part

__all__ = ["Actuator"]


class Actuator(Part):
    """Limits of the applied control.

    Parameters
    ----------
    u_max : float, optional
        The saturation level, > 0: u_applied = clip(u, -u_max, u_max).
    rate_max : float, optional
        The largest rate of change [1/s], > 0 (sampled-data mode only): u_k is kept within
        u_{k-1} +- rate_max Ts, with u_{-1} = 0.

    Examples
    --------
    >>> Actuator(u_max=3.0)
    Actuator(u_max=3.0)
    """

    def __init__(self, u_max: float | None = None, rate_max: float | None = None):
        self.u_max = None if u_max is None else check.real("u_max", u_max, positive=True)
        self.rate_max = None if rate_max is None else check.real("rate_max", rate_max, positive=True)
        if u_max is None and rate_max is None:
            raise InputError("an Actuator needs u_max or rate_max (or both)", field="u_max")

    def sample_equations(self, ctx) -> None:
        """The actuate stage (:mod:`adaptcomp.program`): the rate limit, on the u applied so far."""
        if self.rate_max is None:
            return
        from ..kernel.program import Clip  # the program's modules: imported when a sampled loop is built

        up = ctx.memory("u_prev", "mem_u", "the applied u at the previous sample (the rate limit)", holds_u=True)
        rate = ctx.param("act_rate_max", 1, "the rate limit [1/s]: |u_k - u_{k-1}| <= rate_max Ts")[0]
        lim = ctx.assign("lim", rate * ctx.ts)
        ctx.remember(up, ctx.apply("u_rated", Clip(ctx.u, up - lim, up + lim)))

    PATHS = ("u_max", "rate_max")  # the paths of a sweep below ``actuator.``

    def sweep_paths(self, n: int) -> dict[str, tuple[str, int, str]]:
        """The numbers a sweep can vary: path -> (parameter block, index in it, rule of its values)."""
        return {k: (f"act_{k}", 0, "positive") for k in self.PATHS if getattr(self, k) is not None}

    def parameters(self) -> dict:
        out = {}
        if self.u_max is not None:
            out["act_u_max"] = np.array([self.u_max])
        if self.rate_max is not None:
            out["act_rate_max"] = np.array([self.rate_max])
        return out

    def as_dict(self) -> dict:
        return {k: v for k, v in (("u_max", self.u_max), ("rate_max", self.rate_max)) if v is not None}

    def __repr__(self) -> str:
        return "Actuator(" + ", ".join(f"{k}={v!r}" for k, v in self.as_dict().items()) + ")"
