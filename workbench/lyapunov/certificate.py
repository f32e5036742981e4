"""Solver-independent validation of SOS certificates.

The solver's status is never trusted. From the rounded solver values (float64 numbers, each an exact
rational) every constraint ``L(y) - z^T Q z = 0`` of a :class:`~workbench.lyapunov.sos.SOSProgram` is
re-expanded in exact rational arithmetic (:class:`fractions.Fraction`) from its exact known polynomials,
giving the residual polynomial ``r = L(y) - z^T Q z``. Then:

* Exact repair: coefficients on monomials that no Gram entry can hold (which the solver satisfies only to
  rounding, e.g. a linear term cancelled by an equality multiplier) are cancelled by one exact rational
  correction of the free decisions; all residuals are then recomputed from the corrected values.

* Residual absorption: each coefficient ``r_a`` is spread evenly over the ``N_a`` ordered Gram positions
  ``(i, j)`` with ``z_i + z_j = a`` (``E_ij = r_a / N_a``), so ``L(y) = z^T (Q + E) z`` exactly. This is the
  minimum-Frobenius-norm such ``E``; ``||E||_2 <= ||E||_F = sqrt(sum r_a^2 / N_a)`` is evaluated exactly and
  rounded upward. A residual monomial with no Gram position (``N_a = 0``) rejects the certificate.
* Positive definiteness: ``Q + E`` is PSD if ``Q - tau I`` is positive definite with ``tau >= ||E||_2``
  (Weyl). That is checked rigorously by a floating-point Cholesky factorisation of ``fl(Q - (tau + c) I)``:
  if it completes, ``Q - tau I`` is positive definite, where ``c`` bounds the Cholesky backward error
  (Demmel: ``|dA_ij| <= gamma/(1-gamma) sqrt(a_ii a_jj)``, ``gamma = (n+1) u``, hence
  ``||dA||_2 <= gamma/(1-gamma) tr(A)``) plus the rounding of the diagonal shift, both doubled (the
  approach of Rump 2006, "Verification of positive definiteness"). The smallest eigenvalue from
  ``numpy.linalg.eigvalsh`` is reported for diagnosis only.
* Multiplier Gram matrices (SOS multipliers that appear inside other constraints) must be PSD themselves;
  if the rounded one fails the test, ``delta I`` is added to it (which changes the multiplier, hence the
  residuals of the constraints that use it, all recomputed exactly) so that it passes.

Status is ``"proved"`` only if every check passes; otherwise ``"numerical"`` with the reason.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import scipy.linalg

from workbench.core.errors import BadInputError
from workbench.lyapunov.polynomial import Monomial, Polynomial
from workbench.lyapunov.sos import GramBlock, SOSConstraint, SOSProgram, SOSSolution, gram_polynomial

__all__ = [
    "Certificate",
    "GramCheck",
    "cholesky_error_allowance",
    "exact_ldl_pivots",
    "exact_positive_definite",
    "residual_bound",
    "validate",
    "verified_positive_definite",
]

log = logging.getLogger(__name__)

Status = Literal["proved", "numerical"]
_U = 2.0**-53
#: Absolute allowance for gradual underflow in the Cholesky test (per row).
_ETA = 2.0**-1000


def cholesky_error_allowance(q: npt.NDArray[np.float64], tau: float) -> float:
    """Allowance ``c`` such that a completed Cholesky of ``fl(Q - (tau + c) I)`` proves ``Q - tau I > 0``.

    Parameters
    ----------
    q : numpy.ndarray
        Symmetric float matrix.
    tau : float
        Shift to be proved (non-negative).

    Returns
    -------
    float
        The allowance (module notes).
    """
    n = q.shape[0]
    gamma = (n + 1) * _U / (1 - (n + 1) * _U)
    gamma_p = gamma / (1 - gamma)
    d = np.abs(np.diag(q))
    c = 2.0 * (gamma_p * (float(d.sum()) + n * tau) + 2.0 * _U * (float(d.max(initial=0.0)) + tau)) + n * _ETA
    return float(np.nextafter(c, np.inf))


def exact_ldl_pivots(M: Sequence[Sequence[Fraction]]) -> list[Fraction] | None:
    """Pivots of the LDL^T factorisation of a symmetric rational matrix, in exact arithmetic.

    A symmetric matrix is positive definite iff this factorisation (no pivoting) exists with every pivot
    ``> 0``; the routine stops at the first pivot ``<= 0`` and returns None. Entries may be
    :class:`fractions.Fraction` or ``int`` (a float must be converted by the caller, ``Fraction(x)`` being
    exact).

    Parameters
    ----------
    M : sequence of sequences of Fraction
        Square symmetric matrix (exactly: ``M[i][j] == M[j][i]``).

    Returns
    -------
    list of Fraction or None
        The ``n`` pivots, all ``> 0``, when ``M`` is positive definite; None otherwise (including positive
        semidefinite and singular).

    Raises
    ------
    BadInputError
        If ``M`` is not square or not exactly symmetric.
    """
    n = len(M)
    a = [list(row) for row in M]
    if any(len(row) != n for row in a):
        raise BadInputError(
            f"exact_ldl_pivots: the matrix must be square, got {n} rows of lengths "
            f"{sorted({len(row) for row in a})}"
        )
    for i in range(n):
        for j in range(n):
            if a[i][j] != a[j][i]:
                raise BadInputError(f"exact_ldl_pivots: the matrix is not symmetric at ({i}, {j})")
    pivots: list[Fraction] = []
    for k in range(n):
        d = Fraction(a[k][k])
        if d <= 0:
            return None
        pivots.append(d)
        for i in range(k + 1, n):
            lik = a[i][k] / d
            if lik == 0:
                continue
            for j in range(k + 1, i + 1):
                a[i][j] -= lik * a[j][k]
                a[j][i] = a[i][j]
    return pivots


def exact_positive_definite(M: Sequence[Sequence[Fraction]]) -> bool:
    """Whether a symmetric rational matrix is positive definite, exactly (:func:`exact_ldl_pivots`).

    Raises
    ------
    BadInputError
        If ``M`` is not square or not exactly symmetric.
    """
    return exact_ldl_pivots(M) is not None


def verified_positive_definite(q: npt.NDArray[np.float64], tau: float = 0.0) -> bool:
    """Rigorously decide (sufficient condition) that ``Q - tau I`` is positive definite.

    Parameters
    ----------
    q : numpy.ndarray
        Symmetric float64 matrix (taken as exact).
    tau : float
        Shift, >= 0.

    Returns
    -------
    bool
        True only if the floating-point Cholesky test of the module notes succeeds.
    """
    n = q.shape[0]
    if n == 0:
        return True
    if not np.all(np.isfinite(q)) or not np.array_equal(q, q.T):
        return False
    shift = float(np.nextafter(tau + cholesky_error_allowance(q, tau), np.inf))
    x = np.array(q, dtype=np.float64, copy=True)
    x[np.diag_indices(n)] -= shift
    try:
        np.linalg.cholesky(x)
    except np.linalg.LinAlgError:
        return False
    return True


def _pair_counts(basis: Sequence[Monomial]) -> dict[Monomial, int]:
    counts: dict[Monomial, int] = {}
    for bi in basis:
        for bj in basis:
            m = tuple(a + b for a, b in zip(bi, bj, strict=True))
            counts[m] = counts.get(m, 0) + 1
    return counts


def _sqrt_up(value: Fraction) -> float:
    """Smallest float found with ``f^2 >= value`` (an upward-rounded square root)."""
    if value <= 0:
        return 0.0
    f = math.sqrt(float(value))
    while Fraction(f) ** 2 < value:
        f = math.nextafter(f, math.inf)
    return f


def residual_bound(residual: Polynomial, basis: Sequence[Monomial]) -> tuple[float, Monomial | None]:
    """Upper bound on ``||E||_F`` for the minimum-norm absorption of ``residual`` into the Gram matrix.

    Returns
    -------
    bound : float
        ``sqrt(sum r_a^2 / N_a)`` rounded up (``inf`` if a monomial cannot be absorbed).
    unabsorbed : tuple of int or None
        A residual monomial with no Gram position, if any.
    """
    counts = _pair_counts(basis)
    total = Fraction(0)
    for m, c in residual.terms.items():
        k = counts.get(m, 0)
        if k == 0:
            return math.inf, m
        total += c * c / k
    return _sqrt_up(total), None


@dataclass(frozen=True)
class GramCheck:
    """Validation of one Gram matrix.

    Attributes
    ----------
    name : str
        Constraint or multiplier name.
    size : int
        Basis length.
    min_eig : float
        Smallest eigenvalue of the (possibly shifted) rounded Gram matrix (numpy; diagnostic).
    residual_bound : float
        Upper bound on ``||E||_F`` (0 for a multiplier Gram).
    allowance : float
        Floating-point allowance of the Cholesky test.
    shift : float
        Diagonal shift added to a multiplier Gram matrix to make it verifiably PSD (0 if none).
    passed : bool
        Whether the rigorous test passed.
    reason : str
        Explanation.
    """

    name: str
    size: int
    min_eig: float
    residual_bound: float
    allowance: float
    shift: float
    passed: bool
    reason: str


@dataclass(frozen=True)
class Certificate:
    """A validated (or rejected) SOS certificate.

    Attributes
    ----------
    status : {"proved", "numerical"}
        ``"proved"`` only if every Gram check passed.
    reason : str
        Why not proved (empty if proved).
    solver, solver_status : str
        Which solver produced the values and its status string (informational).
    checks : tuple of GramCheck
        One per Gram matrix.
    free_values : numpy.ndarray
        Free decisions used in the validation.
    gram_values : tuple of numpy.ndarray
        Gram matrices used (multipliers after any shift).
    description : str
        What the certificate states, in words.
    exact_free_values : tuple of Fraction
        The free decisions exactly as validated (after any exact repair of local multipliers).
    """

    status: Status
    reason: str
    solver: str
    solver_status: str
    checks: tuple[GramCheck, ...]
    free_values: npt.NDArray[np.float64]
    gram_values: tuple[npt.NDArray[np.float64], ...]
    description: str = ""
    exact_free_values: tuple[Fraction, ...] = ()

    @property
    def proved(self) -> bool:
        """True iff validation passed."""
        return self.status == "proved"


def _failed(solution: SOSSolution, reason: str, description: str) -> Certificate:
    return Certificate(
        status="numerical",
        reason=reason,
        solver=solution.solver,
        solver_status=solution.status,
        checks=(),
        free_values=solution.free_values,
        gram_values=solution.gram_values,
        description=description,
    )


def validate(program: SOSProgram, solution: SOSSolution, description: str = "") -> Certificate:
    """Validate a solution of ``program`` in exact arithmetic (module notes).

    Parameters
    ----------
    program : SOSProgram
        The program that was solved.
    solution : SOSSolution
        The solver output.
    description : str
        What a proved certificate states (copied into the result).

    Returns
    -------
    Certificate
        Never raises on bad numbers; a failed check gives status ``"numerical"``.
    """
    if not solution.solved:
        return _failed(solution, f"solver status: {solution.status}", description)
    free = np.asarray(solution.free_values, dtype=np.float64)
    grams = [np.asarray(g, dtype=np.float64) for g in solution.gram_values]
    if not np.all(np.isfinite(free)) or not all(np.all(np.isfinite(g)) for g in grams):
        return _failed(solution, "solver returned non-finite values", description)
    main = {b.index for c in program.constraints for b in c.blocks}
    checks: list[GramCheck] = []
    ok = True
    reasons: list[str] = []
    # Multiplier Gram matrices: verifiably PSD, shifting the diagonal where needed.
    for block in program.gram_blocks:
        if block.index in main or block.size == 0:
            continue
        q = grams[block.index]
        eig = float(np.linalg.eigvalsh(q)[0])
        shift = 0.0
        if not verified_positive_definite(q):
            allowance = cholesky_error_allowance(q, 0.0)
            shift = max(0.0, -eig) + 2.0 * allowance + 1e-14 * max(1.0, float(np.max(np.abs(np.diag(q)))))
            q = q + shift * np.eye(block.size)
            grams[block.index] = q
        passed = verified_positive_definite(q)
        checks.append(
            GramCheck(
                block.name,
                block.size,
                float(np.linalg.eigvalsh(q)[0]),
                0.0,
                cholesky_error_allowance(q, 0.0),
                shift,
                passed,
                "" if passed else f"multiplier Gram not PSD (min eig {eig:.3g})",
            )
        )
        if not passed:
            ok = False
            reasons.append(f"{block.name}: multiplier Gram not PSD (min eig {eig:.3g})")
    exact_free: list[Fraction] = [Fraction(float(v)) for v in free]
    cached = _repair_unabsorbable(program, exact_free, grams)
    for ci, con in enumerate(program.constraints):
        # The repair's residuals are reused when it changed no free value (the same exact computation).
        value = cached[ci][0] if cached is not None else con.expr.evaluate(exact_free, grams)
        if con.gram is None:
            if not value.is_zero():
                worst = max(abs(float(c)) for c in value.terms.values())
                ok = False
                reasons.append(f"{con.name}: equality residual {worst:.3g} != 0")
            continue
        # a block-diagonal Gram matrix is checked as one matrix (zeros off its blocks)
        block = _combined_block(con)
        q = _combined_gram(con, grams)
        residual = (
            cached[ci][1] if cached is not None else value - gram_polynomial(block.basis, q, program.nvars)
        )
        tau, unabsorbed = residual_bound(residual, block.basis)
        if block.size == 0:
            passed = residual.is_zero()
            reason = "" if passed else f"{con.name}: non-zero polynomial with empty Gram basis"
            checks.append(GramCheck(con.name, 0, math.inf, tau, 0.0, 0.0, passed, reason))
        else:
            eig = float(np.linalg.eigvalsh(q)[0])
            allowance = cholesky_error_allowance(q, tau) if math.isfinite(tau) else math.inf
            passed = unabsorbed is None and verified_positive_definite(q, tau)
            if unabsorbed is not None:
                reason = f"{con.name}: residual on monomial {unabsorbed} outside the Gram basis"
            elif not passed:
                reason = (
                    f"{con.name}: min eig {eig:.3g} < residual bound {tau:.3g} + allowance {allowance:.2g}"
                )
            else:
                reason = ""
            checks.append(GramCheck(con.name, block.size, eig, tau, allowance, 0.0, passed, reason))
        if not passed:
            ok = False
            reasons.append(checks[-1].reason)
        if not (value.exact and all(t.multiplier.exact for t in con.expr.gram_terms)):
            ok = False
            reasons.append(f"{con.name}: input coefficients were rounded (irrational constants)")
    # LMI constraints F0 + sum y_k F_k >= 0: evaluated exactly at the (exact) free values, rounded once,
    # and accepted only if verifiably positive definite with the rounding absorbed.
    for i, (f0, terms) in enumerate(program.lmis):
        lmi_ok, lmi_check = _validate_lmi(i, f0, terms, exact_free)
        checks.append(lmi_check)
        if not lmi_ok:
            ok = False
            reasons.append(lmi_check.reason)
    if ok:
        log.debug("certificate proved: %s", description)
    return Certificate(
        status="proved" if ok else "numerical",
        reason="; ".join(reasons),
        solver=solution.solver,
        solver_status=solution.status,
        checks=tuple(checks),
        free_values=np.array([float(v) for v in exact_free]),
        gram_values=tuple(grams),
        description=description,
        exact_free_values=tuple(exact_free),
    )


def _validate_lmi(
    index: int, f0: npt.NDArray[np.float64], terms: Any, free: list[Fraction]
) -> tuple[bool, GramCheck]:
    """Check one LMI of the program exactly: ``F = F0 + sum_k y_k F_k`` must be positive definite.

    ``F`` is summed in exact fractions (its data are binary floats, the free values exact), symmetrised,
    rounded once to float64 (at most half an ulp per entry), and accepted iff it is verifiably positive
    definite with that rounding (Frobenius bound) as the margin ``tau``.
    """
    n = f0.shape[0]
    exact = [[Fraction(float(f0[r, c])) for c in range(n)] for r in range(n)]
    for block, mats in terms:
        for k, mk in enumerate(mats):
            yk = free[block.start + k]
            if yk == 0:
                continue
            for r in range(n):
                for c in range(n):
                    if mk[r, c] != 0:
                        exact[r][c] += yk * Fraction(float(mk[r, c]))
    sym = [[(exact[r][c] + exact[c][r]) / 2 for c in range(n)] for r in range(n)]
    F = np.array([[float(v) for v in row] for row in sym])
    tau = float(np.sqrt(np.sum((np.spacing(np.abs(F)) / 2) ** 2)))
    eig = float(np.linalg.eigvalsh(F)[0]) if n else math.inf
    passed = n == 0 or verified_positive_definite(F, tau)
    reason = "" if passed else f"LMI {index}: min eig {eig:.3g} not verifiably > rounding bound {tau:.2g}"
    allowance = cholesky_error_allowance(F, tau) if n else 0.0
    return passed, GramCheck(f"lmi_{index}", n, eig, tau, allowance, 0.0, passed, reason)


def _solve_exact(rows: list[list[Fraction]], rhs: list[Fraction]) -> list[Fraction] | None:
    """One exact solution of ``rows @ d = rhs`` (Gauss-Jordan in fractions), None if inconsistent."""
    m = len(rows)
    n = len(rows[0]) if rows else 0
    a = [[*r, b] for r, b in zip(rows, rhs, strict=True)]
    pivots: list[int] = []
    r = 0
    for c in range(n):
        piv = next((i for i in range(r, m) if a[i][c] != 0), None)
        if piv is None:
            continue
        a[r], a[piv] = a[piv], a[r]
        inv = 1 / a[r][c]
        a[r] = [v * inv for v in a[r]]
        for i in range(m):
            if i != r and a[i][c] != 0:
                fac = a[i][c]
                a[i] = [vi - fac * vr for vi, vr in zip(a[i], a[r], strict=True)]
        pivots.append(c)
        r += 1
        if r == m:
            break
    if any(all(v == 0 for v in a[i][:n]) and a[i][n] != 0 for i in range(m)):
        return None
    sol = [Fraction(0)] * n
    for i, c in enumerate(pivots):
        sol[c] = a[i][n]
    return sol


def _combined_block(con: SOSConstraint) -> GramBlock:
    """The constraint's Gram block, or its diagonal blocks joined into one (bases concatenated)."""
    assert con.gram is not None
    if not con.extra:
        return con.gram
    basis = tuple(m for b in con.blocks for m in b.basis)
    return GramBlock(con.gram.name, con.gram.index, basis)


