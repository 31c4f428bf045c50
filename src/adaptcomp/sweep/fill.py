"""One law's runs of a chunk: their parameter vectors and initial states, then their table rows."""

from __future__ import annotations

import copy
import math
import threading
from typing import Any, NamedTuple

import numpy as np

from ..errors import InputError
from ..files.scenario import LawSpec
from ..kernel.batch import run_batch
from ..kernel.loop import assemble_with_values
from ..parts.control import LinearizingControl
from ..status import Status
from .plan import Plan

__all__ = ["Chunk", "Template", "chunk_frame"]

KERNEL_LOCK = threading.Lock()  # numba's default threading layer runs one parallel kernel at a time
FILL_LOCK = threading.Lock()  # a law's derived settings (a law built per value) are filled one chunk at a time


def _kernel_lock():
    """KERNEL_LOCK on the numba backend; nothing on the C backend, whose batches (scalar and in lanes) may run side
    by side: two chunks in flight then keep both cores busy where each is one run (a law's run of a condition)."""
    import contextlib

    from ..kernel import cbackend

    if cbackend.backend() != "numba" and cbackend.compiler() is not None:
        return contextlib.nullcontext()
    return KERNEL_LOCK


class Template:
    """Fills the parameter vectors and initial states of one law for many points, fast."""

    def __init__(self, plan: Plan, law_pos: int):
        sc = plan.scenario
        self.plan, self.law_pos = plan, law_pos
        self.spec: LawSpec = sc.laws[plan.laws[law_pos]]
        self.loop, values = assemble_with_values(sc.plant, sc.control, self.spec.law, sc.reference, sc.realism)
        self.law_plant = sc.realism.law_plant(sc.plant)
        self.params0 = self.loop.pack(values)
        self.offsets = self.loop.offsets()
        self.x0 = np.array(sc.x0, dtype=float)

    def fill(self, rows: np.ndarray):
        """(X0, params, rejected) for the points ``rows`` (indices into plan.point_values)."""
        plan = self.plan
        values = plan.point_values[rows]
        N = len(rows)
        X0 = np.tile(self.x0, (N, 1))
        params = np.tile(self.params0, (N, 1))
        rejected = np.full(N, None, dtype=object)
        ctl_axes, law_axes = [], []
        for k, ax in enumerate(plan.axes):
            if ax.kind == "x0":
                X0[:, ax.index] = values[:, k]
            elif ax.kind == "param":
                params[:, self.offsets[ax.name][0] + ax.index] = values[:, k]
            elif ax.kind == "control":
                ctl_axes.append(k)
            elif ax.kind == "law" and ax.law == plan.laws[self.law_pos]:
                law_axes.append(k)
        if ctl_axes:
            self._derived(values, ctl_axes, params, rejected, self._control_values)
        if law_axes:
            self._derived(values, law_axes, params, rejected, self._law_values)
        return X0, params, rejected

    def _derived(self, values, cols, params, rejected, build):
        """Numbers derived from the varied ones (P from the gains, Gamma^-1 from Gamma), once per combination."""
        keys = values[:, cols]
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        for u, combo in enumerate(uniq):
            where = np.flatnonzero(inverse == u)
            try:
                blocks = build(dict(zip(cols, combo)))
            except InputError as exc:
                rejected[where] = f"rejected: {exc}".replace("\n", " ")
                continue
            for name, v in blocks.items():
                off, size = self.offsets[name]
                params[np.ix_(where, np.arange(off, off + size))] = np.asarray(v, dtype=float).reshape(-1)

    def _control_values(self, combo: dict[int, float]) -> dict[str, np.ndarray]:
        ctl = self.plan.scenario.control
        kind = "gains" if ctl.gains is not None else "poles"
        base = list(ctl.gains if ctl.gains is not None else ctl.poles)
        for k, v in combo.items():
            base[self.plan.axes[k].index] = float(v)
        return LinearizingControl(**{kind: base}, Q=ctl.Q).parameters()

    def _law_values(self, combo: dict[int, float]) -> dict[str, np.ndarray]:
        settings = copy.deepcopy(self.spec.settings)
        for k, v in combo.items():
            ax = self.plan.axes[k]
            if ax.key is not None:  # a named constant of the law's formulas
                settings[ax.name] = {**settings.get(ax.name, {}), ax.key: float(v)}
            elif ax.index is None:
                settings[ax.name] = float(v)
            else:
                cur = settings.get(ax.name, getattr(self.spec.law, ax.name, None))
                vec = (np.zeros(self.law_plant.r) if cur is None else np.atleast_1d(np.array(cur, dtype=float))).copy()
                if ax.index >= vec.size:
                    raise InputError(
                        f"{ax.path}: index {ax.index} is out of range ({ax.name} has {vec.size} values)", field=ax.path
                    )
                vec[ax.index] = float(v)
                settings[ax.name] = vec.tolist()
        law = type(self.spec.law)(**settings)
        law.check_plant(self.law_plant)
        law.check_loop(self.law_plant, self.plan.scenario.control)  # a design's conditions, at these values
        if law.structure() != self.spec.law.structure():
            raise InputError(
                f"this value changes the compiled structure of law {self.spec.label!r} "
                "(e.g. mu crossing 1 in friedland_park); sweep it in a scenario of its own",
                field=f"laws.{self.spec.label}",
            )
        return {f"law_{k}": v for k, v in law.parameters(self.law_plant).items()}


