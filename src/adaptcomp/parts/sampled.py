"""Sampled-data control: the controller runs at a sample period Ts, the plant between samples.

The conventions of ``docs/realism.md`` ("Sampled-data loop"): at t_k = k Ts (a product)
the controller measures y_k, forms e_k, s_k, theta_hat_k and u_k, the actuator limits
u_k, the law's state advances once by forward Euler, c_{k+1} = c_k + Ts rate(c_k, y_k,
u_k), and the plant takes ``substeps`` RK4 steps of h = Ts/substeps with u_k held (ZOH).
"""

from __future__ import annotations

from .. import _validate as check
from ..errors import InputError
from .part import Part

__all__ = ["Sampled"]

MAX_SUBSTEPS = 1_000_000


class Sampled(Part):
    """A sampled-data controller: sample period, plant substeps and a computational delay.

    Parameters
    ----------
    ts : float
        The sample period Ts [s], > 0; it must divide the run's length.
    substeps : int
        The RK4 steps of the plant in one sample period (h = ts / substeps), >= 1.
    delay : bool
        A one-sample computational delay: u_k is computed from y_{k-1} (u_0 = 0).

    Examples
    --------
    >>> Sampled(ts=1e-3, substeps=10).h
    0.0001
    """

    def __init__(self, ts: float, substeps: int = 1, delay: bool = False):
        self.ts = check.real("ts", ts, positive=True)
        self.substeps = check.integer("substeps", substeps, minimum=1, maximum=MAX_SUBSTEPS)
        if not isinstance(delay, bool):
            raise InputError(f"delay must be true or false, got {check.show(delay)}", field="delay")
        self.delay = delay

    @property
    def h(self) -> float:
        """The plant's integration step ts / substeps."""
        return self.ts / self.substeps

    def sample_equations(self, ctx) -> None:
        """The actuate stage (:mod:`adaptcomp.program`): the one-sample delay, first."""
        ctx.param("ctl_ts", 2, "the sample period Ts [s] (the law's Euler step, the velocity difference, the rate "
                  "limit)")  # fmt: skip
        if self.delay:
            ud = ctx.memory("u_delayed", "mem_ud", "the command computed at the previous sample (the delay)")
            ctx.apply("u_delay", ud)
            ctx.remember(ud, ctx.command)

    PATHS = ("ts", "substeps")  # the paths of a sweep below ``controller.``

    def sweep_paths(self, n: int) -> dict[str, tuple[str, int, str]]:
        """The numbers a sweep can vary: path -> (parameter block, index in it, rule of its values)."""
        return {"ts": ("ctl_ts", 0, "positive"), "substeps": ("ctl_ts", 1, "count")}

    def parameters(self) -> dict:
        import numpy as np

        return {"ctl_ts": np.array([self.ts, float(self.substeps)])}

    def as_dict(self) -> dict:
        return {"ts": self.ts, "substeps": self.substeps, "delay": self.delay}

    def __repr__(self) -> str:
        return f"Sampled(ts={self.ts!r}, substeps={self.substeps!r}" + (", delay=True)" if self.delay else ")")
