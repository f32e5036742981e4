"""The stability atlas of the 3-D torque estimator under a constant environment torque (thesis 4.3.2, 4.4,
Ch. 7).

Run as ``python -m workbench.studies.atlas OUT_DIR [--quick]`` (:mod:`~workbench.studies.atlas.cli`).
The modules, bottom up: :mod:`~workbench.studies.atlas.numbers` (the shape numbers, grids and one cell's
parameters), :mod:`~workbench.studies.atlas.system` (the scaled error system and its checks),
:mod:`~workbench.studies.atlas.regional` (analytic and SOS regions of attraction),
:mod:`~workbench.studies.atlas.simulation` (batch RK4 evidence), :mod:`~workbench.studies.atlas.kernels`
(the same RK4 compiled, bit for bit), :mod:`~workbench.studies.atlas.runaway`
(the global refutation), :mod:`~workbench.studies.atlas.cell` (one cell),
:mod:`~workbench.studies.atlas.sweep` (the sweep on a forked pool or dask),
:mod:`~workbench.studies.atlas.side_studies`
(general inertia, rotating body) and :mod:`~workbench.studies.atlas.section` (the document and the report
section). The local certificates of a matrix are generic and live in
:mod:`workbench.lyapunov.linear_stability` (re-exported here).

The thesis leaves open whether the Salcudean-observer torque estimator (3.28) converges in three dimensions
under a constant torque. This package settles what mathematics and computation allow, cell by cell of a grid
over the two numbers that fix the shape of the dynamics, and for the thesis's own gains and inertias.

Nondimensionalisation (derived, checked by :func:`scaling_residual`)
--------------------------------------------------------------------
Body at rest, ``J = lambda I``. The derived error system
(:func:`workbench.estimation.error_systems.torque_error_system_3d`)
is ``mu' = tau0 - (kp/2) J^-1 e s``, ``e0' = -1/2 e^T J^-1 (mu - kv e s)``,
``e' = 1/2 [e0 I + [e x]] J^-1 (mu - kv e s)``, ``s = sgn(e0)``. With ``mu = kv m`` and ``t = (2 lambda /
kv) t~``::

    m'  = r (sigma n - e s),    e0' = -e . (m - e s),    e' = [e0 I + [e x]] (m - e s)

with ``r = kp / kv^2`` and ``sigma n = 2 lambda tau0 / kp``. ``lambda`` drops out because ``J^-1``
multiplies both observer gains in (3.28) (which makes ``kp`` kg^2 m^4 s^-2 and ``kv`` kg m^2 s^-1, so ``r`` is
dimensionless). ``sigma = |J tau0| / (kp/2)`` is the torque fraction (3.31): the torque is ``sigma kp /
(2 lambda)`` N m (88.9 sigma N m at the thesis's gains and ``lambda = 0.9 g m^2``), and
the equilibrium is ``m = e = sigma n``, ``e0 = sqrt(1 - sigma^2)``. The damping number tabulated is the
linearised damping ratio at zero torque, ``zeta = kv / (2 sqrt(kp)) = 1 / (2 sqrt(r))`` (linearisation
``e'' + (kv/2lambda) e' + (kp/4lambda^2) e = 0``). The system is equivariant under rotations (so ``n = z``
loses nothing) and the printed form (3.29)/(4.60) is conjugate to the derived one by ``(m, e) -> (-m, -e)``,
``tau0 -> -tau0`` (:func:`printed_conjugacy_residual`), so for ``J = lambda I`` both have the same atlas.

What is established per cell (:func:`analyse_cell`)
---------------------------------------------------
* local: linearisation on the tangent space, eigenvalues with a Bauer-Fike margin, a rigorous inertia
  certificate (Lyapunov equation, Ostrowski-Schneider) and, when stable, an LMI certificate of local
  exponential stability with its rate (``P`` and ``-(A^T P + P A + 2 alpha P)`` verified positive definite);
  the closed-form stability boundary is :func:`critical_torque_fraction`;
* regional: SOS regions of attraction validated by :mod:`workbench.lyapunov` for two quadratic candidates:
  the LMI's ``P`` and the closed-form ``V_a = 1/2 |m - sigma n|^2 + 1/2 |m - e s|^2``, whose derivative is
  exactly ``-r |m - sigma n|^2 - (e0 s - r) |m - e s|^2`` (analytic region ``V_a < (sqrt(1-r^2)-sigma)^2/4``
  for ``r < 1``), and the analytic capture sets ``{|m| <= R, |m - e s| <= delta}`` (:func:`capture_sets`);
* global: refuted for every ``sigma > 0`` by a runaway trajectory (:func:`runaway_counterexample`): on the
  invariant axis ``m, e || n`` Salcudean's ``V0 = 1/2 |m|^2 + r (1 - |e0|)`` obeys
  ``V0' = r (sigma m.n - e_n^2)``, so ``m.n^2 - 2 r |e0| > 1/sigma^2`` at ``t = 0`` implies
  ``V0 >= V0(0) + c t`` with ``c > 0``;
* simulation evidence: fraction of >= 10,000 sampled initial states (``|m| <= 1``, uniform attitude error)
  that enter a certified region within the horizon (:func:`simulate_batch`).
"""

