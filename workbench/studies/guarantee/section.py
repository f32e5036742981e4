"""The report section ``guarantee``: the real flotor's torque estimator in physical units.

:func:`run_stage` measures (:mod:`~workbench.studies.guarantee.measure`) and writes ``OUT/section.json``
with its figure; :func:`build_section` lays the measurements out without solving anything, so it is testable
with small inputs.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from workbench.core.resources import models_dir
from workbench.report.section import Block, Section, input_hashes, write_section
from workbench.studies.atlas.sweep import local_pool
from workbench.studies.guarantee.figures import radius_figure
from workbench.studies.guarantee.measure import (
    BODIES,
    VSEARCH_SIGMA,
    GuaranteeRow,
    GuaranteeSettings,
    discrete_rows,
    gain_rows,
    guarantee_row,
    moving_rows,
    settings_for,
    thesis_gains,
    vsearch_rows,
)

__all__ = ["KEY", "TITLE", "GuaranteeMeasurements", "build_section", "run_stage", "stage_inputs"]

log = logging.getLogger(__name__)

KEY = "guarantee"
TITLE = "The real flotor's guarantee: the torque estimator in physical units"
FIGURE = "guarantee_radius.png"
#: Model files this stage reads (the bodies, the gains, the coils).
INPUT_FILES: tuple[str, ...] = (
    "flotor.toml",
    "simulation_flotor.toml",
    "observers.toml",
    "actuation.toml",
    "sensors/thesis.toml",
)


@dataclass(frozen=True)
class GuaranteeMeasurements:
    """Everything the section states: the guarantee rows and the optional side measurements.

    ``extra`` holds the further blocks' data by name (``discrete``, ``moving``, ``gains``, ``vsearch``),
    each a
    list of JSON-ready dicts made by :mod:`~workbench.studies.guarantee.measure`; a block whose data is
    missing
    is reported as not run.
    """

    settings: GuaranteeSettings
    kp: float
    kv: float
    rows: tuple[GuaranteeRow, ...]
    extra: dict[str, Any] = field(default_factory=dict)
    elapsed_s: float = 0.0


def _g(x: float, spec: str = ".3g") -> str:
    return format(x, spec)


def _coil_text(row: GuaranteeRow) -> str:
    if row.radii.coils_every_direction:
        return "yes, every direction"
    if row.radii.coils_some_direction:
        return "some directions only"
    return "no"


def guarantee_table(rows: tuple[GuaranteeRow, ...]) -> Block:
    """The engineers' table: one row per body and torque fraction."""
    out = []
    for r in rows:
        ok = r.region.validated
        out.append(
            (
                r.label,
                _g(r.region.sigma, ".2f"),
                f"{_g(r.radii.torque_weakest_N_m)}–{_g(r.radii.torque_strongest_N_m)}",
                _coil_text(r),
                "proved" if ok else "not proved",
                _g(r.radii.w_err_rad_per_s) if ok and r.radii.w_err_checked else "—",
                _g(r.radii.w_err_upper_rad_per_s) if ok else "—",
                _g(r.radii.attitude_deg) if ok and r.radii.attitude_checked else "—",
                _g(r.radii.attitude_upper_deg) if ok else "—",
                _g(r.runaway_w_rad_per_s),
                r.limited_by,
                _g(r.time_s, ".1f"),
            )
        )
    return Block(
        "table",
        text="Guarantee for every torque direction at the thesis gains (body at rest, constant torque). "
        "Proved: one SOS certificate with the direction as a variable, accepted by the exact check; the "
        "radii "
        "are exactly checked S-lemma inequalities. Sampled bounds are numerical evidence.",
        columns=(
            "body",
            "sigma",
            "|tau0| (N m) over directions",
            "coils reach it",
            "region for every direction",
            "|w_err| certified (rad/s)",
            "|w_err| sampled bound (rad/s)",
            "attitude error certified (deg)",
            "attitude sampled bound (deg)",
            "runaway from (rad/s, analytic)",
            "limited by",
            "time (s)",
        ),
        rows=tuple(out),
    )


