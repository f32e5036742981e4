"""Inertial parameter identification from logged poses and wrenches (thesis Chapter 2).

The Newton–Euler equations about the flotor origin are linear in the ten inertial parameters (2.10),
``y = A(a - g, omega, omega_dot) theta``, with ``theta = [m, m c, J11, J12, J13, J22, J23, J33]`` and the
regressor of :data:`workbench.model.rigid_body.regressor`. The motion terms are computed from the logged poses:

* positions and attitudes are low-pass filtered (offline: an 8th-order elliptic filter at 42.5 Hz run
  forwards and backwards, zero phase, 2.5; online: a causal 5th-order Butterworth at 42.5 Hz whose
  low-frequency group delay, about 6 samples at 500 Hz, is compensated by delaying the wrench, 2.5.4);
  attitudes are filtered as rotation vectors about a reference attitude, after making the quaternion
  signs continuous;
* the acceleration of the origin is the central second difference of the position, rotated into the body
  frame; the body angular velocity and acceleration come from the relative rotations
  ``log(q_k^* q_k+1)`` between samples (the mean and the difference of two neighbouring ones);
* timing: a log row at ``t_k`` holds the wrench applied over ``[t_k, t_k+1)``, and a central difference at
  ``t_k`` averages the motion over ``[t_k-1, t_k+1]`` with a triangular weight, so it is paired with the
  mean of the wrenches of rows ``k-1`` and ``k`` (the equation key, "Logs from a rig");
* acquisition timing (optional, ``sample_age_s``): a multiplexed A/D converter reads the pose coordinates
  one after another (2.4.2); given how long before ``t_k`` each was read, the prefiltered coordinates are
  resampled at ``t_k`` by Lagrange interpolation (:func:`resample_ahead`).

Estimators: :func:`least_squares` (QR of the stacked regressor, accumulated blockwise so that a million
samples fit in memory, with diagnostics), :class:`RecursiveLeastSquares` and :func:`recursive_least_squares`
(forgetting factor 0.9999, symmetric Joseph-form covariance update), and :func:`consistent_least_squares`
(least squares subject to a positive definite pseudo-inertia matrix, the LMI of Wensing, Kim and Slotine
2017, solved by cvxpy with Clarabel when the plain estimate violates it).

Rows are weighted to make force and torque residuals commensurate: torque rows are divided by a reference
length (:data:`TORQUE_LENGTH_M`), the same in every estimator so that their results can be compared.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg
import scipy.signal as sig

from workbench.core.tolerances import (
    IDENTIFICATION_CONDITION_MAX,
    PSEUDO_INERTIA_MIN,
)
from workbench.core.units import GRAVITY
from workbench.identification.log_format import IdentificationLog
from workbench.model.rigid_body import THETA_NAMES, FlotorParams

__all__ = [
    "DEFAULT_CUTOFF_HZ",
    "FORGETTING_FACTOR",
    "TORQUE_LENGTH_M",
    "IdentificationError",
    "IdentificationResult",
    "Motion",
    "PoorExcitationError",
    "RecursiveLeastSquares",
    "about_point",
    "butterworth_prefilter",
    "consistent_least_squares",
    "elliptic_prefilter",
    "group_delay_samples",
    "identify",
    "is_physically_consistent",
    "least_squares",
    "motion_from_log",
    "noise_bias_prediction",
    "normal_equations",
    "origin_transform",
    "pseudo_inertia",
    "recursive_least_squares",
    "regressor_rows",
    "resample_ahead",
    "stacked_regressor",
]

_LOG = logging.getLogger(__name__)

#: Prefilter cutoff of the thesis (2.5, 2.5.4), Hz.
DEFAULT_CUTOFF_HZ = 42.5
#: Offline prefilter: order, passband ripple (dB), stopband attenuation (dB). The thesis gives only the
#: order and the cutoff; a 0.05 dB ripple keeps passband gain errors (applied twice) near 1 %.
ELLIPTIC_ORDER, ELLIPTIC_RIPPLE_DB, ELLIPTIC_STOPBAND_DB = 8, 0.05, 80.0
#: Online prefilter order (2.5.4).
BUTTERWORTH_ORDER = 5
#: RLS forgetting factor of the thesis (2.5.4).
FORGETTING_FACTOR = 0.9999
#: Reference length that makes torque rows commensurate with force rows (torque / L ~ force), m: about the
#: flotor's radius of gyration sqrt(J/m) = sqrt(0.8e-3 / 0.6) ~ 0.04 m. Also the length scale of the
#: parameter scaling used for condition numbers (m: kg, m c: kg L, J: kg L^2).
TORQUE_LENGTH_M = 0.05
#: Samples per block when the regressor is stacked and reduced by QR.
BLOCK_SAMPLES = 100_000

_G_INERTIAL = np.array([0.0, 0.0, -GRAVITY])
_PARAM_SCALE = np.array([1.0, *[TORQUE_LENGTH_M] * 3, *[TORQUE_LENGTH_M**2] * 6])
_ROW_WEIGHT = np.array([1.0, 1.0, 1.0, *[1.0 / TORQUE_LENGTH_M] * 3])
_AXES = ("fx", "fy", "fz", "tx", "ty", "tz")


class IdentificationError(ValueError):
    """Identification cannot give a meaningful estimate from this data; the message says why."""


class PoorExcitationError(IdentificationError):
    """The data do not excite every parameter direction; the message names the weak directions."""


# -- vectorised quaternion helpers (rows are quaternions; same conventions as workbench.model.quaternion) --------


def _qmul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    p0, pv = p[..., :1], p[..., 1:]
    q0, qv = q[..., :1], q[..., 1:]
    return np.concatenate(
        [p0 * q0 - np.sum(pv * qv, axis=-1, keepdims=True), p0 * qv + q0 * pv + np.cross(pv, qv)], axis=-1
    )


def _qconj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _qlog(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (rad) of unit quaternions, the shorter rotation of q and -q."""
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    # 2 atan2(s, q0) / s, with its series 2/q0 (1 - s^2 / (3 q0^2)) near s = 0
    safe = np.where(s > 1e-6, s, 1.0)
    factor = np.where(s > 1e-6, 2.0 * np.arctan2(s, q[..., :1]) / safe, 2.0 / q[..., :1] * (1 - s**2 / 3))
    return factor * v


