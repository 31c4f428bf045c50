"""Monte-Carlo studies and parameter sweeps over a base scenario.

A sweep varies some numbers of a base scenario along *axes* -- a list of values
(a grid) or a distribution with a seed (Monte Carlo: uniform, normal, integers,
log-uniform) -- and runs every selected law at every point.  Grid axes are
crossed; the ``runs`` random samples are drawn once and crossed with the grid
(common random numbers: every grid point and every law sees the same samples).

Runs of one law share one compiled structure and go through the batched kernel
chunk by chunk (:mod:`adaptcomp.batch`), keeping only the metrics.  With an
output folder the chunks are written one by one with atomic renames, so a
killed sweep continues where it stopped when run again, and the final table
equals an uninterrupted run's.  With ``scheduler=`` the chunks go to a Dask
distributed cluster instead of the local pool.

The parts: :mod:`.axes` (what varies), :mod:`.plan` (the points and chunks),
:mod:`.fill` (parameter vectors and table rows of a chunk), :mod:`.store` (the
resumable folder), :mod:`.progress`, :mod:`.runners` (local and Dask) and
:mod:`.spec` (sweep files).  Axis paths are listed in :mod:`.axes`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..files.scenario import Scenario, load, packaged
from ..studies.tables import csv_bytes
from .axes import SweepError
from .fill import Template
from .plan import Plan, make_plan, payload_of
from .progress import Progress
from .runners import run_dask, run_local
from .spec import load_spec
from .store import Store, atomic_write, parquet_bytes

__all__ = ["sweep", "load_spec", "Progress", "SweepError", "Plan", "make_plan"]


def sweep(base: Scenario | str | Path, axes: Mapping[str, Any], *, laws: Sequence[str] | None = None,
          runs: int | None = None, seed: int = 0, metrics: Sequence[str] | None = None, n_jobs: int | None = None,
          chunk_size: int | None = None, out: str | Path | None = None, scheduler: str | None = None,
          progress: bool | None = None, trace_every: int = 0, sampling: str = "random",
          workers: int | None = None):  # fmt: skip
    """Run a sweep and return its table (a pandas DataFrame, one row per run).

    Parameters
    ----------
    base : Scenario, str or Path
        The scenario to vary: a Scenario, the path of a scenario file, or the name of a shipped one.
    axes : mapping of str to list or mapping
        Path -> a list of values (a grid) or a distribution table, e.g.
        ``{"plant.theta[0]": {"distribution": "uniform", "low": 0.15, "high": 0.45},
        "laws.proposed.gamma": [12, 120, 1200]}``; the paths are listed in :mod:`adaptcomp.sweep.axes`.
    laws : sequence of str, optional
        The labels of the base's laws to run (all by default).
    runs : int, optional
        The number of random samples (needed with a distribution axis).
    seed : int
        The seed of the distributions that give none of their own.
    metrics : sequence of str, optional
        Which metrics to keep (a useful set by default).
    n_jobs : int, optional
        Threads of the local pool (all cores by default).
    chunk_size : int, optional
        Runs per chunk (1024 by default).
    out : str or Path, optional
        A folder for a resumable store (sweep.json, chunks/, results.parquet and .csv).
    scheduler : str, optional
        The address of a Dask distributed scheduler; the chunks go there.
    progress : bool, optional
        True: a tqdm bar (``tqdm.auto``) wherever the sweep runs: a widget in a notebook (with ipywidgets),
        a text bar on stderr in a script, piped or not. False: nothing. None (the default): progress when
        ``out`` is given, as a bar on a terminal or in a notebook and as a plain log line every 5 s
        otherwise (``adaptcomp sweep`` into a log file).
    trace_every : int
        Keep [state, signals] every m-th step of every run (0: metrics only): in memory as
        ``table.attrs["trace"][law label] = {"run", "data", "columns"}``, in a store as one
        ``chunks/*.trace.npz`` per chunk (run, trace, columns).
    sampling : {"random", "lhs", "sobol"}
        How the distribution axes are sampled: independent random draws (each axis from its own
        stream), or together from a Latin hypercube or a scrambled Sobol sequence (``scipy.stats.qmc``),
        which fill the space more evenly for the same number of runs.
    workers : int, optional
        Start a Dask ``LocalCluster`` of this many worker processes (one thread each) for this sweep and send
        the chunks there; not with ``scheduler``.

    Returns
    -------
    pandas.DataFrame
        Columns: run, point, law (label), law_name, one column per axis, status
        ("ok", "diverged at t = ... (signal)", "rejected: reason") and the metrics.
    """
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 1024:
            raise InputError(f"workers must be an integer from 1 to 1024 (the processes of a local Dask cluster), "
                             f"got {str(workers)[:40]}", field="workers")  # fmt: skip
        if scheduler:
            raise InputError("workers starts a local Dask cluster and scheduler names a running one: give one of "
                             "them", field="workers")  # fmt: skip
    from ..kernel import cbackend, lanes

    cbackend.backend(), lanes.lanes()  # the environment's choices, checked before a store is made
    sc, text = _base(base)
    from ..parts.stiffness import check_before

    check_before(sc.plant, sc.reference, sc.realism, sc.simulation, sc.x0, sc.control)  # the base's, before any run
    plan = make_plan(sc, text, axes, laws=laws, runs=runs, seed=seed, metrics=metrics, chunk_size=chunk_size,
                     trace_every=trace_every, sampling=sampling)  # fmt: skip
    payload = payload_of(plan, axes)
    if n_jobs is not None:
        import numba

        if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or not 1 <= n_jobs <= numba.config.NUMBA_NUM_THREADS:
            most = numba.config.NUMBA_NUM_THREADS
            raise InputError(f"n_jobs must be an integer from 1 to {most}, got {str(n_jobs)[:40]}", field="n_jobs")
        numba.set_num_threads(n_jobs)
        from ..kernel.cbackend import set_threads

        set_threads(n_jobs)
    store = Store(Path(out), plan, payload) if out is not None else None
    have = store.done() if store else set()
    todo = [c for c in plan.chunks() if c not in have]
    frames: dict[tuple[int, int], Any] = {}
    traces: dict[tuple[int, int], Any] = {}
    if progress is not None and not isinstance(progress, bool):
        raise InputError(f"progress must be True, False or None, got {str(progress)[:40]}", field="progress")
    prog = Progress(plan.n_runs, sum(len(plan.chunk_rows(c, li)) for li, c in have),
                    enabled=progress if progress is not None else out is not None,
                    bar=True if progress else None)  # fmt: skip
    throttle = float(os.environ.get("ADAPTCOMP_SWEEP_THROTTLE", "0") or 0)  # a testing aid: seconds per chunk

    columns = {li: _trace_columns(plan, li) for li in range(len(plan.laws))} if trace_every else {}

    def keep(c, df, tr):
        if store:
            store.write(c[0], c[1], df, tr, columns.get(c[0]))
        else:
            frames[c], traces[c] = df, tr
        prog.update(len(df))
        if throttle:
            time.sleep(throttle)

    try:
        if workers and todo:
            from .runners import local_cluster

            with local_cluster(workers) as cluster:
                run_dask(cluster, payload, todo, keep)
        elif scheduler:
            run_dask(scheduler, payload, todo, keep)
        else:
            run_local(plan, todo, keep)
    finally:
        prog.close()
    import pandas as pd

    if store:
        table = store.read_all()
        atomic_write(store.out / "results.parquet", parquet_bytes(table))
        atomic_write(store.out / "results.csv", csv_bytes(table))
        if trace_every:
            table.attrs["trace_files"] = sorted(str(p) for p in store.chunks_dir.glob("*.trace.npz"))
    else:
        keys = plan.chunks()
        table = pd.concat([frames[c] for c in keys], ignore_index=True).sort_values("run", kind="stable")
        table = table.reset_index(drop=True)
        if trace_every:  # per law: the laws' states, and so the columns, differ
            trace = {}
            for li, spec in enumerate(plan.laws):
                mine = [c for c in keys if c[0] == li]
                trace[plan.scenario.laws[spec].label] = {
                    "run": np.concatenate([frames[c]["run"].to_numpy() for c in mine]),
                    "data": np.concatenate([traces[c] for c in mine]),
                    "columns": columns[li],
                }
            table.attrs["trace"] = trace
    return table


def _trace_columns(plan: Plan, law_pos: int) -> list[str]:
    tpl = Template(plan, law_pos)
    return tpl.loop.state_names + tpl.loop.output_names


def _base(base) -> tuple[Scenario, str]:
    if isinstance(base, Scenario):
        if Path(base.file).is_file():
            return base, Path(base.file).read_text()
        return base, base.to_toml()  # a Scenario built in memory: its TOML is what workers and stores keep
    path = Path(base)
    if not path.exists() and not str(base).endswith(".toml"):
        path = packaged(str(base))
    return load(path), path.read_text()
