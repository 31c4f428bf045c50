"""The exported controller's bumpless start and its state image (issue 27, "Bumpless start and state
persistence"): the C twins of :mod:`adaptcomp.deploy.bumpless` and :mod:`adaptcomp.deploy.state_image`.

* ``<prefix>reset_bumpless(s, p, t, y, ref, theta_hat, u_prev)``: :func:`reset`, then the law's state
  seated where its estimate at y is theta_hat, found as :mod:`~adaptcomp.deploy.bumpless` finds it (2r + 1
  trial samples, undone, and one r x r solve: no law by name), and the memories that hold a u at u_prev.
  Either pointer may be NULL.  ``<PREFIX>ERR_SEAT``: no state gives theta_hat (outside the projection's
  box, or the law's estimate is not affine in its state); a refused start, as every nonzero return,
  leaves s as it was.
* ``<prefix>state_save(s, buf, size)`` writes the image (``<PREFIX>STATE_IMAGE_SIZE`` bytes: "FCST", the
  version, the layout id, the payload's size, the state struct's bytes, the CRC-32 of all before it;
  the header's integers little-endian, the struct as the target holds it, its padding zeroed by the
  reset) and returns its size (0: buf too small); ``<prefix>state_load(s, buf,
  size)`` reads it back, or returns ``<PREFIX>ERR_IMAGE`` and leaves s as it was for an image that is not
  one, of another version or layout (another controller, precision or compiler's struct), cut short or
  damaged.  The layout id is the FNV-1a of the state struct's description (its fields and what they
  mean: the controller's structure, and the precision), mixed with the target's size of a real, place
  of t0 and byte order, so that an image of another target's struct is refused too.
"""

from __future__ import annotations

import hashlib

__all__ = ["layout_id", "header_part", "source_part", "IMAGE_VERSION"]

IMAGE_VERSION = 1


def layout_id(ex, structure) -> int:
    """FNV-1a (32 bits) of what the state struct holds and means."""
    text = repr((ex.precision, ex.n_z, ex.r, [name for name, _ in ex.memories], ex.derived,
                 hashlib.sha256(repr(structure).encode()).hexdigest()))  # fmt: skip
    h = 0x811C9DC5
    for byte in text.encode():
        h = ((h ^ byte) * 0x01000193) & 0xFFFFFFFF
    return h


def header_part(ex) -> str:
    P, G = ex.prefix, ex.prefix.upper()
    seat = ""
    if ex.n_law == ex.r:
        seat = (f"int {P}reset_bumpless({P}state *s, const {P}params *p, {P}real t, const {P}real *y, "
                f"const {P}real *ref,\n    const {P}real *theta_hat, const {P}real *u_prev);\n")  # fmt: skip
    return f"""
#define {G}ERR_IMAGE 5        /* a state image that is not one, of another version or layout, or damaged */
#define {G}ERR_SEAT 6         /* no state of the law gives the theta_hat of a bumpless start */
#define {G}STATE_VERSION {IMAGE_VERSION}u
#define {G}STATE_LAYOUT 0x{ex.layout:08x}u  /* what the state struct holds and means */
#define {G}STATE_IMAGE_SIZE (20u + (unsigned)sizeof({P}state))
{seat}unsigned {P}state_save(const {P}state *s, unsigned char *buf, unsigned size);
int {P}state_load({P}state *s, const unsigned char *buf, unsigned size);
"""


