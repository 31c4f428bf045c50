"""adaptcomp: adaptive compensation of linearly parameterized systems.

The laws of Yoo & Yang (2005), "An Integration Type Adaptive Compensator for a
Class of Linearly Parameterized Systems", and the ones it compares with, for
any order n and any basis phi(x), simulated by one compiled engine.

>>> import adaptcomp as ac
>>> plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
>>> res = ac.simulate(plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.SpeedGradient(gamma=120),
...                   ac.Reference("cos(t)"), x0=[0.5, 0], t_end=10, dt=1e-3)
>>> bool(abs(res.e[-1, 0]) < 1e-3)
True
"""

import importlib
import sys
import types

from ._version import __version__
from .errors import DerivationError, DivergenceError, FormulaError, InputError, NotApplicable

# Everything else is imported when first used (PEP 562), so that `import adaptcomp` is light: numpy,
# sympy, scipy and numba are loaded by the first Plant, simulate or command that needs them.
_LAZY = {
    "Actuator": "actuator",
    "LinearizingControl": "control",
    "gains_from_poles": "control",
    "Controller": "controller",
    "DesignWarning": "design",
    "check_design": "design",
    "Model": "model",
    "Plant": "plant",
    "Reference": "reference",
    "ReferenceModel": "reference_model",
    "Result": "result",
    "Sampled": "sampled",
    "Sensors": "sensors",
    "SimulationSettings": "settings",
    "StiffnessWarning": "stiffness",
}
_SUBMODULES = {"friction", "laws", "scenario", "plots", "interop", "export", "design", "metrics", "engine"}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module 'adaptcomp' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | _SUBMODULES | {"simulate", "sweep"})


def _function_over_module(module: str):
    """A property of the package: the function ``module.module`` (e.g. ``adaptcomp.simulate``), which a
    submodule of the same name would otherwise replace when it is imported (the import system binds it)."""

    found = []

    def get(self):  # imported at the first use, then kept (an import_module per call costs 9 us of simulate's)
        if not found:
            found.append(getattr(importlib.import_module(f".{module}", __name__), module))
        return found[0]

    def ignore(self, value):  # the import system binds the submodule here; the function stays
        pass

    return property(get, ignore)


class _Package(types.ModuleType):
    """adaptcomp's module type: ``adaptcomp.simulate`` and ``adaptcomp.sweep`` are the functions, as they
    always were, although modules of those names exist."""

    simulate = _function_over_module("simulate")
    sweep = _function_over_module("sweep")


sys.modules[__name__].__class__ = _Package


__all__ = [
    "Plant",
    "Model",
    "friction",
    "Sampled",
    "Sensors",
    "Actuator",
    "StiffnessWarning",
    "Reference",
    "ReferenceModel",
    "LinearizingControl",
    "gains_from_poles",
    "laws",
    "simulate",
    "Controller",
    "check_design",
    "DesignWarning",
    "sweep",
    "Result",
    "SimulationSettings",
    "InputError",
    "FormulaError",
    "DerivationError",
    "NotApplicable",
    "DivergenceError",
    "__version__",
]
