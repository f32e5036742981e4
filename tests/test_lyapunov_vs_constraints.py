"""Tests of the V-s iteration on a constraint set (:func:`workbench.lyapunov.vs_iteration.enlarge_region` with
``equalities``, ``inequalities`` and ``v_states``; helpers in :mod:`workbench.lyapunov.vs_constraints`).

Reference problem with a known answer: ``x' = -x + p x^3`` with a parameter ``p`` (zero rate) on ``p^2 = 1``
and ``V`` in ``x`` only. For ``p = 1`` the region of attraction is ``|x| < 1``, for ``p = -1`` the whole line,
so one certificate for both covers exactly ``|x| < 1``: the level of ``V = x^2`` must approach 1 and never
reach it. The atlas's torque system (``J = lambda I``, unit sphere and hemisphere, ``V`` in ``(dm, de)``) is
the application: the V-s iteration must certify strictly more than the analytic ``V_a`` region.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt
import pytest
from scipy.integrate import solve_ivp

from workbench.core.errors import BadInputError
from workbench.estimation.torque_guarantee import PRINCIPAL_HALF_TURNS
from workbench.lyapunov.analysis_common import margin_polynomial, scalar_polynomial
from workbench.lyapunov.polynomial import Polynomial, monomials_up_to
from workbench.lyapunov.region_size import ellipsoid_volume
from workbench.lyapunov.vs_constraints import (
    constraint_points,
    embed_monomials,
    inscribed_ball_radius,
    parameter_states,
    resolve_v_states,
    restrict,
    sampled_level_bound,
    vanishing_monomials,
)
from workbench.lyapunov.vs_iteration import LEVEL_REL_TOL, _Context, _directions, enlarge_region
from workbench.studies.atlas import regional
from workbench.studies.atlas.numbers import TORQUE_AXIS

# -- the reference problem: x' = -x + p x^3 on p^2 = 1 -----------------------------------------------------


def _cubic() -> tuple[ca.SX, ca.SX]:
    xs = ca.SX.sym("x", 2)
    return xs, ca.vertcat(-xs[0] + xs[1] * xs[0] ** 3, 0)


def _cubic_sampler(rng: np.random.Generator, count: int) -> npt.NDArray[np.float64]:
    return np.column_stack([rng.uniform(-3, 3, count), rng.choice([-1.0, 1.0], count)])


def test_parameter_set_level_approaches_the_exact_one_and_never_exceeds_it() -> None:
    xs, f = _cubic()
    x, p = xs[0], xs[1]
    res = enlarge_region(
        f, xs, 2, V0=x**2, iterations=2, equalities=[p**2 - 1], v_states=x, sampler=_cubic_sampler
    )
    assert res.proved and len(res.certificates) == 2 and all(c.proved for c in res.certificates)
    assert res.v_states == (0,)
    assert res.V_polynomial is not None
    # V = a x^2 (in x only): the certified interval is |x| <= sqrt(rho / a); the exact one is |x| < 1.
    assert set(res.V_polynomial.terms) == {(2, 0)}
    half_width_sq = res.rho / float(res.V_polynomial.terms[(2, 0)])
    assert 1 - LEVEL_REL_TOL <= half_width_sq < 1
    assert res.size is not None and res.size.method == "exact"
    assert res.size.value == pytest.approx(2 * math.sqrt(half_width_sq), rel=1e-12)
    # Independent check: V' < 0 at sampled x != 0 of the set, for both values of p.
    xx = np.linspace(-1, 1, 2001) * math.sqrt(half_width_sq)
    xx = xx[xx != 0]
    for pv in (-1.0, 1.0):
        assert np.all(2 * xx * (-xx + pv * xx**3) < 0)


def test_without_the_equality_no_level_exists() -> None:
    # p unbounded: V' = -2x^2 + 2 p x^4 > 0 near any x != 0 for p large, so no level may be certified.
    xs, f = _cubic()
    res = enlarge_region(f, xs, 2, V0=xs[0] ** 2, iterations=1, v_states=[0], level_upper_hint=4.0)
    assert not res.proved and res.V is None and res.rho == 0.0
    assert not res.history[0].accepted


def test_constrained_input_errors() -> None:
    xs, f = _cubic()
    x, p = xs[0], xs[1]
    with pytest.raises(BadInputError, match="V0 is required"):
        enlarge_region(f, xs, 2, equalities=[p**2 - 1], v_states=[0])
    with pytest.raises(BadInputError, match="V0 depends on states outside v_states"):
        enlarge_region(f, xs, 2, V0=x**2 + p**2, equalities=[p**2 - 1], v_states=[0])
    with pytest.raises(BadInputError, match="shape depends on states outside v_states"):
        enlarge_region(f, xs, 2, V0=x**2, shape=x**2 + p**2, equalities=[p**2 - 1], v_states=[0])
    with pytest.raises(BadInputError, match="not a symbol of x"):
        enlarge_region(f, xs, 2, V0=x**2, v_states=ca.SX.sym("y"))
    with pytest.raises(BadInputError, match="repeats"):
        enlarge_region(f, xs, 2, V0=x**2, v_states=[0, 0])
    with pytest.raises(BadInputError, match="equality 0"):
        enlarge_region(f, xs, 2, V0=x**2, equalities=[ca.sin(p)], v_states=[0])
    with pytest.raises(BadInputError, match="shape"):
        enlarge_region(
            f, xs, 2, V0=x**2, equalities=[p**2 - 1], v_states=[0], sampler=lambda r, n: np.ones(n)
        )
    with pytest.raises(BadInputError, match="none of the sampler"):
        enlarge_region(
            f, xs, 2, V0=x**2, equalities=[p**2 - 1], v_states=[0], sampler=lambda r, n: np.zeros((n, 2))
        )
    with pytest.raises(BadInputError, match="level_guess"):
        enlarge_region(f, xs, 2, V0=x**2, v_states=[0], level_guess=0.0)


# -- helpers -------------------------------------------------------------------------------------------------


def test_restrict_and_embed_are_inverse() -> None:
    n, idx = 4, (0, 2)
    monos = monomials_up_to(2, 3, 1)
    full = embed_monomials(monos, idx, n)
    assert all(m[1] == 0 and m[3] == 0 for m in full)
    p = Polynomial(n, {m: Fraction(k + 1) for k, m in enumerate(full)})
    pz = restrict(p, idx)
    assert pz.nvars == 2 and dict(pz.terms) == {m: k + 1 for k, m in enumerate(monos)}
    with pytest.raises(ValueError, match="outside v_states"):
        restrict(p + Polynomial.variable(n, 1), idx)


def test_vanishing_monomials_and_parameters() -> None:
    # Without parameters: the usual bases vanishing at the origin.
    assert vanishing_monomials(3, 2, 1, ()) == monomials_up_to(3, 2, 1)
    # With parameter 1: every monomial has a factor among states 0 and 2.
    got = vanishing_monomials(3, 2, 0, (1,), 2)
    assert got and all(m[0] + m[2] >= 2 for m in got)
    assert (0, 2, 0) not in got and (1, 1, 1) not in got and (2, 0, 0) in got
    fp = [Polynomial.variable(3, 0), Polynomial(3, {}), Polynomial.variable(3, 1)]
    assert parameter_states(fp, (0,)) == (1,)
    assert parameter_states(fp, (0, 1)) == ()


def test_full_context_margin_is_unchanged() -> None:
    # With V in every state and no constraint the margin is exactly eps |x|^2 (the original programs).
    fp = [Polynomial.variable(3, i) * -1 for i in range(3)]
    ctx = _Context(3, fp, 1e-6, "CLARABEL", None, _directions(3, 0))  # type: ignore[arg-type]
    assert ctx.full and dict(ctx.margin.terms) == dict(margin_polynomial(3, 1e-6, [0.0] * 3).terms)
    zctx = _Context(3, fp, 1e-6, "CLARABEL", None, _directions(2, 0), zidx=(0, 2))  # type: ignore[arg-type]
    assert not zctx.full and set(zctx.margin.terms) == {(2, 0, 0), (0, 0, 2)}


def test_inscribed_ball_radius_quadratic_agrees_with_ray_scan() -> None:
    x = ca.SX.sym("x", 3)
    v = scalar_polynomial(2 * x[0] ** 2 + x[0] * x[1] + 3 * x[1] ** 2 + 0.5 * x[2] ** 2, x, "v")
    exact = inscribed_ball_radius(v, 1.5)
    lam = np.linalg.eigvalsh(np.array([[2, 0.5, 0], [0.5, 3, 0], [0, 0, 0.5]]))
    assert exact == pytest.approx(math.sqrt(1.5 / lam[-1]), rel=1e-12)
    # The ray scan (used for V that is not a quadratic form: V + 1e-12 x0^4 here) bounds it from above.
    v4 = v + Polynomial(3, {(4, 0, 0): Fraction(1e-12)})
    scan = inscribed_ball_radius(v4, 1.5, seed=1)
    assert exact <= scan <= exact * (1 + 1e-2)


def test_sampled_level_bound_and_constraint_points() -> None:
    # x' = -x + x^3 on the line (n = 1 with a dummy p = 1): V = x^2, V' >= -eps x^2 first at |x| ~ 1.
    xs = ca.SX.sym("x", 2)
    fp = [scalar_polynomial(-xs[0] + xs[0] ** 3, xs, "f"), Polynomial(2, {})]
    hs = [scalar_polynomial(xs[1] - 1, xs, "h")]
    pts = constraint_points(
        lambda rng, n: np.column_stack(
            [rng.uniform(-2, 2, n), np.where(rng.uniform(size=n) < 0.5, 1.0, 7.0)]
        ),
        2,
        [],
        hs,
        seed=0,
    )
    assert np.all(pts[:, 1] == 1.0) and 0 < len(pts)
    vp = scalar_polynomial(xs[0] ** 2, xs, "V")
    margin = Polynomial(2, {(2, 0): Fraction(1e-6)})
    bound = sampled_level_bound(vp, vp.lie_derivative(fp), margin, pts, (0,))
    assert 1.0 <= bound <= 1.01
    assert resolve_v_states(xs[0], xs) == (0,) and resolve_v_states(None, xs) == (0, 1)


# -- the atlas torque system: J = lambda I, zeta = 0.5625, sigma = 0.3  --------------------------------------
_KP, _KV, _SIGMA = 0.16, 0.45, 0.3
_ZIDX = (0, 1, 2, 4, 5, 6)


def _quadratic_matrix(vz: Polynomial) -> npt.NDArray[np.float64]:
    n = vz.nvars
    pm = np.zeros((n, n))
    for m, c in vz.terms.items():
        i, j = [k for k, e in enumerate(m) for _ in range(e)]
        pm[i, j] = pm[j, i] = float(c) if i == j else float(c) / 2
    return pm


def _hemisphere_cap(sigma: float) -> Callable[[Polynomial], float]:
    """Largest level of a quadratic ``V(z)`` whose set keeps ``|e| < 1`` (regional._max_e_norm): the set then
    never meets ``e0 = 0``, so its hemisphere part is forward invariant."""

    def cap(vp: Polynomial) -> float:
        pinv = np.linalg.inv(_quadratic_matrix(restrict(vp, _ZIDX)))
        return ((1 - sigma) / (1 + 1e-6)) ** 2 / float(np.linalg.eigvalsh(pinv[3:6, 3:6])[-1])

    return cap


def _hemisphere_sampler(sigma: float) -> Callable[[np.random.Generator, int], npt.NDArray[np.float64]]:
    c = math.sqrt(1 - sigma**2)

    def sample(rng: np.random.Generator, count: int) -> npt.NDArray[np.float64]:
        q = rng.standard_normal((count, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        q *= np.where(q[:, :1] < 0, -1.0, 1.0)
        dm = rng.standard_normal((count, 3)) * rng.uniform(0, 1, (count, 1)) ** 2
        return np.column_stack([dm, q[:, 0] - c, q[:, 1:] - sigma * TORQUE_AXIS])

    return sample


def _converges_from_boundary(
    x: ca.SX, f: ca.SX, pm: npt.NDArray[np.float64], rho: float, sigma: float
) -> None:
    """Simulation evidence: trajectories from points of the set's boundary on the hemisphere reach z ~ 0."""
    c = math.sqrt(1 - sigma**2)
    rhs = ca.Function("f", [x], [f])
    rng = np.random.default_rng(5)
    chol = np.linalg.cholesky(pm)
    for _ in range(6):
        u = rng.standard_normal(6)
        zz = np.linalg.solve(chol.T, u / np.linalg.norm(u)) * math.sqrt(rho) * (1 - 1e-9)
        e = sigma * TORQUE_AXIS + zz[3:]
        e0 = math.sqrt(c**2 + sigma**2 - float(e @ e))
        x0 = np.concatenate([zz[:3], [e0 - c], zz[3:]])
        sol = solve_ivp(lambda _t, s: np.asarray(rhs(s)).reshape(-1), (0, 200), x0, rtol=1e-9, atol=1e-12)
        assert np.linalg.norm(sol.y[_ZIDX, -1]) < 1e-3


