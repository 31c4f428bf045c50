"""Realism (docs/realism.md): truth separate from model, sampled-data control, sensors, actuator, friction."""

import logging
import math
import re
import warnings

import numpy as np
import pandas as pd
import pytest
import scipy.signal as ss

import adaptcomp as ac
from _helpers import numpy_rk4
from adaptcomp.errors import InputError
from adaptcomp.files.scenario import Scenario, loads
from adaptcomp.parts.sensors import standard_normal
from adaptcomp.sweep.axes import SweepError, parse_axis

CTL = ac.LinearizingControl(gains=[10.0, 5.0])
REF = ac.Reference("cos(t)")
IDEAL = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
BASIS = ["sign(x2)", "x1", "x2"]
LUGRE = ac.friction.LuGre(sigma0=1e5, sigma1=316.2, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.01)


def test_truth_equal_to_the_model_gives_todays_numbers_bit_for_bit():
    model = ac.Model(BASIS, [0.3, 0.1, 0.3])
    for law in (ac.laws.SpeedGradient(gamma=120), ac.laws.Huang(q="1"), ac.laws.Gradient(gamma=10)):
        a = ac.simulate(IDEAL, CTL, law, REF, x0=[0.5, 0.0], t_end=3)
        b = ac.simulate(IDEAL, CTL, law, REF, x0=[0.5, 0.0], t_end=3, model=model)
        assert np.array_equal(a.x, b.x) and np.array_equal(a.theta_hat, b.theta_hat) and np.array_equal(a.u, b.u)


def test_the_sampled_loop_of_a_linear_plant_is_the_exact_zoh_discretisation():
    plant = ac.Plant(2, ["x1"], [0.0])
    ts = 0.01
    res = ac.simulate(plant, CTL, ac.laws.NoCompensation(), ac.Reference("0"), x0=[1.0, 0.5], t_end=3,
                      controller=ac.Sampled(ts=ts, substeps=100))  # fmt: skip
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    Ad, Bd, *_ = ss.cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), ts, method="zoh")
    x, X = np.array([1.0, 0.5]), []
    for _ in range(301):
        X.append(x)
        x = Ad @ x + Bd[:, 0] * (-np.array([10.0, 5.0]) @ x)
    assert res.x.shape == (301, 2)
    assert np.max(np.abs(np.array(X) - res.x)) < 1e-10
    assert np.allclose(res.u, -res.x @ np.array([10.0, 5.0]), rtol=0, atol=1e-13)  # u_k from x(t_k): no delay


