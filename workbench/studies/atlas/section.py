"""The torque atlas as a document: the atlas rows, the figure, the report section and the whole run.

:func:`run_atlas` runs (or resumes) the sweep (:mod:`workbench.studies.atlas.sweep`), adds the checks of the
scaling and the side studies (general inertia, rotating body, the multi-link Theorem 4 check), and writes
``torque3d_atlas.json`` (header :data:`ATLAS_HEADER`, one row per cell), the figure
:func:`atlas_figure` and the report section ``atlas_section/section.json``.
"""

from __future__ import annotations

import contextlib
import shutil
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from workbench.core.errors import BadInputError
from workbench.core.json_io import write_json_atomic
from workbench.core.resources import describe_path, models_dir
from workbench.core.tolerances import ERROR_SYSTEM_IDENTITY_REL
from workbench.report.section import input_hashes
from workbench.studies.atlas.cell import AtlasConfig
from workbench.studies.atlas.kernels import library
from workbench.studies.atlas.numbers import (
    THESIS_KP,
    THESIS_KV,
    THESIS_LAMBDA,
    cell_spec,
    critical_torque_fraction,
    damping_ratio,
    stiffness_number,
)
from workbench.studies.atlas.side_studies import general_inertia_study, rotating_body_study
from workbench.studies.atlas.sweep import atlas_cells, local_pool, run_cells
from workbench.studies.atlas.system import equivariance_residual, printed_conjugacy_residual, scaling_residual

__all__ = ["ATLAS_HEADER", "atlas_figure", "run_atlas"]

#: Header of ``torque3d_atlas.json``: what the numbers of a row mean.
ATLAS_HEADER = {
    "title": "Stability atlas of the 3-D torque estimator (Salcudean observer (3.28)) under constant torque",
    "damping_ratio_formula": "zeta = kv / (2 sqrt(kp))  (= 1/(2 sqrt(r)), r = kp/kv^2; independent of "
    "lambda)",
    "torque_fraction_formula": "sigma = |J tau0| / (kp/2)",
    "scaled_system": "mu = kv m, t = (2 lambda/kv) t~: m' = r(sigma n - e s), e0' = -e.(m - e s), "
    "e' = [e0 I + [e x]](m - e s), s = sgn(e0)",
    "units": "kp in kg^2 m^4 s^-2 (N m kg m^2; thesis label N m), kv in kg m^2 s^-1 (N m s), as (3.28) makes "
    "them; inertia kg m^2; sigma kp/2 bounds |J tau0| (kg m^2 N m): the torque is sigma kp/(2 lambda) N m; "
    "max_real_eigenvalue 1/s",
    "local": "eigenvalues of the tangent linearisation with a Bauer-Fike margin and a rigorous inertia "
    "certificate; LMI rate validated by rigorous Cholesky tests",
    "certified_roa_radius": "radius (scaled (m, e) units) of the largest ball about the equilibrium inside "
    "an "
    "SOS region of attraction validated by workbench.lyapunov (null if none)",
    "global": "'refuted' for sigma > 0: runaway counterexample (proof in the counterexample file); "
    "an SOS global search is not run because no global certificate can exist",
    "converged_fraction": "simulation evidence: fraction of sampled initial states (|m| <= 1 scaled, "
    "attitude error uniform on S^3, seed 1993) that enter a certified region of "
    "attraction within the horizon (RK4); for unstable cells, within 1e-3 of the "
    "equilibrium at the horizon",
    "printed_vs_derived": "printed (4.60) is conjugate to the derived system by (m,e) -> (-m,-e), "
    "tau0 -> -tau0; with rotational equivariance the printed atlas is identical",
}


