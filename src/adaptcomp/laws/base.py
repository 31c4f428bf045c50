"""What an update law is: a small object that states its equations symbolically.

A law never sees x_n' or the true theta: it may use t, x, x^d, e, s = B^T P e,
phi(x), the applied control u and its own state z (``docs/math.md``, "The update
laws").  It states, in :class:`LawEquations`,

* ``theta_hat``: the estimate as expressions of those signals and z;
* ``dz``: the derivative of its state z (which may use u and theta_hat);
* ``z0``: the initial state, from x(0), e(0), phi(0) and its settings;
* ``V``: its Lyapunov function (which may use the true theta, for checks only), or None.

Every law class that sets ``name`` registers itself in :data:`REGISTRY` when it
is defined; the engine, the scenario files, the sweeps and ``adaptcomp check``
find it there and never name it.
"""

from __future__ import annotations

import abc
import functools
import inspect
import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import ContractError, InputError, NotApplicable
from .user_code import user_code

if TYPE_CHECKING:
    from ..parts.plant import Plant

#: name (as written in scenario files) -> law class, in the order the classes were defined
REGISTRY: dict[str, type[Law]] = {}


@dataclass
class LawContext:
    """The signals a law may use, as sympy symbols, and a way to ask for parameters and states.

    :meth:`param` turns one of the law's numeric parameters into symbols, :meth:`state`
    declares states; the assembler reads ``symbols`` and ``states`` back after
    :meth:`Law.equations`.

    Parameters
    ----------
    n, r : int
        The order and the number of basis functions.
    t : sympy.Symbol
        The time.
    x, xd, e : list of sympy.Symbol
        The state, the desired state x^d and the error e = x - x^d (n each).
    s : sympy.Symbol
        s = B^T P e.
    phi : list of sympy.Symbol
        The values of the basis functions (r).
    phi_expr : list of sympy.Expr
        The basis functions as formulas in x, for derivations (Huang's g_i).
    u : sympy.Symbol
        The applied control.
    theta_hat : list of sympy.Symbol
        The estimate's own symbols, for z' (r).
    theta : list of sympy.Symbol
        The true theta: for V only.
    P : sympy.Matrix
        The Lyapunov matrix, as symbols.
    values : dict
        The law's numeric parameters (from :meth:`Law.parameters`), by name.
    symbols : dict
        The symbols handed out by :meth:`param`, by name.
    states : list of (str, int)
        The states declared by :meth:`state`: name and size.
    signals : list of (sympy.Symbol, sympy.Expr)
        The named signals declared by :meth:`signal`.
    u_excess : sympy.Symbol or None
        delta = u_cmd - sat(u_cmd), the command beyond the actuator's limit (0 inside it), where the
        actuator has a limit (None without one): :meth:`saturation_excess`.
    """

    n: int
    r: int
    t: sp.Symbol
    x: list[sp.Symbol]
    xd: list[sp.Symbol]
    e: list[sp.Symbol]
    s: sp.Symbol
    phi: list[sp.Symbol]
    phi_expr: list[sp.Expr]  # phi as formulas in x, for derivations
    u: sp.Symbol
    theta_hat: list[sp.Symbol]  # the estimate's own symbols (for dz)
    theta: list[sp.Symbol]  # the true theta: for V only
    P: sp.Matrix
    values: dict[str, np.ndarray] = field(default_factory=dict)
    symbols: dict[str, sp.Matrix] = field(default_factory=dict)
    states: list[tuple[str, int]] = field(default_factory=list)
    signals: list[tuple[sp.Symbol, sp.Expr]] = field(default_factory=list)
    u_excess: sp.Symbol | None = None  # u_cmd - sat(u_cmd), where the actuator has a limit

    def param(self, name: str) -> sp.Matrix:
        """The symbols of the law's numeric parameter ``name`` (a column or a matrix)."""
        if name not in self.symbols:
            if name not in self.values:
                raise ContractError(f"the law asked for parameter {name!r}, which its parameters() does not return")
            value = np.atleast_1d(self.values[name])
            shape = value.shape if value.ndim == 2 else (value.size, 1)
            syms = [
                [
                    sp.Symbol(f"p_law_{name}_{i}_{j}" if shape[1] > 1 else f"p_law_{name}_{i}", real=True)
                    for j in range(shape[1])
                ]
                for i in range(shape[0])
            ]
            self.symbols[name] = sp.Matrix(syms)
        return self.symbols[name]

    def saturation_excess(self, setting: str) -> sp.Symbol:
        """delta = u_cmd - sat(u_cmd), for a setting that needs it; refused where the actuator has no limit."""
        if self.u_excess is None:
            raise InputError(f"{setting} needs an actuator limit (actuator.u_max): without one the command is never "
                             "saturated, and there is nothing to stop", field=setting)  # fmt: skip
        return self.u_excess

    def signal(self, name: str, expr) -> sp.Symbol:
        """A named signal of the law, computed once before theta_hat (from x, e, s, phi and parameters)."""
        sym = sp.Symbol(name, real=True)
        if all(sym != s for s, _ in self.signals):
            self.signals.append((sym, sp.sympify(expr)))
        return sym

    def state(self, name: str, size: int) -> list[sp.Symbol]:
        """Declare ``size`` internal states of the law, named ``name1..``."""
        self.states.append((name, size))
        return state_symbols(name, size)


