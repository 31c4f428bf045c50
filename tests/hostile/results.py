"""Crafted result files: (name, how a valid saved result is damaged). Result.load must name the problem."""

from __future__ import annotations

import io
import json
import pickle

import numpy as np


def _npz(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def npz_with(good: dict, **changes) -> bytes:
    arrays = {k: v for k, v in good.items()}
    for k, v in changes.items():
        if v is None:
            arrays.pop(k, None)
        else:
            arrays[k] = v
    return _npz(arrays)


def meta_with(good: dict, **changes) -> np.ndarray:
    meta = json.loads(str(good["meta"]))
    for k, v in changes.items():
        if v is None:
            meta.pop(k, None)
        else:
            meta[k] = v
    return np.array(json.dumps(meta))


# name -> (suffix, a function of (the good npz arrays, the good CSV text) -> the file's bytes, words of the message)
RESULTS = {
    "empty npz": (".npz", lambda g, c: b"", "not a valid adaptcomp result"),
    "garbage npz": (".npz", lambda g, c: b"PK\x03\x04garbage", "not a valid adaptcomp result"),
    "text as npz": (".npz", lambda g, c: c.encode(), "not a valid adaptcomp result"),
    "pickle as npz": (".npz", lambda g, c: pickle.dumps({"a": 1}), "not a valid adaptcomp result"),
    "no meta": (".npz", lambda g, c: npz_with(g, meta=None), "no 'meta'"),
    "meta not json": (".npz", lambda g, c: npz_with(g, meta=np.array("{oops")), "not JSON"),
    "meta a list": (".npz", lambda g, c: npz_with(g, meta=np.array("[1, 2]")), "not a JSON object"),
    "meta lacks theta": (".npz", lambda g, c: npz_with(g, meta=meta_with(g, theta=None)), "lacks 'theta'"),
    "meta wrong format": (".npz", lambda g, c: npz_with(g, meta=meta_with(g, format="other/9")), "format"),
    "meta n a text": (".npz", lambda g, c: npz_with(g, meta=meta_with(g, n="2")), "'n' is not int"),
    "theta nan": (".npz", lambda g, c: npz_with(g, meta=meta_with(g, theta=[float("nan"), 0.1, 0.3])), "theta"),
    "theta short": (".npz", lambda g, c: npz_with(g, meta=meta_with(g, theta=[0.3])), "theta"),
    "x missing": (".npz", lambda g, c: npz_with(g, x=None), "lacks the arrays x"),
    "x one-dimensional": (".npz", lambda g, c: npz_with(g, x=g["x"][:, 0]), "its x has shape"),
    "time of another length": (".npz", lambda g, c: npz_with(g, time=g["time"][:-3]), "has shape"),
    "time not increasing": (".npz", lambda g, c: npz_with(g, time=g["time"][::-1].copy()), "increasing"),
    "u nan in an ok run": (".npz", lambda g, c: npz_with(g, u=np.full_like(g["u"], np.nan)), "not finite"),
    "object array": (".npz", lambda g, c: npz_with(g, x=np.array([object()] * 3, dtype=object)), "pickled"),
    "text array": (".npz", lambda g, c: npz_with(g, u=np.array(["a"] * g["u"].size)), "not numbers"),
    "csv empty": (".csv", lambda g, c: b"", "metadata line"),
    "csv no metadata": (".csv", lambda g, c: c.split("\n", 1)[1].encode(), "metadata line"),
    "csv binary": (".csv", lambda g, c: b"# \xff\xfe\x00\x01", "not a valid adaptcomp result"),
    "csv metadata broken": (".csv", lambda g, c: ("# {broken\n" + c.split("\n", 1)[1]).encode(), "not JSON"),
    "csv lacks a column": (".csv", lambda g, c: c.replace(",theta_hat1,", ",theta_hatX,", 1).encode(), "lacks the col"),
    "csv text in a column": (".csv", lambda g, c: _csv_text_cell(c).encode(), "other than numbers"),
    "csv truncated header only": (".csv", lambda g, c: "\n".join(c.split("\n")[:2]).encode(), "no rows"),
}


def _csv_text_cell(c: str) -> str:
    lines = c.split("\n")
    cells = lines[3].split(",")
    cells[-1] = "oops"
    lines[3] = ",".join(cells)
    return "\n".join(lines)
