"""The output folder of a sweep: a resumable store of chunks, written atomically."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from .._io import remove_stale, require, write_bytes
from .._version import __version__
from ..errors import InputError
from .plan import Plan

__all__ = ["Store", "atomic_write", "parquet_bytes"]


def atomic_write(path: Path, data: bytes) -> None:
    """Write a file so that a reader (or a kill) never sees half of it: temporary file, fsync, rename."""
    write_bytes(path, data)


def parquet_bytes(df) -> bytes:
    """A DataFrame as Parquet bytes."""
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return buf.getvalue()


class Store:
    """An output folder: sweep.json, chunks/*.parquet written atomically, then results.*.

    A chunk counts as done when its file exists and holds the rows it should; which
    chunks are done is read from the files themselves, in any order (Dask finishes
    them out of order).
    """

    def __init__(self, out: Path, plan: Plan, payload: dict):
        require("pyarrow.parquet", "arrow", "out")  # the store's chunks are Parquet files
        self.out = Path(out)
        self.chunks_dir = self.out / "chunks"
        self.plan = plan
        manifest = self.out / "sweep.json"
        if manifest.exists():
            try:
                old = json.loads(manifest.read_text())
            except (OSError, ValueError):
                old = {}
            if old.get("digest") != plan.digest():
                raise InputError(f"{self.out} holds another sweep (its base, axes or settings differ); choose another "
                                 "output folder, or delete this one to start again", field="out")  # fmt: skip
        self.chunks_dir.mkdir(parents=True, exist_ok=True)
        remove_stale(self.chunks_dir)  # the temporary files of a killed run
        if not manifest.exists():
            info = {**payload, "adaptcomp": __version__, "n_points": plan.n_points, "n_runs": plan.n_runs}
            atomic_write(manifest, json.dumps(info, indent=1).encode())

    def path(self, law_pos: int, chunk: int) -> Path:
        """The file of a chunk."""
        return self.chunks_dir / f"L{law_pos:03d}_C{chunk:06d}.parquet"

    def done(self) -> set[tuple[int, int]]:
        """The chunks already written whole (a partial or unreadable file is deleted, to be redone)."""
        import pyarrow.parquet as pq

        have = set()
        for li, c in self.plan.chunks():
            p = self.path(li, c)
            if p.exists():
                want = len(self.plan.chunk_rows(c, li))
                try:
                    if pq.ParquetFile(p).metadata.num_rows == want:
                        have.add((li, c))
                        continue
                except Exception:  # an unreadable file is redone
                    pass
                p.unlink(missing_ok=True)
        return have

    def write(self, law_pos: int, chunk: int, df, trace, columns: list[str] | None = None) -> None:
        """Write one chunk's rows (and its trace: the runs, the samples and their column names)."""
        if trace is not None:
            tb = io.BytesIO()
            np.savez(tb, run=df["run"].to_numpy(), trace=trace, columns=np.array(columns or [], dtype=str))
            atomic_write(self.path(law_pos, chunk).with_suffix(".trace.npz"), tb.getvalue())
        atomic_write(self.path(law_pos, chunk), parquet_bytes(df))

    def read_all(self):
        """Every chunk's rows, in the order of the runs."""
        import pandas as pd

        frames = [pd.read_parquet(self.path(li, c)) for li, c in self.plan.chunks()]
        return pd.concat(frames, ignore_index=True).sort_values("run", kind="stable").reset_index(drop=True)
