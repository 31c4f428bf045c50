"""Compiled kernels: generate, cache on disk, load, and run.

A kernel module's source depends only on the closed loop's structure, the
integration method and the code generation options; its SHA-256 names the file
``kernel_<hash>.py`` in the cache directory, and numba (``cache=True``) keeps the
machine code beside it in ``__pycache__``.  A new process running the same
structure imports that file and loads the machine code without compiling;
changing any number only changes the parameter vector.  In the process a structure's kernels are kept in
its entry of :mod:`adaptcomp._memo`, beside its loop; ``docs/design.md`` ("Caches") has the three layers of
caches on :func:`adaptcomp.simulate`'s path in a table.

The cache directory is ``$ADAPTCOMP_CACHE_DIR`` if set, else
``kernels`` in the platform's cache folder (platformdirs; ``~/.cache/adaptcomp/kernels``
on Linux).  The generated code computes common subexpressions
once (:class:`~adaptcomp.settings.CodegenOptions`, measured faster by
``benchmarks/bench_cse.py``); ``ADAPTCOMP_CSE=0`` turns that off.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.metadata
import importlib.util
import json
import os
import pickle
import re
import stat
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from .._io import warn as _warn
from .._io import write_text
from .._version import __version__
from ..errors import DerivationError, InputError, OutputError
from ..settings import CodegenOptions
from ..status import Status
from . import cbackend
from ._memo import STRUCTURES, Entry
from ._numba_cache import own_cache
from .integrators import method as get_method
from .loop import ClosedLoop


def cache_dir() -> Path:
    """The folder of the kernel cache: made private (mode 0700) if missing, refused if others can write it.

    numba keeps the machine code as pickles, and loading a pickle can run code: a folder that
    another user can write is refused (:class:`~adaptcomp.errors.InputError` on
    ``ADAPTCOMP_CACHE_DIR``, saying why), so nobody else can plant code in it.
    """
    env = os.environ.get("ADAPTCOMP_CACHE_DIR")
    if env:
        path = Path(env)
    else:
        import platformdirs  # the platform's cache folder: ~/.cache on Linux, ~/Library/Caches on macOS, ...

        path = Path(platformdirs.user_cache_dir("adaptcomp")) / "kernels"
    field = "ADAPTCOMP_CACHE_DIR"
    try:
        path.mkdir(parents=True, exist_ok=True, mode=0o700)
        (path / "__pycache__").mkdir(exist_ok=True, mode=0o700)
        for folder in (path, path / "__pycache__"):
            st = folder.stat()
            if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH) or (hasattr(os, "getuid") and st.st_uid != os.getuid()):
                raise InputError(
                    f"the kernel cache {folder} can be written by other users (mode {stat.filemode(st.st_mode)}, "
                    f"owner uid {st.st_uid}); its files are pickles that run code when loaded, so it is refused: "
                    f"run `chmod 700 {folder}` or set ADAPTCOMP_CACHE_DIR to a private folder",
                    field=field,
                )
            if stat.S_IMODE(st.st_mode) & 0o077 and _only_cache_files(folder):  # made before, or by mkdir's umask
                folder.chmod(0o700)  # adaptcomp's own folder: private, as documented (others may have read it)
    except OSError as exc:
        raise InputError(f"the kernel cache {path} cannot be made: {exc.strerror or exc}", field=field) from None
    return path


_CACHE_FILE = re.compile(r"(kernel|index|lanes|lindex)_[0-9a-f]+[.\w-]*|__pycache__|\.tmp_(kernel|c)_.*|\..*\.tmp-.*")


def _only_cache_files(folder: Path) -> bool:
    """Whether a folder holds nothing but the kernel cache's files (adaptcomp owns it: its mode is adaptcomp's)."""
    return all(_CACHE_FILE.fullmatch(name) for name in os.listdir(folder))


def _numba_files(folder: Path, digest: str) -> list[Path]:
    """numba's index and data files of one kernel module."""
    return sorted((folder / "__pycache__").glob(f"kernel_{digest}.*.nb[ic]"))