def state_symbols(name: str, size: int) -> list[sp.Symbol]:
    """The symbols of a law state block ``name`` of ``size`` entries (``z_name1``, ...)."""
    return [sp.Symbol(f"z_{name}{i + 1}", real=True) for i in range(size)]


@dataclass
class LawEquations:
    """What :meth:`Law.equations` returns.

    Parameters
    ----------
    theta_hat : list of sympy.Expr
        The estimate (r expressions).
    dz : list of sympy.Expr
        The derivative of each state the law declared.
    z0 : list of sympy.Expr
        The initial value of each state, from x(0), e(0), phi(0) and the parameters.
    V : sympy.Expr, optional
        The Lyapunov function (it may use the true theta), or None.
    V_text, Vdot : str
        V and V' as ``docs/math.md`` writes them.
    Vdot_where : str
        Where the identity V' = Vdot holds, when not everywhere its derivation needs a condition
        the plant may break (Huang's: every g_i continuously differentiable in x1..x_{n-1}), and
        where this plant breaks it; "" when it holds wherever the law's equations are defined.
    derived : dict
        What ``adaptcomp check`` prints for the law, display-ready: a name (``"g1(x)"``)
        and a text or a sympy expression.
    project : list of sympy.Expr, optional
        The law's state after its projection onto a box (a robust modification), from the
        state and x; the kernel applies it after every step (before every sample's use).
    dz_extra : list of sympy.Expr, optional
        Terms added to dz after it, as they are (a leakage), so that a zero term leaves the
        unmodified law's code and numbers unchanged.
    seat : list of sympy.Expr, optional
        The law's state at which its estimate is a given one (in the symbols ``ctx.theta_hat``) at the
        current signals: where adaptation resumes after a freeze (Huang: z = theta_hat + g(x)).  None:
        the loop solves theta_hat(z) = theta_hat for z, which needs an estimate affine in z.
    """

    theta_hat: list[sp.Expr]
    dz: list[sp.Expr] = field(default_factory=list)
    z0: list[sp.Expr] = field(default_factory=list)
    V: sp.Expr | None = None
    V_text: str = ""  # the V column of docs/math.md, as text
    Vdot: str = ""  # the V' column of docs/math.md, as text
    Vdot_where: str = ""  # where V' = Vdot holds, when a condition of the derivation is needed (huang.py)
    derived: dict[str, Any] = field(default_factory=dict)
    project: list[sp.Expr] | None = None  # the law's state after a projection onto its box (robust.py)
    dz_extra: list[sp.Expr] | None = None  # terms added to dz as they are, after it (robust.py's leakage)
    seat: list[sp.Expr] | None = None  # z from an estimate (ctx.theta_hat's symbols): where adaptation resumes


