"""What a call of ``simulate()`` costs beyond its kernel: a one-step case-study run, timed per call.

    .venv/bin/python benchmarks/bench_overhead.py

Three rows, best and median of 7 rounds of 2,000 calls each:

- the same parts again (a notebook re-running a cell): ``simulate`` reuses the checks, the assembly and
  the packed numbers of the last call, after a snapshot of the parts says nothing changed;
- the law's gain changed in place before every call: the full path (every check, the memo of
  assembled loops, packing), as a part that changed must take;
- the kernel's own call (``engine.integrate``, one step), the floor under both.
"""

from __future__ import annotations

import time

import numpy as np

import adaptcomp as ac
from adaptcomp.kernel.engine import integrate, kernel_for
from adaptcomp.kernel.loop import assemble_with_values


def per_call(f, n: int = 2000, rounds: int = 7) -> tuple[float, float]:
    out = []
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(n):
            f()
        out.append((time.perf_counter() - t) / n * 1e6)
    return min(out), float(np.median(out))


def main() -> None:
    plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
    control, law, ref = ac.LinearizingControl(gains=[10, 5]), ac.laws.SpeedGradient(gamma=120), ac.Reference("cos(t)")
    run = dict(x0=[0.5, 0.0], t_end=1e-3, dt=1e-3)
    ac.simulate(plant, control, law, ref, **run)
    gains = iter(np.tile([120.0, 121.0], 10**6))

    def changed():
        law.gamma = next(gains)
        ac.simulate(plant, control, law, ref, **run)

    loop, values = assemble_with_values(plant, control, law, ref)
    k, p, x0 = kernel_for(loop), loop.pack(values), np.array([0.5, 0.0])
    rows = {
        "simulate, the same parts again": lambda: ac.simulate(plant, control, law, ref, **run),
        "simulate, the law's gain changed in place": changed,
        "the kernel's call alone (integrate)": lambda: integrate(
            k, loop, x0, p, t0=0.0, dt=1e-3, nsteps=1, record_every=1, bound=1e6
        ),  # fmt: skip
    }
    print(f"one-step case-study run, {k.backend} backend: microseconds per call, best / median of 7 x 2,000")
    for name, f in rows.items():
        best, med = per_call(f)
        print(f"  {name:44s} {best:7.1f} / {med:7.1f} us")


if __name__ == "__main__":
    main()
