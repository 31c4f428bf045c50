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

import functools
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
from . import relative, verdicts
from .relative import Spec, derive, describe, divides, num, part, period, sampled_base
from .tables import csv_frame

__all__ = ["CONDITIONS", "Condition", "run_study", "METRICS", "scenario_conditions", "study_conditions"]

T_END = 30.0
METRICS = ["max_abs_e1_after", "rms_e1", "theta_tilde_final1", "theta_tilde_final_norm", "theta_hat_slope1",
           "max_abs_u_window", "max_abs_theta_hat1"]  # fmt: skip
METRICS += [m for m in verdicts.METRICS if m not in METRICS]  # the verdict's: saturation and chatter
OPTIONS = {"after": 15.0, "window_start": 20.0, "window_end": T_END}
BASIS = ["sign(x2)", "x1", "x2"]
THETA = [0.3, 0.1, 0.3]
SCAN = [0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0]
# a scenario's conditions: multiples of its Ts (the ts table, and the scan to divergence), of its noise, of its
# encoder's quantum, fractions of its current limit
TS_MULTIPLES = (1, 2, 5, 10)
SCAN_MULTIPLES = (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000)
NOISE_MULTIPLES = (1, 3, 10)
QUANTUM_MULTIPLES = (1, 4)
U_FRACTIONS = (1.0, 0.5, 0.25)
# a truth's friction as the other models: what a model lacks of the static parameters, and of LuGre's bristles
FS_OVER_FC, VS, SIGMA0, SIGMA1, DV, LUGRE_H = 1.5, 0.01, 1e5, 316.2, 1e-4, 1e-6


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
    hold_h: bool = False  # controller.ts swept at the scenario's plant step (its substeps scale with Ts)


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


def _multiples(ks) -> str:
    return " / ".join(f"{k:g}" for k in ks)


def _velocity(sens: dict) -> str:
    """How the controller obtains x2, in words."""
    v = sens.get("velocity", "measured")
    return {"measured": "measured", "difference": "from the backward difference",
            "filtered": f"from the filtered difference (tau = {sens.get('tau', 0):g} s)",
            "alpha-beta": f"from an alpha-beta filter (alpha = {sens.get('alpha', 0):g}, beta = "
                          f"{sens.get('beta', 0):g})"}[v]  # fmt: skip


def _truth_friction(sc: Scenario):
    """The truth's static friction parameters, the name of its model and its plant table without it; or None.

    A friction model gives them; a truth in the model class (a basis with sgn(x_n) and x_n) gives Fc and sigma2
    (with Fs = 1.5 Fc and vs = 0.01 assumed), its other basis functions staying as they are.
    """
    pl, table = sc.plant, part(sc, "plant")
    fr = pl.friction
    if fr is not None:
        table.pop("friction", None)
        static = {"Fc": fr.Fc, "Fs": getattr(fr, "Fs", num(FS_OVER_FC * fr.Fc)), "vs": getattr(fr, "vs", VS),
                  "sigma2": fr.sigma2}  # fmt: skip
        return static, fr.name, table, ""
    if not pl.has_basis or pl.n < 2:
        return None
    import sympy as sp

    v = pl.x[-1]
    sign = [i for i, phi in enumerate(pl.phi) if phi == sp.sign(v)]
    if not sign or not pl.theta[sign[0]] > 0:
        return None
    visc = [i for i, phi in enumerate(pl.phi) if phi == v][:1]
    gone = {sign[0], *visc}
    keep = [i for i in range(pl.r) if i not in gone]
    if keep:
        table["basis"] = [pl.basis[i] for i in keep]
        table["theta"] = [float(pl.theta[i]) for i in keep]
        if pl.names:
            table["names"] = [pl.names[i] for i in keep]
    else:
        for k in ("basis", "theta", "names"):
            table.pop(k, None)
    fc = float(pl.theta[sign[0]])
    static = {"Fc": fc, "Fs": num(FS_OVER_FC * fc), "vs": VS, "sigma2": float(pl.theta[visc[0]]) if visc else 0.0}
    return static, "coulomb", table, f"; Fs = {FS_OVER_FC:g} Fc and vs = {VS:g} assumed"


