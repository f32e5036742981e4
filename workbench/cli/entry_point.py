"""The workbench command line: one subcommand per pipeline stage.

Each stage module contributes its subcommand through a register(subparsers) function, so this file only
wires them together and maps errors to exit statuses (workbench.core.errors), printing one line
"workbench: error: <message>" for each.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from workbench.core.errors import (
    EXIT_BAD_INPUT,
    EXIT_CHECK_FAILED,
    EXIT_OK,
    EXIT_UNTRUSTWORTHY,
    BadInputError,
    WorkbenchError,
)
from workbench.core.file_checks import atomic_output, check_input_file, check_output_path, describe_os_error
from workbench.core.resources import builtin_names, resolve_model_file

__all__ = ["EXIT_STATUS_HELP", "build_parser", "main"]

log = logging.getLogger("workbench")

#: Modules that add subcommands; each defines ``register(subparsers)``.
STAGE_MODULES = (
    "workbench.cli.identify",
    "workbench.cli.control",
    "workbench.cli.codegen",
    "workbench.cli.lyapunov",
    "workbench.cli.estimator",
)

#: Suffixes of the identification logs ``simulate --log`` can write.
LOG_SUFFIXES = (".csv", ".npz", ".mat")

#: The exit statuses, for every --help (workbench.core.errors).
EXIT_STATUS_HELP = f"""exit status:
  {EXIT_OK}  the command ran and its result is trustworthy (for a check: whatever the verdict)
  {EXIT_CHECK_FAILED}  a check the command was asked to run failed (e.g. a controller refused)
  {EXIT_BAD_INPUT}  bad input: a file, field, option or expression the command cannot use; missing,
     unreadable or unwritable files (the message names the path, row and field); nothing was computed
  {EXIT_UNTRUSTWORTHY}  the command ran but its result is not trustworthy (an implausible or physically
     inconsistent fit, a non-finite value, a solver that failed, a diverged simulation)
  Errors are one line on standard error: "workbench: error: <message>"."""

_SIMULATE_HELP = f"""\
Run a scenario (models/scenarios/*.toml, or a built-in name) and write its signals to PREFIX.npz and
PREFIX.csv (default PREFIX: build/simulate/<scenario name>); --log also writes an identification log
(the rig format of 'workbench identify --help': measured pose and applied wrench).

Every output path is checked before the run (suffix, directory creatable and writable), and every file
is written atomically (a temporary file beside it, then a rename): a failed run leaves no partial file.
A progress bar shows on long runs; -v logs what is written.

examples:
  workbench simulate pid_hover
  workbench simulate models/scenarios/identification_flotor.toml --out /tmp/idf --log /tmp/idf.csv
  workbench identify /tmp/idf.csv

note: the --log of pid_hover is not fit for identification: its hand-shaking wrench is not in the log,
and 'workbench identify' says so (exit status {EXIT_UNTRUSTWORTHY}). identification_flotor logs every wrench.

{EXIT_STATUS_HELP}"""

_SUMMARY_HELP = f"""\
Summarise a simulation result (the .npz written by 'workbench simulate'): duration, rate, seed,
controller, largest position and angle (whole run and second half), RMS force and torque.

example:
  workbench summary build/simulate/pid_hover.npz

{EXIT_STATUS_HELP}"""


def _simulate(args: argparse.Namespace) -> int:
    from workbench.simulation.simulate import Simulator, load_scenario

    path = check_input_file(
        resolve_model_file(args.scenario, "scenarios"), suffixes={".toml"}, what="scenario"
    )
    scn = load_scenario(path)
    out = Path(args.out) if args.out else Path("build") / "simulate" / scn.name
    targets = [check_output_path(out.with_suffix(".npz"), what="result file")]
    if not args.no_csv:
        targets.append(check_output_path(out.with_suffix(".csv"), what="CSV file"))
    if args.log:
        targets.append(check_output_path(args.log, suffixes=LOG_SUFFIXES, what="identification log"))
    if len({t.resolve() for t in targets}) != len(targets):
        raise BadInputError(f"{args.log}: --log would overwrite the result written to {out}")
    log.info("simulating %s (%s) for %.3g s", scn.name, path, scn.duration_s)
    sim = Simulator(scn, compiled=args.compiled)
    res = sim.run(progress=args.progress, seed=args.seed)
    log_data = None
    if args.log:
        from workbench.identification.log_format import log_from_signals

        log_data = log_from_signals(res.signals, source=str(args.scenario))
    # All outputs go to temporary files first and are renamed together at the end, so a failure while
    # writing any of them (a full disk) leaves none of this run's files behind.
    with contextlib.ExitStack() as stack:
        tmps = [stack.enter_context(atomic_output(t)) for t in targets]
        res.to_npz(tmps[0])
        i = 1
        if not args.no_csv:
            res.to_csv(tmps[i])
            i += 1
        if log_data is not None:
            from workbench.identification.log_format import write_log

            write_log(tmps[i], log_data)
    for p in targets:
        log.info("wrote %s", p)
        print(p)
    return EXIT_OK


def _summary(args: argparse.Namespace) -> int:
    from workbench.simulation.simulate import SimulationResult

    path = check_input_file(args.result, suffixes={".npz"}, what="simulation result")
    res = SimulationResult.from_npz(path)
    s = res.signals
    p = np.asarray(s["position"], dtype=float)
    att = np.asarray(s["attitude"], dtype=float)
    w = np.asarray(s["wrench_applied"], dtype=float)
    for name, a, cols in (("position", p, 3), ("attitude", att, 4), ("wrench_applied", w, 6)):
        if a.ndim != 2 or a.shape[1] != cols:
            raise BadInputError(f"{path}: signal {name} must have {cols} columns, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise BadInputError(f"{path}: signal {name} has non-finite entries")
    try:
        rate_hz = float(res.metadata["rate_hz"])
    except (TypeError, ValueError):
        raise BadInputError(
            f"{path}: metadata rate_hz is not a number: {res.metadata['rate_hz']!r}"
        ) from None
    t = np.asarray(s["t"], dtype=float)
    ang = 2 * np.arccos(np.clip(np.abs(att[:, 0]), 0, 1))
    half = len(p) // 2
    print(f"scenario        {res.scenario}")
    print(
        f"duration        {t[-1] + (t[1] - t[0]):.3f} s at {rate_hz:.0f} Hz, "
        f"seed {res.metadata['seed']}, controller {res.metadata['controller']}"
    )
    print(
        f"max |position|  {np.abs(p).max() * 1e3:.4f} mm (second half {np.abs(p[half:]).max() * 1e3:.4f} mm)"
    )
    print(f"max angle       {ang.max() * 1e3:.4f} mrad (second half {ang[half:].max() * 1e3:.4f} mrad)")
    print(f"rms force       {np.sqrt(np.mean(w[:, :3] ** 2, axis=0)).round(4).tolist()} N")
    print(f"rms torque      {np.sqrt(np.mean(w[:, 3:] ** 2, axis=0)).round(6).tolist()} N m")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="workbench",
        description=__doc__.splitlines()[0]
        + "\n\nexamples:\n  workbench simulate pid_hover\n  workbench identify LOG.csv --json\n"
        "  workbench control check fig6_26\n  workbench SUBCOMMAND --help",
        epilog=EXIT_STATUS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="log progress and details at INFO level on standard error",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="SUBCOMMAND")

    p = sub.add_parser(
        "simulate",
        help="run a scenario (models/scenarios/*.toml) and write NPZ and CSV",
        description=_SIMULATE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "scenario",
        help="scenario TOML file, or a built-in scenario's name: "
        + ", ".join(n.removeprefix("scenarios/") for n in builtin_names("scenarios")),
    )
    p.add_argument(
        "--out",
        metavar="PREFIX",
        help="output path prefix: PREFIX.npz, PREFIX.csv (default build/simulate/<name>)",
    )
    p.add_argument("--seed", type=int, default=None, help="override the sensor-noise seed")
    p.add_argument("--no-csv", action="store_true", help="write only the NPZ file")
    p.add_argument(
        "--log",
        metavar="LOG",
        help="also write an identification log here (.csv, .npz or .mat; checked before the run)",
    )
    p.add_argument(
        "--compiled",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="compile the loop to C (default: when the run is long)",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress bar (default: on long runs)",
    )
    p.set_defaults(func=_simulate)

    p = sub.add_parser(
        "summary",
        help="summarise a simulation result (NPZ)",
        description=_SUMMARY_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("result", help="NPZ file written by 'workbench simulate'")
    p.set_defaults(func=_summary)

    for name in STAGE_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``workbench`` command; returns the exit status (see :data:`EXIT_STATUS_HELP`)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    try:
        return int(args.func(args))
    except WorkbenchError as exc:
        print(f"workbench: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except OSError as exc:
        # A file-system error no check caught (a file that vanished or became unreadable mid-run).
        where = exc.filename if exc.filename is not None else "(file)"
        print(f"workbench: error: {describe_os_error(where, exc, 'access')}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("workbench: error: interrupted", file=sys.stderr)
        return 130
