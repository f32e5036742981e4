"""The torque estimator on a rotating body: derived system, closed-form and SOS ultimate bounds, evidence
(workbench.estimation.torque_moving)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from workbench.core.errors import BadInputError
from workbench.core.resources import models_dir
from workbench.core.tolerances import CONSERVATION_REL, ERROR_SYSTEM_IDENTITY_REL, EXACT_ABS, EXACT_REL
from workbench.estimation import torque_moving as tm
from workbench.estimation.observer_config import load_observer_config
from workbench.model.rigid_body import load_flotor
from workbench.studies.atlas.regional import analytic_lyapunov_matrix, analytic_roa_level
from workbench.studies.atlas.side_studies import rotating_body_study
from workbench.studies.atlas.system import scaled_error_system

KP, KV, LAM = 0.16, 0.45, 0.9e-3
R = KP / KV**2


def test_derived_rotating_system_matches_scaled_closed_form() -> None:
    """The system derived from torque_error_system_3d equals the atlas's scaled form with -e x w."""
    sigma = 0.3
    x, f, _, _ = tm.rotating_polynomial_system(LAM, KP, KV, sigma)
    fun = ca.Function("f", [x], [f])
    rng = np.random.default_rng(9)
    for _ in range(6):
        q = rng.standard_normal(4)
        q[0] = abs(q[0])
        q /= np.linalg.norm(q)
        dm = rng.standard_normal(3)
        w = rng.standard_normal(3)
        xv = np.concatenate([dm, q, w])
        xa, fa = scaled_error_system(R, sigma, omega=w, hemisphere=True)
        m = sigma * np.array([0, 0, 1.0]) + dm
        ref = np.array(ca.Function("g", [xa], [fa])(np.concatenate([m, q]))).ravel()
        got = np.array(fun(xv)).ravel()
        assert np.allclose(got[0:7], ref, rtol=ERROR_SYSTEM_IDENTITY_REL, atol=ERROR_SYSTEM_IDENTITY_REL)
        assert np.all(got[7:10] == 0)


def test_rest_level_is_the_atlas_region() -> None:
    for sigma in (0.05, 0.3, 0.6):
        assert tm.rest_level(R, sigma) == analytic_roa_level(R, sigma)
    assert np.array_equal(tm.analytic_lyapunov_matrix(), analytic_lyapunov_matrix())
    assert tm.rest_level(R, 0.7) is None  # sqrt(1 - r^2) = 0.613 < sigma


def test_error_bound_from_level_known_answer() -> None:
    # V_a = 1/2|dm|^2 + 1/2|dm - de|^2: max |de| on {V_a <= b} is sqrt(b lambda_max((P^-1)_ee)) with
    # (P^-1)_ee = 4 I (P^-1 = [[2, 2], [2, 4]] per axis), so 2 sqrt(b)
    b = 1e-3
    got = tm.error_bound_from_level(tm.analytic_lyapunov_matrix(), b)
    # rounded outward by the module's factor, never inward
    assert 2 * math.sqrt(b) <= got <= 2 * math.sqrt(b) * (1 + 2 * (tm._OUTWARD - 1))


def test_analytic_bound_grows_with_W_and_beats_the_atlas_condition() -> None:
    """The closed form gives a bound for the thesis's zeta = 0.5625 (the atlas's kappa > r condition gives
    none: it needs r < 1/2), growing like W^2."""
    sigma = 0.1
    atlas = rotating_body_study(R, sigma, n_w=3)
    assert atlas["robust_W"] is None
    prev = 0.0
    for W_s in (0.002, 0.005, 0.01):
        res = tm.analytic_ultimate_bound(R, sigma, W_s)
        assert res is not None
        b, rho = res
        assert 0 < b < rho and b > prev
        prev = b
    # b = W^2 / (2 kappa^2) at the largest kappa with b < rho(kappa); doubling W quadruples b at a fixed
    # kappa and can only shrink the admissible kappa range, so b grows at least like W^2
    b1 = tm.analytic_ultimate_bound(R, sigma, 0.002)
    b2 = tm.analytic_ultimate_bound(R, sigma, 0.004)
    assert b1 is not None and b2 is not None
    assert b2[0] >= 4 * b1[0] * (1 - EXACT_REL)
    assert tm.analytic_ultimate_bound(R, sigma, 1.0) is None


def test_bad_input() -> None:
    with pytest.raises(BadInputError):
        tm.ultimate_bound(LAM, KP, KV, 0.1, 0.0)
    with pytest.raises(BadInputError):
        tm.rotating_polynomial_system(LAM, KP, KV, 1.2)
    with pytest.raises(BadInputError, match="rho"):
        tm.ultimate_bound(LAM, KP, KV, 0.1, 5.0, P=np.eye(6))
    res = tm.ultimate_bound(LAM, KP, KV, 0.7, 5.0)  # no rest region of V_a: no solve, a reason
    assert not res.proved and res.b is None and "empty" in res.reason and res.n_solves == 0


