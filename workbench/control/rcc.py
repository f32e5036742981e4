"""Remote-centre-of-compliance (RCC) control (thesis Chapter 6): the computed-torque law, derived.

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

**Gains.** ``Kp1, Kv1`` (1/s^2, 1/s) act per axis of the remote-centre frame, whose axes are the body axes at
the reference attitude (fixed in space, so (6.95) is linear in inertial coordinates); ``Kp2, Kv2`` act on
``b``. They are built from physical stiffnesses (:meth:`RCCGains.from_stiffness`): a force on the flotor
sees ``K_pos = m Kp1`` (N/m), a couple sees ``K_att = J_c Kp2`` (N m/rad for small angles, ``J_c`` the model
inertia about the centre of mass), and the damping follows a damping ratio per mode
(``Kv = 2 zeta sqrtm(Kp)``).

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

**Velocity sources** (:data:`VELOCITY_SOURCES`): ``true`` (the plant's velocities: the linear analysis,
and in simulation through the controller's ``plant_state`` input; never on a rig), ``differentiated``
(backward difference of the measured pose through a discrete Butterworth low-pass, ``scipy.signal``),
``observer`` (the uncorrected velocity observer of :mod:`workbench.estimation.observers`), ``output_corrected``
((5.92)/(5.93)) and ``input_corrected`` (the second observer of :mod:`workbench.estimation.corrected_observers`).
The observer is composed inside the controller step: the step first advances the observer over the last
interval with the measurement of ``t_(k-1)`` and ``wrench_prev`` (the wrench actually applied over
``[t_(k-1), t_k)``, including any excitation and delay), then reads its estimates at ``t_k``.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg
import scipy.signal

from workbench.core.model_files import (
    ModelFileError,
    get_bool,
    get_float,
    get_int,
    get_str,
    get_vector,
    read_toml,
    require_keys,
)
from workbench.core.units import CM, GRAVITY
from workbench.estimation.observers import (
    EstimatorConfig,
    EstimatorModel,
    all_finite,
    build_estimator_update,
    build_wrench_setter,
    load_observer_config,
    select,
    valid_attitude,
)
from workbench.estimation.observers import initial_state as observer_initial_state
from workbench.model.actuation import ActuationModel, load_actuation
from workbench.model.controller import PLANT_STATE_INPUT, STEP_INPUTS, STEP_OUTPUTS, ControllerModel
from workbench.model.plant import N_STATE, rk4_substep
from workbench.model.quaternion import (
    quat_conjugate,
    quat_exp,
    quat_log,
    quat_multiply,
    rotation_matrix,
    skew,
)
from workbench.model.rigid_body import FlotorParams, forward_dynamics, inverse_dynamics, load_flotor

__all__ = [
    "N_PARAMS",
    "VELOCITY_SOURCES",
    "ClosedLoopAnalysis",
    "DifferentiatorConfig",
    "RCCConfig",
    "RCCGains",
    "WrenchLimits",
    "analyse_closed_loop",
    "build_rcc_step",
    "check_config",
    "closed_loop_residual",
    "controller_from_table",
    "environment_forcing",
    "linearise_closed_loop",
    "load_control_config",
    "pack_params",
    "rcc_controller",
    "rcc_law",
    "remote_centre_kinematics",
]

log = logging.getLogger(__name__)

VELOCITY_SOURCES = ("true", "differentiated", "observer", "output_corrected", "input_corrected")
OBSERVER_SOURCES = ("observer", "output_corrected", "input_corrected")
#: Layout of the law parameters packed in one column: remote centre then the four 3x3 gains (column-major).
PARAM_LAYOUT = (("remote_centre", 3), ("kp1", 9), ("kv1", 9), ("kp2", 9), ("kv2", 9))
N_PARAMS = sum(n for _, n in PARAM_LAYOUT)
#: Controller flags: non-finite measurement (command held), coil current beyond its limit, |q_e0| < 0.1.
FLAG_NAMES = ("measurement_fault", "current_saturation", "attitude_singular")
#: |q_e0| below which the attitude law (which divides by q_e0) is flagged as near its singularity.
ATTITUDE_SINGULAR_Q0 = 0.1
#: Frequencies (log-spaced from 0.01 rad/s to Nyquist) at which the loop-at-a-time margins are evaluated.
MARGIN_GRID_POINTS = 1500
#: Relative residual at which the Newton search for the closed-loop equilibrium stops.
EQUILIBRIUM_TOL = 1e-10


# ----------------------------------------------------------------------------------------------- gains


def _matrix3(v: Any, name: str, source: str) -> np.ndarray:
    """A 3x3 matrix from 3 numbers (diagonal) or 3x3; finite."""
    a = np.asarray(v, dtype=float)
    if a.shape == (3,):
        a = np.diag(a)
    if a.shape != (3, 3) or not np.all(np.isfinite(a)):
        raise ValueError(f"{source}: {name} must be 3 finite numbers (diagonal) or a 3x3 matrix, got {v!r}")
    return a


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _check_second_order(kp: np.ndarray, kv: np.ndarray, what: str, source: str) -> None:
    """Reject gains for which ``x'' + Kv x' + Kp x = 0`` is not asymptotically stable."""
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-kp, -kv]])
    re = np.linalg.eigvals(A).real.max()
    if not re < 0:
        raise ValueError(
            f"{source}: {what} gains do not give a stable (6.95): largest real part of the poles {re:.4g} 1/s"
        )


