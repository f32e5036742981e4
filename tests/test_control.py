"""Tests of workbench.control: the RCC law's exactness, gains, controller step, linear analysis, bad input."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

from workbench.control import (
    LoopBuilder,
    RCCConfig,
    RCCGains,
    WrenchLimits,
    analyse_closed_loop,
    build_rcc_step,
    check_config,
    closed_loop_residual,
    controller_from_table,
    environment_forcing,
    linearise_closed_loop,
    load_control_config,
    pack_params,
    rcc_controller,
    rcc_law,
    spectral_radius,
)
from workbench.core.model_files import ModelFileError
from workbench.core.tolerances import EXACT_ABS, EXACT_REL
from workbench.estimation.corrected_observers import build_corrected_update
from workbench.estimation.observers import EstimatorModel, build_estimator_update, load_observer_config
from workbench.model.actuation import load_actuation
from workbench.model.plant import state_derivative
from workbench.model.quaternion import quat_exp, quat_multiply, random_unit_quaternions, rotation_matrix
from workbench.model.rigid_body import FlotorParams, load_flotor
from workbench.simulation.simulate import InitialState, Scenario, Simulator

MODELS = Path(__file__).resolve().parents[1] / "models"
FLOTOR = load_flotor(MODELS / "flotor.toml")
OBS = load_observer_config(MODELS / "observers.toml")
G = [0.0, 0.0, -9.81]


def _gains() -> RCCGains:
    return RCCGains.from_stiffness(FLOTOR, [4000, 3000, 5000], [0.2, 0.05, 0.3], 0.7, 0.9)


def test_closed_loop_is_exactly_695_at_random_states() -> None:
    rng = np.random.default_rng(1)
    f = closed_loop_residual()
    g = _gains()
    for _ in range(10):
        r = rng.normal(0, 0.05, 3)
        q_ref = random_unit_quaternions(rng, 1)[0]
        q = random_unit_quaternions(rng, 1)[0]
        x = np.concatenate([rng.normal(0, 0.01, 3), rng.normal(0, 0.1, 3), q, rng.normal(0, 2, 3)])
        prm = pack_params(r, g)
        r1, r2 = f(FLOTOR.theta, FLOTOR.theta, prm, x, np.zeros(6), [0.01, 0, 0], q_ref, G)
        scale = np.abs(g.kp1).max() * 0.05 + np.abs(g.kv1).max() * 1.0
        assert np.abs(np.array(r1)).max() <= EXACT_REL * scale * 10 + EXACT_ABS
        assert np.abs(np.array(r2)).max() <= EXACT_REL * scale * 10 + EXACT_ABS
        # An environment wrench enters as predicted by M6^-1 through the remote-centre kinematics.
        we = rng.normal(0, 1, 6) * np.array([1, 1, 1, 0.01, 0.01, 0.01])
        s1, s2 = (
            np.array(v).ravel() for v in f(FLOTOR.theta, FLOTOR.theta, prm, x, we, [0.01, 0, 0], q_ref, G)
        )
        f1, f2 = environment_forcing(FLOTOR.theta, we, q, q_ref, r)
        assert np.abs(f1).max() > 1e-3  # the forcing is not trivially zero
        np.testing.assert_allclose(s1, f1, rtol=0, atol=EXACT_REL * scale * 10 + EXACT_ABS)
        np.testing.assert_allclose(s2, f2, rtol=0, atol=EXACT_REL * scale * 10 + EXACT_ABS)


def test_model_error_breaks_exactness() -> None:
    f = closed_loop_residual()
    wrong = FLOTOR.theta * 1.1
    x = np.concatenate([[0.001, 0, 0], [0.01, 0, 0], [1, 0, 0, 0], [0, 0.5, 0]])
    r1, _ = f(
        FLOTOR.theta, wrong, pack_params([0.05, 0, 0], _gains()), x, np.zeros(6), [0, 0, 0], [1, 0, 0, 0], G
    )
    assert np.abs(np.array(r1)).max() > 1e-3


def test_trajectory_follows_linear_solution() -> None:
    """Integrate the continuous closed loop finely; the remote-centre error follows expm of (6.95)."""
    g = RCCGains.from_stiffness(FLOTOR, [2000] * 3, [0.2] * 3, 0.7, 0.7)
    r = np.array([0.0, 0.0, 0.05])
    prm = pack_params(r, g)
    xs, u = ca.SX.sym("x", 13), ca.SX.sym("u", 6)

    def f(x: ca.SX) -> ca.SX:
        # The law re-evaluated at every RK4 stage: the continuous closed loop, not a sampled one.
        w = rcc_law(FLOTOR.theta, prm, x[0:3], x[3:6], x[6:10], x[10:13], r, [1, 0, 0, 0], G)[0]
        return state_derivative(x, w, ca.DM(FLOTOR.theta), ca.DM(G))

    h = 1e-4
    k1 = f(xs)
    k2 = f(xs + h / 2 * k1)
    k3 = f(xs + h / 2 * k2)
    k4 = f(xs + h * k3)
    xn = xs + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function("s", [xs, u], [xn]).mapaccum(2000)
    x0 = np.array([0.001, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0])
    X = np.array(step(x0, np.zeros((6, 2000)))).T
    pR = X[:, 0:3] + np.array([rotation_matrix(q) @ r for q in X[:, 6:10]]) - r
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-g.kp1, -g.kv1]])
    t = h * np.arange(1, 2001)
    lin = np.array(
        [scipy.linalg.expm(A * tk) @ np.concatenate([[0.001, 0, 0], [0, 0, 0]]) for tk in t[199::200]]
    )
    np.testing.assert_allclose(pR[199::200], lin[:, 0:3], rtol=0, atol=1e-12)


def test_gains_from_stiffness_and_validation() -> None:
    g = RCCGains.from_stiffness(FLOTOR, [4000, 4000, 4000], [2.0, 0.05, 2.0], 0.7, 0.7)
    np.testing.assert_allclose(FLOTOR.mass * g.kp1, 4000 * np.eye(3), rtol=1e-12)
    np.testing.assert_allclose(FLOTOR.inertia_com @ g.kp2, np.diag([2.0, 0.05, 2.0]), rtol=1e-10, atol=1e-14)
    with pytest.raises(ValueError, match=r"position .* stable"):
        RCCGains.create([-1, 1, 1], [1, 1, 1], [1, 1, 1], [1, 1, 1])
    with pytest.raises(ValueError, match="damping ratio"):
        RCCGains.from_stiffness(FLOTOR, [1, 1, 1], [1, 1, 1], 0.0, 0.7)
    with pytest.raises(ValueError, match="3 finite numbers"):
        RCCGains.create([1, 1], [1, 1, 1], [1, 1, 1], [1, 1, 1])


@pytest.mark.parametrize("source", ["differentiated", "observer", "output_corrected", "input_corrected"])
def test_controller_holds_hover_and_emits_signals(source: str) -> None:
    cfg = RCCConfig("t", FLOTOR, np.array([0.05, 0, 0]), _gains(), velocity_source=source, observer=OBS)
    ctrl = rcc_controller(cfg)
    names = dict(ctrl.signal_names)
    assert "wrench_rcc" in names and "flags" in names
    assert ("wrench_est" in names) == (source != "differentiated")
    u, x1, _ = ctrl.step(ctrl.initial_state, [0, 0, 0], [1, 0, 0, 0], np.zeros(6), 0.0)
    # At the reference at rest the law is the gravity feedforward of the controller's model.
    th = FLOTOR.theta
    expect = np.concatenate([[0, 0, th[0] * 9.81], np.cross(th[1:4], [0, 0, 9.81])])
    np.testing.assert_allclose(np.array(u).ravel(), expect, rtol=1e-9, atol=1e-12)
    # A non-finite measurement holds the previous wrench and raises the fault flag.
    u2, _, sig2 = ctrl.step(x1, [np.nan, 0, 0], [1, 0, 0, 0], np.array(u).ravel(), 0.002)
    np.testing.assert_allclose(np.array(u2).ravel(), np.array(u).ravel())
    assert float(np.array(sig2).ravel()[-3]) == 1.0


def test_true_source_reads_plant_state_and_holds_hover() -> None:
    cfg = RCCConfig("t", FLOTOR, np.zeros(3), _gains(), velocity_source="true")
    ctrl = rcc_controller(cfg)
    assert ctrl.uses_plant_state
    step, _, _ = build_rcc_step(cfg, true_velocity=True)
    assert "velocity" in step.name_in()
    # The velocity it uses is the plant state's: a plant moving at 1 cm/s along x gets damped.
    xp = np.array([0, 0, 0, 0.01, 0, 0, 1, 0, 0, 0, 0, 0, 0.0])
    u, _, sig = ctrl.step(ctrl.initial_state, [0, 0, 0], [1, 0, 0, 0], np.zeros(6), 0.0, xp)
    names = [n for n, _ in ctrl.signal_names]
    i = sum(k for n, k in ctrl.signal_names[: names.index("velocity")])
    np.testing.assert_allclose(np.array(sig).ravel()[i : i + 3], [0.01, 0, 0])
    np.testing.assert_allclose(float(np.array(u)[0, 0]), -FLOTOR.mass * _gains().kv1[0, 0] * 0.01, rtol=1e-9)
    scn = Scenario(
        "true_hover",
        0.4,
        FLOTOR,
        ctrl,
        computation_delay=True,
        initial=InitialState(position=np.array([1e-4, 0, 0])),
    )
    res = Simulator(scn, compiled=False).run(progress=False)
    e = res.signals["ctrl.remote_centre_error"]
    assert np.abs(e[-50:]).max() < 0.1 * np.abs(e[:5]).max()


def test_model_error_equilibrium_for_every_source() -> None:
    """With a wrong mass and inertia the observers see a constant "environment" wrench: an equilibrium near
    hover exists for every source; the corrected velocities vanish there, the uncorrected one is biased."""
    m = FLOTOR.mass * 1.1
    cx = np.cross(np.eye(3), FLOTOR.com)
    wrong = FlotorParams.create(m, FLOTOR.com, FLOTOR.inertia_com * 1.2 - m * cx @ cx)
    g = RCCGains.from_stiffness(wrong, [4000] * 3, [0.2] * 3, 0.7, 0.7)
    offsets = {}
    for source in ("true", "observer", "output_corrected", "input_corrected"):
        cfg = RCCConfig("t", wrong, np.zeros(3), g, velocity_source=source, observer=OBS, plant=FLOTOR)
        lb = LoopBuilder(cfg)
        lin = lb.linearise(cfg.params)
        zn, y = (np.array(v).ravel() for v in lb.map(lin.z_eq, lin.u_eq, np.zeros(6), cfg.params))
        np.testing.assert_allclose(zn, lin.z_eq, rtol=0, atol=1e-9)
        np.testing.assert_allclose(y, lin.u_eq, rtol=0, atol=1e-9)
        sig = lb.signals_at(lin, cfg.params)
        offsets[source] = sig["remote_centre_error"][2]
        speed = np.linalg.norm(sig["velocity"])
        if source == "observer":
            assert speed > 1e-3  # biased by the model-error force it does not estimate into v_hat
        else:
            assert speed < 1e-8
        assert spectral_radius(lin) < 1
    # The 10 % mass error lifts the flotor by about (0.1/1.1) g / Kp1 when the velocity used is unbiased
    # (exactly so up to the small centre-of-mass coupling), the same for every unbiased source.
    kp = g.kp1[2, 2]
    for source in ("output_corrected", "input_corrected"):
        assert offsets[source] == pytest.approx(offsets["true"], rel=1e-6)
    assert offsets["true"] == pytest.approx(9.81 * (1 - 1 / 1.1) / kp, rel=1e-2)
    assert offsets["observer"] > 1.5 * offsets["true"]


def test_current_saturation_clips_coils() -> None:
    act = load_actuation(MODELS / "actuation.toml")
    cfg = RCCConfig(
        "t",
        FLOTOR,
        np.zeros(3),
        _gains(),
        velocity_source="differentiated",
        limits=WrenchLimits(actuation=act),
        saturate_currents=True,
    )
    ctrl = rcc_controller(cfg)
    # 5 mm off: the law asks for 20 N, beyond the coils.
    u, _, sig = ctrl.step(ctrl.initial_state, [0.005, 0, 0], [1, 0, 0, 0], np.zeros(6), 0.0)
    cur = act.inverse @ np.array(u).ravel()
    assert np.abs(cur).max() == pytest.approx(act.current_limits.max(), rel=1e-12)
    assert float(np.array(sig).ravel()[-2]) == 1.0  # the saturation flag
    with pytest.raises(ValueError, match="saturate_currents needs"):
        RCCConfig(
            "t", FLOTOR, np.zeros(3), _gains(), velocity_source="differentiated", saturate_currents=True
        )


def test_linear_analysis_true_velocity_matches_delayed_double_integrator() -> None:
    """With true velocities and one sample of delay, the position poles are those of the sampled
    m x'' = K_pos-law of one axis: independently, z^2 (z - 1)^2-type characteristic from the ZOH."""
    K, zeta = 4000.0, 0.7
    g = RCCGains.from_stiffness(FLOTOR, [K] * 3, [0.2] * 3, zeta, zeta)
    cfg = RCCConfig("t", FLOTOR, np.zeros(3), g, velocity_source="true")
    lin = linearise_closed_loop(cfg)
    ev = np.linalg.eigvals(lin.closed)
    # One axis by hand: plant ZOH of 1/s^2, u_k = -(kp x_(k-1) + kv v_(k-1)) applied one sample late.
    T = 1 / 500
    kp, kv = K / FLOTOR.mass, 2 * zeta * np.sqrt(K / FLOTOR.mass)
    Ad = np.array([[1, T], [0, 1]])
    Bd = np.array([[T * T / 2], [T]])
    M = np.zeros((3, 3))
    M[0:2, 0:2] = Ad
    M[0:2, 2:3] = Bd
    M[2, 0:2] = [-kp, -kv]
    for lam in np.linalg.eigvals(M):
        assert np.min(np.abs(ev - lam)) < 1e-6


def test_analysis_reports_instability() -> None:
    g = RCCGains.from_stiffness(FLOTOR, [20000] * 3, [0.2] * 3, 0.7, 0.7)
    cfg = RCCConfig("t", FLOTOR, np.zeros(3), g, velocity_source="differentiated")
    an = analyse_closed_loop(cfg, margins=False)
    assert an.spectral_radius > 1 and not an.stable


def test_load_configs_and_check(tmp_path: Path) -> None:
    cfg = load_control_config(MODELS / "control" / "fig6_28.toml")
    np.testing.assert_allclose(cfg.remote_centre, [0, 0, 0.05])
    np.testing.assert_allclose(np.diag(cfg.model.inertia_com @ cfg.gains.kp2), [2.0, 0.05, 2.0], rtol=1e-10)
    bad = load_control_config(MODELS / "control" / "unstable_stiffness.toml")
    rep = check_config(bad)
    assert not rep.ok
    assert "position stiffness" in rep.problems[0] and "stable up to" in rep.problems[0]


def test_bad_config_names_field(tmp_path: Path) -> None:
    src = (MODELS / "control" / "fig6_26.toml").read_text()
    p = tmp_path / "c.toml"
    p.write_text(
        src.replace('velocity_source = "output_corrected"', 'velocity_source = "psychic"').replace(
            '"../', f'"{MODELS}/'
        )
    )
    with pytest.raises(ModelFileError, match=r"\[controller\] velocity_source"):
        load_control_config(p)
    p.write_text(
        src.replace("position_damping_ratio = 0.7", "position_damping_ratio = -1").replace(
            '"../', f'"{MODELS}/'
        )
    )
    with pytest.raises(ModelFileError, match="position_damping_ratio"):
        load_control_config(p)
    p.write_text(
        src.replace("remote_centre_cm = [5.0, 0.0, 0.0]", "remote_centre_cm = [5.0, 0.0]").replace(
            '"../', f'"{MODELS}/'
        )
    )
    with pytest.raises(ModelFileError, match="remote_centre_cm"):
        load_control_config(p)


def test_controller_from_table(tmp_path: Path) -> None:
    scn = tmp_path / "s.toml"
    t = {"type": "rcc", "config": str(MODELS / "control" / "fig6_26.toml")}
    ctrl = controller_from_table(t, scn, FLOTOR, 500.0)
    assert ctrl.name == "rcc:fig6_26"
    with pytest.raises(ModelFileError, match="Hz"):
        controller_from_table(t, scn, FLOTOR, 1000.0)
    with pytest.raises(ModelFileError, match="unknown key"):
        controller_from_table({**t, "gain": 1}, scn, FLOTOR, 500.0)


def test_attitude_law_takes_short_way() -> None:
    """q and -q are the same attitude: the law gives the same wrench."""
    prm = pack_params([0.01, 0, 0], _gains())
    q = np.asarray(quat_multiply([1, 0, 0, 0], [0.99, 0.1, 0.05, 0.0]))
    q = q / np.linalg.norm(q)
    a = rcc_law(FLOTOR.theta, prm, [0, 0, 0], [0, 0, 0], q, [0.1, 0, 0], [0, 0, 0], [1, 0, 0, 0], G)[0]
    b = rcc_law(FLOTOR.theta, prm, [0, 0, 0], [0, 0, 0], -q, [0.1, 0, 0], [0, 0, 0], [1, 0, 0, 0], G)[0]
    np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-14)


def _two_call_reference(cfg: RCCConfig, source: str, x0: np.ndarray) -> Any:
    """The former controller step's observer: advance over the last-but-one interval, then read at t_k."""
    emodel = EstimatorModel(cfg.model, cfg.observer)
    upd = build_corrected_update(emodel) if source == "input_corrected" else build_estimator_update(emodel)
    n_o = int(upd.size1_in(0))
    xo, p_prev, q_prev, started = x0[1 : 1 + n_o], x0[1 + n_o : 4 + n_o], x0[4 + n_o : 8 + n_o], False

    def step(p: np.ndarray, q: np.ndarray, w_prev: np.ndarray) -> dict[str, np.ndarray]:
        nonlocal xo, p_prev, q_prev, started
        x_k = upd(state=xo, position=p_prev, attitude=q_prev, wrench=w_prev)["state_next"] if started else xo
        now = upd(state=x_k, position=p, attitude=q, wrench=w_prev)
        xo, p_prev, q_prev, started = np.array(x_k).ravel(), p, q, True
        return {k: np.array(v).ravel() for k, v in now.items()}

    return step


