"""First-order rounding-error bounds of an SX function evaluated in floating point (running error analysis).

Generated C evaluates a CasADi SX function one elementary operation at a time, in the order of the
function's algorithm, each operation rounded to ``casadi_real``. Following each operation ``z = op(x, y)``
with computed operands carrying absolute errors ``ex``, ``ey``, the error of the computed ``z`` is bounded by
the propagated error plus the new rounding (Wilkinson's running error analysis; Higham, *Accuracy and
Stability of Numerical Algorithms*, 2nd ed., Sec. 3.3)::

    add/sub: ex + ey + u|z|            mul: |y| ex + |x| ey + ex ey + u|z|
    div:     (ex + |z| ey)/(|y| - ey) + u|z|        sqrt: ex / (sqrt(x) + sqrt(max(x - ex, 0))) + u|z|
    sin/cos: ex + ulps 2u|z|           atan2: (|x| ey + |y| ex) / (x^2 + y^2 - ...) + ulps 2u|z|

with ``u`` the unit roundoff (2^-24 for IEEE single) and ``ulps`` the accuracy of the libm function in units
in the last place. The bound is evaluated in double precision along the exact values, so it is a
first-order bound (terms of order u^2 are kept where they are cheap, as ``ex ey`` above).

Comparisons and sign selections are discontinuous: when ``|x - y| <= ex + ey`` the floating-point branch may
differ from the exact one. The function is then evaluated again with that branch flipped and the bound
widened by the difference (see :func:`rounding_error_bound`); samples where that gives no finite value are
reported as *ambiguous* (and are excluded by callers).

The reference value is computed in double (not exactly); pass ``u = u_single + u_double`` to cover it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["LIBM_ULPS", "U_DOUBLE", "U_SINGLE", "ErrorBound", "rounding_error_bound"]

#: Unit roundoff of IEEE single and double precision.
U_SINGLE = 2.0**-24
U_DOUBLE = 2.0**-53
#: Accuracy assumed for the single-precision libm functions, ulps. glibc documents at most 1 ulp for
#: sinf, cosf, atan2f, asinf, acosf, atanf, expf, logf, powf on x86-64 (libm-test-ulps); 2 is taken to
#: cover other C libraries as well. sqrt is correctly rounded (IEEE 754), 0.5 ulp, i.e. u|z|.
LIBM_ULPS = 2.0


@dataclass(frozen=True)
class ErrorBound:
    """Values and first-order error bounds of a function's outputs over a batch of inputs.

    Attributes
    ----------
    values : list of ndarray
        Output values (computed in double), one ``(N, nnz)`` array per output.
    bounds : list of ndarray
        Absolute error bounds of the floating-point evaluation, same shapes.
    ambiguous : ndarray of bool, shape (N,)
        Samples where flipping a comparison within its error of the threshold gives no finite value.
    unbounded : ndarray of bool, shape (N,)
        Samples where some output has no finite bound (an error reached the size of a divisor or of a
        square root's argument: floating point may then give any result).
    """

    values: list[np.ndarray]
    bounds: list[np.ndarray]
    ambiguous: np.ndarray
    unbounded: np.ndarray


def _const_error(c: float, u: float) -> float:
    if u >= U_SINGLE:
        return abs(float(np.float32(c)) - c) if np.isfinite(np.float32(c)) else 0.0
    return 0.0


def rounding_error_bound(
    f: ca.Function, inputs: Sequence[np.ndarray], u: float = U_SINGLE + U_DOUBLE, ulps: float = LIBM_ULPS
) -> ErrorBound:
    """Propagate rounding errors through the algorithm of the SX function ``f`` for a batch of inputs.

    A comparison within its error of the threshold is resolved by evaluating the function again with
    that comparison's outcome flipped (for the samples concerned): the bound then covers both branches,
    ``e + |y_flipped - y| + max(e_flipped - e, 0)`` summed over such comparisons (to first order, they
    switch independently). Smooth switches (e.g. the small-angle Taylor branch of a quaternion
    exponential) thus cost nothing; a sample stays *ambiguous* only where a flip gives a non-finite value.

    Parameters
    ----------
    f : casadi.Function
        An SX function (MX functions are expanded).
    inputs : sequence of ndarray
        One ``(N, nnz_in)`` array per input (entries in CasADi's column-major order); the inputs are taken
        as exactly representable (their own rounding is not part of the bound).
    u : float
        Unit roundoff of each operation.
    ulps : float
        Accuracy of the transcendental library functions, ulps.

    Raises
    ------
    NotImplementedError
        For an operation without a rule (named by its CasADi opcode).
    """
    g = f if f.is_a("SXFunction") else f.expand()
    if len(inputs) != g.n_in():
        raise ValueError(f"rounding_error_bound: {g.name()} has {g.n_in()} inputs, got {len(inputs)}")
    X = [np.atleast_2d(np.asarray(a, dtype=float)) for a in inputs]
    N = X[0].shape[0]
    for i, a in enumerate(X):
        if a.shape != (N, g.nnz_in(i)):
            raise ValueError(
                f"rounding_error_bound: input {g.name_in(i)} must have shape {(N, g.nnz_in(i))}, "
                f"got {a.shape}"
            )
    values, bounds, flips = _propagate(g, X, u, ulps, None)
    total = [b.copy() for b in bounds]
    amb = np.zeros(N, dtype=bool)
    for k, mask in flips.items():
        v2, b2, _ = _propagate(g, X, u, ulps, (k, mask))
        for j in range(len(total)):
            d = np.abs(v2[j] - values[j]) + np.maximum(b2[j] - bounds[j], 0)
            bad = ~np.all(np.isfinite(d), axis=1)
            amb |= bad & mask
            total[j] += np.where(mask[:, None] & ~bad[:, None], d, 0.0)
    total = [np.where(np.isnan(t), np.inf, t) for t in total]
    unbounded = np.zeros(N, dtype=bool)
    for t in total:
        unbounded |= ~np.all(np.isfinite(t), axis=1) if t.shape[1] else False
    return ErrorBound(values, total, amb, unbounded)


def _propagate(
    g: ca.Function, X: list[np.ndarray], u: float, ulps: float, flip_at: tuple[int, np.ndarray] | None
) -> tuple[list[np.ndarray], list[np.ndarray], dict[int, np.ndarray]]:
    """One pass over the algorithm: output values, bounds and the ambiguous comparisons (index -> mask)."""
    N = X[0].shape[0]
    nw = g.sz_w()
    v: list[Any] = [None] * nw
    e: list[Any] = [None] * nw
    out_v = [np.zeros((N, g.nnz_out(i))) for i in range(g.n_out())]
    out_e = [np.zeros((N, g.nnz_out(i))) for i in range(g.n_out())]
    flips: dict[int, np.ndarray] = {}
    fn = 2.0 * ulps * u  # one library-function rounding, relative (1 ulp <= 2u|z|)
    with np.errstate(all="ignore"):
        for k in range(g.n_instructions()):
            op = g.instruction_id(k)
            ins = g.instruction_input(k)
            o = g.instruction_output(k)
            if op == ca.OP_INPUT:
                v[o[0]] = X[ins[0]][:, ins[1]].copy()
                e[o[0]] = np.zeros(N)
                continue
            if op == ca.OP_OUTPUT:
                out_v[o[0]][:, o[1]] = v[ins[0]]
                out_e[o[0]][:, o[1]] = e[ins[0]]
                continue
            if op == ca.OP_CONST:
                c = float(g.instruction_constant(k))
                v[o[0]] = np.full(N, c)
                e[o[0]] = np.full(N, _const_error(c, u))
                continue
            x, ex = v[ins[0]], e[ins[0]]
            y, ey = (v[ins[1]], e[ins[1]]) if len(ins) > 1 else (None, None)
            z, ez, flip = _rule(op, x, ex, y, ey, u, fn)
            if flip is not None and np.any(flip):
                flips[k] = flip
            if flip_at is not None and flip_at[0] == k:
                z = np.where(flip_at[1], _flipped(op, z), z)
            v[o[0]], e[o[0]] = z, ez
    return out_v, out_e, flips


def _flipped(op: int, z: Any) -> Any:
    """The other outcome of a discontinuous operation: the other truth value, sign or side of the cut."""
    if op in (ca.OP_SIGN, ca.OP_COPYSIGN):
        return -z
    if op == ca.OP_ATAN2:
        return z - 2 * np.pi * np.sign(z)
    return 1.0 - z


def _rule(op: int, x: Any, ex: Any, y: Any, ey: Any, u: float, fn: float) -> tuple[Any, Any, Any]:
    """Value, error bound and ambiguity of one operation (see the module docstring)."""
    a = np.abs
    if op == ca.OP_ASSIGN:
        return x, ex, None
    if op in (ca.OP_ADD, ca.OP_SUB):
        z = x + y if op == ca.OP_ADD else x - y
        return z, ex + ey + u * a(z), None
    if op == ca.OP_MUL:
        z = x * y
        return z, a(y) * ex + a(x) * ey + ex * ey + u * a(z), None
    if op == ca.OP_DIV:
        z = x / y
        den = a(y) - ey
        return z, np.where(den > 0, (ex + a(z) * ey) / den, np.inf) + u * a(z), None
    if op == ca.OP_INV:
        z = 1.0 / x
        den = a(x) - ex
        return z, np.where(den > 0, a(z) * ex / den, np.inf) + u * a(z), None
    if op == ca.OP_NEG:
        return -x, ex, None
    if op == ca.OP_FABS:
        return a(x), ex, None
    if op == ca.OP_TWICE:
        return 2 * x, 2 * ex, None
    if op == ca.OP_SQ:
        z = x * x
        return z, 2 * a(x) * ex + ex * ex + u * z, None
    if op == ca.OP_SQRT:
        z = np.sqrt(x)
        prop = np.where(x > ex, ex / (z + np.sqrt(np.maximum(x - ex, 0))), np.sqrt(ex + np.maximum(x, 0)))
        return z, prop + u * z, None
    if op in (ca.OP_SIN, ca.OP_COS):
        z = np.sin(x) if op == ca.OP_SIN else np.cos(x)
        d = np.cos(x) if op == ca.OP_SIN else np.sin(x)
        return z, np.minimum(ex, a(d) * ex + 0.5 * ex * ex) + fn * a(z), None
    if op == ca.OP_ATAN2:
        z = np.arctan2(x, y)  # CasADi's atan2(x, y): x is the ordinate
        r2 = x * x + y * y
        den = r2 - 2 * (a(x) * ex + a(y) * ey)
        prop = np.where(den > 0, (a(y) * ex + a(x) * ey) / den, np.inf)
        flip = (y < 0) & (a(x) <= ex)  # the branch cut along the negative abscissa
        return z, prop + fn * a(z), flip
    if op == ca.OP_ATAN:
        z = np.arctan(x)
        return z, ex / (1 + np.maximum(a(x) - ex, 0) ** 2) + fn * a(z), None
    if op in (ca.OP_ASIN, ca.OP_ACOS):
        z = np.arcsin(x) if op == ca.OP_ASIN else np.arccos(x)
        den = 1 - (a(x) + ex) ** 2
        return z, np.where(den > 0, ex / np.sqrt(np.maximum(den, 0)), np.inf) + fn * a(z), None
    if op == ca.OP_EXP:
        z = np.exp(x)
        return z, z * np.expm1(ex) + fn * z, None
    if op == ca.OP_LOG:
        z = np.log(x)
        den = x - ex
        return z, np.where(den > 0, -np.log1p(-ex / np.where(x > 0, x, 1)), np.inf) + fn * a(z), None
    if op == ca.OP_TANH:
        z = np.tanh(x)
        return z, ex + fn * a(z), None
    if op in (ca.OP_FMIN, ca.OP_FMAX):
        z = np.minimum(x, y) if op == ca.OP_FMIN else np.maximum(x, y)
        return z, np.maximum(ex, ey), None  # min/max are 1-Lipschitz in the max norm: no branch issue
    if op in (ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE):
        z = {ca.OP_LT: x < y, ca.OP_LE: x <= y, ca.OP_EQ: x == y, ca.OP_NE: x != y}[op].astype(float)
        return z, np.zeros_like(z), a(x - y) <= ex + ey
    if op == ca.OP_NOT:
        return (x == 0).astype(float), np.zeros_like(x), None
    if op in (ca.OP_AND, ca.OP_OR):
        z = ((x != 0) & (y != 0)) if op == ca.OP_AND else ((x != 0) | (y != 0))
        return z.astype(float), np.zeros_like(x), None
    if op == ca.OP_IF_ELSE_ZERO:
        sel = x != 0
        return np.where(sel, y, 0.0), np.where(sel, ey, 0.0), None
    if op == ca.OP_SIGN:
        return np.sign(x), np.zeros_like(x), a(x) <= ex
    if op == ca.OP_COPYSIGN:
        return np.copysign(x, y), ex, a(y) <= ey
    if op == ca.OP_CONSTPOW or op == ca.OP_POW:
        z = np.power(x, y)
        d = a(y * np.power(x, y - 1))
        prop = d * ex
        if op == ca.OP_POW:
            prop = prop + a(z * np.log(np.where(x > 0, x, 1))) * ey
        return z, prop + fn * a(z), None
    raise NotImplementedError(f"rounding_error_bound: no error rule for CasADi operation {op}")
