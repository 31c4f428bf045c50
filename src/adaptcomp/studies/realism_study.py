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

``adaptcomp realism SCENARIO`` runs the laws of any scenario under conditions set relative to it
(:func:`scenario_conditions`): its Ts and multiples of it, its noise and multiples, its encoder,
fractions of its current limit, and its truth's friction as the other models with the same static
parameters; ``--study FILE`` runs conditions of one's own (:mod:`adaptcomp.studies.relative`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .._io import write_text
from ..files.scenario import Scenario
from . import relative, verdicts
from .realism_conditions import (  # the conditions live there; their names stay importable from here
    CONDITIONS,
    METRICS,
    OPTIONS,
    SCAN,
    Condition,
    _paper_base,
    conditions,
    law_labels,
    scenario_conditions,
    study_conditions,
)
from .relative import Spec
from .tables import csv_frame

__all__ = [
    "CONDITIONS",
    "Condition",
    "run_study",
    "METRICS",
    "scenario_conditions",
    "study_conditions",
    "conditions",
    "law_labels",
    "SCAN",
]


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
    ts = cond.scenario.simulation.dt  # a sampled run's step is Ts
    t_end = cond.scenario.simulation.t_end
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
            keep = np.isfinite(data[:, 0]) & (t <= t_end + 1e-9)
            name = label if not cond.by else f"{label}, {cond.by.split('.')[-1]} = {rows[cond.by].iloc[pick]:g}"
            style = {"lw": 0.8, "ls": "-" if k == 0 else "--", "label": name}
            if label in colors:
                style["color"] = colors[label]
            (line,) = ax1.plot(t[keep], data[keep, cols.index("e1")], **style)
            colors[label] = line.get_color()
            if "theta_hat1" in cols:
                ax2.plot(t[keep], data[keep, cols.index("theta_hat1")], **style)
    law_plant = cond.scenario.law_plant
    ax2.axhline(law_plant.theta[0], color="k", lw=0.5, ls=":")
    ax1.set_ylabel("e1 = x1 - x1d")
    ax2.set_ylabel(f"theta_hat1 ({_first_name(law_plant)})")
    ax2.set_xlabel("t [s]")
    ax1.legend(fontsize=8, ncols=4)
    ax1.set_title(cond.title + (" (seed 0)" if cond.seeds else ""), fontsize=10)
    return save(fig, out / "figures" / cond.name)


def _first_name(plant) -> str:
    """What theta_1 is, for an axis: "Coulomb" for sgn(x_n), its name, or phi_1's formula."""
    if plant.basis[0].replace(" ", "") == f"sign(x{plant.n})":
        return "Coulomb"
    return plant.names[0] if plant.names else f"the coefficient of {plant.basis[0]}"


