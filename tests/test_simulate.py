"""The closed loop: PID holds the flotor, timing conventions, delay, determinism, compiled = VM."""

import dataclasses

import numpy as np
import pytest

from workbench.core.compiled import compiler_available
from workbench.model.environment import ContactPlane, ImpulseWrench, StepWrench
from workbench.model.quaternion import quat_conjugate, quat_log, quat_multiply
from workbench.model.rigid_body import load_flotor
from workbench.simulation.pid import PIDGains, pid_controller
from workbench.simulation.simulate import (
    InitialState,
    Scenario,
    SensorModel,
    SimulationResult,
    Simulator,
    simulate,
)


@pytest.fixture
def flotor(models_dir):
    return load_flotor(models_dir / "flotor.toml")


@pytest.fixture
def pid_scenario(flotor):
    return Scenario(
        "pid",
        4.0,
        flotor,
        pid_controller(PIDGains(), flotor, 500.0),
        initial=InitialState(
            position=np.array([1e-3, -5e-4, 2e-4]), attitude=np.array([np.cos(1e-3), 0, np.sin(1e-3), 0])
        ),
        sensor=SensorModel(1e-6, 1e-5, 3e-7, 3e-6, ad_skew=True),
        computation_delay=True,
        seed=3,
    )


def test_pid_holds_the_flotor(pid_scenario):
    res = simulate(pid_scenario)
    p, q = res.signals["position"], res.signals["attitude"]
    late = res.t > 2.0
    assert np.abs(p[late]).max() < 2e-5  # within 20 um of the set point after 2 s
    assert (2 * np.arccos(np.abs(q[late, 0]))).max() < 2e-4  # within 0.2 mrad
    # It had to work: the start was 1 mm off and gravity is cancelled by the command.
    assert np.abs(p[0, 0]) == pytest.approx(1e-3)
    assert res.signals["wrench_applied"][late, 2].mean() == pytest.approx(0.604 * 9.81, rel=1e-3)


def test_same_seed_same_numbers_other_seed_other_noise(pid_scenario):
    sim = Simulator(pid_scenario)
    a, b, c = sim.run(), sim.run(), sim.run(seed=4)
    for k in a.signals:
        np.testing.assert_array_equal(a.signals[k], b.signals[k])
    assert not np.array_equal(a.signals["position_measured"], c.signals["position_measured"])


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
def test_compiled_loop_equals_virtual_machine(pid_scenario, tmp_path, monkeypatch):
    monkeypatch.setenv("MAGLEV_WORKBENCH_CACHE", str(tmp_path))
    short = dataclasses.replace(pid_scenario, duration_s=0.5)
    a, b = simulate(short, compiled=False), simulate(short, compiled=True)
    assert b.metadata["compiled"] and not a.metadata["compiled"]
    for k in a.signals:
        np.testing.assert_allclose(a.signals[k], b.signals[k], rtol=1e-12, atol=1e-15)


def test_sensor_noise_has_the_stated_spread(flotor):
    scn = Scenario("still", 2.0, flotor, gravity_m_s2=0.0, sensor=SensorModel(2e-6, 3e-5), seed=9)
    s = simulate(scn).signals
    np.testing.assert_allclose((s["position_measured"] - s["position"]).std(axis=0), 2e-6, rtol=0.05)
    rot = 2 * s["attitude_measured"][:, 1:]  # small angles: the vector part is half the rotation vector
    np.testing.assert_allclose(rot.std(axis=0), 3e-5, rtol=0.05)


