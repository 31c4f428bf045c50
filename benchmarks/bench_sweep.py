"""10,000 Monte-Carlo runs of the paper's case study (sg law, 10 s at 1 ms, RK4), metrics only.

Random true theta within +-50 % of [0.3, 0.1, 0.3] and random x0 (uniform in [-1, 1]^2).
Prints, measured side by side in one run:
  * the C loop's single-run rate (benchmarks/c/case_study_sg.c, cc -O2) and that rate times the cores;
  * adaptcomp's rate through the batched kernel alone, and through ac.sweep(...) end to end
    (planning, parameter filling, chunks written to a Parquet store, the final table), and the ratios;
  * the peak memory (max RSS) of a fresh process that runs the 10,000-run sweep.

    .venv/bin/python benchmarks/bench_sweep.py [--runs 10000]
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

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from bench_case_study import build_c  # noqa: E402

AXES = {
    "plant.theta[0]": {"distribution": "uniform", "low": 0.15, "high": 0.45},
    "plant.theta[1]": {"distribution": "uniform", "low": 0.05, "high": 0.15},
    "plant.theta[2]": {"distribution": "uniform", "low": 0.15, "high": 0.45},
    "plant.x0[0]": {"distribution": "uniform", "low": -1.0, "high": 1.0},
    "plant.x0[1]": {"distribution": "uniform", "low": -1.0, "high": 1.0},
}

CHILD = textwrap.dedent("""
    import json, resource, sys, time
    from adaptcomp.sweep import sweep
    axes = json.loads(sys.argv[1])
    t = time.perf_counter()
    df = sweep("yoo-yang-2005", axes, laws=["proposed"], runs=int(sys.argv[2]), out=sys.argv[3], progress=False)
    el = time.perf_counter() - t
    print(json.dumps({"seconds": el, "rows": len(df), "ok": int((df["status"] == "ok").sum()),
                      "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
""")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10000)
    args = ap.parse_args()
    cores = os.cpu_count() or 1

    exe = build_c()
    c_runs = []

    def c_loop():  # measured before and after each adaptcomp measurement: the VM's speed drifts
        c_runs.append(json.loads(subprocess.run([str(exe), "300"], capture_output=True, text=True, check=True).stdout))

    from adaptcomp.files.scenario import load, packaged
    from adaptcomp.kernel.batch import run_batch
    from adaptcomp.kernel.loop import assemble_with_values
    from adaptcomp.settings import SimulationSettings
    from adaptcomp.sweep import sweep

    sc = load(packaged("yoo-yang-2005"))
    spec = next(s for s in sc.laws if s.label == "proposed")
    loop, values = assemble_with_values(sc.plant, sc.control, spec.law, sc.reference)
    p0 = loop.pack(values)
    rng = np.random.default_rng(0)
    N = args.runs
    params = np.tile(p0, (N, 1))
    params[:, :3] = np.array([0.3, 0.1, 0.3]) * rng.uniform(0.5, 1.5, (N, 3))
    X0 = rng.uniform(-1, 1, (N, 2))
    sim = SimulationSettings(t_end=10.0, dt=1e-3)
    run_batch(loop, X0[:4], params[:4], sim=sim)  # compile or load
    sweep("yoo-yang-2005", AXES, laws=["proposed"], runs=8)  # warm the sweep path
    c_loop()
    t = time.perf_counter()
    S = run_batch(loop, X0, params, sim=sim).status
    kernel_s = time.perf_counter() - t
    c_loop()
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        df = sweep("yoo-yang-2005", AXES, laws=["proposed"], runs=N, out=os.path.join(tmp, "store"), progress=False)
        sweep_s = time.perf_counter() - t
        c_loop()
        child = json.loads(
            subprocess.run(
                [sys.executable, "-c", CHILD, json.dumps(AXES), str(N), os.path.join(tmp, "mem")],
                capture_output=True,
                text=True,
                check=True,
            )
            .stdout.strip()
            .splitlines()[-1]
        )
    best = min(c["best"] for c in c_runs)
    median = float(np.median([c["median"] for c in c_runs]))
    t_best, t_med = cores / best, cores / median
    print(f"{N} Monte-Carlo runs of the case study (sg, 10 s at 1 ms, RK4), metrics only, on {cores} cores")
    print(
        f"  C loop, one run (cc -O2; 3 x 300 runs, interleaved): best {best * 1e3:.3f} ms, median {median * 1e3:.3f} ms"
        f"  -> C rate x cores = {t_best:.0f} runs/s (best) / {t_med:.0f} runs/s (median)"
    )
    for name, sec, ok in (
        ("batched kernel alone", kernel_s, int((S[:, 0] == 0).sum())),
        ("ac.sweep(...) end to end, Parquet store", sweep_s, int((df["status"] == "ok").sum())),
    ):
        rate = N / sec
        print(
            f"  {name:40s} {sec:6.2f} s -> {rate:6.0f} runs/s = {rate / t_best:.0%} of C best x cores, "
            f"{rate / t_med:.0%} of C median x cores   ({ok} ok)"
        )
    print(
        f"  peak memory of a fresh process running the {N}-run sweep: {child['max_rss_mb']:.0f} MB "
        f"(it took {child['seconds']:.1f} s there, {N / child['seconds']:.0f} runs/s, kernels cached)"
    )


if __name__ == "__main__":
    main()
