"""Sum-of-squares programs with Gram matrices in cvxpy.

A program holds decision blocks (free scalars, free polynomial coefficients and Gram matrices) and
polynomial constraints whose coefficients are affine in the decisions. A polynomial with affine coefficients
is a :class:`LinPoly`: an exact known part plus terms ``sum_k y_k P_k(x)`` (free block ``y``, known exact
polynomials ``P_k``) and ``g(x) z(x)^T Q z(x)`` (Gram block ``Q``, known multiplier ``g``). Keeping this
structure (instead of only the float matrices handed to the solver) lets
:mod:`workbench.lyapunov.certificate` re-expand every constraint in exact rational arithmetic from the
rounded solver values.

Coefficient matching is assembled once per program as one sparse system: every constraint ``L = 0``
(including ``L - z^T Q z = 0`` for ``L`` SOS) contributes one block of rows, one row a monomial, and the
whole program gets a single cvxpy equality ``sum_i A_i vec(Q_i) + B y == b`` with ``A_i`` and ``B`` in
``scipy.sparse`` format.

Gram basis reduction
--------------------
For ``L`` SOS, only monomials in half the Newton polytope of ``L`` can appear in ``z`` (Reznick). The
default ``basis="prune"`` uses a linear-programming-free over-approximation of that set, then removes
monomials that cannot carry weight:

1. total-degree and per-variable bounds: ``ceil(min/2) <= deg <= floor(max/2)`` over the structural support
   of ``L`` (the monomials whose coefficient is not identically zero for every decision value);
2. diagonal pruning (Löfberg 2009, "Pre- and post-processing sum-of-squares programs"): if ``2 m`` is not in
   the support and is not the sum of two other basis monomials, then ``Q_mm = 0``, hence (PSD) the row of
   ``m`` vanishes and ``m`` is dropped; repeated until nothing changes.

``basis="newton"`` additionally keeps only monomials ``m`` with ``2 m`` in the convex hull of the support,
decided exactly for each candidate by a small feasibility LP (``scipy.optimize.linprog``), then applies
step 2. Both are sound (they never remove a monomial that a Gram representation needs).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Literal

import cvxpy as cp
import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.optimize import linprog

from workbench.lyapunov.polynomial import Monomial, Polynomial, monomials_up_to
from workbench.lyapunov.sign_symmetry import SignSymmetry

__all__ = [
    "FreeBlock",
    "GramBlock",
    "LinPoly",
    "SOSConstraint",
    "SOSProgram",
    "SOSSolution",
    "newton_basis",
    "quadratic_lyapunov_lmi",
]

log = logging.getLogger(__name__)

Sense = Literal["min", "max"]
BasisMethod = Literal["prune", "newton"]


@dataclass(frozen=True)
class FreeBlock:
    """A block of free scalar decisions (``size`` entries starting at ``start`` of the free vector)."""

    name: str
    index: int
    start: int
    size: int


@dataclass(frozen=True)
class GramBlock:
    """A symmetric positive semidefinite Gram matrix over the monomial basis ``basis``."""

    name: str
    index: int
    basis: tuple[Monomial, ...]

    @property
    def size(self) -> int:
        """Side length of the Gram matrix."""
        return len(self.basis)


@dataclass(frozen=True)
class _FreeTerm:
    block: FreeBlock
    polys: tuple[Polynomial, ...]


@dataclass(frozen=True)
class _GramTerm:
    block: GramBlock
    multiplier: Polynomial


@dataclass(frozen=True)
class LinPoly:
    """A polynomial in ``x`` whose coefficients are affine in the program decisions.

    ``value = known + sum(free terms) + sum(gram terms)``; all known parts are exact polynomials.
    """

    nvars: int
    known: Polynomial
    free_terms: tuple[_FreeTerm, ...] = ()
    gram_terms: tuple[_GramTerm, ...] = ()

    @classmethod
    def from_polynomial(cls, p: Polynomial) -> LinPoly:
        """A LinPoly without decisions."""
        return cls(p.nvars, p)

    def __add__(self, other: LinPoly | Polynomial) -> LinPoly:
        o = other if isinstance(other, LinPoly) else LinPoly.from_polynomial(other)
        if o.nvars != self.nvars:
            raise ValueError("LinPolys in different numbers of variables")
        return LinPoly(
            self.nvars, self.known + o.known, self.free_terms + o.free_terms, self.gram_terms + o.gram_terms
        )

    def __neg__(self) -> LinPoly:
        return self.scale(-1)

    def __sub__(self, other: LinPoly | Polynomial) -> LinPoly:
        o = other if isinstance(other, LinPoly) else LinPoly.from_polynomial(other)
        return self + (-o)

    def scale(self, factor: float | int | Fraction) -> LinPoly:
        """Multiply by a constant."""
        return self.times(Polynomial.constant(self.nvars, factor))

    def times(self, g: Polynomial) -> LinPoly:
        """Multiply by a known polynomial ``g``."""
        return LinPoly(
            self.nvars,
            self.known * g,
            tuple(_FreeTerm(t.block, tuple(p * g for p in t.polys)) for t in self.free_terms),
            tuple(_GramTerm(t.block, t.multiplier * g) for t in self.gram_terms),
        )

    def lie_derivative(self, f: Sequence[Polynomial]) -> LinPoly:
        """``grad(self) . f`` (only for LinPolys without Gram terms)."""
        if self.gram_terms:
            raise ValueError("the Lie derivative of a Gram (SOS) term is not supported")
        return LinPoly(
            self.nvars,
            self.known.lie_derivative(f),
            tuple(_FreeTerm(t.block, tuple(p.lie_derivative(f) for p in t.polys)) for t in self.free_terms),
        )

    def evaluate(self, free_values: Any, gram_values: Sequence[npt.ArrayLike]) -> Polynomial:
        """Exact polynomial for given decision values (floats taken as exact rationals; a list may hold
        ``Fraction`` entries)."""
        y = free_values if isinstance(free_values, list) else np.asarray(free_values, dtype=np.float64)
        acc: dict[Monomial, Fraction] = dict(self.known.terms)
        exact = self.known.exact
        for t in self.free_terms:
            for k, p in enumerate(t.polys):
                raw = y[t.block.start + k]
                v = raw if isinstance(raw, Fraction) else Fraction(float(raw))
                if v == 0:
                    continue
                exact = exact and p.exact
                for m, c in p.terms.items():
                    acc[m] = acc.get(m, Fraction(0)) + v * c
        for gt in self.gram_terms:
            gram = gram_polynomial(gt.block.basis, np.asarray(gram_values[gt.block.index]), self.nvars)
            prod = gram * gt.multiplier
            exact = exact and gt.multiplier.exact
            for m, c in prod.terms.items():
                acc[m] = acc.get(m, Fraction(0)) + c
        return Polynomial(self.nvars, acc, exact)

    def structural_support(self) -> set[Monomial]:
        """Monomials whose coefficient is not identically zero as a function of the decisions."""
        supp: dict[Monomial, bool] = {m: True for m in self.known.terms}
        for t in self.free_terms:
            for p in t.polys:
                supp.update(dict.fromkeys(p.terms, True))
        for gt in self.gram_terms:
            z = np.array(gt.block.basis, dtype=np.int64).reshape(len(gt.block.basis), self.nvars)
            pair = (z[:, None, :] + z[None, :, :]).reshape(-1, self.nvars)
            for e in gt.multiplier.terms:
                for row in np.unique(pair + np.array(e, dtype=np.int64), axis=0):
                    supp[tuple(int(v) for v in row)] = True
        return set(supp)

    @property
    def degree(self) -> int:
        """Largest total degree in the structural support."""
        return max((sum(m) for m in self.structural_support()), default=-1)


def gram_polynomial(basis: Sequence[Monomial], gram: npt.ArrayLike, nvars: int) -> Polynomial:
    """Exact ``z^T Q z`` for the monomial vector ``z = basis`` and a float Gram matrix (taken exactly)."""
    q = np.asarray(gram, dtype=np.float64)
    # Floats are dyadic rationals n / 2^e: each coefficient is summed exactly in integers over the largest
    # denominator of its group and turned into one Fraction (no per-entry Fraction arithmetic).
    parts: dict[Monomial, list[tuple[int, int]]] = {}
    k = len(basis)
    for i in range(k):
        bi = basis[i]
        row = q[i].tolist()
        for j in range(k):
            v = row[j]
            if v == 0.0:
                continue
            m = tuple(a + b for a, b in zip(bi, basis[j], strict=True))
            parts.setdefault(m, []).append(v.as_integer_ratio())
    acc: dict[Monomial, Fraction] = {}
    for m, ratios in parts.items():
        den = max(d for _, d in ratios)  # a power of two: every d divides it
        acc[m] = Fraction(sum(num * (den // d) for num, d in ratios), den)
    return Polynomial(nvars, acc)


@dataclass(frozen=True)
class SOSConstraint:
    """``expr - z^T Q z = 0`` with ``Q = gram`` PSD, i.e. ``expr`` is SOS (``gram`` None: ``expr = 0``).

    ``extra`` holds further diagonal blocks of the same Gram matrix (a block-diagonal ``Q`` over the
    concatenated bases, e.g. one block per monomial class of a symmetry): ``expr = sum_k z_k^T Q_k z_k``.
    """

    name: str
    expr: LinPoly
    gram: GramBlock | None
    extra: tuple[GramBlock, ...] = ()

    @property
    def blocks(self) -> tuple[GramBlock, ...]:
        """Every diagonal block of this constraint's Gram matrix (empty for an equality)."""
        return () if self.gram is None else (self.gram, *self.extra)


