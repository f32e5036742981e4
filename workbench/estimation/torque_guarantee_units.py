"""A direction-robust region of the torque estimator in physical terms (rad/s, degrees, N m).

The region :class:`~workbench.estimation.torque_guarantee.TorqueRegion` is ``{z^T P z <= rho}`` in scaled
coordinates ``z = (m - p, e - p)``, ``m = mu / kv``, for every torque direction ``|p| = sigma`` at once. Two
physical balls are proved to lie inside it for every direction:

* the fresh start of a position-measuring observer: correct attitude estimate (``e = 0``, ``e0 = 1``) and an
  angular-velocity-estimate error ``w_err = J^-1 mu`` (rad/s) with ``|w_err| <= R_w``; then ``m = J w_err /
  kv`` and ``z = (J w / kv - p, -p)``;
* no velocity error (``mu = 0``) and an attitude-estimate error of angle ``theta`` (``|e| = sin(theta/2)``,
  ``e0 = cos(theta/2) > 0``): ``z = (-p, e - p)``.

Each is an S-lemma: with ``x = (w, p)`` (or ``(e, p)``), ``z = T x``, the ball is inside for every ``p`` if
``l1 >= 0`` and ``l2`` exist with ``N = l1 D_ball + l2 D_p - T^T P T >= 0`` and ``rho - l1 R^2 - l2 sigma^2 >=
0`` (then ``rho - z^T P z >= l1 (R^2 - |w|^2) + l2 (sigma^2 - |p|^2) >= 0`` on the ball and the direction
sphere). ``l1, l2`` come from a small SDP (cvxpy/Clarabel); the two inequalities are then CHECKED in exact
rational arithmetic (``N`` positive definite by an exact LDL^T factorisation in fractions, the constant
non-negative), never taken from the solver status; the radius is bisected on that exact check. The balls
are on the exact unit sphere while the certificate's sphere is ``|q|^2 = c^2 + sigma^2`` with the float ``c``
(equal to 1 up to one rounding; see :mod:`workbench.estimation.torque_guarantee`).

The torque a fraction ``sigma`` means is ``|tau0| = (kp/2) sigma |J^-1 d|`` over unit ``d``: from
``(kp/2) sigma / lambda_max`` (weakest) to ``(kp/2) sigma / lambda_min`` (strongest), N m; whether the six
coils produce it comes from :func:`workbench.estimation.torque_range.coil_sigma_bounds`.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import cvxpy as cp
import numpy as np

from workbench.core.resources import models_dir
from workbench.estimation.torque_guarantee import TorqueRegion
from workbench.estimation.torque_range import coil_sigma_bounds
from workbench.lyapunov.certificate import exact_positive_definite
from workbench.lyapunov.level_search import largest_certified_level
from workbench.model.actuation import ActuationModel, load_actuation

__all__ = [
    "PhysicalRadii",
    "attitude_transform",
    "ball_inside",
    "physical_radii",
    "ray_radius_bound",
    "velocity_scale",
    "velocity_transform",
]

log = logging.getLogger(__name__)

#: Relative resolution of the radius bisections.
RADIUS_REL_TOL = 1e-4
#: Interior margin asked of the S-lemma SDP (relative to ``||T^T P T||``), so its rounded point passes the
#: exact check.
S_LEMMA_MARGIN = 1e-9
#: Sampled (ray, direction) pairs for the upper bounds of :func:`ray_radius_bound`.
N_RAYS = 4000


@dataclass(frozen=True)
class PhysicalRadii:
    """Physical balls proved inside a direction-robust region, and the torque the fraction means.

    Attributes
    ----------
    sigma : float
        Torque fraction.
    w_err_rad_per_s : float
        Largest ``R_w`` (rad/s) checked: every ``|w_err| <= R_w`` with ``e = 0`` is in the region for every
        direction (0 when none, e.g. no validated region).
    w_err_checked : bool
        The S-lemma inequalities at ``R_w`` passed the exact check.
    w_err_upper_rad_per_s : float
        Sampled upper bound on any such radius (rays and directions; numerical).
    attitude_deg : float
        Largest attitude-estimate error angle (degrees) checked with ``w_err = 0``.
    attitude_checked : bool
    attitude_upper_deg : float
        Sampled upper bound (degrees).
    torque_weakest_N_m, torque_strongest_N_m : float
        ``|tau0|`` of this ``sigma`` along the direction of largest and smallest principal moment, N m.
    coil_sigma_every, coil_sigma_some : float
        Largest fraction the coils produce in every / in some direction (exact, torque_range).
    coils_every_direction, coils_some_direction : bool
        ``sigma`` within those.
    """

    sigma: float
    w_err_rad_per_s: float
    w_err_checked: bool
    w_err_upper_rad_per_s: float
    attitude_deg: float
    attitude_checked: bool
    attitude_upper_deg: float
    torque_weakest_N_m: float
    torque_strongest_N_m: float
    coil_sigma_every: float
    coil_sigma_some: float
    coils_every_direction: bool
    coils_some_direction: bool


def velocity_scale(region: TorqueRegion) -> Fraction:
    """``kv / lambda_ref`` (rad/s per unit of the scaled velocity ``w~ = w lambda_ref / kv``), exact."""
    return Fraction(region.kv) / Fraction(region.lambda_ref)


def velocity_transform(region: TorqueRegion) -> list[list[Fraction]]:
    """Exact ``T`` with ``z = T (w~, p)`` at ``e = 0``, ``w_err = velocity_scale * w~`` (rad/s):
    ``z = (J w_err / kv - p, -p) = (Jn w~ - p, -p)`` (an O(1) matrix for a well-scaled SDP)."""
    J = [[Fraction(float(v)) for v in row] for row in np.asarray(region.J, dtype=float)]
    kv = Fraction(region.kv) / velocity_scale(region)
    T = [[Fraction(0)] * 6 for _ in range(6)]
    for i in range(3):
        for j in range(3):
            T[i][j] = J[i][j] / kv
        T[i][3 + i] = Fraction(-1)
        T[3 + i][3 + i] = Fraction(-1)
    return T


def attitude_transform() -> list[list[Fraction]]:
    """Exact ``T`` with ``z = T (e, p)`` at ``mu = 0``: ``z = (-p, e - p)``."""
    T = [[Fraction(0)] * 6 for _ in range(6)]
    for i in range(3):
        T[i][3 + i] = Fraction(-1)
        T[3 + i][i] = Fraction(1)
        T[3 + i][3 + i] = Fraction(-1)
    return T


def _quad_form(T: list[list[Fraction]], P: np.ndarray) -> list[list[Fraction]]:
    Pf = [[Fraction(float(v)) for v in row] for row in P]
    PT = [[sum((Pf[i][k] * T[k][j] for k in range(6)), Fraction(0)) for j in range(6)] for i in range(6)]
    return [[sum((T[k][i] * PT[k][j] for k in range(6)), Fraction(0)) for j in range(6)] for i in range(6)]


class _BallTest:
    """The S-lemma test of :func:`ball_inside` for one region and ``T``, its SDP built once (radius a
    parameter)."""

    def __init__(self, region: TorqueRegion, T: list[list[Fraction]]) -> None:
        self.region = region
        self.Q = _quad_form(T, np.asarray(region.P, dtype=float))
        Qf = np.array([[float(v) for v in row] for row in self.Q])
        scale = max(1.0, float(np.max(np.abs(Qf))))
        d1 = np.diag([1.0, 1, 1, 0, 0, 0])
        d2 = np.diag([0.0, 0, 0, 1, 1, 1])
        self.l1, self.l2 = cp.Variable(nonneg=True), cp.Variable()
        self.r2 = cp.Parameter(nonneg=True)
        N = self.l1 * d1 + self.l2 * d2 - Qf
        cons = [0.5 * (N + N.T) >> S_LEMMA_MARGIN * scale * np.eye(6)]
        self.prob = cp.Problem(cp.Minimize(self.l1 * self.r2 + self.l2 * region.sigma**2), cons)

    def __call__(self, radius: float) -> bool:
        if self.region.rho <= 0:
            return False
        self.r2.value = radius**2
        try:
            with warnings.catch_warnings():
                # an inaccurate SDP point is harmless: the exact check below decides
                warnings.simplefilter("ignore", UserWarning)
                self.prob.solve(solver="CLARABEL")
        except cp.error.SolverError as err:
            log.debug("S-lemma SDP failed: %s", err)
            return False
        if self.l1.value is None or self.l2.value is None:
            return False
        a, b = Fraction(max(0.0, float(self.l1.value))), Fraction(float(self.l2.value))
        sigma = Fraction(self.region.sigma)
        if Fraction(self.region.rho) - a * Fraction(radius) ** 2 - b * sigma**2 < 0:
            return False
        Q = self.Q
        Nx = [
            [(a if (i == j and i < 3) else 0) + (b if (i == j and i >= 3) else 0) - Q[i][j] for j in range(6)]
            for i in range(6)
        ]
        return exact_positive_definite(Nx)


def ball_inside(region: TorqueRegion, T: list[list[Fraction]], radius: float) -> bool:
    """Whether ``{|x_1| <= radius} x {|p| = sigma}`` maps into ``{z^T P z <= rho}`` (S-lemma, exact check).

    ``x = (x_1 (3), p (3))``, ``z = T x``. The multipliers come from a small SDP; the inequalities are then
    checked in fractions (module notes).
    """
    return _BallTest(region, T)(radius)


def ray_radius_bound(
    region: TorqueRegion, T: list[list[Fraction]], seed: int = 13, n: int = N_RAYS, unit: bool = False
) -> float:
    """Sampled upper bound on the ball radius: least ``t`` with ``V(T (t u, p)) = rho`` over random unit
    ``u`` and directions ``p`` (closed-form root of a quadratic in ``t``; ``unit`` caps ``t`` at 1)."""
    rng = np.random.default_rng(seed)
    Tf = np.array([[float(v) for v in row] for row in T])
    P = np.asarray(region.P, dtype=float)
    u = rng.standard_normal((n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    d = rng.standard_normal((n, 3))
    p = region.sigma * d / np.linalg.norm(d, axis=1, keepdims=True)
    zu = np.concatenate([u, np.zeros((n, 3))], axis=1) @ Tf.T
    zp = np.concatenate([np.zeros((n, 3)), p], axis=1) @ Tf.T
    qa = np.einsum("ni,ij,nj->n", zu, P, zu)
    qb = 2 * np.einsum("ni,ij,nj->n", zu, P, zp)
    qc = np.einsum("ni,ij,nj->n", zp, P, zp) - region.rho
    if np.any(qc > 0):
        return 0.0
    t = (-qb + np.sqrt(np.maximum(qb**2 - 4 * qa * qc, 0.0))) / (2 * qa)
    best = float(np.min(t))
    return min(best, 1.0) if unit else best


def _round_down(value: Fraction) -> float:
    """The largest float not above ``value`` (a proved radius must not be rounded up)."""
    f = float(value)
    return f if Fraction(f) <= value else math.nextafter(f, -math.inf)


def _largest_radius(ok: Any, hi: float) -> float:
    if hi <= 0:
        return 0.0
    return largest_certified_level(ok, hi=hi, try_hi=True, rel_tol=RADIUS_REL_TOL).level


def physical_radii(
    region: TorqueRegion,
    *,
    com: Any = (0.0, 0.0, 0.0),
    force: Any = (0.0, 0.0, 0.0),
    actuation: ActuationModel | None = None,
) -> PhysicalRadii:
    """The physical balls of a direction-robust region and the torque its fraction means (module notes).

    Parameters
    ----------
    region : TorqueRegion
        From :func:`~workbench.estimation.torque_guarantee.certify_direction_robust_region`.
    com : array_like, shape (3,)
        Centre of mass in the body frame, m (the coils' torque is taken about it).
    force : array_like, shape (3,)
        Force the coils produce meanwhile, N (zero: a pure torque; the weight: hovering).
    actuation : ActuationModel, optional
        The coils; default ``models/actuation.toml``.

    Returns
    -------
    PhysicalRadii
        Radii 0 (unchecked) when the region is not validated.
    """
    sigma = region.sigma
    Tv, Ta = velocity_transform(region), attitude_transform()
    if region.validated and region.rho > 0:
        w_hi = ray_radius_bound(region, Tv)
        w = _largest_radius(_BallTest(region, Tv), w_hi)
        s_hi = ray_radius_bound(region, Ta, unit=True)
        s = _largest_radius(_BallTest(region, Ta), s_hi)
    else:
        w_hi = w = s_hi = s = 0.0
    act = actuation if actuation is not None else load_actuation(models_dir() / "actuation.toml")
    moments = np.linalg.eigvalsh(np.asarray(region.J, dtype=float))
    half = 0.5 * region.kp * sigma
    bounds = coil_sigma_bounds(act, region.J, region.kp, com=com, force=force)
    vs = velocity_scale(region)
    return PhysicalRadii(
        sigma,
        _round_down(vs * Fraction(w)),
        w > 0,
        float(vs * Fraction(w_hi)),
        # rounded down like the velocity radius: a float conversion never reports more than was checked
        math.degrees(2 * math.asin(min(1.0, s))) * (1 - 1e-12),
        s > 0,
        math.degrees(2 * math.asin(min(1.0, s_hi))),
        half / float(moments[-1]),
        half / float(moments[0]),
        bounds.every_direction,
        bounds.some_direction,
        sigma <= bounds.every_direction,
        sigma <= bounds.some_direction,
    )