@pytest.mark.slow
def test_torque_system_region_grows_beyond_the_analytic_one() -> None:
    r = _KP / _KV**2
    x, f, h, g, z = regional._shifted_polynomial_system(r, _SIGMA)
    q = regional.analytic_lyapunov_matrix()
    rho_a = regional.analytic_roa_level(r, _SIGMA)
    assert rho_a is not None
    kw: dict[str, Any] = {
        "V0": ca.mtimes([z.T, ca.DM(q), z]),
        "equalities": [h],
        "inequalities": [g],
        "v_states": z,
        "epsilon": 1e-6 * min(1.0, r),
        "sampler": _hemisphere_sampler(_SIGMA),
        "level_upper_hint": _hemisphere_cap(_SIGMA),
        "level_guess": rho_a,
    }
    # the half-turn about the torque axis: block-diagonal programs, the same search (checked exactly)
    res = enlarge_region(f, x, 2, iterations=2, symmetry=[regional.AXIS_HALF_TURN], **kw)
    assert res.proved and all(c.proved for c in res.certificates) and res.v_states == _ZIDX
    assert res.V_polynomial is not None and res.size is not None and res.size.method == "exact"
    vz = restrict(res.V_polynomial, _ZIDX)
    pm = _quadratic_matrix(vz)
    ball_before = math.sqrt(rho_a / float(np.linalg.eigvalsh(q)[-1]))
    vol_before = ellipsoid_volume(q, rho_a)
    ball_after = inscribed_ball_radius(vz, res.rho)
    # Strictly larger than the analytic region and than V_a's own SOS level (iterate 0).
    assert ball_after > ball_before and res.size.value > vol_before
    assert res.size.value > res.history[0].size
    # The set keeps |e| < 1 (inside the open hemisphere), so the certificate is a region of attraction.
    assert regional._max_e_norm(pm, res.rho, _SIGMA) < 1.0
    _converges_from_boundary(x, f, pm, res.rho, _SIGMA)


