"""The speed-gradient method as a design tool: a law derived from an aim function Q and psi, and
Fradkov's four conditions checked (adaptcomp.laws.SpeedGradientDesign, adaptcomp.check_design)."""

import warnings

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

import adaptcomp as ac
from adaptcomp.cli import main
from adaptcomp.files.scenario import find, load, loads
from adaptcomp.studies.design import FAILS, HOLDS, UNDECIDED

CASE = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
SMOOTH = ac.Plant(2, ["x1", "x2"], [0.1, 0.3])  # no sign: V's rise is RK4's error alone
GAINS = ac.LinearizingControl(gains=[10.0, 5.0])
COS = ac.Reference("cos(t)")
QUADRATIC = "0.5*(h11*e1**2 + 2*h12*e1*e2 + h22*e2**2)"


def verdicts(report):
    return {c.name: c.verdict for c in report.conditions}


@pytest.mark.parametrize("gamma", [120.0, [5.0, 50.0, 500.0]], ids=["scalar", "diagonal"])
def test_the_paper_s_aim_and_psi_derive_the_shipped_sg_law_bit_for_bit(gamma):
    design = ac.laws.SpeedGradientDesign(aim="lyapunov", psi="gamma_p*grad_w", gamma=gamma)
    a = ac.simulate(CASE, GAINS, ac.laws.SpeedGradient(gamma=gamma), COS, x0=[0.5, 0.0], t_end=10)
    b = ac.simulate(CASE, GAINS, design, COS, x0=[0.5, 0.0], t_end=10)
    for name in ("x", "theta_hat", "u", "V"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert verdicts(ac.check_design(design, CASE, GAINS)) == dict.fromkeys(
        ["growth", "convexity", "attainability", "pseudo-gradientity"], HOLDS
    )


def test_the_paper_s_design_in_a_sampled_data_loop_is_sg_too():
    ctl = ac.Sampled(ts=2e-3, substeps=2)
    a = ac.simulate(CASE, GAINS, ac.laws.SpeedGradient(gamma=120), COS, x0=[0.5, 0.0], t_end=2, controller=ctl)
    b = ac.simulate(CASE, GAINS, ac.laws.SpeedGradientDesign(), COS, x0=[0.5, 0.0], t_end=2, controller=ctl)
    assert np.array_equal(a.theta_hat, b.theta_hat) and np.array_equal(a.u, b.u)


@given(h11=st.floats(-2.0, 20.0), h22=st.floats(-2.0, 5.0), h12=st.floats(-3.0, 3.0))
@example(h11=4.0, h22=1.0, h12=1.0)  # holds: the weighted aim of the shipped study
@example(h11=1.0, h22=1.0, h12=0.0)  # H = I: growth holds, attainability fails for this A
@example(h11=0.0, h22=0.0, h12=0.0)  # Q = 0
def test_symbolic_verdicts_agree_with_the_eigenvalues_and_V_does_not_rise_when_they_hold(h11, h22, h12):
    """For Q = (1/2) e^T H e, growth holds iff H > 0, attainability iff A^T H + H A < 0 (with rho = c Q);
    where every condition holds, V = Q + (1/2)(theta_tilde + psi)^T Gamma^-1 (theta_tilde + psi) does
    not rise along a run of a smooth plant beyond RK4's error (1e-9 V(0) + 1e-12)."""
    H = np.array([[h11, h12], [h12, h22]])
    law = ac.laws.SpeedGradientDesign(aim=QUADRATIC, constants={"h11": h11, "h12": h12, "h22": h22}, gamma=20.0)
    rep = ac.check_design(law, SMOOTH, GAINS, refuse=False)
    A = GAINS.A
    M = A.T @ H + H @ A
    eig_h, eig_m = np.linalg.eigvalsh(H), np.linalg.eigvalsh(M)
    margin = 1e-9 * max(1.0, np.abs(eig_h).max(), np.abs(eig_m).max())
    if abs(eig_h[0]) > margin:
        assert (rep["growth"].verdict == HOLDS) == (eig_h[0] > 0)
    if abs(eig_m[-1]) > margin:
        assert (rep["attainability"].verdict == HOLDS) == (eig_m[-1] < 0)
    assert rep["growth"].how.startswith("symbolic") and rep["attainability"].how.startswith("symbolic")
    if rep["attainability"].verdict == FAILS:  # the witness is a direction where w >= 0
        wit = rep["attainability"].witness
        assert wit["w(e, theta)"] >= 0 and np.isclose(np.linalg.norm(wit["e"]), 1.0)
    if rep.ok:
        c = float(rep["attainability"].how.split("c = ")[1].rstrip(")"))
        assert c > 0
        e = np.random.default_rng(0).standard_normal((50, 2))
        assert np.all(0.5 * np.einsum("ki,ij,kj->k", e, M, e) <= -c * 0.5 * np.einsum("ki,ij,kj->k", e, H, e) + 1e-9)
        res = ac.simulate(SMOOTH, GAINS, law, COS, x0=[0.5, 0.0], t_end=5)
        assert res.metrics()["V_max_increase"] <= 1e-9 * res.V[0] + 1e-12
        assert res.V[-1] < res.V[0]
    else:
        with pytest.raises(ac.InputError, match="sg_design: Fradkov's (growth|attainability) condition fails"):
            ac.simulate(SMOOTH, GAINS, law, COS, x0=[0.5, 0.0], t_end=1)


def test_a_psi_that_is_not_a_pseudo_gradient_is_refused_with_a_witness():
    law = ac.laws.SpeedGradientDesign(psi="-grad_w")
    rep = ac.check_design(law, CASE, GAINS, refuse=False)
    pg = rep["pseudo-gradientity"]
    assert pg.verdict == FAILS and pg.witness == {"grad_w": 1.0, "psi^T grad_w": -1.0}
    with pytest.raises(ac.InputError, match=r"pseudo-gradientity condition fails.*grad_w = 1, psi\^T grad_w = -1") as e:
        ac.simulate(CASE, GAINS, law, COS, x0=[0.5, 0.0], t_end=1)
    assert e.value.field == "psi"
    # a psi whose sign is right only on one side: found numerically when sympy cannot split it
    odd = ac.laws.SpeedGradientDesign(psi="gamma_p*grad_w*(1 + e1)")
    rep = ac.check_design(odd, CASE, GAINS, refuse=False)
    assert rep["pseudo-gradientity"].verdict == FAILS and rep["pseudo-gradientity"].witness["e"][0] < -1


def test_a_q_that_is_not_radially_unbounded_fails_growth_with_the_direction():
    rep = ac.check_design(ac.laws.SpeedGradientDesign(aim="e1**2"), CASE, GAINS, refuse=False)
    g = rep["growth"]
    assert g.verdict == FAILS and np.allclose(np.abs(g.witness["direction d"]), [0.0, 1.0])
    # not quadratic: decided on the sampling, and the direction found
    rep = ac.check_design(ac.laws.SpeedGradientDesign(aim="e1**2 + e2**2/(1 + e2**2)"), CASE, GAINS, refuse=False)
    g = rep["growth"]
    assert g.verdict == FAILS and g.how.startswith("numerical") and abs(g.witness["direction d"][1]) > 0.99
    with pytest.raises(ac.InputError, match="growth condition fails") as e:
        ac.simulate(CASE, GAINS, ac.laws.SpeedGradientDesign(aim="e1**2"), COS, x0=[0.5, 0.0], t_end=1)
    assert e.value.field == "aim"


def test_undecidable_conditions_warn_and_numerical_failures_name_a_point():
    # a time-varying Q with a Lyapunov-like shape: growth and attainability only on the sampling
    law = ac.laws.SpeedGradientDesign(aim="(1 + 0.5*exp(-t))*(0.675*e1**2 + 0.05*e1*e2 + 0.055*e2**2)")
    rep = ac.check_design(law, CASE, GAINS, refuse=False)
    assert rep["growth"].verdict == UNDECIDED and rep["attainability"].verdict == UNDECIDED
    assert "t in [0.0, 0.5" in rep["attainability"].how and "not a proof" in rep["attainability"].how
    with pytest.warns(ac.DesignWarning, match="cannot decide") as caught:
        res = ac.simulate(CASE, GAINS, law, COS, x0=[0.5, 0.0], t_end=5)
    msgs = [f"{w.category.__name__}: {w.message}" for w in caught]
    assert len(msgs) == 2 and sorted(m.split(": ")[2].split("'s ")[1] for m in msgs) == ["attainability", "growth"], (
        msgs
    )
    assert res.V[-1] < 0.05 * res.V[0]
    # the identity is no Lyapunov matrix of this A: w > 0 somewhere, and the point is given
    rep = ac.check_design(ac.laws.SpeedGradientDesign(aim="log(1 + e1**2 + e2**2)"), CASE, GAINS, refuse=False)
    at = rep["attainability"]
    assert at.verdict == FAILS and at.witness["w(e, theta, t)"] > 0 and at.witness["Q(e, t)"] > 0


def test_a_sign_shaped_psi_and_named_constants_hold_symbolically():
    for psi, consts in (("gamma_p*sign(grad_w)*abs(grad_w)**0.5", {}), ("k*tanh(grad_w/eps)", {"k": 2.0, "eps": 0.1})):
        law = ac.laws.SpeedGradientDesign(psi=psi, constants=consts)
        assert ac.check_design(law, CASE, GAINS)["pseudo-gradientity"].verdict == HOLDS
        res = ac.simulate(CASE, GAINS, law, COS, x0=[0.5, 0.0], t_end=10)
        assert np.abs(res.e[-2000:, 0]).max() < 0.05


def test_bad_designs_are_refused_where_they_are_given():
    with pytest.raises(ac.FormulaError, match=r"^the aim function Q\(e, t\) 'x1\*\*2': unknown name 'x1'"):
        ac.laws.SpeedGradientDesign(aim="x1**2")
    with pytest.raises(ac.FormulaError, match=r"^psi 'grad_w\*x1': unknown name 'x1'"):
        ac.laws.SpeedGradientDesign(psi="grad_w*x1")
    with pytest.raises(ac.InputError, match="aim must be a formula"):
        ac.laws.SpeedGradientDesign(aim=3)
    with pytest.raises(ac.InputError, match="gamma_p must be a number or a list of numbers >= 0"):
        ac.laws.SpeedGradientDesign(gamma_p=-1)
    with pytest.raises(ac.InputError, match="names e3, but the plant has order 2") as err:
        ac.simulate(CASE, GAINS, ac.laws.SpeedGradientDesign(aim="e1**2 + e2**2 + e3**2"), COS, x0=[0.5, 0], t_end=1)
    assert err.value.field == "aim"
    with pytest.raises(ac.InputError, match="check_design takes a SpeedGradientDesign"):
        ac.check_design(ac.laws.SpeedGradient(), CASE, GAINS)


def test_the_shipped_study_and_a_scenario_of_designs(tmp_path, capsys):
    sc = load(find("sg-design"))
    assert [s.law.name for s in sc.laws] == ["sg"] + ["sg_design"] * 4
    for spec in sc.laws[1:]:
        assert ac.check_design(spec.law, sc.plant, sc.control).ok
    assert main(["check", "sg-design"]) == 0
    out = capsys.readouterr().out
    assert out.count("Fradkov's conditions:") == 4 and "rho(Q) = c Q with c = 1.5359" in out
    bad = find("sg-design").read_text().replace('aim = "0.5*(4*e1**2 + 2*e1*e2 + e2**2)"', 'aim = "e1**2"', 1)
    (tmp_path / "bad.toml").write_text(bad)
    assert main(["check", str(tmp_path / "bad.toml")]) == 2
    assert "growth condition fails" in capsys.readouterr().err
    with warnings.catch_warnings():
        warnings.simplefilter("error", ac.DesignWarning)  # every shipped condition is decided symbolically
        loads(sc.to_toml()).loops()


def test_the_docstring_example_of_check_design_holds():
    import doctest

    import adaptcomp.studies.design

    assert doctest.testmod(adaptcomp.design).failed == 0


def test_a_third_order_design_and_a_sweep_over_its_constants():
    """Any n and basis: Q = (1/2) e^T H e on a third-order plant with P's own structure scaled, and a sweep
    whose axis is a constant of the aim function (numbers never recompile; a point where a condition
    fails is rejected with the reason)."""
    plant = ac.Plant(3, ["sign(x3)", "x1*x2"], [0.2, -0.5])
    control = ac.LinearizingControl(poles=[-2, -2.5, -3])
    P = control.P()
    terms = " + ".join(f"{float(P[i, j])!r}*e{i + 1}*e{j + 1}" for i in range(3) for j in range(3))
    law = ac.laws.SpeedGradientDesign(aim=f"0.5*a*({terms})", constants={"a": 2.0}, gamma=20.0)
    rep = ac.check_design(law, plant, control)
    assert rep.ok and "c = " in rep["attainability"].how
    c = float(rep["attainability"].how.split("c = ")[1].rstrip(")"))
    Qc = control.Q
    assert np.isclose(
        c,
        np.linalg.eigvalsh(np.linalg.inv(np.linalg.cholesky(P)) @ Qc @ np.linalg.inv(np.linalg.cholesky(P)).T)[0],
        rtol=1e-5,
    )  # fmt: skip  (c is printed to 6 digits)
    res = ac.simulate(plant, control, law, ac.Reference("sin(t)"), x0=[0.2, 0.0, 0.0], t_end=5)
    assert res.V[-1] < res.V[0]
    from adaptcomp.files.scenario import Scenario

    sc = Scenario.build(plant, control, {"design": law}, ac.Reference("sin(t)"), x0=[0.2, 0.0, 0.0], t_end=2.0)
    table = ac.sweep(sc, {"laws.design.constants.a": [0.5, 1.0, 2.0]}, metrics=["iae_e1", "V_max_increase"])
    assert len(table) == 3 and (table["status"] == "ok").all()
    assert table["iae_e1"].nunique() == 3  # the constant reached the law
    table = ac.sweep(sc, {"laws.design.constants.a": [-1.0, 1.0]}, metrics=["iae_e1"])
    assert table["status"].tolist()[1] == "ok"
    assert table["status"].tolist()[0].startswith("rejected: sg_design: Fradkov's growth condition fails: symbolic")


def test_what_a_design_derived_is_shown_as_derived_and_its_state_is_named():
    """`adaptcomp check` prints a law's derived quantities, V and V' from its equations: for the Lyapunov aim
    and for a user's aim (where B^T grad_e Q is dQ/de_n, here of Q = (1/2)(4 e1^2 + 2 e1 e2 + e2^2): e1 + e2)."""
    from adaptcomp.kernel.loop import assemble

    lyap = assemble(CASE, GAINS, ac.laws.SpeedGradientDesign(), COS)
    assert lyap.equations.derived == {"Q": "(1/2) e^T P e", "B^T grad_e Q": "s = B^T P e",
                                      "grad_w": "phi(x) B^T grad_e Q", "psi": "gamma_p*grad_w"}  # fmt: skip
    assert lyap.equations.V_text.startswith("(1/2) e^T P e + (1/2) (theta_tilde + psi)^T Gamma^-1")
    assert lyap.equations.Vdot == "-(1/2) e^T Q e - psi^T grad_w"
    assert lyap.state_names[2:] == ["int_grad_w1", "int_grad_w2", "int_grad_w3"]
    aim = "0.5*(4*e1**2 + 2*e1*e2 + e2**2)"
    mine = assemble(CASE, GAINS, ac.laws.SpeedGradientDesign(aim=aim), COS).equations
    assert mine.derived["Q"] == aim and str(mine.derived["B^T grad_e Q"]) == "e1 + e2"
    assert mine.derived["grad_w"] == "phi(x) B^T grad_e Q" and mine.derived["psi"] == "gamma_p*grad_w"
    assert mine.V_text.startswith(aim + " + (1/2) (theta_tilde + psi)") and mine.Vdot.startswith("-rho(Q) - psi^T")


def test_a_designs_conditions_report_a_failure_without_refusing_it():
    """law.conditions (what `adaptcomp check` prints) reports; only the assembly refuses a failing design."""
    law = ac.laws.SpeedGradientDesign(aim="0.5*(e1**2 + e2**2)")  # H = I: attainability fails for this A
    rep = law.conditions(CASE, GAINS)
    assert verdicts(rep)["attainability"] == FAILS
    with pytest.raises(ac.InputError, match="attainability"):
        ac.simulate(CASE, GAINS, law, COS, x0=[0.5, 0.0], t_end=1)


def test_a_design_gain_of_the_wrong_size_is_refused_by_name():
    with pytest.raises(ac.InputError, match="gamma has 2 diagonal values but the basis has 3 functions") as err:
        ac.simulate(CASE, GAINS, ac.laws.SpeedGradientDesign(gamma=[1, 2]), COS, x0=[0.5, 0.0], t_end=1)
    assert err.value.field == "gamma"


@pytest.mark.parametrize(("kw", "field", "says"), [
    (dict(aim=3), "aim", "aim must be a formula (text), got 3"),
    (dict(psi=["grad_w"]), "psi", "psi must be a formula (text), got ['grad_w']"),
    (dict(gamma=-1.0), "gamma", "gamma must be > 0"),
    (dict(gamma_p="a"), "gamma_p", "gamma_p must be a number or a list, got 'a'"),
    (dict(gamma_p=[[1.0, 2.0], [2.0, 1.0]]), "gamma_p", "gamma_p must be a number or a list of numbers >= 0, got "
                                                         "[[1.0, 2.0], [2.0, 1.0]]"),
    (dict(gamma_p=[1.0, float("nan")]), "gamma_p", "got [1.0, nan]"),
    (dict(constants={"k": "x"}), "constants.k", "constants.k"),
    (dict(constants={"t": 1.0}), "constants", "'t'"),
    (dict(constants={"e1": 1.0}), "constants", "'e1'"),
    (dict(constants={"e12": 1.0}), "constants", "'e12'"),  # the last of MAX_N = 12
    (dict(constants={"grad_w": 1.0}), "constants", "'grad_w'"),
])  # fmt: skip
def test_each_bad_setting_of_a_design_is_refused_by_its_field(kw, field, says):
    with pytest.raises(ac.InputError) as err:
        ac.laws.SpeedGradientDesign(**kw)
    assert says in str(err.value) and (err.value.field or "").startswith(field), (str(err.value), err.value.field)


def test_a_design_takes_what_its_settings_allow():
    """gamma_p = 0 (psi = 0: a pure integral law), one gamma_p per parameter, a psi naming e_n, no e named at
    all; and a gamma_p of the wrong size is refused by name when the basis is known."""
    ctl = dict(x0=[0.5, 0.0], t_end=1.0)
    zero = ac.simulate(CASE, GAINS, ac.laws.SpeedGradientDesign(gamma_p=0.0), COS, **ctl)
    grad = ac.simulate(CASE, GAINS, ac.laws.Gradient(gamma=120.0), COS, **ctl)
    assert np.allclose(zero.theta_hat, grad.theta_hat, rtol=1e-12, atol=1e-14)
    each = ac.simulate(CASE, GAINS, ac.laws.SpeedGradientDesign(gamma_p=[1.0, 2.0, 3.0]), COS, **ctl)
    assert each.status == "ok" and not np.array_equal(each.theta_hat, zero.theta_hat)
    ac.laws.SpeedGradientDesign(aim="0.5*(4*e1**2 + 2*e1*e2 + e2**2)", psi="gamma_p*grad_w*(1 + e2**2)")
    ac.laws.SpeedGradientDesign(aim="lyapunov", psi="gamma_p*grad_w + 0*t")
    with pytest.raises(ac.InputError, match="gamma_p has 2 values but the basis has 3 functions") as err:
        ac.simulate(CASE, GAINS, ac.laws.SpeedGradientDesign(gamma_p=[1.0, 2.0]), COS, **ctl)
    assert err.value.field == "gamma_p"


def test_a_refused_design_carries_every_verdict_and_its_report():
    """Issue 30: the error listed only the first failing condition and the rest of the report was lost."""
    law = ac.laws.SpeedGradientDesign(aim="-(e1**2 + e2**2)", psi="-gamma_p*grad_w")
    with pytest.raises(ac.DesignError) as err:
        ac.check_design(law, CASE, GAINS)
    e = err.value
    assert isinstance(e, ac.InputError) and e.field == "aim"
    assert verdicts(e.report) == {"growth": FAILS, "convexity": HOLDS, "attainability": FAILS,
                                  "pseudo-gradientity": FAILS}  # fmt: skip
    text = str(e)
    assert text.endswith("(the four conditions: growth fails, convexity holds, attainability fails, "
                         "pseudo-gradientity fails)")  # fmt: skip
    # each failing condition with its witness: H = -2 I, A^T H + H A has the eigenvalue 30.59, psi grad_w = -1
    assert (
        "growth condition fails: symbolic: Q = (1/2) e^T H e with H not positive definite, eigenvalues [-2, -2]" in text
    )
    assert "attainability condition fails" in text and "30.59" in text
    assert "pseudo-gradientity condition fails" in text and "psi^T grad_w = -1" in text
    # the same report as refuse=False gives, and the run refuses with it too
    assert [str(c) for c in e.report.conditions] == [
        str(c) for c in ac.check_design(law, CASE, GAINS, refuse=False).conditions
    ]
    with pytest.raises(ac.DesignError) as run_err:
        ac.simulate(CASE, GAINS, law, COS, x0=[0.5, 0.0], t_end=1)
    assert verdicts(run_err.value.report) == verdicts(e.report)


def test_check_design_documents_refuse_false():
    doc = ac.check_design.__doc__
    assert "False: never raise for a verdict, return the report whatever it says" in doc
    assert "DesignError" in doc and "all four verdicts" in doc
