"""The effect of common-subexpression elimination (ADAPTCOMP_CSE=1) on the generated kernels.

For the case study with the sg and the Huang laws (10 s at 1 ms, RK4, every step recorded), in
one process each way and interleaved: the kernel's time (best and median of --repeats), the
compile time of a new structure, the length of the generated rhs, and the largest difference
of the recorded states from the kernel without CSE.

    .venv/bin/python benchmarks/bench_cse.py [--repeats 50]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap

CHILD = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    import adaptcomp as ac
    from adaptcomp.kernel.engine import integrate, kernel_for, source_of
    from adaptcomp.kernel.loop import assemble_with_values

    repeats = int(sys.argv[1])
    plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
    out = {}
    for name, law in (("sg", ac.laws.SpeedGradient(gamma=120)), ("huang", ac.laws.Huang())):
        loop, values = assemble_with_values(plant, ac.LinearizingControl(gains=[10, 5]), law, ac.Reference("cos(t)"))
        t0 = time.perf_counter()
        k = kernel_for(loop)
        p = loop.pack(values)
        x0 = np.array([0.5, 0.0])
        run = lambda: integrate(k, loop, x0, p, t0=0.0, dt=1e-3, nsteps=10000, record_every=1, bound=1e6)
        first = run()
        compile_s = time.perf_counter() - t0
        ts = []
        for _ in range(repeats):
            t = time.perf_counter()
            run()
            ts.append(time.perf_counter() - t)
        ts.sort()
        src = source_of(loop)
        rhs = src[src.index("def rhs("):src.index("def rhs_out(")]
        out[name] = {"best": ts[0], "median": ts[len(ts) // 2], "compile": compile_s, "rhs_lines": rhs.count("\\n"),
                     "Y": first.Y.tolist()}
    print(json.dumps(out))
""")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=50)
    args = ap.parse_args()
    import numpy as np

    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rnd in range(2):
            for cse in ("0", "1"):
                env = {**os.environ, "ADAPTCOMP_CSE": cse, "ADAPTCOMP_CACHE_DIR": os.path.join(tmp, f"{cse}-{rnd}")}
                proc = subprocess.run([sys.executable, "-c", CHILD, str(args.repeats)], env=env, capture_output=True,
                                      text=True, check=True)  # fmt: skip
                res[(cse, rnd)] = json.loads(proc.stdout.strip().splitlines()[-1])
    print(f"common-subexpression elimination, case study 10 s at 1 ms, RK4 (best / median of {args.repeats}, 2 rounds)")
    for law in ("sg", "huang"):
        for cse in ("0", "1"):
            runs = [res[(cse, r)][law] for r in range(2)]
            best = min(r["best"] for r in runs) * 1e3
            med = float(np.median([r["median"] for r in runs])) * 1e3
            comp = [r["compile"] for r in runs]
            diff = np.max(np.abs(np.array(runs[0]["Y"]) - np.array(res[("0", 0)][law]["Y"])))
            print(
                f"  {law:6s} cse={'on ' if cse == '1' else 'off'}  kernel {best:.3f} / {med:.3f} ms   compile "
                f"{min(comp):.2f}-{max(comp):.2f} s   rhs {runs[0]['rhs_lines']} lines   max |dY| vs off {diff:.1e}"
            )


if __name__ == "__main__":
    main()
