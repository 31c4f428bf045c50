"""Each law's Lyapunov function V (design/math.md) does not increase along its solutions.

Tolerances, and why:
- gradient and sg: V is continuously differentiable in the state (e, z) and V' <= 0 on both
  sides of the switching surface x_n = 0, so the only excess is RK4's error: we allow 1e-9 V(0).
- huang: V contains g_i(x), and g_i is only Lipschitz where phi has sign(x_n) (g_1 = |x2|).
  An RK4 step whose stages straddle x_n = 0 is then only first-order accurate, so each sign
  change of x_n may raise V by O(dt).  We allow K * dt per crossing with K = 0.5 (the case study
  shows 0.05 dt), and check that the excess shrinks in proportion to dt.
"""

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import adaptcomp as ac

from _helpers import crossings

SMOOTH_TOL = 1e-9
KINK_K = 0.5


def v_excess(res):
    return res.metrics()["V_max_increase"]


def allowance(law_name, res, dt):
    if law_name == "huang":
        return SMOOTH_TOL * res.V[0] + KINK_K * dt * (crossings(res.x[:, -1]) + 1)
    return SMOOTH_TOL * res.V[0]


@pytest.mark.parametrize("law", [ac.laws.Gradient(gamma=10), ac.laws.SpeedGradient(gamma=120),
                                 ac.laws.SpeedGradient(gamma=[5, 50, 500], gamma_p=[[1, .2, 0], [.2, 1, 0], [0, 0, 2]]),
                                 ac.laws.Huang(q="1")], ids=["gradient", "sg", "sg-matrix", "huang"])
def test_V_does_not_increase_on_the_case_study(law, case):
    res = ac.simulate(case["plant"], case["control"], law, case["reference"], x0=case["x0"], t_end=10, dt=1e-3)
    assert res.V[-1] < 0.1 * res.V[0]                  # and it does decrease
    assert v_excess(res) <= allowance(law.name, res, 1e-3), (v_excess(res), allowance(law.name, res, 1e-3))


def test_huang_excess_is_a_first_order_discretisation_effect(case):
    ex = [v_excess(ac.simulate(case["plant"], case["control"], ac.laws.Huang(), case["reference"],
                               x0=case["x0"], t_end=10, dt=dt)) for dt in (2e-3, 1e-3, 5e-4)]
    assert ex[0] > 0
    assert 1.6 < ex[0] / ex[1] < 2.5 and 1.6 < ex[1] / ex[2] < 2.5


FAMILY = ["x1", "x{n}", "sign(x{n})", "x1*x{n}", "sin(x1)", "abs(x{n})", "tanh(x1)"]


@st.composite
def systems(draw):
    n = draw(st.integers(1, 3))
    basis = draw(st.lists(st.sampled_from(FAMILY), min_size=1, max_size=3, unique=True))
    basis = list(dict.fromkeys(b.format(n=n) for b in basis))
    poles = []
    while len(poles) < n:
        if n - len(poles) >= 2 and draw(st.booleans()):
            re_, im = draw(st.floats(-4, -0.5)), draw(st.floats(0.1, 2))
            poles += [complex(re_, im), complex(re_, -im)]
        else:
            poles.append(draw(st.floats(-5, -0.5)))
    theta = draw(st.lists(st.floats(-1, 1), min_size=len(basis), max_size=len(basis)))
    x0 = draw(st.lists(st.floats(-1, 1), min_size=n, max_size=n))
    return n, basis, poles, theta, x0


@pytest.mark.parametrize("law_name", ["gradient", "sg", "huang"])
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(system=systems(), gamma=st.floats(0.5, 50))
def test_V_does_not_increase_on_random_stable_systems(law_name, system, gamma):
    n, basis, poles, theta, x0 = system
    plant = ac.Plant(order=n, basis=basis, theta=theta)
    control = ac.LinearizingControl(poles=poles)
    law = {"gradient": lambda: ac.laws.Gradient(gamma=gamma), "sg": lambda: ac.laws.SpeedGradient(gamma=gamma),
           "huang": lambda: ac.laws.Huang()}[law_name]()
    dt = 1e-3
    res = ac.simulate(plant, control, law, ac.Reference("cos(t)"), x0=x0, t_end=4, dt=dt)
    assert v_excess(res) <= allowance(law_name, res, dt), (v_excess(res), allowance(law_name, res, dt))
