"""Small checks shared by every part: numbers, vectors and matrices given by users.

Each function takes the name of the field it checks, so that an error says
which field was wrong, what it held and what is allowed.
"""

from __future__ import annotations

import functools
import math
import numbers
from typing import Any

import numpy as np

from .errors import InputError


def _named(check):
    """The checks take the field's name first; their errors carry it as ``field``."""

    @functools.wraps(check)
    def wrapper(name: str, *args, **kwargs):
        try:
            return check(name, *args, **kwargs)
        except InputError as exc:
            if exc.field is None:
                exc.field = name
            raise

    return wrapper


def _show(value: Any, limit: int = 80) -> str:
    """A value as a message shows it: plain numbers (no numpy reprs), cut to ``limit`` characters."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


show = _show

# The largest integer a setting may hold: the kernels count in 64-bit integers.
MAX_INTEGER = 2**62


def _is_number(v: Any, *, complex_ok: bool = False) -> bool:
    if isinstance(v, (bool, np.bool_)):
        return False
    kinds = (numbers.Number, np.number) if complex_ok else (numbers.Real, np.floating, np.integer)
    return isinstance(v, kinds)


def _leaves(name: str, value: Any, *, complex_ok: bool = False, what: str = "a number") -> None:
    """Every entry of a (nested) list is a number: no text, no boolean, no complex is converted."""
    if isinstance(value, np.ndarray):
        kind = value.dtype.kind
        if kind in "iuf" or (complex_ok and kind == "c"):
            return
        if kind != "O":
            raise InputError(
                f"{name} must hold {what.removeprefix('a ')}s, got an array of {value.dtype} values", field=name
            )
        value = value.tolist()
    stack = [(name, value)]
    while stack:
        key, v = stack.pop()
        if isinstance(v, (list, tuple)):
            stack.extend((f"{key}[{i}]", e) for i, e in reversed(list(enumerate(v))))
        elif not _is_number(v, complex_ok=complex_ok):
            kind = "a complex number" if isinstance(v, numbers.Complex) and not isinstance(v, bool) else _show(v)
            raise InputError(f"{key} must be {what}, got {kind}", field=key)


def numbers_array(
    name: str, value: Any, *, complex_ok: bool = False, kind: str = "a number or a list of numbers"
) -> np.ndarray:
    """An array of the numbers of ``value`` (a number, a list, nested lists, an array), checked entry by entry."""
    if isinstance(value, (str, bytes)) or value is None or isinstance(value, (bool, np.bool_, dict)):
        raise InputError(f"{name} must be {kind}, got {_show(value)}", field=name)
    _leaves(name, value, complex_ok=complex_ok)
    try:
        arr = np.array(value, dtype=complex if complex_ok else float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(
            f"{name} must be a number or a regular list of numbers, got {_show(value)}", field=name
        ) from None
    return arr


@_named
def real(
    name: str,
    value: Any,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
) -> float:
    """A finite real number, optionally bounded."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise InputError(f"{name} must be a real number, got {_show(value)}")
    v = float(value)
    if not math.isfinite(v):  # a float: math's test is 20 times numpy's on a scalar
        raise InputError(f"{name} must be finite, got {_show(value)}")
    if positive and not v > 0:
        raise InputError(f"{name} must be > 0, got {v!r}")
    if nonnegative and not v >= 0:
        raise InputError(f"{name} must be >= 0, got {v!r}")
    if minimum is not None and v < minimum:
        raise InputError(f"{name} must be >= {minimum!r}, got {v!r}")
    if maximum is not None and v > maximum:
        raise InputError(f"{name} must be <= {maximum!r}, got {v!r}")
    return v


