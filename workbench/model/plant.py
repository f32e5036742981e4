"""The continuous flotor plant in the inertial frame, and its integrator between control updates.

State ``x = [p (3), v (3), q (4), omega_body (3)]``: position of the flotor origin in the inertial frame (m),
its inertial velocity (m/s), the attitude (body to inertial) and the body angular velocity (rad/s). The
wrench input is the total non-gravitational wrench on the body (applied + environment), body frame, about
the flotor origin; gravity enters through ``g_body = R^T g``. The dynamics are the Newton–Euler equations
(2.9) solved for the accelerations (:data:`workbench.model.rigid_body.forward_dynamics`).

Integration: classical RK4 in the embedding space with the quaternion projected back onto the unit sphere
after every substep. For the step sizes used here (0.5 ms at a few rad/s) its local error is ~1e-15, and
the projection keeps ``|q| = 1`` to rounding (tests/test_plant.py checks energy and angular momentum).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from workbench.model.environment import contact_wrench
from workbench.model.quaternion import kinematics_body, rotation_matrix
from workbench.model.rigid_body import forward_dynamics

__all__ = ["N_STATE", "hermite", "plant_dynamics", "rk4_substep", "state_derivative"]

N_STATE = 13


def state_derivative(x: Any, wrench: Any, theta: Any, gravity: Any) -> Any:
    """Time derivative of the plant state.

    Parameters
    ----------
    x : 13-vector
        Plant state (see module docstring).
    wrench : 6-vector
        Non-gravitational wrench, body frame about the origin, N and N m.
    theta : 10-vector
        Inertial parameters (2.1), SI.
    gravity : 3-vector
        Gravitational acceleration in the inertial frame, m/s^2 (``[0, 0, -9.81]``).
    """
    v, q, w = x[3:6], x[6:10], x[10:13]
    R = rotation_matrix(q)
    g_body = ca.mtimes(R.T, gravity)
    a_body, w_dot = forward_dynamics(theta, wrench, w, g_body)
    return ca.vertcat(v, ca.mtimes(R, a_body), kinematics_body(q, w), w_dot)


def rk4_substep(x: Any, wrench: Any, theta: Any, gravity: Any, contact: Any, h: Any) -> tuple[Any, Any, Any]:
    """One RK4 substep of length ``h`` (s) with the open-loop wrench held and the contact re-evaluated.

    ``contact`` is the 10-vector of :attr:`workbench.model.environment.ContactPlane.params`, or None (no
    contact: the contact terms are left out of the graph).
    Returns the next state, the RK4-weighted mean contact wrench over the substep (for logging) and the
    state derivative at the start of the substep (for dense output).
    """

    def f(xs: Any) -> tuple[Any, Any]:
        wc = ca.DM.zeros(6) if contact is None else contact_wrench(xs, contact)
        return state_derivative(xs, wrench + wc, theta, gravity), wc

    k1, c1 = f(x)
    k2, c2 = f(x + h / 2 * k1)
    k3, c3 = f(x + h / 2 * k2)
    k4, c4 = f(x + h * k3)
    xn = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    q = xn[6:10]
    return ca.vertcat(xn[0:6], q / ca.norm_2(q), xn[10:13]), (c1 + 2 * c2 + 2 * c3 + c4) / 6, k1


def hermite(x0: Any, f0: Any, x1: Any, f1: Any, h: float, tau: float) -> Any:
    """Cubic Hermite dense output at ``tau`` in ``[0, h]`` from the states and derivatives at both ends.

    Its error is O(h^4) in the fourth derivative of the motion: at h = 0.5 ms it is ~1e-12 m for 1 mm
    motion at 50 Hz, far below sensor noise. The quaternion part is renormalised.
    """
    s = tau / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    x = h00 * x0 + h10 * h * f0 + h01 * x1 + h11 * h * f1
    q = x[6:10]
    return ca.vertcat(x[0:6], q / ca.norm_2(q), x[10:13])


def _build() -> ca.Function:
    x = ca.SX.sym("x", N_STATE)
    u = ca.SX.sym("wrench", 6)
    th = ca.SX.sym("theta", 10)
    g = ca.SX.sym("gravity", 3)
    return ca.Function(
        "plant_dynamics",
        [x, u, th, g],
        [state_derivative(x, u, th, g)],
        ["x", "wrench", "theta", "gravity"],
        ["x_dot"],
    )


#: ``plant_dynamics(x, wrench, theta, gravity) -> x_dot`` as a named :class:`casadi.Function`.
plant_dynamics = _build()
