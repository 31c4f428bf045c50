"""The realism and drift studies on a user's scenario (issue 30, section 1): `adaptcomp realism SCENARIO` and
`adaptcomp robust SCENARIO`, their conditions set relative to the scenario, a study file, --laws and --seeds.

The scenario is a servo: a LuGre truth (sigma0 = 1e4, at h = 40 us within RK4's limit), an encoder of 1e-4, a
filtered velocity and a current limit |u| <= 2, for 2 s: each study runs in seconds once its kernels are compiled.
"""

import math
import re

import numpy as np
import pandas as pd
import pytest

import adaptcomp as ac
from adaptcomp.cli import main
from adaptcomp.files.scenario import load
from adaptcomp.studies import realism_study, robust_study
from adaptcomp.studies.relative import Spec

SERVO = """
name = "servo"
description = "a LuGre truth, an encoder, a filtered velocity and a current limit"
[plant]
order = 2
x0 = [0.5, 0.0]
forces = ["0.1*x1"]
friction = {model = "lugre", sigma0 = 1e4, sigma1 = 100.0, sigma2 = 0.3, Fc = 0.3, Fs = 0.45, vs = 0.01}
[model]
basis = ["sign(x2)", "x1", "x2"]
nominal = [0.3, 0.1, 0.3]
[controller]
ts = 0.001
substeps = 25
[sensors]
quantize = {x1 = 1e-4}
velocity = "filtered"
tau = 0.002
[actuator]
u_max = 2.0
[reference]
x1d = "cos(t)"
[control]
gains = [10.0, 5.0]
[simulation]
t_end = 2.0
[metrics]
after = 1.0
[[laws]]
law = "none"
label = "uncompensated"
[[laws]]
law = "sg"
label = "sg"
gamma = 120
[[laws]]
law = "huang"
label = "Huang"
q = "1"
"""
H = 1e-3 / 25  # the scenario's plant step
REALISM = {"scenario": 1, "ts": 4, "noise-0.5q": 2, "noise-2q": 2, "encoder": 2, "saturation": 3, "coulomb": 1,
           "stribeck": 1, "karnopp": 1, "scan": 8}  # condition -> runs per law (2 seeds)  # fmt: skip
ROBUST = {"noise-0.5q-2s": 2, "noise-2q-2s": 2, "noise-0.5q-10s": 2, "noise-2q-10s": 2, "saturation": 3,
          "scenario": 1}  # condition -> runs per variant  # fmt: skip
VARIANTS = ["sg", "sg + sigma", "sg + e_mod", "sg + projection", "sg + dead_zone"]


@pytest.fixture(scope="module")
def servo(tmp_path_factory):
    path = tmp_path_factory.mktemp("servo") / "servo.toml"
    path.write_text(SERVO)
    return path


@pytest.fixture(scope="module")
def realism(servo):
    out = servo.parent / "realism"
    code = main(["realism", str(servo), "--laws", "uncompensated,sg", "--seeds", "2", "--jobs", "1", "--out", str(out)])
    assert code == 0
    return out, pd.read_csv(out / "realism.csv"), (out / "realism.md").read_text()


@pytest.fixture(scope="module")
def robust(servo):
    out = servo.parent / "robust"
    assert main(["robust", str(servo), "--laws", "sg", "--seeds", "2", "--out", str(out)]) == 0
    return out, pd.read_csv(out / "robust.csv"), (out / "robust.md").read_text()


def _section(md: str, name: str) -> str:
    return md.split(f"## {name}: ", 1)[1].split("\n## ", 1)[0]


def _rows(section: str) -> dict[str, dict[str, str]]:
    """A section's markdown table: its first column -> {header: cell} (read by header, whatever columns it has)."""
    lines = [line for line in section.splitlines() if line.startswith("|") and not line.startswith("|---")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in lines[1:]]
    return {row[0]: dict(zip(head, row)) for row in cells}


def _direct(servo, label: str, **overrides) -> dict:
    """The metrics of one law of the scenario simulated directly (not through a study)."""
    sc = load(servo)
    spec = next(s for s in sc.laws if s.label == label)
    return sc.run(spec, **overrides).metrics(**sc.metrics)


