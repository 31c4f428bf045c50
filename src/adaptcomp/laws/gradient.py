"""The classic Lyapunov (gradient) law, Ioannou & Sun:  theta_hat' = -Gamma phi s."""

from __future__ import annotations

import numpy as np

from .. import _validate as check
from .base import Law, LawContext, LawEquations, column, gain, gain_values


class Gradient(Law):
    """theta_hat' = -Gamma phi(x) s,  s = B^T P e.

    Lyapunov function V = e^T P e + theta_tilde^T Gamma^-1 theta_tilde, with
    V' = -e^T Q e (docs/math.md).

    Parameters
    ----------
    gamma : float, sequence or matrix
        Gamma: a positive scalar, a positive diagonal, or an SPD matrix.
    theta_hat0 : sequence of float, optional
        The initial estimate (zeros by default).
    """

    name = "gradient"

    def __init__(self, gamma=1.0, theta_hat0=None):
        super().__init__(theta_hat0)
        check.gain_shape("gamma", gamma)
        self.gamma = gamma
        self._diagonal = check.is_diagonal_gain(gamma)

    def parameters(self, plant) -> dict[str, np.ndarray]:
        G = check.gain_matrix("gamma", self.gamma, plant.r)
        d = self._diagonal
        return {**super().parameters(plant), "Gamma": gain_values(G, d), "Gamma_inv": gain_values(np.linalg.inv(G), d)}

    def equations(self, ctx: LawContext) -> LawEquations:
        G, Ginv = gain(ctx, "Gamma", self._diagonal), gain(ctx, "Gamma_inv", self._diagonal)
        th0 = ctx.param("theta_hat0")
        z = column(ctx.state("theta_hat", ctx.r))
        phi, e = column(ctx.phi), column(ctx.e)
        dz = -(G * phi) * ctx.s
        tt = z - column(ctx.theta)
        V = (e.T * ctx.P * e)[0] + (tt.T * Ginv * tt)[0]
        return LawEquations(
            theta_hat=list(z),
            dz=list(dz),
            z0=list(th0),
            V=V,
            V_text="e^T P e + theta_tilde^T Gamma^-1 theta_tilde",
            Vdot="-e^T Q e",
        )
