"""The guarantee's measurements: certified regions for every torque direction, in physical units.

:func:`guarantee_rows` runs, per body and torque fraction, the direction-robust certificate and its physical
radii; :func:`limiting_factor` names what bounds each row (module notes of
:mod:`workbench.studies.guarantee`). Nothing here formats text.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from workbench.core.resources import models_dir
from workbench.core.tolerances import LYAPUNOV_EPSILON
from workbench.estimation.gain_design import DEFAULT_ZETA_GRID, QUICK_ZETA_GRID, design_gains
from workbench.estimation.observer_config import load_observer_config
from workbench.estimation.torque_discrete import boundary_simulation, spectral_scan
from workbench.estimation.torque_guarantee import (
    PRINCIPAL_HALF_TURNS,
    TorqueRegion,
    certify_direction_robust_region,
    general_torque_system,
    invariant_matrix_basis,
    principal_axes,
    stays_off_equator,
)
from workbench.estimation.torque_guarantee_units import PhysicalRadii, physical_radii
from workbench.estimation.torque_moving import simulate_rotating_scaled, ultimate_bound
from workbench.lyapunov.polynomial import Polynomial
from workbench.lyapunov.vs_constraints import restrict
from workbench.lyapunov.vs_iteration import enlarge_region
from workbench.model.actuation import load_actuation
from workbench.model.rigid_body import FlotorParams, load_flotor
from workbench.model.sensor import load_sensor_file
from workbench.studies.atlas.numbers import THESIS_LAMBDA, critical_torque_fraction, runaway_threshold

__all__ = [
    "BODIES",
    "FULL_SIGMAS",
    "QUICK_SIGMAS",
    "GuaranteeRow",
    "GuaranteeSettings",
    "guarantee_row",
    "guarantee_rows",
    "limiting_factor",
    "load_bodies",
    "settings_for",
    "thesis_gains",
]

log = logging.getLogger(__name__)

#: Torque fractions of the guarantee table (the requirement's grid).
FULL_SIGMAS: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
QUICK_SIGMAS: tuple[float, ...] = (0.1, 0.4, 0.7)
#: The bodies: the identified flotor (Table 2.2) and the simulation body (3.35), files in ``models/``.
BODIES: tuple[tuple[str, str], ...] = (
    ("flotor.toml", "identified flotor (Table 2.2)"),
    ("simulation_flotor.toml", "simulation body (3.35)"),
)
#: A level within this fraction of the sampled bound of its V is limited by V itself (its degree).
NEAR_SAMPLED_BOUND = 0.9


@dataclass(frozen=True)
class GuaranteeSettings:
    """What one run measures: torque fractions, bodies, level-search solves per fraction."""

    sigmas: tuple[float, ...]
    bodies: tuple[tuple[str, str], ...]
    steps: int
    quick: bool


def settings_for(quick: bool) -> GuaranteeSettings:
    """Full: the nine fractions of the grid for both bodies; quick: three fractions, the identified flotor."""
    return GuaranteeSettings(
        QUICK_SIGMAS if quick else FULL_SIGMAS, BODIES[:1] if quick else BODIES, 4 if quick else 5, quick
    )


@dataclass(frozen=True)
class GuaranteeRow:
    """One body and torque fraction: the certified region and what it means physically.

    ``region`` and ``radii`` are the library's results; ``runaway_w_rad_per_s`` is the smallest
    angular-velocity-estimate error (rad/s, attitude estimate correct) from which the atlas's runaway
    theorem refutes convergence for a torque along the largest principal axis; ``time_s`` the wall time.
    """

    body: str
    label: str
    region: TorqueRegion
    radii: PhysicalRadii
    runaway_w_rad_per_s: float
    local_boundary_uniform: float
    limited_by: str
    time_s: float


def thesis_gains(models: Path | None = None) -> tuple[float, float]:
    """The torque estimator's ``(kp, kv)`` from ``models/observers.toml`` (kg^2 m^4 s^-2, N m s)."""
    cfg = load_observer_config((models or models_dir()) / "observers.toml")
    return float(cfg.gains.kp_torque), float(cfg.gains.kv_torque)


def load_bodies(
    settings: GuaranteeSettings, models: Path | None = None
) -> list[tuple[str, str, FlotorParams]]:
    """The bodies of ``settings`` as ``(file name, label, FlotorParams)``."""
    root = models or models_dir()
    return [(name, label, load_flotor(root / name)) for name, label in settings.bodies]


