"""Certificates on disk: what was proved, the SOS program that proves it, and the solver's numbers, as JSON,
re-checked later without any solver.

A certificate file states a **claim** about a polynomial system in coordinates ``y = x - x*`` centred at its
equilibrium (field ``f``, candidate ``V``, optional domain ``D = {g_i >= 0, h_j = 0}``, margin ``eps``):

* ``kind = "lyapunov"``: ``V >= eps M_V(y)`` and ``V' <= -eps M(y)`` on ``D`` (so ``V`` is a strict
  Lyapunov function there);
* ``kind = "sublevel"``: ``V >= eps M_V(y)`` on ``D`` and ``V' <= -eps M(y)`` on ``{V <= rho}`` within
  ``D`` (so, with ``D`` the whole space, the compact set ``{V <= rho}`` lies in the region of attraction),

with ``M(y) = sum_i y_i^m`` for the even order ``m`` of the lowest-order terms (``|y|^2`` for ``m = 2``). The
file holds the claim's polynomials exactly (coefficients as fractions ``"p/q"``), the SOS program (each
constraint's known part, its S-procedure terms and its Gram basis) and the solver's free values and Gram
matrices (float64, written by ``repr`` so that they read back bit for bit).

:func:`check_certificate` re-checks a loaded file in two steps, neither of which solves anything:

1. **The program is the claim.** From the claim's polynomials alone it recomputes ``V'`` and the expected
   known part of every constraint (``V - eps M_V`` and ``-V' - eps M``), and the expected S-procedure
   factors (``-g_i`` on SOS multipliers, ``-h_j`` on free ones, and ``V - rho`` on the sublevel
   multiplier); the program in the file must match them exactly (as rational polynomials).
2. **The identity holds.** :func:`workbench.lyapunov.certificate.validate` re-expands every constraint in
   exact rational arithmetic from the stored numbers and checks every Gram matrix rigorously (the same
   code that decided "proved" when the file was written).

Malformed files raise :class:`~workbench.core.errors.BadInputError` naming the file and the key.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, Literal

import numpy as np

from workbench.core.errors import BadInputError
from workbench.core.json_io import write_json_atomic
from workbench.core.tolerances import LYAPUNOV_EPSILON
from workbench.lyapunov.analysis_common import even_up
from workbench.lyapunov.certificate import Certificate, validate
from workbench.lyapunov.polynomial import (
    Polynomial,
    monomials_up_to,
    polynomial_from_sx,
    polynomials_from_sx,
)
from workbench.lyapunov.sos import BasisMethod, LinPoly, SOSProgram, SOSSolution
from workbench.lyapunov.system_file import SystemDefinition

__all__ = [
    "CERTIFICATE_FORMAT",
    "CERTIFICATE_VERSION",
    "CertificateCheck",
    "Claim",
    "SavedCertificate",
    "build_claim_program",
    "certificate_from_json",
    "certificate_to_json",
    "certify_claim",
    "check_certificate",
    "claim_for_system",
    "load_certificate",
    "margin_sum",
    "save_certificate",
]

#: The ``format`` field of every certificate file.
CERTIFICATE_FORMAT = "workbench-sos-certificate"
#: The ``version`` this module writes and reads.
CERTIFICATE_VERSION = 1

ClaimKind = Literal["lyapunov", "sublevel"]


@dataclass(frozen=True, eq=False)
class Claim:
    """What a certificate states (module notes), in coordinates centred at the equilibrium.

    Attributes
    ----------
    kind : {"lyapunov", "sublevel"}
    state_names, state_units : tuple of str
    equilibrium : tuple of float
        ``x*`` (the claim's polynomials are in ``y = x - x*``).
    field : tuple of Polynomial
        ``f(x* + y)``.
    V : Polynomial
        ``V(x* + y)``.
    epsilon : float
        Margin ``eps``.
    v_order, vdot_order : int
        Even orders of the margins ``M_V`` and ``M``.
    rho : float or None
        The level (``"sublevel"`` only).
    inequalities, equalities : tuple of Polynomial
        The domain, centred.
    system : dict
        Provenance: the system's name, file and parameter values (not checked).
    """

    kind: ClaimKind
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    equilibrium: tuple[float, ...]
    field: tuple[Polynomial, ...]
    V: Polynomial
    epsilon: float
    v_order: int = 2
    vdot_order: int = 2
    rho: float | None = None
    inequalities: tuple[Polynomial, ...] = ()
    equalities: tuple[Polynomial, ...] = ()
    system: dict[str, Any] | None = None

    @property
    def text(self) -> str:
        """The claim in words."""
        n = len(self.state_names)
        mv = "|y|^2" if self.v_order == 2 else f"sum y_i^{self.v_order}"
        md = "|y|^2" if self.vdot_order == 2 else f"sum y_i^{self.vdot_order}"
        where = " on the domain" if (self.inequalities or self.equalities) else ""
        y = f"y = x - x* ({n} states)"
        if self.kind == "lyapunov":
            return f"V >= {self.epsilon:g} {mv} and V' <= -{self.epsilon:g} {md}{where}, {y}"
        return (
            f"V >= {self.epsilon:g} {mv}{where} and V' <= -{self.epsilon:g} {md} on {{V <= {self.rho!r}}}"
            f"{where}, {y}"
        )


@dataclass(frozen=True, eq=False)
class SavedCertificate:
    """A claim with the program that proves it and the solver's numbers."""

    claim: Claim
    program: SOSProgram
    solution: SOSSolution
    description: str = ""


@dataclass(frozen=True, eq=False)
class CertificateCheck:
    """Outcome of :func:`check_certificate`: ``holds`` only if the program is the claim and it validated."""

    holds: bool
    reason: str
    claim: Claim
    certificate: Certificate | None


def margin_sum(nvars: int, order: int, epsilon: float) -> Polynomial:
    """``eps sum_i y_i^order`` exactly (``order`` even, >= 2)."""
    out = Polynomial(nvars, {})
    for i in range(nvars):
        out = out + Polynomial.variable(nvars, i) ** order
    return out * Fraction(epsilon)


def _expected(claim: Claim) -> dict[str, tuple[Polynomial, list[Polynomial], list[Polynomial]]]:
    """Constraint name to (known part, SOS-multiplier factors, free-multiplier factors) the claim implies."""
    n = len(claim.state_names)
    vdot = claim.V.lie_derivative(list(claim.field))
    gs = [-g for g in claim.inequalities]
    hs = [-h for h in claim.equalities]
    out = {"V_pd": (claim.V - margin_sum(n, claim.v_order, claim.epsilon), list(gs), list(hs))}
    target = -vdot - margin_sum(n, claim.vdot_order, claim.epsilon)
    if claim.kind == "lyapunov":
        out["Vdot_nd"] = (target, list(gs), list(hs))
    else:
        assert claim.rho is not None
        out["sublevel"] = (target, [claim.V - Fraction(claim.rho), *gs], list(hs))
    return out


def build_claim_program(
    claim: Claim,
    multiplier_degree: int | None = None,
    basis_method: BasisMethod = "prune",
    only: str | None = None,
) -> SOSProgram:
    """The SOS program whose validated solution proves ``claim``.

    S-procedure multipliers are sized as in :func:`workbench.lyapunov.domain.add_domain_sos`; an SOS
    multiplier has no terms below the constraint's margin order ``m`` (its basis starts at degree ``m/2``),
    since the constraint vanishes to that order at the equilibrium and lower terms would force a singular
    Gram matrix (no interior point to round to). ``only`` builds one constraint (same block names).
    """
    n = len(claim.state_names)
    prog = SOSProgram(n, basis_method)
    for name, (known, sos_f, free_f) in _expected(claim).items():
        if only is not None and name != only:
            continue
        expr = LinPoly.from_polynomial(known)
        low = (claim.v_order if name == "V_pd" else claim.vdot_order) // 2
        dtop = even_up(
            max([max(known.degree, 0)] + [g.degree + 2 * low for g in sos_f] + [h.degree for h in free_f])
        )
        for i, g in enumerate(sos_f):
            dg = multiplier_degree if multiplier_degree is not None else dtop - g.degree
            basis = monomials_up_to(n, max(dg // 2, low), low)
            sigma, _ = prog.new_sos_poly(basis, f"sigma_{name}_{i}")
            expr = expr + sigma.times(g)
        for j, h in enumerate(free_f):
            dh = multiplier_degree if multiplier_degree is not None else dtop - h.degree
            lam, _ = prog.new_free_poly(monomials_up_to(n, max(dh, 0)), f"lambda_{name}_{j}")
            expr = expr + lam.times(h)
        prog.add_sos(expr, name)
    return prog


def certify_claim(
    claim: Claim,
    solver: str = "CLARABEL",
    multiplier_degree: int | None = None,
    basis_method: BasisMethod = "prune",
) -> tuple[SavedCertificate, Certificate]:
    """Build, solve and validate the program of ``claim``.

    Each constraint is solved on its own, maximising its own Gram margin (a common margin would be held to
    zero by the tightest constraint and leave every rounded Gram matrix on the boundary); the values are
    then put together and the whole program is validated at once.

    Returns
    -------
    saved : SavedCertificate
        Ready for :func:`save_certificate` (save it only if ``certificate.proved``).
    certificate : Certificate
        The validation.
    """
    prog = build_claim_program(claim, multiplier_degree, basis_method)
    free = np.zeros(sum(b.size for b in prog.free_blocks))
    grams = [np.zeros((g.size, g.size)) for g in prog.gram_blocks]
    statuses: list[str] = []
    solver_used = solver
    t_build = t_solve = t_solver = 0.0
    for con in prog.constraints:
        sub = build_claim_program(claim, multiplier_degree, basis_method, only=con.name)
        sub.maximize_gram_margin(1.0)
        sol = sub.solve(solver=solver)
        statuses.append(sol.status)
        solver_used = sol.solver
        t_build, t_solve, t_solver = (
            t_build + sol.assembly_time_s,
            t_solve + sol.solve_time_s,
            t_solver + sol.solver_time_s,
        )
        fb = {b.name: b for b in prog.free_blocks}
        for b in sub.free_blocks:
            free[fb[b.name].start : fb[b.name].start + b.size] = sol.free_values[b.start : b.start + b.size]
        gb = {g.name: g for g in prog.gram_blocks}
        for g in sub.gram_blocks:
            grams[gb[g.name].index] = sol.gram_values[g.index]
    bad = [s_ for s_ in statuses if s_ not in ("optimal", "optimal_inaccurate")]
    status = bad[0] if bad else ("optimal_inaccurate" if "optimal_inaccurate" in statuses else "optimal")
    combined = SOSSolution(status, solver_used, None, free, tuple(grams), t_build, t_solve, t_solver, 0)
    cert = validate(prog, combined, claim.text)
    return SavedCertificate(claim, prog, combined, claim.text), cert


# -- JSON -----------------------------------------------------------------------------------------------
def _frac_text(c: Fraction) -> str:
    return str(c.numerator) if c.denominator == 1 else f"{c.numerator}/{c.denominator}"


def _poly_json(p: Polynomial) -> list[list[Any]]:
    return [[list(m), _frac_text(c)] for m, c in sorted(p.terms.items())]


def certificate_to_json(saved: SavedCertificate, proved: bool | None = None) -> dict[str, Any]:
    """The JSON document of a certificate (module notes)."""
    c, prog, sol = saved.claim, saved.program, saved.solution
    expected = _expected(c)
    constraints = []
    for con in prog.constraints:
        if con.gram is None or con.name not in expected:
            raise ValueError(f"constraint {con.name} is not one of a {c.kind} claim")
        if con.extra:
            raise ValueError(f"constraint {con.name}: a block-diagonal Gram matrix has no file format yet")
        free_terms = []
        for t, h in zip(con.expr.free_terms, expected[con.name][2], strict=True):
            basis = [_divide_monomial(p, h) for p in t.polys]
            if any(m is None for m in basis):
                raise ValueError(f"constraint {con.name}: a free multiplier is not lambda(y) times {h!r}")
            free_terms.append(
                {
                    "block": t.block.name,
                    "basis": [list(m) for m in basis if m is not None],
                    "factor": _poly_json(h),
                }
            )
        constraints.append(
            {
                "name": con.name,
                "known": _poly_json(con.expr.known),
                "sos_terms": [
                    {
                        "block": gt.block.name,
                        "basis": [list(m) for m in gt.block.basis],
                        "factor": _poly_json(gt.multiplier),
                    }
                    for gt in con.expr.gram_terms
                ],
                "free_terms": free_terms,
                "gram_basis": [list(m) for m in con.gram.basis],
            }
        )
    grams = {b.name: sol.gram_values[b.index] for b in prog.gram_blocks}
    free = {b.name: sol.free_values[b.start : b.start + b.size] for b in prog.free_blocks}
    return {
        "format": CERTIFICATE_FORMAT,
        "version": CERTIFICATE_VERSION,
        "claim": {
            "kind": c.kind,
            "text": c.text,
            "states": [{"name": n, "unit": u} for n, u in zip(c.state_names, c.state_units, strict=True)],
            "equilibrium": list(c.equilibrium),
            "field": [_poly_json(p) for p in c.field],
            "V": _poly_json(c.V),
            "epsilon": c.epsilon,
            "v_order": c.v_order,
            "vdot_order": c.vdot_order,
            "rho": c.rho,
            "inequalities": [_poly_json(p) for p in c.inequalities],
            "equalities": [_poly_json(p) for p in c.equalities],
            "system": c.system or {},
        },
        "program": {"nvars": prog.nvars, "constraints": constraints},
        "solution": {
            "solver": sol.solver,
            "status": sol.status,
            "free_values": {k: [float(v) for v in vals] for k, vals in free.items()},
            "gram_values": {k: np.asarray(g, dtype=np.float64).tolist() for k, g in grams.items()},
        },
        "validated_when_saved": proved,
    }


def _divide_monomial(p: Polynomial, factor: Polynomial) -> tuple[int, ...] | None:
    """``m`` with ``p = y^m * factor`` exactly, or None."""
    if factor.is_zero() or p.is_zero() or len(p.terms) != len(factor.terms):
        return None
    lead_f = max(factor.terms)
    lead_p = max(p.terms)
    m = tuple(a - b for a, b in zip(lead_p, lead_f, strict=True))
    if any(v < 0 for v in m):
        return None
    shifted = {tuple(a + b for a, b in zip(k, m, strict=True)): c for k, c in factor.terms.items()}
    return m if shifted == dict(p.terms) else None


def save_certificate(saved: SavedCertificate, path: str | Path, proved: bool = True) -> Path:
    """Write the certificate as strict JSON, atomically (``BadInputError`` if the path cannot be written)."""
    return write_json_atomic(path, certificate_to_json(saved, proved))


# -- loading --------------------------------------------------------------------------------------------
class _Doc:
    def __init__(self, origin: str) -> None:
        self.origin = origin

    def fail(self, key: str, message: str) -> BadInputError:
        return BadInputError(f"{self.origin}: {key}: {message}")

    def get(self, obj: Any, key: str, where: str, kind: type | tuple[type, ...]) -> Any:
        if not isinstance(obj, dict) or key not in obj:
            raise self.fail(f"{where}.{key}", "missing")
        v = obj[key]
        if not isinstance(v, kind) or (isinstance(v, bool) and kind is not bool):
            raise self.fail(
                f"{where}.{key}", f"expected {getattr(kind, '__name__', kind)}, got {type(v).__name__}"
            )
        return v

    def number(self, v: Any, where: str) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
            raise self.fail(where, f"expected a finite number, got {v!r}")
        return float(v)

    def fraction(self, v: Any, where: str) -> Fraction:
        if not isinstance(v, str) or len(v) > 20_000:
            raise self.fail(where, f"expected a fraction text 'p/q', got {str(v)[:40]!r}")
        try:
            return Fraction(v)
        except (ValueError, ZeroDivisionError):
            raise self.fail(where, f"expected a fraction text 'p/q', got {v[:40]!r}") from None

    def monomial(self, v: Any, n: int, where: str) -> tuple[int, ...]:
        if (
            not isinstance(v, list)
            or len(v) != n
            or not all(isinstance(k, int) and not isinstance(k, bool) and 0 <= k <= 1000 for k in v)
        ):
            raise self.fail(where, f"expected {n} non-negative exponents, got {str(v)[:60]}")
        return tuple(v)

    def poly(self, v: Any, n: int, where: str) -> Polynomial:
        if not isinstance(v, list):
            raise self.fail(where, "expected a list of [exponents, coefficient] terms")
        terms: dict[tuple[int, ...], Fraction] = {}
        for i, t in enumerate(v):
            if not isinstance(t, list) or len(t) != 2:
                raise self.fail(f"{where}[{i}]", "expected [exponents, 'p/q']")
            m = self.monomial(t[0], n, f"{where}[{i}][0]")
            if m in terms:
                raise self.fail(f"{where}[{i}]", f"monomial {list(m)} appears twice")
            terms[m] = self.fraction(t[1], f"{where}[{i}][1]")
        return Polynomial(n, terms)


def load_certificate(path: str | Path) -> SavedCertificate:
    """Read a certificate file and rebuild its claim, program and solution (no solving).

    Raises
    ------
    BadInputError
        Unreadable or malformed file, naming the file and the key.
    """
    p = Path(path)
    origin = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BadInputError(f"{p}: no such certificate file") from None
    except IsADirectoryError:
        raise BadInputError(f"{p}: is a directory, expected a certificate file (.json)") from None
    except UnicodeDecodeError as err:
        raise BadInputError(f"{p}: not UTF-8 text ({err.reason} at byte {err.start})") from None
    except OSError as err:
        raise BadInputError(f"{p}: cannot be read ({err.strerror})") from None
    try:
        data = json.loads(text, parse_constant=lambda c: _reject_constant(origin, c))
    except json.JSONDecodeError as err:
        raise BadInputError(
            f"{p}: not valid JSON: {err.msg} at line {err.lineno} column {err.colno}"
        ) from None
    except RecursionError:
        raise BadInputError(f"{p}: JSON nested too deeply") from None
    return certificate_from_json(data, origin)


def _reject_constant(origin: str, c: str) -> Any:
    raise BadInputError(f"{origin}: {c} is not JSON (strict JSON has no NaN or Infinity)")


def certificate_from_json(data: Any, origin: str = "<certificate>") -> SavedCertificate:
    """:func:`load_certificate` on parsed JSON (``BadInputError`` naming the key when malformed)."""
    d = _Doc(origin)
    if not isinstance(data, dict):
        raise d.fail("$", "expected a JSON object")
    if data.get("format") != CERTIFICATE_FORMAT:
        raise d.fail("$.format", f"expected {CERTIFICATE_FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != CERTIFICATE_VERSION:
        raise d.fail("$.version", f"expected {CERTIFICATE_VERSION}, got {data.get('version')!r}")
    c = d.get(data, "claim", "$", dict)
    kind = d.get(c, "kind", "$.claim", str)
    if kind not in ("lyapunov", "sublevel"):
        raise d.fail("$.claim.kind", f"expected 'lyapunov' or 'sublevel', got {kind!r}")
    states = d.get(c, "states", "$.claim", list)
    if not states or len(states) > 100:
        raise d.fail("$.claim.states", "expected 1 to 100 states")
    names = tuple(d.get(s, "name", f"$.claim.states[{i}]", str) for i, s in enumerate(states))
    units = tuple(d.get(s, "unit", f"$.claim.states[{i}]", str) for i, s in enumerate(states))
    n = len(names)
    eq = d.get(c, "equilibrium", "$.claim", list)
    if len(eq) != n:
        raise d.fail("$.claim.equilibrium", f"expected {n} numbers")
    field_ = d.get(c, "field", "$.claim", list)
    if len(field_) != n:
        raise d.fail("$.claim.field", f"expected {n} polynomials (one per state)")
    rho_raw = c.get("rho")
    rho = None if rho_raw is None else d.number(rho_raw, "$.claim.rho")
    if kind == "sublevel" and rho is None:
        raise d.fail("$.claim.rho", "a sublevel claim needs a finite level rho")
    orders = []
    for key in ("v_order", "vdot_order"):
        o = d.get(c, key, "$.claim", int)
        if o < 2 or o % 2 or o > 64:
            raise d.fail(f"$.claim.{key}", f"expected an even order from 2 to 64, got {o}")
        orders.append(o)
    eps = d.number(d.get(c, "epsilon", "$.claim", (int, float)), "$.claim.epsilon")
    if eps <= 0:
        raise d.fail("$.claim.epsilon", f"the margin must be positive, got {eps!r}")
    claim = Claim(
        kind=kind,
        state_names=names,
        state_units=units,
        equilibrium=tuple(d.number(v, f"$.claim.equilibrium[{i}]") for i, v in enumerate(eq)),
        field=tuple(d.poly(v, n, f"$.claim.field[{i}]") for i, v in enumerate(field_)),
        V=d.poly(d.get(c, "V", "$.claim", list), n, "$.claim.V"),
        epsilon=eps,
        v_order=orders[0],
        vdot_order=orders[1],
        rho=rho,
        inequalities=tuple(
            d.poly(v, n, f"$.claim.inequalities[{i}]") for i, v in enumerate(c.get("inequalities", []))
        ),
        equalities=tuple(
            d.poly(v, n, f"$.claim.equalities[{i}]") for i, v in enumerate(c.get("equalities", []))
        ),
        system=c.get("system") if isinstance(c.get("system"), dict) else {},
    )
    prog_j = d.get(data, "program", "$", dict)
    if d.get(prog_j, "nvars", "$.program", int) != n:
        raise d.fail("$.program.nvars", f"expected {n} (the number of states)")
    sol_j = d.get(data, "solution", "$", dict)
    free_vals = d.get(sol_j, "free_values", "$.solution", dict)
    gram_vals = d.get(sol_j, "gram_values", "$.solution", dict)
    prog = SOSProgram(n)
    free_list: list[float] = []
    gram_list: list[Any] = []
    used: set[str] = set()

    def block_name(t: Any, where: str) -> str:
        name = d.get(t, "block", where, str)
        if name in used:
            raise d.fail(f"{where}.block", f"block {name!r} is used twice")
        used.add(name)
        return name

    def gram_matrix(name: str, size: int, where: str) -> Any:
        g = gram_vals.get(name)
        if (
            not isinstance(g, list)
            or len(g) != size
            or not all(isinstance(r, list) and len(r) == size for r in g)
        ):
            raise d.fail(f"$.solution.gram_values.{name}", f"expected a {size} x {size} matrix ({where})")
        return np.array(
            [[d.number(v, f"$.solution.gram_values.{name}") for v in r] for r in g], dtype=np.float64
        )

    constraints = d.get(prog_j, "constraints", "$.program", list)
    for ci, con in enumerate(constraints):
        w = f"$.program.constraints[{ci}]"
        name = d.get(con, "name", w, str)
        expr = LinPoly.from_polynomial(d.poly(d.get(con, "known", w, list), n, f"{w}.known"))
        for ti, t in enumerate(d.get(con, "sos_terms", w, list)):
            tw = f"{w}.sos_terms[{ti}]"
            bn = block_name(t, tw)
            basis = [d.monomial(m, n, f"{tw}.basis") for m in d.get(t, "basis", tw, list)]
            sigma, _ = prog.new_sos_poly(basis, bn)
            gram_list.append(gram_matrix(bn, len(basis), tw))
            expr = expr + sigma.times(d.poly(d.get(t, "factor", tw, list), n, f"{tw}.factor"))
        for ti, t in enumerate(d.get(con, "free_terms", w, list)):
            tw = f"{w}.free_terms[{ti}]"
            bn = block_name(t, tw)
            basis = [d.monomial(m, n, f"{tw}.basis") for m in d.get(t, "basis", tw, list)]
            lam, _ = prog.new_free_poly(basis, bn)
            vals = free_vals.get(bn)
            if not isinstance(vals, list) or len(vals) != len(basis):
                raise d.fail(f"$.solution.free_values.{bn}", f"expected {len(basis)} numbers")
            free_list.extend(d.number(v, f"$.solution.free_values.{bn}") for v in vals)
            expr = expr + lam.times(d.poly(d.get(t, "factor", tw, list), n, f"{tw}.factor"))
        gname = f"Q_{name}"
        if gname in used:
            raise d.fail(f"{w}.name", f"constraint {name!r} appears twice")
        used.add(gname)
        gbasis = [d.monomial(m, n, f"{w}.gram_basis") for m in d.get(con, "gram_basis", w, list)]
        prog.add_sos(expr, name, basis=gbasis)
        gram_list.append(gram_matrix(gname, len(gbasis), w))
    sol = SOSSolution(
        status=str(sol_j.get("status", "optimal")),
        solver=str(sol_j.get("solver", "unknown")),
        objective=None,
        free_values=np.array(free_list, dtype=np.float64),
        gram_values=tuple(gram_list),
        assembly_time_s=0.0,
        solve_time_s=0.0,
        solver_time_s=0.0,
        n_rows=0,
    )
    return SavedCertificate(claim, prog, sol, claim.text)


def _same(p: Polynomial, q: Polynomial) -> bool:
    return dict(p.terms) == dict(q.terms)


def check_certificate(saved: SavedCertificate) -> CertificateCheck:
    """Re-check a certificate without solving: the program is the claim's, and it validates (module notes)."""
    claim, prog = saved.claim, saved.program
    expected = _expected(claim)
    got = {con.name: con for con in prog.constraints}
    if set(got) != set(expected) or len(prog.constraints) != len(expected):
        return CertificateCheck(
            False,
            f"the program's constraints {sorted(got)} are not those of a {claim.kind} claim "
            f"{sorted(expected)}",
            claim,
            None,
        )
    for name, (known, sos_f, free_f) in expected.items():
        con = got[name]
        if not _same(con.expr.known, known):
            return CertificateCheck(
                False, f"constraint {name}: its known part is not the claim's", claim, None
            )
        mults = [gt.multiplier for gt in con.expr.gram_terms]
        if len(mults) != len(sos_f) or not all(_same(a, b) for a, b in zip(mults, sos_f, strict=True)):
            return CertificateCheck(
                False, f"constraint {name}: its SOS multiplier factors are not the claim's", claim, None
            )
        frees = con.expr.free_terms
        if len(frees) != len(free_f):
            return CertificateCheck(
                False, f"constraint {name}: its free multipliers are not the claim's", claim, None
            )
        for t, h in zip(frees, free_f, strict=True):
            if any(_divide_monomial(p, h) is None for p in t.polys):
                return CertificateCheck(
                    False,
                    f"constraint {name}: a free multiplier is not a polynomial times the claim's factor",
                    claim,
                    None,
                )
    cert = validate(prog, saved.solution, claim.text)
    if not cert.proved:
        return CertificateCheck(False, f"exact validation failed: {cert.reason}", claim, cert)
    return CertificateCheck(True, "", claim, cert)


def claim_for_system(
    system: SystemDefinition,
    V: Any,
    kind: ClaimKind,
    *,
    rho: float | None = None,
    epsilon: float = LYAPUNOV_EPSILON,
    centred: bool = False,
) -> Claim:
    """The claim about a loaded system file's field, its domain and a candidate ``V`` (an ``SX`` in the
    system's states), centred at the system's equilibrium; the margins follow the lowest-order terms of
    ``V`` and ``V'``. With ``centred``, ``V`` is already a function of the deviation ``y = x - x*`` (in
    the same symbols), as the analyses of a centred field return it.

    Raises
    ------
    BadInputError
        ``V`` is not polynomial in the states, or a sublevel claim has no finite positive ``rho``.
    """
    x = system.x
    try:
        field_c = polynomials_from_sx(system.centred(system.f), x, system.limits)
        vp = polynomial_from_sx(V if centred else system.centred(V), x, system.limits)
        dom = system.domain
        gs = (
            [polynomial_from_sx(system.centred(g), x, system.limits) for g in dom.inequalities] if dom else []
        )
        hs = [polynomial_from_sx(system.centred(h), x, system.limits) for h in dom.equalities] if dom else []
    except ValueError as err:
        raise BadInputError(f"{system.origin}: {err}") from err
    if kind == "sublevel" and (rho is None or not math.isfinite(rho) or rho <= 0):
        raise BadInputError(f"a sublevel claim needs a finite level rho > 0, got {rho!r}")
    vdot = vp.lie_derivative(field_c)
    return Claim(
        kind=kind,
        state_names=system.state_names,
        state_units=system.state_units,
        equilibrium=system.equilibrium,
        field=tuple(field_c),
        V=vp,
        epsilon=float(epsilon),
        v_order=max(2, even_up(vp.min_degree)),
        vdot_order=max(2, even_up(vdot.min_degree)),
        rho=None if kind == "lyapunov" else float(rho),  # type: ignore[arg-type]
        inequalities=tuple(gs),
        equalities=tuple(hs),
        system={"name": system.name, "file": system.origin, "parameters": dict(system.parameters)},
    )
