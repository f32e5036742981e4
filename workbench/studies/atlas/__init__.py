"""The stability atlas of the 3-D torque estimator for a uniform inertia ``J = lambda I``: the derived error
system in scaled units, certified local verdicts, SOS regions of attraction, the runaway counterexample, the
dask sweep over (damping, torque) cells and the report section.

Run as ``python -m workbench.studies.atlas OUT_DIR [--quick]``.
"""

from workbench.studies.atlas.atlas import (
    DAMPING_GRID,
    TORQUE_GRID,
    CellSpec,
    analyse_cell,
    capture_sets,
    cell_spec,
    certified_eigenvalues,
    critical_torque_fraction,
    damping_ratio,
    lmi_certificate,
    main,
    periodic_orbit,
    printed_conjugacy_residual,
    run_atlas,
    runaway_counterexample,
    runaway_threshold,
    scaled_error_system,
    scaled_linearisation,
    scaling_residual,
    simulate_batch,
    sos_region_of_attraction,
    stiffness_number,
)

__all__ = [
    "DAMPING_GRID",
    "TORQUE_GRID",
    "CellSpec",
    "analyse_cell",
    "capture_sets",
    "cell_spec",
    "certified_eigenvalues",
    "critical_torque_fraction",
    "damping_ratio",
    "lmi_certificate",
    "main",
    "periodic_orbit",
    "printed_conjugacy_residual",
    "run_atlas",
    "runaway_counterexample",
    "runaway_threshold",
    "scaled_error_system",
    "scaled_linearisation",
    "scaling_residual",
    "simulate_batch",
    "sos_region_of_attraction",
    "stiffness_number",
]
