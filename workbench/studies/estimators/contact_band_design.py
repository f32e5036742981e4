"""The contact-band observer's design, chosen and validated on other seeds: logs at seed offsets, the
velocity rows scored on them, the design scan (worst case over the design logs, largest margin marked) and
the validation on logs no design was chosen on.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from workbench.core.tolerances import ESTIMATE_STEADY_STATE_REL
from workbench.estimation.baselines import numerical_differentiation
from workbench.estimation.contact_band_observer import (
    ContactBandConfig,
    design_contact_band,
    run_contact_band,
)
from workbench.estimation.corrected_observers import run_corrected
from workbench.estimation.observers import EstimatorModel
from workbench.simulation.simulate import simulate
from workbench.studies.estimators.runs import CB, IC, ND, ND_RAW, raw_omega_body
from workbench.studies.estimators.scores import REDUCTION_TARGET, steady_state_error, velocity_scores

log = logging.getLogger(__name__)

__all__ = [
    "DESIGN_SCAN",
    "DESIGN_SEED_OFFSETS",
    "ROBUST_ROWS",
    "VALIDATION_SEED_OFFSETS",
    "design_margin",
    "design_scan",
    "seed_logs",
    "seed_study",
    "validation_failures",
    "validation_pass",
    "velocity_cuts",
    "velocity_rows",
]

#: Seed offsets (added to the sensor-noise seed of the hand-shaking, rest and constant-wrench scenarios and to
#: the hand-shaking wrench's seed) of the logs the contact-band design is CHOSEN on (0: the study's own logs)
#: and of the logs it is then VALIDATED on, with every design unchanged.
DESIGN_SEED_OFFSETS = (0, 1, 2)
VALIDATION_SEED_OFFSETS = (3, 4, 5, 6)


def _reseeded(scn: Any, offset: int) -> Any:
    env = tuple(replace(e, seed=e.seed + offset) if hasattr(e, "seed") else e for e in scn.environment)
    return replace(scn, seed=scn.seed + offset, environment=env)


def seed_logs(ctx: dict[str, Any], offset: int) -> dict[str, Mapping[str, np.ndarray]]:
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


def velocity_rows(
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
        cb = velocity_scores(run_contact_band(contact, design), contact, run_contact_band(rest, design), rest)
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
                ND_RAW: {"velocity": nd["velocity_raw"], "omega_body": raw_omega_body(lg)},
            }
        )
    return {name: velocity_scores(runs[0][name], contact, runs[1][name], rest) for name in runs[0]}


#: Corrected observers scored again on the extra seeds.
ROBUST_ROWS = ("output-corrected (5.92/5.93)", IC, CB)


def velocity_cuts(rows: Mapping[str, Mapping[str, float]], name: str) -> dict[str, float]:
    """Velocity-error cuts of row ``name`` over the uncorrected observer (linear, angular) and its noise
    floors over raw and filtered numerical differentiation's, from one log's :func:`velocity_rows`."""
    r, u = rows[name], rows["observer"]
    return {
        "velocity_cut": u["velocity_rms_contact_m_s"] / r["velocity_rms_contact_m_s"],
        "omega_cut": u["omega_rms_contact_rad_s"] / r["omega_rms_contact_rad_s"],
        "velocity_noise_vs_filtered_diff": r["velocity_noise_m_s"] / rows[ND]["velocity_noise_m_s"],
        "omega_noise_vs_filtered_diff": r["omega_noise_rad_s"] / rows[ND]["omega_noise_rad_s"],
        "velocity_noise_vs_raw_diff": r["velocity_noise_m_s"] / rows[ND_RAW]["velocity_noise_m_s"],
        "omega_noise_vs_raw_diff": r["omega_noise_rad_s"] / rows[ND_RAW]["omega_noise_rad_s"],
    }


def validation_failures(p: Mapping[str, Any]) -> list[str]:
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


def validation_pass(p: Mapping[str, Any]) -> bool:
    """Whether the contact-band observer meets every criterion on one validation log."""
    return not validation_failures(p)


def seed_study(ctx: dict[str, Any], offsets: Sequence[int] = VALIDATION_SEED_OFFSETS) -> dict[str, Any]:
    """The criteria of the corrected observers on the logs at seed ``offsets`` (default
    :data:`VALIDATION_SEED_OFFSETS`; thesis sensor), which no design was chosen on: per row, the worst cut
    and noise-floor ratio, and the contact-band observer's constant-wrench error."""
    design = ctx["contact_band_designs"][ctx["main"]]
    per_seed: list[dict[str, Any]] = []
    for off in offsets:
        lg = seed_logs(ctx, off)
        rows = velocity_rows(ctx, lg["hand_shaking"], lg["rest"], design)
        rel = steady_state_error(run_contact_band(lg["constant"], design), lg["constant"])
        per_seed.append(
            {
                "seed_offset": off,
                "uncorrected_velocity_rms_m_s": rows["observer"]["velocity_rms_contact_m_s"],
                "contact_band_steady_state_rel": (float(rel[:3].max()), float(rel[3:].max())),
                **{name: velocity_cuts(rows, name) for name in ROBUST_ROWS},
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


def design_scan(
    ctx: dict[str, Any],
    grid: Mapping[str, Sequence[tuple[str, Sequence[float]]]] = DESIGN_SCAN,
    offsets: Sequence[int] = DESIGN_SEED_OFFSETS,
) -> list[dict[str, Any]]:
    """Velocity cut, noise-floor ratio (against the filtered difference) and constant-wrench error of
    contact-band designs on a grid around the configured one (default :data:`DESIGN_SCAN`), each the worst
    over the logs at seed ``offsets`` (default :data:`DESIGN_SEED_OFFSETS`; thesis sensor); each part varies
    with the other part as configured. The design with the largest worst-case :func:`design_margin` is
    marked."""
    import itertools

    label = ctx["main"]
    base: ContactBandConfig = ctx["contact_band"]
    logs = {off: seed_logs(ctx, off) for off in offsets}
    baselines = {
        off: velocity_rows(ctx, lg["hand_shaking"], lg["rest"], ctx["contact_band_designs"][label])
        for off, lg in logs.items()
    }
    out: list[dict[str, Any]] = []
    for part, part_grid in grid.items():
        fields = [f for f, _ in part_grid]
        key = "velocity" if part == "linear" else "omega"
        rows: list[dict[str, Any]] = []
        for values in itertools.product(*[v for _, v in part_grid]):
            changes: dict[str, Any] = dict(zip(fields, values, strict=True))
            design = design_contact_band(ctx["flotor"], replace(base, **changes), ctx["sensors"][label])
            cuts, noises, errors = [], [], []
            for off, lg in logs.items():
                c = velocity_cuts(
                    velocity_rows(ctx, lg["hand_shaking"], lg["rest"], design, baselines[off]), CB
                )
                rel = steady_state_error(run_contact_band(lg["constant"], design), lg["constant"])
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
