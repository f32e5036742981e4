"""The identification study's tables: each configuration laid out like Tables 2.2-2.7 beside the
thesis's figures, the acceptance and excitation per configuration, and Table 2.8 with the bias (2.21).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from workbench.core.units import CM, G_M2
from workbench.identification import IdentificationResult, least_squares, motion_from_log
from workbench.model.rigid_body import FlotorParams
from workbench.studies.identification.configuration import (
    ConfigurationStudy,
    errors,
    meets_acceptance,
    rls_vs_ls,
)
from workbench.studies.identification.noise_bias import NoiseBiasStudy, theta_shrinkage
from workbench.studies.identification.reference import ReferenceEstimate, shrinkage_targets

__all__ = [
    "ACCEPTANCE_COLUMNS",
    "CONFIGURATION_TABLES_NOTE",
    "acceptance_rows",
    "configuration_block",
    "excitation_rows",
    "noise_bias_blocks",
]

_COLUMNS = ("", "mass kg", "c_x cm", "c_y cm", "c_z cm", "J11", "J12", "J13", "J22", "J23", "J33")

_J_INDEX = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _row(label: str, mass: float, com: Any, inertia: Any) -> tuple[str, ...]:
    """One table row in the thesis's units: kg, cm, g m^2 (upper triangle of the inertia)."""
    c = np.asarray(com, dtype=float) / CM
    J = np.asarray(inertia, dtype=float) / G_M2
    return (
        label,
        f"{mass:.4f}",
        *(f"{x:.2f}" for x in c),
        *(f"{J[i, j]:.3f}" for i, j in _J_INDEX),
    )


def _est_row(label: str, r: IdentificationResult) -> tuple[str, ...]:
    return _row(label, r.mass, r.com, r.inertia)


#: What the tables laid out like Tables 2.2-2.7 have in common (one text block before them).
CONFIGURATION_TABLES_NOTE = (
    "The tables below are laid out like Tables 2.2-2.7, the workbench's figures beside the thesis's. Units "
    "kg, cm, g m^2 (inertia about the flotor origin). Changes of the centre of mass: the workbench's "
    "estimated change is the difference of the estimated centres of mass; the calculated ones are m_a c_a / "
    "m with the flotor's centre of mass at the origin, as in the thesis (Section 2.6)."
)


def configuration_block(s: ConfigurationStudy, base: ConfigurationStudy | None, cfg: Any) -> Any:
    """A table laid out like Tables 2.2–2.7: the workbench's figures and the thesis's beside them."""
    from workbench.report.section import Block

    th = cfg.thesis
    rows = [
        _est_row("workbench: estimated values (LS)", s.ls),
        _est_row("workbench: estimated values (RLS)", s.rls),
        _row("workbench: true values (simulated plant)", s.truth.mass, s.truth.com, s.truth.inertia),
    ]
    if base is not None:
        rows.append(
            _row(
                "workbench: estimated change (LS minus flotor-alone LS)",
                s.ls.mass - base.ls.mass,
                s.ls.com - base.ls.com,
                s.ls.inertia - base.ls.inertia,
            )
        )
        m_a, c_a, J_a = cfg.computed_change()
        rows.append(_row("workbench: calculated change (the parts as modelled)", m_a, c_a, J_a))
    rows.append(
        _row(
            f"thesis: estimated values (Table {th.table})",
            th.mass_estimated,
            th.com_estimated,
            th.inertia_estimated,
        )
    )
    if base is not None:
        b = cfg.base
        rows.append(
            _row(
                "thesis: estimated change (estimated minus Table 2.2)",
                th.mass_estimated - b.mass,
                th.com_estimated - b.com,
                th.inertia_estimated - b.inertia,
            )
        )
    if th.calculated_kind == "change":
        rows.append(
            _row("thesis: calculated change", th.mass_calculated, th.com_calculated, th.inertia_calculated)
        )
    elif th.calculated_kind == "total":
        rows.append(
            _row(
                "thesis: calculated values (approx.)",
                th.mass_calculated,
                th.com_calculated,
                th.inertia_calculated,
            )
        )
    caption = f"{s.name}, like thesis Table {th.table} ({th.source.split(': ', 1)[-1]})."
    if s.name == "flotor_alone":
        caption += (
            " The simulated flotor is the Table 2.2 estimate (models/flotor.toml), so its true values "
            "equal the thesis's by construction."
        )
    if th.notes:
        caption += f" Thesis reading notes: {th.notes}"
    return Block("table", caption, _COLUMNS, tuple(rows))


