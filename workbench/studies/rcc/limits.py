"""The limits of the RCC loop: the largest stable and actuator-feasible stiffness against the remote-centre
distance (bisection on the linearised sampled loop), the noise-driven coil currents and the equal-noise
stiffness, and the simulations that confirm the linear limit and find the distance limit under saturation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import scipy.linalg

from workbench.control import (
    LoopBuilder,
    RCCConfig,
    RCCGains,
    noise_variances,
    pack_params,
    rcc_controller,
    spectral_radius,
)
from workbench.core.bisection import geometric_bisection
from workbench.core.units import CM
from workbench.model.environment import HandShaking
from workbench.simulation.simulate import InitialState, Scenario, SensorModel, Simulator
from workbench.studies.rcc.settings import ATTITUDE_STIFFNESS, LOST_ERROR_M, SHAKING, ZETA, study_sensor

__all__ = [
    "equal_noise_stiffness",
    "gains_params",
    "max_stable_stiffness",
    "noise_current_rms",
    "saturated_shaking",
    "simulate_stiffness",
]


def gains_params(cfg: RCCConfig, r: np.ndarray, K: float) -> np.ndarray:
    """The law parameters of ``cfg``'s model at isotropic position stiffness ``K`` (N/m), the study's attitude
    stiffness and damping ratio, remote centre ``r`` (m, body frame)."""
    g = RCCGains.from_stiffness(cfg.model, [K] * 3, [ATTITUDE_STIFFNESS] * 3, ZETA, ZETA)
    return pack_params(r, g)


def _bisect(ok: Callable[[float], bool], lo: float, hi: float, rel: float) -> float:
    """:func:`~workbench.core.bisection.geometric_bisection` (NaN when ``ok(lo)`` fails); an empty bracket
    (``hi <= lo``, or NaN) gives what the search gives when it cannot step: NaN if ``ok(lo)`` fails, else
    ``hi`` if ``ok(hi)``, else ``lo``."""
    if lo < hi:
        return geometric_bisection(ok, lo, hi, rel)
    if not ok(lo):
        return math.nan
    return hi if ok(hi) else lo


def _bracketed(ok: Callable[[float], bool], lo: float, hi: float, rel: float, guess: float | None) -> float:
    """:func:`_bisect`, trying first whether the limit is ``guess`` (two evaluations when it is)."""
    if guess is None or not np.isfinite(guess) or not lo <= guess <= hi:
        return _bisect(ok, lo, hi, rel)
    if ok(guess):
        return guess if guess >= hi or not ok(min(hi, guess * (1 + rel))) else _bisect(ok, guess, hi, rel)
    return _bisect(ok, lo, guess, rel)


def _stable(lb: LoopBuilder, prm: np.ndarray) -> bool:
    try:
        return spectral_radius(lb.linearise(prm)) < 1
    except (np.linalg.LinAlgError, RuntimeError):
        return False


def noise_current_rms(lb: LoopBuilder, cfg: RCCConfig, r: np.ndarray, K: float) -> np.ndarray:
    """Steady RMS coil currents (A) driven by the sensor noise of ``cfg`` at stiffness ``K`` (stable loops).

    From the discrete Lyapunov equation of the linearised sampled loop (noise and quantisation as white
    noise, :func:`workbench.control.noise_variances`), mapped to the coils by ``B^-1``.
    """
    act = cfg.limits.actuation
    if act is None:
        raise ValueError("noise_current_rms: the configuration has no coil model (limits.actuation)")
    lin = lb.linearise(gains_params(cfg, r, K))
    P = scipy.linalg.solve_discrete_lyapunov(lin.closed, lin.E @ np.diag(noise_variances(cfg)) @ lin.E.T)
    return np.sqrt(np.abs(np.diag(act.inverse @ (lin.C @ P @ lin.C.T) @ act.inverse.T)))


def max_stable_stiffness(
    cfg: RCCConfig,
    distances_m: Any,
    direction: Any = (1, 0, 0),
    rel: float = 0.02,
    lo: float = 1000.0,
    hi: float = 2e5,
    builder: LoopBuilder | None = None,
    sigmas: float = 3.0,
) -> dict[str, list[float]]:
    """Largest stable and largest actuator-feasible position stiffness (N/m) at each remote-centre distance.

    ``stable_N_m``: bisection on the spectral radius of the linearised sampled loop. ``actuator_N_m``: the
    largest stable ``K`` whose hover current plus ``sigmas`` x the noise-driven RMS current stays within
    every coil's limit (equal to ``stable_N_m`` when the limit is never reached). NaN where even ``lo``
    fails.
    """
    lb = LoopBuilder(cfg) if builder is None else builder
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    act = cfg.limits.actuation

    def feasible(r: np.ndarray, K: float) -> bool:
        if not _stable(lb, gains_params(cfg, r, K)) or act is None:
            return False
        lin = lb.linearise(gains_params(cfg, r, K))
        peak = np.abs(act.inverse @ lin.u_eq) + sigmas * noise_current_rms(lb, cfg, r, K)
        return bool(np.all(peak <= act.current_limits))

    out: dict[str, list[float]] = {"distance_cm": [], "stable_N_m": [], "actuator_N_m": []}
    for d in distances_m:
        r = d * u

        def st(K: float, r: np.ndarray = r) -> bool:
            return _stable(lb, gains_params(cfg, r, K))

        def fe(K: float, r: np.ndarray = r) -> bool:
            return feasible(r, K)

        ks = _bracketed(st, lo, hi, rel, out["stable_N_m"][0] if out["stable_N_m"] else None)
        ka = float("nan")
        if np.isfinite(ks):
            ka = _bracketed(fe, lo, ks, rel, out["actuator_N_m"][0] if out["actuator_N_m"] else None)
        out["distance_cm"].append(float(d / CM))
        out["stable_N_m"].append(float(ks))
        out["actuator_N_m"].append(float(ka))
    return out


def equal_noise_stiffness(
    lb: LoopBuilder, cfg: RCCConfig, budget_A: float, k_max: float, rel: float = 0.02
) -> float:
    """Largest stiffness (N/m, up to the stability limit ``k_max``) whose largest noise-driven RMS coil
    current stays within ``budget_A`` (remote centre at the origin)."""
    r = np.zeros(3)

    def ok(K: float) -> bool:
        return bool(noise_current_rms(lb, cfg, r, K).max() <= budget_A)

    return _bisect(ok, 1000.0, k_max, rel)


def simulate_stiffness(
    cfg: RCCConfig, K: float, duration: float = 1.0, seed: int = 0, sensor: SensorModel | None = None
) -> dict[str, Any]:
    """Fly ``cfg`` at isotropic position stiffness ``K`` with the simulated sensor; growth of the error.

    Every velocity source flies, ``true`` through the controller's ``plant_state`` input. Starts 0.1 mm
    off; ``grew`` when the RMS remote-centre error over the last 0.2 s exceeds 10x that of the first
    0.2 s, or any error exceeds 5 mm, or the run diverges (non-finite).
    """
    g = RCCGains.from_stiffness(cfg.model, [K] * 3, [ATTITUDE_STIFFNESS] * 3, ZETA, ZETA)
    c = replace(cfg, gains=g)
    scn = Scenario(
        f"stiffness_{K:.0f}",
        duration,
        cfg.true_plant,
        rcc_controller(c),
        computation_delay=True,
        seed=seed,
        sensor=study_sensor() if sensor is None else sensor,
        initial=InitialState(position=np.array([1e-4, 0, 0])),
    )
    try:
        res = Simulator(scn).run(progress=False)
    except FloatingPointError:
        return {
            "K_N_m": K,
            "diverged": True,
            "grew": True,
            "rms_first_m": float("nan"),
            "rms_last_m": float("nan"),
            "max_error_m": float("nan"),
        }
    e = res.signals["ctrl.remote_centre_error"]
    n = int(0.2 * scn.rate_hz)
    a, b = float(np.sqrt(np.mean(e[:n] ** 2))), float(np.sqrt(np.mean(e[-n:] ** 2)))
    big = float(np.abs(e).max())
    return {
        "K_N_m": K,
        "diverged": False,
        "grew": bool(b > 10 * a or big > 5e-3),
        "rms_first_m": a,
        "rms_last_m": b,
        "max_error_m": big,
    }


def saturated_shaking(
    cfg: RCCConfig, duration: float = 1.5, seed: int = 1, sensor: SensorModel | None = None
) -> dict[str, Any]:
    """Fly ``cfg`` with the coil currents clipped at their limits while a hand shakes the flotor.

    The shaking (:data:`SHAKING`) is a seeded sum of 0.5-4 Hz sinusoids; the run is **lost** when the
    remote-centre error exceeds :data:`LOST_ERROR_M` or the run diverges. Returns the peak remote-centre
    error (m), the peak attitude error ``|b|``, the fraction of updates with some coil at its limit and
    the peak commanded current (A).
    """
    c = replace(cfg, saturate_currents=True)
    act = cfg.limits.actuation
    assert act is not None
    scn = Scenario(
        "saturated_shaking",
        duration,
        cfg.true_plant,
        rcc_controller(c),
        computation_delay=True,
        seed=seed,
        sensor=study_sensor() if sensor is None else sensor,
        environment=(HandShaking.create(SHAKING, 0.1, duration - 0.1, seed=3),),
    )
    try:
        res = Simulator(scn).run(progress=False)
    except FloatingPointError:
        return {
            "lost": True,
            "peak_error_m": float("inf"),
            "peak_b": float("nan"),
            "saturated_fraction": float("nan"),
            "peak_current_A": float("nan"),
        }
    e = res.signals["ctrl.remote_centre_error"]
    cur = np.abs(res.signals["wrench_command"] @ act.inverse.T)
    at_limit = np.any(cur >= act.current_limits * (1 - 1e-9), axis=1)
    peak = float(np.abs(e).max())
    return {
        "lost": bool(peak > LOST_ERROR_M),
        "peak_error_m": peak,
        "peak_b": float(np.abs(res.signals["ctrl.attitude_error"]).max()),
        "saturated_fraction": float(at_limit.mean()),
        "peak_current_A": float(cur.max()),
    }
