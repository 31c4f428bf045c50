"""The friction observers (docs/math.md (7)-(14)) on the shipped Coulomb studies.

V tolerances, and why: each observer's V contains theta_tilde = z - g(|x2|) - theta, and g(|x2|)
has a kink where x2 changes sign, so an RK4 step that straddles x2 = 0 is only first-order accurate
there (the same as Huang's law, see test_lyapunov.py). At such a step theta_tilde can err by at most
g'_max |x2'|_max dt, so V = theta_tilde^2 by 2 |theta_tilde|_max g'_max |x2'|_max dt. We allow that
bound per sign change of x2 (plus 1e-9 V(0) of smooth RK4 error), computed from the run itself, and
check separately that the excess halves with dt.
"""

import csv

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import crossings, numpy_rk4
from adaptcomp.cli import main
from adaptcomp.errors import InputError
from adaptcomp.files.scenario import load, packaged
from adaptcomp.studies.compare import behaviour


@pytest.fixture(scope="module")
def servo():
    return load(packaged("coulomb-servo"))


@pytest.fixture(scope="module")
def regulation():
    return load(packaged("coulomb-regulation"))


def spec(sc, label):
    return next(s for s in sc.laws if s.label == label)


def kink_allowance(res, dt, gmax):
    x2dot = np.max(np.abs(np.diff(res.x[:, 1]) / np.diff(res.time)))
    per = 2 * np.max(np.abs(res.theta_tilde)) * gmax * x2dot * dt
    return 1e-9 * res.V[0] + per * (crossings(res.x[:, 1]) + 1)


def g_prime_max(law, res) -> float:
    """The largest g'(|x2|) along the run: g = alpha v^mu for Friedland-Park, g = v for the others here."""
    if law.name == "friedland_park":
        return law.alpha * law.mu * np.max(np.abs(res.x[:, 1])) ** (law.mu - 1)
    return 1.0


@pytest.mark.parametrize("label", ["Friedland-Park mu=1", "Friedland-Park mu=2", "Yazdizadeh-Khorasani", "Liao-Chien"])
def test_V_does_not_increase_on_the_coulomb_servo(servo, label):
    s = spec(servo, label)
    res = servo.run(s)
    assert res.status == "ok"
    gmax = g_prime_max(s.law, res)
    excess = res.metrics()["V_max_increase"]
    assert excess <= kink_allowance(res, 1e-3, gmax), (excess, kink_allowance(res, 1e-3, gmax))
    assert res.V[-1] < 1e-3 * res.V[0]


def test_the_V_excess_is_first_order_in_dt(servo):
    s = spec(servo, "Yazdizadeh-Khorasani")
    ex = [servo.run(s, dt=dt).metrics()["V_max_increase"] for dt in (2e-3, 1e-3, 5e-4)]
    assert ex[0] > 0 and 1.6 < ex[0] / ex[1] < 2.5 and 1.6 < ex[1] / ex[2] < 2.5


def test_liao_chien_V_decays_exponentially(servo):
    """V(t) <= V(0) exp(-c t), c = min(lambda_min(Q)/lambda_max(P), 2 K_min), up to the kink allowance."""
    s = spec(servo, "Liao-Chien")
    res = servo.run(s)
    c = s.law.decay_rate(servo.control)
    assert c == pytest.approx(min(1 / np.linalg.eigvalsh(servo.control.P()).max(), 2 * 0.5))
    bound = res.V[0] * np.exp(-c * res.time)
    slack = kink_allowance(res, 1e-3, 1.0)
    assert np.all(res.V <= bound + slack), np.max(res.V - bound)
    assert res.V[-1] < 0.01 * bound[-1] + slack  # much faster than the bound, in fact


@pytest.mark.parametrize("mu", [1.0, 2.0])
def test_friedland_park_converges_on_the_servo(servo, mu):
    s = spec(servo, f"Friedland-Park mu={mu:g}")
    res = servo.run(s)
    assert abs(res.theta_tilde[-1, 0]) < 1e-3  # within 1e-3 of theta = 0.3 at t = 10 s
    assert behaviour(res)[0] == "converges"


def test_friedland_park_mu_2_stalls_in_regulation(regulation):
    res = regulation.run(spec(regulation, "Friedland-Park mu=2"))
    kind, nums = behaviour(res)
    assert kind == "stalls"
    late = res.time >= 15
    assert np.max(np.abs(res.x[late, 1])) < 1e-2  # the velocity is near zero ...
    assert abs(res.theta_tilde[-1, 0]) > 0.03  # ... and the estimate is stuck away from theta
    assert np.ptp(res.theta_hat[late, 0]) < 1e-4


