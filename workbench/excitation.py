"""Excitation for inertial parameter identification: a filtered pseudo-random binary wrench (thesis 2.5.2).

Each of the six wrench components gets its own pseudo-random binary sequence (levels ``+-amplitude``, a new
seeded random sign every bit period), smoothed by a causal low-pass Butterworth filter so that the motion
has little content above the cutoff, where differentiated position noise dominates (thesis 2.5.2, 2.7).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal as sig

__all__ = ["EXCITATION_FILTER_ORDER", "bit_period_samples", "prbs_wrench"]

#: Order of the Butterworth low-pass that band-limits the binary sequence.
EXCITATION_FILTER_ORDER = 4


def bit_period_samples(rate_hz: float, cutoff_hz: float) -> int:
    """Samples per binary bit: half a period of the cutoff frequency (at least one sample).

    A bit of length ``1/(2 f_c)`` puts the first null of the sequence's sinc-shaped spectrum at ``2 f_c``,
    so most of its power lies below the filter cutoff instead of being thrown away by the filter.
    """
    return max(1, round(rate_hz / (2.0 * cutoff_hz)))


def prbs_wrench(
    rng: np.random.Generator,
    n_samples: int,
    rate_hz: float,
    amplitude_force_N: float,
    amplitude_torque_Nm: float,
    cutoff_hz: float,
) -> np.ndarray:
    """A filtered pseudo-random binary wrench on all six axes, body frame, about the flotor origin.

    Parameters
    ----------
    rng : numpy.random.Generator
        Seeded generator; the six axes draw independent sign sequences from it.
    n_samples : int
        Number of samples (one per control update), >= 1.
    rate_hz : float
        Sample rate, Hz.
    amplitude_force_N : float
        Level of the binary force sequences before filtering, N (>= 0). The filtered signal is bounded
        by the level times the l1 norm of the filter's impulse response (about 1.3 for the 4th-order
        Butterworth) and typically peaks near 1.2 times the level after a sign change.
    amplitude_torque_Nm : float
        Level of the binary torque sequences before filtering, N m (>= 0).
    cutoff_hz : float
        Cutoff of the smoothing Butterworth low-pass, Hz, in ``(0, rate_hz / 2)``.

    Returns
    -------
    ndarray, shape (n_samples, 6)
        ``[fx, fy, fz, tx, ty, tz]`` (N, N m); row ``k`` is held over ``[t_k, t_k+1)``. It starts from
        zero (the filter starts at rest), so switching it on does not kick the body.
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) or n_samples < 1:
        raise ValueError(f"prbs_wrench: n_samples must be an integer >= 1, got {n_samples!r}")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"prbs_wrench: rate_hz must be a finite number > 0 Hz, got {rate_hz!r}")
    for name, value in (
        ("amplitude_force_N", amplitude_force_N),
        ("amplitude_torque_Nm", amplitude_torque_Nm),
    ):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"prbs_wrench: {name} must be a finite number >= 0, got {value!r}")
    if not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < rate_hz / 2):
        raise ValueError(
            f"prbs_wrench: cutoff_hz must lie in (0, rate_hz/2) = (0, {rate_hz / 2:g}) Hz, got {cutoff_hz!r}"
        )
    n = int(n_samples)
    period = bit_period_samples(rate_hz, cutoff_hz)
    n_bits = -(-n // period)
    bits = rng.choice(np.array([-1.0, 1.0]), size=(n_bits, 6))
    binary = np.repeat(bits, period, axis=0)[:n]
    sos = sig.butter(EXCITATION_FILTER_ORDER, cutoff_hz, btype="low", fs=rate_hz, output="sos")
    # One sample of delay makes the first row exactly zero (the filter output before any input).
    smooth = np.vstack([np.zeros((1, 6)), sig.sosfilt(sos, binary, axis=0)[:-1]])
    scale = np.array([amplitude_force_N] * 3 + [amplitude_torque_Nm] * 3)
    return np.asarray(smooth * scale, dtype=float)
