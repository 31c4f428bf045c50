"""What the realism and drift studies take from a scenario: its tables, its laws, and a study file.

``adaptcomp realism SCENARIO`` and ``adaptcomp robust SCENARIO`` set their conditions relative to a scenario
file or a shipped one (read as ``adaptcomp run`` reads it): each condition is the scenario with one table
changed (:func:`derive`), validated as a scenario file is, and swept over some of its numbers. A *study
file* gives conditions of one's own instead (``--study FILE``)::

    [[conditions]]
    name = "slow"                                   # names the report's section and the figure
    title = "Ts = 2 and 4 ms"                        # optional (the name by default)
    axes = {"controller.ts" = [0.002, 0.004]}        # what varies: the paths of adaptcomp.sweep (lists)
    by = "controller.ts"                             # optional: the axis the table groups by
    hold_h = true                                    # optional: controller.ts swept at the scenario's plant step
    seeds = true                                     # optional: sensors.seed over --seeds seeds, mean ± std
                                                     # (then axes may be left out)
    sensors = {noise = [1e-4, 0.0]}                  # optional: a table merged into the scenario's, key by key

The tables a condition may change are those of a scenario file (:data:`OVERRIDES`); each is merged into
the scenario's key by key (a key given replaces the scenario's). Every error names the file, the key as a
dotted path (``conditions[1].axes``) and what is allowed.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _toml
from .._validate import show
from ..errors import FileError, InputError
from ..files.scenario import Scenario, find, load, loads
from ..files.scenario_text import _typename, parse_toml, read_text
from ..parts.sampled import MAX_SUBSTEPS

__all__ = ["StudyError", "Spec", "OVERRIDES", "resolve", "derive", "tables", "part", "select_laws", "read_study",
           "sampled_base", "noise_levels", "velocity_spread", "sweep_held", "divides", "describe",
           "period", "num"]  # fmt: skip

#: the tables of a scenario a study file's condition may change
OVERRIDES = ("plant", "reference", "control", "simulation", "metrics", "model", "controller", "sensors", "actuator")
#: the keys of a ``[[conditions]]`` entry, and whether each is required
KEYS = {"name": True, "title": False, "axes": False, "by": False, "hold_h": False, "seeds": False,
        **dict.fromkeys(OVERRIDES, False)}  # fmt: skip
TOP = ("conditions", "description")
MAX_NAME = 60
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
DEFAULT_TS = 1e-3  # a continuous scenario's conditions that need samples are sampled at 1 kHz
DEFAULT_NOISE = (1e-3, 1e-2)  # the velocity noise of a scenario that has none
QUANTUM_NOISE = (0.5, 2.0)  # ... and its position noise, in quanta, when it computes the velocity from an encoder


class StudyError(FileError):
    """A study file is malformed or holds a bad value: ``FILE: KEY: message``, as a scenario file's."""


@dataclass(frozen=True)
class Spec:
    """What a study runs on, as a worker process rebuilds it: the scenario's text (None: the paper's case), a study
    file, the laws chosen by label (None: all) and the number of seeds."""

    text: str | None = None
    file: str = "<scenario>"
    study: str | None = None
    laws: tuple[str, ...] | None = None
    seeds: int = 20

    @classmethod
    def of(cls, scenario: Scenario | str | Path | None = None, *, study=None, laws=None, seeds: int = 20) -> Spec:
        """The spec of a scenario (a Scenario, a file, a shipped name, or None for the paper's case)."""
        if scenario is not None and not isinstance(scenario, Scenario):
            scenario = resolve(scenario)
        text, file = (None, "<scenario>") if scenario is None else (scenario.to_toml(), scenario.file)
        return cls(text=text, file=file, study=None if study is None else str(study),
                   laws=None if laws is None else tuple(laws), seeds=seeds)  # fmt: skip

    def scenario(self) -> Scenario | None:
        """The scenario (None: the paper's case)."""
        return None if self.text is None else _loads(self.text, self.file)


@functools.lru_cache(maxsize=8)
def _loads(text: str, file: str) -> Scenario:
    return loads(text, file=file)


def resolve(arg: str | Path) -> Scenario:
    """A scenario file, or the name of a shipped one, read and validated as ``adaptcomp run`` reads it."""
    return load(find(arg))


