"""Corrected velocity observers (thesis Chapter 5): output correction (5.92)/(5.93), input correction (5.2).

An uncorrected velocity observer is biased by any environment wrench: at the equilibrium (3.27) of the linear
observer ``v_err = kv f0 / (m kp)``, and (3.30) ``mu = kv e sgn(e0)`` for the attitude observer.

* **Output correction** (Section 5.1, Fig 5.21): ``v_corr = v_hat + (kv/m) x_err`` (5.92), which is
  ``x_hat'``; ``omega_corr = omega_hat + kv J_I^-1 e sgn(e0)`` (5.93), the observer frame's angular velocity
  (inertial). Both remove the bias exactly at the equilibrium, and add the estimator's noise.
* **Input correction** (Section 5.2, Fig 5.23): a second observer is fed the applied wrench plus the
  first observer's estimate of the environment wrench; its velocity is the corrected one (the low-frequency
  bias is removed while the second observer still filters).

The discrete update :func:`build_corrected_update` runs both observers (exact ZOH for the linear ones, CF4 for
the attitude ones; see :mod:`workbench.estimation.observers`) and is the Function the RCC loop runs in the
loop.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from workbench.estimation.observers import (
    FORCE_STATE,
    TORQUE_STATE,
    EstimatorModel,
    _assemble_outputs,
    _size,
    build_force_update,
    build_torque_update,
    cached_function,
    first_valid_row,
    initial_state,
    log_inputs,
    model_key,
    run_from_row,
)
from workbench.model.quaternion import rotation_matrix
from workbench.model.rigid_body import inv3

if TYPE_CHECKING:  # python-control (with scipy.signal and matplotlib) costs ~3 s of CPU to import: on use
    import control

__all__ = [
    "build_corrected_update",
    "output_corrected_omega",
    "output_corrected_velocity",
    "run_corrected",
    "velocity_error_transfers",
]


def output_corrected_velocity(m: Any, kv: Any) -> ca.Function:
    """(5.92) ``v_corr = v_hat + (kv/m) x_err`` as a Function ``(v_hat, x_err) -> v_corrected`` (m/s)."""
    vh, xe = ca.SX.sym("v_hat", 3), ca.SX.sym("x_err", 3)
    return ca.Function(
        "output_corrected_velocity", [vh, xe], [vh + kv / m * xe], ["v_hat", "x_err"], ["v_corrected"]
    )


def output_corrected_omega(J_c: Any, kv: Any) -> ca.Function:
    """(5.93) ``omega_corr = omega_hat + kv J_I^-1 e sgn(e0)`` as a Function.

    ``(omega_hat, e_quat, attitude) -> omega_corrected``, inertial (rad/s); ``J_I = R(q) J_c R(q)^T`` with the
    measured attitude; ``e_quat = q (x) conj(q_hat)``; ``sgn(x) = 1`` for ``x >= 0``.
    """
    wh, eq, q = ca.SX.sym("omega_hat", 3), ca.SX.sym("e_quat", 4), ca.SX.sym("attitude", 4)
    Jc = J_c if isinstance(J_c, ca.SX) else ca.DM(np.asarray(J_c, dtype=float))
    R = rotation_matrix(q)
    s = ca.if_else(eq[0] >= 0, 1, -1)
    w = wh + kv * ca.mtimes(inv3(ca.mtimes(ca.mtimes(R, Jc), R.T)), eq[1:4] * s)
    return ca.Function(
        "output_corrected_omega", [wh, eq, q], [w], ["omega_hat", "e_quat", "attitude"], ["omega_corrected"]
    )


def velocity_error_transfers(
    m: float, kp: float, kv: float, kp2: float | None = None, kv2: float | None = None
) -> dict[str, control.TransferFunction]:
    """Transfer functions from the environment force to the velocity error of each linear observer (one axis).

    With ``X = F / (m s^2 + kv s + kp)`` (3.25): uncorrected ``v - v_hat = (s + kv/m) X``; output corrected
    ``v - v_corr = s X``; input corrected (second observer gains ``kp2``, ``kv2``, fed ``f_app + kp X``):
    ``(s + kv2/m) (F - kp X) / (m s^2 + kv2 s + kp2)``. Units (m/s)/N.
    """
    import control

    kp2 = kp if kp2 is None else kp2
    kv2 = kv if kv2 is None else kv2
    s = control.tf("s")
    X = 1 / (m * s**2 + kv * s + kp)
    resid = 1 - kp * X
    return {
        "uncorrected": control.minreal((s + kv / m) * X, verbose=False),
        "output_corrected": control.minreal(s * X, verbose=False),
        "input_corrected": control.minreal((s + kv2 / m) * resid / (m * s**2 + kv2 * s + kp2), verbose=False),
    }


def build_corrected_update(model: EstimatorModel, sign_mode: str | None = None) -> ca.Function:
    """One 500 Hz update of the estimator plus the input-corrected second observers, as a named Function.

    ``(state, position, attitude, wrench) -> (state_next, wrench_est, velocity, velocity_output_corrected,
    velocity_input_corrected, omega_body, omega_body_output_corrected, omega_body_input_corrected, flags)``.
    ``state`` = first observer (:data:`FORCE_STATE` + :data:`TORQUE_STATE`) then the second (same layout).
    Velocities: flotor origin, inertial, m/s; angular velocities: body coordinates, rad/s; ``wrench_est``:
    body frame about the origin; ``flags`` from the first observer with ``fault`` from either.
    """
    cfg = model.config
    f1 = build_force_update(model, name="force_update_1")
    t1 = build_torque_update(model, sign_mode=sign_mode, name="torque_update_1")
    f2 = build_force_update(model, gains=cfg.second_gains, name="force_update_2")
    t2 = build_torque_update(model, gains=cfg.second_gains, sign_mode=sign_mode, name="torque_update_2")
    nf, nt = _size(FORCE_STATE), _size(TORQUE_STATE)
    n1 = nf + nt
    x = ca.SX.sym("state", 2 * n1)
    p, q, w = ca.SX.sym("position", 3), ca.SX.sym("attitude", 4), ca.SX.sym("wrench", 6)
    a = f1(state=x[:nf], position=p, attitude=q, wrench=w, extra_force=ca.DM.zeros(3))
    b = t1(state=x[nf:n1], attitude=q, wrench=w, extra_torque=ca.DM.zeros(3))
    # The estimate at t_k is held over [t_k, t_(k+1)) like the applied wrench it is added to.
    a2 = f2(state=x[n1 : n1 + nf], position=p, attitude=q, wrench=w, extra_force=a["f_est_inertial"])
    b2 = t2(state=x[n1 + nf :], attitude=q, wrench=w, extra_torque=b["tau_est_inertial"])
    q_used = b["state_next"][nt - 4 : nt]
    o1 = _assemble_outputs(
        model,
        q_used,
        a["f_est"],
        b["tau_est"],
        a["velocity"],
        a["velocity_corrected"],
        b["omega"],
        b["omega_corrected"],
    )
    o2 = _assemble_outputs(
        model, q_used, a["f_est"], b["tau_est"], a2["velocity"], a2["velocity"], b2["omega"], b2["omega"]
    )
    fault = ca.fmax(ca.fmax(a["fault"], b["flags"][0]), ca.fmax(a2["fault"], b2["flags"][0]))
    flags = ca.vertcat(fault, b["flags"][1:])
    return ca.Function(
        "corrected_update",
        [x, p, q, w],
        [
            ca.vertcat(a["state_next"], b["state_next"], a2["state_next"], b2["state_next"]),
            o1["wrench_est"],
            o1["v"],
            o1["v_corr"],
            o2["v"],
            o1["w"],
            o1["w_corr"],
            o2["w"],
            flags,
        ],
        ["state", "position", "attitude", "wrench"],
        [
            "state_next",
            "wrench_est",
            "velocity",
            "velocity_output_corrected",
            "velocity_input_corrected",
            "omega_body",
            "omega_body_output_corrected",
            "omega_body_input_corrected",
            "flags",
        ],
    )


def run_corrected(
    signals: Mapping[str, np.ndarray], model: EstimatorModel, *, sign_mode: str | None = None
) -> dict[str, np.ndarray]:
    """Run :func:`build_corrected_update` offline over a log (as
    :func:`workbench.estimation.observers.run_estimator` does).

    Returns one row per sample: ``wrench_est`` (N, 6) and, each (N, 3), ``velocity``,
    ``velocity_output_corrected``, ``velocity_input_corrected``, ``omega_body``,
    ``omega_body_output_corrected``,
    ``omega_body_input_corrected``; ``flags`` (N, 4); ``state_after`` (N, 2 x 42: both observers' states
    after each update, first observer first, laid out as in
    :func:`workbench.estimation.observers.run_estimator`).
    """
    P, Q, W = log_inputs(signals, "run_corrected")
    fun = cached_function(
        ("corrected_update", *model_key(model), sign_mode),
        lambda: build_corrected_update(model, sign_mode=sign_mode),
    )
    k0 = first_valid_row(P, Q, W, "run_corrected")
    x1 = initial_state(model, P[k0], Q[k0], W[k0])
    out = run_from_row(fun, np.concatenate([x1, x1]), P, Q, W, k0)
    out["state_after"] = out.pop("state_next")
    return out