@dataclass(frozen=True)
class RCCGains:
    """Gains of the linear closed loop (6.95), 3x3 each, in the remote-centre frame.

    Attributes
    ----------
    kp1 : ndarray (3, 3)
        Remote-centre position gain, 1/s^2.
    kv1 : ndarray (3, 3)
        Remote-centre velocity gain, 1/s.
    kp2 : ndarray (3, 3)
        Attitude gain on ``b`` (quaternion vector part), 1/s^2.
    kv2 : ndarray (3, 3)
        Attitude rate gain on ``b'``, 1/s.
    """

    kp1: np.ndarray
    kv1: np.ndarray
    kp2: np.ndarray
    kv2: np.ndarray

    @classmethod
    def create(cls, kp1: Any, kv1: Any, kp2: Any, kv2: Any, source: str = "RCCGains") -> RCCGains:
        """Validate (shapes, finiteness, stable (6.95)) and build; 3-vectors are diagonals."""
        m = {n: _matrix3(v, n, source) for n, v in (("kp1", kp1), ("kv1", kv1), ("kp2", kp2), ("kv2", kv2))}
        _check_second_order(m["kp1"], m["kv1"], "position (Kp1, Kv1)", source)
        _check_second_order(m["kp2"], m["kv2"], "attitude (Kp2, Kv2)", source)
        return cls(*(_frozen(m[n]) for n in ("kp1", "kv1", "kp2", "kv2")))

    @classmethod
    def from_stiffness(
        cls,
        model: FlotorParams,
        position_stiffness: Any,
        attitude_stiffness: Any,
        position_damping_ratio: float,
        attitude_damping_ratio: float,
        source: str = "RCCGains",
    ) -> RCCGains:
        """Gains from physical stiffnesses and damping ratios (see the module docstring).

        Parameters
        ----------
        model : FlotorParams
            The controller's model (mass kg, inertia about the centre of mass kg m^2).
        position_stiffness : 3 numbers or 3x3
            ``K_pos`` N/m in the remote-centre frame; ``Kp1 = K_pos / m``.
        attitude_stiffness : 3 numbers or 3x3
            ``K_att`` N m/rad; ``Kp2 = J_c^-1 K_att``.
        position_damping_ratio, attitude_damping_ratio : float
            ``zeta > 0`` of every mode: ``Kv = 2 zeta sqrtm(Kp)``.
        """
        Kpos = _matrix3(position_stiffness, "position stiffness", source)
        Katt = _matrix3(attitude_stiffness, "attitude stiffness", source)
        for name, z in (("position", position_damping_ratio), ("attitude", attitude_damping_ratio)):
            if not (np.isfinite(z) and z > 0):
                raise ValueError(f"{source}: {name} damping ratio must be > 0, got {z!r}")
        for name, K in (("position stiffness", Kpos), ("attitude stiffness", Katt)):
            if not np.allclose(K, K.T, rtol=1e-12, atol=0) or np.linalg.eigvalsh(0.5 * (K + K.T)).min() <= 0:
                raise ValueError(f"{source}: {name} must be symmetric positive definite, got {K.tolist()}")
        kp1 = Kpos / model.mass
        kp2 = np.linalg.solve(model.inertia_com, Katt)
        kv1 = 2 * position_damping_ratio * np.real(scipy.linalg.sqrtm(kp1))
        kv2 = 2 * attitude_damping_ratio * np.real(scipy.linalg.sqrtm(kp2))
        return cls.create(kp1, kv1, kp2, kv2, source=source)

    def scaled(self, position: float = 1.0, attitude: float = 1.0) -> RCCGains:
        """Stiffnesses scaled by ``position`` and ``attitude`` with the damping ratios kept (Kv by sqrt)."""
        return RCCGains.create(
            self.kp1 * position,
            self.kv1 * np.sqrt(position),
            self.kp2 * attitude,
            self.kv2 * np.sqrt(attitude),
        )


# ------------------------------------------------------------------------------------------- the law


def _law(
    theta: Any, r_R: Any, p: Any, v: Any, q: Any, w: Any, pR_ref: Any, q_ref: Any, K: dict[str, Any], g: Any
) -> dict[str, Any]:
    """Symbolic RCC law (module docstring); ``K`` holds the four 3x3 gains."""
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


def _unpack_params(params: Any) -> tuple[Any, dict[str, Any]]:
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
    r_R, K = _unpack_params(prm)
    o = _law(th, r_R, p, v, q, w, pR_ref, q_ref, K, g)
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


# --------------------------------------------------------------------------------------- configuration