def tables(sc: Scenario) -> dict:
    """The scenario's tables, as its file would hold them (a fresh copy)."""
    return parse_toml(sc.to_toml(), sc.file)


def part(sc: Scenario, section: str) -> dict:
    """One table of the scenario (``{}`` when it has none)."""
    return dict(tables(sc).get(section, {}))


def _dump(data: dict) -> str:
    """The text of a scenario file from its tables."""
    text = "".join(f"{k} = {_toml.value(v)}\n" for k, v in data.items() if not isinstance(v, (dict, list)))
    for k, v in data.items():
        if isinstance(v, dict):
            text += "\n" + _toml.table(f"[{k}]", v)
    for k, v in data.items():
        if isinstance(v, list):
            text += "".join("\n" + _toml.table(f"[[{k}]]", entry) for entry in v)
    return text


def derive(sc: Scenario, changes: dict, *, file: str | None = None) -> Scenario:
    """The scenario with some of its tables replaced (a table given as None is removed), validated as a file is.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    changes : dict
        Table name (``"sensors"``, ``"laws"``, ...) -> its new content, or None to remove it.
    file : str, optional
        The name its errors give (the scenario's file by default).

    Returns
    -------
    Scenario
        The new scenario.
    """
    data = tables(sc)
    for section, table in changes.items():
        if table is None:
            data.pop(section, None)
        else:
            data[section] = table
    return loads(_dump(data), file=file or sc.file)


def select_laws(labels: list[str], chosen) -> list[str] | None:
    """The laws chosen by label (``--laws a,b`` or a list), checked against ``labels``; None: all of them."""
    if chosen is None:
        return None
    if isinstance(chosen, str):
        chosen = chosen.split(",")
    chosen = list(dict.fromkeys(w.strip() for w in chosen if isinstance(w, str) and w.strip()))
    if not chosen:
        raise InputError(f"--laws: give one or more law labels separated by commas; the labels are: "
                         f"{', '.join(labels)}", field="--laws")  # fmt: skip
    bad = [w for w in chosen if w not in labels]
    if bad:
        raise InputError(f"--laws: no law labelled {show(bad[0])}; the labels are: {', '.join(labels)}",
                         field="--laws")  # fmt: skip
    return chosen


def num(x: float) -> float:
    """A derived number (a multiple, a fraction) to 12 digits: 0.45, not 0.44999999999999996, in a table and a file."""
    return float(f"{x:.12g}")


def divides(span: float, ts: float) -> bool:
    """Whether ``ts`` is a sample period of a run of length ``span`` (the sweep's own rule)."""
    steps = round(span / ts)
    return steps >= 1 and abs(steps * ts - span) <= 1e-9 * max(1.0, abs(span))


def sampled_base(sc: Scenario) -> tuple[Scenario, str]:
    """The scenario as its sampled conditions start from, and what was added to it ("" when it is sampled).

    A continuous scenario gets a 1 kHz controller with h <= min(0.1 ms, its dt): the conditions that need
    samples (noise, an encoder) then differ from it in one thing at a time.
    """
    if sc.realism.controller is not None:
        return sc, ""
    m = max(10, math.ceil(DEFAULT_TS / sc.simulation.dt * (1 - 1e-9)))
    span = sc.simulation.t_end - sc.simulation.t0
    if not divides(span, DEFAULT_TS):
        raise InputError(f"the scenario is continuous and its span t_end - t0 = {span!r} s is not a whole number of "
                         f"the study's sample period {DEFAULT_TS:g} s; give it a [controller] ts, or a t_end of "
                         "whole milliseconds", field="simulation.t_end")  # fmt: skip
    sim = part(sc, "simulation")
    if sim.get("method", "rk4") != "rk4":  # a sampled loop integrates the plant by RK4 substeps
        del sim["method"]
    return derive(sc, {"controller": {"ts": DEFAULT_TS, "substeps": m}, "simulation": sim}), f"Ts = 1 ms ({m} substeps)"


