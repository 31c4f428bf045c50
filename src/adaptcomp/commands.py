"""The commands of ``adaptcomp`` (:mod:`adaptcomp.cli` parses the command line and calls them): each takes the
parsed arguments and returns the exit code.

Each imports what it uses when it runs, so that ``adaptcomp --help`` and a bad argument answer at once (numba,
sympy and matplotlib take a second to import).
"""

from __future__ import annotations

import math
import re
import sys
import time
from pathlib import Path

from ._io import prepare_out, require, write_text
from ._validate import show
from .errors import InputError
from .settings import human_bytes
from .studies.tables import print_table

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def safe_name(label: str) -> str:
    """A label as a file name: letters, digits, '_', '.' and '-' only."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", label).strip("_") or "run"


TABLE = [
    "label",
    "status",
    "iae_e1",
    "max_abs_e1_after",
    "settling_time_e1",
    "theta_tilde_final_norm",
    "theta_conv_time",
    "theta_conv_time_rel",
    "control_effort",
    "V_max_increase",
]


def _failures(results) -> int:
    """Say which runs failed (on stderr); the exit code of a command that ran them."""
    failed = [r for r in results if r.status != "ok"]
    for r in failed:
        print(f"error: {r.label}: {r.message}", file=sys.stderr)
    return EXIT_FAILED if failed else EXIT_OK


def cmd_run(args) -> int:
    """adaptcomp run: every law of a scenario, its files, figures and metrics."""
    from .files.scenario import find, load
    from .studies import plots
    from .studies.tables import metric_rows, write_csv

    formats = _formats(args.formats)
    path = find(args.file)
    sc = load(path)  # everything validated before anything is written
    if args.record_every is not None:
        try:
            sc = sc.with_simulation(sc.simulation.replace(record_every=args.record_every))
        except InputError as exc:
            raise InputError(f"--record-every: {exc}", field="--record-every") from None
    check_output_size(sc, args.max_output_mb, formats)
    out = _output(Path(args.out) if args.out else Path("out") / safe_name(sc.name))
    # provenance: the study as given, beside its results
    written = [write_text(out / "scenario.toml", path.read_text() if args.record_every is None else sc.to_toml())]
    results = []
    try:
        for spec in sc.laws:
            tic = time.perf_counter()
            res = sc.run(spec, progress=True)
            print(f"  {spec.label}: {res.status} ({time.perf_counter() - tic:.2f} s)", file=sys.stderr)
            results.append(res)
    except KeyboardInterrupt:
        raise Interrupted(f"interrupted during the run of law {sc.laws[len(results)].label!r} ({len(results)} of "
                          f"{len(sc.laws)} runs done, none written: a run's files are written after every run); "
                          f"kept in {out}/: {_names(written)}") from None  # fmt: skip
    try:
        for res in results:
            for ext in formats:
                written.append(res.save(out / f"{safe_name(res.label)}.{ext}"))
            if not args.no_figures:
                fig = plots.parameter_figure(res, title=f"parameter errors: {res.label}")
                plots.save(fig, out / f"params_{safe_name(res.label)}")
    except KeyboardInterrupt:  # each file is written whole or not at all (atomic renames)
        raise Interrupted(f"interrupted while writing the results; kept in {out}/, each file whole: "
                          f"{_names(written)} (no figures or metrics.csv)") from None  # fmt: skip
    if not args.no_figures:
        plots.save(plots.overview(results, title=sc.name), out / "errors")
    rows = metric_rows(results, sc.metrics)
    write_csv(out / "metrics.csv", rows)
    print_table(rows, TABLE)
    what = ", ".join(formats) + ("" if args.no_figures else ", figures")
    print(f"wrote {len(results)} runs ({what}), metrics.csv and scenario.toml to {out}/")
    return _failures(results)


class Interrupted(KeyboardInterrupt):
    """A Ctrl-C, with what a command kept (its message)."""


def _names(paths) -> str:
    return ", ".join(Path(p).name for p in paths) or "nothing"


FORMATS = ("npz", "csv", "parquet")


def _formats(text: str) -> list[str]:
    """The result formats of --formats, e.g. "npz,csv"; refused before anything runs."""
    got = [f.strip().lower().lstrip(".") for f in str(text).split(",") if f.strip()]
    bad = [f for f in got if f not in FORMATS]
    if bad or not got:
        raise InputError(f"--formats must list some of {', '.join(FORMATS)} (comma-separated), got {show(text)}",
                         field="--formats")  # fmt: skip
    if "parquet" in got:
        require("pyarrow.parquet", "arrow", "--formats")
    return list(dict.fromkeys(got))


# bytes per recorded number: a CSV cell (the shortest exact repr and a comma) and the npz copy
CSV_BYTES, NPZ_BYTES = 22, 8


def check_output_size(sc, limit_mb: float, formats=("npz", "csv")) -> int:
    """The estimated size of the files `adaptcomp run` writes; refused beyond ``limit_mb`` before anything runs."""
    from .kernel.loop import assemble

    sim = sc.simulation
    per_number = sum({"csv": CSV_BYTES, "npz": NPZ_BYTES, "parquet": NPZ_BYTES}[f] for f in formats)
    total = 0
    for spec in sc.laws:
        loop = assemble(sc.plant, sc.control, spec.law, sc.reference, sc.realism)
        columns = 1 + 3 * loop.n + 2 + 3 * loop.r + loop.n_z + 1
        total += sim.samples * columns * per_number
    if total > limit_mb * 2**20:
        fit = max(sim.record_every + 1, math.ceil(sim.record_every * total / (limit_mb * 2**20)))
        raise InputError(
            f"{sc.file}: simulation.record_every: the runs would write about {human_bytes(total)} of files "
            f"({sim.samples:.4g} samples for each of {len(sc.laws)} laws), beyond --max-output-mb = {limit_mb:g}; "
            f"record fewer samples ([simulation] record_every = {fit} fits), shorten the run, or raise --max-output-mb",
            field="record_every",
        )
    return total


def cmd_check(args) -> int:
    """adaptcomp check: validate a scenario and print its design, each law's derived quantities and V."""
    import warnings

    import numpy as np
    import sympy as sp

    from .files.scenario import find, load
    from .laws.proof import ProofWarning

    with warnings.catch_warnings():  # printed below, with each law's V'
        warnings.simplefilter("ignore", ProofWarning)
        sc = load(find(args.file))
        loops = sc.loops()
    pl, ct = sc.plant, sc.control
    print(f"scenario {sc.name} ({sc.file}): valid")
    if pl.has_basis:
        print(
            f"plant: order n = {pl.n}, r = {pl.r} basis functions phi = [{', '.join(pl.basis)}], "
            f"theta = {pl.theta.tolist()}, x0 = {sc.x0}" + (f", forces = {pl.forces}" if pl.forces else "")
        )
    else:
        print(f"plant: order n = {pl.n}, x0 = {sc.x0}" + (f", forces = {pl.forces}" if pl.forces else ""))
    extras = [f"friction {pl.friction!r}" if pl.friction else "", f"b = {pl.b}" if pl.b is not None else "",
              f"d(t) = {pl.disturbance}" if pl.disturbance else ""]  # fmt: skip
    if any(extras):
        print("  the truth also has: " + "; ".join(e for e in extras if e))
    rz = sc.realism
    if rz.model is not None:
        print(f"model (what the laws assume): phi = [{', '.join(rz.model.basis)}], nominal theta = "
              f"{[float(v) for v in rz.model.nominal]}")  # fmt: skip
        for note in rz.model.describe(sc.plant.n):
            print(f"  {note}")
    for name, part in (("controller", rz.controller), ("sensors", rz.sensors), ("actuator", rz.actuator)):
        if part is not None:
            print(f"{name}: {part!r}" + (f" (plant step h = {part.h:g}; "
                  f"{rz.chosen or 'substeps as given'})" if name == "controller" else ""))  # fmt: skip
    import warnings

    from .parts import noise_gain, stiffness

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", stiffness.StiffnessWarning)
        warnings.simplefilter("ignore", noise_gain.SaturationWarning)
        for message in stiffness.check_before(pl, sc.reference, rz, sc.simulation, sc.x0, ct):
            print(f"warning: {message}")
    ref = sc.reference
    if hasattr(ref, "coefficients"):  # a reference model
        a = ref.coefficients(pl.n)
        poly = " + ".join([f"s^{pl.n}"] + [f"{a[i]:.6g} s^{i}" if i else f"{a[0]:.6g}" for i in reversed(range(pl.n))])
        print(f"reference model: {ref.formula}; x1d = {a[0]:.6g} r / ({poly}), poles "
              f"{np.array2string(np.roots(np.r_[1.0, a[::-1]]), precision=4)}")  # fmt: skip
    else:
        print(
            f"reference: x1d = {ref.formula}; derivatives: "
            + ", ".join(sp.sstr(user_names(d)) for d in ref.derivatives(pl.n)[1:])
        )
    print(f"control: k = {ct.k.tolist()}")
    print("  A =", np.array2string(ct.A, precision=6).replace("\n", "\n      "))
    print("  eigenvalues of A:", np.array2string(ct.eigenvalues, precision=6))
    print("  Q =", np.array2string(ct.Q, precision=6).replace("\n", "\n      "))
    print("  P =", np.array2string(ct.P(pl.n), precision=10).replace("\n", "\n      "), " (A^T P + P A = -Q)")
    print(f"simulation: {sc.simulation.asdict()}")
    for spec, loop in zip(sc.laws, loops):
        eq = loop.equations
        print(f"law {spec.label!r} ({spec.law!r}):")
        print(f"  internal states: {', '.join(loop.names_of('law')) or '(none)'}")
        for name, val in eq.derived.items():
            print(f"  {name} = {val if isinstance(val, str) else sp.sstr(user_names(val))}")
        if eq.V is not None:
            print(f"  V = {eq.V_text};  V' = {eq.Vdot}" + (f"  ({eq.Vdot_where})" if eq.Vdot_where else ""))
            for message in spec.law.caveats(sc.law_plant):
                print(f"  warning: {message}")
        else:
            print("  V: none (no Lyapunov function to check)")
        report = spec.law.conditions(sc.law_plant, ct)
        if report is not None:
            print("  Fradkov's conditions:")
            for cond in report.conditions:
                print(f"    {cond}")
    return EXIT_OK


