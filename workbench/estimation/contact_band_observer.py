"""Contact-band observer: a steady-state Kalman design whose environment-wrench model is the contact's band.

Not in the thesis. The thesis's force estimator (3.22) treats the environment force as unknown and
unstructured, so its only defence against sensor noise is a lower bandwidth, and its velocity (uncorrected,
output-corrected (5.92) or input-corrected (5.2)) is either biased under contact or noisy. If the designer
knows the contact's band — a hand shaking the flotor produces wrenches below ``cutoff_hz`` with an RMS of
about ``force_rms_N`` — the wrench can be modelled as white noise through a low-pass shaping filter and
estimated together with the velocity. The velocity is then corrected by the observer's own wrench estimate
(the input correction of Section 5.2 folded into one observer), with gains that are optimal for that model.

**Model** (per inertial axis; the three axes decouple). Linear: ``x' = v``, ``v' = (f_applied + m g + f)/m``
with ``f = b + C_b w``: a constant part ``b' = force_walk n_b`` (a random walk, the integrator that makes a
constant wrench estimated without bias) and a band part ``w' = A_b w + B_b n``, ``(A_b, B_b, C_b)`` the
analog Butterworth low-pass of ``order`` and ``cutoff_hz`` (``scipy.signal.butter``) scaled so that it has
RMS ``force_rms_N``; the measurement is the centre-of-mass position with the sensor's white noise
``position_noise_m``. The shaping states ``(b, w)`` together are called ``w`` below, ``f = C_f w``.
Angular: the same model in angular-velocity coordinates with unit inertia — attitude error ``theta``
(rotation vector, rad), ``omega``, and the angular acceleration ``J^-1 tau`` (band RMS
``torque_rms_N_m / lambda_min(J_c)``, walk ``torque_walk_N_m_per_sqrt_s / lambda_min(J_c)``) — measured with
``attitude_noise_rad``.

**Gains**: the steady-state Kalman gain of the exact zero-order-hold discretisation at the sample rate
(``scipy.linalg.solve_discrete_are``; process noise by Van Loan's method).

**Realisation** (:func:`build_contact_band_update`, one 500 Hz update as a named casadi Function):

* linear, per axis: predict ``z <- Ad z + Bd f_prev`` (exact for the held applied force), correct
  ``z <- z + K (p_c - z_x)``;
* attitude: the observer's inertial angular momentum ``h_hat`` (so ``h' = tau`` holds exactly, with no
  gyroscopic term) and torque-model states ``w_tau`` (N m, inertial); prediction integrates
  ``q_hat' = 1/2 (0, J_I(q_hat)^-1 h_hat) (x) q_hat`` on the unit sphere (CF4, as the torque estimator),
  ``h_hat' = tau_applied + C_f w_tau`` (RK4 weights) and ``w_tau' = A_f w_tau`` (exact); the correction uses
  ``theta = log(q (x) conj(q_hat))`` (inertial, the shorter rotation) as a multiplicative update:
  ``q_hat <- exp(K_theta theta) (x) q_hat``, ``h_hat <- h_hat + J_I K_omega theta``,
  ``w_tau <- w_tau + J_I K_w theta``.

Bad input: a non-finite measurement or wrench raises the ``fault`` flag; the update then skips the correction
(the prediction runs on the last valid applied wrench), so NaN never enters the state.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from workbench.core.model_files import ModelFileError, get_float, get_int, read_toml, require_keys
from workbench.core.units import GRAVITY
from workbench.estimation.observers import (
    _cf4,
    all_finite,
    cached_function,
    first_valid_row,
    log_inputs,
    run_from_row,
    select,
    valid_attitude,
)
from workbench.model.quaternion import quat_conjugate, quat_exp, quat_log, quat_multiply, rotation_matrix
from workbench.model.rigid_body import FlotorParams, inv3
from workbench.model.sensor import SensorModel

__all__ = [
    "AxisDesign",
    "ContactBandConfig",
    "ContactBandDesign",
    "band_model",
    "build_contact_band_update",
    "contact_band_gains",
    "contact_band_state",
    "design_axis",
    "design_contact_band",
    "load_contact_band_config",
    "run_contact_band",
]

#: Largest shaping-filter order accepted (higher orders make the discrete Riccati equation ill-conditioned).
MAX_ORDER = 6


@dataclass(frozen=True)
class ContactBandConfig:
    """The designer's knowledge of the contact: a band below ``cutoff_hz`` (Hz) of Butterworth ``order``, with
    RMS ``force_rms_N`` (N, per axis) and ``torque_rms_N_m`` (N m, per axis), plus a constant part that walks
    at ``force_walk_N_per_sqrt_s`` and ``torque_walk_N_m_per_sqrt_s`` (random-walk intensities; the integrator
    that makes constant wrenches estimated without bias; 0 leaves it out). Build with :meth:`create`."""

    order: int
    cutoff_hz: float
    force_rms_N: float
    torque_rms_N_m: float
    force_walk_N_per_sqrt_s: float = 0.0
    torque_walk_N_m_per_sqrt_s: float = 0.0
    substeps: int = 2
    rate_hz: float = 500.0
    gravity_m_s2: float = GRAVITY

    @classmethod
    def create(
        cls,
        order: int,
        cutoff_hz: float,
        force_rms_N: float,
        torque_rms_N_m: float,
        force_walk_N_per_sqrt_s: float = 0.0,
        torque_walk_N_m_per_sqrt_s: float = 0.0,
        substeps: int = 2,
        rate_hz: float = 500.0,
        gravity_m_s2: float = GRAVITY,
        source: str = "ContactBandConfig",
    ) -> ContactBandConfig:
        if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= MAX_ORDER:
            raise ValueError(f"{source}: order must be an integer in 1..{MAX_ORDER}, got {order!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ValueError(f"{source}: substeps must be an integer >= 1, got {substeps!r}")
        for name, v in (
            ("cutoff_hz", cutoff_hz),
            ("force_rms_N", force_rms_N),
            ("torque_rms_N_m", torque_rms_N_m),
            ("rate_hz", rate_hz),
        ):
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v <= 0:
                raise ValueError(f"{source}: {name} must be a finite number > 0, got {v!r}")
        for name, v in (
            ("force_walk_N_per_sqrt_s", force_walk_N_per_sqrt_s),
            ("torque_walk_N_m_per_sqrt_s", torque_walk_N_m_per_sqrt_s),
        ):
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v < 0:
                raise ValueError(f"{source}: {name} must be a finite number >= 0, got {v!r}")
        if not cutoff_hz < rate_hz / 2:
            raise ValueError(f"{source}: cutoff_hz must be below the Nyquist rate {rate_hz / 2} Hz")
        return cls(
            int(order),
            float(cutoff_hz),
            float(force_rms_N),
            float(torque_rms_N_m),
            float(force_walk_N_per_sqrt_s),
            float(torque_walk_N_m_per_sqrt_s),
            int(substeps),
            float(rate_hz),
            float(gravity_m_s2),
        )

    @property
    def dt(self) -> float:
        """Sample period, s."""
        return 1.0 / self.rate_hz


def load_contact_band_config(path: str | Path, table: str = "contact_band") -> ContactBandConfig:
    """Read the ``[contact_band]`` table of ``models/observers.toml`` (sample rate and substeps from
    ``[options]``)."""
    doc = read_toml(path)
    if table not in doc:
        raise ModelFileError(f"{path}: missing table [{table}]")
    t = doc[table]
    require_keys(
        t,
        path=path,
        name=table,
        required=("order", "cutoff_hz", "force_rms_N", "torque_rms_N_m"),
        optional=("source", "force_walk_N_per_sqrt_s", "torque_walk_N_m_per_sqrt_s"),
    )
    o = doc.get("options", {})
    if not isinstance(o, dict):
        raise ModelFileError(f"{path}: [options] must be a table, got {type(o).__name__}")
    substeps = get_int(o, "substeps", path=path, name="options", default=2, minimum=1)
    rate_hz = get_float(o, "rate_hz", path=path, name="options", default=500.0, positive=True)
    gravity = get_float(o, "gravity_m_s2", path=path, name="options", default=GRAVITY)
    try:
        return ContactBandConfig.create(
            get_int(t, "order", path=path, name=table, minimum=1),
            get_float(t, "cutoff_hz", path=path, name=table, positive=True),
            get_float(t, "force_rms_N", path=path, name=table, positive=True),
            get_float(t, "torque_rms_N_m", path=path, name=table, positive=True),
            force_walk_N_per_sqrt_s=get_float(
                t, "force_walk_N_per_sqrt_s", path=path, name=table, default=0.0, nonnegative=True
            ),
            torque_walk_N_m_per_sqrt_s=get_float(
                t, "torque_walk_N_m_per_sqrt_s", path=path, name=table, default=0.0, nonnegative=True
            ),
            substeps=substeps,
            rate_hz=rate_hz,
            gravity_m_s2=gravity,
            source=f"{path}: [{table}]",
        )
    except ValueError as exc:
        msg = str(exc)
        raise ModelFileError(msg if str(path) in msg else f"{path}: [{table}] {msg}") from None


def band_model(order: int, cutoff_hz: float, rms: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Shaping filter of the contact band: ``(A, B, C, intensity)``.

    ``w' = A w + B n`` with white ``n`` of intensity ``intensity`` (units^2 s) gives ``C w`` of RMS ``rms``
    (stationary), ``(A, B, C)`` the analog Butterworth low-pass of ``order`` at ``cutoff_hz`` (Hz).
    """
    import scipy.signal  # on use: ~2 s of CPU to import

    b, a = scipy.signal.butter(order, 2 * np.pi * cutoff_hz, analog=True)
    A, B, C, _ = scipy.signal.tf2ss(b, a)
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    var = float((C @ P @ C.T).item())
    return A, B, C, rms**2 / var


