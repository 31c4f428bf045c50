"""Write the example notebooks (run it after editing a cell here; tests/test_notebooks.py executes them).

.venv/bin/python examples/notebooks/make_notebooks.py
"""

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).parent

PAPER = [
    new_markdown_cell(
        "# Yoo & Yang (2005) in ten cells\n\n"
        "The case study of Section IV: a mass with Coulomb friction, a spring and viscous damping, "
        "x2' = u - theta^T phi(x) with phi = [sgn(x2), x1, x2] and theta = [0.3, 0.1, 0.3], tracking "
        "x1d = cos(t) with k = [10, 5]. Three runs: no compensation, Huang's observer (2002) and the "
        "paper's speed-gradient law. The equations are in adaptcomp's `docs/math.md`."
    ),
    new_code_cell(
        "import numpy as np\nimport pandas as pd\n\nimport adaptcomp as ac\nfrom adaptcomp import plots\n\n"
        "ac.__version__"
    ),
    new_code_cell(
        'plant = ac.Plant(order=2, basis=["sgn(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])\n'
        "gains = ac.LinearizingControl(gains=[10, 5])\n"
        'reference = ac.Reference("cos(t)")\n'
        "gains.P()"
    ),
    new_code_cell(
        "laws = {\n"
        '    "uncompensated": ac.laws.NoCompensation(),\n'
        '    "Huang": ac.laws.Huang(q="1"),\n'
        '    "proposed": ac.laws.SpeedGradient(gamma=120, gamma_p=1),\n'
        "}"
    ),
    new_code_cell(
        "runs = {label: ac.simulate(plant, gains, law, reference, x0=[0.5, 0.0], t_end=10, dt=1e-3, label=label)\n"
        "        for label, law in laws.items()}\n"
        'runs["proposed"]'
    ),
    new_code_cell('runs["proposed"].plot()'),
    new_code_cell(
        'plots.error_figure(list(runs.values()), 0, title="Fig. 1: position tracking error", '
        'ylabel="e1 = x1 - x1d [m]")'
    ),
    new_code_cell(
        "table = pd.DataFrame({label: r.metrics(after=1.5) for label, r in runs.items()}).T\n"
        'table[["iae_e1", "max_abs_e1_after", "theta_tilde_final_norm", "theta_conv_time_rel", "V_max_increase"]]'
    ),
    new_code_cell(
        "# the compensated runs drive the error to zero; the uncompensated one does not\n"
        'assert table.loc["Huang", "max_abs_e1_after"] < 0.05 and table.loc["proposed", "max_abs_e1_after"] < 0.2\n'
        'assert table.loc["uncompensated", "max_abs_e1_after"] > table.loc["Huang", "max_abs_e1_after"]\n'
        "# and each law's Lyapunov function never rises (up to the integration error at a sign change)\n"
        'assert table.loc["proposed", "V_max_increase"] < 1e-6\n'
        'table.loc[["Huang", "proposed"], "theta_tilde_final_norm"]'
    ),
    new_code_cell(
        "# the same study from the shipped scenario file gives the same numbers\n"
        "from adaptcomp.scenario import load, packaged\n\n"
        'sc = load(packaged("yoo-yang-2005"))\n'
        'same = sc.run(next(s for s in sc.laws if s.label == "proposed"), t_end=10.0)\n'
        'assert np.allclose(same.x, runs["proposed"].x, rtol=0, atol=1e-12)\n'
        '"identical"'
    ),
]

OWN = [
    new_markdown_cell(
        "# Your own plant, a square-wave command and a sweep\n\n"
        "A pendulum with Coulomb and viscous friction, x1'' = u - (g/l) sin(x1) - F_c sgn(x2) - b x2, "
        "tracking a square wave through a reference model (a prefilter: the square wave has no "
        "derivatives, the filter's states do), then a Monte-Carlo sweep of the speed-gradient gain."
    ),
    new_code_cell(
        "import adaptcomp as ac\n\n"
        'pendulum = ac.Plant(order=2, basis=["sin(x1)", "sgn(x2)", "x2"], theta=[9.81, 0.5, 0.1])\n'
        "gains = ac.LinearizingControl(poles=[-4, -5])\n"
        'command = ac.ReferenceModel("0.5*sgn(sin(0.5*t))", bandwidth=8)\n'
        "gains.k"
    ),
    new_code_cell(
        "res = {name: ac.simulate(pendulum, gains, law, command, x0=[0.0, 0.0], t_end=30, label=name)\n"
        '       for name, law in {"sg": ac.laws.SpeedGradient(gamma=50), "huang": ac.laws.Huang()}.items()}\n'
        'res["sg"].plot()'
    ),
    new_code_cell('{name: round(r.metrics(after=20)["max_abs_e1_after"], 5) for name, r in res.items()}'),
    new_code_cell(
        "# a sweep varies a scenario: build this study as one from the objects above (no file to write)\n"
        "from adaptcomp.files.scenario import Scenario\n\n"
        'study = Scenario.build(pendulum, gains, {"sg": ac.laws.SpeedGradient(gamma=50)}, command, x0=[0.0, 0.0],\n'
        '                       t_end=30, metrics={"after": 20.0}, name="pendulum")\n'
        "table = ac.sweep(study, {\n"
        '    "laws.sg.gamma": [10.0, 50.0, 250.0],\n'
        '    "plant.theta[1]": {"distribution": "uniform", "low": 0.25, "high": 0.75},\n'
        '}, runs=20, seed=1, metrics=["iae_e1", "max_abs_e1_after", "theta_tilde_final_norm"])\n'
        'table.groupby("laws.sg.gamma")[["iae_e1", "max_abs_e1_after"]].median()'
    ),
    new_code_cell(
        'summary = table.groupby("laws.sg.gamma")["iae_e1"].median()\n'
        'assert len(table) == 60 and (table["status"] == "ok").all()\n'
        "assert summary.loc[250.0] < summary.loc[10.0]  # a larger gain tracks better here\n"
        "summary"
    ),
]


def write(name: str, cells) -> Path:
    nb = new_notebook(cells=cells, metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                            "language": "python"}})  # fmt: skip
    path = HERE / name
    nbformat.write(nb, path)
    return path


if __name__ == "__main__":
    for name, cells in (("paper-in-ten-cells.ipynb", PAPER), ("own-plant-and-sweep.ipynb", OWN)):
        print(write(name, cells))
