"""The discrete controller as C: the expressions of the simulation kernel, printed by sympy's C printer.

:func:`export_c` prints the controller of a sampled-data loop -- the same
:class:`~adaptcomp.loop.ClosedLoop` and the same assignments
(:func:`adaptcomp.codegen.controller_items`, common subexpressions included) as the
numba kernel that :func:`adaptcomp.simulate` and :class:`adaptcomp.Controller` run -- as
C99 with no dynamic memory, no globals and only ``<math.h>``: a parameter struct and a
state struct that the caller owns, ``reset`` from the first measurement and ``step`` once
per sample.  The fixed part (measurement, actuator, Euler step, memory) mirrors
``kernel_template.py``'s ``ctl_reset``/``ctl_step``, line for line.

``precision="float"`` prints single-precision literals and functions (``sinf``, ``1.0F``)
for an FPU like a Cortex-M4F.  ``example_main.c`` closes the loop around the scenario's
plant (its truth, integrated in double by RK4 substeps with u held) and prints u and
theta_hat.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sympy as sp
from sympy.codegen.ast import float32, real
from sympy.printing.c import C99CodePrinter

from . import _validate as check
from .codegen import assignments, controller_items
from .errors import InputError, NotApplicable
from .expr import TIME
from .loop import ClosedLoop

__all__ = ["CExport", "export_c", "export_scenario", "ctypes_structs", "PRECISIONS"]

PRECISIONS = ("double", "float")
MAX_PREFIX = 64  # characters of a prefix: it starts every C name and the files' names


class _CPrinter(C99CodePrinter):
    """C99 of the kernel's expressions: sign and Heaviside as the kernel computes them, exact literals."""

    def __init__(self, single: bool):
        super().__init__({"type_aliases": {real: float32}} if single else {})
        self.single = single

    def lit(self, v: float) -> str:
        r = repr(float(v))
        if not any(c in r for c in ".en"):
            r += ".0"
        return r + ("F" if self.single else "")

    def fn(self, name: str) -> str:
        return name + ("f" if self.single else "")

    def _print_Float(self, expr):
        return self.lit(float(expr))

    def _print_Rational(self, expr):
        return self.lit(float(expr))

    def _print_Half(self, expr):
        return self.lit(0.5)

    def _print_Pi(self, expr):
        return self.lit(math.pi)

    def _print_Exp1(self, expr):
        return self.lit(math.e)

    def _print_sign(self, expr):
        a = self._print(expr.args[0])
        return f"(({a}) == 0 ? {self.lit(0.0)} : {self.fn('copysign')}({self.lit(1.0)}, {a}))"

    def _print_Heaviside(self, expr):
        a = self._print(expr.args[0])
        at0 = self._print(expr.args[1]) if len(expr.args) > 1 else self.lit(0.5)
        return f"(({a}) > 0 ? {self.lit(1.0)} : (({a}) < 0 ? {self.lit(0.0)} : {at0}))"

    def _print_Interpolated(self, expr):
        raise NotApplicable("a reference from samples cannot be printed as C: export with reference = 'input'",
                            field="reference")  # fmt: skip


@dataclass
class CExport:
    """The generated files of one controller (``files``: name -> text) and what they hold."""

    prefix: str
    precision: str
    n: int
    r: int
    n_z: int
    ts: float
    generated_reference: bool
    params: list[tuple[str, int, list[float], str]]  # field, size, default values, what it is
    state_names: list[str]
    files: dict[str, str] = field(default_factory=dict)

    def write(self, out: str | Path) -> list[Path]:
        """Write every file into the folder ``out`` (made if missing); the paths written."""
        from ._io import prepare_out, write_text

        out = prepare_out(out)
        return [write_text(out / name, text) for name, text in self.files.items()]


# -- what each C function computes --------------------------------------------------------------


def _prune(items: list[tuple[str, sp.Expr]], wanted: set[str]) -> list[tuple[str, sp.Expr]]:
    """The assignments the wanted targets need, in order (the others are dead code in the controller)."""
    need = set(wanted)
    kept = []
    for target, expr in reversed(items):
        if target in need:
            kept.append((target, expr))
            need |= {s.name for s in expr.free_symbols}
    return kept[::-1]


