"""Safe parsing of typed expressions (Lyapunov candidates) into CasADi ``SX``.

The text is parsed with :mod:`ast` and only a whitelist of node types is interpreted: numbers, names from
the given symbol table, ``+ - * / **`` (``^`` is accepted as a power), unary ``+``/``-``, parentheses and the
functions ``sqrt``, ``sin``, ``cos`` with one argument. Nothing is ever passed to ``eval``; anything else
raises a ``ValueError`` naming the offending token and its column.
"""

from __future__ import annotations

import ast
import io
import tokenize
from collections.abc import Callable, Mapping
from typing import Any

import casadi as ca

__all__ = ["MAX_EXPRESSION_LENGTH", "parse_expression"]

#: Longest accepted input, characters (guards against pathological inputs).
MAX_EXPRESSION_LENGTH = 10_000

_FUNCTIONS: dict[str, Callable[[Any], Any]] = {"sqrt": ca.sqrt, "sin": ca.sin, "cos": ca.cos}
_BINOPS: dict[type[ast.operator], Callable[[Any, Any], Any]] = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}
_OP_TEXT = {
    ast.FloorDiv: "//",
    ast.Mod: "%",
    ast.MatMult: "@",
    ast.LShift: "<<",
    ast.RShift: ">>",
    ast.BitOr: "|",
    ast.BitAnd: "&",
    ast.BitXor: "^",
}


def _caret_to_power(text: str) -> str:
    """Replace the operator token ``^`` by ``**`` (token-wise, so columns of other tokens stay readable)."""
    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(text).readline))
    except (tokenize.TokenError, SyntaxError) as err:
        raise ValueError(f"cannot tokenize expression {text!r}: {err}") from err
    out = []
    for tok in tokens:
        if tok.type == tokenize.OP and tok.string == "^":
            out.append((tokenize.OP, "**"))
        else:
            out.append((tok.type, tok.string))
    return tokenize.untokenize(out)


def parse_expression(text: str, symbols: Mapping[str, Any]) -> ca.SX:
    """Parse ``text`` into a CasADi ``SX`` over the named symbols, without ``eval``.

    Parameters
    ----------
    text : str
        Expression such as ``"0.5*mu1^2 + kp*(1 - e0)"``.
    symbols : Mapping[str, casadi.SX]
        Name to scalar ``SX`` (or a number, for a parameter value).

    Returns
    -------
    casadi.SX
        Scalar expression.

    Raises
    ------
    ValueError
        For a syntax error, an unknown name, or any construct outside the whitelist (the message names the
        offending token and its column).
    """
    if not isinstance(text, str):
        raise ValueError(f"expression must be a string, got {type(text).__name__}")
    if len(text) > MAX_EXPRESSION_LENGTH:
        raise ValueError(f"expression longer than {MAX_EXPRESSION_LENGTH} characters")
    if not text.strip():
        raise ValueError("empty expression")
    for name, value in symbols.items():
        if not name.isidentifier():
            raise ValueError(f"symbol name {name!r} is not an identifier")
        if isinstance(value, ca.SX) and value.numel() != 1:
            raise ValueError(f"symbol {name!r} must be a scalar, got shape {value.shape}")
    source = _caret_to_power(text) if "^" in text else text
    try:
        tree = ast.parse(source.strip(), mode="eval")
    except SyntaxError as err:
        raise ValueError(f"syntax error in {text!r} at column {err.offset}: {err.msg}") from err
    src = source.strip()

    def where(node: ast.AST) -> str:
        seg = ast.get_source_segment(src, node) or type(node).__name__
        col = getattr(node, "col_offset", None)
        return f"'{seg}'" + (f" (column {col + 1})" if col is not None else "")

    def visit(node: ast.AST) -> Any:
        if isinstance(node, ast.Expression):
            return visit(node.body)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, int | float):
                raise ValueError(f"unsupported constant {where(node)}: only real numbers are allowed")
            return ca.SX(float(node.value))
        if isinstance(node, ast.Name):
            if node.id in symbols:
                value = symbols[node.id]
                return value if isinstance(value, ca.SX) else ca.SX(float(value))
            if node.id in _FUNCTIONS:
                raise ValueError(f"function {where(node)} must be called with one argument")
            known = ", ".join(sorted(symbols)) or "none"
            raise ValueError(f"unknown symbol {where(node)} (known symbols: {known})")
        if isinstance(node, ast.BinOp):
            op = _BINOPS.get(type(node.op))
            if op is None:
                text_op = _OP_TEXT.get(type(node.op), type(node.op).__name__)
                raise ValueError(f"operator '{text_op}' is not allowed in {where(node)}")
            return op(visit(node.left), visit(node.right))
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -visit(node.operand)
            if isinstance(node.op, ast.UAdd):
                return visit(node.operand)
            raise ValueError(f"unary operator in {where(node)} is not allowed")
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS:
                raise ValueError(f"function call {where(node.func)} is not allowed (allowed: sqrt, sin, cos)")
            if node.keywords or len(node.args) != 1 or isinstance(node.args[0], ast.Starred):
                raise ValueError(f"{where(node)}: {node.func.id} takes exactly one positional argument")
            return _FUNCTIONS[node.func.id](visit(node.args[0]))
        raise ValueError(f"unsupported syntax {where(node)} ({type(node).__name__})")

    result = visit(tree)
    return result if isinstance(result, ca.SX) else ca.SX(result)
