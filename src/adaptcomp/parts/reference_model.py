"""A reference model (prefilter): any command r(t) becomes a desired state x^d with n derivatives.

A step, a square wave, a ramp-and-hold or measured samples have no n derivatives, but the
linearizing control needs x1d^(n). The reference model of order n,

    x1d^(n) = a_0 (r - x1d) - a_1 x1d' - ... - a_{n-1} x1d^(n-1),

with s^n + a_{n-1} s^(n-1) + ... + a_0 = prod (s - p_i) for stable poles p_i (unit DC gain),
integrates alongside the loop: its n states are x^d = [x1d, ..., x1d^(n-1)], and x1d^(n) is
computed from them and r(t). This is the reference model of model-reference adaptive control
(``docs/math.md``, "Reference model").

The command is a formula in t (discontinuous ones are fine: no derivative is taken), or samples
(t_i, r_i) given inline or read from a CSV file, interpolated linearly or held.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import FormulaError, InputError
from ..expr import TIME, constant_symbols, parse
from .reference import first_nonfinite, span_passed, span_to_check

INTERPOLATIONS = ("linear", "hold")
MAX_SAMPLES = 1_000_000
MAX_FILE_BYTES = 64 * 2**20
RESOLVED = 0.5  # h |p| up to which a step resolves a filter's pole (RK4: 4e-4 off e^(h p) per step)


class Interpolated(sp.Function):
    """r(t) from samples held in the parameter vector: Interpolated(t, offset, count, hold).

    The code printer turns it into a call of the kernel's ``sampled`` helper; ``offset`` is
    where the m times (then the m values) start in the parameter vector.
    """

    nargs = 4
    is_real = True


@dataclass
class RefEquations:
    """What a reference contributes to the loop (see :meth:`ReferenceModel.loop_equations`)."""

    ref_assignments: list[tuple[sp.Symbol, sp.Expr]]  # functions of t only (computed per stage time)
    assignments: list[tuple[sp.Symbol, sp.Expr]] = field(default_factory=list)  # before e
    states: list[sp.Symbol] = field(default_factory=list)
    derivatives: list[sp.Expr] = field(default_factory=list)
    initial: list[sp.Expr] = field(default_factory=list)
    state_names: list[str] = field(default_factory=list)


class ReferenceModel:
    """x^d from a command r(t) through a stable linear filter of the plant's order n.

    Parameters
    ----------
    command : str, optional
        r(t) as a formula in t and named constants, e.g. ``"A*sign(sin(w*t))"`` (a square
        wave), ``"min(t, 1)"`` (a ramp and hold), ``"1"`` (a step at t0).
    samples : sequence of [t, r] pairs, optional
        r(t) from samples (times increasing), instead of a formula.
    file : str or Path, optional
        A CSV file of samples: two columns t, r (a header line is allowed), instead of a formula.
    interpolation : {"linear", "hold"}
        Between samples: straight lines, or the last value held; before the first and after
        the last sample r is held at the end value.
    bandwidth : float, optional
        All n poles at -bandwidth (rad/s): the filter (bandwidth / (s + bandwidth))^n.
        10 by default, unless ``poles`` are given.
    poles : sequence of complex, optional
        The n poles of the filter (negative real parts; complex ones in conjugate pairs).
    constants : mapping of str to float, optional
        Named constants of the command formula (changeable without recompiling).
    xd0 : sequence of float, optional
        The filter's initial state [x1d, x1d', ..., x1d^(n-1)] at t0; by default at rest at
        the command, [r(t0), 0, ..., 0], so the run starts without a jump.

    Examples
    --------
    >>> ref = ReferenceModel("sign(sin(t))", bandwidth=20)
    >>> ref.coefficients(2).tolist()
    [400.0, 40.0]
    """

    def __init__(self, command: str | None = None, *, samples=None, file: str | Path | None = None,
                 interpolation: str = "linear", bandwidth: float | None = None, poles=None,
                 constants: Mapping[str, float] | None = None, xd0=None):  # fmt: skip
        given = [k for k, v in (("command", command), ("samples", samples), ("file", file)) if v is not None]
        if len(given) != 1:
            raise InputError(
                "give the command as one of command = 'formula', samples = [[t, r], ...] or file = 'r.csv', not "
                + (" and ".join(given) if given else "none"),
                field=given[1] if len(given) > 1 else "command",
            )
        if interpolation not in INTERPOLATIONS:
            raise InputError(
                f"interpolation must be one of {', '.join(INTERPOLATIONS)}, got {check.show(interpolation)}",
                field="interpolation",
            )
        if bandwidth is not None and poles is not None:
            raise InputError("give bandwidth or poles, not both", field="poles")
        self.command, self.file, self.interpolation = command, (None if file is None else str(file)), interpolation
        self.bandwidth = None if bandwidth is None else check.real("bandwidth", bandwidth, positive=True)
        self.poles = poles
        if poles is not None:
            from .control import gains_from_poles

            self._a = gains_from_poles(poles)  # the characteristic polynomial's coefficients a_0..a_{n-1}
        self.xd0 = None if xd0 is None else check.vector("xd0", xd0)
        self.constant_symbols = constant_symbols(constants, field="constants", reserved={"t"})
        self.constants = dict(constants or {})
        self.samples = None
        if command is not None:
            try:
                self.expr = parse(command, {"t": TIME, **self.constant_symbols}, what="command r(t)")
            except FormulaError as exc:
                exc.field = "command"
                raise
        else:
            self.samples = _read_samples(file) if file is not None else _check_samples("samples", samples)
            self.expr = None

    # -- the filter ----------------------------------------------------------------------
    def coefficients(self, n: int) -> np.ndarray:
        """a_0..a_{n-1} of s^n + a_{n-1} s^(n-1) + ... + a_0 for a plant of order n."""
        if self.poles is not None:
            if self._a.size != n:
                raise InputError(
                    f"the reference model has {self._a.size} poles but the plant has order {n}; give {n} poles",
                    field="poles",
                )
            return self._a.copy()
        w = self.bandwidth if self.bandwidth is not None else 10.0
        return np.poly([-w] * n)[1:][::-1].real.copy()

    @property
    def formula(self) -> str:
        """How the command is given, for tables and reports."""
        if self.command is not None:
            return f"filtered {self.command}"
        return f"filtered samples ({len(self.samples)} points{', ' + self.file if self.file else ''})"

    def derivatives(self, n: int) -> list[sp.Expr]:
        """The command itself (its derivatives are the filter's states, not formulas)."""
        return [self.expr if self.expr is not None else sp.Symbol("r_samples")]

    def check_span(self, t0: float, t_end: float, n: int, samples: int = 2001) -> None:
        """Refuse a command formula that is not finite and real on [t0, t_end]."""
        self.coefficients(n)
        todo = span_to_check(self, t0, t_end, samples) if self.expr is not None else None
        if todo is None:
            return
        values, key = todo
        t = first_nonfinite(self.expr.subs(values), np.linspace(t0, t_end, samples))
        if t is not None:
            raise InputError(
                f"command r(t) = {check.show(self.command)} is not a finite real number at t = {t:.6g} "
                f"(checked on [{t0:g}, {t_end:g}])",
                field="command",
            )
        span_passed(self, key)

    # -- bounds of the filter, before a run -------------------------------------------------
    def poles_of(self, n: int) -> np.ndarray:
        """The filter's n poles (the roots of s^n + a_{n-1} s^(n-1) + ... + a_0; -bandwidth exactly, n times)."""
        a = self.coefficients(n)  # checks the order
        if self.poles is None:
            return np.full(n, -(self.bandwidth if self.bandwidth is not None else 10.0), dtype=complex)
        return np.roots(np.r_[1.0, a[::-1]])

    def command_values(self, t0: float, t_end: float, samples: int = 2001) -> np.ndarray | None:
        """r(t) on [t0, t_end] (the samples themselves for sampled commands), or None if it cannot be evaluated."""
        if self.expr is None:
            return self.samples[:, 1].copy()
        values = {c: float(self.constants[name]) for name, c in self.constant_symbols.items()}
        times = np.linspace(t0, t_end, samples)
        try:
            f = sp.lambdify(TIME, self.expr.subs(values), "numpy")
            with np.errstate(all="ignore"):
                r = np.broadcast_to(np.asarray(f(times), dtype=float), times.shape)
        except Exception:  # noqa: BLE001 - a function numpy lacks: no bound from here
            return None
        return r if np.all(np.isfinite(r)) else None

    def state_bound(self, n: int, k: int, t0: float, t_end: float) -> float | None:
        """A bound on |x1d^(k)| over [t0, t_end] from the filter alone (None: none can be given).

        The filter is linear and stable: with the command in [c - R, c + R] (c the middle of its
        range), x1d^(k)(t) is the free response from x^d(t0) - [c, 0, ...] plus the forced
        response of r - c, so |x1d^(k)| <= max |free| + R ||h_k||_1, h_k the impulse response
        of the k-th state (its L1 norm integrated on the span, finely enough for the fastest pole).
        """
        r = self.command_values(t0, t_end)
        if r is None or r.size == 0:
            return None
        a = self.coefficients(n)
        p = self.poles_of(n)
        if not np.all(p.real < 0):
            return None
        lo, hi = float(np.min(r)), float(np.max(r))
        c, R = 0.5 * (lo + hi), 0.5 * (hi - lo)
        A = np.zeros((n, n))
        A[:-1, 1:] = np.eye(n - 1)
        A[-1, :] = -a
        B = np.zeros(n)
        B[-1] = a[0]
        xd0 = self.xd0.copy() if self.xd0 is not None and self.xd0.size == n else np.r_[r[0], np.zeros(n - 1)]
        span = t_end - t0
        slow, fast = float(np.min(-p.real)), float(np.max(np.abs(p)))
        horizon = min(span, (40.0 + 10.0 * n) / slow)
        steps = int(min(1_000_000, max(2000, math.ceil(horizon * fast / 0.02))))
        dtau = horizon / steps
        # about two centres: the command's middle (the smallest R), and x1d(t0) (no free response from rest)
        centres = [(c, R), (float(xd0[0]), float(np.max(np.abs(r - xd0[0]))))]
        Z = np.stack([B] + [xd0 - np.r_[cc, np.zeros(n - 1)] for cc, _ in centres], axis=1)
        vals = _response(A, dtau, steps, Z, k)
        impulse = vals[:, 0]
        l1 = float(np.sum(np.abs(impulse[:-1]) + np.abs(impulse[1:])) * 0.5 * dtau)
        return min(float(np.max(np.abs(vals[:, 1 + i]))) + 1.01 * RR * l1 for i, (_, RR) in enumerate(centres))

    def stable_step(self, n: int, method) -> float:
        """The largest step at which ``method`` (a Butcher tableau) integrates the filter stably."""
        p = self.poles_of(n)
        big = 4.0 / float(np.max(np.abs(p)))  # past every explicit method's region of 4 stages or fewer
        return _stable_scale(method, big * p) * big

    def resolving_step(self, n: int) -> float:
        """The largest step that resolves the filter's fastest pole (h |p| <= :data:`RESOLVED`)."""
        return RESOLVED / float(np.max(np.abs(self.poles_of(n))))

    def coarse_step(self, n: int, h: float, method, *, smaller: str) -> str | None:
        """Why the step resolves the filter too coarsely though stably (h |p| > :data:`RESOLVED`), or None.

        Its transient is then wrong, and at a jump of the command x1d^(n) reaches about a_0 times
        the jump, which a loop integrated at the same step may not follow: the run can diverge at once.
        """
        p = self.poles_of(n)
        fast = float(np.max(np.abs(p)))
        if h * fast <= RESOLVED * (1 + 1e-9):
            return None
        a0 = float(self.coefficients(n)[0])
        if self.poles is None:
            w = self.bandwidth if self.bandwidth is not None else 10.0
            what, ok = f"bandwidth = {w:g}", f"bandwidth <= {w * RESOLVED / (h * fast):.3g}"
        else:
            what, ok = f"fastest pole {complex(p[np.argmax(np.abs(p))]):.4g}", "slower poles"
        return (
            f"the reference model's filter ({what}) is barely resolved at h = {h:.4g}: h |p| = {h * fast:.3g} > "
            f"{RESOLVED} ({method.name} is stable up to h |p| = {self.stable_step(n, method) * fast:.3g}), so its "
            f"transient is inaccurate, and at a jump of the command x1d^({n}) reaches about a_0 = {a0:.3g} times "
            "the jump, which the loop may not follow (the run can diverge at once); give "
            f"{ok}, or a smaller step: h <= {RESOLVED / fast:.3g} ({smaller})"
        )

    def check_step(self, n: int, h: float, method, *, smaller: str) -> None:
        """Refuse a step past the stability limit of the explicit method for the filter's poles.

        ``method`` is the :class:`~adaptcomp.integrators.ButcherTableau` the filter is integrated by;
        ``smaller`` says how the user makes the step smaller (``dt`` or ``controller.substeps``).
        """
        p = self.poles_of(n)
        if np.all(np.abs(stability_function(method, h * p)) <= 1.0 + 1e-12):
            return
        scale = _stable_scale(method, h * p)  # the largest factor of the poles that is stable at h
        fastest = p[np.argmax(np.abs(p))]
        edge = real_axis_limit(method)
        if self.poles is None:
            w = self.bandwidth if self.bandwidth is not None else 10.0
            allowed, field = f"bandwidth <= {w * scale:.4g} rad/s (the largest stable at this step)", "bandwidth"
            what = f"bandwidth = {w:g}"
        else:
            allowed, field = f"poles at most {scale:.3g} times these (the largest stable at this step)", "poles"
            what = f"poles = {np.array2string(p, precision=4)}"
        raise InputError(
            f"the reference model's filter ({what}) diverges under {method.name} at h = {h:.4g}: its fastest pole "
            f"{complex(fastest):.4g} is past the method's stability limit ({method.name} is stable on the real axis "
            f"for h |p| < {edge:.4g}; here h |p| = {h * abs(fastest):.4g}); give {allowed}, or a smaller step: "
            f"h <= {h * scale:.3g} ({smaller})",
            field=field,
        )

    # -- the protocol of a part of the loop ---------------------------------------------
    def structure(self) -> tuple:
        """What changes the compiled code: the command formula or the number of samples and the order."""
        shape = self.command if self.command is not None else ("samples", len(self.samples), self.interpolation)
        return ("reference model", shape, self.xd0 is not None, tuple(sorted(self.constant_symbols)))

    def parameters(self, n: int | None = None) -> dict[str, np.ndarray]:
        """The filter's coefficients (``ref_a``), the samples (``ref_samples``) and the constants."""
        out = {f"ref_c_{k}": np.array([float(v)]) for k, v in self.constants.items()}
        if n is not None:
            out["ref_a"] = self.coefficients(n)
            if self.xd0 is not None:
                if self.xd0.size != n:
                    raise InputError(f"xd0 has {self.xd0.size} values but the plant has order {n}: give "
                                     f"[x1d, ..., x1d^({n - 1})] at t0", field="xd0")  # fmt: skip
                out["ref_xd0"] = self.xd0
        if self.samples is not None:
            out["ref_samples"] = np.concatenate([self.samples[:, 0], self.samples[:, 1]])
        return out

    def loop_equations(self, n: int, xd: list[sp.Symbol], x1d_n: sp.Symbol, consts: Mapping, block) -> RefEquations:
        """The filter as states x^d, their derivatives, x1d^(n) and the initial state (at rest at r(t0)).

        ``block(name, shape)`` hands out the symbols of a parameter block (``ref_a``, ``ref_samples``).
        """
        a = block("ref_a", (n,)).symbols
        r = sp.Symbol("r_cmd", real=True)
        if self.expr is not None:
            command = self.expr.subs(consts)
        else:
            m = len(self.samples)
            samples = block("ref_samples", (2 * m,)).symbols
            offset = sp.Symbol(f"{samples[0].name}__offset", real=True)  # resolved by the printer
            command = Interpolated(TIME, offset, sp.Integer(m), sp.Integer(1 if self.interpolation == "hold" else 0))
        accel = a[0] * (r - xd[0]) - sum(a[i] * xd[i] for i in range(1, n))
        initial = list(block("ref_xd0", (n,)).symbols) if self.xd0 is not None else [r] + [sp.Integer(0)] * (n - 1)
        return RefEquations(
            ref_assignments=[(r, command)],
            assignments=[(x1d_n, accel)],
            states=list(xd),
            derivatives=[xd[i] for i in range(1, n)] + [x1d_n],
            initial=initial,
            state_names=[f"ref_xd{i + 1}" for i in range(n)],
        )

    def __repr__(self) -> str:
        how = repr(self.command) if self.command is not None else f"samples=<{len(self.samples)} points>"
        filt = f"poles={self.poles!r}" if self.poles is not None else f"bandwidth={self.bandwidth or 10.0!r}"
        return f"ReferenceModel({how}, {filt})"


def _response(A: np.ndarray, dtau: float, steps: int, Z: np.ndarray, k: int) -> np.ndarray:
    """Row k of e^{A t} Z at t = j dtau, j = 0..steps, one column of Z each: in blocks of m powers of
    e^{A dtau}, so that Python loops about 2 sqrt(steps) times."""
    from scipy.linalg import expm

    phi = expm(A * dtau)
    m = max(1, int(math.isqrt(steps + 1)))
    powers = [np.eye(A.shape[0])]
    for _ in range(m - 1):
        powers.append(phi @ powers[-1])
    rows = np.stack([P[k] for P in powers])  # (m, n): row k of phi^j
    big = powers[-1] @ phi  # phi^m
    out, cur = [], Z.copy()
    for _ in range((steps + 1 + m - 1) // m):
        out.append(rows @ cur)  # (m, columns): row k of phi^(i m + j) Z
        cur = big @ cur
    return np.concatenate(out)[: steps + 1]


def stability_function(method, z) -> np.ndarray:
    """R(z) = 1 + z b^T (I - z A)^-1 1 of an explicit Runge-Kutta method: y_{k+1} = R(h lambda) y_k for
    y' = lambda y."""
    s = len(method.b)
    A = np.zeros((s, s))
    for i, row in enumerate(method.a):
        A[i + 1, : len(row)] = [float(v) for v in row]
    b = np.array([float(v) for v in method.b])
    z = np.atleast_1d(np.asarray(z, dtype=complex))
    out = np.empty(z.shape, dtype=complex)
    for i, zi in enumerate(z.flat):  # explicit: (I - zA)^-1 = sum_j (zA)^j, a finite sum
        term, acc = np.ones(s, dtype=complex), np.zeros(s, dtype=complex)
        for _ in range(s):
            acc += term
            term = zi * (A @ term)
        out.flat[i] = 1.0 + zi * (b @ acc)
    return out


def _stable_scale(method, z: np.ndarray) -> float:
    """The largest c in (0, 1] with |R(c z)| <= 1 for all z (bisection from the origin)."""
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.all(np.abs(stability_function(method, mid * z)) <= 1.0 + 1e-12):
            lo = mid
        else:
            hi = mid
    return lo


def real_axis_limit(method) -> float:
    """x with |R(-x')| <= 1 for 0 <= x' <= x: the method's stability interval on the negative real axis
    (2 for Euler and Heun, 2.785 for RK4)."""
    return _stable_scale(method, np.array([-10.0])) * 10.0


def _check_samples(name: str, samples) -> np.ndarray:
    arr = check.numbers_array(name, samples)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1:
        raise InputError(f"{name} must be a list of [t, r] pairs, got an array of shape {arr.shape}", field=name)
    if arr.shape[0] > MAX_SAMPLES:
        raise InputError(f"{name} has {arr.shape[0]} samples; at most {MAX_SAMPLES} are allowed", field=name)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must hold finite numbers", field=name)
    if np.any(np.diff(arr[:, 0]) <= 0):
        i = int(np.flatnonzero(np.diff(arr[:, 0]) <= 0)[0])
        raise InputError(f"{name}: the times must increase; t[{i + 1}] = {arr[i + 1, 0]!r} follows "
                         f"t[{i}] = {arr[i, 0]!r}", field=name)  # fmt: skip
    return arr


def _read_samples(file) -> np.ndarray:
    path = Path(file)
    try:
        if path.is_file() and path.stat().st_size > MAX_FILE_BYTES:
            raise InputError(f"the command file {path} is larger than {MAX_FILE_BYTES // 2**20} MB; give at most "
                             f"{MAX_SAMPLES} samples", field="file")  # fmt: skip
        if path.exists() and not path.is_file():
            raise InputError(f"the command file {path} is not a regular file", field="file")
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [row for row in csv.reader(fh) if row and not row[0].lstrip().startswith("#")]
    except FileNotFoundError:
        raise InputError(f"the command file {path} does not exist", field="file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"the command file {path} cannot be read: {exc}", field="file") from None
    values = []
    for i, row in enumerate(rows):
        try:
            values.append([float(row[0]), float(row[1])])
        except (ValueError, IndexError):
            if i == 0:
                continue  # a header line
            raise InputError(f"the command file {path}: line {i + 1} is not two numbers t, r: {row[:3]}",
                             field="file") from None  # fmt: skip
    return _check_samples("file", values)


def sample_values(samples: Sequence, t: np.ndarray, hold: bool) -> np.ndarray:
    """r at the times t from samples (the same rule as the kernel's ``sampled``): for tests and plots."""
    s = np.asarray(samples, dtype=float)
    if hold:
        idx = np.clip(np.searchsorted(s[:, 0], t, side="right") - 1, 0, len(s) - 1)
        return s[idx, 1]
    return np.interp(t, s[:, 0], s[:, 1])
