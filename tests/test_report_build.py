"""Format checks over a real build: the sections that ``make report`` left under ``build/`` (or under
``$WORKBENCH_BUILD_DIR``) have their inputs, a key result, no paragraph over the limit, no tracker issue
numbers and no absolute path of the build machine; the report assembled from them is valid HTML and its
Markdown twin's tables parse. Skipped where no stage has run (a fresh clone)."""

import os
import sys
from pathlib import Path

import pytest
from markdown_it import MarkdownIt

from workbench.report.assemble import build_report, collect_sections, numbered_claims
from workbench.report.lint import absolute_paths, issue_references, long_paragraphs, missing_inputs
from workbench.report.validate import check_html

REPO = Path(__file__).resolve().parents[1]
BUILD = Path(os.environ.get("WORKBENCH_BUILD_DIR", REPO / "build"))
_sections = (
    [s for _k, _st, _t, s, _d in collect_sections(BUILD)[0] if s is not None] if BUILD.is_dir() else []
)

pytestmark = pytest.mark.skipif(not _sections, reason=f"no stage has written a section under {BUILD}")

#: This machine's directories, which no output may name.
ROOTS = sorted({str(REPO), str(REPO.resolve()), sys.prefix, os.path.expanduser("~")} - {"/"})


def _each(check):
    return [m for s in _sections for m in check(s)]


def test_every_section_lists_its_inputs():
    assert _each(missing_inputs) == []


def test_every_section_opens_with_its_key_result():
    assert [s.key for s in _sections if not s.summary.strip()] == []


def test_no_paragraph_over_the_limit():
    assert _each(long_paragraphs) == []


def test_requirements_in_words_not_issue_numbers():
    assert _each(issue_references) == []


def test_no_absolute_path_in_sections_and_logs():
    files = sorted(BUILD.rglob("section.json"))
    files += sorted((BUILD / "logs").glob("*.log")) + sorted((BUILD / "logs").glob("*.json"))
    found = {str(f.relative_to(BUILD)): absolute_paths(f.read_text(errors="replace"), ROOTS) for f in files}
    assert {k: v for k, v in found.items() if v} == {}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    # the report make assembled, when there is one (its links to the stage logs are relative to it);
    # otherwise one assembled into a temporary directory from the sections
    made = BUILD / "report" / "report.html"
    if made.is_file() and (BUILD / "report" / "report.md").is_file():
        return made, BUILD / "report" / "report.md"
    out = tmp_path_factory.mktemp("report")
    return build_report(BUILD, out)


def test_report_of_the_build_is_valid_html(built):
    html_path, _ = built
    assert check_html(html_path.read_text(), html_path.parent) == []
    found = absolute_paths(html_path.read_text(), ROOTS)
    assert found == []


def test_markdown_twin_of_the_build_renders_its_tables(built):
    _, md_path = built
    md = md_path.read_text()
    assert absolute_paths(md, ROOTS) == []
    tokens = MarkdownIt("commonmark").enable("table").parse(md)
    tables: list[tuple[tuple[str, ...], int]] = []
    head: list[str] = []
    rows, in_head, in_row = 0, False, False
    for t in tokens:
        if t.type == "table_open":
            head, rows = [], 0
        elif t.type == "thead_open":
            in_head = True
        elif t.type == "thead_close":
            in_head = False
        elif t.type == "tr_open":
            in_row = True
            rows += 0 if in_head else 1
        elif t.type == "inline" and in_head and in_row:
            head.append(t.content)
        elif t.type == "tr_close":
            in_row = False
        elif t.type == "table_close":
            tables.append((tuple(head), rows))
    n_claims = len(numbered_claims(_sections))
    assert (("#", "claim", "thesis", "workbench", "verdict", "reason", "section"), n_claims) in tables
    counts: dict[tuple[str, ...], list[int]] = {}
    for h, n in tables:
        counts.setdefault(h, []).append(n)
    for s in _sections:
        for i, b in enumerate(s.blocks, 1):
            if b.kind == "table" and b.rows:
                got = counts.get(tuple(str(c).strip() for c in b.columns), [])
                assert len(b.rows) in got, f"{s.key} block {i}: {len(b.rows)} rows; Markdown tables: {got}"
