"""The identification study's files and settings: the built-in scenario, configurations, flotor, coil
model and Table 2.8, the acceptance criteria, the limits and band of the experiment, and the lengths and
repeat counts of its runs.
"""

from __future__ import annotations

from workbench.core.resources import models_dir
from workbench.core.units import G_M2

__all__ = [
    "ABLATION_CONFIGURATION",
    "ACCEPTANCE",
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
]

MODELS = models_dir()

DEFAULT_SCENARIO = MODELS / "scenarios" / "identification_flotor.toml"

DEFAULT_CONFIGURATIONS = MODELS / "configurations"

DEFAULT_FLOTOR = MODELS / "flotor.toml"

DEFAULT_ACTUATION = MODELS / "actuation.toml"

DEFAULT_TABLE_2_8 = MODELS / "reference" / "table_2_8.toml"

CONFIGURATION_ORDER = (
    "flotor_alone",
    "washer",
    "washer_steel_block",
    "washer_plate_56deg",
    "washer_plate_146deg",
    "washer_jr3",
)

#: Acceptance criteria: mass (relative), centre of mass (m, Euclidean), inertia entries (relative to the
#: entry's magnitude plus an absolute floor, kg m^2), RLS against LS (relative, see :func:`rls_vs_ls`).
ACCEPTANCE = {
    "mass_rel": 0.01,
    "com_m": 1e-3,
    "inertia_rel": 0.05,
    "inertia_abs": 0.02 * G_M2,
    "rls_rel": 0.01,
}

#: Limits of the experiment (2.4.1): peak displacement (m) and angle (rad).
MOTION_LIMITS = (1.0e-3, 1.0e-3)

#: Band of the identification excitation, Hz: above the closed loop's bandwidth, below the prefilter cutoff.
EXCITATION_BAND_HZ = (25.0, 42.0)

#: Length of the pilot run that gives the centre of mass at which the excitation force then acts, s.
PILOT_DURATION_S = 4.0

#: Length of the impulse responses of the closed loop, s (its slowest mode, the integrators' ki/kp = 5/s,
#: has decayed to 5e-4 by then).
IMPULSE_RESPONSE_S = 1.5

#: Start of the window in which peak motion is measured, s: the first control update of a run with a
#: computation delay applies no wrench, and the body's 2 ms fall and its recovery are not excitation.
PEAK_SKIP_S = 1.0

#: Independent sensor-noise seeds of the RLS repeatability runs (default; the quick study uses two).
RLS_REPEAT_RUNS = 5

#: Extra sensor-noise seeds of each configuration's identification run (default study only).
SEED_SPREAD_RUNS = 3

#: Length of the noise-only trial run in the quick study, s (its peaks set the design's margins).
QUICK_NOISE_S = 4.0

#: Configuration of the study of what each step of the design contributes (the hardest one).
ABLATION_CONFIGURATION = "washer_steel_block"
