"""Baseline wrench and velocity estimators, run on the same logs as the observers (same measurements, seeds).

* :func:`numerical_differentiation` — causal filtered numerical differentiation (the "direct subtraction" that
  Section 3.1 calls very poor): backward differences of the pose, ``f_env = m a - f_applied - m g`` and
  ``tau_env = dh/dt - tau_applied`` (``h = J_I omega``), low-passed by a causal Butterworth filter
  (``scipy.signal``; the thesis's online filter is 5th order at 42.5 Hz, Section 2.5.4).
* :func:`momentum_observer` — the generalized-momentum observer of De Luca and Mattone (2003),
  ``r = K (p(t) - p(0) - int (u + r) dt)`` with ``p = m v_c`` and ``p = h = J_I omega`` (rigid body:
  no Coriolis term in the inertial momentum), fed either the differentiated velocity or, as an upper
  bound, the true velocity from the log. ``r' = K (w_env - r)``: a first-order low-pass of the true wrench.
* :func:`kalman_filter` — a Kalman filter with a random-walk wrench state: linear per axis
  ``(x, v, f)``, and an error-state extended filter ``(dtheta, h, tau)`` for the attitude (CasADi Jacobian
  of the CF4 prediction). The random-walk intensity is set from a target bandwidth ``w_b`` and the
  measurement noise: ``q = w_b^6 m^2 r`` (the stable roots of ``1 + (q/r) G(s) G(-s)`` for
  ``G = 1/(m s^3)``), likewise with the mean principal inertia for the attitude.

Timing (the rig convention): the pose at ``t_k`` and wrench row ``k`` held over ``[t_k, t_(k+1))``. A
backward difference at row ``k`` is the velocity at ``t_(k-1/2)``; the second difference is the acceleration
at ``t_(k-1)``, paired with the mean of wrench rows ``k-2`` and ``k-1``. All baselines are causal: row ``k``
uses data up to ``t_k`` only. Outputs: ``wrench_est`` (N, 6; body frame, about the origin), ``velocity``
(N, 3; origin, inertial) and ``omega_body`` (N, 3) where the method provides them.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from workbench.core.model_files import ModelFileError, get_float, get_int, read_toml, require_keys
from workbench.core.units import GRAVITY
from workbench.estimation.observers import _cf4
from workbench.model.quaternion import (
    batch_conjugate,
    batch_exp,
    batch_log,
    batch_multiply,
    batch_rotation_matrices,
    batch_sign_continuous,
    quat_conjugate,
    quat_exp,
    quat_multiply,
    rotation_matrix,
)
from workbench.model.rigid_body import FlotorParams, inv3

__all__ = [
    "BaselineConfig",
    "kalman_filter",
    "load_baseline_config",
    "momentum_observer",
    "numerical_differentiation",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BaselineConfig:
    """Baseline settings (``[baselines]`` of ``models/observers.toml``).

    Attributes
    ----------
    diff_cutoff_hz : float
        Butterworth cutoff, Hz.
    diff_order : int
        Butterworth order.
    momentum_gain_1_s : float
        Generalized-momentum observer gain K, 1/s.
    kalman_bandwidth_rad_s : float
        Target bandwidth of the Kalman filters, rad/s.
    rate_hz : float
        Sample rate, Hz.
    gravity_m_s2 : float
        Gravity magnitude (inertial -z), m/s^2.
    """

    diff_cutoff_hz: float = 42.5
    diff_order: int = 5
    momentum_gain_1_s: float = 200.0
    kalman_bandwidth_rad_s: float = 224.0
    rate_hz: float = 500.0
    gravity_m_s2: float = GRAVITY

    def __post_init__(self) -> None:
        for name in ("diff_cutoff_hz", "momentum_gain_1_s", "kalman_bandwidth_rad_s", "rate_hz"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"BaselineConfig: {name} must be > 0, got {v!r}")
        if not self.diff_cutoff_hz < self.rate_hz / 2:
            raise ValueError(f"BaselineConfig: diff_cutoff_hz must be below Nyquist ({self.rate_hz / 2} Hz)")
        if not (isinstance(self.diff_order, int) and self.diff_order >= 1):
            raise ValueError(f"BaselineConfig: diff_order must be an integer >= 1, got {self.diff_order!r}")

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz


def load_baseline_config(path: str | Path) -> BaselineConfig:
    """Read ``[baselines]`` (and ``rate_hz``, ``gravity_m_s2`` from ``[options]``) of ``observers.toml``."""
    doc = read_toml(path)
    b = doc.get("baselines", {})
    require_keys(
        b,
        path=path,
        name="baselines",
        required=(),
        optional=("diff_cutoff_hz", "diff_order", "momentum_gain_1_s", "kalman_bandwidth_rad_s"),
    )
    o = doc.get("options", {})
    try:
        return BaselineConfig(
            diff_cutoff_hz=get_float(
                b, "diff_cutoff_hz", path=path, name="baselines", default=42.5, positive=True
            ),
            diff_order=get_int(b, "diff_order", path=path, name="baselines", default=5, minimum=1),
            momentum_gain_1_s=get_float(
                b, "momentum_gain_1_s", path=path, name="baselines", default=200.0, positive=True
            ),
            kalman_bandwidth_rad_s=get_float(
                b, "kalman_bandwidth_rad_s", path=path, name="baselines", default=224.0, positive=True
            ),
            rate_hz=get_float(o, "rate_hz", path=path, name="options", default=500.0, positive=True),
            gravity_m_s2=get_float(o, "gravity_m_s2", path=path, name="options", default=GRAVITY),
        )
    except ValueError as exc:  # a cross-field check of BaselineConfig (e.g. cutoff above Nyquist)
        raise ModelFileError(f"{path}: [baselines] {exc}") from None


# ------------------------------------------------------------------------------------------------ helpers


def _log_arrays(signals: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    for key in ("position_measured", "attitude_measured", "wrench_applied"):
        if key not in signals:
            raise KeyError(f"baselines: the log has no signal {key!r}")
    P = np.asarray(signals["position_measured"], dtype=float)
    Q = np.asarray(signals["attitude_measured"], dtype=float)
    W = np.asarray(signals["wrench_applied"], dtype=float)
    n = P.shape[0]
    if P.shape != (n, 3) or Q.shape != (n, 4) or W.shape != (n, 6):
        raise ValueError(f"baselines: expected (N,3), (N,4), (N,6), got {P.shape}, {Q.shape}, {W.shape}")
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(Q)) and np.all(np.isfinite(W))):
        raise ValueError("baselines: the log has non-finite samples (the baselines do not hold estimates)")
    # Sign continuity of the measured quaternion (q and -q are the same attitude).
    return P, batch_sign_continuous(Q), W


def _body_wrench_to_com_inertial(
    W: np.ndarray, Rs: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Applied force and torque about the centre of mass, both inertial."""
    f_b = W[:, 0:3]
    t_c = W[:, 3:6] - np.cross(c, f_b)
    return np.einsum("kij,kj->ki", Rs, f_b), np.einsum("kij,kj->ki", Rs, t_c)


