"""Tests of workbench.studies.atlas: nondimensionalisation, local certificates, regions, counterexamples.

The generic certificates of a matrix (eigenvalue signs, LMI rate) have their own oracle tests in
tests/test_lyapunov_linear_stability.py; here they are used on the atlas's linearisations.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from workbench.core.tolerances import ERROR_SYSTEM_IDENTITY_REL
from workbench.estimation.error_systems import torque_error_system_3d
from workbench.lyapunov import certified_eigenvalues, lmi_certificate
from workbench.report.section import read_section
from workbench.studies import atlas as ta


def test_thesis_gains_damping_ratio() -> None:
    # Section 3.5: kp = 0.16, kv = 0.45 -> zeta = 0.45 / (2 * 0.4)
    assert ta.damping_ratio(0.16, 0.45) == pytest.approx(0.5625, rel=1e-15)
    assert ta.stiffness_number(0.16, 0.45) == pytest.approx(1 / (4 * 0.5625**2), rel=1e-14)
    with pytest.raises(ValueError, match="gains must be > 0"):
        ta.damping_ratio(-1.0, 0.45)


def test_cell_spec_validates() -> None:
    with pytest.raises(ValueError, match="sigma must be in"):
        ta.cell_spec(1.0, 1.0)
    with pytest.raises(ValueError, match="zeta must be > 0"):
        ta.cell_spec(0.0, 0.5)
    c = ta.cell_spec(2.0, 0.3)
    assert ta.damping_ratio(c.kp, c.kv) == pytest.approx(2.0, rel=1e-14)
    # sigma = |J tau0| / (kp/2)
    assert c.inertia * c.tau0 / (c.kp / 2) == pytest.approx(0.3, rel=1e-14)


@pytest.mark.parametrize("zeta,sigma", [(0.5625, 0.5), (4.0, 0.9), (0.1, 0.05)])
def test_scaled_system_is_the_derived_system(zeta: float, sigma: float) -> None:
    spec = ta.cell_spec(zeta, sigma)
    assert ta.scaling_residual(spec) < ERROR_SYSTEM_IDENTITY_REL


def test_printed_system_is_conjugate_to_derived() -> None:
    spec = ta.cell_spec(0.5625, 0.5)
    assert ta.scaling_residual(spec, printed=True) < ERROR_SYSTEM_IDENTITY_REL
    assert ta.printed_conjugacy_residual(spec.r, 0.5) < 1e-14
    assert ta.equivariance_residual(spec.r, 0.5) < 1e-13


def _physical_rk4(spec: ta.CellSpec, X0: np.ndarray, t_end: float, n: int) -> np.ndarray:
    sys = torque_error_system_3d(
        spec.inertia * np.eye(3), spec.kp, spec.kv, tuple(spec.tau0 * np.array([0, 0, 1.0]))
    )
    f = ca.Function("f", [sys.states], [sys.f]).map(X0.shape[1])
    X = X0.copy()
    h = t_end / n
    for _ in range(n):
        k1 = np.array(f(X))
        k2 = np.array(f(X + h / 2 * k1))
        k3 = np.array(f(X + h / 2 * k2))
        k4 = np.array(f(X + h * k3))
        X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return X


def test_two_parameter_sets_with_the_same_numbers_agree() -> None:
    a = ta.cell_spec(0.8, 0.6)
    b = ta.cell_spec(0.8, 0.6, kp=1.3, inertia=2.5e-3)
    assert a.kv != b.kv and a.r == pytest.approx(b.r, rel=1e-14)
    # same scaled eigenvalues, same verdicts
    ea = certified_eigenvalues(ta.scaled_linearisation(a.r, a.sigma)[0])
    eb = certified_eigenvalues(ta.scaled_linearisation(b.r, b.sigma)[0])
    assert ea.sign == eb.sign and ea.max_real == pytest.approx(eb.max_real, rel=1e-10)
    # physical trajectories of the derived systems coincide in scaled units (mu = kv m, t = 2 lambda / kv t~)
    Xs = ta.sample_initial_states(6, seed=2)
    t_scaled = 4.0
    outs = []
    for spec in (a, b):
        X0 = np.concatenate([spec.kv * Xs[0:3], Xs[3:7]])
        X = _physical_rk4(spec, X0, t_scaled * spec.time_scale, 800)
        outs.append(np.concatenate([X[0:3] / spec.kv, X[3:7]]))
    assert np.max(np.abs(outs[0] - outs[1])) < 1e-8
    # and the scaled simulator gives the same states
    Y = Xs.copy()
    for _ in range(800):
        Y = ta.rk4_step(Y, a.r, a.sigma, t_scaled / 800)
    assert np.max(np.abs(Y - outs[0])) < 1e-8


@pytest.mark.parametrize("r", [0.05, 0.79, 1.0, 25.0])
def test_closed_form_stability_boundary(r: float) -> None:
    sc = ta.critical_torque_fraction(r)
    assert sc + 1e-3 < 1  # every r here leaves room above the boundary
    below = certified_eigenvalues(ta.scaled_linearisation(r, sc - 1e-3)[0])
    above = certified_eigenvalues(ta.scaled_linearisation(r, sc + 1e-3)[0])
    assert below.sign == "negative" and below.inertia_certified
    assert above.sign == "positive" and above.inertia_certified and above.n_unstable == 2


def test_eigenvalues_match_the_quadratic_factors() -> None:
    r, sigma = 0.79, 0.5
    A, _ = ta.scaled_linearisation(r, sigma)
    c = math.sqrt(1 - sigma**2)
    expect = []
    for mu in (c, complex(c, sigma), complex(c, -sigma)):
        expect += list(np.roots([1, mu, r * mu]))
    got = np.sort_complex(np.linalg.eigvals(A))
    assert np.max(np.abs(got - np.sort_complex(np.array(expect)))) < 1e-12


def test_lmi_certificate_rate_below_spectral_abscissa() -> None:
    A, _ = ta.scaled_linearisation(0.79, 0.5)
    eig = certified_eigenvalues(A)
    lmi = lmi_certificate(A, -eig.max_real)
    assert lmi is not None and lmi.validated
    assert 0 < lmi.alpha < -eig.max_real
    L = A.T @ lmi.P + lmi.P @ A + 2 * lmi.alpha * lmi.P
    assert np.max(np.linalg.eigvalsh(0.5 * (L + L.T))) < 0


def test_analytic_lyapunov_derivative_identity() -> None:
    # V_a' = -r |dm|^2 - (e0 - r) |u|^2 on the hemisphere, exactly (random unit quaternions)
    r, sigma = 0.3, 0.6
    x, f = ta.scaled_error_system(r, sigma, hemisphere=True)
    n = ca.DM([0, 0, 1])
    dm = x[0:3] - sigma * n
    u = x[0:3] - x[4:7]
    V = 0.5 * ca.sumsqr(dm) + 0.5 * ca.sumsqr(u)
    vdot = ca.mtimes(ca.gradient(V, x).T, f)
    claim = -r * ca.sumsqr(dm) - (x[3] - r) * ca.sumsqr(u)
    fun = ca.Function("d", [x], [vdot - claim])
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        xs = np.concatenate([rng.standard_normal(3), q])
        assert abs(float(fun(xs))) < 1e-12
    assert ta.analytic_roa_level(0.3, 0.6) == pytest.approx((math.sqrt(1 - 0.09) - 0.6) ** 2 / 4)
    assert ta.analytic_roa_level(1.0, 0.1) is None


def test_capture_sets_are_invariant_on_their_boundary() -> None:
    r, sigma = 0.0025, 0.5
    sets = ta.capture_sets(r, sigma)
    assert sets, "expected capture sets for a heavily damped cell"
    rng = np.random.default_rng(1)
    for R, d in sets:
        for _ in range(200):
            # |m| = R, |u| <= d
            m = rng.standard_normal(3)
            m *= R / np.linalg.norm(m)
            u = rng.standard_normal(3)
            u *= d * rng.uniform() / np.linalg.norm(u)
            e = m - u
            e0 = math.sqrt(1 - e @ e)
            dm = r * (sigma * np.array([0, 0, 1.0]) - e)
            assert m @ dm < 0
            # |u| = d, |m| <= R
            m = rng.standard_normal(3)
            m *= R * rng.uniform() / np.linalg.norm(m)
            u = rng.standard_normal(3)
            u *= d / np.linalg.norm(u)
            e = m - u
            e0 = math.sqrt(1 - e @ e)
            de = e0 * u + np.cross(e, u)
            du = r * (sigma * np.array([0, 0, 1.0]) - e) - de
            assert u @ du < 0


def test_runaway_counterexample_grows() -> None:
    cx = ta.runaway_counterexample(0.79, 0.5)
    assert cx["condition_lhs"] > cx["condition_rhs"]
    assert cx["growth_rate_bound"] > 0
    assert cx["rerun"]["bound_holds"]
    assert (
        cx["rerun"]["p"][-1]
        > cx["rerun"]["p"][0] + 0.5 * cx["growth_rate_bound"] * cx["rerun"]["t"][-1] / cx["p0"]
    )
    with pytest.raises(ValueError, match="sigma > 0"):
        ta.runaway_counterexample(0.79, 0.0)


def test_certified_sets_classify_inside_states_as_converged() -> None:
    r, sigma = 0.25, 0.5
    rho = ta.analytic_roa_level(r, sigma)
    assert rho is not None
    P = ta.analytic_lyapunov_matrix()
    sets = ta.CertifiedSets(sigma, ((P, rho),), ())
    # states at the equilibrium perturbed well inside the level set
    X = np.tile(np.array([0, 0, sigma, math.sqrt(1 - sigma**2), 0, 0, sigma])[:, None], (1, 5))
    X[0] += 0.01
    assert np.all(sets.contains(X))
    assert np.all(sets.contains(-X * np.array([-1, -1, -1, 1, 1, 1, 1])[:, None]))  # q -> -q, same rotation
    res = ta.simulate_batch(r, sigma, X, sets, max_steps=20)
    assert res.converged == 5 and res.converged_fraction == 1.0


def test_unstable_cell_simulation_does_not_converge() -> None:
    X0 = ta.sample_initial_states(300)
    res = ta.simulate_batch(25.0, 0.5, X0, None, max_steps=300)
    assert res.converged_fraction < 0.01
    assert res.escaped + res.undecided + res.converged == 300


def test_rotating_body_keeps_the_estimate_unbiased() -> None:
    _, zeq = ta.scaled_linearisation(0.25, 0.5, omega=np.array([0.3, -0.2, 0.4]))
    assert np.allclose(zeq[3:6], [0, 0, 0.5])  # e = sigma n: the torque estimate is unbiased
    study = ta.rotating_body_study(0.25, 0.5, w_max=1.0, n_w=5)
    assert study["robust_W"] is not None and study["robust_W"] > 0


@pytest.mark.slow
def test_sos_region_matches_the_analytic_level() -> None:
    r, sigma = 1 / 16, 0.5
    rho = ta.analytic_roa_level(r, sigma)
    assert rho is not None
    P = ta.analytic_lyapunov_matrix()
    ok = ta.sos_region_of_attraction(r, sigma, P, "analytic", levels=[rho * (1 - 1e-3)])
    assert ok.validated and ok.inside_hemisphere
    # beyond the analytic level V_a' > 0 at some state of the level set: no certificate may exist
    bad = ta.sos_region_of_attraction(r, sigma, P, "analytic", levels=[rho * 1.5])
    assert not bad.validated


@pytest.mark.slow
def test_sos_level_search_below_the_sampled_bound() -> None:
    # The search of analyse_cell: rho_hi / 2 first, then 0.6 of the way up the bracket after a success and a
    # third of the way up after a failure; the reported level is the largest validated one.
    r, sigma = 1 / 16, 0.5
    P = ta.analytic_lyapunov_matrix()
    hi = ta.sampled_level_bound(r, sigma, P)
    reg = ta.sos_region_of_attraction(r, sigma, P, "analytic", rho_hi=hi, steps=3)
    assert reg.n_solves == 3 == len(reg.rho_tried)
    lo, top, expect = 0.0, hi, 0.5 * hi
    for level, ok in reg.rho_tried:
        assert level == expect  # the same arithmetic as the search before it became shared
        lo, top = (level, top) if ok else (lo, level)
        expect = lo + 0.6 * (top - lo) if ok else lo + (top - lo) / 3
    assert reg.validated and reg.rho == max(level for level, ok in reg.rho_tried if ok)
    # a sampled state with V' >= 0 bounds every certified level; the analytic level is certified (V_a' < 0)
    assert reg.rho < hi
    rho_a = ta.analytic_roa_level(r, sigma)
    assert rho_a is not None and hi > rho_a


@pytest.mark.slow
def test_periodic_orbit_on_the_axis_is_unstable() -> None:
    po = ta.periodic_orbit(1 / 16, 0.3)
    assert po is not None
    assert po["max_abs_multiplier"] > 1.0
    assert 1.0 < po["p_star"] < ta.runaway_threshold(1 / 16, 0.3)


@pytest.mark.slow
def test_single_cell_cli_and_quick_atlas(tmp_path: Path) -> None:
    assert ta.main([str(tmp_path / "one"), "--quick", "--cell", "0.5625,0.5"]) == 0
    cell = json.loads((tmp_path / "one" / "torque3d_cells" / "grid_z0p5625_s0p5.json").read_text())
    assert cell["locally_stable"] and cell["global"] == "refuted"
    doc = ta.run_atlas(tmp_path / "atlas", quick=True, workers=1, progress=False)
    assert (tmp_path / "atlas" / "torque3d_atlas.json").is_file()
    for row in doc["cells"]:
        for key in (
            "damping_ratio",
            "kp",
            "kv",
            "inertia",
            "torque_fraction",
            "max_real_eigenvalue",
            "locally_stable",
            "certified_roa_radius",
            "global",
            "converged_fraction",
        ):
            assert key in row
        assert row["global"] in ("proved", "refuted", "open")
        assert row["locally_stable"] == (
            row["torque_fraction"] < ta.critical_torque_fraction(ta.stiffness_number(row["kp"], row["kv"]))
        )
    sec = read_section(tmp_path / "atlas" / "atlas_section" / "section.json")
    assert sec.key == "atlas"
    assert sec.claims[0].claim == "3-D torque estimator under constant torque"
    assert sec.claims[0].thesis == "open (Sections 4.3.2, 4.4)"
    # resumable: a second run reuses every cell file
    doc2 = ta.run_atlas(tmp_path / "atlas", quick=True, workers=1, progress=False)
    assert doc2["header"]["sweep_wall_time_s"] < doc["header"]["sweep_wall_time_s"]


def test_package_facade_exports_every_name() -> None:
    # the names of the single module before the split, and the seams made public by it
    for name in ta.__all__:
        assert getattr(ta, name) is not None, name
    for name in ("AtlasConfig", "run_cells", "analyse_cell", "sample_initial_states", "rk4_step", "cell_job"):
        assert name in ta.__all__
    assert ta.certified_eigenvalues is certified_eigenvalues and ta.lmi_certificate is lmi_certificate


def _kernels_or_skip() -> None:
    from workbench.studies.atlas import kernels

    if kernels.library() is None:
        pytest.skip("no C compiler: the atlas runs its numpy RK4 (nothing to compare)")


@pytest.mark.parametrize("n", [1, 2, 33, 70])
def test_compiled_rk4_is_the_numpy_rk4_bit_for_bit(n: int) -> None:
    from workbench.studies.atlas.kernels import rk4_batch

    _kernels_or_skip()
    X0 = ta.sample_initial_states(n, seed=3) * np.array([3.0, 3, 3, 1, 1, 1, 1])[:, None]
    for omega, renorm in ((None, False), (np.array([0.3, -0.2, 0.7]), False), (None, True)):
        Y = X0.copy()
        for _ in range(25):
            Y = ta.rk4_step(Y, 0.3, 0.6, 0.05, omega)
            if renorm:
                Y[3:7] /= np.linalg.norm(Y[3:7], axis=0)
        Z = rk4_batch(X0, 0.3, 0.6, 0.05, 25, omega, renormalise=renorm)
        assert Z is not None and np.array_equal(Y, Z)


def test_compiled_axis_return_map_is_the_numpy_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    from workbench.studies.atlas import runaway

    _kernels_or_skip()
    p = np.geomspace(0.9, 30.0, 9)
    fast = runaway._poincare_axis(1 / 16, 0.3, p, 5e-3)
    monkeypatch.setattr(runaway, "axis_return_map", lambda *a: None)
    slow = runaway._poincare_axis(1 / 16, 0.3, p, 5e-3)
    assert np.isfinite(fast[0]).sum() >= 5  # turning states return; a slow one stops turning (NaN)
    for a, b in zip(fast, slow, strict=True):
        assert np.array_equal(a, b, equal_nan=True)


def test_compiled_physical_rk4_is_the_numpy_loop() -> None:
    from workbench.studies.atlas.kernels import physical_rk4_batch
    from workbench.studies.atlas.side_studies import _physical_rhs

    _kernels_or_skip()
    J = np.array([[1.1e-3, 2e-5, -1e-5], [2e-5, 0.9e-3, 3e-5], [-1e-5, 3e-5, 1.4e-3]])
    Jinv = np.linalg.inv(J)
    kp, kv = 0.16, 0.45
    tau = 0.5 * kp * 0.6 * np.linalg.solve(J, np.array([0.0, 0.6, 0.8]))
    X = ta.sample_initial_states(300, seed=5)
    X[0:3] *= kv
    h = 0.1 * 2 * 0.9e-3 / kv
    Y = X.copy()
    for _ in range(40):
        k1 = _physical_rhs(Y, J, Jinv, kp, kv, tau)
        k2 = _physical_rhs(Y + 0.5 * h * k1, J, Jinv, kp, kv, tau)
        k3 = _physical_rhs(Y + 0.5 * h * k2, J, Jinv, kp, kv, tau)
        k4 = _physical_rhs(Y + h * k3, J, Jinv, kp, kv, tau)
        Y = Y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    Z = physical_rk4_batch(X, Jinv, kp, kv, tau, h, 40)
    assert Z is not None and np.array_equal(Y, Z)


def test_identity_region_proves_the_heavily_damped_cell() -> None:
    # zeta = 1000: the SOS margin ~ r = 2.5e-7 is below the solver's accuracy; the identity proof is not
    r, sigma = 1 / (4 * 1000.0**2), 0.5
    rho = ta.analytic_roa_level(r, sigma)
    assert rho is not None
    reg = ta.analytic_identity_region(r, sigma, rho * (1 - 1e-3))
    assert reg.validated and reg.inside_hemisphere and reg.method == "identity"
    # lambda_max of V_a's matrix [[1, -1/2], [-1/2, 1/2]] (x I3) is (3 + sqrt 5) / 4
    assert reg.ball_radius == pytest.approx(math.sqrt(reg.rho / ((3 + math.sqrt(5)) / 4)), rel=1e-9)
    # beyond the analytic level e0 > r fails somewhere on the level set: nothing may be proved
    assert not ta.analytic_identity_region(r, sigma, rho * 1.2).validated


def test_local_pool_runs_jobs_and_reports_errors() -> None:
    with ta.local_pool(2) as pool:
        futs = [pool.submit(math.factorial, k) for k in (5, 6)]
        assert [f.result() for f in futs] == [120, 720]
    with ta.local_pool(1) as pool:
        fut = pool.submit(math.sqrt, -1.0)
        with pytest.raises(ValueError, match="math domain"):
            fut.result()
    with pytest.raises(ValueError, match="workers must be >= 1"), ta.local_pool(0):
        pass


def test_expected_cost_puts_sos_cells_first() -> None:
    cfg = ta.AtlasConfig.create(False)
    lmi_cell = ta.cell_spec(1.0, 0.5)  # stable, r = 1/4: V_a and the LMI candidate
    va_cell = ta.cell_spec(10.0, 0.5)  # stable, r < 1/16: V_a only
    unstable = ta.cell_spec(0.1, 0.5)
    assert ta.expected_cost(lmi_cell, cfg) > ta.expected_cost(va_cell, cfg) > ta.expected_cost(unstable, cfg)
