"""The parts of a realistic loop beyond the paper's, checked together against a plant.

:func:`adaptcomp.simulate` takes them one by one (``model=``, ``controller=``,
``sensors=``, ``actuator=``); this bundle is what the assembler, the scenario files and
the sweeps pass around.  The default (all None) is the paper's ideal loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _validate as check
from ..errors import InputError
from .actuator import Actuator
from .adaptation import Adaptation
from .model import Model
from .plant import Plant
from .sampled import Sampled
from .sensors import Sensors

__all__ = ["Realism"]


@dataclass(frozen=True, eq=False)
class Realism:
    """The model the compensator assumes, the sampled-data controller, the sensors and the actuator."""

    model: Model | None = None
    controller: Sampled | None = None
    sensors: Sensors | None = None
    actuator: Actuator | None = None
    adaptation: Adaptation | None = None  # when the law adapts (None: always, no gate in the code)
    chosen: str | None = None  # how the controller's substeps were chosen by the run (None: given, or no controller)

    def __post_init__(self):
        for value, kind, name in (
            (self.model, Model, "model"),
            (self.controller, Sampled, "controller"),
            (self.sensors, Sensors, "sensors"),
            (self.actuator, Actuator, "actuator"),
            (self.adaptation, Adaptation, "adapt"),
        ):
            if value is not None and not isinstance(value, kind):
                raise InputError(f"{name} must be an adaptcomp.{kind.__name__}, got {check.show(value)}", field=name)
        if self.controller is None:
            if self.sensors is not None:
                raise InputError("sensors need a sampled-data controller: give controller=adaptcomp.Sampled(ts=...)",
                                 field="sensors")  # fmt: skip
            if self.actuator is not None and self.actuator.rate_max is not None:
                raise InputError("a rate limit needs a sampled-data controller: give controller=adaptcomp."
                                 "Sampled(ts=...)", field="actuator.rate_max")  # fmt: skip

    @property
    def sampled(self) -> bool:
        return self.controller is not None

    @property
    def is_ideal(self) -> bool:
        return (self.model is None and self.controller is None and self.sensors is None and self.actuator is None
                and self.adaptation is None)  # fmt: skip

    def law_plant(self, plant: Plant) -> Plant:
        """What the law is built from: the model's view of the plant, or the plant itself (truth = model)."""
        if self.model is not None:
            return self.model.view(plant.n)
        if not plant.has_basis:
            raise InputError(
                "the plant has no basis (its friction is a model of adaptcomp.friction): give the "
                "compensator's model=adaptcomp.Model(basis=[...], nominal=[...])",
                field="model",
            )
        return plant

    def check(self, plant: Plant) -> None:
        if self.sensors is not None:
            self.sensors.check_order(plant.n)
        if self.model is not None:
            self.model.check_order(plant.n)

    def structure(self, n: int) -> tuple:
        if self.is_ideal:
            return ()
        return (
            None if self.model is None else self.model.structure(),
            None if self.controller is None else self.controller.structure(),
            None if self.sensors is None else self.sensors.structure(n),
            None if self.actuator is None else self.actuator.structure(),
        ) + (() if self.adaptation is None else (self.adaptation.structure(),))

    def parameters(self, plant: Plant) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        if self.model is not None:
            view = self.model.view(plant.n)
            out["theta"] = view.theta
            out.update({f"model_c_{k}": np.array([float(v)]) for k, v in view.constants.items()})
            if self.model.b is not None:
                out["model_b"] = np.array([self.model.b])
        for part in (self.controller, self.actuator):
            if part is not None:
                out.update(part.parameters())
        if self.sensors is not None:
            out.update(self.sensors.parameters(plant.n))
        if self.adaptation is not None:
            out.update(self.adaptation.parameters())
        return out

    def as_tables(self) -> dict[str, dict]:
        """The scenario tables of these parts (``[model]``, ``[controller]``, ``[sensors]``, ``[actuator]``)."""
        out = {}
        if self.model is not None:
            m = {"basis": list(self.model.basis), "nominal": [float(v) for v in self.model.nominal]}
            if self.model.constants:
                m["constants"] = dict(self.model.constants)
            if self.model.names:
                m["names"] = list(self.model.names)
            if self.model.b is not None:
                m["b"] = self.model.b
            if self.model.units:
                m["units"] = dict(self.model.units)
            out["model"] = m
        for name, part in (("controller", self.controller), ("sensors", self.sensors), ("actuator", self.actuator)):
            if part is not None:
                out[name] = part.as_dict()
        if self.adaptation is not None:
            out["adaptation"] = {"schedule": self.adaptation.as_value()}
        return out


IDEAL = Realism()
