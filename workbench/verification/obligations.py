"""Building a proof file's result: its obligations, timed, with their certificate details, then written.

Every proof file in ``proofs/`` does the same bookkeeping: each obligation is timed by a
:class:`~workbench.verification.proof_runner.Stopwatch`, created with the certificate reference
``<proof>.json#<obligation>``, collected with its certificate details, and at the end the
:class:`~workbench.verification.proof_runner.ProofResult` is created and written with
:func:`~workbench.verification.proof_runner.write_result`. :class:`ProofObligations` does that once::

    proof = ProofObligations("force_estimator")
    watch = Stopwatch()
    check = check_candidate(...)
    watch.add(check.build_time_s, check.solve_time_s)
    proof.add("v1_positive_definite", statement, check.positive_definite.status, reason,
              verdict_certificate_to_json(check.positive_definite), watch=watch)
    ...
    return proof.write(out_dir, title, thesis, parameters, notes)

:func:`verdict_certificate_to_json` is the JSON of an engine verdict's certificate (``{}`` if it has none).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from workbench.lyapunov import Verdict
from workbench.verification.proof_runner import (
    Obligation,
    ProofResult,
    Stopwatch,
    Times,
    certificate_to_json,
    write_result,
)

__all__ = ["ProofObligations", "verdict_certificate_to_json"]


class ProofObligations:
    """The obligations of one proof file in order, each with its certificate details.

    Parameters
    ----------
    proof : str
        The proof's name (the file stem); the certificate file is ``<proof>.json``.
    """

    def __init__(self, proof: str) -> None:
        self.proof = proof
        self.certificate_file = f"{proof}.json"
        self._obligations: list[Obligation] = []
        self._details: dict[str, Any] = {}

    @property
    def obligations(self) -> tuple[Obligation, ...]:
        """The obligations added so far, in order."""
        return tuple(self._obligations)

    @property
    def details(self) -> dict[str, Any]:
        """Obligation name to its certificate details (the live mapping: entries may be amended)."""
        return self._details

    def add(
        self,
        name: str,
        statement: str,
        verdict: str,
        reason: str,
        details: Any,
        *,
        watch: Stopwatch | None = None,
        key_numbers: Mapping[str, float | str] | None = None,
    ) -> Obligation:
        """Create an obligation (certificate ``<proof>.json#<name>``), record its details, and return it.

        Parameters
        ----------
        name, statement, verdict, reason
            As for :meth:`~workbench.verification.proof_runner.Obligation.create`.
        details : JSON-serialisable
            The obligation's certificate data in the proof's JSON file.
        watch : Stopwatch, optional
            The obligation's build, solve and wall times, s, read now; zero times without one.
        key_numbers : mapping, optional
            The figures a reader wants.

        Raises
        ------
        ValueError
            A duplicate name, or anything :meth:`Obligation.create` rejects.
        """
        if name in self._details:
            raise ValueError(f"proof {self.proof}: duplicate obligation {name!r}")
        times = (
            watch.times() if watch is not None else Times(build_time_s=0.0, solve_time_s=0.0, wall_time_s=0.0)
        )
        ob = Obligation.create(
            name,
            statement,
            verdict,
            reason,
            f"{self.certificate_file}#{name}",
            **times,
            key_numbers=key_numbers,
        )
        self._obligations.append(ob)
        self._details[name] = details
        return ob

    def write(
        self,
        out_dir: Path,
        title: str,
        thesis: str,
        parameters: Mapping[str, Any],
        notes: Sequence[str] = (),
    ) -> ProofResult:
        """Create the :class:`ProofResult` and write ``out_dir/<proof>.json``; returns the result.

        Parameters
        ----------
        out_dir : Path
            Output directory.
        title, thesis : str
            The proof's title and where in the thesis.
        parameters : mapping
            Numbers the proof used (SI units, named with their unit).
        notes : sequence of str
            Findings a reader must not miss.
        """
        result = ProofResult.create(self.proof, title, thesis, self._obligations, notes)
        write_result(out_dir, result, self._details, parameters)
        return result


def verdict_certificate_to_json(verdict: Verdict) -> dict[str, Any]:
    """:func:`~workbench.verification.proof_runner.certificate_to_json` of the verdict's certificate, or
    ``{}`` if the verdict has none."""
    return certificate_to_json(verdict.certificate) if verdict.certificate is not None else {}
