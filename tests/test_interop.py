"""python-control interop: TimeResponseData, gains from place/lqr, and the exported systems against simulate."""

from __future__ import annotations

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp import interop

ct = pytest.importorskip("control", reason="python-control is in the test extras")

# a smooth case (no sign functions), so that an adaptive solver with tight tolerances is accurate
PLANT = ac.Plant(2, ["x1", "x2", "sin(x1)"], [0.4, 0.2, 0.5])
K = ac.LinearizingControl(gains=[10.0, 5.0])
REF = ac.Reference("cos(t)")
X0 = [0.5, 0.0]
T = np.linspace(0.0, 5.0, 5001)


@pytest.mark.parametrize("law", [ac.laws.SpeedGradient(gamma=20.0), ac.laws.Huang(q="1 + x1**2")],
                         ids=["sg", "huang"])  # fmt: skip
def test_the_exported_closed_loop_solved_by_python_control_agrees_with_simulate(law):
    res = ac.simulate(PLANT, K, law, REF, x0=X0, t_end=5.0, dt=1e-3)
    sys, y0 = interop.closed_loop_system(PLANT, K, law, REF, X0)
    assert np.allclose(y0, np.concatenate([res.x[0], res.z[0]]), atol=1e-15)
    resp = ct.input_output_response(sys, T, 0, y0, solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12})
    states = resp.states
    assert np.max(np.abs(states[: PLANT.n].T - res.x)) < 1e-6
    assert np.max(np.abs(states[PLANT.n :].T - res.z)) < 1e-6
    labels = list(resp.output_labels)
    u = resp.outputs[labels.index("u")]
    assert np.max(np.abs(u - res.u)) < 1e-5


def test_plant_and_controller_interconnected_by_the_user_are_the_closed_loop():
    law = ac.laws.SpeedGradient(gamma=20.0)
    res = ac.simulate(PLANT, K, law, REF, x0=X0, t_end=5.0, dt=1e-3)
    plant, ctrl = interop.plant_system(PLANT), interop.controller_system(PLANT, K, law)
    assert list(ctrl.input_labels) == ["x1", "x2", "xd1", "xd2", "x1d_n"] and ctrl.output_labels[0] == "u"
    loop = ct.interconnect([plant, ctrl], inplist=["xd1", "xd2", "x1d_n"], outlist=["x1", "x2", "u"])
    U = np.vstack([np.cos(T), -np.sin(T), -np.cos(T)])  # x^d and x1d'' of cos(t), as the user's signals
    z0 = ctrl.initial_state(X0, [1.0, 0.0, -1.0])
    assert np.allclose(z0, res.z[0])
    tight = {"rtol": 1e-10, "atol": 1e-12}
    resp = ct.input_output_response(loop, T, U, np.concatenate([X0, z0]), solve_ivp_kwargs=tight)
    assert np.max(np.abs(resp.outputs[:2].T - res.x)) < 1e-5


def test_a_result_as_time_response_data(case):
    res = ac.simulate(case["plant"], case["control"], ac.laws.SpeedGradient(), case["reference"], x0=case["x0"],
                      t_end=1.0)  # fmt: skip
    tr = res.to_timeresponse()
    assert isinstance(tr, ct.TimeResponseData)
    assert np.array_equal(tr.time, res.time)
    labels = list(tr.output_labels)
    assert labels == ["x1", "x2", "e1", "e2", "theta_hat1", "theta_hat2", "theta_hat3", "V"]
    assert np.array_equal(tr.outputs[labels.index("theta_hat2")], res.theta_hat[:, 1])
    assert np.array_equal(tr.inputs[0], res.u) and tr.states.shape == (2 + 3, res.time.size)
    df = tr.to_pandas()
    assert list(df.columns[:3]) == ["time", "u", "x1"] and len(df) == res.time.size


