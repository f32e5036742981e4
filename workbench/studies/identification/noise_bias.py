"""The thesis's noise level and its bias (Section 2.7): the shrinkage of an estimate, the calibration of
the white sensor noise to Table 2.8, and the unfiltered identification against the prediction (2.21).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.identification import (
    IdentificationResult,
    least_squares,
    motion_from_log,
    noise_bias_prediction,
    normal_equations,
    stacked_regressor,
)
from workbench.identification.log_format import log_from_signals
from workbench.model.quaternion import batch_exp, batch_multiply
from workbench.model.rigid_body import FlotorParams, load_flotor
from workbench.studies.identification.reference import load_table_2_8, shrinkage_targets
from workbench.studies.identification.runs import simulate_reusing_loop, true_pose_log
from workbench.studies.identification.settings import DEFAULT_FLOTOR

_LOG = logging.getLogger(__name__)

__all__ = [
    "NoiseBiasStudy",
    "calibrate_noise",
    "noise_bias_study",
    "shrinkage",
    "theta_shrinkage",
]


def shrinkage(result: IdentificationResult, truth: FlotorParams) -> tuple[float, float]:
    """Mass ratio and inertia-trace ratio of an estimate to the truth."""
    return result.mass / truth.mass, float(np.trace(result.inertia) / np.trace(truth.inertia))


def calibrate_noise(
    scn: Any,
    target_mass_ratio: float | None = None,
    target_trace_ratio: float | None = None,
    iterations: int = 6,
) -> tuple[Any, list[dict[str, float]]]:
    """Find the white sensor noise that reproduces Table 2.8's shrinkage on unfiltered poses.

    The bias (2.21) of a single parameter behaves like ``ratio = S / (S + c sigma^2)``, so each step
    rescales ``sigma`` by ``sqrt((1/target - 1) / (1/measured - 1))``: the position noise from the mass
    ratio, the attitude noise from the inertia-trace ratio. The targets default to Table 2.8 against
    Table 2.2. Returns the calibrated scenario and the iteration history.
    """
    if target_mass_ratio is None or target_trace_ratio is None:
        tm, tt = shrinkage_targets(load_table_2_8(), load_flotor(DEFAULT_FLOTOR))
        target_mass_ratio = tm if target_mass_ratio is None else target_mass_ratio
        target_trace_ratio = tt if target_trace_ratio is None else target_trace_ratio
    history = []
    for _ in range(iterations):
        res = simulate_reusing_loop(scn)
        r = least_squares(
            motion_from_log(log_from_signals(res.signals), prefilter="none"),
            rate_hz=scn.rate_hz,
            check_excitation=False,
        )
        mass_ratio, trace_ratio = shrinkage(r, scn.flotor)
        history.append(
            {
                "position_noise_m": scn.sensor.position_noise_m,
                "attitude_noise_rad": scn.sensor.attitude_noise_rad,
                "mass_ratio": mass_ratio,
                "trace_ratio": trace_ratio,
            }
        )
        _LOG.info("calibration: %s", history[-1])

        def step(ratio: float, target: float) -> float:
            ratio = min(max(ratio, 1e-3), 0.999)
            return math.sqrt((1 / target - 1) / (1 / ratio - 1))

        sensor = dataclasses.replace(
            scn.sensor,
            position_noise_m=scn.sensor.position_noise_m * step(mass_ratio, target_mass_ratio),
            attitude_noise_rad=scn.sensor.attitude_noise_rad * step(trace_ratio, target_trace_ratio),
        )
        scn = dataclasses.replace(scn, sensor=sensor)
    return scn, history


@dataclass(frozen=True)
class NoiseBiasStudy:
    """Identification on unfiltered poses against Table 2.8 and the prediction (2.21)."""

    truth: FlotorParams
    unfiltered: IdentificationResult
    filtered: IdentificationResult
    unbiased_theta: np.ndarray
    predicted_model: np.ndarray
    predicted_empirical: np.ndarray
    cross_terms: dict[str, float]


def noise_bias_study(scn: Any, replicas: int = 4) -> NoiseBiasStudy:
    """Section 2.7: shrinkage of the unfiltered estimate, measured and predicted by (2.21).

    ``unbiased_theta`` is least squares on the true poses of the same run (the estimator ``theta-hat`` of
    (2.21)); ``predicted_model`` uses ``Sigma`` from ``replicas`` independent sensor-noise sequences added
    to the true poses (noise independent of the wrench, as (2.21) assumes); ``predicted_empirical`` uses
    ``Sigma = W^T W`` of the run's own regressor error ``W``. ``cross_terms`` gives the sizes of the terms
    (2.21) drops, relative to ``|A^T A theta|``: ``W^T y`` (correlation of the error with the wrench
    through the feedback loop) and ``A^T W`` (finite-sample correlation).
    """
    res = simulate_reusing_loop(scn)
    rate = scn.rate_hz
    log = log_from_signals(res.signals, source="simulation:noise_bias")
    true_log = true_pose_log(res.signals, "simulation:noise_bias (true poses)")
    m_noisy = motion_from_log(log, prefilter="none")
    m_true = motion_from_log(true_log, prefilter="none")
    unfiltered = least_squares(m_noisy, rate_hz=rate, check_excitation=False)
    filtered = least_squares(motion_from_log(log, prefilter="elliptic"), rate_hz=rate)
    AtA, Aty = normal_equations(m_true)
    theta_hat = np.linalg.solve(AtA, Aty)

    A_true, y = stacked_regressor(m_true)
    A_noisy, _ = stacked_regressor(m_noisy)
    W = A_noisy - A_true
    predicted_empirical = noise_bias_prediction(AtA, W.T @ W, theta_hat)

    # Sensor-model replicas: the scenario's noise and quantisation on the true poses, open loop.
    rng = np.random.default_rng(scn.seed + 1000)
    sigma = np.zeros((10, 10))
    sen = scn.sensor
    for _ in range(replicas):
        p = res.signals["position"] + rng.normal(0.0, sen.position_noise_m, res.signals["position"].shape)
        if sen.position_quantum_m > 0:
            p = sen.position_quantum_m * np.floor(p / sen.position_quantum_m + 0.5)
        rot = rng.normal(0.0, sen.attitude_noise_rad, (p.shape[0], 3))
        if sen.attitude_quantum_rad > 0:
            # quantisation of the measured rotation vector, modelled as independent uniform error
            rot = rot + rng.uniform(-0.5, 0.5, rot.shape) * sen.attitude_quantum_rad
        q = batch_multiply(res.signals["attitude"], batch_exp(rot))
        sg = dict(res.signals)
        sg["position_measured"], sg["attitude_measured"] = p, q
        A_rep, _ = stacked_regressor(motion_from_log(log_from_signals(sg), prefilter="none"))
        Wr = A_rep - A_true
        sigma += Wr.T @ Wr / replicas
    predicted_model = noise_bias_prediction(AtA, sigma, theta_hat)
    scale = float(np.linalg.norm(AtA @ theta_hat))
    cross = {
        "W^T y": float(np.linalg.norm(W.T @ y) / scale),
        "A^T W theta": float(np.linalg.norm((A_true.T @ W + W.T @ A_true) @ theta_hat) / scale),
        "W^T W theta": float(np.linalg.norm(W.T @ W @ theta_hat) / scale),
    }
    return NoiseBiasStudy(
        scn.flotor, unfiltered, filtered, theta_hat, predicted_model, predicted_empirical, cross
    )


def theta_shrinkage(theta: np.ndarray, truth: FlotorParams) -> tuple[float, float]:
    """Mass ratio and inertia-trace ratio to the truth of a parameter vector ``theta`` (10 entries: m, m c,
    the upper triangle of the inertia about the origin)."""
    J = np.array(
        [[theta[4], theta[5], theta[6]], [theta[5], theta[7], theta[8]], [theta[6], theta[8], theta[9]]]
    )
    return float(theta[0] / truth.mass), float(np.trace(J) / np.trace(truth.inertia))
