"""Yazdizadeh & Khorasani (1996), (10)-(11):

    theta_hat = z - g(|x2|),   z' = g'(|x2|) (u - theta_hat sgn x2) sgn x2,
    g increasing and 0 < g' < K_max.
"""

from __future__ import annotations

from collections.abc import Mapping

import sympy as sp

from .. import _validate as check
from ..expr import parse
from ._coulomb import V, CoulombObserver, parse_g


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
    structural = ("g", "_constant_names")

    def __init__(self, g: str = "v", k_max: float = 10.0, v_max: float = 10.0,
                 constants: Mapping[str, float] | None = None, theta_hat0=None):
        super().__init__(theta_hat0)
        self.constants = dict(constants or {})
        self.g = parse_g(g, self.constants, self.name)
        self._g_text = repr(self.g)
        self._constant_names = tuple(sorted(self.constants))
        self.k_max = check.real("k_max", k_max, positive=True)
        self.v_max = check.real("v_max", v_max, positive=True)

    def g_expr(self, consts) -> sp.Expr:
        return parse(self.g, {"v": V, **consts}, what=f"{self.name} g(v)")

    def check_conditions(self) -> None:
        self.check_g(k_min=None, k_max=self.k_max, v_max=self.v_max, strict_max=True)
