"""One entry point: ``simulate(plant, control, law, reference, x0, t_end, dt, ...)``."""

from __future__ import annotations

import time as _time
from collections.abc import Sequence

import numpy as np

from . import _validate as check
from .control import LinearizingControl
from .engine import integrate, kernel
from .errors import DivergenceError, InputError
from .integrators import METHODS
from .laws.base import Law
from .loop import assemble_with_values
from .plant import Plant
from .reference import Reference
from .result import Result


def steps_of(t_end: float, dt: float, t0: float = 0.0) -> int:
    """The number of steps of size dt from t0 to t_end (which must be a multiple of dt)."""
    span = t_end - t0
    if not span > 0:
        raise InputError(f"t_end must be > t0 = {t0!r}, got t_end = {t_end!r}")
    nsteps = int(round(span / dt))
    if nsteps < 1 or abs(nsteps * dt - span) > 1e-9 * max(1.0, abs(span)):
        raise InputError(f"t_end - t0 = {span!r} is not a whole number of steps dt = {dt!r}; "
                         "choose dt that divides the time span")
    return nsteps


def simulate(plant: Plant, control: LinearizingControl, law: Law, reference: Reference,
             x0: Sequence[float], t_end: float, dt: float = 1e-3, *, method: str = "rk4",
             record_every: int = 1, bound: float = 1e6, t0: float = 0.0, label: str | None = None,
             on_divergence: str = "raise") -> Result:
    """Simulate the closed loop of a plant, a linearizing control, an update law and a reference.

    The loop is assembled symbolically, compiled once per structure into a
    numba kernel (cached on disk), and integrated with a fixed step.

    Parameters
    ----------
    plant : Plant
    control : LinearizingControl
    law : adaptcomp.laws.Law
    reference : Reference
    x0 : sequence of float
        The initial state (n values).
    t_end : float
        The final time; ``t_end - t0`` must be a whole number of steps.
    dt : float
        The fixed step (the paper: 1 ms).
    method : {"rk4", "euler"}
        The integrator (classical 4th-order Runge-Kutta by default).
    record_every : int
        Record every m-th step (and the last), so that a long run needs little memory.
    bound : float
        A state whose magnitude exceeds this is a divergence.
    t0 : float
        The initial time.
    label : str, optional
        A name for the run (the law's name by default).
    on_divergence : {"raise", "return"}
        On divergence, raise :class:`DivergenceError` (its ``result`` holds the
        run up to then) or return that result with ``status == "diverged"``.

    Returns
    -------
    Result

    Examples
    --------
    >>> import adaptcomp as ac
    >>> res = ac.simulate(ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]),
    ...                   ac.LinearizingControl(gains=[10, 5]), ac.laws.Huang(q="1"),
    ...                   ac.Reference("cos(t)"), x0=[0.5, 0.0], t_end=10, dt=1e-3)
    >>> res.metrics()["theta_tilde_final_norm"] < 1e-2
    True
    """
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if on_divergence not in ("raise", "return"):
        raise InputError(f"on_divergence must be 'raise' or 'return', got {on_divergence!r}")
    dt = check.real("dt", dt, positive=True)
    t0 = check.real("t0", t0)
    t_end = check.real("t_end", t_end)
    record_every = check.integer("record_every", record_every, minimum=1)
    bound = check.real("bound", bound, positive=True)
    loop, values = assemble_with_values(plant, control, law, reference)
    x0 = check.vector("x0", x0, plant.n, what=f"one per state x1..x{plant.n}")
    nsteps = steps_of(t_end, dt, t0)
    p = loop.pack(plant, control, law, reference, values)
    k = kernel(loop)
    tic = _time.perf_counter()
    status, done, index, T, Y, O, y0 = integrate(k, loop, x0, p, t0=t0, dt=dt, nsteps=nsteps, method=method,
                                                 record_every=record_every, bound=bound)
    seconds = _time.perf_counter() - tic
    if not np.all(np.isfinite(y0)):
        bad = loop.state_names[int(np.flatnonzero(~np.isfinite(y0))[0])]
        raise InputError(f"the initial state of {bad} is not finite at x0 = {x0.tolist()}: check the law's "
                         "settings and the basis at x0")
    res = _result(loop, law, plant, T, Y, O, label, dt=dt, method=method, nsteps=nsteps,
                  record_every=record_every, seconds=seconds, kernel=k)
    if status != 0:
        t_fail = t0 + done * dt
        if status == 1:
            sig = loop.state_names[index]
            what = f"the state {sig} left the bound |{sig}| <= {bound:g} (or became NaN/inf)"
        else:
            sig = loop.output_names[index]
            what = f"the signal {sig} became NaN or infinite"
        msg = (f"the closed loop diverged at t = {t_fail:.6g} (step {done} of {nsteps}): {what}; "
               f"the result holds the {T.size} recorded samples up to t = {T[-1]:.6g}")
        res.status, res.message = "diverged", msg
        if on_divergence == "raise":
            raise DivergenceError(msg, time=t_fail, signal=sig, result=res)
    return res


def _result(loop, law, plant, T, Y, O, label, **info) -> Result:
    n, r = loop.n, loop.r
    names = loop.output_names
    col = {nm: i for i, nm in enumerate(names)}
    k = info.pop("kernel")
    return Result(time=T, x=Y[:, :n], z=Y[:, n:], xd=O[:, col["xd1"]:col["xd1"] + n],
                  e=O[:, col["e1"]:col["e1"] + n], s=O[:, col["s"]],
                  phi=O[:, col["phi1"]:col["phi1"] + r], theta_hat=O[:, col["theta_hat1"]:col["theta_hat1"] + r],
                  u=O[:, col["u"]], V=O[:, col["V"]] if loop.has_V else None, theta=plant.theta.copy(),
                  law=law.name, label=label or law.name, z_names=loop.state_names[n:],
                  info={**info, "kernel": k.digest, "kernel_load_seconds": k.load_seconds,
                        "first_call_seconds": k.first_call_seconds})
