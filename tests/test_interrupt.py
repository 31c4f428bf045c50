"""Issue 30: Ctrl-C stops a long run at once, keeps nothing half-written, says what it kept, and exits 130."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import adaptcomp as ac
import adaptcomp.kernel.engine as engine
from _helpers import case_scenario

LONG = case_scenario(
    "long",
    """
[simulation]
t_end = 1000.0
record_every = 1000
[controller]
ts = 0.001
substeps = 1000
[[laws]]
law = "sg"
gamma = 120.0
""",
)  # 1e9 RK4 steps of the plant: a minute or more in one piece


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process")
def test_ctrl_c_stops_a_long_run_and_exits_130_keeping_only_whole_files(tmp_path):
    (tmp_path / "long.toml").write_text(LONG)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(Path(ac.__file__).parents[1]))
    cmd = [sys.executable, "-m", "adaptcomp", "run", str(tmp_path / "long.toml"), "--out", str(out), "--no-figures"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        while not (out / "scenario.toml").exists():  # written just before the runs start
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        time.sleep(1.0)  # into the run
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)  # a bound far below the run's own length
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert "interrupted during the run of law 'sg' (0 of 1 runs done, none written" in err
    assert f"kept in {out}/: scenario.toml" in err and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["scenario.toml"]  # no partial result, no temporary file
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_long_sampled_run_goes_to_the_kernel_in_short_segments_with_the_same_result(monkeypatch):
    assert engine.segment_steps(10**7, 1000) == 2000  # 2e6 plant steps a call: Ctrl-C is seen between calls
    assert engine.segment_steps(10**7, 0) == 250_000 and engine.segment_steps(100, 1000) == 100
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    args = dict(plant=plant, control=ac.LinearizingControl(gains=[10.0, 5.0]), law=ac.laws.SpeedGradient(gamma=120.0),
                reference=ac.Reference("cos(t)"), x0=[0.5, 0.0], t_end=0.5, record_every=7,
                controller=ac.Sampled(ts=1e-3, substeps=100))  # fmt: skip
    whole = ac.simulate(**args)
    monkeypatch.setattr(engine, "SEGMENT_WORK", 3000)  # 30 samples a call
    calls = []
    pieces = ac.simulate(**args, progress=calls.append)
    assert calls[:2] == [30, 60] and calls[-1] == 500
    for name in ("time", "x", "theta_hat", "u"):
        assert np.array_equal(getattr(whole, name), getattr(pieces, name)), name
