"""Adaptation on and off (issue 27, item 1): the estimate held exactly while frozen, continued without a jump.

Every registered law, in both modes (continuous and sampled-data), in the Controller and in the exported C:

- while adaptation is off theta_hat is constant to the bit, and equals the estimate of the last evaluation
  that adapted;
- when it resumes, theta_hat at the first adapting evaluation is the held one to rounding (1e-12), and the
  law's state is re-seated there (Huang: z = theta_hat + g(y));
- a gate that is always on changes no number: the run is the ungated run bit for bit.
"""

import ctypes
import math
import shutil

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import case_scenario, compile_export
from adaptcomp.deploy.export import export_c
from adaptcomp.errors import InputError
from adaptcomp.files.scenario import loads
from adaptcomp.laws import REGISTRY

CASE = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
COULOMB = ac.Plant(order=2, basis=["sign(x2)"], theta=[0.3])
K = ac.LinearizingControl(gains=[10, 5])
COS = ac.Reference("cos(t)")
INF = math.inf
OFF, ON = 2.0, 3.5  # frozen in [OFF, ON)
WINDOWS = [(0.0, OFF), (ON, INF)]
SCHEDULED = case_scenario("scheduled", f"""
[simulation]
t_end = 4.0
[adaptation]
schedule = [[0, {OFF}], [{ON}, inf]]
[[laws]]
law = "huang"
""")  # fmt: skip


def _plant(name):
    law = REGISTRY[name]()
    try:
        law.check_plant(CASE)
        return CASE
    except ac.NotApplicable:
        return COULOMB


def _laws():
    return [pytest.param(name, id=name) for name in REGISTRY]


def _check_frozen_and_resumed(T, TH, off=OFF, on=ON):
    frozen = (T >= off - 1e-9) & (T < on - 1e-9)
    assert frozen.sum() > 10
    held = TH[frozen][0]
    assert np.all(TH[frozen] == held)  # to the bit
    assert np.array_equal(held, TH[T < off - 1e-9][-1])  # the estimate of the last evaluation that adapted
    i = int(np.flatnonzero(T >= on - 1e-9)[0])
    assert np.all(np.abs(TH[i] - held) <= 1e-12 * np.maximum(1.0, np.abs(held)))  # no jump at the resume
    return i


@pytest.mark.parametrize("name", _laws())
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_every_law_holds_its_estimate_exactly_while_frozen_and_resumes_without_a_jump(name, mode):
    plant = _plant(name)
    law = REGISTRY[name]()
    kw = dict(x0=[0.5, 0.0], t_end=5.0, dt=1e-3)
    if mode == "sampled":
        kw.update(controller=ac.Sampled(ts=2e-3, substeps=2), sensors=ac.Sensors(velocity="difference"))
    free = ac.simulate(plant, K, law, COS, **kw)
    always = ac.simulate(plant, K, law, COS, adapt=[(0.0, INF)], **kw)  # the gate there, always on
    assert np.array_equal(always.theta_hat, free.theta_hat) and np.array_equal(always.u, free.u)
    assert np.array_equal(always.x, free.x)
    res = ac.simulate(plant, K, law, COS, adapt=WINDOWS, **kw)
    i = _check_frozen_and_resumed(res.time, res.theta_hat)
    before = res.time < OFF - 1e-9
    assert np.array_equal(res.theta_hat[before], free.theta_hat[before])  # the same run until the freeze
    if name != "none":  # it adapts again after the resume: theta_hat moves
        assert np.any(res.theta_hat[i + 20] != res.theta_hat[i])
    assert res.z_names[-(plant.r + 1) :] == [*(f"held{j + 1}" for j in range(plant.r)), "adapting"]


def test_huang_is_re_seated_at_theta_hat_plus_g_of_the_measurement():
    """Huang: theta_hat = z - g(x), g = (|x2|, x1 x2, x2^2 / 2) for q = 1; at the resume z = h + g(y)."""
    kw = dict(x0=[0.5, 0.0], t_end=5.0, dt=1e-3, controller=ac.Sampled(ts=1e-3, substeps=1))
    res = ac.simulate(CASE, K, ac.laws.Huang(q="1"), COS, adapt=WINDOWS, **kw)
    i = int(np.flatnonzero(res.time >= ON - 1e-9)[0])
    x1, x2 = res.x[i]
    g = np.array([abs(x2), x1 * x2, x2**2 / 2])
    held = res.theta_hat[i - 1]
    # the state recorded at sample i is the one after its Euler step: back by Ts z'; z(i) = h + g(y_i) before it
    z = res.z[i, :3]
    assert np.all(np.abs(z - (held + g)) < 1e-3 * 5)  # one Euler step away from the seat
    assert np.allclose(res.theta_hat[i], held, atol=1e-15, rtol=1e-12)


