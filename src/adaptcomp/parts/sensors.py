"""Measurements: seeded Gaussian noise, encoder quantization, velocity from a difference.

The conventions of ``docs/realism.md`` ("Measurements").  At sample k, channel i:

* y_i = x_i + sigma_i n(seed, run, k, i), n a standard normal number that is a pure
  function of its four arguments (a counter-based generator evaluated in the kernel: a
  SplitMix64 hash of the counter and Box-Muller), so that a single run, a batch, a
  resumed sweep and a Dask sweep see the same noise without storing it;
* a quantized channel: y_i = q_i rint((x_i + noise) / q_i), round half to even;
* ``velocity = "difference"``: y2_k = (y1_k - y1_{k-1}) / Ts, y2_0 = 0;
  ``"filtered"``: y2_k = a y2_{k-1} + (1 - a) (y1_k - y1_{k-1}) / Ts, a = exp(-Ts / tau);
  ``"alpha-beta"``: the alpha-beta tracking filter of the encoder position,
  x^-_k = x^_{k-1} + Ts v_{k-1}, r_k = y1_k - x^-_k, x^_k = x^-_k + alpha r_k,
  y2_k = v_k = v_{k-1} + (beta / Ts) r_k, from x^_0 = y1_0 and v_0 = 0.

Each estimator is one function of :data:`ESTIMATORS`, which states its equations, memories
and gains through :class:`adaptcomp.program.SampleContext`.

Sensors need a sampled-data controller (:class:`~adaptcomp.sampled.Sampled`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import InputError
from .part import Part

__all__ = ["Sensors", "VELOCITY", "ESTIMATORS", "standard_normal"]

MAX_SEED = 2**53  # a seed travels in the parameter vector, a double


# -- the velocity estimators: y2 from y1 (each states its equations, its memories and its gains) ------------


def _difference(ctx, sens) -> None:
    y1p = ctx.memory("y1_prev", "mem_y1", "y1 at the previous sample", start=ctx.y[0])
    v = ctx.measure(1, (ctx.y[0] - y1p) / ctx.ts)
    ctx.remember(y1p, ctx.y[0])
    ctx.at_start(1, 0)  # y2_0 = 0: no difference yet
    return v


def _filtered(ctx, sens) -> None:
    y1p = ctx.memory("y1_prev", "mem_y1", "y1 at the previous sample", start=ctx.y[0])
    vp = ctx.memory("v_prev", "mem_v", "the velocity estimate y2 at the previous sample")
    tau = ctx.param("sens_tau", 1, "the velocity filter's time constant [s]")[0]
    a = ctx.assign("a", sp.exp(-ctx.ts / tau))
    v = ctx.measure(1, a * vp + (1 - a) * (ctx.y[0] - y1p) / ctx.ts)
    ctx.remember(y1p, ctx.y[0])
    ctx.remember(vp, v)
    ctx.at_start(1, 0)


def _alpha_beta(ctx, sens) -> None:
    xh = ctx.memory("x1_est", "mem_x1_est", "the alpha-beta filter's position estimate", start=ctx.y[0])
    vp = ctx.memory("v_prev", "mem_v", "the velocity estimate y2 at the previous sample")
    alpha = ctx.param("sens_alpha", 1, "the alpha-beta filter's position gain alpha (0 < alpha <= 1)")[0]
    beta = ctx.param("sens_beta", 1, "the alpha-beta filter's velocity gain beta (0 < beta < 4 - 2 alpha)")[0]
    xp = ctx.assign("x1_pred", xh + ctx.ts * vp)
    res = ctx.assign("x1_res", ctx.y[0] - xp)
    v = ctx.measure(1, vp + beta / ctx.ts * res)
    ctx.remember(xh, xp + alpha * res)
    ctx.remember(vp, v)
    ctx.at_start(1, 0)


# name -> (its equations, its gains: the keyword arguments it needs, what it is); "measured": x2 as measured
ESTIMATORS = {
    "measured": (None, (), "velocity estimator"),
    "difference": (_difference, (), "difference"),
    "filtered": (_filtered, ("tau",), "filter"),
    "alpha-beta": (_alpha_beta, ("alpha", "beta"), "alpha-beta filter"),
}
VELOCITY = tuple(ESTIMATORS)
GAINS = ("tau", "alpha", "beta")  # every estimator's gain, a keyword of Sensors


class Sensors(Part):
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
    velocity : {"measured", "difference", "filtered", "alpha-beta"}
        How x2 is obtained: measured (with its noise), the backward difference of y1, that
        difference through a first-order filter of time constant ``tau``, or the alpha-beta
        tracking filter of y1 with gains ``alpha`` and ``beta``.
    tau : float, optional
        The filter's time constant [s] (``velocity = "filtered"`` only), > 0.
    alpha, beta : float, optional
        The alpha-beta filter's gains (``velocity = "alpha-beta"`` only): alpha > 0, beta > 0
        and 2 alpha + beta < 4 (the filter's stability region).

    Examples
    --------
    >>> Sensors(noise=[0.0, 1e-3], seed=3)
    Sensors(noise=[0.0, 0.001], seed=3)
    >>> Sensors(quantize={"x1": 2 * 3.141592653589793 / 4096}, velocity="alpha-beta", alpha=0.5, beta=0.1)
    Sensors(seed=0, quantize={'x1': 0.0015339807878856412}, velocity='alpha-beta', alpha=0.5, beta=0.1)
    """

    def __init__(self, noise: Sequence[float] | None = None, seed: int = 0, run: int = 0,
                 quantize: Mapping[str, float] | None = None, velocity: str = "measured",
                 tau: float | None = None, alpha: float | None = None, beta: float | None = None):  # fmt: skip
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
        if not isinstance(velocity, str) or velocity not in ESTIMATORS:
            raise InputError(f"velocity must be one of {', '.join(VELOCITY)}, got {check.show(velocity)}",
                             field="velocity")  # fmt: skip
        self.velocity = velocity
        given = {"tau": tau, "alpha": alpha, "beta": beta}
        needs = ESTIMATORS[velocity][1]
        for name in GAINS:
            value = given[name]
            setattr(self, name, None if value is None else check.real(name, value, positive=True))
            if name in needs and value is None:
                raise InputError(f"velocity = {velocity!r} needs {' and '.join(needs)}", field=name)
            if name not in needs and value is not None:
                owner = next(k for k, (_, g, _) in ESTIMATORS.items() if name in g)
                raise InputError(f"{name} is a gain of velocity = {owner!r}, not of {velocity!r}", field=name)
        if velocity == "alpha-beta" and not 2 * self.alpha + self.beta < 4:
            raise InputError(f"alpha = {self.alpha!r} and beta = {self.beta!r} make the alpha-beta filter unstable: "
                             "it needs 2 alpha + beta < 4", field="beta")  # fmt: skip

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

    def estimator(self) -> Sensors | None:
        """The part of these sensors a controller computes: the velocity estimate (None: x2 is measured).

        Noise and quantization happen before a controller sees y; the estimator is in it.
        """
        if self.velocity == "measured":
            return None
        return Sensors(velocity=self.velocity, **{k: getattr(self, k) for k in ESTIMATORS[self.velocity][1]})

    def velocity_gains(self, ts: float) -> tuple[float, float]:
        """How the velocity estimate y2 carries what is on y1, at the sample period ``ts``: (g_q, g_n).

        g_q is the largest |y2| after y1 steps by 1 (one count of a quantum q moves y2 by up to
        g_q q); g_n is the root of the sum of the squares of y2's impulse response to y1 (white
        noise of standard deviation sigma on y1 gives y2 a standard deviation g_n sigma).  From the
        estimator's discrete equations (``docs/realism.md``, "Noise that reaches the actuator"):
        difference 1/Ts and sqrt(2)/Ts; filtered (1 - a)/Ts and (1 - a)/Ts sqrt(2/(1 + a)),
        a = exp(-Ts/tau); alpha-beta from its state-space form.  (0, 0) when x2 is measured.
        """
        if self.velocity == "measured":
            return 0.0, 0.0
        if self.velocity == "difference":
            return 1.0 / ts, math.sqrt(2.0) / ts
        if self.velocity == "filtered":
            a = math.exp(-ts / self.tau)
            return (1.0 - a) / ts, (1.0 - a) / ts * math.sqrt(2.0 / (1.0 + a))
        return _alpha_beta_gains(self.alpha, self.beta, ts)

    def sample_equations(self, ctx) -> None:
        """The measurement stage of the sampled-data program (:mod:`adaptcomp.program`)."""
        from ..kernel.program import Normal, Rint  # the program's modules: imported when a sampled loop is built

        n = ctx.n
        sigma = ctx.param("sens_sigma", n, "the noise's standard deviations") if self.noise is not None else None
        q = {i: ctx.param(f"sens_q_{i + 1}", 1, f"the quantum of x{i + 1}")[0]
             for i in range(n) if f"x{i + 1}" in self.quantize}  # fmt: skip
        equations = ESTIMATORS[self.velocity][0]
        for name in ESTIMATORS[self.velocity][1]:  # the gains' blocks, before the seed's (the packing's order)
            ctx.param(f"sens_{name}", 1)
        seed, run = ctx.param("sens_seed", 2, "the noise's seed and run")
        for i in range(n):
            if i == 1 and equations is not None:
                continue
            v = ctx.x[i]
            if sigma is not None:
                v = v + sigma[i] * Normal(seed, run, ctx.k, i)
            if i in q:
                v = q[i] * Rint(v / q[i])
            ctx.measure(i, v)
        if equations is not None:
            equations(ctx, self)

    # the paths of a sweep below ``sensors.`` (i: a channel's index, I: its number)
    PATHS = ("noise[i]", "seed", "run", "quantize.xI", *GAINS)

    def sweep_paths(self, n: int) -> dict[str, tuple[str, int, str]]:
        """The numbers a sweep can vary: path -> (parameter block, index in it, rule of its values)."""
        out = {"seed": ("sens_seed", 0, "integer"), "run": ("sens_seed", 1, "integer")}
        if self.noise is not None:
            out.update({f"noise[{i}]": ("sens_sigma", i, "nonnegative") for i in range(n)})
        out.update({f"quantize.{ch}": (f"sens_q_{ch[1:]}", 0, "positive") for ch in self.quantize})
        out.update({name: (f"sens_{name}", 0, "positive") for name in GAINS if getattr(self, name) is not None})
        return out

    def missing(self, path: str, n: int) -> str | None:
        """Why a path of :attr:`PATHS` is not a number of these sensors (None: no particular reason)."""
        if path.startswith("noise["):
            i = int(path[6:-1])
            if self.noise is None:
                return "the base sensors have no noise; give sensors.noise in the base scenario to vary it"
            return f"index {i} is out of range: the plant has {n} channels"
        if path.startswith("quantize."):
            ch = path.split(".", 1)[1]
            return f"the base sensors do not quantize {ch}; give sensors.quantize.{ch} in the base scenario"
        for name, (_, gains, what) in ESTIMATORS.items():
            if path in gains:
                return f"the base sensors have no {what} (velocity = {name!r}, {', '.join(gains)})"
        return None

    def parameters(self, n: int) -> dict:
        out = {"sens_seed": np.array([float(self.seed), float(self.run)])}
        if self.noise is not None:
            out["sens_sigma"] = np.asarray(self.noise, dtype=float)
        for i in range(n):
            if f"x{i + 1}" in self.quantize:
                out[f"sens_q_{i + 1}"] = np.array([self.quantize[f"x{i + 1}"]])
        for name in GAINS:
            if getattr(self, name) is not None:
                out[f"sens_{name}"] = np.array([getattr(self, name)])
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
        for name in GAINS:
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        return out

    def __repr__(self) -> str:
        return "Sensors(" + ", ".join(f"{k}={v!r}" for k, v in self.as_dict().items()) + ")"