class _LawType(abc.ABCMeta):
    """The laws' metaclass: a setting a law does not have is an :class:`InputError` naming it, with the settings
    it has (Python's TypeError would name neither), wherever the law class comes from."""

    def __call__(cls, *args, **kwargs):
        try:
            return super().__call__(*args, **kwargs)
        except TypeError:
            refusal = _bad_settings(cls, args, kwargs)
            if refusal is None:  # the call binds: the TypeError is the law's own
                raise
            raise refusal from None


def _bad_settings(cls, args: tuple, kwargs: dict) -> InputError | None:
    """Why ``cls(*args, **kwargs)`` does not bind to the law's ``__init__`` (an error naming the setting), or None."""
    try:
        sig = inspect.signature(cls.__init__)
        sig.bind(None, *args, **kwargs)
    except TypeError as exc:
        why = str(exc)
    except ValueError:  # no signature to read
        return None
    else:
        return None
    names = [k for k in sig.parameters if k != "self"]
    has = f"its settings are: {', '.join(names) or '(none)'}"
    unknown = [k for k in kwargs if k not in sig.parameters]
    if unknown:
        from .robust import MODIFICATIONS as ROBUST

        key = unknown[0]
        extra = ""
        if key in ROBUST:
            takers = [n for n, c in REGISTRY.items() if key in c.setting_names()]
            extra = (f"; {key} is one of the robust modifications ({', '.join(ROBUST)}), a setting of the laws "
                     f"{', '.join(takers)}")  # fmt: skip
        return InputError(f"{cls.__name__} has no setting {key!r}; {has}{extra}", field=key)
    return InputError(f"{cls.__name__}: {why}; {has}")


