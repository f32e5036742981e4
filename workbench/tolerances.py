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
