"""Force and torque estimators: discretisation, steady state, sign selection, saturation, faults."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import scipy.integrate

from workbench.core.model_files import ModelFileError
from workbench.core.tolerances import ESTIMATE_STEADY_STATE_REL, INTEGRATOR_REL
from workbench.estimation.observers import (
    FLAG_NAMES,
    FORCE_GAIN_MAX,
    GAIN_ORDER,
    EstimatorModel,
    ObserverGains,
    build_estimator_update,
    build_torque_update,
    force_discretisation,
    force_observer_ode,
    initial_state,
    load_observer_config,
    run_estimator,
    symbolic_gains,
)
from workbench.model.quaternion import quat_exp, quat_multiply, rotation_matrix
from workbench.model.rigid_body import load_flotor

G = np.array([0.0, 0.0, -9.81])


@pytest.fixture
def model(models_dir: Path) -> EstimatorModel:
    return EstimatorModel(
        load_flotor(models_dir / "simulation_flotor.toml"),
        load_observer_config(models_dir / "observers.toml"),
    )


def _rest_log(
    model: EstimatorModel, n: int, f_env: np.ndarray, t_env: np.ndarray, q: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """A body held at rest: the applied wrench cancels gravity and the environment wrench (body frame)."""
    q = np.array([1.0, 0, 0, 0]) if q is None else q
    R = np.asarray(rotation_matrix(q))
    w = np.r_[-f_env - model.flotor.mass * R.T @ G, -t_env]
    return {
        "position_measured": np.zeros((n, 3)),
        "attitude_measured": np.tile(q, (n, 1)),
        "wrench_applied": np.tile(w, (n, 1)),
    }


def test_config_reads_thesis_gains_and_rejects_bad_gains(models_dir: Path, tmp_path: Path) -> None:
    cfg = load_observer_config(models_dir / "observers.toml")
    # Hacksel 1993, Section 3.5
    assert (cfg.gains.kp_force, cfg.gains.kv_force) == (25000.0, 200.0)
    assert (cfg.gains.kp_torque, cfg.gains.kv_torque) == (0.16, 0.45)
    with pytest.raises(ValueError, match="kv_torque"):
        ObserverGains.create(1.0, 1.0, 1.0, -0.45)
    bad = (
        (models_dir / "observers.toml")
        .read_text()
        .replace("kp_force_N_per_m = 25000.0", "kp_force_N_per_m = 0.0", 1)
    )
    p = tmp_path / "bad.toml"
    p.write_text(bad)
    with pytest.raises(ModelFileError, match="kp_force"):
        load_observer_config(p)
    with pytest.raises(ValueError, match="kp"):
        force_observer_ode(0.5, 0.0, 200.0)


def test_linear_discretisation_is_exact(rng: np.random.Generator) -> None:
    """The discrete map equals the ODE with held force and linearly interpolated measurement."""
    m, kp, kv, dt = 0.5, 25000.0, 200.0, 2e-3
    Ad, B0, B1 = force_discretisation(m, kp, kv, dt)
    z0 = rng.standard_normal(2) * [1e-3, 1e-2]
    f, x0, x1 = rng.standard_normal(), 1e-3 * rng.standard_normal(), 1e-3 * rng.standard_normal()

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        x = x0 + (x1 - x0) * t / dt
        return np.array([z[1] + kv / m * (x - z[0]), f / m + kp / m * (x - z[0])])

    ref = scipy.integrate.solve_ivp(rhs, (0, dt), z0, rtol=1e-12, atol=1e-15).y[:, -1]
    got = Ad @ z0 + B0 @ [f, x0] + B1 @ [0.0, (x1 - x0) / dt]
    np.testing.assert_allclose(got, ref, rtol=INTEGRATOR_REL, atol=1e-12)


def test_constant_wrench_steady_state(model: EstimatorModel) -> None:
    f_env, t_env = np.array([1.0, -2.0, 0.5]), np.array([0.01, 0.02, -0.015])
    q = np.asarray(quat_exp([0.3, -0.2, 0.1]))
    r = run_estimator(_rest_log(model, 1000, f_env, t_env, q), model)
    est = r["wrench_est"][-1]
    rel = np.abs(est - np.r_[f_env, t_env]) / np.abs(np.r_[f_env, t_env])
    assert rel.max() < ESTIMATE_STEADY_STATE_REL
    # (3.27): the uncorrected velocity is off by kv f0/(m kp); (5.92) removes it
    g = model.config.gains
    f_I = np.asarray(rotation_matrix(q)) @ f_env
    np.testing.assert_allclose(
        -r["velocity"][-1], g.kv_force * f_I / (model.flotor.mass * g.kp_force), rtol=1e-6
    )
    assert np.abs(r["velocity_corrected"][-1]).max() < 1e-9


def test_cf4_converges_at_fourth_order(model: EstimatorModel) -> None:
    """The attitude observer's step error falls ~16x per halving of the substep (a rotating measurement)."""
    x0 = initial_state(model, np.zeros(3), [1.0, 0, 0, 0], attitude_error=[0.4, -0.3, 0.2])
    x0[19 + 4 : 19 + 7] = [2e-3, -1e-3, 5e-4]  # h_hat: a spinning observer
    q1 = np.asarray(quat_exp([0.02, 0.01, -0.015]))
    w = np.r_[0, 0, 0, 0.01, -0.02, 0.005]

    def step(sub: int) -> np.ndarray:
        f = build_torque_update(model.with_config(substeps=sub))
        return np.array(f(x0[19:], q1, w, np.zeros(3))[0]).ravel()[:7]

    ref = step(16)  # its own error is 256x below step(4)'s: it barely moves the measured ratios
    errs = [np.linalg.norm(step(s) - ref) for s in (1, 2, 4)]
    assert errs[0] / errs[1] > 12 and errs[1] / errs[2] > 12
    assert abs(np.linalg.norm(step(1)[:4]) - 1) < 1e-12


