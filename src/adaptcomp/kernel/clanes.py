"""The lane translation: a kernel's generated blocks with L runs advancing in lockstep, for batches.

The same blocks that :mod:`adaptcomp.kernel.ctranslate` makes scalar C of (the numba module's,
:func:`adaptcomp.kernel.codegen.kernel_blocks`), translated so that every function ``f`` becomes ``lane_f``
acting on L runs at once: each state, parameter, signal and accumulator is an array over the lanes (element
``j`` of lane ``l`` at ``a[j * L + l]``), and each run of statements is a loop over the lanes with the
statement's own operations, in its own order, inside.  Built with ``-ffp-contract=off`` and no fast-math, a lane
computes every number exactly as the scalar kernel computes it for its run: ``tests/test_lanes.py`` holds the
two equal with ``==``.

What is the same for every lane is computed once, outside the lane loops: a function's scalar arguments (the
time, the step, the sample index), the locals that depend only on them (``tc = t + i * h``, a time-only term of
a basis or of a disturbance: ``sin(t)`` is printed once, before the lanes), and the reference, where it reads no
parameter (:func:`refs_shared`: then ``rb`` is one buffer for all lanes, and the step computes ``refs`` once per
stage).  The branches of a lane's statements become selects (``if c: x = a`` is ``x = m ? a : x``), so that the
compiler vectorizes the lane loops.  A function that calls another (the step, the plant's substeps) keeps its
calls outside the lanes, so that a call is made once for all of them.

:func:`lane_source` is the whole lane library: the constants, the translated functions and
``kernel_lanes.c`` (the lane runs and the batch entry point).  A construct the lane translation does not know
raises :class:`~adaptcomp.kernel.ctranslate.Untranslatable`; the batch then runs on the scalar kernel.
"""

from __future__ import annotations

import ast
import functools
from importlib import resources

from .ctranslate import _ARRAYS, _CALLS, _MATRIX, Untranslatable, _Function, _literal_int, _name
from .ctranslate import translate as _scalar_translate

__all__ = ["lane_source", "refs_shared", "LANE_BLOCKS"]

LANE_BLOCKS = ("loop", "project", "sampled", "step", "metrics")
_SHARED = {"opts"}  # arrays that every lane reads alike
_VARYING_SCALARS = {"u"}  # scalar arguments that differ per lane (plant_rhs's held u): passed as lane arrays
_HELPERS = {"ipow", "pymin", "pymax", "pymod", "normal"}  # pure helpers of scalars: called per lane
_LANE_HELPERS = {"sampled"}  # helpers that read a lane array: their lane version takes the lane
# calls the compiler cannot vectorize without changing their numbers (libm's, the noise, the table look-up): a
# lane's call is made in a loop of its own over the lanes that hold a run, the rest of its statement vectorized
_SCALAR_ONLY = {f"math.{f}" for f in ("exp", "log", "sin", "cos", "tan", "tanh", "sinh", "cosh", "atan", "asin",
                                     "acos", "atan2", "pow", "hypot", "log10", "log2", "log1p", "expm1", "erf",
                                     "erfc", "asinh", "acosh", "atanh", "gamma", "lgamma")}  # fmt: skip
_SCALAR_ONLY |= {"normal", "sampled"}


def _calls_in(node: ast.AST) -> set[str]:
    return {ast.unparse(n.func) for n in ast.walk(node) if isinstance(n, ast.Call)}


def _kernel_calls(node: ast.AST, kernel: set[str]) -> bool:
    return bool(_calls_in(node) & kernel)


def refs_shared(blocks: dict[str, str]) -> bool:
    """The reference reads no parameter (it depends on t alone): one ``rb`` for every lane."""
    fn = next(f for f in ast.parse(blocks["loop"]).body if isinstance(f, ast.FunctionDef) and f.name == "refs")
    unpacked, read = set(), set()
    for st in fn.body:
        if (isinstance(st, ast.Assign) and isinstance(st.targets[0], ast.Name) and isinstance(st.value, ast.Subscript)
                and getattr(st.value.value, "id", None) == "p"):  # fmt: skip
            unpacked.add(st.targets[0].id)
            continue
        read |= {n.id for n in ast.walk(st) if isinstance(n, ast.Name)}
    return not (read & (unpacked | {"p"}))


