"""Searching for a polynomial Lyapunov function by one SOS program, validated.

:func:`find_lyapunov` looks for ``V`` of a given even degree with ``V >= eps |x|^2`` and
``V' <= -eps |x|^2`` (on a domain, or globally); infeasibility is the verdict ``"no certificate at degree
d"`` (numerical evidence), not an exception.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np

from workbench.core.tolerances import LYAPUNOV_EPSILON
from workbench.lyapunov.analysis_common import (
    SolveTimer,
    margin_polynomial,
    prepare_state,
    prepare_vector_field,
    solve_and_validate,
)
from workbench.lyapunov.domain import Domain, add_domain_sos
from workbench.lyapunov.polynomial import Monomial, Polynomial, monomials_up_to
from workbench.lyapunov.results import LyapunovSearch
from workbench.lyapunov.sos import BasisMethod, SOSProgram

__all__ = ["find_lyapunov"]


def find_lyapunov(
    f: Any,
    x: Any,
    degree: int,
    domain: Domain | None = None,
    *,
    epsilon: float = LYAPUNOV_EPSILON,
    multiplier_degree: int | None = None,
    solver: str = "CLARABEL",
    basis_method: BasisMethod = "prune",
) -> LyapunovSearch:
    """Search for a polynomial Lyapunov function of the given (even) degree, equilibrium at the origin.

    Finds ``V`` (no constant or linear terms) with ``V >= eps |x|^2`` and ``V' <= -eps |x|^2`` on the domain
    (global if ``domain`` is None), by one SOS program, validated.

    Parameters
    ----------
    f : casadi.SX
        Vector field column, ``f(0) = 0``.
    x : casadi.SX
        State column of symbols.
    degree : int
        Even degree of ``V`` (>= 2).
    domain : Domain, optional
        Local search on a semialgebraic set containing the origin.
    epsilon : float
        Definiteness margin.
    multiplier_degree : int, optional
        S-procedure multiplier degree.
    solver : str
        cvxpy solver.
    basis_method : {"prune", "newton"}
        Gram basis reduction.

    Returns
    -------
    LyapunovSearch
        Infeasibility is the verdict ``"no certificate at degree d"``, not an exception.
    """
    if not isinstance(degree, int) or degree < 2 or degree % 2:
        raise ValueError(f"degree must be an even integer >= 2, got {degree!r}")
    x = prepare_state(x)
    n = x.numel()
    fp = prepare_vector_field(f, x)
    if any(fi.evaluate_exact([Fraction(0)] * n) != 0 for fi in fp):
        raise ValueError("f(0) != 0: the origin is not an equilibrium")
    dom = domain or Domain()
    gs, hs = dom.polynomials(x)
    timer = SolveTimer()
    prog = SOSProgram(n, basis_method)
    basis: list[Monomial] = monomials_up_to(n, degree, 2)
    v_lin, v_block = prog.new_free_poly(basis, "V")
    margin = margin_polynomial(n, epsilon, [0.0] * n)
    add_domain_sos(prog, v_lin - margin, gs, hs, "V_pd", multiplier_degree)
    add_domain_sos(prog, -v_lin.lie_derivative(fp) - margin, gs, hs, "Vdot_nd", multiplier_degree)
    where = "on the domain" if (gs or hs) else "globally"
    # Plain feasibility: an interior-point solver then reports infeasibility directly.
    cert, _ = solve_and_validate(prog, timer, f"V >= eps|x|^2 and V' <= -eps|x|^2 {where}", solver, None)
    status = cert.solver_status
    if status.startswith("infeasible"):
        return LyapunovSearch(
            status="no_certificate",
            verdict=f"no certificate at degree {degree}",
            V=None,
            V_polynomial=None,
            certificates=(cert,),
            reason=f"solver status: {status} (numerical infeasibility of the SOS conditions: evidence, not a "
            "proof that no Lyapunov function of this degree exists)",
            build_time_s=timer.build,
            solve_time_s=timer.solve,
        )
    if not status.startswith("optimal"):
        return LyapunovSearch(
            "numerical",
            f"solver failed at degree {degree}",
            None,
            None,
            (cert,),
            f"solver status: {status}",
            timer.build,
            timer.solve,
        )
    coeffs = cert.free_values[v_block.start : v_block.start + v_block.size]
    certs = [cert]
    vpoly = Polynomial(n, {m: Fraction(float(c)) for m, c in zip(basis, coeffs, strict=True)})

    def proved(v: Polynomial) -> LyapunovSearch:
        return LyapunovSearch(
            "proved",
            f"Lyapunov function of degree {degree} found and validated ({where})",
            v.to_sx(x),
            v,
            tuple(certs),
            "",
            timer.build,
            timer.solve,
        )

    if cert.proved:
        return proved(vpoly)
    # Degenerate feasible sets (coefficients forced to exactly zero) leave IPM noise in V. Shrink the
    # monomial basis of V to the coefficients that matter, re-solve with an interior (maximum Gram
    # margin) objective, and validate; Newton pruning then removes the structurally zero Gram directions.
    scale = float(np.max(np.abs(coeffs))) if len(coeffs) else 0.0
    for rel in (1e-6, 1e-4, 1e-3, 1e-2):
        sub = [m for m, c in zip(basis, coeffs, strict=True) if abs(c) > rel * scale]
        if not sub:
            break
        prog = SOSProgram(n, basis_method)
        v_lin, v_block = prog.new_free_poly(sub, "V")
        add_domain_sos(prog, v_lin - margin, gs, hs, "V_pd", multiplier_degree)
        add_domain_sos(prog, -v_lin.lie_derivative(fp) - margin, gs, hs, "Vdot_nd", multiplier_degree)
        c_sub, _ = solve_and_validate(prog, timer, f"V >= eps|x|^2 and V' <= -eps|x|^2 {where}", solver)
        certs.append(c_sub)
        if not c_sub.solver_status.startswith("optimal"):
            continue
        vals = c_sub.exact_free_values[v_block.start : v_block.start + v_block.size]
        vpoly = Polynomial(n, dict(zip(sub, vals, strict=True)))
        if c_sub.proved:
            return proved(vpoly)
    v_sx = vpoly.to_sx(x)
    cert = certs[-1]
    return LyapunovSearch(
        "numerical",
        f"candidate of degree {degree} not validated",
        v_sx,
        vpoly,
        (cert,),
        cert.reason,
        timer.build,
        timer.solve,
    )
