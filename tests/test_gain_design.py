"""Tests of workbench.estimation.gain_design and its linearisations (workbench.estimation.estimate_noise):
the gain family, its bandwidth, the local boundary, the certified-sigma bisection, the noise model against a
seeded Monte Carlo run of the real update, and the recommendation.

The certifier is a stand-in kept in this file: for ``J = lambda I`` the atlas's analytic region
(``regional.analytic_roa_level(r, sigma) > 0``, a closed-form proof) and its fresh-start radius, derived
below. The real certifier (workbench.estimation.torque_guarantee) is exercised in the slow test at the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import pytest

from workbench.core.errors import BadInputError
from workbench.core.resources import models_dir
from workbench.core.sphere_sampling import directions_with_axes
from workbench.core.tolerances import EXACT_REL, MONTE_CARLO_SIGMAS
from workbench.estimation import estimate_noise as en
from workbench.estimation import gain_design as gd
from workbench.estimation.error_systems import small_angle_poles
from workbench.estimation.observer_config import EstimatorModel, ObserverGains, load_observer_config
from workbench.estimation.observers import build_torque_update, initial_state
from workbench.model.rigid_body import FlotorParams, load_flotor
from workbench.model.sensor import SensorModel, load_sensor_file
from workbench.studies.atlas.numbers import critical_torque_fraction
from workbench.studies.atlas.regional import analytic_roa_level

MODELS = models_dir()
LAMBDA = 0.9e-3
#: Monte Carlo length (samples at 500 Hz) and the transient dropped before the statistics.
MC_STEPS = 20000
MC_TRANSIENT = 500
#: Lags of the autocovariance sum in the Monte Carlo standard error (spectral radius ~0.8: 0.8^300 ~ 1e-29).
MC_LAGS = 300


@dataclass(frozen=True)
class StandInRegion:
    """What the design reads from a region, for the stand-in certifier."""

    J: np.ndarray
    kp: float
    kv: float
    sigma: float
    rho: float
    validated: bool


def stand_in_certify(J: Any, kp: float, kv: float, sigma: float, **_: Any) -> StandInRegion:
    """The atlas's analytic region, a proof for ``J = lambda I`` only (refused otherwise)."""
    lam = np.linalg.eigvalsh(np.asarray(J, dtype=float))
    level = analytic_roa_level(kp / kv**2, sigma)
    isotropic = bool(np.ptp(lam) <= 1e-12 * lam[-1])
    ok = isotropic and level is not None and level > 0
    return StandInRegion(np.asarray(J, dtype=float), kp, kv, sigma, level or 0.0, ok)


def stand_in_radius(region: Any) -> float:
    """Fresh-start radius (rad/s) of ``V_a = 1/2 |m - p|^2 + 1/2 |m - p - (e - p)|^2 < rho``.

    Fresh start: ``e = 0``, so ``V_a = 1/2 |m - p|^2 + 1/2 |m|^2`` with ``m = mu / kv = lambda w / kv``; its
    largest value over ``|m| <= R`` and ``|p| = sigma`` is ``1/2 (R + sigma)^2 + 1/2 R^2`` (``m`` against
    ``p``), below ``rho`` for ``R < (-sigma + sqrt(4 rho - sigma^2)) / 2``.
    """
    s, rho = region.sigma, region.rho
    if 4 * rho <= s * s:
        return 0.0
    R = (-s + math.sqrt(4 * rho - s * s)) / 2
    return float(region.kv * R / np.linalg.eigvalsh(region.J)[-1])


@pytest.fixture(scope="module")
def config() -> Any:
    return load_observer_config(MODELS / "observers.toml")


@pytest.fixture(scope="module")
def sensor() -> SensorModel:
    return load_sensor_file(MODELS / "sensors" / "thesis.toml")


@pytest.fixture(scope="module")
def thesis_flotor() -> FlotorParams:
    return load_flotor(MODELS / "flotor.toml")


@pytest.fixture(scope="module")
def sphere() -> FlotorParams:
    return FlotorParams.create(0.6, np.zeros(3), LAMBDA * np.eye(3), name="uniform sphere 0.9 g m^2")


@pytest.fixture(scope="module")
def sphere_design(sphere: FlotorParams, config: Any, sensor: SensorModel) -> gd.GainDesign:
    return gd.design_gains(
        sphere,
        222.0,
        config,
        sensor,
        zeta_grid=(0.5, 0.7, 1.0, 2.0),
        certify=stand_in_certify,
        radius=stand_in_radius,
        certifier_name="stand-in (atlas analytic region)",
    )


