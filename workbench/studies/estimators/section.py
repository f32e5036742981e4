"""The estimator study as text: the estimator table and acceptance rows, the design-scan and validation
tables, ``estimator_table.md`` and the report section (key ``estimators``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from workbench.core.tolerances import ESTIMATE_STEADY_STATE_REL
from workbench.report.markdown import claims_markdown, table_markdown
from workbench.report.section import Block, Section, input_hashes
from workbench.studies.estimators.contact_band_design import (
    DESIGN_SEED_OFFSETS,
    ROBUST_ROWS,
    VALIDATION_SEED_OFFSETS,
)
from workbench.studies.estimators.runs import CB, MODELS, SCENARIO_NAMES, SCENARIOS, SENSOR_FILES, SKIP_S
from workbench.studies.estimators.scores import CORRECTED, REDUCTION_TARGET

__all__ = [
    "TABLE_COLUMNS",
    "acceptance_rows",
    "estimator_table_markdown",
    "study_section",
    "study_summary",
]


def _quantisation(sensor: Mapping[str, Any]) -> str:
    """The sensor's quantisation in words (``no quantisation`` or the steps in um and urad)."""
    if not sensor["position_quantum_m"] and not sensor["attitude_quantum_rad"]:
        return "no quantisation"
    return (
        f"quantised in steps of {sensor['position_quantum_m'] * 1e6:.3g} um and "
        f"{sensor['attitude_quantum_rad'] * 1e6:.3g} urad"
    )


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


def acceptance_rows(result: Mapping[str, Any]) -> list[tuple[str, ...]]:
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


def estimator_table_markdown(result: Mapping[str, Any]) -> str:
    """``estimator_table.md``: the estimator table, the acceptance, the contact-band design scan and extra
    seeds (full study), error-system differences, poles, parameter error, Fig 3.14, torque range, claims."""
    labels = list(result["acceptance"])
    parts = [
        "# Estimator comparison (same logs, same seeds; thesis sensor)\n",
        table_markdown(
            ("estimator", *TABLE_COLUMNS),
            [(name, *[_fmt(r.get(c)) for c in TABLE_COLUMNS]) for name, r in result["table"].items()],
        ),
        "## Acceptance (" + " / ".join(f"{lb} sensor" for lb in labels) + ")\n",
        table_markdown(("criterion", *labels, "bound", "verdict"), acceptance_rows(result)),
        result["limits"]["text"] + "\n",
    ]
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
            parts += [f"## {title}\n", table_markdown(header, rows)]
    a = result["analysis"]
    lines = ["## Derived vs printed error systems", ""]
    lines += [f"- {r[0]} {r[1]}: **{r[2]}**: derived - printed = {r[3]}; {r[4]}" for r in _difference_rows(a)]
    lines += ["", "## Small-angle poles", ""]
    lines += [f"- {r[0]}: {r[1]}" for r in _pole_rows(a, result["config"]["gains"])]
    lines += ["", "## Parameter error (3.4)", ""]
    for p in result["parameter_error"]:
        lines.append(
            f"- m, J x{p['factor']}: force RMS {p['force_rms_N']:.3g} N, torque RMS {p['torque_rms_Nm']:.3g} "
            f"N m; fitted dm {p['fitted_dm_kg']:.3g} kg (predicted {p['dm_kg']:.3g}); force RMS after "
            f"removing dm (a - g): {p['force_rms_after_removing_dm_(a-g)_N']:.3g} N"
        )
    lines += ["", "## Fig 3.14", "", json.dumps(result["large_error"])]
    lines += ["", "## Torque range (3.31)", "", json.dumps(result["torque_range"]), ""]
    parts += ["\n".join(lines), "## Claims\n", claims_markdown(result["claims"])]
    return "\n".join(parts)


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


def _pole_rows(a: Mapping[str, Any], gains: Any) -> list[tuple[str, str]]:
    """Rows of the poles table; ``gains`` the thesis's (kp, kv, kp, kv) of :func:`study_section`'s config."""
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
            f"kp = {same['kp_torque_N_m_kg_m2']:.4g} kg^2 m^4 s^-2 (thesis {gains[2]:g}), kv = "
            f"{same['kv_torque_N_m_s']:.4g} N m s "
            f"(thesis {gains[3]:g}): J e'' + (kv/2) e' + kp/(4J) e = J tau/2 against "
            "m x'' + kv x' + kp x = f",
        ),
        (
            "predicted velocity-error cut at 4 Hz (transfer functions)",
            ", ".join(f"{k} {v:.1f}x" for k, v in a["predicted_cut_at_4hz"].items()),
        ),
    ]


def _pole_text(pole: str) -> str:
    """A pole as ``-200 + 100i`` (four significant digits) from its ``str(complex)`` form."""
    c = complex(pole.replace(" ", ""))
    return f"{c.real:.4g} {'-' if c.imag < 0 else '+'} {abs(c.imag):.4g}i"


