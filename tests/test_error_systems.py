"""Derived error systems of the force and torque estimators (thesis Chapters 3-4) vs the printed forms."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import pytest

from workbench.core.tolerances import ERROR_SYSTEM_IDENTITY_REL
from workbench.estimation import error_systems as es
from workbench.lyapunov.polynomial import polynomials_from_sx
from workbench.model.quaternion import skew

# Thesis Section 3.5 ("Simulations"): m = 0.5 kg, J (3.35) in g m^2, position gains kp = 25000 N/m,
# kv = 200 N s/m; orientation gains kp = 0.16 N m, kv = 0.45 N m s.
M, KP_F, KV_F = 0.5, 25000.0, 200.0
KP_T, KV_T = 0.16, 0.45
J335 = np.array([[0.9, 0.25, 0.2], [0.25, 0.8, -0.15], [0.2, -0.15, 1.0]]) * 1e-3


def _random_spd(rng: np.random.Generator) -> np.ndarray:
    A = rng.standard_normal((3, 3))
    return A @ A.T + 0.5 * np.eye(3)


def _unit_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.standard_normal(4)
    return q / np.linalg.norm(q)


def _eval(expr: Any, syms: list[Any], vals: list[Any]) -> np.ndarray:
    f = ca.Function("f", syms, [expr])
    return np.array(f(*vals), dtype=float).ravel()


# ------------------------------------------------------------------------------------------------ force


def test_force_error_system_is_mass_spring_dashpot(rng: np.random.Generator) -> None:
    """(3.25): m x'' + kv x' + kp x = f_env exactly, with m, kp, kv, f0 kept symbolic."""
    m, kp, kv = ca.SX.sym("m"), ca.SX.sym("kp"), ca.SX.sym("kv")
    f0 = ca.SX.sym("f0", 3)
    sys = es.force_error_system(m, kp, kv, f0)
    x = sys.states[0:3]
    xd = ca.jtimes(x, sys.states, sys.f)
    xdd = ca.jtimes(xd, sys.states, sys.f)
    resid = m * xdd + kv * xd + kp * x - f0
    syms = [sys.states, m, kp, kv, f0]
    for _ in range(10):
        vals = [
            rng.standard_normal(6),
            rng.uniform(0.1, 2),
            rng.uniform(1, 1e4),
            rng.uniform(1, 300),
            rng.standard_normal(3),
        ]
        assert np.max(np.abs(_eval(resid, syms, vals))) < ERROR_SYSTEM_IDENTITY_REL * 1e4


def test_force_equilibrium_3_26_3_27() -> None:
    f0 = np.array([1.0, -2.0, 0.5])
    sys = es.force_error_system(M, KP_F, KV_F, f0)
    eq = sys.equilibrium_vector()
    f_at = np.array(ca.evalf(ca.substitute(sys.f, sys.states, eq))).ravel()
    assert np.max(np.abs(f_at)) < ERROR_SYSTEM_IDENTITY_REL
    vals = np.array(ca.evalf(eq)).ravel()
    np.testing.assert_allclose(vals[:3], f0 / KP_F, rtol=1e-12)
    np.testing.assert_allclose(vals[3:], KV_F * f0 / (M * KP_F), rtol=1e-12)


def test_force_transfer_poles_and_bode() -> None:
    tf = es.force_estimator_transfer(M, KP_F, KV_F)
    poles = np.sort_complex(np.asarray(tf.poles()))
    expected = np.sort_complex(np.roots([M, KV_F, KP_F]))
    np.testing.assert_allclose(poles, expected, rtol=1e-9)
    # the thesis's printed poles, Section 3.5: s = -200 +- 100i
    np.testing.assert_allclose(poles, [-200 - 100j, -200 + 100j], rtol=1e-9)
    for w in (1.0, 100.0, 223.6, 1000.0):
        mag = abs(complex(tf(1j * w)))
        assert mag == pytest.approx(KP_F / abs(KP_F - M * w**2 + 1j * KV_F * w), rel=1e-9)


def test_bad_gains_raise() -> None:
    with pytest.raises(ValueError, match="kp"):
        es.force_error_system(M, -1.0, KV_F, 1.0)
    with pytest.raises(ValueError, match="kv"):
        es.torque_error_system_3d(J335, KP_T, 0.0, [0, 0, 0])
    with pytest.raises(ValueError, match="symmetric"):
        es.torque_error_system_3d(J335 + np.triu(np.ones((3, 3)), 1) * 1e-3, KP_T, KV_T, [0, 0, 0])
    with pytest.raises(ValueError, match="m"):
        es.torque_error_system_1d(0.0, KP_T, KV_T, 0.0)


# ------------------------------------------------------------------------------------------------ torque