def test_scaled_simulation_stays_in_the_certified_ball_evidence() -> None:
    """Evidence, not proof: from V_a = rho with |w| = W the late V_a stays below the analytic bound."""
    sigma = 0.1
    W_s = 0.005
    res = tm.analytic_ultimate_bound(R, sigma, W_s)
    assert res is not None
    b, rho = res
    ev = tm.simulate_rotating_scaled(R, sigma, W_s, rho, n_samples=16, horizon_scaled=40.0, step_scaled=0.1)
    assert not ev.left_hemisphere
    assert ev.max_late_V <= b
    assert ev.max_late_e_error <= tm.error_bound_from_level(tm.analytic_lyapunov_matrix(), b)


def test_rotating_body_evidence_table22() -> None:
    cfg = load_observer_config(models_dir() / "observers.toml")
    J = load_flotor(models_dir() / "flotor.toml").inertia_com
    slow = tm.simulate_rotating_body(J, KP, KV, 0.3, 2.0, cfg, horizon_s=0.1, plant_substeps=5)
    fast = tm.simulate_rotating_body(J, KP, KV, 0.3, 20.0, cfg, horizon_s=0.1, plant_substeps=5)
    assert slow.max_speed_rad_s >= 2.0 and fast.max_speed_rad_s >= 20.0
    # a faster rotation biases the estimate more (evidence for the moving equilibrium)
    assert fast.late_max_torque_error_N_m > slow.late_max_torque_error_N_m
    assert fast.late_max_torque_error_N_m < fast.tau0_norm_N_m


@pytest.mark.slow
def test_sos_ultimate_bound_validated_and_grows_with_W() -> None:
    """Two SOS bisections (40-100 s per solve on a loaded machine): proved, below the closed form, growing."""
    sigma = 0.1
    lo = tm.ultimate_bound(LAM, KP, KV, sigma, 5.0, rel=1.0, bracket=(2e-5, 2e-4))
    hi = tm.ultimate_bound(LAM, KP, KV, sigma, 10.0, rel=1.0, bracket=(8e-5, 8e-4))
    for res in (lo, hi):
        assert res.proved and res.certificate is not None and res.certificate.proved
        assert res.b is not None and res.b < res.rho
        assert res.certificate.lower == res.b and res.certificate.rho == res.rho
        assert res.torque_error_bound_N_m == pytest.approx(
            KP / (2 * LAM) * tm.error_bound_from_level(tm.analytic_lyapunov_matrix(), res.b)
        )
    assert lo.b is not None and hi.b is not None and hi.b > lo.b
    assert lo.torque_error_bound_N_m is not None and hi.torque_error_bound_N_m is not None
    assert hi.torque_error_bound_N_m > lo.torque_error_bound_N_m
    assert lo.analytic_b is not None and lo.b <= lo.analytic_b


def test_numpy_rotation_matches_the_model_convention() -> None:
    from workbench.model.quaternion import rotation_matrix

    rng = np.random.default_rng(12)
    for _ in range(5):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        assert np.allclose(tm._rotation(q), np.asarray(rotation_matrix(q)), rtol=0, atol=EXACT_ABS)


def test_tumble_keeps_the_momentum_direction_and_energy() -> None:
    """Torque-free plant of the evidence runs: kinetic energy h.omega/2 is conserved (RK4, small steps)."""
    J = load_flotor(models_dir() / "flotor.toml").inertia_com
    h = J @ np.array([3.0, -5.0, 8.0])
    Q = tm._tumble(J, np.array([1.0, 0, 0, 0]), h, 2e-3, 20, 10)
    Jinv = np.linalg.inv(J)
    energy = [0.5 * h @ (tm._rotation(q) @ Jinv @ tm._rotation(q).T @ h) for q in Q]
    assert max(energy) - min(energy) <= CONSERVATION_REL * energy[0]


@pytest.mark.slow
def test_half_turn_symmetry_changes_the_program_not_the_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same bisection with the declared half-turn and without it (full Gram matrices): the same b."""
    sym = tm.ultimate_bound(LAM, KP, KV, 0.1, 5.0, rel=1.0, bracket=(2e-5, 2e-4))
    plain = tm.decrease_problem

    def without_symmetry(*args: object, **kwargs: object) -> object:
        kwargs.pop("symmetry")
        return plain(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(tm, "decrease_problem", without_symmetry)
    full = tm.ultimate_bound(LAM, KP, KV, 0.1, 5.0, rel=1.0, bracket=(2e-5, 2e-4))
    assert sym.proved and full.proved and sym.b == full.b
    assert sym.certificate is not None and full.certificate is not None
    assert max(sym.certificate.gram_sizes) < max(full.certificate.gram_sizes)
