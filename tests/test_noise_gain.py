"""The warning before a run whose measurement noise alone can put u at its limit (issue 30, section 2): k_i
times what one count or 3 sigma of noise moves each measured channel by, the velocity's through its
estimator, against u_max; in ``adaptcomp check``, ``simulate`` and ``sweep``."""

import math
import os
import warnings

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import encoder_text
from adaptcomp.cli import main
from adaptcomp.files.scenario import loads
from adaptcomp.parts.noise_gain import check_noise_gain, noise_terms
from adaptcomp.parts.realism import Realism


def test_the_velocity_gains_are_those_of_the_estimators_equations():
    ts, tau = 1e-3, 5e-4
    a = math.exp(-ts / tau)

    def filtered(y):  # docs/realism.md: y2_k = a y2_(k-1) + (1 - a) (y1_k - y1_(k-1)) / Ts, y1_(-1) = 0
        v, prev, out = 0.0, 0.0, []
        for yk in y:
            v = a * v + (1 - a) * (yk - prev) / ts
            prev = yk
            out.append(v)
        return np.array(out)

    def alpha_beta(y, alpha, beta):  # x^-_k = x^_(k-1) + Ts v, r = y1 - x^-, x^ = x^- + alpha r, v += beta/Ts r
        xh, v, out = 0.0, 0.0, []
        for yk in y:
            xp = xh + ts * v
            r = yk - xp
            v = v + beta / ts * r
            xh = xp + alpha * r
            out.append(v)
        return np.array(out)

    step, impulse = np.ones(20000), np.r_[1.0, np.zeros(19999)]
    g = ac.Sensors(velocity="filtered", tau=tau).velocity_gains(ts)
    assert g[0] == pytest.approx(np.max(np.abs(filtered(step))), rel=1e-12) == (1 - a) / ts
    assert g[1] == pytest.approx(math.sqrt(np.sum(filtered(impulse) ** 2)), rel=1e-12)
    assert ac.Sensors(velocity="difference").velocity_gains(ts) == (1 / ts, math.sqrt(2) / ts)
    for alpha, beta in ((0.5, 0.1), (0.2, 0.01), (1.0, 1.5)):
        g = ac.Sensors(velocity="alpha-beta", alpha=alpha, beta=beta).velocity_gains(ts)
        assert g[0] == pytest.approx(np.max(np.abs(alpha_beta(step, alpha, beta))), rel=1e-9), (alpha, beta)
        assert g[1] == pytest.approx(math.sqrt(np.sum(alpha_beta(impulse, alpha, beta) ** 2)), rel=1e-9)
    assert ac.Sensors().velocity_gains(ts) == (0.0, 0.0)


def test_check_warns_for_the_encoder_loop_and_not_for_the_paper_s(tmp_path, capsys):
    path = tmp_path / "encoder.toml"
    path.write_text(encoder_text())
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("warning: u can reach its limit"))
    # k1 q + k2 (1 - e^-2) q / Ts = 10 x 0.00153 + 5 x 1.33 = 6.65 >= 5
    assert "k2 = 5 times 1.33 (one count of x1 on the filtered velocity y2: 0.865 q/Ts = 1.33)" in line
    assert "= 6.65 >= u_max = 5 at Ts = 0.001" in line
    assert main(["check", "yoo-yang-2005"]) == 0
    assert "u can reach its limit" not in capsys.readouterr().out
    path.write_text(encoder_text(tau=2e-3))  # (1 - e^-0.5) q / Ts = 0.60: 5 x 0.60 + 10 x 0.0015 < 5
    assert main(["check", str(path)]) == 0
    assert "u can reach its limit" not in capsys.readouterr().out


def test_simulate_and_sweep_give_the_same_warning():
    sc = loads(encoder_text(t_end=2.0))
    with pytest.warns(ac.SaturationWarning, match=r"= 6\.65 >= u_max = 5") as got:
        res = sc.run(sc.laws[0])
    said = [str(w.message) for w in got if issubclass(w.category, ac.SaturationWarning)]
    assert [m for m in res.info["warnings"] if "u can reach its limit" in m] == said
    with pytest.warns(ac.SaturationWarning, match="u can reach its limit"):
        ac.sweep(sc, {"sensors.seed": [0]}, laws=["uncompensated"], metrics=["iae_e1"], progress=False)
    noisy = ac.Sensors(noise=[0.0, 0.5], seed=1)  # a measured velocity: 5 x 3 x 0.5 = 7.5 >= 5
    with pytest.warns(ac.SaturationWarning, match=r"k2 = 5 times 1.5 \(3 sigma of the noise on y2: 1.5\) = 7.5"):
        ac.simulate(sc.plant, sc.control, ac.laws.NoCompensation(), sc.reference, x0=[0.5, 0.0], t_end=0.1,
                    controller=ac.Sampled(ts=1e-3, substeps=1), sensors=noisy,
                    actuator=ac.Actuator(u_max=5.0))  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error", ac.SaturationWarning)  # no limit, or noise too small: nothing to say
        ac.simulate(sc.plant, sc.control, ac.laws.NoCompensation(), sc.reference, x0=[0.5, 0.0], t_end=0.1,
                    controller=ac.Sampled(ts=1e-3, substeps=1), sensors=noisy)  # fmt: skip
        ac.simulate(sc.plant, sc.control, ac.laws.NoCompensation(), sc.reference, x0=[0.5, 0.0], t_end=0.1,
                    controller=ac.Sampled(ts=1e-3, substeps=1), sensors=ac.Sensors(noise=[0.0, 0.1]),
                    actuator=ac.Actuator(u_max=5.0))  # fmt: skip