def _sums_path(folder: Path, digest: str) -> Path:
    return folder / f"kernel_{digest}.sums.json"


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _verify(folder: Path, digest: str) -> str | None:
    """Why numba's files of a kernel cannot be trusted (and are removed), or None.

    The checksums are written by :func:`seal` after each compile; files without them, changed
    since, or unreadable are removed before numba would unpickle them.
    """
    files = _numba_files(folder, digest)
    if not files:
        return None
    try:
        sums = json.loads(_sums_path(folder, digest).read_text())
        bad = next((p.name for p in files if sums.get(p.name) != _sha(p)), None)
    except FileNotFoundError:
        bad, sums = "no checksums", None
    except (OSError, ValueError, AttributeError):
        bad = "its checksums are unreadable"
    if bad is None:
        return None
    for p in [*files, _sums_path(folder, digest)]:
        with contextlib.suppress(OSError):
            p.unlink()
    return None if sums is None and bad == "no checksums" else bad


def seal(k: Kernel) -> None:
    """Record the checksums of numba's files of a kernel (after it compiled something new); a C kernel's
    checksum was recorded when it was compiled."""
    if k.backend != "numba":
        return
    folder = k.path.parent
    sums = {p.name: _sha(p) for p in _numba_files(folder, k.digest)}
    with contextlib.suppress(OSError, OutputError):  # without checksums the entry is rebuilt next time
        write_text(_sums_path(folder, k.digest), json.dumps(sums))


# what numba raises when a cache entry cannot be loaded
_LOAD_ERRORS = (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError, ImportError, OSError,
                IndexError, KeyError)  # fmt: skip


def guarded(k: Kernel, loop: ClosedLoop, first_calls) -> Kernel:
    """Make the first calls of a kernel; if numba cannot load its cached machine code, heal and retry once.

    On the first call of a kernel function numba loads its machine code from the cache; if
    that fails (a corrupt entry that the checksums did not catch), the entry is removed, the
    module is loaded again and compiles anew, with one warning line.  A C kernel was loaded whole
    (its library's checksum held), so its first calls are plain calls.
    """
    if k.backend != "numba":
        first_calls(k.module)
        return k
    try:
        first_calls(k.module)
        return k
    except _LOAD_ERRORS as exc:
        k = heal(k, loop, f"{type(exc).__name__}: {str(exc)[:100]}")
        first_calls(k.module)
        return k


def heal(k: Kernel, loop: ClosedLoop, why: str) -> Kernel:
    """Remove a kernel's cache entry, warn once, and load the kernel again (it compiles anew)."""
    _warn(f"the cached kernel {k.path.name} could not be loaded ({why}); removed it and compiling again")
    folder = k.path.parent
    for p in [*_numba_files(folder, k.digest), _sums_path(folder, k.digest), k.path]:
        with contextlib.suppress(OSError):
            p.unlink()
    kernels = entry(loop).kernels
    for key in [key for key, v in kernels.items() if v is k]:
        del kernels[key]
    return kernel(loop, k.method, k.options)


def default_options() -> CodegenOptions:
    """The code generation options of this process (CSE unless ``ADAPTCOMP_CSE=0``)."""
    return _options(os.environ.get("ADAPTCOMP_CSE", "1") != "0")


@functools.cache
def _options(cse: bool) -> CodegenOptions:
    return CodegenOptions(cse=cse)  # one object per choice: simulate asks on every call


@dataclass
class Kernel:
    """A loaded kernel module and what it took to get it."""

    module: ModuleType
    path: Path
    digest: str
    method: str
    options: CodegenOptions | None = None
    load_seconds: float = 0.0  # import + (first call) compile or cache load
    first_call_seconds: float | None = None
    batch_loaded: bool = False
    backend: str = "numba"  # or "c": module is then a :class:`~adaptcomp.cbackend.CKernel`


def entry(loop: ClosedLoop) -> Entry:
    """The in-process cache entry of a loop's structure (:mod:`adaptcomp._memo`): the loop assembled for it, the
    generated blocks and the loaded kernels.  A loop assembled outside the memo gets the entry of its structure
    (the same structure, the same kernels)."""
    e = STRUCTURES.get(loop.structure)
    if e is None:
        e = STRUCTURES[loop.structure] = Entry(loop)
    return e


