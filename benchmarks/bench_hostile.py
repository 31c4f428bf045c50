"""How fast and how clearly the command answers the corpus of hostile inputs (tests/hostile/).

Every bad scenario file and sweep file of the corpus goes through `adaptcomp check` / `adaptcomp
sweep` in this process, with the memo of assembled loops cleared before each one (so each answer
includes its parsing, derivations and checks, as in a new process, but not the imports). Prints the
count, how many were answered with exit 2 and a message naming the file, and the slowest answers;
then the wall time of a few answers in a new process (imports included).

    .venv/bin/python benchmarks/bench_hostile.py
"""

from __future__ import annotations

import contextlib
import io
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from adaptcomp import loop  # noqa: E402
from adaptcomp.cli import main  # noqa: E402
from hostile.scenarios import CASES  # noqa: E402
from hostile.sweeps import SWEEPS  # noqa: E402
from test_hostile import scenario_text, sweep_text  # noqa: E402


def answer(argv: list[str]) -> tuple[int, str, float]:
    loop._MEMO.clear()
    err = io.StringIO()
    tic = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, err.getvalue(), time.perf_counter() - tic


def main_() -> None:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "base.toml").write_text(scenario_text({"set": {}}))
        (tmp / "bad.toml").write_text(scenario_text({"set": {"plant.order": 0}}))
        for name, (change, key) in CASES.items():
            path = tmp / "case.toml"
            path.write_text(scenario_text(change))
            code, err, s = answer(["check", str(path)])
            rows.append(
                (f"scenario: {name}", code == 2 and str(path) in err and key in err and "Traceback" not in err, s)
            )
        for name, (change, key) in SWEEPS.items():
            path = tmp / "spec.toml"
            path.write_bytes(sweep_text(change))
            code, err, s = answer(["sweep", str(path), "--out", str(tmp / "out")])
            rows.append((f"sweep: {name}", code == 2 and str(path) in err and key in err and "Traceback" not in err, s))
        clear = sum(ok for _, ok, _ in rows)
        times = [s for *_, s in rows]
        print(f"{len(rows)} hostile files ({len(CASES)} scenarios, {len(SWEEPS)} sweep files): {clear} answered with "
              f"exit 2 and a message naming the file and the key")  # fmt: skip
        print(f"answer time: median {statistics.median(times) * 1e3:.1f} ms, max {max(times) * 1e3:.0f} ms, "
              f"{sum(s > 1 for s in times)} over 1 s")  # fmt: skip
        for name, ok, s in sorted(rows, key=lambda r: -r[2])[:5]:
            print(f"  {s * 1e3:7.0f} ms  {name}{'' if ok else '  (NOT CLEAR)'}")
        for name, ok, _ in rows:
            if not ok:
                print(f"  not clear: {name}")
        print("in a new process (imports included):")
        for name in ("order 1e9 integer", "basis tower of powers", "t_end 1e12", "huang q negative at the origin"):
            path = tmp / "case.toml"
            path.write_text(scenario_text(CASES[name][0]))
            tic = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "adaptcomp", "check", str(path)], capture_output=True)
            print(f"  {time.perf_counter() - tic:5.2f} s  exit {proc.returncode}  {name}")


if __name__ == "__main__":
    main_()
