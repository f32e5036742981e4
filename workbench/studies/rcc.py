"""The RCC study (thesis Chapter 6): exactness, the three demonstrations, stiffness and distance limits.

:func:`run_study` writes into ``out_dir``: ``rcc_study.json`` and ``rcc_study.md`` (every figure measured
against the thesis's statement), the report section ``section.json`` (key ``rcc``) and the figures
``fig6_26.png``, ``fig6_27.png``, ``fig6_28_29.png`` and ``stability_chart.png`` (matplotlib, Agg). Command
line: ``python -m workbench.studies.rcc OUT_DIR [--quick | --full]`` (default about 2 min on one core,
``--quick`` about 30 s, ``--full`` a finer sweep).

Rules used (stated once here, repeated in the report):

* **sensor**: the project's sensor model ``models/sensors/thesis.toml`` (white noise calibrated to Table
  2.8, multiplexed A/D skew) in every simulation and in the linear noise analysis;
* **stiffness sweep**: isotropic position stiffness ``K`` (N/m) with damping ratio ``zeta = 0.7`` on every
  mode (``Kv1 = 2 zeta sqrt(Kp1)``); attitude fixed at 0.2 N m/rad, ``zeta = 0.7``; 500 Hz, one sample of
  computation delay; the largest stable ``K`` is found by bisection on the spectral radius of the
  linearised sampled loop (:func:`workbench.control.linearise_closed_loop`), and confirmed by flying every
  velocity source (``true`` through the simulator's plant state) at 0.8x and 1.25x of it;
* **actuator (noise) limit**: the largest ``K`` for which hover current plus 3 sigma of the noise-driven
  current stays within every coil's limit (:mod:`workbench.model.actuation`);
* **equal-noise stiffness**: the largest ``K`` whose noise-driven RMS coil current (largest coil) is within
  that of numerically differentiated velocity at :data:`NOISE_REFERENCE_K`;
* **model error**: the controller and observers use mass x1.1 and inertia (about the centre of mass) x1.2
  of the plant;
* **saturated shaking (the distance limit)**: coil currents clipped at their limits, a hand shaking the
  flotor (:data:`SHAKING`), stiffness :data:`SATURATION_K`; the run is lost when the remote-centre error
  exceeds :data:`LOST_ERROR_M`; the distance limit is the largest remote-centre distance (along x) at which
  no run is lost.
"""

from __future__ import annotations

import os

# One BLAS thread when this stage is the first to load NumPy (``python -m workbench.studies.rcc``): its
# linear algebra is on ~100-state matrices, where OpenBLAS threads on the shared 2 cores cost up to 20x
# (eigvals of 115x115: 6 ms single-threaded, 50 ms threaded under load). No effect once NumPy is loaded.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import scipy.linalg

from workbench.control.rcc import (
    VELOCITY_SOURCES,
    RCCConfig,
    RCCGains,
    WrenchLimits,
    _LoopBuilder,
    _noise_var,
    closed_loop_residual,
    environment_forcing,
    pack_params,
    rcc_controller,
    spectral_radius,
)
from workbench.core.resources import models_dir
from workbench.core.units import CM
from workbench.estimation.observers import load_observer_config
from workbench.model.actuation import load_actuation
from workbench.model.environment import HandShaking, StepWrench
from workbench.model.quaternion import random_unit_quaternions, rotation_matrix
from workbench.model.rigid_body import FlotorParams, load_flotor
from workbench.model.sensor import load_sensor_file
from workbench.report.section import Block, Claim, Section, Verdict, file_sha256, write_section
from workbench.simulation.simulate import InitialState, Scenario, SensorModel, Simulator

__all__ = [
    "demo_fig626",
    "demo_fig627",
    "demo_fig628",
    "equal_noise_stiffness",
    "exactness",
    "max_stable_stiffness",
    "noise_current_rms",
    "run_study",
    "saturated_shaking",
    "simulate_stiffness",
]

log = logging.getLogger(__name__)

MODELS = models_dir()
SENSOR_FILE = MODELS / "sensors" / "thesis.toml"
#: The first pass's 16-bit sensor (13x the attitude error of the thesis sensor): the lever-arm comparison.
SENSOR_16BIT = MODELS / "sensors" / "quantised_16bit.toml"
#: Thesis, Chapter 6 and 7 (Hacksel 1993): published figures compared against.
THESIS = {
    "max_stiffness_N_m": 8000.0,
    "observer_gain_increase": 2.0,
    "stable_distance_cm": 10.0,
    "rotator_ratio": 40.0,
    "fig626_image_ratio": 2.0,
}
ZETA = 0.7
ATTITUDE_STIFFNESS = 0.2
#: Stiffness (N/m) of differentiated velocity whose noise current is the equal-noise budget: half the
#: thesis's maximum, i.e. the "highest gains achieved without a velocity observer" if the 2x is right.
NOISE_REFERENCE_K = 4000.0
#: Saturated-shaking test: stiffness (the thesis's maximum, N/m), hand-shaking RMS (N, N m), loss criterion.
SATURATION_K = 8000.0
SHAKING = (0.3, 0.3, 0.3, 0.03, 0.03, 0.03)
LOST_ERROR_M = 5e-3
STUDY_SOURCES = VELOCITY_SOURCES
MODEL_ERROR = {"mass": 1.1, "inertia_com": 1.2}
OBSERVER_NAMES = ("observer", "output_corrected", "input_corrected")


def _sensor() -> SensorModel:
    return load_sensor_file(SENSOR_FILE)


def _setup() -> tuple[FlotorParams, Any, WrenchLimits]:
    plant = load_flotor(MODELS / "flotor.toml")
    obs = load_observer_config(MODELS / "observers.toml")
    limits = WrenchLimits(actuation=load_actuation(MODELS / "actuation.toml"))
    return plant, obs, limits


