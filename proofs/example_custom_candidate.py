"""Trying your own candidate from Python: the same check as ``workbench lyapunov check``.

The CLI command

    workbench lyapunov check force --candidate "0.5*(m*xdot_x^2 + 2*a*m*xdot_x*y_x + kp*y_x^2)" --params a=100

parses the text safely (no ``eval``) in the named states of the derived force error system and checks it.
From Python the same is :func:`workbench.verification.check_typed_candidate`. This file runs two examples
and records their verdicts: the thesis's V2 (4.38) with ``a = 100 1/s`` (inside the range derived in
``force_estimator.py``) and the one-axis energy (4.45) with ``tau0 = 0`` typed with ``sin``/``cos``, which
the checker recasts in ``s = sin(phi/2)``, ``c = cos(phi/2)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from workbench.verification import ProofObligations, ProofResult, Stopwatch, check_typed_candidate

NAME = "example_custom_candidate"
EXAMPLES: tuple[tuple[str, str, str, dict[str, list[float]]], ...] = (
    ("force_v2_typed", "force", "0.5*(m*xdot_x^2 + 2*a*m*xdot_x*y_x + kp*y_x^2)", {"a": [100.0]}),
    (
        "torque1d_energy_typed",
        "torque1d",
        "0.5*J*(w - kv/J*sin(phi/2))^2 + kp/J*(1 - cos(phi/2))",
        {},
    ),
)


def run(out_dir: Path) -> ProofResult:
    """Check the typed examples and write ``example_custom_candidate.json``."""
    proof = ProofObligations(NAME)
    for tag, system, text, params in EXAMPLES:
        w = Stopwatch()
        out: dict[str, Any] = check_typed_candidate(system, text, params)
        w.add(out["build_time_s"], out["solve_time_s"])
        proof.add(
            tag,
            f"typed candidate on {system}: V = {text}" + (f" with {params}" if params else ""),
            out["verdict"],
            f"V > 0 {out['positive_definite']['status']}, V' < 0 "
            f"{out['derivative_negative_definite']['status']}, "
            f"V' <= 0 {out['derivative_negative_semidefinite']['status']}",
            out,
            watch=w,
        )
    return proof.write(
        out_dir,
        "Example: checking a typed candidate from Python",
        "Sections 4.2 and 4.3.1 (examples)",
        {"examples": [e[:3] for e in EXAMPLES]},
        ("The same function backs 'workbench lyapunov check'.",),
    )
