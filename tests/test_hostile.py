"""The corpus of hostile inputs (tests/hostile/): every one gets a clear answer, and nothing is done.

For every bad scenario file, `adaptcomp check` and `adaptcomp run` exit with 2 and one short
paragraph that names the file and the dotted key; no traceback; nothing simulated; no output
folder made. The sweep files, the API calls and the crafted result files are held the same way.
"""

from __future__ import annotations

import copy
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

    calls = []

    def refuse(*args, **kwargs):
        calls.append(1)
        raise AssertionError("a run was started for a bad input")

    monkeypatch.setattr(sys.modules["adaptcomp.simulate"], "integrate", refuse)
    monkeypatch.setattr(sys.modules["adaptcomp.batch"], "run_batch", refuse)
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
