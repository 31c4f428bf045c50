"""The files of a Result: its npz, CSV and Parquet forms, their metadata, and the checks that a file read is one
(:meth:`adaptcomp.Result.save` and :meth:`adaptcomp.Result.load`)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate
from .._io import replacing, require
from ..errors import InputError

# the arrays of a Result (its fields but theta; tests/test_result.py holds them equal)
_ARRAYS = ("time", "x", "z", "xd", "e", "s", "phi", "theta_hat", "u", "V")
# the table columns of a signal of several components (see Result.columns)
_SPLIT = {"x": "x{i}", "xd": "xd{i}", "e": "e{i}", "phi": "phi{i}", "theta_hat": "theta_hat{i}"}


META = {"format": str, "law": str, "label": str, "status": str, "message": str, "theta": list, "z_names": list,
        "n": int, "r": int, "has_V": bool}  # fmt: skip
FORMAT = "adaptcomp.Result/1"


def _meta_of(text: str, bad) -> dict:
    try:
        meta = json.loads(text)
    except ValueError:
        raise bad("its metadata is not JSON") from None
    if not isinstance(meta, dict):
        raise bad("its metadata is not a JSON object")
    for key, kind in META.items():
        if key not in meta:
            raise bad(f"its metadata lacks {key!r}")
        if not isinstance(meta[key], kind) or (kind is int and isinstance(meta[key], bool)):
            raise bad(f"its metadata {key!r} is not {kind.__name__}: {_shown(meta[key])}")
    if meta["format"] != FORMAT:
        raise bad(f"its format is {_shown(meta['format'])}, not {FORMAT!r}")
    if not (1 <= meta["n"] <= 64 and 1 <= meta["r"] <= 1000):
        raise bad(f"its metadata n = {meta['n']}, r = {meta['r']} are out of range")
    if not all(isinstance(z, str) for z in meta["z_names"]):
        raise bad("its metadata 'z_names' are not texts")
    return meta


def meta_extra(text: str) -> list[str]:
    """The names of the extra signals a result's metadata lists (none in older files)."""
    try:
        names = json.loads(text).get("extra_names", [])
    except (ValueError, AttributeError):
        return []
    return [str(v) for v in names][:1000] if isinstance(names, list) else []


