"""The Chapter 2 reproduction: the calibrated thesis noise reproduces Table 2.8, the flotor alone meets the
acceptance of issue #3, and the study writes its models and summary."""

import json

import numpy as np
import pytest

from workbench import chapter2 as c2


@pytest.fixture(scope="module")
def scenario():
    from workbench.simulate import load_scenario

    scn = load_scenario(c2.DEFAULT_SCENARIO)
    return c2.design_excitation(c2.with_plant(scn, scn.flotor, "flotor_alone"))


def test_excitation_design_respects_the_motion_limits(scenario):
    pos, ang = c2.peak_motion(c2._simulate(scenario).signals)
    assert pos <= c2.MOTION_LIMITS[0] * 1.05
    assert ang <= c2.MOTION_LIMITS[1] * 1.05
    assert max(pos / c2.MOTION_LIMITS[0], ang / c2.MOTION_LIMITS[1]) > 0.9


@pytest.mark.slow
def test_calibrated_noise_reproduces_table_2_8_and_2_21(scenario):
    b = c2.noise_bias_study(scenario)
    mass_ratio, trace_ratio = c2.shrinkage(b.unfiltered, b.truth)
    assert mass_ratio == pytest.approx(c2.TARGET_MASS_RATIO, abs=0.02)
    assert trace_ratio == pytest.approx(c2.TARGET_TRACE_RATIO, abs=0.03)
    pred = c2._ratios(b.predicted_model, b.truth)
    assert pred[0] == pytest.approx(mass_ratio, abs=0.03)
    assert pred[1] == pytest.approx(trace_ratio, abs=0.05)


@pytest.mark.slow
def test_flotor_alone_meets_the_acceptance(scenario):
    s = c2.run_configuration(scenario, scenario.flotor, "flotor_alone")
    for r in (s.ls, s.rls, s.consistent):
        e = c2.errors(r, s.truth)
        assert e["mass_ok"] and e["com_ok"] and e["inertia_ok"], e
    d = c2.rls_vs_ls(s.rls, s.ls)
    assert d["mass"] <= 0.01 and d["inertia"] <= 0.01


@pytest.mark.slow
def test_study_writes_models_and_summary(tmp_path):
    summary = c2.run_study(tmp_path, names=("flotor_alone", "washer"))
    assert (tmp_path / "flotor_alone.toml").is_file()
    assert (tmp_path / "washer.csv").is_file()
    assert "Table 2.8" in (tmp_path / "summary.md").read_text()
    data = json.loads((tmp_path / "summary.json").read_text())
    assert set(data["configurations"]) == {"flotor_alone", "washer"}
    assert np.isfinite(summary["noise_bias"]["measured_unfiltered"]["mass_ratio"])
