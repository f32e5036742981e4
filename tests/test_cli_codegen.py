"""The ``workbench codegen`` subcommand (and the ``codegen`` stage's report section)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from workbench.cli.codegen import CLAIM, CLAIM_THESIS
from workbench.cli.main import main
from workbench.report.section import read_section

CONFIG = Path(__file__).resolve().parents[1] / "models" / "codegen.toml"
needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None or shutil.which("make") is None, reason="gcc and make needed"
)


def test_codegen_writes_sources_and_skips_an_unchanged_model(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cg"
    assert main(["codegen", str(CONFIG), "--precision", "single", "--out", str(out), "--no-build"]) == 0
    first = capsys.readouterr().out
    assert "generated (single" in first and "maglev_step(state[" in first and "controller rcc:" in first
    man = json.loads((out / "manifest.json").read_text())
    assert man["precision"] == "single" and man["casadi_real"] == "float"
    for name in (
        "maglev_step.c",
        "maglev_observer.c",
        "maglev_rls.c",
        "maglev_model.h",
        "maglev_controller.h",
        "maglev_controller.c",
        "Makefile",
    ):
        assert (out / name).is_file(), name
    assert main(["codegen", str(CONFIG), "--precision", "single", "--out", str(out), "--no-build"]) == 0
    assert "up to date" in capsys.readouterr().out


@needs_cc
def test_codegen_builds_the_static_library(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cg"
    assert main(["codegen", str(CONFIG), "--out", str(out), "--no-section"]) == 0
    assert (out / "build-double-gcc" / "libmaglev.a").is_file()
    assert "static library" in capsys.readouterr().out
    assert not (out / "section.json").exists()


@pytest.mark.slow
@needs_cc
def test_quick_stage_writes_the_report_section(tmp_path: Path) -> None:
    out = tmp_path / "cg"
    assert main(["codegen", str(CONFIG), "--out", str(out), "--quick"]) == 0
    sec = read_section(out / "section.json")
    assert sec.key == "codegen" and sec.quick
    (claim,) = sec.claims
    assert claim.claim == CLAIM and claim.thesis == CLAIM_THESIS and claim.verdict == "confirmed"
    assert "us in C double" in claim.measured
    tables = {b.text: b for b in sec.blocks if b.kind == "table"}
    sil = tables["Software in the loop against the symbolic model"]
    assert len(sil.rows) == 6 and all(r[-1] == "yes" for r in sil.rows)
    speed = tables["Speed of one step"]
    assert {r[0] for r in speed.rows} >= {"double", "single"}


def test_codegen_bad_configuration_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(
        "[controller]\nscenario = 'missing.toml'\n[actuation]\nfile = 'x'\n"
        "[observer]\nconfig='a'\nmodel='b'\n"
    )
    assert main(["codegen", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "[controller] scenario" in capsys.readouterr().err
