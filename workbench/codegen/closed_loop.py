"""The scenario's closed loop flown by the compiled C step (the last software-in-the-loop check).

:func:`run_closed_loop_c` runs the simulator's plant, sensor, environment and excitation with a
:class:`~workbench.codegen.c_library.ControllerInstance` computing the command, one C step per update, so
its trajectory can be compared with the guarded symbolic step's
(:func:`workbench.codegen.sil.reference_trajectory`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from workbench.codegen.c_library import ControllerInstance
from workbench.model.controller import STEP_INPUTS, ControllerModel

__all__ = ["run_closed_loop_c"]


def _command_controller() -> ControllerModel:
    """A controller whose state is the command: lets the simulator's plant fly a command computed outside."""
    s = ca.SX.sym("state", 6)
    p, q, w, t = (
        ca.SX.sym("position", 3),
        ca.SX.sym("attitude", 4),
        ca.SX.sym("wrench_prev", 6),
        ca.SX.sym("t"),
    )
    f = ca.Function(
        "external_command",
        [s, p, q, w, t],
        [s, s, ca.SX(0, 1)],
        list(STEP_INPUTS),
        ["wrench", "state_next", "signals"],
    )
    return ControllerModel.create("external_command", f, np.zeros(6), ())


def run_closed_loop_c(
    scn: Any, instance: ControllerInstance, seed: int | None = None
) -> dict[str, np.ndarray]:
    """The scenario's closed loop with the compiled C step (``instance``) as the controller.

    Same plant, sensor (with the same noise draws), environment and excitation as
    :meth:`workbench.simulation.simulate.Simulator.run`; one C step per update. Returns ``position``,
    ``velocity``, ``attitude``, ``omega_body``, ``wrench_command``, ``currents`` and ``fault``, one row per
    update.
    """
    from dataclasses import replace

    from workbench.simulation.simulate import (
        build_step,
        environment_samples,
        initial_measurement,
        sensor_noise,
    )

    scn_c = replace(scn, controller=_command_controller())
    step, names = build_step(scn_c)
    seed = scn.seed if seed is None else seed
    N = scn.n_steps
    T = 1.0 / scn.rate_hz
    noise = sensor_noise(scn, seed)
    exc = scn.excitation.samples(N, scn.rate_hz) if scn.excitation is not None else np.zeros((N, 6))
    env = environment_samples(scn, 0, N).T
    xp = scn.initial.vector
    meas = initial_measurement(scn, xp, noise[0])
    u_hold, u_prev = np.zeros(6), np.zeros(6)
    instance.reset()
    out: dict[str, list[np.ndarray]] = {
        k: []
        for k in ("position", "velocity", "attitude", "omega_body", "wrench_command", "currents", "fault")
    }
    for k in range(N):
        r = instance.step(meas[0:3], meas[3:7], u_prev, k * T)
        out["position"].append(xp[0:3])
        out["velocity"].append(xp[3:6])
        out["attitude"].append(xp[6:10])
        out["omega_body"].append(xp[10:13])
        out["wrench_command"].append(r["wrench"])
        out["currents"].append(r["currents"])
        out["fault"].append(np.array([r["fault"]]))
        res = step(xp, meas, r["wrench"], u_hold, u_prev, env[k], exc[k], noise[k + 1], k * T)
        xp, meas = np.array(res[0]).ravel(), np.array(res[1]).ravel()
        u_hold, u_prev = np.array(res[3]).ravel(), np.array(res[4]).ravel()
    del names
    return {k: np.array(v) for k, v in out.items()}
