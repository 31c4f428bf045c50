"""The template of every kernel module (a real module, so that linters and editors see it).

:func:`adaptcomp.engine.source_of` copies this file and replaces each
named block -- the lines from ``# <<NAME`` to ``# NAME>>`` -- by generated code;
every block must be filled, and nothing is inserted anywhere else.  The
placeholders below only say what each block defines.  Outside the blocks is the
fixed part, which knows no law, no metric and no integration method:

* ``run``: one run, every m-th step recorded (``simulate``), and ``start_run``, its start and the run in
  one call;
* ``one_run``/``run_batch``: many runs in parallel, keeping only the raw slots of
  the metrics (and optionally a decimated trace) (sweeps);
* ``run_sampled``, ``one_run_sampled``, ``run_batch_sampled``: the same for a
  sampled-data loop (``docs/realism.md``), where a "step" is a sample period Ts and the
  plant takes p[TS_OFF + 1] RK4 substeps of it with the control held.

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
# the sampled-data loop (docs/realism.md): the order, the law's states, the sample program's memories (the last
# NM states of y)
N, NZ, NM = 1, 0, 0
TS_OFF = 0  # p[TS_OFF] = Ts, p[TS_OFF + 1] = the plant's substeps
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

# <<project


@njit
def project(t, x, y, p):
    """The law's state in y after its projection onto the box, given the state (or measurement) x."""


# project>>

# <<sampled
# the sample program's stages (adaptcomp.program) and the controller's and the truth's functions around them


@njit
def measure(k, ts, y, p, ym, mn):
    """The measurement y_k of the true state in y into ym; the sensors' memories for the next sample into mn."""


@njit
def start(ts, y, p, ym):
    """At a reset, after measure: the memories' first values into y, the measurement's overrides into ym."""


@njit
def ctrl(t, ym, y, p, rb, o):
    """The controller at a sample from the measurement ym: every signal, the outputs o (u: the command)."""


@njit
def actuate(ts, y, p, ym, o, mn):
    """The applied u from the command in o (the delay, the rate limit), the true error and the measurement in o;
    the actuator's memories for the next sample into mn."""


@njit
def law_rate(t, ym, y, p, rb, o, dz):
    """The law's state derivative at a sample, given the applied u in o."""


@njit
def plant_rhs(t, y, u, p, rb, dy):
    """The truth's y' between samples with u held (zero for the law's states and the memory)."""


@njit
def plant_substeps(t, h, nsub, y, p, rb, o, K, yt):
    """nsub RK4 steps of the truth from t with the applied u in o held (the law's states and the memory do not
    move)."""


@njit
def init_law(t, ym, y0, p, rb):
    """The law's initial state from the first measurement ym."""


@njit
def remember(y, mn):
    """The memories for the next sample, from mn into y."""


# sampled>>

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
def _record(Y, O, rec, y, o):
    """Row rec of Y and O (element by element: numba types a slice assignment for a second or more)."""
    for j in range(NY):
        Y[rec, j] = y[j]
    for j in range(NO):
        O[rec, j] = o[j]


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
        _record(Y, O, 0, y, o)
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
            _record(Y, O, rec, y, o)
            bad = check_outputs(o, skip)
            rec += 1
            if bad >= 0:
                return SIGNAL_NONFINITE, i + 1, bad, rec
    return OK, i1, -1, rec


def start_run(t0, dt, nsteps, rec_every, bound, skip, p, block, cuts):
    """refs, init and run from step 0 to nsteps, as one call (the C kernel's ac_start_run does them in
    one ctypes call), on the arrays of one block (``engine.run_block``: x0, y0 receiving y(t0), T, Y, O and the
    figures). Returns run's figures, written at the block's end too. Plain Python: numba compiles nothing more."""
    x0, y0, T = block[cuts[0] : cuts[1]], block[cuts[1] : cuts[2]], block[cuts[2] : cuts[3]]
    Y = block[cuts[3] : cuts[4]].reshape(T.size, NY)
    O = block[cuts[4] : cuts[5]].reshape(T.size, NO)  # noqa: E741
    rb = np.empty(NR)
    refs(t0, p, rb)
    init(t0, x0, p, rb, y0)
    out = run(t0, dt, nsteps, 0, nsteps, rec_every, bound, skip, y0.copy(), p, T, Y, O, 0)
    block[cuts[5] : cuts[6]].view(np.int64)[:] = out
    return tuple(int(v) for v in out)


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
    o = np.zeros(NO)  # 0: an output a kernel specialised to some metrics does not compute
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


# -- the sampled-data loop ----------------------------------------------------------------------


@njit(cache=True, error_model="numpy", nogil=True)
def _mix(x):
    """SplitMix64's finalizer: a bijective hash of a 64-bit counter."""
    x = x + np.uint64(0x9E3779B97F4A7C15)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@njit(cache=True, error_model="numpy", nogil=True)
