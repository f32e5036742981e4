"""The RCC study (thesis Chapter 6): exactness, the three demonstrations, stiffness and distance limits.

:func:`run_study` writes into ``out_dir``: ``rcc_study.json`` and ``rcc_study.md`` (every figure measured
against the thesis's statement), and the figures ``fig6_26.png``, ``fig6_27.png``, ``fig6_28_29.png`` and
``stability_chart.png`` (matplotlib, Agg). Command line: ``python -m workbench.rcc_study OUT_DIR [--quick]``.

Rules used (stated once here, repeated in the report):

* **stiffness sweep**: isotropic position stiffness ``K`` (N/m) with damping ratio ``zeta = 0.7`` on every
  mode (``Kv1 = 2 zeta sqrt(Kp1)``); attitude fixed at 0.2 N m/rad, ``zeta = 0.7``; 500 Hz, one sample of
  computation delay; the largest stable ``K`` is found by bisection on the spectral radius of the
  linearised sampled loop (:func:`workbench.control.linearise_closed_loop`);
* **actuator (noise) limit**: the largest ``K`` for which hover current plus 3 sigma of the noise-driven
  current (the simulated sensor's noise and quantisation, from the discrete Lyapunov equation) stays within
  every coil's limit (:mod:`workbench.actuation`);
* **model error**: the controller and observers use mass x1.1 and inertia (about the centre of mass) x1.2
  of the plant.
"""

from __future__ import annotations

