"""The estimator study: thesis Figs 3.12-3.14, 5.22, 5.24, the parameter-error study (3.4) and one table.

Every estimator runs offline on the same simulator logs (same measurements, same noise seeds), with the
project's one sensor model, ``models/sensors/thesis.toml`` (the calibrated thesis noise level: every
scenario's ``[sensor]`` table is checked against it), and again, for the acceptance figures, with the first
pass's 16-bit sensor ``models/sensors/quantised_16bit.toml`` as a second column:
the force/torque observers of :mod:`workbench.estimation.observers` (first-order-hold measurement, and the
zero-order-hold variant), the corrected velocity observers of :mod:`workbench.estimation.corrected_observers`, and the
baselines of :mod:`workbench.estimation.baselines`. Scenarios are ``models/scenarios/estimator_*.toml``; gains
``models/observers.toml``; the observers' body model is ``models/simulation_flotor.toml`` ((3.35)).

Metrics (all against the simulator's true environment wrench / velocity, which is the mean over
``[t_k, t_(k+1))``; the first 0.1 s is skipped as the start-up transient):

* RMS and peak error of the force and torque estimates under hand-shaking contact;
* settling time to a step: the last time after the step that the estimate leaves the band
  ``+/- (2 % of the step + 3 x the estimator's noise floor at rest)`` around the final value;
* steady-state relative error under a constant wrench: ``|mean over the last 0.5 s - true| / |true|``
  (worst component);
* noise floor at rest: standard deviation of the estimate with no environment wrench;
* velocity RMS error under contact, and the velocity noise floor at rest.

``python -m workbench.studies.estimators OUT_DIR [--quick]`` writes figures (PNG), ``estimator_table.json``,
``estimator_table.md`` and the report section ``section.json`` (key ``estimators``) into ``OUT_DIR``.
``--quick`` drops the second sensor column, the Kalman and zero-order-hold rows and half of the
parameter-error cases, and says so in the section.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from workbench.core.json_io import dumps
from workbench.core.model_files import ModelFileError, read_toml, require_keys
from workbench.core.resources import models_dir
from workbench.core.tolerances import ESTIMATE_STEADY_STATE_REL, SETTLING_BAND_REL
from workbench.estimation import error_systems as es
from workbench.estimation.baselines import (
    kalman_filter,
    load_baseline_config,
    momentum_observer,
    numerical_differentiation,
)
from workbench.estimation.contact_band_observer import (
    ContactBandConfig,
    design_contact_band,
    load_contact_band_config,
    run_contact_band,
)
from workbench.estimation.corrected_observers import run_corrected, velocity_error_transfers
from workbench.estimation.observers import (
    FLAG_NAMES,
    EstimatorModel,
    ObserverGains,
    _gains_from,
    load_observer_config,
    run_estimator,
)
from workbench.model.quaternion import batch_conjugate, batch_log, batch_multiply, batch_rotation_matrices
from workbench.model.rigid_body import load_flotor
from workbench.model.sensor import load_sensor_file
from workbench.report.section import Block, Claim, Section, Verdict, file_sha256, write_section
from workbench.simulation.simulate import load_scenario, simulate

__all__ = ["load_sensor_file", "main", "run_study", "settling_time"]

log = logging.getLogger(__name__)

MODELS = models_dir()
ROOT = MODELS.parent
SCENARIOS = MODELS / "scenarios"
SENSORS = MODELS / "sensors"
#: The sensor columns: (label, file). The first is the project's sensor, used for everything.
SENSOR_FILES = (("thesis", SENSORS / "thesis.toml"), ("16-bit", SENSORS / "quantised_16bit.toml"))
#: Velocity-error cut over the uncorrected observer asked of the corrected observers (issue #4).
REDUCTION_TARGET = 10.0
SKIP_S = 0.1
#: Large initial observer attitude error of Fig 3.14 (rad), about (1, 1, 0)/sqrt(2).
LARGE_ERROR_RAD = math.radians(140.0)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(x**2, axis=1) / x.shape[1])))


def settling_time(t: np.ndarray, y: np.ndarray, t_step: float, final: float, band: float) -> float:
    """Time after ``t_step`` (s) from which ``y`` stays within ``final +/- band`` (``inf``: never)."""
    after = t >= t_step
    out = np.abs(y - final) > band
    idx = np.nonzero(after & out)[0]
    if idx.size == 0:
        return 0.0
    last = idx[-1]
    if last >= len(t) - 1:
        return math.inf
    return float(t[last + 1] - t_step)


#: Scenarios of the full study, and those re-run with the second sensor (the acceptance figures need them).
SCENARIO_NAMES = (
    "force_impulse_step",
    "torque_impulse_step",
    "torque_large_error",
    "hand_shaking",
    "constant",
    "rest",
)
SECOND_SENSOR_SCENARIOS = ("hand_shaking", "constant", "rest")


def _load(quick: bool) -> dict[str, Any]:
    cfg = load_observer_config(MODELS / "observers.toml")
    bcfg = load_baseline_config(MODELS / "observers.toml")
    doc = read_toml(MODELS / "observers.toml")
    study = doc.get("study", {})
    require_keys(study, path=MODELS / "observers.toml", name="study", required=("tuned_output_corrected",))
    tuned = _gains_from(
        study["tuned_output_corrected"], MODELS / "observers.toml", "study.tuned_output_corrected"
    )
    flotor = load_flotor(MODELS / "simulation_flotor.toml")
    sensors = {label: load_sensor_file(path) for label, path in SENSOR_FILES}
    contact_band = load_contact_band_config(MODELS / "observers.toml")
    main_label = SENSOR_FILES[0][0]
    scns = {}
    for n in SCENARIO_NAMES:
        path = SCENARIOS / f"estimator_{n}.toml"
        scn = load_scenario(path)
        if scn.sensor != sensors[main_label]:
            raise ModelFileError(
                f"{path}: [sensor] must equal the project's sensor {SENSOR_FILES[0][1]} "
                f"({sensors[main_label]}), got {scn.sensor}"
            )
        scns[n] = scn
    labels = [main_label] if quick else [label for label, _ in SENSOR_FILES]
    logs: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    for label in labels:
        names = SCENARIO_NAMES if label == main_label else SECOND_SENSOR_SCENARIOS
        logs[label] = {}
        for n in names:
            log.info("simulating %s with the %s sensor", scns[n].name, label)
            logs[label][n] = simulate(replace(scns[n], sensor=sensors[label])).signals
    return {
        "cfg": cfg,
        "bcfg": bcfg,
        "tuned": tuned,
        "contact_band": contact_band,
        "contact_band_designs": {lb: design_contact_band(flotor, contact_band, sensors[lb]) for lb in labels},
        "flotor": flotor,
        "scenarios": scns,
        "sensors": sensors,
        "main": main_label,
        "labels": labels,
        "logs": logs,
        "quick": quick,
    }


#: Estimators that give velocities only (run where velocities are scored: contact and rest).
VELOCITY_ONLY_SCENARIOS = ("hand_shaking", "rest")


def _estimators(ctx: dict[str, Any], label: str, name: str) -> dict[str, dict[str, np.ndarray]]:
    """Every estimator on one log: wrench_est (N, 6) and, where provided, velocity / omega_body."""
    s = ctx["logs"][label][name]
    sensor = ctx["sensors"][label]
    model = EstimatorModel(ctx["flotor"], ctx["cfg"])
    g = ctx["cfg"].gains
    c = run_corrected(s, model)
    nd = numerical_differentiation(s, ctx["flotor"], ctx["bcfg"])
    out: dict[str, dict[str, np.ndarray]] = {
        "observer": {"wrench_est": c["wrench_est"], "velocity": c["velocity"], "omega_body": c["omega_body"]},
    }
    if not ctx["quick"]:
        c_zoh = run_corrected(s, model.with_config(measurement_hold="zoh"))
        out["observer (zoh measurement)"] = {
            "wrench_est": c_zoh["wrench_est"],
            "velocity": c_zoh["velocity"],
            "omega_body": c_zoh["omega_body"],
        }
    if name in VELOCITY_ONLY_SCENARIOS:
        c_thesis2 = run_corrected(s, model.with_config(second_gains=g))
        c_tuned = run_corrected(s, model.with_config(gains=ctx["tuned"]))
        out["output-corrected (5.92/5.93)"] = {
            "velocity": c["velocity_output_corrected"],
            "omega_body": c["omega_body_output_corrected"],
        }
        out[TUNED_OC] = {
            "velocity": c_tuned["velocity_output_corrected"],
            "omega_body": c_tuned["omega_body_output_corrected"],
        }
        out[TUNED_OC_UNCORRECTED] = {"velocity": c_tuned["velocity"], "omega_body": c_tuned["omega_body"]}
        out[IC] = {"velocity": c["velocity_input_corrected"], "omega_body": c["omega_body_input_corrected"]}
        out[IC_THESIS] = {
            "velocity": c_thesis2["velocity_input_corrected"],
            "omega_body": c_thesis2["omega_body_input_corrected"],
        }
    cb = run_contact_band(s, ctx["contact_band_designs"][label])
    out[CB] = {"wrench_est": cb["wrench_est"], "velocity": cb["velocity"], "omega_body": cb["omega_body"]}
    out[ND] = nd
    if name in VELOCITY_ONLY_SCENARIOS:
        out[ND_RAW] = {"velocity": nd["velocity_raw"], "omega_body": _raw_omega_body(s)}
    out["momentum observer (differentiated v)"] = momentum_observer(
        s, ctx["flotor"], ctx["bcfg"], "differentiated"
    )
    out["momentum observer (true v, upper bound)"] = momentum_observer(s, ctx["flotor"], ctx["bcfg"], "true")
    if not ctx["quick"]:
        out["Kalman (random-walk wrench)"] = kalman_filter(
            s, ctx["flotor"], ctx["bcfg"], sensor.position_noise_m, sensor.attitude_noise_rad
        )
    out["_corrected"] = c
    return out


TUNED_OC = "output-corrected, first observer tuned for the task"
TUNED_OC_UNCORRECTED = "uncorrected observer with the tuned gains"
IC = "input-corrected (5.2), designed second observer"
IC_THESIS = "input-corrected (5.2), second observer = thesis gains"
ND = "numerical differentiation (filtered)"
ND_RAW = "numerical differentiation (raw backward difference)"
CB = "contact-band observer (Kalman with the contact's band; not in the thesis)"


def _raw_omega_body(s: Mapping[str, np.ndarray]) -> np.ndarray:
    Q = np.asarray(s["attitude_measured"], dtype=float)
    w = np.zeros((Q.shape[0], 3))
    w_I = batch_log(batch_multiply(Q[1:], batch_conjugate(Q[:-1]))) * 500.0
    w[1:] = np.einsum("kji,kj->ki", batch_rotation_matrices(Q[1:]), w_I)
    return w


def _velocity_scores(
    contact: Mapping[str, np.ndarray],
    contact_log: Mapping[str, np.ndarray],
    rest: Mapping[str, np.ndarray],
    rest_log: Mapping[str, np.ndarray],
) -> dict[str, float]:
    """RMS velocity errors under contact (from :data:`SKIP_S`) and noise floors at rest (from 0.2 s; the
    largest per-axis standard deviation): m/s and rad/s."""
    k = contact_log["t"] >= SKIP_S
    kr = rest_log["t"] >= 0.2
    return {
        "velocity_rms_contact_m_s": _rms(contact["velocity"][k] - contact_log["velocity"][k]),
        "omega_rms_contact_rad_s": _rms(contact["omega_body"][k] - contact_log["omega_body"][k]),
        "velocity_noise_m_s": float(np.std(rest["velocity"][kr] - rest_log["velocity"][kr], axis=0).max()),
        "omega_noise_rad_s": float(np.std(rest["omega_body"][kr] - rest_log["omega_body"][kr], axis=0).max()),
    }


def _table(ctx: dict[str, Any], label: str) -> dict[str, Any]:
    logs = ctx["logs"][label]
    runs = {n: _estimators(ctx, label, n) for n in logs if n != "torque_large_error"}
    rows: dict[str, dict[str, Any]] = {}
    for est in runs["hand_shaking"]:
        if est.startswith("_"):
            continue
        r: dict[str, Any] = {}
        sh, lg = runs["hand_shaking"][est], logs["hand_shaking"]
        k = lg["t"] >= SKIP_S
        if "wrench_est" in sh:
            err = sh["wrench_est"][k] - lg["wrench_env"][k]
            r["force_rms_N"] = _rms(err[:, :3])
            r["force_peak_N"] = float(np.abs(err[:, :3]).max())
            r["torque_rms_Nm"] = _rms(err[:, 3:])
            r["torque_peak_Nm"] = float(np.abs(err[:, 3:]).max())
            rest = runs["rest"][est]["wrench_est"][logs["rest"]["t"] >= 0.2]
            r["force_noise_N"] = float(np.std(rest[:, :3], axis=0).max())
            r["torque_noise_Nm"] = float(np.std(rest[:, 3:], axis=0).max())
            rel = _steady_state_rel(runs["constant"][est], logs["constant"])
            r["force_steady_state_rel"] = float(rel[:3].max())
            r["torque_steady_state_rel"] = float(rel[3:].max())
            if "force_impulse_step" in runs:
                fs = runs["force_impulse_step"][est]["wrench_est"][:, 1]
                lf = logs["force_impulse_step"]
                step_f = float(lf["wrench_env"][-1, 1])
                r["force_settling_s"] = settling_time(
                    lf["t"], fs, 0.4, step_f, SETTLING_BAND_REL * abs(step_f) + 3 * r["force_noise_N"]
                )
                ts = runs["torque_impulse_step"][est]["wrench_est"][:, 4]
                lt = logs["torque_impulse_step"]
                step_t = float(lt["wrench_env"][-1, 4])
                r["torque_settling_s"] = settling_time(
                    lt["t"], ts, 0.4, step_t, SETTLING_BAND_REL * abs(step_t) + 3 * r["torque_noise_Nm"]
                )
        if "velocity" in sh:
            r.update(_velocity_scores(sh, lg, runs["rest"][est], logs["rest"]))
        rows[est] = r
    return {"rows": rows, "runs": runs}


CORRECTED = ("output-corrected (5.92/5.93)", TUNED_OC, IC, IC_THESIS, CB)


def _acceptance(rows: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The issue's criteria from one sensor's table (cuts: against the thesis-gain uncorrected observer)."""
    obs = rows["observer"]
    unc_v, unc_w = obs["velocity_rms_contact_m_s"], obs["omega_rms_contact_rad_s"]
    nd = rows[ND]
    raw = rows[ND_RAW]
    acc: dict[str, Any] = {
        "steady_state_rel_force": obs["force_steady_state_rel"],
        "steady_state_rel_torque": obs["torque_steady_state_rel"],
        "steady_state_pass": bool(
            max(obs["force_steady_state_rel"], obs["torque_steady_state_rel"]) < ESTIMATE_STEADY_STATE_REL
        ),
        "corrected": {},
    }
    for name in CORRECTED:
        r = rows[name]
        cv, cw = unc_v / r["velocity_rms_contact_m_s"], unc_w / r["omega_rms_contact_rad_s"]
        acc["corrected"][name] = {
            "velocity_error_reduction": cv,
            "omega_error_reduction": cw,
            "velocity_pass_10x": bool(cv >= REDUCTION_TARGET),
            "omega_pass_10x": bool(cw >= REDUCTION_TARGET),
            "reduction_pass_10x": bool(cv >= REDUCTION_TARGET and cw >= REDUCTION_TARGET),
            "velocity_noise_vs_filtered_diff": r["velocity_noise_m_s"] / nd["velocity_noise_m_s"],
            "omega_noise_vs_filtered_diff": r["omega_noise_rad_s"] / nd["omega_noise_rad_s"],
            "velocity_noise_vs_raw_diff": r["velocity_noise_m_s"] / raw["velocity_noise_m_s"],
            "omega_noise_vs_raw_diff": r["omega_noise_rad_s"] / raw["omega_noise_rad_s"],
        }
    acc["met_by"] = [
        name
        for name, v in acc["corrected"].items()
        if v["reduction_pass_10x"]
        and max(
            v["velocity_noise_vs_filtered_diff"],
            v["omega_noise_vs_filtered_diff"],
            v["velocity_noise_vs_raw_diff"],
            v["omega_noise_vs_raw_diff"],
        )
        < 1
    ]
    tu = rows[TUNED_OC_UNCORRECTED]
    tc = rows[TUNED_OC]
    acc["tuned_vs_own_uncorrected"] = {
        "velocity_error_reduction": tu["velocity_rms_contact_m_s"] / tc["velocity_rms_contact_m_s"],
        "omega_error_reduction": tu["omega_rms_contact_rad_s"] / tc["omega_rms_contact_rad_s"],
    }
    return acc


