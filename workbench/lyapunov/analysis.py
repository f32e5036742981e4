"""Lyapunov analysis on CasADi expressions: candidate checks, regions of attraction, Lyapunov search.

Every "proved" verdict below comes from a certificate validated by :mod:`workbench.lyapunov.certificate`
(exact residuals and rigorous eigenvalue margins), never from a solver status. Certificates are for the
polynomial system with the float64 constants of the input taken exactly.

Statements certified
--------------------
* ``V`` positive definite on the domain ``D``: ``V - eps |x - x*|^2 - sum sigma_i g_i - sum lambda_j h_j``
  is SOS with SOS ``sigma_i``, hence ``V >= eps |x - x*|^2`` on ``D``.
* ``V'`` negative definite on ``D``: the same for ``-V' - eps |x - x*|^2`` (so ``V' < 0`` off ``x*``);
  negative semidefinite: ``-V'`` SOS on ``D`` (``V' <= 0``).
* Region of attraction (``method="bisection"``, default): for a fixed ``rho``,
  ``-V' - eps |x|^2 - sigma (rho - V)`` SOS with ``sigma`` SOS proves ``V' <= -eps |x|^2`` on
  ``{V <= rho}``; the largest validated ``rho`` of a bisection is returned. ``method="multiplier"`` is
  Drake's single SDP ``max rho: (x^T x)^d (V - rho) + lambda(x) V' SOS`` (``lambda`` free), which shows that
  ``V' = 0, x != 0`` implies ``V >= rho``; it is turned into a proof only for quadratic positive definite
  ``V`` (connected sublevel sets) with a validated negative definite linearisation of ``V'``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Literal

import casadi as ca
import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from workbench.core.tolerances import (
    FALSIFIER_MIN_RADIUS_REL,
    LYAPUNOV_EPSILON,
    ROA_BISECTION_REL,
)
from workbench.lyapunov.certificate import Certificate, validate, verified_positive_definite
from workbench.lyapunov.level_search import largest_certified_level
from workbench.lyapunov.polynomial import (
    Monomial,
    Polynomial,
    monomials_up_to,
    polynomial_from_sx,
    polynomials_from_sx,
)
from workbench.lyapunov.sos import BasisMethod, LinPoly, SOSProgram, SOSSolution

__all__ = [
    "CandidateCheck",
    "Counterexample",
    "Domain",
    "LyapunovSearch",
    "RegionOfAttraction",
    "Verdict",
    "check_candidate",
    "falsify",
    "find_lyapunov",
    "region_of_attraction",
]

log = logging.getLogger(__name__)

VerdictStatus = Literal["proved", "refuted", "numerical"]


# -- inputs ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Domain:
    """A basic semialgebraic set ``{x : g_i(x) >= 0, h_j(x) = 0}``.

    Parameters
    ----------
    inequalities : tuple of casadi.SX
        Scalar polynomial expressions ``g_i`` (``g_i(x) >= 0`` on the set).
    equalities : tuple of casadi.SX
        Scalar polynomial expressions ``h_j`` (``h_j(x) = 0``), e.g. ``e0^2 + e^T e - 1`` for a unit
        quaternion or ``s^2 + c^2 - 1`` after :func:`~workbench.lyapunov.polynomial.half_angle_substitution`.
    """

    inequalities: tuple[Any, ...] = ()
    equalities: tuple[Any, ...] = ()

    @classmethod
    def ball(cls, x: Any, radius: float, center: Sequence[float] | None = None) -> Domain:
        """The closed ball ``|x - center| <= radius`` (same units as ``x``)."""
        xc = ca.vec(x)
        c = ca.DM(np.zeros(xc.numel()) if center is None else np.asarray(center, dtype=float))
        return cls(inequalities=(radius**2 - ca.sumsqr(xc - c),))

    def polynomials(self, x: ca.SX) -> tuple[list[Polynomial], list[Polynomial]]:
        """Exact polynomials of the inequalities and equalities."""
        gs = [_scalar_poly(g, x, f"domain inequality {i}") for i, g in enumerate(self.inequalities)]
        hs = [_scalar_poly(h, x, f"domain equality {j}") for j, h in enumerate(self.equalities)]
        return gs, hs


def _scalar_poly(expr: Any, x: ca.SX, what: str) -> Polynomial:
    if isinstance(expr, int | float):
        expr = ca.SX(float(expr))
    if not isinstance(expr, ca.SX):
        raise ValueError(f"{what} must be a CasADi SX expression, got {type(expr).__name__}")
    if expr.numel() != 1:
        raise ValueError(f"{what} must be scalar, got shape {expr.shape}")
    try:
        return polynomial_from_sx(expr, x)
    except ValueError as err:
        raise ValueError(f"{what}: {err}") from err


def _prepare_x(x: Any) -> ca.SX:
    if not isinstance(x, ca.SX):
        raise ValueError(f"state x must be a CasADi SX column of symbols, got {type(x).__name__}")
    if x.size2() != 1:
        raise ValueError(f"state x must be a column (n x 1), got shape {x.shape}")
    if x.numel() == 0 or not all(x[i].is_symbolic() for i in range(x.numel())):
        raise ValueError("state x must consist of SX symbols (ca.SX.sym)")
    return x


def _prepare_f(f: Any, x: ca.SX) -> list[Polynomial]:
    if not isinstance(f, ca.SX):
        raise ValueError(f"vector field f must be a CasADi SX column, got {type(f).__name__}")
    if f.shape != x.shape:
        raise ValueError(f"vector field f has shape {f.shape}, state x has shape {x.shape}")
    try:
        return polynomials_from_sx(f, x)
    except ValueError as err:
        raise ValueError(f"vector field f: {err}") from err


def _vdot_sx(v: ca.SX, f: ca.SX, x: ca.SX) -> ca.SX:
    return ca.mtimes(ca.gradient(v, x).T, f)


def _margin_poly(n: int, eps: float, center: Sequence[float]) -> Polynomial:
    out = Polynomial(n, {})
    for i in range(n):
        d = Polynomial.variable(n, i) - Fraction(float(center[i]))
        out = out + d * d
    return out * Fraction(eps)


def _even_up(d: int) -> int:
    return d + (d % 2)


def _add_domain_sos(
    prog: SOSProgram,
    target: LinPoly,
    gs: Sequence[Polynomial],
    hs: Sequence[Polynomial],
    name: str,
    multiplier_degree: int | None,
) -> None:
    """Add ``target - sum sigma_i g_i - sum lambda_j h_j`` SOS (S-procedure on the domain).

    Degrees: ``D`` is the smallest even degree covering the target and ``deg g_i + 2``; ``sigma_i`` gets the
    largest even degree with ``deg(sigma_i g_i) <= D`` (so no top-degree term is forced to vanish) and
    ``lambda_j`` degree ``D - deg h_j``, unless ``multiplier_degree`` is given.
    """
    n = prog.nvars
    dtop = _even_up(max([max(target.degree, 0)] + [g.degree + 2 for g in gs] + [h.degree for h in hs]))
    expr = target
    for i, g in enumerate(gs):
        dg = multiplier_degree if multiplier_degree is not None else dtop - g.degree
        # sigma vanishes at the equilibrium (the origin here): the targets do, so a constant term in sigma
        # would force a singular Gram matrix.
        sigma, _ = prog.new_sos_poly(monomials_up_to(n, max(dg, 2) // 2, 1), f"sigma_{name}_{i}")
        expr = expr - sigma.times(g)
    for j, h in enumerate(hs):
        dh = multiplier_degree if multiplier_degree is not None else dtop - h.degree
        lam, _ = prog.new_free_poly(monomials_up_to(n, max(dh, 0)), f"lambda_{name}_{j}")
        expr = expr - lam.times(h)
    prog.add_sos(expr, name)


# -- results ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Counterexample:
    """A state at which a Lyapunov condition fails.

    Attributes
    ----------
    x : tuple of float
        The state (units of ``x``).
    V, Vdot : float
        ``V(x)`` and ``V'(x)`` (float64; the sign was decided exactly when ``exact``).
    kind : str
        ``"V_nonpositive"`` (``V(x) <= 0``), ``"Vdot_positive"`` (``V'(x) > 0``) or ``"Vdot_zero"``
        (``V'(x) = 0`` at ``x != x*``).
    exact : bool
        True if the sign of ``V``/``V'`` and domain membership were decided in exact arithmetic at the
        float coordinates (always False when the domain has equalities, which float points rarely meet).
    domain_violation : float
        Largest violation of the domain constraints (0 inside).
    """

    x: tuple[float, ...]
    V: float
    Vdot: float
    kind: str
    exact: bool
    domain_violation: float


@dataclass(frozen=True)
class Verdict:
    """Outcome of one condition: ``"proved"`` (validated certificate), ``"refuted"`` (counterexample) or
    ``"numerical"`` (neither; ``reason`` says why)."""

    status: VerdictStatus
    reason: str
    certificate: Certificate | None = None

    @property
    def proved(self) -> bool:
        """True iff a validated certificate exists."""
        return self.status == "proved"


@dataclass(frozen=True)
class CandidateCheck:
    """Result of :func:`check_candidate`.

    Attributes
    ----------
    V, Vdot : casadi.SX
        The candidate and its derivative along ``f`` (symbolic).
    positive_definite, derivative_negative_definite, derivative_negative_semidefinite : Verdict
        The three conditions on the domain.
    counterexamples : tuple of Counterexample
        States found by the falsifier.
    certificates : tuple of Certificate
        Every SOS attempt, validated or not.
    build_time_s, solve_time_s : float
        Total assembly and solve wall times of the SOS programs, s.
    """

    V: Any
    Vdot: Any
    positive_definite: Verdict
    derivative_negative_definite: Verdict
    derivative_negative_semidefinite: Verdict
    counterexamples: tuple[Counterexample, ...]
    certificates: tuple[Certificate, ...]
    build_time_s: float = 0.0
    solve_time_s: float = 0.0

    @property
    def status(self) -> VerdictStatus:
        """``"proved"`` if V is a validated strict Lyapunov function on the domain, ``"refuted"`` if a
        counterexample exists, else ``"numerical"``."""
        if self.positive_definite.proved and self.derivative_negative_definite.proved:
            return "proved"
        if "refuted" in (self.positive_definite.status, self.derivative_negative_definite.status):
            return "refuted"
        return "numerical"


@dataclass(frozen=True)
class RegionOfAttraction:
    """Result of :func:`region_of_attraction`.

    Attributes
    ----------
    rho : float
        The certified level if ``validated``; otherwise the solver's unvalidated value (or 0).
    validated : bool
        True iff ``{V <= rho}`` is certified (module notes) inside ``{V' < 0} U {0}``.
    rho_solver : float
        Largest level the solver claimed (unvalidated).
    status : str
        ``"proved"`` or ``"numerical"``.
    reason : str
        Why not validated, if so.
    ball_radius : float or None
        Radius of the largest ball about the origin inside ``{V <= rho}`` (quadratic ``V`` only).
    rho_upper : float or None
        Upper bound on the true level from the falsifier: ``V`` at a sampled state with ``V' >= 0``.
    certificate : Certificate or None
        The certificate of ``rho`` when validated.
    method : str
        ``"bisection"`` or ``"multiplier"``.
    n_solves : int
        Number of SDPs solved.
    build_time_s, solve_time_s : float
        Total assembly and solve wall times, s.
    """

    rho: float
    validated: bool
    rho_solver: float
    status: str
    reason: str
    ball_radius: float | None
    rho_upper: float | None
    certificate: Certificate | None
    method: str
    n_solves: int
    build_time_s: float
    solve_time_s: float


@dataclass(frozen=True)
class LyapunovSearch:
    """Result of :func:`find_lyapunov`.

    Attributes
    ----------
    status : {"proved", "no_certificate", "numerical"}
        ``"proved"``: the returned ``V`` is validated; ``"no_certificate"``: the solver found the SOS
        program at this degree infeasible (numerical evidence, not a proof that none exists);
        ``"numerical"``: a candidate was found but did not validate.
    verdict : str
        Human-readable verdict, e.g. ``"no certificate at degree 2"``.
    V : casadi.SX or None
        The Lyapunov function (rounded coefficients, exactly those validated).
    V_polynomial : Polynomial or None
        Its exact polynomial.
    certificates : tuple of Certificate
    reason : str
    build_time_s, solve_time_s : float
    """

    status: str
    verdict: str
    V: Any
    V_polynomial: Polynomial | None
    certificates: tuple[Certificate, ...]
    reason: str
    build_time_s: float
    solve_time_s: float


# -- falsifier ---------------------------------------------------------------------------------------------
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
    x = _prepare_x(x)
    n = x.numel()
    fp = _prepare_f(f, x)
    vp = _scalar_poly(V, x, "candidate V")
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
    cons: list[dict[str, Any]] = [
        {"type": "ineq", "fun": (lambda z, g=g: float(g.evaluate(z)))} for g in gs
    ] + [{"type": "eq", "fun": (lambda z, h=h: float(h.evaluate(z)))} for h in hs]

    def scaled(p: Polynomial, sign: float) -> Any:
        def fun(z: npt.NDArray[np.float64]) -> float:
            d2 = max(float(np.sum((z - center) ** 2)), rmin**2)
            return sign * float(p.evaluate(z)) / d2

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


# -- solving helpers ---------------------------------------------------------------------------------------
@dataclass
class _Timer:
    build: float = 0.0
    solve: float = 0.0
    n: int = 0
    log_: list[SOSSolution] = field(default_factory=list)

    def add(self, sol: SOSSolution) -> None:
        self.build += sol.assembly_time_s
        self.solve += sol.solve_time_s
        self.n += 1


def _solve_validate(
    prog: SOSProgram, timer: _Timer, description: str, solver: str, margin_cap: float | None = 1.0
) -> tuple[Certificate, float | None]:
    """Solve (maximising the common Gram margin ``t``) and validate; returns the certificate and ``t``.

    With the margin objective the SDP is always feasible; ``t < 0`` at the optimum is the solver's
    statement that no PSD Gram matrices exist (infeasibility of the SOS conditions).
    """
    if margin_cap is not None:
        prog.maximize_gram_margin(margin_cap)
    sol = prog.solve(solver=solver)
    timer.add(sol)
    cert = validate(prog, sol, description)
    t = sol.objective if (sol.solved and margin_cap is not None) else None
    if t is not None and not cert.proved:
        cert = dataclasses.replace(cert, reason=f"{cert.reason} (solver Gram margin {t:.3g})")
    return cert, t


def _certify_fixed(
    vp: Polynomial,
    fp: Sequence[Polynomial],
    gs: Sequence[Polynomial],
    hs: Sequence[Polynomial],
    epsilon: float,
    multiplier_degree: int | None,
    solver: str,
    basis_method: BasisMethod,
    timer: _Timer,
) -> tuple[Certificate, Certificate]:
    """Validated attempts at ``V >= eps|x|^2`` and ``V' <= -eps|x|^2`` on the domain (equilibrium at 0)."""
    n = vp.nvars
    margin = _margin_poly(n, epsilon, [0.0] * n)
    where = "on the domain" if (gs or hs) else "globally"
    prog = SOSProgram(n, basis_method)
    _add_domain_sos(prog, LinPoly.from_polynomial(vp - margin), gs, hs, "V_pd", multiplier_degree)
    c_pd, _ = _solve_validate(prog, timer, f"V >= {epsilon:g} |x - x*|^2 {where}", solver)
    prog = SOSProgram(n, basis_method)
    vdot = vp.lie_derivative(fp)
    _add_domain_sos(prog, LinPoly.from_polynomial(-vdot - margin), gs, hs, "Vdot_nd", multiplier_degree)
    c_nd, _ = _solve_validate(prog, timer, f"V' <= -{epsilon:g} |x - x*|^2 {where}", solver)
    return c_pd, c_nd


def _verdict_from(
    cert: Certificate, counter: Sequence[Counterexample], kinds: Sequence[str], what: str
) -> Verdict:
    if cert.proved:
        return Verdict("proved", "", cert)
    hits = [c for c in counter if c.kind in kinds]
    if hits:
        c = hits[0]
        return Verdict(
            "refuted",
            f"{what} fails at x = {np.array(c.x)} (V = {c.V:.6g}, V' = {c.Vdot:.6g}"
            + (", exact sign)" if c.exact else ", float)"),
            cert,
        )
    return Verdict(
        "numerical", f"{what}: no validated certificate ({cert.reason}) and no counterexample", cert
    )


# -- public API ----------------------------------------------------------------------------------------------
def check_candidate(
    V: Any,
    f: Any,
    x: Any,
    domain: Domain | None = None,
    *,
    equilibrium: Sequence[float] | None = None,
    epsilon: float = LYAPUNOV_EPSILON,
    multiplier_degree: int | None = None,
    seed: int = 0,
    n_samples: int = 2000,
    sample_radius: float | Sequence[float] = 1.0,
    solver: str = "CLARABEL",
    basis_method: BasisMethod = "prune",
) -> CandidateCheck:
    """Check a Lyapunov candidate by validated SOS certificates and by a falsifier.

    Parameters
    ----------
    V : casadi.SX
        Scalar polynomial candidate in ``x``.
    f : casadi.SX
        Vector field, same shape as ``x`` (``x' = f(x)``).
    x : casadi.SX
        State column of symbols.
    domain : Domain, optional
        Semialgebraic set on which the conditions are checked (default: everywhere).
    equilibrium : sequence of float, optional
        ``x*`` (default the origin).
    epsilon : float
        Definiteness margin: conditions are certified as ``V >= eps |x - x*|^2`` and
        ``V' <= -eps |x - x*|^2``.
    multiplier_degree : int, optional
        Degree of the S-procedure multipliers (default: matched to the target degree).
    seed, n_samples, sample_radius
        Falsifier settings (see :func:`falsify`).
    solver : str
        cvxpy solver (SCS is the fallback).
    basis_method : {"prune", "newton"}
        Gram basis reduction.

    Returns
    -------
    CandidateCheck

    Raises
    ------
    ValueError
        If ``V``, ``f``, ``x`` or the domain are badly shaped or not polynomial.
    """
    x = _prepare_x(x)
    n = x.numel()
    fp = _prepare_f(f, x)
    vp = _scalar_poly(V, x, "candidate V")
    dom = domain or Domain()
    gs, hs = dom.polynomials(x)
    center = [0.0] * n if equilibrium is None else [float(v) for v in equilibrium]
    if len(center) != n:
        raise ValueError(f"equilibrium has {len(center)} entries, state has {n}")
    vdot_sx = _vdot_sx(V, f, x)
    if any(c != 0.0 for c in center):
        # Work in y = x - x* so that multipliers can vanish at the equilibrium.
        vp, fp = vp.substitute_shift(center), [fi.substitute_shift(center) for fi in fp]
        gs, hs = [g.substitute_shift(center) for g in gs], [h.substitute_shift(center) for h in hs]
    vdot = vp.lie_derivative(fp)
    timer = _Timer()
    certs: list[Certificate] = []
    where = "on the domain" if (gs or hs) else "globally"

    c_pd, c_nd = _certify_fixed(vp, fp, gs, hs, epsilon, multiplier_degree, solver, basis_method, timer)
    certs.extend([c_pd, c_nd])

    c_nsd = c_nd
    if not c_nd.proved:
        prog = SOSProgram(n, basis_method)
        _add_domain_sos(prog, LinPoly.from_polynomial(-vdot), gs, hs, "Vdot_nsd", multiplier_degree)
        c_nsd, _ = _solve_validate(prog, timer, f"V' <= 0 {where}", solver)
        certs.append(c_nsd)

    counter = falsify(
        V, f, x, dom, equilibrium=center, seed=seed, n_samples=n_samples, sample_radius=sample_radius
    )
    for cert, name in ((c_pd, "V > 0"), (c_nd, "V' < 0")):
        if cert.proved and any(c.exact for c in counter if (c.kind == "V_nonpositive") == (name == "V > 0")):
            log.error("validated certificate for %s contradicted by an exact counterexample", name)
    pd = _verdict_from(c_pd, counter, ("V_nonpositive",), "V > 0")
    nd = _verdict_from(c_nd, counter, ("Vdot_positive", "Vdot_zero"), "V' < 0")
    nsd = _verdict_from(c_nsd, counter, ("Vdot_positive",), "V' <= 0")
    return CandidateCheck(
        V=V,
        Vdot=vdot_sx,
        positive_definite=pd,
        derivative_negative_definite=nd,
        derivative_negative_semidefinite=nsd,
        counterexamples=counter,
        certificates=tuple(certs),
        build_time_s=timer.build,
        solve_time_s=timer.solve,
    )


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
    x = _prepare_x(x)
    n = x.numel()
    fp = _prepare_f(f, x)
    vp = _scalar_poly(V, x, "candidate V")
    origin = [Fraction(0)] * n
    if any(fi.evaluate_exact(origin) != 0 for fi in fp):
        raise ValueError("f(0) != 0: the origin is not an equilibrium")
    if vp.evaluate_exact(origin) != 0:
        raise ValueError("V(0) != 0")
    vdot = vp.lie_derivative(fp)
    timer = _Timer()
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
    margin = _margin_poly(n, epsilon, [0.0] * n)

    def attempt(rho: float) -> tuple[Certificate, bool]:
        prog = SOSProgram(n, basis_method)
        target = -vdot - margin
        dt = _even_up(max(target.degree, vp.degree))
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
    timer: _Timer,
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
    timer: _Timer,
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


def find_lyapunov(
    f: Any,
    x: Any,
    degree: int,
    domain: Domain | None = None,
    *,
    epsilon: float = LYAPUNOV_EPSILON,
    multiplier_degree: int | None = None,
    solver: str = "CLARABEL",
    basis_method: BasisMethod = "prune",
) -> LyapunovSearch:
    """Search for a polynomial Lyapunov function of the given (even) degree, equilibrium at the origin.

    Finds ``V`` (no constant or linear terms) with ``V >= eps |x|^2`` and ``V' <= -eps |x|^2`` on the domain
    (global if ``domain`` is None), by one SOS program, validated.

    Parameters
    ----------
    f : casadi.SX
        Vector field column, ``f(0) = 0``.
    x : casadi.SX
        State column of symbols.
    degree : int
        Even degree of ``V`` (>= 2).
    domain : Domain, optional
        Local search on a semialgebraic set containing the origin.
    epsilon : float
        Definiteness margin.
    multiplier_degree : int, optional
        S-procedure multiplier degree.
    solver : str
        cvxpy solver.
    basis_method : {"prune", "newton"}
        Gram basis reduction.

    Returns
    -------
    LyapunovSearch
        Infeasibility is the verdict ``"no certificate at degree d"``, not an exception.
    """
    if not isinstance(degree, int) or degree < 2 or degree % 2:
        raise ValueError(f"degree must be an even integer >= 2, got {degree!r}")
    x = _prepare_x(x)
    n = x.numel()
    fp = _prepare_f(f, x)
    if any(fi.evaluate_exact([Fraction(0)] * n) != 0 for fi in fp):
        raise ValueError("f(0) != 0: the origin is not an equilibrium")
    dom = domain or Domain()
    gs, hs = dom.polynomials(x)
    timer = _Timer()
    prog = SOSProgram(n, basis_method)
    basis: list[Monomial] = monomials_up_to(n, degree, 2)
    v_lin, v_block = prog.new_free_poly(basis, "V")
    margin = _margin_poly(n, epsilon, [0.0] * n)
    _add_domain_sos(prog, v_lin - margin, gs, hs, "V_pd", multiplier_degree)
    _add_domain_sos(prog, -v_lin.lie_derivative(fp) - margin, gs, hs, "Vdot_nd", multiplier_degree)
    where = "on the domain" if (gs or hs) else "globally"
    # Plain feasibility: an interior-point solver then reports infeasibility directly.
    cert, _ = _solve_validate(prog, timer, f"V >= eps|x|^2 and V' <= -eps|x|^2 {where}", solver, None)
    status = cert.solver_status
    if status.startswith("infeasible"):
        return LyapunovSearch(
            status="no_certificate",
            verdict=f"no certificate at degree {degree}",
            V=None,
            V_polynomial=None,
            certificates=(cert,),
            reason=f"solver status: {status} (numerical infeasibility of the SOS conditions: evidence, not a "
            "proof that no Lyapunov function of this degree exists)",
            build_time_s=timer.build,
            solve_time_s=timer.solve,
        )
    if not status.startswith("optimal"):
        return LyapunovSearch(
            "numerical",
            f"solver failed at degree {degree}",
            None,
            None,
            (cert,),
            f"solver status: {status}",
            timer.build,
            timer.solve,
        )
    coeffs = cert.free_values[v_block.start : v_block.start + v_block.size]
    certs = [cert]
    vpoly = Polynomial(n, {m: Fraction(float(c)) for m, c in zip(basis, coeffs, strict=True)})

    def proved(v: Polynomial) -> LyapunovSearch:
        return LyapunovSearch(
            "proved",
            f"Lyapunov function of degree {degree} found and validated ({where})",
            v.to_sx(x),
            v,
            tuple(certs),
            "",
            timer.build,
            timer.solve,
        )

    if cert.proved:
        return proved(vpoly)
    # Degenerate feasible sets (coefficients forced to exactly zero) leave IPM noise in V. Shrink the
    # monomial basis of V to the coefficients that matter, re-solve with an interior (maximum Gram
    # margin) objective, and validate; Newton pruning then removes the structurally zero Gram directions.
    scale = float(np.max(np.abs(coeffs))) if len(coeffs) else 0.0
    for rel in (1e-6, 1e-4, 1e-3, 1e-2):
        sub = [m for m, c in zip(basis, coeffs, strict=True) if abs(c) > rel * scale]
        if not sub:
            break
        prog = SOSProgram(n, basis_method)
        v_lin, v_block = prog.new_free_poly(sub, "V")
        _add_domain_sos(prog, v_lin - margin, gs, hs, "V_pd", multiplier_degree)
        _add_domain_sos(prog, -v_lin.lie_derivative(fp) - margin, gs, hs, "Vdot_nd", multiplier_degree)
        c_sub, _ = _solve_validate(prog, timer, f"V >= eps|x|^2 and V' <= -eps|x|^2 {where}", solver)
        certs.append(c_sub)
        if not c_sub.solver_status.startswith("optimal"):
            continue
        vals = c_sub.exact_free_values[v_block.start : v_block.start + v_block.size]
        vpoly = Polynomial(n, dict(zip(sub, vals, strict=True)))
        if c_sub.proved:
            return proved(vpoly)
    v_sx = vpoly.to_sx(x)
    cert = certs[-1]
    return LyapunovSearch(
        "numerical",
        f"candidate of degree {degree} not validated",
        v_sx,
        vpoly,
        (cert,),
        cert.reason,
        timer.build,
        timer.solve,
    )