@dataclass(frozen=True)
class AxisDesign:
    """One axis of the design: state ``(position, velocity, shaping states)``; exact ZOH ``Ad``, ``Bd`` (input
    per unit inertia), Kalman gain ``K`` (filter form: ``z <- z + K (y - z_x)`` after the prediction), shaping
    output row ``C_f`` (over the whole state), shaping ``A_f``, process-noise covariance ``Qd`` of one
    sample, measurement variance ``Rn``; ``predicted_std`` = steady-state a-posteriori standard deviations of
    the model (units of the state)."""

    Ad: np.ndarray
    Bd: np.ndarray
    K: np.ndarray
    C_f: np.ndarray
    A_f: np.ndarray
    Qd: np.ndarray
    Rn: float
    predicted_std: np.ndarray

    @property
    def n(self) -> int:
        """State size."""
        return int(self.Ad.shape[0])


def design_axis(
    inertia: float, order: int, cutoff_hz: float, rms: float, noise: float, dt: float, walk: float = 0.0
) -> AxisDesign:
    """Steady-state Kalman design of one axis: ``x' = v``, ``v' = (u + C_f w)/inertia``, shaping ``w``.

    ``rms`` is of the band part of the disturbance (force, in the units of ``u``); ``walk`` (units of ``u``
    per sqrt(s)) the random-walk intensity of a constant part ``b`` (``b' = walk n``; its state is the first
    shaping state and makes constant disturbances estimated without bias; 0: no such state); ``noise`` the
    measurement's 1-sigma white noise (units of ``x``), ``dt`` the sample period (s).
    """
    if not (np.isfinite(noise) and noise > 0):
        raise ValueError(
            f"design_axis: measurement noise must be > 0 (a Kalman gain needs it), got {noise!r}"
        )
    if not (np.isfinite(walk) and walk >= 0):
        raise ValueError(f"design_axis: walk must be >= 0, got {walk!r}")
    Ab, Bb, Cb, qb = band_model(order, cutoff_hz, rms)
    if walk > 0:
        Af = scipy.linalg.block_diag(np.zeros((1, 1)), Ab)
        Bf = scipy.linalg.block_diag(np.ones((1, 1)), Bb)
        Cf = np.hstack([np.ones((1, 1)), Cb])
        Qn = np.diag([walk**2, qb])
    else:
        Af, Bf, Cf, Qn = Ab, Bb, Cb, np.array([[qb]])
    nf = Af.shape[0]
    n = 2 + nf
    A = np.zeros((n, n))
    A[0, 1] = 1.0
    A[1, 2:] = Cf[0] / inertia
    A[2:, 2:] = Af
    B = np.zeros((n, 1))
    B[1, 0] = 1.0 / inertia
    G = np.zeros((n, Bf.shape[1]))
    G[2:, :] = Bf
    M = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, n + 1))]]) * dt)
    Ad, Bd = M[:n, :n], M[:n, n:]
    V = scipy.linalg.expm(np.block([[-A, G @ Qn @ G.T], [np.zeros((n, n)), A.T]]) * dt)
    Qd = V[n:, n:].T @ V[:n, n:]
    Qd = 0.5 * (Qd + Qd.T)
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    Rn = np.array([[noise**2]])
    P = scipy.linalg.solve_discrete_are(Ad.T, C.T, Qd, Rn)
    S = float((C @ P @ C.T + Rn).item())
    K = (P @ C.T / S)[:, 0]
    P_post = P - np.outer(K, K) * S
    A_cl = (np.eye(n) - np.outer(K, C[0])) @ Ad
    if not np.all(np.abs(np.linalg.eigvals(A_cl)) < 1):
        raise ValueError("design_axis: the steady-state Kalman filter is not stable (ill-conditioned design)")
    Cfo = np.zeros(n)
    Cfo[2:] = Cf[0]
    return AxisDesign(Ad, Bd[:, 0], K, Cfo, Af, Qd, noise**2, np.sqrt(np.clip(np.diag(P_post), 0, None)))


