"""The linearizing control, its companion matrix A and the Lyapunov matrix P.

    u = x1d^(n) - k^T e + theta_hat^T phi(x)                     (3)/(9)
    e' = A e + B theta_tilde^T phi(x)                              (4)-(5)
    A^T P + P A = -Q                                               (13)

The paper's (3) prints ``+ k^T e``, which contradicts (5); ``- k^T e`` is
used (see ``docs/math.md``, "Plant, error, control").
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
import scipy.linalg

from .. import _validate as check
from ..errors import InputError


def companion(k: np.ndarray) -> np.ndarray:
    """A of (5): ones on the super-diagonal, last row [-k1, ..., -kn]."""
    n = k.size
    A = np.zeros((n, n))
    A[np.arange(n - 1), np.arange(1, n)] = 1.0
    A[-1, :] = -k
    return A


def gains_from_poles(poles: Sequence[complex]) -> np.ndarray:
    """k such that the companion A has the given eigenvalues.

    The characteristic polynomial of A is s^n + k_n s^(n-1) + ... + k_1.

    Parameters
    ----------
    poles : sequence of complex
        The eigenvalues, each with a negative real part; complex ones in conjugate pairs.

    Returns
    -------
    numpy.ndarray
        k = [k1, ..., kn].

    Examples
    --------
    >>> gains_from_poles([-2, -3]).tolist()
    [6.0, 5.0]
    """
    if isinstance(poles, (list, tuple)):
        for i, v in enumerate(poles):
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, complex, np.number)):
                raise InputError(f"poles[{i}] must be a number, got {check.show(v)}", field="poles")
    try:
        p = np.array(poles, dtype=complex)
    except (TypeError, ValueError):
        raise InputError(f"poles must be a list of numbers, got {check.show(poles)}", field="poles") from None
    if p.ndim != 1 or p.size == 0:
        raise InputError(f"poles must be a non-empty list of numbers, got {check.show(poles)}", field="poles")
    if not np.all(np.isfinite(p)):
        raise InputError(f"poles must be finite, got {check.show(poles)}", field="poles")
    if np.any(p.real >= 0):
        raise InputError(
            f"poles must all have a negative real part for a stable loop, got {np.array2string(p, precision=6)}",
            field="poles",
        )
    coeffs = np.poly(p)
    if np.max(np.abs(coeffs.imag)) > 1e-9 * max(1.0, np.max(np.abs(coeffs.real))):
        raise InputError(
            f"complex poles must come in conjugate pairs, got {np.array2string(p, precision=6)}", field="poles"
        )
    return coeffs.real[1:][::-1].copy()


def _lyapunov(A: np.ndarray, Q: np.ndarray, field: str, k: np.ndarray) -> np.ndarray:
    """P of A^T P + P A = -Q, refused unless it is finite, positive definite and solves the equation.

    Nearly marginal gains make the equation ill-conditioned: scipy then returns (with a
    warning) a P that is not positive definite, and every V built on it is wrong.
    """
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            P = scipy.linalg.solve_continuous_lyapunov(A.T, -Q)
        except (ValueError, np.linalg.LinAlgError, scipy.linalg.LinAlgError):
            P = np.full_like(A, np.nan)
        P = 0.5 * (P + P.T)
        ok = bool(np.all(np.isfinite(P)))
        residual = float(np.linalg.norm(A.T @ P + P @ A + Q) / np.linalg.norm(Q)) if ok else np.inf
        eig = np.linalg.eigvalsh(P) if ok else np.array([np.nan])
    if not (ok and residual < 1e-8 and eig.min() > 1e-12 * max(1.0, eig.max())):
        why = (
            "it is not finite"
            if not ok
            else f"its relative residual is {residual:.2g}"
            if residual >= 1e-8
            else f"its eigenvalues are {check.show(eig.tolist(), 120)}"
        )
        raise InputError(
            f"the gains k = {check.show(k.tolist())} make A^T P + P A = -Q too ill-conditioned to solve: "
            f"P is not an accurate positive definite solution ({why}); the poles of A are too close to the "
            "imaginary axis or too far apart: choose gains with well-separated stable poles",
            field=field,
        )
    return P


class LinearizingControl:
    """u = x1d^(n) - k^T e + theta_hat^T phi(x), with gains k or desired poles.

    Parameters
    ----------
    gains : sequence of float, optional
        k = [k1, ..., kn]; the last row of A is [-k1, ..., -kn]. A (1, n) array (the K of
        python-control's ``place`` or ``lqr`` for the chain of integrators) is taken as k.
    poles : sequence of complex, optional
        The desired eigenvalues of A instead of the gains.
    Q : array_like, optional
        The symmetric positive definite right-hand side of A^T P + P A = -Q
        (identity by default).

    Examples
    --------
    >>> c = LinearizingControl(gains=[10, 5])
    >>> c.P(2).round(12).tolist()
    [[1.35, 0.05], [0.05, 0.11]]
    """

    def __init__(self, gains: Sequence[float] | None = None, poles: Sequence[complex] | None = None, Q=None):
        if (gains is None) == (poles is None):
            raise InputError(
                "give either gains=[k1, ..., kn] or poles=[p1, ..., pn], not "
                + ("both" if gains is not None else "neither"),
                field="gains",
            )
        self._given = "gains" if gains is not None else "poles"
        if gains is not None:
            if isinstance(gains, np.ndarray) and gains.ndim == 2 and 1 in gains.shape:
                gains = gains.ravel()  # K of python-control's place/lqr: shape (1, n)
            self.k = check.vector("gains", gains)
        else:
            self.k = gains_from_poles(poles)
        self.gains = gains
        self.poles = poles
        self.n = self.k.size
        A = companion(self.k)
        eig = np.linalg.eigvals(A)
        if not np.all(eig.real < 0):
            raise InputError(
                f"gains {check.show(self.k.tolist())} do not make A Hurwitz: the eigenvalues of A are "
                f"{np.array2string(eig, precision=6)}; every real part must be < 0 "
                "(for n = 2, k1 > 0 and k2 > 0)",
                field=self._given,
            )
        self.A = A
        self.B = np.zeros((self.n, 1))
        self.B[-1, 0] = 1.0
        self.Q = np.eye(self.n) if Q is None else check.spd("Q", check.square("Q", Q, self.n))
        self.Q_given = Q is not None
        self._P = _lyapunov(A, self.Q, self._given, self.k)

    def P(self, n: int | None = None) -> np.ndarray:
        """The solution of A^T P + P A = -Q."""
        if n is not None and n != self.n:
            raise InputError(f"the control has {self.n} gains but the plant has order {n}", field=self._given)
        return self._P.copy()

    @property
    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues of A (the poles of the error dynamics)."""
        return np.linalg.eigvals(self.A)

    def check_order(self, n: int) -> None:
        """Raise an InputError (on ``gains`` or ``poles``) unless the control is of order n."""
        if n != self.n:
            raise InputError(
                f"the control has {self.n} gains (k = {check.show(self.k.tolist())}) but the plant has "
                f"order {n}; give {n} gains or {n} poles",
                field=self._given,
            )

    def structure(self) -> tuple:
        """What changes the compiled code: only the order."""
        return ("linearizing", self.n)

    def parameters(self) -> dict[str, np.ndarray]:
        """k and P, the numbers of u and of s = B^T P e."""
        return {"k": self.k, "P": self.P()}

    def __repr__(self) -> str:
        return f"LinearizingControl(gains={self.k.tolist()!r})"
