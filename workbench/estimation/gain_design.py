"""Orientation gains ``(kp, kv)`` of the torque estimator for a target bandwidth: guarantee and noise cost.

Not in the thesis (Section 3.5 gives one pair, ``kp = 0.16 kg^2 m^4 s^-2``, ``kv = 0.45 N m s``). For a flotor
and a target small-angle natural frequency ``omega_n`` (rad/s) this module lays out the one-parameter family
of pairs with that frequency over a damping grid and, for each pair, what it guarantees and what it costs.

**The family.** Linearised about zero error, body at rest, no torque, the derived error system
(:func:`workbench.estimation.error_systems.torque_error_system_3d`) is ``mu' = -(kp/2) J^-1 e``,
``e' = 1/2 J^-1 (mu - kv e)``, so ``e'' + (kv/2) J^-1 e' + (kp/4) J^-2 e = 0``. ``J^-1`` and ``J^-2`` share
the principal axes, so along the principal axis of moment ``lambda_a`` the poles are the roots of
``s^2 + (kv / (2 lambda_a)) s + kp / (4 lambda_a^2)``:

    omega_a = sqrt(kp) / (2 lambda_a),        zeta = kv / (2 sqrt(kp))   (the same on every axis).

The design uses the **largest** principal moment ``lambda_max``, so every axis is at least ``omega_n`` fast:
``kp = (2 lambda_max omega_n)^2``, ``kv = 2 zeta sqrt(kp)``; the other axes are faster by
``lambda_max / lambda_a`` (the spread is reported). For ``zeta > 1`` the slowest pole,
``omega_n (zeta - sqrt(zeta^2 - 1))``, is much slower than ``omega_n``: the table gives the slowest decay
rate ``min(-Re s)`` beside it.

**Guarantee.** The torque fraction ``sigma = |J tau0| / (kp/2)`` fixes the shape of the error dynamics with
``J / lambda_max`` and ``r = kp / kv^2 = 1 / (4 zeta^2)`` (the scaled system of
:mod:`workbench.estimation.torque_guarantee`). The certified torque fraction of a pair is the largest
``sigma`` found by bisection (to ``sigma_resolution``) at which ``certify_direction_robust_region`` proves
(exact check) a region of attraction valid for every torque direction that also contains every fresh-start
state: attitude error zero and angular-velocity-estimate error ``|J^-1 mu|`` up to ``min_w_err_rad_s``
(a region that is a speck guarantees nothing; :func:`checked_fresh_start_radius`: the larger of a
closed-form sufficient radius and the certifier's exactly checked S-lemma radius). The bisection assumes
the certified ``sigma`` form an interval ``[0, sigma*]``; the
reported ``sigma`` was itself certified. Each certification is an SOS solve of seconds, so by default
(``certify_mode="best"``) only what the recommendation needs is certified: the pairs within the noise cap,
by decreasing local boundary, each tried once just above the best certified so far (a refused pair is
labelled ``"not above"``, its own range not computed). In N m: a torque of magnitude ``T`` along the
unit ``d`` has ``sigma = T |J d| / (kp/2)``, so the torque guaranteed in **every** direction is
``sigma kp / (2 lambda_max)`` and along the smallest-moment axis ``sigma kp / (2 lambda_min)``. Beside it,
the local boundary: the largest ``sigma`` at which the linearisation at the equilibrium (3.30) is stable
for every **sampled** direction (numerical evidence; for ``J = lambda I`` it is the atlas's closed form
``sqrt(2 / (1 + sqrt(1 + 4 r^2)))`` whatever the direction). The guarantee is for the continuous error
system of a body at rest; the noise figures below are for the discrete update.

**Cost** (:mod:`workbench.estimation.estimate_noise`). The steady-state standard deviations of the torque
estimate (N m) and of the corrected angular velocity (5.93) (rad/s) under the sensor's attitude noise: the
real 500 Hz update (:func:`workbench.estimation.observers.build_torque_update`, CF4, the configured hold and
substeps) is linearised about the body at rest at the identity attitude, no torque (``sigma = 0``), with
respect to its state and the measurement noise ``n`` (``q_measured = exp(n)``, white, per axis
``attitude_noise_rad``, plus ``quantum^2 / 12`` when quantised); the covariance is
``scipy.linalg.solve_discrete_lyapunov``. At rest the A/D skew has no effect. A pair whose discrete update
is unstable at the sample rate gets no noise figure.

**Recommendation.** Among the pairs whose discrete update is stable and whose two noise figures are at most
``noise_cap`` times those of the reference gains (default: the thesis's, on the same flotor), the one with the
largest certified torque in every direction (ties: the lower torque noise).

All quantities SI: ``kp`` kg^2 m^4 s^-2 (N m kg m^2), ``kv`` N m s, N m, rad/s, kg m^2.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from workbench.core.errors import BadInputError
from workbench.core.sphere_sampling import directions_with_axes
from workbench.estimation.estimate_noise import (
    DEFAULT_SIGMA_RESOLUTION,
    NoiseFigures,
    NoiseLinearisation,
    TorqueLinearisation,
    attitude_noise_std,
    checked_inertia,
    positive_number,
)
from workbench.estimation.observer_config import EstimatorConfig, EstimatorModel, ObserverGains
from workbench.model.rigid_body import FlotorParams
from workbench.model.sensor import SensorModel

__all__ = [
    "CERTIFY_MODES",
    "DEFAULT_MIN_W_ERR_RAD_S",
    "DEFAULT_NOISE_CAP",
    "DEFAULT_SIGMA_RESOLUTION",
    "DEFAULT_ZETA_GRID",
    "QUICK_ZETA_GRID",
    "SEARCH_STATUSES",
    "CertifyFunction",
    "GainDesign",
    "GainRow",
    "RegionLike",
    "SigmaSearch",
    "axis_natural_frequencies",
    "certified_torque_fraction",
    "checked_fresh_start_radius",
    "design_gains",
    "fresh_start_radius",
    "gains_for_natural_frequency",
    "slowest_decay_rate",
]

log = logging.getLogger(__name__)

#: Damping ratios ``zeta = kv / (2 sqrt(kp))`` of the default design grid.
DEFAULT_ZETA_GRID: tuple[float, ...] = (0.3, 0.4, 0.5, 0.6, 0.7, 0.85, 1.0, 1.25, 1.5, 2.0, 3.0)
#: The coarse grid of ``--quick``.
QUICK_ZETA_GRID: tuple[float, ...] = (0.5, 0.7, 1.0, 2.0)
#: Default noise cap: a pair may be at most this many times noisier than the reference gains (both figures).
DEFAULT_NOISE_CAP = 2.0
#: Default fresh-start angular-velocity-estimate error a certified region must contain, rad/s. Not from the
#: thesis: a flotor released while turning at up to about 1 rev/s (6.3 rad/s) is inside it.
DEFAULT_MIN_W_ERR_RAD_S = 10.0
#: Directions sampled for the local boundary (Fibonacci sphere; the principal axes of J are added).
LOCAL_DIRECTIONS = 48


class RegionLike(Protocol):
    """What the design reads from a certified region (``TorqueRegion`` of
    :mod:`workbench.estimation.torque_guarantee`)."""

    @property
    def validated(self) -> bool: ...

    @property
    def rho(self) -> float: ...

    @property
    def sigma(self) -> float: ...


#: ``certify(J, kp, kv, sigma, **options) -> region``: proves a direction-robust region of attraction.
CertifyFunction = Callable[..., RegionLike]
#: ``radius(region) -> rad/s``: the largest fresh-start angular-velocity-estimate error the region contains.
RadiusFunction = Callable[[RegionLike], float]


# ------------------------------------------------------------------------------------------- the family


def gains_for_natural_frequency(J: Any, omega_n: float, zeta: float) -> tuple[float, float]:
    """``(kp, kv)`` whose slowest principal axis has small-angle natural frequency ``omega_n`` and damping
    ``zeta``.

    ``kp = (2 lambda_max omega_n)^2`` (kg^2 m^4 s^-2), ``kv = 2 zeta sqrt(kp)`` (N m s), with ``lambda_max``
    the largest principal moment of ``J`` (kg m^2): every other axis is faster (module docstring).
    """
    lam = float(np.linalg.eigvalsh(checked_inertia(J))[-1])
    w = positive_number(omega_n, "omega_n (rad/s)")
    z = positive_number(zeta, "zeta")
    kp = (2.0 * lam * w) ** 2
    return kp, 2.0 * z * math.sqrt(kp)


def axis_natural_frequencies(J: Any, kp: float) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (ascending, kg m^2) and the small-angle natural frequency of each,
    ``sqrt(kp) / (2 lambda_a)`` (rad/s)."""
    lam = np.linalg.eigvalsh(checked_inertia(J))
    return lam, math.sqrt(positive_number(kp, "kp")) / (2.0 * lam)