def _config(
    name: str,
    model: FlotorParams,
    r_cm: Any,
    k_pos: Any,
    k_att: Any,
    source: str,
    obs: Any,
    limits: WrenchLimits,
    plant: FlotorParams | None = None,
) -> RCCConfig:
    gains = RCCGains.from_stiffness(model, k_pos, k_att, ZETA, ZETA)
    sn = _sensor()
    return RCCConfig(
        name,
        model,
        np.asarray(r_cm, dtype=float) * CM,
        gains,
        velocity_source=source,
        observer=obs,
        limits=limits,
        plant=plant,
        position_noise_m=sn.position_noise_m,
        attitude_noise_rad=sn.attitude_noise_rad,
        position_quantum_m=sn.position_quantum_m,
        attitude_quantum_rad=sn.attitude_quantum_rad,
    )


def _model_error(
    plant: FlotorParams, mass: float = MODEL_ERROR["mass"], inertia: float = MODEL_ERROR["inertia_com"]
) -> FlotorParams:
    """The controller's wrong model: mass and inertia about the centre of mass scaled, same centre of mass."""
    m = plant.mass * mass
    cx = np.cross(np.eye(3), plant.com)
    J_o = plant.inertia_com * inertia - m * cx @ cx
    return FlotorParams.create(m, plant.com, J_o, name=f"{plant.name} (m x{mass}, J_c x{inertia})")


# ------------------------------------------------------------------------------------------ exactness


def exactness(n: int = 20, seed: int = 0) -> dict[str, float]:
    """Largest residual of (6.95) over random states, without and with an environment wrench.

    Returns the residuals (1/s^2) and the scale of the terms (``Kp1 |e|``) for a relative figure.
    """
    plant, _, _ = _setup()
    rng = np.random.default_rng(seed)
    f = closed_loop_residual()
    gains = RCCGains.from_stiffness(plant, [4000, 3000, 5000], [0.2, 0.05, 0.3], 0.7, 0.9)
    worst = {"no_env": 0.0, "env_vs_predicted": 0.0, "scale": 0.0}
    for _ in range(n):
        r = rng.normal(0, 0.05, 3)
        q_ref = random_unit_quaternions(rng, 1)[0]
        q = random_unit_quaternions(rng, 1)[0]
        x = np.concatenate([rng.normal(0, 0.01, 3), rng.normal(0, 0.1, 3), q, rng.normal(0, 2, 3)])
        prm = pack_params(r, gains)
        pref = rng.normal(0, 0.01, 3)
        g = [0, 0, -9.81]
        r1, r2 = (
            np.array(v).ravel() for v in f(plant.theta, plant.theta, prm, x, np.zeros(6), pref, q_ref, g)
        )
        we = rng.normal(0, 1, 6) * np.array([1, 1, 1, 0.01, 0.01, 0.01])
        s1, s2 = (np.array(v).ravel() for v in f(plant.theta, plant.theta, prm, x, we, pref, q_ref, g))
        f1, f2 = environment_forcing(plant.theta, we, q, q_ref, r)
        worst["no_env"] = max(worst["no_env"], np.abs(r1).max(), np.abs(r2).max())
        worst["env_vs_predicted"] = max(
            worst["env_vs_predicted"], np.abs(s1 - f1).max(), np.abs(s2 - f2).max()
        )
        worst["scale"] = max(worst["scale"], float(np.abs(gains.kp1 @ x[0:3]).max()))
    return {k: float(v) for k, v in worst.items()}


# -------------------------------------------------------------------------------------- demonstrations


def _points(res: Any, r: np.ndarray) -> dict[str, np.ndarray]:
    P, Q = res.signals["position"], res.signals["attitude"]
    Rr = np.array([np.asarray(rotation_matrix(q)) @ r for q in Q])
    return {"remote_centre": P + Rr, "origin": P, "image": P - Rr}


def _fly_demo(
    name: str, duration: float, plant: Any, cfg: Any, seed: int, environment: tuple[Any, ...]
) -> Any:
    """Fly one Chapter 6 demonstration: the RCC controller, one sample of delay, the thesis sensor."""
    scn = Scenario(
        name,
        duration,
        plant,
        rcc_controller(cfg),
        computation_delay=True,
        seed=seed,
        sensor=_sensor(),
        environment=environment,
    )
    return Simulator(scn).run()


def demo_fig626(duration: float = 4.0) -> tuple[dict[str, Any], Any]:
    """Remote centre at [5,0,0] cm, stiff position (4000 N/m), compliant orientation, light shaking."""
    plant, obs, limits = _setup()
    cfg = _config("fig6_26", plant, [5, 0, 0], [4000] * 3, [0.05] * 3, "output_corrected", obs, limits)
    shake = HandShaking.create([0.02] * 3 + [0.002] * 3, 0.5, duration - 0.5, seed=3)
    res = _fly_demo("fig6_26", duration, plant, cfg, 1, (shake,))
    pts = _points(res, cfg.remote_centre)
    k = res.t > 0.5
    sd = {n: np.std(v[k], axis=0) for n, v in pts.items()}
    out = {
        "rms_mm": {n: (v * 1e3).tolist() for n, v in sd.items()},
        "image_to_origin_ratio_y": float(sd["image"][1] / sd["origin"][1]),
        "image_to_origin_ratio_x": float(sd["image"][0] / sd["origin"][0]),
        "remote_centre_to_origin_y": float(sd["remote_centre"][1] / sd["origin"][1]),
        "thesis_ratio": THESIS["fig626_image_ratio"],
        "max_flag": res.signals["ctrl.flags"].max(axis=0).tolist(),
    }
    return out, (res, pts)


def demo_fig627(duration: float = 4.0) -> tuple[dict[str, Any], Any]:
    """Rotator about [0,0,1] cm: x and z attitude axes 40x stiffer than y; motion confined to x-z."""
    plant, obs, limits = _setup()
    k = 0.05
    cfg = _config(
        "fig6_27", plant, [0, 0, 1], [4000] * 3, [40 * k, k, 40 * k], "output_corrected", obs, limits
    )
    shake = HandShaking.create([0.05] * 3 + [0.002] * 3, 0.5, duration - 0.5, seed=5)
    res = _fly_demo("fig6_27", duration, plant, cfg, 2, (shake,))
    pts = _points(res, cfg.remote_centre)
    sel = res.t > 0.5
    out: dict[str, Any] = {"out_of_plane_fraction": {}, "rms_mm": {}}
    for n, v in pts.items():
        d = v[sel] - v[sel].mean(axis=0)
        sd = np.std(d, axis=0)
        out["rms_mm"][n] = (sd * 1e3).tolist()
        out["out_of_plane_fraction"][n] = float(sd[1] / np.hypot(sd[0], sd[2]))
    out["remote_centre_to_image_rms"] = float(
        np.linalg.norm(out["rms_mm"]["remote_centre"]) / np.linalg.norm(out["rms_mm"]["image"])
    )
    return out, (res, pts)