def _shown(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _read_npz(path: Path, bad) -> tuple[dict, dict]:
    with np.load(path, allow_pickle=False) as f:
        if "meta" not in f.files:
            raise bad("it has no 'meta' entry")
        try:
            text = str(f["meta"])
            arrays = {k: f[k] for k in _ARRAYS if k in f.files}
            names = meta_extra(text)
            arrays["extra"] = {k: f[f"extra_{k}"] for k in names if f"extra_{k}" in f.files}
        except ValueError as exc:  # an object array: numpy refuses to unpickle it
            raise bad(f"it holds pickled data, which is never loaded ({str(exc)[:80]})") from None
        meta = _meta_of(text, bad)
    missing = [k for k in _ARRAYS if k not in arrays and not (k == "V" and not meta["has_V"])]
    missing += [f"extra_{k}" for k in meta.get("extra_names", []) if k not in arrays["extra"]]
    if missing:
        raise bad(f"it lacks the arrays {', '.join(missing)}")
    arrays.setdefault("V", None)
    return meta, arrays


def _path(path) -> Path:
    """The path of a result file, refused unless it is a text or a path (a number, None, bytes)."""
    if not isinstance(path, (str, os.PathLike)) or isinstance(path, bytes):
        raise InputError(f"path must be the path of a result file (.npz, .csv or .parquet), got "
                         f"{_validate.show(path)}", field="path")  # fmt: skip
    return Path(path)


def _write_csv(path: Path, cols: dict[str, np.ndarray]) -> None:
    """A plain CSV (one header row), every double in its shortest round-trip form (exact).

    Arrow's writer does it 6x faster than pandas; without pyarrow, pandas writes the same table.
    """
    try:
        import pyarrow as pa
        import pyarrow.csv as pcsv
    except ImportError:
        import pandas as pd

        with replacing(path) as tmp, open(tmp, "w", newline="") as fh:
            pd.DataFrame(cols).to_csv(fh, index=False)
        return
    table = pa.Table.from_pydict(cols)
    with replacing(path) as tmp, open(tmp, "wb") as fh:
        fh.write((",".join(cols) + "\n").encode())  # a plain header: the names need no quotes
        pcsv.write_csv(table, fh, write_options=pcsv.WriteOptions(include_header=False, quoting_style="none"))


def _read_parquet(path: Path, bad) -> tuple[dict, dict]:
    pq = require("pyarrow.parquet", "arrow", "path")

    try:
        table = pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 - pyarrow's errors for a damaged file are many
        raise bad(f"it is not a Parquet file ({type(exc).__name__})") from None
    raw = (table.schema.metadata or {}).get(b"adaptcomp")
    if raw is None:
        raise bad("its schema holds no adaptcomp metadata")
    meta = _meta_of(raw.decode("utf-8", "replace"), bad)
    return meta, _from_table(table.to_pandas(), meta, bad)


def _read_csv(path: Path, bad) -> tuple[dict, dict]:
    """A plain CSV with its metadata in NAME.json beside it, or (older files) on a first '# {...}' line."""
    import pandas as pd

    sidecar = path.with_suffix(".json")
    with open(path, encoding="utf-8") as fh:
        first = fh.readline()
    if sidecar.is_file():
        meta, skip = _meta_of(sidecar.read_text(encoding="utf-8"), bad), 0
    elif first.startswith("# "):
        meta, skip = _meta_of(first[2:], bad), 1
    else:
        raise bad(f"its metadata is missing: neither {sidecar.name} beside it nor a first '# {{...}}' metadata line")
    try:
        df = pd.read_csv(path, skiprows=skip, float_precision="round_trip")
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise bad(f"its table cannot be read: {str(exc)[:120]}") from None
    return meta, _from_table(df, meta, bad)


def _from_table(df, meta: dict, bad) -> dict:
    need = ["t", *(c for name, pat in _SPLIT.items() for c in _names_of(pat, meta, name)), "s", "u"]
    need += [f"z_{nm}" for nm in meta["z_names"]] + (["V"] if meta["has_V"] else [])
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise bad(f"its table lacks the columns {', '.join(missing[:8])}")
    if len(df) == 0:
        raise bad("its table has no rows (a truncated file?)")
    for c in need:
        if df[c].dtype.kind not in "fi":
            raise bad(f"its column {c} holds something other than numbers")
    out = _from_columns(df, meta)
    names = [str(v) for v in meta.get("extra_names", [])] if isinstance(meta.get("extra_names"), list) else []
    out["extra"] = {k: df[k].to_numpy(dtype=float) for k in names if k in df.columns and df[k].dtype.kind in "fi"}
    return out


def _names_of(pattern: str, meta: dict, name: str) -> list[str]:
    size = meta["n"] if name in ("x", "xd", "e") else meta["r"]
    return [pattern.format(i=i + 1) for i in range(size)]


def _check_consistent(meta: dict, arrays: dict, bad) -> None:
    """The arrays have the shapes the metadata says, the same number of samples, and finite numbers."""
    n, r, m = meta["n"], meta["r"], len(meta["z_names"])
    theta = meta["theta"]
    if len(theta) != r or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in theta):
        raise bad(f"its theta is not {r} numbers: {_shown(theta)}")
    if not np.all(np.isfinite(np.array(theta, dtype=float))):
        raise bad(f"its theta is not finite: {_shown(theta)}")
    t = arrays["time"]
    if t.ndim != 1 or t.size == 0 or t.dtype.kind not in "fi":
        raise bad(f"its time is not a non-empty 1-d array of numbers (shape {t.shape})")
    N = t.size
    shapes = {"x": (N, n), "z": (N, m), "xd": (N, n), "e": (N, n), "s": (N,), "phi": (N, r), "theta_hat": (N, r),
              "u": (N,), "V": (N,)}  # fmt: skip
    for key, shape in shapes.items():
        a = arrays.get(key)
        if a is None:
            continue
        if a.dtype.kind not in "fi":
            raise bad(f"its {key} is not numbers (dtype {a.dtype})")
        if a.shape != shape:
            raise bad(f"its {key} has shape {a.shape}; {shape} is needed ({N} samples, n = {n}, r = {r})")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise bad("its time is not finite and increasing")
    if meta["status"] == "ok":
        for key in shapes:
            a = arrays.get(key)
            if a is not None and not np.all(np.isfinite(a)):
                raise bad(f"its {key} holds values that are not finite, though its status is 'ok'")


def _from_columns(df, meta: dict) -> dict[str, Any]:
    """The arrays of a Result from the table of :meth:`Result.to_pandas`."""
    size = {"x": meta["n"], "xd": meta["n"], "e": meta["n"], "phi": meta["r"], "theta_hat": meta["r"]}
    out: dict[str, Any] = {}
    for name in _ARRAYS:
        if name == "time":
            out[name] = df["t"].to_numpy()
        elif name in _SPLIT:
            out[name] = np.column_stack([df[_SPLIT[name].format(i=i + 1)].to_numpy() for i in range(size[name])])
        elif name == "z":
            cols = [df[f"z_{nm}"].to_numpy() for nm in meta["z_names"]]
            out[name] = np.column_stack(cols) if cols else np.empty((len(df), 0))
        elif name == "V":
            out[name] = df["V"].to_numpy() if meta["has_V"] else None
        else:
            out[name] = df[name].to_numpy()
    return out


def _jsonable(v) -> bool:
    try:
        json.dumps(v)
        return True
    except (TypeError, ValueError):
        return False
