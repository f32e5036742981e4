"""Reference problems with known answers for :mod:`workbench.lyapunov` (like cvxpy's ``sdp_1``).

Each problem carries its data as CasADi expressions and the answer obtained independently of SOS
programming (closed form, ``scipy.linalg.solve_continuous_lyapunov`` or brute-force optimisation).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.linalg import solve_continuous_lyapunov
from scipy.optimize import minimize, minimize_scalar

__all__ = [
    "ReferenceProblem",
    "brute_force_rho",
    "force_estimator_1d",
    "globally_stable_quartic",
    "linear_problems",
    "poorly_scaled_cubic",
    "scalar_cubic",
    "unstable_cubic",
    "van_der_pol_reversed",
]


@dataclass(frozen=True)
class ReferenceProblem:
    """One reference problem.

    Attributes
    ----------
    name : str
    x : casadi.SX
        State column.
    f : casadi.SX
        Vector field.
    V : casadi.SX or None
        Candidate (or known) Lyapunov function.
    rho_true : float or None
        Exact largest level of ``V`` inside ``{V' < 0} U {0}`` (independently computed).
    stable : bool
        Whether the origin is asymptotically stable.
    notes : str
    extra : dict
    """

    name: str
    x: Any
    f: Any
    V: Any = None
    rho_true: float | None = None
    stable: bool = True
    notes: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def _quadratic(x: Any, p: np.ndarray) -> Any:
    return ca.mtimes([x.T, ca.DM(p), x])


def linear_problems() -> list[ReferenceProblem]:
    """Stable linear systems ``x' = A x`` with ``P`` from ``A^T P + P A = -I`` (scipy)."""
    mats = {
        "diag": np.array([[-1.0, 0.0], [0.0, -2.0]]),
        "oscillatory": np.array([[-0.1, 2.0], [-2.0, -0.1]]),
        "nonnormal": np.array([[-1.0, 10.0], [0.0, -1.0]]),
        "3d": np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.5, 0.0, -3.0]]),
    }
    out = []
    for name, a in mats.items():
        n = a.shape[0]
        x = ca.SX.sym("x", n)
        p = solve_continuous_lyapunov(a.T, -np.eye(n))
        out.append(
            ReferenceProblem(
                f"linear_{name}",
                x,
                ca.mtimes(ca.DM(a), x),
                _quadratic(x, p),
                notes="V' = -x^T x",
                extra={"A": a, "P": p},
            )
        )
    return out


def van_der_pol_reversed() -> ReferenceProblem:
    """Van der Pol in reverse time (Khalil, Nonlinear Systems, 3rd ed., Example 8.5), ``V = x^T P x``.

    ``A^T P + P A = -I`` gives ``P = [[1.5, -0.5], [-0.5, 1]]``. Along the ray ``x = r u(theta)``,
    ``V = r^2 v(theta)`` and ``V' = -r^2 + r^4 w(theta)`` with ``w = 2 (P12 c + P22 s) c^2 s``, so the exact
    level is ``min v/w`` over ``w > 0`` (a one-dimensional minimisation, refined by ``minimize_scalar``).
    """
    x = ca.SX.sym("x", 2)
    f = ca.vertcat(-x[1], x[0] + (x[0] ** 2 - 1) * x[1])
    a = np.array([[0.0, -1.0], [1.0, -1.0]])
    p = solve_continuous_lyapunov(a.T, -np.eye(2))

    def ratio(theta: float) -> float:
        c, s = np.cos(theta), np.sin(theta)
        v = p[0, 0] * c * c + 2 * p[0, 1] * c * s + p[1, 1] * s * s
        w = 2 * (p[0, 1] * c + p[1, 1] * s) * c * c * s
        return float(v / w) if w > 0 else np.inf

    grid = np.linspace(0.0, np.pi, 20001)
    vals = np.array([ratio(t) for t in grid])
    k = int(np.argmin(vals))
    res = minimize_scalar(
        ratio,
        bounds=(grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]),
        method="bounded",
        options={"xatol": 1e-12},
    )
    rho = float(min(res.fun, vals[k]))
    return ReferenceProblem("van_der_pol_reversed", x, f, _quadratic(x, p), rho, extra={"P": p})


def scalar_cubic() -> ReferenceProblem:
    """``x' = -x + x^3``, ``V = x^2``: ``V' = -2 x^2 (1 - x^2)``, exact level ``rho = 1``."""
    x = ca.SX.sym("x", 1)
    return ReferenceProblem("scalar_cubic", x, ca.vertcat(-x[0] + x[0] ** 3), x[0] ** 2, 1.0)


def poorly_scaled_cubic(scale: float = 1e-3) -> ReferenceProblem:
    """:func:`scalar_cubic` in the coordinate ``z = x / scale`` (e.g. mm for m): ``z' = -z + scale^2 z^3``,
    ``V = scale^2 z^2``; coefficients span ``scale^2``, the exact level is still ``rho = 1``."""
    z = ca.SX.sym("z", 1)
    xx = scale * z[0]
    f = ca.vertcat((-xx + xx**3) / scale)
    return ReferenceProblem("poorly_scaled_cubic", z, f, xx**2, 1.0, notes="poorly scaled")


