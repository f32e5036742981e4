"""workbench estimator: design tools for the force/torque estimators (thesis Chapter 3).

workbench estimator gains lays out the torque estimator's orientation gains (kp, kv) with a given
small-angle natural frequency on the flotor's slowest (largest-moment) axis over a damping grid, and for each
pair prints the torque range proved for every torque direction (workbench.estimation.torque_guarantee),
the local boundary (sampled directions), and the noise of the torque estimate and of the corrected angular
velocity under the sensor's attitude noise (linearised 500 Hz update); it recommends the pair with the
largest certified range within a noise cap. The work is done by workbench.estimation.gain_design.

example:
  workbench estimator gains --bandwidth 222
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from workbench.core.errors import EXIT_BAD_INPUT, EXIT_OK, EXIT_UNTRUSTWORTHY

__all__ = ["register"]

#: The thesis's natural frequency with J = 0.9 g m^2 I (kp = 0.16 kg^2 m^4 s^-2): sqrt(kp) / (2 lambda).
DEFAULT_BANDWIDTH_RAD_S = 222.0
#: Bisection resolution on sigma with --quick.
QUICK_SIGMA_RESOLUTION = 0.04
#: SOS solves per level search of one sigma (the certifier's ``steps``): the design needs a validated level
#: containing the fresh starts, not the largest level, and each solve costs seconds.
DEFAULT_CERTIFY_STEPS = 1
MAX_CERTIFY_STEPS = 20

_GAINS_HELP = f"""\
Design the torque estimator's orientation gains for a target bandwidth, with a guarantee and a noise cost.

