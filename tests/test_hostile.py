"""The corpus of hostile inputs (tests/hostile/): every one gets a clear answer, and nothing is done.

For every bad scenario file, `adaptcomp check` and `adaptcomp run` exit with 2 and one short
paragraph that names the file and the dotted key; no traceback; nothing simulated; no output
folder made. The sweep files, the API calls and the crafted result files are held the same way.
"""

from __future__ import annotations

import copy
import os
import signal
import time
from contextlib import contextmanager

import pytest

from adaptcomp import _toml
from adaptcomp.cli import main
from hostile.scenarios import BASE, CASES, DROP

SECONDS = 20  # a case that takes longer than this hangs; a clear answer takes well under a second


@contextmanager
def deadline(seconds: int = SECONDS):
    """Fail (instead of hanging the suite) when a case takes longer than ``seconds``."""

    def expire(*_):
        raise TimeoutError(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _set(data: dict, path: str, value) -> None:
    *parents, last = path.split(".")
    for p in parents:
        data = data.setdefault(p, {})
    if value is DROP:
        data.pop(last, None)
    else:
        data[last] = value


def scenario_text(change: dict | str) -> str:
    """The base scenario with one change, as TOML."""
    if isinstance(change, str):
        return change
    data = copy.deepcopy(BASE)
    for path, value in change["set"].items():
        _set(data, path, value)
    return to_toml(data)


def to_toml(data: dict) -> str:
    lines = [f"{k} = {_toml.value(v)}" for k, v in data.items() if not isinstance(v, (dict, list)) or k == "laws"
             and not (isinstance(v, list) and v and all(isinstance(e, dict) for e in v))]  # fmt: skip
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(_toml.table(f"[{k}]", v))
    for entry in data.get("laws", []) if isinstance(data.get("laws"), list) else []:
        if isinstance(entry, dict):
            lines.append(_toml.table("[[laws]]", entry))
    return "\n".join(lines) + "\n"


@pytest.fixture
def nothing_runs(monkeypatch):
    """Fail when anything is integrated: a bad input is refused before any run."""
    import sys

    import adaptcomp.kernel.batch
    import adaptcomp.simulate
    import adaptcomp.sweep.fill  # noqa: F401 - imported lazily by the package: here, before the patches

    calls = []

    def refuse(*args, **kwargs):
        calls.append(1)
        raise AssertionError("a run was started for a bad input")

    monkeypatch.setattr(sys.modules["adaptcomp.simulate"], "integrate", refuse)
    monkeypatch.setattr(sys.modules["adaptcomp.kernel.batch"], "run_batch", refuse)
    monkeypatch.setattr(sys.modules["adaptcomp.sweep.fill"], "run_batch", refuse)
    return calls


def answer(capsys, *argv) -> tuple[int, str, float]:
    tic = time.perf_counter()
    with deadline():
        code = main(list(argv))
    seconds = time.perf_counter() - tic
    captured = capsys.readouterr()
    return code, captured.err, seconds


def assert_clear(err: str, file: str, key: str) -> None:
    assert "Traceback" not in err
    assert err.startswith("error: "), err[:300]
    assert err.count("\n") <= 12, err[:2000]  # one short paragraph (a formula error adds its caret)
    assert len(err) < 2000, err[:300]
    assert file in err, err[:300]
    if key:
        assert f"{key}" in err, err[:300]
    assert "np.float64" not in err and "array(" not in err, err[:300]


@pytest.mark.parametrize("name", list(CASES))
def test_bad_scenario_is_refused_by_check_and_run(name, tmp_path, capsys, nothing_runs):
    change, key = CASES[name]
    path = tmp_path / "bad.toml"
    path.write_text(scenario_text(change))
    code, err, _ = answer(capsys, "check", str(path))
    assert code == 2, err[:500]
    assert_clear(err, str(path), key)
    out = tmp_path / "out"
    code, err_run, _ = answer(capsys, "run", str(path), "--out", str(out))
    assert code == 2 and err_run == err
    assert not out.exists()
    assert nothing_runs == []


def test_the_base_scenario_of_the_corpus_is_valid(tmp_path, capsys):
    path = tmp_path / "base.toml"
    path.write_text(scenario_text({"set": {}}))
    code, err, _ = answer(capsys, "check", str(path))
    assert code == 0, err


# -- sweep files ---------------------------------------------------------------------------------


def sweep_text(change) -> bytes:
    from hostile.sweeps import DROP as SDROP
    from hostile.sweeps import SPEC

    if isinstance(change, bytes):
        return change
    if isinstance(change, str):
        return change.encode()
    data = copy.deepcopy(SPEC)
    for key, value in change["set"].items():
        if value is SDROP:
            data.pop(key, None)
        else:
            data[key] = value
    lines = [f"{k} = {_toml.value(v)}" for k, v in data.items() if k != "axes"]
    if "axes" in data:
        axes = data["axes"]
        if isinstance(axes, dict):
            lines.append("[axes]")
            lines += [f"{_toml.value(p)} = {_toml.value(v)}" for p, v in axes.items()]
        else:
            lines.insert(0, f"axes = {_toml.value(axes)}")
    return ("\n".join(lines) + "\n").encode()


from hostile.sweeps import SWEEPS  # noqa: E402


@pytest.mark.parametrize("name", list(SWEEPS))
def test_bad_sweep_file_is_refused(name, tmp_path, capsys, nothing_runs):
    change, key = SWEEPS[name]
    (tmp_path / "base.toml").write_text(scenario_text({"set": {}}))
    (tmp_path / "bad.toml").write_text(scenario_text({"set": {"plant.order": 0}}))
    spec = tmp_path / "spec.toml"
    spec.write_bytes(sweep_text(change))
    out = tmp_path / "out"
    code, err, _ = answer(capsys, "sweep", str(spec), "--out", str(out))
    assert code == 2, err[:500]
    assert_clear(err, str(spec), key)
    assert not out.exists()
    assert nothing_runs == []


def test_the_base_sweep_of_the_corpus_runs(tmp_path, capsys):
    (tmp_path / "base.toml").write_text(scenario_text({"set": {}}))
    spec = tmp_path / "spec.toml"
    spec.write_bytes(sweep_text({"set": {"figures": False}}))
    code, err, _ = answer(capsys, "sweep", str(spec), "--out", str(tmp_path / "out"))
    assert code == 0, err
    assert (tmp_path / "out" / "results.csv").read_text().count("\n") == 5  # a header and 4 runs


# -- output folders and sizes --------------------------------------------------------------------

OUTS = {
    "out is a file": (lambda tmp: _file(tmp / "taken"), "is a file"),
    "out under a file": (lambda tmp: _file(tmp / "taken") / "sub", "lies under"),
}


def _file(p):
    p.write_text("x")
    return p


@pytest.mark.parametrize("command", ["run", "compare", "sweep", "reproduce"])
@pytest.mark.parametrize("case", list(OUTS))
def test_a_bad_output_folder_is_refused_before_anything_runs(command, case, tmp_path, capsys, nothing_runs):
    make, words = OUTS[case]
    out = make(tmp_path)
    base = tmp_path / "base.toml"
    base.write_text(scenario_text({"set": {}}))
    spec = tmp_path / "spec.toml"
    spec.write_bytes(sweep_text({"set": {}}))
    argv = {"run": ["run", str(base)], "compare": ["compare", str(base)], "sweep": ["sweep", str(spec)],
            "reproduce": ["reproduce"]}[command]  # fmt: skip
    code, err, _ = answer(capsys, *argv, "--out", str(out))
    assert code == 2, err
    assert "--out" in err and words in err and "Traceback" not in err
    assert nothing_runs == []


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root may write in any folder")
def test_an_unwritable_output_folder_is_refused(tmp_path, capsys, nothing_runs):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    base = tmp_path / "base.toml"
    base.write_text(scenario_text({"set": {}}))
    code, err, _ = answer(capsys, "run", str(base), "--out", str(locked / "out"))
    assert code == 2 and "cannot be" in err


def test_a_study_whose_files_would_be_huge_is_refused_with_the_record_every_that_fits(tmp_path, capsys, nothing_runs):
    path = tmp_path / "long.toml"
    path.write_text(scenario_text({"set": {"simulation.t_end": 1000.0, "simulation.dt": 1e-4,
                                           "simulation.memory_limit_mb": 4096.0}}))  # fmt: skip
    code, err, seconds = answer(capsys, "run", str(path), "--out", str(tmp_path / "out"))
    assert code == 2, err
    assert "simulation.record_every" in err and "record_every = " in err and "GB" in err
    assert not (tmp_path / "out").exists()
    # the same study in memory: refused by the memory guard of the run (1 GB by default)
    path.write_text(scenario_text({"set": {"simulation.t_end": 1000.0, "simulation.dt": 1e-4}}))
    code, err, _ = answer(capsys, "check", str(path))
    assert code == 2 and "memory_limit_mb = 1024" in err and "record_every = " in err


def test_compare_by_an_unknown_column_is_refused_before_loading(tmp_path, capsys, nothing_runs):
    code, err, _ = answer(capsys, "compare", str(tmp_path / "missing.toml"), "--by", "speed")
    assert code == 2 and "--by must be one of" in err


# -- the API ---------------------------------------------------------------------------------------

from adaptcomp.errors import InputError  # noqa: E402
from hostile.calls import CALLS  # noqa: E402


@pytest.mark.parametrize("name", list(CALLS))
def test_bad_api_call_raises_an_input_error_naming_its_field(name):
    call, field = CALLS[name]
    with deadline(), pytest.raises(InputError) as err:
        call()
    assert err.value.field == field, (err.value.field, str(err.value))
    text = str(err.value)
    assert len(text) < 1500 and "np.float64" not in text and "array(" not in text, text


# -- crafted result files --------------------------------------------------------------------------

from hostile.results import RESULTS  # noqa: E402


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    import numpy as np

    from hostile.calls import run

    folder = tmp_path_factory.mktemp("good")
    res = run()
    res.save(folder / "good.npz")
    res.save(folder / "good.csv")
    with np.load(folder / "good.npz") as f:
        arrays = {k: f[k] for k in f.files}
    # the CSV cases start from the older one-file form: a first line '# {metadata}', then the table
    legacy = "# " + (folder / "good.json").read_text().strip() + "\n" + (folder / "good.csv").read_text()
    return arrays, legacy


@pytest.mark.parametrize("name", list(RESULTS))
def test_a_malformed_result_file_is_refused_naming_what_is_wrong(name, saved, tmp_path):
    from adaptcomp import Result

    suffix, make, words = RESULTS[name]
    path = tmp_path / f"bad{suffix}"
    path.write_bytes(make(*saved))
    with pytest.raises(InputError) as err:
        Result.load(path)
    text = str(err.value)
    assert str(path) in text and "not a valid adaptcomp result" in text and words in text, text
    assert err.value.field == "path"


def test_the_good_result_files_load(saved, tmp_path):
    from adaptcomp import Result

    arrays, csv_text = saved
    (tmp_path / "g.csv").write_text(csv_text)
    res = Result.load(tmp_path / "g.csv")
    assert res.x.shape == arrays["x"].shape and np_equal(res.u, arrays["u"])


def np_equal(a, b) -> bool:
    import numpy as np

    return bool(np.array_equal(a, b))
