"""A run as python-control's ``TimeResponseData`` (:meth:`adaptcomp.Result.to_timeresponse`).

Kept apart from :mod:`adaptcomp.deploy.interop`, whose systems build controllers, so that a result
converts itself without importing them.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["to_timeresponse"]


def _control():
    try:
        import control
    except ImportError:  # pragma: no cover - the test extras install it
        raise InputError("python-control is not installed: pip install 'adaptcomp[control]'", field="control") from None
    return control


def to_timeresponse(res):
    """A run as ``control.TimeResponseData``.

    Parameters
    ----------
    res : Result
        The run.

    Returns
    -------
    control.TimeResponseData
        Time ``res.time``; outputs x1..xn, e1..en, theta_hat1..r (and V); input u; states the
        plant's x and the law's z.
    """
    ct = _control()
    outputs = [res.x, res.e, res.theta_hat] + ([res.V[:, None]] if res.V is not None else [])
    labels = ([f"x{i + 1}" for i in range(res.n)] + [f"e{i + 1}" for i in range(res.n)]
              + [f"theta_hat{i + 1}" for i in range(res.r)] + (["V"] if res.V is not None else []))  # fmt: skip
    states = np.hstack([res.x, res.z]).T
    return ct.TimeResponseData(
        res.time, np.hstack(outputs).T, states=states, inputs=res.u[None, :], output_labels=labels,
        state_labels=[f"x{i + 1}" for i in range(res.n)] + [f"z_{nm}" for nm in res.z_names], input_labels=["u"],
        title=f"{res.label} ({res.law})", sysname=res.label, success=res.status == "ok", message=res.message or None,
    )  # fmt: skip
