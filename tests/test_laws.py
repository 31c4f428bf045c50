import re

import numpy as np
import pytest
import sympy as sp

import adaptcomp as ac
from adaptcomp.errors import DerivationError, FormulaError, InputError
from adaptcomp.expr import state_symbols
from adaptcomp.kernel.loop import assemble
from adaptcomp.laws.huang import huang_g


def test_huang_g_for_the_case_study(case):
    x1, x2 = state_symbols(2)
    assert huang_g(sp.Integer(1), case["plant"].phi, [x1, x2]) == [sp.Abs(x2), x1 * x2, x2**2 / 2]
    loop = assemble(case["plant"], case["control"], ac.laws.Huang(q="1"), case["reference"])
    derived = loop.equations.derived
    assert [derived[f"g{i}(x)"] for i in (1, 2, 3)] == [sp.Abs(x2), x1 * x2, x2**2 / 2]


def test_huang_g_derivative_is_q_phi_for_another_q():
    plant = ac.Plant(order=2, basis=["sign(x2)", "x1*x2", "abs(x2)"], theta=[1, 1, 1])
    law = ac.laws.Huang(q="a + x1**2", constants={"a": 2})
    loop = assemble(plant, ac.LinearizingControl(gains=[10, 5]), law, ac.Reference("cos(t)"))
    x1, x2 = state_symbols(2)
    a = sp.Symbol("a")
    assert loop.equations.derived["q(x)"] == a + x1**2
    for i, phi in enumerate([sp.sign(x2), x1 * x2, sp.Abs(x2)]):
        g = loop.equations.derived[f"g{i + 1}(x)"]
        d = sp.diff(g, x2) - (a + x1**2) * phi
        for v in (-1.3, -0.2, 0.4, 2.0):  # away from the kink at x2 = 0
            assert abs(float(d.subs({x1: 0.7, x2: v, a: 2.0}))) < 1e-12


def test_huang_without_closed_form_is_a_clear_error():
    plant = ac.Plant(order=2, basis=["sin(x2**3)*log(x2 + 2)**x2"], theta=[1])
    msg = r"g1 = integral from 0 to x2 of q\*phi1 = log\(x2 \+ 2\)\*\*x2\*sin\(x2\*\*3\) dx2 has no closed form"
    with pytest.raises(DerivationError, match=msg) as err:
        assemble(plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.Huang(), ac.Reference("cos(t)"))
    assert err.value.field == "q"


def test_huang_q_must_be_positive(case):
    with pytest.raises(InputError, match="huang gain q must be > 0 .*, got q = -1$"):
        assemble(case["plant"], case["control"], ac.laws.Huang(q="-1"), case["reference"])
    with pytest.raises(InputError, match=r"huang gain q\(x\) = 'x1' must be > 0 for every x"):
        assemble(case["plant"], case["control"], ac.laws.Huang(q="x1"), case["reference"])
    with pytest.raises(FormulaError, match="unknown name 'y'"):
        ac.laws.Huang(q="y + 1")


@pytest.mark.parametrize("cls", [ac.laws.SpeedGradient, ac.laws.Gradient])
def test_gamma_is_validated_where_it_is_given(cls, case):
    with pytest.raises(InputError, match="gamma must be > 0, got -1.0"):
        cls(gamma=-1)
    with pytest.raises(InputError, match=r"gamma must have every diagonal value > 0, got \[1.0, 0.0, 2.0\]"):
        cls(gamma=[1, 0, 2])
    with pytest.raises(InputError, match="gamma must be positive definite; its eigenvalues are"):
        cls(gamma=[[1, 2], [2, 1]])
    with pytest.raises(InputError, match="gamma must be a number, a list or a matrix, got 'big'"):
        cls(gamma="big")
    with pytest.raises(InputError, match="gamma has 2 diagonal values but the basis has 3 functions"):
        assemble(case["plant"], case["control"], cls(gamma=[1, 2]), case["reference"])
    with pytest.raises(InputError, match="theta_hat0 has 2 values but the basis has 3 functions"):
        assemble(case["plant"], case["control"], cls(theta_hat0=[0, 0]), case["reference"])


