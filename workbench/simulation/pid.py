"""The baseline PID controller about the flotor frame (the lab's controller before the thesis, Section 6.1).

Errors are taken in body coordinates: the position error ``e_p = R(q_m)^T (p_ref - p_m)`` and the attitude
error as the rotation vector of ``q_m^* (x) q_ref`` (body frame). The derivative is a filtered backward
difference of the error (a first-order low-pass with time constant ``derivative_tau_s``), the integral a
forward-Euler sum. Gravity is cancelled by feedforward from the controller's own model of the flotor
(which may differ from the true plant): the applied wrench adds ``-m g`` and the gravity torque
``-(m c) x g`` in body coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from workbench.model.controller import STEP_INPUTS, STEP_OUTPUTS, ControllerModel
from workbench.model.quaternion import quat_conjugate, quat_log, quat_multiply, rotation_matrix
from workbench.model.rigid_body import FlotorParams

__all__ = ["PIDGains", "pid_controller"]


@dataclass(frozen=True)
class PIDGains:
    """PID gains about the flotor frame, per axis in body coordinates.

    Attributes
    ----------
    kp_position, kd_position, ki_position : float
        N/m, N s/m, N/(m s).
    kp_attitude, kd_attitude, ki_attitude : float
        N m/rad, N m s/rad, N m/(rad s).
    derivative_tau_s : float
        Time constant of the derivative filter, s.
    """

    kp_position: float = 2000.0
    kd_position: float = 40.0
    ki_position: float = 10000.0
    kp_attitude: float = 2.0
    kd_attitude: float = 0.04
    ki_attitude: float = 10.0
    derivative_tau_s: float = 1.0 / (2 * np.pi * 150.0)

    def __post_init__(self) -> None:
        for name in ("kp_position", "kd_position", "kp_attitude", "kd_attitude", "derivative_tau_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"PIDGains: {name} must be > 0, got {getattr(self, name)!r}")
        for name in ("ki_position", "ki_attitude"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"PIDGains: {name} must be >= 0, got {getattr(self, name)!r}")


def pid_controller(
    gains: PIDGains,
    model: FlotorParams,
    rate_hz: float,
    position_ref: np.ndarray | None = None,
    attitude_ref: np.ndarray | None = None,
    gravity: float = 9.81,
) -> ControllerModel:
    """Build the PID :class:`~workbench.model.controller.ControllerModel` at ``rate_hz``.

    The state is ``[e_prev (6), d (6), i (6), started (1)]``; at the first update (``started = 0``) the
    previous error is taken equal to the current one, so a start away from the set point gives no derivative
    kick. The signals are ``error`` (6: m and rad, body frame).
    """
    T = 1.0 / rate_hz
    p_ref = ca.DM(np.zeros(3) if position_ref is None else np.asarray(position_ref, dtype=float))
    q_ref = ca.DM(np.array([1.0, 0, 0, 0]) if attitude_ref is None else np.asarray(attitude_ref, dtype=float))
    alpha = float(np.exp(-T / gains.derivative_tau_s))

    s = ca.SX.sym("state", 19)
    p = ca.SX.sym("position", 3)
    q = ca.SX.sym("attitude", 4)
    w_prev = ca.SX.sym("wrench_prev", 6)
    t = ca.SX.sym("t", 1)

    R = rotation_matrix(q)
    e = ca.vertcat(ca.mtimes(R.T, p_ref - p), quat_log(quat_multiply(quat_conjugate(q), q_ref)))
    e_prev = ca.if_else(s[18] > 0.5, s[0:6], e)
    d_prev, i_prev = s[6:12], s[12:18]
    d = alpha * d_prev + (1 - alpha) * (e - e_prev) / T
    i = i_prev + T * e
    kp = ca.DM([gains.kp_position] * 3 + [gains.kp_attitude] * 3)
    kd = ca.DM([gains.kd_position] * 3 + [gains.kd_attitude] * 3)
    ki = ca.DM([gains.ki_position] * 3 + [gains.ki_attitude] * 3)
    g_body = ca.mtimes(R.T, ca.DM([0, 0, -gravity]))
    mc = ca.DM(model.mass * model.com)
    feedforward = ca.vertcat(-model.mass * g_body, -ca.cross(mc, g_body))
    wrench = kp * e + kd * d + ki * i + feedforward
    step = ca.Function(
        "pid",
        [s, p, q, w_prev, t],
        [wrench, ca.vertcat(e, d, i, ca.DM.ones(1)), e],
        list(STEP_INPUTS),
        list(STEP_OUTPUTS),
    )
    return ControllerModel.create("pid", step, np.zeros(19), (("error", 6),))