class Law(abc.ABC, metaclass=_LawType):
    """Base class of update laws.

    The contract a law keeps (the engine, the scenario files and the sweeps rely on it,
    and ``tests/test_every_law.py`` checks it for every registered law):

    * **Name and registration.** A subclass that sets the class attribute ``name`` is
      registered in ``REGISTRY[name]`` when it is defined (``class L(Law, register=False)``
      opts out).  ``name`` is what scenario files write as ``law = "..."``.
    * **Settings.** The parameters of ``__init__`` are the law's settings; they become
      scenario keys and sweep axes.  Each is stored under its own name
      (``self.gamma = gamma``), so that ``type(law)(**law.get_params())`` rebuilds the
      same law.  ``__init__`` validates them, so that an error points at the place where a
      setting was given (not at the first run); errors are :class:`InputError` whose
      ``field`` is the setting's name.
    * **Numbers.** :meth:`parameters` returns every number the equations use, as arrays
      checked against the plant; :meth:`equations` asks for their symbols with
      ``ctx.param(name)``.  A number never changes the generated code.
    * **Structure.** Two laws share a compiled kernel when their :meth:`structure` is
      equal.  By default it is derived from every attribute of the law, public and
      private: texts, booleans, names and keys count; numbers (and None) do not.  So two
      laws that differ in a formula or a discrete setting never share a kernel, whether or
      not the author declared anything.  A number that changes the *form* of the
      equations (Friedland-Park's mu < 1) must also be kept as a non-numeric attribute
      (``self._regularized = mu < 1``).  A law written outside adaptcomp also counts its
      code: the methods of its classes, with the numbers and texts of their closures, of the
      module constants they read and of the class attributes, so that a class redefined in a
      notebook with other equations is a new structure, not the kernel of the old one.
    * **Plants.** :meth:`check_plant` raises :class:`NotApplicable` when the law does not
      apply to a plant (the caller adds the laws that do), and :class:`InputError` for a
      setting that is wrong on this plant.

    Parameters
    ----------
    theta_hat0 : sequence of float, optional
        The initial estimate (zeros by default); every law has it.
    """

    name: str = ""
    applies_to: str = "any order n and any basis phi(x)"

    def __init_subclass__(cls, register: bool = True, **kwargs):
        super().__init_subclass__(**kwargs)
        name = cls.__dict__.get("name")
        if not register or not name:
            return
        if name in REGISTRY and REGISTRY[name].__qualname__ != cls.__qualname__:
            raise TypeError(f"two update laws are named {name!r}: {REGISTRY[name].__qualname__} and {cls.__qualname__}")
        REGISTRY[name] = cls

    def __init__(self, theta_hat0=None):
        self.theta_hat0 = None if theta_hat0 is None else check.vector("theta_hat0", theta_hat0)

    def _set_robust(self, sigma=None, e_mod=None, projection=None, dead_zone=None, **integral) -> None:
        """Keep the robust modifications (:mod:`adaptcomp.laws.robust`) of a law that takes them; ``integral``:
        ``anti_windup``, for a law with an integral part of u (it is a setting of those laws only)."""
        from .robust import Robust

        self.sigma, self.e_mod, self.projection, self.dead_zone = sigma, e_mod, projection, dead_zone
        if "anti_windup" in integral:
            self.anti_windup = integral["anti_windup"]
        # its repr, which names the modifications present, is the structure's part of them (structure() reads every
        # attribute)
        self._robust = Robust(sigma=sigma, e_mod=e_mod, projection=projection, dead_zone=dead_zone, **integral)

    @property
    def robust(self):
        """The law's robust modifications (none for a law that takes none)."""
        from .robust import Robust

        return getattr(self, "_robust", None) or Robust()

    # -- numbers -----------------------------------------------------------
    def initial_estimate(self, r: int) -> np.ndarray:
        """theta_hat0 checked against the basis size r (zeros when not given)."""
        if self.theta_hat0 is None:
            return np.zeros(r)
        if self.theta_hat0.size != r:
            raise InputError(
                f"theta_hat0 has {self.theta_hat0.size} values but the basis has {r} functions", field="theta_hat0"
            )
        return self.theta_hat0

    def parameters(self, plant: Plant) -> dict[str, np.ndarray]:
        """Numeric parameters, validated against the plant (r, n)."""
        return {"theta_hat0": self.initial_estimate(plant.r), **self.robust.parameters(plant.r)}

    def check_plant(self, plant: Plant) -> None:  # noqa: B027 - a hook, empty by default
        """Raise :class:`NotApplicable` if the law does not apply to this plant."""

    def check_initial(self, plant: Plant, x0: np.ndarray) -> None:  # noqa: B027 - a hook, empty by default
        """Raise :class:`InputError` if a condition of the law fails at the initial state x0."""

    def check_loop(self, plant: Plant, control) -> None:  # noqa: B027 - a hook, empty by default
        """Raise :class:`InputError` if a condition of the law fails on this plant and control (a design's)."""

    def conditions(self, plant: Plant, control):
        """The conditions the law's derivation needs, each with its verdict, or None (``adaptcomp check``)."""
        return None

    def caveats(self, plant: Plant) -> list[str]:
        """Where the law's Lyapunov identity does not hold on this plant, one sentence each (none by default).

        ``adaptcomp check`` prints them as warnings; a law whose :meth:`check_loop` finds any warns
        with :class:`~adaptcomp.laws.proof.ProofWarning` at a run.
        """
        return []

    # -- equations ---------------------------------------------------------
    @abc.abstractmethod
    def equations(self, ctx: LawContext) -> LawEquations:
        """The law's equations in the signals of ``ctx`` (see :class:`LawContext`)."""

    def structure(self) -> tuple:
        """What makes the compiled code: the class (its code, for a law outside adaptcomp) and every
        non-numeric attribute."""
        cls = type(self)
        return (cls.__module__, cls.__qualname__, user_code(cls), structural_part(vars(self)))

    # -- settings ------------------------------------------------------------
    @classmethod
    def setting_names(cls) -> list[str]:
        """The names of the law's settings: the parameters of ``__init__``."""
        return list(_init_parameters(cls))

    def get_params(self) -> dict[str, Any]:
        """The settings, as given to ``__init__`` (``type(law)(**law.get_params())`` rebuilds it)."""
        return {k: getattr(self, k) for k in self.setting_names()}

    def __repr__(self) -> str:
        def show(v):
            return v.tolist() if isinstance(v, np.ndarray) else v

        args = ", ".join(f"{k}={show(v)!r}" for k, v in self.get_params().items() if v is not None)
        return f"{type(self).__name__}({args})"