def test_realism_on_a_user_scenario_writes_its_report_csv_and_figures(realism):
    out, df, md = realism
    assert list(dict.fromkeys(df["condition"])) == list(REALISM)
    for name, runs in REALISM.items():
        rows = df[df["condition"] == name]
        assert len(rows) == 2 * runs, name
        assert list(dict.fromkeys(rows["law"])) == ["uncompensated", "sg"]  # --laws chose two of the three
        assert f"## {name}: " in md
        if name != "scan":
            assert (out / "figures" / f"{name}.png").stat().st_size > 10_000, name
    assert (df["status"] == "ok").all()  # |u| <= 2 bounds the loop: no run diverges, even at Ts = 0.2 s
    assert "| uncompensated | 0/1 |" in _section(md, "scenario") and "| sg | 0/2 |" in _section(md, "noise-2q")
    assert "| sg | 0.2 s | none up to 0.2 s |" in _section(md, "scan")
    assert md.count("| sg | 0/1 |") == 4  # one row per law in each condition without an axis or seeds


def test_realism_s_scenario_condition_is_the_scenario_simulated_directly(realism, servo):
    _, df, md = realism
    for label in ("uncompensated", "sg"):
        row = df[(df["condition"] == "scenario") & (df["law"] == label)].iloc[0]
        direct = _direct(servo, label)
        for key in ("max_abs_e1_after", "rms_e1", "theta_tilde_final_norm", "theta_hat_slope1", "max_abs_u_window"):
            assert row[key] == pytest.approx(direct[key], rel=1e-12, abs=1e-15), (label, key)
        cells = _rows(_section(md, "scenario"))[label]
        assert cells["diverged"] == "0/1" and cells["max_abs_e1_after"] == f"{direct['max_abs_e1_after']:.3g}"
        assert cells["rms_e1"] == f"{direct['rms_e1']:.3g}"
    # the conditions at x 1 are the scenario itself: its Ts, its quantum, its u_max give its numbers
    base = df[df["condition"] == "scenario"].set_index("law")["max_abs_e1_after"]
    for name, axis, value in (("ts", "controller.ts", 1e-3), ("encoder", "sensors.quantize.x1", 1e-4),
                              ("saturation", "actuator.u_max", 2.0), ("scan", "controller.ts", 1e-3)):  # fmt: skip
        rows = df[(df["condition"] == name) & np.isclose(df[axis], value)].set_index("law")["max_abs_e1_after"]
        pd.testing.assert_series_equal(rows, base, check_names=False)


def test_realism_s_conditions_are_multiples_of_the_scenario_s_numbers(realism):
    _, df, md = realism
    sat = df[df["condition"] == "saturation"]
    assert sorted(set(sat["actuator.u_max"])) == [0.5, 1.0, 2.0]  # 2 x 1, 0.5, 0.25
    assert (sat["max_abs_u_window"] <= sat["actuator.u_max"] * (1 + 1e-12)).all()
    assert "|u| <= 1 / 0.5 / 0.25 × the scenario's 2" in md
    sg = sat[sat["law"] == "sg"].set_index("actuator.u_max")
    assert sg.loc[1.0, "theta_hat_slope1"] > 1 and sg.loc[2.0, "theta_hat_slope1"] < 0  # wind-up below 1.25
    ts = df[df["condition"] == "ts"]
    assert sorted(set(ts["controller.ts"])) == [0.001, 0.002, 0.005, 0.01]
    assert np.allclose(ts["controller.ts"] / ts["controller.substeps"], H, rtol=1e-12)  # h held: 25, 50, 125, 250
    assert "Ts = 1 / 2 / 5 / 10 × the scenario's 1 ms at its plant step h = 4e-05 s" in md
    scan = df[df["condition"] == "scan"]
    assert sorted(set(scan["controller.ts"])) == [0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2]
    assert np.allclose(scan["controller.ts"] / scan["controller.substeps"], H, rtol=1e-12)
    enc = df[df["condition"] == "encoder"]
    assert sorted(set(enc["sensors.quantize.x1"])) == [1e-4, 4e-4]
    assert "velocity from the filtered difference (tau = 0.002 s)" in md
    for name in ("noise-0.5q", "noise-2q"):  # an encoder's default noise, in quanta, over the seeds
        rows = df[df["condition"] == name]
        assert sorted(set(rows["sensors.seed"])) == [0, 1]
        assert " ± " in _section(md, name)
    # the truth's LuGre as each other model with its static parameters, the compensator's model kept
    assert "the truth's friction as stribeck instead of the scenario's lugre" in md
    assert "(Fc = 0.3, Fs = 0.45, vs = 0.01, sigma2 = 0.3)" in _section(md, "stribeck")
    assert "lugre" not in set(df["condition"])