def test_gains_from_place_and_lqr_are_accepted():
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    K_place = ct.place(A, B, [-2.0, -3.0])
    assert K_place.shape == (1, 2)
    k = ac.LinearizingControl(gains=K_place)
    assert np.allclose(k.k, [6.0, 5.0]) and np.allclose(np.sort(k.eigenvalues.real), [-3.0, -2.0])
    K_lqr, _, _ = ct.lqr(A, B, np.eye(2), np.eye(1))
    assert ac.LinearizingControl(gains=K_lqr).k.shape == (2,)


def test_a_lugre_truth_as_a_python_control_system_matches_the_engine():
    """A plant with a friction state (and the closed loop with a model and a saturation) through python-control."""
    plant = ac.Plant(2, friction=ac.friction.LuGre(sigma0=1e3, sigma1=30.0, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.1),
                     forces=["0.1*x1"])  # fmt: skip
    model = ac.Model(["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    law = ac.laws.Huang(q="1")
    act = ac.Actuator(u_max=2.0)
    res = ac.simulate(plant, K, law, REF, x0=X0, t_end=2, dt=1e-4, model=model, actuator=act)
    sys, y0 = interop.closed_loop_system(plant, K, law, REF, X0, model=model, actuator=act)
    assert sys.nstates == res.x.shape[1] + res.z.shape[1] + 1 and "u_cmd" in sys.output_labels
    t = res.time[::100]
    resp = ct.input_output_response(sys, t, X0=y0, solve_ivp_method="LSODA",
                                         solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12, "max_step": 1e-3})  # fmt: skip
    assert np.max(np.abs(resp.states[:2].T - res.x[::100])) < 1e-5
    p = interop.plant_system(plant)
    assert p.state_labels == ["x1", "x2", "friction_w"]
    assert np.allclose(p.initial_state([0.5, 0.0]), [0.5, 0.0, 0.0])
    # v = 0.01, w = 0, u = 0: x2' = -(sigma1 v + sigma2 v) - 0.1 x1 (w' = v there)
    d = p.updfcn(0.0, np.array([0.5, 0.01, 0.0]), np.array([0.0]), {})
    assert np.allclose(d, [0.01, -(30.0 * 0.01 + 0.3 * 0.01) - 0.05, 0.01], rtol=1e-12)


def test_the_exported_closed_loop_keeps_a_law_s_leakage():
    """sigma-modification adds -Gamma sigma c to c' (ClosedLoop.law_rates): python-control's system must have it."""
    law = ac.laws.SpeedGradient(gamma=20.0, sigma=0.5)
    res = ac.simulate(PLANT, K, law, REF, x0=X0, t_end=5.0, dt=1e-3)
    plain = ac.simulate(PLANT, K, ac.laws.SpeedGradient(gamma=20.0), REF, x0=X0, t_end=5.0, dt=1e-3)
    assert np.max(np.abs(res.z - plain.z)) > 1e-2  # the leakage moves the law's state
    sys, y0 = interop.closed_loop_system(PLANT, K, law, REF, X0)
    resp = ct.input_output_response(sys, T, 0, y0, solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12})
    assert np.max(np.abs(resp.states[PLANT.n :].T - res.z)) < 1e-6


def test_a_plant_with_an_input_gain_and_a_disturbance_as_a_python_control_system():
    """x2' = b u - theta^T phi(x) - f(x) + d(t), read at one point: b multiplies u (not divides it), theta weighs
    each basis function, the force and the disturbance add to it."""
    plant = ac.Plant(2, ["x1", "x2"], [0.3, 0.1], b=2.0)
    d = interop.plant_system(plant).updfcn(0.0, np.array([0.5, 0.2]), np.array([1.5]), {})
    assert np.allclose(d, [0.2, 2.0 * 1.5 - 0.3 * 0.5 - 0.1 * 0.2], rtol=1e-14, atol=0)
    plant = ac.Plant(2, ["x1", "x2**3"], [0.3, 0.1], forces=["0.2*x1"], b=2.0, disturbance="0.5*cos(t)")
    d = interop.plant_system(plant).updfcn(1.0, np.array([0.5, 0.2]), np.array([1.5]), {})
    want = 2.0 * 1.5 - 0.3 * 0.5 - 0.1 * 0.2**3 - 0.2 * 0.5 + 0.5 * np.cos(1.0)
    assert np.allclose(d, [0.2, want], rtol=1e-14, atol=0)


