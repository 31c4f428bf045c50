"""Fradkov's conditions of a speed-gradient design, checked for a plant and a linearizing control.

For the law :class:`adaptcomp.laws.SpeedGradientDesign` (aim function Q(e, t), pseudo-gradient
term psi), the speed-gradient theorem (the paper's Section III, after Fradkov) keeps every
solution bounded and drives Q to 0 when

* **growth**: inf_t Q(e, t) -> infinity as ||e|| -> infinity;
* **convexity**: w(e, theta_hat, t) is convex in theta_hat;
* **attainability**: w(e, theta, t) <= -rho(Q) with rho(Q) > 0 for Q > 0;
* **pseudo-gradientity**: psi^T grad_theta_hat w >= 0,

where w = (grad_e Q)^T (A e + B theta_tilde^T phi) + dQ/dt. Each is decided symbolically where the
form allows it (a quadratic Q = (1/2) e^T H e: growth iff H > 0, attainability iff A^T H + H A < 0
with rho = c Q; convexity always, as w is affine in theta_hat for this plant class; psi^T grad_w
split into grad_w > 0 and grad_w < 0 for sympy), and otherwise numerically on a stated sampling of
e, t and grad_w, with the worst point found as a witness. A failing condition refuses the law
(:class:`~adaptcomp.errors.DesignError` with the witness and every condition's verdict, its ``report``
the full :class:`DesignReport`); one that cannot be decided warns
(:class:`DesignWarning`) and the run goes on.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from ..errors import DesignError, InputError
from ..expr import TIME
from ..parts.control import LinearizingControl
from ..parts.plant import Plant

__all__ = ["check_design", "DesignReport", "Condition", "DesignWarning", "HOLDS", "FAILS", "UNDECIDED"]

HOLDS, FAILS, UNDECIDED = "holds", "fails", "cannot decide"
GRAD_W = sp.Symbol("grad_w", real=True)  # one component of grad_theta_hat w, in a formula of psi
GAMMA_P = sp.Symbol("gamma_p", real=True)  # the gain psi may name


def error_symbols(n: int) -> list[sp.Symbol]:
    """e1..en, the symbols of an aim function."""
    return [sp.Symbol(f"e{i + 1}", real=True) for i in range(n)]


RADII = (1e-2, 1e-1, 1.0, 10.0, 100.0, 1000.0)
TIMES = (0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 100.0)
N_DIRECTIONS = 64
G_SAMPLES = np.concatenate([-np.logspace(-6, 6, 25), np.logspace(-6, 6, 25)])


class DesignWarning(UserWarning):
    """A condition of a speed-gradient design could only be checked numerically, or not at all.

    Parameters
    ----------
    message : str
        The condition, how it was checked and what was found.
    """

    def __init__(self, message: str):
        super().__init__(message)


@dataclass
class Condition:
    """One of Fradkov's conditions: its verdict, how it was decided, and a witness if it fails."""

    name: str
    verdict: str
    how: str
    witness: dict = field(default_factory=dict)

    def detail(self) -> str:
        """How it was decided, and the witness."""
        text = self.how
        if self.witness:
            text += "; witness: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in self.witness.items())
        return text

    def __str__(self) -> str:
        head, _, tail = self.detail().partition("; witness: ")
        return f"{self.name}: {self.verdict} ({head})" + (f"; witness: {tail}" if tail else "")


@dataclass
class DesignReport:
    """The four conditions of a design, in order: growth, convexity, attainability, pseudo-gradientity."""

    law: str
    conditions: list[Condition]

    @property
    def ok(self) -> bool:
        """No condition fails (some may be undecided)."""
        return all(c.verdict != FAILS for c in self.conditions)

    def __getitem__(self, name: str) -> Condition:
        return next(c for c in self.conditions if c.name == name)

    def __str__(self) -> str:
        return "\n".join(str(c) for c in self.conditions)


def _fmt(v) -> str:
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(f"{float(x):.4g}" for x in np.ravel(v)) + "]"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _directions(n: int) -> np.ndarray:
    """The unit directions of the sampling: +-e_i, then N_DIRECTIONS seeded random ones."""
    rng = np.random.default_rng(0)
    eye = np.eye(n)
    rand = rng.standard_normal((N_DIRECTIONS, n))
    rand /= np.linalg.norm(rand, axis=1, keepdims=True)
    return np.vstack([eye, -eye, rand])