class _Emitter:
    """Prints the controller's functions, binding each symbol to its C input."""

    def __init__(self, loop: ClosedLoop, pr: _CPrinter, prefix: str, fields: dict[sp.Symbol, str]):
        self.loop, self.pr, self.prefix, self.fields = loop, pr, prefix, fields
        n, nz = loop.n, loop.n_z
        self.bind: dict[sp.Symbol, str] = {}
        for i, sym in enumerate(loop.states[:n]):
            self.bind[sym] = f"ym[{i}]"
        for j, sym in enumerate(loop.states[n : n + nz]):
            self.bind[sym] = f"z[{j}]"
        for k, (sym, _) in enumerate(loop.ref_assignments):
            self.bind[sym] = f"rb[{k}]"
        self.bind.update(fields)
        self.used_params: set[sp.Symbol] = set()

    def body(self, items: list[tuple[str, sp.Expr]], targets: dict[str, str], inputs: set[str]) -> list[str]:
        """C lines of the kept assignments (see :func:`_c_lines`); records the parameters they read."""
        why = "a discrete controller does not have (a state of the plant or of a reference model)"
        lines, used = _c_lines(items, targets, self.bind, self.pr, "fc_real", inputs | {TIME.name}, why)
        self.used_params |= used & set(self.fields)
        return lines


def _c_lines(items, targets: dict[str, str], bind: dict, pr: _CPrinter, real: str, inputs: set[str], missing: str):
    """C lines of assignments: each input bound once (``const real x1 = ym[0];``), then the locals as
    ``const``, and the targets as given (a target with ``{}`` is a template of the whole line).
    Returns the lines and the bound symbols used."""
    used = set()
    for _, e in items:
        used |= e.free_symbols
    assigned = {t for t, _ in items}
    lines, bound = [], set()
    for sym in sorted(used, key=lambda s: s.name):
        if sym.name in assigned or sym.name in inputs:
            continue
        if sym not in bind:
            raise NotApplicable(f"the C code uses {sym.name}, which {missing}", field="reference")
        bound.add(sym)
        lines.append(f"    const {real} {sym.name} = {bind[sym]};")
    for target, e in items:
        text = pr.doprint(e)
        if target in targets:
            lhs = targets[target]
            lines.append(f"    {lhs.format(text)};" if "{}" in lhs else f"    {lhs} = {text};")
        else:
            lines.append(f"    const {real} {target} = {text};")
    return lines, bound


def _field_of(name: str) -> str:
    return "ts" if name == "ctl_ts" else name


_DOC = {
    "k": "the gains k1..kn: u = x1d^(n) - k^T e + theta_hat^T phi(y)",
    "P": "the Lyapunov matrix P (row-major), A^T P + P A = -Q; s = B^T P e uses its last row",
    "theta": "the nominal theta of the model (theta_tilde = theta_hat - theta)",
    "act_u_max": "the saturation level u_max: |u| <= u_max",
    "act_rate_max": "the rate limit [1/s]: |u_k - u_{k-1}| <= rate_max Ts",
    "sens_tau": "the velocity filter's time constant [s]",
    "ts": "the sample period Ts [s] (the law's Euler step, the velocity difference, the rate limit)",
}


def _doc(name: str, law_name: str) -> str:
    if name in _DOC:
        return _DOC[name]
    if name.startswith("law_"):
        return f"the law's {name[4:]} ({law_name})"
    for pre, what in (("ref_c_", "the reference's constant"), ("plant_c_", "the basis' constant"),
                      ("model_c_", "the model's constant")):  # fmt: skip
        if name.startswith(pre):
            return f"{what} {name[len(pre) :]}"
    return name