def test_the_sampled_mode_converges_to_the_continuous_mode_at_first_order_in_ts():
    plant = ac.Plant(2, ["tanh(5*x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    law = ac.laws.SpeedGradient(gamma=120)
    cont = ac.simulate(plant, CTL, law, REF, x0=[0.5, 0.0], t_end=5, dt=1e-4)
    errors = []
    for ts in (4e-3, 2e-3, 1e-3):
        m = int(round(ts / 1e-4))
        s = ac.simulate(plant, CTL, law, REF, x0=[0.5, 0.0], t_end=5, controller=ac.Sampled(ts=ts, substeps=m))
        errors.append(np.max(np.abs(s.theta_hat - cont.theta_hat[::m])))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(1.8 < q < 2.2 for q in ratios), (errors, ratios)


def test_the_sg_integral_at_a_sample_sums_the_earlier_samples_only():
    """c_{k+1} = c_k + Ts rate(y_k): theta_hat_k = theta_hat0 - Gamma Ts sum_{j<k} phi_j s_j - Gamma_P phi_k s_k."""
    plant = ac.Plant(2, ["x1", "x2"], [0.1, 0.3])
    law = ac.laws.SpeedGradient(gamma=5.0, gamma_p=2.0)
    ts = 0.01
    res = ac.simulate(plant, CTL, law, REF, x0=[0.5, 0.0], t_end=1, controller=ac.Sampled(ts=ts, substeps=10))
    prod = res.phi * res.s[:, None]
    integral = np.vstack([np.zeros(2), np.cumsum(prod, axis=0)[:-1]]) * ts
    expect = -5.0 * integral - 2.0 * prod
    assert np.max(np.abs(res.theta_hat - expect)) < 1e-12


def test_lugre_converges_in_h_and_a_step_past_the_limit_is_warned():
    """With the law sampled (sgn(y2) read at the samples only), the plant's RK4 at h = 1e-6 and 5e-7 agree."""
    plant = ac.Plant(2, friction=LUGRE, forces=["0.1*x1"])
    model = ac.Model(BASIS, [0.3, 0.1, 0.3])
    law = ac.laws.SpeedGradient(gamma=120)
    a = ac.simulate(plant, CTL, law, REF, x0=[0.5, 0.0], t_end=0.5, model=model,
                    controller=ac.Sampled(ts=1e-3, substeps=1000))  # fmt: skip
    b = ac.simulate(plant, CTL, law, REF, x0=[0.5, 0.0], t_end=0.5, model=model,
                    controller=ac.Sampled(ts=1e-3, substeps=2000))  # fmt: skip
    assert a.x.shape == b.x.shape == (501, 2)
    assert np.max(np.abs(a.x - b.x)) < 1e-9 and np.max(np.abs(a.theta_hat - b.theta_hat)) < 1e-9
    assert "warnings" not in a.info
    with pytest.warns(ac.StiffnessWarning, match="stable only for h <"):
        c = ac.simulate(plant, CTL, law, REF, x0=[0.5, 0.0], t_end=0.5, model=model,
                        controller=ac.Sampled(ts=1e-3, substeps=50), on_divergence="return")  # fmt: skip
    assert any("stable only" in w for w in c.info["warnings"])


def test_lugre_past_the_limit_is_reported_after_the_run_from_the_bristle_state():
    plant = ac.Plant(2, friction=LUGRE)
    model = ac.Model(BASIS, [0.3, 0.0, 0.3])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = ac.simulate(plant, CTL, ac.laws.NoCompensation(), REF, x0=[0.5, 0.0], t_end=1, model=model,
                          controller=ac.Sampled(ts=1e-3, substeps=50), on_divergence="return")  # fmt: skip
    messages = [str(w.message) for w in caught if issubclass(w.category, ac.StiffnessWarning)]
    assert any("beyond its physical range" in m for m in messages)
    w = res.info and res.info["warnings"]
    assert len(w) == 2  # before (from the bound) and after (from |w| > Fs/sigma0)


def test_static_friction_models_equal_a_numpy_rk4_of_their_formulas():
    fc, fs, vs, s2, k = 0.3, 0.45, 0.01, 0.3, 0.1

    def stribeck(v):
        return (fc + (fs - fc) * np.exp(-((v / vs) ** 2))) * np.sign(v) + s2 * v

    plant = ac.Plant(2, friction=ac.friction.Stribeck(Fc=fc, Fs=fs, vs=vs, sigma2=s2), forces=[f"{k}*x1"])
    model = ac.Model(BASIS, [0.3, 0.1, 0.3])
    res = ac.simulate(plant, CTL, ac.laws.NoCompensation(), REF, x0=[0.5, 0.0], t_end=2, dt=1e-4, model=model)

    def f(t, y):
        u = -np.cos(t) - np.array([10.0, 5.0]) @ (y - np.array([np.cos(t), -np.sin(t)]))
        return np.array([y[1], u - stribeck(y[1]) - k * y[0]])

    assert np.max(np.abs(res.x - numpy_rk4(f, [0.5, 0.0], 1e-4, 20000))) < 1e-9
    # Coulomb + viscous is the paper's model class: the same as the ideal plant, to rounding
    coul = ac.Plant(2, friction=ac.friction.Coulomb(Fc=0.3, sigma2=0.3), forces=["0.1*x1"])
    law = ac.laws.SpeedGradient(gamma=120)
    a = ac.simulate(coul, CTL, law, REF, x0=[0.5, 0.0], t_end=3, model=model)
    b = ac.simulate(IDEAL, CTL, law, REF, x0=[0.5, 0.0], t_end=3)
    assert np.max(np.abs(a.x - b.x)) < 1e-12 and np.max(np.abs(a.theta_hat - b.theta_hat)) < 1e-10


def test_karnopp_holds_a_stuck_mass_until_the_force_exceeds_fs():
    plant = ac.Plant(2, friction=ac.friction.Karnopp(Fc=0.3, Fs=0.45, dv=1e-3))
    model = ac.Model(["sign(x2)"], [0.3])
    zero = ac.LinearizingControl(gains=[1e-3, 1e-3])
    # a ramp of force u = x1d'' = 0.2 t: stuck while 0.2 t <= 0.45, then it slides
    ref = ac.Reference("0.2*t**3/6")
    res = ac.simulate(plant, zero, ac.laws.NoCompensation(), ref, x0=[0.0, 0.0], t_end=4, dt=1e-4, model=model)
    stuck = res.time < 2.2
    assert np.max(np.abs(res.x[stuck])) < 1e-9
    assert res.x[-1, 1] > 1e-3


def test_noise_is_a_pure_function_of_seed_run_sample_and_channel_with_the_right_statistics():
    plant = ac.Plant(2, ["x1"], [0.0])
    sens = ac.Sensors(noise=[1e-3, 2e-3], seed=7, run=3)
    res = ac.simulate(plant, CTL, ac.laws.NoCompensation(), ac.Reference("0"), x0=[0.0, 0.0], t_end=100,
                      controller=ac.Sampled(ts=1e-3), sensors=sens)  # fmt: skip
    y = res.info and np.column_stack([res.extra["y1"], res.extra["y2"]])
    noise = (y - res.x) / np.array([1e-3, 2e-3])
    ref = [standard_normal(7, 3, k, 0) for k in range(50)]
    assert np.allclose(noise[:50, 0], ref, rtol=0, atol=1e-9)  # the kernel's generator is the documented one
    n = noise.shape[0]
    for c in range(2):
        v = noise[:, c]
        assert abs(v.mean()) < 4 / math.sqrt(n) and abs(v.var() - 1) < 0.02
        assert abs(np.corrcoef(v[1:], v[:-1])[0, 1]) < 4 / math.sqrt(n)  # white
    assert abs(np.corrcoef(noise[:, 0], noise[:, 1])[0, 1]) < 4 / math.sqrt(n)  # channels independent
    again = ac.simulate(plant, CTL, ac.laws.NoCompensation(), ac.Reference("0"), x0=[0.0, 0.0], t_end=100,
                        controller=ac.Sampled(ts=1e-3), sensors=sens)  # fmt: skip
    assert np.array_equal(again.x, res.x)
    other = ac.simulate(plant, CTL, ac.laws.NoCompensation(), ac.Reference("0"), x0=[0.0, 0.0], t_end=1,
                        controller=ac.Sampled(ts=1e-3),
                        sensors=ac.Sensors(noise=[1e-3, 2e-3], seed=7, run=4))  # fmt: skip
    assert not np.array_equal(other.x, res.x[: other.x.shape[0]])


def test_quantization_and_the_velocity_difference_follow_the_convention():
    q, ts = 1e-3, 1e-3
    sens = ac.Sensors(quantize={"x1": q}, velocity="difference")
    res = ac.simulate(IDEAL, CTL, ac.laws.SpeedGradient(gamma=120), REF, x0=[0.5, 0.0], t_end=2,
                      controller=ac.Sampled(ts=ts, substeps=5), sensors=sens)  # fmt: skip
    y1, y2 = res.extra["y1"], res.extra["y2"]
    assert np.array_equal(y1, q * np.rint(res.x[:, 0] / q))
    assert y2[0] == 0.0 and np.allclose(y2[1:], np.diff(y1) / ts, rtol=0, atol=1e-9)
    tau = 5e-3
    filt = ac.simulate(IDEAL, CTL, ac.laws.SpeedGradient(gamma=120), REF, x0=[0.5, 0.0], t_end=2,
                       controller=ac.Sampled(ts=ts, substeps=5),
                       sensors=ac.Sensors(quantize={"x1": q}, velocity="filtered", tau=tau))  # fmt: skip
    f1, f2 = filt.extra["y1"], filt.extra["y2"]
    a = math.exp(-ts / tau)
    expect = [0.0]
    for k in range(1, f1.size):
        expect.append(a * expect[-1] + (1 - a) * (f1[k] - f1[k - 1]) / ts)
    assert np.allclose(f2, expect, rtol=0, atol=1e-9)


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_saturation_holds_and_huang_sees_the_applied_u(mode):
    kw = {"controller": ac.Sampled(ts=1e-3, substeps=1)} if mode == "sampled" else {}
    act = ac.Actuator(u_max=1.5)
    res = ac.simulate(IDEAL, CTL, ac.laws.Huang(q="1"), REF, x0=[0.5, 0.0], t_end=20, actuator=act, **kw)
    free = ac.simulate(IDEAL, CTL, ac.laws.Huang(q="1"), REF, x0=[0.5, 0.0], t_end=20, **kw)
    assert np.max(np.abs(res.u)) <= 1.5
    assert np.max(np.abs(res.extra["u_cmd"])) > 1.5 * 1.3  # the limit was active
    # Huang's observer uses the applied u: its estimate converges as without the limit
    assert np.max(np.abs(res.theta_hat[-1] - free.theta_hat[-1])) < 0.01
    assert np.linalg.norm(res.theta_hat[-1] - IDEAL.theta) < 0.06


def test_rate_limit_and_delay():
    ts, rate = 1e-3, 20.0
    res = ac.simulate(IDEAL, CTL, ac.laws.SpeedGradient(gamma=120), REF, x0=[0.5, 0.0], t_end=3,
                      controller=ac.Sampled(ts=ts, delay=True),
                      actuator=ac.Actuator(u_max=3.0, rate_max=rate))  # fmt: skip
    assert res.u[0] == 0.0  # with the delay, u_0 = 0
    assert np.max(np.abs(np.diff(res.u))) <= rate * ts * (1 + 1e-12)
    assert np.max(np.abs(res.u)) <= 3.0
    with pytest.raises(InputError, match="rate limit needs a sampled-data controller"):
        ac.simulate(IDEAL, CTL, ac.laws.SpeedGradient(), REF, x0=[0.5, 0.0], t_end=1,
                    actuator=ac.Actuator(rate_max=rate))  # fmt: skip


def test_the_new_metrics_agree_between_a_run_and_a_batch():
    sc = Scenario.build(IDEAL, CTL, {"sg": ac.laws.SpeedGradient(gamma=120)}, REF, [0.5, 0.0], t_end=4,
                        metrics={"window_start": 1.0, "window_end": 3.0}, controller=ac.Sampled(ts=1e-3),
                        sensors=ac.Sensors(noise=[0.0, 1e-3], seed=0))  # fmt: skip
    res = sc.run(sc.laws[0])
    m = res.metrics(**sc.metrics)
    keys = ["max_abs_u_window", "rms_e1", "max_abs_theta_hat1", "theta_hat_slope1", "max_abs_e1_window",
            "theta_tilde_final1"]  # fmt: skip
    df = ac.sweep(sc, {"sensors.seed": [0]}, metrics=keys)
    for key in ("max_abs_u_window", "rms_e1", "max_abs_theta_hat1", "theta_hat_slope1", "max_abs_e1_window",
                "theta_tilde_final1"):  # fmt: skip
        assert df[key][0] == pytest.approx(m[key], rel=1e-9, abs=1e-15), key
    t, th = res.time, res.theta_hat[:, 0]
    w = (t >= 1.0 - 1e-12) & (t <= 3.0 + 1e-12)
    assert m["theta_hat_slope1"] == pytest.approx(np.polyfit(t[w], th[w], 1)[0], rel=1e-9)
    assert m["rms_e1"] == pytest.approx(np.sqrt(np.mean(res.e[w, 0] ** 2)), rel=1e-12)


NOISY = """
name = "noisy"
[plant]
order = 2
x0 = [0.5, 0.0]
forces = ["0.1*x1"]
friction = {model = "stribeck", Fc = 0.3, Fs = 0.45, vs = 0.01, sigma2 = 0.3}
[model]
basis = ["sign(x2)", "x1", "x2"]
nominal = [0.3, 0.1, 0.3]
[controller]
ts = 0.002
substeps = 4
[sensors]
noise = [1e-4, 0.0]
seed = 0
quantize = {x1 = 1e-4}
velocity = "difference"
[actuator]
u_max = 3.0
[reference]
x1d = "cos(t)"
[control]
gains = [10.0, 5.0]
[simulation]
t_end = 4.0
[[laws]]
law = "sg"
gamma = 120
[[laws]]
law = "huang"
q = "1"
"""
EXACT = ["theta_tilde_final1", "theta_tilde_final2", "max_abs_e1_after", "max_abs_u", "max_abs_theta_hat1"]


def test_a_noisy_run_is_the_same_in_simulate_a_batch_and_a_resumed_sweep(tmp_path):
    """(Its Dask half is a test of its own, so that this one runs under mutation, which leaves Dask out.)"""
    sc = loads(NOISY)
    assert loads(sc.to_toml()).to_toml() == sc.to_toml()
    axes = {"sensors.seed": [0, 1, 2, 3], "controller.ts": [0.002, 0.004]}
    kw = dict(metrics=EXACT, chunk_size=3, progress=False)
    full = ac.sweep(sc, axes, out=tmp_path / "a", **kw)
    assert (full["status"] == "ok").all()
    for _, row in full.iloc[[0, 5, 11, 14]].iterrows():
        spec = next(s for s in sc.laws if s.label == row["law"])
        ts = row["controller.ts"]
        res = ac.simulate(sc.plant, sc.control, spec.law, sc.reference, x0=sc.x0, t_end=4.0, model=sc.realism.model,
                          controller=ac.Sampled(ts=ts, substeps=4), actuator=sc.realism.actuator,
                          sensors=ac.Sensors(noise=[1e-4, 0.0], seed=int(row["sensors.seed"]),
                                             quantize={"x1": 1e-4}, velocity="difference"))  # fmt: skip
        m = res.metrics()
        for key in EXACT:
            assert row[key] == m[key], key  # bit for bit
    chunks = sorted((tmp_path / "a" / "chunks").glob("L*.parquet"))
    chunks[1].unlink()
    (tmp_path / "a" / "results.parquet").unlink()
    pd.testing.assert_frame_equal(ac.sweep(sc, axes, out=tmp_path / "a", **kw), full)


def test_a_noisy_sweep_is_the_same_on_dask(tmp_path):
    distributed = pytest.importorskip("distributed", reason="the optional extra adaptcomp[dask] is not installed")
    sc = loads(NOISY)
    axes = {"sensors.seed": [0, 1, 2, 3], "controller.ts": [0.002, 0.004]}
    kw = dict(metrics=EXACT, chunk_size=3, progress=False)
    full = ac.sweep(sc, axes, **kw)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR) as cluster:  # fmt: skip
        remote = ac.sweep(sc, axes, scheduler=cluster.scheduler_address, out=tmp_path / "d", **kw)
    pd.testing.assert_frame_equal(remote, full)


def test_realism_axes_are_checked():
    sc = loads(NOISY)
    with pytest.raises(InputError, match="does not divide|not a sample period"):
        ac.sweep(sc, {"controller.ts": [0.003]})
    with pytest.raises(InputError, match="an integer >= 0"):
        ac.sweep(sc, {"sensors.seed": [0.5]})
    with pytest.raises(InputError, match="no number 'sigma0'"):
        ac.sweep(sc, {"plant.friction.sigma0": [1.0]})
    df = ac.sweep(sc, {"actuator.u_max": [1.0, 3.0], "plant.friction.Fc": [0.2, 0.3]}, laws=["sg"],
                  metrics=["max_abs_u"])  # fmt: skip
    assert np.all(df["max_abs_u"] <= df["actuator.u_max"] + 1e-15)


def test_the_realism_study_writes_its_tables_and_figures(tmp_path):
    from adaptcomp.cli import main

    code = main(["realism", "--only", "ts,scan", "--jobs", "1", "--out", str(tmp_path)])
    assert code == 0
    text = (tmp_path / "realism.md").read_text()
    assert "## scan: the coarsest Ts before divergence" in text
    assert "| proposed (sg) | 0.1 s | 0.2 s |" in text  # the sg law's proportional part diverges first
    assert "| Huang | 0.2 s | 0.5 s |" in text
    assert (tmp_path / "figures" / "ts.png").stat().st_size > 10_000
    df = pd.read_csv(tmp_path / "realism.csv")
    assert set(df["condition"]) == {"ts", "scan"} and len(df) == 3 * 4 + 3 * 10
    ok = df[(df["condition"] == "ts") & (df["status"] == "ok")]
    assert len(ok) == 12 and ok["max_abs_e1_after"].max() < 0.07
    assert main(["realism", "--only", "nope", "--out", str(tmp_path)]) == 2


def test_a_model_with_the_truth_s_basis_keeps_the_truth_s_theta():
    """Truth and model share the basis but not theta: without compensation (the law never reads theta) the loop
    must be the truth's, i.e. the same as the run whose model is the truth itself, and not the model's."""
    truth = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.6, 0.2, 0.6])
    model = ac.Model(["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    args = (ac.LinearizingControl(gains=[10.0, 5.0]), ac.laws.NoCompensation(), ac.Reference("cos(t)"))
    kw = dict(x0=[0.5, 0.0], t_end=3.0, dt=1e-3)
    with_model = ac.simulate(truth, *args, model=model, **kw)
    alone = ac.simulate(truth, *args, **kw)
    as_model = ac.simulate(ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]), *args, **kw)
    assert np.max(np.abs(with_model.x - alone.x)) < 1e-12
    assert np.max(np.abs(with_model.x - as_model.x)) > 1e-2
    b2 = ac.simulate(ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.6, 0.2, 0.6], b=2.0), *args, model=model, **kw)
    assert np.max(np.abs(b2.x - alone.x)) > 1e-2  # the input gain reaches the truth with a model too


