"""The simplified Nicosia-Tomei observer on a two-link planar arm: Theorem 4 (thesis 4.5) checked.

Arm ``D(q) q'' + C(q, q') q' + G(q) = u + u0`` (``u0`` a constant unmodelled joint torque). Observer (4.80),
reconstructed from the error dynamics the thesis prints (4.81)::

    x1_hat' = x2_hat + kv x1_err,        x1_err = q - x1_hat
    x2_hat' = D(q)^-1 (-C(q, x1_hat') x1_hat' - G(q) + Kp x1_err + u)

With the Christoffel form of ``C`` (``C(q, a) b = C(q, b) a``) the error ``x = x1_err`` obeys (4.84)
``D x'' + C(q, q') x' + C(q, x1_hat') x' = -Kp x - kv D x' + u0`` (derived and checked against a simulation of
plant plus observer in :func:`error_dynamics_residual`). With ``V = 1/2 (x - xb)^T Kp (x - xb) + 1/2 x'^T D
x'``,
``xb = Kp^-1 u0`` (4.88), ``D' - 2 C`` skew gives exactly ``V' = -kv x'^T D x' - x'^T C(q, q' - x') x'``,
hence ``V' <= -(kv lambda_m(D) - kc M - kc |x'|) |x'|^2`` for ``|q'| <= M`` (4.90) and the region (4.86)
``|X - Xb| < sqrt(s_m(H)/s_M(H)) (kv lambda_m(D) - kc M)/kc``, ``H = diag(Kp, D)`` (the OCR of (4.86) is
garbled; this is the form that (4.88)-(4.90) imply). The SOS estimate replaces the norm bound by the exact
cubic term: the largest ``R`` with ``V' <= -eps |x'|^2`` on ``|x'| <= R``, all ``q``, ``|q'| <= M``.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import casadi as ca
import numpy as np

from workbench.core.tolerances import LYAPUNOV_EPSILON
from workbench.lyapunov import LinPoly, Polynomial, SOSProgram, monomials_up_to, polynomial_from_sx, validate
from workbench.lyapunov.level_search import largest_certified_level

__all__ = [
    "TwoLinkArm",
    "error_dynamics_residual",
    "simulate_errors",
    "sos_velocity_radius",
    "theorem4_check",
    "theorem4_radius",
    "two_link_arm",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TwoLinkArm:
    """A planar two-link arm (revolute joints) and observer gains, SI.

    Attributes
    ----------
    m1, m2 : float
        Link masses, kg.
    l1 : float
        Length of link 1, m.
    lc1, lc2 : float
        Joint-to-centre-of-mass distances, m.
    i1, i2 : float
        Link inertias about their centres of mass, kg m^2.
    gravity : float
        Gravity along -y in the plane of motion, m/s^2 (0: horizontal arm).
    kp : tuple of float
        Diagonal of ``Kp``, N m / rad.
    kv : float
        Observer gain, 1/s.
    """

    m1: float
    m2: float
    l1: float
    lc1: float
    lc2: float
    i1: float
    i2: float
    gravity: float
    kp: tuple[float, float]
    kv: float

    @property
    def a(self) -> tuple[float, float, float]:
        """``(a1, a2, a3)``: ``D = [[a1 + 2 a2 c2, a3 + a2 c2], [a3 + a2 c2, a3]]``."""
        a1 = self.i1 + self.i2 + self.m1 * self.lc1**2 + self.m2 * (self.l1**2 + self.lc2**2)
        a2 = self.m2 * self.l1 * self.lc2
        a3 = self.i2 + self.m2 * self.lc2**2
        return a1, a2, a3

    def D(self, q2: Any) -> Any:
        """Inertia matrix (numpy broadcasting over ``q2``)."""
        a1, a2, a3 = self.a
        c = np.cos(q2)
        return np.array([[a1 + 2 * a2 * c, a3 + a2 * c], [a3 + a2 * c, a3 + 0 * c]])

    def C(self, q2: float, x: np.ndarray) -> np.ndarray:
        """Christoffel-form Coriolis matrix ``C(q, x)`` (``C(q, a) b = C(q, b) a``)."""
        h = self.a[1] * math.sin(q2)
        return np.array([[-h * x[1], -h * (x[0] + x[1])], [h * x[0], 0.0]])

    def G(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque, N m."""
        g = self.gravity
        t2 = self.m2 * self.lc2 * g * math.cos(q[0] + q[1])
        return np.array([(self.m1 * self.lc1 + self.m2 * self.l1) * g * math.cos(q[0]) + t2, t2])

    def lambda_min_D(self) -> float:
        """``min_q lambda_min(D(q))`` (D depends on ``cos q2`` only; minimum over a fine grid and the
        ends)."""
        c = np.concatenate([np.linspace(-1, 1, 4001), [-1.0, 1.0]])
        a1, a2, a3 = self.a
        vals = [
            np.linalg.eigvalsh(np.array([[a1 + 2 * a2 * ci, a3 + a2 * ci], [a3 + a2 * ci, a3]]))[0]
            for ci in c
        ]
        return float(min(vals))

    def lambda_max_D(self) -> float:
        """``max_q lambda_max(D(q))``."""
        c = np.linspace(-1, 1, 4001)
        a1, a2, a3 = self.a
        vals = [
            np.linalg.eigvalsh(np.array([[a1 + 2 * a2 * ci, a3 + a2 * ci], [a3 + a2 * ci, a3]]))[-1]
            for ci in c
        ]
        return float(max(vals))

    def kc(self) -> float:
        """Smallest ``kc`` with ``||C(q, x)|| <= kc ||x||`` (4.79): ``a2 max_{|x|=1} ||[[-x2, -x1-x2], [x1,
        0]]||``."""
        th = np.linspace(0, 2 * math.pi, 8192, endpoint=False)
        best = 0.0
        for t in th:
            x1, x2 = math.cos(t), math.sin(t)
            best = max(best, float(np.linalg.norm(np.array([[-x2, -(x1 + x2)], [x1, 0.0]]), 2)))
        # the norm is Lipschitz (constant <= 2) in the angle: cover the grid spacing
        return self.a[1] * (best + 2 * (math.pi / 8192))