def study_summary(result: Mapping[str, Any]) -> str:
    """The section's key result in a few lines: steady-state errors, force poles and who meets the
    velocity targets with the thesis sensor (all figures from ``result``)."""
    acc = result["acceptance"][result["main"]]
    a = result["analysis"]
    target = f"{REDUCTION_TARGET:g}x"
    thesis_structure = [n for n in CORRECTED if n != CB]
    best = max(thesis_structure, key=lambda n: acc["corrected"][n]["velocity_error_reduction"])
    cut = acc["corrected"][best]
    met = acc["met_by"]
    cb = acc["corrected"][CB]
    lines = [
        f"Constant-wrench steady-state errors {acc['steady_state_rel_force']:.1e} (force) and "
        f"{acc['steady_state_rel_torque']:.1e} (torque), target below {ESTIMATE_STEADY_STATE_REL:.0%}; "
        f"force-estimator poles {', '.join(_pole_text(p) for p in a['force_poles'])} from the derived error "
        "system.",
        f"Velocity under contact, thesis sensor: the best thesis-structure observer ({best}) cuts the "
        f"uncorrected error {cut['velocity_error_reduction']:.1f}x (linear) and "
        f"{cut['omega_error_reduction']:.1f}x (angular); target {target}.",
        (
            f"All four velocity criteria are met only by: {', '.join(met)}"
            + (
                f" ({cb['velocity_error_reduction']:.1f}x linear, "
                f"{cb['omega_error_reduction']:.1f}x angular)."
                if met == [CB]
                else "."
            )
            if met
            else "No observer meets all four velocity criteria."
        ),
    ]
    return "\n".join(lines)


def study_section(result: Mapping[str, Any], out: Path, quick: bool, elapsed_s: float) -> Section:
    """The report section (key ``estimators``) of a study result, ``elapsed_s`` its wall time (s)."""
    a = result["analysis"]
    cfg = result["config"]
    acc = result["acceptance"][result["main"]]
    sen = result["sensor_models"]
    labels = list(result["acceptance"])
    lim = result["limits"]
    task = cfg["task"]
    thesis = sen["thesis"]

    def gain_list(g: Any) -> str:
        return f"kp = {g[0]:g} N/m, kv = {g[1]:g} N s/m, kp = {g[2]:g} kg^2 m^4 s^-2, kv = {g[3]:g} N m s"

    setup = (
        "Every estimator runs offline on the same simulator logs (PID hover of the (3.35) simulation body, "
        "same noise seeds). The sensor is the project's models/sensors/thesis.toml: white noise "
        f"{thesis['position_noise_m'] * 1e6:.3g} um and {thesis['attitude_noise_rad'] * 1e6:.3g} urad per "
        f"axis, {_quantisation(thesis)}, A/D skew {'on' if thesis['ad_skew'] else 'off'} (the calibrated "
        "thesis noise level of the identification stage)."
    )
    if "16-bit" in sen:
        s16 = sen["16-bit"]
        setup += (
            " The acceptance table repeats the figures with the first pass's sensor (models/sensors/"
            f"quantised_16bit.toml: {s16['position_noise_m'] * 1e6:.3g} um, "
            f"{s16['attitude_noise_rad'] * 1e6:.3g} urad, {_quantisation(s16)}, skew "
            f"{'on' if s16['ad_skew'] else 'off'}) as a second column."
        )
    paragraphs = [
        (
            "QUICK RUN (--quick): thesis sensor only, no Kalman or zero-order-hold rows, no design scan or "
            "extra seeds, three parameter-error cases. Figures are final; the second sensor column is "
            "missing."
            if quick
            else ""
        ),
        setup,
        "Observer gains:\n"
        f"- first observer, the thesis gains (Section 3.5): {gain_list(cfg['gains'])};\n"
        "- second observer of the input-corrected velocity observer (not in the thesis; designed for the "
        f"task): {gain_list(cfg['second'])};\n"
        "- tuned output-corrected observer (first observer chosen for the task): "
        f"kp = {cfg['tuned'][0]:g} N/m, kv = {cfg['tuned'][1]:g} N s/m (attitude: thesis gains).",
        "Units of the torque gain: the thesis labels kp in N m, but J^-1 multiplies it in (3.28), so kp/2 "
        "bounds |J tau|, not |tau|.",
        "Scoring: velocity cuts are RMS errors under hand shaking "
        f"({task['start_s']:g}-{task['stop_s']:g} s, {task['f_low_hz']:g}-{task['f_high_hz']:g} Hz, "
        f"{task['force_rms_N']:g} N and {task['torque_rms_N_m']:g} N m RMS per axis, scored from "
        f"{SKIP_S:g} s) "
        "of the uncorrected thesis-gain observer over those of the corrected one. Noise floors are standard "
        "deviations at rest.",
        f"Result with the thesis sensor: steady-state errors {acc['steady_state_rel_force']:.1e} (force) and "
        f"{acc['steady_state_rel_torque']:.1e} (torque) under a constant wrench, "
        f"{'below' if acc['steady_state_pass'] else 'NOT below'} {ESTIMATE_STEADY_STATE_REL:.0%}.",
        lim["text"],
    ]
    text = "\n\n".join(p for p in paragraphs if p)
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
        Block("table", "Acceptance against the estimator targets", acc_cols, tuple(acceptance_rows(result))),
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
        Block(
            "table",
            "Frequency response and small-angle poles",
            ("item", "value"),
            tuple(_pole_rows(a, result["config"]["gains"])),
        ),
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
    inputs = input_hashes(
        [
            MODELS / "observers.toml",
            MODELS / "simulation_flotor.toml",
            *[f for _, f in SENSOR_FILES],
            *[SCENARIOS / f"estimator_{n}.toml" for n in SCENARIO_NAMES],
        ]
    )
    return Section(
        key="estimators",
        title="Force and torque estimators and corrected observers (Chapters 3 and 5)",
        command=f"python -m workbench.studies.estimators OUT{' --quick' if quick else ''}",
        inputs=inputs,
        blocks=tuple(blocks),
        claims=tuple(result["claims"]),
        quick=quick,
        summary=study_summary(result),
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
