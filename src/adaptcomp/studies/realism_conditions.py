"""The realism study's conditions: the paper's (the default) and those relative to a user's scenario or a
study file, each a :class:`Condition` (a scenario, the axes swept over it, how to read its table).
:mod:`adaptcomp.studies.realism_study` runs them and writes the report."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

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
