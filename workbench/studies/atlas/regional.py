"""Regional results of the torque atlas: sets proved to lie in the region of attraction of the equilibrium.

* the closed-form Lyapunov function ``V_a = 1/2 |m - sigma n|^2 + 1/2 |m - e s|^2``
  (:func:`analytic_lyapunov_matrix`), whose derivative is exactly ``-r |m - sigma n|^2 - (e0 s - r)
  |m - e s|^2``, and its analytic region ``V_a < (sqrt(1-r^2) - sigma)^2 / 4`` for ``r < 1``
  (:func:`analytic_roa_level`);
* the analytic capture sets ``{|m| <= R, |m - e s| <= delta}`` (:func:`capture_sets`);
* SOS regions of attraction of a quadratic candidate on the unit sphere and hemisphere, validated in exact
  arithmetic by :mod:`workbench.lyapunov` (:func:`sos_region_of_attraction`), searched below the sampled
  upper bound :func:`sampled_level_bound`.

Coordinates are scaled (``m = mu / kv``) and shifted to the equilibrium: ``z = (m - sigma n, e - sigma n)``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import casadi as ca
import numpy as np

from workbench.core.tolerances import LYAPUNOV_EPSILON
from workbench.lyapunov import LinPoly, Polynomial, SOSProgram, monomials_up_to, polynomial_from_sx, validate
from workbench.lyapunov.level_search import largest_certified_level
from workbench.lyapunov.sign_symmetry import SignSymmetry, checked_symmetry
from workbench.lyapunov.sos import newton_basis
from workbench.studies.atlas.numbers import TORQUE_AXIS

__all__ = [
    "SOSRegion",
    "analytic_identity_region",
    "analytic_lyapunov_matrix",
    "analytic_roa_level",
    "capture_sets",
    "sampled_level_bound",
    "sos_region_of_attraction",
]


def _shifted_polynomial_system(r: float, sigma: float) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """Hemisphere system in coordinates shifted to the equilibrium: ``(x, f, h, g, z)``.

    ``h = 0`` is the unit sphere written without its constant term (``c^2 + sigma^2 - 1`` is not exactly 0 in
    floats; the certificate is for the sphere ``|q|^2 = c^2 + sigma^2`` with the float ``c``, ``sigma`` taken
    exactly, which the polynomial field leaves invariant), ``g = e0 >= 0`` the hemisphere, ``z = (dm, de)``.
    """
    x = ca.SX.sym("x", 7)
    c = math.sqrt(1 - sigma**2)
    n = ca.DM(TORQUE_AXIS)
    m = sigma * n + x[0:3]
    e0 = c + x[3]
    e = sigma * n + x[4:7]
    u = m - e
    f = ca.vertcat(r * (sigma * n - e), -ca.dot(e, u), e0 * u + ca.cross(e, u))
    h = 2 * c * x[3] + x[3] ** 2 + 2 * sigma * x[6] + ca.sumsqr(x[4:7])
    z = ca.vertcat(x[0:3], x[4:7])
    return x, f, h, e0, z


#: The half-turn about the torque axis (``z``) as signs of ``(dm, dx0, de)``: it fixes ``p = sigma n`` and
#: commutes with the cross product, so it maps the shifted system, the sphere and the hemisphere onto
#: themselves. For an invariant ``V`` (``P`` couples x/y components only among themselves) the SOS program
#: splits into two blocks with the same certificates (:mod:`workbench.lyapunov.sign_symmetry`).
AXIS_HALF_TURN: tuple[int, ...] = (-1, -1, 1, 1, -1, -1, 1)


def half_turn_invariant(P: np.ndarray) -> bool:
    """True when ``z^T P z`` is exactly invariant under :data:`AXIS_HALF_TURN` (no x/y-z coupling)."""
    s = np.array([AXIS_HALF_TURN[i] for i in (0, 1, 2, 4, 5, 6)], dtype=float)
    return bool(np.all(np.asarray(P)[np.outer(s, s) < 0] == 0))


def half_turn_average(P: np.ndarray) -> np.ndarray:
    """The average of ``P`` over the half-turn (its x/y-z couplings set to zero).

    The linearisation ``A`` of the cell commutes with the half-turn ``G``, so if ``P`` satisfies a
    Lyapunov LMI for ``A`` so does ``G P G`` and (convexity) their average: a candidate as good, and one
    for which the SOS program is block-diagonal.
    """
    s = np.array([AXIS_HALF_TURN[i] for i in (0, 1, 2, 4, 5, 6)], dtype=float)
    out = np.array(P, dtype=float)
    out[np.outer(s, s) < 0] = 0.0
    return out


def analytic_lyapunov_matrix() -> np.ndarray:
    """``V_a = 1/2 |dm|^2 + 1/2 |dm - de|^2`` as ``z^T Q z`` with ``z = (dm, de)``."""
    i3 = np.eye(3)
    return np.block([[i3, -0.5 * i3], [-0.5 * i3, 0.5 * i3]])


def analytic_roa_level(r: float, sigma: float) -> float | None:
    """Largest level of ``V_a`` inside ``{e0 > r}``: ``(sqrt(1 - r^2) - sigma)^2 / 4`` (None if empty)."""
    if r >= 1:
        return None
    eps1 = math.sqrt(1 - r * r)
    return (eps1 - sigma) ** 2 / 4 if eps1 > sigma else None


def capture_sets(r: float, sigma: float) -> list[tuple[float, float]]:
    """Analytic capture sets ``T = {|m| <= R, |m - e s| <= delta}`` proved to lie in the region of attraction.

    ``T`` is forward invariant when ``R > sigma + delta`` (``|m|`` decreases on ``|m| = R``) and
    ``sqrt(1 - (R+delta)^2) > r (1 + (sigma + R)/delta)`` (``|u|`` decreases on ``|u| = delta``), and on ``T``
    ``V_a' = -r|dm|^2 - (e0 - r)|u|^2 <= 0`` with equality only at the equilibrium (LaSalle). Returns the
    valid
    ``(R, delta)`` pairs of a fixed search grid (with a 1 % margin on each inequality).
    """
    out: list[tuple[float, float]] = []
    for R in (0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 0.97, 0.99, 0.995, 0.998):
        best: tuple[float, float] | None = None
        for delta in (0.3, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001):
            if R + delta >= 1 or R <= 1.01 * (sigma + delta):
                continue
            if math.sqrt(1 - (R + delta) ** 2) > 1.01 * r * (1 + (sigma + R) / delta):
                best = (R, delta)
                break
        if best is not None:
            out.append(best)
    return out


@dataclass(frozen=True)
class SOSRegion:
    """A validated (or not) SOS region of attraction ``{z^T P z <= rho}`` (scaled coordinates).

    Attributes
    ----------
    candidate : str
        ``"lmi"`` or ``"analytic"``.
    P : numpy.ndarray
    rho : float
        Largest validated level (0 if none).
    validated : bool
    ball_radius : float
        Radius of the largest ball about the equilibrium (in ``(m, e)``) inside the region.
    inside_hemisphere : bool
        The region's ``e``-projection lies in ``|e| < 1``, so it never meets ``e0 = 0``.
    n_solves : int
    solve_time_s : float
    rho_tried : tuple of (float, bool)
    method : str
        ``"sos"`` (:func:`sos_region_of_attraction`) or ``"identity"`` (:func:`analytic_identity_region`).
    note : str
        Why the last failed level failed (the exact check's reason, with the solver's Gram margin).
    """

    candidate: str
    P: np.ndarray
    rho: float
    validated: bool
    ball_radius: float
    inside_hemisphere: bool
    n_solves: int
    solve_time_s: float
    rho_tried: tuple[tuple[float, bool], ...] = ()
    method: str = "sos"
    note: str = ""


def _max_e_norm(P: np.ndarray, rho: float, sigma: float) -> float:
    """Upper bound on ``|e|`` over ``{z^T P z <= rho}``: ``sigma + sqrt(rho lambda_max((P^-1)_ee))``."""
    Pinv = np.linalg.inv(P)
    return sigma + math.sqrt(rho * float(np.linalg.eigvalsh(Pinv[3:6, 3:6])[-1])) * (1 + 1e-9)


def sos_region_of_attraction(
    r: float,
    sigma: float,
    P: np.ndarray,
    candidate: str,
    levels: Sequence[float] | None = None,
    rho_hi: float | None = None,
    steps: int = 4,
) -> SOSRegion:
    """SOS region of attraction of ``V = z^T P z`` on the unit sphere and hemisphere, validated by the engine.

    For a fixed level ``rho`` the program is ``-V' - eps |z|^2 - s1 (rho - V) - s2 e0 - lam h`` SOS (``s1``,
    ``s2`` SOS quadratic forms, ``lam`` free quadratic), which proves ``V' <= -eps |z|^2`` on
    ``{V <= rho} cap S^3 cap {e0 >= 0}``; :func:`workbench.lyapunov.validate` re-checks it in exact
    arithmetic.
    The margin is ``eps = LYAPUNOV_EPSILON min(1, r)``. ``levels`` are tried in order (stop at the first
    failure) or, if None, :func:`workbench.lyapunov.level_search.largest_certified_level` makes ``steps``
    solves on ``(0, rho_hi]``: first ``rho_hi / 2``, then 0.6 of the way up the bracket after a success and
    a third of the way after a failure. The level set is accepted only if it stays in ``|e| < 1``.
    """
    x, f, h, g, z = _shifted_polynomial_system(r, sigma)
    V = ca.mtimes([z.T, ca.DM(P), z])
    vdot = ca.mtimes(ca.gradient(V, x).T, f)
    vp = polynomial_from_sx(V, x)
    vdp = polynomial_from_sx(vdot, x)
    hp = polynomial_from_sx(h, x)
    gp = polynomial_from_sx(g, x)
    # The decrease margin is scaled to the slow rate r (V' = -r|dm|^2 - ... for V_a): any eps > 0 proves
    # strict decrease, and eps > r would make the heavily damped cells infeasible by construction.
    marg = polynomial_from_sx(LYAPUNOV_EPSILON * min(1.0, r) * ca.sumsqr(z), x)
    n = 7
    tried: list[tuple[float, bool]] = []
    notes: list[str] = []
    t_solve = 0.0
    sym: SignSymmetry | None = None
    if half_turn_invariant(P):
        fixed = {"V": vp, "V'": vdp, "the sphere": hp, "e0": gp, "the margin": marg}
        sym = checked_symmetry(n, [AXIS_HALF_TURN], fixed)

    def sos_multiplier(prog: SOSProgram, name: str) -> LinPoly:
        basis = monomials_up_to(n, 1, 1)
        if sym is None:
            return prog.new_sos_poly(basis, name)[0]
        parts = [prog.new_sos_poly(b, f"{name}_c{k}")[0] for k, b in enumerate(sym.split(basis))]
        return parts[0] + parts[1] if len(parts) == 2 else parts[0]

    def attempt(rho: float) -> bool:
        nonlocal t_solve
        prog = SOSProgram(n)
        s1 = sos_multiplier(prog, "s1")
        s2 = sos_multiplier(prog, "s2")
        free = monomials_up_to(n, 2, 0)
        lam, _ = prog.new_free_poly(free if sym is None else sym.invariant(free), "lam")
        expr = (
            LinPoly.from_polynomial(-vdp - marg)
            - s1.times(Polynomial.constant(n, Fraction(rho)) - vp)
            - s2.times(gp)
            - lam.times(hp)
        )
        if sym is None:
            prog.add_sos(expr, "roa")
        else:
            basis = newton_basis(expr.structural_support(), n, prog.basis_method)
            prog.add_sos(expr, "roa", blocks=sym.split(basis))
        prog.maximize_gram_margin(1.0)
        t0 = time.perf_counter()
        sol = prog.solve()
        cert = validate(prog, sol, f"V' <= -eps|z|^2 on {{V <= {rho!r}}} cap S^3 cap {{e0 >= 0}}")
        t_solve += time.perf_counter() - t0
        ok = cert.proved and _max_e_norm(P, rho, sigma) < 1.0
        tried.append((rho, bool(ok)))
        if not ok:
            notes.append(
                f"level {rho:.4g}: solver Gram margin "
                f"{sol.objective if sol.objective is not None else float('nan'):.3g} "
                f"(eps = {LYAPUNOV_EPSILON * min(1.0, r):.3g}); {cert.reason or 'outside |e| < 1'}"
            )
        return ok

    best = 0.0
    if levels is not None:
        for rho in levels:
            if attempt(rho):
                best = max(best, rho)
            else:
                break
    else:
        # level search below the sampled upper bound: 1/2, then up (success) or down (failure)
        best = largest_certified_level(
            attempt,
            hi=rho_hi if rho_hi is not None else 1.0,
            try_hi=False,
            steps=steps,
            first=0.5,
            after_success=0.6,
            after_failure=Fraction(1, 3),
        ).level
    lmax = float(np.linalg.eigvalsh(P)[-1])
    ball = math.sqrt(best / lmax) * (1 - 1e-12) if best > 0 else 0.0
    return SOSRegion(
        candidate,
        P,
        best,
        best > 0,
        ball,
        best > 0 and _max_e_norm(P, best, sigma) < 1.0,
        len(tried),
        t_solve,
        tuple(tried),
        "sos",
        notes[-1] if notes else "",
    )


def analytic_identity_region(r: float, sigma: float, rho: float) -> SOSRegion:
    """The ``V_a`` region at level ``rho`` proved by its derivative identity and a degree-2 S-procedure.

    Where ``r`` is tiny the SOS program of :func:`sos_region_of_attraction` asks the solver for a Gram
    margin far below its accuracy (the decrease ``r |dm|^2`` is of size ``r``). This proof separates the
    scales. In the shifted coordinates, with the float ``r``, ``sigma``, ``c`` taken exactly:

    1. the identity ``V_a' = -r |dm|^2 - (e0 - r) |u|^2`` (``u = dm - de``) as an equality of exact
       rational polynomials;
    2. an SOS certificate that ``e0^2 - (r + kappa)^2 - s1 (rho - V_a) - lam h`` is SOS (constants
       ``s1 >= 0`` and ``lam``, ``h = 0`` the sphere), so ``e0^2 >= (r + kappa)^2`` and, with ``e0 >= 0``,
       ``e0 >= r + kappa`` on ``K = {V_a <= rho} cap S^3 cap {e0 >= 0}``; ``kappa`` is half the analytic gap
       ``sqrt(1 - (sigma + 2 sqrt(rho))^2) - r`` (a constant ``s1`` suffices exactly below that bound);
    3. the exact inequality ``(r - 2 eps)(kappa - eps) >= eps^2``, which makes ``r |dm|^2 + kappa |u|^2 -
       eps |z|^2`` positive semidefinite (``|de|^2 = |dm - u|^2``).

    Together: ``-V_a' - eps |z|^2 >= 0`` on ``K`` with the margin ``eps = LYAPUNOV_EPSILON min(1, r)`` of
    the SOS path, the same statement. Items 1 and 2 are one program validated by
    :func:`workbench.lyapunov.validate`; item 3 is checked in fractions.
    """
    n = 7
    xs = [Polynomial.variable(n, i) for i in range(n)]
    R, S = Fraction(r), Fraction(sigma)
    c = Fraction(math.sqrt(1 - sigma**2))
    dm, de = xs[0:3], xs[4:7]
    nz = (Fraction(0), Fraction(0), Fraction(1))
    m = [dm[i] + S * nz[i] for i in range(3)]
    e = [de[i] + S * nz[i] for i in range(3)]
    e0 = xs[3] + c
    u = [m[i] - e[i] for i in range(3)]
    cross = [e[1] * u[2] - e[2] * u[1], e[2] * u[0] - e[0] * u[2], e[0] * u[1] - e[1] * u[0]]
    field_ = [
        *[(S * nz[i] - e[i]) * R for i in range(3)],
        -(e[0] * u[0] + e[1] * u[1] + e[2] * u[2]),
        *[e0 * u[i] + cross[i] for i in range(3)],
    ]
    half = Fraction(1, 2)
    V = sum((dm[i] * dm[i] + u[i] * u[i] for i in range(3)), Polynomial(n)) * half
    uu = sum((u[i] * u[i] for i in range(3)), Polynomial(n))
    dd = sum((dm[i] * dm[i] for i in range(3)), Polynomial(n))
    claim = -(dd * R) - (e0 - R) * uu
    h = xs[3] * xs[3] + xs[3] * (2 * c) + xs[6] * (2 * S) + sum((d * d for d in de), Polynomial(n))
    eps = Fraction(LYAPUNOV_EPSILON) * min(Fraction(1), R)
    bound = 1 - (sigma + 2 * math.sqrt(rho)) ** 2
    kappa = Fraction((math.sqrt(bound) - r) / 2) if bound > 0 else Fraction(0)
    P = analytic_lyapunov_matrix()
    t0 = time.perf_counter()
    ok_scalar = kappa > eps and R > 2 * eps and (R - 2 * eps) * (kappa - eps) >= eps * eps
    proved = False
    note = ""
    if ok_scalar:
        prog = SOSProgram(n)
        s1, _ = prog.new_sos_poly(monomials_up_to(n, 0, 0), "s1")
        lam, _ = prog.new_free_poly(monomials_up_to(n, 0, 0), "lam")
        expr = (
            LinPoly.from_polynomial(e0 * e0 - (R + kappa) * (R + kappa))
            - s1.times(Polynomial.constant(n, Fraction(rho)) - V)
            - lam.times(h)
        )
        prog.add_sos(expr, "e0_bound")
        prog.add_equality(LinPoly.from_polynomial(V.lie_derivative(field_) - claim), "identity")
        prog.maximize_gram_margin(1.0)
        sol = prog.solve()
        cert = validate(
            prog,
            sol,
            f"V_a' = -r|dm|^2 - (e0 - r)|u|^2; e0^2 >= (r + {float(kappa):.4g})^2 on {{V_a <= {rho!r}}}",
        )
        proved = cert.proved and _max_e_norm(P, rho, sigma) < 1.0
        note = "" if proved else cert.reason
    else:
        note = f"no kappa: (r - 2 eps)(kappa - eps) >= eps^2 fails (kappa = {float(kappa):.3g})"
    t_solve = time.perf_counter() - t0
    best = rho if proved else 0.0
    lmax = float(np.linalg.eigvalsh(P)[-1])
    ball = math.sqrt(best / lmax) * (1 - 1e-12) if best > 0 else 0.0
    return SOSRegion(
        "analytic",
        P,
        best,
        proved,
        ball,
        proved,
        1 if ok_scalar else 0,
        t_solve,
        ((rho, proved),),
        "identity",
        note,
    )


def sampled_level_bound(r: float, sigma: float, P: np.ndarray, seed: int = 3, n: int = 40000) -> float:
    """Smallest ``V = z^T P z`` at sampled hemisphere states with ``V' >= 0``: an upper bound on any level.

    No sublevel set containing such a state can be certified, so the result bounds the level search of
    :func:`sos_region_of_attraction` from above (1.0 when no sampled state has ``V' >= 0``).

    Parameters
    ----------
    r, sigma : float
        ``kp / kv^2`` and the torque fraction.
    P : numpy.ndarray
        ``(6, 6)`` candidate matrix in ``z = (m - sigma n, e - sigma n)``.
    seed, n : int
        Seed and number of the sampled states (``e0 >= 0``, ``m`` about ``sigma n``).
    """
    rng = np.random.default_rng(seed)
    q = rng.standard_normal((4, n))
    q /= np.linalg.norm(q, axis=0)
    q *= np.where(q[0] < 0, -1.0, 1.0)
    scale = rng.uniform(0, 1, n) ** 2
    m = sigma * TORQUE_AXIS[:, None] + rng.standard_normal((3, n)) * scale
    e0, e = q[0], q[1:4]
    u = m - e
    fm = r * (sigma * TORQUE_AXIS[:, None] - e)
    fe = e0 * u + np.cross(e.T, u.T).T
    zz = np.concatenate([m - sigma * TORQUE_AXIS[:, None], e - sigma * TORQUE_AXIS[:, None]])
    dz = np.concatenate([fm, fe])
    V = np.einsum("in,ij,jn->n", zz, P, zz)
    Vd = 2 * np.einsum("in,ij,jn->n", zz, P, dz)
    bad = (Vd >= 0) & (V > 1e-10)
    return float(np.min(V[bad])) if np.any(bad) else 1.0
