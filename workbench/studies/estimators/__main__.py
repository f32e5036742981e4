"""``python -m workbench.studies.estimators OUT_DIR [--quick]``: the estimator study."""

from workbench.studies.estimators.study import main

raise SystemExit(main())