def slowest_decay_rate(omega_n: float, zeta: float) -> float:
    """``min(-Re s)`` over the roots of ``s^2 + 2 zeta omega_n s + omega_n^2`` (1/s): ``zeta omega_n`` when
    underdamped, ``omega_n (zeta - sqrt(zeta^2 - 1))`` when overdamped."""
    if zeta < 1:
        return zeta * omega_n
    return omega_n * (zeta - math.sqrt(zeta * zeta - 1.0))


# --------------------------------------------------------------------------------------- certified sigma


#: What the bisection on sigma found for a pair (``SigmaSearch.status``).
SEARCH_STATUSES = ("certified", "none", "not above", "not searched")
#: Which pairs get the (costly) certified-sigma bisection: every pair, only what the recommendation needs
#: (the pairs within the noise cap, largest local boundary first, each tried just above the best so far), or
#: none.
CERTIFY_MODES = ("all", "best", "none")
#: Relative safety factor on the closed-form fresh-start radius (floating-point eigenvalues).
RADIUS_SAFETY = 1e-9


@dataclass(frozen=True)
class SigmaSearch:
    """The bisection on the torque fraction for one pair.

    Attributes
    ----------
    sigma : float
        Largest certified ``sigma`` (0 unless ``status == "certified"``).
    rho : float
        Level of the region certified there (scaled units of the certifier; 0 if none).
    w_err_rad_s : float
        Fresh-start angular-velocity-estimate error (rad/s) the region certified there contains.
    status : str
        ``"certified"``; ``"none"`` (no sigma tried was accepted); ``"not above"`` (the one sigma tried, just
        above the best pair's, was not accepted: this pair cannot beat it, its own range is not computed);
        ``"not searched"`` (its local boundary is below the best certified sigma, or certification was off).
    failed_at : float or None
        Smallest sigma tried that was not accepted.
    tried : tuple of (sigma, accepted, rho, w_err_rad_s)
    """

    sigma: float = 0.0
    rho: float = 0.0
    w_err_rad_s: float = 0.0
    status: str = "not searched"
    failed_at: float | None = None
    tried: tuple[tuple[float, bool, float, float], ...] = ()


