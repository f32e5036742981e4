"""The V-s iteration on a constraint set: what :mod:`~workbench.lyapunov.vs_iteration` needs when the state
lives on ``K = {h_i(x) = 0, g_j(x) >= 0}`` and ``V`` depends on a subset ``z`` of the states only.

* :func:`resolve_v_states`: the indices of ``z`` in ``x`` (CasADi symbols or integers);
* :func:`restrict` / :func:`embed_monomials`: move polynomials and monomial bases between ``x`` and ``z``
  (the ray scans and region sizes of the shape step work in ``z`` space, the SOS programs in ``x`` space);
* :func:`constraint_points` and :func:`sampled_level_bound`: the upper bound on a certifiable level from
  sampled points of ``K`` (replacing the ray-scan bound, which is not valid on a constraint set): no level
  above ``V`` at a sampled point of ``K`` with ``V' >= -eps |z|^2`` and ``z != 0`` can be certified;
* :func:`add_constrained_sos`: the S-procedure term of ``K`` (free multipliers of ``h_i``, SOS multipliers
  of ``g_j``), with every multiplier vanishing to second order on the equilibrium set;
* :func:`inscribed_ball_radius`: radius of the largest ``z``-ball about the origin inside ``{V <= rho}``
  (exact for a quadratic form, else the smallest ray crossing of many rays: an upper bound).

Parameters. A state outside ``z`` with zero rate (``f_i = 0``, e.g. a torque direction ``p`` with
``|p|^2 = sigma^2``) is a *parameter*: the equilibria of ``K`` are ``{y = 0}`` with the parameters free, where
``y`` are the other states (all states when there are no parameters: the equilibrium is the origin). The
decrease condition vanishes to second order there, so an SOS form of it with a positive definite Gram matrix
(which the exact validation needs) exists only over monomials that vanish on ``{y = 0}``: hence every
multiplier is built from such monomials (``s1``, ``sigma_j``: Gram bases of ``y``-degree >= 1; ``lambda_i``:
``y``-degree >= 2 - (the ``y``-order of ``h_i``)). Without parameters these are the usual bases vanishing
at the origin.

None of these decides a certificate: the upper bounds only steer the bisection, and every reported level is
the one validated by :func:`workbench.lyapunov.certificate.validate`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from workbench.core.errors import BadInputError
from workbench.lyapunov.analysis_common import even_up
from workbench.lyapunov.polynomial import Monomial, Polynomial, monomials_up_to
from workbench.lyapunov.sos import LinPoly, SOSProgram

__all__ = [
    "CONSTRAINT_SAMPLES",
    "SAMPLE_EQUALITY_TOL",
    "Sampler",
    "add_constrained_sos",
    "constraint_points",
    "embed_monomials",
    "inscribed_ball_radius",
    "parameter_states",
    "resolve_v_states",
    "restrict",
    "sampled_level_bound",
    "vanishing_monomials",
]

#: Points drawn from the caller's sampler of the constraint set (the level step's upper bound).
CONSTRAINT_SAMPLES = 20_000
#: A sampled point is kept only if every ``|h_i| <= SAMPLE_EQUALITY_TOL (1 + |x|^2)^(deg h_i / 2)`` (the
#: sampler's points are on ``h = 0`` to rounding) and every ``g_j >= 0``.
SAMPLE_EQUALITY_TOL = 1e-9
#: ``|z|^2`` below which a sampled point counts as the equilibrium set (no bound from it), units of z^2.
_Z_FLOOR = 1e-12

#: ``sampler(rng, count)`` returns points of the constraint set, shape ``(count, n)``, units of x.
Sampler = Callable[[np.random.Generator, int], npt.ArrayLike]


def resolve_v_states(v_states: Any, x: ca.SX) -> tuple[int, ...]:
    """Indices (sorted, distinct) of the states ``V`` depends on; all states when ``v_states`` is None.

    Parameters
    ----------
    v_states : casadi.SX, sequence of int, or None
        Symbols of ``x`` (any shape) or their indices.
    x : casadi.SX
        The state column.

    Raises
    ------
    BadInputError
        On a symbol not in ``x``, an index out of range, a repeat, or an empty selection.
    """
    n = x.numel()
    if v_states is None:
        return tuple(range(n))
    if isinstance(v_states, ca.SX):
        idx = []
        for k in range(v_states.numel()):
            s = v_states[k]
            hit = [i for i in range(n) if ca.is_equal(x[i], s, 0)]
            if not s.is_symbolic() or not hit:
                raise BadInputError(f"enlarge_region: v_states entry {k} ({s}) is not a symbol of x")
            idx.append(hit[0])
    else:
        try:
            idx = [int(i) for i in v_states]
        except (TypeError, ValueError) as err:
            raise BadInputError(
                f"enlarge_region: v_states must be SX symbols of x or indices, got {v_states!r}"
            ) from err
        if any(i < 0 or i >= n for i in idx):
            raise BadInputError(f"enlarge_region: v_states indices must be in [0, {n - 1}], got {idx}")
    if not idx:
        raise BadInputError("enlarge_region: v_states is empty")
    if len(set(idx)) != len(idx):
        raise BadInputError(f"enlarge_region: v_states repeats a state (indices {idx})")
    return tuple(sorted(idx))


def restrict(p: Polynomial, idx: Sequence[int], what: str = "polynomial") -> Polynomial:
    """``p`` as a polynomial in the variables ``idx`` only (same coefficients).

    Raises
    ------
    ValueError
        Naming ``what`` if ``p`` depends on a variable outside ``idx``.
    """
    keep = list(idx)
    if len(keep) == p.nvars:
        return p
    others = set(range(p.nvars)) - set(keep)
    terms: dict[Monomial, Any] = {}
    for m, c in p.terms.items():
        if any(m[i] for i in others):
            raise ValueError(f"{what} depends on states outside v_states (monomial {m})")
        terms[tuple(m[i] for i in keep)] = c
    return Polynomial(len(keep), terms, p.exact)


def embed_monomials(monos: Sequence[Monomial], idx: Sequence[int], n: int) -> list[Monomial]:
    """Monomials of the variables ``idx`` written as exponent tuples of all ``n`` variables."""
    if len(idx) == n:
        return list(monos)
    out = []
    for m in monos:
        full = [0] * n
        for k, i in enumerate(idx):
            full[i] = m[k]
        out.append(tuple(full))
    return out


def parameter_states(fp: Sequence[Polynomial], zidx: Sequence[int]) -> tuple[int, ...]:
    """States outside ``zidx`` whose rate is identically zero (module notes: parameters)."""
    return tuple(i for i, fi in enumerate(fp) if i not in set(zidx) and fi.is_zero())


def _y_degree(m: Monomial, params: Sequence[int]) -> int:
    return sum(m) - sum(m[i] for i in params)


def vanishing_monomials(
    n: int, max_degree: int, min_degree: int, params: Sequence[int], min_y_degree: int = 1
) -> list[Monomial]:
    """Monomials of degree in ``[min_degree, max_degree]`` with at least ``min_y_degree`` factors among the
    non-parameter states (all monomials of degree >= ``min_degree`` when ``params`` is empty and
    ``min_y_degree <= min_degree``)."""
    return [m for m in monomials_up_to(n, max_degree, min_degree) if _y_degree(m, params) >= min_y_degree]


def add_constrained_sos(
    prog: SOSProgram,
    target: LinPoly,
    gs: Sequence[Polynomial],
    hs: Sequence[Polynomial],
    name: str,
    multiplier_degree: int | None,
    params: Sequence[int],
) -> None:
    """Add ``target - sum sigma_j g_j - sum lambda_i h_i`` SOS: ``target >= 0`` on ``K`` (module notes).

    Degrees as :func:`workbench.lyapunov.domain.add_domain_sos`: ``D`` the smallest even degree covering the
    target and ``deg g_j + 2``; ``sigma_j`` of the largest even degree with ``deg(sigma_j g_j) <= D``,
    ``lambda_i`` of degree ``D - deg h_i``, unless ``multiplier_degree`` is given. With no constraint this
    is ``target`` SOS.
    """
    n = prog.nvars
    if not gs and not hs:
        prog.add_sos(target, name)
        return
    dtop = even_up(max([max(target.degree, 0)] + [g.degree + 2 for g in gs] + [h.degree for h in hs]))
    expr = target
    for j, g in enumerate(gs):
        dg = multiplier_degree if multiplier_degree is not None else dtop - g.degree
        basis = vanishing_monomials(n, max(dg, 2) // 2, 1, params)
        sigma = prog.sos_multiplier(basis, f"sigma_{name}_{j}")
        expr = expr - sigma.times(g)
    for i, h in enumerate(hs):
        dh = multiplier_degree if multiplier_degree is not None else dtop - h.degree
        order = min((_y_degree(m, params) for m in h.terms), default=0)
        lam, _ = prog.new_free_poly(
            prog.invariant_basis(vanishing_monomials(n, max(dh, 0), 0, params, max(0, 2 - order))),
            f"lambda_{name}_{i}",
        )
        expr = expr - lam.times(h)
    prog.add_sos(expr, name)


def constraint_points(
    sampler: Sampler,
    n: int,
    gs: Sequence[Polynomial],
    hs: Sequence[Polynomial],
    seed: int,
    count: int = CONSTRAINT_SAMPLES,
) -> npt.NDArray[np.float64]:
    """The sampler's points that lie on the constraint set (to :data:`SAMPLE_EQUALITY_TOL`), units of x.

    Raises
    ------
    BadInputError
        If the sampler returns the wrong shape or non-finite values, or no point on the set.
    """
    pts = np.asarray(sampler(np.random.default_rng(seed), count), dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != n:
        raise BadInputError(
            f"enlarge_region: sampler must return points of shape (count, {n}), got {pts.shape}"
        )
    if not np.all(np.isfinite(pts)):
        raise BadInputError("enlarge_region: sampler returned non-finite points")
    ok = np.ones(len(pts), dtype=bool)
    r2 = 1.0 + np.sum(pts**2, axis=1)
    for h in hs:
        ok &= np.abs(h.evaluate(pts)) <= SAMPLE_EQUALITY_TOL * r2 ** (max(h.degree, 0) / 2)
    for g in gs:
        ok &= g.evaluate(pts) >= 0
    if not np.any(ok):
        raise BadInputError(
            f"enlarge_region: none of the sampler's {len(pts)} points is on the constraint set "
            f"(|h| <= {SAMPLE_EQUALITY_TOL:g} (1 + |x|^2)^(deg h / 2), g >= 0)"
        )
    return pts[ok]


def sampled_level_bound(
    vp: Polynomial,
    vdot: Polynomial,
    margin: Polynomial,
    points: npt.NDArray[np.float64],
    zidx: Sequence[int],
) -> float:
    """Smallest ``V`` at a sampled point with ``V' + eps |z|^2 >= 0`` and ``z != 0`` (``inf`` if none).

    No certificate of ``V' <= -eps |z|^2`` on ``K cap {V <= gamma}`` exists for ``gamma`` above it (the
    point is in ``K`` to rounding), so it bounds the level search from above; it is never a certified value.
    """
    bad = (vdot.evaluate(points) + margin.evaluate(points) >= 0) & (
        np.sum(points[:, list(zidx)] ** 2, axis=1) > _Z_FLOOR
    )
    if not np.any(bad):
        return math.inf
    return float(np.min(vp.evaluate(points[bad])))


def inscribed_ball_radius(
    vz: Polynomial, rho: float, directions: npt.NDArray[np.float64] | None = None, seed: int = 0
) -> float:
    """Radius of the largest ball ``|z| <= R`` inside ``{V <= rho}`` (units of z).

    Exact (``sqrt(rho / lambda_max(P))``) for a positive definite quadratic form ``V = z^T P z``; otherwise
    the smallest first crossing of ``V = rho`` along ``directions`` (default: 500 seeded random rays per
    dimension and the coordinate axes), an upper bound on the true radius.
    """
    n = vz.nvars
    if vz.degree == 2 and vz.min_degree == 2:
        p = np.zeros((n, n))
        for m, c in vz.terms.items():
            i, j = [k for k, e in enumerate(m) for _ in range(e)]
            p[i, j] += float(c) / (1 if i == j else 2)
            if i != j:
                p[j, i] += float(c) / 2
        lam = np.linalg.eigvalsh(p)
        if lam[0] > 0:
            return math.sqrt(rho / float(lam[-1]))
    if directions is None:
        rng = np.random.default_rng(seed)
        u = np.vstack([rng.standard_normal((500 * n, n)), np.eye(n), -np.eye(n)])
        directions = u / np.linalg.norm(u, axis=1, keepdims=True)
    best = math.inf
    for u in directions:
        cr = np.zeros(max(vz.degree, 0) + 1)
        for m, coef in vz.terms.items():
            cr[sum(m)] += float(coef) * float(np.prod(u ** np.asarray(m)))
        cr[0] -= rho
        roots = np.roots(cr[::-1]) if np.any(cr[1:]) else np.zeros(0)
        real = roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots))].real
        pos = real[real > 0]
        if len(pos):
            best = min(best, float(pos.min()))
    return best
