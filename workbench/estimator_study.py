"""The estimator study: thesis Figs 3.12-3.14, 5.22, 5.24, the parameter-error study (3.4) and one table.

Every estimator runs offline on the same simulator logs (same measurements, same noise seeds):
the force/torque observers of :mod:`workbench.observers` (first-order-hold measurement, and the
zero-order-hold variant), the corrected velocity observers of :mod:`workbench.corrected_observers`, and the
baselines of :mod:`workbench.baselines`. Scenarios are ``models/scenarios/estimator_*.toml``; gains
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

``python -m workbench.estimator_study OUT_DIR [--quick]`` writes figures (PNG), ``estimator_table.json`` and
``estimator_table.md`` into ``OUT_DIR``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from workbench import error_systems as es
from workbench.baselines import (
    kalman_filter,
    load_baseline_config,
    momentum_observer,
    numerical_differentiation,
)
from workbench.corrected_observers import run_corrected, velocity_error_transfers
from workbench.observers import (
    EstimatorModel,
    ObserverGains,
    load_observer_config,
    run_estimator,
)
from workbench.rigid_body import load_flotor
from workbench.simulate import load_scenario, simulate
from workbench.tolerances import ESTIMATE_STEADY_STATE_REL, SETTLING_BAND_REL

__all__ = ["main", "run_study", "settling_time"]

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
SCENARIOS = MODELS / "scenarios"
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


def _load(quick: bool) -> dict[str, Any]:
    cfg = load_observer_config(MODELS / "observers.toml")
    bcfg = load_baseline_config(MODELS / "observers.toml")
    flotor = load_flotor(MODELS / "simulation_flotor.toml")
    names = (
        "force_impulse_step",
        "torque_impulse_step",
        "torque_large_error",
        "hand_shaking",
        "constant",
        "rest",
    )
    scns = {n: load_scenario(SCENARIOS / f"estimator_{n}.toml") for n in names}
    logs = {}
    for n, s in scns.items():
        log.info("simulating %s", s.name)
        logs[n] = simulate(s).signals
    return {"cfg": cfg, "bcfg": bcfg, "flotor": flotor, "scenarios": scns, "logs": logs, "quick": quick}


def _estimators(ctx: dict[str, Any], name: str) -> dict[str, dict[str, np.ndarray]]:
    """Every estimator on one log: wrench_est (N, 6) and, where provided, velocity / omega_body."""
    s = ctx["logs"][name]
    scn = ctx["scenarios"][name]
    model = EstimatorModel(ctx["flotor"], ctx["cfg"])
    c = run_corrected(s, model)
    c_zoh = run_corrected(s, model.with_config(measurement_hold="zoh"))
    g = ctx["cfg"].gains
    g2 = ObserverGains.create(4 * g.kp_force, 2 * g.kv_force, 4 * g.kp_torque, 2 * g.kv_torque)
    c_fast = run_corrected(s, model.with_config(second_gains=g2))
    nd = numerical_differentiation(s, ctx["flotor"], ctx["bcfg"])
    out = {
        "observer": {"wrench_est": c["wrench_est"], "velocity": c["velocity"], "omega_body": c["omega_body"]},
        "observer (zoh measurement)": {
            "wrench_est": c_zoh["wrench_est"],
            "velocity": c_zoh["velocity"],
            "omega_body": c_zoh["omega_body"],
        },
        "output-corrected (5.92/5.93)": {
            "velocity": c["velocity_output_corrected"],
            "omega_body": c["omega_body_output_corrected"],
        },
        "input-corrected (5.2)": {
            "velocity": c["velocity_input_corrected"],
            "omega_body": c["omega_body_input_corrected"],
        },
        "input-corrected, 2x-bandwidth 2nd observer": {
            "velocity": c_fast["velocity_input_corrected"],
            "omega_body": c_fast["omega_body_input_corrected"],
        },
        "numerical differentiation (filtered)": nd,
        "numerical differentiation (raw backward difference)": {
            "velocity": nd["velocity_raw"],
            "omega_body": _raw_omega_body(s),
        },
        "momentum observer (differentiated v)": momentum_observer(
            s, ctx["flotor"], ctx["bcfg"], "differentiated"
        ),
        "momentum observer (true v, upper bound)": momentum_observer(s, ctx["flotor"], ctx["bcfg"], "true"),
        "Kalman (random-walk wrench)": kalman_filter(
            s, ctx["flotor"], ctx["bcfg"], scn.sensor.position_noise_m, scn.sensor.attitude_noise_rad
        ),
    }
    out["_corrected"] = c
    return out


def _raw_omega_body(s: Mapping[str, np.ndarray]) -> np.ndarray:
    from workbench.quaternion import quat_conjugate, quat_log, quat_multiply, rotation_matrix

    Q = np.asarray(s["attitude_measured"], dtype=float)
    w = np.zeros((Q.shape[0], 3))
    for k in range(1, Q.shape[0]):
        w_I = np.asarray(quat_log(quat_multiply(Q[k], quat_conjugate(Q[k - 1])))) * 500.0
        w[k] = np.asarray(rotation_matrix(Q[k])).T @ w_I
    return w


def _table(ctx: dict[str, Any]) -> dict[str, Any]:
    runs = {
        n: _estimators(ctx, n)
        for n in ("hand_shaking", "constant", "rest", "force_impulse_step", "torque_impulse_step")
    }
    logs = ctx["logs"]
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
            cst, lc = runs["constant"][est]["wrench_est"], logs["constant"]
            tail = lc["t"] >= lc["t"][-1] - 0.5
            true = lc["wrench_env"][-1]
            rel = np.abs(cst[tail].mean(axis=0) - true) / np.abs(true)
            r["force_steady_state_rel"] = float(rel[:3].max())
            r["torque_steady_state_rel"] = float(rel[3:].max())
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
            r["velocity_rms_contact_m_s"] = _rms(sh["velocity"][k] - lg["velocity"][k])
            r["omega_rms_contact_rad_s"] = _rms(sh["omega_body"][k] - lg["omega_body"][k])
            lr = logs["rest"]
            kr = lr["t"] >= 0.2
            rv = runs["rest"][est]
            r["velocity_noise_m_s"] = float(np.std(rv["velocity"][kr] - lr["velocity"][kr], axis=0).max())
            r["omega_noise_rad_s"] = float(np.std(rv["omega_body"][kr] - lr["omega_body"][kr], axis=0).max())
        rows[est] = r
    return {"rows": rows, "runs": runs}


def _acceptance(rows: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    obs = rows["observer"]
    unc_v, unc_w = obs["velocity_rms_contact_m_s"], obs["omega_rms_contact_rad_s"]
    nd = rows["numerical differentiation (filtered)"]
    raw = rows["numerical differentiation (raw backward difference)"]
    acc: dict[str, Any] = {
        "steady_state_rel_force": obs["force_steady_state_rel"],
        "steady_state_rel_torque": obs["torque_steady_state_rel"],
        "steady_state_pass": bool(
            max(obs["force_steady_state_rel"], obs["torque_steady_state_rel"]) < ESTIMATE_STEADY_STATE_REL
        ),
        "corrected": {},
    }
    for name in (
        "output-corrected (5.92/5.93)",
        "input-corrected (5.2)",
        "input-corrected, 2x-bandwidth 2nd observer",
    ):
        r = rows[name]
        acc["corrected"][name] = {
            "velocity_error_reduction": unc_v / r["velocity_rms_contact_m_s"],
            "omega_error_reduction": unc_w / r["omega_rms_contact_rad_s"],
            "reduction_pass_10x": bool(
                unc_v / r["velocity_rms_contact_m_s"] >= 10 and unc_w / r["omega_rms_contact_rad_s"] >= 10
            ),
            "velocity_noise_vs_filtered_diff": r["velocity_noise_m_s"] / nd["velocity_noise_m_s"],
            "omega_noise_vs_filtered_diff": r["omega_noise_rad_s"] / nd["omega_noise_rad_s"],
            "velocity_noise_vs_raw_diff": r["velocity_noise_m_s"] / raw["velocity_noise_m_s"],
            "omega_noise_vs_raw_diff": r["omega_noise_rad_s"] / raw["omega_noise_rad_s"],
        }
    return acc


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
        "velocity_error_gain_at_4hz": {k: float(abs(v(2j * np.pi * 4))) for k, v in vt.items()},
    }


# ------------------------------------------------------------------------------------------------ figures


def _fig_impulse_step(ctx: dict[str, Any], out: Path, kind: str) -> str:
    name = f"{kind}_impulse_step"
    s = ctx["logs"][name]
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
    s = ctx["logs"]["torque_large_error"]
    model = EstimatorModel(ctx["flotor"], ctx["cfg"])
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    r = run_estimator(s, model, attitude_error=LARGE_ERROR_RAD * axis)
    t = s["t"]
    e = r["state_after"]
    from workbench.quaternion import quat_conjugate, quat_multiply

    eq = np.array(
        [
            np.asarray(quat_multiply(q, quat_conjugate(qh)))
            for q, qh in zip(s["attitude_measured"], e[:, 19:23], strict=True)
        ]
    )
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
    s = ctx["logs"]["hand_shaking"]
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
        ax[2].plot(t, c["velocity_input_corrected"][:, 0], label="input-corrected (5.2)")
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
    s = ctx["logs"]["hand_shaking"]
    t = s["t"]
    k = t >= SKIP_S
    base = EstimatorModel(ctx["flotor"], ctx["cfg"])
    v = np.asarray(s["velocity"])
    a = np.gradient(v, t, axis=0)
    g = np.array([0.0, 0.0, -ctx["cfg"].gravity_m_s2])
    from workbench.quaternion import rotation_matrix

    Rs = np.array([np.asarray(rotation_matrix(q)) for q in s["attitude"]])
    out = []
    factors = (0.8, 1.2) if quick else (0.8, 0.9, 1.1, 1.2)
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


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:.3g}"
    return str(v)


def _markdown(result: Mapping[str, Any]) -> str:
    cols = [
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
    ]
    lines = [
        "# Estimator comparison (same logs, same seeds)",
        "",
        "| estimator | " + " | ".join(cols) + " |",
        "|---" * (len(cols) + 1) + "|",
    ]
    for name, r in result["table"].items():
        lines.append(f"| {name} | " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
    a = result["analysis"]
    acc = result["acceptance"]
    lines += [
        "",
        "## Acceptance",
        "",
        f"- steady-state error, constant wrench: force {acc['steady_state_rel_force']:.2e}, torque "
        f"{acc['steady_state_rel_torque']:.2e} (bound {ESTIMATE_STEADY_STATE_REL}): "
        f"{'PASS' if acc['steady_state_pass'] else 'FAIL'}",
    ]
    for n, c in acc["corrected"].items():
        lines.append(
            f"- {n}: velocity error cut {c['velocity_error_reduction']:.1f}x, "
            f"angular {c['omega_error_reduction']:.1f}x "
            f"({'PASS' if c['reduction_pass_10x'] else 'FAIL'} >= 10x); noise / filtered differentiation: "
            f"{c['velocity_noise_vs_filtered_diff']:.2f} (v), "
            f"{c['omega_noise_vs_filtered_diff']:.2f} (omega); "
            f"noise / raw differentiation: {c['velocity_noise_vs_raw_diff']:.2f}, "
            f"{c['omega_noise_vs_raw_diff']:.2f}"
        )
    lines += ["", "## Derived vs printed error systems", ""]
    for d in a["differences_3_29"]:
        lines.append(f"- (3.29) {d['state']}: **{d['term']}**: {d['words']} (expression in the JSON)")
    for d in a["differences_4_60"]:
        lines.append(f"- (4.60) {d['state']}: **{d['term']}**")
    lines += [
        "",
        "## Small-angle poles",
        "",
        f"- force estimator poles: {', '.join(a['force_poles'])} "
        f"(wn {a['force_natural_freq_rad_s']:.1f} rad/s,"
        f" zeta {a['force_damping_ratio']:.3f})",
        f"- torque estimator, J = 0.9 g m^2 I, linearised: "
        f"{', '.join(a['torque_small_angle_poles_J_0.9gm2'])} "
        f"(wn {a['torque_natural_freq_rad_s']:.1f} rad/s, zeta {a['torque_damping_ratio']:.3f})",
        f"- thesis claim 'same poles': {'HOLDS' if a['same_poles_claim_holds'] else 'DOES NOT HOLD'}",
        "",
        "## Parameter error (3.4)",
        "",
    ]
    for p in result["parameter_error"]:
        lines.append(
            f"- m, J x{p['factor']}: force RMS {p['force_rms_N']:.3g} N, torque RMS {p['torque_rms_Nm']:.3g} "
            f"N m; fitted dm {p['fitted_dm_kg']:.3g} kg (predicted {p['dm_kg']:.3g}); force RMS after "
            f"removing dm (a - g): {p['force_rms_after_removing_dm_(a-g)_N']:.3g} N"
        )
    lines += ["", "## Fig 3.14", "", json.dumps(result["large_error"])]
    return "\n".join(lines) + "\n"


def run_study(out_dir: str | Path, quick: bool = False) -> dict[str, Any]:
    """Run the whole study; write figures, ``estimator_table.json`` and ``estimator_table.md`` to ``out_dir``.

    ``quick`` trims the parameter-error study to two cases. Returns the result dictionary (also in the JSON).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ctx = _load(quick)
    tab = _table(ctx)
    analysis = _analysis(ctx)
    figs = [
        _fig_impulse_step(ctx, out, "force"),
        _fig_impulse_step(ctx, out, "torque"),
        _fig_velocity(ctx, tab["runs"], out, angular=True),
        _fig_velocity(ctx, tab["runs"], out, angular=False),
        _fig_bode(analysis, out),
    ]
    name, large = _fig_large_error(ctx, out)
    figs.append(name)
    result: dict[str, Any] = {
        "table": tab["rows"],
        "acceptance": _acceptance(tab["rows"]),
        "analysis": analysis,
        "parameter_error": _parameter_error(ctx, quick),
        "large_error": large,
        "figures": figs,
        "quick": quick,
    }
    result_json = dict(result)
    result_json["analysis"] = {k: v for k, v in analysis.items() if k != "force_bode"}
    (out / "estimator_table.json").write_text(json.dumps(result_json, indent=1, default=_json_default))
    (out / "estimator_table.md").write_text(_markdown(result))
    log.info("estimator study written to %s", out)
    return result


def _json_default(x: Any) -> Any:
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x)}")


def main(argv: list[str] | None = None) -> int:
    """CLI: ``python -m workbench.estimator_study OUT_DIR [--quick]``."""
    ap = argparse.ArgumentParser(
        prog="python -m workbench.estimator_study", description=__doc__.split("\n")[0]
    )
    ap.add_argument("out_dir")
    ap.add_argument("--quick", action="store_true", help="trimmed parameter-error study")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    run_study(args.out_dir, quick=args.quick)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