@dataclass(frozen=True)
class ContactBandDesign:
    """The designed observer: body model, configuration, linear and angular axis designs."""

    flotor: FlotorParams
    config: ContactBandConfig
    linear: AxisDesign
    angular: AxisDesign
    position_noise_m: float
    attitude_noise_rad: float


def design_contact_band(
    flotor: FlotorParams, config: ContactBandConfig, sensor: SensorModel
) -> ContactBandDesign:
    """Kalman gains for ``flotor`` and the sensor's white noise (quantisation, if any, is added as
    ``quantum^2 / 12``); angular design in unit-inertia coordinates with the angular-acceleration RMS
    ``torque_rms_N_m / lambda_min(J_c)`` (and walk ``torque_walk_N_m_per_sqrt_s / lambda_min(J_c)``)."""
    sig_p = float(np.hypot(sensor.position_noise_m, sensor.position_quantum_m / np.sqrt(12)))
    sig_a = float(np.hypot(sensor.attitude_noise_rad, sensor.attitude_quantum_rad / np.sqrt(12)))
    c = config
    lin = design_axis(
        flotor.mass, c.order, c.cutoff_hz, c.force_rms_N, sig_p, c.dt, c.force_walk_N_per_sqrt_s
    )
    lam = float(np.linalg.eigvalsh(flotor.inertia_com)[0])
    ang = design_axis(
        1.0, c.order, c.cutoff_hz, c.torque_rms_N_m / lam, sig_a, c.dt, c.torque_walk_N_m_per_sqrt_s / lam
    )
    return ContactBandDesign(flotor, config, lin, ang, sig_p, sig_a)