def test_a_reference_model_in_a_sampled_loop_with_a_velocity_difference_keeps_its_states():
    """The memory of the velocity difference sits after the reference model's states: the reference must be the
    same whatever the sensors, and the loop close to the one that measures the velocity."""
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    ref = ac.ReferenceModel("1", poles=[-5.0, -6.0])
    kw = dict(x0=[0.0, 0.0], t_end=3.0, controller=ac.Sampled(ts=1e-3, substeps=4))
    measured = ac.simulate(plant, CTL, ac.laws.SpeedGradient(gamma=20), ref, **kw)
    diff = ac.simulate(plant, CTL, ac.laws.SpeedGradient(gamma=20), ref, sensors=ac.Sensors(velocity="difference"),
                       **kw)  # fmt: skip
    assert np.array_equal(measured.xd, diff.xd)  # the reference model does not see the sensors
    assert abs(diff.xd[-1, 0] - 1.0) < 1e-3 and diff.x[-1, 0] > 0.5  # it moved towards the reference
    assert np.max(np.abs(diff.x - measured.x)) < 1e-2  # and a 1 ms difference is close to the true velocity


def test_each_realism_axis_reaches_its_number_and_names_what_the_base_lacks(tmp_path):
    """From the mutation run of sweep/axes.py (27 survivors in _realism_target): which number each realism
    path varies, its rule at the edge, each part the base scenario lacks named, and the numbers reaching the
    loop (a sweep of plant.b and model.nominal[1] against simulate, bit for bit)."""
    sc = loads(NOISY)
    fields = sc.plant.friction.fields
    for path, name, index, rule in [
        ("plant.friction.vs", "friction", fields.index("vs"), "positive"),
        ("plant.friction.sigma2", "friction", fields.index("sigma2"), "nonnegative"),
        ("model.nominal[2]", "theta", 2, "real"),
        ("controller.ts", "ctl_ts", 0, "positive"),
        ("controller.substeps", "ctl_ts", 1, "count"),
        ("sensors.noise[1]", "sens_sigma", 1, "nonnegative"),
        ("sensors.seed", "sens_seed", 0, "integer"),
        ("sensors.run", "sens_seed", 1, "integer"),
        ("sensors.quantize.x1", "sens_q_1", 0, "positive"),
        ("actuator.u_max", "act_u_max", 0, "positive"),
    ]:
        ax = parse_axis(path, [1.0], sc)
        assert (ax.kind, ax.name, ax.index, ax.rule) == ("param", name, index, rule), path
    assert parse_axis("plant.friction.sigma2", [0.0], sc).values.tolist() == [0.0]  # >= 0 for sigma2
    with pytest.raises(SweepError, match=r"axis 'plant.friction.vs': the values must be > 0, got 0.0"):
        parse_axis("plant.friction.vs", [0.0], sc)  # > 0 for vs
    with pytest.raises(SweepError, match=r"index 3 is out of range: model.nominal has 3 values"):
        parse_axis("model.nominal[3]", [1.0], sc)
    with pytest.raises(SweepError, match="the base plant gives no input gain b; set plant.b"):
        parse_axis("plant.b", [1.0], sc)
    bare = loads(
        'name = "bare"\n[plant]\norder = 2\nx0 = [0.5, 0.0]\nbasis = ["sign(x2)"]\ntheta = [0.3]\n'
        '[reference]\nx1d = "cos(t)"\n[control]\ngains = [10.0, 5.0]\n[simulation]\nt_end = 4.0\n'
        '[[laws]]\nlaw = "huang"\nq = "1"\n'
    )  # no friction, model or controller
    for path, message in [
        ("plant.friction.Fc", "the base plant has no friction model ([plant.friction])"),
        ("model.nominal[0]", "the base scenario has no [model]"),
        ("controller.ts", "the base scenario has no [controller]: it runs in continuous time"),
        ("sensors.seed", "the base scenario has no [sensors]"),
        ("actuator.u_max", "the base scenario has no [actuator]"),
        ("sensors.tau", "the base scenario has no [sensors]"),
    ]:
        with pytest.raises(SweepError, match=re.escape(f"axis {path!r}: {message}")):
            parse_axis(path, [1.0], bare)
    quiet = loads(NOISY.replace("noise = [1e-4, 0.0]\n", ""))
    for scenario, path, message in [
        (
            quiet,
            "sensors.noise[0]",
            "the base sensors have no noise; give sensors.noise in the base scenario to vary it",
        ),
        (sc, "sensors.noise[2]", "index 2 is out of range: the plant has 2 channels"),
        (sc, "sensors.tau", "the base sensors have no filter (velocity = 'filtered', tau)"),
        (
            sc,
            "sensors.quantize.x2",
            "the base sensors do not quantize x2; give sensors.quantize.x2 in the base scenario",
        ),
        (
            sc,
            "actuator.rate_max",
            "the base scenario gives no actuator.rate_max; set it in the base scenario to vary it",
        ),
    ]:
        with pytest.raises(SweepError, match=re.escape(f"axis {path!r}: {message}")):
            parse_axis(path, [1.0], scenario)
    filtered = loads(NOISY.replace('velocity = "difference"', 'velocity = "filtered"\ntau = 0.01'))
    ax = parse_axis("sensors.tau", [0.02], filtered)
    assert (ax.kind, ax.name, ax.index, ax.rule) == ("param", "sens_tau", 0, "positive")
    # the numbers reach the loop: b = 2 with b swept to 1.5, and the model's second nominal theta
    with_b = loads(NOISY.replace("order = 2\n", "order = 2\nb = 2.0\n"))
    axes = {"plant.b": [1.5], "model.nominal[1]": [0.25]}
    df = ac.sweep(with_b, axes, laws=["sg"], metrics=EXACT, progress=False)
    rz = with_b.realism
    plant = ac.Plant(2, b=1.5, forces=["0.1*x1"], friction=with_b.plant.friction)
    res = ac.simulate(plant, with_b.control, with_b.laws[0].law, with_b.reference, x0=with_b.x0, t_end=4.0,
                      model=ac.Model(rz.model.basis, [0.3, 0.25, 0.3]), controller=rz.controller,
                      sensors=rz.sensors, actuator=rz.actuator)  # fmt: skip
    m = res.metrics()
    assert [df.iloc[0][k] for k in EXACT] == [m[k] for k in EXACT]