def export_c(control, law, reference=None, *, model, ts: float, delay: bool = False, actuator=None,
             velocity: str = "measured", tau: float | None = None, precision: str = "double", prefix: str = "fc_",
             example: dict | None = None) -> CExport:  # fmt: skip
    """The C files of a discrete controller (the arguments of :class:`adaptcomp.Controller`).

    Parameters
    ----------
    precision : {"double", "float"}
        The C type of every number (``fc_real``), its literals and its math functions.
    prefix : str
        The prefix of every C name and file (a C identifier, e.g. ``"fc_"``).
    example : dict, optional
        The closed loop of ``example_main.c``: the plant's loop, parameter vector, x0, t_end,
        substeps and reference (:func:`export_scenario` fills it); without it no example is written.

    Returns
    -------
    CExport
        ``files`` holds ``<prefix>controller.h``, ``<prefix>controller.c`` (and ``example_main.c``,
        ``README.md`` with an example).
    """
    from .controller import controller_loop

    if precision not in PRECISIONS:
        raise InputError(f"precision must be 'double' or 'float', got {check.show(precision)}", field="precision")
    if not isinstance(prefix, str) or not prefix.replace("_", "a").isalnum() or not prefix.isascii() or \
            prefix[:1].isdigit():  # fmt: skip
        raise InputError(f"prefix must be a C identifier (letters, digits and _, not starting with a digit), got "
                         f"{check.show(prefix)}", field="prefix")  # fmt: skip
    if len(prefix) > MAX_PREFIX:
        raise InputError(f"prefix is {len(prefix)} characters long; it starts every C name and file name, and holds "
                         f"at most {MAX_PREFIX}", field="prefix")  # fmt: skip
    (loop, values), realism = controller_loop(control, law, reference, model, ts=ts, delay=delay, actuator=actuator,
                                              velocity=velocity, tau=tau)  # fmt: skip
    pr = _CPrinter(precision == "float")
    P = prefix
    n, nz, r = loop.n, loop.n_z, loop.r
    p_vec = loop.pack(values)
    fields: dict[sp.Symbol, str] = {}
    offsets = loop.offsets()
    for b in loop.blocks:
        f = _field_of(b.name)
        for i, sym in enumerate(b.symbols):
            fields[sym] = "p->ts" if f == "ts" else f"p->{f}[{i}]"
    em = _Emitter(loop, pr, P, fields)
    items = controller_items(loop)
    col = {name: i for i, name in enumerate(loop.output_names)}
    R = "fc_real"

    # ctrl: theta_hat, u (saturated) and u_cmd from ym, z and rb
    outs = {f"o[{col[f'theta_hat{j + 1}']}]": f"th[{j}]" for j in range(r)}
    outs[f"o[{col['u']}]"] = "*out_u"
    if "u_cmd" in col:
        outs[f"o[{col['u_cmd']}]"] = "*out_ucmd"
    ctrl = _prune(assignments(items.ctrl, cse=True), set(outs))
    fn_ctrl = [
        f"static void {P}ctrl(const {P}params *p, {R} t, const {R} *ym, const {R} *z, const {R} *rb, "
        f"{R} *th, {R} *out_u, {R} *out_ucmd)",
        "{",
        "    (void)p; (void)t; (void)ym; (void)z; (void)rb;",
    ]
    fn_ctrl += em.body(ctrl, outs, set())
    if "u_cmd" not in col:
        fn_ctrl.append("    *out_ucmd = *out_u;")
    fn_ctrl.append("}")

    # law_rate: z' at the sample, given the applied u
    dzt = {f"dz[{j}]": f"dz[{j}]" for j in range(nz)}
    extra_needed = set()
    for _, e in items.extra:
        extra_needed |= {s.name for s in e.free_symbols}
    rate = _prune(assignments(items.law_rate, cse=True), set(dzt) | extra_needed)
    fn_law = [
        f"static void {P}law_rate(const {P}params *p, {R} t, const {R} *ym, const {R} *z, {R} u, "
        f"const {R} *rb, {R} *dz)",
        "{",
        "    (void)p; (void)t; (void)ym; (void)z; (void)u; (void)rb; (void)dz;",
    ]
    extra = {f"extra_{j}": f"dz[{j}] = dz[{j}] + ({{}})" for j in range(len(items.extra))}
    fn_law += em.body(rate + [(f"extra_{j}", e) for j, (_, e) in enumerate(items.extra)], {**dzt, **extra}, {"u"})
    fn_law.append("}")

    # init_law: z(0) from the first measurement
    zt = {f"y0[{n + j}]": f"z[{j}]" for j in range(nz)}
    init = _prune(assignments(items.init_law, cse=False), set(zt))
    fn_init = [f"static void {P}init_law(const {P}params *p, {R} t, const {R} *ym, const {R} *rb, {R} *z)", "{",
               "    (void)p; (void)t; (void)ym; (void)rb; (void)z;"]  # fmt: skip
    fn_init += em.body(init, zt, set()) + ["}"]

    fn_proj = []
    if items.project is not None:
        pt = {f"new{j}": f"const {R} new{j}" for j in range(nz)}
        proj = assignments(items.project, cse=True)
        fn_proj = [f"static void {P}project(const {P}params *p, const {R} *ym, {R} *z)", "{",
                   "    (void)p; (void)ym;"]  # fmt: skip
        fn_proj += em.body(proj, pt, set())
        fn_proj += [f"    z[{j}] = new{j};" for j in range(nz)] + ["}"]

    generated = reference is not None
    fn_ref = []
    if generated:
        refs = [(sym.name, sp.sympify(e)) for sym, e in loop.ref_assignments]
        rt = {sym.name: f"rb[{k}]" for k, (sym, _) in enumerate(loop.ref_assignments)}
        saved = {s: em.bind.pop(s) for s, _ in loop.ref_assignments}
        fn_ref = [f"void {P}reference(const {P}params *p, {R} t, {R} *rb)", "{", "    (void)p; (void)t;"]
        fn_ref += em.body(refs, rt, set()) + ["}"]
        em.bind.update(saved)

    # the fixed part's parameters
    sens = realism.sensors
    vel = sens.velocity if sens is not None else "measured"
    used_blocks = {"ctl_ts"}
    if vel == "filtered":
        used_blocks.add("sens_tau")
    if actuator is not None and actuator.rate_max is not None:
        used_blocks.add("act_rate_max")
    sym_block = {sym: b.name for b in loop.blocks for sym in b.symbols}
    used_blocks |= {sym_block[s] for s in em.used_params}
    params = []
    for b in loop.blocks:
        if b.name in used_blocks:
            off, size = offsets[b.name]
            vals = p_vec[off : off + size].tolist()
            if b.name == "ctl_ts":
                size, vals = 1, vals[:1]
            params.append((_field_of(b.name), size, vals, _doc(_field_of(b.name), loop.law_name)))
    ex = CExport(prefix=P, precision=precision, n=n, r=r, n_z=nz, ts=realism.controller.ts,
                 generated_reference=generated, params=params, state_names=loop.state_names[n : n + nz])  # fmt: skip
    header = _header(ex, loop, vel, delay, actuator)
    source = _source(ex, loop, pr, vel, delay, actuator, fn_ctrl, fn_law, fn_init, fn_proj, fn_ref)
    ex.files[f"{P}controller.h"] = header
    ex.files[f"{P}controller.c"] = source
    if example is not None:
        ex.files["example_main.c"] = _example(ex, pr, **example)
        ex.files["README.md"] = _readme(ex, example)
    return ex