@dataclass(frozen=True)
class SOSSolution:
    """Outcome of one solver call (numerical only: see :mod:`workbench.lyapunov.certificate`).

    Attributes
    ----------
    status : str
        Solver status string as reported by cvxpy (``"optimal"``, ``"infeasible"``, ...).
    solver : str
        Solver that produced the status.
    objective : float or None
        Objective value.
    free_values : numpy.ndarray
        The free decision vector.
    gram_values : tuple of numpy.ndarray
        Gram matrices, symmetrised, in block order.
    assembly_time_s, solve_time_s, solver_time_s : float
        Wall time of the sparse assembly plus cvxpy problem construction; wall time of ``Problem.solve``
        (cvxpy canonicalisation plus solver); time reported by the solver itself. All in s.
    n_rows : int
        Rows of the coefficient-matching system.
    messages : tuple of str
        Fallback history.
    """

    status: str
    solver: str
    objective: float | None
    free_values: npt.NDArray[np.float64]
    gram_values: tuple[npt.NDArray[np.float64], ...]
    assembly_time_s: float
    solve_time_s: float
    solver_time_s: float
    n_rows: int
    messages: tuple[str, ...] = ()

    @property
    def solved(self) -> bool:
        """True if the solver claims an (approximately) optimal point; not a proof."""
        return self.status in ("optimal", "optimal_inaccurate")


