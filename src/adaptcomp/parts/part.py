"""The protocol of a part of the loop: its structure is derived from its settings, never written.

A part's numbers travel in the parameter vector, so changing them reuses the compiled
kernel; everything else of a part can change the program the kernel runs.  So
:meth:`Part.structure` is the part's class and every attribute with its numbers replaced by a
marker, as :meth:`adaptcomp.laws.base.Law.structure` is for a law: a setting that changes the
program cannot be left out of it.  ``None`` is kept (a limit absent is another program than a
limit given), and so are booleans, texts, dictionary keys and the shapes of arrays (and the items of an
array of flags or texts).
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
import sympy as sp

__all__ = ["Part", "structural", "NUMBER"]

NUMBER = "#"


def structural(value: Any) -> Any:
    """``value`` with every number replaced by :data:`NUMBER` (an array by its shape): what can change the code."""
    if value is None or isinstance(value, (bool, np.bool_, str)):
        return value if not isinstance(value, np.bool_) else bool(value)
    if isinstance(value, (numbers.Number, np.generic)):
        return NUMBER
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fiuc":
            return (NUMBER, value.shape)
        return ("array", value.dtype.str, value.shape, structural(value.tolist()))  # flags and texts are kept
    if isinstance(value, dict):
        return tuple(sorted((str(k), structural(v)) for k, v in value.items()))
    if isinstance(value, (list, tuple)):
        return tuple(structural(v) for v in value)
    if isinstance(value, Part):
        return value.structure()
    if isinstance(value, sp.Basic):
        return sp.srepr(value)
    return (type(value).__qualname__, repr(value))


class Part:
    """A part of the loop (sensors, actuator, sampled-data controller, friction model).

    Its settings are attributes; :meth:`structure` derives what changes the compiled code from
    them.  A part that states equations at a sample has ``sample_equations(ctx)``
    (:mod:`adaptcomp.program`); one whose numbers a sweep can vary has ``sweep_paths(n)`` and
    the class attribute ``PATHS``.
    """

    def structure(self, *_) -> tuple:
        """What changes the compiled code: the class and every setting, numbers replaced by a marker."""
        return (type(self).__module__, type(self).__qualname__, structural(vars(self)))

    def missing(self, path: str, n: int) -> str | None:
        """Why a sweep path of the part's ``PATHS`` is not a number of this part (None: no particular reason)."""
        return None