def two_link_arm(
    m1: float = 1.0,
    m2: float = 1.0,
    l1: float = 0.5,
    l2: float = 0.5,
    gravity: float = 9.81,
    kp: tuple[float, float] = (100.0, 100.0),
    kv: float = 30.0,
) -> TwoLinkArm:
    """Uniform slender links (``lc = l/2``, ``I = m l^2/12``); validates every number (> 0, gravity >= 0)."""
    for name, v in (
        ("m1", m1),
        ("m2", m2),
        ("l1", l1),
        ("l2", l2),
        ("kv", kv),
        ("kp[0]", kp[0]),
        ("kp[1]", kp[1]),
    ):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"two_link_arm: {name} must be > 0 and finite, got {v!r}")
    if not (math.isfinite(gravity) and gravity >= 0):
        raise ValueError(f"two_link_arm: gravity must be >= 0, got {gravity!r}")
    return TwoLinkArm(
        m1,
        m2,
        l1,
        l1 / 2,
        l2 / 2,
        m1 * l1**2 / 12,
        m2 * l2**2 / 12,
        gravity,
        (float(kp[0]), float(kp[1])),
        float(kv),
    )


def theorem4_radius(arm: TwoLinkArm, M: float) -> dict[str, float]:
    """Theorem 4's region (4.86): radius ``sqrt(s_m(H)/s_M(H)) (kv lambda_m(D) - kc M)/kc`` and its parts."""
    lm, lM = arm.lambda_min_D(), arm.lambda_max_D()
    kc = arm.kc()
    s_m = min(min(arm.kp), lm)
    s_M = max(max(arm.kp), lM)
    R = (arm.kv * lm - kc * M) / kc
    return {
        "lambda_min_D": lm,
        "lambda_max_D": lM,
        "kc": kc,
        "sigma_min_H": s_m,
        "sigma_max_H": s_M,
        "velocity_radius": R,
        "radius": math.sqrt(s_m / s_M) * R if R > 0 else 0.0,
    }


