"""The one largest-certified-level search, against thresholds known in advance."""

import math
from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.lyapunov.level_search import largest_certified_level


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.floats(0.07, 500.0), st.floats(1e-4, 1e-2))
def test_bisection_brackets_the_threshold(threshold: float, rel: float) -> None:
    # The budget is ceil(log2(1/rel)) + 4 splits: enough for any bracket down to 1/16 of its upper end.
    calls: list[float] = []

    def ok(rho: float) -> bool:
        calls.append(rho)
        return rho <= threshold

    s = largest_certified_level(ok, rel_tol=rel)
    assert 0 < s.level <= threshold < s.failed  # never above the truth; the failure bounds it
    assert s.failed - s.level <= rel * s.failed * 1.0000001
    assert s.attempts == len(calls) and max(c for c in calls if c <= threshold) == s.level


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.floats(1e-6, 1e3))
def test_never_above_the_threshold(threshold: float) -> None:
    s = largest_certified_level(lambda r: r <= threshold, hi=10.0, rel_tol=1e-3)
    assert s.level <= threshold < s.failed


def test_known_upper_end_is_tried_first() -> None:
    calls: list[float] = []
    s = largest_certified_level(lambda r: calls.append(r) or True, hi=3.0, rel_tol=1e-3)
    assert calls == [3.0] and s.level == 3.0 and s.failed == math.inf


def test_every_level_fails() -> None:
    s = largest_certified_level(lambda r: False, hi=1.0, rel_tol=0.01)
    assert s.level == 0.0 and s.failed > 0 and s.attempts == math.ceil(math.log2(100)) + 4 + 1


def test_unbounded_growth_stops_at_max_grow() -> None:
    s = largest_certified_level(lambda r: True, start=0.5, max_grow=8, steps=4)
    assert s.level == 0.5 * 2**7 and s.attempts == 8 and s.failed == math.inf


def test_biased_split_sequence() -> None:
    # first at hi/2, up to 0.6 of the bracket after a success, down to a third after a failure
    calls: list[float] = []

    def ok(rho: float) -> bool:
        calls.append(rho)
        return rho <= 0.55

    s = largest_certified_level(
        ok, hi=1.0, try_hi=False, steps=3, first=0.5, after_success=0.6, after_failure=Fraction(1, 3)
    )
    # bit for bit the arithmetic the atlas always used: lo + 0.6 (hi - lo), then lo + (hi - lo) / 3
    assert calls == [0.5, 0.5 + 0.6 * (1.0 - 0.5), 0.5 + (0.8 - 0.5) / 3]
    assert s.level == 0.5


def test_needs_exactly_one_stopping_rule() -> None:
    with pytest.raises(ValueError, match="exactly one"):
        largest_certified_level(lambda r: True, steps=3, rel_tol=0.1)
