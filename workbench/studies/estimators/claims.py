"""What the estimator study concludes: the velocity-cut criteria met and missed and why (the text of the
section's result), and the thesis's claims with their verdicts.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from workbench.core.tolerances import ESTIMATE_STEADY_STATE_REL
from workbench.report.section import Claim, Verdict
from workbench.studies.estimators.contact_band_design import (
    DESIGN_SEED_OFFSETS,
    validation_failures,
    validation_pass,
)
from workbench.studies.estimators.runs import CB, IC, IC_THESIS, ND_RAW, TUNED_OC
from workbench.studies.estimators.scores import CORRECTED, REDUCTION_TARGET

__all__ = [
    "study_claims",
    "velocity_limits",
]


def velocity_limits(result: Mapping[str, Any]) -> dict[str, Any]:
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
        failed = [p for p in seeds["per_seed"] if not validation_pass(p)]
        seed_txt += (
            f"It fails a criterion on {len(failed)} of them: "
            + "; ".join(
                f"offset {p['seed_offset']} (uncorrected error {p['uncorrected_velocity_rms_m_s'] * 1e3:.1f} "
                f"mm/s): {', '.join(validation_failures(p))}"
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
    target = f"{REDUCTION_TARGET:g}x"
    paragraphs = [
        f"Velocity-error cuts against the {target} target, thesis sensor (linear, angular):\n"
        + "\n".join(
            f"- {n}: "
            + ", ".join(
                f"{acc['corrected'][n][f'{key}_error_reduction']:.1f}x"
                + ("" if acc["corrected"][n][f"{key}_pass_10x"] else " (short)")
                for key in ("velocity", "omega")
            )
            for n in CORRECTED
        ),
        f"All four velocity criteria (both cuts >= {target}; both noise floors below raw and below filtered "
        "differentiation) are met by: " + (", ".join(met) if met else "none") + ".",
        "The contact-band observer (workbench.estimation.contact_band_observer, [contact_band] of models/"
        "observers.toml; not in the thesis) is a steady-state Kalman filter. Its environment wrench is a "
        "constant part (a random walk: the integrator that removes the bias under a constant wrench) plus "
        "white noise through a Butterworth low-pass of order "
        f"{cbc['order']} at {cbc['cutoff_hz']:g} Hz (the task's band is {task['f_low_hz']:g}-"
        f"{task['f_high_hz']:g} Hz). It knows the contact's band, which the thesis's estimator does not, and "
        "its velocity is corrected by its own wrench estimate (input correction in one observer).",
        "Its design, per part:\n"
        f"- linear: assumes {cbc['force_rms_N']:g} N RMS (the task declares {task['force_rms_N']:g} N) and a "
        f"constant part walking at {cbc['force_walk_N_per_sqrt_s']:g} N/sqrt(s); reaches "
        f"{cb['velocity_error_reduction']:.1f}x with a noise floor "
        f"{cb['velocity_noise_vs_filtered_diff']:.2f} of the filtered difference's;\n"
        f"- angular: assumes {cbc['torque_rms_N_m']:g} N m (the task declares {task['torque_rms_N_m']:g} N m"
        f"{task_txt}) and a walk of {cbc['torque_walk_N_m_per_sqrt_s']:g} N m/sqrt(s); reaches "
        f"{cb['omega_error_reduction']:.1f}x with a noise floor {cb['omega_noise_vs_filtered_diff']:.2f} of "
        "the filtered difference's.",
        "The band RMS and walk of each part are the values of the design scan that keep the largest "
        "worst-case margin on the three criteria over the design logs (seed offsets "
        + ", ".join(str(o) for o in DESIGN_SEED_OFFSETS)
        + "; scan table"
        + scan_check
        + "). The figures above, on the study's own log (offset 0), are therefore in-sample.",
        (seed_txt + margin_txt).strip(),
        "Why the thesis-structure observers stop short:\n"
        f"- position noise ({result['sensor_models']['thesis']['position_noise_m'] * 1e6:.3g} um per axis): "
        f"at rest the corrected velocities already carry {ic['velocity_noise_m_s'] * 1e3:.2f} mm/s "
        f"(input-corrected) and {tuned['velocity_noise_m_s'] * 1e3:.2f} mm/s (tuned output-corrected) of "
        f"noise, against the {table['observer']['velocity_rms_contact_m_s'] * 1e3:.1f} mm/s error of the "
        "uncorrected observer under contact;\n"
        "- output correction is x_hat', a second-order filtered derivative of the position whose error to "
        "the contact force is s/(m s^2 + kv s + kp): lowering kv cuts the noise and raises that error; the "
        "best pair (the tuned row, found by search) still stops short.",
        "Input correction cannot filter the noise below the first observer's bandwidth: the force estimate "
        "feeds the noise's apparent acceleration into the second observer, so its noise floor is set by the "
        "first observer. The designed second observer (kp2/kv2 large, cut ~ kp2/(kv2 omega)) trades the "
        "remaining error against that floor. A Kalman filter with a random-walk wrench does no better (its "
        "row): without the band it must keep a wide bandwidth.",
        "The uncorrected error grows with the contact force (it is about kv f/(m kp) = "
        f"{task['bias_m_s_per_N']:.3f} (m/s)/N) while the corrected errors are set by the noise, so every "
        f"cut scales with the contact's amplitude: the {target} figure is a statement about this task and "
        "sensor. "
        + sixteen_txt
        + f"With this sensor's small attitude noise ({att_noise_urad:.2g} urad) raw differentiation of the "
        "attitude is itself "
        f"accurate under contact ({table[ND_RAW]['omega_rms_contact_rad_s'] * 1e3:.2f} mrad/s RMS error).",
    ]
    text = "\n\n".join(p for p in paragraphs if p)
    return {"fails": fails, "passes": passes, "text": text}


def study_claims(result: Mapping[str, Any]) -> list[Claim]:
    """The thesis's claims the estimator study tests (velocity tracking, force poles, orientation poles,
    the measurable torque range, noise against numerical differentiation), each with its verdict."""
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
            f"{', '.join(poles)} (from the derived error system, m = {result['config']['mass_kg']:g} kg, "
            f"kp = {result['config']['gains'][0]:g} N/m, kv = {result['config']['gains'][1]:g} N s/m)",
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
            "the natural frequencies agree to "
            f"{abs(a['torque_natural_freq_rad_s'] / a['force_natural_freq_rad_s'] - 1):.1%} but the damping "
            "does not: the small-angle error system is "
            "J e'' + (kv/2) e' + kp/(4J) e = J tau/2, so the position poles need kv = "
            f"{same['kv_torque_N_m_s']:.3g} N m s (and kp = {same['kp_torque_N_m_kg_m2']:.3g} "
            f"kg^2 m^4 s^-2), not {result['config']['gains'][3]:g}",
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
            "tau_est = (kp/2) J^-1 e sgn(e0) with |e| <= 1, so |J tau_est| never exceeds kp/2 (holds). "
            "kp/2 bounds |J tau| (kg m^2 N m; kp is in kg^2 m^4 s^-2, not the thesis's N m), so it is not a "
            "torque: along u the largest measurable torque is kp/(2 |J u|) N m; "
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
