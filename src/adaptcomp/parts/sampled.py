"""Sampled-data control: the controller runs at a sample period Ts, the plant between samples.

The conventions of ``docs/realism.md`` ("Sampled-data loop"): at t_k = k Ts (a product)
the controller measures y_k, forms e_k, s_k, theta_hat_k and u_k, the actuator limits
u_k, the law's state advances once by forward Euler, c_{k+1} = c_k + Ts rate(c_k, y_k,
u_k), and the plant takes ``substeps`` RK4 steps of h = Ts/substeps with u_k held (ZOH).

Without ``substeps`` the run chooses them (:func:`choose_substeps`, called where the
simulation's settings are known): the fewest that make h <= the simulation's dt (1 ms by
default) and keep h within the stability limit of RK4 for the truth's stiff states (a LuGre
friction's bristles, a reference model's filter).
"""

from __future__ import annotations

import math

from .. import _validate as check
from ..errors import InputError
from .part import Part

__all__ = ["Sampled", "choose_substeps"]

MAX_SUBSTEPS = 1_000_000


class Sampled(Part):
    """A sampled-data controller: sample period, plant substeps and a computational delay.

    Parameters
    ----------
    ts : float
        The sample period Ts [s], > 0; it must divide the run's length.
    substeps : int, optional
        The RK4 steps of the plant in one sample period (h = ts / substeps), >= 1.  By default
        (None) the run chooses them so that the plant is integrated accurately: the fewest with
        h <= the simulation's ``dt`` (1 ms by default; a sampled run's step is otherwise Ts) and
        h below the stability limit of RK4 for a stiff truth (LuGre friction:
        h < 2.785 min(Fc, Fs) / (sigma0 max|v|); a reference model: h |p| <= 0.5 for its fastest pole).  The run's
        result says which it chose (``result.info["controller"]``, and the scenario it records).
        At Ts = 20 ms, substeps = 1 puts the sg law's final theta_hat 1e-2 from the converged
        integration; the default (20) 6e-5: a plant with a jump (sign(x2)) converges only to first
        order in h, so give substeps for more.
    delay : bool
        A one-sample computational delay: u_k is computed from y_{k-1} (u_0 = 0).

    Examples
    --------
    >>> Sampled(ts=1e-3, substeps=10).h
    0.0001
    >>> Sampled(ts=0.02).resolved(h_max=1e-3)
    Sampled(ts=0.02, substeps=20)
    """

    def __init__(self, ts: float, substeps: int | None = None, delay: bool = False):
        self.ts = check.real("ts", ts, positive=True)
        if substeps is not None:
            substeps = check.integer("substeps", substeps, minimum=1, maximum=MAX_SUBSTEPS)
        self.substeps = substeps
        if not isinstance(delay, bool):
            raise InputError(f"delay must be true or false, got {check.show(delay)}", field="delay")
        self.delay = delay

    @property
    def h(self) -> float | None:
        """The plant's integration step ts / substeps (None while the substeps are to be chosen at the run)."""
        return None if self.substeps is None else self.ts / self.substeps

    def resolved(self, h_max: float) -> Sampled:
        """This controller with its substeps chosen (the fewest with h <= h_max), or itself if they were given."""
        if self.substeps is not None:
            return self
        return Sampled(self.ts, choose_substeps(self.ts, h_max), self.delay)

    def sample_equations(self, ctx) -> None:
        """The actuate stage (:mod:`adaptcomp.program`): the one-sample delay, first."""
        ctx.param("ctl_ts", 2, "the sample period Ts [s] (the law's Euler step, the velocity difference, the rate "
                  "limit)")  # fmt: skip
        if self.delay:
            ud = ctx.memory("u_delayed", "mem_ud", "the command computed at the previous sample (the delay)",
                            holds_u=True)  # fmt: skip
            ctx.apply("u_delay", ud)
            ctx.remember(ud, ctx.command)

    PATHS = ("ts", "substeps")  # the paths of a sweep below ``controller.``

    def sweep_paths(self, n: int) -> dict[str, tuple[str, int, str]]:
        """The numbers a sweep can vary: path -> (parameter block, index in it, rule of its values)."""
        return {"ts": ("ctl_ts", 0, "positive"), "substeps": ("ctl_ts", 1, "count")}

    def parameters(self) -> dict:
        import numpy as np

        if self.substeps is None:
            raise InputError("controller.substeps is chosen by the run (adaptcomp.simulate or a scenario); give "
                             "substeps = an integer >= 1 to assemble the loop by hand", field="substeps")  # fmt: skip
        return {"ctl_ts": np.array([self.ts, float(self.substeps)])}

    def as_dict(self) -> dict:
        out = {"ts": self.ts, "substeps": self.substeps, "delay": self.delay}
        if self.substeps is None:  # chosen by the run: a scenario table without the key
            del out["substeps"]
        return out

    def __repr__(self) -> str:
        steps = "" if self.substeps is None else f", substeps={self.substeps!r}"
        return f"Sampled(ts={self.ts!r}{steps}" + (", delay=True)" if self.delay else ")")


def choose_substeps(ts: float, h_max: float) -> int:
    """The fewest substeps with ts / substeps <= h_max (a rounding's excess of 1e-9 forgiven), at most
    :data:`MAX_SUBSTEPS`."""
    if not h_max > 0:
        return MAX_SUBSTEPS
    need = ts / h_max
    if not math.isfinite(need) or need >= MAX_SUBSTEPS:
        return MAX_SUBSTEPS
    return max(1, math.ceil(need * (1 - 1e-9)))