def _spin_log(model: EstimatorModel, n: int, omega_body: np.ndarray) -> dict[str, np.ndarray]:
    """Torque-free rotation of an axisymmetric-free body, integrated accurately (scipy)."""
    J = model.flotor.inertia_com
    dt = model.config.dt

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        q, w = y[:4], y[4:]
        qd = 0.5 * np.asarray(quat_multiply(q, np.r_[0, w]))
        return np.r_[qd, np.linalg.solve(J, -np.cross(w, J @ w))]

    sol = scipy.integrate.solve_ivp(
        rhs, (0, n * dt), np.r_[1.0, 0, 0, 0, omega_body], t_eval=np.arange(n) * dt, rtol=1e-11, atol=1e-13
    )
    Q = sol.y[:4].T / np.linalg.norm(sol.y[:4].T, axis=1, keepdims=True)
    W = np.tile(np.r_[-model.flotor.mass * G, 0, 0, 0], (n, 1))
    return {"position_measured": np.zeros((n, 3)), "attitude_measured": Q, "wrench_applied": W}


def test_first_order_hold_removes_rotation_bias(model: EstimatorModel) -> None:
    """Holding the measurement biases tau_est by ~ kp J^-1 omega dt / 4; interpolating removes it."""
    s = _spin_log(model, 600, np.array([3.0, -2.0, 4.0]))
    x0 = initial_state(model, np.zeros(3), s["attitude_measured"][0], s["wrench_applied"][0])
    x0[19 + 4 : 19 + 7] = model.flotor.inertia_com @ np.array([3.0, -2.0, 4.0])
    foh = run_estimator(s, model, x0=x0)["wrench_est"][300:, 3:]
    zoh = run_estimator(s, model.with_config(measurement_hold="zoh"), x0=x0)["wrench_est"][300:, 3:]
    assert np.abs(foh).max() < 0.02 * np.abs(zoh).max()