def test_ad_skew_delays_each_coordinate_by_its_conversion_age(models_dir):
    # Centre of mass at the origin: the origin drifts at constant velocity while the body turns.
    body = load_flotor(models_dir / "simulation_flotor.toml")
    v = np.array([0.02, -0.03, 0.01])
    w = np.array([0.5, -0.2, 0.3])
    scn = Scenario(
        "drift",
        0.2,
        body,
        gravity_m_s2=0.0,
        initial=InitialState(velocity=v, omega_body=w),
        sensor=SensorModel(ad_skew=True),
    )
    s = simulate(scn).signals
    k = 50
    # The measurement used at t_k was taken over the previous interval: x is 500 us old, rz current.
    lag = np.array([500e-6, 400e-6, 300e-6])
    np.testing.assert_allclose(s["position_measured"][k], s["position"][k] - v * lag, atol=1e-13)
    # Rotation about body axes at constant body rate (free rotation, nearly constant for small t).
    rel = quat_log(quat_multiply(quat_conjugate(s["attitude"][k]), s["attitude_measured"][k]))
    w_k = s["omega_body"][k]
    np.testing.assert_allclose(rel, -w_k * np.array([200e-6, 100e-6, 0.0]), atol=1e-7)
    assert abs(rel[0]) > 5e-5  # the skew is really there


def test_computation_delay_applies_each_command_one_interval_late(pid_scenario):
    s = simulate(dataclasses.replace(pid_scenario, duration_s=0.1)).signals
    np.testing.assert_allclose(s["wrench_applied"][1:], s["wrench_command"][:-1], atol=1e-15)
    s0 = simulate(dataclasses.replace(pid_scenario, duration_s=0.1, computation_delay=False)).signals
    np.testing.assert_allclose(s0["wrench_applied"], s0["wrench_command"], atol=1e-15)


def test_impulse_changes_momentum_by_its_size(models_dir):
    body = load_flotor(models_dir / "simulation_flotor.toml")  # force through the centre of mass: no turning
    J = np.array([0.002, -0.001, 0.003, 0, 0, 0])
    scn = Scenario("kick", 0.05, body, gravity_m_s2=0.0, environment=(ImpulseWrench.create(J, 0.0101, 3e-4),))
    s = simulate(scn).signals
    np.testing.assert_allclose(body.mass * s["velocity"][-1], J[:3], rtol=1e-12)
    np.testing.assert_allclose(s["wrench_env"][:, :3].sum(axis=0) * 2e-3, J[:3], rtol=1e-12)


def test_step_is_logged_with_its_exact_interval_mean(flotor):
    scn = Scenario(
        "step", 0.02, flotor, gravity_m_s2=0.0, environment=(StepWrench.create([1, 0, 0, 0, 0, 0], 0.0105),)
    )
    s = simulate(scn).signals
    assert s["wrench_env"][4, 0] == 0.0 and s["wrench_env"][5, 0] == pytest.approx(0.75)
    assert s["wrench_env"][6, 0] == pytest.approx(1.0)


def test_resting_on_a_contact_plane_carries_the_weight(flotor):
    # Contact point straight below the centre of mass, so the weight makes no torque about it.
    c = flotor.com
    plane = ContactPlane.create([0, 0, 1], -0.001, [c[0], c[1], c[2] - 0.002], 2e4, 50.0)
    start = np.array([-c[0], -c[1], -0.001 - c[2] + 0.002])
    scn = Scenario("rest", 2.0, flotor, contact=plane, initial=InitialState(position=start))
    s = simulate(scn).signals
    assert s["wrench_env"][-1, 2] == pytest.approx(flotor.mass * 9.81, rel=1e-6)
    settled = start[2] - flotor.mass * 9.81 / 2e4
    assert s["position"][-1, 2] == pytest.approx(settled, rel=1e-6)


def test_result_files_round_trip(pid_scenario, tmp_path):
    res = simulate(dataclasses.replace(pid_scenario, duration_s=0.05))
    back = SimulationResult.from_npz(res.to_npz(tmp_path / "r"))
    for k in res.signals:
        np.testing.assert_array_equal(back.signals[k], res.signals[k])
    csv = res.to_csv(tmp_path / "r").read_text().splitlines()
    assert csv[0].startswith("t,position_0,position_1,position_2,velocity_0")
    assert len(csv) == 1 + len(res.t)


def test_bad_scenarios_are_rejected(flotor):
    with pytest.raises(ValueError, match="duration_s must be > 0"):
        Scenario("x", 0.0, flotor)
    with pytest.raises(ValueError, match="unit quaternion"):
        InitialState(attitude=np.array([1.0, 1.0, 0, 0]))
    with pytest.raises(ValueError, match="position_noise_m must be"):
        SensorModel(position_noise_m=-1.0)


