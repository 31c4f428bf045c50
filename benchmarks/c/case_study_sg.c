/* The paper's case study (Section IV) with the sg law (24)/(34), integrated by the
 * same classical RK4 as adaptcomp's engine, recording the same signals at every step
 * and checking the same bound.  Written by hand as the speed reference for
 * benchmarks/bench_case_study.py.
 *
 * usage: case_study_sg REPEATS   -> prints the best and median wall time of one run (s)
 *                                   and the final state, as JSON
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define NY 5   /* x1 x2 z1 z2 z3 */
#define NO 15  /* xd1 xd2 e1 e2 s phi1..3 thetahat1..3 u V (+1 spare, matches nothing) */

static const double TH[3] = {0.3, 0.1, 0.3};
static const double K[2] = {10.0, 5.0};
static const double P[2][2] = {{1.35, 0.05}, {0.05, 0.11}};
static const double G = 120.0;

static inline double sgn(double v) { return v == 0.0 ? 0.0 : copysign(1.0, v); }

static inline void signals(double t, const double *y, double *xd1, double *xd2, double *xdd,
                           double *e1, double *e2, double *s, double phi[3], double th[3], double *u) {
    *xd1 = cos(t); *xd2 = -sin(t); *xdd = -cos(t);
    *e1 = y[0] - *xd1; *e2 = y[1] - *xd2;
    *s = P[1][0] * *e1 + P[1][1] * *e2;
    phi[0] = sgn(y[1]); phi[1] = y[0]; phi[2] = y[1];
    for (int i = 0; i < 3; i++) th[i] = -phi[i] * *s - G * y[2 + i];
    *u = *xdd - K[0] * *e1 - K[1] * *e2 + th[0] * phi[0] + th[1] * phi[1] + th[2] * phi[2];
}

static inline void rhs(double t, const double *y, double *dy) {
    double xd1, xd2, xdd, e1, e2, s, phi[3], th[3], u;
    signals(t, y, &xd1, &xd2, &xdd, &e1, &e2, &s, phi, th, &u);
    dy[0] = y[1];
    dy[1] = u - (TH[0] * phi[0] + TH[1] * phi[1] + TH[2] * phi[2]);
    for (int i = 0; i < 3; i++) dy[2 + i] = phi[i] * s;
}

static inline void outputs(double t, const double *y, double *o) {
    double xd1, xd2, xdd, e1, e2, s, phi[3], th[3], u;
    signals(t, y, &xd1, &xd2, &xdd, &e1, &e2, &s, phi, th, &u);
    o[0] = xd1; o[1] = xd2; o[2] = e1; o[3] = e2; o[4] = s;
    for (int i = 0; i < 3; i++) { o[5 + i] = phi[i]; o[8 + i] = th[i]; }
    o[11] = u;
    double w[3], V = 0.5 * (e1 * (P[0][0] * e1 + P[0][1] * e2) + e2 * (P[1][0] * e1 + P[1][1] * e2));
    for (int i = 0; i < 3; i++) { w[i] = th[i] - TH[i] + phi[i] * s; V += 0.5 * w[i] * w[i] / G; }
    o[12] = V;
}

static int run(double dt, long nsteps, double bound, double *T, double *Y, double *O) {
    double y[NY] = {0.5, 0.0, 0.0, 0.0, 0.0}, k1[NY], k2[NY], k3[NY], k4[NY], yt[NY];
    T[0] = 0.0; memcpy(Y, y, sizeof y); outputs(0.0, y, O);
    for (long i = 0; i < nsteps; i++) {
        double t = i * dt;
        rhs(t, y, k1);
        for (int j = 0; j < NY; j++) yt[j] = y[j] + 0.5 * dt * k1[j];
        rhs(t + 0.5 * dt, yt, k2);
        for (int j = 0; j < NY; j++) yt[j] = y[j] + 0.5 * dt * k2[j];
        rhs(t + 0.5 * dt, yt, k3);
        for (int j = 0; j < NY; j++) yt[j] = y[j] + dt * k3[j];
        rhs(t + dt, yt, k4);
        for (int j = 0; j < NY; j++) y[j] += (dt / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        for (int j = 0; j < NY; j++) if (!(fabs(y[j]) <= bound)) return -1;
        double tn = (i + 1) * dt;
        T[i + 1] = tn; memcpy(Y + (i + 1) * NY, y, sizeof y);
        outputs(tn, y, O + (i + 1) * NO);
        for (int j = 0; j < 13; j++) if (!isfinite(O[(i + 1) * NO + j])) return -2;
    }
    return 0;
}

static double now(void) { struct timespec ts; clock_gettime(CLOCK_MONOTONIC, &ts); return ts.tv_sec + 1e-9 * ts.tv_nsec; }
static int cmp(const void *a, const void *b) { double d = *(const double *)a - *(const double *)b; return (d > 0) - (d < 0); }

int main(int argc, char **argv) {
    int reps = argc > 1 ? atoi(argv[1]) : 50;
    const double dt = 1e-3; const long nsteps = 10000;
    double *times = malloc(reps * sizeof(double));
    double *T = NULL, *Y = NULL, *O = NULL;
    int status = 0;
    for (int r = 0; r < reps; r++) {
        double t0 = now();
        /* allocate per run, as the engine does */
        T = malloc((nsteps + 1) * sizeof(double));
        Y = malloc((nsteps + 1) * NY * sizeof(double));
        O = malloc((nsteps + 1) * NO * sizeof(double));
        status = run(dt, nsteps, 1e6, T, Y, O);
        times[r] = now() - t0;
        if (r < reps - 1) { free(T); free(Y); free(O); }
    }
    qsort(times, reps, sizeof(double), cmp);
    printf("{\"best\": %.9g, \"median\": %.9g, \"status\": %d, \"x1\": %.17g, \"x2\": %.17g, \"thetahat1\": %.17g}\n",
           times[0], times[reps / 2], status, Y[nsteps * NY], Y[nsteps * NY + 1], O[nsteps * NO + 8]);
    return 0;
}
