"""The compensator's nominal input gain b and the units (issue 27, item 3).

The model had no input gain, so u was an acceleration and could not be a current or a torque.  With
Model(b=...) the model is x_n' = b u - theta^T phi(x): the command is u = (x1d^(n) - k^T e + theta_hat^T phi)
/ b and the laws see b u where the model's u appears (Huang's observer, the friction observers)."""

import ctypes
import shutil

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import compile_export, drive_export
from adaptcomp.cli import main
from adaptcomp.deploy.export import export_c
from adaptcomp.errors import InputError
from adaptcomp.files.scenario import loads, packaged

CC = shutil.which("cc")
CASE, THETA = ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]
K = ac.LinearizingControl(gains=[10.0, 5.0])
COS = ac.Reference("cos(t)")
LAWS = [ac.laws.SpeedGradient(gamma=120.0), ac.laws.Huang(q="1"), ac.laws.Gradient(gamma=120.0)]
SAMPLED = {"controller": ac.Sampled(ts=1e-3, substeps=2)}


@pytest.mark.parametrize("law", LAWS, ids=lambda law: law.name)
def test_b_of_one_is_today_s_sampled_loop_bit_for_bit(law):
    plant = ac.Plant(2, CASE, THETA)
    a = ac.simulate(plant, K, law, COS, x0=[0.5, 0.0], t_end=4.0, model=ac.Model(CASE, THETA), **SAMPLED)
    b = ac.simulate(plant, K, law, COS, x0=[0.5, 0.0], t_end=4.0, model=ac.Model(CASE, THETA, b=1.0), **SAMPLED)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u) and np.array_equal(a.theta_hat, b.theta_hat)


@pytest.mark.parametrize("law", LAWS, ids=lambda law: law.name)
def test_b_of_one_in_continuous_time_is_today_s_loop_to_rounding(law):
    """In continuous time the generator's common subexpressions no longer share -u between the plant and
    Huang's rate (which sees b u): the same numbers to rounding (measured: 4.4e-16 in theta_hat); bit for bit for
    the laws whose rate does not use u."""
    plant = ac.Plant(2, CASE, THETA)
    a = ac.simulate(plant, K, law, COS, x0=[0.5, 0.0], t_end=4.0, model=ac.Model(CASE, THETA))
    b = ac.simulate(plant, K, law, COS, x0=[0.5, 0.0], t_end=4.0, model=ac.Model(CASE, THETA, b=1.0))
    if law.name == "huang":
        assert np.abs(a.theta_hat - b.theta_hat).max() < 1e-14 and np.abs(a.u - b.u).max() < 1e-13
    else:
        assert np.array_equal(a.theta_hat, b.theta_hat) and np.array_equal(a.u, b.u)


@pytest.mark.parametrize("law", LAWS, ids=lambda law: law.name)
def test_a_known_gain_gives_the_unit_gain_loop_with_u_divided_by_b(law):
    """A truth x2' = 2.5 u - ... compensated with b = 2.5 is the unit-gain loop: the same x and theta_hat (to
    rounding) with u / 2.5; compensated without b, it is not."""
    unit = ac.simulate(ac.Plant(2, CASE, THETA), K, law, COS, x0=[0.5, 0.0], t_end=4.0,
                       model=ac.Model(CASE, THETA), **SAMPLED)  # fmt: skip
    truth = ac.Plant(2, CASE, THETA, b=2.5)
    known = ac.simulate(truth, K, law, COS, x0=[0.5, 0.0], t_end=4.0, model=ac.Model(CASE, THETA, b=2.5), **SAMPLED)
    assert np.abs(known.x - unit.x).max() < 1e-14 and np.abs(known.theta_hat - unit.theta_hat).max() < 1e-13
    assert np.abs(2.5 * known.u - unit.u).max() < 1e-13
    blind = ac.simulate(truth, K, law, COS, x0=[0.5, 0.0], t_end=4.0, model=ac.Model(CASE, THETA), **SAMPLED)
    assert np.abs(blind.x - unit.x).max() > 0.1


