"""Issue 29's table: batches in lanes against the plain C loops, each row side by side with its baseline.

    .venv/bin/python benchmarks/bench_lanes.py [--rounds 3] [--lugre-seconds 30] [--million] [--studies]
        [--shared ../shared/bench]

Rows (best and median over the rounds; "today" is the scalar batch, ``ADAPTCOMP_LANES=off``, measured in the
same run):

* batch: 2,000 metrics-only runs of the case study on one core (the eleven metrics ``batch_metrics.c`` computes:
  ``bench_vs_c.py``'s child)
  against ``batch_metrics.c`` (scalar, -O2) and ``batch_lanes.c`` (-O3 -march=native -ffp-contract=off, L = 8),
  both from ``--shared`` (``benchmarks/c`` holds copies); adaptcomp at L = 8, 16 and the machine's default (32
  on x86-64 with AVX2);
* sweep: ``ac.sweep`` end to end, 10,000 runs into a Parquet store on 2 cores, against the scalar C loop's best
  per run times the cores, and the same sweep through a 2-worker Dask ``LocalCluster`` (``workers=2``): its
  efficiency is the in-process time over its time;
* million (``--million``): a 1,000,000-run Monte Carlo of the case study, 2 cores, into a Parquet store: seconds
  and the process's peak memory;
* LuGre: 32 sampled-data runs (Ts = 1 ms, 1 us substeps, ``--lugre-seconds`` each) on one core, against
  ``benchmarks/c/lugre_batch.c`` (scalar, -O2) and ``benchmarks/c/lugre_lanes.c`` (L = 8 and 16);
* studies (``--studies``): ``adaptcomp realism`` and ``adaptcomp robust`` with their kernels cached, in lanes and
  today.

Every adaptcomp figure is measured in a child process (``NUMBA_NUM_THREADS`` sets its cores,
``OPENBLAS_NUM_THREADS=1`` so that numpy's idle threads do not spin on the two cores).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from bench_vs_c import BATCH  # noqa: E402 - the metrics-only batch of the case study, in a child process

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
METRICS = ["iae_e1", "iae_e2", "ise_e1", "ise_e2", "max_abs_e1_after", "max_abs_e2_after", "settling_time_e1",
           "theta_tilde_final_norm", "theta_conv_time", "control_effort", "V_max_increase"]  # fmt: skip

SWEEP = textwrap.dedent("""
    import json, resource, sys, tempfile, time
    import adaptcomp as ac
    N, workers, chunk = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    metrics = json.loads(sys.argv[4])
    axes = {f"plant.theta[{i}]": {"distribution": "uniform", "low": 0.5 * v, "high": 1.5 * v}
            for i, v in enumerate([0.3, 0.1, 0.3])}
    axes.update({f"plant.x0[{i}]": {"distribution": "uniform", "low": -1.0, "high": 1.0} for i in range(2)})
    ac.sweep("yoo-yang-2005", axes, laws=["proposed"], runs=64, metrics=metrics)  # the kernels: loaded or built
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        df = ac.sweep("yoo-yang-2005", axes, laws=["proposed"], runs=N, metrics=metrics, out=d, progress=False,
                      chunk_size=chunk, workers=workers or None)
        seconds = time.perf_counter() - t
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"seconds": seconds, "ok": float((df.status == "ok").mean()), "rss_mb": rss, "rows": len(df)}))
""")

LUGRE = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    import adaptcomp as ac
    from adaptcomp.kernel.batch import run_batch
    from adaptcomp.kernel.loop import assemble_with_values
    from adaptcomp.parts.realism import Realism
    from adaptcomp.simulate import settings_for
    plant = ac.Plant(2, friction=ac.friction.LuGre(sigma0=1e5, sigma1=316.2, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.01),
                     forces=["0.1*x1"])
    realism = Realism(model=ac.Model(["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]),
                      controller=ac.Sampled(ts=1e-3, substeps=1000))
    loop, values = assemble_with_values(plant, ac.LinearizingControl(gains=[10.0, 5.0]),
                                        ac.laws.SpeedGradient(gamma=120.0), ac.Reference("cos(t)"), realism)
    N, T = int(sys.argv[1]), float(sys.argv[2])
    rng = np.random.default_rng(1)
    params = np.tile(loop.pack(values), (N, 1))
    X0 = np.column_stack([rng.uniform(-1, 1, N), np.zeros(N)])
    run_batch(loop, X0[:2], params[:2], sim=settings_for(realism, t_end=0.01, dt=1e-3), metrics=["iae_e1"])
    t = time.perf_counter()
    run_batch(loop, X0, params, sim=settings_for(realism, t_end=T, dt=1e-3), metrics=["iae_e1"])
    print(json.dumps({"s_per_run_second": (time.perf_counter() - t) / N / T}))
""")


