"""Tests of workbench.rcc_study: demonstrations and limits against the thesis's statements (Chapter 6)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from workbench import rcc_study
from workbench.control import RCCConfig, RCCGains
from workbench.units import CM


def test_fig626_reflection_moves_twice_the_origin() -> None:
    out, _ = rcc_study.demo_fig626(duration=2.0)
    # Rotation about a fixed remote centre: the reflection point is twice as far from it as the origin.
    assert out["image_to_origin_ratio_y"] == pytest.approx(2.0, rel=0.05)
    assert out["remote_centre_to_origin_y"] < 0.1


def test_fig628_stiffness_ratio_is_40() -> None:
    out, _ = rcc_study.demo_fig628()
    assert out["ratio"] == pytest.approx(40.0, rel=0.1)
    assert out["stiffness_y_Nm_per_b"] == pytest.approx(out["designed_Nm_per_b"]["y"], rel=0.1)


def test_max_stable_stiffness_is_confirmed_in_simulation() -> None:
    plant, obs, limits = rcc_study._setup()
    g = RCCGains.from_stiffness(plant, [1000] * 3, [0.2] * 3, 0.7, 0.7)
    cfg = RCCConfig("t", plant, np.zeros(3), g, velocity_source="differentiated", observer=obs, limits=limits)
    lim = rcc_study.max_stable_stiffness(cfg, [0.0], rel=0.05)
    ks = lim["stable_N_m"][0]
    assert 1000 < ks < 1e5
    assert not rcc_study.simulate_stiffness(cfg, 0.8 * ks, duration=0.6)["grew"]
    assert rcc_study.simulate_stiffness(cfg, 1.25 * ks, duration=0.6)["grew"]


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
    assert all(d >= 0 for d in c["differentiated"]["distance_cm"])
    assert rcc_study.THESIS["stable_distance_cm"] * CM == pytest.approx(0.1)