def discrete_block(rows: list[dict[str, Any]]) -> list[Block]:
    """The 500 Hz loop: certified spectral radius at sampled directions and boundary simulations."""
    if not rows:
        return [Block("text", text="The discrete 500 Hz check was not run in this build.")]
    table = []
    for d in rows:
        sim = d["boundary_converged"]
        table.append(
            (
                d["label"],
                f"{d['sigma']:.2f}",
                f"{d['max_spectral_radius']:.4f}",
                f"{d['continuous_radius']:.4f}",
                f"{d['n_certified']} of {d['n_directions']}",
                f"{d['margin']:.3f}",
                "no region to sample"
                if sim is None
                else (
                    f"{d['boundary_samples']} of {d['boundary_samples']} converged"
                    if sim
                    else "COUNTEREXAMPLE"
                ),
            )
        )
    worst = max(rows, key=lambda d: d["max_spectral_radius"])
    all_cert = all(d["n_certified"] == d["n_directions"] for d in rows)
    sims = [d for d in rows if d["boundary_converged"] is not None]
    bad = [d for d in sims if not d["boundary_converged"]]
    text = (
        f"The generated C runs a discrete update (CF4 on the unit sphere, {rows[0]['n_directions']} sampled "
        "directions per fraction). Its error map's Jacobian at the fixed point has spectral radius below 1 "
        + (
            "at every sampled direction, each certified exactly (a discrete Lyapunov matrix checked in "
            "rational "
            "arithmetic, for the computed Jacobian); "
            if all_cert
            else "NOT at every sampled direction; "
        )
        + f"the largest is {worst['max_spectral_radius']:.4f} ({worst['label']}, "
        f"sigma = {worst['sigma']:.2f}), "
        f"a discrete-time margin of {1 - worst['max_spectral_radius']:.3f}. Directions between the "
        f"samples are "
        "not covered by these certificates."
    )
    text2 = (
        f"Simulation evidence: the real update started on the boundary of every validated region "
        f"({len(sims)} regions) "
        + (
            "converged in every sample."
            if not bad
            else f"failed to converge in {len(bad)} regions (counterexamples in section.json)."
        )
        + " So the continuous certificate carries over to the 500 Hz loop on this evidence; where no "
        "region is "
        "proved, the margin column is what the discrete loop has."
    )
    return [
        Block("text", text=text),
        Block(
            "table",
            text="The discrete 500 Hz loop at rest (spectral radius: certified at each sampled direction).",
            columns=(
                "body",
                "sigma",
                "spectral radius (max over directions)",
                "exp(max Re lambda dt) (continuous)",
                "certified directions",
                "margin 1 - radius",
                "boundary simulation (evidence)",
            ),
            rows=tuple(table),
        ),
        Block("text", text=text2),
    ]


def moving_block(rows: list[dict[str, Any]]) -> list[Block]:
    """A rotating body: certified ultimate bounds on the torque-estimate error against the rate bound."""
    if not rows:
        return [Block("text", text="The moving-body bound was not computed in this build.")]
    table = tuple(
        (
            f"{d['W_rad_s']:g}",
            "proved" if d["proved"] else "not proved",
            _g(d["torque_error_bound_N_m"]) if d["proved"] else "—",
            "—" if d["analytic_torque_error_bound_N_m"] is None else _g(d["analytic_torque_error_bound_N_m"]),
            _g(d["simulated_torque_error_N_m"]),
            d["reason"] or "",
        )
        for d in rows
    )
    proved = [d for d in rows if d["proved"]]
    top = max(proved, key=lambda d: d["W_rad_s"]) if proved else None
    text = (
        f"A body rotating at |omega(t)| <= W (any time-varying rotation), uniform inertia 0.9 g m^2, sigma = "
        f"{rows[0]['sigma']:.2f}, from the rest region of V_a. "
        + (
            f"An ultimate bound on |tau_est - tau0| is proved up to W = {top['W_rad_s']:g} rad/s "
            f"({_g(top['torque_error_bound_N_m'])} N m there): an annulus certificate, exact check."
            if top
            else "No ultimate bound could be proved at these rates."
        )
        + " A rotating non-uniform body has a time-varying inertia in inertial axes and a moving "
        "equilibrium; "
        "it is not certified here."
    )
    return [
        Block("text", text=text),
        Block(
            "table",
            text="Moving body: ultimate bound on the torque-estimate error (J = 0.9 g m^2 I, thesis gains).",
            columns=(
                "W (rad/s)",
                "ultimate bound",
                "certified |tau_est - tau0| (N m)",
                "closed-form bound (N m)",
                "simulated late error (N m, evidence)",
                "why not proved",
            ),
            rows=table,
        ),
    ]