_INTERNAL = re.compile(r"^(?:p_plant_c_(.+)_0|p_ref_c_(.+)_0|p_law_c_(.+)_0|c_(.+))$")


def user_names(expr):
    """An expression with the names the user wrote: A, w, vs for c_A, p_plant_c_vs_0, ...

    Parameters
    ----------
    expr : sympy.Expr
        An expression of the loop or of a part (constants appear under internal names).

    Returns
    -------
    sympy.Expr
        The same expression, the constants renamed.
    """
    import sympy as sp

    if not isinstance(expr, sp.Basic):
        return expr
    rename = {}
    for sym in expr.free_symbols:
        m = _INTERNAL.match(sym.name)
        if m:
            rename[sym] = sp.Symbol(next(g for g in m.groups() if g), real=True)
    return expr.xreplace(rename)


def cmd_reproduce(args) -> int:
    """adaptcomp reproduce: the paper's case study, its figures and report."""
    from .studies.reproduce import reproduce

    out = _output(args.out)
    result = reproduce(out)
    rows = result["metrics"]
    print_table(rows, TABLE)
    print()
    for c in result["claims"]:
        print(f"claim {c.number}: {c.verdict:15s} {c.text}")
    print(f"\nwrote {len(result['files'])} files to {out}/ (report: {out / 'report.md'}) in {result['seconds']:.1f} s")
    return EXIT_OK


