"""The report: the section format every stage writes, the assembly of sections into HTML and Markdown
(one Markdown renderer, :mod:`workbench.report.markdown`, shared with the studies' summaries), and
rendering checks in headless Chromium; the stage runner of ``make report`` and the format checks.

:mod:`workbench.report.render` and :mod:`workbench.report.stage_runner` are also run as programs
(``python -m``), so their names are imported on first use rather than here.

Imports only :mod:`workbench.core`.
"""

from workbench.report.assemble import (
    SECTION_ORDER,
    THESIS_CLAIMS,
    build_report,
    main,
)
from workbench.report.lint import long_paragraphs, section_problems
from workbench.report.markdown import (
    block_markdown,
    cell_text,
    claims_markdown,
    section_markdown,
    table_markdown,
)
from workbench.report.section import (
    Block,
    Claim,
    Section,
    file_sha256,
    input_hashes,
    read_section,
    write_section,
)
from workbench.report.validate import check_html

#: Names of :mod:`workbench.report.render`, imported on first use (see the module docstring).
_LAZY = {"RenderCheck": "render", "find_chromium": "render", "render": "render", "run_stage": "stage_runner"}

__all__ = [
    "SECTION_ORDER",
    "THESIS_CLAIMS",
    "Block",
    "Claim",
    "RenderCheck",
    "Section",
    "block_markdown",
    "build_report",
    "cell_text",
    "check_html",
    "claims_markdown",
    "file_sha256",
    "find_chromium",
    "input_hashes",
    "long_paragraphs",
    "main",
    "read_section",
    "render",
    "run_stage",
    "section_markdown",
    "section_problems",
    "table_markdown",
    "write_section",
]


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"workbench.report.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'workbench.report' has no attribute {name!r}")
