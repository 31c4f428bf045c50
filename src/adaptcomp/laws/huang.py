"""Huang's adaptive observer (2002), (15)-(18).

    theta_hat_i = z_i - g_i(x)
    z_i' = dg_i/dx_n (u - theta_hat^T phi) + sum_{j<n} dg_i/dx_j x_{j+1} - s phi_i
    g_i(x) = int_0^{x_n} q(x_1..x_{n-1}, xi) phi_i(x_1..x_{n-1}, xi) dxi

The g_i are derived here by symbolic integration; dg_i/dx_n = q phi_i exactly.
V' = -e^T Q e - 2 q (phi^T theta_tilde)^2 holds where every g_i is continuously differentiable in
x_1..x_{n-1} (the chain rule of dg_i/dt); a basis that breaks it (sign(x2) on a third-order plant) warns
(:class:`~adaptcomp.laws.proof.ProofWarning`, laws/proof.py).
"""

from __future__ import annotations

import functools
import re
import warnings
from collections.abc import Mapping

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import DerivationError, FormulaError, InputError
from ..expr import constant_symbols, parse, state_symbols
from . import proof, robust
from .base import Law, LawContext, LawEquations, column


def _fold_sign(expr: sp.Expr, x: sp.Symbol) -> sp.Expr:
    """Write Piecewise((-b, x < 0), (b, True)) as sign(x) b, and x sign(x) as |x|.

    sympy integrates sign(xi) and |xi| piecewise; the integral from 0 is
    continuous, so an odd split is exactly sign(x) b.
    """

    def fold(pw):
        if isinstance(pw, sp.Piecewise) and len(pw.args) == 2:
            (a, ca), (b, cb) = pw.args
            if cb == sp.true and ca in (sp.StrictLessThan(x, 0), sp.LessThan(x, 0)):
                if sp.simplify(a + b) == 0:
                    b = sp.factor_terms(sp.expand(b))
                    q, rem = sp.div(b, x, x) if b.is_polynomial(x) else (None, None)
                    if q is not None and rem == 0:
                        return sp.Abs(x) * q
                    return sp.sign(x) * b
                if sp.simplify(a - b) == 0:
                    return b
        return pw

    return sp.expand(expr.replace(lambda e: isinstance(e, sp.Piecewise), fold)) if expr.has(sp.Piecewise) else expr


def huang_g(q: sp.Expr, phi: list[sp.Expr], x: list[sp.Symbol]) -> list[sp.Expr]:
    """g_i = int_0^{x_n} q phi_i dxi, as closed forms; DerivationError if none exists."""
    xn = x[-1]
    xi = sp.Symbol("xi", real=True)
    out = []
    for i, ph in enumerate(phi):
        integrand = (q * ph).subs(xn, xi)
        g = sp.integrate(integrand, (xi, 0, xn))
        if g.has(sp.Integral):
            raise DerivationError(
                f"huang: g{i + 1} = integral from 0 to {xn} of q*phi{i + 1} = {sp.sstr(q * ph)} d{xn} has no "
                "closed form that sympy can find; choose another gain function q (q = 1 always works "
                "when phi has elementary antiderivatives) or another basis",
                field="q",
            )
        g = _fold_sign(sp.simplify(g) if not g.has(sp.Piecewise) else g, xn)
        out.append(g)
    return out


