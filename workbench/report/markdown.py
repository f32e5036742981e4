"""Markdown for report sections: one renderer of blocks, tables and claims, used by the report's Markdown twin
(:mod:`workbench.report.assemble`) and by the studies' own ``.md`` summaries.

A text block is its paragraphs (Markdown-light: paragraphs, ``-`` and ``1.`` lists, ``**bold**``, ``*em*``,
```code``` and ``[links](#anchor)``; :func:`text_html` renders the same subset as HTML); a table is a caption
in italics and a pipe table (floats to six significant digits, ``|`` in a cell escaped, a line break in a cell
written ``<br>`` so the row stays one line); a figure is an image link with its caption below it. Where a
figure's file lies is the caller's business: the studies link the PNG beside their Markdown, the report copies
it into its own figure directory and links the copy.
"""

from __future__ import annotations

import html
import re
from collections.abc import Iterable, Sequence
from typing import Any

from workbench.report.section import Block, Claim, Section

__all__ = [
    "block_markdown",
    "cell_text",
    "claims_markdown",
    "inline_html",
    "section_markdown",
    "table_markdown",
    "text_html",
]


def cell_text(x: object) -> str:
    """A table cell as text: floats to six significant digits, anything else as ``str``."""
    if isinstance(x, float):
        return f"{x:.6g}"
    return str(x)


def _cell(x: object) -> str:
    text = cell_text(x).replace("\\", "\\\\").replace("|", "\\|")
    return re.sub(r"\s*\n\s*", "<br>", text.strip())


def _row(cells: Iterable[Any]) -> str:
    return "| " + " | ".join(_cell(x) for x in cells) + " |\n"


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


_LIST_ITEM = re.compile(r"^\s*(?P<mark>[-*+]|\d+[.)])\s+(?P<text>.*)$")
_CODE = re.compile(r"`([^`]+)`")
_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")
_STRONG = re.compile(r"\*\*(?=\S)(.+?)(?<=\S)\*\*")
_EM = re.compile(r"(?<![\w*])\*(?=[^\s*])(.+?)(?<=[^\s*])\*(?![\w*])")


def inline_html(text: str) -> str:
    """One line of Markdown-light as HTML: ```code```, ``[text](href)``, ``**strong**``, ``*em*``; all
    else escaped. ``*`` between spaces (``a * b``) or inside words stays a star."""
    out: list[str] = []
    pos = 0
    for m in _CODE.finditer(text):  # code spans first: nothing inside them is markup
        out.append(_inline_markup(text[pos : m.start()]))
        out.append(f"<code>{html.escape(m.group(1))}</code>")
        pos = m.end()
    out.append(_inline_markup(text[pos:]))
    return "".join(out)


def _inline_markup(text: str) -> str:
    parts: list[str] = []
    pos = 0
    for m in _LINK.finditer(text):
        parts.append(_emphasis(html.escape(text[pos : m.start()], quote=False)))
        href = html.escape(m.group(2))
        parts.append(f'<a href="{href}">{_emphasis(html.escape(m.group(1), quote=False))}</a>')
        pos = m.end()
    parts.append(_emphasis(html.escape(text[pos:], quote=False)))
    return "".join(parts)


def _emphasis(escaped: str) -> str:
    escaped = _STRONG.sub(r"<strong>\1</strong>", escaped)
    return _EM.sub(r"<em>\1</em>", escaped)


def _chunk_parts(chunk: str) -> list[tuple[str, list[str]]]:
    """A blank-line separated chunk as ("p", lines) and ("ul"/"ol", items) parts, in order."""
    parts: list[tuple[str, list[str]]] = []
    for line in chunk.splitlines():
        m = _LIST_ITEM.match(line)
        last = parts[-1] if parts else None
        if m:
            tag = "ol" if m.group("mark")[0].isdigit() else "ul"
            if last is not None and last[0] == tag:
                last[1].append(m.group("text").strip())
            else:
                parts.append((tag, [m.group("text").strip()]))
        elif last is not None and last[0] != "p" and line[:1].isspace() and line.strip():
            last[1][-1] += " " + line.strip()  # an indented line continues the item above
        elif line.strip():
            if last is not None and last[0] == "p":
                last[1].append(line.strip())
            else:
                parts.append(("p", [line.strip()]))
    return parts


def text_html(text: str) -> str:
    """A text block's Markdown-light as HTML: blank-line separated paragraphs; runs of ``- item`` or
    ``1. item`` lines as ``<ul>``/``<ol>`` (an indented line continues the item above); inline markup by
    :func:`inline_html`."""
    out: list[str] = []
    for chunk in re.split(r"\n\s*\n", text.strip()):
        for tag, lines in _chunk_parts(chunk):
            if tag == "p":
                out.append("<p>" + inline_html(" ".join(lines)) + "</p>")
            else:
                out.append(f"<{tag}>" + "".join(f"<li>{inline_html(x)}</li>" for x in lines) + f"</{tag}>")
    return "".join(out)
