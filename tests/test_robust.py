"""The robust modifications (docs/math.md, "Robust modifications"): bit-identity at zero, the box, the
drift they cure (with the rates derived in docs/math.md) and their Lyapunov functions along runs."""

import math

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp.errors import InputError

K = ac.LinearizingControl(gains=[10.0, 5.0])
COS = ac.Reference("cos(t)")
PLANT = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
THETA = np.array([0.3, 0.1, 0.3])
LAWS = {"gradient": lambda **m: ac.laws.Gradient(gamma=120.0, **m),
        "sg": lambda **m: ac.laws.SpeedGradient(gamma=120.0, **m),
        "huang": lambda **m: ac.laws.Huang(q="1", **m)}  # fmt: skip
P22 = 0.11  # P of k = [10, 5], Q = I: [[1.35, 0.05], [0.05, 0.11]]


def _same(law, mods, **kw):
    a = ac.simulate(PLANT, K, LAWS[law](), COS, x0=[0.5, 0.0], t_end=4, **kw)
    for mod in mods:
        b = ac.simulate(PLANT, K, LAWS[law](**mod), COS, x0=[0.5, 0.0], t_end=4, **kw)
        assert np.array_equal(a.x, b.x) and np.array_equal(a.theta_hat, b.theta_hat) and np.array_equal(a.u, b.u), mod


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_every_modification_at_zero_is_the_unmodified_law_bit_for_bit(law, mode):
    """All three at 0 together, and a box that is never reached (each variant is a kernel of its own)."""
    kw = {"controller": ac.Sampled(ts=1e-3, substeps=2)} if mode == "sampled" else {}
    _same(law, [{"sigma": 0.0, "e_mod": 0.0, "dead_zone": 0.0}, {"projection": (-1e3, 1e3)}], **kw)


def test_each_modification_alone_at_zero_is_the_unmodified_law_bit_for_bit():
    _same("sg", [{"sigma": 0.0}, {"e_mod": 0.0}, {"dead_zone": 0.0}])
    _same("huang", [{"dead_zone": 0.0}])


def _adapted(res, law):
    """The state a projection keeps in its box: c for gradient and sg, theta_hat for Huang."""
    if law == "gradient":
        return res.z
    if law == "sg":
        return -120.0 * res.z  # c = theta_hat0 - Gamma int phi s_a, theta_hat0 = 0
    return res.theta_hat


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_the_projection_keeps_the_adapted_state_in_its_box(law, mode):
    kw = {"controller": ac.Sampled(ts=1e-3)} if mode == "sampled" else {}
    lo, hi = [0.0, 0.0, 0.05], [0.25, 0.2, 0.25]  # theta = [0.3, 0.1, 0.3] is outside: the box is active
    res = ac.simulate(PLANT, K, LAWS[law](projection=(lo, hi)), COS, x0=[0.5, 0.0], t_end=10, **kw)
    c = _adapted(res, law)
    assert np.all(c >= np.array(lo) - 1e-12) and np.all(c <= np.array(hi) + 1e-12)
    assert np.max(c[:, 0]) == pytest.approx(0.25, abs=1e-12)  # it sat on the bound
    free = ac.simulate(PLANT, K, LAWS[law](), COS, x0=[0.5, 0.0], t_end=10, **kw)
    assert np.max(_adapted(free, law)[:, 0]) > 0.3  # without the box it goes beyond


def _regulation(law, noise, t_end=300.0, seed=0):
    return ac.simulate(PLANT, K, law, ac.Reference("0"), x0=[0.0, 0.0], t_end=t_end,
                       controller=ac.Sampled(ts=1e-3), sensors=ac.Sensors(noise=[0.0, noise], seed=seed),
                       record_every=100)  # fmt: skip