def _qexp(phi: np.ndarray) -> np.ndarray:
    th = np.linalg.norm(phi, axis=-1, keepdims=True)
    safe = np.where(th > 1e-6, th, 1.0)
    c = np.where(th > 1e-6, np.cos(th / 2), 1 - th**2 / 8)
    s = np.where(th > 1e-6, np.sin(th / 2) / safe, 0.5 - th**2 / 48)
    return np.concatenate([c, s * phi], axis=-1)


def _rotate_to_body(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(q)^T v`` row by row: inertial vectors into body coordinates."""
    vq = np.concatenate([np.zeros((*v.shape[:-1], 1)), v], axis=-1)
    return _qmul(_qmul(_qconj(q), vq), q)[..., 1:]


def _sign_continuous(q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs so that neighbouring rows are in the same hemisphere (q and -q are the same
    attitude; a flip would look like a full turn to a filter)."""
    d = np.sum(q[1:] * q[:-1], axis=1)
    flips = np.concatenate([[0], np.cumsum(d < 0)]) % 2
    return np.where(flips[:, None] == 1, -q, q)


# -- prefilters ------------------------------------------------------------------------------------------


def elliptic_prefilter(rate_hz: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> np.ndarray:
    """The offline prefilter (2.5): 8th-order elliptic low-pass, second-order sections, unit gain at DC.

    An even-order elliptic filter sits at the bottom of its passband ripple at DC; scaling it to unit DC
    gain keeps constant offsets (gravity, a static attitude) exact.
    """
    _check_cutoff(rate_hz, cutoff_hz)
    sos = sig.ellip(
        ELLIPTIC_ORDER, ELLIPTIC_RIPPLE_DB, ELLIPTIC_STOPBAND_DB, cutoff_hz, fs=rate_hz, output="sos"
    )
    return _unit_dc(sos)


def butterworth_prefilter(rate_hz: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> np.ndarray:
    """The online prefilter (2.5.4): causal 5th-order Butterworth low-pass, second-order sections."""
    _check_cutoff(rate_hz, cutoff_hz)
    return np.asarray(sig.butter(BUTTERWORTH_ORDER, cutoff_hz, fs=rate_hz, output="sos"))


def group_delay_samples(sos: np.ndarray, rate_hz: float, band_hz: float) -> float:
    """Mean group delay of a filter over ``[0, band_hz]``, in samples.

    For the 5th-order Butterworth at 42.5 Hz and 500 Hz this is about 6 samples (12 ms); the thesis
    accounted for "approximately 7 samples (14 ms)" (2.5.4).
    """
    w = np.linspace(0.0, band_hz, 64)[1:]
    b, a = sig.sos2tf(sos)
    _, gd = sig.group_delay((b, a), w=w, fs=rate_hz)
    return float(np.mean(gd))


def _check_cutoff(rate_hz: float, cutoff_hz: float) -> None:
    if not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < rate_hz / 2):
        raise IdentificationError(
            f"prefilter cutoff must lie in (0, {rate_hz / 2:g}) Hz (below the Nyquist frequency of the "
            f"{rate_hz:g} Hz log), got {cutoff_hz!r}"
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


# -- motion from a log ----------------------------------------------------------------------------------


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
    n = log.n_samples
    dt = log.dt
    rate = 1.0 / dt
    p = np.array(log.position, dtype=float)
    q = _sign_continuous(np.array(log.attitude, dtype=float))
    q_ref = q[n // 2]
    phi = _qlog(_qmul(_qconj(q_ref)[None, :], q))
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
    elif prefilter != "none":
        raise IdentificationError(f"prefilter must be 'elliptic', 'butterworth' or 'none', got {prefilter!r}")
    if sample_age_s is not None:
        age = np.asarray(sample_age_s, dtype=float)
        if age.shape != (6,) or not np.all(np.isfinite(age)) or np.any(np.abs(age) >= dt * n / 4):
            raise IdentificationError(
                f"{log.source}: sample_age_s must be 6 finite times (s) for x, y, z, rx, ry, rz, much "
                f"shorter than the log, got {sample_age_s!r}"
            )
        # Small rotations about q_ref: the body-frame rotation-vector components read by the sensor are
        # those of phi to first order, so each can be shifted in time on its own.
        p = np.column_stack([resample_ahead(p[:, j], age[j] / dt) for j in range(3)])
        phi = np.column_stack([resample_ahead(phi[:, j], age[3 + j] / dt) for j in range(3)])
    qf = _qmul(q_ref[None, :], _qexp(phi))

    # Central differences at k = 1 .. n-2.
    acc = (p[2:] - 2 * p[1:-1] + p[:-2]) / dt**2
    a_minus_g = _rotate_to_body(qf[1:-1], acc - _G_INERTIAL)
    dphi = _qlog(_qmul(_qconj(qf[:-1]), qf[1:]))  # body rotation over [t_k, t_k+1], k = 0 .. n-2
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
    if k[keep].size < 10:
        raise IdentificationError(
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


# -- the regressor, vectorised ---------------------------------------------------------------------------


def _skew_rows(v: np.ndarray) -> np.ndarray:
    z = np.zeros(v.shape[0])
    return np.stack(
        [
            np.stack([z, -v[:, 2], v[:, 1]], axis=1),
            np.stack([v[:, 2], z, -v[:, 0]], axis=1),
            np.stack([-v[:, 1], v[:, 0], z], axis=1),
        ],
        axis=1,
    )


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
    W = _skew_rows(omega)
    A[:, :3, 0] = a_minus_g
    A[:, :3, 1:4] = _skew_rows(omega_dot) + W @ W
    A[:, 3:, 1:4] = -_skew_rows(a_minus_g)
    A[:, 3:, 4:] = _dot_map_rows(omega_dot) + W @ _dot_map_rows(omega)
    return A


def _blocks(motion: Motion) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Weighted regressor rows and wrenches, ``BLOCK_SAMPLES`` samples at a time: (6B x 10, 6B)."""
    for s in range(0, motion.n_samples, BLOCK_SAMPLES):
        e = min(s + BLOCK_SAMPLES, motion.n_samples)
        A = regressor_rows(motion.a_minus_g[s:e], motion.omega[s:e], motion.omega_dot[s:e])
        A = A * _ROW_WEIGHT[None, :, None]
        y = motion.wrench[s:e] * _ROW_WEIGHT[None, :]
        yield A.reshape(-1, 10), y.reshape(-1)


def normal_equations(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """The weighted normal equations ``(A^T A, A^T y)`` of (2.15) (rows weighted as in every estimator)."""
    AtA = np.zeros((10, 10))
    Aty = np.zeros(10)
    for A, y in _blocks(motion):
        AtA += A.T @ A
        Aty += A.T @ y
    return AtA, Aty


def stacked_regressor(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """The whole weighted stacked regressor and wrench, ``(6M x 10, 6M)`` (for small studies only)."""
    parts = list(_blocks(motion))
    return np.vstack([a for a, _ in parts]), np.concatenate([y for _, y in parts])


def noise_bias_prediction(AtA: np.ndarray, sigma: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The expected estimate with regressor noise of covariance ``sigma`` (2.21):
    ``E[theta'] = (A^T A + Sigma)^-1 (A^T A) theta``, all in the weighted rows of :func:`normal_equations`."""
    return np.asarray(np.linalg.solve(AtA + sigma, AtA @ theta))


# -- results ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class IdentificationResult:
    """An identified parameter vector with its diagnostics (SI).

    Attributes
    ----------
    method : str
        ``"ls"``, ``"rls"`` or ``"consistent"``.
    theta : ndarray, shape (10,)
        ``[m, m c, J11, J12, J13, J22, J23, J33]``, kg, kg m, kg m^2 (inertia about the origin).
    std_error : ndarray, shape (10,)
        Standard errors of theta (heteroscedasticity- and autocorrelation-consistent, Newey–West).
    condition_number : float
        Condition number of ``A^T A`` in SI units (weighted rows).
    condition_number_scaled : float
        Condition number with the parameters in kg, kg L, kg L^2 (L = :data:`TORQUE_LENGTH_M`); the
        excitation check uses this one.
    weak_directions : tuple of str
        The least-excited parameter directions, described (smallest singular value first).
    residual_rms : ndarray, shape (6,)
        Residual RMS per wrench axis (fx, fy, fz in N; tx, ty, tz in N m).
    physically_consistent : bool
        Whether ``theta`` has a positive definite pseudo-inertia matrix (a realisable mass distribution).
    unconstrained_consistent : bool
        For ``"consistent"``: whether the unconstrained least-squares estimate already was.
    n_samples : int
        Samples used.
    """

    method: str
    theta: np.ndarray
    std_error: np.ndarray
    condition_number: float
    condition_number_scaled: float
    weak_directions: tuple[str, ...]
    residual_rms: np.ndarray
    physically_consistent: bool
    unconstrained_consistent: bool
    n_samples: int

    @property
    def mass(self) -> float:
        """Mass, kg."""
        return float(self.theta[0])

    @property
    def com(self) -> np.ndarray:
        """Centre of mass, body frame, m."""
        return np.asarray(self.theta[1:4] / self.theta[0])

    @property
    def inertia(self) -> np.ndarray:
        """Inertia about the flotor origin, body frame, kg m^2."""
        t = self.theta
        return np.array([[t[4], t[5], t[6]], [t[5], t[7], t[8]], [t[6], t[8], t[9]]])

    @property
    def com_std_error(self) -> np.ndarray:
        """Standard error of the centre of mass (first order in the errors of m and m c), m."""
        m = self.theta[0]
        return np.asarray(
            np.sqrt((self.std_error[1:4] / m) ** 2 + (self.theta[1:4] * self.std_error[0] / m**2) ** 2)
        )

    def params(self, name: str = "identified") -> FlotorParams:
        """The estimate as :class:`FlotorParams`; raises ``ValueError`` if it is not physically consistent."""
        return FlotorParams.from_theta(self.theta, name=name, source=f"{self.method} estimate")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary: SI values, standard errors keyed by parameter name."""
        se = dict(zip(THETA_NAMES, (float(x) for x in self.std_error), strict=True))
        J_se = np.array(
            [
                [se["J11"], se["J12"], se["J13"]],
                [se["J12"], se["J22"], se["J23"]],
                [se["J13"], se["J23"], se["J33"]],
            ]
        )
        return {
            "method": self.method,
            "mass": self.mass,
            "com": self.com.tolist(),
            "inertia": self.inertia.tolist(),
            "theta": self.theta.tolist(),
            "condition_number": self.condition_number,
            "condition_number_scaled": self.condition_number_scaled,
            "physically_consistent": self.physically_consistent,
            "unconstrained_physically_consistent": self.unconstrained_consistent,
            "std_errors": {
                "theta": se,
                "mass": se["m"],
                "com": self.com_std_error.tolist(),
                "inertia": J_se.tolist(),
            },
            "weak_directions": list(self.weak_directions),
            "residual_rms": dict(zip(_AXES, (float(x) for x in self.residual_rms), strict=True)),
            "n_samples": self.n_samples,
        }


def pseudo_inertia(theta: np.ndarray) -> np.ndarray:
    """The 4x4 pseudo-inertia matrix ``[[S, h], [h^T, m]]`` with ``S = tr(J)/2 I - J`` the second moment of
    the mass distribution about the origin and ``h = m c`` (Wensing, Kim and Slotine 2017)."""
    th = np.asarray(theta, dtype=float)
    J = np.array([[th[4], th[5], th[6]], [th[5], th[7], th[8]], [th[6], th[8], th[9]]])
    P = np.zeros((4, 4))
    P[:3, :3] = 0.5 * np.trace(J) * np.eye(3) - J
    P[:3, 3] = P[3, :3] = th[1:4]
    P[3, 3] = th[0]
    return P


def is_physically_consistent(theta: np.ndarray) -> bool:
    """Whether the pseudo-inertia of ``theta`` is positive definite (beyond ``PSEUDO_INERTIA_MIN``)."""
    S = np.diag([1 / TORQUE_LENGTH_M, 1 / TORQUE_LENGTH_M, 1 / TORQUE_LENGTH_M, 1.0])
    return bool(np.linalg.eigvalsh(S @ pseudo_inertia(theta) @ S).min() > PSEUDO_INERTIA_MIN)


# -- the reference point of the equations -----------------------------------------------------------------


def about_point(motion: Motion, point_m: Any) -> Motion:
    """The same data written as the Newton–Euler equations about the body point ``r`` instead of the origin.

    The regressor (2.10) holds about any body point: with ``a_r = a_o + omega_dot x r + omega x (omega x r)``
    the acceleration of ``r`` and the torque about ``r``, ``tau_r = tau_o - r x f``, its parameters are
    ``[m, m (c - r), J_r]``. Least squares on these rows weighs the equations differently: with ``r`` near
    the centre of mass, the torque rows no longer carry ``m (c - o) x a``, so the differentiated position
    noise in ``a`` hardly enters them. :func:`origin_transform` maps the parameters back.
    """
    r = np.asarray(point_m, dtype=float)
    if r.shape != (3,) or not np.all(np.isfinite(r)):
        raise IdentificationError(
            f"reference point must be 3 finite numbers (m, body frame), got {point_m!r}"
        )
    a_r = motion.a_minus_g + np.cross(motion.omega_dot, r) + np.cross(motion.omega, np.cross(motion.omega, r))
    w = np.array(motion.wrench, dtype=float)
    w[:, 3:] -= np.cross(r, w[:, :3])
    return Motion(motion.index, a_r, motion.omega, motion.omega_dot, w)


def origin_transform(point_m: Any) -> np.ndarray:
    """The 10x10 matrix ``T`` with ``theta_o = T theta_r``: parameters about the body point ``r`` to those
    about the origin (``m c = m (c - r) + m r``; ``J_o = J_r - [h x][r x] - [r x][h x] - m [r x]^2`` with
    ``h = m (c - r)``, the parallel-axis theorem (2.5) applied twice)."""
    r = np.asarray(point_m, dtype=float)
    Sr = _skew_rows(r[None, :])[0]

    def move(th: np.ndarray) -> np.ndarray:
        m, h = th[0], th[1:4]
        J = np.array([[th[4], th[5], th[6]], [th[5], th[7], th[8]], [th[6], th[8], th[9]]])
        Sh = _skew_rows(h[None, :])[0]
        Jo = J - Sh @ Sr - Sr @ Sh - m * Sr @ Sr
        return np.concatenate([[m], h + m * r, Jo[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]])

    return np.column_stack([move(e) for e in np.eye(10)])


def _moved_to_origin(result: IdentificationResult, T: np.ndarray, cov: np.ndarray) -> IdentificationResult:
    theta = T @ result.theta
    se = np.sqrt(np.maximum(np.diag(T @ cov @ T.T), 0.0))
    ok = is_physically_consistent(theta)
    return dataclasses.replace(
        result, theta=theta, std_error=se, physically_consistent=ok, unconstrained_consistent=ok
    )


# -- batch least squares -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Reduced:
    """The QR-reduced weighted problem: ``|A theta - y|^2 = |R theta - z|^2 + rss0``."""

    R: np.ndarray
    z: np.ndarray
    rss0: float


def _reduce(motion: Motion) -> _Reduced:
    Rz: Any = np.zeros((0, 11))
    for A, y in _blocks(motion):
        block = np.asfortranarray(np.vstack([Rz, np.column_stack([A, y])]))  # LAPACK's layout: no copy
        Rz = scipy.linalg.qr(block, mode="r", overwrite_a=True, check_finite=False)[0][:11]
    if Rz.shape[0] < 11:
        raise IdentificationError("fewer regressor rows than parameters")
    return _Reduced(R=Rz[:10, :10], z=Rz[:10, 10], rss0=float(Rz[10, 10] ** 2))


def _describe_direction(v: np.ndarray) -> str:
    v = v / np.abs(v).max()
    order = np.argsort(-np.abs(v))
    parts = [f"{v[i]:+.2f} {THETA_NAMES[i]}" for i in order if abs(v[i]) >= 0.2]
    return " ".join(parts)


def _excitation(R: np.ndarray) -> tuple[float, float, tuple[str, ...]]:
    s_raw = np.linalg.svd(R, compute_uv=False)
    Rs = R * _PARAM_SCALE[None, :]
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


def _hac_std_errors(
    motion: Motion, theta: np.ndarray, R: np.ndarray, lags: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Newey–West standard errors of theta, the residual RMS per axis (unweighted units) and the
    covariance matrix of theta."""
    scores = np.zeros((motion.n_samples, 10))
    sq = np.zeros(6)
    s0 = 0
    for A, y in _blocks(motion):
        e = y - A @ theta
        B = e.size // 6
        scores[s0 : s0 + B] = np.einsum("bri,br->bi", A.reshape(B, 6, 10), e.reshape(B, 6))
        sq += np.sum((e.reshape(B, 6) / _ROW_WEIGHT) ** 2, axis=0)
        s0 += B
    S = scores.T @ scores
    for lag in range(1, lags + 1):
        G = scores[lag:].T @ scores[:-lag]
        S += (1 - lag / (lags + 1)) * (G + G.T)
    Rinv = np.linalg.inv(R)
    info_inv = Rinv @ Rinv.T
    cov = info_inv @ S @ info_inv
    return np.sqrt(np.maximum(np.diag(cov), 0.0)), np.sqrt(sq / motion.n_samples), cov


def _hac_lags(n: int, rate_hz: float, cutoff_hz: float) -> int:
    # Newey–West's rule of thumb, but at least three correlation times of the prefilter.
    return int(max(math.floor(4 * (n / 100) ** (2 / 9)), 3 * math.ceil(rate_hz / cutoff_hz)))


def _check_excitation(cond: float, weak: tuple[str, ...], source: str) -> None:
    if not cond < IDENTIFICATION_CONDITION_MAX:
        raise PoorExcitationError(
            f"{source}: poor excitation: condition number of A^T A (scaled parameters) is {cond:.3g}, above "
            f"{IDENTIFICATION_CONDITION_MAX:.3g}; least-excited parameter directions: {'; '.join(weak)}. "
            "Excite all six axes (translation and rotation), e.g. with the filtered PRBS of "
            "workbench.simulation.excitation."
        )


def least_squares(
    motion: Motion,
    *,
    rate_hz: float,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    source: str = "log",
    check_excitation: bool = True,
    reference_point_m: Any = None,
) -> IdentificationResult:
    """Offline least squares (2.15) on the stacked, weighted regressor, solved through its QR factor.

    Parameters
    ----------
    motion : Motion
        From :func:`motion_from_log`.
    rate_hz, cutoff_hz : float
        Sample rate and prefilter cutoff, Hz (they set the lag window of the standard errors).
    source : str
        Name used in error messages.
    check_excitation : bool
        Raise :class:`PoorExcitationError` when the scaled condition number exceeds
        ``IDENTIFICATION_CONDITION_MAX``.
    reference_point_m : array-like (3,), optional
        Write the equations about this body point (:func:`about_point`), m; the result is mapped back to
        the origin (:func:`origin_transform`). Condition numbers and residuals are those of the rows about
        the point. Default: about the origin, as the thesis.

    Raises
    ------
    PoorExcitationError
        Naming the least-excited parameter directions.
    """
    if reference_point_m is not None:
        motion = about_point(motion, reference_point_m)
    red = _reduce(motion)
    cond_raw, cond, weak = _excitation(red.R)
    if check_excitation:
        _check_excitation(cond, weak, source)
    theta = np.linalg.lstsq(red.R, red.z, rcond=None)[0]
    se, rms, cov = _hac_std_errors(motion, theta, red.R, _hac_lags(motion.n_samples, rate_hz, cutoff_hz))
    ok = is_physically_consistent(theta)
    result = IdentificationResult("ls", theta, se, cond_raw, cond, weak, rms, ok, ok, motion.n_samples)
    if reference_point_m is not None:
        result = _moved_to_origin(result, origin_transform(reference_point_m), cov)
    return result


# -- physically consistent least squares -------------------------------------------------------------------


def consistent_least_squares(
    motion: Motion,
    *,
    rate_hz: float,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    source: str = "log",
    check_excitation: bool = True,
) -> IdentificationResult:
    """Least squares subject to a positive definite pseudo-inertia (the LMI of Wensing, Kim, Slotine 2017).

    ``min |R theta - z|^2  s.t.  P(theta) >= PSEUDO_INERTIA_MIN I`` (in scaled coordinates), solved by cvxpy
    with Clarabel. ``unconstrained_consistent`` of the result tells whether the plain least-squares estimate
    already satisfied the constraint; then it is the optimum and is returned without calling the solver.
    """
    import cvxpy as cp

    red = _reduce(motion)
    cond_raw, cond, weak = _excitation(red.R)
    if check_excitation:
        _check_excitation(cond, weak, source)
    theta_ls = np.linalg.lstsq(red.R, red.z, rcond=None)[0]
    unconstrained_ok = is_physically_consistent(theta_ls)
    if unconstrained_ok:
        # The problem is convex and its unconstrained minimiser is feasible, so it is the optimum.
        se, rms, _ = _hac_std_errors(motion, theta_ls, red.R, _hac_lags(motion.n_samples, rate_hz, cutoff_hz))
        return IdentificationResult(
            "consistent", theta_ls, se, cond_raw, cond, weak, rms, True, True, motion.n_samples
        )

    # Solve in scaled parameters (kg, kg L, kg L^2) so that the problem is well conditioned.
    Rs = red.R * _PARAM_SCALE[None, :]
    scale = np.linalg.norm(Rs, 2)
    ts = cp.Variable(10)
    m, h = ts[0], ts[1:4]  # h in kg L
    J = cp.bmat([[ts[4], ts[5], ts[6]], [ts[5], ts[7], ts[8]], [ts[6], ts[8], ts[9]]])  # kg L^2
    S = 0.5 * cp.trace(J) * np.eye(3) - J
    P = cp.bmat(
        [
            [S, cp.reshape(h, (3, 1), order="F")],
            [cp.reshape(h, (1, 3), order="F"), cp.reshape(m, (1, 1), order="F")],
        ]
    )
    objective = cp.Minimize(cp.sum_squares((Rs @ ts - red.z) / scale))
    problem = cp.Problem(objective, [0.5 * (P + P.T) >> PSEUDO_INERTIA_MIN * np.eye(4)])
    problem.solve(solver=cp.CLARABEL)
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or ts.value is None:
        raise IdentificationError(f"{source}: the consistent least-squares problem failed: {problem.status}")
    if problem.status == cp.OPTIMAL_INACCURATE:
        _LOG.warning("%s: Clarabel reports an inaccurate optimum for the consistent estimate", source)
    theta = np.asarray(ts.value) * _PARAM_SCALE
    se, rms, _ = _hac_std_errors(motion, theta, red.R, _hac_lags(motion.n_samples, rate_hz, cutoff_hz))
    return IdentificationResult(
        "consistent",
        theta,
        se,
        cond_raw,
        cond,
        weak,
        rms,
        is_physically_consistent(theta),
        unconstrained_ok,
        motion.n_samples,
    )


# -- recursive least squares -------------------------------------------------------------------------------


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
        self._theta = np.zeros(10) if theta0 is None else np.asarray(theta0, dtype=float) / _PARAM_SCALE
        self.n_updates = 0

    @property
    def theta(self) -> np.ndarray:
        """Current estimate, SI."""
        return self._theta * _PARAM_SCALE

    @property
    def covariance(self) -> np.ndarray:
        """Current covariance matrix P of the SI parameters (per unit residual variance)."""
        return self._P * np.outer(_PARAM_SCALE, _PARAM_SCALE)

    def update(self, A: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Fold in one sample: weighted regressor rows ``A`` (k x 10, SI), wrench ``y`` (k); return theta."""
        As = np.asarray(A, dtype=float) * _PARAM_SCALE[None, :]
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
    for A, y in _blocks(motion):
        B = y.size // 6
        A3 = A.reshape(B, 6, 10)
        y2 = y.reshape(B, 6)
        for b in range(B):
            th = rls.update(A3[b], y2[b])
            if hist is not None:
                hist[i] = th
            i += 1
    theta = rls.theta
    red = _reduce(motion)
    cond_raw, cond, weak = _excitation(red.R)
    if check_excitation:
        _check_excitation(cond, weak, source)
    se, rms, cov = _hac_std_errors(motion, theta, red.R, _hac_lags(motion.n_samples, rate_hz, cutoff_hz))
    ok = is_physically_consistent(theta)
    result = IdentificationResult("rls", theta, se, cond_raw, cond, weak, rms, ok, ok, motion.n_samples)
    if reference_point_m is not None:
        T = origin_transform(reference_point_m)
        result = _moved_to_origin(result, T, cov)
        hist = None if hist is None else hist @ T.T
    return result, hist


# -- one call from a log ----------------------------------------------------------------------------------

Method = Literal["ls", "rls", "consistent"]


def identify(
    log: IdentificationLog,
    method: Method = "ls",
    *,
    prefilter: FilterKind | None = None,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    align: bool = True,
    forgetting: float = FORGETTING_FACTOR,
    check_excitation: bool = True,
    sample_age_s: Sequence[float] | None = None,
) -> IdentificationResult:
    """Identify the inertial parameters from a log.

    Parameters
    ----------
    log : IdentificationLog
        A validated log.
    method : {"ls", "rls", "consistent"}
        Offline least squares, recursive least squares, or physically consistent least squares.
    prefilter : {"elliptic", "butterworth", "none"}, optional
        Default: the thesis's choice for the method, the zero-phase elliptic filter offline and the causal
        Butterworth with delay compensation for RLS.
    cutoff_hz : float
        Prefilter cutoff, Hz.
    align : bool
        Align the wrench with the central differences (see :func:`motion_from_log`).
    forgetting : float
        RLS forgetting factor.
    check_excitation : bool
        Raise :class:`PoorExcitationError` on poor excitation.
    sample_age_s : sequence of 6 floats, optional
        Acquisition timing of the pose coordinates (see :func:`motion_from_log`), s.
    """
    if method not in ("ls", "rls", "consistent"):
        raise IdentificationError(f"method must be 'ls', 'rls' or 'consistent', got {method!r}")
    if prefilter is None:
        prefilter = "butterworth" if method == "rls" else "elliptic"
    motion = motion_from_log(
        log, prefilter=prefilter, cutoff_hz=cutoff_hz, align=align, sample_age_s=sample_age_s
    )
    kw: dict[str, Any] = {
        "rate_hz": log.rate_hz,
        "cutoff_hz": cutoff_hz,
        "source": log.source,
        "check_excitation": check_excitation,
    }
    if method == "ls":
        return least_squares(motion, **kw)
    if method == "consistent":
        return consistent_least_squares(motion, **kw)
    return recursive_least_squares(motion, forgetting=forgetting, **kw)[0]