def acceptance_rows(studies: Sequence[ConfigurationStudy]) -> tuple[tuple[Any, ...], ...]:
    """One row per configuration of the acceptance table (columns :data:`ACCEPTANCE_COLUMNS`): errors in %,
    mm and % of the inertia bound, as text."""
    rows = []
    for s in studies:
        e, er, eu = errors(s.ls, s.truth), errors(s.rls, s.truth), errors(s.ls_uncorrected, s.truth)
        ep = errors(s.ls_at_pilot, s.truth)
        d = rls_vs_ls(s.rls, s.ls)
        rows.append(
            (
                s.name,
                f"{100 * e['mass_rel']:.3f}",
                f"{1e3 * e['com_m']:.3f}",
                f"{100 * e['inertia_worst_fraction_of_bound']:.0f}",
                f"{100 * d['max']:.3f}",
                f"{1e3 * er['com_m']:.3f} / {100 * er['inertia_worst_fraction_of_bound']:.0f}",
                f"{1e3 * eu['com_m']:.3f} / {100 * eu['inertia_worst_fraction_of_bound']:.0f}",
                f"{1e3 * ep['com_m']:.3f} / {100 * ep['inertia_worst_fraction_of_bound']:.0f} / "
                f"{100 * rls_vs_ls(s.rls_at_pilot, s.ls_at_pilot)['max']:.3f}",
                f"{1e3 * float(np.linalg.norm(s.pilot.com - s.truth.com)):.2f}",
                f"{1e3 * s.peak_position_m:.2f} / {1e3 * s.peak_angle_rad:.2f}",
                f"{s.peak_current_A:.2f}",
                ("meets" if meets_acceptance(s) else "MISSES")
                + " / "
                + ("meets" if meets_acceptance(s, at_pilot=True) else "MISSES"),
            )
        )
    return tuple(rows)


ACCEPTANCE_COLUMNS = (
    "configuration",
    "mass error %",
    "com error mm",
    "worst inertia entry, % of bound",
    "RLS vs LS %",
    "RLS vs truth: com mm / inertia % of bound",
    "LS without timing correction: com mm / inertia % of bound",
    "equations about the pilot's com: LS com mm / inertia % of bound / RLS vs LS %",
    "pilot com error mm",
    "peak motion mm / mrad",
    "peak coil current A",
    "acceptance: about o_F / about the pilot's com",
)


def excitation_rows(studies: Sequence[ConfigurationStudy]) -> tuple[tuple[Any, ...], ...]:
    """One row per configuration: the point the excitation force acts at (cm) and the six channel levels
    (N, mN m)."""
    rows = []
    for s in studies:
        a = s.excitation.axis_amplitudes
        rows.append(
            (
                s.name,
                " ".join(f"{x / CM:.2f}" for x in s.excitation.force_point_m),
                *(f"{x:.3f}" for x in a[:3]),
                *(f"{1e3 * x:.2f}" for x in a[3:]),
            )
        )
    return tuple(rows)


