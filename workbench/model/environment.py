"""Environment wrenches acting on the flotor: open-loop sources and a spring–damper contact with a plane.

Open-loop sources give the wrench in body coordinates about the flotor origin (N, N m) as a function of
time only. The simulator integrates with the wrench held constant over each integration substep, at the
exact mean of the source over that substep (:meth:`mean_over`), so an impulse shorter than a substep still
delivers its whole momentum.

The contact is state dependent and is evaluated inside the integrator: a point ``r_c`` fixed on the body
(body frame) against the half-space ``n . p >= d`` (inertial frame, n a unit normal pointing out of the
obstacle). At penetration ``delta = d - n . p_c > 0`` the obstacle pushes with the inertial force
``n max(0, k delta - b n . v_c)`` (unilateral: it never pulls).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import numpy as np

from workbench.model.quaternion import rotation_matrix

__all__ = [
    "ConstantWrench",
    "ContactPlane",
    "HandShaking",
    "ImpulseWrench",
    "StepWrench",
    "WrenchSource",
    "contact_wrench",
]


class WrenchSource(Protocol):
    """An open-loop environment wrench, body frame about the origin."""

    def mean_over(self, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
        """Mean wrench over each interval ``[t0[i], t1[i]]`` (s), shape ``(n, 6)`` in N and N m."""
        ...


def _wrench(w: Any, name: str) -> np.ndarray:
    a = np.asarray(w, dtype=float)
    if a.shape != (6,) or not np.all(np.isfinite(a)):
        raise ValueError(
            f"{name}: wrench must be 6 finite numbers [fx, fy, fz, tx, ty, tz] (N, N m), got {w!r}"
        )
    a.setflags(write=False)
    return a


def _overlap(t0: np.ndarray, t1: np.ndarray, a: float, b: float) -> np.ndarray:
    """Length of the overlap of [t0, t1] with [a, b]."""
    return np.clip(np.minimum(t1, b) - np.maximum(t0, a), 0.0, None)


@dataclass(frozen=True)
class ConstantWrench:
    """A wrench switched on at ``start_s`` and held (a step when start > 0)."""

    wrench: np.ndarray
    start_s: float = 0.0

    @classmethod
    def create(cls, wrench: Any, start_s: float = 0.0) -> ConstantWrench:
        return cls(_wrench(wrench, "constant wrench"), float(start_s))

    def mean_over(self, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
        frac = _overlap(t0, t1, self.start_s, np.inf) / (t1 - t0)
        return frac[:, None] * self.wrench[None, :]


@dataclass(frozen=True)
class StepWrench:
    """A wrench on over ``[start_s, stop_s)`` (a rectangular pulse; ``stop_s = inf`` for a plain step)."""

    wrench: np.ndarray
    start_s: float
    stop_s: float = np.inf

    @classmethod
    def create(cls, wrench: Any, start_s: float, stop_s: float = np.inf) -> StepWrench:
        if not stop_s > start_s:
            raise ValueError(f"step wrench: stop_s ({stop_s}) must be after start_s ({start_s})")
        return cls(_wrench(wrench, "step wrench"), float(start_s), float(stop_s))

    def mean_over(self, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
        frac = _overlap(t0, t1, self.start_s, self.stop_s) / (t1 - t0)
        return frac[:, None] * self.wrench[None, :]


@dataclass(frozen=True)
class ImpulseWrench:
    """An impulse (N s, N m s) delivered as a rectangular pulse of ``duration_s`` starting at ``time_s``."""

    impulse: np.ndarray
    time_s: float
    duration_s: float = 1e-3

    @classmethod
    def create(cls, impulse: Any, time_s: float, duration_s: float = 1e-3) -> ImpulseWrench:
        if not duration_s > 0:
            raise ValueError(f"impulse: duration_s must be > 0 s, got {duration_s}")
        return cls(_wrench(impulse, "impulse"), float(time_s), float(duration_s))

    def mean_over(self, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
        frac = _overlap(t0, t1, self.time_s, self.time_s + self.duration_s) / (t1 - t0)
        return (frac / self.duration_s)[:, None] * self.impulse[None, :]


@dataclass(frozen=True)
class HandShaking:
    """A hand shaking the flotor: a seeded sum of sinusoids (``f_low``..``f_high`` Hz), smoothly enveloped.

    The wrench has RMS ``rms`` (6 numbers, N and N m) while fully on, rises over ``ramp_s`` after
    ``start_s`` and falls before ``stop_s`` (raised-cosine ramps), like the contact of Figs 5.22 and 5.24.
    """

    rms: np.ndarray
    start_s: float
    stop_s: float
    f_low_hz: float = 0.5
    f_high_hz: float = 4.0
    ramp_s: float = 0.1
    seed: int = 0
    n_components: int = 8

    @classmethod
    def create(
        cls,
        rms: Any,
        start_s: float,
        stop_s: float,
        f_low_hz: float = 0.5,
        f_high_hz: float = 4.0,
        ramp_s: float = 0.1,
        seed: int = 0,
    ) -> HandShaking:
        if not stop_s > start_s + 2 * ramp_s:
            raise ValueError("hand shaking: need stop_s > start_s + 2 ramp_s")
        if not 0 < f_low_hz < f_high_hz:
            raise ValueError(f"hand shaking: need 0 < f_low_hz < f_high_hz, got {f_low_hz}, {f_high_hz}")
        return cls(
            _wrench(rms, "hand shaking rms"),
            float(start_s),
            float(stop_s),
            float(f_low_hz),
            float(f_high_hz),
            float(ramp_s),
            int(seed),
        )

    def _components(self) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(self.seed)
        freqs = rng.uniform(self.f_low_hz, self.f_high_hz, (self.n_components, 6))
        phases = rng.uniform(0, 2 * np.pi, (self.n_components, 6))
        return freqs, phases

    def value(self, t: np.ndarray) -> np.ndarray:
        """The wrench at times ``t`` (s), shape ``(n, 6)``."""
        t = np.asarray(t, dtype=float)
        freqs, phases = self._components()
        s = np.sin(2 * np.pi * freqs[None] * t[:, None, None] + phases[None]).sum(axis=1)
        s *= np.sqrt(2.0 / self.n_components)  # unit RMS for incommensurate frequencies
        up = np.clip((t - self.start_s) / self.ramp_s, 0, 1)
        down = np.clip((self.stop_s - t) / self.ramp_s, 0, 1)
        env = 0.5 - 0.5 * np.cos(np.pi * np.minimum(up, down))
        return env[:, None] * s * self.rms[None, :]

    def mean_over(self, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
        # Simpson's rule: the signal is smooth on the scale of a substep (f_high << 1 / substep).
        tm = 0.5 * (t0 + t1)
        return (self.value(t0) + 4 * self.value(tm) + self.value(t1)) / 6


@dataclass(frozen=True)
class ContactPlane:
    """Spring–damper contact of a body point with a plane (see the module docstring).

    Attributes
    ----------
    normal : ndarray (3,)
        Unit outward normal of the obstacle surface, inertial frame.
    offset_m : float
        Plane ``n . p = offset``, m.
    point_body_m : ndarray (3,)
        Contact point on the flotor, body frame, m.
    stiffness_N_m, damping_N_s_m : float
        Contact stiffness and damping.
    """

    normal: np.ndarray
    offset_m: float
    point_body_m: np.ndarray
    stiffness_N_m: float
    damping_N_s_m: float

    @classmethod
    def create(
        cls, normal: Any, offset_m: float, point_body_m: Any, stiffness_N_m: float, damping_N_s_m: float
    ) -> ContactPlane:
        n = np.asarray(normal, dtype=float)
        if n.shape != (3,) or not np.linalg.norm(n) > 0:
            raise ValueError(f"contact plane: normal must be a non-zero 3-vector, got {normal!r}")
        r = np.asarray(point_body_m, dtype=float)
        if r.shape != (3,):
            raise ValueError(f"contact plane: point_body_m must be a 3-vector (m), got {point_body_m!r}")
        if stiffness_N_m < 0 or damping_N_s_m < 0:
            raise ValueError("contact plane: stiffness_N_m and damping_N_s_m must be >= 0")
        n = n / np.linalg.norm(n)
        n.setflags(write=False)
        r.setflags(write=False)
        return cls(n, float(offset_m), r, float(stiffness_N_m), float(damping_N_s_m))

    @property
    def params(self) -> np.ndarray:
        """The 10 numbers ``[n(3), offset, r_c(3), k, b, 1]`` consumed by :func:`contact_wrench`."""
        return np.concatenate(
            [self.normal, [self.offset_m], self.point_body_m, [self.stiffness_N_m, self.damping_N_s_m, 1.0]]
        )


NO_CONTACT = np.zeros(10)


def contact_wrench(x: Any, params: Any) -> Any:
    """Contact wrench (body frame, about the origin) for plant state ``x`` and :attr:`ContactPlane.params`.

    ``x = [p, v, q, omega_body]`` (13). The last parameter enables (1) or disables (0) the contact.
    """
    p, v, q, w = x[0:3], x[3:6], x[6:10], x[10:13]
    n, d, r, k, b, on = params[0:3], params[3], params[4:7], params[7], params[8], params[9]
    R = rotation_matrix(q)
    pc = p + ca.mtimes(R, r)
    vc = v + ca.mtimes(R, ca.cross(w, r))
    depth = d - ca.dot(n, pc)
    push = ca.fmax(0, k * depth - b * ca.dot(n, vc))
    mag = on * ca.if_else(depth > 0, push, 0)
    f_body = ca.mtimes(R.T, n * mag)
    return ca.vertcat(f_body, ca.cross(r, f_body))
