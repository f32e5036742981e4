"""The regressor (2.10) for many samples at once, weighted rows, normal equations and the noise bias (2.21).

Rows are weighted to make force and torque residuals commensurate: torque rows are divided by a reference
length (:data:`TORQUE_LENGTH_M`), the same in every estimator so that their results can be compared; the
parameters are scaled by the same length (:data:`PARAM_SCALE`) for condition numbers and solvers.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from workbench.identification.motion import Motion
from workbench.model.quaternion import batch_skew

__all__ = [
    "BLOCK_SAMPLES",
    "PARAM_SCALE",
    "ROW_WEIGHT",
    "TORQUE_LENGTH_M",
    "noise_bias_prediction",
    "normal_equations",
    "regressor_rows",
    "stacked_regressor",
    "weighted_blocks",
]

#: Reference length that makes torque rows commensurate with force rows (torque / L ~ force), m: about the
#: flotor's radius of gyration sqrt(J/m) = sqrt(0.8e-3 / 0.6) ~ 0.04 m. Also the length scale of the
#: parameter scaling used for condition numbers (m: kg, m c: kg L, J: kg L^2).
TORQUE_LENGTH_M = 0.05
#: Samples per block when the regressor is stacked and reduced by QR.
BLOCK_SAMPLES = 100_000
#: Scale of the parameters (kg, kg L, kg L^2 with L = :data:`TORQUE_LENGTH_M`): ``theta = PARAM_SCALE *
#: theta_scaled``, for condition numbers, the consistent solver and the recursive estimator.
PARAM_SCALE = np.array([1.0, *[TORQUE_LENGTH_M] * 3, *[TORQUE_LENGTH_M**2] * 6])
#: Weights of the six rows of a sample (force rows 1, torque rows 1 / :data:`TORQUE_LENGTH_M`).
ROW_WEIGHT = np.array([1.0, 1.0, 1.0, *[1.0 / TORQUE_LENGTH_M] * 3])


def _dot_map_rows(w: np.ndarray) -> np.ndarray:
    """The 3x6 map [w .] of (2.11) for every row."""
    z = np.zeros(w.shape[0])
    w1, w2, w3 = w[:, 0], w[:, 1], w[:, 2]
    return np.stack(
        [
            np.stack([w1, w2, w3, z, z, z], axis=1),
            np.stack([z, w1, z, w2, w3, z], axis=1),
            np.stack([z, z, w1, z, w2, w3], axis=1),
        ],
        axis=1,
    )


def regressor_rows(a_minus_g: np.ndarray, omega: np.ndarray, omega_dot: np.ndarray) -> np.ndarray:
    """The regressor (2.10) for many samples at once, shape (M, 6, 10); equals
    :data:`workbench.model.rigid_body.regressor` row by row (tested)."""
    M = a_minus_g.shape[0]
    A = np.zeros((M, 6, 10))
    W = batch_skew(omega)
    A[:, :3, 0] = a_minus_g
    A[:, :3, 1:4] = batch_skew(omega_dot) + W @ W
    A[:, 3:, 1:4] = -batch_skew(a_minus_g)
    A[:, 3:, 4:] = _dot_map_rows(omega_dot) + W @ _dot_map_rows(omega)
    return A


def weighted_blocks(motion: Motion) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Weighted regressor rows and wrenches, ``BLOCK_SAMPLES`` samples at a time: (6B x 10, 6B)."""
    for s in range(0, motion.n_samples, BLOCK_SAMPLES):
        e = min(s + BLOCK_SAMPLES, motion.n_samples)
        A = regressor_rows(motion.a_minus_g[s:e], motion.omega[s:e], motion.omega_dot[s:e])
        A = A * ROW_WEIGHT[None, :, None]
        y = motion.wrench[s:e] * ROW_WEIGHT[None, :]
        yield A.reshape(-1, 10), y.reshape(-1)


def normal_equations(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """The weighted normal equations ``(A^T A, A^T y)`` of (2.15) (rows weighted as in every estimator)."""
    AtA = np.zeros((10, 10))
    Aty = np.zeros(10)
    for A, y in weighted_blocks(motion):
        AtA += A.T @ A
        Aty += A.T @ y
    return AtA, Aty


def stacked_regressor(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """The whole weighted stacked regressor and wrench, ``(6M x 10, 6M)`` (for small studies only)."""
    parts = list(weighted_blocks(motion))
    return np.vstack([a for a, _ in parts]), np.concatenate([y for _, y in parts])


def noise_bias_prediction(AtA: np.ndarray, sigma: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The expected estimate with regressor noise of covariance ``sigma`` (2.21):
    ``E[theta'] = (A^T A + Sigma)^-1 (A^T A) theta``, all in the weighted rows of :func:`normal_equations`."""
    return np.asarray(np.linalg.solve(AtA + sigma, AtA @ theta))
