"""Deterministic direction samples on the unit sphere in R^3 (dimensionless unit vectors).

* :func:`fibonacci_sphere`: ``n`` nearly uniform unit vectors on a golden-angle (Fibonacci) spiral;
* :func:`directions_with_axes`: those plus the principal axes of a symmetric 3x3 matrix (an inertia), both
  signs, the directions at which the torque studies' worst cases often sit.

No randomness: the same ``n`` gives the same rows, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from workbench.core.errors import BadInputError
from workbench.core.tolerances import EXACT_REL

__all__ = ["directions_with_axes", "fibonacci_sphere"]

#: Golden angle, rad: ``pi (3 - sqrt 5)``, the azimuth step between consecutive spiral points.
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform unit vectors on the sphere (golden-angle spiral).

    Point ``k`` (``k = 0 .. n-1``) has height ``z = 1 - 2 (k + 1/2) / n`` (equal-area bands) and azimuth
    ``(k + 1/2)`` times :data:`GOLDEN_ANGLE`.

    Parameters
    ----------
    n : int
        Number of directions, ``>= 1``.

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        Unit vectors (rows, dimensionless), from the north pole down.

    Raises
    ------
    BadInputError
        If ``n`` is not an integer ``>= 1``.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise BadInputError(f"fibonacci_sphere: n must be an integer >= 1, got {n!r}")
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = GOLDEN_ANGLE * k
    rad = np.sqrt(1.0 - z * z)
    return np.stack([rad * np.cos(phi), rad * np.sin(phi), z], axis=1)


def directions_with_axes(n: int, J: npt.ArrayLike) -> np.ndarray:
    """:func:`fibonacci_sphere` ``(n)`` followed by the principal axes of ``J``, then their negatives.

    Parameters
    ----------
    n : int
        Number of Fibonacci directions, ``>= 1``.
    J : array_like, shape (3, 3)
        Symmetric matrix (an inertia, kg m^2); its eigenvectors (:func:`numpy.linalg.eigh`, ascending
        eigenvalues) are the axes.

    Returns
    -------
    numpy.ndarray, shape (n + 6, 3)
        Unit vectors (rows): the ``n`` spiral points, the 3 axes, the 3 negated axes.

    Raises
    ------
    BadInputError
        If ``n`` is bad or ``J`` is not a finite 3x3 matrix symmetric to ``EXACT_REL`` (relative).
    """
    M = np.asarray(J, dtype=float)
    if M.shape != (3, 3) or not np.all(np.isfinite(M)):
        raise BadInputError(f"directions_with_axes: J must be a finite 3x3 matrix, got {J!r}")
    # Relative asymmetry at rounding level is accepted (eigh reads the lower triangle, as before the merge).
    if not np.allclose(M, M.T, rtol=0.0, atol=EXACT_REL * max(1.0, float(np.abs(M).max()))):
        raise BadInputError(f"directions_with_axes: J must be symmetric, got {M.tolist()}")
    axes = np.linalg.eigh(M)[1].T
    return np.concatenate([fibonacci_sphere(n), axes, -axes])
