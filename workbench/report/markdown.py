"""Markdown for report sections: one renderer of blocks, tables and claims, used by the report's Markdown
twin (:mod:`workbench.report.assemble`) and by the studies' own ``.md`` summaries.

A text block is its paragraphs; a table is a caption in italics and a pipe table (floats to six significant
digits, ``|`` in a cell escaped); a figure is an image link with its caption below it. Where a figure's file
lies is the caller's business: the studies link the PNG beside their Markdown, the report copies it into its
own figure directory and links the copy.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from workbench.report.section import Block, Claim, Section

__all__ = [
    "block_markdown",
    "cell_text",
    "claims_markdown",
    "section_markdown",
    "table_markdown",
]


def cell_text(x: object) -> str:
    """A table cell as text: floats to six significant digits, anything else as ``str``."""
    if isinstance(x, float):
        return f"{x:.6g}"
    return str(x)


def _row(cells: Iterable[Any]) -> str:
    return "| " + " | ".join(cell_text(x).replace("|", "\\|") for x in cells) + " |\n"


def table_markdown(columns: Sequence[str], rows: Iterable[Sequence[Any]], caption: str = "") -> str:
    """A pipe table with an optional italic caption above it, ending in a newline."""
    cap = f"*{caption}*\n\n" if caption else ""
    head = _row(columns) + "|" + "---|" * len(columns) + "\n"
    return cap + head + "".join(_row(r) for r in rows)


def block_markdown(block: Block, figure_href: str | None = None) -> str:
    """One block as Markdown, ending in a newline.

    Parameters
    ----------
    block : Block
    figure_href : str, optional
        Where a figure's image link points (default its ``path``, relative to the section's directory).
    """
    if block.kind == "text":
        return block.text + "\n"
    if block.kind == "table":
        return table_markdown(block.columns, block.rows, block.text)
    href = block.path if figure_href is None else figure_href
    return f"![{block.text}]({href})\n\n*{block.text}*\n"


def claims_markdown(claims: Iterable[Claim], measured: str = "measured") -> str:
    """The claims as one table: claim, thesis, measurement (column header ``measured``), verdict, reason."""
    return table_markdown(
        ("claim", "thesis", measured, "verdict", "reason"),
        ((c.claim, c.thesis, c.measured, c.verdict, c.reason) for c in claims),
    )


def section_markdown(section: Section, heading: str | None = None) -> str:
    """A whole section as a Markdown document: heading (default its title), the command that produced it,
    its blocks (figures linked beside the document) and its claims."""
    parts = [f"# {section.title if heading is None else heading}\n", f"Command: `{section.command}`\n"]
    parts += [block_markdown(b) for b in section.blocks]
    if section.claims:
        parts += ["## Claims\n", claims_markdown(section.claims)]
    return "\n".join(parts)