class _LaneFunction(_Function):
    """One generated function in its lane form (``lane_<name>``)."""

    def __init__(self, fn: ast.FunctionDef, kernel: set[str], shared: set[str], restrict: bool = True):
        super().__init__(fn)
        self.restrict = restrict  # no call passes one array as two of its arguments
        self.kernel = kernel  # the names of the generated functions
        self.shared = shared  # the array arguments every lane shares
        self.lane = False  # translating inside a loop over the lanes
        self.lane_arrays: set[str] = set()  # varying locals kept as arrays over the lanes
        self.uniform = self._uniform_locals()
        self.aliases = self._parameter_aliases()  # p_k = p[j]: read as p[j] itself (never an array of its own)
        self.masks = 0
        self.hoisted: list[tuple[str, str]] = []  # the time-only terms of the current run of lane statements
        self.temps: list[str] = []  # arrays over the lanes of the calls made apart (_SCALAR_ONLY)
        self.replaced: dict[int, str] = {}  # id of a call node -> its temporary's element
        self.n_uniform = 0
        self.powers: set[int] = set()  # the integer powers used, each printed as a function of its own

    # -- which names are the same for every lane

    def _assigned(self) -> dict[str, list[tuple[ast.expr | None, bool]]]:
        """Each local's assignments: (value, at the function's uniform level)."""
        out: dict[str, list] = {}

        def walk(body, level_uniform):
            for st in body:
                if isinstance(st, ast.Assign) and isinstance(st.targets[0], ast.Name):
                    out.setdefault(st.targets[0].id, []).append((st.value, level_uniform))
                elif isinstance(st, ast.AugAssign) and isinstance(st.target, ast.Name):
                    out.setdefault(st.target.id, []).append((None, False))
                elif isinstance(st, ast.For):
                    walk(st.body, level_uniform)
                elif isinstance(st, ast.If):
                    walk(st.body, False)  # decided per branch: a branch's locals are taken to differ
                    walk(st.orelse, False)

        walk(self.fn.body, True)
        return out

    def _uniform_locals(self) -> set[str]:
        params = {a for a in self.params if a not in _ARRAYS and a not in _MATRIX and a not in _VARYING_SCALARS}
        params |= set(self.params) & self.shared  # an array every lane reads alike
        loops = {n.target.id for n in ast.walk(self.fn) if isinstance(n, ast.For)}
        assigned = self._assigned()
        uniform = params | loops | set(assigned)
        changed = True
        while changed:
            changed = False
            for name, items in assigned.items():
                if name in uniform and not all(v is not None and lvl and self._uniform_expr(v, uniform)
                                               for v, lvl in items):  # fmt: skip
                    uniform.discard(name)
                    changed = True
        return uniform

    def _uniform_expr(self, e: ast.expr, uniform: set[str]) -> bool:
        for n in ast.walk(e):
            if isinstance(n, ast.Name) and n.id not in uniform and (n.id in self.params or n.id in self._locals_all):
                return False
            if isinstance(n, ast.Subscript) and getattr(n.value, "id", None) not in self.shared:
                return False
            if isinstance(n, ast.Call) and ast.unparse(n.func) in (self.kernel | _LANE_HELPERS):
                return False
        return True

    @functools.cached_property
    def _locals_all(self) -> set[str]:
        return {n.id for n in ast.walk(self.fn) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}

    def is_uniform(self, e: ast.expr) -> bool:
        return self._uniform_expr(e, self.uniform)

    def _parameter_aliases(self) -> dict[str, ast.expr]:
        """The locals assigned once, from an element of the parameters (which no function writes)."""
        counts: dict[str, int] = {}
        for n in ast.walk(self.fn):
            if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store):
                counts[n.id] = counts.get(n.id, 0) + 1
        out = {}
        for st in self.fn.body:
            if (isinstance(st, ast.Assign) and isinstance(st.targets[0], ast.Name)
                    and isinstance(st.value, ast.Subscript)
                    and getattr(st.value.value, "id", None) == "p" and "p" not in self.shared
                    and counts.get(st.targets[0].id) == 1 and st.targets[0].id not in self.uniform):  # fmt: skip
                out[st.targets[0].id] = st.value
        return out

    # -- the signature and the body

    def signature(self) -> str:
        args = []
        for a in self.params:
            if a in _ARRAYS or a in _MATRIX or a in _VARYING_SCALARS:
                const = "const " if a in ("p", "opts", "x0", "x") or a in _VARYING_SCALARS else ""
                args.append(f"{const}double *{'restrict ' if self.restrict else ''}{a}")
            else:
                args.append(f"{'i64' if a in self.ints else 'double'} {_name(a)}")
        return f"static void lane_{self.fn.name}({', '.join(args)})"

    def source(self) -> str:
        varying = sorted(n for n in self._locals_all if n not in self.uniform and n not in self.params
                         and n not in self.aliases)  # fmt: skip
        split = any(_kernel_calls(st, self.kernel) or self._is_array_loop(st) or self.scalar_calls(st)
                    for st in self.fn.body)  # fmt: skip
        if split:  # more than one loop over the lanes: a varying local lives in an array over the lanes
            self.lane_arrays = set(varying)
        body = self.block(self.fn.body, 1)
        decl = [f"    double {_name(n)}[L];" for n in sorted(self.lane_arrays) + self.temps]
        ints = sorted(_name(n) for n, t in self.locals.items() if t == "i64" and n in self.uniform)
        dbls = sorted(_name(n) for n, t in self.locals.items() if t == "double" and n in self.uniform)
        decl += [f"    i64 {', '.join(ints)};"] if ints else []
        decl += [f"    double {', '.join(dbls)};"] if dbls else []
        return "\n".join([self.signature() + " {", *decl, *body, "}"])

    def block(self, body: list[ast.stmt], depth: int) -> list[str]:
        """A statement list at the uniform level: uniform statements as they are, calls once for all lanes,
        every other run of statements in one loop over the lanes."""
        out, region = [], []
        for st in body:
            if isinstance(st, ast.Expr) and isinstance(st.value, ast.Constant):
                continue  # a docstring
            if isinstance(st, ast.Assign) and getattr(st.targets[0], "id", None) in self.aliases:
                continue  # read where it is used
            if isinstance(st, ast.Pass):
                continue
            if self._is_uniform_stmt(st):
                out += super().stmt(st, depth)  # before the pending lanes: it reads no lane's value
            elif _kernel_calls(st, self.kernel):
                out += self.region(region, depth)
                region = []
                out += self.composite_stmt(st, depth)
            elif self._is_array_loop(st):
                out += self.region(region, depth)
                region = []
                out += self.array_loop(st, depth)
            else:
                region.append(st)
        return out + self.region(region, depth)

    def _is_uniform_stmt(self, st: ast.stmt) -> bool:
        """A uniform local's assignment, or a write of a uniform value into a shared array (the reference)."""
        if not (isinstance(st, ast.Assign) and self.is_uniform(st.value)):
            return False
        t = st.targets[0]
        if isinstance(t, ast.Name):
            return t.id in self.uniform
        return isinstance(t, ast.Subscript) and getattr(t.value, "id", None) in self.shared and self.is_uniform(t.slice)

    def _is_array_loop(self, st: ast.stmt) -> bool:
        """A loop over elements whose every statement writes an array from arrays and uniform values."""
        if not (isinstance(st, ast.For) and all(self.is_uniform(a) for a in st.iter.args)):
            return False
        for n in ast.walk(st):
            if isinstance(n, ast.If | ast.While):
                return False
            if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store) and n is not st.target:
                if not any(isinstance(f, ast.For) and f.target is n for f in ast.walk(st)):
                    return False
            if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load) and n.id in self._locals_all:
                if n.id not in self.uniform:
                    return False
        return True

    def scalar_calls(self, st: ast.stmt) -> list[ast.expr]:
        """The outermost calls of a statement (not of a branch) that differ per lane and cannot be vectorized."""
        if isinstance(st, ast.If | ast.For) or self._is_uniform_stmt(st):
            return []
        out = []

        def visit(n):
            scalar = isinstance(n, ast.Call) and ast.unparse(n.func) in _SCALAR_ONLY
            scalar |= isinstance(n, ast.BinOp) and isinstance(n.op, ast.Pow) and _literal_int(n.right) is None
            if scalar and not self.is_uniform(n):
                out.append(n)
                return
            for child in ast.iter_child_nodes(n):
                visit(child)

        visit(st)
        return out

    def region(self, stmts: list[ast.stmt], depth: int) -> list[str]:
        """A run of lane statements: one vectorized loop over the lanes; where a statement calls a function that
        cannot be vectorized (split functions only), that call first, in a loop of its own."""
        if not stmts:
            return []
        pad = "    " * depth
        self.lane = True
        self.hoisted = []
        before = dict(self.locals)
        loops, lines = [], []
        for st in stmts:
            for call in self.scalar_calls(st) if self.lane_arrays or self.temps else []:
                if lines:
                    loops.append(("lanes", lines))
                    lines = []
                name = f"tv{len(self.temps) + 1}"
                self.temps.append(name)
                if isinstance(call, ast.Call) and ast.unparse(call.func) == "math.exp" and len(call.args) == 1:
                    # at or below -1024, libm's exp returns +0 by its underflow branch (glibc's and musl's
                    # __math_uflow(0); e^-1024 is far under the least subnormal): the call is skipped there,
                    # as a LuGre or Stribeck curve's exponential is once the body slides
                    body = [f"{pad}    const double arg = {self.expr(call.args[0])};",
                            f"{pad}    {name}[l] = arg <= -1024.0 ? 0.0 : exp(arg);"]  # fmt: skip
                else:
                    body = [f"{pad}    {name}[l] = {self.expr(call)};"]
                self.replaced[id(call)] = f"{name}[l]"
                loops.append(("calls", body))
            lines += self.lane_stmt(st, depth + 1, None)
        if lines:
            loops.append(("lanes", lines))
        hoisted = [f"{pad}const double {name} = {value};" for name, value in self.hoisted]
        new = {n: t for n, t in self.locals.items() if n not in before and n not in self.lane_arrays
               and n not in self.uniform}  # fmt: skip
        for n in new:
            del self.locals[n]
        self.lane = False
        decl = []
        for ctype in ("i64", "double"):
            names = sorted(_name(n) for n, t in new.items() if t == ctype)
            if names:
                zero = "0" if ctype == "i64" else "0.0"
                decl.append(f"{pad}    {ctype} {', '.join(f'{n} = {zero}' for n in names)};")
        out = list(hoisted)
        for kind, body in loops:
            if kind == "calls":  # the lanes that hold a run; a chunk's spare lanes copy its last run's value
                name = body[-1].split("[", 1)[0].strip()
                out += [f"{pad}for (int l = 0; l < ACTIVE; l++) {{", *body, f"{pad}}}",
                        f"{pad}for (int l = ACTIVE; l < L; l++) {name}[l] = {name}[ACTIVE - 1];"]  # fmt: skip
            else:
                out += [f"{pad}for (int l = 0; l < L; l++) {{", *decl, *body, f"{pad}}}"]
        return out

    def array_loop(self, st: ast.For, depth: int) -> list[str]:
        """``for j: a[j] = ...`` as ``for j: for l: a[j][l] = ...``: the lanes innermost, contiguous."""
        pad = "    " * depth
        it = st.iter
        lo, hi = ("0", self.expr(it.args[0])) if len(it.args) == 1 else map(self.expr, it.args)
        v = st.target.id
        self.ints.add(v)
        inner = self.block(st.body, depth + 1)
        return [f"{pad}for (i64 {v} = {lo}; {v} < {hi}; {v}++) {{", *inner, f"{pad}}}"]

    def composite_stmt(self, st: ast.stmt, depth: int) -> list[str]:
        """A statement that calls a generated function: the call once for every lane; loops and branches around
        calls must be the same for every lane."""
        pad = "    " * depth
        if isinstance(st, ast.Expr) and isinstance(st.value, ast.Call):
            return [f"{pad}{self.lane_call(st.value)};"]
        if isinstance(st, ast.For) and all(self.is_uniform(a) for a in st.iter.args):
            it = st.iter
            lo, hi = ("0", self.expr(it.args[0])) if len(it.args) == 1 else map(self.expr, it.args)
            v = st.target.id
            self.ints.add(v)
            return [f"{pad}for (i64 {v} = {lo}; {v} < {hi}; {v}++) {{", *self.block(st.body, depth + 1), f"{pad}}}"]
        if isinstance(st, ast.If) and self.is_uniform(st.test):
            out = [f"{pad}if ({self.expr(st.test)}) {{", *self.block(st.body, depth + 1)]
            if st.orelse:
                out += [f"{pad}}} else {{", *self.block(st.orelse, depth + 1)]
            return [*out, f"{pad}}}"]
        raise Untranslatable(f"lanes: a call inside a statement that differs per lane: {ast.unparse(st)}")

    def lane_call(self, call: ast.Call) -> str:
        f = ast.unparse(call.func)
        args = []
        for a in call.args:
            if isinstance(a, ast.Subscript) and ast.unparse(a.value) in _MATRIX and not isinstance(a.slice, ast.Tuple):
                name = ast.unparse(a.value)
                stride = _MATRIX[name] if name in self.shared else f"{_MATRIX[name]} * L"
                args.append(f"({name} + ({self.expr(a.slice)}) * {stride})")
            elif isinstance(a, ast.Name) and a.id in self.lane_arrays:
                args.append(_name(a.id))  # a varying scalar: its array over the lanes
            elif isinstance(a, ast.Name) and (a.id in _ARRAYS or a.id in _MATRIX or a.id in _VARYING_SCALARS):
                args.append(a.id)
            elif self.is_uniform(a):
                args.append(self.expr(a))
            else:
                raise Untranslatable(f"lanes: an argument that differs per lane: {ast.unparse(a)} in {f}")
        return f"lane_{f}({', '.join(args)})"

    # -- statements inside the lanes: branches become selects

    def lane_stmt(self, st: ast.stmt, depth: int, mask: str | None) -> list[str]:
        pad = "    " * depth
        if isinstance(st, ast.If):
            if not _simple_branches(st):
                if mask is not None:
                    raise Untranslatable(f"lanes: a loop inside a branch: {ast.unparse(st)}")
                return self.stmt(st, depth)
            self.masks += 1
            m = f"m{self.masks}"
            test = f"(({self.expr(st.test)}) != 0)"
            lines = [f"{pad}const int {m} = {test if mask is None else f'{mask} & {test}'};"]
            for s in st.body:
                lines += self.lane_stmt(s, depth, m)
            if st.orelse:
                self.masks += 1
                n = f"m{self.masks}"
                lines.append(f"{pad}const int {n} = {f'!{m}' if mask is None else f'{mask} & !{m}'};")
                for s in st.orelse:
                    lines += self.lane_stmt(s, depth, n)
            return lines
        if mask is None:
            return self.stmt(st, depth)
        if isinstance(st, ast.Assign) and len(st.targets) == 1:
            target = st.targets[0]
            if isinstance(target, ast.Name) and target.id not in self.params:
                self.locals.setdefault(target.id, "double")
            t = self.expr(target)
            return [f"{pad}{t} = {mask} ? {self.expr(st.value)} : {t};"]
        if isinstance(st, ast.AugAssign) and type(st.op) in (ast.Add, ast.Sub, ast.Mult):
            t = self.expr(st.target)
            op = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*"}[type(st.op)]
            return [f"{pad}{t} = {mask} ? ({t} {op} {self.expr(st.value)}) : {t};"]
        raise Untranslatable(f"lanes: {ast.unparse(st)} inside a branch")

    # -- expressions: the lane's element of every lane array

    def expr(self, e: ast.expr) -> str:
        if self.lane and id(e) in self.replaced:
            return self.replaced[id(e)]
        if self.lane and isinstance(e, ast.Name) and e.id in self.aliases:
            return self.expr(self.aliases[e.id])
        if (self.lane and isinstance(e, ast.Call | ast.BinOp | ast.UnaryOp) and self.is_uniform(e)
                and any(isinstance(n, ast.Call) for n in ast.walk(e))):  # fmt: skip
            # a time-only term (0.2 sin(3 t) of a disturbance): computed once, before the lanes
            self.lane = False
            value = self.expr(e)
            self.lane = True
            self.n_uniform += 1
            self.hoisted.append((f"tu{self.n_uniform}", value))
            return self.hoisted[-1][0]
        if self.lane and isinstance(e, ast.Name):
            if e.id in self.lane_arrays or e.id in _VARYING_SCALARS and e.id in self.params:
                return f"{_name(e.id)}[l]"
        if isinstance(e, ast.Subscript) and isinstance(e.value, ast.Name):
            name = e.value.id
            if name not in self.shared and (name in _ARRAYS or name in _MATRIX):
                if not self.lane:
                    raise Untranslatable(f"lanes: {ast.unparse(e)} outside the lanes")
                if isinstance(e.slice, ast.Tuple) and name in _MATRIX and len(e.slice.elts) == 2:
                    r, c = (self.expr(x) for x in e.slice.elts)
                    return f"{name}[(({r}) * {_MATRIX[name]} + ({c})) * L + l]"
                return f"{name}[({self.expr(e.slice)}) * L + l]"
        if isinstance(e, ast.Call) and ast.unparse(e.func) in _LANE_HELPERS:
            if not self.lane:
                raise Untranslatable(f"lanes: {ast.unparse(e)} outside the lanes")
            args = [self.expr(a) for a in e.args]
            return f"lane_{ast.unparse(e.func)}({', '.join(args)}, l)"
        if isinstance(e, ast.Call) and ast.unparse(e.func) in self.kernel:
            raise Untranslatable(f"lanes: a call inside an expression: {ast.unparse(e)}")
        if isinstance(e, ast.Call) and not (ast.unparse(e.func) in _CALLS or ast.unparse(e.func) in _HELPERS
                                            or ast.unparse(e.func) in ("int", "float")):  # fmt: skip
            raise Untranslatable(f"lanes: an unknown call {ast.unparse(e.func)}")
        if isinstance(e, ast.BinOp) and isinstance(e.op, ast.Pow):
            b = _literal_int(e.right)
            if b is None:
                return f"pow({self.expr(e.left)}, {self.expr(e.right)})"
            self.powers.add(b)
            return f"{_ipow_name(b)}({self.expr(e.left)})"
        if self.lane and isinstance(e, ast.BoolOp):  # pure operands: both evaluated, so no branch in the lanes
            op = " & " if isinstance(e.op, ast.And) else " | "
            return "(" + op.join(f"(({self.expr(v)}) != 0)" for v in e.values) + ")"
        return super().expr(e)


