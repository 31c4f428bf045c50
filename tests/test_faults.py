"""Faults: a damaged kernel cache heals, a full disk and a kill leave no truncated file, a shared cache is refused."""

from __future__ import annotations

import errno
import os
import signal
import stat
import subprocess
import sys
import time

import numpy as np
import pytest

from _helpers import case_scenario
from adaptcomp import Result
from adaptcomp.cli import main

BASE = case_scenario(
    "faults",
    """
[simulation]
t_end = 0.5
dt = 0.001
[[laws]]
law = "sg"
label = "proposed"
[[laws]]
law = "huang"
label = "Huang"
""",
)


NUMBA = {"ADAPTCOMP_BACKEND": "numba"}


def adaptcomp(*args, env=None, **kw):
    return subprocess.run([sys.executable, "-m", "adaptcomp", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, **kw)  # fmt: skip


@pytest.fixture
def scenario(tmp_path):
    path = tmp_path / "faults.toml"
    path.write_text(BASE)
    return path


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """A kernel cache holding the numba kernel of one law, compiled once for the tests that damage it
    (the C backend's cache heals as tests/test_cbackend.py shows)."""
    folder = tmp_path_factory.mktemp("warm")
    path = folder / "one.toml"
    path.write_text(BASE.split('[[laws]]\nlaw = "huang"')[0])
    cache = folder / "cache"
    proc = adaptcomp("run", str(path), "--out", str(folder / "a"), env={"ADAPTCOMP_CACHE_DIR": str(cache), **NUMBA})
    assert proc.returncode == 0, proc.stderr
    return path, cache, folder / "a"


def copy_of(cache, tmp_path):
    import shutil

    dest = tmp_path / "cache"
    shutil.copytree(cache, dest)
    return dest


def every_file_is_whole(out) -> list[str]:
    """Every result file in ``out`` loads; no temporary file is left. The names of the files."""
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if ".tmp-" in n], names
    for p in out.iterdir():
        if p.suffix in (".npz", ".csv") and p.name != "metrics.csv":
            res = Result.load(p)
            assert res.time[-1] == pytest.approx(0.5)
    return names


# -- the kernel cache ------------------------------------------------------------------------------


def test_a_damaged_cache_heals_with_one_warning_and_the_same_numbers(warm, tmp_path):
    scenario, cache, first_out = warm
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    cache = copy_of(cache, tmp_path)
    env = {"ADAPTCOMP_CACHE_DIR": str(cache), **NUMBA}
    index = sorted((cache / "__pycache__").glob("*.nbi"))
    data = sorted((cache / "__pycache__").glob("*.nbc"))
    assert index and data and list(cache.glob("kernel_*.sums.json"))
    index[0].write_bytes(index[0].read_bytes()[:20])  # truncated
    data[-1].write_bytes(b"garbage")  # overwritten
    kernel = sorted(cache.glob("kernel_*.py"))[0]
    kernel.write_bytes(b"\xff\xfe not utf-8")
    second = adaptcomp("run", str(scenario), "--out", str(tmp_path / "b"), env=env)
    assert second.returncode == 0, second.stderr
    warnings = [line for line in second.stderr.splitlines() if line.startswith("adaptcomp: ")]
    assert 1 <= len(warnings) <= 2 and "Traceback" not in second.stderr, second.stderr
    for name in ("proposed.npz",):
        a, b = Result.load(first_out / name), Result.load(tmp_path / "b" / name)
        assert np.array_equal(a.x, b.x) and np.array_equal(a.theta_hat, b.theta_hat)
    third = adaptcomp("run", str(scenario), "--out", str(tmp_path / "c"), env=env)
    assert third.returncode == 0 and "adaptcomp: " not in third.stderr  # healed for good


def test_a_planted_pickle_never_runs(warm, tmp_path):
    """A pickle that would run code, put in place of numba's index, is removed before numba reads it."""
    scenario, cache, _ = warm
    cache = copy_of(cache, tmp_path)
    env = {"ADAPTCOMP_CACHE_DIR": str(cache), **NUMBA}
    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    import pickle

    for index in (cache / "__pycache__").glob("*.nbi"):
        index.write_bytes(pickle.dumps(Payload()))
    proc = adaptcomp("run", str(scenario), "--out", str(tmp_path / "b"), env=env)
    assert proc.returncode == 0, proc.stderr
    assert not marker.exists()
    assert "damaged" in proc.stderr


def test_a_cache_that_others_can_write_is_refused(scenario, tmp_path, capsys, monkeypatch):
    cache = tmp_path / "shared"
    cache.mkdir()
    cache.chmod(0o777)
    monkeypatch.setenv("ADAPTCOMP_CACHE_DIR", str(cache))
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "ADAPTCOMP_CACHE_DIR" not in err or "pickles" in err
    assert "can be written by other users" in err and "chmod 700" in err
    assert not out.exists()


