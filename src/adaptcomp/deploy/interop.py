"""python-control interop: results as ``TimeResponseData``, and the parts as nonlinear I/O systems.

* :func:`to_timeresponse` turns a :class:`~adaptcomp.Result` into ``control.TimeResponseData``
  (``Result.to_timeresponse()``).
* :func:`plant_system` is the plant: input ``u``, states and outputs ``x1..xn``.
* :func:`controller_system` is the adaptive controller: inputs ``x1..xn``, ``xd1..xdn`` and
  ``x1d_n`` (the feed-forward x1d^(n)), states the law's z, outputs ``u`` and ``theta_hat1..r``.
  Interconnected with :func:`plant_system` by ``control.interconnect`` (the signal names match),
  it is the closed loop, so users can add their own filters, saturations or observers between.
  With ``ts=Ts`` it is the sampled-data controller instead, the one :func:`adaptcomp.export_c`
  prints: a discrete system (dt = Ts) on :class:`adaptcomp.Controller`, with its actuator, its
  velocity estimator and its memories as states.
* :func:`closed_loop_system` is the whole loop with its reference: no inputs, states
  [x, z, (the reference model's states)], outputs x, x^d, e, theta_hat and u.

Where a :class:`~adaptcomp.LinearizingControl` is asked for, the gains alone (a list of n numbers, or
the (1, n) array of ``control.place`` or ``control.lqr``) are accepted too: ``LinearizingControl(gains=k)``
with the identity Q.

The systems evaluate the same symbolic equations the compiled kernels are generated from, with
NumPy, so python-control's integrators (``input_output_response``, adaptive steps) give an
independent check of adaptcomp's fixed-step runs. python-control is an optional extra
(``pip install adaptcomp[control]``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import InputError
from ..expr import TIME
from ..kernel.loop import ClosedLoop, assemble_with_values
from ..parts.reference import Reference
from ..parts.reference_model import Interpolated, sample_values
from .timeresponse import _control, to_timeresponse

__all__ = ["to_timeresponse", "plant_system", "controller_system", "discrete_controller_system", "closed_loop_system"]


class _Evaluator:
    """The loop's signals in order, with the numbers substituted, as one NumPy function."""

    def __init__(self, loop: ClosedLoop, values: dict, *, inputs: Sequence[sp.Symbol], ordered, targets):
        p = loop.pack(values)
        numbers = {sym: float(p[i]) for i, sym in enumerate(s for b in loop.blocks for s in b.symbols)}
        env: dict[sp.Symbol, sp.Expr] = {}
        for sym, expr in ordered:
            env[sym] = sp.sympify(expr).xreplace(numbers).xreplace(env)
        exprs = [sp.sympify(e).xreplace(numbers).xreplace(env) for e in targets]
        sampled = {}
        for e in exprs:
            for f in e.atoms(Interpolated):
                off, m, hold = (int(a) for a in f.args[1:])
                table = np.column_stack([p[off : off + m], p[off + m : off + 2 * m]])
                sampled[(off, m, hold)] = table

        def sampled_fn(t, off, m, hold):
            return sample_values(sampled[(int(off), int(m), int(hold))], np.atleast_1d(t), bool(hold))[0]

        self.f = sp.lambdify([TIME, *inputs], exprs, modules=[{"Interpolated": sampled_fn}, "numpy"], cse=True)

    def __call__(self, t, values) -> np.ndarray:
        return np.array(self.f(t, *values), dtype=float).reshape(-1)


