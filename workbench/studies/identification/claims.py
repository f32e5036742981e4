"""The thesis's Chapter 2 claims the identification study tests: the accuracy of about 15 %, the
shrinkage of unfiltered estimates (Table 2.8) and the repeatability of RLS, each with its verdict.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from workbench.studies.identification.configuration import ConfigurationStudy, errors, rls_vs_ls

__all__ = [
    "study_claims",
]


def _thesis_accuracy(cfgs: Sequence[Any]) -> dict[str, Any]:
    """Deviations of the thesis's estimated changes (estimated minus Table 2.2) from its calculated changes:
    mass and diagonal inertia entries of Tables 2.3–2.7."""
    devs: list[tuple[str, str, float]] = []
    for cfg in cfgs:
        calc = cfg.thesis_change()
        if calc is None:
            continue
        th, b = cfg.thesis, cfg.base
        m_c, _, J_c = calc
        devs.append((th.table, "mass", (th.mass_estimated - b.mass - m_c) / m_c))
        for i, n in enumerate(("J11", "J22", "J33")):
            dJ = th.inertia_estimated[i, i] - b.inertia[i, i]
            devs.append((th.table, n, (dJ - J_c[i, i]) / J_c[i, i]))
    a = np.abs([d for _, _, d in devs])
    return {
        "entries": [{"table": t, "entry": n, "relative_deviation": float(d)} for t, n, d in devs],
        "median": float(np.median(a)) if a.size else math.nan,
        "max": float(a.max()) if a.size else math.nan,
        "fraction_within_15pct": float(np.mean(a <= 0.15)) if a.size else math.nan,
    }


def _workbench_change_accuracy(studies: Sequence[ConfigurationStudy]) -> float:
    """Largest relative deviation of the LS estimated change from the true change (mass, diagonal inertia)."""
    base = studies[0]
    worst = 0.0
    for s in studies[1:]:
        dm_true = s.truth.mass - base.truth.mass
        worst = max(worst, abs((s.ls.mass - base.ls.mass) - dm_true) / dm_true)
        for i in range(3):
            dJ_true = s.truth.inertia[i, i] - base.truth.inertia[i, i]
            dJ_est = s.ls.inertia[i, i] - base.ls.inertia[i, i]
            worst = max(worst, abs(dJ_est - dJ_true) / abs(dJ_true))
    return float(worst)


def study_claims(
    studies: Sequence[ConfigurationStudy],
    cfgs: Sequence[Any],
    bias: dict[str, Any],
    repeat: dict[str, Any],
) -> tuple[Any, ...]:
    """The three claims of Chapter 2 (accuracy about 15 %, Table 2.8 shrinkage, RLS repeatable to 1 %)
    with their measurements and verdicts, from the studies, the configurations, the noise-bias figures
    (:func:`noise_bias_blocks`) and the RLS repeatability (:func:`rls_repeatability`)."""
    from workbench.report.section import Claim

    acc = _thesis_accuracy(cfgs)
    ent = acc["entries"]
    mass_max = max((abs(e["relative_deviation"]) for e in ent if e["entry"] == "mass"), default=math.nan)
    inertia_dev = [abs(e["relative_deviation"]) for e in ent if e["entry"] != "mass"]
    inertia_median = float(np.median(inertia_dev)) if inertia_dev else math.nan
    beyond = ", ".join(
        f"Table {e['table']} {e['entry']} {100 * e['relative_deviation']:+.0f} %"
        for e in ent
        if abs(e["relative_deviation"]) > 0.15
    )
    worst_bound = max(errors(s.ls, s.truth)["inertia_worst_fraction_of_bound"] for s in studies)
    change = _workbench_change_accuracy(studies) if len(studies) > 1 else math.nan
    claims = [
        Claim(
            "Identification accuracy about 15%",
            "within about 15% (Section 2.8, Chapter 7)",
            "thesis's own tables: estimated minus calculated change (mass, diagonal inertia, Tables "
            f"2.3-2.7) median {100 * acc['median']:.0f} %, max {100 * acc['max']:.0f} %, "
            f"{100 * acc['fraction_within_15pct']:.0f} % of entries within 15 %; workbench in simulation: "
            f"changes within {100 * change:.1f} %, every inertia entry within {100 * worst_bound:.0f} % of "
            "the 5 % + 0.02 g m^2 bound",
            "partly confirmed",
            f"In the thesis's own tables every mass change is within {100 * mass_max:.0f} % of the "
            "calculated one and the diagonal inertia changes have a median deviation of "
            f"{100 * inertia_median:.0f} %; beyond 15 %: {beyond} (Table 2.7's calculated values are marked "
            "approximate: the JR3 of assumed uniform density). In simulation the same estimator is far "
            "more accurate, so the 15 % is not a limit of the method; the rig's own error sources "
            "(force/current model, field non-uniformity, measured part positions, Section 2.8) are not "
            "modelled here and cannot be tested.",
        )
    ]
    meas = bias["measured_unfiltered"]
    pred = bias["predicted_2_21_sensor_model"]
    tgt = bias["target_table_2_8"]
    close = (
        abs(meas["mass_ratio"] - tgt["mass_ratio"]) <= 0.03
        and abs(pred["mass_ratio"] - meas["mass_ratio"]) <= 0.05
    )
    claims.append(
        Claim(
            "Unfiltered positions shrink the estimates (Table 2.8)",
            "mass 0.604 -> 0.360 kg",
            f"mass ratio {meas['mass_ratio']:.3f} (thesis {tgt['mass_ratio']:.3f}), inertia-trace ratio "
            f"{meas['trace_ratio']:.3f} (thesis {tgt['trace_ratio']:.3f}); (2.21) with the sensor model "
            f"predicts {pred['mass_ratio']:.3f} and {pred['trace_ratio']:.3f}",
            "confirmed" if close else "partly confirmed",
            "Unfiltered differences shrink every estimate towards zero as (2.21) predicts from the sensor "
            "noise alone. The sizes match Table 2.8 by construction (the noise level is calibrated to "
            "them), so the independent evidence is (2.21)'s prediction; the thesis's stronger shrinkage of "
            "J33 is not reproduced by one attitude-noise level.",
        )
    )
    rls_max = max(rls_vs_ls(s.rls, s.ls)["max"] for s in studies)
    ok = repeat["max_deviation"] <= 0.01 and rls_max <= 0.01
    claims.append(
        Claim(
            "RLS repeatable to within 1% (forgetting factor 0.9999)",
            "within 1% (Section 2.5.4)",
            f"RLS over {len(repeat['seeds'])} noise seeds (flotor alone): largest deviation from their mean "
            f"{100 * repeat['max_deviation']:.2f} %; RLS against LS, every configuration: at most "
            f"{100 * rls_max:.2f} %",
            "confirmed" if ok else "refuted",
            "Deviations are relative (mass; Frobenius norm of the inertia; first moment over m x 5 cm). "
            "The thesis's Fig 2.7 shows its online estimates within 5 % of LS; in simulation, with the "
            "same forgetting factor and the causal Butterworth prefilter, they agree to the stated figure.",
        )
    )
    return tuple(claims)
