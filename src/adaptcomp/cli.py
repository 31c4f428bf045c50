"""The ``adaptcomp`` command.

    adaptcomp run FILE [--out DIR]     simulate every law of a scenario file
    adaptcomp check FILE               validate a scenario and print its design
    adaptcomp compare FILE [--out DIR] [--metrics a,b,c]
                                       rank every law of a scenario on one table
    adaptcomp sweep SPEC --out DIR     Monte-Carlo studies and parameter sweeps (resumable, Dask)
    adaptcomp reproduce [--out DIR]    the paper's case study, figures and report
    adaptcomp realism [SCENARIO]       the laws under sampling, noise, an encoder, saturation, real friction
    adaptcomp robust [SCENARIO]        the drift of the laws, and the robust modifications
    adaptcomp export FILE --law L      one law as a discrete controller in C (and an example loop)
    adaptcomp list                     the shipped scenarios (every FILE may be one of their names)
    adaptcomp init NAME [--from S]     write a commented scenario to start from
    adaptcomp cache info|clear         the cache of compiled kernels

Exit codes: 0 success, 2 bad input (a message, no traceback), 1 a failed simulation, 130 interrupted
(Ctrl-C: a run stops within a fraction of a second; the message says which files were kept, each whole).
"""

from __future__ import annotations

import argparse
import os
import sys

from ._validate import show
from ._version import __version__
from .commands import (
    Interrupted,
    cmd_cache,
    cmd_check,
    cmd_compare,
    cmd_export,
    cmd_init,
    cmd_list,
    cmd_pil,
    cmd_realism,
    cmd_reproduce,
    cmd_robust,
    cmd_run,
    cmd_sweep,
)
from .errors import ContractError, DivergenceError, InputError, OutputError

