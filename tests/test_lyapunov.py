"""Each law's Lyapunov function V (docs/math.md) does not increase along its solutions.

Tolerances, and why:
- A smooth loop (no sign in phi) and a law whose V is continuously differentiable in the state
  (gradient, sg): the only excess is RK4's error and rounding.  We allow 1e-9 V(0) plus 1e-12
  (rounding of a V of order one; V(0) can be exactly 0).
- Where phi has sign(x_n), the vector field jumps at x_n = 0.  An RK4 step that straddles the jump
  misplaces it within the step and is only first-order accurate there, so V -- any V -- can err by
  about one step's worth of its fastest change, twice.  Huang's V has a kink there too (g_1 = |x2|).
  We allow 2 max|V'| dt per sign change of x_n (max|V'| read off the run).  Separately,
  test_huang_excess_is_a_first_order_discretisation_effect checks that the excess halves with dt.
- On the paper's case study the rise of the gradient and sg laws' V measures exactly 0, and that
  test keeps the strict tolerance for them: a deterministic regression check of that measurement.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import adaptcomp as ac
from _helpers import crossings

SMOOTH_TOL = 1e-9
ROUNDING = 1e-12


def v_excess(res):
    return res.metrics()["V_max_increase"]


def allowance(law_name, res, dt, switching):
    """What V may rise by; ``switching``: phi has sign(x_n), so f jumps at x_n = 0."""
    smooth = SMOOTH_TOL * res.V[0] + ROUNDING
    if switching:
        rate = np.max(np.abs(np.diff(res.V) / np.diff(res.time)))  # V's fastest change along the run
        return smooth + 2 * rate * dt * (crossings(res.x[:, -1]) + 1)
    return smooth


@pytest.mark.parametrize(
    "law",
    [
        ac.laws.Gradient(gamma=10),
        ac.laws.SpeedGradient(gamma=120),
        ac.laws.SpeedGradient(gamma=[5, 50, 500], gamma_p=[[1, 0.2, 0], [0.2, 1, 0], [0, 0, 2]]),
        ac.laws.Huang(q="1"),
    ],
    ids=["gradient", "sg", "sg-matrix", "huang"],
)
def test_V_does_not_increase_on_the_case_study(law, case):
    res = ac.simulate(case["plant"], case["control"], law, case["reference"], x0=case["x0"], t_end=10, dt=1e-3)
    assert res.V[-1] < 0.1 * res.V[0]  # and it does decrease
    tol = allowance(law.name, res, 1e-3, switching=law.name == "huang")  # gradient, sg: strict (measured 0)
    assert v_excess(res) <= tol, (v_excess(res), tol)


def test_huang_excess_is_a_first_order_discretisation_effect(case):
    ex = [
        v_excess(
            ac.simulate(
                case["plant"], case["control"], ac.laws.Huang(), case["reference"], x0=case["x0"], t_end=10, dt=dt
            )
        )
        for dt in (2e-3, 1e-3, 5e-4)
    ]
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
@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(system=systems(), gamma=st.floats(0.5, 50))
@example(system=(1, ["x1"], [-1.0], [0.0], [1.0]), gamma=1.0)  # V(0) = 0 exactly
@example(system=(2, ["x1", "sign(x2)"], [-1.0, -1.0], [0.0, 1.0], [1.0, 0.0]), gamma=1.0)  # Coulomb 1
def test_V_does_not_increase_on_random_stable_systems(law_name, system, gamma):
    n, basis, poles, theta, x0 = system
    plant = ac.Plant(order=n, basis=basis, theta=theta)
    control = ac.LinearizingControl(poles=poles)
    law = {
        "gradient": lambda: ac.laws.Gradient(gamma=gamma),
        "sg": lambda: ac.laws.SpeedGradient(gamma=gamma),
        "huang": lambda: ac.laws.Huang(),
    }[law_name]()
    dt = 1e-3
    res = ac.simulate(plant, control, law, ac.Reference("cos(t)"), x0=x0, t_end=4, dt=dt)
    tol = allowance(law_name, res, dt, switching=f"sign(x{n})" in basis)
    assert v_excess(res) <= tol, (v_excess(res), tol)
