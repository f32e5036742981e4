"""Checking a Lyapunov candidate: validated SOS certificates of its conditions and a falsifier.

Every "proved" verdict comes from a certificate validated by :mod:`workbench.lyapunov.certificate` (exact
residuals and rigorous eigenvalue margins), never from a solver status. Certificates are for the
polynomial system with the float64 constants of the input taken exactly.

Statements certified
--------------------
* ``V`` positive definite on the domain ``D``: ``V - eps |x - x*|^2 - sum sigma_i g_i - sum lambda_j h_j``
  is SOS with SOS ``sigma_i``, hence ``V >= eps |x - x*|^2`` on ``D``.
* ``V'`` negative definite on ``D``: the same for ``-V' - eps |x - x*|^2`` (so ``V' < 0`` off ``x*``);
  negative semidefinite: ``-V'`` SOS on ``D`` (``V' <= 0``).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from workbench.core.tolerances import LYAPUNOV_EPSILON
from workbench.lyapunov.analysis_common import (
    SolveTimer,
    margin_polynomial,
    prepare_state,
    prepare_vector_field,
    scalar_polynomial,
    solve_and_validate,
)
from workbench.lyapunov.certificate import Certificate
from workbench.lyapunov.domain import Domain, add_domain_sos
from workbench.lyapunov.falsifier import falsify
from workbench.lyapunov.polynomial import Polynomial
from workbench.lyapunov.results import CandidateCheck, Counterexample, Verdict
from workbench.lyapunov.sos import BasisMethod, LinPoly, SOSProgram

__all__ = ["check_candidate"]

log = logging.getLogger(__name__)


def _vdot_sx(v: ca.SX, f: ca.SX, x: ca.SX) -> ca.SX:
    return ca.mtimes(ca.gradient(v, x).T, f)


def _certify_fixed(
    vp: Polynomial,
    fp: Sequence[Polynomial],
    gs: Sequence[Polynomial],
    hs: Sequence[Polynomial],
    epsilon: float,
    multiplier_degree: int | None,
    solver: str,
    basis_method: BasisMethod,
    timer: SolveTimer,
) -> tuple[Certificate, Certificate]:
    """Validated attempts at ``V >= eps|x|^2`` and ``V' <= -eps|x|^2`` on the domain (equilibrium at 0)."""
    n = vp.nvars
    margin = margin_polynomial(n, epsilon, [0.0] * n)
    where = "on the domain" if (gs or hs) else "globally"
    prog = SOSProgram(n, basis_method)
    add_domain_sos(prog, LinPoly.from_polynomial(vp - margin), gs, hs, "V_pd", multiplier_degree)
    c_pd, _ = solve_and_validate(prog, timer, f"V >= {epsilon:g} |x - x*|^2 {where}", solver)
    prog = SOSProgram(n, basis_method)
    vdot = vp.lie_derivative(fp)
    add_domain_sos(prog, LinPoly.from_polynomial(-vdot - margin), gs, hs, "Vdot_nd", multiplier_degree)
    c_nd, _ = solve_and_validate(prog, timer, f"V' <= -{epsilon:g} |x - x*|^2 {where}", solver)
    return c_pd, c_nd


def _verdict_from(
    cert: Certificate, counter: Sequence[Counterexample], kinds: Sequence[str], what: str
) -> Verdict:
    if cert.proved:
        return Verdict("proved", "", cert)
    hits = [c for c in counter if c.kind in kinds]
    if hits:
        c = hits[0]
        return Verdict(
            "refuted",
            f"{what} fails at x = {np.array(c.x)} (V = {c.V:.6g}, V' = {c.Vdot:.6g}"
            + (", exact sign)" if c.exact else ", float)"),
            cert,
        )
    return Verdict(
        "numerical", f"{what}: no validated certificate ({cert.reason}) and no counterexample", cert
    )