# The commands import what they use when they run, so that `adaptcomp --help` and a bad
# argument answer at once (numba, sympy and matplotlib take a second to import).

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def _study_arguments(p, study: str, seeds: str) -> None:
    """The arguments the realism and drift studies share: the scenario, a study file, the laws, the output, the
    seeds and the conditions."""
    p.add_argument("scenario", nargs="?", metavar="SCENARIO",
                   help="a scenario TOML file, or the name of a shipped one (default: the paper's case)")  # fmt: skip
    p.add_argument("--study", metavar="FILE", help="a study file: [[conditions]] to run instead (name, axes, ...)")
    p.add_argument("--laws", metavar="LIST", help="a comma-separated subset of the laws, by label")
    p.add_argument("--out", metavar="DIR",
                   help=f"output folder (default: out/{study}, or out/<scenario name>-{study})")  # fmt: skip
    p.add_argument("--seeds", type=int, default=20, metavar="N", help=f"{seeds} (default: 20)")
    p.add_argument("--only", metavar="LIST", help="a comma-separated subset of the conditions")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the command."""
    p = argparse.ArgumentParser(
        prog="adaptcomp",
        description="Adaptive compensation of linearly parameterized "
        "systems: simulate, check and compare update laws (Yoo & Yang 2005 and peers).",
    )
    p.add_argument("--version", action="version", version=f"adaptcomp {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    r = sub.add_parser(
        "run",
        help="simulate every law of a scenario file",
        description="Simulate every law of a scenario file; write each run (npz and CSV), the "
        "figures and metrics.csv, and print a table of metrics.",
    )
    r.add_argument("file", metavar="FILE", help="a scenario TOML file, or the name of a shipped one")
    r.add_argument("--out", metavar="DIR", help="output folder (default: out/<scenario name>)")
    r.add_argument("--max-output-mb", metavar="MB", type=float, default=2048.0,
                   help="refuse a study whose files would exceed this size (default: 2048 MB)")  # fmt: skip
    r.add_argument("--formats", default="npz,csv", metavar="LIST",
                   help="the formats of each run, from npz, csv (plain, with a .json of metadata), parquet "
                   "(default: npz,csv)")  # fmt: skip
    r.add_argument("--record-every", type=int, metavar="M", help="record every M-th step (overrides the scenario)")
    r.add_argument("--no-figures", action="store_true", help="write no figures")
    r.set_defaults(func=cmd_run)
    c = sub.add_parser(
        "check",
        help="validate a scenario file and print its design",
        description="Validate a scenario file without simulating, and print the design: A's "
        "eigenvalues, P, and each law's derived quantities (Huang's g_i, V).",
    )
    c.add_argument("file", metavar="FILE", help="a scenario TOML file, or the name of a shipped one")
    c.set_defaults(func=cmd_check)
    m = sub.add_parser(
        "compare",
        help="run every law of a scenario and rank them",
        description="Run every law of a scenario file and print one ranked table (tracking IAE, "
        "steady-state |e1|, parameter convergence time, final parameter error, control effort, "
        "largest V increase) with the behaviour of each estimate (converges, converging, stalls, wanders) "
        "and a verdict that sees the actuator (ok, diverged, saturated x %, chattering; thresholds in "
        "[metrics]); write it as comparison.csv and comparison.md, and draw every law's position and "
        "parameter errors on one figure each.",
    )
    m.add_argument("file", metavar="FILE", help="a scenario TOML file, or the name of a shipped one")
    m.add_argument("--out", metavar="DIR", help="output folder (default: out/<scenario name>-compare)")
    m.add_argument("--metrics", metavar="LIST",
                   help="the metric columns, comma-separated (default: iae_e1, max_abs_e1_after, theta_conv_time, "
                   "theta_tilde_final_norm, control_effort, V_max_increase)")  # fmt: skip
    m.add_argument("--by", default=None, help="the column to rank by (default: iae_e1, or the first of --metrics)")
    m.add_argument("--max-output-mb", metavar="MB", type=float, default=2048.0,
                   help="refuse a study whose files would exceed this size (default: 2048 MB)")  # fmt: skip
    m.set_defaults(func=cmd_compare)
    w = sub.add_parser(
        "sweep",
        help="Monte-Carlo studies and parameter sweeps (resumable)",
        description="Vary a base scenario along the axes of a sweep file (grids and distributions), "
        "run every law at every point with the batched kernel, and write one table (results.parquet "
        "and results.csv: the varied values, the law, the status and the metrics) and figures. The "
        "output folder is a resumable store: run the same command again after an interruption and "
        "it continues where it stopped.",
    )
    w.add_argument("spec", metavar="SPEC", help="a sweep TOML file (base = scenario, [axes], runs, metrics, ...)")
    w.add_argument("--out", metavar="DIR", required=True, help="the output folder (and resumable store)")
    w.add_argument("--scheduler", metavar="ADDRESS", help="a Dask distributed scheduler, e.g. tcp://host:8786")
    w.add_argument(
        "--workers",
        metavar="N",
        type=int,
        help="start a local Dask cluster of N worker processes for this sweep (not with --scheduler)",
    )
    w.add_argument(
        "--chunk-size",
        metavar="N",
        type=int,
        help="runs per chunk: per Dask task and per file of the store (default: the sweep file's "
        "chunk_size, else 1024)",
    )
    w.add_argument("--jobs", metavar="N", type=int, help="threads of the local pool (default: all cores)")
    w.set_defaults(func=cmd_sweep)
    q = sub.add_parser(
        "reproduce",
        help="reproduce the paper's case study",
        description="Reproduce Yoo & Yang (2005), Section IV: the four figures, metrics.csv and "
        "report.md with a verdict on each of the paper's six claims.",
    )
    q.add_argument("--out", metavar="DIR", default="out", help="output folder (default: out)")
    q.set_defaults(func=cmd_reproduce)
    rz = sub.add_parser(
        "realism",
        help="the laws of a scenario under sampling, noise, an encoder, saturation and real friction",
        description="Run the laws of a scenario (by default the case study of Yoo & Yang (2005), 30 s) under one "
        "condition at a time and write realism.md (a table per condition), realism.csv (every run) and a figure per "
        "condition. The paper's case: sampled-data control at Ts = 1-20 ms, velocity noise (20 seeds), an encoder, "
        "saturation, Stribeck and LuGre friction, and a scan for the coarsest Ts before divergence. A scenario's: "
        "the same questions relative to it: Ts = 1/2/5/10 x its Ts and a scan to divergence at its plant step, its "
        "noise x 1/3/10, its encoder's quantum x 1/4, |u| <= its u_max x 1/0.5/0.25, and its truth's friction as "
        "each other model with the same static parameters; or the conditions of a study file (--study).",
    )
    _study_arguments(rz, "realism", "noise seeds per level")
    rz.add_argument("--jobs", type=int, default=2, metavar="N",
                    help="processes that run the conditions side by side (default: 2)")  # fmt: skip
    rz.set_defaults(func=cmd_realism)
    rb = sub.add_parser(
        "robust",
        help="the drift of the laws under noise and saturation, and the robust modifications",
        description="Run each law of a scenario that takes them (by default the paper's gradient, sg and Huang laws) "
        "without and with sigma-, e-modification, projection and a dead zone, and write robust.md, robust.csv and a "
        "figure per condition. The paper's case: regulation with velocity noise (300 s and 1500 s, 20 seeds), an "
        "infeasible saturation and plain tracking. A scenario's: regulation from rest with its noise x 1 and 10 "
        "over its span and 5 times it, its tracking with |u| <= its u_max x 1/0.5/0.25, and the scenario as given; "
        "or the conditions of a study file (--study).",
    )
    _study_arguments(rb, "robust", "noise seeds per condition")
    rb.set_defaults(func=cmd_robust)
    ex = sub.add_parser(
        "export",
        help="one law of a scenario as a discrete controller in C",
        description="Print one law of a scenario as a discrete controller in C99 (no dynamic memory, no globals, "
        "only <math.h>): PREFIXcontroller.h and .c with a parameter struct and a state struct the caller owns, "
        "example_main.c (the controller closing the loop around the scenario's plant) and README.md. The C is "
        "printed from the expressions of the simulation kernel: a sampled-data run at the same Ts computes the "
        "same u and theta_hat.",
    )
    _controller_arguments(ex)
    ex.add_argument("--out", metavar="DIR", help="output folder (default: out/<scenario name>-controller)")
    ex.add_argument("--float", action="store_true", help="single precision (float literals and functions)")
    ex.add_argument("--prefix", default="fc_", help="the prefix of every C name and file (default: fc_)")
    ex.add_argument(
        "--reference",
        choices=["generated", "input"],
        default=None,
        help="generate x1d(t) and its derivatives in C (the default), or take them as an input at each step (the "
        "only way with --fixed)",
    )
    ex.add_argument("--fixed", metavar="FORMAT", help="integer-only C for a part without an FPU: 'int32' (each "
                    "signal's fraction length from its range in the scenario's run) or q<m>.<f> with m + f = 31 "
                    "(every signal that format, e.g. q15.16); the reference is then an input")  # fmt: skip
    ex.add_argument(
        "--pil",
        action="store_true",
        help="also write the processor-in-the-loop harness (pil_main.c, "
        "pil_startup.c, pil.ld) for a Cortex-M under QEMU beside the controller (adaptcomp pil runs it)",
    )
    ex.add_argument("--fmu", metavar="OUT.fmu", help="write the controller as an FMI 2.0 co-simulation FMU (its C "
                    "sources and a binary for this platform) instead of the C folder")  # fmt: skip
    ex.add_argument("--plant-fmu", metavar="PLANT.fmu", help="also write the scenario's truth and sensors as an FMI "
                    "2.0 co-simulation FMU (input u, outputs the measured y and the true state)")  # fmt: skip
    ex.set_defaults(func=cmd_export)
    pl = sub.add_parser(
        "pil",
        help="run the exported controller on an emulated Cortex-M (processor in the loop)",
        description="Export one law of a scenario, build it with the GNU Arm toolchain for a Cortex-M3 (double in "
        "software, or --fixed) or a Cortex-M4F (--float, hard float), run it under QEMU on the scenario's "
        "sampled-data run (its measurements and reference, over semihosting) and print the comparison with the run, "
        "the flash, RAM and stack of the controller, and its instructions per step. Needs the Debian packages "
        "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm.",
    )
    _controller_arguments(pl)
    pl.add_argument("--target", choices=["m3", "m4f"], default="m3", help="the core (default: m3)")
    pl.add_argument("--fixed", metavar="FORMAT", help="the fixed-point controller on the M3 (int32 or q<m>.<f>)")
    pl.add_argument("--out", metavar="DIR", help="where the build is kept (default: a temporary folder)")
    pl.set_defaults(func=cmd_pil)
    ls = sub.add_parser("list", help="the shipped scenarios", description="List the scenarios shipped with "
                        "adaptcomp; every command takes their names in place of a file.")  # fmt: skip
    ls.set_defaults(func=cmd_list)
    it = sub.add_parser("init", help="write a commented scenario to start from",
                        description="Write NAME.toml: a commented scenario with every key explained (or a copy of "
                        "a shipped one with --from), to edit and run.")  # fmt: skip
    it.add_argument("name", metavar="NAME", help="the file to write (.toml is added)")
    it.add_argument("--from", dest="source", metavar="SCENARIO", help="copy this shipped scenario (or file)")
    it.set_defaults(func=cmd_init)
    k = sub.add_parser(
        "cache",
        help="show or clear the cache of compiled kernels",
        description="Show where the compiled kernels are kept, how many and how large (info), or remove them "
        "all (clear); they are compiled again when next needed.",
    )
    k.add_argument("action", choices=["info", "clear"], help="info or clear")
    k.set_defaults(func=cmd_cache)
    return p


def _controller_arguments(p) -> None:
    """The scenario, the law and the sample period of a command that makes a controller (export, pil)."""
    p.add_argument("file", metavar="FILE", help="a scenario TOML file, or the name of a shipped one")
    p.add_argument("--law", metavar="LABEL", help="the label of the law (needed if there are several)")
    p.add_argument("--ts", metavar="SECONDS", help="the sample period (default: the scenario's [controller] ts)")


def main(argv: list[str] | None = None) -> int:
    """Run the command; the exit code (0 success, 1 a failed simulation, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return EXIT_INPUT
    # the one error boundary of the command: a message, never a traceback (ADAPTCOMP_DEBUG=1 shows it)
    try:
        return args.func(args)
    except InputError as exc:
        return _say(exc, EXIT_INPUT)
    except (DivergenceError, OutputError) as exc:
        return _say(exc, EXIT_FAILED)
    except KeyboardInterrupt as exc:
        said = str(exc) if isinstance(exc, Interrupted) else "interrupted; the files written so far are complete"
        print(f"adaptcomp: {said}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `adaptcomp list | head`: the reader left; not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except MemoryError:
        return _say("out of memory; lower [simulation] memory_limit_mb or record fewer samples", EXIT_FAILED)
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        return _say(f"{where}{exc.strerror or exc}", EXIT_FAILED)
    except (ContractError, Exception) as exc:  # noqa: BLE001 - a bug: said in one line, not as a traceback
        if os.environ.get("ADAPTCOMP_DEBUG"):
            raise
        return _say(f"internal error ({type(exc).__name__}: {show(str(exc), 300)}); please report it with the "
                    "input that caused it (ADAPTCOMP_DEBUG=1 shows the traceback)", EXIT_FAILED)  # fmt: skip


def _say(message, code: int) -> int:
    print(f"error: {message}", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