# -- each channel's term, and the warning's edges (written in the mutation run of noise_gain.py) -----------


CONTROL = ac.LinearizingControl(gains=[10, 5])


def test_noise_terms_number_each_measured_channel_with_its_count_and_its_noise():
    sensors = ac.Sensors(noise=[0.1, 0.0], quantize={"x1": 0.01, "x2": 0.02})  # a measured velocity
    (i1, v1, w1), (i2, v2, w2) = noise_terms(sensors, CONTROL, 1e-3)
    assert (i1, i2) == (1, 2)
    assert v1 == pytest.approx(10 * (0.01 + 3 * 0.1), rel=1e-12) and v2 == pytest.approx(5 * 0.02, rel=1e-12)
    assert w1 == "k1 = 10 times 0.31 (one count on y1: 0.01; 3 sigma of the noise on y1: 0.3)"
    assert w2 == "k2 = 5 times 0.02 (one count on y2: 0.02)"


def test_an_estimated_velocity_with_no_quantum_on_x1_carries_x1_s_noise_alone():
    ts, sigma = 1e-3, 1e-4
    sensors = ac.Sensors(noise=[sigma, 0.0], velocity="difference")  # y2 = (y1_k - y1_(k-1)) / Ts: g_n = sqrt 2 / Ts
    (i1, v1, w1), (i2, v2, w2) = noise_terms(sensors, CONTROL, ts)
    assert (i1, i2) == (1, 2)
    assert v1 == pytest.approx(10 * 3 * sigma, rel=1e-12)
    assert v2 == pytest.approx(5 * 3 * math.sqrt(2) / ts * sigma, rel=1e-12)  # 2.12
    assert w1 == "k1 = 10 times 0.0003 (3 sigma of the noise on y1: 0.0003)"
    assert w2 == "k2 = 5 times 0.424 (3 sigma of x1's noise on the difference velocity y2: 0.424)"


def test_the_warning_holds_at_u_max_exactly_and_names_the_gain_of_the_largest_term():
    sampled = ac.Sampled(ts=1e-3, substeps=1)
    at_limit = Realism(controller=sampled, sensors=ac.Sensors(noise=[0.0, 0.5]), actuator=ac.Actuator(u_max=7.5))
    with pytest.warns(ac.SaturationWarning) as got:  # 5 x 3 x 0.5 = 7.5 >= 7.5: reached
        (message,) = check_noise_gain(CONTROL, at_limit)
    assert [str(w.message) for w in got] == [message]
    assert "= 7.5 >= u_max = 7.5 at Ts = 0.001" in message and message.endswith("or a smaller k2 lowers it")
    # k1 x 3 x 0.2 = 6 on y1 against k2 x 0.01 = 0.05 on y2: k1's term is the larger, though k2's comes last
    k1_worst = Realism(controller=sampled, sensors=ac.Sensors(noise=[0.2, 0.0], quantize={"x2": 0.01}),
                       actuator=ac.Actuator(u_max=5.0))  # fmt: skip
    with pytest.warns(ac.SaturationWarning):
        (message,) = check_noise_gain(CONTROL, k1_worst)
    assert "= 6.05 >= u_max = 5" in message and message.endswith("or a smaller k1 lowers it")


def test_no_warning_without_a_limit_on_u_sensors_or_a_control():
    noisy, sampled = ac.Sensors(noise=[0.0, 0.5]), ac.Sampled(ts=1e-3, substeps=1)
    rate_only, limited = ac.Actuator(rate_max=1.0), ac.Actuator(u_max=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ac.SaturationWarning)
        assert check_noise_gain(CONTROL, Realism(controller=sampled, sensors=noisy, actuator=rate_only)) == []
        assert check_noise_gain(CONTROL, Realism(controller=sampled, actuator=limited)) == []
        assert check_noise_gain(None, Realism(controller=sampled, sensors=noisy, actuator=limited)) == []


def test_simulate_s_warning_points_at_the_line_that_called_simulate():
    if "MUTANT_UNDER_TEST" in os.environ:  # mutmut's trampolines add frames between simulate and the warning
        pytest.skip("the stack is mutmut's under mutation testing; this test is checked on plain copies")
    sc = loads(encoder_text(t_end=2.0))
    with pytest.warns(ac.SaturationWarning) as got:
        ac.simulate(sc.plant, sc.control, ac.laws.NoCompensation(), sc.reference, x0=[0.5, 0.0], t_end=0.01,
                    controller=ac.Sampled(ts=1e-3, substeps=1), sensors=ac.Sensors(noise=[0.0, 0.5]),
                    actuator=ac.Actuator(u_max=5.0))  # fmt: skip
    (w,) = [w for w in got if issubclass(w.category, ac.SaturationWarning)]
    assert w.filename == __file__
