"""``make bench``: one module per area, each with ``bench() -> list[(label, value, unit)]``.

Every figure is measured in this process beside a baseline run in the same process, so the ratios hold on a
loaded machine. Run as ``python -m workbench.bench [WORD ...] [--section DIR]``. Nothing imports this
package.
"""

__all__ = ["atlas", "codegen", "control", "identification", "main", "observers", "proofs", "simulate"]