def certified_torque_fraction(
    J: Any,
    kp: float,
    kv: float,
    *,
    upper: float,
    certify: CertifyFunction,
    radius: RadiusFunction,
    min_w_err_rad_s: float = DEFAULT_MIN_W_ERR_RAD_S,
    resolution: float = DEFAULT_SIGMA_RESOLUTION,
    options: Mapping[str, Any] | None = None,
    beat: float = 0.0,
) -> SigmaSearch:
    """Largest ``sigma`` in ``(0, upper)`` (bisection to ``resolution``) with a certified region.

    A ``sigma`` is accepted when ``certify(J, kp, kv, sigma, **options)`` returns a region that passed the
    exact check (``validated``) with ``rho > 0`` and ``radius(region) >= min_w_err_rad_s``. ``upper`` (the
    local boundary) is never tried: no region exists beyond it and the equilibrium is marginal on it. With
    ``beat > 0`` only a ``sigma`` above it matters: ``beat + resolution`` is tried first and, if refused, the
    search stops (status ``"not above"``).
    """
    opts = dict(options or {})
    tried: list[tuple[float, bool, float, float]] = []
    best: tuple[float, float, float] | None = None
    failed: float | None = None

    def accept(sig: float) -> bool:
        nonlocal best, failed
        region = certify(J, kp, kv, sig, **opts)
        ok = bool(region.validated) and region.rho > 0
        w = float(radius(region)) if ok else 0.0
        ok = ok and w >= min_w_err_rad_s
        tried.append((sig, ok, float(region.rho) if ok else 0.0, w))
        log.info("kp=%.4g kv=%.4g sigma=%.4f: %s (w_err %.3g rad/s)", kp, kv, sig, ok, w)
        if ok:
            best = (sig, float(region.rho), w)
        else:
            failed = sig if failed is None else min(failed, sig)
        return ok

    lo, hi = 0.0, float(upper)
    if beat > 0:
        first = beat + resolution
        if first >= hi:
            return SigmaSearch(status="not searched")
        if not accept(first):
            return SigmaSearch(status="not above", failed_at=failed, tried=tuple(tried))
        lo = first
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if accept(mid):
            lo = mid
        else:
            hi = mid
    if best is None:
        return SigmaSearch(status="none", failed_at=failed, tried=tuple(tried))
    return SigmaSearch(best[0], best[1], best[2], "certified", failed, tuple(tried))


