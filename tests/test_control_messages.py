"""The messages of gains_from_poles show the value they refuse (from the mutation run of control.py)."""

import numpy as np
import pytest

from adaptcomp import gains_from_poles
from adaptcomp.errors import InputError


@pytest.mark.parametrize(
    "poles, message",
    [
        ({"a": 1}, "poles must be a list of numbers, got {'a': 1}"),
        ("abc", "poles must be a list of numbers, got 'abc'"),
        ([], "poles must be a non-empty list of numbers, got []"),
        (np.array([[-1.0, -2.0]]), "poles must be a non-empty list of numbers, got"),
        ([-1.0, float("inf")], "poles must be finite, got [-1.0, inf]"),
    ],
)
def test_a_refused_pole_list_is_shown_in_the_message(poles, message):
    with pytest.raises(InputError) as err:
        gains_from_poles(poles)
    assert message in str(err.value) and err.value.field == "poles"
    assert "None" not in str(err.value)


def test_an_inaccurate_lyapunov_solution_is_refused_for_its_residual():
    """k = [1e-12, 1]: scipy's P leaves a relative residual of about 1e-4, far above 1e-8 yet below 1."""
    import adaptcomp as ac

    with pytest.raises(InputError) as err:
        ac.LinearizingControl(gains=[1e-12, 1.0]).P(2)
    text = str(err.value)
    assert "its relative residual is 0.0001" in text and "too ill-conditioned" in text
    assert "not finite" not in text and "eigenvalues" not in text
    assert ac.LinearizingControl(gains=[1e-6, 1e-6]).P(2).shape == (2, 2)  # near marginal, but accurate: taken


def test_the_control_states_its_parts_and_takes_a_python_control_row_of_any_order():
    import adaptcomp as ac

    with pytest.raises(InputError, match="neither"):
        ac.LinearizingControl()
    with pytest.raises(InputError, match="both"):
        ac.LinearizingControl(gains=[10.0, 5.0], poles=[-2.0, -3.0])
    c3 = ac.LinearizingControl(gains=np.array([[6.0, 11.0, 6.0]]))  # the (1, n) K of control.place, n = 3
    assert c3.k.tolist() == [6.0, 11.0, 6.0]
    assert np.allclose(np.sort(c3.eigenvalues.real), [-3.0, -2.0, -1.0])
    # B = [0, ..., 0, 1]^T: the input enters the last integrator (e' = A e + B theta_tilde^T phi)
    assert c3.B.shape == (3, 1) and c3.B[:, 0].tolist() == [0.0, 0.0, 1.0]


def test_a_refused_gain_shows_the_eigenvalues_to_six_digits():
    """From the mutation rerun of control.py: the precision of the printed eigenvalues (6, 7 and numpy's
    default 8 all survived): A = [[0, 1], [1, -2]] has eigenvalues -1 +- sqrt(2)."""
    import adaptcomp as ac

    with pytest.raises(InputError, match=r"the eigenvalues of A are \[ 0\.414214 -2\.414214\]; every real part"):
        ac.LinearizingControl(gains=[-1, 2])


def _q_for(A, P):
    """The Q that makes P the exact solution of A^T P + P A = -Q."""
    return -(A.T @ P + P @ A)


def test_each_acceptance_bound_of_a_lyapunov_solution_is_held_at_its_edge():
    """From the mutation rerun of control.py (9 survivors): the residual bound 1e-8 and the eigenvalue bound
    1e-12 * max(1, largest), each tested alone. Q is built from a chosen symmetric P, so scipy's P is that P
    to round-off; a P of scipy's with a wrong residual comes from a solver that is replaced."""
    from unittest import mock

    from adaptcomp.parts.control import _lyapunov

    A, k = np.array([[0.0, 1.0], [-10.0, -5.0]]), np.array([10.0, 5.0])
    # eigenvalues 1.5e-12 and 1.2: above 1e-12 * max(1, 1.2) = 1.2e-12, so taken (the bound's max(1, ...) is
    # of the largest eigenvalue, not 2)
    V = np.array([[0.6, 0.8], [-0.8, 0.6]])
    P = V @ np.diag([1.5e-12, 1.2]) @ V.T
    got = _lyapunov(A, _q_for(A, P), "gains", k)
    assert np.linalg.eigvalsh(got).min() > 1.2e-12
    # eigenvalues 1e-11 and 100: below 1e-12 * 100 = 1e-10, refused for them (not 1e-12 / 100)
    P = V @ np.diag([1e-11, 100.0]) @ V.T
    with pytest.raises(InputError) as err:
        _lyapunov(A, _q_for(A, P), "gains", k)
    assert "its eigenvalues are [" in str(err.value) and "residual" not in str(err.value)
    assert err.value.field == "gains"
    # a positive definite P whose relative residual is 1e-6 (a solver's wrong answer): refused for it
    P = np.array([[1.35, 0.05], [0.05, 0.11]])  # the exact P of k = [10, 5] and Q = I
    Q = np.eye(2)
    for scale, taken in ((1 + 1e-6, False), (1 + 1e-12, True)):
        with mock.patch("scipy.linalg.solve_continuous_lyapunov", return_value=P * scale):
            if taken:
                assert np.allclose(_lyapunov(A, Q, "Q", k), P, rtol=1e-11)
                continue
            with pytest.raises(InputError) as err:
                _lyapunov(A, Q, "Q", k)
        text = str(err.value)
        assert "its relative residual is 1e-06" in text and "eigenvalues" not in text and err.value.field == "Q"


def test_a_failed_or_non_finite_lyapunov_solution_is_refused_as_not_finite():
    """From the mutation rerun of control.py: a solver that raises, or returns NaN, gives the 'not finite'
    reason (not a residual of inf, nor a crash of the fill)."""
    from unittest import mock

    import scipy.linalg

    from adaptcomp.parts.control import _lyapunov

    A, k = np.array([[0.0, 1.0], [-10.0, -5.0]]), np.array([10.0, 5.0])
    for how in ({"side_effect": scipy.linalg.LinAlgError("singular")}, {"return_value": np.full((2, 2), np.nan)}):
        with mock.patch("scipy.linalg.solve_continuous_lyapunov", **how), pytest.raises(InputError) as err:
            _lyapunov(A, np.eye(2), "gains", k)
        assert "(it is not finite)" in str(err.value) and err.value.field == "gains"