def test_sign_selection_chatter_and_hysteresis(model: EstimatorModel, rng: np.random.Generator) -> None:
    """Near e0 = 0, small measurement noise flips a memoryless sgn(e0) often; hysteresis holds the sign.

    The observer is made slow (tiny attitude gains) so that it stays at e0 ~ 0 and only the selection acts.
    """
    slow = model.with_config(gains=ObserverGains.create(25000.0, 200.0, 1e-9, 1e-9))
    n = 300
    Q = np.array([np.asarray(quat_exp(1e-4 * rng.standard_normal(3))) for _ in range(n)])
    log = {
        "position_measured": np.zeros((n, 3)),
        "attitude_measured": Q,
        "wrench_applied": np.tile(np.r_[-slow.flotor.mass * G, 0, 0, 0], (n, 1)),
    }
    x0 = initial_state(slow, np.zeros(3), Q[0], log["wrench_applied"][0], attitude_error=[np.pi, 0, 0])
    sw = FLAG_NAMES.index("sign_switch")
    counts = {
        mode: int(run_estimator(log, slow, sign_mode=mode, x0=x0)["flags"][:, sw].sum())
        for mode in ("memoryless", "hysteresis")
    }
    assert counts["memoryless"] > n // 5
    assert counts["hysteresis"] <= 1


def test_saturation_flag(model: EstimatorModel) -> None:
    J = model.flotor.inertia_com
    kp = model.config.gains.kp_torque
    axis = np.array([1.0, 0.0, 0.0])
    beyond = np.linalg.solve(J, 1.2 * kp / 2 * axis)  # |J tau| = 1.2 kp/2
    within = np.linalg.solve(J, 0.5 * kp / 2 * axis)
    r_b = run_estimator(_rest_log(model, 1500, np.zeros(3), beyond), model)
    r_w = run_estimator(_rest_log(model, 1500, np.zeros(3), within), model)
    sat = FLAG_NAMES.index("saturation")
    assert r_b["flags"][:, sat].sum() > 0
    assert r_w["flags"][:, sat].sum() == 0


def test_nan_measurement_holds_estimate_and_flags(model: EstimatorModel) -> None:
    s = _rest_log(model, 400, np.array([1.0, 0, 0]), np.array([0.0, 0.01, 0.0]))
    bad = {k: v.copy() for k, v in s.items()}
    bad["position_measured"][200, 1] = np.nan
    bad["attitude_measured"][250:253] = np.nan
    bad["wrench_applied"][300, 4] = np.inf
    r = run_estimator(bad, model)
    for key, v in r.items():
        assert np.all(np.isfinite(v)), key
    fault = r["flags"][:, FLAG_NAMES.index("fault")]
    assert set(np.nonzero(fault)[0]) == {200, 250, 251, 252, 300}
    for k in (200, 250, 251, 252):
        np.testing.assert_array_equal(
            r["wrench_est"][k], r["wrench_est"][k - 1] if k != 251 else r["wrench_est"][249]
        )


def test_update_function_interface(model: EstimatorModel) -> None:
    f = build_estimator_update(model)
    assert f.name_in() == ["state", "position", "attitude", "wrench"]
    assert f.name_out() == [
        "state_next",
        "wrench_est",
        "velocity",
        "velocity_corrected",
        "omega_body",
        "omega_body_corrected",
        "flags",
    ]
    ode = force_observer_ode(0.5, 25000.0, 200.0)
    out = ode(x_hat=[0, 0, 0], v_hat=[0, 0, 0], position=[1e-4, 0, 0], force=[0, 0, 0])
    assert float(out["f_est"][0]) == pytest.approx(2.5)


#: Agreement of the symbolic (Taylor, scaling-and-squaring) discretisation with scipy's expm, relative to the
#: largest entry of each matrix: the brief's 1e-12 (measured: below 1e-14).
SYMBOLIC_DISCRETISATION_REL = 1e-12