def test_excitation_force_point_adds_its_moment():
    from workbench.simulation.simulate import Excitation

    at_origin = Excitation(0.5, 1e-3, 15.0, seed=2).samples(200, 500.0)
    r = (0.001, -0.002, 0.03)
    moved = Excitation(0.5, 1e-3, 15.0, seed=2, force_point_m=r).samples(200, 500.0)
    np.testing.assert_array_equal(moved[:, :3], at_origin[:, :3])
    np.testing.assert_allclose(moved[:, 3:], at_origin[:, 3:] + np.cross(r, at_origin[:, :3]), atol=1e-15)
    with pytest.raises(ValueError, match="force_point_m"):
        Excitation(0.5, 1e-3, 15.0, force_point_m=(0.0, 1.0))  # type: ignore[arg-type]


def test_controller_may_read_the_true_plant_state(flotor):
    import casadi as ca

    from workbench.model.controller import PLANT_STATE_INPUT, STEP_INPUTS, STEP_OUTPUTS, ControllerModel

    s, p, q, w, t, x = (
        ca.SX.sym(n, k) for n, k in (("s", 1), ("p", 3), ("q", 4), ("w", 6), ("t", 1), ("x", 13))
    )
    step = ca.Function(
        "truth",
        [s, p, q, w, t, x],
        [ca.SX.zeros(6), s, x[0:6]],
        [*STEP_INPUTS, PLANT_STATE_INPUT],
        list(STEP_OUTPUTS),
    )
    ctrl = ControllerModel.create("truth", step, np.zeros(1), (("seen", 6),))
    assert ctrl.uses_plant_state
    scn = Scenario(
        "fall", 0.05, flotor, ctrl, sensor=SensorModel(1e-3, 1e-3), initial=InitialState(velocity=np.ones(3))
    )
    sig = simulate(scn).signals
    np.testing.assert_array_equal(sig["ctrl.seen"][:, :3], sig["position"])
    np.testing.assert_array_equal(sig["ctrl.seen"][:, 3:], sig["velocity"])


def test_with_inputs_reuses_the_loop_only_when_it_may(pid_scenario):
    from workbench.simulation.simulate import Excitation

    sim = Simulator(dataclasses.replace(pid_scenario, duration_s=0.2))
    varied = dataclasses.replace(pid_scenario, duration_s=0.3, seed=8, excitation=Excitation(0.1, 1e-4, 20.0))
    a = sim.with_inputs(varied).run()
    b = simulate(varied)
    for k in a.signals:
        np.testing.assert_array_equal(a.signals[k], b.signals[k])
    with pytest.raises(ValueError, match="computation_delay differs"):
        sim.with_inputs(dataclasses.replace(pid_scenario, computation_delay=False))


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
def test_runs_of_one_loop_share_it_and_switch_to_compiled_with_the_same_numbers(
    pid_scenario, tmp_path, monkeypatch
):
    import importlib

    from workbench.core import compiled

    monkeypatch.setenv("MAGLEV_WORKBENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "TIER_UP_EVALUATIONS", 150)
    # the module (the package's name ``simulate`` is the function)
    monkeypatch.setattr(importlib.import_module("workbench.simulation.simulate"), "_LOOPS", {})
    short = dataclasses.replace(pid_scenario, duration_s=0.2)  # 100 updates
    vm = simulate(short, compiled=False)
    a, b = Simulator(short), Simulator(dataclasses.replace(short, seed=3))
    assert a._loop is b._loop  # the same loop: built once
    first, second = a.run(), b.run()  # 100 updates on the machine, then the 200th update compiled
    assert not first.metadata["compiled"] and second.metadata["compiled"]
    for k in vm.signals:
        np.testing.assert_array_equal(first.signals[k], vm.signals[k])
        np.testing.assert_array_equal(second.signals[k], vm.signals[k])