def _study_options(args, conditions: list[str]) -> list[str] | None:
    """The --only subset (checked against the study's conditions) and the --seeds range of a shipped study."""
    _check_seeds(args)
    only = None
    if args.only:
        only = [c.strip() for c in args.only.split(",") if c.strip()]
        bad = [c for c in only if c not in conditions]
        if bad:
            raise InputError(f"--only: unknown condition {show(bad[0])}; the conditions are: {', '.join(conditions)}",
                             field="--only")  # fmt: skip
    return only


def _check_seeds(args) -> None:
    if not 2 <= args.seeds <= 1000:
        raise InputError(f"--seeds must be from 2 to 1000, got {args.seeds}", field="--seeds")


def _study_spec(args, study_module):
    """A study's scenario (None: the paper's case), its spec (study file, laws, seeds) and its conditions, each
    checked before anything is written."""
    from .studies.relative import Spec, resolve, select_laws

    _check_seeds(args)
    sc = resolve(args.scenario) if args.scenario else None
    spec = Spec.of(sc, study=args.study, seeds=args.seeds)
    laws = select_laws(study_module.law_labels(spec), args.laws)
    spec = Spec.of(sc, study=args.study, laws=laws, seeds=args.seeds)
    names = [c.name for c in study_module.study_conditions(spec)]
    return sc, spec, names


