"""A helper process, forked before the work it will do is known: what ``adaptcomp reproduce`` draws its
figures with.

``Helper(prepare)`` forks at once where that is safe (Linux, a process with no other thread, so not a
notebook's kernel, and no numba, whose thread pool does not survive a fork); the child runs ``prepare()``
(importing matplotlib, say) while the caller goes on, then waits for one job. ``submit(fn, *args)`` sends
it (``fn`` a module-level function, the arguments picklable); ``wait()`` waits for the child and raises
what it raised as an :class:`~adaptcomp.errors.OutputError`. Where a fork is not safe, nothing is forked
and ``submit`` runs the job at once, in the caller.
"""

from __future__ import annotations

import os
import pickle
import sys

from .errors import OutputError

__all__ = ["Helper", "can_fork"]


def can_fork() -> bool:
    """A fork is safe here: Linux, no other thread, no numba."""
    import threading

    return sys.platform.startswith("linux") and threading.active_count() == 1 and "numba" not in sys.modules


class Helper:
    """A forked child that prepares now and does one job later; see the module's docstring."""

    def __init__(self, what: str, prepare=None):
        self.what = what
        self.pid: int | None = None
        if not can_fork():
            return
        sys.stdout.flush()
        sys.stderr.flush()
        jobs_r, jobs_w = os.pipe()
        err_r, err_w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: prepare, take the job, report an error through the pipe, leave without cleanup
            os.close(jobs_w)
            os.close(err_r)
            code = 0
            try:
                if prepare is not None:
                    prepare()
                with os.fdopen(jobs_r, "rb") as fh:
                    data = fh.read()
                if data:  # nothing: the caller gave up before it had a job
                    fn, args = pickle.loads(data)
                    fn(*args)
            except BaseException as exc:  # noqa: BLE001 - every failure is the caller's to raise
                os.write(err_w, f"{type(exc).__name__}: {exc}".encode()[:4000])
                code = 1
            os._exit(code)
        os.close(jobs_r)
        os.close(err_w)
        self.pid, self._jobs, self._err = pid, jobs_w, err_r

    def submit(self, fn, *args) -> None:
        """``fn(*args)`` in the child (or here and now, without one)."""
        if self.pid is None:
            fn(*args)
            return
        data = pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL)
        fd, self._jobs = self._jobs, None
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)

    def wait(self) -> None:
        """Wait for the child; its failure raised as an OutputError about ``what``."""
        if self.pid is None:
            return
        pid, self.pid = self.pid, None
        if self._jobs is not None:  # a job never submitted: the child reads nothing and leaves
            os.close(self._jobs)
            self._jobs = None
        with os.fdopen(self._err, "rb") as fh:
            why = fh.read().decode(errors="replace")
        _, status = os.waitpid(pid, 0)
        if status != 0:
            raise OutputError(self.what, why or f"the process that wrote them ended with status {status}")
