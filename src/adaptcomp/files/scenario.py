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
    dt = 0.001                 # the keys are the fields of adaptcomp.settings.SimulationSettings

    [[laws]]
    law = "sg"
    label = "proposed"
    gamma = 120

Every error names the file, the key as a dotted path (``laws[2].gamma``) and
what is allowed.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .. import _validate as check
from ..errors import InputError
from ..kernel.engine import check_printable
from ..kernel.loop import assemble
from ..kernel.metrics import resolve_options
from ..laws import REGISTRY
from ..laws.base import Law
from ..parts.actuator import Actuator
from ..parts.adaptation import Adaptation
from ..parts.control import LinearizingControl
from ..parts.friction import from_table as friction_from_table
from ..parts.model import Model
from ..parts.plant import Plant
from ..parts.realism import IDEAL, Realism
from ..parts.reference import Reference
from ..parts.reference_model import ReferenceModel
from ..parts.sampled import Sampled
from ..parts.sensors import Sensors
from ..settings import SimulationSettings
from ..simulate import check_reference_step, initial_state, realism_kwargs, resolve_substeps, settings_for, simulate
from .result import Result
from .scenario_text import (
    MAX_LABEL,
    MODEL_KEYS,
    SECTIONS,
    TABLES,
    TOP,
    ScenarioError,
    _build,
    _check_keys,
    _file_name,
    _keys_of,
    _typename,
    parse_toml,
    read_text,
    to_toml,
)