def test_the_controller_and_the_exported_c_take_b_and_tune_it():
    model = ac.Model(CASE, THETA, b=2.5)
    act = ac.Actuator(u_max=1.0)  # 1 A is 2.5 of acceleration
    law = ac.laws.Huang(q="1")
    res = ac.simulate(ac.Plant(2, CASE, THETA, b=2.5), K, law, COS, x0=[0.5, 0.0], t_end=3.0, model=model,
                      controller=ac.Sampled(ts=1e-3), actuator=act)  # fmt: skip
    Y = np.column_stack([res.extra["y1"], res.extra["y2"]])
    ctl = ac.Controller(K, law, COS, model=model, ts=1e-3, actuator=act)
    U, TH = ctl.run(res.time, Y)
    assert np.array_equal(U, res.u) and np.array_equal(TH, res.theta_hat) and np.abs(U).max() == 1.0
    if CC is None:
        pytest.skip("no C compiler (cc): the exported C is not built")
    import tempfile
    from pathlib import Path

    ex = export_c(K, law, COS, model=model, ts=1e-3, actuator=act)
    assert "model_b" in [f for f, *_ in ex.params] and "b = 2.5" in ex.files["fc_controller.h"]
    with tempfile.TemporaryDirectory() as d:
        c, p, State, real = compile_export(Path(d), ex)
        assert p.model_b[0] == 2.5
        s = State()
        assert c.fc_reset(ctypes.byref(s), ctypes.byref(p), 0.0, (real * 2)(*Y[0]), None) == 0
        assert np.abs(drive_export(c, p, s, res.time, Y, real) - res.u).max() <= 1e-12


def test_a_bad_gain_or_bad_units_are_refused_naming_the_field():
    for b, says in ((0.0, "b must be > 0"), (-2.0, "b must be > 0"), (float("nan"), "b must be finite")):
        with pytest.raises(InputError, match=says) as err:
            ac.Model(CASE, THETA, b=b)
        assert err.value.field == "b"
    cases = [
        ({"theta": ["A", "A/rad"]}, "units.theta", "units.theta has 2 units but the basis has 3 functions"),
        ({"u": 3}, "units.u", "units.u must be a text"),
        ({"volts": "V"}, "units.volts", "units has no key"),
        ({"x": "rad"}, "units.x", "units.x must be a list of texts"),
        ("A", "units", "units must be a table"),
    ]
    for units, field, says in cases:
        with pytest.raises(InputError, match=says) as err:
            ac.Model(CASE, THETA, units=units)
        assert err.value.field == field
    with pytest.raises(InputError, match=r"units.x has 3 units but the plant has order 2") as err:
        ac.simulate(ac.Plant(2, CASE, THETA), K, ac.laws.SpeedGradient(), COS, x0=[0.5, 0.0], t_end=0.1,
                    model=ac.Model(CASE, THETA, units={"x": ["rad", "rad/s", "rad/s^2"]}))  # fmt: skip
    assert err.value.field == "units.x"


SCENARIO_MODEL = """[model]
basis = ["sign(x2)", "x1", "x2"]
nominal = [0.3, 0.1, 0.3]
b = 2.5
units = {x = ["rad", "rad/s"], u = "A", theta = ["rad/s^2", "1/s^2", "1/s"]}

"""


def test_units_and_b_go_into_check_the_result_files_and_the_exported_header(tmp_path, capsys):
    text = packaged("yoo-yang-2005").read_text().replace("[metrics]\n", SCENARIO_MODEL + "[metrics]\n")
    text = text.replace("[plant]\n", "[plant]\nb = 2.5\n", 1)
    sc = loads(text)
    assert loads(sc.to_toml()).realism.model.units == sc.realism.model.units  # the scenario file round trip
    path = tmp_path / "drive.toml"
    path.write_text(text)
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "units: y: x1 [rad], x2 [rad/s]; u [A]; theta_hat: theta_hat1 [rad/s^2]" in out and "b = 2.5" in out
    res = sc.run(sc.laws[2])
    assert res.info["model"] == {"b": 2.5, "units": {"x": ["rad", "rad/s"], "u": "A",
                                                     "theta": ["rad/s^2", "1/s^2", "1/s"]}}  # fmt: skip
    res.save(tmp_path / "run.npz")
    again = ac.Result.load(tmp_path / "run.npz")
    assert again.info["model"]["units"]["u"] == "A"
    from adaptcomp.deploy.export import export_scenario

    ex = export_scenario(sc, "proposed", ts=1e-3)
    h = ex.files["fc_controller.h"]
    assert "units: y: x1 [rad], x2 [rad/s]; u [A]" in h and "x2' = b u - theta^T phi(x) with b = 2.5" in h
    assert "Units: y: x1 [rad]" in ex.files["README.md"]


