"""Direction-robust regions of the torque estimator (:mod:`workbench.estimation.torque_guarantee`, units).

Oracles: the derived physical error system (scaling), CasADi differentiation (linearisation), the atlas's
fixed-direction SOS region for ``J = lambda I`` (equivariance; the atlas is a study, imported here only),
re-validation against tampered data, and brute-force sampling of the physical balls.
"""

from __future__ import annotations

import math
from dataclasses import replace
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest

from workbench.core.errors import BadInputError
from workbench.core.resources import models_dir
from workbench.core.sphere_sampling import directions_with_axes
from workbench.core.tolerances import EXACT_REL, SOS_AGREEMENT_REL
from workbench.estimation.torque_guarantee import (
    KAPPA_MAX,
    N_DIRECTIONS,
    PRINCIPAL_HALF_TURNS,
    TorqueRegion,
    _decay_lmi,
    analytic_lyapunov_matrix,
    certify_direction_robust_region,
    general_torque_system,
    invariant_matrix_basis,
    linearisation,
    max_real_eigenvalue,
    principal_axes,
    region_problem,
    scaling_residual,
)
from workbench.estimation.torque_guarantee_units import (
    attitude_transform,
    physical_radii,
    velocity_scale,
    velocity_transform,
)
from workbench.lyapunov.certificate import exact_positive_definite, validate
from workbench.lyapunov.robust_decrease import certify_decrease, decrease_program
from workbench.model.rigid_body import load_flotor

KP, KV = 0.16, 0.45
#: Scaled vs derived physical rates (relative); the two differ only by rounding.
SCALING_TOL = 1e-10


def _inertia(name: str) -> np.ndarray:
    return load_flotor(models_dir() / name).inertia_com


@pytest.mark.parametrize("name", ["flotor.toml", "simulation_flotor.toml"])
def test_scaled_system_is_the_derived_one(name: str) -> None:
    for sigma in (0.0, 0.3, 0.8):
        system = general_torque_system(_inertia(name), KP, KV, sigma)
        assert scaling_residual(system, n_points=8, seed=3) <= SCALING_TOL


def test_scaled_system_random_inertia() -> None:
    rng = np.random.default_rng(4)
    A = rng.standard_normal((3, 3))
    J = 1e-3 * (A @ A.T + np.eye(3))
    system = general_torque_system(J, KP, KV, 0.4)
    assert scaling_residual(system, n_points=8) <= SCALING_TOL
    assert system.lambda_ref == pytest.approx(float(np.linalg.eigvalsh(J)[-1]))
    assert np.max(np.linalg.eigvalsh(system.W)) == pytest.approx(
        1 / float(np.min(np.linalg.eigvalsh(J / system.lambda_ref)))
    )


def test_linearisation_matches_casadi_jacobian() -> None:
    """``A(p)`` against the Jacobian of the polynomial field with ``e0 = sqrt(1 - |e|^2)`` eliminated."""
    system = general_torque_system(_inertia("simulation_flotor.toml"), KP, KV, 0.5)
    y = ca.SX.sym("y", 6)  # (dm, de)
    p = ca.DM(0.5 * np.array([0.36, -0.48, 0.8]))
    e = p + y[3:6]
    dx0 = ca.sqrt(1 - ca.sumsqr(e)) - system.c
    xs = ca.vertcat(y[0:3], dx0, y[3:6], p)
    f = ca.substitute(system.f, system.x, xs)
    jac = np.array(ca.Function("j", [y], [ca.jacobian(ca.vertcat(f[0:3], f[4:7]), y)])(np.zeros(6)))
    assert np.max(np.abs(jac - linearisation(system, np.array(p).ravel()))) < 1e-12


def test_bad_input_is_named() -> None:
    J = _inertia("flotor.toml")
    with pytest.raises(BadInputError, match="sigma"):
        general_torque_system(J, KP, KV, 1.0)
    with pytest.raises(BadInputError, match="positive definite"):
        general_torque_system(-J, KP, KV, 0.2)
    with pytest.raises(BadInputError, match="kp"):
        general_torque_system(J, -1.0, KV, 0.2)
    with pytest.raises(BadInputError, match="6x6"):
        certify_direction_robust_region(J, KP, KV, 0.2, P=np.eye(5))


