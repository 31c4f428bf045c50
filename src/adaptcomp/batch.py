"""Many runs of one structure in one compiled call: the metrics of each, nothing else.

``run_batch(loop, X0, P, ...)`` integrates the rows of X0 (initial states) and P
(parameter vectors, see :meth:`ClosedLoop.pack`) with the batched kernel, in
parallel over runs, and returns their metrics exactly as :meth:`Result.metrics`
defines them (computed over every step), plus a status per run.  Memory is
O(N) for N runs, whatever the length of a run, unless a decimated trace is asked for.
"""

from __future__ import annotations

import math

import numpy as np

from .engine import kernel
from .integrators import METHODS
from .loop import ClosedLoop


def metric_names(n: int, r: int) -> list[str]:
    """The metric keys of :meth:`Result.metrics`, in a fixed order (without after/tol/theta_tol)."""
    names = []
    for i in range(n):
        names += [f"iae_e{i + 1}", f"ise_e{i + 1}", f"max_abs_e{i + 1}_after"]
    names.append("settling_time_e1")
    names += [f"theta_tilde_final{i + 1}" for i in range(r)] + ["theta_tilde_final_norm"]
    names += [f"theta_conv_time{i + 1}" for i in range(r)] + ["theta_conv_time"]
    names += ["control_effort", "V_max_increase", "V_max_increase_rel"]
    return names


def run_batch(loop: ClosedLoop, X0: np.ndarray, P: np.ndarray, *, t0: float, dt: float, nsteps: int,
              method: str = "rk4", bound: float = 1e6, after: float | None = None, tol: float = 0.01,
              theta_tol: float = 0.01, trace_every: int = 0):
    """Integrate N runs; returns (metrics dict of (N,) arrays, status (N, 3) int array, trace or None).

    status[j] = (code, steps_done, index): code 0 ok, 1 state ``index`` left the bound,
    2 output ``index`` became non-finite, 3 the initial state was not finite.
    """
    k = kernel(loop)
    n, r = loop.n, loop.r
    X0 = np.ascontiguousarray(X0, dtype=float)
    P = np.ascontiguousarray(P, dtype=float)
    N = X0.shape[0]
    if after is None:
        after = t0 + 0.5 * (nsteps * dt)
    col = {nm: i for i, nm in enumerate(loop.output_names)}
    e_idx = np.array([col[f"e{i + 1}"] for i in range(n)], dtype=np.int64)
    th_idx = np.array([col[f"theta_hat{i + 1}"] for i in range(r)], dtype=np.int64)
    th_true = np.arange(r, dtype=np.int64)            # theta is the first parameter block
    assert loop.blocks[0].name == "theta"
    v_idx = col["V"] if loop.has_V else -1
    skip = -1 if loop.has_V else col["V"]
    nraw = 3 * n + 4 + 2 * r
    M = np.zeros((N, nraw))
    S = np.zeros((N, 3), dtype=np.int64)
    nrec = (nsteps // trace_every + 1 + (1 if nsteps % trace_every else 0)) if trace_every > 0 else 0
    width = loop.n + loop.m + len(loop.outputs)
    TRACE = np.zeros((N, nrec, width)) if trace_every > 0 else np.zeros((N, 0, 0))
    k.module.run_batch(float(t0), float(dt), int(nsteps), METHODS[method], float(bound), skip, float(after),
                       float(tol), float(theta_tol), X0, P, e_idx, th_idx, th_true, col["u"], v_idx, M, S, TRACE,
                       int(trace_every))
    return finish(M, S, n, r, t0=t0, dt=dt, nsteps=nsteps, has_V=loop.has_V), S, (TRACE if trace_every else None)


def _stay_time(last: np.ndarray, t0: float, dt: float, nsteps: int) -> np.ndarray:
    """From the last step index where the signal was not below tolerance (-1: never)."""
    out = t0 + (last + 1.0) * dt
    out = np.where(last < 0, t0, out)
    return np.where(last >= nsteps, math.inf, out)


def finish(M, S, n, r, *, t0, dt, nsteps, has_V) -> dict[str, np.ndarray]:
    ok = S[:, 0] == 0
    out: dict[str, np.ndarray] = {}
    for i in range(n):
        out[f"iae_e{i + 1}"] = M[:, 3 * i]
        out[f"ise_e{i + 1}"] = M[:, 3 * i + 1]
        mx = M[:, 3 * i + 2].copy()
        out[f"max_abs_e{i + 1}_after"] = np.where(mx < 0, math.nan, mx)
    base = 3 * n
    out["settling_time_e1"] = _stay_time(M[:, base], t0, dt, nsteps)
    tt = M[:, base + 1: base + 1 + r]
    for i in range(r):
        out[f"theta_tilde_final{i + 1}"] = tt[:, i]
    out["theta_tilde_final_norm"] = np.linalg.norm(tt, axis=1)
    conv = [_stay_time(M[:, base + 1 + r + i], t0, dt, nsteps) for i in range(r)]
    for i in range(r):
        out[f"theta_conv_time{i + 1}"] = conv[i]
    out["theta_conv_time"] = np.max(np.column_stack(conv), axis=1)
    out["control_effort"] = M[:, base + 1 + 2 * r]
    if has_V:
        v0, inc = M[:, base + 2 + 2 * r], M[:, base + 3 + 2 * r]
        out["V_max_increase"] = inc
        with np.errstate(divide="ignore", invalid="ignore"):
            out["V_max_increase_rel"] = np.where(v0 > 0, inc / np.where(v0 > 0, v0, 1.0), math.nan)
    else:
        out["V_max_increase"] = np.full(M.shape[0], math.nan)
        out["V_max_increase_rel"] = np.full(M.shape[0], math.nan)
    for key in out:
        out[key] = np.where(ok, out[key], math.nan)
    return out
