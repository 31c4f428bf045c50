"""Friction models of the truth, outside the compensator's model class (``docs/realism.md``).

With v = x2 and the Stribeck curve g(v) = Fc + (Fs - Fc) exp(-(v/vs)^2), sgn(0) = 0:

* :class:`Coulomb`:  F = Fc sgn(v) + sigma2 v
* :class:`Stribeck`: F = g(v) sgn(v) + sigma2 v
* :class:`LuGre` (Canudas de Wit et al. 1995), with a bristle state w, w(0) = 0:
  w' = v - sigma0 |v| w / g(v),   F = sigma0 w + sigma1 w' + sigma2 v
* :class:`Karnopp`: stick-slip with a stuck state.  In the band |v| < dv the contact is
  stuck while the applied force F_a (everything but friction) is below Fs: then F = F_a
  and the velocity does not change; above it F = Fs sgn(F_a).  Out of the band,
  F = Fc sgn(v) + sigma2 v.

A model states its friction force as a formula in the plant's symbols (and its own
states); its numbers are one parameter block (``friction``), so they can change between
runs (and be swept) without recompiling.  The friction acts on x_n: the velocity is x2
of a second-order plant (x_{n} for any order n >= 2; v = x2 for n = 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import InputError
from .part import Part

__all__ = ["FrictionModel", "Coulomb", "Stribeck", "LuGre", "Karnopp", "MODELS", "RK4_STABILITY"]

#: the stability limit of explicit RK4 on y' = lambda y: h |lambda| < 2.785 (real lambda < 0)
RK4_STABILITY = 2.785


@dataclass
class FrictionEquations:
    """What a friction model contributes: its force, its states (symbols), their derivatives and initial values."""

    force: sp.Expr
    states: list[sp.Symbol]
    derivatives: list[sp.Expr]
    initial: list[sp.Expr]
    state_names: list[str]
    signals: list[tuple[sp.Symbol, sp.Expr]] = field(default_factory=list)  # computed once, before the force


class FrictionModel(Part):
    """Base class: the numbers (``fields``, in order) and the equations of a friction force."""

    name = ""
    fields: tuple[str, ...] = ()
    positive: tuple[str, ...] = ()  # fields that must be > 0 (the others >= 0)

    def __init__(self, **values):
        for key in self.fields:
            value = values[key]
            setattr(self, key, check.real(key, value, positive=key in self.positive, nonnegative=True))

    # -- the protocol of a part of the loop --------------------------------------------
    @property
    def n_states(self) -> int:
        return 0

    def parameters(self) -> dict[str, np.ndarray]:
        return {"friction": np.array([getattr(self, k) for k in self.fields], dtype=float)}

    def symbols(self, block) -> dict[str, sp.Symbol]:
        """The parameter symbols by field name, from the block ``friction``."""
        return dict(zip(self.fields, block))

    def equations(self, v: sp.Symbol, p: dict[str, sp.Symbol], applied: sp.Expr) -> FrictionEquations:
        raise NotImplementedError

    # -- checks ------------------------------------------------------------------------
    def stiffness_limit(self, v_max: float) -> float:
        """The largest step of explicit RK4 that is stable at speeds up to v_max (inf: no limit)."""
        return float("inf")

    def state_range(self) -> float | None:
        """The physical bound of |w| (None: no internal state)."""
        return None

    def as_dict(self) -> dict[str, float | str]:
        return {"model": self.name, **{k: getattr(self, k) for k in self.fields}}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={getattr(self, k)!r}" for k in self.fields)
        return f"{type(self).__name__}({args})"

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and self.as_dict() == other.as_dict()

    __hash__ = None


def _g(v, p):
    """The Stribeck curve g(v) = Fc + (Fs - Fc) exp(-(v/vs)^2)."""
    return p["Fc"] + (p["Fs"] - p["Fc"]) * sp.exp(-((v / p["vs"]) ** 2))


class Coulomb(FrictionModel):
    """Coulomb and viscous friction: F = Fc sgn(v) + sigma2 v (in the paper's model class).

    Parameters
    ----------
    Fc : float
        The Coulomb level [N], >= 0.
    sigma2 : float
        The viscous coefficient [N s/m], >= 0.
    """

    name = "coulomb"
    fields = ("Fc", "sigma2")

    def __init__(self, Fc: float, sigma2: float = 0.0):
        super().__init__(Fc=Fc, sigma2=sigma2)

    def equations(self, v, p, applied):
        return FrictionEquations(p["Fc"] * sp.sign(v) + p["sigma2"] * v, [], [], [], [])


class Stribeck(FrictionModel):
    """Static Stribeck friction: F = g(v) sgn(v) + sigma2 v, g(v) = Fc + (Fs - Fc) exp(-(v/vs)^2).

    Parameters
    ----------
    Fc : float
        The Coulomb level [N], >= 0.
    Fs : float
        The static (breakaway) level [N], >= 0.
    vs : float
        The Stribeck velocity [m/s], > 0.
    sigma2 : float
        The viscous coefficient [N s/m], >= 0.
    """

    name = "stribeck"
    fields = ("Fc", "Fs", "vs", "sigma2")
    positive = ("vs",)

    def __init__(self, Fc: float, Fs: float, vs: float, sigma2: float = 0.0):
        super().__init__(Fc=Fc, Fs=Fs, vs=vs, sigma2=sigma2)

    def equations(self, v, p, applied):
        return FrictionEquations(_g(v, p) * sp.sign(v) + p["sigma2"] * v, [], [], [], [])


class LuGre(FrictionModel):
    """The LuGre model (Canudas de Wit, Olsson, Astrom & Lischinsky 1995): bristles with a state w.

    w' = v - sigma0 |v| w / g(v),  F = sigma0 w + sigma1 w' + sigma2 v,  w(0) = 0.

    The bristle mode is stiff (lambda ~ -sigma0 |v| / g(v)): explicit RK4 is stable only for
    h < 2.785 Fc / (sigma0 max|v|), which :func:`adaptcomp.simulate` checks before a run.

    Parameters
    ----------
    sigma0 : float
        The bristle stiffness [N/m], > 0 (typically 1e5).
    sigma1 : float
        The bristle damping [N s/m], >= 0 (typically sqrt(sigma0)).
    sigma2 : float
        The viscous coefficient [N s/m], >= 0.
    Fc : float
        The Coulomb level [N], > 0.
    Fs : float
        The static level [N], > 0.
    vs : float
        The Stribeck velocity [m/s], > 0.
    """

    name = "lugre"
    fields = ("sigma0", "sigma1", "sigma2", "Fc", "Fs", "vs")
    positive = ("sigma0", "Fc", "Fs", "vs")

    def __init__(self, sigma0: float, sigma1: float, sigma2: float, Fc: float, Fs: float, vs: float):
        super().__init__(sigma0=sigma0, sigma1=sigma1, sigma2=sigma2, Fc=Fc, Fs=Fs, vs=vs)

    @property
    def n_states(self) -> int:
        return 1

    def equations(self, v, p, applied):
        w = sp.Symbol("w_lugre", real=True)
        dw = sp.Symbol("lugre_dw", real=True)  # w', computed once: the force and the state use it
        force = p["sigma0"] * w + p["sigma1"] * dw + p["sigma2"] * v
        rate = v - p["sigma0"] * sp.Abs(v) * w / _g(v, p)
        return FrictionEquations(force, [w], [dw], [sp.Integer(0)], ["friction_w"], signals=[(dw, rate)])

    def stiffness_limit(self, v_max: float) -> float:
        # lambda = -sigma0 |v| / g(v) with g >= min(Fc, Fs): the worst case is g = min(Fc, Fs)
        if v_max <= 0:
            return float("inf")
        return RK4_STABILITY * min(self.Fc, self.Fs) / (self.sigma0 * v_max)

    def state_range(self) -> float:
        return max(self.Fs, self.Fc) / self.sigma0


class Karnopp(FrictionModel):
    """Karnopp's stick-slip model: stuck in the band |v| < dv while the applied force is below Fs.

    Stuck (|v| < dv and |F_a| <= Fs): F = F_a, so x_n' = 0.  Breaking away (|v| < dv, |F_a| > Fs):
    F = Fs sgn(F_a).  Sliding (|v| >= dv): F = Fc sgn(v) + sigma2 v.  F_a is the applied force:
    b u plus every other force of the truth, friction excluded.

    Parameters
    ----------
    Fc : float
        The Coulomb level [N], >= 0.
    Fs : float
        The static level [N], >= 0.
    dv : float
        The half-width of the stick band [m/s], > 0 (about the resolution of the velocity).
    sigma2 : float
        The viscous coefficient [N s/m], >= 0.
    """

    name = "karnopp"
    fields = ("Fc", "Fs", "dv", "sigma2")
    positive = ("dv",)

    def __init__(self, Fc: float, Fs: float, dv: float = 1e-4, sigma2: float = 0.0):
        super().__init__(Fc=Fc, Fs=Fs, dv=dv, sigma2=sigma2)

    def equations(self, v, p, applied):
        stuck = sp.Max(sp.Min(applied, p["Fs"]), -p["Fs"])
        slide = p["Fc"] * sp.sign(v) + p["sigma2"] * v
        return FrictionEquations(sp.Piecewise((stuck, sp.Abs(v) < p["dv"]), (slide, True)), [], [], [], [])


#: name (as scenario files write ``model = "..."``) -> class
MODELS: dict[str, type[FrictionModel]] = {c.name: c for c in (Coulomb, Stribeck, LuGre, Karnopp)}


def from_table(table: dict) -> FrictionModel:
    """A friction model from a ``[plant.friction]`` table: ``model = "lugre"`` and its numbers."""
    table = dict(table)
    name = table.pop("model", None)
    if name not in MODELS:
        raise InputError(f"model must be one of {', '.join(MODELS)}, got {check.show(name)}", field="model")
    cls = MODELS[name]
    import inspect

    allowed = [k for k in inspect.signature(cls.__init__).parameters if k != "self"]
    for key in table:
        if key not in allowed:
            raise InputError(f"unknown key of a {name} friction model; its keys are: model, {', '.join(allowed)}",
                             field=key)  # fmt: skip
    try:
        return cls(**table)
    except TypeError:
        missing = [k for k, p in inspect.signature(cls.__init__).parameters.items()
                   if k != "self" and p.default is inspect.Parameter.empty and k not in table]  # fmt: skip
        raise InputError(f"a {name} friction model needs {', '.join(missing)}", field=missing[0]) from None
