"""The fixed-point export (issue 27, item 8): integer-only C whose formats come from the scenario's run.

- it compiles strictly (-Wall -Wextra -Werror -pedantic -Wconversion) and with -mgeneral-regs-only where the
  compiler has it (no floating-point register may be used), and its source names no float, double or libm;
- closed around the same plant as the double controller (each example_main.c), in the case study and in the
  LuGre servo on a 4096-count encoder at 1 kHz, |u_fixed - u_double| <= 1e-3 u_max after the first second, no
  operation saturates, and the loop stays stable (|u| <= u_max, theta_hat within 1e-3 of double's);
- replayed on the run's measurements, it gives the run's u to 1e-3 u_max at every sample;
- a format too narrow for the scenario is refused naming the signal, an unknown format naming the field; a
  function without an integer form (tanh) and a reference model are refused;
- p.adapt = 0 holds theta_hat exactly, and 1 resumes it without a jump.
"""

import shutil
import subprocess

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import Q4096, lugre_servo
from adaptcomp.deploy.export import export_scenario
from adaptcomp.deploy.fixed import export_fixed, replay
from adaptcomp.errors import InputError, NotApplicable
from adaptcomp.files.scenario import find, load, loads

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine: the C is not built")
STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion"]
CASE = load(find("yoo-yang-2005"))
LAWS = '[[laws]]\nlaw = "sg"\nlabel = "proposed"\ngamma = 120.0\n[[laws]]\nlaw = "huang"\nlabel = "Huang"\nq = "1"\n'
SERVO = loads(lugre_servo(sigma0=1e4, sigma1=100.0, t_end=3.0, substeps=25, u_max=2.0, name="encoder-servo",
                          sensors=f'quantize = {{x1 = {Q4096!r}}}\nvelocity = "difference"', laws=LAWS))  # fmt: skip


def _run_example(ex, folder):
    ex.write(folder)
    exe = folder / "example"
    subprocess.run([CC, *STRICT, "-o", str(exe), str(folder / "example_main.c"), str(folder / "fc_controller.c"),
                    "-lm"], check=True)  # fmt: skip
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    rows = np.array([[float(v) for v in line.split()] for line in out if not line.startswith("#")])
    sat = [int(line.split()[-1]) for line in out if line.startswith("# saturations")]
    return rows, (sat[0] if sat else None)


def _lib(fx, folder):
    import ctypes

    fx.write(folder)
    so = folder / "fixed.so"
    subprocess.run([CC, *STRICT, "-shared", "-fPIC", "-o", str(so), str(folder / "fc_controller.c")], check=True)
    return ctypes.CDLL(str(so))


@needs_cc
@pytest.mark.parametrize("scenario, label", [(CASE, "proposed"), (CASE, "Huang"), (SERVO, "proposed"),
                                             (SERVO, "Huang")], ids=["case-sg", "case-huang", "servo-sg",
                                                                     "servo-huang"])  # fmt: skip
def test_closed_around_the_same_plant_the_fixed_point_controller_stays_within_1e_3_u_max_of_double(
    tmp_path, scenario, label
):
    double = export_scenario(scenario, label, ts=1e-3, reference="input", every=1)
    fixed = export_fixed(scenario, label, ts=1e-3, every=1)
    A, _ = _run_example(double, tmp_path / "double")
    B, saturations = _run_example(fixed, tmp_path / "fixed")
    # the actuator's limit, or (the case study has none) the largest |u| of the double loop
    u_max = scenario.realism.actuator.u_max if scenario.realism.actuator else float(np.abs(A[:, 1]).max())
    assert A.shape == B.shape and np.array_equal(A[:, 0], B[:, 0])
    late = A[:, 0] >= 1.0
    assert np.abs(B[late, 1] - A[late, 1]).max() <= 1e-3 * u_max
    assert np.abs(B[:, 2:] - A[:, 2:]).max() <= 1e-3  # theta_hat
    assert np.abs(B[:, 1]).max() <= u_max * (1 + 1e-3)  # bounded: the loop stays stable
    assert saturations == 0
    # replayed on the run's measurements: the run's u at every sample
    U, TH, sat = replay(fixed, _lib(fixed, tmp_path / "lib"))
    assert np.abs(U - fixed.run["u"]).max() <= 1e-3 * u_max and sat == 0
    assert np.abs(TH - fixed.run["theta_hat"]).max() <= 1e-3


