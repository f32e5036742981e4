"""Running error analysis of SX functions: the bound holds for a float32 evaluation of the same algorithm."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import pytest

from workbench.codegen.rounding_error import rounding_error_bound

F32 = np.float32
_UNARY: dict[int, Any] = {
    ca.OP_NOT: lambda a: (a == 0).astype(F32),
    ca.OP_SQRT: np.sqrt,
    ca.OP_SIN: np.sin,
    ca.OP_COS: np.cos,
    ca.OP_NEG: np.negative,
    ca.OP_FABS: np.abs,
}
_BINARY: dict[int, Any] = {
    ca.OP_ADD: np.add,
    ca.OP_SUB: np.subtract,
    ca.OP_MUL: np.multiply,
    ca.OP_DIV: np.divide,
    ca.OP_ATAN2: np.arctan2,
    ca.OP_LT: lambda a, b: (a < b).astype(F32),
    ca.OP_IF_ELSE_ZERO: lambda c, a: np.where(c != 0, a, F32(0)),
}


def _float32(f: ca.Function, inputs: list[np.ndarray]) -> list[np.ndarray]:
    """Evaluate the algorithm of ``f`` operation by operation in float32 (what the generated C does)."""
    w: list[Any] = [None] * f.sz_w()
    out = [np.zeros((inputs[0].shape[0], f.nnz_out(i)), dtype=F32) for i in range(f.n_out())]
    for k in range(f.n_instructions()):
        op, a, o = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            w[o[0]] = inputs[a[0]][:, a[1]].astype(F32)
        elif op == ca.OP_OUTPUT:
            out[o[0]][:, o[1]] = w[a[0]]
        elif op == ca.OP_CONST:
            w[o[0]] = F32(f.instruction_constant(k))
        elif op == ca.OP_SQ:
            w[o[0]] = w[a[0]] * w[a[0]]
        elif op == ca.OP_TWICE:
            w[o[0]] = F32(2) * w[a[0]]
        elif op in _UNARY:
            w[o[0]] = _UNARY[op](w[a[0]]).astype(F32)
        elif op in _BINARY:
            w[o[0]] = _BINARY[op](w[a[0]], w[a[1]]).astype(F32)
        else:
            raise NotImplementedError(op)
    return [r.astype(float) for r in out]


def _fn() -> ca.Function:
    x = ca.SX.sym("x", 3)
    r = ca.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2)
    y = ca.vertcat(
        r / (x[0] + 3),
        ca.sin(x[1]) * ca.atan2(x[2], x[0] + 2),
        ca.if_else(x[0] < x[1], x[0] * x[2], x[1] * x[2]),
        (x[0] - x[1]) * (x[0] + x[1]) - (x[0] ** 2 - x[1] ** 2),  # cancellation
    )
    return ca.Function("f", [x], [y], ["x"], ["y"])


def test_bound_covers_a_float32_evaluation() -> None:
    f = _fn()
    X = np.random.default_rng(1).uniform(-1, 1, (20000, 3)).astype(F32).astype(float)
    eb = rounding_error_bound(f, [X])
    got = _float32(f, [X])[0]
    ref = np.array(f.map(X.shape[0])(X.T)).T
    err = np.abs(got - ref)
    ok = ~eb.ambiguous & ~eb.unbounded
    assert ok.mean() > 0.999
    assert np.all(err[ok] <= eb.bounds[0][ok])
    assert (err[ok] / eb.bounds[0][ok]).max() > 0.05  # the bound is not vacuous


def test_a_flipped_branch_widens_the_bound() -> None:
    f = _fn()
    X = np.array([[0.5, 0.5 + 1e-9, 0.25]])  # x0 < x1 by far less than the rounding error
    eb = rounding_error_bound(f, [X])
    assert eb.bounds[0][0, 2] >= 0.25 * 1e-9  # covers the other branch x1 x2
    assert not eb.ambiguous[0]


def test_division_by_an_uncertain_zero_is_unbounded() -> None:
    x = ca.SX.sym("x", 2)
    f = ca.Function("g", [x], [1 / (x[0] - x[1])])
    eb = rounding_error_bound(f, [np.array([[0.1, 0.1], [0.3, 0.1]])])
    assert eb.unbounded.tolist() == [True, False]


def test_unknown_operation_is_named() -> None:
    x = ca.SX.sym("x")
    with pytest.raises(NotImplementedError, match="operation"):
        rounding_error_bound(ca.Function("h", [x], [ca.erf(x)]), [np.array([[0.5]])])