#: Seed offsets (added to the sensor-noise seed of the hand-shaking, rest and constant-wrench scenarios and to
#: the hand-shaking wrench's seed) of the logs the contact-band design is CHOSEN on (0: the study's own logs)
#: and of the logs it is then VALIDATED on, with every design unchanged.
DESIGN_SEED_OFFSETS = (0, 1, 2)
VALIDATION_SEED_OFFSETS = (3, 4, 5, 6)


def _reseeded(scn: Any, offset: int) -> Any:
    env = tuple(replace(e, seed=e.seed + offset) if hasattr(e, "seed") else e for e in scn.environment)
    return replace(scn, seed=scn.seed + offset, environment=env)


def _seed_logs(ctx: dict[str, Any], offset: int) -> dict[str, Mapping[str, np.ndarray]]:
    """Hand-shaking, rest and constant-wrench logs (thesis sensor) at a seed offset, simulated once."""
    cache = ctx.setdefault("seed_logs", {})
    if offset not in cache:
        if offset == 0:
            lg = ctx["logs"][ctx["main"]]
            cache[offset] = {n: lg[n] for n in ("hand_shaking", "rest", "constant")}
        else:
            log.info("simulating the hand-shaking, rest and constant logs at seed offset %d", offset)
            cache[offset] = {
                n: simulate(_reseeded(ctx["scenarios"][n], offset)).signals
                for n in ("hand_shaking", "rest", "constant")
            }
    return cache[offset]


def _velocity_rows(
    ctx: dict[str, Any],
    contact: Mapping[str, np.ndarray],
    rest: Mapping[str, np.ndarray],
    design: Any,
    baseline: Mapping[str, dict[str, float]] | None = None,
) -> dict[str, dict[str, float]]:
    """Velocity scores of the uncorrected observer, the corrected ones named in :data:`ROBUST_ROWS`, the
    contact-band observer ``design`` and numerical differentiation, on one contact and one rest log
    (``baseline``: the rows other than the contact-band one, already scored on these logs)."""
    if baseline is not None:
        cb = _velocity_scores(
            run_contact_band(contact, design), contact, run_contact_band(rest, design), rest
        )
        return {**baseline, CB: cb}
    model = EstimatorModel(ctx["flotor"], ctx["cfg"])
    runs = []
    for lg in (contact, rest):
        c = run_corrected(lg, model)
        nd = numerical_differentiation(lg, ctx["flotor"], ctx["bcfg"])
        runs.append(
            {
                "observer": {"velocity": c["velocity"], "omega_body": c["omega_body"]},
                "output-corrected (5.92/5.93)": {
                    "velocity": c["velocity_output_corrected"],
                    "omega_body": c["omega_body_output_corrected"],
                },
                IC: {
                    "velocity": c["velocity_input_corrected"],
                    "omega_body": c["omega_body_input_corrected"],
                },
                CB: run_contact_band(lg, design),
                ND: nd,
                ND_RAW: {"velocity": nd["velocity_raw"], "omega_body": _raw_omega_body(lg)},
            }
        )
    return {name: _velocity_scores(runs[0][name], contact, runs[1][name], rest) for name in runs[0]}


#: Corrected observers scored again on the extra seeds.
ROBUST_ROWS = ("output-corrected (5.92/5.93)", IC, CB)


