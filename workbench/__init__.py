"""maglev-workbench: modelling and verification of magnetically levitated rigid bodies.

Conventions (the one place they are stated; every module follows them):

* SI units inside: m, kg, s, N, N m, kg m^2, rad. Figures quoted from the 1993 thesis in g m^2 and cm are
  converted at the boundary (see :mod:`workbench.core.units`).
* Inertial frame fixed to the stator, z up; gravity is ``-9.81 m/s^2`` along inertial z.
* Body (flotor) frame at the flotor origin o_F.
* Attitude: unit quaternion ``q = (q0, qx, qy, qz)``, scalar first, Hamilton product, body to inertial:
  ``R(q)`` maps body coordinates to inertial coordinates.
* Applied and environment wrenches are expressed in body coordinates, torque about o_F, unless a name says
  otherwise (``*_inertial``).

Layers, each a subpackage that imports only from those above it in this list (a test walks the imports):
``core`` -> ``model``, ``lyapunov``, ``report`` -> ``estimation``, ``identification`` -> ``control`` ->
``simulation`` -> ``codegen``, ``verification``; on top, never imported by them, ``studies`` (the thesis
study), ``cli`` (the ``workbench`` command) and ``bench`` (``make bench``). See ``ARCHITECTURE.md``.
"""

from workbench import _compat

__version__ = "0.1.0"

_compat.install()
