"""The shipped realism study (``adaptcomp realism``): the paper's laws on a real servo's troubles.

The case study of Yoo & Yang (2005) (x1' = x2, x2' = u - 0.3 sgn(x2) - 0.1 x1 - 0.3 x2,
x1d = cos t, k = [10, 5]), 30 s, for each law of the paper on the case study's basis
(uncompensated, Huang with q = 1 and the proposed sg law with Gamma = 120, as in the paper's
figures) under one condition at a time:

* ``ideal``: the paper's loop (continuous time, dt = 1 ms);
* ``ts``: a sampled-data controller at Ts = 1, 5, 10, 20 ms (ZOH, 10 RK4 substeps);
* ``noise``: Ts = 1 ms and Gaussian velocity noise of sigma = 1e-3 and 1e-2 (20 seeds: mean +- std);
* ``encoder``: Ts = 1 ms, x1 quantized to q = 1e-4 and x2 from its backward difference;
* ``saturation``: Ts = 1 ms and |u| <= 3 or <= 1.5;
* ``stribeck``, ``lugre``: Ts = 1 ms and a truth outside the model class (Stribeck, or LuGre at
  h = 1 us), compensated with the same basis [sgn(x2), x1, x2] (nominal [0.3, 0.1, 0.3]);
* ``scan``: the coarsest Ts before divergence, over Ts = 1 ms .. 1 s.

Every number is computed by the batched kernel (:func:`adaptcomp.sweep`), the curves from its
decimated trace; the output is ``realism.md`` (the tables), ``realism.csv`` (every run) and
one figure per condition.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import write_text
from ..files.scenario import Scenario
from ..laws import Huang, NoCompensation, SpeedGradient
from ..parts import friction
from ..parts.actuator import Actuator
from ..parts.control import LinearizingControl
from ..parts.model import Model
from ..parts.plant import Plant
from ..parts.reference import Reference
from ..parts.sampled import Sampled
from ..parts.sensors import Sensors
from . import verdicts
from .tables import csv_frame

__all__ = ["CONDITIONS", "Condition", "run_study", "METRICS"]

T_END = 30.0
METRICS = ["max_abs_e1_after", "rms_e1", "theta_tilde_final1", "theta_tilde_final_norm", "theta_hat_slope1",
           "max_abs_u_window", "max_abs_theta_hat1"]  # fmt: skip
METRICS += [m for m in verdicts.METRICS if m not in METRICS]  # the verdict's: saturation and chatter
OPTIONS = {"after": 15.0, "window_start": 20.0, "window_end": T_END}
BASIS = ["sign(x2)", "x1", "x2"]
THETA = [0.3, 0.1, 0.3]
SCAN = [0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0]


def laws() -> dict:
    """The laws of the study, by label."""
    return {"uncompensated": NoCompensation(), "Huang": Huang(q="1"), "proposed (sg)": SpeedGradient(gamma=120.0)}


@dataclass
class Condition:
    """One condition: a scenario, the axes swept over it, and how to read the table."""

    name: str
    title: str
    scenario: Scenario
    axes: dict
    by: str | None = None  # the axis the table groups by (None: one row per law)
    seeds: bool = False  # the axis is a seed: mean +- std over it
    notes: list[str] = field(default_factory=list)


def _scenario(name: str, *, plant=None, sampled: Sampled | None = None, **parts) -> Scenario:
    plant = plant or Plant(2, BASIS, THETA)
    model = parts.pop("model", None)
    return Scenario.build(plant, LinearizingControl(gains=[10.0, 5.0]), laws(), Reference("cos(t)"), [0.5, 0.0],
                          simulation={"t_end": T_END, "dt": 1e-3}, metrics=OPTIONS, name=name, model=model,
                          controller=sampled, **parts)  # fmt: skip


def conditions(seeds: int = 20) -> list[Condition]:
    """The conditions of the study, in the order of its report."""
    ts1 = Sampled(ts=1e-3, substeps=10)
    stribeck = Plant(2, friction=friction.Stribeck(Fc=0.3, Fs=0.45, vs=0.01, sigma2=0.3), forces=["0.1*x1"])
    lugre = Plant(2, friction=friction.LuGre(sigma0=1e5, sigma1=316.2, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.01),
                  forces=["0.1*x1"])  # fmt: skip
    model = Model(BASIS, THETA, names=["Coulomb [N]", "spring [N/m]", "viscous [N s/m]"])
    seed_axis = {"sensors.seed": list(range(seeds))}
    return [
        Condition("ideal", "the paper's loop (continuous, dt = 1 ms)", _scenario("ideal"), {"plant.theta[0]": [0.3]}),
        Condition("ts", "sampled-data control, Ts = 1 / 5 / 10 / 20 ms (ZOH, 10 RK4 substeps)",
                  _scenario("ts", sampled=ts1), {"controller.ts": [1e-3, 5e-3, 1e-2, 2e-2]}, by="controller.ts"),
        Condition("noise-1e-3", f"Ts = 1 ms, velocity noise sigma = 1e-3 ({seeds} seeds)",
                  _scenario("noise-1e-3", sampled=ts1, sensors=Sensors(noise=[0.0, 1e-3])), seed_axis, seeds=True),
        Condition("noise-1e-2", f"Ts = 1 ms, velocity noise sigma = 1e-2 ({seeds} seeds)",
                  _scenario("noise-1e-2", sampled=ts1, sensors=Sensors(noise=[0.0, 1e-2])), seed_axis, seeds=True),
        Condition("encoder", "Ts = 1 ms, encoder q = 1e-4, velocity from the backward difference",
                  _scenario("encoder", sampled=ts1, sensors=Sensors(quantize={"x1": 1e-4}, velocity="difference")),
                  {"sensors.seed": [0]}),
        Condition("saturation", "Ts = 1 ms, |u| <= 3 and |u| <= 1.5",
                  _scenario("saturation", sampled=ts1, actuator=Actuator(u_max=3.0)),
                  {"actuator.u_max": [3.0, 1.5]}, by="actuator.u_max"),
        Condition("stribeck", "Ts = 1 ms, a Stribeck plant (Fs = 0.45, vs = 0.01) and a spring, model [sgn, x1, x2]",
                  _scenario("stribeck", plant=stribeck, sampled=ts1, model=model), {"plant.friction.Fc": [0.3]}),
        Condition("lugre", "Ts = 1 ms, a LuGre plant (sigma0 = 1e5) at h = 1 us, model [sgn, x1, x2]",
                  _scenario("lugre", plant=lugre, sampled=Sampled(ts=1e-3, substeps=1000), model=model),
                  {"plant.friction.Fc": [0.3]}),
        Condition("scan", "the coarsest Ts before divergence (10 substeps)", _scenario("scan", sampled=ts1),
                  {"controller.ts": SCAN}, by="controller.ts"),
    ]  # fmt: skip


CONDITIONS = [c.name for c in conditions(1)]


def _fmt(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.3g}"


def _table(cond: Condition, df) -> list[str]:
    """The rows of a condition's table (markdown), grouped by law and the swept axis."""
    cols = ["max_abs_e1_after", "rms_e1", "theta_tilde_final_norm", "theta_hat_slope1", "max_abs_u_window",
            "max_abs_theta_hat1"]  # fmt: skip
    head = ["law"] + ([cond.by] if cond.by else []) + ["diverged", "verdict"] + cols
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    keys = [cond.by] if cond.by else []
    for (label, *rest), g in df.groupby(["law", *keys], sort=False):
        ok = g[g["status"] == "ok"]
        div = len(g) - len(ok)
        first = "" if div == 0 else " (t = " + g.loc[g["status"] != "ok", "status"].str.extract(
            r"t = ([0-9.e+-]+)")[0].iloc[0] + ")"  # fmt: skip
        cells = [label, *[_fmt(v) for v in rest], f"{div}/{len(g)}{first}"]
        cells.append(verdicts.group_verdict(g, cond.scenario.metrics))
        for c in cols:
            if len(ok) == 0:
                cells.append("-")
            elif cond.seeds:
                cells.append(f"{_fmt(ok[c].mean())} ± {_fmt(ok[c].std(ddof=1) if len(ok) > 1 else 0.0)}")
            else:
                cells.append(_fmt(ok[c].iloc[0]))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _figure(cond: Condition, df, out: Path) -> list[Path]:
    """e1(t) and theta_hat1(t) of each law (the first point of the condition), from the decimated trace."""
    from matplotlib.figure import Figure

    from .plots import save

    fig = Figure(figsize=(9, 6), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    traces = df.attrs.get("trace", {})
    every = df.attrs.get("trace_every", 1)
    ts = cond.scenario.simulation.dt
    colors = {}
    for label, tr in traces.items():
        cols = tr["columns"]
        rows = df[df["law"] == label]
        if rows.empty:
            continue
        # the first point solid; with a swept axis, its last (the harshest) dashed
        picks = [0] if not cond.by else [0, len(rows) - 1]
        for k, pick in enumerate(picks):
            first = int(np.flatnonzero(tr["run"] == rows["run"].iloc[pick])[0])
            data = tr["data"][first]
            step = ts * every
            if cond.by == "controller.ts":
                step = float(rows[cond.by].iloc[pick]) * every
            t = np.arange(data.shape[0]) * step
            keep = np.isfinite(data[:, 0]) & (t <= T_END + 1e-9)
            name = label if not cond.by else f"{label}, {cond.by.split('.')[-1]} = {rows[cond.by].iloc[pick]:g}"
            style = {"lw": 0.8, "ls": "-" if k == 0 else "--", "label": name}
            if label in colors:
                style["color"] = colors[label]
            (line,) = ax1.plot(t[keep], data[keep, cols.index("e1")], **style)
            colors[label] = line.get_color()
            if "theta_hat1" in cols:
                ax2.plot(t[keep], data[keep, cols.index("theta_hat1")], **style)
    ax2.axhline(THETA[0], color="k", lw=0.5, ls=":")
    ax1.set_ylabel("e1 = x1 - x1d")
    ax2.set_ylabel("theta_hat1 (Coulomb)")
    ax2.set_xlabel("t [s]")
    ax1.legend(fontsize=8, ncols=4)
    ax1.set_title(cond.title + (" (seed 0)" if cond.seeds else ""), fontsize=10)
    return save(fig, out / "figures" / cond.name)


def _scan(df) -> list[str]:
    """The coarsest Ts before divergence, per law."""
    lines = ["| law | coarsest Ts that does not diverge | first Ts that diverges | max abs e1 after 15 s at "
             "the coarsest |", "|---|---|---|---|"]  # fmt: skip
    for label, g in df.groupby("law", sort=False):
        g = g.sort_values("controller.ts")
        ok = g[g["status"] == "ok"]
        bad = g[g["status"] != "ok"]
        coarse = ok["controller.ts"].max() if len(ok) else math.nan
        first_bad = bad["controller.ts"].min() if len(bad) else math.nan
        # the coarsest before the first divergence (a law may survive a coarser Ts by luck)
        below = ok[ok["controller.ts"] < first_bad] if len(bad) else ok
        coarse = below["controller.ts"].max() if len(below) else math.nan
        e = below.loc[below["controller.ts"] == coarse, "max_abs_e1_after"]
        lines.append(f"| {label} | {_fmt(coarse)} s | {_fmt(first_bad) + ' s' if len(bad) else 'none up to 1 s'} "
                     f"| {_fmt(e.iloc[0]) if len(e) else '-'} |")  # fmt: skip
    return lines


# conditions that share compiled kernels run in one process, one after the other
GROUPS = [["lugre"], ["noise-1e-3", "noise-1e-2"], ["ts", "scan"], ["ideal"], ["encoder"], ["saturation"],
          ["stribeck"]]  # fmt: skip


def run_conditions(names: list[str], seeds: int, out: Path) -> list[tuple]:
    """Several conditions in order (see :func:`run_condition`)."""
    return [run_condition(name, seeds, out) for name in names]


def run_condition(name: str, seeds: int, out: Path) -> tuple:
    """One condition: its sweep, its table (markdown lines) and its figure; (name, table, lines, seconds)."""
    from ..sweep import sweep

    cond = next(c for c in conditions(seeds) if c.name == name)
    t0 = time.perf_counter()
    every = max(1, int(round(0.02 / (cond.scenario.simulation.dt))))
    df = sweep(cond.scenario, cond.axes, metrics=METRICS, trace_every=0 if cond.name == "scan" else every,
               progress=False)  # fmt: skip
    df.attrs["trace_every"] = every
    lines = [f"## {cond.name}: {cond.title}", ""]
    if cond.name == "scan":
        lines += _scan(df) + [""]
    else:
        lines += _table(cond, df) + [""]
        figs = _figure(cond, df, out)
        lines += [f"![{cond.name}](figures/{figs[0].name})", ""]
    df.insert(0, "condition", cond.name)
    plain = df.copy()
    plain.attrs = {}  # the traces stay out of the table (and out of the pickle to the parent)
    return name, plain, lines, time.perf_counter() - t0


def run_study(out: Path, *, seeds: int = 20, only: list[str] | None = None, jobs: int = 2, progress=print) -> dict:
    """Run the study; write realism.md, realism.csv and the figures under ``out``.

    ``jobs`` processes run the conditions side by side (each compiles its own kernels the first
    time, which is most of a first run); ``jobs = 1`` runs them in this process.
    """
    import pandas as pd

    tic = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    names = [c for c in CONDITIONS if not only or c in only]
    done: dict[str, tuple] = {}
    if jobs > 1 and len(names) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        groups = [[c for c in g if c in names] for g in GROUPS]  # the longest first
        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            futures = [pool.submit(run_conditions, g, seeds, out) for g in groups if g]
            for f in as_completed(futures):
                for name, df, lines, sec in f.result():
                    done[name] = (df, lines, sec)
                    if progress:
                        progress(f"  {name}: {len(df)} runs in {sec:.1f} s")
    else:
        for c in names:
            name, df, lines, sec = run_condition(c, seeds, out)
            done[name] = (df, lines, sec)
            if progress:
                progress(f"  {name}: {len(df)} runs in {sec:.1f} s")
    frames = [done[c][0] for c in names]
    report = [line for c in names for line in done[c][1]]
    timings = {c: done[c][2] for c in names}
    table = pd.concat(frames, ignore_index=True)
    seconds = time.perf_counter() - tic
    head = ["# The realism study", "",
            "The case study of Yoo & Yang (2005), 30 s, one condition at a time (`adaptcomp realism`; "
            "`docs/realism.md` reads it). Metrics: max |e1| over t >= 15 s, RMS e1 and max |u| over "
            "[20, 30] s, |theta_tilde| at 30 s against [0.3, 0.1, 0.3], the least-squares slope of "
            "theta_hat1 over [20, 30] s (drift, per s), max |theta_hat1| over the run. e1 is the true "
            "error at the sample instants. Noise rows are mean ± std over the seeds.", "",
            f"{len(table)} runs in {seconds:.1f} s.", ""]  # fmt: skip
    files = [write_text(out / "realism.md", "\n".join(head + report) + "\n")]
    csv_frame(table).to_csv(out / "realism.csv", index=False)
    files.append(out / "realism.csv")
    return {"table": table, "seconds": seconds, "files": files, "timings": timings}
