"""The options of the metrics and how a metric reduces its signal to a number, each kind of reduction written
twice side by side: over a recorded run (NumPy, ``series``) and on the fly in the batched kernel (the numba lines
of ``start_code`` and ``step_code``), so that the two cannot drift apart (:mod:`adaptcomp.kernel.metrics`
declares the metrics with them)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .. import _validate as check

# numpy 2 names it trapezoid, numpy 1.26 trapz (scipy.integrate would cost 0.15 s of import)
trapezoid = getattr(np, "trapezoid", None) or getattr(np, "trapz")  # noqa: B009

# -- options ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Option:
    """A setting of the metrics (a ``[metrics]`` key of a scenario)."""

    default: float | None
    description: str
    positive: bool = False
    maximum: float | None = None  # the largest value allowed (a fraction: 1)


OPTIONS: dict[str, Option] = {
    "after": Option(None, "the time from which errors count as steady state (default: the middle of the run)"),
    "tol": Option(0.01, "a number > 0, the tolerance of the settling time of e1", positive=True),
    "theta_tol": Option(0.01, "a number > 0, the tolerance of parameter convergence", positive=True),
    "theta_rtol": Option(
        0.05, "a number > 0, the relative tolerance of parameter convergence (of |theta_i|)", positive=True
    ),  # fmt: skip
    "window_start": Option(None, "the start of the window of the *_window, rms and slope metrics (default: after)"),
    "window_end": Option(None, "the end of that window, both ends included (default: t_end)"),
    "tail_start": Option(None, "the start of the tail of the *_tail metrics (default: the last 10 % of the run)"),
    # the thresholds of the verdicts of compare, realism and robust (adaptcomp.studies.verdicts)
    "saturated_warn": Option(0.01, "a fraction in (0, 1]: a run whose u is at its limit u_max for at least this "
                             "fraction of the window's samples is rated 'saturated'", positive=True, maximum=1.0),
    "chatter_warn": Option(20.0, "a number > 0, reversals of u per second: a run whose u reverses at least this "
                           "often over the window (and by steps of chatter_du) is rated 'chattering'", positive=True),
    "chatter_du": Option(0.1, "a number > 0: the RMS of u's steps over the window, as a fraction of max |u| there, "
                         "from which a fast-reversing u is rated 'chattering'", positive=True),
}  # fmt: skip


def resolve_options(t0: float, t_end: float, *, strict: bool = False, **given: Any) -> dict[str, float]:
    """The options with their defaults, validated; ``after`` defaults to the middle of [t0, t_end].

    ``strict``: ``after`` must lie in [t0, t_end) (a study's settings; a run that stopped early
    may end before it).
    """
    out = {}
    for key in given:
        if key not in OPTIONS:
            raise check.InputError(f"unknown metric option {key!r}; the options are: {', '.join(OPTIONS)}", field=key)
    for key, opt in OPTIONS.items():
        value = given.get(key)
        if value is None:
            defaults = {"window_start": out.get("after"), "window_end": t_end, "tail_start": t_end - 0.1 * (t_end - t0)}
            value = opt.default if opt.default is not None else defaults.get(key, t0 + 0.5 * (t_end - t0))
        out[key] = check.real(key, value, positive=opt.positive)
        if opt.maximum is not None and not out[key] <= opt.maximum:
            raise check.InputError(f"{key} = {out[key]!r} is too large: {opt.description}", field=key)
    if strict and not t0 <= out["after"] < t_end:
        raise check.InputError(
            f"after = {out['after']!r} is outside the run [t0, t_end) = [{t0!r}, {t_end!r}): the steady state of "
            "max_abs_e*_after starts inside the run",
            field="after",
        )
    if not strict and out["after"] < t0:
        raise check.InputError(f"after = {out['after']!r} is before the run's start t0 = {t0!r}: the steady state "
                               "of max_abs_e*_after starts inside the run", field="after")  # fmt: skip
    # a run that stopped early ends before a window given in full (its metrics are NaN), not before a
    # window_start given alone: window_end is then the end of what was recorded
    if (strict or given.get("window_end") is not None) and not out["window_start"] <= out["window_end"]:
        raise check.InputError(f"window_start = {out['window_start']!r} is after window_end = {out['window_end']!r}",
                               field="window_start")  # fmt: skip
    return out


def in_window(t: np.ndarray, opts: dict[str, float]) -> np.ndarray:
    """The samples in [window_start, window_end], both ends included (to 1e-12)."""
    return (t >= opts["window_start"] - 1e-12) & (t <= opts["window_end"] + 1e-12)


# -- accumulators --------------------------------------------------------------------------


class Accumulator:
    """How a metric reduces its signal s(t) to a number, written twice side by side.

    ``series`` reduces a recorded signal (NumPy).  ``start_code``/``step_code`` are the
    numba lines that do the same on the fly: they read ``s`` (the signal now), ``t``
    (the time now), ``h`` (the step just taken), ``late`` (t >= after), ``inwin`` (t in
    the window), ``intail`` (t >= tail_start) and ``opts`` (the options in the order of
    :data:`OPTIONS`), and keep their state in
    ``raw[k], raw[k + 1], ...`` (``slots`` of them).  ``finish`` turns those slots
    into the metric.
    """

    slots: ClassVar[int] = 1
    per_step: ClassVar[bool] = False  # it reads the steps between samples: every step must be recorded

    def series(self, t: np.ndarray, s: np.ndarray, opts: dict[str, float]) -> float:
        raise NotImplementedError

    def start_code(self, k: int) -> list[str]:
        raise NotImplementedError

    def step_code(self, k: int) -> list[str]:
        raise NotImplementedError

    def finish(self, raw: np.ndarray, opts: dict[str, float]) -> np.ndarray:
        return raw[:, 0]


@dataclass(frozen=True)
class Integral(Accumulator):
    """The trapezoidal integral of |s| (``square=False``) or of s^2 over the run."""

    square: bool = False
    slots: ClassVar[int] = 2  # the integral, the previous integrand

    def _f(self, s: str) -> str:
        return f"{s} * {s}" if self.square else f"abs({s})"

    def series(self, t, s, opts):
        return float(trapezoid(s * s if self.square else np.abs(s), t))

    def start_code(self, k):
        return [f"raw[{k}] = 0.0", f"raw[{k + 1}] = {self._f('s')}"]

    def step_code(self, k):
        return [f"a = {self._f('s')}", f"raw[{k}] += 0.5 * h * (a + raw[{k + 1}])", f"raw[{k + 1}] = a"]


@dataclass(frozen=True)
class MaxAbs(Accumulator):
    """The largest |s|, over the whole run, over t >= after (``after=True``) or over the window
    (``window=True``); NaN if no sample is."""

    after: bool = False
    window: bool = False
    tail: bool = False

    def series(self, t, s, opts):
        w = t >= opts["after"] - 1e-12 if self.after else np.ones(t.size, dtype=bool)
        if self.window:
            w = in_window(t, opts)
        if self.tail:
            w = t >= opts["tail_start"] - 1e-12
        return float(np.max(np.abs(s[w]))) if w.any() else math.nan

    def _cond(self) -> str | None:
        return "intail" if self.tail else "inwin" if self.window else ("late" if self.after else None)

    def start_code(self, k):
        return [f"raw[{k}] = abs(s) if {self._cond() or 'True'} else -1.0"]

    def step_code(self, k):
        cond = f"{self._cond()} and " if self._cond() else ""
        return [f"if {cond}abs(s) > raw[{k}]:", f"    raw[{k}] = abs(s)"]

    def finish(self, raw, opts):
        return np.where(raw[:, 0] < 0, math.nan, raw[:, 0])


@dataclass(frozen=True)
class StaysBelow(Accumulator):
    """The time after which |s| < tol for good (the option named ``tol``); inf if it never does."""

    tol: str = "tol"

    def _tol(self) -> str:
        return f"opts[{list(OPTIONS).index(self.tol)}]"

    def series(self, t, s, opts):
        return stays_below_after(t, s, opts[self.tol])

    def start_code(self, k):
        return [f"raw[{k}] = t if abs(s) < {self._tol()} else math.inf"]

    def step_code(self, k):
        return [f"if not (abs(s) < {self._tol()}):", f"    raw[{k}] = math.inf",
                f"elif raw[{k}] == math.inf:", f"    raw[{k}] = t"]  # fmt: skip


@dataclass(frozen=True)
class RMS(Accumulator):
    """The root mean square of s over the samples in the window (NaN if none is)."""

    slots: ClassVar[int] = 2  # the sum of squares, the count

    def series(self, t, s, opts):
        w = in_window(t, opts)
        return float(np.sqrt(np.mean(s[w] ** 2))) if w.any() else math.nan

    def start_code(self, k):
        return [f"raw[{k}] = s * s if inwin else 0.0", f"raw[{k + 1}] = 1.0 if inwin else 0.0"]

    def step_code(self, k):
        return ["if inwin:", f"    raw[{k}] += s * s", f"    raw[{k + 1}] += 1.0"]

    def finish(self, raw, opts):
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(raw[:, 1] > 0, np.sqrt(raw[:, 0] / np.where(raw[:, 1] > 0, raw[:, 1], 1.0)), math.nan)


@dataclass(frozen=True)
class Slope(Accumulator):
    """The least-squares slope of s over the samples in the window (a drift rate; NaN with < 2 samples).

    Times are taken from window_start, so that the sums do not lose the slope to rounding.
    """

    slots: ClassVar[int] = 5  # n, sum tau, sum s, sum tau^2, sum tau s

    def series(self, t, s, opts):
        w = in_window(t, opts)
        return _slope(t[w] - opts["window_start"], s[w])

    def _add(self, k):
        ws = f"opts[{list(OPTIONS).index('window_start')}]"
        return [f"tau = t - {ws}", f"raw[{k}] += 1.0", f"raw[{k + 1}] += tau", f"raw[{k + 2}] += s",
                f"raw[{k + 3}] += tau * tau", f"raw[{k + 4}] += tau * s"]  # fmt: skip

    def start_code(self, k):
        return [f"raw[{k + j}] = 0.0" for j in range(5)] + ["if inwin:"] + [f"    {x}" for x in self._add(k)]

    def step_code(self, k):
        return ["if inwin:"] + [f"    {x}" for x in self._add(k)]

    def finish(self, raw, opts):
        n, st, ss, stt, sts = (raw[:, j] for j in range(5))
        den = n * stt - st * st
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where((n >= 2) & (den > 0), (n * sts - st * ss) / np.where(den > 0, den, 1.0), math.nan)


def _slope(tau: np.ndarray, s: np.ndarray) -> float:
    if tau.size < 2:
        return math.nan
    n, st, ss, stt, sts = tau.size, tau.sum(), s.sum(), (tau * tau).sum(), (tau * s).sum()
    den = n * stt - st * st
    return float((n * sts - st * ss) / den) if den > 0 else math.nan


@dataclass(frozen=True)
class Final(Accumulator):
    """The last value of s."""

    def series(self, t, s, opts):
        return float(s[-1])

    def start_code(self, k):
        return [f"raw[{k}] = s"]

    def step_code(self, k):
        return [f"raw[{k}] = s"]


@dataclass(frozen=True)
class Initial(Accumulator):
    """The first value of s."""

    def series(self, t, s, opts):
        return float(s[0])

    def start_code(self, k):
        return [f"raw[{k}] = s"]

    def step_code(self, k):
        return []


@dataclass(frozen=True)
class LargestRise(Accumulator):
    """max over t2 >= t1 of s(t2) - s(t1): how far s ever rose above an earlier value."""

    slots: ClassVar[int] = 2  # the rise, the running minimum

    def series(self, t, s, opts):
        return largest_increase(s)

    def start_code(self, k):
        return [f"raw[{k}] = 0.0", f"raw[{k + 1}] = s"]

    def step_code(self, k):
        return [f"if s < raw[{k + 1}]:", f"    raw[{k + 1}] = s",
                f"if s - raw[{k + 1}] > raw[{k}]:", f"    raw[{k}] = s - raw[{k + 1}]"]  # fmt: skip


SATURATED = 1.0 - 1e-9  # |u| / u_max at or above this: u is at its limit (the clip gives u_max exactly)
RANGES = ("window", "tail")  # [window_start, window_end], or t >= tail_start


def _in_range(where: str, t: np.ndarray, opts: dict[str, float]) -> np.ndarray:
    """The samples of a range: the window (:func:`in_window`) or the tail, t >= tail_start (to 1e-12)."""
    return in_window(t, opts) if where == "window" else t >= opts["tail_start"] - 1e-12


def _flag(where: str) -> str:
    """The kernel's flag of a range (set by :func:`adaptcomp.kernel.codegen.metrics_source`)."""
    return "inwin" if where == "window" else "intail"


