"""The translation of a kernel's generated Python blocks into C99, one C statement per Python statement.

The blocks are the ones the numba module is made of (:func:`adaptcomp.kernel.codegen.kernel_blocks`);
:func:`translate` makes of them an enum of the constants, prototypes and the functions' definitions, which
:mod:`adaptcomp.kernel.cbackend` puts into ``kernel_template.c``.  The C computes the same operations in
the same order as numba: integer powers by squaring, Python's ``min``, ``max`` and ``%``, ``/`` always in
double.
"""

from __future__ import annotations

import ast

__all__ = ["translate", "Untranslatable"]

# the kernel's arrays: K holds a stage per row of NY, RB a reference buffer per row of NR
_MATRIX = {"K": "NY", "RB": "NR"}
_INT_PARAMS = {"k", "nsub", "off", "m", "hold", "ch"}
_ARRAYS = {"y", "p", "rb", "dy", "o", "x0", "y0", "ym", "dz", "yt", "x", "raw", "opts", "mn"}
_CONST = {"p", "opts", "x0", "x"}  # read, never written: const, as the fixed part passes them

_CALLS = {  # Python (as codegen prints it) -> C
    "abs": "fabs", "math.sin": "sin", "math.cos": "cos", "math.tan": "tan", "math.exp": "exp", "math.log": "log",
    "math.sqrt": "sqrt", "math.tanh": "tanh", "math.sinh": "sinh", "math.cosh": "cosh", "math.atan": "atan",
    "math.asin": "asin", "math.acos": "acos", "math.atan2": "atan2", "math.copysign": "copysign",
    "math.fabs": "fabs", "math.floor": "floor", "math.ceil": "ceil", "math.pow": "pow", "math.hypot": "hypot",
    "math.log10": "log10", "math.log2": "log2", "math.log1p": "log1p", "math.expm1": "expm1", "math.erf": "erf",
    "math.erfc": "erfc", "math.asinh": "asinh", "math.acosh": "acosh", "math.atanh": "atanh",
    "math.gamma": "tgamma", "math.lgamma": "lgamma", "np.rint": "rint", "min": "pymin", "max": "pymax",
}  # fmt: skip
_CONSTANTS = {"math.pi": repr(3.141592653589793), "math.e": repr(2.718281828459045), "math.nan": "NAN",
              "math.inf": "INFINITY"}  # fmt: skip
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_CMP = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
# names that a generated local must not take in C (keywords, and the functions the C calls)
_RESERVED = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else", "enum", "extern",
    "float", "for", "goto", "if", "inline", "int", "long", "register", "restrict", "return", "short", "signed",
    "sizeof", "static", "struct", "switch", "typedef", "union", "unsigned", "void", "volatile", "while", "i64",
    "NAN", "INFINITY", "ipow", "pymin", "pymax", "pymod", "sampled", "normal", *_CALLS.values(),
}  # fmt: skip


class Untranslatable(Exception):
    """A construct of the generated Python that the translator does not know (a bug of the generator)."""


def _name(n: str) -> str:
    return n + "_" if n in _RESERVED else n