def _ipow_name(b: int) -> str:
    return f"ipow_{'m' if b < 0 else ''}{abs(b)}"


def ipow_source(b: int) -> str:
    """``ipow(a, b)`` of kernel_template.c for a literal b, its loop unrolled: the same multiplications in the same
    order (a loop in a lane would keep the compiler from vectorizing it)."""
    e, lines = abs(b), ["    double r = 1.0;"]
    while e != 0:
        if e & 1:
            lines.append("    r *= a;")
        e >>= 1
        if e:
            lines.append("    a *= a;")
    ret = "1.0 / r" if b < 0 else "r"
    return "\n".join([f"static inline double {_ipow_name(b)}(double a) {{", *lines, f"    return {ret};", "}"])


def _simple_branches(st: ast.If) -> bool:
    """Only assignments and further branches: a select per assignment computes the same."""
    for s in [*st.body, *st.orelse]:
        if isinstance(s, ast.If):
            if not _simple_branches(s):
                return False
        elif not isinstance(s, ast.Assign | ast.AugAssign):
            return False
    return True


def _aliased(fns: list[ast.FunctionDef], kernel: set[str]) -> set[str]:
    """The functions that some call gives one array twice (the step's ``project(tn, y, y, p)``): their arguments
    are not ``restrict``.  (``kernel_lanes.c`` passes distinct arrays to every function it calls.)"""
    out = set()
    for fn in fns:
        for n in ast.walk(fn):
            if isinstance(n, ast.Call) and ast.unparse(n.func) in kernel:
                names = [ast.unparse(a) for a in n.args if isinstance(a, ast.Name | ast.Subscript)]
                if len(names) != len(set(names)):
                    out.add(ast.unparse(n.func))
    return out