def _study_out(args, sc, study: str) -> Path:
    if args.out:
        return _output(args.out)
    return _output(Path("out") / (study if sc is None else f"{safe_name(sc.name)}-{study}"))


def _study_says(study: str, sc, spec, conditions: list[str]) -> str:
    of = "" if sc is None else f" of {sc.name}"
    laws = f" (laws: {', '.join(spec.laws)})" if spec.laws else ""
    return f"the {study} study{of}{laws}: {', '.join(conditions)}"


def cmd_realism(args) -> int:
    """adaptcomp realism: the laws of a scenario under sampling, noise, quantization, saturation and real friction."""
    from .studies import realism_study

    if not 1 <= args.jobs <= 64:
        raise InputError(f"--jobs must be from 1 to 64, got {args.jobs}", field="--jobs")
    sc, spec, names = _study_spec(args, realism_study)
    only = _study_options(args, names)
    out = _study_out(args, sc, "realism")
    print(_study_says("realism", sc, spec, only or names))
    result = realism_study.run_study(out, seeds=args.seeds, only=only, jobs=args.jobs, scenario=sc, study=args.study,
                                     laws=list(spec.laws) if spec.laws else None)  # fmt: skip
    print(f"wrote {out / 'realism.md'}, {out / 'realism.csv'} and the figures in {result['seconds']:.1f} s")
    return EXIT_OK


def cmd_robust(args) -> int:
    """adaptcomp robust: the drift of the laws under noise and saturation, and the modifications that cure it."""
    from .studies import robust_study

    sc, spec, names = _study_spec(args, robust_study)
    only = _study_options(args, names)
    out = _study_out(args, sc, "robust")
    print(_study_says("drift", sc, spec, only or names))
    result = robust_study.run_study(out, seeds=args.seeds, only=only, scenario=sc, study=args.study,
                                    laws=list(spec.laws) if spec.laws else None)  # fmt: skip
    print(f"wrote {out / 'robust.md'}, {out / 'robust.csv'} and the figures in {result['seconds']:.1f} s")
    return EXIT_OK


