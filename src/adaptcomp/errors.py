"""Exceptions raised by adaptcomp.

Every error a user can cause by a bad input is an :class:`InputError` (a
``ValueError``) whose message names the field, the value and what is allowed.
A simulation that diverges raises :class:`DivergenceError`, which carries the
part of the result computed before the divergence.
"""

from __future__ import annotations


class InputError(ValueError):
    """A setting, formula or file given by the user is not acceptable.

    Parameters
    ----------
    message : str
        What is wrong: the field, the value and what is allowed.
    field : str, optional
        The setting the error is about (``"gamma"``, ``"basis[1]"``, ``"constants.a"``), when
        one is; a scenario file prefixes its section and turns it into the dotted key of its
        message (``plant.constants.a``).
    """

    def __init__(self, message: str, *, field: str | None = None):
        super().__init__(message)
        self.field = field


class FileError(InputError):
    """A file (a scenario, a sweep specification) is malformed or holds a bad value.

    The message is ``FILE: KEY: what is wrong``.

    Parameters
    ----------
    file : str
        The file's name.
    key : str
        The dotted path of the key (``laws[2].gamma``), or "" for the whole file.
    message : str
        What is wrong.
    """

    def __init__(self, file: str, key: str, message: str):
        shown = key if len(key) <= 100 else key[:97] + "..."
        where = f"{file}: {shown}: " if key else f"{file}: "
        super().__init__(where + message, field=key or None)
        self.file, self.key = file, key


class SetupError(InputError):
    """The environment is set so that nothing can run (``ADAPTCOMP_BACKEND=c`` and no C compiler).

    Not a value of a study: a scenario does not key it to one of its settings. The message
    names the environment variable (``field``), what was looked for and what to change.
    """


class FormulaError(InputError):
    """A formula could not be parsed: the message shows where and why.

    Parameters
    ----------
    message : str
        The formula, the position (with a caret) and what is allowed.
    formula : str
        The text of the formula.
    position : int, optional
        The 0-based position of the error in the formula.
    field : str, optional
        The setting that holds the formula (``"basis[0]"``).
    """

    def __init__(self, message: str, *, formula: str = "", position: int | None = None, field: str | None = None):
        super().__init__(message, field=field)
        self.formula = formula
        self.position = position


class NotApplicable(InputError):
    """A law does not apply to a plant (its order or basis); the message says which laws do.

    Parameters
    ----------
    message : str
        Why the law does not apply (the assembler adds the laws that do).
    field : str, optional
        The setting the error is about, if any.
    """


class DerivationError(InputError):
    """A symbolic derivation (an integral, a derivative) has no usable closed form.

    Parameters
    ----------
    message : str
        Which derivation failed, and what to change.
    field : str, optional
        The setting the error is about, if any.
    """


class DesignError(InputError):
    """A speed-gradient design fails one of Fradkov's conditions; ``report`` holds all four verdicts.

    The message names the failing conditions with their witnesses and lists every condition's verdict,
    so that a design failing two conditions is not fixed for one only to be refused for the other.

    Parameters
    ----------
    message : str
        The failing conditions, their witnesses and the verdict of each condition.
    report : DesignReport
        The full report (:func:`adaptcomp.check_design` with ``refuse=False`` returns the same).
    field : str, optional
        The setting of the first failing condition: ``"aim"`` or ``"psi"``.
    """

    def __init__(self, message: str, *, report, field: str | None = None):
        super().__init__(message, field=field)
        self.report = report


class ContractError(RuntimeError):
    """An extension (a law, an integrator, a metric) broke the contract its base class states.

    This is a bug in that extension, not in the user's input: the message names the
    extension and what it got wrong.
    """


class OutputError(RuntimeError):
    """A file could not be written (a full disk, a folder that became unwritable).

    Nothing half-written is left: the file is as it was before.

    Parameters
    ----------
    file : str
        The file that was being written.
    reason : str
        Why it could not be written.
    """

    def __init__(self, file: str, reason: str):
        super().__init__(f"cannot write {file}: {reason}; no partial file was left")
        self.file, self.reason = file, reason


class DivergenceError(RuntimeError):
    """The closed loop diverged; ``result`` holds what was computed until then.

    Parameters
    ----------
    message : str
        When, at which step and in which signal.
    time : float
        The time of the step where the divergence was detected.
    signal : str
        The state or signal that diverged.
    result : Result, optional
        The run up to the last recorded sample.
    """

    def __init__(self, message: str, *, time: float, signal: str, result=None):
        super().__init__(message)
        self.time = time
        self.signal = signal
        self.result = result
