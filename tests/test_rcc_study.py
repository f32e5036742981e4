"""Tests of workbench.studies.rcc: demonstrations and limits against the thesis's statements (Chapter 6)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from workbench.control import LoopBuilder, RCCConfig
from workbench.core.units import CM
from workbench.report.lint import issue_references, long_paragraphs, missing_inputs
from workbench.report.section import read_section
from workbench.studies import rcc as rcc_study

CLAIMS = (
    "Maximum stiffness 8000 N/m",
    "Corrected observers allow about 2x higher gains",
    "Rotator 40 times stiffer about x than y",
    "RCC stable while the centre is within about 10 cm",
    "Remote-centre image point moves twice as far as the origin",
)


def _cfg(source: str, r_cm: tuple[float, float, float] = (0, 0, 0), K: float = 1000.0) -> RCCConfig:
    plant, obs, limits = rcc_study.study_setup()
    return rcc_study.study_config("t", plant, r_cm, [K] * 3, [0.2] * 3, source, obs, limits)


def test_fig626_reflection_moves_twice_the_origin() -> None:
    out, _ = rcc_study.demo_fig626(duration=2.0)
    # Rotation about a fixed remote centre: the reflection point is twice as far from it as the origin.
    assert out["image_to_origin_ratio_y"] == pytest.approx(2.0, rel=0.05)
    assert out["remote_centre_to_origin_y"] < 0.1


def test_fig628_stiffness_ratio_is_40() -> None:
    out, _ = rcc_study.demo_fig628()
    assert out["ratio"] == pytest.approx(40.0, rel=0.1)
    assert out["stiffness_y_Nm_per_b"] == pytest.approx(out["designed_Nm_per_b"]["y"], rel=0.1)


@pytest.mark.parametrize("source", ["differentiated", "true"])
def test_max_stable_stiffness_is_confirmed_in_simulation(source: str) -> None:
    cfg = _cfg(source)
    lim = rcc_study.max_stable_stiffness(cfg, [0.0, 0.1], rel=0.05)
    ks = lim["stable_N_m"][0]
    assert 1000 < ks < 2e5
    # With the exact model the linearised limit does not depend on the remote-centre distance.
    assert lim["stable_N_m"][1] == pytest.approx(ks, rel=0.05)
    assert lim["actuator_N_m"][0] <= ks
    assert not rcc_study.simulate_stiffness(cfg, 0.8 * ks, duration=0.6)["grew"]
    assert rcc_study.simulate_stiffness(cfg, 1.25 * ks, duration=0.6)["grew"]


def test_observer_is_quieter_than_differentiation_at_equal_stiffness() -> None:
    z = np.zeros(3)
    cd, co = _cfg("differentiated"), _cfg("observer")
    ld, lo = LoopBuilder(cd), LoopBuilder(co)
    i_d = rcc_study.noise_current_rms(ld, cd, z, 4000.0)
    i_o = rcc_study.noise_current_rms(lo, co, z, 4000.0)
    assert i_d.shape == (6,) and np.all(i_d > 0)
    assert i_o.max() < i_d.max()
    # The observer reaches the differentiator's noise current only at a higher stiffness.
    k = rcc_study.equal_noise_stiffness(lo, co, float(i_d.max()), 3e4, rel=0.05)
    assert k > 4000.0
    assert rcc_study.noise_current_rms(lo, co, z, k).max() <= i_d.max()


def test_lever_arm_carries_attitude_noise_into_the_coils() -> None:
    """p_R = p + R r_R: with the 16-bit sensor's attitude error the noise current grows with |r_R|."""
    from dataclasses import replace

    from workbench.model.sensor import load_sensor_file

    sn = load_sensor_file(rcc_study.SENSOR_16BIT)
    cfg = replace(
        _cfg("differentiated"),
        position_noise_m=sn.position_noise_m,
        attitude_noise_rad=sn.attitude_noise_rad,
        position_quantum_m=sn.position_quantum_m,
        attitude_quantum_rad=sn.attitude_quantum_rad,
    )
    lb = LoopBuilder(cfg)
    i0 = rcc_study.noise_current_rms(lb, cfg, np.zeros(3), 8000.0).max()
    i20 = rcc_study.noise_current_rms(lb, cfg, np.array([0.2, 0, 0]), 8000.0).max()
    assert i20 > 1.5 * i0
    no_att = replace(cfg, attitude_noise_rad=0.0, attitude_quantum_rad=0.0)
    j0 = rcc_study.noise_current_rms(lb, no_att, np.zeros(3), 8000.0).max()
    j20 = rcc_study.noise_current_rms(lb, no_att, np.array([0.2, 0, 0]), 8000.0).max()
    assert j20 == pytest.approx(j0, rel=0.05)  # without attitude noise the distance does not matter


def test_saturated_shaking_loses_a_distant_centre_with_differentiation() -> None:
    near = rcc_study.saturated_shaking(_cfg("differentiated", (0, 0, 0), 8000.0), duration=1.0)
    far = rcc_study.saturated_shaking(_cfg("differentiated", (30, 0, 0), 8000.0))
    assert not near["lost"] and near["peak_current_A"] <= 3.0 + 1e-9
    assert far["lost"] and far["saturated_fraction"] > near["saturated_fraction"]


@pytest.mark.slow
def test_run_study_quick(tmp_path: Path) -> None:
    r = rcc_study.run_study(tmp_path, quick=True)
    for name in ("fig6_26.png", "fig6_27.png", "fig6_28_29.png", "stability_chart.png", "rcc_study.md"):
        assert (tmp_path / name).stat().st_size > 0
    data = json.loads((tmp_path / "rcc_study.json").read_text())
    assert data["exactness"]["no_env"] < 1e-9
    assert max(data["fig6_27"]["out_of_plane_fraction"][k] for k in ("origin", "image")) < 0.2
    c = r["charts"]["exact model"]
    assert c["output_corrected"]["stable_N_m"][0] > c["differentiated"]["stable_N_m"][0]
    assert all(np.isfinite(v["stable_N_m"]).all() for per in r["charts"].values() for v in per.values())
    assert rcc_study.THESIS["stable_distance_cm"] * CM == pytest.approx(0.1)
    sec = read_section(tmp_path / "section.json")
    assert sec.key == "rcc" and sec.quick
    assert long_paragraphs(sec) == [] and issue_references(sec) == [] and missing_inputs(sec) == []
    assert "Largest stable position stiffness" in sec.summary and "rotator" in sec.summary
    assert tuple(cl.claim for cl in sec.claims) == CLAIMS
    assert all(cl.measured and cl.reason for cl in sec.claims)
    figs = {b.path for b in sec.blocks if b.kind == "figure"}
    assert {"fig6_26.png", "fig6_27.png", "fig6_28_29.png", "stability_chart.png"} <= figs
