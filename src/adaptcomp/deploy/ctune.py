"""Retuning the exported controller at run time (issue 27, "Run-time retuning that stays correct").

The gains k enter the controller twice: in u = x1d^(n) - k^T e + ..., and through P, which solves the
Lyapunov equation A^T P + P A = -Q of the companion matrix A of k (``docs/math.md``, (13)) and gives
s = B^T P e to the laws.  Changing ``p.k`` alone leaves a P of other gains, so the laws adapt on a wrong
s.  ``<prefix>set_gains(p, k)`` sets the gains and solves P for them, in C, with no dynamic memory: the
n^2 x n^2 linear system of the equation by the export's one Gaussian elimination (``solve``, in
:mod:`adaptcomp.deploy.cstate`; n is the controller's fixed order), Q the design's.  Gains that do not
make A Hurwitz (P not symmetric positive definite, or the system singular) and non-finite gains are
refused with ``<PREFIX>ERR_GAINS``, the parameters unchanged.
"""

from __future__ import annotations

import numpy as np

__all__ = ["header_part", "source_part"]


def header_part(ex) -> str:
    P, G = ex.prefix, ex.prefix.upper()
    return f"""#define {G}ERR_GAINS 7        /* gains that do not make A Hurwitz (or not finite): p is unchanged */
int {P}set_gains({P}params *p, const {P}real *k);  /* k and the P that solves A^T P + P A = -Q for them */
"""


def source_part(ex, Q: np.ndarray) -> str:
    P, G, R = ex.prefix, ex.prefix.upper(), f"{ex.prefix}real"
    n = ex.n
    nn = n * n
    q = ", ".join(repr(float(v)) for v in np.asarray(Q, dtype=float).reshape(-1))
    write_P = ""  # a law that does not use s (the observers, none) has no P among its parameters: only k is set
    if any(f == "P" for f, *_ in ex.params):
        write_P = f"    for (i = 0; i < {nn}; ++i)\n        p->P[i] = ({R})x[i];\n"
    return f"""
/* the design's Q of the Lyapunov equation A^T P + P A = -Q (row-major) */
static const double {P}Q[{nn}] = {{{q}}};

int {P}set_gains({P}params *p, const {R} *k)
{{
    double A[{n}][{n}], M[{nn}][{nn + 1}], x[{nn}];
    int i, j, m;
    for (i = 0; i < {G}N; ++i)
        if (!isfinite(k[i]))
            return {G}ERR_GAINS;
    for (i = 0; i < {G}N; ++i)  /* the companion matrix: ones above the diagonal, -k in the last row */
        for (j = 0; j < {G}N; ++j)
            A[i][j] = (i == {G}N - 1) ? -(double)k[j] : (j == i + 1 ? 1.0 : 0.0);
    for (i = 0; i < {nn}; ++i)
        for (j = 0; j <= {nn}; ++j)
            M[i][j] = 0.0;
    for (i = 0; i < {G}N; ++i)  /* (A^T P + P A)_ij = sum_m A_mi P_mj + P_im A_mj = -Q_ij, P_ij the unknown i n + j */
        for (j = 0; j < {G}N; ++j) {{
            for (m = 0; m < {G}N; ++m) {{
                M[i * {G}N + j][m * {G}N + j] += A[m][i];
                M[i * {G}N + j][i * {G}N + m] += A[m][j];
            }}
            M[i * {G}N + j][{nn}] = -{P}Q[i * {G}N + j];
        }}
    if (!{P}solve({nn}, &M[0][0], x))
        return {G}ERR_GAINS;  /* singular: an eigenvalue pair of A sums to 0 */
    {{  /* P symmetric positive definite (Cholesky) exactly when A is Hurwitz, Q being positive definite */
        double L[{n}][{n}];
        for (i = 0; i < {G}N; ++i)
            for (j = 0; j <= i; ++j) {{
                double acc = 0.5 * (x[i * {G}N + j] + x[j * {G}N + i]);
                if (!isfinite(acc) || fabs(x[i * {G}N + j] - x[j * {G}N + i]) > 1e-9 * (1.0 + fabs(acc)))
                    return {G}ERR_GAINS;
                for (m = 0; m < j; ++m)
                    acc -= L[i][m] * L[j][m];
                if (i == j) {{
                    if (!(acc > 0.0))
                        return {G}ERR_GAINS;
                    L[i][i] = sqrt(acc);
                }} else {{
                    L[i][j] = acc / L[j][j];
                }}
            }}
    }}
    for (i = 0; i < {G}N; ++i)
        p->k[i] = k[i];
{write_P}    return {G}OK;
}}
"""
