"""The reference model (prefilter): steps, square waves and samples give x^d and its derivatives."""

from __future__ import annotations

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp.errors import InputError
from adaptcomp.files.scenario import loads
from adaptcomp.kernel.engine import kernel
from adaptcomp.kernel.loop import assemble
from adaptcomp.parts.reference_model import ReferenceModel, sample_values

PLANT = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
K = ac.LinearizingControl(gains=[10, 5])


def run(reference, law=None, **kw):
    return ac.simulate(PLANT, K, law or ac.laws.SpeedGradient(), reference, x0=[0.5, 0.0], **{"t_end": 10.0, **kw})


def test_a_step_through_the_filter_is_its_closed_form_step_response():
    """(s + 5)(s + 6), unit DC gain: x1d = 1 - 6 e^-5t + 5 e^-6t, and x1d' its derivative."""
    res = run(ReferenceModel("1", poles=[-5.0, -6.0], xd0=[0.0, 0.0]))
    t = res.time
    assert np.max(np.abs(res.xd[:, 0] - (1 - 6 * np.exp(-5 * t) + 5 * np.exp(-6 * t)))) < 1e-11
    assert np.max(np.abs(res.xd[:, 1] - (30 * np.exp(-5 * t) - 30 * np.exp(-6 * t)))) < 1e-10


def test_a_square_wave_is_tracked_and_the_lyapunov_function_does_not_rise():
    res = run(ReferenceModel("A*sign(sin(w*t))", bandwidth=20.0, constants={"A": 1.0, "w": 1.0}), t_end=20.0)
    assert res.status == "ok"
    m = res.metrics(after=15.0)
    assert m["max_abs_e1_after"] < 0.02
    assert m["V_max_increase"] < 1e-6  # the error dynamics are those of the smooth case
    # x^d follows the command: at the end of each half period it has settled to +-1
    for t_half, level in ((np.pi - 0.01, 1.0), (2 * np.pi - 0.01, -1.0)):
        i = int(np.argmin(np.abs(res.time - t_half)))
        assert res.xd[i, 0] == pytest.approx(level, abs=1e-6)


@pytest.mark.parametrize("interpolation", ["linear", "hold"])
def test_the_kernel_interpolates_samples_as_documented(interpolation):
    samples = [[0.0, 0.0], [0.5, 2.0], [1.0, -1.0], [3.0, 4.0]]
    ref = ReferenceModel(samples=samples, interpolation=interpolation)
    loop = assemble(PLANT, K, ac.laws.SpeedGradient(), ref)
    k = kernel(loop)
    off, size = loop.offsets()["ref_samples"]
    p = np.zeros(loop.n_params)
    p[off : off + size] = ref.parameters()["ref_samples"]
    t = np.linspace(-1.0, 4.0, 501)
    got = np.array([k.module.sampled(ti, p, off, 4, interpolation == "hold") for ti in t])
    assert np.allclose(got, sample_values(samples, t, interpolation == "hold"), atol=1e-14, rtol=0)


def test_a_scenario_gives_the_command_as_a_formula_or_a_csv_file(tmp_path):
    (tmp_path / "r.csv").write_text("t,r\n0,0\n1,1\n5,1\n6,0\n")
    base = """
[plant]
order = 2
basis = ["sign(x2)", "x1", "x2"]
theta = [0.3, 0.1, 0.3]
x0 = [0.0, 0.0]
[reference]
{ref}
[control]
gains = [10.0, 5.0]
[simulation]
t_end = 8.0
[[laws]]
law = "sg"
"""
    sc = loads(base.format(ref='file = "r.csv"\nbandwidth = 30.0'), file=str(tmp_path / "s.toml"))
    res = sc.run(sc.laws[0])
    i = int(np.argmin(np.abs(res.time - 5.0)))
    assert res.xd[i, 0] == pytest.approx(1.0, abs=1e-3) and res.metrics()["max_abs_e1_after"] < 0.05
    sq = loads(base.format(ref='command = "max(sign(t - 1), 0)"\npoles = [-8.0, -9.0]'), file="s.toml")
    assert sq.run(sq.laws[0]).status == "ok"


BAD = {
    "x1d and command": ('x1d = "cos(t)"\ncommand = "1"', "reference.x1d", "not both"),
    "no reference": ("bandwidth = 3.0", "reference.x1d", "command = 'formula'"),
    "bandwidth without command": ('x1d = "cos(t)"\nbandwidth = 3.0', "reference.bandwidth", "reference model"),
    "poles of another order": ('command = "1"\npoles = [-1.0]', "reference.poles", "order 2"),
    "unstable poles": ('command = "1"\npoles = [1.0, -1.0]', "reference.poles", "negative real part"),
    "bandwidth and poles": ('command = "1"\nbandwidth = 2.0\npoles = [-1.0, -2.0]', "reference.poles", "not both"),
    "bandwidth zero": ('command = "1"\nbandwidth = 0.0', "reference.bandwidth", "> 0"),
    "samples not increasing": ("samples = [[0.0, 1.0], [0.0, 2.0]]", "reference.samples", "must increase"),
    "samples one column": ("samples = [1.0, 2.0]", "reference.samples", "[t, r] pairs"),
    "samples text": ('samples = [[0.0, "a"]]', "reference.samples[0][1]", "must be a number"),
    "missing file": ('file = "nowhere.csv"', "reference.file", "does not exist"),
    "file a device": ('file = "/dev/zero"', "reference.file", "not a regular file"),
    "command and file": ('command = "1"\nfile = "r.csv"', "reference.file", "not command and file"),
    "interpolation": ('samples = [[0.0, 1.0]]\ninterpolation = "cubic"', "reference.interpolation", "linear, hold"),
    "command log(t)": ('command = "log(t)"', "reference.command", "not a finite real number at t = 0"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_a_bad_reference_model_is_refused_naming_its_key(name):
    text, key, words = BAD[name]
    base = (
        '[plant]\norder = 2\nbasis = ["x1"]\ntheta = [0.1]\nx0 = [0.0, 0.0]\n[reference]\n'
        + text
        + '\n[control]\ngains = [10.0, 5.0]\n[simulation]\nt_end = 1.0\n[[laws]]\nlaw = "sg"\n'
    )
    with pytest.raises(InputError) as err:
        loads(base, file="s.toml")
    assert f"s.toml: {key}: " in str(err.value) and words in str(err.value), str(err.value)


def test_a_reference_without_derivatives_is_refused_with_the_reference_model_proposed():
    with pytest.raises(InputError, match=r"command = 'sign\(sin\(t\)\)', bandwidth = 10") as err:
        run(ac.Reference("sign(sin(t))"))
    assert err.value.field == "x1d"
