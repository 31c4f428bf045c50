"""The warning before a run whose measurement noise alone can put u at its limit (issue 30, section 2): k_i
times what one count or 3 sigma of noise moves each measured channel by, the velocity's through its
estimator, against u_max; in ``adaptcomp check``, ``simulate`` and ``sweep``."""

import math
import warnings

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import encoder_text
from adaptcomp.cli import main
from adaptcomp.files.scenario import loads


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
