"""``python -m workbench.studies.rcc OUT_DIR [--quick | --full]``: the RCC study (Chapter 6)."""

from workbench.studies.rcc.study import main

raise SystemExit(main())
