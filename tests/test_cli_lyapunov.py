"""Tests for ``workbench lyapunov check`` and ``workbench verify`` (workbench.cli.lyapunov), and the typed
candidates and built-in systems behind them (workbench.verification)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from workbench.cli import main
from workbench.cli.lyapunov import parse_params
from workbench.report.section import read_section
from workbench.verification import build_system, check_typed_candidate

V2_TEXT = "0.5*(m*xdot_x^2 + 2*a*m*xdot_x*y_x + kp*y_x^2)"


def test_parse_params() -> None:
    assert parse_params(["a=1", "tau0=0.01,0,-2e-3"]) == {"a": [1.0], "tau0": [0.01, 0.0, -0.002]}
    with pytest.raises(ValueError, match="NAME=VALUE"):
        parse_params(["a"])
    with pytest.raises(ValueError, match="comma-separated"):
        parse_params(["a=x"])
    with pytest.raises(ValueError, match="twice"):
        parse_params(["a=1", "a=2"])


@pytest.mark.slow
def test_force_v2_typed_is_proved_and_outside_refuted() -> None:
    # a_max = 4 kp kv/(kv^2 + 4 m kp) = 222.2 1/s for the Section 3.5 gains and m = 0.5 kg.
    inside = check_typed_candidate("force", V2_TEXT, {"a": [100.0]})
    assert inside["verdict"] == "proved"
    assert "x_err_x" in inside["Vdot"]
    outside = check_typed_candidate("force", V2_TEXT, {"a": [260.0]})
    assert outside["verdict"] == "refuted"
    assert any(c["kind"] == "Vdot_positive" and c["Vdot"] > 0 for c in outside["counterexamples"])


def test_cli_check_text_and_json(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["lyapunov", "check", "force", "--candidate", V2_TEXT, "--params", "a=100"])
    out = capsys.readouterr().out
    assert rc == 0 and "verdict     proved" in out and "V'" in out
    rc = main(["lyapunov", "check", "force", "--candidate", V2_TEXT, "--params", "a=100", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["verdict"] == "proved" and d["positive_definite"]["status"] == "proved"


@pytest.mark.parametrize(
    ("system", "candidate", "params", "message"),
    [
        ("force", "__import__('os')", [], "not allowed"),
        ("force", "x_err_x^2 +", [], "syntax error"),
        ("force", "q^2", [], "unknown symbol"),
        ("force", V2_TEXT, ["a=1", "zz=3"], "neither a parameter"),
        ("force", "sin(x_err_x)", [], "not polynomial"),
        ("torque1d", "phi^2 + w^2", [], "outside sin/cos"),
        ("torque1d", "w^2", ["tau0=1"], "must be < kp/2"),
        ("torque3d", "e0^2", ["tau0=1,0"], "three numbers"),
        ("torque3d-printed", "e0^2", ["J=2"], "unit sphere"),
    ],
)
def test_cli_bad_input_is_exit_2_with_message(
    system: str, candidate: str, params: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(["lyapunov", "check", system, "--candidate", candidate, "--params", *params])
    assert rc == 2
    assert message in capsys.readouterr().err


def test_unknown_system() -> None:
    with pytest.raises(ValueError, match="unknown system"):
        build_system("pendulum")
    with pytest.raises(SystemExit):
        main(["lyapunov", "check", "pendulum", "--candidate", "x"])


def test_torque3d_salcudean_v1_is_only_semidefinite() -> None:
    # V1 (4.63) with tau0 = 0: V' = -(kv/2) e0 |Omega|^2, zero for Omega = 0 off the equilibrium.
    d = check_typed_candidate("torque3d", "0.5*(Om_x^2 + Om_y^2 + Om_z^2) + kp*(1 - e0)")
    assert d["positive_definite"]["status"] == "proved"
    assert d["derivative_negative_definite"]["status"] != "proved"


def test_verify_one_proof_writes_certificate_and_section(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "proofs"
    rc = main(["verify", "torque3d_candidates", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "torque3d_candidates.v4_derived" in text and "refuted" in text
    assert (out / "torque3d_candidates.json").is_file()
    sec = read_section(out / "section.json")
    assert sec.key == "proofs"
    claims = {c.claim: c for c in sec.claims}
    assert (
        claims["Force estimator globally exponentially stable (cross-term V2)"].verdict == "not testable here"
    )
    assert claims["One-degree-of-freedom torque estimator converges (Theorem 2)"].thesis == "Section 4.3.1"
    table = next(b for b in sec.blocks if b.kind == "table")
    assert all(len(row[5]) == 16 for row in table.rows)


def test_verify_unknown_proof(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify", "no_such_proof", "--out", str(tmp_path)]) == 2
    assert "available" in capsys.readouterr().err
