"""Adaptation on and off: what the mutation run of kernel/gate.py and parts/adaptation.py found untested.

- the law's own state stands still to the bit while frozen (a leakage term included), not only theta_hat,
  and the flag f is 1 while adapting (from f(0)) and 0 while frozen;
- the gate's states leave a reference model's derivatives in place; ClosedLoop.law_rates of a gated loop;
- a law whose seat has the wrong number of states is refused, naming the field;
- the schedule: its repr (a result's provenance), as_value, its condition (a formula, windows not starting at
  0, a switch beside a schedule), no gate for None or an always-on Adaptation, and the windows' edges
  (t_on == t_off refused, a window starting where the one before it ends accepted) with exact messages.
"""

import math

import numpy as np
import pytest
import sympy as sp

import adaptcomp as ac
from adaptcomp.errors import InputError
from adaptcomp.expr import TIME
from adaptcomp.kernel.loop import assemble
from adaptcomp.parts.adaptation import Adaptation, adaptation_of
from adaptcomp.parts.realism import Realism
from adaptcomp.parts.reference_model import ReferenceModel

CASE = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
K = ac.LinearizingControl(gains=[10, 5])
COS = ac.Reference("cos(t)")
OFF, ON = 2.0, 3.5  # frozen in [OFF, ON)
WINDOWS = [(0.0, OFF), (ON, math.inf)]
KW = dict(x0=[0.5, 0.0], t_end=4.0, dt=1e-3)


def _frozen(T):
    return (T >= OFF - 1e-9) & (T < ON - 1e-9)


# -- kernel/gate.py ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kw", [{}, {"controller": ac.Sampled(ts=1e-3, substeps=1)}], ids=["continuous", "sampled"])
def test_huang_s_own_state_stands_still_while_frozen_though_its_seat_moves_with_y(kw):
    """Huang's seat h + g(y) moves with y: the state is re-seated only at the resume, not at every frozen step."""
    res = ac.simulate(CASE, K, ac.laws.Huang(q="1"), COS, adapt=WINDOWS, **KW, **kw)
    frozen = _frozen(res.time)
    z = res.z[frozen, :3]
    assert frozen.sum() > 1000
    assert np.all(z == z[0])  # to the bit, over the whole freeze
    assert np.all(res.z[frozen, -1] == 0.0) and np.all(res.z[res.time < OFF - 1e-9, -1] == 1.0)  # f, from f(0) = 1
    never = ac.simulate(CASE, K, ac.laws.Huang(q="1"), COS, adapt=False, **KW, **kw)
    assert np.all(never.z[:, :3] == never.z[0, :3])  # never adapting: z(0) = theta_hat0 + g(x0) throughout
    assert np.all(never.theta_hat == 0.0)


def test_a_leaky_law_s_state_stands_still_while_frozen():
    """sigma-modification: its leakage term (dz_extra) is gated too, 0 while frozen."""
    res = ac.simulate(CASE, K, ac.laws.Gradient(gamma=5.0, sigma=0.5), COS, adapt=WINDOWS, **KW)
    frozen = _frozen(res.time)
    z = res.z[frozen, :3]
    assert np.all(z == z[0])  # to the bit: z' = 0 and the leakage 0
    assert np.all(res.theta_hat[frozen] == res.theta_hat[frozen][0])
    assert np.all(np.abs(z[0]) > 1e-3)  # it had adapted: a leakage sigma z would move it


def test_a_gate_always_on_changes_no_number_with_a_reference_model_s_states_after_the_law_s():
    """The gate's states sit between the law's and the reference model's: every derivative stays in its place."""
    ref = ReferenceModel("1", poles=[-5.0, -6.0], xd0=[0.0, 0.0])
    kw = dict(x0=[0.5, 0.0], t_end=2.0, dt=1e-3)
    free = ac.simulate(CASE, K, ac.laws.Huang(q="1"), ref, **kw)
    always = ac.simulate(CASE, K, ac.laws.Huang(q="1"), ref, adapt=[(0.0, math.inf)], **kw)
    assert np.array_equal(always.xd, free.xd) and np.array_equal(always.x, free.x)
    assert np.array_equal(always.theta_hat, free.theta_hat)
    assert abs(free.xd[-1, 0] - 1.0) < 1e-3  # the reference model did move (to its set point 1)


