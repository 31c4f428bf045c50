"""No compensation: theta_hat = theta_hat0 (0 in the paper, "uncompensated")."""

from __future__ import annotations

from .base import Law, LawContext, LawEquations


class NoCompensation(Law):
    """The uncompensated loop: theta_hat stays at theta_hat0.

    With theta_hat0 = 0 the control is u = x1d^(n) - k^T e, the paper's
    uncompensated case (Section IV).  It has no Lyapunov function to check.

    Parameters
    ----------
    theta_hat0 : sequence of float, optional
        The fixed estimate (zeros by default).
    """

    name = "none"

    def equations(self, ctx: LawContext) -> LawEquations:
        th0 = ctx.param("theta_hat0")
        return LawEquations(theta_hat=list(th0), V=None, Vdot="-", seat=[])
