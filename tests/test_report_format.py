"""The report as a document: summary first, sections that open with their key result, every format valid
(the HTML by an HTML parser, the Markdown twin by a Markdown library), honest provenance, format checks."""

import base64
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pytest
from markdown_it import MarkdownIt

from workbench.report.assemble import THESIS_CLAIMS, build_report, numbered_claims
from workbench.report.lint import (
    PARAGRAPH_WORD_LIMIT,
    absolute_paths,
    issue_references,
    long_paragraphs,
    missing_inputs,
    paragraphs,
)
from workbench.report.markdown import table_markdown, text_html
from workbench.report.section import Block, Claim, Section, read_section, write_section
from workbench.report.validate import check_html, parse_html


def _figure(d, name="f.png"):
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot([0, 1], [1, 0])
    fig.savefig(d / name)
    plt.close(fig)


def _section(tmp_path, key, summary="", claims=(), inputs=None, blocks=None):
    d = tmp_path / "build" / key
    d.mkdir(parents=True)
    _figure(d)
    blocks = blocks or (
        Block("text", "Detail one.\n\n- item a\n- item b"),
        Block("table", "a table", ("x", "y (m)"), ((1, 2.5), ("p|q", "two\nlines"))),
        Block("figure", "a line", path="f.png"),
    )
    return write_section(
        d,
        Section(
            key,
            key.title(),
            f"python -m workbench.studies.{key} build/{key}",
            {"models/flotor.toml": "0123456789abcdef"} if inputs is None else inputs,
            tuple(blocks),
            tuple(claims),
            summary=summary,
        ),
    )


def _md_tables(md_text):
    """Each table of a Markdown document as (header cells, body rows of cells), parsed by markdown-it."""
    tokens = MarkdownIt("commonmark").enable("table").parse(md_text)
    tables, cur, row, in_head = [], None, None, False
    for t in tokens:
        if t.type == "table_open":
            cur = {"head": [], "body": []}
        elif t.type == "thead_open":
            in_head = True
        elif t.type == "thead_close":
            in_head = False
        elif t.type == "tr_open":
            row = []
        elif t.type == "inline" and row is not None and cur is not None:
            row.append(t.content)
        elif t.type == "tr_close" and cur is not None:
            (cur["head"] if in_head else cur["body"]).append(row)
            row = None
        elif t.type == "table_close":
            tables.append((cur["head"][0], cur["body"]))
            cur = None
    return tables


@pytest.fixture
def report(tmp_path):
    """A report of three sections, one with a key result and claims, one without inputs, one old file."""
    claims = (
        Claim(THESIS_CLAIMS[0][0], THESIS_CLAIMS[0][1], "4.2%", "confirmed", "within 15 %"),
        Claim(THESIS_CLAIMS[1][0], THESIS_CLAIMS[1][1], "0.59 kg", "refuted", "a | b\nsecond line"),
        Claim("A claim of this workbench", "-", "3 of 4", "partly confirmed", "one case fails"),
    )
    _section(
        tmp_path,
        "identification",
        summary="**6 of 6** configurations meet every target.\nRLS agrees with LS within 0.3 %.",
        claims=claims,
    )
    _section(tmp_path, "flotor", summary="The PID holds the flotor within 0.4 mm.", inputs={})
    old = _section(tmp_path, "rcc")
    d = json.loads(old.read_text())
    del d["summary"]  # a file written before the field existed
    old.write_text(json.dumps(d))
    html_path, md_path = build_report(tmp_path / "build", tmp_path / "out")
    return html_path, md_path, claims


def test_old_sections_without_summary_still_read(tmp_path):
    path = _section(tmp_path, "x", summary="key")
    d = json.loads(path.read_text())
    assert read_section(path).summary == "key"
    del d["summary"]
    path.write_text(json.dumps(d))
    assert read_section(path).summary == ""


def test_summary_comes_first_and_links_every_finding(report):
    html_path, md_path, _claims = report
    text = html_path.read_text()
    # title, then the summary, then the contents, then the first section
    assert text.index("<h1>") < text.index("id='summary'") < text.index("id='contents'")
    assert text.index("id='contents'") < text.index("id='section-flotor'")
    summary = text[text.index("id='summary'") : text.index("id='how-to-read'")]
    for label in ("Confirmed (1)", "Partly confirmed (1)", "Refuted (1)", "Open (not testable here)"):
        assert label in summary
    rep = parse_html(summary + "</ul></section>")
    assert any(h == "#claim-1" for h in rep.links) and any(h == "#section-identification" for h in rep.links)
    # the key results of the sections are the "new" findings, each linking to its section and claims rows
    assert "<strong>6 of 6</strong> configurations meet every target." in summary
    assert "href='#claim-1'>claims 1-2" not in summary  # identification owns rows 1, 2 and the extra one
    nc = [c for c in numbered_claims(read_section(p) for p in html_path.parents[1].rglob("section.json"))]
    mine = [c.n for c in nc if c.key == "identification"]
    assert f"claims {mine[0]}-{mine[-1]}" in summary
    # how to read this: proved, numerical and simulation evidence
    how = text[text.index("id='how-to-read'") : text.index("id='contents'")]
    for term in ("Proved", "Numerical evidence", "Simulation evidence", "solver"):
        assert term in how
    md = md_path.read_text()
    assert md.index('<a id="summary"></a>Summary') < md.index('<a id="section-flotor"></a>')


