"""What a scenario file may hold and how its text is read and written: the keys of each table (from the parts'
signatures), their checks, the file's size and names, and the errors of a scenario file (``ScenarioError``,
naming the file and the key); :mod:`adaptcomp.files.scenario` builds the scenario from them."""

from __future__ import annotations

import dataclasses
import inspect
import re
import tomllib
import unicodedata
from pathlib import Path

from .. import _validate as check
from ..errors import FileError, InputError, SetupError
from ..kernel.metrics import OPTIONS
from ..parts.actuator import Actuator
from ..parts.control import LinearizingControl
from ..parts.model import Model
from ..parts.plant import Plant
from ..parts.reference import Reference
from ..parts.reference_model import ReferenceModel
from ..parts.sampled import Sampled
from ..parts.sensors import Sensors
from ..settings import SimulationSettings

MODEL_KEYS = ("command", "samples", "file")


class ScenarioError(FileError):
    """A scenario file is malformed or holds a bad value; the message names file and key."""


def _signature(cls) -> dict[str, inspect.Parameter]:
    return {k: p for k, p in inspect.signature(cls.__init__).parameters.items() if k != "self"}


def _keys_of(cls, extra: dict[str, bool] | None = None) -> dict[str, bool]:
    """The keys of a section built by ``cls(**table)``: its settings, and whether each is required."""
    keys = {k: p.default is inspect.Parameter.empty for k, p in _signature(cls).items()}
    return {**keys, **(extra or {})}


def _described(section: str, key: str) -> str:
    """What a key holds, from the numpydoc Parameters of the class its section builds."""
    if (section, key) == ("plant", "x0"):
        return "the initial state, a list of n numbers"
    cls = {"plant": Plant, "reference": ReferenceModel if key in MODEL_KEYS + ("bandwidth", "interpolation")
           else Reference, "control": LinearizingControl,
           "simulation": SimulationSettings}.get(section)  # fmt: skip
    m = re.search(rf"^{re.escape(key)} : .*\n((?:[ ]{{4}}.*\n?)+)", inspect.getdoc(cls) or "", re.M) if cls else None
    if not m:
        return ""
    text = " ".join(m.group(1).split()).replace("``", "")
    text = re.split(r"\. (?=[A-Z])", text)[0].rstrip(".")
    return text[:1].lower() + text[1:]


# section -> key -> required; each section's values are checked by the constructor it goes to
SECTIONS: dict[str, dict[str, bool]] = {
    "plant": _keys_of(Plant, {"x0": True}),
    # a formula x1d, or the command of a reference model: required keys are checked by _reference
    "reference": {k: False for k in {**_keys_of(Reference), **_keys_of(ReferenceModel)}},
    "control": _keys_of(LinearizingControl),
    "simulation": {f.name: f.default is dataclasses.MISSING for f in SimulationSettings.fields()},
    "metrics": {k: False for k in OPTIONS},
    "model": _keys_of(Model),
    "controller": _keys_of(Sampled),
    "sensors": _keys_of(Sensors),
    "actuator": _keys_of(Actuator),
    "adaptation": {"schedule": True},  # when the law adapts (parts/adaptation.py); the switch is a controller's
}
REALISM = ("model", "controller", "sensors", "actuator", "adaptation")  # the optional parts beyond the paper's
TOP = {
    "name": False,
    "description": False,
    "plant": True,
    "reference": True,
    "control": True,
    "simulation": True,
    "metrics": False,
    **dict.fromkeys(REALISM, False),
    "laws": True,
}
TABLES = {"plant", "reference", "control", "simulation", "metrics", *REALISM}

_TYPE_NAMES = {int: "an integer", float: "a number", str: "a text", list: "a list", dict: "a table", bool: "true/false"}


def _typename(v) -> str:
    return (
        _TYPE_NAMES.get(type(v), type(v).__name__) + f" ({check.show(v)})"
        if not isinstance(v, (dict, list))
        else _TYPE_NAMES.get(type(v), type(v).__name__)
    )


def _check_keys(file: str, prefix: str, table: dict, keys: dict[str, bool]) -> None:
    for key in table:
        if key not in keys:
            raise ScenarioError(
                file,
                f"{prefix}{key}",
                f"unknown key; the allowed keys of [{prefix.rstrip('.') or 'top level'}] are: {', '.join(keys)}",
            )
    for key, required in keys.items():
        if required and key not in table:
            what = _described(prefix.rstrip("."), key)
            raise ScenarioError(file, f"{prefix}{key}", "missing" + (f"; it is {what}" if what else ""))


def _wrap(file: str, prefix: str, exc: InputError) -> ScenarioError:
    """The error of a section's constructor, keyed by the field it names (else by the section)."""
    key = f"{prefix}{exc.field}" if exc.field else prefix.rstrip(".")
    return ScenarioError(file, key, str(exc))


def _build(file: str, prefix: str, make):
    try:
        return make()
    except (FileError, SetupError):  # keyed already, or not a value of the scenario
        raise
    except InputError as exc:
        raise _wrap(file, prefix, exc) from None