def limiting_factor(region: TorqueRegion, radii: PhysicalRadii) -> str:
    """What bounds the certified region of one row, in words (the section's "limited by" column).

    Local instability (some sampled direction's linearisation is not Hurwitz) leaves no region; otherwise
    the level is limited by the quadratic ``V`` itself when it is within :data:`NEAR_SAMPLED_BOUND` of the
    sampled level where ``V' >= 0``, by the hemisphere when it reached the ``|e| < 1`` bound, and else by the
    certificate's multipliers (the level search stopped below the sampled bound).
    """
    if not region.locally_stable_sampled:
        return "local instability (a sampled direction)"
    if not region.validated:
        return "no quadratic certificate (degree of V; sampled evidence)"
    if region.rho >= NEAR_SAMPLED_BOUND * region.e_bound_level:
        return "the hemisphere |e| < 1"
    if (
        math.isfinite(region.level_upper_bound)
        and region.rho >= NEAR_SAMPLED_BOUND * region.level_upper_bound
    ):
        return "the quadratic V (degree 2; sampled bound)"
    return "the multipliers (level below V's sampled bound)"


def guarantee_row(
    settings: GuaranteeSettings, name: str, sigma: float, models: Path | None = None
) -> GuaranteeRow:
    """Certify the body of model file ``name`` at torque fraction ``sigma`` (thesis gains) with its radii.

    One job of the stage's pool: it reads its own inputs, so rows run in any order and in any process with
    the same result.
    """
    kp, kv = thesis_gains(models)
    root = models or models_dir()
    actuation = load_actuation(root / "actuation.toml")
    label = dict(settings.bodies)[name]
    body = load_flotor(root / name)
    J = np.asarray(body.inertia_com, dtype=float)
    lam_max = float(np.linalg.eigvalsh(J)[-1])
    r = kp / kv**2
    t0 = time.perf_counter()
    region = certify_direction_robust_region(J, kp, kv, sigma, steps=settings.steps)
    radii = physical_radii(region, com=body.com, actuation=actuation)
    # the runaway theorem on the largest principal axis: |m| = |mu| / kv above the threshold, e = 0
    w_run = kv * runaway_threshold(r, sigma) / lam_max
    log.info("%s sigma %.2f: rho %.4g validated %s", name, sigma, region.rho, region.validated)
    return GuaranteeRow(
        name,
        label,
        region,
        radii,
        w_run,
        critical_torque_fraction(r),
        limiting_factor(region, radii),
        time.perf_counter() - t0,
    )


def guarantee_rows(settings: GuaranteeSettings, models: Path | None = None) -> list[GuaranteeRow]:
    """Certify every ``(body, sigma)`` of ``settings`` at the thesis gains and measure its physical radii."""
    return [
        guarantee_row(settings, name, sigma, models)
        for name, _ in settings.bodies
        for sigma in settings.sigmas
    ]


# ---------------------------------------------------------------------------------- the 500 Hz loop


def discrete_rows(
    settings: GuaranteeSettings,
    rows: list[GuaranteeRow] | tuple[GuaranteeRow, ...],
    models: Path | None = None,
) -> list[dict[str, Any]]:
    """The discrete 500 Hz update against the certified regions, per body and torque fraction.

    The spectral radius of the discrete error map's Jacobian at its fixed point, certified exactly at each
    sampled direction (:func:`~workbench.estimation.torque_discrete.spectral_scan`), and the real update run
    from states on each validated region's boundary (:func:`~workbench.estimation.torque_discrete.
    boundary_simulation`, simulation evidence).
    """
    root = models or models_dir()
    cfg = load_observer_config(root / "observers.toml")
    kp, kv = float(cfg.gains.kp_torque), float(cfg.gains.kv_torque)
    out: list[dict[str, Any]] = []
    for name, label, body in load_bodies(settings, models):
        J = np.asarray(body.inertia_com, dtype=float)
        spectral, _ = spectral_scan(J, kp, kv, cfg, sigmas=settings.sigmas)
        for srow in spectral:
            reg = next(
                (g.region for g in rows if g.body == name and abs(g.region.sigma - srow.sigma) < 1e-12), None
            )
            sim = boundary_simulation(reg, cfg) if reg is not None and reg.validated else None
            out.append(
                {
                    "body": name,
                    "label": label,
                    "sigma": srow.sigma,
                    "n_directions": srow.n_directions,
                    "n_certified": srow.n_certified,
                    "max_spectral_radius": srow.max_spectral_radius,
                    "continuous_radius": srow.continuous_radius,
                    "margin": srow.margin,
                    "min_robustness_radius": srow.min_robustness_radius,
                    "boundary_samples": sim.n_samples if sim else 0,
                    "boundary_converged": None if sim is None else sim.converged,
                    "boundary_max_final_distance": None if sim is None else sim.max_final_distance,
                    "boundary_horizon_s": None if sim is None else sim.horizon_s,
                    "counterexample": None if sim is None else sim.counterexample,
                }
            )
    return out


