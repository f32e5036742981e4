"""Simulation: the PID controller, the 500 Hz closed-loop simulator, identification excitation and the
scenario files that describe a run.

Imports the library layers below it (core, model, estimation, control).
"""

from workbench.simulation.excitation import (
    EXCITATION_FILTER_ORDER,
    ShapedExcitation,
    bit_period_samples,
    design_amplitudes,
    prbs_channels,
    prbs_wrench,
)
from workbench.simulation.pid import (
    PIDGains,
    pid_controller,
)
from workbench.simulation.simulate import (
    Excitation,
    InitialState,
    Scenario,
    SensorModel,
    SimulationResult,
    Simulator,
    build_step,
    load_scenario,
    simulate,
)

__all__ = [
    "EXCITATION_FILTER_ORDER",
    "Excitation",
    "InitialState",
    "PIDGains",
    "Scenario",
    "SensorModel",
    "ShapedExcitation",
    "SimulationResult",
    "Simulator",
    "bit_period_samples",
    "build_step",
    "design_amplitudes",
    "load_scenario",
    "pid_controller",
    "prbs_channels",
    "prbs_wrench",
    "simulate",
]
