"""The RCC study as text: its rules in words, the thesis's claims with their verdicts and the blocks of
the report section (key ``rcc``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from workbench.model.actuation import load_actuation
from workbench.model.environment import HandShaking
from workbench.report.section import Block, Claim, Verdict
from workbench.studies.rcc.demonstrations import DEMO_CENTRES_CM, DEMO_POSITION_STIFFNESS_N_M
from workbench.studies.rcc.settings import (
    ATTITUDE_STIFFNESS,
    LOST_ERROR_M,
    MODEL_ERROR,
    MODELS,
    NOISE_REFERENCE_K,
    OBSERVER_NAMES,
    SATURATION_K,
    SHAKING,
    THESIS,
    ZETA,
    study_sensor,
)

__all__ = [
    "coil_limit_A",
    "format_limit",
    "study_blocks",
    "study_claims",
    "study_summary",
]


def format_limit(x: float, f: str = ".4g") -> str:
    """A limit for the report: ``format(x, f)``, or ``"none"`` when it is not finite."""
    return format(x, f) if np.isfinite(x) else "none"


def _cm(v: Any) -> str:
    """A point in cm as ``[5,0,0]``."""
    return "[" + ",".join(f"{x:g}" for x in v) + "]"


def coil_limit_A() -> float:
    """The largest coil-current limit of the study's coil model (``models/actuation.toml``), A."""
    return float(np.max(load_actuation(MODELS / "actuation.toml").current_limits))


def _rules_text(r: Mapping[str, Any]) -> str:
    """The rules of the module docstring as a list with their values (for the report section)."""
    rules = r["rules"]
    factors = sorted({float(c["factor"]) for c in r["simulation_confirmation"]})
    band = HandShaking.create(SHAKING, 0.0, 1.0)
    amps = coil_limit_A()
    return "\n".join(
        (
            "Rules of the study:",
            f"- sensor: {rules['sensor']} (white noise calibrated to Table 2.8, A/D skew) in every "
            "simulation and in the linear noise analysis;",
            f"- stiffness sweep: isotropic position stiffness K with damping ratio {ZETA} on every mode, "
            f"attitude {ATTITUDE_STIFFNESS} N m/rad, {rules['rate_hz']:g} Hz, {rules['delay_samples']} "
            f"sample{'' if rules['delay_samples'] == 1 else 's'} of computation delay; the largest stable "
            "K by bisection on the spectral radius of the linearised sampled loop, confirmed by flying "
            "every velocity source (true through the simulator's plant state) at "
            + " and ".join(f"{f:g}x" for f in factors)
            + " of it;",
            "- actuator (noise) limit: hover current plus 3 sigma of the noise-driven current within every "
            f"coil's limit ({amps:g} A, chosen coil layout);",
            "- equal-noise stiffness: the largest K whose noise-driven RMS current (largest coil) is within "
            f"that of differentiated velocity at {NOISE_REFERENCE_K:.0f} N/m;",
            f"- model error: controller and observers use mass x{MODEL_ERROR['mass']} and inertia about the "
            f"centre of mass x{MODEL_ERROR['inertia_com']};",
            "- saturated shaking: coil currents clipped at their limits, hand shaking of RMS "
            f"{SHAKING[0]} N / {SHAKING[3]} N m ({band.f_low_hz:g}-{band.f_high_hz:g} Hz), "
            f"K = {SATURATION_K:.0f} N/m; a run is lost when the remote-centre error exceeds "
            f"{LOST_ERROR_M * 1e3:g} mm.",
        )
    )


def study_summary(r: Mapping[str, Any]) -> str:
    """The section's key result in a few lines: the stability limits at the origin, the distance and the
    rotator's stiffness ratio against the thesis (all figures from the study's result ``r``)."""
    ex = r["charts"]["exact model"]
    lim = {s: c["stable_N_m"][0] for s, c in ex.items()}
    rules = r["rules"]
    lines = [
        f"Largest stable position stiffness at the origin (linearised sampled loop, {rules['rate_hz']:g} Hz, "
        f"{rules['delay_samples']}-sample delay): "
        + ", ".join(f"{s} {format_limit(k, ',.0f')} N/m" for s, k in lim.items())
        + f"; thesis: {THESIS['max_stiffness_N_m']:.0f} N/m reached with the corrected observers."
    ]
    if "differentiated" in lim and "output_corrected" in lim:
        lines.append(
            f"Output-corrected over differentiated: {lim['output_corrected'] / lim['differentiated']:.2f}x "
            f"(thesis: about {THESIS['observer_gain_increase']:g}x)."
        )
    sat = r["saturation"]
    lines.append(
        "The remote-centre distance leaves the linearised limit unchanged; with saturated coils under hand "
        f"shaking at {SATURATION_K:.0f} N/m the largest distance not lost (along x) is "
        + ", ".join(f"{s} {_limit_text(v, sat)}" for s, v in sat["limit_cm"].items())
        + f" (thesis: about {THESIS['stable_distance_cm']:g} cm)."
    )
    lines.append(
        f"The rotator is {r['fig6_28_29']['ratio']:.1f}x stiffer about x than y (thesis "
        f"{THESIS['rotator_ratio']:g}x)."
    )
    return "\n".join(lines)


