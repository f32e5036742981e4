"""Side studies of the torque atlas beyond ``J = lambda I`` at rest: a general inertia and a rotating body.

* :func:`general_inertia_study`: the thesis's gains with a general inertia (3.35 or Table 2.2), where the
  two shape numbers no longer fix the dynamics: local verdicts over torque directions for the derived and
  the printed system, the runaway along a principal axis and sampled simulations, on the physical system;
* :func:`rotating_body_study`: ``J = lambda I`` on a body turning at a constant rate (the equilibrium keeps
  an unbiased torque estimate and moves in ``m``), and the robust bound from ``V_a`` for a time-varying
  rate ``|w(t)| <= W``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from workbench.core.sphere_sampling import directions_with_axes
from workbench.core.tolerances import ATLAS_CONVERGED_DISTANCE
from workbench.estimation.error_systems import printed_torque_error_system_3d, torque_error_system_3d
from workbench.studies.atlas.kernels import physical_rk4_batch
from workbench.studies.atlas.numbers import THESIS_KP, THESIS_KV, TORQUE_AXIS, TORQUE_GRID, stiffness_number
from workbench.studies.atlas.simulation import sample_initial_states
from workbench.studies.atlas.system import scaled_linearisation

__all__ = ["general_inertia_study", "rotating_body_study"]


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
    """Rates of the physical derived error system (3.28) at the columns ``(mu, e0, e)`` of ``X``, SI."""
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
    """Thesis gains with a general inertia (3.35 or Table 2.2): local verdicts over torque directions and
    the runaway.

    For each torque fraction the torque ``tau = (kp/2) sigma J^-1 d`` is applied along ``n_dirs`` directions
    ``d`` (plus the principal axes) and the derived and printed linearisations are classified. Along a
    principal axis ``a`` (``J a = lambda_a a``) the axis set is invariant and the runaway theorem of
    :func:`~workbench.studies.atlas.runaway.runaway_counterexample` applies with the same ``r = kp/kv^2``
    and ``sigma``; it is re-run on the physical derived system. A sampled simulation (evidence) at the worst
    direction reports the fraction within ``ATLAS_CONVERGED_DISTANCE`` (scaled) of the equilibrium at the
    horizon.
    """
    J = np.asarray(J, dtype=float)
    lam, axes = np.linalg.eigh(J)
    dirs = directions_with_axes(n_dirs, J)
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
        # escaping states overflow to inf/nan in both codes (they count as not converged)
        with np.errstate(over="ignore", invalid="ignore"):
            Y = physical_rk4_batch(X, Jinv, kp, kv, tau, h, steps) if X.shape[1] >= 2 else None
            if Y is None:
                for _ in range(steps):
                    k1 = _physical_rhs(X, J, Jinv, kp, kv, tau)
                    k2 = _physical_rhs(X + 0.5 * h * k1, J, Jinv, kp, kv, tau)
                    k3 = _physical_rhs(X + 0.5 * h * k2, J, Jinv, kp, kv, tau)
                    k4 = _physical_rhs(X + h * k3, J, Jinv, kp, kv, tau)
                    X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            else:
                X = Y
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
    ``V_a <= rho_W``; the torque-estimate error is then ``|e s - sigma n| <= 2 sqrt(rho_W)`` (in units of
    ``kp/2`` of ``|J tau|``: the torque error is at most ``2 sqrt(rho_W) kp / (2 lambda)`` N m). ``robust_W``
    is the largest ``W`` for which this holds (None if none).
    """
    ws = np.linspace(0.0, w_max, n_w)
    scan = {}
    for label, direction in (("parallel", TORQUE_AXIS), ("perpendicular", np.array([1.0, 0.0, 0.0]))):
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
