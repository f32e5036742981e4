"""The Newton–Euler equations about a body point other than the flotor origin, and the map back.

Least squares on the equations about a point near the centre of mass weighs the data differently
(:func:`about_point`); :func:`origin_transform` maps the parameters about that point to those about the
origin, and :func:`moved_to_origin` a whole result with its standard errors.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from workbench.identification.errors import IdentificationError
from workbench.identification.motion import Motion
from workbench.identification.result import IdentificationResult, is_physically_consistent
from workbench.model.quaternion import batch_skew

__all__ = ["about_point", "moved_to_origin", "origin_transform"]


def about_point(motion: Motion, point_m: Any) -> Motion:
    """The same data written as the Newton–Euler equations about the body point ``r`` instead of the origin.

    The regressor (2.10) holds about any body point: with ``a_r = a_o + omega_dot x r + omega x (omega x r)``
    the acceleration of ``r`` and the torque about ``r``, ``tau_r = tau_o - r x f``, its parameters are
    ``[m, m (c - r), J_r]``. Least squares on these rows weighs the equations differently: with ``r`` near
    the centre of mass, the torque rows no longer carry ``m (c - o) x a``, so the differentiated position
    noise in ``a`` hardly enters them. :func:`origin_transform` maps the parameters back.
    """
    r = np.asarray(point_m, dtype=float)
    if r.shape != (3,) or not np.all(np.isfinite(r)):
        raise IdentificationError(
            f"reference point must be 3 finite numbers (m, body frame), got {point_m!r}"
        )
    a_r = motion.a_minus_g + np.cross(motion.omega_dot, r) + np.cross(motion.omega, np.cross(motion.omega, r))
    w = np.array(motion.wrench, dtype=float)
    w[:, 3:] -= np.cross(r, w[:, :3])
    return Motion(motion.index, a_r, motion.omega, motion.omega_dot, w)


def origin_transform(point_m: Any) -> np.ndarray:
    """The 10x10 matrix ``T`` with ``theta_o = T theta_r``: parameters about the body point ``r`` to those
    about the origin (``m c = m (c - r) + m r``; ``J_o = J_r - [h x][r x] - [r x][h x] - m [r x]^2`` with
    ``h = m (c - r)``, the parallel-axis theorem (2.5) applied twice)."""
    r = np.asarray(point_m, dtype=float)
    Sr = batch_skew(r[None, :])[0]

    def move(th: np.ndarray) -> np.ndarray:
        m, h = th[0], th[1:4]
        J = np.array([[th[4], th[5], th[6]], [th[5], th[7], th[8]], [th[6], th[8], th[9]]])
        Sh = batch_skew(h[None, :])[0]
        Jo = J - Sh @ Sr - Sr @ Sh - m * Sr @ Sr
        return np.concatenate([[m], h + m * r, Jo[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]])

    return np.column_stack([move(e) for e in np.eye(10)])


def moved_to_origin(result: IdentificationResult, T: np.ndarray, cov: np.ndarray) -> IdentificationResult:
    """``result`` (about a body point) about the origin: ``theta_o = T theta``, standard errors from the
    covariance ``cov`` of theta mapped by ``T`` (:func:`origin_transform`), consistency re-checked."""
    theta = T @ result.theta
    se = np.sqrt(np.maximum(np.diag(T @ cov @ T.T), 0.0))
    ok = is_physically_consistent(theta)
    return dataclasses.replace(
        result, theta=theta, std_error=se, physically_consistent=ok, unconstrained_consistent=ok
    )