def test_velocity_noise_makes_the_coulomb_estimate_drift_at_the_derived_rate():
    noise = 1e-2
    rate = -120.0 * P22 * noise * math.sqrt(2 / math.pi)  # docs/math.md: -Gamma P22 sigma2 sqrt(2/pi)
    for law in ("gradient", "sg"):
        res = _regulation(LAWS[law](), noise)
        t, th = res.time, res.theta_hat[:, 0]
        early = t <= 5.0
        slope = np.polyfit(t[early], th[early], 1)[0]
        assert slope == pytest.approx(rate, rel=0.35), (law, slope, rate)
        blocks = th[: 300 * 10].reshape(10, -1).mean(axis=1)  # 30 s blocks
        assert np.all(np.diff(blocks) < 0)  # monotone
        assert th[-1] < 100 * rate  # past 100 s of the initial rate: it accelerates (the chatter feeds it)


def test_sigma_and_e_modification_bound_the_drift_where_docs_math_says():
    noise = 1e-2
    for law in ("gradient", "sg"):
        sig = _regulation(LAWS[law](sigma=0.01), noise)
        bias = P22 * noise * math.sqrt(2 / math.pi) / 0.01  # c1* = -P22 sigma2 sqrt(2/pi) / sigma
        last = sig.time >= 200.0
        th = sig.theta_hat[:, 0]
        assert np.max(np.abs(th)) < 2 * bias
        assert abs(np.polyfit(sig.time[last], th[last], 1)[0]) < 1e-4
        emod = _regulation(LAWS[law](e_mod=10.0), noise)
        th = emod.theta_hat[:, 0]
        assert np.max(np.abs(th)) < 0.1 * 1.3 and th[-1] == pytest.approx(-1 / 10.0, abs=0.02)  # c1* = -1/nu
        assert abs(np.polyfit(emod.time[last], th[last], 1)[0]) < 1e-4
    # a dead zone of 2.7 times the spread of s (P22 sigma2) adapts on the 0.7 % of samples beyond it: the drift
    # slows by a factor of about a thousand; at 4.5 times it stops
    dz = _regulation(LAWS["sg"](dead_zone=3e-3), noise)
    assert np.max(np.abs(dz.theta_hat[:, 0])) < 0.1
    dz = _regulation(LAWS["sg"](dead_zone=5e-3), noise)
    assert np.max(np.abs(dz.theta_hat[:, 0])) < 1e-3


def _vdot(res, law, mod, value, sigma_q=np.eye(2)):
    """V' of docs/math.md along a recorded run, and the test of the residual set, for the gradient law."""
    e, th = res.e, res.theta_hat
    w = th - THETA
    s = res.s
    eQe = np.einsum("ni,ij,nj->n", e, sigma_q, e)
    phi = res.phi
    if mod == "sigma":
        lam = value
        sa = s
    elif mod == "e_mod":
        lam = value * np.abs(s)
        sa = s
    else:
        lam = 0.0
        sa = np.sign(s) * np.maximum(np.abs(s) - value, 0.0)
    wphi = np.einsum("ni,ni->n", w, phi)
    vdot = -eQe + 2 * wphi * (s - sa) - 2 * lam * np.einsum("ni,ni->n", w, th)
    if mod == "sigma":
        outside = eQe + value * np.sum(w * w, axis=1) > value * THETA @ THETA
    elif mod == "e_mod":
        outside = eQe + value * np.abs(s) * (np.sum(w * w, axis=1) - THETA @ THETA) > 0
    else:
        outside = eQe > 2 * np.abs(wphi) * np.minimum(np.abs(s), value)
    return vdot, outside


