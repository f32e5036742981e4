"""The RCC study (thesis Chapter 6): exactness, the three demonstrations, stiffness and distance limits.

:func:`run_study` runs everything and writes the figures, ``rcc_study.json``, ``rcc_study.md`` and the report
section; :func:`main` is ``python -m workbench.studies.rcc OUT_DIR [--quick | --full]``.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from workbench.control import LoopBuilder
from workbench.core.resources import describe_path
from workbench.core.units import CM
from workbench.model.sensor import load_sensor_file
from workbench.report.markdown import section_markdown
from workbench.report.section import Block, Section, input_hashes, write_section
from workbench.studies.rcc.closed_loop_exactness import exactness
from workbench.studies.rcc.demonstrations import demo_fig626, demo_fig627, demo_fig628
from workbench.studies.rcc.figures import fig626, fig627, fig628, stability_chart
from workbench.studies.rcc.limits import (
    equal_noise_stiffness,
    gains_params,
    max_stable_stiffness,
    noise_current_rms,
    saturated_shaking,
    simulate_stiffness,
)
from workbench.studies.rcc.section import (
    coil_limit_A,
    format_limit,
    study_blocks,
    study_claims,
    study_summary,
)
from workbench.studies.rcc.settings import (
    ATTITUDE_STIFFNESS,
    LOST_ERROR_M,
    MODEL_ERROR,
    MODEL_ERROR_TITLE,
    MODELS,
    NOISE_REFERENCE_K,
    SATURATION_K,
    SENSOR_16BIT,
    SENSOR_FILE,
    SHAKING,
    STUDY_SOURCES,
    THESIS,
    ZETA,
    model_error_flotor,
    study_config,
    study_sensor,
    study_setup,
)

log = logging.getLogger(__name__)

__all__ = [
    "main",
    "run_study",
]


def run_study(out_dir: str | Path, quick: bool = False, full: bool = False) -> dict[str, Any]:
    """Run everything; write figures, ``rcc_study.json``, ``rcc_study.md`` and ``section.json``."""
    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plant, obs, limits = study_setup()
    r: dict[str, Any] = {"quick": quick, "full": full}
    r["exactness"] = exactness(n=5 if quick else 20)
    dur = 2.5 if quick else 4.0
    r["fig6_26"], d626 = demo_fig626(dur)
    r["fig6_27"], d627 = demo_fig627(dur)
    r["fig6_28_29"], d628 = demo_fig628(5.0)
    fig626(out / "fig6_26.png", d626)
    fig627(out / "fig6_27.png", d627)
    fig628(out / "fig6_28_29.png", d628)
    log.info("demonstrations done (%.0f s)", time.perf_counter() - t_start)

    dists_cm: list[float]
    sources: tuple[str, ...]
    if quick:
        dists_cm, sources, rel = [0, 10, 20], ("differentiated", "output_corrected"), 0.05
    elif full:
        dists_cm, sources, rel = [0, 2, 5, 7.5, 10, 12.5, 15, 20, 25, 30], STUDY_SOURCES, 0.01
    else:
        dists_cm, sources, rel = [0, 5, 10, 15, 20, 30], STUDY_SOURCES, 0.02
    dists = np.array(dists_cm, dtype=float) * CM
    wrong = model_error_flotor(plant)
    charts: dict[str, dict[str, dict[str, list[float]]]] = {"exact model": {}, MODEL_ERROR_TITLE: {}}
    builders: dict[tuple[str, str], LoopBuilder] = {}
    for title, model in (("exact model", plant), (MODEL_ERROR_TITLE, wrong)):
        for src in sources:
            cfg = study_config(
                "sweep", model, [0, 0, 0], [1000] * 3, [ATTITUDE_STIFFNESS] * 3, src, obs, limits, plant=plant
            )
            lb = LoopBuilder(cfg)
            builders[(title, src)] = lb
            charts[title][src] = max_stable_stiffness(cfg, dists, rel=rel, builder=lb)
            log.info("%s %s: %s", title, src, charts[title][src]["stable_N_m"])
    r["charts"] = charts
    log.info("linear limits done (%.0f s)", time.perf_counter() - t_start)

    # Equal-noise stiffness: the differentiated source's noise current at NOISE_REFERENCE_K is the budget.
    eq: dict[str, Any] = {"rms_ref_mA": {}, "rms_8000_mA": {}, "N_m": {}}
    z = np.zeros(3)
    lbd = builders[("exact model", "differentiated")]
    budget = float(noise_current_rms(lbd, lbd.cfg, z, NOISE_REFERENCE_K).max())
    eq["budget_A"] = budget
    for src in sources:
        lb = builders[("exact model", src)]
        kmax = charts["exact model"][src]["stable_N_m"][0]
        eq["rms_ref_mA"][src] = 1e3 * float(noise_current_rms(lb, lb.cfg, z, NOISE_REFERENCE_K).max())
        eq["rms_8000_mA"][src] = (
            1e3 * float(noise_current_rms(lb, lb.cfg, z, SATURATION_K).max())
            if kmax > SATURATION_K
            else float("nan")
        )
        eq["N_m"][src] = equal_noise_stiffness(lb, lb.cfg, budget * (1 + 1e-9), kmax, rel=rel)
    r["equal_noise"] = eq

    # Model error: the equilibrium near hover (the observers absorb the constant "environment" of the error).
    me: dict[str, Any] = {}
    for src in sources:
        lb = builders[(MODEL_ERROR_TITLE, src)]
        prm = gains_params(lb.cfg, z, NOISE_REFERENCE_K)
        lin = lb.linearise(prm)
        sig = lb.signals_at(lin, prm)
        me[src] = {
            "velocity_mm_s": 1e3 * float(np.linalg.norm(sig["velocity"])),
            "offset_mm": 1e3 * float(sig["remote_centre_error"][2]),
            "limit_N_m": charts[MODEL_ERROR_TITLE][src]["stable_N_m"][0],
        }
    r["model_error_equilibrium"] = me

    conf: list[dict[str, Any]] = []
    for src in sources:
        ks = charts["exact model"][src]["stable_N_m"][0]
        if not np.isfinite(ks):
            continue
        cfg = study_config("confirm", plant, [0, 0, 0], [ks] * 3, [ATTITUDE_STIFFNESS] * 3, src, obs, limits)
        for factor in (0.8, 1.25):
            s = simulate_stiffness(cfg, factor * ks, duration=0.6 if quick else 1.0)
            conf.append({"source": src, "factor": factor, "limit_N_m": ks, **s})
    r["simulation_confirmation"] = conf
    log.info("simulation confirmation done (%.0f s)", time.perf_counter() - t_start)

    sat_d: list[float] = (
        [0, 10, 20, 30]
        if quick
        else ([0, 2.5, 5, 7.5, 10, 12.5, 15, 17.5, 20, 25, 30] if full else [0, 5, 7.5, 10, 12.5, 15, 20, 30])
    )

    def limit(ds: list[float], rows: list[dict[str, Any]]) -> float:
        # Largest distance below the first lost one (NaN when none is lost).
        lost = [d for d, x in zip(ds, rows, strict=True) if x["lost"]]
        kept = [d for d in ds if not lost or d < min(lost)]
        return float(max(kept)) if lost and kept else (float("nan") if not lost else 0.0)

    sat: dict[str, Any] = {"distance_cm": sat_d, "runs": {}, "limit_cm": {}}
    sat_z: list[float] = [0, 10, 15, 20] if not quick else [0, 20]
    sat["z"] = {"distance_cm": sat_z, "runs": {}, "limit_cm": {}}
    for src in sources:
        for key, ds, axis in ((None, sat_d, 0), ("z", sat_z, 2)):
            rows = []
            for d in ds:
                r_cm = np.zeros(3)
                r_cm[axis] = d
                cfg = study_config(
                    "sat", plant, r_cm, [SATURATION_K] * 3, [ATTITUDE_STIFFNESS] * 3, src, obs, limits
                )
                rows.append(saturated_shaking(cfg))
            tgt = sat if key is None else sat[key]
            tgt["runs"][src] = rows
            tgt["limit_cm"][src] = limit(ds, rows)
    r["saturation"] = sat

    # Lever-arm noise: the remote-centre estimate p + R r_R carries attitude noise x |r_R| into the
    # position loop. RMS of the largest coil current at SATURATION_K against the distance, two sensors.
    lever: dict[str, Any] = {"distance_cm": dists_cm, "sensors": {}}
    for sname, sn in (("thesis", study_sensor()), ("quantised_16bit", load_sensor_file(SENSOR_16BIT))):
        per: dict[str, list[float]] = {}
        for src in sources:
            lb = builders[("exact model", src)]
            if not charts["exact model"][src]["stable_N_m"][0] > SATURATION_K:
                continue
            c = replace(
                lb.cfg,
                position_noise_m=sn.position_noise_m,
                attitude_noise_rad=sn.attitude_noise_rad,
                position_quantum_m=sn.position_quantum_m,
                attitude_quantum_rad=sn.attitude_quantum_rad,
            )
            per[src] = [
                1e3 * float(noise_current_rms(lb, c, d * np.array([1.0, 0, 0]), SATURATION_K).max())
                for d in dists
            ]
        lever["sensors"][sname] = per
    r["lever_arm_noise_mA"] = lever
    stability_chart(out / "stability_chart.png", charts, sat)
    log.info("saturation test done (%.0f s)", time.perf_counter() - t_start)

    findings = []
    ex = charts["exact model"]
    if "differentiated" in ex and "output_corrected" in ex:
        a, b = ex["differentiated"]["stable_N_m"][0], ex["output_corrected"]["stable_N_m"][0]
        findings.append(
            f"stability limit at the origin: differentiated {format_limit(a)} N/m, output-corrected observer "
            f"{format_limit(b)} N/m (ratio {b / a:.2f}; thesis: about 2x)"
        )
    findings.append(
        "with the exact model the observer error dynamics separate from the loop (linear analysis), so the "
        "observer sources' stability limit is that of true velocities delayed; the observers' advantage "
        "at equal noise is in the equal-noise table"
    )
    findings.append(
        f"{MODEL_ERROR_TITLE}: every source has an equilibrium near hover; the uncorrected "
        "observer's velocity is biased there (its position error carries the constant model-error force), "
        "the corrected velocities are zero, and the stability limits barely move"
    )
    above = [c for c in conf if float(c["factor"]) > 1]
    below = [c for c in conf if float(c["factor"]) < 1]
    findings.append(
        f"simulation (thesis sensor incl. A/D skew) confirms the linear limits: "
        f"{sum(bool(c['grew']) for c in above)} of {len(above)} runs above the limit "
        f"({_factors(above)}) grew, {sum(not c['grew'] for c in below)} of {len(below)} below it "
        f"({_factors(below)}) stayed bounded"
    )
    findings.append(
        "distance: linearised limits do not depend on the remote centre; with saturated coils under "
        "shaking the largest distance not lost is "
        + ", ".join(
            f"{s} {format_limit(v, 'g')} cm"
            if np.isfinite(v)
            else f"{s} none lost up to {max(sat['distance_cm']):g} cm"
            for s, v in sat["limit_cm"].items()
        )
    )
    lv = r["lever_arm_noise_mA"]["sensors"]
    if "differentiated" in lv.get("quantised_16bit", {}):
        v = lv["quantised_16bit"]["differentiated"]
        findings.append(
            f"lever-arm noise (16-bit sensor, differentiated, {SATURATION_K:.0f} N/m): RMS coil current "
            f"{v[0]:.3g} mA at the origin, {v[-1]:.3g} mA at {dists_cm[-1]:g} cm, against the "
            f"{coil_limit_A():g} A coil limit"
        )
    r["findings"] = findings
    r["thesis"] = THESIS
    r["rules"] = {
        "damping_ratio": ZETA,
        "attitude_stiffness_Nm_rad": ATTITUDE_STIFFNESS,
        "delay_samples": 1,
        "rate_hz": 500.0,
        "model_error": MODEL_ERROR,
        "sensor": describe_path(SENSOR_FILE),
        "noise_reference_K_N_m": NOISE_REFERENCE_K,
        "bisection_rel": rel,
        "saturation": {"K_N_m": SATURATION_K, "shaking_rms": SHAKING, "lost_error_m": LOST_ERROR_M},
    }
    wall = time.perf_counter() - t_start
    r["wall_time_s"] = wall
    claims = study_claims(r)
    blocks = study_blocks(r)
    blocks.append(Block("text", f"Wall time of this stage: {wall:.1f} s{' (quick)' if quick else ''}."))
    r["claims"] = [c.__dict__ for c in claims]
    flag = " --quick" if quick else (" --full" if full else "")
    section = Section(
        key="rcc",
        title="Remote centre of compliance control (Chapter 6)",
        command=f"python -m workbench.studies.rcc OUT{flag}",  # OUT: the build path is not part of the result
        inputs=input_hashes(
            (MODELS / "flotor.toml", MODELS / "observers.toml", MODELS / "actuation.toml", SENSOR_FILE)
        ),
        blocks=tuple(blocks),
        claims=claims,
        quick=quick,
        summary=study_summary(r),
    )
    (out / "rcc_study.json").write_text(json.dumps(r, indent=1, default=float))
    (out / "rcc_study.md").write_text(section_markdown(section, heading="RCC study (thesis Chapter 6)"))
    write_section(out, section)
    log.info("rcc study written to %s (%.0f s)", out, wall)
    return r


def _factors(runs: list[dict[str, Any]]) -> str:
    """The distinct factors (of the linear limit) of confirmation runs, as ``0.8x, ...``."""
    return ", ".join(f"{f:g}x" for f in sorted({float(c["factor"]) for c in runs}))


def main(argv: list[str] | None = None) -> int:
    """``python -m workbench.studies.rcc OUT_DIR [--quick | --full]``."""
    p = argparse.ArgumentParser(prog="python -m workbench.studies.rcc", description=__doc__.splitlines()[0])
    p.add_argument("out_dir")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="two velocity sources, three distances, short runs")
    g.add_argument("--full", action="store_true", help="finer distance sweep and bisection")
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    run_study(a.out_dir, quick=a.quick, full=a.full)
    return 0