class Huang(Law):
    """Huang's adaptive observer with gain function q(x) > 0.

    Lyapunov function V = e^T P e + theta_tilde^T theta_tilde, with
    V' = -e^T Q e - 2 q (phi^T theta_tilde)^2 (docs/math.md).

    Parameters
    ----------
    q : str
        The gain function q(x) > 0 as a formula over x1..xn (the paper: "1").
    constants : mapping of str to float, optional
        Named constants of q.
    theta_hat0 : sequence of float, optional
        The initial estimate; z(0) = theta_hat0 + g(x(0)).
    sigma : float, optional
        sigma-modification: a leakage -sigma theta_hat in z' (>= 0; 0 = none).
    e_mod : float, optional
        e-modification: a leakage -nu |s| theta_hat in z', nu = e_mod (>= 0; 0 = none).
    projection : (lo, hi), optional
        A box for theta_hat = z - g(x): two numbers or two lists of r numbers, lo < hi.
    dead_zone : float, optional
        A dead zone on the s of the term -s phi: s_a = sgn(s) max(|s| - d, 0), d >= 0.
    """

    name = "huang"

    def __init__(self, q: str = "1", constants: Mapping[str, float] | None = None, theta_hat0=None, *,
                 sigma=None, e_mod=None, projection=None, dead_zone=None):  # fmt: skip
        super().__init__(theta_hat0)
        self._set_robust(sigma, e_mod, projection, dead_zone)
        if not isinstance(q, str):
            q = repr(q) if isinstance(q, (int, float)) and not isinstance(q, bool) else q
        if not isinstance(q, str):
            raise InputError(f"q must be a formula such as '1' or '1 + x1**2', got {check.show(q)}", field="q")
        self.q = q
        self.constants = dict(constants or {})
        # parse now (with the most states the formula names) to report errors where they are given
        self._parse(max(self._state_indices() or [1]))

    def _state_indices(self) -> list[int]:
        """The i of every state x_i that q names."""
        return [int(n[1:]) for n in _names(self.q) if n[0] == "x" and n[1:].isdigit() and n not in self.constants]

    def _parse(self, n: int):
        consts = constant_symbols(self.constants, field="constants", reserved={f"x{i + 1}" for i in range(n)} | {"t"})
        return _parsed(self.q, n, tuple(consts)), consts

    def check_plant(self, plant) -> None:
        over = sorted(i for i in self._state_indices() if i > plant.n)
        if over:
            raise InputError(
                f"huang gain q(x) {check.show(self.q)} uses x{over[0]}, but the plant has order {plant.n}", field="q"
            )
        expr, consts = self._parse(plant.n)
        # q > 0 (18): decided symbolically where sympy can, else checked on points of the state space
        vals = {c: float(self.constants[n]) for n, c in consts.items()}
        qv = expr.subs(vals)
        if qv.is_number:
            value = complex(sp.N(qv))
            if not (value.imag == 0 and value.real > 0):
                raise InputError(f"huang gain q must be > 0 (condition (18)), got q = {_number(value)}", field="q")
            return
        if qv.is_positive:  # e.g. exp(x2**3), 1 + x1**2: true for every real x
            return
        xs = state_symbols(plant.n)
        bad = _first_nonpositive(qv, xs)
        if bad is not None:
            point, value = bad
            raise InputError(
                f"huang gain q(x) = {check.show(self.q)} must be > 0 for every x (condition (18)); "
                f"at x = {point} it is {value}",
                field="q",
            )

    def check_initial(self, plant, x0: np.ndarray) -> None:
        """q(x0) > 0: condition (18) where the run starts."""
        expr, consts = self._parse(plant.n)
        vals = {c: float(self.constants[n]) for n, c in consts.items()}
        xs = state_symbols(plant.n)
        q = expr.subs(vals)
        if q.is_number or q.is_positive:
            return  # decided by check_plant
        try:
            fast = complex(_in_doubles(q, tuple(xs))(*[float(v) for v in x0]))
        except (ValueError, OverflowError, ZeroDivisionError):
            fast = complex(float("nan"))
        if fast.imag == 0 and fast.real > 0:
            return
        value = sp.N(q.subs({x: sp.Rational(float(v)) for x, v in zip(xs, x0)}), 30)
        if not (value.is_real and value > 0):
            shown = _number(complex(value)) if value.is_finite is not False else "not finite"
            raise InputError(
                f"huang gain q(x) = {check.show(self.q)} must be > 0 (condition (18)); at x0 = "
                f"{[float(v) for v in x0]} it is {shown}",
                field="q",
            )

    def caveats(self, plant) -> list[str]:
        """Where V' = -e^T Q e - 2 q (phi^T theta_tilde)^2 fails: a g_i not continuously differentiable in
        x_1..x_{n-1} (docs/math.md, "Huang's observer")."""
        if plant.n < 2 or not plant.phi:
            return []
        q, _ = self._parse(plant.n)
        try:
            found = _gaps(q, tuple(plant.phi), plant.n)
        except DerivationError:  # no g to judge: the run refuses the law with this error
            return []
        head = f"huang: V' = {_VDOT} {_where(plant.n)}"
        return [f"{head}; {gap}: " + ("theta_hat = z - g(x) jumps when the state crosses it, and V can rise there"
                if gap.jumps else "the identity is not proven there") for gap in found]  # fmt: skip

    def check_loop(self, plant, control) -> None:
        """Warn (:class:`~adaptcomp.laws.proof.ProofWarning`) where the plant's g_i break V'."""
        for message in self.caveats(plant):
            warnings.warn(message, proof.ProofWarning, stacklevel=4)

    def parameters(self, plant) -> dict[str, np.ndarray]:
        return {**super().parameters(plant), **{f"c_{n}": np.array([float(v)]) for n, v in self.constants.items()}}

    def equations(self, ctx: LawContext) -> LawEquations:
        q, consts = self._parse(ctx.n)
        named = {ctx.param(f"c_{name}")[0]: sp.Symbol(name) for name in consts}
        q = q.subs({c: ctx.param(f"c_{name}")[0] for name, c in consts.items()})
        x = ctx.x
        g = huang_g(q, ctx.phi_expr, x)
        th0 = ctx.param("theta_hat0")
        z = column(ctx.state("z", ctx.r))
        theta_hat = [z[i] - g[i] for i in range(ctx.r)]
        residual = ctx.u - sum(th * ph for th, ph in zip(ctx.theta_hat, ctx.phi))
        R = self.robust
        sa, lam = R.signal(ctx), R.leakage(ctx)
        dz = []
        for i in range(ctx.r):
            drift = sum(sp.diff(g[i], x[j]) * x[j + 1] for j in range(ctx.n - 1))
            dz.append(q * ctx.phi[i] * residual + drift - sa * ctx.phi[i])

        project = None
        box = R.bounds(ctx)
        if box is not None:  # theta_hat = clip(z - g(x)); z reset to theta_hat + g(x) only when it moved
            lo, hi = box
            project = [
                sp.Piecewise(
                    (z[i], robust.inside(z[i] - g[i], lo[i], hi[i])),
                    (robust.clip(z[i] - g[i], lo[i], hi[i]) + g[i], True),
                )
                for i in range(ctx.r)
            ]
        z0 = [th0[i] + g[i] for i in range(ctx.r)]
        seat = [ctx.theta_hat[i] + g[i] for i in range(ctx.r)]  # z = theta_hat + g(x), as z(0)
        e = column(ctx.e)
        tt = column(ctx.theta_hat) - column(ctx.theta)
        V = (e.T * ctx.P * e)[0] + (tt.T * tt)[0]
        found = proof.gaps({f"g{i + 1}": gi.subs(named) for i, gi in enumerate(g)}, x[:-1]) if ctx.n > 1 else []
        return LawEquations(
            theta_hat=theta_hat,
            dz=dz,
            z0=z0,
            V=V,
            V_text="e^T P e + theta_tilde^T theta_tilde",
            Vdot=_VDOT + (" + the modifications' terms (docs/math.md)" if R.present else ""),
            Vdot_where="; ".join([_where(ctx.n), *map(str, found)]) if ctx.n > 1 else "",
            project=project,
            seat=seat,
            dz_extra=None if lam is None else [-lam * th for th in ctx.theta_hat],  # the leakage -lambda theta_hat
            derived={"q(x)": q.subs(named), **{f"g{i + 1}(x)": gi.subs(named) for i, gi in enumerate(g)}},
        )


