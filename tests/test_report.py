"""The report: sections in the thesis's order, claims table, provenance, offline HTML that renders, and its
PDF (pages turned into images and checked for content)."""

import json
import shutil

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pytest

from workbench.report.assemble import THESIS_CLAIMS, build_report
from workbench.report.markdown import section_markdown
from workbench.report.render import find_chromium, pdf_info, pdf_pages_png
from workbench.report.section import Block, Claim, Section, read_section, write_section
from workbench.report.validate import parse_html


def make_section(tmp_path, key, with_claim=True):
    d = tmp_path / "build" / key
    d.mkdir(parents=True)
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1], [0, 1])
    fig.savefig(d / "f.png")
    plt.close(fig)
    claims = (
        (Claim(THESIS_CLAIMS[0][0], THESIS_CLAIMS[0][1], "4.2%", "confirmed", "within 15%"),)
        if with_claim
        else ()
    )
    return write_section(
        d,
        Section(
            key,
            key.title(),
            f"make {key}",
            {"models/x.toml": "abc"},
            (
                Block("text", "Some words."),
                Block("table", "t", ("a", "b"), ((1, 2.5),)),
                Block("figure", "a line", path="f.png"),
            ),
            claims,
        ),
    )


def test_sections_claims_and_provenance(tmp_path):
    make_section(tmp_path, "identification")
    make_section(tmp_path, "flotor", with_claim=False)
    html_path, md_path = build_report(tmp_path / "build", tmp_path / "out")
    text = html_path.read_text()
    # Thesis order: the flotor section comes before identification, whatever the file order.
    assert (
        text.index("id='summary'")
        < text.index("id='section-flotor'")
        < text.index("id='section-identification'")
        < text.index("id='claims'")
    )
    assert text.count("data:image/png;base64,") == 2  # figures embedded: readable offline
    assert "Missing: the &#x27;rcc&#x27; stage" in text or "Missing: the 'rcc' stage" in text
    md = md_path.read_text()
    assert (
        '| <a id="claim-1"></a>1 | Identification accuracy about 15% | within about 15% (Section 2.8, '
        "Chapter 7) | 4.2% | confirmed | within 15% | "
        "[Inertial parameter identification](#section-identification) |" in md
    )
    untested = [c for c in THESIS_CLAIMS if c[2] == "rcc"]
    assert md.count("the rcc stage has not produced a section") == len(untested)
    prov = json.loads((tmp_path / "out" / "provenance.json").read_text())
    assert "package casadi" in prov and any(k.startswith("model models/") for k in prov)


def test_one_markdown_renderer_for_studies_and_report(tmp_path):
    """The studies' summaries and the report's twin render blocks alike: captions in italics, floats to six
    digits, pipes escaped, figures linked with their caption, claims as one contiguous table."""
    sec = Section(
        "x",
        "A study",
        "python -m study out",
        blocks=(
            Block("text", "Para one.\n\nPara two."),
            Block("table", "cap", ("a", "|b|"), ((1, 2.0 / 3.0), ("|x|", "y"))),
            Block("figure", "a line", path="f.png"),
        ),
        claims=(Claim("c1", "t1", "m1", "confirmed"), Claim("c2", "|e| < 1", "m2", "refuted", "why")),
    )
    assert section_markdown(sec) == (
        "# A study\n\n"
        "Command: `python -m study out`\n\n"
        "Para one.\n\nPara two.\n\n"
        "*cap*\n\n| a | \\|b\\| |\n|---|---|\n| 1 | 0.666667 |\n| \\|x\\| | y |\n\n"
        "![a line](f.png)\n\n*a line*\n\n"
        "## Claims\n\n"
        "| claim | thesis | measured | verdict | reason |\n|---|---|---|---|---|\n"
        "| c1 | t1 | m1 | confirmed |  |\n| c2 | \\|e\\| < 1 | m2 | refuted | why |\n"
    )
    assert section_markdown(sec, heading="Other").startswith("# Other\n\nCommand:")
    make_section(tmp_path, "identification")
    _, md_path = build_report(tmp_path / "build", tmp_path / "out")
    md = md_path.read_text()
    assert "*t*\n\n| a | b |\n|---|---|\n| 1 | 2.5 |\n" in md
    assert "![a line](report_figures/identification_f.png)\n\n*a line*\n" in md
    assert (tmp_path / "out" / "report_figures" / "identification_f.png").is_file()
    claims = md[md.index("Claims of the thesis\n") :].split("\n\n", 1)[1].split("\n\n", 1)[0].splitlines()
    assert claims[0] == "| # | claim | thesis | workbench | verdict | reason | section |"
    assert len(claims) == 2 + len(THESIS_CLAIMS)  # header, rule, one row per claim: no blank lines between