def test_the_model_s_gain_is_a_sweep_axis_whose_rows_are_single_runs():
    text = packaged("yoo-yang-2005").read_text().replace("[metrics]\n", SCENARIO_MODEL + "[metrics]\n")
    text = text.replace("[plant]\n", "[plant]\nb = 2.5\n", 1)
    sc = loads(text)
    df = ac.sweep(sc, {"model.b": [2.0, 2.5]}, metrics=["rms_e1", "theta_hat_final1"], progress=False)
    for b in (2.0, 2.5):
        one = loads(text.replace("b = 2.5\nunits", f"b = {b}\nunits"))
        assert one.realism.model.b == b
        direct = one.run(one.laws[2]).metrics(**one.metrics)
        row = df[(df["model.b"] == b) & (df["law"] == "proposed")].iloc[0]
        assert row["rms_e1"] == pytest.approx(direct["rms_e1"], rel=1e-12)
        assert row["theta_hat_final1"] == pytest.approx(direct["theta_hat_final1"], rel=1e-12)
    with pytest.raises(InputError, match="model.b"):
        ac.sweep(sc, {"model.b": [0.0]}, progress=False)


def test_a_model_s_bad_units_are_shown_as_given_and_called_per_state_or_per_parameter():
    basis, nominal = ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]
    for units, field, says in (
        (5, "units", 'units must be a table of x, u and theta, e.g. {u = "A"}, got 5'),
        ({"u": 3}, "units.u", 'units.u must be a text such as "A" or "N m", got 3'),
        ({"x": "rad"}, "units.x", "units.x must be a list of texts, one per state, got 'rad'"),
        ({"theta": [1, 2, 3]}, "units.theta", "units.theta must be a list of texts, one per parameter, got [1, 2, 3]"),
    ):
        with pytest.raises(InputError) as err:
            ac.Model(basis, nominal, units=units)
        assert err.value.field == field and str(err.value) == says


def test_a_model_s_repr_shows_each_setting_given_and_no_other():
    assert repr(ac.Model(["sign(x2)", "x1"], [0.3, 1])) == "Model(basis=['sign(x2)', 'x1'], nominal=[0.3, 1.0])"
    m = ac.Model(["a*x1", "x2"], [1, 2], constants={"a": 2.0}, names=["k [1/s^2]", "c [1/s]"], b=2.5,
                 units={"u": "A"})  # fmt: skip
    assert repr(m) == ("Model(basis=['a*x1', 'x2'], nominal=[1.0, 2.0], constants={'a': 2.0}, "
                       "names=['k [1/s^2]', 'c [1/s]'], b=2.5, units={'u': 'A'})")  # fmt: skip


def test_a_model_s_view_is_a_plant_of_its_constants_and_names_and_its_errors_say_nominal_for_theta():
    m = ac.Model(["a*x1", "x2"], [1, 2], constants={"a": 2.0}, names=["k [1/s^2]", "c [1/s]"])
    p = m.view(2)
    assert p.constants == {"a": 2.0} and p.names == ["k [1/s^2]", "c [1/s]"] and p.theta.tolist() == [1.0, 2.0]
    with pytest.raises(InputError) as err:
        ac.Model(["sign(x2)", "x1", "x2"], [0.3, "x", 0.3])
    assert err.value.field == "nominal[1]" and str(err.value) == "nominal[1] must be a number, got 'x'"
    # only the first "theta", the setting's name, is the nominal: a constant named theta... in the basis stays
    with pytest.raises(InputError) as err:
        ac.Model(["thetac*x1", "x2"], [1.0], constants={"thetac": 2.0})
    assert err.value.field == "nominal" and str(err.value) == (
        "nominal has 1 values but 2 are needed (one per basis function; the basis has 2: ['thetac*x1', 'x2'])"
    )
    with pytest.raises(InputError) as err:  # an error of the basis is the basis's
        ac.Model(["sign(x2)", "x1", "foo(x2)"], [0.3, 0.1, 0.3])
    assert err.value.field == "basis[2]" and str(err.value).startswith("basis function 3 (phi3) 'foo(x2)'")