def fresh_start_radius(region: Any) -> float:
    """Fresh-start angular-velocity-estimate error (rad/s) that a region ``{z^T P z <= rho}`` contains.

    A fresh start has attitude error zero, ``e = 0``, and angular-velocity-estimate error
    ``w = J^-1 mu``; in the certifier's coordinates (``m = mu / kv``, ``z = (m - p, e - p)``, ``|p| = sigma``)
    ``z = (J w / kv, 0) + (-p, -p)``. By the triangle inequality in the ``P`` norm,
    ``|z|_P <= |J| |w| sqrt(lmax(P_mm)) / kv + sigma sqrt(lmax(P_mm + P_me + P_em + P_ee))``, so every
    ``|w| <= R`` with ``R = kv (sqrt(rho) - sigma sqrt(lmax(S))) / (lmax(J) sqrt(lmax(P_mm)))`` is inside for
    every direction ``p`` (a sufficient radius, reduced by :data:`RADIUS_SAFETY`). 0 when none is.
    """
    P = np.asarray(region.P, dtype=float)
    rho, sig = float(region.rho), float(region.sigma)
    if rho <= 0:
        return 0.0
    Pmm = P[0:3, 0:3]
    S = P[0:3, 0:3] + P[0:3, 3:6] + P[3:6, 0:3] + P[3:6, 3:6]
    b = sig * math.sqrt(max(0.0, float(np.linalg.eigvalsh(0.5 * (S + S.T))[-1])))
    a = math.sqrt(float(np.linalg.eigvalsh(0.5 * (Pmm + Pmm.T))[-1]))
    room = math.sqrt(rho) - b
    if room <= 0 or a <= 0:
        return 0.0
    lam = float(np.linalg.eigvalsh(np.asarray(region.J, dtype=float))[-1])
    return float(region.kv) * room / (lam * a) * (1.0 - RADIUS_SAFETY)


def checked_fresh_start_radius(region: Any) -> float:
    """The larger of :func:`fresh_start_radius` and the S-lemma radius of
    :func:`workbench.estimation.torque_guarantee_units.physical_radii` when its inequalities passed the exact
    check (sharper: about 10.8 against 7.8 rad/s for the thesis flotor at zeta = 1, sigma = 0.325)."""
    from workbench.estimation.torque_guarantee_units import physical_radii

    mine = fresh_start_radius(region)
    pr = physical_radii(region)
    return max(mine, float(pr.w_err_rad_per_s) if pr.w_err_checked else 0.0)


def _default_certifier() -> tuple[CertifyFunction, RadiusFunction]:
    from workbench.estimation import torque_guarantee as tg

    return tg.certify_direction_robust_region, checked_fresh_start_radius


# ------------------------------------------------------------------------------------------------ design


