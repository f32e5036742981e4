"""RCC control speed: controller step evaluation, closed-loop linearisation, and a simulated second."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from workbench.control import LoopBuilder, load_control_config, rcc_controller
from workbench.core.resources import models_dir
from workbench.model.rigid_body import FlotorParams
from workbench.simulation.simulate import Scenario, Simulator

__all__ = ["bench"]

MODELS = models_dir()


def bench() -> list[tuple[str, float, str]]:
    """(name, value, unit) rows: step time, linearisation time, simulation speed (output-corrected source)."""
    cfg = load_control_config(MODELS / "control" / "fig6_26.toml")
    ctrl = rcc_controller(cfg)
    x = ctrl.initial_state
    t0 = time.perf_counter()
    n = 200
    for _ in range(n):
        _, x, _ = ctrl.step(x, [0, 0, 0], [1, 0, 0, 0], np.zeros(6), 0.0)
    step_us = (time.perf_counter() - t0) / n * 1e6
    lb = LoopBuilder(cfg)
    t0 = time.perf_counter()
    for _ in range(5):
        lb.linearise(cfg.params)
    lin_ms = (time.perf_counter() - t0) / 5 * 1e3
    # With a model error the equilibrium is found by Newton (several Jacobian evaluations).
    m = cfg.model.mass * 1.1
    cx = np.cross(np.eye(3), cfg.model.com)
    wrong = FlotorParams.create(m, cfg.model.com, cfg.model.inertia_com * 1.2 - m * cx @ cx)
    lbw = LoopBuilder(replace(cfg, model=wrong, plant=cfg.model))
    t0 = time.perf_counter()
    for _ in range(5):
        lbw.linearise(cfg.params)
    lin_err_ms = (time.perf_counter() - t0) / 5 * 1e3
    scn = Scenario("bench_rcc", 2.0, cfg.model, ctrl, computation_delay=True)
    sim = Simulator(scn, compiled=False)
    t0 = time.perf_counter()
    sim.run(progress=False)
    rt = 2.0 / (time.perf_counter() - t0)
    return [
        ("rcc controller step (casadi VM, python call)", step_us, "us"),
        ("rcc sampled-loop linearisation", lin_ms, "ms"),
        ("rcc sampled-loop linearisation with model error (Newton)", lin_err_ms, "ms"),
        ("rcc simulation speed (output-corrected observer)", rt, "x real time"),
    ]
