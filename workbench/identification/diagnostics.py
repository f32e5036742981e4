"""What every estimator reports besides its estimate: the QR-reduced problem, the excitation (condition
numbers and the least-excited parameter directions) and Newey–West standard errors.

The stacked weighted regressor is reduced blockwise by QR (:func:`reduce_problem`), so that a million
samples fit in memory; condition numbers are those of ``A^T A``, in SI units and with the parameters scaled
by :data:`workbench.identification.regressor.PARAM_SCALE` (the excitation check uses the scaled one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from workbench.core.tolerances import IDENTIFICATION_CONDITION_MAX
from workbench.identification.errors import IdentificationError, PoorExcitationError
from workbench.identification.motion import Motion
from workbench.identification.regressor import PARAM_SCALE, ROW_WEIGHT, weighted_blocks
from workbench.model.rigid_body import THETA_NAMES

__all__ = [
    "ReducedProblem",
    "excitation_diagnostics",
    "hac_lags",
    "hac_std_errors",
    "reduce_problem",
    "require_excitation",
]


@dataclass(frozen=True)
class ReducedProblem:
    """The QR-reduced weighted problem: ``|A theta - y|^2 = |R theta - z|^2 + rss0``."""

    R: np.ndarray
    z: np.ndarray
    rss0: float


def reduce_problem(motion: Motion) -> ReducedProblem:
    """The weighted problem of ``motion`` reduced by blockwise QR of ``[A y]`` (:class:`ReducedProblem`)."""
    Rz: Any = np.zeros((0, 11))
    for A, y in weighted_blocks(motion):
        block = np.asfortranarray(np.vstack([Rz, np.column_stack([A, y])]))  # LAPACK's layout: no copy
        Rz = scipy.linalg.qr(block, mode="r", overwrite_a=True, check_finite=False)[0][:11]
    if Rz.shape[0] < 11:
        raise IdentificationError("fewer regressor rows than parameters")
    return ReducedProblem(R=Rz[:10, :10], z=Rz[:10, 10], rss0=float(Rz[10, 10] ** 2))


def _describe_direction(v: np.ndarray) -> str:
    v = v / np.abs(v).max()
    order = np.argsort(-np.abs(v))
    parts = [f"{v[i]:+.2f} {THETA_NAMES[i]}" for i in order if abs(v[i]) >= 0.2]
    return " ".join(parts)


def excitation_diagnostics(R: np.ndarray) -> tuple[float, float, tuple[str, ...]]:
    """``(cond_SI, cond_scaled, weak_directions)`` of ``A^T A = R^T R``: condition numbers in SI and scaled
    parameters, and up to three least-excited scaled directions, described (smallest first)."""
    s_raw = np.linalg.svd(R, compute_uv=False)
    Rs = R * PARAM_SCALE[None, :]
    _, s, Vt = np.linalg.svd(Rs)
    cond_raw = float((s_raw[0] / s_raw[-1]) ** 2) if s_raw[-1] > 0 else math.inf
    cond = float((s[0] / s[-1]) ** 2) if s[-1] > 0 else math.inf
    weak: list[str] = []
    for i in range(9, -1, -1):
        ratio = (s[0] / s[i]) ** 2 if s[i] > 0 else math.inf
        if ratio < math.sqrt(IDENTIFICATION_CONDITION_MAX) and weak:
            break
        weak.append(f"{_describe_direction(Vt[i])} (condition {ratio:.3g})")
        if len(weak) == 3:
            break
    return cond_raw, cond, tuple(weak)


def hac_std_errors(
    motion: Motion, theta: np.ndarray, R: np.ndarray, lags: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Newey–West standard errors of theta, the residual RMS per axis (unweighted units) and the
    covariance matrix of theta."""
    scores = np.zeros((motion.n_samples, 10))
    sq = np.zeros(6)
    s0 = 0
    for A, y in weighted_blocks(motion):
        e = y - A @ theta
        B = e.size // 6
        scores[s0 : s0 + B] = np.einsum("bri,br->bi", A.reshape(B, 6, 10), e.reshape(B, 6))
        sq += np.sum((e.reshape(B, 6) / ROW_WEIGHT) ** 2, axis=0)
        s0 += B
    S = scores.T @ scores
    for lag in range(1, lags + 1):
        G = scores[lag:].T @ scores[:-lag]
        S += (1 - lag / (lags + 1)) * (G + G.T)
    Rinv = np.linalg.inv(R)
    info_inv = Rinv @ Rinv.T
    cov = info_inv @ S @ info_inv
    return np.sqrt(np.maximum(np.diag(cov), 0.0)), np.sqrt(sq / motion.n_samples), cov


def hac_lags(n: int, rate_hz: float, cutoff_hz: float) -> int:
    """Lag window of the Newey–West standard errors for ``n`` samples at ``rate_hz`` prefiltered at
    ``cutoff_hz`` (Hz)."""
    # Newey–West's rule of thumb, but at least three correlation times of the prefilter.
    return int(max(math.floor(4 * (n / 100) ** (2 / 9)), 3 * math.ceil(rate_hz / cutoff_hz)))


def require_excitation(cond: float, weak: tuple[str, ...], source: str) -> None:
    """Raise :class:`PoorExcitationError` (naming the weak directions) when the scaled condition number
    ``cond`` is not below ``IDENTIFICATION_CONDITION_MAX``."""
    if not cond < IDENTIFICATION_CONDITION_MAX:
        raise PoorExcitationError(
            f"{source}: poor excitation: condition number of A^T A (scaled parameters) is {cond:.3g}, above "
            f"{IDENTIFICATION_CONDITION_MAX:.3g}; least-excited parameter directions: {'; '.join(weak)}. "
            "Excite all six axes (translation and rotation), e.g. with the filtered PRBS of "
            "workbench.simulation.excitation."
        )
