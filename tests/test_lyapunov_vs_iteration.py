"""Tests of :func:`workbench.lyapunov.vs_iteration.enlarge_region` (the V-s iteration) on the reversed
Van der Pol oscillator, whose true region of attraction is the inside of the limit cycle."""

from __future__ import annotations

import dataclasses
from typing import Any

import casadi as ca
import numpy as np
import pytest
from lyapunov_reference.literature import van_der_pol_limit_cycle_area
from scipy.integrate import solve_ivp

import workbench.lyapunov.vs_iteration as vs
from workbench.core.errors import BadInputError
from workbench.lyapunov.vs_iteration import enlarge_region, first_crossing_levels

#: Area of the best certified ellipse on this problem (issue 13 target for a quadratic V).
BEST_ELLIPSE_AREA = 6.46


def _vdp() -> tuple[ca.SX, ca.SX]:
    x = ca.SX.sym("x", 2)
    return x, ca.vertcat(-x[1], x[0] + (x[0] ** 2 - 1) * x[1])


@pytest.fixture(scope="module")
def limit_cycle_area() -> float:
    return van_der_pol_limit_cycle_area()


def test_limit_cycle_area_is_the_published_value(limit_cycle_area: float) -> None:
    # Published: 13.72 (e.g. Topcu, Packard and Seiler 2008); here by integration and the shoelace formula.
    assert round(limit_cycle_area, 2) == 13.72


def _check_region(res: vs.RegionEnlargement, x: ca.SX, f: ca.SX, seed: int = 0) -> None:
    """Independent checks of a certified region: V' < 0 at sampled states in it, and trajectories from its
    boundary converge (reversed VdP, forward time)."""
    assert res.V_polynomial is not None
    v = res.V_polynomial
    vdot = v.lie_derivative([vs.scalar_polynomial(f[i], x, "f") for i in range(2)])
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-3, 3, size=(40_000, 2))
    inside = pts[(v.evaluate(pts) <= res.rho) & (np.sum(pts**2, axis=1) > 1e-6)]
    assert len(inside) > 1000
    assert np.all(vdot.evaluate(inside) < 0)
    # Boundary points (largest sampled V inside) converge to the origin.
    far = inside[np.argsort(v.evaluate(inside))[-5:]]
    rhs = ca.Function("f", [x], [f])
    for z0 in far:
        sol = solve_ivp(lambda _t, z: np.asarray(rhs(z)).reshape(-1), (0, 40), z0, rtol=1e-9, atol=1e-12)
        assert np.linalg.norm(sol.y[:, -1]) < 1e-3


def test_quadratic_search_reaches_the_best_ellipse(limit_cycle_area: float) -> None:
    x, f = _vdp()
    res = enlarge_region(f, x, 2, iterations=2)
    assert res.proved and res.V is not None
    assert all(c.proved for c in res.certificates) and len(res.certificates) == 2
    assert res.size is not None and res.size.method == "exact"
    assert BEST_ELLIPSE_AREA <= res.size.value < limit_cycle_area
    assert res.history[0].accepted and res.history[0].iteration == 0
    _check_region(res, x, f)


@pytest.mark.slow
def test_degree_4_reaches_60_percent_of_the_limit_cycle(limit_cycle_area: float) -> None:
    x, f = _vdp()
    res = enlarge_region(f, x, 4, iterations=4)
    assert res.proved and all(c.proved for c in res.certificates)
    assert res.size is not None and res.size.method == "monte_carlo"
    assert res.size.lower >= 0.6 * limit_cycle_area
    assert res.size.upper <= limit_cycle_area
    _check_region(res, x, f)


@pytest.mark.slow
def test_degree_6_reaches_80_percent_of_the_limit_cycle(limit_cycle_area: float) -> None:
    x, f = _vdp()
    res = enlarge_region(f, x, 6, iterations=6)
    assert res.proved and all(c.proved for c in res.certificates)
    assert res.size is not None
    assert res.size.lower >= 0.8 * limit_cycle_area
    assert res.size.upper <= limit_cycle_area
    _check_region(res, x, f)


def test_previous_region_shape_runs_and_validates() -> None:
    x, f = _vdp()
    res = enlarge_region(f, x, 2, shape="previous", iterations=2)
    assert res.proved and all(c.proved for c in res.certificates)
    assert res.size is not None and res.size.value >= res.history[0].size