def globally_stable_quartic() -> ReferenceProblem:
    """``x1' = -x1 + x2``, ``x2' = -x1^3 - x2``: globally asymptotically stable with the known quartic
    ``V = x1^4/2 + x1^2 + x2^2`` (``-V' = 2 x1^4 + 2 x1^2 - 2 x1 x2 + 2 x2^2``); no global quadratic Lyapunov
    function exists (the ``x1^3 x2`` term of ``V'`` is sign-indefinite unless ``P22 = 0``)."""
    x = ca.SX.sym("x", 2)
    f = ca.vertcat(-x[0] + x[1], -(x[0] ** 3) - x[1])
    v = x[0] ** 4 / 2 + x[0] ** 2 + x[1] ** 2
    return ReferenceProblem("globally_stable_quartic", x, f, v, np.inf)


def unstable_cubic() -> ReferenceProblem:
    """``x1' = x1 + x1^3 + x2``, ``x2' = -x2``: unstable origin (eigenvalue +1)."""
    x = ca.SX.sym("x", 2)
    f = ca.vertcat(x[0] + x[0] ** 3 + x[1], -x[1])
    return ReferenceProblem("unstable_cubic", x, f, x[0] ** 2 + x[1] ** 2, stable=False)


def force_estimator_1d(m: float = 1.0, kp: float = 4.0, kv: float = 2.0, a: float = 1.0) -> ReferenceProblem:
    """Hacksel (1993) Ch. 4, force estimator with the cross-term candidate ``V2`` (4.36)-(4.41), one axis.

    Error system ``y' = v``, ``m v' = -kv v - kp y``; ``V2 = (m v^2 + 2 a m v y + kp y^2)/2`` has
    ``V2' = -(kv - a m) v^2 - a kv v y - a kp y^2``, negative definite iff
    ``0 < a < a_max = 4 kp kv / (kv^2 + 4 m kp)`` (derived here; the printed bound is garbled), and ``V2`` is
    positive definite iff ``a^2 < kp/m``.
    """
    x = ca.SX.sym("yv", 2)
    y, v = x[0], x[1]
    f = ca.vertcat(v, (-kv * v - kp * y) / m)
    v2 = 0.5 * (m * v**2 + 2 * a * m * v * y + kp * y**2)
    a_max = 4 * kp * kv / (kv**2 + 4 * m * kp)
    return ReferenceProblem(
        "force_estimator_1d", x, f, v2, stable=True, extra={"a": a, "a_max": a_max, "pd": a * a < kp / m}
    )


def brute_force_rho(
    V: Any, f: Any, x: Any, radius: float, seed: int = 0, n_starts: int = 60, n_samples: int = 200_000
) -> float:
    """Independent estimate of ``min V(x)`` over ``{V'(x) >= 0, |x| >= r0}`` (sampling + SLSQP).

    This is the level at which ``V'`` first touches zero; no SOS or certificate code is used.
    """
    n = x.numel()
    vdot = ca.mtimes(ca.gradient(V, x).T, f)
    fv = ca.Function("V", [x], [V])
    fvd = ca.Function("Vd", [x], [vdot])
    gv = ca.Function("gV", [x], [ca.gradient(V, x)])
    gvd = ca.Function("gVd", [x], [ca.gradient(vdot, x)])
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-radius, radius, size=(n_samples, n))
    r0 = 1e-3 * radius
    pts = pts[np.sum(pts**2, axis=1) > r0**2]
    vals_v = np.asarray(fv.map(len(pts))(pts.T)).reshape(-1)
    vals_d = np.asarray(fvd.map(len(pts))(pts.T)).reshape(-1)
    bad = vals_d >= 0
    if not np.any(bad):
        return np.inf
    cand = pts[bad][np.argsort(vals_v[bad])[:n_starts]]
    best = float(np.min(vals_v[bad]))
    val: Callable[[np.ndarray], float] = lambda z: float(fv(z))  # noqa: E731
    for z0 in cand:
        res = minimize(
            val,
            z0,
            jac=lambda z: np.asarray(gv(z)).reshape(-1),
            method="SLSQP",
            constraints=[
                {
                    "type": "ineq",
                    "fun": lambda z: float(fvd(z)),
                    "jac": lambda z: np.asarray(gvd(z)).reshape(-1),
                },
                {"type": "ineq", "fun": lambda z: float(z @ z - r0**2)},
            ],
            options={"ftol": 1e-14, "maxiter": 500},
        )
        if res.success and float(fvd(res.x)) >= -1e-10 and float(res.x @ res.x) >= r0**2 * (1 - 1e-9):
            best = min(best, float(res.fun))
    return best