def _scan(df, after: float = OPTIONS["after"]) -> list[str]:
    """The coarsest Ts before divergence, per law."""
    lines = [f"| law | coarsest Ts that does not diverge | first Ts that diverges | max abs e1 after {after:g} s at "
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
        none = f"none up to {_fmt(g['controller.ts'].max())} s"
        lines.append(f"| {label} | {_fmt(coarse)} s | {_fmt(first_bad) + ' s' if len(bad) else none} "
                     f"| {_fmt(e.iloc[0]) if len(e) else '-'} |")  # fmt: skip
    return lines


# conditions that share compiled kernels run in one process, one after the other
GROUPS = [["lugre"], ["noise-1e-3", "noise-1e-2"], ["ts", "scan"], ["ideal"], ["encoder"], ["saturation"],
          ["stribeck"]]  # fmt: skip


def _groups(conds: list[Condition]) -> list[list[str]]:
    """The conditions of a scenario's study in groups that share kernels, the most work first."""
    family: dict[str, list[Condition]] = {}
    for c in conds:
        key = "noise" if c.name.startswith("noise-") else "ts" if c.name in ("ts", "scan") else c.name
        family.setdefault(key, []).append(c)

    def work(c: Condition) -> float:  # RK4 steps of the plant
        sim, ctl = c.scenario.simulation, c.scenario.realism.controller
        runs = math.prod(len(v) if isinstance(v, list) else 1 for v in c.axes.values())
        return runs * sim.nsteps * (ctl.substeps if ctl is not None else 1)

    groups = sorted(family.values(), key=lambda g: -sum(work(c) for c in g))
    return [[c.name for c in g] for g in groups]


def run_conditions(names: list[str], spec: Spec, out: Path) -> list[tuple]:
    """Several conditions in order (see :func:`run_condition`)."""
    return [run_condition(name, spec, out) for name in names]


def run_condition(name: str, spec: Spec | int, out: Path) -> tuple:
    """One condition: its sweep, its table (markdown lines) and its figure; (name, table, lines, seconds).

    ``spec`` is the study's (an int: the paper's case with that many seeds).
    """
    if not isinstance(spec, Spec):
        spec = Spec(seeds=spec)
    cond = next(c for c in study_conditions(spec) if c.name == name)
    t0 = time.perf_counter()
    every = max(1, int(round(0.02 / (cond.scenario.simulation.dt))))
    scan = cond.name == "scan" and cond.by == "controller.ts"
    df = relative.sweep_held(cond.scenario, cond.axes, hold_h=cond.hold_h, laws=list(spec.laws) if spec.laws else None,
                             metrics=METRICS, trace_every=0 if scan else every, progress=False)  # fmt: skip
    df.attrs["trace_every"] = every
    lines = [f"## {cond.name}: {cond.title}", ""]
    if scan:
        lines += _scan(df, _options(cond.scenario)["after"]) + [""]
    else:
        lines += _table(cond, df) + [""]
        figs = _figure(cond, df, out)
        lines += [f"![{cond.name}](figures/{figs[0].name})", ""]
    df.insert(0, "condition", cond.name)
    plain = df.copy()
    plain.attrs = {}  # the traces stay out of the table (and out of the pickle to the parent)
    return name, plain, lines, time.perf_counter() - t0


def _options(sc: Scenario) -> dict:
    """The scenario's metric options, its defaults filled in."""
    from ..kernel.metrics import resolve_options

    return resolve_options(sc.simulation.t0, sc.simulation.t_end, **sc.metrics)


def _head(spec: Spec, conds: list[Condition], runs: int, seconds: float) -> list[str]:
    """The report's opening: what was run, and how to read its metrics."""
    sc = spec.scenario()
    if sc is None and spec.study is None:
        return ["# The realism study", "",
                "The case study of Yoo & Yang (2005), 30 s, one condition at a time (`adaptcomp realism`; "
                "`docs/realism.md` reads it). Metrics: max |e1| over t >= 15 s, RMS e1 and max |u| over "
                "[20, 30] s, |theta_tilde| at 30 s against [0.3, 0.1, 0.3], the least-squares slope of "
                "theta_hat1 over [20, 30] s (drift, per s), max |theta_hat1| over the run. e1 is the true "
                "error at the sample instants. Noise rows are mean ± std over the seeds.", "",
                f"{runs} runs in {seconds:.1f} s.", ""]  # fmt: skip
    base = sc if sc is not None else _paper_base()
    o = _options(base)
    what = f"the scenario {base.name} ({base.file})" if sc is not None else "the case study of Yoo & Yang (2005)"
    source = (f"the conditions of the study file {spec.study}" if spec.study else
              "one condition at a time, each set relative to the scenario: its Ts, noise, encoder, current limit "
              "and friction")  # fmt: skip
    laws_run = ", ".join(spec.laws) if spec.laws else ", ".join(s.label for s in base.laws)
    nominal = "[" + ", ".join(f"{v:g}" for v in base.law_plant.theta) + "]"
    t_end = base.simulation.t_end
    return ["# The realism study", "",
            f"The laws {laws_run} of {what}, {t_end:g} s, under {source} (`adaptcomp realism`; `docs/realism.md` "
            f"reads it). Metrics: max |e1| over t >= {o['after']:g} s, RMS e1 and max |u| over "
            f"[{o['window_start']:g}, {o['window_end']:g}] s, |theta_tilde| at {t_end:g} s against the model's "
            f"nominal {nominal}, the least-squares slope of theta_hat1 over [{o['window_start']:g}, "
            f"{o['window_end']:g}] s (drift, per s), max |theta_hat1| over the run. e1 is the true error at the "
            "sample instants. Rows over seeds are mean ± std.", "",
            f"{runs} runs in {seconds:.1f} s.", ""]  # fmt: skip


def run_study(out: Path, *, seeds: int = 20, only: list[str] | None = None, jobs: int = 2, progress=print,
              scenario=None, study=None, laws=None) -> dict:  # fmt: skip
    """Run the study; write realism.md, realism.csv and the figures under ``out``.

    ``jobs`` processes run the conditions side by side (each compiles its own kernels the first
    time, which is most of a first run); ``jobs = 1`` runs them in this process. ``scenario`` (a
    Scenario, a file or a shipped name; None: the paper's case) sets the conditions relative to it,
    ``study`` (a study file) gives them instead, and ``laws`` chooses laws by label.
    """
    import pandas as pd

    tic = time.perf_counter()
    spec = Spec.of(scenario, study=study, seeds=seeds)
    chosen = relative.select_laws(law_labels(spec), laws)
    if chosen is not None:
        spec = Spec(text=spec.text, file=spec.file, study=spec.study, laws=tuple(chosen), seeds=seeds)
    conds = study_conditions(spec)
    out.mkdir(parents=True, exist_ok=True)
    names = [c.name for c in conds if not only or c.name in only]
    paper = spec.text is None and spec.study is None
    done: dict[str, tuple] = {}
    if jobs > 1 and len(names) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        groups = [[c for c in g if c in names] for g in (GROUPS if paper else _groups(conds))]  # the longest first
        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            futures = [pool.submit(run_conditions, g, spec, out) for g in groups if g]
            for f in as_completed(futures):
                for name, df, lines, sec in f.result():
                    done[name] = (df, lines, sec)
                    if progress:
                        progress(f"  {name}: {len(df)} runs in {sec:.1f} s")
    else:
        for c in names:
            name, df, lines, sec = run_condition(c, spec, out)
            done[name] = (df, lines, sec)
            if progress:
                progress(f"  {name}: {len(df)} runs in {sec:.1f} s")
    frames = [done[c][0] for c in names]
    report = [line for c in names for line in done[c][1]]
    timings = {c: done[c][2] for c in names}
    table = pd.concat(frames, ignore_index=True)
    seconds = time.perf_counter() - tic
    head = _head(spec, conds, len(table), seconds)
    files = [write_text(out / "realism.md", "\n".join(head + report) + "\n")]
    csv_frame(table).to_csv(out / "realism.csv", index=False)
    files.append(out / "realism.csv")
    return {"table": table, "seconds": seconds, "files": files, "timings": timings}
