"""example_main.c reproduces the scenario's sampled-data run, sensors included (issue 27, item 9).

Before, the example measured y = x exactly and ignored the scenario's noise and encoder, so it did not
reproduce the scenario's run.  Now its plant side applies the scenario's sensors, printed from the truth
loop's own measurement stage (the noise is the run's seeded normal numbers, the kernel template's C), and
the controller estimates the velocity as it does in the run."""

import shutil
import subprocess

import numpy as np
import pytest

from _helpers import SG_LAW, lugre_servo
from adaptcomp.deploy.export import export_scenario
from adaptcomp.files.scenario import loads

CC = shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine: the example is not built")
STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion"]

SERVO = lugre_servo(sigma0=1e4, sigma1=100.0, t_end=2.0, substeps=25, u_max=2.0, name="encoder-servo",
                    sensors='noise = [5e-5, 0.0]\nseed = 3\nquantize = {x1 = 1e-4}\nvelocity = "filtered"\ntau = 0.002',
                    laws=SG_LAW + '[[laws]]\nlaw = "huang"\nlabel = "Huang"\nq = "1"\n')  # fmt: skip


def _example(folder):
    exe = folder / "example"
    subprocess.run([CC, *STRICT, "-o", str(exe), str(folder / "example_main.c"), str(folder / "fc_controller.c"),
                    "-lm"], check=True)  # fmt: skip
    return np.loadtxt(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines())


@pytest.mark.parametrize("law", ["proposed", "Huang"])
def test_the_example_applies_the_scenario_s_noise_and_encoder_and_is_its_run(tmp_path, law):
    sc = loads(SERVO)
    ex = export_scenario(sc, law)
    main = ex.files["example_main.c"]
    assert "static void sense(" in main and "normal((int64_t)" in main and "rint(" in main
    ex.write(tmp_path)
    data = _example(tmp_path)
    res = sc.run(next(s for s in sc.laws if s.label == law))
    every = 20  # 2000 samples: a row every 1 %
    assert data.shape == (101, 5) and np.array_equal(data[:, 0], np.round(res.time[::every], 6))
    assert np.abs(res.u).max() == 2.0  # the limit is reached
    assert np.array_equal(data[:, 1], res.u[::every])  # bit for bit: %.17g reads back the double
    assert np.array_equal(data[-1, 2:], res.theta_hat[-1])
    y1 = res.extra["y1"]
    assert np.allclose(y1 / 1e-4, np.round(y1 / 1e-4), atol=1e-9, rtol=0)  # the run's y1 is counts of the encoder


def test_a_scenario_without_noise_or_encoder_keeps_y_equal_to_x():
    text = SERVO.replace("noise = [5e-5, 0.0]\nseed = 3\nquantize = {x1 = 1e-4}\n", "")
    ex = export_scenario(loads(text), "proposed")
    assert "sense(" not in ex.files["example_main.c"] and "y[i] = (fc_real)x[i];" in ex.files["example_main.c"]
