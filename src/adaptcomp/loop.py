"""Assemble plant + reference + control + law into one closed-loop ODE.

The result, :class:`ClosedLoop`, is symbolic and depends only on the
*structure* (the formulas, the order, the law and its structural settings);
every number (theta, gains, P, Gamma, theta_hat0, constants) is a parameter
symbol whose value is packed into one flat vector per run by
:meth:`ClosedLoop.pack`.  The engine compiles the ClosedLoop once and runs
it for any numbers.

Signals, in the order they are computed at each evaluation:

    x, z  ->  x^d, x1d^(n)  ->  e = x - x^d  ->  s = B^T P e  ->  phi(x)
          ->  theta_hat (the law)  ->  u = x1d^(n) - k^T e + theta_hat^T phi
          ->  x' = [x2..xn, u - theta^T phi],  z' (the law)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from .control import LinearizingControl
from .errors import InputError
from .expr import TIME
from .laws.base import Law, LawContext, LawEquations
from .plant import Plant
from .reference import Reference


@dataclass
class ParamBlock:
    """One named block of the flat parameter vector."""

    name: str
    symbols: list[sp.Symbol]
    shape: tuple[int, ...]


@dataclass
class ClosedLoop:
    n: int
    r: int
    m: int
    law_name: str
    state_names: list[str]
    output_names: list[str]
    blocks: list[ParamBlock]
    states: list[sp.Symbol]
    ref_assignments: list[tuple[sp.Symbol, sp.Expr]]  # x^d and x1d^(n): functions of t only
    assignments: list[tuple[sp.Symbol, sp.Expr]]   # the other computed signals, in order
    derivatives: list[sp.Expr]                      # y' for y = [x, z]
    outputs: list[sp.Expr]                          # recorded signals
    init_assignments: list[tuple[sp.Symbol, sp.Expr]]
    z0: list[sp.Expr]
    equations: LawEquations
    structure: tuple
    has_V: bool
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def n_params(self) -> int:
        return sum(len(b.symbols) for b in self.blocks)

    def pack(self, plant: Plant, control: LinearizingControl, law: Law, reference: Reference,
             values: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """The flat parameter vector for these parts' numbers (``values``: already computed ones)."""
        if values is None:
            values = numeric_parameters(plant, control, law, reference)
        out = np.empty(self.n_params)
        i = 0
        for b in self.blocks:
            v = np.asarray(values[b.name], dtype=float).reshape(-1)
            if v.size != len(b.symbols):
                raise InputError(f"parameter {b.name} has {v.size} values, the compiled loop expects "
                                 f"{len(b.symbols)}")
            out[i:i + v.size] = v
            i += v.size
        return out


def numeric_parameters(plant, control, law, reference) -> dict[str, np.ndarray]:
    vals: dict[str, np.ndarray] = {"theta": plant.theta, "k": control.k, "P": control.P(plant.n)}
    for name, v in plant.constants.items():
        vals[f"plant_c_{name}"] = np.array([float(v)])
    for name, v in reference.constants.items():
        vals[f"ref_c_{name}"] = np.array([float(v)])
    for name, v in law.parameters(plant).items():
        vals[f"law_{name}"] = np.atleast_1d(np.asarray(v, dtype=float))
    return vals


def structure_key(plant, control, law, reference) -> tuple:
    return (plant._structure(), control._structure(), law._structure(), reference._structure())


_MEMO: dict[tuple, ClosedLoop] = {}


def assemble(plant: Plant, control: LinearizingControl, law: Law, reference: Reference) -> ClosedLoop:
    """Build (or fetch from the in-process memo) the closed loop of these parts."""
    return assemble_with_values(plant, control, law, reference)[0]


def assemble_with_values(plant, control, law, reference) -> tuple[ClosedLoop, dict[str, np.ndarray]]:
    """:func:`assemble`, and the validated numbers, for :meth:`ClosedLoop.pack`."""
    if not isinstance(plant, Plant):
        raise InputError(f"plant must be an adaptcomp.Plant, got {type(plant).__name__}")
    if not isinstance(control, LinearizingControl):
        raise InputError(f"control must be an adaptcomp.LinearizingControl, got {type(control).__name__}")
    if not isinstance(law, Law):
        raise InputError(f"law must be an adaptcomp law (adaptcomp.laws.*), got {type(law).__name__}")
    if not isinstance(reference, Reference):
        raise InputError(f"reference must be an adaptcomp.Reference, got {type(reference).__name__}")
    control.check_order(plant.n)
    law.check_plant(plant)
    values = numeric_parameters(plant, control, law, reference)     # validates every number, memo or not
    key = structure_key(plant, control, law, reference)
    loop = _MEMO.get(key)
    if loop is None:
        loop = _build(plant, control, law, reference, key)
        _MEMO[key] = loop
    return loop, values


def _block(name: str, shape: tuple[int, ...], prefix: str) -> ParamBlock:
    size = int(np.prod(shape))
    if len(shape) == 2:
        syms = [sp.Symbol(f"{prefix}_{i}_{j}", real=True) for i in range(shape[0]) for j in range(shape[1])]
    else:
        syms = [sp.Symbol(f"{prefix}_{i}", real=True) for i in range(size)]
    return ParamBlock(name, syms, shape)


