"""Sweep axes: which number of the base scenario varies, and over which values or distribution.

Axis paths (the same dotted paths as scenario errors): ``plant.theta[i]``,
``plant.x0[i]``, ``plant.constants.NAME``, ``reference.constants.NAME``,
``control.gains[i]``, ``control.poles[i]``, ``laws.LABEL.SETTING`` or
``laws[j].SETTING`` (and ``...SETTING[i]`` for a vector setting such as theta_hat0), and
``laws.LABEL.constants.NAME`` (a named constant of a law's formulas: Huang's q, a design's Q and psi).

Distributions (:data:`DISTRIBUTIONS`): ``uniform`` (low, high), ``normal`` (mean, std), ``log-uniform``
(low, high, low > 0) and ``integers`` (low, high: integers, **both ends included**, numpy's
``rng.integers(low, high, endpoint=True)``), the one for a seed: ``{distribution = "integers", low = 0,
high = 999}`` on ``sensors.seed`` or ``sensors.run`` draws seeds 0..999.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import show
from ..errors import FileError
from ..files.scenario import Scenario
from ..parts.actuator import Actuator
from ..parts.sampled import Sampled
from ..parts.sensors import Sensors

__all__ = ["Axis", "SweepError", "DISTRIBUTIONS", "ALLOWED", "parse_axis", "sample"]

DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "log-uniform": ("low", "high"),
                 "integers": ("low", "high")}  # fmt: skip
MAX_INTEGER = 2**53  # an integer draw travels as a double: every integer up to it is exact


class SweepError(FileError):
    """A sweep specification is malformed or holds a bad value: ``FILE: KEY: message``, as a scenario's."""

    def __init__(self, file: str, key: str, message: str):
        super().__init__(file or "sweep", key, message)


@dataclass
class Axis:
    """One varied number: its path, what kind of number it is, and its grid or distribution."""

    path: str
    kind: str  # "x0" | "param" | "control" | "law"
    values: np.ndarray | None  # the grid, or None for a distribution
    dist: dict | None = None
    index: int | None = None  # vector element
    name: str = ""  # parameter block / setting name
    law: int | None = None  # the law an axis of kind "law" belongs to
    rule: str = ""  # what the values of a realism axis must be (see RULES)
    key: str | None = None  # the constant of a law's ``constants`` (laws.LABEL.constants.NAME)

    @property
    def is_grid(self) -> bool:
        """A list of values (else a distribution)."""
        return self.values is not None


_PATHS = [
    (re.compile(r"^plant\.(theta|x0)\[(\d+)\]$"), "plant_vec"),
    (re.compile(r"^plant\.constants\.([A-Za-z]\w*)$"), "plant_const"),
    (re.compile(r"^reference\.constants\.([A-Za-z]\w*)$"), "ref_const"),
    (re.compile(r"^control\.(gains|poles)\[(\d+)\]$"), "control"),
    (re.compile(r"^laws(?:\[(\d+)\]|\.([^\[\]]+?))\.constants\.([A-Za-z]\w*)$"), "law_const"),
    (re.compile(r"^laws(?:\[(\d+)\]|\.([^\[\]]+?))\.([A-Za-z]\w*)(?:\[(\d+)\])?$"), "law"),
    (
        re.compile(
            r"^(plant\.friction\.\w+|plant\.b|model\.nominal\[\d+\]|model\.b|(?:controller|sensors|actuator)\.[\w.\[\]]+)$"
        ),
        "realism",
    ),
]
# the realism parts a sweep reaches by their table's name, and the paths each declares
_PARTS = {"controller": Sampled, "sensors": Sensors, "actuator": Actuator}
ALLOWED = ("plant.theta[i], plant.x0[i], plant.constants.NAME, reference.constants.NAME, control.gains[i], "
           "control.poles[i], laws.LABEL.SETTING or laws[j].SETTING (SETTING[i] for a vector setting), "
           "laws.LABEL.constants.NAME, plant.friction.FIELD, plant.b, model.nominal[i], model.b, "
           + ", ".join(f"{name}.{path}" for name, cls in _PARTS.items() for path in cls.PATHS))  # fmt: skip