# ------------------------------------------------------------------------------------------- the family


@pytest.mark.parametrize("zeta", [0.3, 0.5625, 1.0, 2.5])
def test_returned_gains_meet_the_bandwidth(thesis_flotor: FlotorParams, zeta: float) -> None:
    J = thesis_flotor.inertia_com
    w = 222.0
    kp, kv = gd.gains_for_natural_frequency(J, w, zeta)
    assert kv / (2 * math.sqrt(kp)) == pytest.approx(zeta, rel=EXACT_REL)
    poles = small_angle_poles(J, kp, kv)  # from the derived error system's linearisation
    lam = np.linalg.eigvalsh(J)
    # per principal axis the pole pair solves s^2 + 2 zeta w_a s + w_a^2 = 0, w_a = w lambda_max / lambda_a
    # (compared as the characteristic polynomial: a critically damped pair is a double root, whose roots
    # rounding moves by sqrt(eps))
    expected = np.poly1d([1.0])
    for a in lam:
        expected = expected * np.poly1d([1, 2 * zeta * w * lam[-1] / a, (w * lam[-1] / a) ** 2])
    assert np.poly(poles).real == pytest.approx(expected.coeffs, rel=1e-9)
    # the slowest axis has the target: |s| = w (underdamped) or s1 s2 = w^2 (overdamped)
    if zeta < 1:
        assert np.min(np.abs(poles)) == pytest.approx(w, rel=1e-9)
    assert float(np.min(-poles.real)) == pytest.approx(gd.slowest_decay_rate(w, zeta), rel=1e-9)
    _, omegas = gd.axis_natural_frequencies(J, kp)
    assert omegas[-1] == pytest.approx(w, rel=EXACT_REL)
    assert omegas[0] / omegas[-1] == pytest.approx(lam[-1] / lam[0], rel=EXACT_REL)


def test_thesis_gains_give_222_rad_s_for_the_sphere() -> None:
    # the brief's figure: sqrt(0.16) / (2 * 0.9e-3) = 222.2 rad/s
    kp, kv = gd.gains_for_natural_frequency(LAMBDA * np.eye(3), math.sqrt(0.16) / (2 * LAMBDA), 0.5625)
    assert (kp, kv) == pytest.approx((0.16, 0.45), rel=1e-12)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((np.eye(3) * LAMBDA, 0.0, 1.0), "omega_n"),
        ((np.eye(3) * LAMBDA, float("nan"), 1.0), "omega_n"),
        ((np.eye(3) * LAMBDA, 222.0, -1.0), "zeta"),
        ((np.diag([1.0, 1.0, -1.0]), 222.0, 1.0), "positive definite"),
        ((np.ones((2, 2)), 222.0, 1.0), "3x3"),
    ],
)
def test_family_refuses_bad_input(args: tuple[Any, float, float], match: str) -> None:
    with pytest.raises(BadInputError, match=match):
        gd.gains_for_natural_frequency(*args)


