"""The C printer of the exported controller: sympy's C99 printer with the kernel's semantics, and the C
lines of each function of the controller -- its assignments (:func:`adaptcomp.kernel.sampled_code.controller_items`)
and the sample program's stages (:mod:`adaptcomp.kernel.program`), each input bound once."""

from __future__ import annotations

import math

import sympy as sp
from sympy.codegen.ast import float32, real
from sympy.printing.c import C99CodePrinter

from ..errors import NotApplicable
from ..expr import TIME
from ..kernel.loop import ClosedLoop


class _CPrinter(C99CodePrinter):
    """C99 of the kernel's expressions: sign and Heaviside as the kernel computes them, exact literals."""

    def __init__(self, single: bool):
        super().__init__({"type_aliases": {real: float32}} if single else {})
        self.single = single
        self.clips = False  # a Clip was printed: the source defines clip_

    def lit(self, v: float) -> str:
        r = repr(float(v))
        if not any(c in r for c in ".en"):
            r += ".0"
        return r + ("F" if self.single else "")

    def fn(self, name: str) -> str:
        return name + ("f" if self.single else "")

    def _print_Float(self, expr):
        return self.lit(float(expr))

    def _print_Or(self, expr):
        """a || b with every operand that is itself a condition of two or more in parentheses (-Wparentheses)."""
        args = sorted(expr.args, key=sp.default_sort_key)
        return " || ".join(f"({self._print(a)})" if isinstance(a, sp.And) else self._print(a) for a in args)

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

    def _print_Rint(self, expr):
        return f"{self.fn('rint')}({self._print(expr.args[0])})"

    def _print_Clip(self, expr):
        self.clips = True
        return f"clip_({', '.join(self._print(a) for a in expr.args)})"

    def _print_Normal(self, expr):
        raise NotApplicable("a controller's measurement has no simulated noise: the drive's sensor has its own",
                            field="sensors.noise")  # fmt: skip

    def _print_Interpolated(self, expr):
        raise NotApplicable("a reference from samples cannot be printed as C: export with reference = 'input'",
                            field="reference")  # fmt: skip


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
        self.bind: dict[sp.Symbol, str] = {}
        for i, sym in enumerate(loop.symbols_of("plant")):
            self.bind[sym] = f"ym[{i}]"
        for j, sym in enumerate(loop.symbols_of("law")):
            self.bind[sym] = f"z[{j}]"
        for k, (sym, _) in enumerate(loop.ref_assignments):
            self.bind[sym] = f"rb[{k}]"
        self.bind.update(fields)
        self.used_params: set[sp.Symbol] = set()
        self.derived: list[tuple[str, int]] = []  # the derived constants: name, number of inputs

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


def _program_functions(loop: ClosedLoop, pr: _CPrinter, P: str, em: _Emitter) -> dict[str, list[str]]:
    """The sample program's stages (:mod:`adaptcomp.program`) as C functions: measure, start, actuate, remember,
    and ``derive``, the constants derived from the parameters alone.

    The memories are fields of the state struct, named as the parts declare them.  An assignment of a stage that
    reads parameters only (a filter's a = exp(-Ts/tau), say) is a derived constant:
    computed once into the state's ``d_<name>`` by ``derive``, and again whenever one of its inputs
    (``d_<name>_of``) changed, so that it is precomputed and always in step with the parameters.
    """
    prog = loop.sampled.program
    R = "fc_real"
    bind = {**{x: f"y[{i}]" for i, x in enumerate(prog.x)}, **{y: f"ym[{i}]" for i, y in enumerate(prog.y)},
            **{m.symbol: f"s->{m.name}" for m in prog.memories}, prog.ts: "p->ts", **em.fields}  # fmt: skip
    why = "the sampled-data controller does not have"
    from ..kernel.program import STAGES

    params = set(em.fields) | {prog.ts}
    derived = [(sym, sp.sympify(e)) for stage in STAGES for sym, e in prog.stage(stage)
               if sp.sympify(e).free_symbols and sp.sympify(e).free_symbols <= params
               and not isinstance(sp.sympify(e), sp.Symbol)]  # fmt: skip
    cache = {sym: f"s->d_{sym.name}" for sym, _ in derived}

    def body(stage: str) -> list[str]:
        items = [(sym.name, sp.sympify(e)) for sym, e in prog.stage(stage) if sym not in cache]
        lines, used = _c_lines(items, {}, {**bind, **cache}, pr, R, {prog.u.name}, why)
        em.used_params |= used & set(em.fields)
        return lines

    derive = [f"static void {P}derive({P}state *s, const {P}params *p, int force)", "{",
              "    (void)s; (void)p; (void)force;"]  # fmt: skip
    for sym, e in derived:
        inputs = sorted(e.free_symbols, key=lambda v: v.name)
        lines, used = _c_lines([(sym.name, e)], {sym.name: f"s->d_{sym.name}"}, bind, pr, R, set(), why)
        em.used_params |= used & set(em.fields)
        changed = " || ".join(f"s->d_{sym.name}_of[{j}] != {bind[v]}" for j, v in enumerate(inputs))
        derive += [
            f"    if (force || {changed}) {{",
            *["    " + line for line in lines],
            *[f"        s->d_{sym.name}_of[{j}] = {bind[v]};" for j, v in enumerate(inputs)],
            "    }",
        ]
        em.derived.append((sym.name, len(inputs)))
    derive.append("}")

    def nexts(stage: str) -> list[str]:
        return [f"    mn[{j}] = {m.next.name};" for j, m in enumerate(prog.memories) if prog.assigns(stage, m.next)]

    assigned_start = {sym for sym, _ in prog.start}
    return {
        "measure": [f"static void {P}measure(const {P}params *p, const {P}state *s, const {R} *y, {R} *ym, {R} *mn)",
                    "{", "    (void)p; (void)s; (void)y; (void)mn;", *body("measure"),
                    *[f"    ym[{i}] = {y.name};" for i, y in enumerate(prog.y)], *nexts("measure"), "}"],
        "start": [f"static void {P}start(const {P}params *p, {P}state *s, {R} *ym)", "{",
                  "    (void)p; (void)s; (void)ym;", *body("start"),
                  *[f"    s->{m.name} = {m.symbol.name};" for m in prog.memories],
                  *[f"    ym[{i}] = {y.name};" for i, y in enumerate(prog.y) if y in assigned_start], "}"],
        "actuate": [f"static void {P}actuate(const {P}params *p, const {P}state *s, const {R} *ym, {R} {prog.u.name}, "
                    f"{R} *ua, {R} *mn)", "{", f"    (void)p; (void)s; (void)ym; (void){prog.u.name}; (void)mn;",
                    *body("actuate"), f"    *ua = {prog.applied.name};", *nexts("actuate"), "}"],
        "remember": [f"static void {P}remember({P}state *s, const {R} *mn)", "{", "    (void)s; (void)mn;",
                     *[f"    s->{m.name} = mn[{j}];" for j, m in enumerate(prog.memories)], "}"],
        "derive": derive,
    }  # fmt: skip
