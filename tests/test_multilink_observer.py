"""Tests of workbench.studies.multilink_observer: arm model properties, error dynamics, Theorem 4."""

from __future__ import annotations

import math

import numpy as np
import pytest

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


def test_theorem4_radius_formula() -> None:
    arm = mo.two_link_arm()
    th = mo.theorem4_radius(arm, 1.0)
    assert th["velocity_radius"] == pytest.approx((arm.kv * th["lambda_min_D"] - th["kc"]) / th["kc"])
    assert th["radius"] == pytest.approx(
        math.sqrt(th["sigma_min_H"] / th["sigma_max_H"]) * th["velocity_radius"]
    )
    # a large velocity bound leaves no region
    assert mo.theorem4_radius(arm, 100.0)["radius"] == 0.0


@pytest.mark.slow
def test_theorem4_region_converges_and_sos_is_larger() -> None:
    res = mo.theorem4_check(mo.two_link_arm(), n=300)
    assert res["converged_fraction_inside"] == 1.0
    assert res["sos"]["radius"] >= res["theorem4"]["radius"]
    if res["first_failing_radius"] is not None:
        assert res["first_failing_radius"] > res["theorem4"]["radius"]