# -- the files ------------------------------------------------------------------------------------


def _header(ex: CExport, loop: ClosedLoop, vel: str, delay: bool, actuator) -> str:
    P, G = ex.prefix, ex.prefix.upper()
    R = "float" if ex.precision == "float" else "double"
    n, r, nz = ex.n, ex.r, ex.n_z
    pfields = "\n".join(f"    fc_real {f}{'' if size == 1 and f == 'ts' else f'[{size}]'};  /* {doc} */"
                        for f, size, _, doc in ex.params)  # fmt: skip
    znames = ", ".join(ex.state_names) or "(none)"
    ref_doc = (
        f"NULL: the reference is computed from its formula ({P}reference); or x1d, x1d', ..., x1d^({n})"
        if ex.generated_reference
        else f"x1d, x1d', ..., x1d^({n}) ({n + 1} values; never NULL)"
    )
    extras = []
    if vel != "measured":
        extras.append(
            f"y[1] is ignored: the velocity is the {'filtered ' if vel == 'filtered' else ''}backward "
            "difference of y[0] (0 at the reset)"
        )
    if delay:
        extras.append("a one-sample delay: the command computed at k is applied at k + 1 (u_0 = 0)")
    if actuator is not None:
        extras.append(f"the actuator's limits ({actuator!r}) are applied; the laws see the applied u")
    extra = "".join(f"\n *   - {e}" for e in extras)
    return f"""/* {P}controller.h: an adaptive compensator ({loop.law_name}) as a discrete controller.
 *
 * Generated by adaptcomp from the expressions of its simulation kernel; do not edit.
 * C99, no dynamic memory, no globals, only <math.h>; every number is {P}real ({R}).
 *
 * Call order, once per sample period Ts = {ex.ts!r} s, at t_k (s) with the measurement y_k:
 *     {P}params p;  {P}state s;  {P}real u;
 *     {P}default_params(&p);                  (the designed values; change any field to tune)
 *     {P}reset(&s, &p, t_0, y_0, ref_0);      (the law's state from the first measurement)
 *     each sample k = 0, 1, ...:  {P}step(&s, &p, t_k, y_k, ref_k, &u);  apply u until t_(k+1)
 *   - y: the measured x1..x{n} (position, velocity, ... in the plant's units), {n} values;
 *   - ref: {ref_doc};{extra}
 *   - {P}step's u is the applied control of sample k; s.theta_hat the estimate that produced it;
 *   - a nonzero return ({G}ERR_*) leaves s and u unchanged.
 */
#ifndef {G}CONTROLLER_H
#define {G}CONTROLLER_H

typedef {R} {P}real;

#define {G}N {n}        /* the order: measured states x1..x{n} */
#define {G}R {r}        /* basis functions: theta_hat has {r} values */
#define {G}NZ {nz}       /* the law's states: {znames} */
#define {G}NREF {n + 1}     /* the reference: x1d, x1d', ..., x1d^({n}) */
#define {G}OK 0
#define {G}ERR_MEASUREMENT 1  /* a measurement is not finite */
#define {G}ERR_SIGNAL 2       /* theta_hat or u is not finite (the estimate left the law's range) */
#define {G}ERR_REFERENCE 3    /* no reference: ref is NULL and none is generated, or not finite */
#define {G}ERR_STATE 4        /* the law's initial state is not finite */

typedef struct {{
{pfields}
}} {P}params;

typedef struct {{
    {P}real z[{max(nz, 1)}];          /* the law's state for the next sample: {znames} */
    {P}real theta_hat[{r}];  /* the estimate that produced the last u */
    {P}real u;             /* the last applied u */
    {P}real u_cmd;         /* the last command before saturation (= u without one) */
    {P}real y1_prev;       /* memory: the previous y1 (velocity difference) */
    {P}real v_prev;        /* memory: the previous velocity estimate (filtered difference) */
    {P}real u_prev;        /* memory: the previous applied u (rate limit) */
    {P}real u_delayed;     /* memory: the command computed at the previous sample (delay) */
    long k;                /* samples since the reset */
}} {P}state;

void {P}default_params({P}params *p);
int {P}reset({P}state *s, const {P}params *p, {P}real t, const {P}real *y, const {P}real *ref);
int {P}step({P}state *s, const {P}params *p, {P}real t, const {P}real *y, const {P}real *ref, {P}real *u);
{f"void {P}reference(const {P}params *p, {P}real t, {P}real *rb);" if ex.generated_reference else ""}
#endif
""".replace("fc_real", f"{P}real")


