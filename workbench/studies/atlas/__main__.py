"""``python -m workbench.studies.atlas OUT_DIR [--quick]``: the torque-estimator stability atlas."""

from workbench.studies.atlas.cli import main

raise SystemExit(main())