def vsearch_block(rows: list[dict[str, Any]], quick: bool) -> list[Block]:
    """The V search's gain over the fixed quadratic V (physical radii before and after)."""
    if not rows:
        why = "a quick build skips it" if quick else "no validated fixed-V region to start from"
        return [Block("text", text=f"The V search was not run in this build ({why}).")]
    d = rows[0]
    if not d["proved"]:
        return [
            Block(
                "text",
                text=f"The V search from the fixed V ({d['label']}, sigma = {d['sigma']:.2f}) validated no "
                f"larger region ({d['reason'] or 'no accepted iterate'}).",
            )
        ]
    fw = d["fixed_w_err_rad_per_s"]
    gw = d["searched_w_err_rad_per_s"] / fw if fw else float("nan")
    ga = d["searched_attitude_deg"] / d["fixed_attitude_deg"] if d["fixed_attitude_deg"] else float("nan")
    return [
        Block(
            "text",
            text=f"The V search (the V-s iteration on the sphere and hemisphere, the torque direction a "
            f"variable, {d['iterations']} iteration, every iterate validated exactly) from the fixed V of "
            f"{d['label']} at sigma = {d['sigma']:.2f}: the certified velocity radius goes from "
            f"{_g(d['fixed_w_err_rad_per_s'])} to {_g(d['searched_w_err_rad_per_s'])} rad/s ({gw:.2f}x) "
            f"and the "
            f"attitude radius from {_g(d['fixed_attitude_deg'])} to {_g(d['searched_attitude_deg'])} deg "
            f"({ga:.2f}x), in {d['time_s']:.0f} s.",
        )
    ]


def gains_block(d: dict[str, Any]) -> list[Block]:
    """The gain family at the thesis bandwidth: local boundary (evidence) and estimate noise per damping."""
    if not d:
        return [Block("text", text="The gain family was not computed in this build.")]
    rows = []
    for r in d["rows"]:
        tn = r["torque_noise_std_N_m"]
        wn = r["omega_corrected_noise_std_rad_s"]
        rows.append(
            (
                f"{r['zeta']:g}",
                f"{r['kp_kg2_m4_s2']:.4g}",
                f"{r['kv_N_m_s']:.4g}",
                f"{r['local_sigma_sampled']:.3f}",
                f"{r['local_torque_every_direction_N_m']:.3g}",
                "unstable" if tn is None else f"{max(tn):.3g}",
                "unstable" if wn is None else f"{max(wn):.3g}",
            )
        )
    return [
        Block(
            "text",
            text=f"Gains at the thesis bandwidth ({d['bandwidth_rad_s']:g} rad/s on the largest-moment "
            f"axis) for "
            f"the identified flotor: the local boundary over sampled directions (numerical evidence) and the "
            "estimate noise under the thesis sensor (linearised 500 Hz update). The certified torque "
            "range of "
            "each pair, and the recommended pair, come from `workbench estimator gains` (one SOS search per "
            "pair: minutes, so not run in the report).",
        ),
        Block(
            "table",
            text="Gain family at the thesis bandwidth (identified flotor).",
            columns=(
                "zeta",
                "kp (kg^2 m^4 s^-2)",
                "kv (N m s)",
                "local sigma (sampled)",
                "local torque, every direction (N m)",
                "torque-estimate noise std (N m)",
                "corrected-velocity noise std (rad/s)",
            ),
            rows=tuple(rows),
        ),
    ]


def _summary(m: GuaranteeMeasurements) -> str:
    lines = []
    for body in dict.fromkeys(r.body for r in m.rows):
        sel = [r for r in m.rows if r.body == body]
        proved = [r for r in sel if r.region.validated]
        if not proved:
            lines.append(f"**{sel[0].label}**: no region proved on the grid.")
            continue
        top = max(proved, key=lambda r: r.region.sigma)
        listed = ", ".join(f"{r.region.sigma:.2f}" for r in proved)
        fresh = [r for r in proved if r.radii.w_err_checked and r.radii.w_err_rad_per_s > 0]
        text = (
            f"**{sel[0].label}**: a region of attraction is proved for every torque direction at sigma = "
            f"{listed} (at {top.region.sigma:.2f}: {_g(top.radii.torque_weakest_N_m)} N m or more in every "
            "direction)"
        )
        if fresh:
            f = max(fresh, key=lambda r: r.region.sigma)
            text += (
                f"; it contains the observer's fresh start at sigma up to {f.region.sigma:.2f} "
                f"({_g(f.radii.torque_weakest_N_m)} N m), from |w_err| <= {_g(f.radii.w_err_rad_per_s)} rad/s"
            )
        else:
            text += "; no fresh start (attitude estimate correct) lies inside any of them"
        coil = sel[0].radii.coil_sigma_every
        lines.append(text + f". The coils reach sigma = {coil:.2g} in every direction.")
    return "\n".join(lines)


