"""RCC gains (thesis Chapter 6): the four 3x3 gains of the linear closed loop (6.95), validated.

**Gains.** ``Kp1, Kv1`` (1/s^2, 1/s) act per axis of the remote-centre frame, whose axes are the body axes at
the reference attitude (fixed in space, so (6.95) is linear in inertial coordinates); ``Kp2, Kv2`` act on
``b``. They are built from physical stiffnesses (:meth:`RCCGains.from_stiffness`): a force on the flotor
sees ``K_pos = m Kp1`` (N/m), a couple sees ``K_att = J_c Kp2`` (N m/rad for small angles, ``J_c`` the model
inertia about the centre of mass), and the damping follows a damping ratio per mode
(``Kv = 2 zeta sqrtm(Kp)``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from workbench.model.rigid_body import FlotorParams

__all__ = ["RCCGains"]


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
