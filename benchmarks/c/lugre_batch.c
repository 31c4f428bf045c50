/* Issue 29's sampled-data LuGre batch, written scalar: N runs of the LuGre servo of lugre_rk4.c (sampled mode:
 * Ts = 1 ms, 1000 RK4 substeps of the plant with u held, the sg law by forward Euler once per sample), each from
 * x1(0) uniform in [-1, 1] with the law's gain gamma uniform in [60, 180], T seconds each, computing on the fly
 * the IAE of e1 over the samples (trapezoid).  ./a.out N T prints the seconds per run-second and a checksum;
 * lugre_lanes.c computes the same runs with L of them in lockstep and prints the same checksum.
 * Build: cc -O2 -o lugre_batch lugre_batch.c -lm */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static const double K0 = 10, K1 = 5, P0 = 0.05, P1 = 0.11, GP = 1;
static const double S0 = 1e5, S1 = 316.2, S2 = 0.3, FC = 0.3, FS = 0.45, VS = 0.01, KS = 0.1;
static inline double sgn(double v) { return (v > 0) - (v < 0); }
static inline void fp(const double *s, double u, double *d) {
    double v = s[1], w = s[2];
    double g = FC + (FS - FC) * exp(-(v / VS) * (v / VS)), dw = v - S0 * fabs(v) * w / g;
    d[0] = v;
    d[1] = u - (S0 * w + S1 * dw + S2 * v) - KS * s[0];
    d[2] = dw;
}
static double run(double x10, double G, long ns) {
    double ts = 1e-3, h = ts / 1000, x[3] = {x10, 0, 0}, c[3] = {0, 0, 0}, k1[3], k2[3], k3[3], k4[3], tmp[3];
    double iae = 0, ep = 0;
    for (long k = 0; k <= ns; k++) {
        double t = k * ts, e1 = x[0] - cos(t), e2 = x[1] + sin(t), sv = e1 * P0 + e2 * P1;
        double p[3] = {sgn(x[1]), x[0], x[1]}, th[3];
        if (k > 0) iae += 0.5 * ts * (fabs(e1) + fabs(ep));
        ep = e1;
        for (int j = 0; j < 3; j++) th[j] = c[j] - GP * p[j] * sv;
        double u = -cos(t) - K0 * e1 - K1 * e2 + th[0] * p[0] + th[1] * p[1] + th[2] * p[2];
        if (k == ns) break;
        for (int j = 0; j < 3; j++) c[j] += ts * (-G * p[j] * sv);
        for (int i = 0; i < 1000; i++) {
            fp(x, u, k1);
            for (int j = 0; j < 3; j++) tmp[j] = x[j] + h / 2 * k1[j];
            fp(tmp, u, k2);
            for (int j = 0; j < 3; j++) tmp[j] = x[j] + h / 2 * k2[j];
            fp(tmp, u, k3);
            for (int j = 0; j < 3; j++) tmp[j] = x[j] + h * k3[j];
            fp(tmp, u, k4);
            for (int j = 0; j < 3; j++) x[j] += h / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
        }
    }
    return iae;
}
int main(int argc, char **argv) {
    int N = argc > 1 ? atoi(argv[1]) : 16;
    double T = argc > 2 ? atof(argv[2]) : 30.0;
    long ns = lround(T / 1e-3);
    srand(1);
    double acc = 0;
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (int r = 0; r < N; r++) {
        double u0 = rand() / (double)RAND_MAX, u1 = rand() / (double)RAND_MAX;
        acc += run(2 * u0 - 1, 60 + 120 * u1, ns);
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    double dt = (b.tv_sec - a.tv_sec) + (b.tv_nsec - a.tv_nsec) * 1e-9;
    printf("C LuGre batch, scalar: %.5f s per run-second (%d runs of %g s; checksum %.17g)\n", dt / N / T, N, T,
           acc / N);
}