def test_torque_in_every_direction_is_the_derived_bound(thesis_flotor: FlotorParams, rng: Any) -> None:
    J = thesis_flotor.inertia_com
    kp, kv = gd.gains_for_natural_frequency(J, 222.0, 1.0)
    row = gd.GainRow(
        "grid", 1.0, kp, kv, np.zeros(3), 0.0, 0.5, gd.SigmaSearch(0.4, 0.1, 1.0), None, np.linalg.eigvalsh(J)
    )
    T = row.certified_torque_N_m
    # sigma of a torque T d is |J T d| / (kp/2): at most 0.4 over directions, reached on the largest axis
    d = rng.standard_normal((2000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    sig = np.linalg.norm(d @ J * T, axis=1) / (kp / 2)
    assert sig.max() <= 0.4 * (1 + EXACT_REL)
    top = np.linalg.eigh(J)[1][:, -1]
    assert np.linalg.norm(J @ top) * T / (kp / 2) == pytest.approx(0.4, rel=EXACT_REL)
    low = np.linalg.eigh(J)[1][:, 0]
    assert np.linalg.norm(J @ low) * row.torque_best_direction(0.4) / (kp / 2) == pytest.approx(
        0.4, rel=1e-12
    )


# ------------------------------------------------------------------------------------------ local boundary


@pytest.mark.parametrize("zeta", [0.3, 0.5625, 1.0, 3.0])
def test_local_boundary_is_the_atlas_closed_form_for_a_sphere(zeta: float) -> None:
    J = LAMBDA * np.eye(3)
    kp, kv = gd.gains_for_natural_frequency(J, 222.0, zeta)
    lin = en.TorqueLinearisation(J)
    res = gd.DEFAULT_SIGMA_RESOLUTION
    local = lin.local_boundary(kp, kv, directions_with_axes(12, J), res)
    crit = critical_torque_fraction(kp / kv**2)
    assert crit - res / 4 <= local <= crit
    # and the eigenvalue crossing is real: just beyond the closed form, unstable; just inside, stable
    d = directions_with_axes(12, J)
    assert lin.max_real_part(kp, kv, min(crit + 2e-3, 0.9999), d) > 0
    assert lin.max_real_part(kp, kv, crit - 2e-3, d) < 0


def test_local_boundary_of_the_thesis_flotor_is_close_to_the_sphere(thesis_flotor: FlotorParams) -> None:
    J = thesis_flotor.inertia_com
    kp, kv = gd.gains_for_natural_frequency(J, 222.0, 0.7)
    local = en.TorqueLinearisation(J).local_boundary(kp, kv, directions_with_axes(48, J))
    # Table 2.2 is within 25 % of isotropic: the boundary moves, but stays below 1 and near the closed form
    assert 0 < local < 1
    assert abs(local - critical_torque_fraction(kp / kv**2)) < 0.1


# ------------------------------------------------------------------------------------------ certified sigma


def test_certified_sigma_is_the_largest_meeting_both_conditions() -> None:
    J = LAMBDA * np.eye(3)
    kp, kv = gd.gains_for_natural_frequency(J, 222.0, 1.0)
    w_min = 10.0
    res = 0.01
    s = gd.certified_torque_fraction(
        J,
        kp,
        kv,
        upper=critical_torque_fraction(kp / kv**2),
        certify=stand_in_certify,
        radius=stand_in_radius,
        min_w_err_rad_s=w_min,
        resolution=res,
    )
    # independent scan of the stand-in's two conditions (region exists, contains the fresh starts)
    step = 5e-4
    grid = np.arange(step, 1.0, step)
    regions = [stand_in_certify(J, kp, kv, x) for x in grid]
    good = [
        x for x, reg in zip(grid, regions, strict=True) if reg.validated and stand_in_radius(reg) >= w_min
    ]
    true = max(good)  # the threshold lies in [true, true + step)
    assert true - res <= s.sigma < true + step
    assert s.w_err_rad_s >= w_min
    assert all(ok == (x < true + step) for x, ok, _, _ in s.tried if abs(x - true) > step)


def test_a_speck_is_no_guarantee() -> None:
    J = LAMBDA * np.eye(3)
    kp, kv = gd.gains_for_natural_frequency(J, 222.0, 1.0)
    kw: dict[str, Any] = {"upper": 0.97, "certify": stand_in_certify, "radius": stand_in_radius}
    loose = gd.certified_torque_fraction(J, kp, kv, min_w_err_rad_s=0.0, **kw)
    strict = gd.certified_torque_fraction(J, kp, kv, min_w_err_rad_s=30.0, **kw)
    assert strict.sigma < loose.sigma


# ------------------------------------------------------------------------------------------------ noise


def _monte_carlo(model: EstimatorModel, kp: float, kv: float, std: float, seed: int) -> np.ndarray:
    """Seeded run of the REAL update (numeric gains), body at rest at the identity, noisy attitude: the
    outputs (tau_est, omega_corrected) after the transient, shape (6, N)."""
    g = model.config.gains
    upd = build_torque_update(
        model, ObserverGains.create(g.kp_force, g.kv_force, kp, kv), sign_mode="memoryless"
    )
    n = np.random.default_rng(seed).standard_normal((3, MC_STEPS)) * std
    ang = np.linalg.norm(n, axis=0)
    q = np.vstack([np.cos(ang / 2), np.sin(ang / 2) * n / ang])  # exp of the rotation vector
    full = initial_state(model, np.zeros(3), [1.0, 0.0, 0.0, 0.0])
    xs = full[19:]
    x = ca.SX.sym("x", 19)
    qq = ca.SX.sym("q", 4)
    o = upd(state=x, attitude=qq, wrench=ca.DM.zeros(6), extra_torque=ca.DM.zeros(3))
    step = ca.Function("step", [x, qq], [o["state_next"], ca.vertcat(o["tau_est"], o["omega_corrected"])])
    _, y = step.mapaccum("run", MC_STEPS, [0], [0])(xs, q)
    return np.asarray(y)[:, MC_TRANSIENT:]


def _standard_error_of_std(
    lin: en.NoiseLinearisation, kp: float, kv: float, std: float, n: int
) -> np.ndarray:
    """Standard error of a sample standard deviation of each output over ``n`` correlated samples:
    ``Var(s^2) = (2/n) sum_j gamma(j)^2`` (stationary Gaussian), ``gamma`` the autocovariance of the linear
    model, ``se(s) = se(s^2) / (2 s)``."""
    import scipy.linalg

    A, B, C, D = lin.matrices(kp, kv)
    S = std**2 * np.eye(3)
    P = scipy.linalg.solve_discrete_lyapunov(A, B @ S @ B.T)
    g0 = np.diag(C @ P @ C.T + D @ S @ D.T)
    total = g0**2
    Aj = np.eye(A.shape[0])
    for _ in range(1, MC_LAGS):
        gj = np.diag(C @ (A @ Aj) @ P @ C.T + C @ Aj @ B @ S @ D.T)
        total = total + 2 * gj**2
        Aj = A @ Aj
    return np.sqrt(2 * total / n) / (2 * np.sqrt(g0))


@pytest.mark.parametrize(("kp", "kv"), [(0.16, 0.45), pytest.param(0.2125, 1.844, marks=pytest.mark.slow)])
def test_noise_matches_a_monte_carlo_run_of_the_real_update(
    thesis_flotor: FlotorParams, config: Any, sensor: SensorModel, kp: float, kv: float
) -> None:
    model = EstimatorModel(thesis_flotor, config)
    lin = en.NoiseLinearisation(model)
    std = en.attitude_noise_std(sensor)
    fig = lin.noise(kp, kv, std)
    assert fig is not None and fig.spectral_radius < 1
    y = _monte_carlo(model, kp, kv, std, seed=20261217)
    mc = y.std(axis=1)
    pred = np.concatenate([fig.torque_std_N_m, fig.omega_corrected_std_rad_s])
    se = _standard_error_of_std(lin, kp, kv, std, y.shape[1])
    assert np.all(np.abs(mc - pred) <= MONTE_CARLO_SIGMAS * se), (mc, pred, se)
    # the oracle is sharp: the standard error is a few per cent at most
    assert np.all(se / pred < 0.05)


def test_quantisation_adds_its_variance() -> None:
    s = SensorModel(attitude_noise_rad=3e-7, attitude_quantum_rad=4e-7 * math.sqrt(12))
    assert en.attitude_noise_std(s) == pytest.approx(5e-7, rel=EXACT_REL)


# ---------------------------------------------------------------------------------------------- design


def test_design_recommends_the_largest_certified_range_within_the_cap(sphere_design: gd.GainDesign) -> None:
    d = sphere_design
    ref = d.reference
    assert ref is not None and ref.noise is not None
    assert ref.label == "thesis" and ref.kp == 0.16 and ref.kv == 0.45
    t_cap, w_cap = d.noise_cap * ref.noise.torque_N_m, d.noise_cap * ref.noise.omega_rad_s
    within = [
        i
        for i, r in enumerate(d.rows)
        if r.noise is not None and r.noise.torque_N_m <= t_cap and r.noise.omega_rad_s <= w_cap
    ]
    assert d.recommended is not None and d.recommended in within
    best = d.rows[d.recommended].certified_torque_N_m
    assert best == max(d.rows[i].certified_torque_N_m for i in within) and best > 0
    assert "noise cap: 2 x the thesis gains' noise" in d.reason
    # the stand-in proves nothing for r >= 1 (zeta <= 0.5)
    assert d.rows[0].zeta == 0.5 and d.rows[0].search.sigma == 0
    # every certified sigma lies below the local boundary
    assert all(r.search.sigma < r.local_sigma for r in d.rows)


def test_design_dict_is_json_ready(sphere_design: gd.GainDesign) -> None:
    from workbench.core.json_io import dumps

    data = sphere_design.as_dict()
    text = dumps(data)
    assert "certified_torque_every_direction_N_m" in text
    assert len(data["rows"]) == 4 and data["recommended"] == data["rows"][data["recommended_index"]]
    assert data["design_moment_kg_m2"] == pytest.approx(LAMBDA, rel=EXACT_REL)


def test_no_pair_within_a_tiny_cap(sphere: FlotorParams, config: Any, sensor: SensorModel) -> None:
    d = gd.design_gains(
        sphere,
        222.0,
        config,
        sensor,
        zeta_grid=(1.0,),
        noise_cap=1e-3,
        certify=stand_in_certify,
        radius=stand_in_radius,
    )
    assert d.recommended is None and "no pair of the grid is within it" in d.reason


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"bandwidth_rad_s": -1.0}, "bandwidth"),
        ({"zeta_grid": ()}, "empty"),
        ({"zeta_grid": (0.5, float("nan"))}, "zeta"),
        ({"noise_cap": 0.0}, "noise cap"),
        ({"sigma_resolution": 0.7}, "resolution"),
        ({"min_w_err_rad_s": float("inf")}, "fresh-start"),
    ],
)
def test_design_refuses_bad_input(
    sphere: FlotorParams, config: Any, sensor: SensorModel, kwargs: dict[str, Any], match: str
) -> None:
    args: dict[str, Any] = {"bandwidth_rad_s": 222.0, "certify": stand_in_certify, "radius": stand_in_radius}
    args.update(kwargs)
    bw = args.pop("bandwidth_rad_s")
    with pytest.raises(BadInputError, match=match):
        gd.design_gains(sphere, bw, config, sensor, **args)


