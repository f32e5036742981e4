"""The scaled error system of the torque atlas and the checks that it is the derived one.

``scaled_error_system`` is the nondimensional form (``mu = kv m``, ``t = (2 lambda / kv) t~``) of the derived
torque error system :func:`workbench.estimation.error_systems.torque_error_system_3d` for ``J = lambda I``::

    m'  = r (sigma n - e s),    e0' = -e . (m - e s),    e' = [e0 I + [e x]] (m - e s)

The residual functions check the scaling against the physical system (:func:`scaling_residual`), the
conjugacy of the printed form (3.29)/(4.60) (:func:`printed_conjugacy_residual`) and rotational equivariance
(:func:`equivariance_residual`); :func:`scaled_linearisation` is the tangent linearisation at the
equilibrium ``m = e = sigma n`` (moved by a body rotation ``omega``).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from workbench.estimation.error_systems import printed_torque_error_system_3d, torque_error_system_3d
from workbench.studies.atlas.numbers import TORQUE_AXIS, CellSpec

__all__ = [
    "equivariance_residual",
    "printed_conjugacy_residual",
    "scaled_error_system",
    "scaled_linearisation",
    "scaling_residual",
]


def scaled_error_system(
    r: Any, sigma: Any, omega: Any = None, hemisphere: bool = True, printed: bool = False
) -> tuple[ca.SX, ca.SX]:
    """The nondimensional error system ``(x, f)``, ``x = (m (3), e0, e (3))``, torque along ``z``.

    Parameters
    ----------
    r, sigma : float or SX
        ``kp / kv^2`` and the torque fraction.
    omega : 3-vector, optional
        Body angular velocity in scaled units ``(2 lambda / kv) omega`` (adds ``-e x omega`` to ``e'``).
    hemisphere : bool
        ``sgn(e0) = +1`` (polynomial, valid for ``e0 > 0``); else the thesis's sign.
    printed : bool
        Use the printed ``[e0 I - [e x]]`` of (3.29)/(4.60) instead of the derived ``+``.
    """
    x = ca.SX.sym("x", 7)
    m, e0, e = x[0:3], x[3], x[4:7]
    s = 1 if hemisphere else ca.if_else(e0 >= 0, 1, -1)
    u = m - e * s
    cross = -ca.cross(e, u) if printed else ca.cross(e, u)
    de = e0 * u + cross
    if omega is not None:
        de = de - ca.cross(
            e, ca.DM(np.asarray(omega, dtype=float)) if not isinstance(omega, ca.SX) else omega
        )
    f = ca.vertcat(r * (sigma * ca.DM(TORQUE_AXIS) - e * s), -ca.dot(e, u), de)
    return x, f


def _physical_to_scaled(spec: CellSpec, f_phys: ca.Function, xs: npt.NDArray[np.float64]) -> np.ndarray:
    """Scaled rate from the physical rate: ``m' = (2 lambda / kv^2) mu'``, ``q' = (2 lambda / kv) q_dot``."""
    kv, lam = spec.kv, spec.inertia
    phys = np.array(f_phys(np.concatenate([kv * xs[0:3], xs[3:7]]))).ravel()
    return np.concatenate([2 * lam / kv**2 * phys[0:3], 2 * lam / kv * phys[3:7]])


def scaling_residual(spec: CellSpec, n_points: int = 12, seed: int = 7, printed: bool = False) -> float:
    """Largest relative mismatch between the scaled system and the derived (or printed) physical one.

    Evaluates :func:`workbench.estimation.error_systems.torque_error_system_3d` (``printed``:
    :func:`~workbench.estimation.error_systems.printed_torque_error_system_3d` with the torque reversed, the
    conjugacy of the package notes) at random unit-quaternion states, maps it to scaled units and compares.
    """
    J = spec.inertia * np.eye(3)
    tau = spec.tau0 * TORQUE_AXIS
    if printed:
        sys = printed_torque_error_system_3d(J, spec.kp, spec.kv, tuple(-tau))
    else:
        sys = torque_error_system_3d(J, spec.kp, spec.kv, tuple(tau))
    f_phys = ca.Function("f_phys", [sys.states], [sys.f])
    x, f = scaled_error_system(spec.r, spec.sigma, hemisphere=False)
    f_scaled = ca.Function("f_scaled", [x], [f])
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(n_points):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        xs = np.concatenate([rng.standard_normal(3), q])
        if printed:
            xs_p = np.concatenate([-xs[0:3], [xs[3]], -xs[4:7]])
            a = -_physical_to_scaled(spec, f_phys, xs_p)
            a[3] = -a[3]
        else:
            a = _physical_to_scaled(spec, f_phys, xs)
        b = np.array(f_scaled(xs)).ravel()
        worst = max(worst, float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b))))))
    return worst


