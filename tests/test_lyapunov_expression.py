"""Tests of :mod:`workbench.lyapunov.expression`: whitelist parsing, never eval."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from workbench.lyapunov.expression import parse_expression


def _val(expr: ca.SX, syms: dict[str, ca.SX], values: dict[str, float]) -> float:
    names = sorted(syms)
    fun = ca.Function("e", [syms[n] for n in names], [expr])
    return float(fun(*[values[n] for n in names]))


def test_candidate_parses_to_the_same_function() -> None:
    syms = {n: ca.SX.sym(n) for n in ("mu1", "kp", "e0")}
    expr = parse_expression("0.5*mu1^2 + kp*(1 - e0)", syms)
    vals = {"mu1": 1.3, "kp": 4.0, "e0": 0.25}
    assert _val(expr, syms, vals) == pytest.approx(0.5 * 1.3**2 + 4.0 * 0.75, rel=1e-15)


def test_precedence_of_caret_and_unary_minus() -> None:
    syms = {"a": ca.SX.sym("a"), "b": ca.SX.sym("b")}
    vals = {"a": 2.0, "b": 3.0}
    assert _val(parse_expression("a + b^2", syms), syms, vals) == 11.0
    assert _val(parse_expression("-a^2", syms), syms, vals) == -4.0
    assert _val(parse_expression("a^b^2 / 2", syms), syms, vals) == 2.0**9 / 2
    assert _val(parse_expression("sqrt(a) * sin(b) + cos(+a)", syms), syms, vals) == pytest.approx(
        np.sqrt(2) * np.sin(3) + np.cos(2), rel=1e-15
    )


def test_numeric_symbol_values() -> None:
    x = ca.SX.sym("x")
    expr = parse_expression("kp * x", {"x": x, "kp": 2.5})
    assert float(ca.Function("e", [x], [expr])(2.0)) == 5.0


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("__import__('os').system('true')", "__import__"),
        ("x.real", "'x.real'"),
        ("x // 2", "'//'"),
        ("y + 1", "unknown symbol 'y'"),
        ("sin(x, x)", "exactly one"),
        ("[x]", "'[x]'"),
        ("x if x else 1", "IfExp"),
        ("'text'", "only real numbers"),
        ("True", "only real numbers"),
        ("x +", "syntax error"),
        ("lambda: 1", "Lambda"),
        ("exp(x)", "'exp'"),
        ("sin", "must be called"),
        ("x % 2", "'%'"),
        ("", "empty"),
    ],
)
def test_rejected_inputs_name_the_token(text: str, fragment: str) -> None:
    with pytest.raises(ValueError, match=None) as info:
        parse_expression(text, {"x": ca.SX.sym("x")})
    assert fragment in str(info.value)


def test_no_side_effects_from_malicious_text(tmp_path) -> None:  # type: ignore[no-untyped-def]
    target = tmp_path / "pwned"
    with pytest.raises(ValueError):
        parse_expression(f"open('{target}', 'w')", {"x": ca.SX.sym("x")})
    assert not target.exists()