@pytest.mark.parametrize("sigma", [None, 0.5], ids=["plain", "leaky"])
def test_the_gated_loop_s_law_rates_are_the_law_s_while_on_and_zero_while_off(sigma):
    """ClosedLoop.law_rates (the rates for evaluators outside the kernel): one per state, the gate's h and f 0."""
    law = ac.laws.Gradient(gamma=5.0, sigma=sigma)
    loop = assemble(CASE, K, law, COS, Realism(adaptation=Adaptation(WINDOWS, name="adapt")))
    plain = assemble(CASE, K, law, COS).law_rates()
    rates = loop.law_rates()
    assert len(rates) == loop.n_z == 3 + 3 + 1
    assert rates[3:] == [0, 0, 0, 0]
    z = loop.symbols_of("law")[:3]
    unseat = {zs: zj for (zs, _), zj in zip(loop.gate.seated, z)}
    for i in range(3):
        assert sp.simplify(sp.sympify(rates[i]).subs(TIME, 1.0).xreplace(unseat) - plain[i]) == 0  # on
        assert sp.sympify(rates[i]).subs(TIME, 3.0) == 0  # frozen


def test_a_controller_starts_adapting_with_its_estimate_held_and_f_1():
    """After reset, the state for the next sample: Huang's z(0) = theta_hat0 + g(y0), h(0) = F(z(0)), f(0) = 1."""
    ctl = ac.Controller(K, ac.laws.Huang(q="1"), COS, model=CASE, ts=1e-3)
    ctl.reset([0.5, 0.2], 0.0)
    assert ctl.state_names == ["z1", "z2", "z3", "held1", "held2", "held3", "adapting"]
    assert np.allclose(ctl.state[:3], [0.2, 0.1, 0.02], rtol=0, atol=1e-15)  # g = (|x2|, x1 x2, x2^2 / 2)
    assert np.allclose(ctl.state[3:6], 0.0, rtol=0, atol=1e-15) and ctl.state[6] == 1.0
    ctl.adapt = False
    ctl.step(0.0, [0.5, 0.2])
    assert ctl.state[6] == 0.0
    ctl.adapt = True
    ctl.step(1e-3, [0.5, 0.2])
    assert ctl.state[6] == 1.0


def test_a_law_whose_seat_does_not_give_every_state_is_refused_naming_the_field():
    from adaptcomp.laws.base import REGISTRY as R
    from adaptcomp.laws.base import Law, LawEquations

    class ShortSeat(Law):  # the gradient law, with a seat of one state out of three
        name = "temporary_short_seat_law"

        def equations(self, ctx):
            z = ctx.state("z", ctx.r)
            return LawEquations(theta_hat=list(z), dz=[-p * ctx.s for p in ctx.phi], z0=[0] * ctx.r,
                                seat=[ctx.theta_hat[0]])  # fmt: skip

    try:
        with pytest.raises(InputError) as err:
            ac.simulate(CASE, K, ShortSeat(), COS, adapt=WINDOWS, **KW)
        assert str(err.value) == (
            "adapt: the law temporary_short_seat_law re-seats 1 of its 3 states; adaptation can be switched "
            "only for a law that states its state from an estimate"
        )
        assert err.value.field == "adapt"
    finally:
        R.pop("temporary_short_seat_law", None)


# -- parts/adaptation.py -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "schedule, switch, shown, value",
    [
        (False, False, "Adaptation(False)", False),
        (np.bool_(False), False, "Adaptation(False)", False),
        (True, True, "Adaptation(True, switch=True)", True),
        ("10 - t", False, "Adaptation('10 - t')", "10 - t"),
        ([(0, 10)], False, "Adaptation([(0.0, 10.0)])", [[0.0, 10.0]]),
        (
            [(0, 2), (3.5, math.inf)],
            True,
            "Adaptation([(0.0, 2.0), (3.5, inf)], switch=True)",
            [[0.0, 2.0], [3.5, math.inf]],
        ),
    ],
)
def test_the_schedule_shows_itself_and_writes_itself_back(schedule, switch, shown, value):
    """The repr is a result's provenance (``info["parts"]["adapt"]``); as_value is what a scenario writes."""
    a = Adaptation(schedule, switch=switch)
    assert repr(a) == shown
    assert a.as_value() == value
    assert type(a.as_value()) is type(value)
    assert (a.windows is None) == (not isinstance(schedule, list))
    assert a.parameters().keys() == ({"adapt"} if switch else set())
    if switch:
        assert a.parameters()["adapt"].tolist() == [1.0]


