"""The sweep of the torque atlas over its cells on dask.distributed, resumable from the cell files.

:func:`atlas_cells` lists the cells of a sweep (the grid and the thesis's gains), :func:`cell_job` is the
worker entry point (analyse one cell, write its JSON and counterexample files; importable by the dask
workers as ``workbench.studies.atlas.sweep.cell_job``) and :func:`run_cells` runs the cells that have no
up-to-date file yet, on a local cluster or an existing scheduler.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from workbench.core.json_io import write_json_atomic
from workbench.studies.atlas.cell import AtlasConfig, analyse_cell
from workbench.studies.atlas.numbers import (
    DAMPING_GRID,
    QUICK_DAMPING_GRID,
    QUICK_TORQUE_GRID,
    THESIS_KP,
    THESIS_KV,
    THESIS_LAMBDA,
    TORQUE_GRID,
    CellSpec,
    cell_spec,
    damping_ratio,
)

__all__ = ["atlas_cells", "cell_job", "run_cells"]

log = logging.getLogger(__name__)


def atlas_cells(quick: bool) -> list[CellSpec]:
    """The cells of a sweep: the (quick or full) ``(zeta, sigma)`` grid, then the thesis's gains by ``sigma``.

    The thesis cells keep ``kp``, ``kv`` and ``lambda`` of Section 3.5 exactly (label ``"thesis"``).
    """
    zs = QUICK_DAMPING_GRID if quick else DAMPING_GRID
    ss = QUICK_TORQUE_GRID if quick else TORQUE_GRID
    cells = [cell_spec(z, s) for z in zs for s in ss]
    thesis_zeta = damping_ratio(THESIS_KP, THESIS_KV)
    for s in (0.5,) if quick else TORQUE_GRID:
        c = cell_spec(thesis_zeta, s, label="thesis")
        cells.append(CellSpec(c.zeta, c.sigma, THESIS_KP, THESIS_KV, THESIS_LAMBDA, "thesis"))
    return cells


def cell_job(spec: CellSpec, config: AtlasConfig, cell_dir: str) -> str:
    """Worker entry point: analyse one cell and write its JSON (so a killed sweep resumes).

    Writes ``<key>.json`` (the :func:`~workbench.studies.atlas.cell.analyse_cell` result with the settings'
    digest) and ``<key>.counterexample.json`` into ``cell_dir``; returns the cell's key.
    """
    logging.getLogger("cvxpy").setLevel(logging.WARNING)
    result = analyse_cell(spec, config)
    result["config_digest"] = config.digest()
    path = Path(cell_dir) / f"{spec.key}.json"
    write_json_atomic(path, result)
    cx = Path(cell_dir) / f"{spec.key}.counterexample.json"
    write_json_atomic(
        cx,
        {
            "cell": spec.key,
            "damping_ratio": spec.zeta,
            "torque_fraction": spec.sigma,
            "r": spec.r,
            "runaway": result["counterexample"],
            "periodic_orbit": result["periodic_orbit"],
            "rerun": f"python -m workbench.studies.atlas OUT --cell {spec.zeta:g},{spec.sigma:g}",
        },
    )
    return spec.key


def _load_done(cell_dir: Path, config: AtlasConfig, key: str) -> dict[str, Any] | None:
    """The saved result of a cell if its file exists, parses and was made with ``config``; else None."""
    path = cell_dir / f"{key}.json"
    if not path.is_file():
        return None
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError:
        log.warning("%s: unreadable cell file, recomputing", path)
        return None
    if d.get("config_digest") != config.digest():
        return None
    return dict(d)


def run_cells(
    cells: Sequence[CellSpec],
    config: AtlasConfig,
    cell_dir: Path,
    scheduler: str | None,
    workers: int,
    progress: bool = True,
) -> tuple[list[dict[str, Any]], float]:
    """Run the missing cells on dask.distributed; return all cell results and the wall time, s.

    Parameters
    ----------
    cells : sequence of CellSpec
        The cells, in the order of the returned results.
    config : AtlasConfig
        Settings; a cell file made with other settings is recomputed.
    cell_dir : pathlib.Path
        Directory of the cell files (created).
    scheduler : str, optional
        Address of an existing dask scheduler; None starts a local cluster of ``workers`` processes.
    workers : int
        Worker processes of the local cluster (one thread each).
    progress : bool
        Show a progress bar.

    Returns
    -------
    tuple of (list of dict, float)
        The cell results (read back from their files) and the wall time of the missing cells, s.
    """
    from dask.distributed import Client, LocalCluster, as_completed
    from tqdm import tqdm

    cell_dir.mkdir(parents=True, exist_ok=True)
    todo = [c for c in cells if _load_done(cell_dir, config, c.key) is None]
    t0 = time.perf_counter()
    if todo:
        cluster = None
        if scheduler:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.WARNING,
            )
            client = Client(cluster)
        try:
            futs = [
                client.submit(
                    cell_job, c, config, str(cell_dir), key=f"atlas-{c.key}-{config.digest()}", pure=False
                )
                for c in todo
            ]
            bar = tqdm(total=len(todo), desc="torque atlas", disable=not progress)
            for fut in as_completed(futs):
                fut.result()
                bar.update(1)
            bar.close()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    wall = time.perf_counter() - t0
    results = []
    for c in cells:
        d = _load_done(cell_dir, config, c.key)
        if d is None:
            raise RuntimeError(f"cell {c.key} has no result in {cell_dir}")
        results.append(d)
    return results, wall
