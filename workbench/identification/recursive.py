"""Recursive least squares with exponential forgetting (thesis 2.5.4), for online identification.

Forgetting factor 0.9999 and a symmetric Joseph-form covariance update; the diagnostics of the result are
those of the whole data at the final estimate (:mod:`workbench.identification.diagnostics`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from workbench.identification.diagnostics import (
    excitation_diagnostics,
    hac_lags,
    hac_std_errors,
    reduce_problem,
    require_excitation,
)
from workbench.identification.motion import Motion
from workbench.identification.prefilter import DEFAULT_CUTOFF_HZ
from workbench.identification.reference_point import about_point, moved_to_origin, origin_transform
from workbench.identification.regressor import PARAM_SCALE, weighted_blocks
from workbench.identification.result import IdentificationResult, is_physically_consistent

__all__ = ["FORGETTING_FACTOR", "RecursiveLeastSquares", "recursive_least_squares"]

#: RLS forgetting factor of the thesis (2.5.4).
FORGETTING_FACTOR = 0.9999


class RecursiveLeastSquares:
    """Recursive least squares with exponential forgetting, symmetric (Joseph-form) covariance update.

    For a block of rows ``A`` (k x 10) and ``y`` (k), with forgetting factor ``lam``::

        S = lam I + A P A^T,   K = P A^T S^-1,   theta += K (y - A theta)
        P = ((I - K A) P (I - K A)^T + lam K K^T) / lam

    which equals ``(P - K A P) / lam`` but stays symmetric positive semidefinite in floating point.

    Parameters
    ----------
    forgetting : float
        Forgetting factor in (0, 1]; 0.9999 weighs data with a memory of about 10^4 samples (2.5.4).
    initial_covariance : float
        Prior covariance of the scaled parameters (kg, kg L, kg L^2); large means an uninformative prior.
    theta0 : ndarray, optional
        Initial estimate, SI (default zeros).
    """

    def __init__(
        self, forgetting: float = FORGETTING_FACTOR, initial_covariance: float = 1e6, theta0: Any = None
    ) -> None:
        if not (0 < forgetting <= 1):
            raise ValueError(
                f"RecursiveLeastSquares: forgetting factor must lie in (0, 1], got {forgetting!r}"
            )
        if not initial_covariance > 0:
            raise ValueError(
                f"RecursiveLeastSquares: initial_covariance must be > 0, got {initial_covariance!r}"
            )
        self.forgetting = float(forgetting)
        self._eye10 = np.eye(10)
        self._lam_eye: dict[int, np.ndarray] = {}  # lam * I per block size (the same numbers, kept)
        self._P = np.eye(10) * initial_covariance
        self._theta = np.zeros(10) if theta0 is None else np.asarray(theta0, dtype=float) / PARAM_SCALE
        self.n_updates = 0

    @property
    def theta(self) -> np.ndarray:
        """Current estimate, SI."""
        return self._theta * PARAM_SCALE

    @property
    def covariance(self) -> np.ndarray:
        """Current covariance matrix P of the SI parameters (per unit residual variance)."""
        return self._P * np.outer(PARAM_SCALE, PARAM_SCALE)

    def update(self, A: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Fold in one sample: weighted regressor rows ``A`` (k x 10, SI), wrench ``y`` (k); return theta."""
        As = np.asarray(A, dtype=float) * PARAM_SCALE[None, :]
        lam = self.forgetting
        k = As.shape[0]
        if k not in self._lam_eye:
            self._lam_eye[k] = lam * np.eye(k)
        P = self._P
        PAt = P @ As.T
        S = self._lam_eye[k] + As @ PAt
        K = np.linalg.solve(S, PAt.T).T
        self._theta = self._theta + K @ (np.asarray(y, dtype=float) - As @ self._theta)
        IKA = self._eye10 - K @ As
        P = (IKA @ P @ IKA.T + lam * (K @ K.T)) / lam
        self._P = 0.5 * (P + P.T)
        self.n_updates += 1
        return self.theta


def recursive_least_squares(
    motion: Motion,
    *,
    rate_hz: float,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    forgetting: float = FORGETTING_FACTOR,
    source: str = "log",
    check_excitation: bool = True,
    history: bool = False,
    reference_point_m: Any = None,
) -> tuple[IdentificationResult, np.ndarray | None]:
    """Run :class:`RecursiveLeastSquares` over every sample of ``motion`` in time order.

    Diagnostics (condition number, weak directions, standard errors, residuals) are those of the
    (unweighted-in-time) data at the final estimate. Returns the result and, if ``history``, the estimate
    after every sample (M x 10). ``reference_point_m``: as for :func:`least_squares` (online, the point
    must be known beforehand, e.g. from a pilot run); the estimates and the history are mapped back to the
    origin.
    """
    if reference_point_m is not None:
        motion = about_point(motion, reference_point_m)
    rls = RecursiveLeastSquares(forgetting=forgetting)
    hist = np.zeros((motion.n_samples, 10)) if history else None
    i = 0
    for A, y in weighted_blocks(motion):
        B = y.size // 6
        A3 = A.reshape(B, 6, 10)
        y2 = y.reshape(B, 6)
        for b in range(B):
            th = rls.update(A3[b], y2[b])
            if hist is not None:
                hist[i] = th
            i += 1
    theta = rls.theta
    red = reduce_problem(motion)
    cond_raw, cond, weak = excitation_diagnostics(red.R)
    if check_excitation:
        require_excitation(cond, weak, source)
    se, rms, cov = hac_std_errors(motion, theta, red.R, hac_lags(motion.n_samples, rate_hz, cutoff_hz))
    ok = is_physically_consistent(theta)
    result = IdentificationResult("rls", theta, se, cond_raw, cond, weak, rms, ok, ok, motion.n_samples)
    if reference_point_m is not None:
        T = origin_transform(reference_point_m)
        result = moved_to_origin(result, T, cov)
        hist = None if hist is None else hist @ T.T
    return result, hist
