"""Tests for workbench.verification.obligations: the obligation builder the proof files share."""

from __future__ import annotations

import ast
import json
import time
from pathlib import Path

import casadi as ca
import pytest

from workbench.lyapunov import Verdict, check_candidate
from workbench.verification import (
    PROOFS_DIR,
    ProofObligations,
    Stopwatch,
    certificate_to_json,
    discover_proof_files,
    load_result,
    verdict_certificate_to_json,
)


def test_add_times_names_and_collects_details() -> None:
    proof = ProofObligations("demo_proof")
    watch = Stopwatch()
    watch.add(0.25, 0.5)
    time.sleep(0.01)
    ob = proof.add("first", "a statement", "proved", "why", {"x": 1}, watch=watch, key_numbers={"k": 2})
    assert ob.certificate == "demo_proof.json#first"
    assert (ob.build_time_s, ob.solve_time_s) == (0.25, 0.5)
    assert ob.wall_time_s >= 0.75  # never below build + solve
    assert dict(ob.key_numbers) == {"k": 2.0}
    untimed = proof.add("second", "another", "refuted", "counterexample", [1, 2])
    assert (untimed.build_time_s, untimed.solve_time_s, untimed.wall_time_s) == (0.0, 0.0, 0.0)
    assert [o.name for o in proof.obligations] == ["first", "second"]
    assert proof.details == {"first": {"x": 1}, "second": [1, 2]}


def test_duplicates_and_bad_fields_are_rejected() -> None:
    proof = ProofObligations("demo_proof")
    proof.add("once", "s", "open", "r", {})
    with pytest.raises(ValueError, match="duplicate obligation 'once'"):
        proof.add("once", "s", "open", "r", {})
    with pytest.raises(ValueError, match="verdict"):
        proof.add("other", "s", "maybe", "r", {})
    assert [o.name for o in proof.obligations] == ["once"]


def test_write_round_trips_and_keeps_amended_details(tmp_path: Path) -> None:
    proof = ProofObligations("demo_proof")
    proof.add("a", "statement a", "proved", "exact identity", {"value": 1.5})
    proof.add("b", "statement b", "numerical", "evidence", {"points": 3}, key_numbers={"n": 3})
    proof.details["b"]["extra"] = "added later"  # the proofs amend details after adding
    result = proof.write(tmp_path, "A title", "Section 9.9", {"kp_N_m": 2.0}, ("a note",))
    assert result.name == "demo_proof" and result.notes == ("a note",)
    doc = json.loads((tmp_path / "demo_proof.json").read_text())
    assert doc["title"] == "A title" and doc["thesis"] == "Section 9.9"
    assert doc["parameters"] == {"kp_N_m": 2.0}
    details = [o["details"] for o in doc["obligations"]]
    assert details == [{"value": 1.5}, {"points": 3, "extra": "added later"}]
    assert [o["certificate"] for o in doc["obligations"]] == ["demo_proof.json#a", "demo_proof.json#b"]
    assert load_result(tmp_path / "demo_proof.json") == result


def test_verdict_certificate_to_json() -> None:
    assert verdict_certificate_to_json(Verdict("numerical", "no certificate")) == {}
    x = ca.SX.sym("x", 1)
    chk = check_candidate(x[0] ** 2, -x, x)
    cert = chk.positive_definite.certificate
    assert chk.positive_definite.proved and cert is not None
    got = verdict_certificate_to_json(chk.positive_definite)
    assert got == certificate_to_json(cert) and got["status"] == "proved"


def test_unknown_proof_name_lists_the_built_in_ones() -> None:
    stems = sorted(p.stem for p in PROOFS_DIR.glob("*.py") if not p.name.startswith("_"))
    assert "force_estimator" in stems
    with pytest.raises(FileNotFoundError) as info:
        discover_proof_files(["no_such_proof"])
    assert "no_such_proof" in str(info.value)
    assert f"available: {', '.join(stems)}" in str(info.value)


def test_proof_names_resolve_from_any_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (path,) = discover_proof_files(["force_estimator"])
    assert path == PROOFS_DIR / "force_estimator.py" and path.is_file()


def test_proof_files_import_only_the_library() -> None:
    # The proofs sit on the library: never on the command line or a study (walked from the AST).
    for path in discover_proof_files(()):
        for node in ast.walk(ast.parse(path.read_text())):
            mods = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            for mod in mods:
                assert not mod.startswith(("workbench.cli", "workbench.studies", "workbench.bench")), (
                    f"{path.name}:{node.lineno} imports {mod}"
                )