def test_sections_open_with_their_key_result(report):
    html_path, _md_path, _ = report
    text = html_path.read_text()
    sec = text[text.index("id='section-identification'") :]
    assert sec.index("class='key-result'") < sec.index("Detail one.") < sec.index("Produced by")
    assert "<ul><li>item a</li><li>item b</li></ul>" in sec  # lists in text blocks render as lists
    # inputs are listed; a section without inputs shows the defect, one without a key result too
    assert "<ul class='inputs'>\n<li><code>models/flotor.toml</code> 0123456789abcdef</li>" in sec
    flotor = text[text.index("id='section-flotor'") : text.index("id='section-identification'")]
    assert "<p class='defect'>no inputs recorded</p>" in flotor
    rcc = text[text.index("id='section-rcc'") :]
    assert "No key result recorded" in rcc
    checks = text[text.index("id='format-checks'") :]
    assert "flotor: no inputs recorded" in checks and "rcc: no key result (summary) recorded" in checks


def test_html_is_valid(report, tmp_path):
    html_path, _, _claims = report
    text = html_path.read_text()
    assert check_html(text, html_path.parent) == []
    rep = parse_html(text)
    assert len(rep.images) == 3 and all(src.startswith("data:image/png;base64,") for src in rep.images)
    ids = set(rep.ids)
    n_claims = len(THESIS_CLAIMS) + 1  # the workbench's own claim joins the thesis's
    assert {f"claim-{n}" for n in range(1, n_claims + 1)} <= ids
    assert f"claim-{n_claims + 1}" not in ids
    internal = [h for h in rep.links if h.startswith("#")]
    assert internal and all(h[1:] in ids for h in internal)


def test_html_checker_finds_what_a_browser_would_trip_over(tmp_path):
    png = base64.b64encode(b"\x89PNG\r\n\x1a\n" + b"0" * 20).decode()
    ok = (
        f"<html><body><p id='a'>x <a href='#a'>a</a></p><img src='data:image/png;base64,{png}'></body></html>"
    )
    assert check_html(ok) == []
    assert any("<div>" in m for m in check_html("<html><body><div><p>x</p></body></html>"))
    assert any("never closed" in m for m in check_html("<div><p>x</p>"))
    assert any("closes" in m for m in check_html("<div><span>x</div></span>"))
    assert any("inside <p>" in m for m in check_html("<p>x<ul><li>y</li></ul></p>"))
    assert any("duplicate id" in m for m in check_html("<p id='a'>x</p><p id='a'>y</p>"))
    assert any("no target" in m for m in check_html("<p><a href='#nowhere'>x</a></p>"))
    jpeg_as_png = base64.b64encode(b"\xff\xd8\xff" + b"0" * 20).decode()
    assert any("not one" in m for m in check_html(f"<img src='data:image/png;base64,{jpeg_as_png}'>"))
    assert any("does not decode" in m for m in check_html("<img src='data:image/png;base64,@@@'>"))
    assert any("does not exist" in m for m in check_html("<img src='missing.png'>", tmp_path))
    assert any("does not exist" in m for m in check_html("<a href='../logs/x.log'>x</a>", tmp_path))


def test_markdown_twin_renders_its_tables(report):
    """Parsed by markdown-it: the claims table has one body row per claim (a pipe or a line break in a cell
    does not split a row or add a column), and the section's table has its rows."""
    _, md_path, claims = report
    md = md_path.read_text()
    tables = _md_tables(md)
    by_head = {tuple(h): body for h, body in tables}
    head = ("#", "claim", "thesis", "workbench", "verdict", "reason", "section")
    assert head in by_head
    body = by_head[head]
    assert len(body) == len(THESIS_CLAIMS) + 1
    assert all(len(r) == len(head) for r in body)
    refuted = next(r for r in body if r[1] == claims[1].claim)
    assert refuted[5] == "a | b<br>second line"  # the escaped pipe is text, the line break stays in the cell
    html = MarkdownIt("commonmark").enable("table").render(md)
    assert "a | b<br>second line" in html
    section_tables = [b for h, b in tables if tuple(h) == ("x", "y (m)")]
    assert len(section_tables) == 3 and all(len(b) == 2 for b in section_tables)
    # internal links of the Markdown resolve to its anchors
    anchors = set(parse_html(html).ids)
    links = [h for h in parse_html(html).links if h.startswith("#")]
    assert links and all(h[1:] in anchors for h in links), sorted(
        set(h for h in links if h[1:] not in anchors)
    )


