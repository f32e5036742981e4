"""The pose sensor: PSD noise, A/D quantisation and the multiplexed A/D skew of Section 2.4.2.

The wrist reads 12 PSD signals through one multiplexed 16-bit A/D converter, about 50 us each, so the last
signal is read about 600 us after the first. Model: the conversion sequence of an update ends at the sample
instant ``t_k``; the six pose coordinates ``(x, y, z, rx, ry, rz)`` are each formed from two successive
signals, and coordinate ``j`` is taken at ``t_k - (5 - j) * 100 us`` (the later of its two conversions), so
``x`` is 500 us old and ``rz`` is current. The attitude coordinates are the body-frame rotation-vector
components of the attitude at those instants relative to the attitude at ``t_k``.

Noise is white and Gaussian, ``position_noise_m`` per axis (m) and ``attitude_noise_rad`` per axis (rad,
body frame, applied as ``q (x) exp(n)``). Quantisation rounds the position to multiples of
``position_quantum_m`` and the attitude rotation vector to multiples of ``attitude_quantum_rad``. Each effect
is switchable (a zero noise or quantum switches it off; ``ad_skew = False`` samples everything at ``t_k``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from workbench.core.model_files import get_bool, get_float, read_toml, require_keys
from workbench.model.quaternion import quat_conjugate, quat_exp, quat_log, quat_multiply

__all__ = ["SENSOR_KEYS", "SKEW_OFFSETS_S", "SensorModel", "load_sensor_file", "sensor_from_table"]

#: The numeric keys of a ``[sensor]`` table (m and rad); ``ad_skew`` is the boolean one.
SENSOR_KEYS = ("position_noise_m", "attitude_noise_rad", "position_quantum_m", "attitude_quantum_rad")

#: Age of each pose coordinate (x, y, z, rx, ry, rz) at the sample instant with A/D skew on, s.
SKEW_OFFSETS_S = tuple((5 - j) * 100e-6 for j in range(6))


@dataclass(frozen=True)
class SensorModel:
    """Pose measurement model (see the module docstring); all fields SI and non-negative."""

    position_noise_m: float = 0.0
    attitude_noise_rad: float = 0.0
    position_quantum_m: float = 0.0
    attitude_quantum_rad: float = 0.0
    ad_skew: bool = False

    def __post_init__(self) -> None:
        for name in ("position_noise_m", "attitude_noise_rad", "position_quantum_m", "attitude_quantum_rad"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"SensorModel: {name} must be a finite number >= 0, got {v!r}")

    @property
    def noise_std(self) -> np.ndarray:
        """Standard deviations of the six noise channels (m, m, m, rad, rad, rad)."""
        return np.array([self.position_noise_m] * 3 + [self.attitude_noise_rad] * 3)

    def measure(self, x_now: Any, x_skew: list[Any] | None, noise: Any) -> tuple[Any, Any]:
        """Symbolic measurement ``(position (3), attitude (4))`` of the plant state.

        Parameters
        ----------
        x_now : 13-vector
            Plant state at the sample instant.
        x_skew : list of six 13-vectors, or None
            Plant states at the instants of :data:`SKEW_OFFSETS_S` (ignored unless ``ad_skew``).
        noise : 6-vector
            Standard-normal draws scaled by :attr:`noise_std` (m and rad).
        """
        q_now = x_now[6:10]
        if self.ad_skew and x_skew is not None:
            pos = ca.vertcat(*(x_skew[j][j] for j in range(3)))
            rel = [quat_log(quat_multiply(quat_conjugate(q_now), x_skew[j][6:10])) for j in range(3, 6)]
            rot = ca.vertcat(rel[0][0], rel[1][1], rel[2][2])
        else:
            pos = x_now[0:3]
            rot = ca.DM.zeros(3)
        pos = pos + noise[0:3]
        rot = rot + noise[3:6]
        if self.position_quantum_m > 0:
            pos = self.position_quantum_m * ca.floor(pos / self.position_quantum_m + 0.5)
        q = quat_multiply(q_now, quat_exp(rot))
        if self.attitude_quantum_rad > 0:
            r = quat_log(q)
            q = quat_exp(self.attitude_quantum_rad * ca.floor(r / self.attitude_quantum_rad + 0.5))
        return pos, q


def sensor_from_table(
    t: Any, *, path: str | Path, name: str = "sensor", require_all: bool = False
) -> SensorModel:
    """A :class:`SensorModel` from a parsed ``[sensor]`` table (absent numbers are 0 unless required)."""
    required = (*SENSOR_KEYS, "ad_skew") if require_all else ()
    optional = ("source",) if require_all else (*SENSOR_KEYS, "ad_skew", "source")
    require_keys(t, path=path, name=name, required=required, optional=optional)
    v = [get_float(t, k, path=path, name=name, default=0.0, nonnegative=True) for k in SENSOR_KEYS]
    return SensorModel(
        v[0], v[1], v[2], v[3], ad_skew=get_bool(t, "ad_skew", path=path, name=name, default=False)
    )


def load_sensor_file(path: str | Path) -> SensorModel:
    """Read a shared sensor model (``models/sensors/*.toml``): one ``[sensor]`` table, all fields given."""
    doc = read_toml(path)
    require_keys(doc, path=path, name="", required=("sensor",))
    return sensor_from_table(doc["sensor"], path=path, require_all=True)