def source_part(ex) -> str:
    P, G, R = ex.prefix, ex.prefix.upper(), f"{ex.prefix}real"
    eps = "1e-4" if ex.precision == "float" else "1e-9"
    u_mems = "".join(f"        w.{name} = *u_prev;\n" for name in ex.u_memories)
    seat = ""
    gated = ex.n_z > ex.n_law  # the adaptation gate's states follow the law's (kernel/gate.py)
    trial_p = (f"    {P}params q = *p;  /* the trial samples adapt: a frozen law's estimate is the held one */\n"
               "    q.adapt[0] = 1;\n" if gated else f"    const {P}params q = *p;\n")  # fmt: skip
    hold = (f"    for (i = 0; i < {G}R; ++i)  /* the gate: the estimate held is the start's, and the law adapting */\n"
            f"        w.z[{G}NZ_LAW + i] = theta_hat[i];\n    w.z[{G}NZ - 1] = 1;\n" if gated else "")  # fmt: skip
    if ex.n_law == ex.r:
        seat = f"""
/* theta_hat at sample 0 from the law's state z: the step's own measure, projection and control, on a copy */
static void {P}estimate(const {P}state *s, const {P}params *p, double tk, const {R} *y, const {R} *ref,
                         const double *z, double *th)
{{
    {P}state w = *s;
    {R} ym[{G}N], rb[{G}NREF], t_hat[{G}R], mn[{max(len(ex.memories), 1)}], unew, ucmd;
    int i;
    for (i = 0; i < {G}NZ_LAW; ++i)
        w.z[i] = ({R})z[i];
    (void){P}ref_at(p, tk, ref, rb);
    {P}measure(p, &w, y, ym, mn);
    {ex.project_call}
    {P}ctrl(p, ({R})tk, ym, w.z, rb, t_hat, &unew, &ucmd);
    for (i = 0; i < {G}R; ++i)
        th[i] = (double)t_hat[i];
}}

int {P}reset_bumpless({P}state *s, const {P}params *p, {R} t, const {R} *y, const {R} *ref,
                   const {R} *theta_hat, const {R} *u_prev)
{{
    double z0[{G}R], f0[{G}R], J[{G}R][{G}R + 1], z[{G}R], th[{G}R];
    {P}state w = *s;  /* the start is made on a copy: a refused one leaves s as it was */
{trial_p}    int i, j, err = {P}reset(&w, p, t, y, ref);
    const double tk = (double)t;
    if (err != {G}OK)
        return err;
    if (u_prev) {{
{u_mems}        (void)0;
    }}
    if (!theta_hat) {{
        *s = w;
        return {G}OK;
    }}
    for (i = 0; i < {G}R; ++i)
        z0[i] = (double)w.z[i];
    {P}estimate(&w, &q, tk, y, ref, z0, f0);
    for (j = 0; j < {G}R; ++j) {{  /* J = d theta_hat / d z, column by column; the right side theta - F(z0) */
        const double h = 1e-3 * fmax(1.0, fabs(z0[j]));  /* a step each way: a box's face clips one of them */
        double up = 0.0, down = 0.0, fu[{G}R], fd[{G}R];
        for (i = 0; i < {G}R; ++i)
            z[i] = z0[i] + (i == j ? h : 0.0);
        {P}estimate(&w, &q, tk, y, ref, z, fu);
        for (i = 0; i < {G}R; ++i)
            z[i] = z0[i] - (i == j ? h : 0.0);
        {P}estimate(&w, &q, tk, y, ref, z, fd);
        for (i = 0; i < {G}R; ++i) {{
            up += fabs(fu[i] - f0[i]);
            down += fabs(f0[i] - fd[i]);
        }}
        for (i = 0; i < {G}R; ++i)
            J[i][j] = (up >= down ? fu[i] - f0[i] : f0[i] - fd[i]) / h;
    }}
    for (i = 0; i < {G}R; ++i)
        J[i][{G}R] = (double)theta_hat[i] - f0[i];
    if (!{P}solve({G}R, &J[0][0], z))
        return {G}ERR_SEAT;
    for (i = 0; i < {G}R; ++i)
        z[i] += z0[i];
    {P}estimate(&w, &q, tk, y, ref, z, th);
    for (i = 0; i < {G}R; ++i)
        if (!(fabs(th[i] - (double)theta_hat[i]) <= {eps} * fmax(1.0, fabs((double)theta_hat[i]))))
            return {G}ERR_SEAT;
    for (i = 0; i < {G}NZ_LAW; ++i)
        w.z[i] = ({R})z[i];
{hold}    *s = w;
    return {G}OK;
}}
"""
    return f"""
/* the solution x of the n x n system M x = b, M with b as its last column (row-major, n + 1 columns), by
   Gaussian elimination with partial pivoting in place; 0 where it is singular */
static int {P}solve(int n, double *M, double *x)
{{
    int i, j, c;
    for (c = 0; c < n; ++c) {{
        int best = c;
        for (i = c + 1; i < n; ++i)
            if (fabs(M[i * (n + 1) + c]) > fabs(M[best * (n + 1) + c]))
                best = i;
        if (!(fabs(M[best * (n + 1) + c]) > 0.0))
            return 0;
        for (j = 0; j <= n; ++j) {{
            const double tmp = M[c * (n + 1) + j];
            M[c * (n + 1) + j] = M[best * (n + 1) + j];
            M[best * (n + 1) + j] = tmp;
        }}
        for (i = c + 1; i < n; ++i) {{
            const double f = M[i * (n + 1) + c] / M[c * (n + 1) + c];
            for (j = c; j <= n; ++j)
                M[i * (n + 1) + j] -= f * M[c * (n + 1) + j];
        }}
    }}
    for (i = n - 1; i >= 0; --i) {{
        double acc = M[i * (n + 1) + n];
        for (j = i + 1; j < n; ++j)
            acc -= M[i * (n + 1) + j] * x[j];
        x[i] = acc / M[i * (n + 1) + i];
    }}
    return 1;
}}
{seat}
/* the CRC-32 of zlib (polynomial 0xEDB88320), bit by bit */
static uint32_t {P}crc32(const unsigned char *b, unsigned n)
{{
    uint32_t c = 0xFFFFFFFFu;
    unsigned i;
    int k;
    for (i = 0; i < n; ++i) {{
        c ^= b[i];
        for (k = 0; k < 8; ++k)
            c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
    }}
    return c ^ 0xFFFFFFFFu;
}}

static void {P}put32(unsigned char *b, uint32_t v)
{{
    b[0] = (unsigned char)(v & 0xFFu);
    b[1] = (unsigned char)((v >> 8) & 0xFFu);
    b[2] = (unsigned char)((v >> 16) & 0xFFu);
    b[3] = (unsigned char)((v >> 24) & 0xFFu);
}}

static uint32_t {P}get32(const unsigned char *b)
{{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
}}

/* the layout id with what this target's struct is: the size of a real, the place of t0, the byte order */
static uint32_t {P}layout(void)
{{
    const uint32_t one = 1u;
    const unsigned char little = *(const unsigned char *)&one;
    const uint32_t abi = (uint32_t)sizeof({R}) | ((uint32_t)offsetof({P}state, t0) << 8) | ((uint32_t)little << 24);
    return {G}STATE_LAYOUT ^ (abi * 0x9E3779B1u);
}}

unsigned {P}state_save(const {P}state *s, unsigned char *buf, unsigned size)
{{
    const unsigned n = (unsigned)sizeof({P}state);
    const unsigned char *src = (const unsigned char *)s;
    unsigned i;
    if (size < {G}STATE_IMAGE_SIZE)
        return 0u;
    buf[0] = 'F'; buf[1] = 'C'; buf[2] = 'S'; buf[3] = 'T';
    {P}put32(buf + 4, {G}STATE_VERSION);
    {P}put32(buf + 8, {P}layout());
    {P}put32(buf + 12, (uint32_t)n);
    for (i = 0; i < n; ++i)
        buf[16u + i] = src[i];
    {P}put32(buf + 16u + n, {P}crc32(buf, 16u + n));
    return {G}STATE_IMAGE_SIZE;
}}

int {P}state_load({P}state *s, const unsigned char *buf, unsigned size)
{{
    const unsigned n = (unsigned)sizeof({P}state);
    unsigned char *dst = (unsigned char *)s;
    unsigned i;
    if (size != {G}STATE_IMAGE_SIZE || buf[0] != 'F' || buf[1] != 'C' || buf[2] != 'S' || buf[3] != 'T')
        return {G}ERR_IMAGE;
    if ({P}get32(buf + 4) != {G}STATE_VERSION || {P}get32(buf + 8) != {P}layout() || {P}get32(buf + 12) != n)
        return {G}ERR_IMAGE;
    if ({P}crc32(buf, 16u + n) != {P}get32(buf + 16u + n))
        return {G}ERR_IMAGE;
    for (i = 0; i < n; ++i)
        dst[i] = buf[16u + i];
    return {G}OK;
}}
"""