def _layout(d: ContactBandDesign) -> tuple[tuple[str, int], ...]:
    nl, nf = d.linear.n, d.angular.n - 2
    return (
        ("z", 3 * nl),  # per axis (x, v, shaping), axis-major
        ("force_prev", 3),  # applied force + m g, inertial, N
        ("q_hat", 4),
        ("h_hat", 3),  # inertial angular momentum about the centre of mass, N m s
        ("w_tau", 3 * nf),  # torque shaping states, inertial, N m (state-major: w_tau[j] is a 3-vector)
        ("torque_prev", 3),  # applied torque about the centre of mass, inertial, N m
        ("q_last", 4),  # last valid measured attitude
    )


def _split(x: Any, layout: tuple[tuple[str, int], ...]) -> dict[str, Any]:
    out, i = {}, 0
    for name, n in layout:
        out[name] = x[i : i + n]
        i += n
    return out


def contact_band_state(
    design: ContactBandDesign, position: Any, attitude: Any, wrench: Any = None
) -> np.ndarray:
    """Initial state at a measurement, at rest, with zero wrench estimate (``wrench``: the previous interval's
    applied wrench, body frame about the origin; default zero)."""
    fl = design.flotor
    q = np.asarray(attitude, dtype=float)
    q = q / np.linalg.norm(q)
    R = np.asarray(rotation_matrix(q))
    pc = np.asarray(position, dtype=float) + R @ fl.com
    g = np.array([0.0, 0.0, -design.config.gravity_m_s2])
    wr = np.zeros(6) if wrench is None else np.asarray(wrench, dtype=float)
    f_prev = R @ wr[0:3] + fl.mass * g
    t_prev = R @ (wr[3:6] - np.cross(fl.com, wr[0:3]))
    nl, nf = design.linear.n, design.angular.n - 2
    z = np.zeros((3, nl))
    z[:, 0] = pc
    return np.concatenate([z.ravel(), f_prev, q, np.zeros(3), np.zeros(3 * nf), t_prev, q])


