"""Batches in lanes: L runs in lockstep through one loop's lane library (:mod:`adaptcomp.kernel.clanes`).

A batch on the C backend runs here: its rows are cut into chunks of L (of one sample period and substep count
where the loop is sampled: a sweep whose ``controller.ts`` varies groups its runs by it), and every thread takes
chunks from one counter until none is left.  The numbers are the scalar kernel's, bit for bit
(``tests/test_lanes.py``); the library is compiled with :data:`FLAGS`, the machine's own vector units
(``-march=native``) without contraction or fast-math.

``ADAPTCOMP_LANES`` chooses L: ``auto`` (the default: :func:`default_lanes`), 1, 2, 4, 8, 16 or 32, or ``off``
(the scalar batch).  ``benchmarks/bench_lanes.py`` measures L and the flags on a machine.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import platform
import re
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SetupError
from . import cbackend
from .cbackend import CompileError, _addr, _compile, _compiler_id, compiler, open_cached, threads

__all__ = ["DEFAULT_LANES", "FLAGS", "LaneKernel", "default_lanes", "lanes", "load", "split"]

DEFAULT_LANES = 16  # where the processor is not measured (default_lanes)
# -fno-trapping-math: GCC keeps a branch for a comparison that may raise an exception (the settling time's
# select), which stops the vectorizer; no result changes (the tests compare with ==)
FLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fno-math-errno", "-fno-trapping-math", "-fPIC", "-shared",
         "-std=c99")  # fmt: skip
PORTABLE = tuple(f for f in FLAGS if f != "-march=native")  # a compiler that does not know -march=native
ALLOWED = (1, 2, 4, 8, 16, 32)
NARROW = 8  # the lanes of a batch's small chunks (two AVX2 vectors): see split


def lanes() -> int:
    """``ADAPTCOMP_LANES`` checked: the lanes of a batch, 0 for the scalar batch."""
    value = os.environ.get("ADAPTCOMP_LANES", "auto").strip().lower() or "auto"
    if value == "auto":
        return default_lanes()
    if value in ("off", "0", "no", "false"):
        return 0
    if value.isdigit() and int(value) in ALLOWED:
        return int(value)
    raise SetupError(f"ADAPTCOMP_LANES = {value!r} is not a lane count; allowed: auto, off, "
                     f"{', '.join(map(str, ALLOWED))}", field="ADAPTCOMP_LANES")  # fmt: skip


def default_lanes() -> int:
    """L for this machine: 32 on an x86-64 processor with AVX2 (eight vectors of four doubles), else 16.

    Measured on the 2-core Xeon (AVX-512) with ``benchmarks/bench_lanes.py`` and a 50,000-run sweep on both
    cores: L = 8, 16, 32 took 0.110, 0.094, 0.085 ms a run with the compiler's 256-bit vectors, and 0.104 ms at
    L = 32 with 512-bit ones (-mprefer-vector-width=512: two busy cores run AVX-512 at a lower clock).  More lanes
    share more of what depends on t alone (the reference's sine and cosine, once per stage)."""
    return 32 if avx2() else DEFAULT_LANES


@functools.cache
def _cpuinfo() -> str:
    try:
        return Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""


@functools.cache
def machine() -> str:
    """What ``-march=native`` compiles for: the processor's model and its instruction-set flags (a cache shared
    by two machines keeps a library of each)."""
    text = _cpuinfo()
    model = re.search(r"^model name\s*:\s*(.*)$", text, re.M)
    flags = re.search(r"^(?:flags|Features)\s*:\s*(.*)$", text, re.M)
    parts = [model.group(1) if model else platform.processor(), flags.group(1) if flags else "", platform.machine()]
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]


_i, _d, _V = ctypes.c_int64, ctypes.c_double, ctypes.c_void_p


@dataclass
class LaneKernel:
    """A loaded lane library: ``run_batch`` on NumPy arrays, the scalar kernel's batch interface."""

    lib: ctypes.CDLL
    path: Path
    digest: str
    lanes: int
    compiled: bool = False

    def __post_init__(self):
        f = self.lib.ac_lanes_batch
        f.argtypes = [_d, _d, _i, _d, _i, _V, _V, _V, _V, _V, _V, _i, _V, _V, _i, _V, _i, _i, _i, _i, _i]
        f.restype = None

    def run_chunks(self, order: np.ndarray, chunks: np.ndarray, t0, dt, nsteps, bound, skip, opts, X0, params, RAW,
                   STATUS, TRACE, trace_every, sampled=False):  # fmt: skip
        """The scalar kernel's run_batch (run_batch_sampled if ``sampled``) of the rows ``order`` cut into
        ``chunks`` (start, count; at most L rows each, of one sample period each), over :func:`threads` threads."""
        if not len(chunks):
            return
        if STATUS.dtype != np.int64 or not STATUS.flags.c_contiguous:
            raise TypeError("STATUS must be C-contiguous int64")
        if int(chunks[:, 1].max()) > self.lanes:
            raise ValueError(f"a chunk of {int(chunks[:, 1].max())} rows for {self.lanes} lanes")
        order, chunks = np.ascontiguousarray(order, dtype=np.int64), np.ascontiguousarray(chunks, dtype=np.int64)
        counter = np.zeros(1, dtype=np.int64)
        ntrace = TRACE.shape[1] if TRACE.ndim == 3 else 0
        args = (t0, dt, nsteps, bound, skip, _addr(opts), _addr(X0), _addr(params), _addr(RAW), STATUS.ctypes.data,
                _addr(TRACE), trace_every, order.ctypes.data, chunks.ctypes.data, len(chunks), counter.ctypes.data,
                X0.shape[1], params.shape[1], RAW.shape[1], ntrace, int(sampled))  # fmt: skip
        n = max(1, min(threads(), len(chunks)))
        if n == 1:
            self.lib.ac_lanes_batch(*args)
            return
        pool = [threading.Thread(target=self.lib.ac_lanes_batch, args=args) for _ in range(n)]
        for th in pool:
            th.start()
        for th in pool:
            th.join()


