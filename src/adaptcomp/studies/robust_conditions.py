"""The drift study's conditions: the paper's (the default) and those relative to a user's scenario or a study
file, with the robust variants of each law and their settings.  :mod:`adaptcomp.studies.robust_study` runs
them and writes the report."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from ..files.scenario import Scenario
from ..laws import Gradient, Huang, SpeedGradient
from ..parts.actuator import Actuator
from ..parts.control import LinearizingControl
from ..parts.plant import Plant
from ..parts.reference import Reference
from ..parts.sampled import Sampled
from ..parts.sensors import Sensors
from . import relative, verdicts
from .relative import Spec, derive, num, part, sampled_base

BASIS = ["sign(x2)", "x1", "x2"]
THETA = [0.3, 0.1, 0.3]
BOX = [0.0, 1.0]  # holds the true theta
#: the settings of each modification, chosen from the noise level (docs/robust.md says how)
SETTINGS = {
    "gradient": {"sigma": 0.01, "e_mod": 10.0, "projection": BOX, "dead_zone": 3e-3, "anti_windup": True},
    "sg": {"sigma": 0.01, "e_mod": 10.0, "projection": BOX, "dead_zone": 3e-3, "anti_windup": True},
    "huang": {"sigma": 0.1, "e_mod": 10.0, "projection": BOX, "dead_zone": 3e-3},
}
MODS = ["none", "sigma", "e_mod", "projection", "dead_zone"]
#: the saturation conditions' modifications: anti-windup too, for the laws that take it (gradient, sg)
SATURATION_MODS = [*MODS, "anti_windup"]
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


def variants(law: str, mods: list[str] = MODS) -> dict:
    """The variants of one law, by label (``sg``, ``sg + sigma``, ...): as given and with each of ``mods`` it takes."""
    return {law if m == "none" else f"{law} + {m}": _law(law, m) for m in mods if m == "none" or m in SETTINGS[law]}


VARIANTS = [label for law in SETTINGS for label in variants(law)]


@dataclass
class Condition:
    """One condition: the paper's loop as its numbers set it, or (``base``) a scenario whose laws' variants run."""

    name: str
    title: str
    amplitude: float  # x1d = A cos t: 0 is regulation; one formula, so every condition shares the kernels
    x0: list
    t_end: float
    noise: float
    u_max: float
    seeds: int
    metrics: dict
    base: Scenario | None = None  # a scenario's condition: the scenario, its laws made into their variants
    axes: dict | None = None  # what the sweep varies (None: sensors.seed over the seeds)
    by: str | None = None  # the axis the table groups by
    hold_h: bool = False  # controller.ts swept at the scenario's plant step
    settings: dict = field(default_factory=dict)  # a scenario's condition: each modification's setting, by law label
    mods: list = field(default_factory=lambda: list(MODS))  # the modifications each law runs with (those it takes)

    @property
    def sweep_axes(self) -> dict:
        return self.axes if self.axes is not None else {"sensors.seed": list(range(self.seeds))}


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
                                              "tail_start": 290.0}, mods=SATURATION_MODS))  # fmt: skip
    out.append(Condition("tracking", "tracking cos t, no noise, no limit: the price of each modification, 60 s",
                         1.0, [0.5, 0.0], 60.0, 0.0, 1e6, 1,
                         {"after": 30.0, "window_start": 30.0, "window_end": 60.0, "tail_start": 50.0}))  # fmt: skip
    return out


CONDITIONS = [c.name for c in conditions(2)]

# a scenario's conditions: regulation for its span and 5 times it (300 s and 1500 s in the paper's case), at its
# noise and 10 times it; tracking under fractions of its current limit (without one: of 96 % of what the
# tracking needs, as 1.2 is of 1.25 in the paper's case)
REGULATION_SPANS = (1, 5)
NOISE_MULTIPLES = (1, 10)
U_FRACTIONS = (1.0, 0.5, 0.25)
NEED = 0.96
DEAD_ZONE = 3.0  # the dead zone, in spreads of s from the velocity noise (P_n2 sigma_v)


def takes_modifications(law) -> bool:
    """Whether a law takes the robust modifications (the gradient, sg and Huang laws)."""
    from ..laws.robust import SETTINGS as MODIFICATIONS

    return set(MODIFICATIONS) <= set(type(law).setting_names())


def mod_settings(sc: Scenario, spread: float) -> dict[str, dict]:
    """Each modification's setting for each law of a scenario that takes them (docs/robust.md, "How to choose").

    sigma = 0.01 (Huang: 0.1) and nu = 10, as in the paper's case; the box [0, 3 theta_i] (or [3 theta_i, 0]; [-1, 1]
    for theta_i = 0) around the model's nominal theta, holding the law's theta_hat0; the dead zone d = 3 P_n2
    sigma_v, with sigma_v the spread of the velocity the controller computes (``spread``).
    """
    nominal = np.asarray(sc.law_plant.theta, dtype=float)
    P = sc.control.P(sc.plant.n)
    p = abs(float(P[-1, 1])) if sc.plant.n >= 2 else abs(float(P[0, 0]))
    out = {}
    for spec in sc.laws:
        if not takes_modifications(spec.law):
            continue
        box = np.array([num(3.0 * v) for v in nominal])
        lo = np.where(nominal > 0, 0.0, np.where(nominal < 0, box, -1.0))
        hi = np.where(nominal > 0, box, np.where(nominal < 0, 0.0, 1.0))
        th0 = getattr(spec.law, "theta_hat0", None)
        if th0 is not None:
            lo, hi = np.minimum(lo, th0), np.maximum(hi, th0)
        sigma = SETTINGS["huang" if spec.law.name == "huang" else "sg"]["sigma"]
        out[spec.label] = {"sigma": sigma, "e_mod": 10.0, "projection": [lo.tolist(), hi.tolist()],
                           "dead_zone": float(f"{DEAD_ZONE * p * spread:.3g}")}  # fmt: skip
        if "anti_windup" in type(spec.law).setting_names():
            out[spec.label]["anti_windup"] = True
    return out


def scenario_variants(sc: Scenario, label: str, settings: dict, mods: list[str] = MODS) -> dict:
    """The variants of one law of a scenario, by label: as given, and with each of ``mods`` it takes added
    (``sg + sigma``); a law that takes none is itself only."""
    law = next(s.law for s in sc.laws if s.label == label)
    if label not in settings:
        return {label: law}
    params = law.get_params()
    return {label if m == "none" else f"{label} + {m}": law if m == "none" else
            type(law)(**{**params, m: settings[label][m]}) for m in mods
            if m == "none" or m in settings[label]}  # fmt: skip


def _spread(sc: Scenario) -> float:
    """The largest spread of the velocity the controller computes over a scenario's noise levels."""
    base, _ = sampled_base(sc)
    ts, n = base.realism.controller.ts, sc.plant.n
    return max(relative.velocity_spread(t, ts, n) for _, _, t in relative.noise_levels(base, NOISE_MULTIPLES))


