"""Retuning the exported controller at run time (issue 27, item 6): fc_set_gains solves P for the new gains
in C, and refuses gains that do not make A Hurwitz with an error code, the parameters unchanged."""

import ctypes
import shutil

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import compile_export, drive_export
from adaptcomp.deploy.export import export_c

CC = shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine: the exported C is not built")
CASE, THETA = ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]
COS = ac.Reference("cos(t)")


def _lib(tmp_path, control, plant, precision="double"):
    ex = export_c(control, ac.laws.SpeedGradient(gamma=120.0), COS, model=plant, ts=1e-3, precision=precision)
    return compile_export(tmp_path, ex)


GAINS = [(2, [6.0, 5.0]), (2, [100.0, 2.0]), (3, [6.0, 11.0, 6.0]), (3, [60.0, 47.0, 12.0])]


@pytest.mark.parametrize("n, gains", GAINS)
def test_set_gains_solves_p_as_the_design_does(tmp_path, n, gains):
    basis = ["sign(x2)", "x1", "x2"] if n == 2 else ["sign(x3)", "x1", "x3"]
    plant = ac.Plant(n, basis, THETA)
    base = ac.LinearizingControl(gains=[10.0, 5.0] if n == 2 else [8.0, 14.0, 7.0], Q=np.diag(np.arange(1.0, n + 1)))
    c, p, _, real = _lib(tmp_path, base, plant)
    assert c.fc_set_gains(ctypes.byref(p), (real * n)(*gains)) == 0
    want = ac.LinearizingControl(gains=gains, Q=np.diag(np.arange(1.0, n + 1))).P(n)
    assert list(p.k) == gains
    assert np.allclose(np.array(list(p.P)).reshape(n, n), want, rtol=1e-12, atol=1e-14)


def test_a_retuned_controller_is_the_controller_designed_with_those_gains(tmp_path):
    plant = ac.Plant(2, CASE, THETA)
    res = ac.simulate(plant, ac.LinearizingControl(gains=[6.0, 5.0]), ac.laws.SpeedGradient(gamma=120.0), COS,
                      x0=[0.5, 0.0], t_end=2.0, controller=ac.Sampled(ts=1e-3))  # fmt: skip
    Y = np.column_stack([res.extra["y1"], res.extra["y2"]])
    c, p, State, real = _lib(tmp_path, ac.LinearizingControl(gains=[10.0, 5.0]), plant)
    assert c.fc_set_gains(ctypes.byref(p), (real * 2)(6.0, 5.0)) == 0
    s = State()
    assert c.fc_reset(ctypes.byref(s), ctypes.byref(p), 0.0, (real * 2)(*Y[0]), None) == 0
    U = drive_export(c, p, s, res.time, Y, real)
    assert np.abs(U - res.u).max() <= 1e-10 * np.abs(res.u).max()


@pytest.mark.parametrize("precision", ["double", "float"])
def test_gains_that_do_not_make_a_hurwitz_are_refused_and_change_nothing(tmp_path, precision):
    c, p, _, real = _lib(tmp_path, ac.LinearizingControl(gains=[10.0, 5.0]), ac.Plant(2, CASE, THETA), precision)
    before = bytes(p)
    for gains in ([-1.0, 5.0], [6.0, -5.0], [6.0, 0.0], [0.0, 5.0], [float("nan"), 5.0], [float("inf"), 1.0]):
        assert c.fc_set_gains(ctypes.byref(p), (real * 2)(*gains)) == 7, gains  # FC_ERR_GAINS
        assert bytes(p) == before, gains
    assert c.fc_set_gains(ctypes.byref(p), (real * 2)(6.0, 5.0)) == 0 and bytes(p) != before


def test_derived_constants_are_precomputed_and_follow_their_parameters(tmp_path):
    """The filter's a = exp(-Ts/tau) and the rate limit's rate_max Ts are computed once into the state (not at every
    sample), and again at the next step after p.sens_tau or p.act_rate_max changed."""
    import math

    act, sens = ac.Actuator(u_max=3.0, rate_max=100.0), ac.Sensors(velocity="filtered", tau=5e-3)
    ex = export_c(ac.LinearizingControl(gains=[10.0, 5.0]), ac.laws.SpeedGradient(gamma=120.0), COS,
                  model=ac.Plant(2, CASE, THETA), ts=1e-3, actuator=act, sensors=sens)  # fmt: skip
    c = ex.files["fc_controller.c"]
    measure = c[c.index("static void fc_measure") : c.index("static void fc_start")]
    assert "exp(" not in measure and "const fc_real a = s->d_a;" in measure
    assert [name for name, _ in ex.derived] == ["a", "lim"]
    so, p, State, real = compile_export(tmp_path, ex)
    s, u, y = State(), real(), (real * 2)(0.5, 0.0)
    assert so.fc_reset(ctypes.byref(s), ctypes.byref(p), 0.0, y, None) == 0
    assert s.d_a == math.exp(-1e-3 / 5e-3) and s.d_lim == 100.0 * 1e-3
    p.sens_tau[0], p.act_rate_max[0] = 2e-2, 50.0  # retuned by hand between two samples
    assert so.fc_step(ctypes.byref(s), ctypes.byref(p), 0.0, y, None, ctypes.byref(u)) == 0
    assert s.d_a == math.exp(-1e-3 / 2e-2) and s.d_lim == 50.0 * 1e-3 and list(s.d_a_of) == [2e-2, 1e-3]
    assert abs(u.value) <= 50.0 * 1e-3 * (1 + 1e-12)  # the first step from u = 0 is within the new rate limit
