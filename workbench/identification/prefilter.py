"""Prefilters of the logged poses and the acquisition-timing correction (thesis 2.4.2, 2.5, 2.5.4).

Offline, an 8th-order elliptic low-pass at 42.5 Hz run forwards and backwards (zero phase, 2.5); online, a
causal 5th-order Butterworth at 42.5 Hz whose low-frequency group delay (about 6 samples at 500 Hz) is
compensated (2.5.4). A multiplexed A/D converter reads the pose coordinates one after another (2.4.2):
:func:`resample_ahead` reads a prefiltered coordinate at the row's instant by Lagrange interpolation.
"""

from __future__ import annotations

import math

import numpy as np

from workbench.identification.errors import IdentificationInputError

__all__ = [
    "BUTTERWORTH_ORDER",
    "DEFAULT_CUTOFF_HZ",
    "ELLIPTIC_ORDER",
    "ELLIPTIC_RIPPLE_DB",
    "ELLIPTIC_STOPBAND_DB",
    "LAGRANGE_POINTS",
    "butterworth_prefilter",
    "elliptic_prefilter",
    "group_delay_samples",
    "resample_ahead",
]

#: Prefilter cutoff of the thesis (2.5, 2.5.4), Hz.
DEFAULT_CUTOFF_HZ = 42.5
#: Offline prefilter: order, passband ripple (dB), stopband attenuation (dB). The thesis gives only the
#: order and the cutoff; a 0.05 dB ripple keeps passband gain errors (applied twice) near 1 %.
ELLIPTIC_ORDER, ELLIPTIC_RIPPLE_DB, ELLIPTIC_STOPBAND_DB = 8, 0.05, 80.0
#: Online prefilter order (2.5.4).
BUTTERWORTH_ORDER = 5


# -- prefilters ------------------------------------------------------------------------------------------


def elliptic_prefilter(rate_hz: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> np.ndarray:
    """The offline prefilter (2.5): 8th-order elliptic low-pass, second-order sections, unit gain at DC.

    An even-order elliptic filter sits at the bottom of its passband ripple at DC; scaling it to unit DC
    gain keeps constant offsets (gravity, a static attitude) exact.
    """
    import scipy.signal as sig  # on use: ~2 s of CPU to import

    _check_cutoff(rate_hz, cutoff_hz)
    sos = sig.ellip(
        ELLIPTIC_ORDER, ELLIPTIC_RIPPLE_DB, ELLIPTIC_STOPBAND_DB, cutoff_hz, fs=rate_hz, output="sos"
    )
    return _unit_dc(sos)


def butterworth_prefilter(rate_hz: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> np.ndarray:
    """The online prefilter (2.5.4): causal 5th-order Butterworth low-pass, second-order sections."""
    import scipy.signal as sig  # on use: ~2 s of CPU to import

    _check_cutoff(rate_hz, cutoff_hz)
    return np.asarray(sig.butter(BUTTERWORTH_ORDER, cutoff_hz, fs=rate_hz, output="sos"))


def group_delay_samples(sos: np.ndarray, rate_hz: float, band_hz: float) -> float:
    """Mean group delay of a filter over ``[0, band_hz]``, in samples.

    For the 5th-order Butterworth at 42.5 Hz and 500 Hz this is about 6 samples (12 ms); the thesis
    accounted for "approximately 7 samples (14 ms)" (2.5.4).
    """
    import scipy.signal as sig  # on use: ~2 s of CPU to import

    w = np.linspace(0.0, band_hz, 64)[1:]
    b, a = sig.sos2tf(sos)
    _, gd = sig.group_delay((b, a), w=w, fs=rate_hz)
    return float(np.mean(gd))


def _check_cutoff(rate_hz: float, cutoff_hz: float) -> None:
    """Raise :class:`IdentificationInputError` unless ``0 < cutoff_hz < rate_hz / 2``."""
    if not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < rate_hz / 2):
        hint = ""
        if math.isfinite(cutoff_hz) and cutoff_hz > 0 and rate_hz < 2 * cutoff_hz:
            hint = (
                f"; the log's sampling interval is {1 / rate_hz:.6g} s: if its time column t is not in "
                "seconds (e.g. milliseconds), convert it, else choose a lower cutoff"
            )
        raise IdentificationInputError(
            f"prefilter cutoff must lie in (0, {rate_hz / 2:g}) Hz (below the Nyquist frequency of the "
            f"{rate_hz:g} Hz log), got {cutoff_hz!r}{hint}"
        )


def _unit_dc(sos: np.ndarray) -> np.ndarray:
    sos = np.array(sos, dtype=float)
    gains = sos[:, :3].sum(axis=1) / sos[:, 3:].sum(axis=1)
    sos[0, :3] /= np.prod(gains)
    return sos


# -- acquisition timing ---------------------------------------------------------------------------------

#: Points of the Lagrange interpolator that resamples skewed coordinates (order 5: at 40 Hz and 500 Hz
#: its error is about 1e-4 of the signal, against the 13 % phase error of a 0.5 ms skew left alone).
LAGRANGE_POINTS = 6


def resample_ahead(x: np.ndarray, shift_samples: float) -> np.ndarray:
    """``x`` read ``shift_samples`` later: ``y[k] ~ x(k + shift)``, by centred Lagrange interpolation.

    For a band-limited (prefiltered) signal sampled well above its band. Near the ends the samples are
    held (those rows are trimmed afterwards).

    Parameters
    ----------
    x : ndarray, shape (N,)
        Regularly sampled signal.
    shift_samples : float
        Advance, samples (may be negative or exceed one).
    """
    whole = math.floor(shift_samples)
    frac = shift_samples - whole
    half = LAGRANGE_POINTS // 2
    nodes = np.arange(-half + 1, half + 1)  # -2 .. 3 for six points: centred on [0, 1]
    weights = np.array(
        [
            np.prod([(frac - nodes[j]) / (nodes[i] - nodes[j]) for j in range(nodes.size) if j != i])
            for i in range(nodes.size)
        ]
    )
    pad = half + abs(whole) + 1
    xp = np.pad(np.asarray(x, dtype=float), pad, mode="edge")
    n = x.shape[0]
    out = np.zeros(n)
    for w, m in zip(weights, nodes, strict=True):
        start = pad + whole + m
        out += w * xp[start : start + n]
    return out
