"""The speed-gradient method as a design tool: a law derived from the user's aim function Q and psi.

Section III of the paper, after Fradkov, (22)-(30): for an aim function Q(e, t) >= 0 and the
error dynamics of the linearizing control, e' = A e + B theta_tilde^T phi(x),

    w = (grad_e Q)^T e' + dQ/dt = (grad_e Q)^T A e + dQ/dt + (B^T grad_e Q) theta_tilde^T phi,
    grad_theta_hat w = phi(x) B^T grad_e Q = phi(x) dQ/de_n,
    theta_hat = theta_hat0 - psi - Gamma int_0^t grad_theta_hat w ds                      (24)

with psi a pseudo-gradient term, given as a formula applied to each component grad_w_i. The
Lyapunov-like function (26) is V = Q + (1/2)(theta_tilde + psi)^T Gamma^-1 (theta_tilde + psi),
and V' = w(e, theta, t) - psi^T grad_w. Fradkov's four conditions are checked by
:func:`adaptcomp.design.check_design` (and before every run of the law).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import InputError
from ..expr import TIME, constant_symbols, parse
from ..studies.design import GAMMA_P, GRAD_W, check_design, enforce, error_symbols
from .base import Law, LawContext, LawEquations, column, gain, gain_and_inverse, inverse_gain_times

LYAPUNOV = "lyapunov"
MAX_N = 12  # the most error components an aim function may name


@functools.lru_cache(maxsize=256)
def _parsed(text: str, n: int, names: tuple, what: str, extra: tuple) -> sp.Expr:
    symbols = {f"e{i + 1}": s for i, s in enumerate(error_symbols(n))}
    symbols["t"] = TIME
    symbols.update({k: v for k, v in zip(extra, (GRAD_W, GAMMA_P))})
    symbols.update(constant_symbols(dict.fromkeys(names, 0.0), field="constants", reserved=set()))
    return parse(text, symbols, what=what)


class SpeedGradientDesign(Law):
    """A speed-gradient law derived from an aim function Q(e, t) and a pseudo-gradient term psi.

    With ``aim="lyapunov"`` (Q = (1/2) e^T P e, P of the control) and ``psi="gamma_p*grad_w"`` it
    is the paper's law, equal to :class:`SpeedGradient` bit for bit.

    Parameters
    ----------
    aim : str
        The aim function Q(e, t) >= 0, a formula in e1..en, t and the named constants, e.g.
        ``"0.5*(4*e1**2 + 2*e1*e2 + e2**2)"``; or ``"lyapunov"``: Q = (1/2) e^T P e with the
        control's P (the paper's (31)).
    psi : str
        The pseudo-gradient term, applied to each component grad_w = phi_i(x) dQ/de_n: a formula
        in grad_w, gamma_p, e1..en, t and the named constants, e.g. ``"gamma_p*grad_w"`` (the paper's
        (33)) or ``"gamma_p*sign(grad_w)*abs(grad_w)**0.5"``.
    gamma : float, sequence or matrix
        Gamma of (24), symmetric positive definite (the paper: 120).
    gamma_p : float or sequence
        The gain named ``gamma_p`` in psi, one value or one per parameter, >= 0.
    constants : mapping of str to float, optional
        Named constants of the aim function and psi.
    theta_hat0 : sequence of float, optional
        The initial estimate (zeros by default).
    """

    name = "sg_design"

    def __init__(self, aim: str = LYAPUNOV, psi: str = "gamma_p*grad_w", gamma=120.0, gamma_p=1.0,
                 constants: Mapping[str, float] | None = None, theta_hat0=None):  # fmt: skip
        super().__init__(theta_hat0)
        for name, value in (("aim", aim), ("psi", psi)):
            if not isinstance(value, str):
                raise InputError(f"{name} must be a formula (text), got {check.show(value)}", field=name)
        self.aim, self.psi = aim, psi
        check.gain_shape("gamma", gamma)
        self.gamma = gamma
        self._diagonal = check.is_diagonal_gain(gamma)
        gp = check.numbers_array("gamma_p", gamma_p, kind="a number or a list")
        if gp.ndim > 1 or not np.all(np.isfinite(gp)) or np.any(gp < 0):
            raise InputError(f"gamma_p must be a number or a list of numbers >= 0, got {check.show(gamma_p)}",
                             field="gamma_p")  # fmt: skip
        self.gamma_p = gamma_p
        self.constants = dict(constants or {})
        constant_symbols(self.constants, field="constants",
                         reserved={f"e{i + 1}" for i in range(MAX_N)} | {"t", "grad_w", "gamma_p"})  # fmt: skip
        self.aim_expr(self._order_named() or 1)  # errors where the formulas are given
        self.psi_expr(self._order_named() or 1)

    # -- the formulas ------------------------------------------------------------------------

    def _order_named(self) -> int:
        """The largest i of the e_i the formulas name (0 if none)."""
        import re

        found = [int(m) for text in (self.aim, self.psi) for m in re.findall(r"\be(\d+)\b", text)
                 if f"e{m}" not in self.constants]  # fmt: skip
        return max(found, default=0)

    @property
    def is_lyapunov(self) -> bool:
        return self.aim.strip() == LYAPUNOV

    def aim_expr(self, n: int) -> sp.Expr | None:
        """Q over e1..en, t and the constants' symbols (None for the Lyapunov aim)."""
        if self.is_lyapunov:
            return None
        return _parsed(self.aim, n, tuple(self.constants), "the aim function Q(e, t)", ())

    def psi_expr(self, n: int) -> sp.Expr:
        """psi as a formula of grad_w (one component), gamma_p, e, t and the constants' symbols."""
        expr = _parsed(self.psi, n, tuple(self.constants), "psi", ("grad_w", "gamma_p"))
        return expr

    def constant_values(self) -> dict[sp.Symbol, float]:
        return {sp.Symbol(f"c_{k}", real=True): float(v) for k, v in self.constants.items()}

    def check_plant(self, plant) -> None:
        if self._order_named() > plant.n:
            raise InputError(f"the aim function or psi names e{self._order_named()}, but the plant has order "
                             f"{plant.n}", field="aim")  # fmt: skip

    # -- numbers -------------------------------------------------------------------------------

    def gamma_p_values(self, r: int) -> np.ndarray:
        gp = np.atleast_1d(np.asarray(self.gamma_p, dtype=float))
        if gp.size == 1:
            return np.full(r, float(gp[0]))
        if gp.size != r:
            raise InputError(f"gamma_p has {gp.size} values but the basis has {r} functions", field="gamma_p")
        return gp

    def parameters(self, plant) -> dict[str, np.ndarray]:
        G = check.gain_matrix("gamma", self.gamma, plant.r)
        Gamma, Gamma_inv = gain_and_inverse(G, self._diagonal)
        return {
            **super().parameters(plant),
            "Gamma": Gamma,
            "Gamma_inv": Gamma_inv,
            "gamma_p": self.gamma_p_values(plant.r),
            **{f"c_{k}": np.array([float(v)]) for k, v in self.constants.items()},
        }

    def check_loop(self, plant, control) -> None:
        """Fradkov's conditions on this plant and control: a failing one refuses the law, an undecided one warns."""
        enforce(self, plant, control)

    def conditions(self, plant, control):
        return check_design(self, plant, control, refuse=False)

    # -- equations -----------------------------------------------------------------------------

    def equations(self, ctx: LawContext) -> LawEquations:
        G, Ginv = gain(ctx, "Gamma", self._diagonal), gain(ctx, "Gamma_inv", self._diagonal)
        th0 = ctx.param("theta_hat0")
        gp = ctx.param("gamma_p")
        consts = {sp.Symbol(f"c_{k}", real=True): ctx.param(f"c_{k}")[0] for k in self.constants}
        e = column(ctx.e)
        n = ctx.n
        if self.is_lyapunov:
            Q = sum(e.T * ctx.P * e) / 2
            dq = ctx.s  # B^T grad_e Q = B^T P e = s
            Qtext = "(1/2) e^T P e"
        else:
            mine = error_symbols(n)
            Q = self.aim_expr(n).subs({**dict(zip(mine, ctx.e)), **consts})
            dq = ctx.signal("dQ_den", sp.diff(Q, ctx.e[n - 1]))
            Qtext = self.aim
        z = column(ctx.state("int_grad_w", ctx.r))
        phi = column(ctx.phi)
        grad_w = phi * dq
        f = self.psi_expr(n).subs({**dict(zip(error_symbols(n), ctx.e)), **consts})
        psi = column([f.subs({GRAD_W: grad_w[i], GAMMA_P: gp[i]}) for i in range(ctx.r)])
        theta_hat = th0 - psi - G * z
        wv = theta_hat - column(ctx.theta) + psi  # theta_tilde + psi
        V = Q + (wv.T * Ginv * wv)[0] / 2
        return LawEquations(
            theta_hat=list(theta_hat),
            dz=list(grad_w),
            z0=[0] * ctx.r,
            seat=inverse_gain_times(
                G, Ginv, th0 - psi - column(ctx.theta_hat), self._diagonal
            ),  # theta_hat = th0 - psi - Gamma z
            V=V,
            V_text=f"{Qtext} + (1/2) (theta_tilde + psi)^T Gamma^-1 (theta_tilde + psi)",
            Vdot="-(1/2) e^T Q e - psi^T grad_w"
            if self.is_lyapunov
            else "-rho(Q) - psi^T grad_w at most: V' = w(e, theta, t) - psi^T grad_w with w(e, theta, t) <= -rho(Q)",
            derived={
                "Q": Qtext,
                "B^T grad_e Q": "s = B^T P e" if self.is_lyapunov else sp.diff(Q, ctx.e[n - 1]),
                "grad_w": "phi(x) B^T grad_e Q",
                "psi": self.psi,
            },  # fmt: skip
        )
