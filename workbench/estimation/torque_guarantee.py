"""Direction-robust certified regions of attraction of the 3-D torque estimator with a general inertia.

The derived error system :func:`workbench.estimation.error_systems.torque_error_system_3d` (hemisphere
``sgn(e0) = +1``, body at rest) is scaled with ``lambda_ref`` = the LARGEST principal moment of ``J``
(kg m^2), ``Jn = J / lambda_ref``, ``W = Jn^-1``, ``m = mu / kv``, ``t = (2 lambda_ref / kv) t~``,
``r = kp / kv^2`` and ``p = e* = (2/kp) J tau0`` (``|p| = sigma``, the torque fraction)::

    m' = r W (p - e),    e0' = -e^T W (m - e),    e' = [e0 I + [e x]] W (m - e)

and shifted to the equilibrium ``m = e = p``, ``e0 = c = sqrt(1 - sigma^2)``: ``m = p + dm``, ``e = p + de``,
``e0 = c + dx0``. The torque DIRECTION is a variable of the polynomial programme: the ten variables are
``(dm, dx0, de, p)`` with ``p' = 0`` and ``|p|^2 = sigma^2``, so one SOS certificate
(:func:`workbench.lyapunov.robust_decrease.certify_decrease`) proves, for EVERY torque direction at once,

    V' <= -eps |z|^2  on  {V <= rho} cap S^3 cap {e0 >= 0},    V = z^T P z,  z = (dm, de),

and the sublevel set stays in ``|e| < 1`` (``sigma + sqrt(rho lambda_max((P^-1)_ee)) < 1``), so it never
meets ``e0 = 0`` and lies in the region of attraction of the equilibrium of every direction. The unit
sphere is written without its constant term (``2 c dx0 + dx0^2 + 2 p.de + |de|^2 = 0``, using
``|p|^2 = sigma^2``), so the certificate is exact for the sphere of radius ``sqrt(c^2 + sigma^2)`` with the
float ``c`` taken exactly (equal to 1 up to rounding), which the field leaves invariant; likewise ``W`` is the
float inverse of ``Jn``.

Multipliers: ``s1`` (level) and ``s2`` (hemisphere) are SOS quadratic forms in the seven shifts, the sphere's
``lam_h`` is free of degree <= 2 with a shift in every monomial, the direction's ``lam_p`` a free quadratic
form in the shifts (the ``vanishing`` rule of :mod:`workbench.lyapunov.robust_decrease`). This loses nothing
against quadratic forms in all ten variables: the SOS expression vanishes on the whole equilibrium set
``{shifts = 0, |p| = sigma}``, which forces the ``p``-only block of ``s1`` and ``s2`` to vanish on the
direction sphere, hence (a quadratic form) to be zero, hence (PSD) their ``p``-shift blocks too; the
remaining low-order parts of ``lam_h`` and ``lam_p`` are multiples of the constraints (zero on the set).
The same vanishing makes a Gram matrix over monomials without a shift singular, so they are dropped.

The constant ``P`` is FOUND from sampled directions only (common Lyapunov matrices of the linearisations
over a Fibonacci sphere plus the principal axes, at several fractions of the largest common decay rate,
:func:`common_lyapunov_matrices`, or the atlas's closed-form ``V_a``, exact for ``W = I``); the certificate
then covers all directions. Physical radii are in
:mod:`workbench.estimation.torque_guarantee_units`.

Principal axes and symmetry
---------------------------
:func:`certify_direction_robust_region` (without a given ``P``) works in the principal axes of ``J``
(:func:`principal_axes`), where ``W`` is diagonal. There the half-turns about the axes
(:data:`PRINCIPAL_HALF_TURNS`) are sign symmetries of the system, the sphere, the hemisphere and the
direction set, and the candidates are taken invariant (:func:`invariant_matrix_basis`: an average over the
group loses no LMI solution). Declared to the engine (:mod:`workbench.lyapunov.sign_symmetry`) they split the
56 x 56 Gram matrix of the decrease condition into four blocks of 13 to 17, the same certificates at about a
tenth of the time. The region is then stated in the body axes (``P -> T P T^T``, ``T = diag(R, R)``) and
its definiteness and ``|e| < 1`` checks are repeated exactly there. The certificate is exact for the
principal-axis system with the float moments, as the body-axis one was exact for the float inverse of
``J``; the reconstruction residual ``|R diag R^T - J| / |J|`` (about 1e-16) is in the certificate summary.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Any

import casadi as ca
import clarabel
import numpy as np
import scipy.sparse as sp

from workbench.core.errors import BadInputError
from workbench.core.sphere_sampling import directions_with_axes
from workbench.core.tolerances import CANDIDATE_LMI_RESIDUAL_REL, LYAPUNOV_EPSILON
from workbench.estimation.error_systems import torque_error_system_3d
from workbench.lyapunov.certificate import exact_positive_definite, verified_positive_definite
from workbench.lyapunov.level_search import largest_certified_level
from workbench.lyapunov.robust_decrease import DecreaseProblem, certify_decrease, decrease_problem

__all__ = [
    "GeneralTorqueSystem",
    "TorqueRegion",
    "analytic_lyapunov_matrix",
    "certify_direction_robust_region",
    "common_lyapunov_matrix",
    "general_torque_system",
    "linearisation",
    "max_real_eigenvalue",
    "sampled_level_bound",
    "scaling_residual",
    "stays_off_equator",
]

log = logging.getLogger(__name__)

#: Directions of the Fibonacci sphere used to FIND ``P`` and to sample local stability (plus the
#: principal axes of ``J``, both signs).
N_DIRECTIONS = 48
#: Condition-number cap while bisecting the common decay rate of the linearisations.
KAPPA_MAX = 100.0
#: Fraction of the largest common decay rate kept when minimising the condition number of ``P``.
DECAY_FRACTION = 0.8
#: Decay fractions of the LMI candidates the region search compares (by their sampled-bound balls, then the
#: certified ones): a smaller fraction trades decay margin for a rounder ellipsoid, which certified larger
#: regions on the thesis bodies at low torque (0.5 against 0.8: 291 against 248 rad/s at sigma = 0.1).
CANDIDATE_DECAY_FRACTIONS: tuple[float, ...] = (0.2, 0.35, 0.5, 0.65, 0.8)
#: Relative resolution of the decay-rate bisection.
DECAY_REL_TOL = 0.02
#: Relative safety on the ``|e| < 1`` bound of a level set (a level is accepted below ``(1 - this)`` of it).
E_BOUND_SAFETY = 1e-9


def _inertia(J: Any) -> np.ndarray:
    Jm = np.asarray(J, dtype=float)
    if Jm.shape != (3, 3) or not np.all(np.isfinite(Jm)) or not np.array_equal(Jm, Jm.T):
        raise BadInputError(f"expected a finite symmetric 3x3 inertia (kg m^2), got {J!r}")
    if np.linalg.eigvalsh(Jm)[0] <= 0:
        raise BadInputError(
            f"the inertia must be positive definite, moments {np.linalg.eigvalsh(Jm).tolist()}"
        )
    return Jm


@dataclass(frozen=True)
class GeneralTorqueSystem:
    """The scaled, shifted torque error system with the torque direction as a variable (module notes).

    Attributes
    ----------
    J : numpy.ndarray
        Inertia, kg m^2.
    kp, kv : float
        Gains, kg^2 m^4 s^-2 and N m s.
    sigma : float
        Torque fraction ``|J tau0| / (kp/2)``.
    lambda_ref : float
        Largest principal moment of ``J`` (kg m^2): the time scale ``t = (2 lambda_ref / kv) t~``.
    W : numpy.ndarray
        ``(J / lambda_ref)^-1`` (dimensionless, float).
    r, c : float
        ``kp / kv^2`` and ``sqrt(1 - sigma^2)``.
    x : casadi.SX
        ``(dm (3), dx0, de (3), p (3))``.
    f : casadi.SX
        Scaled rates (zero for ``p``).
    z : casadi.SX
        ``(dm, de)``.
    sphere, direction, hemisphere : casadi.SX
        ``2 c dx0 + dx0^2 + 2 p.de + |de|^2 = 0``, ``|p|^2 - sigma^2 = 0`` and ``c + dx0 >= 0``.
    """

    J: np.ndarray
    kp: float
    kv: float
    sigma: float
    lambda_ref: float
    W: np.ndarray
    r: float
    c: float
    x: ca.SX = field(repr=False)
    f: ca.SX = field(repr=False)
    z: ca.SX = field(repr=False)
    sphere: ca.SX = field(repr=False)
    direction: ca.SX = field(repr=False)
    hemisphere: ca.SX = field(repr=False)


def general_torque_system(J: Any, kp: float, kv: float, sigma: float) -> GeneralTorqueSystem:
    """The scaled polynomial system with the torque direction ``p`` as variables (module notes).

    Parameters
    ----------
    J : array_like, shape (3, 3)
        Observer inertia about the centre of mass, kg m^2 (symmetric positive definite).
    kp : float
        Orientation stiffness gain, kg^2 m^4 s^-2.
    kv : float
        Damping gain, N m s.
    sigma : float
        Torque fraction in ``[0, 1)``.

    Returns
    -------
    GeneralTorqueSystem
    """
    Jm = _inertia(J)
    if not (math.isfinite(kp) and kp > 0 and math.isfinite(kv) and kv > 0):
        raise BadInputError(f"kp (kg^2 m^4 s^-2) and kv (N m s) must be > 0, got kp={kp!r}, kv={kv!r}")
    if not (math.isfinite(sigma) and 0 <= sigma < 1):
        raise BadInputError(f"the torque fraction sigma must be in [0, 1), got {sigma!r}")
    lam = float(np.linalg.eigvalsh(Jm)[-1])
    W = np.linalg.inv(Jm / lam)
    W = 0.5 * (W + W.T)
    r = kp / kv**2
    c = math.sqrt(1 - sigma**2)
    x = ca.SX.sym("x", 10)
    dm, dx0, de, p = x[0:3], x[3], x[4:7], x[7:10]
    Wd = ca.DM(W)
    m, e0, e = p + dm, c + dx0, p + de
    u = ca.mtimes(Wd, m - e)
    f = ca.vertcat(r * ca.mtimes(Wd, p - e), -ca.dot(e, u), e0 * u + ca.cross(e, u), ca.SX.zeros(3))
    sphere = 2 * c * dx0 + dx0**2 + 2 * ca.dot(p, de) + ca.sumsqr(de)
    return GeneralTorqueSystem(
        Jm,
        float(kp),
        float(kv),
        float(sigma),
        lam,
        W,
        r,
        c,
        x,
        f,
        ca.vertcat(dm, de),
        sphere,
        ca.sumsqr(p) - sigma**2,
        e0,
    )


def scaling_residual(system: GeneralTorqueSystem, n_points: int = 12, seed: int = 7) -> float:
    """Largest relative mismatch between the scaled system and the DERIVED physical one.

    At random unit-quaternion states (``e0 >= 0``) and random torque directions ``d`` (``p = sigma d``,
    ``tau0 = (kp/2) J^-1 p``, N m) the rates of :func:`~workbench.estimation.error_systems.
    torque_error_system_3d` (hemisphere) are mapped to scaled units (``m' = (2 lambda_ref / kv^2) mu_dot``,
    ``q' = (2 lambda_ref / kv) q_dot``) and compared with ``system.f`` at the shifted point.
    """
    tau = ca.SX.sym("tau", 3)
    phys = torque_error_system_3d(system.J, system.kp, system.kv, tau, hemisphere=True)
    f_phys = ca.Function("f_phys", [phys.states, tau], [phys.f])
    f_scaled = ca.Function("f_scaled", [system.x], [system.f])
    rng = np.random.default_rng(seed)
    Jinv = np.linalg.inv(system.J)
    kv, lam, worst = system.kv, system.lambda_ref, 0.0
    for _ in range(n_points):
        d = rng.standard_normal(3)
        p = system.sigma * d / np.linalg.norm(d)
        q = rng.standard_normal(4)
        q *= np.sign(q[0]) / np.linalg.norm(q)
        m = rng.standard_normal(3)
        rate = np.array(f_phys(np.concatenate([kv * m, q]), 0.5 * system.kp * Jinv @ p)).ravel()
        a = np.concatenate([2 * lam / kv**2 * rate[0:3], 2 * lam / kv * rate[3:7]])
        xs = np.concatenate([m - p, [q[0] - system.c], q[1:4] - p, p])
        b = np.array(f_scaled(xs)).ravel()
        worst = max(worst, float(np.max(np.abs(a - b[0:7])) / max(1.0, float(np.max(np.abs(b))))))
    return worst


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def linearisation(system: GeneralTorqueSystem, p: np.ndarray) -> np.ndarray:
    """Tangent linearisation in ``(m, e)`` at ``m = e = p``: ``[[0, -r W], [M W, -M W]]``.

    ``M = c I + [p x]``; ``e0 = sqrt(1 - |e|^2)`` is eliminated (its derivative multiplies ``m - e = 0``).
    """
    MW = (system.c * np.eye(3) + _skew(np.asarray(p, dtype=float))) @ system.W
    return np.block([[np.zeros((3, 3)), -system.r * system.W], [MW, -MW]])


def max_real_eigenvalue(system: GeneralTorqueSystem, directions: np.ndarray | None = None) -> float:
    """Largest real part of the linearisation's eigenvalues over sampled directions (scaled 1/time).

    Positive: the equilibrium is unstable for some direction, so no direction-robust region exists
    (sampled numerical evidence, not a certificate).
    """
    dirs = directions_with_axes(N_DIRECTIONS, system.J) if directions is None else directions
    return max(float(np.max(np.linalg.eigvals(linearisation(system, system.sigma * d)).real)) for d in dirs)


def analytic_lyapunov_matrix() -> np.ndarray:
    """The atlas's ``V_a = 1/2 |dm|^2 + 1/2 |dm - de|^2`` as ``z^T Q z``, ``z = (dm, de)``.

    For ``W = I`` (``J = lambda I``) ``V_a' = -r |dm|^2 - (e0 - r) |dm - de|^2`` exactly; for a general
    ``W`` it is only a candidate.
    """
    i3 = np.eye(3)
    return np.block([[i3, -0.5 * i3], [-0.5 * i3, 0.5 * i3]])


def full_matrix_basis() -> list[np.ndarray]:
    """The 21 symmetric unit matrices of ``6 x 6``: any ``P`` is ``sum c_k B_k``."""
    out = []
    for j in range(6):
        for i in range(j + 1):
            b = np.zeros((6, 6))
            b[i, j] = b[j, i] = 1.0
            out.append(b)
    return out


def invariant_matrix_basis() -> list[np.ndarray]:
    """The 9 symmetric matrices invariant under the principal half-turns (:data:`PRINCIPAL_HALF_TURNS`).

    ``V = z^T P z`` is invariant iff ``P`` couples only the same axis of ``dm`` and ``de``: per axis ``k``
    the entries ``(dm_k, dm_k)``, ``(de_k, de_k)`` and ``(dm_k, de_k)``.
    """
    out = []
    for k in range(3):
        for i, j in ((k, k), (k + 3, k + 3), (k, k + 3)):
            b = np.zeros((6, 6))
            b[i, j] = b[j, i] = 1.0
            out.append(b)
    return out


def _half_turn(axis: int) -> tuple[int, ...]:
    """Signs of ``(dm, dx0, de, p)`` under the half-turn about principal axis ``axis``."""
    signs = [1] * 10
    for base in (0, 4, 7):
        for k in range(3):
            if k != axis:
                signs[base + k] = -1
    return tuple(signs)


#: Sign symmetries of the system in the principal axes of ``J``: the half-turns about the first two axes
#: (their product is the third's), as sign vectors on ``(dm, dx0, de, p)``. A half-turn ``R`` about a
#: principal axis commutes with a diagonal ``W`` and with the cross product (``det R = 1``), fixes ``e0``,
#: the sphere, the hemisphere and ``|p|``, so it maps the error system onto itself.
PRINCIPAL_HALF_TURNS: tuple[tuple[int, ...], ...] = (_half_turn(0), _half_turn(1))


def principal_axes(J: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(R, moments)``: ``J = R diag(moments) R^T`` (float ``eigh``), ``R`` a rotation (``det R = 1``)."""
    Jm = _inertia(J)
    moments, R = np.linalg.eigh(Jm)
    if np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    return R, moments


_SQRT2 = math.sqrt(2.0)
_IU, _JU = np.triu_indices(6)
_ORDER = np.lexsort((_IU, _JU))  # Clarabel's svec: upper triangle column by column
_IU, _JU = _IU[_ORDER], _JU[_ORDER]
_SCALE = np.where(_IU == _JU, 1.0, _SQRT2)


def _svec6(m: np.ndarray) -> np.ndarray:
    """Clarabel ``svec`` of symmetric ``6 x 6`` matrices (the last two axes)."""
    return m[..., _IU, _JU] * _SCALE


def _lmi_residual(As: list[np.ndarray], alpha: float, P: np.ndarray) -> float:
    """Worst violation of ``P >= I`` and ``-(A^T P + P A) - 2 alpha P >= 0``, relative to ``|P|`` (eigenvalues
    computed here from the returned ``P``, not the solver's status)."""
    scale = max(1.0, float(np.max(np.abs(np.linalg.eigvalsh(P)))))
    worst = max(0.0, 1.0 - float(np.linalg.eigvalsh(P)[0]))
    stack = np.array([-(A.T @ P + P @ A) - 2 * alpha * P for A in As])
    worst = max(worst, max(0.0, -float(np.min(np.linalg.eigvalsh(stack)))))
    return worst / scale


def _decay_lmi(
    As: list[np.ndarray], alpha: float, kappa_max: float, basis: list[np.ndarray] | None = None
) -> tuple[np.ndarray | None, float]:
    """``P >= I``, ``A_i^T P + P A_i <= -2 alpha P`` for every ``A_i``; minimise ``kappa`` (``P <= kappa I``,
    ``kappa <= kappa_max``) with ``P = sum c_k B_k`` over ``basis`` (default: every symmetric matrix).

    Clarabel's own API (a few hundred ``6 x 6`` cones; cvxpy's canonicalisation took 80 % of the time). The
    point is accepted only when its residuals (:func:`_lmi_residual`) are below
    :data:`~workbench.core.tolerances.CANDIDATE_LMI_RESIDUAL_REL`, whatever the solver's status says.
    Returns ``(P, kappa)`` or ``(None, inf)``.
    """
    B = np.array(full_matrix_basis() if basis is None else basis)
    nb = len(B)
    eye = np.eye(6)
    blocks_a: list[np.ndarray] = []
    blocks_b: list[np.ndarray] = []
    # P - I in S+ (Clarabel: s = b - A v)
    blocks_a.append(np.column_stack([-_svec6(B).T, np.zeros(21)]))
    blocks_b.append(-_svec6(eye))
    # kappa I - P in S+
    blocks_a.append(np.column_stack([_svec6(B).T, -_svec6(eye)]))
    blocks_b.append(np.zeros(21))
    for A in As:
        M = -(np.einsum("ji,kjl->kil", A, B) + np.einsum("kij,jl->kil", B, A)) - 2 * alpha * B
        blocks_a.append(np.column_stack([-_svec6(M).T, np.zeros(21)]))
        blocks_b.append(np.zeros(21))
    a_nonneg = np.zeros((1, nb + 1))
    a_nonneg[0, nb] = 1.0
    a_mat = sp.csc_matrix(np.vstack([a_nonneg, *blocks_a]))
    b_vec = np.concatenate([[kappa_max], *blocks_b])
    cones = [clarabel.NonnegativeConeT(1)] + [clarabel.PSDTriangleConeT(6)] * (2 + len(As))
    q = np.zeros(nb + 1)
    q[nb] = 1.0
    opts = clarabel.DefaultSettings()
    opts.verbose = False
    sol = clarabel.DefaultSolver(sp.csc_matrix((nb + 1, nb + 1)), q, a_mat, b_vec, cones, opts).solve()
    if str(sol.status) not in ("Solved", "AlmostSolved"):
        return None, math.inf
    v = np.asarray(sol.x, dtype=float)
    P = np.einsum("k,kij->ij", v[:nb], B)
    if not np.all(np.isfinite(P)) or _lmi_residual(As, alpha, P) > CANDIDATE_LMI_RESIDUAL_REL:
        return None, math.inf
    return P, float(v[nb])


def common_lyapunov_matrix(
    system: GeneralTorqueSystem, directions: np.ndarray | None = None, basis: list[np.ndarray] | None = None
) -> np.ndarray | None:
    """:func:`common_lyapunov_matrices` at the one decay fraction :data:`DECAY_FRACTION` (or None)."""
    found = common_lyapunov_matrices(system, directions, basis, (DECAY_FRACTION,))
    return found[0][1] if found else None


def common_lyapunov_matrices(
    system: GeneralTorqueSystem,
    directions: np.ndarray | None = None,
    basis: list[np.ndarray] | None = None,
    fractions: tuple[float, ...] = (DECAY_FRACTION,),
) -> list[tuple[float, np.ndarray]]:
    """A common quadratic Lyapunov matrix of the linearisations over sampled directions (numerical).

    The largest common decay rate ``alpha*`` (``A_i^T P + P A_i <= -2 alpha P``, ``I <= P <= KAPPA_MAX I``)
    is bisected, then ``kappa <= KAPPA_MAX`` is minimised at ``alpha = f alpha*`` for each decay fraction
    ``f`` of ``fractions`` (Clarabel): a solid decrease margin with a well-conditioned ``P`` (a tiny margin,
    e.g. ``P`` near ``I``, gives tiny certified levels; a margin near ``alpha*`` a thin ellipsoid). Returns
    ``(f, P)`` for each fraction solved (empty when no common matrix exists). Only candidates: the SOS
    certificate decides. ``basis`` restricts ``P`` to a linear span (e.g. :func:`invariant_matrix_basis`).
    """
    dirs = directions_with_axes(N_DIRECTIONS, system.J) if directions is None else directions
    As = [linearisation(system, system.sigma * d) for d in dirs]
    # the common decay rate cannot exceed any A_i's: alpha* <= -max Re(eig)
    hi = -max(float(np.max(np.linalg.eigvals(A).real)) for A in As)
    if hi <= 0:
        return []
    lo, P_lo = 0.0, _decay_lmi(As, 0.0, KAPPA_MAX, basis)[0]
    if P_lo is None:
        return []
    while hi - lo > DECAY_REL_TOL * hi:
        mid = 0.5 * (lo + hi)
        P_mid = _decay_lmi(As, mid, KAPPA_MAX, basis)[0]
        if P_mid is not None:
            lo, P_lo = mid, P_mid
        else:
            hi = mid
    out: list[tuple[float, np.ndarray]] = []
    for frac in fractions:
        P, _ = _decay_lmi(As, frac * lo, KAPPA_MAX, basis)
        if P is not None:
            out.append((frac, P))
    # the bisection's last feasible matrix if every final solve fails (a solver accident)
    return out or [(1.0, P_lo)]


def max_e_norm(P: np.ndarray, rho: float, sigma: float) -> float:
    """Upper bound on ``|e|`` over ``{z^T P z <= rho}``: ``sigma + sqrt(rho lambda_max((P^-1)_ee))``."""
    Pinv = np.linalg.inv(P)
    return sigma + math.sqrt(rho * float(np.linalg.eigvalsh(Pinv[3:6, 3:6])[-1])) * (1 + E_BOUND_SAFETY)


def stays_off_equator(P: np.ndarray, rho: float, sigma: float) -> bool:
    """Exact check that ``{z^T P z <= rho}`` keeps ``|e| < 1`` (so it never meets ``e0 = 0``).

    ``|e| <= sigma + |de|`` and ``max |de|^2 = rho lambda_max((P^-1)_ee)`` on the set, which is below
    ``(1 - sigma)^2`` iff ``P - rho / (1 - sigma)^2 diag(0, 0, 0, 1, 1, 1)`` is positive definite (Schur
    complement); that matrix is checked in rational arithmetic (the float ``P``, ``rho``, ``sigma`` taken
    exactly).
    """
    if not 0 <= sigma < 1 or rho <= 0:
        return False
    t = Fraction(rho) / (1 - Fraction(sigma)) ** 2
    M = [[Fraction(float(P[i, j])) for j in range(6)] for i in range(6)]
    for i in range(3, 6):
        M[i][i] -= t
    return exact_positive_definite(M)


def _e_bound_level(P: np.ndarray, sigma: float) -> float:
    """Largest level whose set stays in ``|e| < 1`` by :func:`max_e_norm` (slightly reduced)."""
    lam = float(np.linalg.eigvalsh(np.linalg.inv(P)[3:6, 3:6])[-1])
    return (1 - sigma) ** 2 / lam * (1 - 4 * E_BOUND_SAFETY)


def sampled_level_bound(system: GeneralTorqueSystem, P: np.ndarray, seed: int = 3, n: int = 40000) -> float:
    """Smallest ``V`` at sampled states with ``V' >= 0`` over sampled directions: an upper bound on any
    certified level (``inf`` when no sampled state has ``V' >= 0``).

    Half the states are spread over the hemisphere (``m`` about ``p``), half are near the equilibrium.
    """
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((3, n))
    p = system.sigma * d / np.linalg.norm(d, axis=0)
    q = rng.standard_normal((4, n))
    q /= np.linalg.norm(q, axis=0)
    q *= np.where(q[0] < 0, -1.0, 1.0)
    half = n // 2
    # near the equilibrium: e = p + small, e0 from the sphere
    de = rng.standard_normal((3, n - half)) * rng.uniform(0, 1, n - half) ** 2
    e_near = p[:, half:] + de
    ok = np.sum(e_near**2, axis=0) < 1
    e_near[:, ~ok] = p[:, half:][:, ~ok]
    q[1:4, half:] = e_near
    q[0, half:] = np.sqrt(np.maximum(0.0, 1 - np.sum(e_near**2, axis=0)))
    m = p + rng.standard_normal((3, n)) * rng.uniform(0, 1, n) ** 2
    e0, e = q[0], q[1:4]
    u = system.W @ (m - e)
    fm = system.r * system.W @ (p - e)
    fe = e0 * u + np.cross(e.T, u.T).T
    zz = np.concatenate([m - p, e - p])
    dz = np.concatenate([fm, fe])
    V = np.einsum("in,ij,jn->n", zz, P, zz)
    Vd = 2 * np.einsum("in,ij,jn->n", zz, P, dz)
    bad = (Vd >= 0) & (V > 1e-10)
    return float(np.min(V[bad])) if np.any(bad) else math.inf


@dataclass(frozen=True)
class TorqueRegion:
    """A direction-robust region of attraction ``{z^T P z <= rho}`` (scaled coordinates, every direction).

    Attributes
    ----------
    J : numpy.ndarray
        Inertia, kg m^2.
    kp, kv, sigma : float
        Gains (kg^2 m^4 s^-2, N m s) and torque fraction.
    lambda_ref : float
        Largest principal moment of ``J`` (kg m^2), the time scale.
    r : float
        ``kp / kv^2``.
    P : numpy.ndarray
        ``(6, 6)`` matrix in ``z = (dm, de)``.
    candidate : str
        ``"lmi (decay f alpha*)"`` (the LMI candidate at decay fraction ``f``), ``"analytic"`` or ``"given"``.
    rho : float
        Largest level validated (0 if none).
    validated : bool
        An SOS certificate at ``rho`` passed the exact check, ``P`` is verifiably positive definite and the
        set stays in ``|e| < 1``.
    P_positive_definite : bool
        ``P - eps I`` verifiably positive definite (rigorous floating-point Cholesky test), so ``V >= eps
        |z|^2``.
    level_upper_bound : float
        Sampled upper bound on any level of this ``P`` (:func:`sampled_level_bound`); ``inf`` if none found.
    e_bound_level : float
        Largest level with the set in ``|e| < 1``.
    locally_stable_sampled : bool
        Every sampled direction's linearisation is Hurwitz (numerical evidence).
    max_real_eigenvalue : float
        Largest real part over the sampled directions (scaled units).
    n_solves : int
    solve_time_s : float
        Wall time of the SOS solves plus exact validations, s.
    certificate_summary : str
        The proved statement (or why none was proved), Gram sizes and rows.
    rho_tried : tuple of (float, bool)
    """

    J: np.ndarray
    kp: float
    kv: float
    sigma: float
    lambda_ref: float
    r: float
    P: np.ndarray
    candidate: str
    rho: float
    validated: bool
    P_positive_definite: bool
    level_upper_bound: float
    e_bound_level: float
    locally_stable_sampled: bool
    max_real_eigenvalue: float
    n_solves: int
    solve_time_s: float
    certificate_summary: str
    rho_tried: tuple[tuple[float, bool], ...] = ()


def region_problem(system: GeneralTorqueSystem, P: np.ndarray, symmetric: bool = False) -> DecreaseProblem:
    """The robust-decrease data of ``V = z^T P z`` for every direction (``vanishing`` = the 7 shifts).

    ``symmetric``: declare the principal half-turns (:data:`PRINCIPAL_HALF_TURNS`; ``J`` diagonal, ``P`` in
    the span of :func:`invariant_matrix_basis`), which makes the SOS program block-diagonal (checked
    exactly, else :class:`~workbench.core.errors.BadInputError`).
    """
    V = ca.mtimes([system.z.T, ca.DM(P), system.z])
    return decrease_problem(
        system.x,
        system.f,
        V,
        system.z,
        equalities=(system.sphere, system.direction),
        inequalities=(system.hemisphere,),
        epsilon=LYAPUNOV_EPSILON * min(1.0, system.r),
        vanishing=range(7),
        description=(
            f"torque estimator, every direction |p| = {system.sigma!r}, unit sphere, e0 >= 0, "
            f"r = {system.r!r}, lambda_ref = {system.lambda_ref!r} kg m^2"
        ),
        symmetry=PRINCIPAL_HALF_TURNS if symmetric else None,
    )


def _search(
    system: GeneralTorqueSystem,
    P: np.ndarray,
    candidate: str,
    steps: int,
    rho_hi: float | None,
    symmetric: bool = False,
) -> TorqueRegion:
    eig = max_real_eigenvalue(system)
    eps = LYAPUNOV_EPSILON * min(1.0, system.r)
    pd = verified_positive_definite(np.asarray(P, dtype=float), eps)
    bound = sampled_level_bound(system, P)
    e_level = _e_bound_level(P, system.sigma)
    hi = min(bound, e_level) if rho_hi is None else rho_hi
    tried: list[tuple[float, bool]] = []
    summary: dict[float, str] = {}
    t_solve = 0.0
    problem = region_problem(system, P, symmetric) if pd and eig < 0 else None

    def attempt(rho: float) -> bool:
        nonlocal t_solve
        assert problem is not None
        out = certify_decrease(problem, rho)
        t_solve += out.solve_time_s
        ok = out.proved and stays_off_equator(P, rho, system.sigma)
        tried.append((rho, ok))
        summary[rho] = (
            f"{out.certificate.description}; Gram sizes {out.gram_sizes}, {out.n_rows} rows"
            if ok
            else f"not proved at rho = {rho!r}: {out.certificate.reason or 'set meets |e| >= 1'}"
        )
        return ok

    best = 0.0
    if problem is not None and hi > 0:
        best = largest_certified_level(
            attempt,
            hi=hi,
            try_hi=False,
            steps=steps,
            first=0.5,
            after_success=0.6,
            after_failure=Fraction(1, 3),
        ).level
    if best > 0:
        text = summary[best]
    elif problem is None:
        text = "not attempted: " + ("P not verifiably positive definite" if not pd else "sampled instability")
    else:
        text = "; ".join(summary.values()) or "no level tried"
    return TorqueRegion(
        system.J,
        system.kp,
        system.kv,
        system.sigma,
        system.lambda_ref,
        system.r,
        np.asarray(P, dtype=float),
        candidate,
        best,
        best > 0 and pd,
        pd,
        bound,
        e_level,
        eig < 0,
        eig,
        len(tried),
        t_solve,
        text,
        tuple(tried),
    )


def _ball(region: TorqueRegion) -> float:
    """Radius of the largest ball about the equilibrium in the region (scaled ``z``; comparison only)."""
    return math.sqrt(region.rho / float(np.linalg.eigvalsh(region.P)[-1])) if region.rho > 0 else 0.0


def certify_direction_robust_region(
    J: Any,
    kp: float,
    kv: float,
    sigma: float,
    P: np.ndarray | None = None,
    steps: int = 5,
    rho_hi: float | None = None,
) -> TorqueRegion:
    """Largest validated level of a quadratic ``V`` proved for every torque direction (module notes).

    Parameters
    ----------
    J : array_like, shape (3, 3)
        Observer inertia, kg m^2.
    kp, kv : float
        Gains, kg^2 m^4 s^-2 and N m s.
    sigma : float
        Torque fraction in ``[0, 1)``.
    P : numpy.ndarray, optional
        ``(6, 6)`` candidate; None tries the common-Lyapunov LMI matrix and the analytic ``V_a`` and keeps
        the one with the larger certified ball about the equilibrium.
    steps : int
        Solves of the level search (biased bisection below ``min(sampled bound, |e| < 1 level)``).
    rho_hi : float, optional
        Upper end of the level search instead of that minimum.

    Returns
    -------
    TorqueRegion
        ``validated`` only if an exactly validated certificate exists at ``rho``.
    """
    if P is not None:
        system = general_torque_system(J, kp, kv, sigma)
        Pm = np.asarray(P, dtype=float)
        if Pm.shape != (6, 6) or not np.array_equal(Pm, Pm.T):
            raise BadInputError(f"P must be a symmetric 6x6 matrix, got shape {Pm.shape}")
        return _search(system, Pm, "given", steps, rho_hi)
    t0 = time.perf_counter()
    Jm = _inertia(J)
    R, moments = principal_axes(Jm)
    # the search runs in J's principal axes, where the half-turns are sign symmetries (module notes)
    system = general_torque_system(np.diag(moments), kp, kv, sigma)
    cands: list[tuple[str, np.ndarray]] = [("analytic", analytic_lyapunov_matrix())]
    # For an invariant P the LMI of a direction d and of its half-turn images are the same constraint
    # (A(g p) = G A(p) G^T, G^T P G = P), so the sampled directions need not be symmetrised.
    found = common_lyapunov_matrices(
        system,
        directions_with_axes(N_DIRECTIONS, Jm) @ R,
        invariant_matrix_basis(),
        CANDIDATE_DECAY_FRACTIONS,
    )
    cands = [(f"lmi (decay {frac:g} alpha*)", Pc) for frac, Pc in found] + cands
    # Order by the ball the sampled bound allows (numerical proxy) and certify the next candidate only if
    # its proxy beats the certified ball so far: "keep the better" with fewer SOS solves.
    proxy = [(_proxy_ball(system, Pc), name, Pc) for name, Pc in cands if verified_positive_definite(Pc, 0.0)]
    proxy.sort(key=lambda t: -t[0])
    results: list[TorqueRegion] = []
    for ball, name, Pc in proxy:
        if results and max(_ball(r) for r in results) >= ball:
            break
        results.append(_search(system, Pc, name, steps, rho_hi, symmetric=True))
    if not results:
        raise BadInputError("no positive definite candidate P (internal: the analytic V_a is definite)")
    best = max(results, key=_ball)
    log.info(
        "sigma %.3g: %s",
        sigma,
        ", ".join(f"{r.candidate} rho {r.rho:.4g} ball {_ball(r):.4g}" for r in results),
    )
    note = (
        f" (candidates by sampled-bound ball {[(n, round(b, 4)) for b, n, _ in proxy]}; certified "
        f"{[r.candidate for r in results]}, kept {best.candidate}; {time.perf_counter() - t0:.1f} s)"
    )
    return _to_body_axes(
        replace(
            best,
            n_solves=sum(r.n_solves for r in results),
            solve_time_s=sum(r.solve_time_s for r in results),
            certificate_summary=best.certificate_summary + note,
        ),
        Jm,
        R,
    )


def _to_body_axes(region: TorqueRegion, J: np.ndarray, R: np.ndarray) -> TorqueRegion:
    """A region found in the principal axes ``R`` of ``J``, stated in the body axes of ``J``.

    ``P_body = T P T^T`` with ``T = diag(R, R)`` (float). The certificate is exact for the principal-axis
    system (its float moments), as the body-axis one was exact for the float inverse of ``J``; the two
    frames agree to the reconstruction residual named in the summary. The definiteness and ``|e| < 1``
    checks are repeated exactly on ``P_body`` (a failure clears ``validated``).
    """
    T = np.block([[R, np.zeros((3, 3))], [np.zeros((3, 3)), R]])
    P = T @ region.P @ T.T
    P = 0.5 * (P + P.T)
    moments = np.diag(region.J)
    resid = float(np.max(np.abs(R @ np.diag(moments) @ R.T - J)) / np.max(np.abs(J)))
    eps = LYAPUNOV_EPSILON * min(1.0, region.r)
    pd = verified_positive_definite(P, eps)
    ok = region.validated and pd and stays_off_equator(P, region.rho, region.sigma)
    note = (
        f" (searched and certified in J's principal axes, moments {moments.tolist()} kg m^2, with the "
        f"half-turn symmetry; |R diag R^T - J| / |J| = {resid:.1e}"
        + ("" if ok or not region.validated else "; the body-axis P failed the exact re-check")
        + ")"
    )
    return replace(
        region,
        J=J,
        P=P,
        validated=ok,
        P_positive_definite=pd,
        certificate_summary=region.certificate_summary + note,
    )


def _proxy_ball(system: GeneralTorqueSystem, P: np.ndarray) -> float:
    """Ball radius of the level ``min(sampled bound, |e| < 1 level)`` (numerical; orders candidates)."""
    lvl = min(sampled_level_bound(system, P, n=10000), _e_bound_level(P, system.sigma))
    return math.sqrt(max(lvl, 0.0) / float(np.linalg.eigvalsh(P)[-1]))
