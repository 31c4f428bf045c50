"""The adaptation gate of a loop: the law's estimate held while adaptation is off, re-seated when it resumes.

The gate knows no law.  It adds r + 1 states to the law's, h (the estimate held) and f (1 while adapting),
and, with ``on`` the schedule's condition (:class:`adaptcomp.parts.adaptation.Adaptation`):

    resume     = on and f == 0
    z_seated   = seat(h)  if resume  else z          (the law's state where its estimate is h: LawEquations.seat)
    theta_hat  = F(z_seated)  if on  else h          (F: the law's estimate)
    z'         = dz(z_seated)  if on  else 0          (and the law's extra terms)
    h' = f' = 0

and writes back, at every evaluation that records the loop (a continuous step's end, a sample's control)
z <- z_seated, h <- theta_hat, f <- on.  While adaptation is on and always was, every signal is the
ungated law's, bit for bit; while it is off theta_hat is h exactly; at a resume it is F(seat(h)) = h to
rounding.  ``docs/math.md``, "Adaptation on and off".
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..errors import InputError
from ..laws.base import state_symbols

__all__ = ["Gate", "build_gate"]


@dataclass
class Gate:
    """What the gate adds to a loop: its states, the writes of an evaluation, and the law's rewritten signals."""

    own: int  # the law's own states (the gate's follow them in the law's part of y)
    held: list[sp.Symbol]  # h
    flag: sp.Symbol  # f
    seated: list[tuple[sp.Symbol, sp.Expr]]  # z_seated, computed before theta_hat
    theta_hat: list[sp.Expr]  # the gated estimate
    dz: list[sp.Expr]  # the gated z' of the law's own states, then 0 for h and f
    dz_extra: list[sp.Expr] | None
    z0: list[sp.Expr]  # h(0) = F(z(0)), f(0) = 1
    writes: list[tuple[sp.Symbol, sp.Symbol | sp.Expr]]  # state <- value, at an evaluation that records
    on: sp.Basic


def build_gate(law_name: str, on, z: list[sp.Symbol], theta_hat_syms: list[sp.Symbol], estimate: list[sp.Expr],
               dz: list[sp.Expr], dz_extra, z0: list[sp.Expr], seat: list[sp.Expr],
               signals: list[tuple[sp.Symbol, sp.Expr]]) -> Gate:  # fmt: skip
    """The gate around a law: ``estimate`` F(z) and ``dz`` as the law states them, ``seat`` its state from an
    estimate (in the symbols ``theta_hat_syms``), ``signals`` its own signals (to write h(0) in the initial state's
    terms)."""
    r = len(theta_hat_syms)
    held = state_symbols("held", r)
    flag = sp.Symbol("z_adapting", real=True)
    if len(seat) != len(z):
        raise InputError(f"adapt: the law {law_name} re-seats {len(seat)} of its {len(z)} states; adaptation "
                         "can be switched only for a law that states its state from an estimate",
                         field="adapt")  # fmt: skip
    resume = sp.And(on, sp.Eq(flag, 0))
    zs = [sp.Symbol(f"{zj.name}_seated", real=True) for zj in z]
    to_held = dict(zip(theta_hat_syms, held))
    seated = [(zs[j], sp.Piecewise((sp.sympify(seat[j]).xreplace(to_held), resume), (z[j], True)))
              for j in range(len(z))]  # fmt: skip
    to_seated = dict(zip(z, zs))
    theta = [sp.Piecewise((sp.sympify(estimate[i]).xreplace(to_seated), on), (held[i], True)) for i in range(r)]
    rates = [sp.Piecewise((sp.sympify(d).xreplace(to_seated), on), (0, True)) for d in dz]
    extra = None
    if dz_extra is not None:
        extra = [sp.Piecewise((sp.sympify(d).xreplace(to_seated), on), (0, True)) for d in dz_extra]
        extra += [sp.Integer(0)] * (r + 1)
    at0 = dict(zip(z, z0))
    sig0 = {}
    for sym, expr in signals:  # the law's own signals at t0, in the initial state's terms
        sig0[sym] = sp.sympify(expr).xreplace(sig0)
    h0 = [sp.sympify(estimate[i]).xreplace(sig0).xreplace(at0) for i in range(r)]
    writes = [*[(z[j], zs[j]) for j in range(len(z))], *zip(held, theta_hat_syms),
              (flag, sp.Piecewise((sp.Integer(1), on), (sp.Integer(0), True)))]  # fmt: skip
    return Gate(
        own=len(z),
        held=held,
        flag=flag,
        seated=seated,
        theta_hat=theta,
        dz=rates + [sp.Integer(0)] * (r + 1),
        dz_extra=extra,
        z0=[*h0, sp.Integer(1)],
        writes=writes,
        on=on,
    )