def noise_bias_blocks(
    b: NoiseBiasStudy, t28: ReferenceEstimate, t22: FlotorParams, study_flotor: ConfigurationStudy | None
) -> tuple[list[Any], dict[str, Any]]:
    """Table 2.8 beside the unfiltered identification and the shrinkage table of (2.21), and the figures
    they show (ratios measured, predicted and of the thesis; the terms (2.21) neglects)."""
    from workbench.report.section import Block

    target = shrinkage_targets(t28, t22)
    d: dict[str, Any] = {
        "target_table_2_8": dict(zip(("mass_ratio", "trace_ratio"), target, strict=True)),
        "measured_unfiltered": dict(
            zip(("mass_ratio", "trace_ratio"), theta_shrinkage(b.unfiltered.theta, b.truth), strict=True)
        ),
        "predicted_2_21_sensor_model": dict(
            zip(("mass_ratio", "trace_ratio"), theta_shrinkage(b.predicted_model, b.truth), strict=True)
        ),
        "predicted_2_21_empirical_sigma": dict(
            zip(("mass_ratio", "trace_ratio"), theta_shrinkage(b.predicted_empirical, b.truth), strict=True)
        ),
        "measured_filtered": dict(
            zip(("mass_ratio", "trace_ratio"), theta_shrinkage(b.filtered.theta, b.truth), strict=True)
        ),
        "unfiltered_diagonal_ratio": (np.diag(b.unfiltered.inertia) / np.diag(b.truth.inertia)).tolist(),
        "table_2_8_diagonal_ratio": (np.diag(t28.inertia) / np.diag(t22.inertia)).tolist(),
        "unfiltered_com_m": b.unfiltered.com.tolist(),
        "cross_terms_relative": b.cross_terms,
    }
    if study_flotor is not None and study_flotor.log is not None:
        r = least_squares(
            motion_from_log(study_flotor.log, prefilter="none"),
            rate_hz=study_flotor.log.rate_hz,
            check_excitation=False,
        )
        d["measured_unfiltered_study_excitation"] = dict(
            zip(("mass_ratio", "trace_ratio"), theta_shrinkage(r.theta, study_flotor.truth), strict=True)
        )
    u = b.unfiltered
    est = Block(
        "table",
        "Like Table 2.8: the flotor alone identified from unfiltered positions (thesis-like excitation: "
        "the scenario's PRBS low-passed at 15 Hz, scaled to 1 mm / 1 mrad), beside the thesis's Table 2.8 "
        "(models/reference/table_2_8.toml) and Table 2.2 (models/flotor.toml). Units kg, cm, g m^2.",
        _COLUMNS,
        (
            _row("workbench: true values (simulated plant)", b.truth.mass, b.truth.com, b.truth.inertia),
            _est_row("workbench: unfiltered LS", u),
            _est_row("workbench: filtered LS (elliptic, 42.5 Hz)", b.filtered),
            _row(f"thesis: Table {t28.table} (unfiltered)", t28.mass, t28.com, t28.inertia),
            _row("thesis: Table 2.2 (filtered)", t22.mass, t22.com, t22.inertia),
        ),
    )
    labels = (
        ("target_table_2_8", "thesis, Table 2.8 / Table 2.2"),
        ("measured_unfiltered", "measured, unfiltered poses"),
        ("predicted_2_21_sensor_model", "predicted by (2.21), Sigma from the sensor model"),
        ("predicted_2_21_empirical_sigma", "predicted by (2.21), Sigma = W^T W of this run"),
        ("measured_filtered", "measured, filtered poses (elliptic 42.5 Hz)"),
        (
            "measured_unfiltered_study_excitation",
            "measured, unfiltered poses, the study's 25-42 Hz excitation",
        ),
    )
    rows = tuple(
        (label, f"{d[k]['mass_ratio']:.3f}", f"{d[k]['trace_ratio']:.3f}") for k, label in labels if k in d
    )
    ratios = Block(
        "table",
        "The bias (2.21): shrinkage of the estimate (estimate / truth). Terms (2.21) neglects, relative to "
        "|A^T A theta|: "
        + ", ".join(f"{k} {v:.3g}" for k, v in b.cross_terms.items())
        + ". Diagonal inertia ratios measured "
        + ", ".join(f"{x:.3f}" for x in d["unfiltered_diagonal_ratio"])
        + "; Table 2.8 / 2.2: "
        + ", ".join(f"{x:.3f}" for x in d["table_2_8_diagonal_ratio"])
        + " (one attitude-noise level cannot reproduce the thesis's stronger shrinkage of J33).",
        ("", "mass ratio", "trace-of-inertia ratio"),
        rows,
    )
    return [est, ratios], d
