"""A warning before a run whose u can reach its limit on the measurement noise alone (``docs/realism.md``,
"Noise that reaches the actuator").

A sampled-data controller computes u = x1d^(n) - sum_i k_i (y_i - xd_i) + theta_hat^T phi(y) from the
measurement y.  What y carries of noise alone moves u by up to

    N = sum_i k_i (d_i + 3 s_i),

where for each channel d_i is the largest change one count of its quantum makes (q_i, for a velocity
estimated from x1: g_q q_1, :meth:`~adaptcomp.Sensors.velocity_gains`, q/Ts for a difference) and s_i the
standard deviation its Gaussian noise makes (sigma_i, or g_n sigma_1 for an estimated velocity).  When
N >= u_max a count of the encoder (or a 3-sigma noise sample) is enough to put u at its limit: the loop
will run bang-bang between the limits however well it tracks on paper.  The check is the same in
:func:`adaptcomp.simulate` (``res.info["warnings"]``), ``adaptcomp check`` and :func:`adaptcomp.sweep`
(the base scenario), through :func:`adaptcomp.parts.stiffness.check_before`.
"""

from __future__ import annotations

import warnings

__all__ = ["SaturationWarning", "noise_terms", "check_noise_gain", "SIGMAS"]

SIGMAS = 3.0  # how many standard deviations of a Gaussian noise count as "can reach"


class SaturationWarning(UserWarning):
    """The measurement noise alone can drive u to its limit u_max (see :mod:`adaptcomp.parts.noise_gain`).

    Parameters
    ----------
    message : str
        The gains, the noise and u_max, and what would lower it.
    """

    def __init__(self, message: str):
        super().__init__(message)


def noise_terms(sensors, control, ts: float) -> list[tuple[int, float, str]]:
    """The channels whose noise reaches u: (i, k_i (d_i + SIGMAS s_i), what it is) for i = 1..n, nonzero only."""
    n = control.k.size
    q1 = sensors.quantize.get("x1", 0.0)
    sigma = [0.0] * n if sensors.noise is None else [float(v) for v in sensors.noise]
    g_q, g_n = sensors.velocity_gains(ts)
    out = []
    for i in range(n):
        if i == 1 and sensors.velocity != "measured":
            d, s = g_q * q1, g_n * sigma[0]
            on = f"the {sensors.velocity} velocity y2"
            count = f"one count of x1 on {on}: {g_q * ts:.3g} q/Ts = {d:.3g}"
            noise = f"{SIGMAS:g} sigma of x1's noise on {on}: {SIGMAS * s:.3g}"
        else:
            d, s = sensors.quantize.get(f"x{i + 1}", 0.0), sigma[i]
            count = f"one count on y{i + 1}: {d:.3g}"
            noise = f"{SIGMAS:g} sigma of the noise on y{i + 1}: {SIGMAS * s:.3g}"
        parts = ([count] if d else []) + ([noise] if s else [])
        if parts:
            k, amplitude = float(control.k[i]), d + SIGMAS * s
            out.append((i + 1, k * amplitude, f"k{i + 1} = {k:g} times {amplitude:.3g} ({'; '.join(parts)})"))
    return out


def check_noise_gain(control, realism, stacklevel: int = 4) -> list[str]:
    """Warn (:class:`SaturationWarning`) when the noise alone can put u at u_max; the warnings given."""
    act, sens, ctl = realism.actuator, realism.sensors, realism.controller
    if control is None or act is None or act.u_max is None or sens is None or ctl is None:
        return []
    terms = noise_terms(sens, control, ctl.ts)
    total = sum(v for _, v, _ in terms)
    if not total >= act.u_max:
        return []
    worst = max(terms, key=lambda t: t[1])[0]
    message = (
        f"u can reach its limit on the measurement noise alone: {' + '.join(w for _, _, w in terms)} = "
        f"{total:.3g} >= u_max = {act.u_max:g} at Ts = {ctl.ts:g}; expect u at its limit much of the time (a "
        "bang-bang loop; see the metrics saturated_fraction_window and chatter_rate_window). A finer encoder, "
        "a smoother velocity estimate (velocity = 'filtered' with a larger tau), a longer Ts or a smaller "
        f"k{worst} lowers it"
    )
    warnings.warn(message, SaturationWarning, stacklevel=stacklevel)
    return [message]
