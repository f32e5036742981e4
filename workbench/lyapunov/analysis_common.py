"""Shared helpers of the Lyapunov analyses: input checks, the definiteness margin, and the SOS solve step.

Used by :mod:`~workbench.lyapunov.domain`, :mod:`~workbench.lyapunov.falsifier`,
:mod:`~workbench.lyapunov.check`, :mod:`~workbench.lyapunov.attraction_region` and
:mod:`~workbench.lyapunov.search`; internal to :mod:`workbench.lyapunov` (the package facade does not
re-export these names).

* :func:`prepare_state`, :func:`prepare_vector_field`, :func:`scalar_polynomial`: validate the CasADi
  inputs and turn them into exact polynomials (``ValueError`` naming the input otherwise);
* :func:`margin_polynomial`: ``eps |x - x*|^2`` exactly; :func:`even_up`: the even degree at or above;
* :class:`SolveTimer` and :func:`solve_and_validate`: solve an SOS program, validate its certificate and
  add up the assembly and solve times, s.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import casadi as ca

from workbench.lyapunov.certificate import Certificate, validate
from workbench.lyapunov.polynomial import Polynomial, polynomial_from_sx, polynomials_from_sx
from workbench.lyapunov.sos import SOSProgram, SOSSolution

__all__ = [
    "SolveTimer",
    "even_up",
    "margin_polynomial",
    "prepare_state",
    "prepare_vector_field",
    "scalar_polynomial",
    "solve_and_validate",
]


def scalar_polynomial(expr: Any, x: ca.SX, what: str) -> Polynomial:
    """The exact polynomial of a scalar ``SX`` expression (or number) in ``x``.

    Raises
    ------
    ValueError
        Naming ``what``: not ``SX``, not scalar, or not polynomial in ``x``.
    """
    if isinstance(expr, int | float):
        expr = ca.SX(float(expr))
    if not isinstance(expr, ca.SX):
        raise ValueError(f"{what} must be a CasADi SX expression, got {type(expr).__name__}")
    if expr.numel() != 1:
        raise ValueError(f"{what} must be scalar, got shape {expr.shape}")
    try:
        return polynomial_from_sx(expr, x)
    except ValueError as err:
        raise ValueError(f"{what}: {err}") from err


def prepare_state(x: Any) -> ca.SX:
    """``x`` itself after checking that it is an ``SX`` column of symbols (``ValueError`` otherwise)."""
    if not isinstance(x, ca.SX):
        raise ValueError(f"state x must be a CasADi SX column of symbols, got {type(x).__name__}")
    if x.size2() != 1:
        raise ValueError(f"state x must be a column (n x 1), got shape {x.shape}")
    if x.numel() == 0 or not all(x[i].is_symbolic() for i in range(x.numel())):
        raise ValueError("state x must consist of SX symbols (ca.SX.sym)")
    return x


def prepare_vector_field(f: Any, x: ca.SX) -> list[Polynomial]:
    """The exact polynomials of the vector field ``f`` (an ``SX`` column shaped like ``x``).

    Raises
    ------
    ValueError
        If ``f`` is not ``SX``, is shaped unlike ``x``, or is not polynomial in ``x``.
    """
    if not isinstance(f, ca.SX):
        raise ValueError(f"vector field f must be a CasADi SX column, got {type(f).__name__}")
    if f.shape != x.shape:
        raise ValueError(f"vector field f has shape {f.shape}, state x has shape {x.shape}")
    try:
        return polynomials_from_sx(f, x)
    except ValueError as err:
        raise ValueError(f"vector field f: {err}") from err


def margin_polynomial(n: int, eps: float, center: Sequence[float]) -> Polynomial:
    """``eps |x - center|^2`` in ``n`` variables, exactly (the float constants taken exactly)."""
    out = Polynomial(n, {})
    for i in range(n):
        d = Polynomial.variable(n, i) - Fraction(float(center[i]))
        out = out + d * d
    return out * Fraction(eps)


def even_up(d: int) -> int:
    """The smallest even integer ``>= d``."""
    return d + (d % 2)


@dataclass
class SolveTimer:
    """Total assembly (``build``) and solve times, s, and the number ``n`` of SOS programs solved."""

    build: float = 0.0
    solve: float = 0.0
    n: int = 0
    log_: list[SOSSolution] = field(default_factory=list)

    def add(self, sol: SOSSolution) -> None:
        """Add the times of one solved program."""
        self.build += sol.assembly_time_s
        self.solve += sol.solve_time_s
        self.n += 1


def solve_and_validate(
    prog: SOSProgram, timer: SolveTimer, description: str, solver: str, margin_cap: float | None = 1.0
) -> tuple[Certificate, float | None]:
    """Solve (maximising the common Gram margin ``t``) and validate; returns the certificate and ``t``.

    With the margin objective the SDP is always feasible; ``t < 0`` at the optimum is the solver's
    statement that no PSD Gram matrices exist (infeasibility of the SOS conditions).
    """
    if margin_cap is not None:
        prog.maximize_gram_margin(margin_cap)
    sol = prog.solve(solver=solver)
    timer.add(sol)
    cert = validate(prog, sol, description)
    t = sol.objective if (sol.solved and margin_cap is not None) else None
    if t is not None and not cert.proved:
        cert = dataclasses.replace(cert, reason=f"{cert.reason} (solver Gram margin {t:.3g})")
    return cert, t
