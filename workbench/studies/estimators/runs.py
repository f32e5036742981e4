"""The estimator study's inputs and runs: the configuration files, the sensor columns, the simulated logs
(one per scenario and sensor, same seeds for every estimator) and every estimator run offline on one log.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from workbench.core.model_files import ModelFileError, read_toml, require_keys
from workbench.core.resources import models_dir
from workbench.estimation.baselines import (
    kalman_filter,
    load_baseline_config,
    momentum_observer,
    numerical_differentiation,
)
from workbench.estimation.contact_band_observer import (
    design_contact_band,
    load_contact_band_config,
    run_contact_band,
)
from workbench.estimation.corrected_observers import run_corrected
from workbench.estimation.observer_config import EstimatorModel, gains_from_table, load_observer_config
from workbench.model.quaternion import batch_conjugate, batch_log, batch_multiply, batch_rotation_matrices
from workbench.model.rigid_body import load_flotor
from workbench.model.sensor import load_sensor_file
from workbench.simulation.simulate import load_scenario, simulate

log = logging.getLogger(__name__)

__all__ = [
    "CB",
    "IC",
    "IC_THESIS",
    "LARGE_ERROR_RAD",
    "MODELS",
    "ND",
    "ND_RAW",
    "SCENARIOS",
    "SCENARIO_NAMES",
    "SECOND_SENSOR_SCENARIOS",
    "SENSORS",
    "SENSOR_FILES",
    "SKIP_S",
    "TUNED_OC",
    "TUNED_OC_UNCORRECTED",
    "VELOCITY_ONLY_SCENARIOS",
    "load_context",
    "load_sensor_file",
    "raw_omega_body",
    "rms",
    "run_estimators",
]

MODELS = models_dir()

SCENARIOS = MODELS / "scenarios"

SENSORS = MODELS / "sensors"

#: The sensor columns: (label, file). The first is the project's sensor, used for everything.
SENSOR_FILES = (("thesis", SENSORS / "thesis.toml"), ("16-bit", SENSORS / "quantised_16bit.toml"))

SKIP_S = 0.1

#: Large initial observer attitude error of Fig 3.14 (rad), about (1, 1, 0)/sqrt(2).
LARGE_ERROR_RAD = math.radians(140.0)

#: Scenarios of the full study, and those re-run with the second sensor (the acceptance figures need them).
SCENARIO_NAMES = (
    "force_impulse_step",
    "torque_impulse_step",
    "torque_large_error",
    "hand_shaking",
    "constant",
    "rest",
)

SECOND_SENSOR_SCENARIOS = ("hand_shaking", "constant", "rest")

#: Estimators that give velocities only (run where velocities are scored: contact and rest).
VELOCITY_ONLY_SCENARIOS = ("hand_shaking", "rest")

TUNED_OC = "output-corrected, first observer tuned for the task"

TUNED_OC_UNCORRECTED = "uncorrected observer with the tuned gains"

IC = "input-corrected (5.2), designed second observer"

IC_THESIS = "input-corrected (5.2), second observer = thesis gains"

ND = "numerical differentiation (filtered)"

ND_RAW = "numerical differentiation (raw backward difference)"

CB = "contact-band observer (Kalman with the contact's band; not in the thesis)"


def rms(x: np.ndarray) -> float:
    """RMS per component of the rows of ``x`` (shape ``(N, k)``): ``sqrt(mean over rows of |x|^2 / k)``."""
    return float(np.sqrt(np.mean(np.sum(x**2, axis=1) / x.shape[1])))


def load_context(quick: bool) -> dict[str, Any]:
    """The study's inputs and simulated logs.

    Reads the observer gains, baselines, tuned gains and contact-band design of ``models/observers.toml``,
    the observers' body ``models/simulation_flotor.toml`` and the sensor columns of :data:`SENSOR_FILES`;
    checks that every scenario's ``[sensor]`` is the project's sensor; simulates every scenario with the
    first sensor and, unless ``quick``, :data:`SECOND_SENSOR_SCENARIOS` with the second.

    Returns
    -------
    dict
        ``cfg``, ``bcfg``, ``tuned``, ``contact_band``, ``contact_band_designs`` (per sensor label),
        ``flotor``, ``scenarios``, ``sensors``, ``main`` (the first sensor's label), ``labels``, ``logs``
        (label -> scenario name -> signals) and ``quick``.

    Raises
    ------
    ModelFileError
        A scenario's sensor is not the project's sensor, or a model file is malformed.
    """
    cfg = load_observer_config(MODELS / "observers.toml")
    bcfg = load_baseline_config(MODELS / "observers.toml")
    doc = read_toml(MODELS / "observers.toml")
    study = doc.get("study", {})
    require_keys(study, path=MODELS / "observers.toml", name="study", required=("tuned_output_corrected",))
    tuned = gains_from_table(
        study["tuned_output_corrected"], MODELS / "observers.toml", "study.tuned_output_corrected"
    )
    flotor = load_flotor(MODELS / "simulation_flotor.toml")
    sensors = {label: load_sensor_file(path) for label, path in SENSOR_FILES}
    contact_band = load_contact_band_config(MODELS / "observers.toml")
    main_label = SENSOR_FILES[0][0]
    scns = {}
    for n in SCENARIO_NAMES:
        path = SCENARIOS / f"estimator_{n}.toml"
        scn = load_scenario(path)
        if scn.sensor != sensors[main_label]:
            raise ModelFileError(
                f"{path}: [sensor] must equal the project's sensor {SENSOR_FILES[0][1]} "
                f"({sensors[main_label]}), got {scn.sensor}"
            )
        scns[n] = scn
    labels = [main_label] if quick else [label for label, _ in SENSOR_FILES]
    logs: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    for label in labels:
        names = SCENARIO_NAMES if label == main_label else SECOND_SENSOR_SCENARIOS
        logs[label] = {}
        for n in names:
            log.info("simulating %s with the %s sensor", scns[n].name, label)
            logs[label][n] = simulate(replace(scns[n], sensor=sensors[label])).signals
    return {
        "cfg": cfg,
        "bcfg": bcfg,
        "tuned": tuned,
        "contact_band": contact_band,
        "contact_band_designs": {lb: design_contact_band(flotor, contact_band, sensors[lb]) for lb in labels},
        "flotor": flotor,
        "scenarios": scns,
        "sensors": sensors,
        "main": main_label,
        "labels": labels,
        "logs": logs,
        "quick": quick,
    }


def run_estimators(ctx: dict[str, Any], label: str, name: str) -> dict[str, dict[str, np.ndarray]]:
    """Every estimator on one log: wrench_est (N, 6) and, where provided, velocity / omega_body."""
    s = ctx["logs"][label][name]
    sensor = ctx["sensors"][label]
    model = EstimatorModel(ctx["flotor"], ctx["cfg"])
    g = ctx["cfg"].gains
    c = run_corrected(s, model)
    nd = numerical_differentiation(s, ctx["flotor"], ctx["bcfg"])
    out: dict[str, dict[str, np.ndarray]] = {
        "observer": {"wrench_est": c["wrench_est"], "velocity": c["velocity"], "omega_body": c["omega_body"]},
    }
    if not ctx["quick"]:
        c_zoh = run_corrected(s, model.with_config(measurement_hold="zoh"))
        out["observer (zoh measurement)"] = {
            "wrench_est": c_zoh["wrench_est"],
            "velocity": c_zoh["velocity"],
            "omega_body": c_zoh["omega_body"],
        }
    if name in VELOCITY_ONLY_SCENARIOS:
        c_thesis2 = run_corrected(s, model.with_config(second_gains=g))
        c_tuned = run_corrected(s, model.with_config(gains=ctx["tuned"]))
        out["output-corrected (5.92/5.93)"] = {
            "velocity": c["velocity_output_corrected"],
            "omega_body": c["omega_body_output_corrected"],
        }
        out[TUNED_OC] = {
            "velocity": c_tuned["velocity_output_corrected"],
            "omega_body": c_tuned["omega_body_output_corrected"],
        }
        out[TUNED_OC_UNCORRECTED] = {"velocity": c_tuned["velocity"], "omega_body": c_tuned["omega_body"]}
        out[IC] = {"velocity": c["velocity_input_corrected"], "omega_body": c["omega_body_input_corrected"]}
        out[IC_THESIS] = {
            "velocity": c_thesis2["velocity_input_corrected"],
            "omega_body": c_thesis2["omega_body_input_corrected"],
        }
    cb = run_contact_band(s, ctx["contact_band_designs"][label])
    out[CB] = {"wrench_est": cb["wrench_est"], "velocity": cb["velocity"], "omega_body": cb["omega_body"]}
    out[ND] = nd
    if name in VELOCITY_ONLY_SCENARIOS:
        out[ND_RAW] = {"velocity": nd["velocity_raw"], "omega_body": raw_omega_body(s)}
    out["momentum observer (differentiated v)"] = momentum_observer(
        s, ctx["flotor"], ctx["bcfg"], "differentiated"
    )
    out["momentum observer (true v, upper bound)"] = momentum_observer(s, ctx["flotor"], ctx["bcfg"], "true")
    if not ctx["quick"]:
        out["Kalman (random-walk wrench)"] = kalman_filter(
            s, ctx["flotor"], ctx["bcfg"], sensor.position_noise_m, sensor.attitude_noise_rad
        )
    out["_corrected"] = c
    return out


def raw_omega_body(s: Mapping[str, np.ndarray]) -> np.ndarray:
    """Body angular velocity (rad/s) by raw backward difference of the measured attitude at 500 Hz (zero
    in the first row)."""
    Q = np.asarray(s["attitude_measured"], dtype=float)
    w = np.zeros((Q.shape[0], 3))
    w_I = batch_log(batch_multiply(Q[1:], batch_conjugate(Q[:-1]))) * 500.0
    w[1:] = np.einsum("kji,kj->ki", batch_rotation_matrices(Q[1:]), w_I)
    return w
