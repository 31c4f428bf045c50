"""Speed of one case-study run (10 s at dt = 1 ms, RK4, sg law, full recording).

Compares, side by side in one process run:
  * the hand-written C loop in benchmarks/c/case_study_sg.c, compiled now with the system's cc -O2;
  * adaptcomp's compiled kernel alone (the numba call on prepared arrays);
  * adaptcomp.simulate(...) end to end (validation, parameter packing, kernel, Result).
and the time to get a kernel: compiling it in a new process with an empty cache, and
loading it from the disk cache in another new process.

    .venv/bin/python benchmarks/bench_case_study.py [--repeats 50]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def build_c(name: str = "case_study_sg") -> Path:
    """benchmarks/c/NAME.c built with cc -O2 into benchmarks/_build/NAME."""
    out = HERE / "_build"
    out.mkdir(exist_ok=True)
    exe = out / name
    cc = os.environ.get("CC", "cc")
    subprocess.run([cc, "-O2", "-o", str(exe), str(HERE / "c" / f"{name}.c"), "-lm"], check=True)
    return exe


def case():
    import adaptcomp as ac

    return (
        ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3]),
        ac.LinearizingControl(gains=[10, 5]),
        ac.laws.SpeedGradient(gamma=120),
        ac.Reference("cos(t)"),
    )


def best_median(f, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    ts.sort()
    return ts[0], ts[len(ts) // 2]


COLD = textwrap.dedent("""
    import time, json
    t0 = time.perf_counter()
    import adaptcomp as ac
    t1 = time.perf_counter()
    plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
    res = ac.simulate(plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.SpeedGradient(gamma=120),
                      ac.Reference("cos(t)"), x0=[0.5, 0], t_end=10, dt=1e-3)
    t2 = time.perf_counter()
    print(json.dumps({"import": t1 - t0, "first_simulate": t2 - t1,
                      "kernel_first_call": res.info["first_call_seconds"]}))
""")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=50)
    args = ap.parse_args()

    import adaptcomp as ac
    from adaptcomp.kernel.engine import integrate, kernel_for
    from adaptcomp.kernel.loop import assemble_with_values

    exe = build_c()
    c = json.loads(subprocess.run([str(exe), str(args.repeats)], capture_output=True, text=True, check=True).stdout)

    plant, control, law, ref = case()
    run = lambda: ac.simulate(plant, control, law, ref, x0=[0.5, 0.0], t_end=10, dt=1e-3)
    res = run()  # compile or load once
    loop, values = assemble_with_values(plant, control, law, ref)
    k = kernel_for(loop, "rk4")
    p = loop.pack(values)
    x0 = np.array([0.5, 0.0])
    kern = lambda: integrate(k, loop, x0, p, t0=0.0, dt=1e-3, nsteps=10000, record_every=1, bound=1e6)
    kb, km = best_median(kern, args.repeats)
    sb, sm = best_median(run, args.repeats)
    agree = max(abs(res.x[-1, 0] - c["x1"]), abs(res.x[-1, 1] - c["x2"]), abs(res.theta_hat[-1, 0] - c["thetahat1"]))

    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "ADAPTCOMP_CACHE_DIR": tmp}
        cold = json.loads(
            subprocess.run([sys.executable, "-c", COLD], env=env, capture_output=True, text=True, check=True).stdout
        )
        warm = json.loads(
            subprocess.run([sys.executable, "-c", COLD], env=env, capture_output=True, text=True, check=True).stdout
        )

    print(f"one case-study run: 10 s at dt = 1 ms, RK4, sg law, every step recorded (best / median of {args.repeats})")
    print(f"  C loop (cc -O2)               {c['best'] * 1e3:8.3f} ms / {c['median'] * 1e3:8.3f} ms")
    print(
        f"  adaptcomp kernel              {kb * 1e3:8.3f} ms / {km * 1e3:8.3f} ms   "
        f"ratio to C {kb / c['best']:.2f} / {km / c['median']:.2f}"
    )
    print(
        f"  adaptcomp.simulate()          {sb * 1e3:8.3f} ms / {sm * 1e3:8.3f} ms   "
        f"ratio to C {sb / c['best']:.2f} / {sm / c['median']:.2f}"
    )
    print(f"  final state agrees with C to  {agree:.2e}")
    print("getting a kernel, in a new process (import of adaptcomp excluded):")
    print(
        f"  empty cache (generate + compile): first simulate {cold['first_simulate']:.2f} s "
        f"(kernel first call {cold['kernel_first_call']:.2f} s); import {cold['import']:.2f} s"
    )
    print(
        f"  cached kernel (load from disk):   first simulate {warm['first_simulate']:.2f} s "
        f"(kernel first call {warm['kernel_first_call']:.2f} s); import {warm['import']:.2f} s"
    )


if __name__ == "__main__":
    main()
