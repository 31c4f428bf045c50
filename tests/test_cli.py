"""The adaptcomp command: reproduce end to end, run vs the Python API, bad scenario files."""

import csv
import math
import subprocess
import sys
import xml.etree.ElementTree as ET

import matplotlib.image as mpimg
import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp.cli import main
from adaptcomp.files.scenario import ScenarioError, find, load, loads, packaged

FIGURES = ["fig1_position_error", "fig2_velocity_error", "fig3_params_huang", "fig4_params_proposed"]
FINITE = [
    "iae_e1",
    "iae_e2",
    "ise_e1",
    "ise_e2",
    "max_abs_e1_after",
    "max_abs_e2_after",
    "theta_tilde_final1",
    "theta_tilde_final2",
    "theta_tilde_final3",
    "theta_tilde_final_norm",
    "control_effort",
]


def adaptcomp(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "adaptcomp", *args], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "out"
    proc = adaptcomp("reproduce", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out, proc


def test_reproduce_writes_eight_valid_figures(reproduced):
    out, _ = reproduced
    for stem in FIGURES:
        png, svg = out / f"{stem}.png", out / f"{stem}.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = mpimg.imread(png)
        assert img.shape[0] > 200 and img.shape[1] > 300
        assert img.std() > 0.05  # not a blank canvas
        root = ET.parse(svg).getroot()
        assert root.tag.endswith("svg")


def test_reproduce_metrics_has_one_row_per_run_with_finite_numbers(reproduced):
    out, _ = reproduced
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [r["label"] for r in rows] == ["uncompensated", "Huang", "proposed"]
    for r in rows:
        assert r["status"] == "ok"
        for col in FINITE:
            assert math.isfinite(float(r[col])), (r["label"], col)
    # the uncompensated loop leaves theta_tilde = -theta
    assert float(rows[0]["theta_tilde_final_norm"]) == pytest.approx(np.linalg.norm([0.3, 0.1, 0.3]))


def test_report_names_all_six_claims_with_a_verdict(reproduced):
    out, proc = reproduced
    text = (out / "report.md").read_text()
    for i in range(1, 7):
        assert f"### Claim {i}:" in text
    assert text.count("**Verdict: ") == 6
    for needle in (
        "theta = [0.3, 0.1, 0.3]",
        "[0.30 \\ 10.3]",
        "## Sensitivity",
        "Gamma = 1200",
        "Gamma = 12,",
        "theta_hat0 = 0.5 theta",
        "## Numerical check",
    ):
        assert needle in text, needle
    assert "claim 6:" in proc.stdout
    # the computed P is the paper's
    assert "[[1.35, 0.05], [0.05, 0.11]] (the paper" in text


def test_run_gives_the_same_numbers_as_the_python_api(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(packaged("yoo-yang-2005")), "--out", str(out)]) == 0
    sc = load(packaged("yoo-yang-2005"))
    rows = {r["label"]: r for r in csv.DictReader(open(out / "metrics.csv"))}
    plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
    api = {
        "uncompensated": ac.laws.NoCompensation(),
        "Huang": ac.laws.Huang(q="1"),
        "proposed": ac.laws.SpeedGradient(gamma=120, gamma_p=1),
    }
    for label, law in api.items():
        res = ac.simulate(
            plant, ac.LinearizingControl(gains=[10, 5]), law, ac.Reference("cos(t)"), x0=[0.5, 0], t_end=10, dt=1e-3
        )
        m = res.metrics(**sc.metrics)
        for col in FINITE:
            assert float(rows[label][col]) == pytest.approx(m[col], rel=1e-9, abs=1e-12), (label, col)
        saved = ac.Result.load(out / f"{label}.npz")
        assert np.array_equal(saved.x, res.x) and np.array_equal(saved.theta_hat, res.theta_hat)
    assert (out / "errors.png").exists() and (out / "params_proposed.svg").exists()


