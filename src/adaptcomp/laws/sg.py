"""The paper's integration-type (speed-gradient) law, (24), (33), (34).

    theta_hat = theta_hat0 - psi - Gamma * int_0^t phi s dtau,   psi = Gamma_P phi s

The paper's (34) prints a dot over theta_hat; (24) and the case study show
the law without it: theta_hat itself equals the right-hand side.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from .. import _validate as check
from . import robust
from .base import Law, LawContext, LawEquations, column, gain, gain_and_inverse, gain_values, inverse_gain_times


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
    sigma : float, optional
        sigma-modification: a leakage -Gamma sigma c of the integral part c = theta_hat0 - Gamma int phi s_a
        (>= 0; 0 = none).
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

    name = "sg"

    def __init__(self, gamma=120.0, gamma_p=1.0, theta_hat0=None, *, sigma=None, e_mod=None, projection=None,
                 dead_zone=None, anti_windup=None):  # fmt: skip
        super().__init__(theta_hat0)
        self._set_robust(sigma, e_mod, projection, dead_zone, anti_windup=anti_windup)
        check.gain_shape("gamma", gamma)
        check.gain_shape("gamma_p", gamma_p, semi=True)
        self.gamma = gamma
        self.gamma_p = gamma_p
        self._diagonal = check.is_diagonal_gain(gamma)
        self._diagonal_p = check.is_diagonal_gain(gamma_p)

    def parameters(self, plant) -> dict[str, np.ndarray]:
        G = check.gain_matrix("gamma", self.gamma, plant.r)
        GP = check.gain_matrix("gamma_p", self.gamma_p, plant.r, semi=True)
        Gamma, Gamma_inv = gain_and_inverse(G, self._diagonal)
        return {
            **super().parameters(plant),
            "Gamma": Gamma,
            "Gamma_inv": Gamma_inv,
            "Gamma_P": gain_values(GP, self._diagonal_p),
        }

    def equations(self, ctx: LawContext) -> LawEquations:
        G, Ginv = gain(ctx, "Gamma", self._diagonal), gain(ctx, "Gamma_inv", self._diagonal)
        GP = gain(ctx, "Gamma_P", self._diagonal_p)
        th0 = ctx.param("theta_hat0")
        z = column(ctx.state("int_phi_s", ctx.r))
        phi, e = column(ctx.phi), column(ctx.e)
        R = self.robust
        sa = R.signal(ctx)  # s, or s through the dead zone
        psi = (GP * phi) * sa
        theta_hat = th0 - psi - G * z
        w = theta_hat - column(ctx.theta) + psi  # theta_tilde + psi = c - theta
        V = sum(e.T * ctx.P * e) / 2 + (w.T * Ginv * w)[0] / 2
        dz = phi * sa
        lam = R.leakage(ctx)
        # c = theta_hat0 - Gamma z, c' = -Gamma (phi s_a + lambda c): z' = phi s_a + lambda c
        leak = None if lam is None else list(lam * (th0 - G * z))
        project = None
        box = R.bounds(ctx)
        if box is not None:  # c clipped to the box; z follows it, z = Gamma^-1 (theta_hat0 - c), only when it moved
            c = th0 - G * z
            lo, hi = box
            cp = column([robust.clip(c[i], lo[i], hi[i]) for i in range(ctx.r)])
            if self._diagonal:
                project = [sp.Piecewise((z[i], robust.inside(c[i], lo[i], hi[i])),
                                        (Ginv[i, i] * (th0[i] - cp[i]), True)) for i in range(ctx.r)]  # fmt: skip
            else:
                moved = Ginv * (th0 - cp)
                within = sp.And(*[robust.inside(c[i], lo[i], hi[i]) for i in range(ctx.r)])
                project = [sp.Piecewise((z[i], within), (moved[i], True)) for i in range(ctx.r)]
        return LawEquations(
            project=project,
            dz_extra=leak,
            theta_hat=list(theta_hat),
            dz=R.conditional(ctx, list(dz), list(theta_hat), list(z)),
            z0=[0] * ctx.r,
            V=V,
            V_text="(1/2) e^T P e + (1/2) (theta_tilde + psi)^T Gamma^-1 (theta_tilde + psi)",
            Vdot="-(1/2) e^T Q e - s^2 phi^T Gamma_P phi"
            + (" + the modifications' terms (docs/math.md)" if R.present else ""),
            derived={"psi": "Gamma_P phi(x) s", "grad_w": "phi(x) s"},
            seat=inverse_gain_times(
                G, Ginv, th0 - psi - column(ctx.theta_hat), self._diagonal
            ),  # theta_hat = th0 - psi - Gamma z
        )
