"""The paper's integration-type (speed-gradient) law, (24), (33), (34).

    theta_hat = theta_hat0 - psi - Gamma * int_0^t phi s dtau,   psi = Gamma_P phi s

The paper's (34) prints a dot over theta_hat; (24) and the case study show
the law without it: theta_hat itself equals the right-hand side.
"""

from __future__ import annotations

import numpy as np

from .. import _validate as check
from .base import Law, LawContext, LawEquations, column, gain, gain_values


class SpeedGradient(Law):
    """The proportional-plus-integral speed-gradient law of Yoo & Yang (2005).

    With the aim function Q_t = (1/2) e^T P e (31), grad_theta_hat w = phi s
    (32) and psi = Gamma_P phi s (33).  Lyapunov function (26):

        V = (1/2) e^T P e + (1/2) (theta_tilde + psi)^T Gamma^-1 (theta_tilde + psi)

    with V' = -(1/2) e^T Q e - s^2 phi^T Gamma_P phi (<= 0).  The internal state
    is z = int_0^t phi s dtau, z(0) = 0, so theta_hat(0) = theta_hat0 - psi(0).

    Parameters
    ----------
    gamma : float, sequence or matrix
        Gamma of (24): a positive scalar, a positive diagonal or an SPD matrix
        (the paper: Gamma_i = 120).
    gamma_p : float, sequence or matrix
        The proportional gain Gamma_P of psi, positive semi-definite
        (the paper: identity; 0 gives a pure integral law).
    theta_hat0 : sequence of float, optional
        The initial estimate (zeros by default, as in the paper).
    """

    name = "sg"

    def __init__(self, gamma=120.0, gamma_p=1.0, theta_hat0=None):
        super().__init__(theta_hat0)
        check.gain_shape("gamma", gamma)
        check.gain_shape("gamma_p", gamma_p, semi=True)
        self.gamma = gamma
        self.gamma_p = gamma_p
        self._diagonal = check.is_diagonal_gain(gamma)
        self._diagonal_p = check.is_diagonal_gain(gamma_p)

    def parameters(self, plant) -> dict[str, np.ndarray]:
        G = check.gain_matrix("gamma", self.gamma, plant.r)
        GP = check.gain_matrix("gamma_p", self.gamma_p, plant.r, semi=True)
        d = self._diagonal
        return {
            **super().parameters(plant),
            "Gamma": gain_values(G, d),
            "Gamma_inv": gain_values(np.linalg.inv(G), d),
            "Gamma_P": gain_values(GP, self._diagonal_p),
        }

    def equations(self, ctx: LawContext) -> LawEquations:
        G, Ginv = gain(ctx, "Gamma", self._diagonal), gain(ctx, "Gamma_inv", self._diagonal)
        GP = gain(ctx, "Gamma_P", self._diagonal_p)
        th0 = ctx.param("theta_hat0")
        z = column(ctx.state("int_phi_s", ctx.r))
        phi, e = column(ctx.phi), column(ctx.e)
        psi = (GP * phi) * ctx.s
        theta_hat = th0 - psi - G * z
        w = theta_hat - column(ctx.theta) + psi  # theta_tilde + psi
        V = sum(e.T * ctx.P * e) / 2 + (w.T * Ginv * w)[0] / 2
        return LawEquations(
            theta_hat=list(theta_hat),
            dz=list(phi * ctx.s),
            z0=[0] * ctx.r,
            V=V,
            V_text="(1/2) e^T P e + (1/2) (theta_tilde + psi)^T Gamma^-1 (theta_tilde + psi)",
            Vdot="-(1/2) e^T Q e - s^2 phi^T Gamma_P phi",
            derived={"psi": "Gamma_P phi(x) s", "grad_w": "phi(x) s"},
        )