def _source(ex, loop, pr, vel, delay, actuator, fn_ctrl, fn_law, fn_init, fn_proj, fn_ref) -> str:
    P, G = ex.prefix, ex.prefix.upper()
    n, nz = ex.n, ex.n_z
    lit = pr.lit
    defaults = []
    for f, size, vals, _ in ex.params:
        if f == "ts" and size == 1:
            defaults.append(f"    p->ts = {lit(vals[0])};")
        else:
            defaults += [f"    p->{f}[{i}] = {lit(v)};" for i, v in enumerate(vals)]
    measure = []
    if vel == "difference":
        measure.append("    ym[1] = (ym[0] - s->y1_prev) / p->ts;")
    elif vel == "filtered":
        measure += [f"    a = {pr.fn('exp')}(-p->ts / p->sens_tau[0]);",
                    f"    ym[1] = a * s->v_prev + ({lit(1.0)} - a) * (ym[0] - s->y1_prev) / p->ts;"]  # fmt: skip
    act = []
    if delay:
        act.append("    ua = s->u_delayed;")
    if actuator is not None and actuator.rate_max is not None:
        act += ["    lim = p->act_rate_max[0] * p->ts;",
                f"    ua = {pr.fn('fmin')}({pr.fn('fmax')}(ua, s->u_prev - lim), s->u_prev + lim);"]  # fmt: skip
    proj = f"    {P}project(p, ym, s->z);" if fn_proj else ""
    ref_fallback = f"    {P}reference(p, t, rb);\n    return 1;" if ex.generated_reference else "    return 0;"
    locals_ = f"    {P}real ym[{G}N], rb[{G}NREF], th[{G}R], dz[{max(nz, 1)}], unew, ucmd, ua;"
    if vel == "filtered":
        locals_ += f"\n    {P}real a;"
    if actuator is not None and actuator.rate_max is not None:
        locals_ += f"\n    {P}real lim;"
    zero = lit(0.0)
    text = f"""/* {P}controller.c: see {P}controller.h.  Generated by adaptcomp; do not edit. */
#include <math.h>
#include "{P}controller.h"

typedef {P}real fc_real;

void {P}default_params({P}params *p)
{{
{chr(10).join(defaults)}
}}

{chr(10).join(fn_ref)}

{chr(10).join(fn_ctrl)}

{chr(10).join(fn_law)}

{chr(10).join(fn_init)}

{chr(10).join(fn_proj)}

static int {P}ref_at(const {P}params *p, {P}real t, const {P}real *ref, {P}real *rb)
{{
    int i;
    (void)p; (void)t;
    if (ref) {{
        for (i = 0; i < {G}NREF; ++i) {{
            if (!isfinite(ref[i]))
                return 0;
            rb[i] = ref[i];
        }}
        return 1;
    }}
{ref_fallback}
}}

int {P}reset({P}state *s, const {P}params *p, {P}real t, const {P}real *y, const {P}real *ref)
{{
    {P}real ym[{G}N], rb[{G}NREF], z[{max(nz, 1)}];
    int i;
    for (i = 0; i < {G}N; ++i)
        if (!isfinite(y[i]))
            return {G}ERR_MEASUREMENT;
    if (!{P}ref_at(p, t, ref, rb))
        return {G}ERR_REFERENCE;
    for (i = 0; i < {G}N; ++i)
        ym[i] = y[i];
{"    ym[1] = " + zero + ";  /* no difference yet */" if vel != "measured" else ""}
    for (i = 0; i < {max(nz, 1)}; ++i)
        z[i] = {zero};
    {P}init_law(p, t, ym, rb, z);
{proj.replace("s->z", "z")}
    for (i = 0; i < {G}NZ; ++i)
        if (!isfinite(z[i]))
            return {G}ERR_STATE;
    for (i = 0; i < {max(nz, 1)}; ++i)
        s->z[i] = z[i];
    for (i = 0; i < {G}R; ++i)
        s->theta_hat[i] = {zero};
    s->u = s->u_cmd = {zero};
    s->y1_prev = ym[0];
    s->v_prev = s->u_prev = s->u_delayed = {zero};
    s->k = 0;
    return {G}OK;
}}

int {P}step({P}state *s, const {P}params *p, {P}real t, const {P}real *y, const {P}real *ref, {P}real *u)
{{
{locals_}
    int i;
    for (i = 0; i < {G}N; ++i) {{
        if (!isfinite(y[i]))
            return {G}ERR_MEASUREMENT;
        ym[i] = y[i];
    }}
    if (!{P}ref_at(p, t, ref, rb))
        return {G}ERR_REFERENCE;
{chr(10).join(measure)}
{proj}
    {P}ctrl(p, t, ym, s->z, rb, th, &unew, &ucmd);
    ua = unew;
{chr(10).join(act)}
    for (i = 0; i < {G}R; ++i)
        if (!isfinite(th[i]))
            return {G}ERR_SIGNAL;
    if (!isfinite(ua) || !isfinite(ucmd))
        return {G}ERR_SIGNAL;
    {P}law_rate(p, t, ym, s->z, ua, rb, dz);
    for (i = 0; i < {G}NZ; ++i)
        s->z[i] += p->ts * dz[i];
    s->y1_prev = ym[0];
    s->v_prev = ym[{1 if n > 1 else 0}];
    s->u_prev = ua;
    s->u_delayed = unew;
    for (i = 0; i < {G}R; ++i)
        s->theta_hat[i] = th[i];
    s->u = ua;
    s->u_cmd = ucmd;
    s->k += 1;
    *u = ua;
    return {G}OK;
}}
"""
    return _tidy(text.replace("fc_real", f"{P}real").replace(f"typedef {P}real {P}real;\n\n", ""))


