"""The one Fibonacci-sphere sampler (workbench.core.sphere_sampling), checked against its definition."""

from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.core.errors import BadInputError
from workbench.core.sphere_sampling import GOLDEN_ANGLE, directions_with_axes, fibonacci_sphere
from workbench.core.tolerances import EXACT_REL


@pytest.mark.parametrize("n", [1, 2, 7, 48, 500])
def test_fibonacci_points_are_unit_and_follow_the_spiral(n: int) -> None:
    d = fibonacci_sphere(n)
    assert d.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=EXACT_REL)
    k = np.arange(n) + 0.5
    # equal-area bands: heights uniformly spaced in (-1, 1), north to south
    np.testing.assert_allclose(d[:, 2], 1.0 - 2.0 * k / n, rtol=0, atol=EXACT_REL)
    # azimuth advances by the golden angle, pi (3 - sqrt 5), per point
    az = np.arctan2(d[:, 1], d[:, 0])
    step = np.angle(np.exp(1j * (az - GOLDEN_ANGLE * k)))
    assert np.all(np.abs(step) < 1e-9)
    assert GOLDEN_ANGLE == pytest.approx(2.0 * math.pi * (1.0 - 2.0 / (1.0 + math.sqrt(5.0))), rel=EXACT_REL)


def test_fibonacci_is_nearly_uniform() -> None:
    # the mean of a uniform sample of the sphere is 0; the spiral's is O(1/n)
    assert np.linalg.norm(fibonacci_sphere(1000).mean(axis=0)) < 1e-2


def test_directions_with_axes_appends_principal_axes_both_signs() -> None:
    R = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    J = R @ np.diag([1.0e-3, 2.0e-3, 3.0e-3]) @ R.T
    J = 0.5 * (J + J.T)
    d = directions_with_axes(5, J)
    assert d.shape == (11, 3)
    np.testing.assert_array_equal(d[:5], fibonacci_sphere(5))
    axes = d[5:8]
    np.testing.assert_array_equal(d[8:], -axes)
    # each appended row is an eigenvector of J: J a = lambda a, ascending moments
    lam = np.einsum("ki,ij,kj->k", axes, J, axes)
    np.testing.assert_allclose(axes @ J, lam[:, None] * axes, rtol=0, atol=EXACT_REL * 3.0e-3)
    assert np.all(np.diff(lam) > 0)


@pytest.mark.parametrize("n", [0, -3, 2.5, True])
def test_bad_counts_are_refused(n: object) -> None:
    with pytest.raises(BadInputError, match="n must be"):
        fibonacci_sphere(n)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "J", [np.eye(2), np.array([[1.0, 0.1, 0], [0, 1, 0], [0, 0, 1]]), np.full((3, 3), np.nan)]
)
def test_bad_matrices_are_refused(J: np.ndarray) -> None:
    with pytest.raises(BadInputError, match="directions_with_axes"):
        directions_with_axes(4, J)