def test_a_formula_schedule_and_never_adapting():
    kw = dict(x0=[0.5, 0.0], t_end=4.0, dt=1e-3)
    law = ac.laws.Gradient(gamma=5.0)
    res = ac.simulate(CASE, K, law, COS, adapt=f"max({OFF} - t, t - {ON} + 1e-9)", **kw)
    _check_frozen_and_resumed(res.time, res.theta_hat)
    never = ac.simulate(CASE, K, law, COS, adapt=False, **kw)
    assert np.all(never.theta_hat == 0.0)  # theta_hat0 = 0, held from the start
    assert np.all(never.z[:, :3] == 0.0)


def test_the_scenario_table_adaptation_schedule_runs_and_writes_itself_back():
    text = SCHEDULED
    sc = loads(text)
    res = sc.run(sc.laws[0])
    _check_frozen_and_resumed(res.time, res.theta_hat)
    again = loads(sc.to_toml())
    assert again.realism.adaptation.windows == [(0.0, OFF), (ON, INF)]
    assert loads(text.replace(f"[[0, {OFF}], [{ON}, inf]]", "true")).realism.adaptation is None  # no gate


@pytest.mark.parametrize(
    "value, says",
    [
        ("x1 - 1", "(?s)adapt 'x1 - 1': unknown name 'x1'.*allowed names: t, pi"),
        ("t <", "adapt"),
        ([(0, 2), (1, 3)], r"adapt\[1\] = \[1.0, 3.0\] starts before the window before it ends"),
        ([(2, 1)], r"adapt\[0\]: t_on must be < t_off"),
        ([(0, "a")], r"adapt\[0\]\[1\] must be a real number"),
        ([], "an empty list of windows"),
        (3, "adapt must be true, false, a formula in t"),
        ([1, 2], r"adapt\[0\] must be a window"),
    ],
)
def test_a_bad_schedule_is_refused_naming_the_field(value, says):
    with pytest.raises(InputError, match=says) as err:
        ac.simulate(CASE, K, ac.laws.Huang(q="1"), COS, x0=[0.5, 0.0], t_end=1.0, adapt=value)
    assert err.value.field.startswith("adapt")


# -- the Controller and the exported C ---------------------------------------------------------------------------


def _run_controller(ctl, T, Y, switch):
    """ctl.step over the log, ctl.adapt set from switch(t) before each sample."""
    TH = np.empty((T.size, ctl.r))
    U = np.empty(T.size)
    for i, (t, y) in enumerate(zip(T, Y)):
        ctl.adapt = switch(t)
        U[i] = ctl.step(t, y)
        TH[i] = ctl.theta_hat
    return U, TH


def _log(plant, law, t_end=5.0):
    res = ac.simulate(plant, K, law, COS, x0=[0.5, 0.0], t_end=t_end, dt=1e-3,
                      controller=ac.Sampled(ts=1e-3, substeps=1))  # fmt: skip
    return res, res.x.copy()


def _switch(t):
    return not (OFF - 1e-9 <= t < ON - 1e-9)


@pytest.mark.parametrize("name", _laws())
def test_every_law_s_controller_freezes_and_resumes(name):
    plant = _plant(name)
    law = REGISTRY[name]()
    res, Y = _log(plant, law)
    ctl = ac.Controller(K, law, COS, model=plant, ts=1e-3)
    assert ctl.adapt is True
    ctl.reset(Y[0], 0.0)
    U, TH = _run_controller(ctl, res.time, Y, _switch)
    _check_frozen_and_resumed(res.time, TH)
    before = res.time < OFF - 1e-9
    assert np.array_equal(TH[before], res.theta_hat[before]) and np.array_equal(U[before], res.u[before])


def test_a_freeze_survives_a_state_image_and_a_bad_switch_is_refused():
    law = ac.laws.Huang(q="1")
    res, Y = _log(CASE, law, 3.0)
    ctl = ac.Controller(K, law, COS, model=CASE, ts=1e-3)
    ctl.reset(Y[0], 0.0)
    for t, y in zip(res.time[:1500], Y[:1500]):
        ctl.step(t, y)
    ctl.adapt = False
    ctl.step(res.time[1500], Y[1500])
    held = ctl.theta_hat
    image = ctl.state_bytes()
    other = ac.Controller(K, law, COS, model=CASE, ts=1e-3)
    other.from_state_bytes(image)
    other.adapt = False
    for t, y in zip(res.time[1501:1600], Y[1501:1600]):
        other.step(t, y)
        assert np.array_equal(other.theta_hat, held)
    other.adapt = True
    other.step(res.time[1600], Y[1600])
    assert np.allclose(other.theta_hat, held, rtol=1e-12, atol=1e-15)
    for bad in ("no", 0, None):
        with pytest.raises(InputError, match="adapt must be True or False") as err:
            ctl.adapt = bad
        assert err.value.field == "adapt"


