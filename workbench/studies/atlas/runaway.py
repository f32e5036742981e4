"""Global results of the torque atlas: the runaway counterexample and the running periodic orbit on the axis.

Global convergence is refuted for every torque fraction ``sigma > 0``: on the invariant set of rotations
about the torque axis Salcudean's ``V0 = 1/2 |m|^2 + r (1 - |e0|)`` obeys ``V0' = r (sigma m.n - e_n^2)``,
so a momentum error beyond :func:`~workbench.studies.atlas.numbers.runaway_threshold` grows without bound
(:func:`runaway_counterexample`, a proof with a numerical re-run). Between the capture region and the
runaway lies a periodic orbit on the axis (:func:`periodic_orbit`, numerical evidence with Floquet
multipliers).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg

from workbench.studies.atlas.kernels import axis_return_map, rk4_batch
from workbench.studies.atlas.simulation import rk4_step

__all__ = ["periodic_orbit", "runaway_counterexample"]

#: Step cap of one turn of the axis return map (a state that has not turned by then is reported as NaN).
_AXIS_MAX_STEPS = 200_000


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
    for k0 in range(0, steps, stride):
        n_block = min(stride, steps - k0)
        Y = rk4_batch(X, r, sigma, dt, n_block, renormalise=True)
        if Y is None:
            for _ in range(n_block):
                X = rk4_step(X, r, sigma, dt, None)
                X[3:7] /= np.linalg.norm(X[3:7], axis=0)
        else:
            X = Y
        if (k0 + n_block) % stride == 0:
            p = float(X[2, 0])
            t_rec.append((k0 + n_block) * dt)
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


def _poincare_axis(r: float, sigma: float, p: npt.ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Return map of the axis dynamics for a batch of ``p``: ``(phi = -pi, p) -> (phi = pi, P(p))`` and the
    time.

    On the axis ``e = sin(phi/2) n``, ``e0 = cos(phi/2)``: ``phi' = 2 (p - g)``, ``p' = r (sigma - g)``,
    ``g = e_n sgn(e0)``. Entries that stop turning (``phi' <= 0``) or exceed the step cap return NaN.
    """
    pp = np.array(p, dtype=float, ndmin=1).copy()
    compiled = axis_return_map(pp, r, sigma, dt, -math.pi + 1e-12, _AXIS_MAX_STEPS)
    if compiled is not None:
        return compiled
    phi = np.full_like(pp, -math.pi + 1e-12)
    t = np.zeros_like(pp)
    done = np.zeros(pp.shape, dtype=bool)
    bad = np.zeros(pp.shape, dtype=bool)
    p_out = np.full_like(pp, np.nan)
    t_out = np.full_like(pp, np.nan)

    def rate(ph: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = np.sin(ph / 2) * np.where(np.cos(ph / 2) >= 0, 1.0, -1.0)
        return 2 * (q - g), r * (sigma - g)

    for _ in range(_AXIS_MAX_STEPS):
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
    Y = rk4_batch(X, r, sigma, dt_eff, n_steps)
    if Y is None:
        for _ in range(n_steps):
            X = rk4_step(X, r, sigma, dt_eff, None)
    else:
        X = Y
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