def _tidy(text: str) -> str:
    """No runs of blank lines (the optional parts leave some)."""
    out, blank = [], 0
    for line in text.splitlines():
        blank = blank + 1 if not line.strip() else 0
        if blank <= 1:
            out.append(line)
    return "\n".join(out).rstrip() + "\n"


def _example(ex: CExport, pr: _CPrinter, *, loop: ClosedLoop, p: np.ndarray, x0, t_end: float, substeps: int,
             every: int) -> str:  # fmt: skip
    """example_main.c: the controller closing the loop around the plant (in double, RK4 substeps, ZOH)."""
    P, G = ex.prefix, ex.prefix.upper()
    dpr = _CPrinter(False)
    n, nz = loop.n, loop.n_z
    plant_states = list(loop.states[:n]) + list(loop.states[n + nz + loop.n_w : n + nz + loop.n_w + loop.n_f])
    idx = {sym: i for i, sym in enumerate(loop.states)}
    pos = [idx[s] for s in plant_states]
    items = [(sym.name, sp.sympify(e)) for sym, e in loop.sampled.plant_items]
    dys = [(f"dx[{j}]", sp.sympify(loop.sampled.plant_derivatives[i])) for j, i in enumerate(pos)]
    body = _prune(assignments(items + dys, cse=True), {t for t, _ in dys})
    bind = {sym: f"x[{j}]" for j, sym in enumerate(plant_states)}
    for i, sym in enumerate(s for b in loop.blocks for s in b.symbols):
        bind.setdefault(sym, dpr.lit(float(p[i])))  # the plant's numbers, as literals
    lines, _ = _c_lines(body, {t: t for t, _ in dys}, bind, dpr, "double", {"u", "t"},
                        "the example's plant cannot compute")  # fmt: skip
    nx = len(plant_states)
    z0 = [0.0] * nx
    for j, i in enumerate(pos):
        z0[j] = float(x0[j]) if j < n else float(sp.sympify(loop.z0[i - n]))
    ref_fn = []
    if not ex.generated_reference:
        rl = [f"    rb[{k}] = {dpr.doprint(e)};" for k, (_, e) in enumerate(loop.ref_assignments)]
        ref_fn = ["/* the drive's trajectory generator: x1d and its derivatives at t */",
                  f"static void trajectory(double t, {P}real *rb)", "{", "    (void)t;",
                  *[line.replace(" = ", f" = ({P}real)(", 1).replace(";", ");") for line in rl], "}"]  # fmt: skip
    nsamp = int(round(t_end / ex.ts))
    th_fmt = " ".join(["%.17g"] * ex.r)
    th_args = ", ".join(f"(double)s.theta_hat[{j}]" for j in range(ex.r))
    ref_arg = "NULL" if ex.generated_reference else "rb"
    rb_decl = "" if ex.generated_reference else f", rb[{G}NREF]"
    ref_call = "" if ex.generated_reference else "        trajectory(t, rb);\n"
    return f"""/* example_main.c: the exported controller closing the loop around the scenario's plant.
 *
 * The plant (its truth: x1' = x2, ..., xn' = b u - F(x, w, t)) is integrated in double by
 * {substeps} RK4 substeps per sample with u held (zero-order hold), as adaptcomp's sampled-data
 * runs do; the controller measures y = x exactly.  Build and run:
 *     cc -std=c99 -O2 -o example example_main.c {P}controller.c -lm && ./example
 * It prints t, u and theta_hat every {every} samples (and at the end).
 */
#include <stdio.h>
#include <math.h>
#include "{P}controller.h"

#define NX {nx}

static void plant_rhs(double t, const double *x, double u, double *dx)
{{
    (void)t; (void)u;
{chr(10).join(lines)}
}}

{chr(10).join(ref_fn)}

int main(void)
{{
    {P}params p;
    {P}state s;
    {P}real y[{G}N], u = {pr.lit(0.0)}{rb_decl};
    double x[NX] = {{{", ".join(dpr.lit(v) for v in z0)}}}, xt[NX], k1[NX], k2[NX], k3[NX], k4[NX];
    const double ts = {dpr.lit(ex.ts)}, h = ts / {substeps}.0;
    const long samples = {nsamp};
    long k;
    int i, j, err;
    {P}default_params(&p);
    printf("# t u{"".join(f" theta_hat{j + 1}" for j in range(ex.r))}\\n");
    for (k = 0; k <= samples; ++k) {{
        const double t = k * ts;
        for (i = 0; i < {G}N; ++i)
            y[i] = ({P}real)x[i];
{ref_call}        if (k == 0 && (err = {P}reset(&s, &p, ({P}real)t, y, {ref_arg})) != {G}OK) {{
            fprintf(stderr, "reset failed (%d)\\n", err);
            return 1;
        }}
        if ((err = {P}step(&s, &p, ({P}real)t, y, {ref_arg}, &u)) != {G}OK) {{
            fprintf(stderr, "step %ld failed (%d)\\n", k, err);
            return 1;
        }}
        if (k % {every} == 0 || k == samples)
            printf("%.6f %.17g {th_fmt}\\n", t, (double)u, {th_args});
        if (k == samples)
            break;
        for (j = 0; j < {substeps}; ++j) {{
            const double tc = t + j * h;
            plant_rhs(tc, x, (double)u, k1);
            for (i = 0; i < NX; ++i) xt[i] = x[i] + 0.5 * h * k1[i];
            plant_rhs(tc + 0.5 * h, xt, (double)u, k2);
            for (i = 0; i < NX; ++i) xt[i] = x[i] + 0.5 * h * k2[i];
            plant_rhs(tc + 0.5 * h, xt, (double)u, k3);
            for (i = 0; i < NX; ++i) xt[i] = x[i] + h * k3[i];
            plant_rhs(tc + h, xt, (double)u, k4);
            for (i = 0; i < NX; ++i) x[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }}
    }}
    return 0;
}}
"""


