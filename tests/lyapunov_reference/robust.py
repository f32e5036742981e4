"""Robust-decrease reference problems (constant parameters as variables) with closed-form answers.

Used by ``tests/test_lyapunov_robust_decrease.py`` for :mod:`workbench.lyapunov.robust_decrease`. Every
answer below is derived by hand (in each docstring) for the statement the engine proves,
``V' <= -eps |z|^2`` on the set, so it depends on the margin ``eps``; none comes from an SOS solve.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca

__all__ = [
    "RobustReference",
    "all_robust_references",
    "disturbed_linear",
    "moving_equilibrium",
    "uncertain_cubic",
]


@dataclass(frozen=True)
class RobustReference:
    """One robust-decrease reference problem.

    Attributes
    ----------
    name : str
    x : casadi.SX
        States then parameters.
    f : casadi.SX
        Field (zero rate for the parameters).
    V, z : casadi.SX
        Candidate and margin vector.
    equalities, inequalities : tuple of casadi.SX
        The parameter set (and any state constraints).
    vanishing : tuple of int or None
        Equilibrium-set variables (sublevel mode).
    answer : callable
        ``answer(eps)``: the exact largest level (sublevel mode) or the exact smallest lower level (annulus
        mode) at margin ``eps``.
    mode : str
        ``"sublevel"`` or ``"annulus"``.
    kwargs : dict
        Extra arguments for ``decrease_problem`` (degrees).
    symmetry : tuple of sign vectors
        A sign symmetry of the problem (field equivariant, ``V`` and constraints invariant), derived in
        each docstring.
    """

    name: str
    x: Any
    f: Any
    V: Any
    z: Any
    equalities: tuple[Any, ...]
    inequalities: tuple[Any, ...]
    vanishing: tuple[int, ...] | None
    answer: Any
    mode: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    symmetry: tuple[tuple[int, ...], ...] = ()


def uncertain_cubic() -> RobustReference:
    """``x' = -x + p x^3`` for every ``p in [0, 1]``, ``V = x^2``.

    ``V' + eps x^2 = -x^2 (2 - eps - 2 p x^2)``, worst at ``p = 1``: the decrease holds on ``{x^2 <= rho}``
    iff ``rho <= 1 - eps/2`` (exact level 1 as ``eps -> 0``). A certificate at that level:
    ``s_{1-p} = 2 x^4``, ``s_rho = 2 x^2`` leaves ``(2 - eps - 2 rho) x^2``; its multiplier ``x^4`` needs
    SOS half-degree 2. Symmetry ``x -> -x`` (``p`` fixed): ``f`` is odd in ``x``, ``V`` and the box even.
    """
    x = ca.SX.sym("x", 2)  # (x, p)
    f = ca.vertcat(-x[0] + x[1] * x[0] ** 3, 0)
    return RobustReference(
        "uncertain_cubic",
        x,
        f,
        x[0] ** 2,
        x[0],
        (),
        (x[1], 1 - x[1]),
        (0,),
        lambda eps: 1 - eps / 2,
        "sublevel",
        {"sos_half_degree": 2},
        ((-1, 1),),
    )


def moving_equilibrium(sigma: float = 0.5) -> RobustReference:
    """``y' = -y + p y^2`` for ``p`` on the zero-dimensional sphere ``p^2 = sigma^2``, ``V = y^2``.

    ``y = x - x*(p)`` is the error from an equilibrium that moves with the parameter (the torque
    estimator's situation in one dimension). ``V' + eps y^2 = -y^2 (2 - eps - 2 p y)``, worst ``p y = sigma
    |y|``: the decrease holds iff ``|y| <= (2 - eps)/(2 sigma)``, so the exact level is ``((2 - eps) /
    (2 sigma))^2``. At degree 2 the multipliers ``s = a y^2``, ``lam = -B y^2`` reach it exactly: the
    condition ``a B >= 1``, ``2 - eps >= a rho + B sigma^2`` is feasible iff ``2 - eps >= 2 sigma sqrt(rho)``.
    Symmetry ``(y, p) -> (-y, -p)``: ``-y + p y^2`` is odd under it, ``V`` and ``p^2`` even.
    """
    x = ca.SX.sym("x", 2)  # (y, p)
    f = ca.vertcat(-x[0] + x[1] * x[0] ** 2, 0)
    return RobustReference(
        "moving_equilibrium",
        x,
        f,
        x[0] ** 2,
        x[0],
        (x[1] ** 2 - sigma**2,),
        (),
        (0,),
        lambda eps: ((2 - eps) / (2 * sigma)) ** 2,
        "sublevel",
        symmetry=((-1, -1),),
    )


def disturbed_linear() -> RobustReference:
    """``x' = -x + d`` for every constant ``d`` with ``d^2 <= 1``, ``V = x^2``: an annulus (ultimate bound).

    ``-V' - eps x^2 = (2 - eps) x^2 - 2 x d >= 0`` for every ``|d| <= 1`` iff ``|x| >= 2 / (2 - eps)``: the
    decrease holds on ``{b <= V <= rho}`` iff ``b >= 4 / (2 - eps)^2``. The degree-0 certificate
    (``s_low``, ``s_d`` constants) reaches it exactly: ``[[s_low b - s_d, 0, 0], [0, 2 - eps - s_low, -1],
    [0, -1, s_d]] >= 0`` is feasible iff ``b (2 - eps - s_low) s_low >= 1``, best at ``s_low = (2 - eps)/2``.
    Symmetry ``(x, d) -> (-x, -d)``: ``-x + d`` is odd, ``V`` and ``1 - d^2`` even.
    """
    x = ca.SX.sym("x", 2)  # (x, d)
    f = ca.vertcat(-x[0] + x[1], 0)
    return RobustReference(
        "disturbed_linear",
        x,
        f,
        x[0] ** 2,
        x[0],
        (),
        (1 - x[1] ** 2,),
        None,
        lambda eps: 4 / (2 - eps) ** 2,
        "annulus",
        symmetry=((-1, -1),),
    )


def all_robust_references() -> list[RobustReference]:
    """Every reference problem of this module."""
    return [uncertain_cubic(), moving_equilibrium(), disturbed_linear()]
