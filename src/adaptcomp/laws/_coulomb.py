"""What the three friction observers share (docs/math.md, (7)-(14)).

They estimate one Coulomb coefficient of x2' = u - theta sgn(x2), so they
apply to n = 2 with phi = [sgn(x2)] only.  Each is

    theta_hat = z - g(|x2|),   z' = g'(|x2|) (u - theta_hat sgn x2) sgn x2  [+ coupling]

with an increasing g of v = |x2|; along solutions theta_tilde' = -g'(|x2|) theta_tilde
(where x2 != 0), whatever g is.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import InputError, NotApplicable
from ..expr import constant_symbols, parse
from .base import Law, LawContext, LawEquations

V = sp.Symbol("v", nonnegative=True, real=True)


def derivative(g: sp.Expr) -> sp.Expr:
    """g'(v), with v**m * m / v written as m v**(m - 1) so that it stays finite at v = 0 for m >= 1."""
    return sp.powsimp(sp.diff(g, V), force=True)


def require_coulomb_plant(law: Law, plant) -> None:
    """The friction observers need n = 2 and phi = [sgn(x2)] (the caller says which laws do apply)."""
    ok = plant.n == 2 and plant.r == 1 and sp.simplify(plant.phi[0] - sp.sign(plant.x[1])) == 0
    if not ok:
        raise NotApplicable(
            f"law {law.name!r} estimates one Coulomb coefficient: it applies only to a plant of order 2 "
            f"with basis ['sign(x2)'] (x2' = u - theta sgn(x2)); this plant has order {plant.n} and basis "
            f"{plant.basis}.",
            field="law",
        )


