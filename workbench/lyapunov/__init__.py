"""Verification engine: SOS programming on CasADi expressions with solver-independent certificates.

Public API (others rely on these names):

* :func:`check_candidate`, :func:`region_of_attraction`, :func:`find_lyapunov`, :func:`falsify` and their
  result types; :class:`Domain` for semialgebraic sets;
* :func:`polynomial_from_sx` / :func:`polynomials_from_sx` (exact coefficient extraction) and
  :func:`half_angle_substitution`;
* :class:`SOSProgram` (Gram-matrix SOS programs in cvxpy) and :func:`validate` (exact validation);
* :func:`parse_expression` (safe parser for typed candidates);
* :func:`largest_certified_level` (the one level search behind every "largest certified rho");
* :func:`certified_eigenvalues` and :func:`lmi_certificate` (rigorous linear-stability certificates of a
  matrix).

The layer imports only :mod:`workbench.core`.
"""

from workbench.lyapunov.attraction_region import region_of_attraction
from workbench.lyapunov.certificate import Certificate, GramCheck, validate, verified_positive_definite
from workbench.lyapunov.check import check_candidate
from workbench.lyapunov.domain import Domain
from workbench.lyapunov.expression import parse_expression
from workbench.lyapunov.falsifier import falsify
from workbench.lyapunov.level_search import LevelSearch, largest_certified_level
from workbench.lyapunov.linear_stability import (
    EigenCertificate,
    LMICertificate,
    certified_eigenvalues,
    lmi_certificate,
)
from workbench.lyapunov.polynomial import (
    Polynomial,
    half_angle_substitution,
    monomials_up_to,
    polynomial_from_sx,
    polynomials_from_sx,
)
from workbench.lyapunov.results import (
    CandidateCheck,
    Counterexample,
    LyapunovSearch,
    RegionOfAttraction,
    Verdict,
)
from workbench.lyapunov.search import find_lyapunov
from workbench.lyapunov.sos import LinPoly, SOSProgram, SOSSolution, newton_basis, quadratic_lyapunov_lmi

__all__ = [
    "CandidateCheck",
    "Certificate",
    "Counterexample",
    "Domain",
    "EigenCertificate",
    "GramCheck",
    "LMICertificate",
    "LevelSearch",
    "LinPoly",
    "LyapunovSearch",
    "Polynomial",
    "RegionOfAttraction",
    "SOSProgram",
    "SOSSolution",
    "Verdict",
    "certified_eigenvalues",
    "check_candidate",
    "falsify",
    "find_lyapunov",
    "half_angle_substitution",
    "largest_certified_level",
    "lmi_certificate",
    "monomials_up_to",
    "newton_basis",
    "parse_expression",
    "polynomial_from_sx",
    "polynomials_from_sx",
    "quadratic_lyapunov_lmi",
    "region_of_attraction",
    "validate",
    "verified_positive_definite",
]
