"""The paper's claims about its case study, each checked on the runs as a number against its threshold
(``evaluate``), with the windows and the measures the claims use; :mod:`adaptcomp.studies.reproduce` runs the
case study and writes the report."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..files.result import Result
from ..kernel.metrics import stays_below_after, trapezoid
from .tables import fmt

SPAN = (0.0, 10.0)  # the paper's figures
EXTENDED = 30.0  # a longer horizon for the asymptotic claims
TRANSIENT = (0.0, 1.5)  # "in transient time" / "after 1.5 seconds"
PARAM_SS = 2.0  # "after about 2 seconds"
LATE = (8.0, 10.0)  # the last 2 s of the paper's span
ROLES = {"none": "uncompensated", "huang": "Huang", "sg": "proposed"}
PARAM_NAMES = ["theta_tilde1, Coulomb [N]", "theta_tilde2, spring [N/m]", "theta_tilde3, damping [N s/m]"]
PARAM_LABEL = "parameter error theta_hat - theta (units in the legend)"
REL_TOL = 0.10  # "identified" / "very small": within 10 % of |theta_i|


def _w(res: Result, a: float, b: float) -> np.ndarray:
    return (res.time >= a - 1e-12) & (res.time <= b + 1e-12)


def wmax(res: Result, y: np.ndarray, a: float, b: float) -> float:
    return float(np.max(np.abs(y[_w(res, a, b)])))


def wiae(res: Result, y: np.ndarray, a: float, b: float) -> float:
    w = _w(res, a, b)
    return float(trapezoid(np.abs(y[w]), res.time[w]))


def _tt(res: Result, rows=slice(None), col=slice(None)) -> np.ndarray:
    """theta_tilde at some rows (and a column): Result.theta_tilde computes every sample, which the claims
    asked for 275 times (a tenth of the demo)."""
    return res.theta_hat[rows, col] - res.theta[col]


def conv_time(res: Result, i: int, tol: float, upto: float) -> float:
    w = res.time <= upto + 1e-12
    return stays_below_after(res.time[w], _tt(res, w, i), tol)


@dataclass
class Claim:
    number: int
    text: str
    rule: str
    rows: list[tuple[str, str, str]] = field(default_factory=list)  # (quantity, Huang, proposed) or similar
    header: tuple[str, ...] = ("quantity", "Huang", "proposed")
    verdict: str = ""
    reading: str = ""


def _verdict(passed: int, total: int) -> str:
    if passed == total:
        return "reproduced"
    return "partly" if passed > 0 else "not reproduced"


def _f(v: float) -> str:
    return fmt(v, nan="n/a", inf="never (> span)")


def evaluate(runs: dict[str, Result], theta: np.ndarray) -> list[Claim]:
    """Decide the six claims from runs over [0, 30] s keyed 'uncompensated', 'Huang', 'proposed'."""
    H, S = runs["Huang"], runs["proposed"]
    claims: list[Claim] = []

    # 1 -----------------------------------------------------------------
    c = Claim(
        1,
        "Compensation (Huang and sg) drives the tracking errors to zero; the uncompensated loop does not.",
        "An error goes to zero if its largest value over [28, 30] s is below 1 % of its largest value over "
        "[0, 2] s and below its largest value over [8, 10] s; the uncompensated error does not if its "
        "largest value over [28, 30] s stays above 10 % of that over [0, 2] s. Reproduced if all six "
        "statements (e1 and e2 of each run) hold.",
        header=("quantity", "uncompensated", "Huang", "proposed"),
    )
    ok = 0
    for i in (0, 1):
        vals = {
            k: (wmax(r, r.e[:, i], 0, 2), wmax(r, r.e[:, i], *LATE), wmax(r, r.e[:, i], 28, 30))
            for k, r in runs.items()
        }
        for label, idx in (("over [0, 2] s", 0), ("over [8, 10] s", 1), ("over [28, 30] s", 2)):
            c.rows.append(
                (f"max abs e{i + 1} {label}", *(_f(vals[k][idx]) for k in ("uncompensated", "Huang", "proposed")))
            )
        for k in ("Huang", "proposed"):
            a, b, z = vals[k]
            ok += z < 0.01 * a and z < b
        a, b, z = vals["uncompensated"]
        ok += z > 0.1 * a
    c.verdict = _verdict(ok, 6)
    c.reading = f"{ok} of the 6 statements hold."
    claims.append(c)

    # 2 -----------------------------------------------------------------
    c = Claim(
        2,
        "sg shows a larger transient tracking error than Huang.",
        "Transient = [0, 1.5] s. Reproduced if the integral of |e1| and of |e2| over it are both larger "
        "for sg than for Huang; partly if one is.",
    )
    ok = 0
    for i in (0, 1):
        h, s = wiae(H, H.e[:, i], *TRANSIENT), wiae(S, S.e[:, i], *TRANSIENT)
        c.rows.append((f"integral of abs e{i + 1} over [0, 1.5] s", _f(h), _f(s)))
        ok += s > h
    c.verdict = _verdict(ok, 2)
    c.reading = f"sg is larger on {ok} of the 2 integrals."
    claims.append(c)

    # 3 -----------------------------------------------------------------
    c = Claim(
        3,
        "sg has the smaller steady-state tracking error after about 1.5 s.",
        "Over [1.5, 10] s: the largest |e1| and |e2| and the integrals of |e1| and |e2|. Reproduced if sg "
        "is smaller on all four; partly if on some. The same over [20, 30] s is shown for the longer "
        "horizon but does not decide the verdict.",
    )
    ok = 0
    for i in (0, 1):
        for name, fn in (("max abs", wmax), ("integral of abs", wiae)):
            h, s = fn(H, H.e[:, i], 1.5, 10), fn(S, S.e[:, i], 1.5, 10)
            c.rows.append((f"{name} e{i + 1} over [1.5, 10] s", _f(h), _f(s)))
            ok += s < h
    for i in (0, 1):
        c.rows.append(
            (
                f"max abs e{i + 1} over [20, 30] s (longer horizon)",
                _f(wmax(H, H.e[:, i], 20, 30)),
                _f(wmax(S, S.e[:, i], 20, 30)),
            )
        )
    c.verdict = _verdict(ok, 4)
    c.reading = f"sg is smaller on {ok} of the 4 measures over [1.5, 10] s."
    claims.append(c)

    # 4 -----------------------------------------------------------------
    tols = REL_TOL * np.abs(theta)
    c = Claim(
        4,
        "sg identifies all three parameters faster than Huang.",
        f"For each parameter, the time after which |theta_tilde_i| stays below {REL_TOL:.0%} of |theta_i| "
        f"(tolerances {', '.join(f'{t:.3g}' for t in tols)}), within the paper's 10 s. sg is faster on a "
        "parameter if its time is smaller (a parameter neither identifies in 10 s counts for neither). "
        "Reproduced if sg is faster on all three; partly if on one or two. Times within 30 s are shown "
        "for the longer horizon.",
    )
    ok = 0
    for i in range(3):
        h, s = conv_time(H, i, tols[i], 10.0), conv_time(S, i, tols[i], 10.0)
        c.rows.append((f"{PARAM_NAMES[i]}: time to stay within {tols[i]:.3g}", _f(h), _f(s)))
        ok += s < h
    for i in range(3):
        c.rows.append(
            (
                f"{PARAM_NAMES[i]}: the same within 30 s",
                _f(conv_time(H, i, tols[i], EXTENDED)),
                _f(conv_time(S, i, tols[i], EXTENDED)),
            )
        )
    c.verdict = _verdict(ok, 3)
    c.reading = f"sg is faster on {ok} of the 3 parameters within 10 s."
    claims.append(c)

    # 5 -----------------------------------------------------------------
    c = Claim(
        5,
        "sg keeps very small parameter errors in steady state after about 2 s.",
        f"The largest |theta_tilde_i| of sg over [2, 10] s; 'very small' = below {REL_TOL:.0%} of |theta_i|. "
        "Reproduced if all three are; partly if some are. Huang's values are shown for comparison.",
    )
    ok = 0
    for i in range(3):
        h, s = wmax(H, _tt(H)[:, i], PARAM_SS, 10), wmax(S, _tt(S)[:, i], PARAM_SS, 10)
        c.rows.append((f"max abs {PARAM_NAMES[i]} over [2, 10] s (limit {tols[i]:.3g})", _f(h), _f(s)))
        ok += s < tols[i]
    c.verdict = _verdict(ok, 3)
    c.reading = f"{ok} of sg's 3 parameter errors stay below the limit after 2 s."
    claims.append(c)

    # 6 -----------------------------------------------------------------
    c = Claim(
        6,
        "(abstract) sg has the smaller steady-state parameter error.",
        "The norm of theta_tilde at t = 10 s and its RMS over [8, 10] s. Reproduced if sg is smaller on "
        "both; partly if on one. The RMS over [28, 30] s is shown for the longer horizon.",
    )
    ok = 0
    rms = lambda r, a, b: float(np.sqrt(np.mean(np.sum(_tt(r, _w(r, a, b)) ** 2, axis=1))))
    at10 = lambda r: float(np.linalg.norm(_tt(r, np.searchsorted(r.time, 10.0 - 1e-9))))
    h, s = at10(H), at10(S)
    c.rows.append(("norm of theta_tilde at t = 10 s", _f(h), _f(s)))
    ok += s < h
    h, s = rms(H, *LATE), rms(S, *LATE)
    c.rows.append(("RMS norm of theta_tilde over [8, 10] s", _f(h), _f(s)))
    ok += s < h
    c.rows.append(("RMS norm of theta_tilde over [28, 30] s (longer horizon)", _f(rms(H, 28, 30)), _f(rms(S, 28, 30))))
    c.verdict = _verdict(ok, 2)
    c.reading = f"sg is smaller on {ok} of the 2 measures."
    claims.append(c)
    return claims