def _to_origin_body(f_I: np.ndarray, t_I: np.ndarray, Rs: np.ndarray, c: np.ndarray) -> np.ndarray:
    f_b = np.einsum("kji,kj->ki", Rs, f_I)
    t_b = np.einsum("kji,kj->ki", Rs, t_I) + np.cross(c, f_b)
    return np.hstack([f_b, t_b])


def _lowpass(x: np.ndarray, cfg: BaselineConfig) -> np.ndarray:
    import scipy.signal  # on use: ~2 s of CPU to import

    sos = scipy.signal.butter(cfg.diff_order, cfg.diff_cutoff_hz, fs=cfg.rate_hz, output="sos")
    zi = scipy.signal.sosfilt_zi(sos)
    out = np.empty_like(x)
    for j in range(x.shape[1]):
        out[:, j], _ = scipy.signal.sosfilt(sos, x[:, j], zi=zi * x[0, j])
    return out


def _inertial_inertia(Rs: np.ndarray, Jc: np.ndarray) -> np.ndarray:
    return np.einsum("kij,jl,kml->kim", Rs, Jc, Rs)


def _differences(P: np.ndarray, Q: np.ndarray, flotor: FlotorParams, dt: float) -> dict[str, np.ndarray]:
    """Backward differences: COM velocity and inertial angular velocity at t_(k-1/2) (row 0: zero)."""
    Rs = batch_rotation_matrices(Q)
    pc = P + np.einsum("kij,j->ki", Rs, flotor.com)
    v = np.zeros_like(pc)
    v[1:] = np.diff(pc, axis=0) / dt
    w = np.zeros((P.shape[0], 3))
    q_mid = Q.copy()
    phi = batch_log(batch_multiply(Q[1:], batch_conjugate(Q[:-1])))
    w[1:] = phi / dt
    q_mid[1:] = batch_multiply(batch_exp(0.5 * phi), Q[:-1])
    return {"v_com": v, "omega": w, "q_mid": q_mid, "R": Rs}


