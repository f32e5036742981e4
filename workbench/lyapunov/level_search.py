"""The largest certified level: one search for every "largest rho such that the certificate at rho holds".

A certificate that holds at a level usually holds at every smaller one (a sublevel set inside a larger one),
so the largest certified level is found by bracketing and splitting: grow a level geometrically until an
attempt fails (when no upper end is known), then split the bracket ``[lo, hi]`` (``lo`` certified, ``hi``
failed or untried) a fixed number of times or until it is narrow. Every reported level is one at which an
attempt succeeded, so the search never reports a level it has not certified.

The split point is ``lo + frac (hi - lo)``, with ``frac`` chosen after a success or a failure (the midpoint
``(lo + hi) / 2`` when ``frac = 1/2``): plain bisection, or a biased split that spends few solves when the
attempts are expensive (the torque atlas moves up by 0.6 after a success and down to a third after a failure).
A ``frac`` given as a :class:`fractions.Fraction` ``p/q`` splits at ``lo + (hi - lo) p / q`` in floating
point, so a third is exactly ``(hi - lo) / 3``, not ``(hi - lo)`` times the rounded ``1/3``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction

__all__ = ["LevelSearch", "largest_certified_level"]


@dataclass(frozen=True)
class LevelSearch:
    """The outcome of :func:`largest_certified_level`.

    Attributes
    ----------
    level : float
        Largest level at which an attempt succeeded (0.0 when none did).
    failed : float
        Smallest level at which an attempt failed (``inf`` when none failed).
    attempts : int
        Number of attempts made.
    """

    level: float
    failed: float
    attempts: int


def _split(lo: float, hi: float, frac: float | Fraction) -> float:
    if isinstance(frac, Fraction):
        return lo + (hi - lo) * frac.numerator / frac.denominator
    return 0.5 * (lo + hi) if frac == 0.5 else lo + frac * (hi - lo)


def largest_certified_level(
    attempt: Callable[[float], bool],
    *,
    hi: float | None = None,
    start: float = 1.0,
    grow: float = 2.0,
    max_grow: int = 30,
    try_hi: bool = True,
    steps: int | None = None,
    rel_tol: float | None = None,
    first: float | Fraction = 0.5,
    after_success: float | Fraction = 0.5,
    after_failure: float | Fraction = 0.5,
) -> LevelSearch:
    """Largest level ``rho > 0`` with ``attempt(rho)`` true, by bracketing then splitting.

    Parameters
    ----------
    attempt : callable
        ``attempt(rho) -> bool``: whether the certificate at level ``rho`` holds (validated).
    hi : float, optional
        Upper end of the search (e.g. a sampled upper bound on the true level). When None, levels
        ``start, start grow, start grow^2, ...`` are tried (at most ``max_grow``) until one fails; when all
        succeed the largest is returned without splitting.
    start, grow, max_grow
        The geometric bracketing, used only when ``hi`` is None.
    try_hi : bool
        Try ``hi`` itself first (and stop there when it holds).
    steps : int, optional
        Number of splitting attempts. With ``rel_tol`` instead, split until ``hi - lo <= rel_tol hi`` (at most
        ``ceil(log2(1/rel_tol)) + 4`` attempts).
    rel_tol : float, optional
        Relative width at which splitting stops.
    first, after_success, after_failure : float or Fraction in (0, 1)
        Where the bracket is split: first, and after a success or a failure (a ``Fraction`` for an exact
        division, see the module notes).

    Returns
    -------
    LevelSearch
    """
    if (steps is None) == (rel_tol is None):
        raise ValueError("largest_certified_level: give exactly one of steps and rel_tol")
    best, lo, failed, n = 0.0, 0.0, math.inf, 0

    def run(rho: float) -> bool:
        nonlocal best, failed, n
        n += 1
        ok = attempt(rho)
        if ok:
            best = max(best, rho)
        else:
            failed = min(failed, rho)
        return ok

    if hi is None:
        level = start
        for _ in range(max_grow):
            if not run(level):
                hi = level
                break
            lo = level
            level *= grow
        else:
            return LevelSearch(best, failed, n)
    elif try_hi and run(hi):
        return LevelSearch(best, failed, n)
    if steps is not None:
        budget = steps
    else:
        assert rel_tol is not None
        budget = math.ceil(math.log2(1.0 / rel_tol)) + 4
    frac = first
    for _ in range(budget):
        if rel_tol is not None and hi - lo <= rel_tol * hi:
            break
        rho = _split(lo, hi, frac)
        if run(rho):
            lo, frac = rho, after_success
        else:
            hi, frac = rho, after_failure
    return LevelSearch(best, failed, n)
