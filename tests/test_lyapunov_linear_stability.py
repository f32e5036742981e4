"""The certificates of a linear system z' = A z, against matrices whose eigenvalues are known exactly.

The companion matrices have binary-exact coefficients, so the float matrix has exactly the chosen roots as
eigenvalues and the Bauer-Fike margin can be checked against them; the diagonal ones probe the boundary.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from workbench.lyapunov import EigenCertificate, certified_eigenvalues, lmi_certificate


def _companion(coefficients: list[float]) -> np.ndarray:
    """Companion matrix of the monic ``x^n + c[0] x^(n-1) + ... + c[n-1]``."""
    n = len(coefficients)
    A = np.zeros((n, n))
    A[0, :] = -np.asarray(coefficients, dtype=float)
    A[1:, :-1] = np.eye(n - 1)
    return A


#: (x + 1)(x + 1/2)(x^2 + 4x + 13): roots -1, -1/2, -2 +- 3i (Hurwitz, abscissa -1/2)
HURWITZ_ROOTS = np.array([-1.0, -0.5, -2 + 3j, -2 - 3j])
HURWITZ = _companion([5.5, 19.5, 21.5, 6.5])
#: (x - 1/4)(x + 1)(x^2 + 4x + 5): roots 1/4, -1, -2 +- i (one unstable)
ONE_UNSTABLE_ROOTS = np.array([0.25, -1.0, -2 + 1j, -2 - 1j])
ONE_UNSTABLE = _companion([4.75, 7.75, 2.75, -1.25])
#: (x^2 - x/2 + 65/16)(x + 1): roots 1/4 +- 2i, -1 (an unstable pair)
PAIR_UNSTABLE_ROOTS = np.array([0.25 + 2j, 0.25 - 2j, -1.0])
PAIR_UNSTABLE = _companion([0.5, 3.5625, 4.0625])


def _roots_within_margin(cert: EigenCertificate, roots: npt.NDArray[np.complex128]) -> bool:
    got = np.array(cert.eigenvalues)
    return len(got) == len(roots) and all(np.min(np.abs(got - z)) <= cert.margin for z in roots)


@pytest.mark.parametrize(
    "A,roots",
    [(HURWITZ, HURWITZ_ROOTS), (ONE_UNSTABLE, ONE_UNSTABLE_ROOTS), (PAIR_UNSTABLE, PAIR_UNSTABLE_ROOTS)],
)
def test_companion_matrices_have_the_chosen_roots(A: np.ndarray, roots: np.ndarray) -> None:
    # the coefficients are the exact expansion of the factors (so the float A has exactly these roots)
    assert np.array_equal(np.poly(roots).real, np.concatenate([[1.0], -A[0]]))
    cert = certified_eigenvalues(A)
    assert _roots_within_margin(cert, roots)  # Bauer-Fike: every eigenvalue of A within the margin
    assert 0 < cert.margin < 1e-10
    assert cert.max_real == pytest.approx(float(np.max(roots.real)), abs=cert.margin)


def test_hurwitz_companion_is_certified_negative() -> None:
    cert = certified_eigenvalues(HURWITZ)
    assert cert.sign == "negative" and cert.n_unstable == 0 and cert.inertia_certified


@pytest.mark.parametrize("A,n_unstable", [(ONE_UNSTABLE, 1), (PAIR_UNSTABLE, 2)])
def test_unstable_companions_are_certified_positive_with_their_count(A: np.ndarray, n_unstable: int) -> None:
    cert = certified_eigenvalues(A)
    assert cert.sign == "positive" and cert.n_unstable == n_unstable and cert.inertia_certified


def test_diagonal_matrix_exact_eigenvalues() -> None:
    cert = certified_eigenvalues(np.diag([-1.0, -2.0, -3.0]))
    assert sorted(z.real for z in cert.eigenvalues) == [-3.0, -2.0, -1.0]
    assert all(z.imag == 0 for z in cert.eigenvalues)
    assert cert.max_real == -1.0 and cert.sign == "negative" and cert.inertia_certified


@pytest.mark.parametrize("lam,sign,n_unstable", [(-1e-9, "negative", 0), (1e-9, "positive", 1)])
def test_near_boundary_but_above_the_margin_is_decided(lam: float, sign: str, n_unstable: int) -> None:
    cert = certified_eigenvalues(np.diag([lam, -1.0]))
    assert abs(lam) > cert.margin
    assert cert.sign == sign and cert.n_unstable == n_unstable and cert.inertia_certified


@pytest.mark.filterwarnings(
    "ignore::RuntimeWarning"
)  # scipy: a Lyapunov equation with lambda_i + lambda_j = 0
@pytest.mark.parametrize(
    "A",
    [
        np.diag([-1e-18, -1.0]),  # stable, but within rounding of the axis
        np.diag([1e-18, -1.0]),  # unstable, within rounding
        np.diag([0.0, -1.0]),  # on the axis
        np.array([[0.0, 1.0], [-1.0, 0.0]]),  # the pair +- i
    ],
)
def test_within_the_margin_is_undecided_and_never_certified(A: np.ndarray) -> None:
    cert = certified_eigenvalues(A)
    assert abs(cert.max_real) <= cert.margin
    assert cert.sign == "undecided" and not cert.inertia_certified


def _check_lmi(A: np.ndarray, P: np.ndarray, alpha: float) -> None:
    """The certificate's two inequalities, by eigenvalues (independent of the Cholesky test)."""
    assert np.allclose(P, P.T)
    assert np.min(np.linalg.eigvalsh(P)) >= 0.5
    L = A.T @ P + P @ A + 2 * alpha * P
    assert np.max(np.linalg.eigvalsh(0.5 * (L + L.T))) < 0


@pytest.mark.parametrize(
    "A,rate,alpha_max",
    [
        (np.diag([-1.0, -2.0, -3.0]), 1.0, 1.0),
        (np.diag([-1.0, -2.0, -3.0]), 1.0, 2.0),  # the upper end above the true rate: 1.0 must fail
        (HURWITZ, 0.5, 0.5),
        (_companion([5.0, 11.0, 15.0]), 1.0, 3.0),  # (x + 3)(x^2 + 2x + 5): roots -3, -1 +- 2i
    ],
)
def test_lmi_rate_brackets_the_spectral_abscissa(A: np.ndarray, rate: float, alpha_max: float) -> None:
    # exponential stability at rate alpha needs alpha < -max Re(eig); 6 bisection steps on (0, alpha_max)
    # leave a bracket of width alpha_max / 2^6 about the supremum
    steps = 6
    lmi = lmi_certificate(A, alpha_max, steps=steps)
    assert lmi is not None and lmi.validated and lmi.solve_time_s >= 0
    assert 0 < lmi.alpha < rate
    assert rate - lmi.alpha <= alpha_max / 2**steps
    _check_lmi(A, lmi.P, lmi.alpha)


@pytest.mark.parametrize("A", [ONE_UNSTABLE, PAIR_UNSTABLE, np.diag([1e-3, -1.0])])
def test_no_lmi_rate_for_an_unstable_matrix(A: np.ndarray) -> None:
    assert lmi_certificate(A, 1.0) is None
