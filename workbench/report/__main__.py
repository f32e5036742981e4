"""``python -m workbench.report BUILD_DIR OUT_DIR [--quick]``: assemble the report."""

import logging
import sys

from workbench.report.assemble import main

logging.basicConfig(level=logging.INFO, format="%(message)s")
sys.exit(main())