def test_best_mode_finds_the_same_recommendation_as_certifying_all(
    sphere: FlotorParams, config: Any, sensor: SensorModel, sphere_design: gd.GainDesign
) -> None:
    full = gd.design_gains(
        sphere,
        222.0,
        config,
        sensor,
        zeta_grid=(0.5, 0.7, 1.0, 2.0),
        certify_mode="all",
        certify_reference=False,
        certify=stand_in_certify,
        radius=stand_in_radius,
    )
    assert full.recommended is not None and full.recommended == sphere_design.recommended
    r_all, r_best = full.rows[full.recommended], sphere_design.rows[sphere_design.recommended]
    assert r_best.search.sigma == r_all.search.sigma
    # fewer certifications in "best" mode, and the pairs it did not search fully are labelled
    n_best = sum(len(r.search.tried) for r in sphere_design.rows)
    n_all = sum(len(r.search.tried) for r in full.rows)
    assert n_best < n_all
    assert {r.search.status for r in sphere_design.rows} <= set(gd.SEARCH_STATUSES)


def test_certification_off_gives_no_recommendation(
    sphere: FlotorParams, config: Any, sensor: SensorModel
) -> None:
    d = gd.design_gains(sphere, 222.0, config, sensor, zeta_grid=(0.7, 1.0), certify_mode="none")
    assert d.recommended is None and "certification off" in d.reason
    assert all(r.search.status == "not searched" and r.local_sigma > 0 for r in d.rows)