def _cuts(rows: Mapping[str, Mapping[str, float]], name: str) -> dict[str, float]:
    r, u = rows[name], rows["observer"]
    return {
        "velocity_cut": u["velocity_rms_contact_m_s"] / r["velocity_rms_contact_m_s"],
        "omega_cut": u["omega_rms_contact_rad_s"] / r["omega_rms_contact_rad_s"],
        "velocity_noise_vs_filtered_diff": r["velocity_noise_m_s"] / rows[ND]["velocity_noise_m_s"],
        "omega_noise_vs_filtered_diff": r["omega_noise_rad_s"] / rows[ND]["omega_noise_rad_s"],
        "velocity_noise_vs_raw_diff": r["velocity_noise_m_s"] / rows[ND_RAW]["velocity_noise_m_s"],
        "omega_noise_vs_raw_diff": r["omega_noise_rad_s"] / rows[ND_RAW]["omega_noise_rad_s"],
    }


def _validation_failures(p: Mapping[str, Any]) -> list[str]:
    """The criteria the contact-band observer misses on one validation log, each with its figure."""
    c = p[CB]
    out = [
        f"{kind} cut {c[f'{key}_cut']:.1f}x"
        for kind, key in (("linear", "velocity"), ("angular", "omega"))
        if c[f"{key}_cut"] < REDUCTION_TARGET
    ]
    out += [
        f"{key} noise {c[f'{key}_noise_vs_{ref}_diff']:.2f} of {ref} differentiation's"
        for key in ("velocity", "omega")
        for ref in ("raw", "filtered")
        if c[f"{key}_noise_vs_{ref}_diff"] >= 1
    ]
    out += [
        f"constant-{kind} error {v:.2%}"
        for kind, v in zip(("force", "torque"), p["contact_band_steady_state_rel"], strict=True)
        if v >= ESTIMATE_STEADY_STATE_REL
    ]
    return out


def _validation_pass(p: Mapping[str, Any]) -> bool:
    """Whether the contact-band observer meets every criterion on one validation log."""
    return not _validation_failures(p)


def _seed_study(ctx: dict[str, Any]) -> dict[str, Any]:
    """The criteria of the corrected observers on the :data:`VALIDATION_SEED_OFFSETS` logs (thesis sensor),
    which no design was chosen on: per row, the worst cut and noise-floor ratio, and the contact-band
    observer's constant-wrench error."""
    design = ctx["contact_band_designs"][ctx["main"]]
    per_seed: list[dict[str, Any]] = []
    for off in VALIDATION_SEED_OFFSETS:
        lg = _seed_logs(ctx, off)
        rows = _velocity_rows(ctx, lg["hand_shaking"], lg["rest"], design)
        rel = _steady_state_rel(run_contact_band(lg["constant"], design), lg["constant"])
        per_seed.append(
            {
                "seed_offset": off,
                "uncorrected_velocity_rms_m_s": rows["observer"]["velocity_rms_contact_m_s"],
                "contact_band_steady_state_rel": (float(rel[:3].max()), float(rel[3:].max())),
                **{name: _cuts(rows, name) for name in ROBUST_ROWS},
            }
        )
    worst = {
        name: {
            "velocity_cut_min": min(p[name]["velocity_cut"] for p in per_seed),
            "velocity_cut_max": max(p[name]["velocity_cut"] for p in per_seed),
            "omega_cut_min": min(p[name]["omega_cut"] for p in per_seed),
            "omega_cut_max": max(p[name]["omega_cut"] for p in per_seed),
            "noise_vs_filtered_diff_max": max(
                max(p[name]["velocity_noise_vs_filtered_diff"], p[name]["omega_noise_vs_filtered_diff"])
                for p in per_seed
            ),
            "noise_vs_raw_diff_max": max(
                max(p[name]["velocity_noise_vs_raw_diff"], p[name]["omega_noise_vs_raw_diff"])
                for p in per_seed
            ),
        }
        for name in ROBUST_ROWS
    }
    worst[CB]["steady_state_rel_max"] = max(max(p["contact_band_steady_state_rel"]) for p in per_seed)
    return {"per_seed": per_seed, "worst": worst}


#: The contact-band design choices the study re-scores on its own logs, per part: (field, values) grids around
#: the configured design (linear: band RMS N, walk N/sqrt(s); angular: band RMS N m, walk N m/sqrt(s); the
#: shaping order, shared by both parts, is fixed).
DESIGN_SCAN = {
    "linear": (
        ("force_rms_N", (0.5, 1.0, 2.0)),
        ("force_walk_N_per_sqrt_s", (0.2, 0.3, 0.5)),
    ),
    "angular": (
        ("torque_rms_N_m", (5e-5, 7e-5, 1e-4, 1e-2)),
        ("torque_walk_N_m_per_sqrt_s", (2e-5, 3e-5, 5e-5)),
    ),
}


def design_margin(cut: float, noise_vs_filtered_diff: float, steady_state_rel: float) -> float:
    """The smallest of the margins a design keeps on the acceptance: ``cut / 10 - 1``, ``1 - noise ratio`` and
    ``1 - steady-state error / 1 %`` (the scan's choice maximises it; negative: a criterion fails)."""
    return min(
        cut / REDUCTION_TARGET - 1.0,
        1.0 - noise_vs_filtered_diff,
        1.0 - steady_state_rel / ESTIMATE_STEADY_STATE_REL,
    )


def _steady_state_rel(est: Mapping[str, np.ndarray], lc: Mapping[str, np.ndarray]) -> np.ndarray:
    """Relative error of the mean estimate over the last 0.5 s of the constant-wrench log, per component."""
    tail = lc["t"] >= lc["t"][-1] - 0.5
    true = lc["wrench_env"][-1]
    return np.asarray(np.abs(est["wrench_est"][tail].mean(axis=0) - true) / np.abs(true))


def _design_scan(ctx: dict[str, Any]) -> list[dict[str, Any]]:
    """Velocity cut, noise-floor ratio (against the filtered difference) and constant-wrench error of
    contact-band designs on a grid around the configured one, each the worst over the
    :data:`DESIGN_SEED_OFFSETS` logs (thesis sensor); each part varies with the other part as configured. The
    design with the largest worst-case :func:`design_margin` is marked."""
    import itertools

    label = ctx["main"]
    base: ContactBandConfig = ctx["contact_band"]
    logs = {off: _seed_logs(ctx, off) for off in DESIGN_SEED_OFFSETS}
    baselines = {
        off: _velocity_rows(ctx, lg["hand_shaking"], lg["rest"], ctx["contact_band_designs"][label])
        for off, lg in logs.items()
    }
    out: list[dict[str, Any]] = []
    for part, grid in DESIGN_SCAN.items():
        fields = [f for f, _ in grid]
        key = "velocity" if part == "linear" else "omega"
        rows: list[dict[str, Any]] = []
        for values in itertools.product(*[v for _, v in grid]):
            changes: dict[str, Any] = dict(zip(fields, values, strict=True))
            design = design_contact_band(ctx["flotor"], replace(base, **changes), ctx["sensors"][label])
            cuts, noises, errors = [], [], []
            for off, lg in logs.items():
                c = _cuts(_velocity_rows(ctx, lg["hand_shaking"], lg["rest"], design, baselines[off]), CB)
                rel = _steady_state_rel(run_contact_band(lg["constant"], design), lg["constant"])
                cuts.append(c[f"{key}_cut"])
                noises.append(c[f"{key}_noise_vs_filtered_diff"])
                errors.append(float(rel[:3].max() if part == "linear" else rel[3:].max()))
            rows.append(
                {
                    "part": part,
                    "design": changes,
                    "configured": all(getattr(base, f) == v for f, v in changes.items()),
                    "cut": min(cuts),
                    "noise_vs_filtered_diff": max(noises),
                    "steady_state_rel": max(errors),
                    "margin": design_margin(min(cuts), max(noises), max(errors)),
                }
            )
        best = max(rows, key=lambda d: float(d["margin"]))
        for d in rows:
            d["best_margin"] = d is best
        out += rows
    return out


def _analysis(ctx: dict[str, Any]) -> dict[str, Any]:
    """Derived vs printed error systems, the force-estimator frequency response, the small-angle poles."""
    import casadi as ca

    cfg = ctx["cfg"]
    g = cfg.gains
    m = float(ctx["flotor"].mass)
    J = ctx["flotor"].inertia_com
    w = ca.SX.sym("omega", 3)
    tau0 = ca.SX.sym("tau0", 3)
    derived = es.torque_error_system_3d(J, g.kp_torque, g.kv_torque, tau0, omega=w)
    printed = es.printed_torque_error_system_3d(J, g.kp_torque, g.kv_torque, tau0)
    diffs = es.compare_error_systems(derived, printed)
    d_sphere = es.torque_error_system_3d(np.eye(3), g.kp_torque, g.kv_torque, tau0, omega=w)
    p_sphere = es.printed_torque_error_system_3d(None, g.kp_torque, g.kv_torque, tau0, equation="4.60")
    diffs_460 = es.compare_error_systems(d_sphere, p_sphere)
    tf = es.force_estimator_transfer(m, g.kp_force, g.kv_force)
    freqs = np.logspace(0, 3.5, 200)
    mag = np.abs(np.array([complex(tf(1j * x)) for x in freqs]))
    poles_force = np.sort_complex(np.asarray(tf.poles()))
    J_iso = 0.9e-3 * np.eye(3)
    poles_torque = es.small_angle_poles(J_iso, g.kp_torque, g.kv_torque)
    uniq = np.unique(np.round(poles_torque, 6))
    same = bool(np.allclose(np.sort_complex(uniq), poles_force, rtol=1e-3))
    wn_t = float(abs(uniq[0]))
    zeta_t = float(-uniq[0].real / wn_t)
    wn_f = float(abs(poles_force[0]))
    zeta_f = float(-poles_force[0].real / wn_f)
    vt = velocity_error_transfers(
        m, g.kp_force, g.kv_force, cfg.second_gains.kp_force, cfg.second_gains.kv_force
    )
    vt_thesis = velocity_error_transfers(m, g.kp_force, g.kv_force)
    w4 = 2j * np.pi * 4.0
    j_iso = 0.9e-3
    k3db = int(np.argmax(mag < 1 / math.sqrt(2)))
    return {
        "differences_3_29": [
            {"state": d.state, "term": d.term, "words": d.words, "expression": str(d.expression)}
            for d in diffs
        ],
        "differences_4_60": [
            {"state": d.state, "term": d.term, "words": d.words, "expression": str(d.expression)}
            for d in diffs_460
        ],
        "force_poles": [str(p) for p in poles_force],
        "force_bode": {"omega_rad_s": freqs.tolist(), "magnitude": mag.tolist()},
        "torque_small_angle_poles_J_0.9gm2": [str(p) for p in uniq],
        "same_poles_claim_holds": same,
        "force_natural_freq_rad_s": wn_f,
        "force_damping_ratio": zeta_f,
        "torque_natural_freq_rad_s": wn_t,
        "torque_damping_ratio": zeta_t,
        "velocity_error_dc_gain": {k: float(np.real(v(1e-6j))) for k, v in vt.items()},
        "velocity_error_gain_at_4hz": {k: float(abs(v(w4))) for k, v in vt.items()},
        "predicted_cut_at_4hz": {
            "output_corrected": float(abs(vt["uncorrected"](w4)) / abs(vt["output_corrected"](w4))),
            "input_corrected_designed": float(abs(vt["uncorrected"](w4)) / abs(vt["input_corrected"](w4))),
            "input_corrected_thesis_second": float(
                abs(vt_thesis["uncorrected"](w4)) / abs(vt_thesis["input_corrected"](w4))
            ),
        },
        "force_bandwidth_3db_rad_s": float(freqs[k3db]),
        # Small-angle equivalence: J e'' + (kv/2) e' + kp/(4 J) e = J tau/2, against m x'' + kv x' + kp x = f.
        "torque_gains_for_same_poles": {
            "kp_torque_N_m": 4 * j_iso**2 * g.kp_force / m,
            "kv_torque_N_m_s": 2 * j_iso * g.kv_force / m,
        },
    }


