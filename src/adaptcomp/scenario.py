"""TOML scenario files: one file describes a study, validated before anything runs.

A scenario has the sections ``[plant]``, ``[reference]``, ``[control]``,
``[simulation]``, an optional ``[metrics]`` and a list ``[[laws]]``::

    [plant]
    order = 2
    basis = ["sign(x2)", "x1", "x2"]
    theta = [0.3, 0.1, 0.3]
    x0 = [0.5, 0.0]

    [reference]
    x1d = "cos(t)"

    [control]
    gains = [10.0, 5.0]        # or poles = [-2.0, -3.0]

    [simulation]
    t_end = 10.0
    dt = 0.001

    [[laws]]
    law = "sg"
    label = "proposed"
    gamma = 120

Every error names the file, the key as a dotted path (``laws[2].gamma``) and
what is allowed.
"""

from __future__ import annotations

import inspect
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .control import LinearizingControl
from .errors import InputError
from .integrators import METHODS
from .laws import REGISTRY
from .laws.base import Law
from .loop import assemble
from .plant import Plant
from .reference import Reference
from .result import Result
from .simulate import simulate, steps_of


class ScenarioError(InputError):
    """A scenario file is malformed or holds a bad value; the message names file and key."""

    def __init__(self, file: str, key: str, message: str):
        where = f"{file}: {key}: " if key else f"{file}: "
        super().__init__(where + message)
        self.file, self.key = file, key


NUMBER = (int, float)
LIST = (list,)
# section -> key -> (allowed python types, required, description of what is allowed)
SCHEMA: dict[str, dict[str, tuple[tuple, bool, str]]] = {
    "plant": {
        "order": ((int,), True, "an integer n >= 1"),
        "basis": (LIST, True, "a list of formulas over x1..xn, e.g. ['sign(x2)', 'x1']"),
        "theta": (LIST, True, "a list of numbers, one per basis function"),
        "x0": (LIST, True, "a list of n numbers"),
        "constants": ((dict,), False, "a table of named numbers, e.g. {a = 1.0}"),
    },
    "reference": {
        "x1d": ((str,), True, "a formula in t, e.g. 'cos(t)'"),
        "constants": ((dict,), False, "a table of named numbers"),
    },
    "control": {
        "gains": (LIST, False, "a list of n numbers k1..kn"),
        "poles": (LIST, False, "a list of n numbers (complex poles as [re, im] pairs)"),
        "Q": (LIST, False, "an n x n symmetric positive definite matrix (a list of rows)"),
    },
    "simulation": {
        "t_end": (NUMBER, True, "a number > 0"),
        "dt": (NUMBER, True, "a number > 0 that divides t_end"),
        "method": ((str,), False, f"one of {', '.join(METHODS)}"),
        "record_every": ((int,), False, "an integer >= 1"),
        "bound": (NUMBER, False, "a number > 0"),
    },
    "metrics": {
        "after": (NUMBER, False, "the time from which errors count as steady state"),
        "tol": (NUMBER, False, "a number > 0, the tolerance of the settling time of e1"),
        "theta_tol": (NUMBER, False, "a number > 0, the tolerance of parameter convergence"),
    },
}
TOP = {"name": ((str,), False, "a text"), "description": ((str,), False, "a text"),
       "plant": ((dict,), True, "a table [plant]"), "reference": ((dict,), True, "a table [reference]"),
       "control": ((dict,), True, "a table [control]"), "simulation": ((dict,), True, "a table [simulation]"),
       "metrics": ((dict,), False, "a table [metrics]"), "laws": ((list,), True, "a list of tables [[laws]]")}

_TYPE_NAMES = {int: "an integer", float: "a number", str: "a text", list: "a list", dict: "a table", bool: "true/false"}


def _typename(v) -> str:
    return _TYPE_NAMES.get(type(v), type(v).__name__) + f" ({v!r})" if not isinstance(v, (dict, list)) else \
        _TYPE_NAMES.get(type(v), type(v).__name__)


