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
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._io import write_text
from ..files.scenario import Scenario
from ..laws import Gradient, Huang, SpeedGradient
from ..parts.actuator import Actuator
from ..parts.control import LinearizingControl
from ..parts.plant import Plant
from ..parts.reference import Reference
from ..parts.sampled import Sampled
from ..parts.sensors import Sensors
from . import verdicts
from .tables import csv_frame

__all__ = ["VARIANTS", "run_study", "conditions", "CONDITIONS"]

BASIS = ["sign(x2)", "x1", "x2"]
THETA = [0.3, 0.1, 0.3]
BOX = [0.0, 1.0]  # holds the true theta
#: the settings of each modification, chosen from the noise level (docs/robust.md says how)
SETTINGS = {
    "gradient": {"sigma": 0.01, "e_mod": 10.0, "projection": BOX, "dead_zone": 3e-3},
    "sg": {"sigma": 0.01, "e_mod": 10.0, "projection": BOX, "dead_zone": 3e-3},
    "huang": {"sigma": 0.1, "e_mod": 10.0, "projection": BOX, "dead_zone": 3e-3},
}
MODS = ["none", "sigma", "e_mod", "projection", "dead_zone"]
METRICS = ["theta_hat_final1", "theta_hat_slope1", "max_abs_u_tail", "max_abs_e1_after", "theta_tilde_final_norm",
           "max_abs_theta_hat1"]  # fmt: skip
METRICS += [m for m in verdicts.METRICS if m not in METRICS]  # the verdict's: saturation and chatter


def _law(name: str, mod: str):
    extra = {} if mod == "none" else {mod: SETTINGS[name][mod]}
    if name == "gradient":
        return Gradient(gamma=120.0, **extra)
    if name == "sg":
        return SpeedGradient(gamma=120.0, gamma_p=1.0, **extra)
    return Huang(q="1", **extra)


def variants(law: str) -> dict:
    """The variants of one law, by label (``sg``, ``sg + sigma``, ...)."""
    return {law if m == "none" else f"{law} + {m}": _law(law, m) for m in MODS}


VARIANTS = [label for law in SETTINGS for label in variants(law)]


@dataclass
class Condition:
    name: str
    title: str
    amplitude: float  # x1d = A cos t: 0 is regulation; one formula, so every condition shares the kernels
    x0: list
    t_end: float
    noise: float
    u_max: float
    seeds: int
    metrics: dict


def conditions(seeds: int = 20) -> list[Condition]:
    """The conditions of the study, in the order of its report."""
    out = []
    for t_end in (300.0, 1500.0):
        for noise in (1e-3, 1e-2):
            level = "1e-3" if noise == 1e-3 else "1e-2"
            out.append(Condition(f"noise-{level}-{t_end:g}s", f"regulation, velocity noise sigma2 = {noise:g}, "
                                 f"{t_end:g} s ({seeds} seeds)", 0.0, [0.0, 0.0], t_end, noise, 1e6, seeds,
                                 {"after": 0.0, "window_start": 100.0, "window_end": 300.0,
                                  "tail_start": t_end - 10.0}))  # fmt: skip
    out.append(Condition("saturation", "tracking cos t with |u| <= 1.2 (it needs 1.25), 300 s", 1.0, [0.5, 0.0],
                         300.0, 0.0, 1.2, 1, {"after": 100.0, "window_start": 100.0, "window_end": 300.0,
                                              "tail_start": 290.0}))  # fmt: skip
    out.append(Condition("tracking", "tracking cos t, no noise, no limit: the price of each modification, 60 s",
                         1.0, [0.5, 0.0], 60.0, 0.0, 1e6, 1,
                         {"after": 30.0, "window_start": 30.0, "window_end": 60.0, "tail_start": 50.0}))  # fmt: skip
    return out


CONDITIONS = [c.name for c in conditions(2)]


def _scenario(cond: Condition, law: str) -> Scenario:
    """One law's variants under a condition: one structure per variant, one sweep."""
    return Scenario.build(Plant(2, BASIS, THETA), LinearizingControl(gains=[10.0, 5.0]), variants(law),
                          Reference("A*cos(t)", constants={"A": cond.amplitude}), cond.x0,
                          simulation={"t_end": cond.t_end, "dt": 1e-3},
                          metrics=cond.metrics, name=f"robust-{cond.name}-{law}", controller=Sampled(ts=1e-3),
                          sensors=Sensors(noise=[0.0, cond.noise]), actuator=Actuator(u_max=cond.u_max))  # fmt: skip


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


