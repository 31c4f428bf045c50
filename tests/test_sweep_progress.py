"""A sweep's progress in scripts and notebooks (issue 30, section 4): tqdm's bar, not only on a terminal."""

import io
import sys

import pytest

from adaptcomp.sweep import Progress, sweep
from adaptcomp.sweep import progress as progress_module

AXES = {"plant.theta[0]": [0.2, 0.3, 0.4]}


def test_progress_true_shows_tqdm_s_bar_off_a_terminal(capsys):
    """A script's stderr (here pytest's capture) is no terminal: progress=True still draws the bar."""
    assert not sys.stderr.isatty()
    df = sweep("coulomb-servo", AXES, laws=["Huang"], metrics=["iae_e1"], progress=True)
    assert len(df) == 3
    err = capsys.readouterr().err
    assert "sweep: 100%|" in err and "3/3 [" in err and "run/s]" in err  # tqdm's text bar
    assert "runs done before this start" not in err  # not the log lines


def test_the_default_off_a_terminal_is_log_lines_and_false_is_silence(tmp_path, capsys):
    sweep("coulomb-servo", AXES, laws=["Huang"], metrics=["iae_e1"], out=tmp_path / "o")
    err = capsys.readouterr().err
    assert "sweep: 0/3 runs done before this start" in err and "sweep: 3/3 runs (100 %)" in err and "|" not in err
    sweep("coulomb-servo", AXES, laws=["Huang"], metrics=["iae_e1"], progress=False)
    assert capsys.readouterr().err == ""
    with pytest.raises(ValueError, match="progress must be True, False or None, got yes"):
        sweep("coulomb-servo", AXES, progress="yes")


def test_in_a_notebook_the_default_is_a_bar(monkeypatch):
    monkeypatch.setitem(sys.modules, "ipykernel.zmqshell", object())  # how tqdm.auto, and Progress, tell
    assert progress_module.in_notebook()
    s = io.StringIO()
    p = Progress(4, 1, stream=s)
    p.update(3)
    p.close()
    assert p.bar is not None and "sweep: 100%|" in s.getvalue() and "4/4" in s.getvalue()
