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

from . import friction, laws
from ._version import __version__
from .actuator import Actuator
from .control import LinearizingControl, gains_from_poles
from .controller import Controller
from .design import DesignWarning, check_design
from .errors import DerivationError, DivergenceError, FormulaError, InputError, NotApplicable
from .model import Model
from .plant import Plant
from .reference import Reference
from .reference_model import ReferenceModel
from .result import Result
from .sampled import Sampled
from .sensors import Sensors
from .settings import SimulationSettings
from .simulate import simulate
from .stiffness import StiffnessWarning
from .sweep import sweep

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
