"""Small checks shared by every part: numbers, vectors and matrices given by users.

Each function takes the name of the field it checks, so that an error says
which field was wrong, what it held and what is allowed.
"""

from __future__ import annotations

import functools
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


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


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
    if not np.isfinite(v):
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
def integer(name: str, value: Any, *, minimum: int | None = None) -> int:
    """An integer (a float with an integral value is not accepted)."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise InputError(f"{name} must be an integer, got {_show(value)}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {v}")
    return v


@_named
def vector(name: str, value: Any, length: int | None = None, *, what: str = "") -> np.ndarray:
    """A 1-d array of finite reals; ``length`` is checked when given."""
    if isinstance(value, (str, bytes)):
        raise InputError(f"{name} must be a list of numbers, got the text {_show(value)}")
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            if isinstance(v, (bool, np.bool_, str, bytes)) or not isinstance(
                v, (numbers.Real, np.floating, np.integer)
            ):
                raise InputError(f"{name}[{i}] must be a number, got {_show(v)}", field=f"{name}[{i}]")
    elif isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} must be a list of numbers, got {_show(value)}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a list of numbers, got {_show(value)}") from None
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
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a {size}x{size} matrix of numbers, got {_show(value)}") from None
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
    if not np.allclose(arr, arr.T, rtol=0, atol=1e-12 * scale):
        raise InputError(f"{name} must be symmetric, got {np.array2string(arr, precision=6)}")
    eig = np.linalg.eigvalsh(0.5 * (arr + arr.T))
    ok = np.all(eig >= -1e-14 * scale) if semi else np.all(eig > 0)
    if not ok:
        kind = "positive semi-definite" if semi else "positive definite"
        raise InputError(f"{name} must be {kind}; its eigenvalues are {np.array2string(eig, precision=6)}")
    return 0.5 * (arr + arr.T)


@_named
def gain_matrix(name: str, value: Any, size: int, *, semi: bool = False) -> np.ndarray:
    """A gain given as a scalar, a vector (the diagonal) or a full SPD matrix."""
    if isinstance(value, str) or value is None:
        raise InputError(f"{name} must be a number, a list or a matrix, got {_show(value)}")
    arr = np.array(value, dtype=float) if not isinstance(value, np.ndarray) else value.astype(float)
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


@_named
def gain_shape(name: str, value: Any, *, semi: bool = False) -> np.ndarray:
    """Early check of a gain before its size is known: numbers, positivity, squareness."""
    if isinstance(value, (str, bytes)) or value is None or isinstance(value, bool):
        raise InputError(f"{name} must be a number, a list or a matrix, got {_show(value)}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, a list or a matrix, got {_show(value)}") from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must hold finite numbers, got {_show(value)}")
    lo = "> 0" if not semi else ">= 0"
    if arr.ndim == 0:
        if arr <= 0 if not semi else arr < 0:
            raise InputError(f"{name} must be {lo}, got {float(arr)!r}")
    elif arr.ndim == 1:
        if np.any(arr <= 0) if not semi else np.any(arr < 0):
            raise InputError(f"{name} must have every diagonal value {lo}, got {arr.tolist()}")
    elif arr.ndim == 2:
        if arr.shape[0] != arr.shape[1]:
            raise InputError(f"{name} must be a square matrix, got shape {arr.shape}")
        spd(name, arr, semi=semi)
    else:
        raise InputError(f"{name} must be a number, a list or a matrix, got an array of shape {arr.shape}")
    return arr


def is_diagonal_gain(value: Any) -> bool:
    """A gain given as a scalar or a vector is diagonal by construction."""
    return np.ndim(np.asarray(value, dtype=float)) < 2