from workbench.lyapunov.linear_stability import (
    EigenCertificate,
    LMICertificate,
    certified_eigenvalues,
    lmi_certificate,
)
from workbench.studies.atlas.cell import FORMAT_VERSION, AtlasConfig, analyse_cell
from workbench.studies.atlas.cli import main
from workbench.studies.atlas.numbers import (
    DAMPING_GRID,
    QUICK_DAMPING_GRID,
    QUICK_TORQUE_GRID,
    THESIS_KP,
    THESIS_KV,
    THESIS_LAMBDA,
    TORQUE_AXIS,
    TORQUE_GRID,
    CellSpec,
    cell_spec,
    critical_torque_fraction,
    damping_ratio,
    runaway_threshold,
    stiffness_number,
)
from workbench.studies.atlas.regional import (
    SOSRegion,
    analytic_identity_region,
    analytic_lyapunov_matrix,
    analytic_roa_level,
    capture_sets,
    sampled_level_bound,
    sos_region_of_attraction,
)
from workbench.studies.atlas.runaway import periodic_orbit, runaway_counterexample
from workbench.studies.atlas.section import ATLAS_HEADER, atlas_figure, run_atlas
from workbench.studies.atlas.side_studies import general_inertia_study, rotating_body_study
from workbench.studies.atlas.simulation import (
    SAMPLE_M_RADIUS,
    SAMPLE_SEED,
    CertifiedSets,
    SimulationResult,
    rk4_step,
    sample_initial_states,
    simulate_batch,
)
from workbench.studies.atlas.sweep import atlas_cells, cell_job, expected_cost, local_pool, run_cells
from workbench.studies.atlas.system import (
    equivariance_residual,
    printed_conjugacy_residual,
    scaled_error_system,
    scaled_linearisation,
    scaling_residual,
)

__all__ = [
    "ATLAS_HEADER",
    "DAMPING_GRID",
    "FORMAT_VERSION",
    "QUICK_DAMPING_GRID",
    "QUICK_TORQUE_GRID",
    "SAMPLE_M_RADIUS",
    "SAMPLE_SEED",
    "THESIS_KP",
    "THESIS_KV",
    "THESIS_LAMBDA",
    "TORQUE_AXIS",
    "TORQUE_GRID",
    "AtlasConfig",
    "CellSpec",
    "CertifiedSets",
    "EigenCertificate",
    "LMICertificate",
    "SOSRegion",
    "SimulationResult",
    "analyse_cell",
    "analytic_identity_region",
    "analytic_lyapunov_matrix",
    "analytic_roa_level",
    "atlas_cells",
    "atlas_figure",
    "capture_sets",
    "cell_job",
    "cell_spec",
    "certified_eigenvalues",
    "critical_torque_fraction",
    "damping_ratio",
    "equivariance_residual",
    "expected_cost",
    "general_inertia_study",
    "lmi_certificate",
    "local_pool",
    "main",
    "periodic_orbit",
    "printed_conjugacy_residual",
    "rk4_step",
    "rotating_body_study",
    "run_atlas",
    "run_cells",
    "runaway_counterexample",
    "runaway_threshold",
    "sample_initial_states",
    "sampled_level_bound",
    "scaled_error_system",
    "scaled_linearisation",
    "scaling_residual",
    "simulate_batch",
    "sos_region_of_attraction",
    "stiffness_number",
]
