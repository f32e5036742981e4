"""The torque estimator's 500 Hz discrete loop at rest: its error map, fixed point, spectral radius and
certified regions carried to the discrete update.

The discrete update is the real one, :func:`workbench.estimation.observers.build_torque_update` (CF4 on the
unit sphere with ``config.substeps`` substeps per sample of ``config.dt``), never a re-implementation. This
module composes it with a plant **at rest** and writes the composition in error coordinates.

Plant and convention
--------------------
The body is held at rest under a constant environment torque ``tau0`` (N m, about the centre of mass,
inertial): the attitude ``q`` is constant and the controller applies ``-tau0``, so the momentum
``h = J_I omega`` stays 0 (``h' = tau_applied + tau0 = 0``). That is the rig's situation in the torque
estimator's use case (the flotor held in place by its controller while the environment pushes on it): the
estimator is given the *applied* torque (the wrench row ``k`` held over ``[t_k, t_(k+1))``) and the
measured attitude, and ``tau0`` enters only through the balance of the two. The wrench passed to the update
is ``(0, -tau0)`` (body frame about the origin; the model built by :func:`torque_model` has its centre of
mass at the origin, so that is also about the centre of mass). The attitude is the identity, so inertial and
body coordinates coincide and ``J_I = J``; another attitude ``R`` gives the map for ``R J R^T`` and the
rotated torque (the update is built from frame-covariant quaternion products), i.e. a rotated direction.

Error coordinates
-----------------
``mu = h - h_hat = -h_hat`` (N m s) and ``e = (e0, e) = q (x) conj(q_hat)`` as in
:mod:`workbench.estimation.error_systems`; on the hemisphere ``e0 = sqrt(1 - |e|^2)``, so the map is one of
``(mu, e)`` (6 numbers) to ``(mu+, e+)``. The scaled coordinates of the certified regions are ``m = mu / kv``,
``p = e* = (2/kp) J tau0`` (``|p| = sigma``) and ``z = (m - p, e - p)``.

At the continuous equilibrium (3.30) ``h_hat' = 0`` and the observer frame's angular velocity
``w_obs = J^-1 (h_hat + kv e) = 0``: every CF4 stage evaluates the right-hand side at the same point, so the
discrete fixed point is the continuous one (measured: the difference is at rounding level, reported by
:func:`discrete_fixed_point`). The discrete *dynamics* differ: ``omega_n dt ~ 0.44`` at the thesis's gains.

Certificates
------------
``rho(A) < 1`` for the Jacobian ``A`` at the fixed point is proved per (torque fraction, direction) by a
discrete Lyapunov matrix ``X`` (scipy) with ``X > 0`` and ``X - A^T X A > 0`` decided in exact rational
arithmetic on the float matrices taken exactly (:func:`check_schur_certificate`; LDL^T in
:class:`fractions.Fraction`). Directions are sampled: "certified at each sampled direction; other directions
not covered".
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Any, Protocol

import casadi as ca
import numpy as np
import numpy.typing as npt
import scipy.linalg

from workbench.core.errors import BadInputError
from workbench.core.sphere_sampling import directions_with_axes
from workbench.core.tolerances import ATLAS_CONVERGED_DISTANCE
from workbench.estimation.error_systems import torque_error_system_3d
from workbench.estimation.observer_config import EstimatorConfig, EstimatorModel, ObserverGains
from workbench.estimation.observers import TORQUE_STATE, build_torque_update
from workbench.lyapunov.certificate import exact_ldl_pivots
from workbench.model.quaternion import quat_conjugate, quat_multiply
from workbench.model.rigid_body import FlotorParams

__all__ = [
    "BOUNDARY_HORIZON_FACTOR",
    "TORQUE_FRACTIONS",
    "BoundarySimulation",
    "DirectionResult",
    "DiscreteFixedPoint",
    "QuadraticRegion",
    "QuadraticRegionLike",
    "SchurCertificate",
    "SpectralRow",
    "boundary_simulation",
    "build_torque_error_map",
    "certify_schur",
    "check_schur_certificate",
    "continuous_tangent_spectrum",
    "discrete_fixed_point",
    "scaled_jacobian",
    "spectral_scan",
    "torque_for_direction",
    "torque_model",
]

log = logging.getLogger(__name__)

#: Torque fractions ``sigma = |J tau0| / (kp/2)`` of the brief's table.
TORQUE_FRACTIONS: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
#: Horizon of the boundary simulations as a multiple of the linear estimate
#: ``log(tol / d0) / log(rho(A))`` samples (the contraction rate at the fixed point); the factor covers the
#: non-normal transient of the linear part and the slower nonlinear approach from the region's boundary.
BOUNDARY_HORIZON_FACTOR = 4.0
#: Mass given to the torque-only model of :func:`torque_model`, kg (the torque update does not use it: with
#: the centre of mass at the origin and zero applied force nothing depends on it).
_TORQUE_MODEL_MASS = 1.0
#: Newton iterations of :func:`discrete_fixed_point` (quadratic convergence from the continuous equilibrium).
_NEWTON_STEPS = 6


# ------------------------------------------------------------------------------------------- the map


def torque_model(J: npt.ArrayLike, kp: float, kv: float, config: EstimatorConfig) -> EstimatorModel:
    """An :class:`EstimatorModel` whose observer has inertia ``J`` (kg m^2, about the centre of mass) and
    torque gains ``kp`` (kg^2 m^4 s^-2) and ``kv`` (N m s), with ``config``'s rate, substeps and options.

    The centre of mass is put at the origin (the torque update then takes the wrench's torque as the torque
    about the centre of mass); the force gains are those of ``config`` and unused here.
    """
    Jm = np.asarray(J, dtype=float)
    g = config.gains
    gains = ObserverGains.create(g.kp_force, g.kv_force, kp, kv, source="torque_model")
    fl = FlotorParams.create(
        _TORQUE_MODEL_MASS, np.zeros(3), Jm, name="torque observer body", source="torque_model"
    )
    return EstimatorModel(fl, replace(config, gains=gains))


def build_torque_error_map(model: EstimatorModel) -> ca.Function:
    """The discrete error map of the 500 Hz torque estimator for a body at rest (module notes).

    ``torque_error_map(z, tau0) -> (z_next, A, e0_next, sign_next)``: ``z = (mu (N m s), e)`` with
    ``e0 = +sqrt(1 - |e|^2)``, ``tau0`` the environment torque (N m, inertial = body at the identity
    attitude); ``z_next`` after one update of :func:`~workbench.estimation.observers.build_torque_update`
    (sign input +1, the hemisphere), ``A = dz_next/dz`` (CasADi), ``e0_next`` and the sign the update
    selects for the next interval.
    """
    F = build_torque_update(model)
    if model.flotor.com.any():
        raise BadInputError("build_torque_error_map: the model's centre of mass must be at the origin")
    z = ca.SX.sym("z", 6)
    tau0 = ca.SX.sym("tau0", 3)
    q = ca.DM([1.0, 0.0, 0.0, 0.0])
    e = z[3:6]
    e_q = ca.vertcat(ca.sqrt(1 - ca.dot(e, e)), e)
    q_hat = quat_multiply(quat_conjugate(e_q), q)
    state = ca.vertcat(q_hat, -z[0:3], 1.0, e_q, -tau0, q)
    out = F(state=state, attitude=q, wrench=ca.vertcat(0, 0, 0, -tau0), extra_torque=ca.DM.zeros(3))
    xn, en = out["state_next"], out["e_quat"]
    z_next = ca.vertcat(-xn[4:7], en[1:4])
    return ca.Function(
        "torque_error_map",
        [z, tau0],
        [z_next, ca.jacobian(z_next, z), en[0], xn[7]],
        ["z", "tau0"],
        ["z_next", "A", "e0_next", "sign_next"],
    )


def torque_for_direction(J: npt.ArrayLike, kp: float, p: npt.ArrayLike) -> np.ndarray:
    """Environment torque (N m) whose continuous equilibrium is ``e* = p``: ``tau0 = (kp/2) J^-1 p``."""
    return np.asarray(0.5 * kp * np.linalg.solve(np.asarray(J, dtype=float), np.asarray(p, dtype=float)))


@dataclass(frozen=True)
class DiscreteFixedPoint:
    """Fixed point of the discrete error map and its Jacobian.

    Attributes
    ----------
    z : numpy.ndarray
        ``(mu (N m s), e)`` at the fixed point.
    z_continuous : numpy.ndarray
        The continuous equilibrium (3.30) ``(kv e*, e*)``, ``e* = (2/kp) J tau0``.
    difference : float
        ``max |z - z_continuous|`` in scaled units (``mu / kv``, ``e``; dimensionless).
    residual : float
        ``max |G(z) - z|`` in scaled units at the returned point.
    A : numpy.ndarray
        ``dz_next/dz`` at the fixed point (physical coordinates).
    spectral_radius : float
    """

    z: np.ndarray
    z_continuous: np.ndarray
    difference: float
    residual: float
    A: np.ndarray
    spectral_radius: float


def _scale(kv: float) -> np.ndarray:
    return np.concatenate([np.full(3, 1.0 / kv), np.ones(3)])


def discrete_fixed_point(
    emap: ca.Function, J: npt.ArrayLike, kp: float, kv: float, tau0: Any
) -> DiscreteFixedPoint:
    """Newton's method on ``G(z) = z`` from the continuous equilibrium (``emap`` from
    :func:`build_torque_error_map`); ``tau0`` N m.

    Raises
    ------
    BadInputError
        ``|e*| >= 1`` (the torque is beyond the estimator's range ``|J tau0| < kp/2``).
    """
    e_star = 2.0 / kp * np.asarray(J, dtype=float) @ np.asarray(tau0, dtype=float)
    if float(np.linalg.norm(e_star)) >= 1.0:
        raise BadInputError(f"discrete_fixed_point: |J tau0| / (kp/2) = {np.linalg.norm(e_star):.4g} >= 1")
    zc = np.concatenate([kv * e_star, e_star])
    z = zc.copy()
    s = _scale(kv)
    for _ in range(_NEWTON_STEPS):
        zn, A, _, _ = emap(z, tau0)
        r = np.array(zn).ravel() - z
        if np.max(np.abs(r * s)) == 0.0:
            break
        z = z - np.linalg.solve(np.array(A) - np.eye(6), r)
    zn, A, _, _ = emap(z, tau0)
    A = np.array(A)
    return DiscreteFixedPoint(
        z=z,
        z_continuous=zc,
        difference=float(np.max(np.abs((z - zc) * s))),
        residual=float(np.max(np.abs((np.array(zn).ravel() - z) * s))),
        A=A,
        spectral_radius=float(np.max(np.abs(np.linalg.eigvals(A)))),
    )


def scaled_jacobian(A: npt.ArrayLike, kv: float) -> np.ndarray:
    """``D A D^-1`` with ``D = diag(I/kv, I)``: the Jacobian in the scaled coordinates ``(mu/kv, e)`` (same
    spectrum, better conditioned for the Lyapunov certificate)."""
    s = _scale(kv)
    return np.asarray(np.asarray(A, dtype=float) * s[:, None] / s[None, :])


# -------------------------------------------------------------------------------- exact certificate


def _fractions(M: npt.ArrayLike) -> list[list[Fraction]]:
    arr = np.asarray(M, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise BadInputError("exact check: the matrix has non-finite entries")
    return [[Fraction(float(v)) for v in row] for row in arr]


@dataclass(frozen=True)
class SchurCertificate:
    """A discrete Lyapunov certificate of ``rho(A) < 1`` (exactly checked).

    Attributes
    ----------
    A, X : numpy.ndarray
        The float matrices, taken exactly by the check.
    proved : bool
        ``X > 0`` and ``X - A^T X A > 0`` in exact rational arithmetic (then ``rho(A) < 1`` for this ``A``).
    min_pivot_X, min_pivot_decrease : float
        Smallest exact LDL pivots (rounded to float; 0 when not positive definite).
    robustness_radius : float
        Largest ``d`` with ``2 |A| |X| d + |X| d^2 <= lambda_min(X - A^T X A)`` (2-norms, floats): every
        matrix within ``d`` of ``A`` (2-norm) keeps the certificate. Numerical evidence of how real the
        margin is (0 when not proved).
    """

    A: np.ndarray
    X: np.ndarray
    proved: bool
    min_pivot_X: float
    min_pivot_decrease: float
    robustness_radius: float


def check_schur_certificate(A: npt.ArrayLike, X: npt.ArrayLike) -> tuple[bool, float, float]:
    """Exact check of ``X = X^T > 0`` and ``X - A^T X A > 0`` (floats taken exactly, rational LDL^T).

    Returns ``(proved, smallest pivot of X, smallest pivot of X - A^T X A)``, pivots 0.0 when that matrix is
    not positive definite. ``proved`` implies ``rho(A) < 1`` for the float matrix ``A``.
    """
    Af, Xf = _fractions(A), _fractions(X)
    n = len(Af)
    if len(Xf) != n or any(len(r) != n for r in Af + Xf):
        raise BadInputError(f"check_schur_certificate: A and X must be square of one size, got {n}")
    if any(Xf[i][j] != Xf[j][i] for i in range(n) for j in range(n)):
        return False, 0.0, 0.0
    px = exact_ldl_pivots(Xf)
    XA = [[sum((Xf[i][k] * Af[k][j] for k in range(n)), Fraction(0)) for j in range(n)] for i in range(n)]
    D = [
        [Xf[i][j] - sum((Af[k][i] * XA[k][j] for k in range(n)), Fraction(0)) for j in range(n)]
        for i in range(n)
    ]
    pd = exact_ldl_pivots(D)
    ok = px is not None and pd is not None
    return ok, float(min(px)) if px else 0.0, float(min(pd)) if pd else 0.0


def certify_schur(A: npt.ArrayLike) -> SchurCertificate:
    """``X`` from ``A^T X A - X + I = 0`` (:func:`scipy.linalg.solve_discrete_lyapunov`), symmetrised, then
    :func:`check_schur_certificate`; with the robustness radius of :class:`SchurCertificate`."""
    a = np.asarray(A, dtype=float)
    n = a.shape[0]
    if a.shape != (n, n) or not np.all(np.isfinite(a)):
        raise BadInputError(f"certify_schur: A must be a finite square matrix, got shape {a.shape}")
    X = scipy.linalg.solve_discrete_lyapunov(a.T, np.eye(n))
    X = 0.5 * (X + X.T)
    if not np.all(np.isfinite(X)):
        return SchurCertificate(a, X, False, 0.0, 0.0, 0.0)
    ok, px, pd = check_schur_certificate(a, X)
    radius = 0.0
    if ok:
        lam = float(np.linalg.eigvalsh(X - a.T @ X @ a)[0])
        nx, na = float(np.linalg.norm(X, 2)), float(np.linalg.norm(a, 2))
        # positive root of nx d^2 + 2 na nx d - lam = 0
        radius = max(0.0, -na + math.sqrt(na * na + max(lam, 0.0) / nx))
    return SchurCertificate(a, X, ok, px, pd, radius)


# ------------------------------------------------------------------------------------ spectral scans


def continuous_tangent_spectrum(J: npt.ArrayLike, kp: float, kv: float) -> Callable[[np.ndarray], np.ndarray]:
    """``tau0 -> eigenvalues (1/s)`` of the continuous derived error system's tangent linearisation at (3.30).

    Uses :func:`~workbench.estimation.error_systems.torque_error_system_3d` (hemisphere) on the chart
    ``e0 = sqrt(1 - |e|^2)``, coordinates ``(mu, e)``; built once with a symbolic torque.
    """
    Jm = np.asarray(J, dtype=float)
    tau = ca.SX.sym("tau", 3)
    sys = torque_error_system_3d(Jm, kp, kv, tau, hemisphere=True)
    z = ca.SX.sym("z", 6)
    e0 = ca.sqrt(1 - ca.dot(z[3:6], z[3:6]))
    f = ca.substitute(sys.f, sys.states, ca.vertcat(z[0:3], e0, z[3:6]))
    fr = ca.vertcat(f[0:3], f[4:7])
    fun = ca.Function("tangent", [z, tau], [ca.jacobian(fr, z)])

    def eigs(tau0: np.ndarray) -> np.ndarray:
        e_star = 2.0 / kp * Jm @ np.asarray(tau0, dtype=float)
        return np.asarray(np.linalg.eigvals(np.array(fun(np.concatenate([kv * e_star, e_star]), tau0))))

    return eigs


@dataclass(frozen=True)
class DirectionResult:
    """One (torque fraction, direction) of :func:`spectral_scan`.

    Attributes
    ----------
    sigma : float
        ``|J tau0| / (kp/2)``.
    direction : numpy.ndarray
        Unit vector of ``p = e*``.
    spectral_radius : float
        Of the discrete Jacobian at the fixed point (per sample).
    certified : bool
        The exact Schur certificate passed.
    robustness_radius : float
        Of the certificate (:class:`SchurCertificate`), scaled coordinates.
    continuous_max_real_per_s : float
        Largest real part of the continuous tangent spectrum, 1/s.
    fixed_point_difference : float
        Discrete minus continuous equilibrium, scaled units (max abs).
    """

    sigma: float
    direction: np.ndarray
    spectral_radius: float
    certified: bool
    robustness_radius: float
    continuous_max_real_per_s: float
    fixed_point_difference: float


@dataclass(frozen=True)
class SpectralRow:
    """Summary of one torque fraction over the sampled directions.

    Attributes
    ----------
    sigma : float
    n_directions, n_certified : int
    max_spectral_radius : float
        Largest discrete spectral radius over the directions.
    margin : float
        ``1 - max_spectral_radius`` (the discrete-time margin).
    worst_direction : numpy.ndarray
    continuous_max_real_per_s : float
        Largest continuous real part over the directions, 1/s.
    continuous_radius : float
        ``exp(continuous_max_real_per_s dt)``: the radius an exact discretisation would have.
    max_fixed_point_difference : float
        Scaled units.
    min_robustness_radius : float
        Smallest certificate robustness radius over the certified directions (0 if none).
    coverage : str
        What the certificate covers, in words.
    """

    sigma: float
    n_directions: int
    n_certified: int
    max_spectral_radius: float
    margin: float
    worst_direction: np.ndarray
    continuous_max_real_per_s: float
    continuous_radius: float
    max_fixed_point_difference: float
    min_robustness_radius: float
    coverage: str


def spectral_scan(
    J: npt.ArrayLike,
    kp: float,
    kv: float,
    config: EstimatorConfig,
    sigmas: Sequence[float] = TORQUE_FRACTIONS,
    n_fibonacci: int = 48,
) -> tuple[list[SpectralRow], list[DirectionResult]]:
    """Spectral radius of the discrete error map's Jacobian over torque fractions and sampled directions,
    each certified exactly (:func:`certify_schur` on the scaled Jacobian).

    Parameters
    ----------
    J : (3, 3) array_like
        Observer inertia about the centre of mass, kg m^2.
    kp, kv : float
        Torque gains (kg^2 m^4 s^-2, N m s).
    config : EstimatorConfig
        Rate (``dt`` s) and substeps of the update.
    sigmas : sequence of float
        Torque fractions in ``[0, 1)``.
    n_fibonacci : int
        Fibonacci directions (the principal axes of ``J``, both signs, are added).
    """
    Jm = np.asarray(J, dtype=float)
    for s in sigmas:
        if not 0.0 <= s < 1.0:
            raise BadInputError(f"spectral_scan: torque fraction must be in [0, 1), got {s!r}")
    emap = build_torque_error_map(torque_model(Jm, kp, kv, config))
    ceig = continuous_tangent_spectrum(Jm, kp, kv)
    dirs = directions_with_axes(n_fibonacci, Jm)
    rows: list[SpectralRow] = []
    results: list[DirectionResult] = []
    for sigma in sigmas:
        per: list[DirectionResult] = []
        for d in dirs:
            tau0 = torque_for_direction(Jm, kp, sigma * d)
            fp = discrete_fixed_point(emap, Jm, kp, kv, tau0)
            cert = certify_schur(scaled_jacobian(fp.A, kv))
            per.append(
                DirectionResult(
                    float(sigma),
                    d,
                    fp.spectral_radius,
                    cert.proved,
                    cert.robustness_radius,
                    float(np.max(ceig(tau0).real)),
                    fp.difference,
                )
            )
        worst = max(per, key=lambda r: r.spectral_radius)
        cmax = max(r.continuous_max_real_per_s for r in per)
        cert_r = [r.robustness_radius for r in per if r.certified]
        n_cert = len(cert_r)
        rows.append(
            SpectralRow(
                sigma=float(sigma),
                n_directions=len(per),
                n_certified=n_cert,
                max_spectral_radius=worst.spectral_radius,
                margin=1.0 - worst.spectral_radius,
                worst_direction=worst.direction,
                continuous_max_real_per_s=cmax,
                continuous_radius=math.exp(cmax * config.dt),
                max_fixed_point_difference=max(r.fixed_point_difference for r in per),
                min_robustness_radius=min(cert_r) if cert_r else 0.0,
                coverage=(
                    f"certified at each of the {n_cert} of {len(per)} sampled directions; other directions "
                    "not covered"
                ),
            )
        )
        results.extend(per)
    return rows, results


# ------------------------------------------------------------------------------ boundary simulation


class QuadraticRegionLike(Protocol):
    """A certified region ``{z^T P z <= rho}`` (scaled coordinates, every direction ``p``, ``|p| = sigma``),
    e.g. H1's ``TorqueRegion`` or :class:`QuadraticRegion`."""

    @property
    def J(self) -> np.ndarray: ...
    @property
    def kp(self) -> float: ...
    @property
    def kv(self) -> float: ...
    @property
    def sigma(self) -> float: ...
    @property
    def lambda_ref(self) -> float: ...
    @property
    def P(self) -> np.ndarray: ...
    @property
    def rho(self) -> float: ...


@dataclass(frozen=True)
class QuadraticRegion:
    """A plain :class:`QuadraticRegionLike` (e.g. the atlas's analytic ``J = lambda I`` region).

    ``J`` kg m^2, ``kp`` kg^2 m^4 s^-2, ``kv`` N m s, ``sigma`` dimensionless, ``lambda_ref`` kg m^2 (largest
    principal moment), ``P`` (6, 6) in ``z = (m - p, e - p)``, ``rho`` the level, ``label`` where it is from.
    """

    J: np.ndarray
    kp: float
    kv: float
    sigma: float
    lambda_ref: float
    P: np.ndarray
    rho: float
    label: str = ""


@dataclass(frozen=True)
class BoundarySimulation:
    """Simulation evidence: the discrete estimator from states on a certified region's boundary.

    Attributes
    ----------
    sigma : float
    n_samples : int
    horizon_steps : int
        Updates simulated (``horizon_steps * dt`` s).
    horizon_s : float
    spectral_radius : float
        Largest discrete spectral radius at the samples' fixed points (sets the horizon).
    tolerance : float
        Convergence distance, scaled units (:data:`~workbench.core.tolerances.ATLAS_CONVERGED_DISTANCE`).
    max_initial_distance, max_final_distance : float
        ``|z - z*|`` (scaled units, ``e`` times the sign) at the start and at the horizon.
    max_torque_error_N_m : float
        ``max |tau_est - tau0|`` at the horizon, N m.
    max_fixed_point_difference : float
        Discrete minus continuous equilibrium (scaled, max abs).
    converged : bool
        Every sample within ``tolerance`` of its discrete fixed point at the horizon.
    counterexample : dict or None
        The worst sample's initial state (``mu`` N m s, ``e_quat``, ``tau0`` N m, final distance) when not
        converged.
    """

    sigma: float
    n_samples: int
    horizon_steps: int
    horizon_s: float
    spectral_radius: float
    tolerance: float
    max_initial_distance: float
    max_final_distance: float
    max_torque_error_N_m: float
    max_fixed_point_difference: float
    converged: bool
    counterexample: dict[str, Any] | None


def _random_unit(rng: np.random.Generator, n: int, dim: int) -> np.ndarray:
    v = rng.standard_normal((n, dim))
    return np.asarray(v / np.linalg.norm(v, axis=1, keepdims=True))


def boundary_simulation(
    region: QuadraticRegionLike,
    config: EstimatorConfig,
    n_samples: int = 64,
    seed: int = 2,
    tolerance: float = ATLAS_CONVERGED_DISTANCE,
) -> BoundarySimulation:
    """Run the real discrete update from states on ``{z^T P z = rho}`` with random directions ``p``.

    Each sample draws a direction ``d`` (``p = sigma d``, ``tau0 = (kp/2) J^-1 p``) and a boundary point
    ``z = sqrt(rho) L^-T u`` (``P = L L^T``, ``u`` a random unit 6-vector), maps it to ``mu = kv (p + z_m)``,
    ``e = p + z_e``, ``e0 = +sqrt(1 - |e|^2)``, ``q_hat = conj(e)`` (identity attitude, ``h_hat = -mu``) and
    runs the update (memoryless sign, held wrench ``(0, -tau0)``). The horizon is
    ``BOUNDARY_HORIZON_FACTOR log(tolerance / d0) / log(rho_A)`` samples, ``rho_A`` the largest discrete
    spectral radius at the fixed points and ``d0`` the largest initial distance.

    Raises
    ------
    BadInputError
        ``rho <= 0``, ``P`` not positive definite, a boundary point with ``|e| >= 1`` (the region leaves the
        hemisphere), or a fixed point whose spectral radius is not below 1 (no contraction to simulate to).
    """
    P = np.asarray(region.P, dtype=float)
    if not (math.isfinite(region.rho) and region.rho > 0):
        raise BadInputError(f"boundary_simulation: the region's level rho must be > 0, got {region.rho!r}")
    try:
        L = np.linalg.cholesky(0.5 * (P + P.T))
    except np.linalg.LinAlgError:
        raise BadInputError("boundary_simulation: P is not positive definite") from None
    J = np.asarray(region.J, dtype=float)
    kp, kv, sigma = float(region.kp), float(region.kv), float(region.sigma)
    model = torque_model(J, kp, kv, config)
    emap = build_torque_error_map(model)
    update = build_torque_update(model)
    rng = np.random.default_rng(seed)
    d = _random_unit(rng, n_samples, 3)
    u = _random_unit(rng, n_samples, 6)
    zb = math.sqrt(region.rho) * np.linalg.solve(L.T, u.T).T
    p = sigma * d
    e = p + zb[:, 3:6]
    if np.max(np.linalg.norm(e, axis=1)) >= 1.0:
        raise BadInputError(
            "boundary_simulation: a boundary point has |e| >= 1 (the region leaves the hemisphere)"
        )
    mu = kv * (p + zb[:, 0:3])
    e_q = np.concatenate([np.sqrt(1 - np.sum(e * e, axis=1))[:, None], e], axis=1)
    tau0 = np.array([torque_for_direction(J, kp, pi) for pi in p])
    fps = [discrete_fixed_point(emap, J, kp, kv, t) for t in tau0]
    rho_a = max(fp.spectral_radius for fp in fps)
    if rho_a >= 1.0:
        raise BadInputError(f"boundary_simulation: spectral radius {rho_a:.6g} >= 1 at a sampled fixed point")
    zstar = np.array([fp.z for fp in fps])
    scale = _scale(kv)

    def distance(mu_: np.ndarray, e_: np.ndarray, s_: np.ndarray) -> np.ndarray:
        dz = np.concatenate([mu_ - zstar[:, 0:3], e_ * s_[:, None] - zstar[:, 3:6]], axis=1) * scale
        return np.asarray(np.linalg.norm(dz, axis=1))

    ones = np.ones(n_samples)
    d0 = distance(mu, e, ones)
    steps = math.ceil(BOUNDARY_HORIZON_FACTOR * math.log(tolerance / float(np.max(d0))) / math.log(rho_a))
    steps = max(steps, 1)
    ident = np.tile([1.0, 0.0, 0.0, 0.0], (n_samples, 1))
    X = np.concatenate(
        [
            np.array(
                [np.asarray(quat_conjugate(row)).ravel() for row in e_q]
            ),  # q_hat = conj(e) (x) identity
            -mu,
            ones[:, None],
            e_q,
            -tau0,
            ident,
        ],
        axis=1,
    ).T
    if X.shape[0] != sum(n for _, n in TORQUE_STATE):
        raise AssertionError("torque state layout changed")
    fmap = update.map(n_samples)
    wrench = np.concatenate([np.zeros((n_samples, 3)), -tau0], axis=1).T
    extra = np.zeros((3, n_samples))
    out: dict[str, Any] = {}
    for _ in range(steps):
        out = fmap(state=X, attitude=ident.T, wrench=wrench, extra_torque=extra)
        X = np.array(out["state_next"])
    s_fin = X[7]
    e_fin = np.array(out["e_quat"])[1:4].T
    d_fin = distance(-X[4:7].T, e_fin, s_fin)
    tau_err = np.linalg.norm(np.array(out["tau_est_inertial"]).T - tau0, axis=1)
    ok = bool(np.all(d_fin < tolerance))
    worst = int(np.argmax(d_fin))
    cex = (
        None
        if ok
        else {
            "mu_N_m_s": mu[worst].tolist(),
            "e_quat": e_q[worst].tolist(),
            "tau0_N_m": tau0[worst].tolist(),
            "final_distance_scaled": float(d_fin[worst]),
        }
    )
    return BoundarySimulation(
        sigma=sigma,
        n_samples=n_samples,
        horizon_steps=steps,
        horizon_s=steps * config.dt,
        spectral_radius=rho_a,
        tolerance=tolerance,
        max_initial_distance=float(np.max(d0)),
        max_final_distance=float(np.max(d_fin)),
        max_torque_error_N_m=float(np.max(tau_err)),
        max_fixed_point_difference=max(fp.difference for fp in fps),
        converged=ok,
        counterexample=cex,
    )