def noise_levels(sc: Scenario, multiples) -> list[tuple[str, str, dict]]:
    """(name, what it is, the sensors table) of each noise level of a sampled scenario.

    With noise, the scenario's standard deviations times each multiple (``noise-x3``). Without: position noise of
    0.5 and 2 quanta when the velocity is computed from an encoder (``noise-0.5q``; noise below the quantum would
    not reach y1); else velocity noise of 1e-3 and 1e-2 (``noise-1e-3``), on x2 when it is measured and on x1
    when the velocity is computed from y1 (the sigma1 whose backward difference at Ts has that spread,
    sigma1 = sigma2 Ts / sqrt(2)).
    """
    sens = part(sc, "sensors")
    noise = sens.get("noise")
    if noise and any(v > 0 for v in noise):
        shown = "[" + ", ".join(f"{v:g}" for v in noise) + "]"
        return [(f"noise-x{k:g}", f"noise sigma = {k:g} × the scenario's {shown}",
                 {**sens, "noise": [num(k * v) for v in noise]}) for k in multiples]  # fmt: skip
    n, ts = sc.plant.n, sc.realism.controller.ts
    q = (sens.get("quantize") or {}).get("x1")
    if n >= 2 and q and sens.get("velocity", "measured") != "measured":  # below the quantum noise would not show
        return [(f"noise-{k:g}q", f"position noise sigma1 = {k:g} × the encoder's quantum {q:g}",
                 {**sens, "noise": [num(k * q)] + [0.0] * (n - 1)}) for k in QUANTUM_NOISE]  # fmt: skip
    out = []
    for level in DEFAULT_NOISE:
        sigma = [0.0] * n
        if n >= 2 and sens.get("velocity", "measured") == "measured":
            sigma[1], what = level, f"velocity noise sigma = {level:g}"
        elif n >= 2:
            sigma[0] = num(level * ts / math.sqrt(2.0))
            what = (f"position noise sigma1 = {sigma[0]:.3g} (its backward difference at Ts: velocity noise "
                    f"{level:g})")  # fmt: skip
        else:
            sigma[0], what = level, f"noise sigma = {level:g}"
        out.append((f"noise-{level:.0e}".replace("e-0", "e-"), what, {**sens, "noise": sigma}))
    return out


def velocity_spread(sens: dict, ts: float, n: int) -> float:
    """The standard deviation of the velocity the controller computes, from the sensors' noise and quantum.

    Measured: the velocity's noise. From y1: the backward difference, sqrt(2 sigma1^2 + q^2 / 6) / Ts, through
    the first-order filter's sqrt((1 - a) / (1 + a)) when there is one.
    """
    noise = list(sens.get("noise") or [0.0] * n)
    velocity = sens.get("velocity", "measured")
    if n < 2:
        return float(noise[0])
    if velocity == "measured":
        return float(noise[1])
    q = float((sens.get("quantize") or {}).get("x1", 0.0))
    spread = math.sqrt(2.0 * noise[0] ** 2 + q**2 / 6.0) / ts
    if velocity == "filtered":
        a = math.exp(-ts / float(sens["tau"]))
        spread *= math.sqrt((1.0 - a) / (1.0 + a))
    return spread


def sweep_held(sc: Scenario, axes: dict, *, hold_h: bool = False, **kw):
    """:func:`adaptcomp.sweep` of ``axes``; with ``hold_h``, ``controller.ts`` swept at the scenario's plant step.

    One sweep per sample period, its substeps the scenario's times Ts / its Ts (the plant integrated as finely as
    the scenario integrates it: a stiff truth stays within its stability limit), joined as one sweep's table
    (runs and points numbered on, traces padded with NaN to the longest).
    """
    from ..sweep import sweep

    ctl = sc.realism.controller
    if not hold_h or "controller.ts" not in axes or ctl is None:
        return sweep(sc, axes, **kw)
    import pandas as pd

    rest = {k: v for k, v in axes.items() if k not in ("controller.ts", "controller.substeps")}
    frames, traces, runs, points = [], {}, 0, 0
    for ts in axes["controller.ts"]:
        m = int(min(MAX_SUBSTEPS, max(1, round(ctl.substeps * float(ts) / ctl.ts))))
        df = sweep(sc, {"controller.ts": [ts], "controller.substeps": [m], **rest}, **kw)
        trace = df.attrs.pop("trace", {})
        df = df.copy()
        for label, tr in trace.items():
            traces.setdefault(label, []).append({**tr, "run": tr["run"] + runs})
        df["run"] += runs
        df["point"] += points
        runs, points = int(df["run"].max()) + 1, int(df["point"].max()) + 1
        frames.append(df)
    table = pd.concat(frames, ignore_index=True)
    if traces:
        table.attrs["trace"] = {label: _stack(parts) for label, parts in traces.items()}
    return table