def _friction_conditions(sc: Scenario, base: Scenario, pre: str) -> list[Condition]:
    """The truth's friction as each other model, with the same static parameters and the compensator's model."""
    found = _truth_friction(sc)
    if found is None:
        return []
    static, own, table, assumed = found
    model = part(sc, "model") or {k: v for k, v in (("basis", list(sc.plant.basis)),
                                                   ("nominal", [float(t) for t in sc.plant.theta]),
                                                   ("constants", dict(sc.plant.constants) or None),
                                                   ("names", sc.plant.names)) if v is not None}  # fmt: skip
    fr, ctl = sc.plant.friction, base.realism.controller
    fc, fs, vs, s2 = static["Fc"], static["Fs"], static["vs"], static["sigma2"]
    shown = f"Fc = {fc:g}, Fs = {fs:g}, vs = {vs:g}, sigma2 = {s2:g}"
    kept = f"the compensator's model [{', '.join(model['basis'])}] kept"
    out = []
    models = (("coulomb", {"Fc": fc, "sigma2": s2}), ("stribeck", {"Fc": fc, "Fs": fs, "vs": vs, "sigma2": s2}),
              ("lugre", {"sigma0": SIGMA0, "sigma1": SIGMA1, "sigma2": s2, "Fc": fc, "Fs": fs, "vs": vs}),
              ("karnopp", {"Fc": fc, "Fs": fs, "dv": DV, "sigma2": s2}))  # fmt: skip
    for name, table_of in models:
        if name == own or (name == "lugre" and not (fc > 0 and fs > 0)):
            continue
        changes = {"plant": {**table, "friction": {"model": name, **table_of}}, "model": model}
        extra = ""
        if name == "lugre":
            h = min(ctl.h, LUGRE_H)
            m = math.ceil(ctl.ts / h * (1 - 1e-9))
            changes["controller"] = {**part(base, "controller"), "substeps": m}
            extra = f", sigma0 = {SIGMA0:g} at h = {ctl.ts / m:.3g} s"
        elif name == "karnopp":
            extra = f", stick band dv = {DV:g}"
        title = (f"{pre}the truth's friction as {name} instead of {own}, with its static parameters ({shown}{extra}"
                 f"{assumed}), {kept}")  # fmt: skip
        if fr is not None:
            title = title.replace(f"instead of {own}", f"instead of the scenario's {own}")
        out.append(Condition(name, title, derive(base, changes), {"plant.friction.Fc": [fc]}))
    return out