@pytest.mark.slow
def test_one_certificate_for_every_torque_direction() -> None:
    # The direction p (|p| = sigma) as 3 parameter states (zero rate): m = p + dm, e = p + de; V in (dm, de).
    r = _KP / _KV**2
    c = math.sqrt(1 - _SIGMA**2)
    x = ca.SX.sym("x", 10)
    dm, x3, de, p = x[0:3], x[3], x[4:7], x[7:10]
    u = dm - de
    f = ca.vertcat(-r * de, -ca.dot(p + de, u), (c + x3) * u + ca.cross(p + de, u), ca.SX.zeros(3))
    sphere = 2 * c * x3 + x3**2 + 2 * ca.dot(p, de) + ca.sumsqr(de)  # |q|^2 = c^2 + |p|^2
    z = ca.vertcat(dm, de)
    q = regional.analytic_lyapunov_matrix()
    rho_a = regional.analytic_roa_level(r, _SIGMA)
    assert rho_a is not None
    fixed = _hemisphere_sampler(_SIGMA)

    def sample(rng: np.random.Generator, count: int) -> npt.NDArray[np.float64]:
        # A rotation of the fixed-axis sample: the axis n goes to p / sigma (Rodrigues, random direction).
        pts = fixed(rng, count)
        pp = rng.standard_normal((count, 3))
        pp *= _SIGMA / np.linalg.norm(pp, axis=1, keepdims=True)
        out = np.empty((count, 10))
        for k in range(count):
            rot = _rotation_taking(TORQUE_AXIS, pp[k] / _SIGMA)
            out[k] = np.concatenate([rot @ pts[k, 0:3], pts[k, 3:4], rot @ pts[k, 4:7], pp[k]])
        return out

    res = enlarge_region(
        f,
        x,
        2,
        V0=ca.mtimes([z.T, ca.DM(q), z]),
        iterations=1,
        equalities=[sphere, ca.sumsqr(p) - _SIGMA**2],
        inequalities=[c + x3],
        v_states=z,
        epsilon=1e-6 * min(1.0, r),
        sampler=sample,
        level_upper_hint=_hemisphere_cap(_SIGMA),
        level_guess=rho_a,
        symmetry=PRINCIPAL_HALF_TURNS,  # J = I: every half-turn about a coordinate axis
    )
    assert res.proved and all(cert.proved for cert in res.certificates) and res.v_states == _ZIDX
    assert res.V_polynomial is not None and res.size is not None
    assert res.size.value > ellipsoid_volume(q, rho_a) and res.size.value > res.history[0].size
    pm = _quadratic_matrix(restrict(res.V_polynomial, _ZIDX))
    assert regional._max_e_norm(pm, res.rho, _SIGMA) < 1.0


def _rotation_taking(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """A rotation matrix with ``R a = b`` (unit vectors, ``b != -a``)."""
    v = np.cross(a, b)
    cth = float(a @ b)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + cth)
