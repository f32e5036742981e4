"""The benchmark runner's report section (``python -m workbench.bench ... --section DIR``): its inputs (the
model files the benchmarks open) and its generated summary."""

from __future__ import annotations

from pathlib import Path

from workbench.bench import runner
from workbench.core.resources import models_dir
from workbench.model.rigid_body import load_flotor
from workbench.report.lint import long_paragraphs, missing_inputs
from workbench.report.section import Block, Section, input_hashes


def test_model_files_opened_are_recorded_once_in_order(tmp_path: Path) -> None:
    reads = runner._record_model_reads()
    load_flotor(models_dir() / "flotor.toml")
    load_flotor(models_dir() / "simulation_flotor.toml")
    load_flotor(models_dir() / "flotor.toml")
    outside = tmp_path / "elsewhere.toml"
    outside.write_text("[x]\n")
    outside.read_text()
    names = [p.name for p in reads]
    assert names[:2] == ["flotor.toml", "simulation_flotor.toml"] and names.count("flotor.toml") == 1
    assert all(p.resolve().is_relative_to(Path(models_dir()).resolve()) for p in reads)
    assert list(input_hashes(reads))[:2] == ["models/flotor.toml", "models/simulation_flotor.toml"]


def test_summary_names_the_modules_and_the_same_process_ratios() -> None:
    rows = [
        ("simulate: build", 15.0, "s"),
        ("simulate: workbench / reference", 1535.6, "ratio"),
        ("observers: C / Python", 12.34, "ratio"),
    ]
    text = runner._summary(["observers", "simulate"], rows)
    assert text.startswith("3 figures from the benchmark modules observers, simulate")
    assert "simulate: workbench / reference 1,536x" in text and "observers: C / Python 12.3x" in text
    assert runner._summary(["simulate"], rows[:1]).endswith("measured in one process on this machine.")
    sec = Section(
        "bench",
        "Speed",
        "python -m workbench.bench simulate",
        {"models/flotor.toml": "0"},
        (Block("text", "x"),),
        summary=text,
    )
    assert long_paragraphs(sec) == [] and missing_inputs(sec) == []