def cmd_compare(args) -> int:
    """adaptcomp compare: every law of a scenario on one ranked table."""
    from .files.scenario import find, load
    from .kernel.metrics import check_keep
    from .studies import plots
    from .studies.compare import COLUMNS as COMPARE_COLUMNS
    from .studies.compare import head as compare_head
    from .studies.compare import table as compare_table
    from .studies.compare import write as compare_write

    columns = COMPARE_COLUMNS
    if args.metrics is not None:  # the names are checked against the scenario's metrics once it is loaded
        columns = list(dict.fromkeys(c.strip() for c in args.metrics.split(",") if c.strip()))
        if not columns:
            raise InputError(f"--metrics must name metrics, separated by commas, got {show(args.metrics)}",
                             field="--metrics")  # fmt: skip
    by = args.by or ("iae_e1" if "iae_e1" in columns else columns[0])
    if by not in columns:
        raise InputError(f"--by must be one of {', '.join(columns)}, got {show(by)}", field="--by")
    sc = load(find(args.file))
    check_keep(columns, sc.plant.n, sc.law_plant.r, where="--metrics")
    check_output_size(sc, args.max_output_mb)
    out = _output(Path(args.out) if args.out else Path("out") / f"{safe_name(sc.name)}-compare")
    results = [sc.run(spec, progress=True) for spec in sc.laws]
    rows = compare_table(results, sc.metrics, by=by, columns=columns)
    files = compare_write(rows, out, columns) + plots.compare_figures(results, out, sc.name)
    for r in results:
        r.save(out / f"{safe_name(r.label)}.npz")
    print_table(rows, compare_head(columns))
    print(f"ranked by {by}; wrote {', '.join(p.name for p in files[:2])} and the figures to {out}/")
    return _failures(results)


def cmd_sweep(args) -> int:
    """adaptcomp sweep: a resumable Monte-Carlo study or parameter sweep."""
    from .studies import plots
    from .sweep import load_spec, sweep

    for flag, value, most in (("--chunk-size", args.chunk_size, 10**9), ("--workers", args.workers, 1024)):
        if value is not None and not 1 <= value <= most:
            raise InputError(f"{flag} must be an integer from 1 to {most}, got {value}", field=flag)
    if args.workers is not None and args.scheduler:
        raise InputError("--workers starts a local Dask cluster and --scheduler names a running one: give one of them",
                         field="--workers")  # fmt: skip
    spec = load_spec(args.spec, chunk_size=args.chunk_size)  # validated before anything is written
    require("pyarrow.parquet", "arrow", "--out")  # the resumable store holds Parquet chunks
    plan, data = spec["plan"], spec["data"]
    out = _output(args.out)
    n_jobs = args.jobs
    print(
        f"sweep {spec['file']}: {plan.n_points} points, {len(plan.laws)} laws: {plan.n_runs} runs "
        f"in {len(plan.chunks())} chunks -> {out}/",
        file=sys.stderr,
    )
    tic = time.perf_counter()
    table = sweep(
        spec["base"],
        data["axes"],
        laws=data.get("laws"),
        runs=data.get("runs"),
        seed=data.get("seed", 0),
        metrics=data.get("metrics"),
        chunk_size=data.get("chunk_size"),
        out=out,
        scheduler=args.scheduler,
        workers=args.workers,
        n_jobs=n_jobs,
        progress=None,  # a bar on a terminal, log lines into a log file
        trace_every=data.get("trace_every", 0),
        sampling=data.get("sampling", "random"),
    )
    seconds = time.perf_counter() - tic
    axes = [a.path for a in plan.axes]
    grid = [a.path for a in plan.axes if a.is_grid]
    if data.get("figures", True):
        plots.sweep_figures(table, axes, plan.metrics, out, grid_axes=grid, title=plan.scenario.name)
    counts = table["status"].map(lambda s: s.split(":")[0].split(" at ")[0]).value_counts()
    summary = ", ".join(f"{v} {k}" for k, v in counts.items())
    print(
        f"{len(table)} runs ({summary}) in {seconds:.1f} s; wrote results.parquet, results.csv and the figures "
        f"to {out}/"
    )
    rows = []
    for law, sub in table.groupby("law", sort=False):
        okr = sub[sub["status"] == "ok"]
        row = {"law": law, "runs": len(sub), "ok": len(okr)}
        for m in plan.metrics[:5]:
            row[f"median {m}"] = float(okr[m].median()) if len(okr) else float("nan")
        rows.append(row)
    print_table(rows, list(rows[0].keys()))
    return EXIT_OK


