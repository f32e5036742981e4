"""Unit quaternions and SO(3): products, rotation matrices, kinematics and the exponential map.

Convention (see :mod:`workbench`): ``q = (q0, qx, qy, qz)``, scalar first, Hamilton product, and
``R(q)`` maps body coordinates to inertial coordinates. The thesis writes the attitude as
``beta = (beta0, b)`` and its Appendix A uses the same product, so

* ``quat_multiply(p, q) = (p0 q0 - p.q, p0 q + q0 p + p x q)``                        (A.103)
* ``quat_conjugate(q) = (q0, -q)``, the inverse of a unit quaternion                      (A.104)
* ``R(q) = I + 2 q0 [q x] + 2 [q x]^2``                                                    (A.100)
* ``d/dt q = 1/2 [-b^T; q0 I - [b x]] omega``, omega in the inertial frame                (A.102)
* ``d/dt q = 1/2 [-b^T; q0 I + [b x]] omega_B``, omega_B = R^T omega in the body frame.

Every function accepts CasADi ``SX``, ``MX`` or ``DM`` (and returns the same kind) or plain numbers and
array-likes (and returns a ``numpy.ndarray``: shape ``(4,)`` for quaternions, ``(3,)`` for vectors,
``(3, 3)`` for matrices).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

import casadi as ca
import numpy as np

from workbench.core.tolerances import SMALL_ANGLE_SQ

__all__ = [
    "batch_conjugate",
    "batch_exp",
    "batch_log",
    "batch_multiply",
    "batch_rotate_to_body",
    "batch_rotation_matrices",
    "batch_sign_continuous",
    "batch_skew",
    "integrate_body",
    "integrate_inertial",
    "kinematics_body",
    "kinematics_inertial",
    "quat_conjugate",
    "quat_exp",
    "quat_from_rotation_matrix",
    "quat_log",
    "quat_multiply",
    "quat_normalize",
    "random_unit_quaternions",
    "rotation_matrix",
    "skew",
]

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)
F = TypeVar("F", bound=Callable[..., Any])


def _is_symbolic(x: Any) -> bool:
    return isinstance(x, _CASADI_TYPES)


def _numeric_friendly(func: F) -> F:
    """Let a function written with CasADi operations take and return plain numbers.

    If no argument is a CasADi object, array-like arguments are converted to ``DM`` (a column for 1-D
    input), the function is evaluated, and the result is returned as a NumPy array (vectors flattened).
    """

    @functools.wraps(func)
    def wrapper(*args: Any) -> Any:
        if any(_is_symbolic(a) for a in args):
            return func(*args)
        converted = [
            ca.DM(np.asarray(a, dtype=float).reshape(-1, 1)) if np.ndim(a) <= 1 else ca.DM(a) for a in args
        ]
        out = np.array(func(*converted), dtype=float)
        return out.ravel() if out.shape[1] == 1 else out

    return wrapper  # type: ignore[return-value]


def _col(v: Any, n: int, name: str) -> Any:
    if v.shape == (1, n):
        v = v.T
    if v.shape != (n, 1):
        raise ValueError(f"{name}: expected a {n}-vector, got shape {v.shape}")
    return v


@_numeric_friendly
def skew(a: Any) -> Any:
    """Skew-symmetric matrix ``[a x]`` of (2.8), so that ``[a x] b = a x b``.

    Parameters
    ----------
    a : 3-vector
        Any vector quantity (units carry through).

    Returns
    -------
    3x3 matrix
    """
    a = _col(a, 3, "skew")
    z = ca.DM.zeros(1, 1) if isinstance(a, ca.DM) else 0
    return ca.vertcat(
        ca.horzcat(z, -a[2], a[1]),
        ca.horzcat(a[2], z, -a[0]),
        ca.horzcat(-a[1], a[0], z),
    )


@_numeric_friendly
def quat_multiply(p: Any, q: Any) -> Any:
    """Hamilton product ``p (x) q`` (A.103): the rotation q followed by p.

    Parameters
    ----------
    p, q : 4-vectors
        Quaternions ``(scalar, vector)``, dimensionless.
    """
    p = _col(p, 4, "quat_multiply p")
    q = _col(q, 4, "quat_multiply q")
    p0, pv = p[0], p[1:4]
    q0, qv = q[0], q[1:4]
    return ca.vertcat(p0 * q0 - ca.dot(pv, qv), p0 * qv + q0 * pv + ca.cross(pv, qv))


@_numeric_friendly
def quat_conjugate(q: Any) -> Any:
    """Conjugate ``(q0, -q)``; the inverse of a unit quaternion (A.104)."""
    q = _col(q, 4, "quat_conjugate")
    return ca.vertcat(q[0], -q[1:4])


@_numeric_friendly
def quat_normalize(q: Any) -> Any:
    """Scale ``q`` to unit norm (a projection onto the unit sphere S^3)."""
    q = _col(q, 4, "quat_normalize")
    return q / ca.norm_2(q)


@_numeric_friendly
def rotation_matrix(q: Any) -> Any:
    """Rotation matrix ``R(q) = I + 2 q0 [b x] + 2 [b x]^2`` (A.100), body to inertial.

    Exact for unit ``q``; for a non-unit ``q`` the result is not orthonormal (normalise first).
    """
    q = _col(q, 4, "rotation_matrix")
    b = q[1:4]
    bx = skew(b)
    return ca.DM.eye(3) + 2 * q[0] * bx + 2 * ca.mtimes(bx, bx)


@_numeric_friendly
def kinematics_inertial(q: Any, omega: Any) -> Any:
    """Quaternion rate for an angular velocity in the inertial frame (A.102), 1/s.

    ``d/dt q = 1/2 [-b^T; q0 I - [b x]] omega = 1/2 (0, omega) (x) q``.

    Parameters
    ----------
    q : 4-vector
        Attitude, body to inertial.
    omega : 3-vector
        Angular velocity in inertial coordinates, rad/s.
    """
    q = _col(q, 4, "kinematics_inertial q")
    omega = _col(omega, 3, "kinematics_inertial omega")
    b = q[1:4]
    return 0.5 * ca.vertcat(-ca.dot(b, omega), q[0] * omega - ca.cross(b, omega))


@_numeric_friendly
def kinematics_body(q: Any, omega_body: Any) -> Any:
    """Quaternion rate for an angular velocity in the body frame, 1/s.

    ``d/dt q = 1/2 [-b^T; q0 I + [b x]] omega_B = 1/2 q (x) (0, omega_B)``.

    Parameters
    ----------
    q : 4-vector
        Attitude, body to inertial.
    omega_body : 3-vector
        Angular velocity in body coordinates, rad/s.
    """
    q = _col(q, 4, "kinematics_body q")
    w = _col(omega_body, 3, "kinematics_body omega_body")
    b = q[1:4]
    return 0.5 * ca.vertcat(-ca.dot(b, w), q[0] * w + ca.cross(b, w))


@_numeric_friendly
def quat_exp(phi: Any) -> Any:
    """Unit quaternion of the rotation vector ``phi`` (rad): ``(cos(|phi|/2), sin(|phi|/2) phi/|phi|)``.

    Uses the Taylor series below |phi|^2 = ``SMALL_ANGLE_SQ`` so that it is smooth (and its CasADi
    derivatives are finite) at zero.
    """
    phi = _col(phi, 3, "quat_exp")
    th2 = ca.dot(phi, phi)
    th = ca.sqrt(th2 + (th2 < SMALL_ANGLE_SQ))  # avoid sqrt(0) in the branch that is not taken
    c_big = ca.cos(th / 2)
    s_big = ca.sin(th / 2) / th
    c_small = 1 - th2 / 8 + th2**2 / 384
    s_small = 0.5 - th2 / 48 + th2**2 / 3840
    small = th2 < SMALL_ANGLE_SQ
    c = ca.if_else(small, c_small, c_big)
    s = ca.if_else(small, s_small, s_big)
    return ca.vertcat(c, s * phi)


@_numeric_friendly
def quat_log(q: Any) -> Any:
    """Rotation vector (rad) of a unit quaternion, the inverse of :func:`quat_exp`.

    Returns the vector of length in ``[0, pi]`` (the shorter of the two rotations ``q`` and ``-q``).
    """
    q = _col(q, 4, "quat_log")
    sgn = ca.if_else(q[0] >= 0, 1, -1)
    q0 = sgn * q[0]
    v = sgn * q[1:4]
    s2 = ca.dot(v, v)
    s = ca.sqrt(s2 + (s2 < SMALL_ANGLE_SQ))
    big = 2 * ca.atan2(s, q0) / s
    small = 2 / q0 * (1 - s2 / (3 * q0**2))
    return ca.if_else(s2 < SMALL_ANGLE_SQ, small, big) * v


@_numeric_friendly
def integrate_body(q: Any, omega_body: Any, dt: Any) -> Any:
    """One step on the unit sphere for a constant body-frame angular velocity: ``q (x) exp(omega_B dt)``.

    Exact for constant ``omega_body`` (rad/s) over the step ``dt`` (s); the result has unit norm up to
    rounding whenever ``q`` has.
    """
    q = _col(q, 4, "integrate_body q")
    w = _col(omega_body, 3, "integrate_body omega_body")
    return quat_multiply(q, quat_exp(w * dt))


@_numeric_friendly
def integrate_inertial(q: Any, omega: Any, dt: Any) -> Any:
    """One step on the unit sphere for a constant inertial angular velocity: ``exp(omega dt) (x) q``."""
    q = _col(q, 4, "integrate_inertial q")
    w = _col(omega, 3, "integrate_inertial omega")
    return quat_multiply(quat_exp(w * dt), q)


def quat_from_rotation_matrix(R: Any) -> np.ndarray:
    """Unit quaternion (q0 >= 0) of a numeric rotation matrix (Shepperd's method, numerically robust)."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"quat_from_rotation_matrix: expected a 3x3 matrix, got shape {R.shape}")
    tr = np.trace(R)
    cands = np.array([tr, R[0, 0], R[1, 1], R[2, 2]])
    i = int(np.argmax(cands))
    if i == 0:
        q0 = 0.5 * np.sqrt(1 + tr)
        q = np.array(
            [
                q0,
                (R[2, 1] - R[1, 2]) / (4 * q0),
                (R[0, 2] - R[2, 0]) / (4 * q0),
                (R[1, 0] - R[0, 1]) / (4 * q0),
            ]
        )
    else:
        j, k = (i % 3) + 1, ((i + 1) % 3) + 1
        a, b, c = i - 1, j - 1, k - 1
        qi = 0.5 * np.sqrt(1 + R[a, a] - R[b, b] - R[c, c])
        q = np.empty(4)
        q[0] = (R[c, b] - R[b, c]) / (4 * qi)
        q[i] = qi
        q[j] = (R[b, a] + R[a, b]) / (4 * qi)
        q[k] = (R[c, a] + R[a, c]) / (4 * qi)
    return q if q[0] >= 0 else -q


def random_unit_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` unit quaternions drawn uniformly on S^3 (rows), from a seeded generator."""
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


# ---- vectorised NumPy forms, for arrays of many quaternions (rows) -------------------------------------
# The functions above build CasADi expressions; these are their batch counterparts for logs and Monte-Carlo
# runs, tested against them in tests/test_quaternion.py.


def batch_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton products of the rows of ``p`` and ``q`` (shape ``(n, 4)``, broadcasting)."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    p0, pv = p[..., :1], p[..., 1:]
    q0, qv = q[..., :1], q[..., 1:]
    s = p0 * q0 - np.sum(pv * qv, axis=-1, keepdims=True)
    v = p0 * qv + q0 * pv + np.cross(pv, qv)
    return np.concatenate([s, v], axis=-1)


def batch_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugates of the rows of ``q``."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., :1], -q[..., 1:]], axis=-1)


def batch_exp(phi: np.ndarray) -> np.ndarray:
    """Unit quaternions of the rotation vectors in the rows of ``phi`` (rad), with the small-angle series."""
    phi = np.asarray(phi, dtype=float)
    th2 = np.sum(phi * phi, axis=-1, keepdims=True)
    small = th2 < SMALL_ANGLE_SQ
    th = np.sqrt(np.where(small, 1.0, th2))
    c = np.where(small, 1 - th2 / 8 + th2**2 / 384, np.cos(th / 2))
    s = np.where(small, 0.5 - th2 / 48 + th2**2 / 3840, np.sin(th / 2) / th)
    return np.concatenate([c, s * phi], axis=-1)


def batch_log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (rad, length in ``[0, pi]``) of the unit quaternions in the rows of ``q``."""
    q = np.asarray(q, dtype=float)
    sgn = np.where(q[..., :1] >= 0, 1.0, -1.0)
    q0, v = sgn * q[..., :1], sgn * q[..., 1:]
    s2 = np.sum(v * v, axis=-1, keepdims=True)
    small = s2 < SMALL_ANGLE_SQ
    s = np.sqrt(np.where(small, 1.0, s2))
    big = 2 * np.arctan2(s, q0) / s
    series = 2 / q0 * (1 - s2 / (3 * q0**2))
    return np.where(small, series, big) * v


def batch_rotation_matrices(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``R(q)`` (body to inertial) of the rows of ``q``, shape ``(n, 3, 3)``."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty((*q.shape[:-1], 3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def batch_rotate_to_body(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(q)^T v`` row by row: inertial vectors into body coordinates, by the sandwich ``q^* (0, v) q``.

    Parameters
    ----------
    q : ndarray, shape (n, 4)
        Unit attitudes (body to inertial), broadcasting against ``v``.
    v : ndarray, shape (n, 3)
        Vectors in inertial coordinates (units carry through).
    """
    v = np.asarray(v, dtype=float)
    vq = np.concatenate([np.zeros((*v.shape[:-1], 1)), v], axis=-1)
    return batch_multiply(batch_multiply(batch_conjugate(q), vq), q)[..., 1:]


def batch_sign_continuous(q: np.ndarray) -> np.ndarray:
    """The rows of ``q`` (shape ``(n, 4)``, in time order) with signs flipped so that neighbouring rows lie in
    the same hemisphere.

    ``q`` and ``-q`` are the same attitude; a sign flip between two samples would look like a full turn to a
    filter or a difference. The first row keeps its sign; row ``k`` is flipped when the number of negative
    dot products ``q_j . q_(j-1)``, ``j <= k``, is odd.
    """
    q = np.asarray(q, dtype=float)
    d = np.sum(q[1:] * q[:-1], axis=1)
    flips = np.concatenate([[0], np.cumsum(d < 0)]) % 2
    return np.where(flips[:, None] == 1, -q, q)


def batch_skew(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrices ``[v x]`` (see :func:`skew`) of the rows of ``v``, shape ``(n, 3, 3)``."""
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1])
    return np.stack(
        [
            np.stack([z, -v[..., 2], v[..., 1]], axis=-1),
            np.stack([v[..., 2], z, -v[..., 0]], axis=-1),
            np.stack([-v[..., 1], v[..., 0], z], axis=-1),
        ],
        axis=-2,
    )
