"""Geometric bisection against thresholds known in advance."""

import math

import pytest

from workbench.core.bisection import geometric_bisection


@pytest.mark.parametrize("threshold", [1.5, 37.0, 8000.0, 12345.6])
def test_finds_the_threshold_to_the_relative_resolution(threshold: float) -> None:
    s = geometric_bisection(lambda k: k <= threshold, 1.0, 1e5, 0.01)
    assert s <= threshold < s * 1.01


def test_ends() -> None:
    assert geometric_bisection(lambda k: True, 1.0, 10.0, 0.01) == 10.0
    assert math.isnan(geometric_bisection(lambda k: False, 1.0, 10.0, 0.01))
    # with check_lo=False the lower end is assumed, not tested
    assert geometric_bisection(lambda k: k < 0.5, 1.0, 10.0, 0.01, check_lo=False) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="0 < lo < hi"):
        geometric_bisection(lambda k: True, 0.0, 1.0, 0.1)
