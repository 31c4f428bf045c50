import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp.errors import FormulaError, InputError


def test_case_study_P_matches_the_paper():
    P = ac.LinearizingControl(gains=[10, 5]).P(2)
    assert np.max(np.abs(P - np.array([[1.35, 0.05], [0.05, 0.11]]))) < 1e-12


def test_P_solves_the_lyapunov_equation_for_a_given_Q():
    c = ac.LinearizingControl(poles=[-1, -2, -3], Q=np.diag([1.0, 2.0, 3.0]))
    P = c.P(3)
    assert np.max(np.abs(c.A.T @ P + P @ c.A + c.Q)) < 1e-12
    assert np.all(np.linalg.eigvalsh(P) > 0)


def test_gains_from_poles_place_the_eigenvalues():
    c = ac.LinearizingControl(poles=[-2, -3])
    assert c.k.tolist() == [6.0, 5.0]
    c = ac.LinearizingControl(poles=[-1 + 2j, -1 - 2j, -4])
    assert np.allclose(np.sort_complex(c.eigenvalues), np.sort_complex(np.array([-1 + 2j, -1 - 2j, -4])))


def test_unstable_gains_are_rejected_with_eigenvalues():
    with pytest.raises(InputError) as err:
        ac.LinearizingControl(gains=[-1, 5])
    msg = str(err.value)
    assert "do not make A Hurwitz" in msg and "0.192582" in msg and "-5.192582" in msg


def test_bad_Q_and_bad_poles():
    with pytest.raises(InputError, match=r"Q must be positive definite; its eigenvalues are \[-1\.  3\.\]"):
        ac.LinearizingControl(gains=[10, 5], Q=[[1, 2], [2, 1]])
    with pytest.raises(InputError, match="Q must be symmetric"):
        ac.LinearizingControl(gains=[10, 5], Q=[[1, 0.5], [0, 1]])
    with pytest.raises(InputError, match="Q must be a 2x2 matrix"):
        ac.LinearizingControl(gains=[10, 5], Q=np.eye(3))
    with pytest.raises(InputError, match="negative real part"):
        ac.LinearizingControl(poles=[1, -2])
    with pytest.raises(InputError, match="conjugate pairs"):
        ac.LinearizingControl(poles=[-1 + 1j, -2])
    with pytest.raises(InputError, match="either gains"):
        ac.LinearizingControl(gains=[1, 2], poles=[-1, -2])


def test_plant_dimension_mismatch_names_both_sizes():
    with pytest.raises(InputError) as err:
        ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1])
    assert "theta has 2 values but 3 are needed" in str(err.value)
    assert "the basis has 3" in str(err.value)


def test_plant_rejects_bad_order_basis_and_time():
    with pytest.raises(InputError, match="order must be an integer >= 1, got 0"):
        ac.Plant(order=0, basis=["x1"], theta=[1])
    with pytest.raises(InputError, match="basis must be a non-empty list"):
        ac.Plant(order=1, basis=[], theta=[])
    with pytest.raises(FormulaError, match="uses the time t"):
        ac.Plant(order=1, basis=["sin(t)"], theta=[1])
    with pytest.raises(FormulaError, match="unknown name 'x3'"):
        ac.Plant(order=2, basis=["x3"], theta=[1])


def test_control_order_must_match_plant(case):
    with pytest.raises(InputError, match="the control has 3 gains .* but the plant has order 2"):
        ac.simulate(
            case["plant"],
            ac.LinearizingControl(poles=[-1, -2, -3]),
            ac.laws.NoCompensation(),
            case["reference"],
            x0=[0, 0],
            t_end=1,
            dt=0.01,
        )


def test_reference_derivatives_are_exact():
    import sympy as sp

    from adaptcomp.expr import TIME

    d = ac.Reference("A*sin(w*t)", constants={"A": 2, "w": 3}).derivatives(3)
    A, w = sp.Symbol("c_A", real=True), sp.Symbol("c_w", real=True)
    assert sp.simplify(d[3] - (-A * w**3 * sp.cos(w * TIME))) == 0
    with pytest.raises(FormulaError, match="may depend only on t"):
        ac.Reference("x1 + t")


def test_bad_simulation_settings(case):
    args = (case["plant"], case["control"], ac.laws.NoCompensation(), case["reference"])
    with pytest.raises(InputError, match="x0 has 3 values but 2 are needed"):
        ac.simulate(*args, x0=[0, 0, 0], t_end=1, dt=0.01)
    with pytest.raises(InputError, match="dt must be > 0, got -0.01"):
        ac.simulate(*args, x0=[0, 0], t_end=1, dt=-0.01)
    with pytest.raises(InputError, match="not a whole number of steps"):
        ac.simulate(*args, x0=[0, 0], t_end=1, dt=0.3)
    with pytest.raises(InputError, match="method must be one of rk4, euler, heun, got 'rk45'"):
        ac.simulate(*args, x0=[0, 0], t_end=1, dt=0.01, method="rk45")
    with pytest.raises(InputError, match="record_every must be an integer >= 1, got 0"):
        ac.simulate(*args, x0=[0, 0], t_end=1, dt=0.01, record_every=0)
    with pytest.raises(InputError, match="x0 must hold finite numbers"):
        ac.simulate(*args, x0=[0, float("nan")], t_end=1, dt=0.01)


