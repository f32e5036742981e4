"""Excitation for inertial parameter identification: a filtered pseudo-random binary wrench (thesis 2.5.2).

Each of the six wrench components gets its own pseudo-random binary sequence (levels ``+-amplitude``, a new
seeded random sign every bit period), smoothed by a causal low-pass Butterworth filter so that the motion
has little content above the cutoff, where differentiated position noise dominates (thesis 2.5.2, 2.7).
With a lower band edge the filter is a band-pass: the low frequencies, which move the body a lot for
little acceleration (the displacement of a free mass is ``a / omega^2``), are left out.

:class:`ShapedExcitation` is the simulator's :class:`~workbench.simulation.simulate.Excitation` with a
band-pass and a gain per axis; :func:`design_amplitudes` chooses the six gains from the responses of the
closed loop to each channel, so that the motion and the coil currents stay within given limits.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from workbench.simulation.simulate import Excitation

__all__ = [
    "EXCITATION_FILTER_ORDER",
    "ShapedExcitation",
    "bit_period_samples",
    "design_amplitudes",
    "prbs_channels",
    "prbs_wrench",
]

_LOG = logging.getLogger(__name__)

#: Order of the Butterworth low-pass that band-limits the binary sequence.
EXCITATION_FILTER_ORDER = 4


def bit_period_samples(rate_hz: float, cutoff_hz: float) -> int:
    """Samples per binary bit: half a period of the cutoff frequency (at least one sample).

    A bit of length ``1/(2 f_c)`` puts the first null of the sequence's sinc-shaped spectrum at ``2 f_c``,
    so most of its power lies below the filter cutoff instead of being thrown away by the filter.
    """
    return max(1, round(rate_hz / (2.0 * cutoff_hz)))


def prbs_channels(
    rng: np.random.Generator,
    n_samples: int,
    rate_hz: float,
    cutoff_hz: float,
    low_hz: float = 0.0,
    n_channels: int = 6,
) -> np.ndarray:
    """Independent filtered binary sequences of unit level (before filtering), one per column.

    Parameters
    ----------
    rng : numpy.random.Generator
        Seeded generator; the channels draw independent sign sequences from it.
    n_samples : int
        Number of samples, >= 1.
    rate_hz : float
        Sample rate, Hz.
    cutoff_hz : float
        Upper band edge (cutoff of the smoothing Butterworth filter), Hz, in ``(0, rate_hz / 2)``.
    low_hz : float
        Lower band edge, Hz: 0 for the low-pass of the thesis, otherwise in ``(0, cutoff_hz)`` for a
        band-pass of the same order (mean zero, no slow drift of the set point).
    n_channels : int
        Number of columns.

    Returns
    -------
    ndarray, shape (n_samples, n_channels)
        Row ``k`` is held over ``[t_k, t_k+1)``; row 0 is exactly zero (the filter starts at rest).
    """
    import scipy.signal as sig  # on use: ~2 s of CPU to import

    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) or n_samples < 1:
        raise ValueError(f"prbs_channels: n_samples must be an integer >= 1, got {n_samples!r}")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"prbs_channels: rate_hz must be a finite number > 0 Hz, got {rate_hz!r}")
    if not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < rate_hz / 2):
        raise ValueError(
            f"prbs_channels: cutoff_hz must lie in (0, rate_hz/2) = (0, {rate_hz / 2:g}) Hz, "
            f"got {cutoff_hz!r}"
        )
    if not (math.isfinite(low_hz) and 0 <= low_hz < cutoff_hz):
        raise ValueError(
            f"prbs_channels: low_hz must lie in [0, cutoff_hz) = [0, {cutoff_hz:g}) Hz, got {low_hz!r}"
        )
    n = int(n_samples)
    period = bit_period_samples(rate_hz, cutoff_hz)
    n_bits = -(-n // period)
    bits = rng.choice(np.array([-1.0, 1.0]), size=(n_bits, n_channels))
    binary = np.repeat(bits, period, axis=0)[:n]
    if low_hz > 0:
        sos = sig.butter(EXCITATION_FILTER_ORDER, [low_hz, cutoff_hz], btype="band", fs=rate_hz, output="sos")
    else:
        sos = sig.butter(EXCITATION_FILTER_ORDER, cutoff_hz, btype="low", fs=rate_hz, output="sos")
    # One sample of delay makes the first row exactly zero (the filter output before any input).
    return np.vstack([np.zeros((1, n_channels)), sig.sosfilt(sos, binary, axis=0)[:-1]])


def prbs_wrench(
    rng: np.random.Generator,
    n_samples: int,
    rate_hz: float,
    amplitude_force_N: float,
    amplitude_torque_Nm: float,
    cutoff_hz: float,
    low_hz: float = 0.0,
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
    low_hz : float
        Lower band edge of a band-pass, Hz (0: low-pass); see :func:`prbs_channels`.

    Returns
    -------
    ndarray, shape (n_samples, 6)
        ``[fx, fy, fz, tx, ty, tz]`` (N, N m); row ``k`` is held over ``[t_k, t_k+1)``. It starts from
        zero (the filter starts at rest), so switching it on does not kick the body.
    """
    for name, value in (
        ("amplitude_force_N", amplitude_force_N),
        ("amplitude_torque_Nm", amplitude_torque_Nm),
    ):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"prbs_wrench: {name} must be a finite number >= 0, got {value!r}")
    try:
        smooth = prbs_channels(rng, n_samples, rate_hz, cutoff_hz, low_hz)
    except ValueError as exc:
        raise ValueError(str(exc).replace("prbs_channels", "prbs_wrench")) from None
    scale = np.array([amplitude_force_N] * 3 + [amplitude_torque_Nm] * 3)
    return np.asarray(smooth * scale, dtype=float)


