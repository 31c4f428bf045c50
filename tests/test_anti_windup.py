"""Anti-windup (conditional integration) of the gradient and sg laws (docs/math.md, "Anti-windup").

Under |u| <= 1.2, tracking cos t needs 1.25: the unmodified laws wind up (theta_hat1 to about 146 in
300 s, docs/robust.md); with anti_windup = true the integral part stops in the direction that drives u
further into the limit, and theta_hat stays bounded.  Without saturation the law is the unmodified one
bit for bit, and it is one program: numba, C, the Controller and the exported C agree.
"""

import ctypes
import shutil

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import compile_export
from adaptcomp.deploy.export import export_c
from adaptcomp.errors import InputError
from adaptcomp.kernel import cbackend

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine: the C is not built")
PLANT = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
K = ac.LinearizingControl(gains=[10.0, 5.0])
COS = ac.Reference("cos(t)")
LAWS = {"gradient": lambda **m: ac.laws.Gradient(gamma=120.0, **m),
        "sg": lambda **m: ac.laws.SpeedGradient(gamma=120.0, gamma_p=1.0, **m)}  # fmt: skip
SAMPLED = {"controller": ac.Sampled(ts=1e-3), "sensors": ac.Sensors(noise=[0.0, 0.0])}


def _run(law, u_max, t_end, **kw):
    return ac.simulate(PLANT, K, law, COS, x0=[0.5, 0.0], t_end=t_end, actuator=ac.Actuator(u_max=u_max), **kw)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_without_saturation_anti_windup_is_the_unmodified_law_bit_for_bit(law, mode):
    kw = SAMPLED if mode == "sampled" else {}
    a = _run(LAWS[law](), 50.0, 4.0, **kw)  # |u| stays below 50: w = 0 at every step
    b = _run(LAWS[law](anti_windup=True), 50.0, 4.0, **kw)
    assert np.abs(a.u).max() < 50.0
    assert np.array_equal(a.x, b.x) and np.array_equal(a.theta_hat, b.theta_hat) and np.array_equal(a.u, b.u)
    c = _run(LAWS[law](anti_windup=False), 50.0, 4.0, **kw)  # false is no modification
    assert np.array_equal(a.theta_hat, c.theta_hat)


@pytest.fixture(scope="module")
def windup():
    """The robust study's infeasible saturation: |u| <= 1.2 tracking cos t, 300 s, sampled at 1 kHz."""
    opts = {"after": 100.0, "window_start": 100.0, "window_end": 300.0, "tail_start": 290.0}
    out = {}
    for name, make in LAWS.items():
        for aw in (False, True):
            res = _run(make(anti_windup=True) if aw else make(), 1.2, 300.0, **SAMPLED)
            out[name, aw] = res, res.metrics(**opts)
    return out


@pytest.mark.parametrize("law", LAWS)
def test_under_infeasible_saturation_anti_windup_keeps_theta_hat_bounded_and_tracks_better(windup, law):
    plain, m0 = windup[law, False]
    cured, m1 = windup[law, True]
    assert m0["theta_hat_final1"] > 100 and m0["theta_hat_slope1"] > 0.5  # it winds up (146 / 143)
    assert np.abs(cured.theta_hat).max() < 1.1  # bounded over all 300 s (1.02 at most): theta = [0.3, 0.1, 0.3]
    assert abs(m1["theta_hat_slope1"]) < 1e-3
    assert m1["theta_tilde_final_norm"] < 0.06  # 0.054: theta_hat(300) = [0.28, 0.088, 0.25]
    # the price in tracking, here a gain: max|e1| after 100 s 0.0095 against 0.163
    assert m1["max_abs_e1_after"] < 0.1 * m0["max_abs_e1_after"]
    assert 0.2 < m1["saturated_fraction_window"] < 0.35 < 0.7 < m0["saturated_fraction_window"]


