"""The estimator study's figures (matplotlib, Agg): Figs 3.12-3.14, 5.22, 5.24, the velocity errors under
contact, the force estimator's Bode magnitude and the parameter-error study. Each writes a PNG into the
output directory and returns its file name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from workbench.estimation.observers import EstimatorModel, run_estimator
from workbench.model.quaternion import batch_conjugate, batch_multiply
from workbench.studies.estimators.runs import CB, IC, LARGE_ERROR_RAD

__all__ = [
    "fig_bode",
    "fig_impulse_step",
    "fig_large_error",
    "fig_parameter_error",
    "fig_velocity",
    "fig_velocity_errors",
]


def fig_impulse_step(ctx: dict[str, Any], out: Path, kind: str) -> str:
    """Fig 3.12 (``kind="force"``) or Fig 3.13 (``"torque"``): the impulse (x) and step (y) and their
    estimates, thesis sensor; returns the PNG's file name."""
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


def fig_large_error(ctx: dict[str, Any], out: Path) -> tuple[str, dict[str, float]]:
    """Fig 3.14: the torque estimator from a 140 deg initial observer error; returns the PNG's file name and
    the figures it shows (initial error deg, saturation samples, time to within 5 % after the step, s)."""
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


def fig_velocity(ctx: dict[str, Any], runs: Mapping[str, Any], out: Path, angular: bool) -> str:
    """Fig 5.22 (``angular``: output-corrected angular velocity) or Fig 5.24 (input-corrected velocity)
    under hand shaking; returns the PNG's file name."""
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


def fig_velocity_errors(ctx: dict[str, Any], runs: Mapping[str, Any], out: Path) -> str:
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


def fig_bode(analysis: Mapping[str, Any], out: Path) -> str:
    """The force estimator's frequency response magnitude (from :func:`error_system_analysis`); returns the
    PNG's file name."""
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


def fig_parameter_error(perr: list[dict[str, float]], out: Path) -> str:
    """The parameter-error study (Section 3.4): force error against the model factor, and the fitted against
    the predicted mass error; returns the PNG's file name."""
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