# ---------------------------------------------------------------------------------- a moving body

#: Rotation-rate bounds of the moving-body table, rad/s, and the torque fraction it is computed at.
FULL_RATES: tuple[float, ...] = (5.0, 20.0, 80.0)
QUICK_RATES: tuple[float, ...] = (20.0,)
MOVING_SIGMA = 0.1


def moving_rows(settings: GuaranteeSettings, kp: float, kv: float) -> list[dict[str, Any]]:
    """Certified ultimate bounds on ``|tau_est - tau0|`` (N m) for ``|omega(t)| <= W``, ``J = lambda I``.

    :func:`~workbench.estimation.torque_moving.ultimate_bound` with the atlas's ``V_a`` from its rest level
    (the thesis's uniform inertia 0.9 g m^2), beside the closed-form bound and scaled simulation evidence.
    A rotating non-uniform body has a time-varying inertia in inertial axes and a moving equilibrium; it is
    not certified here.
    """
    rates = QUICK_RATES if settings.quick else FULL_RATES
    lam = THESIS_LAMBDA
    r = kp / kv**2
    out: list[dict[str, Any]] = []
    prev: tuple[float, float] | None = None
    for W in rates:
        # b grows like W^2 (the annulus term is linear in omega): bracket the next search from the last bound
        bracket = (
            None if prev is None else (0.25 * prev[1] * (W / prev[0]) ** 2, 4 * prev[1] * (W / prev[0]) ** 2)
        )
        b = ultimate_bound(lam, kp, kv, MOVING_SIGMA, W, rel=0.1, bracket=bracket)
        if b.proved and b.b is not None:
            prev = (W, b.b)
        ev = simulate_rotating_scaled(
            r, MOVING_SIGMA, b.W_scaled, b.rho, n_samples=100 if settings.quick else 200
        )
        out.append(
            {
                "W_rad_s": W,
                "sigma": MOVING_SIGMA,
                "proved": b.proved,
                "b": b.b,
                "torque_error_bound_N_m": b.torque_error_bound_N_m,
                "analytic_torque_error_bound_N_m": b.analytic_torque_error_bound_N_m,
                "simulated_torque_error_N_m": kp / (2 * lam) * ev.max_late_e_error,
                "left_hemisphere": ev.left_hemisphere,
                "reason": b.reason,
                "solve_time_s": b.solve_time_s,
            }
        )
    return out


# ---------------------------------------------------------------------------------- the V search

#: The case the V search is run on (full builds): the identified flotor at this torque fraction.
VSEARCH_SIGMA = 0.3
VSEARCH_ITERATIONS = 1


def _quadratic_matrix(vz: Polynomial) -> np.ndarray:
    """The symmetric matrix of a quadratic form given as a Polynomial in ``z``."""
    n = vz.nvars
    pm = np.zeros((n, n))
    for mono, coef in vz.terms.items():
        i, j = [k for k, e in enumerate(mono) for _ in range(e)]
        pm[i, j] = pm[j, i] = float(coef) if i == j else float(coef) / 2
    return pm