def blocks_of(loop: ClosedLoop, method: str = "rk4", options: CodegenOptions | None = None) -> dict[str, str]:
    """The generated blocks of the kernel of ``loop`` integrated by ``method`` (generated once per loop).

    Both backends are made of them: the numba module (:func:`source_of`) and the C kernel
    (:mod:`adaptcomp.cbackend`).

    Raises
    ------
    DerivationError
        When the loop holds a function the code printer cannot print (an impulse DiracDelta
        from differentiating a jump, say): the message names it.
    """
    options = options or default_options()
    kept = entry(loop).blocks
    cached = kept.get((method, options))
    if cached is not None:
        return cached
    from sympy.printing.codeprinter import PrintMethodNotImplementedError

    from .codegen import kernel_blocks  # sympy's printers: imported when a kernel is generated, not loaded

    try:
        blocks = kernel_blocks(loop, get_method(method), options)
    except PrintMethodNotImplementedError as exc:
        what = re.search(r": (\w+)", str(exc))
        raise DerivationError(
            f"the closed loop of law {loop.law_name!r} holds {what.group(1) if what else 'a function'}, which "
            "cannot be compiled (an impulse from differentiating a jump or a kink?); make every formula "
            "differentiable as often as the loop needs",
            field="law",
        ) from None
    kept[(method, options)] = blocks
    return blocks


def check_printable(loop: ClosedLoop, method: str = "rk4", options: CodegenOptions | None = None) -> None:
    """Raise :class:`~adaptcomp.errors.DerivationError` (see :func:`blocks_of`) if the kernel of ``loop`` cannot
    be generated; a structure whose C kernel is in the cache's index was generated before, so it is not again."""

    options = options or default_options()
    if cbackend.backend() != "numba" and cbackend.compiler() is not None:
        with contextlib.suppress(OSError, InputError):
            if cbackend.index(loop.structure, method, options, cache_dir()).exists():
                return
    blocks_of(loop, method, options)


def _header(loop: ClosedLoop, method: str, options: CodegenOptions, tool: str, comment: str = "#") -> str:
    return (
        f"{comment} Generated by adaptcomp {__version__} ({tool}); do not edit.\n"
        f"{comment} law: {loop.law_name}; method: {method}; cse: {options.cse}; states: {', '.join(loop.state_names)}\n"
        f"{comment} outputs: {', '.join(loop.output_names)}\n"
        + (f"{comment} specialised to the metrics: {', '.join(options.metrics)}\n" if options.metrics else "")
    )


def source_of(loop: ClosedLoop, method: str = "rk4", options: CodegenOptions | None = None) -> str:
    """The source of the numba kernel module of ``loop`` integrated by ``method``."""
    from .codegen import fill, template

    options = options or default_options()
    body = fill(template(), blocks_of(loop, method, options))
    doc_end = body.index('"""', 3) + 3  # the template's own docstring is not the kernel's
    return _header(loop, method, options, f"numba {_numba_version()}") + body[doc_end:].lstrip("\n")


@functools.cache
def _numba_version() -> str:
    """numba's version, read from its metadata (importing numba costs 0.2 s that a check does not need)."""
    return importlib.metadata.version("numba")


def _kernel_unlocked(loop: ClosedLoop, method: str = "rk4", options: CodegenOptions | None = None) -> Kernel:
    """kernel, under BUILD_LOCK."""
    options = options or default_options()
    kernels = entry(loop).kernels
    key = (method, options, "numba")
    cached = kernels.get(key)
    if cached is not None:
        return cached
    src = source_of(loop, method, options)
    digest = hashlib.sha256(src.encode()).hexdigest()[:20]
    t0 = time.perf_counter()
    folder = cache_dir()
    path = folder / f"kernel_{digest}.py"
    try:
        same = path.read_bytes() == src.encode()
    except OSError:
        same = False
    if not same:
        if path.exists():
            _warn(f"the cached kernel {path.name} was changed or damaged; writing it again")
        for p in [*_numba_files(folder, digest), _sums_path(folder, digest)]:
            with contextlib.suppress(OSError):
                p.unlink()
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp_kernel_", suffix=".py")
        with os.fdopen(fd, "w") as fh:
            fh.write(src)
        os.replace(tmp, path)  # atomic: parallel processes never see half a file
    why = _verify(folder, digest)
    if why:
        _warn(f"the cached machine code of {path.name} was damaged ({why}); removed it, compiling again")
    name = f"adaptcomp_kernel_{digest}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    with own_cache():  # numba caches its machine code in folder/__pycache__, whatever NUMBA_CACHE_DIR says
        spec.loader.exec_module(module)
    k = kernels[key] = Kernel(module=module, path=path, digest=digest, method=method, options=options,
                              load_seconds=time.perf_counter() - t0)  # fmt: skip
    return k