def test_check_prints_the_design(capsys):
    assert main(["check", str(packaged("yoo-yang-2005"))]) == 0
    text = capsys.readouterr().out
    assert "g1(x) = Abs(x2)" in text and "g2(x) = x1*x2" in text and "g3(x) = x2**2/2" in text
    assert "-2.5+1.936492j" in text and "1.35" in text and "0.11" in text
    assert "V = (1/2) e^T P e" in text


BASE = packaged("yoo-yang-2005").read_text()

BAD = {
    "malformed": (BASE.replace("order = 2", "order = = 2"), "malformed TOML"),
    "unknown key": (BASE.replace("order = 2", "order = 2\nthetas = [1]"), "plant.thetas: unknown key"),
    "unknown law setting": (BASE.replace("gamma = 120.0", "gama = 120.0"), "laws[2].gama: unknown setting of law 'sg'"),
    "missing key": (BASE.replace('x1d = "cos(t)"', ""), "reference.x1d: missing"),
    "wrong type": (BASE.replace("dt = 0.001", 'dt = "fast"'), "simulation.dt: dt must be a real number, got 'fast'"),
    "wrong type in list": (
        BASE.replace("theta = [0.3, 0.1, 0.3]", 'theta = [0.3, "a", 0.3]'),
        "plant.theta[1]: theta[1] must be a number, got 'a'",
    ),
    "lengths": (
        BASE.replace("theta = [0.3, 0.1, 0.3]", "theta = [0.3, 0.1]"),
        "plant.theta: theta has 2 values but 3 are needed",
    ),
    "unstable": (
        BASE.replace("gains = [10.0, 5.0]", "gains = [10.0, -5.0]"),
        "control.gains: gains [10.0, -5.0] do not make A Hurwitz",
    ),
    "forbidden name": (
        BASE.replace('"sign(x2)"', '"__import__(os)"'),
        "plant.basis[0]: basis function 1 (phi1) '__import__(os)': '__import__' is an unknown function",
    ),
    "bad gamma": (BASE.replace("gamma = 120.0", "gamma = -120.0"), "laws[2].gamma: gamma must be > 0"),
    "unknown law": (BASE.replace('law = "sg"', 'law = "sgd"'), "laws[2].law: unknown law 'sgd'"),
    "dt": (BASE.replace("dt = 0.001", "dt = 0.003"), "simulation.dt: t_end - t0 = 10.0 is not a whole number"),
    "duplicate label": (BASE.replace('label = "proposed"', 'label = "Huang"'), "laws[2].label: 'Huang' is used twice"),
    "x0": (BASE.replace("x0 = [0.5, 0.0]", "x0 = [0.5]"), "plant.x0: x0 has 1 values but 2 are needed"),
}


