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

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import sympy as sp

from ..errors import ContractError, InputError, NotApplicable
from ..expr import TIME
from ..laws.base import Law, LawContext, LawEquations, applicable, state_symbols
from ..parts.control import LinearizingControl
from ..parts.plant import Plant
from ..parts.realism import IDEAL, Realism
from ..parts.reference import Reference
from ..parts.reference_model import Interpolated, RefEquations, ReferenceModel
from ._memo import STRUCTURES, Entry, Key
from .gate import Gate, build_gate

if TYPE_CHECKING:  # the sample program is built for a sampled-data loop only: imported then
    from .program import SampleProgram


@dataclass
class ParamBlock:
    """One named block of the flat parameter vector."""

    name: str
    symbols: list[sp.Symbol]  # a matrix's entries row by row


# the parts of the integrated state, in order: y = [x, z, w, w_f, m]
STATE_PARTS = ("plant", "law", "reference", "friction", "memory")
# what the truth integrates between samples, and what a controller sees of y
TRUTH = ("plant", "reference", "friction")
CONTROLLER = ("law", "reference")


@dataclass
class ClosedLoop:
    """The assembled loop: its signals in order, its parameter layout and its outputs.

    ``n_z`` is the number of the law's states; the integrated state is y = [x, z].
    Its compiled kernels are kept beside it, in its structure's entry of :mod:`adaptcomp._memo`.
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
    n_w: int = 0  # states of a reference model, after the law's: y = [x, z, w, w_f, m]
    n_f: int = 0  # states of the truth's friction model, after the reference model's
    n_m: int = 0  # the sampled-data controller's memory (previous y1, filtered velocity, u), last
    sampled: SampledParts | None = None  # the pieces of a sampled-data loop (None: continuous)
    project: list[sp.Expr] | None = None  # the law's state after a projection (None: the law has none)
    dz_extra: list[sp.Expr] | None = None  # added to the law's z' after it, as they are (a leakage)
    gate: Gate | None = None  # the adaptation gate (kernel/gate.py): its states follow the law's own
    writes: list[tuple[sp.Symbol, sp.Expr]] = field(default_factory=list)  # state <- signal, where the loop records

    def write_items(self) -> list[tuple[str, sp.Expr]]:
        """The writes as assignments to y (``y[i] = value``), in the order of :attr:`writes`."""
        return [(f"y[{self.states.index(sym)}]", value) for sym, value in self.writes]

    def law_rates(self) -> list[sp.Expr]:
        """The law's z' in full (with dz_extra added): for evaluators outside the kernel."""
        base = self.derivatives[self.part("law")]
        return base if self.dz_extra is None else [b + x for b, x in zip(base, self.dz_extra)]

    # -- the layout of y, by name: every consumer slices the state through these

    def part(self, name: str) -> slice:
        """The slice of y = [x, z, w, w_f, m] that a part of :data:`STATE_PARTS` takes."""
        try:
            return self._slices[name]
        except KeyError:
            raise KeyError(f"no part {name!r} of the state; the parts: {', '.join(STATE_PARTS)}") from None

    @functools.cached_property
    def _slices(self) -> dict[str, slice]:
        """Each part's slice of y, made once (a result reads them after every run)."""
        out, start = {}, 0
        for name, size in self.state_sizes():
            out[name] = slice(start, start + size)
            start += size
        return out

    def state_sizes(self) -> list[tuple[str, int]]:
        """(part, number of states) in the order of y."""
        return list(zip(STATE_PARTS, (self.n, self.n_z, self.n_w, self.n_f, self.n_m)))

    def indices(self, *names: str) -> list[int]:
        """The indices in y of the states of these parts, in the order of y."""
        found = self._indices.get(names)
        if found is None:
            found = self._indices[names] = [i for name in STATE_PARTS if name in names
                                            for i in range(self.n_y)[self._slices[name]]]  # fmt: skip
        return list(found)

    @functools.cached_property
    def _indices(self) -> dict[tuple[str, ...], list[int]]:
        return {}

    def symbols_of(self, *names: str) -> list[sp.Symbol]:
        """The state symbols of these parts, in the order of y."""
        return [self.states[i] for i in self.indices(*names)]

    def names_of(self, *names: str) -> list[str]:
        """The state names of these parts, in the order of y."""
        return [self.state_names[i] for i in self.indices(*names)]

    @property
    def n_params(self) -> int:
        """The length of the flat parameter vector."""
        return sum(len(b.symbols) for b in self.blocks)

    @property
    def n_y(self) -> int:
        """The length of the state y = [x, z, w, w_f, m]: the plant, the law, a reference model, friction, memory."""
        return self.n + self.n_z + self.n_w + self.n_f + self.n_m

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


