"""Robust decrease over parameter sets (:mod:`workbench.lyapunov.robust_decrease`) against closed forms.

The reference answers (``tests/lyapunov_reference/robust.py``) are derived by hand for the exact statement
the engine proves; a certified level above the answer would be a false proof, so the tests check both sides.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np
import pytest
from lyapunov_reference.robust import (
    RobustReference,
    disturbed_linear,
    moving_equilibrium,
    uncertain_cubic,
)

from workbench.core.errors import BadInputError
from workbench.lyapunov.certificate import validate
from workbench.lyapunov.level_search import largest_certified_level
from workbench.lyapunov.robust_decrease import (
    DecreaseProblem,
    certify_decrease,
    decrease_problem,
    decrease_program,
    robust_decrease,
)

EPS = 1e-3
#: Relative width at which the level search stops.
REL_TOL = 2e-3


def _problem(ref: RobustReference, symmetric: bool = False) -> DecreaseProblem:
    return decrease_problem(
        ref.x,
        ref.f,
        ref.V,
        ref.z,
        equalities=ref.equalities,
        inequalities=ref.inequalities,
        vanishing=ref.vanishing,
        epsilon=EPS,
        symmetry=ref.symmetry if symmetric else None,
        **ref.kwargs,
    )


@pytest.mark.parametrize("symmetric", [False, True], ids=["full", "symmetric"])
@pytest.mark.parametrize("make", [uncertain_cubic, moving_equilibrium])
def test_sublevel_search_reaches_the_exact_level(
    make: Callable[[], RobustReference], symmetric: bool
) -> None:
    ref = make()
    prob = _problem(ref, symmetric)
    exact = ref.answer(EPS)
    found = largest_certified_level(
        lambda rho: certify_decrease(prob, rho).proved, hi=2 * exact, try_hi=False, rel_tol=REL_TOL
    )
    assert found.level <= exact  # never above the true level (soundness)
    assert found.level >= exact * (1 - 2 * REL_TOL)  # and the degree-2 certificate is tight
    assert found.failed > exact * (1 - 2 * REL_TOL)


@pytest.mark.parametrize("symmetric", [False, True], ids=["full", "symmetric"])
@pytest.mark.parametrize("make", [uncertain_cubic, moving_equilibrium])
def test_level_just_above_the_exact_one_is_rejected(
    make: Callable[[], RobustReference], symmetric: bool
) -> None:
    ref = make()
    prob = _problem(ref, symmetric)
    exact = ref.answer(EPS)
    below = certify_decrease(prob, 0.995 * exact)
    above = certify_decrease(prob, 1.005 * exact)
    assert below.proved and below.certificate.status == "proved"
    assert not above.proved
    assert below.rho == pytest.approx(0.995 * exact) and below.lower is None


@pytest.mark.parametrize("symmetric", [False, True], ids=["full", "symmetric"])
def test_annulus_lower_level_is_the_exact_ultimate_bound(symmetric: bool) -> None:
    ref = disturbed_linear()
    prob = _problem(ref, symmetric)
    b_star = ref.answer(EPS)
    assert certify_decrease(prob, 9.0, lower=1.002 * b_star).proved
    assert not certify_decrease(prob, 9.0, lower=0.998 * b_star).proved
    # the whole sublevel set is false (V' > 0 near x = 0 for d != 0): must not be proved
    assert not certify_decrease(prob, 9.0).proved


def test_symmetry_splits_the_gram_matrices_and_keeps_invariant_multipliers() -> None:
    """Under ``x -> -x`` every Gram matrix of ``uncertain_cubic`` splits by the parity of its monomials."""
    ref = uncertain_cubic()
    full = decrease_program(_problem(ref), 0.5)
    sym = decrease_program(_problem(ref, symmetric=True), 0.5)
    assert sum(g.size for g in sym.gram_blocks) == sum(g.size for g in full.gram_blocks)
    assert max(g.size for g in sym.gram_blocks) < max(g.size for g in full.gram_blocks)
    assert len(sym.gram_blocks) > len(full.gram_blocks)
    main = [c for c in sym.constraints if c.gram is not None]
    assert len(main) == 1 and len(main[0].blocks) == 2  # even and odd monomials of the main expression


def test_block_diagonal_certificate_fails_when_one_block_is_tampered() -> None:
    ref = uncertain_cubic()
    prob = _problem(ref, symmetric=True)
    out = certify_decrease(prob, 0.5)
    assert out.proved
    prog = decrease_program(prob, 0.5)
    assert validate(prog, out.solution).proved
    main = next(c for c in prog.constraints if c.gram is not None)
    grams = list(out.solution.gram_values)
    k = main.extra[0].index
    grams[k] = grams[k] - 2.0 * np.eye(grams[k].shape[0]) * (1 + float(np.max(np.abs(grams[k]))))
    assert not validate(prog, replace(out.solution, gram_values=tuple(grams))).proved


def test_a_symmetry_the_problem_lacks_is_an_input_error() -> None:
    ref = uncertain_cubic()
    with pytest.raises(BadInputError, match=r"V' is not invariant: its term with exponents \[4, 1\]"):
        decrease_problem(ref.x, ref.f, ref.V, ref.z, inequalities=ref.inequalities, symmetry=[(1, -1)])
    with pytest.raises(BadInputError, match="generator 0 has 3 entries, expected 2"):
        decrease_problem(ref.x, ref.f, ref.V, ref.z, symmetry=[(1, -1, 1)])


def test_certificate_records_the_statement() -> None:
    ref = moving_equilibrium()
    out = robust_decrease(
        ref.x,
        ref.f,
        ref.V,
        ref.z,
        0.5,
        equalities=ref.equalities,
        vanishing=ref.vanishing,
        epsilon=EPS,
        description="y' = -y + p y^2, p^2 = 1/4",
    )
    assert out.proved
    assert "V <= 0.5" in out.certificate.description and "p^2 = 1/4" in out.certificate.description
    assert out.epsilon == EPS and out.gram_sizes[0] >= 1 and out.n_rows > 0


def test_solution_is_tied_to_its_data() -> None:
    """The stored solution re-validates against its own program and fails against a tampered level or V."""
    ref = moving_equilibrium()
    prob = _problem(ref)
    out = certify_decrease(prob, 0.5)
    assert out.proved
    assert validate(decrease_program(prob, 0.5), out.solution).proved
    assert not validate(decrease_program(prob, 1.5), out.solution).proved
    tampered = _problem(replace(ref, V=1.5 * ref.V))
    assert not validate(decrease_program(tampered, 0.5), out.solution).proved


def test_vanishing_set_must_be_an_equilibrium_set() -> None:
    x = ca.SX.sym("x", 2)
    f = ca.vertcat(-x[0] + x[1], 0)  # x = 0 is not an equilibrium for d != 0
    with pytest.raises(BadInputError, match="not an equilibrium set"):
        decrease_problem(x, f, x[0] ** 2, x[0], vanishing=(0,))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"epsilon": -1.0}, "epsilon"),
        ({"vanishing": (5,)}, "vanishing"),
        ({"sos_half_degree": -1}, "degrees"),
    ],
)
def test_bad_input_is_named(kwargs: dict[str, Any], match: str) -> None:
    x = ca.SX.sym("x", 1)
    with pytest.raises(BadInputError, match=match):
        decrease_problem(x, -x, x[0] ** 2, x, **kwargs)


def test_bad_levels_are_named() -> None:
    x = ca.SX.sym("x", 1)
    prob = decrease_problem(x, -x, x[0] ** 2, x)
    with pytest.raises(BadInputError, match="rho"):
        certify_decrease(prob, -1.0)
    with pytest.raises(BadInputError, match="lower"):
        certify_decrease(prob, 1.0, lower=2.0)
    with pytest.raises(BadInputError, match="polynomial"):
        decrease_problem(x, ca.sin(x), x[0] ** 2, x)
    assert np.isfinite(prob.epsilon)
