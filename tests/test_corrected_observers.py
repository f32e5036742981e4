"""Corrected velocity observers (5.92), (5.93) and the input-corrected second observer (5.2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from workbench.estimation.corrected_observers import (
    build_corrected_update,
    output_corrected_omega,
    output_corrected_velocity,
    run_corrected,
    velocity_error_transfers,
)
from workbench.estimation.observers import EstimatorModel, load_observer_config
from workbench.model.rigid_body import load_flotor

G = np.array([0.0, 0.0, -9.81])


@pytest.fixture
def model(models_dir: Path) -> EstimatorModel:
    return EstimatorModel(
        load_flotor(models_dir / "simulation_flotor.toml"),
        load_observer_config(models_dir / "observers.toml"),
    )


def test_constant_wrench_corrections_remove_the_bias(model: EstimatorModel) -> None:
    n = 1500
    f_env, t_env = np.array([1.0, -0.5, 2.0]), np.array([0.02, -0.01, 0.015])
    log = {
        "position_measured": np.zeros((n, 3)),
        "attitude_measured": np.tile([1.0, 0, 0, 0], (n, 1)),
        "wrench_applied": np.tile(np.r_[-f_env - model.flotor.mass * G, -t_env], (n, 1)),
    }
    r = run_corrected(log, model)
    g = model.config.gains
    # (3.27) and (3.30): the uncorrected observers are biased by kv f0/(m kp) and (2 kv/kp) tau0
    np.testing.assert_allclose(
        -r["velocity"][-1], g.kv_force * f_env / (model.flotor.mass * g.kp_force), rtol=1e-6
    )
    np.testing.assert_allclose(-r["omega_body"][-1], 2 * g.kv_torque / g.kp_torque * t_env, rtol=1e-6)
    for key in (
        "velocity_output_corrected",
        "velocity_input_corrected",
        "omega_body_output_corrected",
        "omega_body_input_corrected",
    ):
        assert np.abs(r[key][-1]).max() < 1e-3 * np.abs(r["velocity"][-1]).max(), key


def test_transfer_functions_dc_and_ordering() -> None:
    tf = velocity_error_transfers(0.5, 25000.0, 200.0)
    assert float(np.real(tf["uncorrected"](0))) == pytest.approx(200.0 / (0.5 * 25000.0), rel=1e-9)
    assert abs(tf["output_corrected"](0)) < 1e-12
    assert abs(tf["input_corrected"](0)) < 1e-12
    w = 2j * np.pi * 4  # the hand-shaking band
    assert abs(tf["output_corrected"](w)) < abs(tf["input_corrected"](w)) < abs(tf["uncorrected"](w))


def test_symbolic_corrections() -> None:
    f = output_corrected_velocity(0.5, 200.0)
    assert np.array(f([0.1, 0, 0], [1e-4, 0, 0])).ravel()[0] == pytest.approx(0.1 + 400 * 1e-4)
    J = np.diag([1e-3, 2e-3, 3e-3])
    g = output_corrected_omega(J, 0.45)
    out = np.array(g([0, 0, 0], [-0.9, 0.1, 0, 0], [1.0, 0, 0, 0])).ravel()  # e0 < 0: sgn = -1
    assert out[0] == pytest.approx(-0.45 * 0.1 / 1e-3)


def test_update_interface(model: EstimatorModel) -> None:
    f = build_corrected_update(model)
    assert f.name_in() == ["state", "position", "attitude", "wrench"]
    assert "velocity_input_corrected" in f.name_out() and "omega_body_output_corrected" in f.name_out()
