"""The torque estimator's 500 Hz discrete error map: fixed point, spectral radius, exact certificate and
boundary simulation (workbench.estimation.torque_discrete)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from workbench.core.errors import BadInputError
from workbench.core.resources import models_dir
from workbench.core.tolerances import ERROR_SYSTEM_IDENTITY_REL, EXACT_ABS, EXACT_REL, INTEGRATOR_REL
from workbench.estimation import torque_discrete as td
from workbench.estimation.observer_config import load_observer_config
from workbench.lyapunov.certificate import exact_ldl_pivots
from workbench.model.rigid_body import load_flotor
from workbench.studies.atlas.regional import analytic_lyapunov_matrix, analytic_roa_level

KP, KV, LAM = 0.16, 0.45, 0.9e-3


@pytest.fixture(scope="module")
def config():
    return load_observer_config(models_dir() / "observers.toml")


@pytest.fixture(scope="module")
def table22():
    return load_flotor(models_dir() / "flotor.toml").inertia_com


def test_fixed_point_matches_continuous_equilibrium(config, table22) -> None:
    emap = td.build_torque_error_map(td.torque_model(table22, KP, KV, config))
    rng = np.random.default_rng(1)
    for sigma in (0.1, 0.5, 0.8):
        d = rng.standard_normal(3)
        d /= np.linalg.norm(d)
        tau0 = td.torque_for_direction(table22, KP, sigma * d)
        fp = td.discrete_fixed_point(emap, table22, KP, KV, tau0)
        # e* = (2/kp) J tau0 has |e*| = sigma by construction
        assert np.linalg.norm(fp.z_continuous[3:6]) == pytest.approx(sigma, rel=EXACT_REL)
        # w_obs = 0 and h_hat' = 0 at (3.30): every CF4 stage sits still, so the fixed points coincide
        assert fp.difference < EXACT_ABS
        assert fp.residual < EXACT_ABS
        assert fp.spectral_radius < 1.0


def test_small_dt_known_answer(config) -> None:
    """sigma = 0 and a tiny dt: rho(A) -> exp(max Re(lambda_c) dt) (the exact flow's radius)."""
    fine = replace(config, rate_hz=50_000.0)
    rows, _ = td.spectral_scan(LAM * np.eye(3), KP, KV, fine, sigmas=(0.0,), n_fibonacci=2)
    row = rows[0]
    # continuous poles at sigma = 0: -kv/(4 lam) +- i ..., real part -125 rad/s for the thesis's gains
    assert row.continuous_max_real_per_s == pytest.approx(-KV / (4 * LAM), rel=ERROR_SYSTEM_IDENTITY_REL)
    assert row.max_spectral_radius == pytest.approx(math.exp(-KV / (4 * LAM) * fine.dt), rel=INTEGRATOR_REL)
    assert row.n_certified == row.n_directions


def test_exact_certificate_rejects_tampering(config) -> None:
    emap = td.build_torque_error_map(td.torque_model(LAM * np.eye(3), KP, KV, config))
    tau0 = td.torque_for_direction(LAM * np.eye(3), KP, [0.0, 0.0, 0.5])
    A = td.scaled_jacobian(td.discrete_fixed_point(emap, LAM * np.eye(3), KP, KV, tau0).A, KV)
    cert = td.certify_schur(A)
    assert cert.proved and cert.min_pivot_X > 0 and cert.min_pivot_decrease > 0
    assert cert.robustness_radius > 0
    # the same X does not certify a matrix with spectral radius > 1
    ok, _, _ = td.check_schur_certificate(A * (1.01 / max(abs(np.linalg.eigvals(A)))), cert.X)
    assert not ok
    # nor does an indefinite X
    X_bad = cert.X.copy()
    X_bad[0, 0] = -1.0
    assert not td.check_schur_certificate(A, X_bad)[0]
    # nor an X tampered to lose symmetry
    X_asym = cert.X.copy()
    X_asym[0, 1] += 1e-3
    assert not td.check_schur_certificate(A, X_asym)[0]
    # a matrix scaled past the unit circle gets no certificate at all
    assert not td.certify_schur(A * (1.05 / max(abs(np.linalg.eigvals(A))))).proved


def test_exact_ldl_known_answers() -> None:
    from fractions import Fraction as F

    assert exact_ldl_pivots([[F(2), F(1)], [F(1), F(2)]]) == [F(2), F(3, 2)]
    assert exact_ldl_pivots([[F(1), F(2)], [F(2), F(1)]]) is None  # eigenvalues 3, -1
    # semidefinite is not definite: exact zero pivot
    assert exact_ldl_pivots([[F(1), F(1)], [F(1), F(1)]]) is None
    with pytest.raises(BadInputError):
        exact_ldl_pivots([[F(1), F(0)], [F(1), F(1)]])


def test_scan_thesis_gains_certified_and_below_one(config, table22) -> None:
    rows, per = td.spectral_scan(table22, KP, KV, config, sigmas=(0.1, 0.5), n_fibonacci=6)
    assert len(per) == 2 * 12
    for row in rows:
        assert row.n_directions == 12
        assert row.n_certified == 12
        assert 0.0 < row.margin < 1.0
        assert row.max_fixed_point_difference < EXACT_ABS
    # radius grows with the torque fraction (the continuous spectrum moves toward the axis)
    assert rows[1].max_spectral_radius > rows[0].max_spectral_radius


def test_boundary_simulation_converges_for_analytic_region(config) -> None:
    r = KP / KV**2
    sigma = 0.3
    rho = analytic_roa_level(r, sigma)
    assert rho is not None
    region = td.QuadraticRegion(
        LAM * np.eye(3), KP, KV, sigma, LAM, analytic_lyapunov_matrix(), rho, "atlas V_a"
    )
    res = td.boundary_simulation(region, config, n_samples=24, seed=3)
    assert res.converged and res.counterexample is None
    assert res.max_final_distance < res.tolerance
    assert res.max_initial_distance > 10 * res.tolerance  # the samples did start away from the fixed point
    # the torque estimate converged too: tau_est - tau0 = (kp/(2 lam)) (e - p), so within that gain times tol
    assert res.max_torque_error_N_m < KP / (2 * LAM) * res.tolerance
    assert res.horizon_steps > 0 and res.spectral_radius < 1.0


def test_boundary_simulation_reports_counterexample(config) -> None:
    """A tolerance below the rounding floor cannot be met: the worst sample is returned with its physical
    initial state."""
    r = KP / KV**2
    rho = analytic_roa_level(r, 0.2)
    assert rho is not None
    region = td.QuadraticRegion(LAM * np.eye(3), KP, KV, 0.2, LAM, analytic_lyapunov_matrix(), rho)
    res = td.boundary_simulation(region, config, n_samples=4, seed=5, tolerance=EXACT_ABS * 1e-10)
    # the horizon is computed for the asked tolerance; rounding keeps the distance above 1e-22
    assert not res.converged
    assert res.counterexample is not None
    assert set(res.counterexample) == {"mu_N_m_s", "e_quat", "tau0_N_m", "final_distance_scaled"}


def test_bad_input(config) -> None:
    emap = td.build_torque_error_map(td.torque_model(LAM * np.eye(3), KP, KV, config))
    with pytest.raises(BadInputError, match=">= 1"):
        td.discrete_fixed_point(
            emap, LAM * np.eye(3), KP, KV, td.torque_for_direction(LAM * np.eye(3), KP, [0, 0, 1.2])
        )
    region = td.QuadraticRegion(LAM * np.eye(3), KP, KV, 0.3, LAM, analytic_lyapunov_matrix(), 5.0)
    with pytest.raises(BadInputError, match="hemisphere"):
        td.boundary_simulation(region, config, n_samples=8)
    with pytest.raises(BadInputError):
        td.spectral_scan(LAM * np.eye(3), KP, KV, config, sigmas=(1.0,))