@_named
def integer(name: str, value: Any, *, minimum: int | None = None, maximum: int = MAX_INTEGER) -> int:
    """An integer (a float with an integral value is not accepted) between ``minimum`` and ``maximum``."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise InputError(f"{name} must be an integer, got {_show(value)}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {_show(v)}")
    if v > maximum:
        raise InputError(f"{name} must be an integer <= {maximum}, got {_show(v)}")
    return v


@_named
def vector(name: str, value: Any, length: int | None = None, *, what: str = "") -> np.ndarray:
    """A 1-d array of finite reals; ``length`` is checked when given."""
    if (type(value) is list or type(value) is tuple) and value and (length is None or len(value) == length):
        # the common case (x0=[0.5, 0.0]), valid: what the general path returns, without its walk of the leaves
        # (a NaN fails the comparisons, a bool or a huge integer its test: they take the general path)
        if all((type(v) is float or type(v) is int) and -1e300 < v < 1e300 for v in value):
            return np.array(value, dtype=float)
    if isinstance(value, (str, bytes)):
        raise InputError(f"{name} must be a list of numbers, got the text {_show(value)}")
    if isinstance(value, (bool, np.bool_, dict)) or value is None:
        raise InputError(f"{name} must be a list of numbers, got {_show(value)}")
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            if not _is_number(v):
                kind = "a complex number" if isinstance(v, numbers.Complex) and not isinstance(v, bool) else _show(v)
                raise InputError(f"{name}[{i}] must be a number, got {kind}", field=f"{name}[{i}]")
    arr = numbers_array(name, value)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise InputError(f"{name} must be a flat list of numbers, got an array of shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must hold finite numbers, got {_show(value)}")
    if length is not None and arr.size != length:
        extra = f" ({what})" if what else ""
        raise InputError(f"{name} has {arr.size} values but {length} are needed{extra}")
    return arr


@_named
def square(name: str, value: Any, size: int) -> np.ndarray:
    """A size x size matrix of finite reals."""
    arr = numbers_array(name, value)
    if arr.shape != (size, size):
        raise InputError(f"{name} must be a {size}x{size} matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must hold finite numbers, got {_show(value)}")
    return arr


@_named
def spd(name: str, value: np.ndarray, *, semi: bool = False) -> np.ndarray:
    """Check that a square matrix is symmetric positive (semi-)definite."""
    arr = np.asarray(value, dtype=float)
    scale = max(1.0, float(np.max(np.abs(arr)))) if arr.size else 1.0
    d = np.diag(arr)
    if arr.ndim == 2 and not np.any(arr - np.diag(d)):  # diagonal (the common case): its eigenvalues are d
        bad = np.any(d < -1e-14 * scale) if semi else np.any(~(d > 0))
        if bad:
            kind = "positive semi-definite" if semi else "positive definite"
            raise InputError(f"{name} must be {kind}; its eigenvalues are {np.array2string(d, precision=6)}")
        return arr.copy()
    if not np.allclose(arr, arr.T, rtol=0, atol=1e-12 * scale):
        raise InputError(f"{name} must be symmetric, got {_show(arr, 200)}")
    eig = np.linalg.eigvalsh(0.5 * (arr + arr.T))
    ok = np.all(eig >= -1e-14 * scale) if semi else np.all(eig > 0)
    if not ok:
        kind = "positive semi-definite" if semi else "positive definite"
        raise InputError(f"{name} must be {kind}; its eigenvalues are {np.array2string(eig, precision=6)}")
    return 0.5 * (arr + arr.T)


@_named
def gain_matrix(name: str, value: Any, size: int, *, semi: bool = False) -> np.ndarray:
    """A gain given as a scalar, a vector (the diagonal) or a full SPD matrix."""
    if type(value) in (int, float) and (value > 0 or semi and value == 0) and math.isfinite(value):
        return float(value) * np.eye(size)  # the common case, valid: what the general path returns, faster
    arr = numbers_array(name, value, kind="a number, a list or a matrix")
    if arr.ndim == 0:
        mat = float(arr) * np.eye(size)
    elif arr.ndim == 1:
        if arr.size != size:
            raise InputError(f"{name} has {arr.size} diagonal values but the basis has {size} functions")
        mat = np.diag(arr)
    else:
        mat = square(name, arr, size)
    if not np.all(np.isfinite(mat)):
        raise InputError(f"{name} must hold finite numbers, got {_show(value)}")
    return spd(name, mat, semi=semi)


def invertible(name: str, mat: np.ndarray) -> np.ndarray:
    """The inverse of a gain matrix, refused when it overflows or is lost to rounding."""
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(mat)
        inv = np.linalg.inv(mat) if np.isfinite(cond) and cond < 1e12 else None
    if inv is None or not np.all(np.isfinite(inv)):
        raise InputError(
            f"{name} is too close to singular to be inverted (condition number {float(cond):.3g}; its inverse "
            f"{'overflows' if inv is None or not np.all(np.isfinite(inv)) else 'is lost to rounding'}); "
            "give gains between about 1e-12 and 1e12 of each other and of 1",
            field=name,
        )
    return inv


@_named
def gain_shape(name: str, value: Any, *, semi: bool = False) -> np.ndarray:
    """Early check of a gain before its size is known: numbers, positivity, squareness."""
    arr = numbers_array(name, value, kind="a number, a list or a matrix")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must hold finite numbers, got {_show(value)}")
    lo = "> 0" if not semi else ">= 0"
    if arr.ndim == 0:
        if arr <= 0 if not semi else arr < 0:
            raise InputError(f"{name} must be {lo}, got {float(arr)!r}")
    elif arr.ndim == 1:
        if np.any(arr <= 0) if not semi else np.any(arr < 0):
            raise InputError(f"{name} must have every diagonal value {lo}, got {_show(arr)}")
    elif arr.ndim == 2:
        if arr.shape[0] != arr.shape[1]:
            raise InputError(f"{name} must be a square matrix, got shape {arr.shape}")
        spd(name, arr, semi=semi)
    else:
        raise InputError(f"{name} must be a number, a list or a matrix, got an array of shape {arr.shape}")
    if not semi:
        invertible(name, np.diag(np.atleast_1d(arr)) if arr.ndim < 2 else arr)
    return arr


def is_diagonal_gain(value: Any) -> bool:
    """A gain given as a scalar or a vector is diagonal by construction."""
    return np.ndim(np.asarray(value, dtype=float)) < 2
