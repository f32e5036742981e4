"""Reproducing thesis Chapter 2 in simulation: identification of the flotor and the added-part configurations.

For each configuration of ``models/configurations/`` (Tables 2.2–2.7) the identification experiment of
``models/scenarios/identification_flotor.toml`` (500 Hz, 14 s, PID hover, the calibrated "thesis noise"
sensor with the multiplexed A/D skew) is simulated with the configuration's composite body as the true
plant, and the log is identified by least squares (LS), recursive least squares (RLS, forgetting factor
0.9999) and physically consistent least squares, always with the thesis's prefilters (8th-order elliptic
at 42.5 Hz forwards and backwards for LS, causal 5th-order Butterworth at 42.5 Hz for RLS).

The experiment (what the rig could run; everything here is stated in the report section):

1. **Excitation spectrum.** A pseudo-random binary wrench band-passed to ``EXCITATION_BAND_HZ`` (25–42 Hz)
   instead of low-passed at 15 Hz. The thesis chose its prefilter cutoff, 42.5 Hz, "from the data", where
   the signal meets the noise (Figs 2.8, 2.9), so its signal reached about 42 Hz. Above the closed loop's
   bandwidth (about 10 Hz) the body moves like a free mass: a given acceleration needs ``omega^2`` times
   less displacement, and the PID's reaction, which acts at the flotor origin and so turns a body whose
   centre of mass is centimetres away, is small. Within 1 mm and 1 mrad (2.4.1) the accelerations are
   then ten to a hundred times those of a 15 Hz low-pass, and the bias (2.21) and scatter caused by the
   differentiated position noise shrink accordingly.
2. **Amplitudes per axis.** The closed loop is linear at these amplitudes, so its response to each of the
   six channels is measured once (short trial runs with an impulse on one channel, less a run without,
   :func:`closed_loop_responses`), the response to any excitation follows by convolution, and the six
   channel levels are chosen by :func:`workbench.simulation.excitation.design_amplitudes` to maximise their
   log-volume with the peak displacement, the peak angle and the peak coil current (chosen layout of
   ``models/actuation.toml``, 3 A) each within its limit, less the motion and current the sensor noise
   causes by itself.
3. **Two passes.** A short pilot run (``PILOT_DURATION_S``, force at the origin) gives a first estimate of
   the centre of mass; the 14 s identification run then applies the excitation force at that point
   (``Excitation.force_point_m``), so forces translate the body instead of turning it.
4. **Acquisition timing.** The A/D converter reads the six pose coordinates one after another, the last
   0.5 ms after the first (2.4.2). With 25–42 Hz motion that is a phase error of up to 0.13 rad, which
   biases the centre of mass by millimetres on the heavy configurations, so the identification resamples
   each coordinate at the sample instant from the known conversion timing (``sample_age_s`` of
   :func:`workbench.identification.motion_from_log`); the estimators themselves are unchanged. The result
   without this correction is reported beside it.

The PID of each configuration uses the true plant for its gravity feedforward, which starts the run in
equilibrium; on the rig the integrators reach the same equilibrium before logging begins.

The noise-bias effect of Section 2.7 (Table 2.8, in ``models/reference/table_2_8.toml``) is reproduced by
identifying the flotor alone from unfiltered poses under the thesis-like excitation the noise level was
calibrated with (the scenario's low-pass PRBS scaled to 1 mm / 1 mrad, :func:`design_thesis_excitation`):
the measured shrinkage is compared with Table 2.8 and with the prediction (2.21),
``E[theta'] = (A^T A + Sigma)^-1 A^T A theta``, where ``Sigma`` is the covariance of the regressor error,
computed from the sensor model alone (noise replicas on the true poses, the errors-in-variables assumption
of (2.21)) and from the run itself (noisy minus true regressor).

"The thesis's noise level" is not given in the thesis; it is defined as the white sensor noise (position,
m; attitude, rad) for which identification on unfiltered poses reproduces Table 2.8's shrinkage of the mass
(0.604 -> 0.360 kg) and of the trace of the inertia (2.638 -> 1.593 g m^2) under that thesis-like
excitation (:func:`calibrate_noise`; the calibrated values are in the scenario file).

Run as ``workbench identify --study OUT [--quick]`` (:func:`run_study`). Modules:
:mod:`~workbench.studies.identification.settings` (files, acceptance, limits, run lengths),
:mod:`~workbench.studies.identification.reference` (Table 2.8), :mod:`~workbench.studies.identification.runs`
(simulation helpers), :mod:`~workbench.studies.identification.excitation_design`,
:mod:`~workbench.studies.identification.noise_bias` (noise calibration, Section 2.7),
:mod:`~workbench.studies.identification.configuration` (one configuration, ablation, seeds, RLS
repeatability), :mod:`~workbench.studies.identification.tables`,
:mod:`~workbench.studies.identification.figures`, :mod:`~workbench.studies.identification.claims` and
:mod:`~workbench.studies.identification.study` (:func:`run_study`).
"""