def test_the_friction_conditions_change_only_the_truth(servo):
    sc = load(servo)
    conds = {c.name: c for c in realism_study.scenario_conditions(sc, seeds=2)}
    for name, cls in (("coulomb", ac.friction.Coulomb), ("stribeck", ac.friction.Stribeck),
                      ("karnopp", ac.friction.Karnopp)):  # fmt: skip
        c = conds[name].scenario
        assert type(c.plant.friction) is cls and c.plant.friction.Fc == 0.3 and c.plant.friction.sigma2 == 0.3
        assert c.plant.forces == ["0.1*x1"] and c.law_plant.theta.tolist() == [0.3, 0.1, 0.3]
        assert repr(c.realism.sensors) == repr(sc.realism.sensors) and c.realism.controller.h == H
    assert conds["stribeck"].scenario.plant.friction.Fs == 0.45


def test_robust_on_a_user_scenario_writes_its_report_csv_and_figures(robust, servo):
    out, df, md = robust
    assert list(dict.fromkeys(df["condition"])) == list(ROBUST)
    for name, runs in ROBUST.items():
        rows = df[df["condition"] == name]
        variants = VARIANTS + ["sg + anti_windup"] if name == "saturation" else VARIANTS
        assert list(dict.fromkeys(rows["law"])) == variants, name
        assert len(rows) == len(variants) * runs, name
        assert (out / "figures" / f"{name}.png").stat().st_size > 10_000, name
    assert (df["status"] == "ok").all()
    assert _section(md, "noise-2q-10s").count(" | 0/2 | ") == 5
    # the modifications' settings, chosen from the scenario's model and noise
    assert "sg: sigma = 0.01, e_mod = 10, projection = [[0, 0, 0], [0.9, 0.3, 0.9]], dead_zone = 0.0467" in md
    # regulation from rest (x1d = 0) with the encoder's noise: the sg law drifts, projection and a dead zone hold
    reg = df[df["condition"] == "noise-2q-10s"].groupby("law")["theta_hat_final1"].mean()
    assert reg["sg"] < -5 and abs(reg["sg + projection"]) < 0.05 and abs(reg["sg + dead_zone"]) < 1e-3
    slopes = df[df["condition"].isin(["noise-2q-2s", "noise-2q-10s"])].groupby(["condition", "law"])[
        "theta_hat_slope1"].mean()  # fmt: skip
    assert slopes["noise-2q-2s"].to_dict() == slopes["noise-2q-10s"].to_dict()  # one window: [T/3, T] of 2 s
    sat = df[df["condition"] == "saturation"]
    assert sorted(set(sat["actuator.u_max"])) == [0.5, 1.0, 2.0]
    assert (sat["max_abs_u_tail"] <= sat["actuator.u_max"] * (1 + 1e-12)).all()
    assert "| sg, u_max = 0.5 | 0/1 |" in _section(md, "saturation")
    # below its limit of 2 the unmodified sg winds up (theta_hat1 8 and 15); anti-windup holds it under 1
    held = sat.set_index(["law", "actuator.u_max"])["max_abs_theta_hat1"]
    assert held["sg", 1.0] > 5 and held["sg", 0.5] > 10
    assert held["sg + anti_windup", 1.0] < 1 and held["sg + anti_windup", 0.5] < 1


