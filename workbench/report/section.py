"""Report sections: what each pipeline stage hands to ``make report``.

A stage writes one ``section.json`` into its output directory (``build/<stage>/``) with
:func:`write_section`; the report (:mod:`workbench.report`) reads them and lays them out in the thesis's
order. A section is plain data — text, tables, figures (PNG files beside the JSON) and claims — so a stage
that fails leaves the previous section intact (files are replaced atomically) and the report says which
stage is missing rather than presenting a half-written result.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from workbench.core.resources import describe_path

__all__ = ["Block", "Claim", "Section", "file_sha256", "input_hashes", "read_section", "write_section"]

Verdict = Literal["confirmed", "refuted", "not testable here", "partly confirmed"]


@dataclass(frozen=True)
class Block:
    """One piece of a section: ``text`` (Markdown-light paragraphs), ``table`` or ``figure``.

    For a table, ``columns`` names the columns and ``rows`` holds the cells (strings or numbers); for a
    figure, ``path`` is the PNG file name relative to the section's directory and ``text`` its caption.
    """

    kind: Literal["text", "table", "figure"]
    text: str = ""
    columns: tuple[str, ...] = ()
    rows: tuple[tuple[Any, ...], ...] = ()
    path: str = ""


@dataclass(frozen=True)
class Claim:
    """A quantitative claim of the thesis, the workbench's measurement and a verdict."""

    claim: str
    thesis: str
    measured: str
    verdict: Verdict
    reason: str = ""


@dataclass(frozen=True)
class Section:
    """A report section produced by one stage.

    Attributes
    ----------
    key : str
        Stable identifier (``identification``, ``estimators``, ...), which fixes its place in the report.
    title : str
    command : str
        The command that produced it.
    inputs : dict of str to str
        Input files and their SHA-256 (first 16 hex digits).
    blocks : tuple of Block
    claims : tuple of Claim
    quick : bool
        Produced with coarse settings (``QUICK=1``).
    summary : str
        The section's key result in two to four lines (Markdown-light: ``**bold**``, ``*em*``, ```code```),
        shown at the top of the section and, as a "new" finding, in the report's summary. Generated from the
        data like the rest of the text; empty in files written before the field existed.
    """

    key: str
    title: str
    command: str
    inputs: dict[str, str] = field(default_factory=dict)
    blocks: tuple[Block, ...] = ()
    claims: tuple[Claim, ...] = ()
    quick: bool = False
    summary: str = ""


def file_sha256(path: str | Path) -> str:
    """First 16 hex digits of a file's SHA-256."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def input_hashes(paths: Iterable[str | Path]) -> dict[str, str]:
    """The ``inputs`` of a section: each file as the repository names it (``models/...`` for built-in files,
    see :func:`workbench.core.resources.describe_path`) with :func:`file_sha256`, in the order given.

    A file that does not exist is recorded as ``"missing"`` rather than failing the stage after its work.
    """
    out: dict[str, str] = {}
    for p in paths:
        out[describe_path(p)] = file_sha256(p) if Path(p).is_file() else "missing"
    return out


def write_section(out_dir: str | Path, section: Section) -> Path:
    """Write ``section.json`` atomically into ``out_dir`` (figures must already be there)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for b in section.blocks:
        if b.kind == "figure" and not (out / b.path).is_file():
            raise FileNotFoundError(f"section {section.key}: figure {out / b.path} was not written")
    target = out / "section.json"
    tmp = out / "section.json.tmp"
    tmp.write_text(json.dumps(asdict(section), indent=1, default=float))
    os.replace(tmp, target)
    return target


def read_section(path: str | Path) -> Section:
    """Read a ``section.json`` (raises ``ValueError`` naming the file if it is malformed)."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
        blocks = tuple(
            Block(
                kind=b["kind"],
                text=b.get("text", ""),
                columns=tuple(b.get("columns", ())),
                rows=tuple(tuple(r) for r in b.get("rows", ())),
                path=b.get("path", ""),
            )
            for b in d.get("blocks", ())
        )
        claims = tuple(Claim(**c) for c in d.get("claims", ()))
        return Section(
            d["key"],
            d["title"],
            d["command"],
            dict(d.get("inputs", {})),
            blocks,
            claims,
            bool(d.get("quick", False)),
            str(d.get("summary", "")),
        )
    except (KeyError, TypeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: malformed report section ({exc})") from None
