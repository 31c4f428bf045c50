"""Where the chunks of a sweep run: one after the other here (each on every core), or on a Dask cluster."""

from __future__ import annotations

import math
import os

from ..errors import InputError
from .fill import Template, chunk_frame
from .plan import Plan, plan_from_payload

__all__ = ["run_local", "run_dask", "remote_chunk", "local_cluster"]


def run_local(plan: Plan, todo, keep) -> None:
    """Compute the chunks in order, the batched kernel of each on every core, two chunks in flight: while one
    chunk's kernel runs (its C releases the GIL), the other fills its parameters, builds its rows or runs its own
    kernel, and this thread keeps (writes) the chunk before; numba's kernels take turns (``fill.KERNEL_LOCK``)."""
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor

    templates: dict[int, Template] = {}
    for c in todo:
        if c[0] not in templates:
            templates[c[0]] = Template(plan, c[0])
    if len(todo) < 2:
        for c in todo:
            keep(c, *chunk_frame(plan, c[0], c[1], templates[c[0]]))
        return
    pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="adaptcomp-chunk")
    try:
        chunks = iter(todo)
        pending = deque()
        for c in chunks:
            pending.append((c, pool.submit(chunk_frame, plan, c[0], c[1], templates[c[0]])))
            if len(pending) == 2:
                break
        while pending:
            c, fut = pending.popleft()
            df, tr = fut.result()
            nxt = next(chunks, None)
            if nxt is not None:
                pending.append((nxt, pool.submit(chunk_frame, plan, nxt[0], nxt[1], templates[nxt[0]])))
            keep(c, df, tr)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


# remote side: rebuild the plan once per process, keyed by its digest
_REMOTE: dict[str, tuple[Plan, dict]] = {}


def remote_chunk(payload: dict, law_pos: int, chunk: int):
    """One chunk on a Dask worker (the plan is rebuilt from the payload once per process)."""
    crash = os.environ.get("ADAPTCOMP_TEST_KILL_WORKER")  # a testing aid: die once, mid-chunk
    if crash and (law_pos, chunk) == (0, 1) and not os.path.exists(crash):
        open(crash, "w").close()
        os._exit(1)
    key = payload["digest"]
    if key not in _REMOTE:
        _REMOTE[key] = (plan_from_payload(payload), {})
    plan, templates = _REMOTE[key]
    if law_pos not in templates:
        templates[law_pos] = Template(plan, law_pos)
    return chunk_frame(plan, law_pos, chunk, templates[law_pos])


def local_cluster(workers: int):
    """A Dask ``LocalCluster`` of ``workers`` processes, one thread each (its batches on one core: the cluster's
    processes are the parallelism), no dashboard; the caller closes it."""
    try:
        from distributed import LocalCluster
    except ImportError:
        raise InputError("--workers needs Dask: pip install 'adaptcomp[dask]'", field="workers") from None
    import logging

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                        silence_logs=logging.ERROR,
                        env={"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"})  # fmt: skip


def run_dask(address, payload: dict, todo, keep) -> None:
    """Send the chunks to a Dask scheduler (its address, or a LocalCluster) with 3 retries each, keeping each
    as it completes."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler needs Dask: pip install 'adaptcomp[dask]'", field="scheduler") from None
    text = os.environ.get("ADAPTCOMP_DASK_TIMEOUT", "20").strip()
    try:
        wait = float(text)
    except ValueError:
        wait = math.nan
    if not (math.isfinite(wait) and wait > 0):
        raise InputError(f"ADAPTCOMP_DASK_TIMEOUT = {text!r} must be a number of seconds > 0 (the wait for the "
                         "scheduler; default 20)", field="ADAPTCOMP_DASK_TIMEOUT")  # fmt: skip
    try:
        client = Client(address, timeout=f"{wait}s")
    except (OSError, TimeoutError) as exc:
        address = getattr(address, "scheduler_address", address)
        raise InputError(f"cannot reach the Dask scheduler at {address!r}: {exc}", field="scheduler") from None
    try:
        futures = {client.submit(remote_chunk, payload, li, c, key=f"adaptcomp-{payload['digest']}-{li}-{c}",
                                 retries=3, pure=False): (li, c) for li, c in todo}  # fmt: skip
        for fut in as_completed(futures):
            df, tr = fut.result()
            keep(futures[fut], df, tr)
    finally:
        client.close()