class CoulombObserver(Law):
    """Base of friedland_park, yazdizadeh_khorasani and liao_chien."""

    applies_to = "order 2 with phi = [sgn(x2)] (one Coulomb coefficient)"
    coupling = False  # liao_chien adds - 2 s sgn(x2) to z'

    def _init_g(self, g: str, constants, k_max: float, v_max: float) -> None:
        """The settings shared by the observers that take a user's g(v)."""
        self.constants = dict(constants or {})
        self.g = parse_g(g, self.constants, self.name)
        self.k_max = check.real("k_max", k_max, positive=True)
        self.v_max = check.real("v_max", v_max, positive=True)

    @property
    def g_text(self) -> str:
        """g(v) as the messages show it."""
        return repr(self.g)

    def g_expr(self, consts: dict[str, sp.Symbol]) -> sp.Expr:
        """g as a sympy expression in v (the observers with a user's g; Friedland-Park overrides it)."""
        return parse(self.g, {"v": V, **consts}, what=f"{self.name} g(v)")

    # -- g as a formula in v ------------------------------------------------
    def _constants(self) -> dict[str, sp.Symbol]:
        return constant_symbols(getattr(self, "constants", {}), field="constants", reserved={"v"})

    def numeric_g(self):
        """g and g' as numpy functions of v with the constants' values substituted."""
        consts = self._constants()
        g = self.g_expr(consts)
        vals = {c: float(self.constants[n]) for n, c in consts.items()} if consts else {}
        vals.update(self._numeric_subs())
        g = g.subs(vals)
        dg = derivative(g)
        return (sp.lambdify(V, g, modules="numpy"), sp.lambdify(V, dg, modules="numpy"), g, dg)

    def _numeric_subs(self) -> dict:
        return {}

    def check_plant(self, plant) -> None:
        require_coulomb_plant(self, plant)
        self.check_conditions()

    def check_conditions(self) -> None:
        """Subclasses check their conditions on g over [0, v_max]."""

    def _grid(self, v_max: float) -> np.ndarray:
        return np.linspace(0.0, v_max, 4001)

    def _eval(self, f, v):
        with np.errstate(all="ignore"):
            return np.broadcast_to(np.asarray(f(v), dtype=float), v.shape)

    def check_g(self, *, k_min: float | None, k_max: float, v_max: float, strict_max: bool) -> None:
        fg, fdg, g, dg = self.numeric_g()
        v = self._grid(v_max)
        gv, dgv = self._eval(fg, v), self._eval(fdg, v)
        bad = np.flatnonzero(~np.isfinite(gv) | ~np.isfinite(dgv))
        if bad.size:
            raise InputError(
                f"{self.name}: g(v) = {self.g_text} is not finite at v = {v[bad[0]]:.6g} (g' = {sp.sstr(dg)})",
                field="g",
            )
        dec = np.flatnonzero(np.diff(gv) <= 0)
        if dec.size:
            raise InputError(
                f"{self.name}: g(v) = {self.g_text} must be increasing (condition 1), but "
                f"g({v[dec[0] + 1]:.6g}) = {gv[dec[0] + 1]:.6g} <= g({v[dec[0]]:.6g}) = {gv[dec[0]]:.6g}",
                field="g",
            )
        lo = k_min if k_min is not None else 0.0
        low = np.flatnonzero(dgv < lo) if k_min is not None else np.flatnonzero(dgv <= 0)
        if low.size:
            cond = f"{k_min:g} = K_min <= g'(v)" if k_min is not None else "0 < g'(v)"
            raise InputError(
                f"{self.name}: the condition {cond} fails at v = {v[low[0]]:.6g}, where "
                f"g'(v) = {sp.sstr(dg)} = {dgv[low[0]]:.6g}",
                field="g",
            )
        high = np.flatnonzero(dgv >= k_max if strict_max else dgv > k_max)
        if high.size:
            op = "<" if strict_max else "<="
            raise InputError(
                f"{self.name}: the condition g'(v) {op} K_max = {k_max:g} fails at v = "
                f"{v[high[0]]:.6g}, where g'(v) = {sp.sstr(dg)} = {dgv[high[0]]:.6g}",
                field="g",
            )

    # -- equations ----------------------------------------------------------
    def equations(self, ctx: LawContext):
        consts = self._constants()
        g = self.g_expr(consts)
        shown = g.subs({c: sp.Symbol(n) for n, c in consts.items()})
        subs = {c: ctx.param(f"c_{n}")[0] for n, c in consts.items()}
        subs.update(self._param_subs(ctx))
        g = g.subs(subs)
        dg = derivative(g)
        x2 = ctx.x[1]
        sgn = sp.sign(x2)
        g_x, dg_x = g.subs(V, sp.Abs(x2)), dg.subs(V, sp.Abs(x2))
        th0 = ctx.param("theta_hat0")
        (z,) = ctx.state("z", 1)
        theta_hat = z - g_x
        dz = dg_x * (ctx.u - ctx.theta_hat[0] * sgn) * sgn
        if self.coupling:
            dz = dz - 2 * ctx.s * sgn
        tt = ctx.theta_hat[0] - ctx.theta[0]
        if self.coupling:
            e = sp.Matrix(ctx.e)
            Vf = (e.T * ctx.P * e)[0] + tt**2 / 2
            vt, vdot = "e^T P e + (1/2) theta_tilde^2", "-e^T Q e - g'(|x2|) theta_tilde^2"
        else:
            Vf = tt**2
            vt, vdot = "theta_tilde^2", "-2 g'(|x2|) theta_tilde^2"
        return LawEquations(
            theta_hat=[theta_hat],
            dz=[dz],
            z0=[th0[0] + g_x],
            seat=[ctx.theta_hat[0] + g_x],  # z = theta_hat + g(|x2|), as z(0)
            V=Vf,
            V_text=vt,
            Vdot=vdot,
            derived={"g(v)": sp.sstr(shown), "g'(v)": sp.sstr(derivative(shown))},
        )

    def _param_subs(self, ctx) -> dict:
        return {}

    def parameters(self, plant):
        return {
            **super().parameters(plant),
            **{f"c_{n}": np.array([float(v)]) for n, v in getattr(self, "constants", {}).items()},
        }


def parse_g(text: str, constants: Mapping[str, float] | None, name: str) -> str:
    """Check a g(v) formula where it is given; return the text."""
    if not isinstance(text, str):
        raise InputError(f"{name}: g must be a formula in v = |x2| such as '2*v', got {check.show(text)}", field="g")
    consts = constant_symbols(constants or {}, field="constants", reserved={"v"})
    try:
        expr = parse(text, {"v": V, **consts}, what=f"{name} g(v)")
    except InputError as exc:
        exc.field = "g"
        raise
    if V not in expr.free_symbols:
        raise InputError(
            f"{name}: g(v) = {check.show(text)} does not depend on v; it must be increasing in v = |x2|", field="g"
        )
    return text