def _atlas_rows(results: Sequence[dict[str, Any]], cell_dir_name: str) -> list[dict[str, Any]]:
    """One row of ``torque3d_atlas.json`` per cell result, with the names of its cell files."""
    rows = []
    for d in results:
        rows.append(
            {
                "damping_ratio": d["damping_ratio"],
                "kp": d["kp"],
                "kv": d["kv"],
                "inertia": d["inertia"],
                "torque_fraction": d["torque_fraction"],
                "label": d["label"],
                "max_real_eigenvalue": d["max_real_eigenvalue"],
                "locally_stable": d["locally_stable"],
                "eigenvalue_sign": d["eigenvalue_sign"],
                "lmi_rate_per_s": d["lmi_rate_per_s"],
                "certified_roa_radius": d["certified_roa_radius"],
                "analytic_roa_radius": d["analytic_roa_radius"],
                "global": d["global"],
                "converged_fraction": d["converged_fraction"],
                "escaped_fraction": d["simulation"]["escaped"] / d["simulation"]["n"],
                "undecided_fraction": d["simulation"]["undecided"] / d["simulation"]["n"],
                "counterexample_file": f"{cell_dir_name}/{d['key']}.counterexample.json",
                "cell_file": f"{cell_dir_name}/{d['key']}.json",
                "solve_time_s": d["timings_s"]["cell_s"],
                "cpu_time_s": d["timings_s"].get("cell_cpu_s"),
            }
        )
    return rows


