"""The README's Python example runs as written, and its scenario block is a valid scenario."""

import re
from pathlib import Path

import numpy as np

from adaptcomp.files.scenario import loads

README = Path(__file__).resolve().parents[1] / "README.md"


def blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(), flags=re.S)


def test_python_example_runs_as_written(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = blocks("python")[0]
    ns = {}
    exec(compile(code, "README.md", "exec"), ns)
    out = capsys.readouterr().out
    assert "(10001,) (10001, 2) (10001, 2) (10001,) (10001, 3) (10001,)" in out
    assert (tmp_path / "run.npz").exists()
    assert np.allclose(ns["control"].P(2), [[1.35, 0.05], [0.05, 0.11]], atol=1e-12)


def test_the_scenario_build_call_runs_as_written():
    """The README's Scenario.build(...) sentence is a call of its signature, on the first example's objects."""
    from adaptcomp.files.scenario import Scenario

    text = " ".join(README.read_text().split())
    call = re.search(r"`(Scenario\.build\(.*?\))`", text).group(1).replace(", ...}", "}")
    first = blocks("python")[0]
    ns = {"Scenario": Scenario}
    exec(compile(first.split("res = ac.simulate")[0], "README.md", "exec"), ns)
    sc = eval(call, ns)
    assert [s.label for s in sc.laws] == ["proposed"] and sc.simulation.t_end == 10 and sc.x0 == [0.5, 0.0]
    ns["ref"] = "cos(t)"  # a formula as the reference
    assert eval(call, ns).reference.formula == "cos(t)"


def test_the_realism_example_runs_as_written():
    """The second example continues the first: a LuGre truth, a 1 kHz controller, an encoder, |u| <= 3."""
    first, real = blocks("python")[:2]
    ns = {}
    exec(compile(first.split("res = ac.simulate")[0], "README.md", "exec"), ns)
    exec(compile(real.replace("t_end=30", "t_end=2"), "README.md", "exec"), ns)
    res = ns["res"]
    assert res.time.size == 2001 and np.max(np.abs(res.u)) <= 3.0
    y1 = res.extra["y1"]
    assert np.allclose(y1 / 1e-4, np.rint(y1 / 1e-4), rtol=0, atol=1e-6)  # on the encoder's grid
    assert np.max(np.abs(y1 - res.x[:, 0])) < 0.5e-4 + 6e-4  # half a count plus 6 sigma of noise
    assert np.max(np.abs(res.extra["friction_w"])) <= 0.45 / 1e5  # h = 1 us: the bristles stay physical
    assert "warnings" not in res.info


def test_the_controller_example_runs_as_written():
    """The third example: the paper's sg law as a discrete controller at 1 kHz, on the measurements of a
    sampled-data run of the README's truth (the first example's plant) and model."""
    import adaptcomp as ac

    first, real = blocks("python")[:2]
    deploy = next(b for b in blocks("python") if "ac.Controller(" in b)
    ns = {}
    exec(compile(first.split("res = ac.simulate")[0], "README.md", "exec"), ns)
    exec(next(line for line in real.splitlines() if line.startswith("model = ")), ns)
    res = ac.simulate(ns["plant"], ns["control"], ns["law"], ns["ref"], x0=[0.5, 0], t_end=2, model=ns["model"],
                      controller=ac.Sampled(ts=1e-3))  # fmt: skip
    # the example's t, y: the first sample of the run; its t, Y: the whole log (after a reset)
    code = deploy.replace("ctl.run(t, Y)", "ctl.reset(Y[0]).run(res.time, Y)")
    ns.update(t=0.0, y=res.x[0], Y=res.x, res=res)
    exec(compile(code, "README.md", "exec"), ns)
    assert ns["u"] == res.u[0]
    assert np.array_equal(ns["U"], res.u) and np.array_equal(ns["Theta_hat"], res.theta_hat)


def test_the_design_example_runs_as_written(capsys):
    """The speed-gradient design of the README, on the first example's plant and control."""
    first = blocks("python")[0]
    design = next(b for b in blocks("python") if "SpeedGradientDesign" in b)
    ns = {}
    exec(compile(first.split("res = ac.simulate")[0], "README.md", "exec"), ns)
    exec(compile(design, "README.md", "exec"), ns)
    out = capsys.readouterr().out
    assert out.count(": holds (symbolic") == 4 and "c = 1.5359" in out


def test_scenario_example_is_valid():
    text = blocks("toml")[0]
    sc = loads(text, file="README.md")
    assert [s.label for s in sc.laws] == ["Huang", "proposed"]


def test_sweep_example_is_valid_and_matches_the_shipped_file(tmp_path):
    from adaptcomp.sweep import load_spec

    text = blocks("toml")[1]
    f = tmp_path / "sweep.toml"
    f.write_text(text)
    plan = load_spec(f)["plan"]
    assert plan.n_runs == 5 * 50 + 50  # the proposed law at 5 gains x 50 samples; Huang at the 50 samples
    shipped = (README.parent / "examples" / "sweeps" / "gamma-theta.toml").read_text()
    body = lambda t: [re.sub(r"\s+#.*$", "", l) for l in t.splitlines() if l.strip() and not l.startswith("#")]
    assert body(text) == body(shipped)


def test_the_interop_sentence_runs_as_written_with_gains_or_a_control():
    """README: ``controller_system(plant, gains, law)`` on the first example's objects, with the gains alone
    (the sentence's [10, 5]) and with its LinearizingControl; and the sign(x2) caveat of the 1e-6 claim."""
    import pytest

    pytest.importorskip("control", reason="python-control is in the test extras")
    from adaptcomp import interop

    text = " ".join(README.read_text().split())
    call = re.search(r"`(controller_system\(plant, gains, law\))`", text).group(1)
    ns = {}
    exec(compile(blocks("python")[0].split("res = ac.simulate")[0], "README.md", "exec"), ns)
    ns["controller_system"] = interop.controller_system
    for gains in ([10, 5], ns["control"]):
        sys_ = eval(call, {**ns, "gains": gains})
        assert list(sys_.input_labels) == ["x1", "x2", "xd1", "xd2", "x1d_n"] and sys_.output_labels[0] == "u"
    assert "With sign(x2) in the basis it does not" in text and '"rtol": 1e-4, "atol": 1e-7' in text
    assert "That is the time of an idle machine" in text
