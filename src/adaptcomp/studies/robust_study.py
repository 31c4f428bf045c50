"""The shipped drift study (``adaptcomp robust``): the drift of the paper's laws, and its cures.

The case study's plant (x2' = u - 0.3 sgn x2 - 0.1 x1 - 0.3 x2, k = [10, 5]) under a 1 kHz
sampled-data controller, for the gradient, sg and Huang laws, each without and with each
robust modification of :mod:`adaptcomp.laws.robust` (sigma, e, projection, dead zone):

* ``noise-*``: regulation (x1d = 0 from rest) with Gaussian velocity noise sigma2 = 1e-3 and
  1e-2, 300 s and 1500 s, over 20 seeds: there is no excitation, and the Coulomb estimate
  drifts at first at -Gamma P_22 sigma2 sqrt(2/pi) per second (``docs/math.md``);
* ``saturation``: tracking cos t with |u| <= 1.2 while the reference needs 1.25 (infeasible);
* ``tracking``: cos t, no noise, no limit: the price of each modification when nothing is wrong.

Every number comes from the batched kernel; the figures (theta_hat1(t) of every variant of a
law on one axis, log time) from its decimated trace of seed 0.

``adaptcomp robust SCENARIO`` studies the laws of any scenario (those that take the modifications
get their variants) under conditions set relative to it (:func:`scenario_conditions`): regulation
with its noise and 10 times it, tracking under fractions of its current limit, and the scenario as
given; ``--study FILE`` runs conditions of one's own (:mod:`adaptcomp.studies.relative`).
"""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np

from .._io import write_text
from . import relative, verdicts
from .relative import Spec
from .robust_conditions import (  # the conditions live there; their names stay importable from here
    CONDITIONS,
    METRICS,
    SETTINGS,
    THETA,
    VARIANTS,
    Condition,
    _scenario,
    conditions,
    law_labels,
    scenario_conditions,
    study_conditions,
)
from .tables import csv_frame

__all__ = [
    "VARIANTS",
    "run_study",
    "conditions",
    "CONDITIONS",
    "scenario_conditions",
    "study_conditions",
    "law_labels",
    "METRICS",
    "Condition",
]


def _fmt(v) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3g}"


def _row(label: str, g, seeds: bool) -> str:
    ok = g[g["status"] == "ok"]
    div = g[g["status"] != "ok"]
    when = ""
    if len(div):
        times = div["status"].str.extract(r"t = ([0-9.e+-]+)")[0].astype(float)
        when = f" (t = {times.min():.4g}-{times.max():.4g})" if len(div) > 1 else f" (t = {times.iloc[0]:.4g})"
    cells = [label, f"{len(div)}/{len(g)}{when}", verdicts.group_verdict(g)]
    for c in ("theta_hat_final1", "theta_hat_slope1", "max_abs_u_tail", "max_abs_e1_after", "theta_tilde_final_norm"):
        if len(ok) == 0:
            cells.append("-")
        elif seeds and len(ok) > 1:
            cells.append(f"{_fmt(ok[c].mean())} ± {_fmt(ok[c].std(ddof=1))}")
        else:
            cells.append(_fmt(ok[c].iloc[0]))
    return "| " + " | ".join(cells) + " |"


