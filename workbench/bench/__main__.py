"""``python -m workbench.bench``: run the benchmarks."""

import logging
import sys

from workbench.bench.runner import main

logging.basicConfig(level=logging.INFO, format="%(message)s")
sys.exit(main(sys.argv[1:]))
