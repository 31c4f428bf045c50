"""The fixed-point controller's errors against double (issue 27, item 8): the error table of the note.

    .venv/bin/python benchmarks/bench_fixed.py

For the case study (sg and Huang, Ts = 1 ms, no sensors) and the LuGre servo on a 4096-count encoder at 1 kHz
(|u| <= 2; its velocity from the difference, and from the filtered difference), in ``int32`` (each signal's
fraction length from its range) and ``q15.16`` (every signal Q15.16):

- replay: the fixed-point C on the double run's measurements, against the run's u and theta_hat;
- closed loop: each example_main.c (the scenario's plant around the double and the fixed-point controller),
  u after the first second and theta_hat throughout.

|du| is relative to u_max (the actuator's, or the largest |u| of the double loop).  Needs ``cc``.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from adaptcomp.deploy.export import export_scenario
from adaptcomp.deploy.fixed import export_fixed, replay
from adaptcomp.errors import InputError
from adaptcomp.files.scenario import find, load, loads

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _servo import servo  # noqa: E402


def _example(ex, folder: Path, cc: str):
    ex.write(folder)
    subprocess.run([cc, "-std=c99", "-O2", "-o", str(folder / "ex"), str(folder / "example_main.c"),
                    str(folder / "fc_controller.c"), "-lm"], check=True)  # fmt: skip
    out = subprocess.run([str(folder / "ex")], capture_output=True, text=True, check=True).stdout.splitlines()
    return np.array([[float(v) for v in line.split()] for line in out if not line.startswith("#")])


def main() -> None:
    cc = shutil.which("cc")
    if cc is None:
        print("no cc: the fixed-point C is not built")
        return
    warnings.simplefilter("ignore")
    cases = [("case study", load(find("yoo-yang-2005")))]
    cases += [(f"LuGre encoder servo, {v.split(chr(10))[0].split('=')[1].strip()}", loads(servo(v)))
              for v in ('velocity = "difference"', 'velocity = "filtered"\ntau = 5e-4')]  # fmt: skip
    tmp = Path(tempfile.mkdtemp())
    print(
        f"{'scenario':42s} {'law':9s} {'format':7s} | replay: max|du|/u_max  after 1 s   max|dth|  sat | "
        "closed loop: max|du|/u_max after 1 s  max|dth|"
    )
    for name, sc in cases:
        for label in ("proposed", "Huang"):
            double = export_scenario(sc, label, ts=1e-3, reference="input", every=1)
            A = _example(double, tmp / f"d-{len(list(tmp.iterdir()))}", cc)
            u_max = sc.realism.actuator.u_max if sc.realism.actuator else float(np.abs(A[:, 1]).max())
            for fmt in ("int32", "q15.16"):
                try:
                    fx = export_fixed(sc, label, ts=1e-3, fixed=fmt, every=1)
                except InputError as exc:
                    print(f"{name:42s} {label:9s} {fmt:7s} | refused: {exc}")
                    continue
                d = tmp / f"f-{len(list(tmp.iterdir()))}"
                fx.write(d)
                subprocess.run([cc, "-std=c99", "-O2", "-shared", "-fPIC", "-o", str(d / "lib.so"),
                                str(d / "fc_controller.c")], check=True)  # fmt: skip
                U, TH, sat = replay(fx, ctypes.CDLL(str(d / "lib.so")))
                late = fx.run["time"] >= 1.0
                du = np.abs(U - fx.run["u"]) / u_max
                dth = np.abs(TH - fx.run["theta_hat"]).max()
                B = _example(fx, tmp / f"e-{len(list(tmp.iterdir()))}", cc)
                cl = np.abs(B[:, 1] - A[:, 1])[A[:, 0] >= 1.0].max() / u_max
                cth = np.abs(B[:, 2:] - A[:, 2:]).max()
                row = f"{name:42s} {label:9s} {fmt:7s} | {du.max():20.3g} {du[late].max():10.3g} {dth:10.3g} {sat:4d}"
                print(f"{row} | {cl:27.3g} {cth:9.3g}")


if __name__ == "__main__":
    main()