@dataclass
class SampledParts:
    """What a sampled-data kernel needs beyond the continuous loop (``docs/realism.md``).

    ``plant_items``: the signals the truth's derivatives use (phi of the true x, a reference
    model's x1d^(n)); ``plant_derivatives``: y' between samples (zero for the law's states
    and the memory); ``program``: the controller's sample (:mod:`adaptcomp.program`), whose
    memories are the last states of y; ``columns``: the output columns its stages write.
    """

    plant_items: list[tuple[sp.Symbol, sp.Expr]]
    plant_derivatives: list[sp.Expr]
    program: SampleProgram
    columns: dict[str, int]  # "u", "xd1", "e1", "y1": the first column of each
    truth_only: set = field(default_factory=set)  # signals of the truth the controller cannot compute


def numeric_parameters(plant: Plant, control: LinearizingControl, law: Law, reference: Reference,
                       realism: Realism = IDEAL) -> dict:  # fmt: skip
    """Every number of the loop by block name; the law's are prefixed ``law_``.

    With a model, ``theta`` is the model's nominal theta and ``plant_theta`` the truth's.
    """
    vals: dict[str, np.ndarray] = {**plant.parameters(), **control.parameters(), **reference.parameters(plant.n)}
    if realism.model is not None:
        truth = vals.pop("theta")
        if plant.has_basis:
            vals["plant_theta"] = truth
    vals.update(realism.parameters(plant))
    for name, v in law.parameters(realism.law_plant(plant)).items():
        vals[f"law_{name}"] = np.atleast_1d(np.asarray(v, dtype=float))
    return vals


def structure_key(plant: Plant, control: LinearizingControl, law: Law, reference: Reference,
                  realism: Realism = IDEAL) -> tuple:  # fmt: skip
    """What the assembled loop depends on: the structures of the parts."""
    key = (plant.structure(), control.structure(), law.structure(), reference.structure())
    return Key(key if realism.is_ideal else key + (realism.structure(plant.n),))


_MEMO = STRUCTURES  # structure key -> Entry: the loop and its kernels (adaptcomp._memo, the one in-process cache)


def assemble(plant: Plant, control: LinearizingControl, law: Law, reference: Reference,
             realism: Realism = IDEAL) -> ClosedLoop:  # fmt: skip
    """Build (or fetch from the in-process memo) the closed loop of these parts."""
    return assemble_with_values(plant, control, law, reference, realism)[0]


def check_parts(plant, control, law, reference, realism: Realism = IDEAL) -> None:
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
    if not isinstance(realism, Realism):
        raise InputError(f"realism must be an adaptcomp.realism.Realism, got {type(realism).__name__}",
                         field="realism")  # fmt: skip
    realism.check(plant)
    lawp = realism.law_plant(plant)
    try:
        law.check_plant(lawp)
    except NotApplicable as exc:
        raise NotApplicable(f"{exc} Laws that apply to it: {', '.join(applicable(lawp))}", field=exc.field) from None
    law.check_loop(lawp, control)


class Assembled(NamedTuple):
    """An assembled loop and the validated numbers of its parts (for :meth:`ClosedLoop.pack`)."""

    loop: ClosedLoop
    values: dict[str, np.ndarray]


def assemble_with_values(plant, control, law, reference, realism: Realism = IDEAL) -> Assembled:
    """:func:`assemble`, and the validated numbers, for :meth:`ClosedLoop.pack`."""
    check_parts(plant, control, law, reference, realism)
    values = numeric_parameters(plant, control, law, reference, realism)  # validates every number, memo or not
    key = structure_key(plant, control, law, reference, realism)
    entry = _MEMO.get(key)
    if entry is None:
        entry = _MEMO[key] = Entry(_build(plant, control, law, reference, key, values, realism))
    return Assembled(entry.loop, values)


