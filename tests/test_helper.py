"""The helper process of `adaptcomp reproduce` (adaptcomp._helper): forked before its job is known."""

from __future__ import annotations

import subprocess
import sys
import threading

import pytest

from adaptcomp._helper import Helper, can_fork

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the helper forks on Linux only")


def _run(script: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)


@linux
def test_the_job_runs_in_the_child_after_its_preparation(tmp_path):
    """prepare runs in the child at the fork, the job when it is sent; the files it writes are there after wait."""
    out, who = tmp_path / "job.txt", tmp_path / "prepared.txt"
    proc = _run(
        "import os, pathlib\n"
        "from adaptcomp._helper import Helper\n"
        f"h = Helper('the file', prepare=lambda: pathlib.Path({str(who)!r}).write_text(str(os.getpid())))\n"
        f"h.submit(pathlib.Path.write_text, pathlib.Path({str(out)!r}), 'written')\n"
        "print(os.getpid())\n"
        "h.wait()\n"
    )
    assert proc.returncode == 0, proc.stderr
    assert who.read_text() != proc.stdout.strip() and out.read_text() == "written"


@linux
def test_a_helper_never_given_its_job_leaves_and_waiting_for_it_is_no_error():
    proc = _run(
        "from adaptcomp._helper import Helper\n"
        "h = Helper('the figures')\n"
        "h.wait()\n"
        "h.wait()\n"  # twice: no second child to wait for
        "print('done')\n"
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "done", proc.stderr


def test_without_a_safe_fork_the_job_runs_at_once_in_the_caller(tmp_path):
    """A process with other threads (this pytest worker, a notebook's kernel) does not fork."""
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not can_fork()
        h = Helper("the file", prepare=lambda: (_ for _ in ()).throw(AssertionError("prepared without a fork")))
        assert h.pid is None
        h.submit((tmp_path / "x.txt").write_text, "now")
        assert (tmp_path / "x.txt").read_text() == "now"
        h.wait()
    finally:
        stop.set()
        t.join()
