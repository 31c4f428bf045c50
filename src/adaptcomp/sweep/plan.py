"""The plan of a sweep: its axes, the laws, the points (grid x samples) and the chunks."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import MAX_INTEGER, show
from .._version import __version__
from ..files.scenario import Scenario, loads
from ..kernel.metrics import metric_names
from ..settings import human_bytes
from .axes import Axis, SweepError, parse_axis, rule_violation, sample

__all__ = ["Plan", "make_plan", "payload_of", "plan_from_payload", "DEFAULT_METRICS"]

DEFAULT_METRICS = ["iae_e1", "max_abs_e1_after", "settling_time_e1", "theta_tilde_final_norm", "theta_conv_time",
                   "control_effort", "V_max_increase"]  # fmt: skip


@dataclass
class Plan:
    """What a sweep runs: ``point_values[k, a]`` is axis a's value at point k.

    A law runs every point that differs in an axis that concerns it: an axis of another law's
    setting (``laws.proposed.gamma``) does not multiply this law's runs, so law ``li`` runs
    the points ``law_points(li)`` (the first point of each combination of its axes' values).
    """

    scenario: Scenario
    base_text: str
    axes: list[Axis]
    laws: list[int]  # indices into scenario.laws
    runs: int
    seed: int
    metrics: list[str]
    chunk_size: int
    trace_every: int
    point_values: np.ndarray  # (n_points, n_axes)
    sampling: str = "random"

    @property
    def n_points(self) -> int:
        """The number of points (grid combinations x random samples)."""
        return self.point_values.shape[0]

    @property
    def n_runs(self) -> int:
        """The runs: the points each law runs, summed over the laws."""
        return sum(len(self.law_points(li)) for li in range(len(self.laws)))

    def foreign(self, law_pos: int) -> list[int]:
        """The positions of the axes that belong to another law than the one at ``law_pos``."""
        mine = self.laws[law_pos]
        return [k for k, a in enumerate(self.axes) if a.kind == "law" and a.law != mine]

    def law_points(self, law_pos: int) -> np.ndarray:
        """The points the law at ``law_pos`` runs (all of them unless another law's axes vary)."""
        cache = self.__dict__.setdefault("_law_points", {})
        if law_pos not in cache:
            foreign = self.foreign(law_pos)
            if not foreign:
                cache[law_pos] = np.arange(self.n_points)
            else:
                own = np.delete(self.point_values, foreign, axis=1)
                _, first = np.unique(own, axis=0, return_index=True)
                cache[law_pos] = np.sort(first)
        return cache[law_pos]

    def chunks(self) -> list[tuple[int, int]]:
        """(law position, chunk number) for every chunk, law by law."""
        return [(li, c) for li in range(len(self.laws))
                for c in range(math.ceil(len(self.law_points(li)) / self.chunk_size))]  # fmt: skip

    def chunk_rows(self, chunk: int, law_pos: int = 0) -> np.ndarray:
        """The points of a chunk of the law at ``law_pos``."""
        lo = chunk * self.chunk_size
        return self.law_points(law_pos)[lo : lo + self.chunk_size]

    def digest(self) -> str:
        """A hash of everything that decides the table (a store refuses another sweep's chunks)."""
        desc = {"version": __version__, "base": self.base_text,
                "axes": [(a.path, None if a.values is None else a.values.tolist(), a.dist) for a in self.axes],
                "laws": self.laws, "runs": self.runs, "seed": self.seed, "metrics": self.metrics,
                "chunk_size": self.chunk_size, "trace_every": self.trace_every,
                **({"sampling": self.sampling} if self.sampling != "random" else {})}  # fmt: skip
        return hashlib.sha256(json.dumps(desc, sort_keys=True).encode()).hexdigest()[:16]


def _integer(file: str, key: str, value, minimum: int, what: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not minimum <= value <= MAX_INTEGER:
        raise SweepError(file, key, f"must be an integer between {minimum} and {MAX_INTEGER}{what}, got {show(value)}")
    return value


def _check_size(sc: Scenario, file: str, n_runs: int, columns: int, trace_every: int, n_laws: int) -> None:
    """Refuse a sweep whose table (and traces) would not fit in ``[simulation] memory_limit_mb`` of the base."""
    sim = sc.simulation
    need = n_runs * columns * 8 * 4  # the points, the table, its Parquet and CSV copies
    what = f"{n_runs:.4g} runs"
    if trace_every:
        steps = sim.nsteps
        samples = steps // trace_every + 1 + (1 if steps % trace_every else 0)
        width = 3 * sc.plant.n + 3 * sc.law_plant.r + 16  # a generous width of [state, signals]
        need += n_runs * samples * width * 8
        what += f" with traces of {samples} samples"
    limit = sim.memory_limit_mb * 2**20
    if need > limit:
        raise SweepError(file, "runs" if not trace_every else "trace_every",
                         f"the sweep of {what} needs about {human_bytes(need)}, beyond the base scenario's "
                         f"memory_limit_mb = {sim.memory_limit_mb:g} MB; sweep fewer runs or grid points"
                         + (", or keep a sparser trace (a larger trace_every)" if trace_every else ""))  # fmt: skip


def make_plan(sc: Scenario, base_text: str, axes: Mapping[str, Any], *, laws: Sequence[str] | None = None,
              runs: int | None = None, seed: int = 0, metrics: Sequence[str] | None = None,
              chunk_size: int | None = None, trace_every: int = 0, sampling: str = "random",
              file: str = "") -> Plan:  # fmt: skip
    """Check a sweep's settings against its base scenario and lay out its points."""
    if not isinstance(axes, Mapping) or not axes:
        raise SweepError(file, "axes", "give at least one axis to vary, e.g. {'plant.theta[0]': [0.1, 0.3]}")
    parsed = [parse_axis(p, s, sc, file=file) for p, s in axes.items()]
    labels = [s.label for s in sc.laws]
    if laws is None:
        law_idx = list(range(len(labels)))
    else:
        if (
            isinstance(laws, str)
            or not isinstance(laws, Sequence)
            or not all(isinstance(w, str) for w in laws)
            or not laws
        ):
            raise SweepError(file, "laws", f"must be a non-empty list of law labels of the base: {labels}")
        missing = [w for w in laws if w not in labels]
        if missing:
            raise SweepError(file, "laws", f"no law labelled {show(missing[0])}; the labels are: {', '.join(labels)}")
        law_idx = [labels.index(w) for w in laws]
    random_axes = [a for a in parsed if not a.is_grid]
    if runs is None:
        if random_axes:
            raise SweepError(file, "runs", "missing: a distribution axis needs the number of random samples")
        runs = 1
    _integer(file, "runs", runs, 1)
    _integer(file, "seed", seed, 0)
    all_metrics = metric_names(sc.plant.n, sc.law_plant.r)
    if metrics is not None and (isinstance(metrics, str) or not isinstance(metrics, Sequence) or not metrics):
        raise SweepError(file, "metrics", f"must be a non-empty list of metric names, got {show(metrics)}")
    metrics = list(metrics) if metrics is not None else [m for m in DEFAULT_METRICS if m in all_metrics]
    bad = [m for m in metrics if m not in all_metrics]
    if bad:
        raise SweepError(file, "metrics", f"unknown metric {show(bad[0])}; the metrics are: {', '.join(all_metrics)}")
    chunk_size = _integer(file, "chunk_size", 1024 if chunk_size is None else chunk_size, 1)
    _integer(file, "trace_every", trace_every, 0, " (0: no trace)")
    grid = [a for a in parsed if a.is_grid]
    n_points = math.prod(len(a.values) for a in grid) * (runs if random_axes else 1)
    _check_size(sc, file, n_points * len(law_idx), len(parsed) + len(metrics) + 4, trace_every, len(law_idx))
    combos = list(itertools.product(*[a.values for a in grid])) if grid else [()]
    if sampling not in SAMPLINGS:
        raise SweepError(file, "sampling", f"must be one of {', '.join(SAMPLINGS)}, got {show(sampling)}")
    if sampling == "random":
        samples = {id(a): sample(a, runs, seed, pos) for pos, a in enumerate(parsed) if not a.is_grid}
    else:
        samples = _quasi_random(random_axes, runs, seed, sampling, file)
    for a in random_axes:
        bad = rule_violation(a, samples[id(a)], sc)
        if bad:
            raise SweepError(file, f"axes.{a.path!r}", f"its distribution draws values that are not allowed: {bad}")
    G, S = len(combos), (runs if random_axes else 1)
    point_values = np.empty((G * S, len(parsed)))
    for k, a in enumerate(parsed):
        if a.is_grid:
            gi = grid.index(a)
            point_values[:, k] = np.repeat(np.array([c[gi] for c in combos]), S)
        else:
            point_values[:, k] = np.tile(samples[id(a)], G)
    return Plan(scenario=sc, base_text=base_text, axes=parsed, laws=law_idx, runs=S, seed=seed, metrics=metrics,
                chunk_size=chunk_size, trace_every=trace_every, point_values=point_values,
                sampling=sampling)  # fmt: skip


SAMPLINGS = ("random", "lhs", "sobol")


def _quasi_random(axes: list[Axis], runs: int, seed: int, how: str, file: str) -> dict[int, np.ndarray]:
    """The samples of every distribution axis together, from a Latin hypercube or a scrambled Sobol sequence.

    The points fill the unit cube [0, 1)^d evenly (d: the distribution axes) and each axis maps
    its coordinate through its inverse CDF; the axes share the sweep's seed.
    """
    import warnings

    from scipy.stats import norm, qmc

    own = [a.path for a in axes if a.dist.get("seed") is not None]
    if own:
        raise SweepError(file, f"axes.{own[0]!r}", f"with sampling = {how!r} the axes are sampled together from "
                         "the sweep's seed; remove the axis' own seed")  # fmt: skip
    d = len(axes)
    engine = qmc.LatinHypercube(d=d, seed=seed) if how == "lhs" else qmc.Sobol(d=d, scramble=True, seed=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Sobol prefers a power of two: the balance is nearly as good otherwise
        U = engine.random(runs)
    out = {}
    for k, a in enumerate(axes):
        u, dist = U[:, k], a.dist
        if dist["distribution"] == "uniform":
            out[id(a)] = dist["low"] + (dist["high"] - dist["low"]) * u
        elif dist["distribution"] == "normal":
            out[id(a)] = dist["mean"] + dist["std"] * norm.ppf(np.clip(u, 1e-12, 1 - 1e-12))
        elif dist["distribution"] == "integers":  # high - low + 1 equal cells of [0, 1), high included
            width = dist["high"] - dist["low"] + 1
            out[id(a)] = (dist["low"] + np.minimum(np.floor(u * width), width - 1)).astype(float)
        else:
            lo, hi = math.log(dist["low"]), math.log(dist["high"])
            out[id(a)] = np.exp(lo + (hi - lo) * u)
    return out


def payload_of(plan: Plan, axes: Mapping[str, Any]) -> dict:
    """What a remote worker needs to rebuild the plan (plain data)."""
    return {"digest": plan.digest(), "base_text": plan.base_text, "base_file": plan.scenario.file,
            "axes": {k: (list(v) if isinstance(v, (list, tuple, np.ndarray)) else dict(v)) for k, v in axes.items()},
            "laws": [plan.scenario.laws[i].label for i in plan.laws], "runs": plan.runs, "seed": plan.seed,
            "metrics": plan.metrics, "chunk_size": plan.chunk_size, "trace_every": plan.trace_every,
            "sampling": plan.sampling}  # fmt: skip


def plan_from_payload(p: dict) -> Plan:
    """The plan of a payload (on a worker)."""
    sc = loads(p["base_text"], file=p["base_file"])
    return make_plan(sc, p["base_text"], p["axes"], laws=p["laws"], runs=p["runs"], seed=p["seed"],
                     metrics=p["metrics"], chunk_size=p["chunk_size"], trace_every=p["trace_every"],
                     sampling=p.get("sampling", "random"))  # fmt: skip
