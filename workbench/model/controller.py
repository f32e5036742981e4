"""The controller interface of the closed-loop simulator (and of the generated 500 Hz loop).

A controller is a discrete-time system run once per control update. Its step is a named
:class:`casadi.Function`::

    step(state, position, attitude, wrench_prev, t) -> (wrench, state_next, signals)

* ``position`` (3, m, inertial) and ``attitude`` (4, body to inertial) are the measurement at ``t_k``;
* ``wrench_prev`` (6) is the wrench applied over the previous interval ``[t_(k-1), t_k)`` (body frame,
  about the origin; it includes any excitation), which observers need;
* ``wrench`` (6) is the command for ``[t_k, t_(k+1))`` (or one interval later with computation delay);
* ``signals`` is a column of diagnostics, named by :attr:`ControllerModel.signal_names`.

A controller may take one more input, ``plant_state`` (13: the simulator's true state at ``t_k``, see
:mod:`workbench.model.plant`). It exists only in simulation, to fly idealised variants such as the "true
velocity" source of the RCC study; :attr:`ControllerModel.uses_plant_state` says whether it does, and
such a controller cannot be exported to a rig.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["PLANT_STATE_INPUT", "STEP_INPUTS", "STEP_OUTPUTS", "ControllerModel", "zero_controller"]

STEP_INPUTS = ("state", "position", "attitude", "wrench_prev", "t")
#: The optional simulation-only input (the true plant state).
PLANT_STATE_INPUT = "plant_state"
STEP_OUTPUTS = ("wrench", "state_next", "signals")


@dataclass(frozen=True)
class ControllerModel:
    """A discrete-time controller: its step function, initial state and signal names.

    Use :meth:`create`, which checks the step function's interface.
    """

    name: str
    step: ca.Function
    initial_state: np.ndarray
    signal_names: tuple[tuple[str, int], ...]

    @classmethod
    def create(
        cls,
        name: str,
        step: ca.Function,
        initial_state: np.ndarray,
        signal_names: tuple[tuple[str, int], ...],
    ) -> ControllerModel:
        names_in = tuple(step.name_in())
        if (
            names_in not in (STEP_INPUTS, (*STEP_INPUTS, PLANT_STATE_INPUT))
            or tuple(step.name_out()) != STEP_OUTPUTS
        ):
            raise ValueError(
                f"controller {name}: step must have inputs {STEP_INPUTS} and outputs "
                f"{STEP_OUTPUTS}, got {step.name_in()} -> {step.name_out()}"
            )
        x0 = np.asarray(initial_state, dtype=float).ravel()
        n = step.size1_in(0)
        if x0.shape != (n,):
            raise ValueError(f"controller {name}: initial state has {x0.size} entries, step expects {n}")
        if step.size1_out(1) != n or step.size1_out(0) != 6:
            raise ValueError(
                f"controller {name}: state_next has {step.size1_out(1)} entries and wrench "
                f"{step.size1_out(0)}; expected {n} and 6"
            )
        n_sig = sum(k for _, k in signal_names)
        if step.size1_out(2) != n_sig:
            raise ValueError(
                f"controller {name}: signal_names cover {n_sig} entries, step emits {step.size1_out(2)}"
            )
        x0.setflags(write=False)
        return cls(name, step, x0, tuple(signal_names))

    @property
    def uses_plant_state(self) -> bool:
        """Whether the step reads the true plant state (simulation only)."""
        return bool(self.step.n_in() == len(STEP_INPUTS) + 1)

    @property
    def n_state(self) -> int:
        """Length of the controller state."""
        return int(self.step.size1_in(0))


def zero_controller() -> ControllerModel:
    """A controller that commands nothing (free flight, torque-free tumbling)."""
    s = ca.SX.sym("state", 1)
    p = ca.SX.sym("position", 3)
    q = ca.SX.sym("attitude", 4)
    w = ca.SX.sym("wrench_prev", 6)
    t = ca.SX.sym("t", 1)
    step = ca.Function(
        "none", [s, p, q, w, t], [ca.SX.zeros(6), s, ca.SX.zeros(0, 1)], list(STEP_INPUTS), list(STEP_OUTPUTS)
    )
    return ControllerModel.create("none", step, np.zeros(1), ())
