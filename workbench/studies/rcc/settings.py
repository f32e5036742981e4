"""The RCC study's rules and set-up: the thesis's figures compared against, the sweep's damping and
attitude stiffness, the equal-noise and saturated-shaking settings, the model error, the sensor, and the
plant, observers and coil limits every configuration of the study is built from.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from workbench.control import VELOCITY_SOURCES, RCCConfig, RCCGains, WrenchLimits
from workbench.core.resources import models_dir
from workbench.core.units import CM
from workbench.estimation.observers import load_observer_config
from workbench.model.actuation import load_actuation
from workbench.model.rigid_body import FlotorParams, load_flotor
from workbench.model.sensor import load_sensor_file
from workbench.simulation.simulate import SensorModel

__all__ = [
    "ATTITUDE_STIFFNESS",
    "LOST_ERROR_M",
    "MODELS",
    "MODEL_ERROR",
    "MODEL_ERROR_TITLE",
    "NOISE_REFERENCE_K",
    "OBSERVER_NAMES",
    "SATURATION_K",
    "SENSOR_16BIT",
    "SENSOR_FILE",
    "SHAKING",
    "STUDY_SOURCES",
    "THESIS",
    "ZETA",
    "model_error_flotor",
    "study_config",
    "study_sensor",
    "study_setup",
]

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

MODEL_ERROR_TITLE = f"model error (m x{MODEL_ERROR['mass']}, J x{MODEL_ERROR['inertia_com']})"


def study_sensor() -> SensorModel:
    """The project's sensor model (:data:`SENSOR_FILE`, ``models/sensors/thesis.toml``)."""
    return load_sensor_file(SENSOR_FILE)


def study_setup() -> tuple[FlotorParams, Any, WrenchLimits]:
    """The plant (``models/flotor.toml``), the observer configuration (``models/observers.toml``) and the
    wrench limits with the coil model (``models/actuation.toml``) that every configuration of the study
    uses."""
    plant = load_flotor(MODELS / "flotor.toml")
    obs = load_observer_config(MODELS / "observers.toml")
    limits = WrenchLimits(actuation=load_actuation(MODELS / "actuation.toml"))
    return plant, obs, limits


def study_config(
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
    """An RCC configuration of the study.

    Parameters
    ----------
    name : str
    model : FlotorParams
        The controller's (and observers') model of the body.
    r_cm : array-like, shape (3,)
        Remote centre, cm (body frame).
    k_pos, k_att : array-like, shape (3,)
        Position (N/m) and attitude (N m/rad) stiffness; damping ratio :data:`ZETA` on every mode.
    source : str
        Velocity source (one of :data:`workbench.control.VELOCITY_SOURCES`).
    obs, limits
        Observer configuration and wrench limits (from :func:`study_setup`).
    plant : FlotorParams, optional
        The true plant when it differs from ``model``.

    The noise and quantisation of the linear analysis are those of :func:`study_sensor`.
    """
    gains = RCCGains.from_stiffness(model, k_pos, k_att, ZETA, ZETA)
    sn = study_sensor()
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


def model_error_flotor(
    plant: FlotorParams, mass: float = MODEL_ERROR["mass"], inertia: float = MODEL_ERROR["inertia_com"]
) -> FlotorParams:
    """The controller's wrong model: mass and inertia about the centre of mass scaled, same centre of mass."""
    m = plant.mass * mass
    cx = np.cross(np.eye(3), plant.com)
    J_o = plant.inertia_com * inertia - m * cx @ cx
    return FlotorParams.create(m, plant.com, J_o, name=f"{plant.name} (m x{mass}, J_c x{inertia})")
