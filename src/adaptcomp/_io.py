"""Every file adaptcomp writes is written whole or not at all, and an output folder is probed first.

A file is written to a temporary file beside it, flushed to the disk and renamed over its
name (an atomic step), so a kill or a full disk never leaves a truncated file that looks
complete. A failure to write is an :class:`~adaptcomp.errors.OutputError` naming the file.
"""

from __future__ import annotations

import contextlib
import errno
import os
import threading
from pathlib import Path

from .errors import InputError, OutputError

__all__ = ["replacing", "write_bytes", "write_text", "write_set", "prepare_out"]


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ENOSPC:
        return "the disk is full (no space left on device)"
    if exc.errno == errno.EDQUOT:
        return "the disk quota is exceeded"
    return exc.strerror or str(exc)


@contextlib.contextmanager
def replacing(path: str | Path):
    """A temporary path (same folder, same suffix) that becomes ``path`` when the block succeeds.

    On any failure the temporary file is removed and ``path`` is left as it was; an OSError
    becomes an :class:`OutputError` naming ``path``.
    """
    path = Path(path)
    tmp = path.parent / f".{path.stem}.tmp-{os.getpid()}-{threading.get_ident()}{path.suffix}"
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(str(path), _reason(exc)) from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with replacing(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
    return Path(path)


def warn(message: str) -> None:
    """One warning line on stderr, as every part of adaptcomp writes it: ``adaptcomp: message``."""
    import sys

    print(f"adaptcomp: {message}", file=sys.stderr)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes(path, text.encode())


def write_set(out: str | Path, files: dict[str, str]) -> list[Path]:
    """Write a set of text files into the folder ``out``: all of them, or none.

    The files are written into a temporary folder beside ``out`` (same disk) and fsynced; only when
    every one is written does the folder become ``out`` by one rename (``out`` missing or empty), or
    its files are renamed into ``out`` one by one (``out`` holds other files; a rename needs no
    space).  On a failure the temporary folder is removed and ``out`` holds what it held before; the
    :class:`OutputError` names the file that could not be written.
    """
    import shutil

    made = not Path(out).exists()
    out = prepare_out(out)
    stage = out.parent / f".{out.name}.tmp-{os.getpid()}-{threading.get_ident()}"
    current = ""
    try:
        stage.mkdir()
        for name, text in files.items():
            current = name
            _write_synced(stage / name, text.encode())
        current = ""
        try:
            os.rename(stage, out)  # the whole set at once: onto the folder prepare_out made, or an empty one
        except OSError:
            for name in files:  # out holds other files: each file in by an atomic rename
                current = name
                os.replace(stage / name, out / name)
    except OSError as exc:
        if made:  # the folder made for the set goes with it
            with contextlib.suppress(OSError):
                out.rmdir()
        raise OutputError(str(out / current) if current else str(out), _reason(exc)) from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return [out / name for name in files]


def _write_synced(path: Path, data: bytes) -> None:
    """Write ``data`` to a new file ``path`` and flush it to the disk."""
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def prepare_out(path: str | Path, *, field: str = "--out") -> Path:
    """Make an output folder and check that files can be written in it, before any work is done.

    Raises
    ------
    InputError
        On ``field``, when the path is a file, lies under a file, or cannot be made or written.
    """
    path = Path(path)
    for parent in [path, *path.parents]:
        if parent.exists() and not parent.is_dir():
            where = "is a file" if parent == path else f"lies under {parent}, which is a file"
            raise InputError(f"{field} {path} {where}; give a folder", field=field)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"{field} {path} cannot be written: {_reason(exc)}", field=field) from None
    remove_stale(path)
    return path


def require(module: str, extra: str, what: str):
    """Import an optional dependency, or say which extra installs it (an InputError on ``what``)."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise InputError(f"{what} needs {module.split('.')[0]}, an optional dependency: "
                         f"pip install 'adaptcomp[{extra}]'", field=what) from None  # fmt: skip


def remove_stale(folder: Path) -> int:
    """Remove the temporary files that a killed process left in ``folder``; how many."""
    removed = 0
    for tmp in folder.glob(".*.tmp-*"):
        try:
            pid = int(tmp.name.split(".tmp-")[1].split("-")[0])
        except (IndexError, ValueError):
            continue
        if pid != os.getpid() and not _alive(pid):
            with contextlib.suppress(OSError):
                if tmp.is_dir():  # a set's folder (write_set) left by a killed process
                    import shutil

                    shutil.rmtree(tmp)
                else:
                    tmp.unlink()
                removed += 1
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True
