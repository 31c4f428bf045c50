"""The compensator as a discrete controller: a measurement in, a command out, once per sample.

A :class:`Controller` is the controller of a sampled-data run (``docs/realism.md``) and
nothing else: the same compiled kernel module as :func:`adaptcomp.simulate` with
``controller=Sampled(ts)``, called through its controller functions (``ctl_reset``,
``ctl_step``, ``ctl_run`` of ``kernel_template.py``), which share ``sample`` -- measure,
project, control, actuator, law rate -- and the law's Euler step with the simulation.  So
a run of the controller on the measurements of a simulation gives that simulation's u_k
and theta_hat_k bit for bit (``tests/test_controller.py``).

At each call with the measurement y_k at t_k:

1. e_k = y_k - x^d(t_k), s_k = B^T P e_k; theta_hat_k from the law's state (projected first,
   if the law has a projection);
2. u_k = x1d^(n)(t_k) - k^T e_k + theta_hat_k^T phi(y_k), then the actuator's limits (and the
   one-sample delay, if asked);
3. the law's state advances by forward Euler, c_{k+1} = c_k + Ts rate(c_k, y_k, u_k).

The first call (or :meth:`Controller.reset`) initialises the law's state from the first
measurement, as a sampled-data run does at k = 0.  :func:`adaptcomp.export.export_c`
prints the same expressions as C.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence

import numpy as np

from .. import _validate as check
from ..errors import InputError, NotApplicable
from ..kernel.loop import ClosedLoop, assemble_with_values
from ..laws.base import Law
from ..parts.actuator import Actuator
from ..parts.adaptation import Adaptation
from ..parts.control import LinearizingControl
from ..parts.model import Model
from ..parts.plant import Plant
from ..parts.realism import Realism
from ..parts.reference import Reference
from ..parts.reference_model import ReferenceModel
from ..parts.sampled import Sampled
from ..parts.sensors import Sensors

__all__ = ["Controller", "controller_loop"]


def estimator_of(sensors: Sensors | None, velocity: str, tau: float | None) -> Sensors | None:
    """A controller's velocity estimator: ``sensors`` (its estimator part), or the shorthand velocity and tau."""
    if sensors is None:
        return Sensors(velocity=velocity, tau=tau).estimator()
    if not isinstance(sensors, Sensors):
        raise InputError(f"sensors must be an adaptcomp.Sensors (the controller's velocity estimator), got "
                         f"{check.show(sensors)}", field="sensors")  # fmt: skip
    if velocity != "measured" or tau is not None:
        raise InputError("give the velocity estimator once: sensors=Sensors(velocity=..., ...) or velocity=/tau=",
                         field="velocity")  # fmt: skip
    if sensors.noise is not None or sensors.quantize:
        raise InputError(f"sensors={sensors!r}: a controller computes only the velocity estimate; noise and "
                         "quantization happen before it sees y", field="sensors")  # fmt: skip
    return sensors.estimator()


_F64 = np.dtype(float)
_NPF, _INF = np.float64, math.inf
_PLAIN = frozenset((float, int)).__contains__  # a measurement's number as it is (not a bool, not a text)