def _stack(parts: list[dict]) -> dict:
    """The traces of several sweeps of one law as one (shorter runs padded with NaN)."""
    longest = max(p["data"].shape[1] for p in parts)
    data = [np.pad(p["data"], ((0, 0), (0, longest - p["data"].shape[1]), (0, 0)), constant_values=np.nan)
            for p in parts]  # fmt: skip
    return {"run": np.concatenate([p["run"] for p in parts]), "data": np.concatenate(data),
            "columns": parts[0]["columns"]}  # fmt: skip


def period(ts: float) -> str:
    """A sample period as a title shows it: 1 ms, 0.5 s."""
    return f"{ts * 1e3:g} ms" if ts < 1 else f"{ts:g} s"


def describe(sc: Scenario) -> str:
    """A scenario's loop in one line: its span, controller, sensors, actuator and friction."""
    rz, pl = sc.realism, sc.plant
    out = [f"{sc.simulation.t_end - sc.simulation.t0:g} s"]
    out.append(f"Ts = {period(rz.controller.ts)}, h = {rz.controller.h:.3g} s" if rz.controller
               else f"continuous, dt = {sc.simulation.dt:g} s")  # fmt: skip
    if pl.friction is not None:
        out.append(f"a {type(pl.friction).__name__} truth")
    if rz.sensors is not None:
        out.append(repr(rz.sensors))
    if rz.actuator is not None:
        out.append(repr(rz.actuator))
    return ", ".join(out)


# -- the study file ------------------------------------------------------------------------------------------


def _message(exc: FileError) -> str:
    """A file error's message without its ``FILE: KEY: `` prefix."""
    text = str(exc).removeprefix(f"{exc.file}: ")
    return text.removeprefix(f"{exc.key}: ") if exc.key else text


