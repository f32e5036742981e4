"""The remote-centre-of-compliance (RCC) computed-torque law (thesis Chapter 6), derived.

**The law.** With ``r_R`` the remote centre in the body frame, ``p_R = p + R r_R`` its inertial position,
``a`` the body-frame acceleration of the flotor origin and ``omega`` the body angular velocity::

    p_R'  = v + R (omega x r_R)
    p_R'' = R (a + omega_dot x r_R + omega x (omega x r_R))

The attitude error is ``q_e = q_ref^* (x) q`` (sign chosen so ``q_e0 >= 0``: the short way round) with vector
part ``b``. From the body-frame kinematics ``b' = 1/2 M omega``, ``M = q_e0 I + [b x]``, and ``q_e0' = -1/2
b . omega``::

    b'' = 1/2 M omega_dot + 1/2 (q_e0' omega + b' x omega) = 1/2 M omega_dot - 1/4 |omega|^2 b

(the last step: ``(b x omega) x omega - (b . omega) omega = -|omega|^2 b``). Choosing the linear dynamics
(6.95)

    p_R'' = R_ref (-Kv1 R_ref^T p_R' - Kp1 R_ref^T (p_R - p_R,ref)),     b'' = -Kv2 b' - Kp2 b

and solving for the accelerations gives, with ``M^-1 = q_e0 I - [b x] + b b^T / q_e0``::

    omega_dot = 2 M^-1 b''_des + |omega|^2 b / (2 q_e0)
    a         = R^T p_R''_des - omega_dot x r_R - omega x (omega x r_R)

and the applied wrench is the Newton–Euler inverse dynamics about the origin (2.9) with the controller's own
model ``theta`` (identified mass, first moment and inertia ``J`` about the origin) and gravity feedforward:
``wrench = inverse_dynamics(theta, a - R^T g, omega, omega_dot)``. With the exact model, true velocities and
no delay the closed loop is exactly (6.95) (``tests/test_control.py`` composes it with the plant); an
environment wrench ``w_e`` then adds ``[da; domega_dot] = M6^-1 w_e`` (``M6`` the 6x6 spatial inertia) to the
accelerations, i.e. ``R (da + domega_dot x r_R)`` to the remote-centre equation and ``1/2 M domega_dot`` to
the attitude equation (:func:`environment_forcing`).


**Against the printed (6.94).** The OCR of (6.94) reads (with ``J`` the inertia about the centre of mass)
``f = m (Kv1 r_R' + Kp1 r_R) - m g - m omega x (omega x r_R) + r_R x J^-1 (omega x J omega) - r_R x J^-1
tau`` and ``tau = omega x J omega + 2 J (beta0 I - [beta x] + beta beta^T / beta0) ((Kv2 beta' + Kp2 beta)
+ 1/4 |omega|^2 beta)``. The derivation agrees with its structure (``M^-1`` is exactly the printed
``beta0 I - [beta x] + beta beta^T / beta0``, and the ``1/4 |omega|^2`` term appears) and differs in:
(i) the printed law takes the centre of mass at the flotor origin (no ``m c`` terms); the derived law keeps
``c`` through the inverse dynamics about o_F; (ii) the printed law is written with the gains' signs folded
into ``K``; here (6.95) is ``x'' + Kv x' + Kp x = 0`` with positive gains; (iii) the printed force law
expresses ``omega_dot x r_R`` through ``J^-1 tau`` (same thing when the model is exact), whereas the derived
law uses the commanded ``omega_dot`` directly, which is the consistent choice when ``J`` is only identified.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from workbench.control.gains import RCCGains
from workbench.model.plant import N_STATE
from workbench.model.quaternion import quat_conjugate, quat_multiply, rotation_matrix, skew
from workbench.model.rigid_body import forward_dynamics, inverse_dynamics

__all__ = [
    "N_PARAMS",
    "PARAM_LAYOUT",
    "environment_forcing",
    "law_expressions",
    "pack_params",
    "rcc_law",
    "remote_centre_kinematics",
    "unpack_params",
]

#: Layout of the law parameters packed in one column: remote centre then the four 3x3 gains (column-major).
PARAM_LAYOUT = (("remote_centre", 3), ("kp1", 9), ("kv1", 9), ("kp2", 9), ("kv2", 9))
N_PARAMS = sum(n for _, n in PARAM_LAYOUT)


def law_expressions(
    theta: Any, r_R: Any, p: Any, v: Any, q: Any, w: Any, pR_ref: Any, q_ref: Any, K: dict[str, Any], g: Any
) -> dict[str, Any]:
    """Symbolic RCC law (module docstring); ``K`` holds the four 3x3 gains.

    Returns the expressions ``wrench`` (body frame about o_F, N and N m), ``e`` (remote-centre error in the
    remote-centre frame, m), ``b`` (attitude error), ``a`` and ``omega_dot`` (commanded accelerations, body
    frame) and ``q0`` (scalar part of the attitude error).
    """
    R = rotation_matrix(q)
    Rr = rotation_matrix(q_ref)
    pR = p + ca.mtimes(R, r_R)
    pR_dot = v + ca.mtimes(R, ca.cross(w, r_R))
    e = ca.mtimes(Rr.T, pR - pR_ref)
    ed = ca.mtimes(Rr.T, pR_dot)
    pR_dd = ca.mtimes(Rr, -ca.mtimes(K["kv1"], ed) - ca.mtimes(K["kp1"], e))
    qe = quat_multiply(quat_conjugate(q_ref), q)
    qe = ca.if_else(qe[0] >= 0, 1, -1) * qe
    q0, b = qe[0], qe[1:4]
    M = q0 * ca.DM.eye(3) + skew(b)
    bd = 0.5 * ca.mtimes(M, w)
    bdd = -ca.mtimes(K["kv2"], bd) - ca.mtimes(K["kp2"], b)
    Minv = q0 * ca.DM.eye(3) - skew(b) + ca.mtimes(b, b.T) / q0
    wd = 2 * ca.mtimes(Minv, bdd) + ca.dot(w, w) * b / (2 * q0)
    a = ca.mtimes(R.T, pR_dd) - ca.cross(wd, r_R) - ca.cross(w, ca.cross(w, r_R))
    g_b = ca.mtimes(R.T, g)
    wrench = inverse_dynamics(theta, a - g_b, w, wd)
    return {"wrench": wrench, "e": e, "b": b, "a": a, "omega_dot": wd, "q0": q0}


def unpack_params(params: Any) -> tuple[Any, dict[str, Any]]:
    """The remote centre (m) and the four 3x3 gains (by name) of a symbolic law parameter column
    (:data:`PARAM_LAYOUT`, the inverse of :func:`pack_params`)."""
    out: dict[str, Any] = {}
    i = 0
    for name, n in PARAM_LAYOUT:
        out[name] = params[i : i + n]
        i += n
    K = {k: ca.reshape(out[k], 3, 3) for k in ("kp1", "kv1", "kp2", "kv2")}
    return out["remote_centre"], K


def pack_params(remote_centre: Any, gains: RCCGains) -> np.ndarray:
    """The law parameter column (:data:`PARAM_LAYOUT`): remote centre (m), then the gains column-major."""
    return np.concatenate(
        [np.asarray(remote_centre, dtype=float)]
        + [np.asarray(getattr(gains, k)).ravel(order="F") for k in ("kp1", "kv1", "kp2", "kv2")]
    )


def _build_law() -> ca.Function:
    th = ca.SX.sym("theta", 10)
    prm = ca.SX.sym("params", N_PARAMS)
    p, v, w = ca.SX.sym("position", 3), ca.SX.sym("velocity", 3), ca.SX.sym("omega_body", 3)
    q, q_ref = ca.SX.sym("attitude", 4), ca.SX.sym("attitude_ref", 4)
    pR_ref = ca.SX.sym("remote_centre_ref", 3)
    g = ca.SX.sym("gravity", 3)
    r_R, K = unpack_params(prm)
    o = law_expressions(th, r_R, p, v, q, w, pR_ref, q_ref, K, g)
    return ca.Function(
        "rcc_law",
        [th, prm, p, v, q, w, pR_ref, q_ref, g],
        [o["wrench"], o["e"], o["b"], o["a"], o["omega_dot"]],
        [
            "theta",
            "params",
            "position",
            "velocity",
            "attitude",
            "omega_body",
            "remote_centre_ref",
            "attitude_ref",
            "gravity",
        ],
        ["wrench", "remote_centre_error", "attitude_error", "a_body", "omega_dot"],
    )


#: ``rcc_law(theta, params, position, velocity, attitude, omega_body, remote_centre_ref, attitude_ref,
#: gravity) -> (wrench, remote_centre_error, attitude_error, a_body, omega_dot)``: the RCC computed-torque
#: law. ``params`` as :data:`PARAM_LAYOUT` (:func:`pack_params`); ``velocity`` of the origin, inertial m/s;
#: ``omega_body`` rad/s; ``remote_centre_error`` (m) in the remote-centre frame; ``attitude_error`` = b;
#: ``a_body`` and ``omega_dot`` the commanded accelerations (body frame); ``wrench`` body frame about o_F.
rcc_law = _build_law()


def remote_centre_kinematics() -> ca.Function:
    """``(x, remote_centre) -> (p_R, p_R_dot)``: remote-centre position and velocity from a plant state."""
    x = ca.SX.sym("x", N_STATE)
    r = ca.SX.sym("remote_centre", 3)
    R = rotation_matrix(x[6:10])
    return ca.Function(
        "remote_centre_kinematics",
        [x, r],
        [x[0:3] + ca.mtimes(R, r), x[3:6] + ca.mtimes(R, ca.cross(x[10:13], r))],
        ["x", "remote_centre"],
        ["p_R", "p_R_dot"],
    )


def environment_forcing(
    theta: Any, wrench_env: Any, attitude: Any, attitude_ref: Any, remote_centre: Any
) -> tuple[np.ndarray, np.ndarray]:
    """The right-hand sides an environment wrench adds to (6.95) under the exact law.

    Returns ``(f1, f2)``: ``p_R'' + Kv1 p_R' + Kp1 e = f1`` (remote-centre frame, m/s^2) and ``b'' + Kv2 b'
    + Kp2 b = f2`` (1/s^2), with ``[da; domega_dot] = M6^-1 w_e`` (:data:`forward_dynamics` without gravity
    and rate terms).
    """
    z3 = ca.DM.zeros(3)
    da_dm, dwd_dm = forward_dynamics(ca.DM(theta), ca.DM(wrench_env), z3, z3)
    q = np.asarray(attitude, dtype=float)
    R = np.asarray(rotation_matrix(q))
    Rr = np.asarray(rotation_matrix(np.asarray(attitude_ref, dtype=float)))
    da, dwd = np.array(da_dm).ravel(), np.array(dwd_dm).ravel()
    f1 = Rr.T @ R @ (da + np.cross(dwd, np.asarray(remote_centre, dtype=float)))
    qe = np.asarray(quat_multiply(quat_conjugate(np.asarray(attitude_ref, dtype=float)), q))
    qe = qe if qe[0] >= 0 else -qe
    M = qe[0] * np.eye(3) + np.asarray(skew(qe[1:4]))
    return f1, 0.5 * M @ dwd