@needs_cc
def test_the_fixed_point_source_is_integer_only_and_compiles_without_floating_point_registers(tmp_path):
    fixed = export_fixed(CASE, "Huang", ts=1e-3)
    fixed.write(tmp_path)
    c = (tmp_path / "fc_controller.c").read_text()
    h = (tmp_path / "fc_controller.h").read_text()
    for word in ("double", "float", "math.h", "sin(", "exp("):
        assert word not in c
    assert "#include <stdint.h>" in h and "#define FC_FRAC_U " in h and "int32_t adapt;" in h
    assert "uint32_t saturations;" in h and "the reference is an input" in h
    subprocess.run([CC, *STRICT, "-c", "-o", str(tmp_path / "c.o"), str(tmp_path / "fc_controller.c")], check=True)
    probe = subprocess.run([CC, "-mgeneral-regs-only", "-x", "c", "-c", "-o", "/dev/null", "-"], input="int x;",
                           capture_output=True, text=True)  # fmt: skip
    if probe.returncode == 0:  # x86-64 and AArch64 gcc: any floating-point operation is an error
        subprocess.run([CC, *STRICT, "-mgeneral-regs-only", "-c", "-o", str(tmp_path / "g.o"),
                        str(tmp_path / "fc_controller.c")], check=True)  # fmt: skip


@needs_cc
def test_a_freeze_of_the_fixed_point_controller_holds_theta_hat_exactly_and_resumes_without_a_jump(tmp_path):
    fixed = export_fixed(CASE, "Huang", ts=1e-3)
    lib = _lib(fixed, tmp_path)
    t = fixed.run["time"]
    U, TH, sat = replay(fixed, lib, adapt=lambda k: not (2000 <= k < 3500))
    frozen = TH[2000:3500]
    assert np.all(frozen == frozen[0]) and np.array_equal(frozen[0], TH[1999])
    assert np.abs(TH[3500] - frozen[0]).max() <= 1e-6  # the re-seat, at the fixed point's resolution
    assert np.any(TH[3600] != TH[3500]) and sat == 0 and t.size == TH.shape[0]


def test_an_unknown_or_narrow_format_is_refused_naming_the_field_and_the_signal():
    for bad in ("q16.16", "float16", "Q15.16", "q15", 32):
        with pytest.raises(InputError, match="fixed") as err:
            export_fixed(CASE, "proposed", ts=1e-3, fixed=bad)
        assert err.value.field == "fixed"
    with pytest.raises(InputError, match=r"fixed = 'q1.30' holds \|v\| < 2, but .* u.* reaches") as err:
        export_fixed(CASE, "proposed", ts=1e-3, fixed="q1.30")
    assert err.value.field == "fixed"


def test_a_function_without_an_integer_form_and_a_reference_model_are_refused():
    text = CASE.to_toml().replace('"sign(x2)"', '"tanh(50*x2)"', 1)
    with pytest.raises(NotApplicable, match=r"no libm: tanh") as err:
        export_fixed(loads(text), "proposed", ts=1e-3)
    assert err.value.field == "fixed"
    text = CASE.to_toml()
    start = text.index("[reference]")
    end = text.index("\n[", start + 1)
    model = loads(text[:start] + '[reference]\ncommand = "0.5*sign(sin(0.5*t))"\nbandwidth = 8.0\n' + text[end:])
    assert isinstance(model.reference, ac.ReferenceModel)
    with pytest.raises(NotApplicable, match="reference model") as err:
        export_fixed(model, "proposed", ts=1e-3)
    assert err.value.field == "reference"


@needs_cc
def test_the_export_command_writes_the_fixed_point_controller_and_refuses_bad_requests(tmp_path, capsys):
    from adaptcomp.cli import main

    out = tmp_path / "fx"
    assert main(["export", "yoo-yang-2005", "--law", "proposed", "--ts", "1e-3", "--fixed", "int32", "--out",
                 str(out)]) == 0  # fmt: skip
    assert "fixed point int32" in capsys.readouterr().out
    assert {p.name for p in out.iterdir()} == {"fc_controller.h", "fc_controller.c", "example_main.c", "README.md"}
    refusals = [
        (["--fixed", "q16.16"], "--fixed: unknown fixed-point format 'q16.16'"),
        (["--fixed", "int32", "--float"], "--fixed and --float: choose one"),
        (["--fixed", "int32", "--reference", "generated"], "--fixed takes the reference as an input"),
    ]
    for args, says in refusals:
        assert main(["export", "yoo-yang-2005", "--law", "proposed", "--ts", "1e-3", *args]) == 2
        assert says in capsys.readouterr().err
