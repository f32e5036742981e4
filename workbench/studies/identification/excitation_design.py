"""The identification experiment's excitation: the thesis-like low-pass PRBS scaled to the motion limits,
the closed loop's measured impulse responses, and the band-passed PRBS whose six channel levels are designed
from them within the motion and coil-current limits.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.signal as sig

from workbench.model.quaternion import batch_log
from workbench.simulation.excitation import ShapedExcitation, design_amplitudes, prbs_channels
from workbench.simulation.simulate import Excitation
from workbench.studies.identification.runs import peak_motion, simulate_reusing_loop
from workbench.studies.identification.settings import (
    EXCITATION_BAND_HZ,
    IMPULSE_RESPONSE_S,
    MOTION_LIMITS,
    PEAK_SKIP_S,
)

__all__ = [
    "ClosedLoopResponses",
    "channel_responses",
    "closed_loop_responses",
    "design_excitation",
    "design_thesis_excitation",
]


def design_thesis_excitation(scn: Any, limits: tuple[float, float] = MOTION_LIMITS) -> Any:
    """Scale the scenario's low-pass PRBS so that the peak motion stays within ``limits`` (m, rad).

    A force-only trial sets the force level for a peak displacement of ``limits[0]``, a torque-only trial
    the torque level for a peak angle of ``limits[1]``; then both are scaled by a common factor so that the
    combined motion also stays within both limits (forces also turn a body whose centre of mass is off the
    origin). This is the excitation the noise level was calibrated with, and that of the first pass.
    """
    if scn.excitation is None:
        raise ValueError(f"scenario {scn.name}: no [excitation] to design")
    exc = scn.excitation

    def peaks(force: float, torque: float) -> tuple[float, float]:
        trial = dataclasses.replace(
            scn, excitation=dataclasses.replace(exc, amplitude_force_N=force, amplitude_torque_Nm=torque)
        )
        return peak_motion(simulate_reusing_loop(trial).signals)

    force = exc.amplitude_force_N * limits[0] / peaks(exc.amplitude_force_N, 0.0)[0]
    torque = exc.amplitude_torque_Nm * limits[1] / peaks(0.0, exc.amplitude_torque_Nm)[1]
    pos, ang = peaks(force, torque)
    common = min(1.0, limits[0] / pos, limits[1] / ang)
    return dataclasses.replace(
        scn,
        excitation=dataclasses.replace(
            exc, amplitude_force_N=force * common, amplitude_torque_Nm=torque * common
        ),
    )


@dataclass(frozen=True)
class _ImpulseExcitation(Excitation):
    """One sample of ``magnitude`` (N or N m) on wrench channel ``channel`` at update ``at_sample``."""

    channel: int = 0
    at_sample: int = 0
    magnitude: float = 0.0

    def samples(self, n: int, rate_hz: float) -> np.ndarray:
        """The impulse, shape ``(n, 6)``."""
        w = np.zeros((n, 6))
        w[self.at_sample, self.channel] = self.magnitude
        return w


@dataclass(frozen=True)
class ClosedLoopResponses:
    """The closed loop's impulse responses, hover wrench and noise-driven motion, from trial runs.

    Attributes
    ----------
    impulse : ndarray, shape (L, 6, 12)
        Response to a one-sample unit wrench (1 N, 1 N m) on each channel (about the origin): true
        position (m, 3), rotation vector (rad, 3) and applied wrench (N, N m, 6; includes the impulse).
    hover_wrench : ndarray, shape (6,)
        Applied wrench at rest (the weight and its torque), N and N m.
    noise_peaks : ndarray, shape (12,)
        Peaks caused by the sensor noise alone, without excitation: position (m, 3), angle (rad, 3) and coil
        currents about their hover values (A, 6).
    """

    impulse: np.ndarray
    hover_wrench: np.ndarray
    noise_peaks: np.ndarray


def _outputs(signals: dict[str, np.ndarray]) -> np.ndarray:
    return np.hstack([signals["position"], batch_log(signals["attitude"]), signals["wrench_applied"]])


def closed_loop_responses(
    scn: Any, actuation: Any, response_s: float = IMPULSE_RESPONSE_S, noise_s: float | None = None
) -> ClosedLoopResponses:
    """Measure the closed loop's responses by trial runs of the scenario.

    Impulse responses: one run per channel with a single impulse, minus a run without, all with the same
    sensor-noise sequence, so that the noise-driven motion cancels (the loop is linear at these amplitudes;
    the scenario must have no quantisation). Noise-driven peaks: a run with the scenario's noise and no
    excitation, ``noise_s`` long (default the scenario's duration). The same built loop serves every run.
    """
    if scn.sensor.position_quantum_m > 0 or scn.sensor.attitude_quantum_rad > 0:
        raise ValueError(
            f"scenario {scn.name}: closed_loop_responses needs a linear loop; the sensor quantises "
            f"(position_quantum_m {scn.sensor.position_quantum_m}, attitude_quantum_rad "
            f"{scn.sensor.attitude_quantum_rad})"
        )
    rate = scn.rate_hz
    k0 = 50
    n_lag = round(response_s * rate)
    trial = dataclasses.replace(scn, duration_s=(k0 + n_lag) / rate)

    def run(channel: int, magnitude: float) -> np.ndarray:
        exc = _ImpulseExcitation(0.0, 0.0, 1.0, channel=channel, at_sample=k0, magnitude=magnitude)
        return _outputs(simulate_reusing_loop(dataclasses.replace(trial, excitation=exc)).signals)[
            k0 : k0 + n_lag
        ]

    base = run(0, 0.0)
    H = np.zeros((n_lag, 6, 12))
    for j in range(6):
        unit = 1.0 if j < 3 else 0.01  # small enough to stay linear, large against rounding
        H[:, j, :] = (run(j, unit) - base) / unit
    noisy = dataclasses.replace(
        scn, excitation=None, duration_s=scn.duration_s if noise_s is None else noise_s
    )
    sg = simulate_reusing_loop(noisy).signals
    k1 = int(np.searchsorted(sg["t"], PEAK_SKIP_S))
    out = _outputs(sg)[k1:]
    hover = np.median(out[:, 6:], axis=0)  # the weight and its torque (the noise-driven part is zero-mean)
    currents = (out[:, 6:] - hover) @ actuation.inverse.T
    peaks = np.concatenate([np.abs(out[:, :6]).max(axis=0), np.abs(currents).max(axis=0)])
    return ClosedLoopResponses(H, hover, peaks)


def channel_responses(
    responses: ClosedLoopResponses, channels: np.ndarray, force_point_m: Any, actuation: Any
) -> np.ndarray:
    """Responses to each excitation channel at unit level, by convolution with the impulse responses.

    Parameters
    ----------
    responses : ClosedLoopResponses
    channels : ndarray, shape (T, 6)
        Unit-level channel sequences (:func:`workbench.simulation.excitation.prbs_channels`).
    force_point_m : array-like, shape (3,)
        Where the force channels act (body frame, m): they then carry the moment ``r x f`` as well.
    actuation : ActuationModel
        Maps the applied wrench to coil currents.

    Returns
    -------
    ndarray, shape (T, 6, 12)
        Position (m, 3), angle (rad, 3) and coil current deviations (A, 6) per channel.
    """
    T = channels.shape[0]
    r = np.asarray(force_point_m, dtype=float)
    H = responses.impulse
    Hc = np.concatenate([H[:, :, :6], H[:, :, 6:] @ actuation.inverse.T], axis=2)
    R = np.zeros((T, 6, 12))
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1.0
        if j < 3:
            e[3:] = np.cross(r, e[:3])
        h = np.einsum("tki,k->ti", Hc, e)
        R[:, j, :] = sig.fftconvolve(channels[:, j : j + 1], h, axes=0)[:T]
    return R


def design_excitation(
    scn: Any,
    responses: ClosedLoopResponses,
    actuation: Any,
    force_point_m: Any = (0.0, 0.0, 0.0),
    band_hz: tuple[float, float] = EXCITATION_BAND_HZ,
    limits: tuple[float, float] = MOTION_LIMITS,
) -> ShapedExcitation:
    """The band-passed PRBS with six channel levels designed for this closed loop (module docstring, 2.).

    Each peak displacement (``limits[0]``, m), angle (``limits[1]``, rad) and coil current (the actuation's
    limit, A) is kept within its limit less what the sensor noise causes by itself. The sign sequences come
    from the seed of the scenario's ``[excitation]``; the force acts at ``force_point_m``.
    """
    if scn.excitation is None:
        raise ValueError(f"scenario {scn.name}: no [excitation] (its seed seeds the design)")
    low, high = band_hz
    rng = np.random.default_rng(scn.excitation.seed)
    channels = prbs_channels(rng, scn.n_steps, scn.rate_hz, high, low)
    R = channel_responses(responses, channels, force_point_m, actuation)
    lim = np.concatenate([[limits[0]] * 3, [limits[1]] * 3, actuation.current_limits])
    room = lim - responses.noise_peaks
    if np.any(room <= 0):
        raise ValueError(
            f"scenario {scn.name}: the sensor noise alone moves the body or drives the coils beyond the "
            f"limits (noise peaks {responses.noise_peaks.tolist()}, limits {lim.tolist()})"
        )
    hover_currents = actuation.currents(responses.hover_wrench)
    offsets = np.concatenate([np.zeros(6), hover_currents])
    levels = design_amplitudes(R, room, offsets)
    r = np.asarray(force_point_m, dtype=float)
    base = ShapedExcitation(
        1.0, 1.0, high, scn.excitation.seed, (float(r[0]), float(r[1]), float(r[2])), low_hz=low
    )
    return ShapedExcitation.with_amplitudes(base, levels)
