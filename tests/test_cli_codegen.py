"""The ``workbench codegen`` subcommand (and the ``codegen`` stage's report section)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from workbench.cli import main
from workbench.report.section import read_section
from workbench.studies.codegen import CLAIM, CLAIM_THESIS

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


def test_codegen_accepts_a_built_in_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``workbench codegen codegen`` is ``models/codegen.toml``: the same model, so the same hash."""
    by_path, by_name = tmp_path / "path", tmp_path / "name"
    assert main(["codegen", str(CONFIG), "--out", str(by_path), "--no-build"]) == 0
    assert main(["codegen", "codegen", "--out", str(by_name), "--no-build"]) == 0
    capsys.readouterr()
    hashes = [json.loads((d / "manifest.json").read_text())["model_hash"] for d in (by_path, by_name)]
    assert hashes[0] == hashes[1]
    assert main(["codegen", "codegen_pid", "--out", str(tmp_path / "pid"), "--no-build"]) == 0
    assert "controller pid" in capsys.readouterr().out


def test_codegen_unknown_name_lists_the_built_ins(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["codegen", "no_such_config", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "'no_such_config'" in err and "codegen_pid" in err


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
    assert len(sil.rows) == 8 and all(r[-1] == "yes" for r in sil.rows)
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


def test_codegen_help_has_an_example_and_progress_goes_to_stderr(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["codegen", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "examples:" in text and "--params-from flotor.json" in text and "Exit status" in text
    assert main(["codegen", "codegen_pid", "--out", str(tmp_path / "o"), "--no-build"]) == 0
    cap = capsys.readouterr()
    assert "building the symbolic models" in cap.err and "parameter file" in cap.out


def test_stage_inputs_and_long_check_texts() -> None:
    from workbench.codegen import load_codegen_config
    from workbench.core.resources import describe_path
    from workbench.report.lint import absolute_paths
    from workbench.studies import codegen as stage

    files = [describe_path(p) for p in stage._configuration_files(load_codegen_config(CONFIG))]
    # the configuration, its scenario and everything they name, each once
    assert files[0] == "models/codegen.toml" and len(files) == len(set(files))
    assert {"models/scenarios/codegen_rcc_hover.toml", "models/control/fig6_26.toml"} <= set(files)
    assert {"models/actuation.toml", "models/observers.toml", "models/flotor.toml"} <= set(files)
    rows, text = stage._long_check_text(None, "no record of them", quick=True)
    assert rows == () and "did not run them" in text and "make bench" in text and "quick build" in text
    assert "codegen/checks.json in the build directory" in text and absolute_paths(text) == []
    rec = {
        "checks": {
            "ASan+UBSan, double": "clean on 10 vectors",
            "clang strict, double": "skipped: clang not installed",
            "valgrind memcheck, double": "FAILED: leak",
        }
    }
    rows, text = stage._long_check_text(rec, "make bench, 2026-01-01", quick=False)
    assert len(rows) == 3 and "as last recorded by make bench" in text
    line = stage._long_check_summary(rec, "make bench, 2026-01-01", quick=False)
    assert "1 of 3 clean" in line and "FAILED: valgrind memcheck, double" in line and "clang strict" in line
