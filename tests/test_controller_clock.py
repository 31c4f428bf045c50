"""The exported controller's clock (issue 27, item 5): t_k = t_0 + (wraps 2^32 + k) Ts in double, with an
unsigned 32-bit sample counter whose wrap is defined, and the reference evaluated at t_k in double even in
--float.  Before, the generated reference read the float t it was given (its resolution reaches 1 ms after
2.3 hours) and the counter was a long, which wraps undefined after 24.8 days at 1 kHz on a 32-bit target."""

import ctypes
import shutil

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import compile_export
from adaptcomp.deploy.export import export_c

CC = shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine: the exported C is not built")
PLANT = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
GAINS = ac.LinearizingControl(gains=[10.0, 5.0])
COS = ac.Reference("cos(t)")
TS = 1e-3
WRAP = 2**32


class _C:
    """The exported sg controller compiled strictly (-Wconversion too) and driven through ctypes."""

    def __init__(self, tmp_path, precision):
        self.ex = export_c(GAINS, ac.laws.SpeedGradient(gamma=120.0), COS, model=PLANT, ts=TS, precision=precision)
        self.lib, self.p, State, self.real = compile_export(tmp_path / precision, self.ex)
        self.s, self.u, self.y = State(), self.real(), (self.real * 2)()

    def reset(self, t0, y0):
        self.y[:] = list(y0)
        assert self.lib.fc_reset(ctypes.byref(self.s), ctypes.byref(self.p), t0, self.y, None) == 0

    def step(self, y, t=0.0):
        self.y[:] = list(y)
        assert self.lib.fc_step(ctypes.byref(self.s), ctypes.byref(self.p), t, self.y, None, ctypes.byref(self.u)) == 0
        return self.u.value

    def time(self):
        return self.lib.fc_time(ctypes.byref(self.s))


def _measurements(T, seed=0):
    """Measurements near the reference cos t at the times T (what a tracking loop measures)."""
    rng = np.random.default_rng(seed)
    return np.column_stack([np.cos(T), -np.sin(T)]) + 1e-3 * rng.standard_normal((T.size, 2))


def test_the_counter_wraps_as_defined_and_the_clock_goes_on_across_the_wrap(tmp_path):
    """Reset at t0 = 0, the counter set 5 samples before 2^32: ten samples later k = 5 and wraps = 1, and every
    u equals the Python controller's at t = (2^32 - 5 + i) Ts to the bit."""
    c = _C(tmp_path, "double")
    py = ac.Controller(GAINS, ac.laws.SpeedGradient(gamma=120.0), COS, model=PLANT, ts=TS)
    Y = _measurements((WRAP - 5 + np.arange(10)) * TS)
    c.reset(0.0, Y[0])
    py.reset(Y[0], 0.0)
    c.s.k = WRAP - 5
    for i in range(10):
        K = WRAP - 5 + i
        assert c.time() == 0.0 + float(K) * TS  # the clock: exact integer samples times Ts, in double
        assert c.step(Y[i], t=-1.0) == py.step(float(K) * TS, Y[i])  # the t given is not read
        assert np.array_equal(np.array(c.s.theta_hat), py.theta_hat)
    assert (c.s.k, c.s.wraps) == (5, 1)
    assert c.time() == (WRAP + 5) * TS


def test_a_ten_minute_firmware_run_through_the_wrap_does_not_drift(tmp_path):
    """6e5 samples (10 minutes at 1 kHz) across the counter's wrap, at t ~ 4.3e6 s (50 days): the double C is the
    Python controller bit for bit at every sample, and the float C stays as close to it at the end as at the
    start (its t is the double clock: a float t there would have a resolution of 0.5 s)."""
    m, K0 = 600_000, WRAP - 300_000
    T = (K0 + np.arange(m)) * TS
    Y = _measurements(T, seed=1)
    py = ac.Controller(GAINS, ac.laws.SpeedGradient(gamma=120.0), COS, model=PLANT, ts=TS)
    py.reset(Y[0], 0.0)
    U_py, _ = py.run(T, Y)
    out = {}
    for precision in ("double", "float"):
        c = _C(tmp_path, precision)
        c.reset(0.0, Y[0])
        c.s.k = K0
        out[precision] = np.array([c.step(y) for y in Y.tolist()])
        assert (c.s.k, c.s.wraps) == (300_000, 1) and c.time() == (K0 + m) * TS
    assert np.array_equal(out["double"], U_py)
    err = np.abs(out["float"] - U_py)
    first, last = err[: m // 10].max(), err[-m // 10 :].max()
    print(f"float - double u: {first:.3g} over the first minute, {last:.3g} over the last")
    assert last < 1e-5 and last < 3 * first, (first, last)  # 1e-6 at both ends: the reference is in double
    assert np.spacing(np.float32(T[-1])) == 0.5  # what a float t would have been worth there (4.3e6 s)


def test_the_header_states_the_clock_and_how_long_it_runs():
    ex = export_c(GAINS, ac.laws.SpeedGradient(gamma=120.0), COS, model=PLANT, ts=TS)
    h = ex.files["fc_controller.h"]
    assert "#include <stdint.h>" in h and "uint32_t k;" in h and "uint32_t wraps;" in h and "double t0;" in h
    assert "wraps after 2^32 samples (49.71 days at Ts = 0.001 s)" in h
    assert "#define FC_TS 0.001" in h and "double fc_time(const fc_state *s);" in h