def test_sg_gamma_p_may_be_zero_but_not_negative():
    ac.laws.SpeedGradient(gamma_p=0)
    with pytest.raises(InputError, match="gamma_p must be >= 0, got -0.5"):
        ac.laws.SpeedGradient(gamma_p=-0.5)


def test_unknown_law_name():
    with pytest.raises(
        InputError, match="unknown law 'sgd'; the laws are: friedland_park, gradient, huang, liao_chien, none, sg"
    ):
        ac.laws.make("sgd")


def test_changing_numbers_reuses_the_compiled_kernel(case, monkeypatch):
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "numba")  # numba's signatures are counted below
    law1, law2 = ac.laws.SpeedGradient(gamma=120), ac.laws.SpeedGradient(gamma=[1, 2, 3], theta_hat0=[1, 1, 1])
    r1 = ac.simulate(case["plant"], case["control"], law1, case["reference"], x0=case["x0"], t_end=1, dt=1e-3)
    r2 = ac.simulate(
        case["plant"].with_theta([1, 2, 3]),
        ac.LinearizingControl(poles=[-4, -4]),
        law2,
        case["reference"],
        x0=[0, 1],
        t_end=1,
        dt=1e-3,
    )
    assert r1.info["kernel"] == r2.info["kernel"]
    assert not np.allclose(r1.x, r2.x)
    from adaptcomp.kernel.engine import kernel
    from adaptcomp.kernel.loop import assemble as asm

    k = kernel(asm(case["plant"], case["control"], law1, case["reference"]))
    assert len(k.module.run.signatures) == 1  # compiled once, for one signature


def test_a_law_shows_its_settings_as_given():
    assert repr(ac.laws.SpeedGradient(gamma=120)) == "SpeedGradient(gamma=120, gamma_p=1.0)"
    assert (
        repr(ac.laws.Huang(q="1 + x1**2", theta_hat0=[1, 2]))
        == "Huang(q='1 + x1**2', constants={}, theta_hat0=[1.0, 2.0])"
    )
    assert repr(ac.laws.NoCompensation()) == "NoCompensation()"


def test_liao_chien_decay_rate_is_the_smaller_of_its_two_bounds():
    control = ac.LinearizingControl(gains=[10, 5])
    lyap = 1 / np.linalg.eigvalsh(control.P()).max()  # lambda_min(Q) / lambda_max(P), Q = I
    assert ac.laws.LiaoChien(k_min=0.1).decay_rate(control) == pytest.approx(0.2, rel=1e-15)  # 2 K_min
    assert ac.laws.LiaoChien(k_min=0.9).decay_rate(control) == pytest.approx(lyap, rel=1e-15)
    q2 = ac.LinearizingControl(gains=[10, 5], Q=np.diag([3.0, 2.0]))
    assert ac.laws.LiaoChien(k_min=5).decay_rate(q2) == pytest.approx(2.0 / np.linalg.eigvalsh(q2.P()).max())


@pytest.mark.parametrize(
    "q, verdict",
    [
        ("x1**2 + x2**2 - 1e-6", "at x = [0.0, 0.0] it is -1e-06"),  # negative at the origin only
        ("1 - x1**2/1e6", "at x = [1000.0, 0.0] it is 0"),  # zero far out, found on the axes
        ("exp(x2**3)", None),  # positive, decided by sympy although doubles underflow at x2 = -10
        ("exp(-x1**2)*cos(x2)**2 + exp(-x1**4)", None),  # doubles give 0.0 at x1 = 1000: checked exactly
    ],
)
def test_huang_q_is_checked_where_it_matters_without_false_refusals(q, verdict):
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    law = ac.laws.Huang(q=q)
    if verdict is None:
        law.check_plant(plant)
        return
    with pytest.raises(InputError, match=re.escape(verdict)) as err:
        law.check_plant(plant)
    assert err.value.field == "q"