def sos_velocity_radius(arm: TwoLinkArm, M: float, steps: int = 4) -> dict[str, Any]:
    """Largest ``R`` (doubling, then bisection) with ``-V' - eps |x'|^2`` SOS on
    ``{|x'| <= R, |q'| <= M, c^2 + s^2 = 1}``.

    Variables ``(x'_1, x'_2, q'_1, q'_2, c, s)`` with ``c = cos q2``, ``s = sin q2``; validated by
    :func:`workbench.lyapunov.validate`. The region radius is ``sqrt(s_m(H)/s_M(H)) R`` as in Theorem 4.
    """
    v = ca.SX.sym("v", 6)
    x, qd, c, s = v[0:2], v[2:4], v[4], v[5]
    a1, a2, a3 = arm.a
    D = ca.vertcat(ca.horzcat(a1 + 2 * a2 * c, a3 + a2 * c), ca.horzcat(a3 + a2 * c, a3))
    y = qd - x
    h = a2 * s
    Cy = ca.vertcat(ca.horzcat(-h * y[1], -h * (y[0] + y[1])), ca.horzcat(h * y[0], 0))
    vdot = -arm.kv * ca.mtimes([x.T, D, x]) - ca.mtimes([x.T, Cy, x])
    n = 6
    p_target = polynomial_from_sx(-vdot - LYAPUNOV_EPSILON * ca.sumsqr(x), v)
    p_qd = polynomial_from_sx(M**2 - ca.sumsqr(qd), v)
    p_circ = polynomial_from_sx(c**2 + s**2 - 1, v)
    p_xx = polynomial_from_sx(ca.sumsqr(x), v)
    t_solve = 0.0

    def attempt(R: float) -> bool:
        nonlocal t_solve
        prog = SOSProgram(n)
        s1, _ = prog.new_sos_poly(monomials_up_to(n, 1, 0), "s_x")
        s2, _ = prog.new_sos_poly(monomials_up_to(n, 1, 0), "s_qd")
        # lam vanishes at x' = 0 like every other term (a pure (q', c, s) part would force zero Gram rows)
        lam, _ = prog.new_free_poly([(2, 0, 0, 0, 0, 0), (1, 1, 0, 0, 0, 0), (0, 2, 0, 0, 0, 0)], "lam")
        # multipliers of degree 2 times quadratic constraints; the target is quadratic-and-up in x
        ball = Polynomial.constant(n, Fraction(R * R)) - p_xx
        expr = (
            LinPoly.from_polynomial(p_target)
            - s1.times(ball * p_xx)
            - s2.times(p_qd * p_xx)
            - lam.times(p_circ)
        )
        prog.add_sos(expr, "vdot")
        prog.maximize_gram_margin(1.0)
        t0 = time.perf_counter()
        sol = prog.solve()
        cert = validate(prog, sol, f"V' <= -eps|x'|^2 on |x'| <= {R!r}, |q'| <= {M!r}")
        t_solve += time.perf_counter() - t0
        return cert.proved

    # doubling from the Theorem 4 velocity radius (at most 8 levels) until a level fails, then bisection
    search = largest_certified_level(
        attempt,
        start=max(0.1, theorem4_radius(arm, M)["velocity_radius"]),
        grow=2.0,
        max_grow=8,
        steps=steps,
    )
    th = theorem4_radius(arm, M)
    return {
        "velocity_radius": search.level,
        "radius": math.sqrt(th["sigma_min_H"] / th["sigma_max_H"]) * search.level,
        "n_solves": search.attempts,
        "solve_time_s": t_solve,
    }