def _balanced(start: int, n: int, threads: int, narrow: int) -> list[tuple[int, int]]:
    """n rows from ``start`` in chunks of at most ``narrow``, as many rows for each thread as can be (a thread's
    share cut into near-equal chunks): a batch of 20 runs on 2 threads is 4, 3, 3 and 4, 3, 3, not 4 x 5."""
    out, pos = [], start
    for t in range(threads):
        share = n // threads + (1 if t < n % threads else 0)
        pieces = -(-share // narrow)
        for q in range(pieces):
            size = share // pieces + (1 if q < share % pieces else 0)
            out.append((pos, size))
            pos += size
    return out


def split(N: int, groups: np.ndarray | None, wide: int, narrow: int = NARROW, alone: int = 0):
    """The rows of a batch in chunk order, its chunks (start, count) for the wide library and for the narrow, and
    the rows that run alone, on the scalar kernel.

    Rows of one group (one sample period and substep count) only share a chunk.  A group of ``alone`` rows or
    fewer (the threads) runs on the scalar kernel, a run per thread: lanes would put them on one thread.  A
    group of ``alone`` wide chunks or more fills wide chunks; what is left (fewer than three quarters of one),
    or a smaller group, fills chunks of ``narrow``, the same number of rows for each thread: a lane costs its
    vector work whether it holds a run or not, and a small batch spread in narrow chunks runs on every thread.
    Measured on 16 sampled LuGre runs on one thread: 0.058, 0.037, 0.037 s a run-second in chunks of 4, 8 and
    16 (a narrow chunk has the uniform work of a wide one, over fewer runs).
    """
    if groups is None:
        order = np.arange(N, dtype=np.int64)
        bounds = [(0, N)]
    else:
        _, inverse = np.unique(groups, axis=0, return_inverse=True)
        order = np.argsort(inverse.ravel(), kind="stable").astype(np.int64)
        counts = np.bincount(inverse.ravel())
        ends = np.cumsum(counts)
        bounds = list(zip((ends - counts).tolist(), ends.tolist()))
    big, small, single = [], [], []
    for a, e in bounds:
        n = e - a
        if n <= alone:
            single += order[a:e].tolist()
            continue
        full, rest = divmod(n, wide) if n >= max(1, alone) * wide else (0, n)
        if full and 4 * rest >= 3 * wide:  # three quarters of a wide chunk: one more
            full, rest = full + 1, 0
        big += [(a + k * wide, min(wide, n - k * wide)) for k in range(full)]
        small += _balanced(a + full * wide, rest, max(1, alone), narrow)
    as_array = lambda c: np.array(c, dtype=np.int64).reshape(-1, 2)  # noqa: E731
    return order, as_array(big), as_array(small), np.array(sorted(single), dtype=np.int64)


def flags() -> tuple[str, ...]:
    """The flags of a lane library on this machine (:data:`FLAGS`)."""
    return FLAGS


@functools.cache
def avx2() -> bool:
    """An x86-64 processor with AVX2 (``/proc/cpuinfo``)."""
    text = _cpuinfo()
    return platform.machine() in ("x86_64", "AMD64") and re.search(r"^flags\s*:.*\bavx2\b", text, re.M) is not None


def load(source: str, folder: Path, n_lanes: int) -> LaneKernel:
    """The lane library of a source: loaded from ``folder`` if its checksum holds, else compiled there (with
    :data:`FLAGS`, or :data:`PORTABLE` where the compiler refuses ``-march=native``)."""
    cc = compiler()
    if cc is None:
        raise CompileError("no C compiler (set CC, or install cc)")
    digest = hashlib.sha256((source + _compiler_id(cc) + " ".join(flags()) + machine()).encode()).hexdigest()[:20]
    k = loaded(digest, folder, n_lanes)
    if k is not None:
        return k
    so, sums = folder / f"lanes_{digest}.so", folder / f"lanes_{digest}.so.sha256"
    try:
        _compile(cc, source, folder, so, sums, flags())
    except CompileError:
        _compile(cc, source, folder, so, sums, PORTABLE)
    return LaneKernel(lib=ctypes.CDLL(str(so)), path=so, digest=digest, lanes=n_lanes, compiled=True)


def loaded(digest: str, folder: Path, n_lanes: int) -> LaneKernel | None:
    """The lane library of a digest if ``folder`` holds it intact, else None."""
    found = open_cached(digest, folder, "lanes")
    return None if found is None else LaneKernel(lib=found[0], path=found[1], digest=digest, lanes=n_lanes)


def index(structure: tuple, method: str, options, folder: Path, n_lanes: int) -> Path:
    """The file naming the lane library of a structure (cbackend.index's, for lanes on this machine)."""
    key = repr((structure, method, options, cbackend._code_hash(), _compiler_id(compiler() or ""), flags(),
                machine(), n_lanes))  # fmt: skip
    return folder / f"lindex_{hashlib.sha256(key.encode()).hexdigest()[:20]}.txt"
