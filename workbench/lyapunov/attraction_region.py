"""Regions of attraction: the largest certified sublevel set ``{V <= rho}`` inside ``{V' < 0} U {0}``.

Every "proved" verdict comes from a certificate validated by :mod:`workbench.lyapunov.certificate`, never
from a solver status.

Statements certified
--------------------
* ``method="bisection"`` (default): for a fixed ``rho``, ``-V' - eps |x|^2 - sigma (rho - V)`` SOS with
  ``sigma`` SOS proves ``V' <= -eps |x|^2`` on ``{V <= rho}``; the largest validated ``rho`` of a bisection
  (:func:`workbench.lyapunov.level_search.largest_certified_level`) is returned.
* ``method="multiplier"``: Drake's single SDP ``max rho: (x^T x)^d (V - rho) + lambda(x) V' SOS``
  (``lambda`` free), which shows that ``V' = 0, x != 0`` implies ``V >= rho``; it is turned into a proof
  only for quadratic positive definite ``V`` (connected sublevel sets) with a validated negative definite
  linearisation of ``V'``.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from workbench.core.tolerances import FALSIFIER_MIN_RADIUS_REL, LYAPUNOV_EPSILON, ROA_BISECTION_REL
from workbench.lyapunov.analysis_common import (
    SolveTimer,
    even_up,
    margin_polynomial,
    prepare_state,
    prepare_vector_field,
    scalar_polynomial,
)
from workbench.lyapunov.certificate import Certificate, validate, verified_positive_definite
from workbench.lyapunov.level_search import largest_certified_level
from workbench.lyapunov.polynomial import Polynomial, monomials_up_to
from workbench.lyapunov.results import RegionOfAttraction
from workbench.lyapunov.sos import BasisMethod, LinPoly, SOSProgram

__all__ = ["region_of_attraction"]


def _quadratic_form(vp: Polynomial) -> npt.NDArray[np.float64] | None:
    """``P`` with ``V = x^T P x`` if ``V`` is a quadratic form, else None (float64 rounding of exact P)."""
    if vp.is_zero() or vp.min_degree != 2 or vp.degree != 2:
        return None
    n = vp.nvars
    p = np.zeros((n, n))
    for m, c in vp.terms.items():
        idx = [i for i, k in enumerate(m) for _ in range(k)]
        i, j = idx
        if i == j:
            p[i, i] = float(c)
        else:
            p[i, j] = p[j, i] = float(c) / 2
    return p


def _verified_definite_quadratic(q: Polynomial, sign: int) -> bool:
    """Rigorously check that the quadratic form ``sign * q`` is positive definite (exact rational input)."""
    n = q.nvars
    exact: dict[tuple[int, int], Fraction] = {}
    for m, c in q.terms.items():
        idx = [i for i, k in enumerate(m) for _ in range(k)]
        i, j = idx
        if i == j:
            exact[(i, i)] = sign * c
        else:
            exact[(i, j)] = exact[(j, i)] = sign * c / 2
    mat = np.zeros((n, n))
    err2 = Fraction(0)
    for (i, j), c in exact.items():
        mat[i, j] = float(c)
        err2 += (Fraction(mat[i, j]) - c) ** 2
    tau = math.sqrt(float(err2)) * 2.0  # rounding of P to float64, generously bounded
    return verified_positive_definite(mat, tau)


def _sample_rho_upper(vp: Polynomial, vdot: Polynomial, n: int, radius: float, seed: int) -> float | None:
    """Smallest ``V`` at sampled states with ``V' >= 0`` (an upper bound on the true level), or None."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-radius, radius, size=(20000, n))
    pts = pts[np.sum(pts**2, axis=1) > (FALSIFIER_MIN_RADIUS_REL * radius) ** 2]
    bad = vdot.evaluate(pts) >= 0
    if not np.any(bad):
        return None
    return float(np.min(vp.evaluate(pts[bad])))


