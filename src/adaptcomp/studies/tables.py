"""Tables as the command prints them and as files write them: one number format, one Markdown form.

Used by the command (``cli``), ``compare`` and the reproduction's report; it
imports nothing of theirs.
"""

from __future__ import annotations

import csv
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from .._io import replacing

__all__ = ["fmt", "print_table", "markdown", "write_csv", "metric_rows", "text_cell", "csv_frame", "csv_bytes"]


def fmt(v, *, nan: str = "-", inf: str = "inf") -> str:
    """A number as a table shows it: 4 significant digits; ``nan`` for NaN or None, ``inf`` for infinity."""
    if v is None:
        return nan
    if isinstance(v, float):
        if math.isnan(v):
            return nan
        if math.isinf(v):
            return inf if v > 0 else "-" + inf
        return f"{v:.4g}"
    return str(v)


def print_table(rows: list[dict], columns: list[str], *, file=None) -> None:
    """A plain fixed-width table (no extra dependency)."""
    file = file or sys.stdout
    cells = [[fmt(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    line = "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(columns, widths)))
    print(line, file=file)
    print("  ".join("-" * w for w in widths), file=file)
    for row in cells:
        print("  ".join(v.ljust(w) if i == 0 else v.rjust(w) for i, (v, w) in enumerate(zip(row, widths))), file=file)


def markdown(header: Sequence[str], rows: Sequence[Sequence]) -> list[str]:
    """A Markdown table, as lines; cells are written with ``str`` (format them first)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


FORMULA_START = ("=", "+", "-", "@", "\t", "\r")  # what makes a spreadsheet read a cell as a formula


def text_cell(value):
    """A cell of a CSV file: a text that a spreadsheet would run as a formula (``=HYPERLINK(...)``, ``-cos(t)``,
    ``@SUM(...)``) prefixed with ``'``, which the spreadsheet shows as text; numbers and other values as they are."""
    return "'" + value if isinstance(value, str) and value.startswith(FORMULA_START) else value


def csv_frame(table):
    """A pandas table with its text cells made safe for spreadsheets (:func:`text_cell`), for ``to_csv``."""
    out = table.copy()
    for col in out.columns:
        if out[col].dtype == object or str(out[col].dtype) in ("string", "str"):
            out[col] = out[col].map(text_cell)
    out.columns = [text_cell(str(c)) for c in out.columns]
    return out


def csv_bytes(table) -> bytes:
    """A pandas table as CSV bytes, its text cells safe for spreadsheets (:func:`text_cell`, mapped once per
    distinct text) and its floats in the shortest form that reads back to the same double: pyarrow's writer, ten
    times pandas' ``to_csv`` (a million-run sweep's table: seconds, not a minute)."""
    import io

    import pyarrow as pa
    import pyarrow.csv as pcsv

    out = table.copy()
    for col in out.columns:
        if out[col].dtype == object or str(out[col].dtype) in ("string", "str"):
            values = out[col].astype(object)
            safe = {v: text_cell(v) for v in values.unique()}
            out[col] = values.map(safe)
    out.columns = [text_cell(str(c)) for c in out.columns]
    buf = io.BytesIO()
    pcsv.write_csv(pa.Table.from_pandas(out, preserve_index=False), buf)
    return buf.getvalue()


def write_csv(path: Path, rows: list[dict], keys: list[str] | None = None) -> Path:
    """Rows of dicts as a CSV file; floats with 10 significant digits, texts safe for spreadsheets."""
    keys = keys or list(rows[0].keys())
    with replacing(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writerow({k: text_cell(k) for k in keys})
        for r in rows:
            w.writerow({k: (f"{r[k]:.10g}" if isinstance(r[k], float) else text_cell(r[k])) for k in keys})
    return path


def metric_rows(results, metric_opts: dict) -> list[dict]:
    """One row per run: its label, law, status and every metric."""
    return [{"label": res.label, "law": res.law, "status": res.status, **res.metrics(**metric_opts)}
            for res in results]  # fmt: skip
