"""Bisection on a logarithmic scale: the largest value of a positive parameter at which a test still holds.

Used for stability limits (the largest stiffness at which a closed loop is stable), where the parameter
spans decades and a relative resolution is what matters.
"""

from __future__ import annotations

import math
from collections.abc import Callable

__all__ = ["geometric_bisection"]


def geometric_bisection(
    ok: Callable[[float], bool], lo: float, hi: float, rel: float, *, check_lo: bool = True
) -> float:
    """Largest ``s`` in ``[lo, hi]`` with ``ok(s)``, to relative resolution ``rel`` (split at sqrt(lo hi)).

    Parameters
    ----------
    ok : callable
        The test; assumed to hold below some threshold and fail above it.
    lo, hi : float
        The bracket, ``0 < lo < hi`` (same unit as ``s``).
    rel : float
        Stop when ``hi / lo <= 1 + rel``.
    check_lo : bool
        Test ``lo`` first and return NaN when it fails; with False, ``ok(lo)`` is assumed.

    Returns
    -------
    float
        ``hi`` when ``ok(hi)``; else the last ``lo`` at which the test held (never above the threshold).
    """
    if not 0 < lo < hi:
        raise ValueError(f"geometric_bisection needs 0 < lo < hi, got lo={lo!r}, hi={hi!r}")
    if check_lo and not ok(lo):
        return float("nan")
    if ok(hi):
        return hi
    while hi / lo > 1 + rel:
        mid = math.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo
