"""Issue 30: the steps a run chooses or refuses before it starts (docs/realism.md).

The substeps a sampled-data controller is given by default, the speed bound of a reference model
behind the stiffness warning, a reference model's filter past the method's stability limit, and
the work bound of a run.
"""

import warnings

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import case_scenario
from adaptcomp.errors import InputError
from adaptcomp.files.scenario import Scenario, loads
from adaptcomp.parts.stiffness import StiffnessWarning

CTL = ac.LinearizingControl(gains=[10.0, 5.0])
BASIS = ["sign(x2)", "x1", "x2"]
CASE = ac.Plant(2, BASIS, [0.3, 0.1, 0.3])
SG = ac.laws.SpeedGradient(gamma=120.0)
COS = ac.Reference("cos(t)")
LUGRE = ac.Plant(2, friction=ac.friction.LuGre(sigma0=1e5, sigma1=316.2, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.01),
                 forces=["0.1*x1"])  # fmt: skip
MODEL = ac.Model(BASIS, [0.3, 0.1, 0.3])


def _case(controller, plant=CASE, t_end=30.0, **kw):
    return ac.simulate(plant, CTL, SG, COS, x0=[0.5, 0.0], t_end=t_end, controller=controller, **kw)


# -- 1. the substeps a run chooses -----------------------------------------------------------------


def test_the_default_substeps_make_h_the_simulations_dt_and_say_so():
    res = _case(ac.Sampled(ts=0.02))
    info = res.info["controller"]
    assert info["substeps"] == 20 and info["h"] == pytest.approx(1e-3) and "h <= dt = 0.001" in info["substeps_from"]
    assert res.info["parts"]["controller"] == "Sampled(ts=0.02, substeps=20)"
    assert _case(ac.Sampled(ts=0.02, substeps=3)).info["controller"]["substeps_from"] == "given"
    assert _case(ac.Sampled(ts=0.02), dt=1e-4, t_end=1.0).info["controller"]["substeps"] == 200  # dt bounds h


def test_the_default_substeps_agree_with_a_ten_times_finer_integration():
    # the case study with sg at Ts = 20 ms: one substep puts the final theta_hat 1e-2 off; the default 100 times
    # closer (its sign(x2) makes RK4 first-order at each crossing: 6e-5, not 1e-6)
    default, finer, one = _case(ac.Sampled(ts=0.02)), _case(ac.Sampled(ts=0.02, substeps=200)), \
        _case(ac.Sampled(ts=0.02, substeps=1))  # fmt: skip
    assert np.abs(one.theta_hat[-1] - finer.theta_hat[-1]).max() > 9e-3
    assert np.abs(default.theta_hat[-1] - finer.theta_hat[-1]).max() < 1e-4
    # a smooth plant: the default agrees with ten times finer substeps to 1e-6 (RK4's fourth order)
    smooth = ac.Plant(2, ["tanh(x2/0.1)", "x1", "x2"], [0.3, 0.1, 0.3])
    a, b = _case(ac.Sampled(ts=0.02), plant=smooth), _case(ac.Sampled(ts=0.02, substeps=200), plant=smooth)
    assert np.abs(a.theta_hat - b.theta_hat).max() < 1e-6 and np.abs(a.x - b.x).max() < 1e-6


def test_the_chosen_substeps_reach_the_parameter_vector_bit_for_bit():
    chosen, given = _case(ac.Sampled(ts=0.02), t_end=2.0), _case(ac.Sampled(ts=0.02, substeps=20), t_end=2.0)
    assert np.array_equal(chosen.x, given.x) and np.array_equal(chosen.theta_hat, given.theta_hat)


def test_a_stiff_friction_gets_substeps_within_its_stability_limit():
    with warnings.catch_warnings():
        warnings.simplefilter("error", StiffnessWarning)  # neither before nor after the run
        res = ac.simulate(LUGRE, CTL, SG, COS, x0=[0.5, 0.0], t_end=0.2, controller=ac.Sampled(ts=1e-3),
                          model=MODEL)  # fmt: skip
    info = res.info["controller"]
    assert "stability limit" in info["substeps_from"] and "LuGre" in info["substeps_from"]
    limit = 2.785 * 0.3 / (1e5 * 1.5 * np.sin(0.2))  # |v| <= 1.5 max |x1d'| = 1.5 sin(0.2) on the span
    assert info["substeps"] == 36 and info["h"] < limit < 1e-3 / 35


SCENARIO = case_scenario(
    "chosen",
    """
[simulation]
t_end = 1.0
{dt}
[controller]
ts = 0.02
[[laws]]
law = "sg"
gamma = 120.0
""",
)


def test_a_scenario_without_substeps_chooses_them_from_its_dt_and_records_them():
    sc = loads(SCENARIO.format(dt=""))
    assert sc.realism.controller.substeps == 20 and "dt = 0.001" in sc.realism.chosen
    assert loads(SCENARIO.format(dt="dt = 5e-4")).realism.controller.substeps == 40
    text = sc.to_toml()
    assert "substeps = 20" in text and loads(text).realism.controller.substeps == 20  # the file says what ran
    res = sc.run(sc.laws[0])
    assert res.info["controller"]["substeps"] == 20 and "substeps = 20" in res.info["scenario"]
    built = Scenario.build(CASE, CTL, [SG], COS, [0.5, 0.0], simulation={"t_end": 1.0, "dt": 1e-4},
                           controller=ac.Sampled(ts=0.02))  # fmt: skip
    assert built.realism.controller.substeps == 200  # Scenario.build keeps the dt that bounds h


def test_check_prints_the_substeps_chosen(tmp_path, capsys):
    from adaptcomp.cli import main

    path = tmp_path / "chosen.toml"
    path.write_text(SCENARIO.format(dt=""))
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "controller: Sampled(ts=0.02, substeps=20) (plant step h = 0.001; substeps = 20 chosen: h <= dt" in out


# -- 2. the speed bound of a reference model ---------------------------------------------------------


def _lugre_square(substeps, t_end=0.05):
    ref = ac.ReferenceModel("sign(sin(t))", bandwidth=5)
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always", StiffnessWarning)
        res = ac.simulate(LUGRE, CTL, SG, ref, x0=[0.0, 0.0], t_end=t_end, model=MODEL, on_divergence="return",
                          controller=ac.Sampled(ts=1e-3, substeps=substeps))  # fmt: skip
    return res, [str(w.message) for w in got if issubclass(w.category, StiffnessWarning)]


def test_a_reference_models_speed_bound_is_the_filters_own():
    ref = ac.ReferenceModel("sign(sin(t))", bandwidth=5)
    # (w/(s+w))^2 driven by |r| <= 1: |x1d'| <= ||h_v||_1 = 2w/e = 3.68 (a jump of 2, from -1 to 1)
    assert ref.state_bound(2, 1, 0.0, 10.0) == pytest.approx(2 * 5 / np.e, rel=0.02)
    assert ac.ReferenceModel("1", bandwidth=5).state_bound(2, 1, 0.0, 10.0) == 0.0  # at rest at the command
    assert ac.ReferenceModel("1", bandwidth=5, xd0=[0.0, 0.0]).state_bound(2, 1, 0.0, 10.0) == pytest.approx(
        5 / np.e, rel=0.02
    )
    res, said = _lugre_square(1000)  # h = 1 us: stable up to |v| about 8; the run's |v| stays below 2
    assert said == [] and np.abs(res.x[:, 1]).max() < 2


def test_a_too_coarse_step_still_warns():
    _, said = _lugre_square(10, t_end=0.01)  # h = 1e-4: stable only for |v| below 0.08
    assert any("LuGre friction is stiff" in m and "stable only for h <" in m for m in said)


# -- 3. a reference model's filter past the method's stability limit ---------------------------------------


