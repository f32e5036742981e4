"""The command line: simulate writes named signals, errors exit 2 with the file and field."""

import numpy as np

from workbench.cli import main
from workbench.simulation.simulate import SimulationResult


def test_simulate_and_summary(tmp_path, models_dir, capsys):
    out = tmp_path / "hover"
    assert main(["simulate", str(models_dir / "scenarios" / "pid_hover.toml"), "--out", str(out)]) == 0
    res = SimulationResult.from_npz(out.with_suffix(".npz"))
    assert res.signals["position"].shape == (5000, 3)
    assert out.with_suffix(".csv").exists()
    assert main(["summary", str(out.with_suffix(".npz"))]) == 0
    text = capsys.readouterr().out
    assert "pid_hover" in text and "max |position|" in text
    assert np.isfinite(res.signals["wrench_applied"]).all()


def test_simulate_writes_an_identification_log(tmp_path, models_dir):
    from workbench.identification.log_format import read_log

    log = tmp_path / "id.csv"
    assert (
        main(
            [
                "simulate",
                str(models_dir / "scenarios" / "pid_hover.toml"),
                "--out",
                str(tmp_path / "r"),
                "--no-csv",
                "--log",
                str(log),
            ]
        )
        == 0
    )
    back = read_log(log)
    res = SimulationResult.from_npz(tmp_path / "r.npz")
    np.testing.assert_allclose(back.t, res.signals["t"])


def test_bad_input_exits_2_naming_the_file(tmp_path, models_dir, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario]\nname = 3\n")
    assert main(["simulate", str(bad)]) == 2
    assert "bad.toml" in capsys.readouterr().err