def closed_loop_system(plant, control, law, reference, x0, *, name: str = "closed_loop", model=None,
                       actuator=None):  # fmt: skip
    """The whole loop as a ``control.NonlinearIOSystem``, and its initial state for x(t0) = x0.

    Parameters
    ----------
    plant, control, law, reference
        The parts, as for :func:`adaptcomp.simulate`; ``control`` may also be the gains alone, as for
        :func:`controller_system`.
    x0 : sequence of float
        The plant's initial state (the law's and the reference model's follow from it).
    name : str
        The system's name.
    model, actuator : optional
        The compensator's :class:`~adaptcomp.Model` and a saturating :class:`~adaptcomp.Actuator`,
        as for :func:`adaptcomp.simulate` (a continuous-time loop: no sampled-data controller).

    Returns
    -------
    (control.NonlinearIOSystem, numpy.ndarray)
        The system (no inputs; outputs x, xd, e, theta_hat, u; states y = [x, z, w, w_f]) and y(t0).
    """
    from ..parts.realism import Realism

    _plant(plant)
    x0 = check.vector("x0", x0, plant.n, what=f"one per state x1..x{plant.n}")  # before anything is derived
    control = _as_control(control)
    ct = _control()
    loop, values = assemble_with_values(plant, control, law, reference, Realism(model=model, actuator=actuator))
    y = list(loop.states)
    ordered = list(loop.ref_assignments) + list(loop.assignments)
    keep = [i for i, nm in enumerate(loop.output_names) if nm != "V"]  # V uses the true theta: not an output
    outputs = [loop.outputs[i] for i in keep]
    out_names = [loop.output_names[i] for i in keep]
    derivs = list(loop.derivatives)
    derivs[loop.part("law")] = loop.law_rates()
    rhs = _Evaluator(loop, values, inputs=y, ordered=ordered, targets=derivs + list(outputs))
    ny = len(y)
    at_t0 = list(loop.ref_assignments) + list(loop.init_assignments)
    init = _Evaluator(loop, values, inputs=y[: loop.n], ordered=at_t0, targets=list(loop.z0))
    if loop.sampled is not None:  # pragma: no cover - Realism refuses a rate limit without a controller
        raise InputError("closed_loop_system is a continuous-time loop", field="controller")
    y0 = np.concatenate([x0, init(0.0, x0)])
    system = ct.nlsys(
        lambda t, x, u, params: rhs(t, x)[:ny], lambda t, x, u, params: rhs(t, x)[ny:], inputs=0,
        outputs=[_name(o) for o in out_names], states=loop.state_names, name=name,
    )  # fmt: skip
    return system, y0


def plant_system(plant, *, name: str = "plant"):
    """The plant x_n' = u - theta^T phi(x) - f(x) as a ``control.NonlinearIOSystem``.

    Parameters
    ----------
    plant : Plant
        The plant (its true theta and constants).
    name : str
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        Input ``u``; states and outputs ``x1..xn``.
    """
    _plant(plant)
    ct = _control()
    consts = {sym: float(plant.constants[n]) for n, sym in plant.constant_symbols.items()}
    u = sp.Symbol("u", real=True)
    n = plant.n
    names = [f"x{i + 1}" for i in range(n)]
    if plant.is_ideal:
        accel = plant.acceleration(u, [float(v) for v in plant.theta], [p.xreplace(consts) for p in plant.phi], consts)
        f = sp.lambdify([u, *plant.x], sp.sympify(accel).xreplace(consts), modules="numpy")
        return ct.nlsys(lambda t, x, u_, params: np.array([*x[1:], f(u_[0], *x)], dtype=float),
                        lambda t, x, u_, params: x, inputs=["u"], outputs=names, states=names, name=name)  # fmt: skip
    # a truth with friction states, an input gain or a disturbance: states [x, w], outputs x
    from ..kernel.loop import _block, _truth
    from ..parts.realism import IDEAL

    numbers: dict[sp.Symbol, float] = {}
    values = plant.parameters()

    def block(bname, shape):
        b = _block(bname, shape)
        numbers.update(zip(b.symbols, np.asarray(values[bname], dtype=float).reshape(-1)))
        return b

    accel, fric = _truth(plant, IDEAL, u, [], [], [float(v) for v in plant.theta], consts, block)
    w = fric.states if fric else []
    derivs = [accel] + (fric.derivatives if fric else [])
    signals = dict(fric.signals) if fric else {}
    exprs = [sp.sympify(d).xreplace(signals).xreplace(signals).xreplace(numbers) for d in derivs]
    f = sp.lambdify([TIME, u, *plant.x, *w], exprs, modules="numpy")
    states = names + (fric.state_names if fric else [])

    def upd(t, y, u_, params):
        return np.array([*y[1:n], *f(t, u_[0], *y)], dtype=float)

    system = ct.nlsys(upd, lambda t, y, u_, params: y[:n], inputs=["u"], outputs=names, states=states, name=name)
    system.initial_state = lambda x0: np.concatenate([check.vector("x0", x0, n, what=f"one per state x1..x{n}"),
                                                      np.zeros(len(w))])  # fmt: skip
    return system


