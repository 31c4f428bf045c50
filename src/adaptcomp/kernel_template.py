"""The template of every kernel module (a real module, so that linters and editors see it).

:func:`adaptcomp.codegen.module_source` copies this file and replaces each
named block -- the lines from ``# <<NAME`` to ``# NAME>>`` -- by generated code;
every block must be filled, and nothing is inserted anywhere else.  The
placeholders below only say what each block defines.  Outside the blocks is the
fixed part, which knows no law, no metric and no integration method:

* ``run``: one run, every m-th step recorded (``simulate``);
* ``one_run``/``run_batch``: many runs in parallel, keeping only the raw slots of
  the metrics (and optionally a decimated trace) (sweeps).

Both return a status of :class:`adaptcomp.status.Status` (its codes are the
constants of the ``constants`` block), the number of steps done and the index of
the state or signal the status is about (-1 if none).  The time of step i is
t0 + i*dt, with no accumulated rounding.
"""

import math

import numpy as np
from numba import njit, prange

# <<constants
NY = 1  # length of the integrated state y = [x, z]
NO = 1  # number of recorded signals
NR = 1  # number of reference values (x^d and x1d^(n))
NS = 1  # stages of the integration method
NRB = 1  # reference buffers of a step (one per distinct time of a stage)
OK, STATE_BOUND, SIGNAL_NONFINITE, INITIAL_NONFINITE = 0, 1, 2, 3
# constants>>

# <<loop


@njit
def refs(t, p, rb):
    """x^d and x1d^(n) at time t into rb."""


@njit
def rhs(t, y, p, rb, dy):
    """y' = f(t, y) given the reference rb."""


@njit
def rhs_out(t, y, p, rb, dy, o):
    """y' and the recorded signals o, computed together."""


@njit
def init(t, x0, p, rb, y0):
    """y(0) from x(0)."""


# loop>>

# <<step


@njit
def step(t, tn, dt, y, p, RB, K, yt, o):
    """One step from (t, y) to tn, given K[0] = f(t, y) and RB[0] = refs(t).  On return y is
    the new state, RB[0] = refs(tn), K[0] = f(tn, y) and o = the recorded signals at (tn, y)."""


# step>>

# <<metrics


@njit
def metrics_start(t, o, p, opts, raw):
    """Start the raw slots of the metrics at the first sample."""


@njit
def metrics_step(t, h, o, p, opts, raw):
    """Advance them by the sample at time t, h after the previous one."""


# metrics>>


@njit(cache=True, error_model="numpy", nogil=True)
def check_state(y, bound):
    for j in range(y.shape[0]):
        if not (abs(y[j]) <= bound):
            return j
    return -1


@njit(cache=True, error_model="numpy", nogil=True)
def check_outputs(o, skip):
    for j in range(o.shape[0]):
        if j != skip and not math.isfinite(o[j]):
            return j
    return -1


@njit(cache=True, error_model="numpy", nogil=True)
def sampled(t, p, off, m, hold):
    """r(t) from m samples in p: times p[off:off+m], values p[off+m:off+2m]; linear or held, constant outside."""
    if t <= p[off]:
        return p[off + m]
    if t >= p[off + m - 1]:
        return p[off + 2 * m - 1]
    lo, hi = 0, m - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if p[off + mid] <= t:
            lo = mid
        else:
            hi = mid
    if hold:
        return p[off + m + lo]
    t0, t1 = p[off + lo], p[off + hi]
    return p[off + m + lo] + (p[off + m + hi] - p[off + m + lo]) * (t - t0) / (t1 - t0)


@njit(cache=True, error_model="numpy", nogil=True)
def run(t0, dt, nsteps, i0, i1, rec_every, bound, skip, y, p, T, Y, O, rec):
    """Steps i0..i1-1 of a run of nsteps from y (updated in place); rec samples are recorded so far.

    Steps are counted from t0 as in one uninterrupted run (t = t0 + i dt), so a run done in
    segments (to show progress) is the same, bit for bit.  Returns (status, steps done, the
    index of a bad state or signal, the number of recorded samples).
    """
    K = np.empty((NS, NY))
    yt = np.empty(NY)
    RB = np.empty((NRB, NR))
    o = np.empty(NO)
    t = t0 + i0 * dt
    refs(t, p, RB[0])
    rhs_out(t, y, p, RB[0], K[0], o)
    if i0 == 0:
        T[0] = t0
        Y[0, :] = y
        O[0, :] = o
        bad = check_outputs(o, skip)
        if bad >= 0:
            return SIGNAL_NONFINITE, 0, bad, 1
        rec = 1
    for i in range(i0, i1):
        t = t0 + i * dt
        tn = t0 + (i + 1) * dt
        step(t, tn, dt, y, p, RB, K, yt, o)
        bad = check_state(y, bound)
        if bad >= 0:
            return STATE_BOUND, i + 1, bad, rec
        if (i + 1) % rec_every == 0 or i + 1 == nsteps:
            T[rec] = tn
            Y[rec, :] = y
            O[rec, :] = o
            bad = check_outputs(o, skip)
            rec += 1
            if bad >= 0:
                return SIGNAL_NONFINITE, i + 1, bad, rec
    return OK, i1, -1, rec


@njit(cache=True, error_model="numpy", nogil=True)
def _trace(trace, rec, y, o):
    for j in range(NY):
        trace[rec, j] = y[j]
    for j in range(NO):
        trace[rec, NY + j] = o[j]


@njit(cache=True, error_model="numpy", nogil=True)
def one_run(t0, dt, nsteps, bound, skip, opts, x0, p, raw, trace, trace_every):
    y = np.empty(NY)
    RB = np.empty((NRB, NR))
    refs(t0, p, RB[0])
    init(t0, x0, p, RB[0], y)
    for j in range(NY):
        if not (abs(y[j]) <= bound):
            return INITIAL_NONFINITE, 0, j
    K = np.empty((NS, NY))
    yt = np.empty(NY)
    o = np.empty(NO)
    rhs_out(t0, y, p, RB[0], K[0], o)
    bad = check_outputs(o, skip)
    if bad >= 0:
        return SIGNAL_NONFINITE, 0, bad
    metrics_start(t0, o, p, opts, raw)
    rec = 0
    if trace_every > 0:
        _trace(trace, 0, y, o)
        rec = 1
    for i in range(nsteps):
        t = t0 + i * dt
        tn = t0 + (i + 1) * dt
        step(t, tn, dt, y, p, RB, K, yt, o)
        bad = check_state(y, bound)
        if bad >= 0:
            return STATE_BOUND, i + 1, bad
        bad = check_outputs(o, skip)
        if bad >= 0:
            return SIGNAL_NONFINITE, i + 1, bad
        metrics_step(tn, tn - t, o, p, opts, raw)
        if trace_every > 0 and ((i + 1) % trace_every == 0 or i + 1 == nsteps) and rec < trace.shape[0]:
            _trace(trace, rec, y, o)
            rec += 1
    return OK, nsteps, -1


@njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def run_batch(t0, dt, nsteps, bound, skip, opts, X0, params, RAW, STATUS, TRACE, trace_every):
    for j in prange(X0.shape[0]):
        code, done, index = one_run(t0, dt, nsteps, bound, skip, opts, X0[j], params[j], RAW[j], TRACE[j],
                                    trace_every)  # fmt: skip
        STATUS[j, 0] = code
        STATUS[j, 1] = done
        STATUS[j, 2] = index