def _readme(ex: CExport, example: dict) -> str:
    P = ex.prefix
    ref0, refk = ("NULL", "NULL") if ex.generated_reference else ("ref0", "ref_k")
    if ex.generated_reference:
        ref_text = (f"The reference x1d(t) is generated (`{P}reference`); pass a non-NULL ref (x1d and its {ex.n} "
                    "derivatives) to use your own trajectory.")  # fmt: skip
    else:
        ref_text = (
            f"The reference is an input: ref = x1d and its {ex.n} derivatives at t_k, from your trajectory generator."
        )
    rows = "\n".join(f"| `{f}` | {size} | {', '.join(repr(float(v)) for v in vals)} | {doc} |"
                     for f, size, vals, doc in ex.params)  # fmt: skip
    return f"""# The exported controller

Generated by `adaptcomp export` from the expressions of the simulation kernel: the same
assignments as the numba kernel of `adaptcomp.simulate(..., controller=Sampled(ts={ex.ts!r}))`
and `adaptcomp.Controller`, printed by sympy's C printer. Do not edit; export again.

- `{P}controller.h`, `{P}controller.c`: C99, no dynamic memory, no globals, only `<math.h>`;
  numbers are `{P}real` = `{ex.precision}`.
- `example_main.c`: the controller closing the loop around the scenario's plant (integrated in
  double by {example["substeps"]} RK4 substeps per sample, u held); it prints t, u and theta_hat.

```
cc -std=c99 -O2 -Wall -Wextra -pedantic -o example example_main.c {P}controller.c -lm
./example
```

## Calls

```c
{P}params p; {P}state s; {P}real u;
{P}default_params(&p);                 /* the designed values below; tune any field */
{P}reset(&s, &p, t0, y0, {ref0});   /* the law's state from the first measurement */
/* every Ts = {ex.ts!r} s, at t_k with the measurement y_k = [x1 .. x{ex.n}]: */
if ({P}step(&s, &p, t_k, y_k, {refk}, &u) == 0) {{ /* apply u until t_(k+1) */ }}
```

`s.theta_hat` is the estimate that produced u, `s.z` the law's state ({", ".join(ex.state_names) or "none"}).
{ref_text}

## Parameters (`{P}params`)

| field | size | designed value | what it is |
|---|---|---|---|
{rows}
"""


