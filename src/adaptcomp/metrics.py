"""Tracking, convergence and Lyapunov figures of a simulated run."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import trapezoid

from . import _validate as check


def stays_below_after(time: np.ndarray, y: np.ndarray, tol: float) -> float:
    """The first time after which |y| stays below ``tol`` (inf if it never does)."""
    above = np.flatnonzero(~(np.abs(y) < tol))
    if above.size == 0:
        return float(time[0])
    last = above[-1]
    return float(time[last + 1]) if last + 1 < time.size else math.inf


def largest_increase(v: np.ndarray) -> float:
    """max over t2 >= t1 of V(t2) - V(t1): how far V ever rose above an earlier value."""
    if v.size == 0:
        return math.nan
    return float(np.max(v - np.minimum.accumulate(v)))


def compute(res, *, after: float | None = None, tol: float = 0.01, theta_tol: float = 0.01) -> dict[str, float]:
    """The metrics of :meth:`adaptcomp.Result.metrics`; see there."""
    t = res.time
    if after is None:
        after = float(t[0] + 0.5 * (t[-1] - t[0]))
    after = check.real("after", after)
    tol = check.real("tol", tol, positive=True)
    theta_tol = check.real("theta_tol", theta_tol, positive=True)
    out: dict[str, float] = {}
    n = res.e.shape[1]
    late = t >= after - 1e-12
    for i in range(n):
        ei = res.e[:, i]
        out[f"iae_e{i + 1}"] = float(trapezoid(np.abs(ei), t))
        out[f"ise_e{i + 1}"] = float(trapezoid(ei * ei, t))
        out[f"max_abs_e{i + 1}_after"] = float(np.max(np.abs(ei[late]))) if late.any() else math.nan
    out["settling_time_e1"] = stays_below_after(t, res.e[:, 0], tol)
    tt = res.theta_tilde
    for i in range(tt.shape[1]):
        out[f"theta_tilde_final{i + 1}"] = float(tt[-1, i])
    out["theta_tilde_final_norm"] = float(np.linalg.norm(tt[-1]))
    for i in range(tt.shape[1]):
        out[f"theta_conv_time{i + 1}"] = stays_below_after(t, tt[:, i], theta_tol)
    out["theta_conv_time"] = max(out[f"theta_conv_time{i + 1}"] for i in range(tt.shape[1]))
    out["control_effort"] = float(trapezoid(res.u * res.u, t))
    if res.V is not None:
        inc = largest_increase(res.V)
        out["V_max_increase"] = inc
        out["V_max_increase_rel"] = float(inc / res.V[0]) if res.V[0] > 0 else math.nan
    else:
        out["V_max_increase"] = math.nan
        out["V_max_increase_rel"] = math.nan
    out["after"] = after
    out["tol"] = tol
    out["theta_tol"] = theta_tol
    return out