def _need(sc: Scenario, label: str) -> tuple[float, str]:
    """The largest |u| the scenario's tracking needs over its metrics' window, and what it is.

    A formula x1d(t): the model's own answer, max |x1d^(n) + theta^T phi(x1d, ..., x1d^(n-1))| with its nominal
    theta (1.25 for cos t in the paper's case). A reference model: the largest |u| of the law's run (no limit).
    """
    import sympy as sp

    from ..expr import TIME
    from ..kernel.metrics import resolve_options

    sim, ref, lp, n = sc.simulation, sc.reference, sc.law_plant, sc.plant.n
    o = resolve_options(sim.t0, sim.t_end, **sc.metrics)
    if hasattr(ref, "derivatives"):
        d = ref.derivatives(n)
        values = {c: float(ref.constants[k]) for k, c in ref.constant_symbols.items()}
        values.update({c: float(lp.constants[k]) for k, c in lp.constant_symbols.items()})
        expr = d[n] + sum(float(th) * phi for th, phi in zip(lp.theta, lp.phi))
        expr = expr.subs({x: d[i] for i, x in enumerate(lp.x)}).subs(values)
        times = np.linspace(o["window_start"], o["window_end"], 2001)
        with np.errstate(all="ignore"):
            u = np.broadcast_to(np.asarray(sp.lambdify(TIME, expr, "numpy")(times), dtype=float), times.shape)
        return float(np.nanmax(np.abs(u))), "the reference needs with the model's nominal theta"
    from ..sweep import sweep

    df = sweep(sc, {"plant.x0[0]": [float(sc.x0[0])]}, laws=[label], metrics=["max_abs_u_window"], progress=False)
    return float(df["max_abs_u_window"].iloc[0]), f"{label}'s tracking needs"


