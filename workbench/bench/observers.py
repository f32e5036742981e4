"""Benchmarks of the estimators (for ``make bench``): build and per-update times of the 500 Hz Functions."""

from __future__ import annotations

import time

import numpy as np

from workbench.core.resources import models_dir
from workbench.estimation.contact_band_observer import (
    build_contact_band_update,
    contact_band_state,
    design_contact_band,
    load_contact_band_config,
)
from workbench.estimation.corrected_observers import build_corrected_update
from workbench.estimation.observers import (
    EstimatorModel,
    build_estimator_update,
    initial_state,
    load_observer_config,
)
from workbench.model.rigid_body import load_flotor
from workbench.model.sensor import load_sensor_file

__all__ = ["bench"]

MODELS = models_dir()


def bench() -> list[tuple[str, float, str]]:
    """(name, value, unit): Function build times and the offline per-sample cost over a 10 000-sample log."""
    model = EstimatorModel(
        load_flotor(MODELS / "simulation_flotor.toml"), load_observer_config(MODELS / "observers.toml")
    )
    t0 = time.perf_counter()
    f = build_estimator_update(model)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    fc = build_corrected_update(model)
    t_build_c = time.perf_counter() - t0
    n = 10_000
    rng = np.random.default_rng(0)
    P = 1e-6 * rng.standard_normal((3, n))
    Q = np.tile([[1.0], [0.0], [0.0], [0.0]], (1, n))
    W = np.tile(np.r_[0, 0, model.flotor.mass * 9.81, 0, 0, 0][:, None], (1, n))
    x0 = initial_state(model, np.zeros(3), [1.0, 0, 0, 0])
    run = f.mapaccum("bench", n)
    t0 = time.perf_counter()
    run(x0, P, Q, W)
    t_run = (time.perf_counter() - t0) / n
    runc = fc.mapaccum("bench_c", n)
    t0 = time.perf_counter()
    runc(np.r_[x0, x0], P, Q, W)
    t_runc = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for _ in range(200):
        f(x0, P[:, 0], Q[:, 0], W[:, 0])
    t_call = (time.perf_counter() - t0) / 200
    t0 = time.perf_counter()
    design = design_contact_band(
        model.flotor,
        load_contact_band_config(MODELS / "observers.toml"),
        load_sensor_file(MODELS / "sensors" / "thesis.toml"),
    )
    fb = build_contact_band_update(design)
    t_build_b = time.perf_counter() - t0
    runb = fb.mapaccum("bench_b", n)
    t0 = time.perf_counter()
    runb(contact_band_state(design, np.zeros(3), [1.0, 0, 0, 0]), P, Q, W)
    t_runb = (time.perf_counter() - t0) / n
    return [
        ("observers.build_estimator_update", t_build, "s"),
        ("observers.build_corrected_update", t_build_c, "s"),
        ("observers.estimator_update_per_sample_mapaccum", t_run * 1e6, "us"),
        ("observers.corrected_update_per_sample_mapaccum", t_runc * 1e6, "us"),
        ("observers.estimator_update_single_call", t_call * 1e6, "us"),
        ("observers.contact_band_design_and_build", t_build_b, "s"),
        ("observers.contact_band_update_per_sample_mapaccum", t_runb * 1e6, "us"),
        ("observers.contact_band_vs_estimator_update_per_sample", t_runb / t_run, "ratio"),
    ]
