"""Sweep axes of issue 30 (section 4): integer draws for seeds, and theta_tilde against the swept truth."""

import numpy as np
import pandas as pd
import pytest

import adaptcomp as ac
from adaptcomp.files.scenario import load, loads, packaged
from adaptcomp.sweep import SweepError, sweep

NOISY = """
name = "noisy"
[plant]
order = 2
basis = ["sign(x2)", "x1", "x2"]
theta = [0.3, 0.1, 0.3]
x0 = [0.5, 0.0]
[controller]
ts = 0.002
substeps = 2
[sensors]
noise = [1e-3, 1e-2]
seed = 0
[reference]
x1d = "cos(t)"
[control]
gains = [10.0, 5.0]
[simulation]
t_end = 1.0
[[laws]]
law = "sg"
gamma = 120
"""
KEYS = ["iae_e1", "theta_tilde_final1", "theta_tilde_final_norm", "max_abs_u"]


def test_an_integers_axis_draws_seeds_in_range_reproducibly_and_runs_them_as_single_runs():
    sc = loads(NOISY)
    axes = {"sensors.seed": {"distribution": "integers", "low": 3, "high": 7},
            "sensors.run": {"distribution": "integers", "low": 0, "high": 1}}  # fmt: skip
    df = sweep(sc, axes, runs=12, seed=5, metrics=KEYS, progress=False)
    seeds, runs = df["sensors.seed"].to_numpy(), df["sensors.run"].to_numpy()
    assert (df["status"] == "ok").all() and len(df) == 12
    assert np.array_equal(seeds, np.round(seeds)) and seeds.min() >= 3 and seeds.max() <= 7
    assert set(runs) == {0.0, 1.0}  # high is included: both ends are drawn
    # numpy's draws of the axis' stream [seed, position], high included
    want = np.random.default_rng([5, 0]).integers(3, 7, size=12, endpoint=True)
    assert np.array_equal(seeds, want.astype(float))
    again = sweep(sc, axes, runs=12, seed=5, metrics=KEYS, progress=False)
    pd.testing.assert_frame_equal(again, df)
    assert not np.array_equal(sweep(sc, axes, runs=12, seed=6, metrics=KEYS, progress=False)["sensors.seed"], seeds)
    law = sc.laws[0].law
    for _, row in df.iloc[:4].iterrows():
        sens = ac.Sensors(noise=[1e-3, 1e-2], seed=int(row["sensors.seed"]), run=int(row["sensors.run"]))
        res = ac.simulate(sc.plant, sc.control, law, sc.reference, x0=sc.x0, t_end=1.0,
                          controller=ac.Sampled(ts=0.002, substeps=2), sensors=sens)  # fmt: skip
        m = res.metrics()
        for key in KEYS:  # an integral's sum may differ in its last bit (the batch adds in another order)
            assert row[key] == pytest.approx(m[key], rel=1e-12, abs=1e-15), key
    # two different seeds give different noise, hence different runs
    assert df.groupby("sensors.seed")["iae_e1"].first().nunique() == len(set(seeds))


def test_an_integers_axis_through_latin_hypercube_sampling_covers_the_range():
    df = sweep(loads(NOISY), {"sensors.seed": {"distribution": "integers", "low": 0, "high": 9}}, runs=10,
               sampling="lhs", metrics=["iae_e1"], progress=False)  # fmt: skip
    assert sorted(df["sensors.seed"]) == list(map(float, range(10)))  # one draw in each of the ten cells


@pytest.mark.parametrize(
    "dist, needle",
    [
        ({"low": 0.5, "high": 3}, "an integers distribution needs an integer 'low', got 0.5"),
        ({"low": 0, "high": "9"}, "an integers distribution needs a number 'high'"),
        ({"low": 5, "high": 4}, "high must be >= low (both ends are drawn), got low = 5, high = 4"),
        ({"low": -3, "high": 4}, "low = -3 is not allowed here: the values must be an integer >= 0, got -3.0"),
        ({"low": 0, "high": 2**60}, "high must be between -2^53 and 2^53"),
        ({"low": 0, "high": 4, "std": 1}, "unknown key 'std' of an integers distribution; it takes low, high and seed"),
    ],
)
def test_bad_integer_bounds_are_refused_naming_the_axis(dist, needle):
    with pytest.raises(SweepError) as err:
        sweep(loads(NOISY), {"sensors.seed": {"distribution": "integers", **dist}}, runs=2, progress=False)
    assert "axis 'sensors.seed'" in str(err.value) and needle in str(err.value)


def test_theta_tilde_is_taken_against_the_swept_truth():
    """A sweep over plant.theta[0]: theta_tilde_i = theta_hat_i - the run's theta (the parameter row the sweep
    fills, which the metrics read), as a single run of each theta gives; not the base's 0.3."""
    sc = load(packaged("yoo-yang-2005"))
    keys = ["theta_tilde_final1", "theta_tilde_final_norm", "theta_hat_final1", "theta_conv_time1", "theta_conv_time"]
    df = sweep(sc, {"plant.theta[0]": [0.2, 0.45]}, laws=["Huang", "proposed"], metrics=keys, progress=False)
    assert len(df) == 4 and (df["status"] == "ok").all()
    for _, row in df.iterrows():
        theta = row["plant.theta[0]"]
        assert row["theta_tilde_final1"] == pytest.approx(row["theta_hat_final1"] - theta, abs=1e-15)
        assert abs(row["theta_hat_final1"] - theta) < abs(row["theta_hat_final1"] - 0.3)  # nearer the swept truth
        spec = next(s for s in sc.laws if s.label == row["law"])
        res = ac.simulate(sc.plant.with_theta([theta, 0.1, 0.3]), sc.control, spec.law, sc.reference, x0=sc.x0,
                          t_end=10, dt=1e-3)  # fmt: skip
        m = res.metrics(**sc.metrics)
        for key in keys:
            assert row[key] == pytest.approx(m[key], rel=1e-12, abs=1e-15), (row["law"], theta, key)


def test_with_a_model_theta_tilde_is_against_the_nominal_whatever_the_swept_truth():
    """With a [model], theta_tilde = theta_hat - nominal (docs/realism.md): plant.theta[i] is the truth's, the
    nominal stays; the sweep and single runs agree."""
    text = NOISY.replace("[controller]\nts = 0.002\nsubsteps = 2\n[sensors]\nnoise = [1e-3, 1e-2]\nseed = 0\n", "")
    text = text.replace("[reference]", '[model]\nbasis = ["sign(x2)", "x1", "x2"]\nnominal = [0.3, 0.1, 0.3]\n'
                        "[reference]")  # fmt: skip
    sc = loads(text)
    df = sweep(sc, {"plant.theta[0]": [0.2, 0.45]}, metrics=["theta_tilde_final1", "theta_hat_final1"],
               progress=False)  # fmt: skip
    for _, row in df.iterrows():
        assert row["theta_tilde_final1"] == pytest.approx(row["theta_hat_final1"] - 0.3, abs=1e-15)
        truth = ac.Plant(2, ["sign(x2)", "x1", "x2"], [row["plant.theta[0]"], 0.1, 0.3])
        res = ac.simulate(truth, sc.control, sc.laws[0].law, sc.reference, x0=sc.x0, t_end=1.0,
                          model=sc.realism.model)  # fmt: skip
        assert res.metrics()["theta_tilde_final1"] == row["theta_tilde_final1"]
