"""Update laws, one per file, each a transcription of a row of ``docs/math.md``'s table.

Every module of this package is imported here, and every law class in it that
sets ``name`` registers itself (:class:`~adaptcomp.laws.base.Law`), so a new law
is one new file.  ``REGISTRY`` maps a law's name (as written in scenario files)
to its class; each class is also an attribute of this package
(``adaptcomp.laws.SpeedGradient``).
"""

import importlib
import pkgutil

from .._validate import show
from ..errors import InputError
from .base import REGISTRY, Law, LawContext, LawEquations, applicable

for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    if not _info.name.startswith("_") and _info.name != "base":
        importlib.import_module(f"{__name__}.{_info.name}")

globals().update({cls.__name__: cls for cls in REGISTRY.values()})


def make(name: str, **settings) -> Law:
    """Build a law from its registered name and settings.

    Parameters
    ----------
    name : str
        The law's name, as scenario files write it (a key of ``REGISTRY``).
    **settings
        The settings of its ``__init__``.

    Returns
    -------
    Law
        The law.
    """
    if name not in REGISTRY:
        raise InputError(f"unknown law {show(name)}; the laws are: {', '.join(REGISTRY)}", field="law")
    return REGISTRY[name](**settings)


__all__ = ["Law", "LawContext", "LawEquations", "REGISTRY", "applicable", "make"] + [
    cls.__name__ for cls in REGISTRY.values()
]