# -- from a scenario -------------------------------------------------------------------------------


def export_scenario(scenario, law: str | None = None, *, ts: float | None = None, precision: str = "double",
                    prefix: str = "fc_", reference: str = "generated") -> CExport:  # fmt: skip
    """The C files of one law of a scenario, with ``example_main.c`` around the scenario's plant.

    ``ts`` defaults to the scenario's ``[controller] ts``; it must divide the run's span
    ``t_end - t0``.  ``reference``: ``"generated"`` (x1d(t) and its derivatives printed as C)
    or ``"input"`` (the caller passes them at each step).
    """
    from .controller import pick_law, scenario_settings
    from .loop import assemble_with_values
    from .realism import Realism
    from .reference import Reference
    from .sampled import Sampled
    from .settings import steps_of
    from .simulate import realism_kwargs

    spec = pick_law(scenario, law)
    if reference not in ("generated", "input"):
        raise InputError(f"reference must be 'generated' or 'input', got {check.show(reference)}", field="reference")
    if not isinstance(scenario.reference, Reference):
        raise NotApplicable(f"{scenario.file}: the reference is a reference model, whose states a controller does "
                            "not integrate; give [reference] x1d = a formula", field="reference")  # fmt: skip
    settings = scenario_settings(scenario, ts)
    ts = settings["ts"]
    sim = scenario.simulation
    span = sim.t_end - sim.t0
    try:
        samples = steps_of(sim.t_end, ts, sim.t0)
    except InputError:
        m = span / ts
        raise InputError(f"Ts = {ts!r} does not divide the scenario's span t_end - t0 = {span!r} s "
                         f"({m:.6g} samples); choose Ts = span / N, e.g. {span / max(1, round(m)):.6g}",
                         field="ts") from None  # fmt: skip
    rz = scenario.realism
    substeps = rz.controller.substeps if rz.controller is not None else 1
    # the example's plant: the scenario's truth under this controller, measured exactly
    truth = Realism(**{**realism_kwargs(rz), "controller": Sampled(ts=ts, substeps=substeps,
                       delay=settings["delay"]), "sensors": None})  # fmt: skip
    loop, values = assemble_with_values(scenario.plant, scenario.control, spec.law, scenario.reference, truth)
    example = {"loop": loop, "p": loop.pack(values), "x0": scenario.x0, "t_end": span, "substeps": substeps,
               "every": max(1, samples // 100)}  # fmt: skip
    return export_c(
        scenario.control,
        spec.law,
        scenario.reference if reference == "generated" else None,
        **settings,
        precision=precision,
        prefix=prefix,
        example=example,
    )


def ctypes_structs(ex: CExport):
    """ctypes Structures of the exported ``params`` and ``state`` (for driving the compiled C from Python)."""
    real_t = ctypes.c_float if ex.precision == "float" else ctypes.c_double

    class Params(ctypes.Structure):
        _fields_ = [(f, real_t if (f == "ts" and size == 1) else real_t * size) for f, size, _, _ in ex.params]

    class State(ctypes.Structure):
        _fields_ = [("z", real_t * max(ex.n_z, 1)), ("theta_hat", real_t * ex.r), ("u", real_t), ("u_cmd", real_t),
                    ("y1_prev", real_t), ("v_prev", real_t), ("u_prev", real_t), ("u_delayed", real_t),
                    ("k", ctypes.c_long)]  # fmt: skip

    return Params, State
