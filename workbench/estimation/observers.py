"""Force and torque estimators (thesis Chapter 3): symbolic models, 500 Hz discrete updates, offline runner.

Their gains and options are read by :mod:`workbench.estimation.observer_config` (re-exported here).

Linear force estimator (3.22), per axis, on the centre-of-mass position ``p_c = p + R(q) c`` (inertial)::

    x_hat' = v_hat + (kv/m) x_err,   v_hat' = (f_applied + m g)/m + (kp/m) x_err,   f_est = kp x_err

with ``x_err = p_c - x_hat`` and ``f_applied`` rotated to the inertial frame (gravity is part of the known
model, so ``f_est`` estimates the environment force only).

Torque estimator (3.28), Salcudean's observer in the inertial angular momentum ``h = J_I omega``,
``J_I = R(q) J_c R(q)^T``::

    h_hat' = tau_applied + (kp/2) J_I^-1 e s,     omega_hat = J_I^-1 h_hat,
    q_hat' = 1/2 (0, w_obs) (x) q_hat,            w_obs = omega_hat + kv J_I^-1 e s,
    tau_est = (kp/2) J_I^-1 e s                    (inertial; reported in body coordinates)

**Error quaternion** ``e = (e0, e) = q (x) conj(q_hat)``: the body relative to the observer frame, vector part
in inertial coordinates (the same definition as :mod:`workbench.estimation.error_systems`). ``s`` is the sign
selection: ``sgn(e0)`` (memoryless, the thesis) or the same with hysteresis (the sign changes only when
``e0`` has crossed ``-/+ delta``), which stops measurement noise near ``e0 = 0`` from chattering the sign.
``J_I`` uses the **measured** attitude and the observer's own model ``J_c`` (a parameter, so a parameter-error
study can give the observer a wrong inertia). Applied torques are taken about the model centre of mass,
``tau_c = tau_o - c x f``.

**Units of the gains** (:data:`~workbench.estimation.observer_config.GAIN_UNITS`, checked by scaling kg, m and
s through these equations in ``tests/test_observer_units.py``): force estimator ``kp`` N/m, ``kv`` N s/m;
torque estimator, because ``J^-1`` multiplies both corrections (as in the thesis's (3.28)-(3.31)), ``kp`` in
N m kg m^2 = kg^2 m^4 s^-2 and ``kv`` in N m s = kg m^2 s^-1 (``e`` and ``s`` are dimensionless). The thesis
labels the orientation ``kp`` "N m" (Section 3.5): that does not make (3.28) homogeneous. ``kp/2`` bounds
``|J tau|`` (3.31), not ``|tau|``: the largest measurable torque along a unit ``u`` is ``kp / (2 |J u|)``
(88.9 N m for ``kp = 0.16``, ``J = 0.9 g m^2 I``); :mod:`workbench.estimation.torque_range` sets it beside the
torque the coils can produce. With these units the small-angle natural frequency is ``sqrt(kp) / (2 lambda)``
(222 rad/s for the thesis's gains) and the damping ratio ``kv / (2 sqrt(kp))``.

Output correction (5.92)/(5.93), also produced here: ``v_corr = v_hat + (kv/m) x_err`` (= ``x_hat'``) and
``omega_corr = omega_hat + kv J_I^-1 e s`` (= ``w_obs``, the observer frame's angular velocity).

Discretisation (500 Hz; the rig convention: the measurement at ``t_k`` and the wrench row ``k`` are held
over ``[t_k, t_(k+1))``):

* linear: the exact zero-order-hold map of the per-axis LTI system with inputs ``(force, measured position)``
  (matrix exponential of the augmented matrix), exact for piecewise-constant input;
* attitude: the 4th-order commutator-free Lie-group method CF4 (Celledoni, Marthinsen and Owren 2003) with
  ``substeps`` substeps: the attitude is advanced by products of exponentials ``exp(.) (x) q_hat`` on the unit
  sphere (then renormalised against rounding), the momentum by the matching RK4 weights; ``s`` is selected
  once per sample.

Bad input: non-positive gains raise ``ValueError``; a torque beyond the estimator's range (``|J tau| >=
kp/2``, i.e. ``|e| -> 1``; ``|J tau|`` in kg m^2 N m) raises the ``saturation`` flag once ``|e| >=
saturation_fraction``; a non-finite measurement or wrench, or an attitude quaternion whose norm is far from 1
(:func:`valid_attitude`), raises the ``fault`` flag, and the update then uses a pseudo-measurement that
reproduces the last error (``x_hat + x_err_last``, ``e_last (x) q_hat``) and the last valid wrench, so the
estimates are held and NaN never enters the state.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from workbench.core.tolerances import ATTITUDE_NORM_MAX, ATTITUDE_NORM_MIN
from workbench.estimation.accumulate import accumulate_rows
from workbench.estimation.observer_config import (
    SIGN_MODES,
    EstimatorConfig,
    EstimatorModel,
    ObserverGains,
    load_observer_config,
)
from workbench.model.quaternion import quat_conjugate, quat_exp, quat_log, quat_multiply, rotation_matrix
from workbench.model.rigid_body import inv3

__all__ = [
    "FLAG_NAMES",
    "FORCE_GAIN_MAX",
    "FORCE_STATE",
    "GAIN_ORDER",
    "TORQUE_STATE",
    "EstimatorConfig",
    "EstimatorModel",
    "ObserverGains",
    "build_estimator_update",
    "build_force_update",
    "build_torque_update",
    "build_wrench_setter",
    "cached_function",
    "first_valid_row",
    "force_discretisation",
    "force_observer_ode",
    "initial_state",
    "load_observer_config",
    "log_inputs",
    "model_key",
    "run_estimator",
    "run_from_row",
    "symbolic_gains",
    "torque_observer_ode",
    "unpack_state",
    "valid_attitude",
]

log = logging.getLogger(__name__)

#: Layout of the force-estimator state: (name, size).
FORCE_STATE = (("x_hat", 3), ("v_hat", 3), ("p_prev", 3), ("force_prev", 3), ("x_err_last", 3), ("q_last", 4))
#: Layout of the torque-estimator state: (name, size). ``sign`` is the selected sgn(e0) (+1/-1).
TORQUE_STATE = (("q_hat", 4), ("h_hat", 3), ("sign", 1), ("e_last", 4), ("torque_prev", 3), ("q_prev", 4))
#: Flags emitted by the updates: fault (non-finite input), saturation (|e| near 1), sign value, sign switch.
FLAG_NAMES = ("fault", "saturation", "sign", "sign_switch")

#: Magnitudes above this are treated as non-finite input (a comparison is false for NaN).
_FINITE_LIMIT = 1e300
#: Largest force-estimator gains (``kp_force`` N/m, ``kv_force`` N s/m) that run-time (symbolic) gains may
#: take: the squarings of the symbolic discretisation (:func:`force_discretisation`) are chosen for them, and
#: the generated step's parameter check refuses larger ones. Not from the thesis: 40 and 10 times its gains.
FORCE_GAIN_MAX = {"kp_force": 1e6, "kv_force": 2e3}
#: Taylor terms and the scaled 1-norm bound of the symbolic exponential (truncation < 0.5^13/13! = 2e-14).
_EXPM_TAYLOR_ORDER = 12
_EXPM_SCALED_NORM = 0.5


def _size(layout: tuple[tuple[str, int], ...]) -> int:
    return sum(n for _, n in layout)


def unpack_state(x: Any, layout: tuple[tuple[str, int], ...]) -> dict[str, Any]:
    """Split a state column (SX or array, possibly 2-D with states in rows) by ``layout``."""
    out: dict[str, Any] = {}
    i = 0
    for name, n in layout:
        out[name] = x[i : i + n]
        i += n
    return out


# ------------------------------------------------------------------------------------- symbolic models


def _check_gain(v: Any, name: str) -> Any:
    if isinstance(v, ca.SX | ca.MX):
        return v
    if not (isinstance(v, int | float | np.floating) and np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    return float(v)


def force_observer_ode(m: Any, kp: Any, kv: Any) -> ca.Function:
    """The continuous linear force estimator (3.22) as a Function (arguments may be numbers or SX).

    ``m`` kg, ``kp`` N/m, ``kv`` N s/m.

    ``(x_hat, v_hat, position, force) -> (x_hat_dot, v_hat_dot, f_est, v_corrected)``, all inertial: position
    of the centre of mass (m), the known total force ``f_applied + m g`` (N), ``f_est = kp x_err`` (N) and
    the output-corrected velocity (5.92) (m/s).
    """
    m, kp, kv = _check_gain(m, "m"), _check_gain(kp, "kp"), _check_gain(kv, "kv")
    xh, vh, p, f = (ca.SX.sym(n, 3) for n in ("x_hat", "v_hat", "position", "force"))
    xe = p - xh
    xdot = vh + kv / m * xe
    return ca.Function(
        "force_observer",
        [xh, vh, p, f],
        [xdot, f / m + kp / m * xe, kp * xe, xdot],
        ["x_hat", "v_hat", "position", "force"],
        ["x_hat_dot", "v_hat_dot", "f_est", "v_corrected"],
    )


def _torque_rhs(
    J_I_inv: Any, kp: Any, kv: Any, q: Any, q_hat: Any, h_hat: Any, tau: Any, s: Any
) -> tuple[Any, Any, Any, Any, Any]:
    """Observer right-hand side: returns (w_obs, h_hat_dot, tau_est, omega_hat, e_quat)."""
    e_q = quat_multiply(q, quat_conjugate(q_hat))
    es = e_q[1:4] * s
    omega_hat = ca.mtimes(J_I_inv, h_hat)
    tau_est = kp / 2 * ca.mtimes(J_I_inv, es)
    w_obs = omega_hat + kv * ca.mtimes(J_I_inv, es)
    return w_obs, tau + tau_est, tau_est, omega_hat, e_q


def torque_observer_ode(J_c: Any, kp: Any, kv: Any) -> ca.Function:
    """Salcudean's observer (3.28) as a torque estimator, continuous time, as a Function.

    ``(q_hat, h_hat, attitude, torque, sign) -> (q_hat_dot, h_hat_dot, tau_est, omega_hat, omega_corrected,
    e_quat)``: measured attitude ``q``, applied torque about the centre of mass in inertial coordinates (N m),
    ``sign`` the selected sgn(e0); outputs inertial (``tau_est`` N m, angular velocities rad/s).
    ``J_c`` is the model inertia about the centre of mass in body coordinates (3x3 numbers or SX, kg m^2);
    ``kp`` in kg^2 m^4 s^-2 (N m kg m^2), ``kv`` in kg m^2 s^-1 (N m s); ``h_hat`` in N m s.
    """
    kp, kv = _check_gain(kp, "kp"), _check_gain(kv, "kv")
    Jc = J_c if isinstance(J_c, ca.SX) else ca.DM(np.asarray(J_c, dtype=float))
    qh, q = ca.SX.sym("q_hat", 4), ca.SX.sym("attitude", 4)
    hh, tau = ca.SX.sym("h_hat", 3), ca.SX.sym("torque", 3)
    s = ca.SX.sym("sign")
    R = rotation_matrix(q)
    J_I_inv = inv3(ca.mtimes(ca.mtimes(R, Jc), R.T))
    w_obs, hdot, tau_est, omega_hat, e_q = _torque_rhs(J_I_inv, kp, kv, q, qh, hh, tau, s)
    qdot = 0.5 * quat_multiply(ca.vertcat(0, w_obs), qh)
    return ca.Function(
        "torque_observer",
        [qh, hh, q, tau, s],
        [qdot, hdot, tau_est, omega_hat, w_obs, e_q],
        ["q_hat", "h_hat", "attitude", "torque", "sign"],
        ["q_hat_dot", "h_hat_dot", "tau_est", "omega_hat", "omega_corrected", "e_quat"],
    )


def force_discretisation(
    m: float, kp: Any, kv: Any, dt: float, gain_max: tuple[float, float] | None = None
) -> tuple[Any, Any, Any]:
    """Exact discretisation of one axis of (3.22) for a held force and a piecewise-linear measurement.

    State ``(x_hat, v_hat)``, input ``u = (force N, measured position m)``:
    ``z_(k+1) = Ad z_k + B0 u_k + B1 (u_(k+1) - u_k)/dt``; ``(Ad, B0)`` alone is the exact zero-order-hold
    map (input constant over the sample), the ``B1`` term makes it exact for a linearly interpolated input
    (first-order hold). From the exponential of ``[[A, B, 0], [0, 0, I], [0, 0, 0]] dt``.

    ``m`` kg, ``dt`` s numbers; ``kp`` N/m, ``kv`` N s/m numbers (scipy's exponential, arrays) or CasADi SX
    (run-time gains: a fixed scaling-and-squaring Taylor series, :func:`_expm_augmented`, SX returned,
    accurate to rounding for gains up to ``gain_max = (kp_max, kv_max)``, default :data:`FORCE_GAIN_MAX`).
    """
    for name, v in (("m", m), ("kp", kp), ("kv", kv), ("dt", dt)):
        _check_gain(v, name)
    if isinstance(kp, ca.SX | ca.MX) or isinstance(kv, ca.SX | ca.MX):
        kp_max, kv_max = gain_max or (FORCE_GAIN_MAX["kp_force"], FORCE_GAIN_MAX["kv_force"])
        # Balanced by the similarity diag(S, D, D) (state (x, v/c), inputs (force/(m c), position), c =
        # sqrt(kp_max/m)), so the squarings follow the gains' time scales, not the units; the balanced
        # matrix's 1-norm (columns: A's, B's and the identity's) grows with the gains.
        c = float(np.sqrt(kp_max / m))
        norm = dt * max(kv_max / m + kp_max / (m * c), c, 1.0)
        squarings = max(0, int(np.ceil(np.log2(norm / _EXPM_SCALED_NORM))))
        As = ca.vertcat(ca.horzcat(-kv / m, c), ca.horzcat(-kp / (m * c), 0))
        Bs = ca.vertcat(ca.horzcat(0, kv / m), ca.horzcat(1.0, kp / (m * c)))
        P0, G1, G2 = _expm_augmented(As, Bs, dt, squarings)
        S, Si, Di = (ca.DM(np.diag(d)) for d in ([1.0, c], [1.0, 1.0 / c], [1.0 / (m * c), 1.0]))
        return S @ P0 @ Si, S @ G1 @ Di, S @ G2 @ Di
    A = np.array([[-kv / m, 1.0], [-kp / m, 0.0]])
    B = np.array([[0.0, kv / m], [1.0 / m, kp / m]])
    M = np.zeros((6, 6))
    M[:2, :2] = A
    M[:2, 2:4] = B
    M[2:4, 4:6] = np.eye(2)
    E = scipy.linalg.expm(M * dt)
    return E[:2, :2], E[:2, 2:4], E[:2, 4:6]


def _expm_augmented(A: Any, B: Any, dt: float, squarings: int) -> tuple[Any, Any, Any]:
    """Top block row ``(P0, G1, G2)`` of ``expm([[A, B, 0], [0, 0, I], [0, 0, 0]] dt)`` (SX, 2x2 blocks).

    ``h = dt / 2^squarings``, ``X = A h``: ``P0 = sum X^k/k!``, ``G1 = h sum X^k/(k+1)! B``, ``G2 = h^2 sum
    X^k/(k+2)! B`` (:data:`_EXPM_TAYLOR_ORDER` terms), then ``squarings`` times ``E(2h) = E(h)^2``: ``(P0,
    G1, G2) -> (P0 P0, P0 G1 + G1, P0 G2 + h G1 + G2)``. Each block is a polynomial in ``X`` (times ``B``)
    held as ``a I + b X`` (Cayley-Hamilton: ``X^2 = tr(X) X - det(X) I``): scalar arithmetic, no branch.
    """
    h = dt / 2.0**squarings
    X = A * h
    tr, det = X[0, 0] + X[1, 1], X[0, 0] * X[1, 1] - X[0, 1] * X[1, 0]

    def mul(p: tuple[Any, Any], q: tuple[Any, Any]) -> tuple[Any, Any]:
        bb = p[1] * q[1]
        return p[0] * q[0] - bb * det, p[0] * q[1] + p[1] * q[0] + bb * tr

    sums: list[tuple[Any, Any]] = [(1.0 / math.factorial(j), 0.0) for j in range(3)]
    ak, bk = ca.SX(1.0), ca.SX(0.0)
    for k in range(1, _EXPM_TAYLOR_ORDER + 1):
        ak, bk = -bk * det, ak + bk * tr  # X^k = X^(k-1) X = a X + b X^2
        for j, c in enumerate(1.0 / math.factorial(k + i) for i in range(3)):
            sums[j] = (sums[j][0] + ak * c, sums[j][1] + bk * c)
    p0, g1, g2 = sums[0], (sums[1][0] * h, sums[1][1] * h), (sums[2][0] * (h * h), sums[2][1] * (h * h))
    for _ in range(squarings):
        q1, q2 = mul(p0, g1), mul(p0, g2)
        g2 = (q2[0] + h * g1[0] + g2[0], q2[1] + h * g1[1] + g2[1])  # with the old g1
        p0, g1 = mul(p0, p0), (q1[0] + g1[0], q1[1] + g1[1])
        h = 2.0 * h
    XB = ca.mtimes(X, B)
    return p0[0] * ca.SX.eye(2) + p0[1] * X, g1[0] * B + g1[1] * XB, g2[0] * B + g2[1] * XB


# ---------------------------------------------------------------------------------- discrete updates


def all_finite(*xs: Any) -> Any:
    """Symbolic flag (1/0): every entry of every argument is finite (``|x| < 1e300``; NaN compares false)."""
    ok: Any = 1
    for x in xs:
        for i in range(x.numel()):
            ok = ca.logic_and(ok, ca.fabs(x[i]) < _FINITE_LIMIT)
    return ok


def valid_attitude(q: Any) -> Any:
    """Symbolic flag (1/0): the quaternion's norm is within [ATTITUDE_NORM_MIN, ATTITUDE_NORM_MAX] (so that
    normalising it is safe; false for NaN and for an all-zero row)."""
    n2 = ca.dot(q, q)
    return ca.logic_and(n2 >= ATTITUDE_NORM_MIN**2, n2 <= ATTITUDE_NORM_MAX**2)


def select(c: Any, a: Any, b: Any) -> Any:
    """Entrywise ``a if c else b`` for columns (``if_else`` per entry, so a NaN branch cannot leak)."""
    return ca.vertcat(*[ca.if_else(c, a[i], b[i]) for i in range(a.numel())])


def _gravity(model: EstimatorModel) -> ca.DM:
    return ca.DM([0.0, 0.0, -model.config.gravity_m_s2])


def _propagate_linear(Ad: Any, B0: Any, B1: Any, z: Any, u0: Any, slope: Any) -> Any:
    M = [a if isinstance(a, ca.SX) else ca.DM(np.asarray(a, dtype=float)) for a in (Ad, B0, B1)]
    return ca.mtimes(M[0], z) + ca.mtimes(M[1], u0) + ca.mtimes(M[2], slope)


#: Order of the gain vector ``gains`` (an extra last input of the updates built with symbolic gains).
GAIN_ORDER = ("kp_force", "kv_force", "kp_torque", "kv_torque")


def symbolic_gains(name: str = "observer_gains") -> ObserverGains:
    """Observer gains that are CasADi symbols (the entries of one SX vector in :data:`GAIN_ORDER`), for
    :func:`build_estimator_update` ``(gains=...)``: the update then takes them as a last input ``gains``."""
    v = ca.SX.sym(name, len(GAIN_ORDER))
    fields: dict[str, Any] = {k: v[i] for i, k in enumerate(GAIN_ORDER)}
    return ObserverGains(**fields)


def _gain_input(g: ObserverGains) -> list[Any]:
    """``[gains vector]`` when ``g`` is symbolic (every field an SX symbol), ``[]`` when numeric."""
    vals = [getattr(g, k) for k in GAIN_ORDER]
    sym = [isinstance(v, ca.SX) for v in vals]
    if not any(sym):
        return []
    if not all(sym) or not all(v.is_symbolic() for v in vals):
        raise ValueError("observer gains: either all numbers or all CasADi SX symbols (see symbolic_gains)")
    return [ca.vertcat(*vals)]


def build_force_update(
    model: EstimatorModel, gains: ObserverGains | None = None, name: str = "force_update"
) -> ca.Function:
    """The discrete linear force estimator (exact for the chosen measurement hold) as a named Function.

    The update at ``t_k`` first propagates the observer from ``t_(k-1)`` to ``t_k`` with the known force of
    the previous interval (wrench row ``k-1``, held) and the measured position interpolated linearly between
    the samples (``measurement_hold = "foh"``) or held at ``t_(k-1)`` (``"zoh"``), then compares with the
    measurement at ``t_k``.

    Inputs ``state`` (:data:`FORCE_STATE`), ``position`` (3, m, origin, inertial), ``attitude`` (4),
    ``wrench`` (6, applied over ``[t_k, t_(k+1))``, body frame about the origin) and ``extra_force``
    (3, N, inertial, held with the wrench: zero for the estimator, the force estimate for the
    input-corrected observer). Outputs ``state_next``, ``f_est`` (3, body), ``f_est_inertial`` (3),
    ``velocity`` (3, v_hat: centre of mass, inertial), ``velocity_corrected`` (3, (5.92)), ``x_err`` (3, m),
    ``fault`` (1).
    """
    g = gains or model.config.gains
    cfg = model.config
    fl = model.flotor
    m = fl.mass
    Ad1, B01, B11 = force_discretisation(m, g.kp_force, g.kv_force, cfg.dt)
    if cfg.measurement_hold == "zoh":
        B11 = np.zeros((2, 2))
    x = ca.SX.sym("state", _size(FORCE_STATE))
    p = ca.SX.sym("position", 3)
    q = ca.SX.sym("attitude", 4)
    w = ca.SX.sym("wrench", 6)
    extra = ca.SX.sym("extra_force", 3)
    st = unpack_state(x, FORCE_STATE)
    ok = ca.logic_and(all_finite(p, q, w, extra), valid_attitude(q))
    q_al = ca.if_else(ca.dot(q, st["q_last"]) < 0, -1, 1) * q
    q_use = select(ok, q_al / ca.norm_2(q_al + (1 - ok)), st["q_last"])
    R = rotation_matrix(q_use)
    p_end = select(ok, p + ca.mtimes(R, ca.DM(fl.com)), st["p_prev"])
    slope = (p_end - st["p_prev"]) / cfg.dt
    xh_next, vh_next = [], []
    for i in range(3):
        zn = _propagate_linear(
            Ad1,
            B01,
            B11,
            ca.vertcat(st["x_hat"][i], st["v_hat"][i]),
            ca.vertcat(st["force_prev"][i], st["p_prev"][i]),
            ca.vertcat(0, slope[i]),
        )
        xh_next.append(zn[0])
        vh_next.append(zn[1])
    xh, vh = ca.vertcat(*xh_next), ca.vertcat(*vh_next)
    x_err_now = p_end - xh
    x_err = select(ok, x_err_now, st["x_err_last"])
    f_next = select(ok, ca.mtimes(R, w[0:3]) + m * _gravity(model) + extra, st["force_prev"])
    f_est_I = g.kp_force * x_err
    v_corr = vh + g.kv_force / m * x_err_now
    x_next = ca.vertcat(xh, vh, p_end, f_next, x_err, q_use)
    return ca.Function(
        name,
        [x, p, q, w, extra, *_gain_input(g)],
        [x_next, ca.mtimes(R.T, f_est_I), f_est_I, vh, v_corr, x_err, 1 - ok],
        ["state", "position", "attitude", "wrench", "extra_force", *(["gains"] if _gain_input(g) else [])],
        ["state_next", "f_est", "f_est_inertial", "velocity", "velocity_corrected", "x_err", "fault"],
    )


#: Stage times of CF4 (fractions of the step).
_CF4_C = (0.0, 0.5, 0.5, 1.0)


def _cf4(q_hat: Any, h_hat: Any, rhs: Any, dt: float, t0: Any = 0.0) -> tuple[Any, Any]:
    """One CF4 step (Celledoni-Marthinsen-Owren) for q' = 1/2 (0, w(t, q, h)) (x) q, h' = hd(t, q, h).

    ``rhs(t, q, h) -> (w, h_dot)``, ``t`` from ``t0``. Attitude stages are left products of exponentials, so
    unit norm is preserved up to rounding (renormalised at the end).
    """
    w1, d1 = rhs(t0, q_hat, h_hat)
    q2 = quat_multiply(quat_exp(0.5 * dt * w1), q_hat)
    w2, d2 = rhs(t0 + _CF4_C[1] * dt, q2, h_hat + 0.5 * dt * d1)
    q3 = quat_multiply(quat_exp(0.5 * dt * w2), q_hat)
    w3, d3 = rhs(t0 + _CF4_C[2] * dt, q3, h_hat + 0.5 * dt * d2)
    q4 = quat_multiply(quat_exp(dt * (w3 - 0.5 * w1)), q2)
    w4, d4 = rhs(t0 + dt, q4, h_hat + dt * d3)
    a = dt / 12 * (3 * w1 + 2 * w2 + 2 * w3 - w4)
    b = dt / 12 * (-w1 + 2 * w2 + 2 * w3 + 3 * w4)
    q_next = quat_multiply(quat_exp(b), quat_multiply(quat_exp(a), q_hat))
    return q_next / ca.norm_2(q_next), h_hat + dt / 6 * (d1 + 2 * d2 + 2 * d3 + d4)


def _select_sign(e0: Any, s_prev: Any, mode: str, hysteresis: float) -> Any:
    s_mem = ca.if_else(e0 >= 0, 1, -1)
    if mode == "memoryless":
        return s_mem
    return ca.if_else(ca.fabs(e0) < hysteresis, s_prev, s_mem)


def build_torque_update(
    model: EstimatorModel,
    gains: ObserverGains | None = None,
    sign_mode: str | None = None,
    name: str = "torque_update",
) -> ca.Function:
    """The discrete torque estimator (CF4 on the unit sphere) as a named Function.

    The update at ``t_k`` propagates the observer over ``[t_(k-1), t_k]`` with the previous interval's torque
    (held), the sign selected at ``t_(k-1)``, and the measured attitude interpolated on the sphere
    (``exp(s log(q_k (x) conj(q_(k-1)))) (x) q_(k-1)``, ``"foh"``) or held (``"zoh"``), then forms the error
    quaternion with the measurement at ``t_k`` and selects the new sign.

    Inputs ``state`` (:data:`TORQUE_STATE`), ``attitude`` (4), ``wrench`` (6, applied over ``[t_k,
    t_(k+1))``, body frame about the origin), ``extra_torque`` (3, N m, inertial, about the centre of mass,
    held with the wrench). Outputs ``state_next``, ``tau_est`` (3, body, about the centre of mass),
    ``tau_est_inertial`` (3), ``omega`` (3, omega_hat, inertial), ``omega_corrected`` (3, (5.93), inertial),
    ``e_quat`` (4), ``flags`` (:data:`FLAG_NAMES`).
    """
    g = gains or model.config.gains
    cfg = model.config
    mode = sign_mode or cfg.sign_mode
    if mode not in SIGN_MODES:
        raise ValueError(f"sign_mode must be one of {SIGN_MODES}, got {mode!r}")
    fl = model.flotor
    Jc = ca.DM(fl.inertia_com)
    c = ca.DM(fl.com)
    x = ca.SX.sym("state", _size(TORQUE_STATE))
    q = ca.SX.sym("attitude", 4)
    w = ca.SX.sym("wrench", 6)
    extra = ca.SX.sym("extra_torque", 3)
    st = unpack_state(x, TORQUE_STATE)
    ok = ca.logic_and(all_finite(q, w, extra), valid_attitude(q))
    q_al = ca.if_else(ca.dot(q, st["q_prev"]) < 0, -1, 1) * q
    q_end = select(ok, q_al / ca.norm_2(q_al + (1 - ok)), st["q_prev"])
    phi = quat_log(quat_multiply(q_end, quat_conjugate(st["q_prev"])))
    if cfg.measurement_hold == "zoh":
        phi = ca.DM.zeros(3)
    s_prev = st["sign"]

    def J_inv_at(qm: Any) -> Any:
        Rm = rotation_matrix(qm)
        return inv3(ca.mtimes(ca.mtimes(Rm, Jc), Rm.T))

    def rhs(t: Any, qh: Any, hh: Any) -> tuple[Any, Any]:
        qm = quat_multiply(quat_exp(phi * (t / cfg.dt)), st["q_prev"])
        wo, hd, _, _, _ = _torque_rhs(
            J_inv_at(qm), g.kp_torque, g.kv_torque, qm, qh, hh, st["torque_prev"], s_prev
        )
        return wo, hd

    qh, hh = st["q_hat"], st["h_hat"]
    h_sub = cfg.dt / cfg.substeps
    for i in range(cfg.substeps):
        qh, hh = _cf4(qh, hh, rhs, h_sub, t0=i * h_sub)
    R = rotation_matrix(q_end)
    J_I_inv = J_inv_at(q_end)
    e_now = quat_multiply(q_end, quat_conjugate(qh))
    e_q = select(ok, e_now, st["e_last"])
    s = _select_sign(e_q[0], s_prev, mode, cfg.hysteresis)
    w_obs, _, tau_est_I, omega_hat, _ = _torque_rhs(
        J_I_inv, g.kp_torque, g.kv_torque, q_end, qh, hh, ca.DM.zeros(3), s
    )
    # tau_est and omega_corrected use e_q (held on a fault); w_obs above used the current error
    es = e_q[1:4] * s
    tau_est_I = g.kp_torque / 2 * ca.mtimes(J_I_inv, es)
    w_corr = omega_hat + g.kv_torque * ca.mtimes(J_I_inv, es)
    del w_obs
    tau_body_c = w[3:6] - ca.cross(c, w[0:3])
    tau_next = select(ok, ca.mtimes(R, tau_body_c) + extra, st["torque_prev"])
    sat = ca.norm_2(e_q[1:4]) >= cfg.saturation_fraction
    flags = ca.vertcat(1 - ok, sat, s, ca.fabs(s - s_prev) > 0)
    x_next = ca.vertcat(qh, hh, s, e_q, tau_next, q_end)
    return ca.Function(
        name,
        [x, q, w, extra, *_gain_input(g)],
        [x_next, ca.mtimes(R.T, tau_est_I), tau_est_I, omega_hat, w_corr, e_q, flags],
        ["state", "attitude", "wrench", "extra_torque", *(["gains"] if _gain_input(g) else [])],
        ["state_next", "tau_est", "tau_est_inertial", "omega", "omega_corrected", "e_quat", "flags"],
    )


def build_estimator_update(
    model: EstimatorModel, sign_mode: str | None = None, gains: ObserverGains | None = None
) -> ca.Function:
    """Force and torque estimators together, one 500 Hz update, as a named Function (for the RCC loop).

    ``(state, position, attitude, wrench) -> (state_next, wrench_est, velocity, velocity_corrected,
    omega_body, omega_body_corrected, flags)``. ``state`` is :data:`FORCE_STATE` followed by
    :data:`TORQUE_STATE`;
    ``wrench_est`` (6) is the estimated environment wrench in body coordinates about the flotor origin;
    velocities are of the flotor origin, inertial (m/s); angular velocities in body coordinates (rad/s),
    uncorrected and output-corrected ((5.92), (5.93)); ``flags`` as :data:`FLAG_NAMES` (``fault`` from
    either).

    ``gains`` (default ``model.config.gains``): symbolic ones (:func:`symbolic_gains`) become a last input
    ``gains`` (4, :data:`GAIN_ORDER`, SI; run-time gains of the generated step, the force discretisation
    then a Taylor series equal to the numeric one to rounding, :func:`force_discretisation`).
    """
    g = gains or model.config.gains
    fu = build_force_update(model, g)
    tu = build_torque_update(model, g, sign_mode=sign_mode)
    g_in = _gain_input(g)
    nf, nt = _size(FORCE_STATE), _size(TORQUE_STATE)
    x = ca.SX.sym("state", nf + nt)
    p, q, w = ca.SX.sym("position", 3), ca.SX.sym("attitude", 4), ca.SX.sym("wrench", 6)
    gv = ca.SX.sym("gains", len(GAIN_ORDER))
    g_arg = {"gains": gv} if g_in else {}
    fo = fu(state=x[:nf], position=p, attitude=q, wrench=w, extra_force=ca.DM.zeros(3), **g_arg)
    to = tu(state=x[nf:], attitude=q, wrench=w, extra_torque=ca.DM.zeros(3), **g_arg)
    q_used = to["state_next"][nt - 4 : nt]
    out = _assemble_outputs(
        model,
        q_used,
        fo["f_est"],
        to["tau_est"],
        fo["velocity"],
        fo["velocity_corrected"],
        to["omega"],
        to["omega_corrected"],
    )
    flags = to["flags"]
    flags = ca.vertcat(ca.fmax(flags[0], fo["fault"]), flags[1:])
    return ca.Function(
        "estimator_update",
        [x, p, q, w, *([gv] if g_in else [])],
        [
            ca.vertcat(fo["state_next"], to["state_next"]),
            out["wrench_est"],
            out["v"],
            out["v_corr"],
            out["w"],
            out["w_corr"],
            flags,
        ],
        ["state", "position", "attitude", "wrench", *(["gains"] if g_in else [])],
        [
            "state_next",
            "wrench_est",
            "velocity",
            "velocity_corrected",
            "omega_body",
            "omega_body_corrected",
            "flags",
        ],
    )


def _set_wrench_slots(model: EstimatorModel, x: Any, w: Any, extra_f: Any, extra_t: Any) -> Any:
    """One observer's state with its stored previous force/torque replaced as its update would store them."""
    nf = _size(FORCE_STATE)
    sf, stq = unpack_state(x[:nf], FORCE_STATE), unpack_state(x[nf:], TORQUE_STATE)
    c = ca.DM(model.flotor.com)
    ok = all_finite(w, extra_f, extra_t)
    # The update transforms with the attitude it then stores (q_last / q_prev), so the stored ones are exact.
    f_new = ca.mtimes(rotation_matrix(sf["q_last"]), w[0:3]) + model.flotor.mass * _gravity(model) + extra_f
    t_new = ca.mtimes(rotation_matrix(stq["q_prev"]), w[3:6] - ca.cross(c, w[0:3])) + extra_t
    sf["force_prev"] = select(ok, f_new, sf["force_prev"])
    stq["torque_prev"] = select(ok, t_new, stq["torque_prev"])
    return ca.vertcat(*[sf[k] for k, _ in FORCE_STATE], *[stq[k] for k, _ in TORQUE_STATE])


