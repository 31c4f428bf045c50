"""Warnings for a friction model integrated past its explicit stability limit (``docs/realism.md``).

LuGre's bristle mode has lambda ~ -sigma0 |v| / g(v); explicit RK4 is stable only for
h |lambda| < 2.785.  Past that limit a run does not blow up: it falls into a bounded
numerical limit cycle with a wrong friction force, which no divergence test catches.  So
a run is warned twice: before it, from the bound with max |v| estimated from the
reference (times :data:`MARGIN`, plus |v(0)|), and after it, when the friction state
left its physical range |w| <= max(Fs, Fc)/sigma0.  For a reference formula the estimate
is max |x1d'| on the span; for a reference model it is the filter's own bound on its
velocity state (:meth:`~adaptcomp.ReferenceModel.state_bound`: from its initial state,
the command's range and its impulse response), not the command's slope, which a filter
smooths away.
"""

from __future__ import annotations

import warnings

import numpy as np
import sympy as sp

from ..expr import TIME
from .noise_gain import check_noise_gain

__all__ = ["StiffnessWarning", "MARGIN", "check_before", "check_after", "speed_bound", "stable_step"]

MARGIN = 1.5  # max |v| of the run, as a multiple of the reference's


class StiffnessWarning(UserWarning):
    """A friction model is (or was) integrated past the stability limit of the explicit method, or a reference
    model's filter too coarsely to be right.

    Parameters
    ----------
    message : str
        What was found, and the step that would be stable.
    """

    def __init__(self, message: str):
        super().__init__(message)


def speed_bound(plant, reference, t0: float, t_end: float, x0, samples: int = 2001) -> float:
    """An estimate of max |v| over the run: MARGIN times the reference's bound on the span, plus |v(0)|."""
    times = np.linspace(t0, t_end, samples)
    k = min(1, plant.n - 1)
    v0 = abs(float(x0[k]))
    try:
        if hasattr(reference, "state_bound"):  # a reference model: the filter's own bound on its k-th state
            bound = reference.state_bound(plant.n, k, t0, t_end)
            return v0 if bound is None else MARGIN * bound + v0
        d = reference.derivatives(max(k, 1))[k] if k else reference.derivatives(0)[0]
        values = {c: float(reference.constants[name]) for name, c in reference.constant_symbols.items()}
        f = sp.lambdify(TIME, d.subs(values), "numpy")
        vals = np.broadcast_to(np.asarray(f(times), dtype=float), times.shape)
    except Exception:  # noqa: BLE001 - no estimate: the check after the run remains
        return v0
    with np.errstate(all="ignore"):
        peak = float(np.nanmax(np.abs(vals))) if np.size(vals) else 0.0
    return MARGIN * (peak if np.isfinite(peak) else 0.0) + v0


def stable_step(plant, reference, t0: float, t_end: float, x0) -> tuple[float, float]:
    """(the largest stable RK4 step of the truth's friction, the speed bound it assumes); (inf, 0) without a
    friction state."""
    fr = plant.friction
    if fr is None or fr.n_states == 0:
        return float("inf"), 0.0
    v_max = speed_bound(plant, reference, t0, t_end, x0)
    return fr.stiffness_limit(v_max), v_max


def _warn(message: str, stacklevel: int = 4) -> str:
    warnings.warn(message, StiffnessWarning, stacklevel=stacklevel)
    return message


def check_before(plant, reference, realism, sim, x0, control=None) -> list[str]:
    """Warn when the step is past the friction model's stability limit, or resolves a reference model's filter
    too coarsely, or (given the ``control``) when the measurement noise alone can put u at its limit
    (:mod:`adaptcomp.parts.noise_gain`); the warnings given."""
    out = check_noise_gain(control, realism)
    if hasattr(reference, "coarse_step"):
        from ..kernel.integrators import METHODS

        sampled = realism.controller is not None
        h = realism.controller.h if sampled else sim.dt
        if h is not None:
            why = reference.coarse_step(plant.n, h, METHODS["rk4" if sampled else sim.method],
                                        smaller="more controller.substeps" if sampled else "dt")  # fmt: skip
            if why:
                out.append(_warn(why))
    return out + _check_friction(plant, reference, realism, sim, x0)


def _check_friction(plant, reference, realism, sim, x0) -> list[str]:
    fr = plant.friction
    if fr is None or fr.n_states == 0:
        return []
    h = realism.controller.h if realism.controller is not None else sim.dt
    limit, v_max = stable_step(plant, reference, sim.t0, sim.t_end, x0)
    if h is None or h < limit:
        return []
    return [_warn(
        f"the {type(fr).__name__} friction is stiff: with |v| up to about {v_max:.3g} (from the reference's bound) "
        f"explicit RK4 is stable only for h < 2.785 min(Fc, Fs)/(sigma0 max|v|) = {limit:.3g}, and h = {h:.3g}; the "
        "run will not diverge but its friction force will be wrong. Give a smaller step "
        + ("(controller.substeps)" if realism.controller is not None else "(dt)"), stacklevel=5
    )]  # fmt: skip


def check_after(plant, loop, run) -> list[str]:
    """Warn when the friction state of a finished run left its physical range; the warnings given."""
    fr = plant.friction
    if fr is None or loop.n_f == 0 or run.Y.size == 0:
        return []
    w = run.Y[:, loop.part("friction")]
    bound = fr.state_range()
    with np.errstate(invalid="ignore"):
        peak = float(np.nanmax(np.abs(w))) if w.size else 0.0
    if not peak > bound * (1 + 1e-6):
        return []
    i = int(np.flatnonzero(np.any(np.abs(w) > bound * (1 + 1e-6), axis=1))[0])
    return [_warn(
        f"the {type(fr).__name__} friction state reached |w| = {peak:.3g}, beyond its physical range "
        f"max(Fs, Fc)/sigma0 = {bound:.3g} (first at t = {run.T[i]:.6g}): the step is past the stability limit "
        "and the friction force of this run is wrong; give a smaller step"
    )]  # fmt: skip