def atlas_figure(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Atlas figure: converged fraction per cell, stability markers, the closed-form boundary, thesis
    gains."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = [rw for rw in rows if rw["label"] == "grid"]
    zs = sorted({rw["damping_ratio"] for rw in grid})
    ss = sorted({rw["torque_fraction"] for rw in grid})
    img = np.full((len(ss), len(zs)), np.nan)
    for rw in grid:
        img[ss.index(rw["torque_fraction"]), zs.index(rw["damping_ratio"])] = rw["converged_fraction"]
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.8))
    im = ax[0].imshow(img, origin="lower", aspect="auto", cmap="viridis", vmin=0, vmax=1)
    ax[0].set_xticks(range(len(zs)), [f"{z:g}" for z in zs])
    ax[0].set_yticks(range(len(ss)), [f"{s:g}" for s in ss])
    for rw in grid:
        i, j = ss.index(rw["torque_fraction"]), zs.index(rw["damping_ratio"])
        mark = "o" if rw["locally_stable"] else "x"
        ax[0].plot(j, i, mark, color="w" if rw["locally_stable"] else "r", ms=5)
        if rw["undecided_fraction"] > 0.1:
            # slow (heavily damped) cells whose states had not reached a certified set by the horizon
            ax[0].text(
                j, i - 0.3, f"?{rw['undecided_fraction']:.2f}", color="orange", fontsize=6, ha="center"
            )
        if rw["certified_roa_radius"]:
            ax[0].text(j, i + 0.25, f"{rw['certified_roa_radius']:.2f}", color="w", fontsize=6, ha="center")
    ax[0].set_xlabel("damping ratio zeta = kv / (2 sqrt(kp))")
    ax[0].set_ylabel("torque fraction sigma = |J tau0| / (kp/2)")
    ax[0].set_title(
        "converged fraction (simulation); o stable, x unstable;\nnumber: certified ball radius; "
        "?x: undecided at horizon; global: refuted in every cell",
        fontsize=8,
    )
    fig.colorbar(im, ax=ax[0])
    zz = np.geomspace(0.05, 2000, 400)
    ax[1].semilogx(
        zz,
        [critical_torque_fraction(1 / (4 * z * z)) for z in zz],
        "k-",
        label="local stability boundary sigma_c (closed form)",
    )
    for rw in grid:
        ax[1].plot(
            rw["damping_ratio"],
            rw["torque_fraction"],
            "o" if rw["locally_stable"] else "x",
            color="tab:blue" if rw["locally_stable"] else "tab:red",
            ms=4,
        )
    th = [rw for rw in rows if rw["label"] == "thesis"]
    if th:
        ax[1].plot(
            [rw["damping_ratio"] for rw in th],
            [rw["torque_fraction"] for rw in th],
            "s",
            mfc="none",
            color="tab:orange",
            label=f"thesis gains (zeta = {th[0]['damping_ratio']:.4g})",
        )
    ax[1].set_xlabel("damping ratio zeta")
    ax[1].set_ylabel("torque fraction sigma")
    ax[1].set_ylim(0, 1)
    ax[1].legend(fontsize=7, loc="lower right")
    ax[1].set_title("locally stable (o) / unstable (x), certified eigenvalue signs", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _section(
    out: Path,
    rows: list[dict[str, Any]],
    extras: dict[str, Any],
    quick: bool,
    command: str,
    inputs: dict[str, str],
) -> None:
    """Write the report section (summary, text, figure, cell table, claim) to ``out/atlas_section``."""
    from workbench.report.section import Block, Claim, Section, write_section

    th = sorted((rw for rw in rows if rw["label"] == "thesis"), key=lambda rw: rw["torque_fraction"])
    sig_c = critical_torque_fraction(stiffness_number(THESIS_KP, THESIS_KV))
    grid = [rw for rw in rows if rw["label"] == "grid"]
    n_stable = sum(rw["locally_stable"] for rw in grid)
    n_roa = sum(rw["certified_roa_radius"] is not None for rw in grid)
    tau_max = THESIS_KP / (2 * THESIS_LAMBDA)
    summary = (
        f"Global convergence of the 3-D torque estimator is **refuted** for every torque fraction "
        "sigma > 0, at any damping (a runaway counterexample). Locally it is stable iff "
        f"sigma < sigma_c(zeta) ({n_stable} of {len(grid)} grid cells); {n_roa} cells have a region of "
        "attraction proved by "
        f"the exact check. At the thesis gains it is stable only for sigma < {sig_c:.3f}, i.e. torques "
        f"below {sig_c * tau_max:.1f} N m at J = 0.9 g m^2 I."
    )
    text = (
        "The derived error system is nondimensionalised by mu = kv m, t = (2 lambda/kv) t~. Two numbers "
        "fix its shape: the damping ratio zeta = kv/(2 sqrt(kp)) (lambda drops out because J^-1 multiplies "
        "both gains in (3.28)) and the torque fraction sigma = |J tau0|/(kp/2).\n\n"
        "What the atlas establishes, cell by cell:\n\n"
        "- **Local**: the closed-form boundary sigma_c = sqrt(2/(1+sqrt(1+4r^2))), r = 1/(4 zeta^2); "
        f"{n_stable} of {len(grid)} grid cells are locally stable (certified eigenvalue signs, LMI rates).\n"
        f"- **Regional**: {n_roa} grid cells have an SOS region of attraction validated by the engine's "
        "exact check. The closed-form Lyapunov function V_a = |m - sigma n|^2/2 + |m - e s|^2/2 has "
        "V_a' = -r|m - sigma n|^2 - (e0 s - r)|m - e s|^2, which proves regional convergence for "
        "zeta > 1/2.\n"
        "- **Global**: REFUTED for every sigma > 0, any damping. On the invariant set of rotations about "
        "the torque axis, Salcudean's V0 = |m|^2/2 + r(1-|e0|) satisfies V0' = r(sigma m.n - e_n^2), so a "
        "momentum error along the torque, m.n > sqrt(1/sigma^2 + 2r) with the attitude estimate correct, "
        "grows "
        "without bound: the bounded spring torque "
        "averages out while the constant torque does not.\n\n"
        "The thesis's Theorem 2 (one axis) claims convergence from any initial state; the same argument "
        "refutes it for large initial velocity errors."
    )
    if extras.get("sos_diagnosis"):
        text += "\n\n" + extras["sos_diagnosis"]
    no_roa = [rw for rw in grid if rw["locally_stable"] and rw["certified_roa_radius"] is None]
    if no_roa:
        zs = sorted({rw["damping_ratio"] for rw in no_roa})
        text += (
            f"\n\nLocally stable cells without a validated region: zeta = "
            f"{', '.join(f'{z:g}' for z in zs)} ({len(no_roa)} cells). There the simulation counts states "
            "that enter the analytic capture sets instead."
        )
    if th:
        conv = ", ".join(f"{rw['torque_fraction']:g}: {rw['converged_fraction']:.3f}" for rw in th)
        text_th = (
            f"Thesis gains (kp = {THESIS_KP}, kv = {THESIS_KV}, J = 0.9 g m^2 I): zeta = "
            f"{damping_ratio(THESIS_KP, THESIS_KV):.4f}. The equilibrium is locally exponentially stable "
            f"only for sigma < {sig_c:.4f}. For torques above {100 * sig_c:.1f} % of the largest measurable "
            f"torque the equilibrium is unstable, and the estimate oscillates or the observer runs away "
            f"(|J tau0| = kp/2: kp/(2 lambda) = {tau_max:.1f} N m; kp is in kg^2 m^4 s^-2, so kp/2 = 0.08 "
            "is not a torque).\n\n"
            "So the estimator is NOT safe for every torque it can measure. Below that it converges from a "
            "certified neighbourhood, but not from every initial state. Converged fraction (|m| <= 1 "
            "samples) by sigma: " + conv + "."
        )
    else:
        text_th = ""
    blocks = [
        Block("text", text=text),
        Block("figure", text="Torque-estimator stability atlas", path="torque3d_atlas.png"),
    ]
    if text_th:
        blocks.append(Block("text", text=text_th))
    blocks.append(
        Block(
            "table",
            text="Atlas cells (scaled units; radius = certified ball, '-' none)",
            columns=(
                "zeta",
                "sigma",
                "max Re eig (1/s)",
                "locally stable",
                "ROA radius",
                "global",
                "converged",
            ),
            rows=tuple(
                (
                    f"{rw['damping_ratio']:.4g}",
                    f"{rw['torque_fraction']:g}",
                    f"{rw['max_real_eigenvalue']:.4g}",
                    "yes" if rw["locally_stable"] else "no",
                    f"{rw['certified_roa_radius']:.3f}" if rw["certified_roa_radius"] else "-",
                    rw["global"],
                    f"{rw['converged_fraction']:.3f}",
                )
                for rw in rows
            ),
        )
    )
    for key in ("general_inertia", "rotating_body", "multilink"):
        if key in extras:
            blocks.append(Block("text", text=extras[key]["summary"]))
    measured = (
        f"global convergence refuted for every torque fraction > 0 (runaway counterexample); locally "
        f"stable iff sigma < sigma_c(zeta); thesis gains: stable iff sigma < {sig_c:.3f}"
    )
    claim = Claim(
        claim="3-D torque estimator under constant torque",
        thesis="open (Sections 4.3.2, 4.4)",
        measured=measured,
        verdict="partly confirmed",
        reason="the conjectured stability holds locally and regionally (certified) for "
        "sigma < sigma_c, fails locally above it, and never holds globally. The real flotor's certified "
        "guarantee in physical units is in the section [guarantee](#section-guarantee).",
    )
    section = Section(
        key="atlas",
        title="The open 3-D question: stability atlas of the torque estimator",
        command=command,
        inputs=inputs,
        blocks=tuple(blocks),
        claims=(claim,),
        quick=quick,
        summary=summary,
    )
    # The report section lives in its own folder beside the per-cell files.
    section_dir = out / "atlas_section"
    section_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "torque3d_atlas.png", section_dir / "torque3d_atlas.png")
    write_section(section_dir, section)


