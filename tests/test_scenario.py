"""Scenario files: the shipped ones load and run; malformed ones are rejected naming file and field."""

import shutil

import casadi as ca
import numpy as np
import pytest

from workbench.core.model_files import ModelFileError
from workbench.model.environment import HandShaking, contact_wrench
from workbench.simulation.scenario import load_scenario


def test_builtin_scenario_loads_with_its_settings(models_dir):
    scn = load_scenario(models_dir / "scenarios" / "pid_hover.toml")
    assert scn.name == "pid_hover" and scn.rate_hz == 500.0 and scn.computation_delay
    assert scn.sensor.ad_skew and scn.sensor.position_noise_m == 7.71e-6  # models/sensors/thesis.toml
    assert scn.controller.name == "pid" and len(scn.environment) == 1
    assert scn.flotor.mass == pytest.approx(0.604)


def test_every_shipped_scenario_loads(models_dir):
    paths = sorted((models_dir / "scenarios").glob("*.toml"))
    assert paths
    for p in paths:
        assert load_scenario(p).n_steps > 0


def write(tmp_path, models_dir, text):
    shutil.copy(models_dir / "flotor.toml", tmp_path / "flotor.toml")
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


BASE = '[scenario]\nname = "x"\nduration_s = 0.1\nflotor = "flotor.toml"\n'


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        ("colour = 3\n", r"s.toml: \[scenario\] has unknown key\(s\) colour"),
        ("[sensor]\nposition_noise_m = -1\n", r"\[sensor\] position_noise_m: expected a number >= 0"),
        ("[initial]\nattitude = [1, 1, 0, 0]\n", r"\[initial\] attitude: expected a unit quaternion"),
        ('[controller]\ntype = "lqr"\n', r"\[controller\] type: expected one of none, pid"),
        ('[controller]\ntype = "pid"\nkp_position_N_m = -5\n', r"kp_position must be > 0"),
        (
            '[[environment]]\ntype = "step"\nwrench = [1, 2]\nstart_s = 0\n',
            r"\[environment #1\] wrench: expected a list of 6",
        ),
        (
            '[[environment]]\ntype = "impulse"\nimpulse = [1,0,0,0,0,0]\n',
            r"\[environment #1\] is missing time_s",
        ),
    ],
)
def test_malformed_scenarios_name_the_field(tmp_path, models_dir, extra, match):
    text = BASE + extra if not extra.startswith("colour") else BASE.replace("flotor =", extra + "flotor =")
    with pytest.raises(ModelFileError, match=match):
        load_scenario(write(tmp_path, models_dir, text))


def test_bad_flotor_reference_is_reported(tmp_path, models_dir):
    (tmp_path / "neg.toml").write_text(
        "[flotor]\nmass_kg = -1\ncom_cm = [0, 0, 0]\ninertia_g_m2 = [[1,0,0],[0,1,0],[0,0,1]]\n"
    )
    p = write(tmp_path, models_dir, BASE.replace("flotor.toml", "neg.toml"))
    with pytest.raises(ModelFileError, match=r"neg.toml.*mass must be > 0"):
        load_scenario(p)
    missing = write(tmp_path, models_dir, BASE.replace("flotor.toml", "nowhere.toml"))
    with pytest.raises(ModelFileError, match=r"nowhere.toml: file not found"):
        load_scenario(missing)


