"""The discrete controller's cost per sample: from Python, over a log, and as exported C.

    .venv/bin/python benchmarks/bench_controller.py [--rounds 5]

Measured side by side in one run (the machine drifts by 20-30 %): the case study's sg controller
(Ts = 1 ms) as ``Controller.step`` called from Python once per sample, ``Controller.run`` over a
10 s log (per sample), the exported C's ``fc_step`` per call (``cc -O2``, 10^6 calls in a C loop), in
double, with ``--float`` and in fixed point (``--fixed int32``: its reference an input, computed by the driver
from the same cos and sin and converted with the measurement, as the double one computes its own),
and the plain C loop of the case study (``../shared/bench/case_study_rk4.c``: one RK4 step with the
law inside, four evaluations of the closed loop) per step.  Best and median of the rounds.
Needs ``cc``.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import adaptcomp as ac
from adaptcomp.deploy.export import export_scenario
from adaptcomp.files.scenario import load, packaged

SHARED = Path(__file__).resolve().parents[2] / "shared" / "bench" / "case_study_rk4.c"

DRIVER = r"""
#include <stdio.h>
#include <math.h>
#include <time.h>
#include "fc_controller.h"
int main(void)
{
    fc_params p; fc_state s; fc_real y[2], u = 0.0, acc = 0.0;
    const long calls = 1000000;
    long k;
    struct timespec a, b;
    fc_default_params(&p);
    y[0] = 0.5; y[1] = 0.0;
    fc_reset(&s, &p, 0.0, y, NULL);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < calls; ++k) {
        const double t = (k % 10001) * 1e-3;
        y[0] = cos(t) + 0.01 * sin(7.0 * t); y[1] = -sin(t);
        if (k % 10001 == 0) fc_reset(&s, &p, t, y, NULL);
        fc_step(&s, &p, t, y, NULL, &u);
        acc += u;
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("C fc_step: %.4f us per call (checksum %.6f)\n",
           ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec)) / calls * 1e6, acc);
    return 0;
}
"""

FIXED_DRIVER = r"""
#include <stdio.h>
#include <math.h>
#include <time.h>
#include "fc_controller.h"
int main(void)
{
    fc_params p; fc_state s; int32_t y[2], ref[3], u = 0;
    double acc = 0.0;
    const long calls = 1000000;
    long k;
    struct timespec a, b;
    fc_default_params(&p);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < calls; ++k) {
        const double t = (k % 10001) * 1e-3, c = cos(t), sn = sin(t);
        y[0] = FC_FIX(c + 0.01 * sin(7.0 * t), FC_FRAC_Y0); y[1] = FC_FIX(-sn, FC_FRAC_Y1);
        ref[0] = FC_FIX(c, FC_FRAC_REF0); ref[1] = FC_FIX(-sn, FC_FRAC_REF1); ref[2] = FC_FIX(-c, FC_FRAC_REF2);
        if (k % 10001 == 0) fc_reset(&s, &p, y, ref);
        fc_step(&s, &p, y, ref, &u);
        acc += FC_REAL(u, FC_FRAC_U);
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("C fc_step: %.4f us per call (checksum %.6f)\n",
           ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec)) / calls * 1e6, acc);
    return 0;
}
"""


def stats(xs):
    return min(xs), float(np.median(xs))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    sc = load(packaged("yoo-yang-2005"))
    spec = next(s for s in sc.laws if s.label == "proposed")
    res = ac.simulate(sc.plant, sc.control, spec.law, sc.reference, x0=sc.x0, t_end=10.0,
                      controller=ac.Sampled(ts=1e-3))  # fmt: skip
    T, Y = res.time, res.x
    ctl = ac.Controller.from_scenario(sc, "proposed", ts=1e-3)
    cc = shutil.which("cc")
    tmp = Path(tempfile.mkdtemp())
    if cc:
        from adaptcomp.deploy.fixed import export_fixed

        for precision in ("double", "float", "fixed"):
            d = tmp / precision
            if precision == "fixed":
                export_fixed(sc, "proposed", ts=1e-3).write(d)
            else:
                export_scenario(sc, "proposed", ts=1e-3, precision=precision).write(d)
            (d / "driver.c").write_text(FIXED_DRIVER if precision == "fixed" else DRIVER)
            subprocess.run([cc, "-O2", "-std=c99", "-D_POSIX_C_SOURCE=199309L", "-o", str(d / "drv"),
                            str(d / "driver.c"), str(d / "fc_controller.c"), "-lm"], check=True)  # fmt: skip
        subprocess.run([cc, "-O2", "-o", str(tmp / "rk4"), str(SHARED), "-lm"], check=True)
    step_us, run_us, c_us, cf_us, cx_us, loop_us = [], [], [], [], [], []
    for r in range(args.rounds):
        ctl.reset(Y[0], 0.0)
        tic = time.perf_counter()
        for t, y in zip(T, Y):
            ctl.step(t, y)
        step_us.append((time.perf_counter() - tic) / T.size * 1e6)
        ctl.reset(Y[0], 0.0)
        tic = time.perf_counter()
        for _ in range(10):
            ctl.reset(Y[0], 0.0)
            ctl.run(T, Y)
        run_us.append((time.perf_counter() - tic) / (10 * T.size) * 1e6)
        if cc:
            for precision, into in (("double", c_us), ("float", cf_us), ("fixed", cx_us)):
                out = subprocess.run([str(tmp / precision / "drv")], capture_output=True, text=True, check=True).stdout
                into.append(float(re.search(r"([0-9.]+) us per call", out).group(1)))
            out = subprocess.run([str(tmp / "rk4"), "300"], capture_output=True, text=True, check=True).stdout
            loop_us.append(float(re.search(r"([0-9.]+) ms per", out).group(1)) * 1e3 / 10_000)
        print(
            f"round {r + 1}: step {step_us[-1]:.3f} us, run {run_us[-1]:.4f} us/sample"
            + (
                f", C fc_step {c_us[-1]:.4f} us (float {cf_us[-1]:.4f}, fixed {cx_us[-1]:.4f}), C case-study loop "
                f"{loop_us[-1]:.4f} us/step"
                if cc
                else ""
            )
        )
    print("\nper sample (best / median of", args.rounds, "rounds):")
    print(f"  Controller.step from Python  {stats(step_us)[0]:8.3f} / {stats(step_us)[1]:8.3f} us")
    print(f"  Controller.run over a log    {stats(run_us)[0]:8.4f} / {stats(run_us)[1]:8.4f} us")
    if cc:
        print(f"  exported C fc_step           {stats(c_us)[0]:8.4f} / {stats(c_us)[1]:8.4f} us")
        print(f"  the same, --float            {stats(cf_us)[0]:8.4f} / {stats(cf_us)[1]:8.4f} us")
        print(f"  the same, --fixed int32      {stats(cx_us)[0]:8.4f} / {stats(cx_us)[1]:8.4f} us")
        print(
            f"  C loop of the case study     {stats(loop_us)[0]:8.4f} / {stats(loop_us)[1]:8.4f} us per RK4 step "
            "(plant + law, 4 evaluations)"
        )
    else:
        print("  (no cc: the C figures are not measured)")


if __name__ == "__main__":
    main()
