"""Simulation helpers of the identification study: runs that reuse a built closed loop, peak motion and
coil currents, the scenario with a configuration as its plant, the perfect-sensor log and the acquisition
timing.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from workbench.identification.log_format import IdentificationLog, log_from_arrays
from workbench.model.quaternion import batch_log
from workbench.model.rigid_body import FlotorParams
from workbench.model.sensor import SKEW_OFFSETS_S
from workbench.studies.identification.settings import PEAK_SKIP_S

__all__ = [
    "peak_currents",
    "peak_motion",
    "sample_age",
    "simulate_reusing_loop",
    "true_pose_log",
    "with_plant",
]

#: Built closed loops kept for reuse (the excitation, the duration and the seeds are inputs of a built loop).
_LOOP_CACHE_SIZE = 6


_loops: dict[tuple[Any, ...], Any] = {}


def _loop_key(scn: Any) -> tuple[Any, ...]:
    """What :func:`workbench.simulation.simulate.build_step` bakes into the loop; runs with equal keys share
    it."""
    return (
        scn.flotor.theta.tobytes(),
        id(scn.controller),
        scn.sensor,
        scn.rate_hz,
        scn.substeps,
        scn.computation_delay,
        scn.gravity_m_s2,
        None if scn.contact is None else np.asarray(scn.contact.params).tobytes(),
    )


def simulate_reusing_loop(scn: Any) -> Any:
    """Simulate ``scn``, reusing an already built loop when only inputs (excitation, length, seeds) differ.

    Building the loop and its accumulated maps costs several times a 14 s run; the study makes dozens of
    runs of each configuration's loop. The cached :class:`~workbench.simulation.simulate.Simulator` keeps the
    controller object alive, so its ``id`` in the key cannot be reused.
    """
    from workbench.simulation.simulate import Simulator

    key = _loop_key(scn)
    sim = _loops.pop(key, None)
    if sim is None:
        sim = Simulator(scn)
        while len(_loops) >= _LOOP_CACHE_SIZE:
            _loops.pop(next(iter(_loops)))
    _loops[key] = sim  # most recently used last
    return sim.with_inputs(scn).run(progress=False)


_pid_cache: dict[tuple[bytes, float], Any] = {}


def peak_motion(signals: dict[str, np.ndarray], skip_s: float = PEAK_SKIP_S) -> tuple[float, float]:
    """Peak true displacement (m, largest axis) and rotation angle (rad, largest axis) after ``skip_s``."""
    k0 = int(np.searchsorted(np.asarray(signals["t"]), skip_s))
    p = np.asarray(signals["position"])[k0:]
    q = np.asarray(signals["attitude"])[k0:]
    return float(np.abs(p).max()), float(np.abs(batch_log(q)).max())


def peak_currents(signals: dict[str, np.ndarray], actuation: Any, skip_s: float = PEAK_SKIP_S) -> np.ndarray:
    """Peak coil currents (A, per coil) of the applied wrench after ``skip_s``."""
    k0 = int(np.searchsorted(np.asarray(signals["t"]), skip_s))
    return np.asarray(np.abs(np.asarray(signals["wrench_applied"])[k0:] @ actuation.inverse.T).max(axis=0))


def with_plant(scn: Any, truth: FlotorParams, name: str) -> Any:
    """The scenario with ``truth`` as the plant and a PID (default gains) whose gravity feedforward uses it.

    Keeping the feedforward model equal to the plant starts every configuration in equilibrium; with the
    flotor-alone model, the added parts' weight and gravity torque would first sag the body by millimetres
    and tens of milliradians until the integrators caught up (on the rig, before logging starts).
    """
    from workbench.simulation.pid import PIDGains, pid_controller

    key = (truth.theta.tobytes(), float(scn.rate_hz))
    if key not in _pid_cache:  # one controller object per plant, so that its built loop is reused
        if len(_pid_cache) >= _LOOP_CACHE_SIZE:
            _pid_cache.clear()
        _pid_cache[key] = pid_controller(PIDGains(), truth, scn.rate_hz)
    return dataclasses.replace(scn, name=f"identification_{name}", flotor=truth, controller=_pid_cache[key])


def true_pose_log(signals: dict[str, np.ndarray], source: str) -> IdentificationLog:
    """The log a perfect sensor would give: true poses at t_k with the applied wrench."""
    p, q, w = signals["position"], signals["attitude"], signals["wrench_applied"]
    cols: dict[str, Any] = {"t": signals["t"]}
    cols.update({c: p[:, j] for j, c in enumerate("xyz")})
    cols.update({c: q[:, j] for j, c in enumerate(("qw", "qx", "qy", "qz"))})
    cols.update({c: w[:, j] for j, c in enumerate(("fx", "fy", "fz", "tx", "ty", "tz"))})
    return log_from_arrays(cols, source=source)


def sample_age(scn: Any) -> tuple[float, ...] | None:
    """The sensor's acquisition timing, for the identification's resampling (None without A/D skew)."""
    return tuple(SKEW_OFFSETS_S) if scn.sensor.ad_skew else None