def test_robust_s_scenario_condition_is_the_scenario_simulated_directly(robust, servo):
    _, df, md = robust
    row = df[(df["condition"] == "scenario") & (df["law"] == "sg")].iloc[0]
    direct = _direct(servo, "sg")
    for key in ("theta_hat_final1", "theta_hat_slope1", "max_abs_u_tail", "max_abs_e1_after"):
        assert row[key] == pytest.approx(direct[key], rel=1e-12, abs=1e-15), key
    cells = _rows(_section(md, "scenario"))["sg"]
    assert cells["diverged"] == "0/1" and cells["theta_hat1(T)"] == f"{direct['theta_hat_final1']:.3g}"
    assert cells["slope of theta_hat1 [1/s]"] == f"{direct['theta_hat_slope1']:.3g}"
    # the variant with a modification is the law with it, simulated directly
    sc = load(servo)
    law = ac.laws.SpeedGradient(gamma=120, projection=([0.0, 0.0, 0.0], [0.9, 0.3, 0.9]))
    rz = sc.realism
    res = ac.simulate(sc.plant, sc.control, law, sc.reference, x0=sc.x0, model=rz.model, controller=rz.controller,
                      sensors=rz.sensors, actuator=rz.actuator, t_end=sc.simulation.t_end)  # fmt: skip
    row = df[(df["condition"] == "scenario") & (df["law"] == "sg + projection")].iloc[0]
    assert row["theta_hat_final1"] == pytest.approx(res.metrics(**sc.metrics)["theta_hat_final1"], rel=1e-9)


STUDY = """
description = "two conditions of one's own"
[[conditions]]
name = "slow"
title = "Ts = 2 and 4 ms at the scenario's plant step"
axes = {"controller.ts" = [0.002, 0.004]}
hold_h = true
[[conditions]]
name = "noisy"
sensors = {noise = [1e-4, 0.0]}
actuator = {u_max = 1.5}
seeds = true
axes = {"actuator.u_max" = [1.5]}
"""


def test_a_study_file_runs_its_own_conditions_in_both_studies(servo, tmp_path):
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    out = tmp_path / "r"
    args = [str(servo), "--study", str(study), "--laws", "sg", "--seeds", "3"]
    assert main(["realism", *args, "--jobs", "1", "--out", str(out)]) == 0
    df = pd.read_csv(out / "realism.csv")
    assert list(dict.fromkeys(df["condition"])) == ["slow", "noisy"] and set(df["law"]) == {"sg"}
    slow = df[df["condition"] == "slow"]
    assert slow["controller.ts"].tolist() == [0.002, 0.004] and slow["controller.substeps"].tolist() == [50, 100]
    noisy = df[df["condition"] == "noisy"]
    assert noisy["sensors.seed"].tolist() == [0, 1, 2] and (noisy["actuator.u_max"] == 1.5).all()
    md = (out / "realism.md").read_text()
    assert "## slow: Ts = 2 and 4 ms at the scenario's plant step" in md and "| sg | 0.002 | 0/1 |" in md
    assert "| sg | 0/3 | " in _section(md, "noisy") and " ± " in _section(md, "noisy")
    assert "under the conditions of the study file" in md
    assert main(["robust", *args, "--out", str(tmp_path / "b")]) == 0
    rb = pd.read_csv(tmp_path / "b" / "robust.csv")
    assert list(dict.fromkeys(rb["condition"])) == ["slow", "noisy"]
    assert len(rb[rb["condition"] == "noisy"]) == 5 * 3 and list(dict.fromkeys(rb["law"])) == VARIANTS
    assert "| sg, ts = 0.004 | 0/1 |" in (tmp_path / "b" / "robust.md").read_text()


def test_a_continuous_scenario_gets_the_paper_s_defaults_relative_to_it():
    """yoo-yang-2005 is continuous, ideal and in the model class: its conditions are sampled at 1 ms (10 substeps),
    with today's Ts, noise, encoder and limits, and Stribeck, LuGre and Karnopp truths from its Coulomb and viscous
    coefficients (the spring term stays in the truth's basis)."""
    conds = {c.name: c for c in realism_study.study_conditions(Spec.of("yoo-yang-2005", seeds=2))}
    assert list(conds) == ["scenario", "ts", "noise-1e-3", "noise-1e-2", "encoder", "saturation", "stribeck",
                           "lugre", "karnopp", "scan"]  # fmt: skip
    assert conds["scenario"].scenario.realism.is_ideal
    assert conds["ts"].axes == {"controller.ts": [1e-3, 5e-3, 1e-2, 2e-2]} and not conds["ts"].hold_h
    assert conds["scan"].axes["controller.ts"] == realism_study.SCAN and conds["scan"].scenario.simulation.t_end == 10
    assert conds["noise-1e-2"].scenario.realism.sensors.noise.tolist() == [0.0, 1e-2]
    assert conds["encoder"].scenario.realism.sensors.velocity == "difference"
    assert conds["saturation"].axes == {"actuator.u_max": [3.0, 1.5]}
    lugre = conds["lugre"].scenario
    assert lugre.plant.friction == ac.friction.LuGre(sigma0=1e5, sigma1=316.2, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.01)
    assert lugre.plant.basis == ["x1"] and lugre.plant.theta.tolist() == [0.1]
    assert lugre.realism.controller.substeps == 1000 and lugre.law_plant.theta.tolist() == [0.3, 0.1, 0.3]
    # the paper's case (no scenario) keeps its own conditions, as they were
    paper = realism_study.study_conditions(Spec(seeds=20))
    assert [c.name for c in paper] == realism_study.CONDITIONS
    assert [c.scenario.to_toml() for c in paper] == [c.scenario.to_toml() for c in realism_study.conditions(20)]


