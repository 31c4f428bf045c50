/* The fixed part of a lane library (adaptcomp.kernel.clanes): kernel_template.c's batch runs (one_run,
 * one_run_sampled) with L runs in lockstep.
 *
 * Every state, parameter, signal and accumulator is an array over the lanes: element j of lane l is a[j * L + l]
 * (AT(a, j, l)).  The generated functions, each lane_<name> of the scalar kernel's <name>, go where the marker
 * is.  A lane computes its run's numbers exactly as the scalar kernel does (the same operations in the same
 * order, no contraction): the lanes change when a number is computed, never what it is.
 *
 * A lane whose run stops (a state out of the bound, a signal not finite) records its status, step and index as
 * the scalar run does, and is masked: its state is frozen from then on and nothing more of it is written; the
 * other lanes go on.  Chunks of L rows are taken from a shared counter by every thread, so that threads do not
 * idle at the end of a batch; a chunk of fewer rows repeats its last row in the lanes left over and discards them.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>

typedef int64_t i64;

static double lane_sampled(double t, const double *p, i64 off, i64 m, i64 hold, int l);
static double normal(i64 seed, i64 run, i64 k, i64 ch);
static double ipow(double a, i64 b);
static void lane_bad_states(const double *restrict y, double bound, int *restrict bad);
static void lane_bad_signals(const double *restrict o, int *restrict bad);

/* GENERATED */

#define AT(a, j, l) ((a)[(j) * L + (l)])

/* kernel_template.c's ipow, mix and normal, their text (adaptcomp.kernel.clanes puts it here) */
/* SCALAR HELPERS */

/* kernel_template.c's sampled, of lane l's parameters */
static double lane_sampled(double t, const double *p, i64 off, i64 m, i64 hold, int l) {
    if (t <= AT(p, off, l)) return AT(p, off + m, l);
    if (t >= AT(p, off + m - 1, l)) return AT(p, off + 2 * m - 1, l);
    i64 lo = 0, hi = m - 1;
    while (hi - lo > 1) {
        i64 mid = (lo + hi) / 2;
        if (AT(p, off + mid, l) <= t) lo = mid;
        else hi = mid;
    }
    if (hold) return AT(p, off + m + lo, l);
    double t0 = AT(p, off + lo, l), t1 = AT(p, off + hi, l);
    return AT(p, off + m + lo, l) + (AT(p, off + m + hi, l) - AT(p, off + m + lo, l)) * (t - t0) / (t1 - t0);
}

/* kernel_template.c's check_state and check_outputs, of lane l */
static i64 lane_check_state(const double *y, double bound, int l) {
    for (i64 j = 0; j < NY; j++)
        if (!(fabs(AT(y, j, l)) <= bound)) return j;
    return -1;
}

static i64 lane_check_outputs(const double *o, i64 skip, int l) {
    for (i64 j = 0; j < NO; j++)
        if (j != skip && !isfinite(AT(o, j, l))) return j;
    return -1;
}

/* the checks of a step: STATES (the bound), SIGNALS (finite outputs) or both, in the scalar run's order */
enum { STATES = 1, SIGNALS = 2 };

/* a lane still running fails a check (no early exit: vectorized; skip is the generated checks' own) */
static int lane_any_bad(const double *y, const double *o, double bound, const int *live, int what) {
    int bad[L], any = 0;
    for (int l = 0; l < L; l++) bad[l] = 0;
    if (what & STATES) lane_bad_states(y, bound, bad);
    if (what & SIGNALS) lane_bad_signals(o, bad); /* the signals written: the others stay 0 */
    for (int l = 0; l < L; l++) any |= bad[l] & live[l];
    return any;
}

static void lane_stop(i64 *st, int l, i64 code, i64 done, i64 index) {
    st[3 * l] = code, st[3 * l + 1] = done, st[3 * l + 2] = index;
}

/* the lanes that stop at step `done`: each records why (the scalar run's checks, in its order) and is frozen */
static int lane_retire(const double *y, const double *o, double bound, i64 skip, int *live, double *frozen, i64 *st,
                       i64 done, int what) {
    int n = 0;
    for (int l = 0; l < L; l++) {
        if (!live[l]) continue;
        i64 bad = (what & STATES) ? lane_check_state(y, bound, l) : -1;
        i64 code = STATE_BOUND;
        if (bad < 0 && (what & SIGNALS)) {
            bad = lane_check_outputs(o, skip, l);
            code = SIGNAL_NONFINITE;
        }
        if (bad < 0) continue;
        lane_stop(st, l, code, done, bad);
        live[l] = 0;
        for (i64 j = 0; j < NY; j++) AT(frozen, j, l) = AT(y, j, l);
        n++;
    }
    return n;
}

/* a stopped lane's state back to where it stopped */
static void lane_freeze(double *y, const double *frozen, const int *live) {
    for (i64 j = 0; j < NY; j++)
        for (int l = 0; l < L; l++) AT(y, j, l) = live[l] ? AT(y, j, l) : AT(frozen, j, l);
}