def test_huang_q_is_checked_at_x0():
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    law = ac.laws.Huang(q="(x1 - 0.75)**2")
    law.check_plant(plant)  # zero only on the line x1 = 0.75, which no sampled point hits
    with pytest.raises(InputError, match=re.escape("at x0 = [0.75, 0.0] it is 0")):
        ac.simulate(plant, ac.LinearizingControl(gains=[10, 5]), law, ac.Reference("cos(t)"), x0=[0.75, 0.0],
                    t_end=0.1)  # fmt: skip


def test_huang_q_negative_only_where_the_random_points_look_is_found():
    """No axis or grid point sees this dip: only the random points of [-10, 10]^2 do."""
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    law = ac.laws.Huang(q="1 + x1**2 + x2**2 - 1000*exp(-4*((x1 - 3.2)**2 + (x2 + 9.7)**2))")
    with pytest.raises(InputError, match=r"at x = \[3\.1\d*, -9\.7\d*\] it is -8\d\d") as err:
        law.check_plant(plant)
    assert err.value.field == "q"


def test_huang_q_that_underflows_is_checked_exactly_and_accepted():
    """sympy cannot decide these; doubles give 0.0 at x2 = -10 (exp(-1000)); the exact value is > 0."""
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    for q in ("exp(x2**3)*(2 + sin(x1))", "exp(x2**3)*(1.5 + cos(x1*x2))"):
        law = ac.laws.Huang(q=q)
        law.check_plant(plant)
        law.check_initial(plant, np.array([0.3, -40.0]))  # q(x0) = e^-64000 (2 + sin 0.3): tiny, not zero


def test_huang_q_at_x0_uses_its_constants():
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    law = ac.laws.Huang(q="a*(x1 - 0.75)**2", constants={"a": 2.0})
    with pytest.raises(InputError, match=re.escape("at x0 = [0.75, 0.0] it is 0")):
        law.check_initial(plant, np.array([0.75, 0.0]))
    law.check_initial(plant, np.array([0.5, 0.0]))  # 2 * 0.0625 > 0


LEVELS = [0.0, 1e-6, 1e-3, 0.1, 0.5, 1.0, 2.0, 10.0, 100.0, 1e3]
AXIS_POINTS = [(v, 0.0) for v in LEVELS + [-v for v in LEVELS[1:]]] + [(0.0, -1e3), (0.0, 0.1)]


@pytest.mark.parametrize("point", AXIS_POINTS + [(0.5, -2.0), (-0.1, 1e3)], ids=str)
def test_huang_q_is_checked_at_every_point_of_its_axes_and_grid(point):
    """_points: q is checked at the origin, on each axis at 0, +-1e-6, +-1e-3, +-0.1, +-0.5, +-1, +-2, +-10,
    +-100 and +-1e3, and on the grid of those levels (every level for n <= 2). This q is negative only within
    1e-10 of the point, which no random point comes near."""
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    a, b = point
    law = ac.laws.Huang(q=f"(x1 - ({a!r}))**2 + (x2 - ({b!r}))**2 - 1e-20")
    with pytest.raises(InputError, match=re.escape(f"at x = {[float(f'{a:.6g}'), float(f'{b:.6g}')]} it is -1e-20")):
        law.check_plant(plant)


