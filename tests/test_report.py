"""The report: sections in the thesis's order, claims table, provenance, offline HTML that renders."""

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pytest

from workbench.report.assemble import THESIS_CLAIMS, build_report
from workbench.report.markdown import section_markdown
from workbench.report.render import find_chromium, render
from workbench.report.section import Block, Claim, Section, read_section, write_section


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
    assert text.index("id='flotor'") < text.index("id='identification'") < text.index("id='claims'")
    assert text.count("data:image/png;base64,") == 2  # figures embedded: readable offline
    assert "Missing: the &#x27;rcc&#x27; stage" in text or "Missing: the 'rcc' stage" in text
    md = md_path.read_text()
    assert (
        "| Identification accuracy about 15% | within about 15% (Section 2.8, Chapter 7) | 4.2% | confirmed"
        in md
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
    claims = md[md.index("## Claims of the thesis") :].split("\n\n", 1)[1].split("\n\n", 1)[0].splitlines()
    assert claims[0] == "| claim | thesis | workbench | verdict | reason |"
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


@pytest.mark.skipif(find_chromium() is None, reason="headless Chromium not installed (make deps)")
def test_html_renders_in_headless_chromium(tmp_path):
    make_section(tmp_path, "flotor")
    make_section(tmp_path, "identification")
    html_path, _ = build_report(tmp_path / "build", tmp_path / "out")
    shot = tmp_path / "out" / "screenshot.png"
    check = render(html_path, shot)
    assert check.figures_total == 2 and check.figures_loaded == 2
    assert not check.empty_sections, check.empty_sections
    assert {"flotor", "identification", "claims", "provenance"} <= set(check.section_ids)
    assert shot.stat().st_size > 10_000
