"""The exactness check of the RCC law: the law composed with the continuous plant, and the residuals of
the linear closed loop (6.95) it should produce, derived independently of the law's algebra."""

from __future__ import annotations

import casadi as ca

from workbench.control.law import N_PARAMS, law_expressions, unpack_params
from workbench.model.plant import N_STATE
from workbench.model.quaternion import quat_conjugate, quat_multiply, rotation_matrix

__all__ = ["closed_loop_residual"]


def closed_loop_residual() -> ca.Function:
    """The law composed with the continuous plant, and the residuals of (6.95), as a Function.

    ``(theta_plant, theta_model, params, x, wrench_env, remote_centre_ref, attitude_ref, gravity) ->
    (res_position, res_attitude)``: with the law fed the true state, ``res_position = p_R'' + Kv1 p_R' +
    Kp1 e`` (remote-centre frame) and ``res_attitude = b'' + Kv2 b' + Kp2 b``, where the derivatives are
    taken independently of the law's algebra: ``p_R`` and ``b`` as functions of the plant state, their rates
    by CasADi Jacobians along the kinematics, their accelerations by Jacobians along the closed-loop state
    derivative (:func:`workbench.model.plant.state_derivative`). Zero for the exact model without environment.
    """
    from workbench.model.plant import state_derivative

    thp, thm = ca.SX.sym("theta_plant", 10), ca.SX.sym("theta_model", 10)
    prm = ca.SX.sym("params", N_PARAMS)
    x = ca.SX.sym("x", N_STATE)
    we = ca.SX.sym("wrench_env", 6)
    pR_ref, q_ref, g = (
        ca.SX.sym("remote_centre_ref", 3),
        ca.SX.sym("attitude_ref", 4),
        ca.SX.sym("gravity", 3),
    )
    r_R, K = unpack_params(prm)
    o = law_expressions(thm, r_R, x[0:3], x[3:6], x[6:10], x[10:13], pR_ref, q_ref, K, g)
    xdot = state_derivative(x, o["wrench"] + we, thp, g)
    Rr = rotation_matrix(q_ref)
    pR = ca.mtimes(Rr.T, x[0:3] + ca.mtimes(rotation_matrix(x[6:10]), r_R) - pR_ref)
    qe = quat_multiply(quat_conjugate(q_ref), x[6:10])
    b = ca.if_else(qe[0] >= 0, 1, -1) * qe[1:4]
    # Kinematic part of the state derivative (independent of the wrench): p' = v, q' from omega.
    from workbench.model.quaternion import kinematics_body

    kin = ca.vertcat(x[3:6], ca.SX.zeros(3), kinematics_body(x[6:10], x[10:13]), ca.SX.zeros(3))
    pR_d = ca.mtimes(ca.jacobian(pR, x), kin)
    b_d = ca.mtimes(ca.jacobian(b, x), kin)
    pR_dd = ca.mtimes(ca.jacobian(pR_d, x), xdot)
    b_dd = ca.mtimes(ca.jacobian(b_d, x), xdot)
    res1 = pR_dd + ca.mtimes(K["kv1"], pR_d) + ca.mtimes(K["kp1"], pR)
    res2 = b_dd + ca.mtimes(K["kv2"], b_d) + ca.mtimes(K["kp2"], b)
    return ca.Function(
        "rcc_closed_loop_residual",
        [thp, thm, prm, x, we, pR_ref, q_ref, g],
        [res1, res2],
        [
            "theta_plant",
            "theta_model",
            "params",
            "x",
            "wrench_env",
            "remote_centre_ref",
            "attitude_ref",
            "gravity",
        ],
        ["res_position", "res_attitude"],
    )
