"""``make bench``: run every benchmark module's ``bench()`` (``workbench.bench.*``) and print the figures.

Each figure is measured in this process, and speed targets are stated as ratios against a baseline run in
the same process, so they hold on a loaded machine.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import sys
import time
from pathlib import Path
from typing import Any

import workbench.bench
from workbench.core.resources import ResourceError, models_dir

log = logging.getLogger(__name__)

#: Modules of the package that are not benchmarks.
_NOT_BENCH = frozenset({"runner", "__main__"})

#: How many same-process ratios the section's summary names.
_SUMMARY_RATIOS = 3


def _record_model_reads() -> list[Path]:
    """Start recording the built-in model files this process opens (the section's inputs).

    An audit hook (``open`` events) notes every file under :func:`workbench.core.resources.models_dir` in the
    order first opened; the returned list fills as the benchmarks run. Audit hooks cannot be removed, so
    this is called once, by :func:`main`, and only when a section is written.
    """
    seen: list[Path] = []
    try:
        root = os.path.realpath(models_dir())
    except ResourceError:
        return seen
    prefix = root + os.sep

    def hook(event: str, args: tuple[Any, ...]) -> None:
        if event != "open" or not args or not isinstance(args[0], (str, bytes, os.PathLike)):
            return
        raw = os.fsdecode(args[0])
        if not raw.endswith(".toml"):
            return
        p = os.path.realpath(raw)
        if p.startswith(prefix) and all(str(q) != p for q in seen):
            seen.append(Path(p))

    sys.addaudithook(hook)
    return seen


def _summary(modules: list[str], rows: list[tuple[str, float, str]]) -> str:
    """The speed section's key result: what ran and the first same-process ratios."""
    ratios = [(lbl, v) for lbl, v, u in rows if u == "ratio"][:_SUMMARY_RATIOS]
    head = (
        f"{len(rows)} figures from the benchmark module{'s' if len(modules) != 1 else ''} "
        f"{', '.join(modules) or '(none)'}, measured in one process on this machine."
    )
    if not ratios:
        return head
    return (
        head
        + "\nAgainst baselines run in the same process: "
        + "; ".join(f"{lbl} {v:,.0f}x" if abs(v) >= 100 else f"{lbl} {v:.3g}x" for lbl, v in ratios)
        + "."
    )


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks (optionally only modules whose name contains one of the given words).

    ``--section DIR`` also writes the figures as a report section (``bench``) into ``DIR``, with the model
    files the benchmarks read as its inputs.
    """
    p = argparse.ArgumentParser(prog="python -m workbench.bench")
    p.add_argument("only", nargs="*", help="run only bench modules whose name contains one of these")
    p.add_argument("--section", help="write a report section into this directory")
    a = p.parse_args(argv)
    names = sorted(m.name for m in pkgutil.iter_modules(workbench.bench.__path__) if m.name not in _NOT_BENCH)
    wanted = a.only or None
    reads = _record_model_reads() if a.section else []
    rows: list[tuple[str, float, str]] = []
    ran: list[str] = []
    for name in names:
        if wanted and not any(w in name for w in wanted):
            continue
        mod = importlib.import_module(f"workbench.bench.{name}")
        t0 = time.perf_counter()
        rows.extend(mod.bench())
        ran.append(name)
        log.info("%s took %.1f s", name, time.perf_counter() - t0)
    width = max((len(r[0]) for r in rows), default=10)
    for label, value, unit in rows:
        sys.stdout.write(f"{label:<{width}}  {value:>14.6g}  {unit}\n")
    if a.section:
        from workbench.report.section import Block, Section, input_hashes, write_section

        cmd = "python -m workbench.bench " + " ".join(a.only)
        text = (
            "Speeds measured on this machine in one process (benchmark modules: "
            f"{', '.join(ran) or 'none'}). Targets are ratios against baselines run in the same process, so "
            "they hold on a loaded machine."
        )
        write_section(
            a.section,
            Section(
                "bench",
                "Speed",
                cmd.strip(),
                inputs=input_hashes(reads),
                blocks=(
                    Block("text", text),
                    Block(
                        "table",
                        "Benchmarks",
                        ("figure", "value", "unit"),
                        tuple((lbl, f"{v:.4g}", u) for lbl, v, u in rows),
                    ),
                ),
                summary=_summary(ran, rows),
            ),
        )
    return 0