def loop_sampled(loop) -> bool:
    """A sampled-data loop (a step is a sample period, which an axis may vary)."""
    return loop.sampled is not None


class Chunk(NamedTuple):
    """The table rows of one chunk (a pandas DataFrame), and its trace (an array, or None)."""

    frame: Any
    trace: np.ndarray | None


def chunk_frame(plan: Plan, law_pos: int, chunk: int, template: Template | None = None) -> Chunk:
    """The result rows of one chunk, and its trace."""
    import pandas as pd

    sc = plan.scenario
    tpl = template or Template(plan, law_pos)
    rows = plan.chunk_rows(chunk, law_pos)
    with FILL_LOCK:
        X0, params, rejected = tpl.fill(rows)
    todo = np.flatnonzero(rejected == None)  # noqa: E711  (object array)
    sim = sc.simulation
    N = len(rows)
    table = {m: np.full(N, math.nan) for m in plan.metrics}
    status = np.array(rejected, dtype=object)
    trace = None
    if todo.size:
        with _kernel_lock():
            out = run_batch(tpl.loop, X0[todo], params[todo], sim=sim, options=sc.metrics,
                            trace_every=plan.trace_every, metrics=plan.metrics)  # fmt: skip
        for name in plan.metrics:
            table[name][todo] = out.metrics[name]
        loop = tpl.loop
        ts_col = tpl.offsets["ctl_ts"][0] if loop_sampled(tpl.loop) else None
        for j, (code, done, idx) in zip(todo, out.status):
            step = sim.dt if ts_col is None else float(params[j, ts_col])
            code = Status(int(code))
            if code is Status.OK:
                status[j] = "ok"
                continue
            sig = loop.state_names[idx] if code.is_state else loop.output_names[idx]
            status[j] = (f"rejected: {code.describe(sig)}" if code is Status.INITIAL_NONFINITE
                         else f"diverged at t = {sim.t0 + done * step:.6g} ({sig})")  # fmt: skip
        if out.trace is not None:
            trace = np.full((N,) + out.trace.shape[1:], math.nan)
            trace[todo] = out.trace
    L = len(plan.laws)
    foreign = plan.foreign(law_pos)  # another law's settings: not this run's, shown as NaN
    df = pd.DataFrame({"run": rows * L + law_pos, "point": rows, "law": tpl.spec.label, "law_name": tpl.spec.law.name,
                       **{ax.path: (plan.point_values[rows, k] if k not in foreign else np.full(N, math.nan))
                          for k, ax in enumerate(plan.axes)},
                       "status": status.astype(str), **table})  # fmt: skip
    return Chunk(df, trace)
