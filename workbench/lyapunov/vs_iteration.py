"""Enlarging a certified region of attraction by searching ``V``: the V-s iteration.

The alternation of Jarvis-Wloszek (2003, PhD thesis, UC Berkeley, ch. 4) and Topcu, Packard and Seiler
(2008, "Local stability analysis using simulations and sum-of-squares programming", Automatica 44), for
``x' = f(x)`` with an equilibrium at the origin and a shape function ``p`` (default ``x^T x``):

1. **level step** (``V`` fixed): the largest ``gamma`` with ``-(V' + eps |x|^2) - s1 (gamma - V)`` SOS,
   ``s1`` SOS, and ``V - eps |x|^2`` SOS. This is the validated statement of every iterate: ``V > 0`` away
   from the origin and ``V' <= -eps |x|^2 < 0`` on ``{V <= gamma} \\ {0}``, so the (compact) set
   ``{V <= gamma}`` lies in the region of attraction. Each attempted ``gamma`` is one SDP validated by
   :func:`workbench.lyapunov.certificate.validate`; the level is the largest validated one (bracketing
   and bisection to :data:`LEVEL_REL_TOL`). An iterate with no validated level is rejected.
2. **shape step** (``V``, ``gamma`` fixed): the largest ``beta`` with ``{p <= beta}`` inside
   ``{V <= gamma}``, from root scans along rays, and a multiplier ``s2`` SOS with
   ``gamma - V - s2 (beta - p)`` SOS at (slightly below) that ``beta``.
3. **V step** (``s1``, ``s2`` fixed, ``V`` normalised to level 1): maximise ``beta`` over ``V`` (degree
   ``degree``, no constant or linear terms) subject to ``V - eps |x|^2``, ``-(V' + eps |x|^2 / gamma) -
   s1 (1 - V)`` and ``1 - V - (s2 / gamma) (beta - p)`` SOS: all linear in ``(V, beta)``. The previous
   ``V / gamma`` is feasible, so in exact arithmetic ``beta`` never decreases.

The new ``V`` goes back to step 1, whose validated certificate alone decides whether it is accepted. The
result holds the best accepted iterate (largest certified area or volume, :mod:`region_size`), its
certificates, and the whole history (rejected iterates included, marked as such and never reported as
the region).

Shape ``"previous"`` uses ``p = V_k / gamma_k`` (the last accepted region), so each step asks for a region
containing the largest possible multiple of the previous one, which grows the region in every direction.

Constraint sets (``equalities`` ``h_i = 0``, ``inequalities`` ``g_j >= 0``, ``v_states`` ``z``): ``V``,
``p`` and the margin ``eps |z|^2`` depend on ``z`` only; the level conditions of steps 1 and 3 become
S-procedure conditions on ``K = {h = 0, g >= 0}`` (:func:`~workbench.lyapunov.vs_constraints.
add_constrained_sos`: free multipliers of ``h_i``, SOS multipliers of ``g_j``, in the V step as free
decisions beside ``V``, which they enter linearly, while ``s1`` stays fixed); the shape step, its ray scans
and the region's size are in ``z`` space. The ray-scan bound of step 1 is replaced there by the sampled
bound of :func:`~workbench.lyapunov.vs_constraints.sampled_level_bound` (from the caller's ``sampler``)
and ``level_upper_hint``. Zero-rate states outside ``z`` are parameters (one certificate for all their
values in ``K``): the multipliers vanish on the equilibrium set ``{y = 0}`` of the other states.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from scipy.linalg import solve_continuous_lyapunov

from workbench.core.errors import BadInputError
from workbench.lyapunov.analysis_common import (
    SolveTimer,
    even_up,
    margin_polynomial,
    prepare_state,
    prepare_vector_field,
    scalar_polynomial,
)
from workbench.lyapunov.certificate import Certificate, validate
from workbench.lyapunov.polynomial import Monomial, Polynomial, monomials_up_to
from workbench.lyapunov.region_size import RegionSize, sublevel_size
from workbench.lyapunov.sign_symmetry import SignSymmetry, checked_symmetry
from workbench.lyapunov.sos import LinPoly, SOSProgram
from workbench.lyapunov.vs_constraints import (
    Sampler,
    add_constrained_sos,
    constraint_points,
    embed_monomials,
    parameter_states,
    resolve_v_states,
    restrict,
    sampled_level_bound,
    vanishing_monomials,
)

__all__ = [
    "LEVEL_REL_TOL",
    "VS_EPSILON",
    "VS_MAX_DEGREE",
    "RegionEnlargement",
    "VSIterate",
    "enlarge_region",
    "first_crossing_levels",
    "linearised_lyapunov_function",
]

log = logging.getLogger(__name__)

#: Definiteness margin ``eps`` of ``V >= eps |x|^2`` and ``V' <= -eps |x|^2`` (units of V per |x|^2).
VS_EPSILON = 1e-6
#: Relative width at which the level step's bisection stops for the reported (best) iterate.
LEVEL_REL_TOL = 1e-3
#: The same during the iteration (the best iterate is then refined to LEVEL_REL_TOL).
ITERATE_LEVEL_REL_TOL = 1e-2
#: Relative improvement of the certified size below which the iteration stops (after two such steps).
STALL_REL = 1e-3
#: Number of consecutive stalled iterates that stop the iteration.
STALL_COUNT = 2
#: Relative back-off of ``beta`` from the V step's optimum before the interior (maximum Gram margin)
#: re-solve, so the new ``V`` is not on the boundary of the feasible set and its certificate validates.
V_STEP_BACKOFF = 1e-3
#: Default degree of the level multiplier ``s1`` for ``V`` of degree >= 4. Measured on the reversed Van der
#: Pol (degree 6 V): ``s1`` of degree 2 locks the iteration at the starting ellipse, degree 6 stalls at a
#: smaller region, degree 4 reaches 94 % of the limit cycle's area.
VS_MULTIPLIER_DEGREE = 4
#: Largest degree of ``V`` accepted (the SDP grows quickly with it).
VS_MAX_DEGREE = 12
#: Back-offs of ``beta`` (relative) tried when the shape multiplier is infeasible at the ray-scan value.
_BETA_BACKOFF = (1e-3, 1e-2, 5e-2, 0.2, 0.5)
#: Samples of the per-iterate size estimate (the final size uses region_size's default).
_HISTORY_SAMPLES = 60_000
#: Rays of the scans (2-D: evenly spaced; otherwise this many random directions per state).
_N_RAYS = 720

Shape = Literal["previous"]


@dataclass(frozen=True)
class VSIterate:
    """One iterate of the alternation.

    Attributes
    ----------
    iteration : int
        0 for the starting ``V0``.
    accepted : bool
        True iff its level certificate validated.
    rho : float
        Validated level (0.0 if rejected).
    beta : float
        Shape level ``{p <= beta}`` inside ``{V <= rho}`` (ray scan; 0.0 if rejected).
    size : float
        Area or volume estimate of ``{V <= rho}`` (0.0 if rejected).
    reason : str
        Why rejected, or what stopped the iteration at this point.
    time_s : float
        Wall time of this iterate, s.
    """

    iteration: int
    accepted: bool
    rho: float
    beta: float
    size: float
    reason: str
    time_s: float


@dataclass(frozen=True)
class RegionEnlargement:
    """Result of :func:`enlarge_region`.

    Attributes
    ----------
    status : {"proved", "numerical"}
        ``"proved"`` iff some iterate validated: then ``{V <= rho}`` is a certified subset of the region
        of attraction (``V >= eps |x|^2`` and ``V' <= -eps |x|^2`` on it).
    V : casadi.SX or None
        Best accepted ``V`` (exactly the validated coefficients).
    V_polynomial : Polynomial or None
        Its exact polynomial.
    rho : float
        Its validated level (0.0 if none).
    beta : float
        Shape level of the best iterate (ray scan; informational).
    size : RegionSize or None
        Area / volume of ``{V <= rho}`` (exact for quadratic ``V``, else Monte Carlo with interval).
    certificates : tuple of Certificate
        The validated certificates of the best iterate: ``V - eps|x|^2`` SOS and the level certificate.
    history : tuple of VSIterate
        Every iterate, accepted or not.
    reason : str
        Why not proved, or why the iteration stopped.
    degree : int
        Degree of ``V``.
    n_solves : int
        SDPs solved.
    build_time_s, solve_time_s, wall_time_s : float
        Summed assembly and solve times, and the total wall time, s.
    v_states : tuple of int
        Indices of the states ``z`` that ``V`` depends on (``size`` and ``beta`` are in ``z`` space).
    """

    status: str
    V: Any
    V_polynomial: Polynomial | None
    rho: float
    beta: float
    size: RegionSize | None
    certificates: tuple[Certificate, ...]
    history: tuple[VSIterate, ...]
    reason: str
    degree: int
    n_solves: int
    build_time_s: float
    solve_time_s: float
    wall_time_s: float
    v_states: tuple[int, ...] = ()

    @property
    def proved(self) -> bool:
        """True iff the reported region is certified."""
        return self.status == "proved"


# -- ray scans -------------------------------------------------------------------------------------------
def _directions(n: int, seed: int, n_rays: int = _N_RAYS) -> npt.NDArray[np.float64]:
    if n == 1:
        return np.array([[1.0], [-1.0]])
    if n == 2:
        t = np.linspace(0.0, 2 * np.pi, n_rays, endpoint=False)
        return np.column_stack([np.cos(t), np.sin(t)])
    rng = np.random.default_rng(seed)
    u = np.vstack([rng.standard_normal((n_rays * n, n)), np.eye(n), -np.eye(n)])
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _along_ray(p: Polynomial, u: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Coefficients ``c[k]`` of ``p(r u) = sum_k c[k] r^k``."""
    c = np.zeros(max(p.degree, 0) + 1)
    for m, coef in p.terms.items():
        c[sum(m)] += float(coef) * float(np.prod(u ** np.asarray(m)))
    return c


def _positive_roots(c: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Real positive roots of ``sum_k c[k] r^k`` (sorted)."""
    nz = np.flatnonzero(np.abs(c) > 0)
    if len(nz) == 0:
        return np.zeros(0)
    c = c[: nz[-1] + 1]
    low = nz[0]
    c = c[low:]
    if len(c) <= 1:
        return np.zeros(0)
    roots = np.roots(c[::-1])
    real = roots[np.abs(roots.imag) <= 1e-7 * np.maximum(1.0, np.abs(roots))].real
    return np.sort(real[real > 0])


def first_crossing_levels(
    value: Polynomial, boundary: Polynomial, directions: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """For each ray ``u``: ``value(r u)`` at the first ``r > 0`` where ``boundary(r u) = 0`` changes sign
    (``inf`` if it never vanishes there).

    With ``boundary = V'`` and ``value = V`` the minimum over rays is an upper bound on the largest level
    of ``V`` inside ``{V' < 0}``; with ``boundary = V - gamma`` and ``value = p`` it is the shape level.
    """
    out = np.full(len(directions), np.inf)
    for k, u in enumerate(directions):
        cb = _along_ray(boundary, u)
        roots = _positive_roots(cb)
        if len(roots):
            out[k] = float(np.polynomial.polynomial.polyval(roots[0], _along_ray(value, u)))
    return out


# -- the three steps -------------------------------------------------------------------------------------
@dataclass
class _Context:
    """The problem: ``x' = f(x)`` on ``{h = 0, g >= 0}``, ``V`` in the states ``zidx`` (all by default)."""

    n: int
    fp: list[Polynomial]
    eps: float
    solver: str
    timer: SolveTimer
    dirs: npt.NDArray[np.float64]  # ray directions in z space
    zidx: tuple[int, ...] = ()
    gs: list[Polynomial] = field(default_factory=list)
    hs: list[Polynomial] = field(default_factory=list)
    cdeg: int | None = None  # degree of the constraint multipliers (None: matched to the degrees)
    params: tuple[int, ...] = ()  # zero-rate states outside z (vs_constraints: parameters)
    points: npt.NDArray[np.float64] | None = None  # sampled points of the constraint set
    hint: float | Callable[[Polynomial], float] | None = None
    symmetry: SignSymmetry | None = None  # sign symmetries of f, V and K (checked by enlarge_region)
    margin: Polynomial = field(init=False)

    def __post_init__(self) -> None:
        if not self.zidx:
            self.zidx = tuple(range(self.n))
        full = margin_polynomial(self.n, self.eps, [0.0] * self.n)
        # eps |z|^2: the terms of eps |x|^2 in the states of V (exactly eps |x|^2 when z = x).
        self.margin = Polynomial(
            self.n, {m: c for m, c in full.terms.items() if any(m[i] for i in self.zidx)}
        )

    @property
    def full(self) -> bool:
        """True for the original setting: R^n, V in every state."""
        return len(self.zidx) == self.n and not self.gs and not self.hs

    @property
    def zname(self) -> str:
        return "x" if len(self.zidx) == self.n else "z"

    def z_monomials(self, max_degree: int, min_degree: int) -> list[Monomial]:
        """The monomials of ``z`` between the degrees, as exponent tuples of ``x``."""
        return embed_monomials(monomials_up_to(len(self.zidx), max_degree, min_degree), self.zidx, self.n)

    def in_z(self, p: Polynomial) -> Polynomial:
        """``p`` (a function of ``z`` only) in the variables ``z`` (ray scans and sizes)."""
        return restrict(p, self.zidx)

    def add_decrease(self, prog: SOSProgram, target: LinPoly) -> None:
        """``target`` SOS on R^n, or (S-procedure) ``target >= 0`` on the constraint set."""
        add_constrained_sos(prog, target, self.gs, self.hs, "level", self.cdeg, self.params)


def _pd_certificate(ctx: _Context, vp: Polynomial) -> Certificate:
    """Validated ``V - eps |z|^2`` SOS (``z = x`` unless ``v_states``)."""
    prog = SOSProgram(ctx.n, symmetry=ctx.symmetry)
    prog.add_sos(LinPoly.from_polynomial(vp - ctx.margin), "V_pd")
    prog.maximize_gram_margin(1.0)
    sol = prog.solve(solver=ctx.solver)
    ctx.timer.add(sol)
    return validate(prog, sol, f"V >= {ctx.eps:g} |{ctx.zname}|^2")


def _level_attempt(
    ctx: _Context, vp: Polynomial, vdot: Polynomial, gamma: float, s1_basis: list[Monomial]
) -> tuple[Certificate, Polynomial | None]:
    """Level certificate at ``gamma``; returns it and the multiplier ``s1`` (float Gram, taken exactly)."""
    prog = SOSProgram(ctx.n, symmetry=ctx.symmetry)
    s1 = prog.sos_multiplier(s1_basis, "s1")
    g = Polynomial.constant(ctx.n, Fraction(gamma))
    expr = LinPoly.from_polynomial(-vdot - ctx.margin) - s1.times(g - vp)
    ctx.add_decrease(prog, expr)
    prog.maximize_gram_margin(1.0)
    sol = prog.solve(solver=ctx.solver)
    ctx.timer.add(sol)
    where = "" if not (ctx.gs or ctx.hs) else " cap {h = 0, g >= 0}"
    cert = validate(prog, sol, f"V' <= -{ctx.eps:g}|{ctx.zname}|^2 on {{V <= {gamma!r}}}{where}")
    s1p = None
    if cert.proved:
        s1p = s1.evaluate(cert.free_values, cert.gram_values)
    return cert, s1p


def _level_step(
    ctx: _Context,
    vp: Polynomial,
    guess: float,
    s1_basis: list[Monomial],
    rel_tol: float = LEVEL_REL_TOL,
    known: float = 0.0,
    upper_hint: float = math.inf,
) -> tuple[float, Certificate | None, Polynomial | None, str]:
    """Largest validated ``gamma`` (0.0 if none), its certificate and ``s1``, and the last failure's
    reason (solver status or failed check). The bisection's upper end is the ray-scan bound on R^n, or on
    a constraint set (or with ``V`` in some states only) the sampled bound and the caller's hint."""
    vdot = vp.lie_derivative(ctx.fp)
    if ctx.full:
        upper = float(np.min(first_crossing_levels(vp, vdot, ctx.dirs)))
    else:
        upper = math.inf
        if ctx.points is not None:
            upper = sampled_level_bound(vp, vdot, ctx.margin, ctx.points, ctx.zidx)
        if ctx.hint is not None:
            upper = min(upper, float(ctx.hint(vp) if callable(ctx.hint) else ctx.hint))
    best: tuple[float, Certificate | None, Polynomial | None] = (0.0, None, None)
    last = ""

    def attempt(g: float) -> bool:
        nonlocal best, last
        cert, s1 = _level_attempt(ctx, vp, vdot, g, s1_basis)
        if cert.proved and g > best[0]:
            best = (g, cert, s1)
        if not cert.proved:
            last = cert.reason
        return cert.proved

    hi = min(upper * (1 - 1e-9) if math.isfinite(upper) else math.inf, upper_hint)
    lo = known
    if known <= 0.0:
        g = min(guess, hi * (1 - rel_tol)) if math.isfinite(hi) else guess
        # Bracket: from the guess, back off geometrically on failure.
        for _ in range(12):
            if attempt(g):
                lo = g
                break
            hi = g
            g *= 0.7
        else:
            return 0.0, None, None, last
    # Grow by 10 % steps while that succeeds (the level after a V step is close to 1), then bisect. Off
    # R^n the level after a V step can be several times 1 (the sampled bound is loose there): doubling.
    grow = 0
    factor = 1.1 if ctx.full else 2.0
    while hi > lo * (1 + rel_tol) and grow < 40:
        g = min(hi * (1 - rel_tol / 2), lo * factor)
        if not attempt(g):
            hi = g
            break
        lo = g
        grow += 1
    if not math.isfinite(hi):
        return (*best, last)
    while hi - lo > rel_tol * hi:
        g = 0.5 * (lo + hi)
        if attempt(g):
            lo = g
        else:
            hi = g
    return (*best, last)


def _shape_multiplier(
    ctx: _Context, vp: Polynomial, gamma: float, p: Polynomial, beta: float, s2_basis: list[Monomial]
) -> tuple[float, Polynomial | None, str]:
    """A multiplier ``s2`` with ``gamma - V - s2 (beta' - p)`` SOS at the largest tried ``beta' <= beta``
    (and the last solver status)."""
    status = ""
    for back in _BETA_BACKOFF:
        b = beta * (1 - back)
        prog = SOSProgram(ctx.n, symmetry=ctx.symmetry)
        s2 = prog.sos_multiplier(s2_basis, "s2")
        expr = LinPoly.from_polynomial(Polynomial.constant(ctx.n, Fraction(gamma)) - vp) - s2.times(
            Polynomial.constant(ctx.n, Fraction(b)) - p
        )
        prog.add_sos(expr, "shape")
        prog.maximize_gram_margin(1.0)
        sol = prog.solve(solver=ctx.solver)
        ctx.timer.add(sol)
        status = f"solver status {sol.status}, Gram margin {sol.objective}"
        if sol.solved and sol.objective is not None and sol.objective > 0:
            return b, s2.evaluate(sol.free_values, sol.gram_values), status
    return 0.0, None, status


def _v_program(
    ctx: _Context,
    degree: int,
    gamma: float,
    s1: Polynomial,
    s2: Polynomial,
    p: Polynomial,
    beta_fixed: float | None,
) -> tuple[SOSProgram, list[Monomial], Any, Any]:
    n = ctx.n
    prog = SOSProgram(n, symmetry=ctx.symmetry)
    basis = prog.invariant_basis(ctx.z_monomials(degree, 2))
    v_lin, v_block = prog.new_free_poly(basis, "V")
    margin = ctx.margin
    one = Polynomial.constant(n, 1)
    prog.add_sos(v_lin - margin, "V_pd")
    dec = LinPoly.from_polynomial(-margin * Fraction(1.0 / gamma) - s1) - v_lin.lie_derivative(ctx.fp)
    # s1 fixed (bilinear otherwise); the constraint multipliers stay free: they enter linearly.
    ctx.add_decrease(prog, dec + v_lin.times(s1))
    s2n = s2 * Fraction(1.0 / gamma)
    b_block = None
    if beta_fixed is None:
        b_block = prog.new_free(1, "beta")
        shape = LinPoly.from_polynomial(one + s2n * p) - v_lin - prog.scalar(b_block).times(s2n)
        prog.set_objective("max", [(b_block, [1.0])])
    else:
        shape = LinPoly.from_polynomial(one + s2n * p - s2n * Fraction(beta_fixed)) - v_lin
        prog.maximize_gram_margin(1.0)
    prog.add_sos(shape, "shape")
    return prog, basis, v_block, b_block


def _v_step(
    ctx: _Context,
    degree: int,
    gamma: float,
    s1: Polynomial,
    s2: Polynomial,
    p: Polynomial,
) -> tuple[Polynomial | None, float, str]:
    """Maximise ``beta`` over ``V`` with the multipliers fixed (module notes), then re-solve at
    ``beta (1 - V_STEP_BACKOFF)`` for the interior point of largest Gram margin; the new ``V`` (level 1)."""
    prog, _basis, _vb, b_block = _v_program(ctx, degree, gamma, s1, s2, p, None)
    sol = prog.solve(solver=ctx.solver)
    ctx.timer.add(sol)
    if not sol.solved or b_block is None:
        return None, 0.0, f"V step: solver status {sol.status}"
    beta_opt = float(sol.free_values[b_block.start])
    beta_back = beta_opt * (1 - V_STEP_BACKOFF)
    prog, basis, v_block, _ = _v_program(ctx, degree, gamma, s1, s2, p, beta_back)
    sol = prog.solve(solver=ctx.solver)
    ctx.timer.add(sol)
    if not sol.solved:
        return None, 0.0, f"V step (interior re-solve): solver status {sol.status}"
    coeffs = sol.free_values[v_block.start : v_block.start + v_block.size]
    scale = float(np.max(np.abs(coeffs))) if len(coeffs) else 0.0
    terms = {m: Fraction(float(c)) for m, c in zip(basis, coeffs, strict=True) if abs(c) > 1e-12 * scale}
    log.debug("V step: beta %.6g (optimum %.6g), Gram margin %s", beta_back, beta_opt, sol.objective)
    return Polynomial(ctx.n, terms), beta_back, ""


# -- driver ----------------------------------------------------------------------------------------------
def _linearisation(fp: list[Polynomial]) -> npt.NDArray[np.float64]:
    n = len(fp)
    a = np.zeros((n, n))
    for i, fi in enumerate(fp):
        for j in range(n):
            a[i, j] = float(fi.coefficient(tuple(1 if k == j else 0 for k in range(n))))
    return a


def linearised_lyapunov_function(fp: list[Polynomial]) -> Polynomial:
    """``x^T P x`` with ``A^T P + P A = -I`` for the linearisation ``A`` of ``f`` at the origin (P rounded
    to float64, then exact).

    Raises
    ------
    BadInputError
        If ``A`` is not Hurwitz.
    """
    a = _linearisation(fp)
    n = a.shape[0]
    if np.max(np.linalg.eigvals(a).real) >= 0:
        raise BadInputError(
            "enlarge_region: the linearisation at the origin is not Hurwitz (eigenvalues "
            f"{np.round(np.linalg.eigvals(a), 6).tolist()}); give V0"
        )
    pm = solve_continuous_lyapunov(a.T, -np.eye(n))
    pm = 0.5 * (pm + pm.T)
    acc: dict[Monomial, Fraction] = {}
    for i in range(n):
        for j in range(n):
            m = tuple((1 if k == i else 0) + (1 if k == j else 0) for k in range(n))
            acc[m] = acc.get(m, Fraction(0)) + Fraction(float(pm[i, j]))
    return Polynomial(n, acc)


def enlarge_region(
    f: Any,
    x: Any,
    degree: int,
    shape: Any = None,
    V0: Any = None,
    iterations: int = 30,
    seed: int = 0,
    *,
    epsilon: float = VS_EPSILON,
    multiplier_degree: int | None = None,
    solver: str = "CLARABEL",
    size_samples: int | None = None,
    equalities: Sequence[Any] = (),
    inequalities: Sequence[Any] = (),
    v_states: Any = None,
    constraint_multiplier_degree: int | None = None,
    sampler: Sampler | None = None,
    level_upper_hint: float | Callable[[Polynomial], float] | None = None,
    level_guess: float = 1.0,
    symmetry: Sequence[Sequence[int]] | None = None,
) -> RegionEnlargement:
    """Enlarge a certified region of attraction ``{V <= rho}`` by the V-s iteration (module notes).

    On a constraint set ``K = {h_i = 0, g_j >= 0}`` and with ``V`` in the states ``z = v_states`` only,
    every iterate's statement is ``V >= eps |z|^2`` (SOS) and ``V' <= -eps |z|^2`` on ``K cap {V <= rho}``
    (S-procedure: free multipliers of ``h_i``, SOS multipliers of ``g_j``, free again in the V step, where
    only ``s1`` is fixed). Hence ``z -> 0`` from every state of ``K cap {V <= rho}`` *provided that set is
    forward invariant*: true when ``K`` is, or when the set does not meet ``{g_j = 0}`` (a hemisphere whose
    boundary the region stays away from); that is the caller's check (``level_upper_hint`` can cap the
    level at it). Shape, ray scans and size are in ``z`` space.

    Parameters
    ----------
    f : casadi.SX
        Polynomial vector field column, ``f(0) = 0``.
    x : casadi.SX
        State column of symbols.
    degree : int
        Even degree of ``V`` (2 <= degree <= :data:`VS_MAX_DEGREE`).
    shape : casadi.SX or "previous", optional
        Shape function ``p`` (positive definite polynomial in ``z``; default ``z^T z``), or ``"previous"``
        for the last accepted region.
    V0 : casadi.SX, optional
        Starting ``V`` (in ``z`` only); default ``x^T P x`` with ``A^T P + P A = -I`` for the linearisation
        ``A`` (only on R^n with ``V`` in every state: required otherwise).
    iterations : int
        Largest number of V steps.
    seed : int
        Seed of the random ray directions (n > 2), the Monte Carlo sizes and the sampler.
    epsilon : float
        Definiteness margin (units of V per |z|^2).
    multiplier_degree : int, optional
        Degree of ``s1``; default ``max(2, even_up(deg V') - degree, min(degree, VS_MULTIPLIER_DEGREE))``.
    solver : str
        cvxpy solver.
    size_samples : int, optional
        Monte Carlo samples of the final size (default :data:`workbench.lyapunov.region_size.MC_SAMPLES`).
    equalities, inequalities : sequence of casadi.SX
        Scalar polynomials ``h_i`` (``h_i(x) = 0``) and ``g_j`` (``g_j(x) >= 0``) defining ``K``.
    v_states : casadi.SX or sequence of int, optional
        The states ``z`` that ``V``, the shape function and the margin depend on (default: all). Zero-rate
        states outside ``z`` are parameters: one certificate holds for all their values in ``K``.
    constraint_multiplier_degree : int, optional
        Degree of the multipliers of ``h_i`` and ``g_j`` (default matched to the degrees,
        :func:`workbench.lyapunov.domain.add_domain_sos`).
    sampler : callable, optional
        ``sampler(rng, count) -> (count, n)`` points of ``K`` (units of x): the level search's upper bound
        is the smallest ``V`` at one with ``V' >= -eps |z|^2``, ``z != 0`` (points off ``K`` are dropped).
    level_upper_hint : float or callable, optional
        A level (or ``hint(V) -> level``, ``V`` a :class:`Polynomial` in ``x``) the level search never
        exceeds; a cap, not a certified value. Only used off R^n or with ``V`` in some states only.
    level_guess : float
        First level tried for ``V0`` (units of V).
    symmetry : sequence of sign vectors, optional
        Sign symmetries (:mod:`workbench.lyapunov.sign_symmetry`; ``f`` equivariant, ``V0``, shape and
        constraints invariant, checked exactly): block-diagonal programs, ``V`` among invariant polynomials.

    Returns
    -------
    RegionEnlargement
        ``status="numerical"`` with the reason when no iterate validated (a solver failure says so).

    Raises
    ------
    BadInputError
        On an odd or out-of-range degree, a non-polynomial input, ``f(0) != 0``, a non-Hurwitz
        linearisation without ``V0``, no ``V0`` on a constraint set, or a ``V0`` or shape that depends on
        states outside ``v_states``.
    """
    t_start = time.perf_counter()
    if not isinstance(degree, int) or degree < 2 or degree % 2 or degree > VS_MAX_DEGREE:
        raise BadInputError(
            f"enlarge_region: degree must be an even integer in [2, {VS_MAX_DEGREE}], got {degree!r}"
        )
    if iterations < 0:
        raise BadInputError(f"enlarge_region: iterations must be >= 0, got {iterations!r}")
    if not (math.isfinite(level_guess) and level_guess > 0):
        raise BadInputError(f"enlarge_region: level_guess must be finite and > 0, got {level_guess!r}")
    try:
        x = prepare_state(x)
        fp = prepare_vector_field(f, x)
        gs = [scalar_polynomial(g, x, f"inequality {j}") for j, g in enumerate(inequalities)]
        hs = [scalar_polynomial(h, x, f"equality {i}") for i, h in enumerate(equalities)]
    except ValueError as err:
        raise BadInputError(f"enlarge_region: {err}") from err
    n = x.numel()
    zidx = resolve_v_states(v_states, x)
    origin = [Fraction(0)] * n
    if any(fi.evaluate_exact(origin) != 0 for fi in fp):
        raise BadInputError("enlarge_region: f(0) != 0, the origin is not an equilibrium")
    restricted = bool(gs or hs) or len(zidx) < n
    if restricted and V0 is None:
        raise BadInputError(
            "enlarge_region: V0 is required with equalities, inequalities or v_states (the linearisation's "
            "Lyapunov function is not defined on a constraint set)"
        )
    try:
        vp = linearised_lyapunov_function(fp) if V0 is None else scalar_polynomial(V0, x, "V0")
        restrict(vp, zidx, "V0")
        p_fixed: Polynomial | None = None
        if shape is None:
            p_fixed = sum((Polynomial.variable(n, i) ** 2 for i in zidx), Polynomial(n, {}))
        elif not (isinstance(shape, str) and shape == "previous"):
            p_fixed = scalar_polynomial(shape, x, "shape")
            restrict(p_fixed, zidx, "shape")
    except ValueError as err:
        raise BadInputError(f"enlarge_region: {err}") from err
    fixed = {f"inequality {j}": g for j, g in enumerate(gs)} | {f"equality {i}": h for i, h in enumerate(hs)}
    fixed |= ({} if V0 is None else {"V0": vp}) | ({} if p_fixed is None else {"the shape function": p_fixed})
    sym = None if symmetry is None else checked_symmetry(n, symmetry, fixed, fp)
    if sym is not None and V0 is None:  # the equivariant linearisation's V is invariant: drop rounding
        vp = Polynomial(n, {m: c for m, c in vp.terms.items() if sym.is_invariant_monomial(m)})
    points = constraint_points(sampler, n, gs, hs, seed) if sampler is not None and restricted else None
    ctx = _Context(
        n,
        fp,
        epsilon,
        solver,
        SolveTimer(),
        _directions(len(zidx), seed),
        zidx=zidx,
        gs=gs,
        hs=hs,
        cdeg=constraint_multiplier_degree,
        params=parameter_states(fp, zidx),
        points=points,
        hint=level_upper_hint if restricted else None,
        symmetry=sym,
    )
    fdeg = max(fi.degree for fi in fp)
    ds = (
        multiplier_degree
        if multiplier_degree is not None
        else max(2, even_up(degree + fdeg - 1) - degree, min(degree, VS_MULTIPLIER_DEGREE))
    )
    s1_basis = vanishing_monomials(n, max(ds, 2) // 2, 1, ctx.params)

    history: list[VSIterate] = []
    best: dict[str, Any] = {}
    reason = ""
    guess = level_guess
    stalls = 0
    for it in range(iterations + 1):
        t_it = time.perf_counter()
        pd = _pd_certificate(ctx, vp)
        if not pd.proved:
            history.append(VSIterate(it, False, 0.0, 0.0, 0.0, f"V > 0 not validated: {pd.reason}", 0.0))
            reason = f"iterate {it} rejected (V > 0 not validated)"
            break
        gamma, cert, s1, why_level = _level_step(ctx, vp, guess, s1_basis, ITERATE_LEVEL_REL_TOL)
        if cert is None or s1 is None:
            history.append(
                VSIterate(
                    it,
                    False,
                    0.0,
                    0.0,
                    0.0,
                    f"no level validated (last: {why_level})",
                    time.perf_counter() - t_it,
                )
            )
            reason = f"iterate {it} rejected (no level validated; last attempt: {why_level})"
            break
        p = p_fixed if p_fixed is not None else vp * Fraction(1.0 / gamma)
        vz = ctx.in_z(vp)
        beta_rays = float(np.min(first_crossing_levels(ctx.in_z(p), vz - Fraction(gamma), ctx.dirs)))
        size = sublevel_size(vz, gamma, samples=_HISTORY_SAMPLES, seed=seed).value
        history.append(VSIterate(it, True, gamma, beta_rays, size, "", time.perf_counter() - t_it))
        prev = best.get("size", 0.0)
        if size > prev:
            best = {"V": vp, "rho": gamma, "beta": beta_rays, "size": size, "certs": (pd, cert)}
        stalls = stalls + 1 if size <= prev * (1 + STALL_REL) else 0
        if stalls >= STALL_COUNT:
            reason = f"stopped: size grew less than {STALL_REL:g} (relative) twice"
            break
        if it == iterations:
            reason = f"stopped after {iterations} iterations"
            break
        pdeg = p.degree
        ds2 = max(0, even_up(degree - pdeg)) if p_fixed is not None else 2
        s2_basis = ctx.z_monomials(ds2 // 2, 0)
        _beta, s2, why_shape = _shape_multiplier(ctx, vp, gamma, p, beta_rays, s2_basis)
        if s2 is None:
            reason = f"stopped at iterate {it}: no shape multiplier found ({why_shape})"
            break
        new_v, _beta_new, why = _v_step(ctx, degree, gamma, s1, s2, p)
        if new_v is None:
            reason = f"stopped at iterate {it}: {why}"
            break
        vp, guess = new_v, 1.0
        log.debug("V-s iterate %d: rho %.6g beta %.6g size %.6g", it, gamma, beta_rays, size)
    wall = time.perf_counter() - t_start
    timer = ctx.timer
    if not best:
        return RegionEnlargement(
            "numerical",
            None,
            None,
            0.0,
            0.0,
            None,
            (),
            tuple(history),
            reason or "no iterate validated",
            degree,
            timer.n,
            timer.build,
            timer.solve,
            wall,
            zidx,
        )
    # Refine the best iterate's level to LEVEL_REL_TOL (from its validated level upwards).
    g2, c2, _s, _w = _level_step(
        ctx,
        best["V"],
        best["rho"],
        s1_basis,
        LEVEL_REL_TOL,
        best["rho"],
        best["rho"] * (1 + ITERATE_LEVEL_REL_TOL),
    )
    if c2 is not None and g2 > best["rho"]:
        best = {**best, "rho": g2, "certs": (best["certs"][0], c2)}
    wall = time.perf_counter() - t_start
    kw = {} if size_samples is None else {"samples": size_samples}
    final_size = sublevel_size(ctx.in_z(best["V"]), best["rho"], seed=seed, **kw)
    return RegionEnlargement(
        "proved",
        best["V"].to_sx(x),
        best["V"],
        best["rho"],
        best["beta"],
        final_size,
        best["certs"],
        tuple(history),
        reason,
        degree,
        timer.n,
        timer.build,
        timer.solve,
        wall,
        zidx,
    )