class _Function:
    """The translation of one generated function."""

    def __init__(self, fn: ast.FunctionDef):
        self.fn = fn
        self.params = [a.arg for a in fn.args.args]
        self.ints: set[str] = {a for a in self.params if a in _INT_PARAMS}
        self.locals: dict[str, str] = {}  # name -> C type, declared at the top

    def signature(self) -> str:
        args = []
        for a in self.params:
            if a in _ARRAYS or a in _MATRIX:
                args.append(f"{'const ' if a in _CONST else ''}double *{a}")
            else:
                args.append(f"{'i64' if a in self.ints else 'double'} {_name(a)}")
        return f"static void {self.fn.name}({', '.join(args)})"

    def source(self) -> str:
        body = []
        for st in self.fn.body:
            body += self.stmt(st, 1)
        decl = []
        for ctype in ("i64", "double"):
            names = sorted(_name(n) for n, t in self.locals.items() if t == ctype)
            if names:
                decl.append(f"    {ctype} {', '.join(names)};")
        return "\n".join([self.signature() + " {", *decl, *body, "}"])

    # -- statements

    def stmt(self, st: ast.stmt, depth: int) -> list[str]:
        pad = "    " * depth
        if isinstance(st, ast.Expr):
            if isinstance(st.value, ast.Constant) and isinstance(st.value.value, str):
                return []  # a docstring
            return [f"{pad}{self.expr(st.value)};"]
        if isinstance(st, ast.Pass):
            return []
        if isinstance(st, ast.Assign) and len(st.targets) == 1:
            target = st.targets[0]
            if isinstance(target, ast.Name) and target.id not in self.params:
                is_int = isinstance(st.value, ast.Call) and getattr(st.value.func, "id", None) == "int"
                self.locals.setdefault(target.id, "i64" if is_int else "double")
            return [f"{pad}{self.expr(target)} = {self.expr(st.value)};"]
        if isinstance(st, ast.AugAssign) and type(st.op) in _BINOPS:
            return [f"{pad}{self.expr(st.target)} {_BINOPS[type(st.op)]}= {self.expr(st.value)};"]
        if isinstance(st, ast.For) and isinstance(st.target, ast.Name) and not st.orelse:
            it = st.iter
            if not (isinstance(it, ast.Call) and getattr(it.func, "id", None) == "range" and 1 <= len(it.args) <= 2):
                raise Untranslatable(ast.unparse(st.iter))
            lo, hi = ("0", self.expr(it.args[0])) if len(it.args) == 1 else map(self.expr, it.args)
            v = st.target.id
            self.ints.add(v)
            out = [f"{pad}for (i64 {v} = {lo}; {v} < {hi}; {v}++) {{"]
            for s in st.body:
                out += self.stmt(s, depth + 1)
            return [*out, f"{pad}}}"]
        if isinstance(st, ast.If):
            out = [f"{pad}if ({self.expr(st.test)}) {{"]
            for s in st.body:
                out += self.stmt(s, depth + 1)
            if st.orelse:
                out.append(f"{pad}}} else {{")
                for s in st.orelse:
                    out += self.stmt(s, depth + 1)
            return [*out, f"{pad}}}"]
        raise Untranslatable(ast.unparse(st))

    # -- expressions

    def expr(self, e: ast.expr) -> str:
        if isinstance(e, ast.Name):
            return _name(e.id)
        if isinstance(e, ast.Constant):
            v = e.value
            if isinstance(v, bool):
                return str(int(v))
            if isinstance(v, int):
                return str(v)
            if isinstance(v, float):
                r = repr(v)
                return r if any(c in r for c in ".e") else ("INFINITY" if v > 0 else "-INFINITY")
            raise Untranslatable(repr(v))
        if isinstance(e, ast.Attribute):
            full = ast.unparse(e)
            if full in _CONSTANTS:
                return _CONSTANTS[full]
            raise Untranslatable(full)
        if isinstance(e, ast.BinOp):
            a, b = self.expr(e.left), self.expr(e.right)
            if isinstance(e.op, ast.Pow):
                exponent = _literal_int(e.right)
                return f"ipow({a}, {exponent})" if exponent is not None else f"pow({a}, {b})"
            if isinstance(e.op, ast.Div):
                return f"((double)({a}) / ({b}))"
            if isinstance(e.op, ast.Mod):
                return f"pymod({a}, {b})"
            if type(e.op) in _BINOPS:
                return f"({a} {_BINOPS[type(e.op)]} {b})"
            raise Untranslatable(ast.unparse(e))
        if isinstance(e, ast.UnaryOp):
            a = self.expr(e.operand)
            ops = {ast.USub: "-", ast.UAdd: "+", ast.Not: "!"}
            if type(e.op) in ops:
                return f"({ops[type(e.op)]}{a})"
            raise Untranslatable(ast.unparse(e))
        if isinstance(e, ast.IfExp):
            return f"({self.expr(e.test)} ? {self.expr(e.body)} : {self.expr(e.orelse)})"
        if isinstance(e, ast.Compare):
            parts, left = [], e.left
            for op, right in zip(e.ops, e.comparators):
                if type(op) not in _CMP:
                    raise Untranslatable(ast.unparse(e))
                parts.append(f"({self.expr(left)} {_CMP[type(op)]} {self.expr(right)})")
                left = right
            return parts[0] if len(parts) == 1 else "(" + " && ".join(parts) + ")"
        if isinstance(e, ast.BoolOp):
            op = " && " if isinstance(e.op, ast.And) else " || "
            return "(" + op.join(self.expr(v) for v in e.values) + ")"
        if isinstance(e, ast.Subscript) and isinstance(e.value, ast.Name):
            name = e.value.id
            if isinstance(e.slice, ast.Tuple) and name in _MATRIX and len(e.slice.elts) == 2:
                r, c = (self.expr(x) for x in e.slice.elts)
                return f"{name}[({r}) * {_MATRIX[name]} + ({c})]"
            return f"{name}[{self.expr(e.slice)}]"
        if isinstance(e, ast.Call) and not e.keywords:
            f = ast.unparse(e.func)
            args = [self._arg(a) for a in e.args]
            if f == "int":
                return f"((i64)({args[0]}))"
            if f == "float":
                return f"((double)({args[0]}))"
            if f in _CALLS:
                return f"{_CALLS[f]}({', '.join(args)})"
            if isinstance(e.func, ast.Name) and "." not in f:  # a kernel function (refs, rhs, sampled, ...)
                return f"{f}({', '.join(args)})"
            raise Untranslatable(f)
        raise Untranslatable(ast.unparse(e))

    def _arg(self, a: ast.expr) -> str:
        """An argument: a row of a matrix (K[1], RB[0]) is a pointer into it."""
        if isinstance(a, ast.Subscript) and ast.unparse(a.value) in _MATRIX and not isinstance(a.slice, ast.Tuple):
            name = ast.unparse(a.value)
            return f"({name} + ({self.expr(a.slice)}) * {_MATRIX[name]})"
        return self.expr(a)


