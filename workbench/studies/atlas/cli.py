"""Command line of the torque atlas: ``python -m workbench.studies.atlas OUT_DIR [--quick] ...``.

Runs (or resumes) the whole atlas with :func:`~workbench.studies.atlas.section.run_atlas` on a local dask
cluster (``--workers``) or an existing scheduler (``--scheduler``), or one cell only (``--cell ZETA,SIGMA``).
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from pathlib import Path

from workbench.studies.atlas.cell import AtlasConfig
from workbench.studies.atlas.numbers import cell_spec
from workbench.studies.atlas.section import run_atlas
from workbench.studies.atlas.sweep import cell_job

__all__ = ["main"]

log = logging.getLogger(__name__)

_DESCRIPTION = (
    "Stability atlas of the 3-D torque estimator under a constant environment torque "
    "(thesis 4.3.2, 4.4, Ch. 7)."
)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: ``python -m workbench.studies.atlas OUT_DIR [--quick] [--scheduler ADDR] [--workers N] [--cell
    Z,S]``."""
    ap = argparse.ArgumentParser(prog="python -m workbench.studies.atlas", description=_DESCRIPTION)
    ap.add_argument("out_dir")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--scheduler", default=None, help="address of an existing dask scheduler")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cell", default=None, help="ZETA,SIGMA: analyse one cell and write its files only")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    if args.cell:
        try:
            z_s, s_s = args.cell.split(",")
            spec = cell_spec(float(z_s), float(s_s))
        except ValueError as exc:
            ap.error(f"--cell expects ZETA,SIGMA (e.g. 0.5625,0.5): {exc}")
        config = AtlasConfig.create(args.quick)
        cell_dir = Path(args.out_dir) / "torque3d_cells"
        cell_dir.mkdir(parents=True, exist_ok=True)
        cell_job(spec, config, str(cell_dir))
        log.info("cell %s written to %s", spec.key, cell_dir)
        return 0
    run_atlas(
        args.out_dir,
        quick=args.quick,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.no_progress,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
