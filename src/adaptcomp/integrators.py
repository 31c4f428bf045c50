"""The fixed-step integrators, as source text compiled into every kernel module.

They call the module's generated ``refs``, ``rhs`` and ``rhs_out`` and know
nothing of laws.  ``METHODS[name]`` is the code passed to a kernel.  The time of
step i is t0 + i*dt (no accumulated rounding).  The reference is evaluated once
per distinct time, and the first stage of a step is computed together with the
signals recorded at its start (``rhs_out``), so an RK4 step costs four loop
evaluations, recording included.

``run`` (one run, recorded) returns (status, steps_done, index, records):
status 0 = finished; 1 = state ``index`` non-finite or beyond ``bound``;
2 = recorded output ``index`` non-finite (``skip``: an output that is NaN by
design, such as V of a law without one, or -1).

``run_batch`` integrates many runs in parallel and keeps only the raw figures
of their metrics (see :mod:`adaptcomp.batch`), and optionally a decimated trace.
"""

METHODS = {"rk4": 0, "euler": 1}

SOURCE = '''
@njit(cache=True, error_model='numpy', nogil=True)
def step(method, t, tn, dt, y, p, rbh, rb1, k1, k2, k3, k4, yt, o):
    """One step from (t, y) to tn = t + dt, given k1 = f(t, y).  On return y is the new
    state, rb1 = refs(tn), k1 = f(tn, y) and o = the recorded signals at (tn, y)."""
    ny = y.shape[0]
    if method == 0:
        th = t + 0.5 * dt
        refs(th, p, rbh)
        for j in range(ny):
            yt[j] = y[j] + 0.5 * dt * k1[j]
        rhs(th, yt, p, rbh, k2)
        for j in range(ny):
            yt[j] = y[j] + 0.5 * dt * k2[j]
        rhs(th, yt, p, rbh, k3)
        for j in range(ny):
            yt[j] = y[j] + dt * k3[j]
        refs(tn, p, rb1)
        rhs(tn, yt, p, rb1, k4)
        for j in range(ny):
            y[j] = y[j] + (dt / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    else:
        for j in range(ny):
            y[j] = y[j] + dt * k1[j]
        refs(tn, p, rb1)
    rhs_out(tn, y, p, rb1, k1, o)


@njit(cache=True, error_model='numpy', nogil=True)
def check_state(y, bound):
    for j in range(y.shape[0]):
        if not (abs(y[j]) <= bound):
            return j
    return -1


@njit(cache=True, error_model='numpy', nogil=True)
def check_outputs(o, skip):
    for j in range(o.shape[0]):
        if j != skip and not math.isfinite(o[j]):
            return j
    return -1


@njit(cache=True, error_model='numpy', nogil=True)
def run(t0, dt, nsteps, method, rec_every, bound, skip, y0, p, T, Y, O):
    ny = y0.shape[0]
    y = y0.copy()
    k1 = np.empty(ny); k2 = np.empty(ny); k3 = np.empty(ny); k4 = np.empty(ny); yt = np.empty(ny)
    rbh = np.empty(NR); rb1 = np.empty(NR)
    o = np.empty(NO)
    refs(t0, p, rb1)
    rhs_out(t0, y, p, rb1, k1, o)
    T[0] = t0
    Y[0, :] = y
    O[0, :] = o
    bad = check_outputs(o, skip)
    if bad >= 0:
        return 2, 0, bad, 1
    rec = 1
    for i in range(nsteps):
        t = t0 + i * dt
        tn = t0 + (i + 1) * dt
        step(method, t, tn, dt, y, p, rbh, rb1, k1, k2, k3, k4, yt, o)
        bad = check_state(y, bound)
        if bad >= 0:
            return 1, i + 1, bad, rec
        if (i + 1) % rec_every == 0 or i + 1 == nsteps:
            T[rec] = tn
            Y[rec, :] = y
            O[rec, :] = o
            bad = check_outputs(o, skip)
            rec += 1
            if bad >= 0:
                return 2, i + 1, bad, rec
    return 0, nsteps, -1, rec
'''

