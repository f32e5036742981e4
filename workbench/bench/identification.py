"""Benchmarks of identification: batch least squares on one million samples, one RLS update, and the
excitation design for a 14 s log."""

from __future__ import annotations

import time

import numpy as np

from workbench.core.resources import models_dir
from workbench.identification import (
    Motion,
    RecursiveLeastSquares,
    least_squares,
    regressor_rows,
)
from workbench.model.rigid_body import load_flotor

__all__ = ["bench"]


def _synthetic_motion(n: int, seed: int = 0) -> Motion:
    """Random motion terms and the exact wrench of the flotor (an oracle; no simulation needed)."""

    rng = np.random.default_rng(seed)
    theta = load_flotor(models_dir() / "flotor.toml").theta
    a_g = rng.normal(0, 0.5, (n, 3)) + np.array([0, 0, 9.81])
    w = rng.normal(0, 0.05, (n, 3))
    wd = rng.normal(0, 5.0, (n, 3))
    wrench = regressor_rows(a_g, w, wd) @ theta + rng.normal(0, 1e-3, (n, 6))
    return Motion(np.arange(n), a_g, w, wd, wrench)


def bench() -> list[tuple[str, float, str]]:
    """(name, value, unit) rows: batch LS time for 10^6 samples, and the time of one RLS update."""
    motion = _synthetic_motion(1_000_000)
    t0 = time.perf_counter()
    least_squares(motion, rate_hz=500.0)
    t_ls = time.perf_counter() - t0

    small = _synthetic_motion(2000, seed=1)
    A = regressor_rows(small.a_minus_g, small.omega, small.omega_dot)
    rls = RecursiveLeastSquares()
    t0 = time.perf_counter()
    for k in range(A.shape[0]):
        rls.update(A[k], small.wrench[k])
    t_rls = (time.perf_counter() - t0) / A.shape[0]
    from workbench.simulation.excitation import design_amplitudes

    rng = np.random.default_rng(2)
    R = rng.normal(0, 1, (7000, 6, 12)) * rng.uniform(0.1, 2.0, (1, 6, 12))
    t0 = time.perf_counter()
    design_amplitudes(R, np.ones(12))
    t_design = time.perf_counter() - t0
    return [
        ("identification: batch LS, 1e6 samples (incl. diagnostics)", t_ls, "s"),
        ("identification: one RLS update (6 rows, 10 parameters)", t_rls * 1e6, "us"),
        ("identification: excitation design, 6 channels x 12 outputs x 7000 samples", t_design, "s"),
    ]
