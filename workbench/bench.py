"""``make bench``: run every ``workbench.bench_*`` module's ``bench()`` and print the figures.

Each figure is measured in this process, and speed targets are stated as ratios against a baseline run in
the same process, so they hold on a loaded machine.
"""

from __future__ import annotations

import importlib
import logging
import pkgutil
import sys
import time

import workbench

log = logging.getLogger(__name__)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks (optionally only modules whose name contains one of ``argv``)."""
    names = sorted(m.name for m in pkgutil.iter_modules(workbench.__path__) if m.name.startswith("bench_"))
    wanted = argv if argv else None
    rows: list[tuple[str, float, str]] = []
    for name in names:
        if wanted and not any(w in name for w in wanted):
            continue
        mod = importlib.import_module(f"workbench.{name}")
        t0 = time.perf_counter()
        rows.extend(mod.bench())
        log.info("%s took %.1f s", name, time.perf_counter() - t0)
    width = max((len(r[0]) for r in rows), default=10)
    for label, value, unit in rows:
        sys.stdout.write(f"{label:<{width}}  {value:>14.6g}  {unit}\n")
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    sys.exit(main(sys.argv[1:]))