def _combined_gram(con: SOSConstraint, grams: Sequence[npt.NDArray[np.float64]]) -> npt.NDArray[np.float64]:
    """The constraint's Gram matrix: its block, or the block-diagonal matrix of its blocks."""
    assert con.gram is not None
    if not con.extra:
        return grams[con.gram.index]
    return np.asarray(scipy.linalg.block_diag(*[grams[b.index] for b in con.blocks]), dtype=np.float64)


def _repair_unabsorbable(
    program: SOSProgram, free: list[Fraction], grams: list[npt.NDArray[np.float64]]
) -> list[tuple[Polynomial, Polynomial]] | None:
    """Cancel residual coefficients that no Gram entry can absorb by an exact change of the free decisions.

    Such coefficients (monomials outside every Gram position, e.g. a linear term cancelled by an equality
    multiplier, or a coefficient identity such as ``4 c_40 = 2 c_02`` forced by the Newton basis) hold in the
    solver's answer only to rounding. One exact linear system over all constraints, in fractions, gives a
    correction of the free decisions; every residual is then recomputed exactly from the corrected values,
    so the correction can only help a check pass if the resulting identity is genuinely satisfied.

    Returns the exact ``(value, residual)`` of each constraint at the unchanged free values, or None when
    the free values were changed (the caller then recomputes them).
    """
    rows: list[dict[int, Fraction]] = []
    rhs: list[Fraction] = []
    cache: list[tuple[Polynomial, Polynomial]] = []
    for con in program.constraints:
        basis = _combined_block(con).basis if con.gram is not None else ()
        counts = _pair_counts(basis)
        plain = con.expr.evaluate(free, grams)
        value = plain
        if con.gram is not None:
            value = value - gram_polynomial(basis, _combined_gram(con, grams), program.nvars)
        cache.append((plain, value))
        bad = [m for m in value.terms if m not in counts]
        if not bad:
            continue
        merged: dict[int, Polynomial] = {}
        for t in con.expr.free_terms:
            for k, p in enumerate(t.polys):
                idx = t.block.start + k
                merged[idx] = merged[idx] + p if idx in merged else p
        for m in bad:
            row = {idx: p.coefficient(m) for idx, p in merged.items() if p.coefficient(m) != 0}
            if row:
                rows.append(row)
                rhs.append(-value.terms[m])
    if not rows:
        return cache
    cols = sorted({c for r in rows for c in r})
    dense = [[r.get(c, Fraction(0)) for c in cols] for r in rows]
    delta = _solve_exact(dense, rhs)
    if delta is None:
        log.debug("exact repair of %d unabsorbable coefficients is inconsistent", len(rows))
        return cache
    changed = False
    for c, d in zip(cols, delta, strict=True):
        if d != 0:
            free[c] = free[c] + d
            changed = True
    return None if changed else cache