def normal(seed, run, k, ch):
    """A standard normal number that is a pure function of (seed, run, sample k, channel ch)."""
    h = _mix(np.uint64(seed))
    h = _mix(h ^ np.uint64(run))
    c = h ^ ((np.uint64(k) << np.uint64(8)) | np.uint64(2 * ch))
    u1 = (float(_mix(c) >> np.uint64(11)) + 1.0) * 1.1102230246251565e-16
    u2 = float(_mix(c ^ np.uint64(1)) >> np.uint64(11)) * 1.1102230246251565e-16
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True, error_model="numpy", nogil=True)
def init_sampled(t0, ts, x0, p, rb, ym, y0):
    """y(0): the plant's and the reference's initial states, the memory, then the law's from y_0."""
    refs(t0, p, rb)
    init(t0, x0, p, rb, y0)
    mn = np.empty(max(NM, 1))
    measure(0, ts, y0, p, ym, mn)
    start(ts, y0, p, ym)
    init_law(t0, ym, y0, p, rb)
    project(t0, ym, y0, p)


@njit(cache=True, error_model="numpy", nogil=True)
def sample(t, k, ts, y, p, rb, ym, o, dz, mn, given):
    """Sample k at t: the sample program (measure, project, control, actuate) and the law's rate.

    On return o holds the recorded signals (u the applied control, e the true error, y the
    measurement), dz the law's rate and mn the memories for the next sample; y is unchanged
    but for the projection (idempotent: a repeated sample is the same).  ``given``: rb
    already holds the reference at t (a controller fed by its own trajectory).
    """
    measure(k, ts, y, p, ym, mn)
    project(t, ym, y, p)  # the law's state is clipped before its use
    if not given:
        refs(t, p, rb)
    ctrl(t, ym, y, p, rb, o)
    actuate(ts, y, p, ym, o, mn)
    law_rate(t, ym, y, p, rb, o, dz)


@njit(cache=True, error_model="numpy", nogil=True)
def law_euler(ts, y, dz):
    """The law's state from sample k to k + 1: c_{k+1} = c_k + Ts rate_k (forward Euler)."""
    for j in range(NZ):
        y[N + j] += ts * dz[j]


@njit(cache=True, error_model="numpy", nogil=True)
def advance(t, ts, h, nsub, y, p, rb, o, dz, mn, K, yt):
    """From sample k to k + 1: the law by forward Euler, the plant by nsub RK4 steps with the applied u held, the
    memories."""
    law_euler(ts, y, dz)
    plant_substeps(t, h, nsub, y, p, rb, o, K, yt)
    remember(y, mn)


@njit(cache=True, error_model="numpy", nogil=True)
def run_sampled(t0, dt, nsteps, i0, i1, rec_every, bound, skip, y, p, T, Y, O, rec):
    """:func:`run` for a sampled-data loop: dt is Ts, a step is a sample (N + 1 samples, k = 0..N)."""
    ts = dt
    nsub = int(p[TS_OFF + 1])
    h = ts / nsub
    K = np.empty((4, NY))
    yt = np.empty(NY)
    rb = np.empty(NR)
    ym = np.empty(N)
    o = np.empty(NO)
    dz = np.empty(max(NZ, 1))
    mn = np.empty(max(NM, 1))
    t = t0 + i0 * ts
    sample(t, i0, ts, y, p, rb, ym, o, dz, mn, False)
    if i0 == 0:
        T[0] = t0
        _record(Y, O, 0, y, o)
        bad = check_outputs(o, skip)
        if bad >= 0:
            return SIGNAL_NONFINITE, 0, bad, 1
        rec = 1
    for i in range(i0, i1):
        advance(t, ts, h, nsub, y, p, rb, o, dz, mn, K, yt)
        t = t0 + (i + 1) * ts
        bad = check_state(y, bound)
        if bad >= 0:
            return STATE_BOUND, i + 1, bad, rec
        sample(t, i + 1, ts, y, p, rb, ym, o, dz, mn, False)
        if (i + 1) % rec_every == 0 or i + 1 == nsteps:
            T[rec] = t
            _record(Y, O, rec, y, o)
            bad = check_outputs(o, skip)
            rec += 1
            if bad >= 0:
                return SIGNAL_NONFINITE, i + 1, bad, rec
    return OK, i1, -1, rec