def region_of_attraction(
    f: Any,
    x: Any,
    V: Any,
    *,
    method: Literal["bisection", "multiplier"] = "bisection",
    epsilon: float = LYAPUNOV_EPSILON,
    multiplier_degree: int | None = None,
    rho_max: float | None = None,
    rel_tol: float = ROA_BISECTION_REL,
    sample_radius: float = 10.0,
    seed: int = 0,
    solver: str = "CLARABEL",
    basis_method: BasisMethod = "prune",
) -> RegionOfAttraction:
    """Largest certified level ``rho`` with ``{V <= rho}`` inside ``{V' < 0} U {0}`` (equilibrium at 0).

    Parameters
    ----------
    f : casadi.SX
        Vector field column, ``f(0) = 0``.
    x : casadi.SX
        State column of symbols.
    V : casadi.SX
        Scalar polynomial, positive definite.
    method : {"bisection", "multiplier"}
        See the module notes.
    epsilon : float
        Decrease margin of the bisection certificate (``V' <= -eps |x|^2`` on the level set).
    multiplier_degree : int, optional
        Degree of ``sigma`` (bisection) or ``lambda`` (multiplier); default matched to the degrees.
    rho_max : float, optional
        Upper end of the bisection; default from the falsifier's sampled upper bound, else by doubling.
    rel_tol : float
        Relative width at which the bisection stops.
    sample_radius : float
        Half-width of the box sampled for the upper bound ``rho_upper``.
    seed : int
        Seed of that sampling.
    solver : str
        cvxpy solver.
    basis_method : {"prune", "newton"}
        Gram basis reduction.

    Returns
    -------
    RegionOfAttraction
    """
    x = prepare_state(x)
    n = x.numel()
    fp = prepare_vector_field(f, x)
    vp = scalar_polynomial(V, x, "candidate V")
    origin = [Fraction(0)] * n
    if any(fi.evaluate_exact(origin) != 0 for fi in fp):
        raise ValueError("f(0) != 0: the origin is not an equilibrium")
    if vp.evaluate_exact(origin) != 0:
        raise ValueError("V(0) != 0")
    vdot = vp.lie_derivative(fp)
    timer = SolveTimer()
    rho_upper = _sample_rho_upper(vp, vdot, n, sample_radius, seed)
    pmat = _quadratic_form(vp)

    def ball(rho: float) -> float | None:
        if pmat is None or rho <= 0:
            return None
        lmax = float(np.linalg.eigvalsh(pmat)[-1])
        return math.sqrt(rho / lmax) * (1 - 1e-12) if lmax > 0 else None

    if method == "multiplier":
        return _roa_multiplier(
            vp, vdot, n, timer, multiplier_degree, rho_upper, pmat, ball, solver, basis_method
        )
    margin = margin_polynomial(n, epsilon, [0.0] * n)

    def attempt(rho: float) -> tuple[Certificate, bool]:
        prog = SOSProgram(n, basis_method)
        target = -vdot - margin
        dt = even_up(max(target.degree, vp.degree))
        ds = multiplier_degree if multiplier_degree is not None else max(dt - vp.degree, 2)
        sigma, _ = prog.new_sos_poly(monomials_up_to(n, max(ds, 2) // 2, 1), "sigma")
        expr = LinPoly.from_polynomial(target) - sigma.times(Polynomial.constant(n, Fraction(rho)) - vp)
        prog.add_sos(expr, "roa")
        prog.maximize_gram_margin(1.0)
        sol = prog.solve(solver=solver)
        timer.add(sol)
        cert = validate(prog, sol, f"V' <= -{epsilon:g}|x|^2 on {{V <= {rho!r}}}")
        claimed = sol.solved and sol.objective is not None and sol.objective >= 0
        return cert, claimed

    found: dict[float, Certificate] = {}
    raw = 0.0

    def proved_at(rho: float) -> bool:
        nonlocal raw
        cert, claimed = attempt(rho)
        if claimed:
            raw = max(raw, rho)
        if cert.proved:
            found[rho] = cert
        return cert.proved

    hi = rho_max if rho_max is not None else rho_upper
    search = largest_certified_level(proved_at, hi=hi, rel_tol=rel_tol)
    best_rho = search.level
    best_cert = found.get(best_rho)
    return _roa_result(best_rho, best_cert, raw, "no level validated", ball, rho_upper, "bisection", timer)


def _roa_result(
    best_rho: float,
    best_cert: Any,
    raw: float,
    why: str,
    ball: Any,
    rho_upper: float | None,
    method: str,
    timer: SolveTimer,
) -> RegionOfAttraction:
    """The result of a region search: the validated level if any, else the raw solver level, unproved."""
    validated = best_cert is not None
    return RegionOfAttraction(
        rho=best_rho if validated else raw,
        validated=validated,
        rho_solver=raw,
        status="proved" if validated else "numerical",
        reason="" if validated else why,
        ball_radius=ball(best_rho) if validated else None,
        rho_upper=rho_upper,
        certificate=best_cert,
        method=method,
        n_solves=timer.n,
        build_time_s=timer.build,
        solve_time_s=timer.solve,
    )


def _roa_multiplier(
    vp: Polynomial,
    vdot: Polynomial,
    n: int,
    timer: SolveTimer,
    multiplier_degree: int | None,
    rho_upper: float | None,
    pmat: npt.NDArray[np.float64] | None,
    ball: Any,
    solver: str,
    basis_method: BasisMethod,
) -> RegionOfAttraction:
    """Drake's formulation ``max rho : (x^T x)^d (V - rho) + lambda V' SOS`` with back-off validation."""
    dl = multiplier_degree if multiplier_degree is not None else vp.degree
    d = max(1, math.ceil((dl + vdot.degree - vp.degree) / 2))
    xx = Polynomial(n, {})
    for i in range(n):
        xx = xx + Polynomial.variable(n, i) ** 2
    xxd = xx**d
    lam_basis = monomials_up_to(n, dl)

    def build(rho: float | None) -> tuple[SOSProgram, Any]:
        prog = SOSProgram(n, basis_method)
        lam, _ = prog.new_free_poly(lam_basis, "lambda")
        expr = LinPoly.from_polynomial(xxd * vp) + lam.times(vdot)
        rho_block = None
        if rho is None:
            rho_block = prog.new_free(1, "rho")
            expr = expr - prog.scalar(rho_block).times(xxd)
            prog.set_objective("max", [(rho_block, [1.0])])
        else:
            expr = expr - LinPoly.from_polynomial(xxd * Fraction(rho))
        prog.add_sos(expr, "roa")
        return prog, rho_block

    prog, rho_block = build(None)
    sol = prog.solve(solver=solver)
    timer.add(sol)
    raw = float(sol.free_values[rho_block.start]) if sol.solved and rho_block is not None else 0.0
    reasons: list[str] = []
    if not sol.solved:
        reasons.append(f"solver status: {sol.status}")
    # The SOS identity alone implies the level-set statement only with connected sublevel sets and V' < 0
    # near the origin; both are checked rigorously for quadratic V.
    local_ok = pmat is not None and _verified_definite_quadratic(vp, 1)
    if not local_ok:
        reasons.append("multiplier method needs a quadratic positive definite V (use method='bisection')")
    lin_ok = vdot.min_degree >= 2 and _verified_definite_quadratic(vdot.homogeneous_part(2), -1)
    if not lin_ok:
        reasons.append("linearisation of V' is not verifiably negative definite")
    best_rho, best_cert = 0.0, None
    if raw > 0 and local_ok and lin_ok:
        first = validate(prog, sol, "Drake ROA identity at the solver's rho")
        if first.proved:
            best_rho, best_cert = raw, first
        else:
            reasons.append(f"raw rho {raw:.6g}: {first.reason}")
            for backoff in (1e-6, 1e-4, 1e-3, 1e-2, 3e-2, 0.1, 0.3):
                rho = raw * (1 - backoff)
                prog_b, _ = build(rho)
                prog_b.maximize_gram_margin(1.0)
                sol_b = prog_b.solve(solver=solver)
                timer.add(sol_b)
                cert = validate(prog_b, sol_b, f"Drake ROA identity at rho = {rho!r}")
                if cert.proved:
                    best_rho, best_cert = rho, cert
                    break
    why = "; ".join(reasons) or "no level validated"
    return _roa_result(best_rho, best_cert, raw, why, ball, rho_upper, "multiplier", timer)
