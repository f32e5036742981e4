"""Format checks of report sections and outputs: what a reader would trip over, found before they do.

* :func:`long_paragraphs` -- paragraphs of a section's text (and summary) over :data:`PARAGRAPH_WORD_LIMIT`
  words; a list item counts as a paragraph of its own.
* :func:`missing_inputs` -- a section with no inputs recorded, or an input recorded as missing.
* :func:`issue_references` -- text that names a tracker issue ("issue #3", "#12") instead of saying the
  requirement or target in its own words.
* :func:`absolute_paths` -- absolute file-system paths of the build machine in an output.

Each returns a list of messages naming the section, the block and the place (empty when all is well); the
report lists them under its provenance and the tests assert them empty over a full build.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from workbench.report.section import Section

__all__ = [
    "PARAGRAPH_WORD_LIMIT",
    "absolute_paths",
    "issue_references",
    "long_paragraphs",
    "missing_inputs",
    "paragraphs",
    "section_problems",
]

#: Longest paragraph a reader scans without losing the thread (words); the report's format rule.
PARAGRAPH_WORD_LIMIT = 120

_LIST_ITEM = re.compile(r"^\s*(?:[-*+]|\d+[.)])\s+")

#: "issue #3", "issue 3", "issues #3 and #4", "PR #5", "GH-7", or a bare "#12" (not an HTML entity "&#12;").
_ISSUE = re.compile(
    r"\b(?:issues?|PRs?|pull request|ticket)\s*#?\d+|\bGH-\d+\b|(?<![&\w#/])#\d+\b", re.IGNORECASE
)

#: An absolute POSIX path of two or more segments (``/work/x``), not a unit (``m/s``), a ratio (``kp/2``), a
#: URL (``https://a/b``) or part of a relative path (``build/x/y``).
_ABS_PATH = re.compile(r"(?<![\w.:/~)\]}>*+-])/(?:[\w.+-]+/)+[\w.+-]*")
_DATA_URI = re.compile(r"data:[\w/+.-]+;base64,[A-Za-z0-9+/=]+")
_WINDOWS_PATH = re.compile(r"\b[A-Za-z]:\\[\w.\\ -]+")


def paragraphs(text: str) -> list[str]:
    """The paragraphs of Markdown-light text: blank-line separated chunks, each list item on its own."""
    out: list[str] = []
    for chunk in re.split(r"\n\s*\n", text):
        current: list[str] = []
        for line in chunk.splitlines():
            if _LIST_ITEM.match(line) and current:
                out.append(" ".join(current))
                current = []
            current.append(_LIST_ITEM.sub("", line, count=1).strip())
        if any(current):
            out.append(" ".join(current).strip())
    return [p for p in out if p]


def _texts(section: Section) -> Iterable[tuple[str, str]]:
    """(where, text) of every piece of prose in a section: summary, text blocks, table captions."""
    if section.summary:
        yield "summary", section.summary
    for i, b in enumerate(section.blocks, 1):
        if b.kind == "text":
            yield f"block {i} (text)", b.text
        elif b.text:
            yield f"block {i} ({b.kind} caption)", b.text


def long_paragraphs(section: Section, limit: int = PARAGRAPH_WORD_LIMIT) -> list[str]:
    """Paragraphs of ``section`` longer than ``limit`` words, as messages naming block and paragraph.

    Parameters
    ----------
    section : Section
    limit : int
        Most words a paragraph may have (default :data:`PARAGRAPH_WORD_LIMIT`).

    Returns
    -------
    list of str
        ``"<key>: block 3 (text), paragraph 2: 219 words (limit 120): 'Each configuration of ...'"``.
    """
    out = []
    for where, text in _texts(section):
        for j, p in enumerate(paragraphs(text), 1):
            n = len(p.split())
            if n > limit:
                start = " ".join(p.split()[:8])
                out.append(f"{section.key}: {where}, paragraph {j}: {n} words (limit {limit}): '{start} ...'")
    return out


def missing_inputs(section: Section) -> list[str]:
    """``["<key>: no inputs recorded"]`` for a section without inputs, one message per input recorded as
    missing (:func:`workbench.report.section.input_hashes`), else empty."""
    if not section.inputs:
        return [f"{section.key}: no inputs recorded"]
    return [
        f"{section.key}: input {k} recorded as missing" for k, v in section.inputs.items() if v == "missing"
    ]


def _strings(section: Section) -> list[tuple[str, str]]:
    """(where, text) of every string a section shows: prose, title, table cells, figure names, claims."""
    pieces: list[tuple[str, str]] = list(_texts(section))
    pieces.append(("title", section.title))
    for i, b in enumerate(section.blocks, 1):
        pieces += [(f"block {i} column", str(c)) for c in b.columns]
        pieces += [(f"block {i} row {r}", str(x)) for r, row in enumerate(b.rows, 1) for x in row]
        if b.path:
            pieces.append((f"block {i} figure", b.path))
    for n, c in enumerate(section.claims, 1):
        pieces += [(f"claim {n}", " ".join((c.claim, c.thesis, c.measured, c.reason)))]
    return pieces


def issue_references(section: Section) -> list[str]:
    """Places where a section's text, tables or claims name a tracker issue instead of the requirement."""
    out = []
    for where, text in _strings(section):
        out += [f"{section.key}: {where}: {m.group(0)!r}" for m in _ISSUE.finditer(text)]
    return out


def absolute_paths(text: str, roots: Iterable[str] = ()) -> list[str]:
    """Absolute paths in an output's text (embedded ``data:`` URIs are skipped).

    Parameters
    ----------
    text : str
    roots : iterable of str
        Directories of this machine (checkout, virtual environment, home) that must not appear at all,
        whatever surrounds them.

    Returns
    -------
    list of str
        Each offending path once, in order of appearance.
    """
    text = _DATA_URI.sub("data:", text)
    found = [m.group(0) for m in _ABS_PATH.finditer(text)]
    found += [m.group(0) for m in _WINDOWS_PATH.finditer(text)]
    found += [r for r in roots if len(r) > 1 and r in text]
    return list(dict.fromkeys(found))


def section_problems(section: Section) -> list[str]:
    """All format problems of one section: inputs, long paragraphs, issue numbers, absolute paths."""
    pieces = [*_strings(section), ("command", section.command)]
    pieces += [("inputs", k) for k in section.inputs]
    paths = [f"{section.key}: {where}: absolute path {p}" for where, t in pieces for p in absolute_paths(t)]
    return missing_inputs(section) + long_paragraphs(section) + issue_references(section) + paths