def _ts_of(args) -> float | None:
    """--ts as a number of seconds (None: the scenario's [controller] ts)."""
    if args.ts is None:
        return None
    try:
        return float(args.ts)
    except ValueError:
        raise InputError(f"--ts must be a number of seconds, got {show(args.ts)}", field="--ts") from None


def cmd_export(args) -> int:
    """adaptcomp export: one law of a scenario as C (header, source, example_main.c, README.md)."""
    from .deploy.export import export_scenario
    from .files.scenario import find, load

    sc = load(find(args.file))
    ts = _ts_of(args)
    fixed = getattr(args, "fixed", None)
    fmu, plant_fmu = getattr(args, "fmu", None), getattr(args, "plant_fmu", None)
    if fmu is not None or plant_fmu is not None:
        return _export_fmus(sc, args, ts, fmu, plant_fmu)
    if fixed is not None and args.float:
        raise InputError("--fixed and --float: choose one (fixed point has no floating point at all)", field="--fixed")
    if fixed is not None and args.reference == "generated":
        raise InputError("--fixed takes the reference as an input (it has no libm for x1d(t)): leave out "
                         "--reference generated", field="--reference")  # fmt: skip
    try:
        if fixed is not None:
            from .deploy.fixed import export_fixed

            ex = export_fixed(sc, args.law, ts=ts, fixed=fixed, prefix=args.prefix)
        else:
            ex = export_scenario(sc, args.law, ts=ts, precision="float" if args.float else "double",
                                 prefix=args.prefix, reference=args.reference or "generated")  # fmt: skip
    except InputError as exc:
        if exc.field in ("ts", "prefix", "law", "reference", "fixed"):
            raise InputError(f"--{exc.field}: {exc}", field=f"--{exc.field}") from None
        raise
    out = Path(args.out) if args.out else Path("out") / f"{safe_name(sc.name)}-controller"
    if getattr(args, "pil", False):  # the harness beside the controller, read by adaptcomp pil's build
        from .deploy.pil import pil_files

        if not fixed and ex.generated_reference:
            raise InputError("--pil: the harness feeds the reference at each sample: export with --reference input",
                             field="--pil")  # fmt: skip
        ex.files.update(pil_files(ex.prefix, ex.n, ex.r, fixed is not None))
    paths = ex.write(out)
    kind = ex.precision if fixed is None else f"fixed point {ex.fmt.text}"
    print(f"wrote {', '.join(p.name for p in paths)} to {out}/ ({kind}, Ts = {ex.ts:g} s, law "
          f"{args.law or sc.laws[0].label!r})")  # fmt: skip
    print(f"build and run the example loop: cd {out} && cc -std=c99 -O2 -o example example_main.c "
          f"{ex.prefix}controller.c -lm && ./example")  # fmt: skip
    return EXIT_OK


def _export_fmus(sc, args, ts, fmu, plant_fmu) -> int:
    """adaptcomp export --fmu / --plant-fmu: the controller and the truth as FMI 2.0 co-simulation FMUs."""
    from .deploy.fmu import export_fmu, export_plant_fmu

    for flag, given in (("--float", args.float), ("--fixed", getattr(args, "fixed", None) is not None),
                        ("--out", args.out is not None)):  # fmt: skip
        if given:
            raise InputError(f"{flag} does not go with --fmu/--plant-fmu: an FMU is the double controller (or plant), "
                             "written where --fmu and --plant-fmu say", field=flag)  # fmt: skip
    for flag, path in (("--fmu", fmu), ("--plant-fmu", plant_fmu)):
        if path is not None and not str(path).endswith(".fmu"):
            raise InputError(f"{flag}: an FMU's file name ends in .fmu, got {show(path)}", field=flag)
    written = []
    try:
        if fmu is not None:
            written.append(export_fmu(sc, args.law, ts=ts, out=fmu, reference=args.reference or "generated",
                                      prefix=args.prefix))  # fmt: skip
        if plant_fmu is not None:
            written.append(export_plant_fmu(sc, args.law, ts=ts, out=plant_fmu, prefix=args.prefix))
    except InputError as exc:
        if exc.field in ("ts", "prefix", "law", "reference", "fmu"):
            raise InputError(f"--{exc.field}: {exc}", field=f"--{exc.field}") from None
        raise
    except RuntimeError as exc:  # the FMU's binary did not build
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print(f"wrote {', '.join(str(p) for p in written)} (FMI 2.0 co-simulation, law {args.law or sc.laws[0].label!r})")
    return EXIT_OK


