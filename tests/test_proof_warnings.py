"""Laws that warn where their proof does not hold (issue 30, section 3).

Huang's V' = -e^T Q e - 2 q (phi^T theta_tilde)^2 needs every g_i continuously differentiable in
x1..x_{n-1}. The basis sign(x2) on a third-order plant gives g1 = x3 sign(x2), discontinuous across
x2 = 0: the check and the run warn, and the run shows V jumping up there. The paper's case
(n = 2, sign(x2) switches only in x_n) does not warn.
"""

import warnings

import numpy as np
import pytest
import sympy as sp

import adaptcomp as ac
from adaptcomp.cli import main
from adaptcomp.laws.proof import ProofWarning, nonsmooth

THIRD = ac.Plant(order=3, basis=["sign(x2)"], theta=[0.3])
PAPER = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
GAP = "g1 is discontinuous in x2 at x2 = 0"


def run(plant, q="1"):
    k = [6, 11, 6] if plant.n == 3 else [10, 5]
    return ac.simulate(plant, ac.LinearizingControl(gains=k), ac.laws.Huang(q=q), ac.Reference("cos(t)"),
                       x0=[0.5] + [0.0] * (plant.n - 1), t_end=10, dt=1e-3)  # fmt: skip


def test_nonsmooth_finds_jumps_and_kinks_in_the_given_states_only():
    x1, x2, x3, xi = sp.symbols("x1 x2 x3 xi", real=True)
    assert [str(g) for g in nonsmooth(x3 * sp.sign(x2), [x1, x2], "g1")] == [GAP]
    assert [str(g) for g in nonsmooth(x1 * sp.Abs(x2), [x1, x2], "g2")] == [
        "g2 is not continuously differentiable in x2 at x2 = 0"
    ]
    assert [str(g) for g in nonsmooth(x2 * sp.floor(x1), [x1], "g1")] == [
        "g1 is discontinuous in x1 at every integer value of x1"
    ]
    assert nonsmooth(sp.Abs(x2) + x1 * x2 + x2**2 / 2, [x1], "g1") == []  # the paper's g: switches in x_n only
    # sympy's removable Eq branch of int_0^x2 cos(x1 xi) dxi = sin(x1 x2)/x1 is no discontinuity
    assert nonsmooth(sp.integrate(sp.cos(x1 * xi), (xi, 0, x2)), [x1], "g1") == []


def test_the_third_order_sign_x2_case_warns_at_a_run_and_V_jumps_up():
    with pytest.warns(ProofWarning) as caught:
        res = run(THIRD)
    text = str(caught[0].message)
    assert GAP in text and "holds where every g_i is continuously differentiable in x1, x2" in text
    # the warning is justified: V rises in one step of 1 ms by more than 4 (measured 4.31), where on the
    # paper's case its largest one-step rise is 5e-5 (RK4's error at the switchings of x2)
    assert np.max(np.diff(res.V)) > 4.0
    with pytest.warns(ProofWarning):
        res10 = run(THIRD, q="10")
    assert np.max(np.diff(res10.V)) > 400.0  # measured 421.8


def test_the_paper_case_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error", ProofWarning)
        res = run(PAPER)
    assert np.max(np.diff(res.V)) < 1e-4
    assert ac.laws.Huang().caveats(PAPER) == []


def test_check_prints_V_prime_with_its_condition_and_the_warning(tmp_path, capsys):
    path = tmp_path / "third.toml"
    path.write_text(
        '[plant]\norder = 3\nbasis = ["sign(x2)"]\ntheta = [0.3]\nx0 = [0.5, 0.0, 0.0]\n[reference]\n'
        'x1d = "cos(t)"\n[control]\ngains = [6.0, 11.0, 6.0]\n[simulation]\nt_end = 1.0\n[[laws]]\nlaw = "huang"\n'
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", ProofWarning)  # printed, not raised as a Python warning
        assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "g1(x) = Piecewise((x3, x2 > 0), (-x3, x2 < 0), (0, True))" in out  # x3 sign(x2)
    assert ("V' = -e^T Q e - 2 q (phi^T theta_tilde)^2  (holds where every g_i is continuously differentiable "
            f"in x1, x2; {GAP})") in out  # fmt: skip
    assert f"warning: huang: V' = -e^T Q e - 2 q (phi^T theta_tilde)^2 holds where every g_i is continuously " \
           f"differentiable in x1, x2; {GAP}: theta_hat = z - g(x) jumps" in out  # fmt: skip


def test_check_of_the_paper_prints_the_condition_and_no_warning(capsys):
    from adaptcomp.files.scenario import packaged

    assert main(["check", str(packaged("yoo-yang-2005"))]) == 0
    out = capsys.readouterr().out
    assert "V' = -e^T Q e - 2 q (phi^T theta_tilde)^2  (holds where every g_i is continuously differentiable in x1)" \
        in out  # fmt: skip
    assert "discontinuous" not in out and "warning: huang" not in out