def test_full_featured_scenario(tmp_path, models_dir):
    # Every table and key of the documented format, each checked against the value written (or, for the
    # environment, against the same object built directly in Python) and the contact plane against a force
    # computed by hand.
    text = (
        '[scenario]\nname = "full"\nduration_s = 0.5\nrate_hz = 250.0\nsubsteps = 3\n'
        'computation_delay = true\nseed = 42\ngravity_m_s2 = 0.0\nflotor = "flotor.toml"\n'
        "[initial]\nposition_m = [0.001, -0.002, 0.003]\nvelocity_m_s = [0.01, 0, 0]\n"
        "attitude = [0.6, 0.8, 0, 0]\nomega_body_rad_s = [0, 0.1, 0]\n"
        "[sensor]\nposition_noise_m = 2e-6\nattitude_noise_rad = 3e-6\nposition_quantum_m = 4e-7\n"
        "attitude_quantum_rad = 5e-7\nad_skew = false\n"
        '[controller]\ntype = "pid"\nposition_ref_m = [0, 0, 0.001]\n'
        '[[environment]]\ntype = "hand_shaking"\nrms = [0.1,0.1,0.1,0.001,0.001,0.001]\nstart_s = 0.0\n'
        "stop_s = 0.1\nramp_s = 0.02\n"
        '[[environment]]\ntype = "step"\nwrench = [1, 2, 3, 0.01, 0.02, 0.03]\nstart_s = 0.2\n'
        "[contact]\nnormal = [0, 0, 1]\noffset_m = -0.01\npoint_body_m = [0, 0, 0]\nstiffness_N_m = 1e4\n"
        "damping_N_s_m = 10\n"
        "[excitation]\namplitude_force_N = 0.5\namplitude_torque_Nm = 0.005\ncutoff_hz = 20\nseed = 7\n"
        "force_point_m = [0, 0, 0.03]\n"
    )
    scn = load_scenario(write(tmp_path, models_dir, text))
    assert (scn.name, scn.duration_s, scn.rate_hz, scn.substeps) == ("full", 0.5, 250.0, 3)
    assert scn.computation_delay and scn.seed == 42 and scn.gravity_m_s2 == 0.0
    assert scn.n_steps == 125  # 0.5 s at 250 Hz
    assert scn.flotor.mass == pytest.approx(0.604)
    np.testing.assert_array_equal(scn.initial.position, [0.001, -0.002, 0.003])
    np.testing.assert_array_equal(scn.initial.velocity, [0.01, 0, 0])
    np.testing.assert_array_equal(scn.initial.attitude, [0.6, 0.8, 0, 0])
    np.testing.assert_array_equal(scn.initial.omega_body, [0, 0.1, 0])
    s = scn.sensor
    assert (s.position_noise_m, s.attitude_noise_rad, s.position_quantum_m, s.attitude_quantum_rad) == (
        2e-6,
        3e-6,
        4e-7,
        5e-7,
    )
    assert not s.ad_skew
    assert scn.controller.name == "pid"
    shaking, step = scn.environment
    t0, t1 = np.linspace(0.0, 0.496, 125), np.linspace(0.004, 0.5, 125)
    direct = HandShaking.create([0.1] * 3 + [0.001] * 3, 0.0, 0.1, ramp_s=0.02)
    np.testing.assert_array_equal(shaking.mean_over(t0, t1), direct.mean_over(t0, t1))
    # the step's interval means by hand: none before 0.2 s, half over [0.1, 0.3] s, all of it after
    w = np.array([1, 2, 3, 0.01, 0.02, 0.03])
    means = step.mean_over(np.array([0.0, 0.1, 0.3]), np.array([0.1, 0.3, 0.4]))
    np.testing.assert_allclose(means, np.vstack([0 * w, 0.5 * w, w]), rtol=1e-12, atol=1e-15)
    c = scn.contact
    assert c is not None and np.allclose(c.normal, [0, 0, 1]) and c.offset_m == -0.01
    assert (c.stiffness_N_m, c.damping_N_s_m) == (1e4, 10.0)
    # 2 mm into the floor (z = -0.012 m), moving down at 0.1 m/s: push = k d + b v = 20 N + 1 N along +z
    x = np.r_[0, 0, -0.012, 0, 0, -0.1, 1, 0, 0, 0, 0, 0, 0]
    np.testing.assert_allclose(
        np.ravel(np.array(ca.DM(contact_wrench(ca.DM(x), ca.DM(c.params))))),
        [0, 0, 21.0, 0, 0, 0],
        atol=1e-12,
    )
    e = scn.excitation
    assert e is not None and (e.amplitude_force_N, e.amplitude_torque_Nm, e.cutoff_hz, e.seed) == (
        0.5,
        0.005,
        20,
        7,
    )
    assert tuple(e.force_point_m) == (0, 0, 0.03)


def test_sensor_may_name_a_shared_model_file_but_not_mix_it(tmp_path, models_dir):
    (tmp_path / "sensors").mkdir()
    shutil.copy(models_dir / "sensors" / "thesis.toml", tmp_path / "sensors" / "thesis.toml")
    scn = load_scenario(write(tmp_path, models_dir, BASE + '[sensor]\nmodel = "sensors/thesis.toml"\n'))
    assert scn.sensor.attitude_noise_rad == 7.7e-7 and scn.sensor.ad_skew
    mixed = BASE + '[sensor]\nmodel = "sensors/thesis.toml"\nad_skew = false\n'
    with pytest.raises(ModelFileError, match=r"\[sensor\] has unknown key\(s\) ad_skew"):
        load_scenario(write(tmp_path, models_dir, mixed))