def test_the_controller_system_takes_the_gains_alone_as_the_readme_writes_it():
    """README: ``controller_system(plant, gains, law)``; the gains alone (a list, or place's (1, n) array) are
    LinearizingControl(gains=...) with Q = I: the same system as with the LinearizingControl."""
    law = ac.laws.SpeedGradient(gamma=20.0)
    a = interop.controller_system(PLANT, K, law)
    point = np.array([0.3, -0.2, 0.5, 0.1, -0.4])  # x1, x2, xd1, xd2, x1d_n
    z = a.initial_state(X0, [1.0, 0.0, -1.0])
    for gains in ([10.0, 5.0], np.array([[10.0, 5.0]])):
        b = interop.controller_system(PLANT, gains, law)
        assert np.array_equal(b.output(0.0, z, point), a.output(0.0, z, point))
        assert np.array_equal(b.dynamics(0.0, z, point), a.dynamics(0.0, z, point))
    sys_, y0 = interop.closed_loop_system(PLANT, [10.0, 5.0], law, REF, X0)
    assert np.array_equal(y0, interop.closed_loop_system(PLANT, K, law, REF, X0)[1])
    with pytest.raises(ac.InputError, match="control must be an adaptcomp.LinearizingControl or its gains") as e:
        interop.controller_system(PLANT, "10, 5", law)
    assert e.value.field == "control"
    with pytest.raises(ac.InputError, match="gains"):
        interop.controller_system(PLANT, [10.0, -5.0], law)  # not Hurwitz: LinearizingControl's own refusal


def test_with_sign_x2_python_control_s_default_tolerances_finish_and_agree_to_the_first_order_error():
    """README: with sign(x2) the loop slides on x2 = 0 and tight tolerances do not finish (RK45 or LSODA at
    rtol 1e-6, atol 1e-9: not in 120-200 s); the defaults (RK45, rtol 1e-3, atol 1e-6) finish in seconds and
    agree with simulate within 1.2e-3 (measured), the size of RK4's own first-order error across the
    switchings (simulate at dt = 1e-3 against dt = 1e-4: 1.3e-3)."""
    plant = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
    law = ac.laws.SpeedGradient(gamma=120.0)
    res = ac.simulate(plant, K, law, REF, x0=X0, t_end=5.0, dt=1e-3)
    fine = ac.simulate(plant, K, law, REF, x0=X0, t_end=5.0, dt=1e-4, record_every=10)
    sys_, y0 = interop.closed_loop_system(plant, K, law, REF, X0)
    resp = ct.input_output_response(sys_, T, 0, y0)  # python-control's defaults
    gap = np.max(np.abs(resp.states[:2].T - res.x))
    assert gap < 2e-3 and np.max(np.abs(res.x - fine.x)) > 1e-3  # both first-order: no 1e-6 to be had here


# -- the sampled-data controller as a discrete system (issue 27, item 10) ------------------------------------


CASE = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])


def _discrete_plant(plant, theta, ts, substeps):
    """The plant x1' = x2, x2' = u - theta^T phi(x) as a discrete system: RK4 substeps of Ts with u held (ZOH),
    as a sampled-data run integrates it; its outputs are the true x (y1, y2)."""
    h = ts / substeps
    th = np.asarray(theta, dtype=float)

    def f(x, u):
        return np.array([x[1], u - (th[0] * np.sign(x[1]) + th[1] * x[0] + th[2] * x[1])])

    def upd(t, x, u, params):
        for _ in range(substeps):
            k1 = f(x, u[0])
            k2 = f(x + 0.5 * h * k1, u[0])
            k3 = f(x + 0.5 * h * k2, u[0])
            k4 = f(x + h * k3, u[0])
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x

    return ct.nlsys(upd, lambda t, x, u, params: x, inputs=["u"], outputs=["y1", "y2"], states=["x1", "x2"],
                    dt=ts, name="plant")  # fmt: skip


