"""The paper's case study (Yoo & Yang 2005, Section IV), reproduced and its claims tested.

``reproduce(out)`` runs the shipped scenario ``yoo-yang-2005`` (uncompensated,
Huang, proposed), draws the paper's four figures, writes ``metrics.csv`` and a
``report.md`` that decides each of the six claims of ``docs/math.md`` by a
rule stated in the report, from the numbers it prints.  A sensitivity section
repeats the verdicts for other Gamma, initial estimates and step sizes.  The
equations are never changed to fit a claim.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import numpy as np

from .._helper import Helper
from .._io import write_text
from .._version import __version__
from ..errors import InputError, OutputError
from ..files.result import Result
from ..files.scenario import Scenario, load, packaged
from ..kernel.metrics import resolve_options
from ..laws import Huang, SpeedGradient
from ..simulate import simulate
from .claims import EXTENDED, PARAM_LABEL, PARAM_NAMES, ROLES, SPAN, _tt, _w, evaluate, wmax
from .tables import fmt, markdown, metric_rows, write_csv


def _specs(sc: Scenario):
    by = {spec.law.name: spec for spec in sc.laws}
    missing = [n for n in ROLES if n not in by]
    if missing:
        raise InputError(
            f"{sc.file}: the reproduction needs laws none, huang and sg; missing: {', '.join(missing)}", field="laws"
        )
    return by


def run_variant(sc: Scenario, *, gamma=None, theta_hat0=None, dt=None, t_end=EXTENDED) -> dict[str, Result]:
    """The three runs of the case study with some settings changed."""
    by = _specs(sc)
    out = {}
    for name, role in ROLES.items():
        spec = by[name]
        law = spec.law
        if name == "sg" and (gamma is not None or theta_hat0 is not None):
            law = SpeedGradient(
                gamma=law.gamma if gamma is None else gamma,
                gamma_p=law.gamma_p,
                theta_hat0=law.theta_hat0 if theta_hat0 is None else theta_hat0,
            )
        if name == "huang" and theta_hat0 is not None:
            law = Huang(q=law.q, constants=law.constants, theta_hat0=theta_hat0)
        sim = sc.simulation.replace(t_end=t_end, **({"dt": dt} if dt is not None else {}))
        res = simulate(
            sc.plant, sc.control, law, sc.reference, x0=sc.x0, label=role, on_divergence="return", **sim.asdict()
        )
        out[role] = res
    return out


def reproduce(out: str | Path, *, scenario: str | Path | None = None, quiet: bool = False) -> dict:
    """Reproduce the case study into ``out``; returns {'claims': [...], 'files': [...], 'seconds': ...}."""
    tic = time.perf_counter()
    out = Path(out)
    # The figures are half the demo's time: a helper draws them beside the runs and the report, forked now so that it
    # imports matplotlib while this process derives the laws and runs them (in the caller where it cannot fork).
    helper = Helper(f"the figures and runs in {out}", _import_plots)
    try:
        result = _reproduce(out, scenario, helper)
    except BaseException:
        with contextlib.suppress(OutputError):  # a helper never given its job leaves; its error is not the one
            helper.wait()
        raise
    helper.wait()
    result["seconds"] = time.perf_counter() - tic
    return result


def _import_plots() -> None:
    from . import plots  # noqa: F401 - matplotlib, imported in a helper while the laws are derived


def _draw(out: Path, jobs: list, runs: list[Result]) -> None:
    """Each job ``(plots' function, args, kwargs, stem)`` drawn and written as STEM.png and .svg; each run's npz
    (CSV too with `adaptcomp run`; kept out of the demo's time)."""
    from . import plots

    for kind, args, kwargs, stem in jobs:
        plots.save(getattr(plots, kind)(*args, **kwargs), out / stem)
    for r in runs:
        r.save(out / "runs" / f"{r.label}.npz")


def _draw_halves(out: Path, jobs: list, runs: list[Result]) -> None:
    """:func:`_draw` split over this process and a child forked from it, which shares its matplotlib."""
    half = (len(jobs) + 1) // 2
    other = Helper(f"the figures in {out}")
    other.submit(_draw, out, jobs[half:], runs)
    try:
        _draw(out, jobs[:half], [])
    finally:  # the child is waited for whatever happened here
        other.wait()


def _reproduce(out: Path, scenario, helper: Helper) -> dict:
    sc = load(scenario if scenario is not None else packaged("yoo-yang-2005"))
    theta = sc.plant.theta
    runs30 = run_variant(sc)  # [0, 30] s, the paper's settings
    bad = [r for r in runs30.values() if r.status != "ok"]
    runs = {k: r.window(*SPAN) for k, r in runs30.items()}  # [0, 10] s, the paper's span
    out.mkdir(parents=True, exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    files: list[Path] = []
    trio = [runs["uncompensated"], runs["Huang"], runs["proposed"]]
    jobs = [
        ("error_figure", (trio, 0), dict(span=SPAN, title="Fig. 1: position tracking error",
                                         ylabel="position error e1 = x1 - x1d [m]"), "fig1_position_error"),
        ("error_figure", (trio, 1), dict(span=SPAN, title="Fig. 2: velocity tracking error",
                                         ylabel="velocity error e2 = x2 - x2d [m/s]"), "fig2_velocity_error"),
        ("parameter_figure", (runs["Huang"],), dict(names=PARAM_NAMES, span=SPAN, ylabel=PARAM_LABEL,
                                                    title="Fig. 3: parameter estimation errors, Huang's method"),
         "fig3_params_huang"),
        ("parameter_figure", (runs["proposed"],), dict(names=PARAM_NAMES, span=SPAN, ylabel=PARAM_LABEL,
                                                       title="Fig. 4: parameter estimation errors, proposed method"),
         "fig4_params_proposed"),
        ("overview", (list(runs30.values()),), dict(title="The same runs over 30 s (beyond the paper's span)"),
         "extended_30s"),
    ]  # fmt: skip
    figure_files = [out / f"{job[-1]}.{ext}" for job in jobs for ext in ("png", "svg")]
    helper.submit(_draw_halves, out, jobs, trio)

    metric_opts = resolve_options(*SPAN, **{"after": 1.5, **sc.metrics})
    rows = metric_rows(trio, metric_opts)
    write_csv(out / "metrics.csv", rows)
    files.append(out / "metrics.csv")
    claims = evaluate(runs30, theta)

    # sensitivity -----------------------------------------------------------
    variants = []
    for gamma in (12.0, 120.0, 1200.0):
        for frac in (0.0, 0.5, 0.9):
            paper = " (paper)" if gamma == 120.0 and frac == 0.0 else ""
            variants.append(
                (
                    f"Gamma = {gamma:g}, theta_hat0 = {frac:g} theta, dt = 1 ms{paper}",
                    dict(gamma=gamma, theta_hat0=(frac * theta).tolist()),
                )
            )
    variants.append(("Gamma = 120, theta_hat0 = 0, dt = 0.1 ms", dict(dt=1e-4)))
    sens = []
    for label, kw in variants:
        rr = run_variant(sc, **kw)
        if any(r.status != "ok" for r in rr.values()):
            sens.append((label, ["diverged"] * 6))
        else:
            sens.append((label, [c.verdict for c in evaluate(rr, theta)]))

    # numerical check: the same runs at dt / 10 --------------------------------
    dt = sc.simulation.dt
    fine = {k: r.window(*SPAN) for k, r in run_variant(sc, dt=dt / 10, t_end=SPAN[1]).items()}
    numcheck = []
    for k in ("uncompensated", "Huang", "proposed"):
        a, b = runs[k], fine[k]
        step = int(round(dt / (dt / 10)))
        numcheck.append(
            (k, f"{np.max(np.abs(a.e - b.e[::step])):.2e}", f"{np.max(np.abs(a.theta_hat - b.theta_hat[::step])):.2e}")
        )

    report = _report(sc, runs, rows, claims, sens, numcheck, bad, metric_opts, runs30)
    write_text(out / "report.md", report)
    files.append(out / "report.md")
    return {"claims": claims, "files": figure_files + files, "metrics": rows}


def _reading(runs30: dict[str, Result], theta: np.ndarray) -> str:
    """A plain reading of the comparison, every statement computed from the runs."""
    H, S = runs30["Huang"], runs30["proposed"]
    peak = np.abs(_tt(S, _w(S, 0, 10))).max(axis=0)
    i = int(np.argmax(peak / np.abs(theta)))
    e_h, e_s = wmax(H, H.e[:, 0], 1.5, 10), wmax(S, S.e[:, 0], 1.5, 10)
    l_h, l_s = wmax(H, H.e[:, 0], 20, 30), wmax(S, S.e[:, 0], 20, 30)
    p_h = float(np.linalg.norm(_tt(H, -1)))
    p_s = float(np.linalg.norm(_tt(S, -1)))
    words = [
        f"What the faithful equations show: within 10 s the proposed law's estimate of theta{i + 1} strays "
        f"up to {peak[i]:.3g} from the true value ({peak[i] / abs(theta[i]):.3g} times |theta{i + 1}|)."
    ]
    words.append(
        f"After 1.5 s its largest |e1| is {e_s:.3g} against Huang's {e_h:.3g} ({'smaller' if e_s < e_h else 'larger'})."
    )
    words.append(
        f"Over [20, 30] s its largest |e1| is {l_s:.3g} against Huang's {l_h:.3g} "
        f"({'smaller' if l_s < l_h else 'larger'}), and at 30 s its parameter error norm is "
        f"{p_s:.3g} against {p_h:.3g} ({'smaller' if p_s < p_h else 'larger'})."
    )
    if e_s > e_h and l_s < l_h:
        words.append(
            "So the proposed law does end with the smaller errors, but on a time scale of tens of seconds, "
            "not after 1.5-2 s as the text says."
        )
    return " ".join(words)


def _report(sc, runs, rows, claims, sens, numcheck, bad, metric_opts, runs30) -> str:
    P = sc.control.P(sc.plant.n)
    by = _specs(sc)
    L = [
        "# Reproduction of Yoo & Yang (2005), Section IV",
        "",
        f"Written by `adaptcomp reproduce` (adaptcomp {__version__}) from the shipped scenario "
        "`scenarios/yoo-yang-2005.toml`. The equations are those of `docs/math.md`, implemented as printed "
        "there; no equation was changed to match a claim.",
        "",
    ]
    if bad:
        L += ["**Warning: a run diverged:** " + "; ".join(f"{r.label}: {r.message}" for r in bad), ""]
    L += [
        "## Setting",
        "",
        "| item | value |",
        "|---|---|",
        "| plant | x1' = x2, x2' = u - th1 sgn(x2) - th2 x1 - th3 x2, phi = [sgn(x2), x1, x2] |",
        f"| theta | {sc.plant.theta.tolist()} (see the reading below) |",
        f"| gains k | {sc.control.k.tolist()}, A = [[0, 1], [-10, -5]], Q = I |",
        f"| P (computed) | [[{P[0, 0]:.12g}, {P[0, 1]:.12g}], [{P[1, 0]:.12g}, {P[1, 1]:.12g}]] "
        "(the paper: [[1.35, 0.05], [0.05, 0.11]]) |",
        f"| reference | x1d = {sc.reference.formula} |",
        f"| x(0), theta_hat(0) | {sc.x0}, {by['sg'].law.initial_estimate(sc.plant.r).tolist()} |",
        "| uncompensated | u = x1d'' - k^T e (the copy prints x1d', a typo for n = 2) |",
        f"| Huang | q = {by['huang'].law.q}: theta_hat = z - [abs(x2), x1 x2, x2^2/2] |",
        f"| proposed | theta_hat = -phi s - Gamma int phi s, Gamma = {by['sg'].law.gamma}, "
        f"Gamma_P = {by['sg'].law.gamma_p} |",
        f"| integration | {sc.simulation.method}, fixed step dt = {sc.simulation.dt:g} s, 0-10 s "
        "(and 0-30 s for the asymptotic claims) |",
        "",
        "**The reading of theta.** The OCR copy prints theta = `[0.30 \\ 10.3]` and k = `[10.05 0]`. "
        "The gains must be [10, 5]: A = [[0, 1], [-10, -5]] and P are printed legibly and only k = [10, 5] "
        "gives them, so the copy turned `10.0 5.0` into `10.05 0`. The same mangling of `0.3 0.1 0.3` gives "
        "the printed theta, hence theta = [0.3, 0.1, 0.3] (Coulomb 0.3, spring 0.1, damping 0.3). The other "
        "conceivable reading, [0.3, 10, 3], lets no method settle within 10 s, contradicting the text. "
        "theta is a scenario value: change it to study another reading.",
        "",
        "**Errata applied (docs/math.md):** u uses `- k^T e` (the copy's (3) prints `+`); the sg law is "
        "theta_hat = ... without the dot printed over it in (34); sgn(0) = 0.",
        "",
        "## Figures",
        "",
        "![Fig. 1](fig1_position_error.png)",
        "",
        "![Fig. 2](fig2_velocity_error.png)",
        "",
        "![Fig. 3](fig3_params_huang.png)",
        "",
        "![Fig. 4](fig4_params_proposed.png)",
        "",
        "Beyond the paper's span, the same runs over 30 s: ![30 s](extended_30s.png)",
        "",
        "## Metrics (0-10 s)",
        "",
        f"Steady state from t = {metric_opts['after']:g} s; settling tolerance on |e1| {metric_opts['tol']:g}; "
        f"parameter tolerance {metric_opts['theta_tol']:g} (absolute). `inf` = not reached within 10 s. "
        "Every run's arrays are in `runs/` (npz; `adaptcomp run` also writes CSV).",
        "",
    ]
    cols = [
        "iae_e1",
        "iae_e2",
        "max_abs_e1_after",
        "max_abs_e2_after",
        "settling_time_e1",
        "theta_tilde_final_norm",
        "theta_conv_time",
        "control_effort",
        "V_max_increase",
    ]
    L += markdown(["run"] + cols, [[r["label"]] + [fmt(r[c], nan="n/a") for c in cols] for r in rows])
    L += [
        "",
        "V_max_increase is the largest rise of the law's Lyapunov function (docs/math.md) along the run: "
        "0 for the proposed law; for Huang's a first-order discretisation effect where x2 changes sign "
        "(g1 = |x2| has a kink there).",
        "",
        "## The six claims",
        "",
    ]
    for c in claims:
        L += [f"### Claim {c.number}: {c.text}", "", f"*Rule.* {c.rule}", ""]
        L += markdown(c.header, c.rows)
        L += ["", f"**Verdict: {c.verdict}.** {c.reading}", ""]
    L += ["### Summary", ""]
    L += markdown(["claim", "verdict"], [[f"{c.number}. {c.text}", c.verdict] for c in claims])
    L += [
        "",
        _reading(runs30, sc.plant.theta),
        "",
        "## Sensitivity",
        "",
        "The verdicts of the six claims when Gamma (of the proposed law), the initial estimate theta_hat0 "
        "(of both laws) and the step change; the row marked (paper) holds the paper's values.",
        "",
    ]
    L += markdown(["variant"] + [f"claim {i}" for i in range(1, 7)], [[lab] + v for lab, v in sens])
    L += [
        "",
        "## Numerical check",
        "",
        "The same runs at dt / 10: the largest difference over 0-10 s. The sign functions make the loop "
        "discontinuous (Filippov), so RK4 is only first-order accurate at each sign change of x2; the "
        "proposed law's estimate depends on sgn(x2) directly (psi = phi s), which makes it the most "
        "sensitive. The verdicts above at dt = 0.1 ms show whether this matters.",
        "",
    ]
    L += markdown(["run", "max abs difference of e", "max abs difference of theta_hat"], numcheck)
    L += [""]
    return "\n".join(L)