def _block(name: str, shape: tuple[int, ...]) -> ParamBlock:
    prefix = f"p_{name}"
    if len(shape) == 2:
        syms = [sp.Symbol(f"{prefix}_{i}_{j}", real=True) for i in range(shape[0]) for j in range(shape[1])]
    else:
        syms = [sp.Symbol(f"{prefix}_{i}", real=True) for i in range(int(np.prod(shape)))]
    return ParamBlock(name, syms)


def _build(plant, control, law, reference, key, values, realism: Realism = IDEAL) -> ClosedLoop:
    n = plant.n
    lawp = realism.law_plant(plant)  # the model the law is built from (the plant itself when truth = model)
    r = lawp.r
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
    model_consts = plant_consts
    if realism.model is not None:
        model_consts = {}
        for name, sym in lawp.constant_symbols.items():
            blocks.append(_block(f"model_c_{name}", (1,)))
            model_consts[sym] = blocks[-1].symbols[0]

    P = sp.Matrix(n, n, P_b.symbols)
    xd = [sp.Symbol(f"xd{i + 1}", real=True) for i in range(n)]
    x1d_n = sp.Symbol("x1d_n", real=True)  # x1d^(n), the feed-forward term
    e = [sp.Symbol(f"e{i + 1}", real=True) for i in range(n)]
    s = sp.Symbol("s", real=True)
    phi = [sp.Symbol(f"phi{i + 1}", real=True) for i in range(r)]
    theta_hat = [sp.Symbol(f"theta_hat{i + 1}", real=True) for i in range(r)]
    u = sp.Symbol("u", real=True)
    u_cmd = sp.Symbol("u_cmd", real=True)
    act = realism.actuator
    limited = act is not None and act.u_max is not None
    u_excess = sp.Symbol("u_excess", real=True) if limited else None  # u_cmd - sat(u_cmd), for a law that asks
    gain = realism.model is not None and realism.model.b is not None  # the model x_n' = b u - theta^T phi
    u_law = sp.Symbol("u_b", real=True) if gain else u  # what the law sees as u: b u (the name keeps its place)
    phi_expr = [p.subs(model_consts) for p in lawp.phi]

    law_values = {k[4:]: v for k, v in values.items() if k.startswith("law_")}
    ctx = LawContext(
        n=n, r=r, t=t, x=list(x), xd=xd, e=e, s=s, phi=phi, phi_expr=phi_expr, u=u_law,
        theta_hat=theta_hat, theta=theta_b.symbols, P=P, values=law_values, u_excess=u_excess,
    )  # fmt: skip
    eqs = law.equations(ctx)
    # the law's parameter blocks, in the order of law.parameters() (so that pack() matches)
    for name, v in law_values.items():
        if name in ctx.symbols:
            blocks.append(ParamBlock(f"law_{name}", list(ctx.symbols[name])))
        else:  # a parameter the equations did not ask for still gets a slot
            blocks.append(_block(f"law_{name}", np.atleast_1d(v).shape))

    z = [sym for (nm, size) in ctx.states for sym in state_symbols(nm, size)]
    n_z = len(z)
    if len(eqs.dz) != n_z or len(eqs.z0) != n_z or len(eqs.theta_hat) != r:
        raise ContractError(
            f"law {law.name}: its equations give {len(eqs.theta_hat)} estimates, {len(eqs.dz)} derivatives and "
            f"{len(eqs.z0)} initial values, but it declared {n_z} states and the basis has {r} functions"
        )

    def block(name, shape):
        blocks.append(_block(name, shape))
        return blocks[-1]

    if isinstance(reference, ReferenceModel):
        req = reference.loop_equations(n, xd, x1d_n, ref_consts, block)
    else:
        ref = [d.subs(ref_consts) for d in reference.derivatives(n)]
        req = RefEquations(ref_assignments=[(xd[i], ref[i]) for i in range(n)] + [(x1d_n, ref[n])])
    assignments: list[tuple[sp.Symbol, sp.Expr]] = list(req.assignments)
    assignments += [(e[i], x[i] - xd[i]) for i in range(n)]
    assignments.append((s, sum(P[n - 1, j] * e[j] for j in range(n))))
    assignments += [(phi[i], phi_expr[i]) for i in range(r)]
    # at t0 a reference model starts from its initial state, before e is formed
    init_assignments = list(zip(req.states, req.initial)) + list(assignments)
    assignments += list(ctx.signals)  # a law's own signals (s through a dead zone): before theta_hat
    gate = None
    if realism.adaptation is not None:  # the estimate held while adaptation is off, re-seated when it resumes
        seat = eqs.seat if eqs.seat is not None else _solve_seat(law.name, z, theta_hat, eqs.theta_hat)
        gate = build_gate(law.name, realism.adaptation.gate(block), z, theta_hat, eqs.theta_hat, eqs.dz,
                          eqs.dz_extra, eqs.z0, seat, ctx.signals)  # fmt: skip
        assignments += gate.seated
        assignments += [(theta_hat[i], gate.theta_hat[i]) for i in range(r)]
    else:
        assignments += [(theta_hat[i], sp.sympify(eqs.theta_hat[i])) for i in range(r)]
    k = k_b.symbols
    command = x1d_n - sum(k[i] * e[i] for i in range(n)) + sum(theta_hat[i] * phi[i] for i in range(r))
    if gain:  # the command is the acceleration above over b, and the law sees b u
        b_hat = block("model_b", (1,)).symbols[0]
        command = command / b_hat
    if limited:
        u_max = block("act_u_max", (1,)).symbols[0]
        assignments += [(u_cmd, command), (u, sp.Max(sp.Min(u_cmd, u_max), -u_max))]
        if any(u_excess in sp.sympify(d).free_symbols for d in eqs.dz):  # the saturation the law sees, from u_cmd
            # alone: in a sampled loop u is then the applied u (after a rate limit, a delay), not sat(u_cmd)
            assignments.append((u_excess, u_cmd - sp.Max(sp.Min(u_cmd, u_max), -u_max)))
    else:
        assignments.append((u, command))
    if gain:
        assignments.append((u_law, b_hat * u))  # in a sampled loop's law_rate, u is the applied u
    if realism.model is None and plant.is_ideal:  # the paper's plant, exactly as it always was
        dxn = plant.acceleration(u, theta_b.symbols, phi, plant_consts)
        fric = None
    else:
        dxn, fric = _truth(plant, realism, u, phi, phi_expr, theta_b.symbols, plant_consts, block)
    dx = [x[i + 1] for i in range(n - 1)] + [dxn]
    fric_states = fric.states if fric else []
    assignments += fric.signals if fric else []  # functions of the truth's x and w only
    law_dz = gate.dz if gate is not None else [sp.sympify(d) for d in eqs.dz]
    derivatives = dx + law_dz + list(req.derivatives) + (fric.derivatives if fric else [])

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
    if act is not None and act.u_max is not None:
        outputs.append(u_cmd)
        output_names.append("u_cmd")
    project = None if eqs.project is None else [sp.sympify(v) for v in eqs.project]
    dz_extra = None if eqs.dz_extra is None else [sp.sympify(v) for v in eqs.dz_extra]
    z0_law = [sp.sympify(v) for v in eqs.z0]
    if gate is not None:
        z = z + gate.held + [gate.flag]
        n_z = len(z)
        z0_law += gate.z0
        dz_extra = gate.dz_extra
        project = None if project is None else project + gate.held + [gate.flag]  # h and f: not projected
    state_names = ([f"x{i + 1}" for i in range(n)] + [sym.name[2:] for sym in z] + list(req.state_names)
                   + (fric.state_names if fric else []))  # fmt: skip
    z0_all = z0_law + list(req.initial) + (fric.initial if fric else [])
    states = list(x) + z + list(req.states) + fric_states
    sampled = None
    n_m = 0
    if realism.sampled:
        sampled = _sampled_parts(realism, n, n_z, dx, req, fric, assignments, phi, x1d_n, output_names, block)
        mems = sampled.program.memories
        n_m = len(mems)
        state_names += [m.state for m in mems]
        states += [sp.Symbol(m.state, real=True) for m in mems]
        z0_all += [sp.Integer(0)] * n_m
        derivatives += [sp.Integer(0)] * n_m
        outputs += [sp.nan] * n  # the measured y, written by the program's actuate stage
        output_names += [f"y{i + 1}" for i in range(n)]
    ref_assignments = _resolve_samples(req.ref_assignments, blocks)
    return ClosedLoop(
        n=n, r=r, n_z=n_z, law_name=law.name, state_names=state_names, output_names=output_names,
        blocks=blocks, states=states, ref_assignments=ref_assignments,
        assignments=assignments, derivatives=derivatives, outputs=outputs, init_assignments=init_assignments,
        z0=z0_all, equations=eqs, structure=key, has_V=V is not None,
        n_w=len(req.states), n_f=len(fric_states), n_m=n_m, sampled=sampled,
        project=project, dz_extra=dz_extra, gate=gate, writes=[] if gate is None else gate.writes,
    )  # fmt: skip


