/* The fixed part of the C backend's kernel (adaptcomp.cbackend): kernel_template.py's fixed part
 * (runs, batches, the controller's calls and their helpers), line for line, in C99.
 *
 * adaptcomp.cbackend puts the generated blocks -- the same blocks the numba module is made of
 * (adaptcomp.codegen.kernel_blocks), translated statement by statement -- where the marker
 * below is.  Arrays are row-major doubles; K has NY columns and RB has NR.  Every exported
 * function starts with ac_ and returns its figures through an array of int64.
 */
#include <math.h>
#include <stdint.h>

typedef int64_t i64;

static double sampled(double t, const double *p, i64 off, i64 m, i64 hold);
static double normal(i64 seed, i64 run, i64 k, i64 ch);
static double ipow(double a, i64 b);

/* GENERATED */

/* numba's power by a literal integer (numba.cpython.numbers.static_power_impl): by squaring */
static double ipow(double a, i64 b) {
    int invert = b < 0;
    i64 e = invert ? -b : b;
    double r = 1.0;
    while (e != 0) {
        if (e & 1) r *= a;
        e >>= 1;
        a *= a;
    }
    return invert ? 1.0 / r : r;
}

static i64 check_state(const double *y, double bound) {
    for (i64 j = 0; j < NY; j++)
        if (!(fabs(y[j]) <= bound)) return j;
    return -1;
}

static i64 check_outputs(const double *o, i64 skip) {
    for (i64 j = 0; j < NO; j++)
        if (j != skip && !isfinite(o[j])) return j;
    return -1;
}

static double sampled(double t, const double *p, i64 off, i64 m, i64 hold) {
    if (t <= p[off]) return p[off + m];
    if (t >= p[off + m - 1]) return p[off + 2 * m - 1];
    i64 lo = 0, hi = m - 1;
    while (hi - lo > 1) {
        i64 mid = (lo + hi) / 2;
        if (p[off + mid] <= t) lo = mid;
        else hi = mid;
    }
    if (hold) return p[off + m + lo];
    double t0 = p[off + lo], t1 = p[off + hi];
    return p[off + m + lo] + (p[off + m + hi] - p[off + m + lo]) * (t - t0) / (t1 - t0);
}