_FELL_BACK: set[str] = set()


def _kernel_for_unlocked(loop: ClosedLoop, method: str = "rk4", options: CodegenOptions | None = None) -> Kernel:
    """kernel_for, under BUILD_LOCK."""

    choice = cbackend.backend()
    if choice == "numba" or (choice == "auto" and cbackend.compiler() is None):
        return kernel(loop, method, options)
    options = options or default_options()
    kernels = entry(loop).kernels
    key = (method, options, "c")
    cached = kernels.get(key)
    if cached is not None:
        return cached
    t0 = time.perf_counter()
    folder = cache_dir()
    index = cbackend.index(loop.structure, method, options, folder)
    try:
        ck = cbackend.loaded(index.read_text().strip(), folder)
    except OSError:
        ck = None
    try:
        if ck is None:
            src = cbackend.c_source(blocks_of(loop, method, options), _header(loop, method, options, "C", "//"))
            ck = cbackend.load(src, folder)
            with contextlib.suppress(OSError, OutputError):  # without it the next process generates the source
                write_text(index, ck.digest)
    except (cbackend.CompileError, cbackend.Untranslatable, OSError) as exc:
        if choice == "c":
            raise cbackend.CompileError(
                f"the C backend cannot build the kernel of law {loop.law_name!r}: {exc}"
            ) from None
        if loop.law_name not in _FELL_BACK:
            _FELL_BACK.add(loop.law_name)
            _warn(f"the C backend cannot build the kernel of law {loop.law_name!r} ({exc}); running it on numba")
        return kernel(loop, method, options)
    k = Kernel(module=ck, path=ck.path, digest=ck.digest, method=method, options=options,
               load_seconds=time.perf_counter() - t0, backend="c")  # fmt: skip
    kernels[key] = k
    return k


def _lanes_for_unlocked(loop: ClosedLoop, method: str = "rk4", options: CodegenOptions | None = None,
              n_lanes: int | None = None):  # fmt: skip
    """lanes_for, under BUILD_LOCK."""
    from . import lanes as _lanes

    chosen = _lanes.lanes()
    n_lanes = chosen and (n_lanes or chosen)
    choice = cbackend.backend()
    if not n_lanes or choice == "numba" or cbackend.compiler() is None:
        return None
    options = options or default_options()
    kernels = entry(loop).lanes
    key = (method, options, n_lanes)
    if key in kernels:
        return kernels[key]
    folder = cache_dir()
    index = _lanes.index(loop.structure, method, options, folder, n_lanes)
    try:
        lk = _lanes.loaded(index.read_text().strip(), folder, n_lanes)
    except OSError:
        lk = None
    try:
        if lk is None:
            from .clanes import lane_source

            skip = -1 if loop.has_V else loop.output_names.index("V")  # run_batch's
            src = lane_source(blocks_of(loop, method, options), n_lanes, _header(loop, method, options, "C", "//"),
                              skip=skip)  # fmt: skip
            lk = _lanes.load(src, folder, n_lanes)
            with contextlib.suppress(OSError, OutputError):
                write_text(index, lk.digest)
    except (cbackend.CompileError, cbackend.Untranslatable, OSError) as exc:
        if ("lanes", loop.law_name) not in _FELL_BACK:
            _FELL_BACK.add(("lanes", loop.law_name))
            _warn(f"the batches of law {loop.law_name!r} cannot run in lanes ({exc}); running them one run at a time")
        lk = None
    kernels[key] = lk
    return lk


