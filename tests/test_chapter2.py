"""The Chapter 2 reproduction: the excitation design predicts the simulated motion and keeps it within the
limits, a heavy configuration meets the acceptance of issue #3, Table 2.8 is read from its file and
reproduced, and the study writes its report section."""

import dataclasses
import json

import numpy as np
import pytest

from workbench.core.model_files import ModelFileError
from workbench.model.quaternion import batch_log
from workbench.studies import identification as c2

CLAIMS = (
    "Identification accuracy about 15%",
    "Unfiltered positions shrink the estimates (Table 2.8)",
    "RLS repeatable to within 1% (forgetting factor 0.9999)",
)
VERDICTS = {"confirmed", "refuted", "partly confirmed", "not testable here"}


@pytest.fixture(scope="module")
def scenario():
    from workbench.simulation.simulate import load_scenario

    return load_scenario(c2.DEFAULT_SCENARIO)


@pytest.fixture(scope="module")
def actuation():
    from workbench.model.actuation import load_actuation

    return load_actuation(c2.DEFAULT_ACTUATION)


@pytest.fixture(scope="module")
def steel_block(scenario, actuation):
    from workbench.model.composite_body import load_configuration

    cfg = load_configuration(c2.DEFAULT_CONFIGURATIONS / "washer_steel_block.toml")
    return c2.run_configuration(scenario, cfg.total, "washer_steel_block", cfg.thesis, actuation=actuation)


def test_table_2_8_is_read_from_its_file():
    t = c2.load_table_2_8()
    assert t.table == "2.8" and "Table 2.8" in t.source
    assert t.mass == pytest.approx(0.360)
    assert t.inertia[2, 2] == pytest.approx(0.493e-3)
    assert t.inertia[0, 1] == pytest.approx(-0.010e-3)
    np.testing.assert_array_equal(t.com, np.zeros(3))


def test_table_2_8_file_errors_name_the_field(tmp_path):
    good = c2.DEFAULT_TABLE_2_8.read_text()
    p = tmp_path / "t.toml"
    p.write_text(good.replace("mass_kg = 0.360\n", ""))
    with pytest.raises(ModelFileError, match="mass_kg"):
        c2.load_table_2_8(p)
    p.write_text(good.replace("[0.532, -0.010, 0.021]", "[0.532, -0.011, 0.021]"))
    with pytest.raises(ModelFileError, match="symmetric"):
        c2.load_table_2_8(p)


def test_thesis_like_design_respects_the_motion_limits(scenario):
    scn = c2.design_thesis_excitation(c2.with_plant(scenario, scenario.flotor, "flotor_alone"))
    pos, ang = c2.peak_motion(c2.simulate_reusing_loop(scn).signals)
    assert pos <= c2.MOTION_LIMITS[0] * 1.05
    assert ang <= c2.MOTION_LIMITS[1] * 1.05
    assert max(pos / c2.MOTION_LIMITS[0], ang / c2.MOTION_LIMITS[1]) > 0.9


def test_design_predicts_the_motion_and_keeps_it_within_the_limits(scenario, actuation):
    from workbench.simulation.excitation import prbs_channels

    truth = scenario.flotor
    scn = c2.with_plant(scenario, truth, "flotor_alone")
    resp = c2.closed_loop_responses(scn, actuation)
    exc = c2.design_excitation(scn, resp, actuation, force_point_m=truth.com)
    assert exc.low_hz == c2.EXCITATION_BAND_HZ[0] and exc.cutoff_hz == c2.EXCITATION_BAND_HZ[1]

    # Linear superposition of the channel responses predicts the noise-free run.
    quiet = dataclasses.replace(
        scn,
        excitation=exc,
        sensor=dataclasses.replace(scn.sensor, position_noise_m=0.0, attitude_noise_rad=0.0),
    )
    sg = c2.simulate_reusing_loop(quiet).signals
    ch = prbs_channels(np.random.default_rng(exc.seed), scn.n_steps, scn.rate_hz, exc.cutoff_hz, exc.low_hz)
    pred = np.einsum("tji,j->ti", c2.channel_responses(resp, ch, truth.com, actuation), exc.axis_amplitudes)
    k0 = int(c2.PEAK_SKIP_S * scn.rate_hz)
    actual = np.hstack([sg["position"], batch_log(sg["attitude"])])[k0:]
    scale = np.abs(actual).max(axis=0)
    assert np.all(np.abs(actual - pred[k0:, :6]).max(axis=0) < 0.01 * scale)

    # With the sensor noise: within 1 mm, 1 mrad and the coils' 3 A; some limit is reached.
    res = c2.simulate_reusing_loop(dataclasses.replace(scn, excitation=exc)).signals
    pos, ang = c2.peak_motion(res)
    current = c2.peak_currents(res, actuation).max()
    assert pos <= c2.MOTION_LIMITS[0] and ang <= c2.MOTION_LIMITS[1]
    assert current <= actuation.current_limits.max()
    assert max(pos / c2.MOTION_LIMITS[0], ang / c2.MOTION_LIMITS[1], current / 3.0) > 0.95


