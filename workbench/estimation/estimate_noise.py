"""The two linearisations of the torque estimator that its gain design evaluates per ``(kp, kv)``.

Used by :mod:`workbench.estimation.gain_design` (whose module notes give the design):

* :class:`TorqueLinearisation`: the derived continuous error system's tangent linearisation at the
  equilibrium (3.30) over sampled torque directions, and the **local boundary** (the largest torque fraction
  ``sigma`` at which every sampled direction is linearly stable; numerical evidence, sampled directions);
* :class:`NoiseLinearisation` and :class:`NoiseFigures`: the **noise cost**. The real 500 Hz update
  (:func:`workbench.estimation.observers.build_torque_update`, CF4, the configured hold and substeps) is
  linearised about the body at rest at the identity attitude, no torque, with respect to its state and the
  attitude-measurement noise ``n`` (``q_measured = exp(n)``, white, per axis :func:`attitude_noise_std`);
  the steady-state covariance is ``scipy.linalg.solve_discrete_lyapunov``; the figures are the standard
  deviations of the torque estimate (N m) and of the corrected angular velocity (5.93) (rad/s). An update
  unstable at the sample rate gets no figure.

All quantities SI: ``kp`` kg^2 m^4 s^-2, ``kv`` N m s, N m, rad/s, rad, kg m^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from workbench.core.errors import BadInputError, UntrustworthyResultError
from workbench.estimation.error_systems import torque_error_system_3d
from workbench.estimation.observer_config import EstimatorModel
from workbench.estimation.observers import TORQUE_STATE, build_torque_update, initial_state, symbolic_gains
from workbench.model.quaternion import quat_exp
from workbench.model.sensor import SensorModel

__all__ = [
    "DEFAULT_SIGMA_RESOLUTION",
    "LOCAL_STABILITY_MARGIN",
    "NoiseFigures",
    "NoiseLinearisation",
    "TorqueLinearisation",
    "attitude_noise_std",
]

#: Resolution of the bisection on the torque fraction (dimensionless).
DEFAULT_SIGMA_RESOLUTION = 0.01
#: Largest real part of a tangent eigenvalue (scaled by omega_n, i.e. relative) still counted as stable
#: at the local boundary: the boundary is where it crosses zero, so a tiny negative margin is used.
LOCAL_STABILITY_MARGIN = 1e-9


# ---------------------------------------------------------------------------------------------- inputs


def checked_inertia(J: Any) -> np.ndarray:
    """``J`` (kg m^2) as a symmetric positive definite float 3x3 array (``BadInputError`` otherwise)."""
    M = np.asarray(J, dtype=float)
    if M.shape != (3, 3) or not np.all(np.isfinite(M)):
        raise BadInputError(f"expected a finite 3x3 inertia (kg m^2), got {J!r}")
    if not np.allclose(M, M.T, rtol=0, atol=1e-12 * max(1.0, float(np.abs(M).max()))):
        raise BadInputError(f"inertia must be symmetric (kg m^2), got {M.tolist()}")
    if np.linalg.eigvalsh(M)[0] <= 0:
        raise BadInputError(f"inertia must be positive definite, moments {np.linalg.eigvalsh(M).tolist()}")
    return 0.5 * (M + M.T)


def positive_number(v: Any, name: str) -> float:
    """``v`` as a float, if a finite real number ``> 0`` (``BadInputError`` naming ``name`` otherwise)."""
    if (
        isinstance(v, bool)
        or not isinstance(v, int | float | np.floating)
        or not (math.isfinite(v) and v > 0)
    ):
        raise BadInputError(f"{name} must be a finite number > 0, got {v!r}")
    return float(v)


# ------------------------------------------------------------- the continuous error system: local boundary


class TorqueLinearisation:
    """The derived error system's tangent linearisation at the equilibrium (3.30), for one inertia.

    Built once with symbolic ``kp``, ``kv`` and ``tau0`` (:func:`torque_error_system_3d`, hemisphere form,
    ``e0 > 0`` at the equilibrium). The unit-sphere constraint makes ``(0, q)`` a left null vector of the
    7x7 Jacobian, so the stability-relevant eigenvalues are those of its restriction to the tangent space.
    """

    def __init__(self, J: Any) -> None:
        self.J = checked_inertia(J)
        kp, kv = ca.SX.sym("kp"), ca.SX.sym("kv")
        tau0 = ca.SX.sym("tau0", 3)
        sys = torque_error_system_3d(self.J, kp, kv, tau0, hemisphere=True)
        A = ca.jacobian(sys.f, sys.states)
        self._fun = ca.Function("torque_jacobian", [sys.states, kp, kv, tau0], [A])

    def max_real_part(self, kp: float, kv: float, sigma: float, directions: np.ndarray) -> float:
        """Largest real part (1/s) of the tangent eigenvalues over the directions ``p`` of ``e* = sigma p``
        (rows of ``directions``, unit), ``tau0 = (kp/2) J^-1 e*``."""
        d = np.asarray(directions, dtype=float)
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        k = d.shape[0]
        c = math.sqrt(max(0.0, 1.0 - sigma * sigma))
        e = sigma * d
        tau0 = kp / 2.0 * np.linalg.solve(self.J, e.T)
        x = np.hstack([kv * e, np.full((k, 1), c), e]).T
        A = np.asarray(self._fun.map(k)(x, kp, kv, tau0), dtype=float)  # (7, 7 k)
        A = A.reshape(7, k, 7).transpose(1, 0, 2)
        # Householder reflection H taking the unit normal n = (0, q) to -+e_j: its other columns span n's
        # orthogonal complement, the tangent space of the sphere.
        n = np.hstack([np.zeros((k, 3)), np.full((k, 1), c), e])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        j = np.argmax(np.abs(n), axis=1)
        v = n.copy()
        v[np.arange(k), j] += np.where(n[np.arange(k), j] >= 0, 1.0, -1.0)
        H = np.eye(7)[None] - 2.0 * v[:, :, None] * v[:, None, :] / np.sum(v * v, axis=1)[:, None, None]
        keep = np.ones((k, 7), dtype=bool)
        keep[np.arange(k), j] = False
        T = H.transpose(0, 2, 1)[keep].reshape(k, 6, 7).transpose(0, 2, 1)  # (k, 7, 6)
        At = np.einsum("kai,kab,kbj->kij", T, A, T)
        return float(np.max(np.linalg.eigvals(At).real))

    def local_boundary(
        self,
        kp: float,
        kv: float,
        directions: np.ndarray,
        resolution: float = DEFAULT_SIGMA_RESOLUTION,
    ) -> float:
        """Largest ``sigma`` (to ``resolution / 4``) at which every sampled direction is linearly stable
        (numerical evidence: sampled directions). Assumes stability holds on an interval ``[0, sigma_c)``."""
        scale = math.sqrt(kp) / (2.0 * float(np.linalg.eigvalsh(self.J)[0]))

        def stable(s: float) -> bool:
            return self.max_real_part(kp, kv, s, directions) < -LOCAL_STABILITY_MARGIN * scale

        lo, hi = 0.0, 1.0
        if not stable(lo):
            return 0.0
        while hi - lo > resolution / 4:
            mid = 0.5 * (lo + hi)
            if stable(mid):
                lo = mid
            else:
                hi = mid
        return lo


# ------------------------------------------------------------------------------ the 500 Hz update: noise


@dataclass(frozen=True)
class NoiseFigures:
    """Steady-state noise of the torque estimator's outputs under white attitude-measurement noise.

    Attributes
    ----------
    torque_std_N_m : ndarray, shape (3,)
        Standard deviation of each component of the torque estimate (body = inertial at rest), N m.
    omega_corrected_std_rad_s : ndarray, shape (3,)
        Standard deviation of each component of the corrected angular velocity (5.93), rad/s.
    spectral_radius : float
        Of the linearised 500 Hz update (below 1: stable).
    attitude_noise_rad : float
        The per-axis attitude-noise standard deviation used, rad.
    """

    torque_std_N_m: np.ndarray
    omega_corrected_std_rad_s: np.ndarray
    spectral_radius: float
    attitude_noise_rad: float

    @property
    def torque_N_m(self) -> float:
        """Largest component standard deviation of the torque estimate, N m."""
        return float(np.max(self.torque_std_N_m))

    @property
    def omega_rad_s(self) -> float:
        """Largest component standard deviation of the corrected angular velocity, rad/s."""
        return float(np.max(self.omega_corrected_std_rad_s))


def attitude_noise_std(sensor: SensorModel) -> float:
    """Per-axis attitude noise, rad: white noise and, when quantised, ``quantum^2 / 12`` added in variance."""
    return float(np.hypot(sensor.attitude_noise_rad, sensor.attitude_quantum_rad / math.sqrt(12.0)))


class NoiseLinearisation:
    """The real torque update linearised about rest (identity attitude, no torque), gains symbolic.

    ``(kp, kv) -> (A, B, C, D)`` with ``x_next = A dx + B n``, ``y = C dx + D n``, ``y = (tau_est (3, N m),
    omega_corrected (3, rad/s))`` and ``n`` the attitude-measurement noise (rotation vector, rad):
    ``q_measured = exp(n)``. Built once per estimator model (the update is built with symbolic gains,
    :func:`workbench.estimation.observers.symbolic_gains`).
    """

    def __init__(self, model: EstimatorModel) -> None:
        self.model = model
        gains = symbolic_gains()
        update = build_torque_update(model, gains, sign_mode="memoryless")
        nx = sum(n for _, n in TORQUE_STATE)
        x = ca.SX.sym("state", nx)
        noise = ca.SX.sym("noise", 3)
        gv = ca.SX.sym("gains", 4)
        out = update(
            state=x, attitude=quat_exp(noise), wrench=ca.DM.zeros(6), extra_torque=ca.DM.zeros(3), gains=gv
        )
        y = ca.vertcat(out["tau_est"], out["omega_corrected"])
        xn = out["state_next"]
        self._fun = ca.Function(
            "torque_update_linearisation",
            [x, noise, gv],
            [ca.jacobian(xn, x), ca.jacobian(xn, noise), ca.jacobian(y, x), ca.jacobian(y, noise), xn],
        )
        full = initial_state(model, np.zeros(3), [1.0, 0.0, 0.0, 0.0])
        self.rest_state = full[len(full) - nx :]

    def matrices(self, kp: float, kv: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` at rest for the orientation gains ``kp`` (kg^2 m^4 s^-2), ``kv`` (N m s)."""
        g = self.model.config.gains
        gv = [g.kp_force, g.kv_force, positive_number(kp, "kp"), positive_number(kv, "kv")]
        A, B, C, D, xn = (np.asarray(m, dtype=float) for m in self._fun(self.rest_state, np.zeros(3), gv))
        drift = float(np.max(np.abs(xn.ravel() - self.rest_state)))
        if drift > 1e-12:
            raise UntrustworthyResultError(
                f"the rest state is not a fixed point of the update (moves {drift:.3g})"
            )
        return A, B, C, D

    def noise(self, kp: float, kv: float, attitude_noise_rad: float) -> NoiseFigures | None:
        """Steady-state noise figures; None when the linearised update is unstable (spectral radius >= 1)."""
        A, B, C, D = self.matrices(kp, kv)
        radius = float(np.max(np.abs(np.linalg.eigvals(A))))
        if radius >= 1.0:
            return None
        S = attitude_noise_rad**2 * np.eye(3)
        P = scipy.linalg.solve_discrete_lyapunov(A, B @ S @ B.T)
        Y = C @ P @ C.T + D @ S @ D.T
        std = np.sqrt(np.clip(np.diag(Y), 0.0, None))
        return NoiseFigures(std[0:3], std[3:6], radius, float(attitude_noise_rad))
