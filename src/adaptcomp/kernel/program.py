"""The sampled-data controller written once: what each part of the loop computes at a sample.

A sample k at t_k, in order (``docs/realism.md``, "Sampled-data loop"):

=========  ====================================================================  ======================
stage      what                                                                   stated by
=========  ====================================================================  ======================
measure    y_k from the true state: noise, quantization, the velocity estimate    :class:`Sensors`
project    the law's state onto its box                                           the law
control    x^d, e, s, phi, theta_hat and u (saturated)                            the loop and the law
actuate    the applied u from the command: the delay, the rate limit              :class:`Sampled`,
                                                                                  :class:`Actuator`
outputs    e against the true state, the measured y                               this module
rate       the law's rate at the applied u                                        the law
=========  ====================================================================  ======================

then the law's forward-Euler step, the plant's substeps with u held, and the memory for
the next sample.  At a reset (k = 0) the ``start`` stage follows ``measure``: each memory's
first value and the measurement's overrides (y2_0 = 0 for a velocity from a difference).

Each realism part states its stages through a :class:`SampleContext`, as a law states its
equations through a :class:`~adaptcomp.laws.base.LawContext`: its parameter blocks
(:meth:`SampleContext.param`), its memory states (:meth:`SampleContext.memory`, each
with its name, its first value and its next value) and its assignments, as sympy
expressions.  :func:`build` orders them into one :class:`SampleProgram`.  Its printers are
:mod:`adaptcomp.codegen` (the numba kernel, which :mod:`adaptcomp.cbackend` translates into
the C kernel statement by statement) and :mod:`adaptcomp.export` (the exported C), so that
the three run one program: no printer knows a part or a feature by name.

The program is printed without common-subexpression elimination and keeps the order of its
assignments, so that every printer computes the same operations in the same order; the
functions sympy would evaluate or reorder (the round to an integer, the noise, the clip)
are the unevaluated :class:`Rint`, :class:`Normal` and :class:`Clip`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import sympy as sp

from ..errors import ContractError

__all__ = ["Rint", "Normal", "Clip", "Memory", "SampleContext", "SampleProgram", "build", "STAGES"]

STAGES = ("measure", "start", "actuate")


class Rint(sp.Function):
    """rint(x): x rounded to the nearest integer, half to even (an encoder's count)."""

    nargs = 1
    is_real = True


class Normal(sp.Function):
    """n(seed, run, k, ch): the standard normal number of :func:`adaptcomp.sensors.standard_normal`."""

    nargs = 4
    is_real = True


class Clip(sp.Function):
    """clip(x, lo, hi) = min(max(x, lo), hi) as Python computes it: a NaN x stays NaN."""

    nargs = 3
    is_real = True


@dataclass
class Memory:
    """A state of the controller kept from one sample to the next.

    ``name`` is its C name (a field of the exported state struct), ``state`` its name among
    the loop's states (a column of a result), ``doc`` what it holds; ``start`` is its value
    after a reset and ``next`` the symbol of its value for the next sample.  ``holds_u``: it
    holds a u (applied or commanded), so that a bumpless start seats it at the previous
    controller's u.
    """

    name: str
    state: str
    doc: str
    symbol: sp.Symbol
    next: sp.Symbol
    start: sp.Expr = sp.Integer(0)
    holds_u: bool = False


@dataclass
class SampleProgram:
    """The sampled-data controller's stages, as ordered assignments over named symbols.

    Inputs: ``x`` (the true state, or the raw measurement of a controller), ``k`` (the sample's
    index), ``ts`` (the sample period), the memories' symbols, the parameter blocks' symbols and
    ``u`` (the controller's command, after its saturation).  Outputs: ``y`` (the measurement),
    the memories' ``next`` symbols, their ``start`` values and ``applied`` (the applied u).
    Each stage's assignments may read the inputs and what the stage assigned before.
    """

    n: int
    x: list[sp.Symbol]
    y: list[sp.Symbol]
    k: sp.Symbol
    ts: sp.Symbol
    u: sp.Symbol
    applied: sp.Symbol
    memories: list[Memory]
    measure: list[tuple[sp.Symbol, sp.Expr]]
    start: list[tuple[sp.Symbol, sp.Expr]]
    actuate: list[tuple[sp.Symbol, sp.Expr]]
    docs: dict[str, str] = field(default_factory=dict)  # parameter block -> what it is

    def stage(self, name: str) -> list[tuple[sp.Symbol, sp.Expr]]:
        """The assignments of a stage (``measure``, ``start`` or ``actuate``)."""
        return getattr(self, name)

    def outputs(self, name: str) -> list[sp.Symbol]:
        """What a stage leaves for the rest of the sample: the measurement, memories' values, the applied u."""
        nxt = [m.next for m in self.memories]
        if name == "measure":
            return list(self.y) + [s for s in nxt if self.assigns(name, s)]
        if name == "start":
            return [s for s, _ in self.start]
        return [self.applied] + [s for s in nxt if self.assigns(name, s)]

    def assigns(self, name: str, sym: sp.Symbol) -> bool:
        return any(t == sym for t, _ in self.stage(name))


class SampleContext:
    """What a realism part states its discrete-time equations through (see the module's docstring).

    ``block(name, size)`` is the loop's parameter-block maker; the context keeps the stage
    being written (``stage``) and the applied u so far (``u``).
    """

    def __init__(self, n: int, block: Callable[[str, tuple[int, ...]], object]):
        self.n = n
        self._block = block
        self.x = [sp.Symbol(f"x{i + 1}", real=True) for i in range(n)]
        self.y = [sp.Symbol(f"ym{i + 1}", real=True) for i in range(n)]
        self.k = sp.Symbol("k", integer=True)
        self.ts = sp.Symbol("ts", positive=True)
        self.command = sp.Symbol("u_new", real=True)
        self.u: sp.Symbol = self.command
        self.memories: list[Memory] = []
        self.stages: dict[str, list[tuple[sp.Symbol, sp.Expr]]] = {s: [] for s in STAGES}
        self.stage = "measure"
        self.docs: dict[str, str] = {}
        self._names: set[str] = set()
        self._params: dict[str, list[sp.Symbol]] = {}

    # -- declarations

    def param(self, name: str, size: int, doc: str = "") -> list[sp.Symbol]:
        """The symbols of a parameter block (made once, in the order of the calls; the first doc given is kept,
        so that a block declared early for the packing's order still gets its part's doc)."""
        if name not in self._params:
            self._params[name] = list(self._block(name, (size,)).symbols)
        if doc and name not in self.docs:
            self.docs[name] = doc
        return self._params[name]

    def memory(self, name: str, state: str, doc: str, start: sp.Expr = sp.Integer(0), *,
               holds_u: bool = False) -> sp.Symbol:  # fmt: skip
        """A memory state: its symbol (its value at this sample); its value after a reset is ``start``
        (a bumpless start gives the previous controller's u to those that ``holds_u``)."""
        if any(m.name == name for m in self.memories):
            raise ContractError(f"the sampled-data controller has two memories named {name!r}")
        sym = self._local(name)
        mem = Memory(name=name, state=state, doc=doc, symbol=sym, next=self._local(f"{name}_next"),
                     start=sp.sympify(start), holds_u=holds_u)  # fmt: skip
        self.memories.append(mem)
        return sym

    # -- assignments

    def _local(self, name: str) -> sp.Symbol:
        if name in self._names:
            raise ContractError(f"the sampled-data controller assigns {name!r} twice")
        self._names.add(name)
        return sp.Symbol(name, real=True)

    def assign(self, name: str, expr) -> sp.Symbol:
        """A signal of the current stage: its symbol."""
        sym = self._local(name)
        self.stages[self.stage].append((sym, sp.sympify(expr)))
        return sym

    def measure(self, i: int, expr) -> sp.Symbol:
        """y_{i+1} of the measurement (stage ``measure``)."""
        self.stages["measure"].append((self.y[i], sp.sympify(expr)))
        return self.y[i]

    def at_start(self, i: int, expr) -> None:
        """y_{i+1} at a reset, after the memories' first values (stage ``start``)."""
        self.stages["start"].append((self.y[i], sp.sympify(expr)))

    def apply(self, name: str, expr) -> sp.Symbol:
        """The applied u from here on (stage ``actuate``): a new signal named ``name``."""
        self.u = self.assign(name, expr)
        return self.u

    def remember(self, memory: sp.Symbol, expr) -> None:
        """The memory's value for the next sample, computed in the current stage."""
        mem = next(m for m in self.memories if m.symbol == memory)
        self.stages[self.stage].append((mem.next, sp.sympify(expr)))


def build(n: int, sensors, actuators: list, block) -> SampleProgram:
    """The program of a sampled-data loop: the sensors' measurement (y = x without sensors), then each
    part of ``actuators`` in order, by ``part.sample_equations(ctx)``."""
    ctx = SampleContext(n, block)
    if sensors is not None:
        sensors.sample_equations(ctx)
    if not ctx.stages["measure"]:
        for i in range(n):
            ctx.measure(i, ctx.x[i])
    measured = [t for t, _ in ctx.stages["measure"] if t in ctx.y]
    if sorted(measured, key=str) != sorted(ctx.y, key=str):
        raise ContractError(f"the measurement assigns {sorted(map(str, measured))}: each of y1..y{n} once")
    ctx.stage = "actuate"
    for part in actuators:
        part.sample_equations(ctx)
    nexts = {t for s in ("measure", "actuate") for t, _ in ctx.stages[s]}
    for m in ctx.memories:
        if m.next not in nexts:
            raise ContractError(f"the memory {m.name} has no value for the next sample")
    if ctx.u is ctx.command:  # no part acts on u: applied = the command
        ctx.u = ctx._local("u_a")
        ctx.stages["actuate"].insert(0, (ctx.u, ctx.command))
    start = [(m.symbol, m.start) for m in ctx.memories] + ctx.stages["start"]
    return SampleProgram(n=n, x=ctx.x, y=ctx.y, k=ctx.k, ts=ctx.ts, u=ctx.command, applied=ctx.u,
                         memories=ctx.memories, measure=ctx.stages["measure"], start=start,
                         actuate=ctx.stages["actuate"], docs=ctx.docs)  # fmt: skip
