/* lugre_batch.c's runs with L of them in lockstep, written the way ../shared/bench/batch_lanes.c is: every state,
 * parameter and accumulator an array over the lanes, the reference computed once per sample for all lanes, the
 * lanes innermost.  The exponential of the Stribeck curve is libm's, lane by lane (as adaptcomp's lanes call it:
 * a vector exp would change its last bits), the rest vectorized.  It prints lugre_batch.c's checksum to the last
 * digit.  Build: cc -O3 -march=native -ffp-contract=off -DL=8 -o lugre_lanes lugre_lanes.c -lm; ./lugre_lanes N T */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#ifndef L
#define L 8
#endif
static const double K0 = 10, K1 = 5, P0 = 0.05, P1 = 0.11, GP = 1;
static const double S0 = 1e5, S1 = 316.2, S2 = 0.3, FC = 0.3, FS = 0.45, VS = 0.01, KS = 0.1;
static inline double sgn(double v) { return (v > 0) - (v < 0); }
static inline void fp(double s[3][L], const double *u, double d[3][L]) {
    double ex[L];
    for (int l = 0; l < L; l++) ex[l] = exp(-(s[1][l] / VS) * (s[1][l] / VS));
    for (int l = 0; l < L; l++) {
        double v = s[1][l], w = s[2][l];
        double g = FC + (FS - FC) * ex[l], dw = v - S0 * fabs(v) * w / g;
        d[0][l] = v;
        d[1][l] = u[l] - (S0 * w + S1 * dw + S2 * v) - KS * s[0][l];
        d[2][l] = dw;
    }
}
static void run(const double *x10, const double *G, long ns, double *iae) {
    double ts = 1e-3, h = ts / 1000, x[3][L], c[3][L], k1[3][L], k2[3][L], k3[3][L], k4[3][L], tmp[3][L], u[L], ep[L];
    for (int l = 0; l < L; l++) x[0][l] = x10[l], x[1][l] = x[2][l] = 0, c[0][l] = c[1][l] = c[2][l] = 0, iae[l] = 0;
    for (long k = 0; k <= ns; k++) {
        double t = k * ts, ct = cos(t), st = sin(t);
        for (int l = 0; l < L; l++) {
            double e1 = x[0][l] - ct, e2 = x[1][l] + st, sv = e1 * P0 + e2 * P1, p[3] = {sgn(x[1][l]), x[0][l], x[1][l]};
            if (k > 0) iae[l] += 0.5 * ts * (fabs(e1) + fabs(ep[l]));
            ep[l] = e1;
            double th0 = c[0][l] - GP * p[0] * sv, th1 = c[1][l] - GP * p[1] * sv, th2 = c[2][l] - GP * p[2] * sv;
            u[l] = -ct - K0 * e1 - K1 * e2 + th0 * p[0] + th1 * p[1] + th2 * p[2];
            if (k < ns)
                for (int j = 0; j < 3; j++) c[j][l] += ts * (-G[l] * p[j] * sv);
        }
        if (k == ns) break;
        for (int i = 0; i < 1000; i++) {
            fp(x, u, k1);
            for (int j = 0; j < 3; j++) for (int l = 0; l < L; l++) tmp[j][l] = x[j][l] + h / 2 * k1[j][l];
            fp(tmp, u, k2);
            for (int j = 0; j < 3; j++) for (int l = 0; l < L; l++) tmp[j][l] = x[j][l] + h / 2 * k2[j][l];
            fp(tmp, u, k3);
            for (int j = 0; j < 3; j++) for (int l = 0; l < L; l++) tmp[j][l] = x[j][l] + h * k3[j][l];
            fp(tmp, u, k4);
            for (int j = 0; j < 3; j++)
                for (int l = 0; l < L; l++) x[j][l] += h / 6 * (k1[j][l] + 2 * k2[j][l] + 2 * k3[j][l] + k4[j][l]);
        }
    }
}
int main(int argc, char **argv) {
    int N = argc > 1 ? atoi(argv[1]) : 16;
    double T = argc > 2 ? atof(argv[2]) : 30.0;
    long ns = lround(T / 1e-3);
    srand(1);
    double acc = 0, iae[L];
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (int r = 0; r < N; r += L) {
        double x1[L], G[L];
        for (int l = 0; l < L; l++) {
            double u0 = rand() / (double)RAND_MAX, u1 = rand() / (double)RAND_MAX;
            x1[l] = 2 * u0 - 1, G[l] = 60 + 120 * u1;
        }
        run(x1, G, ns, iae);
        for (int l = 0; l < L && r + l < N; l++) acc += iae[l];
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    double dt = (b.tv_sec - a.tv_sec) + (b.tv_nsec - a.tv_nsec) * 1e-9;
    printf("C LuGre batch, lanes L=%d: %.5f s per run-second (%d runs of %g s; checksum %.17g)\n", L, dt / N / T, N, T,
           acc / N);
}