# what docs/friction.md reports for the regulation study
REGULATION = {
    "uncompensated": "stalls",
    "Friedland-Park mu=1": "converges",
    "Friedland-Park mu=2": "stalls",
    "Yazdizadeh-Khorasani": "converges",
    "Liao-Chien": "stalls",
    "Huang": "converges",
    "gradient": "converging",  # still returning at 20 s, its error shrinking in every sixteenth of the run
    "proposed (sg)": "converging",
}


@pytest.mark.parametrize("label", list(REGULATION))
def test_regulation_behaviour_as_documented(regulation, label):
    res = regulation.run(spec(regulation, label))
    assert behaviour(res)[0] == REGULATION[label]


def test_liao_chien_chatters_in_regulation(regulation):
    res = regulation.run(spec(regulation, "Liao-Chien"))
    assert behaviour(res)[1]["xn_sign_changes_in_window"] > 1000  # sgn(x2) flips step after step
    fp = regulation.run(spec(regulation, "Friedland-Park mu=1"))
    assert behaviour(fp)[1]["xn_sign_changes_in_window"] < 10


def test_friedland_park_mu_below_one_stays_finite(servo):
    law = ac.laws.FriedlandPark(alpha=1.0, mu=0.5, v_eps=1e-4)
    res = ac.simulate(servo.plant, servo.control, law, servo.reference, x0=servo.x0, t_end=10, dt=1e-3)
    assert np.all(np.isfinite(res.theta_hat)) and np.all(np.isfinite(res.z))
    assert abs(res.theta_tilde[-1, 0]) < 0.05
    # at x2 = 0 exactly the observer is off and nothing is inf: start at rest, at the reference
    res = ac.simulate(servo.plant, servo.control, law, ac.Reference("0"), x0=[0.0, 0.0], t_end=1, dt=1e-3)
    assert np.all(np.isfinite(res.theta_hat)) and np.all(res.x == 0)


def test_bad_g_is_rejected_naming_the_condition_and_v(servo):
    args = (servo.plant, servo.control)
    with pytest.raises(InputError, match=r"g\(v\) = '1 - v' must be increasing .* g\(0.0025\) = 0.9975 <= g\(0\) = 1"):
        ac.simulate(*args, ac.laws.YazdizadehKhorasani(g="1 - v"), servo.reference, x0=[0, 0], t_end=1, dt=1e-3)
    with pytest.raises(InputError, match=r"g'\(v\) < K_max = 10 fails at v = 0, where g'\(v\) = 20 = 20"):
        ac.simulate(*args, ac.laws.YazdizadehKhorasani(g="20*v"), servo.reference, x0=[0, 0], t_end=1, dt=1e-3)
    with pytest.raises(
        InputError, match=r"g'\(v\) <= K_max = 10 fails at v = 3.0025, where g'\(v\) = v\*\*2 \+ 1 = 10.015"
    ):
        ac.simulate(*args, ac.laws.LiaoChien(g="v**3/3 + v", k_min=0.5), servo.reference, x0=[0, 0], t_end=1, dt=1e-3)
    with pytest.raises(InputError, match=r"0.5 = K_min <= g'\(v\) fails at v = 0, where g'\(v\) = 1/10 = 0.1"):
        ac.simulate(*args, ac.laws.LiaoChien(g="0.1*v", k_min=0.5), servo.reference, x0=[0, 0], t_end=1, dt=1e-3)
    with pytest.raises(InputError, match="does not depend on v"):
        ac.laws.LiaoChien(g="3")
    with pytest.raises(InputError, match="mu must be > 0, got 0.0"):
        ac.laws.FriedlandPark(mu=0)


@pytest.mark.parametrize("cls", [ac.laws.FriedlandPark, ac.laws.YazdizadehKhorasani, ac.laws.LiaoChien])
def test_a_wrong_plant_says_which_laws_apply(cls):
    plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
    with pytest.raises(InputError) as err:
        ac.simulate(
            plant, ac.LinearizingControl(gains=[10, 5]), cls(), ac.Reference("cos(t)"), x0=[0, 0], t_end=1, dt=1e-3
        )
    msg = str(err.value)
    assert f"law {cls.name!r} estimates one Coulomb coefficient" in msg
    assert "order 2 with basis ['sign(x2)']" in msg and "Laws that apply to it: gradient, huang, none, sg" in msg