def _identity_diagnosis(results: Sequence[dict[str, Any]]) -> str:
    """Where the identity proof replaced the SOS program, and the measured reason (from the cell results)."""
    used = []
    for d in results:
        regs = d["sos_regions"]
        if any(rg.get("method") == "identity" and rg["validated"] for rg in regs):
            failed = next((rg for rg in regs if rg.get("method") == "sos" and not rg["validated"]), None)
            used.append((d, failed))
    if not used:
        return ""
    zs = sorted({d["damping_ratio"] for d, _ in used})
    d0, failed = max(used, key=lambda t: (t[0]["damping_ratio"], -abs(t[0]["torque_fraction"] - 0.5)))
    why = (
        f" At zeta = {d0['damping_ratio']:g}, sigma = {d0['torque_fraction']:g} "
        f"(r = {d0['stiffness_number_r']:.3g}) the SOS program failed the exact check: {failed['note']}."
        if failed and failed.get("note")
        else ""
    )
    return (
        f"In {len(used)} cells (zeta = {', '.join(f'{z:g}' for z in zs)}) the SOS program of V_a did not "
        "validate: its Gram margin scales with r and falls below the solver's accuracy." + why + " There the "
        "region is proved instead by the exact polynomial identity V_a' = -r|dm|^2 - (e0 - r)|u|^2 and a "
        "degree-2 S-procedure certificate that e0 > r on the level set, both accepted by the exact check."
    )