def test_huang_q_on_a_third_order_plant_is_checked_on_a_coarser_grid():
    """For n = 3 the grid takes every third level: 0, 0.1, 2, 1e3, -0.1, -2, -1e3 in each coordinate."""
    plant = ac.Plant(3, ["x1"], [0.1])
    for point, found in [((2.0, -0.1, 1e3), True), ((0.5, -2.0, 0.1), False)]:  # (0.5, ...) is not on that grid
        q = "(x1 - {!r})**2 + (x2 - ({!r}))**2 + (x3 - {!r})**2 - 1e-20".format(*point)
        law = ac.laws.Huang(q=q)
        if found:
            with pytest.raises(InputError, match=re.escape(f"at x = {list(point)} it is -1e-20")):
                law.check_plant(plant)
        else:
            law.check_plant(plant)


def test_huang_q_below_one_with_a_dip_only_random_points_see_is_found():
    """Every point where doubles say q <= 0 is checked exactly (200 at most): q is in (0, 0.9] wherever it
    is positive, and negative only for |x1 - 5| < 0.64, which only random points reach."""
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    law = ac.laws.Huang(q="0.9 - 1.35*exp(-(x1 - 5)**2)")
    with pytest.raises(InputError, match=r"at x = \[(4\.[4-9]|5\.[0-6])\d*, -?\d\.?\d*\] it is -0\.") as err:
        law.check_plant(plant)
    assert err.value.field == "q"


def test_huang_q_that_doubles_cannot_evaluate_is_checked_exactly_at_every_point(monkeypatch):
    """When numpy cannot evaluate q (a function it lacks), every point goes to the exact check."""
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    lambdify = sp.lambdify

    def without_numpy(args, expr, modules=None, **kw):
        if modules == "numpy":
            return lambda *a: (_ for _ in ()).throw(NameError("name 'f' is not defined"))
        return lambdify(args, expr, modules=modules, **kw)

    monkeypatch.setattr(sp, "lambdify", without_numpy)
    ac.laws.Huang(q="2 + sin(x1)*cos(x2)").check_plant(plant)  # > 0 at the 200 points it checks
    with pytest.raises(InputError, match=re.escape("at x = [-0.1, 0.0] it is -0.05")):
        ac.laws.Huang(q="x1 + 0.05").check_plant(plant)  # the 13th point: every point is a suspect


def test_huang_q_messages_say_the_value_real_complex_or_not_finite():
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    for q, shown in [("-2", "-2"), ("0", "0")]:  # a constant that is not real is refused by the parser
        with pytest.raises(InputError, match=re.escape(f"got q = {shown}") + "$") as err:
            ac.laws.Huang(q=q).check_plant(plant)
        assert err.value.field == "q"
    with pytest.raises(InputError, match=re.escape("at x = [0.0, 0.0] it is not finite") + "$"):
        ac.laws.Huang(q="1 - 1/x1**2").check_plant(plant)  # -inf in doubles, complex infinity exactly
    with pytest.raises(InputError, match=re.escape("at x = [0.0, 0.0] it is 0+1j (not real)") + "$"):
        ac.laws.Huang(q="sqrt(x1 - 1)").check_plant(plant)


def test_huang_q_that_is_not_a_formula_is_named_and_a_first_order_plant_frees_the_name_x2():
    with pytest.raises(InputError, match=re.escape("q must be a formula such as '1' or '1 + x1**2', got [1]")) as err:
        ac.laws.Huang(q=[1])
    assert err.value.field == "q"
    with pytest.raises(FormulaError, match="x1") as err:
        ac.laws.Huang(q="x1 + 1", constants={"x1": 1.0})  # a constant may not take a state's name
    assert err.value.field == "constants.x1"
    for q in ("x2 + x1**2", "1 + x2**2"):  # q names no state beyond x1, or none: x2 may be a constant
        law = ac.laws.Huang(q=q, constants={"x2": 2.0})
        law.check_plant(ac.Plant(1, ["x1"], [0.5]))
        with pytest.raises(InputError, match="x2"):
            law.check_plant(ac.Plant(2, ["x1"], [0.5]))  # but not on a plant that has a state x2