def contact_band_gains(design: ContactBandDesign) -> np.ndarray:
    """The design's Kalman gains as one vector: the linear axis's ``K`` (``design.linear.n``) then the
    angular axis's (``design.angular.n``), the order of the ``gains`` input of
    :func:`build_contact_band_update` with ``runtime_gains``."""
    return np.concatenate([design.linear.K, design.angular.K])


def build_contact_band_update(
    design: ContactBandDesign, name: str = "contact_band_update", runtime_gains: bool = False
) -> ca.Function:
    """One update of the contact-band observer as a named Function.

    ``(state, position, attitude, wrench) -> (state_next, wrench_est, velocity, omega_body, flags)``:
    ``position`` (3, m, origin, inertial), ``attitude`` (4), ``wrench`` (6, applied over ``[t_k, t_(k+1))``,
    body frame about the origin); ``wrench_est`` (6, N and N m, body frame about the origin); ``velocity``
    (3, m/s, origin, inertial); ``omega_body`` (3, rad/s, body coordinates); ``flags`` = (fault, 0, 1, 0) in
    the layout of :data:`workbench.estimation.observers.FLAG_NAMES` (no sign selection, no saturation here).

    ``runtime_gains``: the Kalman gains are a last input ``gains`` (:func:`contact_band_gains` order,
    ``design.linear.n + design.angular.n`` numbers; the linear gain is shared by the three axes, the angular
    one by the three rotation axes) instead of the design's numbers, e.g. to retune the observer at run time
    or to give it gains designed for another noise level. The prediction (``Ad``, ``Bd``, the shaping
    filter) stays the design's.
    """
    d = design
    fl, c = d.flotor, d.config
    layout = _layout(d)
    nl, nf = d.linear.n, d.angular.n - 2
    x = ca.SX.sym("state", sum(n for _, n in layout))
    p, q, w = ca.SX.sym("position", 3), ca.SX.sym("attitude", 4), ca.SX.sym("wrench", 6)
    st = _split(x, layout)
    ok = ca.logic_and(all_finite(p, q, w), valid_attitude(q))
    q_al = ca.if_else(ca.dot(q, st["q_last"]) < 0, -1, 1) * q
    q_m = select(ok, q_al / ca.norm_2(q_al + (1 - ok)), st["q_last"])
    R = rotation_matrix(q_m)
    com = ca.DM(fl.com)
    p_c = p + ca.mtimes(R, com)
    # linear: predict with the held force of the previous interval, then correct
    L = d.linear
    Aw = d.angular
    gains = ca.SX.sym("gains", L.n + Aw.n) if runtime_gains else ca.SX(ca.DM(contact_band_gains(d)))
    K, K_ang = gains[0 : L.n], gains[L.n :]
    Ad, Bd = ca.DM(L.Ad), ca.DM(L.Bd)
    z_next, f_est_I, v_c = [], [], []
    for i in range(3):
        zi = ca.mtimes(Ad, st["z"][i * nl : (i + 1) * nl]) + Bd * st["force_prev"][i]
        innov = select(ok, p_c[i] - zi[0], ca.DM.zeros(1))
        zi = zi + K * innov
        z_next.append(zi)
        f_est_I.append(ca.dot(ca.DM(L.C_f), zi))
        v_c.append(zi[1])
    f_est = ca.vertcat(*f_est_I)
    v_com = ca.vertcat(*v_c)
    g_vec = ca.DM([0.0, 0.0, -c.gravity_m_s2])
    f_next = select(ok, ca.mtimes(R, w[0:3]) + fl.mass * g_vec, st["force_prev"])
    # attitude: predict (CF4 on the sphere; torque states exact), then multiplicative correction
    Jc = ca.DM(fl.inertia_com)
    Cf = Aw.C_f[2:]
    wt0 = ca.reshape(st["w_tau"], 3, nf)  # column j = shaping state j (3-vector)
    h_sub = c.dt / c.substeps

    def w_tau_at(t: float) -> Any:
        return ca.mtimes(wt0, ca.DM(scipy.linalg.expm(Aw.A_f * t)).T)

    def rhs(t: Any, qh: Any, hh: Any) -> tuple[Any, Any]:
        Rh = rotation_matrix(qh)
        J_inv = inv3(ca.mtimes(ca.mtimes(Rh, Jc), Rh.T))
        # t is a number here (stage times are constants), so the torque states are evaluated exactly
        tau_env = ca.mtimes(w_tau_at(float(t)), ca.DM(Cf))
        return ca.mtimes(J_inv, hh), st["torque_prev"] + tau_env

    qh, hh = st["q_hat"], st["h_hat"]
    for k in range(c.substeps):
        qh, hh = _cf4(qh, hh, rhs, h_sub, t0=k * h_sub)
    wt = w_tau_at(c.dt)
    theta = select(ok, quat_log(quat_multiply(q_m, quat_conjugate(qh))), ca.DM.zeros(3))
    J_I = ca.mtimes(ca.mtimes(R, Jc), R.T)
    Jth = ca.mtimes(J_I, theta)
    qh = quat_multiply(quat_exp(K_ang[0] * theta), qh)
    qh = qh / ca.norm_2(qh)
    hh = hh + K_ang[1] * Jth
    wt = wt + ca.mtimes(Jth, K_ang[2:].T)
    tau_est_I = ca.mtimes(wt, ca.DM(Cf))
    tau_next = select(ok, ca.mtimes(R, w[3:6] - ca.cross(com, w[0:3])), st["torque_prev"])
    Rh = rotation_matrix(qh)
    omega_I = ca.mtimes(inv3(ca.mtimes(ca.mtimes(Rh, Jc), Rh.T)), hh)
    f_body = ca.mtimes(R.T, f_est)
    tau_body_c = ca.mtimes(R.T, tau_est_I)
    wrench_est = ca.vertcat(f_body, tau_body_c + ca.cross(com, f_body))
    velocity = v_com - ca.cross(omega_I, ca.mtimes(R, com))
    flags = ca.vertcat(1 - ok, 0, 1, 0)
    x_next = ca.vertcat(*z_next, f_next, qh, hh, ca.reshape(wt, 3 * nf, 1), tau_next, q_m)
    return ca.Function(
        name,
        [x, p, q, w, *([gains] if runtime_gains else [])],
        [x_next, wrench_est, velocity, ca.mtimes(R.T, omega_I), flags],
        ["state", "position", "attitude", "wrench", *(["gains"] if runtime_gains else [])],
        ["state_next", "wrench_est", "velocity", "omega_body", "flags"],
    )


def _design_key(d: ContactBandDesign) -> tuple[Any, ...]:
    arrays = (d.linear.Ad, d.linear.K, d.angular.Ad, d.angular.K, d.angular.A_f, d.linear.C_f, d.angular.C_f)
    return ("contact_band", d.flotor.theta.tobytes(), d.config, *(x.tobytes() for x in arrays))


def run_contact_band(signals: Mapping[str, np.ndarray], design: ContactBandDesign) -> dict[str, np.ndarray]:
    """Run the observer offline over a log (``position_measured``, ``attitude_measured``, ``wrench_applied``).

    Returns one row per sample: ``wrench_est`` (N, 6), ``velocity`` (N, 3), ``omega_body`` (N, 3), ``flags``
    (N, 4), ``state_after`` (N, state size).
    """
    P, Q, W = log_inputs(signals, "run_contact_band")
    fun = cached_function(_design_key(design), lambda: build_contact_band_update(design))
    k0 = first_valid_row(P, Q, W, "run_contact_band")
    out = run_from_row(fun, contact_band_state(design, P[k0], Q[k0], W[k0]), P, Q, W, k0)
    out["state_after"] = out.pop("state_next")
    return out
