"""Yazdizadeh & Khorasani (1996), (10)-(11):

theta_hat = z - g(|x2|),   z' = g'(|x2|) (u - theta_hat sgn x2) sgn x2,
g increasing and 0 < g' < K_max.
"""

from __future__ import annotations

from collections.abc import Mapping

from ._coulomb import CoulombObserver


class YazdizadehKhorasani(CoulombObserver):
    """The Lyapunov-based Coulomb friction observer with a user's g(v), v = |x2|.

    V = theta_tilde^2, V' = -2 g'(|x2|) theta_tilde^2.  The conditions (g increasing,
    0 < g' < K_max) are checked on a grid of 4001 points of [0, v_max] before a run;
    the error names the condition and the v where it fails.

    Parameters
    ----------
    g : str
        g(v) as a formula in v (and named constants); default ``"v"`` (linear, g' = 1).
    k_max : float
        K_max of the condition g' < K_max.
    v_max : float
        The largest speed of the condition check.
    constants : mapping, optional
        Named constants of g.
    theta_hat0 : sequence of one float, optional
    """

    name = "yazdizadeh_khorasani"

    def __init__(
        self,
        g: str = "v",
        k_max: float = 10.0,
        v_max: float = 10.0,
        constants: Mapping[str, float] | None = None,
        theta_hat0=None,
    ):
        super().__init__(theta_hat0)
        self._init_g(g, constants, k_max, v_max)

    def check_conditions(self) -> None:
        self.check_g(k_min=None, k_max=self.k_max, v_max=self.v_max, strict_max=True)
