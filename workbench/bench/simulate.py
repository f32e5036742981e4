"""Simulator speed: 10 s of PID flight at 500 Hz with sensor noise, against plain ``solve_ivp``.

The reference integrates the same plant (Newton–Euler about the origin, written directly in NumPy) with
``scipy.integrate.solve_ivp`` between control updates and runs the same PID law in Python, in the same
process, so the ratio is insensitive to the machine's load. The workbench figure is for a built
:class:`~workbench.simulation.simulate.Simulator` (the one-off build and compile are reported separately).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from workbench.core.resources import models_dir
from workbench.model.rigid_body import FlotorParams, load_flotor
from workbench.simulation.pid import PIDGains, pid_controller
from workbench.simulation.simulate import Scenario, SensorModel, Simulator

__all__ = ["bench", "reference_run"]

MODELS = models_dir()


def _rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def reference_run(flotor: FlotorParams, duration_s: float, noise_std: np.ndarray, seed: int) -> np.ndarray:
    """Plain-SciPy closed loop: solve_ivp (RK45, rtol 1e-9) per interval and a NumPy PID; final position."""
    g = PIDGains()
    T = 1 / 500.0
    m, c, J = flotor.mass, flotor.com, flotor.inertia
    Jc_inv = np.linalg.inv(flotor.inertia_com)
    kp = np.array([g.kp_position] * 3 + [g.kp_attitude] * 3)
    kd = np.array([g.kd_position] * 3 + [g.kd_attitude] * 3)
    ki = np.array([g.ki_position] * 3 + [g.ki_attitude] * 3)
    alpha = np.exp(-T / g.derivative_tau_s)

    def f(_t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        v, q, w = x[3:6], x[6:10], x[10:13]
        R = _rot(q / np.linalg.norm(q))
        gb = R.T @ np.array([0, 0, -9.81])
        r1 = u[:3] + m * gb - np.cross(w, np.cross(w, m * c))
        r2 = u[3:] + np.cross(m * c, gb) - np.cross(w, J @ w)
        wd = Jc_inv @ (r2 - np.cross(c, r1))
        a = r1 / m + np.cross(c, wd)
        qd = 0.5 * np.concatenate([[-q[1:] @ w], q[0] * w + np.cross(q[1:], w)])
        return np.concatenate([v, R @ a, qd, wd])

    rng = np.random.default_rng(seed)
    x = np.zeros(13)
    x[6] = 1.0
    x[0] = 1e-3
    e_prev, d, i = np.zeros(6), np.zeros(6), np.zeros(6)
    for _ in range(round(duration_s / T)):
        n = rng.standard_normal(6) * noise_std
        p_m, q = x[0:3] + n[:3], x[6:10] / np.linalg.norm(x[6:10])
        R = _rot(q)
        e = np.concatenate([-R.T @ p_m, -2 * q[1:] * np.sign(q[0]) - n[3:]])
        d = alpha * d + (1 - alpha) * (e - e_prev) / T
        i = i + T * e
        e_prev = e
        gb = R.T @ np.array([0, 0, -9.81])
        u = kp * e + kd * d + ki * i + np.concatenate([-m * gb, -np.cross(m * c, gb)])
        x = solve_ivp(f, (0, T), x, args=(u,), rtol=1e-9, atol=1e-12).y[:, -1]
    return x[:3]


def bench() -> list[tuple[str, float, str]]:
    """Measured figures: build time, speed (x real time) of both, and their ratio."""
    flotor = load_flotor(MODELS / "flotor.toml")
    sensor = SensorModel(1e-6, 1e-5, 3.05e-7, 3.05e-6, ad_skew=True)
    scn = Scenario(
        "bench",
        10.0,
        flotor,
        pid_controller(PIDGains(), flotor, 500.0),
        sensor=sensor,
        computation_delay=True,
    )
    t0 = time.perf_counter()
    sim = Simulator(scn, compiled=True)
    build = time.perf_counter() - t0
    sim.run()  # warm the chunk buffers
    runs = []
    for k in range(5):
        t0 = time.perf_counter()
        sim.run(seed=k)
        runs.append(time.perf_counter() - t0)
    wb = scn.duration_s / min(runs)
    vm = Simulator(scn, compiled=False)
    t0 = time.perf_counter()
    vm.run()
    vm_speed = scn.duration_s / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    reference_run(flotor, 2.0, sensor.noise_std, 0)
    ref = 2.0 / (time.perf_counter() - t0)
    return [
        ("simulate: build + compile (cached after first)", build, "s"),
        ("simulate: workbench compiled, 10 s PID + noise", wb, "x real time"),
        ("simulate: workbench CasADi VM", vm_speed, "x real time"),
        ("simulate: plain solve_ivp reference", ref, "x real time"),
        ("simulate: workbench / reference", wb / ref, "ratio"),
    ]
