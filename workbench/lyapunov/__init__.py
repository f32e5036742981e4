"""Verification engine: SOS programming on CasADi expressions with solver-independent certificates.

Public API (others rely on these names):

* :func:`check_candidate`, :func:`region_of_attraction`, :func:`find_lyapunov`, :func:`falsify` and their
  result types; :class:`Domain` for semialgebraic sets;
* :func:`polynomial_from_sx` / :func:`polynomials_from_sx` (exact coefficient extraction) and
  :func:`half_angle_substitution`;
* :class:`SOSProgram` (Gram-matrix SOS programs in cvxpy) and :func:`validate` (exact validation);
* :func:`parse_expression` (safe parser for typed candidates);
* :func:`largest_certified_level` (the one level search behind every "largest certified rho");
* the single-SDP level (:func:`homogeneous_level`, :func:`multiplier_level`) behind the default
  ``region_of_attraction(method="auto")``, the lowest-order split of ``V'`` for degenerate equilibria
  (:func:`split_derivative`, :func:`verified_positive_form`, :func:`lowest_order_margin`) and the size
  estimate that refuses an oversize program (:func:`estimate_program_size`, :class:`ProgramTooLargeError`);
* ``SOSProgram.solve(solver="CLARABEL_DIRECT")``: Clarabel through its own API, without cvxpy;
* :func:`certified_eigenvalues` and :func:`lmi_certificate` (rigorous linear-stability certificates of a
  matrix).

The layer imports only :mod:`workbench.core`.
"""

from workbench.lyapunov.attraction_region import region_of_attraction
from workbench.lyapunov.certificate import (
    Certificate,
    GramCheck,
    exact_ldl_pivots,
    exact_positive_definite,
    validate,
    verified_positive_definite,
)
from workbench.lyapunov.certificate_file import (
    Claim,
    certify_claim,
    check_certificate,
    claim_for_system,
    load_certificate,
    save_certificate,
)
from workbench.lyapunov.check import check_candidate
from workbench.lyapunov.domain import Domain
from workbench.lyapunov.expression import parse_expression
from workbench.lyapunov.expression_limits import DEFAULT_LIMITS, ExpressionLimits
from workbench.lyapunov.falsifier import falsify
from workbench.lyapunov.level_program import LevelOutcome, homogeneous_level, multiplier_level
from workbench.lyapunov.level_search import LevelSearch, largest_certified_level
from workbench.lyapunov.linear_stability import (
    EigenCertificate,
    LMICertificate,
    certified_eigenvalues,
    lmi_certificate,
)
from workbench.lyapunov.lowest_order_terms import (
    DerivativeSplit,
    lowest_order_margin,
    split_derivative,
    verified_positive_form,
)
from workbench.lyapunov.polynomial import (
    Polynomial,
    expansion_bounds,
    half_angle_substitution,
    monomials_up_to,
    polynomial_from_sx,
    polynomials_from_sx,
)
from workbench.lyapunov.program_size import (
    MAX_PROGRAM_BYTES,
    ProgramSize,
    ProgramTooLargeError,
    estimate_program_size,
)
from workbench.lyapunov.region_plot import RegionPlot, plot_region
from workbench.lyapunov.region_size import RegionSize, ellipsoid_volume, sublevel_size
from workbench.lyapunov.results import (
    CandidateCheck,
    Counterexample,
    LyapunovSearch,
    RegionOfAttraction,
    Verdict,
)
from workbench.lyapunov.robust_decrease import (
    DecreaseCertificate,
    DecreaseProblem,
    certify_decrease,
    decrease_problem,
    robust_decrease,
)
from workbench.lyapunov.search import find_lyapunov
from workbench.lyapunov.sos import LinPoly, SOSProgram, SOSSolution, newton_basis, quadratic_lyapunov_lmi
from workbench.lyapunov.system_file import SystemDefinition, load_system, resolve_system
from workbench.lyapunov.univariate import UnivariateLevel, univariate_level
from workbench.lyapunov.vs_constraints import inscribed_ball_radius
from workbench.lyapunov.vs_iteration import (
    RegionEnlargement,
    VSIterate,
    enlarge_region,
    linearised_lyapunov_function,
)

__all__ = [
    "DEFAULT_LIMITS",
    "MAX_PROGRAM_BYTES",
    "CandidateCheck",
    "Certificate",
    "Claim",
    "Counterexample",
    "DecreaseCertificate",
    "DecreaseProblem",
    "DerivativeSplit",
    "Domain",
    "EigenCertificate",
    "ExpressionLimits",
    "GramCheck",
    "LMICertificate",
    "LevelOutcome",
    "LevelSearch",
    "LinPoly",
    "LyapunovSearch",
    "Polynomial",
    "ProgramSize",
    "ProgramTooLargeError",
    "RegionEnlargement",
    "RegionOfAttraction",
    "RegionPlot",
    "RegionSize",
    "SOSProgram",
    "SOSSolution",
    "SystemDefinition",
    "UnivariateLevel",
    "VSIterate",
    "Verdict",
    "certified_eigenvalues",
    "certify_claim",
    "certify_decrease",
    "check_candidate",
    "check_certificate",
    "claim_for_system",
    "decrease_problem",
    "ellipsoid_volume",
    "enlarge_region",
    "estimate_program_size",
    "exact_ldl_pivots",
    "exact_positive_definite",
    "expansion_bounds",
    "falsify",
    "find_lyapunov",
    "half_angle_substitution",
    "homogeneous_level",
    "inscribed_ball_radius",
    "largest_certified_level",
    "linearised_lyapunov_function",
    "lmi_certificate",
    "load_certificate",
    "load_system",
    "lowest_order_margin",
    "monomials_up_to",
    "multiplier_level",
    "newton_basis",
    "parse_expression",
    "plot_region",
    "polynomial_from_sx",
    "polynomials_from_sx",
    "quadratic_lyapunov_lmi",
    "region_of_attraction",
    "resolve_system",
    "robust_decrease",
    "save_certificate",
    "split_derivative",
    "sublevel_size",
    "univariate_level",
    "validate",
    "verified_positive_definite",
    "verified_positive_form",
]
