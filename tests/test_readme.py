"""The README's Python example runs as written, and its scenario block is a valid scenario."""

import re
from pathlib import Path

import numpy as np

from adaptcomp.scenario import loads

README = Path(__file__).resolve().parents[1] / "README.md"


def blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(), flags=re.S)


def test_python_example_runs_as_written(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (code,) = blocks("python")
    ns = {}
    exec(compile(code, "README.md", "exec"), ns)
    out = capsys.readouterr().out
    assert "(10001,) (10001, 2) (10001, 2) (10001,) (10001, 3) (10001,)" in out
    assert (tmp_path / "run.npz").exists()
    assert np.allclose(ns["control"].P(2), [[1.35, 0.05], [0.05, 0.11]], atol=1e-12)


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