For each damping ratio zeta of the grid: kp = (2 lambda_max omega_n)^2 (kg^2 m^4 s^-2) and
kv = 2 zeta sqrt(kp) (N m s), lambda_max the largest principal moment of the flotor's inertia about its
centre of mass, so every principal axis has natural frequency >= omega_n = --bandwidth. Columns:

  zeta              damping ratio kv / (2 sqrt(kp)) (every axis)
  kp, kv            the gains
  w_axes            natural frequency of each principal axis, rad/s (smallest moment first)
  decay             slowest decay rate min(-Re s), 1/s (overdamped pairs are slower than omega_n)
  sigma_cert        largest torque fraction |J tau| / (kp/2) with a region of attraction PROVED for every
                    torque direction (exact check) containing every fresh start with attitude error 0 and
                    angular-velocity-estimate error up to --min-w-err; bisection to --sigma-resolution
  T_cert            torque proved in every direction, N m: sigma_cert kp / (2 lambda_max)
  w0_cert           fresh-start angular-velocity error inside that region, rad/s
  sigma_loc, T_loc  local boundary: linearisation stable over sampled directions (numerical evidence)
  tau_noise         steady-state std of the torque estimate (largest axis), N m
  w_noise           steady-state std of the corrected angular velocity (5.93) (largest axis), rad/s
  cap               within the noise cap (both figures <= --noise-cap x the thesis gains')

The thesis gains (models/observers.toml [gains]) are shown on the same flotor at their own frequency.

examples:
  workbench estimator gains
  workbench estimator gains --flotor simulation_flotor --bandwidth 150 --zeta-grid 0.7 1 1.5
  workbench estimator gains --quick --json

exit status:
  {EXIT_OK}  the table was computed (whether or not a pair is recommended)
  {EXIT_BAD_INPUT}  bad input: a missing or malformed flotor, sensor or observer file (named), a bad number
  {EXIT_UNTRUSTWORTHY}  a computation could not be trusted (e.g. the rest state is not a fixed point)
"""


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


def _nonnegative(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return v


def _resolution(text: str) -> float:
    v = _positive(text)
    if v >= 0.5:
        raise argparse.ArgumentTypeError(f"must be below 0.5 (sigma lies in [0, 1)), got {text!r}")
    return v


def _steps(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if not 1 <= v <= MAX_CERTIFY_STEPS:
        raise argparse.ArgumentTypeError(f"must be an integer in [1, {MAX_CERTIFY_STEPS}], got {text!r}")
    return v


def _zetas(text: str) -> list[float]:
    """One grid item: a number or comma-separated numbers (each > 0)."""
    return [_positive(t) for t in text.split(",") if t.strip()] or [_positive(text)]


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _certified_cells(r: Any) -> list[str]:
    """sigma_cert, T_cert, w0_cert: values when certified; ``<s`` when a pair was refused at ``s`` (its own
    range not computed, or nothing accepted), ``-`` when not searched."""
    s = r.search
    if s.status == "certified":
        return [f"{s.sigma:.3f}", f"{r.certified_torque_N_m:.3g}", f"{s.w_err_rad_s:.3g}"]
    if s.failed_at is not None:
        return [f"<{s.failed_at:.3f}", f"<{r.torque_every_direction(s.failed_at):.3g}", "-"]
    return ["-", "-", "-"]


def _row_cells(r: Any, cap_ok: bool | None) -> list[str]:
    n = r.noise
    return [
        f"{r.zeta:.3g}",
        f"{r.kp:.4g}",
        f"{r.kv:.4g}",
        "/".join(f"{w:.0f}" for w in r.axis_omega_rad_s),
        f"{r.slowest_decay_1_s:.0f}",
        *_certified_cells(r),
        f"{r.local_sigma:.3f}",
        f"{r.torque_every_direction(r.local_sigma):.3g}",
        _fmt(None if n is None else n.torque_N_m, ".3g"),
        _fmt(None if n is None else n.omega_rad_s, ".3g"),
        "-" if cap_ok is None else ("yes" if cap_ok else "no"),
    ]


_HEADERS = [
    "zeta",
    "kp (kg^2 m^4 s^-2)",
    "kv (N m s)",
    "w_axes (rad/s)",
    "decay (1/s)",
    "sigma_cert",
    "T_cert (N m)",
    "w0_cert (rad/s)",
    "sigma_loc",
    "T_loc (N m)",
    "tau_noise (N m)",
    "w_noise (rad/s)",
    "cap",
]


def _print_table(design: Any) -> None:
    ref = design.reference
    body = [_row_cells(r, design.within_cap(r)) for r in design.rows]
    marks = ["*" if i == design.recommended else " " for i in range(len(design.rows))]
    if ref is not None:
        body.append(_row_cells(ref, None))
        marks.append("T")
    widths = [max(len(h), *(len(row[k]) for row in body)) for k, h in enumerate(_HEADERS)]
    m = design.moments_kg_m2
    print(f"flotor          {design.flotor}")
    print(
        f"moments         {m[0]:.4g}, {m[1]:.4g}, {m[2]:.4g} kg m^2 (design on the largest; axis spread "
        f"x{m[-1] / m[0]:.3f} in frequency)"
    )
    print(f"bandwidth       {design.bandwidth_rad_s:g} rad/s on the slowest axis")
    if design.certify_mode == "none":
        print("guarantee       certification off (--certify none): sigma_cert not computed")
    else:
        print(
            f"guarantee       proved for every torque direction, region containing fresh starts up to "
            f"{design.min_w_err_rad_s:g} rad/s; sigma to {design.sigma_resolution:g}, pairs certified: "
            f"{design.certify_mode} ({design.certifier})"
        )
    print()
    print("  " + "  ".join(h.rjust(w) for h, w in zip(_HEADERS, widths, strict=True)))
    for mark, row in zip(marks, body, strict=True):
        print(f"{mark} " + "  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)))
    print()
    print("marks: * recommended, T the thesis gains (models/observers.toml [gains]) on this flotor;")
    print(
        "       sigma_cert <s: refused at s (with --certify best: cannot beat the best pair), - not searched"
    )
    print(f"recommendation  {design.reason}")


def _gains(args: argparse.Namespace) -> int:
    from workbench.core.file_checks import check_input_file
    from workbench.core.json_io import dumps
    from workbench.core.resources import models_dir, resolve_model_file
    from workbench.estimation.gain_design import (
        DEFAULT_SIGMA_RESOLUTION,
        DEFAULT_ZETA_GRID,
        QUICK_ZETA_GRID,
        design_gains,
    )
    from workbench.estimation.observer_config import load_observer_config
    from workbench.model.rigid_body import load_flotor
    from workbench.model.sensor import load_sensor_file

    flotor_path = check_input_file(resolve_model_file(args.flotor), suffixes={".toml"}, what="flotor file")
    sensor_path = check_input_file(
        resolve_model_file(args.sensor, "sensors"), suffixes={".toml"}, what="sensor file"
    )
    obs_path = check_input_file(
        Path(args.observers) if args.observers else models_dir() / "observers.toml",
        suffixes={".toml"},
        what="observer configuration",
    )
    flotor = load_flotor(flotor_path)
    sensor = load_sensor_file(sensor_path)
    config = load_observer_config(obs_path)
    if args.zeta_grid:
        zetas: list[float] = sorted({z for item in args.zeta_grid for z in item})
    else:
        zetas = list(QUICK_ZETA_GRID if args.quick else DEFAULT_ZETA_GRID)
    resolution = args.sigma_resolution or (QUICK_SIGMA_RESOLUTION if args.quick else DEFAULT_SIGMA_RESOLUTION)
    design = design_gains(
        flotor,
        args.bandwidth,
        config,
        sensor,
        zeta_grid=zetas,
        noise_cap=args.noise_cap,
        min_w_err_rad_s=args.min_w_err,
        sigma_resolution=resolution,
        certify_mode=args.certify,
        certify_reference=not args.no_reference_certificate,
        certify_options={"steps": args.steps},
    )
    if args.json:
        out = design.as_dict()
        out["files"] = {"flotor": str(flotor_path), "sensor": str(sensor_path), "observers": str(obs_path)}
        print(dumps(out))
    else:
        _print_table(design)
    return EXIT_OK


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``estimator`` subcommand to the ``workbench`` parser."""
    from workbench.cli.entry_point import EXIT_STATUS_HELP
    from workbench.estimation.gain_design import CERTIFY_MODES, DEFAULT_MIN_W_ERR_RAD_S, DEFAULT_NOISE_CAP

    p = subparsers.add_parser(
        "estimator",
        help="force/torque estimator design (orientation gains for a bandwidth)",
        description=__doc__,
        epilog=EXIT_STATUS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="estimator_command", required=True, metavar="ACTION")
    g = sub.add_parser(
        "gains",
        help="orientation gains (kp, kv) for a bandwidth: certified torque range and noise",
        description=_GAINS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    g.add_argument(
        "--flotor",
        default="flotor",
        metavar="FILE",
        help="flotor TOML file or built-in name (default: flotor, models/flotor.toml, Table 2.2)",
    )
    g.add_argument(
        "--bandwidth",
        type=_positive,
        default=DEFAULT_BANDWIDTH_RAD_S,
        metavar="RAD_PER_S",
        help=f"natural frequency of the slowest axis, rad/s (default {DEFAULT_BANDWIDTH_RAD_S:g})",
    )
    g.add_argument(
        "--zeta-grid",
        type=_zetas,
        nargs="+",
        metavar="ZETA",
        help="damping ratios (numbers > 0, space- or comma-separated; default 0.3 .. 3, 11 values)",
    )
    g.add_argument(
        "--noise-cap",
        type=_positive,
        default=DEFAULT_NOISE_CAP,
        metavar="FACTOR",
        help=f"recommend only pairs at most FACTOR x the thesis gains' noise (default {DEFAULT_NOISE_CAP:g})",
    )
    g.add_argument(
        "--min-w-err",
        type=_nonnegative,
        default=DEFAULT_MIN_W_ERR_RAD_S,
        metavar="RAD_PER_S",
        help="fresh-start angular-velocity-estimate error a certified region must contain, rad/s "
        f"(default {DEFAULT_MIN_W_ERR_RAD_S:g})",
    )
    g.add_argument(
        "--sigma-resolution",
        type=_resolution,
        default=None,
        metavar="DSIGMA",
        help="bisection resolution on the torque fraction (default 0.01; 0.04 with --quick)",
    )
    g.add_argument(
        "--sensor",
        default="thesis",
        metavar="FILE",
        help="sensor TOML file or built-in name in models/sensors (default: thesis)",
    )
    g.add_argument(
        "--observers", metavar="FILE", help="observer configuration (default models/observers.toml)"
    )
    g.add_argument(
        "--certify",
        choices=CERTIFY_MODES,
        default="best",
        help="which pairs get the certified-sigma bisection (SOS, about 10 s per sigma tried): best (what "
        "the recommendation needs: pairs within the cap, each tried just above the best so far; default), "
        "all, or none (local boundary and noise only, seconds)",
    )
    g.add_argument(
        "--steps",
        type=_steps,
        default=DEFAULT_CERTIFY_STEPS,
        metavar="N",
        help=f"SOS solves per level search of one sigma (default {DEFAULT_CERTIFY_STEPS}: a level is needed, "
        "not the largest)",
    )
    g.add_argument(
        "--no-reference-certificate",
        action="store_true",
        help="do not certify the thesis gains' row (saves its bisection)",
    )
    g.add_argument("--quick", action="store_true", help="coarse grid: 4 damping ratios, sigma to 0.04")
    g.add_argument("--json", action="store_true", help="print the design as JSON")
    g.set_defaults(func=_gains)