@pytest.mark.parametrize("with_omega", [False, True])
@pytest.mark.parametrize("hemisphere", [False, True])
def test_salcudean_lyapunov_derivative(rng: np.random.Generator, with_omega: bool, hemisphere: bool) -> None:
    """tau_env = 0: V = 1/2 mu^T mu + kp/2 ((1 - e0 s)^2 + e^T e) has V' = -(kp kv / 2) e^T J^-1 e."""
    Js = ca.SX.sym("J", 6)
    J = ca.vertcat(
        ca.horzcat(Js[0], Js[1], Js[2]), ca.horzcat(Js[1], Js[3], Js[4]), ca.horzcat(Js[2], Js[4], Js[5])
    )
    kp, kv = ca.SX.sym("kp"), ca.SX.sym("kv")
    w = ca.SX.sym("omega", 3)
    sys = es.torque_error_system_3d(
        J, kp, kv, [0, 0, 0], omega=w if with_omega else None, hemisphere=hemisphere
    )
    mu, e0, e = sys.states[0:3], sys.states[3], sys.states[4:7]
    s = 1 if hemisphere else es.sgn(e0)
    V = 0.5 * ca.dot(mu, mu) + kp / 2 * ((1 - e0 * s) ** 2 + ca.dot(e, e))
    Vdot = ca.jtimes(V, sys.states, sys.f)
    target = -kp * kv / 2 * ca.dot(e, ca.solve(J, e))
    syms = [sys.states, Js, kp, kv, w]
    for _ in range(12):
        A = _random_spd(rng)
        q = _unit_quat(rng)
        if hemisphere:
            q[0] = abs(q[0])
        vals = [
            np.r_[rng.standard_normal(3), q],
            A[np.triu_indices(3)],
            rng.uniform(0.1, 2),
            rng.uniform(0.1, 2),
            rng.standard_normal(3),
        ]
        got, want = _eval(Vdot, syms, vals), _eval(target, syms, vals)
        assert got == pytest.approx(want, rel=1e-8, abs=1e-10)


def test_derived_vs_printed_3_29_differences() -> None:
    """The derived e' differs from (3.29) by the sign of [e x] and by the frame-rotation term -e x omega."""
    w = ca.SX.sym("omega", 3)
    tau0 = ca.SX.sym("tau0", 3)
    derived = es.torque_error_system_3d(J335, KP_T, KV_T, tau0, omega=w)
    printed = es.printed_torque_error_system_3d(J335, KP_T, KV_T, tau0)
    diffs = es.compare_error_systems(derived, printed)
    by_state: dict[str, set[str]] = {}
    for d in diffs:
        by_state.setdefault(d.state, set()).add(d.term)
        assert d.words
    assert set(by_state) == {"e_x", "e_y", "e_z"}  # mu' and e0' agree with the page
    for terms in by_state.values():
        assert terms == {"cross_sign", "frame_rotation"}


def test_differences_sum_to_observer_frame_rotation(rng: np.random.Generator) -> None:
    """derived - printed = w_obs x e; w_obs = omega - J^-1 (mu - kv e s), the observer frame's rotation."""
    w = ca.SX.sym("omega", 3)
    tau0 = ca.SX.sym("tau0", 3)
    derived = es.torque_error_system_3d(J335, KP_T, KV_T, tau0, omega=w)
    printed = es.printed_torque_error_system_3d(J335, KP_T, KV_T, tau0)
    d = derived.f - ca.substitute(printed.f, printed.states, derived.states)
    w_obs = w - derived.aux["w_rel"]
    target = ca.cross(w_obs, derived.aux["e"])
    syms = [derived.states, w, tau0]
    for _ in range(10):
        vals = [
            np.r_[rng.standard_normal(3), _unit_quat(rng)],
            rng.standard_normal(3),
            rng.standard_normal(3),
        ]
        got = _eval(d[4:7], syms, vals)
        np.testing.assert_allclose(got, _eval(target, syms, vals), rtol=1e-9, atol=1e-9)


def test_at_rest_only_cross_sign_differs_and_4_60() -> None:
    derived = es.torque_error_system_3d(np.eye(3), KP_T, KV_T, [0.01, 0, 0.02])
    printed = es.printed_torque_error_system_3d(None, KP_T, KV_T, [0.01, 0, 0.02], equation="4.60")
    terms = {d.term for d in es.compare_error_systems(derived, printed)}
    assert terms == {"cross_sign"}
    with pytest.raises(ValueError, match=r"4\.60"):
        es.printed_torque_error_system_3d(J335, KP_T, KV_T, [0, 0, 0], equation="4.60")


