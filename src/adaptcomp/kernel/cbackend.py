"""The C backend: a kernel's generated blocks compiled by the system's C compiler, loaded with ctypes.

numba needs 2-4 s to compile a new structure (its type inference, not LLVM, so the
optimisation level does not change it); a C compiler needs a fraction of a second.  Where one
exists, adaptcomp runs this backend: the *same* generated blocks the numba
module is made of (:func:`adaptcomp.codegen.kernel_blocks`), each Python statement translated
to one C statement by :func:`translate`, put into ``kernel_template.c`` (the fixed part of
``kernel_template.py``, line for line: runs, batches and the controller's calls), compiled with ``-O2
-ffp-contract=off`` (no fused multiply-adds, as numba) into ``kernel_<hash>.so`` in the kernel
cache and loaded with ctypes, which releases the GIL.  The two backends compute the same
operations in the same order; ``tests/test_cbackend.py`` holds them equal to 1e-12 (measured:
bit for bit on the loops tried).

``ADAPTCOMP_BACKEND`` chooses: ``auto`` (the default: C where a compiler is found, numba
otherwise), ``c`` or ``numba``.  ``CC`` names the compiler (default ``cc``).  :func:`adaptcomp.simulate`,
batches (so sweeps) and the :class:`~adaptcomp.Controller` run on the chosen backend.
"""

from __future__ import annotations

import ast
import contextlib
import ctypes
import functools
import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import OutputError, SetupError

__all__ = ["BACKENDS", "backend", "compiler", "translate", "c_source", "CKernel", "load"]

BACKENDS = ("auto", "c", "numba")

CFLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared", "-std=c99", "-fno-math-errno")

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


@functools.cache
def template() -> str:
    return resources.files("adaptcomp.kernel").joinpath("kernel_template.c").read_text()


def c_source(blocks: dict[str, str], header: str = "") -> str:
    """The complete C source of a kernel: the template with the translated blocks at its marker."""
    text = template()
    marker = "/* GENERATED */\n"
    if marker not in text:
        raise Untranslatable("kernel_template.c has no /* GENERATED */ marker")
    return header + text.replace(marker, translate(blocks), 1)


# -- choosing, compiling and loading --------------------------------------------------------------


def backend() -> str:
    """``ADAPTCOMP_BACKEND`` checked: auto, c or numba; ``c`` where no C compiler is found is refused (a set-up
    error, naming the compiler looked for), as nothing could run on it."""
    value = os.environ.get("ADAPTCOMP_BACKEND", "auto").strip().lower() or "auto"
    if value not in BACKENDS:
        raise SetupError(f"ADAPTCOMP_BACKEND = {value!r} is not a backend; allowed: {', '.join(BACKENDS)}",
                         field="ADAPTCOMP_BACKEND")  # fmt: skip
    if value == "c" and compiler() is None:
        cc = os.environ.get("CC")
        looked = f"CC = {cc!r} (not an executable on PATH)" if cc else "cc, gcc and clang on PATH (none is there)"
        raise SetupError(f"ADAPTCOMP_BACKEND = 'c' asks for the C backend, but no C compiler was found: looked for "
                         f"{looked}; install one, set CC to one, or set ADAPTCOMP_BACKEND to auto or numba",
                         field="ADAPTCOMP_BACKEND")  # fmt: skip
    return value


@functools.cache
def compiler() -> str | None:
    """The path of the C compiler (``$CC``, an executable's name or path, else cc, gcc or clang), or None."""
    cc = os.environ.get("CC")
    for name in [cc] if cc else ["cc", "gcc", "clang"]:
        path = shutil.which(name)
        if path:
            return path
    return None


@functools.cache
def _compiler_id(cc: str) -> str:
    """The compiler's file, size and time: part of the hash, so that a new compiler builds anew (a stat, where
    asking ``cc --version`` would cost a process per load)."""
    real = os.path.realpath(cc)
    try:
        st = os.stat(real)
    except OSError:
        return real
    return f"{real}:{st.st_size}:{st.st_mtime_ns}"


