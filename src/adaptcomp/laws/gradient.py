"""The classic Lyapunov (gradient) law, Ioannou & Sun:  theta_hat' = -Gamma phi s."""

from __future__ import annotations

import numpy as np

from .. import _validate as check
from . import robust
from .base import Law, LawContext, LawEquations, column, gain, gain_and_inverse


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
    sigma : float, optional
        sigma-modification: a leakage -Gamma sigma c of the adapted state (>= 0; 0 = none).
    e_mod : float, optional
        e-modification: a leakage -Gamma nu |s| c, nu = e_mod (>= 0; 0 = none).
    projection : (lo, hi), optional
        A box for the adapted state: two numbers or two lists of r numbers, lo < hi.
    dead_zone : float, optional
        A dead zone on the adaptation signal: s_a = sgn(s) max(|s| - d, 0), d >= 0.
    anti_windup : bool, optional
        Conditional integration under saturation: each component of the law's state stops while its motion
        would drive u further into the actuator's limit (needs ``actuator.u_max``; docs/math.md).
    """

    name = "gradient"

    def __init__(self, gamma=1.0, theta_hat0=None, *, sigma=None, e_mod=None, projection=None, dead_zone=None,
                 anti_windup=None):  # fmt: skip
        super().__init__(theta_hat0)
        self._set_robust(sigma, e_mod, projection, dead_zone, anti_windup=anti_windup)
        check.gain_shape("gamma", gamma)
        self.gamma = gamma
        self._diagonal = check.is_diagonal_gain(gamma)

    def parameters(self, plant) -> dict[str, np.ndarray]:
        G = check.gain_matrix("gamma", self.gamma, plant.r)
        Gamma, Gamma_inv = gain_and_inverse(G, self._diagonal)
        return {**super().parameters(plant), "Gamma": Gamma, "Gamma_inv": Gamma_inv}

    def equations(self, ctx: LawContext) -> LawEquations:
        G, Ginv = gain(ctx, "Gamma", self._diagonal), gain(ctx, "Gamma_inv", self._diagonal)
        th0 = ctx.param("theta_hat0")
        z = column(ctx.state("theta_hat", ctx.r))
        phi, e = column(ctx.phi), column(ctx.e)
        R = self.robust
        dz = -(G * phi) * R.signal(ctx)
        lam = R.leakage(ctx)
        # c' = -Gamma (phi s_a + lambda c); the leakage is added to the unmodified rate as it is
        leak = None if lam is None else list(-(G * (lam * z)))
        box = R.bounds(ctx)
        project = None if box is None else [robust.clip(z[i], box[0][i], box[1][i]) for i in range(ctx.r)]
        tt = z - column(ctx.theta)
        V = (e.T * ctx.P * e)[0] + (tt.T * Ginv * tt)[0]
        return LawEquations(
            theta_hat=list(z),
            dz=R.conditional(ctx, list(dz), list(z), list(z)),
            z0=list(th0),
            V=V,
            V_text="e^T P e + theta_tilde^T Gamma^-1 theta_tilde",
            Vdot="-e^T Q e" + (" + the modifications' terms (docs/math.md)" if R.present else ""),
            project=project,
            dz_extra=leak,
            seat=list(ctx.theta_hat),  # z = theta_hat
        )
