"""One cell of the torque atlas: the sweep settings and everything that can be established for a cell.

:func:`analyse_cell` combines, for one ``(zeta, sigma)`` cell, the local verdict (certified eigenvalue signs
and an LMI rate, :mod:`workbench.lyapunov.linear_stability`), the regional certificates
(:mod:`workbench.studies.atlas.regional`), the global refutation (:mod:`workbench.studies.atlas.runaway`)
and the simulation evidence (:mod:`workbench.studies.atlas.simulation`) into one JSON-ready dict with
timings. :class:`AtlasConfig` holds the settings of a sweep and the digest that decides whether a saved cell
file can be reused.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from workbench.lyapunov.linear_stability import certified_eigenvalues, lmi_certificate
from workbench.studies.atlas.numbers import CellSpec, critical_torque_fraction
from workbench.studies.atlas.regional import (
    SOSRegion,
    analytic_identity_region,
    analytic_lyapunov_matrix,
    analytic_roa_level,
    capture_sets,
    half_turn_average,
    sampled_level_bound,
    sos_region_of_attraction,
)
from workbench.studies.atlas.runaway import periodic_orbit, runaway_counterexample
from workbench.studies.atlas.simulation import CertifiedSets, sample_initial_states, simulate_batch
from workbench.studies.atlas.system import scaled_linearisation

__all__ = ["FORMAT_VERSION", "AtlasConfig", "analyse_cell"]

#: Version of the cell-file format (part of :meth:`AtlasConfig.digest`).
FORMAT_VERSION = 4


@dataclass(frozen=True)
class AtlasConfig:
    """Sweep settings (both modes are recorded in the JSON header).

    Attributes
    ----------
    quick : bool
        The coarse mode (no periodic orbit, the LMI candidate's SOS region only where ``V_a`` has none).
    n_samples : int
        Sampled initial states per cell.
    max_steps : int
        RK4 steps of the simulation of a stable cell (a quarter for an unstable one).
    sos_steps : int
        SOS solves of the level search of the LMI candidate.
    lmi_sos : bool
        Search an SOS region for the LMI candidate (for ``r >= 1/16``) as well as for ``V_a``.
    """

    quick: bool
    n_samples: int
    max_steps: int
    sos_steps: int
    lmi_sos: bool

    @classmethod
    def create(cls, quick: bool) -> AtlasConfig:
        """Full: 10,000 samples, 2,400 RK4 steps; quick: 1,000 samples, 600 steps, one SOS candidate."""
        if quick:
            return cls(True, 1000, 600, 2, False)
        return cls(False, 10000, 2400, 2, True)

    def digest(self) -> str:
        """Hash of the settings: a cell file is reused only if it was made with the same settings."""
        return (
            hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:12]
            + f"v{FORMAT_VERSION}"
        )


def analyse_cell(spec: CellSpec, config: AtlasConfig) -> dict[str, Any]:
    """Everything that can be established for one cell (module notes); a JSON-ready dict with timings."""
    t_cell = time.perf_counter()
    cpu_cell = time.process_time()
    timings: dict[str, float] = {}
    r, sigma = spec.r, spec.sigma
    # local
    t0 = time.perf_counter()
    A, _ = scaled_linearisation(r, sigma)
    eig = certified_eigenvalues(A)
    sigma_c = critical_torque_fraction(r)
    stable = eig.sign == "negative"
    lmi = lmi_certificate(A, -eig.max_real) if stable else None
    timings["local_s"] = time.perf_counter() - t0
    # regional
    t0 = time.perf_counter()
    regions: list[SOSRegion] = []
    ellipsoids: list[tuple[np.ndarray, float]] = []
    rho_a = analytic_roa_level(r, sigma)
    if stable:
        if rho_a is not None:
            reg = sos_region_of_attraction(
                r, sigma, analytic_lyapunov_matrix(), "analytic", levels=[rho_a * (1 - 1e-3)]
            )
            regions.append(reg)
            if not reg.validated:
                # heavily damped cells: the SOS margin is below the solver's accuracy; the identity
                # proof separates the scales (analytic_identity_region)
                regions.append(analytic_identity_region(r, sigma, rho_a * (1 - 1e-3)))
        # for zeta > 2 (r < 1/16) the LMI candidate certified no more than V_a in the full sweep: skip it
        if lmi is not None and ((config.lmi_sos and r >= 1 / 16) or rho_a is None):
            P = half_turn_average(lmi.P)
            P = P / float(np.linalg.eigvalsh(P)[-1])
            hi = sampled_level_bound(r, sigma, P)
            regions.append(sos_region_of_attraction(r, sigma, P, "lmi", rho_hi=hi, steps=config.sos_steps))
    for reg in regions:
        if reg.validated and reg.inside_hemisphere:
            ellipsoids.append((reg.P, reg.rho))
    capture = capture_sets(r, sigma) if stable else []
    timings["sos_s"] = time.perf_counter() - t0
    # global
    t0 = time.perf_counter()
    # sigma = 0 is Salcudean's Theorem 1 (global convergence, proved in the literature, not re-certified here)
    runaway = runaway_counterexample(r, sigma) if sigma > 0 else None
    orbit = periodic_orbit(r, sigma) if (not config.quick and sigma > 0) else None
    timings["global_s"] = time.perf_counter() - t0
    # simulation
    t0 = time.perf_counter()
    X0 = sample_initial_states(config.n_samples)
    sets = CertifiedSets(sigma, tuple(ellipsoids), tuple(capture)) if stable else None
    # an unstable equilibrium attracts only its stable manifold (measure zero): a shorter horizon suffices
    steps = config.max_steps if stable else config.max_steps // 4
    sim = simulate_batch(r, sigma, X0, sets, max_steps=steps)
    timings["simulation_s"] = time.perf_counter() - t0
    timings["cell_s"] = time.perf_counter() - t_cell
    # CPU time of this process (solver threads excluded): less sensitive to a shared, loaded machine
    timings["cell_cpu_s"] = time.process_time() - cpu_cell
    best_sos = max(
        (reg.ball_radius for reg in regions if reg.validated and reg.inside_hemisphere), default=None
    )
    capture_ball = max((min(R - sigma, d / math.sqrt(2)) for R, d in capture), default=None)
    a_ball = (
        math.sqrt(rho_a / float(np.linalg.eigvalsh(analytic_lyapunov_matrix())[-1]))
        if (rho_a is not None and stable)
        else None
    )
    to_si = spec.kv / (2 * spec.inertia)
    return {
        "key": spec.key,
        "label": spec.label,
        "damping_ratio": spec.zeta,
        "stiffness_number_r": r,
        "kp": spec.kp,
        "kv": spec.kv,
        "inertia": spec.inertia,
        "torque_fraction": sigma,
        "torque_N_m": spec.tau0,
        "time_scale_s": spec.time_scale,
        "max_real_eigenvalue": eig.max_real * to_si,
        "max_real_eigenvalue_scaled": eig.max_real,
        "eigenvalue_margin_scaled": eig.margin,
        "eigenvalue_sign": eig.sign,
        "inertia_certificate": eig.inertia_certified,
        "eigenvalues_scaled": [[z.real, z.imag] for z in eig.eigenvalues],
        "critical_torque_fraction": sigma_c,
        "locally_stable": bool(stable),
        "lmi_rate_scaled": lmi.alpha if lmi else None,
        "lmi_rate_per_s": lmi.alpha * to_si if lmi else None,
        "lmi_P": lmi.P.tolist() if lmi else None,
        "sos_regions": [
            {
                "candidate": reg.candidate,
                "method": reg.method,
                "note": reg.note,
                "rho": reg.rho,
                "validated": reg.validated,
                "inside_hemisphere": reg.inside_hemisphere,
                "ball_radius": reg.ball_radius,
                "n_solves": reg.n_solves,
                "solve_time_s": reg.solve_time_s,
                "levels_tried": [list(t) for t in reg.rho_tried],
                "P": reg.P.tolist(),
            }
            for reg in regions
        ],
        "certified_roa_radius": best_sos,
        "analytic_roa_level": rho_a if stable else None,
        "analytic_roa_radius": a_ball,
        "capture_sets": [list(c) for c in capture],
        "capture_ball_radius": capture_ball,
        "global": "refuted" if sigma > 0 else "open",
        "counterexample": runaway,
        "periodic_orbit": orbit,
        "converged_fraction": sim.converged_fraction,
        "simulation": asdict(sim),
        "timings_s": timings,
    }