def test_exact_positive_definite() -> None:
    third = Fraction(1, 3)
    assert exact_positive_definite([[Fraction(1), third], [third, Fraction(1)]])
    assert not exact_positive_definite([[Fraction(1), Fraction(1)], [Fraction(1), Fraction(1)]])  # singular
    assert not exact_positive_definite([[Fraction(1), Fraction(2)], [Fraction(2), Fraction(1)]])


def _hand_region(J: np.ndarray, sigma: float, rho: float) -> TorqueRegion:
    """A region object for the geometry of the physical balls only (no decrease claim is tested with it)."""
    lam = float(np.linalg.eigvalsh(J)[-1])
    P = analytic_lyapunov_matrix()
    return TorqueRegion(
        J,
        KP,
        KV,
        sigma,
        lam,
        KP / KV**2,
        P,
        "analytic",
        rho,
        True,
        True,
        math.inf,
        1.0,
        True,
        -1.0,
        0,
        0.0,
        "",
    )


def _V(P: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.einsum("ni,ij,nj->n", z, P, z)


@pytest.mark.parametrize("name", ["flotor.toml", "simulation_flotor.toml"])
def test_physical_balls_lie_in_the_region_by_sampling(name: str) -> None:
    fl = load_flotor(models_dir() / name)
    J = fl.inertia_com
    region = _hand_region(J, 0.2, 0.08)
    radii = physical_radii(region, com=fl.com)
    assert radii.w_err_checked and radii.attitude_checked
    assert 0 < radii.w_err_rad_per_s <= radii.w_err_upper_rad_per_s
    assert 0 < radii.attitude_deg <= radii.attitude_upper_deg
    rng = np.random.default_rng(11)
    n = 20000
    d = rng.standard_normal((n, 3))
    p = 0.2 * d / np.linalg.norm(d, axis=1, keepdims=True)
    u = rng.standard_normal((n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = u * radii.w_err_rad_per_s * np.sqrt(rng.uniform(0.9, 1.0, (n, 1)))  # mostly near the boundary
    z = np.concatenate([w @ J.T / KV - p, -p], axis=1)
    assert np.all(_V(region.P, z) <= region.rho)
    s = math.sin(math.radians(radii.attitude_deg) / 2)
    e = u * s * np.sqrt(rng.uniform(0.9, 1.0, (n, 1)))
    z = np.concatenate([-p, e - p], axis=1)
    assert np.all(_V(region.P, z) <= region.rho)
    # the transforms are the stated ones (exact): z = T x
    Tv = np.array([[float(v) for v in row] for row in velocity_transform(region)])
    wt = w[0] / float(velocity_scale(region))
    assert np.allclose(Tv @ np.concatenate([wt, p[0]]), np.concatenate([J @ w[0] / KV - p[0], -p[0]]))
    Ta = np.array([[float(v) for v in row] for row in attitude_transform()])
    assert np.allclose(Ta @ np.concatenate([e[0], p[0]]), np.concatenate([-p[0], e[0] - p[0]]))
    # torque this sigma means, weakest and strongest direction: (kp/2) sigma |J^-1 d| over unit d
    tau = 0.5 * KP * 0.2 * np.linalg.norm(np.linalg.solve(J, u.T), axis=0)
    assert radii.torque_weakest_N_m <= tau.min() and tau.max() <= radii.torque_strongest_N_m
    assert radii.coils_every_direction == (0.2 <= radii.coil_sigma_every)


def test_unvalidated_region_has_no_radii() -> None:
    region = replace(_hand_region(_inertia("flotor.toml"), 0.2, 0.0), validated=False)
    radii = physical_radii(region)
    assert radii.w_err_rad_per_s == 0 and not radii.w_err_checked and not radii.attitude_checked


def test_local_instability_is_reported() -> None:
    """For ``W = I`` the linearisation's eigenvalues solve ``l^2 + mu l + r mu = 0``, ``mu`` in
    ``{c, c +- i sigma}`` (``M = c I + [p x]`` is normal): the sampled maximum equals that closed form."""
    J = 1e-3 * np.eye(3)
    for kv, sigma in ((0.45, 0.3), (0.2, 0.9)):
        system = general_torque_system(J, KP, kv, sigma)
        c, r = system.c, system.r
        worst = -math.inf
        for mu in (c, complex(c, sigma), complex(c, -sigma)):
            roots = np.roots([1, mu, r * mu])
            worst = max(worst, float(np.max(roots.real)))
        assert max_real_eigenvalue(system) == pytest.approx(worst, abs=1e-9)


@pytest.mark.slow
def test_certificate_is_validated_and_tied_to_its_data() -> None:
    """Table 2.2 at sigma = 0.2: a validated region; its solution fails for a tampered P or a larger rho."""
    J = _inertia("flotor.toml")
    region = certify_direction_robust_region(J, KP, KV, 0.2, steps=2)
    assert region.validated and region.rho > 0 and region.P_positive_definite
    assert region.locally_stable_sampled and region.rho <= region.level_upper_bound
    assert region.rho <= region.e_bound_level
    system = general_torque_system(J, KP, KV, 0.2)
    problem = region_problem(system, region.P)
    out = certify_decrease(problem, region.rho)
    assert out.proved
    assert validate(decrease_program(problem, region.rho), out.solution).proved
    assert not validate(decrease_program(problem, 2 * region.rho), out.solution).proved
    tampered = region.P.copy()
    tampered[0, 3] += 0.05
    tampered[3, 0] += 0.05
    assert not validate(decrease_program(region_problem(system, tampered), region.rho), out.solution).proved


@pytest.mark.slow
def test_equivariance_with_the_atlas_at_fixed_direction() -> None:
    """``J = lambda I``, atlas ``V_a``: the every-direction level equals the atlas's fixed-direction level.

    For ``W = I`` the field is rotation equivariant and ``V_a`` rotation invariant, so proving all directions
    at once is no harder: the same level search (same bracket, same splits) must end at the same level.
    """
    from workbench.studies.atlas.regional import sos_region_of_attraction

    lam, sigma = 1e-3, 0.3
    r = KP / KV**2
    P = analytic_lyapunov_matrix()
    hi = 0.2
    atlas = sos_region_of_attraction(r, sigma, P, "analytic", rho_hi=hi, steps=3)
    ours = certify_direction_robust_region(lam * np.eye(3), KP, KV, sigma, P=P, steps=3, rho_hi=hi)
    assert atlas.validated and ours.validated
    resolution = hi * 0.4**3
    assert abs(ours.rho - atlas.rho) <= resolution


# ---------------------------------------------------------------------------------- principal half-turns


def _half_turn_matrix(signs: tuple[int, ...]) -> np.ndarray:
    """The half-turn as a ``6 x 6`` map of ``z = (dm, de)`` (its signs on ``dm`` and ``de``)."""
    return np.diag(np.array(signs[0:3] + signs[4:7], dtype=float))


@pytest.mark.parametrize("name", ["flotor.toml", "simulation_flotor.toml"])
def test_principal_axes_are_a_rotation_that_diagonalises_J(name: str) -> None:
    J = _inertia(name)
    R, moments = principal_axes(J)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=EXACT_REL)
    assert np.allclose(R.T @ R, np.eye(3), atol=EXACT_REL)
    assert np.allclose(R @ np.diag(moments) @ R.T, J, rtol=0, atol=EXACT_REL * np.max(np.abs(J)))
    assert list(moments) == sorted(moments)


def test_invariant_basis_spans_exactly_the_matrices_the_half_turns_fix() -> None:
    gens = [_half_turn_matrix(g) for g in PRINCIPAL_HALF_TURNS]
    basis = invariant_matrix_basis()
    for B in basis:
        assert all(np.array_equal(G @ B @ G.T, B) for G in gens)
    # the group average of a random symmetric matrix lies in the span, and the span has dimension 9
    rng = np.random.default_rng(7)
    M = rng.standard_normal((6, 6))
    M = M + M.T
    g1, g2 = gens
    avg = (M + g1 @ M @ g1.T + g2 @ M @ g2.T + (g1 @ g2) @ M @ (g1 @ g2).T) / 4
    coeffs, _, rank, _ = np.linalg.lstsq(np.array([B.ravel() for B in basis]).T, avg.ravel(), rcond=None)
    assert rank == 9 and np.allclose(np.einsum("k,kij->ij", coeffs, np.array(basis)), avg, atol=1e-12)


def test_half_turns_are_symmetries_of_the_principal_system_only() -> None:
    J = _inertia("flotor.toml")
    _, moments = principal_axes(J)
    P = analytic_lyapunov_matrix()
    region_problem(general_torque_system(np.diag(moments), KP, KV, 0.3), P, symmetric=True)
    with pytest.raises(BadInputError, match="is not invariant"):
        region_problem(general_torque_system(J, KP, KV, 0.3), P, symmetric=True)


def test_decay_lmi_through_clarabel_matches_cvxpy() -> None:
    """The direct Clarabel LMI against the same problem written in cvxpy (an independent formulation)."""
    import cvxpy as cp

    _, moments = principal_axes(_inertia("flotor.toml"))
    system = general_torque_system(np.diag(moments), KP, KV, 0.4)
    As = [linearisation(system, 0.4 * d) for d in directions_with_axes(12, np.diag(moments))]
    for alpha, basis in ((0.0, None), (0.05, None), (0.05, invariant_matrix_basis())):
        P_d, kappa_d = _decay_lmi(As, alpha, KAPPA_MAX, basis)
        X = cp.Variable((6, 6), symmetric=True)
        kappa = cp.Variable()
        cons = [X >> np.eye(6), kappa * np.eye(6) - X >> 0, kappa <= KAPPA_MAX]
        cons += [-(A.T @ X + X @ A) - 2 * alpha * X >> 0 for A in As]
        if basis is not None:  # off the invariant pattern: zero
            mask = sum(basis) == 0
            cons += [X[i, j] == 0 for i, j in zip(*np.nonzero(mask), strict=True)]
        cp.Problem(cp.Minimize(kappa), cons).solve(solver="CLARABEL")
        assert P_d is not None
        assert kappa_d == pytest.approx(float(kappa.value), rel=SOS_AGREEMENT_REL)
        assert np.linalg.eigvalsh(P_d)[0] >= 1 - SOS_AGREEMENT_REL


def test_decay_lmi_reports_an_infeasible_rate() -> None:
    _, moments = principal_axes(_inertia("flotor.toml"))
    system = general_torque_system(np.diag(moments), KP, KV, 0.4)
    As = [linearisation(system, 0.4 * d) for d in directions_with_axes(N_DIRECTIONS, np.diag(moments))]
    fastest = -max(float(np.max(np.linalg.eigvals(A).real)) for A in As)
    assert _decay_lmi(As, 1.5 * fastest, KAPPA_MAX) == (None, math.inf)


def test_region_is_searched_in_principal_axes_and_stated_in_body_axes() -> None:
    J = _inertia("simulation_flotor.toml")
    region = certify_direction_robust_region(J, KP, KV, 0.2, steps=2)
    assert region.validated and np.array_equal(region.J, J)
    assert "principal axes" in region.certificate_summary
    R, _ = principal_axes(J)
    T = np.block([[R, np.zeros((3, 3))], [np.zeros((3, 3)), R]])
    back = T.T @ region.P @ T  # in principal axes: the invariant pattern, up to rounding
    off = sum(invariant_matrix_basis()) == 0
    assert np.max(np.abs(back[off])) <= 1e-12 * np.max(np.abs(back))
