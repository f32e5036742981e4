"""The estimator study: thesis Figs 3.12-3.14, 5.22, 5.24, the parameter-error study (3.4) and one table.

:func:`run_study` runs everything and writes the figures, ``estimator_table.json``, ``estimator_table.md``
and the report section; :func:`main` is ``python -m workbench.studies.estimators OUT_DIR [--quick]``.
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from workbench.core.json_io import dumps
from workbench.estimation.observers import ObserverGains
from workbench.report.section import write_section
from workbench.studies.estimators.analysis import error_system_analysis, parameter_error, torque_range
from workbench.studies.estimators.claims import study_claims, velocity_limits
from workbench.studies.estimators.contact_band_design import design_scan, seed_study
from workbench.studies.estimators.figures import (
    fig_bode,
    fig_impulse_step,
    fig_large_error,
    fig_parameter_error,
    fig_velocity,
    fig_velocity_errors,
)
from workbench.studies.estimators.runs import load_context
from workbench.studies.estimators.scores import acceptance, score_table
from workbench.studies.estimators.section import estimator_table_markdown, study_section

log = logging.getLogger(__name__)

__all__ = [
    "main",
    "run_study",
]


def _task(ctx: Mapping[str, Any]) -> dict[str, float]:
    """What the hand-shaking scenario declares (RMS per axis, band, contact interval in s) and the
    uncorrected observer's bias per newton of contact force, kv / (m kp) ((3.27) through (5.92))."""
    (hs,) = [e for e in ctx["scenarios"]["hand_shaking"].environment if hasattr(e, "f_high_hz")]
    g = ctx["cfg"].gains
    return {
        "force_rms_N": float(hs.rms[0]),
        "torque_rms_N_m": float(hs.rms[3]),
        "f_low_hz": float(hs.f_low_hz),
        "f_high_hz": float(hs.f_high_hz),
        "start_s": float(hs.start_s),
        "stop_s": float(hs.stop_s),
        "bias_m_s_per_N": g.kv_force / (ctx["flotor"].mass * g.kp_force),
    }


def run_study(out_dir: str | Path, quick: bool = False) -> dict[str, Any]:
    """Run the whole study; write figures, ``estimator_table.json``, ``estimator_table.md`` and
    ``section.json`` (report key ``estimators``) to ``out_dir``.

    ``quick`` drops the second sensor column, the Kalman and zero-order-hold rows and two parameter-error
    cases. Returns the result dictionary (also in the JSON).
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ctx = load_context(quick)
    tabs = {label: score_table(ctx, label) for label in ctx["labels"]}
    main_tab = tabs[ctx["main"]]
    analysis = error_system_analysis(ctx)
    figs = [
        (fig_impulse_step(ctx, out, "force"), "Fig 3.12: force impulse (x) and step (y), thesis sensor"),
        (fig_impulse_step(ctx, out, "torque"), "Fig 3.13: torque impulse (x) and step (y), thesis sensor"),
    ]
    name, large = fig_large_error(ctx, out)
    figs.append((name, "Fig 3.14: torque estimator from a 140 deg initial observer error"))
    figs += [
        (
            fig_velocity(ctx, main_tab["runs"], out, angular=True),
            "Fig 5.22: output-corrected angular velocity (5.93) under hand shaking",
        ),
        (
            fig_velocity(ctx, main_tab["runs"], out, angular=False),
            "Fig 5.24: input-corrected velocity (5.2), designed second observer, under hand shaking",
        ),
        (
            fig_velocity_errors(ctx, main_tab["runs"], out),
            "Velocity errors under hand shaking: the thesis's corrections and the contact-band observer",
        ),
        (fig_bode(analysis, out), "Force estimator frequency response kp/(m s^2 + kv s + kp), thesis gains"),
    ]
    perr = parameter_error(ctx, quick)
    figs.append((fig_parameter_error(perr, out), "Parameter-error study (Section 3.4)"))
    cfg = ctx["cfg"]

    def gains(g: ObserverGains) -> tuple[float, float, float, float]:
        return (g.kp_force, g.kv_force, g.kp_torque, g.kv_torque)

    result: dict[str, Any] = {
        "main": ctx["main"],
        "table": main_tab["rows"],
        "tables_by_sensor": {lb: t["rows"] for lb, t in tabs.items()},
        "acceptance": {lb: acceptance(t["rows"]) for lb, t in tabs.items()},
        "analysis": analysis,
        "parameter_error": perr,
        "large_error": large,
        "torque_range": torque_range(ctx),
        "figures": [f for f, _ in figs],
        "figure_captions": figs,
        "sensor_models": {
            lb: {
                "position_noise_m": sm.position_noise_m,
                "attitude_noise_rad": sm.attitude_noise_rad,
                "position_quantum_m": sm.position_quantum_m,
                "attitude_quantum_rad": sm.attitude_quantum_rad,
                "ad_skew": sm.ad_skew,
            }
            for lb, sm in ctx["sensors"].items()
        },
        "config": {
            "gains": gains(cfg.gains),
            "second": gains(cfg.second_gains),
            "tuned": gains(ctx["tuned"]),
            "task": _task(ctx),
            "mass_kg": ctx["flotor"].mass,
            "contact_band": {
                "order": ctx["contact_band"].order,
                "cutoff_hz": ctx["contact_band"].cutoff_hz,
                "force_rms_N": ctx["contact_band"].force_rms_N,
                "torque_rms_N_m": ctx["contact_band"].torque_rms_N_m,
                "force_walk_N_per_sqrt_s": ctx["contact_band"].force_walk_N_per_sqrt_s,
                "torque_walk_N_m_per_sqrt_s": ctx["contact_band"].torque_walk_N_m_per_sqrt_s,
                "linear_gain": ctx["contact_band_designs"][ctx["main"]].linear.K.tolist(),
                "angular_gain": ctx["contact_band_designs"][ctx["main"]].angular.K.tolist(),
            },
        },
        "seeds": None if quick else seed_study(ctx),
        "design_scan": [] if quick else design_scan(ctx),
        "quick": quick,
    }
    result["limits"] = velocity_limits(result)
    result["claims"] = study_claims(result)
    elapsed = time.perf_counter() - t0
    result["elapsed_s"] = elapsed
    result_json = {k: v for k, v in result.items() if k not in ("claims", "figure_captions")}
    result_json["claims"] = [c.__dict__ for c in result["claims"]]
    result_json["analysis"] = {k: v for k, v in analysis.items() if k != "force_bode"}
    (out / "estimator_table.json").write_text(dumps(result_json))
    (out / "estimator_table.md").write_text(estimator_table_markdown(result))
    write_section(out, study_section(result, out, quick, elapsed))
    log.info("estimator study written to %s in %.1f s", out, elapsed)
    return result


def main(argv: list[str] | None = None) -> int:
    """CLI: ``python -m workbench.studies.estimators OUT_DIR [--quick]``."""
    ap = argparse.ArgumentParser(
        prog="python -m workbench.studies.estimators", description=__doc__.split("\n")[0]
    )
    ap.add_argument("out_dir")
    ap.add_argument("--quick", action="store_true", help="thesis sensor only, fewer rows and cases (~20 s)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    run_study(args.out_dir, quick=args.quick)
    return 0
