"""The report: the section format every stage writes, the assembly of sections into HTML and Markdown
(one Markdown renderer, :mod:`workbench.report.markdown`, shared with the studies' summaries), and
rendering checks in headless Chromium.

Imports only :mod:`workbench.core`.
"""

from workbench.report.assemble import (
    SECTION_ORDER,
    THESIS_CLAIMS,
    build_report,
    main,
)
from workbench.report.markdown import (
    block_markdown,
    cell_text,
    claims_markdown,
    section_markdown,
    table_markdown,
)
from workbench.report.render import (
    RenderCheck,
    find_chromium,
    render,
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
    "claims_markdown",
    "file_sha256",
    "find_chromium",
    "input_hashes",
    "main",
    "read_section",
    "render",
    "section_markdown",
    "table_markdown",
    "write_section",
]
