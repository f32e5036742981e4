"""``workbench identify LOG``: inertial parameter identification from a rig or simulation log.

``--json`` prints one JSON object: ``mass`` (kg), ``com`` (m, body frame), ``inertia`` (3x3, kg m^2, about the
flotor origin), ``condition_number``, ``physically_consistent``, ``std_errors`` (per parameter) and more
diagnostics. Without it, a readable table (thesis units: kg, cm, g m^2). ``--ad-skew`` resamples the pose
coordinates at the sample instant from the multiplexed A/D timing of the workbench's sensor model (x read
0.5 ms before the sample instant, then 0.1 ms apart, rz at it; thesis 2.4.2).

``workbench identify --study OUT [--quick]`` runs the Chapter 2 reproduction
(:mod:`workbench.studies.identification`) and
writes its report section (``OUT/section.json`` and figures), identified models, logs and ``summary.md``
under ``OUT``; ``--quick`` shortens it for ``make report QUICK=1`` (marked so in the section).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from typing import Any

import numpy as np

from workbench.core.units import CM, G_M2
from workbench.identification import (
    DEFAULT_CUTOFF_HZ,
    IdentificationError,
    IdentificationResult,
    identify,
)
from workbench.identification.log_format import LogFormatError, read_log
from workbench.model.rigid_body import THETA_NAMES

__all__ = ["format_table", "main_identify", "register"]

_LOG = logging.getLogger(__name__)


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``identify`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "identify",
        help="identify mass, centre of mass and inertia from a log (CSV, NPZ or MAT)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("log", nargs="?", help="log file (.csv, .npz, .mat) in the documented format")
    p.add_argument(
        "--method", choices=("ls", "rls", "consistent"), default="ls", help="estimator (default ls)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument(
        "--prefilter",
        choices=("elliptic", "butterworth", "none"),
        default=None,
        help="pose prefilter (default: elliptic zero-phase for ls/consistent, causal Butterworth for rls)",
    )
    p.add_argument("--cutoff-hz", type=float, default=DEFAULT_CUTOFF_HZ, help="prefilter cutoff, Hz")
    p.add_argument("--actuation", default=None, help="actuation model TOML for logs with coil currents")
    p.add_argument(
        "--ad-skew",
        action="store_true",
        help="correct the multiplexed A/D timing of the sensor model (coordinates read 0.5..0 ms early)",
    )
    p.add_argument("--study", metavar="OUT", default=None, help="run the Chapter 2 reproduction into OUT")
    p.add_argument("--quick", action="store_true", help="with --study: the shortened study (QUICK=1)")
    p.set_defaults(func=main_identify)
    return p


def format_table(r: IdentificationResult, source: str) -> str:
    """A readable summary of an estimate in the thesis's units."""
    lines = [
        f"Identification of {source} ({r.method}, {r.n_samples} samples)",
        f"  mass            {r.mass:10.5f} kg      +- {r.std_error[0]:.2g}",
        "  centre of mass  "
        + " ".join(f"{x:9.4f}" for x in r.com / CM)
        + " cm   +- "
        + " ".join(f"{x:.2g}" for x in r.com_std_error / CM),
        "  inertia about the flotor origin, g m^2:",
    ]
    for row in r.inertia / G_M2:
        lines.append("      " + " ".join(f"{x:9.4f}" for x in row))
    lines.append(
        "  standard errors: "
        + ", ".join(
            f"{n} {s / (G_M2 if n.startswith('J') else 1):.2g}{' g m^2' if n.startswith('J') else ''}"
            for n, s in zip(THETA_NAMES, r.std_error, strict=True)
            if n.startswith("J")
        )
    )
    lines.append(
        f"  condition number of A^T A: {r.condition_number:.3g} (SI), "
        f"{r.condition_number_scaled:.3g} (scaled)"
    )
    lines.append(f"  least-excited direction: {r.weak_directions[0] if r.weak_directions else '-'}")
    lines.append(
        "  residual RMS: "
        + ", ".join(
            f"{a} {v:.3g}" for a, v in zip(("fx", "fy", "fz", "tx", "ty", "tz"), r.residual_rms, strict=True)
        )
    )
    lines.append(f"  physically consistent: {'yes' if r.physically_consistent else 'NO'}")
    if r.method == "consistent":
        lines.append(
            "  unconstrained least squares was physically consistent: "
            + ("yes" if r.unconstrained_consistent else "no")
        )
    return "\n".join(lines)


def main_identify(args: argparse.Namespace) -> int:
    """Run ``workbench identify``; returns the process exit code (0 ok, 2 bad input or poor excitation)."""
    if args.study is not None:
        from workbench.studies.identification import run_study

        summary = run_study(args.study, quick=args.quick)
        _LOG.info("Chapter 2 reproduction written under %s (%.1f s)", args.study, summary["wall_time_s"])
        sys.stdout.write(f"{args.study}/section.json\n{args.study}/summary.md\n")
        return 0
    if args.quick:
        _LOG.error("identify: --quick applies to --study only")
        sys.stderr.write("error: --quick applies to --study only\n")
        return 2
    if args.log is None:
        _LOG.error("identify: give a LOG file (or --study OUT)")
        return 2
    actuation = None
    try:
        if args.actuation is not None:
            from workbench.model.actuation import load_actuation

            actuation = load_actuation(args.actuation)
        log = read_log(args.log, actuation=actuation)
        age = None
        if args.ad_skew:
            from workbench.model.sensor import SKEW_OFFSETS_S

            age = SKEW_OFFSETS_S
        r = identify(log, args.method, prefilter=args.prefilter, cutoff_hz=args.cutoff_hz, sample_age_s=age)
    except (LogFormatError, IdentificationError, ValueError) as exc:
        _LOG.error("%s", exc)
        sys.stderr.write(f"error: {exc}\n")
        return 2
    if args.json:
        d = r.to_dict()
        d["source"] = str(args.log)
        d["quaternions_renormalised"] = log.n_renormalised
        sys.stdout.write(json.dumps(d, default=lambda o: np.asarray(o).tolist()) + "\n")
    else:
        sys.stdout.write(format_table(r, str(args.log)) + "\n")
        if log.n_renormalised:
            sys.stdout.write(f"  note: {log.n_renormalised} quaternions were renormalised\n")
    return 0
