"""The identification study (thesis Chapter 2): :func:`run_study`, run by ``workbench identify --study
OUT [--quick]``, writes the report section, the identified models, the logs and the summaries.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from workbench.core.model_files import read_toml
from workbench.core.units import G_M2
from workbench.identification import BUTTERWORTH_ORDER, DEFAULT_CUTOFF_HZ, ELLIPTIC_ORDER, FORGETTING_FACTOR
from workbench.identification.log_format import write_log
from workbench.model.sensor import SKEW_OFFSETS_S
from workbench.report.markdown import section_markdown
from workbench.studies.identification.claims import study_claims
from workbench.studies.identification.configuration import (
    ConfigurationStudy,
    ablation,
    errors,
    meets_acceptance,
    rls_repeatability,
    rls_vs_ls,
    run_configuration,
    seed_spread,
)
from workbench.studies.identification.excitation_design import design_thesis_excitation
from workbench.studies.identification.figures import figure_blocks
from workbench.studies.identification.noise_bias import noise_bias_study
from workbench.studies.identification.reference import load_table_2_8
from workbench.studies.identification.runs import sample_age, with_plant
from workbench.studies.identification.settings import (
    ABLATION_CONFIGURATION,
    ACCEPTANCE,
    CONFIGURATION_ORDER,
    DEFAULT_ACTUATION,
    DEFAULT_CONFIGURATIONS,
    DEFAULT_FLOTOR,
    DEFAULT_SCENARIO,
    DEFAULT_TABLE_2_8,
    EXCITATION_BAND_HZ,
    MOTION_LIMITS,
    PEAK_SKIP_S,
    PILOT_DURATION_S,
    QUICK_NOISE_S,
    RLS_REPEAT_RUNS,
    SEED_SPREAD_RUNS,
)
from workbench.studies.identification.tables import (
    ACCEPTANCE_COLUMNS,
    CONFIGURATION_TABLES_NOTE,
    acceptance_rows,
    configuration_block,
    excitation_rows,
    noise_bias_blocks,
)

_LOG = logging.getLogger(__name__)

__all__ = [
    "run_study",
]


def _write_model(path: Path, s: ConfigurationStudy) -> None:
    best = s.ls if s.ls.physically_consistent else s.consistent
    params = best.params(name=f"{s.name} (identified, {best.method})")
    path.write_text(
        f"# Identified from a simulated 14 s identification log ({best.method}); true plant: {s.name}.\n"
        f"# Written by workbench.studies.identification; not a source file.\n" + params.to_toml()
    )


def _acceptance_words() -> str:
    """The acceptance criteria of :data:`ACCEPTANCE` in words (mass, centre of mass, inertia, RLS)."""
    a = ACCEPTANCE
    return (
        f"mass within {100 * a['mass_rel']:g} %, centre of mass within {1e3 * a['com_m']:g} mm, every "
        f"inertia entry within {100 * a['inertia_rel']:g} % of its magnitude plus "
        f"{a['inertia_abs'] / G_M2:g} g m^2, RLS within {100 * a['rls_rel']:g} % of LS"
    )


def _summary(
    studies: Sequence[ConfigurationStudy], n_meet: int, bias: dict[str, Any], repeat: dict[str, Any]
) -> str:
    """The section's key result: the acceptance over the configurations with the worst LS errors, the RLS
    repeatability and the shrinkage from unfiltered positions against Table 2.8 (all from the runs)."""
    errs = [errors(s.ls, s.truth) for s in studies]
    meas, target = bias["measured_unfiltered"], bias["target_table_2_8"]
    return "\n".join(
        (
            f"{n_meet} of {len(studies)} configurations (Tables 2.2-2.7, simulated with the thesis's noise) "
            "meet every acceptance criterion; worst LS errors: mass "
            f"{100 * max(e['mass_rel'] for e in errs):.2f} %, centre of mass "
            f"{1e3 * max(e['com_m'] for e in errs):.2f} mm, inertia "
            f"{100 * max(e['inertia_worst_fraction_of_bound'] for e in errs):.0f} % of its bound.",
            f"RLS (forgetting factor {FORGETTING_FACTOR:g}) repeats to within "
            f"{100 * repeat['max_deviation']:.3f} % over {len(repeat['seeds'])} noise seeds.",
            "Unfiltered positions shrink the estimates (2.21): mass ratio "
            f"{meas['mass_ratio']:.3f}, trace of the inertia {meas['trace_ratio']:.3f} (Table 2.8: "
            f"{target['mass_ratio']:.3f}, {target['trace_ratio']:.3f}).",
        )
    )


def _experiment_text(
    scn: Any, pilot_s: float, actuation: Any, n_meet: int, n_meet_c: int, n_total: int
) -> str:
    """The section's opening text: the set-up, the estimators, the five steps of the experiment that
    differ from the thesis's, and the result; every figure from the scenario and the settings."""
    sen = scn.sensor
    exc = scn.excitation
    lp_hz = f" at {exc.cutoff_hz:g} Hz" if exc is not None else ""
    mm, mrad = 1e3 * MOTION_LIMITS[0], 1e3 * MOTION_LIMITS[1]
    amps = float(np.max(actuation.current_limits))
    skew_ms = 1e3 * max(SKEW_OFFSETS_S)
    paragraphs = (
        "Each configuration of Tables 2.2-2.7 is the true plant of a simulated identification experiment "
        f"({scn.duration_s:g} s at {scn.rate_hz:g} Hz, PID hover) with the thesis's noise level: white "
        f"sensor noise {sen.position_noise_m * 1e6:.2f} um and {sen.attitude_noise_rad * 1e6:.2f} urad per "
        "axis, calibrated so that unfiltered identification reproduces Table 2.8, and the multiplexed A/D "
        f"skew of Section 2.4.2 (coordinates read {skew_ms:g} ms to 0 ms before the sample instant).",
        "Estimators, as in the thesis:\n"
        f"- LS after an order-{ELLIPTIC_ORDER} elliptic prefilter at {DEFAULT_CUTOFF_HZ:g} Hz run forwards "
        "and backwards;\n"
        f"- RLS with forgetting factor {FORGETTING_FACTOR:g} after a causal order-{BUTTERWORTH_ORDER} "
        f"Butterworth at {DEFAULT_CUTOFF_HZ:g} Hz;\n"
        "- LS constrained to a physically consistent body (Wensing, Kim, Slotine 2017).",
        "The experiment, as the rig could run it, differs from the thesis's in five steps.",
        f"(1) Band. The pseudo-random binary wrench is band-passed to {EXCITATION_BAND_HZ[0]:g}-"
        f"{EXCITATION_BAND_HZ[1]:g} Hz instead of low-passed{lp_hz}. The thesis's {DEFAULT_CUTOFF_HZ:g} Hz "
        "cutoff marks where its signal met the noise (Figs 2.8, 2.9). Above the closed loop's bandwidth the "
        f"body moves like a free mass, so the accelerations within the {mm:g} mm / {mrad:g} mrad of Section "
        "2.4.1 are tens of times larger, and the noise bias (2.21) and scatter correspondingly smaller.",
        "(2) Levels. The six channel levels maximise their log-volume with the peak displacement "
        f"({mm:g} mm), angle ({mrad:g} mrad) and coil current ({amps:g} A, the chosen coil layout of "
        "models/actuation.toml) within their limits less what the sensor noise causes by itself. They come "
        "from the closed loop's impulse responses, measured by short trial runs.",
        f"(3) Force point. A pilot run of {pilot_s:g} s with the force at the origin gives the centre of "
        f"mass, and the {scn.duration_s:g} s run applies the excitation force there, so it translates the "
        "body instead of turning it.",
        "(4) Timing. The identification resamples each pose coordinate at the sample instant from the known "
        "A/D conversion timing; the estimators are unchanged. Without this the "
        f"{skew_ms:g} ms skew biases the heavy configurations' centre of mass by millimetres (see the column "
        "'without timing correction').",
        "Two choices change nothing. Identifying the added part against the base flotor's estimate: with "
        "the base's wrench subtracted the regression has the same regressor and gives exactly the difference "
        "of the two estimates. The PID's gravity feedforward uses each plant, which starts the runs in "
        "equilibrium as the rig's integrators would before logging.",
        "(5) Equations about the centre of mass. The same log is also identified with the Newton-Euler "
        "equations written about the pilot's centre of mass instead of the origin: the same regressor "
        "(2.10) about another body point, the same prefilters and estimators, the parameters mapped back to "
        "the origin by the parallel-axis theorem. Least squares then weighs the equations differently: the "
        "torque rows no longer carry m (c - o_F) x a, through which the differentiated position noise "
        "enters the torque equations of a body whose centre of mass is centimetres from the origin.",
        f"Result: {n_meet} of {n_total} configurations meet every acceptance criterion "
        f"({_acceptance_words()}) with the equations about the origin as in the thesis, {n_meet_c} of "
        f"{n_total} with them about the pilot's centre of mass.",
    )
    return "\n\n".join(paragraphs)


