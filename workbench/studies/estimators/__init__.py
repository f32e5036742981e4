"""The estimator study: thesis Figs 3.12-3.14, 5.22, 5.24, the parameter-error study (3.4) and one table.

Every estimator runs offline on the same simulator logs (same measurements, same noise seeds), with the
project's one sensor model, ``models/sensors/thesis.toml`` (the calibrated thesis noise level: every
scenario's ``[sensor]`` table is checked against it), and again, for the acceptance figures, with the first
pass's 16-bit sensor ``models/sensors/quantised_16bit.toml`` as a second column: the force/torque
observers of :mod:`workbench.estimation.observers` (first-order-hold measurement, and the zero-order-hold
variant), the corrected velocity observers of :mod:`workbench.estimation.corrected_observers`, and the
baselines of :mod:`workbench.estimation.baselines`. Scenarios are ``models/scenarios/estimator_*.toml``; gains
``models/observers.toml``; the observers' body model is ``models/simulation_flotor.toml`` ((3.35)).

Metrics (all against the simulator's true environment wrench / velocity, which is the mean over
``[t_k, t_(k+1))``; the first 0.1 s is skipped as the start-up transient):

* RMS and peak error of the force and torque estimates under hand-shaking contact;
* settling time to a step: the last time after the step that the estimate leaves the band
  ``+/- (2 % of the step + 3 x the estimator's noise floor at rest)`` around the final value;
* steady-state relative error under a constant wrench: ``|mean over the last 0.5 s - true| / |true|``
  (worst component);
* noise floor at rest: standard deviation of the estimate with no environment wrench;
* velocity RMS error under contact, and the velocity noise floor at rest.

``python -m workbench.studies.estimators OUT_DIR [--quick]`` (:func:`run_study`) writes figures (PNG),
``estimator_table.json``, ``estimator_table.md`` and the report section ``section.json`` (key
``estimators``) into ``OUT_DIR``.
``--quick`` drops the second sensor column, the Kalman and zero-order-hold rows and half of the
parameter-error cases, and says so in the section.

Modules: :mod:`~workbench.studies.estimators.runs` (inputs, logs, every estimator on one log),
:mod:`~workbench.studies.estimators.scores` (metrics, the table, the acceptance),
:mod:`~workbench.studies.estimators.contact_band_design` (design scan and validation on other seeds),
:mod:`~workbench.studies.estimators.analysis` (error systems, poles, torque range, parameter error),
:mod:`~workbench.studies.estimators.figures`, :mod:`~workbench.studies.estimators.claims`,
:mod:`~workbench.studies.estimators.section` (tables, Markdown, the report section) and
:mod:`~workbench.studies.estimators.study` (:func:`run_study`, :func:`main`).
"""

from workbench.studies.estimators.analysis import (
    error_system_analysis,
    parameter_error,
    torque_range,
)
from workbench.studies.estimators.claims import (
    study_claims,
    velocity_limits,
)
from workbench.studies.estimators.contact_band_design import (
    DESIGN_SCAN,
    DESIGN_SEED_OFFSETS,
    ROBUST_ROWS,
    VALIDATION_SEED_OFFSETS,
    design_margin,
    design_scan,
    seed_logs,
    seed_study,
    validation_failures,
    validation_pass,
    velocity_cuts,
    velocity_rows,
)
from workbench.studies.estimators.figures import (
    fig_bode,
    fig_impulse_step,
    fig_large_error,
    fig_parameter_error,
    fig_velocity,
    fig_velocity_errors,
)
from workbench.studies.estimators.runs import (
    CB,
    IC,
    IC_THESIS,
    LARGE_ERROR_RAD,
    MODELS,
    ND,
    ND_RAW,
    SCENARIO_NAMES,
    SCENARIOS,
    SECOND_SENSOR_SCENARIOS,
    SENSOR_FILES,
    SENSORS,
    SKIP_S,
    TUNED_OC,
    TUNED_OC_UNCORRECTED,
    VELOCITY_ONLY_SCENARIOS,
    load_context,
    load_sensor_file,
    raw_omega_body,
    rms,
    run_estimators,
)
from workbench.studies.estimators.scores import (
    CORRECTED,
    REDUCTION_TARGET,
    acceptance,
    score_table,
    settling_time,
    steady_state_error,
    velocity_scores,
)
from workbench.studies.estimators.section import (
    TABLE_COLUMNS,
    acceptance_rows,
    estimator_table_markdown,
    study_section,
)
from workbench.studies.estimators.study import (
    main,
    run_study,
)

__all__ = [
    "CB",
    "CORRECTED",
    "DESIGN_SCAN",
    "DESIGN_SEED_OFFSETS",
    "IC",
    "IC_THESIS",
    "LARGE_ERROR_RAD",
    "MODELS",
    "ND",
    "ND_RAW",
    "REDUCTION_TARGET",
    "ROBUST_ROWS",
    "SCENARIOS",
    "SCENARIO_NAMES",
    "SECOND_SENSOR_SCENARIOS",
    "SENSORS",
    "SENSOR_FILES",
    "SKIP_S",
    "TABLE_COLUMNS",
    "TUNED_OC",
    "TUNED_OC_UNCORRECTED",
    "VALIDATION_SEED_OFFSETS",
    "VELOCITY_ONLY_SCENARIOS",
    "acceptance",
    "acceptance_rows",
    "design_margin",
    "design_scan",
    "error_system_analysis",
    "estimator_table_markdown",
    "fig_bode",
    "fig_impulse_step",
    "fig_large_error",
    "fig_parameter_error",
    "fig_velocity",
    "fig_velocity_errors",
    "load_context",
    "load_sensor_file",
    "main",
    "parameter_error",
    "raw_omega_body",
    "rms",
    "run_estimators",
    "run_study",
    "score_table",
    "seed_logs",
    "seed_study",
    "settling_time",
    "steady_state_error",
    "study_claims",
    "study_section",
    "torque_range",
    "validation_failures",
    "validation_pass",
    "velocity_cuts",
    "velocity_limits",
    "velocity_rows",
    "velocity_scores",
]