def _torque_range(ctx: dict[str, Any]) -> dict[str, Any]:
    """(3.31): torques ramped over 1 s to ``|J tau| = 0.8, 0.9, 1.2 kp/2``, body held at rest.

    Since ``tau_est = (kp/2) J^-1 e sgn(e0)`` and ``|e| <= 1``, ``|J tau_est|`` can never exceed ``kp/2``. The
    ramp keeps the test quasi-static (a step of 0.9 kp/2 overshoots past ``|e| = 1``: the thesis's "practical
    limit ... somewhat smaller"). Returns the final relative error and the largest ``|J tau_est| / (kp/2)``.
    """
    model = EstimatorModel(ctx["flotor"], ctx["cfg"])
    J = ctx["flotor"].inertia_com
    kp = ctx["cfg"].gains.kp_torque
    n = 1000
    ramp = np.clip(np.arange(n) * ctx["cfg"].dt / 1.0, 0.0, 1.0)[:, None]
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    g = np.array([0.0, 0.0, -ctx["cfg"].gravity_m_s2])
    out: dict[str, Any] = {}
    for label, frac in (("within", 0.8), ("near", 0.9), ("beyond", 1.2)):
        tau = np.linalg.solve(J, frac * kp / 2 * axis)
        w = np.hstack([np.tile(-ctx["flotor"].mass * g, (n, 1)), -ramp * tau])
        log_ = {
            "position_measured": np.zeros((n, 3)),
            "attitude_measured": np.tile([1.0, 0, 0, 0], (n, 1)),
            "wrench_applied": w,
        }
        r = run_estimator(log_, model)
        t_est = r["wrench_est"][:, 3:] - np.cross(ctx["flotor"].com, r["wrench_est"][:, :3])
        ratio = np.linalg.norm(t_est @ J.T, axis=1) / (kp / 2)
        out[label] = {
            "fraction_of_kp_2": frac,
            "final_rel_error": float(np.linalg.norm(t_est[-1] - tau) / np.linalg.norm(tau)),
            "max_J_tau_est_over_kp_2": float(ratio.max()),
            "saturation_samples": int(r["flags"][:, FLAG_NAMES.index("saturation")].sum()),
        }
    return out


# ------------------------------------------------------------------------------------------------ figures


def _fig_impulse_step(ctx: dict[str, Any], out: Path, kind: str) -> str:
    name = f"{kind}_impulse_step"
    s = ctx["logs"][ctx["main"]][name]
    model = EstimatorModel(ctx["flotor"], ctx["cfg"])
    r = run_estimator(s, model)
    t = s["t"]
    fig, ax = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    cols = slice(0, 3) if kind == "force" else slice(3, 6)
    scale = 3.0 if kind == "force" else 0.03
    offs = np.array([-scale, 0.0, scale])
    if kind == "force":
        ax[0].plot(t, s["position"] * 1e3, "-")
        ax[0].plot(t, r["state_after"][:, 0:3] * 1e3, "--")
        ax[0].set_ylabel("position, observer (dashed), mm")
    else:
        ax[0].plot(t, s["attitude"][:, 1:4], "-")
        ax[0].plot(t, r["state_after"][:, 19 + 1 : 19 + 4], "--")
        ax[0].set_ylabel("attitude vector part, observer (dashed)")
    ax[1].plot(t, s["wrench_env"][:, cols] + offs, "-")
    ax[1].plot(t, r["wrench_est"][:, cols] + offs, "--")
    unit = "N" if kind == "force" else "N m"
    ax[1].set_ylabel(f"environment / estimate (dashed), {unit}\n(x offset {-scale}, z offset +{scale})")
    ax[1].set_xlabel("time, s")
    fig.suptitle(f"Fig 3.1{2 if kind == 'force' else 3} reproduction: {kind} impulse (x) and step (y)")
    path = out / f"fig_3_1{2 if kind == 'force' else 3}_{kind}_impulse_step.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def _fig_large_error(ctx: dict[str, Any], out: Path) -> tuple[str, dict[str, float]]:
    s = ctx["logs"][ctx["main"]]["torque_large_error"]
    model = EstimatorModel(ctx["flotor"], ctx["cfg"])
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    r = run_estimator(s, model, attitude_error=LARGE_ERROR_RAD * axis)
    t = s["t"]
    e = r["state_after"]
    eq = batch_multiply(s["attitude_measured"], batch_conjugate(e[:, 19:23]))
    fig, ax = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    ax[0].plot(t, s["attitude"][:, 1:4], "-")
    ax[0].plot(t, e[:, 20:23], "--")
    ax[0].plot(t, np.abs(eq[:, 0]), "k:", label="|e0|")
    ax[0].legend()
    ax[0].set_ylabel("attitude vector part; observer (dashed)")
    ax[1].plot(t, s["wrench_env"][:, 3:6], "-")
    ax[1].plot(t, r["wrench_est"][:, 3:6], "--")
    ax[1].set_ylim(-0.1, 0.1)
    ax[1].set_ylabel("torque, estimate (dashed), N m")
    ax[1].set_xlabel("time, s")
    fig.suptitle(f"Fig 3.14 reproduction: initial observer error {math.degrees(LARGE_ERROR_RAD):.0f} deg")
    path = out / "fig_3_14_torque_large_error.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    true = s["wrench_env"][-1, 3:6]
    band = 0.05 * np.linalg.norm(true)
    err = np.linalg.norm(r["wrench_est"][:, 3:6] - true, axis=1)
    idx = np.nonzero((t > 0.1) & (err > band))[0]
    t_conv = float(t[idx[-1] + 1] - 0.1) if idx.size and idx[-1] + 1 < len(t) else math.inf
    return path.name, {
        "initial_error_deg": math.degrees(LARGE_ERROR_RAD),
        "saturation_flag_samples": int(r["flags"][:, 1].sum()),
        "time_to_within_5pct_after_step_s": t_conv,
    }


def _fig_velocity(ctx: dict[str, Any], runs: Mapping[str, Any], out: Path, angular: bool) -> str:
    s = ctx["logs"][ctx["main"]]["hand_shaking"]
    r = runs["hand_shaking"]
    c = r["_corrected"]
    t = s["t"]
    nd = r["numerical differentiation (raw backward difference)"]
    fig, ax = plt.subplots(3, 1, figsize=(7, 9), sharex=True)
    if angular:
        ax[0].plot(t, s["wrench_env"][:, 3], label="true")
        ax[0].plot(t, c["wrench_est"][:, 3], label="estimate")
        ax[0].set_ylabel("torque x, N m")
        ax[1].plot(t, nd["omega_body"][:, 0], color="0.7", label="numerical differentiation")
        ax[1].plot(t, c["omega_body"][:, 0], label="uncorrected observer")
        ax[1].plot(t, s["omega_body"][:, 0], "k", lw=0.8, label="true")
        ax[1].set_ylabel("omega x, rad/s")
        ax[2].plot(t, c["omega_body_output_corrected"][:, 0], label="output-corrected (5.93)")
        ax[2].plot(t, s["omega_body"][:, 0], "k", lw=0.8, label="true")
        ax[2].plot(
            t, c["omega_body_output_corrected"][:, 0] - s["omega_body"][:, 0] - 0.3, label="error - 0.3"
        )
        ax[2].set_ylabel("omega x, rad/s")
        name, title = (
            "fig_5_22_output_corrected.png",
            "Fig 5.22 reproduction: output-corrected angular velocity",
        )
    else:
        ax[0].plot(t, s["wrench_env"][:, 0], label="true")
        ax[0].plot(t, c["wrench_est"][:, 0], label="estimate")
        ax[0].set_ylabel("force x, N")
        ax[1].plot(t, nd["velocity"][:, 0], color="0.7", label="numerical differentiation")
        ax[1].plot(t, c["velocity"][:, 0], label="uncorrected observer")
        ax[1].plot(t, s["velocity"][:, 0], "k", lw=0.8, label="true")
        ax[1].set_ylabel("v x, m/s")
        ax[2].plot(
            t, c["velocity_input_corrected"][:, 0], label="input-corrected (5.2), designed 2nd observer"
        )
        ax[2].plot(t, s["velocity"][:, 0], "k", lw=0.8, label="true")
        ax[2].plot(t, c["velocity_input_corrected"][:, 0] - s["velocity"][:, 0] - 0.01, label="error - 0.01")
        ax[2].set_ylabel("v x, m/s")
        name, title = "fig_5_24_input_corrected.png", "Fig 5.24 reproduction: input-corrected velocity"
    for a in ax:
        a.legend(fontsize=7)
    ax[2].set_xlabel("time, s")
    fig.suptitle(title)
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def _fig_velocity_errors(ctx: dict[str, Any], runs: Mapping[str, Any], out: Path) -> str:
    """Velocity errors (x components) under hand shaking: uncorrected, thesis corrections, contact band."""
    s = ctx["logs"][ctx["main"]]["hand_shaking"]
    r = runs["hand_shaking"]
    t = s["t"]
    fig, ax = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for name, label in (
        ("observer", "uncorrected observer"),
        ("output-corrected (5.92/5.93)", "output-corrected (5.92/5.93)"),
        (IC, "input-corrected (5.2), designed 2nd observer"),
        (CB, "contact-band observer (not in the thesis)"),
    ):
        ax[0].plot(t, (r[name]["velocity"] - s["velocity"])[:, 0] * 1e3, lw=0.8, label=label)
        ax[1].plot(t, (r[name]["omega_body"] - s["omega_body"])[:, 0] * 1e3, lw=0.8, label=label)
    ax[0].set_ylabel("v x error, mm/s")
    ax[1].set_ylabel("omega x error, mrad/s")
    ax[1].set_xlabel("time, s")
    for a in ax:
        a.legend(fontsize=7)
        a.axvspan(0.4, 1.7, color="0.92", zorder=0)
    fig.suptitle("Velocity errors under hand shaking (contact 0.4-1.7 s), thesis sensor")
    name = "velocity_errors_contact.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def _fig_bode(analysis: Mapping[str, Any], out: Path) -> str:
    fig, ax = plt.subplots(figsize=(6, 4))
    b = analysis["force_bode"]
    ax.loglog(b["omega_rad_s"], b["magnitude"])
    ax.set_xlabel("frequency, rad/s")
    ax.set_ylabel("|f_est / f_env|")
    ax.set_title("force estimator kp/(m s^2 + kv s + kp), thesis gains")
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(out / "force_estimator_bode.png", dpi=110)
    plt.close(fig)
    return "force_estimator_bode.png"