def test_huang_s_constants_reach_the_kernel_as_their_numbers():
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    run = dict(x0=[0.5, 0.2], t_end=1.0, dt=1e-3)
    a = ac.simulate(plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.Huang(q="a*(1 + x1**2)", constants={"a": 2.0}),
                    ac.Reference("cos(t)"), **run)  # fmt: skip
    b = ac.simulate(plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.Huang(q="2*(1 + x1**2)"),
                    ac.Reference("cos(t)"), **run)  # fmt: skip
    assert np.allclose(a.theta_hat, b.theta_hat, rtol=0, atol=1e-12) and np.allclose(a.x, b.x, rtol=0, atol=1e-12)


def test_huang_q_at_x0_is_checked_exactly_where_doubles_overflow_or_divide_by_zero():
    """q(x0) in doubles raises (exp(800) overflows; 1/0): the exact value decides, and says so."""
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    law = ac.laws.Huang(q="exp(x1)*(2 + sin(x2))")
    law.check_initial(plant, np.array([800.0, 0.3]))  # e^800 (2 + sin 0.3) > 0: accepted
    law = ac.laws.Huang(q="1 + 1/(x1 - 0.75)**2")
    law.check_plant(plant)
    with pytest.raises(
        InputError,
        match=re.escape(
            "huang gain q(x) = '1 + 1/(x1 - 0.75)**2' must be > 0 (condition "
            "(18)); at x0 = [0.75, 0.0] it is not finite"
        )
        + "$",
    ) as err:
        law.check_initial(plant, np.array([0.75, 0.0]))
    assert err.value.field == "q"
    law.check_initial(plant, np.array([0.5, 0.0]))  # 1 + 16 > 0


def test_huang_g_of_sign_and_abs_is_written_with_sign_and_abs():
    """_fold_sign: sympy integrates sign and |.| piecewise; g is written back as sign(x) b or |x| q (the same
    function, in the form the derived signals show and the kernel computes), and only an odd split at 0 or two
    equal pieces are folded."""
    from adaptcomp.laws.huang import _fold_sign

    x, y = sp.Symbol("x", real=True), sp.Symbol("y", real=True)
    cases = [
        (sp.Piecewise((-x, x < 0), (x, True)), sp.Abs(x)),
        (sp.Piecewise((-x, x <= 0), (x, True)), sp.Abs(x)),
        (sp.Piecewise((-x * y, x < 0), (x * y, True)), y * sp.Abs(x)),
        (sp.Piecewise((-(x + y), x < 0), (x + y, True)), sp.sign(x) * x + sp.sign(x) * y),  # x + y: not x q
        (sp.Piecewise((-sp.cos(y), x < 0), (sp.cos(y), True)), sp.sign(x) * sp.cos(y)),  # not a polynomial in x
        (sp.Piecewise((x * (x + 1), x < 0), (x**2 + x, True)), x**2 + x),  # two equal pieces, written apart
        (sp.Piecewise((sp.sin(y) ** 2 + sp.cos(y) ** 2, x < 0), (1, True)), sp.Integer(1)),  # equal: simplify says
        (sp.Piecewise((x + 1, x < 0), (x, True)), None),  # neither: kept
        (sp.Piecewise((-x, x < 1), (x, True)), None),  # split elsewhere than at 0: kept
        (sp.Piecewise((-x, y < 0), (x, True)), None),  # split on another variable: kept
        (sp.Piecewise((-x, x < 0), (x, x > 0), (0, True)), None),  # three pieces: kept
    ]
    for pw, folded in cases:
        out = _fold_sign(pw, x)
        assert out == (pw if folded is None else sp.expand(folded)), pw
        for xv, yv in [(-1.5, 0.7), (2.0, -0.3), (0.25, 2.0)]:  # the same function, folded or not
            assert float(out.subs({x: xv, y: yv})) == pytest.approx(float(pw.subs({x: xv, y: yv})), abs=1e-14)
    assert _fold_sign(x * (y + 1), x) == x * (y + 1)  # no Piecewise: as it is, not expanded


