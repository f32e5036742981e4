"""The real flotor's guarantee: certified convergence of the 3-D torque estimator in physical units.

Run as ``python -m workbench.studies.guarantee OUT [--quick]`` (Make target ``guarantee``). The atlas
(:mod:`workbench.studies.atlas`) settles the torque estimator for ``J = lambda I`` in scaled units; this stage
asks the engineer's question for the thesis's own bodies (the identified flotor of Table 2.2 and the
simulation body (3.35), both with a non-uniform inertia) at the thesis's gains:

* **every direction** (:func:`workbench.estimation.torque_guarantee.certify_direction_robust_region`): per
  torque fraction ``sigma = |J tau0| / (kp/2)``, one SOS certificate with the torque direction as a variable
  proves a quadratic sublevel set inside the region of attraction for every direction at once, checked
  exactly (solver-independent);
* **physical units** (:mod:`workbench.estimation.torque_guarantee_units`): the largest
  angular-velocity-estimate error (rad/s, attitude estimate correct) and attitude-estimate error (degrees,
  velocity estimate correct) inside it, each an exactly checked S-lemma inequality, beside the torque
  in N m that ``sigma`` means and the coils' reach; and the runaway speed above which convergence is refuted
  (the atlas's theorem on a principal axis);
* **the 500 Hz loop**, **a moving body**, **gains with a guarantee** and the **V search** are measured by the
  estimation library's discrete, moving-body, gain-design and constrained V-s modules and reported beside.

:mod:`~workbench.studies.guarantee.measure` runs the computations, :mod:`~workbench.studies.guarantee.section`
lays out the section (tables, the figure) from the measurements without solving anything.
"""

from __future__ import annotations