def test_compare_writes_one_row_per_law_with_finite_numbers(tmp_path, servo):
    out = tmp_path / "cmp"
    assert main(["compare", str(packaged("coulomb-servo")), "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "comparison.csv")))
    assert sorted(r["label"] for r in rows) == sorted(s.label for s in servo.laws)
    assert [int(r["rank"]) for r in rows] == list(range(1, len(rows) + 1))
    iae = [float(r["iae_e1"]) for r in rows]
    assert iae == sorted(iae)
    for r in rows:
        for col in ("iae_e1", "max_abs_e1_after", "theta_tilde_final_norm", "control_effort"):
            assert np.isfinite(float(r[col])), (r["label"], col)
    md = (out / "comparison.md").read_text().splitlines()
    assert len(md) == 2 + len(rows) and md[0].startswith("| rank | label |")
    for stem in ("compare_position_error", "compare_parameter_error"):
        assert (out / f"{stem}.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["compare", str(packaged("coulomb-servo")), "--out", str(out), "--by", "nonsense"]) == 2


@pytest.mark.parametrize("alpha, mu, v_eps", [(1.0, 0.5, 1e-4), (2.0, 0.3, 1e-2), (0.7, 0.9, 0.05)])
def test_friedland_park_below_v_eps_is_the_tangent_so_g_and_g_prime_are_continuous(alpha, mu, v_eps):
    fg, fdg, *_ = ac.laws.FriedlandPark(alpha=alpha, mu=mu, v_eps=v_eps).numeric_g()

    def g(v):
        with np.errstate(all="ignore"):
            return float(np.asarray(fg(np.array([v], dtype=float))).reshape(-1)[0])

    def dg(v):
        with np.errstate(all="ignore"):
            return float(np.asarray(fdg(np.array([v], dtype=float))).reshape(-1)[0])

    slope = alpha * mu * v_eps ** (mu - 1)
    lo, hi = v_eps * (1 - 1e-9), v_eps * (1 + 1e-9)
    assert g(lo) == pytest.approx(alpha * v_eps**mu, rel=1e-8) and g(hi) == pytest.approx(alpha * v_eps**mu, rel=1e-8)
    assert dg(lo) == pytest.approx(slope, rel=1e-8) and dg(hi) == pytest.approx(slope, rel=1e-8)
    for v in (0.0, 0.25 * v_eps, 0.9 * v_eps):
        assert dg(v) == pytest.approx(slope, rel=1e-12)  # the cap, constant below v_eps
        assert g(v) == pytest.approx(alpha * v_eps**mu + slope * (v - v_eps), rel=1e-12)
    for v in (2 * v_eps, 10 * v_eps):
        assert g(v) == pytest.approx(alpha * v**mu, rel=1e-12)
        assert dg(v) == pytest.approx(alpha * mu * v ** (mu - 1), rel=1e-12)


def test_the_strict_and_the_non_strict_k_max_at_the_boundary(servo):
    args = (servo.plant, servo.control)
    run = lambda law: ac.simulate(*args, law, servo.reference, x0=servo.x0, t_end=0.01, dt=1e-3)
    with pytest.raises(InputError, match=r"g'\(v\) < K_max = 2 fails at v = 0"):  # g' = K_max: refused
        run(ac.laws.YazdizadehKhorasani(g="2*v", k_max=2))
    run(ac.laws.YazdizadehKhorasani(g="2*v", k_max=2.000001))  # just above: accepted
    run(ac.laws.LiaoChien(g="2*v", k_min=0.5, k_max=2))  # g' <= K_max: accepted
    run(ac.laws.LiaoChien(g="0.5*v", k_min=0.5, k_max=2))  # K_min <= g': accepted
    with pytest.raises(InputError, match=r"g'\(v\) <= K_max = 2 fails"):
        run(ac.laws.LiaoChien(g="2*v", k_min=0.5, k_max=1.999999))


# -- an independent reference: the three observers written out by hand in NumPy ------------------

P2 = np.array([[1.35, 0.05], [0.05, 0.11]])


def observer_rhs(kind, alpha=1.0, mu=1.0, v_eps=1e-4, theta=0.3):
    """x1' = x2, x2' = u - theta sgn(x2) with one observer (docs/math.md), y = [x1, x2, z]."""

    def g(v):
        if mu < 1 and v < v_eps:
            return alpha * v_eps**mu + alpha * mu * v_eps ** (mu - 1) * (v - v_eps)
        return alpha * v**mu if kind == "friedland_park" else v

    def dg(v):
        if kind != "friedland_park":
            return 1.0
        if mu < 1 and v < v_eps:
            return alpha * mu * v_eps ** (mu - 1)
        return alpha * mu * v ** (mu - 1) if mu != 1 else alpha

    def signals(t, y):
        x, z = y[:2], y[2]
        e = x - np.array([np.cos(t), -np.sin(t)])
        s = P2[1] @ e
        sg = np.sign(x[1])
        th = z - g(abs(x[1]))
        u = -np.cos(t) - np.array([10.0, 5.0]) @ e + th * sg
        return e, s, sg, th, u

    def f(t, y):
        e, s, sg, th, u = signals(t, y)
        dz = dg(abs(y[1])) * (u - th * sg) * sg
        if kind == "liao_chien":
            dz -= 2 * s * sg
        return np.array([y[1], u - theta * sg, dz])

    return f, g, signals


OBSERVERS = {
    "friedland_park mu=1": ("friedland_park", dict(alpha=1.0, mu=1.0)),
    "friedland_park mu=2": ("friedland_park", dict(alpha=0.5, mu=2.0)),
    "friedland_park mu=0.5": ("friedland_park", dict(alpha=1.0, mu=0.5, v_eps=1e-2)),
    "yazdizadeh_khorasani": ("yazdizadeh_khorasani", {}),
    "liao_chien": ("liao_chien", {}),
}


@pytest.mark.parametrize("label", list(OBSERVERS))
def test_the_compiled_observers_match_a_numpy_rk4(label, servo):
    kind, kw = OBSERVERS[label]
    law = ac.laws.REGISTRY[kind](**({"k_min": 0.5} if kind == "liao_chien" else {}), **kw)
    dt, t_end = 1e-3, 3.0
    res = ac.simulate(servo.plant, servo.control, law, servo.reference, x0=servo.x0, t_end=t_end, dt=dt)
    f, g, signals = observer_rhs(kind, **kw)
    y0 = np.array([0.5, 0.0, 0.0 + g(0.0)])  # z(0) = theta_hat0 + g(|x2(0)|)
    Y = numpy_rk4(f, y0, dt, int(round(t_end / dt)))
    assert np.max(np.abs(res.x - Y[:, :2])) < 1e-9
    assert np.max(np.abs(res.z[:, 0] - Y[:, 2])) < 1e-9
    th = np.array([signals(t, y)[3] for t, y in zip(res.time, Y)])
    assert np.max(np.abs(res.theta_hat[:, 0] - th)) < 1e-9
    # V as docs/math.md writes it: theta_tilde^2, and e^T P e + theta_tilde^2 / 2 for Liao-Chien
    tt = th - 0.3
    ePe = np.einsum("ni,ij,nj->n", res.e, P2, res.e)
    V = ePe + tt**2 / 2 if kind == "liao_chien" else tt**2
    assert np.max(np.abs(res.V - V)) < 1e-9
    assert res.z_names == ["z1"]


@pytest.mark.parametrize("cls", [ac.laws.FriedlandPark, ac.laws.YazdizadehKhorasani, ac.laws.LiaoChien])
def test_an_observer_starts_from_its_theta_hat0(cls, servo):
    res = ac.simulate(servo.plant, servo.control, cls(theta_hat0=[0.2]), servo.reference, x0=[0.5, 0.7], t_end=0.01)
    assert res.theta_hat[0, 0] == pytest.approx(0.2, abs=1e-15)  # z(0) = theta_hat0 + g(|x2(0)|)


@pytest.mark.parametrize("cls", [ac.laws.YazdizadehKhorasani, ac.laws.LiaoChien])
def test_an_observer_g_may_use_named_constants(cls, servo):
    law = cls(g="a*v", constants={"a": 2.0}, **({"k_min": 0.5} if cls is ac.laws.LiaoChien else {}))
    plain = cls(g="2*v", **({"k_min": 0.5} if cls is ac.laws.LiaoChien else {}))
    run = lambda w: ac.simulate(servo.plant, servo.control, w, servo.reference, x0=servo.x0, t_end=2)
    assert np.max(np.abs(run(law).theta_hat - run(plain).theta_hat)) < 1e-12
    from adaptcomp.kernel.loop import assemble

    assert assemble(servo.plant, servo.control, law, servo.reference).equations.derived["g(v)"] == "a*v"


def test_observer_settings_are_checked_where_they_are_given():
    for kw, field, message in (({"k_max": 0}, "k_max", "k_max must be > 0, got 0.0"),
                               ({"v_max": -1}, "v_max", "v_max must be > 0, got -1.0"),
                               ({"k_min": 0}, "k_min", "k_min must be > 0, got 0.0")):  # fmt: skip
        with pytest.raises(InputError) as err:
            ac.laws.LiaoChien(**kw)
        assert err.value.field == field and str(err.value) == message
    assert ac.laws.LiaoChien(g="v", k_min=1.0, k_max=1.0).k_min == 1.0  # K_min = K_max is allowed
    for cls in (ac.laws.LiaoChien, ac.laws.YazdizadehKhorasani):  # a g that is not text shows what it got
        with pytest.raises(InputError) as err:
            cls(g=2)
        assert err.value.field == "g" and str(err.value).endswith(
            "g must be a formula in v = |x2| such as '2*v', got 2"
        )


def test_friedland_park_mu_of_one_or_more_is_not_continued_below_v_eps():
    fg, fdg, *_ = ac.laws.FriedlandPark(alpha=2.0, mu=1.5, v_eps=1e-2).numeric_g()
    v = np.array([1e-3, 5e-3])  # below v_eps: g itself, g' -> 0 at 0
    assert np.allclose(fg(v), 2.0 * v**1.5, rtol=1e-12) and np.allclose(fdg(v), 3.0 * v**0.5, rtol=1e-12)
    for kw, field, message in (({"alpha": 0}, "alpha", "alpha must be > 0, got 0.0"),
                               ({"v_eps": 0}, "v_eps", "v_eps must be > 0, got 0.0"),
                               ({"mu": -1}, "mu", "mu must be > 0, got -1.0")):  # fmt: skip
        with pytest.raises(InputError) as err:
            ac.laws.FriedlandPark(**kw)
        assert err.value.field == field and str(err.value) == message


G_CONDITIONS = [  # law, its settings, and the whole message of the condition that fails (None: accepted)
    (ac.laws.YazdizadehKhorasani, dict(g="0.5*v"), None),
    (
        ac.laws.YazdizadehKhorasani,
        dict(g="v**3", v_max=1.0),
        "yazdizadeh_khorasani: the condition 0 < g'(v) fails at v = 0, where g'(v) = 3*v**2 = 0",
    ),
    (
        ac.laws.YazdizadehKhorasani,
        dict(g="min(v, 1)", v_max=2.0),
        "yazdizadeh_khorasani: g(v) = 'min(v, 1)' must be increasing (condition 1), but g(1.0005) = 1 <= g(1) = 1",
    ),
    (
        ac.laws.YazdizadehKhorasani,
        dict(g="sqrt(v)"),
        "yazdizadeh_khorasani: g(v) = 'sqrt(v)' is not finite at v = 0 (g' = 1/(2*sqrt(v)))",
    ),
    (
        ac.laws.YazdizadehKhorasani,
        dict(g="12*v"),
        "yazdizadeh_khorasani: the condition g'(v) < K_max = 10 fails at v = 0, where g'(v) = 12 = 12",
    ),
    (ac.laws.LiaoChien, dict(g="v", k_min=0.5), None),
    (ac.laws.LiaoChien, dict(g="v + v**2/2", k_min=1.0, k_max=20.0), None),  # g'(0) = K_min
    (
        ac.laws.LiaoChien,
        dict(g="v**2/2 + 0.5*v", k_min=0.6, k_max=20.0),
        "liao_chien: the condition 0.6 = K_min <= g'(v) fails at v = 0, where g'(v) = v + 1/2 = 0.5",
    ),
]


@pytest.mark.parametrize("cls, kw, message", G_CONDITIONS)
def test_the_conditions_on_g_accept_and_refuse_at_their_boundaries(cls, kw, message, servo):
    law = cls(**kw)
    if message is None:
        law.check_plant(servo.plant)
        return
    with pytest.raises(InputError) as err:
        law.check_plant(servo.plant)
    assert err.value.field == "g" and str(err.value) == message


def test_a_shrinking_error_is_called_converging(case):
    """The case study's sg law at 10 s: not within 5 % yet, but its error falls in every sixteenth."""
    res = ac.simulate(case["plant"], case["control"], ac.laws.SpeedGradient(), case["reference"], x0=case["x0"],
                      t_end=10.0)  # fmt: skip
    kind, nums = behaviour(res)
    peaks = nums["error_peaks_in_window"]
    assert kind == "converging" and all(b < a for a, b in zip(peaks, peaks[1:])) and peaks[-1] < 0.9 * peaks[0]