def cmd_pil(args) -> int:
    """adaptcomp pil: the exported controller on an emulated Cortex-M, compared with the scenario's run."""
    from .deploy.pil import run_pil, tools_missing
    from .files.scenario import find, load

    why = tools_missing()
    if why:
        raise InputError(why, field="--target")
    sc = load(find(args.file))
    ts = _ts_of(args)
    try:
        res = run_pil(sc, args.law, ts=ts, target=args.target, fixed=args.fixed, folder=args.out)
    except InputError as exc:
        if exc.field in ("ts", "law", "target", "fixed", "reference"):
            raise InputError(f"--{exc.field}: {exc}", field=f"--{exc.field}") from None
        raise
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print(f"processor in the loop: {sc.name}, law {args.law or sc.laws[0].label!r}, Ts = {ts or 'the scenario'}s, "
          f"{res.u.size} samples")  # fmt: skip
    print(res.table())
    return EXIT_OK


def _output(path) -> Path:
    """The output folder, made and probed after the kernel cache was checked: no folder is left for a refusal."""
    from .kernel.engine import cache_dir

    cache_dir()
    return prepare_out(path)


def cmd_list(args) -> int:
    """adaptcomp list: the shipped scenarios, by name, with what each studies."""
    from .files.scenario import shipped

    for name, description in shipped().items():
        print(f"{name:22s} {description}")
    print("\nrun one by name (`adaptcomp run NAME`), or copy it: `adaptcomp init my-study --from NAME`")
    return EXIT_OK


def cmd_init(args) -> int:
    """adaptcomp init NAME: write a commented scenario to start from (never over an existing file)."""
    from .files.scenario import find, template

    path = Path(args.name if args.name.endswith(".toml") else f"{args.name}.toml")
    if path.exists():
        raise InputError(f"{path} exists; choose another name or remove it first", field="NAME")
    if args.source:
        source = find(args.source)
        text = source.read_text().replace(f'name = "{source.stem}"', f'name = "{path.stem}"')
    else:
        text = template(path.stem)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "x") as fh:
            fh.write(text)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}", field="NAME") from None
    print(f"wrote {path}; check it with `adaptcomp check {path}`, run it with `adaptcomp run {path}`")
    return EXIT_OK


def cmd_cache(args) -> int:
    """adaptcomp cache info|clear: where the compiled kernels are, how many and how large; or remove them."""
    from .kernel.engine import cache_dir

    folder = cache_dir()
    files = [p for p in folder.rglob("*") if p.is_file()]
    kernels = sorted(folder.glob("kernel_*.py")) + sorted(folder.glob("kernel_*.so"))
    lanes = sorted(folder.glob("lanes_*.so"))  # the lane libraries of batches (adaptcomp.kernel.lanes)
    size = sum(p.stat().st_size for p in files)
    if args.action == "clear":
        for p in files:
            p.unlink(missing_ok=True)
        print(f"removed {len(kernels)} kernels and {len(lanes)} lane libraries ({len(files)} files, "
              f"{human_bytes(size)}) from {folder}")  # fmt: skip
    else:
        mode = oct(folder.stat().st_mode & 0o777)[2:]
        n_c = sum(p.suffix == ".so" for p in kernels)
        print(f"kernel cache: {folder} (mode {mode}; set ADAPTCOMP_CACHE_DIR to move it)")
        print(f"{len(kernels)} kernels ({len(kernels) - n_c} numba, {n_c} C), {len(lanes)} lane libraries for "
              f"batches, {len(files)} files, {human_bytes(size)}")  # fmt: skip
    return EXIT_OK
