"""Processor in the loop (issue 28, part 1): the exported controller built for a Cortex-M, run under QEMU.

On the scenario's sampled-data run (its measurements and reference, read over semihosting):
- double on the Cortex-M3 (in software) is the run's u and theta_hat to 1e-12 relative (measured: bit for bit);
- float on the Cortex-M4F (hard float) is within the host's float bound of the run, 1e-5 relative in the case
  study (measured 9.6e-7), and equals the same C built for the host to 1e-6 (measured: bit for bit);
- fixed point on the M3 is the same C built for the host, bit for bit;
- the flash, RAM, stack and instructions per step are measured numbers of a small controller.
Cases: the case study, and the LuGre servo on a 4096-count encoder with saturation, a rate limit and the filtered
velocity.  Skipped, naming the Debian packages, where the toolchain or QEMU is missing.
"""

import numpy as np
import pytest

from _helpers import Q4096, lugre_servo
from adaptcomp.deploy.pil import tools_missing
from adaptcomp.files.scenario import find, load, loads

WHY = tools_missing()
needs_tools = pytest.mark.skipif(WHY is not None, reason=WHY or "")
CASE = load(find("yoo-yang-2005"))
SERVO = loads(lugre_servo(sigma0=1e4, sigma1=100.0, t_end=1.0, substeps=25, u_max=2.0, name="encoder-servo",
                          sensors=f'quantize = {{x1 = {Q4096!r}}}\nvelocity = "filtered"\ntau = 5e-4')
              .replace("u_max = 2.0", "u_max = 2.0\nrate_max = 400.0"))  # fmt: skip


@needs_tools
@pytest.mark.parametrize("scenario", [CASE, SERVO], ids=["case study", "lugre servo"])
def test_double_on_the_cortex_m3_is_the_run(scenario):
    from adaptcomp.deploy.pil import run_pil

    res = run_pil(scenario, "proposed", ts=1e-3, target="m3", samples=3000)
    scale = np.abs(res.run_u).max()
    assert np.abs(res.u - res.run_u).max() <= 1e-12 * scale
    assert np.abs(res.theta_hat - res.run_theta_hat).max() <= 1e-12 * max(1.0, np.abs(res.run_theta_hat).max())
    assert 500 < res.flash < 64_000 and 0 < res.stack < 4096 and 100 < res.ram < 4096
    assert 500 < res.instructions <= res.instructions_max < 100_000
    assert "Cortex-M3" in res.table() and "instructions per step" in res.table()


@needs_tools
@pytest.mark.parametrize("scenario", [CASE, SERVO], ids=["case study", "lugre servo"])
def test_float_on_the_cortex_m4f_is_the_host_s_float(scenario):
    from adaptcomp.deploy.pil import run_pil

    res = run_pil(scenario, "proposed", ts=1e-3, target="m4f", samples=3000)
    scale = np.abs(res.run_u).max()
    assert np.abs(res.u - res.host_u).max() <= 1e-6 * scale
    assert np.abs(res.theta_hat - res.host_theta_hat).max() <= 1e-6
    if scenario is CASE:  # the host's float bound (the servo's filtered velocity: docs/deploy.md, "Fixed point")
        assert res.du <= 1e-5
    assert res.instructions < 2000  # single-precision hardware: an order below the M3's double in software


@needs_tools
@pytest.mark.parametrize("scenario", [CASE, SERVO], ids=["case study", "lugre servo"])
def test_fixed_point_on_the_cortex_m3_is_the_host_s_bit_for_bit(scenario):
    from adaptcomp.deploy.pil import run_pil

    res = run_pil(scenario, "proposed", ts=1e-3, target="m3", fixed="int32", samples=3000)
    assert np.array_equal(res.u, res.host_u) and np.array_equal(res.theta_hat, res.host_theta_hat)
    if scenario is CASE:
        assert res.du <= 1e-6
    assert res.instructions < 2000


def test_the_pil_command_names_the_packages_when_the_tools_are_missing(monkeypatch, capsys):
    import shutil

    from adaptcomp.cli import main

    real = shutil.which
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None if "arm" in name else real(name, *a, **k))
    assert main(["pil", "yoo-yang-2005", "--law", "proposed", "--ts", "1e-3"]) == 2
    err = capsys.readouterr().err
    assert "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm" in err and "apt-get install" in err


@needs_tools
def test_the_pil_command_prints_the_table_and_refuses_fixed_point_on_the_m4f(capsys):
    from adaptcomp.cli import main

    assert main(["pil", "yoo-yang-2005", "--law", "proposed", "--ts", "1e-3", "--target", "m4f"]) == 0
    out = capsys.readouterr().out
    assert "Cortex-M4F (mps2-an386), float" in out and "stack of step" in out
    assert main(["pil", "yoo-yang-2005", "--law", "proposed", "--ts", "1e-3", "--target", "m4f", "--fixed",
                 "int32"]) == 2  # fmt: skip
    assert "--fixed runs on the Cortex-M3" in capsys.readouterr().err


def test_export_pil_writes_the_harness_beside_the_controller_and_wants_the_reference_as_an_input(tmp_path, capsys):
    from adaptcomp.cli import main

    out = tmp_path / "pil"
    assert main(["export", "yoo-yang-2005", "--law", "proposed", "--ts", "1e-3", "--float", "--reference", "input",
                 "--pil", "--out", str(out)]) == 0  # fmt: skip
    names = {p.name for p in out.iterdir()}
    assert {"pil_main.c", "pil_startup.c", "pil.ld", "fc_controller.c"} <= names
    main_c = (out / "pil_main.c").read_text()
    assert 'fopen("pil_in.bin", "rb")' in main_c and "fc_step(&s, &p, (fc_real)t, y, ref, &u)" in main_c
    assert "0xE000ED88" in (out / "pil_startup.c").read_text()  # CP10/CP11 on before the first float instruction
    capsys.readouterr()
    assert main(["export", "yoo-yang-2005", "--law", "proposed", "--ts", "1e-3", "--pil", "--out",
                 str(tmp_path / "no")]) == 2  # fmt: skip
    assert "--pil: the harness feeds the reference" in capsys.readouterr().err and not (tmp_path / "no").exists()


def test_a_reference_model_is_refused_before_anything_is_built():
    from adaptcomp.deploy.pil import run_pil
    from adaptcomp.errors import NotApplicable

    text = CASE.to_toml()
    start = text.index("[reference]")
    end = text.index("\n[", start + 1)
    model = loads(text[:start] + '[reference]\ncommand = "0.5*sign(sin(0.5*t))"\nbandwidth = 8.0\n' + text[end:])
    with pytest.raises(NotApplicable, match="reference model") as err:
        run_pil(model, "proposed", ts=1e-3)
    assert err.value.field == "reference"