def _trajectory(t: float, M: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Prescribed joint motion with ``|q'(t)| <= M``: ``q_i = A_i sin(w_i t + p_i)``."""
    w = np.array([1.7, 2.9])
    amp = M / np.sqrt(2) / w
    ph = np.array([0.0, 0.6])
    q = amp * np.sin(w * t + ph) + np.array([0.3, 0.8])
    qd = amp * w * np.cos(w * t + ph)
    qdd = -amp * w**2 * np.sin(w * t + ph)
    return q, qd, qdd


def simulate_errors(
    arm: TwoLinkArm, M: float, u0: np.ndarray, X0: np.ndarray, horizon: float = 6.0, dt: float = 1e-3
) -> np.ndarray:
    """Vectorised RK4 of the error dynamics (4.84) along the prescribed motion; returns final ``(4, n)``
    states.

    ``X = (x, x')`` per column; ``x'' = D^-1 (-C(q, q') x' - C(q, q' - x') x' - Kp x - kv D x' + u0)``. With
    the Christoffel form of ``C`` (``h = a2 sin q2``) the bracket is, per row,

        b1 = (2 h q2' - kv D11) v1 + (2 h (q1' + q2') - kv D12) v2 - h v2 (2 v1 + v2) - kp1 x1 + u01
        b2 = (-2 h q1' - kv D12) v1 - kv D22 v2 + h v1^2 - kp2 x2 + u02

    Everything that depends on time only (``q(t)``, ``D``, its inverse) is computed for all RK4 stage times
    at once, so the loop does a dozen array operations per stage (the samples are few and numpy's per-call
    overhead dominated). :func:`error_dynamics_residual` checks the result against the arm and the observer
    simulated separately.
    """
    a1, a2, a3 = arm.a
    kp1, kp2 = (float(k) for k in arm.kp)
    kv = float(arm.kv)
    n_steps = round(horizon / dt)
    # stage times t_k, t_k + dt/2, t_k + dt for every step (t accumulated as the loop always did)
    t_k = np.zeros(n_steps)
    t = 0.0
    for i in range(n_steps):
        t_k[i] = t
        t += dt
    times = np.stack([t_k, t_k + dt / 2, t_k + dt])  # (3, n_steps)
    w = np.array([1.7, 2.9])
    amp = M / np.sqrt(2) / w
    ph = np.array([0.0, 0.6])
    q2 = amp[1] * np.sin(w[1] * times + ph[1]) + 0.8
    qd1 = amp[0] * w[0] * np.cos(w[0] * times + ph[0])
    qd2 = amp[1] * w[1] * np.cos(w[1] * times + ph[1])
    c, h = np.cos(q2), a2 * np.sin(q2)
    d11, d12, d22 = a1 + 2 * a2 * c, a3 + a2 * c, np.full_like(c, a3)
    det = d11 * d22 - d12 * d12
    i11, i12, i22 = d22 / det, -d12 / det, d11 / det
    coef = np.stack(
        [
            2 * h * qd2 - kv * d11,
            2 * h * (qd1 + qd2) - kv * d12,
            h,
            -2 * h * qd1 - kv * d12,
            -kv * d22,
            i11,
            i12,
            i22,
        ]
    )  # (8, 3, n_steps)
    u01, u02 = float(u0[0]), float(u0[1])

    def acc(
        k: np.ndarray, x1: np.ndarray, x2: np.ndarray, v1: np.ndarray, v2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        A1, A2, hh, B1, B2, I11, I12, I22 = k
        b1 = A1 * v1 + A2 * v2 - hh * v2 * (2 * v1 + v2) - kp1 * x1 + u01
        b2 = B1 * v1 + B2 * v2 + hh * v1 * v1 - kp2 * x2 + u02
        return I11 * b1 + I12 * b2, I12 * b1 + I22 * b2

    x1, x2, v1, v2 = (np.array(X0[i], dtype=float) for i in range(4))
    half, sixth = dt / 2, dt / 6
    # diverging samples (rays beyond the region) may overflow; they are classified, not errors
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(n_steps):
            k0, km, k1 = coef[:, 0, i], coef[:, 1, i], coef[:, 2, i]
            a1_, a2_ = acc(k0, x1, x2, v1, v2)
            y1, y2, z1, z2 = x1 + half * v1, x2 + half * v2, v1 + half * a1_, v2 + half * a2_
            b1_, b2_ = acc(km, y1, y2, z1, z2)
            y1b, y2b, z1b, z2b = x1 + half * z1, x2 + half * z2, v1 + half * b1_, v2 + half * b2_
            c1_, c2_ = acc(km, y1b, y2b, z1b, z2b)
            y1c, y2c, z1c, z2c = x1 + dt * z1b, x2 + dt * z2b, v1 + dt * c1_, v2 + dt * c2_
            d1_, d2_ = acc(k1, y1c, y2c, z1c, z2c)
            x1 = x1 + sixth * (v1 + 2 * z1 + 2 * z1b + z1c)
            x2 = x2 + sixth * (v2 + 2 * z2 + 2 * z2b + z2c)
            v1 = v1 + sixth * (a1_ + 2 * b1_ + 2 * c1_ + d1_)
            v2 = v2 + sixth * (a2_ + 2 * b2_ + 2 * c2_ + d2_)
    return np.stack([x1, x2, v1, v2])


def error_dynamics_residual(
    arm: TwoLinkArm, M: float = 1.0, u0: Any = (0.5, -0.3), horizon: float = 1.0, dt: float = 1e-4
) -> float:
    """Simulate arm plus observer (4.80) and the error ODE (4.84) side by side; largest state difference.

    The arm follows the prescribed motion (its input ``u`` computed by inverse dynamics, ``u0`` the unmodelled
    torque); the observer sees ``q`` and ``u``. A small result confirms the reconstruction of (4.80)-(4.81).
    """
    u0v = np.asarray(u0, dtype=float)
    kp = np.array(arm.kp)
    xh1 = np.array([0.25, 0.9])
    xh2 = np.array([0.2, -0.1])
    q, qd, _ = _trajectory(0.0, M)
    X_err = np.concatenate([q - xh1, qd - (xh2 + arm.kv * (q - xh1))])[:, None]

    def obs_rate(t: float, z: np.ndarray) -> np.ndarray:
        q, qd, qdd = _trajectory(t, M)
        D = arm.D(q[1])
        u = D @ qdd + arm.C(q[1], qd) @ qd + arm.G(q) - u0v
        x1h, x2h = z[0:2], z[2:4]
        xe = q - x1h
        x1hd = x2h + arm.kv * xe
        x2hd = np.linalg.solve(D, -arm.C(q[1], x1hd) @ x1hd - arm.G(q) + kp * xe + u)
        return np.concatenate([x1hd, x2hd])

    z = np.concatenate([xh1, xh2])
    t = 0.0
    for _ in range(round(horizon / dt)):
        k1 = obs_rate(t, z)
        k2 = obs_rate(t + dt / 2, z + dt / 2 * k1)
        k3 = obs_rate(t + dt / 2, z + dt / 2 * k2)
        k4 = obs_rate(t + dt, z + dt * k3)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    q, qd, _ = _trajectory(t, M)
    xe = q - z[0:2]
    ve = qd - (z[2:4] + arm.kv * xe)
    X = simulate_errors(arm, M, u0v, X_err, horizon=horizon, dt=dt)
    return float(np.max(np.abs(np.concatenate([xe, ve]) - X[:, 0])))


def theorem4_check(
    arm: TwoLinkArm | None = None,
    M: float = 1.0,
    u0: Any = (0.5, -0.3),
    n: int = 1000,
    seed: int = 4,
    horizon: float = 4.0,
    sos: bool = True,
) -> dict[str, Any]:
    """Sample initial errors inside (4.86) (all must converge) and along rays beyond it (empirical radius).

    The rays at all radii (multiples of the Theorem 4 radius) run in one batch at the step the largest
    radius needs.

    Returns the Theorem 4 radius, the SOS radius, the converged fraction inside the region, and the smallest
    sampled radius at which a trajectory failed to converge (``|X - Xb| > 1e-2`` of its start, or growth).
    """
    arm = arm or two_link_arm()
    u0v = np.asarray(u0, dtype=float)
    th = theorem4_radius(arm, M)
    xb = np.concatenate([u0v / np.array(arm.kp), [0.0, 0.0]])
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((4, n))
    d /= np.linalg.norm(d, axis=0)
    rad = th["radius"] * rng.uniform(0, 1, n) ** 0.25
    X0 = xb[:, None] + d * rad
    Xf = simulate_errors(arm, M, u0v, X0, horizon=horizon, dt=2e-3)
    err_f = np.linalg.norm(Xf - xb[:, None], axis=0)
    ok = err_f < 1e-2 * np.maximum(rad, 1e-3) + 1e-6
    # beyond: rays at growing radii (multiples of the Theorem 4 radius)
    mult = np.array([1, 2, 4, 8, 16, 32, 64, 128], dtype=float)
    nd = 32
    dirs = rng.standard_normal((4, nd))
    dirs /= np.linalg.norm(dirs, axis=0)
    first_fail = None
    base = max(th["radius"], 1e-3)
    # every ray radius in one batch, at the step the largest radius needs (2e-3 s / sqrt(k)); the first
    # failing radius is the smallest multiple at which some ray fails
    radii = np.repeat(base * mult, nd)
    X0b = xb[:, None] + np.tile(dirs, len(mult)) * radii
    Xb = simulate_errors(arm, M, u0v, X0b, horizon=horizon, dt=min(2e-3, 2e-3 / math.sqrt(mult[-1])))
    eb = np.linalg.norm(Xb - xb[:, None], axis=0)
    failed = ~np.isfinite(eb) | (eb > 1e-2 * radii)
    for j, k in enumerate(mult):
        if np.any(failed[j * nd : (j + 1) * nd]):
            first_fail = float(base * k)
            break
    out: dict[str, Any] = {
        "theorem4": th,
        "M": M,
        "u0": u0v.tolist(),
        "n": n,
        "converged_fraction_inside": float(np.mean(ok)),
        "first_failing_radius": first_fail,
        "largest_tested_radius": float(base * mult[-1]),
        "horizon_s": horizon,
    }
    if sos:
        out["sos"] = sos_velocity_radius(arm, M)
    return out