def read_study(path: str | Path, sc: Scenario, *, seeds: int, laws: list[str] | None = None) -> list[dict]:
    """The conditions of a study file, each checked against the scenario it changes.

    Parameters
    ----------
    path : str or Path
        The TOML file (see the module's docstring for its keys).
    sc : Scenario
        The scenario the conditions change.
    seeds : int
        The seeds of a condition with ``seeds = true`` (``sensors.seed`` = 0 .. seeds - 1).
    laws : list of str, optional
        The laws chosen (checked as the sweep checks them).

    Returns
    -------
    list of dict
        name, title, scenario, axes, by, seeds, hold_h of each condition, in the file's order.

    Raises
    ------
    StudyError
        For malformed TOML, an unknown or missing key, a wrong type or a bad value, naming the file and the
        dotted key (``conditions[0].sensors.noise``).
    """
    from ..sweep.plan import make_plan

    path = Path(path)
    file = str(path)
    data = parse_toml(read_text(path, StudyError), file, StudyError)
    for k in data:
        if k not in TOP:
            raise StudyError(file, k, f"unknown key; the keys of a study file are: {', '.join(TOP)}")
    if "description" in data and not isinstance(data["description"], str):
        raise StudyError(file, "description", f"must be a text, got {_typename(data['description'])}")
    entries = data.get("conditions")
    if not isinstance(entries, list) or not entries:
        raise StudyError(file, "conditions", "missing; give one or more [[conditions]] tables, each with a name and "
                         "its axes")  # fmt: skip
    base = tables(sc)
    out, names = [], set()
    for i, entry in enumerate(entries):
        key = f"conditions[{i}]"
        if not isinstance(entry, dict):
            raise StudyError(file, key, f"must be a table with name = '...' and axes = {{...}}, got {_typename(entry)}")
        for k in entry:
            if k not in KEYS:
                raise StudyError(file, f"{key}.{k}", f"unknown key; the keys of a condition are: {', '.join(KEYS)}")
        for k, what in (("name", 'a name for its section and figure, e.g. name = "slow"'),
                        ("axes", 'the numbers it varies, e.g. axes = {"controller.ts" = [0.002, 0.004]} (or seeds = '
                         'true alone)')):  # fmt: skip
            if k not in entry and not (k == "axes" and entry.get("seeds") is True):
                raise StudyError(file, f"{key}.{k}", f"missing; give {what}")
        name = entry["name"]
        if not isinstance(name, str) or not NAME.fullmatch(name) or len(name) > MAX_NAME:
            raise StudyError(file, f"{key}.name", f"must be a text of letters, digits, '-', '_' and '.' (at most "
                             f"{MAX_NAME}, it names the figure's file), got {_typename(name)}")  # fmt: skip
        if name in names:
            raise StudyError(file, f"{key}.name", f"{show(name)} is used twice; each condition needs its own name")
        names.add(name)
        title = entry.get("title", name)
        if not isinstance(title, str) or not title.strip() or "\n" in title:
            raise StudyError(file, f"{key}.title", f"must be a one-line text, got {_typename(title)}")
        for flag in ("seeds", "hold_h"):
            if flag in entry and not isinstance(entry[flag], bool):
                raise StudyError(file, f"{key}.{flag}", f"must be true or false, got {_typename(entry[flag])}")
        changed = dict(base)
        for section in OVERRIDES:
            if section in entry:
                if not isinstance(entry[section], dict):
                    raise StudyError(file, f"{key}.{section}", f"must be a table merged into the scenario's "
                                     f"[{section}], e.g. {section} = {{...}}, got "
                                     f"{_typename(entry[section])}")  # fmt: skip
                changed[section] = {**base.get(section, {}), **entry[section]}
        try:
            csc = loads(_dump(changed), file=f"{file}: {key}")
        except FileError as exc:
            raise StudyError(file, f"{key}.{exc.key}" if exc.key else key, _message(exc)) from None
        axes = entry.get("axes", {})
        if not isinstance(axes, dict) or not (axes or entry.get("seeds") is True):
            raise StudyError(file, f"{key}.axes", f"must be a non-empty table of paths to values, e.g. axes = "
                             f"{{\"controller.ts\" = [0.002, 0.004]}}, got {_typename(axes)}")  # fmt: skip
        axes = dict(axes)
        if entry.get("seeds", False):
            if "sensors.seed" in axes:
                raise StudyError(file, f"{key}.seeds", "give seeds = true or an axis sensors.seed, not both")
            if csc.realism.sensors is None:
                raise StudyError(file, f"{key}.seeds", "seeds = true varies sensors.seed, and the condition's "
                                 "scenario has no [sensors]; give it sensors = {noise = [...]}")  # fmt: skip
            axes["sensors.seed"] = list(range(seeds))
        by = entry.get("by")
        if by is not None and (not isinstance(by, str) or by not in axes):
            raise StudyError(file, f"{key}.by", f"must be one of its axes ({', '.join(axes)}), got {_typename(by)}")
        varied = [p for p, v in axes.items() if p != "sensors.seed" and not (isinstance(v, list) and len(v) == 1)]
        if len(varied) > 1 or (varied and by not in (None, varied[0])):
            raise StudyError(file, f"{key}.axes", f"a condition's table has a row per law and value of one axis: vary "
                             f"one number besides sensors.seed (it varies {', '.join(varied)}), and give it as by; "
                             "for a grid, run adaptcomp sweep")  # fmt: skip
        by = by or (varied[0] if varied else None)
        if entry.get("hold_h", False):
            if csc.realism.controller is None or not isinstance(axes.get("controller.ts"), list):
                raise StudyError(file, f"{key}.hold_h", "holds the plant's step while controller.ts varies: it "
                                 "needs a [controller] and an axis controller.ts given as a list")  # fmt: skip
            if "controller.substeps" in axes:
                raise StudyError(file, f"{key}.hold_h", "with hold_h the substeps follow Ts; give no axis "
                                 "controller.substeps")  # fmt: skip
        try:
            make_plan(csc, csc.to_toml(), axes, laws=laws, file=f"{file}: {key}")
        except FileError as exc:
            where = exc.key if exc.key.startswith("axes") else f"axes: {exc.key}" if exc.key else "axes"
            raise StudyError(file, f"{key}.{where}", _message(exc)) from None
        seeded = isinstance(axes.get("sensors.seed"), list) and len(axes["sensors.seed"]) > 1
        out.append({"name": name, "title": title, "scenario": csc, "axes": axes, "by": by, "seeds": seeded,
                    "hold_h": bool(entry.get("hold_h", False))})  # fmt: skip
    return out