def _check_thesis_gains(quick: bool) -> list[Path]:
    """The model files the atlas reads; the thesis cells' gains must be those of ``models/observers.toml``.

    Raises
    ------
    BadInputError
        If ``[gains]`` of ``models/observers.toml`` differs from :data:`THESIS_KP`, :data:`THESIS_KV`.
    """
    from workbench.estimation.observer_config import load_observer_config

    models = models_dir()
    obs = models / "observers.toml"
    gains = load_observer_config(obs).gains
    kp, kv = float(gains.kp_torque), float(gains.kv_torque)
    if (kp, kv) != (THESIS_KP, THESIS_KV):
        raise BadInputError(
            f"{describe_path(obs)} [gains]: kp_torque = {kp!r}, kv_torque = {kv!r}, but the atlas's thesis "
            f"cells use kp = {THESIS_KP}, kv = {THESIS_KV} (thesis Section 3.5): make them agree"
        )
    files = [obs]
    if not quick:
        files += [models / fname for fname, _ in GENERAL_INERTIA_MODELS]
    return files


def _general_inertia_job(fname: str, label: str) -> dict[str, Any]:
    """Pool job: :func:`general_inertia_study` for the inertia of the built-in model file ``fname``."""
    from workbench.model.rigid_body import load_flotor

    body = load_flotor(models_dir() / fname)
    return general_inertia_study(body.inertia_com, label)


def _multilink_job() -> dict[str, Any]:
    """Pool job: the multi-link Theorem 4 check on the two-link arm."""
    from workbench.studies.multilink_observer import theorem4_check, two_link_arm

    return theorem4_check(two_link_arm())


#: The general-inertia side study: the built-in model files whose inertia it takes, and their labels.
GENERAL_INERTIA_MODELS = (
    ("simulation_flotor.toml", "J (3.35)"),
    ("flotor.toml", "identified J, Table 2.2"),
)