def build_wrench_setter(model: EstimatorModel, corrected: bool = False) -> ca.Function:
    """``set_applied_wrench(state, wrench) -> state_set``: rewrite the stored previous-interval wrench.

    An update at ``t_k`` stores the wrench it is given (body frame about the origin, N and N m) for the
    integration over ``[t_k, t_(k+1))``, transformed to the inertial frame with the attitude it stores. When
    that wrench was not known at ``t_k`` (a controller computes it after reading the estimates), this sets the
    slots afterwards exactly as the update would have, so one update per sample suffices. A non-finite
    ``wrench`` keeps the stored one (the update's hold). ``state`` is that of :func:`build_estimator_update`,
    or with ``corrected`` that of the input-corrected update (first observer then second): the second
    observer's slots also get the first observer's estimates at ``t_k`` (from its stored ``x_err`` and
    ``e_last``, as its update adds them).
    """
    n1 = _size(FORCE_STATE) + _size(TORQUE_STATE)
    x = ca.SX.sym("state", 2 * n1 if corrected else n1)
    w = ca.SX.sym("wrench", 6)
    z3 = ca.DM.zeros(3)
    parts = [_set_wrench_slots(model, x[:n1], w, z3, z3)]
    if corrected:
        g = model.config.gains
        sf = unpack_state(x[: _size(FORCE_STATE)], FORCE_STATE)
        stq = unpack_state(x[_size(FORCE_STATE) : n1], TORQUE_STATE)
        R = rotation_matrix(stq["q_prev"])
        J_I_inv = inv3(ca.mtimes(ca.mtimes(R, ca.DM(model.flotor.inertia_com)), R.T))
        f_est_I = g.kp_force * sf["x_err_last"]
        tau_est_I = g.kp_torque / 2 * ca.mtimes(J_I_inv, stq["e_last"][1:4] * stq["sign"])
        parts.append(_set_wrench_slots(model, x[n1:], w, f_est_I, tau_est_I))
    return ca.Function("set_applied_wrench", [x, w], [ca.vertcat(*parts)], ["state", "wrench"], ["state_set"])