def _condition(name: str, title: str, sc: Scenario, axes: dict, settings: dict, **kw) -> Condition:
    seeds = axes.get("sensors.seed")
    return Condition(name, title, 0.0, list(sc.x0), sc.simulation.t_end, 0.0, 0.0,
                     len(seeds) if isinstance(seeds, list) else 1, dict(sc.metrics), base=sc, axes=axes,
                     settings=settings, **kw)  # fmt: skip


def scenario_conditions(sc: Scenario, seeds: int = 20, laws: list[str] | None = None) -> list[Condition]:
    """The conditions of the study relative to a scenario, in the order of its report.

    Each changes one thing of the scenario (a continuous scenario is first sampled at Ts = 1 ms:
    :func:`adaptcomp.studies.relative.sampled_base`), and runs each law without and with each modification
    (:func:`mod_settings`):

    * ``noise-x1-Ts``, ``noise-x10-Ts`` (T = the scenario's span and 5 times it): regulation (x1d = 0 from rest)
      with its noise and 10 times it, over the seeds; without noise, velocity noise of 1e-3 and 1e-2
      (``noise-1e-3-Ts``, ...); the metrics' window is [T/3, T] of the shorter span, the tail its last 1/30;
    * ``saturation``: its tracking with |u| <= its u_max times 1, 0.5 and 0.25 (without a limit, of 96 % of the
      largest |u| the reference needs over the window with the model's nominal theta, :func:`_need`);
    * ``scenario``: the scenario as given, the price of each modification (over the seeds if it has noise).

    Parameters
    ----------
    sc : Scenario
        The scenario.
    seeds : int
        The seeds of the noise conditions.
    laws : list of str, optional
        The laws chosen, by label (the first sets the need of a scenario without a current limit).

    Returns
    -------
    list of Condition
    """
    base, added = sampled_base(sc)
    pre = f"{added}, " if added else ""
    n, t0 = sc.plant.n, sc.simulation.t0
    span = sc.simulation.t_end - t0
    settings = mod_settings(base, _spread(sc))
    plant, sim = part(base, "plant"), part(base, "simulation")
    seed_axis = {"sensors.seed": list(range(seeds))}
    out = []
    for k in REGULATION_SPANS:
        T = k * span
        metrics = {"after": t0, "window_start": num(t0 + span / 3), "window_end": t0 + span,
                   "tail_start": num(t0 + T - span / 30)}  # fmt: skip
        for tag, what, table in relative.noise_levels(base, NOISE_MULTIPLES):
            changes = {"reference": {"x1d": "0"}, "plant": {**plant, "x0": [0.0] * n},
                       "simulation": {**sim, "t_end": t0 + T}, "sensors": table, "metrics": metrics}  # fmt: skip
            csc = derive(base, changes)
            out.append(_condition(f"{tag}-{T:g}s", f"{pre}regulation (x1d = 0 from rest), {what}, {T:g} s ({seeds} "
                                  "seeds)", csc, seed_axis, settings))  # fmt: skip
    act = part(base, "actuator")
    u = act.get("u_max")
    fractions = " / ".join(f"{f:g}" for f in U_FRACTIONS)
    if u:
        out.append(_condition("saturation", f"{pre}tracking with |u| <= {fractions} × the scenario's {u:g}", base,
                              {"actuator.u_max": [num(f * u) for f in U_FRACTIONS]}, settings,
                              by="actuator.u_max", mods=SATURATION_MODS))  # fmt: skip
    else:
        need, what = _need(base, (laws or [s.label for s in base.laws])[0])
        if math.isfinite(need) and need > 0:
            level = float(f"{NEED * need:.3g}")
            csc = derive(base, {"actuator": {**act, "u_max": level}})
            out.append(_condition("saturation", f"{pre}tracking with |u| <= {fractions} × {level:g} ({NEED:.0%} of the "
                                  f"{need:.3g} {what}; the scenario has no limit)", csc,
                                  {"actuator.u_max": [num(f * level) for f in U_FRACTIONS]}, settings,
                                  by="actuator.u_max", mods=SATURATION_MODS))  # fmt: skip
    noisy = sc.realism.sensors is not None and sc.realism.sensors.noise is not None and sc.realism.sensors.noise.any()
    out.append(_condition("scenario", f"the scenario as given ({relative.describe(sc)}): the price of each "
                          "modification" + (f" ({seeds} seeds)" if noisy else ""), sc,
                          seed_axis if noisy else {"plant.x0[0]": [float(sc.x0[0])]}, settings))  # fmt: skip
    return out