def _quadratic(Q: sp.Expr, e: list[sp.Symbol]) -> np.ndarray | None:
    """H if Q = (1/2) e^T H e exactly (a homogeneous quadratic without t), else None."""
    if Q.free_symbols - set(e):
        return None
    if sp.expand(Q) == 0:
        return np.zeros((len(e), len(e)))
    try:
        poly = sp.Poly(sp.expand(Q), *e)
    except sp.PolynomialError:
        return None
    if not poly.is_homogeneous or poly.total_degree() != 2:
        return None
    H = sp.hessian(Q, e)
    try:
        return np.array(H.evalf(), dtype=float)
    except TypeError:
        return None


def check_design(law, plant: Plant, control: LinearizingControl, *, refuse: bool = True) -> DesignReport:
    """Fradkov's four conditions of a speed-gradient design on a plant and a control.

    Parameters
    ----------
    law : SpeedGradientDesign
        The design (its aim function, psi and gamma_p).
    plant : Plant
        The plant (or the model the law is built from): its order and basis.
    control : LinearizingControl
        The control, whose A gives the error dynamics e' = A e + B theta_tilde^T phi.
    refuse : bool
        True (the default, what a run does): a failing condition raises a
        :class:`~adaptcomp.errors.DesignError` (an :class:`InputError`) naming each failing condition
        with its witness and listing all four verdicts; its ``report`` is the full
        :class:`DesignReport`. False: never raise for a verdict, return the report whatever it says
        (what ``adaptcomp check`` prints; read ``report.ok`` and each condition's ``verdict``).

    Returns
    -------
    DesignReport
        Each condition with its verdict (holds, fails, cannot decide), how it was decided and a witness.

    Raises
    ------
    DesignError
        With ``refuse=True``, when a condition fails.

    Examples
    --------
    >>> import adaptcomp as ac
    >>> law = ac.laws.SpeedGradientDesign(aim="0.5*(4*e1**2 + 2*e1*e2 + e2**2)")
    >>> rep = ac.check_design(law, ac.Plant(2, ["sign(x2)"], [0.3]), ac.LinearizingControl(gains=[10, 5]))
    >>> [c.verdict for c in rep.conditions]
    ['holds', 'holds', 'holds', 'holds']
    """
    if not (hasattr(law, "aim_expr") and hasattr(law, "psi_expr")):  # a SpeedGradientDesign
        raise InputError(f"check_design takes a SpeedGradientDesign law, got {type(law).__name__}", field="law")
    if not isinstance(plant, Plant) or not isinstance(control, LinearizingControl):
        raise InputError("check_design(law, plant, control): plant must be an adaptcomp.Plant and control an "
                         "adaptcomp.LinearizingControl", field="plant")  # fmt: skip
    control.check_order(plant.n)
    law.check_plant(plant)
    n, r = plant.n, plant.r
    e = error_symbols(n)
    A = control.A
    consts = law.constant_values()
    if law.is_lyapunov:
        H0 = control.P()
        Q = sp.Rational(1, 2) * sum(float(H0[i, j]) * e[i] * e[j] for i in range(n) for j in range(n))
        H = H0
    else:
        Q = law.aim_expr(n).subs(consts)
        H = _quadratic(Q, e)
    conds = [_growth(Q, e, H), _convexity(Q, e, r), _attainability(Q, e, H, A),
             _pseudo_gradient(law, e, r, consts)]  # fmt: skip
    report = DesignReport(law=repr(law), conditions=conds)
    if refuse:
        bad = [c for c in conds if c.verdict == FAILS]
        if bad:
            failing = "; ".join(f"Fradkov's {c.name} condition fails: {c.detail()}" for c in bad)
            verdicts = ", ".join(f"{c.name} {c.verdict}" for c in conds)
            raise DesignError(f"sg_design: {failing} (the four conditions: {verdicts})", report=report,
                              field="psi" if bad[0].name == "pseudo-gradientity" else "aim")  # fmt: skip
    return report


def _numeric(expr: sp.Expr, e: list[sp.Symbol]):
    """expr as a NumPy function of (E, T), E of shape (m, n), T of shape (m,)."""
    f = sp.lambdify([*e, TIME], expr, modules="numpy")

    def call(E, T):
        with np.errstate(all="ignore"):
            out = f(*E.T, T)
        return np.broadcast_to(np.asarray(out, dtype=float), (E.shape[0],))

    return call


def _grid(n: int, radii, times) -> tuple[np.ndarray, np.ndarray]:
    D = _directions(n)
    E = np.concatenate([R * D for R in radii for _ in times])
    T = np.concatenate([np.full(D.shape[0], t) for _ in radii for t in times])
    return E, T


def _sampling_text(n: int, radii, times) -> str:
    return (f"{2 * n + N_DIRECTIONS} directions of e (the axes and {N_DIRECTIONS} seeded random), |e| in "
            f"{list(radii)}" + (f", t in {list(times)}" if len(times) > 1 else ""))  # fmt: skip


