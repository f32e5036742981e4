"""Quaternion algebra: identities as Hypothesis properties, and agreement on SX, MX and numbers."""

import casadi as ca
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from workbench.core.tolerances import EXACT_ABS, EXACT_REL
from workbench.model import quaternion as Q

finite = st.floats(-1.0, 1.0, allow_nan=False)
quats = (
    st.tuples(finite, finite, finite, finite)
    .filter(lambda v: np.linalg.norm(v) > 1e-3)
    .map(lambda v: np.asarray(v) / np.linalg.norm(v))
)
vecs = st.tuples(*(st.floats(-4.0, 4.0, allow_nan=False) for _ in range(3))).map(np.asarray)
TOL = 1e3 * EXACT_REL  # a handful of roundings of O(1) numbers


@settings(max_examples=60, deadline=None)
@given(quats, quats, quats)
def test_product_is_associative(p, q, r):
    lhs = Q.quat_multiply(Q.quat_multiply(p, q), r)
    rhs = Q.quat_multiply(p, Q.quat_multiply(q, r))
    np.testing.assert_allclose(lhs, rhs, atol=TOL)


@settings(max_examples=60, deadline=None)
@given(quats, quats)
def test_rotation_of_product_is_product_of_rotations(p, q):
    np.testing.assert_allclose(
        Q.rotation_matrix(Q.quat_multiply(p, q)), Q.rotation_matrix(p) @ Q.rotation_matrix(q), atol=TOL
    )


@settings(max_examples=60, deadline=None)
@given(quats)
def test_rotation_is_orthonormal_and_proper(q):
    R = Q.rotation_matrix(q)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=TOL)
    assert abs(np.linalg.det(R) - 1) < TOL


@settings(max_examples=60, deadline=None)
@given(quats, vecs)
def test_rotation_matches_quaternion_sandwich(q, v):
    vq = np.concatenate([[0.0], v])
    rotated = Q.quat_multiply(Q.quat_multiply(q, vq), Q.quat_conjugate(q))
    np.testing.assert_allclose(rotated[1:], Q.rotation_matrix(q) @ v, atol=TOL * 10)
    assert abs(rotated[0]) < TOL * 10


@settings(max_examples=40, deadline=None)
@given(quats)
def test_conjugate_is_inverse(q):
    np.testing.assert_allclose(Q.quat_multiply(q, Q.quat_conjugate(q)), [1, 0, 0, 0], atol=TOL)


@settings(max_examples=40, deadline=None)
@given(vecs)
def test_exp_log_roundtrip_and_unit_norm(phi):
    if np.linalg.norm(phi) >= np.pi:  # log returns the shorter rotation
        phi = phi / np.linalg.norm(phi) * (np.pi - 0.1)
    q = Q.quat_exp(phi)
    assert abs(np.linalg.norm(q) - 1) < TOL
    np.testing.assert_allclose(Q.quat_log(q), phi, atol=1e-9)


def test_exp_small_angle_branch_is_continuous():
    for th in (1e-7, 1e-5, 1e-4):
        phi = np.array([th, -0.5 * th, 0.3 * th])
        n = np.linalg.norm(phi)
        exact = np.concatenate([[np.cos(n / 2)], np.sin(n / 2) / n * phi])
        np.testing.assert_allclose(Q.quat_exp(phi), exact, atol=1e-15)


@settings(max_examples=25, deadline=None)
@given(quats, vecs)
def test_exponential_step_agrees_with_integrating_the_kinematics(q, w):
    dt = 0.05
    sol = solve_ivp(lambda t, y: Q.kinematics_body(y, w), (0, dt), q, rtol=1e-12, atol=1e-14, method="DOP853")
    np.testing.assert_allclose(Q.integrate_body(q, w, dt), sol.y[:, -1], atol=1e-10)
    sol_i = solve_ivp(
        lambda t, y: Q.kinematics_inertial(y, w), (0, dt), q, rtol=1e-12, atol=1e-14, method="DOP853"
    )
    np.testing.assert_allclose(Q.integrate_inertial(q, w, dt), sol_i.y[:, -1], atol=1e-10)


@settings(max_examples=30, deadline=None)
@given(quats, vecs)
def test_body_and_inertial_kinematics_agree(q, w_body):
    w_inertial = Q.rotation_matrix(q) @ w_body
    np.testing.assert_allclose(Q.kinematics_body(q, w_body), Q.kinematics_inertial(q, w_inertial), atol=TOL)


def test_kinematics_matches_a102_matrix_form(rng):
    q = Q.random_unit_quaternions(rng, 1)[0]
    w = rng.standard_normal(3)
    b = q[1:]
    E = np.vstack([-b, q[0] * np.eye(3) - Q.skew(b)])
    np.testing.assert_allclose(Q.kinematics_inertial(q, w), 0.5 * E @ w, atol=TOL)


