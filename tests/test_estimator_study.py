"""The estimator study: settling-time metric, the shared sensor file, and the full quick run (slow)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from workbench.core.model_files import ModelFileError
from workbench.estimation.contact_band_observer import design_contact_band
from workbench.model.sensor import load_sensor_file
from workbench.report.lint import issue_references, long_paragraphs, missing_inputs
from workbench.report.section import read_section
from workbench.simulation.scenario import load_scenario
from workbench.studies.estimators import (
    CB,
    SENSOR_FILES,
    design_margin,
    design_scan,
    load_context,
    run_study,
    seed_logs,
    seed_study,
    settling_time,
    validation_failures,
    validation_pass,
    velocity_rows,
)


def test_settling_time_of_a_first_order_step() -> None:
    t = np.arange(0, 1, 1e-3)
    y = np.where(t >= 0.2, 1 - np.exp(-(t - 0.2) / 0.01), 0.0)
    ts = settling_time(t, y, 0.2, 1.0, 0.02)
    assert ts == pytest.approx(0.01 * np.log(1 / 0.02), abs=2e-3)
    assert settling_time(t, np.zeros_like(t), 0.2, 1.0, 0.02) == np.inf


def test_design_margin_is_the_tightest_criterion() -> None:
    assert design_margin(11.0, 0.5, 0.002) == pytest.approx(0.1)  # the cut binds
    assert design_margin(20.0, 0.95, 0.002) == pytest.approx(0.05)  # the noise floor binds
    assert design_margin(20.0, 0.5, 0.009) == pytest.approx(0.1)  # the constant-wrench error binds
    assert design_margin(9.0, 0.5, 0.0) < 0 and design_margin(20.0, 1.2, 0.0) < 0


def _validation_log(
    v_cut: float = 12.0,
    w_cut: float = 40.0,
    noise: dict[str, float] | None = None,
    steady_state: tuple[float, float] = (0.002, 0.004),
) -> dict[str, object]:
    """One validation log's record for the contact-band observer, every figure chosen by hand."""
    ratios = {
        "velocity_noise_vs_raw_diff": 0.3,
        "velocity_noise_vs_filtered_diff": 0.7,
        "omega_noise_vs_raw_diff": 0.2,
        "omega_noise_vs_filtered_diff": 0.9,
    }
    ratios.update(noise or {})
    return {
        "seed_offset": 7,
        CB: {"velocity_cut": v_cut, "omega_cut": w_cut, **ratios},
        "contact_band_steady_state_rel": steady_state,
    }


def test_validation_verdict_names_each_missed_criterion() -> None:
    """Hand-made validation logs: 10x cuts (>=), noise floors below raw and filtered differentiation (<) and
    constant-wrench errors below 1 % (<); a log passes only when it misses none, and each miss is named."""
    good = _validation_log()
    assert validation_pass(good) and validation_failures(good) == []
    # the bounds: a cut of exactly 10x is met, a noise ratio of exactly 1 and an error of exactly 1 % are not
    edge = _validation_log(v_cut=10.0, w_cut=10.0)
    assert validation_pass(edge)
    bad = _validation_log(
        v_cut=9.5,
        noise={"omega_noise_vs_filtered_diff": 1.0, "velocity_noise_vs_raw_diff": 1.25},
        steady_state=(0.002, 0.01),
    )
    assert not validation_pass(bad)
    assert validation_failures(bad) == [
        "linear cut 9.5x",
        "velocity noise 1.25 of raw differentiation's",
        "omega noise 1.00 of filtered differentiation's",
        "constant-torque error 1.00%",
    ]
    for one in (
        _validation_log(w_cut=3.0),
        _validation_log(noise={"velocity_noise_vs_filtered_diff": 1.5}),
        _validation_log(steady_state=(0.02, 0.0)),
    ):
        assert not validation_pass(one) and len(validation_failures(one)) == 1


def test_thesis_sensor_file_matches_the_calibrated_identification_scenario(models_dir: Path) -> None:
    """One sensor model: models/sensors/thesis.toml is the identification stage's calibrated noise level."""
    thesis = load_sensor_file(models_dir / "sensors" / "thesis.toml")
    assert (thesis.position_noise_m, thesis.attitude_noise_rad) == (7.71e-6, 7.70e-7)
    assert thesis.ad_skew and thesis.position_quantum_m == 0 and thesis.attitude_quantum_rad == 0
    assert load_scenario(models_dir / "scenarios" / "identification_flotor.toml").sensor == thesis
    for path in sorted((models_dir / "scenarios").glob("estimator_*.toml")):
        assert load_scenario(path).sensor == thesis, path.name
    assert [label for label, _ in SENSOR_FILES] == ["thesis", "16-bit"]