def test_markdown_table_cells_stay_one_row():
    md = table_markdown(("a", "b"), [("x|y", "one\n\ntwo"), ("z", 1.0 / 3.0)])
    assert md.splitlines() == ["| a | b |", "|---|---|", "| x\\|y | one<br>two |", "| z | 0.333333 |"]


def test_markdown_light_to_html():
    assert text_html("a **b** *c* `d*e*` [f](#g) m * a") == (
        '<p>a <strong>b</strong> <em>c</em> <code>d*e*</code> <a href="#g">f</a> m * a</p>'
    )
    assert text_html("Result:\n- one\n  two\n- three\n\n1. x\n2. y") == (
        "<p>Result:</p><ul><li>one two</li><li>three</li></ul><ol><li>x</li><li>y</li></ol>"
    )
    assert text_html("<b>&") == "<p>&lt;b&gt;&amp;</p>"


def test_long_paragraphs_are_reported():
    words = " ".join(["word"] * (PARAGRAPH_WORD_LIMIT + 1))
    short = " ".join(["word"] * PARAGRAPH_WORD_LIMIT)
    s = Section(
        "k",
        "K",
        "cmd",
        blocks=(Block("text", f"{short}\n\n{words}"), Block("text", "- " + short + "\n- " + short)),
        summary=words,
    )
    found = long_paragraphs(s)
    assert len(found) == 2, found  # the summary and block 1's second paragraph; list items count singly
    assert found[0].startswith("k: summary, paragraph 1: 121 words")
    assert found[1].startswith("k: block 1 (text), paragraph 2: 121 words")
    assert paragraphs("a b\nc\n\n- d\n- e f\n  g") == ["a b c", "d", "e f g"]


def test_issue_numbers_and_missing_inputs_are_reported():
    s = Section(
        "k",
        "K",
        "cmd",
        blocks=(Block("text", "Meets issue #3 and the targets of #12; &#12; is an entity."),),
        claims=(Claim("c", "t", "m", "confirmed", "see issue 4"),),
    )
    found = issue_references(s)
    assert [m.split(": ")[-1] for m in found] == ["'issue #3'", "'#12'", "'issue 4'"]
    assert missing_inputs(s) == ["k: no inputs recorded"]
    assert missing_inputs(Section("k", "K", "c", {"models/a.toml": "missing"})) == [
        "k: input models/a.toml recorded as missing"
    ]


def test_absolute_paths_are_found_and_not_confused():
    text = "m/s, N/m, kp/2, build/rcc/x.png, https://a.org/b/c, data:image/png;base64,/abc/def+/ghi/jk="
    assert absolute_paths(text) == []
    assert absolute_paths("see /work/main/build/x.log and C:\\Users\\me\\x") == [
        "/work/main/build/x.log",
        "C:\\Users\\me\\x",
    ]


def test_no_absolute_path_in_the_outputs(tmp_path, monkeypatch):
    """The report's files name nothing of this machine: the build directory is absolute here, a section
    names an input by absolute path and a stage log by its record; none of it reaches the outputs."""
    monkeypatch.chdir(tmp_path)
    inside = tmp_path / "models_local" / "x.toml"
    inside.parent.mkdir()
    inside.write_text("a = 1\n")
    _section(tmp_path, "flotor", summary="ok", inputs={str(inside): "abc"})
    logs = tmp_path / "build" / "logs"
    logs.mkdir()
    (logs / "flotor.log").write_text("x\n")
    record = {
        "name": "flotor",
        "command": "python x",
        "log": "build/logs/flotor.log",
        "exit_code": 0,
        "elapsed_s": 1.0,
        "counts": {"python_warnings": 1},
        "categories": {"UserWarning": 1},
        "examples": {},
    }
    (logs / "flotor.json").write_text(json.dumps(record))
    html_path, md_path = build_report(tmp_path / "build", tmp_path / "out")
    roots = [str(tmp_path), str(tmp_path.resolve()), os.path.expanduser("~")]
    for f in (html_path, md_path, tmp_path / "out" / "provenance.json"):
        assert absolute_paths(f.read_text(), roots) == [], f.name
    assert "models_local/x.toml" in html_path.read_text()
    assert check_html(html_path.read_text(), html_path.parent) == []  # the log link resolves