@njit(cache=True, error_model="numpy", nogil=True)
def one_run_sampled(t0, dt, nsteps, bound, skip, opts, x0, p, raw, trace, trace_every):
    """:func:`one_run` for a sampled-data loop; Ts and the substeps come from p (they may vary by run)."""
    ts = p[TS_OFF]
    nsub = int(p[TS_OFF + 1])
    h = ts / nsub
    ns = int(round(dt * nsteps / ts))
    y = np.empty(NY)
    rb = np.empty(NR)
    ym = np.empty(N)
    init_sampled(t0, ts, x0, p, rb, ym, y)
    for j in range(NY):
        if not (abs(y[j]) <= bound):
            return INITIAL_NONFINITE, 0, j
    K = np.empty((4, NY))
    yt = np.empty(NY)
    o = np.zeros(NO)
    dz = np.empty(max(NZ, 1))
    mn = np.empty(max(NM, 1))
    sample(t0, 0, ts, y, p, rb, ym, o, dz, mn, False)
    bad = check_outputs(o, skip)
    if bad >= 0:
        return SIGNAL_NONFINITE, 0, bad
    metrics_start(t0, o, p, opts, raw)
    rec = 0
    if trace_every > 0:
        _trace(trace, 0, y, o)
        rec = 1
    for i in range(ns):
        t = t0 + i * ts
        tn = t0 + (i + 1) * ts
        advance(t, ts, h, nsub, y, p, rb, o, dz, mn, K, yt)
        bad = check_state(y, bound)
        if bad >= 0:
            return STATE_BOUND, i + 1, bad
        sample(tn, i + 1, ts, y, p, rb, ym, o, dz, mn, False)
        bad = check_outputs(o, skip)
        if bad >= 0:
            return SIGNAL_NONFINITE, i + 1, bad
        metrics_step(tn, tn - t, o, p, opts, raw)
        if trace_every > 0 and ((i + 1) % trace_every == 0 or i + 1 == ns) and rec < trace.shape[0]:
            _trace(trace, rec, y, o)
            rec += 1
    return OK, ns, -1


@njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def run_batch_sampled(t0, dt, nsteps, bound, skip, opts, X0, params, RAW, STATUS, TRACE, trace_every):
    for j in prange(X0.shape[0]):
        code, done, index = one_run_sampled(t0, dt, nsteps, bound, skip, opts, X0[j], params[j], RAW[j], TRACE[j],
                                            trace_every)  # fmt: skip
        STATUS[j, 0] = code
        STATUS[j, 1] = done
        STATUS[j, 2] = index


# -- the discrete controller (adaptcomp.Controller): the sampled loop's controller, fed by measurements --------


@njit(cache=True, error_model="numpy", nogil=True)
def ctl_reset(t0, ts, yin, y, p, rb, ym, given):
    """The controller's state in y from the first measurement yin at t0: the memory's, then the law's.

    The same as :func:`init_sampled` for the controller's part of y (the plant's slots hold the
    measurement, the others are zero).  Returns the index of a non-finite measurement or state, or -1.
    """
    for j in range(N):
        if not math.isfinite(yin[j]):
            return j
    for j in range(NY):
        y[j] = 0.0
    for j in range(N):
        y[j] = yin[j]
    if not given:
        refs(t0, p, rb)
    mn = np.empty(max(NM, 1))
    measure(0, ts, y, p, ym, mn)
    start(ts, y, p, ym)
    init_law(t0, ym, y, p, rb)
    project(t0, ym, y, p)
    for j in range(N, N + NZ):
        if not math.isfinite(y[j]):
            return j
    return -1


@njit(cache=True, error_model="numpy", nogil=True)
def ctl_step(t, k, ts, yin, y, p, rb, ym, o, dz, mn, given, skip):
    """One sample of the controller: the measurement yin at t in, the applied u (in o) out.

    Exactly the controller of a sampled-data run (:func:`sample`, then the law's Euler step and
    the memory), so that its u_k and theta_hat_k are the run's, bit for bit.  Returns -1, or
    the index of a non-finite measurement (0..N-1) or N + the index of a non-finite signal.
    """
    for j in range(N):
        if not math.isfinite(yin[j]):
            return j
        y[j] = yin[j]
    sample(t, k, ts, y, p, rb, ym, o, dz, mn, given)
    bad = check_outputs(o, skip)
    if bad >= 0:
        return N + bad
    law_euler(ts, y, dz)
    remember(y, mn)
    return -1


@njit(cache=True, error_model="numpy", nogil=True)
def ctl_run(T, k0, ts, Yin, R, y, p, rb, ym, o, dz, mn, given, skip, iu, ith, U, TH):
    """ctl_step over the samples of a log: U[i] (o[iu]) and TH[i] (o[ith:]) from T[i], Yin[i] (and R[i] if given).

    Returns (the number of samples done, the code of ctl_step that stopped it or -1).
    """
    for i in range(T.shape[0]):
        if given:
            for j in range(R.shape[1]):
                rb[j] = R[i, j]
        bad = ctl_step(T[i], k0 + i, ts, Yin[i], y, p, rb, ym, o, dz, mn, given, skip)
        if bad >= 0:
            return i, bad
        U[i] = o[iu]
        for j in range(TH.shape[1]):
            TH[i, j] = o[ith + j]
    return T.shape[0], -1
