"""The result of one simulated run: named arrays, a table, files, metrics."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError

_ARRAYS = ("time", "x", "z", "xd", "e", "s", "phi", "theta_hat", "u", "V")


@dataclass
class Result:
    """One run of a closed loop.

    Attributes
    ----------
    time : (N,) array
    x, xd, e : (N, n) arrays -- state, desired state, tracking error e = x - x^d
    z : (N, m) array -- the law's internal state
    s : (N,) array -- s = B^T P e
    phi, theta_hat : (N, r) arrays -- basis values, estimate
    u : (N,) array -- the applied control
    V : (N,) array or None -- the law's Lyapunov function (None if it has none)
    theta : (r,) array -- the true parameters
    law, label : str
    status : "ok" or "diverged"; message says where a diverged run stopped
    info : dict -- dt, method, parameters, timing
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

    def metrics(self, *, after: float | None = None, tol: float = 0.01, theta_tol: float = 0.01) -> dict:
        """Figures of merit.

        Parameters
        ----------
        after : float, optional
            Start of the "steady state" for ``max_abs_e{i}_after`` (default: the
            middle of the run).
        tol : float
            Tolerance on |e1| for ``settling_time_e1``.
        theta_tol : float
            Tolerance on |theta_tilde_i| for ``theta_conv_time{i}``.

        Returns
        -------
        dict
            ``iae_e{i}``, ``ise_e{i}`` (integrals of |e_i| and e_i^2),
            ``max_abs_e{i}_after``, ``settling_time_e1`` (time after which
            |e1| < tol for good; inf if never), ``theta_tilde_final{i}`` and
            ``theta_tilde_final_norm``, ``theta_conv_time{i}`` (time after which
            |theta_tilde_i| < theta_tol for good; inf if never) and their
            maximum ``theta_conv_time``, ``control_effort`` (integral of u^2),
            ``V_max_increase`` (max over t2 >= t1 of V(t2) - V(t1); NaN without
            a V) and ``V_max_increase_rel`` (the same over V(0)).
        """
        from . import metrics
        return metrics.compute(self, after=after, tol=tol, theta_tol=theta_tol)

    # -- tables and files -------------------------------------------------
    def columns(self) -> dict[str, np.ndarray]:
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
        return cols

    def to_pandas(self):
        """A DataFrame indexed by nothing, one column per signal (t first)."""
        import pandas as pd
        return pd.DataFrame(self.columns())

    def _meta(self) -> dict:
        info = {k: v for k, v in self.info.items() if _jsonable(v)}
        return {"format": "adaptcomp.Result/1", "law": self.law, "label": self.label, "status": self.status,
                "message": self.message, "theta": self.theta.tolist(), "z_names": self.z_names,
                "n": self.n, "r": self.r, "has_V": self.V is not None, "info": info}

    def save(self, path: str | Path) -> Path:
        """Write the run to ``.npz`` (all arrays and metadata) or ``.csv`` (a table whose
        first line is a ``#`` comment holding the metadata as JSON)."""
        path = Path(path)
        if path.suffix == ".npz":
            arrays = {k: getattr(self, k) for k in _ARRAYS if getattr(self, k) is not None}
            np.savez_compressed(path, meta=np.array(json.dumps(self._meta())), **arrays)
        elif path.suffix == ".csv":
            with open(path, "w", newline="") as fh:
                fh.write("# " + json.dumps(self._meta()) + "\n")
                self.to_pandas().to_csv(fh, index=False)      # shortest round-trip repr: exact
        else:
            raise InputError(f"cannot save a result as {path.suffix or 'a file without suffix'!r}; "
                             "use a .npz or .csv path")
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Result":
        """Read a run written by :meth:`save` (.npz or .csv)."""
        path = Path(path)
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as f:
                meta = json.loads(str(f["meta"]))
                arrays = {k: f[k] for k in _ARRAYS if k in f.files}
            arrays.setdefault("V", None)
        elif path.suffix == ".csv":
            import pandas as pd
            with open(path) as fh:
                first = fh.readline()
            if not first.startswith("# "):
                raise InputError(f"{path}: not an adaptcomp result CSV (its first line is not the '# {{...}}' "
                                 "metadata line)")
            meta = json.loads(first[2:])
            df = pd.read_csv(path, skiprows=1, float_precision="round_trip")
            n, r = meta["n"], meta["r"]
            grab = lambda name, k: np.column_stack([df[f"{name}{i + 1}"].to_numpy() for i in range(k)])
            arrays = {"time": df["t"].to_numpy(), "x": grab("x", n), "xd": grab("xd", n), "e": grab("e", n),
                      "s": df["s"].to_numpy(), "u": df["u"].to_numpy(), "phi": grab("phi", r),
                      "theta_hat": grab("theta_hat", r),
                      "z": (np.column_stack([df[f"z_{nm}"].to_numpy() for nm in meta["z_names"]])
                            if meta["z_names"] else np.empty((len(df), 0))),
                      "V": df["V"].to_numpy() if meta["has_V"] else None}
        else:
            raise InputError(f"cannot load a result from {path.suffix or 'a file without suffix'!r}; "
                             "use a .npz or .csv path")
        return cls(theta=np.array(meta["theta"], dtype=float), law=meta["law"], label=meta["label"],
                   status=meta["status"], message=meta["message"], z_names=list(meta["z_names"]),
                   info=meta.get("info", {}), **arrays)

    def __repr__(self) -> str:
        return (f"Result(law={self.law!r}, label={self.label!r}, status={self.status!r}, "
                f"steps={self.time.size}, t=[{self.time[0]:g}, {self.time[-1]:g}])")


def _jsonable(v) -> bool:
    try:
        json.dumps(v)
        return True
    except (TypeError, ValueError):
        return False
