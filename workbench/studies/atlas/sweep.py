"""The sweep of the torque atlas over its cells, resumable from the cell files.

:func:`atlas_cells` lists the cells of a sweep (the grid and the thesis's gains), :func:`cell_job` is the
worker entry point (analyse one cell, write its JSON and counterexample files; importable by dask workers
as ``workbench.studies.atlas.sweep.cell_job``) and :func:`run_cells` runs the cells that have no up-to-date
file yet, on a local pool (:func:`local_pool`) or an existing dask scheduler.

The local pool forks worker processes from the running one (where the start method exists), so they
inherit its imports and the compiled kernels. Measured on the 2-core machine: starting a local dask cluster
of two workers and importing the atlas in them cost 7.9 s of CPU, the forked pool 1.9 s (the import in this
process alone 1.8 s), for a hundred independent cells that need no scheduler. Cells go to the pool longest
first (:func:`expected_cost`), which keeps the two workers busy to the end.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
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
    critical_torque_fraction,
    damping_ratio,
)

__all__ = ["atlas_cells", "cell_job", "expected_cost", "local_pool", "run_cells"]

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


def expected_cost(spec: CellSpec, config: AtlasConfig) -> float:
    """Relative cost of a cell for ordering the pool (longest first): about one unit per SOS solve.

    A stable cell makes one SOS solve for ``V_a`` and, for ``r >= 1/16``, the LMI candidate's level search
    (``config.sos_steps`` solves) and the six LMI solves of its rate; an unstable cell makes none.
    """
    r = spec.r
    if spec.sigma >= critical_torque_fraction(r):
        return 0.5
    cost = 1.5
    if r >= 1 / 16 and config.lmi_sos:
        cost += config.sos_steps + 1.0
    return cost


class _InlineExecutor(Executor):
    """An executor that runs each job at once in this process (one worker: no process start-up)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        fut: Future[Any] = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as exc:  # the caller's .result() re-raises it, as a pool's future would
            fut.set_exception(exc)
        return fut


@contextmanager
def local_pool(workers: int) -> Iterator[Executor]:
    """``workers`` forked worker processes (one thread each), or this process when ``workers`` is 1.

    Parameters
    ----------
    workers : int
        Number of processes (>= 1).
    """
    if workers < 1:
        raise ValueError(f"local_pool: workers must be >= 1, got {workers}")
    if workers == 1:
        yield _InlineExecutor()
        return
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else methods[0])
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        yield pool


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
    pool: Executor | None = None,
) -> tuple[list[dict[str, Any]], float]:
    """Run the missing cells; return all cell results and the wall time, s.

    Parameters
    ----------
    cells : sequence of CellSpec
        The cells, in the order of the returned results.
    config : AtlasConfig
        Settings; a cell file made with other settings is recomputed.
    cell_dir : pathlib.Path
        Directory of the cell files (created).
    scheduler : str, optional
        Address of an existing dask scheduler; None runs the cells on ``pool`` or a :func:`local_pool`.
    workers : int
        Worker processes of the local pool (one thread each).
    progress : bool
        Show a progress bar.
    pool : concurrent.futures.Executor, optional
        A running local pool to share (e.g. with the side studies); default a new :func:`local_pool`.

    Returns
    -------
    tuple of (list of dict, float)
        The cell results (read back from their files) and the wall time of the missing cells, s.
    """
    from tqdm import tqdm

    cell_dir.mkdir(parents=True, exist_ok=True)
    todo = [c for c in cells if _load_done(cell_dir, config, c.key) is None]
    # longest first (stable sort: equal costs keep the grid order)
    todo.sort(key=lambda c: -expected_cost(c, config))
    t0 = time.perf_counter()
    if todo:
        bar = tqdm(total=len(todo), desc="torque atlas", disable=not progress)
        if scheduler:
            _run_on_dask(todo, config, cell_dir, scheduler, bar)
        elif pool is not None:
            _run_on_pool(pool, todo, config, cell_dir, bar)
        else:
            with local_pool(workers) as own:
                _run_on_pool(own, todo, config, cell_dir, bar)
        bar.close()
    wall = time.perf_counter() - t0
    results = []
    for c in cells:
        d = _load_done(cell_dir, config, c.key)
        if d is None:
            raise RuntimeError(f"cell {c.key} has no result in {cell_dir}")
        results.append(d)
    return results, wall


def _run_on_pool(
    pool: Executor, todo: Sequence[CellSpec], config: AtlasConfig, cell_dir: Path, bar: Any
) -> None:
    futs = [pool.submit(cell_job, c, config, str(cell_dir)) for c in todo]
    for fut in as_completed(futs):
        fut.result()
        bar.update(1)


def _run_on_dask(
    todo: Sequence[CellSpec], config: AtlasConfig, cell_dir: Path, scheduler: str, bar: Any
) -> None:
    from dask.distributed import Client
    from dask.distributed import as_completed as dask_completed

    client = Client(scheduler)
    try:
        futs = [
            client.submit(
                cell_job, c, config, str(cell_dir), key=f"atlas-{c.key}-{config.digest()}", pure=False
            )
            for c in todo
        ]
        for fut in dask_completed(futs):
            fut.result()
            bar.update(1)
    finally:
        client.close()