class _Ranged(Accumulator):
    where: str

    def __post_init__(self):
        if self.where not in RANGES:
            raise ValueError(f"where must be one of {RANGES}, got {self.where!r}")


@dataclass(frozen=True)
class FractionAtLeast(_Ranged):
    """The fraction of the samples in the range (the window or the tail) at which s >= ``level`` (NaN if no
    sample is in it).  On |u| / u_max: the fraction of the time u is at its limit."""

    level: float = SATURATED
    where: str = "window"
    slots: ClassVar[int] = 2  # the samples in the range, those at or above the level

    def series(self, t, s, opts):
        w = _in_range(self.where, t, opts)
        n = int(np.count_nonzero(w))
        return float(np.count_nonzero(s[w] >= self.level)) / n if n else math.nan

    def start_code(self, k):
        f = _flag(self.where)
        return [f"raw[{k}] = 1.0 if {f} else 0.0", f"raw[{k + 1}] = 1.0 if {f} and s >= {self.level!r} else 0.0"]

    def step_code(self, k):
        return [f"if {_flag(self.where)}:", f"    raw[{k}] += 1.0",
                f"    if s >= {self.level!r}:", f"        raw[{k + 1}] += 1.0"]  # fmt: skip

    def finish(self, raw, opts):
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(raw[:, 0] > 0, raw[:, 1] / np.where(raw[:, 0] > 0, raw[:, 0], 1.0), math.nan)


