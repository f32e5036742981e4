"""The ``workbench codegen`` subcommand."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from workbench.cli import main

CONFIG = Path(__file__).resolve().parents[1] / "models" / "codegen.toml"


def test_codegen_writes_sources_and_skips_an_unchanged_model(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cg"
    assert main(["codegen", str(CONFIG), "--precision", "single", "--out", str(out), "--no-build"]) == 0
    first = capsys.readouterr().out
    assert "generated (single" in first and "maglev_step(state[" in first
    man = json.loads((out / "manifest.json").read_text())
    assert man["precision"] == "single" and man["casadi_real"] == "float"
    for name in (
        "maglev_model.c",
        "maglev_model.h",
        "maglev_controller.h",
        "maglev_controller.c",
        "Makefile",
    ):
        assert (out / name).is_file(), name
    assert main(["codegen", str(CONFIG), "--precision", "single", "--out", str(out), "--no-build"]) == 0
    assert "up to date" in capsys.readouterr().out


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None, reason="gcc and make needed")
def test_codegen_builds_the_static_library(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cg"
    assert main(["codegen", str(CONFIG), "--out", str(out)]) == 0
    assert (out / "build-double" / "libmaglev.a").is_file()
    assert "static library" in capsys.readouterr().out


def test_codegen_bad_configuration_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(
        "[controller]\nscenario = 'missing.toml'\n[actuation]\nfile = 'x'\n"
        "[observer]\nconfig='a'\nmodel='b'\n"
    )
    assert main(["codegen", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "[controller] scenario" in capsys.readouterr().err