def read_text(path: Path, error) -> str:
    """The text of a study file; a missing, unreadable, huge, binary or non-UTF-8 file is an ``error``."""
    file = str(path)
    try:
        if path.is_dir():
            raise error(file, "", "is a folder, not a TOML file")
        if path.exists() and not path.is_file():
            raise error(file, "", "is not a regular file (a device or a pipe?); give a TOML file")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE + 1)
    except FileNotFoundError:
        raise error(file, "", "no such file") from None
    except OSError as exc:
        raise error(file, "", f"cannot read it: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE:
        raise error(file, "", f"is larger than {MAX_FILE} bytes; a study file is a small TOML text")
    if b"\x00" in raw:
        raise error(file, "", "is a binary file, not a TOML text")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(file, "", f"is not UTF-8 text (byte {exc.start}); save it as UTF-8") from None


MAX_FILE = 1_000_000  # characters of a scenario or sweep file
MAX_LABEL = 100  # characters of a label (it names files)


def _file_name(file: str, key: str, text: str, why: str) -> None:
    """Refuse a name or label that could not name a file as it is: a control character (NUL, a newline), a
    path separator, or only dots (``..`` names the folder above)."""
    bad = next((c for c in text if unicodedata.category(c) == "Cc" or c in "/\\"), None)
    if bad is not None:
        what = f"the path separator {bad!r}" if bad in "/\\" else f"the control character {bad!r}"
        raise ScenarioError(file, key, f"{check.show(text)} holds {what}; {why}: use letters, digits, spaces and "
                            "punctuation other than / and \\")  # fmt: skip
    if not text.strip():
        raise ScenarioError(file, key, f"must be a non-empty text, got {check.show(text)}")
    if not text.strip(". "):
        raise ScenarioError(file, key, f"{check.show(text)} is only dots; {why}: use letters or digits")


def parse_toml(text: str, file: str, error=None) -> dict:
    """The tables of a TOML text; malformed, huge or too deeply nested text is an ``error(file, "", why)``."""
    error = error or ScenarioError
    if len(text) > MAX_FILE:
        raise error(file, "", f"is {len(text)} characters long; a study file holds at most {MAX_FILE}")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(file, "", f"malformed TOML: {exc}") from None
    except RecursionError:
        raise error(file, "", "malformed TOML: its arrays or tables are nested too deeply") from None


def _part_tables(sc) -> dict[str, dict]:
    """The sections of a scenario file, from its objects."""
    pl, ct, ref = sc.plant, sc.control, sc.reference
    plant = {"order": pl.n, "basis": list(pl.basis), "theta": pl.theta.tolist(), "x0": list(sc.x0),
             "constants": dict(pl.constants) or None, "forces": pl.forces, "names": pl.names,
             "b": pl.b, "disturbance": pl.disturbance}  # fmt: skip
    if not pl.has_basis:
        del plant["basis"], plant["theta"]
    if pl.friction is not None:
        plant["friction"] = pl.friction.as_dict()
    if isinstance(ref, ReferenceModel):
        reference = {"command": ref.command,
                     "samples": None if ref.samples is None else ref.samples.tolist(),
                     "interpolation": ref.interpolation if ref.samples is not None else None,
                     "bandwidth": ref.bandwidth, "poles": _pole_pairs(ref.poles),
                     "constants": dict(ref.constants) or None,
                     "xd0": None if ref.xd0 is None else ref.xd0.tolist()}  # fmt: skip
    else:
        reference = {"x1d": ref.formula, "constants": dict(ref.constants) or None}
    control = {"gains": ct.k.tolist()} if ct.gains is not None else {"poles": _pole_pairs(ct.poles)}
    if ct.Q_given:
        control["Q"] = ct.Q.tolist()
    sim = sc.simulation.asdict()
    if sc.realism.controller is not None and sc.realism.controller.substeps is not None:
        sim.pop("dt")  # the sample period is controller.ts (dt bounds h only while the substeps are to be chosen)
    return {"plant": plant, "reference": reference, "control": control, "simulation": sim,
            "metrics": dict(sc.metrics) or None, **sc.realism.as_tables()}  # fmt: skip


def _pole_pairs(poles):
    if poles is None:
        return None
    return [[float(complex(p).real), float(complex(p).imag)] if complex(p).imag else float(complex(p).real)
            for p in poles]  # fmt: skip


def to_toml(sc) -> str:
    """A scenario as the text of a scenario file."""
    from .. import _toml

    lines = [f"name = {_toml.value(sc.name)}"]
    if sc.description:
        lines.append(f"description = {_toml.value(sc.description)}")
    text = "\n".join(lines) + "\n"
    for section, items in _part_tables(sc).items():
        if items is not None:
            text += "\n" + _toml.table(f"[{section}]", items)
    for spec in sc.laws:
        text += "\n" + _toml.table("[[laws]]", {"law": spec.law.name, "label": spec.label, **spec.law.get_params()})
    return text
