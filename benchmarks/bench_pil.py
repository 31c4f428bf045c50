"""Processor in the loop (issue 28): the exported controller on an emulated Cortex-M3 and Cortex-M4F.

    .venv/bin/python benchmarks/bench_pil.py        (also `make pil`)

For the case study and the LuGre servo on a 4096-count encoder (|u| <= 2, a rate limit, the filtered velocity),
the sg law at Ts = 1 ms: double on the M3 (in software), --float on the M4F (hard float) and --fixed int32 on
the M3.  Each row: the error against the run and against the same C built for this machine, flash and RAM (from
arm-none-eabi-size, and the state and params structs), the stack of step (-fcallgraph-info=su), the instructions
per step (QEMU -icount shift=0, SysTick calibrated on a loop of known length) and the time per step at 168 MHz if
every instruction took one cycle.  Needs the GNU Arm toolchain and QEMU (Debian: gcc-arm-none-eabi
libnewlib-arm-none-eabi qemu-system-arm).
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

from adaptcomp.deploy.pil import run_pil, tools_missing
from adaptcomp.files.scenario import find, load, loads

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _servo import servo  # noqa: E402


def main() -> None:
    why = tools_missing()
    if why:
        print(why)
        return
    warnings.simplefilter("ignore")
    print(
        f"{'scenario':14s} {'target':6s} {'kind':12s} {'|du| run':>9s} {'|du| host':>9s} {'flash B':>8s} {'RAM B':>6s} "
        f"{'stack B':>7s} {'instr/step':>10s} {'max':>6s} {'us @168MHz':>10s} {'wall s':>6s}"
    )
    for name, sc in (
        ("case study", load(find("yoo-yang-2005"))),
        ("LuGre servo", loads(servo('velocity = "filtered"\ntau = 5e-4', "rate_max = 400.0"))),
    ):
        for target, fixed in (("m3", None), ("m4f", None), ("m3", "int32")):
            tic = time.perf_counter()
            r = run_pil(sc, "proposed", ts=1e-3, target=target, fixed=fixed)
            wall = time.perf_counter() - tic
            host = "-" if r.du_host is None else f"{r.du_host:.2g}"
            print(
                f"{name:14s} {target:6s} {r.kind:12s} {r.du:9.2g} {host:>9s} {r.flash:8d} {r.ram:6d} {r.stack:7d} "
                f"{r.instructions:10.0f} {r.instructions_max:6.0f} {r.us_per_step:10.2f} {wall:6.1f}"
            )


if __name__ == "__main__":
    main()
