"""A reference suite of published region-of-attraction problems, with exact answers computed without SOS.

Each :class:`LiteratureProblem` gives its source, the system, and either a fixed ``V`` (the question: the
largest level ``rho*`` with ``{V <= rho*}`` inside ``{V' < 0} U {0}``) or a degree for a ``V`` search (the
question: how large a certified region; the reference is the true region's area where it is known).

For fixed ``V`` the exact level ``rho* = inf {V(x) : V'(x) >= 0, x != 0}`` is computed twice, by two
independent methods that share no code with the SOS engine:

* :func:`exact_level_rays`: along each ray ``x = r u`` both ``V`` and ``V'`` are univariate polynomials in
  ``r`` (coefficients from the exact polynomials); the sets ``{r > 0 : V'(r u) >= 0}`` come from their real
  roots, and the smallest ``V`` over them (ends and interior critical points of ``V(r u)``) is minimised
  over the direction: a dense grid, then bounded scalar minimisation (2-D) or Nelder-Mead on the sphere
  angles (3-D), to 1e-13 in the angle.
* :func:`exact_level_kkt`: minimisation of ``V`` over ``{V' = 0, |x| >= r0}`` from sampled states
  (SLSQP, CasADi derivatives), each local minimiser polished by Newton's method on the Lagrange system
  ``grad V = lambda grad V'``, ``V' = 0`` (``scipy.optimize.root``), and the smallest value kept.

:func:`exact_level` runs both and raises unless they agree to :data:`AGREEMENT_REL`.

Sources: a problem's ``checked`` names where its printed system was read and compared term by term with
``f`` (Drake's region-of-attraction test, the SOSOPT roaest demos, the CaSoS demo, a copy of the paper);
where a source was not found its string says "from memory, not checked", and constructed problems say
"Constructed, not published". Where the source prints a level (Drake's tests) it is in
``extra["published_level"]`` and the tests compare the exact level with it.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_lyapunov
from scipy.optimize import minimize, minimize_scalar, root

from workbench.lyapunov import Polynomial, polynomial_from_sx

__all__ = [
    "AGREEMENT_REL",
    "CASOS_ROAEST",
    "CTV_PAGE",
    "DRAKE_ROA_TEST",
    "SOSOPT_DEMO",
    "LiteratureProblem",
    "drake_nonconvex_level",
    "drake_nonconvex_u",
    "exact_level",
    "exact_level_kkt",
    "exact_level_rays",
    "fixed_v_problems",
    "literature_problems",
    "searched_v_problems",
    "van_der_pol_limit_cycle_area",
]

#: Two exact methods must agree to this relative difference.
AGREEMENT_REL = 1e-9

#: Where the checkable sources are (read 2026-12-17 with the project's search tools).
DRAKE_ROA_TEST = (
    "RobotLocomotion/drake systems/analysis/test/region_of_attraction_test.cc (commit be259df7, read "
    "2026-12-17)"
)
SOSOPT_DEMO = (
    "SOSOPT roaest demo scripts (Seiler, Packard et al., 'Updated with roaest code' 11/18/2010; a stored "
    "copy read 2026-12-17 through code search, hosting repository not identified)"
)
CASOS_ROAEST = "iFR-ACSO/casos demo/roaest.m (read 2026-12-17)"
CTV_PAGE = (
    "https://m.moam.info/on-optimal-quadratic-lyapunov-functions-for-polynomial-systems-1_5c548322097c4749218b"
    "45d6.html (read 2026-12-17)"
)


@dataclass(frozen=True)
class LiteratureProblem:
    """One published problem.

    Attributes
    ----------
    name : str
    source : str
        Paper or book and example (and where the V comes from).
    x : casadi.SX
        State column.
    f : casadi.SX
        Polynomial vector field, ``f(0) = 0``.
    V : casadi.SX or None
        Fixed Lyapunov function (None for a V search).
    search_degree : int or None
        Degree of the V search (None for fixed V).
    degenerate : bool
        ``V'`` has no quadratic part at the origin (asymptotically, not exponentially, stable).
    box : float
        Half-width of the box sampled by :func:`exact_level_kkt` (units of x).
    true_area : callable or None
        Area / volume of the true region of attraction (searched problems), computed independently.
    notes : str
    checked : str
        Where the printed system was read and compared with ``f`` (repository and file, or URL); empty
        when the source is not checked (its string then says so) or the problem is constructed.
    """

    name: str
    source: str
    x: Any
    f: Any
    V: Any = None
    search_degree: int | None = None
    degenerate: bool = False
    box: float = 4.0
    true_area: Callable[[], float] | None = None
    notes: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    checked: str = ""

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.x.numel())


def _lin_v(x: Any, a: np.ndarray) -> Any:
    """``x^T P x`` with ``A^T P + P A = -I`` (Khalil's choice of V from the linearisation)."""
    p = solve_continuous_lyapunov(a.T, -np.eye(a.shape[0]))
    p = 0.5 * (p + p.T)
    return ca.mtimes([x.T, ca.DM(p), x])


def _jacobian0(f: Any, x: Any) -> np.ndarray:
    jac = ca.Function("J", [x], [ca.jacobian(f, x)])
    return np.asarray(jac(np.zeros(x.numel())), dtype=float)


def _problem(name: str, source: str, x: Any, f: Any, v: Any = "lin", **kw: Any) -> LiteratureProblem:
    if isinstance(v, str) and v == "lin":
        v = _lin_v(x, _jacobian0(f, x))
    return LiteratureProblem(name, source, x, f, v, **kw)


def fixed_v_problems() -> list[LiteratureProblem]:
    """Published systems with a fixed ``V`` (exact level by :func:`exact_level`)."""
    out: list[LiteratureProblem] = []
    x = ca.SX.sym("x", 2)
    x1, x2 = x[0], x[1]
    out.append(
        _problem(
            "vdp_reversed",
            "Van der Pol in reverse time x1' = -x2, x2' = x1 + (x1^2 - 1) x2 with V = 1.5 x1^2 - x1 x2 + "
            "x2^2 (A^T P + P A = -I), exactly as printed in "
            + CASOS_ROAEST
            + " (and the SOSOPT gsosoptdemo1, "
            "citing Seiler and Balas, 'Quasiconvex sum-of-squares programming', CDC 2010). Also Khalil, "
            "Nonlinear Systems, 3rd ed. (2002), Example 8.5: from memory, not checked",
            x,
            ca.vertcat(-x2, x1 + (x1**2 - 1) * x2),
            checked=CASOS_ROAEST,
        )
    )
    x = ca.SX.sym("x", 2)
    x1, x2 = x[0], x[1]
    out.append(
        _problem(
            "chesi_cubic",
            "Parrilo, 'Structured semidefinite programs and semialgebraic geometry methods in robustness and "
            "optimization', PhD thesis, Caltech (2000), Section 7.3: x' = -x + y, y' = 0.1 x - 2 y - x^2 - "
            "0.1 x^3, as printed in " + DRAKE_ROA_TEST + " (ParriloExample); V from the linearisation "
            "(A^T P + P A = -I, our choice). The attribution to Tibken (2000) and Chesi (Domain of "
            "Attraction, Springer 2011) is from memory, not checked",
            x,
            ca.vertcat(-x1 + x2, 0.1 * x1 - 2 * x2 - x1**2 - 0.1 * x1**3),
            checked=DRAKE_ROA_TEST,
        )
    )
    x = ca.SX.sym("x", 2)
    x1, x2 = x[0], x[1]
    out.append(
        _problem(
            "genesio_quadratic",
            "x1' = -2 x1 + x1 x2, x2' = -x2 + x1 x2, V = x1^2 + x2^2; attributed to Genesio, Tartaglia and "
            "Vicino, IEEE TAC 30(8) 1985 (also Hachicho and Tibken 2002): from memory, not checked (no "
            "printed copy found)",
            x,
            ca.vertcat(-2 * x1 + x1 * x2, -x2 + x1 * x2),
            x1**2 + x2**2,
        )
    )
    x = ca.SX.sym("x", 2)
    x1, x2 = x[0], x[1]
    out.append(
        _problem(
            "hahn_vannelli",
            "Hahn's example: W. Hahn, Theory and Application of Liapunov's Direct Method, Prentice Hall "
            "(1963); x1' = -x1 + 2 x1^2 x2, x2' = -x2, exact region x1 x2 < 1, as printed in the Hahn demo "
            "of " + SOSOPT_DEMO + ", which cites W. Tan, PhD thesis, UC Berkeley (2006), Section 3.1.4.2; "
            "V = x1^2 + x2^2 (our choice; the demo searches V). The name's attribution to Vannelli and "
            "Vidyasagar 1985 is not supported by the demo",
            x,
            ca.vertcat(-x1 + 2 * x1**2 * x2, -x2),
            x1**2 + x2**2,
            checked=SOSOPT_DEMO,
        )
    )
    x = ca.SX.sym("x", 2)
    x1, x2 = x[0], x[1]
    out.append(
        _problem(
            "khalil_softening_spring",
            "Softening-spring oscillator x1' = x2, x2' = -x1 + x1^3/3 - x2 (saddles at x1 = +-sqrt 3); V "
            "from A^T P + P A = -I. Attributed to Khalil, Nonlinear Systems, 3rd ed., Ch. 8: from memory, "
            "not checked (the same field is the EcstasyH/Interpolation benchmark Benchmarks/barrier-2.jl, "
            "which names no paper)",
            x,
            ca.vertcat(x2, -x1 + x1**3 / 3 - x2),
        )
    )
    x = ca.SX.sym("x", 2)
    x1, x2 = x[0], x[1]
    out.append(
        _problem(
            "chesi_tesi_vicino_nonodd",
            "Chesi, Tesi and Vicino, 'On optimal quadratic Lyapunov functions for polynomial systems' "
            "(the example labelled 'non-odd' in its Table 1): x1' = x2, x2' = -2 x1 - 3 x2 + x1^2 + x1 x2 "
            "- x2^2, as printed in the copy at "
            + CTV_PAGE
            + " (venue and year not on that page); V from the linearisation (our choice; the paper "
            "optimises V)",
            x,
            ca.vertcat(x2, -2 * x1 - 3 * x2 + x1**2 + x1 * x2 - x2**2),
            checked=CTV_PAGE,
        )
    )
    x = ca.SX.sym("x", 2)
    x1, x2 = x[0], x[1]
    out.append(
        _problem(
            "parrilo_quartic_v",
            "Constructed, not published (Parrilo-style quartic V, after the globally stable quartic of the "
            "reference set): "
            "x1' = -x1 + x2, x2' = -x1^3 - x2 + x2^3 with V = x1^4/2 + x1^2 + x2^2",
            x,
            ca.vertcat(-x1 + x2, -(x1**3) - x2 + x2**3),
            x1**4 / 2 + x1**2 + x2**2,
        )
    )
    x = ca.SX.sym("x", 2)
    x1, x2 = x[0], x[1]
    out.append(
        _problem(
            "degenerate_quartic_2d",
            "Constructed, not published. Degenerate equilibrium: x1' = -x1^3 + x2, "
            "x2' = -x1 - x2^3 + x2^5, V = x1^2 + x2^2, V' = -2 x1^4 - 2 x2^4 + 2 x2^6 (quartic at the "
            "origin); exact level 1 at (0, +-1)",
            x,
            ca.vertcat(-(x1**3) + x2, -x1 - x2**3 + x2**5),
            x1**2 + x2**2,
            degenerate=True,
            box=2.0,
        )
    )
    x = ca.SX.sym("x", 1)
    out.append(
        _problem(
            "degenerate_quintic_1d",
            "Constructed, not published. Degenerate equilibrium: x' = -x^3 + x^5, V = x^2, region |x| < 1",
            x,
            ca.vertcat(-(x[0] ** 3) + x[0] ** 5),
            x[0] ** 2,
            degenerate=True,
            box=2.0,
        )
    )
    x = ca.SX.sym("x", 3)
    x1, x2, x3 = x[0], x[1], x[2]
    out.append(
        _problem(
            "topcu_3d",
            "Vannelli and Vidyasagar, 'Maximal Lyapunov functions and domains of attraction for autonomous "
            "nonlinear systems', Automatica 21(1) 69-80 (1985), Example 2: x1' = -x2, x2' = -x3, x3' = "
            "-0.915 x1 + (1 - 0.915 x1^2) x2 - x3, as printed in the 'Vannelli & Vidyasagar Example 2' demo "
            "of " + SOSOPT_DEMO + ", which cites Topcu, Packard and Seiler (Automatica 2008) and U. Topcu, "
            "PhD thesis, UC Berkeley (2008), Section 3.3.2. (A second demo prints the same field as the Ku "
            "and Chen servomechanism, AIEE Trans. 77 (1958), after W. Tan's thesis Section 3.1.4.3.) V from "
            "the linearisation (the demos initialise their iteration with it)",
            x,
            ca.vertcat(-x2, -x3, -0.915 * x1 + (1 - 0.915 * x1**2) * x2 - x3),
            box=3.0,
            checked=SOSOPT_DEMO,
        )
    )
    x = ca.SX.sym("x", 3)
    x1, x2, x3 = x[0], x[1], x[2]
    out.append(
        _problem(
            "genesio_3d",
            "Constructed, not published, three-state quadratic system (after Genesio, Tartaglia and Vicino "
            "1985): x1' = "
            "-x1 + x2 x3, x2' = -2 x2 + x1 x3, x3' = -x3 + x1 x2, V = x^T x",
            x,
            ca.vertcat(-x1 + x2 * x3, -2 * x2 + x1 * x3, -x3 + x1 * x2),
            x1**2 + x2**2 + x3**2,
            box=3.0,
        )
    )
    out.extend(_published_v_problems())
    return out


def drake_nonconvex_u(x: Any) -> Any:
    """``U(x) = |A1 x|^2 |A2 x|^2`` of Drake's NonConvexROA test (``A1 = [[1, 2], [3, 4]]``, ``A2`` its
    mirror ``[[-1, 2], [-3, 4]]``; Eigen's comma initialiser fills row by row)."""
    a1 = ca.DM([[1.0, 2.0], [3.0, 4.0]])
    a2 = ca.DM([[-1.0, 2.0], [-3.0, 4.0]])
    y1 = ca.mtimes(a1, x)
    y2 = ca.mtimes(a2, x)
    return ca.dot(y1, y1) * ca.dot(y2, y2)


def _published_v_problems() -> list[LiteratureProblem]:
    """Published systems whose source also prints the ``V`` (and in Drake's tests the expected level)."""
    out: list[LiteratureProblem] = []
    x = ca.SX.sym("x", 2)
    x1, x2 = x[0], x[1]
    out.append(
        _problem(
            "parrilo_thesis_7_3",
            "Parrilo, PhD thesis, Caltech (2000), Section 7.3, as printed in "
            + DRAKE_ROA_TEST
            + " (ParriloExample): x' = -x + y, y' = 0.1 x - 2 y - x^2 - 0.1 x^3 with the candidate V = x^2 "
            "+ y^2; level reported in the thesis: 2.66673^2",
            x,
            ca.vertcat(-x1 + x2, 0.1 * x1 - 2 * x2 - x1**2 - 0.1 * x1**3),
            x1**2 + x2**2,
            extra={"published_level": 2.66673**2, "published_digits": 6},
            checked=DRAKE_ROA_TEST,
        )
    )
    x = ca.SX.sym("x", 2)
    u = drake_nonconvex_u(x)
    out.append(
        _problem(
            "drake_nonconvex_roa",
            "Potential flow x' = (U - 1) grad U with U = |A1 x|^2 |A2 x|^2, A1 = [[1, 2], [3, 4]], A2 = "
            "[[-1, 2], [-3, 4]], V = x^T x, as printed in "
            + DRAKE_ROA_TEST
            + " (NonConvexROA, 'from the underactuated lyapunov chapter', http://underactuated.mit.edu/"
            "lyapunov.html); the true region is U < 1 and V' = 8 U (U - 1), so the exact level is "
            "1 / sqrt(max_{|u| = 1} U(u))",
            x,
            (u - 1) * ca.gradient(u, x),
            ca.dot(x, x),
            box=1.0,
            checked=DRAKE_ROA_TEST,
        )
    )
    x = ca.SX.sym("x", 1)
    out.append(
        _problem(
            "drake_cubic_1d",
            "x' = -x + x^3, V = x^2, region (-1, 1), as printed in "
            + DRAKE_ROA_TEST
            + " (CubicPolynomialTest, 'taken from the example in http://underactuated.mit.edu/lyapunov.html'"
            "); expected V / rho = x^2, so rho = 1",
            x,
            ca.vertcat(-x[0] + x[0] ** 3),
            x[0] ** 2,
            box=2.0,
            extra={"published_level": 1.0, "published_digits": 6},
            checked=DRAKE_ROA_TEST,
        )
    )
    x = ca.SX.sym("x", 1)
    out.append(
        _problem(
            "drake_quartic_v_1d",
            "x' = -x + x^3 with the quartic candidate V = 3 x^4, as printed in "
            + DRAKE_ROA_TEST
            + " (IndefiniteHessian): V' = -12 x^4 + 12 x^6 has no quadratic part; expected V / rho = x^4, "
            "so rho = 3",
            x,
            ca.vertcat(-x[0] + x[0] ** 3),
            3 * x[0] ** 4,
            degenerate=True,
            box=2.0,
            extra={"published_level": 3.0, "published_digits": 6},
            checked=DRAKE_ROA_TEST,
        )
    )
    x = ca.SX.sym("x", 2)
    x1, x2 = x[0], x[1]
    out.append(
        _problem(
            "vannelli_vidyasagar_ex1",
            "Vannelli and Vidyasagar, Automatica 21(1) 69-80 (1985), Example 1: x1' = -0.42 x1 - 1.05 x2 - "
            "2.3 x1^2 - 0.5 x1 x2 - x1^3, x2' = 1.98 x1 + x1 x2, as printed in the 'Vannelli & Vidyasagar "
            "Example 1' demo of "
            + SOSOPT_DEMO
            + " (citing also Topcu, Packard and Seiler, Automatica 2008; Topcu's thesis Section 3.3.2; Tan "
            "and Packard, IEEE TAC 53(2) 2008); V from the linearisation (the demo initialises with it)",
            x,
            ca.vertcat(-0.42 * x1 - 1.05 * x2 - 2.3 * x1**2 - 0.5 * x1 * x2 - x1**3, 1.98 * x1 + x1 * x2),
            box=0.5,
            notes="V' >= 0 already at |x| = 0.064 along -x1 (the 2.3 x1^2 term): the exact level is small",
            checked=SOSOPT_DEMO,
        )
    )
    return out


def drake_nonconvex_level(n_grid: int = 20001) -> float:
    """Closed form of ``drake_nonconvex_roa``: ``1 / sqrt(max U(u))`` over unit ``u`` (U is homogeneous of
    degree 4), by a grid over the half circle refined by ``minimize_scalar``."""
    x = ca.SX.sym("x", 2)
    fu = ca.Function("U", [x], [drake_nonconvex_u(x)])

    def neg(t: float) -> float:
        return -float(fu(np.array([math.cos(t), math.sin(t)])))

    th = np.linspace(0.0, np.pi, n_grid)
    vals = np.array([neg(t) for t in th])
    k = int(np.argmin(vals))
    h = th[1] - th[0]
    res = minimize_scalar(neg, bounds=(th[k] - h, th[k] + h), method="bounded", options={"xatol": 1e-13})
    return 1.0 / math.sqrt(-min(float(res.fun), float(vals[k])))


def van_der_pol_limit_cycle_area() -> float:
    """Area inside the Van der Pol limit cycle (mu = 1), by integrating the forward oscillator onto the
    cycle (``solve_ivp``, rtol 1e-12) and the shoelace formula over one period (between two crossings)."""

    def fwd(_t: float, z: np.ndarray) -> list[float]:
        return [z[1], -z[0] + (1 - z[0] ** 2) * z[1]]

    def crossing(_t: float, z: np.ndarray) -> float:
        return float(z[1])

    crossing.direction = -1  # type: ignore[attr-defined]
    sol = solve_ivp(fwd, (0.0, 80.0), [2.0, 0.0], rtol=1e-12, atol=1e-12, events=crossing, dense_output=True)
    te = sol.t_events[0]
    t = np.linspace(te[-2], te[-1], 200_001)
    z1, z2 = sol.sol(t)
    return float(0.5 * abs(np.sum(z1[:-1] * z2[1:] - z1[1:] * z2[:-1])))


def searched_v_problems() -> list[LiteratureProblem]:
    """Published problems where ``V`` is searched (V-s iteration)."""
    x = ca.SX.sym("x", 2)
    x1, x2 = x[0], x[1]
    vdp = LiteratureProblem(
        "vdp_reversed_search",
        "V-s iteration on the reversed Van der Pol x1' = -x2, x2' = x1 + (x1^2 - 1) x2 as in "
        + CASOS_ROAEST
        + " and RobotLocomotion/drake examples/VanDerPol.m of the MATLAB era (regionOfAttraction of the "
        "time-reversed "
        "oscillator); the true region is the inside of the limit cycle. The attribution to Jarvis-Wloszek "
        "(2003) and Topcu, Packard and Seiler (2008) is from memory, not checked",
        x,
        ca.vertcat(-x2, x1 + (x1**2 - 1) * x2),
        None,
        search_degree=4,
        true_area=van_der_pol_limit_cycle_area,
        checked=CASOS_ROAEST + "; RobotLocomotion/drake examples/VanDerPol.m (MATLAB era, commit ae990064c2)",
    )
    x = ca.SX.sym("x", 3)
    x1, x2, x3 = x[0], x[1], x[2]
    topcu = LiteratureProblem(
        "topcu_3d_search",
        "V-s iteration (Vdeg 2, then 4) on Vannelli and Vidyasagar (1985) Example 2, x1' = -x2, x2' = -x3, "
        "x3' = -0.915 x1 + (1 - 0.915 x1^2) x2 - x3, as in the bootstrap demo of "
        + SOSOPT_DEMO
        + " (citing Topcu, Packard and Seiler, Automatica 2008); true region not known in closed form",
        x,
        ca.vertcat(-x2, -x3, -0.915 * x1 + (1 - 0.915 * x1**2) * x2 - x3),
        None,
        search_degree=2,
        box=3.0,
        checked=SOSOPT_DEMO,
    )
    return [vdp, topcu]


def literature_problems() -> list[LiteratureProblem]:
    """Every problem of the suite (fixed V first)."""
    return fixed_v_problems() + searched_v_problems()


# -- exact method 1: rays ---------------------------------------------------------------------------------
def _polys(prob: LiteratureProblem) -> tuple[Polynomial, Polynomial]:
    v = polynomial_from_sx(prob.V, prob.x)
    vdot = polynomial_from_sx(ca.mtimes(ca.gradient(prob.V, prob.x).T, prob.f), prob.x)
    return v, vdot


def _ray_coeffs(p: Polynomial) -> tuple[np.ndarray, np.ndarray]:
    expo = p.exponents
    return expo, p.coefficients


def _along(expo: np.ndarray, coef: np.ndarray, deg: int, u: np.ndarray) -> np.ndarray:
    """Coefficients ``c[k]`` of ``p(r u)`` (power k of r)."""
    c = np.zeros(deg + 1)
    np.add.at(c, expo.sum(axis=1), coef * np.prod(u[None, :] ** expo, axis=1))
    return c


def _real_positive_roots(c: np.ndarray) -> np.ndarray:
    c = c.copy()
    scale = np.max(np.abs(c)) if len(c) else 0.0
    c[np.abs(c) <= 1e-14 * scale] = 0.0
    nz = np.flatnonzero(c)
    if len(nz) < 2:
        return np.zeros(0)
    c = c[nz[0] : nz[-1] + 1]
    r = np.roots(c[::-1])
    r = r[np.abs(r.imag) <= 1e-8 * np.maximum(1.0, np.abs(r))].real
    return np.sort(r[r > 0])


def _ray_value(vc: np.ndarray, dc: np.ndarray) -> float:
    """``min V(r u)`` over ``{r > 0 : V'(r u) >= 0}`` (``inf`` if empty)."""
    roots = _real_positive_roots(dc)
    best = math.inf
    pv = np.polynomial.polynomial
    dv = pv.polyder(vc)
    crit = _real_positive_roots(dv)
    edges = [0.0, *roots.tolist(), math.inf]
    for a, b in itertools.pairwise(edges):
        mid = 0.5 * (a + b) if math.isfinite(b) else a + 1.0
        if a == 0.0 and math.isfinite(b):
            mid = 0.5 * b
        if pv.polyval(mid, dc) < 0:
            continue
        cands = [r for r in (a, b) if 0 < r < math.inf] + [r for r in crit if a < r < b]
        for r in cands:
            best = min(best, float(pv.polyval(r, vc)))
        if not math.isfinite(b) and vc[-1] < 0:
            return -math.inf
    for r in roots:  # touching roots (V' = 0 without a sign change) also violate V' < 0
        best = min(best, float(pv.polyval(r, vc)))
    return best


def _sphere(angles: np.ndarray, n: int) -> np.ndarray:
    if n == 2:
        return np.array([math.cos(angles[0]), math.sin(angles[0])])
    t, ph = angles
    return np.array([math.sin(t) * math.cos(ph), math.sin(t) * math.sin(ph), math.cos(t)])


def _along_many(expo: np.ndarray, coef: np.ndarray, deg: int, dirs: np.ndarray) -> np.ndarray:
    """Row ``k``: coefficients of ``p(r u_k)``."""
    mono = np.prod(dirs[:, None, :] ** expo[None, :, :], axis=2) * coef[None, :]
    out = np.zeros((len(dirs), deg + 1))
    for j, d in enumerate(expo.sum(axis=1)):
        out[:, d] += mono[:, j]
    return out


def exact_level_rays(prob: LiteratureProblem, n_grid: int = 4000) -> float:
    """Exact largest level by root scans along rays plus minimisation over the direction (module notes)."""
    v, vdot = _polys(prob)
    ev, cv = _ray_coeffs(v)
    ed, cd = _ray_coeffs(vdot)
    n = prob.n

    def g(u: np.ndarray) -> float:
        return _ray_value(_along(ev, cv, v.degree, u), _along(ed, cd, vdot.degree, u))

    if n == 1:
        return min(g(np.array([1.0])), g(np.array([-1.0])))
    if n == 2:
        th = np.linspace(0.0, 2 * np.pi, n_grid, endpoint=False)
        dirs = np.column_stack([np.cos(th), np.sin(th)])
        grid: list[np.ndarray] = [np.array([t]) for t in th]
    else:
        m = int(math.sqrt(n_grid))
        ts = np.linspace(0.0, np.pi, m)
        ps = np.linspace(0.0, 2 * np.pi, 2 * m, endpoint=False)
        grid = [np.array([t, p]) for t in ts for p in ps]
        dirs = np.array([_sphere(a, 3) for a in grid])
    vc = _along_many(ev, cv, v.degree, dirs)
    dc = _along_many(ed, cd, vdot.degree, dirs)
    vals = np.array([_ray_value(a, b) for a, b in zip(vc, dc, strict=True)])
    best = float(np.min(vals))
    if n == 2:
        h = th[1] - th[0]
        for k in np.argsort(vals)[:8]:
            if not math.isfinite(vals[k]):
                continue
            res = minimize_scalar(
                lambda t: g(_sphere(np.array([t]), 2)),
                bounds=(th[k] - h, th[k] + h),
                method="bounded",
                options={"xatol": 1e-13},
            )
            best = min(best, float(res.fun))
        return best
    for k in np.argsort(vals)[:6]:
        if not math.isfinite(vals[k]):
            continue
        res = minimize(
            lambda a: g(_sphere(a, 3)),
            grid[k],
            method="Nelder-Mead",
            options={"xatol": 1e-12, "fatol": 1e-15, "maxiter": 1500},
        )
        best = min(best, float(res.fun))
    return best


# -- exact method 2: Lagrange conditions ------------------------------------------------------------------
def _value_and_gradient(p: Polynomial) -> Callable[[np.ndarray], tuple[float, np.ndarray]]:
    """``q -> (p(q), grad p(q))`` in numpy from the exponents (no CasADi call per evaluation: the local
    searches evaluate some 10^5 times, where a CasADi call's Python overhead of ~80 us dominated)."""
    expo, coef = p.exponents, p.coefficients
    parts = []
    for i in range(p.nvars):
        keep = expo[:, i] > 0
        e_i = expo[keep].copy()
        e_i[:, i] -= 1
        parts.append((e_i, coef[keep] * expo[keep, i]))

    def evaluate(q: np.ndarray) -> tuple[float, np.ndarray]:
        val = float(coef @ np.prod(q[None, :] ** expo, axis=1))
        grad = np.array([c @ np.prod(q[None, :] ** e, axis=1) for e, c in parts])
        return val, grad

    return evaluate


def exact_level_kkt(
    prob: LiteratureProblem, seed: int = 0, n_samples: int | None = None, n_starts: int = 24
) -> float:
    """Exact largest level by constrained local minimisation and Newton on the Lagrange system."""
    x = prob.x
    n = prob.n
    vdot_sx = ca.mtimes(ca.gradient(prob.V, x).T, prob.f)
    lam = ca.SX.sym("lam")
    kkt = ca.vertcat(ca.gradient(prob.V, x) - lam * ca.gradient(vdot_sx, x), vdot_sx)
    z = ca.vertcat(x, lam)
    fk = ca.Function("kkt", [z], [kkt, ca.jacobian(kkt, z)])
    fv, fd = (_value_and_gradient(p) for p in _polys(prob))
    rng = np.random.default_rng(seed)
    r0 = 1e-3 * prob.box
    count = n_samples if n_samples is not None else 50_000 * 4 ** max(n - 2, 0)
    pts = rng.uniform(-prob.box, prob.box, size=(count, n))
    pts = pts[np.sum(pts**2, axis=1) > r0**2]
    vv = np.asarray(ca.Function("v", [x], [prob.V]).map(len(pts))(pts.T)).reshape(-1)
    dd = np.asarray(ca.Function("d", [x], [vdot_sx]).map(len(pts))(pts.T)).reshape(-1)
    bad = dd >= 0
    if not np.any(bad):
        return math.inf
    # The lowest-V sampled states with V' >= 0 start the local searches; a start whose polish fails does not
    # count, so up to 8 n_starts are tried until n_starts have converged (the polish is sensitive to the
    # last bits of the BLAS arithmetic, e.g. the thread count).
    starts = pts[bad][np.argsort(vv[bad])[: 8 * n_starts]]
    best = math.inf
    converged = 0
    for z0 in starts:
        if converged >= n_starts:
            break
        res = minimize(
            lambda q: fv(q)[0],
            z0,
            jac=lambda q: fv(q)[1],
            method="SLSQP",
            constraints=[
                {"type": "eq", "fun": lambda q: fd(q)[0], "jac": lambda q: fd(q)[1].reshape(1, -1)},
                {"type": "ineq", "fun": lambda q: float(q @ q - r0**2), "jac": lambda q: 2 * q[None, :]},
            ],
            options={"ftol": 1e-10, "maxiter": 200},
        )
        q = res.x
        gv = fv(q)[1]
        gd = fd(q)[1]
        lam0 = float(gv @ gd / max(gd @ gd, 1e-300))

        def system(zz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            val, jac = fk(zz)
            return np.asarray(val).reshape(-1), np.asarray(jac)

        pol = root(system, np.concatenate([q, [lam0]]), jac=True, method="hybr", options={"xtol": 1e-15})
        if not pol.success:
            continue
        qz = pol.x[:n]
        if float(qz @ qz) < r0**2 or abs(fd(qz)[0]) > 1e-10 * max(1.0, fv(qz)[0]):
            continue
        converged += 1
        best = min(best, fv(qz)[0])
    return best


@functools.cache
def _exact_cached(name: str) -> tuple[float, float]:
    prob = next(p for p in fixed_v_problems() if p.name == name)
    return exact_level_rays(prob), exact_level_kkt(prob)


def exact_level(prob: LiteratureProblem) -> float:
    """The exact level, by both methods; raises ``AssertionError`` unless they agree to AGREEMENT_REL."""
    a, b = _exact_cached(prob.name)
    if math.isinf(a) and math.isinf(b):
        return a
    if not abs(a - b) <= AGREEMENT_REL * max(abs(a), abs(b)):
        raise AssertionError(f"{prob.name}: rays {a!r} and Lagrange {b!r} disagree")
    return a