def run_atlas(
    out_dir: str | Path,
    quick: bool = False,
    scheduler: str | None = None,
    workers: int = 2,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) the atlas sweep; write ``torque3d_atlas.json``, the figure and the report section.

    The section goes to ``out_dir/atlas_section/section.json``.

    Parameters
    ----------
    out_dir : path
        Output directory (e.g. ``build/atlas``); per-cell files go to ``out_dir/torque3d_cells/``.
    quick : bool
        Coarse grid and fewer samples.
    scheduler : str, optional
        Address of an existing dask scheduler; default a local cluster.
    workers : int
        Workers of the local cluster.

    Returns
    -------
    dict
        The atlas document.
    """
    if workers < 1:
        raise ValueError(f"run_atlas: workers must be >= 1, got {workers}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    config = AtlasConfig.create(quick)
    input_files = _check_thesis_gains(quick)
    cells = atlas_cells(quick)
    # build the kernels and import the side studies here, so forked workers inherit both
    library()
    import workbench.model.rigid_body
    import workbench.studies.multilink_observer  # noqa: F401

    side: dict[str, Any] = {}
    t_side = time.perf_counter()
    with contextlib.ExitStack() as stack:
        pool = None if scheduler else stack.enter_context(local_pool(workers))
        if pool is not None and not quick:
            # the side studies are the longest jobs: submitted first, they run beside the cells
            side["multilink"] = pool.submit(_multilink_job)
            side["general_inertia"] = [
                pool.submit(_general_inertia_job, f, lb) for f, lb in GENERAL_INERTIA_MODELS
            ]
        results, wall = run_cells(
            cells, config, out / "torque3d_cells", scheduler, workers, progress, pool=pool
        )
        if not quick:
            if pool is None:
                side["multilink"] = _multilink_job()
                side["general_inertia"] = [_general_inertia_job(f, lb) for f, lb in GENERAL_INERTIA_MODELS]
            else:
                side["multilink"] = side["multilink"].result()
                side["general_inertia"] = [fut.result() for fut in side["general_inertia"]]
    side_wall = time.perf_counter() - t_side
    rows = _atlas_rows(results, "torque3d_cells")
    extras: dict[str, Any] = {}
    diag = _identity_diagnosis(results)
    if diag:
        extras["sos_diagnosis"] = diag
    t0 = time.perf_counter()
    r_th = stiffness_number(THESIS_KP, THESIS_KV)
    extras["checks"] = {
        "scaling_residual_derived": scaling_residual(cell_spec(0.5625, 0.5)),
        "scaling_residual_printed_conjugate": scaling_residual(cell_spec(0.5625, 0.5), printed=True),
        "printed_conjugacy_residual": printed_conjugacy_residual(r_th, 0.5),
        "rotational_equivariance_residual": equivariance_residual(r_th, 0.5),
        "identity_tolerance": ERROR_SYSTEM_IDENTITY_REL,
    }
    if not quick:
        gen = side["general_inertia"]
        lines = []
        for g in gen:
            crit = next(
                (
                    rw["torque_fraction"]
                    for rw in g["local"]
                    if rw["stable_directions_derived"] < rw["n_directions"]
                ),
                None,
            )
            last_ok = max(
                (
                    rw["torque_fraction"]
                    for rw in g["local"]
                    if rw["stable_directions_derived"] == rw["n_directions"]
                ),
                default=None,
            )
            lines.append(
                f"{g['name']}: principal moments "
                f"{', '.join(f'{1e3 * v:.3f}' for v in g['principal_moments'])}"
                f" g m^2; every sampled torque direction is locally stable for sigma <= {last_ok}, "
                f"some are unstable from sigma = {'none' if crit is None else crit}; "
                "printed and derived agree in the count of stable "
                "directions (conjugacy tau -> -tau); runaway along the largest principal axis "
                f"(|m| grows {g['runaway_growth_scaled_m'][0][1]:.1f} -> "
                f"{g['runaway_growth_scaled_m'][-1][1]:.1f})"
            )
        extras["general_inertia"] = {
            "studies": gen,
            "summary": "General inertia, thesis gains:\n\n" + "\n".join(f"- {ln}" for ln in lines),
        }
    if not quick:
        ml = side["multilink"]
        th4 = ml["theorem4"]
        ff = ml["first_failing_radius"]
        fail_txt = f"{ff:.3g}" if ff is not None else f"> {ml['largest_tested_radius']:.3g}"
        extras["multilink"] = {
            "result": ml,
            "summary": (
                "Multi-link (4.5), simplified Nicosia-Tomei observer on a two-link arm (1 kg, 0.5 m links, "
                f"Kp = 100 I, kv = 30, |q'| <= {ml['M']:g} rad/s): the error dynamics (4.81)/(4.84) are "
                "confirmed by simulating arm plus observer. Theorem 4's region (4.86) has radius "
                f"{th4['radius']:.4g} "
                f"(velocity radius {th4['velocity_radius']:.3g}, kc = {th4['kc']:.3g}); "
                f"{100 * ml['converged_fraction_inside']:.1f} % of {ml['n']} sampled errors inside it "
                f"converge. "
                f"The SOS estimate (exact Coriolis term instead of the kc bound) certifies V' < 0 up to "
                f"|x'| = {ml['sos']['velocity_radius']:.3g}, a region of radius {ml['sos']['radius']:.4g}; "
                "sampled rays first fail at radius "
                f"{fail_txt}"
                ": Theorem 4 holds and is conservative."
            ),
        }
    rot = rotating_body_study(r_th, 0.5)
    rot_cells = {
        f"zeta={z:g}": rotating_body_study(1 / (4 * z * z), 0.5)["robust_W"] for z in (1.0, 2.0, 10.0)
    }
    par = rot["scan"]["parallel"]
    perp = rot["scan"]["perpendicular"]
    w_par = next((w for w, re, _ in par if re >= 0), None)
    w_perp = next((w for w, re, _ in perp if re >= 0), None)
    to_si = THESIS_KV / (2 * THESIS_LAMBDA)
    extras["rotating_body"] = {
        "thesis": rot,
        "robust_W_by_zeta_sigma_0.5": rot_cells,
        "summary": (
            "Rotating body (J = lambda I, constant omega): the equilibrium keeps e = sigma n, so the torque "
            "estimate stays unbiased, and moves in m by [e0 I + [e x]]^-1 (e x w), w = (2 lambda/kv) omega. "
            f"Thesis gains, sigma = 0.5: the moved equilibrium loses stability at |w| = "
            f"{w_par if w_par is not None else '> 3'} along n and {w_perp if w_perp is not None else '> 3'} "
            f"across "
            f"(x {to_si:.0f} rad/s per unit w).\n\n"
            "Robust result for time-varying |w| <= W from V_a (zeta > 1/2 "
            f"only; none at the thesis gains): largest W at sigma = 0.5: "
            + ", ".join(f"{k}: {v:.3g}" if v is not None else f"{k}: none" for k, v in rot_cells.items())
            + ". For a general J the inertial J turns with the body, so the stationary point "
            "e = (2/kp) J_I(t) tau0 moves and there is no equilibrium."
        ),
    }
    extras_time = time.perf_counter() - t0
    solve_times = [rw["solve_time_s"] for rw in rows]
    doc = {
        "header": {
            **ATLAS_HEADER,
            "quick": quick,
            "config": asdict(config),
            "n_cells": len(rows),
            "sweep_wall_time_s": wall,
            "sweep_and_side_studies_wall_time_s": side_wall,
            "extras_time_s": extras_time,
            "cell_solve_time_s": {"mean": float(np.mean(solve_times)), "max": float(np.max(solve_times))},
            "thesis_gains": {
                "kp": THESIS_KP,
                "kv": THESIS_KV,
                "inertia": THESIS_LAMBDA,
                "damping_ratio": damping_ratio(THESIS_KP, THESIS_KV),
                "critical_torque_fraction": critical_torque_fraction(r_th),
            },
            "checks": extras["checks"],
        },
        "cells": rows,
        "general_inertia": extras.get("general_inertia"),
        "rotating_body": extras["rotating_body"],
        "multilink": extras.get("multilink"),
    }
    write_json_atomic(out / "torque3d_atlas.json", doc)
    atlas_figure(rows, out / "torque3d_atlas.png")
    # OUT, as the other sections name their output directory: the build's path is not part of the result
    cmd = f"python -m workbench.studies.atlas OUT{' --quick' if quick else ''}"
    _section(out, rows, extras, quick, cmd, input_hashes(input_files))
    return doc
