"""Monte-Carlo studies and parameter sweeps over a base scenario.

A sweep varies some numbers of a base scenario along *axes* -- a list of values
(a grid) or a distribution with a seed (Monte Carlo: uniform, normal,
log-uniform) -- and runs every selected law at every point.  Grid axes are
crossed; the ``runs`` random samples are drawn once and crossed with the grid
(common random numbers: every grid point and every law sees the same samples).

Runs of one law share one compiled structure and go through the batched kernel
chunk by chunk (:mod:`adaptcomp.batch`), keeping only the metrics.  With an
output folder the chunks are written one by one with atomic renames, so a
killed sweep continues where it stopped when run again, and the final table
equals an uninterrupted run's.  With ``scheduler=`` the chunks go to a Dask
distributed cluster instead of the local pool.

Axis paths (the same dotted paths as scenario errors):
``plant.theta[i]``, ``plant.x0[i]``, ``plant.constants.NAME``,
``reference.constants.NAME``, ``control.gains[i]``, ``control.poles[i]``,
``laws.LABEL.SETTING`` or ``laws[j].SETTING`` (and ``...SETTING[i]`` for a
vector setting such as theta_hat0).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import re
import sys
import threading
import time
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .batch import metric_names, run_batch
from .control import LinearizingControl
from .errors import InputError
from .laws.base import Law
from .loop import assemble
from .scenario import LawSpec, Scenario, ScenarioError, load, loads, packaged
from .simulate import steps_of

DEFAULT_METRICS = ["iae_e1", "max_abs_e1_after", "settling_time_e1", "theta_tilde_final_norm", "theta_conv_time",
                   "control_effort", "V_max_increase"]
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "log-uniform": ("low", "high")}
_KERNEL_LOCK = threading.Lock()     # numba's default threading layer runs one parallel kernel at a time


class SweepError(InputError):
    """A sweep specification is malformed or holds a bad value."""


# -- axes ----------------------------------------------------------------------
@dataclass
class Axis:
    path: str
    kind: str                   # "x0" | "param" | "control" | "law"
    values: np.ndarray | None   # the grid, or None for a distribution
    dist: dict | None = None
    index: int | None = None    # vector element
    name: str = ""              # block / setting name
    law: int | None = None      # the law an axis of kind "law" belongs to

    @property
    def is_grid(self) -> bool:
        return self.values is not None


_PATHS = [
    (re.compile(r"^plant\.(theta|x0)\[(\d+)\]$"), "plant_vec"),
    (re.compile(r"^plant\.constants\.([A-Za-z]\w*)$"), "plant_const"),
    (re.compile(r"^reference\.constants\.([A-Za-z]\w*)$"), "ref_const"),
    (re.compile(r"^control\.(gains|poles)\[(\d+)\]$"), "control"),
    (re.compile(r"^laws(?:\[(\d+)\]|\.([^\[\]]+?))\.([A-Za-z]\w*)(?:\[(\d+)\])?$"), "law"),
]
ALLOWED = ("plant.theta[i], plant.x0[i], plant.constants.NAME, reference.constants.NAME, control.gains[i], "
           "control.poles[i], laws.LABEL.SETTING or laws[j].SETTING (SETTING[i] for a vector setting)")


def _where(file: str, key: str) -> str:
    return f"{file}: {key}: " if file else f"{key}: "


def parse_axis(path: str, spec: Any, sc: Scenario, *, file: str = "") -> Axis:
    """Check one axis against the base scenario; its values or its distribution."""
    key = f"axes.{path!r}" if file else f"axis {path!r}"
    for rx, kind in _PATHS:
        m = rx.match(path)
        if m:
            break
    else:
        raise SweepError(_where(file, key) + f"not a path that can vary; allowed: {ALLOWED}")
    ax = Axis(path=path, kind="", values=None)
    n, r = sc.plant.n, sc.plant.r
    if kind == "plant_vec":
        vec, i = m.group(1), int(m.group(2))
        size = r if vec == "theta" else n
        if i >= size:
            raise SweepError(_where(file, key) + f"index {i} is out of range: plant.{vec} has {size} values")
        ax.kind, ax.index, ax.name = ("param", i, "theta") if vec == "theta" else ("x0", i, "x0")
    elif kind == "plant_const":
        if m.group(1) not in sc.plant.constants:
            raise SweepError(_where(file, key) + f"the plant has no constant {m.group(1)!r} "
                             f"(its constants: {', '.join(sc.plant.constants) or 'none'})")
        ax.kind, ax.name, ax.index = "param", f"plant_c_{m.group(1)}", 0
    elif kind == "ref_const":
        if m.group(1) not in sc.reference.constants:
            raise SweepError(_where(file, key) + f"the reference has no constant {m.group(1)!r} "
                             f"(its constants: {', '.join(sc.reference.constants) or 'none'})")
        ax.kind, ax.name, ax.index = "param", f"ref_c_{m.group(1)}", 0
    elif kind == "control":
        what, i = m.group(1), int(m.group(2))
        given = "gains" if sc.raw.get("control", {}).get("gains") is not None else "poles"
        if what != given:
            raise SweepError(_where(file, key) + f"the base scenario gives control.{given}, so vary control.{given}[i]")
        if i >= n:
            raise SweepError(_where(file, key) + f"index {i} is out of range: the plant has order {n}")
        ax.kind, ax.name, ax.index = "control", what, i
    else:
        j, label, setting, idx = m.group(1), m.group(2), m.group(3), m.group(4)
        labels = [s.label for s in sc.laws]
        if j is not None:
            if int(j) >= len(labels):
                raise SweepError(_where(file, key) + f"laws[{j}] does not exist: the base has {len(labels)} laws")
            li = int(j)
        else:
            if label not in labels:
                raise SweepError(_where(file, key) + f"no law labelled {label!r}; the labels are: {', '.join(labels)}")
            li = labels.index(label)
        import inspect
        allowed = [k for k in inspect.signature(type(sc.laws[li].law).__init__).parameters if k != "self"]
        if setting not in allowed:
            raise SweepError(_where(file, key) + f"law {labels[li]!r} has no setting {setting!r}; its settings are: "
                             f"{', '.join(allowed)}")
        ax.kind, ax.name, ax.law = "law", setting, li
        ax.index = None if idx is None else int(idx)
    # values
    if isinstance(spec, list):
        if not spec:
            raise SweepError(_where(file, key) + "an empty list; give at least one value")
        bad = [v for v in spec if isinstance(v, bool) or not isinstance(v, (int, float))]
        if bad:
            raise SweepError(_where(file, key) + f"a grid must be a list of numbers, got {bad[0]!r}")
        ax.values = np.array(spec, dtype=float)
        if not np.all(np.isfinite(ax.values)):
            raise SweepError(_where(file, key) + "a grid must hold finite numbers")
    elif isinstance(spec, Mapping):
        d = dict(spec)
        name = d.pop("distribution", None)
        if name not in DISTRIBUTIONS:
            raise SweepError(_where(file, key) + f"distribution must be one of {', '.join(DISTRIBUTIONS)}, got {name!r}")
        need = DISTRIBUTIONS[name]
        seed = d.pop("seed", None)
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise SweepError(_where(file, key) + f"seed must be an integer >= 0, got {seed!r}")
        extra = set(d) - set(need)
        if extra:
            raise SweepError(_where(file, key) + f"unknown key {sorted(extra)[0]!r} of a {name} distribution; "
                             f"it takes {', '.join(need)} and seed")
        for k in need:
            if k not in d or isinstance(d[k], bool) or not isinstance(d[k], (int, float)) or not math.isfinite(d[k]):
                raise SweepError(_where(file, key) + f"a {name} distribution needs a number {k!r}")
        a, b = float(d[need[0]]), float(d[need[1]])
        if name == "normal" and not b > 0:
            raise SweepError(_where(file, key) + f"std must be > 0, got {b!r}")
        if name != "normal" and not b > a:
            raise SweepError(_where(file, key) + f"high must be > low, got low = {a!r}, high = {b!r}")
        if name == "log-uniform" and not a > 0:
            raise SweepError(_where(file, key) + f"a log-uniform distribution needs low > 0, got {a!r}")
        ax.dist = {"distribution": name, need[0]: a, need[1]: b, "seed": seed}
    else:
        raise SweepError(_where(file, key) + "must be a list of values (a grid) or a table "
                         "{distribution = 'uniform', low = ..., high = ...}")
    return ax


def sample(ax: Axis, runs: int, seed: int, position: int) -> np.ndarray:
    d = ax.dist
    rng = np.random.default_rng(d["seed"] if d["seed"] is not None else [seed, position])
    if d["distribution"] == "uniform":
        return rng.uniform(d["low"], d["high"], runs)
    if d["distribution"] == "normal":
        return rng.normal(d["mean"], d["std"], runs)
    return np.exp(rng.uniform(math.log(d["low"]), math.log(d["high"]), runs))


# -- the plan ------------------------------------------------------------------
@dataclass
class Plan:
    scenario: Scenario
    base_text: str
    axes: list[Axis]
    laws: list[int]                  # indices into scenario.laws
    runs: int
    seed: int
    metrics: list[str]
    chunk_size: int
    trace_every: int
    values: np.ndarray = field(default=None)   # (n_points, n_axes)

    @property
    def n_points(self) -> int:
        return self.values.shape[0]

    @property
    def n_runs(self) -> int:
        return self.n_points * len(self.laws)

    def chunks(self) -> list[tuple[int, int]]:
        """(law position, chunk number) for every chunk, law by law."""
        per = math.ceil(self.n_points / self.chunk_size)
        return [(li, c) for li in range(len(self.laws)) for c in range(per)]

    def digest(self) -> str:
        desc = {"version": __version__, "base": self.base_text, "axes": [(a.path, None if a.values is None else
                a.values.tolist(), a.dist) for a in self.axes], "laws": self.laws, "runs": self.runs,
                "seed": self.seed, "metrics": self.metrics, "chunk_size": self.chunk_size,
                "trace_every": self.trace_every}
        return hashlib.sha256(json.dumps(desc, sort_keys=True).encode()).hexdigest()[:16]


def make_plan(sc: Scenario, base_text: str, axes: Mapping[str, Any], *, laws: Sequence[str] | None = None,
              runs: int | None = None, seed: int = 0, metrics: Sequence[str] | None = None,
              chunk_size: int | None = None, trace_every: int = 0, file: str = "") -> Plan:
    if not isinstance(axes, Mapping) or not axes:
        raise SweepError(_where(file, "axes") + "give at least one axis to vary, e.g. {'plant.theta[0]': [0.1, 0.3]}")
    parsed = [parse_axis(p, s, sc, file=file) for p, s in axes.items()]
    labels = [s.label for s in sc.laws]
    if laws is None:
        law_idx = list(range(len(labels)))
    else:
        if isinstance(laws, str) or not all(isinstance(l, str) for l in laws) or not laws:
            raise SweepError(_where(file, "laws") + f"must be a non-empty list of law labels of the base: {labels}")
        missing = [l for l in laws if l not in labels]
        if missing:
            raise SweepError(_where(file, "laws") + f"no law labelled {missing[0]!r}; the labels are: {', '.join(labels)}")
        law_idx = [labels.index(l) for l in laws]
    random_axes = [a for a in parsed if not a.is_grid]
    if runs is None:
        runs = 1 if not random_axes else None
        if runs is None:
            raise SweepError(_where(file, "runs") + "missing: a distribution axis needs the number of random samples")
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise SweepError(_where(file, "runs") + f"must be an integer >= 1, got {runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(_where(file, "seed") + f"must be an integer >= 0, got {seed!r}")
    all_metrics = metric_names(sc.plant.n, sc.plant.r)
    metrics = list(metrics) if metrics is not None else [m for m in DEFAULT_METRICS if m in all_metrics]
    bad = [m for m in metrics if m not in all_metrics]
    if bad:
        raise SweepError(_where(file, "metrics") + f"unknown metric {bad[0]!r}; the metrics are: {', '.join(all_metrics)}")
    if chunk_size is None:
        chunk_size = 1024
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise SweepError(_where(file, "chunk_size") + f"must be an integer >= 1, got {chunk_size!r}")
    if isinstance(trace_every, bool) or not isinstance(trace_every, int) or trace_every < 0:
        raise SweepError(_where(file, "trace_every") + f"must be an integer >= 0 (0: no trace), got {trace_every!r}")
    grid = [a for a in parsed if a.is_grid]
    combos = list(itertools.product(*[a.values for a in grid])) if grid else [()]
    samples = {id(a): sample(a, runs, seed, pos) for pos, a in enumerate(parsed) if not a.is_grid}
    G, S = len(combos), (runs if random_axes else 1)
    if not random_axes and runs != 1:
        S = 1
    values = np.empty((G * S, len(parsed)))
    for k, a in enumerate(parsed):
        if a.is_grid:
            gi = grid.index(a)
            col = np.array([c[gi] for c in combos])
            values[:, k] = np.repeat(col, S)
        else:
            values[:, k] = np.tile(samples[id(a)], G)
    plan = Plan(scenario=sc, base_text=base_text, axes=parsed, laws=law_idx, runs=S, seed=seed, metrics=metrics,
                chunk_size=chunk_size, trace_every=trace_every, values=values)
    return plan


# -- one law's parameter vectors -------------------------------------------------
class Template:
    """Fills parameter vectors and initial states of one law for many points, fast."""

    def __init__(self, plan: Plan, law_pos: int):
        sc = plan.scenario
        self.plan, self.law_pos = plan, law_pos
        self.spec: LawSpec = sc.laws[plan.laws[law_pos]]
        self.loop = assemble(sc.plant, sc.control, self.spec.law, sc.reference)
        self.p0 = self.loop.pack(sc.plant, sc.control, self.spec.law, sc.reference)
        self.offsets, i = {}, 0
        for b in self.loop.blocks:
            self.offsets[b.name] = (i, len(b.symbols))
            i += len(b.symbols)
        self.x0 = np.array(sc.x0, dtype=float)

    def _slot(self, name: str, index: int) -> int:
        off, size = self.offsets[name]
        return off + index

    def fill(self, rows: np.ndarray):
        """(X0, P, rejected) for the points ``rows`` (indices into plan.values)."""
        plan = self.plan
        V = plan.values[rows]
        N = len(rows)
        X0 = np.tile(self.x0, (N, 1))
        P = np.tile(self.p0, (N, 1))
        rejected = np.full(N, None, dtype=object)
        ctl_axes, law_axes = [], []
        for k, ax in enumerate(plan.axes):
            if ax.kind == "x0":
                X0[:, ax.index] = V[:, k]
            elif ax.kind == "param":
                P[:, self._slot(ax.name, ax.index)] = V[:, k]
            elif ax.kind == "control":
                ctl_axes.append(k)
            elif ax.kind == "law" and ax.law == plan.laws[self.law_pos]:
                law_axes.append(k)
        if ctl_axes:
            self._derived(V, ctl_axes, P, rejected, self._control_values)
        if law_axes:
            self._derived(V, law_axes, P, rejected, self._law_values)
        return X0, P, rejected

    def _derived(self, V, cols, P, rejected, build):
        keys = V[:, cols]
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        for u, combo in enumerate(uniq):
            where = np.flatnonzero(inverse == u)
            try:
                values = build(dict(zip(cols, combo)))
            except InputError as exc:
                rejected[where] = f"rejected: {exc}".replace("\n", " ")
                continue
            for name, v in values.items():
                off, size = self.offsets[name]
                P[np.ix_(where, np.arange(off, off + size))] = np.asarray(v, dtype=float).reshape(-1)

    def _control_values(self, combo: dict[int, float]) -> dict[str, np.ndarray]:
        sc = self.plan.scenario
        raw = sc.raw["control"]
        kind = "gains" if raw.get("gains") is not None else "poles"
        base = list(raw[kind])
        for k, v in combo.items():
            base[self.plan.axes[k].index] = float(v)
        ctl = LinearizingControl(**{kind: base}, Q=raw.get("Q"))
        return {"k": ctl.k, "P": ctl.P(sc.plant.n)}

    def _law_values(self, combo: dict[int, float]) -> dict[str, np.ndarray]:
        sc = self.plan.scenario
        settings = copy.deepcopy(self.spec.settings)
        for k, v in combo.items():
            ax = self.plan.axes[k]
            if ax.index is None:
                settings[ax.name] = float(v)
            else:
                cur = settings.get(ax.name, getattr(self.spec.law, ax.name, None))
                vec = (np.zeros(sc.plant.r) if cur is None else np.atleast_1d(np.array(cur, dtype=float))).copy()
                if ax.index >= vec.size:
                    raise InputError(f"{ax.path}: index {ax.index} is out of range ({ax.name} has {vec.size} values)")
                vec[ax.index] = float(v)
                settings[ax.name] = vec.tolist()
        law: Law = type(self.spec.law)(**settings)
        law.check_plant(sc.plant)
        if law._structure() != self.spec.law._structure():
            raise InputError(f"this value changes the compiled structure of law {self.spec.label!r} "
                             "(e.g. mu crossing 1 in friedland_park); sweep it in a scenario of its own")
        return {f"law_{k}": v for k, v in law.parameters(sc.plant).items()}


# -- chunks ------------------------------------------------------------------------
def axis_column(ax: Axis) -> str:
    return ax.path


def chunk_frame(plan: Plan, law_pos: int, chunk: int, template: Template | None = None):
    """The result rows of one chunk (a pandas DataFrame), and its trace (or None)."""
    import pandas as pd
    sc = plan.scenario
    tpl = template or Template(plan, law_pos)
    lo = chunk * plan.chunk_size
    rows = np.arange(lo, min(lo + plan.chunk_size, plan.n_points))
    X0, P, rejected = tpl.fill(rows)
    todo = np.flatnonzero(rejected == None)  # noqa: E711  (object array)
    sim = sc.simulation
    nsteps = steps_of(sim["t_end"], sim["dt"])
    mopts = {"after": sc.metrics.get("after"), "tol": sc.metrics.get("tol", 0.01),
             "theta_tol": sc.metrics.get("theta_tol", 0.01)}
    N = len(rows)
    table = {m: np.full(N, math.nan) for m in plan.metrics}
    status = np.array(rejected, dtype=object)
    trace = None
    if todo.size:
        with _KERNEL_LOCK:
            m, S, tr = run_batch(tpl.loop, X0[todo], P[todo], t0=0.0, dt=sim["dt"], nsteps=nsteps,
                                 method=sim["method"], bound=sim["bound"], trace_every=plan.trace_every, **mopts)
        for name in plan.metrics:
            table[name][todo] = m[name]
        loop = tpl.loop
        for j, (code, done, idx) in zip(todo, S):
            if code == 0:
                status[j] = "ok"
            else:
                t = done * sim["dt"]
                sig = (loop.state_names[idx] if code in (1, 3) else loop.output_names[idx])
                status[j] = (f"diverged at t = {t:.6g} ({sig})" if code != 3 else
                             f"rejected: the initial state {sig} is not finite")
        if tr is not None:
            trace = np.full((N,) + tr.shape[1:], math.nan)
            trace[todo] = tr
    L = len(plan.laws)
    df = pd.DataFrame({"run": rows * L + law_pos, "point": rows, "law": tpl.spec.label, "law_name": tpl.spec.law.name,
                       **{axis_column(ax): plan.values[rows, k] for k, ax in enumerate(plan.axes)},
                       "status": status.astype(str), **table})
    return df, trace


# remote side: rebuild the plan once per process, keyed by its digest
_REMOTE: dict[str, tuple[Plan, dict]] = {}


def _remote_chunk(payload: dict, law_pos: int, chunk: int):
    crash = os.environ.get("ADAPTCOMP_TEST_KILL_WORKER")     # a testing aid: die once, mid-chunk
    if crash and (law_pos, chunk) == (0, 1) and not os.path.exists(crash):
        open(crash, "w").close()
        os._exit(1)
    key = payload["digest"]
    if key not in _REMOTE:
        plan = plan_from_payload(payload)
        _REMOTE[key] = (plan, {})
    plan, templates = _REMOTE[key]
    if law_pos not in templates:
        templates[law_pos] = Template(plan, law_pos)
    return chunk_frame(plan, law_pos, chunk, templates[law_pos])


def payload_of(plan: Plan, axes: Mapping[str, Any]) -> dict:
    return {"digest": plan.digest(), "base_text": plan.base_text, "base_file": plan.scenario.file,
            "axes": {k: (list(v) if isinstance(v, (list, tuple, np.ndarray)) else dict(v)) for k, v in axes.items()},
            "laws": [plan.scenario.laws[i].label for i in plan.laws], "runs": plan.runs, "seed": plan.seed,
            "metrics": plan.metrics, "chunk_size": plan.chunk_size, "trace_every": plan.trace_every}


def plan_from_payload(p: dict) -> Plan:
    sc = loads(p["base_text"], file=p["base_file"])
    return make_plan(sc, p["base_text"], p["axes"], laws=p["laws"], runs=p["runs"], seed=p["seed"],
                     metrics=p["metrics"], chunk_size=p["chunk_size"], trace_every=p["trace_every"])


# -- the store -----------------------------------------------------------------------
class Store:
    """An output folder: sweep.json, chunks/*.parquet written atomically, then results.*."""

    def __init__(self, out: Path, plan: Plan, payload: dict):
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
                                 "output folder, or delete this one to start again")
        self.chunks_dir.mkdir(parents=True, exist_ok=True)
        for tmp in self.chunks_dir.glob(".tmp-*"):
            tmp.unlink(missing_ok=True)
        if not manifest.exists():
            _atomic_write(manifest, json.dumps({**payload, "adaptcomp": __version__, "n_points": plan.n_points,
                                                "n_runs": plan.n_runs}, indent=1).encode())

    def path(self, law_pos: int, chunk: int) -> Path:
        return self.chunks_dir / f"L{law_pos:03d}_C{chunk:06d}.parquet"

    def done(self) -> set[tuple[int, int]]:
        import pyarrow.parquet as pq
        have = set()
        for li, c in self.plan.chunks():
            p = self.path(li, c)
            if p.exists():
                lo = c * self.plan.chunk_size
                want = min(self.plan.chunk_size, self.plan.n_points - lo)
                try:
                    if pq.ParquetFile(p).metadata.num_rows == want:
                        have.add((li, c))
                        continue
                except Exception:            # an unreadable file is redone
                    pass
                p.unlink(missing_ok=True)
        return have

    def write(self, law_pos: int, chunk: int, df, trace) -> None:
        import io
        buf = io.BytesIO()
        df.to_parquet(buf, index=False)
        if trace is not None:
            tb = io.BytesIO()
            np.savez(tb, run=df["run"].to_numpy(), trace=trace)
            _atomic_write(self.path(law_pos, chunk).with_suffix(".trace.npz"), tb.getvalue())
        _atomic_write(self.path(law_pos, chunk), buf.getvalue())

    def read_all(self):
        import pandas as pd
        frames = [pd.read_parquet(self.path(li, c)) for li, c in self.plan.chunks()]
        return pd.concat(frames, ignore_index=True).sort_values("run", kind="stable").reset_index(drop=True)


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.parent / f".tmp-{path.name}-{os.getpid()}-{threading.get_ident()}"
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


# -- progress --------------------------------------------------------------------------
class Progress:
    """A bar on a terminal (tqdm); a plain log line every few seconds otherwise."""

    def __init__(self, total: int, done: int, *, enabled: bool = True, stream=None, every: float = 5.0):
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream or sys.stderr
        self.enabled, self.every = enabled, every
        self.t0 = self.last = time.perf_counter()
        self.bar = None
        if enabled and getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=done, unit="run", file=self.stream, dynamic_ncols=True,
                            desc="sweep", smoothing=0.1)
        elif enabled:
            print(f"sweep: {done}/{total} runs done before this start", file=self.stream, flush=True)

    def update(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        elif self.enabled:
            now = time.perf_counter()
            if now - self.last >= self.every or self.done >= self.total:
                self.last = now
                rate = (self.done - self.start_done) / max(now - self.t0, 1e-9)
                left = (self.total - self.done) / rate if rate > 0 else math.inf
                print(f"sweep: {self.done}/{self.total} runs ({100 * self.done / self.total:.0f} %), "
                      f"{rate:.0f} runs/s, about {left:.0f} s left", file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# -- the entry point ---------------------------------------------------------------------
def sweep(base: Scenario | str | Path, axes: Mapping[str, Any], *, laws: Sequence[str] | None = None,
          runs: int | None = None, seed: int = 0, metrics: Sequence[str] | None = None, n_jobs: int | None = None,
          chunk_size: int | None = None, out: str | Path | None = None, scheduler: str | None = None,
          progress: bool | None = None, trace_every: int = 0):
    """Run a sweep and return its table (a pandas DataFrame, one row per run).

    Parameters
    ----------
    base : Scenario, or the path of a scenario file, or the name of a shipped one
    axes : mapping of path to a list (grid) or a distribution table, e.g.
        ``{"plant.theta[0]": {"distribution": "uniform", "low": 0.15, "high": 0.45},
        "laws.proposed.gamma": [12, 120, 1200]}``; see the module doc for the paths.
    laws : labels of the base's laws to run (all by default)
    runs : the number of random samples (needed with a distribution axis)
    seed : the seed of the distributions that give none of their own
    metrics : which metrics to keep (a useful set by default)
    n_jobs : threads of the local pool (all cores by default)
    chunk_size : runs per chunk (1024 by default)
    out : a folder for a resumable store (sweep.json, chunks/, results.parquet and .csv)
    scheduler : the address of a Dask distributed scheduler; the chunks go there
    progress : show progress (default: when ``out`` is given)
    trace_every : keep [state, signals] every m-th step of every run (0: metrics only)

    Returns
    -------
    pandas.DataFrame
        Columns: run, point, law (label), law_name, one column per axis, status
        ("ok", "diverged at t = ... (signal)", "rejected: reason") and the metrics.
    """
    sc, text = _base(base)
    plan = make_plan(sc, text, axes, laws=laws, runs=runs, seed=seed, metrics=metrics, chunk_size=chunk_size,
                     trace_every=trace_every)
    payload = payload_of(plan, axes)
    if n_jobs is not None:
        import numba
        if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or not 1 <= n_jobs <= numba.config.NUMBA_NUM_THREADS:
            raise InputError(f"n_jobs must be an integer from 1 to {numba.config.NUMBA_NUM_THREADS}, got {n_jobs!r}")
        numba.set_num_threads(n_jobs)
    store = Store(Path(out), plan, payload) if out is not None else None
    todo = plan.chunks()
    have = store.done() if store else set()
    todo = [c for c in todo if c not in have]
    frames: dict[tuple[int, int], Any] = {}
    traces: dict[tuple[int, int], Any] = {}
    size = lambda c: min(plan.chunk_size, plan.n_points - c[1] * plan.chunk_size)
    prog = Progress(plan.n_runs, sum(size(c) for c in have), enabled=progress if progress is not None else out is not None)
    throttle = float(os.environ.get("ADAPTCOMP_SWEEP_THROTTLE", "0") or 0)   # a testing aid: seconds per chunk

    def keep(c, df, tr):
        if store:
            store.write(c[0], c[1], df, tr)
        else:
            frames[c], traces[c] = df, tr
        prog.update(len(df))
        if throttle:
            time.sleep(throttle)

    try:
        if scheduler:
            _run_dask(scheduler, payload, todo, keep)
        else:
            _run_local(plan, todo, keep)
    finally:
        prog.close()
    import pandas as pd
    if store:
        table = store.read_all()
        _atomic_write(store.out / "results.parquet", _parquet_bytes(table))
        _atomic_write(store.out / "results.csv", table.to_csv(index=False).encode())
        if trace_every:
            table.attrs["trace_files"] = sorted(str(p) for p in store.chunks_dir.glob("*.trace.npz"))
    else:
        keys = [c for c in plan.chunks()]
        table = pd.concat([frames[c] for c in keys], ignore_index=True).sort_values("run", kind="stable")
        table = table.reset_index(drop=True)
        if trace_every:
            order = np.concatenate([frames[c]["run"].to_numpy() for c in keys])
            data = np.concatenate([traces[c] for c in keys])
            table.attrs["trace"] = {"run": order, "data": data, "columns": _trace_columns(plan)}
    return table


def _run_local(plan: Plan, todo, keep) -> None:
    """Compute the chunks one after the other; the batched kernel itself runs on every core."""
    templates: dict[int, Template] = {}
    for c in todo:
        if c[0] not in templates:
            templates[c[0]] = Template(plan, c[0])
        df, tr = chunk_frame(plan, c[0], c[1], templates[c[0]])
        keep(c, df, tr)


def _trace_columns(plan: Plan) -> list[str]:
    tpl = Template(plan, 0)
    return tpl.loop.state_names + tpl.loop.output_names


def _parquet_bytes(df) -> bytes:
    import io
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return buf.getvalue()


def _run_dask(address: str, payload: dict, todo, keep) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler needs Dask: pip install 'adaptcomp[dask]'") from None
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
    try:
        futures = {client.submit(_remote_chunk, payload, li, c, key=f"adaptcomp-{payload['digest']}-{li}-{c}",
                                 retries=3, pure=False): (li, c) for li, c in todo}
        for fut in as_completed(futures):
            df, tr = fut.result()
            keep(futures[fut], df, tr)
    finally:
        client.close()


def _base(base) -> tuple[Scenario, str]:
    if isinstance(base, Scenario):
        return base, Path(base.file).read_text() if Path(base.file).exists() else _dump(base)
    path = Path(base)
    if not path.exists() and not str(base).endswith(".toml"):
        path = packaged(str(base))
    sc = load(path)
    return sc, path.read_text()


def _dump(sc: Scenario) -> str:
    raise InputError("a Scenario built in memory cannot be swept; save it as a TOML file and pass its path")


# -- spec files ----------------------------------------------------------------------------
SPEC_KEYS = {"base", "laws", "runs", "seed", "metrics", "chunk_size", "trace_every", "axes", "figures"}


def load_spec(path: str | Path) -> dict:
    """Read a sweep specification file; the base path is relative to it."""
    path = Path(path)
    file = str(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"{file}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{file}: malformed TOML: {exc}") from None
    for k in data:
        if k not in SPEC_KEYS:
            raise SweepError(f"{file}: {k}: unknown key; the keys of a sweep file are: {', '.join(sorted(SPEC_KEYS))}")
    if "base" not in data or not isinstance(data["base"], str):
        raise SweepError(f"{file}: base: missing; give the scenario file to vary (relative to this file) "
                         "or the name of a shipped one")
    if not isinstance(data.get("axes"), dict):
        raise SweepError(f"{file}: axes: missing; give a table [axes] of paths to vary")
    base = (path.parent / data["base"])
    if not base.exists():
        try:
            base = packaged(data["base"].removesuffix(".toml"))
        except InputError:
            raise SweepError(f"{file}: base: {data['base']!r} is neither a file (relative to {path.parent}) nor a "
                             "shipped scenario") from None
    try:
        sc = load(base)
    except ScenarioError as exc:
        raise SweepError(f"{file}: base: {exc}") from None
    text = base.read_text()
    plan = make_plan(sc, text, data["axes"], laws=data.get("laws"), runs=data.get("runs"), seed=data.get("seed", 0),
                     metrics=data.get("metrics"), chunk_size=data.get("chunk_size"),
                     trace_every=data.get("trace_every", 0), file=file)
    return {"file": file, "base": base, "data": data, "plan": plan}
