"""``python -m workbench.studies.guarantee OUT [--quick]``: the report section ``guarantee``."""

from __future__ import annotations

import argparse
import logging
import sys

from workbench.core.errors import WorkbenchError


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, run the stage and print where the section went; returns the exit code."""
    parser = argparse.ArgumentParser(
        prog="python -m workbench.studies.guarantee",
        description="Report section 'guarantee': the torque estimator's certified convergence for the "
        "thesis's bodies in physical units, every torque direction, the 500 Hz loop, a moving body, gains.",
    )
    parser.add_argument("out", metavar="OUT", help="output directory (section.json and the figure)")
    parser.add_argument("--quick", action="store_true", help="three torque fractions instead of nine")
    parser.add_argument(
        "--workers", type=int, default=2, help="processes to run the jobs on (default 2; 1 runs them here)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from workbench.studies.guarantee.section import run_stage

    try:
        path = run_stage(args.out, args.quick, args.workers)
    except WorkbenchError as exc:
        sys.stderr.write(f"workbench: error: {exc}\n")
        return exc.exit_code
    sys.stdout.write(f"{path}\n")  # the result: where the section went
    return 0


if __name__ == "__main__":
    sys.exit(main())