def _literal_int(e: ast.expr) -> int | None:
    """The exponent as numba sees it: an integer literal (a negative one too), else None."""
    if isinstance(e, ast.Constant) and type(e.value) is int:
        return e.value
    if isinstance(e, ast.UnaryOp) and isinstance(e.op, ast.USub):
        v = _literal_int(e.operand)
        return None if v is None else -v
    return None


def translate(
    blocks: dict[str, str], names: tuple[str, ...] = ("loop", "project", "sampled", "step", "metrics")
) -> str:
    """C of the constants and of the functions of the named blocks: an enum, prototypes, then definitions."""
    consts = []
    for st in ast.parse(blocks["constants"]).body:
        if not isinstance(st, ast.Assign) or len(st.targets) != 1:
            raise Untranslatable(ast.unparse(st))
        t, v = st.targets[0], st.value
        pairs = zip(t.elts, v.elts) if isinstance(t, ast.Tuple) else [(t, v)]
        consts += [f"{a.id} = {ast.literal_eval(b)}" for a, b in pairs]
    fns = [_Function(fn) for name in names for fn in ast.parse(blocks[name]).body if isinstance(fn, ast.FunctionDef)]
    bodies = [f.source() for f in fns]  # first: it finds the int locals the signatures do not need
    out = ["enum {", *[f"    {c}," for c in consts], "};", ""]
    out += [
        "static double pymin(double a, double b) { return b < a ? b : a; }",
        "static double pymax(double a, double b) { return b > a ? b : a; }",
        "static double pymod(double a, double b) { double r = fmod(a, b);"
        " return (r != 0.0 && ((r < 0.0) != (b < 0.0))) ? r + b : r; }",
        "",
    ]
    out += [f.signature() + ";" for f in fns] + [""]
    return "\n".join(out + ["\n\n".join(bodies)]) + "\n"