_VDOT = "-e^T Q e - 2 q (phi^T theta_tilde)^2"


def _where(n: int) -> str:
    """The condition of V': "holds where every g_i is continuously differentiable in x1..x{n-1}"."""
    states = [f"x{j + 1}" for j in range(n - 1)]
    shown = ", ".join(states) if n <= 3 else f"x1..x{n - 1}"
    return f"holds where every g_i is continuously differentiable in {shown}"


@functools.lru_cache(maxsize=256)
def _gaps(q: sp.Expr, phi: tuple, n: int) -> list:
    """Where the g_i of q and phi are not continuously differentiable in x_1..x_{n-1} (cached: simulate() in a
    loop integrates once)."""
    x = state_symbols(n)
    g = huang_g(q, list(phi), x)
    return proof.gaps({f"g{i + 1}": gi for i, gi in enumerate(g)}, x[:-1])


def _points(n: int) -> np.ndarray:
    """Where q is checked: the origin, the axes and a grid out to 1e3, and random points of the box |x| <= 10."""
    levels = np.array([0.0, 1e-6, 1e-3, 0.1, 0.5, 1.0, 2.0, 10.0, 100.0, 1e3])
    levels = np.concatenate([levels, -levels[1:]])
    axes = np.zeros((n * levels.size, n))
    for i in range(n):
        axes[i * levels.size : (i + 1) * levels.size, i] = levels
    grid = np.stack(np.meshgrid(*[levels[:: 3 if n > 2 else 1]] * min(n, 4), indexing="ij"), -1).reshape(-1, min(n, 4))
    grid = np.pad(grid, ((0, 0), (0, n - grid.shape[1])))
    rand = np.random.default_rng(0).uniform(-10, 10, size=(2000, n))
    return np.concatenate([axes, grid, rand])


