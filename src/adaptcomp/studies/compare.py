"""Compare every law of a scenario: one ranked table, the behaviour of each estimate, two figures.

The behaviour of an estimate is read from the last quarter of the run, [0.75 T, T]:

* **converges**: every |theta_tilde_i| stays below ``conv_tol`` x |theta_i| there
  (5 % by default; ``conv_tol`` x 1 where theta_i = 0);
* **converging**: it does not converge yet, but its error shrinks: over each of the four
  sixteenths of the run that make up the window, the largest |theta_tilde| / |theta| (norms)
  is below that of the one before, and the last is at least 10 % below the first;
* **stalls**: neither, and every estimate that is off moves (max - min) by less than 10 %
  of its remaining error there: it has all but stopped away from theta;
* **wanders**: none of these: it is still moving without settling.

The verdict of a run says whether the actuator could follow it: "ok", "diverged",
"saturated x %" or "chattering" (:mod:`adaptcomp.studies.verdicts`, thresholds in ``[metrics]``).
The metric columns are :data:`COLUMNS` unless chosen (``adaptcomp compare --metrics a,b,c``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._io import write_text
from ..files.result import Result
from .tables import fmt, markdown, write_csv
from .verdicts import METRICS as VERDICT_METRICS
from .verdicts import verdict

COLUMNS = [
    "iae_e1",
    "max_abs_e1_after",
    "theta_conv_time",
    "theta_tilde_final_norm",
    "control_effort",
    "V_max_increase",
]
LOWER_IS_BETTER = set(COLUMNS)


def behaviour(res: Result, *, conv_tol: float = 0.05, stall_frac: float = 0.10) -> tuple[str, dict]:
    """'converges', 'converging', 'stalls' or 'wanders', and the numbers that decide it."""
    T0, T1 = res.time[0], res.time[-1]
    w = res.time >= T0 + 0.75 * (T1 - T0) - 1e-12
    scale = np.where(np.abs(res.theta) > 0, np.abs(res.theta), 1.0)
    tt = np.abs(res.theta_tilde[w])
    worst = tt.max(axis=0) / scale
    moved = np.ptp(res.theta_hat[w], axis=0)
    final = np.abs(res.theta_tilde[-1])
    sg = np.sign(res.x[w, -1])
    sg = sg[sg != 0]
    nums = {
        "window_start": float(res.time[w][0]),
        "xn_sign_changes_in_window": int(np.sum(sg[1:] != sg[:-1])),
        "max_rel_error_in_window": float(worst.max()),
        "largest_move_in_window": float(moved.max()),
        "final_abs_error": float(final.max()),
    }
    if res.status != "ok":
        return "diverged", nums
    if np.all(worst < conv_tol):
        return "converges", nums
    norm = np.linalg.norm(res.theta_tilde[w], axis=1) / max(float(np.linalg.norm(res.theta)), 1e-300)
    peaks = [float(part.max()) for part in np.array_split(norm, 4) if part.size]
    nums["error_peaks_in_window"] = peaks
    if len(peaks) == 4 and all(b < a for a, b in zip(peaks, peaks[1:])) and peaks[-1] <= (1 - stall_frac) * peaks[0]:
        return "converging", nums
    off = worst >= conv_tol
    if np.all(moved[off] < stall_frac * final[off]):
        return "stalls", nums
    return "wanders", nums


def table(results: list[Result], metric_opts: dict, *, by: str = "iae_e1", columns: list[str] | None = None
          ) -> list[dict]:  # fmt: skip
    """One row per run, ranked by ``by`` (ascending; NaN and diverged runs last): its verdict, its estimate's
    behaviour, the metrics of ``columns`` (:data:`COLUMNS` by default) and those the verdict reads."""
    rows = []
    for res in results:
        m = res.metrics(**metric_opts)
        kind, nums = behaviour(res)
        rows.append(
            {
                "label": res.label,
                "law": res.law,
                "status": res.status,
                "verdict": verdict(m, status=res.status),
                "estimate": kind,
                **{c: m[c] for c in [*(columns or COLUMNS), *VERDICT_METRICS]},
                **nums,
            }
        )

    def key(r):
        v = r[by]
        bad = r["status"] != "ok" or (isinstance(v, float) and math.isnan(v))
        return (bad, v if not bad else 0.0)

    rows.sort(key=key)
    for i, r in enumerate(rows):
        r["rank"] = i + 1
    return rows


def head(columns: list[str] | None = None) -> list[str]:
    """The printed columns of the table (comparison.md and the terminal)."""
    return ["rank", "label", "law", "verdict", "estimate"] + list(columns or COLUMNS) + ["xn_sign_changes_in_window"]


HEAD = head()


def write(rows: list[dict], out: Path, columns: list[str] | None = None) -> list[Path]:
    """comparison.csv (every number) and comparison.md (the printed columns) in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    columns = list(columns or COLUMNS)
    keys = (
        ["rank", "label", "law", "status", "verdict", "estimate"]
        + columns
        + [m for m in VERDICT_METRICS if m not in columns]
        + [
            "window_start",
            "xn_sign_changes_in_window",
            "max_rel_error_in_window",
            "largest_move_in_window",
            "final_abs_error",
        ]
    )
    write_csv(out / "comparison.csv", rows, keys)
    printed = head(columns)
    md = markdown(printed, [[fmt(r[k]) for k in printed] for r in rows])
    write_text(out / "comparison.md", "\n".join(md) + "\n")
    return [out / "comparison.csv", out / "comparison.md"]
