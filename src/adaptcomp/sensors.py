"""Measurements: seeded Gaussian noise, encoder quantization, velocity from a difference.

The conventions of ``docs/realism.md`` ("Measurements").  At sample k, channel i:

* y_i = x_i + sigma_i n(seed, run, k, i), n a standard normal number that is a pure
  function of its four arguments (a counter-based generator evaluated in the kernel: a
  SplitMix64 hash of the counter and Box-Muller), so that a single run, a batch, a
  resumed sweep and a Dask sweep see the same noise without storing it;
* a quantized channel: y_i = q_i rint((x_i + noise) / q_i), round half to even;
* ``velocity = "difference"``: y2_k = (y1_k - y1_{k-1}) / Ts, y2_0 = 0;
  ``"filtered"``: y2_k = a y2_{k-1} + (1 - a) (y1_k - y1_{k-1}) / Ts, a = exp(-Ts / tau).

Sensors need a sampled-data controller (:class:`~adaptcomp.sampled.Sampled`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from . import _validate as check
from .errors import InputError

__all__ = ["Sensors", "VELOCITY", "standard_normal"]

VELOCITY = ("measured", "difference", "filtered")
MAX_SEED = 2**53  # a seed travels in the parameter vector, a double


class Sensors:
    """What the controller measures of the true state.

    Parameters
    ----------
    noise : sequence of float, optional
        The standard deviation of the additive Gaussian noise of each channel x1..xn (>= 0).
    seed : int
        The noise seed, 0 <= seed < 2^53.
    run : int
        A second key of the noise (a run's number in a Monte-Carlo study), 0 <= run < 2^53.
    quantize : mapping of str to float, optional
        The quantum of a channel, e.g. ``{"x1": 1e-4}`` for an encoder of 0.1 mm.
    velocity : {"measured", "difference", "filtered"}
        How x2 is obtained: measured (with its noise), the backward difference of y1, or
        that difference through a first-order filter of time constant ``tau``.
    tau : float, optional
        The filter's time constant [s] (``velocity = "filtered"`` only), > 0.

    Examples
    --------
    >>> Sensors(noise=[0.0, 1e-3], seed=3)
    Sensors(noise=[0.0, 0.001], seed=3)
    """

    def __init__(self, noise: Sequence[float] | None = None, seed: int = 0, run: int = 0,
                 quantize: Mapping[str, float] | None = None, velocity: str = "measured",
                 tau: float | None = None):  # fmt: skip
        self.noise = None if noise is None else check.vector("noise", noise)
        if self.noise is not None and np.any(self.noise < 0):
            raise InputError(f"noise must hold standard deviations >= 0, got {self.noise.tolist()}", field="noise")
        self.seed = check.integer("seed", seed, minimum=0, maximum=MAX_SEED - 1)
        self.run = check.integer("run", run, minimum=0, maximum=MAX_SEED - 1)
        if quantize is not None and not isinstance(quantize, Mapping):
            raise InputError(f"quantize must be a table of channels, e.g. {{x1 = 1e-4}}, got {check.show(quantize)}",
                             field="quantize")  # fmt: skip
        self.quantize = {}
        for key, q in (quantize or {}).items():
            if not isinstance(key, str) or not key.startswith("x") or not key[1:].isdigit() or int(key[1:]) < 1:
                raise InputError(f"quantize: {check.show(key)} is not a channel; the channels are x1..xn",
                                 field="quantize")  # fmt: skip
            self.quantize[key] = check.real(f"quantize.{key}", q, positive=True)
        if velocity not in VELOCITY:
            raise InputError(f"velocity must be one of {', '.join(VELOCITY)}, got {check.show(velocity)}",
                             field="velocity")  # fmt: skip
        self.velocity = velocity
        self.tau = None if tau is None else check.real("tau", tau, positive=True)
        if velocity == "filtered" and self.tau is None:
            raise InputError("velocity = 'filtered' needs the filter's time constant tau [s]", field="tau")
        if velocity != "filtered" and self.tau is not None:
            raise InputError(f"tau is the time constant of velocity = 'filtered', not of {velocity!r}", field="tau")

    def check_order(self, n: int) -> None:
        """The channels agree with a plant of order n."""
        if self.noise is not None and self.noise.size != n:
            raise InputError(f"noise has {self.noise.size} values but the plant has {n} states: give one standard "
                             f"deviation per channel x1..x{n}", field="noise")  # fmt: skip
        for key in self.quantize:
            if int(key[1:]) > n:
                raise InputError(f"quantize: the plant has no state {key} (order {n})", field="quantize")
        if self.velocity != "measured":
            if n < 2:
                raise InputError(f"velocity = {self.velocity!r} needs a plant of order >= 2", field="velocity")
            if self.noise is not None and self.noise[1] != 0:
                raise InputError(f"noise[1] = {self.noise[1]!r}: with velocity = {self.velocity!r} x2 is computed "
                                 "from y1, so its noise comes from x1's; give noise[1] = 0", field="noise")  # fmt: skip
            if "x2" in self.quantize:
                raise InputError(f"quantize.x2: with velocity = {self.velocity!r} x2 is computed from y1",
                                 field="quantize")  # fmt: skip

    def structure(self, n: int) -> tuple:
        quantized = tuple(i for i in range(n) if f"x{i + 1}" in self.quantize)
        return ("sensors", self.noise is not None, quantized, self.velocity)

    def parameters(self, n: int) -> dict:
        out = {"sens_seed": np.array([float(self.seed), float(self.run)])}
        if self.noise is not None:
            out["sens_sigma"] = np.asarray(self.noise, dtype=float)
        for i in range(n):
            if f"x{i + 1}" in self.quantize:
                out[f"sens_q_{i + 1}"] = np.array([self.quantize[f"x{i + 1}"]])
        if self.tau is not None:
            out["sens_tau"] = np.array([self.tau])
        return out

    def as_dict(self) -> dict:
        out = {}
        if self.noise is not None:
            out["noise"] = self.noise.tolist()
        out["seed"] = self.seed
        if self.run:
            out["run"] = self.run
        if self.quantize:
            out["quantize"] = dict(self.quantize)
        if self.velocity != "measured":
            out["velocity"] = self.velocity
        if self.tau is not None:
            out["tau"] = self.tau
        return out

    def __repr__(self) -> str:
        return "Sensors(" + ", ".join(f"{k}={v!r}" for k, v in self.as_dict().items()) + ")"


# -- the generator, in NumPy (the kernel has the same code in numba) ---------------------------------

_M = (1 << 64) - 1


def _splitmix64(x: int) -> int:
    x = (x + 0x9E3779B97F4A7C15) & _M
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _M
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _M
    return x ^ (x >> 31)


def counter(seed: int, run: int, k: int, channel: int, j: int) -> int:
    """The 64-bit counter of one uniform number: (seed, run, sample, channel, j in {0, 1}) hashed."""
    h = _splitmix64(seed & _M)
    h = _splitmix64((h ^ (run & _M)) & _M)
    return (h ^ ((k << 8) | (channel << 1) | j)) & _M


def standard_normal(seed: int, run: int, k: int, channel: int) -> float:
    """n(seed, run, k, channel): Box-Muller of two uniforms in (0, 1] from the hashed counters."""
    u1 = ((_splitmix64(counter(seed, run, k, channel, 0)) >> 11) + 1) * 2.0**-53
    u2 = (_splitmix64(counter(seed, run, k, channel, 1)) >> 11) * 2.0**-53
    return float(np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2))