def test_fresh_start_radius_is_inside_the_region(rng: Any) -> None:
    """The closed-form radius of a region with the atlas's P: every sampled fresh start within it lies in
    {z^T P z <= rho}, and it is below the exact radius of that P (derived in stand_in_radius)."""
    from workbench.studies.atlas.regional import analytic_lyapunov_matrix

    J = LAMBDA * np.eye(3)
    kp, kv = gd.gains_for_natural_frequency(J, 222.0, 1.0)
    sigma = 0.3
    base = stand_in_certify(J, kp, kv, sigma)
    P = analytic_lyapunov_matrix()

    @dataclass(frozen=True)
    class Region(StandInRegion):
        P: np.ndarray = field(default_factory=lambda: P)

    reg = Region(base.J, kp, kv, sigma, base.rho, True)
    R = gd.fresh_start_radius(reg)
    exact = stand_in_radius(reg)
    assert 0 < R <= exact
    w = rng.standard_normal((5000, 3))
    w *= (R * rng.uniform(0, 1, 5000) ** (1 / 3) / np.linalg.norm(w, axis=1))[:, None]
    p = rng.standard_normal((5000, 3))
    p *= (sigma / np.linalg.norm(p, axis=1))[:, None]
    z = np.hstack([w @ J / kv - p, -p])  # z = (m - p, e - p) with m = J w / kv, e = 0
    assert np.max(np.einsum("ni,ij,nj->n", z, P, z)) <= base.rho
