"""One run of the paper's case study (10 s, sg law) by five means, side by side in one run:

  * adaptcomp.simulate (compiled kernel, RK4 at 1 ms, every step recorded);
  * the hand-written C loop of bench_case_study.py (RK4 at 1 ms);
  * a plain-Python RK4 loop over NumPy arrays (RK4 at 1 ms);
  * scipy solve_ivp (RK45, rtol 1e-6, output at the same 1 ms grid);
  * python-control: nlsys + input_output_response with default settings.
The last two run in a subprocess with a time limit (--limit, 120 s); one that does not finish is
reported as "over N s".  The sign functions make the loop discontinuous, which is what slows the
adaptive solvers.

    .venv/bin/python benchmarks/bench_one_run.py [--limit 120]       (needs the extra adaptcomp[bench])
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import textwrap
import time

sys.path.insert(0, os.path.dirname(__file__))
from bench_case_study import build_c  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))

SCIPY = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    from scipy.integrate import solve_ivp
    sys.path.insert(0, sys.argv[1])
    from _case_python import f, Y0
    t = time.perf_counter()
    sol = solve_ivp(f, (0, 10), Y0, method="RK45", rtol=1e-6, t_eval=np.linspace(0, 10, 10001))
    print(json.dumps({"seconds": time.perf_counter() - t, "nfev": int(sol.nfev), "x1": float(sol.y[0, -1])}))
""")

CONTROL = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    import control as ct
    sys.path.insert(0, sys.argv[1])
    from _case_python import f, Y0
    sys_ = ct.nlsys(lambda t, x, u, params: f(t, x), None, inputs=0, outputs=5, states=5, name="case")
    T = np.linspace(0, 10, 10001)
    t = time.perf_counter()
    resp = ct.input_output_response(sys_, T, 0, X0=Y0)
    print(json.dumps({"seconds": time.perf_counter() - t, "x1": float(resp.states[0, -1])}))
""")


def timed(script: str, limit: float):
    try:
        proc = subprocess.run([sys.executable, "-c", script, HERE], capture_output=True, text=True, timeout=limit)
    except subprocess.TimeoutExpired:
        return None, f"over {limit:g} s"
    if proc.returncode != 0:
        return None, "failed: " + proc.stderr.strip().splitlines()[-1]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    return out, f"{out['seconds']:.3f} s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--limit", type=float, default=120.0)
    args = ap.parse_args()
    import adaptcomp as ac
    from _case_python import rk4

    exe = build_c()
    c = json.loads(subprocess.run([str(exe), "200"], capture_output=True, text=True, check=True).stdout)
    plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
    parts = (plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.SpeedGradient(gamma=120), ac.Reference("cos(t)"))
    run = lambda: ac.simulate(*parts, x0=[0.5, 0.0], t_end=10, dt=1e-3)
    res = run()
    best = min(_time(run) for _ in range(50))
    t = time.perf_counter()
    py = rk4()
    py_s = time.perf_counter() - t
    sci, sci_txt = timed(SCIPY, args.limit)
    ctl, ctl_txt = timed(CONTROL, args.limit)
    rows = [
        ("adaptcomp.simulate (RK4, 1 ms)", f"{best * 1e3:.3f} ms", best),
        ("C loop, cc -O2 (RK4, 1 ms)", f"{c['best'] * 1e3:.3f} ms", c["best"]),
        ("plain Python + NumPy (RK4, 1 ms)", f"{py_s:.3f} s", py_s),
        ("scipy solve_ivp (RK45, rtol 1e-6)", sci_txt, sci["seconds"] if sci else None),
        ("python-control input_output_response", ctl_txt, ctl["seconds"] if ctl else None),
    ]
    print("one case-study run, 10 s, sg law (best of 50 for adaptcomp, 200 for C; one run for the others)")
    for name, txt, sec in rows:
        ratio = f"{sec / best:10.3g} x adaptcomp" if sec else (" " * 10 + " -")
        print(f"  {name:40s} {txt:>14s}   {ratio}")
    print(
        f"  final x1: adaptcomp {res.x[-1, 0]:.9f}, plain Python {py[-1, 0]:.9f}"
        + (f", solve_ivp {sci['x1']:.9f}" if sci else "")
        + (f", python-control {ctl['x1']:.9f}" if ctl else "")
    )


def _time(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


if __name__ == "__main__":
    main()