def _mono_keys(monos: npt.NDArray[np.int64], radix: int) -> npt.NDArray[np.int64]:
    """Encode exponent rows as integers (mixed radix); the caller guarantees no overflow."""
    keys = np.zeros(monos.shape[0], dtype=np.int64)
    for j in range(monos.shape[1]):
        keys = keys * radix + monos[:, j]
    return keys


def _poly_arrays(p: Polynomial) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    if p.is_zero():
        return np.zeros((0, p.nvars), dtype=np.int64), np.zeros(0)
    return p.exponents, p.coefficients


def newton_basis(
    support: set[Monomial] | Sequence[Monomial], nvars: int, method: BasisMethod = "prune"
) -> list[Monomial]:
    """Monomial basis for a Gram representation of a polynomial with the given structural support.

    Parameters
    ----------
    support : set of tuple of int
        Monomials whose coefficients may be non-zero.
    nvars : int
        Number of variables.
    method : {"prune", "newton"}
        ``"prune"``: degree bounds plus diagonal pruning (LP-free); ``"newton"``: exact half Newton polytope
        by one LP per candidate, then diagonal pruning. See the module notes.

    Returns
    -------
    list of tuple of int
        The basis (graded order). Empty if the support is empty.
    """
    supp = sorted(set(support))
    if not supp:
        return []
    s_arr = np.array(supp, dtype=np.int64).reshape(len(supp), nvars)
    tot = s_arr.sum(axis=1)
    lo_tot, hi_tot = math.ceil(int(tot.min()) / 2), int(tot.max()) // 2
    lo_var = np.ceil(s_arr.min(axis=0) / 2).astype(np.int64)
    hi_var = s_arr.max(axis=0) // 2
    cands = [
        m
        for m in monomials_up_to(nvars, hi_tot, lo_tot)
        if all(lo_var[i] <= m[i] <= hi_var[i] for i in range(nvars))
    ]
    if method == "newton" and cands:
        kept = []
        a_eq = np.vstack([s_arr.T.astype(float), np.ones((1, len(supp)))])
        for m in cands:
            b_eq = np.concatenate([2.0 * np.array(m, dtype=float), [1.0]])
            res = linprog(np.zeros(len(supp)), A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
            if res.status == 0:
                kept.append(m)
        cands = kept
    supp_set = set(supp)
    basis = list(cands)
    while True:
        arr = np.array(basis, dtype=np.int64).reshape(len(basis), nvars)
        pair_counts: dict[Monomial, int] = {}
        for i in range(len(basis)):
            sums = arr[i] + arr[i + 1 :]
            for row in sums:
                key = tuple(int(v) for v in row)
                pair_counts[key] = pair_counts.get(key, 0) + 1
        keep = [
            m for m in basis if tuple(2 * v for v in m) in supp_set or tuple(2 * v for v in m) in pair_counts
        ]
        if len(keep) == len(basis):
            return basis
        basis = keep


class SOSProgram:
    """Builder for an SOS program in ``nvars`` indeterminates.

    Parameters
    ----------
    nvars : int
        Number of polynomial indeterminates.
    basis_method : {"prune", "newton"}
        Gram basis reduction (module notes).
    """

    def __init__(
        self, nvars: int, basis_method: BasisMethod = "prune", symmetry: SignSymmetry | None = None
    ) -> None:
        self.nvars = nvars
        self.basis_method: BasisMethod = basis_method
        #: Sign symmetries of every fixed polynomial of the program (:mod:`workbench.lyapunov.sign_symmetry`):
        #: :meth:`add_sos` splits its Gram matrix by monomial class, :meth:`sos_multiplier` and
        #: :meth:`invariant_basis` build invariant multipliers. The caller checks the invariance.
        self.symmetry = symmetry
        self.free_blocks: list[FreeBlock] = []
        self.gram_blocks: list[GramBlock] = []
        self.constraints: list[SOSConstraint] = []
        self.lmis: list[
            tuple[npt.NDArray[np.float64], list[tuple[FreeBlock, list[npt.NDArray[np.float64]]]]]
        ] = []
        self._n_free = 0
        self._objective: tuple[Sense, list[tuple[FreeBlock, npt.NDArray[np.float64]]]] | None = None
        self._gram_margin: float | None = None
        self._gram_floor = 0.0
        #: The cvxpy problem of the last :meth:`solve` (for inspection).
        self.last_problem: cp.Problem | None = None

    # -- decisions -----------------------------------------------------------------------------------------
    def new_free(self, size: int, name: str = "y") -> FreeBlock:
        """Add a block of ``size`` free scalars."""
        block = FreeBlock(name, len(self.free_blocks), self._n_free, size)
        self.free_blocks.append(block)
        self._n_free += size
        return block

    def scalar(self, block: FreeBlock, k: int = 0) -> LinPoly:
        """The constant polynomial ``y_k`` of a free block."""
        polys = tuple(Polynomial.constant(self.nvars, 1 if i == k else 0) for i in range(block.size))
        return LinPoly(self.nvars, Polynomial(self.nvars), (_FreeTerm(block, polys),))

    def new_free_poly(self, basis: Sequence[Monomial], name: str = "lambda") -> tuple[LinPoly, FreeBlock]:
        """A polynomial with free coefficients on the monomials ``basis``."""
        block = self.new_free(len(basis), name)
        polys = tuple(Polynomial(self.nvars, {tuple(m): Fraction(1)}) for m in basis)
        return LinPoly(self.nvars, Polynomial(self.nvars), (_FreeTerm(block, polys),)), block

    def new_gram(self, basis: Sequence[Monomial], name: str = "Q") -> GramBlock:
        """A PSD Gram matrix over ``basis``."""
        block = GramBlock(name, len(self.gram_blocks), tuple(tuple(m) for m in basis))
        self.gram_blocks.append(block)
        return block

    def sos_multiplier(self, basis: Sequence[Monomial], name: str = "sigma") -> LinPoly:
        """An SOS polynomial over ``basis``: one Gram block, or one per monomial class under the symmetry.

        Its value at a solution is :meth:`LinPoly.evaluate` (the blocks are not returned).
        """
        if self.symmetry is None:
            return self.new_sos_poly(basis, name)[0]
        parts = self.symmetry.split(basis)
        if not parts:
            return self.new_sos_poly([], name)[0]
        total = self.new_sos_poly(parts[0], f"{name}_c0")[0]
        for k, part in enumerate(parts[1:], start=1):
            total = total + self.new_sos_poly(part, f"{name}_c{k}")[0]
        return total

    def invariant_basis(self, basis: Sequence[Monomial]) -> list[Monomial]:
        """``basis`` restricted to the invariant monomials (all of it without a symmetry): the monomials of a
        free multiplier of an invariant polynomial (the group average of any other multiplier is one)."""
        return [tuple(m) for m in basis] if self.symmetry is None else self.symmetry.invariant(basis)

    def new_sos_poly(self, basis: Sequence[Monomial], name: str = "sigma") -> tuple[LinPoly, GramBlock]:
        """An SOS polynomial ``z^T Q z`` (a multiplier) over the monomial vector ``basis``."""
        block = self.new_gram(basis, name)
        one = Polynomial.constant(self.nvars, 1)
        return LinPoly(self.nvars, Polynomial(self.nvars), (), (_GramTerm(block, one),)), block

    # -- constraints -----------------------------------------------------------------------------------
    def add_sos(
        self,
        expr: LinPoly,
        name: str = "sos",
        basis: Sequence[Monomial] | None = None,
        blocks: Sequence[Sequence[Monomial]] | None = None,
    ) -> GramBlock:
        """Constrain ``expr`` to be a sum of squares; returns its (first) Gram block.

        ``blocks`` (instead of ``basis``) makes the Gram matrix block-diagonal, one PSD block per basis;
        under the program's symmetry the basis is split by monomial class that way.
        """
        if blocks is None and self.symmetry is not None:
            if basis is None:
                basis = newton_basis(expr.structural_support(), self.nvars, self.basis_method)
            blocks, basis = self.symmetry.split(basis), None
        if blocks is not None:
            if basis is not None:
                raise ValueError("add_sos: give basis or blocks, not both")
            parts = [tuple(tuple(m) for m in b) for b in blocks] or [()]
            gram = self.new_gram(parts[0], f"Q_{name}")
            extra = tuple(self.new_gram(b, f"Q_{name}_b{k}") for k, b in enumerate(parts[1:], start=1))
            self.constraints.append(SOSConstraint(name, expr, gram, extra))
            return gram
        if basis is None:
            basis = newton_basis(expr.structural_support(), self.nvars, self.basis_method)
        gram = self.new_gram(basis, f"Q_{name}")
        self.constraints.append(SOSConstraint(name, expr, gram))
        return gram

    def add_equality(self, expr: LinPoly, name: str = "eq") -> None:
        """Constrain every coefficient of ``expr`` to zero."""
        self.constraints.append(SOSConstraint(name, expr, None))

    def add_lmi(
        self, f0: npt.ArrayLike, terms: Sequence[tuple[FreeBlock, Sequence[npt.ArrayLike]]] = ()
    ) -> None:
        """Add the LMI ``F0 + sum_k y_k F_k >= 0`` (PSD) over free blocks (``F_k`` one per block entry)."""
        mats = [(b, [np.asarray(m, dtype=np.float64) for m in ms]) for b, ms in terms]
        for b, ms in mats:
            if len(ms) != b.size:
                raise ValueError(f"block {b.name} has {b.size} entries, got {len(ms)} matrices")
        self.lmis.append((np.asarray(f0, dtype=np.float64), mats))

    def set_objective(self, sense: Sense, terms: Sequence[tuple[FreeBlock, npt.ArrayLike]]) -> None:
        """Linear objective ``sum c^T y_block`` over free blocks."""
        self._objective = (sense, [(b, np.asarray(c, dtype=np.float64).reshape(b.size)) for b, c in terms])

    def set_gram_floor(self, floor: float) -> None:
        """Require every Gram matrix ``Q - floor I`` PSD (``floor >= 0``): an optimum keeps an interior
        margin, and its rounded point can pass exact validation without a re-solve."""
        if floor < 0:
            raise ValueError(f"gram floor must be >= 0, got {floor}")
        self._gram_floor = float(floor)

    def maximize_gram_margin(self, cap: float = 1.0) -> None:
        """Feasibility with an interior point: maximise ``t <= cap`` with every Gram ``Q - t I`` PSD.

        Used to re-solve with fixed data so that rounded Gram matrices keep a positive margin.
        """
        self._gram_margin = cap

    # -- assembly --------------------------------------------------------------------------------------
    def _triplets(
        self, expr: LinPoly, grams_of: Sequence[GramBlock], gram_offsets: list[int]
    ) -> tuple[list[npt.NDArray[np.int64]], list[npt.NDArray[np.int64]], list[npt.NDArray[np.float64]]]:
        """(monomials, global column, value) triplets of ``expr - z^T Q z``; column -1 is the constant."""
        monos, cols, vals = [], [], []
        m, c = _poly_arrays(expr.known)
        monos.append(m)
        cols.append(np.full(len(c), -1, dtype=np.int64))
        vals.append(c)
        for t in expr.free_terms:
            for k, p in enumerate(t.polys):
                m, c = _poly_arrays(p)
                monos.append(m)
                cols.append(np.full(len(c), t.block.start + k, dtype=np.int64))
                vals.append(c)
        grams = [(gt.block, gt.multiplier) for gt in expr.gram_terms]
        grams += [(g, Polynomial.constant(self.nvars, -1)) for g in grams_of]
        for block, mult in grams:
            k = block.size
            if k == 0:
                continue
            z = np.array(block.basis, dtype=np.int64).reshape(k, self.nvars)
            pair = (z[:, None, :] + z[None, :, :]).reshape(k * k, self.nvars)
            # cp.vec is column-major: entry (i, j) sits at i + j k.
            ii, jj = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
            col = self._n_free + gram_offsets[block.index] + (ii + jj * k).reshape(-1)
            gm, gc = _poly_arrays(mult)
            for e, coef in zip(gm, gc, strict=True):
                monos.append(pair + e)
                cols.append(col)
                vals.append(np.full(k * k, coef))
        return monos, cols, vals

    def assemble(self) -> tuple[sp.csr_matrix, npt.NDArray[np.float64], list[int]]:
        """Sparse coefficient matching ``M [y; vec(Q_1); ...] = b`` for all constraints at once.

        Returns
        -------
        M : scipy.sparse.csr_matrix
            Rows: (constraint, monomial) pairs; columns: free vector then each ``vec(Q_i)``.
        b : numpy.ndarray
            Right-hand side (minus the known coefficients).
        gram_offsets : list of int
            Column offset of each Gram block after the free vector.
        """
        rows, cols, vals, rhs, gram_offsets, n_cols = self.assemble_triplets()
        mat = sp.csr_matrix((vals, (rows, cols)), shape=(len(rhs), n_cols))
        return mat, rhs, gram_offsets

    def assemble_triplets(
        self,
    ) -> tuple[
        npt.NDArray[np.int64],
        npt.NDArray[np.int64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        list[int],
        int,
    ]:
        """:meth:`assemble` as duplicate-free non-zero triplets ``(rows, cols, vals, b, gram_offsets,
        n_cols)`` (numpy only; rows that read ``0 = 0`` dropped)."""
        gram_offsets, off = [], 0
        for g in self.gram_blocks:
            gram_offsets.append(off)
            off += g.size * g.size
        n_cols = self._n_free + off
        rows_all, cols_all, vals_all, const_rows, const_vals = [], [], [], [], []
        row0 = 0
        for con in self.constraints:
            monos, cols, vals = self._triplets(con.expr, con.blocks, gram_offsets)
            mono = np.vstack([m for m in monos if len(m)]) if any(len(m) for m in monos) else None
            if mono is None:
                continue
            col = np.concatenate(cols)
            val = np.concatenate(vals)
            radix = int(mono.max()) + 1
            if radix**self.nvars >= 2**62:
                _, inv = np.unique(mono, axis=0, return_inverse=True)
            else:
                _, inv = np.unique(_mono_keys(mono, radix), return_inverse=True)
            inv = inv.reshape(-1)
            n_rows = int(inv.max()) + 1
            is_const = col < 0
            rows_all.append(row0 + inv[~is_const])
            cols_all.append(col[~is_const])
            vals_all.append(val[~is_const])
            const_rows.append(row0 + inv[is_const])
            const_vals.append(val[is_const])
            row0 += n_rows
        rhs = np.zeros(row0)
        if not rows_all:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, np.zeros(0), rhs, gram_offsets, n_cols
        np.add.at(rhs, np.concatenate(const_rows), -np.concatenate(const_vals))
        r = np.concatenate(rows_all).astype(np.int64)
        c = np.concatenate(cols_all).astype(np.int64)
        v = np.concatenate(vals_all).astype(np.float64)
        # Sum duplicates, drop exact zeros (cancelled entries).
        key, inv = np.unique(r * max(n_cols, 1) + c, return_inverse=True)
        v = np.bincount(inv.reshape(-1), weights=v, minlength=len(key)).astype(np.float64)
        nz = v != 0
        key, v = key[nz], v[nz]
        r, c = key // max(n_cols, 1), key % max(n_cols, 1)
        # Rows that are identically 0 = 0 (cancelled monomials) carry no information.
        has = np.zeros(row0, dtype=bool)
        has[r] = True
        if np.any(~has & (rhs != 0)):
            bad = int(np.flatnonzero(~has & (rhs != 0))[0])
            log.debug("row %d is 0 = %g: program infeasible by structure", bad, rhs[bad])
        keep = has | (rhs != 0)
        if not keep.all():
            new_index = np.cumsum(keep) - 1
            r = new_index[r]
            rhs = rhs[keep]
        return r, c, v, rhs, gram_offsets, n_cols

    # -- solve -----------------------------------------------------------------------------------------
    def solve(
        self, solver: str = "CLARABEL", fallback: str | None = "SCS", **solver_opts: Any
    ) -> SOSSolution:
        """Assemble, solve with ``solver`` (fallback on solver error or inaccurate status) and return values.

        Parameters
        ----------
        solver : str
            cvxpy solver name (default Clarabel), or ``"CLARABEL_DIRECT"`` for Clarabel through its own API
            without cvxpy (:mod:`workbench.lyapunov.clarabel_program`; no fallback, ``solver_opts`` are
            Clarabel settings).
        fallback : str or None
            Second solver (default SCS) tried on a solver error or an ``*_inaccurate`` status.
        **solver_opts
            Passed to ``Problem.solve``.

        Returns
        -------
        SOSSolution
            Never raises on solver failure: the status string says what happened.
        """
        if solver == "CLARABEL_DIRECT":
            from workbench.lyapunov.clarabel_program import (
                solve_clarabel_direct,  # import here: clarabel_program imports sos
            )

            return solve_clarabel_direct(self, **solver_opts)
        t0 = time.perf_counter()
        mat, rhs, gram_offsets = self.assemble()
        y = cp.Variable(self._n_free) if self._n_free else None
        qs: list[Any] = []
        cons: list[Any] = []
        margin = cp.Variable() if self._gram_margin is not None else None
        for g in self.gram_blocks:
            q = cp.Variable((g.size, g.size), symmetric=True) if g.size else None
            qs.append(q)
            if q is not None:
                if margin is not None:
                    cons.append(q - margin * np.eye(g.size) >> 0)
                else:
                    cons.append(q - self._gram_floor * np.eye(g.size) >> 0 if self._gram_floor else q >> 0)
        lhs: Any = 0
        if y is not None:
            lhs = lhs + mat[:, : self._n_free] @ y
        for g, q in zip(self.gram_blocks, qs, strict=True):
            if q is not None:
                c0 = self._n_free + gram_offsets[g.index]
                lhs = lhs + mat[:, c0 : c0 + g.size * g.size] @ cp.vec(q, order="F")
        if mat.shape[0]:
            cons.append(lhs == rhs)
        for f0, terms in self.lmis:
            expr: Any = f0
            for b, ms in terms:
                assert y is not None
                for k, mk in enumerate(ms):
                    expr = expr + y[b.start + k] * mk
            cons.append(0.5 * (expr + expr.T) >> 0)
        objective: Any = cp.Minimize(0)
        if margin is not None:
            assert self._gram_margin is not None
            cons.append(margin <= self._gram_margin)
            objective = cp.Maximize(margin)
        elif self._objective is not None:
            sense, terms_ = self._objective
            assert y is not None
            lin = sum(c @ y[b.start : b.start + b.size] for b, c in terms_)
            objective = cp.Minimize(lin) if sense == "min" else cp.Maximize(lin)
        problem = cp.Problem(objective, cons)
        self.last_problem = problem
        assembly = time.perf_counter() - t0

        messages: list[str] = []
        used = solver
        status, solver_time = self._run(problem, solver, solver_opts, messages)
        inaccurate = status is None or status.endswith("_inaccurate") or status == "solver_error"
        if inaccurate and fallback is not None:
            first = status
            status_fb, time_fb = self._run(problem, fallback, {}, messages)
            if status_fb in ("optimal", "infeasible", "unbounded") or first is None:
                used, status, solver_time = fallback, status_fb, time_fb
            else:
                status, solver_time = self._run(problem, solver, solver_opts, messages)
        solve_wall = time.perf_counter() - t0 - assembly
        free_vals = np.zeros(self._n_free)
        if y is not None and y.value is not None:
            free_vals = np.asarray(y.value, dtype=np.float64).reshape(-1)
        gram_vals = []
        for g, q in zip(self.gram_blocks, qs, strict=True):
            if q is not None and q.value is not None:
                v = np.asarray(q.value, dtype=np.float64)
                gram_vals.append(0.5 * (v + v.T))
            else:
                gram_vals.append(np.zeros((g.size, g.size)))
        value = problem.value
        objective_value = float(value) if value is not None and np.isfinite(value) else None
        log.debug(
            "SOS program: %d rows, %d free, %d Gram blocks; assembly %.3fs, solve %.3fs (%s: %s)",
            mat.shape[0],
            self._n_free,
            len(self.gram_blocks),
            assembly,
            solve_wall,
            used,
            status,
        )
        return SOSSolution(
            status=str(status),
            solver=used,
            objective=objective_value,
            free_values=free_vals,
            gram_values=tuple(gram_vals),
            assembly_time_s=assembly,
            solve_time_s=solve_wall,
            solver_time_s=solver_time,
            n_rows=int(mat.shape[0]),
            messages=tuple(messages),
        )

    @staticmethod
    def _run(
        problem: cp.Problem, solver: str, opts: dict[str, Any], messages: list[str]
    ) -> tuple[str | None, float]:
        t = time.perf_counter()
        try:
            problem.solve(solver=solver, **opts)
        except (cp.error.SolverError, ValueError, ArithmeticError) as err:
            messages.append(f"{solver}: solver_error ({err})")
            return "solver_error", time.perf_counter() - t
        stats = problem.solver_stats
        stime = (
            stats.solve_time
            if stats is not None and stats.solve_time is not None
            else time.perf_counter() - t
        )
        messages.append(f"{solver}: {problem.status}")
        return problem.status, float(stime)


def quadratic_lyapunov_lmi(a: npt.ArrayLike, margin: float = 1e-6) -> npt.NDArray[np.float64] | None:
    """LMI helper: a ``P`` with ``P >= I`` and ``A^T P + P A <= -margin I`` (None if the solver finds none).

    Parameters
    ----------
    a : array_like, shape (n, n)
        System matrix of ``x' = A x``.
    margin : float
        Required decrease margin.

    Returns
    -------
    numpy.ndarray or None
        The (numerical) ``P``; validate it before relying on it.
    """
    a_mat = np.asarray(a, dtype=np.float64)
    n = a_mat.shape[0]
    p = cp.Variable((n, n), symmetric=True)
    cons = [p >> np.eye(n), -(a_mat.T @ p + p @ a_mat) - margin * np.eye(n) >> 0]
    prob = cp.Problem(cp.Minimize(cp.trace(p)), cons)
    try:
        prob.solve(solver="CLARABEL")
    except cp.error.SolverError as err:
        log.info("LMI solve failed: %s", err)
        return None
    if prob.status not in ("optimal", "optimal_inaccurate") or p.value is None:
        return None
    v = np.asarray(p.value, dtype=np.float64)
    return 0.5 * (v + v.T)