def _mean_prev_two(x: np.ndarray) -> np.ndarray:
    """Row k: mean of rows k-2 and k-1 (the wrench over [t_(k-2), t_k)); early rows use what exists."""
    out = np.zeros_like(x)
    out[1] = x[0]
    out[2:] = 0.5 * (x[:-2] + x[1:-1])
    return out


# ------------------------------------------------------------------------------ numerical differentiation


def numerical_differentiation(
    signals: Mapping[str, np.ndarray], flotor: FlotorParams, cfg: BaselineConfig
) -> dict[str, np.ndarray]:
    """Causal filtered numerical differentiation of the measured pose (see the module docstring)."""
    P, Q, W = _log_arrays(signals)
    dt = cfg.dt
    d = _differences(P, Q, flotor, dt)
    Rs = d["R"]
    f_app, t_app = _body_wrench_to_com_inertial(W, Rs, flotor.com)
    g = np.array([0.0, 0.0, -cfg.gravity_m_s2])
    a = np.zeros_like(d["v_com"])
    a[2:] = np.diff(d["v_com"][1:], axis=0) / dt
    f_raw = flotor.mass * a - _mean_prev_two(f_app) - flotor.mass * g
    J_mid = _inertial_inertia(batch_rotation_matrices(d["q_mid"]), flotor.inertia_com)
    h = np.einsum("kij,kj->ki", J_mid, d["omega"])
    hdot = np.zeros_like(h)
    hdot[2:] = np.diff(h[1:], axis=0) / dt
    t_raw = hdot - _mean_prev_two(t_app)
    f_raw[:2] = 0.0
    t_raw[:2] = 0.0
    f_est = _lowpass(f_raw, cfg)
    t_est = _lowpass(t_raw, cfg)
    v_com = _lowpass(d["v_com"], cfg)
    w_I = _lowpass(d["omega"], cfg)
    v_o = v_com - np.cross(w_I, np.einsum("kij,j->ki", Rs, flotor.com))
    return {
        "wrench_est": _to_origin_body(f_est, t_est, Rs, flotor.com),
        "velocity": v_o,
        "omega_body": np.einsum("kji,kj->ki", Rs, w_I),
        "velocity_raw": d["v_com"],
    }


# ---------------------------------------------------------------------------- generalized momentum observer


def momentum_observer(
    signals: Mapping[str, np.ndarray],
    flotor: FlotorParams,
    cfg: BaselineConfig,
    velocity: str = "differentiated",
) -> dict[str, np.ndarray]:
    """De Luca-Mattone generalized-momentum observer for the rigid body, translational and rotational.

    Parameters
    ----------
    velocity : {"differentiated", "true"}
        ``"differentiated"``: the backward-difference velocity (at ``t_(k-1/2)``; the integral is aligned to
        the same half sample); ``"true"``: the log's true ``velocity`` and ``omega_body`` at ``t_k`` (an upper
        bound on what the method can do; not available on a rig).
    """
    P, Q, W = _log_arrays(signals)
    n = P.shape[0]
    dt = cfg.dt
    K = cfg.momentum_gain_1_s
    g = np.array([0.0, 0.0, -cfg.gravity_m_s2])
    Rs = batch_rotation_matrices(Q)
    f_app, t_app = _body_wrench_to_com_inertial(W, Rs, flotor.com)
    u_f = f_app + flotor.mass * g
    if velocity == "true":
        for key in ("velocity", "omega_body", "attitude"):
            if key not in signals:
                raise KeyError(f"momentum_observer(velocity='true'): the log has no signal {key!r}")
        R_true = batch_rotation_matrices(np.asarray(signals["attitude"], dtype=float))
        w_I = np.einsum("kij,kj->ki", R_true, np.asarray(signals["omega_body"], dtype=float))
        v_c = np.asarray(signals["velocity"], dtype=float) + np.cross(
            w_I, np.einsum("kij,j->ki", R_true, flotor.com)
        )
        J_I = _inertial_inertia(R_true, flotor.inertia_com)
        u_f_int, u_t_int = u_f, t_app  # row j acts over [t_j, t_(j+1)); momentum sampled at t_k
    elif velocity == "differentiated":
        d = _differences(P, Q, flotor, dt)
        v_c, w_I = d["v_com"], d["omega"]
        J_I = _inertial_inertia(batch_rotation_matrices(d["q_mid"]), flotor.inertia_com)
        # momentum at t_(k-1/2): the interval [t_(j-1/2), t_(j+1/2)) sees half of rows j-1 and j.
        u_f_int = 0.5 * (u_f + np.vstack([u_f[:1], u_f[:-1]]))
        u_t_int = 0.5 * (t_app + np.vstack([t_app[:1], t_app[:-1]]))
        u_f_int = np.vstack([u_f_int[1:], u_f_int[-1:]])
        u_t_int = np.vstack([u_t_int[1:], u_t_int[-1:]])
    else:
        raise ValueError(f"momentum_observer: velocity must be 'differentiated' or 'true', got {velocity!r}")
    p_lin = flotor.mass * v_c
    p_ang = np.einsum("kij,kj->ki", J_I, w_I)
    k0 = 1 if velocity == "differentiated" else 0
    r_f = np.zeros((n, 3))
    r_t = np.zeros((n, 3))
    i_f = np.zeros(3)
    i_t = np.zeros(3)
    for k in range(k0, n):
        r_f[k] = K * (p_lin[k] - p_lin[k0] - i_f)
        r_t[k] = K * (p_ang[k] - p_ang[k0] - i_t)
        i_f = i_f + (u_f_int[k] + r_f[k]) * dt
        i_t = i_t + (u_t_int[k] + r_t[k]) * dt
    return {"wrench_est": _to_origin_body(r_f, r_t, Rs, flotor.com)}