def test_rejected_iterate_is_never_reported(monkeypatch: pytest.MonkeyPatch) -> None:
    x, f = _vdp()
    real = vs._pd_certificate
    calls = {"n": 0}

    def pd_then_fail(ctx: Any, vp: Any) -> Any:
        calls["n"] += 1
        cert = real(ctx, vp)
        return cert if calls["n"] == 1 else dataclasses.replace(cert, status="numerical", reason="forced")

    monkeypatch.setattr(vs, "_pd_certificate", pd_then_fail)
    res = enlarge_region(f, x, 4, iterations=3)
    assert res.proved
    assert [h.accepted for h in res.history] == [True, False]
    assert "rejected" in res.reason
    # The reported V is the accepted starting ellipse, not the rejected iterate.
    assert res.V_polynomial is not None and res.V_polynomial.degree == 2
    start = vs.linearised_lyapunov_function([vs.scalar_polynomial(f[i], x, "f") for i in range(2)])
    assert dict(res.V_polynomial.terms) == dict(start.terms)
    # The best iterate's level is refined upwards from its iteration level (never below it).
    assert res.rho >= res.history[0].rho


def test_solver_failure_is_reported_as_such(monkeypatch: pytest.MonkeyPatch) -> None:
    x, f = _vdp()
    monkeypatch.setattr(vs, "_v_step", lambda *a, **k: (None, 0.0, "V step: solver status solver_error"))
    res = enlarge_region(f, x, 4, iterations=3)
    assert "solver status solver_error" in res.reason
    assert res.proved and len(res.history) == 1


def test_no_validated_level_gives_numerical(monkeypatch: pytest.MonkeyPatch) -> None:
    x, f = _vdp()
    real = vs._level_attempt

    def never(*a: Any, **k: Any) -> Any:
        cert, _ = real(*a, **k)
        return dataclasses.replace(cert, status="numerical", reason="forced"), None

    monkeypatch.setattr(vs, "_level_attempt", never)
    res = enlarge_region(f, x, 2, iterations=1)
    assert not res.proved and res.V is None and res.size is None and res.rho == 0.0
    assert not res.history[0].accepted


def test_bad_inputs_are_refused() -> None:
    x, f = _vdp()
    with pytest.raises(BadInputError, match="even integer"):
        enlarge_region(f, x, 3)
    with pytest.raises(BadInputError, match="even integer"):
        enlarge_region(f, x, 40)
    with pytest.raises(BadInputError, match="not an equilibrium"):
        enlarge_region(f + 1, x, 2)
    with pytest.raises(BadInputError, match="not Hurwitz"):
        enlarge_region(-f, x, 2)
    with pytest.raises(BadInputError, match="shape"):
        enlarge_region(f, x, 2, shape=ca.sin(x[0]))


def test_first_crossing_levels_on_a_circle() -> None:
    # V = x^T x, boundary x1^2 + x2^2 - 4 (a circle): every ray meets it at V = 4.
    x = ca.SX.sym("x", 2)
    v = vs.scalar_polynomial(x[0] ** 2 + x[1] ** 2, x, "v")
    dirs = vs._directions(2, 0, 64)
    levels = first_crossing_levels(v, v - 4, dirs)
    assert np.allclose(levels, 4.0, rtol=1e-12)


def test_declared_odd_symmetry_gives_the_same_region() -> None:
    """Reversed Van der Pol is odd (``f(-x) = -f(x)``): searching among even ``V`` with block-diagonal
    programs reaches the same certified region as the full search (to the solver's accuracy)."""
    x, f = _vdp()
    plain = enlarge_region(f, x, 4, iterations=2)
    sym = enlarge_region(f, x, 4, iterations=2, symmetry=[(-1, -1)])
    assert plain.proved and sym.proved and all(c.proved for c in sym.certificates)
    assert sym.V_polynomial is not None and all(sum(m) % 2 == 0 for m in sym.V_polynomial.terms)
    assert plain.size is not None and sym.size is not None
    assert sym.size.value == pytest.approx(plain.size.value, rel=1e-2)
    _check_region(sym, x, f)


def test_a_symmetry_the_field_lacks_is_refused() -> None:
    x, f = _vdp()
    with pytest.raises(BadInputError, match=r"f\[0\] has the term with exponents \[0, 1\]"):
        enlarge_region(f, x, 2, symmetry=[(-1, 1)])
    with pytest.raises(BadInputError, match="V0 is not invariant"):
        enlarge_region(f, x, 2, V0=x[0] ** 2 + x[1] ** 2 + x[0] ** 3, symmetry=[(-1, -1)])
