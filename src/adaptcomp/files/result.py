"""The result of one simulated run: named arrays, a table, files, metrics."""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import replacing, require, write_text
from ..errors import InputError
from ..kernel import metrics as _metrics
from .result_files import _ARRAYS, _check_consistent, _jsonable, _path, _read_csv, _read_npz, _read_parquet, _write_csv

if TYPE_CHECKING:
    from ..kernel.engine import RunOutput
    from ..kernel.loop import ClosedLoop


def _layout(loop: ClosedLoop) -> tuple:
    """Where a run's signals are in its recorded arrays, made once per loop (a result is made after every run):
    the output columns by name, the extra outputs (after V) and the extra states (a reference model's, the
    friction's, the controller's memory) as (name, column), the plant's and the law's slices of y, the law's
    state names."""
    got = loop.__dict__.get("_result_layout")
    if got is None:
        col = {nm: i for i, nm in enumerate(loop.output_names)}
        outputs = tuple((name, i) for i, name in enumerate(loop.output_names) if i > col["V"])
        states = tuple((loop.state_names[j], j) for j in loop.indices("reference", "friction", "memory"))
        law = loop.part("law")
        got = loop.__dict__["_result_layout"] = (col, outputs, states, loop.part("plant"), law,
                                                 tuple(loop.state_names[law]))  # fmt: skip
    return got


def _u_max(meta: dict, bad) -> float | None:
    """The saturation level a result file records (None: none, or a file written before it was recorded)."""
    v = meta.get("u_max")
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
        raise bad(f"its u_max is not a number > 0: {str(v)[:40]}")
    return float(v)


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
    u_max : float or None
        The actuator's saturation level (None: u has no limit), which ``saturated_fraction_*``
        measure u against.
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
    u_max: float | None = None

    @classmethod
    def from_run(cls, loop: ClosedLoop, law, plant, run: RunOutput, *, label: str, u_max: float | None = None,
                 **info) -> Result:  # fmt: skip
        """The Result of a kernel run: the recorded outputs sliced into named signals."""
        n, r = loop.n, loop.r
        col, outputs, states, x_cols, z_cols, z_names = _layout(loop)
        O, Y = run.O, run.Y  # noqa: E741

        def block(first: str, size: int) -> np.ndarray:
            return O[:, col[first] : col[first] + size]

        extra = {name: O[:, i] for name, i in outputs}
        extra.update({name: Y[:, j] for name, j in states})
        return cls(extra=extra, time=run.T, x=Y[:, x_cols], z=Y[:, z_cols], xd=block("xd1", n), e=block("e1", n),
                   s=O[:, col["s"]], phi=block("phi1", r), theta_hat=block("theta_hat1", r), u=O[:, col["u"]],
                   V=O[:, col["V"]] if loop.has_V else None, theta=plant.theta.copy(), law=law.name, label=label,
                   z_names=list(z_names), info=info, theta_names=plant.parameter_names, u_max=u_max)  # fmt: skip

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
            NaN without a V) and ``V_max_increase_rel`` (the same over V(0));
            ``saturated_fraction_*`` (the fraction of the samples at which |u| = u_max; 0
            without a u_max), ``rms_du_*`` and ``chatter_rate_*`` (the RMS of u's steps and its
            reversals per second; NaN when ``record_every`` > 1, whose samples are not the
            run's steps), each over the window and the tail; and the options used (with
            the verdicts' thresholds ``saturated_warn``, ``chatter_warn``, ``chatter_du``).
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
            "u_max": self.u_max,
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
            u_max=_u_max(meta, bad),
            **arrays,
        )

    def to_timeresponse(self):
        """The run as ``control.TimeResponseData`` (python-control; see :mod:`adaptcomp.interop`).

        Returns
        -------
        control.TimeResponseData
            Outputs x, e, theta_hat (and V); input u; states x and z.
        """
        from ..deploy.timeresponse import to_timeresponse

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
