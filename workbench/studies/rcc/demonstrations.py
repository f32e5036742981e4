"""The three demonstrations of Chapter 6 flown in simulation: the remote centre at [5,0,0] cm (Fig 6.26)
and the rotators about [0,0,1] cm (Fig 6.27) and [0,0,5] cm (Figs 6.28, 6.29).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from workbench.control import rcc_controller
from workbench.model.environment import HandShaking, StepWrench
from workbench.model.quaternion import rotation_matrix
from workbench.simulation.simulate import Scenario, Simulator
from workbench.studies.rcc.settings import THESIS, study_config, study_sensor, study_setup

__all__ = [
    "DEMO_CENTRES_CM",
    "DEMO_POSITION_STIFFNESS_N_M",
    "demo_fig626",
    "demo_fig627",
    "demo_fig628",
]

#: Remote centres of the three demonstrations (cm, body frame): Fig 6.26, the rotators of Figs 6.27 and
#: 6.28/6.29.
DEMO_CENTRES_CM = {"fig6_26": (5.0, 0.0, 0.0), "fig6_27": (0.0, 0.0, 1.0), "fig6_28": (0.0, 0.0, 5.0)}

#: Isotropic position stiffness of the three demonstrations, N/m.
DEMO_POSITION_STIFFNESS_N_M = 4000.0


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
        sensor=study_sensor(),
        environment=environment,
    )
    return Simulator(scn).run()


def demo_fig626(duration: float = 4.0) -> tuple[dict[str, Any], Any]:
    """Remote centre at [5,0,0] cm, stiff position (4000 N/m), compliant orientation, light shaking."""
    plant, obs, limits = study_setup()
    cfg = study_config(
        "fig6_26",
        plant,
        DEMO_CENTRES_CM["fig6_26"],
        [DEMO_POSITION_STIFFNESS_N_M] * 3,
        [0.05] * 3,
        "output_corrected",
        obs,
        limits,
    )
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
    plant, obs, limits = study_setup()
    k = 0.05
    cfg = study_config(
        "fig6_27",
        plant,
        DEMO_CENTRES_CM["fig6_27"],
        [DEMO_POSITION_STIFFNESS_N_M] * 3,
        [40 * k, k, 40 * k],
        "output_corrected",
        obs,
        limits,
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
    plant, obs, limits = study_setup()
    k = 0.05
    cfg = study_config(
        "fig6_28",
        plant,
        DEMO_CENTRES_CM["fig6_28"],
        [DEMO_POSITION_STIFFNESS_N_M] * 3,
        [40 * k, k, 40 * k],
        "output_corrected",
        obs,
        limits,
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