def test_robust_without_a_limit_saturates_at_a_fraction_of_what_the_tracking_needs():
    conds = {c.name: c for c in robust_study.study_conditions(Spec.of("yoo-yang-2005", laws=["proposed"], seeds=2))}
    assert list(conds) == ["noise-1e-3-10s", "noise-1e-2-10s", "noise-1e-3-50s", "noise-1e-2-50s", "saturation",
                           "scenario"]  # fmt: skip
    sat = conds["saturation"]
    level = sat.axes["actuator.u_max"][0]
    need = float(re.search(r"96% of the ([0-9.]+) the reference needs with the model's nominal theta", sat.title)[1])
    assert need == 1.25 and level == 1.2  # max |-0.9 cos t - 0.3 sin t - 0.3 sgn(sin t)| = 0.3 + sqrt(0.9): 1.2 of it
    assert sat.axes["actuator.u_max"] == [level, level / 2, level / 4]
    assert sat.settings["proposed"]["projection"] == [[0.0, 0.0, 0.0], [0.9, 0.3, 0.9]]
    assert sat.settings["Huang"]["sigma"] == 0.1 and "uncompensated" not in sat.settings  # `none` takes none
    reg = conds["noise-1e-2-50s"].base
    assert reg.reference.formula == "0" and reg.x0 == [0.0, 0.0] and reg.simulation.t_end == 50
    assert reg.metrics == {"after": 0.0, "window_start": pytest.approx(10 / 3), "window_end": 10.0,
                           "tail_start": pytest.approx(50 - 1 / 3)}  # fmt: skip


