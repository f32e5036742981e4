"""The report: the section format every stage writes, the assembly of sections into HTML and Markdown,
and rendering checks in headless Chromium.

Imports only :mod:`workbench.core`.
"""

from workbench.report.assemble import (
    SECTION_ORDER,
    THESIS_CLAIMS,
    build_report,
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
    "build_report",
    "file_sha256",
    "input_hashes",
    "find_chromium",
    "read_section",
    "render",
    "write_section",
]
