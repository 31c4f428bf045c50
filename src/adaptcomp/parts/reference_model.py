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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import FormulaError, InputError
from ..expr import TIME, constant_symbols, parse
from .reference import first_nonfinite

INTERPOLATIONS = ("linear", "hold")
MAX_SAMPLES = 1_000_000
MAX_FILE_BYTES = 64 * 2**20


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
        if self.expr is None:
            return
        values = {c: float(self.constants[name]) for name, c in self.constant_symbols.items()}
        t = first_nonfinite(self.expr.subs(values), np.linspace(t0, t_end, samples))
        if t is not None:
            raise InputError(
                f"command r(t) = {check.show(self.command)} is not a finite real number at t = {t:.6g} "
                f"(checked on [{t0:g}, {t_end:g}])",
                field="command",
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