@dataclass
class LawSpec:
    """One ``[[laws]]`` entry: its label, the law and the settings it was given."""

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
    reference: Reference | ReferenceModel
    control: LinearizingControl
    simulation: SimulationSettings
    laws: list[LawSpec]
    metrics: dict[str, float] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict)
    realism: Realism = IDEAL

    def run(self, spec: LawSpec, *, progress=None, **overrides) -> Result:
        """Simulate one of the laws; never raises on divergence (the result says so).

        ``progress`` is that of :func:`adaptcomp.simulate`; ``overrides`` change simulation settings.
        """
        sim = self.simulation.replace(**overrides) if overrides else self.simulation
        res = simulate(
            self.plant,
            self.control,
            spec.law,
            self.reference,
            x0=self.x0,
            label=spec.label,
            on_divergence="return",
            progress=progress,
            **realism_kwargs(self.realism),
            **sim.asdict(),
        )
        # provenance: the whole study as a scenario file (loads(...) of it gives this run again)
        res.info["scenario"] = self.to_toml() if not overrides else self.with_simulation(sim).to_toml()
        res.info["scenario_file"] = self.file
        return res

    @property
    def law_plant(self) -> Plant:
        """The plant as the laws see it: the model's basis and nominal theta, or the plant (truth = model)."""
        return self.realism.law_plant(self.plant)

    def with_simulation(self, simulation: SimulationSettings) -> Scenario:
        """The same study with other simulation settings."""
        return dataclasses.replace(self, simulation=simulation)

    @classmethod
    def build(cls, plant: Plant, control: LinearizingControl, laws, reference, x0, *, t_end: float | None = None,
              simulation: SimulationSettings | dict | None = None, metrics: dict | None = None,
              name: str = "study", description: str = "", model: Model | None = None,
              controller: Sampled | None = None, sensors: Sensors | None = None,
              actuator: Actuator | None = None) -> Scenario:  # fmt: skip
        """A scenario from objects, validated exactly as a scenario file is.

        Parameters
        ----------
        plant : Plant
            The plant.
        control : LinearizingControl
            The gains k (or poles) and Q.
        reference : str, Reference or ReferenceModel
            The desired trajectory: a formula x1d(t) such as ``"cos(t)"`` (a :class:`Reference`), a
            :class:`Reference` or a :class:`ReferenceModel`.
        laws : mapping of label to law, or sequence of laws
            The laws to compare (labelled by their names when given as a list).
        x0 : sequence of float
            The initial state.
        t_end : float, optional
            The final time (or give ``simulation``).
        simulation : SimulationSettings or dict, optional
            The simulation settings (``[simulation]``).
        metrics : dict, optional
            The metric options (``[metrics]``).
        name, description : str
            The scenario's name and description.
        model, controller, sensors, actuator : optional
            The parts beyond the paper's (see :func:`adaptcomp.simulate`).

        Returns
        -------
        Scenario
            The study; ``to_toml()`` writes it as a scenario file, and ``adaptcomp.sweep`` sweeps it.
        """
        file = f"<scenario {name}>" if isinstance(name, str) else "<scenario>"
        if not isinstance(plant, Plant):
            raise InputError(f"plant must be an adaptcomp.Plant, got {check.show(plant)}", field="plant")
        if not isinstance(control, LinearizingControl):
            raise InputError(f"control must be an adaptcomp.LinearizingControl (e.g. LinearizingControl(gains=[10, "
                             f"5])), got {check.show(control)}", field="control")  # fmt: skip
        if isinstance(reference, str):  # a formula x1d(t), as [reference] x1d = "..." writes it
            reference = Reference(reference)
        if not isinstance(reference, (Reference, ReferenceModel)):
            raise InputError(f"reference must be a formula x1d(t) such as 'cos(t)', an adaptcomp.Reference or an "
                             f"adaptcomp.ReferenceModel, got {check.show(reference)}", field="reference")  # fmt: skip
        if not isinstance(name, str):
            raise InputError(f"name must be a text, got {check.show(name)}", field="name")
        if not isinstance(description, str):
            raise InputError(f"description must be a text, got {check.show(description)}", field="description")
        x0 = _build(file, "plant.", lambda: check.vector("x0", x0, plant.n, what=f"one per state x1..x{plant.n}"))
        x0 = x0.tolist()  # checked as the file's plant.x0 would be
        if simulation is None:
            if t_end is None:
                raise InputError("give t_end or simulation", field="t_end")
            simulation = SimulationSettings(t_end=t_end)
        elif isinstance(simulation, dict):
            _check_keys(file, "simulation.", simulation, SECTIONS["simulation"])
            simulation = SimulationSettings(**simulation)
        elif not isinstance(simulation, SimulationSettings):
            raise InputError(f"simulation must be an adaptcomp.settings.SimulationSettings or a dict of its fields, "
                             f"got {check.show(simulation)}", field="simulation")  # fmt: skip
        if metrics is not None and not isinstance(metrics, dict):
            raise InputError(f"metrics must be a dict of metric options, got {check.show(metrics)}", field="metrics")
        if isinstance(laws, dict):
            specs = list(laws.items())
        elif isinstance(laws, (list, tuple)):
            specs = [(getattr(law, "name", None), law) for law in laws]
        else:
            raise InputError(f"laws must be a dict of label: law or a list of laws, got {check.show(laws)}",
                             field="laws")  # fmt: skip
        if not specs:
            raise InputError("laws is empty; give at least one law", field="laws")
        for i, (label, law) in enumerate(specs):
            if not isinstance(law, Law):
                key = f"laws[{label!r}]" if isinstance(laws, dict) else f"laws[{i}]"
                raise InputError(f"{key} must be an update law of adaptcomp.laws, got {check.show(law)}", field=key)
            if not isinstance(label, str):
                raise InputError(f"the label of laws[{i}] must be a text, got {check.show(label)}", field="laws")
        draft = cls(file="<scenario>", name=name, description=description, plant=plant, x0=x0,
                    reference=reference, control=control, simulation=simulation,
                    laws=[LawSpec(label=label, law=law, settings=law.get_params()) for label, law in specs],
                    metrics=dict(metrics or {}),
                    realism=Realism(model=model, controller=controller, sensors=sensors,
                                    actuator=actuator))  # fmt: skip
        return loads(draft.to_toml(), file=file)

    def to_toml(self) -> str:
        """The scenario as the text of a scenario file (``loads`` of it gives the same study)."""
        return to_toml(self)

    def save(self, path: str | Path) -> Path:
        """Write the scenario as a TOML file (atomically)."""
        from .._io import write_text

        return write_text(path, self.to_toml())

    def run_all(self) -> list[Result]:
        """Every law's run."""
        return [self.run(spec) for spec in self.laws]

    def loops(self):
        """The assembled closed loop of each law (derivations done, nothing simulated)."""
        return [assemble(self.plant, self.control, spec.law, self.reference, self.realism) for spec in self.laws]


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    Scenario
        The validated study.

    Raises
    ------
    ScenarioError
        For malformed TOML, an unknown or missing key, a wrong type or a bad
        value; the message names the file and the dotted key.
    """
    path = Path(path)
    return loads(read_text(path, ScenarioError), file=str(path))


def _reference(file: str, table: dict):
    """[reference]: a formula ``x1d``, or a reference model given ``command``, ``samples`` or ``file``."""
    model = [k for k in MODEL_KEYS if k in table]
    if not model:
        if "x1d" not in table:
            raise InputError(
                "missing; give x1d = 'formula' (a smooth reference, e.g. \"cos(t)\"), or the command of a reference "
                "model: command = 'formula', samples = [[t, r], ...] or file = 'r.csv', with bandwidth = ...",
                field="x1d",
            )
        extra = [k for k in table if k not in _keys_of(Reference)]
        if extra:
            raise InputError(f"{extra[0]} belongs to a reference model; give command, samples or file with it",
                             field=extra[0])  # fmt: skip
        return Reference(**table)
    if "x1d" in table:
        raise InputError(f"give x1d or {model[0]}, not both: x1d is a smooth x1d(t), {model[0]} the command of "
                         "a reference model", field="x1d")  # fmt: skip
    kw = dict(table)
    if "file" in kw and isinstance(kw["file"], str):
        kw["file"] = str(Path(file).parent / kw["file"])  # relative to the scenario file
    if "poles" in kw:
        kw["poles"] = _poles(kw["poles"])
    return ReferenceModel(**kw)


def _poles(values) -> list:
    """Poles as TOML writes them: numbers, and complex ones as [re, im] pairs."""
    if not isinstance(values, list):
        return values
    return [complex(p[0], p[1]) if isinstance(p, list) and len(p) == 2 else p for p in values]


def loads(text: str, *, file: str = "<scenario>") -> Scenario:
    """Validate a scenario given as TOML text (see :func:`load`)."""
    data = parse_toml(text, file, ScenarioError)
    _check_keys(file, "", data, TOP)
    kinds = {
        **{s: (dict, f"a table [{s}]") for s in TABLES},
        "laws": (list, "a list of tables [[laws]]"),
        "name": (str, "a text"),
        "description": (str, "a text"),
    }
    for key, (kind, want) in kinds.items():
        if key in data and not isinstance(data[key], kind):
            raise ScenarioError(file, key, f"must be {want}, got {_typename(data[key])}")
    for section in TABLES & set(data):
        _check_keys(file, f"{section}.", data[section], SECTIONS[section])
    if "name" in data:
        if len(data["name"]) > MAX_LABEL:
            raise ScenarioError(file, "name", f"is {len(data['name'])} characters long; the name names the output "
                                f"folder and holds at most {MAX_LABEL}")  # fmt: skip
        _file_name(file, "name", data["name"], "the name names the output folder")

    pl = dict(data["plant"])
    x0 = pl.pop("x0")
    if "friction" in pl:
        if not isinstance(pl["friction"], dict):
            raise ScenarioError(file, "plant.friction", f"must be a table [plant.friction] with model = '...', got "
                                f"{_typename(pl['friction'])}")  # fmt: skip
        pl["friction"] = _build(file, "plant.friction.", lambda: friction_from_table(pl["friction"]))
    plant = _build(file, "plant.", lambda: Plant(**pl))
    parts = {}
    for name, cls in (("model", Model), ("controller", Sampled), ("sensors", Sensors), ("actuator", Actuator),
                      ("adaptation", Adaptation)):  # fmt: skip
        if name in data:
            table = data[name]
            parts[name] = _build(file, f"{name}.", lambda cls=cls, table=table: cls(**table))
    if "adaptation" in parts and not parts["adaptation"].gated:  # always on: the loop of no schedule
        del parts["adaptation"]
    realism = _build(file, "", lambda: Realism(**parts))
    _build(file, "", lambda: realism.check(plant))
    law_plant = _build(file, "", lambda: realism.law_plant(plant))
    reference = _build(file, "reference.", lambda: _reference(file, data["reference"]))
    ct = dict(data["control"])
    if "poles" in ct:
        ct["poles"] = _poles(ct["poles"])
    control = _build(file, "control.", lambda: LinearizingControl(**ct))
    _build(file, "control.", lambda: control.check_order(plant.n))
    sim = _build(file, "simulation.", lambda: settings_for(realism, **data["simulation"]))
    x0 = _build(file, "plant.", lambda: initial_state(x0, plant.n, sim.bound))
    _build(file, "reference.", lambda: reference.check_span(sim.t0, sim.t_end, plant.n))
    # [controller] without substeps: chosen here, where the simulation's dt (1 ms by default) is known
    realism = _build(file, "simulation.", lambda: resolve_substeps(realism, plant, reference,
                     dt=data["simulation"].get("dt", 1e-3), t0=sim.t0, t_end=sim.t_end, x0=x0))  # fmt: skip
    _build(file, "reference.", lambda: check_reference_step(realism, plant, reference, sim))
    _build(file, "plant.", lambda: plant.check_span(sim.t0, sim.t_end))
    given = data.get("metrics", {})
    resolved = _build(file, "metrics.", lambda: resolve_options(sim.t0, sim.t_end, strict=True, **given))
    metrics = {k: resolved[k] for k in given}

    if not isinstance(data["laws"], list) or not data["laws"]:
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
            raise ScenarioError(
                file, f"{prefix}.law", f"unknown law {check.show(name)}; the laws are: {', '.join(REGISTRY)}"
            )
        cls = REGISTRY[name]
        allowed = cls.setting_names()
        settings = {k: v for k, v in entry.items() if k not in ("law", "label")}
        for k in settings:
            if k not in allowed:
                raise ScenarioError(
                    file,
                    f"{prefix}.{k}",
                    f"unknown setting of law {name!r}; its settings are: {', '.join(allowed) or '(none)'} (and label)",
                )
        label = entry.get("label", name)
        if not isinstance(label, str) or not label.strip():
            raise ScenarioError(file, f"{prefix}.label", f"must be a non-empty text, got {_typename(label)}")
        if len(label) > MAX_LABEL:
            raise ScenarioError(file, f"{prefix}.label", f"is {len(label)} characters long; labels name the output "
                                f"files and hold at most {MAX_LABEL}")  # fmt: skip
        _file_name(file, f"{prefix}.label", label, "labels name the output files")
        if label in labels:
            raise ScenarioError(
                file,
                f"{prefix}.label",
                f"{check.show(label)} is used twice; labels name the output files and must be unique",
            )
        labels.add(label)
        law = _build(file, f"{prefix}.", lambda cls=cls, settings=settings: cls(**settings))
        loop = _build(file, f"{prefix}.", lambda law=law: assemble(plant, control, law, reference, realism))
        _build(file, f"{prefix}.", lambda law=law: law.check_initial(law_plant, x0))
        _build(file, f"{prefix}.", lambda loop=loop: check_printable(loop, sim.method))
        _build(file, "simulation.", lambda loop=loop: sim.check_memory(1 + loop.n_y + len(loop.outputs)))
        specs.append(LawSpec(label=label, law=law, settings=settings))
    _build(file, "simulation.", lambda: sim.check_work(realism.controller.substeps if realism.sampled else 1))

    return Scenario(
        file=file,
        name=data.get("name", Path(file).stem),
        description=data.get("description", ""),
        plant=plant,
        x0=[float(v) for v in x0],
        reference=reference,
        control=control,
        simulation=sim,
        laws=specs,
        metrics=metrics,
        raw=data,
        realism=realism,
    )


def shipped() -> dict[str, str]:
    """The scenarios shipped with adaptcomp: name -> description."""
    base = Path(str(resources.files("adaptcomp") / "scenarios"))
    out = {}
    for path in sorted(base.glob("*.toml")):
        data = tomllib.loads(path.read_text())
        out[path.stem] = data.get("description", "")
    return out


def find(arg: str | Path) -> Path:
    """A scenario file's path, or the path of the shipped scenario of that name.

    Raises
    ------
    ScenarioError
        When ``arg`` is neither a file nor the name of a shipped scenario.
    """
    path = Path(arg)
    if path.exists() or path.suffix == ".toml" or "/" in str(arg):
        return path
    try:
        return packaged(str(arg))
    except InputError:
        names = ", ".join(shipped())
        raise ScenarioError(str(arg), "", f"no such file, nor a shipped scenario (the shipped ones are: {names}; "
                            "`adaptcomp list` describes them)") from None  # fmt: skip


def template(name: str) -> str:
    """The commented template scenario that `adaptcomp init NAME` writes."""
    text = (resources.files("adaptcomp") / "templates" / "scenario.toml").read_text()
    return text.replace("{name}", name).replace("{{", "{").replace("}}", "}")


def packaged(name: str) -> Path:
    """The path of a scenario shipped with adaptcomp, e.g. ``packaged("yoo-yang-2005")``."""
    base = resources.files("adaptcomp") / "scenarios"
    path = Path(str(base / f"{name}.toml"))
    if not path.exists():
        names = sorted(p.name[:-5] for p in Path(str(base)).glob("*.toml"))
        raise InputError(
            f"no shipped scenario {check.show(name)}; the shipped ones are: {', '.join(names)}", field="base"
        )
    return path