@pytest.mark.parametrize("study", ["realism", "robust"])
def test_an_unknown_law_is_refused_with_the_labels(study, servo, tmp_path, capsys):
    out = tmp_path / "out"
    assert main([study, str(servo), "--laws", "sg,proposed", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--laws: no law labelled 'proposed'; the labels are: uncompensated, sg, Huang" in err
    known, labels = (
        ("Huang", "uncompensated, Huang, proposed (sg)") if study == "realism" else ("sg", "gradient, sg, huang")
    )
    assert main([study, "--laws", f"{known},nope", "--out", str(out)]) == 2  # the paper's labels, without a scenario
    err = capsys.readouterr().err
    assert f"--laws: no law labelled 'nope'; the labels are: {labels}" in err
    assert main([study, str(servo), "--laws", " , ", "--out", str(out)]) == 2
    assert main([study, str(servo), "--only", "ideal", "--out", str(out)]) == 2  # the paper's, not the scenario's
    assert "--only: unknown condition 'ideal'; the conditions are: " in capsys.readouterr().err
    assert main([study, "not-a-scenario", "--out", str(out)]) == 2
    assert "no such file, nor a shipped scenario" in capsys.readouterr().err
    assert not out.exists()  # refused before anything is written


BAD_STUDIES = [
    ('title = "x"\n', "title: unknown key; the keys of a study file are: conditions, description"),
    ("conditions = 3\n", "conditions: missing; give one or more [[conditions]] tables"),
    ('[[conditions]]\naxes = {"controller.ts" = [0.002]}\n', "conditions[0].name: missing; give a name"),
    ('[[conditions]]\nname = "a"\n', "conditions[0].axes: missing; give the numbers it varies"),
    ('[[conditions]]\nname = "a"\naxes = {"controller.ts" = [0.002]}\nbogus = 1\n',
     "conditions[0].bogus: unknown key; the keys of a condition are: name, title, axes, by, hold_h, seeds, plant"),
    ('[[conditions]]\nname = "../a"\naxes = {"controller.ts" = [0.002]}\n',
     "conditions[0].name: must be a text of letters, digits, '-', '_' and '.'"),
    ('[[conditions]]\nname = "a"\naxes = {"controller.ts" = [0.002]}\n[[conditions]]\nname = "a"\naxes = {}\n',
     "conditions[1].name: 'a' is used twice"),
    ('[[conditions]]\nname = "a"\naxes = {"controller.ts" = [0.002]}\nsensors = {noise = [-1.0, 0.0]}\n',
     "conditions[0].sensors.noise: noise must hold standard deviations >= 0, got [-1.0, 0.0]"),
    ('[[conditions]]\nname = "a"\naxes = {"controller.ts" = [0.002]}\nsensors = 3\n',
     "conditions[0].sensors: must be a table merged into the scenario's [sensors]"),
    ('[[conditions]]\nname = "a"\naxes = {"controller.tss" = [0.002]}\n',
     "conditions[0].axes.'controller.tss': controller has no number 'tss'; its numbers: ts, substeps"),
    ('[[conditions]]\nname = "a"\naxes = {"controller.ts" = [0.003]}\n',
     "conditions[0].axes.'controller.ts': 0.003 is not a sample period that divides the run's span"),
    ('[[conditions]]\nname = "a"\naxes = {"controller.ts" = [0.002, 0.004]}\nby = "actuator.u_max"\n',
     "conditions[0].by: must be one of its axes (controller.ts), got a text ('actuator.u_max')"),
    ('[[conditions]]\nname = "a"\naxes = {"controller.ts" = [0.002, 0.004], "actuator.u_max" = [1.0, 2.0]}\n',
     "conditions[0].axes: a condition's table has a row per law and value of one axis"),
    ('[[conditions]]\nname = "a"\naxes = {"actuator.u_max" = [1.0]}\nseeds = "yes"\n',
     "conditions[0].seeds: must be true or false, got a text ('yes')"),
    ('[[conditions]]\nname = "a"\naxes = {"actuator.u_max" = [1.0]}\nhold_h = true\n',
     "conditions[0].hold_h: holds the plant's step while controller.ts varies"),
    ('[[conditions]]\nname = "a"\naxes = {"sensors.seed" = [0]}\nseeds = true\n',
     "conditions[0].seeds: give seeds = true or an axis sensors.seed, not both"),
    ("[[conditions\n", "malformed TOML"),
]  # fmt: skip


@pytest.mark.parametrize("text, message", BAD_STUDIES, ids=[m.split(":")[0] for _, m in BAD_STUDIES])
def test_a_bad_study_file_names_the_key_the_value_and_what_is_allowed(text, message, servo, tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text(text)
    out = tmp_path / "out"
    assert main(["robust", str(servo), "--study", str(study), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"error: {study}: {message}" in err, err
    assert not out.exists()


def test_the_paper_s_case_with_laws_runs_only_those(tmp_path):
    out = tmp_path / "r"
    assert main(["realism", "--only", "ideal", "--laws", "Huang", "--jobs", "1", "--out", str(out)]) == 0
    df = pd.read_csv(out / "realism.csv")
    assert df["law"].tolist() == ["Huang"] and df["condition"].tolist() == ["ideal"]
    md = (out / "realism.md").read_text()
    assert md.startswith("# The realism study\n\nThe case study of Yoo & Yang (2005), 30 s")
    assert math.isclose(df["max_abs_e1_after"].iloc[0], 0.00108, rel_tol=5e-3)  # docs/realism.md's ideal row


def test_the_example_scenario_and_study_file_are_valid():
    """examples/studies: the servo the docs study, and a study file with a seeds-only condition (no axes)."""
    from pathlib import Path

    here = Path(__file__).resolve().parents[1] / "examples" / "studies"
    spec = Spec.of(here / "servo_lugre.toml", study=here / "servo_study.toml", seeds=3)
    conds = realism_study.study_conditions(spec)
    assert [c.name for c in conds] == ["slow", "coarse-encoder", "limit"]
    assert conds[1].axes == {"sensors.seed": [0, 1, 2]} and conds[1].seeds and conds[2].by == "actuator.u_max"
    assert conds[1].scenario.realism.sensors.quantize == {"x1": 2**-13}
    assert [c.name for c in robust_study.study_conditions(spec)] == ["slow", "coarse-encoder", "limit"]
