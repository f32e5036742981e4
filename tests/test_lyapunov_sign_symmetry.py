"""Sign symmetries of SOS programs (:mod:`workbench.lyapunov.sign_symmetry`)."""

from __future__ import annotations

import itertools

import casadi as ca
import pytest

from workbench.core.errors import BadInputError
from workbench.lyapunov.polynomial import monomials_up_to, polynomial_from_sx
from workbench.lyapunov.sign_symmetry import checked_symmetry, sign_symmetry


def test_classes_are_the_signs_of_each_generator() -> None:
    sym = sign_symmetry(3, [(-1, 1, 1), (1, -1, -1)])
    assert sym.flips == ((0,), (1, 2))
    assert sym.monomial_class((1, 0, 0)) == (True, False)
    assert sym.monomial_class((0, 1, 1)) == (False, False)  # x1 x2: both signs flip, product unchanged
    assert sym.monomial_class((1, 1, 0)) == (True, True)
    assert sym.is_invariant_monomial((2, 0, 1)) is False and sym.is_invariant_monomial((2, 1, 1))


def test_split_partitions_the_basis_and_products_within_a_class_are_invariant() -> None:
    sym = sign_symmetry(4, [(-1, -1, 1, 1), (1, -1, -1, 1)])
    basis = monomials_up_to(4, 2)
    parts = sym.split(basis)
    assert sorted(m for part in parts for m in part) == sorted(basis)  # a partition, nothing lost
    assert len(parts) == 4  # two independent generators: four classes
    for part in parts:
        for a, b in itertools.product(part, part):
            assert sym.is_invariant_monomial(tuple(i + j for i, j in zip(a, b, strict=True)))
    # across classes every product changes sign under some generator (why the off-blocks are zero)
    for pa, pb in itertools.combinations(parts, 2):
        assert not sym.is_invariant_monomial(tuple(i + j for i, j in zip(pa[0], pb[0], strict=True)))
    assert sym.invariant(basis) == list(parts[0])  # the constant's class comes first


def test_check_invariant_names_the_polynomial_and_the_term() -> None:
    x = ca.SX.sym("x", 2)
    sym = sign_symmetry(2, [(-1, 1)])
    sym.check_invariant(polynomial_from_sx(x[0] ** 2 + x[1], x), "V")
    with pytest.raises(BadInputError, match=r"V' is not invariant: its term with exponents \[1, 1\]"):
        sym.check_invariant(polynomial_from_sx(x[0] ** 2 + x[0] * x[1], x), "V'")


@pytest.mark.parametrize(
    ("gens", "match"),
    [
        ([(1, -1, 1, 1)], "generator 0 has 4 entries, expected 3"),
        ([(1, 0, -1)], "generator 0 entry 1 is 0, expected"),
        ([(-1, 1, 1), (1, 1, 1)], "generator 1 is the identity"),
    ],
)
def test_bad_generators_are_named(gens: list[tuple[int, ...]], match: str) -> None:
    with pytest.raises(BadInputError, match=match):
        sign_symmetry(3, gens)


def test_checked_symmetry_tests_the_field_and_the_fixed_polynomials() -> None:
    x = ca.SX.sym("x", 2)
    field = [polynomial_from_sx(-x[1], x), polynomial_from_sx(x[0] + x[0] ** 2 * x[1], x)]
    sym = checked_symmetry(2, [(-1, -1)], {"V": polynomial_from_sx(x[0] ** 2 + x[1] ** 2, x)}, field)
    assert sym.flips == ((0, 1),)
    with pytest.raises(BadInputError, match=r"f\[1\] has the term with exponents \[2, 0\]"):
        checked_symmetry(2, [(-1, -1)], {}, [field[0], polynomial_from_sx(x[0] ** 2, x)])
    with pytest.raises(BadInputError, match="the symmetry has 3 variables, the problem 2"):
        checked_symmetry(2, sign_symmetry(3, [(-1, 1, 1)]), {})