static uint64_t mix(uint64_t x) {
    x = x + UINT64_C(0x9E3779B97F4A7C15);
    x = (x ^ (x >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    x = (x ^ (x >> 27)) * UINT64_C(0x94D049BB133111EB);
    return x ^ (x >> 31);
}

static double normal(i64 seed, i64 run, i64 k, i64 ch) {
    uint64_t h = mix((uint64_t)seed);
    h = mix(h ^ (uint64_t)run);
    uint64_t c = h ^ (((uint64_t)k << 8) | (uint64_t)(2 * ch));
    double u1 = ((double)(mix(c) >> 11) + 1.0) * 1.1102230246251565e-16;
    double u2 = (double)(mix(c ^ UINT64_C(1)) >> 11) * 1.1102230246251565e-16;
    return sqrt(-2.0 * log(u1)) * cos(2.0 * 3.141592653589793 * u2);
}

/* row rec of Y and O (kernel_template.py's _record) */
static void record(double *Y, double *O, i64 rec, const double *y, const double *o) {
    for (i64 j = 0; j < NY; j++) Y[rec * NY + j] = y[j];
    for (i64 j = 0; j < NO; j++) O[rec * NO + j] = o[j];
}

/* what a run returns (kernel_template.py's tuple): status, steps done, the index it is about, samples recorded */
static void report(i64 *out, i64 status, i64 done, i64 index, i64 rec) {
    out[0] = status, out[1] = done, out[2] = index, out[3] = rec;
}

/* -- the continuous loop ---------------------------------------------------------------------- */

void ac_refs(double t, const double *p, double *rb) { refs(t, p, rb); }

void ac_init(double t, const double *x0, const double *p, double *rb, double *y0) { init(t, x0, p, rb, y0); }

/* out: status, steps done, the index of a bad state or signal, the number of recorded samples */
void ac_run(double t0, double dt, i64 nsteps, i64 i0, i64 i1, i64 rec_every, double bound, i64 skip, double *y,
            const double *p, double *T, double *Y, double *O, i64 rec, i64 *out) {
    double K[NS * NY], yt[NY], RB[NRB * NR + 1], o[NO];
    double t = t0 + i0 * dt;
    i64 bad;
    refs(t, p, RB);
    rhs_out(t, y, p, RB, K, o);
    out[3] = rec;
    if (i0 == 0) {
        T[0] = t0;
        record(Y, O, 0, y, o);
        bad = check_outputs(o, skip);
        if (bad >= 0) {
            report(out, SIGNAL_NONFINITE, 0, bad, 1);
            return;
        }
        rec = 1;
    }
    for (i64 i = i0; i < i1; i++) {
        t = t0 + i * dt;
        double tn = t0 + (i + 1) * dt;
        step(t, tn, dt, y, p, RB, K, yt, o);
        bad = check_state(y, bound);
        if (bad >= 0) {
            report(out, STATE_BOUND, i + 1, bad, rec);
            return;
        }
        if ((i + 1) % rec_every == 0 || i + 1 == nsteps) {
            T[rec] = tn;
            record(Y, O, rec, y, o);
            bad = check_outputs(o, skip);
            rec += 1;
            if (bad >= 0) {
                report(out, SIGNAL_NONFINITE, i + 1, bad, rec);
                return;
            }
        }
    }
    report(out, OK, i1, -1, rec);
}

/* kernel_template.py's start_run: ac_refs, ac_init and ac_run from step 0 to nsteps in one call (a
 * ctypes call costs microseconds, a tenth of a short run's overhead).  y0 receives y(t0). */
void ac_start_run(double t0, double dt, i64 nsteps, i64 rec_every, double bound, i64 skip, const double *x0,
                  const double *p, double *y0, double *T, double *Y, double *O, i64 *out) {
    double rb[NR + 1], y[NY];
    refs(t0, p, rb);
    init(t0, x0, p, rb, y0);
    for (i64 j = 0; j < NY; j++) y[j] = y0[j];
    ac_run(t0, dt, nsteps, 0, nsteps, rec_every, bound, skip, y, p, T, Y, O, 0, out);
}

/* -- the sampled-data loop -------------------------------------------------------------------- */

void ac_init_sampled(double t0, double ts, const double *x0, const double *p, double *rb, double *ym, double *y0) {
    double mn[NM + 1];
    refs(t0, p, rb);
    init(t0, x0, p, rb, y0);
    measure(0, ts, y0, p, ym, mn);
    start(ts, y0, p, ym);
    init_law(t0, ym, y0, p, rb);
    project(t0, ym, y0, p);
}

/* given: rb already holds the reference at t (a controller fed by its own trajectory) */
static void sample(double t, i64 k, double ts, double *y, const double *p, double *rb, double *ym, double *o,
                   double *dz, double *mn, int given) {
    measure(k, ts, y, p, ym, mn);
    project(t, ym, y, p);
    if (!given) refs(t, p, rb);
    ctrl(t, ym, y, p, rb, o);
    actuate(ts, y, p, ym, o, mn);
    law_rate(t, ym, y, p, rb, o, dz);
}

/* the law's state from sample k to k + 1: c_{k+1} = c_k + Ts rate_k (forward Euler) */
static void law_euler(double ts, double *y, const double *dz) {
    for (i64 j = 0; j < NZ; j++) y[N + j] += ts * dz[j];
}

static void advance(double t, double ts, double h, i64 nsub, double *y, const double *p, double *rb,
                    const double *o, const double *dz, const double *mn, double *K, double *yt) {
    law_euler(ts, y, dz);
    plant_substeps(t, h, nsub, y, p, rb, o, K, yt);
    remember(y, mn);
}

void ac_run_sampled(double t0, double dt, i64 nsteps, i64 i0, i64 i1, i64 rec_every, double bound, i64 skip,
                    double *y, const double *p, double *T, double *Y, double *O, i64 rec, i64 *out) {
    double ts = dt;
    i64 nsub = (i64)p[TS_OFF + 1];
    double h = ts / nsub;
    double K[4 * NY], yt[NY], rb[NR + 1], ym[N], o[NO], dz[NZ + 1], mn[NM + 1];
    double t = t0 + i0 * ts;
    i64 bad;
    sample(t, i0, ts, y, p, rb, ym, o, dz, mn, 0);
    out[3] = rec;
    if (i0 == 0) {
        T[0] = t0;
        record(Y, O, 0, y, o);
        bad = check_outputs(o, skip);
        if (bad >= 0) {
            report(out, SIGNAL_NONFINITE, 0, bad, 1);
            return;
        }
        rec = 1;
    }
    for (i64 i = i0; i < i1; i++) {
        advance(t, ts, h, nsub, y, p, rb, o, dz, mn, K, yt);
        t = t0 + (i + 1) * ts;
        bad = check_state(y, bound);
        if (bad >= 0) {
            report(out, STATE_BOUND, i + 1, bad, rec);
            return;
        }
        sample(t, i + 1, ts, y, p, rb, ym, o, dz, mn, 0);
        if ((i + 1) % rec_every == 0 || i + 1 == nsteps) {
            T[rec] = t;
            record(Y, O, rec, y, o);
            bad = check_outputs(o, skip);
            rec += 1;
            if (bad >= 0) {
                report(out, SIGNAL_NONFINITE, i + 1, bad, rec);
                return;
            }
        }
    }
    report(out, OK, i1, -1, rec);
}

/* -- batches: the metrics of many runs, nothing else (kernel_template.py's one_run, one_run_sampled) ---------- */

static void trace_row(double *tr, const double *y, const double *o) {
    for (i64 j = 0; j < NY; j++) tr[j] = y[j];
    for (i64 j = 0; j < NO; j++) tr[NY + j] = o[j];
}

/* status: code, steps done, the index of a bad state or signal */
static void stop(i64 *status, i64 code, i64 done, i64 index) {
    status[0] = code, status[1] = done, status[2] = index;
}

static void one_run(double t0, double dt, i64 nsteps, double bound, i64 skip, const double *opts, const double *x0,
                    const double *p, double *raw, double *trace, i64 ntrace, i64 trace_every, i64 *status) {
    double y[NY], RB[NRB * NR + 1], K[NS * NY], yt[NY];
    double o[NO] = {0}; /* 0: an output a specialised kernel does not compute */
    i64 bad;
    refs(t0, p, RB);
    init(t0, x0, p, RB, y);
    for (i64 j = 0; j < NY; j++)
        if (!(fabs(y[j]) <= bound)) {
            stop(status, INITIAL_NONFINITE, 0, j);
            return;
        }
    rhs_out(t0, y, p, RB, K, o);
    bad = check_outputs(o, skip);
    if (bad >= 0) {
        stop(status, SIGNAL_NONFINITE, 0, bad);
        return;
    }
    metrics_start(t0, o, p, opts, raw);
    i64 rec = 0;
    if (trace_every > 0) {
        trace_row(trace, y, o);
        rec = 1;
    }
    for (i64 i = 0; i < nsteps; i++) {
        double t = t0 + i * dt, tn = t0 + (i + 1) * dt;
        step(t, tn, dt, y, p, RB, K, yt, o);
        bad = check_state(y, bound);
        if (bad >= 0) {
            stop(status, STATE_BOUND, i + 1, bad);
            return;
        }
        bad = check_outputs(o, skip);
        if (bad >= 0) {
            stop(status, SIGNAL_NONFINITE, i + 1, bad);
            return;
        }
        metrics_step(tn, tn - t, o, p, opts, raw);
        if (trace_every > 0 && ((i + 1) % trace_every == 0 || i + 1 == nsteps) && rec < ntrace) {
            trace_row(trace + rec * (NY + NO), y, o);
            rec += 1;
        }
    }
    stop(status, OK, nsteps, -1);
}

static void one_run_sampled(double t0, double dt, i64 nsteps, double bound, i64 skip, const double *opts,
                            const double *x0, const double *p, double *raw, double *trace, i64 ntrace,
                            i64 trace_every, i64 *status) {
    double ts = p[TS_OFF];
    i64 nsub = (i64)p[TS_OFF + 1];
    double h = ts / nsub;
    i64 ns = (i64)rint(dt * nsteps / ts);
    double y[NY], rb[NR + 1], ym[N], K[4 * NY], yt[NY], dz[NZ + 1], mn[NM + 1];
    double o[NO] = {0};
    i64 bad;
    ac_init_sampled(t0, ts, x0, p, rb, ym, y);
    for (i64 j = 0; j < NY; j++)
        if (!(fabs(y[j]) <= bound)) {
            stop(status, INITIAL_NONFINITE, 0, j);
            return;
        }
    sample(t0, 0, ts, y, p, rb, ym, o, dz, mn, 0);
    bad = check_outputs(o, skip);
    if (bad >= 0) {
        stop(status, SIGNAL_NONFINITE, 0, bad);
        return;
    }
    metrics_start(t0, o, p, opts, raw);
    i64 rec = 0;
    if (trace_every > 0) {
        trace_row(trace, y, o);
        rec = 1;
    }
    for (i64 i = 0; i < ns; i++) {
        double t = t0 + i * ts, tn = t0 + (i + 1) * ts;
        advance(t, ts, h, nsub, y, p, rb, o, dz, mn, K, yt);
        bad = check_state(y, bound);
        if (bad >= 0) {
            stop(status, STATE_BOUND, i + 1, bad);
            return;
        }
        sample(tn, i + 1, ts, y, p, rb, ym, o, dz, mn, 0);
        bad = check_outputs(o, skip);
        if (bad >= 0) {
            stop(status, SIGNAL_NONFINITE, i + 1, bad);
            return;
        }
        metrics_step(tn, tn - t, o, p, opts, raw);
        if (trace_every > 0 && ((i + 1) % trace_every == 0 || i + 1 == ns) && rec < ntrace) {
            trace_row(trace + rec * (NY + NO), y, o);
            rec += 1;
        }
    }
    stop(status, OK, ns, -1);
}

/* rows j0..j1-1 of a batch; a row of X0 has nx values, of params np, of RAW nraw, of TRACE ntrace samples */
void ac_run_batch(double t0, double dt, i64 nsteps, double bound, i64 skip, const double *opts, const double *X0,
                  const double *params, double *RAW, i64 *STATUS, double *TRACE, i64 trace_every, i64 j0, i64 j1,
                  i64 nx, i64 np, i64 nraw, i64 ntrace, i64 sampled) {
    for (i64 j = j0; j < j1; j++) {
        (sampled ? one_run_sampled : one_run)(t0, dt, nsteps, bound, skip, opts, X0 + j * nx, params + j * np,
                                              RAW + j * nraw, TRACE + j * ntrace * (NY + NO), ntrace, trace_every,
                                              STATUS + 3 * j);
    }
}

/* -- the discrete controller (adaptcomp.Controller): kernel_template.py's ctl_reset, ctl_step, ctl_run ------- */

i64 ac_ctl_reset(double t0, double ts, const double *yin, double *y, const double *p, double *rb, double *ym,
                 i64 given) {
    double mn[NM + 1];
    for (i64 j = 0; j < N; j++)
        if (!isfinite(yin[j])) return j;
    for (i64 j = 0; j < NY; j++) y[j] = 0.0;
    for (i64 j = 0; j < N; j++) y[j] = yin[j];
    if (!given) refs(t0, p, rb);
    measure(0, ts, y, p, ym, mn);
    start(ts, y, p, ym);
    init_law(t0, ym, y, p, rb);
    project(t0, ym, y, p);
    for (i64 j = N; j < N + NZ; j++)
        if (!isfinite(y[j])) return j;
    return -1;
}

i64 ac_ctl_step(double t, i64 k, double ts, const double *yin, double *y, const double *p, double *rb, double *ym,
                double *o, double *dz, double *mn, i64 given, i64 skip) {
    for (i64 j = 0; j < N; j++) {
        if (!isfinite(yin[j])) return j;
        y[j] = yin[j];
    }
    sample(t, k, ts, y, p, rb, ym, o, dz, mn, (int)given);
    i64 bad = check_outputs(o, skip);
    if (bad >= 0) return N + bad;
    law_euler(ts, y, dz);
    remember(y, mn);
    return -1;
}

/* ac_ctl_step with its eight arrays' addresses in one (a Controller binds them once): a ctypes call costs
 * some 0.1 us an argument, a third of Controller.step's own time with all thirteen */
i64 ac_ctl_step_bound(double *const *a, double t, i64 k, double ts, i64 given, i64 skip) {
    return ac_ctl_step(t, k, ts, a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], given, skip);
}

/* out: the number of samples done, the code of ctl_step that stopped it or -1 */
void ac_ctl_run(const double *T, i64 m, i64 k0, double ts, const double *Yin, const double *R, i64 nr, double *y,
                const double *p, double *rb, double *ym, double *o, double *dz, double *mn, i64 given, i64 skip,
                i64 iu, i64 ith, i64 r, double *U, double *TH, i64 *out) {
    for (i64 i = 0; i < m; i++) {
        if (given)
            for (i64 j = 0; j < nr; j++) rb[j] = R[i * nr + j];
        i64 bad = ac_ctl_step(T[i], k0 + i, ts, Yin + i * N, y, p, rb, ym, o, dz, mn, given, skip);
        if (bad >= 0) {
            out[0] = i, out[1] = bad;
            return;
        }
        U[i] = o[iu];
        for (i64 j = 0; j < r; j++) TH[i * r + j] = o[ith + j];
    }
    out[0] = m, out[1] = -1;
}