def _check_table(file: str, prefix: str, table: dict, schema: dict) -> None:
    for key in table:
        if key not in schema:
            raise ScenarioError(file, f"{prefix}{key}", f"unknown key; the allowed keys of "
                                f"[{prefix.rstrip('.') or 'top level'}] are: {', '.join(schema)}")
    for key, (types, required, allowed) in schema.items():
        if key not in table:
            if required:
                raise ScenarioError(file, f"{prefix}{key}", f"missing; it must be {allowed}")
            continue
        v = table[key]
        ok = isinstance(v, types) and not (isinstance(v, bool) and bool not in types)
        if not ok:
            raise ScenarioError(file, f"{prefix}{key}", f"must be {allowed}, got {_typename(v)}")


def _law_settings(cls: type[Law]) -> dict[str, inspect.Parameter]:
    return {k: p for k, p in inspect.signature(cls.__init__).parameters.items() if k != "self"}


@dataclass
class LawSpec:
    label: str
    law: Law
    settings: dict[str, Any]


@dataclass
class Scenario:
    """A validated study: the parts, the simulation settings and the laws to compare."""

    file: str
    name: str
    description: str
    plant: Plant
    x0: list[float]
    reference: Reference
    control: LinearizingControl
    simulation: dict[str, Any]
    laws: list[LawSpec]
    metrics: dict[str, float] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict)

    def run(self, spec: LawSpec, **overrides) -> Result:
        """Simulate one of the laws; never raises on divergence (the result says so)."""
        sim = {**self.simulation, **overrides}
        return simulate(self.plant, self.control, spec.law, self.reference, x0=self.x0, label=spec.label,
                        on_divergence="return", **sim)

    def run_all(self) -> list[Result]:
        return [self.run(spec) for spec in self.laws]

    def loops(self):
        """The assembled closed loop of each law (derivations done, nothing simulated)."""
        return [assemble(self.plant, self.control, spec.law, self.reference) for spec in self.laws]