def test_quick_builds_are_marked(tmp_path):
    make_section(tmp_path, "flotor")
    html_path, _ = build_report(tmp_path / "build", tmp_path / "out", quick=True)
    assert "QUICK build" in html_path.read_text()


def test_section_with_missing_figure_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="figure"):
        write_section(tmp_path, Section("x", "X", "cmd", blocks=(Block("figure", "c", path="none.png"),)))
    assert not (tmp_path / "section.json").exists()


def test_malformed_section_is_reported_not_dropped(tmp_path):
    make_section(tmp_path, "flotor")
    bad = tmp_path / "build" / "broken"
    bad.mkdir()
    (bad / "section.json").write_text("{not json")
    with pytest.raises(ValueError, match="malformed report section"):
        read_section(bad / "section.json")
    html_path, _ = build_report(tmp_path / "build", tmp_path / "out")
    assert "Unreadable sections" in html_path.read_text()


def test_two_sections_with_one_key_are_refused(tmp_path):
    """A stale copy of a stage's output under build/ must not silently replace the current one."""
    make_section(tmp_path, "flotor")
    stale = tmp_path / "build" / "old" / "flotor"
    stale.parent.mkdir()
    import shutil

    shutil.copytree(tmp_path / "build" / "flotor", stale)
    with pytest.raises(ValueError, match=r"'flotor' is written by both .*old"):
        build_report(tmp_path / "build", tmp_path / "out")


def _ink(png) -> float:
    """Share of a page image's pixels that are not near-white."""
    rgb = plt.imread(png)[..., :3]
    return float((rgb.min(axis=-1) < 0.9).mean())


@pytest.mark.skipif(find_chromium() is None, reason="headless Chromium not installed (make deps)")
def test_html_renders_in_headless_chromium(tmp_path, capsys):
    """One browser run: every figure loads, no section is empty, a screenshot and a PDF are written. The PDF's
    first two pages, turned into images by pdftoppm, carry text and figures (not blank, not an error page);
    the render command records the page count (pdfinfo) beside the PDF."""
    for key in ("flotor", "identification", "estimators"):
        make_section(tmp_path, key)
    html_path, _ = build_report(tmp_path / "build", tmp_path / "out")
    shot, pdf = tmp_path / "out" / "screenshot.png", tmp_path / "out" / "report.pdf"
    from workbench.report.render import main as render_main

    assert render_main([str(html_path), str(shot), "--pdf", str(pdf)]) == 0
    line = capsys.readouterr().out
    assert "figures loaded 3/3; empty sections: none" in line, line
    ids = set(parse_html(html_path.read_text()).ids)
    assert {"summary", "section-flotor", "section-identification", "claims", "provenance"} <= ids
    assert shot.stat().st_size > 10_000
    if shutil.which("pdftoppm") is None or shutil.which("pdfinfo") is None:
        pytest.skip("poppler-utils (pdftoppm, pdfinfo) not installed (make deps): PDF pages not checked")
    info = pdf_info(pdf)
    assert info.pages >= 2, info
    assert json.loads(pdf.with_name(pdf.name + ".json").read_text())["pages"] == info.pages
    pages = pdf_pages_png(pdf, tmp_path / "pages" / "page", first=1, last=2)
    assert len(pages) == 2, pages
    for png in pages:
        ink = _ink(png)
        # a page of report text inks a few per cent of its pixels; a blank page none, an all-black one all
        assert 0.005 < ink < 0.6, (png.name, ink)