HEAD = ["| variant | diverged | verdict | theta_hat1(T) | slope of theta_hat1 [1/s] | max abs u, last 10 s | "
        "max abs e1 | abs theta_tilde(T) |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip


def _head(cond: Condition) -> list[str]:
    """The head of a condition's table (the tail it reads max |u| over, from its metric options)."""
    if cond.base is None:
        return HEAD
    from ..kernel.metrics import resolve_options

    sim = cond.base.simulation
    tail = sim.t_end - resolve_options(sim.t0, sim.t_end, **cond.base.metrics)["tail_start"]
    return [HEAD[0].replace("last 10 s", f"last {tail:.3g} s"), HEAD[1]]


def _figure(cond: Condition, traces: dict, out: Path, laws: list[str] | None = None) -> Path:
    from matplotlib.figure import Figure

    from .plots import save

    laws = laws or list(SETTINGS)
    theta1 = THETA[0] if cond.base is None else float(cond.base.law_plant.theta[0])
    fig = Figure(figsize=(4 * len(laws), 4), layout="constrained")
    axes = fig.subplots(1, len(laws), sharey=False, squeeze=False)[0]
    for ax, law in zip(axes, laws):
        for label, (t, th) in traces.items():
            if label != law and not label.startswith(f"{law} + "):
                continue
            keep = t > 0
            ax.semilogx(t[keep], th[keep], lw=0.9, label=label)
        ax.axhline(theta1, color="k", lw=0.5, ls=":")
        ax.set_yscale("symlog", linthresh=0.1)  # the drifted estimates and the cured ones on one axis
        ax.set_title(law, fontsize=10)
        ax.set_xlabel("t [s] (log)")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("theta_hat1 (Coulomb; true 0.3), symlog" if cond.base is None
                       else f"theta_hat1 (nominal {theta1:g}), symlog")  # fmt: skip
    fig.suptitle(cond.title + (" (seed 0)" if cond.seeds > 1 else ""), fontsize=10)
    return save(fig, out / "figures" / cond.name)[0]


def run_condition(cond: Condition, out: Path, progress=None, laws: list[str] | None = None) -> tuple:
    """One condition: every law's variants; its table rows, its figure, its frame and its seconds.

    ``laws`` chooses the laws by label (all by default).
    """
    import pandas as pd

    tic = time.perf_counter()
    frames, traces = [], {}
    labels = list(SETTINGS) if cond.base is None else [s.label for s in cond.base.laws]
    labels = [w for w in labels if not laws or w in laws]
    dt = 1e-3 if cond.base is None else cond.base.simulation.dt  # a sampled run's step is Ts
    every = max(1, int(cond.t_end / dt) // 3000)
    axes = cond.sweep_axes
    for law in labels:
        sc = _scenario(cond, law)
        first = {k: v[:1] for k, v in axes.items()}
        one = relative.sweep_held(sc, first, hold_h=cond.hold_h, metrics=METRICS, trace_every=every, progress=False)
        for label, tr in one.attrs["trace"].items():
            cols = tr["columns"]
            data = tr["data"][0]
            t = np.arange(data.shape[0]) * every * dt
            keep = np.isfinite(data[:, cols.index("theta_hat1")])
            status = one.loc[one["law"] == label, "status"].iloc[0]
            if status != "ok":  # the trace ends where the run did (the rest of its rows are unwritten)
                found = re.search(r"t = ([0-9.e+-]+)", status)
                keep &= t < (float(found.group(1)) if found else 0.0)
            traces[label] = (t[keep], data[keep, cols.index("theta_hat1")])
        if any(len(v) > 1 for v in axes.values()):
            df = relative.sweep_held(sc, axes, hold_h=cond.hold_h, metrics=METRICS, progress=False)
        else:
            df = one.copy()
        df.attrs = {}
        frames.append(df)
        if progress:
            progress(f"  {cond.name}, {law}: {len(df)} runs")
    table = pd.concat(frames, ignore_index=True)
    table.insert(0, "condition", cond.name)
    lines = [f"## {cond.name}: {cond.title}", "", *_head(cond)]
    if cond.by:
        short = cond.by.split(".")[-1]
        lines += [_row(f"{label}, {short} = {v:g}", g, cond.seeds > 1)
                  for (label, v), g in table.groupby(["law", cond.by], sort=False)]  # fmt: skip
    else:
        lines += [_row(label, g, cond.seeds > 1) for label, g in table.groupby("law", sort=False)]
    fig = _figure(cond, traces, out, labels)
    lines += ["", f"![{cond.name}](figures/{fig.name})", ""]
    return table, lines, time.perf_counter() - tic


def _study_head(spec: Spec, conds: list[Condition], runs: int, seconds: float) -> list[str]:
    """The report's opening for a scenario or a study file: what was run, with which settings."""
    base = conds[0].base if conds else None
    sc = spec.scenario()
    what = f"the scenario {sc.name} ({sc.file})" if sc is not None else "the case study of Yoo & Yang (2005)"
    settings = conds[0].settings if conds else {}
    chosen = [w for w in settings if not spec.laws or w in spec.laws]

    def show(v):
        return "[" + ", ".join(show(x) for x in v) + "]" if isinstance(v, (list, tuple)) else f"{v:g}"

    mods = "; ".join(f"{law}: " + ", ".join(f"{k} = {show(v)}" for k, v in settings[law].items()) for law in chosen)
    source = (f"the conditions of the study file {spec.study}" if spec.study else
              "conditions set relative to the scenario: regulation with its noise, tracking under its current limit "
              "and the scenario as given")  # fmt: skip
    theta1 = float(base.law_plant.theta[0]) if base is not None else THETA[0]
    return ["# The drift study", "",
            f"The laws of {what} under {source} (`adaptcomp robust`; `docs/robust.md` reads it). Each law that "
            f"takes them without and with each modification: {mods or '(none of the laws takes them)'}. "
            f"theta_hat1(T) is the estimate of theta_1 at the end (nominal {theta1:g}); its slope is the least-squares "
            "slope over the metrics' window; max |e1| is over t >= the metrics' `after`. Rows over seeds are mean ± "
            "std.", "", f"{runs} runs in {seconds:.1f} s.", ""]  # fmt: skip


def run_study(out: Path, *, seeds: int = 20, only: list[str] | None = None, progress=print, scenario=None,
              study=None, laws=None) -> dict:  # fmt: skip
    """Run the study; write robust.md, robust.csv and a figure per condition under ``out``.

    ``scenario`` (a Scenario, a file or a shipped name; None: the paper's case) sets the conditions relative to
    it, ``study`` (a study file) gives them instead, and ``laws`` chooses laws by label.
    """
    import pandas as pd

    tic = time.perf_counter()
    spec = Spec.of(scenario, study=study, seeds=seeds)
    chosen = relative.select_laws(law_labels(spec), laws)
    if chosen is not None:
        spec = Spec(text=spec.text, file=spec.file, study=spec.study, laws=tuple(chosen), seeds=seeds)
    conds = study_conditions(spec)
    out.mkdir(parents=True, exist_ok=True)
    frames, report, timings = [], [], {}
    for cond in conds:
        if only and cond.name not in only:
            continue
        table, lines, sec = run_condition(cond, out, progress, chosen)
        frames.append(table)
        report += lines
        timings[cond.name] = sec
        if progress:
            progress(f"{cond.name}: {len(table)} runs in {sec:.1f} s")
    table = pd.concat(frames, ignore_index=True)
    seconds = time.perf_counter() - tic
    if spec.text is None and spec.study is None:
        settings = "; ".join(f"{law}: " + ", ".join(f"{k} = {v}" for k, v in s.items())
                             for law, s in SETTINGS.items() if not chosen or law in chosen)  # fmt: skip
        head = ["# The drift study", "",
                "The case study's plant at Ts = 1 ms (`adaptcomp robust`; `docs/robust.md` reads it). Each law "
                "(gradient and sg with Gamma = 120, Huang with q = 1) without and with each modification: "
                f"{settings}. theta_hat1(T) is the Coulomb estimate at the end (true 0.3); its slope is the "
                "least-squares slope over [100, 300] s ([30, 60] s when tracking for 60 s); max |e1| is over the "
                "run (after 100 s when tracking under saturation, after 30 s when tracking). Noise rows are "
                "mean ± std over the seeds.", "", f"{len(table)} runs in {seconds:.1f} s.", ""]  # fmt: skip
    else:
        head = _study_head(spec, conds, len(table), seconds)
    files = [write_text(out / "robust.md", "\n".join(head + report) + "\n")]
    csv_frame(table).to_csv(out / "robust.csv", index=False)
    files.append(out / "robust.csv")
    return {"table": table, "seconds": seconds, "files": files, "timings": timings}
