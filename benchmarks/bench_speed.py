"""The rows of issue 14's table that are about waiting: import, a new structure, a cached one, the demo, the suite.

Each is measured in new processes (as a user meets it), best and median of repeats, on both backends
where the backend matters (``ADAPTCOMP_BACKEND=c`` and ``numba``):

  * ``import adaptcomp`` (its bytecode compiled first, as pip compiles an installed package's);
  * the import of numpy, sympy and scipy.linalg, which the first simulate pays (reported apart; with
    sympy's own deferred import of sympy.tensor, which its first addition of two symbols triggers);
  * the first ``simulate`` of the case study with an empty kernel cache (generate + compile), and with the
    kernel cached by an earlier process; both after the dependencies above are imported;
  * ``adaptcomp reproduce`` (``make demo``'s job) with an empty cache and with a warm one;
  * with ``--suite``: the whole test suite with an empty kernel cache, as ``make test`` runs it (minutes).

The run and batch rows (against the C loops of benchmarks/c) are ``bench_vs_c.py``'s.

    .venv/bin/python benchmarks/bench_speed.py [--repeats 5] [--suite]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

FIRST = textwrap.dedent("""
    import json, time
    t0 = time.perf_counter()
    import adaptcomp as ac
    t1 = time.perf_counter()
    import numpy, sympy, scipy.linalg
    sympy.Symbol("a") + sympy.Symbol("b")  # sympy imports sympy.tensor (0.05 s) at its first addition
    t2 = time.perf_counter()
    plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
    res = ac.simulate(plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.SpeedGradient(gamma=120),
                      ac.Reference("cos(t)"), x0=[0.5, 0], t_end=10, dt=1e-3)
    t3 = time.perf_counter()
    print(json.dumps({"import": t1 - t0, "deps": t2 - t1, "first": t3 - t2, "backend": res.info["backend"]}))
""")


def child(script: str, env: dict) -> dict:
    out = subprocess.run([sys.executable, "-c", script], env={**os.environ, **env}, capture_output=True, text=True,
                         check=True).stdout  # fmt: skip
    return json.loads(out.strip().splitlines()[-1])


def stats(values: list[float]) -> str:
    v = sorted(values)
    return f"{v[0]:6.2f} / {v[len(v) // 2]:6.2f} s"


def wall(cmd: list[str], env: dict, cwd: Path | None = None) -> float:
    t = time.perf_counter()
    done = subprocess.run(cmd, env={**os.environ, **env}, cwd=cwd, capture_output=True, text=True)
    if done.returncode:  # say why, not only that it failed: the last lines of what the command printed
        tail = "\n".join((done.stdout + done.stderr).splitlines()[-40:])
        raise SystemExit(f"{' '.join(cmd[:4])} ... exited {done.returncode}:\n{tail}")
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--suite", action="store_true", help="also the whole test suite with an empty kernel cache")
    args = ap.parse_args()
    r = args.repeats
    # As a user meets it: pip compiles an installed package's bytecode, and an editable install's first import
    # writes it.  Under PYTHONDONTWRITEBYTECODE=1 (some CI and sandboxes) every new process would compile the
    # whole package from source instead, and these rows would measure the size of the source, not the import.
    pkg = importlib.util.find_spec("adaptcomp").submodule_search_locations[0]
    subprocess.run([sys.executable, "-m", "compileall", "-q", pkg], check=True, capture_output=True)
    print(f"waiting times, new processes, best / median of {r} (numba: of {max(2, r // 2)} for a new structure)")
    rows: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for backend in ("c", "numba"):
            n_new = r if backend == "c" else max(2, r // 2)
            for i in range(n_new):
                cache = Path(tmp) / f"{backend}{i}"
                got = child(FIRST, {"ADAPTCOMP_CACHE_DIR": str(cache), "ADAPTCOMP_BACKEND": backend})
                assert got["backend"] == backend, got
                rows.setdefault(f"new structure, {backend}", []).append(got["first"])
                rows.setdefault("import adaptcomp", []).append(got["import"])
                rows.setdefault("import numpy, sympy, scipy.linalg", []).append(got["deps"])
            for _ in range(r):
                got = child(
                    FIRST, {"ADAPTCOMP_CACHE_DIR": str(Path(tmp) / f"{backend}0"), "ADAPTCOMP_BACKEND": backend}
                )
                rows.setdefault(f"cached structure, {backend}", []).append(got["first"])
        for name in ("import adaptcomp", "import numpy, sympy, scipy.linalg"):
            print(f"  {name:44s} {stats(rows[name])}")
        for backend in ("c", "numba"):
            print(f"  first simulate, new structure ({backend:5s})        {stats(rows[f'new structure, {backend}'])}")
            print(
                f"  first simulate, cached structure ({backend:5s})     {stats(rows[f'cached structure, {backend}'])}"
            )

        exe = [sys.executable, "-m", "adaptcomp", "reproduce", "--out"]
        for backend in ("c", "numba"):
            cold, warm = [], []
            for i in range(2):
                cache = Path(tmp) / f"demo-{backend}{i}"
                cold.append(wall([*exe, str(Path(tmp) / "out")], {"ADAPTCOMP_CACHE_DIR": str(cache),
                                                                   "ADAPTCOMP_BACKEND": backend}))  # fmt: skip
            for _ in range(3):
                warm.append(wall([*exe, str(Path(tmp) / "out")], {"ADAPTCOMP_CACHE_DIR": str(cache),
                                                                   "ADAPTCOMP_BACKEND": backend}))  # fmt: skip
            print(f"  adaptcomp reproduce ({backend:5s}): empty cache {stats(cold)}, cached {stats(warm)}")

        if args.suite:
            t = wall([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-x", "-n", "auto"],
                     {"ADAPTCOMP_CACHE_DIR": str(Path(tmp) / "suite")}, cwd=ROOT)  # fmt: skip
            print(f"  the test suite, empty kernel cache:          {t:6.0f} s")


if __name__ == "__main__":
    main()