@functools.cache
def template() -> str:
    return resources.files("adaptcomp.kernel").joinpath("kernel_lanes.c").read_text()


def lane_functions(blocks: dict[str, str]) -> tuple[list[str], list[str]]:
    """The prototypes and definitions of every generated function in its lane form."""
    fns = [fn for name in LANE_BLOCKS for fn in ast.parse(blocks[name]).body if isinstance(fn, ast.FunctionDef)]
    kernel = {fn.name for fn in fns}
    shared = set(_SHARED) | ({"rb", "RB"} if refs_shared(blocks) else set())
    aliased = _aliased(fns, kernel)
    lanes = [_LaneFunction(fn, kernel, shared, restrict=fn.name not in aliased) for fn in fns]
    bodies = [f.source() for f in lanes]
    powers = sorted(set().union(*(f.powers for f in lanes)))
    return [f.signature() + ";" for f in lanes], [ipow_source(b) for b in powers] + bodies


def written_outputs(blocks: dict[str, str]) -> list[int]:
    """The signals some function writes (``o[k] = ...``): the others stay 0, which is finite, so a step checks
    only these (a kernel specialised to a few metrics computes a few signals)."""
    out = set()
    for name in LANE_BLOCKS:
        for n in ast.walk(ast.parse(blocks[name])):
            targets = n.targets if isinstance(n, ast.Assign) else [n.target] if isinstance(n, ast.AugAssign) else []
            for t in targets:
                if isinstance(t, ast.Subscript) and getattr(t.value, "id", None) == "o":
                    k = _literal_int(t.slice)
                    if k is None:
                        raise Untranslatable(f"lanes: a signal written at {ast.unparse(t)}")
                    out.add(k)
    return sorted(out)


