"""Update laws, one per file, each a transcription of design/math.md's table.

``REGISTRY`` maps a law's name (as written in scenario files) to its class.
"""

from .base import Law, LawContext, LawEquations
from .gradient import Gradient
from .huang import Huang
from .none import NoCompensation
from .sg import SpeedGradient
from .friedland_park import FriedlandPark
from .yazdizadeh_khorasani import YazdizadehKhorasani
from .liao_chien import LiaoChien

REGISTRY: dict[str, type[Law]] = {cls.name: cls for cls in (NoCompensation, Gradient, SpeedGradient, Huang, FriedlandPark,
                                                             YazdizadehKhorasani, LiaoChien)}


def make(name: str, **settings) -> Law:
    """Build a law from its registered name and settings."""
    from ..errors import InputError
    if name not in REGISTRY:
        raise InputError(f"unknown law {name!r}; the laws are: {', '.join(REGISTRY)}")
    return REGISTRY[name](**settings)


__all__ = ["Law", "LawContext", "LawEquations", "NoCompensation", "Gradient", "SpeedGradient", "Huang",
           "FriedlandPark", "YazdizadehKhorasani", "LiaoChien",
           "REGISTRY", "make"]