def _solve_seat(law_name: str, z: list[sp.Symbol], theta_hat: list[sp.Symbol], estimate: list[sp.Expr]) -> list:
    """The law's state from an estimate, for a law that does not state it: theta_hat(z) = theta_hat solved for z
    (the estimate must be affine in z, with as many states as estimates)."""
    if not z:
        return []
    try:
        A, b = sp.linear_eq_to_matrix([sp.sympify(f) - th for f, th in zip(estimate, theta_hat)], z)
        if A.shape[0] != A.shape[1] or A.det() == 0:
            raise ValueError
        return list(A.LUsolve(b))
    except (ValueError, sp.PolynomialError, NotImplementedError):
        raise InputError(
            f"adapt: the law {law_name}'s estimate is not affine in its {len(z)} states one to one, so no "
            "state gives the held estimate when adaptation resumes; state it in the law's "
            "LawEquations(seat=...)",
            field="adapt",
        ) from None


def _truth(plant: Plant, realism: Realism, u, phi, phi_expr, theta, plant_consts, block):
    """x_n' of the truth: b u - theta^T phi(x) - f(x, t) - F(v, w) + d(t), in the loop's symbols.

    A basis function of the truth that the model also has is read from the model's phi
    symbol (computed once); the others are formulas in x.
    """
    applied = u if plant.b is None else block("plant_b", (1,)).symbols[0] * u
    if plant.has_basis:
        # with a model, the truth's theta is a block of its own; else theta is the truth's
        coeff = block("plant_theta", (plant.r,)).symbols if realism.model is not None else theta
        same = {sp.srepr(e): phi[i] for i, e in enumerate(phi_expr)}
        for j, f in enumerate(plant.phi):
            f = f.subs(plant_consts)
            applied -= coeff[j] * same.get(sp.srepr(f), f)
    for f in plant.force_exprs:
        applied -= f.subs(plant_consts)
    if plant.disturbance_expr is not None:
        applied += plant.disturbance_expr.subs(plant_consts)
    if plant.friction is None:
        return applied, None
    fb = block("friction", (len(plant.friction.fields),)).symbols
    fric = plant.friction.equations(plant.velocity, plant.friction.symbols(fb), applied)
    return applied - fric.force, fric