def test_each_axis_rule_holds_at_its_edges():
    """From the mutation run of sweep/axes.py (rule_violation's bounds): each rule's edge values, taken or
    refused with the rule's words."""
    sc = loads(NOISY)
    with_b = loads(NOISY.replace("order = 2\n", "order = 2\nb = 2.0\n"))
    for scenario, path, taken, refused, words in [
        (sc, "sensors.quantize.x1", [1e-300], [0.0], "> 0"),
        (sc, "actuator.u_max", [1e-300], [0.0], "> 0"),
        (sc, "sensors.noise[0]", [0.0], [-1e-300], ">= 0"),
        (with_b, "plant.b", [1.0, -1.0], [0.0], "!= 0"),
        (sc, "sensors.seed", [0, 1000, 2**53 - 1], [2**53, -1, 0.5], "an integer >= 0"),
        (sc, "controller.substeps", [1, 2, 1e6], [0, 1.5, 1e6 + 1], "an integer >= 1"),
    ]:
        values = parse_axis(path, taken, scenario).values  # floats, however the grid was written
        assert values.dtype == np.float64 and values.tolist() == [float(v) for v in taken], path
        for v in refused:
            with pytest.raises(SweepError, match=re.escape(f"the values must be {words}, got {float(v)!r}")):
                parse_axis(path, [v], scenario)