def test_the_integral_part_never_moves_u_further_into_the_limit(windup):
    """The rule itself, on the gradient law's record (theta_hat = z, so z_j moves u at phi_j z_j'): at every
    sample whose command is beyond the limit, w phi_j (z_{k+1} - z_k) <= 0 for every j; inside the limit z moves
    as the unmodified law, z_{k+1} - z_k = -Ts Gamma phi s."""
    res, _ = windup["gradient", True]
    dz = np.diff(res.theta_hat, axis=0)
    w = res.extra["u_cmd"][:-1] - np.clip(res.extra["u_cmd"][:-1], -1.2, 1.2)
    phi = res.phi[:-1]
    assert np.all(w[:, None] * phi * dz <= 0.0)
    beyond = w != 0
    assert beyond.mean() > 0.2 and np.any(dz[beyond] == 0.0) and np.any(dz[beyond] != 0.0)  # some stop, some go
    inside = ~beyond
    free = -1e-3 * 120.0 * phi[inside] * res.s[:-1][inside, None]
    assert np.allclose(dz[inside], free, rtol=1e-9, atol=1e-15)


def test_beyond_the_limit_a_rate_that_moves_u_back_is_the_unmodified_law_s(windup):
    """Only z_j' that drive u further into the limit stop: beyond it, where w phi_j z_j' < 0 (z_j moves u back
    towards the limit), z moves as the unmodified law, z_{k+1} - z_k = -Ts Gamma phi s, for either sign of w."""
    res, _ = windup["gradient", True]
    dz = np.diff(res.theta_hat, axis=0)
    w = res.extra["u_cmd"][:-1] - np.clip(res.extra["u_cmd"][:-1], -1.2, 1.2)
    free = -1e-3 * 120.0 * res.phi[:-1] * res.s[:-1, None]
    for side in (w > 0, w < 0):
        back = side[:, None] & (w[:, None] * res.phi[:-1] * free < 0)
        assert back.sum() > 100
        assert np.allclose(dz[back], free[back], rtol=1e-9, atol=1e-15)


def test_a_bad_anti_windup_is_shown_as_given():
    with pytest.raises(InputError) as err:
        LAWS["gradient"](anti_windup="yes")
    assert str(err.value) == "anti_windup must be true or false, got 'yes'"


def test_anti_windup_is_refused_without_a_limit_by_a_law_without_an_integral_part_and_when_not_a_flag():
    with pytest.raises(InputError, match="anti_windup needs an actuator limit") as err:
        ac.simulate(PLANT, K, LAWS["sg"](anti_windup=True), COS, x0=[0.5, 0.0], t_end=1.0)
    assert err.value.field == "anti_windup"
    with pytest.raises(InputError, match="Huang has no setting 'anti_windup'.*a setting of the laws gradient, sg"):
        ac.laws.Huang(q="1", anti_windup=True)
    for bad in ("yes", 1, None.__class__):
        with pytest.raises(InputError, match="anti_windup must be true or false") as err:
            LAWS["gradient"](anti_windup=bad)
        assert err.value.field == "anti_windup"


def test_anti_windup_is_part_of_the_structure_and_of_a_scenario_file():
    assert LAWS["sg"]().structure() != LAWS["sg"](anti_windup=True).structure()
    from adaptcomp.files.scenario import loads, packaged

    text = packaged("yoo-yang-2005").read_text()
    text = text.replace("[metrics]\n", "[actuator]\nu_max = 1.2\n\n[metrics]\n")
    sc = loads(text)
    spec = next(s for s in sc.laws if s.law.name == "sg")
    law = type(spec.law)(**{**spec.law.get_params(), "anti_windup": True})
    assert law.get_params()["anti_windup"] is True and repr(law.robust) == "Robust(anti_windup)"


