"""``python -m workbench`` runs the command line."""

import sys

from workbench.cli.entry_point import main

sys.exit(main())
