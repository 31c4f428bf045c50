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

__all__ = ["BACKENDS", "backend", "compiler", "c_source", "CKernel", "load"]


def __getattr__(name: str):
    """The translator's ``translate`` and ``Untranslatable``, imported when first asked for (PEP 562)."""
    if name in ("translate", "Untranslatable"):
        from . import ctranslate

        return getattr(ctranslate, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


BACKENDS = ("auto", "c", "numba")

# -fno-tree-slp-vectorize: GCC 12's -O2 packs pairs of the generated scalar statements (y - x^d, the copies
# of y into ym) into vectors and unpacks them again, which cost a controller's sample some 5 ns of its 50 (10 %);
# it changes no number (no reassociation either way).  Clang takes the same flag.
CFLAGS = ("-O2", "-ffp-contract=off", "-fno-tree-slp-vectorize", "-fPIC", "-shared", "-std=c99", "-fno-math-errno")


@functools.cache
def template() -> str:
    return resources.files("adaptcomp.kernel").joinpath("kernel_template.c").read_text()


def c_source(blocks: dict[str, str], header: str = "") -> str:
    """The complete C source of a kernel: the template with the translated blocks at its marker."""
    from .ctranslate import Untranslatable, translate  # a kernel loaded from the cache needs no translator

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
        lib.ac_ctl_step_bound.argtypes = [_V, _d, _i, _d, _i, _i]
        lib.ac_ctl_reset.restype = lib.ac_ctl_step.restype = lib.ac_ctl_step_bound.restype = _i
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

    def start_run(self, t0, dt, nsteps, rec_every, bound, skip, p, block, cuts):
        """refs, init and run from step 0 to nsteps in one call, on the arrays of one block (engine.run_block:
        x0, y0 receiving y(t0), T, Y, O and the figures, from one address): the figures of run."""
        b = _addr(block)
        x0, y0, T, Y, O, out = (b + 8 * c for c in cuts[:6])  # noqa: E741 - float64 and int64: 8 bytes a number
        self.lib.ac_start_run(t0, dt, nsteps, rec_every, bound, skip, x0, _addr(p), y0, T, Y, O, out)
        return tuple(block[cuts[5] : cuts[6]].view(np.int64).tolist())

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
        arrays = (yin, y, p, rb, ym, o, dz, mn)
        a = np.array([_addr(x) for x in arrays], dtype=np.uintp)
        step = functools.partial(self.lib.ac_ctl_step_bound, a.ctypes.data)  # called by C: no Python frame
        step.arrays = (a, *arrays)  # alive while the stepper is: C holds their addresses
        return step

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
    found = open_cached(digest, folder, "kernel")
    return None if found is None else CKernel(lib=found[0], path=found[1], digest=digest)


def open_cached(digest: str, folder: Path, prefix: str) -> tuple[ctypes.CDLL, Path] | None:
    """The library ``<prefix>_<digest>.so`` of ``folder``, loaded, if its checksum holds; else None (the caller
    builds it from its source, which heals it)."""
    if not re.fullmatch(r"[0-9a-f]{20}", digest):
        return None
    so, sums = folder / f"{prefix}_{digest}.so", folder / f"{prefix}_{digest}.so.sha256"
    if not _intact(so, sums):
        return None
    try:
        return ctypes.CDLL(str(so)), so
    except OSError:
        return None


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


def _compile(cc: str, source: str, folder: Path, so: Path, sums: Path, flags: tuple[str, ...] = CFLAGS) -> None:
    with tempfile.TemporaryDirectory(dir=folder, prefix=".tmp_c_") as tmp:
        c = Path(tmp) / "kernel.c"
        c.write_text(source)
        out = Path(tmp) / "kernel.so"
        try:
            proc = subprocess.run([cc, *flags, "-o", str(out), str(c), "-lm"], capture_output=True, text=True,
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
