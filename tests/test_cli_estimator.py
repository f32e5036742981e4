"""Tests of ``workbench estimator gains`` (workbench.cli.estimator).

The fast tests replace the SOS certifier by the atlas's analytic region for ``J = lambda I`` (a closed-form
proof for a uniform sphere, kept here as a stand-in); the slow test runs the real certifier.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from workbench.cli import main
from workbench.estimation import gain_design as gd
from workbench.studies.atlas.regional import analytic_roa_level

SPHERE = """[flotor]
name = "uniform sphere"
mass_kg = 0.6
com_cm = [0.0, 0.0, 0.0]
inertia_g_m2 = [[0.9, 0.0, 0.0], [0.0, 0.9, 0.0], [0.0, 0.0, 0.9]]
"""


@dataclass(frozen=True)
class _Region:
    J: np.ndarray
    kv: float
    sigma: float
    rho: float
    validated: bool


def _certify(J: Any, kp: float, kv: float, sigma: float, **_: Any) -> _Region:
    lam = np.linalg.eigvalsh(np.asarray(J, dtype=float))
    level = analytic_roa_level(kp / kv**2, sigma)
    ok = bool(np.ptp(lam) <= 1e-12 * lam[-1]) and level is not None and level > 0
    return _Region(np.asarray(J, dtype=float), kv, sigma, level or 0.0, ok)


def _radius(region: Any) -> float:
    """Exact fresh-start radius of the atlas's V_a (see tests/test_gain_design.py:stand_in_radius)."""
    s, rho = region.sigma, region.rho
    if 4 * rho <= s * s:
        return 0.0
    return float(region.kv * (-s + math.sqrt(4 * rho - s * s)) / 2 / np.linalg.eigvalsh(region.J)[-1])


@pytest.fixture
def stand_in(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(gd, "_default_certifier", lambda: (_certify, _radius))


@pytest.fixture
def sphere_file(tmp_path: Path) -> Path:
    p = tmp_path / "sphere.toml"
    p.write_text(SPHERE)
    return p


def test_json_shape(stand_in: None, sphere_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["estimator", "gains", "--flotor", str(sphere_file), "--quick", "--json"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["bandwidth_rad_s"] == 222.0 and data["flotor"] == "uniform sphere"
    assert [r["zeta"] for r in data["rows"]] == list(gd.QUICK_ZETA_GRID)
    assert data["sigma_resolution"] == 0.04 and data["certify_mode"] == "best"
    row = data["rows"][0]
    for key in (
        "kp_kg2_m4_s2",
        "kv_N_m_s",
        "axis_omega_rad_s",
        "certified_sigma",
        "certified_torque_every_direction_N_m",
        "local_sigma_sampled",
        "torque_noise_std_N_m",
        "omega_corrected_noise_std_rad_s",
        "certify_status",
    ):
        assert key in row
    assert len(row["axis_omega_rad_s"]) == 3 and len(row["torque_noise_std_N_m"]) == 3
    # every axis of the sphere at the target
    assert row["axis_omega_rad_s"] == pytest.approx([222.0] * 3, rel=1e-12)
    assert data["reference"]["kp_kg2_m4_s2"] == 0.16 and data["reference"]["kv_N_m_s"] == 0.45
    rec = data["recommended"]
    assert rec is not None and rec == data["rows"][data["recommended_index"]]
    assert rec["certified_sigma"] > 0 and "noise cap: 2 x the thesis" in data["reason"]
    assert data["files"]["flotor"] == str(sphere_file)


def test_table_has_units_and_the_recommendation(
    stand_in: None, sphere_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(["estimator", "gains", "--flotor", str(sphere_file), "--zeta-grid", "0.7,1", "2", "--quick"])
    assert rc == 0
    out = capsys.readouterr().out
    for header in ("kp (kg^2 m^4 s^-2)", "kv (N m s)", "T_cert (N m)", "tau_noise (N m)", "w_noise (rad/s)"):
        assert header in out
    assert "recommendation  noise cap" in out
    lines = [ln for ln in out.splitlines() if ln[:1] in ("*", "T") or ln.startswith("  ")]
    assert sum(ln.startswith("*") for ln in lines) == 1 and sum(ln.startswith("T ") for ln in lines) == 1


def test_certify_none_is_fast_and_recommends_nothing(
    sphere_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(["estimator", "gains", "--flotor", str(sphere_file), "--certify", "none", "--json"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["recommended"] is None and "certification off" in data["reason"]
    assert len(data["rows"]) == len(gd.DEFAULT_ZETA_GRID)


def test_bad_flotor_file_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "bad_flotor.toml"
    p.write_text("[flotor]\nmass_kg = -1\ncom_cm = [0, 0, 0]\ninertia_g_m2 = [[1,0,0],[0,1,0],[0,0,1]]\n")
    assert main(["estimator", "gains", "--flotor", str(p), "--certify", "none"]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and "mass" in err


def test_missing_flotor_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "nowhere" / "f.toml"
    assert main(["estimator", "gains", "--flotor", str(p)]) == 2
    assert "f.toml" in capsys.readouterr().err


def test_flotor_file_without_its_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "empty.toml"
    p.write_text("[body]\nmass_kg = 1\n")
    assert main(["estimator", "gains", "--flotor", str(p), "--certify", "none"]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and "[flotor]" in err


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--bandwidth", "0"),
        ("--bandwidth", "nan"),
        ("--bandwidth", "fast"),
        ("--zeta-grid", "-1"),
        ("--zeta-grid", "0.5,x"),
        ("--noise-cap", "-2"),
        ("--min-w-err", "inf"),
        ("--sigma-resolution", "0.6"),
        ("--steps", "0"),
        ("--certify", "some"),
    ],
)
def test_bad_options_are_refused_naming_the_option(
    capsys: pytest.CaptureFixture[str], option: str, value: str
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["estimator", "gains", option, value])
    assert info.value.code == 2
    assert option in capsys.readouterr().err


@pytest.mark.slow
def test_real_certifier_on_the_thesis_flotor(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["estimator", "gains", "--zeta-grid", "1", "--quick", "--no-reference-certificate", "--json"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    row = data["rows"][0]
    assert data["certifier"].endswith("certify_direction_robust_region")
    assert row["certify_status"] == "certified" and 0 < row["certified_sigma"] < row["local_sigma_sampled"]
    assert row["certified_w_err_rad_s"] >= data["min_w_err_rad_s"]
