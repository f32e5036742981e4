"""Stability atlas of the 3-D torque estimator under a constant environment torque (thesis 4.3.2, 4.4, Ch. 7).

The thesis leaves open whether the Salcudean-observer torque estimator (3.28) converges in three dimensions
under a constant torque. This module settles what mathematics and computation allow, cell by cell of a grid
over the two numbers that fix the shape of the dynamics, and for the thesis's own gains and inertias.

Nondimensionalisation (derived, checked by :func:`scaling_residual`)
--------------------------------------------------------------------
Body at rest, ``J = lambda I``. The derived error system
(:func:`workbench.estimation.error_systems.torque_error_system_3d`)
is ``mu' = tau0 - (kp/2) J^-1 e s``, ``e0' = -1/2 e^T J^-1 (mu - kv e s)``,
``e' = 1/2 [e0 I + [e x]] J^-1 (mu - kv e s)``, ``s = sgn(e0)``. With ``mu = kv m`` and ``t = (2 lambda /
kv) t~``::

    m'  = r (sigma n - e s),    e0' = -e . (m - e s),    e' = [e0 I + [e x]] (m - e s)

with ``r = kp / kv^2`` and ``sigma n = 2 lambda tau0 / kp``. ``lambda`` drops out because ``J^-1``
multiplies both
observer gains in (3.28). ``sigma = |J tau0| / (kp/2)`` is the torque fraction (3.31) and the equilibrium is
``m = e = sigma n``, ``e0 = sqrt(1 - sigma^2)``. The damping number tabulated is the linearised damping ratio
at zero torque, ``zeta = kv / (2 sqrt(kp)) = 1 / (2 sqrt(r))`` (linearisation ``e'' + (kv/2lambda) e' +
(kp/4lambda^2) e = 0``). The system is equivariant under rotations (so ``n = z`` loses nothing) and the
printed form (3.29)/(4.60) is conjugate to the derived one by ``(m, e) -> (-m, -e)``, ``tau0 -> -tau0``
(:func:`printed_conjugacy_residual`), so for ``J = lambda I`` both have the same atlas.

What is established per cell (``analyse_cell``)
----------------------------------------------
* local: linearisation on the tangent space, eigenvalues with a Bauer-Fike margin, a rigorous inertia
  certificate (Lyapunov equation, Ostrowski-Schneider) and, when stable, an LMI certificate of local
  exponential stability with its rate (``P`` and ``-(A^T P + P A + 2 alpha P)`` verified positive definite);
  the closed-form stability boundary is :func:`critical_torque_fraction`;
* regional: SOS regions of attraction validated by :mod:`workbench.lyapunov` for two quadratic candidates:
  the LMI's ``P`` and the closed-form ``V_a = 1/2 |m - sigma n|^2 + 1/2 |m - e s|^2``, whose derivative is
  exactly ``-r |m - sigma n|^2 - (e0 s - r) |m - e s|^2`` (analytic region ``V_a < (sqrt(1-r^2)-sigma)^2/4``
  for ``r < 1``), and the analytic capture sets ``{|m| <= R, |m - e s| <= delta}`` (:func:`capture_sets`);
* global: refuted for every ``sigma > 0`` by a runaway trajectory (:func:`runaway_counterexample`): on the
  invariant axis ``m, e || n`` Salcudean's ``V0 = 1/2 |m|^2 + r (1 - |e0|)`` obeys ``V0' = r (sigma m.n -
  e_n^2)``,
  so ``m.n^2 - 2 r |e0| > 1/sigma^2`` at ``t = 0`` implies ``V0 >= V0(0) + c t`` with ``c > 0``;
* simulation evidence: fraction of >= 10,000 sampled initial states (``|m| <= 1``, uniform attitude error)
  that enter a certified region within the horizon (:func:`simulate_batch`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import math
import shutil
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import casadi as ca
import cvxpy as cp
import numpy as np
import numpy.typing as npt
import scipy.linalg

from workbench.core.json_io import write_json_atomic
from workbench.core.tolerances import ATLAS_CONVERGED_DISTANCE, ERROR_SYSTEM_IDENTITY_REL, LYAPUNOV_EPSILON
from workbench.estimation.error_systems import printed_torque_error_system_3d, torque_error_system_3d
from workbench.lyapunov import LinPoly, Polynomial, SOSProgram, monomials_up_to, polynomial_from_sx, validate
from workbench.lyapunov.certificate import verified_positive_definite

__all__ = [
    "DAMPING_GRID",
    "TORQUE_GRID",
    "CellSpec",
    "analyse_cell",
    "capture_sets",
    "cell_spec",
    "certified_eigenvalues",
    "critical_torque_fraction",
    "damping_ratio",
    "lmi_certificate",
    "main",
    "periodic_orbit",
    "printed_conjugacy_residual",
    "run_atlas",
    "runaway_counterexample",
    "runaway_threshold",
    "scaled_error_system",
    "scaled_linearisation",
    "scaling_residual",
    "simulate_batch",
    "sos_region_of_attraction",
    "stiffness_number",
]

log = logging.getLogger(__name__)

#: Damping numbers of the atlas (issue #8), ``zeta = kv / (2 sqrt(kp))``.
DAMPING_GRID: tuple[float, ...] = (0.1, 0.5, 1.0, 2.0, 4.0, 10.0, 100.0, 1000.0)
#: Torque fractions ``sigma = |J tau0| / (kp / 2)``.
TORQUE_GRID: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
QUICK_DAMPING_GRID: tuple[float, ...] = (0.1, 1.0, 100.0)
QUICK_TORQUE_GRID: tuple[float, ...] = (0.1, 0.5, 0.9)
#: Thesis Section 3.5 orientation-observer gains (also models/observers.toml) and the inertia of its
#: small-angle remark ("all elements equal to 0.9 g m^2"), SI.
THESIS_KP = 0.16
THESIS_KV = 0.45
THESIS_LAMBDA = 0.9e-3
#: Seed of the sampled initial states (the same samples in every cell: common random numbers).
SAMPLE_SEED = 1993
#: Sampled initial states: |m| <= SAMPLE_M_RADIUS (scaled momentum error, m = mu / kv), attitude uniform.
SAMPLE_M_RADIUS = 1.0
FORMAT_VERSION = 3
_AXIS = np.array([0.0, 0.0, 1.0])


# ----------------------------------------------------------------------------------------- numbers
def damping_ratio(kp: float, kv: float) -> float:
    """Linearised damping ratio at zero torque, ``zeta = kv / (2 sqrt(kp))`` (independent of ``lambda``)."""
    if kp <= 0 or kv <= 0:
        raise ValueError(f"damping_ratio: gains must be > 0, got kp={kp!r}, kv={kv!r}")
    return kv / (2.0 * math.sqrt(kp))


def stiffness_number(kp: float, kv: float) -> float:
    """``r = kp / kv^2 = 1 / (4 zeta^2)``, the coefficient of the momentum equation in scaled time."""
    if kp <= 0 or kv <= 0:
        raise ValueError(f"stiffness_number: gains must be > 0, got kp={kp!r}, kv={kv!r}")
    return kp / kv**2


def critical_torque_fraction(r: float) -> float:
    """Closed-form local stability boundary: the equilibrium is stable iff ``sigma <
    sqrt(2/(1+sqrt(1+4r^2)))``.

    Derivation: the tangent linearisation is ``[[0, -r I], [M, -M]]`` with ``M = c I + sigma [n x]``, whose
    eigenvalues solve ``l^2 + mu l + r mu = 0`` for ``mu`` in ``{c, c +- i sigma} = {c, exp(+-i asin
    sigma)}``;
    a root ``l = i w`` needs ``w^4 = r^2 + w^2`` and ``sigma = 1/|w|``.
    """
    if r <= 0:
        raise ValueError(f"critical_torque_fraction: r must be > 0, got {r!r}")
    return math.sqrt(2.0 / (1.0 + math.sqrt(1.0 + 4.0 * r * r)))


@dataclass(frozen=True)
class CellSpec:
    """One atlas cell: the shape numbers and a physical parameter set realising them (SI).

    Attributes
    ----------
    zeta : float
        Damping number ``kv / (2 sqrt(kp))``.
    sigma : float
        Torque fraction ``|J tau0| / (kp/2)``, in [0, 1).
    kp, kv : float
        Observer gains as in (3.28) (thesis labels: N m, N m s).
    inertia : float
        ``lambda`` of ``J = lambda I``, kg m^2.
    label : str
        ``"grid"`` or ``"thesis"``.
    """

    zeta: float
    sigma: float
    kp: float
    kv: float
    inertia: float
    label: str = "grid"

    @property
    def r(self) -> float:
        """``kp / kv^2``."""
        return stiffness_number(self.kp, self.kv)

    @property
    def tau0(self) -> float:
        """Environment torque magnitude, N m: ``sigma kp / (2 lambda)``."""
        return self.sigma * self.kp / (2.0 * self.inertia)

    @property
    def time_scale(self) -> float:
        """Seconds per unit of scaled time, ``2 lambda / kv``."""
        return 2.0 * self.inertia / self.kv

    @property
    def key(self) -> str:
        """File-name stem of the cell."""
        return f"{self.label}_z{self.zeta:g}_s{self.sigma:g}".replace(".", "p")


def cell_spec(
    zeta: float, sigma: float, *, kp: float = THESIS_KP, inertia: float = THESIS_LAMBDA, label: str = "grid"
) -> CellSpec:
    """Validated :class:`CellSpec`; ``kv = 2 zeta sqrt(kp)`` realises ``zeta`` with the given ``kp``,
    ``lambda``."""
    for name, v in (("zeta", zeta), ("kp", kp), ("inertia", inertia)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"cell_spec: {name} must be > 0 and finite, got {v!r}")
    if not (0.0 <= sigma < 1.0):
        raise ValueError(f"cell_spec: torque fraction sigma must be in [0, 1), got {sigma!r}")
    return CellSpec(float(zeta), float(sigma), float(kp), 2.0 * zeta * math.sqrt(kp), float(inertia), label)


# ----------------------------------------------------------------------------------------- systems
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
    f = ca.vertcat(r * (sigma * ca.DM(_AXIS) - e * s), -ca.dot(e, u), de)
    return x, f


def _physical_to_scaled(spec: CellSpec, f_phys: ca.Function, xs: npt.NDArray[np.float64]) -> np.ndarray:
    """Scaled rate from the physical rate: ``m' = (2 lambda / kv^2) mu'``, ``q' = (2 lambda / kv) q_dot``."""
    kv, lam = spec.kv, spec.inertia
    phys = np.array(f_phys(np.concatenate([kv * xs[0:3], xs[3:7]]))).ravel()
    return np.concatenate([2 * lam / kv**2 * phys[0:3], 2 * lam / kv * phys[3:7]])


