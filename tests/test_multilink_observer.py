"""Tests of workbench.studies.multilink_observer: arm model properties, error dynamics, Theorem 4."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from workbench.studies import multilink_observer as mo


def test_arm_validates() -> None:
    with pytest.raises(ValueError, match="m1 must be > 0"):
        mo.two_link_arm(m1=0.0)
    with pytest.raises(ValueError, match="gravity"):
        mo.two_link_arm(gravity=-1.0)


def test_christoffel_symmetry_skew_property_and_kc() -> None:
    arm = mo.two_link_arm()
    rng = np.random.default_rng(0)
    kc = arm.kc()
    for _ in range(200):
        q2 = rng.uniform(-math.pi, math.pi)
        a, b = rng.standard_normal(2), rng.standard_normal(2)
        assert np.allclose(arm.C(q2, a) @ b, arm.C(q2, b) @ a)
        assert np.linalg.norm(arm.C(q2, a), 2) <= kc * np.linalg.norm(a) * (1 + 1e-12)
        # D' - 2 C(q, q') skew: D' = dD/dq2 q2'
        h = 1e-6
        Ddot = (arm.D(q2 + h * a[1]) - arm.D(q2 - h * a[1])) / (2 * h)
        S = Ddot - 2 * arm.C(q2, a)
        assert np.max(np.abs(S + S.T)) < 1e-8


def test_error_dynamics_match_plant_plus_observer() -> None:
    assert mo.error_dynamics_residual(mo.two_link_arm(), horizon=0.3, dt=2e-4) < 1e-9


#: Uniform slender links, m = 1 kg, l = 0.5 m (lc = 1/4 m, I = m l^2 / 12 = 1/48 kg m^2), by hand:
#: a1 = 2/48 + 1/16 + (1/4 + 1/16) = 5/12, a2 = m2 l1 lc2 = 1/8, a3 = 1/48 + 1/16 = 1/12 (kg m^2).
A_HAND = (5 / 12, 1 / 8, 1 / 12)
#: D(q2) = [[a1 + 2 a2 c, a3 + a2 c], [a3 + a2 c, a3]] is affine in c = cos q2, so lambda_min(D) is concave
#: and lambda_max(D) convex in c: both extremes are at c = +-1. D(c=1) = [[2/3, 5/24], [5/24, 1/12]] has the
#: eigenvalues (9 -+ sqrt 74) / 24; D(c=-1) = [[1/6, -1/24], [-1/24, 1/12]] has (3 -+ sqrt 2) / 24.
LAMBDA_MIN_D = (9 - math.sqrt(74)) / 24
LAMBDA_MAX_D = (9 + math.sqrt(74)) / 24


def _max_norm_of_coriolis_pattern() -> float:
    """``max_{|x| = 1} ||N(x)||``, ``C(q, x) = a2 sin(q2) N(x)``, from the closed-form eigenvalue of N^T N.

    ``N(x) = [[-x2, -(x1 + x2)], [x1, 0]]`` gives ``N^T N = [[1, x2^2 + x1 x2], [x2^2 + x1 x2, 1 + 2 x1 x2]]``
    on ``|x| = 1``; with ``x = (cos t, sin t)``, ``u = 2t`` its largest eigenvalue is
    ``1 + sin(u)/2 + sqrt(sin(u)^2 + (1 - cos(u) + sin(u))^2) / 2``, maximised here by a bounded scalar search
    (not the grid of :meth:`TwoLinkArm.kc`).
    """

    def neg(u: float) -> float:
        return -(1 + math.sin(u) / 2 + math.sqrt(math.sin(u) ** 2 + (1 - math.cos(u) + math.sin(u)) ** 2) / 2)

    us = np.linspace(0, 2 * math.pi, 721)
    k = int(np.argmin([neg(u) for u in us]))
    res = minimize_scalar(
        neg, bounds=(us[max(k - 1, 0)], us[min(k + 1, 720)]), method="bounded", options={"xatol": 1e-12}
    )
    return math.sqrt(-float(res.fun))


def test_arm_numbers_by_hand() -> None:
    arm = mo.two_link_arm()
    assert arm.a == pytest.approx(A_HAND, rel=1e-15)
    assert arm.lambda_min_D() == pytest.approx(LAMBDA_MIN_D, rel=1e-12)
    assert arm.lambda_max_D() == pytest.approx(LAMBDA_MAX_D, rel=1e-12)
    # kc bounds ||C(q, x)|| / ||x|| from above and is tight to the grid's Lipschitz cover (< 0.1 %)
    kc_true = A_HAND[1] * _max_norm_of_coriolis_pattern()
    assert kc_true <= arm.kc() <= kc_true * (1 + 1e-3)


@pytest.mark.parametrize(
    "kp,M,s_min,s_max",
    [
        ((100.0, 100.0), 1.0, LAMBDA_MIN_D, 100.0),  # H = diag(Kp, D): D is the small block
        ((100.0, 100.0), 2.4, LAMBDA_MIN_D, 100.0),  # just below kv lambda_m(D) / kc: a thin region
        ((0.01, 0.02), 0.5, 0.01, LAMBDA_MAX_D),  # Kp is the small block, D the large one
    ],
)
def test_theorem4_radius_of_a_hand_computable_arm(
    kp: tuple[float, float], M: float, s_min: float, s_max: float
) -> None:
    # (4.90): V' <= -(kv lambda_m(D) - kc M - kc |x'|) |x'|^2, negative for |x'| < R = (kv lambda_m - kc M)
    # / kc;
    # the region (4.86) is the ball of radius sqrt(s_m(H) / s_M(H)) R. With kc known to 0.1 % (above),
    # R and the radius lie in the intervals the hand values give.
    arm = mo.two_link_arm(kp=kp)
    th = mo.theorem4_radius(arm, M)
    kc_lo = A_HAND[1] * _max_norm_of_coriolis_pattern()
    kc_hi = kc_lo * (1 + 1e-3)
    r_lo = (arm.kv * LAMBDA_MIN_D - kc_hi * M) / kc_hi
    r_hi = (arm.kv * LAMBDA_MIN_D - kc_lo * M) / kc_lo
    assert r_lo > 0
    assert th["lambda_min_D"] == pytest.approx(LAMBDA_MIN_D, rel=1e-12)
    assert th["lambda_max_D"] == pytest.approx(LAMBDA_MAX_D, rel=1e-12)
    assert kc_lo <= th["kc"] <= kc_hi
    assert th["sigma_min_H"] == pytest.approx(s_min, rel=1e-12)
    assert th["sigma_max_H"] == pytest.approx(s_max, rel=1e-12)
    assert r_lo <= th["velocity_radius"] <= r_hi
    scale = math.sqrt(s_min / s_max)
    assert scale * r_lo <= th["radius"] <= scale * r_hi


def test_theorem4_has_no_region_when_the_velocity_bound_is_too_large() -> None:
    # kc M >= kv lambda_m(D): 30 (9 - sqrt 74) / 24 = 0.497 N m s < kc M for M >= 2.5 rad/s (kc >= 0.2055)
    arm = mo.two_link_arm()
    for M in (2.5, 100.0):
        th = mo.theorem4_radius(arm, M)
        assert th["velocity_radius"] < 0 and th["radius"] == 0.0


def _sampled_velocity_boundary(arm: mo.TwoLinkArm, M: float, n: int = 200_000, seed: int = 0) -> float:
    """Smallest sampled ``|x'|`` at which ``V' = -kv x'^T D x' - x'^T C(q, q' - x') x'`` reaches 0.

    Along ``x' = rho d`` (``|d| = 1``), ``V' = -rho^2 (kv d^T D d + d^T C(q, q') d) + rho^3 d^T C(q, d) d``,
    so ``V' = 0`` at ``rho = (kv d^T D d + d^T C(q, q') d) / (d^T C(q, d) d)`` where the denominator is
    positive. The minimum over samples bounds the largest certifiable velocity radius from above.
    """
    rng = np.random.default_rng(seed)
    q2 = rng.uniform(-math.pi, math.pi, n)
    t = rng.uniform(0, 2 * math.pi, n)
    p = rng.uniform(0, 2 * math.pi, n)
    d = np.stack([np.cos(t), np.sin(t)])
    qd = M * np.sqrt(rng.uniform(0, 1, n)) * np.stack([np.cos(p), np.sin(p)])
    a1, a2, a3 = arm.a
    c, h = np.cos(q2), a2 * np.sin(q2)
    dDd = (a1 + 2 * a2 * c) * d[0] ** 2 + 2 * (a3 + a2 * c) * d[0] * d[1] + a3 * d[1] ** 2

    def quad_c(y: np.ndarray) -> np.ndarray:  # d^T C(q, y) d with the Christoffel form of TwoLinkArm.C
        return d[0] * (-h * y[1] * d[0] - h * (y[0] + y[1]) * d[1]) + d[1] * h * y[0] * d[0]

    num = arm.kv * dDd + quad_c(qd)
    den = quad_c(d)
    ok = den > 0
    return float(np.min(num[ok] / den[ok]))


@pytest.mark.slow
def test_theorem4_region_converges_and_sos_is_larger() -> None:
    arm = mo.two_link_arm()
    res = mo.theorem4_check(arm, n=300)
    th, sos = res["theorem4"], res["sos"]
    assert res["converged_fraction_inside"] == 1.0
    # the SOS estimate (exact cubic term) is at least the norm bound's, and sound: below the sampled
    # velocity at which V' first reaches 0 (and, at this arm, within 10 % of it)
    boundary = _sampled_velocity_boundary(arm, res["M"])
    assert th["velocity_radius"] < sos["velocity_radius"] <= boundary
    assert sos["velocity_radius"] >= 0.9 * boundary
    assert sos["radius"] == pytest.approx(
        math.sqrt(th["sigma_min_H"] / th["sigma_max_H"]) * sos["velocity_radius"], rel=1e-15
    )
    assert sos["radius"] >= th["radius"] and sos["n_solves"] >= 2
    # a sampled ray beyond both regions fails to converge, and no certified region contains it
    ff = res["first_failing_radius"]
    assert ff is not None and max(th["radius"], sos["radius"]) < ff <= res["largest_tested_radius"]