# what a realism axis' values must be: "positive", "nonnegative", "real", "integer" (>= 0), "count" (>= 1)
RULES = {"plant_b": "nonzero", "model_b": "positive", "theta": "real", "friction": "nonnegative"}


def _realism_target(path: str, sc: Scenario, ax: Axis, fail) -> None:
    """A number of the friction model, the model, the controller, the sensors or the actuator."""
    rz, pl = sc.realism, sc.plant
    head, _, rest = path.partition(".")
    if head == "plant" and rest.startswith("friction."):
        fr, name = pl.friction, rest.split(".", 1)[1]
        if fr is None:
            raise fail("the base plant has no friction model ([plant.friction])")
        if name not in fr.fields:
            raise fail(f"the {fr.name} friction model has no number {name!r}; its numbers: {', '.join(fr.fields)}")
        ax.name, ax.index = "friction", fr.fields.index(name)
        ax.rule = "positive" if name in fr.positive else "nonnegative"
        return
    if path == "plant.b":
        if pl.b is None:
            raise fail("the base plant gives no input gain b; set plant.b in the base scenario to vary it")
        ax.name, ax.index = "plant_b", 0
    elif head == "model":
        if rz.model is None:
            raise fail("the base scenario has no [model]")
        if rest == "b":
            if rz.model.b is None:
                raise fail("the base model gives no input gain b; set model.b in the base scenario to vary it")
            ax.name, ax.index = "model_b", 0
            ax.rule = RULES["model_b"]
            return
        i = int(re.search(r"\[(\d+)\]", rest).group(1))
        if i >= rz.model.r:
            raise fail(f"index {i} is out of range: model.nominal has {rz.model.r} values")
        ax.name, ax.index = "theta", i
    else:
        part = getattr(rz, head)
        if part is None:
            raise fail(f"the base scenario has no [{head}]" + (": it runs in continuous time" if head == "controller"
                                                                else ""))  # fmt: skip
        paths = part.sweep_paths(pl.n)
        if rest not in paths:
            shape = re.sub(r"\[\d+\]", "[i]", re.sub(r"\.x\d+$", ".xI", rest))
            if shape not in _PARTS[head].PATHS:
                raise fail(f"{head} has no number {rest!r}; its numbers: {', '.join(_PARTS[head].PATHS)}")
            why = part.missing(rest, pl.n)
            raise fail(why or f"the base scenario gives no {head}.{rest}; set it in the base scenario to vary it")
        ax.name, ax.index, ax.rule = paths[rest]
    ax.rule = ax.rule or RULES.get(ax.name, "real")