def test_simulate_defaults_to_a_1_ms_step_with_rk4(case):
    import inspect

    res = ac.simulate(
        case["plant"], case["control"], ac.laws.NoCompensation(), case["reference"], x0=case["x0"], t_end=0.5
    )
    assert res.time.size == 501 and res.time[1] == pytest.approx(1e-3, rel=0, abs=1e-15)
    assert res.info["dt"] == 1e-3 and res.info["method"] == "rk4"
    assert inspect.signature(ac.simulate).parameters["dt"].default == 1e-3


def test_a_scenario_reads_Q_with_gains_and_with_poles():
    from adaptcomp.files.scenario import loads, packaged

    base = packaged("yoo-yang-2005").read_text()
    for old, new in (
        ("gains = [10.0, 5.0]", "gains = [10.0, 5.0]\nQ = [[2.0, 0.0], [0.0, 0.5]]"),
        (
            "gains = [10.0, 5.0]",
            "poles = [[-2.5, 1.9364916731037085], [-2.5, -1.9364916731037085]]\nQ = [[2.0, 0.0], [0.0, 0.5]]",
        ),
    ):
        sc = loads(base.replace(old, new), file="q.toml")
        assert np.array_equal(sc.control.Q, np.diag([2.0, 0.5]))
        P = sc.control.P(2)
        assert np.max(np.abs(sc.control.A.T @ P + P @ sc.control.A + np.diag([2.0, 0.5]))) < 1e-12
        assert not np.allclose(P, ac.LinearizingControl(gains=[10, 5]).P(2))


def test_forces_are_in_the_truth_and_not_in_the_model(case):
    """x2' = u - theta^T phi - f(x) with f = c x1^3: the loop equals a hand-written NumPy RK4, and no law sees f."""
    from _helpers import numpy_rk4
    from adaptcomp.files.scenario import loads, packaged

    plant = ac.Plant(order=2, basis=["x1", "x2"], theta=[0.1, 0.3], constants={"c": 0.5}, forces=["c*x1**3"])
    control, ref, law = case["control"], case["reference"], ac.laws.NoCompensation()
    res = ac.simulate(plant, control, law, ref, x0=[0.5, 0.0], t_end=2, dt=1e-3)

    def f(t, y):
        e = y - np.array([np.cos(t), -np.sin(t)])
        u = -np.cos(t) - np.array([10.0, 5.0]) @ e  # theta_hat = 0: the law does not know f either
        return np.array([y[1], u - 0.1 * y[0] - 0.3 * y[1] - 0.5 * y[0] ** 3])

    assert np.max(np.abs(res.x - numpy_rk4(f, [0.5, 0.0], 1e-3, 2000))) < 1e-9
    ideal = ac.simulate(
        ac.Plant(order=2, basis=["x1", "x2"], theta=[0.1, 0.3]), control, law, ref, x0=[0.5, 0.0], t_end=2, dt=1e-3
    )
    assert np.max(np.abs(res.x - ideal.x)) > 1e-3
    # a force of the truth may depend on t (a disturbance); a basis function of the model may not
    sc = loads(packaged("yoo-yang-2005").read_text().replace("x0 = [0.5, 0.0]", 'x0 = [0.5, 0.0]\nforces = ["x1 + t"]'),
               file="f.toml")  # fmt: skip
    assert sc.plant.forces == ["x1 + t"] and not sc.plant.is_ideal
    with pytest.raises(InputError) as err:
        ac.Plant(order=2, basis=["x1 + t"], theta=[1.0])
    assert "basis function 1 (phi1) 'x1 + t' uses the time t" in str(err.value)


def test_complex_poles_must_be_conjugate_to_a_tolerance_relative_to_the_coefficients():
    # small poles: the tolerance is 1e-9 absolute; an imaginary part of 1.5e-9 is refused
    p1 = -0.1 + 0.1j
    with pytest.raises(InputError, match="complex poles must come in conjugate pairs"):
        ac.gains_from_poles([p1, np.conj(p1) + 1.5e-9j])
    ac.gains_from_poles([p1, np.conj(p1) + 0.5e-9j])
    # large poles: 1e-9 of the largest coefficient (here about 1e6), so 1e-4 is rounding, not a mistake
    p2 = -1000 + 1j
    k = ac.gains_from_poles([p2, np.conj(p2) + 1e-7j])
    assert np.allclose(k, [1000001.0, 2000.0]) and k.dtype == float
    with pytest.raises(InputError) as err:
        ac.gains_from_poles([-0.1234567891 + 1j, -2])
    assert str(err.value) == "complex poles must come in conjugate pairs, got [-0.123457+1.j -2.      +0.j]"
    with pytest.raises(InputError) as err:
        ac.gains_from_poles([0.1234567891, -2])
    assert (
        str(err.value)
        == "poles must all have a negative real part for a stable loop, got [ 0.123457+0.j -2.      +0.j]"
    )