# ------------------------------------------------------------------------------------ parameter error


def _parameter_error(ctx: dict[str, Any], quick: bool) -> list[dict[str, float]]:
    """Mass and inertia off by -20..+20 % (3.4): estimate error and its predicted form dm (a - g)."""
    s = ctx["logs"][ctx["main"]]["hand_shaking"]
    t = s["t"]
    k = t >= SKIP_S
    base = EstimatorModel(ctx["flotor"], ctx["cfg"])
    v = np.asarray(s["velocity"])
    a = np.gradient(v, t, axis=0)
    g = np.array([0.0, 0.0, -ctx["cfg"].gravity_m_s2])
    Rs = batch_rotation_matrices(s["attitude"])
    out = []
    factors = (0.8, 1.0, 1.2) if quick else (0.8, 0.9, 1.0, 1.1, 1.2)
    for fac in factors:
        model = base.with_parameter_error(mass_factor=fac, inertia_factor=fac)
        r = run_estimator(s, model)
        f_err_I = np.einsum("kij,kj->ki", Rs, r["wrench_est"][:, :3] - s["wrench_env"][:, :3])
        dm = (fac - 1) * ctx["flotor"].mass
        pred = dm * (a - g)
        resid = f_err_I[k] - pred[k]
        slope = float(np.sum(f_err_I[k] * (a - g)[k]) / np.sum((a - g)[k] ** 2))
        out.append(
            {
                "factor": fac,
                "dm_kg": dm,
                "force_rms_N": _rms(r["wrench_est"][k, :3] - s["wrench_env"][k, :3]),
                "torque_rms_Nm": _rms(r["wrench_est"][k, 3:] - s["wrench_env"][k, 3:]),
                "fitted_dm_kg": slope,
                "force_rms_after_removing_dm_(a-g)_N": _rms(resid),
            }
        )
    return out


# ------------------------------------------------------------------------------------------------ study


def _fig_parameter_error(perr: list[dict[str, float]], out: Path) -> str:
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.8))
    fac = [p["factor"] for p in perr]
    ax[0].plot(fac, [p["force_rms_N"] for p in perr], "o-", label="force RMS error")
    ax[0].plot(
        fac,
        [p["force_rms_after_removing_dm_(a-g)_N"] for p in perr],
        "s--",
        label="after removing dm (a - g)",
    )
    ax[0].set_xlabel("model mass and inertia / true")
    ax[0].set_ylabel("N")
    ax[0].legend(fontsize=7)
    ax[1].plot(fac, [p["dm_kg"] for p in perr], "k-", label="predicted dm")
    ax[1].plot(fac, [p["fitted_dm_kg"] for p in perr], "o", label="fitted from the force error")
    ax[1].set_xlabel("model mass and inertia / true")
    ax[1].set_ylabel("kg")
    ax[1].legend(fontsize=7)
    fig.suptitle("Parameter error (Section 3.4): force error = dm (a - g) under hand shaking")
    fig.tight_layout()
    fig.savefig(out / "parameter_error.png", dpi=110)
    plt.close(fig)
    return "parameter_error.png"


# ------------------------------------------------------------------------------------------------ study


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:.3g}"
    return str(v)


TABLE_COLUMNS = (
    "force_rms_N",
    "force_peak_N",
    "torque_rms_Nm",
    "torque_peak_Nm",
    "force_settling_s",
    "torque_settling_s",
    "force_steady_state_rel",
    "torque_steady_state_rel",
    "force_noise_N",
    "torque_noise_Nm",
    "velocity_rms_contact_m_s",
    "omega_rms_contact_rad_s",
    "velocity_noise_m_s",
    "omega_noise_rad_s",
)


def _acceptance_rows(result: Mapping[str, Any]) -> list[tuple[str, ...]]:
    """One row per criterion: (criterion, value per sensor column..., bound, verdict per column...)."""
    labels = list(result["acceptance"])
    accs = [result["acceptance"][lb] for lb in labels]
    rows: list[tuple[str, ...]] = []

    def verdicts(ok: list[bool]) -> str:
        return " / ".join("pass" if o else "FAIL" for o in ok)

    rows.append(
        (
            "steady-state error, constant wrench (force, torque; worst component)",
            *[f"{a['steady_state_rel_force']:.2e}, {a['steady_state_rel_torque']:.2e}" for a in accs],
            f"< {ESTIMATE_STEADY_STATE_REL:g}",
            verdicts([a["steady_state_pass"] for a in accs]),
        )
    )
    for name in CORRECTED:
        for kind, key in (("linear", "velocity"), ("angular", "omega")):
            rows.append(
                (
                    f"{name}: {kind} velocity error cut vs uncorrected (thesis gains)",
                    *[f"{a['corrected'][name][f'{key}_error_reduction']:.1f}x" for a in accs],
                    f">= {REDUCTION_TARGET:g}x",
                    verdicts([a["corrected"][name][f"{key}_pass_10x"] for a in accs]),
                )
            )
    for name in CORRECTED:
        for kind, key in (("linear", "velocity"), ("angular", "omega")):
            raw = [a["corrected"][name][f"{key}_noise_vs_raw_diff"] for a in accs]
            filt = [a["corrected"][name][f"{key}_noise_vs_filtered_diff"] for a in accs]
            rows.append(
                (
                    f"{name}: {kind} noise floor / numerical differentiation (raw; filtered)",
                    *[f"{r:.2f}; {f:.2f}" for r, f in zip(raw, filt, strict=True)],
                    "< 1",
                    " / ".join(
                        ("raw pass" if r < 1 else "raw FAIL")
                        + (", filtered pass" if f < 1 else ", filtered FAIL")
                        for r, f in zip(raw, filt, strict=True)
                    ),
                )
            )
    return [tuple(str(c) for c in r) for r in rows]


