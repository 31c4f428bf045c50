"""Exceptions raised by adaptcomp.

Every error a user can cause by a bad input is an :class:`InputError` (a
``ValueError``) whose message names the field, the value and what is allowed.
A simulation that diverges raises :class:`DivergenceError`, which carries the
part of the result computed before the divergence.
"""

from __future__ import annotations


class InputError(ValueError):
    """A setting, formula or file given by the user is not acceptable.

    ``field`` names the setting the error is about (``"gamma"``, ``"basis[1]"``), when one
    is; a scenario file turns it into the dotted key of its message.
    """

    def __init__(self, message: str, *, field: str | None = None):
        super().__init__(message)
        self.field = field


class FormulaError(InputError):
    """A formula could not be parsed: the message shows where and why."""

    def __init__(self, message: str, *, formula: str = "", position: int | None = None,
                 field: str | None = None):
        super().__init__(message, field=field)
        self.formula = formula
        self.position = position


class DerivationError(InputError):
    """A symbolic derivation (an integral, a derivative) has no usable closed form."""


class DivergenceError(RuntimeError):
    """The closed loop diverged; ``result`` holds what was computed until then."""

    def __init__(self, message: str, *, time: float, signal: str, result=None):
        super().__init__(message)
        self.time = time
        self.signal = signal
        self.result = result
