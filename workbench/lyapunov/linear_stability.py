"""Certificates of the stability of a linear system ``z' = A z``: eigenvalue signs and an LMI decay rate.

Two independent checks of a real square matrix ``A``, each decided by a rigorous test rather than by trusting
a floating-point answer:

* :func:`certified_eigenvalues`: the computed eigenvalues with a Bauer-Fike margin (every eigenvalue of ``A``
  lies within it of a computed one), so the sign of the largest real part is decided or reported undecided,
  and an inertia certificate (Ostrowski-Schneider): a solution ``P`` of ``A^T P + P A = I`` with the left
  side verified positive definite confirms the number of eigenvalues in the right half plane;
* :func:`lmi_certificate`: a quadratic Lyapunov function ``z^T P z`` with ``P >= I/2`` and
  ``-(A^T P + P A + 2 alpha P)`` verified positive definite (local exponential stability at rate ``alpha``),
  the largest such rate found by bisection with cvxpy (Clarabel), every candidate re-checked by the
  solver-independent Cholesky test :func:`workbench.lyapunov.certificate.verified_positive_definite`.

Rates are in the time unit of ``A`` (1/s for a physical ``A``).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import numpy.typing as npt
import scipy.linalg

from workbench.lyapunov.certificate import verified_positive_definite
from workbench.lyapunov.level_search import largest_certified_level

__all__ = ["EigenCertificate", "LMICertificate", "certified_eigenvalues", "lmi_certificate"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EigenCertificate:
    """Eigenvalues of a real matrix with a sign decision.

    Attributes
    ----------
    eigenvalues : tuple of complex
        The computed eigenvalues (``numpy.linalg.eig`` order).
    margin : float
        Bauer-Fike radius: every eigenvalue of ``A`` lies within it of a computed one (rounding of the
        residual bounded by ``gamma_n`` and inflated x4 for the computed ``V^-1``).
    max_real : float
        Largest computed real part.
    sign : str
        ``"negative"``, ``"positive"`` or ``"undecided"`` (``|max_real| <= margin``).
    inertia_certified : bool
        True if a Lyapunov-equation ``P`` with ``A^T P + P A`` verified positive definite confirms the count
        of eigenvalues in the right half plane (Ostrowski-Schneider), rigorously for the float matrix ``A``.
    n_unstable : int
        Eigenvalues with positive real part.
    """

    eigenvalues: tuple[complex, ...]
    margin: float
    max_real: float
    sign: str
    inertia_certified: bool
    n_unstable: int


def certified_eigenvalues(A: npt.ArrayLike) -> EigenCertificate:
    """Eigenvalues of ``A`` with a Bauer-Fike margin and an independent inertia certificate.

    Parameters
    ----------
    A : array_like
        Real square matrix ``(n, n)``.

    Returns
    -------
    EigenCertificate
        ``sign`` is ``"negative"`` (Hurwitz, rigorously for the float ``A``) only when the largest computed
        real part is below ``-margin``.
    """
    a = np.asarray(A, dtype=float)
    n = a.shape[0]
    lam, V = np.linalg.eig(a)
    u = np.finfo(float).eps / 2
    gamma = (n + 1) * u / (1 - (n + 1) * u)
    resid = a @ V - V * lam
    bound = np.abs(resid) + gamma * (np.abs(a) @ np.abs(V) + np.abs(V) * np.abs(lam))
    vinv_norm = 1.0 / np.linalg.svd(V, compute_uv=False)[-1]
    margin = 4.0 * vinv_norm * float(np.linalg.norm(bound, 2))
    max_real = float(np.max(lam.real))
    if max_real < -margin:
        sign = "negative"
    elif np.max(lam.real) > margin:
        sign = "positive"
    else:
        sign = "undecided"
    n_unstable = int(np.sum(lam.real > 0))
    inertia_ok = False
    try:
        # A^T P + P A = I: then A has no imaginary-axis eigenvalue and #Re>0 eigenvalues = #positive eig of P.
        P = scipy.linalg.solve_continuous_lyapunov(a.T, np.eye(n))
        P = 0.5 * (P + P.T)
        L = a.T @ P + P @ a
        L = 0.5 * (L + L.T)
        if verified_positive_definite(L, 0.0):
            w = np.linalg.eigvalsh(P)
            tol = 10 * n * np.finfo(float).eps * float(np.max(np.abs(w)))
            if np.all(np.abs(w) > tol):
                inertia_ok = int(np.sum(w > 0)) == n_unstable
    except (np.linalg.LinAlgError, ValueError) as exc:
        log.warning("inertia certificate failed: %s", exc)
    return EigenCertificate(tuple(complex(v) for v in lam), margin, max_real, sign, inertia_ok, n_unstable)


@dataclass(frozen=True)
class LMICertificate:
    """``P >= I/2`` with ``A^T P + P A + 2 alpha P <= 0``, both verified: exponential stability at rate alpha.

    Attributes
    ----------
    P : numpy.ndarray
        The Lyapunov matrix ``(n, n)``, symmetric.
    alpha : float
        Certified decay rate of ``sqrt(z^T P z)`` along ``z' = A z``, in the inverse time unit of ``A``
        (1/s for a physical ``A``; the torque atlas's scaled ``A`` needs ``kv / (2 lambda)`` for 1/s).
    validated : bool
        Both matrix inequalities passed the rigorous Cholesky test (always True for a returned certificate).
    solve_time_s : float
        Wall time of the whole bisection, s.
    """

    P: np.ndarray
    alpha: float
    validated: bool
    solve_time_s: float


def lmi_certificate(A: npt.ArrayLike, alpha_max: float, steps: int = 6) -> LMICertificate | None:
    """Bisection on the rate ``alpha`` of a quadratic Lyapunov LMI (cvxpy + Clarabel), each validated.

    Validation is independent of the solver: ``P - I/2`` and ``-(A^T P + P A + 2 alpha P)`` must pass the
    rigorous Cholesky test of :func:`workbench.lyapunov.certificate.verified_positive_definite`.

    Parameters
    ----------
    A : array_like
        Real square matrix ``(n, n)``.
    alpha_max : float
        Upper end of the rate search (e.g. ``-max Re eig(A)``, which no rate can exceed), inverse time unit
        of ``A``.
    steps : int
        Number of LMI solves (the first at ``alpha_max / 2``, then the midpoint of the bracket).

    Returns
    -------
    LMICertificate or None
        The certificate at the largest validated rate; None if no rate in ``(0, alpha_max)`` validates.
    """
    a = np.asarray(A, dtype=float)
    n = a.shape[0]
    t0 = time.perf_counter()
    found: list[tuple[np.ndarray, float]] = []

    def attempt(alpha: float) -> bool:
        P = cp.Variable((n, n), symmetric=True)
        cons = [P >> np.eye(n), a.T @ P + P @ a + 2 * alpha * P << -1e-6 * np.eye(n)]
        prob = cp.Problem(cp.Minimize(cp.lambda_max(P)), cons)
        try:
            prob.solve(solver="CLARABEL")
        except cp.error.SolverError as exc:
            log.info("LMI solver error at alpha=%g: %s", alpha, exc)
            return False
        ok = False
        if P.value is not None:
            Pv = 0.5 * (P.value + P.value.T)
            L = -(a.T @ Pv + Pv @ a + 2 * alpha * Pv)
            L = 0.5 * (L + L.T)
            ok = verified_positive_definite(Pv, 0.5) and verified_positive_definite(L, 0.0)
        if ok:
            found.append((Pv, alpha))
        return ok

    # bisection on (0, alpha_max): the first rate alpha_max / 2, then the midpoint of the bracket
    largest_certified_level(attempt, hi=alpha_max, try_hi=False, steps=steps)
    if not found:
        return None
    # the bracket's lower end only rises: the last validated rate is the largest
    P_best, alpha_best = found[-1]
    return LMICertificate(P_best, alpha_best, True, time.perf_counter() - t0)
