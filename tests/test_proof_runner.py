"""Tests for workbench.verification.proof_runner: results, exact JSON, exact linear algebra, discovery."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import casadi as ca
import pytest

from workbench.lyapunov import Polynomial
from workbench.verification.proof_runner import (
    Obligation,
    ProofResult,
    counterexample_to_json,
    discover_proof_files,
    exact_pd,
    exact_quadratic_matrix,
    load_result,
    pd_interval,
    polynomial_from_json,
    polynomial_to_json,
    rational_unit_quaternion,
    reevaluate_counterexample,
    run_proof_file,
    state_polynomials,
    thesis_gains,
    write_result,
)


def _ob(name: str = "a_b", verdict: str = "proved") -> Obligation:
    return Obligation.create(name, "statement", verdict, "reason", "x.json#a_b", 0.1, 0.2, {"k": 1.5})


def test_obligation_validates_fields() -> None:
    ob = _ob()
    assert ob.verdict == "proved" and ob.key_numbers == {"k": 1.5}
    assert ob.wall_time_s == pytest.approx(0.3)
    with pytest.raises(ValueError, match="verdict"):
        _ob(verdict="maybe")
    with pytest.raises(ValueError, match="name"):
        _ob(name="Bad Name")
    with pytest.raises(ValueError, match="build_time_s"):
        Obligation.create("a", "s", "open", "r", "c", -1.0)
    with pytest.raises(ValueError, match="not finite"):
        Obligation.create("a", "s", "open", "r", "c", key_numbers={"x": float("nan")})


def test_proof_result_rejects_duplicates_and_empty() -> None:
    with pytest.raises(ValueError, match="duplicate"):
        ProofResult.create("p", "t", "s", [_ob(), _ob()])
    with pytest.raises(ValueError, match="no obligations"):
        ProofResult.create("p", "t", "s", [])
    r = ProofResult.create("p", "t", "s", [_ob("a"), _ob("b", "refuted")])
    assert r.verdict_of("b") == "refuted"
    assert r.build_time_s == pytest.approx(0.2) and r.solve_time_s == pytest.approx(0.4)
    with pytest.raises(KeyError, match="no obligation"):
        r.verdict_of("c")


def test_write_and_load_round_trip(tmp_path: Path) -> None:
    r = ProofResult.create("p", "t", "s", [_ob("a")], ("note",))
    path = write_result(tmp_path, r, {"a": {"value": Fraction(1, 3)}}, {"kp": 1.0})
    doc = json.loads(path.read_text())
    assert doc["obligations"][0]["details"]["value"] == "1/3"
    back = load_result(path)
    assert back.obligations[0] == r.obligations[0] and back.notes == ("note",)
    with pytest.raises(ValueError, match="no certificate details"):
        write_result(tmp_path, r, {}, {})
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(ValueError, match="not a proof certificate"):
        load_result(bad)


def test_polynomial_json_round_trip_is_exact() -> None:
    x = ca.SX.sym("x", 2)
    p = state_polynomials([0.1 * x[0] ** 2 - 3 * x[0] * x[1] + 7], x)[0]
    d = polynomial_to_json(p, ["a", "b"])
    q = polynomial_from_json(json.loads(json.dumps(d)))
    assert (p - q).is_zero()
    assert "a^2" in d["text"]
    with pytest.raises(ValueError, match="exponents"):
        polynomial_from_json({"variables": ["a"], "terms": [["1", [1, 2]]]})


def test_counterexample_is_checked_and_reevaluated() -> None:
    x = ca.SX.sym("x", 2)
    V = state_polynomials([x[0] ** 2 + x[1] ** 2], x)[0]
    f = state_polynomials([x[1], x[0]], x)  # V' = 4 x0 x1
    cx = counterexample_to_json(V, f, ["a", "b"], [Fraction(1, 3), Fraction(1, 7)])
    vd, ok = reevaluate_counterexample(json.loads(json.dumps(cx)))
    assert vd == Fraction(4, 21) and ok
    with pytest.raises(ValueError, match="not > 0"):
        counterexample_to_json(V, f, ["a", "b"], [Fraction(1), Fraction(-1)])
    g = state_polynomials([x[0] - 1], x)[0]
    with pytest.raises(ValueError, match="not exactly in the domain"):
        counterexample_to_json(V, f, ["a", "b"], [Fraction(1, 3), Fraction(1, 7)], [g])
    with pytest.raises(ValueError, match="not exactly 0"):
        counterexample_to_json(V, f, ["a", "b"], [Fraction(1, 3), Fraction(1, 7)], kind="Vdot_zero")


def test_rational_unit_quaternion_is_exactly_unit_and_close() -> None:
    q = [0.9273618495495704, 0.3, 0.2, -0.1]
    r = rational_unit_quaternion(q)
    assert sum(v * v for v in r) == 1
    assert max(abs(float(a) - b) for a, b in zip(r, q, strict=True)) < 1e-5
    with pytest.raises(ValueError, match="4 finite"):
        rational_unit_quaternion([1.0, 0.0])


def test_exact_pd_and_interval() -> None:
    assert exact_pd([[Fraction(2), Fraction(1)], [Fraction(1), Fraction(2)]])[0]
    assert not exact_pd([[Fraction(1), Fraction(1)], [Fraction(1), Fraction(1)]])[0]
    with pytest.raises(ValueError, match="symmetric"):
        exact_pd([[Fraction(1), Fraction(2)], [Fraction(0), Fraction(1)]])

    # [[1, a], [a, 1]] is positive definite exactly for |a| < 1.
    def m(a: Fraction) -> list[list[Fraction]]:
        return [[Fraction(1), a], [a, Fraction(1)]]

    lo, hi = pd_interval(m, Fraction(0), Fraction(-5), Fraction(5))
    assert -1 < lo < Fraction(-1) + Fraction(1, 10**12) and 1 - Fraction(1, 10**12) < hi < 1
    with pytest.raises(ValueError, match="interior point"):
        pd_interval(m, Fraction(3), Fraction(-5), Fraction(5))


def test_exact_quadratic_matrix_rejects_non_quadratic() -> None:
    p = Polynomial(2, {(2, 0): Fraction(1), (1, 1): Fraction(3)})
    assert exact_quadratic_matrix(p) == [[1, Fraction(3, 2)], [Fraction(3, 2), 0]]
    with pytest.raises(ValueError, match="not a quadratic form"):
        exact_quadratic_matrix(Polynomial(2, {(1, 0): Fraction(1)}))


def test_discovery_and_bad_proof_files(tmp_path: Path) -> None:
    names = {p.stem for p in discover_proof_files(())}
    assert {"force_estimator", "torque_1dof", "salcudean_no_torque", "torque3d_candidates"} <= names
    with pytest.raises(FileNotFoundError, match="available"):
        discover_proof_files(["no_such_proof"])
    bad = tmp_path / "bad_proof.py"
    bad.write_text("x = 1\n")
    with pytest.raises(ValueError, match="must define run"):
        run_proof_file(bad, tmp_path / "out")
    wrong = tmp_path / "wrong_proof.py"
    wrong.write_text("def run(out_dir):\n    return 3\n")
    with pytest.raises(ValueError, match="expected ProofResult"):
        run_proof_file(wrong, tmp_path / "out")


def test_thesis_gains_from_models() -> None:
    g = thesis_gains()
    # Hacksel 1993, Section 3.5: kp = 25000 N/m, kv = 200 N s/m; kp = 0.16 N m, kv = 0.45 N m s.
    assert g == {"kp_force": 25000.0, "kv_force": 200.0, "kp_torque": 0.16, "kv_torque": 0.45}
