"""adaptcomp against the plain C loops of a case-study run, measured interleaved in one run of the machine.

The baselines are ``benchmarks/c/case_study_rk4.c`` (a recording RK4 loop: ``RK4 300 rec`` prints ``... X ms
per 10 s trajectory``) and ``benchmarks/c/batch_metrics.c`` (a metrics-only batch: ``BATCH 2000`` prints ``... X
ms per run ...``), built now with ``cc -O2`` unless executables are given, and
``benchmarks/c/case_study_rk4_same.c``: the same recording loop storing what ``simulate`` records (t, the 5
states and the 13 signals with the whole V: 19 doubles a step, where the shared loop stores 11):

    .venv/bin/python benchmarks/bench_vs_c.py [--rk4 ./rk4 --batch ./bm] [--rounds 3]

Prints, per round and as best/median over the rounds: the C recording loop against the recording kernel and
``simulate()`` (best of 50 each), and the C batch per core against the batched kernel on one thread
(``NUMBA_NUM_THREADS=1`` in a child process; 2,000 runs, theta within +-50 %, x0 uniform in [-1, 1]^2), its kernel
specialised to the metrics the C loop computes, and with every declared metric.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import textwrap

import numpy as np

from bench_case_study import best_median, build_c  # noqa: E402 - the benchmarks' shared timer and build

BATCH = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    from adaptcomp.kernel.batch import run_batch
    from adaptcomp.kernel.loop import assemble_with_values
    from adaptcomp.files.scenario import load, packaged
    from adaptcomp.settings import SimulationSettings
    sc = load(packaged("yoo-yang-2005"))
    spec = next(s for s in sc.laws if s.label == "proposed")
    loop, values = assemble_with_values(sc.plant, sc.control, spec.law, sc.reference)
    N = int(sys.argv[1])
    rng = np.random.default_rng(1)
    params = np.tile(loop.pack(values), (N, 1))
    params[:, :3] = np.array([0.3, 0.1, 0.3]) * rng.uniform(0.5, 1.5, (N, 3))
    X0 = rng.uniform(-1, 1, (N, 2))
    sim = SimulationSettings(t_end=10.0, dt=1e-3)
    # what the C loop computes: IAE/ISE and max|e| after of e1, e2, e1's settling, theta_tilde's final norm and
    # convergence, the effort, V's largest rise (None: every declared metric, 41 on this loop)
    metrics = None if sys.argv[2] == "all" else ["iae_e1", "iae_e2", "ise_e1", "ise_e2", "max_abs_e1_after",
        "max_abs_e2_after", "settling_time_e1", "theta_tilde_final_norm", "theta_conv_time", "control_effort",
        "V_max_increase"]
    run_batch(loop, X0[:64], params[:64], sim=sim, options={"after": 5.0}, metrics=metrics)  # the lane libraries too
    t = time.perf_counter()
    run_batch(loop, X0, params, sim=sim, options={"after": 5.0}, metrics=metrics)
    print(json.dumps({"ms_per_run": (time.perf_counter() - t) / N * 1e3}))
""")


def c_ms(cmd: list[str]) -> float:
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return float(re.search(r"([0-9.]+) ms per", out).group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rk4", help="the recording loop's executable (default: built from benchmarks/c)")
    ap.add_argument("--batch", help="the batch loop's executable (default: built from benchmarks/c)")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    args.rk4 = args.rk4 or str(build_c("case_study_rk4"))
    args.batch = args.batch or str(build_c("batch_metrics"))
    same = str(build_c("case_study_rk4_same"))  # the same loop recording what simulate records (19 doubles a step)
    import adaptcomp as ac
    from adaptcomp.kernel.engine import integrate, kernel_for
    from adaptcomp.kernel.loop import assemble_with_values

    plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
    parts = (plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.SpeedGradient(gamma=120), ac.Reference("cos(t)"))
    loop, values = assemble_with_values(*parts)
    k, p, x0 = kernel_for(loop), loop.pack(values), np.array([0.5, 0.0])
    kern = lambda: integrate(k, loop, x0, p, t0=0.0, dt=1e-3, nsteps=10000, record_every=1, bound=1e6)
    run = lambda: ac.simulate(*parts, x0=[0.5, 0.0], t_end=10, dt=1e-3)
    run()
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    batch = lambda which: json.loads(subprocess.run([sys.executable, "-c", BATCH, "2000", which], env=env,
                                                    capture_output=True, text=True,
                                                    check=True).stdout.strip().splitlines()[-1])  # fmt: skip
    batch("same"), batch("all")  # compile or load the batched kernels
    rows = []
    for r in range(args.rounds):
        c_rec = c_ms([args.rk4, "300", "rec"])
        c_same = c_ms([same, "300"])
        kb, km = (1e3 * v for v in best_median(kern, 50))
        sb, sm = (1e3 * v for v in best_median(run, 50))
        c_batch = c_ms([args.batch, "2000"])
        b = batch("same")["ms_per_run"]
        b_all = batch("all")["ms_per_run"]
        rows.append((c_rec, kb, km, sb, sm, c_batch, b, b_all, c_same))
        print(f"round {r + 1}: C recording {c_rec:.3f} ms (what simulate records: {c_same:.3f} ms) | "
              f"kernel {kb:.3f} / {km:.3f} ms ({kb / c_rec:.2f}x) | "
              f"simulate {sb:.3f} / {sm:.3f} ms ({sb / c_rec:.2f}x) | C batch {c_batch:.3f} ms/run per core | "
              f"adaptcomp batch, 1 thread {b:.3f} ms/run ({c_batch / b:.2f} of C; every metric: {b_all:.3f} ms/run, "
              f"{c_batch / b_all:.2f})")  # fmt: skip
    a = np.array(rows)
    print(f"kernel / C recording: best {a[:, 1].min() / a[:, 0].min():.2f}, median {np.median(a[:, 2] / a[:, 0]):.2f}")
    print(
        f"simulate / C recording: best {a[:, 3].min() / a[:, 0].min():.2f}, median {np.median(a[:, 4] / a[:, 0]):.2f}"
    )
    print(f"simulate / the C loop recording what simulate records (19 doubles a step, not 11): best "
          f"{a[:, 3].min() / a[:, 8].min():.2f}, median {np.median(a[:, 4] / a[:, 8]):.2f}")  # fmt: skip
    print(f"batch per core, C / adaptcomp (the C loop's metrics): best {a[:, 5].min() / a[:, 6].min():.2f}, "
          f"median {np.median(a[:, 5] / a[:, 6]):.2f}")  # fmt: skip
    print(f"batch per core, C / adaptcomp (every metric, 41): best {a[:, 5].min() / a[:, 7].min():.2f}, "
          f"median {np.median(a[:, 5] / a[:, 7]):.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