def scaling_residual(spec: CellSpec, n_points: int = 12, seed: int = 7, printed: bool = False) -> float:
    """Largest relative mismatch between the scaled system and the derived (or printed) physical one.

    Evaluates :func:`workbench.estimation.error_systems.torque_error_system_3d` (``printed``:
    :func:`~workbench.estimation.error_systems.printed_torque_error_system_3d` with the torque reversed, the conjugacy of
    the module notes) at random unit-quaternion states, maps it to scaled units and compares.
    """
    J = spec.inertia * np.eye(3)
    tau = spec.tau0 * _AXIS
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


# ----------------------------------------------------------------------------------------- local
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
    f = ca.vertcat(r * (sigma * ca.DM(_AXIS) - e), de)
    c = math.sqrt(1 - sigma**2)
    e_eq = sigma * _AXIS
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


@dataclass(frozen=True)
class EigenCertificate:
    """Eigenvalues of a real matrix with a sign decision.

    Attributes
    ----------
    eigenvalues : tuple of complex
    margin : float
        Bauer-Fike radius: every eigenvalue of ``A`` lies within it of a computed one (rounding of the
        residual bounded by ``gamma_n`` and inflated x4 for the computed ``V^-1``).
    max_real : float
        Largest computed real part.
    sign : str
        ``"negative"``, ``"positive"`` or ``"undecided"`` (``|max_real| <= margin``).
    inertia_certified : bool
        True if a Lyapunov-equation ``P`` with ``A^T P + P A`` verified positive definite confirms the count
        of
        eigenvalues in the right half plane (Ostrowski-Schneider), rigorously for the float matrix ``A``.
    n_unstable : int
        Eigenvalues with positive real part.
    """

    eigenvalues: tuple[complex, ...]
    margin: float
    max_real: float
    sign: str
    inertia_certified: bool
    n_unstable: int


def certified_eigenvalues(A: npt.ArrayLike) -> EigenCertificate:
    """Eigenvalues of ``A`` with a Bauer-Fike margin and an independent inertia certificate."""
    a = np.asarray(A, dtype=float)
    n = a.shape[0]
    lam, V = np.linalg.eig(a)
    u = np.finfo(float).eps / 2
    gamma = (n + 1) * u / (1 - (n + 1) * u)
    resid = a @ V - V * lam
    bound = np.abs(resid) + gamma * (np.abs(a) @ np.abs(V) + np.abs(V) * np.abs(lam))
    vinv_norm = 1.0 / np.linalg.svd(V, compute_uv=False)[-1]
    margin = 4.0 * vinv_norm * float(np.linalg.norm(bound, 2))
    max_real = float(np.max(lam.real))
    if max_real < -margin:
        sign = "negative"
    elif np.max(lam.real) > margin:
        sign = "positive"
    else:
        sign = "undecided"
    n_unstable = int(np.sum(lam.real > 0))
    inertia_ok = False
    try:
        # A^T P + P A = I: then A has no imaginary-axis eigenvalue and #Re>0 eigenvalues = #positive eig of P.
        P = scipy.linalg.solve_continuous_lyapunov(a.T, np.eye(n))
        P = 0.5 * (P + P.T)
        L = a.T @ P + P @ a
        L = 0.5 * (L + L.T)
        if verified_positive_definite(L, 0.0):
            w = np.linalg.eigvalsh(P)
            tol = 10 * n * np.finfo(float).eps * float(np.max(np.abs(w)))
            if np.all(np.abs(w) > tol):
                inertia_ok = int(np.sum(w > 0)) == n_unstable
    except (np.linalg.LinAlgError, ValueError) as exc:
        log.warning("inertia certificate failed: %s", exc)
    return EigenCertificate(tuple(complex(v) for v in lam), margin, max_real, sign, inertia_ok, n_unstable)


@dataclass(frozen=True)
class LMICertificate:
    """``P >= I`` with ``A^T P + P A + 2 alpha P <= 0``, both verified: local exponential stability at rate
    alpha.

    Attributes
    ----------
    P : numpy.ndarray
    alpha : float
        Certified decay rate of ``sqrt(z^T P z)`` in scaled time (multiply by ``kv / (2 lambda)`` for 1/s).
    validated : bool
    solve_time_s : float
    """

    P: np.ndarray
    alpha: float
    validated: bool
    solve_time_s: float


def lmi_certificate(A: npt.ArrayLike, alpha_max: float, steps: int = 6) -> LMICertificate | None:
    """Bisection on the rate ``alpha`` of a quadratic Lyapunov LMI (cvxpy + Clarabel), each validated.

    Validation is independent of the solver: ``P - I/2`` and ``-(A^T P + P A + 2 alpha P)`` must pass the
    rigorous Cholesky test of :func:`workbench.lyapunov.certificate.verified_positive_definite`.
    Returns None if no rate in ``(0, alpha_max)`` validates.
    """
    a = np.asarray(A, dtype=float)
    n = a.shape[0]
    t0 = time.perf_counter()
    best: tuple[np.ndarray, float] | None = None
    lo, hi = 0.0, alpha_max
    for k in range(steps):
        alpha = hi * 0.5 if k == 0 else 0.5 * (lo + hi)
        P = cp.Variable((n, n), symmetric=True)
        cons = [P >> np.eye(n), a.T @ P + P @ a + 2 * alpha * P << -1e-6 * np.eye(n)]
        prob = cp.Problem(cp.Minimize(cp.lambda_max(P)), cons)
        try:
            prob.solve(solver="CLARABEL")
        except cp.error.SolverError as exc:
            log.info("LMI solver error at alpha=%g: %s", alpha, exc)
            hi = alpha
            continue
        ok = False
        if P.value is not None:
            Pv = 0.5 * (P.value + P.value.T)
            L = -(a.T @ Pv + Pv @ a + 2 * alpha * Pv)
            L = 0.5 * (L + L.T)
            ok = verified_positive_definite(Pv, 0.5) and verified_positive_definite(L, 0.0)
        if ok:
            best = (Pv, alpha)
            lo = alpha
        else:
            hi = alpha
    if best is None:
        return None
    return LMICertificate(best[0], best[1], True, time.perf_counter() - t0)


# ----------------------------------------------------------------------------------------- regional
def _shifted_polynomial_system(r: float, sigma: float) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """Hemisphere system in coordinates shifted to the equilibrium: ``(x, f, h, g, z)``.

    ``h = 0`` is the unit sphere written without its constant term (``c^2 + sigma^2 - 1`` is not exactly 0 in
    floats; the certificate is for the sphere ``|q|^2 = c^2 + sigma^2`` with the float ``c``, ``sigma`` taken
    exactly, which the polynomial field leaves invariant), ``g = e0 >= 0`` the hemisphere, ``z = (dm, de)``.
    """
    x = ca.SX.sym("x", 7)
    c = math.sqrt(1 - sigma**2)
    n = ca.DM(_AXIS)
    m = sigma * n + x[0:3]
    e0 = c + x[3]
    e = sigma * n + x[4:7]
    u = m - e
    f = ca.vertcat(r * (sigma * n - e), -ca.dot(e, u), e0 * u + ca.cross(e, u))
    h = 2 * c * x[3] + x[3] ** 2 + 2 * sigma * x[6] + ca.sumsqr(x[4:7])
    z = ca.vertcat(x[0:3], x[4:7])
    return x, f, h, e0, z


def analytic_lyapunov_matrix() -> np.ndarray:
    """``V_a = 1/2 |dm|^2 + 1/2 |dm - de|^2`` as ``z^T Q z`` with ``z = (dm, de)``."""
    i3 = np.eye(3)
    return np.block([[i3, -0.5 * i3], [-0.5 * i3, 0.5 * i3]])


def analytic_roa_level(r: float, sigma: float) -> float | None:
    """Largest level of ``V_a`` inside ``{e0 > r}``: ``(sqrt(1 - r^2) - sigma)^2 / 4`` (None if empty)."""
    if r >= 1:
        return None
    eps1 = math.sqrt(1 - r * r)
    return (eps1 - sigma) ** 2 / 4 if eps1 > sigma else None


def capture_sets(r: float, sigma: float) -> list[tuple[float, float]]:
    """Analytic capture sets ``T = {|m| <= R, |m - e s| <= delta}`` proved to lie in the region of attraction.

    ``T`` is forward invariant when ``R > sigma + delta`` (``|m|`` decreases on ``|m| = R``) and
    ``sqrt(1 - (R+delta)^2) > r (1 + (sigma + R)/delta)`` (``|u|`` decreases on ``|u| = delta``), and on ``T``
    ``V_a' = -r|dm|^2 - (e0 - r)|u|^2 <= 0`` with equality only at the equilibrium (LaSalle). Returns the
    valid
    ``(R, delta)`` pairs of a fixed search grid (with a 1 % margin on each inequality).
    """
    out: list[tuple[float, float]] = []
    for R in (0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 0.97, 0.99, 0.995, 0.998):
        best: tuple[float, float] | None = None
        for delta in (0.3, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001):
            if R + delta >= 1 or R <= 1.01 * (sigma + delta):
                continue
            if math.sqrt(1 - (R + delta) ** 2) > 1.01 * r * (1 + (sigma + R) / delta):
                best = (R, delta)
                break
        if best is not None:
            out.append(best)
    return out


@dataclass(frozen=True)
class SOSRegion:
    """A validated (or not) SOS region of attraction ``{z^T P z <= rho}`` (scaled coordinates).

    Attributes
    ----------
    candidate : str
        ``"lmi"`` or ``"analytic"``.
    P : numpy.ndarray
    rho : float
        Largest validated level (0 if none).
    validated : bool
    ball_radius : float
        Radius of the largest ball about the equilibrium (in ``(m, e)``) inside the region.
    inside_hemisphere : bool
        The region's ``e``-projection lies in ``|e| < 1``, so it never meets ``e0 = 0``.
    n_solves : int
    solve_time_s : float
    rho_tried : tuple of (float, bool)
    """

    candidate: str
    P: np.ndarray
    rho: float
    validated: bool
    ball_radius: float
    inside_hemisphere: bool
    n_solves: int
    solve_time_s: float
    rho_tried: tuple[tuple[float, bool], ...] = ()