def _growth(Q, e, H) -> Condition:
    name = "growth"
    if H is not None:
        lam, vec = np.linalg.eigh((H + H.T) / 2)
        if lam[0] > 1e-12 * max(1.0, abs(lam[-1])):
            return Condition(name, HOLDS, f"symbolic: Q = (1/2) e^T H e with H positive definite, eigenvalues "
                             f"{_fmt(lam)}")  # fmt: skip
        d = vec[:, 0] / np.linalg.norm(vec[:, 0])
        return Condition(name, FAILS, f"symbolic: Q = (1/2) e^T H e with H not positive definite, eigenvalues "
                         f"{_fmt(lam)}: along e = R d, Q = {lam[0] / 2:.4g} R^2 does not grow",
                         {"direction d": d})  # fmt: skip
    n = len(e)
    times = TIMES if TIME in Q.free_symbols else (0.0,)
    radii = (10.0, 100.0, 1000.0)
    f = _numeric(Q, e)
    D = _directions(n)
    q = np.empty((3, D.shape[0]))
    for a, R in enumerate(radii):
        vals = np.stack([f(R * D, np.full(D.shape[0], t)) for t in times])
        q[a] = np.min(vals, axis=0)
    how = f"numerical: inf over t of Q(R d) at R = 10, 100, 1000 on {_sampling_text(n, radii, times)}"
    if not np.all(np.isfinite(q)):
        j = int(np.flatnonzero(~np.all(np.isfinite(q), axis=0))[0])
        return Condition(name, UNDECIDED, how + "; Q is not finite there", {"direction d": D[j]})
    inc1, inc2 = q[1] - q[0], q[2] - q[1]
    stalls = (inc2 <= 0) | (inc2 <= 0.1 * inc1)
    if np.any(stalls):
        j = int(np.argmin(np.where(stalls, inc2 / np.maximum(np.abs(inc1), 1e-300), np.inf)))
        return Condition(
            name,
            FAILS,
            how + ": along d, inf_t Q stops growing",
            {"direction d": D[j], "Q(10 d)": float(q[0, j]), "Q(100 d)": float(q[1, j]), "Q(1000 d)": float(q[2, j])},
        )
    return Condition(name, UNDECIDED, how + ": it grows along every sampled direction (not a proof)")


def _convexity(Q, e, r) -> Condition:
    """w = (grad_e Q)^T (A e + B (theta_hat - theta)^T phi) + dQ/dt: its Hessian in theta_hat."""
    th = sp.symbols(f"theta_hat1:{r + 1}", real=True)
    phi = sp.symbols(f"phi1:{r + 1}", real=True)
    theta = sp.symbols(f"theta1:{r + 1}", real=True)
    w_theta = sp.diff(Q, e[-1]) * sum((th[i] - theta[i]) * phi[i] for i in range(r))
    hess = sp.hessian(w_theta, th)
    if all(sp.simplify(v) == 0 for v in hess):
        return Condition("convexity", HOLDS, "symbolic: w = w(e, theta, t) + (theta_hat - theta)^T phi(x) dQ/de_n "
                         "is affine in theta_hat for this plant class (its Hessian in theta_hat is 0)")  # fmt: skip
    return Condition("convexity", UNDECIDED, "symbolic: the Hessian of w in theta_hat is not 0")


def _attainability(Q, e, H, A) -> Condition:
    name = "attainability"
    n = len(e)
    if H is not None:
        M = A.T @ H + H @ A
        M = (M + M.T) / 2
        lam, vec = np.linalg.eigh(M)
        if lam[-1] < -1e-12 * max(1.0, abs(lam[0])):
            hl = np.linalg.eigvalsh((H + H.T) / 2)
            if hl[0] > 0:
                L = np.linalg.cholesky((H + H.T) / 2)
                Li = np.linalg.inv(L)
                c = float(np.linalg.eigvalsh(Li @ (-M) @ Li.T)[0])
            else:
                c = float(-lam[-1] / max(hl[-1], 1e-300))
            return Condition(name, HOLDS, f"symbolic: w(e, theta) = (1/2) e^T (A^T H + H A) e with A^T H + H A "
                             f"negative definite, eigenvalues {_fmt(lam)}; rho(Q) = c Q with c = {c:.6g}")  # fmt: skip
        v = vec[:, -1] / np.linalg.norm(vec[:, -1])
        return Condition(name, FAILS, f"symbolic: A^T H + H A is not negative definite, eigenvalues {_fmt(lam)}",
                         {"e": v, "w(e, theta)": float(v @ M @ v / 2), "Q(e)": float(v @ H @ v / 2)})  # fmt: skip
    grad = [sp.diff(Q, x) for x in e]
    Ae = [sum(float(A[i, j]) * e[j] for j in range(n)) for i in range(n)]
    w = sum(grad[i] * Ae[i] for i in range(n)) + sp.diff(Q, TIME)
    times = TIMES if TIME in Q.free_symbols else (0.0,)
    radii = RADII[:-1]
    E, T = _grid(n, radii, times)
    qv, wv = _numeric(Q, e)(E, T), _numeric(w, e)(E, T)
    how = f"numerical: w(e, theta, t) = grad_e Q^T A e + dQ/dt against Q on {_sampling_text(n, radii, times)}"
    ok = np.isfinite(qv) & np.isfinite(wv)
    pos = ok & (qv > 1e-12)
    if not np.any(pos):
        return Condition(name, UNDECIDED, how + "; Q is not positive on the sampling")
    ratio = np.where(pos, wv / np.where(pos, qv, 1.0), -np.inf)
    j = int(np.argmax(ratio))
    if ratio[j] >= 0:
        return Condition(name, FAILS, how + ": w >= 0 where Q > 0", {"e": E[j], "t": float(T[j]),
                         "w(e, theta, t)": float(wv[j]), "Q(e, t)": float(qv[j])})  # fmt: skip
    return Condition(name, UNDECIDED, how + f": w <= -c Q with c >= {-ratio[j]:.4g} on the sampling (not a proof)")