def test_a_bumpless_start_while_frozen_holds_the_given_estimate():
    law = ac.laws.SpeedGradient()
    ctl = ac.Controller(K, law, COS, model=CASE, ts=1e-3)
    ctl.adapt = False
    ctl.reset([0.5, 0.0], 0.0, theta_hat=[0.2, 0.1, 0.25])
    for k in range(50):
        ctl.step(k * 1e-3, [0.5 + 0.01 * k, 0.1])
        assert ctl.theta_hat.tolist() == [0.2, 0.1, 0.25]
    assert ctl.adapt is False  # the start's trial samples put the switch back


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc) on this machine: the C is not built")
@pytest.mark.parametrize("name", _laws())
def test_the_exported_c_freezes_and_resumes_as_the_controller_does_bit_for_bit(tmp_path, name):
    plant = _plant(name)
    law = REGISTRY[name]()
    res, Y = _log(plant, law, 4.0)
    ex = export_c(K, law, COS, model=plant, ts=1e-3)
    assert "fc_real adapt[1];" in ex.files["fc_controller.h"] and "#define FC_NZ_LAW" in ex.files["fc_controller.h"]
    c, p, State, _ = compile_export(tmp_path, ex)
    s = State()
    assert p.adapt[0] == 1.0
    y = (ctypes.c_double * 2)(*Y[0])
    assert c.fc_reset(ctypes.byref(s), ctypes.byref(p), 0.0, y, None) == 0
    ctl = ac.Controller(K, law, COS, model=plant, ts=1e-3)
    ctl.reset(Y[0], 0.0)
    U, TH = _run_controller(ctl, res.time, Y, _switch)
    u = ctypes.c_double()
    THc = np.empty_like(TH)
    for i, (t, yk) in enumerate(zip(res.time, Y)):
        p.adapt[0] = 1.0 if _switch(t) else 0.0
        y[0], y[1] = yk
        assert c.fc_step(ctypes.byref(s), ctypes.byref(p), t, y, None, ctypes.byref(u)) == 0
        THc[i] = list(s.theta_hat)
        assert u.value == U[i]
    assert np.array_equal(THc, TH)
    _check_frozen_and_resumed(res.time, THc)


def test_a_law_that_states_no_seat_has_it_solved_and_one_not_affine_in_its_state_is_refused():
    from adaptcomp.laws.base import REGISTRY as R
    from adaptcomp.laws.base import Law, LawEquations

    class Doubled(Law):  # theta_hat = 2 z + x1, z' = -phi s: no seat stated, so the loop solves z = (h - x1) / 2
        name = "temporary_doubled_law"

        def equations(self, ctx):
            z = ctx.state("z", ctx.r)
            return LawEquations(theta_hat=[2 * zi + ctx.x[0] for zi in z], dz=[-p * ctx.s for p in ctx.phi],
                                z0=[-ctx.x[0] / 2] * ctx.r)  # fmt: skip

    class Squared(Law):  # theta_hat = z^2: no state gives a negative estimate
        name = "temporary_squared_law"

        def equations(self, ctx):
            z = ctx.state("z", ctx.r)
            return LawEquations(theta_hat=[zi**2 for zi in z], dz=[-p * ctx.s for p in ctx.phi], z0=[0] * ctx.r)

    try:
        kw = dict(x0=[0.5, 0.0], t_end=4.0, dt=1e-3, controller=ac.Sampled(ts=1e-3, substeps=1))
        res = ac.simulate(CASE, K, Doubled(), COS, adapt=WINDOWS, **kw)
        _check_frozen_and_resumed(res.time, res.theta_hat)
        with pytest.raises(InputError, match="temporary_squared_law's estimate is not affine in its 3 states") as err:
            ac.simulate(CASE, K, Squared(), COS, adapt=WINDOWS, **kw)
        assert err.value.field == "adapt"
    finally:
        R.pop("temporary_doubled_law", None)
        R.pop("temporary_squared_law", None)


def test_a_law_without_a_seat_is_still_a_controller_and_its_switch_says_why_it_cannot_freeze(tmp_path):
    from adaptcomp.laws.base import REGISTRY as R
    from adaptcomp.laws.base import Law, LawEquations

    class Squared(Law):  # theta_hat = z^2: no state gives every estimate
        name = "temporary_squared_controller_law"

        def equations(self, ctx):
            z = ctx.state("z", ctx.r)
            return LawEquations(theta_hat=[zi**2 for zi in z], dz=[-p * ctx.s for p in ctx.phi], z0=[0] * ctx.r)

    try:
        ctl = ac.Controller(K, Squared(), COS, model=CASE, ts=1e-3)
        assert ctl.adapt is True and ctl.loop.gate is None and ctl.state.size == 3
        ctl.step(0.0, [0.5, 0.0])
        with pytest.raises(ac.NotApplicable, match="states no seat") as err:
            ctl.adapt = False
        assert err.value.field == "adapt"
        ex = export_c(K, Squared(), COS, model=CASE, ts=1e-3)
        assert "adapt" not in [f for f, *_ in ex.params]
    finally:
        R.pop("temporary_squared_controller_law", None)


def test_a_scenario_s_schedule_is_the_simulation_s_and_the_fixed_point_export_scales_an_adapting_run():
    from adaptcomp.deploy.fixed import export_fixed

    text = SCHEDULED
    fx = export_fixed(loads(text), ts=1e-3)  # the controller follows p.adapt: its formats from a run that adapts
    assert np.any(fx.run["theta_hat"][2500] != fx.run["theta_hat"][2000])
