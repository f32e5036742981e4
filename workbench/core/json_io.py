"""JSON for the workbench's outputs: NumPy values and exact rationals encoded, files written atomically.

One encoder for every writer (proof certificates, study tables, atlas cells, report sections), so NumPy
scalars and arrays, ``numpy.bool_`` and :class:`fractions.Fraction` read the same wherever they appear.
"""

from __future__ import annotations

import json
import os
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["dumps", "jsonable", "write_json_atomic"]


def jsonable(obj: Any) -> Any:
    """The ``default=`` hook of :func:`json.dumps`: arrays to lists, NumPy scalars to Python, ``Fraction`` to
    ``"p/q"`` (``"p"`` when whole).

    Raises
    ------
    TypeError
        Anything else, named by its type.
    """
    if isinstance(obj, Fraction):
        return str(obj.numerator) if obj.denominator == 1 else f"{obj.numerator}/{obj.denominator}"
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def dumps(data: Any, indent: int | None = 1) -> str:
    """``json.dumps`` with :func:`jsonable` for NumPy and exact values."""
    return json.dumps(data, indent=indent, default=jsonable)


def write_json_atomic(path: str | Path, data: Any, indent: int | None = 1) -> Path:
    """Write ``data`` as JSON to ``path`` through a temporary file and a rename (no partial file is left)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(dumps(data, indent))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