def test_rotation_matrix_roundtrip(rng):
    for q in Q.random_unit_quaternions(rng, 50):
        q = q if q[0] >= 0 else -q
        np.testing.assert_allclose(Q.quat_from_rotation_matrix(Q.rotation_matrix(q)), q, atol=1e-12)


def test_same_answers_on_sx_mx_and_numbers(rng):
    q = Q.random_unit_quaternions(rng, 1)[0]
    w = rng.standard_normal(3)
    for sym in (ca.SX, ca.MX):
        qs, ws = sym.sym("q", 4), sym.sym("w", 3)
        f = ca.Function(
            "f", [qs, ws], [Q.rotation_matrix(qs), Q.integrate_body(qs, ws, 0.1), Q.quat_log(Q.quat_exp(ws))]
        )
        R, qn, lw = f(q, w)
        np.testing.assert_allclose(np.array(R), Q.rotation_matrix(q), atol=TOL)
        np.testing.assert_allclose(np.array(qn).ravel(), Q.integrate_body(q, w, 0.1), atol=TOL)
        assert np.array(lw).shape == (3, 1)


def test_bad_shape_raises():
    import pytest

    with pytest.raises(ValueError, match="4-vector"):
        Q.rotation_matrix(np.zeros(3))


def test_batch_forms_agree_with_the_symbolic_ones(rng):
    P = Q.random_unit_quaternions(rng, 40)
    R_ = Q.random_unit_quaternions(rng, 40)
    phi = rng.standard_normal((40, 3)) * np.r_[np.full(20, 1.0), np.full(20, 1e-6)][:, None]
    prod = Q.batch_multiply(P, R_)
    mats = Q.batch_rotation_matrices(P)
    for k in range(40):
        np.testing.assert_allclose(prod[k], Q.quat_multiply(P[k], R_[k]), atol=TOL)
        np.testing.assert_allclose(mats[k], Q.rotation_matrix(P[k]), atol=TOL)
        np.testing.assert_allclose(Q.batch_exp(phi)[k], Q.quat_exp(phi[k]), atol=TOL)
        np.testing.assert_allclose(Q.batch_log(P)[k], Q.quat_log(P[k]), atol=1e-12)
    np.testing.assert_allclose(Q.batch_conjugate(P)[:, 1:], -P[:, 1:])


def test_batch_helpers_match_the_symbolic_ones_row_by_row(rng):
    # The batch forms used by identification (workbench.identification.motion), one row at a time.
    q = Q.random_unit_quaternions(rng, 10)
    p = Q.random_unit_quaternions(rng, 10)
    for k in range(10):
        np.testing.assert_allclose(Q.batch_multiply(p[k], q[k]), Q.quat_multiply(p[k], q[k]), atol=EXACT_ABS)
        np.testing.assert_allclose(Q.batch_log(q[k]), Q.quat_log(q[k]), atol=1e-9)
        phi = rng.normal(size=3)
        np.testing.assert_allclose(Q.batch_exp(phi), Q.quat_exp(phi), atol=EXACT_ABS)
        v = rng.normal(size=3)
        np.testing.assert_allclose(Q.batch_rotate_to_body(q[k], v), Q.rotation_matrix(q[k]).T @ v, atol=1e-12)


def test_batch_rotate_to_body_and_skew_on_many_rows(rng):
    q = Q.random_unit_quaternions(rng, 30)
    v = rng.normal(size=(30, 3))
    body = Q.batch_rotate_to_body(q, v)
    mats = Q.batch_rotation_matrices(q)
    np.testing.assert_allclose(body, np.einsum("kji,kj->ki", mats, v), atol=1e-12)
    S = Q.batch_skew(v)
    assert S.shape == (30, 3, 3)
    for k in range(30):
        np.testing.assert_array_equal(S[k], Q.skew(v[k]))
        np.testing.assert_allclose(S[k] @ body[k], np.cross(v[k], body[k]), atol=EXACT_ABS)


def test_batch_sign_continuous_undoes_sign_flips(rng):
    # A smooth attitude path with every third row negated (and the first kept): the flips are undone.
    phi = np.cumsum(rng.normal(scale=0.05, size=(50, 3)), axis=0)
    smooth = Q.batch_exp(phi)
    flipped = smooth.copy()
    flipped[1::3] *= -1
    out = Q.batch_sign_continuous(flipped)
    np.testing.assert_array_equal(out, smooth)
    assert np.all(np.sum(out[1:] * out[:-1], axis=1) > 0)
    # Starting from a negated first row, the whole path follows its sign.
    np.testing.assert_array_equal(Q.batch_sign_continuous(-flipped), -smooth)
