"""Many runs of one structure in one compiled call: the metrics of each, nothing else.

``run_batch(loop, X0, params, ...)`` integrates the rows of X0 (initial states)
and ``params`` (parameter vectors, see :meth:`ClosedLoop.pack`) with the batched
kernel, in parallel over runs, and returns their metrics exactly as
:mod:`adaptcomp.metrics` declares them (computed over every step), plus a status
per run.  Memory is O(N) for N runs, whatever the length of a run, unless a
decimated trace is asked for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..settings import SimulationSettings
from ..status import Status
from . import lanes
from .cbackend import threads
from .engine import default_options, guarded, kernel_for, lanes_for, seal
from .loop import ClosedLoop
from .metrics import check_keep, finish, layout, resolve_options

__all__ = ["BatchOutput", "run_batch"]


@dataclass
class BatchOutput:
    """The metrics of N runs ((N,) arrays by name, NaN where a run failed), their status and the trace.

    ``status[j] = (code, steps_done, index)``: code a :class:`~adaptcomp.status.Status`, index
    the state or signal it is about.  ``trace`` is (N, samples, n_y + outputs) or None.
    """

    metrics: dict[str, np.ndarray]
    status: np.ndarray
    trace: np.ndarray | None


def _scalar(k, loop: ClosedLoop, name: str, args: tuple):
    """The scalar kernel's batch on these arrays (the first call loads or compiles its machine code: guarded,
    then sealed); the kernel, healed if it had to be."""
    if not k.batch_loaded:
        k = guarded(k, loop, lambda m: getattr(m, name)(*args))
        k.batch_loaded = True
        seal(k)
    else:
        getattr(k.module, name)(*args)
    return k


def run_batch(loop: ClosedLoop, X0: np.ndarray, params: np.ndarray, *, sim: SimulationSettings,
              options: dict | None = None, trace_every: int = 0, metrics=None) -> BatchOutput:  # fmt: skip
    """Integrate N runs of ``loop``: rows of X0 from sim.t0 to sim.t_end with the metric ``options``.

    ``metrics``: the names of the metrics wanted (:func:`adaptcomp.metrics.metric_names`); the kernel is then
    specialised to them: it accumulates only them and computes only the signals they read, the same
    numbers, bit for bit, as the full kernel's.  None: every metric.  A trace needs every signal, so
    with ``trace_every`` the full kernel runs and only the metrics asked are returned.
    """
    keep = None if metrics is None else check_keep(metrics, loop.n, loop.r)
    codegen = None
    if keep is not None and not trace_every:
        codegen = replace(default_options(), metrics=tuple(sorted(keep)))
    k = kernel_for(loop, sim.method, codegen)
    X0 = np.ascontiguousarray(X0, dtype=float)
    params = np.ascontiguousarray(params, dtype=float)
    N = X0.shape[0]
    opts = resolve_options(sim.t0, sim.t_end, **(options or {}))
    lay = layout(loop.n, loop.r, loop.has_V, keep if codegen else None)  # the kernel's raw slots
    skip = -1 if loop.has_V else loop.output_names.index("V")
    raw = np.zeros((N, max(lay.n_raw, 1)))
    status = np.zeros((N, 3), dtype=np.int64)
    nsteps = sim.nsteps
    nrec = (nsteps // trace_every + 1 + (1 if nsteps % trace_every else 0)) if trace_every > 0 else 0
    width = loop.n_y + len(loop.outputs)
    trace = np.zeros((N, nrec, width)) if trace_every > 0 else np.zeros((N, 0, 0))
    args = (float(sim.t0), float(sim.dt), int(nsteps), float(sim.bound), skip,
            np.array(list(opts.values()), dtype=float), X0, params, raw, status, trace, int(trace_every))  # fmt: skip
    name = "run_batch_sampled" if loop.sampled is not None else "run_batch"
    lk = lanes_for(loop, sim.method, codegen) if k.backend == "c" and N else None
    alone = np.arange(N)
    if lk is not None:  # L runs in lockstep: the same numbers
        sampled = loop.sampled is not None
        ts_col = loop.offsets()["ctl_ts"][0] if sampled else 0
        groups = params[:, ts_col : ts_col + 2] if sampled else None
        order, wide, narrow, alone = lanes.split(N, groups, lk.lanes, alone=threads())
        lk.run_chunks(order, wide, *args, sampled=sampled)
        if len(narrow):
            few = lanes_for(loop, sim.method, codegen, lanes.NARROW) if lk.lanes > lanes.NARROW else lk
            (few or lk).run_chunks(order, narrow, *args, sampled=sampled)
    if len(alone) == N:
        k = _scalar(k, loop, name, args)
    elif len(alone):  # the groups of a row per thread or fewer: one run per thread, one at a time
        part = list(args)
        for i in (6, 7, 8, 9, 10):  # X0, params, raw, status, trace: the rows alone
            part[i] = np.ascontiguousarray(args[i][alone]) if args[i].shape[0] else args[i]
        k = _scalar(k, loop, name, tuple(part))
        for i in (8, 9, 10):
            if args[i].shape[0]:
                args[i][alone] = part[i]
    values = finish(lay, raw, opts)
    ok = status[:, 0] == Status.OK
    values = {key: np.where(ok, v, math.nan) for key, v in values.items() if keep is None or key in keep}
    return BatchOutput(values, status, trace if trace_every else None)
