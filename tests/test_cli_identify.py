"""``workbench identify``: JSON and table output on a simulated log, and clear errors on bad input."""

import argparse
import json

import numpy as np
import pytest

from workbench.cli.identify import main_identify, register
from workbench.identification.log_format import log_from_signals, write_log


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    from workbench.simulation.simulate import load_scenario, simulate
    from workbench.studies.identification import DEFAULT_SCENARIO

    res = simulate(load_scenario(DEFAULT_SCENARIO), progress=False)
    path = tmp_path_factory.mktemp("logs") / "run.csv"
    write_log(path, log_from_signals(res.signals))
    return path


def parse(argv):
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="cmd"))
    return parser.parse_args(argv)


def test_json_output(sim_log, capsys):
    assert main_identify(parse(["identify", str(sim_log), "--json"])) == 0
    d = json.loads(capsys.readouterr().out)
    assert abs(d["mass"] - 0.604) < 0.01 * 0.604
    assert np.asarray(d["inertia"]).shape == (3, 3)
    assert len(d["com"]) == 3
    assert d["physically_consistent"] is True
    assert d["condition_number"] > 1
    assert set(d["std_errors"]["theta"]) >= {"m", "J11", "J33"}


def test_table_output_consistent_method(sim_log, capsys):
    assert main_identify(parse(["identify", str(sim_log), "--method", "consistent"])) == 0
    out = capsys.readouterr().out
    assert "inertia about the flotor origin, g m^2" in out
    assert "unconstrained least squares was physically consistent: yes" in out


def test_bad_log_is_reported(tmp_path, capsys):
    p = tmp_path / "bad.csv"
    p.write_text("t,x\n0,0\n")
    assert main_identify(parse(["identify", str(p)])) == 2
    assert "missing column(s)" in capsys.readouterr().err


def test_ad_skew_option_changes_the_estimate_a_little(sim_log, capsys):
    assert main_identify(parse(["identify", str(sim_log), "--json"])) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main_identify(parse(["identify", str(sim_log), "--json", "--ad-skew"])) == 0
    fixed = json.loads(capsys.readouterr().out)
    assert fixed["mass"] != plain["mass"]
    assert abs(fixed["mass"] - 0.604) < 0.01 * 0.604


def test_quick_needs_study(sim_log, capsys):
    assert main_identify(parse(["identify", str(sim_log), "--quick"])) == 2
    assert "--quick applies to --study only" in capsys.readouterr().err


def test_study_passes_quick_through(tmp_path, monkeypatch, capsys):
    import workbench.studies.identification as c2

    seen = {}

    def fake_run_study(out, quick=False):
        seen.update(out=out, quick=quick)
        return {"wall_time_s": 0.0}

    monkeypatch.setattr(c2, "run_study", fake_run_study)
    assert main_identify(parse(["identify", "--study", str(tmp_path / "out"), "--quick"])) == 0
    assert seen == {"out": str(tmp_path / "out"), "quick": True}
    assert "section.json" in capsys.readouterr().out