def test_sensor_file_errors_name_the_field(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text("[sensor]\nposition_noise_m = 1e-6\nattitude_noise_rad = 1e-6\nposition_quantum_m = 0.0\n")
    with pytest.raises(ModelFileError, match="attitude_quantum_rad"):
        load_sensor_file(p)
    p.write_text(
        "[sensor]\nposition_noise_m = -1e-6\nattitude_noise_rad = 1e-6\nposition_quantum_m = 0.0\n"
        "attitude_quantum_rad = 0.0\nad_skew = true\n"
    )
    with pytest.raises(ModelFileError, match="position_noise_m"):
        load_sensor_file(p)


CLAIMS = (
    "Force estimator poles at -200 +- 100i",
    "Orientation gains give the same poles (small-angle, J = 0.9 g m^2 I)",
    "Largest measurable torque kp/2",
    "Corrected observer gives lower noise than numerical differentiation",
    "Corrected observer tracks the true velocity under contact",
)


@pytest.mark.slow
def test_quick_study_writes_table_section_and_meets_steady_state(tmp_path: Path) -> None:
    res = run_study(tmp_path, quick=True)
    for name in res["figures"]:
        assert (tmp_path / name).stat().st_size > 0
    table = json.loads((tmp_path / "estimator_table.json").read_text())
    assert table["acceptance"]["thesis"]["steady_state_pass"] is True
    assert (tmp_path / "estimator_table.md").read_text().startswith("# Estimator comparison")
    sec = read_section(tmp_path / "section.json")
    assert sec.key == "estimators" and sec.quick is True
    assert "QUICK RUN" in sec.blocks[0].text
    # a reader's format: short paragraphs, a generated summary, no tracker numbers, every input recorded
    assert long_paragraphs(sec) == [] and issue_references(sec) == [] and missing_inputs(sec) == []
    assert "steady-state errors" in sec.summary and "velocity criteria" in sec.summary
    claims = {c.claim: c for c in sec.claims}
    assert set(CLAIMS) <= set(claims)
    assert claims[CLAIMS[0]].verdict == "confirmed"
    # derived small-angle torque poles -125 +- 183.7i differ from the position poles -200 +- 100i
    assert claims[CLAIMS[1]].verdict == "refuted"
    assert {b.path for b in sec.blocks if b.kind == "figure"} == set(res["figures"])
    obs = res["table"]["observer"]
    # thesis sensor: attitude output correction reaches the 10x cut, and beats raw differentiation on noise
    out = res["table"]["output-corrected (5.92/5.93)"]
    assert out["omega_rms_contact_rad_s"] < obs["omega_rms_contact_rad_s"] / 10
    raw = res["table"]["numerical differentiation (raw backward difference)"]
    assert out["velocity_noise_m_s"] < raw["velocity_noise_m_s"]
    assert res["analysis"]["same_poles_claim_holds"] is False
    # the contact-band observer meets every velocity criterion with the thesis sensor, the thesis-structure
    # corrected observers do not (their linear cut stops short)
    acc = res["acceptance"]["thesis"]
    cb = "contact-band observer (Kalman with the contact's band; not in the thesis)"
    assert acc["met_by"] == [cb]
    assert acc["corrected"][cb]["velocity_error_reduction"] >= 10
    assert acc["corrected"][cb]["omega_error_reduction"] >= 10
    assert res["table"][cb]["force_steady_state_rel"] < 0.01
    assert res["table"][cb]["torque_steady_state_rel"] < 0.01
    assert not acc["corrected"]["output-corrected (5.92/5.93)"]["velocity_pass_10x"]
    # output and input correction track far better than the uncorrected observer, but the angular error of
    # each stays above raw differentiation's (1.1-2x)
    assert claims[CLAIMS[4]].verdict == "partly confirmed"


@pytest.mark.slow
def test_design_scan_and_validation_score_what_they_say() -> None:
    """On a two-point grid and one design/validation seed each: the scan's worst case is over the design
    logs, exactly one design per part is marked, the validation logs are others, and the verdicts follow the
    figures."""
    grid = {
        "linear": (("force_rms_N", (0.5, 2.0)),),
        "angular": (("torque_rms_N_m", (7e-5, 1e-2)),),
    }
    ctx = load_context(quick=True)
    scan = design_scan(ctx, grid=grid, offsets=(0, 1))
    assert [d["part"] for d in scan] == ["linear", "linear", "angular", "angular"]
    for part in ("linear", "angular"):
        rows = [d for d in scan if d["part"] == part]
        assert sum(d["best_margin"] for d in rows) == 1
        best = max(rows, key=lambda d: d["margin"])
        assert best["best_margin"]
    # the worst case over the design logs, recomputed independently for one design
    d = scan[1]
    design = design_contact_band(
        ctx["flotor"], replace(ctx["contact_band"], force_rms_N=2.0), ctx["sensors"]["thesis"]
    )
    cuts = []
    for off in (0, 1):
        lg = seed_logs(ctx, off)
        vrows = velocity_rows(ctx, lg["hand_shaking"], lg["rest"], design)
        cuts.append(vrows["observer"]["velocity_rms_contact_m_s"] / vrows[CB]["velocity_rms_contact_m_s"])
    assert d["cut"] == pytest.approx(min(cuts), rel=1e-12)
    assert d["margin"] == design_margin(d["cut"], d["noise_vs_filtered_diff"], d["steady_state_rel"])
    # the task's RMS widens the angular filter: a large cut and a noise floor above the filtered difference
    wide = scan[3]
    assert wide["cut"] > 30 and wide["noise_vs_filtered_diff"] > 1 and not wide["best_margin"]
    seeds = seed_study(ctx, offsets=(2,))
    (p,) = seeds["per_seed"]
    assert p["seed_offset"] == 2
    # the verdict on the validation log, recomputed from its figures against the estimator targets' bounds
    c = p[CB]
    noise = [c[f"{k}_noise_vs_{ref}_diff"] for k in ("velocity", "omega") for ref in ("raw", "filtered")]
    expected = (
        min(c["velocity_cut"], c["omega_cut"]) >= 10
        and max(noise) < 1
        and max(p["contact_band_steady_state_rel"]) < 0.01
    )
    assert validation_pass(p) is expected
    assert (validation_failures(p) == []) is expected
    worst = seeds["worst"][CB]
    assert worst["velocity_cut_min"] == p[CB]["velocity_cut"]
