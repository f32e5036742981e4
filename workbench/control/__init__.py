"""Control: the remote-centre-of-compliance (RCC) law, its gains and configuration files, the 500 Hz
controller step with its velocity sources, and the linear analysis of the closed loop.

Imports :mod:`workbench.core`, :mod:`workbench.model` and :mod:`workbench.estimation`.
"""

from workbench.control.rcc import (
    N_PARAMS,
    VELOCITY_SOURCES,
    ClosedLoopAnalysis,
    DifferentiatorConfig,
    RCCConfig,
    RCCGains,
    WrenchLimits,
    analyse_closed_loop,
    build_rcc_step,
    check_config,
    closed_loop_residual,
    controller_from_table,
    environment_forcing,
    linearise_closed_loop,
    load_control_config,
    pack_params,
    rcc_controller,
    rcc_law,
    remote_centre_kinematics,
)

__all__ = [
    "N_PARAMS",
    "VELOCITY_SOURCES",
    "ClosedLoopAnalysis",
    "DifferentiatorConfig",
    "RCCConfig",
    "RCCGains",
    "WrenchLimits",
    "analyse_closed_loop",
    "build_rcc_step",
    "check_config",
    "closed_loop_residual",
    "controller_from_table",
    "environment_forcing",
    "linearise_closed_loop",
    "load_control_config",
    "pack_params",
    "rcc_controller",
    "rcc_law",
    "remote_centre_kinematics",
]