@pytest.mark.skipif(cbackend.compiler() is None, reason="no C compiler: the C backend is not built")
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_the_c_backend_equals_numba_bit_for_bit_with_anti_windup(monkeypatch, mode):
    kw = SAMPLED if mode == "sampled" else {}
    out = {}
    for backend in ("numba", "c"):
        monkeypatch.setenv("ADAPTCOMP_BACKEND", backend)
        out[backend] = _run(LAWS["sg"](anti_windup=True, sigma=0.0), 1.2, 20.0, **kw)
    a, b = out["numba"], out["c"]
    assert a.info["backend"] != b.info["backend"]
    assert np.array_equal(a.x, b.x) and np.array_equal(a.theta_hat, b.theta_hat) and np.array_equal(a.u, b.u)


def _measured(res, n=2):
    return np.column_stack([res.extra[f"y{i + 1}"] for i in range(n)])


@pytest.mark.parametrize("law", LAWS)
def test_the_controller_replays_a_saturated_run_with_anti_windup_bit_for_bit(law):
    act = ac.Actuator(u_max=1.2, rate_max=200.0)
    res = ac.simulate(PLANT, K, LAWS[law](anti_windup=True), COS, x0=[0.5, 0.0], t_end=20.0, actuator=act,
                      controller=ac.Sampled(ts=1e-3, delay=True))  # fmt: skip
    ctl = ac.Controller(K, LAWS[law](anti_windup=True), COS, model=PLANT, ts=1e-3, delay=True, actuator=act)
    U, TH = ctl.run(res.time, _measured(res))
    assert np.array_equal(U, res.u) and np.array_equal(TH, res.theta_hat)


@needs_cc
@pytest.mark.parametrize("law", LAWS)
def test_the_exported_c_with_anti_windup_compiles_strictly_and_equals_the_run(tmp_path, law):
    act = ac.Actuator(u_max=1.2)
    res = _run(LAWS[law](anti_windup=True), 1.2, 20.0, **SAMPLED)
    ex = export_c(K, LAWS[law](anti_windup=True), COS, model=PLANT, ts=1e-3, actuator=act)
    c, p, State, real = compile_export(tmp_path, ex)
    s, u, y = State(), real(), (real * 2)()
    Y = _measured(res)
    U, TH = np.empty(res.time.size), np.empty((res.time.size, 3))
    for i, t in enumerate(res.time):
        y[:] = Y[i].tolist()
        if i == 0:
            assert c.fc_reset(ctypes.byref(s), ctypes.byref(p), t, y, None) == 0
        assert c.fc_step(ctypes.byref(s), ctypes.byref(p), t, y, None, ctypes.byref(u)) == 0
        U[i], TH[i] = u.value, list(s.theta_hat)
    assert np.abs(res.u).max() == 1.2  # it saturated
    assert np.abs(U - res.u).max() <= 1e-12 and np.abs(TH - res.theta_hat).max() <= 1e-12 * np.abs(TH).max()


def test_with_a_full_gamma_no_component_of_the_integral_moves_u_further_into_the_limit():
    """sg's g_j = d(theta_hat^T phi)/dz_j = -(Gamma^T phi)_j for a full Gamma: at every sample beyond the limit
    delta g_j (z_{k+1} - z_k)_j <= 0 (from the mutation run: phi_i / theta_hat_i in place of their product lived,
    every other test having a diagonal Gamma)."""
    G = np.array([[120.0, 40.0, 0.0], [40.0, 120.0, 20.0], [0.0, 20.0, 90.0]])
    res = _run(ac.laws.SpeedGradient(gamma=G, gamma_p=1.0, anti_windup=True), 1.2, 60.0, **SAMPLED)
    dz = np.diff(res.z, axis=0)
    u_cmd = res.extra["u_cmd"][:-1]
    delta = u_cmd - np.clip(u_cmd, -1.2, 1.2)
    g = -(res.phi[:-1] @ G)  # row k: -(Gamma^T phi_k)
    assert np.all(delta[:, None] * g * dz <= 1e-18)
    beyond = delta != 0
    assert beyond.mean() > 0.2 and np.any(dz[beyond] == 0.0)
    assert np.abs(res.theta_hat).max() < 2.0  # bounded, where the unmodified law reaches 5.4 in 60 s