def _sampled_parts(realism, n, n_z, dx, req, fric, assignments, phi, x1d_n, output_names, block) -> SampledParts:
    """The truth's derivatives between samples and the controller's sample program."""
    truth_only = {sym for sym, _ in (fric.signals if fric else [])}
    plant_items = [(sym, ex) for sym, ex in assignments if sym in set(phi) | {x1d_n} | truth_only]
    derivs = list(dx) + [sp.Integer(0)] * n_z + list(req.derivatives) + (fric.derivatives if fric else [])
    actuators = [realism.controller] + ([realism.actuator] if realism.actuator is not None else [])
    from .program import build as build_program

    program = build_program(n, realism.sensors, actuators, block)
    col = {nm: i for i, nm in enumerate(output_names)}
    columns = {"u": col["u"], "xd1": col["xd1"], "e1": col["e1"], "y1": len(output_names)}
    return SampledParts(plant_items=plant_items, plant_derivatives=derivs, program=program, columns=columns,
                        truth_only=truth_only)  # fmt: skip


def _resolve_samples(items: list[tuple[sp.Symbol, sp.Expr]], blocks: list[ParamBlock]) -> list:
    """Interpolated(t, <offset symbol>, m, hold) with the offset of its block in the parameter vector."""
    offsets, i = {}, 0
    for b in blocks:
        offsets[f"{b.symbols[0].name}__offset"] = i
        i += len(b.symbols)

    def fix(expr):
        return expr.replace(
            lambda e: isinstance(e, Interpolated) and isinstance(e.args[1], sp.Symbol),
            lambda e: Interpolated(e.args[0], sp.Integer(offsets[e.args[1].name]), e.args[2], e.args[3]),
        )

    return [(sym, fix(sp.sympify(expr))) for sym, expr in items]
