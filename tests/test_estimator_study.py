"""The estimator study: settling-time metric and the full quick run (slow)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from workbench.estimator_study import run_study, settling_time


def test_settling_time_of_a_first_order_step() -> None:
    t = np.arange(0, 1, 1e-3)
    y = np.where(t >= 0.2, 1 - np.exp(-(t - 0.2) / 0.01), 0.0)
    ts = settling_time(t, y, 0.2, 1.0, 0.02)
    assert ts == pytest.approx(0.01 * np.log(1 / 0.02), abs=2e-3)
    assert settling_time(t, np.zeros_like(t), 0.2, 1.0, 0.02) == np.inf


@pytest.mark.slow
def test_quick_study_writes_table_and_meets_steady_state(tmp_path: Path) -> None:
    res = run_study(tmp_path, quick=True)
    for name in res["figures"]:
        assert (tmp_path / name).stat().st_size > 0
    table = json.loads((tmp_path / "estimator_table.json").read_text())
    assert table["acceptance"]["steady_state_pass"] is True
    assert (tmp_path / "estimator_table.md").read_text().startswith("# Estimator comparison")
    obs = res["table"]["observer"]
    out = res["table"]["output-corrected (5.92/5.93)"]
    assert out["velocity_rms_contact_m_s"] < obs["velocity_rms_contact_m_s"] / 10
    assert res["analysis"]["same_poles_claim_holds"] is False