@dataclass(frozen=True)
class ShapedExcitation(Excitation):
    """The simulator's excitation with a band-pass and a gain per axis.

    Channel ``j`` of the wrench is ``level_j * axis_gain[j] * s_j(t)``, with ``level`` the force level
    (N) for ``j < 3`` and the torque level (N m) otherwise and ``s_j`` the unit sequences of
    :func:`prbs_channels` (band ``[low_hz, cutoff_hz]``); the force acts at ``force_point_m``.

    Attributes
    ----------
    axis_gain : tuple of 6 floats
        Relative gains of ``fx, fy, fz, tx, ty, tz`` (>= 0).
    low_hz : float
        Lower band edge, Hz (0: the low-pass of the thesis).
    """

    axis_gain: tuple[float, float, float, float, float, float] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    low_hz: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        g = np.asarray(self.axis_gain, dtype=float)
        if g.shape != (6,) or not np.all(np.isfinite(g)) or np.any(g < 0):
            raise ValueError(
                f"ShapedExcitation: axis_gain must be 6 finite numbers >= 0, got {self.axis_gain!r}"
            )
        if not (math.isfinite(self.low_hz) and 0 <= self.low_hz < self.cutoff_hz):
            raise ValueError(
                f"ShapedExcitation: low_hz must lie in [0, cutoff_hz) = [0, {self.cutoff_hz:g}) Hz, "
                f"got {self.low_hz!r}"
            )

    @property
    def axis_amplitudes(self) -> np.ndarray:
        """Levels of the six channels: N for the forces, N m for the torques."""
        level = np.array([self.amplitude_force_N] * 3 + [self.amplitude_torque_Nm] * 3)
        return level * np.asarray(self.axis_gain, dtype=float)

    def samples(self, n: int, rate_hz: float) -> np.ndarray:
        """The excitation wrench (body frame, about the origin) for ``n`` updates, shape ``(n, 6)``."""
        rng = np.random.default_rng(self.seed)
        w = prbs_channels(rng, n, rate_hz, self.cutoff_hz, self.low_hz) * self.axis_amplitudes
        w[:, 3:] += np.cross(np.asarray(self.force_point_m, dtype=float), w[:, :3])
        return np.asarray(w, dtype=float)

    @classmethod
    def with_amplitudes(cls, base: Excitation, amplitudes: npt.ArrayLike, **changes: Any) -> ShapedExcitation:
        """A shaped excitation with the given six channel levels (N, N m), other fields from ``base``."""
        a = np.asarray(amplitudes, dtype=float)
        if a.shape != (6,) or not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError(
                f"ShapedExcitation: amplitudes must be 6 finite numbers >= 0, got {amplitudes!r}"
            )
        force, torque = float(a[:3].max()), float(a[3:].max())
        gain = np.concatenate(
            [a[:3] / force if force > 0 else np.zeros(3), a[3:] / torque if torque > 0 else np.zeros(3)]
        )
        fields: dict[str, Any] = {
            "amplitude_force_N": force,
            "amplitude_torque_Nm": torque,
            "cutoff_hz": base.cutoff_hz,
            "seed": base.seed,
            "force_point_m": tuple(base.force_point_m),
            "low_hz": getattr(base, "low_hz", 0.0),
        }
        fields.update(changes)
        return cls(axis_gain=tuple(float(x) for x in gain), **fields)  # type: ignore[arg-type]