def _paper_base() -> Scenario:
    """The paper's case as the ``tracking`` condition runs it, with its three laws: what a study file changes by
    default."""
    track = next(c for c in conditions(1) if c.name == "tracking")
    return Scenario.build(Plant(2, BASIS, THETA), LinearizingControl(gains=[10.0, 5.0]),
                          {law: _law(law, "none") for law in SETTINGS}, Reference("A*cos(t)", constants={"A": 1.0}),
                          track.x0, simulation={"t_end": track.t_end, "dt": 1e-3}, metrics=track.metrics,
                          name="robust", controller=Sampled(ts=1e-3), sensors=Sensors(noise=[0.0, 0.0]),
                          actuator=Actuator(u_max=track.u_max))  # fmt: skip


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
    laws = list(spec.laws) if spec.laws else None
    if spec.study is not None:
        base = sc if sc is not None else _paper_base()
        settings = {k: dict(v) for k, v in SETTINGS.items()} if sc is None else mod_settings(base, _spread(base))
        return [_condition(e["name"], e["title"], e["scenario"], e["axes"], settings, by=e["by"], hold_h=e["hold_h"])
                for e in relative.read_study(spec.study, base, seeds=spec.seeds, laws=laws)]  # fmt: skip
    if sc is None:
        return conditions(spec.seeds)
    return scenario_conditions(sc, spec.seeds, laws)


def law_labels(spec: Spec) -> list[str]:
    """The labels of the laws a study may run (``--laws`` chooses among them)."""
    sc = spec.scenario()
    return list(SETTINGS) if sc is None else [s.label for s in sc.laws]


def _scenario(cond: Condition, law: str) -> Scenario:
    """One law's variants under a condition: one structure per variant, one sweep."""
    if cond.base is not None:
        variants_of = scenario_variants(cond.base, law, cond.settings, cond.mods)
        entries = [{"law": v.name, "label": label, **v.get_params()} for label, v in variants_of.items()]
        return derive(cond.base, {"laws": entries})
    return Scenario.build(Plant(2, BASIS, THETA), LinearizingControl(gains=[10.0, 5.0]), variants(law, cond.mods),
                          Reference("A*cos(t)", constants={"A": cond.amplitude}), cond.x0,
                          simulation={"t_end": cond.t_end, "dt": 1e-3},
                          metrics=cond.metrics, name=f"robust-{cond.name}-{law}", controller=Sampled(ts=1e-3),
                          sensors=Sensors(noise=[0.0, cond.noise]), actuator=Actuator(u_max=cond.u_max))  # fmt: skip