@pytest.mark.parametrize("mod, value", [("sigma", 0.05), ("e_mod", 20.0), ("dead_zone", 0.01)])
def test_each_modification_has_v_decreasing_outside_its_residual_set(mod, value):
    """Along a run of the gradient law (smooth basis, no kinks): the recorded V's slope is the V' of
    docs/math.md, and it is <= 0 wherever the state is outside the stated residual set."""
    plant = ac.Plant(2, ["tanh(5*x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    res = ac.simulate(plant, K, ac.laws.Gradient(gamma=5.0, **{mod: value}), COS, x0=[0.5, 0.0], t_end=20, dt=1e-3)
    vdot, outside = _vdot(res, "gradient", mod, value)
    num = np.gradient(res.V, res.time)
    inner = slice(2, -2)
    scale = np.max(np.abs(vdot))
    assert np.max(np.abs(num[inner] - vdot[inner])) < 2e-3 * scale  # the law is the one analysed
    assert np.all(vdot[outside] <= 1e-12 * scale)
    assert outside.mean() > 0.2  # the check is not vacuous


def test_projection_never_raises_v_when_theta_is_in_the_box():
    plant = ac.Plant(2, ["tanh(5*x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    box = ([0.2, 0.0, 0.2], [0.4, 0.2, 0.4])  # holds theta, and is active during the transient
    res = ac.simulate(plant, K, ac.laws.Gradient(gamma=50.0, projection=box), COS, x0=[0.5, 0.0], t_end=20)
    free = ac.simulate(plant, K, ac.laws.Gradient(gamma=50.0), COS, x0=[0.5, 0.0], t_end=20)
    assert np.any(np.abs(res.theta_hat - free.theta_hat) > 1e-3)  # the box acted
    assert res.metrics()["V_max_increase"] <= max(free.metrics()["V_max_increase"], 1e-9 * res.V[0])


def test_bad_modifications_are_refused():
    with pytest.raises(InputError, match="sigma must be >= 0"):
        ac.laws.SpeedGradient(sigma=-1.0)
    with pytest.raises(InputError, match="e_mod must be >= 0"):
        ac.laws.SpeedGradient(e_mod=-0.5)
    with pytest.raises(InputError, match="dead_zone must be >= 0"):
        ac.laws.SpeedGradient(dead_zone=-1e-3)
    for box in ((1.0, 0.0), ([0.0, -1.0, 0.0], [1.0, -1.0, 1.0])):  # lo > hi, and lo = hi for one parameter
        with pytest.raises(InputError, match="every lo must be < hi") as err:
            ac.laws.Gradient(projection=box)
        assert err.value.field == "projection"
    with pytest.raises(InputError, match=r"^projection must be a box \(lo, hi\), got 0.5$") as err:
        ac.laws.Huang(projection=0.5)
    assert err.value.field == "projection"
    for box in ({"lo": 0.0, "hi": 1.0}, {0.0, 1.0}):  # two items, but no first and second bound (was a KeyError)
        with pytest.raises(InputError, match=r"^projection must be a box \(lo, hi\), got [{]") as err:
            ac.laws.SpeedGradient(projection=box)
        assert err.value.field == "projection"
    with pytest.raises(InputError, match="2 bounds but the basis has 3"):
        ac.simulate(PLANT, K, ac.laws.Gradient(projection=([0, 0], [1, 1])), COS, x0=[0.5, 0.0], t_end=1)


def test_the_sg_law_with_sigma_has_its_derived_v_decreasing_outside_the_residual_set():
    """docs/math.md: V = (1/2) e^T P e + (1/2) w^T Gamma^-1 w, w = c - theta, and
    V' = -(1/2) e^T Q e - s^2 phi^T Gamma_P phi - sigma w^T (w + theta) <= 0 outside
    (1/2) e^T Q e + s^2 phi^T Gamma_P phi + (sigma/2) |w|^2 <= (sigma/2) |theta|^2."""
    plant = ac.Plant(2, ["tanh(5*x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    sigma, gamma = 0.05, 5.0
    res = ac.simulate(plant, K, ac.laws.SpeedGradient(gamma=gamma, sigma=sigma), COS, x0=[0.5, 0.0], t_end=20)
    c = -gamma * res.z
    w = c - THETA
    eQe = np.sum(res.e * res.e, axis=1)
    phiphi = np.sum(res.phi * res.phi, axis=1)
    vdot = -0.5 * eQe - res.s**2 * phiphi - sigma * np.sum(w * (w + THETA), axis=1)
    num = np.gradient(res.V, res.time)
    scale = np.max(np.abs(vdot))
    assert np.max(np.abs(num[2:-2] - vdot[2:-2])) < 2e-3 * scale
    outside = 0.5 * eQe + res.s**2 * phiphi + sigma / 2 * np.sum(w * w, axis=1) > sigma / 2 * THETA @ THETA
    assert outside.mean() > 0.2 and np.all(vdot[outside] <= 1e-12 * scale)


def test_the_modifications_are_scenario_keys_and_sweep_axes():
    from adaptcomp.files.scenario import loads

    text = """
[plant]
order = 2
basis = ["sign(x2)", "x1", "x2"]
theta = [0.3, 0.1, 0.3]
x0 = [0.0, 0.0]
[controller]
ts = 0.001
[sensors]
noise = [0.0, 0.01]
[reference]
x1d = "0"
[control]
gains = [10.0, 5.0]
[simulation]
t_end = 100.0
[[laws]]
law = "sg"
sigma = 0.0
projection = [[-10.0, -10.0, -10.0], [10.0, 10.0, 10.0]]
"""
    sc = loads(text)
    assert loads(sc.to_toml()).laws[0].law.get_params()["projection"] == [[-10.0] * 3, [10.0] * 3]
    df = ac.sweep(sc, {"laws.sg.sigma": [0.0, 0.01, 0.1]}, metrics=["theta_hat_final1"])
    th = df["theta_hat_final1"].to_numpy()
    assert th[0] < -5 and -0.1 < th[1] < 0 and -0.02 < th[2] < 0  # more leak, less drift
    one = sc.run(sc.laws[0])
    assert one.theta_hat[-1, 0] == th[0]  # sigma = 0 in the sweep is the run, bit for bit


def test_a_bad_bound_of_the_box_is_named():
    """Which bound is wrong, by its place; a single number stands for every function."""
    for proj, says in ((([0, 0, 0], [1, 1]), "projection: lo has 3 values and hi 2"),
                       ((0.0, [1, 1]), "projection[1] has 2 bounds but the basis has 3"),
                       (([0, 0], 1.0), "projection[0] has 2 bounds but the basis has 3"),
                       ((float("-inf"), 1.0), "projection[0] must be finite, got -inf"),
                       ((0.0, [1, float("inf")]), "projection[1] must hold finite numbers, got [1, inf]"),
                       ((True, 1.0), "projection[0] must be a list of numbers, got True")):  # fmt: skip
        with pytest.raises(InputError) as err:
            ac.simulate(PLANT, K, ac.laws.Gradient(projection=proj), COS, x0=[0.5, 0.0], t_end=1)
        assert says in str(err.value) and err.value.field.startswith("projection"), str(err.value)
    res = ac.simulate(PLANT, K, ac.laws.Gradient(projection=(-5.0, [5.0, 5.0, 5.0])), COS, x0=[0.5, 0.0], t_end=1)
    assert res.status == "ok"


def test_which_modifications_a_law_has_is_its_structure_and_their_numbers_are_not():
    """A modification compiled in is part of the kernel's key; its value is a number of the run."""
    kinds = [dict(), dict(sigma=0.01), dict(e_mod=0.1), dict(dead_zone=1e-3), dict(projection=(-1.0, 1.0)),
             dict(sigma=0.01, e_mod=0.1)]  # fmt: skip
    keys = [ac.laws.SpeedGradient(gamma=120, **kw).structure() for kw in kinds]
    assert len(set(keys)) == len(kinds)
    again = [dict(), dict(sigma=0.5), dict(e_mod=3.0), dict(dead_zone=0.2), dict(projection=(-5.0, [1, 2, 3])),
             dict(sigma=0.5, e_mod=3.0)]  # fmt: skip
    assert [ac.laws.SpeedGradient(gamma=7, **kw).structure() for kw in again] == keys


def test_sg_with_a_full_gamma_keeps_its_integral_part_in_the_box():
    """From the mutation run of laws/sg.py (the projection of a full, non-diagonal Gamma: no test had one, 12
    survivors): c = theta_hat0 - Gamma z stays in [lo, hi] at every sample and reaches the box's faces."""
    G = np.array([[120.0, 30.0, 0.0], [30.0, 120.0, 20.0], [0.0, 20.0, 120.0]])
    lo, hi = np.array([0.2, 0.0, 0.2]), np.array([0.5, 0.3, 0.5])
    law = ac.laws.SpeedGradient(gamma=G, theta_hat0=[0.3, 0.1, 0.3], projection=(lo.tolist(), hi.tolist()))
    res = ac.simulate(PLANT, K, law, COS, x0=[0.5, 0.0], t_end=5)
    c = np.array([0.3, 0.1, 0.3]) - res.z @ G.T
    assert np.all(c >= lo - 1e-12) and np.all(c <= hi + 1e-12)
    assert np.any(np.isclose(c, lo, atol=1e-12) | np.isclose(c, hi, atol=1e-12))  # the box is active


@pytest.mark.parametrize("mod", [{"sigma": 0.5}, {"e_mod": 2.0}], ids=["sigma", "e_mod"])
def test_huang_s_z_rate_is_its_equation_with_the_leakage(mod):
    """Huang (17) with the leakage of docs/math.md, from the recorded signals: for q = 1 and phi = [sign(x2),
    x1, x2], g = [|x2|, x1 x2, x2^2/2], so z' = phi (u - theta_hat^T phi) + [0, x2^2, 0] - s phi
    - lambda theta_hat, lambda = sigma or e_mod |s|. Checked against z's central differences."""
    res = ac.simulate(PLANT, K, ac.laws.Huang(q="1", **mod), COS, x0=[0.5, 0.3], t_end=2.0, dt=1e-3)
    x1, x2 = res.x[:, 0], res.x[:, 1]
    th, phi, u, s = res.theta_hat, res.phi, res.u, res.s
    assert np.allclose(th, res.z - np.stack([np.abs(x2), x1 * x2, x2**2 / 2], axis=1), rtol=0, atol=1e-12)
    lam = mod["sigma"] if "sigma" in mod else mod["e_mod"] * np.abs(s)
    drift = np.stack([0 * x2, x2**2, 0 * x2], axis=1)
    rate = phi * (u - np.sum(th * phi, axis=1))[:, None] + drift - s[:, None] * phi - np.atleast_1d(lam)[:, None] * th
    numeric = np.gradient(res.z, res.time, axis=0)
    jumps = np.flatnonzero(np.diff(np.sign(x2)))  # sign(x2) jumps there, and z' with it: those samples left out
    smooth = np.ones(res.time.size, dtype=bool)
    smooth[:3] = smooth[-3:] = False  # and the one-sided differences of the ends
    for j in jumps:
        smooth[max(j - 2, 0) : j + 3] = False
    assert 0 < jumps.size < 20 and smooth.sum() > 0.9 * smooth.size
    err = np.abs(numeric - rate)[smooth]
    assert np.max(err) < 1e-4 * max(1.0, np.max(np.abs(rate)))
    assert np.max(np.abs(np.atleast_1d(lam)[:, None] * th)[smooth]) > 1e-2  # the leakage is felt


def test_huang_s_projection_puts_theta_hat_on_the_box_from_the_first_sample():
    """theta_hat0 outside the box, with g(x0) != 0 (x2(0) = -0.8: g2 = x1 x2 = -0.4): the projection at t0
    puts theta_hat on the bound it left by, theta_hat = clip(z - g), and keeps it in the box."""
    box = ([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0])
    law = ac.laws.Huang(q="1", theta_hat0=[0.2, 1.3, -0.1], projection=box)
    ref = ac.Reference("0.5*cos(t) - 0.8*sin(t)")  # x(0) = x^d(0): e(0) = 0
    res = ac.simulate(PLANT, K, law, ref, x0=[0.5, -0.8], t_end=1.0, dt=1e-3)
    assert res.theta_hat[0].tolist() == pytest.approx([0.2, 1.0, -0.1], abs=1e-15)
    assert np.all(res.theta_hat >= -1.0 - 1e-12) and np.all(res.theta_hat <= 1.0 + 1e-12)