def test_an_existing_cache_folder_is_made_private_when_it_is_adaptcomp_s(tmp_path, monkeypatch):
    """A cache folder made 0755 (by an older adaptcomp, a umask, a copy) becomes 0700 as documented; a folder of
    the user's that holds other files keeps its mode (its kernels' own __pycache__ is made private)."""
    from adaptcomp.kernel.engine import cache_dir

    cache = tmp_path / "cache"
    (cache / "__pycache__").mkdir(parents=True)
    for folder in (cache, cache / "__pycache__"):
        folder.chmod(0o755)
    (cache / "kernel_0123456789abcdef0123.py").write_text("x = 1\n")
    (cache / "index_0123456789abcdef0123.txt").write_text("0" * 20)
    (cache / "__pycache__" / "kernel_0123456789abcdef0123.run-1.py311.nbi").write_bytes(b"1234")
    monkeypatch.setenv("ADAPTCOMP_CACHE_DIR", str(cache))
    assert cache_dir() == cache
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    assert stat.S_IMODE((cache / "__pycache__").stat().st_mode) == 0o700
    mine = tmp_path / "mine"
    mine.mkdir()
    mine.chmod(0o755)
    (mine / "notes.txt").write_text("the user's")
    monkeypatch.setenv("ADAPTCOMP_CACHE_DIR", str(mine))
    assert cache_dir() == mine
    assert stat.S_IMODE(mine.stat().st_mode) == 0o755
    assert stat.S_IMODE((mine / "__pycache__").stat().st_mode) == 0o700


def test_numba_cache_dir_does_not_move_the_kernels_out_of_the_private_cache(tmp_path):
    """With NUMBA_CACHE_DIR (and a locator list) set, numba's pickles of adaptcomp's kernels are still written in
    adaptcomp's folder, under its checksums; nothing of theirs goes where the environment says."""
    path = tmp_path / "one.toml"
    path.write_text(BASE.split('[[laws]]\nlaw = "huang"')[0].replace('law = "sg"', 'law = "gradient"'))
    cache, elsewhere = tmp_path / "cache", tmp_path / "numba"
    env = {"ADAPTCOMP_CACHE_DIR": str(cache), "NUMBA_CACHE_DIR": str(elsewhere),
           "NUMBA_CACHE_LOCATOR_CLASSES": "UserWideCacheLocator", **NUMBA}  # fmt: skip
    proc = adaptcomp("run", str(path), "--out", str(tmp_path / "a"), "--no-figures", env=env)
    assert proc.returncode == 0, proc.stderr
    assert not elsewhere.exists() or not [p for p in elsewhere.rglob("kernel_*")]
    assert list((cache / "__pycache__").glob("kernel_*.nbi")) and list(cache.glob("kernel_*.sums.json"))


def test_cache_info_and_clear(tmp_path, capsys, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("ADAPTCOMP_CACHE_DIR", str(cache))
    (tmp_path / "cache" / "__pycache__").mkdir(parents=True, mode=0o700)
    cache.chmod(0o700)
    (cache / "kernel_abc.py").write_text("x = 1\n")
    (cache / "__pycache__" / "kernel_abc.run-1.py311.nbi").write_bytes(b"1234")
    (cache / "kernel_def.so").write_bytes(b"\x7fELF")
    (cache / "kernel_def.so.sha256").write_text("0" * 64)
    (cache / "lanes_0123.so").write_bytes(b"\x7fELF")  # a batch's lane library
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert str(cache) in out and "2 kernels (1 numba, 1 C), 1 lane libraries for batches, 5 files" in out
    assert main(["cache", "clear"]) == 0
    assert "removed 2 kernels and 1 lane libraries (5 files" in capsys.readouterr().out
    assert not [p for p in cache.rglob("*") if p.is_file()]


# -- a full disk -------------------------------------------------------------------------------------


def test_a_full_disk_leaves_no_file_and_says_so(scenario, tmp_path, capsys, monkeypatch):
    """ENOSPC at the moment a file is flushed: the command fails (exit 1) and leaves nothing half-written."""
    import adaptcomp._io

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(adaptcomp._io.os, "fsync", full)
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "the disk is full" in err and "no partial file was left" in err and str(out) in err
    assert list(out.iterdir()) == []


@pytest.fixture
def small_disk(tmp_path):
    """A 96 kB tmpfs (needs root and mount; skipped elsewhere)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(mnt)],
                                           capture_output=True).returncode != 0:  # fmt: skip
        pytest.skip("mounting a small tmpfs needs root")
    yield mnt
    subprocess.run(["umount", str(mnt)], capture_output=True)


def test_a_really_full_disk_leaves_only_whole_files(scenario, small_disk, capsys):
    out = small_disk / "out"
    code = main(["run", str(scenario), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "the disk is full" in err and "Traceback" not in err
    every_file_is_whole(out)


# -- a kill ------------------------------------------------------------------------------------------


def test_a_kill_while_writing_leaves_no_half_written_result(scenario, tmp_path):
    """kill -9 as soon as the first file appears: every file there is whole, and a new run cleans up."""
    scenario.write_text(BASE.replace("t_end = 0.5", "t_end = 0.5\nrecord_every = 1"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "adaptcomp", "run", str(scenario), "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.exists() and any(True for _ in out.iterdir()):
            break
        time.sleep(0.001)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    for p in out.iterdir():
        if ".tmp-" in p.name:
            continue  # a temporary file of the killed process: hidden, never taken for a result
        if p.suffix in (".npz", ".csv") and p.name != "metrics.csv":
            assert Result.load(p).time[-1] == pytest.approx(0.5)
    again = adaptcomp("run", str(scenario), "--out", str(out))
    assert again.returncode == 0, again.stderr
    every_file_is_whole(out)