@dataclass(frozen=True)
class GainRow:
    """One pair of the family (or the reference pair) with its guarantee and its noise.

    Attributes
    ----------
    label : str
        ``"grid"`` or the reference's label (``"thesis"``).
    zeta : float
        ``kv / (2 sqrt(kp))``.
    kp : float
        kg^2 m^4 s^-2.
    kv : float
        N m s.
    axis_omega_rad_s : ndarray, shape (3,)
        Small-angle natural frequency of each principal axis (ascending moments: fastest first), rad/s.
    slowest_decay_1_s : float
        ``min(-Re s)`` of the slowest axis, 1/s.
    local_sigma : float
        Local boundary over sampled directions (numerical evidence).
    search : SigmaSearch
        The certified torque fraction.
    noise : NoiseFigures or None
        None: the 500 Hz update is unstable for this pair.
    moments_kg_m2 : ndarray, shape (3,)
        Principal moments of the inertia, ascending, kg m^2.
    """

    label: str
    zeta: float
    kp: float
    kv: float
    axis_omega_rad_s: np.ndarray
    slowest_decay_1_s: float
    local_sigma: float
    search: SigmaSearch
    noise: NoiseFigures | None
    moments_kg_m2: np.ndarray

    @property
    def r(self) -> float:
        """``kp / kv^2 = 1 / (4 zeta^2)``."""
        return self.kp / self.kv**2

    def torque_every_direction(self, sigma: float) -> float:
        """Torque (N m) of fraction ``sigma`` reached in every direction: ``sigma kp / (2 lambda_max)``."""
        return sigma * self.kp / (2.0 * float(self.moments_kg_m2[-1]))

    def torque_best_direction(self, sigma: float) -> float:
        """Along the smallest-moment axis: ``sigma kp / (2 lambda_min)`` (N m)."""
        return sigma * self.kp / (2.0 * float(self.moments_kg_m2[0]))

    @property
    def certified_torque_N_m(self) -> float:
        """Certified torque in every direction, N m."""
        return self.torque_every_direction(self.search.sigma)

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON-ready record (units in the keys)."""
        n = self.noise
        return {
            "label": self.label,
            "zeta": self.zeta,
            "r": self.r,
            "kp_kg2_m4_s2": self.kp,
            "kv_N_m_s": self.kv,
            "axis_omega_rad_s": self.axis_omega_rad_s.tolist(),
            "slowest_decay_1_s": self.slowest_decay_1_s,
            "certified_sigma": self.search.sigma,
            "certify_status": self.search.status,
            "certify_failed_at_sigma": self.search.failed_at,
            "certified_rho": self.search.rho,
            "certified_w_err_rad_s": self.search.w_err_rad_s,
            "certified_torque_every_direction_N_m": self.certified_torque_N_m,
            "certified_torque_best_direction_N_m": self.torque_best_direction(self.search.sigma),
            "local_sigma_sampled": self.local_sigma,
            "local_torque_every_direction_N_m": self.torque_every_direction(self.local_sigma),
            "sigma_tried": [
                {"sigma": s, "accepted": ok, "rho": rho, "w_err_rad_s": w}
                for s, ok, rho, w in self.search.tried
            ],
            "discrete_update_stable": n is not None,
            "spectral_radius": None if n is None else n.spectral_radius,
            "torque_noise_std_N_m": None if n is None else n.torque_std_N_m.tolist(),
            "omega_corrected_noise_std_rad_s": None if n is None else n.omega_corrected_std_rad_s.tolist(),
        }


@dataclass(frozen=True)
class GainDesign:
    """The family for one flotor and target frequency, the reference pair and the recommendation.

    Attributes
    ----------
    flotor : str
    inertia_kg_m2 : ndarray, shape (3, 3)
        About the centre of mass, body frame.
    moments_kg_m2 : ndarray, shape (3,)
        Principal moments, ascending; the design uses the largest.
    bandwidth_rad_s : float
        Target natural frequency of the slowest axis.
    rows : tuple of GainRow
        The damping grid, ascending ``zeta``.
    reference : GainRow or None
        The reference gains (thesis's) on the same flotor, at their own frequency.
    noise_cap : float
        Factor on the reference's noise figures.
    recommended : int or None
        Index into ``rows``; None when no pair meets the cap with a certified range.
    reason : str
        Why (or why not) the recommendation.
    min_w_err_rad_s, sigma_resolution : float
    certifier : str
        Which certifier produced the guarantees.
    certify_mode : str
        Which pairs were certified (:data:`CERTIFY_MODES`).
    """

    flotor: str
    inertia_kg_m2: np.ndarray
    moments_kg_m2: np.ndarray
    bandwidth_rad_s: float
    rows: tuple[GainRow, ...]
    reference: GainRow | None
    noise_cap: float
    recommended: int | None
    reason: str
    min_w_err_rad_s: float
    sigma_resolution: float
    certifier: str
    certify_mode: str = "best"

    def within_cap(self, row: GainRow) -> bool | None:
        """Both noise figures of ``row`` at most ``noise_cap`` times the reference's (None: no reference)."""
        if self.reference is None or self.reference.noise is None:
            return None
        return _within_cap(row, self.reference, self.noise_cap)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready record."""
        return {
            "flotor": self.flotor,
            "inertia_kg_m2": self.inertia_kg_m2.tolist(),
            "principal_moments_kg_m2": self.moments_kg_m2.tolist(),
            "design_moment_kg_m2": float(self.moments_kg_m2[-1]),
            "bandwidth_rad_s": self.bandwidth_rad_s,
            "axis_frequency_spread": float(self.moments_kg_m2[-1] / self.moments_kg_m2[0]),
            "min_w_err_rad_s": self.min_w_err_rad_s,
            "sigma_resolution": self.sigma_resolution,
            "noise_cap_factor": self.noise_cap,
            "certifier": self.certifier,
            "certify_mode": self.certify_mode,
            "rows": [{**r.as_dict(), "within_noise_cap": self.within_cap(r)} for r in self.rows],
            "reference": None if self.reference is None else self.reference.as_dict(),
            "recommended_index": self.recommended,
            "recommended": None
            if self.recommended is None
            else {**self.rows[self.recommended].as_dict(), "within_noise_cap": True},
            "reason": self.reason,
            "evidence": {
                "certified": "proved: a region of attraction for every torque direction passed the exact "
                "check",
                "local": "numerical evidence: linearisation stable over sampled directions",
                "noise": "linearised 500 Hz update, discrete Lyapunov equation (checked by Monte Carlo in "
                "tests)",
            },
        }


def _row(
    label: str,
    zeta: float,
    kp: float,
    kv: float,
    J: np.ndarray,
    lin: TorqueLinearisation,
    noise: NoiseLinearisation,
    sigma_noise: float,
    directions: np.ndarray,
    resolution: float,
) -> GainRow:
    """A pair with its frequencies, local boundary and noise; the certified sigma is filled in later."""
    moments, omegas = axis_natural_frequencies(J, kp)
    return GainRow(
        label,
        zeta,
        kp,
        kv,
        omegas,
        slowest_decay_rate(float(omegas[-1]), zeta),
        lin.local_boundary(kp, kv, directions, resolution),
        SigmaSearch(),
        noise.noise(kp, kv, sigma_noise),
        moments,
    )


#: Built linearisations per (body parameters, configuration): building them costs seconds, evaluating them
#: milliseconds, and a design (or a test) reuses the same flotor.
_LINEARISATIONS: dict[tuple[Any, ...], tuple[TorqueLinearisation, NoiseLinearisation]] = {}


def _linearisations(
    flotor: FlotorParams, config: EstimatorConfig
) -> tuple[TorqueLinearisation, NoiseLinearisation]:
    key = (flotor.theta.tobytes(), config)
    if key not in _LINEARISATIONS:
        _LINEARISATIONS[key] = (
            TorqueLinearisation(flotor.inertia_com),
            NoiseLinearisation(EstimatorModel(flotor, config)),
        )
    return _LINEARISATIONS[key]


def _within_cap(r: GainRow, ref: GainRow, cap: float) -> bool:
    if r.noise is None or ref.noise is None:
        return False
    return (
        r.noise.torque_N_m <= cap * ref.noise.torque_N_m
        and r.noise.omega_rad_s <= cap * ref.noise.omega_rad_s
    )


def design_gains(
    flotor: FlotorParams,
    bandwidth_rad_s: float,
    config: EstimatorConfig,
    sensor: SensorModel,
    *,
    zeta_grid: Sequence[float] = DEFAULT_ZETA_GRID,
    reference: ObserverGains | None = None,
    reference_label: str = "thesis",
    noise_cap: float = DEFAULT_NOISE_CAP,
    min_w_err_rad_s: float = DEFAULT_MIN_W_ERR_RAD_S,
    sigma_resolution: float = DEFAULT_SIGMA_RESOLUTION,
    certify_mode: str = "best",
    certify_reference: bool = True,
    certify: CertifyFunction | None = None,
    radius: RadiusFunction | None = None,
    certify_options: Mapping[str, Any] | None = None,
    certifier_name: str | None = None,
) -> GainDesign:
    """The family of orientation gains with natural frequency ``bandwidth_rad_s`` on the slowest axis.

    Parameters
    ----------
    flotor : FlotorParams
        The body (the observer's model of it: inertia about the centre of mass).
    bandwidth_rad_s : float
        Target small-angle natural frequency of the largest-moment axis, rad/s.
    config : EstimatorConfig
        Sample rate, substeps, hold (``models/observers.toml``); its gains give the reference by default.
    sensor : SensorModel
        Attitude noise (:func:`attitude_noise_std`).
    zeta_grid : sequence of float
        Damping ratios.
    reference : ObserverGains, optional
        Reference gains for the noise cap (default ``config.gains``, the thesis's).
    noise_cap : float
        A pair is recommendable when both noise figures are at most ``noise_cap`` times the reference's.
    min_w_err_rad_s : float
        Fresh-start angular-velocity-estimate error a certified region must contain, rad/s.
    sigma_resolution : float
        Bisection resolution on ``sigma``.
    certify_mode : {"all", "best", "none"}
        Which pairs get the certified-sigma bisection (:data:`CERTIFY_MODES`). ``"best"`` finds the
        recommendation with the fewest certifications: the pairs within the cap by decreasing local boundary
        (an upper bound on any certified sigma), each tried once just above the best certified so far.
        All grid pairs share ``kp``, so a larger sigma is a larger torque.
    certify_reference : bool
        Also certify the reference pair (unless the mode is ``"none"``).
    certify, radius : callable, optional
        The certifier (default :func:`workbench.estimation.torque_guarantee.certify_direction_robust_region`)
        and the fresh-start radius of its region (default :func:`checked_fresh_start_radius`).
    certify_options : mapping, optional
        Extra keyword arguments of ``certify`` (e.g. ``steps``).

    Raises
    ------
    BadInputError
        A non-positive or non-finite bandwidth, damping, cap, radius or resolution, an empty grid, or an
        unknown mode.
    """
    w = positive_number(bandwidth_rad_s, "bandwidth (rad/s)")
    cap = positive_number(noise_cap, "noise cap")
    res = positive_number(sigma_resolution, "sigma resolution")
    if res >= 0.5:
        raise BadInputError(f"sigma resolution must be below 0.5, got {sigma_resolution!r}")
    if isinstance(min_w_err_rad_s, bool) or not (math.isfinite(min_w_err_rad_s) and min_w_err_rad_s >= 0):
        raise BadInputError(
            f"minimum fresh-start error must be a finite number >= 0 rad/s, got {min_w_err_rad_s!r}"
        )
    if certify_mode not in CERTIFY_MODES:
        raise BadInputError(f"certify mode must be one of {CERTIFY_MODES}, got {certify_mode!r}")
    zetas = sorted({positive_number(z, "zeta") for z in zeta_grid})
    if not zetas:
        raise BadInputError("the damping grid is empty")
    if certify_mode == "none":
        certifier_name = "none (certification off)"
    elif certify is None or radius is None:
        c0, r0 = _default_certifier()
        certify = certify or c0
        radius = radius or r0
        certifier_name = (
            certifier_name or "workbench.estimation.torque_guarantee.certify_direction_robust_region"
        )
    J = flotor.inertia_com
    lin, noise = _linearisations(flotor, config)
    directions = directions_with_axes(LOCAL_DIRECTIONS, checked_inertia(J))
    common = (J, lin, noise, attitude_noise_std(sensor), directions, res)
    rows = []
    for z in zetas:
        kp, kv = gains_for_natural_frequency(J, w, z)
        rows.append(_row("grid", z, kp, kv, *common))
    g = reference if reference is not None else config.gains
    ref = _row(reference_label, g.kv_torque / (2 * math.sqrt(g.kp_torque)), g.kp_torque, g.kv_torque, *common)
    if certify is not None and radius is not None and certify_mode != "none":
        kw: dict[str, Any] = {
            "certify": certify,
            "radius": radius,
            "min_w_err_rad_s": float(min_w_err_rad_s),
            "resolution": res,
            "options": certify_options,
        }

        def search(r: GainRow, beat: float = 0.0) -> GainRow:
            out = certified_torque_fraction(J, r.kp, r.kv, upper=r.local_sigma, beat=beat, **kw)
            log.info("zeta %.3g: %s sigma %.3f (local %.3f)", r.zeta, out.status, out.sigma, r.local_sigma)
            return replace(r, search=out)

        if certify_mode == "all":
            rows = [search(r) for r in rows]
        else:
            order = sorted(
                (i for i, r in enumerate(rows) if _within_cap(r, ref, cap)),
                key=lambda i: -rows[i].local_sigma,
            )
            best = 0.0
            for i in order:
                if rows[i].local_sigma <= best + res:
                    continue
                rows[i] = search(rows[i], beat=best)
                best = max(best, rows[i].search.sigma)
        if certify_reference:
            ref = search(ref)
    rec, reason = _recommend(rows, ref, cap, certify_mode)
    return GainDesign(
        flotor.name,
        np.asarray(J, dtype=float),
        np.linalg.eigvalsh(J),
        w,
        tuple(rows),
        ref,
        cap,
        rec,
        reason,
        float(min_w_err_rad_s),
        res,
        str(certifier_name or getattr(certify, "__qualname__", repr(certify))),
        certify_mode,
    )


def _recommend(rows: Sequence[GainRow], ref: GainRow, cap: float, mode: str) -> tuple[int | None, str]:
    """Index of the pair with the largest certified torque among those within the noise cap."""
    if ref.noise is None:
        return None, f"the reference gains' ({ref.label}) 500 Hz update is unstable: no noise cap to apply"
    t_cap, w_cap = cap * ref.noise.torque_N_m, cap * ref.noise.omega_rad_s
    ok = [i for i, r in enumerate(rows) if _within_cap(r, ref, cap)]
    head = (
        f"noise cap: {cap:g} x the {ref.label} gains' noise (torque {t_cap:.3g} N m, corrected angular "
        f"velocity {w_cap:.3g} rad/s, largest per-axis standard deviations); "
    )
    if not ok:
        return None, head + "no pair of the grid is within it"
    if mode == "none":
        return None, head + (
            f"{len(ok)} pair(s) within it; certification off, so no recommendation (the local boundary is "
            "numerical evidence, not a guarantee)"
        )
    certified = [i for i in ok if rows[i].search.sigma > 0]
    if not certified:
        return None, head + f"{len(ok)} pair(s) within it, none with a certified torque range"
    best = max(certified, key=lambda i: (rows[i].certified_torque_N_m, -_noise_key(rows[i])))
    r = rows[best]
    return best, head + (
        f"{len(ok)} of {len(rows)} pairs within it; the largest certified torque range among them is "
        f"zeta = {r.zeta:g} (kp = {r.kp:.4g} kg^2 m^4 s^-2, kv = {r.kv:.4g} N m s): sigma = "
        f"{r.search.sigma:.3f}, {r.certified_torque_N_m:.4g} N m in every direction (proved)"
    )


def _noise_key(r: GainRow) -> float:
    return math.inf if r.noise is None else r.noise.torque_N_m
