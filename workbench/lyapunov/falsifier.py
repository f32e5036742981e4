"""The falsifier: seeded sampling and local optimisation for states violating ``V > 0`` or ``V' < 0``.

:func:`falsify` samples the box about the equilibrium (projected onto the domain's equalities by
Gauss-Newton), then runs SLSQP from the worst samples; the signs at the states found are decided in exact
arithmetic when the domain has no equalities.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from workbench.core.tolerances import FALSIFIER_MIN_RADIUS_REL
from workbench.lyapunov.analysis_common import prepare_state, prepare_vector_field, scalar_polynomial
from workbench.lyapunov.domain import Domain
from workbench.lyapunov.polynomial import Polynomial
from workbench.lyapunov.results import Counterexample

__all__ = ["falsify"]


def _at_point(p: Polynomial) -> Callable[[npt.NDArray[np.float64]], float]:
    """``float(p.evaluate(z))`` at one point ``z``, with the float64 evaluator built once: the optimiser
    calls it thousands of times, and :meth:`Polynomial.evaluate` rebuilds the evaluator on every call (the
    same evaluator, so the same numbers)."""
    g = p.evaluator()
    n = p.nvars

    def at(z: npt.NDArray[np.float64]) -> float:
        return float(g(np.asarray(z, dtype=np.float64).reshape(1, n))[0])

    return at


def _domain_violation(
    points: npt.NDArray[np.float64], gs: Sequence[Polynomial], hs: Sequence[Polynomial]
) -> Any:
    viol = np.zeros(points.shape[0])
    for g in gs:
        viol = np.maximum(viol, np.maximum(0.0, -g.evaluate(points)))
    for h in hs:
        viol = np.maximum(viol, np.abs(h.evaluate(points)))
    return viol


def _project_equalities(
    points: npt.NDArray[np.float64], hs: Sequence[Polynomial], iterations: int = 30
) -> npt.NDArray[np.float64]:
    """Gauss-Newton projection of each point onto ``{h = 0}`` (vectorised over points)."""
    if not hs:
        return points
    n = points.shape[1]
    grads = [[h.diff(i) for i in range(n)] for h in hs]
    pts = points.copy()
    for _ in range(iterations):
        hv = np.stack([h.evaluate(pts) for h in hs], axis=1)  # (N, m)
        jac = np.stack([np.stack([gi.evaluate(pts) for gi in g], axis=1) for g in grads], axis=1)  # (N, m, n)
        jjt = jac @ np.swapaxes(jac, 1, 2) + 1e-14 * np.eye(len(hs))
        step = np.swapaxes(jac, 1, 2) @ np.linalg.solve(jjt, hv[:, :, None])
        pts = pts - step[:, :, 0]
    return pts


def falsify(
    V: Any,
    f: Any,
    x: Any,
    domain: Domain | None = None,
    *,
    equilibrium: Sequence[float] | None = None,
    seed: int = 0,
    n_samples: int = 2000,
    sample_radius: float | Sequence[float] = 1.0,
    n_local: int = 8,
    strict: bool = True,
) -> tuple[Counterexample, ...]:
    """Search for states violating ``V > 0`` or ``V' < 0`` (``V' <= 0`` if not ``strict``) on the domain.

    Seeded uniform sampling in the box ``|x_i - x*_i| <= sample_radius_i`` (projected onto the equalities),
    then SLSQP from the ``n_local`` worst samples, maximising ``V'/|x - x*|^2`` and minimising
    ``V/|x - x*|^2``. States closer than ``FALSIFIER_MIN_RADIUS_REL * radius`` to ``x*`` are ignored.

    Returns
    -------
    tuple of Counterexample
        Sorted worst first (largest ``V'``), at most a few per kind.
    """
    x = prepare_state(x)
    n = x.numel()
    fp = prepare_vector_field(f, x)
    vp = scalar_polynomial(V, x, "candidate V")
    vdot = vp.lie_derivative(fp)
    dom = domain or Domain()
    gs, hs = dom.polynomials(x)
    center = np.zeros(n) if equilibrium is None else np.asarray(equilibrium, dtype=float).reshape(n)
    radius = np.broadcast_to(np.asarray(sample_radius, dtype=float), (n,)).copy()
    rmin = FALSIFIER_MIN_RADIUS_REL * float(np.min(radius))
    rng = np.random.default_rng(seed)
    pts = center + rng.uniform(-1.0, 1.0, size=(n_samples, n)) * radius
    pts = _project_equalities(pts, hs)
    viol = _domain_violation(pts, gs, hs)
    dist2 = np.sum((pts - center) ** 2, axis=1)
    ok = (viol <= 1e-9) & (dist2 >= rmin**2)
    pts, dist2 = pts[ok], dist2[ok]
    found: list[Counterexample] = []
    if len(pts) == 0:
        return ()

    def record(p: npt.NDArray[np.float64]) -> None:
        snap = np.where(np.abs(p - center) < 1e-6 * radius, center, p)
        if not np.array_equal(snap, p):
            # Exact zeros of V' (semidefinite candidates) are only hit with exact coordinates.
            record_one(snap)
        record_one(p)

    def record_one(p: npt.NDArray[np.float64]) -> None:
        d2 = float(np.sum((p - center) ** 2))
        if d2 < rmin**2:
            return
        v_viol = float(_domain_violation(p[None, :], gs, hs)[0])
        coords = [float(t) for t in p]
        exact = not hs and all(g.evaluate_exact(coords) >= 0 for g in gs)
        if not exact and v_viol > 1e-8:
            return
        if exact:
            vdot_x, v_x = vdot.evaluate_exact(coords), vp.evaluate_exact(coords)
            s_vdot, s_v = (vdot_x > 0) - (vdot_x < 0), (v_x > 0) - (v_x < 0)
        else:
            # Off-variety float point: decide the sign only outside a rounding band.
            fv, fvd = float(vp.evaluate(p)), float(vdot.evaluate(p))
            band = 1e-9 * (1.0 + d2)
            s_v = 1 if fv > band else (-1 if fv < -band else 0)
            s_vdot = 1 if fvd > band else (-1 if fvd < -band else 0)
        fv, fvd = float(vp.evaluate(p)), float(vdot.evaluate(p))
        tup = tuple(float(t) for t in p)
        if s_v <= 0:
            found.append(Counterexample(tup, fv, fvd, "V_nonpositive", exact, v_viol))
        if s_vdot > 0:
            found.append(Counterexample(tup, fv, fvd, "Vdot_positive", exact, v_viol))
        elif s_vdot == 0 and strict:
            found.append(Counterexample(tup, fv, fvd, "Vdot_zero", exact, v_viol))

    vd_vals = vdot.evaluate(pts) / dist2
    v_vals = vp.evaluate(pts) / dist2
    lo, hi = center - radius, center + radius
    bounds = list(zip(lo, hi, strict=True))
    cons: list[dict[str, Any]] = [{"type": "ineq", "fun": _at_point(g)} for g in gs] + [
        {"type": "eq", "fun": _at_point(h)} for h in hs
    ]

    def scaled(p: Polynomial, sign: float) -> Any:
        at = _at_point(p)

        def fun(z: npt.NDArray[np.float64]) -> float:
            d2 = max(float(np.sum((z - center) ** 2)), rmin**2)
            return sign * at(z) / d2

        return fun

    for values, poly, sign in ((vd_vals, vdot, -1.0), (v_vals, vp, 1.0)):
        order = np.argsort(sign * values)
        for idx in order[:n_local]:
            record(pts[idx])
            res = minimize(
                scaled(poly, sign),
                pts[idx],
                method="SLSQP",
                bounds=bounds,
                constraints=cons,
                options={"maxiter": 200, "ftol": 1e-12},
            )
            if np.all(np.isfinite(res.x)):
                record(np.asarray(res.x, dtype=float))
    # Keep the worst few of each kind.
    out: list[Counterexample] = []
    for kind in ("Vdot_positive", "Vdot_zero", "V_nonpositive"):
        ks = [c for c in found if c.kind == kind]
        ks.sort(key=lambda c: -c.Vdot if kind != "V_nonpositive" else c.V)
        out.extend(ks[:3])
    return tuple(out)
