"""One entry point: ``simulate(plant, control, law, reference, x0, t_end, dt, ...)``."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import sys
import time as _time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import _validate as check
from ._snapshot import Snapshot, snapshot
from .errors import DivergenceError, InputError, NotApplicable
from .files.result import Result
from .kernel.engine import SEGMENT, integrate, kernel_for
from .kernel.integrators import METHODS
from .kernel.loop import ClosedLoop, assemble_with_values
from .laws.base import Law
from .parts import stiffness
from .parts.actuator import Actuator
from .parts.adaptation import adaptation_of
from .parts.control import LinearizingControl
from .parts.model import Model
from .parts.plant import Plant
from .parts.realism import Realism
from .parts.reference import Reference
from .parts.reference_model import ReferenceModel
from .parts.sampled import Sampled
from .parts.sensors import Sensors
from .settings import SimulationSettings, steps_of
from .status import Status

__all__ = ["simulate", "steps_of", "initial_state", "versions"]


@functools.cache
def versions() -> dict[str, str]:
    """The versions a result was computed with: adaptcomp, Python and the libraries the numbers depend on."""
    import platform
    from importlib.metadata import version

    from ._version import __version__

    out = {"adaptcomp": __version__, "python": platform.python_version()}
    for lib in ("numpy", "numba", "sympy", "scipy"):  # an imported module's own __version__ costs no metadata
        mod = sys.modules.get(lib)
        out[lib] = getattr(mod, "__version__", None) or version(lib)
    return out


def initial_state(x0, n: int, bound: float) -> np.ndarray:
    """x0 checked: n finite numbers, each of magnitude below the divergence bound."""
    x0 = check.vector("x0", x0, n, what=f"one per state x1..x{n}")
    if max(map(abs, x0.tolist())) >= bound:  # n numbers: Python's max is 5 times numpy's on so few
        i = int(np.flatnonzero(np.abs(x0) >= bound)[0])
        raise InputError(
            f"x0[{i}] = {float(x0[i])!r} is beyond the divergence bound {bound:g}: the run would stop at once; "
            "raise [simulation] bound or start closer",
            field="x0",
        )
    return x0


def settings_for(realism: Realism, **given) -> SimulationSettings:
    """The simulation settings of a run; with a sampled-data controller a step is a sample (dt = Ts)."""
    if realism.controller is None:
        return SimulationSettings(**given)
    if given.get("method", "rk4") != "rk4":
        raise NotApplicable(f"method = {given['method']!r}: a sampled-data loop integrates the plant by RK4 substeps "
                            "(controller.substeps); use method = 'rk4'", field="method")  # fmt: skip
    given["dt"] = realism.controller.ts
    try:
        return SimulationSettings(**given)
    except InputError as exc:
        if exc.field == "dt":
            raise InputError(str(exc).replace("dt", "controller.ts"), field="controller.ts") from None
        raise


def resolve_substeps(realism: Realism, plant: Plant, reference, *, dt, t0: float, t_end: float, x0) -> Realism:
    """The realism with its controller's substeps chosen, if they were left to the run (``Sampled(ts)``).

    The fewest substeps with h <= ``dt`` (the simulation's step the user gave, or its default 1 ms),
    h below the RK4 stability limit of the truth's friction states (:mod:`adaptcomp.stiffness`) and
    h within the step that resolves a reference model's fastest pole (h |p| <= 0.5);
    ``realism.chosen`` says which bound decided.  Given substeps are kept as they are.
    """
    ctl = realism.controller
    if ctl is None or ctl.substeps is not None:
        return realism
    dt = check.real("dt", dt, positive=True)
    h_max, why = dt, f"h <= dt = {dt:g} s"
    limit, v_max = stiffness.stable_step(plant, reference, t0, t_end, x0)
    if limit < h_max:
        h_max = limit * (1 - 1e-6)
        why = (f"h below the RK4 stability limit {limit:.3g} s of the {type(plant.friction).__name__} friction at "
               f"|v| up to {v_max:.3g}")  # fmt: skip
    if isinstance(reference, ReferenceModel):
        ref_h = reference.resolving_step(plant.n)
        if ref_h < h_max:
            h_max, why = ref_h, f"h <= {ref_h:.3g} s, which resolves the reference model's fastest pole"
    chosen = ctl.resolved(h_max)
    return dataclasses.replace(realism, controller=chosen, chosen=f"substeps = {chosen.substeps} chosen: {why}")


def check_reference_step(realism: Realism, plant: Plant, reference, sim: SimulationSettings) -> None:
    """Refuse a reference model whose filter the run's step would integrate past its stability limit."""
    ctl = realism.controller
    if isinstance(reference, ReferenceModel):
        if ctl is not None:
            reference.check_step(plant.n, ctl.h, METHODS["rk4"], smaller="more controller.substeps")
        else:
            reference.check_step(plant.n, sim.dt, METHODS[sim.method], smaller="dt")


def controller_info(realism: Realism) -> dict | None:
    """What a result records of its sampled-data controller: its table, h and how its substeps came."""
    ctl = realism.controller
    if ctl is None:
        return None
    return {**ctl.as_dict(), "h": ctl.h, "substeps_from": realism.chosen or "given"}


def realism_kwargs(realism: Realism) -> dict:
    """The keyword arguments of :func:`simulate` for these parts."""
    return {"model": realism.model, "controller": realism.controller, "sensors": realism.sensors,
            "actuator": realism.actuator, "adapt": realism.adaptation or True}  # fmt: skip


def realism_parts(realism: Realism) -> dict[str, str]:
    """The reprs of the parts beyond the paper's, for a result's provenance."""
    return {name: repr(part) for name, part in (("model", realism.model), ("controller", realism.controller),
            ("sensors", realism.sensors), ("actuator", realism.actuator), ("adapt", realism.adaptation))
            if part is not None}  # fmt: skip


@dataclass
class _Prepared:
    """What :func:`simulate` derives from its parts and settings before a run: validated, assembled, packed."""

    state: Snapshot | None  # the state of the parts and settings it was derived from
    keep: tuple  # the parts themselves, so that their ids stay theirs while this is kept
    realism: Realism
    sim: SimulationSettings
    loop: ClosedLoop
    lawp: Plant
    p: np.ndarray
    settings: dict
    parts: dict


_PREPARED: dict[tuple, _Prepared] = {}  # by the ids of the parts: the last preparation of each combination
_KEEP = 16  # combinations kept: a notebook's few loops, not a sweep's every row


def _prepare(plant, control, law, reference, model, controller, sensors, actuator, settings, x0) -> _Prepared:
    """Every check of the parts and settings, the loop assembled and the numbers packed, kept by the parts'
    ids for the next call with the same parts in the same state (:mod:`adaptcomp._snapshot`)."""
    t_end, dt, method, record_every, bound, t0, memory_limit_mb, step_limit, adapt = settings[:9]
    realism = Realism(model=model, controller=controller, sensors=sensors, actuator=actuator,
                      adaptation=adaptation_of(adapt))  # fmt: skip
    sim = settings_for(realism, t_end=t_end, dt=dt, method=method, record_every=record_every, bound=bound, t0=t0,
                       memory_limit_mb=memory_limit_mb, step_limit=step_limit)  # fmt: skip
    if controller is not None and controller.substeps is None:  # chosen here, from dt, the span and x0
        realism = resolve_substeps(realism, plant, reference, dt=dt, t0=sim.t0, t_end=sim.t_end,
                                   x0=initial_state(x0, plant.n, sim.bound))  # fmt: skip
    check_reference_step(realism, plant, reference, sim)
    loop, values = assemble_with_values(plant, control, law, reference, realism)
    sim.check_memory(1 + loop.n_y + len(loop.outputs))
    sim.check_work(realism.controller.substeps if realism.sampled else 1)  # as the memory guard: before the run
    given = (plant, control, law, reference, model, controller, sensors, actuator)
    return _Prepared(state=None, keep=given, realism=realism, sim=sim, loop=loop,
                     lawp=realism.law_plant(plant), p=loop.pack(values), settings=sim.asdict(),
                     parts={"plant": repr(plant), "control": repr(control), "law": repr(law),
                            "reference": repr(reference), **realism_parts(realism)})  # fmt: skip


def _keep(ids: tuple, prep: _Prepared, settings: tuple) -> None:
    """Keep a preparation under a snapshot of its parts as the run's checks left them (a reference remembers
    the spans it has checked), unless a part cannot be pictured."""
    prep.state = snapshot(*prep.keep, settings)
    if prep.state is not None:
        _PREPARED.pop(ids, None)
        _PREPARED[ids] = prep
        while len(_PREPARED) > _KEEP:  # the oldest out (another thread may be at it too)
            try:
                _PREPARED.pop(next(iter(_PREPARED)), None)
            except (StopIteration, RuntimeError):
                break


def _progress(progress, nsteps: int, label: str):
    """The progress callback of a run: the user's, a tqdm bar (progress=True, long runs), or None."""
    if callable(progress):
        return contextlib.nullcontext(progress)
    if progress and nsteps > SEGMENT:
        return _bar(nsteps, label)
    return contextlib.nullcontext()  # 10 times cheaper than a generator's context


@contextlib.contextmanager
def _bar(nsteps: int, label: str):
    from tqdm import tqdm

    with tqdm(total=nsteps, desc=label, unit="step", unit_scale=True, leave=False, file=sys.stderr) as bar:
        yield lambda done: bar.update(done - bar.n)


def simulate(plant: Plant, control: LinearizingControl, law: Law, reference: Reference, x0: Sequence[float],
             t_end: float, dt: float = 1e-3, *, method: str = "rk4", record_every: int = 1, bound: float = 1e6,
             t0: float = 0.0, memory_limit_mb: float = 1024.0, step_limit: float = 1e9, label: str | None = None,
             on_divergence: str = "raise", progress=None, model: Model | None = None,
             controller: Sampled | None = None, sensors: Sensors | None = None,
             actuator: Actuator | None = None, adapt=True) -> Result:  # fmt: skip
    """Simulate the closed loop of a plant, a linearizing control, an update law and a reference.

    The loop is assembled symbolically, compiled once per structure into a
    kernel (C where a compiler is, else numba; cached on disk), and integrated
    with a fixed step (``docs/math.md`` states every equation).  A call with
    the same parts in the same state as a recent one reuses that call's checks
    and assembly; a part changed in any way, even in place, is checked again.

    Parameters
    ----------
    plant : Plant
        The plant (its basis, true theta and constants).
    control : LinearizingControl
        The linearizing control (gains or poles, Q).
    law : adaptcomp.laws.Law
        The update law.
    reference : Reference
        The desired trajectory x1d(t).
    x0 : sequence of float
        The initial state (n values).
    t_end : float
        The final time; ``t_end - t0`` must be a whole number of steps.
    dt : float
        The fixed step (the paper: 1 ms).
    method : str
        The integrator: one of ``adaptcomp.integrators.METHODS`` ("rk4", the classical
        4th-order Runge-Kutta, by default; "euler"; "heun").
    record_every : int
        Record every m-th step (and the last), so that a long run needs little memory.
    bound : float
        A state whose magnitude exceeds this is a divergence.
    t0 : float
        The initial time.
    memory_limit_mb : float
        The most memory the recorded arrays may take (MB); a longer run is refused before
        it starts, with the ``record_every`` that fits.
    step_limit : float
        The most integration steps the run may take (a sampled run's substeps count); a longer
        run is refused before it starts, with its estimate.
    label : str, optional
        A name for the run (the law's name by default).
    on_divergence : {"raise", "return"}
        On divergence, raise :class:`DivergenceError` (its ``result`` holds the
        run up to then) or return that result with ``status == "diverged"``.
    progress : callable or bool, optional
        Called with the number of steps done after each segment of a long run (at most a
        million steps, fewer when a step is long: a Ctrl-C stops the run between two); True
        shows a progress bar on stderr for a run of more than a million steps.
    model : Model, optional
        What the compensator assumes (basis and nominal theta) when the plant is a truth
        outside the model class (``docs/realism.md``); by default the plant's own basis.
    controller : Sampled, optional
        A sampled-data controller: ZOH at Ts, the plant in RK4 substeps, the law by forward
        Euler once per sample; samples are then the steps of ``record_every``, and ``dt``
        only bounds the plant's step h when the controller's substeps are left to the run
        (``Sampled(ts)``: the fewest with h <= dt, see :class:`Sampled`; the result's
        ``info["controller"]`` says which ran).  By default the law runs in continuous time.
    sensors : Sensors, optional
        Noise, quantization and velocity estimation (a sampled-data controller only).
    actuator : Actuator, optional
        Saturation (and, sampled, a rate limit); the laws see the applied u.
    adapt : bool, str, sequence of (t_on, t_off) or Adaptation
        When the law adapts (:class:`adaptcomp.Adaptation`): always (True, the default), never, where a
        formula in t is > 0 (``"10 - t"``), or in windows ``[(0, 10), (15, inf)]``.  Off, theta_hat is
        held exactly and the law's state stands still; back on, the law's state is re-seated at the held
        estimate, which continues without a jump (``docs/math.md``, "Adaptation on and off").

    Returns
    -------
    Result
        The recorded run.

    Raises
    ------
    InputError
        For any bad setting; the error's ``field`` names it.
    DivergenceError
        When the loop diverges and ``on_divergence == "raise"``.

    Examples
    --------
    >>> import adaptcomp as ac
    >>> res = ac.simulate(ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]),
    ...                   ac.LinearizingControl(gains=[10, 5]), ac.laws.Huang(q="1"),
    ...                   ac.Reference("cos(t)"), x0=[0.5, 0.0], t_end=10, dt=1e-3)
    >>> res.metrics()["theta_tilde_final_norm"] < 1e-2
    True
    """
    if on_divergence not in ("raise", "return"):
        raise InputError(
            f"on_divergence must be 'raise' or 'return', got {check.show(on_divergence)}", field="on_divergence"
        )
    given = (plant, control, law, reference, model, controller, sensors, actuator)
    settings = (t_end, dt, method, record_every, bound, t0, memory_limit_mb, step_limit, adapt)
    if isinstance(controller, Sampled) and controller.substeps is None:
        settings += (x0,)  # the substeps chosen depend on |v(0)| (a stiff friction's bound)
    ids = tuple(map(id, given))
    prep = _PREPARED.get(ids)
    if prep is None or not prep.state.holds(*given, settings):
        prep = _prepare(*given, settings, x0)
    realism, sim, loop, lawp, p = prep.realism, prep.sim, prep.loop, prep.lawp, prep.p
    x0 = initial_state(x0, plant.n, sim.bound)
    law.check_initial(lawp, x0)
    reference.check_span(sim.t0, sim.t_end, plant.n)
    plant.check_span(sim.t0, sim.t_end)
    if prep.state is None:
        _keep(ids, prep, settings)
    warned = stiffness.check_before(plant, reference, realism, sim, x0, control)
    k = kernel_for(loop, sim.method)
    tic = _time.perf_counter()
    with _progress(progress, sim.nsteps, label or law.name) as report:
        run = integrate(k, loop, x0, p, t0=sim.t0, dt=sim.dt, nsteps=sim.nsteps, record_every=sim.record_every,
                        bound=sim.bound, progress=report,
                        substeps=realism.controller.substeps if realism.sampled else 0)  # fmt: skip
    seconds = _time.perf_counter() - tic
    if not all(map(math.isfinite, run.y0.tolist())):
        name = loop.state_names[int(np.flatnonzero(~np.isfinite(run.y0))[0])]
        raise InputError(f"the initial state of {name} is not finite at x0 = {x0.tolist()}: check the law's "
                         "settings and the basis at x0", field="x0")  # fmt: skip
    u_max = realism.actuator.u_max if realism.actuator is not None else None
    res = Result.from_run(loop, law, lawp, run, label=label or law.name, u_max=u_max, dt=sim.dt, method=sim.method,
                          nsteps=sim.nsteps, record_every=sim.record_every, seconds=seconds, kernel=k.digest,
                          backend=k.backend, kernel_load_seconds=k.load_seconds,
                          first_call_seconds=k.first_call_seconds,
                          settings=dict(prep.settings), x0=x0.tolist(), versions=versions(),
                          parts=dict(prep.parts))  # fmt: skip
    if realism.controller is not None:
        res.info["controller"] = controller_info(realism)
    if realism.model is not None and (realism.model.b is not None or realism.model.units):
        res.info["model"] = {"b": realism.model.b, "units": dict(realism.model.units)}  # into the result's files
    warned += stiffness.check_after(plant, loop, run)
    if warned:
        res.info["warnings"] = warned
    if run.status is not Status.OK:
        t_fail = sim.t0 + run.steps_done * sim.dt
        sig = loop.state_names[run.index] if run.status.is_state else loop.output_names[run.index]
        msg = (f"the closed loop diverged at t = {t_fail:.6g} (step {run.steps_done} of {sim.nsteps}): "
               f"{run.status.describe(sig, bound=sim.bound)}; the result holds the {run.T.size} recorded samples "
               f"up to t = {run.T[-1]:.6g}")  # fmt: skip
        res.status, res.message = "diverged", msg
        if on_divergence == "raise":
            raise DivergenceError(msg, time=t_fail, signal=sig, result=res)
    return res