def _limit_text(v: float, sat: dict[str, Any]) -> str:
    if np.isfinite(v):
        return f"{v:g} cm"
    return f"none lost up to {max(sat['distance_cm']):g} cm"


def study_claims(r: dict[str, Any]) -> tuple[Claim, ...]:
    """The thesis's Chapter 6 and 7 claims (maximum stiffness, 2x gains, 40x rotator, 10 cm distance, image
    point twice the origin) with the study's measurements and verdicts, from the result ``r``."""
    ex = r["charts"]["exact model"]
    lim = {s: c["stable_N_m"][0] for s, c in ex.items()}
    diff = lim.get("differentiated", float("nan"))
    oc = lim.get("output_corrected", float("nan"))
    claims = []
    near = [s for s, k in lim.items() if abs(k / THESIS["max_stiffness_N_m"] - 1) <= 0.25]
    verdict: Verdict = (
        "confirmed" if "output_corrected" in near else ("partly confirmed" if near else "refuted")
    )
    claims.append(
        Claim(
            "Maximum stiffness 8000 N/m",
            "8000 N/m (Section 6.2)",
            "largest stable K (linearised, 500 Hz, one-sample delay, confirmed in simulation): "
            + ", ".join(f"{s} {format_limit(k)}" for s, k in lim.items())
            + " N/m",
            verdict,
            f"The thesis's {THESIS['max_stiffness_N_m']:.0f} N/m was reached with the output-corrected "
            "observers and limited by saturation "
            "and blown amplifier fuses, not by a measured stability limit. Here the numerically "
            "differentiated velocity (2nd-order 100 Hz Butterworth) loses stability at "
            f"{format_limit(diff)} N/m, close to 8000, but the output-corrected observer only at "
            f"{format_limit(oc)} N/m. The noise current "
            f"never reaches the (chosen) {coil_limit_A():g} A coil limit below the stability limit with the "
            "thesis sensor.",
        )
    )
    ratio = oc / diff
    eq = r["equal_noise"]
    eq_ratio = {src: k / NOISE_REFERENCE_K for src, k in eq["N_m"].items() if src in OBSERVER_NAMES}

    def in_band(x: float) -> bool:
        return bool(np.isfinite(x) and abs(x / THESIS["observer_gain_increase"] - 1) <= 0.35)

    band = [src for src, x in eq_ratio.items() if in_band(x)]
    verdict = (
        "confirmed"
        if in_band(ratio) and "output_corrected" in band
        else ("partly confirmed" if band or in_band(ratio) else "refuted")
    )
    claims.append(
        Claim(
            "Corrected observers allow about 2x higher gains",
            "factor of two (Section 6.2)",
            f"stability limit output-corrected / differentiated {ratio:.2f}; stiffness at equal noise "
            f"current ({eq['budget_A'] * 1e3:.3g} mA RMS largest coil, differentiated at "
            f"{NOISE_REFERENCE_K:.0f} N/m) "
            "over that of differentiation: " + ", ".join(f"{k} {v:.2f}" for k, v in eq_ratio.items()),
            verdict,
            "With the exact model the observer error decouples from the linearised loop, so every observer "
            "source has the stability limit of delayed true velocity, and the differentiator's filter lag "
            f"sets its lower limit: ratio {ratio:.2f}. The thesis's mechanism (a smoother velocity allows "
            "higher derivative gains) is measured at equal noise current: a factor of about 2 is within 35 % "
            f"for {', '.join(band) if band else 'no observer'}; the output correction re-injects the "
            "observer's position error (kv/m x_err) and is the noisiest velocity here.",
        )
    )
    d = r["fig6_28_29"]
    ok = abs(d["ratio"] / THESIS["rotator_ratio"] - 1) <= 0.1
    claims.append(
        Claim(
            "Rotator 40 times stiffer about x than y",
            "40x (Figs 6.28, 6.29)",
            f"{d['ratio']:.1f}x (observer torque estimate against quaternion; designed 40x)",
            "confirmed" if ok else "refuted",
            "Measured as the thesis did, from the observer-based torque estimate against the quaternion "
            "component under torque steps about y then x.",
        )
    )
    sat = r["saturation"]
    lims = sat["limit_cm"]
    dep = max(
        abs(c["stable_N_m"][j] / c["stable_N_m"][0] - 1)
        for per in r["charts"].values()
        for c in per.values()
        for j in range(len(c["stable_N_m"]))
        if np.isfinite(c["stable_N_m"][j]) and np.isfinite(c["stable_N_m"][0])
    )
    dmax = max(max(c["distance_cm"]) for per in r["charts"].values() for c in per.values())
    near = [s for s, v in [*lims.items(), *sat["z"]["limit_cm"].items()] if np.isfinite(v) and 5 <= v <= 20]
    claims.append(
        Claim(
            "RCC stable while the centre is within about 10 cm",
            "about 10 cm (Chapter 7)",
            "linearised limit independent of the distance (largest change over 0-"
            f"{dmax:g} cm: {100 * dep:.2g} % at a bisection resolution of "
            f"{100 * r['rules']['bisection_rel']:g} %, exact model and m x1.1/J x1.2); saturated coils "
            f"under hand shaking at {SATURATION_K:.0f} N/m, largest "
            "distance not lost along x: "
            + ", ".join(f"{s} {_limit_text(v, sat)}" for s, v in lims.items())
            + "; along z: "
            + ", ".join(f"{s} {_limit_text(v, sat['z'])}" for s, v in sat["z"]["limit_cm"].items()),
            "partly confirmed" if near else "refuted",
            "The exact law makes the linearised loop independent of the remote centre (a change of "
            "coordinates), and mass/inertia error about the centre of mass couples attitude into position "
            "one way only, so neither limits the distance; noise through the lever arm is negligible with "
            f"the thesis sensor ({study_sensor().attitude_noise_rad * 1e6:.2g} urad). A limit appears only "
            "with coil saturation: holding a distant "
            "centre fixed while the flotor rotates needs force m omega_dot x r_R, growing with the distance. "
            f"That limit depends on the chosen coil limits ({coil_limit_A():g} A) and shaking level, so it "
            "is a mechanism, "
            "not a reproduction of the number.",
        )
    )
    d = r["fig6_26"]
    ok = abs(d["image_to_origin_ratio_y"] / THESIS["fig626_image_ratio"] - 1) <= 0.1
    claims.append(
        Claim(
            "Remote-centre image point moves twice as far as the origin",
            "about twice (Fig 6.26)",
            f"{d['image_to_origin_ratio_y']:.3f} (RMS y motion, reflection point / origin); remote centre / "
            f"origin {d['remote_centre_to_origin_y']:.3f}",
            "confirmed" if ok else "refuted",
            f"Remote centre at {_cm(DEMO_CENTRES_CM['fig6_26'])} cm, {DEMO_POSITION_STIFFNESS_N_M:.0f} N/m "
            "position, compliant attitude, light hand shaking; the "
            "y component is used (with r_R along x a rotation moves the points in y and z).",
        )
    )
    return tuple(claims)