@pytest.mark.parametrize("bandwidth", [1e4, 1e5, 1e6])
def test_a_reference_model_past_the_stability_limit_is_refused_with_the_largest_stable_bandwidth(bandwidth):
    ref = ac.ReferenceModel("sign(sin(t))", bandwidth=bandwidth)
    with pytest.raises(InputError) as err:
        ac.simulate(CASE, CTL, SG, ref, x0=[0.0, 0.0], t_end=1.0, dt=1e-3)
    assert err.value.field == "bandwidth"
    assert f"bandwidth = {bandwidth:g}" in str(err.value) and "bandwidth <= 2785 rad/s" in str(err.value)
    with pytest.raises(InputError, match="bandwidth <= 2000 rad/s"):  # Euler: stable for h |p| < 2
        ac.simulate(CASE, CTL, SG, ref, x0=[0.0, 0.0], t_end=1.0, dt=1e-3, method="euler")


@pytest.mark.parametrize("bandwidth", [1e3, 2e3])
def test_a_reference_model_stable_but_unresolved_is_warned(bandwidth):
    # stable, but x1d'' = w^2 (r - x1d) at the command's jump drives the loop out of its bound at once
    ref = ac.ReferenceModel("sign(sin(t))", bandwidth=bandwidth, xd0=[0.0, 0.0])
    with pytest.warns(StiffnessWarning, match=r"barely resolved at h = 0\.001.*bandwidth <= 500"):
        res = ac.simulate(CASE, CTL, SG, ref, x0=[0.0, 0.0], t_end=1.0, on_divergence="return")
    assert res.status == "diverged" and "barely resolved" in res.info["warnings"][0]


def test_the_chosen_substeps_resolve_a_reference_models_filter():
    ref = ac.ReferenceModel("sign(sin(t))", bandwidth=1e3, xd0=[0.0, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", StiffnessWarning)
        ok = ac.simulate(CASE, CTL, SG, ref, x0=[0.0, 0.0], t_end=1.0, controller=ac.Sampled(ts=1e-3))
    info = ok.info["controller"]
    assert ok.status == "ok" and info["substeps"] == 2 and "resolves the reference model" in info["substeps_from"]


def test_a_scenarios_reference_model_past_the_limit_is_refused_naming_its_key():
    text = SCENARIO.format(dt="").replace('[reference]\nx1d = "cos(t)"', '[reference]\ncommand = "1"\n'
                                          "bandwidth = 1e5").replace("[controller]\nts = 0.02\n", "")  # fmt: skip
    with pytest.raises(InputError) as err:
        loads(text)
    assert err.value.field == "reference.bandwidth" and "2785" in str(err.value)


# -- 4. the work bound ------------------------------------------------------------------------------------------


def test_a_run_beyond_the_work_bound_is_refused_with_its_estimate():
    with pytest.raises(InputError) as err:
        _case(ac.Sampled(ts=1e-3, substeps=1_000_000), t_end=10.0)
    msg = str(err.value)
    assert err.value.field == "step_limit"
    assert "1e+10 integration steps (1e+04 samples x 1000000 substeps)" in msg and "minutes" in msg
    assert "raise step_limit" in msg
    res = _case(ac.Sampled(ts=1e-3, substeps=1000), t_end=0.01, step_limit=1e4)  # the bound is the user's
    assert res.status == "ok"
    with pytest.raises(InputError, match="beyond step_limit = 1e\\+04"):
        _case(ac.Sampled(ts=1e-3, substeps=1000), t_end=0.02, step_limit=1e4)


def test_a_scenarios_work_bound_is_its_simulation_key():
    text = (
        SCENARIO.format(dt="")
        .replace("ts = 0.02", "ts = 0.001\nsubsteps = 1000000")
        .replace("t_end = 1.0", "t_end = 10.0")
    )
    with pytest.raises(InputError) as err:
        loads(text)
    assert err.value.field == "simulation.step_limit" and "1e+10 integration steps" in str(err.value)
    assert loads(text.replace("t_end = 10.0", "t_end = 10.0\nstep_limit = 1e11")).simulation.step_limit == 1e11