def build_section(m: GuaranteeMeasurements, out_dir: Path, command: str) -> Section:
    """The section from the measurements (writes the figure into ``out_dir``)."""
    blocks: list[Block] = []
    kp, kv = m.kp, m.kv
    blocks.append(
        Block(
            "text",
            text=f"The atlas answers for J = lambda I in scaled units. Here the thesis's own bodies, "
            f"with their "
            f"non-uniform inertias, are certified at the thesis gains kp = {kp:g} kg^2 m^4 s^-2 and kv = "
            f"{kv:g} "
            "N m s. The torque fraction sigma = |J tau0| / (kp/2) fixes the torque; the direction of the "
            "torque "
            "is a variable of the certificate, so each proved row holds for every direction at once.",
        )
    )
    blocks.append(
        Block(
            "text",
            text="The certificates are searched in the principal axes of J, where the half-turns about the "
            "axes map the error system onto itself: each SOS program splits into one block per symmetry "
            "class (the same certificates, found about ten times faster), and the region is then stated "
            "in the body axes and re-checked there.",
        )
    )
    blocks.append(guarantee_table(m.rows))
    coil = min((r.radii.coil_sigma_every for r in m.rows), default=None)
    weakest = [r for r in m.rows if r.region.validated]
    coil_N_m = None
    if coil is not None and weakest:
        r0 = weakest[0]
        coil_N_m = r0.radii.torque_weakest_N_m * coil / r0.region.sigma
    radius_figure(m.rows, out_dir / FIGURE, coil_N_m)
    blocks.append(
        Block(
            "figure",
            path=FIGURE,
            text="Certified angular-velocity-estimate error radius against the environment torque, both "
            "bodies (exact check); dashed: sampled upper bounds (evidence); dotted: the coils' torque.",
        )
    )
    blocks.append(
        Block(
            "text",
            text="How to read the table. The velocity radius is the largest |w_err| = |J^-1 (h - h_hat)| "
            "from which convergence is proved with the attitude estimate correct (the observer's fresh "
            "start); "
            "the attitude radius is the largest attitude-estimate error with the velocity estimate correct. "
            "Only the tabulated fractions are certified, each for the model in floating point (the "
            "quaternion sphere is of radius 1 up to rounding).\n\n"
            "The runaway column is analytic (the atlas's hand proof and a simulation re-run, not an "
            "exactly checked certificate): for a torque along the largest principal axis, a velocity error "
            "along the torque above that value, with the attitude estimate correct, diverges.",
        )
    )
    blocks += vsearch_block(m.extra.get("vsearch", []), m.settings.quick)
    blocks += discrete_block(m.extra.get("discrete", []))
    blocks += moving_block(m.extra.get("moving", []))
    blocks += gains_block(m.extra.get("gains", {}))
    return Section(
        key=KEY,
        title=TITLE,
        command=command,
        inputs=stage_inputs(),
        blocks=tuple(blocks),
        claims=(),
        quick=m.settings.quick,
        summary=_summary(m),
    )


def stage_inputs(models: Path | None = None) -> dict[str, str]:
    """The model files the stage reads, named as the repository names them, with their hashes."""
    root = models or models_dir()
    return input_hashes(root / name for name in INPUT_FILES)


def run_stage(out: str | Path, quick: bool, workers: int = 2) -> Path:
    """Measure and write ``OUT/section.json`` (and the figure) on ``workers`` forked processes.

    The jobs (one per body and torque fraction, the moving body's rates, the gain family, then the V search
    on its row and the 500 Hz loop on all rows) each read their own inputs, so the section is the same for
    any ``workers``; the longest jobs are submitted first.
    """
    if workers < 1:
        raise ValueError(f"run_stage: workers must be >= 1, got {workers}")
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    settings = settings_for(quick)
    kp, kv = thesis_gains()
    cases = [(name, sigma) for name, _ in settings.bodies for sigma in settings.sigmas]
    # the V search's row first (the search waits for it), then the moving body (one long job: its rates
    # bracket each other), then the rows, the gains last
    first = (BODIES[0][0], VSEARCH_SIGMA)
    order = sorted(range(len(cases)), key=lambda i: cases[i] != first)
    with local_pool(workers) as pool:
        futures = {i: pool.submit(guarantee_row, settings, *cases[i]) for i in order[:1]}
        moving = pool.submit(moving_rows, settings, kp, kv)
        futures |= {i: pool.submit(guarantee_row, settings, *cases[i]) for i in order[1:]}
        gains = pool.submit(gain_rows, settings)
        rows = tuple(futures[i].result() for i in range(len(cases)))
        vsearch = pool.submit(vsearch_rows, settings, rows)
        discrete = discrete_rows(settings, rows)
        extra: dict[str, Any] = {
            "discrete": discrete,
            "moving": moving.result(),
            "vsearch": vsearch.result(),
            "gains": gains.result(),
        }
    m = GuaranteeMeasurements(settings, kp, kv, rows, extra, time.perf_counter() - t0)
    command = "python -m workbench.studies.guarantee OUT" + (" --quick" if quick else "")
    return write_section(out_dir, build_section(m, out_dir, command))