def _pseudo_gradient(law, e, r, consts) -> Condition:
    name = "pseudo-gradientity"
    f = law.psi_expr(len(e)).subs(consts)
    gps = law.gamma_p_values(r)
    p = sp.Symbol("p", positive=True)
    symbolic = True
    for i, gp in enumerate(gps):
        F = (f * GRAD_W).subs(GAMMA_P, float(gp))
        for sign in (1, -1):
            Fs = sp.simplify(F.subs(GRAD_W, sign * p))
            if Fs.is_negative:
                g = float(sign)
                val = float(F.subs(GRAD_W, g).subs({x: 0 for x in e}).subs(TIME, 0))
                return Condition(name, FAILS, f"symbolic: psi_{i + 1} grad_w_{i + 1} = {sp.sstr(Fs)} < 0 for "
                                 f"grad_w_{i + 1} = {'' if sign > 0 else '-'}p, p > 0",
                                 {"grad_w": g, "psi^T grad_w": val})  # fmt: skip
            if not Fs.is_nonnegative:
                symbolic = False
    if symbolic:
        return Condition(name, HOLDS, "symbolic: psi_i grad_w_i >= 0 for grad_w_i > 0 and for grad_w_i < 0, each i")
    n = len(e)
    times = TIMES if TIME in f.free_symbols else (0.0,)
    E0, T0 = _grid(n, (0.1, 1.0, 10.0), times) if f.free_symbols & (set(e) | {TIME}) else (np.zeros((1, n)),
                                                                                           np.zeros(1))  # fmt: skip
    worst = (np.inf, None)
    for i, gp in enumerate(gps):
        F = (f * GRAD_W).subs(GAMMA_P, float(gp))
        fn = sp.lambdify([GRAD_W, *e, TIME], F, modules="numpy")
        for g in G_SAMPLES:
            with np.errstate(all="ignore"):
                v = np.broadcast_to(np.asarray(fn(g, *E0.T, T0), dtype=float), (E0.shape[0],))
            j = int(np.argmin(np.where(np.isfinite(v), v, np.inf)))
            if v[j] < worst[0]:
                worst = (float(v[j]), {"grad_w": float(g), "component": i + 1, "e": E0[j], "t": float(T0[j])})
    how = f"numerical: psi_i grad_w_i at grad_w in +-[1e-6, 1e6] (50 values) and {len(T0)} points of (e, t)"
    if worst[1] is not None and worst[0] < 0:
        return Condition(name, FAILS, how + ": negative", {**worst[1], "psi^T grad_w": worst[0]})
    return Condition(name, UNDECIDED, how + ": never negative on the sampling (not a proof)")


_CHECKED: dict[tuple, DesignReport] = {}


def enforce(law, plant: Plant, control: LinearizingControl) -> DesignReport:
    """check_design with refusal, once per design, plant and control; an undecided condition warns."""
    key = (law.structure(), repr(law.get_params()), plant.structure(), tuple(control.k), control.Q.tobytes())
    rep = _CHECKED.get(key)
    if rep is None:
        rep = check_design(law, plant, control, refuse=True)
        _CHECKED[key] = rep
        for c in rep.conditions:
            if c.verdict == UNDECIDED:
                warnings.warn(f"sg_design: Fradkov's {c}", DesignWarning, stacklevel=4)
    return rep
