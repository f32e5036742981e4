"""Robust decrease of a Lyapunov function over constant parameters, on a sublevel set or an annulus.

The polynomial variables ``x`` hold the states and the constant parameters together (a parameter has zero
rate in ``f``). For a candidate ``V``, a margin vector ``z`` and a level ``rho`` the certificate proves

    V'(x) <= -eps |z(x)|^2   on   {lower <= V <= rho} cap {h_i = 0} cap {g_j >= 0}

(``lower = None``: the whole sublevel set ``{V <= rho}``) by one SOS program

    -V' - eps |z|^2 - s_rho (rho - V) [- s_low (V - lower)] - sum_j s_j g_j - sum_i lam_i h_i   SOS,

``s`` SOS multipliers, ``lam`` free polynomials, validated in exact arithmetic by
:func:`workbench.lyapunov.certificate.validate` (the solver's status is never trusted). Equalities hold
spheres and parameter sets (``|p|^2 - sigma^2 = 0``), inequalities hemispheres, parameter boxes and balls.
One certificate covers every parameter value in its set at once: parameters are variables of the program,
not sampled.

The sublevel mode proves a region of attraction (with an equilibrium set declared through ``vanishing``); the
annulus mode proves that ``V`` decreases between two levels (``V' <= -eps |z|^2`` there). That makes
``{V <= lower}`` reached and never left from ``{V <= rho}`` (an ultimate bound) only under conditions the
caller must establish: ``{V <= rho}`` stays inside the inequality set (e.g. off a hemisphere's boundary),
``V`` is positive definite in ``z`` (so ``|z|^2`` is bounded below on the annulus), and ``V`` does not depend
on any time-varying parameter.

Equilibrium sets (``vanishing``)
--------------------------------
When the equilibrium moves with the parameters (``x_i = 0`` for the indices ``vanishing`` is an equilibrium
for every parameter value), the SOS expression vanishes on a whole set, not at a point, and a Gram matrix over
monomials that do not vanish there cannot be positive definite. With ``vanishing`` given, every monomial is
graded by its order in those variables; every multiplier is restricted so that each product has order >= 2
(a multiplier of ``q`` with order ``k`` gets order ``>= 2 - k``), and the Gram basis of the main expression
keeps only monomials of order >= 1. Dropping order-0 monomials is sound: an SOS polynomial that vanishes on
``{x_vanishing = 0}`` has squares that vanish there, so no square uses them. The expression ``-V' - eps
|z|^2`` must itself have order >= 2 (else :class:`~workbench.core.errors.BadInputError`: the declared set is
not an equilibrium set of ``f``, or ``V`` is not quadratic about it).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import casadi as ca

from workbench.core.errors import BadInputError
from workbench.core.tolerances import LYAPUNOV_EPSILON
from workbench.lyapunov.certificate import Certificate, validate
from workbench.lyapunov.clarabel_program import FAER_MIN_SVEC
from workbench.lyapunov.polynomial import Monomial, Polynomial, monomials_up_to, polynomial_from_sx
from workbench.lyapunov.sign_symmetry import SignSymmetry, checked_symmetry
from workbench.lyapunov.sos import LinPoly, SOSProgram, SOSSolution, newton_basis

__all__ = [
    "DecreaseCertificate",
    "DecreaseProblem",
    "certify_decrease",
    "decrease_problem",
    "decrease_program",
    "decrease_statement",
    "robust_decrease",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DecreaseProblem:
    """The polynomial data of a robust-decrease question, extracted once and reused for every level.

    Attributes
    ----------
    nvars : int
        Number of polynomial variables (states and parameters).
    V, vdot, margin : Polynomial
        ``V``, ``V' = grad V . f`` and ``eps |z|^2`` (exact).
    equalities, inequalities : tuple of Polynomial
        ``h_i = 0`` and ``g_j >= 0``.
    vanishing : tuple of int or None
        Indices of the variables that vanish on the equilibrium set (module notes), or None.
    epsilon : float
        Decrease margin ``eps``.
    sos_half_degree : int
        Largest degree of the monomials of an SOS multiplier's Gram basis.
    free_degree : int
        Largest total degree of a free (equality) multiplier.
    description : str
        What the set and the field are, in words (copied into each certificate's statement).
    symmetry : SignSymmetry or None
        Sign symmetries that leave every polynomial above invariant (checked exactly): the program then
        has one Gram block per monomial class and invariant free multipliers
        (:mod:`workbench.lyapunov.sign_symmetry`).
    """

    nvars: int
    V: Polynomial
    vdot: Polynomial
    margin: Polynomial
    equalities: tuple[Polynomial, ...]
    inequalities: tuple[Polynomial, ...]
    vanishing: tuple[int, ...] | None
    epsilon: float
    sos_half_degree: int
    free_degree: int
    description: str = ""
    symmetry: SignSymmetry | None = None


@dataclass(frozen=True)
class DecreaseCertificate:
    """Outcome of :func:`certify_decrease` at one level (or annulus).

    Attributes
    ----------
    certificate : Certificate
        The engine's certificate (``certificate.proved`` is the exact verdict).
    rho : float
        Upper level.
    lower : float or None
        Lower level of the annulus (None: the whole sublevel set).
    epsilon : float
        Proved decrease margin: ``V' <= -epsilon |z|^2`` on the set.
    n_rows : int
        Rows of the coefficient-matching system.
    solve_time_s : float
        Wall time of the solve plus the exact validation, s.
    gram_sizes : tuple of int
        Side lengths of the Gram matrices: the main expression's, then the multipliers' in the order
        level, lower level, inequalities (under a symmetry each of these is one block per monomial class).
    solution : SOSSolution
        The solver's values (re-validate them against :func:`decrease_program` of other data).
    """

    certificate: Certificate
    rho: float
    lower: float | None
    epsilon: float
    n_rows: int
    solve_time_s: float
    gram_sizes: tuple[int, ...]
    solution: SOSSolution = field(repr=False, compare=False)

    @property
    def proved(self) -> bool:
        """True iff the certificate passed the exact validation."""
        return self.certificate.proved


def _order(mono: Monomial, vanishing: tuple[int, ...] | None) -> int:
    """Degree of a monomial in the vanishing variables (its order on the equilibrium set)."""
    return 0 if vanishing is None else sum(mono[i] for i in vanishing)


def _poly_order(p: Polynomial, vanishing: tuple[int, ...] | None) -> int:
    """Smallest order over the monomials of ``p`` (a large number for the zero polynomial)."""
    return min((_order(m, vanishing) for m in p.terms), default=10**6)


def _scalar_sx(expr: Any, name: str) -> ca.SX:
    s = ca.SX(expr)
    if s.numel() != 1:
        raise BadInputError(f"robust decrease: {name} must be a scalar expression, got shape {s.shape}")
    return s


def decrease_problem(
    x: ca.SX,
    f: ca.SX,
    V: Any,
    z: Any,
    *,
    equalities: Sequence[Any] = (),
    inequalities: Sequence[Any] = (),
    epsilon: float = LYAPUNOV_EPSILON,
    vanishing: Sequence[int] | None = None,
    sos_half_degree: int = 1,
    free_degree: int = 2,
    description: str = "",
    symmetry: SignSymmetry | Sequence[Sequence[int]] | None = None,
) -> DecreaseProblem:
    """Extract the exact polynomials of a robust-decrease question (module notes).

    Parameters
    ----------
    x : casadi.SX
        Column of the polynomial variables: states and constant parameters together.
    f : casadi.SX
        Vector field, same length as ``x``; zero entries for the parameters.
    V : casadi.SX
        Candidate (scalar, polynomial in ``x``).
    z : casadi.SX
        Margin vector: the certificate proves ``V' <= -epsilon |z|^2``.
    equalities, inequalities : sequence of casadi.SX
        ``h_i(x) = 0`` and ``g_j(x) >= 0`` (scalars, polynomial in ``x``).
    epsilon : float
        Margin ``eps >= 0``.
    vanishing : sequence of int, optional
        Indices of the variables that vanish on the equilibrium set (a sublevel-mode certificate whose
        equilibrium moves with the parameters), or None.
    sos_half_degree : int
        Largest degree of the Gram monomials of an SOS multiplier (>= 0).
    free_degree : int
        Largest total degree of an equality multiplier (>= 0).
    description : str
        Words for the certificate statement.
    symmetry : SignSymmetry or sequence of sign vectors, optional
        Sign symmetries of the question (generators, ``+-1`` per variable; module
        :mod:`workbench.lyapunov.sign_symmetry`). ``V``, ``V'``, the margin and every constraint must be
        invariant under them; the program is then block-diagonal, with the same certificates.

    Returns
    -------
    DecreaseProblem

    Raises
    ------
    BadInputError
        Mismatched sizes, a non-polynomial expression, a negative margin or degree, ``vanishing`` that
        is not an equilibrium set of ``f`` for ``V``, or a declared symmetry that one of the polynomials
        does not have (named). (That the parameters have zero rate in ``f`` is the
        caller's modelling; it is not checked.)
    """
    if not isinstance(x, ca.SX) or x.size2() != 1 or not x.is_symbolic():
        raise BadInputError("robust decrease: x must be a column of distinct CasADi SX symbols")
    n = int(x.numel())
    f = ca.SX(f)
    if f.numel() != n:
        raise BadInputError(f"robust decrease: f has {f.numel()} entries, x has {n}")
    if not (math.isfinite(epsilon) and epsilon >= 0):
        raise BadInputError(f"robust decrease: epsilon must be finite and >= 0, got {epsilon!r}")
    if sos_half_degree < 0 or free_degree < 0:
        raise BadInputError(
            f"robust decrease: degrees must be >= 0, got sos {sos_half_degree}, free {free_degree}"
        )
    van = None if vanishing is None else tuple(sorted({int(i) for i in vanishing}))
    if van is not None and (not van or van[0] < 0 or van[-1] >= n):
        raise BadInputError(f"robust decrease: vanishing indices {vanishing!r} must be in 0..{n - 1}")
    Vs = _scalar_sx(V, "V")
    zs = ca.SX(z)
    try:
        vp = polynomial_from_sx(Vs, x)
        vdp = polynomial_from_sx(ca.mtimes(ca.gradient(Vs, x).T, f), x)
        marg = polynomial_from_sx(epsilon * ca.sumsqr(zs), x)
        hs = tuple(polynomial_from_sx(_scalar_sx(h, "an equality"), x) for h in equalities)
        gs = tuple(polynomial_from_sx(_scalar_sx(g, "an inequality"), x) for g in inequalities)
    except ValueError as err:
        raise BadInputError(f"robust decrease: {err}") from err
    if van is not None and _poly_order(-vdp - marg, van) < 2:
        raise BadInputError(
            "robust decrease: -V' - eps|z|^2 has a term of order < 2 in the vanishing variables "
            f"{van}: the set x[{list(van)}] = 0 is not an equilibrium set of f, or V is not quadratic "
            "about it"
        )
    fixed = {"V": vp, "V'": vdp, "the margin eps |z|^2": marg}
    fixed |= {f"equality {i}": h for i, h in enumerate(hs)}
    fixed |= {f"inequality {j}": g for j, g in enumerate(gs)}
    sym = None if symmetry is None else checked_symmetry(n, symmetry, fixed)
    return DecreaseProblem(
        n, vp, vdp, marg, hs, gs, van, float(epsilon), sos_half_degree, free_degree, description, sym
    )


def _sos_basis(problem: DecreaseProblem, multiplied: Polynomial) -> list[Monomial]:
    """Gram basis of an SOS multiplier of ``multiplied``: products keep order >= 2 (module notes)."""
    need = max(0, math.ceil((2 - _poly_order(multiplied, problem.vanishing)) / 2))
    return [
        m
        for m in monomials_up_to(problem.nvars, problem.sos_half_degree, 0)
        if _order(m, problem.vanishing) >= (need if problem.vanishing is not None else 0)
    ]


def _free_basis(problem: DecreaseProblem, multiplied: Polynomial) -> list[Monomial]:
    """Monomials of a free multiplier of ``multiplied`` (order >= 2 - order(multiplied) when vanishing)."""
    need = 0 if problem.vanishing is None else max(0, 2 - _poly_order(multiplied, problem.vanishing))
    return [
        m
        for m in monomials_up_to(problem.nvars, problem.free_degree, 0)
        if _order(m, problem.vanishing) >= need
    ]


def decrease_program(problem: DecreaseProblem, rho: float, *, lower: float | None = None) -> SOSProgram:
    """The SOS program of :func:`certify_decrease` at one level, unsolved (module notes).

    Exposed so that a stored solution can be re-validated against a program built from other data (a
    tampered candidate or level must fail :func:`workbench.lyapunov.certificate.validate`).

    Parameters
    ----------
    problem : DecreaseProblem
        From :func:`decrease_problem`.
    rho : float
        Upper level (> 0, > ``lower``).
    lower : float, optional
        Lower level of the annulus; None: the whole sublevel set.
    """
    if not (math.isfinite(rho) and rho > 0):
        raise BadInputError(f"robust decrease: rho must be finite and > 0, got {rho!r}")
    if lower is not None and not (math.isfinite(lower) and 0 <= lower < rho):
        raise BadInputError(f"robust decrease: lower must be finite with 0 <= lower < rho, got {lower!r}")
    n = problem.nvars
    # under a symmetry the program splits every Gram matrix by monomial class (SOSProgram.symmetry)
    prog = SOSProgram(n, symmetry=problem.symmetry)
    level = Polynomial.constant(n, Fraction(rho)) - problem.V
    s_rho = prog.sos_multiplier(_sos_basis(problem, level), "s_rho")
    expr = LinPoly.from_polynomial(-problem.vdot - problem.margin) - s_rho.times(level)
    if lower is not None:
        above = problem.V - Polynomial.constant(n, Fraction(lower))
        s_low = prog.sos_multiplier(_sos_basis(problem, above), "s_low")
        expr = expr - s_low.times(above)
    for j, g in enumerate(problem.inequalities):
        s_j = prog.sos_multiplier(_sos_basis(problem, g), f"s_g{j}")
        expr = expr - s_j.times(g)
    for i, h in enumerate(problem.equalities):
        lam, _ = prog.new_free_poly(prog.invariant_basis(_free_basis(problem, h)), f"lam_h{i}")
        expr = expr - lam.times(h)
    basis = newton_basis(expr.structural_support(), n, prog.basis_method)
    if problem.vanishing is not None:
        basis = [m for m in basis if _order(m, problem.vanishing) >= 1]
    prog.add_sos(expr, "decrease", basis=basis)
    return prog


def decrease_statement(problem: DecreaseProblem, rho: float, lower: float | None = None) -> str:
    """The words of the claim a proved certificate makes."""
    where = f"{{V <= {rho!r}}}" if lower is None else f"{{{lower!r} <= V <= {rho!r}}}"
    return f"V' <= -{problem.epsilon!r} |z|^2 on {where} cap constraints" + (
        f" ({problem.description})" if problem.description else ""
    )


def certify_decrease(
    problem: DecreaseProblem,
    rho: float,
    *,
    lower: float | None = None,
    solver: str = "auto",
    gram_margin_cap: float = 1.0,
) -> DecreaseCertificate:
    """Prove ``V' <= -eps |z|^2`` on ``{lower <= V <= rho}`` cap the constraints, validated exactly.

    Parameters
    ----------
    problem : DecreaseProblem
        From :func:`decrease_problem`.
    rho : float
        Upper level (> 0, > ``lower``).
    lower : float, optional
        Lower level of the annulus; None proves the whole sublevel set.
    solver : str
        Solver for :meth:`~workbench.lyapunov.sos.SOSProgram.solve`. ``"auto"`` (default) takes Clarabel
        through its own API (``"CLARABEL_DIRECT"``, the supernodal ``faer`` factorisation) when the Gram
        blocks together have more than :data:`~workbench.lyapunov.clarabel_program.FAER_MIN_SVEC` ``svec``
        entries, else cvxpy's
        Clarabel with its SCS fallback (``"CLARABEL"``). On the guarantee's 66 x 66 Gram programs the direct
        path solved in 13 s what cvxpy's took 20 s for, with the same status and validated level; on small
        programs cvxpy's path validates closer to the exact level (the reference problems).
    gram_margin_cap : float
        Cap of the interior Gram margin that the program maximises (a rounded point then validates).

    Returns
    -------
    DecreaseCertificate
        Never raises on solver failure; ``proved`` is the exact verdict.
    """
    prog = decrease_program(problem, rho, lower=lower)
    prog.maximize_gram_margin(gram_margin_cap)
    statement = decrease_statement(problem, rho, lower)
    t0 = time.perf_counter()
    if solver == "auto":
        big = sum(g.size * (g.size + 1) // 2 for g in prog.gram_blocks) > FAER_MIN_SVEC
        solver = "CLARABEL_DIRECT" if big else "CLARABEL"
    sol = prog.solve(solver=solver)
    cert = validate(prog, sol, statement)
    elapsed = time.perf_counter() - t0
    log.debug("robust decrease (%s): %s (%.2fs) %s", statement, cert.status, elapsed, cert.reason)
    return DecreaseCertificate(
        cert,
        float(rho),
        None if lower is None else float(lower),
        problem.epsilon,
        sol.n_rows,
        elapsed,
        _gram_sizes(prog),
        sol,
    )


def _gram_sizes(prog: SOSProgram) -> tuple[int, ...]:
    """The main expression's block(s) first (largest first), then the multipliers' in program order."""
    main = [b for con in prog.constraints for b in con.blocks]
    rest = [g.size for g in prog.gram_blocks if g not in main]
    return (*sorted((g.size for g in main), reverse=True), *rest)


def robust_decrease(
    x: ca.SX,
    f: ca.SX,
    V: Any,
    z: Any,
    rho: float,
    *,
    lower: float | None = None,
    equalities: Sequence[Any] = (),
    inequalities: Sequence[Any] = (),
    epsilon: float = LYAPUNOV_EPSILON,
    vanishing: Sequence[int] | None = None,
    sos_half_degree: int = 1,
    free_degree: int = 2,
    solver: str = "auto",
    description: str = "",
    symmetry: SignSymmetry | Sequence[Sequence[int]] | None = None,
) -> DecreaseCertificate:
    """One-shot :func:`decrease_problem` then :func:`certify_decrease` (see both for the parameters).

    Returns
    -------
    DecreaseCertificate
        ``proved`` only when the exact validation passed.
    """
    problem = decrease_problem(
        x,
        f,
        V,
        z,
        equalities=equalities,
        inequalities=inequalities,
        epsilon=epsilon,
        vanishing=vanishing,
        sos_half_degree=sos_half_degree,
        free_degree=free_degree,
        description=description,
        symmetry=symmetry,
    )
    return certify_decrease(problem, rho, lower=lower, solver=solver)