@pytest.mark.parametrize("source", ["observer", "output_corrected", "input_corrected"])
def test_single_update_step_equals_two_call_formulation(source: str) -> None:
    cfg = RCCConfig("t", FLOTOR, np.array([0.05, 0, 0]), _gains(), velocity_source=source, observer=OBS)
    step, x0, names = build_rcc_step(cfg)
    ref = _two_call_reference(cfg, source, x0)
    key = {"observer": "", "output_corrected": "_corrected", "input_corrected": "_input_corrected"}[source]
    offs = np.cumsum([0, *[n for _, n in names]])
    idx = {nm: slice(offs[i], offs[i + 1]) for i, (nm, _) in enumerate(names)}
    rng = np.random.default_rng(7)
    x, w_prev = x0, np.array([0, 0, FLOTOR.theta[0] * 9.81, 0, 0, 0]) + rng.normal(0, 0.5, 6)
    p, phi = np.zeros(3), np.zeros(3)
    for k in range(40):
        p = p + rng.normal(0, 2e-4, 3)
        phi = phi + rng.normal(0, 3e-3, 3)
        q = np.array(quat_exp(phi)).ravel()
        u, x, sig = step(x, p, q, w_prev, 0.002 * k, np.zeros(3), np.zeros(3), cfg.params)
        sig, r = np.array(sig).ravel(), ref(p, q, w_prev)
        for got, want in (
            (sig[idx["velocity"]], r["velocity" + key]),
            (sig[idx["omega_body"]], r["omega_body" + key]),
            (sig[idx["wrench_est"]], r["wrench_est"]),
        ):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * (1 + np.abs(want).max()))
        np.testing.assert_array_equal(sig[idx["observer_flags"]], r["flags"])
        x = np.array(x).ravel()
        # Any applied wrench, not only the command (saturation, a supervisor), must be taken as applied.
        w_prev = np.array(u).ravel() + rng.normal(0, 0.2, 6)
