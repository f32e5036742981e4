"""Numerical tolerances, named in one place.

Every test and every validation step takes its tolerance from here, so a tolerance is never widened
locally to make one check pass.
"""

from typing import Final

#: Relative agreement of two evaluations of the same exact expression (different code paths).
EXACT_REL: Final = 1e-12
#: Absolute floor used with :data:`EXACT_REL` for quantities that may be zero.
EXACT_ABS: Final = 1e-12
#: Conservation of invariants (energy, angular momentum) over a 10 s torque-free simulation.
CONSERVATION_REL: Final = 1e-9
#: Deviation of a quaternion from unit norm that is renormalised silently (and counted).
QUATERNION_NORM_DRIFT: Final = 1e-3
#: Deviation of a quaternion from unit norm beyond which input is rejected.
QUATERNION_NORM_REJECT: Final = 1e-1
#: Relative tolerance on sampling-interval irregularity in logs.
SAMPLING_JITTER_REL: Final = 1e-3
#: Smallest eigenvalue of an inertia about the centre of mass accepted as positive definite, kg m^2.
INERTIA_PD_MIN: Final = 1e-12
#: Slack in the triangle inequalities of principal moments, kg m^2 (a thin plate meets them with equality).
TRIANGLE_SLACK: Final = 1e-12
#: Small-angle threshold (rad^2) below which exp/log use their Taylor series.
SMALL_ANGLE_SQ: Final = 1e-10

# -- workbench.lyapunov (appended) ------------------------------------------------------------------------
#: Default definiteness margin eps of Lyapunov certificates: V >= eps |x|^2, V' <= -eps |x|^2 (units of V
#: per unit state squared).
LYAPUNOV_EPSILON: Final = 1e-6
#: A candidate LMI's solution (a common Lyapunov matrix) counts as feasible when its smallest eigenvalue,
#: computed from the returned matrix, is at least minus this fraction of the matrix's largest (a candidate
#: only: the exact SOS check decides what is proved).
CANDIDATE_LMI_RESIDUAL_REL: Final = 1e-7
#: Falsifier: states closer to the equilibrium than this fraction of the sampling radius are not reported.
FALSIFIER_MIN_RADIUS_REL: Final = 1e-3
#: Relative width at which the region-of-attraction bisection on rho stops.
ROA_BISECTION_REL: Final = 1e-3
#: Tests: relative agreement of an SOS-derived level or matrix with an independent computation.
SOS_AGREEMENT_REL: Final = 1e-3
#: Tests: relative agreement of a brute-force (sampling + local optimisation) level with the exact one.
BRUTE_FORCE_REL: Final = 1e-4
#: Observers: relative agreement of two symbolic forms evaluated at random points (error-system derivation).
ERROR_SYSTEM_IDENTITY_REL: Final = 1e-9
#: Observers: acceptance bound on the steady-state relative error of a constant wrench estimate (issue #4).
ESTIMATE_STEADY_STATE_REL: Final = 1e-2
#: Observers: band around the final value that defines the settling time of a step response (2 %).
SETTLING_BAND_REL: Final = 2e-2
#: Observers: agreement of an ODE integrator with its reference (RK4/CF4 step vs a fine reference).
INTEGRATOR_REL: Final = 1e-6

# -- workbench.identification (appended) -------------------------------------------------------------------
#: Largest condition number of A^T A (parameters scaled to kg, kg L, kg L^2 with L = 0.05 m) accepted as
#: sufficient excitation; above it identification stops and names the least-excited directions (2.5.2).
IDENTIFICATION_CONDITION_MAX: Final = 1e8
#: Smallest eigenvalue of the scaled pseudo-inertia matrix (kg) accepted as positive definite: the margin
#: of the physical-consistency LMI (Wensing, Kim and Slotine 2017).
PSEUDO_INERTIA_MIN: Final = 1e-9
#: Tests: a QR-RLS or LS agreement between two exact implementations on noise-free data (relative).
IDENTIFICATION_EXACT_REL: Final = 1e-6
#: Number of standard errors a Monte-Carlo estimate may deviate from the exact value (seeded draws).
MONTE_CARLO_SIGMAS: Final = 5.0
#: Relative agreement of a configuration's computed mass change with the thesis's calculated change.
CONFIGURATION_MASS_REL: Final = 0.02
#: Agreement of a configuration's computed inertia change with the thesis's calculated change, kg m^2
#: (0.002 g m^2: twice the thesis's printed resolution of 0.001 g m^2; the fitted parts leave <= 0.0012).
CONFIGURATION_INERTIA_ABS: Final = 2e-6
#: Largest condition number of a current-to-wrench map accepted as invertible (beyond it: singular).
ACTUATION_CONDITION_MAX: Final = 1e8
#: Deviation from unit length accepted in a coil normal read from a file (it is then normalised).
COIL_NORMAL_NORM: Final = 1e-6

# -- workbench.codegen (appended) --------------------------------------------------------------------------
#: Largest fraction of random SIL samples left without a bound by a branch choice: a comparison within its
#: rounding error of the threshold whose other branch gives no finite value
#: (workbench.codegen.rounding_error);
#: such samples are excluded from the single-precision error check.
CODEGEN_AMBIGUOUS_FRACTION_MAX: Final = 1e-3
#: Closed loop flown by the single-precision C step: largest deviation of the flotor position from the
#: double-precision run, m. The position sensor's resolution (16 bits over +-10 mm, 3.05e-7 m): single
#: precision must not be visible in what the rig can measure.
CODEGEN_SINGLE_CLOSED_LOOP_POSITION_ABS: Final = 3.05e-7

# -- workbench.studies.atlas (appended) ---------------------------------------------------------------------
#: Atlas: distance (scaled units) from an unstable equilibrium at which a simulated state counts as converged.
ATLAS_CONVERGED_DISTANCE: Final = 1e-3

# -- measured-attitude guard of the observer and controller updates (appended) ---------------------------
#: A measured attitude quaternion whose norm lies outside this range (e.g. an all-zero row) is bad input:
#: the update raises its fault flag and holds, instead of normalising it into NaN. Unit quaternions that
#: drifted by rounding or interpolation are far inside it.
ATTITUDE_NORM_MIN: Final = 0.5
ATTITUDE_NORM_MAX: Final = 2.0
