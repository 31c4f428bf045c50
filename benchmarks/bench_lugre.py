"""Issue 11's speed figure: a 30 s LuGre run at h = 1 us (3e7 RK4 steps of the plant), against plain C.

Builds ``benchmarks/c/lugre_rk4.c`` with ``cc -O2`` in a temporary folder and times, interleaved in
the same minutes, one run of each mode on one core:

* sampled: Ts = 1 ms, 1000 RK4 substeps with u held, the sg law by forward Euler once per sample;
* continuous: the sg law inside every RK4 stage (h = 1 us).

    .venv/bin/python benchmarks/bench_lugre.py [--rounds 2]

Prints the seconds of each and their ratio, and checks that x1(30) agrees with C to 1e-9.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import adaptcomp as ac

HERE = Path(__file__).resolve().parent


def adaptcomp_run(mode: str) -> tuple[float, float]:
    plant = ac.Plant(2, friction=ac.friction.LuGre(sigma0=1e5, sigma1=316.2, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.01),
                     forces=["0.1*x1"])  # fmt: skip
    model = ac.Model(["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    kw = {"controller": ac.Sampled(ts=1e-3, substeps=1000)} if mode == "sampled" else {"dt": 1e-6}
    tic = time.perf_counter()
    res = ac.simulate(plant, ac.LinearizingControl(gains=[10.0, 5.0]), ac.laws.SpeedGradient(gamma=120.0),
                      ac.Reference("cos(t)"), x0=[0.5, 0.0], t_end=30.0, model=model, record_every=1000,
                      **kw)  # fmt: skip
    return time.perf_counter() - tic, float(res.x[-1, 0])


def c_run(exe: str, mode: str) -> tuple[float, float]:
    out = subprocess.run([exe, mode], capture_output=True, text=True, check=True).stdout
    m = re.search(r": ([0-9.]+) s \(x1\(30\) = ([0-9.eE+-]+)", out)
    return float(m.group(1)), float(m.group(2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    if shutil.which("cc") is None:
        raise SystemExit("no C compiler (cc): the C baseline cannot be built")
    with tempfile.TemporaryDirectory() as d:
        exe = str(Path(d) / "lugre")
        subprocess.run(["cc", "-O2", "-o", exe, str(HERE / "c" / "lugre_rk4.c"), "-lm"], check=True)
        for mode in ("sampled", "continuous"):
            adaptcomp_run(mode)  # compile (or load) the kernel, once
            best_a = best_c = float("inf")
            for _ in range(args.rounds):
                ta, xa = adaptcomp_run(mode)
                tc, xc = c_run(exe, mode)
                best_a, best_c = min(best_a, ta), min(best_c, tc)
            agree = abs(xa - xc)
            print(f"{mode:10s}: adaptcomp {best_a:.2f} s, C {best_c:.2f} s, adaptcomp/C = {best_a / best_c:.2f}; "
                  f"|x1(30) - C| = {agree:.1e}")  # fmt: skip
            assert agree < 1e-9, "adaptcomp and the C loop disagree"


if __name__ == "__main__":
    main()