def _first_nonpositive(q: sp.Expr, xs: list[sp.Symbol]):
    """The first point where q is not > 0 and its value, or None.

    Points where doubles say "not > 0" are evaluated again exactly (sympy, 30 digits), so that an
    underflow (exp(-1000) is 0.0 in doubles) is not taken for a zero.
    """
    f = sp.lambdify(xs, q, modules="numpy")
    pts = _points(len(xs))
    with np.errstate(all="ignore"):
        try:
            v = np.broadcast_to(np.asarray(f(*pts.T), dtype=complex), (pts.shape[0],))
        except Exception:  # noqa: BLE001 - numpy lacks a function of q: every point is checked exactly
            v = np.zeros(pts.shape[0], dtype=complex)
    suspects = np.flatnonzero(~((v.imag == 0) & (v.real > 0)))
    for i in suspects[:200]:
        point = pts[i]
        exact = sp.N(q.subs(dict(zip(xs, [sp.Rational(float(c)) for c in point]))), 30)
        if not (exact.is_real and exact > 0):
            shown = _number(complex(exact)) if exact.is_finite is not False else "not finite"
            return [float(f"{c:.6g}") for c in point], shown
    return None


@functools.lru_cache(maxsize=256)
def _parsed(q: str, n: int, constants: tuple) -> sp.Expr:
    """q parsed over x1..xn and the named constants (cached: simulate() in a loop parses once)."""
    x = state_symbols(n)
    symbols = {**{f"x{i + 1}": s for i, s in enumerate(x)}, **constant_symbols(dict.fromkeys(constants, 0.0),
               field="constants", reserved=set())}  # fmt: skip
    try:
        return parse(q, symbols, what="huang gain q(x)")
    except FormulaError as exc:
        exc.field = "q"
        raise


@functools.lru_cache(maxsize=256)
def _in_doubles(q: sp.Expr, xs: tuple):
    """q as a function of floats (cached: simulate() in a loop lambdifies once)."""
    return sp.lambdify(xs, q, modules="math")


def _number(value: complex) -> str:
    return f"{value.real:.6g}" if value.imag == 0 else f"{value.real:.6g}{value.imag:+.6g}j (not real)"


def _names(text: str) -> set[str]:
    return set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text))
