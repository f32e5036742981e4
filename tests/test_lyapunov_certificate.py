"""Tests of :mod:`workbench.lyapunov.certificate`: rigorous PSD test, residual bounds, rejection."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import casadi as ca
import numpy as np
from scipy.linalg import hilbert

from workbench.lyapunov.certificate import residual_bound, validate, verified_positive_definite
from workbench.lyapunov.polynomial import Polynomial, polynomial_from_sx
from workbench.lyapunov.sos import LinPoly, SOSProgram


def test_verified_positive_definite() -> None:
    assert verified_positive_definite(np.eye(4))
    assert verified_positive_definite(np.eye(4), 0.999)
    assert not verified_positive_definite(np.eye(4), 1.0)
    assert not verified_positive_definite(np.diag([1.0, 0.0]))
    assert not verified_positive_definite(np.diag([1.0, -1e-12]))
    assert not verified_positive_definite(np.array([[1.0, 2.0], [0.0, 1.0]]))  # not symmetric
    h = hilbert(8)
    lam = np.linalg.eigvalsh(h)[0]  # about 1.1e-10
    assert verified_positive_definite(h)
    assert not verified_positive_definite(h, 1.01 * lam)


def test_residual_bound_spreads_over_gram_positions() -> None:
    basis = [(0,), (1,)]
    r = Polynomial(1, {(2,): Fraction(1, 1000), (1,): Fraction(3, 1000)})
    bound, missing = residual_bound(r, basis)
    # x^2 has one position (x, x); x has two, (1, x) and (x, 1).
    expected = np.sqrt(1e-6 + 9e-6 / 2)
    assert missing is None and expected <= bound <= expected * (1 + 1e-15)
    bound, missing = residual_bound(Polynomial(1, {(3,): Fraction(1)}), basis)
    assert missing == (3,) and bound == np.inf


def _solved_program() -> tuple[SOSProgram, object]:
    x = ca.SX.sym("x", 2)
    p = polynomial_from_sx(x[0] ** 4 + x[0] ** 2 * x[1] ** 2 + x[0] ** 2 + x[1] ** 2 + 0.1 * x[0] * x[1], x)
    prog = SOSProgram(2)
    prog.add_sos(LinPoly.from_polynomial(p))
    prog.maximize_gram_margin()
    return prog, prog.solve()


def test_valid_certificate_is_proved() -> None:
    prog, sol = _solved_program()
    cert = validate(prog, sol, "p is SOS")
    assert cert.proved and cert.reason == "" and cert.description == "p is SOS"
    (check,) = cert.checks
    assert check.min_eig > check.residual_bound + check.allowance


def test_tampered_gram_is_rejected() -> None:
    prog, sol = _solved_program()
    q = sol.gram_values[0].copy()
    q[0, 0] -= 10.0  # breaks both PSD and the identity
    bad = dataclasses.replace(sol, gram_values=(q,))
    cert = validate(prog, bad)
    assert cert.status == "numerical" and "min eig" in cert.reason


def test_small_residual_is_absorbed_large_is_not() -> None:
    prog, sol = _solved_program()
    q = sol.gram_values[0].copy()
    q[0, 0] += 1e-9  # residual 1e-9 on one coefficient, absorbed by the margin
    assert validate(prog, dataclasses.replace(sol, gram_values=(q,))).proved
    q[0, 0] += 10.0  # still PSD, but the identity is off by 10
    cert = validate(prog, dataclasses.replace(sol, gram_values=(q,)))
    assert not cert.proved and "residual bound" in cert.reason


def test_solver_failure_and_nonfinite_values_are_numerical() -> None:
    prog, sol = _solved_program()
    cert = validate(prog, dataclasses.replace(sol, status="solver_error"))
    assert cert.status == "numerical" and "solver_error" in cert.reason
    q = sol.gram_values[0].copy()
    q[0, 1] = q[1, 0] = np.nan
    cert = validate(prog, dataclasses.replace(sol, gram_values=(q,)))
    assert cert.status == "numerical" and "non-finite" in cert.reason


def test_multiplier_gram_is_shifted_when_needed() -> None:
    # x^2 + 1 - sigma * (1 - x^2) SOS with sigma = q z^T z: tamper sigma to be slightly indefinite.
    x = ca.SX.sym("x", 1)
    p = polynomial_from_sx(x[0] ** 2 + 1, x)
    g = polynomial_from_sx(1 - x[0] ** 2, x)
    prog = SOSProgram(1)
    sigma, block = prog.new_sos_poly([(0,)])
    prog.add_sos(LinPoly.from_polynomial(p) - sigma.times(g))
    prog.maximize_gram_margin()
    sol = prog.solve()
    assert sol.solved
    # Hand-made values: sigma = -1e-13 (indefinite), main Gram exactly matching p - sigma g.
    (main,) = [c.gram for c in prog.constraints]
    assert main is not None and main.basis == ((0,), (1,))
    grams = [np.zeros((0, 0))] * 2
    grams[block.index] = np.array([[-1e-13]])
    grams[main.index] = np.diag([1 + 1e-13, 1 - 1e-13])
    cert = validate(prog, dataclasses.replace(sol, gram_values=tuple(grams)))
    assert cert.proved
    assert cert.checks[0].shift > 0 and cert.gram_values[block.index][0, 0] > 0


def test_lmi_constraints_are_validated_not_trusted() -> None:
    """An LMI the solver only meets on its boundary, or a tampered value, is never 'proved'."""
    p = np.array([[2.0, 0.5], [0.5, 1.0]])
    lam_max = float(np.linalg.eigvalsh(p)[-1])

    def program() -> tuple[SOSProgram, object]:
        prog = SOSProgram(1)
        y = prog.new_free(1)
        prog.add_lmi(-p, [(y, [np.eye(2)])])  # y I - P >= 0
        return prog, y

    prog, y = program()
    prog.set_objective("min", [(y, [1.0])])
    sol = prog.solve()
    assert sol.solved
    # At the optimum y = lambda_max the LMI is singular: it cannot be verified positive definite.
    assert validate(prog, sol).status == "numerical"
    assert "LMI 0" in validate(prog, sol).reason
    # Strictly inside: proved; a tampered value below lambda_max: numerical, whatever the solver said.
    inside = dataclasses.replace(sol, free_values=np.array([lam_max + 0.1]))
    assert validate(prog, inside).status == "proved"
    tampered = dataclasses.replace(sol, free_values=np.array([lam_max - 1e-9]))
    cert = validate(prog, tampered)
    assert cert.status == "numerical" and "LMI 0" in cert.reason


def test_exact_ldl_pivots_are_exact_for_integers_and_refuse_bad_shapes() -> None:
    import pytest

    from workbench.core.errors import BadInputError
    from workbench.lyapunov.certificate import exact_ldl_pivots, exact_positive_definite

    # [[4, 2], [2, 3]] = L D L^T with D = diag(4, 3 - 2*2/4 = 2): exact, not float 2.0000000001
    piv = exact_ldl_pivots([[4, 2], [2, 3]])
    assert piv == [Fraction(4), Fraction(2)] and all(isinstance(p, Fraction) for p in piv)
    # Hilbert matrices are positive definite but badly conditioned: exact arithmetic still decides
    h = [[Fraction(1, i + j + 1) for j in range(8)] for i in range(8)]
    pivots = exact_ldl_pivots(h)
    assert pivots is not None and len(pivots) == 8
    # lowering the last diagonal entry by the last pivot (~5.7e-9) makes H_8 exactly singular
    h[7][7] -= pivots[-1]
    assert not exact_positive_definite(h)
    h[7][7] += pivots[-1] / 2
    assert exact_ldl_pivots(h) == [*pivots[:-1], pivots[-1] / 2]
    with pytest.raises(BadInputError, match="square"):
        exact_ldl_pivots([[Fraction(1), Fraction(0)]])
