"""Scoring the estimators against the simulator's truth: settling time, steady-state error, noise floors,
velocity errors, the per-sensor table of every estimator and the acceptance against the estimator targets
drawn from it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from workbench.core.tolerances import ESTIMATE_STEADY_STATE_REL, SETTLING_BAND_REL
from workbench.studies.estimators.runs import (
    CB,
    IC,
    IC_THESIS,
    ND,
    ND_RAW,
    SKIP_S,
    TUNED_OC,
    TUNED_OC_UNCORRECTED,
    rms,
    run_estimators,
)

__all__ = [
    "CORRECTED",
    "REDUCTION_TARGET",
    "acceptance",
    "score_table",
    "settling_time",
    "steady_state_error",
    "velocity_scores",
]

#: Velocity-error cut over the uncorrected observer asked of the corrected observers (the velocity target).
REDUCTION_TARGET = 10.0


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


def velocity_scores(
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
        "velocity_rms_contact_m_s": rms(contact["velocity"][k] - contact_log["velocity"][k]),
        "omega_rms_contact_rad_s": rms(contact["omega_body"][k] - contact_log["omega_body"][k]),
        "velocity_noise_m_s": float(np.std(rest["velocity"][kr] - rest_log["velocity"][kr], axis=0).max()),
        "omega_noise_rad_s": float(np.std(rest["omega_body"][kr] - rest_log["omega_body"][kr], axis=0).max()),
    }


def steady_state_error(est: Mapping[str, np.ndarray], lc: Mapping[str, np.ndarray]) -> np.ndarray:
    """Relative error of the mean estimate over the last 0.5 s of the constant-wrench log, per component."""
    tail = lc["t"] >= lc["t"][-1] - 0.5
    true = lc["wrench_env"][-1]
    return np.asarray(np.abs(est["wrench_est"][tail].mean(axis=0) - true) / np.abs(true))


def score_table(ctx: dict[str, Any], label: str) -> dict[str, Any]:
    """Every estimator scored on one sensor's logs: ``rows`` (estimator -> metrics of the module docstring)
    and ``runs`` (scenario -> estimator -> estimates; the torque large-error log is not scored)."""
    logs = ctx["logs"][label]
    runs = {n: run_estimators(ctx, label, n) for n in logs if n != "torque_large_error"}
    rows: dict[str, dict[str, Any]] = {}
    for est in runs["hand_shaking"]:
        if est.startswith("_"):
            continue
        r: dict[str, Any] = {}
        sh, lg = runs["hand_shaking"][est], logs["hand_shaking"]
        k = lg["t"] >= SKIP_S
        if "wrench_est" in sh:
            err = sh["wrench_est"][k] - lg["wrench_env"][k]
            r["force_rms_N"] = rms(err[:, :3])
            r["force_peak_N"] = float(np.abs(err[:, :3]).max())
            r["torque_rms_Nm"] = rms(err[:, 3:])
            r["torque_peak_Nm"] = float(np.abs(err[:, 3:]).max())
            rest = runs["rest"][est]["wrench_est"][logs["rest"]["t"] >= 0.2]
            r["force_noise_N"] = float(np.std(rest[:, :3], axis=0).max())
            r["torque_noise_Nm"] = float(np.std(rest[:, 3:], axis=0).max())
            rel = steady_state_error(runs["constant"][est], logs["constant"])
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
            r.update(velocity_scores(sh, lg, runs["rest"][est], logs["rest"]))
        rows[est] = r
    return {"rows": rows, "runs": runs}


CORRECTED = ("output-corrected (5.92/5.93)", TUNED_OC, IC, IC_THESIS, CB)


def acceptance(rows: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The estimator targets' criteria from one sensor's table (cuts: against the thesis-gain uncorrected
    observer)."""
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
