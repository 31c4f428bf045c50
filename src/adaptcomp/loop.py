"""Assemble plant + reference + control + law into one closed-loop ODE.

The result, :class:`ClosedLoop`, is symbolic and depends only on the
*structure* (the formulas, the order, the law and its structure); every number
(theta, gains, P, Gamma, theta_hat0, constants) is a parameter symbol whose
value is packed into one flat vector per run by :meth:`ClosedLoop.pack`.  The
engine compiles the ClosedLoop once and runs it for any numbers.

Signals, in the order they are computed at each evaluation (``docs/math.md``):

    x, z  ->  x^d, x1d^(n)  ->  e = x - x^d  ->  s = B^T P e  ->  phi(x)
          ->  theta_hat (the law)  ->  u = x1d^(n) - k^T e + theta_hat^T phi
          ->  x' = [x2..xn, u - theta^T phi - f(x)],  z' (the law)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import sympy as sp

from .control import LinearizingControl
from .errors import ContractError, InputError, NotApplicable
from .expr import TIME
from .laws.base import Law, LawContext, LawEquations, applicable, state_symbols
from .plant import Plant
from .reference import Reference
from .reference_model import RefEquations, ReferenceModel, Sampled


@dataclass
class ParamBlock:
    """One named block of the flat parameter vector."""

    name: str
    symbols: list[sp.Symbol]
    shape: tuple[int, ...]


@dataclass
class ClosedLoop:
    """The assembled loop: its signals in order, its parameter layout and its outputs.

    ``n_z`` is the number of the law's states; the integrated state is y = [x, z].
    ``kernels`` holds the compiled kernels of this loop (the engine fills it).
    """

    n: int
    r: int
    n_z: int
    law_name: str
    state_names: list[str]
    output_names: list[str]
    blocks: list[ParamBlock]
    states: list[sp.Symbol]
    ref_assignments: list[tuple[sp.Symbol, sp.Expr]]  # x^d and x1d^(n): functions of t only
    assignments: list[tuple[sp.Symbol, sp.Expr]]  # the other computed signals, in order
    derivatives: list[sp.Expr]  # y' for y = [x, z]
    outputs: list[sp.Expr]  # recorded signals
    init_assignments: list[tuple[sp.Symbol, sp.Expr]]
    z0: list[sp.Expr]
    equations: LawEquations
    structure: tuple
    has_V: bool
    n_w: int = 0  # states of a reference model, after the law's: y = [x, z, w]
    info: dict[str, Any] = field(default_factory=dict)
    kernels: dict[Any, Any] = field(default_factory=dict)

    @property
    def n_params(self) -> int:
        """The length of the flat parameter vector."""
        return sum(len(b.symbols) for b in self.blocks)

    @property
    def n_y(self) -> int:
        """The length of the integrated state y = [x, z, w] (w: a reference model's states)."""
        return self.n + self.n_z + self.n_w

    def offsets(self) -> dict[str, tuple[int, int]]:
        """Block name -> (offset, size) in the flat parameter vector."""
        out, i = {}, 0
        for b in self.blocks:
            out[b.name] = (i, len(b.symbols))
            i += len(b.symbols)
        return out

    def pack(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """The flat parameter vector from the blocks' values (see :func:`numeric_parameters`)."""
        out = np.empty(self.n_params)
        i = 0
        for b in self.blocks:
            v = np.asarray(values[b.name], dtype=float).reshape(-1)
            if v.size != len(b.symbols):
                raise InputError(
                    f"parameter {b.name} has {v.size} values, the compiled loop expects {len(b.symbols)}",
                    field=b.name,
                )
            out[i : i + v.size] = v
            i += v.size
        return out


def numeric_parameters(plant: Plant, control: LinearizingControl, law: Law, reference: Reference) -> dict:
    """Every number of the loop by block name; the law's are prefixed ``law_``."""
    vals: dict[str, np.ndarray] = {**plant.parameters(), **control.parameters(), **reference.parameters(plant.n)}
    for name, v in law.parameters(plant).items():
        vals[f"law_{name}"] = np.atleast_1d(np.asarray(v, dtype=float))
    return vals


def structure_key(plant: Plant, control: LinearizingControl, law: Law, reference: Reference) -> tuple:
    """What the assembled loop depends on: the structures of the four parts."""
    return (plant.structure(), control.structure(), law.structure(), reference.structure())


_MEMO: dict[tuple, ClosedLoop] = {}


def assemble(plant: Plant, control: LinearizingControl, law: Law, reference: Reference) -> ClosedLoop:
    """Build (or fetch from the in-process memo) the closed loop of these parts."""
    return assemble_with_values(plant, control, law, reference)[0]


def check_parts(plant, control, law, reference) -> None:
    """Each part is of its type, the orders agree and the law applies to the plant."""
    for value, kind, name in (
        (plant, Plant, "plant must be an adaptcomp.Plant"),
        (control, LinearizingControl, "control must be an adaptcomp.LinearizingControl"),
        (law, Law, "law must be an adaptcomp law (adaptcomp.laws.*)"),
        (reference, (Reference, ReferenceModel), "reference must be an adaptcomp.Reference or ReferenceModel"),
    ):
        if not isinstance(value, kind):
            raise InputError(f"{name}, got {type(value).__name__}", field=name.split()[0])
    control.check_order(plant.n)
    try:
        law.check_plant(plant)
    except NotApplicable as exc:
        raise NotApplicable(f"{exc} Laws that apply to it: {', '.join(applicable(plant))}", field=exc.field) from None


class Assembled(NamedTuple):
    """An assembled loop and the validated numbers of its parts (for :meth:`ClosedLoop.pack`)."""

    loop: ClosedLoop
    values: dict[str, np.ndarray]


def assemble_with_values(plant, control, law, reference) -> Assembled:
    """:func:`assemble`, and the validated numbers, for :meth:`ClosedLoop.pack`."""
    check_parts(plant, control, law, reference)
    values = numeric_parameters(plant, control, law, reference)  # validates every number, memo or not
    key = structure_key(plant, control, law, reference)
    loop = _MEMO.get(key)
    if loop is None:
        loop = _build(plant, control, law, reference, key, values)
        _MEMO[key] = loop
    return Assembled(loop, values)


def _block(name: str, shape: tuple[int, ...]) -> ParamBlock:
    prefix = f"p_{name}"
    if len(shape) == 2:
        syms = [sp.Symbol(f"{prefix}_{i}_{j}", real=True) for i in range(shape[0]) for j in range(shape[1])]
    else:
        syms = [sp.Symbol(f"{prefix}_{i}", real=True) for i in range(int(np.prod(shape)))]
    return ParamBlock(name, syms, shape)


def _build(plant, control, law, reference, key, values) -> ClosedLoop:
    n, r = plant.n, plant.r
    x = plant.x
    t = TIME

    theta_b, k_b, P_b = _block("theta", (r,)), _block("k", (n,)), _block("P", (n, n))
    blocks = [theta_b, k_b, P_b]
    plant_consts: dict[sp.Symbol, sp.Symbol] = {}
    for name, sym in plant.constant_symbols.items():
        blocks.append(_block(f"plant_c_{name}", (1,)))
        plant_consts[sym] = blocks[-1].symbols[0]
    ref_consts: dict[sp.Symbol, sp.Symbol] = {}
    for name, sym in reference.constant_symbols.items():
        blocks.append(_block(f"ref_c_{name}", (1,)))
        ref_consts[sym] = blocks[-1].symbols[0]

    P = sp.Matrix(n, n, P_b.symbols)
    xd = [sp.Symbol(f"xd{i + 1}", real=True) for i in range(n)]
    x1d_n = sp.Symbol("x1d_n", real=True)  # x1d^(n), the feed-forward term
    e = [sp.Symbol(f"e{i + 1}", real=True) for i in range(n)]
    s = sp.Symbol("s", real=True)
    phi = [sp.Symbol(f"phi{i + 1}", real=True) for i in range(r)]
    theta_hat = [sp.Symbol(f"theta_hat{i + 1}", real=True) for i in range(r)]
    u = sp.Symbol("u", real=True)
    phi_expr = [p.subs(plant_consts) for p in plant.phi]

    law_values = {k[4:]: v for k, v in values.items() if k.startswith("law_")}
    ctx = LawContext(
        n=n, r=r, t=t, x=list(x), xd=xd, e=e, s=s, phi=phi, phi_expr=phi_expr, u=u,
        theta_hat=theta_hat, theta=theta_b.symbols, P=P, values=law_values,
    )  # fmt: skip
    eqs = law.equations(ctx)
    # the law's parameter blocks, in the order of law.parameters() (so that pack() matches)
    for name, v in law_values.items():
        if name in ctx.symbols:
            mat = ctx.symbols[name]
            shape = (mat.rows, mat.cols) if mat.cols > 1 else (mat.rows,)
            blocks.append(ParamBlock(f"law_{name}", list(mat), shape))
        else:  # a parameter the equations did not ask for still gets a slot
            blocks.append(_block(f"law_{name}", np.atleast_1d(v).shape))

    z = [sym for (nm, size) in ctx.states for sym in state_symbols(nm, size)]
    n_z = len(z)
    if len(eqs.dz) != n_z or len(eqs.z0) != n_z or len(eqs.theta_hat) != r:
        raise ContractError(
            f"law {law.name}: its equations give {len(eqs.theta_hat)} estimates, {len(eqs.dz)} derivatives and "
            f"{len(eqs.z0)} initial values, but it declared {n_z} states and the basis has {r} functions"
        )

    if isinstance(reference, ReferenceModel):

        def block(name, shape):
            blocks.append(_block(name, shape))
            return blocks[-1]

        req = reference.loop_equations(n, xd, x1d_n, ref_consts, block)
        ref = [req.ref_assignments[0][1]]
    else:
        ref = [d.subs(ref_consts) for d in reference.derivatives(n)]
        req = RefEquations(ref_assignments=[(xd[i], ref[i]) for i in range(n)] + [(x1d_n, ref[n])])
    ref_assignments = _resolve_samples(req.ref_assignments, blocks)
    assignments: list[tuple[sp.Symbol, sp.Expr]] = list(req.assignments)
    assignments += [(e[i], x[i] - xd[i]) for i in range(n)]
    assignments.append((s, sum(P[n - 1, j] * e[j] for j in range(n))))
    assignments += [(phi[i], phi_expr[i]) for i in range(r)]
    # at t0 a reference model starts from its initial state, before e is formed
    init_assignments = list(zip(req.states, req.initial)) + list(assignments)
    assignments += [(theta_hat[i], sp.sympify(eqs.theta_hat[i])) for i in range(r)]
    k = k_b.symbols
    assignments.append((u, x1d_n - sum(k[i] * e[i] for i in range(n)) + sum(theta_hat[i] * phi[i] for i in range(r))))
    dx = [x[i + 1] for i in range(n - 1)] + [plant.acceleration(u, theta_b.symbols, phi, plant_consts)]
    derivatives = dx + [sp.sympify(d) for d in eqs.dz] + list(req.derivatives)

    # the initial state may not use theta_hat, u or the law's own state
    allowed0 = set(x) | set(xd) | {x1d_n, t, s} | set(e) | set(phi) | {sym for b in blocks for sym in b.symbols}
    for i, z0 in enumerate(eqs.z0):
        extra = sp.sympify(z0).free_symbols - allowed0
        if extra:
            raise ContractError(f"law {law.name}: z0[{i}] uses {sorted(map(str, extra))}, which are not known at t0")

    V = eqs.V
    outputs = list(xd) + list(e) + [s] + list(phi) + list(theta_hat) + [u] + [V if V is not None else sp.nan]
    output_names = (
        [f"xd{i + 1}" for i in range(n)] + [f"e{i + 1}" for i in range(n)] + ["s"]
        + [f"phi{i + 1}" for i in range(r)] + [f"theta_hat{i + 1}" for i in range(r)] + ["u", "V"]
    )  # fmt: skip
    state_names = [f"x{i + 1}" for i in range(n)] + [sym.name[2:] for sym in z] + list(req.state_names)
    info = {"A_eigenvalues": control.eigenvalues, "V": V, "Vdot": eqs.Vdot, "reference_derivatives": ref}
    return ClosedLoop(
        n=n, r=r, n_z=n_z, law_name=law.name, state_names=state_names, output_names=output_names,
        blocks=blocks, states=list(x) + z + list(req.states), ref_assignments=ref_assignments,
        assignments=assignments, derivatives=derivatives, outputs=outputs, init_assignments=init_assignments,
        z0=[sp.sympify(v) for v in eqs.z0] + list(req.initial), equations=eqs, structure=key, has_V=V is not None,
        n_w=len(req.states), info=info,
    )  # fmt: skip


def _resolve_samples(items: list[tuple[sp.Symbol, sp.Expr]], blocks: list[ParamBlock]) -> list:
    """Sampled(t, <offset symbol>, m, hold) with the offset of its block in the parameter vector."""
    offsets, i = {}, 0
    for b in blocks:
        offsets[f"{b.symbols[0].name}__offset"] = i
        i += len(b.symbols)

    def fix(expr):
        return expr.replace(
            lambda e: isinstance(e, Sampled) and isinstance(e.args[1], sp.Symbol),
            lambda e: Sampled(e.args[0], sp.Integer(offsets[e.args[1].name]), e.args[2], e.args[3]),
        )

    return [(sym, fix(sp.sympify(expr))) for sym, expr in items]
