"""Friedland & Park (1992), (7)-(8):

theta_hat = z - alpha |x2|^mu,   z' = alpha mu |x2|^(mu-1) (u - theta_hat sgn x2) sgn x2
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from .. import _validate as check
from ._coulomb import CoulombObserver, V


class FriedlandPark(CoulombObserver):
    """Friedland & Park's Coulomb friction observer, g(v) = alpha v^mu.

    V = theta_tilde^2 and V' = -2 alpha mu |x2|^(mu-1) theta_tilde^2: the estimate
    converges only while |x2| stays away from zero (conditional stability); with
    mu > 1 its adaptation rate vanishes with the velocity.

    **mu < 1.** Then g'(v) = alpha mu v^(mu-1) is unbounded at v = 0.  Convention:
    below ``v_eps`` the function g is continued by its tangent at ``v_eps``, so g'
    is capped at alpha mu v_eps^(mu-1) and is continuous.  The same g is used in
    theta_hat and in z', so the observer identity theta_tilde' = -g'(|x2|)
    theta_tilde, and V' <= 0, hold exactly; and at x2 = 0 exactly sgn(x2) = 0
    switches the observer off.  The engine never meets inf or NaN.  For mu >= 1
    g is used as it is (no cap is needed).

    Parameters
    ----------
    alpha : float
        alpha > 0.
    mu : float
        mu > 0.
    v_eps : float
        The speed below which g is continued linearly when mu < 1 (default 1e-4).
    theta_hat0 : sequence of one float, optional
    """

    name = "friedland_park"

    def __init__(self, alpha: float = 1.0, mu: float = 1.0, v_eps: float = 1e-4, theta_hat0=None):
        super().__init__(theta_hat0)
        self.alpha = check.real("alpha", alpha, positive=True)
        self.mu = check.real("mu", mu, positive=True)
        self.v_eps = check.real("v_eps", v_eps, positive=True)
        self._regularized = self.mu < 1  # a number that changes the equations: kept as a flag

    @property
    def g_text(self) -> str:
        return f"{self.alpha:g} * v**{self.mu:g}"

    def g_expr(self, consts) -> sp.Expr:
        a, m, ve = sp.symbols("alpha mu v_eps", positive=True)
        g = a * V**m
        if self._regularized:
            tangent = a * ve**m + a * m * ve ** (m - 1) * (V - ve)
            g = sp.Piecewise((g, V >= ve), (tangent, True))
        return g

    def _syms(self):
        return sp.symbols("alpha mu v_eps", positive=True)

    def _numeric_subs(self) -> dict:
        a, m, ve = self._syms()
        return {a: self.alpha, m: self.mu, ve: self.v_eps}

    def _param_subs(self, ctx) -> dict:
        a, m, ve = self._syms()
        return {a: ctx.param("alpha")[0], m: ctx.param("mu")[0], ve: ctx.param("v_eps")[0]}

    def parameters(self, plant):
        return {
            **super().parameters(plant),
            "alpha": np.array([self.alpha]),
            "mu": np.array([self.mu]),
            "v_eps": np.array([self.v_eps]),
        }

    def check_conditions(self) -> None:
        # alpha > 0, mu > 0 make g increasing with g' > 0 for v > 0; nothing more to check.
        pass