def design_amplitudes(
    responses: np.ndarray,
    limits: npt.ArrayLike,
    offsets: npt.ArrayLike | None = None,
    *,
    weights: npt.ArrayLike | None = None,
    tol: float = 1e-3,
    max_rounds: int = 50,
) -> np.ndarray:
    """Channel levels that maximise ``sum_j w_j log a_j`` with every output within its limit.

    For a linear closed loop, output ``i`` at time ``t`` is ``offset_i + sum_j a_j R[t, j, i]`` with
    ``R[:, j, :]`` the response to channel ``j`` at unit level. The peak constraints
    ``|offset_i + sum_j a_j R[t, j, i]| <= limit_i`` are linear in the levels ``a`` and the objective (the
    log-volume of the excitation, which spreads it over all channels: a D-optimal flavour) is concave, so
    the problem is convex; it is solved with cvxpy and Clarabel on every ``stride``-th sample, then the
    levels are scaled down, if needed, to meet the limits on every sample exactly.

    Parameters
    ----------
    responses : ndarray, shape (T, J, I)
        Unit-level responses of ``I`` outputs to ``J`` channels.
    limits : sequence of I floats
        Bounds on ``|output_i|`` (> 0).
    offsets : sequence of I floats, optional
        Constant part of each output (e.g. the hover current of a coil); ``|offset_i| < limit_i``.
    weights : sequence of J floats, optional
        Weights of the channels in the objective (> 0; default ones).
    tol : float
        Relative violation below which a sample is not added as a constraint.
    max_rounds : int
        Most cutting-plane rounds.

    Returns
    -------
    ndarray, shape (J,)
        The levels, in the unit of each channel's unit-level response.
    """
    R = np.asarray(responses, dtype=float)
    if R.ndim != 3:
        raise ValueError(f"design_amplitudes: responses must have shape (T, J, I), got {R.shape}")
    _, J, n_out = R.shape
    L = np.asarray(limits, dtype=float)
    off = np.zeros(n_out) if offsets is None else np.asarray(offsets, dtype=float)
    w = np.ones(J) if weights is None else np.asarray(weights, dtype=float)
    if L.shape != (n_out,) or not np.all(L > 0):
        raise ValueError(f"design_amplitudes: limits must be {n_out} numbers > 0, got {limits!r}")
    if off.shape != (n_out,) or not np.all(np.abs(off) < L):
        raise ValueError(
            f"design_amplitudes: offsets must be {n_out} numbers within the limits, got {offsets!r}"
        )
    if w.shape != (J,) or not np.all(w > 0):
        raise ValueError(f"design_amplitudes: weights must be {J} numbers > 0, got {weights!r}")
    Rn = R / L[None, None, :]
    o = off / L
    peak = np.abs(Rn).max(axis=(0, 2))  # worst output of each channel, in units of its limit
    if np.any(peak <= 0):
        raise ValueError("design_amplitudes: some channel has no response on any output")
    unit = 1.0 / peak  # variables of order one
    Rs = Rn * unit[None, :, None]
    rows = Rs.transpose(0, 2, 1).reshape(-1, J)  # one row per (t, i)
    row_off = np.tile(o, Rs.shape[0])
    # Cutting planes: most of the T x I peak constraints are slack; start from each channel's own peaks
    # and add the most violated samples until every sample is within the limits.
    active = set(np.argmax(np.abs(rows), axis=0).tolist())
    a_val = np.full(J, 1e-3)
    for _ in range(max_rounds):
        idx = np.array(sorted(active))
        a_val = _max_log_volume(rows[idx], row_off[idx], w, a_val)
        viol = np.abs(rows @ a_val + row_off)
        worst = np.argsort(-viol)[: 4 * n_out]
        new = [int(k) for k in worst if viol[k] > 1.0 + tol and int(k) not in active]
        if not new:
            break
        active.update(new)
    else:
        _LOG.warning("design_amplitudes: no convergence in %d rounds; scaling down to the limits", max_rounds)
    levels = a_val * unit
    # Exact on every sample: shrink the excitation part where it still exceeds a limit,
    # |off + s y| <= L  <=>  s <= (L - sign(y) off) / |y|.
    y = np.einsum("tji,j->ti", R, levels)
    with np.errstate(divide="ignore"):
        s_max = np.where(np.abs(y) > 0, (L - np.sign(y) * off) / np.abs(y), np.inf)
    return np.asarray(levels * min(1.0, float(s_max.min())))


def _max_log_volume(M: np.ndarray, off: np.ndarray, w: np.ndarray, start: np.ndarray) -> np.ndarray:
    """``argmax sum w log a`` subject to ``|M a + off| <= 1`` (``|off| < 1``), by SLSQP from ``start``."""
    from scipy.optimize import minimize

    A = np.vstack([M, -M])
    b = np.concatenate([1.0 - off, 1.0 + off])
    a0 = np.maximum(np.asarray(start, dtype=float), 1e-12)
    s = A @ a0
    if np.any(s > b):  # shrink the start into the feasible set (a = 0 is strictly feasible)
        a0 = a0 * 0.5 * float(np.min(np.where(s > 0, b / np.where(s > 0, s, 1.0), np.inf)))
    scale = float(np.sum(w))
    res = minimize(
        lambda a: -float(w @ np.log(a)) / scale,
        a0,
        jac=lambda a: -w / a / scale,
        method="SLSQP",
        bounds=[(1e-12, None)] * M.shape[1],
        constraints=[{"type": "ineq", "fun": lambda a: b - A @ a, "jac": lambda a: -A}],
        options={"maxiter": 500, "ftol": 1e-12},
    )
    if not np.all(np.isfinite(res.x)):
        raise ValueError(f"design_amplitudes: the optimiser failed: {res.message}")
    if not res.success:
        _LOG.warning("design_amplitudes: SLSQP: %s (continuing with its last point)", res.message)
    return np.asarray(np.maximum(res.x, 1e-12))