def controller_system(plant, control, law, *, name: str = "controller", ts: float | None = None, reference=None,
                      delay: bool = False, actuator=None, velocity: str = "measured", tau: float | None = None,
                      sensors=None):  # fmt: skip
    """The adaptive controller (the linearizing control and the law) as a ``control.NonlinearIOSystem``.

    It uses the plant's basis and order, never its true theta.  Without ``ts`` it is the continuous
    controller; with ``ts`` the sampled-data one (:func:`discrete_controller_system`).

    Parameters
    ----------
    plant : Plant
        The plant whose basis the law uses.
    control : LinearizingControl or sequence of float
        The linearizing control, or its gains k1..kn alone (a list, or the (1, n) array of
        ``control.place`` / ``control.lqr``; Q is then the identity).
    law : adaptcomp.laws.Law
        The update law.
    name : str
        The system's name.
    ts : float, optional
        The sample period: the discrete controller of :func:`discrete_controller_system`, which the
        remaining arguments configure.
    reference, delay, actuator, velocity, tau, sensors
        With ``ts`` only: as :class:`adaptcomp.Controller` takes them.

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``x1..xn``, ``xd1..xdn`` and ``x1d_n``; states the law's z; outputs ``u`` and
        ``theta_hat1..r``. Its ``initial_state(x0, xd0)`` gives z(t0) from x(t0) and
        xd0 = [xd1..xdn, x1d_n] at t0.
    """
    _plant(plant)
    if ts is not None:
        return discrete_controller_system(plant, control, law, ts=ts, reference=reference, delay=delay,
                                          actuator=actuator, velocity=velocity, tau=tau, sensors=sensors,
                                          name=name)  # fmt: skip
    control = _as_control(control)
    ct = _control()
    loop, values = assemble_with_values(plant, control, law, Reference("0"))  # x^d comes in as inputs
    n, m = loop.n, loop.n_z
    xd = [sym for sym, _ in loop.ref_assignments]  # xd1..xdn, x1d_n
    x, z = loop.symbols_of("plant"), loop.symbols_of("law")
    names = dict(zip(loop.output_names, loop.outputs))
    u_and_theta = [names["u"]] + [names[f"theta_hat{i + 1}"] for i in range(loop.r)]
    ev = _Evaluator(loop, values, inputs=[*x, *z, *xd], ordered=loop.assignments,
                    targets=list(loop.law_rates()) + u_and_theta)  # fmt: skip
    init = _Evaluator(loop, values, inputs=[*x, *xd], ordered=loop.init_assignments, targets=list(loop.z0))

    def upd(t, zz, inp, params):
        return ev(t, [*inp[:n], *zz, *inp[n:]])[:m]

    def out(t, zz, inp, params):
        return ev(t, [*inp[:n], *zz, *inp[n:]])[m:]

    system = ct.nlsys(upd, out, inputs=[f"x{i + 1}" for i in range(n)] + [f"xd{i + 1}" for i in range(n)] + ["x1d_n"],
                      outputs=["u"] + [f"theta_hat{i + 1}" for i in range(loop.r)],
                      states=loop.names_of("law"), name=name)  # fmt: skip

    def initial_state(x0, xd0):
        x0 = check.vector("x0", x0, n, what=f"one per state x1..x{n}")
        return init(0.0, [*x0, *check.vector("xd0", xd0, n + 1, what="xd1..xdn and x1d_n")])

    system.initial_state = initial_state
    return system


