"""The verdict of a run that sees the actuator: "ok", "diverged", "saturated 45 %", "chattering".

A loop can track well on paper and still be useless on a drive: u pinned at its limit
(a bang-bang loop), or reversing every sample with large steps (chatter, from an encoder's
counts through a difference, or from a law that switches).  ``compare``, ``realism`` and
``robust`` print this verdict beside their numbers, from the metrics of the window
([window_start, window_end], the steady state by default) and the thresholds of
``[metrics]`` (:data:`adaptcomp.kernel.accumulators.OPTIONS`, ``docs/math.md``):

* **saturated x %**: ``saturated_fraction_window`` >= ``saturated_warn`` (1 % by default);
* **chattering**: ``chatter_rate_window`` >= ``chatter_warn`` (20 reversals of u per second)
  and ``rms_du_window`` >= ``chatter_du`` x ``max_abs_u_window`` (steps of 10 % of max |u|), so
  that a fast but tiny reversal (sensor noise through a small gain) is not called chatter;
* **diverged**: the run did not end "ok"; **ok**: none of these.

Both findings can hold at once ("saturated 45 %, chattering").  A metric that is NaN (no sample
in the window, or ``record_every`` > 1 for the step metrics of a recorded run) decides nothing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ..kernel.accumulators import OPTIONS

__all__ = ["METRICS", "THRESHOLDS", "thresholds", "verdict", "group_verdict"]

#: the metrics a verdict reads (a study that has them computed can give its verdict)
METRICS = ["saturated_fraction_window", "chatter_rate_window", "rms_du_window", "max_abs_u_window"]
#: the [metrics] options it compares them with
THRESHOLDS = ("saturated_warn", "chatter_warn", "chatter_du")


def thresholds(opts: Mapping | None = None) -> dict[str, float]:
    """The thresholds of ``opts`` (the options of a scenario's ``[metrics]``, or a row of metrics with its
    options), the defaults of :data:`OPTIONS` for those it does not give."""
    opts = opts or {}
    return {k: float(opts[k]) if opts.get(k) is not None else float(OPTIONS[k].default) for k in THRESHOLDS}


def _number(row: Mapping, key: str) -> float:
    v = row.get(key, math.nan)
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def verdict(row: Mapping, opts: Mapping | None = None, *, status: str = "ok") -> str:
    """The verdict of one run from its metrics (``row``: :data:`METRICS` at least) and the thresholds of
    ``opts`` (by default those ``row`` holds, as :meth:`adaptcomp.Result.metrics` returns them)."""
    if status != "ok":
        return "diverged"
    th = thresholds(row if opts is None else opts)
    found = []
    sat = _number(row, "saturated_fraction_window")
    if sat >= th["saturated_warn"]:
        found.append(f"saturated {100 * sat:.3g} %")
    rate, du, peak = (_number(row, k) for k in ("chatter_rate_window", "rms_du_window", "max_abs_u_window"))
    if rate >= th["chatter_warn"] and du > 0 and du >= th["chatter_du"] * peak:
        found.append("chattering")
    return ", ".join(found) or "ok"


def group_verdict(rows, opts: Mapping | None = None) -> str:
    """The verdict of several runs of one condition (seeds, a table's group: a pandas frame with a ``status``
    column and :data:`METRICS`): "diverged" if every run did, else the verdict of the mean metrics of the runs
    that ended "ok", with "(k of N diverged)" when some did not."""
    ok = rows[rows["status"] == "ok"]
    if len(ok) == 0:
        return "diverged"
    mean = {k: float(ok[k].mean()) if k in ok else math.nan for k in METRICS}
    text = verdict(mean, opts if opts is not None else {})
    return text if len(ok) == len(rows) else f"{text} ({len(rows) - len(ok)} of {len(rows)} diverged)"