def test_a_model_s_own_constants_are_its_own():
    """From the mutation run of loop.py (_build's model_c_ blocks, 7 survivors: no test gave a model
    constants). The model's c and the truth's c are two numbers: the model's basis reads its own, as written
    inline; the truth keeps its c; and a sweep of plant.theta[0] beside a model varies the truth's theta
    (sweep/axes.py's _target, 38)."""
    truth = ac.Plant(2, ["sign(x2)", "x1 - c"], [0.3, 0.2], constants={"c": 1.0})
    args = (CTL, ac.laws.SpeedGradient(gamma=20), ac.Reference("cos(t)"))
    kw = dict(x0=[0.5, 0.0], t_end=2.0)
    named = ac.simulate(truth, *args, model=ac.Model(["sign(x2)", "x1 - c"], [0.3, 0.1], constants={"c": 0.5}), **kw)
    inline = ac.simulate(truth, *args, model=ac.Model(["sign(x2)", "x1 - 0.5"], [0.3, 0.1]), **kw)
    assert np.array_equal(named.x, inline.x) and np.array_equal(named.theta_hat, inline.theta_hat)
    other = ac.simulate(truth, *args, model=ac.Model(["sign(x2)", "x1 - c"], [0.3, 0.1], constants={"c": 0.2}), **kw)
    assert np.abs(other.theta_hat - named.theta_hat).max() > 1e-3
    sc = loads(
        'name = "m"\n[plant]\norder = 2\nx0 = [0.5, 0.0]\nbasis = ["sign(x2)", "x1"]\ntheta = [0.3, 0.2]\n'
        '[model]\nbasis = ["sign(x2)", "x1", "x2"]\nnominal = [0.3, 0.1, 0.3]\n[reference]\nx1d = "cos(t)"\n'
        '[control]\ngains = [10.0, 5.0]\n[simulation]\nt_end = 2.0\n[[laws]]\nlaw = "sg"\ngamma = 20\n'
    )
    df = ac.sweep(sc, {"plant.theta[0]": [0.6]}, metrics=EXACT, progress=False)
    res = ac.simulate(ac.Plant(2, ["sign(x2)", "x1"], [0.6, 0.2]), sc.control, sc.laws[0].law, sc.reference,
                      x0=sc.x0, t_end=2.0, model=sc.realism.model)  # fmt: skip
    m = res.metrics()
    assert [df.iloc[0][k] for k in EXACT] == [m[k] for k in EXACT]