class CompileError(RuntimeError):
    """The C compiler refused a kernel (the message holds its first lines of output)."""


_d, _i = ctypes.c_double, ctypes.c_int64


@dataclass
class CKernel:
    """A loaded C kernel: numba's module interface (``refs``, ``init``, ``init_sampled``, ``run``,
    ``run_sampled``) on NumPy arrays, through ctypes."""

    lib: ctypes.CDLL
    path: Path
    digest: str
    compiled: bool = False  # compiled by this process (else loaded from the cache)

    def __post_init__(self):
        lib = self.lib
        _V = ctypes.c_void_p  # arrays go as addresses (a.ctypes.data): 3x cheaper per call than data_as
        lib.ac_refs.argtypes = [_d, _V, _V]
        lib.ac_init.argtypes = [_d, _V, _V, _V, _V]
        lib.ac_init_sampled.argtypes = [_d, _d, _V, _V, _V, _V, _V]
        for f in (lib.ac_run, lib.ac_run_sampled):
            f.argtypes = [_d, _d, _i, _i, _i, _i, _d, _i, _V, _V, _V, _V, _V, _i, _V]
        lib.ac_start_run.argtypes = [_d, _d, _i, _i, _d, _i, _V, _V, _V, _V, _V, _V, _V]
        lib.ac_start_run.restype = None
        lib.ac_run_batch.argtypes = [_d, _d, _i, _d, _i, _V, _V, _V, _V, _V, _V, _i, _i, _i, _i, _i, _i, _i, _i]
        for f in (lib.ac_refs, lib.ac_init, lib.ac_init_sampled, lib.ac_run, lib.ac_run_sampled, lib.ac_run_batch):
            f.restype = None
        lib.ac_ctl_reset.argtypes = [_d, _d, _V, _V, _V, _V, _V, _i]
        lib.ac_ctl_step.argtypes = [_d, _i, _d, _V, _V, _V, _V, _V, _V, _V, _V, _i, _i]
        lib.ac_ctl_reset.restype = lib.ac_ctl_step.restype = _i
        lib.ac_ctl_run.argtypes = [_V, _i, _i, _d, _V, _V, _i, _V, _V, _V, _V, _V, _V, _V, _i, _i, _i, _i, _i, _V, _V,
                                   _V]  # fmt: skip
        lib.ac_ctl_run.restype = None

    def refs(self, t, p, rb):
        self.lib.ac_refs(t, _addr(p), _addr(rb))

    def init(self, t, x0, p, rb, y0):
        self.lib.ac_init(t, _addr(x0), _addr(p), _addr(rb), _addr(y0))

    def init_sampled(self, t0, ts, x0, p, rb, ym, y0):
        self.lib.ac_init_sampled(t0, ts, _addr(x0), _addr(p), _addr(rb), _addr(ym), _addr(y0))

    def _run(self, f, t0, dt, nsteps, i0, i1, rec_every, bound, skip, y, p, T, Y, O, rec):  # noqa: E741
        out = np.zeros(4, dtype=np.int64)
        f(t0, dt, nsteps, i0, i1, rec_every, bound, skip, _addr(y), _addr(p), _addr(T), _addr(Y), _addr(O), rec,
          out.ctypes.data)  # fmt: skip
        return int(out[0]), int(out[1]), int(out[2]), int(out[3])

    def run(self, *args):
        return self._run(self.lib.ac_run, *args)

    def start_run(self, t0, dt, nsteps, rec_every, bound, skip, x0, p, y0, T, Y, O):  # noqa: E741
        """refs, init and run from step 0 to nsteps in one call (y0 receives y(t0)): the figures of run."""
        out = np.zeros(4, dtype=np.int64)
        self.lib.ac_start_run(t0, dt, nsteps, rec_every, bound, skip, _addr(x0), _addr(p), _addr(y0), _addr(T),
                              _addr(Y), _addr(O), out.ctypes.data)  # fmt: skip
        return int(out[0]), int(out[1]), int(out[2]), int(out[3])

    def run_sampled(self, *args):
        return self._run(self.lib.ac_run_sampled, *args)

    def run_batch(self, t0, dt, nsteps, bound, skip, opts, X0, params, RAW, STATUS, TRACE, trace_every,
                  sampled=False):  # fmt: skip
        """numba's run_batch (run_batch_sampled if ``sampled``): the rows split over :func:`threads` threads
        (ctypes releases the GIL while C runs)."""
        N = X0.shape[0]
        if STATUS.dtype != np.int64 or not STATUS.flags.c_contiguous:
            raise TypeError("STATUS must be C-contiguous int64")
        fixed = (t0, dt, nsteps, bound, skip, _addr(opts), _addr(X0), _addr(params), _addr(RAW),
                 STATUS.ctypes.data, _addr(TRACE), trace_every)  # fmt: skip
        sizes = (X0.shape[1], params.shape[1], RAW.shape[1], TRACE.shape[1] if TRACE.ndim == 3 else 0, int(sampled))
        n = max(1, min(threads(), N))
        cuts = [N * i // n for i in range(n + 1)]
        if n == 1:
            self.lib.ac_run_batch(*fixed, 0, N, *sizes)
            return
        import threading

        pool = [threading.Thread(target=self.lib.ac_run_batch, args=(*fixed, a, b, *sizes))
                for a, b in zip(cuts, cuts[1:])]  # fmt: skip
        for th in pool:
            th.start()
        for th in pool:
            th.join()

    def run_batch_sampled(self, *args):
        return self.run_batch(*args, sampled=True)

    # -- the discrete controller: numba's ctl_reset, ctl_step and ctl_run

    def ctl_reset(self, t0, ts, yin, y, p, rb, ym, given):
        return self.lib.ac_ctl_reset(t0, ts, _addr(yin), _addr(y), _addr(p), _addr(rb), _addr(ym), int(given))

    def ctl_step(self, t, k, ts, yin, y, p, rb, ym, o, dz, mn, given, skip):
        return self.lib.ac_ctl_step(t, k, ts, _addr(yin), _addr(y), _addr(p), _addr(rb), _addr(ym), _addr(o),
                                    _addr(dz), _addr(mn), int(given), skip)  # fmt: skip

    def ctl_stepper(self, yin, y, p, rb, ym, o, dz, mn):
        """ctl_step on these arrays for good: ``f(t, k, ts, given, skip)``, with their addresses bound once."""
        f, a = self.lib.ac_ctl_step, [_addr(x) for x in (yin, y, p, rb, ym, o, dz, mn)]
        return lambda t, k, ts, given, skip: f(t, k, ts, *a, given, skip)

    def ctl_run(self, T, k0, ts, Yin, R, y, p, rb, ym, o, dz, mn, given, skip, iu, ith, U, TH):
        out = np.zeros(2, dtype=np.int64)
        self.lib.ac_ctl_run(_addr(T), T.shape[0], k0, ts, _addr(Yin), _addr(R), R.shape[1], _addr(y), _addr(p),
                            _addr(rb), _addr(ym), _addr(o), _addr(dz), _addr(mn), int(given), skip, iu, ith,
                            TH.shape[1], _addr(U), _addr(TH), out.ctypes.data)  # fmt: skip
        return int(out[0]), int(out[1])


def _addr(a: np.ndarray) -> int:
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        raise TypeError("the C kernel takes C-contiguous float64 arrays")
    return a.ctypes.data


_THREADS: list[int] = []


def threads() -> int:
    """The threads of a C batch: :func:`set_threads`, else ``NUMBA_NUM_THREADS`` (the knob the numba
    backend reads), else every core."""
    if _THREADS:
        return _THREADS[-1]
    env = os.environ.get("NUMBA_NUM_THREADS", "").strip()
    return int(env) if env.isdigit() and int(env) > 0 else (os.cpu_count() or 1)


def set_threads(n: int) -> None:
    """The threads of the C batches from now on (the sweep's ``n_jobs``)."""
    _THREADS[:] = [int(n)]


def load(source: str, folder: Path) -> CKernel:
    """The kernel of a C source: loaded from ``folder`` if its checksum holds, else compiled there.  (The process
    keeps a loaded kernel in its structure's entry, :mod:`adaptcomp._memo`: this is called on a miss there.)

    Raises :class:`CompileError` when the compiler fails and :class:`OSError` when the library cannot be
    loaded; the caller falls back to numba.
    """
    cc = compiler()
    if cc is None:
        raise CompileError("no C compiler (set CC, or install cc)")
    digest = hashlib.sha256((source + _compiler_id(cc) + " ".join(CFLAGS)).encode()).hexdigest()[:20]
    k = loaded(digest, folder)
    if k is not None:
        return k
    so, sums = folder / f"kernel_{digest}.so", folder / f"kernel_{digest}.so.sha256"
    if so.exists():  # there, but changed since it was compiled, or not loadable (another machine's library?)
        from .._io import warn

        why = "could not be loaded" if _intact(so, sums) else "was changed or damaged"
        warn(f"the cached C kernel {so.name} {why}; compiling it again")
    _compile(cc, source, folder, so, sums)
    return CKernel(lib=ctypes.CDLL(str(so)), path=so, digest=digest, compiled=True)


def loaded(digest: str, folder: Path) -> CKernel | None:
    """The kernel of a digest (:func:`load`'s) if ``folder`` holds it intact, else None: no source, no compiler
    run (a kernel found through :func:`index`)."""
    if not re.fullmatch(r"[0-9a-f]{20}", digest):
        return None
    so, sums = folder / f"kernel_{digest}.so", folder / f"kernel_{digest}.so.sha256"
    if not _intact(so, sums):
        return None
    try:
        lib = ctypes.CDLL(str(so))
    except OSError:
        return None  # the caller builds it from its source, which heals it
    return CKernel(lib=lib, path=so, digest=digest)


@functools.cache
def _code_hash() -> str:
    """SHA-256 of adaptcomp's own source files (the derivations, the generator, the templates)."""
    root = Path(__file__).resolve().parent.parent  # the package's root: every module of it
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.suffix in (".py", ".c") and p.is_file():
            h.update(p.relative_to(root).as_posix().encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


def index(structure: tuple, method: str, options, folder: Path) -> Path:
    """The file that names the C kernel of a loop's structure, for this adaptcomp code, method, options and
    compiler: a new process finds its kernel there without generating the source (0.05 s of sympy)."""
    key = repr((structure, method, options, _code_hash(), _compiler_id(compiler() or ""), CFLAGS))
    return folder / f"index_{hashlib.sha256(key.encode()).hexdigest()[:20]}.txt"


def _intact(so: Path, sums: Path) -> bool:
    """The library exists and its SHA-256 is the one recorded when it was compiled."""
    try:
        return sums.read_text().strip() == hashlib.sha256(so.read_bytes()).hexdigest()
    except OSError:
        return False


def _compile(cc: str, source: str, folder: Path, so: Path, sums: Path) -> None:
    with tempfile.TemporaryDirectory(dir=folder, prefix=".tmp_c_") as tmp:
        c = Path(tmp) / "kernel.c"
        c.write_text(source)
        out = Path(tmp) / "kernel.so"
        try:
            proc = subprocess.run([cc, *CFLAGS, "-o", str(out), str(c), "-lm"], capture_output=True, text=True,
                                  timeout=300)  # fmt: skip
        except (OSError, subprocess.SubprocessError) as exc:
            raise CompileError(f"{cc} could not be run: {exc}") from None
        if proc.returncode != 0:
            lines = (proc.stderr or proc.stdout).strip().splitlines()
            raise CompileError(f"{cc} failed: " + " | ".join(lines[:5]))
        from .._io import write_text

        # the checksum first: a parallel process that finds it without the library compiles quietly
        with contextlib.suppress(OSError, OutputError):  # without it the library is compiled again next time
            write_text(sums, hashlib.sha256(out.read_bytes()).hexdigest())
        os.replace(out, so)  # atomic: parallel processes never see half a library
