"""The ``workbench`` command line: one module per group of subcommands, wired together by :mod:`.main`.

Sits on top of the library and the studies; nothing imports it.
"""

from workbench.cli.entry_point import build_parser, main

__all__ = ["build_parser", "main"]