def _target(path: str, sc: Scenario, fail) -> Axis:
    """What the path names in the base scenario."""
    found = [(m, kind) for rx, kind in _PATHS if (m := rx.match(path))]
    if not found:
        raise fail(f"not a path that can vary; allowed: {ALLOWED}")
    m, kind = found[0]
    ax = Axis(path=path, kind="", values=None)
    n, r = sc.plant.n, sc.plant.r
    if kind == "realism":
        ax.kind = "param"
        _realism_target(path, sc, ax, fail)
    elif kind == "plant_vec":
        vec, i = m.group(1), int(m.group(2))
        size = r if vec == "theta" else n
        if i >= size:
            raise fail(f"index {i} is out of range: plant.{vec} has {size} values")
        truth = "plant_theta" if sc.realism.model is not None else "theta"
        ax.kind, ax.index, ax.name = ("param", i, truth) if vec == "theta" else ("x0", i, "x0")
    elif kind in ("plant_const", "ref_const"):
        part = sc.plant if kind == "plant_const" else sc.reference
        where = "plant" if kind == "plant_const" else "reference"
        if m.group(1) not in part.constants:
            raise fail(f"the {where} has no constant {m.group(1)!r} (its constants: "
                       f"{', '.join(part.constants) or 'none'})")  # fmt: skip
        ax.kind, ax.name, ax.index = "param", f"{'plant' if kind == 'plant_const' else 'ref'}_c_{m.group(1)}", 0
    elif kind == "control":
        what, i = m.group(1), int(m.group(2))
        given = "gains" if sc.control.gains is not None else "poles"
        if what != given:
            raise fail(f"the base scenario gives control.{given}, so vary control.{given}[i]")
        if i >= n:
            raise fail(f"index {i} is out of range: the plant has order {n}")
        ax.kind, ax.name, ax.index = "control", what, i
    else:
        j, label, setting = m.group(1), m.group(2), m.group(3)
        idx = m.group(4) if kind == "law" else None
        labels = [s.label for s in sc.laws]
        if j is not None:
            if int(j) >= len(labels):
                raise fail(f"laws[{j}] does not exist: the base has {len(labels)} laws")
            li = int(j)
        else:
            if label not in labels:
                raise fail(f"no law labelled {label!r}; the labels are: {', '.join(labels)}")
            li = labels.index(label)
        allowed = sc.laws[li].law.setting_names()
        if kind == "law_const":
            consts = getattr(sc.laws[li].law, "constants", None)
            if "constants" not in allowed or not consts or setting not in consts:
                raise fail(f"law {labels[li]!r} has no constant {setting!r} (its constants: "
                           f"{', '.join(consts or {}) or 'none'})")  # fmt: skip
            ax.kind, ax.name, ax.law, ax.key = "law", "constants", li, setting
            return ax
        if setting not in allowed:
            raise fail(f"law {labels[li]!r} has no setting {setting!r}; its settings are: {', '.join(allowed)}")
        ax.kind, ax.name, ax.law = "law", setting, li
        ax.index = None if idx is None else int(idx)
    return ax


def parse_axis(path: str, spec: Any, sc: Scenario, *, file: str = "") -> Axis:
    """Check one axis against the base scenario; its values or its distribution."""
    key = f"axes.{path!r}" if file else f"axis {path!r}"

    def fail(message: str) -> SweepError:
        return SweepError(file, key, message)

    ax = _target(path, sc, fail)
    if isinstance(spec, list):
        if not spec:
            raise fail("an empty list; give at least one value")
        bad = [v for v in spec if isinstance(v, bool) or not isinstance(v, (int, float))]
        if bad:
            raise fail(f"a grid must be a list of numbers, got {show(bad[0])}")
        ax.values = np.array(spec, dtype=float)
        if not np.all(np.isfinite(ax.values)):
            raise fail("a grid must hold finite numbers")
        bad = rule_violation(ax, ax.values, sc)
        if bad:
            raise fail(bad)
    elif isinstance(spec, Mapping):
        d = dict(spec)
        name = d.pop("distribution", None)
        if name not in DISTRIBUTIONS:
            raise fail(f"distribution must be one of {', '.join(DISTRIBUTIONS)}, got {show(name)}")
        need = DISTRIBUTIONS[name]
        seed = d.pop("seed", None)
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise fail(f"seed must be an integer >= 0, got {show(seed)}")
        extra = set(d) - set(need)
        if extra:
            raise fail(
                f"unknown key {sorted(extra)[0]!r} of {_a(name)} distribution; it takes {', '.join(need)} and seed"
            )
        for k in need:
            if k not in d or isinstance(d[k], bool) or not isinstance(d[k], (int, float)) or not math.isfinite(d[k]):
                raise fail(f"{_a(name)} distribution needs a number {k!r}")
        if name == "integers":
            ax.dist = {"distribution": name, **_integer_bounds(d, fail), "seed": seed}
            return _checked_integers(ax, sc, fail)
        a, b = float(d[need[0]]), float(d[need[1]])
        if name == "normal" and not b > 0:
            raise fail(f"std must be > 0, got {b!r}")
        if name != "normal" and not b > a:
            raise fail(f"high must be > low, got low = {a!r}, high = {b!r}")
        if name == "log-uniform" and not a > 0:
            raise fail(f"a log-uniform distribution needs low > 0, got {a!r}")
        ax.dist = {"distribution": name, need[0]: a, need[1]: b, "seed": seed}
    else:
        raise fail("must be a list of values (a grid) or a table {distribution = 'uniform', low = ..., high = ...}")
    return ax


