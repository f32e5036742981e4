"""Sign symmetries of an SOS program: block-diagonal Gram matrices and invariant multipliers.

A sign symmetry is a map ``x_i -> s_i x_i`` with every ``s_i`` in ``{+1, -1}``. A group of them is given by
generators. A monomial ``x^a`` is an eigenvector of every element: it is multiplied by ``prod_i s_i^a_i``,
so its *class* is the tuple of those signs over the generators (one bit each). A polynomial is invariant
when every monomial with a non-zero coefficient is in the trivial class.

Why it helps (Gatermann and Parrilo, "Symmetry groups, semidefinite programs, and sums of squares", J. Pure
Appl. Algebra 192, 2004): when every fixed polynomial of a program (the candidate, its derivative, the
margin and the constraints) is invariant, the group average of any feasible point is feasible, and the
average of a Gram matrix over a monomial basis has ``Q_ab = 0`` whenever ``a`` and ``b`` are in different
classes. So the search may be restricted to one Gram block per class and to invariant free multipliers
without losing any certificate. The blocks are far smaller than the full matrix (an interior-point
iteration costs about the cube of a block's ``svec`` length), and the coefficient-matching system keeps
only invariant monomials.

Soundness does not rest on the symmetry: a certificate of the restricted program is an ordinary one (the
blocks are Gram matrices of a sum of SOS terms) and is validated exactly like any other. The invariance of
the fixed polynomials is checked exactly (:meth:`SignSymmetry.check_invariant`) so that a wrongly declared
symmetry is an input error, not a silently weaker search.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from workbench.core.errors import BadInputError
from workbench.lyapunov.polynomial import Monomial, Polynomial

__all__ = ["SignSymmetry", "checked_symmetry", "sign_symmetry"]

#: A monomial's class: one bit per generator (True: the generator flips its sign).
MonomialClass = tuple[bool, ...]


@dataclass(frozen=True)
class SignSymmetry:
    """A group of sign symmetries of ``nvars`` variables, given by generators (module notes).

    Attributes
    ----------
    nvars : int
        Number of polynomial variables.
    flips : tuple of tuple of int
        Per generator, the sorted indices of the variables it negates.
    """

    nvars: int
    flips: tuple[tuple[int, ...], ...]

    def monomial_class(self, mono: Monomial) -> MonomialClass:
        """The class of ``x^mono``: per generator, True when it changes the monomial's sign."""
        return tuple(sum(mono[i] for i in flip) % 2 == 1 for flip in self.flips)

    def is_invariant_monomial(self, mono: Monomial) -> bool:
        """True when every generator leaves ``x^mono`` unchanged."""
        return not any(self.monomial_class(mono))

    def split(self, basis: Sequence[Monomial]) -> list[tuple[Monomial, ...]]:
        """``basis`` cut into its classes (classes in order of first appearance, order kept inside)."""
        groups: dict[MonomialClass, list[Monomial]] = {}
        for m in basis:
            groups.setdefault(self.monomial_class(m), []).append(tuple(m))
        return [tuple(g) for g in groups.values()]

    def invariant(self, basis: Iterable[Monomial]) -> list[Monomial]:
        """The monomials of ``basis`` in the trivial class."""
        return [tuple(m) for m in basis if self.is_invariant_monomial(m)]

    def check_invariant(self, poly: Polynomial, what: str) -> None:
        """Raise :class:`BadInputError` naming ``what`` and a term that breaks the symmetry, if any."""
        if poly.nvars != self.nvars:
            raise BadInputError(
                f"sign symmetry: {what} has {poly.nvars} variables, the symmetry {self.nvars}"
            )
        for mono, coef in poly.terms.items():
            if coef != 0 and not self.is_invariant_monomial(mono):
                gens = [k for k, bit in enumerate(self.monomial_class(mono)) if bit]
                raise BadInputError(
                    f"sign symmetry: {what} is not invariant: its term with exponents {list(mono)} changes "
                    f"sign under generator(s) {gens} "
                    f"(negating variables {[list(self.flips[k]) for k in gens]})"
                )

    def check_equivariant(self, field: Sequence[Polynomial], what: str = "f") -> None:
        """Raise :class:`BadInputError` unless each ``field[i]`` changes sign exactly as ``x_i`` does (then
        ``x' = field(x)`` commutes with every element), naming the first component and term that do not."""
        for i, fi in enumerate(field):
            want = self.monomial_class(tuple(1 if k == i else 0 for k in range(self.nvars)))
            bad = next((m for m, c in fi.terms.items() if c != 0 and self.monomial_class(m) != want), None)
            if bad is not None:
                raise BadInputError(
                    f"sign symmetry: {what} is not equivariant: {what}[{i}] has the term with exponents "
                    f"{list(bad)}, which does not change sign with x[{i}]"
                )


def sign_symmetry(nvars: int, generators: Sequence[Sequence[int]]) -> SignSymmetry:
    """Validate generators given as sign vectors (``+1``/``-1`` per variable) and build the group.

    Parameters
    ----------
    nvars : int
        Number of polynomial variables.
    generators : sequence of sequence of int
        Each of length ``nvars`` with entries in ``{1, -1}``.

    Raises
    ------
    BadInputError
        A generator of the wrong length, an entry other than ``+-1``, or the identity (it adds nothing and
        usually means a mistyped vector).
    """
    flips: list[tuple[int, ...]] = []
    for k, g in enumerate(generators):
        vals = list(g)
        if len(vals) != nvars:
            raise BadInputError(f"sign symmetry: generator {k} has {len(vals)} entries, expected {nvars}")
        bad = [i for i, s in enumerate(vals) if s not in (1, -1)]
        if bad:
            raise BadInputError(
                f"sign symmetry: generator {k} entry {bad[0]} is {vals[bad[0]]!r}, expected +1 or -1"
            )
        flip = tuple(i for i, s in enumerate(vals) if s == -1)
        if not flip:
            raise BadInputError(f"sign symmetry: generator {k} is the identity (no -1 entry)")
        flips.append(flip)
    return SignSymmetry(int(nvars), tuple(flips))


def checked_symmetry(
    nvars: int,
    generators: SignSymmetry | Sequence[Sequence[int]],
    invariants: Mapping[str, Polynomial],
    field: Sequence[Polynomial] | None = None,
) -> SignSymmetry:
    """:func:`sign_symmetry` (or the given group) after exact checks: every polynomial of ``invariants``
    (name to polynomial) invariant, and ``field`` (``x' = field(x)``) equivariant if given.

    Raises
    ------
    BadInputError
        Bad generators, or a polynomial or field that lacks the symmetry (named, with a term).
    """
    sym = generators if isinstance(generators, SignSymmetry) else sign_symmetry(nvars, generators)
    if sym.nvars != nvars:
        raise BadInputError(f"sign symmetry: the symmetry has {sym.nvars} variables, the problem {nvars}")
    if field is not None:
        sym.check_equivariant(field)
    for what, poly in invariants.items():
        sym.check_invariant(poly, what)
    return sym
