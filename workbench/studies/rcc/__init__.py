"""The RCC study (thesis Chapter 6): exactness, the three demonstrations, stiffness and distance limits.

:func:`run_study` writes into ``out_dir``: ``rcc_study.json`` and ``rcc_study.md`` (every figure measured
against the thesis's statement), the report section ``section.json`` (key ``rcc``) and the figures
``fig6_26.png``, ``fig6_27.png``, ``fig6_28_29.png`` and ``stability_chart.png`` (matplotlib, Agg). Command
line: ``python -m workbench.studies.rcc OUT_DIR [--quick | --full]`` (default about 2 min on one core,
``--quick`` about 30 s, ``--full`` a finer sweep).

Rules used (stated once here, repeated in the report):

* **sensor**: the project's sensor model ``models/sensors/thesis.toml`` (white noise calibrated to Table
  2.8, multiplexed A/D skew) in every simulation and in the linear noise analysis;
* **stiffness sweep**: isotropic position stiffness ``K`` (N/m) with damping ratio ``zeta = 0.7`` on every
  mode (``Kv1 = 2 zeta sqrt(Kp1)``); attitude fixed at 0.2 N m/rad, ``zeta = 0.7``; 500 Hz, one sample of
  computation delay; the largest stable ``K`` is found by bisection on the spectral radius of the
  linearised sampled loop (:func:`workbench.control.linearise_closed_loop`), and confirmed by flying every
  velocity source (``true`` through the simulator's plant state) at 0.8x and 1.25x of it;
* **actuator (noise) limit**: the largest ``K`` for which hover current plus 3 sigma of the noise-driven
  current stays within every coil's limit (:mod:`workbench.model.actuation`);
* **equal-noise stiffness**: the largest ``K`` whose noise-driven RMS coil current (largest coil) is within
  that of numerically differentiated velocity at :data:`NOISE_REFERENCE_K`;
* **model error**: the controller and observers use mass x1.1 and inertia (about the centre of mass) x1.2
  of the plant;
* **saturated shaking (the distance limit)**: coil currents clipped at their limits, a hand shaking the
  flotor (:data:`SHAKING`), stiffness :data:`SATURATION_K`; the run is lost when the remote-centre error
  exceeds :data:`LOST_ERROR_M`; the distance limit is the largest remote-centre distance (along x) at which
  no run is lost.

Modules: :mod:`~workbench.studies.rcc.settings` (rules, set-up, configurations),
:mod:`~workbench.studies.rcc.closed_loop_exactness`, :mod:`~workbench.studies.rcc.demonstrations`
(Figs 6.26-6.29), :mod:`~workbench.studies.rcc.limits` (stiffness, noise and distance limits),
:mod:`~workbench.studies.rcc.figures`, :mod:`~workbench.studies.rcc.section` (claims and blocks) and
:mod:`~workbench.studies.rcc.study` (:func:`run_study`, :func:`main`).
"""

# One BLAS thread when this stage is the first to load NumPy (``python -m workbench.studies.rcc``): its
# linear algebra is on ~100-state matrices, where OpenBLAS threads on the shared 2 cores cost up to 20x
# (eigvals of 115x115: 6 ms single-threaded, 50 ms threaded under load). No effect once NumPy is loaded.
# Set here, in the package's first module, before any of its modules imports NumPy.
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from workbench.studies.rcc.closed_loop_exactness import (
    exactness,
)
from workbench.studies.rcc.demonstrations import (
    demo_fig626,
    demo_fig627,
    demo_fig628,
)
from workbench.studies.rcc.figures import (
    fig626,
    fig627,
    fig628,
    stability_chart,
)
from workbench.studies.rcc.limits import (
    equal_noise_stiffness,
    gains_params,
    max_stable_stiffness,
    noise_current_rms,
    saturated_shaking,
    simulate_stiffness,
)
from workbench.studies.rcc.section import (
    format_limit,
    study_blocks,
    study_claims,
)
from workbench.studies.rcc.settings import (
    ATTITUDE_STIFFNESS,
    LOST_ERROR_M,
    MODEL_ERROR,
    MODEL_ERROR_TITLE,
    MODELS,
    NOISE_REFERENCE_K,
    OBSERVER_NAMES,
    SATURATION_K,
    SENSOR_16BIT,
    SENSOR_FILE,
    SHAKING,
    STUDY_SOURCES,
    THESIS,
    ZETA,
    model_error_flotor,
    study_config,
    study_sensor,
    study_setup,
)
from workbench.studies.rcc.study import (
    main,
    run_study,
)

__all__ = [
    "ATTITUDE_STIFFNESS",
    "LOST_ERROR_M",
    "MODELS",
    "MODEL_ERROR",
    "MODEL_ERROR_TITLE",
    "NOISE_REFERENCE_K",
    "OBSERVER_NAMES",
    "SATURATION_K",
    "SENSOR_16BIT",
    "SENSOR_FILE",
    "SHAKING",
    "STUDY_SOURCES",
    "THESIS",
    "ZETA",
    "demo_fig626",
    "demo_fig627",
    "demo_fig628",
    "equal_noise_stiffness",
    "exactness",
    "fig626",
    "fig627",
    "fig628",
    "format_limit",
    "gains_params",
    "main",
    "max_stable_stiffness",
    "model_error_flotor",
    "noise_current_rms",
    "run_study",
    "saturated_shaking",
    "simulate_stiffness",
    "stability_chart",
    "study_blocks",
    "study_claims",
    "study_config",
    "study_sensor",
    "study_setup",
]