from workbench.studies.identification.claims import (
    study_claims,
)
from workbench.studies.identification.configuration import (
    ConfigurationStudy,
    ablation,
    errors,
    meets_acceptance,
    rls_repeatability,
    rls_vs_ls,
    run_configuration,
    seed_spread,
)
from workbench.studies.identification.excitation_design import (
    ClosedLoopResponses,
    channel_responses,
    closed_loop_responses,
    design_excitation,
    design_thesis_excitation,
)
from workbench.studies.identification.figures import (
    figure_blocks,
)
from workbench.studies.identification.noise_bias import (
    NoiseBiasStudy,
    calibrate_noise,
    noise_bias_study,
    shrinkage,
    theta_shrinkage,
)
from workbench.studies.identification.reference import (
    ReferenceEstimate,
    load_table_2_8,
    shrinkage_targets,
)
from workbench.studies.identification.runs import (
    peak_currents,
    peak_motion,
    sample_age,
    simulate_reusing_loop,
    true_pose_log,
    with_plant,
)
from workbench.studies.identification.settings import (
    ABLATION_CONFIGURATION,
    ACCEPTANCE,
    CONFIGURATION_ORDER,
    DEFAULT_ACTUATION,
    DEFAULT_CONFIGURATIONS,
    DEFAULT_FLOTOR,
    DEFAULT_SCENARIO,
    DEFAULT_TABLE_2_8,
    EXCITATION_BAND_HZ,
    IMPULSE_RESPONSE_S,
    MODELS,
    MOTION_LIMITS,
    PEAK_SKIP_S,
    PILOT_DURATION_S,
    QUICK_NOISE_S,
    RLS_REPEAT_RUNS,
    SEED_SPREAD_RUNS,
)
from workbench.studies.identification.study import (
    run_study,
)
from workbench.studies.identification.tables import (
    ACCEPTANCE_COLUMNS,
    acceptance_rows,
    configuration_block,
    excitation_rows,
    noise_bias_blocks,
)

__all__ = [
    "ABLATION_CONFIGURATION",
    "ACCEPTANCE",
    "ACCEPTANCE_COLUMNS",
    "CONFIGURATION_ORDER",
    "DEFAULT_ACTUATION",
    "DEFAULT_CONFIGURATIONS",
    "DEFAULT_FLOTOR",
    "DEFAULT_SCENARIO",
    "DEFAULT_TABLE_2_8",
    "EXCITATION_BAND_HZ",
    "IMPULSE_RESPONSE_S",
    "MODELS",
    "MOTION_LIMITS",
    "PEAK_SKIP_S",
    "PILOT_DURATION_S",
    "QUICK_NOISE_S",
    "RLS_REPEAT_RUNS",
    "SEED_SPREAD_RUNS",
    "ClosedLoopResponses",
    "ConfigurationStudy",
    "NoiseBiasStudy",
    "ReferenceEstimate",
    "ablation",
    "acceptance_rows",
    "calibrate_noise",
    "channel_responses",
    "closed_loop_responses",
    "configuration_block",
    "design_excitation",
    "design_thesis_excitation",
    "errors",
    "excitation_rows",
    "figure_blocks",
    "load_table_2_8",
    "meets_acceptance",
    "noise_bias_blocks",
    "noise_bias_study",
    "peak_currents",
    "peak_motion",
    "rls_repeatability",
    "rls_vs_ls",
    "run_configuration",
    "run_study",
    "sample_age",
    "seed_spread",
    "shrinkage",
    "shrinkage_targets",
    "simulate_reusing_loop",
    "study_claims",
    "theta_shrinkage",
    "true_pose_log",
    "with_plant",
]