@pytest.mark.parametrize("law", [ac.laws.SpeedGradient(gamma=120.0), ac.laws.Huang(q="1")], ids=["sg", "huang"])
def test_the_discrete_controller_in_a_python_control_loop_gives_the_sampled_run_s_u(law):
    """controller_system(..., ts=Ts) with a current limit and a filtered velocity, closed by control.interconnect
    around a discretized plant: u_k and theta_hat_k are the sampled-data run's to 1e-12 (the plant's RK4 here is
    NumPy's, which rounds in other places than the kernel's: measured ~1e-15)."""
    ts, sub, t_end = 1e-3, 10, 3.0
    act, sens = ac.Actuator(u_max=3.0), ac.Sensors(velocity="filtered", tau=5e-3)
    res = ac.simulate(CASE, K, law, ac.Reference("cos(t)"), x0=[0.5, 0.0], t_end=t_end,
                      controller=ac.Sampled(ts=ts, substeps=sub), sensors=sens, actuator=act)  # fmt: skip
    ctrl = interop.controller_system(CASE, K, law, ts=ts, reference=ac.Reference("cos(t)"), actuator=act,
                                     sensors=sens)  # fmt: skip
    assert ctrl.isdtime(strict=True) and ctrl.dt == ts
    assert list(ctrl.input_labels) == ["y1", "y2"] and list(ctrl.output_labels)[:2] == ["u", "u_cmd"]
    assert list(ctrl.state_labels) == ctrl.controller.loop.names_of("law", "memory")
    loop = ct.interconnect([_discrete_plant(CASE, [0.3, 0.1, 0.3], ts, sub), ctrl], inplist=[],
                           outlist=["u", "controller.u_cmd", *[f"controller.theta_hat{i + 1}" for i in range(3)]],
                           dt=ts)  # fmt: skip
    x0 = np.concatenate([[0.5, 0.0], ctrl.initial_state([0.5, 0.0])])
    T = np.arange(res.time.size) * ts
    resp = ct.input_output_response(loop, T, 0, x0)
    U, TH = resp.outputs[0], resp.outputs[2:].T
    assert np.abs(U).max() == 3.0 and np.abs(resp.outputs[1]).max() > 3.0  # it saturated: u_cmd beyond the limit
    assert np.abs(U - res.u).max() <= 1e-12 * np.abs(res.u).max()
    assert np.abs(TH - res.theta_hat).max() <= 1e-12 * max(1.0, np.abs(res.theta_hat).max())


def test_the_discrete_controller_takes_the_reference_as_inputs_without_a_formula():
    ts = 1e-3
    res = ac.simulate(CASE, K, ac.laws.SpeedGradient(gamma=120.0), ac.Reference("cos(t)"), x0=[0.5, 0.0], t_end=0.5,
                      controller=ac.Sampled(ts=ts))  # fmt: skip
    ctrl = interop.controller_system(CASE, K, ac.laws.SpeedGradient(gamma=120.0), ts=ts)
    assert list(ctrl.input_labels) == ["y1", "y2", "xd1", "xd2", "x1d_n"]
    Y = np.column_stack([res.extra["y1"], res.extra["y2"]])
    R = np.column_stack([np.cos(res.time), -np.sin(res.time), -np.cos(res.time)])
    x = ctrl.initial_state(Y[0], 0.0, R[0])
    for k, t in enumerate(res.time):
        u = ctrl.output(t, x, np.concatenate([Y[k], R[k]]))
        x = ctrl.dynamics(t, x, np.concatenate([Y[k], R[k]]))
        assert abs(u[0] - res.u[k]) <= 1e-12 * max(1.0, abs(res.u[k]))