def _a(name: str) -> str:
    """ "a uniform", "an integers" (by the sound: "uniform" starts with a y)"""
    return ("an " if name[0] in "aeio" else "a ") + name


def _integer_bounds(d: dict, fail) -> dict:
    """low and high of an integers distribution: integers (3.0 is 3), |.| <= 2^53, low <= high (both drawn)."""
    out = {}
    for k in ("low", "high"):
        v = d[k]
        if isinstance(v, float) and not v.is_integer():
            raise fail(f"an integers distribution needs an integer {k!r}, got {v!r}")
        if abs(v) > MAX_INTEGER:
            raise fail(f"{k} must be between -2^53 and 2^53 (a draw is stored as a double), got {v!r}")
        out[k] = int(v)
    if out["high"] < out["low"]:
        raise fail(f"high must be >= low (both ends are drawn), got low = {out['low']!r}, high = {out['high']!r}")
    return out


def _checked_integers(ax: Axis, sc: Scenario, fail) -> Axis:
    """An integers axis whose range the target allows (sensors.seed: >= 0): refused at the bound that is not."""
    for k in ("low", "high"):
        bad = rule_violation(ax, np.array([float(ax.dist[k])]), sc)
        if bad:
            raise fail(f"{k} = {ax.dist[k]!r} is not allowed here: {bad}")
    return ax


def rule_violation(ax: Axis, values: np.ndarray, sc: Scenario) -> str | None:
    """Why some values of a realism axis are not allowed (None: all are)."""
    rule = ax.rule
    if not rule or rule == "real":
        return None
    ok = {"positive": values > 0, "nonnegative": values >= 0, "nonzero": values != 0,
          "integer": (values >= 0) & (values == np.round(values)) & (values < 2**53),
          "count": (values >= 1) & (values == np.round(values)) & (values <= 1e6)}[rule]  # fmt: skip
    if ax.name == "ctl_ts" and ax.index == 0:
        span = sc.simulation.t_end - sc.simulation.t0
        with np.errstate(all="ignore"):
            steps = np.round(span / values)
            ok = ok & (steps >= 1) & (np.abs(steps * values - span) <= 1e-9 * max(1.0, abs(span)))
        if not np.all(ok):
            v = float(values[~ok][0])
            return f"{v!r} is not a sample period that divides the run's span t_end - t0 = {span!r}"
    if np.all(ok):
        return None
    v = float(values[~ok][0])  # a Python float: numpy's repr would show np.float64(...)
    what = {"positive": "> 0", "nonnegative": ">= 0", "nonzero": "!= 0", "integer": "an integer >= 0",
            "count": "an integer >= 1"}[rule]  # fmt: skip
    return f"the values must be {what}, got {v!r}"


def sample(ax: Axis, runs: int, seed: int, position: int) -> np.ndarray:
    """``runs`` samples of a distribution axis.

    An axis with a seed of its own draws from that seed; the others draw from the
    stream ``[seed, position]`` (``position``: the axis' place in the spec), so two
    axes never share a stream.
    """
    d = ax.dist
    rng = np.random.default_rng(d["seed"] if d["seed"] is not None else [seed, position])
    if d["distribution"] == "uniform":
        return rng.uniform(d["low"], d["high"], runs)
    if d["distribution"] == "normal":
        return rng.normal(d["mean"], d["std"], runs)
    if d["distribution"] == "integers":  # high included
        return rng.integers(d["low"], d["high"], size=runs, endpoint=True).astype(float)
    return np.exp(rng.uniform(math.log(d["low"]), math.log(d["high"]), runs))
