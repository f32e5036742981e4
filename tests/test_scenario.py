"""Scenario files: the shipped ones load and run; malformed ones are rejected naming file and field."""

import shutil

import numpy as np
import pytest

from workbench.core.model_files import ModelFileError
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
    text = BASE + (
        '[controller]\ntype = "pid"\nposition_ref_m = [0, 0, 0.001]\n'
        '[[environment]]\ntype = "hand_shaking"\nrms = [0.1,0.1,0.1,0.001,0.001,0.001]\nstart_s = 0.0\n'
        "stop_s = 0.1\nramp_s = 0.02\n"
        "[contact]\nnormal = [0, 0, 1]\noffset_m = -0.01\npoint_body_m = [0, 0, 0]\nstiffness_N_m = 1e4\n"
        "damping_N_s_m = 10\n"
    )
    scn = load_scenario(write(tmp_path, models_dir, text))
    assert scn.contact is not None and np.allclose(scn.contact.normal, [0, 0, 1])


def test_sensor_may_name_a_shared_model_file_but_not_mix_it(tmp_path, models_dir):
    (tmp_path / "sensors").mkdir()
    shutil.copy(models_dir / "sensors" / "thesis.toml", tmp_path / "sensors" / "thesis.toml")
    scn = load_scenario(write(tmp_path, models_dir, BASE + '[sensor]\nmodel = "sensors/thesis.toml"\n'))
    assert scn.sensor.attitude_noise_rad == 7.7e-7 and scn.sensor.ad_skew
    mixed = BASE + '[sensor]\nmodel = "sensors/thesis.toml"\nad_skew = false\n'
    with pytest.raises(ModelFileError, match=r"\[sensor\] has unknown key\(s\) ad_skew"):
        load_scenario(write(tmp_path, models_dir, mixed))