def study_blocks(r: dict[str, Any]) -> list[Block]:
    """The report section's blocks (text, figures, tables) from the study's result ``r``."""
    B: list[Block] = []
    ex = r["exactness"]
    B.append(
        Block(
            "text",
            "The RCC computed-torque law is derived (workbench.control) from the remote-centre "
            "kinematics and the quaternion error dynamics and composed with the plant: the closed loop is "
            f"exactly (6.95), largest residual {ex['no_env']:.3g} 1/s^2 over random states (terms up to "
            f"{ex['scale']:.3g}); an environment wrench enters as predicted to {ex['env_vs_predicted']:.3g}.",
        )
    )
    B.append(Block("text", _rules_text(r)))
    B.append(
        Block(
            "figure",
            f"Fig 6.26 analogue: remote centre {_cm(DEMO_CENTRES_CM['fig6_26'])} cm; y motion of the three "
            "points.",
            path="fig6_26.png",
        )
    )
    B.append(
        Block(
            "figure",
            f"Fig 6.27 analogue: rotator about {_cm(DEMO_CENTRES_CM['fig6_27'])} cm; out-of-plane (y) RMS / "
            "in-plane: "
            + ", ".join(f"{k} {v:.3f}" for k, v in r["fig6_27"]["out_of_plane_fraction"].items()),
            path="fig6_27.png",
        )
    )
    B.append(
        Block(
            "figure",
            f"Figs 6.28/6.29 analogue: rotator about {_cm(DEMO_CENTRES_CM['fig6_28'])} cm; torque steps "
            "about y then x.",
            path="fig6_28_29.png",
        )
    )
    rows = []
    for title, per in r["charts"].items():
        for src, c in per.items():
            for dd, ks, ka in zip(c["distance_cm"], c["stable_N_m"], c["actuator_N_m"], strict=True):
                rows.append((title, src, dd, format_limit(ks), format_limit(ka)))
    B.append(
        Block(
            "table",
            "Largest position stiffness (linearised sampled loop)",
            (
                "model",
                "velocity source",
                "distance cm",
                "stable N/m",
                "hover+3 sigma noise current within limits N/m",
            ),
            tuple(rows),
        )
    )
    B.append(
        Block(
            "figure",
            "Stability chart: largest stable stiffness against remote-centre distance for each "
            "velocity source (left) and the saturated-coil shaking test (right).",
            path="stability_chart.png",
        )
    )
    eq = r["equal_noise"]
    B.append(
        Block(
            "table",
            "Noise-driven RMS coil current and equal-noise stiffness (thesis sensor)",
            (
                "velocity source",
                f"RMS current at {NOISE_REFERENCE_K:.0f} N/m mA",
                f"RMS current at {SATURATION_K:.0f} N/m mA",
                "equal-noise stiffness N/m",
                "x of differentiated",
            ),
            tuple(
                (
                    s,
                    f"{eq['rms_ref_mA'][s]:.3g}",
                    f"{eq['rms_8000_mA'][s]:.3g}",
                    format_limit(eq["N_m"][s]),
                    format_limit(eq["N_m"][s] / NOISE_REFERENCE_K, ".2f"),
                )
                for s in eq["N_m"]
            ),
        )
    )
    me = r["model_error_equilibrium"]
    B.append(
        Block(
            "table",
            f"Model error (m x{MODEL_ERROR['mass']}, J x{MODEL_ERROR['inertia_com']}): the equilibrium near "
            "hover, per velocity source",
            (
                "velocity source",
                "source velocity at equilibrium mm/s",
                "remote-centre offset mm (z)",
                "stable K limit N/m",
            ),
            tuple(
                (s, f"{v['velocity_mm_s']:.3g}", f"{v['offset_mm']:.4f}", format_limit(v["limit_N_m"]))
                for s, v in me.items()
            ),
        )
    )
    B.append(
        Block(
            "table",
            "Simulation confirmation of the linear limits (thesis sensor, A/D skew)",
            ("velocity source", "linear limit N/m", "factor", "K N/m", "grew"),
            tuple(
                (
                    c["source"],
                    format_limit(c["limit_N_m"]),
                    c["factor"],
                    format_limit(c["K_N_m"]),
                    str(c["grew"]),
                )
                for c in r["simulation_confirmation"]
            ),
        )
    )
    sat = r["saturation"]

    def saturation_table(title: str, runs: Mapping[str, Any]) -> Block:
        return Block(
            "table",
            title,
            ("velocity source", *[f"{d:g} cm" for d in runs["distance_cm"]]),
            tuple(
                (s, *[f"{x['peak_error_m'] * 1e3:.3g} / {x['saturated_fraction']:.2f}" for x in rows_])
                for s, rows_ in runs["runs"].items()
            ),
        )

    B.append(
        saturation_table(
            f"Saturated coils under hand shaking at {SATURATION_K:.0f} N/m: peak remote-centre "
            f"error mm (lost above {LOST_ERROR_M * 1e3:g} mm) and fraction of updates at a current limit",
            sat,
        )
    )
    B.append(
        saturation_table(
            "The same test with the remote centre along z (the thesis's rotators): peak remote-centre error "
            "mm / fraction of updates at a current limit",
            sat["z"],
        )
    )
    lv = r["lever_arm_noise_mA"]
    B.append(
        Block(
            "table",
            f"Lever-arm noise: RMS current of the largest coil (mA) at {SATURATION_K:.0f} N/m against the "
            "remote-centre distance (along x), two sensor models (coil limit "
            f"{coil_limit_A() * 1e3:.0f} mA)",
            ("sensor", "velocity source", *[f"{d:g} cm" for d in lv["distance_cm"]]),
            tuple(
                (sn, src, *[f"{v:.3g}" for v in vals])
                for sn, per in lv["sensors"].items()
                for src, vals in per.items()
            ),
        )
    )
    B.append(Block("text", "Findings:\n" + "\n".join(f"- {f}" for f in r["findings"])))
    return B