def test_stationary_points_3_30() -> None:
    tau0 = np.array([1.0, -2.0, 0.5]) * 10.0  # |J tau0| well inside kp/2
    for sys in (
        es.torque_error_system_3d(J335, KP_T, KV_T, tau0),
        es.printed_torque_error_system_3d(J335, KP_T, KV_T, tau0),
    ):
        r = np.array(ca.evalf(es.stationary_residual(sys))).ravel()
        assert np.max(np.abs(r)) < ERROR_SYSTEM_IDENTITY_REL
        eq = np.array(ca.evalf(sys.equilibrium_vector())).ravel()
        np.testing.assert_allclose(eq[4:7], 2 / KP_T * J335 @ tau0, rtol=1e-12)
        np.testing.assert_allclose(eq[0:3], KV_T * eq[4:7], rtol=1e-12)
        assert eq[3] == pytest.approx(np.sqrt(1 - eq[4:7] @ eq[4:7]), rel=1e-12)
    # A rotating body: (3.30) is no longer stationary; the residual is the frame-rotation term -e x omega.
    omega = np.array([0.3, -0.2, 0.5])
    rot = es.torque_error_system_3d(J335, KP_T, KV_T, tau0, omega=omega)
    r = np.array(ca.evalf(es.stationary_residual(rot))).ravel()
    e_eq = 2 / KP_T * J335 @ tau0
    np.testing.assert_allclose(r[4:7], -np.cross(e_eq, omega), rtol=1e-9, atol=1e-15)
    assert np.max(np.abs(r[:4])) < ERROR_SYSTEM_IDENTITY_REL


def test_hemisphere_right_hand_side_is_polynomial() -> None:
    sys = es.torque_error_system_3d_hemisphere(J335, KP_T, KV_T, [0.01, 0.0, -0.02])
    polys = polynomials_from_sx(sys.f, sys.states)
    assert len(polys) == 7
    assert max(p.degree for p in polys) == 2
    with pytest.raises(ValueError):
        polynomials_from_sx(es.torque_error_system_3d(J335, KP_T, KV_T, [0, 0, 0]).f, sys.states)


def test_one_axis_matches_three_d_restriction(rng: np.random.Generator) -> None:
    """For J = j I and rotation about x, the 3-D derived system reduces to the 1-D one (quaternion sign)."""
    j = 0.9e-3
    tau = 0.02
    s3 = es.torque_error_system_3d(j * np.eye(3), KP_T, KV_T, [tau, 0, 0])
    s1 = es.torque_error_system_1d(j, KP_T, KV_T, tau, quaternion_sign=True)
    f3 = ca.Function("f3", [s3.states], [s3.f])
    f1 = ca.Function("f1", [s1.states], [s1.f])
    for _ in range(10):
        phi, w = rng.uniform(-6, 6), rng.standard_normal()
        x3 = np.array([j * w, 0, 0, np.cos(phi / 2), np.sin(phi / 2), 0, 0])
        d3 = np.array(f3(x3)).ravel()
        d1 = np.array(f1([phi, w])).ravel()
        assert d3[0] == pytest.approx(j * d1[1], rel=1e-9, abs=1e-12)  # mu = J w
        assert d3[4] == pytest.approx(0.5 * np.cos(phi / 2) * d1[0], rel=1e-9, abs=1e-12)


def test_one_axis_equilibrium_4_44() -> None:
    sys = es.torque_error_system_1d(0.9e-3, KP_T, KV_T, 30.0)
    r = np.array(ca.evalf(es.stationary_residual(sys))).ravel()
    assert np.max(np.abs(r)) < ERROR_SYSTEM_IDENTITY_REL
    eq = np.array(ca.evalf(sys.equilibrium_vector())).ravel()
    assert eq[0] == pytest.approx(2 * np.arcsin(2 * 0.9e-3 * 30.0 / KP_T), rel=1e-12)


def test_small_angle_poles_against_thesis_claim() -> None:
    """Section 3.5 claims J = 0.9 g m^2 I with the orientation gains has the position poles: check it."""
    j = 0.9e-3
    poles = es.small_angle_poles(j * np.eye(3), KP_T, KV_T)
    # small-angle linearisation: e'' + kv/(2j) e' + kp/(4 j^2) e = 0 on each axis
    expected = np.sort_complex(np.roots([1.0, KV_T / (2 * j), KP_T / (4 * j**2)]))
    uniq = np.sort_complex(np.unique(np.round(poles, 6)))
    np.testing.assert_allclose(uniq, expected, rtol=1e-9)
    position = np.sort_complex(np.roots([M, KV_F, KP_F]))
    # the outcome: natural frequencies agree within 1 %, the damping does not, so the poles differ
    assert abs(abs(uniq[0]) - abs(position[0])) / abs(position[0]) < 0.01
    assert not np.allclose(uniq, position, rtol=0.05)


def test_error_system_function_and_symbols() -> None:
    kp = ca.SX.sym("kp")
    sys = es.torque_error_system_3d(J335, kp, KV_T, [0, 0, 0])
    names = [str(s) for s in sys.symbols()]
    assert names == ["kp"]
    f = sys.function()
    x = np.r_[np.zeros(3), 1.0, 0.1, 0.0, 0.0]
    out = np.array(f(x, 0.16)).ravel()
    assert out[0] == pytest.approx(-0.16 / 2 * np.linalg.solve(J335, [0.1, 0, 0])[0], rel=1e-12)
    assert sys.state_names == es.TORQUE_STATE_NAMES
    np.testing.assert_allclose(np.array(ca.evalf(skew(ca.DM([1, 2, 3])) @ ca.DM([1, 2, 3]))).ravel(), 0)
