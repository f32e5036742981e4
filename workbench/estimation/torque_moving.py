"""The torque estimator on a moving body: a certified ultimate bound on the torque-estimate error.

Continuous time, ``J = lambda I``. With the body turning at an angular velocity ``omega(t)`` (inertial,
rad/s, any time dependence with ``|omega(t)| <= W``) the derived error system
(:func:`workbench.estimation.error_systems.torque_error_system_3d` with a symbolic ``omega``) gains
``-e x omega`` in ``e'``. In the scaled units of the atlas (``m = mu/kv``, ``t = (2 lambda/kv) t~``,
``w = (2 lambda/kv) omega``, ``p = sigma n`` with ``|n| = 1``)::

    m' = r (p - e),   e0' = -e.(m - e),   e' = e0 (m - e) + e x (m - e) - e x w      (r = kp / kv^2)

(hemisphere, ``sgn(e0) = +1``). ``V = z^T P z``, ``z = (m - p, e - p)`` (default ``P``: the atlas's
``V_a = 1/2 |m - p|^2 + 1/2 |m - e|^2``), centred at the ``omega = 0`` equilibrium. ``V`` does not depend on
``w``, so ``V'`` at an instant depends only on the instantaneous ``w``; treating ``w`` as a polynomial
variable with ``|w|^2 <= W^2`` (a constant-parameter certificate, H1's
:func:`workbench.lyapunov.robust_decrease.certify_decrease`) therefore covers every time-varying ``w(t)``
in the ball. The annulus certificate proves ``V' <= -eps |z|^2`` on
``{b <= V <= rho} cap S^3 cap {e0 >= 0} cap {|w| <= W}``; with ``{V <= rho}`` inside ``e0 > 0`` (checked),
every trajectory from ``{V <= rho}`` reaches ``{V <= b}`` in finite time and stays there (``V' <
-eps b / lambda_max(P)`` on the annulus). The smallest certified ``b`` is found by geometric bisection.

The torque-estimate error is then ``|tau_est - tau0| = (kp / (2 lambda)) |e - p| <= (kp / (2 lambda))
sqrt(b lambda_max((P^-1)_ee))`` N m on ``{V <= b}`` (``tau_est = (kp/2) J^-1 e s``, ``s = 1`` there).

Closed-form cross-check (:func:`analytic_ultimate_bound`): at rest ``V_a' = -r|m - p|^2 - (e0 - r)|m - e|^2``;
the rotation adds ``(m - e).(e x w) <= W |m - e|`` (``|e| <= 1``). On ``{e0 >= r + kappa}`` (``kappa > 0``)
``V_a' <= -2 k V_a + W sqrt(2 V_a)`` with ``k = min(r, kappa)``, negative above ``W^2 / (2 k^2)``; for
``kappa > r`` also above ``W^2 / (8 r (kappa - r))`` (the atlas's
``workbench.studies.atlas.side_studies.rotating_body_study`` uses only this one and therefore needs
``r < 1/2``, i.e. ``zeta > 1/sqrt(2)``). The largest ``V_a`` level inside ``{e0 > r + kappa}`` is
``(sqrt(1 - (r + kappa)^2) - sigma)^2 / 4``.

General inertia: ``J_I(t) = R(t) J R(t)^T`` rotates with the body and the equilibrium moves with it (it
is not a fixed point in any frame), so no certificate is attempted; :func:`simulate_rotating_body` gives
simulation evidence with the real discrete estimator on a torque-free tumbling body.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from workbench.core.bisection import geometric_bisection
from workbench.core.errors import BadInputError
from workbench.core.tolerances import LYAPUNOV_EPSILON
from workbench.estimation.error_systems import torque_error_system_3d
from workbench.estimation.observer_config import EstimatorConfig
from workbench.estimation.observers import TORQUE_STATE, build_torque_update
from workbench.estimation.torque_discrete import torque_for_direction, torque_model
from workbench.estimation.torque_guarantee import analytic_lyapunov_matrix
from workbench.lyapunov.certificate import exact_positive_definite
from workbench.lyapunov.robust_decrease import DecreaseCertificate, certify_decrease, decrease_problem

__all__ = [
    "ROTATION_AXIS_DEFAULT",
    "RotatingBodyEvidence",
    "ScaledEvidence",
    "UltimateBound",
    "analytic_lyapunov_matrix",
    "analytic_ultimate_bound",
    "bounds_vs_rate",
    "error_bound_from_level",
    "rest_level",
    "rotating_polynomial_system",
    "simulate_rotating_body",
    "simulate_rotating_scaled",
    "ultimate_bound",
]

log = logging.getLogger(__name__)

#: Torque direction ``n`` of the scaled system (rotational equivariance of ``J = lambda I`` makes it general;
#: the ball ``|w| <= W`` is itself rotation invariant).
ROTATION_AXIS_DEFAULT = np.array([0.0, 0.0, 1.0])
#: The half-turn about that axis as signs of ``(dm, e0, e, w)``: it fixes ``p = sigma n`` and commutes with
#: ``J = lambda I`` and the cross products, so it maps the system, ``V = kron(Q, I)`` and the constraints onto
#: themselves; declared to the SOS program it splits every Gram matrix into two blocks (same certificates).
AXIS_HALF_TURN: tuple[int, ...] = (-1, -1, 1, 1, -1, -1, 1, -1, -1, 1)
#: Outward rounding factor on float bounds derived from eigenvalues (|e| containment, error bounds).
_OUTWARD = 1.0 + 1e-9


def rest_level(r: float, sigma: float, kappa: float = 0.0) -> float | None:
    """Largest ``V_a`` level inside ``{e0 > r + kappa}``: ``(sqrt(1 - (r+kappa)^2) - sigma)^2 / 4`` (None if
    empty). With ``kappa = 0`` it is the atlas's analytic region of attraction at rest."""
    a = r + kappa
    if a >= 1:
        return None
    c = math.sqrt(1 - a * a)
    return (c - sigma) ** 2 / 4 if c > sigma else None