def _max_e_norm(P: np.ndarray, rho: float, sigma: float) -> float:
    """Upper bound on ``|e|`` over ``{z^T P z <= rho}``: ``sigma + sqrt(rho lambda_max((P^-1)_ee))``."""
    Pinv = np.linalg.inv(P)
    return sigma + math.sqrt(rho * float(np.linalg.eigvalsh(Pinv[3:6, 3:6])[-1])) * (1 + 1e-9)


def sos_region_of_attraction(
    r: float,
    sigma: float,
    P: np.ndarray,
    candidate: str,
    levels: Sequence[float] | None = None,
    rho_hi: float | None = None,
    steps: int = 4,
) -> SOSRegion:
    """SOS region of attraction of ``V = z^T P z`` on the unit sphere and hemisphere, validated by the engine.

    For a fixed level ``rho`` the program is ``-V' - eps |z|^2 - s1 (rho - V) - s2 e0 - lam h`` SOS (``s1``,
    ``s2`` SOS quadratic forms, ``lam`` free quadratic), which proves ``V' <= -eps |z|^2`` on
    ``{V <= rho} cap S^3 cap {e0 >= 0}``; :func:`workbench.lyapunov.validate` re-checks it in exact
    arithmetic.
    The margin is ``eps = LYAPUNOV_EPSILON min(1, r)``. ``levels`` are tried in order (stop at the first
    failure) or, if None, a level search of ``steps``
    solves on ``(0, rho_hi]``. The level set is accepted only if it stays in ``|e| < 1``.
    """
    x, f, h, g, z = _shifted_polynomial_system(r, sigma)
    V = ca.mtimes([z.T, ca.DM(P), z])
    vdot = ca.mtimes(ca.gradient(V, x).T, f)
    vp = polynomial_from_sx(V, x)
    vdp = polynomial_from_sx(vdot, x)
    hp = polynomial_from_sx(h, x)
    gp = polynomial_from_sx(g, x)
    # The decrease margin is scaled to the slow rate r (V' = -r|dm|^2 - ... for V_a): any eps > 0 proves
    # strict decrease, and eps > r would make the heavily damped cells infeasible by construction.
    marg = polynomial_from_sx(LYAPUNOV_EPSILON * min(1.0, r) * ca.sumsqr(z), x)
    n = 7
    tried: list[tuple[float, bool]] = []
    t_solve = 0.0

    def attempt(rho: float) -> bool:
        nonlocal t_solve
        prog = SOSProgram(n)
        s1, _ = prog.new_sos_poly(monomials_up_to(n, 1, 1), "s1")
        s2, _ = prog.new_sos_poly(monomials_up_to(n, 1, 1), "s2")
        lam, _ = prog.new_free_poly(monomials_up_to(n, 2, 0), "lam")
        expr = (
            LinPoly.from_polynomial(-vdp - marg)
            - s1.times(Polynomial.constant(n, Fraction(rho)) - vp)
            - s2.times(gp)
            - lam.times(hp)
        )
        prog.add_sos(expr, "roa")
        prog.maximize_gram_margin(1.0)
        t0 = time.perf_counter()
        sol = prog.solve()
        cert = validate(prog, sol, f"V' <= -eps|z|^2 on {{V <= {rho!r}}} cap S^3 cap {{e0 >= 0}}")
        t_solve += time.perf_counter() - t0
        ok = cert.proved and _max_e_norm(P, rho, sigma) < 1.0
        tried.append((rho, bool(ok)))
        return ok

    best = 0.0
    if levels is not None:
        for rho in levels:
            if attempt(rho):
                best = max(best, rho)
            else:
                break
    else:
        # level search below the sampled upper bound: 1/2, then up (success) or down (failure)
        hi = rho_hi if rho_hi is not None else 1.0
        lo = 0.0
        rho = 0.5 * hi
        for _ in range(steps):
            if attempt(rho):
                best = lo = rho
                rho = lo + 0.6 * (hi - lo)
            else:
                hi = rho
                rho = lo + (hi - lo) / 3 if lo > 0 else hi / 3
    lmax = float(np.linalg.eigvalsh(P)[-1])
    ball = math.sqrt(best / lmax) * (1 - 1e-12) if best > 0 else 0.0
    return SOSRegion(
        candidate,
        P,
        best,
        best > 0,
        ball,
        best > 0 and _max_e_norm(P, best, sigma) < 1.0,
        len(tried),
        t_solve,
        tuple(tried),
    )


def _sampled_level_bound(r: float, sigma: float, P: np.ndarray, seed: int = 3, n: int = 40000) -> float:
    """Smallest ``V`` at sampled hemisphere states with ``V' >= 0`` (an upper bound on any certified
    level)."""
    rng = np.random.default_rng(seed)
    q = rng.standard_normal((4, n))
    q /= np.linalg.norm(q, axis=0)
    q *= np.where(q[0] < 0, -1.0, 1.0)
    scale = rng.uniform(0, 1, n) ** 2
    m = sigma * _AXIS[:, None] + rng.standard_normal((3, n)) * scale
    e0, e = q[0], q[1:4]
    u = m - e
    fm = r * (sigma * _AXIS[:, None] - e)
    fe = e0 * u + np.cross(e.T, u.T).T
    zz = np.concatenate([m - sigma * _AXIS[:, None], e - sigma * _AXIS[:, None]])
    dz = np.concatenate([fm, fe])
    V = np.einsum("in,ij,jn->n", zz, P, zz)
    Vd = 2 * np.einsum("in,ij,jn->n", zz, P, dz)
    bad = (Vd >= 0) & (V > 1e-10)
    return float(np.min(V[bad])) if np.any(bad) else 1.0