@pytest.mark.parametrize("kind", list(BAD))
def test_bad_scenario_exits_2_names_the_key_and_writes_nothing(kind, tmp_path, capsys):
    text, needle = BAD[kind]
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "out"
    code = main(["run", str(f), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err, err
    assert err.startswith(f"error: {f}: ")
    assert "Traceback" not in err
    assert not out.exists()


def test_bad_scenario_through_the_installed_command_has_no_traceback(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(BAD["unknown key"][0])
    proc = adaptcomp("check", str(f))
    assert proc.returncode == 2 and "plant.thetas: unknown key" in proc.stderr and "Traceback" not in proc.stderr
    proc = adaptcomp("run", str(tmp_path / "missing.toml"))
    assert proc.returncode == 2 and "no such file" in proc.stderr


def test_failed_simulation_exits_1_and_keeps_the_other_runs(tmp_path, capsys):
    text = (
        BASE.replace("gains = [10.0, 5.0]", "gains = [10.0, 5.0]\n")
        .replace("theta = [0.3, 0.1, 0.3]", "theta = [0.3, 0.1, 0.3]")
        .replace("[simulation]", "[simulation]\nbound = 0.6")
    )  # x1 overshoots 0.6 -> a "divergence"
    f = tmp_path / "s.toml"
    f.write_text(text)
    out = tmp_path / "out"
    code = main(["run", str(f), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and "diverged at t =" in err
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert len(rows) == 3 and {r["status"] for r in rows} == {"diverged"}
    assert all((out / f"{r['label']}.npz").exists() for r in rows)


def test_csv_cells_that_a_spreadsheet_would_run_are_written_as_text(tmp_path):
    """A label such as =HYPERLINK(...) is a text cell in metrics.csv (prefixed with '), not a formula; numbers,
    negative ones too, stay numbers."""
    from adaptcomp.studies.tables import write_csv

    labels = ['=HYPERLINK("x.example", "click")', "+1+2", "-cos(t)", "@SUM(A1)"]
    laws = "".join(f"\n[[laws]]\nlaw = 'sg'\nlabel = '{label}'\n" for label in labels)
    path = tmp_path / "s.toml"
    path.write_text(find("yoo-yang-2005").read_text().split("[[laws]]")[0].replace("t_end = 10.0", "t_end = 2.0")
                    + laws)  # fmt: skip
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-figures", "--formats", "npz"]) == 0
    rows = list(csv.reader(open(out / "metrics.csv")))
    assert [r[0] for r in rows[1:]] == ["'" + label for label in labels]
    assert float(rows[1][rows[0].index("iae_e1")]) > 0
    write_csv(tmp_path / "t.csv", [{"label": "=1+1", "x": -1.5, "y": "-2", "n": -3}])
    assert (tmp_path / "t.csv").read_text().splitlines() == ["label,x,y,n", "'=1+1,-1.5,'-2,-3"]
    import pandas as pd

    from adaptcomp.studies.tables import csv_frame

    table = pd.DataFrame({"law": ["@x", "sg"], "plant.theta[0]": [-0.5, 0.3], "status": ["ok", "-"]})
    assert csv_frame(table).to_csv(index=False).splitlines() == ["law,plant.theta[0],status", "'@x,-0.5,ok",
                                                                 "sg,0.3,'-"]  # fmt: skip


def test_help_and_no_command():
    proc = adaptcomp("--help")
    assert proc.returncode == 0 and "reproduce" in proc.stdout and "check" in proc.stdout
    for sub in ("run", "check", "reproduce"):
        proc = adaptcomp(sub, "--help")
        assert proc.returncode == 0 and "usage: adaptcomp " + sub in proc.stdout
    assert adaptcomp().returncode == 2
    assert adaptcomp("run").returncode == 2


def test_loads_reports_the_file_name():
    with pytest.raises(ScenarioError, match="^my.toml: laws: is empty"):
        loads("laws = []\n" + BASE[: BASE.index("[[laws]]")], file="my.toml")


def test_a_missing_key_says_what_it_holds():
    with pytest.raises(ScenarioError) as err:
        loads(BASE.replace('x1d = "cos(t)"', ""), file="s.toml")
    assert (
        str(err.value) == "s.toml: reference.x1d: missing; give x1d = 'formula' (a smooth reference, e.g. \"cos(t)\"), "
        "or the command of a reference model: command = 'formula', samples = [[t, r], ...] or file = 'r.csv', with "
        "bandwidth = ..."
    )
    with pytest.raises(
        ScenarioError, match=r"^s.toml: plant.order: missing; it is the number of integrators n, 1 <= n <= 32$"
    ):
        loads(BASE.replace("order = 2", ""), file="s.toml")


def test_shipped_scenarios_by_name_list_and_init(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["list"]) == 0
    listed = capsys.readouterr().out
    for name in ("yoo-yang-2005", "coulomb-servo", "coulomb-regulation"):
        assert name in listed
    assert main(["check", "coulomb-servo"]) == 0
    assert "scenario coulomb-servo" in capsys.readouterr().out
    assert main(["check", "no-such-study"]) == 2
    assert "nor a shipped scenario (the shipped ones are: coulomb-regulation" in capsys.readouterr().err
    # init: a commented template that is valid as written, never over an existing file
    assert main(["init", "mine"]) == 0
    text = (tmp_path / "mine.toml").read_text()
    assert text.count("#") > 30 and 'name = "mine"' in text
    sc = load(tmp_path / "mine.toml")
    assert [s.label for s in sc.laws] == ["uncompensated", "Huang", "proposed"]
    assert main(["init", "mine"]) == 2 and "exists" in capsys.readouterr().err
    assert main(["init", "copy", "--from", "coulomb-servo"]) == 0
    assert load(tmp_path / "copy.toml").name == "copy"
    # every commented-out key of the template is a real key: uncommented, the scenario is still valid
    import re

    lines = []
    for line in text.splitlines():
        m = re.match(r"^# ([a-z_0-9]+ = .*?)(\s+#.*)?$", line)
        optional = ("constants", "forces", "names", "Q", "method", "record_every", "bound", "t0", "memory_limit_mb",
                    "tol", "theta_tol", "theta_hat0")  # fmt: skip
        lines.append(m.group(1) if m and m.group(1).split()[0] in optional else line)
    (tmp_path / "all.toml").write_text("\n".join(lines))
    assert load(tmp_path / "all.toml").plant.forces == ["0.05*x1**3"]


def test_check_prints_the_names_the_user_wrote(tmp_path, capsys):
    path = tmp_path / "vs.toml"
    path.write_text(
        '[plant]\norder = 2\nbasis = ["exp(-(x2/vs)**2)*sign(x2)", "x2"]\ntheta = [0.3, 0.1]\n'
        'constants = {vs = 0.1}\nx0 = [0.5, 0.0]\n[reference]\nx1d = "A*sin(w*t)"\nconstants = {A = 1.0, w = 2.0}\n'
        '[control]\ngains = [10.0, 5.0]\n[simulation]\nt_end = 1.0\n[[laws]]\nlaw = "huang"\n'
    )
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "derivatives: A*w*cos(t*w), -A*w**2*sin(t*w)" in out
    assert "g1(x) = sqrt(pi)*Abs(vs)*erf(x2/Abs(vs))*sign(x2)/2" in out
    assert "c_A" not in out and "p_plant_c" not in out


def test_run_outputs_carry_their_provenance_and_the_user_chooses_them(tmp_path, capsys):
    import json

    import pandas as pd

    out = tmp_path / "out"
    assert main(["run", "coulomb-servo", "--out", str(out), "--formats", "csv,parquet", "--record-every", "10",
                 "--no-figures"]) == 0  # fmt: skip
    names = sorted(p.name for p in out.iterdir())
    assert "scenario.toml" in names and "metrics.csv" in names
    assert not [n for n in names if n.endswith((".png", ".svg", ".npz"))]
    df = pd.read_csv(out / "Huang.csv")  # a plain table: one header row, no comment line
    assert list(df.columns[:5]) == ["t", "x1", "x2", "xd1", "xd2"] and len(df) == 1001
    meta = json.loads((out / "Huang.json").read_text())
    info = meta["info"]
    assert info["record_every"] == 10 and info["versions"]["adaptcomp"] == ac.__version__ and info["kernel"]
    # the scenario in the provenance gives the same run again
    again = loads(info["scenario"])
    res = again.run(next(s for s in again.laws if s.label == "Huang"))
    back = ac.Result.load(out / "Huang.parquet")
    assert np.array_equal(res.x, back.x) and np.array_equal(res.theta_hat, back.theta_hat)
    assert loads((out / "scenario.toml").read_text()).simulation.record_every == 10
    assert main(["run", "coulomb-servo", "--out", str(tmp_path / "x"), "--formats", "mat"]) == 2
    assert "--formats must list some of npz, csv, parquet" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="the figures are drawn in a forked child on Linux only"
)
def test_a_failure_while_drawing_the_figures_in_the_background_is_raised_with_its_reason(tmp_path):
    """reproduce draws the figures in a forked child: its error must reach the caller, not vanish."""
    script = (
        "import operator\n"
        "from adaptcomp._helper import Helper\n"
        "h = Helper('the figures in out', prepare=lambda: print('prepared', flush=True))\n"
        "h.submit(operator.truediv, 1, 0)\n"
        "print('the parent went on')\n"
        "h.wait()\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == 1 and "the parent went on" in proc.stdout and "prepared" in proc.stdout
    assert (
        "OutputError: cannot write the figures in out: ZeroDivisionError: division by zero; no partial file was left"
    ) in proc.stderr
