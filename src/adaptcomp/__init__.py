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
import importlib.abc
import importlib.util
import sys
import types

from ._version import __version__
from .errors import DerivationError, DesignError, DivergenceError, FormulaError, InputError, NotApplicable

# The modules by what they are (the package's layout): the kernel, the loop's parts, the studies, the
# controller outside the simulation, and what is read and written; the laws and the sweeps have their own.
LAYOUT = {
    "kernel": ("loop", "program", "codegen", "printing", "sampled_code", "kernel_template", "ctranslate", "cbackend",
               "clanes", "lanes",
               "engine", "_memo", "_numba_cache", "integrators", "metrics", "accumulators", "batch", "gate"),
    "parts": ("part", "plant", "friction", "sensors", "actuator", "sampled", "model", "reference", "reference_model",
              "realism", "control", "stiffness", "noise_gain", "adaptation"),
    "studies": ("reproduce", "claims", "realism_conditions", "realism_study", "robust_conditions", "robust_study",
                "relative", "compare", "design", "tables", "plots", "verdicts"),
    "deploy": ("controller", "bumpless", "state_image", "export", "cprint", "cfiles", "cstate", "ctune", "crefmodel",
               "interop", "timeresponse", "fixed", "cfixed", "pil", "fmu"),
    "files": ("scenario", "scenario_text", "result", "result_files"),
}  # fmt: skip
_MOVED = {name: f"{group}.{name}" for group, names in LAYOUT.items() for name in names}

# Everything else is imported when first used (PEP 562), so that `import adaptcomp` is light: numpy,
# sympy, scipy and numba are loaded by the first Plant, simulate or command that needs them.
_LAZY = {
    "Actuator": "parts.actuator",
    "Adaptation": "parts.adaptation",
    "LinearizingControl": "parts.control",
    "gains_from_poles": "parts.control",
    "Controller": "deploy.controller",
    "DesignWarning": "studies.design",
    "check_design": "studies.design",
    "Model": "parts.model",
    "Plant": "parts.plant",
    "ProofWarning": "laws.proof",
    "Reference": "parts.reference",
    "ReferenceModel": "parts.reference_model",
    "Result": "files.result",
    "Sampled": "parts.sampled",
    "Sensors": "parts.sensors",
    "SimulationSettings": "settings",
    "StiffnessWarning": "parts.stiffness",
    "SaturationWarning": "parts.noise_gain",
}
_SUBMODULES = {"friction", "laws", "scenario", "plots", "interop", "export", "design", "metrics", "engine"}


class _Moved(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """``import adaptcomp.export`` (any module of :data:`LAYOUT` by its name alone, as the flat layout had it)
    gives the module where it lives (``adaptcomp.deploy.export``): the same object, so user code, notebooks and
    pickles need no change."""

    def find_spec(self, fullname, path=None, target=None):
        head, _, name = fullname.partition(".")
        if head == __name__ and name in _MOVED:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        module = importlib.import_module(f"{__name__}.{_MOVED[spec.name.partition('.')[2]]}")
        self.specs[module.__name__] = module.__spec__
        return module

    def exec_module(self, module):
        # the import system has set the alias' spec on the module: its own again, so that its relative imports
        # resolve (and warn) as they always do
        module.__spec__ = self.specs[module.__name__]

    specs: dict = {}


sys.meta_path.append(_Moved())


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{_MOVED.get(name, name)}", __name__)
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
    "Adaptation",
    "StiffnessWarning",
    "SaturationWarning",
    "Reference",
    "ReferenceModel",
    "LinearizingControl",
    "gains_from_poles",
    "laws",
    "simulate",
    "Controller",
    "check_design",
    "DesignWarning",
    "ProofWarning",
    "sweep",
    "Result",
    "SimulationSettings",
    "InputError",
    "FormulaError",
    "DerivationError",
    "DesignError",
    "NotApplicable",
    "DivergenceError",
    "__version__",
]
