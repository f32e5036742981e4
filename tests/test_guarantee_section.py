"""The guarantee section is laid out from measurements without solving (workbench.studies.guarantee)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from workbench.estimation.torque_guarantee import TorqueRegion
from workbench.estimation.torque_guarantee_units import PhysicalRadii
from workbench.report.lint import long_paragraphs
from workbench.studies.guarantee import section as guarantee_section
from workbench.studies.guarantee.measure import GuaranteeRow, limiting_factor, settings_for
from workbench.studies.guarantee.section import KEY, GuaranteeMeasurements, build_section


def _region(sigma: float, rho: float, validated: bool, stable: bool = True) -> TorqueRegion:
    return TorqueRegion(
        J=np.eye(3) * 1e-3,
        kp=0.16,
        kv=0.45,
        sigma=sigma,
        lambda_ref=1e-3,
        r=0.16 / 0.45**2,
        P=np.eye(6),
        candidate="lmi",
        rho=rho,
        validated=validated,
        P_positive_definite=True,
        level_upper_bound=1.0,
        e_bound_level=0.5,
        locally_stable_sampled=stable,
        max_real_eigenvalue=-0.1,
        n_solves=3,
        solve_time_s=1.0,
        certificate_summary="test",
    )


def _radii(sigma: float, w: float) -> PhysicalRadii:
    return PhysicalRadii(
        sigma, w, True, 2 * w, 10.0, True, 20.0, 80 * sigma, 90 * sigma, 0.005, 0.02, False, False
    )


def _rows() -> tuple[GuaranteeRow, ...]:
    out = []
    for body, label in (("a.toml", "body A"), ("b.toml", "body B")):
        for sigma, rho, ok in ((0.1, 0.3, True), (0.4, 0.1, True), (0.8, 0.0, False)):
            reg = _region(sigma, rho, ok, stable=sigma < 0.8)
            rad = _radii(sigma, 100.0 * rho)
            out.append(GuaranteeRow(body, label, reg, rad, 500.0, 0.9, limiting_factor(reg, rad), 1.0))
    return tuple(out)


def test_limiting_factor_names_local_instability_and_the_degree() -> None:
    assert limiting_factor(_region(0.8, 0.0, False, stable=False), _radii(0.8, 0.0)).startswith("local")
    assert "degree" in limiting_factor(_region(0.5, 0.0, False), _radii(0.5, 0.0))
    assert "hemisphere" in limiting_factor(_region(0.5, 0.49, True), _radii(0.5, 1.0))
    assert "multipliers" in limiting_factor(_region(0.5, 0.1, True), _radii(0.5, 1.0))


def test_section_has_the_table_figure_and_no_unproved_radius(tmp_path: Path) -> None:
    m = GuaranteeMeasurements(settings_for(True), 0.16, 0.45, _rows(), {})
    sec = build_section(m, tmp_path, "python -m workbench.studies.guarantee OUT --quick")
    assert sec.key == KEY
    assert (tmp_path / "guarantee_radius.png").is_file()
    table = next(b for b in sec.blocks if b.kind == "table")
    assert len(table.rows) == 6
    for row in table.rows:
        proved = row[4] == "proved"
        # a row without a validated region never shows a certified radius
        assert (row[5] != "—") == proved
        assert (row[7] != "—") == proved
    assert "body A" in sec.summary and "sigma = 0.10, 0.40" in sec.summary and "up to 0.40" in sec.summary
    assert not long_paragraphs(sec)
    assert sec.inputs and all("/" not in k or k.startswith("models/") for k in sec.inputs)


def test_missing_side_measurements_are_reported_as_not_run(tmp_path: Path) -> None:
    m = GuaranteeMeasurements(settings_for(True), 0.16, 0.45, _rows(), {})
    sec = build_section(m, tmp_path, "cmd")
    texts = " ".join(b.text for b in sec.blocks if b.kind == "text")
    assert "discrete 500 Hz check was not run" in texts
    assert "moving-body bound was not computed" in texts


def test_discrete_and_moving_blocks_state_counterexamples_and_proofs(tmp_path: Path) -> None:
    disc = [
        {
            "body": "a.toml",
            "label": "body A",
            "sigma": 0.1,
            "n_directions": 54,
            "n_certified": 54,
            "max_spectral_radius": 0.8,
            "continuous_radius": 0.8,
            "margin": 0.2,
            "min_robustness_radius": 0.1,
            "boundary_samples": 64,
            "boundary_converged": False,
            "boundary_max_final_distance": 1.0,
            "boundary_horizon_s": 0.2,
            "counterexample": {"mu": [0, 0, 0]},
        }
    ]
    mov = [
        {
            "W_rad_s": 5.0,
            "sigma": 0.1,
            "proved": True,
            "b": 1e-4,
            "torque_error_bound_N_m": 1.2,
            "analytic_torque_error_bound_N_m": 14.0,
            "simulated_torque_error_N_m": 0.2,
            "left_hemisphere": False,
            "reason": "",
            "solve_time_s": 1.0,
        },
        {
            "W_rad_s": 80.0,
            "sigma": 0.1,
            "proved": False,
            "b": None,
            "torque_error_bound_N_m": None,
            "analytic_torque_error_bound_N_m": None,
            "simulated_torque_error_N_m": 3.0,
            "left_hemisphere": False,
            "reason": "no decrease at the rest level",
            "solve_time_s": 1.0,
        },
    ]
    m = GuaranteeMeasurements(settings_for(True), 0.16, 0.45, _rows(), {"discrete": disc, "moving": mov})
    sec = build_section(m, tmp_path, "cmd")
    texts = " ".join(b.text for b in sec.blocks if b.kind == "text")
    assert "failed to converge in 1 regions" in texts
    assert "proved up to W = 5 rad/s" in texts
    tables = [b for b in sec.blocks if b.kind == "table"]
    assert any("COUNTEREXAMPLE" in r for t in tables for r in t.rows)
    assert any(r[1] == "not proved" and r[2] == "—" for t in tables for r in t.rows if r[0] == "80")


def test_gains_and_vsearch_blocks(tmp_path: Path) -> None:
    row = {
        "zeta": 0.7,
        "kp_kg2_m4_s2": 0.2125,
        "kv_N_m_s": 0.645,
        "local_sigma_sampled": 0.906,
        "local_torque_every_direction_N_m": 92.0,
        "torque_noise_std_N_m": [4e-5, 4.5e-5, 3e-5],
        "omega_corrected_noise_std_rad_s": None,
    }
    vs = [
        {
            "label": "body A",
            "sigma": 0.3,
            "fixed_w_err_rad_per_s": 10.0,
            "fixed_attitude_deg": 5.0,
            "searched_w_err_rad_per_s": 25.0,
            "searched_attitude_deg": 6.0,
            "proved": True,
            "iterations": 1,
            "reason": "",
            "time_s": 12.0,
        }
    ]
    extra = {"gains": {"bandwidth_rad_s": 222.0, "rows": [row]}, "vsearch": vs}
    m = GuaranteeMeasurements(settings_for(False), 0.16, 0.45, _rows(), extra)
    sec = build_section(m, tmp_path, "cmd")
    texts = " ".join(b.text for b in sec.blocks if b.kind == "text")
    assert "2.50x" in texts and "1.20x" in texts
    gains = next(b for b in sec.blocks if b.kind == "table" and b.columns[0] == "zeta")
    assert gains.rows[0][5] == "4.5e-05" and gains.rows[0][6] == "unstable"


def _fake_row(settings: Any, name: str, sigma: float, models: Any = None) -> GuaranteeRow:
    reg = _region(sigma, 0.5 - sigma / 2, True)
    return GuaranteeRow(name, dict(settings.bodies)[name], reg, _radii(sigma, 10 * sigma), 1.0, 0.9, "x", 0.0)


def _fake_moving(settings: Any, kp: float, kv: float) -> list[dict[str, Any]]:
    return [{"W_rad_s": 20.0, "os_pid": os.getpid() != PARENT}]


def _fake_vsearch(settings: Any, rows: Any, models: Any = None) -> list[dict[str, Any]]:
    return [{"sigmas": [r.region.sigma for r in rows]}]


def _fake_discrete(settings: Any, rows: Any, models: Any = None) -> list[dict[str, Any]]:
    return [{"bodies": [r.body for r in rows]}]


def _fake_gains(settings: Any, models: Any = None) -> dict[str, Any]:
    return {"rows": []}


PARENT = os.getpid()


@pytest.mark.parametrize("workers", [1, 2])
def test_run_stage_jobs_give_the_rows_in_order_on_any_number_of_workers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, workers: int
) -> None:
    seen: list[GuaranteeMeasurements] = []
    monkeypatch.setattr(guarantee_section, "guarantee_row", _fake_row)
    monkeypatch.setattr(guarantee_section, "moving_rows", _fake_moving)
    monkeypatch.setattr(guarantee_section, "vsearch_rows", _fake_vsearch)
    monkeypatch.setattr(guarantee_section, "discrete_rows", _fake_discrete)
    monkeypatch.setattr(guarantee_section, "gain_rows", _fake_gains)

    def capture(m: GuaranteeMeasurements, out: Path, command: str) -> str:
        seen.append(m)
        return command

    monkeypatch.setattr(guarantee_section, "build_section", capture)
    monkeypatch.setattr(guarantee_section, "write_section", lambda out, sec: out / "section.json")
    guarantee_section.run_stage(tmp_path, quick=False, workers=workers)
    (m,) = seen
    settings = settings_for(False)
    expected = [(name, s) for name, _ in settings.bodies for s in settings.sigmas]
    assert [(r.body, r.region.sigma) for r in m.rows] == expected  # case order, whatever ran first
    assert m.extra["vsearch"] == [{"sigmas": [s for _, s in expected]}]
    assert m.extra["discrete"] == [{"bodies": [b for b, _ in expected]}]
    # one worker runs the jobs here, two in forked processes
    assert m.extra["moving"] == [{"W_rad_s": 20.0, "os_pid": workers > 1}]


def test_run_stage_rejects_no_workers(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="workers"):
        guarantee_section.run_stage(tmp_path, quick=True, workers=0)