@dataclass(frozen=True)
class DifferentiatorConfig:
    """Backward difference of the pose through a discrete Butterworth low-pass (``scipy.signal.butter``).

    Attributes
    ----------
    order : int
        Filter order (>= 1).
    cutoff_hz : float
        Cut-off frequency, Hz (below Nyquist).
    """

    order: int = 2
    cutoff_hz: float = 100.0

    def __post_init__(self) -> None:
        if not (isinstance(self.order, int) and self.order >= 1):
            raise ValueError(f"differentiator: order must be an integer >= 1, got {self.order!r}")
        if not (np.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
            raise ValueError(f"differentiator: cutoff_hz must be > 0, got {self.cutoff_hz!r}")

    def state_space(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Discrete (A, B, C, D) of one channel at ``rate_hz``."""
        if not self.cutoff_hz < rate_hz / 2:
            raise ValueError(
                f"differentiator: cutoff_hz {self.cutoff_hz} must be below the Nyquist frequency "
                f"{rate_hz / 2}"
            )
        z, p, k = scipy.signal.butter(self.order, self.cutoff_hz, fs=rate_hz, output="zpk")
        with warnings.catch_warnings():
            # zpk2ss passes through a transfer function whose tiny numerator terms scipy flags; the
            # realisation is checked against the filter's DC gain below.
            warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
            warnings.simplefilter("ignore", RuntimeWarning)
            A, B, C, D = scipy.signal.zpk2ss(z, p, k)
        dc = (C @ np.linalg.solve(np.eye(len(A)) - A, B) + D).item()
        if not abs(dc - 1) < 1e-9:
            raise ValueError(f"differentiator: filter realisation has DC gain {dc}, expected 1")
        return np.asarray(A), np.asarray(B), np.asarray(C), np.asarray(D)


@dataclass(frozen=True)
class WrenchLimits:
    """Actuator limits: coil currents through an :class:`ActuationModel`, or wrench magnitudes.

    Attributes
    ----------
    actuation : ActuationModel or None
        When given, limits are per-coil currents.
    force_N, torque_Nm : float
        Otherwise, limits on ``|f|`` (N) and ``|tau|`` (N m).
    """

    actuation: ActuationModel | None = None
    force_N: float = np.inf
    torque_Nm: float = np.inf

    def usage(self, wrench: np.ndarray) -> np.ndarray:
        """Fraction of each limit used by each wrench (rows): coils, or ``(|f|, |tau|)``."""
        W = np.atleast_2d(np.asarray(wrench, dtype=float))
        if self.actuation is not None:
            I = W @ self.actuation.inverse.T
            return np.abs(I) / self.actuation.current_limits
        return np.column_stack(
            [
                np.linalg.norm(W[:, :3], axis=1) / self.force_N,
                np.linalg.norm(W[:, 3:], axis=1) / self.torque_Nm,
            ]
        )

    @property
    def channel_names(self) -> tuple[str, ...]:
        """Names of the limited quantities."""
        if self.actuation is not None:
            return tuple(f"coil {c.name} current" for c in self.actuation.coils)
        return ("|force|", "|torque|")


@dataclass(frozen=True)
class RCCConfig:
    """An RCC controller configuration (``models/control/*.toml``; read with :func:`load_control_config`).

    Attributes
    ----------
    name : str
    model : FlotorParams
        The controller's own (identified) model, used by the law and the observers.
    remote_centre : ndarray (3,)
        ``r_R`` in the body frame, m.
    gains : RCCGains
    velocity_source : str
        One of :data:`VELOCITY_SOURCES`.
    position_ref : ndarray (3,)
        Reference position of the flotor origin, m (the remote-centre reference is ``p_ref + R_ref r_R``).
    attitude_ref : ndarray (4,)
    rate_hz : float
    computation_delay : bool
        One sample of delay between measurement and command (the analysis assumes the same).
    differentiator : DifferentiatorConfig
    observer : EstimatorConfig or None
        Required for the observer sources.
    limits : WrenchLimits
    saturate_currents : bool
        Clip each coil current at its limit (the amplifier's saturation) before applying the command:
        ``wrench = B clip(B^-1 wrench_law)``. Needs ``limits.actuation``. The linear analysis is at hover,
        inside the limits, where this has no effect.
    design_deflection_m, design_rotation_rad : float
        Static excursions the controller must hold within the actuator limits (``check``).
    plant : FlotorParams
        The plant the check linearises (default: the model).
    position_noise_m, attitude_noise_rad, position_quantum_m, attitude_quantum_rad : float
        Sensor noise and quantisation used by the check (noise figures of the simulated sensor).
    gravity_m_s2 : float
    substeps : int
        RK4 substeps of the plant in the sampled analysis.
    """

    name: str
    model: FlotorParams
    remote_centre: np.ndarray
    gains: RCCGains
    velocity_source: str = "output_corrected"
    position_ref: np.ndarray = field(default_factory=lambda: np.zeros(3))
    attitude_ref: np.ndarray = field(default_factory=lambda: np.array([1.0, 0, 0, 0]))
    rate_hz: float = 500.0
    computation_delay: bool = True
    differentiator: DifferentiatorConfig = field(default_factory=DifferentiatorConfig)
    observer: EstimatorConfig | None = None
    limits: WrenchLimits = field(default_factory=WrenchLimits)
    saturate_currents: bool = False
    design_deflection_m: float = 1e-3
    design_rotation_rad: float = 0.01
    plant: FlotorParams | None = None
    position_noise_m: float = 1e-6
    attitude_noise_rad: float = 1e-5
    position_quantum_m: float = 3.05e-7
    attitude_quantum_rad: float = 3.05e-6
    gravity_m_s2: float = GRAVITY
    substeps: int = 4

    def __post_init__(self) -> None:
        src = f"RCCConfig {self.name}"
        if self.velocity_source not in VELOCITY_SOURCES:
            raise ValueError(
                f"{src}: velocity_source must be one of {VELOCITY_SOURCES}, got {self.velocity_source!r}"
            )
        if self.velocity_source in OBSERVER_SOURCES and self.observer is None:
            raise ValueError(
                f"{src}: velocity_source {self.velocity_source!r} needs an observer configuration"
            )
        r = np.asarray(self.remote_centre, dtype=float)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise ValueError(f"{src}: remote centre must be 3 finite numbers (m), got {self.remote_centre!r}")
        if abs(np.linalg.norm(self.attitude_ref) - 1) > 1e-6:
            raise ValueError(f"{src}: attitude_ref must be a unit quaternion, got {self.attitude_ref!r}")
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"{src}: rate_hz must be > 0, got {self.rate_hz!r}")
        if self.observer is not None and abs(self.observer.rate_hz - self.rate_hz) > 1e-9:
            raise ValueError(
                f"{src}: the observer runs at {self.observer.rate_hz} Hz but the controller at "
                f"{self.rate_hz} Hz"
            )
        if self.substeps < 1:
            raise ValueError(f"{src}: substeps must be >= 1, got {self.substeps}")
        if self.saturate_currents and self.limits.actuation is None:
            raise ValueError(f"{src}: saturate_currents needs coil current limits (limits.actuation)")

    @property
    def true_plant(self) -> FlotorParams:
        """The plant of the analysis (the model unless a plant was given)."""
        return self.model if self.plant is None else self.plant

    @property
    def remote_centre_ref(self) -> np.ndarray:
        """Reference position of the remote centre, inertial m."""
        return (
            np.asarray(self.position_ref)
            + np.asarray(rotation_matrix(self.attitude_ref)) @ self.remote_centre
        )

    @property
    def params(self) -> np.ndarray:
        """The law parameters (:func:`pack_params`)."""
        return pack_params(self.remote_centre, self.gains)

    def with_changes(self, **changes: Any) -> RCCConfig:
        """A validated copy with fields replaced."""
        return replace(self, **changes)


def _resolve(path: Path, ref: str) -> Path:
    return (path.parent / ref).resolve()


def _gain_entry(t: dict[str, Any], key: str, path: Path) -> np.ndarray:
    v = t.get(key)
    if isinstance(v, list) and len(v) == 3 and all(isinstance(r, list) for r in v):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ModelFileError(f"{path}: [gains] {key}: expected 3 rows of 3 numbers, got {v!r}") from None
        if a.shape != (3, 3) or not np.all(np.isfinite(a)):
            raise ModelFileError(f"{path}: [gains] {key}: expected 3 rows of 3 finite numbers, got {v!r}")
        return a
    return get_vector(t, key, 3, path=path, name="gains")


def load_control_config(path: str | Path) -> RCCConfig:
    """Read an RCC configuration (format: ``models/control/README`` in :mod:`workbench.cli.control`).

    Tables: ``[controller]`` (name, model, remote_centre_cm, velocity_source, position_ref_m, attitude_ref,
    rate_hz, computation_delay, observers), ``[gains]`` (position_stiffness_N_m, position_damping_ratio,
    attitude_stiffness_Nm_rad, attitude_damping_ratio; stiffnesses as 3 numbers or 3 rows of 3),
    ``[differentiator]`` (order, cutoff_hz), ``[limits]`` (actuation or force_N/torque_Nm,
    saturate_currents, design_deflection_m, design_rotation_rad), ``[analysis]`` (plant, noise and
    quantisation, substeps).
    Errors name the file, table and field.
    """
    path = Path(path)
    doc = read_toml(path)
    require_keys(
        doc,
        path=path,
        name="",
        required=("controller", "gains"),
        optional=("differentiator", "limits", "analysis"),
    )
    c = doc["controller"]
    require_keys(
        c,
        path=path,
        name="controller",
        required=("name", "model", "remote_centre_cm", "velocity_source"),
        optional=(
            "type",
            "description",
            "position_ref_m",
            "attitude_ref",
            "rate_hz",
            "computation_delay",
            "observers",
            "gravity_m_s2",
        ),
    )
    if "type" in c:
        get_str(c, "type", path=path, name="controller", choices=("rcc",))
    model = load_flotor(_resolve(path, get_str(c, "model", path=path, name="controller")))
    source = get_str(c, "velocity_source", path=path, name="controller", choices=VELOCITY_SOURCES)
    rate = get_float(c, "rate_hz", path=path, name="controller", default=500.0, positive=True)
    observer = None
    if "observers" in c:
        observer = load_observer_config(_resolve(path, get_str(c, "observers", path=path, name="controller")))
    elif source in OBSERVER_SOURCES:
        raise ModelFileError(
            f"{path}: [controller] observers: missing (velocity_source {source!r} needs an observer file)"
        )
    q_ref = get_vector(c, "attitude_ref", 4, path=path, name="controller", default=(1, 0, 0, 0))
    if abs(np.linalg.norm(q_ref) - 1) > 1e-6:
        raise ModelFileError(
            f"{path}: [controller] attitude_ref: expected a unit quaternion, got {q_ref.tolist()}"
        )

    g = doc["gains"]
    require_keys(
        g,
        path=path,
        name="gains",
        required=("position_stiffness_N_m", "attitude_stiffness_Nm_rad"),
        optional=("position_damping_ratio", "attitude_damping_ratio", "rule"),
    )
    try:
        gains = RCCGains.from_stiffness(
            model,
            _gain_entry(g, "position_stiffness_N_m", path),
            _gain_entry(g, "attitude_stiffness_Nm_rad", path),
            get_float(g, "position_damping_ratio", path=path, name="gains", default=0.7, positive=True),
            get_float(g, "attitude_damping_ratio", path=path, name="gains", default=0.7, positive=True),
            source=f"{path}: [gains]",
        )
    except ModelFileError:
        raise
    except ValueError as exc:
        raise ModelFileError(str(exc)) from None

    d = doc.get("differentiator", {})
    require_keys(d, path=path, name="differentiator", required=(), optional=("order", "cutoff_hz"))
    try:
        diff = DifferentiatorConfig(
            get_int(d, "order", path=path, name="differentiator", default=2, minimum=1),
            get_float(d, "cutoff_hz", path=path, name="differentiator", default=100.0, positive=True),
        )
        diff.state_space(rate)
    except ModelFileError:
        raise
    except ValueError as exc:
        raise ModelFileError(f"{path}: [differentiator] {exc}") from None

    lim = doc.get("limits", {})
    require_keys(
        lim,
        path=path,
        name="limits",
        required=(),
        optional=(
            "actuation",
            "force_N",
            "torque_Nm",
            "design_deflection_m",
            "design_rotation_rad",
            "saturate_currents",
        ),
    )
    if "actuation" in lim and ("force_N" in lim or "torque_Nm" in lim):
        raise ModelFileError(f"{path}: [limits]: give either actuation or force_N/torque_Nm, not both")
    if "actuation" in lim:
        limits = WrenchLimits(
            actuation=load_actuation(_resolve(path, get_str(lim, "actuation", path=path, name="limits")))
        )
    else:
        limits = WrenchLimits(
            force_N=get_float(lim, "force_N", path=path, name="limits", default=np.inf, positive=True),
            torque_Nm=get_float(lim, "torque_Nm", path=path, name="limits", default=np.inf, positive=True),
        )

    an = doc.get("analysis", {})
    keys = ("position_noise_m", "attitude_noise_rad", "position_quantum_m", "attitude_quantum_rad")
    require_keys(an, path=path, name="analysis", required=(), optional=("plant", "substeps", *keys))
    plant = (
        load_flotor(_resolve(path, get_str(an, "plant", path=path, name="analysis")))
        if "plant" in an
        else None
    )
    defaults = {
        "position_noise_m": 1e-6,
        "attitude_noise_rad": 1e-5,
        "position_quantum_m": 3.05e-7,
        "attitude_quantum_rad": 3.05e-6,
    }
    noise = {
        k: get_float(an, k, path=path, name="analysis", default=defaults[k], nonnegative=True) for k in keys
    }
    try:
        return RCCConfig(
            name=get_str(c, "name", path=path, name="controller"),
            model=model,
            remote_centre=get_vector(c, "remote_centre_cm", 3, path=path, name="controller") * CM,
            gains=gains,
            velocity_source=source,
            position_ref=get_vector(c, "position_ref_m", 3, path=path, name="controller", default=(0, 0, 0)),
            attitude_ref=q_ref,
            rate_hz=rate,
            computation_delay=get_bool(c, "computation_delay", path=path, name="controller", default=True),
            differentiator=diff,
            observer=observer,
            limits=limits,
            design_deflection_m=get_float(
                lim, "design_deflection_m", path=path, name="limits", default=1e-3, nonnegative=True
            ),
            saturate_currents=get_bool(lim, "saturate_currents", path=path, name="limits", default=False),
            design_rotation_rad=get_float(
                lim, "design_rotation_rad", path=path, name="limits", default=0.01, nonnegative=True
            ),
            plant=plant,
            gravity_m_s2=get_float(
                c, "gravity_m_s2", path=path, name="controller", default=GRAVITY, nonnegative=True
            ),
            substeps=get_int(an, "substeps", path=path, name="analysis", default=4, minimum=1),
            **noise,
        )
    except ModelFileError:
        raise
    except ValueError as exc:
        raise ModelFileError(f"{path}: {exc}") from None


# ------------------------------------------------------------------------------------ controller step


def _observer_update(cfg: RCCConfig, source: str) -> tuple[ca.Function, np.ndarray]:
    """The observer's discrete update and its initial state (at rest at the reference pose)."""
    emodel = EstimatorModel(cfg.model, cfg.observer)  # type: ignore[arg-type]
    x1 = np.asarray(observer_initial_state(emodel, cfg.position_ref, cfg.attitude_ref), dtype=float)
    if source == "input_corrected":
        from workbench.estimation.corrected_observers import build_corrected_update

        return build_corrected_update(emodel), np.concatenate([x1, x1])
    return build_estimator_update(emodel), x1


def _source_state_size(cfg: RCCConfig, source: str) -> int:
    if source == "true":
        return 0
    if source == "differentiated":
        return 7 + 6 * cfg.differentiator.order
    return int(_observer_update(cfg, source)[0].size1_in(0)) + 7


def build_rcc_step(
    cfg: RCCConfig, source: str | None = None, true_velocity: bool = False
) -> tuple[ca.Function, np.ndarray, tuple[tuple[str, int], ...]]:
    """The controller step with the law parameters as an input.

    Returns ``(step, x0, signal_names)``; ``step(state, position, attitude, wrench_prev, t, velocity,
    omega_body, params) -> (wrench, state_next, signals)``. ``velocity``/``omega_body`` (true plant
    velocities) are used only by the ``true`` source (pass anything otherwise); ``params`` as
    :func:`pack_params`. State: ``[started (1), source state]``.
    """
    source = cfg.velocity_source if source is None else source
    if source not in VELOCITY_SOURCES:
        raise ValueError(f"velocity source must be one of {VELOCITY_SOURCES}, got {source!r}")
    if source == "true" and not true_velocity:
        raise ValueError(
            "velocity source 'true' needs the plant state: use build_rcc_step(true_velocity=True)"
        )
    T = 1.0 / cfg.rate_hz
    model = cfg.model
    ns = _source_state_size(cfg, source)
    s = ca.SX.sym("state", 1 + ns)
    p, q = ca.SX.sym("position", 3), ca.SX.sym("attitude", 4)
    w_prev, t = ca.SX.sym("wrench_prev", 6), ca.SX.sym("t", 1)
    v_true, w_true = ca.SX.sym("velocity", 3), ca.SX.sym("omega_body", 3)
    prm = ca.SX.sym("params", N_PARAMS)
    started = s[0]
    st = s[1:]
    ok = ca.logic_and(all_finite(p, q), valid_attitude(q))
    # A comparison, not ``1 - started``: if_else takes any non-zero condition as true, so a started flag
    # off 1 by rounding (e.g. in an equilibrium search) must not re-select the first-update branch.
    first = started < 0.5
    extra_sig: list[Any] = []
    extra_names: list[tuple[str, int]] = []

    if source == "true":
        p_u, q_u = select(ok, p, ca.DM.zeros(3)), select(ok, q, ca.DM([1, 0, 0, 0]))
        v, w = v_true, w_true
        st_next = ca.SX(0, 1)
    elif source == "differentiated":
        A, B, C, D = cfg.differentiator.state_space(cfg.rate_hz)
        n = cfg.differentiator.order
        p_prev, q_prev = st[0:3], st[3:7]
        p_u, q_u = select(ok, p, p_prev), select(ok, q, q_prev)
        # On the first update there is no earlier pose: start from rest instead of a spurious jump.
        p_prev = select(first, p_u, p_prev)
        q_prev = select(first, q_u, q_prev)
        raw = ca.vertcat((p_u - p_prev) / T, quat_log(quat_multiply(quat_conjugate(q_prev), q_u)) / T)
        xf = st[7:]
        outs, nxt = [], []
        for j in range(6):
            xj = xf[j * n : (j + 1) * n]
            outs.append(ca.mtimes(ca.DM(C), xj) + ca.DM(D) * raw[j])
            nxt.append(ca.mtimes(ca.DM(A), xj) + ca.DM(B) * raw[j])
        y = ca.vertcat(*outs)
        v, w = y[0:3], y[3:6]
        st_next = ca.vertcat(p_u, q_u, *nxt)
    else:
        upd, _ = _observer_update(cfg, source)
        emodel = EstimatorModel(cfg.model, cfg.observer)  # type: ignore[arg-type]
        set_w = build_wrench_setter(emodel, corrected=source == "input_corrected")
        n_o = int(upd.size1_in(0))
        xo = st[0:n_o]
        p_prev, q_prev = st[n_o : n_o + 3], st[n_o + 3 : n_o + 7]
        # The stored observer state is at t_(k-1) with the wrench then unknown; set the one applied over the
        # last interval (the start state already holds its own), then one update integrates to t_k.
        x_in = select(first, xo, set_w(xo, w_prev))
        now = upd(state=x_in, position=p, attitude=q, wrench=w_prev)
        p_u, q_u = select(ok, p, p_prev), select(ok, q, q_prev)
        if source == "observer":
            v, w = now["velocity"], now["omega_body"]
        elif source == "output_corrected":
            v, w = now["velocity_corrected"], now["omega_body_corrected"]
        else:
            v, w = now["velocity_input_corrected"], now["omega_body_input_corrected"]
        st_next = ca.vertcat(now["state_next"], p_u, q_u)
        extra_sig = [now["wrench_est"], now["flags"]]
        extra_names = [("wrench_est", 6), ("observer_flags", 4)]

    q_n = q_u / ca.norm_2(q_u)
    r_R, K = _unpack_params(prm)
    g = ca.DM([0.0, 0.0, -cfg.gravity_m_s2])
    R_ref = rotation_matrix(ca.DM(cfg.attitude_ref))
    pR_ref = ca.DM(cfg.position_ref) + ca.mtimes(R_ref, r_R)
    o = _law(ca.DM(model.theta), r_R, p_u, v, q_n, w, pR_ref, ca.DM(cfg.attitude_ref), K, g)
    wrench = select(ok, o["wrench"], w_prev)
    if cfg.limits.actuation is not None:
        cur = ca.mtimes(ca.DM(cfg.limits.actuation.inverse), wrench)
        lim = ca.DM(cfg.limits.actuation.current_limits)
        sat = ca.mmax(ca.fabs(cur) / lim) > 1
        if cfg.saturate_currents:
            wrench = ca.mtimes(ca.DM(cfg.limits.actuation.matrix), ca.fmin(ca.fmax(cur, -lim), lim))
    else:
        sat = ca.logic_or(
            ca.norm_2(wrench[0:3]) > cfg.limits.force_N, ca.norm_2(wrench[3:6]) > cfg.limits.torque_Nm
        )
    flags = ca.vertcat(1 - ok, sat, ca.fabs(o["q0"]) < ATTITUDE_SINGULAR_Q0)
    signals = ca.vertcat(o["wrench"], o["e"], o["b"], v, w, *extra_sig, flags)
    names = (
        ("wrench_rcc", 6),
        ("remote_centre_error", 3),
        ("attitude_error", 3),
        ("velocity", 3),
        ("omega_body", 3),
        *extra_names,
        ("flags", 3),
    )
    step = ca.Function(
        f"rcc_{source}",
        [s, p, q, w_prev, t, v_true, w_true, prm],
        [wrench, ca.vertcat(1, st_next), signals],
        [*STEP_INPUTS, "velocity", "omega_body", "params"],
        list(STEP_OUTPUTS),
    )
    x0 = np.zeros(1 + ns)
    if source == "differentiated":
        x0[1:8] = np.concatenate([cfg.position_ref, cfg.attitude_ref])
    elif source in OBSERVER_SOURCES:
        x0[1:] = np.concatenate([_observer_update(cfg, source)[1], cfg.position_ref, cfg.attitude_ref])
    return step, x0, names


def rcc_controller(cfg: RCCConfig) -> ControllerModel:
    """The RCC :class:`~workbench.model.controller.ControllerModel` of a configuration.

    Signals: ``wrench_rcc`` (6), ``remote_centre_error`` (3, m), ``attitude_error`` (3, b), ``velocity``
    (3, m/s, the source's), ``omega_body`` (3, rad/s), for observer sources ``wrench_est`` (6, estimated
    environment wrench, body frame about the origin) and ``observer_flags`` (4), then ``flags``
    (:data:`FLAG_NAMES`). The ``true`` source reads the simulator's plant state (the step's sixth input
    ``plant_state``, :data:`workbench.model.controller.PLANT_STATE_INPUT`): an idealised, simulation-only
    controller (pose still measured, velocities true).
    """
    true = cfg.velocity_source == "true"
    step, x0, names = build_rcc_step(cfg, true_velocity=true)
    s = ca.SX.sym("state", step.size1_in(0))
    p, q = ca.SX.sym("position", 3), ca.SX.sym("attitude", 4)
    w, t = ca.SX.sym("wrench_prev", 6), ca.SX.sym("t", 1)
    ins = [s, p, q, w, t]
    if true:
        xp = ca.SX.sym(PLANT_STATE_INPUT, N_STATE)
        out = step(s, p, q, w, t, xp[3:6], xp[10:13], ca.DM(cfg.params))
        ins.append(xp)
    else:
        out = step(s, p, q, w, t, ca.DM.zeros(3), ca.DM.zeros(3), ca.DM(cfg.params))
    in_names = [*STEP_INPUTS, PLANT_STATE_INPUT] if true else list(STEP_INPUTS)
    f = ca.Function(f"rcc_{cfg.name}", ins, list(out), in_names, list(STEP_OUTPUTS))
    return ControllerModel.create(f"rcc:{cfg.name}", f, x0, names)


def controller_from_table(
    table: dict[str, Any], path: str | Path, plant: FlotorParams, rate: float
) -> ControllerModel:
    """A scenario's ``[controller] type = "rcc"`` table: ``config = "<path to models/control/*.toml>"``.

    The configuration's rate must equal the scenario's. ``plant`` is unused by the controller (it has its
    own model) and is accepted for the scenario-loader interface.
    """
    path = Path(path)
    require_keys(table, path=path, name="controller", required=("type", "config"))
    get_str(table, "type", path=path, name="controller", choices=("rcc",))
    cfg = load_control_config(_resolve(path, get_str(table, "config", path=path, name="controller")))
    if abs(cfg.rate_hz - rate) > 1e-9:
        raise ModelFileError(
            f"{path}: [controller] config: the RCC configuration runs at {cfg.rate_hz} Hz, the scenario "
            f"at {rate} Hz"
        )
    try:
        return rcc_controller(cfg)
    except ValueError as exc:
        raise ModelFileError(f"{path}: [controller] {exc}") from None


# -------------------------------------------------------------------------------------- linear analysis


@dataclass(frozen=True)
class LinearLoop:
    """The sampled loop linearised at its equilibrium: ``z+ = A z + B u + E n``, ``y = C z``.

    ``u`` is the applied wrench (loop broken at the plant input), ``y`` the wrench that would be applied
    (the held command with delay), ``n`` the six sensor-noise channels (m, rad). Closing ``u = y`` gives the
    loop. ``z_eq`` and ``u_eq`` are the equilibrium.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    z_eq: np.ndarray
    u_eq: np.ndarray
    dt: float

    @property
    def closed(self) -> np.ndarray:
        """Closed-loop state matrix."""
        return self.A + self.B @ self.C


class _LoopBuilder:
    """The nonlinear sampled loop of a configuration as CasADi Functions, with the law parameters free."""

    def __init__(self, cfg: RCCConfig, source: str | None = None) -> None:
        self.cfg = cfg
        self.source = cfg.velocity_source if source is None else source
        step, x0, names = build_rcc_step(cfg, self.source, true_velocity=True)
        self.ctrl_x0 = x0
        self.step = step
        self.signal_names = names
        T = 1.0 / cfg.rate_hz
        theta = ca.DM(cfg.true_plant.theta)
        g = ca.DM([0.0, 0.0, -cfg.gravity_m_s2])
        nc = step.size1_in(0)
        xp = ca.SX.sym("xp", N_STATE)
        xc = ca.SX.sym("xc", nc)
        uh = ca.SX.sym("u_hold", 6)
        up = ca.SX.sym("u_prev", 6)
        u = ca.SX.sym("u", 6)
        n = ca.SX.sym("noise", 6)
        prm = ca.SX.sym("params", N_PARAMS)
        # Measurement without A/D skew or quantisation (their effect is noise-like; see check_config).
        pm = xp[0:3] + n[0:3]
        qm = quat_multiply(xp[6:10], quat_exp(n[3:6]))
        u_cmd, xc_next, _ = step(xc, pm, qm, up, 0, xp[3:6], xp[10:13], prm)
        x = xp
        for _ in range(cfg.substeps):
            x, _, _ = rk4_substep(x, u, theta, g, None, T / cfg.substeps)
        delay = cfg.computation_delay
        # Loop broken at the plant input: u is the applied wrench; y the wrench the loop would apply.
        z = ca.vertcat(xp, xc, uh, up) if delay else ca.vertcat(xp, xc, up)
        z_next = ca.vertcat(x, xc_next, u_cmd, u) if delay else ca.vertcat(x, xc_next, u)
        y = uh if delay else u_cmd
        self.nz = int(z.numel())
        self.map = ca.Function(
            "open_loop", [z, u, n, prm], [z_next, y], ["z", "u", "noise", "params"], ["z_next", "y"]
        )
        self.jac = ca.Function(
            "open_loop_jac",
            [z, u, n, prm],
            [
                z_next,
                y,
                ca.jacobian(z_next, z),
                ca.jacobian(z_next, u),
                ca.jacobian(y, z),
                ca.jacobian(z_next, n),
                ca.jacobian(y, u),
            ],
        )
        self.delay = delay

    def signals_at(self, lin: LinearLoop, params: np.ndarray) -> dict[str, np.ndarray]:
        """The controller's signals (by name) at the loop's equilibrium, noise-free measurement."""
        z, nc = lin.z_eq, int(self.step.size1_in(0))
        xp, xc = z[0:N_STATE], z[N_STATE : N_STATE + nc]
        u_prev = z[-6:]
        out = self.step(xc, xp[0:3], xp[6:10], u_prev, 0, xp[3:6], xp[10:13], params)
        sig = np.array(out[2]).ravel()
        res, i = {}, 0
        for name, k in self.signal_names:
            res[name] = sig[i : i + k]
            i += k
        return res

    def hover(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A starting point: the plant at the reference with the true gravity-cancelling wrench."""
        cfg = self.cfg
        R = np.asarray(rotation_matrix(cfg.attitude_ref))
        th = cfg.true_plant.theta
        g_b = R.T @ np.array([0, 0, -cfg.gravity_m_s2])
        u0 = np.array(inverse_dynamics(th, -g_b, np.zeros(3), np.zeros(3))).ravel()
        xp = np.concatenate([cfg.position_ref, np.zeros(3), cfg.attitude_ref, np.zeros(3)])
        xc = self.ctrl_x0.copy()
        xc[0] = 1.0
        z = np.concatenate([xp, xc, u0, u0]) if self.delay else np.concatenate([xp, xc, u0])
        return z, u0

    def linearise(self, params: np.ndarray, max_iter: int = 30) -> LinearLoop:
        """Find the closed-loop equilibrium (Newton on ``z = Phi(z)``) and linearise there.

        Newton starts at hover with the true gravity-cancelling wrench (exact for the exact model); with a
        model error the observers settle on the constant wrench the error leaves, and a few steps find it.
        States whose update does not depend on ``(z, u)`` (the started flag, the observer's sign) are set
        to their update rather than moved by Newton. Raises ``RuntimeError`` if no equilibrium is found in
        ``max_iter`` steps (never linearises off equilibrium).
        """
        z, u = self.hover(params)
        n0 = np.zeros(6)
        nz = self.nz
        frozen = np.zeros(nz, dtype=bool)
        for it in range(max_iter):
            zn, y, A, B, C, _, D = (np.array(o) for o in self.jac(z, u, n0, params))
            zn, y = zn.ravel(), y.ravel()
            if it == 0:
                frozen = ~np.any(A != 0, axis=1) & ~np.any(B != 0, axis=1)
            # Closed loop u = y: unknowns (z, u); residuals z_next - z and y - u.
            r = np.concatenate([zn - z, y - u])
            if np.max(np.abs(r)) < EQUILIBRIUM_TOL * max(1.0, np.max(np.abs(z))):
                break
            Jm = np.block([[A - np.eye(nz), B], [C, D - np.eye(6)]])
            try:
                step = np.linalg.lstsq(Jm, -r, rcond=None)[0]
            except np.linalg.LinAlgError as exc:
                raise RuntimeError(f"linearise: Newton step failed ({exc})") from None
            z, u = z + step[:nz], u + step[nz:]
            q = z[6:10]
            z[6:10] = q / np.linalg.norm(q)
            # States whose update does not depend on (z, u) here (flags, the observer's sign) are
            # discrete: set them to their update exactly, never to a Newton value a rounding away.
            z[frozen] = np.array(self.map(z, u, n0, params)[0]).ravel()[frozen]
        else:
            raise RuntimeError(
                f"linearise: no closed-loop equilibrium found near hover in {max_iter} Newton steps "
                f"(residual {np.max(np.abs(r)):.3g})"
            )
        zn, y, A, B, C, E, D = (np.array(o) for o in self.jac(z, u, n0, params))
        if np.max(np.abs(D)) > 0:
            raise RuntimeError("linearise: the open loop has direct feed-through from u to y (unexpected)")
        return LinearLoop(A, B, C, E, z, u, 1.0 / self.cfg.rate_hz)


def linearise_closed_loop(
    cfg: RCCConfig, source: str | None = None, params: np.ndarray | None = None
) -> LinearLoop:
    """The sampled loop of ``cfg`` (plant ZOH over the interval by RK4, delay as configured, the controller
    with its velocity source) linearised by CasADi Jacobians at its equilibrium near hover."""
    lb = _LoopBuilder(cfg, source)
    return lb.linearise(cfg.params if params is None else params)


@dataclass(frozen=True)
class ClosedLoopAnalysis:
    """Stability figures of a sampled closed loop.

    Attributes
    ----------
    spectral_radius : float
        Largest closed-loop pole magnitude (stable below 1).
    gain_margins_db, phase_margins_deg : ndarray (6,)
        Loop-at-a-time margins at the plant input, channel by channel (fx..tz) with the others closed
        (python-control ``stability_margins``; inf when the loop never crosses).
    noise_rms_wrench : ndarray (6,)
        Steady RMS of the applied wrench from sensor noise and quantisation (N, N m), stable loops only.
    equilibrium_wrench : ndarray (6,)
    """

    spectral_radius: float
    gain_margins_db: np.ndarray
    phase_margins_deg: np.ndarray
    noise_rms_wrench: np.ndarray
    noise_cov_wrench: np.ndarray
    equilibrium_wrench: np.ndarray

    @property
    def stable(self) -> bool:
        """Whether every closed-loop pole is inside the unit circle."""
        return bool(self.spectral_radius < 1.0)


def _noise_var(cfg: RCCConfig) -> np.ndarray:
    # Quantisation as uniform noise (variance q^2 / 12), added to the white sensor noise.
    vp = cfg.position_noise_m**2 + cfg.position_quantum_m**2 / 12
    va = cfg.attitude_noise_rad**2 + cfg.attitude_quantum_rad**2 / 12
    return np.array([vp] * 3 + [va] * 3)


def _frequency_response(A: np.ndarray, b: np.ndarray, c: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``c (z I - A)^-1 b`` at the points ``z``, by triangular solves on the complex Schur form."""
    T, U = scipy.linalg.schur(A.astype(complex), output="complex")
    bt = U.conj().T @ b
    ct = c @ U
    n = A.shape[0]
    out = np.empty(z.size, dtype=complex)
    for k, zk in enumerate(z):
        out[k] = ct @ scipy.linalg.solve_triangular(zk * np.eye(n) - T, bt, check_finite=False)
    return out


def spectral_radius(lin: LinearLoop) -> float:
    """Largest closed-loop pole magnitude."""
    return float(np.max(np.abs(np.linalg.eigvals(lin.closed))))


def analyse_closed_loop(
    cfg: RCCConfig, lin: LinearLoop | None = None, margins: bool = True
) -> ClosedLoopAnalysis:
    """Spectral radius, loop-at-a-time margins (python-control, dt = 1/rate) and noise RMS of the loop."""
    import control

    lin = linearise_closed_loop(cfg) if lin is None else lin
    Acl = lin.closed
    rho = float(np.max(np.abs(np.linalg.eigvals(Acl))))
    gm = np.full(6, np.nan)
    pm = np.full(6, np.nan)
    omega = np.logspace(-2, np.log10(np.pi / lin.dt), MARGIN_GRID_POINTS)
    if margins:
        for i in range(6):
            others = [j for j in range(6) if j != i]
            Ai = lin.A + lin.B[:, others] @ lin.C[others, :]
            # The loop is u = y (positive feedback); python-control's margins assume 1 + L: L = -G.
            # The loop is u = y (positive feedback); python-control's margins assume 1 + L: L = -G. Margins
            # from the frequency response on a dense grid (the polynomial method of stability_margins is
            # numerically unreliable, and its state-space evaluation slow, for loops of ~100 states).
            resp = -_frequency_response(Ai, lin.B[:, i], lin.C[i, :], np.exp(1j * omega * lin.dt))
            g, p = control.stability_margins(control.frd(resp, omega))[:2]
            gm[i] = 20 * np.log10(g) if np.isfinite(g) and g > 0 else np.inf
            pm[i] = p
    cov = np.full((6, 6), np.nan)
    if rho < 1:
        Q = lin.E @ np.diag(_noise_var(cfg)) @ lin.E.T
        P = scipy.linalg.solve_discrete_lyapunov(Acl, Q)
        cov = lin.C @ P @ lin.C.T
    return ClosedLoopAnalysis(rho, gm, pm, np.sqrt(np.abs(np.diag(cov))), cov, lin.u_eq)


def _bisect(stable_at: Any, lo: float, hi: float, rel: float = 0.01) -> float:
    """Largest s in [lo, hi] with stable_at(s) (assumes stable at lo; hi may be stable)."""
    if stable_at(hi):
        return hi
    while hi / lo > 1 + rel:
        mid = np.sqrt(lo * hi)
        if stable_at(mid):
            lo = mid
        else:
            hi = mid
    return lo


@dataclass(frozen=True)
class CheckReport:
    """Result of :func:`check_config`: figures, and the problems that make the configuration unfit."""

    analysis: ClosedLoopAnalysis
    peak_usage: np.ndarray
    problems: tuple[str, ...]
    lines: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """No problem found."""
        return not self.problems


def _static_wrenches(cfg: RCCConfig) -> np.ndarray:
    """Static wrenches holding the design deflection and rotation, per axis and sign."""
    K_pos = cfg.model.mass * cfg.gains.kp1
    K_att = cfg.model.inertia_com @ cfg.gains.kp2
    rows = []
    for i in range(3):
        f = K_pos[:, i] * cfg.design_deflection_m
        # A force at the remote centre: torque r_R x f about the origin.
        rows.append(np.concatenate([f, np.cross(cfg.remote_centre, f)]))
        rows.append(np.concatenate([np.zeros(3), K_att[:, i] * cfg.design_rotation_rad]))
    W = np.array(rows)
    return np.vstack([W, -W])


def check_config(cfg: RCCConfig, sigmas: float = 3.0) -> CheckReport:
    """Evaluate a configuration before flight (``workbench control check``).

    Problems: the sampled loop unstable (the message names the position stiffness, attitude stiffness or
    remote centre whose reduction restores stability, and the largest stable value), the equilibrium
    wrench plus ``sigmas`` x the noise RMS beyond an actuator limit, or the static wrench of the design
    deflection/rotation beyond an actuator limit (naming the coil or quantity).
    """
    lb = _LoopBuilder(cfg)
    params = cfg.params
    lin = lb.linearise(params)
    an = analyse_closed_loop(cfg, lin)
    problems: list[str] = []
    lines = [
        f"configuration   {cfg.name} (velocity source {cfg.velocity_source}, {cfg.rate_hz:.0f} Hz, "
        f"{'one-sample delay' if cfg.computation_delay else 'no delay'})",
        f"remote centre   {np.round(cfg.remote_centre / CM, 3).tolist()} cm (body frame)",
        f"stiffness       position {np.round(np.diag(cfg.model.mass * cfg.gains.kp1), 1).tolist()} N/m, "
        f"attitude {np.round(np.diag(cfg.model.inertia_com @ cfg.gains.kp2), 4).tolist()} N m/rad",
        f"spectral radius {an.spectral_radius:.6f} ({'stable' if an.stable else 'UNSTABLE'})",
        "gain margins    " + ", ".join(f"{g:.2f}" for g in an.gain_margins_db) + " dB (fx fy fz tx ty tz)",
        "phase margins   " + ", ".join(f"{p:.1f}" for p in an.phase_margins_deg) + " deg",
    ]

    def stable(prm: np.ndarray) -> bool:
        try:
            return spectral_radius(lb.linearise(prm)) < 1
        except (np.linalg.LinAlgError, RuntimeError):
            return False

    if not an.stable:
        culprits = []
        g = cfg.gains
        for what, mk in (
            ("position stiffness", lambda s: pack_params(cfg.remote_centre, g.scaled(position=s))),
            ("attitude stiffness", lambda s: pack_params(cfg.remote_centre, g.scaled(attitude=s))),
        ):
            if stable(mk(1e-3)):
                s = _bisect(lambda x, mk=mk: stable(mk(x)), 1e-3, 1.0)
                K = (
                    cfg.model.mass * np.diag(g.kp1)
                    if what.startswith("position")
                    else np.diag(cfg.model.inertia_com @ g.kp2)
                )
                unit = "N/m" if what.startswith("position") else "N m/rad"
                culprits.append(
                    f"{what} {np.round(K, 4).tolist()} {unit} too high: stable up to {s:.3g} x the "
                    f"configured value ({np.round(s * K, 4).tolist()} {unit})"
                )
        if np.linalg.norm(cfg.remote_centre) > 0 and stable(pack_params(np.zeros(3), g)):
            s = _bisect(lambda x: stable(pack_params(cfg.remote_centre * x, g)), 1e-3, 1.0)
            d = s * np.linalg.norm(cfg.remote_centre) / CM
            culprits.append(
                f"remote centre {np.round(cfg.remote_centre / CM, 2).tolist()} cm too far from the "
                f"flotor origin: stable only within {d:.3g} cm along that direction"
            )
        if not culprits:
            culprits.append(
                "no single reduction of the position or attitude stiffness or of the remote-centre "
                "distance restores stability (velocity source or differentiator at fault)"
            )
        problems.append(
            f"unstable sampled closed loop (spectral radius {an.spectral_radius:.4f} >= 1): "
            + "; ".join(culprits)
        )
        peak = np.full(len(cfg.limits.channel_names), np.nan)
    else:
        base = cfg.limits.usage(an.equilibrium_wrench)[0]
        if cfg.limits.actuation is not None:
            Binv = cfg.limits.actuation.inverse
            noise_sd = (
                np.sqrt(np.abs(np.diag(Binv @ an.noise_cov_wrench @ Binv.T)))
                / cfg.limits.actuation.current_limits
            )
        else:
            noise_sd = np.array(
                [
                    np.sqrt(np.trace(an.noise_cov_wrench[:3, :3])) / cfg.limits.force_N,
                    np.sqrt(np.trace(an.noise_cov_wrench[3:, 3:])) / cfg.limits.torque_Nm,
                ]
            )
        peak = base + sigmas * noise_sd
        stat = cfg.limits.usage(an.equilibrium_wrench[None, :] + _static_wrenches(cfg)).max(axis=0)
        names = cfg.limits.channel_names
        lines.append("noise rms       " + ", ".join(f"{x:.3g}" for x in an.noise_rms_wrench) + " (N, N m)")
        lines.append(
            "limit usage     hover+"
            + f"{sigmas:g} sigma noise: "
            + ", ".join(f"{n} {u:.0%}" for n, u in zip(names, peak, strict=True))
        )
        lines.append(
            f"                holding {cfg.design_deflection_m * 1e3:g} mm / "
            f"{cfg.design_rotation_rad * 1e3:g} "
            "mrad: " + ", ".join(f"{n} {u:.0%}" for n, u in zip(names, stat, strict=True))
        )
        for n, u in zip(names, peak, strict=True):
            if u > 1:
                problems.append(
                    f"{n} beyond its limit at hover with sensor noise ({u:.0%} of the limit): "
                    "lower the position stiffness or the velocity gain"
                )
        for n, u in zip(names, stat, strict=True):
            if u > 1:
                problems.append(
                    f"{n} beyond its limit holding the design deflection ({u:.0%} of the limit): "
                    "the position or attitude stiffness is too high for the actuators"
                )
        peak = np.maximum(peak, stat)
    return CheckReport(an, peak, tuple(problems), tuple(lines))


# ------------------------------------------------------------------------------------ exactness check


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
    r_R, K = _unpack_params(prm)
    o = _law(thm, r_R, x[0:3], x[3:6], x[6:10], x[10:13], pR_ref, q_ref, K, g)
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