def child(code: str, *args, lanes: str = "auto", threads: int = 1, timeout: float = 3600) -> dict:
    env = {**os.environ, "ADAPTCOMP_LANES": lanes, "NUMBA_NUM_THREADS": str(threads), "OPENBLAS_NUM_THREADS": "1",
           "PYTHONPATH": str(ROOT / "src")}  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code, *map(str, args)], env=env, capture_output=True, text=True,
                         timeout=timeout)  # fmt: skip
    if out.returncode != 0:
        raise SystemExit(f"a measurement failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def build(src: Path, name: str, folder: Path, flags: list[str]) -> Path:
    exe = folder / name
    subprocess.run([os.environ.get("CC", "cc"), *flags, "-o", str(exe), str(src), "-lm"], check=True)
    return exe


def number(cmd: list, pattern: str) -> float:
    out = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, check=True).stdout
    return float(re.search(pattern, out).group(1))


def summary(name: str, ours: list[float], base: list[float], better_is_lower: bool = True) -> str:
    """best: the best of each side; median: the median of the per-round ratios (base / ours)."""
    best = min(base) / min(ours) if better_is_lower else max(ours) / max(base)
    med = statistics.median(b / o for b, o in zip(base, ours))
    return f"{name}: best {best:.2f}, median {med:.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--lugre-seconds", type=float, default=30.0)
    ap.add_argument("--million", action="store_true", help="also the 1,000,000-run Monte Carlo")
    ap.add_argument("--studies", action="store_true", help="also adaptcomp realism and adaptcomp robust")
    ap.add_argument(
        "--shared",
        default=str(ROOT.parent / "shared" / "bench"),
        help="the shared C baselines (default ../shared/bench; benchmarks/c's copies where it is not)",
    )
    args = ap.parse_args()
    shared = Path(args.shared) if (Path(args.shared) / "batch_lanes.c").exists() else HERE / "c"
    if shutil.which(os.environ.get("CC", "cc")) is None:
        raise SystemExit("no C compiler: the baselines cannot be built")
    lanes_flags = ["-O3", "-march=native", "-ffp-contract=off"]
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        bm = build(shared / "batch_metrics.c", "bm", d, ["-O2"])
        bl = build(shared / "batch_lanes.c", "bl", d, [*lanes_flags, "-DL=8"])
        lb = build(HERE / "c" / "lugre_batch.c", "lb", d, ["-O2"])
        ll = {L: build(HERE / "c" / "lugre_lanes.c", f"ll{L}", d, [*lanes_flags, f"-DL={L}"]) for L in (8, 16)}
        met = json.dumps(METRICS)
        for lanes in ("off", "8", "16", "auto"):
            child(BATCH, 64, "same", lanes=lanes)  # every kernel and lane library built before any timing

        # -- the metrics-only batch on one core
        rows = {k: [] for k in ("bm", "bl", "off", "8", "16", "auto")}
        for r in range(args.rounds):
            rows["bm"].append(number([bm, 2000], r"([0-9.]+) ms per run"))
            rows["bl"].append(number([bl, 2000], r"([0-9.]+) ms per run"))
            for lanes in ("off", "8", "16", "auto"):
                rows[lanes].append(child(BATCH, 2000, "same", lanes=lanes)["ms_per_run"])
            print(f"batch round {r + 1}: C scalar {rows['bm'][-1]:.3f} ms/run, C lanes {rows['bl'][-1]:.3f}, adaptcomp"
                  f" today {rows['off'][-1]:.3f}, L=8 {rows['8'][-1]:.3f}, L=16 {rows['16'][-1]:.3f}, default "
                  f"{rows['auto'][-1]:.3f}", flush=True)  # fmt: skip
        for lanes in ("auto", "8", "16", "off"):
            label = {"auto": "default L", "off": "today (scalar)"}.get(lanes, f"L = {lanes}")
            print("  " + summary(f"batch / batch_metrics.c, {label}", rows[lanes], rows["bm"]) + " (x)")
            print("  " + summary(f"batch / batch_lanes.c, {label}", rows[lanes], rows["bl"]))

        # -- the sweep end to end, in process and through Dask
        sw = {k: [] for k in ("lanes", "off", "dask", "c")}
        child(SWEEP, 64, 0, 1024, met, threads=2)
        for r in range(args.rounds):
            sw["c"].append(number([bm, 2000], r"([0-9.]+) ms per run") / 2)  # the C loop's best x 2 cores
            sw["lanes"].append(child(SWEEP, 10000, 0, 1024, met, threads=2)["seconds"] / 10000 * 1e3)
            sw["off"].append(child(SWEEP, 10000, 0, 1024, met, lanes="off", threads=2)["seconds"] / 10000 * 1e3)
            sw["dask"].append(child(SWEEP, 10000, 2, 1024, met, threads=2)["seconds"] / 10000 * 1e3)
            print(f"sweep round {r + 1}: C x 2 cores {sw['c'][-1]:.4f} ms/run, lanes {sw['lanes'][-1]:.4f}, today "
                  f"{sw['off'][-1]:.4f}, Dask 2 workers {sw['dask'][-1]:.4f}", flush=True)  # fmt: skip
        print("  " + summary("sweep, 10,000 runs, 2 cores / C best x cores, lanes", sw["lanes"], sw["c"]) + " (x)")
        print("  " + summary("the same, today", sw["off"], sw["c"]) + " (x)")
        print("  " + summary("Dask LocalCluster (2 workers) efficiency against in-process, its start included",
                             sw["dask"], sw["lanes"]))  # fmt: skip
        big = {"in": child(SWEEP, 100000, 0, 4096, met, threads=2)["seconds"],
               "dask": child(SWEEP, 100000, 2, 4096, met, threads=2)["seconds"]}  # fmt: skip
        print(f"  100,000 runs in chunks of 4,096: in-process {big['in']:.1f} s, Dask 2 workers {big['dask']:.1f} s "
              f"(efficiency {big['in'] / big['dask']:.2f})", flush=True)  # fmt: skip

        if args.million:
            m = child(SWEEP, 1_000_000, 0, 16384, met, threads=2, timeout=7200)
            print(f"million-run Monte Carlo, 2 cores, Parquet store: {m['seconds']:.1f} s, peak memory "
                  f"{m['rss_mb']:.0f} MB, {m['rows']} rows, {100 * m['ok']:.1f} % ok", flush=True)  # fmt: skip

        # -- the sampled-data LuGre batch
        T = args.lugre_seconds
        lu = {k: [] for k in ("c", "c8", "c16", "lanes", "off")}
        child(LUGRE, 2, 0.01)
        child(LUGRE, 2, 0.01, lanes="off")
        for r in range(max(1, args.rounds - 2)):
            lu["c"].append(number([lb, 32, T], r"([0-9.]+) s per run-second"))
            lu["c8"].append(number([ll[8], 32, T], r"([0-9.]+) s per run-second"))
            lu["c16"].append(number([ll[16], 32, T], r"([0-9.]+) s per run-second"))
            lu["lanes"].append(child(LUGRE, 32, T)["s_per_run_second"])
            lu["off"].append(child(LUGRE, 32, T, lanes="off")["s_per_run_second"])
            print(f"LuGre round {r + 1} (32 runs of {T:g} s): C scalar {lu['c'][-1]:.4f} s per run-second, C lanes "
                  f"L=8 {lu['c8'][-1]:.4f}, L=16 {lu['c16'][-1]:.4f}, adaptcomp lanes {lu['lanes'][-1]:.4f}, today "
                  f"{lu['off'][-1]:.4f}", flush=True)  # fmt: skip
        print("  " + summary("LuGre batch / lugre_batch.c (scalar), lanes", lu["lanes"], lu["c"]) + " (x)")
        print("  " + summary("the same, today", lu["off"], lu["c"]) + " (x)")
        print("  " + summary("LuGre batch / lugre_lanes.c L=8", lu["lanes"], lu["c8"]))
        print("  " + summary("LuGre batch / lugre_lanes.c L=16", lu["lanes"], lu["c16"]))

        if args.studies:
            for study in ("realism", "robust"):
                times = {}
                for lanes in ("auto", "off", "auto", "off"):  # the first of each builds or loads its kernels
                    env = {**os.environ, "ADAPTCOMP_LANES": lanes, "OPENBLAS_NUM_THREADS": "1",
                           "PYTHONPATH": str(ROOT / "src")}  # fmt: skip
                    tic = time.perf_counter()
                    subprocess.run([sys.executable, "-m", "adaptcomp", study, "--out", str(d / f"{study}-{lanes}")],
                                   env=env, check=True, capture_output=True)  # fmt: skip
                    times[lanes] = time.perf_counter() - tic
                print(f"adaptcomp {study}, kernels cached: lanes {times['auto']:.1f} s, today {times['off']:.1f} s "
                      f"({times['auto'] / times['off']:.2f} of today)", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