# ------------------------------------------------------------------------------------------------ Kalman


def _van_loan(A: np.ndarray, G: np.ndarray, Qc: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = G @ Qc @ G.T
    M[n:, n:] = A.T
    E = scipy.linalg.expm(M * dt)
    Phi = E[n:, n:].T
    return Phi, Phi @ E[:n, n:]


def _measurement_variance(signals: Mapping[str, np.ndarray], key: str, default: float) -> float:
    v = signals.get(key)
    return float(v) if v is not None else default


def _ekf_predict_function(flotor: FlotorParams, dt: float, substeps: int) -> ca.Function:
    """CasADi: nominal prediction of (q, h, tau) and the Jacobian of the error-state propagation."""
    q, h, tau, tau_app = ca.SX.sym("q", 4), ca.SX.sym("h", 3), ca.SX.sym("tau", 3), ca.SX.sym("tau_app", 3)
    dx = ca.SX.sym("dx", 9)
    Jc = ca.DM(flotor.inertia_com)

    def step(q0: Any, h0: Any, t0: Any) -> tuple[Any, Any]:
        def rhs(_t: Any, qq: Any, hh: Any) -> tuple[Any, Any]:
            R = rotation_matrix(qq)
            return ca.mtimes(inv3(ca.mtimes(ca.mtimes(R, Jc), R.T)), hh), tau_app + t0

        qq, hh = q0, h0
        for _ in range(substeps):
            qq, hh = _cf4(qq, hh, rhs, dt / substeps)
        return qq, hh

    qn, hn = step(q, h, tau)
    qp, hp = step(quat_multiply(quat_exp(dx[0:3]), q), h + dx[3:6], tau + dx[6:9])
    dq = quat_multiply(qp, quat_conjugate(qn))
    # small-angle error map (2 * vector part, sign-fixed): exact to first order, smooth at 0
    dtheta = 2 * dq[1:4] * ca.sign(dq[0] + 1e-300)
    err_next = ca.vertcat(dtheta, hp - hn, dx[6:9])
    F = ca.substitute(ca.jacobian(err_next, dx), dx, ca.DM.zeros(9))
    return ca.Function(
        "ekf_predict",
        [q, h, tau, tau_app],
        [qn, hn, F],
        ["q", "h", "tau", "tau_app"],
        ["q_next", "h_next", "F"],
    )


def kalman_filter(
    signals: Mapping[str, np.ndarray],
    flotor: FlotorParams,
    cfg: BaselineConfig,
    position_noise_m: float,
    attitude_noise_rad: float,
) -> dict[str, np.ndarray]:
    """Kalman filters with random-walk wrench states (linear per axis; error-state EKF for the attitude).

    Parameters
    ----------
    position_noise_m, attitude_noise_rad : float
        Measurement noise standard deviations (the simulator's sensor model); a floor of 1e-9 keeps the
        filters defined when noise is switched off.
    """
    P, Q, W = _log_arrays(signals)
    n = P.shape[0]
    dt = cfg.dt
    m = flotor.mass
    g = np.array([0.0, 0.0, -cfg.gravity_m_s2])
    Rs = batch_rotation_matrices(Q)
    f_app, t_app = _body_wrench_to_com_inertial(W, Rs, flotor.com)
    u = f_app + m * g
    pc = P + np.einsum("kij,j->ki", Rs, flotor.com)
    wb = cfg.kalman_bandwidth_rad_s
    # ---- linear: per axis (x, v, f); one covariance serves all three axes (same model and noise)
    r_x = max(position_noise_m, 1e-9) ** 2
    q_f = wb**6 * m**2 * r_x * dt
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0 / m], [0.0, 0.0, 0.0]])
    G = np.array([[0.0], [0.0], [1.0]])
    Phi, Qd = _van_loan(A, G, np.array([[q_f]]), dt)
    M = np.zeros((6, 6))
    M[:3, :3] = A
    M[:3, 3:4] = np.array([[0.0], [1.0 / m], [0.0]])
    Bd = scipy.linalg.expm(M * dt)[:3, 3:4]
    H = np.array([[1.0, 0.0, 0.0]])
    X = np.vstack([pc[0], np.zeros(3), np.zeros(3)])  # (3 states, 3 axes)
    Pcov = np.diag([r_x, (1e-2) ** 2, 1.0])
    v_est = np.zeros((n, 3))
    f_est = np.zeros((n, 3))
    for k in range(n):
        S = (H @ Pcov @ H.T).item() + r_x
        Kg = (Pcov @ H.T) / S
        X = X + Kg @ (pc[k][None, :] - H @ X)
        IKH = np.eye(3) - Kg @ H
        Pcov = IKH @ Pcov @ IKH.T + r_x * Kg @ Kg.T
        v_est[k], f_est[k] = X[1], X[2]
        X = Phi @ X + Bd @ u[k][None, :]
        Pcov = Phi @ Pcov @ Phi.T + Qd
    # ---- attitude: error-state EKF on (dtheta, h, tau), inertial
    r_th = max(attitude_noise_rad, 1e-9) ** 2
    j = float(np.mean(np.linalg.eigvalsh(flotor.inertia_com)))
    q_t = wb**6 * j**2 * r_th * dt
    pred = _ekf_predict_function(flotor, dt, substeps=2)
    Qa = np.zeros((9, 9))
    A9 = np.zeros((9, 9))
    A9[0:3, 3:6] = np.eye(3) / j
    A9[3:6, 6:9] = np.eye(3)
    G9 = np.zeros((9, 3))
    G9[6:9, :] = np.eye(3)
    _, Qa = _van_loan(A9, G9, q_t * np.eye(3), dt)
    Ha = np.hstack([np.eye(3), np.zeros((3, 6))])
    qn = Q[0].copy()
    hn = np.zeros(3)
    tn = np.zeros(3)
    Pa = np.diag([r_th] * 3 + [(1e-4) ** 2] * 3 + [1e-2] * 3)
    t_est = np.zeros((n, 3))
    w_est = np.zeros((n, 3))
    eye9 = np.eye(9)
    Jc = flotor.inertia_com  # a computed property: hoisted out of the loop
    for k in range(n):
        z = batch_log(batch_multiply(Q[k], batch_conjugate(qn)))
        S3 = Ha @ Pa @ Ha.T + r_th * np.eye(3)
        Kg9 = np.linalg.solve(S3.T, Ha @ Pa.T).T
        dx = Kg9 @ z
        qn = batch_multiply(batch_exp(dx[0:3]), qn)
        qn /= np.linalg.norm(qn)
        hn = hn + dx[3:6]
        tn = tn + dx[6:9]
        IKH9 = eye9 - Kg9 @ Ha
        Pa = IKH9 @ Pa @ IKH9.T + r_th * Kg9 @ Kg9.T
        Rn = batch_rotation_matrices(qn)
        t_est[k] = tn
        w_est[k] = np.linalg.solve(Rn @ Jc @ Rn.T, hn)
        qn_d, hn_d, F = pred(qn, hn, tn, t_app[k])
        qn = np.asarray(qn_d).ravel()
        hn = np.asarray(hn_d).ravel()
        Pa = np.asarray(F) @ Pa @ np.asarray(F).T + Qa
    v_o = v_est - np.cross(w_est, np.einsum("kij,j->ki", Rs, flotor.com))
    return {
        "wrench_est": _to_origin_body(f_est, t_est, Rs, flotor.com),
        "velocity": v_o,
        "omega_body": np.einsum("kji,kj->ki", Rs, w_est),
    }
