"""The figures of merit of a run, each declared once.

A metric is one entry of :data:`METRICS`: its name, the signal it reads and the
accumulator that reduces the signal to a number (an integral, a maximum, the
time after which it stays small, ...).  From that one declaration come

* :meth:`adaptcomp.Result.metrics`, over a recorded run (NumPy, :meth:`Accumulator.series`);
* the batched kernel of sweeps, which accumulates the same metrics on the fly,
  storing no trajectory (numba code from :meth:`Accumulator.start_code` and
  :meth:`Accumulator.step_code`, unrolled by :func:`adaptcomp.codegen.metrics_source`);
* the columns of the sweep table (:func:`metric_names`).

Each accumulator class holds both of its implementations side by side, so they
cannot drift apart; ``tests/test_sweep.py`` checks that a sweep equals
``simulate`` for every declared metric.  Adding a metric of an existing kind is
one entry; a ``[metrics]`` option is one entry of :data:`OPTIONS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _validate as check
from .accumulators import (
    OPTIONS,
    RMS,
    Accumulator,
    Final,
    FractionAtLeast,
    Initial,
    Integral,
    LargestRise,
    MaxAbs,
    ReversalRate,
    Slope,
    StaysBelow,
    StepRMS,
    in_window,
    largest_increase,
    resolve_options,
    stays_below_after,
    trapezoid,
)

# the options and the helpers on recorded signals are offered here too, as they always were
__all__ = ["METRICS", "OPTIONS", "Accumulator", "compute", "layout", "metric_names", "resolve_options", "in_window",
           "stays_below_after", "largest_increase", "trapezoid"]  # fmt: skip

# -- signals ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Signal:
    """What a metric reads: a recorded output, less a parameter where one is named.

    ``count`` says how many there are: one per error (``"n"``), one per basis
    function (``"r"``) or one.  ``{i}`` in the names is 1-based.
    """

    output: str
    count: str = "1"
    minus: str | None = None  # a parameter block, e.g. theta for theta_tilde = theta_hat - theta
    needs_V: bool = False
    relative: bool = False  # divided by |the minus parameter| (by 1 where it is 0)
    limit: str | None = None  # |output| over this parameter block (|u| / u_max); 0 in a loop without it


# a limit's parameter block -> the attribute of a Result that holds it (None: the loop has no such limit)
LIMITS = {"act_u_max": "u_max"}


SIGNALS: dict[str, Signal] = {
    "e{i}": Signal("e{i}", count="n"),
    "u": Signal("u"),
    "u_frac": Signal("u", limit="act_u_max"),  # |u| / u_max: 1 at the limit
    "V": Signal("V", needs_V=True),
    "theta_tilde{i}": Signal("theta_hat{i}", count="r", minus="theta"),
    "theta_rel{i}": Signal("theta_hat{i}", count="r", minus="theta", relative=True),
    "theta_hat{i}": Signal("theta_hat{i}", count="r"),
}


# -- the metrics ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Metric:
    """A metric: a name (``{i}`` expands like the signal's), a signal and an accumulator."""

    name: str
    signal: str
    accumulate: Accumulator
    doc: str = ""
    public: bool = True


@dataclass(frozen=True)
class Derived:
    """A metric finished from others: ``combine`` maps their (N,)-arrays to one (N,)-array."""

    name: str
    inputs: str  # a metric name, with {i} for all of them
    combine: Any
    doc: str = ""
    public: bool = True


def _norm(*cols):
    return np.linalg.norm(np.column_stack(cols), axis=1)


def _max(*cols):
    return np.max(np.column_stack(cols), axis=1)


def _rel(rise, v0):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(v0 > 0, rise / np.where(v0 > 0, v0, 1.0), math.nan)


METRICS: list[Metric | Derived] = [
    Metric("iae_e{i}", "e{i}", Integral(), "integral of |e_i| dt"),
    Metric("ise_e{i}", "e{i}", Integral(square=True), "integral of e_i^2 dt"),
    Metric("max_abs_e{i}_after", "e{i}", MaxAbs(after=True), "max |e_i| over t >= after"),
    Metric("settling_time_e1", "e{i}", StaysBelow("tol"), "the time after which |e1| < tol for good (inf: never)"),
    Metric("theta_tilde_final{i}", "theta_tilde{i}", Final(), "theta_hat_i - theta_i at the end"),
    Derived("theta_tilde_final_norm", "theta_tilde_final{i}", _norm, "the norm of the final theta_tilde"),
    Metric("theta_conv_time{i}", "theta_tilde{i}", StaysBelow("theta_tol"),
           "the time after which |theta_tilde_i| < theta_tol for good (inf: never)"),
    Derived("theta_conv_time", "theta_conv_time{i}", _max, "the largest theta_conv_time_i"),
    Metric("theta_conv_time_rel{i}", "theta_rel{i}", StaysBelow("theta_rtol"),
           "the time after which |theta_tilde_i| < theta_rtol |theta_i| for good (inf: never)"),
    Derived("theta_conv_time_rel", "theta_conv_time_rel{i}", _max, "the largest theta_conv_time_rel_i"),
    Metric("control_effort", "u", Integral(square=True), "integral of u^2 dt"),
    Metric("max_abs_u", "u", MaxAbs(), "max |u| over the run (the actuator's peak)"),
    Metric("max_abs_u_window", "u", MaxAbs(window=True), "max |u| over the window (chattering)"),
    Metric("max_abs_u_tail", "u", MaxAbs(tail=True), "max |u| over t >= tail_start (the last 10 % by default)"),
    Metric("saturated_fraction_window", "u_frac", FractionAtLeast(where="window"),
           "the fraction of the window's samples at which u is at its limit, |u| >= u_max (1 - 1e-9); 0 without "
           "a u_max"),
    Metric("saturated_fraction_tail", "u_frac", FractionAtLeast(where="tail"),
           "the fraction of the samples of t >= tail_start at which u is at its limit (0 without a u_max)"),
    Metric("rms_du_window", "u", StepRMS(where="window"),
           "the RMS of u's steps u_k - u_(k-1) between consecutive samples in the window"),
    Metric("rms_du_tail", "u", StepRMS(where="tail"), "the RMS of u's steps over t >= tail_start"),
    Metric("chatter_rate_window", "u", ReversalRate(where="window"),
           "reversals of u per second over the window: steps of u opposite to the last nonzero one before them"),
    Metric("chatter_rate_tail", "u", ReversalRate(where="tail"), "reversals of u per second over t >= tail_start"),
    Metric("theta_hat_final{i}", "theta_hat{i}", Final(), "theta_hat_i at the end"),
    Metric("max_abs_e{i}_window", "e{i}", MaxAbs(window=True), "max |e_i| over the window"),
    Metric("rms_e{i}", "e{i}", RMS(), "the RMS of e_i over the samples in the window"),
    Metric("max_abs_theta_hat{i}", "theta_hat{i}", MaxAbs(), "max |theta_hat_i| over the run"),
    Metric("theta_hat_slope{i}", "theta_hat{i}", Slope(), "the least-squares slope of theta_hat_i over the window "
           "(drift, per second)"),
    Metric("V_max_increase", "V", LargestRise(), "the largest rise of the law's V (NaN without a V)"),
    Metric("V_initial", "V", Initial(), "V(0)", public=False),
    Derived("V_max_increase_rel", "V_max_increase V_initial", _rel, "V_max_increase / V(0)"),
]  # fmt: skip


@dataclass
class Instance:
    """One concrete metric of a loop of order n with r parameters (``{i}`` filled in)."""

    name: str
    signal: str  # the concrete signal, e.g. "e1" or "theta_tilde2"
    spec: Signal
    index: int  # the 1-based i of the signal (0 if it has none)
    accumulate: Accumulator
    public: bool
    slot: int = 0  # its first raw slot in the batched kernel


@dataclass
class Layout:
    """The concrete metrics of a loop (order n, r parameters, with or without V) and their raw slots.

    ``names`` lists the public metrics in declaration order; ``derived`` holds each
    derived metric with the concrete names of its inputs.
    """

    n: int
    r: int
    has_V: bool
    instances: list[Instance] = field(default_factory=list)
    derived: list[tuple[str, list[str], Any, bool]] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    n_raw: int = 0


def layout(n: int, r: int, has_V: bool, keep: frozenset[str] | None = None) -> Layout:
    """The metrics of a loop, with the raw slots the batched kernel keeps them in (one pass over METRICS).

    ``keep``: only these public metrics and what they are finished from (a derived metric's inputs),
    so that a batch kernel accumulates nothing else; None: every declared metric.  The names must
    be among :func:`metric_names` (:func:`check_keep`).
    """
    lay = Layout(n=n, r=r, has_V=has_V)
    count = {"n": n, "r": r, "1": 1}
    expanded: dict[str, list[str]] = {}  # a declared name -> its concrete names
    instances: list[Instance] = []
    for m in METRICS:
        if isinstance(m, Derived):
            inputs = [name for part in m.inputs.split() for name in expanded[part]]
            lay.derived.append((m.name, inputs, m.combine, m.public))
            concrete = [m.name]
        else:
            sig = SIGNALS[m.signal]
            concrete = []
            for i in range(1, (count[sig.count] if "{i}" in m.name else 1) + 1):
                idx = i if "{i}" in m.signal else 0
                instances.append(Instance(m.name.format(i=i), m.signal.format(i=i), sig, idx, m.accumulate, m.public))
                concrete.append(instances[-1].name)
        expanded[m.name] = concrete
        if m.public:
            lay.names += concrete
    if keep is not None:
        need = set(keep)
        for name, inputs, _combine, _public in reversed(lay.derived):  # a derived metric's inputs come before it
            if name in need:
                need.update(inputs)
        instances = [i for i in instances if i.name in need]
        lay.derived = [d for d in lay.derived if d[0] in need]
        lay.names = [m for m in lay.names if m in keep]
    slot = 0
    for inst in instances:
        inst.slot = slot
        slot += inst.accumulate.slots
    lay.instances = instances
    lay.n_raw = slot
    return lay


def check_keep(metrics, n: int, r: int, where: str = "metrics") -> frozenset[str]:
    """``metrics`` (names of :func:`metric_names`) as the ``keep`` of :func:`layout`; InputError otherwise."""
    names = metric_names(n, r)
    if isinstance(metrics, str) or not hasattr(metrics, "__iter__"):
        raise check.InputError(f"{where} must be a list of metric names, got {metrics!r}", field=where)
    metrics = list(metrics)
    bad = [m for m in metrics if m not in names]
    if bad or not metrics:
        what = f"unknown metric {bad[0]!r}" if bad else "no metric was named"
        raise check.InputError(f"{where}: {what}; the metrics are: {', '.join(names)}", field=where)
    return frozenset(metrics)


def metric_names(n: int, r: int) -> list[str]:
    """The names of the metrics of a loop of order n with r parameters (the sweep table's columns)."""
    return layout(n, r, True).names


def finish(lay: Layout, raw: np.ndarray, opts: dict[str, float]) -> dict[str, np.ndarray]:
    """The metrics from the raw slots of N runs ((N, n_raw) array), public ones only."""
    values: dict[str, np.ndarray] = {}
    for inst in lay.instances:
        k = inst.slot
        v = inst.accumulate.finish(raw[:, k : k + inst.accumulate.slots], opts)
        if inst.spec.needs_V and not lay.has_V:
            v = np.full(raw.shape[0], math.nan)
        values[inst.name] = np.asarray(v, dtype=float)
    for name, inputs, combine, _public in lay.derived:
        values[name] = np.asarray(combine(*[values[i] for i in inputs]), dtype=float)
    public = {i.name for i in lay.instances if i.public} | {d[0] for d in lay.derived if d[3]}
    return {k: v for k, v in values.items() if k in public}


def compute(res, *, partial: bool = False, **options) -> dict[str, float]:
    """The metrics of :meth:`adaptcomp.Result.metrics` over a recorded run; see there.

    A run that did not end "ok" gets NaN for every metric (numbers of a cut-off run look valid
    and are not), unless ``partial``: then they are those of the part that was recorded.
    """
    t = res.time
    opts = resolve_options(float(t[0]), float(t[-1]), **options)
    if res.status != "ok" and not partial:
        names = layout(res.n, res.r, res.V is not None).names
        return {**dict.fromkeys(names, math.nan), **opts}
    lay = layout(res.n, res.r, res.V is not None)
    cols = res.columns()
    # the steps between samples are those of the run only if every step was recorded
    every = res.info.get("record_every", 1) if isinstance(res.info, dict) else 1
    values: dict[str, float] = {}
    for inst in lay.instances:
        if (inst.spec.needs_V and res.V is None) or (inst.accumulate.per_step and every != 1):
            values[inst.name] = math.nan
            continue
        if inst.spec.limit:
            level = getattr(res, LIMITS[inst.spec.limit], None)
            u = np.asarray(cols[inst.spec.output], dtype=float)
            s = np.abs(u) / level if level is not None else np.zeros(u.size)
        elif inst.spec.relative:
            scale = abs(float(res.theta[inst.index - 1])) or 1.0
            s = np.asarray(cols[f"theta_tilde{inst.index}"], dtype=float) / scale
        else:
            s = np.asarray(cols[inst.signal], dtype=float)
        values[inst.name] = inst.accumulate.series(t, s, opts)
    for name, inputs, combine, _public in lay.derived:
        values[name] = float(combine(*[np.array([values[i]]) for i in inputs])[0])
    out = {k: values[k] for k in lay.names}
    out.update(opts)
    return out
