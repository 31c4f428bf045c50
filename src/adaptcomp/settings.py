"""The settings of a simulation, validated in one place for ``simulate``, scenarios and sweeps.

Each field of :class:`SimulationSettings` is a keyword of
:func:`adaptcomp.simulate` and a key of a scenario's ``[simulation]`` table (the
scenario loader reads the fields, their types and their ``doc``); an error names
the field.  A new setting is one field here, and the code that uses it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from . import _validate as check
from .errors import InputError
from .kernel.integrators import METHODS, method

MAX_STEPS = 2**53  # beyond, t0 + i*dt no longer tells the steps apart
# about what a compiled kernel integrates per second, for the estimate of a refusal: a small plant's substeps, and
# the steps of a whole continuous loop (the law and the recorded signals at every step)
SUBSTEPS_PER_SECOND, STEPS_PER_SECOND = 2e7, 2e6


def steps_of(t_end: float, dt: float, t0: float = 0.0) -> int:
    """The number of steps of size dt from t0 to t_end (which must be a multiple of dt)."""
    span = t_end - t0
    if not span > 0:
        raise InputError(f"t_end must be > t0 = {t0!r}, got t_end = {t_end!r}", field="t_end")
    if not span / dt <= MAX_STEPS:
        raise InputError(
            f"t_end - t0 = {span!r} is {span / dt:.3g} steps of dt = {dt!r}; at most 2^53 = {MAX_STEPS:.3g} are "
            "possible (the time of a step would be lost to rounding): choose a larger dt or a shorter span",
            field="dt",
        )
    nsteps = int(round(span / dt))
    if nsteps < 1 or abs(nsteps * dt - span) > 1e-9 * max(1.0, abs(span)):
        raise InputError(
            f"t_end - t0 = {span!r} is not a whole number of steps dt = {dt!r}; choose dt that divides the time span",
            field="dt",
        )
    return nsteps


def human_bytes(n: float) -> str:
    """A size in B, kB, MB, GB, TB or PB."""
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000:
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"


def _duration(seconds: float) -> str:
    """A rough duration: seconds, minutes, hours or days."""
    for unit, size in (("days", 86400), ("hours", 3600), ("minutes", 60)):
        if seconds >= 2 * size:
            return f"{seconds / size:.2g} {unit}"
    return f"{seconds:.2g} s"


@dataclass(frozen=True)
class SimulationSettings:
    """How a run is integrated: the span, the fixed step, the method, recording and the divergence bound.

    Parameters
    ----------
    t_end : float
        The final time; ``t_end - t0`` must be a whole number of steps.
    dt : float
        The fixed step (the paper: 1 ms).
    method : str
        The integrator, one of :data:`adaptcomp.integrators.METHODS` (rk4 by default).
    record_every : int
        Record every m-th step (and the last).
    bound : float
        A state whose magnitude exceeds this is a divergence.
    t0 : float
        The initial time.
    memory_limit_mb : float
        The most memory the recorded arrays of one run may take, in MB (1024 by default):
        a longer run is refused before it starts, with the ``record_every`` that fits.
    step_limit : float
        The most integration steps one run may take (1e9 by default; a sampled-data run's
        plant substeps count, samples x substeps): a longer run is refused before it starts,
        with its estimate, rather than left to run for hours.
    """

    t_end: float = field(metadata={"doc": "a number > t0, the final time"})
    dt: float = field(default=1e-3, metadata={"doc": "a number > 0 that divides t_end - t0"})
    method: str = field(default="rk4", metadata={"doc": f"one of {', '.join(METHODS)}"})
    record_every: int = field(default=1, metadata={"doc": "an integer >= 1"})
    bound: float = field(default=1e6, metadata={"doc": "a number > 0"})
    t0: float = field(default=0.0, metadata={"doc": "a number, the initial time"})
    memory_limit_mb: float = field(default=1024.0, metadata={"doc": "a number > 0 (MB)"})
    step_limit: float = field(default=1e9, metadata={"doc": "a number > 0 (integration steps of one run)"})

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "t_end", check.real("t_end", self.t_end))
        set_(self, "dt", check.real("dt", self.dt, positive=True))
        method(self.method)
        set_(self, "record_every", check.integer("record_every", self.record_every, minimum=1))
        set_(self, "bound", check.real("bound", self.bound, positive=True))
        set_(self, "t0", check.real("t0", self.t0))
        set_(self, "memory_limit_mb", check.real("memory_limit_mb", self.memory_limit_mb, positive=True))
        set_(self, "step_limit", check.real("step_limit", self.step_limit, positive=True))
        set_(self, "_nsteps", steps_of(self.t_end, self.dt, self.t0))  # checked once, read by every use

    @property
    def nsteps(self) -> int:
        """The number of steps from t0 to t_end."""
        return self._nsteps

    @property
    def samples(self) -> int:
        """The number of recorded samples: x(t0), every record_every-th step and the last."""
        n, m = self.nsteps, self.record_every
        return n // m + 1 + (1 if n % m else 0)

    def check_memory(self, signals: int, runs: int = 1) -> int:
        """The bytes that ``runs`` runs recording ``signals`` numbers per sample take; refused beyond the limit.

        Raises
        ------
        InputError
            On ``record_every``, saying the estimate and the ``record_every`` that fits.
        """
        need = self.samples * signals * 8 * runs
        limit = self.memory_limit_mb * 2**20
        if need > limit:
            per_step = signals * 8 * runs
            fit = max(self.record_every + 1, math.ceil(self.nsteps * per_step / limit))
            raise InputError(
                f"the run records {self.samples:.4g} samples of {signals} signals"
                + (f" for {runs} runs" if runs > 1 else "")
                + f": about {human_bytes(need)}, beyond memory_limit_mb = {self.memory_limit_mb:g} MB; record "
                f"fewer samples (record_every = {fit} fits), shorten the run, or raise memory_limit_mb",
                field="record_every",
            )
        return need

    def check_work(self, substeps: int = 1) -> float:
        """The integration steps of one run (``substeps`` per step: a sampled-data run's); refused beyond the limit.

        Raises
        ------
        InputError
            On ``step_limit``, saying the estimate (steps and a rough time) and how to shorten the run.
        """
        work = float(self.nsteps) * substeps
        if work > self.step_limit:
            rate = SUBSTEPS_PER_SECOND if substeps > 1 else STEPS_PER_SECOND
            how = f"{self.nsteps:.4g} samples x {substeps} substeps" if substeps > 1 else f"{self.nsteps:.4g} steps"
            raise InputError(
                f"the run takes {work:.3g} integration steps ({how}), beyond step_limit = {self.step_limit:.3g}: "
                f"about {_duration(work / rate)} at the ~{rate:.0e} steps/s of a compiled kernel"
                "; shorten the run, take a larger step"
                + (" or fewer controller.substeps" if substeps > 1 else "")
                + ", or raise step_limit",
                field="step_limit",
            )
        return work

    def replace(self, **changes) -> SimulationSettings:
        """The same settings with some changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def asdict(self) -> dict:
        """The settings as keywords of :func:`adaptcomp.simulate` (every field is a number or a string, so a
        shallow dict; dataclasses.asdict's deep copy cost a tenth of a run's overhead)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def fields(cls) -> list[dataclasses.Field]:
        """The fields: names, types (as text), defaults and ``metadata['doc']``."""
        return list(dataclasses.fields(cls))


@dataclass(frozen=True)
class CodegenOptions:
    """Settings of the generated code (:mod:`adaptcomp.codegen`). ``cse``: compute common subexpressions of
    rhs/rhs_out once. ``metrics``: a batch kernel specialised to these metrics (sorted names): it accumulates
    only them and computes only the outputs they read (the others are left 0, so that its recording
    ``run`` is not for use); None: every metric and every output."""

    cse: bool = True
    metrics: tuple[str, ...] | None = None