def test_huang_on_a_third_order_plant_uses_the_drift_of_every_state():
    """g1 = x1 x3^2 / 2 depends on x1, so z' needs dg/dx1 * x2 (the chain x1' = x2): V does not rise."""
    plant = ac.Plant(3, ["x1*x3", "x2"], [0.4, 0.2])
    res = ac.simulate(plant, ac.LinearizingControl(poles=[-2, -3, -4]), ac.laws.Huang(), ac.Reference("sin(t)"),
                      x0=[0.3, 0.0, 0.0], t_end=10.0)  # fmt: skip
    assert res.status == "ok"
    assert res.metrics()["V_max_increase"] < 1e-9  # smooth: only the integration error is left


def test_the_speed_gradient_law_without_its_proportional_term_is_the_gradient_law(case):
    """Gamma_P = 0 (positive semi-definite, allowed) leaves theta_hat = theta_hat0 - Gamma int phi s."""
    args = dict(plant=case["plant"], control=case["control"], reference=case["reference"], x0=case["x0"], t_end=5.0)
    sg = ac.simulate(law=ac.laws.SpeedGradient(gamma=40.0, gamma_p=0.0), **args)
    gr = ac.simulate(law=ac.laws.Gradient(gamma=40.0), **args)
    assert np.max(np.abs(sg.theta_hat - gr.theta_hat)) < 1e-9 and np.max(np.abs(sg.x - gr.x)) < 1e-9


def test_a_laws_named_signals_are_declared_once_each():
    """LawContext.signal: each name once (asked again, the same symbol), in the order first asked."""
    import sympy as sp

    from adaptcomp.laws.base import LawContext

    x = list(sp.symbols("x1 x2", real=True))
    ctx = LawContext(n=2, r=1, t=sp.Symbol("t", real=True), x=x, xd=x, e=x, s=x[0], phi=[x[1]], phi_expr=[x[1]],
                     u=sp.Symbol("u", real=True), theta_hat=[x[0]], theta=[x[1]], P=sp.eye(2))  # fmt: skip
    a = ctx.signal("a", x[0] ** 2)
    b = ctx.signal("b", x[1] + 1)
    assert ctx.signal("a", x[0] ** 2) == a
    assert ctx.signals == [(a, x[0] ** 2), (b, x[1] + 1)]
    from adaptcomp.errors import ContractError

    with pytest.raises(ContractError, match="the law asked for parameter 'gamma', which its parameters"):
        ctx.param("gamma")  # a law's own bug: a parameter its parameters() does not return


def test_a_full_two_by_two_gain_that_is_diagonal_gives_the_diagonal_gains_run():
    """Each entry of a full gain matrix has its own symbol: with two functions, Gamma = [[2, 0], [0, 1]] given as
    a matrix is the run of gamma = [2, 1] (to rounding: the full path multiplies by the zeros)."""
    plant = ac.Plant(2, ["x1", "x2"], [0.1, 0.3])
    ctl, ref = ac.LinearizingControl(gains=[10.0, 5.0]), ac.Reference("cos(t)")
    full = ac.simulate(plant, ctl, ac.laws.SpeedGradient(gamma=[[2.0, 0.0], [0.0, 1.0]]), ref, x0=[0.5, 0], t_end=2)
    diag = ac.simulate(plant, ctl, ac.laws.SpeedGradient(gamma=[2.0, 1.0]), ref, x0=[0.5, 0], t_end=2)
    assert np.allclose(full.theta_hat, diag.theta_hat, rtol=1e-12, atol=1e-14)
    mixed = ac.simulate(plant, ctl, ac.laws.SpeedGradient(gamma=[[2.0, 0.5], [0.5, 1.0]]), ref, x0=[0.5, 0], t_end=2)
    assert not np.allclose(mixed.theta_hat, diag.theta_hat, rtol=1e-3)