@functools.lru_cache(maxsize=64)  # simulate checks it before every run; a slow filter iterates for a second
def _alpha_beta_gains(alpha: float, beta: float, ts: float) -> tuple[float, float]:
    """:meth:`Sensors.velocity_gains` of the alpha-beta filter.  Its state s = [x^, v] after a sample is
    s_k = A s_(k-1) + B y1_k and y2_k = C s_k, with A = [[1 - alpha, (1 - alpha) Ts], [-beta/Ts, 1 - beta]],
    B = [alpha, beta/Ts], C = [0, 1] (``_alpha_beta`` written out): the sum of the squared impulse response
    is C W C^T with W = A W A^T + B B^T, and the step response is iterated to its peak (it decays: the
    filter is stable for 2 alpha + beta < 4)."""
    A = np.array([[1.0 - alpha, (1.0 - alpha) * ts], [-beta / ts, 1.0 - beta]])
    B = np.array([alpha, beta / ts])
    W = np.linalg.solve(np.eye(4) - np.kron(A, A), np.outer(B, B).ravel()).reshape(2, 2)
    radius = float(max(abs(np.linalg.eigvals(A))))
    steps = int(min(1e6, 50.0 / max(1.0 - radius, 1e-12)))  # e^-50 of the slowest mode left
    (a11, a12), (a21, a22) = A.tolist()
    b1, b2 = B.tolist()
    x = v = peak = 0.0
    for _ in range(max(steps, 10)):  # floats: 1e6 steps in a fraction of a second
        x, v = a11 * x + a12 * v + b1, a21 * x + a22 * v + b2
        peak = max(peak, abs(v))
    return peak, math.sqrt(max(float(W[1, 1]), 0.0))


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
