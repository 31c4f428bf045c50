"""Liao & Chien (2000), (10), (12)-(14):

    theta_hat = z - g(|x2|),   z' = g'(|x2|) (u - theta_hat sgn x2) sgn x2 - 2 s sgn x2,
    0 < K_min <= g' <= K_max.

The review prints (12) with + 2 e^T P B sgn(x2); that sign belongs to e = x^d - x.
With e = x - x^d, as here, the coupling term is - 2 s sgn(x2) (docs/math.md).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .. import _validate as check
from ..errors import InputError
from ._coulomb import CoulombObserver


class LiaoChien(CoulombObserver):
    """The exponentially stable adaptive friction compensator of Liao & Chien.

    V = e^T P e + (1/2) theta_tilde^2, V' = -e^T Q e - g'(|x2|) theta_tilde^2
    <= -c V with c = min(lambda_min(Q) / lambda_max(P), 2 K_min).

    Parameters
    ----------
    g : str
        g(v) as a formula in v (and named constants); default ``"v"``.
    k_min, k_max : float
        The bounds 0 < K_min <= g' <= K_max, checked on [0, v_max].
    v_max : float
        The largest speed of the condition check.
    constants : mapping, optional
    theta_hat0 : sequence of one float, optional
    """

    name = "liao_chien"
    coupling = True

    def __init__(
        self,
        g: str = "v",
        k_min: float = 0.1,
        k_max: float = 10.0,
        v_max: float = 10.0,
        constants: Mapping[str, float] | None = None,
        theta_hat0=None,
    ):
        super().__init__(theta_hat0)
        self._init_g(g, constants, k_max, v_max)
        self.k_min = check.real("k_min", k_min, positive=True)
        if self.k_min > self.k_max:
            raise InputError(f"k_min = {self.k_min:g} must be <= k_max = {self.k_max:g}", field="k_min")

    def check_conditions(self) -> None:
        self.check_g(k_min=self.k_min, k_max=self.k_max, v_max=self.v_max, strict_max=False)

    def decay_rate(self, control) -> float:
        """c = min(lambda_min(Q) / lambda_max(P), 2 K_min): V(t) <= V(0) exp(-c t)."""
        P = control.P()
        return float(min(np.linalg.eigvalsh(control.Q).min() / np.linalg.eigvalsh(P).max(), 2 * self.k_min))
