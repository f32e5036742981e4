"""``make bench``: build and solve time of every proof file (``proofs/*.py``), s.

Each proof runs once into a temporary directory; the figures are the engine-reported assembly (build) and
solver times summed over its obligations, and its total wall time.
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path

from workbench.verification.proof_runner import discover_proof_files, run_proof_file

__all__ = ["bench"]

log = logging.getLogger(__name__)


def bench() -> list[tuple[str, float, str]]:
    """``(name, value, unit)`` rows: ``proofs.<name>.build``, ``.solve`` and ``.wall`` in seconds."""
    rows: list[tuple[str, float, str]] = []
    with tempfile.TemporaryDirectory(prefix="bench_proofs_") as tmp:
        for path in discover_proof_files(()):
            result = run_proof_file(path, Path(tmp))
            rows.append((f"proofs.{result.name}.build", result.build_time_s, "s"))
            rows.append((f"proofs.{result.name}.solve", result.solve_time_s, "s"))
            rows.append((f"proofs.{result.name}.wall", result.wall_time_s, "s"))
            log.info("%s: build %.3f s, solve %.3f s", result.name, result.build_time_s, result.solve_time_s)
    return rows