def run_study(
    out_dir: str | Path,
    scenario_path: str | Path = DEFAULT_SCENARIO,
    configurations_dir: str | Path = DEFAULT_CONFIGURATIONS,
    names: Sequence[str] = CONFIGURATION_ORDER,
    *,
    quick: bool = False,
    actuation_path: str | Path = DEFAULT_ACTUATION,
    table_2_8_path: str | Path = DEFAULT_TABLE_2_8,
) -> dict[str, Any]:
    """Run the Chapter 2 reproduction and write its report section, models and summary under ``out_dir``.

    Writes ``section.json`` (key ``identification``, :func:`workbench.report.section.write_section`) with
    its figures, ``<name>.toml`` (identified model per configuration), ``<name>.npz`` (the identification
    log, in the documented format of :mod:`workbench.identification.log_format`), ``summary.md`` and
    ``summary.json``. Returns the JSON summary.

    ``quick`` (``make report QUICK=1``; the section is marked quick): the noise-only trial run that sets
    the design's margins lasts :data:`QUICK_NOISE_S` instead of the full 14 s, two noise seeds for the RLS
    repeatability instead of :data:`RLS_REPEAT_RUNS`, two noise replicas for (2.21) instead of four, no
    step-by-step study of the design and no repeats with other noise seeds (:data:`SEED_SPREAD_RUNS`);
    every configuration still gets its pilot and its full 14 s identification run.
    """
    from workbench.model.actuation import load_actuation
    from workbench.model.composite_body import load_configuration
    from workbench.report.section import Block, Section, input_hashes, write_section
    from workbench.simulation.simulate import load_scenario

    t_start = time.perf_counter()
    names = tuple(names)
    if not names or names[0] != "flotor_alone":
        raise ValueError(f"run_study: the first configuration must be flotor_alone (the base), got {names!r}")
    ctrl = read_toml(scenario_path).get("controller", {})
    if ctrl != {"type": "pid"}:
        raise ValueError(
            f'{scenario_path}: [controller] must be exactly type = "pid" (the study rebuilds the default PID '
            f"for each configuration's plant), got {ctrl!r}"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scn = load_scenario(scenario_path)
    actuation = load_actuation(actuation_path)
    t28 = load_table_2_8(table_2_8_path)
    pilot_s = PILOT_DURATION_S
    noise_s = QUICK_NOISE_S if quick else None
    cfgs = [load_configuration(Path(configurations_dir) / f"{n}.toml") for n in names]
    t22 = cfgs[0].base

    studies: list[ConfigurationStudy] = []
    for name, cfg in zip(names, cfgs, strict=True):
        s = run_configuration(
            scn,
            cfg.total,
            name,
            cfg.thesis,
            actuation=actuation,
            pilot_s=pilot_s,
            history=name in ("flotor_alone", ABLATION_CONFIGURATION),
            noise_s=noise_s,
        )
        _LOG.info("%s: LS errors %s, RLS vs LS %s", name, errors(s.ls, s.truth), rls_vs_ls(s.rls, s.ls))
        studies.append(s)
        _write_model(out / f"{name}.toml", s)
        if s.log is not None:
            write_log(out / f"{name}.npz", s.log)

    bias = noise_bias_study(
        design_thesis_excitation(with_plant(scn, cfgs[0].total, names[0])), replicas=2 if quick else 4
    )
    bias_blocks, bias_dict = noise_bias_blocks(bias, t28, t22, studies[0])
    base_scn = with_plant(scn, studies[0].truth, names[0])
    repeat = rls_repeatability(
        dataclasses.replace(base_scn, excitation=studies[0].excitation),
        [scn.seed + 100 + k for k in range(2 if quick else RLS_REPEAT_RUNS)],
        sample_age(scn),
    )
    spread: dict[str, dict[str, Any]] = {}
    if not quick:
        for s in studies:
            spread[s.name] = seed_spread(scn, s, [scn.seed + 200 + k for k in range(SEED_SPREAD_RUNS)])
    abl: list[dict[str, Any]] = []
    if not quick and ABLATION_CONFIGURATION in names:
        k = names.index(ABLATION_CONFIGURATION)
        abl = ablation(scn, cfgs[k].total, ABLATION_CONFIGURATION, studies[k], actuation)

    sen = scn.sensor
    n_meet = sum(meets_acceptance(s) for s in studies)
    n_meet_c = sum(meets_acceptance(s, at_pilot=True) for s in studies)
    blocks: list[Any] = []
    if quick:
        blocks.append(
            Block(
                "text",
                "QUICK RUN (make report QUICK=1): the noise-only trial run that sets the design's margins "
                f"lasts {QUICK_NOISE_S:g} s instead of {scn.duration_s:g} s, RLS repeatability over 2 noise "
                f"seeds instead of {RLS_REPEAT_RUNS}, 2 noise replicas for (2.21) instead of 4, no "
                "step-by-step study of the design and no repeats with other noise seeds. Every "
                f"configuration still has its pilot and its full {scn.duration_s:g} s identification run.",
            )
        )
    blocks.append(Block("text", _experiment_text(scn, pilot_s, actuation, n_meet, n_meet_c, len(studies))))
    blocks.append(
        Block(
            "table",
            "Acceptance per configuration (LS against the simulated truth; RLS against LS is the largest "
            "of the mass, inertia and first-moment differences, relative). Peak motion and current: true "
            f"motion after the first {PEAK_SKIP_S:g} s, coil currents of the chosen layout (limit "
            f"{float(np.max(actuation.current_limits)):g} A).",
            ACCEPTANCE_COLUMNS,
            acceptance_rows(studies),
        )
    )
    blocks.append(
        Block(
            "table",
            "The designed excitation per configuration: point where the force acts (the pilot's centre of "
            "mass) and the channel levels before filtering.",
            ("configuration", "force point cm", "fx N", "fy N", "fz N", "tx mN m", "ty mN m", "tz mN m"),
            excitation_rows(studies),
        )
    )
    if abl:
        blocks.append(
            Block(
                "table",
                f"What each step contributes, {ABLATION_CONFIGURATION} (LS, same noise and length). The "
                "first row is the first pass's experiment.",
                (
                    "experiment",
                    "mass error %",
                    "com error mm",
                    "worst inertia entry, % of bound",
                    "peak mm / mrad",
                    "peak current A",
                ),
                tuple(
                    (
                        r["label"],
                        f"{100 * r['mass_rel']:.3f}",
                        f"{1e3 * r['com_m']:.3f}",
                        f"{100 * r['inertia_worst_fraction_of_bound']:.0f}",
                        f"{1e3 * r['peak_position_m']:.2f} / {1e3 * r['peak_angle_rad']:.2f}",
                        f"{r['peak_current_A']:.2f}",
                    )
                    for r in abl
                ),
            )
        )
    if spread:
        blocks.append(
            Block(
                "table",
                f"The same experiment (same designed excitation) with {SEED_SPREAD_RUNS} other sensor-noise "
                "seeds: the worst LS errors over those runs and how many meet the LS criteria, with the "
                "equations about the origin (the thesis) and about the pilot's centre of mass.",
                (
                    "configuration",
                    "about o_F: worst mass % / com mm / inertia % of bound",
                    "runs meeting",
                    "about the pilot's com: worst mass % / com mm / inertia % of bound",
                    "runs meeting",
                ),
                tuple(
                    (
                        k,
                        *(
                            x
                            for f in ("origin", "at_pilot")
                            for x in (
                                f"{100 * v[f]['worst_mass_rel']:.3f} / {1e3 * v[f]['worst_com_m']:.3f} / "
                                f"{100 * v[f]['worst_inertia_fraction_of_bound']:.0f}",
                                f"{v[f]['n_meeting_ls_criteria']} of {len(v['seeds'])}",
                            )
                        ),
                    )
                    for k, v in spread.items()
                ),
            )
        )
    base = studies[0]
    blocks.append(Block("text", CONFIGURATION_TABLES_NOTE))
    for s, cfg in zip(studies, cfgs, strict=True):
        blocks.append(configuration_block(s, None if s is base else base, cfg))
    blocks += bias_blocks
    blocks.append(
        Block(
            "text",
            "RLS repeatability (Section 2.5.4): the flotor-alone experiment repeated with "
            f"{len(repeat['seeds'])} independent sensor-noise seeds; largest deviation of an RLS estimate "
            f"from their mean: mass {100 * repeat['deviation_from_mean']['mass']:.3f} %, inertia "
            f"{100 * repeat['deviation_from_mean']['inertia']:.3f} %, first moment "
            f"{100 * repeat['deviation_from_mean']['first_moment']:.3f} %; RLS against LS at most "
            f"{100 * repeat['rls_vs_ls_max']:.3f} %.",
        )
    )
    blocks += figure_blocks(out, studies, scn.rate_hz)
    claims = study_claims(studies, cfgs, bias_dict, repeat)
    wall = time.perf_counter() - t_start
    blocks.append(Block("text", f"Wall time of this stage: {wall:.1f} s{' (quick)' if quick else ''}."))

    inputs = input_hashes(
        [scenario_path, *[cfg.path for cfg in cfgs], DEFAULT_FLOTOR, actuation_path, table_2_8_path]
    )
    section = Section(
        key="identification",
        title="Inertial parameter identification (Chapter 2)",
        command=f"python -m workbench identify --study OUT{' --quick' if quick else ''}",
        inputs=inputs,
        blocks=tuple(blocks),
        claims=claims,
        quick=quick,
        summary=_summary(studies, n_meet, bias_dict, repeat),
    )
    write_section(out, section)

    summary: dict[str, Any] = {
        "scenario": str(scenario_path),
        "quick": quick,
        "wall_time_s": wall,
        "sensor": {
            "position_noise_m": sen.position_noise_m,
            "attitude_noise_rad": sen.attitude_noise_rad,
            "position_quantum_m": sen.position_quantum_m,
            "attitude_quantum_rad": sen.attitude_quantum_rad,
            "ad_skew": sen.ad_skew,
        },
        "acceptance": ACCEPTANCE,
        "excitation_band_hz": list(EXCITATION_BAND_HZ),
        "pilot_duration_s": pilot_s,
        "configurations": {},
        "noise_bias": bias_dict,
        "rls_repeatability": repeat,
        "ablation": abl,
        "seed_spread": spread,
        "claims": [dataclasses.asdict(c) for c in claims],
    }
    for s in studies:
        summary["configurations"][s.name] = {
            "truth": {"mass": s.truth.mass, "com": s.truth.com.tolist(), "inertia": s.truth.inertia.tolist()},
            "ls": s.ls.to_dict(),
            "rls": s.rls.to_dict(),
            "consistent": s.consistent.to_dict(),
            "pilot_ls": s.pilot.to_dict(),
            "errors_ls": errors(s.ls, s.truth),
            "errors_rls": errors(s.rls, s.truth),
            "errors_consistent": errors(s.consistent, s.truth),
            "errors_ls_without_timing_correction": errors(s.ls_uncorrected, s.truth),
            "rls_vs_ls": rls_vs_ls(s.rls, s.ls),
            "meets_acceptance": meets_acceptance(s),
            "at_pilot_com": {
                "point_m": s.pilot.com.tolist(),
                "ls": s.ls_at_pilot.to_dict(),
                "errors_ls": errors(s.ls_at_pilot, s.truth),
                "errors_rls": errors(s.rls_at_pilot, s.truth),
                "rls_vs_ls": rls_vs_ls(s.rls_at_pilot, s.ls_at_pilot),
                "meets_acceptance": meets_acceptance(s, at_pilot=True),
            },
            "peak_position_m": s.peak_position_m,
            "peak_angle_rad": s.peak_angle_rad,
            "peak_current_A": s.peak_current_A,
            "excitation": {
                "band_hz": [s.excitation.low_hz, s.excitation.cutoff_hz],
                "force_point_m": list(s.excitation.force_point_m),
                "levels": s.excitation.axis_amplitudes.tolist(),
                "seed": s.excitation.seed,
            },
        }
    (out / "summary.md").write_text(section_markdown(section))
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    _LOG.info(
        "identification study: %d of %d configurations meet the acceptance, %.1f s",
        n_meet,
        len(studies),
        wall,
    )
    return summary