def _markdown(result: Mapping[str, Any]) -> str:
    cols = TABLE_COLUMNS
    lines = [
        "# Estimator comparison (same logs, same seeds; thesis sensor)",
        "",
        "| estimator | " + " | ".join(cols) + " |",
        "|---" * (len(cols) + 1) + "|",
    ]
    for name, r in result["table"].items():
        lines.append(f"| {name} | " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
    labels = list(result["acceptance"])
    lines += [
        "",
        "## Acceptance (" + " / ".join(f"{lb} sensor" for lb in labels) + ")",
        "",
        "| criterion | " + " | ".join(labels) + " | bound | verdict |",
        "|---" * (len(labels) + 3) + "|",
    ]
    lines += ["| " + " | ".join(r) + " |" for r in _acceptance_rows(result)]
    lines += ["", result["limits"]["text"]]
    scan, per_seed = _contact_band_rows(result)
    for title, header, rows in (
        (
            "Contact-band design scan",
            ("part", "design", "configured", "cut", "noise/filtered", "steady state", "margin"),
            scan,
        ),
        (
            "Further seeds",
            ("seed", "observer", "unc v mm/s", "v cut", "w cut", "v noise", "w noise", "steady state"),
            per_seed,
        ),
    ):
        if rows:
            lines += ["", f"## {title}", "", "| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
            lines += ["| " + " | ".join(r) + " |" for r in rows]
    a = result["analysis"]
    lines += ["", "## Derived vs printed error systems", ""]
    lines += [f"- {r[0]} {r[1]}: **{r[2]}**: derived - printed = {r[3]}; {r[4]}" for r in _difference_rows(a)]
    lines += ["", "## Small-angle poles", ""]
    lines += [f"- {r[0]}: {r[1]}" for r in _pole_rows(a)]
    lines += ["", "## Parameter error (3.4)", ""]
    for p in result["parameter_error"]:
        lines.append(
            f"- m, J x{p['factor']}: force RMS {p['force_rms_N']:.3g} N, torque RMS {p['torque_rms_Nm']:.3g} "
            f"N m; fitted dm {p['fitted_dm_kg']:.3g} kg (predicted {p['dm_kg']:.3g}); force RMS after "
            f"removing dm (a - g): {p['force_rms_after_removing_dm_(a-g)_N']:.3g} N"
        )
    lines += ["", "## Fig 3.14", "", json.dumps(result["large_error"])]
    lines += ["", "## Torque range (3.31)", "", json.dumps(result["torque_range"])]
    lines += ["", "## Claims", ""]
    lines += [f"- {c.claim}: {c.verdict}: {c.measured} ({c.reason})" for c in result["claims"]]
    return "\n".join(lines) + "\n"


#: Readable forms of the named differences (each is checked against derived - printed at random points by
#: :func:`workbench.estimation.error_systems.compare_error_systems` before it gets its name).
_DIFFERENCE_FORMS = {
    "cross_sign": "[e x] J^-1 (mu - kv e sgn(e0))",
    "frame_rotation": "-e x omega",
}


def _difference_rows(analysis: Mapping[str, Any]) -> list[tuple[str, str, str, str, str]]:
    """(equation, states, term, expression, words), one row per equation and term."""
    rows: dict[tuple[str, str], list[Any]] = {}
    for eq, key in (("(3.29)", "differences_3_29"), ("(4.60)", "differences_4_60")):
        for d in analysis[key]:
            k = (eq, d["term"])
            if k not in rows:
                rows[k] = [[], _DIFFERENCE_FORMS.get(d["term"], d["expression"]), d["words"]]
            rows[k][0].append(d["state"])
    return [(eq, ", ".join(v[0]) + "'", term, v[1], v[2]) for (eq, term), v in rows.items()]


def _pole_rows(a: Mapping[str, Any]) -> list[tuple[str, str]]:
    same = a["torque_gains_for_same_poles"]
    return [
        (
            "force estimator poles (derived error system, thesis gains)",
            f"{', '.join(a['force_poles'])} (wn {a['force_natural_freq_rad_s']:.1f} rad/s, "
            f"zeta {a['force_damping_ratio']:.3f}); -3 dB at {a['force_bandwidth_3db_rad_s']:.0f} rad/s",
        ),
        (
            "torque estimator, small-angle linearisation, J = 0.9 g m^2 I",
            f"{', '.join(a['torque_small_angle_poles_J_0.9gm2'])} (wn {a['torque_natural_freq_rad_s']:.1f} "
            f"rad/s, zeta {a['torque_damping_ratio']:.3f})",
        ),
        ("same poles (thesis Section 3.5)", "holds" if a["same_poles_claim_holds"] else "does not hold"),
        (
            "torque gains that would give the position poles",
            f"kp = {same['kp_torque_N_m']:.4g} N m (thesis 0.16), kv = {same['kv_torque_N_m_s']:.4g} N m s "
            "(thesis 0.45): J e'' + (kv/2) e' + kp/(4J) e = J tau/2 against m x'' + kv x' + kp x = f",
        ),
        (
            "predicted velocity-error cut at 4 Hz (transfer functions)",
            ", ".join(f"{k} {v:.1f}x" for k, v in a["predicted_cut_at_4hz"].items()),
        ),
    ]


def _claims(result: Mapping[str, Any]) -> list[Claim]:
    a = result["analysis"]
    acc = result["acceptance"][result["main"]]
    poles = a["force_poles"]
    force_ok = all(
        abs(complex(p.replace(" ", "")).real + 200) < 1e-6
        and abs(abs(complex(p.replace(" ", "")).imag) - 100) < 1e-6
        for p in poles
    )
    tr = result["torque_range"]
    bound_ok = all(v["max_J_tau_est_over_kp_2"] <= 1.0 + 1e-9 for v in tr.values())
    inside = [v for v in tr.values() if v["fraction_of_kp_2"] < 1]
    tracked = [v["fraction_of_kp_2"] for v in inside if v["final_rel_error"] < ESTIMATE_STEADY_STATE_REL]
    lost = [v["fraction_of_kp_2"] for v in inside if v["final_rel_error"] >= ESTIMATE_STEADY_STATE_REL]
    range_verdict: Verdict = "refuted" if not bound_ok else ("confirmed" if not lost else "partly confirmed")
    noise = {n: acc["corrected"][n] for n in CORRECTED}
    raw_ok = all(
        v["velocity_noise_vs_raw_diff"] < 1 and v["omega_noise_vs_raw_diff"] < 1 for v in noise.values()
    )
    filt_ok = [
        n
        for n, v in noise.items()
        if v["velocity_noise_vs_filtered_diff"] < 1 and v["omega_noise_vs_filtered_diff"] < 1
    ]
    noise_txt = "; ".join(
        f"{n}: v {v['velocity_noise_vs_raw_diff']:.2f} ({v['velocity_noise_vs_filtered_diff']:.2f}), "
        f"omega {v['omega_noise_vs_raw_diff']:.2f} ({v['omega_noise_vs_filtered_diff']:.2f})"
        for n, v in noise.items()
    )
    same = a["torque_gains_for_same_poles"]
    tab = result["table"]
    unc, raw_d = tab["observer"], tab[ND_RAW]
    kinds = (
        ("velocity_rms_contact_m_s", 1e3, "mm/s", "v"),
        ("omega_rms_contact_rad_s", 1e3, "mrad/s", "omega"),
    )
    thesis_corrected = ("output-corrected (5.92/5.93)", IC_THESIS, IC)
    better = [tab[n][k] < unc[k] for n in thesis_corrected for k, *_ in kinds]
    as_diff = [tab[n][k] <= raw_d[k] for n in thesis_corrected for k, *_ in kinds]
    tracking_verdict: Verdict = (
        "confirmed"
        if all(better) and all(as_diff)
        else ("refuted" if not any(better) else "partly confirmed")
    )
    tracking_txt = "; ".join(
        f"{sym}: uncorrected {unc[k] * f:.2f}, raw differentiation {raw_d[k] * f:.2f}, "
        + ", ".join(f"{n} {tab[n][k] * f:.2f}" for n in thesis_corrected)
        + f" {u}"
        for k, f, u, sym in kinds
    )
    worse = [
        f"{n} ({sym} {tab[n][k] / raw_d[k]:.2f}x)"
        for n in thesis_corrected
        for k, _, _, sym in kinds
        if tab[n][k] > raw_d[k]
    ]
    tracking = Claim(
        "Corrected observer tracks the true velocity under contact",
        "Figs 5.22, 5.24 (Sections 5.1, 5.2)",
        "RMS velocity errors under hand shaking, thesis sensor: " + tracking_txt,
        tracking_verdict,
        "read as the thesis's comparison: every corrected observer (output correction, input correction "
        "with both second observers) below the uncorrected observer's error and at most raw numerical "
        "differentiation's, on both axes; "
        + (f"worse than raw differentiation: {', '.join(worse)}" if worse else "all are")
        + ". The uncorrected observer's 'serious discrepancies' are its bias kv f/(m kp) under contact",
    )
    return [
        tracking,
        Claim(
            "Force estimator poles at -200 +- 100i",
            "s = -200 +- 100i (Section 3.5)",
            f"{', '.join(poles)} (from the derived error system, m = 0.5 kg, kp = 25000 N/m, kv = 200 N s/m)",
            "confirmed" if force_ok else "refuted",
            "roots of m s^2 + kv s + kp from the linearised derived error system",
        ),
        Claim(
            "Orientation gains give the same poles (small-angle, J = 0.9 g m^2 I)",
            "same poles as the position case (Section 3.5)",
            f"{', '.join(a['torque_small_angle_poles_J_0.9gm2'])} (wn {a['torque_natural_freq_rad_s']:.1f} "
            f"rad/s, zeta {a['torque_damping_ratio']:.3f}) vs -200 +- 100i (wn "
            f"{a['force_natural_freq_rad_s']:.1f} rad/s, zeta {a['force_damping_ratio']:.3f})",
            "confirmed" if a["same_poles_claim_holds"] else "refuted",
            "the natural frequencies agree to 0.6 % but the damping does not: the small-angle error system "
            "is "
            "J e'' + (kv/2) e' + kp/(4J) e = J tau/2, so the position poles need kv = "
            f"{same['kv_torque_N_m_s']:.3g} N m s (and kp = {same['kp_torque_N_m']:.3g} N m), not 0.45",
        ),
        Claim(
            "Largest measurable torque kp/2",
            "|J tau_env| < kp/2 (3.31)",
            "; ".join(
                f"ramped to {v['fraction_of_kp_2']:g} kp/2: final error {v['final_rel_error']:.2e}, largest "
                f"|J tau_est| {v['max_J_tau_est_over_kp_2']:.4f} kp/2"
                for v in tr.values()
            ),
            range_verdict,
            "tau_est = (kp/2) J^-1 e sgn(e0) with |e| <= 1, so |J tau_est| never exceeds kp/2 (holds); "
            f"torques up to {max(tracked, default=0):g} kp/2 are measured"
            + (
                f", but at {min(lost):g} kp/2 the estimator loses the e0 > 0 equilibrium even under a 1 s "
                "ramp (|e| passes 1 and the sign flips): the usable range is below kp/2, as the thesis's "
                "'practical limit ... somewhat smaller' says"
                if lost
                else ""
            )
            + "; body held at rest, torque about (1, 1, 0)/sqrt(2)",
        ),
        Claim(
            "Corrected observer gives lower noise than numerical differentiation",
            "Figs 5.22, 5.24",
            "noise floor at rest / raw backward difference (/ 42.5 Hz filtered difference), thesis sensor: "
            + noise_txt,
            ("confirmed" if raw_ok and len(filt_ok) == len(noise) else "partly confirmed")
            if raw_ok
            else "refuted",
            "every corrected observer is quieter than raw numerical differentiation (the thesis's "
            "comparison); "
            + (
                f"quieter than the filtered difference too: {', '.join(filt_ok)}"
                if filt_ok
                else "none is quieter than the 5th-order 42.5 Hz filtered difference on both axes"
            ),
        ),
    ]


def _section(result: Mapping[str, Any], out: Path, quick: bool, elapsed_s: float) -> Section:
    a = result["analysis"]
    cfg = result["config"]
    acc = result["acceptance"][result["main"]]
    sen = result["sensor_models"]
    labels = list(result["acceptance"])
    lim = result["limits"]
    text = (
        (
            "QUICK RUN (--quick): thesis sensor only, no Kalman or zero-order-hold rows, no design scan or "
            "extra seeds, three parameter-error cases. Figures are final; the second sensor column is "
            "missing.\n\n"
            if quick
            else ""
        )
        + "Every estimator runs offline on the same simulator logs (PID hover of the (3.35) simulation body, "
        "same noise seeds) with the project's sensor model models/sensors/thesis.toml: white noise "
        f"{sen['thesis']['position_noise_m'] * 1e6:.3g} um and "
        f"{sen['thesis']['attitude_noise_rad'] * 1e6:.3g} urad per axis, no quantisation, A/D skew on (the "
        "calibrated thesis noise level of the identification stage). "
        + (
            "The acceptance table repeats the figures with the first pass's sensor (models/sensors/"
            "quantised_16bit.toml: 1 um, 10 urad, 16-bit quantisation, skew) as a second column. "
            if len(labels) > 1
            else ""
        )
        + f"First observer: the thesis gains kp = {cfg['gains'][0]:g} N/m, kv = {cfg['gains'][1]:g} N s/m, "
        f"kp = {cfg['gains'][2]:g} N m, kv = {cfg['gains'][3]:g} N m s (Section 3.5). Second observer of the "
        f"input-corrected velocity observer (not in the thesis; designed for the task): kp = "
        f"{cfg['second'][0]:g} N/m, kv = {cfg['second'][1]:g} N s/m, kp = {cfg['second'][2]:g} N m, kv = "
        f"{cfg['second'][3]:g} N m s. Tuned output-corrected observer (first observer chosen for the task): "
        f"kp = {cfg['tuned'][0]:g} N/m, kv = {cfg['tuned'][1]:g} N s/m (attitude: thesis gains). Velocity "
        "cuts are RMS errors under hand shaking (0.4-1.7 s, 0.5-4 Hz, 1 N and 0.01 N m RMS per axis, scored "
        "from 0.1 s) of the uncorrected thesis-gain observer over those of the corrected one; noise floors "
        "are standard deviations at rest.\n\n"
        f"Result with the thesis sensor: steady-state errors {acc['steady_state_rel_force']:.1e} (force) and "
        f"{acc['steady_state_rel_torque']:.1e} (torque), below 1 %. " + lim["text"]
    )
    cols = ("estimator", *TABLE_COLUMNS)
    table_rows = tuple(
        (name, *[_fmt(r.get(c)) for c in TABLE_COLUMNS]) for name, r in result["table"].items()
    )
    acc_cols = (
        "criterion",
        *[f"{lb} sensor" for lb in labels],
        "bound",
        "verdict (" + " / ".join(labels) + ")",
    )
    figs = result["figure_captions"]
    blocks = [
        Block("text", text),
        Block("table", "Acceptance (issue #4)", acc_cols, tuple(_acceptance_rows(result))),
        *_contact_band_blocks(result),
        Block("table", "Estimator comparison, thesis sensor (same logs, same seeds)", cols, table_rows),
        *[Block("figure", cap, path=name) for name, cap in figs],
        Block(
            "table",
            "Derived vs printed error systems: every term in which the derivation and the page differ",
            ("equation", "rates", "term", "derived - printed", "explanation"),
            tuple(_difference_rows(a)),
        ),
        Block(
            "text",
            "The derived (3.29) is mu' = tau - (kp/2) J^-1 e s, e0' = -1/2 e^T J^-1 (mu - kv e s), e' = "
            "1/2 [e0 I + [e x]] J^-1 (mu - kv e s) - e x omega with e = q (x) conj(q_hat) (vector part "
            "inertial). The page prints [e0 I - [e x]] and no e x omega; the two differences together are "
            "exactly w_obs x e, so the printed form is right only when the observer frame's angular velocity "
            "is parallel to e (e.g. zero). (4.60), the unit sphere, differs in the same two terms.",
        ),
        Block("table", "Frequency response and small-angle poles", ("item", "value"), tuple(_pole_rows(a))),
        Block(
            "table",
            "Parameter error (Section 3.4), hand shaking, thesis sensor",
            (
                "m, J factor",
                "dm kg",
                "force RMS N",
                "torque RMS N m",
                "fitted dm kg",
                "force RMS without dm(a-g) N",
            ),
            tuple(
                (
                    f"{p['factor']:g}",
                    f"{p['dm_kg']:.3g}",
                    f"{p['force_rms_N']:.3g}",
                    f"{p['torque_rms_Nm']:.3g}",
                    f"{p['fitted_dm_kg']:.3g}",
                    f"{p['force_rms_after_removing_dm_(a-g)_N']:.3g}",
                )
                for p in result["parameter_error"]
            ),
        ),
        Block(
            "text",
            f"Stage wall time {elapsed_s:.0f} s ({'quick' if quick else 'default'}). Fig 3.14: initial "
            f"observer error {result['large_error']['initial_error_deg']:.0f} deg, torque estimate within "
            f"5 % {result['large_error']['time_to_within_5pct_after_step_s']:.3g} s after the step.",
        ),
    ]
    inputs = {
        str(p.relative_to(ROOT)): file_sha256(p)
        for p in [
            MODELS / "observers.toml",
            MODELS / "simulation_flotor.toml",
            *[f for _, f in SENSOR_FILES],
            *[SCENARIOS / f"estimator_{n}.toml" for n in SCENARIO_NAMES],
        ]
    }
    return Section(
        key="estimators",
        title="Force and torque estimators and corrected observers (Chapters 3 and 5)",
        command=f"python -m workbench.studies.estimators {out}{' --quick' if quick else ''}",
        inputs=inputs,
        blocks=tuple(blocks),
        claims=tuple(result["claims"]),
        quick=quick,
    )


def _contact_band_rows(result: Mapping[str, Any]) -> tuple[list[tuple[str, ...]], list[tuple[str, ...]]]:
    """Rows of the design-scan and extra-seed tables (empty in a quick run)."""
    scan: list[tuple[str, ...]] = [
        (
            d["part"],
            ", ".join(f"{k} {v:g}" for k, v in d["design"].items()),
            "yes" if d["configured"] else "",
            f"{d['cut']:.1f}x",
            f"{d['noise_vs_filtered_diff']:.3f}",
            f"{d['steady_state_rel']:.2e}",
            f"{d['margin']:+.3f}" + (" (largest)" if d["best_margin"] else ""),
        )
        for d in result.get("design_scan", [])
    ]
    seeds = result.get("seeds") or {"per_seed": []}
    per_seed: list[tuple[str, ...]] = [
        (
            str(p["seed_offset"]),
            name,
            f"{p['uncorrected_velocity_rms_m_s'] * 1e3:.2f}",
            f"{p[name]['velocity_cut']:.1f}x",
            f"{p[name]['omega_cut']:.1f}x",
            f"{p[name]['velocity_noise_vs_raw_diff']:.2f}; {p[name]['velocity_noise_vs_filtered_diff']:.2f}",
            f"{p[name]['omega_noise_vs_raw_diff']:.2f}; {p[name]['omega_noise_vs_filtered_diff']:.2f}",
            "{:.2e}; {:.2e}".format(*p["contact_band_steady_state_rel"]) if name == CB else "-",
        )
        for p in seeds["per_seed"]
        for name in ROBUST_ROWS
    ]
    return scan, per_seed


def _contact_band_blocks(result: Mapping[str, Any]) -> list[Block]:
    scan, per_seed = _contact_band_rows(result)
    if not scan:
        return [
            Block("text", "Design scan and extra-seed check of the contact-band observer: full study only.")
        ]
    return [
        Block(
            "table",
            "Contact-band observer: design scan, worst case over the design logs (hand shaking, rest and "
            "constant wrench at seed offsets "
            + ", ".join(str(o) for o in DESIGN_SEED_OFFSETS)
            + "; thesis sensor; "
            + (
                "the configured values are its choice)"
                if all(d["configured"] for d in result["design_scan"] if d["best_margin"])
                else "WARNING: the configured values are not its choice)"
            ),
            (
                "part",
                "design",
                "configured",
                "velocity-error cut",
                "noise floor / filtered diff",
                "steady-state error, constant wrench",
                "margin min(cut/10 - 1, 1 - noise ratio, 1 - error/1%)",
            ),
            tuple(scan),
        ),
        Block(
            "table",
            "Corrected observers on the validation logs (seed offsets "
            + ", ".join(str(o) for o in VALIDATION_SEED_OFFSETS)
            + ", on which no design was chosen)",
            (
                "seed offset",
                "observer",
                "uncorrected v RMS mm/s",
                "linear cut",
                "angular cut",
                "v noise / diff (raw; filtered)",
                "omega noise / diff (raw; filtered)",
                "constant-wrench error (force; torque)",
            ),
            tuple(per_seed),
        ),
    ]


def _limits(result: Mapping[str, Any]) -> dict[str, Any]:
    """Which velocity-cut criteria fail with the thesis sensor, what limits them, what would reach them."""
    acc = result["acceptance"][result["main"]]
    table = result["table"]
    fails = [
        f"{n} ({kind} {acc['corrected'][n][f'{key}_error_reduction']:.1f}x)"
        for n in CORRECTED
        for kind, key in (("linear", "velocity"), ("angular", "omega"))
        if not acc["corrected"][n][f"{key}_pass_10x"]
    ]
    passes = [
        f"{n} ({kind} {acc['corrected'][n][f'{key}_error_reduction']:.1f}x)"
        for n in CORRECTED
        for kind, key in (("linear", "velocity"), ("angular", "omega"))
        if acc["corrected"][n][f"{key}_pass_10x"]
    ]
    ic = table[IC]
    tuned = table[TUNED_OC]
    met = acc["met_by"]
    cbc = result["config"]["contact_band"]
    seeds = result.get("seeds")
    if seeds:
        w = seeds["worst"][CB]
        n_seeds = len(seeds["per_seed"])
        seed_txt = (
            f"On the {n_seeds} validation logs (other noise and hand-shaking seeds, on which nothing was "
            "chosen) its cuts are "
            f"{w['velocity_cut_min']:.1f}-{w['velocity_cut_max']:.1f}x (linear) and "
            f"{w['omega_cut_min']:.0f}-{w['omega_cut_max']:.0f}x (angular), its noise floor is at most "
            f"{w['noise_vs_filtered_diff_max']:.2f} of the filtered difference's, and its constant-wrench "
            f"error at most {w['steady_state_rel_max']:.2%}. "
        )
        failed = [p for p in seeds["per_seed"] if not _validation_pass(p)]
        seed_txt += (
            f"It fails a criterion on {len(failed)} of them: "
            + "; ".join(
                f"offset {p['seed_offset']} (uncorrected error {p['uncorrected_velocity_rms_m_s'] * 1e3:.1f} "
                f"mm/s): {', '.join(_validation_failures(p))}"
                for p in failed
            )
            + (
                ". Its contact is weaker than the study's own (smaller uncorrected error), and every cut "
                "scales with the contact's amplitude. "
                if all(
                    p["uncorrected_velocity_rms_m_s"] < table["observer"]["velocity_rms_contact_m_s"]
                    for p in failed
                )
                else ". "
            )
            if failed
            else "It meets every criterion on all of them. "
        )
    else:
        seed_txt = "(The extra-seed check runs in the full study only.) "
    cb = acc["corrected"][CB]
    scan = result.get("design_scan", [])
    chosen = [d for d in scan if d["best_margin"]]
    scan_check = (
        "; the configured values are the scan's choice"
        if chosen and all(d["configured"] for d in chosen)
        else ("; WARNING: the configured values are not the scan's choice" if chosen else "; full study only")
    )
    task = [
        d
        for d in scan
        if d["part"] == "angular"
        and d["design"]["torque_rms_N_m"] == 0.01
        and d["design"]["torque_walk_N_m_per_sqrt_s"] == cbc["torque_walk_N_m_per_sqrt_s"]
    ]
    task_txt = (
        f", which widens the filter: {task[0]['cut']:.0f}x cut, noise floor "
        f"{task[0]['noise_vs_filtered_diff']:.1f}x the filtered difference's"
        if task
        else ""
    )
    task = result["config"]["task"]
    sixteen = result["acceptance"].get("16-bit")
    sixteen_txt = ""
    if sixteen is not None:
        oc16 = sixteen["corrected"]["output-corrected (5.92/5.93)"]
        noise16 = result["sensor_models"]["16-bit"]["position_noise_m"] * 1e6
        sixteen_txt = (
            f"With less position noise (the 16-bit column, {noise16:.2g} um) the thesis's output correction "
            f"cuts the linear error {oc16['velocity_error_reduction']:.1f}x. "
        )
    att_noise_urad = result["sensor_models"]["thesis"]["attitude_noise_rad"] * 1e6
    margins = [d["margin"] for d in chosen]
    margin_txt = (
        f"The margins are thin: the chosen designs keep {min(margins):.1%} on their tightest criterion over "
        "the design logs. "
        if margins
        else ""
    )
    text = (
        "10x cut reached: "
        + (", ".join(passes) if passes else "none")
        + ". Not reached: "
        + (", ".join(fails) if fails else "none")
        + ". All four velocity criteria (both cuts >= 10x; both noise floors below raw and below filtered "
        "differentiation) are met by: "
        + (", ".join(met) if met else "none")
        + ". The contact-band observer (workbench.estimation.contact_band_observer, [contact_band] of models/"
        "observers.toml; not in the thesis) is a steady-state Kalman filter in which the environment wrench "
        "is a constant part (a random walk: the integrator that removes the bias under a constant wrench) "
        "plus white noise through a Butterworth low-pass of order "
        f"{cbc['order']} at {cbc['cutoff_hz']:g} Hz (the task's band is {task['f_low_hz']:g}-"
        f"{task['f_high_hz']:g} Hz): it knows the contact's band, "
        "which the thesis's estimator does not, and its velocity is corrected by its own wrench estimate "
        "(input correction in one observer). Its linear "
        f"design assumes {cbc['force_rms_N']:g} N RMS (the task declares {task['force_rms_N']:g} N) and a "
        "constant part walking at "
        f"{cbc['force_walk_N_per_sqrt_s']:g} N/sqrt(s), and reaches {cb['velocity_error_reduction']:.1f}x "
        f"with a noise floor {cb['velocity_noise_vs_filtered_diff']:.2f} of the filtered difference's; its "
        f"angular design assumes {cbc['torque_rms_N_m']:g} N m (the task declares "
        f"{task['torque_rms_N_m']:g} N m{task_txt}) and a "
        "walk of "
        f"{cbc['torque_walk_N_m_per_sqrt_s']:g} N m/sqrt(s), and "
        f"reaches {cb['omega_error_reduction']:.1f}x with a noise floor "
        f"{cb['omega_noise_vs_filtered_diff']:.2f} of the filtered difference's. The band RMS and walk of "
        "each part are the values of the design scan that keep the largest worst-case margin on the three "
        "criteria over the design logs (seed offsets "
        + ", ".join(str(o) for o in DESIGN_SEED_OFFSETS)
        + "; scan table"
        + scan_check
        + "), so the figures above, on the study's own log (offset 0), are in-sample. "
        + seed_txt
        + margin_txt
        + "Why the thesis-structure observers stop short: the position noise "
        f"({result['sensor_models']['thesis']['position_noise_m'] * 1e6:.3g} um per axis): at rest the "
        "corrected "
        f"velocities already carry {ic['velocity_noise_m_s'] * 1e3:.2f} mm/s (input-corrected) and "
        f"{tuned['velocity_noise_m_s'] * 1e3:.2f} mm/s (tuned output-corrected) of noise, against the "
        f"{table['observer']['velocity_rms_contact_m_s'] * 1e3:.1f} mm/s error of the uncorrected observer "
        "under contact. Output correction is x_hat', a second-order filtered derivative of the position "
        "whose error to the contact force is s/(m s^2 + kv s + kp): lowering kv cuts the noise and raises "
        "that error; the best pair (the tuned row, found by search) still stops short. Input correction "
        "cannot filter the noise below the first observer's bandwidth (the force estimate feeds the noise's "
        "apparent acceleration into the second observer), so its noise floor is set by the first observer, "
        "and the designed second observer (kp2/kv2 large, cut ~ kp2/(kv2 omega)) trades the remaining error "
        "against that floor. A Kalman filter with a random-walk wrench does no better (its row): without the "
        "band it must keep a wide bandwidth. The uncorrected error grows with the contact force (it is "
        f"about kv f/(m kp) = {task['bias_m_s_per_N']:.3f} (m/s)/N) while the corrected errors are set by "
        "the noise, so every cut scales with the contact's amplitude: the 10x figure is a statement about "
        "this task and sensor. "
        + sixteen_txt
        + f"With this sensor's small attitude noise ({att_noise_urad:.2g} urad) raw differentiation of the "
        "attitude is itself "
        f"accurate under contact ({table[ND_RAW]['omega_rms_contact_rad_s'] * 1e3:.2f} mrad/s RMS error)."
    )
    return {"fails": fails, "passes": passes, "text": text}


def _task(ctx: Mapping[str, Any]) -> dict[str, float]:
    """What the hand-shaking scenario declares (RMS per axis, band) and the uncorrected observer's bias per
    newton of contact force, kv / (m kp) ((3.27) through (5.92))."""
    (hs,) = [e for e in ctx["scenarios"]["hand_shaking"].environment if hasattr(e, "f_high_hz")]
    g = ctx["cfg"].gains
    return {
        "force_rms_N": float(hs.rms[0]),
        "torque_rms_N_m": float(hs.rms[3]),
        "f_low_hz": float(hs.f_low_hz),
        "f_high_hz": float(hs.f_high_hz),
        "bias_m_s_per_N": g.kv_force / (ctx["flotor"].mass * g.kp_force),
    }


def run_study(out_dir: str | Path, quick: bool = False) -> dict[str, Any]:
    """Run the whole study; write figures, ``estimator_table.json``, ``estimator_table.md`` and
    ``section.json`` (report key ``estimators``) to ``out_dir``.

    ``quick`` drops the second sensor column, the Kalman and zero-order-hold rows and two parameter-error
    cases. Returns the result dictionary (also in the JSON).
    """
    import time

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ctx = _load(quick)
    tabs = {label: _table(ctx, label) for label in ctx["labels"]}
    main_tab = tabs[ctx["main"]]
    analysis = _analysis(ctx)
    figs = [
        (_fig_impulse_step(ctx, out, "force"), "Fig 3.12: force impulse (x) and step (y), thesis sensor"),
        (_fig_impulse_step(ctx, out, "torque"), "Fig 3.13: torque impulse (x) and step (y), thesis sensor"),
    ]
    name, large = _fig_large_error(ctx, out)
    figs.append((name, "Fig 3.14: torque estimator from a 140 deg initial observer error"))
    figs += [
        (
            _fig_velocity(ctx, main_tab["runs"], out, angular=True),
            "Fig 5.22: output-corrected angular velocity (5.93) under hand shaking",
        ),
        (
            _fig_velocity(ctx, main_tab["runs"], out, angular=False),
            "Fig 5.24: input-corrected velocity (5.2), designed second observer, under hand shaking",
        ),
        (
            _fig_velocity_errors(ctx, main_tab["runs"], out),
            "Velocity errors under hand shaking: the thesis's corrections and the contact-band observer",
        ),
        (_fig_bode(analysis, out), "Force estimator frequency response kp/(m s^2 + kv s + kp), thesis gains"),
    ]
    perr = _parameter_error(ctx, quick)
    figs.append((_fig_parameter_error(perr, out), "Parameter-error study (Section 3.4)"))
    cfg = ctx["cfg"]

    def gains(g: ObserverGains) -> tuple[float, float, float, float]:
        return (g.kp_force, g.kv_force, g.kp_torque, g.kv_torque)

    result: dict[str, Any] = {
        "main": ctx["main"],
        "table": main_tab["rows"],
        "tables_by_sensor": {lb: t["rows"] for lb, t in tabs.items()},
        "acceptance": {lb: _acceptance(t["rows"]) for lb, t in tabs.items()},
        "analysis": analysis,
        "parameter_error": perr,
        "large_error": large,
        "torque_range": _torque_range(ctx),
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
        "seeds": None if quick else _seed_study(ctx),
        "design_scan": [] if quick else _design_scan(ctx),
        "quick": quick,
    }
    result["limits"] = _limits(result)
    result["claims"] = _claims(result)
    elapsed = time.perf_counter() - t0
    result["elapsed_s"] = elapsed
    result_json = {k: v for k, v in result.items() if k not in ("claims", "figure_captions")}
    result_json["claims"] = [c.__dict__ for c in result["claims"]]
    result_json["analysis"] = {k: v for k, v in analysis.items() if k != "force_bode"}
    (out / "estimator_table.json").write_text(dumps(result_json))
    (out / "estimator_table.md").write_text(_markdown(result))
    write_section(out, _section(result, out, quick, elapsed))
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


if __name__ == "__main__":
    raise SystemExit(main())