def controller_loop(control: LinearizingControl, law: Law, reference: Reference | None, model: Model | Plant, *,
                    ts: float, delay: bool = False, actuator: Actuator | None = None, velocity: str = "measured",
                    tau: float | None = None, sensors: Sensors | None = None):  # fmt: skip
    """The sampled-data loop a controller is the controller of, and its numbers (an :class:`Assembled`).

    The truth of this loop is the model itself; only its controller's functions are used.
    ``reference=None``: the reference is given at each sample (the loop is built with x1d = 0).
    """
    if not isinstance(control, LinearizingControl):
        raise InputError(f"control must be an adaptcomp.LinearizingControl, got {check.show(control)}",
                         field="control")  # fmt: skip
    if isinstance(reference, ReferenceModel):
        raise NotApplicable(
            "a Controller takes a Reference formula (x1d(t), differentiated n times) or reference=None (x^d and "
            "x1d^(n) given at each step, e.g. from the drive's trajectory generator, or from the reference model's "
            "own C block that adaptcomp export --reference input writes); a ReferenceModel's states would be "
            "integrated with the plant, which a controller does not have (from_scenario: reference='input')",
            field="reference",
        )
    if reference is not None and not isinstance(reference, Reference):
        raise InputError(f"reference must be an adaptcomp.Reference or None, got {check.show(reference)}",
                         field="reference")  # fmt: skip
    if isinstance(model, Model):
        plant, realism_model = model.view(control.n), model
    elif isinstance(model, Plant):
        plant, realism_model = model, None
    else:
        raise InputError(
            "model must be an adaptcomp.Model (the basis and nominal theta the compensator assumes) or an "
            f"adaptcomp.Plant with a basis, got {check.show(model)}",
            field="model",
        )
    sensors = estimator_of(sensors, velocity, tau)
    # a controller can always freeze its adaptation (Controller.adapt, the C's p->adapt[0]): the gate of
    # kernel/gate.py, which changes no number while adaptation is on
    realism = Realism(model=realism_model, controller=Sampled(ts=ts, substeps=1, delay=delay), sensors=sensors,
                      actuator=actuator, adaptation=Adaptation(switch=True))  # fmt: skip
    try:
        return assemble_with_values(plant, control, law, reference or Reference("0"), realism), realism
    except InputError as exc:
        if exc.field != "adapt":
            raise
    # a law that states no seat and whose estimate is not affine in its state: no switch (Controller.adapt says so)
    realism = dataclasses.replace(realism, adaptation=None)
    return assemble_with_values(plant, control, law, reference or Reference("0"), realism), realism