# The batched kernel: one call integrates N runs of one structure (rows of X0 and P),
# in parallel over runs.  m layout per run (finished in adaptcomp.batch.finish):
# [iae_i, ise_i, maxafter_i] * n, last_e1, tt_final * r, last_th * r, effort, V0, Vinc
BATCH_SOURCE = '''
@njit(cache=True, error_model='numpy', nogil=True)
def one_run(t0, dt, nsteps, method, bound, skip, after, tol, theta_tol, x0, p, e_idx, th_idx, th_true_idx,
            u_idx, v_idx, m, trace, trace_every):
    n = e_idx.shape[0]
    r = th_idx.shape[0]
    ny = NY
    y = np.empty(ny)
    rbh = np.empty(NR); rb1 = np.empty(NR)
    refs(t0, p, rb1)
    init(t0, x0, p, rb1, y)
    for j in range(ny):
        if not (abs(y[j]) <= bound):
            return 3, 0, j
    k1 = np.empty(ny); k2 = np.empty(ny); k3 = np.empty(ny); k4 = np.empty(ny); yt = np.empty(ny)
    o = np.empty(NO)
    rhs_out(t0, y, p, rb1, k1, o)
    bad = check_outputs(o, skip)
    if bad >= 0:
        return 2, 0, bad
    for i in range(n):
        m[3 * i] = 0.0
        m[3 * i + 1] = 0.0
        m[3 * i + 2] = abs(o[e_idx[i]]) if t0 >= after - 1e-12 else -1.0
    base = 3 * n
    m[base] = -1.0 if abs(o[e_idx[0]]) < tol else 0.0
    for i in range(r):
        tt = o[th_idx[i]] - p[th_true_idx[i]]
        m[base + 1 + r + i] = -1.0 if abs(tt) < theta_tol else 0.0
    m[base + 1 + 2 * r] = 0.0
    vmin = o[v_idx] if v_idx >= 0 else 0.0
    m[base + 2 + 2 * r] = vmin
    m[base + 3 + 2 * r] = 0.0
    eprev = np.empty(n)
    for i in range(n):
        eprev[i] = o[e_idx[i]]
    uprev = o[u_idx]
    rec = 0
    if trace_every > 0:
        for j in range(ny):
            trace[0, j] = y[j]
        for j in range(NO):
            trace[0, ny + j] = o[j]
        rec = 1
    for s in range(nsteps):
        t = t0 + s * dt
        tn = t0 + (s + 1) * dt
        step(method, t, tn, dt, y, p, rbh, rb1, k1, k2, k3, k4, yt, o)
        bad = check_state(y, bound)
        if bad >= 0:
            return 1, s + 1, bad
        bad = check_outputs(o, skip)
        if bad >= 0:
            return 2, s + 1, bad
        h = tn - t
        late = tn >= after - 1e-12
        for i in range(n):
            a = o[e_idx[i]]
            b = eprev[i]
            m[3 * i] += 0.5 * h * (abs(a) + abs(b))
            m[3 * i + 1] += 0.5 * h * (a * a + b * b)
            if late and abs(a) > m[3 * i + 2]:
                m[3 * i + 2] = abs(a)
            eprev[i] = a
        if not (abs(o[e_idx[0]]) < tol):
            m[base] = s + 1.0
        for i in range(r):
            tt = o[th_idx[i]] - p[th_true_idx[i]]
            if not (abs(tt) < theta_tol):
                m[base + 1 + r + i] = s + 1.0
        ua = o[u_idx]
        m[base + 1 + 2 * r] += 0.5 * h * (ua * ua + uprev * uprev)
        uprev = ua
        if v_idx >= 0:
            v = o[v_idx]
            if v < vmin:
                vmin = v
            if v - vmin > m[base + 3 + 2 * r]:
                m[base + 3 + 2 * r] = v - vmin
        if trace_every > 0 and ((s + 1) % trace_every == 0 or s + 1 == nsteps) and rec < trace.shape[0]:
            for j in range(ny):
                trace[rec, j] = y[j]
            for j in range(NO):
                trace[rec, ny + j] = o[j]
            rec += 1
    for i in range(r):
        m[base + 1 + i] = o[th_idx[i]] - p[th_true_idx[i]]
    return 0, nsteps, -1


@njit(cache=True, error_model='numpy', nogil=True, parallel=True)
def run_batch(t0, dt, nsteps, method, bound, skip, after, tol, theta_tol, X0, P, e_idx, th_idx, th_true_idx,
              u_idx, v_idx, M, S, TRACE, trace_every):
    N = X0.shape[0]
    for j in prange(N):
        st, done, idx = one_run(t0, dt, nsteps, method, bound, skip, after, tol, theta_tol, X0[j], P[j], e_idx,
                                th_idx, th_true_idx, u_idx, v_idx, M[j], TRACE[j], trace_every)
        S[j, 0] = st
        S[j, 1] = done
        S[j, 2] = idx
'''
