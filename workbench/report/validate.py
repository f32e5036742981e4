"""Structural check of the HTML report with :mod:`html.parser`, no browser needed.

:func:`check_html` returns the problems a reader or a browser would meet: a tag closed that was not open or
left open at the end, a block element inside a paragraph (which a browser silently splits), a duplicate
``id``, an internal link (``#x``) with no element of that id, a relative link to a file that does not exist,
an image whose ``data:`` URI is not a decodable PNG/JPEG/SVG or whose file is missing.
"""

from __future__ import annotations

import base64
import binascii
from dataclasses import dataclass, field
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

__all__ = ["HtmlReport", "check_html", "parse_html"]

#: Elements without an end tag (HTML living standard).
VOID = frozenset(
    {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track", "wbr"}
)
#: Elements a browser will not keep inside ``<p>`` (it closes the paragraph before them).
_BLOCK = frozenset(
    {
        "address", "article", "aside", "blockquote", "details", "div", "dl", "fieldset", "figcaption",
        "figure", "footer", "form", "h1", "h2", "h3", "h4", "h5", "h6", "header", "hr", "main", "nav", "ol",
        "p", "pre", "section", "table", "ul",
    }
)  # fmt: skip
_SIGNATURES = {"image/png": b"\x89PNG\r\n\x1a\n", "image/jpeg": b"\xff\xd8\xff"}


@dataclass
class HtmlReport:
    """What :func:`parse_html` found: problems, ids, links and images."""

    problems: list[str] = field(default_factory=list)
    ids: list[str] = field(default_factory=list)
    links: list[str] = field(default_factory=list)
    images: list[str] = field(default_factory=list)


class _Checker(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[tuple[str, int]] = []
        self.report = HtmlReport()

    def _where(self) -> str:
        line, col = self.getpos()
        return f"line {line}, column {col + 1}"

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag in _BLOCK and any(t == "p" for t, _ in self.stack):
            self.report.problems.append(f"<{tag}> inside <p> at {self._where()}")
        if a.get("id"):
            self.report.ids.append(str(a["id"]))
        if tag == "a" and a.get("href") is not None:
            self.report.links.append(str(a["href"]))
        if tag == "img":
            self.report.images.append(str(a.get("src") or ""))
        if tag not in VOID:
            self.stack.append((tag, self.getpos()[0]))

    def handle_startendtag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.handle_starttag(tag, attrs)
        if tag not in VOID and self.stack and self.stack[-1][0] == tag:
            self.stack.pop()  # <x/> closes itself

    def handle_endtag(self, tag: str) -> None:
        if tag in VOID:
            self.report.problems.append(f"end tag </{tag}> of a void element at {self._where()}")
            return
        if not self.stack or self.stack[-1][0] != tag:
            open_tag = f"<{self.stack[-1][0]}> (opened line {self.stack[-1][1]})" if self.stack else "nothing"
            self.report.problems.append(f"</{tag}> at {self._where()} closes {open_tag}")
            if any(t == tag for t, _ in self.stack):  # recover: pop to the matching element
                while self.stack and self.stack[-1][0] != tag:
                    self.stack.pop()
                self.stack.pop()
            return
        self.stack.pop()


def parse_html(text: str) -> HtmlReport:
    """Parse ``text``: tag-balance problems, ids, link targets and image sources."""
    p = _Checker()
    p.feed(text)
    p.close()
    for tag, line in p.stack:
        p.report.problems.append(f"<{tag}> opened at line {line} is never closed")
    return p.report


def _image_problem(src: str, base_dir: Path | None) -> str | None:
    if src.startswith("data:"):
        head, _, data = src.partition(",")
        mime = head[5:].split(";")[0]
        if ";base64" not in head:
            return f"image data URI ({mime}) is not base64"
        try:
            raw = base64.b64decode(data, validate=True)
        except (binascii.Error, ValueError) as exc:
            return f"image data URI ({mime}) does not decode: {exc}"
        sig = _SIGNATURES.get(mime)
        if sig is not None and not raw.startswith(sig):
            return f"image data URI says {mime} but its bytes are not one"
        if not raw:
            return f"image data URI ({mime}) is empty"
        return None
    if not src:
        return "image without src"
    parsed = urlparse(src)
    if parsed.scheme in ("http", "https"):
        return f"image {src} needs the network (the report must read offline)"
    if base_dir is not None and not (base_dir / unquote(parsed.path)).is_file():
        return f"image {src} does not exist beside the report"
    return None


def check_html(text: str, base_dir: str | Path | None = None) -> list[str]:
    """Every problem of an HTML document (empty list: valid for the report's purposes).

    Parameters
    ----------
    text : str
        The document.
    base_dir : str or Path, optional
        Its directory, against which relative links and image files are resolved (not checked if None).
    """
    base = None if base_dir is None else Path(base_dir)
    rep = parse_html(text)
    problems = list(rep.problems)
    seen: set[str] = set()
    for i in rep.ids:
        if i in seen:
            problems.append(f"duplicate id {i!r}")
        seen.add(i)
    for href in rep.links:
        parsed = urlparse(href)
        if href.startswith("#"):
            if href[1:] and unquote(href[1:]) not in seen:
                problems.append(f"internal link {href} has no target")
        elif parsed.scheme in ("", "file") and base is not None:
            target = base / unquote(parsed.path)
            if parsed.path and not target.exists():
                problems.append(f"link {href} points to a file that does not exist")
    for src in rep.images:
        msg = _image_problem(src, base)
        if msg:
            problems.append(msg)
    return problems