@functools.cache
def _init_parameters(cls) -> tuple[str, ...]:
    """The parameters of a class's ``__init__`` (read once per class: simulate() asks on every call)."""
    return tuple(k for k in inspect.signature(cls.__init__).parameters if k != "self")


NUMBER = "#"


def structural_part(value: Any) -> Any:
    """``value`` with every number (and None) replaced by a marker: what can change the code.

    Texts, booleans, names and dictionary keys are kept; a list of numbers is one number.
    """
    kind = type(value)  # the plain types first: the abstract classes' isinstance is ten times slower
    if kind is float or kind is int:
        return NUMBER
    if kind is str or kind is bool:
        return value
    if value is None or isinstance(value, np.ndarray) and value.dtype.kind in "fiuc":
        return NUMBER
    if isinstance(value, (bool, np.bool_, str)):
        return value
    if isinstance(value, (numbers.Number, np.generic)):
        return NUMBER
    if isinstance(value, dict):
        return tuple(sorted((str(k), structural_part(v)) for k, v in value.items()))
    if isinstance(value, (list, tuple)):
        parts = tuple(structural_part(v) for v in value)
        return NUMBER if all(p == NUMBER for p in parts) else parts
    if isinstance(value, sp.Basic):
        return sp.srepr(value)
    return (type(value).__qualname__, repr(value))


def applicable(plant: Plant) -> list[str]:
    """The names of the registered laws that apply to a plant (with their default settings).

    Parameters
    ----------
    plant : Plant
        The plant.

    Returns
    -------
    list of str
        The names, in the order of ``REGISTRY``.
    """
    out = []
    for name, cls in REGISTRY.items():
        try:
            cls().check_plant(plant)
        except NotApplicable:
            continue
        except InputError:  # applies, but its default settings do not suit this plant
            pass
        out.append(name)
    return out


def column(values) -> sp.Matrix:
    """A sympy column of the given entries."""
    return sp.Matrix(list(values))


def gain(ctx: LawContext, name: str, diagonal: bool) -> sp.Matrix:
    """A gain matrix parameter: r symbols on the diagonal when it is diagonal, r^2 otherwise,
    so that the generated code does no work for the zeros of a diagonal gain."""
    m = ctx.param(name)
    return sp.diag(*list(m)) if diagonal else m


def gain_values(G: np.ndarray, diagonal: bool) -> np.ndarray:
    """The numbers of a gain matrix as :func:`gain` lays them out."""
    return np.diag(G).copy() if diagonal else G


def gain_and_inverse(G: np.ndarray, diagonal: bool) -> tuple[np.ndarray, np.ndarray]:
    """The numbers of a gain matrix and of its inverse, as :func:`gain` lays them out. A diagonal's inverse is
    1/d: what LAPACK's inverse gives for it, bit for bit (checked on 100,000 random diagonals), at a tenth of
    its cost."""
    if diagonal:
        d = np.diag(G).copy()
        return d, 1.0 / d
    return G, np.linalg.inv(G)


def inverse_gain_times(G: sp.Matrix, Ginv: sp.Matrix, c: sp.Matrix, diagonal: bool) -> list[sp.Expr]:
    """Gamma^-1 c as the laws state it: with a diagonal Gamma, c_i / Gamma_ii (so that a Gamma tuned at run time
    in the exported C is in step), else with the law's parameter Gamma^-1."""
    if diagonal:
        return [c[i] / G[i, i] for i in range(c.shape[0])]
    return list(Ginv * c)
