"""The motion terms of the regressor from a log's poses, and the wrench aligned with them (thesis 2.5).

Positions and attitudes are low-pass filtered (:mod:`workbench.identification.prefilter`); attitudes as
rotation vectors about a reference attitude, after making the quaternion signs continuous. The
acceleration of the origin is the central second difference of the position, rotated into the body frame;
the body angular velocity and acceleration come from the relative rotations ``log(q_k^* q_k+1)`` between
samples (the mean and the difference of two neighbouring ones). A log row at ``t_k`` holds the wrench
applied over ``[t_k, t_k+1)`` and a central difference at ``t_k`` averages the motion over
``[t_k-1, t_k+1]`` with a triangular weight, so it is paired with the mean of the wrenches of rows ``k-1``
and ``k`` (the equation key, "Logs from a rig").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from workbench.core.units import GRAVITY
from workbench.identification.errors import IdentificationInputError
from workbench.identification.log_format import IdentificationLog
from workbench.identification.prefilter import (
    DEFAULT_CUTOFF_HZ,
    LAGRANGE_POINTS,
    butterworth_prefilter,
    elliptic_prefilter,
    group_delay_samples,
    resample_ahead,
)
from workbench.model.quaternion import (
    batch_conjugate,
    batch_exp,
    batch_log,
    batch_multiply,
    batch_rotate_to_body,
    batch_sign_continuous,
)

__all__ = ["FilterKind", "Motion", "minimum_rows", "motion_from_log"]

_G_INERTIAL = np.array([0.0, 0.0, -GRAVITY])


@dataclass(frozen=True)
class Motion:
    """The regressor inputs and the aligned wrench at the samples used for identification.

    Attributes
    ----------
    index : ndarray of int, shape (M,)
        Log rows the samples belong to.
    a_minus_g : ndarray, shape (M, 3)
        Acceleration of the origin minus gravity, body frame, m/s^2.
    omega, omega_dot : ndarray, shape (M, 3)
        Body angular velocity (rad/s) and acceleration (rad/s^2).
    wrench : ndarray, shape (M, 6)
        Applied wrench aligned with the differences (mean of rows k-1 and k, or delayed), N and N m.
    """

    index: np.ndarray
    a_minus_g: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray
    wrench: np.ndarray

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.index.shape[0])


FilterKind = Literal["elliptic", "butterworth", "none"]

#: Fewest samples left after trimming (one per parameter).
_MIN_SAMPLES = 10


def minimum_rows(
    prefilter: FilterKind,
    rate_hz: float,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    *,
    trim_s: float = 0.1,
    delay_samples: float | None = None,
) -> int:
    """Fewest log rows :func:`motion_from_log` can use with this prefilter at ``rate_hz`` (Hz): the trimmed
    transients at both ends (``trim_s``, s), the central differences, ten samples for the ten parameters,
    and more than the zero-phase filter's edge padding.

    Raises
    ------
    IdentificationInputError
        When the cutoff is not below the Nyquist frequency (with a hint on the time unit).
    """
    delay = 0.0
    pad = 0
    if prefilter == "elliptic":
        sos = elliptic_prefilter(rate_hz, cutoff_hz)
        pad = 3 * (2 * sos.shape[0] + 1)  # scipy.signal.sosfiltfilt's default edge padding
    elif prefilter == "butterworth":
        sos = butterworth_prefilter(rate_hz, cutoff_hz)
        delay = group_delay_samples(sos, rate_hz, cutoff_hz / 2) if delay_samples is None else delay_samples
    margin = max(round(trim_s * rate_hz), math.ceil(delay) + 1, LAGRANGE_POINTS)
    return int(max(2 * margin + _MIN_SAMPLES + 2, pad + 1))


def motion_from_log(
    log: IdentificationLog,
    *,
    prefilter: FilterKind = "elliptic",
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    align: bool = True,
    delay_samples: float | None = None,
    filter_wrench: bool = True,
    trim_s: float = 0.1,
    sample_age_s: Sequence[float] | None = None,
) -> Motion:
    """Differentiate a log's poses and align its wrench (see the module docstring).

    Parameters
    ----------
    log : IdentificationLog
        The validated log.
    prefilter : {"elliptic", "butterworth", "none"}
        ``"elliptic"``: zero-phase offline filter; ``"butterworth"``: causal online filter with its
        group delay compensated by delaying the wrench; ``"none"``: raw differences (as for Table 2.8).
    cutoff_hz : float
        Prefilter cutoff, Hz.
    align : bool
        Pair the difference at ``t_k`` with the mean wrench of rows ``k-1`` and ``k`` (correct for the
        rig timing). ``False`` pairs it with row ``k`` alone (half a sample off; for comparison).
    delay_samples : float, optional
        With ``prefilter="butterworth"`` and ``filter_wrench=False``: the group delay compensated by
        delaying the wrench, samples; by default the filter's mean group delay over the band up to half
        the cutoff (:func:`group_delay_samples`), the thesis's "approximately 7 samples" (2.5.4).
    filter_wrench : bool
        Pass the aligned wrench through the same filter as the poses (zero phase offline, causal online).
        The regression is then consistent at every frequency: the filter's gain ripple and, online, its
        whole phase response (the group delay, exactly) cancel between the two sides. ``False`` filters
        only the poses, as the thesis did; online, the group delay is then compensated as a pure delay.
    trim_s : float
        Samples within this time of either end are dropped (filter transients), s.
    sample_age_s : sequence of 6 floats, optional
        Known acquisition timing: how long before ``t_k`` each pose coordinate ``(x, y, z, rx, ry, rz)``
        of row ``k`` was read, s (a multiplexed A/D converter reads them one after another, 2.4.2; the
        sensor model's ``workbench.model.sensor.SKEW_OFFSETS_S``). After prefiltering, each coordinate is
        resampled at ``t_k`` (:func:`resample_ahead`), so that all of them and the wrench refer to the
        same instant. Online this needs ``LAGRANGE_POINTS // 2`` samples of look-ahead: the estimate runs
        that many samples (6 ms at 500 Hz) later. ``None`` (default): take every coordinate at ``t_k``.

    Returns
    -------
    Motion
    """
    import scipy.signal as sig  # on use: ~2 s of CPU to import

    n = log.n_samples
    dt = log.dt
    rate = 1.0 / dt
    if prefilter not in ("elliptic", "butterworth", "none"):
        raise IdentificationInputError(
            f"prefilter must be 'elliptic', 'butterworth' or 'none', got {prefilter!r}"
        )
    try:
        need = minimum_rows(prefilter, rate, cutoff_hz, trim_s=trim_s, delay_samples=delay_samples)
    except IdentificationInputError as exc:
        raise IdentificationInputError(f"{log.source}: {exc}") from None
    if n < need:
        raise IdentificationInputError(
            f"{log.source}: {n} rows ({n * dt:.3g} s at {rate:g} Hz); identification with the {prefilter} "
            f"prefilter needs at least {need} rows ({need * dt:.3g} s): {trim_s:g} s of filter transients is "
            f"dropped at each end and at least {_MIN_SAMPLES} samples must remain for the ten parameters"
        )
    p = np.array(log.position, dtype=float)
    q = batch_sign_continuous(np.array(log.attitude, dtype=float))
    q_ref = q[n // 2]
    phi = batch_log(batch_multiply(batch_conjugate(q_ref)[None, :], q))
    delay = 0.0
    if prefilter == "elliptic":
        sos = elliptic_prefilter(rate, cutoff_hz)
        p = sig.sosfiltfilt(sos, p, axis=0)
        phi = sig.sosfiltfilt(sos, phi, axis=0)
    elif prefilter == "butterworth":
        sos = butterworth_prefilter(rate, cutoff_hz)
        # Start the causal filter in its steady state for the first sample (no start-up transient).
        zi = sig.sosfilt_zi(sos)
        p = sig.sosfilt(sos, p, axis=0, zi=zi[:, :, None] * p[0])[0]
        phi = sig.sosfilt(sos, phi, axis=0, zi=zi[:, :, None] * phi[0])[0]
        if not filter_wrench:
            delay = group_delay_samples(sos, rate, cutoff_hz / 2) if delay_samples is None else delay_samples
    if sample_age_s is not None:
        age = np.asarray(sample_age_s, dtype=float)
        if age.shape != (6,) or not np.all(np.isfinite(age)) or np.any(np.abs(age) >= dt * n / 4):
            raise IdentificationInputError(
                f"{log.source}: sample_age_s must be 6 finite times (s) for x, y, z, rx, ry, rz, much "
                f"shorter than the log, got {sample_age_s!r}"
            )
        # Small rotations about q_ref: the body-frame rotation-vector components read by the sensor are
        # those of phi to first order, so each can be shifted in time on its own.
        p = np.column_stack([resample_ahead(p[:, j], age[j] / dt) for j in range(3)])
        phi = np.column_stack([resample_ahead(phi[:, j], age[3 + j] / dt) for j in range(3)])
    qf = batch_multiply(q_ref[None, :], batch_exp(phi))

    # Central differences at k = 1 .. n-2.
    acc = (p[2:] - 2 * p[1:-1] + p[:-2]) / dt**2
    a_minus_g = batch_rotate_to_body(qf[1:-1], acc - _G_INERTIAL)
    # Body rotation over [t_k, t_k+1], k = 0 .. n-2.
    dphi = batch_log(batch_multiply(batch_conjugate(qf[:-1]), qf[1:]))
    omega = (dphi[1:] + dphi[:-1]) / (2 * dt)
    omega_dot = (dphi[1:] - dphi[:-1]) / dt**2
    k = np.arange(1, n - 1)

    w = np.asarray(log.wrench, dtype=float)
    w_aligned = 0.5 * (w[:-2] + w[1:-1]) if align else w[1:-1].copy()
    if filter_wrench and prefilter == "elliptic":
        w_aligned = sig.sosfiltfilt(sos, w_aligned, axis=0)
    elif filter_wrench and prefilter == "butterworth":
        w_aligned = sig.sosfilt(sos, w_aligned, axis=0, zi=zi[:, :, None] * w_aligned[0])[0]
    if delay:
        # The filtered motion at row k describes the body about `delay` samples earlier: pair it with the
        # wrench that far back (linear interpolation between rows for the fractional part).
        src = k - delay
        w_aligned = np.column_stack([np.interp(src, k, w_aligned[:, j]) for j in range(6)])

    margin = max(round(trim_s * rate), math.ceil(delay) + 1, LAGRANGE_POINTS)
    keep = slice(margin, max(margin, k.size - margin))
    if k[keep].size < _MIN_SAMPLES:
        raise IdentificationInputError(
            f"{log.source}: {n} samples leave {k[keep].size} after trimming {trim_s} s at each end; "
            "the log is too short to identify ten parameters"
        )
    return Motion(
        index=k[keep],
        a_minus_g=a_minus_g[keep],
        omega=omega[keep],
        omega_dot=omega_dot[keep],
        wrench=w_aligned[keep],
    )