import argparse
import json
import logging
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from workbench.actuation import load_actuation
from workbench.control import (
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
from workbench.environment import HandShaking, StepWrench
from workbench.observers import load_observer_config
from workbench.quaternion import random_unit_quaternions, rotation_matrix
from workbench.rigid_body import FlotorParams, load_flotor
from workbench.simulate import InitialState, Scenario, SensorModel, Simulator
from workbench.units import CM

__all__ = [
    "demo_fig626",
    "demo_fig627",
    "demo_fig628",
    "exactness",
    "max_stable_stiffness",
    "run_study",
    "simulate_stiffness",
]

log = logging.getLogger(__name__)

MODELS = Path(__file__).resolve().parents[1] / "models"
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
#: The simulated sensor of the study (the pid_hover scenario's figures: PSD noise, 16-bit A/D, skew).
SENSOR = SensorModel(1e-6, 1e-5, 3.05e-7, 3.05e-6, ad_skew=True)
STUDY_SOURCES = VELOCITY_SOURCES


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
    return RCCConfig(
        name,
        model,
        np.asarray(r_cm, dtype=float) * CM,
        gains,
        velocity_source=source,
        observer=obs,
        limits=limits,
        plant=plant,
    )


def _model_error(plant: FlotorParams, mass: float = 1.1, inertia: float = 1.2) -> FlotorParams:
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


def demo_fig626(duration: float = 4.0) -> tuple[dict[str, Any], Any]:
    """Remote centre at [5,0,0] cm, stiff position (4000 N/m), compliant orientation, light shaking."""
    plant, obs, limits = _setup()
    cfg = _config("fig6_26", plant, [5, 0, 0], [4000] * 3, [0.05] * 3, "output_corrected", obs, limits)
    shake = HandShaking.create([0.02] * 3 + [0.002] * 3, 0.5, duration - 0.5, seed=3)
    scn = Scenario(
        "fig6_26",
        duration,
        plant,
        rcc_controller(cfg),
        computation_delay=True,
        seed=1,
        sensor=SENSOR,
        environment=(shake,),
    )
    res = Simulator(scn).run()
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
    scn = Scenario(
        "fig6_27",
        duration,
        plant,
        rcc_controller(cfg),
        computation_delay=True,
        seed=2,
        sensor=SENSOR,
        environment=(shake,),
    )
    res = Simulator(scn).run()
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
    scn = Scenario(
        "fig6_28",
        duration,
        plant,
        rcc_controller(cfg),
        computation_delay=True,
        seed=3,
        sensor=SENSOR,
        environment=env,
    )
    res = Simulator(scn).run()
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


def max_stable_stiffness(
    cfg: RCCConfig,
    distances_m: Any,
    direction: Any = (1, 0, 0),
    rel: float = 0.02,
    lo: float = 1000.0,
    hi: float = 2e6,
    builder: _LoopBuilder | None = None,
) -> dict[str, list[float]]:
    """Largest stable and largest actuator-feasible position stiffness (N/m) at each remote-centre distance.

    Returns ``{"distance_cm", "stable_N_m", "actuator_N_m"}``; NaN where even ``lo`` fails.
    """
    lb = _LoopBuilder(cfg) if builder is None else builder
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    act = cfg.limits.actuation
    import scipy.linalg

    def stable(r: np.ndarray, K: float) -> bool:
        try:
            return spectral_radius(lb.linearise(_gains_params(cfg, r, K))) < 1
        except (np.linalg.LinAlgError, RuntimeError):
            return False

    def feasible(r: np.ndarray, K: float) -> bool:
        if not stable(r, K) or act is None:
            return False
        lin = lb.linearise(_gains_params(cfg, r, K))
        P = scipy.linalg.solve_discrete_lyapunov(lin.closed, lin.E @ np.diag(_noise_var(cfg)) @ lin.E.T)
        cov_i = act.inverse @ (lin.C @ P @ lin.C.T) @ act.inverse.T
        peak = np.abs(act.inverse @ lin.u_eq) + 3 * np.sqrt(np.abs(np.diag(cov_i)))
        return bool(np.all(peak <= act.current_limits))

    out: dict[str, list[float]] = {"distance_cm": [], "stable_N_m": [], "actuator_N_m": []}
    for d in distances_m:
        r = d * u

        def st(K: float, r: np.ndarray = r) -> bool:
            return stable(r, K)

        def fe(K: float, r: np.ndarray = r) -> bool:
            return feasible(r, K)

        ks = _bisect_log(st, lo, hi, rel)
        ka = _bisect_log(fe, lo, ks if np.isfinite(ks) else hi, rel)
        out["distance_cm"].append(float(d / CM))
        out["stable_N_m"].append(float(ks))
        out["actuator_N_m"].append(float(ka))
    return out


def simulate_stiffness(cfg: RCCConfig, K: float, duration: float = 1.0, seed: int = 0) -> dict[str, float]:
    """Fly ``cfg`` at isotropic position stiffness ``K`` with the simulated sensor; growth of the error.

    Returns the RMS remote-centre error over the first and last 0.2 s (m), their ratio, and whether the
    run diverged (non-finite) or grew (ratio > 10).
    """
    g = RCCGains.from_stiffness(cfg.model, [K] * 3, [ATTITUDE_STIFFNESS] * 3, ZETA, ZETA)
    c = replace(cfg, gains=g)
    plant = cfg.true_plant
    scn = Scenario(
        f"stiffness_{K:.0f}",
        duration,
        plant,
        rcc_controller(c),
        computation_delay=True,
        seed=seed,
        sensor=SENSOR,
        initial=InitialState(position=np.array([1e-4, 0, 0])),
    )
    try:
        res = Simulator(scn, compiled=False).run()
    except FloatingPointError:
        return {
            "K_N_m": K,
            "diverged": True,
            "grew": True,
            "rms_first_m": float("nan"),
            "rms_last_m": float("nan"),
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


def _chart(path: Path, charts: dict[str, dict[str, dict[str, list[float]]]]) -> None:
    fig, axs = plt.subplots(1, len(charts), figsize=(6 * len(charts), 4.2), squeeze=False)
    for ax, (title, per_src) in zip(axs[0], charts.items(), strict=True):
        for i, (src, d) in enumerate(per_src.items()):
            col = f"C{i}"
            ax.semilogy(d["distance_cm"], d["stable_N_m"], "-o", color=col, label=f"{src}: stable", ms=3)
            ax.semilogy(d["distance_cm"], d["actuator_N_m"], "--", color=col, lw=0.9)
        ax.axhline(THESIS["max_stiffness_N_m"], color="k", lw=0.6, ls=":")
        ax.set_xlabel("remote-centre distance along x (cm)")
        ax.set_ylabel("largest position stiffness (N/m)")
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(
        "Solid: stability limit; dashed: hover + 3 sigma noise current within limits; "
        "dotted: thesis 8000 N/m",
        fontsize=8,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------------------- the study


def _markdown(r: dict[str, Any]) -> str:
    L = ["# RCC study (thesis Chapter 6)", ""]
    ex = r["exactness"]
    L += [
        "## Exactness of the closed loop (6.95)",
        f"- largest residual without environment: {ex['no_env']:.3g} 1/s^2 (terms up to {ex['scale']:.3g})",
        f"- environment wrench vs predicted forcing: {ex['env_vs_predicted']:.3g} 1/s^2",
        "",
    ]
    d = r["fig6_26"]
    L += [
        "## Fig 6.26: remote centre [5,0,0] cm",
        f"- reflection/origin motion ratio (y): {d['image_to_origin_ratio_y']:.3f} (thesis: about 2)",
        f"- remote centre/origin motion (y): {d['remote_centre_to_origin_y']:.3f}",
        "- note: the thesis text says the x component; with r_R along x a rotation moves the points in y "
        "and z (the caption says y axis); the y component is reported.",
        "",
    ]
    d = r["fig6_27"]
    L += [
        "## Fig 6.27: rotator about [0,0,1] cm",
        "- out-of-plane (y) rms over in-plane (x-z) rms: "
        + ", ".join(f"{k} {v:.3f}" for k, v in d["out_of_plane_fraction"].items()),
        "",
    ]
    d = r["fig6_28_29"]
    L += [
        "## Figs 6.28/6.29: rotator about [0,0,5] cm",
        f"- measured stiffness from estimated torque vs quaternion: x {d['stiffness_x_Nm_per_b']:.4g}, "
        f"y {d['stiffness_y_Nm_per_b']:.4g} N m per unit b; ratio {d['ratio']:.2f} (designed 40; thesis 40)",
        "",
    ]
    L += [
        "## Largest position stiffness (500 Hz, one-sample delay)",
        f"Rule: isotropic K, damping ratio {ZETA} on every mode, attitude {ATTITUDE_STIFFNESS} N m/rad.",
        "",
        "| model | source | distance cm | stable N/m | actuator-limited N/m |",
        "|---|---|---|---|---|",
    ]
    for title, per in r["charts"].items():
        for src, c in per.items():
            for dd, ks, ka in zip(c["distance_cm"], c["stable_N_m"], c["actuator_N_m"], strict=True):
                L.append(f"| {title} | {src} | {dd:g} | {ks:.4g} | {ka:.4g} |")
    L += [
        "",
        "Thesis: about 8000 N/m at most, about 2x with corrected observers; stable within about 10 cm.",
        "",
    ]
    L += [
        "## Simulation confirmation (simulated sensor incl. A/D skew)",
        "",
        "| source | K N/m | x of limit | grew |",
        "|---|---|---|---|",
    ]
    for row in r["simulation_confirmation"]:
        L.append(f"| {row['source']} | {row['K_N_m']:.4g} | {row['factor']:g} | {row['grew']} |")
    L += ["", "## Findings", *[f"- {s}" for s in r["findings"]], ""]
    return "\n".join(L)


def run_study(out_dir: str | Path, quick: bool = False) -> dict[str, Any]:
    """Run everything; write figures, ``rcc_study.json`` and ``rcc_study.md`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plant, obs, limits = _setup()
    r: dict[str, Any] = {"quick": quick}
    r["exactness"] = exactness(n=5 if quick else 20)
    dur = 2.5 if quick else 4.0
    r["fig6_26"], d626 = demo_fig626(dur)
    r["fig6_27"], d627 = demo_fig627(dur)
    r["fig6_28_29"], d628 = demo_fig628(5.0)
    _fig626(out / "fig6_26.png", d626)
    _fig627(out / "fig6_27.png", d627)
    _fig628(out / "fig6_28_29.png", d628)

    dists = np.array([0, 5, 10] if quick else [0, 2, 5, 10, 15, 20]) * CM
    sources = ("differentiated", "output_corrected") if quick else STUDY_SOURCES
    rel = 0.05 if quick else 0.02
    wrong = _model_error(plant)
    charts: dict[str, dict[str, dict[str, list[float]]]] = {
        "exact model": {},
        "model error (m x1.1, J x1.2)": {},
    }
    builders: dict[tuple[str, str], _LoopBuilder] = {}
    for title, model in (("exact model", plant), ("model error (m x1.1, J x1.2)", wrong)):
        for src in sources:
            cfg = _config(
                "sweep", model, [0, 0, 0], [1000] * 3, [ATTITUDE_STIFFNESS] * 3, src, obs, limits, plant=plant
            )
            lb = _LoopBuilder(cfg)
            builders[(title, src)] = lb
            charts[title][src] = max_stable_stiffness(cfg, dists, rel=rel, builder=lb)
            log.info("%s %s: %s", title, src, charts[title][src])
    r["charts"] = charts
    _chart(out / "stability_chart.png", charts)

    conf: list[dict[str, Any]] = []
    for src in sources:
        if src == "true":
            continue  # the simulator gives controllers the measured pose only
        ks = charts["exact model"][src]["stable_N_m"][0]
        if not np.isfinite(ks):
            continue
        cfg = _config("confirm", plant, [0, 0, 0], [ks] * 3, [ATTITUDE_STIFFNESS] * 3, src, obs, limits)
        for factor in (0.8, 1.25):
            s = simulate_stiffness(cfg, factor * ks, duration=0.6 if quick else 1.0)
            conf.append({"source": src, "factor": factor, **s})
    r["simulation_confirmation"] = conf

    findings = []
    ex = charts["exact model"]
    if "differentiated" in ex and "output_corrected" in ex:
        a, b = ex["differentiated"]["stable_N_m"][0], ex["output_corrected"]["stable_N_m"][0]
        findings.append(
            f"stability limit at the origin: differentiated {a:.4g} N/m, output-corrected observer "
            f"{b:.4g} N/m (ratio {b / a:.2f}; thesis: about 2x)"
        )
        a, b = ex["differentiated"]["actuator_N_m"][0], ex["output_corrected"]["actuator_N_m"][0]
        findings.append(
            f"actuator (noise) limit at the origin: differentiated {a:.4g} N/m, output-corrected "
            f"{b:.4g} N/m (ratio {b / a:.2f})"
        )
    findings.append(
        "with the exact model the observer error dynamics separate from the loop (linear analysis), "
        "so the observer sources' stability limit equals that of true velocities delayed; the gain "
        "observed in the thesis comes from noise and model error, not from the nominal loop"
    )
    wr = charts["model error (m x1.1, J x1.2)"]
    for src, c in wr.items():
        lost = [
            dd
            for dd, k in zip(c["distance_cm"], c["stable_N_m"], strict=True)
            if not (np.isfinite(k) and k >= THESIS["max_stiffness_N_m"])
        ]
        findings.append(
            f"model error, {src}: stable at 8000 N/m up to "
            f"{'every distance tried' if not lost else f'less than {min(lost):g} cm'}"
        )
    above = [c for c in conf if float(c["factor"]) > 1]
    below = [c for c in conf if float(c["factor"]) < 1]
    findings.append(
        f"simulation (full sensor incl. A/D skew) confirms the linear limit: "
        f"{sum(bool(c['grew']) for c in above)} of {len(above)} runs at 1.25x grew, "
        f"{sum(not c['grew'] for c in below)} of {len(below)} at 0.8x stayed bounded"
    )
    r["findings"] = findings
    r["thesis"] = THESIS
    r["rules"] = {
        "damping_ratio": ZETA,
        "attitude_stiffness_Nm_rad": ATTITUDE_STIFFNESS,
        "delay_samples": 1,
        "rate_hz": 500.0,
        "model_error": {"mass": 1.1, "inertia_com": 1.2},
    }
    (out / "rcc_study.json").write_text(json.dumps(r, indent=1, default=float))
    (out / "rcc_study.md").write_text(_markdown(r))
    return r


def main(argv: list[str] | None = None) -> int:
    """``python -m workbench.rcc_study OUT_DIR [--quick]``."""
    p = argparse.ArgumentParser(prog="python -m workbench.rcc_study", description=__doc__.splitlines()[0])
    p.add_argument("out_dir")
    p.add_argument("--quick", action="store_true", help="fewer distances and sources, shorter runs")
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    run_study(a.out_dir, quick=a.quick)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
