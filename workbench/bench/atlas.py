"""Benchmarks of the torque-estimator atlas (issue #8): time per cell, sweep wall time, 1 and 2 workers."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from workbench.studies.atlas.cell import AtlasConfig, analyse_cell
from workbench.studies.atlas.numbers import cell_spec
from workbench.studies.atlas.sweep import run_cells

__all__ = ["bench"]

#: Small grid of the 1-vs-2-worker comparison (quick settings).
_BENCH_CELLS = tuple((z, s) for z in (0.5625, 2.0) for s in (0.2, 0.4, 0.6, 0.8))


def bench() -> list[tuple[str, float, str]]:
    """``(name, value, unit)`` rows: per-cell analysis times (full and quick settings), sweep wall times."""
    rows: list[tuple[str, float, str]] = []
    full = AtlasConfig.create(False)
    quick = AtlasConfig.create(True)
    for zeta, sigma in ((0.5625, 0.5), (100.0, 0.5), (0.1, 0.5)):
        res = analyse_cell(cell_spec(zeta, sigma), full)
        t = res["timings_s"]
        tag = f"zeta={zeta:g},sigma={sigma:g}"
        rows.append((f"atlas cell {tag} total (full settings)", t["cell_s"], "s"))
        rows.append((f"atlas cell {tag} SOS", t["sos_s"], "s"))
        rows.append((f"atlas cell {tag} simulation (10,000 states)", t["simulation_s"], "s"))
    t0 = time.perf_counter()
    analyse_cell(cell_spec(0.5625, 0.5), quick)
    rows.append(("atlas cell zeta=0.5625,sigma=0.5 total (quick settings)", time.perf_counter() - t0, "s"))
    cells = [cell_spec(z, s) for z, s in _BENCH_CELLS]
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            _, wall = run_cells(cells, quick, Path(tmp), None, workers, progress=False)
        rows.append((f"atlas sweep of {len(cells)} quick cells, {workers} worker(s)", wall, "s"))
    return rows