def printed_conjugacy_residual(r: float, sigma: float, n_points: int = 12, seed: int = 11) -> float:
    """Check that printed(sigma n) at ``(m, e0, e)`` equals the conjugate of derived(-sigma n) at ``(-m, e0,
    -e)``.

    Returns the largest absolute mismatch (0 up to rounding); with rotational equivariance this makes the
    printed (4.60) and derived atlases identical for ``J = lambda I``.
    """
    xp, fp = scaled_error_system(r, sigma, hemisphere=False, printed=True)
    xd, fd = scaled_error_system(r, -sigma, hemisphere=False)
    fpf = ca.Function("fp", [xp], [fp])
    fdf = ca.Function("fd", [xd], [fd])
    flip = np.array([-1, -1, -1, 1, -1, -1, -1], dtype=float)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(n_points):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        xs = np.concatenate([rng.standard_normal(3), q])
        a = np.array(fpf(xs)).ravel()
        b = flip * np.array(fdf(flip * xs)).ravel()
        worst = max(worst, float(np.max(np.abs(a - b))))
    return worst


def equivariance_residual(r: float, sigma: float, seed: int = 5) -> float:
    """``f(R x; R n) - R f(x; n)`` for a random rotation ``R`` (rotational equivariance for ``J = lambda
    I``)."""
    rng = np.random.default_rng(seed)
    R, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    R = R * np.sign(np.linalg.det(R))
    n = rng.standard_normal(3)
    n /= np.linalg.norm(n)

    def rhs(x: np.ndarray, axis: np.ndarray) -> np.ndarray:
        m, e0, e = x[0:3], x[3], x[4:7]
        s = 1.0 if e0 >= 0 else -1.0
        u = m - e * s
        return np.concatenate([r * (sigma * axis - e * s), [-e @ u], e0 * u + np.cross(e, u)])

    worst = 0.0
    for _ in range(8):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        x = np.concatenate([rng.standard_normal(3), q])
        xr = np.concatenate([R @ x[0:3], [x[3]], R @ x[4:7]])
        a = rhs(xr, R @ n)
        b = rhs(x, n)
        b = np.concatenate([R @ b[0:3], [b[3]], R @ b[4:7]])
        worst = max(worst, float(np.max(np.abs(a - b))))
    return worst


def scaled_linearisation(r: float, sigma: float, omega: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """Tangent linearisation ``A`` (6x6, coordinates ``(m, e)``, ``e0 = sqrt(1 - |e|^2)``) and the
    equilibrium.

    Computed by CasADi differentiation of the reduced hemisphere system. With ``omega`` the equilibrium moves
    to ``e = sigma n``, ``m = sigma n + [e0 I + [e x]]^-1 (e x omega)`` (derived in the module notes of the
    rotating-body section of the report).
    """
    z = ca.SX.sym("z", 6)
    m, e = z[0:3], z[3:6]
    e0 = ca.sqrt(1 - ca.dot(e, e))
    u = m - e
    de = e0 * u + ca.cross(e, u)
    if omega is not None:
        de = de - ca.cross(e, ca.DM(np.asarray(omega, dtype=float)))
    f = ca.vertcat(r * (sigma * ca.DM(TORQUE_AXIS) - e), de)
    c = math.sqrt(1 - sigma**2)
    e_eq = sigma * TORQUE_AXIS
    if omega is None:
        m_eq = e_eq.copy()
    else:
        M = c * np.eye(3) + np.array([[0, -e_eq[2], e_eq[1]], [e_eq[2], 0, -e_eq[0]], [-e_eq[1], e_eq[0], 0]])
        m_eq = e_eq + np.linalg.solve(M, np.cross(e_eq, np.asarray(omega, dtype=float)))
    zeq = np.concatenate([m_eq, e_eq])
    A = np.array(ca.Function("A", [z], [ca.jacobian(f, z)])(zeq))
    res = np.array(ca.Function("f", [z], [f])(zeq)).ravel()
    if np.max(np.abs(res)) > 1e-12:
        raise ValueError(
            f"scaled_linearisation: equilibrium residual {np.max(np.abs(res)):.3g} (r={r}, sigma={sigma})"
        )
    return A, zeq