def checks_source(written: list[int], skip: int, ny: int) -> str:
    """``lane_bad_states`` and ``lane_bad_signals``: each lane's flag raised where a state is beyond the bound, or
    a written signal (but ``skip``, the V of a law without one) is not finite; each one loop over the lanes."""
    states = [f"!(fabs(y[{j} * L + l]) <= bound)" for j in range(ny)] or ["0"]
    signals = [f"!(fabs(o[{k} * L + l]) <= DBL_MAX)" for k in written if k != skip] or ["0"]
    return "\n".join([
        "static void lane_bad_states(const double *restrict y, double bound, int *restrict bad) {",
        "    for (int l = 0; l < L; l++)", f"        bad[l] |= {' | '.join(states)};", "}", "",
        "static void lane_bad_signals(const double *restrict o, int *restrict bad) {",
        "    for (int l = 0; l < L; l++)", f"        bad[l] |= {' | '.join(signals)};", "}"])  # fmt: skip


def _ny(blocks: dict[str, str]) -> int:
    for st in ast.parse(blocks["constants"]).body:
        if isinstance(st, ast.Assign) and getattr(st.targets[0], "id", None) == "NY":
            return int(ast.literal_eval(st.value))
    raise Untranslatable("the constants name no NY")


def lane_source(blocks: dict[str, str], lanes: int, header: str = "", skip: int = -1) -> str:
    """The complete C source of a loop's lane library for ``lanes`` lanes; ``skip``: the signal a step does not
    check (the batch's: V where the law has none)."""
    if lanes not in (1, 2, 4, 8, 16, 32):
        raise ValueError(f"lanes must be 1, 2, 4, 8, 16 or 32, got {lanes!r}")
    scalar = _scalar_translate(blocks, names=())  # the enum of the constants and the helpers, no functions
    protos, bodies = lane_functions(blocks)
    shared = int(refs_shared(blocks))
    written = written_outputs(blocks)
    generated = "\n".join([scalar, f"#define L {lanes}", f"#define RB_SHARED {shared}",
                           "#define LR (RB_SHARED ? 1 : L)",
                           "static __thread int ACTIVE = L; /* the lanes of the chunk that hold a run */",
                           "", *protos, "", checks_source(written, skip, _ny(blocks)), "",
                           "\n\n".join(bodies)])  # fmt: skip
    text = template()
    for marker in ("/* GENERATED */\n", "/* SCALAR HELPERS */\n"):
        if marker not in text:
            raise Untranslatable(f"kernel_lanes.c has no {marker.strip()} marker")
    text = text.replace("/* SCALAR HELPERS */\n", scalar_helpers(), 1)
    return header + text.replace("/* GENERATED */\n", generated + "\n", 1)


def scalar_helpers() -> str:
    """``ipow``, ``mix`` and ``normal`` as ``kernel_template.c`` defines them, its text itself: a lane draws the
    noise and raises to a power with the scalar kernel's very operations."""
    from .cbackend import template as scalar_template

    text, out = scalar_template(), []
    for head in ("static double ipow(double a, i64 b) {", "static uint64_t mix(uint64_t x) {",
                 "static double normal(i64 seed, i64 run, i64 k, i64 ch) {"):  # fmt: skip
        start = text.index(head)
        out.append(text[start : text.index("\n}\n", start) + 3])
    return "\n".join(out)
