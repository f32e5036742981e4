"""Baselines: numerical differentiation, generalized-momentum observer, Kalman filters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from workbench.core.tolerances import ESTIMATE_STEADY_STATE_REL
from workbench.estimation.baselines import (
    BaselineConfig,
    kalman_filter,
    load_baseline_config,
    momentum_observer,
    numerical_differentiation,
)
from workbench.model.rigid_body import FlotorParams, load_flotor

G = np.array([0.0, 0.0, -9.81])


@pytest.fixture
def flotor(models_dir: Path) -> FlotorParams:
    return load_flotor(models_dir / "simulation_flotor.toml")


def _rest(flotor: FlotorParams, n: int, rng: np.random.Generator | None = None) -> dict[str, np.ndarray]:
    f_env, t_env = np.array([1.0, -0.5, 2.0]), np.array([0.02, -0.01, 0.015])
    P = np.zeros((n, 3))
    Q = np.tile([1.0, 0, 0, 0], (n, 1))
    if rng is not None:
        P = P + 1e-6 * rng.standard_normal((n, 3))
    return {
        "position_measured": P,
        "attitude_measured": Q,
        "wrench_applied": np.tile(np.r_[-f_env - flotor.mass * G, -t_env], (n, 1)),
        "velocity": np.zeros((n, 3)),
        "omega_body": np.zeros((n, 3)),
        "attitude": Q,
        "wrench_env": np.tile(np.r_[f_env, t_env], (n, 1)),
    }


def test_all_baselines_reach_a_constant_wrench(flotor: FlotorParams, models_dir: Path) -> None:
    cfg = load_baseline_config(models_dir / "observers.toml")
    s = _rest(flotor, 800)
    true = s["wrench_env"][-1]
    runs = {
        "diff": numerical_differentiation(s, flotor, cfg),
        "gmo_diff": momentum_observer(s, flotor, cfg, "differentiated"),
        "gmo_true": momentum_observer(s, flotor, cfg, "true"),
        "kalman": kalman_filter(s, flotor, cfg, 1e-6, 1e-5),
    }
    for name, r in runs.items():
        rel = np.abs(r["wrench_est"][-1] - true) / np.abs(true)
        assert rel.max() < ESTIMATE_STEADY_STATE_REL, name


def test_momentum_observer_is_first_order_filter(flotor: FlotorParams) -> None:
    """Free flight under a constant force (no gravity), true velocity: r_k = F (1 - (1 - K dt)^k)."""
    cfg = BaselineConfig(gravity_m_s2=0.0, momentum_gain_1_s=150.0)
    n, dt, F = 200, cfg.dt, np.array([0.5, 0.0, -1.0])
    t = np.arange(n) * dt
    s = {
        "position_measured": 0.5 * (F / flotor.mass) * t[:, None] ** 2,
        "attitude_measured": np.tile([1.0, 0, 0, 0], (n, 1)),
        "wrench_applied": np.zeros((n, 6)),
        "velocity": (F / flotor.mass) * t[:, None],
        "omega_body": np.zeros((n, 3)),
        "attitude": np.tile([1.0, 0, 0, 0], (n, 1)),
    }
    r = momentum_observer(s, flotor, cfg, "true")["wrench_est"][:, :3]
    k = np.arange(n)[:, None]
    np.testing.assert_allclose(r, F * (1 - (1 - cfg.momentum_gain_1_s * dt) ** k), atol=1e-9)


def test_kalman_quieter_than_raw_difference(flotor: FlotorParams, rng: np.random.Generator) -> None:
    cfg = BaselineConfig()
    s = _rest(flotor, 1000, rng)
    kf = kalman_filter(s, flotor, cfg, 1e-6, 1e-5)
    nd = numerical_differentiation(s, flotor, cfg)
    assert np.std(kf["velocity"][300:], axis=0).max() < np.std(nd["velocity_raw"][300:], axis=0).min()


def test_bad_input(flotor: FlotorParams) -> None:
    cfg = BaselineConfig()
    s = _rest(flotor, 50)
    s["position_measured"][10, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        numerical_differentiation(s, flotor, cfg)
    with pytest.raises(ValueError, match="velocity"):
        momentum_observer(_rest(flotor, 50), flotor, cfg, "guessed")
    with pytest.raises(ValueError, match="diff_cutoff_hz"):
        BaselineConfig(diff_cutoff_hz=300.0)