@dataclass(frozen=True)
class StepRMS(_Ranged):
    """The RMS of the steps ds_k = s_k - s_(k-1) between consecutive samples that are both in the range
    (NaN with fewer than two samples in it).  A step is between two samples of the run: two steps of the
    integrator, or two samples of a sampled-data controller (``per_step``)."""

    where: str = "window"
    slots: ClassVar[int] = 3  # the previous s, the samples in the range, the sum of the squared steps
    per_step: ClassVar[bool] = True

    def series(self, t, s, opts):
        d = np.diff(s[_in_range(self.where, t, opts)])
        # summed in order, as the kernel does (numpy's sum is pairwise), so that both give the same bits
        return float(np.sqrt(np.cumsum(d * d)[-1] / d.size)) if d.size else math.nan

    def start_code(self, k):
        return [f"raw[{k}] = s", f"raw[{k + 1}] = 1.0 if {_flag(self.where)} else 0.0", f"raw[{k + 2}] = 0.0"]

    def step_code(self, k):
        return [f"if {_flag(self.where)}:", f"    if raw[{k + 1}] > 0.0:", f"        du = s - raw[{k}]",
                f"        raw[{k + 2}] += du * du", f"    raw[{k + 1}] += 1.0", f"raw[{k}] = s"]  # fmt: skip

    def finish(self, raw, opts):
        m = raw[:, 1] - 1.0
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(m > 0, np.sqrt(raw[:, 2] / np.where(m > 0, m, 1.0)), math.nan)