# Building a kernel (sympy, the generator's ast.parse, numba, the compiler, the caches' files) is one thread at a
# time: CPython 3.11's ast.parse is not safe in two threads at once, nor is sympy's cache.  Running a loaded
# kernel is not under it (C releases the GIL; two chunks of a sweep run side by side).
BUILD_LOCK = threading.RLock()


def kernel(loop: ClosedLoop, method: str = "rk4", options: CodegenOptions | None = None) -> Kernel:
    """The compiled numba kernel of a closed loop and a method: this process's (its structure's entry), else
    loaded from the kernel cache on disk, else generated and compiled there."""
    with BUILD_LOCK:
        return _kernel_unlocked(loop, method, options)


def kernel_for(loop: ClosedLoop, method: str = "rk4", options: CodegenOptions | None = None) -> Kernel:
    """The kernel of a loop on the backend of this process: C where a compiler is, else numba.

    :func:`adaptcomp.simulate`, :func:`adaptcomp.batch.run_batch` and :class:`adaptcomp.Controller`
    run on it; :func:`kernel` is always numba's.

    ``ADAPTCOMP_BACKEND`` (:func:`adaptcomp.cbackend.backend`) chooses.  With ``auto``, a C
    kernel that cannot be built (which would be a bug of the translator) falls back to numba with one
    warning line; with ``c`` it raises :class:`~adaptcomp.cbackend.CompileError`.
    """
    with BUILD_LOCK:
        return _kernel_for_unlocked(loop, method, options)


def lanes_for(loop: ClosedLoop, method: str = "rk4", options: CodegenOptions | None = None,
              n_lanes: int | None = None):  # fmt: skip
    """The lane library of a loop (:mod:`adaptcomp.kernel.lanes`) for its batches, of ``n_lanes`` lanes (by default
    ``ADAPTCOMP_LANES``'s), or None: on the numba backend, with ``ADAPTCOMP_LANES = off``, or where the lanes
    cannot be built (one warning line; the batch then runs on the scalar kernel, with the same numbers)."""
    with BUILD_LOCK:
        return _lanes_for_unlocked(loop, method, options, n_lanes)


@dataclass
class RunOutput:
    """What one recorded run returns: how it ended, and the recorded arrays.

    ``index`` is the state (``status.is_state``) or signal the status is about, -1 if none;
    ``T``, ``Y`` (states) and ``O`` (signals) are cut to what was recorded; ``y0`` is y(0).
    """

    status: Status
    steps_done: int
    index: int
    T: np.ndarray
    Y: np.ndarray
    O: np.ndarray  # noqa: E741 - the outputs, as the kernel names them
    y0: np.ndarray


def recorded_samples(nsteps: int, record_every: int) -> int:
    """How many samples a run of nsteps records: x(t0), every m-th step and the last."""
    return nsteps // record_every + 1 + (1 if nsteps % record_every else 0)


SEGMENT = 1_000_000  # steps between two reports of progress, at most
# A long run goes to the kernel in calls of about this many plant steps (a sampled run's substeps count; a
# continuous loop's step, the law and the recording in it, counts as 8): some 0.1 s each, between which Python
# runs its signal handlers, so that Ctrl-C stops a run within a fraction of a second.
SEGMENT_WORK = 2_000_000
CONTINUOUS_WORK = 8