def _build(plant, control, law, reference, key) -> ClosedLoop:
    n, r = plant.n, plant.r
    x = plant.x
    t = TIME
    values = numeric_parameters(plant, control, law, reference)

    theta_b = _block("theta", (r,), "p_theta")
    k_b = _block("k", (n,), "p_k")
    P_b = _block("P", (n, n), "p_P")
    blocks = [theta_b, k_b, P_b]
    subs_consts: dict[sp.Symbol, sp.Symbol] = {}
    for name, sym in plant.constant_symbols.items():
        b = _block(f"plant_c_{name}", (1,), f"p_plant_c_{name}")
        blocks.append(b)
        subs_consts[sym] = b.symbols[0]
    ref_subs: dict[sp.Symbol, sp.Symbol] = {}
    for name, sym in reference.constant_symbols.items():
        b = _block(f"ref_c_{name}", (1,), f"p_ref_c_{name}")
        blocks.append(b)
        ref_subs[sym] = b.symbols[0]

    P = sp.Matrix(n, n, P_b.symbols)
    xd = [sp.Symbol(f"xd{i + 1}", real=True) for i in range(n)]
    xdn = sp.Symbol(f"xd{n + 1}", real=True)      # x1d^(n), the feed-forward term
    e = [sp.Symbol(f"e{i + 1}", real=True) for i in range(n)]
    s = sp.Symbol("s", real=True)
    phi = [sp.Symbol(f"phi{i + 1}", real=True) for i in range(r)]
    theta_hat = [sp.Symbol(f"thetahat{i + 1}", real=True) for i in range(r)]
    u = sp.Symbol("u", real=True)
    phi_expr = [p.subs(subs_consts) for p in plant.phi]

    law_values = {k[4:]: v for k, v in values.items() if k.startswith("law_")}
    ctx = LawContext(n=n, r=r, t=t, x=list(x), xd=xd, e=e, s=s, phi=phi, phi_expr=phi_expr, u=u,
                     theta_hat=theta_hat, theta=theta_b.symbols, P=P, _params=law_values)
    eqs = law.equations(ctx)
    # the law's parameter blocks, in the order of law.parameters() (so pack() matches)
    for name in law_values:
        if name in ctx._symbols:
            mat = ctx._symbols[name]
            shape = (mat.rows, mat.cols) if mat.cols > 1 else (mat.rows,)
            blocks.append(ParamBlock(f"law_{name}", list(mat), shape))
    used = {b.name for b in blocks}
    unused = [f"law_{nm}" for nm in law_values if f"law_{nm}" not in used]
    for name in unused:       # parameters the equations did not ask for still get a slot
        v = np.atleast_1d(law_values[name[4:]])
        blocks.append(_block(name, v.shape, f"p_{name}"))

    z = [sym for (nm, size) in ctx._states for sym in
         [sp.Symbol(f"z_{nm}{i + 1}", real=True) for i in range(size)]]
    m = len(z)
    if len(eqs.dz) != m or len(eqs.z0) != m or len(eqs.theta_hat) != r:
        raise RuntimeError(f"law {law.name}: equations do not match its declared states")

    ref = [d.subs(ref_subs) for d in reference.derivatives(n)]
    ref_assignments = [(xd[i], ref[i]) for i in range(n)] + [(xdn, ref[n])]
    assignments: list[tuple[sp.Symbol, sp.Expr]] = []
    assignments += [(e[i], x[i] - xd[i]) for i in range(n)]
    assignments.append((s, sum(P[n - 1, j] * e[j] for j in range(n))))
    assignments += [(phi[i], phi_expr[i]) for i in range(r)]
    init_assignments = list(assignments)
    assignments += [(theta_hat[i], sp.sympify(eqs.theta_hat[i])) for i in range(r)]
    k = k_b.symbols
    assignments.append((u, xdn - sum(k[i] * e[i] for i in range(n)) + sum(theta_hat[i] * phi[i] for i in range(r))))
    dx = [x[i + 1] for i in range(n - 1)] + [u - sum(theta_b.symbols[i] * phi[i] for i in range(r))]
    derivatives = dx + [sp.sympify(d) for d in eqs.dz]

    # the initial state may not use theta_hat, u or the law's own state
    allowed0 = set(x) | set(xd) | {xdn, t, s} | set(e) | set(phi) | {sym for b in blocks for sym in b.symbols}
    for i, z0 in enumerate(eqs.z0):
        extra = sp.sympify(z0).free_symbols - allowed0
        if extra:
            raise RuntimeError(f"law {law.name}: z0[{i}] uses {extra}")

    V = eqs.V
    outputs = list(xd) + list(e) + [s] + list(phi) + list(theta_hat) + [u] + [V if V is not None else sp.nan]
    output_names = ([f"xd{i + 1}" for i in range(n)] + [f"e{i + 1}" for i in range(n)] + ["s"]
                    + [f"phi{i + 1}" for i in range(r)] + [f"theta_hat{i + 1}" for i in range(r)] + ["u", "V"])
    state_names = [f"x{i + 1}" for i in range(n)] + [sym.name[2:] for sym in z]
    info = {"A_eigenvalues": control.eigenvalues, "derived": eqs.derived, "V": V, "Vdot": eqs.Vdot,
            "reference_derivatives": ref}
    return ClosedLoop(n=n, r=r, m=m, law_name=law.name, state_names=state_names, output_names=output_names,
                      blocks=blocks, states=list(x) + z, ref_assignments=ref_assignments, assignments=assignments,
                      derivatives=derivatives,
                      outputs=outputs, init_assignments=init_assignments, z0=[sp.sympify(v) for v in eqs.z0],
                      equations=eqs, structure=key, has_V=V is not None, info=info)