@pytest.mark.parametrize(
    ("kp", "kv"),
    [
        (25000.0, 200.0),  # the thesis's gains (the default)
        (5000.0, 9.0),  # the second observer's
        (FORCE_GAIN_MAX["kp_force"], FORCE_GAIN_MAX["kv_force"]),  # the largest accepted
        (1.0, 1e-3),
        (FORCE_GAIN_MAX["kp_force"], 1e-3),
        (1e-3, FORCE_GAIN_MAX["kv_force"]),
    ],
)
def test_symbolic_discretisation_equals_the_numeric_one(kp: float, kv: float) -> None:
    m, dt = 0.604, 2e-3
    kps, kvs = ca.SX.sym("kp"), ca.SX.sym("kv")
    f = ca.Function("disc", [kps, kvs], list(force_discretisation(m, kps, kvs, dt)))
    for got, ref in zip(f(kp, kv), force_discretisation(m, kp, kv, dt), strict=True):
        err = np.max(np.abs(np.array(got) - ref)) / np.max(np.abs(ref))
        assert err < SYMBOLIC_DISCRETISATION_REL


def test_symbolic_gains_are_an_input_of_the_update(model: EstimatorModel, rng: np.random.Generator) -> None:
    """At the configured gains the update with run-time gains equals the compiled one; at other gains it
    equals the update built with those gains as numbers."""
    f_sym = build_estimator_update(model, gains=symbolic_gains())
    assert f_sym.name_in() == ["state", "position", "attitude", "wrench", "gains"]
    assert len(GAIN_ORDER) == f_sym.size1_in(4)
    other = ObserverGains.create(12000.0, 90.0, 0.3, 0.2)
    for g in (model.config.gains, other):
        f_num = build_estimator_update(model, gains=g)
        gv = [getattr(g, k) for k in GAIN_ORDER]
        for _ in range(5):
            x0 = initial_state(
                model, 1e-3 * rng.standard_normal(3), [1, 0.01, -0.02, 0.005], None, (0.01, 0, 0.02)
            )
            p = 1e-3 * rng.standard_normal(3)
            q = np.array([1.0, 0.012, -0.018, 0.004]) + 1e-3 * rng.standard_normal(4)
            w = np.r_[0, 0, model.flotor.mass * 9.81, 0, 0, 0] + rng.standard_normal(6) * 0.1
            a, b = f_num(x0, p, q, w), f_sym(x0, p, q, w, gv)
            for u, v in zip(a, b, strict=True):
                u, v = np.array(u), np.array(v)
                np.testing.assert_allclose(v, u, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(u).max()))
    # the gains really entered
    d = np.array(f_sym(x0, p, q, w, [25000.0, 200.0, 0.16, 0.45])[1]) - np.array(f_sym(x0, p, q, w, gv)[1])
    assert np.abs(d).max() > 1e-6


def test_symbolic_gains_must_all_be_symbols(model: EstimatorModel) -> None:
    g = ObserverGains(ca.SX.sym("kp"), 200.0, 0.16, 0.45)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="all numbers or all CasADi SX symbols"):
        build_estimator_update(model, gains=g)


def test_chunked_run_equals_one_accumulated_map(model: EstimatorModel, monkeypatch, rng) -> None:
    import workbench.estimation.accumulate as acc

    n = 23
    lg = _rest_log(model, n, np.array([0.1, -0.2, 0.3]), np.array([1e-3, 0.0, -2e-3]))
    lg["position_measured"] = lg["position_measured"] + 1e-5 * rng.standard_normal((n, 3))
    lg["position_measured"][0] = np.nan  # the run starts at row 1
    whole = run_estimator(lg, model)
    monkeypatch.setattr(acc, "RUN_CHUNK_ROWS", 5)  # 22 rows: four chunks of 5 and one of 2
    chunked = run_estimator(lg, model)
    assert set(chunked) == set(whole)
    for k in whole:
        np.testing.assert_array_equal(chunked[k], whole[k])