def test_heavy_configuration_meets_the_acceptance(steel_block):
    s = steel_block
    e = c2.errors(s.ls, s.truth)
    assert e["mass_ok"] and e["com_ok"] and e["inertia_ok"], e
    assert c2.rls_vs_ls(s.rls, s.ls)["max"] <= c2.ACCEPTANCE["rls_rel"]
    assert c2.meets_acceptance(s)
    # With the equations about the pilot's centre of mass the torque rows hardly see the position noise.
    assert c2.meets_acceptance(s, at_pilot=True)
    assert c2.errors(s.ls_at_pilot, s.truth)["com_m"] < e["com_m"]
    # The excitation force acts at the pilot's centre of mass, a few millimetres from the truth at most.
    np.testing.assert_allclose(s.excitation.force_point_m, s.pilot.com)
    assert np.linalg.norm(s.pilot.com - s.truth.com) < 3e-3
    # Ignoring the A/D timing biases the centre of mass of this body (2.8 cm above the origin).
    assert c2.errors(s.ls_uncorrected, s.truth)["com_m"] > e["com_m"]
    assert s.peak_angle_rad <= c2.MOTION_LIMITS[1] and s.peak_position_m <= c2.MOTION_LIMITS[0]


def test_run_study_checks_its_inputs(tmp_path):
    with pytest.raises(ValueError, match="flotor_alone"):
        c2.run_study(tmp_path, names=("washer",))


@pytest.mark.slow
def test_calibrated_noise_reproduces_table_2_8_and_2_21(scenario):
    scn = c2.design_thesis_excitation(c2.with_plant(scenario, scenario.flotor, "flotor_alone"))
    b = c2.noise_bias_study(scn)
    from workbench.model.rigid_body import load_flotor

    target = c2.shrinkage_targets(c2.load_table_2_8(), load_flotor(c2.DEFAULT_FLOTOR))
    mass_ratio, trace_ratio = c2.shrinkage(b.unfiltered, b.truth)
    assert mass_ratio == pytest.approx(target[0], abs=0.02)
    assert trace_ratio == pytest.approx(target[1], abs=0.03)
    pred = c2.theta_shrinkage(b.predicted_model, b.truth)
    assert pred[0] == pytest.approx(mass_ratio, abs=0.03)
    assert pred[1] == pytest.approx(trace_ratio, abs=0.05)


@pytest.mark.slow
def test_quick_study_meets_the_acceptance_and_writes_its_section(tmp_path):
    from workbench.report.section import read_section

    summary = c2.run_study(tmp_path, quick=True)
    for name, c in summary["configurations"].items():
        assert c["meets_acceptance"], (name, c["errors_ls"], c["rls_vs_ls"])
    sec = read_section(tmp_path / "section.json")
    assert sec.key == "identification" and sec.quick
    assert [c.claim for c in sec.claims] == list(CLAIMS)
    assert all(c.verdict in VERDICTS and c.measured and c.reason for c in sec.claims)
    figures = [b.path for b in sec.blocks if b.kind == "figure"]
    assert "rls_convergence_flotor_alone.png" in figures and "acceleration_spectrum.png" in figures
    assert all((tmp_path / f).is_file() for f in figures)
    captions = " ".join(b.text for b in sec.blocks if b.kind == "table")
    for table in ("2.2", "2.3", "2.4", "2.5", "2.6", "2.7", "2.8"):
        assert f"Table {table}" in captions
    assert "QUICK RUN" in sec.blocks[0].text
    assert (tmp_path / "washer_jr3.toml").is_file() and (tmp_path / "washer_jr3.npz").is_file()
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data["quick"] is True and set(data["configurations"]) == set(c2.CONFIGURATION_ORDER)