def segment_steps(nsteps: int, substeps: int = 1) -> int:
    """The steps of one kernel call of a run of nsteps steps of ``substeps`` plant steps each (a continuous
    loop: 0) -- all of them when the run is short."""
    per_step = substeps if substeps >= 1 else CONTINUOUS_WORK
    return max(1, min(nsteps, SEGMENT, SEGMENT_WORK // per_step))


def run_block(n: int, ny: int, no: int, nrec: int) -> tuple[np.ndarray, tuple[int, ...]]:
    """One float64 block for a run's arrays, and where each starts (in numbers): x0 (n), y0 (ny), T (nrec),
    Y (nrec, ny), O (nrec, no), then the run's four figures (int64) and the end.  A C call then takes one address
    for all of them (an array's address costs some 1.5 us in Python, a tenth of a one-step run's overhead)."""
    cuts = [0]
    for size in (n, ny, nrec, nrec * ny, nrec * no, 4):
        cuts.append(cuts[-1] + size)
    return np.empty(cuts[-1]), tuple(cuts)


def run_arrays(block: np.ndarray, cuts: tuple[int, ...], nrec: int) -> tuple[np.ndarray, ...]:
    """The views x0, y0, T, Y, O of a :func:`run_block`."""
    a, b, c, d, e, f = cuts[:6]
    Y, O = block[d:e].reshape(nrec, c - b), block[e:f].reshape(nrec, -1 if nrec else 0)  # noqa: E741
    return block[a:b], block[b:c], block[c:d], Y, O


def integrate(k: Kernel, loop: ClosedLoop, x0: np.ndarray, p: np.ndarray, *, t0: float, dt: float, nsteps: int,
              record_every: int, bound: float, progress=None, substeps: int = 0) -> RunOutput:  # fmt: skip
    """Run the kernel from x(t0) = x0 with parameters p for nsteps steps of dt.

    A run is a sequence of segments of :func:`segment_steps` steps (``substeps``: a sampled run's plant steps
    per sample, 0 for a continuous loop), with the same result as one call: between two, Python sees a Ctrl-C
    (KeyboardInterrupt) and ``progress``, if given, is called with the number of steps done.  A short run is one
    segment.  The first segment starts the run: in one call (the kernel's ``start_run``: refs, init and run) when
    it is the whole run of a continuous loop, else by ``refs`` and ``init`` (``init_sampled``) then ``run``
    (``run_sampled``); a kernel's first call is made through :func:`guarded` and its machine code sealed after it.
    Each later segment is one ``run`` call.
    """
    nrec = recorded_samples(nsteps, record_every)
    block, cuts = run_block(loop.n, loop.n_y, len(loop.outputs), nrec)
    x0b, y0, T, Y, O = run_arrays(block, cuts, nrec)  # noqa: E741
    x0b[:] = x0
    skip = -1 if loop.has_V else loop.output_names.index("V")
    sampled = loop.sampled is not None
    step = segment_steps(nsteps, substeps if sampled else 0)
    i1 = step
    one_call = i1 == nsteps and not sampled
    y = y0 if one_call else np.empty(loop.n_y)  # the state the run advances (start_run keeps its own)

    def first_segment(m):
        if one_call:  # refs, init and the run in one call (C: one ctypes call, one address for the block)
            return m.start_run(float(t0), float(dt), int(nsteps), int(record_every), float(bound), skip, p, block,
                               cuts)  # fmt: skip
        rb = np.empty(len(loop.ref_assignments))
        if sampled:  # the first measurement initialises the law (and the difference's memory)
            m.init_sampled(float(t0), float(dt), x0b, p, rb, np.empty(loop.n), y0)
        else:
            m.refs(float(t0), p, rb)
            m.init(t0, x0b, p, rb, y0)
        y[:] = y0
        return (m.run_sampled if sampled else m.run)(float(t0), float(dt), int(nsteps), 0, i1, int(record_every),
                                                     float(bound), skip, y, p, T, Y, O, 0)  # fmt: skip

    if k.first_call_seconds is None:  # its first call loads (or compiles) the machine code: guarded, then sealed
        tic, got = time.perf_counter(), []
        k = guarded(k, loop, lambda m: got.append(first_segment(m)))
        k.first_call_seconds = time.perf_counter() - tic
        seal(k)
        status, done, index, rec = got[-1]
    else:
        status, done, index, rec = first_segment(k.module)
    run = k.module.run_sampled if sampled else k.module.run
    if progress is not None:
        progress(int(done))
    while status == 0 and i1 < nsteps:
        i0, i1 = i1, min(nsteps, i1 + step)
        status, done, index, rec = run(float(t0), float(dt), int(nsteps), i0, i1, int(record_every), float(bound),
                                       skip, y, p, T, Y, O, rec)  # fmt: skip
        if progress is not None:
            progress(int(done))
    return RunOutput(Status(int(status)), int(done), int(index), T[:rec], Y[:rec], O[:rec], y0)