@dataclass(frozen=True)
class ReversalRate(_Ranged):
    """How often s reverses, per unit time, over the range: the steps ds_k between consecutive samples both in
    the range whose sign is opposite to that of the last nonzero step before them (of the whole run: a step of
    0, a held or clipped u, neither reverses nor forgets the direction), over the time from the range's first
    sample to its last (NaN with fewer than two samples in it).  On u: the chatter rate."""

    where: str = "window"
    # the previous s, the sign of the last nonzero step, the samples in the range, the reversals in it, the
    # times of its first and last samples
    slots: ClassVar[int] = 6
    per_step: ClassVar[bool] = True

    def series(self, t, s, opts):
        w = _in_range(self.where, t, opts)
        tw = t[w]
        if tw.size < 2 or not tw[-1] > tw[0]:
            return math.nan
        sg = np.sign(np.diff(s))
        nonzero = sg != 0
        last = np.maximum.accumulate(np.where(nonzero, np.arange(sg.size), -1))  # the last nonzero step so far
        before = np.concatenate([[0.0], np.where(last[:-1] >= 0, sg[np.maximum(last[:-1], 0)], 0.0)])
        reversals = nonzero & (sg == -before) & w[1:] & w[:-1]
        return float(np.count_nonzero(reversals)) / float(tw[-1] - tw[0])

    def start_code(self, k):
        return [f"raw[{k}] = s", f"raw[{k + 1}] = 0.0", f"raw[{k + 2}] = 1.0 if {_flag(self.where)} else 0.0",
                f"raw[{k + 3}] = 0.0", f"raw[{k + 4}] = t", f"raw[{k + 5}] = t"]  # fmt: skip

    def step_code(self, k):
        f = _flag(self.where)
        return [f"du = s - raw[{k}]", f"raw[{k}] = s", "if du != 0.0:", "    sg = 1.0 if du > 0.0 else -1.0",
                f"    if {f} and raw[{k + 2}] > 0.0 and sg == -raw[{k + 1}]:", f"        raw[{k + 3}] += 1.0",
                f"    raw[{k + 1}] = sg", f"if {f}:", f"    if raw[{k + 2}] == 0.0:", f"        raw[{k + 4}] = t",
                f"    raw[{k + 5}] = t", f"    raw[{k + 2}] += 1.0"]  # fmt: skip

    def finish(self, raw, opts):
        span = raw[:, 5] - raw[:, 4]
        ok = (raw[:, 2] >= 2) & (span > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(ok, raw[:, 3] / np.where(ok, span, 1.0), math.nan)


# -- helpers on recorded signals ---------------------------------------------------------------


def stays_below_after(time: np.ndarray, y: np.ndarray, tol: float) -> float:
    """The first time after which |y| stays below ``tol`` (inf if it never does)."""
    above = np.flatnonzero(~(np.abs(y) < tol))
    if above.size == 0:
        return float(time[0])
    last = above[-1]
    return float(time[last + 1]) if last + 1 < time.size else math.inf


def largest_increase(v: np.ndarray) -> float:
    """max over t2 >= t1 of V(t2) - V(t1): how far V ever rose above an earlier value."""
    if v.size == 0:
        return math.nan
    return float(np.max(v - np.minimum.accumulate(v)))