def _figure(cond: Condition, traces: dict, out: Path) -> Path:
    from matplotlib.figure import Figure

    from .plots import save

    fig = Figure(figsize=(12, 4), layout="constrained")
    axes = fig.subplots(1, 3, sharey=False)
    for ax, law in zip(axes, SETTINGS):
        for label, (t, th) in traces.items():
            if label.split(" + ")[0] != law:
                continue
            keep = t > 0
            ax.semilogx(t[keep], th[keep], lw=0.9, label=label)
        ax.axhline(THETA[0], color="k", lw=0.5, ls=":")
        ax.set_yscale("symlog", linthresh=0.1)  # the drifted estimates and the cured ones on one axis
        ax.set_title(law, fontsize=10)
        ax.set_xlabel("t [s] (log)")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("theta_hat1 (Coulomb; true 0.3), symlog")
    fig.suptitle(cond.title + (" (seed 0)" if cond.seeds > 1 else ""), fontsize=10)
    return save(fig, out / "figures" / cond.name)[0]


def run_condition(cond: Condition, out: Path, progress=None) -> tuple:
    """One condition: every law's variants; its table rows, its figure, its frame and its seconds."""
    import pandas as pd

    from ..sweep import sweep

    tic = time.perf_counter()
    frames, traces = [], {}
    every = max(1, int(cond.t_end / 1e-3) // 3000)
    for law in SETTINGS:
        sc = _scenario(cond, law)
        one = sweep(sc, {"sensors.seed": [0]}, metrics=METRICS, trace_every=every, progress=False)
        for label, tr in one.attrs["trace"].items():
            cols = tr["columns"]
            data = tr["data"][0]
            t = np.arange(data.shape[0]) * every * 1e-3
            keep = np.isfinite(data[:, cols.index("theta_hat1")])
            status = one.loc[one["law"] == label, "status"].iloc[0]
            if status != "ok":  # the trace ends where the run did (the rest of its rows are unwritten)
                found = re.search(r"t = ([0-9.e+-]+)", status)
                keep &= t < (float(found.group(1)) if found else 0.0)
            traces[label] = (t[keep], data[keep, cols.index("theta_hat1")])
        if cond.seeds > 1:
            df = sweep(sc, {"sensors.seed": list(range(cond.seeds))}, metrics=METRICS, progress=False)
        else:
            df = one.copy()
        df.attrs = {}
        frames.append(df)
        if progress:
            progress(f"  {cond.name}, {law}: {len(df)} runs")
    table = pd.concat(frames, ignore_index=True)
    table.insert(0, "condition", cond.name)
    lines = [f"## {cond.name}: {cond.title}", "", *HEAD]
    lines += [_row(label, g, cond.seeds > 1) for label, g in table.groupby("law", sort=False)]
    fig = _figure(cond, traces, out)
    lines += ["", f"![{cond.name}](figures/{fig.name})", ""]
    return table, lines, time.perf_counter() - tic


def run_study(out: Path, *, seeds: int = 20, only: list[str] | None = None, progress=print) -> dict:
    """Run the study; write robust.md, robust.csv and a figure per condition under ``out``."""
    import pandas as pd

    tic = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    frames, report, timings = [], [], {}
    for cond in conditions(seeds):
        if only and cond.name not in only:
            continue
        table, lines, sec = run_condition(cond, out, progress)
        frames.append(table)
        report += lines
        timings[cond.name] = sec
        if progress:
            progress(f"{cond.name}: {len(table)} runs in {sec:.1f} s")
    table = pd.concat(frames, ignore_index=True)
    seconds = time.perf_counter() - tic
    settings = "; ".join(f"{law}: " + ", ".join(f"{k} = {v}" for k, v in s.items()) for law, s in SETTINGS.items())
    head = ["# The drift study", "",
            "The case study's plant at Ts = 1 ms (`adaptcomp robust`; `docs/robust.md` reads it). Each law "
            "(gradient and sg with Gamma = 120, Huang with q = 1) without and with each modification: "
            f"{settings}. theta_hat1(T) is the Coulomb estimate at the end (true 0.3); its slope is the "
            "least-squares slope over [100, 300] s ([30, 60] s when tracking for 60 s); max |e1| is over the "
            "run (after 100 s when tracking under saturation, after 30 s when tracking). Noise rows are "
            "mean ± std over the seeds.", "", f"{len(table)} runs in {seconds:.1f} s.", ""]  # fmt: skip
    files = [write_text(out / "robust.md", "\n".join(head + report) + "\n")]
    csv_frame(table).to_csv(out / "robust.csv", index=False)
    files.append(out / "robust.csv")
    return {"table": table, "seconds": seconds, "files": files, "timings": timings}