def _wrap(file: str, prefix: str, exc: InputError) -> ScenarioError:
    """The error of a section's constructor, keyed by the field it names (else by the section)."""
    field = getattr(exc, "field", None)
    return ScenarioError(file, f"{prefix}{field}" if field else prefix.rstrip("."), str(exc))


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Raises
    ------
    ScenarioError
        For malformed TOML, an unknown or missing key, a wrong type or a bad
        value; the message names the file and the dotted key.
    """
    path = Path(path)
    file = str(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ScenarioError(file, "", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(file, "", f"cannot read it: {exc}") from None
    return loads(text, file=file)


def loads(text: str, *, file: str = "<scenario>") -> Scenario:
    """Validate a scenario given as TOML text (see :func:`load`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(file, "", f"malformed TOML: {exc}") from None
    _check_table(file, "", data, TOP)
    for section in ("plant", "reference", "control", "simulation", "metrics"):
        if section in data:
            _check_table(file, f"{section}.", data[section], SCHEMA[section])

    pl = data["plant"]
    for key in ("theta", "x0"):
        for i, v in enumerate(pl[key]):
            if isinstance(v, bool) or not isinstance(v, NUMBER):
                raise ScenarioError(file, f"plant.{key}[{i}]", f"must be a number, got {_typename(v)}")
    for i, b in enumerate(pl["basis"]):
        if not isinstance(b, str):
            raise ScenarioError(file, f"plant.basis[{i}]", f"must be a formula text, got {_typename(b)}")
    for name, v in pl.get("constants", {}).items():
        if isinstance(v, bool) or not isinstance(v, NUMBER):
            raise ScenarioError(file, f"plant.constants.{name}", f"must be a number, got {_typename(v)}")
    try:
        plant = Plant(order=pl["order"], basis=pl["basis"], theta=pl["theta"], constants=pl.get("constants"))
    except InputError as exc:
        raise _wrap(file, "plant.", exc) from None
    if len(pl["x0"]) != plant.n:
        raise ScenarioError(file, "plant.x0", f"has {len(pl['x0'])} values but the plant has order {plant.n}")

    rf = data["reference"]
    try:
        reference = Reference(rf["x1d"], constants=rf.get("constants"))
    except InputError as exc:
        raise ScenarioError(file, "reference.x1d", str(exc)) from None

    ct = data["control"]
    if ("gains" in ct) == ("poles" in ct):
        raise ScenarioError(file, "control", "give exactly one of control.gains or control.poles")
    try:
        if "gains" in ct:
            control = LinearizingControl(gains=ct["gains"], Q=ct.get("Q"))
        else:
            poles = [complex(p[0], p[1]) if isinstance(p, list) and len(p) == 2 else p for p in ct["poles"]]
            control = LinearizingControl(poles=poles, Q=ct.get("Q"))
    except InputError as exc:
        key = "Q" if exc.field == "Q" else ("gains" if "gains" in ct else "poles")
        raise ScenarioError(file, f"control.{key}", str(exc)) from None
    try:
        control.check_order(plant.n)
    except InputError as exc:
        raise ScenarioError(file, "control.gains" if "gains" in ct else "control.poles", str(exc)) from None

    sm = data["simulation"]
    sim = {"t_end": float(sm["t_end"]), "dt": float(sm["dt"]), "method": sm.get("method", "rk4"),
           "record_every": sm.get("record_every", 1), "bound": float(sm.get("bound", 1e6))}
    for key in ("t_end", "dt", "bound"):
        if not sim[key] > 0:
            raise ScenarioError(file, f"simulation.{key}", f"must be > 0, got {sim[key]!r}")
    if sim["method"] not in METHODS:
        raise ScenarioError(file, "simulation.method", f"must be one of {', '.join(METHODS)}, got "
                            f"{sim['method']!r}")
    if sim["record_every"] < 1:
        raise ScenarioError(file, "simulation.record_every", f"must be an integer >= 1, got {sim['record_every']}")
    try:
        steps_of(sim["t_end"], sim["dt"])
    except InputError as exc:
        raise ScenarioError(file, "simulation.dt", str(exc)) from None

    metrics = {k: float(v) for k, v in data.get("metrics", {}).items()}
    for key in ("tol", "theta_tol"):
        if key in metrics and not metrics[key] > 0:
            raise ScenarioError(file, f"metrics.{key}", f"must be > 0, got {metrics[key]!r}")

    if not data["laws"]:
        raise ScenarioError(file, "laws", "is empty; list at least one [[laws]] table")
    specs: list[LawSpec] = []
    labels: set[str] = set()
    for i, entry in enumerate(data["laws"]):
        prefix = f"laws[{i}]"
        if not isinstance(entry, dict):
            raise ScenarioError(file, prefix, f"must be a table with law = '...', got {_typename(entry)}")
        if "law" not in entry:
            raise ScenarioError(file, f"{prefix}.law", f"missing; it must be one of {', '.join(REGISTRY)}")
        name = entry["law"]
        if name not in REGISTRY:
            raise ScenarioError(file, f"{prefix}.law", f"unknown law {name!r}; the laws are: {', '.join(REGISTRY)}")
        cls = REGISTRY[name]
        allowed = _law_settings(cls)
        settings = {k: v for k, v in entry.items() if k not in ("law", "label")}
        for k in settings:
            if k not in allowed:
                raise ScenarioError(file, f"{prefix}.{k}", f"unknown setting of law {name!r}; its settings are: "
                                    f"{', '.join(allowed) or '(none)'} (and label)")
        label = entry.get("label", name)
        if not isinstance(label, str) or not label.strip():
            raise ScenarioError(file, f"{prefix}.label", f"must be a non-empty text, got {_typename(label)}")
        if label in labels:
            raise ScenarioError(file, f"{prefix}.label", f"{label!r} is used twice; labels name the output files "
                                "and must be unique")
        labels.add(label)
        try:
            law = cls(**settings)
            assemble(plant, control, law, reference)          # derivations and number checks, no simulation
        except InputError as exc:
            raise _wrap(file, f"{prefix}.", exc) from None
        specs.append(LawSpec(label=label, law=law, settings=settings))

    return Scenario(file=file, name=data.get("name", Path(file).stem), description=data.get("description", ""),
                    plant=plant, x0=[float(v) for v in pl["x0"]], reference=reference, control=control,
                    simulation=sim, laws=specs, metrics=metrics, raw=data)


def packaged(name: str) -> Path:
    """The path of a scenario shipped with adaptcomp, e.g. ``packaged("yoo-yang-2005")``."""
    base = resources.files("adaptcomp") / "scenarios"
    path = Path(str(base / f"{name}.toml"))
    if not path.exists():
        names = sorted(p.name[:-5] for p in Path(str(base)).glob("*.toml"))
        raise InputError(f"no shipped scenario {name!r}; the shipped ones are: {', '.join(names)}")
    return path