def discrete_controller_system(model, control, law, *, ts: float, reference=None, delay: bool = False,
                               actuator=None, velocity: str = "measured", tau: float | None = None, sensors=None,
                               name: str = "controller"):  # fmt: skip
    """The sampled-data controller as a discrete ``control.NonlinearIOSystem`` (dt = Ts).

    It is :class:`adaptcomp.Controller` (and so the exported C and the controller of a sampled-data run):
    at sample k its output is the applied u_k and the estimate that produced it, from the measurement
    y_k, and its update is the law's Euler step and the memories for the next sample.

    Parameters
    ----------
    model : Plant or Model
        The compensator's model (its basis; its theta for nothing but V).
    control : LinearizingControl or sequence of float
        The linearizing control, or its gains.
    law : adaptcomp.laws.Law
        The update law.
    ts : float
        The sample period, the system's dt.
    reference : Reference, optional
        The reference formula; None (the default): x^d and x1d^(n) are inputs at each sample.
    delay, actuator, velocity, tau, sensors
        As :class:`adaptcomp.Controller` takes them.
    name : str
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``y1..yn`` (the measured x1..xn), and ``xd1..xdn``, ``x1d_n`` when the reference is given;
        states the law's and the memories' (``state_names``); outputs ``u``, ``u_cmd`` and
        ``theta_hat1..r``. Its ``initial_state(y0, t0=0.0, ref0=None)`` is the controller's state after
        its reset from the first measurement.
    """
    from .controller import Controller

    control = _as_control(control)
    ct = _control()
    ctl = Controller(control, law, reference, model=model, ts=ts, delay=delay, actuator=actuator,
                     velocity=velocity, tau=tau, sensors=sensors)  # fmt: skip
    loop, n, r = ctl.loop, ctl.n, ctl.r
    idx = loop.indices("law", "memory")
    given = reference is None
    inputs = [f"y{i + 1}" for i in range(n)] + ([f"xd{i + 1}" for i in range(n)] + ["x1d_n"] if given else [])

    last: list = [None, None]  # python-control asks for the outputs and the update of one sample apart: run it once

    def sample(t, x, inp):
        """One sample of the controller from the state x and the inputs: (its outputs, its next state)."""
        key = (float(t), np.asarray(x, dtype=float).tobytes(), np.asarray(inp, dtype=float).tobytes())
        if last[0] == key:
            return last[1]
        ctl._y[idx] = x
        ctl._k = max(ctl._k, 1)
        ctl._t_prev = -np.inf  # python-control's t is the sample's: the controller's order check is its own
        ref = inp[n:] if given else None
        ctl.step(float(t), [float(v) for v in inp[:n]], ref)
        out = np.array([ctl.u, ctl.u_cmd, *ctl.theta_hat])
        last[:] = [key, (out, ctl._y[idx].copy())]
        return last[1]

    system = ct.nlsys(lambda t, x, inp, params: sample(t, x, inp)[1],
                      lambda t, x, inp, params: sample(t, x, inp)[0],
                      inputs=inputs, outputs=["u", "u_cmd"] + [f"theta_hat{i + 1}" for i in range(r)],
                      states=loop.names_of("law", "memory"), dt=ctl.ts, name=name)  # fmt: skip

    def initial_state(y0, t0: float = 0.0, ref0=None):
        ctl.reset(y0, t0, ref0)
        return ctl._y[idx].copy()

    system.initial_state = initial_state
    system.controller = ctl
    return system


def _as_control(control):
    """A LinearizingControl, or the gains of one (a sequence of n numbers, a (1, n) array of place/lqr)."""
    from ..parts.control import LinearizingControl

    if isinstance(control, LinearizingControl):
        return control
    if isinstance(control, (str, bytes, bool)) or not isinstance(control, (Sequence, np.ndarray)):
        raise InputError(f"control must be an adaptcomp.LinearizingControl or its gains (n numbers, or the (1, n) "
                         f"array of control.place / control.lqr), got {check.show(control)}",
                         field="control")  # fmt: skip
    return LinearizingControl(gains=control)


def _plant(plant) -> None:
    """Refuse what is not a Plant before anything is derived from it."""
    from ..parts.plant import Plant

    if not isinstance(plant, Plant):
        raise InputError(f"plant must be an adaptcomp.Plant, got {check.show(plant)}", field="plant")


def _name(output: str) -> str:
    return output