def _constraint_sampler(sigma: float) -> Any:
    """Points of the constraint set (sphere, hemisphere, ``|p| = sigma``) in ``(dm, dx0, de, p)``."""
    c = math.sqrt(1 - sigma**2)

    def sample(rng: np.random.Generator, count: int) -> np.ndarray:
        q = rng.standard_normal((count, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        q *= np.where(q[:, :1] < 0, -1.0, 1.0)
        p = rng.standard_normal((count, 3))
        p *= sigma / np.linalg.norm(p, axis=1, keepdims=True)
        dm = rng.standard_normal((count, 3)) * rng.uniform(0, 1, (count, 1)) ** 2
        return np.column_stack([dm, q[:, 0] - c, q[:, 1:] - p, p])

    return sample


def vsearch_rows(
    settings: GuaranteeSettings,
    rows: list[GuaranteeRow] | tuple[GuaranteeRow, ...],
    models: Path | None = None,
) -> list[dict[str, Any]]:
    """The V-s iteration (:func:`workbench.lyapunov.vs_iteration.enlarge_region` on the constraint set, the
    direction as parameters) from the fixed ``V`` of the identified flotor at :data:`VSEARCH_SIGMA`: the
    physical radii before and after (full builds only; both validated exactly)."""
    if settings.quick:
        return []
    base = next(
        (g for g in rows if g.body == "flotor.toml" and abs(g.region.sigma - VSEARCH_SIGMA) < 1e-12), None
    )
    if base is None or not base.region.validated:
        return []
    reg = base.region
    # in J's principal axes with the half-turns (as the region was found): block-diagonal programs
    R, moments = principal_axes(reg.J)
    T = np.block([[R, np.zeros((3, 3))], [np.zeros((3, 3)), R]])
    sysm = general_torque_system(np.diag(moments), reg.kp, reg.kv, reg.sigma)
    P0 = T.T @ reg.P @ T
    P0 = 0.5 * (P0 + P0.T)
    P0[sum(invariant_matrix_basis()) == 0] = 0.0  # the rounding residue off the invariant pattern
    zidx = (0, 1, 2, 4, 5, 6)
    t0 = time.perf_counter()
    res = enlarge_region(
        sysm.f,
        sysm.x,
        2,
        V0=ca.mtimes([sysm.z.T, ca.DM(P0), sysm.z]),
        iterations=VSEARCH_ITERATIONS,
        equalities=[sysm.sphere, sysm.direction],
        inequalities=[sysm.hemisphere],
        v_states=sysm.z,
        epsilon=LYAPUNOV_EPSILON * min(1.0, sysm.r),
        sampler=_constraint_sampler(reg.sigma),
        level_upper_hint=lambda vp: _e_cap(_quadratic_matrix(restrict(vp, zidx)), reg.sigma),
        level_guess=reg.rho,
        symmetry=PRINCIPAL_HALF_TURNS,
    )
    wall = time.perf_counter() - t0
    after = None
    if res.proved and res.V_polynomial is not None:
        pm = T @ _quadratic_matrix(restrict(res.V_polynomial, zidx)) @ T.T  # body axes
        pm = 0.5 * (pm + pm.T)
        ok = stays_off_equator(pm, res.rho, reg.sigma) and all(c.proved for c in res.certificates)
        new = replace(reg, P=pm, rho=res.rho if ok else 0.0, validated=ok, candidate="V-s iteration")
        body = next(b for n, _, b in load_bodies(settings, models) if n == base.body)
        actuation = load_actuation((models or models_dir()) / "actuation.toml")
        after = physical_radii(new, com=body.com, actuation=actuation) if ok else None
    return [
        {
            "label": base.label,
            "sigma": reg.sigma,
            "fixed_w_err_rad_per_s": base.radii.w_err_rad_per_s,
            "fixed_attitude_deg": base.radii.attitude_deg,
            "searched_w_err_rad_per_s": None if after is None else after.w_err_rad_per_s,
            "searched_attitude_deg": None if after is None else after.attitude_deg,
            "proved": after is not None,
            "iterations": VSEARCH_ITERATIONS,
            "reason": res.reason,
            "time_s": wall,
        }
    ]


def _e_cap(P: np.ndarray, sigma: float) -> float:
    """Largest level of ``z^T P z`` whose set keeps ``|e| < 1`` (so it never meets ``e0 = 0``)."""
    pinv = np.linalg.inv(P)
    return ((1 - sigma) / (1 + 1e-6)) ** 2 / float(np.linalg.eigvalsh(pinv[3:6, 3:6])[-1])


# ---------------------------------------------------------------------------------- gains


#: The thesis's estimator bandwidth (small-angle natural frequency), rad/s.
THESIS_BANDWIDTH_RAD_S = 222.0


def gain_rows(settings: GuaranteeSettings, models: Path | None = None) -> dict[str, Any]:
    """The gain family at the thesis bandwidth for the identified flotor: local boundary (sampled, evidence)
    and estimate noise under the thesis sensor, per damping ratio (:func:`~workbench.estimation.gain_design.
    design_gains` without the certified search, which ``workbench estimator gains`` runs)."""
    root = models or models_dir()
    cfg = load_observer_config(root / "observers.toml")
    sensor = load_sensor_file(root / "sensors" / "thesis.toml")
    flotor = load_flotor(root / "flotor.toml")
    design = design_gains(
        flotor,
        THESIS_BANDWIDTH_RAD_S,
        cfg,
        sensor,
        zeta_grid=QUICK_ZETA_GRID if settings.quick else DEFAULT_ZETA_GRID,
        certify_mode="none",
        certify_reference=False,
    )
    return design.as_dict()