def rotating_polynomial_system(
    lam: float, kp: float, kv: float, sigma: float, n: npt.ArrayLike = ROTATION_AXIS_DEFAULT
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """The scaled hemisphere error system with the rotation as variables, DERIVED from
    :func:`~workbench.estimation.error_systems.torque_error_system_3d`.

    Returns ``(x, f, z, e_q)``: ``x = (dm (3), e0, e (3), w (3))`` with ``m = p + dm``, ``p = sigma n``, ``w``
    the scaled rate (``f`` has zeros for it); ``z = (dm, e - p)``; ``e_q = (e0, e)``. ``lam`` kg m^2, ``kp``
    kg^2 m^4 s^-2, ``kv`` N m s.
    """
    nv = np.asarray(n, dtype=float)
    if not math.isclose(float(np.linalg.norm(nv)), 1.0, rel_tol=1e-12):
        raise BadInputError(f"rotating_polynomial_system: n must be a unit vector, got {nv.tolist()}")
    if not 0.0 <= sigma < 1.0:
        raise BadInputError(f"rotating_polynomial_system: sigma must be in [0, 1), got {sigma!r}")
    T = 2.0 * lam / kv  # s per unit of scaled time
    p = sigma * nv
    tau0 = torque_for_direction(lam * np.eye(3), kp, p)
    w_phys = ca.SX.sym("omega", 3)
    sys = torque_error_system_3d(lam * np.eye(3), kp, kv, tuple(tau0), omega=w_phys, hemisphere=True)
    x = ca.SX.sym("x", 10)
    dm, e0, e, w = x[0:3], x[3], x[4:7], x[7:10]
    phys = ca.vertcat(kv * (ca.DM(p) + dm), e0, e)
    rate = ca.substitute(ca.vertcat(sys.f), ca.vertcat(sys.states, w_phys), ca.vertcat(phys, w / T))
    f = ca.vertcat(T / kv * rate[0:3], T * rate[3:7], ca.DM.zeros(3))
    return x, f, ca.vertcat(dm, e - ca.DM(p)), ca.vertcat(e0, e)


def error_bound_from_level(P: npt.ArrayLike, level: float) -> float:
    """``max |de|`` over ``{z^T P z <= level}``: ``sqrt(level lambda_max((P^-1)_ee))`` (rounded outward)."""
    Pinv = np.linalg.inv(np.asarray(P, dtype=float))
    return math.sqrt(max(level, 0.0) * float(np.linalg.eigvalsh(Pinv[3:6, 3:6])[-1])) * _OUTWARD


@dataclass(frozen=True)
class UltimateBound:
    """A certified (or not) ultimate bound of the torque-estimate error at one rotation rate bound.

    Attributes
    ----------
    W_rad_s : float
        Bound on the body's angular speed ``|omega(t)|``, rad/s.
    W_scaled : float
        ``(2 lambda / kv) W`` (dimensionless).
    sigma : float
        Torque fraction.
    rho : float
        Outer level (trajectories start in ``{V <= rho}``).
    b : float or None
        Smallest certified inner level (None: none certified).
    proved : bool
        The annulus certificate at ``b`` passed the engine's exact validation.
    e_error_bound : float or None
        ``max |e - p|`` on ``{V <= b}`` (dimensionless).
    torque_error_bound_N_m : float or None
        ``(kp / (2 lambda)) e_error_bound``, N m.
    analytic_b : float or None
        The closed-form bound of :func:`analytic_ultimate_bound` (for its own outer level).
    analytic_torque_error_bound_N_m : float or None
    n_solves : int
    solve_time_s : float
    reason : str
        Why no bound was certified (empty when proved).
    certificate : DecreaseCertificate or None
        The annulus certificate at ``b``.
    """

    W_rad_s: float
    W_scaled: float
    sigma: float
    rho: float
    b: float | None
    proved: bool
    e_error_bound: float | None
    torque_error_bound_N_m: float | None
    analytic_b: float | None
    analytic_torque_error_bound_N_m: float | None
    n_solves: int
    solve_time_s: float
    reason: str
    certificate: DecreaseCertificate | None = None


def analytic_ultimate_bound(
    r: float, sigma: float, W_scaled: float, n_kappa: int = 400
) -> tuple[float, float] | None:
    """Closed-form ``(b, rho)`` of the module notes (smallest ``b`` on a ``kappa`` grid with ``b < rho``), or
    None. ``W_scaled`` is ``(2 lambda / kv) W``."""
    best: tuple[float, float] | None = None
    if W_scaled == 0:
        return None
    for kappa in np.linspace(0.0, 1.0 - r, n_kappa + 2)[1:-1]:
        rho = rest_level(r, sigma, float(kappa))
        if rho is None:
            continue
        k = min(r, float(kappa))
        b = W_scaled**2 / (2 * k * k)
        if kappa > r:
            b = min(b, W_scaled**2 / (8 * r * (kappa - r)))
        if b < rho and (best is None or b < best[0]):
            best = (float(b), float(rho))
    return best


def ultimate_bound(
    lam: float,
    kp: float,
    kv: float,
    sigma: float,
    W_rad_s: float,
    *,
    P: npt.ArrayLike | None = None,
    rho: float | None = None,
    rel: float = 0.05,
    epsilon: float = LYAPUNOV_EPSILON,
    bracket: tuple[float, float] | None = None,
) -> UltimateBound:
    """Smallest certified ultimate level ``b`` of ``V = z^T P z`` for ``|omega(t)| <= W_rad_s`` (module notes)

    Parameters
    ----------
    lam : float
        ``J = lam I``, kg m^2.
    kp, kv : float
        Gains, kg^2 m^4 s^-2 and N m s.
    sigma : float
        Torque fraction ``|J tau0| / (kp/2)``.
    W_rad_s : float
        Bound on the body's angular speed, rad/s (> 0).
    P : (6, 6) array_like, optional
        Candidate in ``z = (m - p, e - p)``; default :func:`analytic_lyapunov_matrix`.
    rho : float, optional
        Outer level; default the rest region's level :func:`rest_level` ``(r, sigma)`` (``V_a`` only).
    rel : float
        Relative resolution of the bisection on ``b``.
    epsilon : float
        Decrease margin: ``V' <= -epsilon |z|^2`` on the annulus.
    bracket : (float, float), optional
        ``(b_lo, b_hi)`` to bisect in (e.g. from the ``b ~ W^2`` scaling of a neighbouring rate); when
        ``b_hi`` is not certified the search falls back to ``[b_hi, 0.95 rho]``. Default ``[0.95 rho 1e-6,
        0.95 rho]``.
    """
    if not (math.isfinite(W_rad_s) and W_rad_s > 0):
        raise BadInputError(f"ultimate_bound: W must be > 0 rad/s, got {W_rad_s!r}")
    r = kp / kv**2
    Pm = analytic_lyapunov_matrix() if P is None else np.asarray(P, dtype=float)
    if P is not None:
        # the torque direction is fixed to z: the bound covers every direction only for a rotation-invariant
        # V (each 3x3 block a multiple of I), and the annulus argument needs V positive definite in z
        blocks = [Pm[i : i + 3, j : j + 3] for i in (0, 3) for j in (0, 3)]
        if Pm.shape != (6, 6) or any(not np.array_equal(b, b[0, 0] * np.eye(3)) for b in blocks):
            raise BadInputError("ultimate_bound: P must be kron(Q, I3) (6x6, each 3x3 block a multiple of I)")
        if not exact_positive_definite([[Fraction(float(v)) for v in row] for row in Pm]):
            raise BadInputError("ultimate_bound: P is not positive definite (exact check)")
    if rho is None:
        if P is not None:
            raise BadInputError("ultimate_bound: give the outer level rho with a candidate P")
        rho = rest_level(r, sigma)
    W_s = 2 * lam / kv * W_rad_s
    gain = kp / (2 * lam)
    ana = analytic_ultimate_bound(r, sigma, W_s)
    ana_b = ana[0] if ana else None
    ana_t = gain * error_bound_from_level(analytic_lyapunov_matrix(), ana_b) if ana_b is not None else None

    def result(b: float | None, ok: bool, why: str, ns: int, ts: float, cert: Any = None) -> UltimateBound:
        eb = error_bound_from_level(Pm, b) if (ok and b is not None) else None
        return UltimateBound(
            W_rad_s,
            W_s,
            sigma,
            float(rho or 0.0),
            b,
            ok,
            eb,
            gain * eb if eb is not None else None,
            ana_b,
            ana_t,
            ns,
            ts,
            why,
            cert,
        )

    if rho is None or rho <= 0:
        return result(
            None, False, "no outer level: the rest region of V is empty for this (r, sigma)", 0, 0.0
        )
    if sigma + error_bound_from_level(Pm, rho) >= 1.0:
        return result(None, False, f"{{V <= {rho:.4g}}} reaches |e| = 1 (leaves the hemisphere)", 0, 0.0)
    x, f, z, e_q = rotating_polynomial_system(lam, kp, kv, sigma)
    zz = ca.vertcat(z)
    V = ca.mtimes([zz.T, ca.DM(Pm), zz])
    w = x[7:10]
    problem = decrease_problem(
        x,
        f,
        V,
        zz,
        equalities=[ca.sumsqr(e_q) - 1],
        inequalities=[e_q[0], W_s**2 - ca.sumsqr(w)],
        epsilon=epsilon,
        sos_half_degree=1,
        free_degree=2,
        description=f"scaled J = lambda I torque error system, r = {r!r}, sigma = {sigma!r}, |w| <= {W_s!r}",
        symmetry=(AXIS_HALF_TURN,),
    )
    certs: dict[float, DecreaseCertificate] = {}
    n_solves = 0
    t_solve = 0.0

    def ok_level(b: float) -> bool:
        nonlocal n_solves, t_solve
        c = certify_decrease(problem, float(rho), lower=b)
        n_solves += 1
        t_solve += c.solve_time_s
        if c.proved:
            certs[b] = c
        log.info("ultimate bound W=%.4g rad/s sigma=%.3g: b=%.4g %s", W_rad_s, sigma, b, c.certificate.status)
        return c.proved

    b_top = 0.95 * rho
    b_lo, b_hi = (
        (b_top * 1e-6, b_top) if bracket is None else (float(bracket[0]), min(float(bracket[1]), b_top))
    )
    if not 0 < b_lo < b_hi:
        raise BadInputError(
            f"ultimate_bound: bracket must satisfy 0 < b_lo < b_hi <= 0.95 rho, got {bracket!r}"
        )
    if not ok_level(b_hi):
        if b_hi >= b_top or not ok_level(b_top):
            return result(
                None,
                False,
                f"no annulus [{b_top:.4g}, {rho:.4g}] certified at |w| <= {W_s:.4g} (scaled)",
                n_solves,
                t_solve,
            )
        b_lo, b_hi = b_hi, b_top
    # smallest b with ok(b) = largest s = 1/b with ok(1/s): geometric_bisection's form
    s = geometric_bisection(lambda s_: ok_level(1.0 / s_), 1.0 / b_hi, 1.0 / b_lo, rel, check_lo=False)
    b = 1.0 / s
    cert = certs.get(b)
    if cert is None:  # the bisection returns a point where the test held: the recorded certificate
        b = min(certs)
        cert = certs[b]
    return result(b, True, "", n_solves, t_solve, cert)


def bounds_vs_rate(
    lam: float, kp: float, kv: float, sigma: float, rates_rad_s: Sequence[float], rel: float = 0.05
) -> list[UltimateBound]:
    """:func:`ultimate_bound` (``V_a``) at each rate bound ``W`` (rad/s)."""
    return [ultimate_bound(lam, kp, kv, sigma, W, rel=rel) for W in rates_rad_s]


# ------------------------------------------------------------------------------- simulation evidence


@dataclass(frozen=True)
class ScaledEvidence:
    """Simulation evidence on the scaled ``J = lambda I`` system with a time-varying rotation.

    Attributes
    ----------
    W_scaled : float
    sigma : float
    n_samples : int
    horizon_scaled : float
    max_late_V : float
        Largest ``V`` over the second half of the horizon (all samples).
    max_late_e_error : float
        Largest ``|e s - p|`` over the second half (dimensionless).
    left_hemisphere : bool
        Some sample reached ``e0 <= 0``.
    """

    W_scaled: float
    sigma: float
    n_samples: int
    horizon_scaled: float
    max_late_V: float
    max_late_e_error: float
    left_hemisphere: bool


def _cross_columns(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for 3-vectors stored as columns: the products and differences of :func:`numpy.cross`, in
    its order (the same rounding), without its per-call axis handling (most of this loop's time)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _scaled_rhs(X: np.ndarray, r: float, p: np.ndarray, w: np.ndarray) -> np.ndarray:
    m, e0, e = X[0:3], X[3], X[4:7]
    s = np.where(e0 >= 0, 1.0, -1.0)
    u = m - e * s
    out = np.empty_like(X)
    out[0:3] = r * (p[:, None] - e * s)
    out[3] = -np.sum(e * u, axis=0)
    out[4:7] = e0 * u + _cross_columns(e, u) - _cross_columns(e, w)
    return out


def simulate_rotating_scaled(
    r: float,
    sigma: float,
    W_scaled: float,
    rho: float,
    *,
    n_samples: int = 200,
    horizon_scaled: float = 200.0,
    step_scaled: float = 0.02,
    seed: int = 4,
) -> ScaledEvidence:
    """RK4 on the scaled system (thesis sign) from ``{V_a = rho}`` with ``w(t)`` of magnitude ``W`` turning
    about a random axis at a random scaled frequency in [0.1, 2] per sample (a worst case is not claimed).

    ``p = sigma z``; initial states on ``V_a = rho`` with random direction in ``z``-space.
    """
    rng = np.random.default_rng(seed)
    P = analytic_lyapunov_matrix()
    L = np.linalg.cholesky(P)
    u = rng.standard_normal((6, n_samples))
    u /= np.linalg.norm(u, axis=0)
    zb = math.sqrt(rho) * np.linalg.solve(L.T, u)
    p = sigma * ROTATION_AXIS_DEFAULT
    e = p[:, None] + zb[3:6]
    if np.max(np.linalg.norm(e, axis=0)) >= 1:
        raise BadInputError("simulate_rotating_scaled: the start set leaves the hemisphere")
    X = np.concatenate([p[:, None] + zb[0:3], np.sqrt(1 - np.sum(e * e, axis=0))[None], e])
    a1 = rng.standard_normal((3, n_samples))
    a1 /= np.linalg.norm(a1, axis=0)
    a2 = np.cross(a1.T, rng.standard_normal((n_samples, 3))).T
    a2 /= np.linalg.norm(a2, axis=0)
    a3 = np.cross(a1.T, a2.T).T
    freq = rng.uniform(0.1, 2.0, n_samples)
    steps = round(horizon_scaled / step_scaled)
    maxV = 0.0
    maxE = 0.0
    left = False

    def wt(t: float) -> np.ndarray:
        return np.asarray(W_scaled * (np.cos(freq * t) * a2 + np.sin(freq * t) * a3))

    h = step_scaled
    for k in range(steps):
        t = k * h
        k1 = _scaled_rhs(X, r, p, wt(t))
        k2 = _scaled_rhs(X + 0.5 * h * k1, r, p, wt(t + 0.5 * h))
        k3 = _scaled_rhs(X + 0.5 * h * k2, r, p, wt(t + 0.5 * h))
        k4 = _scaled_rhs(X + h * k3, r, p, wt(t + h))
        X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        X[3:7] /= np.linalg.norm(X[3:7], axis=0)
        left = left or bool(np.any(X[3] <= 0))
        if k >= steps // 2:
            s = np.where(X[3] >= 0, 1.0, -1.0)
            z = np.concatenate([X[0:3] - p[:, None], X[4:7] * s - p[:, None]])
            maxV = max(maxV, float(np.max(np.einsum("in,ij,jn->n", z, P, z))))
            maxE = max(maxE, float(np.max(np.linalg.norm(z[3:6], axis=0))))
    return ScaledEvidence(W_scaled, sigma, n_samples, horizon_scaled, maxV, maxE, left)


@dataclass(frozen=True)
class RotatingBodyEvidence:
    """Simulation evidence: the real discrete estimator on a torque-free tumbling body (general ``J``).

    Attributes
    ----------
    W_rad_s : float
        Initial angular speed, rad/s.
    max_speed_rad_s : float
        Largest angular speed over the run (torque-free: bounded by the momentum and energy).
    sigma : float
        Torque fraction at the start attitude.
    horizon_s : float
    late_max_torque_error_N_m : float
        ``max |tau_est - tau0|`` over the second half of the run, N m (inertial).
    late_rms_torque_error_N_m : float
    tau0_norm_N_m : float
    """

    W_rad_s: float
    max_speed_rad_s: float
    sigma: float
    horizon_s: float
    late_max_torque_error_N_m: float
    late_rms_torque_error_N_m: float
    tau0_norm_N_m: float


def _rotation(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(w, x, y, z)`` (numpy; same convention as
    :func:`workbench.model.quaternion.rotation_matrix`, checked in the tests)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _tumble(J: np.ndarray, q0: np.ndarray, h_I: np.ndarray, dt: float, n: int, sub: int) -> np.ndarray:
    """Attitudes at ``k dt`` of a torque-free body (constant inertial momentum ``h_I``, N m s), RK4 with
    ``sub`` substeps per sample, renormalised."""
    Jinv = np.linalg.inv(J)
    out = np.empty((n + 1, 4))
    q = q0 / np.linalg.norm(q0)
    out[0] = q

    def qdot(qq: np.ndarray) -> np.ndarray:
        R = _rotation(qq)
        w = R @ Jinv @ R.T @ h_I
        # 1/2 (0, w) (x) q
        return 0.5 * np.concatenate([[-w @ qq[1:4]], qq[0] * w + np.cross(w, qq[1:4])])

    hs = dt / sub
    for k in range(n):
        for _ in range(sub):
            k1 = qdot(q)
            k2 = qdot(q + 0.5 * hs * k1)
            k3 = qdot(q + 0.5 * hs * k2)
            k4 = qdot(q + hs * k3)
            q = q + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            q /= np.linalg.norm(q)
        out[k + 1] = q
    return out


def simulate_rotating_body(
    J: npt.ArrayLike,
    kp: float,
    kv: float,
    sigma: float,
    W_rad_s: float,
    config: EstimatorConfig,
    *,
    horizon_s: float = 1.0,
    plant_substeps: int = 20,
    seed: int = 6,
) -> RotatingBodyEvidence:
    """The real discrete update on a body tumbling torque-free from ``|omega(0)| = W`` (random axis), with a
    constant inertial environment torque ``tau0`` balanced exactly by the applied torque (module notes).

    ``tau0 = (kp/2) J^-1 p`` with ``|p| = sigma`` at the start attitude (identity), random direction; the
    estimator starts with the true attitude and momentum (``q_hat = q``, ``h_hat = h``, so ``tau_est = 0``);
    the error is measured over the second half of the run, long after that transient (``~1/125`` s).
    The wrench row ``k`` is the applied torque in body coordinates at ``t_k`` (the update holds it in the
    inertial frame, as the plant does here). Simulation evidence, not a proof.
    """
    Jm = np.asarray(J, dtype=float)
    rng = np.random.default_rng(seed)
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    d = rng.standard_normal(3)
    d /= np.linalg.norm(d)
    tau0 = torque_for_direction(Jm, kp, sigma * d)
    h_I = Jm @ (W_rad_s * axis)
    n = round(horizon_s / config.dt)
    Q = _tumble(Jm, np.array([1.0, 0.0, 0.0, 0.0]), h_I, config.dt, n, plant_substeps)
    model = torque_model(Jm, kp, kv, config)
    F = build_torque_update(model)
    q0 = Q[0]
    x = np.concatenate([q0, h_I, [1.0], [1.0, 0, 0, 0], -tau0, q0])
    if x.size != sum(k for _, k in TORQUE_STATE):
        raise AssertionError("torque state layout changed")
    errs = np.empty(n)
    speeds = np.empty(n + 1)
    Jinv = np.linalg.inv(Jm)
    for k in range(n + 1):
        R = _rotation(Q[k])
        speeds[k] = np.linalg.norm(R @ Jinv @ R.T @ h_I)
    for k in range(1, n + 1):
        R = _rotation(Q[k])
        wrench = np.concatenate([np.zeros(3), R.T @ (-tau0)])
        out = F(x, Q[k], wrench, np.zeros(3))
        x = np.array(out[0]).ravel()
        errs[k - 1] = np.linalg.norm(np.array(out[2]).ravel() - tau0)
    late = errs[n // 2 :]
    return RotatingBodyEvidence(
        W_rad_s=float(W_rad_s),
        max_speed_rad_s=float(np.max(speeds)),
        sigma=float(sigma),
        horizon_s=n * config.dt,
        late_max_torque_error_N_m=float(np.max(late)),
        late_rms_torque_error_N_m=float(np.sqrt(np.mean(late**2))),
        tau0_norm_N_m=float(np.linalg.norm(tau0)),
    )