def scenario_conditions(sc: Scenario, seeds: int = 20) -> list[Condition]:
    """The conditions of the study relative to a scenario, in the order of its report.

    ``scenario`` is the scenario as given; each other condition changes one thing of it (a continuous scenario
    is first sampled at Ts = 1 ms with h <= min(0.1 ms, its dt): :func:`adaptcomp.studies.relative.sampled_base`):

    * ``ts``: Ts x 1, 2, 5, 10 at the scenario's plant step (its substeps times the multiple); a continuous
      scenario: Ts = 1, 5, 10, 20 ms with the 1 ms substeps;
    * ``noise-x1``, ``noise-x3``, ``noise-x10``: its noise times 1, 3 and 10 over the seeds (mean +- std);
      without noise, velocity noise of 1e-3 and 1e-2 (``noise-1e-3``, ``noise-1e-2``);
    * ``encoder``: its quantum of x1 and 4 times it, with its velocity estimator; without an encoder,
      q = 1e-4 and (when x2 is measured) its backward difference;
    * ``saturation``: |u| <= its u_max times 1, 0.5 and 0.25; without a limit, 3 and 1.5;
    * ``coulomb``, ``stribeck``, ``lugre``, ``karnopp``: the truth's friction as each other model with its
      static parameters (Fc, Fs, vs, sigma2; LuGre's bristles sigma0 = 1e5 at h <= 1 us), the compensator's
      model kept;
    * ``scan``: Ts x 1 .. 1000 (those that divide the run, with 10 samples at least) at the scenario's plant
      step: the coarsest before divergence.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    seeds : int
        The seeds of the noise conditions.

    Returns
    -------
    list of Condition
    """
    base, added = sampled_base(sc)
    pre = f"{added}, " if added else ""
    ctl = base.realism.controller
    span = sc.simulation.t_end - sc.simulation.t0
    out = [Condition("scenario", f"the scenario as given ({describe(sc)})", sc, {"plant.x0[0]": [float(sc.x0[0])]})]
    if added:  # today's periods, with the 1 ms substeps
        periods = [t for t in (1e-3, 5e-3, 1e-2, 2e-2) if divides(span, t)]
        out.append(Condition("ts", f"sampled-data control, Ts = {' / '.join(f'{t * 1e3:g}' for t in periods)} ms "
                             f"(ZOH, {ctl.substeps} RK4 substeps)", base, {"controller.ts": periods},
                             by="controller.ts"))  # fmt: skip
        scan = [t for t in SCAN if divides(span, t) and t <= span / 10]
        scan_title = f"the coarsest Ts before divergence ({ctl.substeps} substeps)"
    else:
        ks = [k for k in TS_MULTIPLES if divides(span, k * ctl.ts)]
        out.append(Condition("ts", f"Ts = {_multiples(ks)} × the scenario's {period(ctl.ts)} at its plant step h = "
                             f"{ctl.h:.3g} s (substeps × the multiple)", base,
                             {"controller.ts": [num(k * ctl.ts) for k in ks]}, by="controller.ts",
                             hold_h=True))  # fmt: skip
        scan = [num(k * ctl.ts) for k in SCAN_MULTIPLES if divides(span, k * ctl.ts) and k * ctl.ts <= span / 10]
        scan_title = (f"the coarsest Ts before divergence, Ts = 1 .. {scan[-1] / ctl.ts if scan else 1:g} × the "
                      f"scenario's at h = {ctl.h:.3g} s")  # fmt: skip
    for name, what, table in relative.noise_levels(base, NOISE_MULTIPLES):
        out.append(Condition(name, f"{pre}{what} ({seeds} seeds)", derive(base, {"sensors": table}),
                             {"sensors.seed": list(range(seeds))}, seeds=True))  # fmt: skip
    sens = part(base, "sensors")
    q = (sens.get("quantize") or {}).get("x1")
    if q:
        out.append(Condition("encoder", f"encoder q = {_multiples(QUANTUM_MULTIPLES)} × the scenario's {q:.3g}, "
                             f"velocity {_velocity(sens)}", base,
                             {"sensors.quantize.x1": [num(k * q) for k in QUANTUM_MULTIPLES]},
                             by="sensors.quantize.x1"))  # fmt: skip
    else:
        enc = {**sens, "quantize": {**(sens.get("quantize") or {}), "x1": 1e-4}}
        if sc.plant.n >= 2 and enc.get("velocity", "measured") == "measured":
            enc["velocity"] = "difference"
            if enc.get("noise"):  # x2 is computed from y1 now: its noise comes from x1's
                enc["noise"] = [v if i != 1 else 0.0 for i, v in enumerate(enc["noise"])]
        out.append(Condition("encoder", f"{pre}encoder q = 1e-4 (the scenario has none), velocity {_velocity(enc)}",
                             derive(base, {"sensors": enc}), {"sensors.seed": [0]}))  # fmt: skip
    act = part(base, "actuator")
    u = act.get("u_max")
    if u:
        out.append(Condition("saturation", f"|u| <= {_multiples(U_FRACTIONS)} × the scenario's {u:g}", base,
                             {"actuator.u_max": [num(f * u) for f in U_FRACTIONS]}, by="actuator.u_max"))  # fmt: skip
    else:
        out.append(Condition("saturation", f"{pre}|u| <= 3 and |u| <= 1.5 (the scenario has no limit)",
                             derive(base, {"actuator": {**act, "u_max": 3.0}}), {"actuator.u_max": [3.0, 1.5]},
                             by="actuator.u_max"))  # fmt: skip
    out += _friction_conditions(sc, base, pre)
    if scan:
        out.append(Condition("scan", scan_title, base, {"controller.ts": scan}, by="controller.ts", hold_h=not added))
    return out


def _paper_base() -> Scenario:
    """The study's scenario of the paper's case (the ``ideal`` condition): what a study file changes by default."""
    return _scenario("ideal")


@functools.lru_cache(maxsize=4)
def study_conditions(spec: Spec) -> list[Condition]:
    """The conditions a study runs: the paper's, a scenario's (:func:`scenario_conditions`) or a study file's.

    Parameters
    ----------
    spec : adaptcomp.studies.relative.Spec
        The scenario (None: the paper's case), the study file, the laws and the seeds.

    Returns
    -------
    list of Condition
    """
    sc = spec.scenario()
    if spec.study is not None:
        base = sc if sc is not None else _paper_base()
        return [Condition(e["name"], e["title"], e["scenario"], e["axes"], by=e["by"], seeds=e["seeds"],
                          hold_h=e["hold_h"])
                for e in relative.read_study(spec.study, base, seeds=spec.seeds,
                                             laws=list(spec.laws) if spec.laws else None)]  # fmt: skip
    if sc is None:
        return conditions(spec.seeds)
    return scenario_conditions(sc, spec.seeds)


def law_labels(spec: Spec) -> list[str]:
    """The labels of the laws a study may run (``--laws`` chooses among them)."""
    sc = spec.scenario()
    return list(laws()) if sc is None else [s.label for s in sc.laws]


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
