"""The result of one simulated run: named arrays, a table, files, metrics."""

from __future__ import annotations

import dataclasses
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _validate
from .._io import replacing, require, write_text
from ..errors import InputError
from ..kernel import metrics as _metrics

if TYPE_CHECKING:
    from ..kernel.engine import RunOutput
    from ..kernel.loop import ClosedLoop


@dataclass
class Result:
    """One run of a closed loop: named arrays (``docs/math.md`` names), metrics, files.

    Parameters
    ----------
    time : (N,) array
        The sample times.
    x : (N, n) array
        The state.
    z : (N, m) array
        The law's internal state.
    xd, e : (N, n) arrays
        The desired state and the tracking error e = x - x^d.
    s : (N,) array
        s = B^T P e.
    phi, theta_hat : (N, r) arrays
        The basis values and the estimate.
    u : (N,) array
        The applied control.
    V : (N,) array or None
        The law's Lyapunov function (None if it has none).
    theta : (r,) array
        The true parameters.
    law, label : str
        The law's name and the run's label.
    status : str
        "ok" or "diverged".
    message : str
        Where a diverged run stopped.
    z_names : list of str
        The names of the law's states.
    info : dict
        The provenance: the scenario (as TOML, when run from one), the settings, x0, the
        versions, the kernel, dt, method and timing.
    theta_names : list of str
        The parameters' names (with units) for legends: the plant's ``names``, or theta1..
    extra : dict of str to (N,) array
        Further recorded signals of a realistic loop: the measurement ``y1..yn`` (sampled-data
        mode), the command before the actuator ``u_cmd``, a friction state ``friction_w``, a
        reference model's states and the controller's memory.
    """

    time: np.ndarray
    x: np.ndarray
    z: np.ndarray
    xd: np.ndarray
    e: np.ndarray
    s: np.ndarray
    phi: np.ndarray
    theta_hat: np.ndarray
    u: np.ndarray
    V: np.ndarray | None
    theta: np.ndarray
    law: str = ""
    label: str = ""
    status: str = "ok"
    message: str = ""
    z_names: list[str] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    theta_names: list[str] = field(default_factory=list)
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def from_run(cls, loop: ClosedLoop, law, plant, run: RunOutput, *, label: str, **info) -> Result:
        """The Result of a kernel run: the recorded outputs sliced into named signals."""
        n, r = loop.n, loop.r
        col = {nm: i for i, nm in enumerate(loop.output_names)}
        O = run.O  # noqa: E741

        def block(first: str, size: int) -> np.ndarray:
            return O[:, col[first] : col[first] + size]

        extra = {name: O[:, i] for i, name in enumerate(loop.output_names) if i > col["V"]}
        others = loop.indices("reference", "friction", "memory")
        extra.update({loop.state_names[j]: run.Y[:, j] for j in others})
        x, z = run.Y[:, loop.part("plant")], run.Y[:, loop.part("law")]
        return cls(extra=extra, time=run.T, x=x, z=z, xd=block("xd1", n), e=block("e1", n),
                   s=O[:, col["s"]], phi=block("phi1", r), theta_hat=block("theta_hat1", r), u=O[:, col["u"]],
                   V=O[:, col["V"]] if loop.has_V else None, theta=plant.theta.copy(), law=law.name, label=label,
                   z_names=loop.names_of("law"), info=info,
                   theta_names=plant.parameter_names)  # fmt: skip

    @property
    def theta_tilde(self) -> np.ndarray:
        """theta_hat - theta, (N, r)."""
        return self.theta_hat - self.theta[None, :]

    @property
    def n(self) -> int:
        return self.x.shape[1]

    @property
    def r(self) -> int:
        return self.theta.size

    def names_of_theta(self) -> list[str]:
        """The parameters' names for legends (theta1.. where none were given)."""
        return list(self.theta_names) or [f"theta{i + 1}" for i in range(self.r)]

    def metrics(self, *, partial: bool = False, **options) -> dict:
        """Figures of merit, as :data:`adaptcomp.metrics.METRICS` declares them.

        Parameters
        ----------
        partial : bool
            For a run that diverged: the metrics of the part that was recorded (by default
            every metric of such a run is NaN, so that no table shows numbers that look valid).
        **options
            The metric options of :data:`adaptcomp.metrics.OPTIONS`: ``after`` (the
            start of the "steady state" of ``max_abs_e{i}_after``; default: the middle of
            the run), ``tol`` (the tolerance on |e1| of ``settling_time_e1``, 0.01) and
            ``theta_tol`` (the tolerance on |theta_tilde_i| of ``theta_conv_time{i}``, 0.01) and
            ``theta_rtol`` (the relative tolerance of ``theta_conv_time_rel{i}``, 0.05).

        Returns
        -------
        dict
            ``iae_e{i}``, ``ise_e{i}`` (integrals of |e_i| and e_i^2),
            ``max_abs_e{i}_after``, ``settling_time_e1`` (time after which
            |e1| < tol for good; inf if never), ``theta_tilde_final{i}`` and
            ``theta_tilde_final_norm``, ``theta_conv_time{i}`` (time after which
            |theta_tilde_i| < theta_tol for good; inf if never) and their
            maximum ``theta_conv_time``, ``theta_conv_time_rel{i}`` and
            ``theta_conv_time_rel`` (the same for |theta_tilde_i| < theta_rtol |theta_i|),
            ``control_effort`` (integral of u^2),
            ``max_abs_u``, ``V_max_increase`` (max over t2 >= t1 of V(t2) - V(t1);
            NaN without a V) and ``V_max_increase_rel`` (the same over V(0)); and
            the options used.
        """
        return _metrics.compute(self, partial=partial, **options)

    def window(self, t0: float, t1: float) -> Result:
        """The samples with t0 <= t <= t1 (a 30 s run's first 10 s equal a 10 s run).

        Parameters
        ----------
        t0, t1 : float
            The first and last time to keep (inclusive, to 1e-12).

        Returns
        -------
        Result
            The same run, its arrays cut to the window.
        """
        w = (self.time >= t0 - 1e-12) & (self.time <= t1 + 1e-12)
        cut = {k: (None if getattr(self, k) is None else getattr(self, k)[w]) for k in _ARRAYS}
        return dataclasses.replace(self, **cut, extra={k: v[w] for k, v in self.extra.items()})

    # -- tables and files -------------------------------------------------
    def columns(self) -> dict[str, np.ndarray]:
        """Every signal as a named 1-d column.

        t, x1.., xd1.., e1.., s, u, phi1.., theta_hat1.., theta_tilde1.., z_NAME.. and V.
        """
        cols: dict[str, np.ndarray] = {"t": self.time}
        for name, arr in (("x", self.x), ("xd", self.xd), ("e", self.e)):
            for i in range(arr.shape[1]):
                cols[f"{name}{i + 1}"] = arr[:, i]
        cols["s"] = self.s
        cols["u"] = self.u
        for name, arr in (("phi", self.phi), ("theta_hat", self.theta_hat), ("theta_tilde", self.theta_tilde)):
            for i in range(arr.shape[1]):
                cols[f"{name}{i + 1}"] = arr[:, i]
        for i, nm in enumerate(self.z_names):
            cols[f"z_{nm}"] = self.z[:, i]
        cols["V"] = self.V if self.V is not None else np.full(self.time.size, np.nan)
        for name, arr in self.extra.items():
            cols.setdefault(name, arr)
        return cols

    def to_pandas(self):
        """A DataFrame indexed by nothing, one column per signal (t first)."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def _meta(self) -> dict:
        info = {k: v for k, v in self.info.items() if _jsonable(v)}
        return {
            "format": "adaptcomp.Result/1",
            "law": self.law,
            "label": self.label,
            "status": self.status,
            "message": self.message,
            "theta": self.theta.tolist(),
            "z_names": self.z_names,
            "theta_names": self.names_of_theta(),
            "n": self.n,
            "r": self.r,
            "has_V": self.V is not None,
            "extra_names": list(self.extra),
            "info": info,
        }

    def save(self, path: str | Path) -> Path:
        """Write the run to ``.npz`` (all arrays and the metadata), ``.csv`` or ``.parquet``.

        A CSV is a plain table (one header row; ``pd.read_csv`` and spreadsheets read it as it
        is) with the metadata beside it in ``NAME.json``; a Parquet file keeps the metadata in
        its schema. The metadata holds the provenance (``info``: the scenario, the versions, the
        kernel). Every file is written whole or not at all (a temporary file renamed over it).
        """
        path = _path(path)
        meta = json.dumps(self._meta())
        if path.suffix == ".npz":
            arrays = {k: getattr(self, k) for k in _ARRAYS if getattr(self, k) is not None}
            arrays.update({f"extra_{k}": v for k, v in self.extra.items()})
            with replacing(path) as tmp:
                np.savez_compressed(tmp, meta=np.array(meta), **arrays)
        elif path.suffix == ".csv":
            _write_csv(path, self.columns())
            write_text(path.with_suffix(".json"), meta + "\n")
        elif path.suffix == ".parquet":
            pa = require("pyarrow", "arrow", "path")
            pq = require("pyarrow.parquet", "arrow", "path")

            table = pa.Table.from_pandas(self.to_pandas(), preserve_index=False)
            table = table.replace_schema_metadata({**(table.schema.metadata or {}), b"adaptcomp": meta.encode()})
            with replacing(path) as tmp:
                pq.write_table(table, tmp)
        else:
            raise InputError(
                f"cannot save a result as {path.suffix or 'a file without suffix'!r}; use a .npz, .csv or .parquet "
                "path",
                field="path",
            )
        return path

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Read a run written by :meth:`save` (.npz or .csv), checking that it is whole and consistent.

        Raises
        ------
        InputError
            On ``path``, naming the file and what is wrong with it: not a result, a missing or
            malformed entry, arrays of inconsistent shapes, or numbers that are not finite.
            Pickled data is never loaded.
        """
        path = _path(path)
        if path.suffix not in (".npz", ".csv", ".parquet"):
            raise InputError(
                f"cannot load a result from {path.suffix or 'a file without suffix'!r}; use a .npz, .csv or .parquet "
                "path",
                field="path",
            )

        def bad(why: str) -> InputError:
            return InputError(f"{path}: not a valid adaptcomp result: {why}", field="path")

        if not path.is_file():
            raise bad("no such file" if not path.exists() else "it is not a file")
        try:
            if path.suffix == ".npz":
                meta, arrays = _read_npz(path, bad)
            elif path.suffix == ".parquet":
                meta, arrays = _read_parquet(path, bad)
            else:
                meta, arrays = _read_csv(path, bad)
        except InputError:
            raise
        except (OSError, ValueError, KeyError, EOFError, UnicodeDecodeError, zipfile.BadZipFile) as exc:
            raise bad(f"{type(exc).__name__}: {str(exc)[:200]}") from None
        extra = arrays.pop("extra", {})
        _check_consistent(meta, arrays, bad)
        if any(np.shape(v) != arrays["time"].shape for v in extra.values()):
            raise bad("its extra signals do not have one value per sample")
        return cls(
            extra=extra,
            theta=np.array(meta["theta"], dtype=float),
            law=meta["law"],
            label=meta["label"],
            status=meta["status"],
            message=meta["message"],
            z_names=list(meta["z_names"]),
            info=meta.get("info", {}),
            theta_names=[str(v) for v in meta.get("theta_names", [])][: len(meta["theta"])],
            **arrays,
        )

    def to_timeresponse(self):
        """The run as ``control.TimeResponseData`` (python-control; see :mod:`adaptcomp.interop`).

        Returns
        -------
        control.TimeResponseData
            Outputs x, e, theta_hat (and V); input u; states x and z.
        """
        from ..deploy.interop import to_timeresponse

        return to_timeresponse(self)

    def plot(self):
        """A figure of the run: x1 and x1d, the tracking errors, the estimates against theta, and V.

        Returns
        -------
        matplotlib.figure.Figure
            The figure (a notebook shows it; ``adaptcomp.plots.save(fig, stem)`` writes it).
        """
        from ..studies.plots import result_figure

        return result_figure(self)

    def __repr__(self) -> str:
        e1 = abs(float(self.e[-1, 0])) if self.e.size else float("nan")
        tt = float(np.linalg.norm(self.theta_tilde[-1])) if self.theta_hat.size else float("nan")
        return (
            f"Result({self.label!r}, law={self.law!r}, {self.status}, {self.time.size} samples over "
            f"t = [{self.time[0]:g}, {self.time[-1]:g}]: final |e1| = {e1:.3g}, |theta_tilde| = {tt:.3g})"
        )


_ARRAYS = tuple(
    f.name for f in dataclasses.fields(Result) if f.type in ("np.ndarray", "np.ndarray | None") and f.name != "theta"
)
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
