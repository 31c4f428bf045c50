"""Figures for notebooks: returned as Figures, the user's backend untouched, Result.plot and its repr."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from matplotlib.figure import Figure

import adaptcomp as ac
from adaptcomp import plots


def test_importing_adaptcomp_and_plotting_leaves_the_backend_alone(tmp_path):
    code = (
        "import matplotlib; matplotlib.use('svg')\n"
        "import adaptcomp, adaptcomp.plots, adaptcomp.cli, adaptcomp.reproduce\n"
        "import adaptcomp as ac\n"
        "r = ac.simulate(ac.Plant(2, ['x1'], [0.1]), ac.LinearizingControl(gains=[10, 5]), ac.laws.SpeedGradient(),"
        " ac.Reference('cos(t)'), x0=[0.5, 0.0], t_end=0.1)\n"
        "r.plot(); adaptcomp.plots.overview([r])\n"
        "print(matplotlib.get_backend())\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "svg"


def test_plot_functions_return_figures_and_save_writes_both_formats(case, tmp_path):
    res = ac.simulate(case["plant"], case["control"], ac.laws.SpeedGradient(), case["reference"], x0=case["x0"],
                      t_end=2.0)  # fmt: skip
    fig = res.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 2 + res.n + 1  # x1, e1..en, estimates, V
    line = fig.axes[0].get_lines()[0]
    assert np.array_equal(line.get_xdata(), res.time) and np.array_equal(line.get_ydata(), res.x[:, 0])
    estimates = fig.axes[1 + res.n].get_lines()
    assert [ln.get_label() for ln in estimates if not ln.get_label().startswith("_")] == [
        "theta1", "theta2", "theta3"]  # fmt: skip
    for make in (lambda: plots.error_figure([res], 0), lambda: plots.parameter_figure(res),
                 lambda: plots.overview([res, res])):  # fmt: skip
        assert isinstance(make(), Figure)
    png, svg = plots.save(fig, tmp_path / "run")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and svg.read_text().lstrip().startswith("<?xml")


def test_a_result_shows_a_short_summary(case):
    res = ac.simulate(case["plant"], case["control"], ac.laws.SpeedGradient(), case["reference"], x0=case["x0"],
                      t_end=1.0, label="proposed")  # fmt: skip
    text = repr(res)
    assert text.startswith("Result('proposed', law='sg', ok, 1001 samples over t = [0, 1]: final |e1| = ")
    assert len(text) < 160 and f"{abs(res.e[-1, 0]):.3g}" in text


def test_a_long_line_is_thinned_to_the_same_envelope():
    t = np.linspace(0.0, 100.0, 1_000_001)
    y = np.sin(t) + 0.1 * np.sign(np.sin(1000 * t))  # chattering: a stride would miss the extremes
    tt, yy = plots.thin(t, y)
    assert tt.size <= plots.MAX_POINTS + 2 and tt[0] == 0.0 and tt[-1] == 100.0 and np.all(np.diff(tt) > 0)
    assert yy.max() == y.max() and yy.min() == y.min()
    short = np.arange(10.0)
    assert plots.thin(short, short)[0] is short  # a short line is drawn as it is


def test_parameter_names_with_units_reach_the_legends_and_the_files(tmp_path):
    from adaptcomp.files.scenario import loads

    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3], names=["Coulomb [N]", "spring [N/m]", "damping"])
    res = ac.simulate(plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.Huang(), ac.Reference("cos(t)"),
                      x0=[0.5, 0.0], t_end=1.0)  # fmt: skip
    legend = [t.get_text() for t in plots.parameter_figure(res).axes[0].get_legend().get_texts()]
    assert legend == ["Coulomb [N] error", "spring [N/m] error", "damping error"]
    shown = [ln.get_label() for ln in res.plot().axes[1 + res.n].get_lines() if not ln.get_label().startswith("_")]
    assert shown == ["Coulomb [N]", "spring [N/m]", "damping"]
    res.save(tmp_path / "r.npz")
    assert ac.Result.load(tmp_path / "r.npz").theta_names == ["Coulomb [N]", "spring [N/m]", "damping"]
    text = ('[plant]\norder = 2\nbasis = ["x1"]\ntheta = [0.1]\nnames = ["spring [N/m]", "extra"]\nx0 = [0.0, 0.0]\n'
            '[reference]\nx1d = "cos(t)"\n[control]\ngains = [10.0, 5.0]\n[simulation]\nt_end = 1.0\n'
            '[[laws]]\nlaw = "sg"\n')  # fmt: skip
    with __import__("pytest").raises(ac.InputError, match=r"plant.names: names has 2 texts but the basis has 1"):
        loads(text, file="s.toml")