def test_the_condition_of_a_formula_and_of_windows():
    """On where the formula is > 0; on in each [t_on, t_off), a finite window off before its t_on."""
    formula = Adaptation("2 - t").gate(None)
    assert [bool(formula.subs(TIME, t)) for t in (0.0, 0.5, 1.0, 1.5, 1.999, 2.0, 3.0)] == [1, 1, 1, 1, 1, 0, 0]
    windows = Adaptation([(1, 2), (3, math.inf)]).gate(None)
    times = (0.0, 0.999, 1.0, 1.5, 1.999, 2.0, 2.5, 3.0, 1e9)
    assert [bool(windows.subs(TIME, t)) for t in times] == [0, 0, 1, 1, 1, 0, 0, 1, 1]


def test_a_formula_schedule_is_the_windows_it_describes_bit_for_bit():
    law = ac.laws.Gradient(gamma=5.0)
    formula = ac.simulate(CASE, K, law, COS, adapt="2 - t", **KW)
    windows = ac.simulate(CASE, K, law, COS, adapt=[(0.0, 2.0)], **KW)
    assert np.array_equal(formula.theta_hat, windows.theta_hat) and np.array_equal(formula.z, windows.z)
    T = formula.time
    assert np.any(formula.theta_hat[(T > 1.5) & (T < 2.0 - 1e-9)] != formula.theta_hat[T < 2.0 - 1e-9][-1])


def test_a_window_that_starts_late_holds_theta_hat0_until_it_starts():
    law = ac.laws.Gradient(gamma=5.0)
    res = ac.simulate(CASE, K, law, COS, adapt=[(1.0, 2.0)], **KW)
    T = res.time
    assert np.all(res.theta_hat[T < 1.0 - 1e-9] == 0.0)  # theta_hat0, not adapting before t_on
    assert np.all(res.theta_hat[(T > 1.1) & (T < 1.9)] != 0.0)
    late = res.theta_hat[T >= 2.0 - 1e-9]
    assert np.all(late == late[0]) and np.any(late[0] != 0.0)
    assert res.info["parts"]["adapt"] == "Adaptation([(1.0, 2.0)])"


def test_a_switch_beside_a_schedule_keeps_the_schedule():
    """Adaptation(windows, switch=True): on where the schedule is on and the switch (1 by default) is."""
    law = ac.laws.Gradient(gamma=5.0)
    switched = ac.simulate(CASE, K, law, COS, adapt=Adaptation(WINDOWS, switch=True), **KW)
    plain = ac.simulate(CASE, K, law, COS, adapt=WINDOWS, **KW)
    assert np.array_equal(switched.theta_hat, plain.theta_hat)
    frozen = switched.theta_hat[_frozen(switched.time)]
    assert np.all(frozen == frozen[0])


def test_none_and_an_always_on_schedule_build_no_gate():
    assert adaptation_of(None) is None
    assert adaptation_of(Adaptation(True)) is None
    assert adaptation_of(np.bool_(True)) is None
    assert repr(adaptation_of(Adaptation(True, switch=True))) == "Adaptation(True, switch=True)"
    law = ac.laws.Gradient(gamma=5.0)
    for adapt in (None, Adaptation(True)):
        res = ac.simulate(CASE, K, law, COS, adapt=adapt, **KW)
        assert res.z_names == ["theta_hat1", "theta_hat2", "theta_hat3"]  # no held estimate, no flag
        assert "adapt" not in res.info["parts"]


def test_a_window_may_start_where_the_one_before_it_ends():
    a = Adaptation([(0, 1), (1, 2)], name="adapt")
    assert a.windows == [(0.0, 1.0), (1.0, 2.0)]


@pytest.mark.parametrize(
    "value, message, field",
    [
        ([(1, 1)], "adapt[0]: t_on must be < t_off, got [1.0, 1.0]", "adapt[0]"),
        ([(0, 1), (2, 2)], "adapt[1]: t_on must be < t_off, got [2.0, 2.0]", "adapt[1]"),
        ([("a", 1)], "adapt[0][0] must be a real number, got 'a'", "adapt[0][0]"),
        ([1, 2], "adapt[0] must be a window [t_on, t_off], got 1", "adapt[0]"),
        (
            3,
            "adapt must be true, false, a formula in t (on where it is > 0, e.g. '10 - t') or a list of windows "
            "[[t_on, t_off], ...], got 3",
            "adapt",
        ),
    ],
)
def test_a_bad_schedule_is_refused_with_its_value_and_field(value, message, field):
    with pytest.raises(InputError) as err:
        Adaptation(value, name="adapt")
    assert str(err.value) == message
    assert err.value.field == field
