"""The fixed-step integrators, as source text compiled into every kernel module.

They call the module's generated ``rhs`` and ``outputs`` and know nothing of
laws.  Methods: ``METHODS[name]`` is the code passed to the kernel.  The time
of step i is t0 + i*dt (no accumulated rounding).

``run`` returns (status, steps_done, index, records):
status 0 = finished; 1 = state ``index`` non-finite or beyond ``bound``;
2 = recorded output ``index`` non-finite (``skip``: an output
that is NaN by design, such as V of a law without one, or -1).
"""

METHODS = {"rk4": 0, "euler": 1}

SOURCE = '''
@njit(cache=True, error_model='numpy', nogil=True)
def step(method, t, dt, y, p, k1, k2, k3, k4, yt):
    ny = y.shape[0]
    if method == 0:
        rhs(t, y, p, k1)
        for j in range(ny):
            yt[j] = y[j] + 0.5 * dt * k1[j]
        rhs(t + 0.5 * dt, yt, p, k2)
        for j in range(ny):
            yt[j] = y[j] + 0.5 * dt * k2[j]
        rhs(t + 0.5 * dt, yt, p, k3)
        for j in range(ny):
            yt[j] = y[j] + dt * k3[j]
        rhs(t + dt, yt, p, k4)
        for j in range(ny):
            y[j] = y[j] + (dt / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    else:
        rhs(t, y, p, k1)
        for j in range(ny):
            y[j] = y[j] + dt * k1[j]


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
    T[0] = t0
    Y[0, :] = y
    outputs(t0, y, p, O[0])
    bad = check_outputs(O[0], skip)
    if bad >= 0:
        return 2, 0, bad, 1
    rec = 1
    for i in range(nsteps):
        t = t0 + i * dt
        step(method, t, dt, y, p, k1, k2, k3, k4, yt)
        bad = check_state(y, bound)
        if bad >= 0:
            return 1, i + 1, bad, rec
        if (i + 1) % rec_every == 0 or i + 1 == nsteps:
            tn = t0 + (i + 1) * dt
            T[rec] = tn
            Y[rec, :] = y
            outputs(tn, y, p, O[rec])
            bad = check_outputs(O[rec], skip)
            rec += 1
            if bad >= 0:
                return 2, i + 1, bad, rec
    return 0, nsteps, -1, rec
'''