# ----------------------------------------------------------------------------------------- global
def runaway_counterexample(r: float, sigma: float, horizon: float = 30.0, dt: float = 0.01) -> dict[str, Any]:
    """A trajectory that provably does not converge, with its initial state and a numerical re-run.

    Theorem (derived for this atlas): on the invariant set ``m = p n``, ``e = e_n n`` (rotation about the
    torque
    axis; invariant because ``m'``, ``e'`` stay along ``n``), Salcudean's ``V0 = 1/2 p^2 + r (1 - |e0|)`` is
    continuous and satisfies ``V0' = r (sigma p - e_n^2) >= r (sigma p - 1)`` between sign switches. If
    ``p(0) > 0`` and ``p(0)^2 - 2 r |e0(0)| > 1/sigma^2`` then ``p^2 >= 2 V0 - 2 r > 1/sigma^2`` for all time,
    ``V0`` grows at least at the rate ``c = r (sigma sqrt(2 V0(0) - 2 r) - 1) > 0`` and ``|m| -> infinity``:
    the momentum error grows without bound (the spring torque ``(kp/2) J^-1 e s`` averages out over the
    rotation while the environment torque does not). The initial state chosen: ``e = (1, 0, 0, 0)``,
    ``p(0) = 1.05 sqrt(1/sigma^2 + 2 r)``.
    """
    if sigma <= 0:
        raise ValueError("runaway_counterexample: needs sigma > 0 (sigma = 0 is Salcudean's proved case)")
    p0 = 1.05 * math.sqrt(1 / sigma**2 + 2 * r)
    x0 = np.array([0.0, 0.0, p0, 1.0, 0.0, 0.0, 0.0])
    v0 = 0.5 * p0**2 + r * (1 - 1.0)
    c = r * (sigma * math.sqrt(2 * v0 - 2 * r) - 1)
    # Re-run (numerical illustration; the statement above is the proof).
    steps = round(horizon / dt)
    X = x0[:, None].copy()
    t_rec, v_rec, p_rec = [0.0], [v0], [p0]
    stride = max(1, steps // 50)
    for k in range(steps):
        X = _rk4_step(X, r, sigma, dt, None)
        X[3:7] /= np.linalg.norm(X[3:7], axis=0)
        if (k + 1) % stride == 0:
            p = float(X[2, 0])
            t_rec.append((k + 1) * dt)
            v_rec.append(0.5 * float(np.sum(X[0:3, 0] ** 2)) + r * (1 - abs(float(X[3, 0]))))
            p_rec.append(p)
    v_arr = np.array(v_rec)
    bound_ok = bool(np.all(v_arr >= v0 + c * np.array(t_rec) - 1e-6 * (1 + v_arr)))
    return {
        "kind": "runaway",
        "statement": (
            "On the invariant axis set m = p n, e = e_n n, V0 = p^2/2 + r(1-|e0|) has V0' = r(sigma p - "
            "e_n^2); "
            "p(0)^2 - 2 r |e0(0)| > 1/sigma^2 implies V0(t) >= V0(0) + c t, c > 0, so |m| -> infinity."
        ),
        "initial_state_scaled": x0.tolist(),
        "state_names": ["m_x", "m_y", "m_z", "e0", "e_x", "e_y", "e_z"],
        "p0": p0,
        "condition_lhs": p0**2 - 2 * r * 1.0,
        "condition_rhs": 1 / sigma**2,
        "growth_rate_bound": c,
        "rerun": {"t": t_rec, "V0": v_rec, "p": p_rec, "bound_holds": bound_ok, "dt": dt, "method": "RK4"},
    }


def runaway_threshold(r: float, sigma: float) -> float:
    """``sqrt(1/sigma^2 + 2 r)``: on the torque axis with ``e0 = 1``, a larger ``|m|`` provably runs away."""
    return math.sqrt(1 / max(sigma, 1e-12) ** 2 + 2 * r)


def _poincare_axis(r: float, sigma: float, p: npt.ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Return map of the axis dynamics for a batch of ``p``: ``(phi = -pi, p) -> (phi = pi, P(p))`` and the
    time.

    On the axis ``e = sin(phi/2) n``, ``e0 = cos(phi/2)``: ``phi' = 2 (p - g)``, ``p' = r (sigma - g)``,
    ``g = e_n sgn(e0)``. Entries that stop turning (``phi' <= 0``) or exceed the step cap return NaN.
    """
    pp = np.array(p, dtype=float, ndmin=1).copy()
    phi = np.full_like(pp, -math.pi + 1e-12)
    t = np.zeros_like(pp)
    done = np.zeros(pp.shape, dtype=bool)
    bad = np.zeros(pp.shape, dtype=bool)
    p_out = np.full_like(pp, np.nan)
    t_out = np.full_like(pp, np.nan)

    def rate(ph: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = np.sin(ph / 2) * np.where(np.cos(ph / 2) >= 0, 1.0, -1.0)
        return 2 * (q - g), r * (sigma - g)

    for _ in range(200_000):
        act = ~(done | bad)
        if not np.any(act):
            break
        k1 = rate(phi, pp)
        k2 = rate(phi + dt / 2 * k1[0], pp + dt / 2 * k1[1])
        k3 = rate(phi + dt / 2 * k2[0], pp + dt / 2 * k2[1])
        k4 = rate(phi + dt * k3[0], pp + dt * k3[1])
        dphi = dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        dp = dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        bad |= act & (dphi <= 0)
        act &= ~bad
        cross = act & (phi + dphi >= math.pi)
        frac = np.where(cross, (math.pi - phi) / np.where(dphi > 0, dphi, 1.0), 0.0)
        p_out[cross] = (pp + frac * dp)[cross]
        t_out[cross] = (t + frac * dt)[cross]
        done |= cross
        upd = act & ~cross
        phi = np.where(upd, phi + dphi, phi)
        pp = np.where(upd, pp + dp, pp)
        t = np.where(upd, t + dt, t)
    return p_out, t_out


def periodic_orbit(r: float, sigma: float, dt: float = 5e-3) -> dict[str, Any] | None:
    """The running periodic orbit on the torque axis (found by shooting), with its Floquet multipliers.

    The axis return map ``p -> P(p)`` (one turn of the error rotation, ``phi`` through ``2 pi``) has a fixed
    point
    between the capture region and the runaway (``p* ~ 1/(2 sigma)`` by averaging). It is located by
    a refined sign change of ``P(p) - p`` (vectorised shooting), and the monodromy matrix of the full
    7-state system over one period (central
    differences, tangent to the sphere) gives the Floquet multipliers. Numerical evidence (not a proof):
    returns None if no sign change of ``P(p) - p`` is found in ``p`` in (1.02, 60).
    """
    grid = np.geomspace(1.02, 60.0, 24)
    pn, _ = _poincare_axis(r, sigma, grid, dt)
    vals_a = pn - grid
    idx = [
        i
        for i in range(len(grid) - 1)
        if np.isfinite(vals_a[i]) and np.isfinite(vals_a[i + 1]) and vals_a[i] < 0 < vals_a[i + 1]
    ]
    if not idx:
        return None
    lo, hi = float(grid[idx[0]]), float(grid[idx[0] + 1])
    for _ in range(6):
        pts = np.linspace(lo, hi, 10)
        pn, _ = _poincare_axis(r, sigma, pts, dt)
        dv = pn - pts
        k = next((i for i in range(9) if dv[i] < 0 <= dv[i + 1]), None)
        if k is None:
            break
        lo, hi = float(pts[k]), float(pts[k + 1])
    p_star = 0.5 * (lo + hi)
    _, tt = _poincare_axis(r, sigma, [p_star], dt)
    period = float(tt[0])
    x0 = np.array(
        [0.0, 0.0, p_star, math.cos(-math.pi / 2 + 5e-13), 0.0, 0.0, math.sin(-math.pi / 2 + 5e-13)]
    )
    # Monodromy on the 6-dim tangent space by central differences of the time-T flow.
    basis = np.zeros((7, 6))
    basis[0:3, 0:3] = np.eye(3)
    q = x0[3:7]
    tangent = scipy.linalg.null_space(q[None, :])
    basis[3:7, 3:6] = tangent
    h = 1e-6
    n_steps = round(period / dt)
    dt_eff = period / n_steps
    X = np.concatenate([x0[:, None] + h * basis, x0[:, None] - h * basis], axis=1)
    for _ in range(n_steps):
        X = _rk4_step(X, r, sigma, dt_eff, None)
    D = (X[:, :6] - X[:, 6:]) / (2 * h)
    Mono = np.linalg.lstsq(basis, D, rcond=None)[0]
    mult = np.linalg.eigvals(Mono)
    return {
        "kind": "periodic_orbit_axis",
        "p_star": p_star,
        "period_scaled": period,
        "initial_state_scaled": x0.tolist(),
        "floquet_multipliers": [[float(z.real), float(z.imag)] for z in mult],
        "max_abs_multiplier": float(np.max(np.abs(mult))),
        "method": f"bisection on the axis return map (RK4, dt={dt}), monodromy by central differences",
    }


# ----------------------------------------------------------------------------------------- simulation
def _rhs(X: np.ndarray, r: float, sigma: float, omega: np.ndarray | None) -> np.ndarray:
    m, e0, e = X[0:3], X[3], X[4:7]
    s = np.where(e0 >= 0, 1.0, -1.0)
    es = e * s
    u = m - es
    out = np.empty_like(X)
    out[0:3] = -r * es
    out[2] += r * sigma
    out[3] = -np.sum(e * u, axis=0)
    cr0 = e[1] * u[2] - e[2] * u[1]
    cr1 = e[2] * u[0] - e[0] * u[2]
    cr2 = e[0] * u[1] - e[1] * u[0]
    out[4] = e0 * u[0] + cr0
    out[5] = e0 * u[1] + cr1
    out[6] = e0 * u[2] + cr2
    if omega is not None:
        out[4] -= e[1] * omega[2] - e[2] * omega[1]
        out[5] -= e[2] * omega[0] - e[0] * omega[2]
        out[6] -= e[0] * omega[1] - e[1] * omega[0]
    return out


def _rk4_step(X: np.ndarray, r: float, sigma: float, dt: float, omega: np.ndarray | None) -> np.ndarray:
    k1 = _rhs(X, r, sigma, omega)
    k2 = _rhs(X + 0.5 * dt * k1, r, sigma, omega)
    k3 = _rhs(X + 0.5 * dt * k2, r, sigma, omega)
    k4 = _rhs(X + dt * k3, r, sigma, omega)
    return X + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def sample_initial_states(n: int, seed: int = SAMPLE_SEED, m_radius: float = SAMPLE_M_RADIUS) -> np.ndarray:
    """``(7, n)`` initial states: ``m`` uniform in the ball ``|m| <= m_radius``, ``q`` uniform on ``S^3``."""
    rng = np.random.default_rng(seed)
    q = rng.standard_normal((4, n))
    q /= np.linalg.norm(q, axis=0)
    m = rng.standard_normal((3, n))
    m *= m_radius * rng.uniform(0, 1, n) ** (1 / 3) / np.linalg.norm(m, axis=0)
    return np.concatenate([m, q])


@dataclass(frozen=True)
class CertifiedSets:
    """Sets proved to lie in the region of attraction, used as the simulation's convergence test."""

    sigma: float
    ellipsoids: tuple[tuple[np.ndarray, float], ...] = ()
    capture: tuple[tuple[float, float], ...] = ()

    def contains(self, X: np.ndarray) -> np.ndarray:
        """Boolean mask of states (columns of ``X``, any sign of ``q``) inside some certified set."""
        s = np.where(X[3] >= 0, 1.0, -1.0)
        m = X[0:3]
        e = X[4:7] * s
        inside = np.zeros(X.shape[1], dtype=bool)
        if self.ellipsoids:
            z = np.concatenate([m - self.sigma * _AXIS[:, None], e - self.sigma * _AXIS[:, None]])
            for P, rho in self.ellipsoids:
                inside |= np.einsum("in,ij,jn->n", z, P, z) < rho
        if self.capture:
            mn = np.linalg.norm(m, axis=0)
            un = np.linalg.norm(m - e, axis=0)
            for R, d in self.capture:
                inside |= (mn < R) & (un < d)
        return inside


@dataclass(frozen=True)
class SimulationResult:
    """Classification of sampled initial states (simulation evidence).

    Attributes
    ----------
    n : int
    converged, escaped, undecided : int
        Entered a certified set / reached ``|m| > escape_radius`` / neither within the horizon.
    converged_fraction : float
    criterion : str
    horizon_scaled : float
    dt_scaled : float
    wall_time_s : float
    """

    n: int
    converged: int
    escaped: int
    undecided: int
    converged_fraction: float
    criterion: str
    horizon_scaled: float
    dt_scaled: float
    wall_time_s: float


def simulate_batch(
    r: float,
    sigma: float,
    X0: np.ndarray,
    sets: CertifiedSets | None,
    *,
    max_steps: int,
    dt: float | None = None,
    escape_radius: float | None = None,
    omega: np.ndarray | None = None,
) -> SimulationResult:
    """Vectorised RK4 of the switched scaled system from the columns of ``X0``; classify each state.

    With ``sets`` (a stable cell), a state counts as converged when it enters a certified region of
    attraction; without (an unstable equilibrium), when it ends within ``ATLAS_CONVERGED_DISTANCE`` of the
    equilibrium. ``|m| > escape_radius`` (default ``max(3, 1.2 x runaway_threshold)``, beyond which states
    on the axis
    provably run away) counts as escaped (evidence off the axis). Resolved states
    leave the batch. The sign switch of ``e0`` is evaluated at each RK4 stage (no event location).
    """
    t0 = time.perf_counter()
    if dt is None:
        dt = min(0.05, 0.25 / math.sqrt(r))
    esc = escape_radius if escape_radius is not None else max(3.0, 1.2 * runaway_threshold(r, sigma))
    dt = min(dt, 0.6 / (2 * esc))
    X = X0.copy()
    n = X.shape[1]
    conv = esc_n = 0
    steps_done = 0
    check_every = 10
    for k in range(max_steps):
        X = _rk4_step(X, r, sigma, dt, omega)
        steps_done = k + 1
        if (k + 1) % check_every == 0:
            X[3:7] /= np.linalg.norm(X[3:7], axis=0)
            keep = np.ones(X.shape[1], dtype=bool)
            if sets is not None:
                c = sets.contains(X)
                conv += int(np.sum(c))
                keep &= ~c
            e_mask = np.linalg.norm(X[0:3], axis=0) > esc
            e_mask &= keep
            esc_n += int(np.sum(e_mask))
            keep &= ~e_mask
            X = X[:, keep]
            if X.shape[1] == 0:
                break
    if sets is None and X.shape[1]:
        s = np.where(X[3] >= 0, 1.0, -1.0)
        d = np.sqrt(
            np.sum((X[0:3] - sigma * _AXIS[:, None]) ** 2, axis=0)
            + np.sum((X[4:7] * s[None, :] - sigma * _AXIS[:, None]) ** 2, axis=0)
        )
        near = d < ATLAS_CONVERGED_DISTANCE
        conv += int(np.sum(near))
        X = X[:, ~near]
    undecided = int(X.shape[1])
    crit = (
        "entered a certified region of attraction"
        if sets is not None
        else f"within {ATLAS_CONVERGED_DISTANCE:g} of the (unstable) equilibrium at the horizon"
    )
    return SimulationResult(
        n, conv, esc_n, undecided, conv / n, crit, steps_done * dt, dt, time.perf_counter() - t0
    )


# ----------------------------------------------------------------------------------------- one cell
@dataclass(frozen=True)
class AtlasConfig:
    """Sweep settings (both modes are recorded in the JSON header)."""

    quick: bool
    n_samples: int
    max_steps: int
    sos_steps: int
    lmi_sos: bool

    @classmethod
    def create(cls, quick: bool) -> AtlasConfig:
        """Full: 10,000 samples, 2,400 RK4 steps; quick: 1,000 samples, 600 steps, one SOS candidate."""
        if quick:
            return cls(True, 1000, 600, 2, False)
        return cls(False, 10000, 2400, 2, True)

    def digest(self) -> str:
        """Hash of the settings: a cell file is reused only if it was made with the same settings."""
        return (
            hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:12]
            + f"v{FORMAT_VERSION}"
        )


def analyse_cell(spec: CellSpec, config: AtlasConfig) -> dict[str, Any]:
    """Everything that can be established for one cell (module notes); a JSON-ready dict with timings."""
    t_cell = time.perf_counter()
    cpu_cell = time.process_time()
    timings: dict[str, float] = {}
    r, sigma = spec.r, spec.sigma
    # local
    t0 = time.perf_counter()
    A, _ = scaled_linearisation(r, sigma)
    eig = certified_eigenvalues(A)
    sigma_c = critical_torque_fraction(r)
    stable = eig.sign == "negative"
    lmi = lmi_certificate(A, -eig.max_real) if stable else None
    timings["local_s"] = time.perf_counter() - t0
    # regional
    t0 = time.perf_counter()
    regions: list[SOSRegion] = []
    ellipsoids: list[tuple[np.ndarray, float]] = []
    rho_a = analytic_roa_level(r, sigma)
    if stable:
        if rho_a is not None:
            reg = sos_region_of_attraction(
                r, sigma, analytic_lyapunov_matrix(), "analytic", levels=[rho_a * (1 - 1e-3)]
            )
            regions.append(reg)
        # for zeta > 2 (r < 1/16) the LMI candidate certified no more than V_a in the full sweep: skip it
        if lmi is not None and ((config.lmi_sos and r >= 1 / 16) or rho_a is None):
            P = lmi.P / float(np.linalg.eigvalsh(lmi.P)[-1])
            hi = _sampled_level_bound(r, sigma, P)
            regions.append(sos_region_of_attraction(r, sigma, P, "lmi", rho_hi=hi, steps=config.sos_steps))
    for reg in regions:
        if reg.validated and reg.inside_hemisphere:
            ellipsoids.append((reg.P, reg.rho))
    capture = capture_sets(r, sigma) if stable else []
    timings["sos_s"] = time.perf_counter() - t0
    # global
    t0 = time.perf_counter()
    # sigma = 0 is Salcudean's Theorem 1 (global convergence, proved in the literature, not re-certified here)
    runaway = runaway_counterexample(r, sigma) if sigma > 0 else None
    orbit = periodic_orbit(r, sigma) if (not config.quick and sigma > 0) else None
    timings["global_s"] = time.perf_counter() - t0
    # simulation
    t0 = time.perf_counter()
    X0 = sample_initial_states(config.n_samples)
    sets = CertifiedSets(sigma, tuple(ellipsoids), tuple(capture)) if stable else None
    # an unstable equilibrium attracts only its stable manifold (measure zero): a shorter horizon suffices
    steps = config.max_steps if stable else config.max_steps // 4
    sim = simulate_batch(r, sigma, X0, sets, max_steps=steps)
    timings["simulation_s"] = time.perf_counter() - t0
    timings["cell_s"] = time.perf_counter() - t_cell
    # CPU time of this process (solver threads excluded): less sensitive to a shared, loaded machine
    timings["cell_cpu_s"] = time.process_time() - cpu_cell
    best_sos = max(
        (reg.ball_radius for reg in regions if reg.validated and reg.inside_hemisphere), default=None
    )
    capture_ball = max((min(R - sigma, d / math.sqrt(2)) for R, d in capture), default=None)
    a_ball = (
        math.sqrt(rho_a / float(np.linalg.eigvalsh(analytic_lyapunov_matrix())[-1]))
        if (rho_a is not None and stable)
        else None
    )
    to_si = spec.kv / (2 * spec.inertia)
    return {
        "key": spec.key,
        "label": spec.label,
        "damping_ratio": spec.zeta,
        "stiffness_number_r": r,
        "kp": spec.kp,
        "kv": spec.kv,
        "inertia": spec.inertia,
        "torque_fraction": sigma,
        "torque_N_m": spec.tau0,
        "time_scale_s": spec.time_scale,
        "max_real_eigenvalue": eig.max_real * to_si,
        "max_real_eigenvalue_scaled": eig.max_real,
        "eigenvalue_margin_scaled": eig.margin,
        "eigenvalue_sign": eig.sign,
        "inertia_certificate": eig.inertia_certified,
        "eigenvalues_scaled": [[z.real, z.imag] for z in eig.eigenvalues],
        "critical_torque_fraction": sigma_c,
        "locally_stable": bool(stable),
        "lmi_rate_scaled": lmi.alpha if lmi else None,
        "lmi_rate_per_s": lmi.alpha * to_si if lmi else None,
        "lmi_P": lmi.P.tolist() if lmi else None,
        "sos_regions": [
            {
                "candidate": reg.candidate,
                "rho": reg.rho,
                "validated": reg.validated,
                "inside_hemisphere": reg.inside_hemisphere,
                "ball_radius": reg.ball_radius,
                "n_solves": reg.n_solves,
                "solve_time_s": reg.solve_time_s,
                "levels_tried": [list(t) for t in reg.rho_tried],
                "P": reg.P.tolist(),
            }
            for reg in regions
        ],
        "certified_roa_radius": best_sos,
        "analytic_roa_level": rho_a if stable else None,
        "analytic_roa_radius": a_ball,
        "capture_sets": [list(c) for c in capture],
        "capture_ball_radius": capture_ball,
        "global": "refuted" if sigma > 0 else "open",
        "counterexample": runaway,
        "periodic_orbit": orbit,
        "converged_fraction": sim.converged_fraction,
        "simulation": asdict(sim),
        "timings_s": timings,
    }


# ----------------------------------------------------------------------------------------- sweep
def _cells(quick: bool) -> list[CellSpec]:
    zs = QUICK_DAMPING_GRID if quick else DAMPING_GRID
    ss = QUICK_TORQUE_GRID if quick else TORQUE_GRID
    cells = [cell_spec(z, s) for z in zs for s in ss]
    thesis_zeta = damping_ratio(THESIS_KP, THESIS_KV)
    for s in (0.5,) if quick else TORQUE_GRID:
        c = cell_spec(thesis_zeta, s, label="thesis")
        cells.append(CellSpec(c.zeta, c.sigma, THESIS_KP, THESIS_KV, THESIS_LAMBDA, "thesis"))
    return cells


def _cell_job(spec: CellSpec, config: AtlasConfig, cell_dir: str) -> str:
    """Worker entry point: analyse one cell and write its JSON (so a killed sweep resumes)."""
    logging.getLogger("cvxpy").setLevel(logging.WARNING)
    result = analyse_cell(spec, config)
    result["config_digest"] = config.digest()
    path = Path(cell_dir) / f"{spec.key}.json"
    write_json_atomic(path, result)
    cx = Path(cell_dir) / f"{spec.key}.counterexample.json"
    write_json_atomic(
        cx,
        {
            "cell": spec.key,
            "damping_ratio": spec.zeta,
            "torque_fraction": spec.sigma,
            "r": spec.r,
            "runaway": result["counterexample"],
            "periodic_orbit": result["periodic_orbit"],
            "rerun": f"python -m workbench.studies.atlas OUT --cell {spec.zeta:g},{spec.sigma:g}",
        },
    )
    return spec.key


def _load_done(cell_dir: Path, config: AtlasConfig, key: str) -> dict[str, Any] | None:
    path = cell_dir / f"{key}.json"
    if not path.is_file():
        return None
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError:
        log.warning("%s: unreadable cell file, recomputing", path)
        return None
    if d.get("config_digest") != config.digest():
        return None
    return dict(d)


def run_cells(
    cells: Sequence[CellSpec],
    config: AtlasConfig,
    cell_dir: Path,
    scheduler: str | None,
    workers: int,
    progress: bool = True,
) -> tuple[list[dict[str, Any]], float]:
    """Run the missing cells on dask.distributed; return all cell results and the wall time, s."""
    from dask.distributed import Client, LocalCluster, as_completed
    from tqdm import tqdm

    cell_dir.mkdir(parents=True, exist_ok=True)
    todo = [c for c in cells if _load_done(cell_dir, config, c.key) is None]
    t0 = time.perf_counter()
    if todo:
        cluster = None
        if scheduler:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.WARNING,
            )
            client = Client(cluster)
        try:
            futs = [
                client.submit(
                    _cell_job, c, config, str(cell_dir), key=f"atlas-{c.key}-{config.digest()}", pure=False
                )
                for c in todo
            ]
            bar = tqdm(total=len(todo), desc="torque atlas", disable=not progress)
            for fut in as_completed(futs):
                fut.result()
                bar.update(1)
            bar.close()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    wall = time.perf_counter() - t0
    results = []
    for c in cells:
        d = _load_done(cell_dir, config, c.key)
        if d is None:
            raise RuntimeError(f"cell {c.key} has no result in {cell_dir}")
        results.append(d)
    return results, wall


# ----------------------------------------------------------------------------------------- general J
def _fibonacci_directions(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = math.pi * (1 + math.sqrt(5)) * k
    rad = np.sqrt(1 - z * z)
    return np.stack([rad * np.cos(phi), rad * np.sin(phi), z], axis=1)


def _physical_tangent_jacobian(J: np.ndarray, kp: float, kv: float, printed: bool) -> ca.Function:
    """``(z, tau) -> (f, df/dz)`` of the derived (or printed) system on the tangent chart ``e0 =
    sqrt(1-|e|^2)``.

    Built once per inertia with a symbolic torque, so scans over torque directions only evaluate it.
    """
    tau = ca.SX.sym("tau", 3)
    if printed:
        sys = printed_torque_error_system_3d(J, kp, kv, tau, hemisphere=True)
    else:
        sys = torque_error_system_3d(J, kp, kv, tau, hemisphere=True)
    z = ca.SX.sym("z", 6)
    e0 = ca.sqrt(1 - ca.dot(z[3:6], z[3:6]))
    f = ca.substitute(sys.f, sys.states, ca.vertcat(z[0:3], e0, z[3:6]))
    fr = ca.vertcat(f[0:3], f[4:7])
    return ca.Function("tangent", [z, tau], [fr, ca.jacobian(fr, z)], ["z", "tau"], ["f", "A"])


def _physical_tangent_eigs(
    fun: ca.Function, J: np.ndarray, kp: float, kv: float, tau: np.ndarray
) -> np.ndarray:
    """Eigenvalues (1/s) of the tangent linearisation at the stationary point (3.30)."""
    e_eq = 2 / kp * J @ tau
    zeq = np.concatenate([kv * e_eq, e_eq])
    f, A = fun(zeq, tau)
    res = np.array(f).ravel()
    if np.max(np.abs(res)) > 1e-9 * max(1.0, float(np.max(np.abs(tau)))):
        raise ValueError(f"general-J equilibrium residual {np.max(np.abs(res)):.3g}")
    return np.asarray(np.linalg.eigvals(np.array(A)))


def _physical_rhs(
    X: np.ndarray, J: np.ndarray, Jinv: np.ndarray, kp: float, kv: float, tau: np.ndarray
) -> np.ndarray:
    mu, e0, e = X[0:3], X[3], X[4:7]
    s = np.where(e0 >= 0, 1.0, -1.0)
    es = e * s
    w = Jinv @ (mu - kv * es)
    out = np.empty_like(X)
    out[0:3] = tau[:, None] - 0.5 * kp * (Jinv @ es)
    out[3] = -0.5 * np.sum(e * w, axis=0)
    out[4:7] = 0.5 * (e0 * w + np.cross(e.T, w.T).T)
    return out


def general_inertia_study(
    J: np.ndarray,
    name: str,
    kp: float = THESIS_KP,
    kv: float = THESIS_KV,
    sigmas: Sequence[float] = TORQUE_GRID,
    n_dirs: int = 48,
    n_samples: int = 2000,
    steps: int = 5000,
) -> dict[str, Any]:
    """Thesis gains with a general inertia (3.35 or Table 2.2): local verdicts over torque directions,
    runaway.

    For each torque fraction the torque ``tau = (kp/2) sigma J^-1 d`` is applied along ``n_dirs`` directions
    ``d`` (plus the principal axes) and the derived and printed linearisations are classified. Along a
    principal axis ``a`` (``J a = lambda_a a``) the axis set is invariant and the runaway theorem of
    :func:`runaway_counterexample` applies with the same ``r = kp/kv^2`` and ``sigma``; it is re-run on the
    physical derived system. A sampled simulation (evidence) at the worst direction reports the fraction
    within
    ``ATLAS_CONVERGED_DISTANCE`` (scaled) of the equilibrium at the horizon.
    """
    J = np.asarray(J, dtype=float)
    lam, axes = np.linalg.eigh(J)
    dirs = np.concatenate([_fibonacci_directions(n_dirs), axes.T, -axes.T])
    rows = []
    r = stiffness_number(kp, kv)
    fun_d = _physical_tangent_jacobian(J, kp, kv, printed=False)
    fun_p = _physical_tangent_jacobian(J, kp, kv, printed=True)
    for sigma in sigmas:
        worst = -np.inf
        worst_dir = dirs[0]
        n_stable = n_stable_p = 0
        for d in dirs:
            tau = 0.5 * kp * sigma * np.linalg.solve(J, d)
            ev = _physical_tangent_eigs(fun_d, J, kp, kv, tau)
            evp = _physical_tangent_eigs(fun_p, J, kp, kv, tau)
            n_stable += int(np.max(ev.real) < 0)
            n_stable_p += int(np.max(evp.real) < 0)
            if np.max(ev.real) > worst:
                worst, worst_dir = float(np.max(ev.real)), d
        rows.append(
            {
                "torque_fraction": sigma,
                "stable_directions_derived": n_stable,
                "stable_directions_printed": n_stable_p,
                "n_directions": len(dirs),
                "worst_max_real_eigenvalue_per_s": worst,
                "worst_direction": worst_dir.tolist(),
            }
        )
    # runaway along the principal axis with the largest inertia, sigma = 0.5, on the physical system
    a = axes[:, -1]
    sigma = 0.5
    tau = 0.5 * kp * sigma * np.linalg.solve(J, a)
    p0 = 1.05 * math.sqrt(1 / sigma**2 + 2 * r)
    X = np.concatenate([kv * p0 * a, [1.0, 0.0, 0.0, 0.0]])[:, None]
    Jinv = np.linalg.inv(J)
    dt = 0.01 * 2 * lam[-1] / kv
    growth = []
    for k in range(3000):
        k1 = _physical_rhs(X, J, Jinv, kp, kv, tau)
        k2 = _physical_rhs(X + 0.5 * dt * k1, J, Jinv, kp, kv, tau)
        k3 = _physical_rhs(X + 0.5 * dt * k2, J, Jinv, kp, kv, tau)
        k4 = _physical_rhs(X + dt * k3, J, Jinv, kp, kv, tau)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        X[3:7] /= np.linalg.norm(X[3:7], axis=0)
        if (k + 1) % 500 == 0:
            growth.append([(k + 1) * dt, float(np.linalg.norm(X[0:3, 0]) / kv)])
    # sampled simulation at sigma = 0.5 along the worst direction (evidence)
    sim_rows = []
    X0s = sample_initial_states(n_samples)
    for sigma_s in (0.3, 0.6, 0.8):
        row = (
            next(rw for rw in rows if abs(rw["torque_fraction"] - sigma_s) < 1e-12)
            if any(abs(rw["torque_fraction"] - sigma_s) < 1e-12 for rw in rows)
            else rows[0]
        )
        d = np.asarray(row["worst_direction"])
        tau = 0.5 * kp * sigma_s * np.linalg.solve(J, d)
        e_eq = sigma_s * d
        X = X0s.copy()
        X[0:3] *= kv
        h = 0.1 * 2 * lam[0] / kv
        for _ in range(steps):
            k1 = _physical_rhs(X, J, Jinv, kp, kv, tau)
            k2 = _physical_rhs(X + 0.5 * h * k1, J, Jinv, kp, kv, tau)
            k3 = _physical_rhs(X + 0.5 * h * k2, J, Jinv, kp, kv, tau)
            k4 = _physical_rhs(X + h * k3, J, Jinv, kp, kv, tau)
            X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        s = np.where(X[3] >= 0, 1.0, -1.0)
        dist = np.sqrt(
            np.sum((X[0:3] / kv - e_eq[:, None]) ** 2, axis=0)
            + np.sum((X[4:7] * s - e_eq[:, None]) ** 2, axis=0)
        )
        sim_rows.append(
            {
                "torque_fraction": sigma_s,
                "direction": d.tolist(),
                "converged_fraction": float(np.mean(dist < ATLAS_CONVERGED_DISTANCE)),
                "horizon_s": steps * h,
                "n": n_samples,
            }
        )
    return {
        "name": name,
        "J_kg_m2": J.tolist(),
        "principal_moments": lam.tolist(),
        "kp": kp,
        "kv": kv,
        "local": rows,
        "runaway_axis": a.tolist(),
        "runaway_p0": p0,
        "runaway_growth_scaled_m": growth,
        "simulation": sim_rows,
    }


# ----------------------------------------------------------------------------------------- rotating body
def rotating_body_study(r: float, sigma: float, w_max: float = 3.0, n_w: int = 31) -> dict[str, Any]:
    """``J = lambda I`` with the body turning at a constant scaled rate ``w = (2 lambda/kv) omega``.

    The equilibrium keeps ``e = sigma n`` (an unbiased torque estimate) and moves in ``m`` by
    ``[e0 I + [e x]]^-1 (e x w)``; its local stability is scanned for ``w`` along and across ``n``. For a
    time-varying ``|w(t)| <= W`` the derivative of ``V_a`` gains ``u.(e x w) <= W |u|``, so on
    ``{e0 s >= r + kappa}`` with ``kappa > r``, ``V_a' < 0`` wherever ``V_a > W^2 / (8 r (kappa - r))``: the
    sublevel set ``V_a <= (sqrt(1-(r+kappa)^2) - sigma)^2/4`` is invariant and every trajectory in it enters
    ``V_a <= rho_W``; the torque-estimate error is then ``|e s - sigma n| <= 2 sqrt(rho_W)`` (in units of the
    largest measurable torque ``kp/2``). ``robust_W`` is the largest ``W`` for which this holds (None if
    none).
    """
    ws = np.linspace(0.0, w_max, n_w)
    scan = {}
    for label, direction in (("parallel", _AXIS), ("perpendicular", np.array([1.0, 0.0, 0.0]))):
        vals = []
        for w in ws:
            A, zeq = scaled_linearisation(r, sigma, omega=w * direction)
            vals.append(
                [
                    float(w),
                    float(np.max(np.linalg.eigvals(A).real)),
                    float(np.linalg.norm(zeq[0:3] - zeq[3:6])),
                ]
            )
        scan[label] = vals
    best_w: float | None = None
    best = None
    for kappa in np.linspace(r * 1.05, 1.0, 200):
        if r + kappa >= 1:
            break
        rho_out = (
            (math.sqrt(1 - (r + kappa) ** 2) - sigma) ** 2 / 4
            if math.sqrt(1 - (r + kappa) ** 2) > sigma
            else 0
        )
        if rho_out <= 0:
            continue
        w_lim = math.sqrt(rho_out * 8 * r * (kappa - r))
        if best_w is None or w_lim > best_w:
            best_w, best = w_lim, (float(kappa), float(rho_out))
    return {
        "r": r,
        "sigma": sigma,
        "scan": scan,
        "robust_W": best_w,
        "robust_kappa_rho_out": best,
        "estimate_error_bound_at_half_W": (2 * math.sqrt((0.5 * best_w) ** 2 / (8 * r * (best[0] - r))))
        if best_w is not None and best is not None
        else None,
    }


# ----------------------------------------------------------------------------------------- atlas
ATLAS_HEADER = {
    "title": "Stability atlas of the 3-D torque estimator (Salcudean observer (3.28)) under constant torque",
    "damping_ratio_formula": "zeta = kv / (2 sqrt(kp))  (= 1/(2 sqrt(r)), r = kp/kv^2; independent of "
    "lambda)",
    "torque_fraction_formula": "sigma = |J tau0| / (kp/2)",
    "scaled_system": "mu = kv m, t = (2 lambda/kv) t~: m' = r(sigma n - e s), e0' = -e.(m - e s), "
    "e' = [e0 I + [e x]](m - e s), s = sgn(e0)",
    "units": "kp, kv as in (3.28) (thesis labels N m, N m s); inertia kg m^2; max_real_eigenvalue 1/s",
    "local": "eigenvalues of the tangent linearisation with a Bauer-Fike margin and a rigorous inertia "
    "certificate; LMI rate validated by rigorous Cholesky tests",
    "certified_roa_radius": "radius (scaled (m, e) units) of the largest ball about the equilibrium inside "
    "an "
    "SOS region of attraction validated by workbench.lyapunov (null if none)",
    "global": "'refuted' for sigma > 0: runaway counterexample (proof in the counterexample file); "
    "an SOS global search is not run because no global certificate can exist",
    "converged_fraction": "simulation evidence: fraction of sampled initial states (|m| <= 1 scaled, "
    "attitude error uniform on S^3, seed 1993) that enter a certified region of "
    "attraction within the horizon (RK4); for unstable cells, within 1e-3 of the "
    "equilibrium at the horizon",
    "printed_vs_derived": "printed (4.60) is conjugate to the derived system by (m,e) -> (-m,-e), "
    "tau0 -> -tau0; with rotational equivariance the printed atlas is identical",
}


def _atlas_rows(results: Sequence[dict[str, Any]], cell_dir_name: str) -> list[dict[str, Any]]:
    rows = []
    for d in results:
        rows.append(
            {
                "damping_ratio": d["damping_ratio"],
                "kp": d["kp"],
                "kv": d["kv"],
                "inertia": d["inertia"],
                "torque_fraction": d["torque_fraction"],
                "label": d["label"],
                "max_real_eigenvalue": d["max_real_eigenvalue"],
                "locally_stable": d["locally_stable"],
                "eigenvalue_sign": d["eigenvalue_sign"],
                "lmi_rate_per_s": d["lmi_rate_per_s"],
                "certified_roa_radius": d["certified_roa_radius"],
                "analytic_roa_radius": d["analytic_roa_radius"],
                "global": d["global"],
                "converged_fraction": d["converged_fraction"],
                "escaped_fraction": d["simulation"]["escaped"] / d["simulation"]["n"],
                "undecided_fraction": d["simulation"]["undecided"] / d["simulation"]["n"],
                "counterexample_file": f"{cell_dir_name}/{d['key']}.counterexample.json",
                "cell_file": f"{cell_dir_name}/{d['key']}.json",
                "solve_time_s": d["timings_s"]["cell_s"],
                "cpu_time_s": d["timings_s"].get("cell_cpu_s"),
            }
        )
    return rows


def atlas_figure(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Atlas figure: converged fraction per cell, stability markers, the closed-form boundary, thesis
    gains."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = [rw for rw in rows if rw["label"] == "grid"]
    zs = sorted({rw["damping_ratio"] for rw in grid})
    ss = sorted({rw["torque_fraction"] for rw in grid})
    img = np.full((len(ss), len(zs)), np.nan)
    for rw in grid:
        img[ss.index(rw["torque_fraction"]), zs.index(rw["damping_ratio"])] = rw["converged_fraction"]
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.8))
    im = ax[0].imshow(img, origin="lower", aspect="auto", cmap="viridis", vmin=0, vmax=1)
    ax[0].set_xticks(range(len(zs)), [f"{z:g}" for z in zs])
    ax[0].set_yticks(range(len(ss)), [f"{s:g}" for s in ss])
    for rw in grid:
        i, j = ss.index(rw["torque_fraction"]), zs.index(rw["damping_ratio"])
        mark = "o" if rw["locally_stable"] else "x"
        ax[0].plot(j, i, mark, color="w" if rw["locally_stable"] else "r", ms=5)
        if rw["undecided_fraction"] > 0.1:
            # slow (heavily damped) cells whose states had not reached a certified set by the horizon
            ax[0].text(
                j, i - 0.3, f"?{rw['undecided_fraction']:.2f}", color="orange", fontsize=6, ha="center"
            )
        if rw["certified_roa_radius"]:
            ax[0].text(j, i + 0.25, f"{rw['certified_roa_radius']:.2f}", color="w", fontsize=6, ha="center")
    ax[0].set_xlabel("damping ratio zeta = kv / (2 sqrt(kp))")
    ax[0].set_ylabel("torque fraction sigma = |J tau0| / (kp/2)")
    ax[0].set_title(
        "converged fraction (simulation); o stable, x unstable;\nnumber: certified ball radius; "
        "?x: undecided at horizon; global: refuted in every cell",
        fontsize=8,
    )
    fig.colorbar(im, ax=ax[0])
    zz = np.geomspace(0.05, 2000, 400)
    ax[1].semilogx(
        zz,
        [critical_torque_fraction(1 / (4 * z * z)) for z in zz],
        "k-",
        label="local stability boundary sigma_c (closed form)",
    )
    for rw in grid:
        ax[1].plot(
            rw["damping_ratio"],
            rw["torque_fraction"],
            "o" if rw["locally_stable"] else "x",
            color="tab:blue" if rw["locally_stable"] else "tab:red",
            ms=4,
        )
    th = [rw for rw in rows if rw["label"] == "thesis"]
    if th:
        ax[1].plot(
            [rw["damping_ratio"] for rw in th],
            [rw["torque_fraction"] for rw in th],
            "s",
            mfc="none",
            color="tab:orange",
            label=f"thesis gains (zeta = {th[0]['damping_ratio']:.4g})",
        )
    ax[1].set_xlabel("damping ratio zeta")
    ax[1].set_ylabel("torque fraction sigma")
    ax[1].set_ylim(0, 1)
    ax[1].legend(fontsize=7, loc="lower right")
    ax[1].set_title("locally stable (o) / unstable (x), certified eigenvalue signs", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _section(
    out: Path, rows: list[dict[str, Any]], extras: dict[str, Any], quick: bool, command: str
) -> None:
    from workbench.report.section import Block, Claim, Section, write_section

    th = sorted((rw for rw in rows if rw["label"] == "thesis"), key=lambda rw: rw["torque_fraction"])
    sig_c = critical_torque_fraction(stiffness_number(THESIS_KP, THESIS_KV))
    grid = [rw for rw in rows if rw["label"] == "grid"]
    n_stable = sum(rw["locally_stable"] for rw in grid)
    n_roa = sum(rw["certified_roa_radius"] is not None for rw in grid)
    text = (
        "The derived error system is nondimensionalised by mu = kv m, t = (2 lambda/kv) t~; two numbers fix "
        "its "
        "shape: the damping ratio zeta = kv/(2 sqrt(kp)) (lambda drops out because J^-1 multiplies both "
        "gains "
        "in (3.28)) and the torque fraction sigma = |J tau0|/(kp/2). "
        f"Local stability has the closed-form boundary sigma_c = sqrt(2/(1+sqrt(1+4r^2))), r = 1/(4 zeta^2); "
        f"{n_stable} of {len(grid)} grid cells are locally stable (certified eigenvalue signs, LMI rates), "
        f"{n_roa} have an SOS region of attraction validated by the verification engine. "
        "Global convergence is REFUTED for every sigma > 0, any damping: on the invariant set of rotations "
        "about "
        "the torque axis, Salcudean's V0 = |m|^2/2 + r(1-|e0|) satisfies V0' = r(sigma m.n - e_n^2), so a "
        "momentum error with (m.n)^2 > 1/sigma^2 + 2r grows without bound (the bounded spring torque "
        "averages "
        "out while the constant torque does not). The thesis's Theorem 2 (one axis) claims convergence from "
        "any "
        "initial state; the same argument refutes it for large initial velocity errors. A closed-form "
        "Lyapunov "
        "function V_a = |m - sigma n|^2/2 + |m - e s|^2/2 has V_a' = -r|m - sigma n|^2 - (e0 s - r)|m - e "
        "s|^2, "
        "which proves regional convergence for zeta > 1/2."
    )
    if th:
        conv = ", ".join(f"{rw['torque_fraction']:g}: {rw['converged_fraction']:.3f}" for rw in th)
        text_th = (
            f"Thesis gains (kp = {THESIS_KP}, kv = {THESIS_KV}, J = 0.9 g m^2 I): zeta = "
            f"{damping_ratio(THESIS_KP, THESIS_KV):.4f}. The equilibrium is locally exponentially stable "
            f"only for "
            f"sigma < {sig_c:.4f}; for torques above {100 * sig_c:.1f} % of the largest measurable torque "
            f"kp/2 the "
            "equilibrium is unstable and the estimate oscillates or the observer runs away. So the "
            "estimator is NOT "
            "safe for every torque it can measure. Below that it converges from a certified neighbourhood, "
            "but "
            "not from every initial state. Converged fraction (|m| <= 1 samples) by sigma: " + conv + "."
        )
    else:
        text_th = ""
    blocks = [
        Block("text", text=text),
        Block("figure", text="Torque-estimator stability atlas", path="torque3d_atlas.png"),
    ]
    if text_th:
        blocks.append(Block("text", text=text_th))
    blocks.append(
        Block(
            "table",
            text="Atlas cells (scaled units; radius = certified ball, '-' none)",
            columns=(
                "zeta",
                "sigma",
                "max Re eig (1/s)",
                "locally stable",
                "ROA radius",
                "global",
                "converged",
            ),
            rows=tuple(
                (
                    f"{rw['damping_ratio']:.4g}",
                    f"{rw['torque_fraction']:g}",
                    f"{rw['max_real_eigenvalue']:.4g}",
                    "yes" if rw["locally_stable"] else "no",
                    f"{rw['certified_roa_radius']:.3f}" if rw["certified_roa_radius"] else "-",
                    rw["global"],
                    f"{rw['converged_fraction']:.3f}",
                )
                for rw in rows
            ),
        )
    )
    for key in ("general_inertia", "rotating_body", "multilink"):
        if key in extras:
            blocks.append(Block("text", text=extras[key]["summary"]))
    measured = (
        f"global convergence refuted for every torque fraction > 0 (runaway counterexample); locally "
        f"stable iff sigma < sigma_c(zeta); thesis gains: stable iff sigma < {sig_c:.3f}"
    )
    claim = Claim(
        claim="3-D torque estimator under constant torque",
        thesis="open (Sections 4.3.2, 4.4)",
        measured=measured,
        verdict="partly confirmed",
        reason="the conjectured stability holds locally and regionally (certified) for "
        "sigma < sigma_c, fails locally above it, and never holds globally",
    )
    section = Section(
        key="atlas",
        title="The open 3-D question: stability atlas of the torque estimator",
        command=command,
        blocks=tuple(blocks),
        claims=(claim,),
        quick=quick,
    )
    # The report section lives in its own folder: build/proofs also holds the proof files' section.
    section_dir = out / "atlas_section"
    section_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "torque3d_atlas.png", section_dir / "torque3d_atlas.png")
    write_section(section_dir, section)


def run_atlas(
    out_dir: str | Path,
    quick: bool = False,
    scheduler: str | None = None,
    workers: int = 2,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) the atlas sweep; write ``torque3d_atlas.json``, the figure and the report section.

    The section goes to ``out_dir/atlas_section/section.json`` (``out_dir`` is shared with the proofs).

    Parameters
    ----------
    out_dir : path
        Output directory (e.g. ``build/proofs``); per-cell files go to ``out_dir/torque3d_cells/``.
    quick : bool
        Coarse grid and fewer samples.
    scheduler : str, optional
        Address of an existing dask scheduler; default a local cluster.
    workers : int
        Workers of the local cluster.

    Returns
    -------
    dict
        The atlas document.
    """
    if workers < 1:
        raise ValueError(f"run_atlas: workers must be >= 1, got {workers}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    config = AtlasConfig.create(quick)
    cells = _cells(quick)
    results, wall = run_cells(cells, config, out / "torque3d_cells", scheduler, workers, progress)
    rows = _atlas_rows(results, "torque3d_cells")
    extras: dict[str, Any] = {}
    t0 = time.perf_counter()
    r_th = stiffness_number(THESIS_KP, THESIS_KV)
    extras["checks"] = {
        "scaling_residual_derived": scaling_residual(cell_spec(0.5625, 0.5)),
        "scaling_residual_printed_conjugate": scaling_residual(cell_spec(0.5625, 0.5), printed=True),
        "printed_conjugacy_residual": printed_conjugacy_residual(r_th, 0.5),
        "rotational_equivariance_residual": equivariance_residual(r_th, 0.5),
        "identity_tolerance": ERROR_SYSTEM_IDENTITY_REL,
    }
    if not quick:
        from workbench.model.rigid_body import load_flotor

        models = Path(__file__).resolve().parent.parent / "models"
        gen = []
        for fname, label in (
            ("simulation_flotor.toml", "J (3.35)"),
            ("flotor.toml", "identified J, Table 2.2"),
        ):
            body = load_flotor(models / fname)
            gen.append(general_inertia_study(body.inertia_com, label))
        lines = []
        for g in gen:
            crit = next(
                (
                    rw["torque_fraction"]
                    for rw in g["local"]
                    if rw["stable_directions_derived"] < rw["n_directions"]
                ),
                None,
            )
            last_ok = max(
                (
                    rw["torque_fraction"]
                    for rw in g["local"]
                    if rw["stable_directions_derived"] == rw["n_directions"]
                ),
                default=None,
            )
            lines.append(
                f"{g['name']}: principal moments "
                f"{', '.join(f'{1e3 * v:.3f}' for v in g['principal_moments'])}"
                f" g m^2; every sampled torque direction is locally stable for sigma <= {last_ok}, "
                f"some are unstable from sigma = {'none' if crit is None else crit}; "
                "printed and derived agree in the count of stable "
                "directions (conjugacy tau -> -tau); runaway along the largest principal axis "
                f"(|m| grows {g['runaway_growth_scaled_m'][0][1]:.1f} -> "
                f"{g['runaway_growth_scaled_m'][-1][1]:.1f})"
            )
        extras["general_inertia"] = {
            "studies": gen,
            "summary": "General inertia, thesis gains: " + "; ".join(lines),
        }
    if not quick:
        from workbench.studies.multilink_observer import theorem4_check, two_link_arm

        ml = theorem4_check(two_link_arm())
        th4 = ml["theorem4"]
        ff = ml["first_failing_radius"]
        fail_txt = f"{ff:.3g}" if ff is not None else f"> {ml['largest_tested_radius']:.3g}"
        extras["multilink"] = {
            "result": ml,
            "summary": (
                "Multi-link (4.5), simplified Nicosia-Tomei observer on a two-link arm (1 kg, 0.5 m links, "
                f"Kp = 100 I, kv = 30, |q'| <= {ml['M']:g} rad/s): the error dynamics (4.81)/(4.84) are "
                "confirmed by simulating arm plus observer. Theorem 4's region (4.86) has radius "
                f"{th4['radius']:.4g} "
                f"(velocity radius {th4['velocity_radius']:.3g}, kc = {th4['kc']:.3g}); "
                f"{100 * ml['converged_fraction_inside']:.1f} % of {ml['n']} sampled errors inside it "
                f"converge. "
                f"The SOS estimate (exact Coriolis term instead of the kc bound) certifies V' < 0 up to "
                f"|x'| = {ml['sos']['velocity_radius']:.3g}, a region of radius {ml['sos']['radius']:.4g}; "
                "sampled rays first fail at radius "
                f"{fail_txt}"
                ": Theorem 4 holds and is conservative."
            ),
        }
    rot = rotating_body_study(r_th, 0.5)
    rot_cells = {
        f"zeta={z:g}": rotating_body_study(1 / (4 * z * z), 0.5)["robust_W"] for z in (1.0, 2.0, 10.0)
    }
    par = rot["scan"]["parallel"]
    perp = rot["scan"]["perpendicular"]
    w_par = next((w for w, re, _ in par if re >= 0), None)
    w_perp = next((w for w, re, _ in perp if re >= 0), None)
    to_si = THESIS_KV / (2 * THESIS_LAMBDA)
    extras["rotating_body"] = {
        "thesis": rot,
        "robust_W_by_zeta_sigma_0.5": rot_cells,
        "summary": (
            "Rotating body (J = lambda I, constant omega): the equilibrium keeps e = sigma n, so the torque "
            "estimate stays unbiased, and moves in m by [e0 I + [e x]]^-1 (e x w), w = (2 lambda/kv) omega. "
            f"Thesis gains, sigma = 0.5: the moved equilibrium loses stability at |w| = "
            f"{w_par if w_par is not None else '> 3'} along n and {w_perp if w_perp is not None else '> 3'} "
            f"across "
            f"(x {to_si:.0f} rad/s per unit w). Robust result for time-varying |w| <= W from V_a (zeta > 1/2 "
            f"only; none at the thesis gains): largest W at sigma = 0.5: "
            + ", ".join(f"{k}: {v:.3g}" if v is not None else f"{k}: none" for k, v in rot_cells.items())
            + ". For a general J the inertial J turns with the body, so the stationary point "
            "e = (2/kp) J_I(t) tau0 moves and there is no equilibrium."
        ),
    }
    extras_time = time.perf_counter() - t0
    solve_times = [rw["solve_time_s"] for rw in rows]
    doc = {
        "header": {
            **ATLAS_HEADER,
            "quick": quick,
            "config": asdict(config),
            "n_cells": len(rows),
            "sweep_wall_time_s": wall,
            "extras_time_s": extras_time,
            "cell_solve_time_s": {"mean": float(np.mean(solve_times)), "max": float(np.max(solve_times))},
            "thesis_gains": {
                "kp": THESIS_KP,
                "kv": THESIS_KV,
                "inertia": THESIS_LAMBDA,
                "damping_ratio": damping_ratio(THESIS_KP, THESIS_KV),
                "critical_torque_fraction": critical_torque_fraction(r_th),
            },
            "checks": extras["checks"],
        },
        "cells": rows,
        "general_inertia": extras.get("general_inertia"),
        "rotating_body": extras["rotating_body"],
        "multilink": extras.get("multilink"),
    }
    write_json_atomic(out / "torque3d_atlas.json", doc)
    atlas_figure(rows, out / "torque3d_atlas.png")
    cmd = f"python -m workbench.studies.atlas {out}{' --quick' if quick else ''}"
    _section(out, rows, extras, quick, cmd)
    return doc


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: ``python -m workbench.studies.atlas OUT_DIR [--quick] [--scheduler ADDR] [--workers N] [--cell
    Z,S]``."""
    ap = argparse.ArgumentParser(
        prog="python -m workbench.studies.atlas", description=__doc__.splitlines()[0]
    )
    ap.add_argument("out_dir")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--scheduler", default=None, help="address of an existing dask scheduler")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cell", default=None, help="ZETA,SIGMA: analyse one cell and write its files only")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    if args.cell:
        try:
            z_s, s_s = args.cell.split(",")
            spec = cell_spec(float(z_s), float(s_s))
        except ValueError as exc:
            ap.error(f"--cell expects ZETA,SIGMA (e.g. 0.5625,0.5): {exc}")
        config = AtlasConfig.create(args.quick)
        cell_dir = Path(args.out_dir) / "torque3d_cells"
        cell_dir.mkdir(parents=True, exist_ok=True)
        _cell_job(spec, config, str(cell_dir))
        log.info("cell %s written to %s", spec.key, cell_dir)
        return 0
    run_atlas(
        args.out_dir,
        quick=args.quick,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.no_progress,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
