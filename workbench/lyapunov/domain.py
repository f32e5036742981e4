"""Semialgebraic domains of the Lyapunov analyses and their S-procedure terms in an SOS program.

:class:`Domain` is the set ``{x : g_i(x) >= 0, h_j(x) = 0}`` on which a condition is checked;
:func:`add_domain_sos` adds ``target - sum sigma_i g_i - sum lambda_j h_j`` SOS (``sigma_i`` SOS,
``lambda_j`` free), which proves ``target >= 0`` on the domain.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from workbench.lyapunov.analysis_common import even_up, scalar_polynomial
from workbench.lyapunov.polynomial import Polynomial, monomials_up_to
from workbench.lyapunov.sos import LinPoly, SOSProgram

__all__ = ["Domain", "add_domain_sos"]


@dataclass(frozen=True)
class Domain:
    """A basic semialgebraic set ``{x : g_i(x) >= 0, h_j(x) = 0}``.

    Parameters
    ----------
    inequalities : tuple of casadi.SX
        Scalar polynomial expressions ``g_i`` (``g_i(x) >= 0`` on the set).
    equalities : tuple of casadi.SX
        Scalar polynomial expressions ``h_j`` (``h_j(x) = 0``), e.g. ``e0^2 + e^T e - 1`` for a unit
        quaternion or ``s^2 + c^2 - 1`` after :func:`~workbench.lyapunov.polynomial.half_angle_substitution`.
    """

    inequalities: tuple[Any, ...] = ()
    equalities: tuple[Any, ...] = ()

    @classmethod
    def ball(cls, x: Any, radius: float, center: Sequence[float] | None = None) -> Domain:
        """The closed ball ``|x - center| <= radius`` (same units as ``x``)."""
        xc = ca.vec(x)
        c = ca.DM(np.zeros(xc.numel()) if center is None else np.asarray(center, dtype=float))
        return cls(inequalities=(radius**2 - ca.sumsqr(xc - c),))

    def polynomials(self, x: ca.SX) -> tuple[list[Polynomial], list[Polynomial]]:
        """Exact polynomials of the inequalities and equalities."""
        gs = [scalar_polynomial(g, x, f"domain inequality {i}") for i, g in enumerate(self.inequalities)]
        hs = [scalar_polynomial(h, x, f"domain equality {j}") for j, h in enumerate(self.equalities)]
        return gs, hs


def add_domain_sos(
    prog: SOSProgram,
    target: LinPoly,
    gs: Sequence[Polynomial],
    hs: Sequence[Polynomial],
    name: str,
    multiplier_degree: int | None,
) -> None:
    """Add ``target - sum sigma_i g_i - sum lambda_j h_j`` SOS (S-procedure on the domain).

    Degrees: ``D`` is the smallest even degree covering the target and ``deg g_i + 2``; ``sigma_i`` gets the
    largest even degree with ``deg(sigma_i g_i) <= D`` (so no top-degree term is forced to vanish) and
    ``lambda_j`` degree ``D - deg h_j``, unless ``multiplier_degree`` is given.
    """
    n = prog.nvars
    dtop = even_up(max([max(target.degree, 0)] + [g.degree + 2 for g in gs] + [h.degree for h in hs]))
    expr = target
    for i, g in enumerate(gs):
        dg = multiplier_degree if multiplier_degree is not None else dtop - g.degree
        # sigma vanishes at the equilibrium (the origin here): the targets do, so a constant term in sigma
        # would force a singular Gram matrix.
        sigma, _ = prog.new_sos_poly(monomials_up_to(n, max(dg, 2) // 2, 1), f"sigma_{name}_{i}")
        expr = expr - sigma.times(g)
    for j, h in enumerate(hs):
        dh = multiplier_degree if multiplier_degree is not None else dtop - h.degree
        lam, _ = prog.new_free_poly(monomials_up_to(n, max(dh, 0)), f"lambda_{name}_{j}")
        expr = expr - lam.times(h)
    prog.add_sos(expr, name)
