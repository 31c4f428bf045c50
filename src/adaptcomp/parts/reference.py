"""The reference trajectory x1d(t) and its derivatives, derived symbolically."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import FormulaError, InputError
from ..expr import TIME, constant_symbols, parse


def first_nonfinite(expr: sp.Expr, times: np.ndarray) -> float | None:
    """The first of ``times`` where a formula in t is not a finite real number, or None.

    A formula that numpy cannot evaluate at all (a function it lacks) gives None: the run will tell.
    """
    f = sp.lambdify(TIME, expr, modules="numpy")
    with np.errstate(all="ignore"):
        try:
            v = np.broadcast_to(np.asarray(f(times), dtype=complex), times.shape)
        except (ValueError, TypeError, ZeroDivisionError, OverflowError):
            return float(times[0])
        except Exception:  # noqa: BLE001 - a function numpy lacks: not checked here
            return None
    bad = np.flatnonzero(~np.isfinite(v) | (v.imag != 0))
    return float(times[bad[0]]) if bad.size else None


def span_to_check(part, *span) -> tuple[dict, tuple] | None:
    """A part's constants by symbol and the key of a check of its formula over ``span`` (t0, t_end, ...), or
    None when the part has passed that check with these constants (simulate() in a loop checks once); the
    check marks its key with :func:`span_passed`."""
    values = {c: float(part.constants[name]) for name, c in part.constant_symbols.items()}
    key = (*map(float, span), *values.values())
    return None if key in part.__dict__.get("_spans_checked", ()) else (values, key)


def span_passed(part, key: tuple) -> None:
    part.__dict__.setdefault("_spans_checked", set()).add(key)


class Reference:
    """A desired position x1d(t) given as a formula in t.

    The desired state x^d = [x1d, x1d', ..., x1d^(n-1)] and the feed-forward
    term x1d^(n) are exact symbolic derivatives of the formula.

    Parameters
    ----------
    x1d : str
        The formula of x1d(t), e.g. ``"cos(t)"`` or ``"A*sin(w*t)"``.
    constants : mapping of str to float, optional
        Named constants of the formula (changeable without recompiling).

    Examples
    --------
    >>> Reference("cos(t)").derivatives(2)
    [cos(t), -sin(t), -cos(t)]
    """

    def __init__(self, x1d: str, constants: Mapping[str, float] | None = None):
        self.x1d = formula = x1d
        self.constant_symbols = constant_symbols(constants, field="constants", reserved={"t"})
        self.constants = dict(constants or {})
        try:
            self.expr = parse(formula, {"t": TIME, **self.constant_symbols}, what="reference x1d(t)")
        except FormulaError as exc:
            if "unknown name 'x" in str(exc):
                raise FormulaError(
                    f"reference x1d(t) {check.show(formula)} may depend only on t and named "
                    "constants, not on the state\n" + str(exc),
                    formula=formula,
                    field="x1d",
                ) from None
            exc.field = "x1d"
            raise

    @property
    def formula(self) -> str:
        """The formula of x1d(t) (the setting ``x1d``)."""
        return self.x1d

    def derivatives(self, n: int) -> list[sp.Expr]:
        """[x1d, x1d', ..., x1d^(n)]: n + 1 expressions in t."""
        out = [self.expr]
        for _ in range(n):
            out.append(sp.diff(out[-1], TIME))
        return out

    def check_span(self, t0: float, t_end: float, n: int, samples: int = 2001) -> None:
        """Refuse a reference that is not finite and real on [t0, t_end], with its n derivatives.

        x1d and its derivatives are evaluated at t0, at t_end and at ``samples`` points between
        (``log(t)`` at t = 0, ``sqrt(t - 1)`` before t = 1, ``asin(10*t)`` after t = 0.1 are
        bad inputs, found here rather than as a divergence of the run).

        Raises
        ------
        InputError
            On ``x1d``, naming the derivative and the first time where it is not finite.
        """
        todo = span_to_check(self, t0, t_end, n, samples)
        if todo is None:
            return
        values, key = todo
        times = np.linspace(t0, t_end, samples)
        names = ["x1d"] + [f"x1d{chr(39) * k}" if k < 4 else f"x1d^({k})" for k in range(1, n + 1)]
        derivatives = self.derivatives(n)
        for k, (name, expr) in enumerate(zip(names, derivatives)):
            if expr.has(sp.DiracDelta, sp.Derivative, sp.Subs):
                raise InputError(
                    f"reference x1d(t) = {check.show(self.formula)} has no derivative of order {k} where it jumps or "
                    f"has a kink ({name} holds an impulse), but the loop of a plant of order {n} needs x1d and "
                    f"{n} derivatives: give it as the command of a reference model instead ([reference] "
                    f"command = {check.show(self.formula)}, bandwidth = 10; the filter makes x^d and its "
                    "derivatives), or smooth it (A*sign(sin(w*t)) as A*tanh(20*sin(w*t)))",
                    field="x1d",
                )
        for name, expr in zip(names, derivatives):
            # the impulses of sign() and abs() in a derivative are zero away from their jumps
            expr = expr.subs(values).replace(lambda e: isinstance(e, sp.DiracDelta), lambda e: sp.Integer(0))
            t = first_nonfinite(expr, times)
            if t is not None:
                raise InputError(
                    f"reference x1d(t) = {check.show(self.formula)}: {name} is not a finite real number at t = {t:.6g}"
                    f" (checked on [{t0:g}, {t_end:g}], the span of the run); choose a reference defined there",
                    field="x1d",
                )
        span_passed(self, key)

    def structure(self) -> tuple:
        """What changes the compiled code: the formula and the names of its constants."""
        return ("reference", self.formula, tuple(sorted(self.constant_symbols)))

    def parameters(self, n: int | None = None) -> dict[str, np.ndarray]:
        """The constants' values (``ref_c_NAME``); ``n`` (the plant's order) is not needed here."""
        return {f"ref_c_{k}": np.array([float(v)]) for k, v in self.constants.items()}

    def __repr__(self) -> str:
        extra = f", constants={self.constants!r}" if self.constants else ""
        return f"Reference({self.formula!r}{extra})"