def _assemble_outputs(
    model: EstimatorModel,
    q: Any,
    f_est_body: Any,
    tau_est_c_body: Any,
    v_com: Any,
    v_com_corr: Any,
    omega_I: Any,
    omega_I_corr: Any,
) -> dict[str, Any]:
    """Move estimates from the centre of mass to the flotor origin; angular velocities to body coordinates."""
    c = ca.DM(model.flotor.com)
    R = rotation_matrix(q)
    rc = ca.mtimes(R, c)
    return {
        "wrench_est": ca.vertcat(f_est_body, tau_est_c_body + ca.cross(c, f_est_body)),
        "v": v_com - ca.cross(omega_I, rc),
        "v_corr": v_com_corr - ca.cross(omega_I_corr, rc),
        "w": ca.mtimes(R.T, omega_I),
        "w_corr": ca.mtimes(R.T, omega_I_corr),
    }


# --------------------------------------------------------------------------------------- offline runner


def initial_state(
    model: EstimatorModel,
    position: Any,
    attitude: Any,
    wrench: Any = None,
    attitude_error: Any = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Estimator state (force then torque) started at a measurement, at rest, as if at ``t_(-1)``.

    ``wrench`` (6, body frame about the origin; default: the gravity-compensating force) fills the "previous
    interval" input. ``attitude_error`` (rotation vector, rad, inertial) offsets the observer attitude:
    ``q_hat = exp(-attitude_error) (x) q``, so the initial error quaternion is ``exp(attitude_error)``.
    """
    q = np.asarray(attitude, dtype=float)
    q = q / np.linalg.norm(q)
    R = np.asarray(rotation_matrix(q))
    fl = model.flotor
    p = np.asarray(position, dtype=float) + R @ fl.com
    g = np.array([0.0, 0.0, -model.config.gravity_m_s2])
    if wrench is None:
        f_prev = np.zeros(3)
        t_prev = np.zeros(3)
    else:
        wr = np.asarray(wrench, dtype=float)
        f_prev = R @ wr[0:3] + fl.mass * g
        t_prev = R @ (wr[3:6] - np.cross(fl.com, wr[0:3]))
    qh = np.asarray(quat_multiply(quat_exp(-np.asarray(attitude_error, dtype=float)), q))
    e_q = np.asarray(quat_multiply(q, quat_conjugate(qh)))
    xf = np.concatenate([p, np.zeros(3), p, f_prev, np.zeros(3), q])
    xt = np.concatenate([qh, np.zeros(3), [1.0 if e_q[0] >= 0 else -1.0], e_q, t_prev, q])
    return np.concatenate([xf, xt])


#: Built update Functions and their accumulated maps, keyed by the model (building the CF4 expression graph
#: costs far more than evaluating it over a log, and studies run the same model over many logs).
_FUNCTION_CACHE: dict[tuple[Any, ...], ca.Function] = {}


def model_key(model: EstimatorModel) -> tuple[Any, ...]:
    """A hashable key of an :class:`EstimatorModel` (body parameters and configuration)."""
    return (model.flotor.theta.tobytes(), model.config)


def cached_function(key: tuple[Any, ...], build: Any) -> ca.Function:
    """``build()`` once per ``key`` (kept for the process; the Functions are immutable)."""
    if key not in _FUNCTION_CACHE:
        _FUNCTION_CACHE[key] = build()
    return _FUNCTION_CACHE[key]


def log_inputs(signals: Mapping[str, np.ndarray], name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``position_measured`` (N, 3), ``attitude_measured`` (N, 4) and ``wrench_applied`` (N, 6) of a log, as
    float arrays; a missing signal or a wrong shape raises, naming ``name`` and what was expected."""
    for key in ("position_measured", "attitude_measured", "wrench_applied"):
        if key not in signals:
            raise KeyError(f"{name}: the log has no signal {key!r}")
    P = np.asarray(signals["position_measured"], dtype=float)
    Q = np.asarray(signals["attitude_measured"], dtype=float)
    W = np.asarray(signals["wrench_applied"], dtype=float)
    n = P.shape[0]
    if P.shape != (n, 3) or Q.shape != (n, 4) or W.shape != (n, 6):
        raise ValueError(f"{name}: expected (N,3), (N,4), (N,6), got {P.shape}, {Q.shape}, {W.shape}")
    return P, Q, W


def first_valid_row(P: np.ndarray, Q: np.ndarray, W: np.ndarray, name: str) -> int:
    """Index of the first log row with a finite position, a usable attitude (norm within
    [ATTITUDE_NORM_MIN, ATTITUDE_NORM_MAX]) and a finite wrench: where an offline run starts."""
    n2 = np.sum(Q**2, axis=1)
    good = (
        np.all(np.isfinite(P), axis=1)
        & np.all(np.isfinite(Q), axis=1)
        & np.all(np.isfinite(W), axis=1)
        & (n2 >= ATTITUDE_NORM_MIN**2)
        & (n2 <= ATTITUDE_NORM_MAX**2)
    )
    if not good.any():
        raise ValueError(f"{name}: no row of the log has a valid position, attitude and wrench")
    return int(np.argmax(good))


def run_from_row(
    fun: ca.Function, x0: np.ndarray, P: np.ndarray, Q: np.ndarray, W: np.ndarray, k0: int
) -> dict[str, np.ndarray]:
    """Accumulate a 500 Hz update ``fun(state, position, attitude, wrench)`` over rows ``k0..N-1``; outputs
    one row per log row (``state_next`` as named by ``fun``). The ``k0`` rows before the first valid one carry
    no information: they repeat the first update's outputs (the initial state for ``state_next``) with the
    ``fault`` flag (column 0 of ``flags``) raised, so a log that starts with bad rows neither predicts blind
    nor yields NaN."""
    # In chunks, compiled once run often enough (same numbers): workbench.estimation.accumulate.
    res = accumulate_rows(fun, x0, [P[k0:], Q[k0:], W[k0:]])
    out = dict(zip(fun.name_out(), res, strict=True))
    if k0:
        for name, arr in out.items():
            head = np.repeat(x0[None, :] if name == "state_next" else arr[:1], k0, axis=0)
            if name == "flags":
                head[:, 0] = 1.0
            out[name] = np.vstack([head, arr])
    return out


def run_estimator(
    signals: Mapping[str, np.ndarray],
    model: EstimatorModel,
    *,
    sign_mode: str | None = None,
    attitude_error: Any = (0.0, 0.0, 0.0),
    x0: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Run the force and torque estimators offline over a log (the simulator's ``signals``).

    Uses ``position_measured``, ``attitude_measured`` and ``wrench_applied`` (row ``k`` held over
    ``[t_k, t_(k+1))``). Returns arrays with one row per sample: ``wrench_est`` (N, 6), ``velocity``,
    ``velocity_corrected`` (N, 3), ``omega_body``, ``omega_body_corrected`` (N, 3), ``flags`` (N, 4),
    ``state`` (N, n; the state *before* each update) and ``state_after`` (after it: ``x_hat``, ``q_hat`` at
    ``t_k``).
    """
    P, Q, W = log_inputs(signals, "run_estimator")
    fun = cached_function(
        ("estimator_update", *model_key(model), sign_mode),
        lambda: build_estimator_update(model, sign_mode=sign_mode),
    )
    k0 = first_valid_row(P, Q, W, "run_estimator")
    if x0 is None:
        x0 = initial_state(model, P[k0], Q[k0], W[k0], attitude_error)
    r = run_from_row(fun, x0, P, Q, W, k0)
    states = r.pop("state_next")
    out = {"state": np.vstack([x0[None, :], states[:-1]]), "state_after": states, **r}
    n_fault = int(out["flags"][:, 0].sum())
    if n_fault:
        log.warning("run_estimator: %d samples with non-finite input (estimates held)", n_fault)
    n_sat = int(out["flags"][:, 1].sum())
    if n_sat:
        log.warning(
            "run_estimator: torque estimate saturated (|e| >= %.3g) on %d samples",
            model.config.saturation_fraction,
            n_sat,
        )
    return out
