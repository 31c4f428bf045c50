"""A scenario whose reference is a reference model, exported with --reference input (issue 27, item 4).

Before, the export refused it ("the reference is a reference model, whose states a controller does not
integrate"), although docs/deploy.md named --reference input as the way.  Now the controller takes x^d and
x1d^(n) at each sample, and the export writes the reference model as a C block of its own (fc_refmodel.c),
for a drive without a trajectory generator; the example feeds the controller from it and is the run."""

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

from adaptcomp.cli import main
from adaptcomp.deploy.export import export_scenario
from adaptcomp.errors import NotApplicable
from adaptcomp.files.scenario import loads, packaged

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine: the exported C is not built")
STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion"]


def _scenario(command='"0.5*sign(sin(0.5*t))"', extra=""):
    text = packaged("yoo-yang-2005").read_text()
    start = text.index("[reference]")
    end = text.index("\n[", start + 1)
    text = text[:start] + f"[reference]\ncommand = {command}\nbandwidth = 8.0\n{extra}" + text[end:]
    text = text.replace("[metrics]\n", "[controller]\nts = 0.001\nsubsteps = 4\n\n[metrics]\n")
    return loads(text.replace("t_end = 10.0", "t_end = 4.0"))


def test_a_reference_model_is_refused_as_a_generated_reference_with_the_way_out():
    with pytest.raises(NotApplicable, match="export with reference = 'input'.*refmodel.c") as err:
        export_scenario(_scenario(), "proposed")
    assert err.value.field == "reference"


@needs_cc
@pytest.mark.parametrize("law", ["proposed", "Huang"])
def test_the_example_fed_by_the_reference_model_block_is_the_sampled_run(tmp_path, law):
    sc = _scenario()
    ex = export_scenario(sc, law, reference="input")
    assert {"fc_refmodel.h", "fc_refmodel.c", "example_main.c"} <= set(ex.files)
    assert "fc_refmodel.c" in ex.files["README.md"] and "fc_refmodel.c -lm" in ex.files["example_main.c"]
    ex.write(tmp_path)
    exe = tmp_path / "example"
    subprocess.run([CC, *STRICT, "-o", str(exe), str(tmp_path / "example_main.c"), str(tmp_path / "fc_controller.c"),
                    str(tmp_path / "fc_refmodel.c"), "-lm"], check=True)  # fmt: skip
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    data = np.loadtxt(out)
    res = sc.run(next(s for s in sc.laws if s.label == law))
    every = int(round((data[1, 0] - data[0, 0]) / 1e-3))
    assert data.shape[0] == res.time[::every].size + (0 if (res.time.size - 1) % every == 0 else 1)
    rows = res.u[::every][: data.shape[0]]
    assert np.abs(data[: rows.size, 1] - rows).max() <= 1e-12 * max(1.0, np.abs(res.u).max())
    assert np.abs(data[-1, 2:] - res.theta_hat[-1]).max() <= 1e-12 * max(1.0, np.abs(res.theta_hat).max())


@needs_cc
def test_the_reference_model_block_gives_the_run_s_reference_at_every_sample(tmp_path):
    sc = _scenario()
    ex = export_scenario(sc, "proposed", reference="input")
    ex.write(tmp_path)
    lib = tmp_path / "refmodel.so"
    subprocess.run([CC, *STRICT, "-shared", "-fPIC", "-o", str(lib), str(tmp_path / "fc_refmodel.c"), "-lm"],
                   check=True)  # fmt: skip
    c = ctypes.CDLL(str(lib))

    class Model(ctypes.Structure):
        _fields_ = [("xd", ctypes.c_double * 2)]

    m, ref = Model(), (ctypes.c_double * 3)()
    c.fc_refmodel_reset.argtypes = [ctypes.c_void_p, ctypes.c_double]
    c.fc_refmodel_output.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p]
    c.fc_refmodel_advance.argtypes = [ctypes.c_void_p, ctypes.c_double]
    res = sc.run(sc.laws[2])
    xd = res.xd  # the run's x1d, x1d' at each sample
    c.fc_refmodel_reset(ctypes.byref(m), 0.0)
    got = []
    for t in res.time:
        c.fc_refmodel_output(ctypes.byref(m), t, ref)
        got.append(list(ref))
        c.fc_refmodel_advance(ctypes.byref(m), t)
    got = np.array(got)
    assert np.array_equal(got[:, :2], xd)  # the run's x^d, bit for bit
    assert np.abs(got[:, 0]).max() > 0.4  # the square wave's filtered steps (0.5)


@needs_cc
def test_the_export_command_takes_a_reference_model_with_reference_input(tmp_path, capsys):
    path = tmp_path / "motor.toml"
    path.write_text(_scenario().to_toml())
    out = tmp_path / "drive"
    assert main(["export", str(path), "--law", "proposed", "--ts", "1e-3", "--reference", "input", "--out",
                 str(out)]) == 0  # fmt: skip
    assert (out / "fc_refmodel.c").is_file() and (out / "fc_controller.c").is_file()
    assert main(["export", str(path), "--law", "proposed", "--ts", "1e-3", "--out", str(tmp_path / "x")]) == 2
    assert "--reference input" in capsys.readouterr().err


def test_the_python_controller_of_a_reference_model_scenario_takes_the_reference_as_input():
    import adaptcomp as ac

    sc = _scenario()
    with pytest.raises(NotApplicable, match="reference='input'"):
        ac.Controller.from_scenario(sc, "proposed")
    ctl = ac.Controller.from_scenario(sc, "proposed", reference="input")
    res = sc.run(sc.laws[2])
    Y = np.column_stack([res.extra["y1"], res.extra["y2"]])
    a = -(8.0**2) * (res.xd[:, 0] - 0.5 * np.sign(np.sin(0.5 * res.time))) - 2 * 8.0 * res.xd[:, 1]
    R = np.column_stack([res.xd, a])  # x1d, x1d', x1d'' of the filter (bandwidth 8: s^2 + 16 s + 64)
    U, _ = ctl.run(res.time, Y, R)
    assert np.abs(U - res.u).max() <= 1e-9 * np.abs(res.u).max()
    with pytest.raises(ac.errors.InputError, match="reference must be 'generated' or 'input'"):
        ac.Controller.from_scenario(sc, "proposed", reference="model")