def test_a_sample_period_axis_must_divide_the_span_from_t0_within_its_tolerance():
    """From the mutation run of sweep/axes.py (rule_violation's sample-period check): the span is t_end - t0,
    one sample may fill it, and 'divides' is within 1e-9 * max(1, span) of a whole number of samples."""
    late = loads(NOISY.replace("t_end = 4.0", "t0 = 1.0\nt_end = 5.0"))  # span 4
    for ts in (4.0, 0.002, 0.002 + 5e-13):  # one sample; 2,000; 2,000 off by 1e-9 in all (below 4e-9)
        assert parse_axis("controller.ts", [ts], late).values.tolist() == [ts]
    with pytest.raises(SweepError, match=re.escape("0.003 is not a sample period that divides the run's span "
                                                   "t_end - t0 = 4.0")):  # fmt: skip
        parse_axis("controller.ts", [0.003], late)  # 6 / 0.003 is whole: the span is not t_end + t0
    short = loads(NOISY.replace("t_end = 4.0", "t_end = 1.0"))  # span 1: the tolerance is 1e-9, not 2e-9
    with pytest.raises(SweepError, match="is not a sample period that divides the run's span t_end - t0 = 1.0"):
        parse_axis("controller.ts", [0.001 + 1.5e-12], short)
    with pytest.raises(SweepError, match=r"law 'sg' has no constant 'a' \(its constants: none\)"):
        parse_axis("laws.sg.constants.a", [1.0], late)  # a law without constants at all


def test_a_law_constant_axis_names_the_law_s_own_constants():
    """From the mutation run of sweep/axes.py (_target's law constants): a constant the law does not have is
    refused with the ones it has; one it has is an axis of the law's constants."""
    sc = loads(NOISY.replace('law = "huang"\nq = "1"', 'law = "huang"\nq = "1 + a*x1**2"\nconstants = {a = 0.5}'))
    with pytest.raises(SweepError, match=re.escape("law 'huang' has no constant 'b' (its constants: a)")):
        parse_axis("laws.huang.constants.b", [1.0], sc)
    ax = parse_axis("laws.huang.constants.a", [1.0], sc)
    assert (ax.kind, ax.name, ax.law, ax.key) == ("law", "constants", 1, "a")
