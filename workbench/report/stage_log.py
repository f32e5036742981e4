"""The records a build stage leaves beside its log, and the classification of log lines behind them.

:mod:`workbench.report.stage_runner` writes them (``build/logs/<stage>.json``);
:mod:`workbench.report.assemble` reads them and states, per section and in total, how many warnings,
inaccurate solves and solver failures the stages' logs hold. :class:`PathScrubber` keeps this machine's
directories out of logs and reports.
"""

from __future__ import annotations

import html
import json
import re
import site
import sys
import sysconfig
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "KINDS",
    "PY_WARNING",
    "LogCounts",
    "PathScrubber",
    "StageRecord",
    "classify",
    "read_record",
    "summary_phrase",
]

#: The kinds counted, in the order they are reported, with their singular and plural names.
KINDS: dict[str, tuple[str, str]] = {
    "python_warnings": ("warning", "warnings"),
    "logged_warnings": ("logged warning", "logged warnings"),
    "inaccurate_solves": ("inaccurate solve", "inaccurate solves"),
    "solver_failures": ("solver failure", "solver failures"),
    "tracebacks": ("traceback", "tracebacks"),
}

PY_WARNING = re.compile(r"^(?P<where>.*?):\d+: (?P<cat>[A-Z]\w*Warning): (?P<msg>.*)$")
_INACCURATE = re.compile(r"solution may be inaccurate|optimal_inaccurate|inaccurate solution", re.IGNORECASE)
_SOLVER_FAIL = re.compile(
    r"\bSolverError\b|\bsolver '?[\w-]+'? failed\b|\bsolve failed\b|\bsolver failed\b"
    r"|Infeasible_Problem_Detected|Restoration_Failed|Maximum_Iterations_Exceeded",
    re.IGNORECASE,
)
_LOGGED_WARNING = re.compile(
    r"^[\d\-:,.T ]*\[?(?:WARNING|WARN)\]?[\s:]|\s-\s(?:WARNING|WARN)\s-\s|\bWARNING\(\"", re.IGNORECASE
)
_TRACEBACK = re.compile(r"^Traceback \(most recent call last\)")


def classify(line: str) -> tuple[str, str] | None:
    """The kind of a log line and its category (``("python_warnings", "UserWarning")``), or None.

    One line is one occurrence of one kind: an inaccurate solve reported through ``warnings`` is an
    inaccurate solve, not also a warning.
    """
    if _INACCURATE.search(line):
        return "inaccurate_solves", "inaccurate solve"
    if _SOLVER_FAIL.search(line):
        return "solver_failures", "solver failure"
    m = PY_WARNING.match(line)
    if m:
        return "python_warnings", m.group("cat")
    if _LOGGED_WARNING.search(line):
        return "logged_warnings", "WARNING"
    if _TRACEBACK.match(line):
        return "tracebacks", "Traceback"
    return None


class PathScrubber:
    """Replaces this machine's directories in text: the working directory by ``.``, the interpreter's
    library directories by ``<site-packages>``/``<python>``, the virtual environment by ``<venv>``, the home
    directory by ``~`` and the temporary directory by ``<tmp>``, longest first."""

    def __init__(self, cwd: str | Path | None = None) -> None:
        cwd = Path.cwd() if cwd is None else Path(cwd)
        pairs: list[tuple[str, str]] = []
        for sp in {
            *site.getsitepackages(),
            sysconfig.get_paths()["purelib"],
            sysconfig.get_paths()["platlib"],
        }:
            pairs.append((sp, "<site-packages>"))
        pairs += [(sysconfig.get_paths()["stdlib"], "<python>")]
        pairs += [(sys.prefix, "<venv>"), (sys.base_prefix, "<python>")]
        pairs += [
            (str(cwd.resolve()) + "/", ""),
            (str(cwd.resolve()), "."),
            (str(cwd) + "/", ""),
            (str(cwd), "."),
        ]
        pairs += [(tempfile.gettempdir(), "<tmp>"), (str(Path.home()), "~")]
        seen: dict[str, str] = {}
        for old, new in pairs:
            if len(old) > 1 and old not in seen:
                seen[old] = new
        self.pairs = sorted(seen.items(), key=lambda kv: -len(kv[0]))

    def __call__(self, text: str) -> str:
        for old, new in self.pairs:
            text = text.replace(old, new)
        return text

    def for_html(self) -> PathScrubber:
        """The same replacements for HTML text: the placeholders (``<venv>``, ...) escaped."""
        other = PathScrubber.__new__(PathScrubber)
        other.pairs = [(old, html.escape(new)) for old, new in self.pairs]
        return other


@dataclass
class LogCounts:
    """Counts of the kinds in :data:`KINDS`, by category, with the first few distinct examples."""

    counts: Counter[str] = field(default_factory=Counter)
    categories: Counter[str] = field(default_factory=Counter)
    examples: dict[str, list[str]] = field(default_factory=dict)

    def add(self, line: str) -> None:
        """Count one log line."""
        kc = classify(line)
        if kc is None:
            return
        kind, cat = kc
        self.counts[kind] += 1
        self.categories[cat] += 1
        ex = self.examples.setdefault(kind, [])
        text = line.strip()[:300]
        if len(ex) < 3 and text not in ex:
            ex.append(text)


@dataclass(frozen=True)
class StageRecord:
    """What one run of a stage left: the JSON beside its log."""

    name: str
    command: str
    log: str
    exit_code: int
    elapsed_s: float
    counts: dict[str, int]
    categories: dict[str, int]
    examples: dict[str, list[str]]

    def to_json(self) -> dict[str, Any]:
        """The record as JSON data."""
        return {
            "name": self.name,
            "command": self.command,
            "log": self.log,
            "exit_code": self.exit_code,
            "elapsed_s": round(self.elapsed_s, 2),
            "counts": {k: self.counts.get(k, 0) for k in KINDS},
            "categories": dict(sorted(self.categories.items())),
            "examples": self.examples,
        }


def read_record(path: str | Path) -> StageRecord | None:
    """The record written beside a stage's log, or None if it is absent or unreadable."""
    try:
        d = json.loads(Path(path).read_text())
        return StageRecord(
            str(d["name"]),
            str(d.get("command", "")),
            str(d.get("log", "")),
            int(d["exit_code"]),
            float(d["elapsed_s"]),
            {k: int(v) for k, v in d.get("counts", {}).items()},
            {k: int(v) for k, v in d.get("categories", {}).items()},
            {k: [str(x) for x in v] for k, v in d.get("examples", {}).items()},
        )
    except (OSError, KeyError, TypeError, ValueError):
        return None


def summary_phrase(counts: dict[str, int]) -> str:
    """``"3 warnings, 1 inaccurate solve"`` (kinds with a zero count left out; empty when all are zero)."""
    parts = []
    for kind, (one, many) in KINDS.items():
        n = counts.get(kind, 0)
        if n:
            parts.append(f"{n} {one if n == 1 else many}")
    return ", ".join(parts)
