"""``make bench``: run every benchmark module's ``bench()`` (``workbench.bench.*``) and print the figures.

Each figure is measured in this process, and speed targets are stated as ratios against a baseline run in
the same process, so they hold on a loaded machine.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
import time

import workbench.bench

log = logging.getLogger(__name__)

#: Modules of the package that are not benchmarks.
_NOT_BENCH = frozenset({"runner", "__main__"})


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks (optionally only modules whose name contains one of the given words).

    ``--section DIR`` also writes the figures as a report section (``bench``) into ``DIR``.
    """
    p = argparse.ArgumentParser(prog="python -m workbench.bench")
    p.add_argument("only", nargs="*", help="run only bench modules whose name contains one of these")
    p.add_argument("--section", help="write a report section into this directory")
    a = p.parse_args(argv)
    names = sorted(m.name for m in pkgutil.iter_modules(workbench.bench.__path__) if m.name not in _NOT_BENCH)
    wanted = a.only or None
    rows: list[tuple[str, float, str]] = []
    for name in names:
        if wanted and not any(w in name for w in wanted):
            continue
        mod = importlib.import_module(f"workbench.bench.{name}")
        t0 = time.perf_counter()
        rows.extend(mod.bench())
        log.info("%s took %.1f s", name, time.perf_counter() - t0)
    width = max((len(r[0]) for r in rows), default=10)
    for label, value, unit in rows:
        sys.stdout.write(f"{label:<{width}}  {value:>14.6g}  {unit}\n")
    if a.section:
        from workbench.report.section import Block, Section, write_section

        cmd = "python -m workbench.bench " + " ".join(a.only)
        text = (
            "Speeds measured on this machine in one process; targets are ratios against baselines run in the "
            "same process, so they hold on a loaded machine."
        )
        write_section(
            a.section,
            Section(
                "bench",
                "Speed",
                cmd.strip(),
                blocks=(
                    Block("text", text),
                    Block(
                        "table",
                        "Benchmarks",
                        ("figure", "value", "unit"),
                        tuple((lbl, f"{v:.4g}", u) for lbl, v, u in rows),
                    ),
                ),
            ),
        )
    return 0