class Controller:
    """An adaptive compensator as a discrete controller: ``u = ctl.step(t, y)`` once per sample.

    Parameters
    ----------
    control : LinearizingControl
        The gains k and P.
    law : adaptcomp.laws.Law
        The update law (any of ``adaptcomp.laws``, with its robust modifications).
    reference : Reference, optional
        The desired trajectory x1d(t); ``None``: x^d and x1d^(n) are given at each step
        (``ref=[x1d, x1d', ..., x1d^(n)]``), e.g. by the drive's own trajectory generator.
    model : Model or Plant
        What the compensator assumes: the basis and the nominal theta (the law's theta_hat0
        and theta_tilde are taken against it).
    ts : float
        The sample period [s], > 0.
    delay : bool
        A one-sample computational delay: the command computed at k is applied at k + 1
        (``step`` returns the applied one; u_0 = 0).
    actuator : Actuator, optional
        Saturation |u| <= u_max and a rate limit |u_k - u_{k-1}| <= rate_max Ts (u_{-1} = 0);
        the laws see the applied u.
    velocity : {"measured", "difference", "filtered"}
        x2 as measured (y holds n values), or computed from y1 by the backward difference
        (y2_0 = 0) or that difference filtered with time constant ``tau``; then y[1] is ignored.
    tau : float, optional
        The velocity filter's time constant [s] (``velocity="filtered"``).
    sensors : Sensors, optional
        The velocity estimator, with its gains (any of :data:`adaptcomp.sensors.VELOCITY`, e.g.
        ``Sensors(velocity="alpha-beta", alpha=0.5, beta=0.1)``), instead of ``velocity``/``tau``;
        it may not hold noise or quantization, which happen before the controller sees y.

    Examples
    --------
    >>> import adaptcomp as ac
    >>> ctl = ac.Controller(ac.LinearizingControl(gains=[10, 5]), ac.laws.SpeedGradient(gamma=120),
    ...                     ac.Reference("cos(t)"), model=ac.Model(["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]),
    ...                     ts=1e-3)
    >>> u = ctl.step(0.0, [0.5, 0.0])
    >>> round(u, 6), ctl.theta_hat.round(6).tolist()
    (4.00625, [0.0, 0.0125, 0.0])
    """

    def __init__(self, control: LinearizingControl, law: Law, reference: Reference | None = None, *,
                 model: Model | Plant, ts: float, delay: bool = False, actuator: Actuator | None = None,
                 velocity: str = "measured", tau: float | None = None, sensors: Sensors | None = None):  # fmt: skip
        from ..kernel.engine import guarded, kernel_for, seal

        (loop, values), realism = controller_loop(control, law, reference, model, ts=ts, delay=delay,
                                                  actuator=actuator, velocity=velocity, tau=tau,
                                                  sensors=sensors)  # fmt: skip
        self.control, self.law, self.reference, self.model = control, law, reference, model
        self.ts = realism.controller.ts
        self.delay, self.actuator, self.sensors = delay, actuator, realism.sensors
        self.velocity = "measured" if realism.sensors is None else realism.sensors.velocity
        self.tau = None if realism.sensors is None else realism.sensors.tau
        self.loop: ClosedLoop = loop
        self.n, self.r = loop.n, loop.r
        self._p = loop.pack(values)
        self._iadapt = loop.offsets()["adapt"][0] if loop.gate is not None else None
        self._given = reference is None
        col = {name: i for i, name in enumerate(loop.output_names)}
        self._ith = col["theta_hat1"]
        self._iu = col["u"]
        self._iucmd = col.get("u_cmd", self._iu)
        self._skip = col["V"]  # V uses the true theta, which a controller does not know
        self._y = np.zeros(loop.n_y)
        self._rb = np.zeros(len(loop.ref_assignments))
        self._ym = np.empty(loop.n)
        self._o = np.full(len(loop.outputs), math.nan)
        self._dz = np.empty(max(loop.n_z, 1))
        self._mn = np.empty(max(loop.n_m, 1))
        self._yin = np.empty(loop.n)
        self._shape = (loop.n,)
        self._k = -1  # samples done; -1: not reset
        self._t_prev = -math.inf  # the time of the last sample (of the reset, before the first)
        k = kernel_for(loop, "rk4")

        def first(m):  # compile (or load) the controller's functions, healing a damaged cache entry
            m.ctl_reset(0.0, self.ts, np.zeros(self.n), np.zeros(loop.n_y), self._p, np.zeros(self._rb.size),
                        np.empty(self.n), True)  # fmt: skip
            y, o = np.zeros(loop.n_y), np.empty(len(loop.outputs))
            m.ctl_run(np.zeros(0), 0, self.ts, np.zeros((0, self.n)), np.zeros((0, self._rb.size)), y, self._p,
                      np.zeros(self._rb.size), np.empty(self.n), o, np.empty(self._dz.size), np.empty(self._mn.size),
                      True, self._skip, self._iu, self._ith, np.empty(0), np.empty((0, self.r)))  # fmt: skip

        k = guarded(k, loop, first)
        seal(k)  # the checksums of the machine code just compiled (or loaded), for the next process
        self._kernel = k
        m = k.module
        self._reset_fn, self._run_fn = m.ctl_reset, m.ctl_run
        arrays = (self._yin, self._y, self._p, self._rb, self._ym, self._o, self._dz, self._mn)  # allocated once
        if k.backend == "c":  # the arrays' addresses bound once: a ctypes call converts nothing else
            self._step_fn = m.ctl_stepper(*arrays)
        else:
            self._step_fn = lambda t, k, ts, given, skip, f=m.ctl_step: f(t, k, ts, *arrays, given, skip)

    @classmethod
    def from_scenario(cls, scenario, law: str | None = None, *, ts: float | None = None,
                      reference: str = "generated") -> Controller:  # fmt: skip
        """The controller of one law of a scenario (by its label; the only law if there is one).

        ``scenario`` is a :class:`~adaptcomp.scenario.Scenario`, the path of a scenario file or
        the name of a shipped scenario (``"yoo-yang-2005"``).  The scenario's model (or its
        plant, when truth = model), control, reference and actuator are taken; ``ts`` defaults
        to its ``[controller] ts``, and its ``[sensors] velocity`` (and ``tau``) to the
        controller's velocity.  ``reference``: ``"generated"`` (the scenario's formula) or
        ``"input"`` (x^d and x1d^(n) given at each step, as ``reference=None``: the way for a
        scenario whose reference is a reference model).
        """
        from ..files.scenario import Scenario, find, load

        if isinstance(scenario, (str, os.PathLike)):
            scenario = load(find(scenario))
        elif not isinstance(scenario, Scenario):
            raise InputError(f"scenario must be a Scenario, the path of a scenario file or the name of a shipped "
                             f"scenario, got {check.show(scenario)}", field="scenario")  # fmt: skip
        if law is not None and not isinstance(law, str):
            raise InputError(f"law must be the label of one of the scenario's laws, got {check.show(law)}",
                             field="law")  # fmt: skip
        if reference not in ("generated", "input"):
            raise InputError(f"reference must be 'generated' or 'input', got {check.show(reference)}",
                             field="reference")  # fmt: skip
        return cls(scenario.control, pick_law(scenario, law).law, scenario.reference if reference == "generated"
                   else None, **scenario_settings(scenario, ts))  # fmt: skip

    # -- the state ---------------------------------------------------------------------------

    @property
    def theta_hat(self) -> np.ndarray:
        """The estimate that produced the last u (NaN before the first step)."""
        return self._o[self._ith : self._ith + self.r].copy()

    @property
    def u(self) -> float:
        """The last applied u (NaN before the first step)."""
        return float(self._o[self._iu])

    @property
    def u_cmd(self) -> float:
        """The last command before the actuator's saturation (= u without one)."""
        return float(self._o[self._iucmd])

    @property
    def adapt(self) -> bool:
        """Whether the law adapts; set False to freeze it: from the next sample on theta_hat is held exactly
        and the law's state stands still, and set True again to resume, the law's state re-seated at the
        held estimate so that theta_hat continues without a jump (``docs/math.md``, "Adaptation on and off")."""
        return True if self._iadapt is None else bool(self._p[self._iadapt] != 0.0)

    @adapt.setter
    def adapt(self, on: bool) -> None:
        if not isinstance(on, (bool, np.bool_)):
            raise InputError(f"adapt must be True or False, got {check.show(on)}", field="adapt")
        if self._iadapt is None:
            raise NotApplicable(f"adapt: the law {self.law.name} states no seat (LawEquations.seat) and its estimate "
                                "is not affine in its state, so adaptation cannot resume where it was frozen; this "
                                "controller always adapts", field="adapt")  # fmt: skip
        self._p[self._iadapt] = 1.0 if on else 0.0

    @property
    def state(self) -> np.ndarray:
        """The law's state for the next sample (its names: :attr:`state_names`)."""
        return self._y[self.loop.part("law")].copy()

    @property
    def state_names(self) -> list[str]:
        return self.loop.names_of("law")

    @property
    def samples(self) -> int:
        """The number of samples done since the last reset."""
        return max(self._k, 0)

    # -- the calls -----------------------------------------------------------------------------

    def _ref(self, ref, where: str) -> None:
        if ref is None:
            if self._given:
                raise InputError(f"{where}: this controller has no reference formula: give ref=[x1d, x1d', ..., "
                                 f"x1d^({self.n})] ({self.n + 1} values)", field="ref")  # fmt: skip
            return
        r = check.vector("ref", ref, self.n + 1, what=f"x1d and its {self.n} derivatives")
        if not self._given:
            raise InputError("ref: this controller computes its reference from its formula; build it with "
                             "reference=None to give the reference at each step", field="ref")  # fmt: skip
        self._rb[:] = r

    def _measurement(self, y, name: str = "y") -> np.ndarray:
        """y checked: n real numbers (no text, boolean or complex is converted; a NaN is the kernel's to refuse)."""
        arr = check.numbers_array(name, y, kind=f"{self.n} numbers (the measured x1..x{self.n})").reshape(-1)
        if arr.size != self.n:
            raise InputError(f"{name} has {arr.size} values, the controller measures {self.n} (x1..x{self.n})",
                             field=name)  # fmt: skip
        return arr

    def _time(self, t, where: str) -> float:
        """t checked: a finite real number after the previous sample's (at or after the reset's, for sample 0)."""
        if (type(t) is not float and type(t) is not np.float64) or not math.isfinite(t):
            t = check.real("t", t)
        t = float(t)
        if self._k > 0 and not t > self._t_prev:
            raise InputError(f"{where}: t = {t!r} is not after the previous sample's t = {self._t_prev!r}; the "
                             "samples' times must increase (reset() to start again)", field="t")  # fmt: skip
        if self._k == 0 and not t >= self._t_prev:
            raise InputError(f"{where}: t = {t!r} is before the reset's t = {self._t_prev!r}; the first sample is "
                             "at or after it", field="t")  # fmt: skip
        return t

    def reset(self, y0: Sequence[float], t: float = 0.0, ref: Sequence[float] | None = None, *,
              theta_hat: Sequence[float] | None = None, u_prev: float | None = None) -> Controller:  # fmt: skip
        """Start again: the law's state from the first measurement y0 at t (as a sampled-data run at k = 0).

        The next :meth:`step` is sample 0 (call it with the same y0 and t for a run's first u).
        A bumpless start (:mod:`adaptcomp.deploy.bumpless`): ``theta_hat``, the estimate to start
        from (one saved at power-down, another controller's), seats the law's state where its estimate
        at y0 is theta_hat; ``u_prev``, the u applied before, starts the rate limit and the delay.
        """
        t = check.real("t", t)
        self._ref(ref, "reset")
        yin = self._measurement(y0)
        bumpless = theta_hat is not None or u_prev is not None
        # what a refused bumpless start restores
        saved = (self._y.copy(), self._o.copy(), self._k, self._t_prev) if bumpless else None
        bad = self._reset_fn(t, self.ts, yin, self._y, self._p, self._rb, self._ym, self._given)
        if bad >= 0:
            if bad < self.n:
                raise InputError(f"y[{bad}] = {float(yin[bad])!r} is not finite", field="y")
            raise InputError(f"the law's initial state {self.loop.state_names[bad]} is not finite at y0 = "
                             f"{yin.tolist()}: check the law's settings and the basis there", field="y")  # fmt: skip
        self._o[:] = math.nan
        self._k = 0
        self._t_prev = t  # the first sample is at or after it
        if bumpless:
            from .bumpless import seat

            try:
                seat(self, yin, t, theta_hat, u_prev)
            except Exception:  # a refused start leaves the controller as it was before this reset
                self._y[:], self._o[:] = saved[0], saved[1]
                self._k, self._t_prev = saved[2], saved[3]
                raise
        return self

    def state_bytes(self) -> bytes:
        """The controller's state as a versioned, checksummed image (:mod:`adaptcomp.deploy.state_image`)."""
        from .state_image import encode

        return encode(self)

    def from_state_bytes(self, data: bytes) -> Controller:
        """Continue from an image of :meth:`state_bytes` (of a controller of this structure): the next
        :meth:`step` is the one the saved controller would have made."""
        from .state_image import decode

        decode(self, data)
        return self

    def step(self, t: float, y: Sequence[float], ref: Sequence[float] | None = None) -> float:
        """One sample: the measurement y (n values) at t in, the applied u out.

        The first call after construction resets the controller from this measurement.
        """
        if self._k < 0:
            self.reset(y, t, ref)
        elif ref is not None or self._given:
            self._ref(ref, "step")
        kind = type(t)  # a float or a NumPy float (a float too, to ctypes), finite and after the last: as it is
        if (kind is not float and kind is not _NPF) or not (
            self._t_prev < t < _INF if self._k else self._t_prev <= t < _INF
        ):
            t = self._time(t, "step")  # which refuses text and a NaN, or says why t is not after the previous sample's
        yin = self._yin
        if type(y) is np.ndarray and y.dtype is _F64 and y.shape == self._shape:  # a row of a log: the common case
            yin[:] = y
        elif (type(y) is list or type(y) is tuple) and len(y) == self.n and all(map(_PLAIN, map(type, y))):
            yin[:] = y
        else:
            yin[:] = self._measurement(y)  # which refuses what is not n numbers (a boolean, a shorter list)
        bad = self._step_fn(t, self._k, self.ts, self._given, self._skip)
        if bad >= 0:
            self._refuse(bad, yin, t)
        self._k += 1
        self._t_prev = t
        return float(self._o[self._iu])

    def _refuse(self, bad: int, yin: np.ndarray, t) -> None:
        if bad < self.n:
            raise InputError(f"y[{bad}] = {float(yin[bad])!r} at t = {float(t)!r} is not finite; the controller's "
                             "state is unchanged", field="y")  # fmt: skip
        name = self.loop.output_names[bad - self.n]
        raise InputError(f"the controller's {name} is not finite at t = {float(t)!r} (y = {yin.tolist()}); the "
                         "estimate or the measurement has left the range where the law is defined",
                         field="y")  # fmt: skip

    def run(self, t: Sequence[float], Y, ref=None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step` over a log: times t (m), measurements Y (m, n) and, without a formula, ref (m, n + 1).

        Continues from the controller's state (resetting from Y[0] at t[0] if never reset).
        Returns U (m,) and Theta_hat (m, r): the applied u and the estimate of each sample.
        """
        # a log as NumPy float arrays (the common case) is read as it is: no copy, and one pass over t for its
        # order, which with finite ends makes every time finite; anything else takes the checks entry by entry
        plain_t = type(t) is np.ndarray and t.dtype is _F64 and t.ndim == 1
        T = t if plain_t else check.vector("t", t)
        if type(Y) is np.ndarray and Y.dtype is _F64:
            Yin = np.ascontiguousarray(Y)  # a NaN in it is refused at its sample, as from any other Y
        else:
            Yin = np.ascontiguousarray(check.numbers_array("Y", Y, kind=f"an array of shape ({T.size}, {self.n})"))
        if Yin.shape != (T.size, self.n):
            raise InputError(f"Y has shape {Yin.shape}, expected ({T.size}, {self.n}): one row of x1..x{self.n} per "
                             "time", field="Y")  # fmt: skip
        if self._given:
            if ref is None:
                raise InputError(f"this controller has no reference formula: give ref of shape ({T.size}, "
                                 f"{self.n + 1})", field="ref")  # fmt: skip
            R = np.ascontiguousarray(check.numbers_array("ref", ref))
            if R.shape != (T.size, self.n + 1) or not np.all(np.isfinite(R)):
                raise InputError(f"ref must be {T.size} rows of {self.n + 1} finite numbers (x1d and its "
                                 f"{self.n} derivatives), got shape {R.shape}", field="ref")  # fmt: skip
        elif ref is not None:
            raise InputError("ref: this controller computes its reference from its formula", field="ref")
        else:
            R = np.zeros((0, self.n + 1))
        later = T[1:] > T[:-1]
        if plain_t and T.size and not (math.isfinite(T[0]) and math.isfinite(T[-1]) and later.all()):
            check.vector("t", t)  # which refuses a time that is not finite, naming it
        if not later.all():
            i = int(np.flatnonzero(~later)[0]) + 1
            raise InputError(f"run: t[{i}] = {float(T[i])!r} is not after t[{i - 1}] = {float(T[i - 1])!r}; the "
                             "samples' times must increase", field="t")  # fmt: skip
        if T.size and self._k >= 0:
            self._time(T[0], "run")
        U, TH = np.empty(T.size), np.empty((T.size, self.r))  # every row is written, or the run is refused
        if T.size == 0:
            return U, TH
        if self._k < 0:
            self.reset(Yin[0], T[0], R[0] if self._given else None)
        done, bad = self._run_fn(T, self._k, self.ts, Yin, R, self._y, self._p, self._rb, self._ym, self._o,
                                 self._dz, self._mn, self._given, self._skip, self._iu, self._ith, U, TH)  # fmt: skip
        U[done:], TH[done:] = math.nan, math.nan
        self._k += int(done)
        if done:
            self._t_prev = float(T[int(done) - 1])
        if bad >= 0:
            self._refuse(int(bad), Yin[done], T[done])
        return U, TH

    def __repr__(self) -> str:
        extra = "".join(
            f", {k}={v!r}"
            for k, v in (
                ("delay", self.delay),
                ("actuator", self.actuator),
                ("sensors", self.sensors),
            )
            if v not in (False, None)
        )
        return (f"Controller({self.control!r}, {self.law!r}, {self.reference!r}, model={self.model!r}, "
                f"ts={self.ts!r}{extra})")  # fmt: skip


def scenario_settings(scenario, ts: float | None) -> dict:
    """A controller's keyword arguments from a scenario: its model (or plant), ts (by default its
    ``[controller] ts``), delay, actuator, and the velocity estimator of its ``[sensors]``."""
    rz = scenario.realism
    if ts is None:
        if rz.controller is None:
            raise InputError(f"{scenario.file}: the scenario has no [controller] ts: give ts, the sample period [s] "
                             "(--ts on the command line)", field="ts")  # fmt: skip
        ts = rz.controller.ts
    sens = rz.sensors
    return {"model": rz.model or scenario.plant, "ts": check.real("ts", ts, positive=True),
            "delay": rz.controller.delay if rz.controller is not None else False, "actuator": rz.actuator,
            "sensors": sens.estimator() if sens else None}  # fmt: skip


def pick_law(scenario, label: str | None):
    """The law of a scenario with this label (or its only law)."""
    labels = [s.label for s in scenario.laws]
    if label is None:
        if len(labels) == 1:
            return scenario.laws[0]
        raise InputError(f"{scenario.file}: the scenario has {len(labels)} laws; choose one with --law: "
                         f"{', '.join(labels)}", field="law")  # fmt: skip
    for spec in scenario.laws:
        if spec.label == label:
            return spec
    raise InputError(f"{scenario.file}: no law labelled {label!r}; the laws are: {', '.join(labels)}", field="law")