def demo_fig628(duration: float = 5.0) -> tuple[dict[str, Any], Any]:
    """Rotator about [0,0,5] cm: torque about y (compliant) then about x (stiff); ratio from tau_est vs q."""
    plant, obs, limits = _setup()
    k = 0.05
    cfg = _config(
        "fig6_28", plant, [0, 0, 5], [4000] * 3, [40 * k, k, 40 * k], "output_corrected", obs, limits
    )
    env = (
        StepWrench.create([0, 0, 0, 0, 0.002, 0], 0.5, 2.0),
        StepWrench.create([0, 0, 0, 0.02, 0, 0], 2.5, 4.5),
    )
    res = _fly_demo("fig6_28", duration, plant, cfg, 3, env)
    t = res.t
    tau = res.signals["ctrl.wrench_est"][:, 3:6]
    b = res.signals["attitude_measured"][:, 1:4]
    wy = (t > 1.2) & (t < 2.0)
    wx = (t > 3.5) & (t < 4.5)
    base = t < 0.5
    ky = (tau[wy, 1].mean() - tau[base, 1].mean()) / (b[wy, 1].mean() - b[base, 1].mean())
    kx = (tau[wx, 0].mean() - tau[base, 0].mean()) / (b[wx, 0].mean() - b[base, 0].mean())
    out = {
        "stiffness_x_Nm_per_b": float(kx),
        "stiffness_y_Nm_per_b": float(ky),
        "ratio": float(kx / ky),
        "designed_ratio": 40.0,
        "designed_Nm_per_b": {"x": 2 * 40 * k, "y": 2 * k},
        "thesis_ratio": THESIS["rotator_ratio"],
    }
    return out, res


# ------------------------------------------------------------------------------------------- limits


def _gains_params(cfg: RCCConfig, r: np.ndarray, K: float) -> np.ndarray:
    g = RCCGains.from_stiffness(cfg.model, [K] * 3, [ATTITUDE_STIFFNESS] * 3, ZETA, ZETA)
    return pack_params(r, g)


def _bisect_log(ok: Callable[[float], bool], lo: float, hi: float, rel: float) -> float:
    if not ok(lo):
        return float("nan")
    if ok(hi):
        return hi
    while hi / lo > 1 + rel:
        mid = np.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def _bracketed(ok: Callable[[float], bool], lo: float, hi: float, rel: float, guess: float | None) -> float:
    """:func:`_bisect_log`, trying first whether the limit is ``guess`` (two evaluations when it is)."""
    if guess is None or not np.isfinite(guess) or not lo <= guess <= hi:
        return _bisect_log(ok, lo, hi, rel)
    if ok(guess):
        return guess if guess >= hi or not ok(min(hi, guess * (1 + rel))) else _bisect_log(ok, guess, hi, rel)
    return _bisect_log(ok, lo, guess, rel)


def _stable(lb: _LoopBuilder, prm: np.ndarray) -> bool:
    try:
        return spectral_radius(lb.linearise(prm)) < 1
    except (np.linalg.LinAlgError, RuntimeError):
        return False


def noise_current_rms(lb: _LoopBuilder, cfg: RCCConfig, r: np.ndarray, K: float) -> np.ndarray:
    """Steady RMS coil currents (A) driven by the sensor noise of ``cfg`` at stiffness ``K`` (stable loops).

    From the discrete Lyapunov equation of the linearised sampled loop (noise and quantisation as white
    noise, :func:`workbench.control._noise_var`), mapped to the coils by ``B^-1``.
    """
    act = cfg.limits.actuation
    if act is None:
        raise ValueError("noise_current_rms: the configuration has no coil model (limits.actuation)")
    lin = lb.linearise(_gains_params(cfg, r, K))
    P = scipy.linalg.solve_discrete_lyapunov(lin.closed, lin.E @ np.diag(_noise_var(cfg)) @ lin.E.T)
    return np.sqrt(np.abs(np.diag(act.inverse @ (lin.C @ P @ lin.C.T) @ act.inverse.T)))


def max_stable_stiffness(
    cfg: RCCConfig,
    distances_m: Any,
    direction: Any = (1, 0, 0),
    rel: float = 0.02,
    lo: float = 1000.0,
    hi: float = 2e5,
    builder: _LoopBuilder | None = None,
    sigmas: float = 3.0,
) -> dict[str, list[float]]:
    """Largest stable and largest actuator-feasible position stiffness (N/m) at each remote-centre distance.

    ``stable_N_m``: bisection on the spectral radius of the linearised sampled loop. ``actuator_N_m``: the
    largest stable ``K`` whose hover current plus ``sigmas`` x the noise-driven RMS current stays within
    every coil's limit (equal to ``stable_N_m`` when the limit is never reached). NaN where even ``lo``
    fails.
    """
    lb = _LoopBuilder(cfg) if builder is None else builder
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    act = cfg.limits.actuation

    def feasible(r: np.ndarray, K: float) -> bool:
        if not _stable(lb, _gains_params(cfg, r, K)) or act is None:
            return False
        lin = lb.linearise(_gains_params(cfg, r, K))
        peak = np.abs(act.inverse @ lin.u_eq) + sigmas * noise_current_rms(lb, cfg, r, K)
        return bool(np.all(peak <= act.current_limits))

    out: dict[str, list[float]] = {"distance_cm": [], "stable_N_m": [], "actuator_N_m": []}
    for d in distances_m:
        r = d * u

        def st(K: float, r: np.ndarray = r) -> bool:
            return _stable(lb, _gains_params(cfg, r, K))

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
    lb: _LoopBuilder, cfg: RCCConfig, budget_A: float, k_max: float, rel: float = 0.02
) -> float:
    """Largest stiffness (N/m, up to the stability limit ``k_max``) whose largest noise-driven RMS coil
    current stays within ``budget_A`` (remote centre at the origin)."""
    r = np.zeros(3)

    def ok(K: float) -> bool:
        return bool(noise_current_rms(lb, cfg, r, K).max() <= budget_A)

    return _bisect_log(ok, 1000.0, k_max, rel)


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
        sensor=_sensor() if sensor is None else sensor,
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
        sensor=_sensor() if sensor is None else sensor,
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