def check_candidate(
    V: Any,
    f: Any,
    x: Any,
    domain: Domain | None = None,
    *,
    equilibrium: Sequence[float] | None = None,
    epsilon: float = LYAPUNOV_EPSILON,
    multiplier_degree: int | None = None,
    seed: int = 0,
    n_samples: int = 2000,
    sample_radius: float | Sequence[float] = 1.0,
    solver: str = "CLARABEL",
    basis_method: BasisMethod = "prune",
) -> CandidateCheck:
    """Check a Lyapunov candidate by validated SOS certificates and by a falsifier.

    Parameters
    ----------
    V : casadi.SX
        Scalar polynomial candidate in ``x``.
    f : casadi.SX
        Vector field, same shape as ``x`` (``x' = f(x)``).
    x : casadi.SX
        State column of symbols.
    domain : Domain, optional
        Semialgebraic set on which the conditions are checked (default: everywhere).
    equilibrium : sequence of float, optional
        ``x*`` (default the origin).
    epsilon : float
        Definiteness margin: conditions are certified as ``V >= eps |x - x*|^2`` and
        ``V' <= -eps |x - x*|^2``.
    multiplier_degree : int, optional
        Degree of the S-procedure multipliers (default: matched to the target degree).
    seed, n_samples, sample_radius
        Falsifier settings (see :func:`falsify`).
    solver : str
        cvxpy solver (SCS is the fallback).
    basis_method : {"prune", "newton"}
        Gram basis reduction.

    Returns
    -------
    CandidateCheck

    Raises
    ------
    ValueError
        If ``V``, ``f``, ``x`` or the domain are badly shaped or not polynomial.
    """
    x = prepare_state(x)
    n = x.numel()
    fp = prepare_vector_field(f, x)
    vp = scalar_polynomial(V, x, "candidate V")
    dom = domain or Domain()
    gs, hs = dom.polynomials(x)
    center = [0.0] * n if equilibrium is None else [float(v) for v in equilibrium]
    if len(center) != n:
        raise ValueError(f"equilibrium has {len(center)} entries, state has {n}")
    vdot_sx = _vdot_sx(V, f, x)
    if any(c != 0.0 for c in center):
        # Work in y = x - x* so that multipliers can vanish at the equilibrium.
        vp, fp = vp.substitute_shift(center), [fi.substitute_shift(center) for fi in fp]
        gs, hs = [g.substitute_shift(center) for g in gs], [h.substitute_shift(center) for h in hs]
    vdot = vp.lie_derivative(fp)
    timer = SolveTimer()
    certs: list[Certificate] = []
    where = "on the domain" if (gs or hs) else "globally"

    c_pd, c_nd = _certify_fixed(vp, fp, gs, hs, epsilon, multiplier_degree, solver, basis_method, timer)
    certs.extend([c_pd, c_nd])

    c_nsd = c_nd
    if not c_nd.proved:
        prog = SOSProgram(n, basis_method)
        add_domain_sos(prog, LinPoly.from_polynomial(-vdot), gs, hs, "Vdot_nsd", multiplier_degree)
        c_nsd, _ = solve_and_validate(prog, timer, f"V' <= 0 {where}", solver)
        certs.append(c_nsd)

    counter = falsify(
        V, f, x, dom, equilibrium=center, seed=seed, n_samples=n_samples, sample_radius=sample_radius
    )
    for cert, name in ((c_pd, "V > 0"), (c_nd, "V' < 0")):
        if cert.proved and any(c.exact for c in counter if (c.kind == "V_nonpositive") == (name == "V > 0")):
            log.error("validated certificate for %s contradicted by an exact counterexample", name)
    pd = _verdict_from(c_pd, counter, ("V_nonpositive",), "V > 0")
    nd = _verdict_from(c_nd, counter, ("Vdot_positive", "Vdot_zero"), "V' < 0")
    nsd = _verdict_from(c_nsd, counter, ("Vdot_positive",), "V' <= 0")
    return CandidateCheck(
        V=V,
        Vdot=vdot_sx,
        positive_definite=pd,
        derivative_negative_definite=nd,
        derivative_negative_semidefinite=nsd,
        counterexamples=counter,
        certificates=tuple(certs),
        build_time_s=timer.build,
        solve_time_s=timer.solve,
    )