/* a trace row of every lane still running (kernel_template.c's trace_row) */
static void lane_trace(double *const *tr, i64 rec, const double *y, const double *o, const int *live) {
    for (int l = 0; l < L; l++) {
        if (!live[l] || !tr[l]) continue;
        double *row = tr[l] + rec * (NY + NO);
        for (i64 j = 0; j < NY; j++) row[j] = AT(y, j, l);
        for (i64 j = 0; j < NO; j++) row[NY + j] = AT(o, j, l);
    }
}

/* the initial states checked (kernel_template.c's INITIAL_NONFINITE): a lane out of the bound stops at 0 and is
 * frozen at zeros; the lanes stopped */
static int lane_initial(double *y, double bound, int *live, double *frozen, i64 *st) {
    int stopped = 0;
    for (int l = 0; l < L; l++) {
        live[l] = 1;
        i64 bad = lane_check_state(y, bound, l);
        if (bad >= 0) {
            lane_stop(st, l, INITIAL_NONFINITE, 0, bad);
            live[l] = 0, stopped++;
            for (i64 j = 0; j < NY; j++) AT(frozen, j, l) = 0.0;
        }
    }
    if (stopped) lane_freeze(y, frozen, live);
    return stopped;
}

/* a step's checks (what: STATES, SIGNALS or both) on the lanes still running: those that fail stop at step `done`;
 * whether every lane has stopped */
static int lane_checked(const double *y, const double *o, double bound, i64 skip, int *live, double *frozen,
                        i64 *st, int *stopped, i64 done, int what) {
    if (lane_any_bad(y, o, bound, live, what)) *stopped += lane_retire(y, o, bound, skip, live, frozen, st, done, what);
    return *stopped == L;
}

/* -- the continuous run of L lanes (kernel_template.c's one_run) ------------------------------------------ */

static void lanes_run(double t0, double dt, i64 nsteps, double bound, i64 skip, const double *opts, const double *x0,
                      const double *p, double *raw, i64 *st, double *const *tr, i64 ntrace, i64 trace_every) {
    double y[NY * L], RB[(NRB * NR + 1) * LR], K[NS * NY * L], yt[NY * L], o[NO * L], frozen[NY * L];
    int live[L];
    for (i64 j = 0; j < NO * L; j++) o[j] = 0.0; /* 0: an output a specialised kernel does not compute */
    lane_refs(t0, p, RB);
    lane_init(t0, x0, p, RB, y);
    int stopped = lane_initial(y, bound, live, frozen, st);
    lane_rhs_out(t0, y, p, RB, K, o);
    if (lane_checked(y, o, bound, skip, live, frozen, st, &stopped, 0, SIGNALS)) return;
    lane_metrics_start(t0, o, p, opts, raw);
    if (trace_every > 0) lane_trace(tr, 0, y, o, live);
    i64 rec = trace_every > 0;
    for (i64 i = 0; i < nsteps; i++) {
        double t = t0 + i * dt, tn = t0 + (i + 1) * dt;
        lane_step(t, tn, dt, y, p, RB, K, yt, o);
        if (stopped) lane_freeze(y, frozen, live);
        if (lane_checked(y, o, bound, skip, live, frozen, st, &stopped, i + 1, STATES | SIGNALS)) return;
        lane_metrics_step(tn, tn - t, o, p, opts, raw);
        if (trace_every > 0 && ((i + 1) % trace_every == 0 || i + 1 == nsteps) && rec < ntrace) {
            lane_trace(tr, rec, y, o, live);
            rec += 1;
        }
    }
    for (int l = 0; l < L; l++)
        if (live[l]) lane_stop(st, l, OK, nsteps, -1);
}

/* -- the sampled-data run of L lanes (kernel_template.c's one_run_sampled): one Ts and one substep count ------ */

static void lane_init_sampled(double t0, double ts, const double *x0, const double *p, double *rb, double *ym,
                              double *y0) {
    double mn[(NM + 1) * L];
    lane_refs(t0, p, rb);
    lane_init(t0, x0, p, rb, y0);
    lane_measure(0, ts, y0, p, ym, mn);
    lane_start(ts, y0, p, ym);
    lane_init_law(t0, ym, y0, p, rb);
    lane_project(t0, ym, y0, p);
}

static void lane_sample(double t, i64 k, double ts, double *y, const double *p, double *rb, double *ym, double *o,
                        double *dz, double *mn) {
    lane_measure(k, ts, y, p, ym, mn);
    lane_project(t, ym, y, p);
    lane_refs(t, p, rb);
    lane_ctrl(t, ym, y, p, rb, o);
    lane_actuate(ts, y, p, ym, o, mn);
    lane_law_rate(t, ym, y, p, rb, o, dz);
}

static void lane_advance(double t, double ts, double h, i64 nsub, double *y, const double *p, double *rb, double *o,
                         const double *dz, double *mn, double *K, double *yt) {
    for (i64 j = 0; j < NZ; j++)
        for (int l = 0; l < L; l++) AT(y, N + j, l) += ts * AT(dz, j, l);
    lane_plant_substeps(t, h, nsub, y, p, rb, o, K, yt);
    lane_remember(y, mn);
}