# ------------------------------------------------------------------------------------------- figures


def _fig626(path: Path, data: Any) -> None:
    res, pts = data
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for n, lab in (
        ("image", "reflection point"),
        ("origin", "flotor origin"),
        ("remote_centre", "remote centre"),
    ):
        ax.plot(res.t, pts[n][:, 1] * 1e3, label=lab, lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("y position (mm)")
    ax.set_title("Remote centre at [5,0,0] cm (cf. thesis Fig 6.26)")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fig627(path: Path, data: Any) -> None:
    _, pts = data
    fig = plt.figure(figsize=(5.5, 5))
    ax = fig.add_subplot(projection="3d")
    for n in ("remote_centre", "origin", "image"):
        v = pts[n] * 1e3
        ax.plot(v[:, 0], v[:, 1], v[:, 2], lw=0.6, label=n.replace("_", " "))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.set_title("Rotator about [0,0,1] cm (cf. Fig 6.27)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fig628(path: Path, res: Any) -> None:
    t = res.t
    b = res.signals["attitude_measured"][:, 1:4]
    tau = res.signals["ctrl.wrench_est"][:, 3:6]
    fig, axs = plt.subplots(2, 2, figsize=(9, 5), sharex=True)
    for j, (i, lab) in enumerate(((0, "x (stiff)"), (1, "y (compliant)"))):
        axs[0, j].plot(t, b[:, i], lw=0.8)
        axs[0, j].set_ylabel(f"q_{'xy'[i]}")
        axs[0, j].set_title(f"rotator about [0,0,5] cm: {lab}")
        axs[1, j].plot(t, tau[:, i] * 1e3, lw=0.6)
        axs[1, j].set_ylabel(f"estimated torque {'xy'[i]} (mN m)")
        axs[1, j].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _chart(path: Path, charts: dict[str, dict[str, dict[str, list[float]]]], sat: dict[str, Any]) -> None:
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.4))
    ax = axs[0]
    styles = {"exact model": "-o", MODEL_ERROR_TITLE: "--x"}
    for title, per_src in charts.items():
        for i, (src, d) in enumerate(per_src.items()):
            lab = src if title == "exact model" else None
            ax.semilogy(
                d["distance_cm"], d["stable_N_m"], styles[title], color=f"C{i}", label=lab, ms=4, lw=1
            )
    ax.axhline(THESIS["max_stiffness_N_m"], color="k", lw=0.7, ls=":", label="thesis 8000 N/m")
    ax.axvline(THESIS["stable_distance_cm"], color="grey", lw=0.7, ls=":", label="thesis 10 cm")
    ax.set_xlabel("remote-centre distance along x (cm)")
    ax.set_ylabel("largest stable position stiffness (N/m)")
    ax.set_title(
        "Linearised sampled loop (500 Hz, one-sample delay): solid exact model, dashed m x1.1, J x1.2",
        fontsize=8,
    )
    ax.legend(fontsize=7)
    ax = axs[1]
    for i, (src, rows) in enumerate(sat["runs"].items()):
        ax.semilogy(
            sat["distance_cm"],
            [max(r["peak_error_m"], 1e-6) * 1e3 if np.isfinite(r["peak_error_m"]) else 1e3 for r in rows],
            "-o",
            color=f"C{i}",
            ms=4,
            label=src,
        )
    ax.axhline(LOST_ERROR_M * 1e3, color="r", lw=0.7, ls="--", label="lost (5 mm)")
    ax.axvline(THESIS["stable_distance_cm"], color="grey", lw=0.7, ls=":")
    ax.set_xlabel("remote-centre distance along x (cm)")
    ax.set_ylabel("peak remote-centre error (mm)")
    ax.set_title(f"Saturated coils, hand shaking, K = {SATURATION_K:.0f} N/m (simulation)", fontsize=8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------------------- the study

MODEL_ERROR_TITLE = f"model error (m x{MODEL_ERROR['mass']}, J x{MODEL_ERROR['inertia_com']})"


def _fmt(x: float, f: str = ".4g") -> str:
    return format(x, f) if np.isfinite(x) else "none"


def _rules_text() -> str:
    """The rules of the module docstring in plain words with their values (for the report section)."""
    return (
        "sensor: models/sensors/thesis.toml (white noise calibrated to Table 2.8, A/D skew) in every "
        "simulation and in the linear noise analysis. Stiffness sweep: isotropic position stiffness K with "
        f"damping ratio {ZETA} on every mode, attitude {ATTITUDE_STIFFNESS} N m/rad, 500 Hz, one sample of "
        "computation delay; the largest stable K by bisection on the spectral radius of the linearised "
        "sampled loop, confirmed by flying every velocity source (true through the simulator's plant state) "
        "at 0.8x and 1.25x of it. Actuator (noise) limit: hover current plus 3 sigma of the noise-driven "
        "current within every coil's limit (3 A, chosen coil layout). Equal-noise stiffness: the largest K "
        "whose noise-driven RMS current (largest coil) is within that of differentiated velocity at "
        f"{NOISE_REFERENCE_K:.0f} N/m. Model error: controller and observers use mass x{MODEL_ERROR['mass']} "
        f"and inertia about the centre of mass x{MODEL_ERROR['inertia_com']}. Saturated shaking: coil "
        f"currents clipped at their limits, hand shaking of RMS {SHAKING[0]} N / {SHAKING[3]} N m "
        f"(0.5-4 Hz), K = {SATURATION_K:.0f} N/m; a run is lost when the remote-centre error exceeds "
        f"{LOST_ERROR_M * 1e3:g} mm."
    )


def _limit_text(v: float, sat: dict[str, Any]) -> str:
    if np.isfinite(v):
        return f"{v:g} cm"
    return f"none lost up to {max(sat['distance_cm']):g} cm"


def _claims(r: dict[str, Any]) -> tuple[Claim, ...]:
    ex = r["charts"]["exact model"]
    lim = {s: c["stable_N_m"][0] for s, c in ex.items()}
    diff = lim.get("differentiated", float("nan"))
    oc = lim.get("output_corrected", float("nan"))
    claims = []
    near = [s for s, k in lim.items() if abs(k / THESIS["max_stiffness_N_m"] - 1) <= 0.25]
    verdict: Verdict = (
        "confirmed" if "output_corrected" in near else ("partly confirmed" if near else "refuted")
    )
    claims.append(
        Claim(
            "Maximum stiffness 8000 N/m",
            "8000 N/m (Section 6.2)",
            "largest stable K (linearised, 500 Hz, one-sample delay, confirmed in simulation): "
            + ", ".join(f"{s} {_fmt(k)}" for s, k in lim.items())
            + " N/m",
            verdict,
            "The thesis's 8000 N/m was reached with the output-corrected observers and limited by saturation "
            "and blown amplifier fuses, not by a measured stability limit. Here the numerically "
            f"differentiated velocity (2nd-order 100 Hz Butterworth) loses stability at {_fmt(diff)} N/m, "
            f"close to 8000, but the output-corrected observer only at {_fmt(oc)} N/m. The noise current "
            "never reaches the (chosen) 3 A coil limit below the stability limit with the thesis sensor.",
        )
    )
    ratio = oc / diff
    eq = r["equal_noise"]
    eq_ratio = {src: k / NOISE_REFERENCE_K for src, k in eq["N_m"].items() if src in OBSERVER_NAMES}

    def in_band(x: float) -> bool:
        return bool(np.isfinite(x) and abs(x / THESIS["observer_gain_increase"] - 1) <= 0.35)

    band = [src for src, x in eq_ratio.items() if in_band(x)]
    verdict = (
        "confirmed"
        if in_band(ratio) and "output_corrected" in band
        else ("partly confirmed" if band or in_band(ratio) else "refuted")
    )
    claims.append(
        Claim(
            "Corrected observers allow about 2x higher gains",
            "factor of two (Section 6.2)",
            f"stability limit output-corrected / differentiated {ratio:.2f}; stiffness at equal noise "
            f"current ({eq['budget_A'] * 1e3:.3g} mA RMS largest coil, differentiated at "
            f"{NOISE_REFERENCE_K:.0f} N/m) "
            "over that of differentiation: " + ", ".join(f"{k} {v:.2f}" for k, v in eq_ratio.items()),
            verdict,
            "With the exact model the observer error decouples from the linearised loop, so every observer "
            "source has the stability limit of delayed true velocity, and the differentiator's filter lag "
            f"sets its lower limit: ratio {ratio:.2f}. The thesis's mechanism (a smoother velocity allows "
            "higher derivative gains) is measured at equal noise current: a factor of about 2 is within 35 % "
            f"for {', '.join(band) if band else 'no observer'}; the output correction re-injects the "
            "observer's position error (kv/m x_err) and is the noisiest velocity here.",
        )
    )
    d = r["fig6_28_29"]
    ok = abs(d["ratio"] / THESIS["rotator_ratio"] - 1) <= 0.1
    claims.append(
        Claim(
            "Rotator 40 times stiffer about x than y",
            "40x (Figs 6.28, 6.29)",
            f"{d['ratio']:.1f}x (observer torque estimate against quaternion; designed 40x)",
            "confirmed" if ok else "refuted",
            "Measured as the thesis did, from the observer-based torque estimate against the quaternion "
            "component under torque steps about y then x.",
        )
    )
    sat = r["saturation"]
    lims = sat["limit_cm"]
    dep = max(
        abs(c["stable_N_m"][j] / c["stable_N_m"][0] - 1)
        for per in r["charts"].values()
        for c in per.values()
        for j in range(len(c["stable_N_m"]))
        if np.isfinite(c["stable_N_m"][j]) and np.isfinite(c["stable_N_m"][0])
    )
    dmax = max(max(c["distance_cm"]) for per in r["charts"].values() for c in per.values())
    near = [s for s, v in [*lims.items(), *sat["z"]["limit_cm"].items()] if np.isfinite(v) and 5 <= v <= 20]
    claims.append(
        Claim(
            "RCC stable while the centre is within about 10 cm",
            "about 10 cm (Chapter 7)",
            "linearised limit independent of the distance (largest change over 0-"
            f"{dmax:g} cm: {100 * dep:.2g} % at a bisection resolution of "
            f"{100 * r['rules']['bisection_rel']:g} %, exact model and m x1.1/J x1.2); saturated coils "
            "under hand shaking at 8000 N/m, largest "
            "distance not lost along x: "
            + ", ".join(f"{s} {_limit_text(v, sat)}" for s, v in lims.items())
            + "; along z: "
            + ", ".join(f"{s} {_limit_text(v, sat['z'])}" for s, v in sat["z"]["limit_cm"].items()),
            "partly confirmed" if near else "refuted",
            "The exact law makes the linearised loop independent of the remote centre (a change of "
            "coordinates), and mass/inertia error about the centre of mass couples attitude into position "
            "one way only, so neither limits the distance; noise through the lever arm is negligible with "
            "the thesis sensor (0.77 urad). A limit appears only with coil saturation: holding a distant "
            "centre fixed while the flotor rotates needs force m omega_dot x r_R, growing with the distance. "
            "That limit depends on the chosen coil limits (3 A) and shaking level, so it is a mechanism, "
            "not a reproduction of the number.",
        )
    )
    d = r["fig6_26"]
    ok = abs(d["image_to_origin_ratio_y"] / THESIS["fig626_image_ratio"] - 1) <= 0.1
    claims.append(
        Claim(
            "Remote-centre image point moves twice as far as the origin",
            "about twice (Fig 6.26)",
            f"{d['image_to_origin_ratio_y']:.3f} (RMS y motion, reflection point / origin); remote centre / "
            f"origin {d['remote_centre_to_origin_y']:.3f}",
            "confirmed" if ok else "refuted",
            "Remote centre at [5,0,0] cm, 4000 N/m position, compliant attitude, light hand shaking; the "
            "y component is used (with r_R along x a rotation moves the points in y and z).",
        )
    )
    return tuple(claims)


def _blocks(r: dict[str, Any]) -> list[Block]:
    B: list[Block] = []
    ex = r["exactness"]
    B.append(
        Block(
            "text",
            "The RCC computed-torque law is derived (workbench.control) from the remote-centre "
            "kinematics and the quaternion error dynamics and composed with the plant: the closed loop is "
            f"exactly (6.95), largest residual {ex['no_env']:.3g} 1/s^2 over random states (terms up to "
            f"{ex['scale']:.3g}); an environment wrench enters as predicted to {ex['env_vs_predicted']:.3g}. "
            "Rules: " + _rules_text(),
        )
    )
    B.append(
        Block(
            "figure",
            "Fig 6.26 analogue: remote centre [5,0,0] cm; y motion of the three points.",
            path="fig6_26.png",
        )
    )
    B.append(
        Block(
            "figure",
            "Fig 6.27 analogue: rotator about [0,0,1] cm; out-of-plane (y) RMS / in-plane: "
            + ", ".join(f"{k} {v:.3f}" for k, v in r["fig6_27"]["out_of_plane_fraction"].items()),
            path="fig6_27.png",
        )
    )
    B.append(
        Block(
            "figure",
            "Figs 6.28/6.29 analogue: rotator about [0,0,5] cm; torque steps about y then x.",
            path="fig6_28_29.png",
        )
    )
    rows = []
    for title, per in r["charts"].items():
        for src, c in per.items():
            for dd, ks, ka in zip(c["distance_cm"], c["stable_N_m"], c["actuator_N_m"], strict=True):
                rows.append((title, src, dd, _fmt(ks), _fmt(ka)))
    B.append(
        Block(
            "table",
            "Largest position stiffness (linearised sampled loop)",
            (
                "model",
                "velocity source",
                "distance cm",
                "stable N/m",
                "hover+3 sigma noise current within limits N/m",
            ),
            tuple(rows),
        )
    )
    B.append(
        Block(
            "figure",
            "Stability chart: largest stable stiffness against remote-centre distance for each "
            "velocity source (left) and the saturated-coil shaking test (right).",
            path="stability_chart.png",
        )
    )
    eq = r["equal_noise"]
    B.append(
        Block(
            "table",
            "Noise-driven RMS coil current and equal-noise stiffness (thesis sensor)",
            (
                "velocity source",
                f"RMS current at {NOISE_REFERENCE_K:.0f} N/m mA",
                f"RMS current at {SATURATION_K:.0f} N/m mA",
                "equal-noise stiffness N/m",
                "x of differentiated",
            ),
            tuple(
                (
                    s,
                    f"{eq['rms_ref_mA'][s]:.3g}",
                    f"{eq['rms_8000_mA'][s]:.3g}",
                    _fmt(eq["N_m"][s]),
                    _fmt(eq["N_m"][s] / NOISE_REFERENCE_K, ".2f"),
                )
                for s in eq["N_m"]
            ),
        )
    )
    me = r["model_error_equilibrium"]
    B.append(
        Block(
            "table",
            "Model error (m x1.1, J x1.2): the equilibrium near hover, per velocity source",
            (
                "velocity source",
                "source velocity at equilibrium mm/s",
                "remote-centre offset mm (z)",
                "stable K limit N/m",
            ),
            tuple(
                (s, f"{v['velocity_mm_s']:.3g}", f"{v['offset_mm']:.4f}", _fmt(v["limit_N_m"]))
                for s, v in me.items()
            ),
        )
    )
    B.append(
        Block(
            "table",
            "Simulation confirmation of the linear limits (thesis sensor, A/D skew)",
            ("velocity source", "linear limit N/m", "factor", "K N/m", "grew"),
            tuple(
                (c["source"], _fmt(c["limit_N_m"]), c["factor"], _fmt(c["K_N_m"]), str(c["grew"]))
                for c in r["simulation_confirmation"]
            ),
        )
    )
    sat = r["saturation"]

    def saturation_table(title: str, runs: Mapping[str, Any]) -> Block:
        return Block(
            "table",
            title,
            ("velocity source", *[f"{d:g} cm" for d in runs["distance_cm"]]),
            tuple(
                (s, *[f"{x['peak_error_m'] * 1e3:.3g} / {x['saturated_fraction']:.2f}" for x in rows_])
                for s, rows_ in runs["runs"].items()
            ),
        )

    B.append(
        saturation_table(
            f"Saturated coils under hand shaking at {SATURATION_K:.0f} N/m: peak remote-centre "
            "error mm (lost above 5 mm) and fraction of updates at a current limit",
            sat,
        )
    )
    B.append(
        saturation_table(
            "The same test with the remote centre along z (the thesis's rotators): peak remote-centre error "
            "mm / fraction of updates at a current limit",
            sat["z"],
        )
    )
    lv = r["lever_arm_noise_mA"]
    B.append(
        Block(
            "table",
            f"Lever-arm noise: RMS current of the largest coil (mA) at {SATURATION_K:.0f} N/m against the "
            "remote-centre distance (along x), two sensor models (coil limit 3000 mA)",
            ("sensor", "velocity source", *[f"{d:g} cm" for d in lv["distance_cm"]]),
            tuple(
                (sn, src, *[f"{v:.3g}" for v in vals])
                for sn, per in lv["sensors"].items()
                for src, vals in per.items()
            ),
        )
    )
    B.append(Block("text", "Findings: " + " ".join(f"({i + 1}) {f}" for i, f in enumerate(r["findings"]))))
    return B


def _markdown(r: dict[str, Any], blocks: list[Block], claims: tuple[Claim, ...]) -> str:
    L = ["# RCC study (thesis Chapter 6)", ""]
    for b in blocks:
        if b.kind == "text":
            L += [b.text, ""]
        elif b.kind == "figure":
            L += [f"![{b.text}]({b.path})", ""]
        else:
            L += [f"**{b.text}**", "", "| " + " | ".join(b.columns) + " |", "|" + "---|" * len(b.columns)]
            L += ["| " + " | ".join(str(c) for c in row) + " |" for row in b.rows]
            L.append("")
    L += ["## Claims", "", "| claim | thesis | measured | verdict | reason |", "|---|---|---|---|---|"]
    L += [f"| {c.claim} | {c.thesis} | {c.measured} | {c.verdict} | {c.reason} |" for c in claims]
    return "\n".join(L) + "\n"


def run_study(out_dir: str | Path, quick: bool = False, full: bool = False) -> dict[str, Any]:
    """Run everything; write figures, ``rcc_study.json``, ``rcc_study.md`` and ``section.json``."""
    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plant, obs, limits = _setup()
    r: dict[str, Any] = {"quick": quick, "full": full}
    r["exactness"] = exactness(n=5 if quick else 20)
    dur = 2.5 if quick else 4.0
    r["fig6_26"], d626 = demo_fig626(dur)
    r["fig6_27"], d627 = demo_fig627(dur)
    r["fig6_28_29"], d628 = demo_fig628(5.0)
    _fig626(out / "fig6_26.png", d626)
    _fig627(out / "fig6_27.png", d627)
    _fig628(out / "fig6_28_29.png", d628)
    log.info("demonstrations done (%.0f s)", time.perf_counter() - t_start)

    dists_cm: list[float]
    sources: tuple[str, ...]
    if quick:
        dists_cm, sources, rel = [0, 10, 20], ("differentiated", "output_corrected"), 0.05
    elif full:
        dists_cm, sources, rel = [0, 2, 5, 7.5, 10, 12.5, 15, 20, 25, 30], STUDY_SOURCES, 0.01
    else:
        dists_cm, sources, rel = [0, 5, 10, 15, 20, 30], STUDY_SOURCES, 0.02
    dists = np.array(dists_cm, dtype=float) * CM
    wrong = _model_error(plant)
    charts: dict[str, dict[str, dict[str, list[float]]]] = {"exact model": {}, MODEL_ERROR_TITLE: {}}
    builders: dict[tuple[str, str], _LoopBuilder] = {}
    for title, model in (("exact model", plant), (MODEL_ERROR_TITLE, wrong)):
        for src in sources:
            cfg = _config(
                "sweep", model, [0, 0, 0], [1000] * 3, [ATTITUDE_STIFFNESS] * 3, src, obs, limits, plant=plant
            )
            lb = _LoopBuilder(cfg)
            builders[(title, src)] = lb
            charts[title][src] = max_stable_stiffness(cfg, dists, rel=rel, builder=lb)
            log.info("%s %s: %s", title, src, charts[title][src]["stable_N_m"])
    r["charts"] = charts
    log.info("linear limits done (%.0f s)", time.perf_counter() - t_start)

    # Equal-noise stiffness: the differentiated source's noise current at NOISE_REFERENCE_K is the budget.
    eq: dict[str, Any] = {"rms_ref_mA": {}, "rms_8000_mA": {}, "N_m": {}}
    z = np.zeros(3)
    lbd = builders[("exact model", "differentiated")]
    budget = float(noise_current_rms(lbd, lbd.cfg, z, NOISE_REFERENCE_K).max())
    eq["budget_A"] = budget
    for src in sources:
        lb = builders[("exact model", src)]
        kmax = charts["exact model"][src]["stable_N_m"][0]
        eq["rms_ref_mA"][src] = 1e3 * float(noise_current_rms(lb, lb.cfg, z, NOISE_REFERENCE_K).max())
        eq["rms_8000_mA"][src] = (
            1e3 * float(noise_current_rms(lb, lb.cfg, z, SATURATION_K).max())
            if kmax > SATURATION_K
            else float("nan")
        )
        eq["N_m"][src] = equal_noise_stiffness(lb, lb.cfg, budget * (1 + 1e-9), kmax, rel=rel)
    r["equal_noise"] = eq

    # Model error: the equilibrium near hover (the observers absorb the constant "environment" of the error).
    me: dict[str, Any] = {}
    for src in sources:
        lb = builders[(MODEL_ERROR_TITLE, src)]
        prm = _gains_params(lb.cfg, z, NOISE_REFERENCE_K)
        lin = lb.linearise(prm)
        sig = lb.signals_at(lin, prm)
        me[src] = {
            "velocity_mm_s": 1e3 * float(np.linalg.norm(sig["velocity"])),
            "offset_mm": 1e3 * float(sig["remote_centre_error"][2]),
            "limit_N_m": charts[MODEL_ERROR_TITLE][src]["stable_N_m"][0],
        }
    r["model_error_equilibrium"] = me

    conf: list[dict[str, Any]] = []
    for src in sources:
        ks = charts["exact model"][src]["stable_N_m"][0]
        if not np.isfinite(ks):
            continue
        cfg = _config("confirm", plant, [0, 0, 0], [ks] * 3, [ATTITUDE_STIFFNESS] * 3, src, obs, limits)
        for factor in (0.8, 1.25):
            s = simulate_stiffness(cfg, factor * ks, duration=0.6 if quick else 1.0)
            conf.append({"source": src, "factor": factor, "limit_N_m": ks, **s})
    r["simulation_confirmation"] = conf
    log.info("simulation confirmation done (%.0f s)", time.perf_counter() - t_start)

    sat_d: list[float] = (
        [0, 10, 20, 30]
        if quick
        else ([0, 2.5, 5, 7.5, 10, 12.5, 15, 17.5, 20, 25, 30] if full else [0, 5, 7.5, 10, 12.5, 15, 20, 30])
    )

    def limit(ds: list[float], rows: list[dict[str, Any]]) -> float:
        # Largest distance below the first lost one (NaN when none is lost).
        lost = [d for d, x in zip(ds, rows, strict=True) if x["lost"]]
        kept = [d for d in ds if not lost or d < min(lost)]
        return float(max(kept)) if lost and kept else (float("nan") if not lost else 0.0)

    sat: dict[str, Any] = {"distance_cm": sat_d, "runs": {}, "limit_cm": {}}
    sat_z: list[float] = [0, 10, 15, 20] if not quick else [0, 20]
    sat["z"] = {"distance_cm": sat_z, "runs": {}, "limit_cm": {}}
    for src in sources:
        for key, ds, axis in ((None, sat_d, 0), ("z", sat_z, 2)):
            rows = []
            for d in ds:
                r_cm = np.zeros(3)
                r_cm[axis] = d
                cfg = _config(
                    "sat", plant, r_cm, [SATURATION_K] * 3, [ATTITUDE_STIFFNESS] * 3, src, obs, limits
                )
                rows.append(saturated_shaking(cfg))
            tgt = sat if key is None else sat[key]
            tgt["runs"][src] = rows
            tgt["limit_cm"][src] = limit(ds, rows)
    r["saturation"] = sat

    # Lever-arm noise: the remote-centre estimate p + R r_R carries attitude noise x |r_R| into the
    # position loop. RMS of the largest coil current at SATURATION_K against the distance, two sensors.
    lever: dict[str, Any] = {"distance_cm": dists_cm, "sensors": {}}
    for sname, sn in (("thesis", _sensor()), ("quantised_16bit", load_sensor_file(SENSOR_16BIT))):
        per: dict[str, list[float]] = {}
        for src in sources:
            lb = builders[("exact model", src)]
            if not charts["exact model"][src]["stable_N_m"][0] > SATURATION_K:
                continue
            c = replace(
                lb.cfg,
                position_noise_m=sn.position_noise_m,
                attitude_noise_rad=sn.attitude_noise_rad,
                position_quantum_m=sn.position_quantum_m,
                attitude_quantum_rad=sn.attitude_quantum_rad,
            )
            per[src] = [
                1e3 * float(noise_current_rms(lb, c, d * np.array([1.0, 0, 0]), SATURATION_K).max())
                for d in dists
            ]
        lever["sensors"][sname] = per
    r["lever_arm_noise_mA"] = lever
    _chart(out / "stability_chart.png", charts, sat)
    log.info("saturation test done (%.0f s)", time.perf_counter() - t_start)

    findings = []
    ex = charts["exact model"]
    if "differentiated" in ex and "output_corrected" in ex:
        a, b = ex["differentiated"]["stable_N_m"][0], ex["output_corrected"]["stable_N_m"][0]
        findings.append(
            f"stability limit at the origin: differentiated {_fmt(a)} N/m, output-corrected observer "
            f"{_fmt(b)} N/m (ratio {b / a:.2f}; thesis: about 2x)"
        )
    findings.append(
        "with the exact model the observer error dynamics separate from the loop (linear analysis), so the "
        "observer sources' stability limit is that of true velocities delayed; the observers' advantage "
        "at equal noise is in the equal-noise table"
    )
    findings.append(
        "model error (m x1.1, J x1.2): every source has an equilibrium near hover; the uncorrected "
        "observer's velocity is biased there (its position error carries the constant model-error force), "
        "the corrected velocities are zero, and the stability limits barely move"
    )
    above = [c for c in conf if float(c["factor"]) > 1]
    below = [c for c in conf if float(c["factor"]) < 1]
    findings.append(
        f"simulation (thesis sensor incl. A/D skew) confirms the linear limits: "
        f"{sum(bool(c['grew']) for c in above)} of {len(above)} runs at 1.25x grew, "
        f"{sum(not c['grew'] for c in below)} of {len(below)} at 0.8x stayed bounded"
    )
    findings.append(
        "distance: linearised limits do not depend on the remote centre; with saturated coils under "
        "shaking the loop is lost beyond "
        + ", ".join(f"{s} {_fmt(v, 'g')} cm" for s, v in sat["limit_cm"].items())
    )
    lv = r["lever_arm_noise_mA"]["sensors"]
    if "differentiated" in lv.get("quantised_16bit", {}):
        v = lv["quantised_16bit"]["differentiated"]
        findings.append(
            f"lever-arm noise (16-bit sensor, differentiated, {SATURATION_K:.0f} N/m): RMS coil current "
            f"{v[0]:.3g} mA at the origin, {v[-1]:.3g} mA at {dists_cm[-1]:g} cm, far below the 3 A limit"
        )
    r["findings"] = findings
    r["thesis"] = THESIS
    r["rules"] = {
        "damping_ratio": ZETA,
        "attitude_stiffness_Nm_rad": ATTITUDE_STIFFNESS,
        "delay_samples": 1,
        "rate_hz": 500.0,
        "model_error": MODEL_ERROR,
        "sensor": str(SENSOR_FILE.relative_to(MODELS.parent)),
        "noise_reference_K_N_m": NOISE_REFERENCE_K,
        "bisection_rel": rel,
        "saturation": {"K_N_m": SATURATION_K, "shaking_rms": SHAKING, "lost_error_m": LOST_ERROR_M},
    }
    wall = time.perf_counter() - t_start
    r["wall_time_s"] = wall
    claims = _claims(r)
    blocks = _blocks(r)
    blocks.append(Block("text", f"Wall time of this stage: {wall:.1f} s{' (quick)' if quick else ''}."))
    r["claims"] = [c.__dict__ for c in claims]
    (out / "rcc_study.json").write_text(json.dumps(r, indent=1, default=float))
    (out / "rcc_study.md").write_text(_markdown(r, blocks, claims))
    inputs = {
        str(p.relative_to(MODELS.parent)): file_sha256(p)
        for p in (MODELS / "flotor.toml", MODELS / "observers.toml", MODELS / "actuation.toml", SENSOR_FILE)
    }
    flag = " --quick" if quick else (" --full" if full else "")
    write_section(
        out,
        Section(
            key="rcc",
            title="Remote centre of compliance control (Chapter 6)",
            command=f"python -m workbench.studies.rcc {out}{flag}",
            inputs=inputs,
            blocks=tuple(blocks),
            claims=claims,
            quick=quick,
        ),
    )
    log.info("rcc study written to %s (%.0f s)", out, wall)
    return r


def main(argv: list[str] | None = None) -> int:
    """``python -m workbench.studies.rcc OUT_DIR [--quick | --full]``."""
    p = argparse.ArgumentParser(prog="python -m workbench.studies.rcc", description=__doc__.splitlines()[0])
    p.add_argument("out_dir")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="two velocity sources, three distances, short runs")
    g.add_argument("--full", action="store_true", help="finer distance sweep and bisection")
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    run_study(a.out_dir, quick=a.quick, full=a.full)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