static void lanes_run_sampled(double t0, double dt, i64 nsteps, double bound, i64 skip, const double *opts,
                              const double *x0, const double *p, double *raw, i64 *st, double *const *tr, i64 ntrace,
                              i64 trace_every) {
    double ts = AT(p, TS_OFF, 0);
    i64 nsub = (i64)AT(p, TS_OFF + 1, 0);
    double h = ts / nsub;
    i64 ns = (i64)rint(dt * nsteps / ts);
    double y[NY * L], rb[(NR + 1) * LR], ym[N * L], K[4 * NY * L], yt[NY * L], dz[(NZ + 1) * L], mn[(NM + 1) * L];
    double o[NO * L], frozen[NY * L];
    int live[L];
    for (i64 j = 0; j < NO * L; j++) o[j] = 0.0;
    lane_init_sampled(t0, ts, x0, p, rb, ym, y);
    int stopped = lane_initial(y, bound, live, frozen, st);
    lane_sample(t0, 0, ts, y, p, rb, ym, o, dz, mn);
    if (lane_checked(y, o, bound, skip, live, frozen, st, &stopped, 0, SIGNALS)) return;
    lane_metrics_start(t0, o, p, opts, raw);
    if (trace_every > 0) lane_trace(tr, 0, y, o, live);
    i64 rec = trace_every > 0;
    for (i64 i = 0; i < ns; i++) {
        double t = t0 + i * ts, tn = t0 + (i + 1) * ts;
        lane_advance(t, ts, h, nsub, y, p, rb, o, dz, mn, K, yt);
        if (stopped) lane_freeze(y, frozen, live);
        /* the state before the sample, the signals after */
        if (lane_checked(y, o, bound, skip, live, frozen, st, &stopped, i + 1, STATES)) return;
        lane_sample(tn, i + 1, ts, y, p, rb, ym, o, dz, mn);
        if (stopped) lane_freeze(y, frozen, live);
        if (lane_checked(y, o, bound, skip, live, frozen, st, &stopped, i + 1, SIGNALS)) return;
        lane_metrics_step(tn, tn - t, o, p, opts, raw);
        if (trace_every > 0 && ((i + 1) % trace_every == 0 || i + 1 == ns) && rec < ntrace) {
            lane_trace(tr, rec, y, o, live);
            rec += 1;
        }
    }
    for (int l = 0; l < L; l++)
        if (live[l]) lane_stop(st, l, OK, ns, -1);
}

/* -- the batch ------------------------------------------------------------------------------------------- */

/* The chunks of a batch, taken by every thread from the counter *next until none is left.  Chunk c holds the
 * rows order[chunks[2c]], ..., order[chunks[2c] + chunks[2c + 1] - 1] (at most L, of one Ts where sampled);
 * a row of X0 has nx values, of params np, of RAW nraw, of TRACE ntrace samples. */
void ac_lanes_batch(double t0, double dt, i64 nsteps, double bound, i64 skip, const double *opts, const double *X0,
                    const double *params, double *RAW, i64 *STATUS, double *TRACE, i64 trace_every, const i64 *order,
                    const i64 *chunks, i64 nchunks, i64 *next, i64 nx, i64 np, i64 nraw, i64 ntrace, i64 sampled) {
    double x0[(nx > 0 ? nx : 1) * L], p[(np > 0 ? np : 1) * L], raw[(nraw > 0 ? nraw : 1) * L];
    i64 st[3 * L];
    double *tr[L];
    for (;;) {
        i64 c = __atomic_fetch_add(next, 1, __ATOMIC_RELAXED);
        if (c >= nchunks) return;
        const i64 *rows = order + chunks[2 * c];
        i64 cnt = chunks[2 * c + 1];
        ACTIVE = (int)cnt;
        for (int l = 0; l < L; l++) {
            i64 r = rows[l < cnt ? l : cnt - 1];
            for (i64 j = 0; j < nx; j++) AT(x0, j, l) = X0[r * nx + j];
            for (i64 j = 0; j < np; j++) AT(p, j, l) = params[r * np + j];
            tr[l] = (l < cnt && trace_every > 0) ? TRACE + r * ntrace * (NY + NO) : 0;
        }
        for (i64 j = 0; j < nraw * L; j++) raw[j] = 0.0;
        (sampled ? lanes_run_sampled : lanes_run)(t0, dt, nsteps, bound, skip, opts, x0, p, raw, st, tr, ntrace,
                                                  trace_every);
        for (int l = 0; l < L && l < cnt; l++) {
            i64 r = rows[l];
            for (i64 j = 0; j < nraw; j++) RAW[r * nraw + j] = AT(raw, j, l);
            for (int q = 0; q < 3; q++) STATUS[3 * r + q] = st[3 * l + q];
        }
    }
}
