"""``make report``: the study as one self-contained HTML file and a Markdown twin.

The report reads the ``section.json`` that each stage wrote under ``build/`` (see
:mod:`workbench.report.section`) and the stage runner's records under ``build/logs/``
(:mod:`workbench.report.stage_runner`). It opens with a summary (the thesis's claims by verdict and each
section's key result, every line linked to its section and its rows of the claims table) and a note on how to
read the evidence, lays the sections out in the thesis's order, adds a "claims" table that sets every
quantitative claim of the thesis beside the workbench's measurement, and records provenance: package versions,
the git commit, a hash of every model file, each stage's time and warning counts, and the format checks of
:mod:`workbench.report.lint`. No absolute path of the build machine is written. Figures are embedded (base64
PNG), so the HTML reads offline. A stage whose section is missing is listed as missing, never silently
dropped.
"""

from __future__ import annotations

import argparse
import base64
import html
import importlib.metadata
import json
import logging
import os
import platform
import re
import subprocess
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from workbench.core.resources import describe_path, models_dir
from workbench.report.lint import PARAGRAPH_WORD_LIMIT, section_problems
from workbench.report.markdown import block_markdown, cell_text, inline_html, table_markdown, text_html
from workbench.report.section import Block, Claim, Section, input_hashes, read_section
from workbench.report.stage_log import KINDS, PathScrubber, StageRecord, read_record, summary_phrase

__all__ = [
    "SECTION_ORDER",
    "STAGE_LOGS",
    "THESIS_CLAIMS",
    "NumberedClaim",
    "build_report",
    "main",
    "numbered_claims",
    "stage_records",
]

log = logging.getLogger(__name__)

#: Where ``git`` is asked for the commit: the package's own directory (in a checkout, inside the repository).
PACKAGE_DIR = Path(__file__).resolve().parent

#: Section keys in the thesis's order, with the stage (Make target) that writes each.
SECTION_ORDER: tuple[tuple[str, str, str], ...] = (
    ("flotor", "simulate", "The simulated flotor (Chapters 1–2 set-up, Appendix D loop)"),
    ("identification", "identify", "Inertial parameter identification (Chapter 2)"),
    ("estimators", "estimators", "Force and torque estimators and corrected observers (Chapters 3 and 5)"),
    ("rcc", "rcc", "Remote centre of compliance control (Chapter 6)"),
    ("proofs", "verify", "Stability proofs (Chapter 4)"),
    ("atlas", "atlas", "The open 3-D question: stability atlas (Sections 4.3.2, 4.4)"),
    ("guarantee", "guarantee", "The real flotor's guarantee: the torque estimator in physical units"),
    ("codegen", "codegen", "Generated C for the 500 Hz loop (Appendix D)"),
    ("engine", "engine", "The verification engine on published problems"),
    ("bench", "bench-lite", "Speed"),
)

#: Every quantitative claim of the thesis, with where it is tested. A section's claim with the same text
#: replaces the placeholder; those left over are "not testable here" with the reason given.
THESIS_CLAIMS: tuple[tuple[str, str, str], ...] = (
    ("Identification accuracy about 15%", "within about 15% (Section 2.8, Chapter 7)", "identification"),
    ("Unfiltered positions shrink the estimates (Table 2.8)", "mass 0.604 -> 0.360 kg", "identification"),
    ("RLS repeatable to within 1% (forgetting factor 0.9999)", "within 1% (Section 2.5.4)", "identification"),
    ("Force estimator poles at -200 +- 100i", "s = -200 +- 100i (Section 3.5)", "estimators"),
    (
        "Orientation gains give the same poles (small-angle, J = 0.9 g m^2 I)",
        "same poles as the position case (Section 3.5)",
        "estimators",
    ),
    ("Largest measurable torque kp/2", "|J tau_env| < kp/2 (3.31)", "estimators"),
    (
        "Corrected observer tracks the true velocity under contact",
        "Figs 5.22, 5.24 (Sections 5.1, 5.2)",
        "estimators",
    ),
    ("Corrected observer gives lower noise than numerical differentiation", "Figs 5.22, 5.24", "estimators"),
    ("Force estimator globally exponentially stable (cross-term V2)", "Section 4.2, (4.38)-(4.41)", "proofs"),
    ("One-degree-of-freedom torque estimator converges (Theorem 2)", "Section 4.3.1", "proofs"),
    ("3-D torque estimator under constant torque", "open (Sections 4.3.2, 4.4)", "atlas"),
    ("Maximum stiffness 8000 N/m", "8000 N/m (Section 6.2)", "rcc"),
    ("Corrected observers allow about 2x higher gains", "factor of two (Section 6.2)", "rcc"),
    ("Rotator 40 times stiffer about x than y", "40x (Figs 6.28, 6.29)", "rcc"),
    ("RCC stable while the centre is within about 10 cm", "about 10 cm (Chapter 7)", "rcc"),
    ("Remote-centre image point moves twice as far as the origin", "about twice (Fig 6.26)", "rcc"),
    ("Control at 500 Hz within a 2 ms budget", "500 Hz, 2 ms (Appendix D)", "codegen"),
)


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("casadi", "cvxpy", "clarabel", "numpy", "scipy", "control", "matplotlib"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _git_commit() -> str:
    try:
        res = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=PACKAGE_DIR,
            capture_output=True,
            text=True,
            check=False,
            timeout=10,
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=PACKAGE_DIR,
            capture_output=True,
            text=True,
            check=False,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown (git unavailable)"
    if res.returncode != 0:
        return "unknown (not a git checkout)"
    return res.stdout.strip() + (" (with uncommitted changes)" if dirty.stdout.strip() else "")


def collect_sections(build_dir: Path) -> tuple[list[tuple[str, str, str, Section | None, Path]], list[str]]:
    """The sections under ``build_dir`` in report order (with their directories), and unreadable ones."""
    problems: list[str] = []
    found: dict[str, tuple[Section, Path]] = {}
    for path in sorted(build_dir.rglob("section.json")):
        if "quick" in path.relative_to(build_dir).parts[:-1]:
            continue  # a QUICK=1 build lives in build/quick and never mixes into the full report
        try:
            s = read_section(path)
        except ValueError as exc:
            problems.append(str(exc))
            continue
        if s.key in found:
            # two stage outputs claim one section: which is current cannot be told, so refuse to choose
            raise ValueError(
                f"report: section key {s.key!r} is written by both {found[s.key][1] / 'section.json'} and "
                f"{path}; remove the stale one (only build/quick is ignored)"
            )
        found[s.key] = (s, path.parent)
    ordered: list[tuple[str, str, str, Section | None, Path]] = []
    for key, stage, title in SECTION_ORDER:
        sec, where = found.pop(key, (None, build_dir))
        ordered.append((key, stage, title, sec, where))
    ordered += [(k, "?", s.title, s, where) for k, (s, where) in sorted(found.items())]
    return ordered, problems


def claims_table(sections: Iterable[Section | None]) -> list[Claim]:
    """The thesis's claims, each with the measurement of the section that tested it, or a reason."""
    measured: dict[str, Claim] = {}
    extra: list[Claim] = []
    known = {c[0] for c in THESIS_CLAIMS}
    present = set()
    for s in sections:
        if s is None:
            continue
        present.add(s.key)
        for c in s.claims:
            (measured.__setitem__(c.claim, c) if c.claim in known else extra.append(c))
    out = []
    for text, thesis, key in THESIS_CLAIMS:
        if text in measured:
            out.append(measured[text])
        else:
            why = (
                f"the {key} stage ran but did not measure it"
                if key in present
                else f"the {key} stage has not produced a section"
            )
            out.append(Claim(text, thesis, "—", "not testable here", why))
    return out + extra


#: The stage logs (names given to :mod:`workbench.report.stage_runner` in the Makefile) behind each
#: section; a section not listed has one log named by its key.
STAGE_LOGS: dict[str, tuple[str, ...]] = {"flotor": ("simulate", "flotor")}

#: Verdict groups of the summary, in order: (label, verdicts in the group).
VERDICT_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Confirmed", ("confirmed",)),
    ("Partly confirmed", ("partly confirmed",)),
    ("Refuted", ("refuted",)),
    ("Open (not testable here)", ("not testable here",)),
)

#: "How to read this": the kinds of evidence and the verdicts, in the report's words.
HOW_TO_READ: tuple[tuple[str, str], ...] = (
    (
        "Proved",
        "a certificate (sum-of-squares or LMI) that passed the engine's exact check, which recomputes its "
        "residuals and eigenvalue margins without the solver that found it. Nothing else is called proved.",
    ),
    (
        "Numerical evidence",
        "a floating-point computation: an optimiser's result, eigenvalues, a fit, a sweep over a grid. It "
        "rests on tolerances and on the solvers' reported status; a solve the solver itself flagged as "
        "possibly inaccurate is counted in its section's build note.",
    ),
    (
        "Simulation evidence",
        "what simulated runs of the model showed, for the cases and durations that were run; it says "
        "nothing about cases that were not.",
    ),
    (
        "Verdicts",
        "confirmed: the measurement meets the thesis's statement within the tolerance its section names; "
        "partly confirmed: some of it does; refuted: it does not; not testable here: the workbench cannot "
        "measure it, and the reason column says why.",
    ),
)


@dataclass(frozen=True)
class NumberedClaim:
    """A row of the claims table: its number (anchor ``claim-<n>``), the section that owns it, the claim."""

    n: int
    key: str
    claim: Claim


def numbered_claims(sections: Iterable[Section | None]) -> list[NumberedClaim]:
    """The claims table with row numbers and owning sections: the thesis's claims in :data:`THESIS_CLAIMS`
    order (measured by whichever section tested them, else the planned one), then the sections' others."""
    present = [s for s in sections if s is not None]
    where: dict[str, str] = {}
    for s in present:
        for c in s.claims:
            where.setdefault(c.claim, s.key)
    planned = {text: key for text, _, key in THESIS_CLAIMS}
    return [
        NumberedClaim(i, where.get(c.claim, planned.get(c.claim, "?")), c)
        for i, c in enumerate(claims_table(present), 1)
    ]


def _relative(name: str) -> str:
    """An input path as the repository names it (``models/...``), or relative to the working directory when it
    lies inside it, so clones and installed copies report alike."""
    described = describe_path(name)
    if described != name:
        return described
    try:
        return str(Path(name).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return name


def _img(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode()


def _esc(x: object) -> str:
    return html.escape(str(x), quote=True)


def _html_block(b: Block, base: Path) -> str:
    if b.kind == "text":
        return text_html(b.text)
    if b.kind == "table":
        head = "".join(f"<th>{_esc(c)}</th>" for c in b.columns)
        body = "".join(
            "<tr>" + "".join(f"<td>{_esc(cell_text(x))}</td>" for x in r) + "</tr>" for r in b.rows
        )
        cap = f"<caption>{inline_html(b.text)}</caption>" if b.text else ""
        return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
    src = _img(base / b.path)
    return (
        f'<figure><img class="figure" alt="{_esc(b.text)}" src="{src}">'
        f"<figcaption>{inline_html(b.text)}</figcaption></figure>"
    )


def _md_block(b: Block, base: Path, fig_dir: Path, key: str) -> str:
    """A block of section ``key`` as Markdown; a figure is copied into ``fig_dir`` and linked there."""
    if b.kind != "figure":
        return block_markdown(b)
    target = fig_dir / f"{key}_{Path(b.path).name}"
    target.write_bytes((base / b.path).read_bytes())
    return block_markdown(b, figure_href=f"{fig_dir.name}/{target.name}")


CSS = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;line-height:1.45}
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}td,th{border:1px solid #bbb;padding:3px 7px}
th{background:#eee}caption{text-align:left;font-style:italic;padding:4px 0}
img.figure{max-width:100%;border:1px solid #ddd}figcaption{font-size:0.9em;color:#444}
.missing,.defect{color:#a00}.quick{background:#fff3cd;padding:0.5em;border:1px solid #e0c060}
.meta{font-size:0.85em;color:#555}.v-confirmed{color:#060}.v-refuted{color:#a00}.v-partly{color:#850}
.key-result{border-left:4px solid #468;padding:0.2em 0.8em;background:#f4f7fb;margin:0.5em 0 1em}
.key-result p{margin:0.3em 0}.build-note{color:#850}.findings li{margin:0.25em 0}
ul.inputs{margin:0.2em 0;columns:2}code{font-size:0.92em}
@page{size:A4;margin:14mm}
@media print{body{max-width:none;margin:0;font-size:10pt}figure,tr,.key-result{break-inside:avoid}
h2,h3{break-after:avoid}table{font-size:8pt}td,th{overflow-wrap:anywhere}ul.inputs{columns:1}}
"""

# Marks the page once every figure has loaded, so a headless browser can check it (tests/test_report.py).
CHECK_SCRIPT = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.querySelectorAll('img.figure'));
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute('data-figures-loaded', ok + '/' + imgs.length);
});
</script>"""


def stage_records(build_dir: Path) -> dict[str, StageRecord]:
    """The stage runner's records under ``build_dir/logs`` by stage name."""
    out: dict[str, StageRecord] = {}
    logs = build_dir / "logs"
    if logs.is_dir():
        for path in sorted(logs.glob("*.json")):
            rec = read_record(path)
            if rec is not None:
                out[rec.name] = rec
    return out


def _short(title: str) -> str:
    """A section title without its parenthesised chapter reference, for links."""
    return title.split(" (")[0].split(":")[0].strip()


def _md_link_text(text: str) -> str:
    """Text for the label of a Markdown link: brackets and emphasis marks escaped."""
    return "".join("\\" + ch if ch in "[]*_`" else ch for ch in text)


def _first_line(summary: str) -> str:
    lines = [x.strip() for x in summary.strip().splitlines() if x.strip()]
    return lines[0] if lines else ""


@dataclass(frozen=True)
class _Note:
    """A section's build note: stage logs with their counts, as HTML and Markdown, and its totals."""

    html: str
    md: str
    counts: dict[str, int]
    serious: bool  # an inaccurate solve, a solver failure or a failed last run


def _build_note(key: str, records: dict[str, StageRecord], log_dir: Path, out_dir: Path) -> _Note:
    names = STAGE_LOGS.get(key, (key,))
    html_parts: list[str] = []
    md_parts: list[str] = []
    totals: dict[str, int] = {}
    serious = False
    for name in names:
        rec = records.get(name)
        if rec is None:
            html_parts.append(f"stage <code>{_esc(name)}</code>: no build log (not run through make)")
            md_parts.append(f"stage `{name}`: no build log (not run through make)")
            continue
        for k, v in rec.counts.items():
            totals[k] = totals.get(k, 0) + v
        href = os.path.relpath(log_dir / f"{name}.log", out_dir)
        # the categories of Python warnings (the other kinds are their own category)
        cats = ", ".join(f"{c} {n}" for c, n in rec.categories.items() if c.endswith("Warning"))
        phrase = summary_phrase(rec.counts) or "no warnings"
        if cats:
            phrase += f" ({cats})"
        if rec.exit_code != 0:
            phrase += f"; its last run FAILED (exit {rec.exit_code}), so this section is from an earlier run"
            serious = True
        if rec.counts.get("inaccurate_solves", 0) or rec.counts.get("solver_failures", 0):
            serious = True
        html_parts.append(
            f"stage <code>{_esc(name)}</code>, {rec.elapsed_s:.1f} s: {_esc(phrase)} "
            f"(log <a href='{_esc(href)}'>{_esc(rec.log)}</a>)"
        )
        md_parts.append(f"stage `{name}`, {rec.elapsed_s:.1f} s: {phrase} (log [{rec.log}]({href}))")
    return _Note("; ".join(html_parts), "; ".join(md_parts), totals, serious)


def build_report(
    build_dir: str | Path, out_dir: str | Path, quick: bool = False, command: str = "make report"
) -> tuple[Path, Path]:
    """Render ``report.html`` and ``report.md`` into ``out_dir`` from the sections under ``build_dir``.

    Layout: title; summary (the claims by verdict and each section's key result, every line linking to its
    section and claims rows) with "how to read this"; contents; the sections, each opening with its key result
    and ending with its command, inputs and build note; the claims table (rows ``claim-<n>``); provenance
    (versions, model hashes, stage times and warning counts, format checks of the sections).
    """
    build_dir, out_dir = Path(build_dir), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ordered, problems = collect_sections(build_dir)
    present = [entry[3] for entry in ordered]
    claims = numbered_claims(present)
    by_key: dict[str, list[NumberedClaim]] = {}
    for nc in claims:
        by_key.setdefault(nc.key, []).append(nc)
    titles = {key: title for key, _stage, title, _s, _d in ordered}
    # the report's own record is of its previous run: not a fact about this one
    records = {k: v for k, v in stage_records(build_dir).items() if k != "report"}
    notes = {key: _build_note(key, records, build_dir / "logs", out_dir) for key, *_ in ordered}
    versions = _versions()
    commit = _git_commit()
    models = input_hashes(sorted(models_dir().rglob("*.toml")))
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    any_quick = quick or any(s is not None and s.quick for s in present)
    checks = [m for s in present if s is not None for m in section_problems(s)]
    checks += [
        f"{s.key}: no key result (summary) recorded" for s in present if s is not None and not s.summary
    ]
    totals: dict[str, int] = {}
    for note in notes.values():
        for k, v in note.counts.items():
            totals[k] = totals.get(k, 0) + v

    def sec_link(key: str) -> tuple[str, str]:
        label = _short(titles.get(key, key))
        return f"<a href='#section-{key}'>{_esc(label)}</a>", f"[{label}](#section-{key})"

    h: list[str] = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<title>maglev-workbench report</title>",
        f"<style>{CSS}</style></head><body>",
        "<h1>maglev-workbench: the 1993 UBC Maglev wrist study, rebuilt</h1>",
        "<p>Thesis: P. J. Hacksel, <em>Observer based velocity and environment force estimation for "
        "rigid body control</em>, UBC MASc thesis, 1993. Every section names the command and inputs that "
        "produced it.</p>",
    ]
    md: list[str] = [
        "# maglev-workbench: the 1993 UBC Maglev wrist study, rebuilt\n",
        "Thesis: P. J. Hacksel, *Observer based velocity and environment force estimation for rigid "
        "body control*, UBC MASc thesis, 1993. Every section names the command and inputs that produced "
        "it.\n",
    ]
    if any_quick:
        quick_msg = (
            "QUICK build: coarse grids and short runs (make report QUICK=1); figures are indicative only."
        )
        h.append(f"<p class='quick'><strong>{quick_msg}</strong></p>")
        md.append(f"> **{quick_msg}**\n")

    # ---- summary: the claims by verdict, then each section's key result ("new"), then how to read ----
    h.append("<section id='summary'><h2>Summary</h2><ul class='findings'>")
    md.append('## <a id="summary"></a>Summary\n')
    md_lines: list[str] = []
    for label, verdicts in VERDICT_GROUPS:
        group = [nc for nc in claims if nc.claim.verdict in verdicts]
        parts_h: list[str] = []
        parts_m: list[str] = []
        for key in dict.fromkeys(nc.key for nc in group):  # by section, in report order
            mine = [nc for nc in group if nc.key == key]
            parts_h.append(
                f"<a href='#section-{key}'>{_esc(key)}</a>: "
                + ", ".join(f"<a href='#claim-{nc.n}'>{_esc(nc.claim.claim)}</a>" for nc in mine)
            )
            parts_m.append(
                f"[{key}](#section-{key}): "
                + ", ".join(f"[{_md_link_text(nc.claim.claim)}](#claim-{nc.n})" for nc in mine)
            )
        h.append(f"<li><strong>{label} ({len(group)}):</strong> {'; '.join(parts_h) or 'none'}</li>")
        md_lines.append(f"- **{label} ({len(group)}):** {'; '.join(parts_m) or 'none'}")
    for key, _stage, _title, s, _d in ordered:
        if s is None or not s.summary:
            continue
        rows = by_key.get(key, [])
        ref_h = ref_m = ""
        if rows:
            span = f"{rows[0].n}" if len(rows) == 1 else f"{rows[0].n}-{rows[-1].n}"
            word = "claim" if len(rows) == 1 else "claims"
            ref_h = f" (<a href='#claim-{rows[0].n}'>{word} {span}</a>)"
            ref_m = f" ([{word} {span}](#claim-{rows[0].n}))"
        line = _first_line(s.summary)
        new_h = f"<strong>New, <a href='#section-{key}'>{_esc(key)}</a>:</strong>"
        h.append(f"<li>{new_h} {inline_html(line)}{ref_h}</li>")
        md_lines.append(f"- **New, [{key}](#section-{key}):** {line}{ref_m}")
    missing = [key for key, _st, _t, s, _d in ordered if s is None]
    wanted = [n for key, _st, _t, s, _d in ordered if s is not None for n in STAGE_LOGS.get(key, (key,))]
    unlogged = [n for n in wanted if n not in records]
    build_phrase = (summary_phrase(totals) or "no warnings") + " over all stages"
    if unlogged and len(unlogged) == len(wanted):
        build_phrase = "no stage logs (the stages were not run through make)"
    elif unlogged:
        build_phrase += f" with a log (none for {', '.join(unlogged)})"
    build_line = f"Build: {len(present) - len(missing)} of {len(ordered)} sections present; {build_phrase}"
    build_line += " (per stage: each section's build line and the provenance)."
    if missing:
        build_line += " Missing: " + ", ".join(missing) + "."
    h.append(f"<li><strong>Build:</strong> {_esc(build_line.removeprefix('Build: '))}</li></ul>")
    md_lines.append(f"- **Build:** {build_line.removeprefix('Build: ')}")
    md.append("\n".join(md_lines) + "\n")
    h.append("<h3 id='how-to-read'>How to read this</h3><ul>")
    md.append('### <a id="how-to-read"></a>How to read this\n')
    h.extend(f"<li><strong>{_esc(a)}</strong>: {_esc(b)}</li>" for a, b in HOW_TO_READ)
    md.append("\n".join(f"- **{a}**: {b}" for a, b in HOW_TO_READ) + "\n")
    h.append("</ul></section>")

    h.append("<h2 id='contents'>Contents</h2><ol>")
    h.append("<li><a href='#summary'>Summary</a></li>")
    for key, _stage, title, _s, _d in ordered:
        h.append(f"<li><a href='#section-{key}'>{_esc(title)}</a></li>")
    h.append(
        "<li><a href='#claims'>Claims of the thesis</a></li><li><a href='#provenance'>Provenance</a></li>"
    )
    h.append("</ol>")
    fig_dir = out_dir / "report_figures"
    fig_dir.mkdir(exist_ok=True)

    for key, stage, title, s, base in ordered:
        h.append(f"<section id='section-{key}'><h2>{_esc(title)}</h2>")
        md.append(f'## <a id="section-{key}"></a>{title}\n')
        if s is None:
            msg = f"Missing: the '{stage}' stage has not produced this section (run make {stage})."
            h.append(f"<p class='missing'>{_esc(msg)}</p></section>")
            md.append(f"*{msg}*\n")
            continue
        if s.summary:
            h.append(f"<div class='key-result'>{text_html(s.summary)}</div>")
            md.append(
                "\n".join(f"> {x}" if x.strip() else ">" for x in s.summary.strip().splitlines()) + "\n"
            )
        else:
            h.append("<p class='defect'>No key result recorded for this section.</p>")
            md.append("*No key result recorded for this section.*\n")
        note = notes[key]
        if note.serious:
            h.append(f"<p class='build-note'>Build note: {note.html}.</p>")
            md.append(f"*Build note: {note.md}.*\n")
        rows = by_key.get(key, [])
        if rows:
            h.append(
                "<p class='meta'>Claims tested here: "
                + "; ".join(
                    f"<a href='#claim-{nc.n}'>{nc.n}. {_esc(nc.claim.claim)}</a>: {_esc(nc.claim.verdict)}"
                    for nc in rows
                )
                + ".</p>"
            )
            md.append(
                "Claims tested here: "
                + "; ".join(
                    f"[{nc.n}. {_md_link_text(nc.claim.claim)}](#claim-{nc.n}): {nc.claim.verdict}"
                    for nc in rows
                )
                + ".\n"
            )
        for b in s.blocks:
            h.append(_html_block(b, base))
            md.append(_md_block(b, base, fig_dir, key))
        quick_note = " QUICK settings." if s.quick else ""
        h.append(f"<div class='meta'><p>Produced by <code>{_esc(s.command)}</code>.{quick_note} Inputs:</p>")
        md.append(f"*Produced by* `{s.command}`.{quick_note} *Inputs:*\n")
        if s.inputs:
            h.append("<ul class='inputs'>")
            h.extend(f"<li><code>{_esc(_relative(k))}</code> {_esc(v)}</li>" for k, v in s.inputs.items())
            h.append("</ul>")
            md.append("\n".join(f"- `{_relative(k)}` {v}" for k, v in s.inputs.items()) + "\n")
        else:
            h.append("<p class='defect'>no inputs recorded</p>")
            md.append("*no inputs recorded*\n")
        if not note.serious:
            h.append(f"<p>Build: {note.html}.</p>")
            md.append(f"*Build:* {note.md}.\n")
        h.append("</div></section>")

    h.append(
        "<section id='claims'><h2>Claims of the thesis</h2><table><thead><tr><th>#</th><th>claim</th>"
        "<th>thesis</th><th>workbench</th><th>verdict</th><th>reason</th><th>section</th></tr></thead><tbody>"
    )
    md.append('## <a id="claims"></a>Claims of the thesis\n')
    md.append(
        table_markdown(
            ("#", "claim", "thesis", "workbench", "verdict", "reason", "section"),
            (
                (
                    f'<a id="claim-{nc.n}"></a>{nc.n}',
                    nc.claim.claim,
                    nc.claim.thesis,
                    nc.claim.measured,
                    nc.claim.verdict,
                    nc.claim.reason,
                    sec_link(nc.key)[1],
                )
                for nc in claims
            ),
        )
    )
    for nc in claims:
        c = nc.claim
        cls = "v-" + c.verdict.split()[0]
        h.append(
            f"<tr id='claim-{nc.n}'><td>{nc.n}</td><td>{_esc(c.claim)}</td><td>{_esc(c.thesis)}</td>"
            f"<td>{_esc(c.measured)}</td><td class='{cls}'>{_esc(c.verdict)}</td><td>{_esc(c.reason)}</td>"
            f"<td>{sec_link(nc.key)[0]}</td></tr>"
        )
    h.append("</tbody></table></section>")

    h.append("<section id='provenance'><h2>Provenance</h2>")
    prov_rows = [("built", stamp), ("command", command), ("git commit", commit)]
    prov_rows += [(f"package {k}", v) for k, v in versions.items()]
    prov_rows += [(f"model {k}", v) for k, v in models.items()]
    prov_rows += [("build warnings (all stages)", build_phrase)]
    h.append("<table><thead><tr><th>item</th><th>value</th></tr></thead><tbody>")
    h.extend(f"<tr><td>{_esc(a)}</td><td>{_esc(b)}</td></tr>" for a, b in prov_rows)
    h.append("</tbody></table>")
    md.append('## <a id="provenance"></a>Provenance\n\n' + table_markdown(("item", "value"), prov_rows))
    stage_rows = [
        (
            r.name,
            f"{r.elapsed_s:.1f}",
            r.exit_code,
            *(r.counts.get(k, 0) for k in KINDS),
            r.log,
        )
        for r in records.values()
    ]
    stage_cols = ("stage", "elapsed (s)", "exit code", *(many for _one, many in KINDS.values()), "log")
    if stage_rows:
        h.append(
            _html_block(
                Block("table", "Stages of this build, from their logs", stage_cols, tuple(stage_rows)),
                out_dir,
            )
        )
        md.append(table_markdown(stage_cols, stage_rows, "Stages of this build, from their logs"))
    h.append("<h3 id='format-checks'>Format checks of the sections</h3>")
    md.append("### Format checks of the sections\n")
    clean = (
        "None: every section has its key result and inputs; no paragraph is over "
        f"{PARAGRAPH_WORD_LIMIT} words."
    )
    if checks:
        h.append("<ul>" + "".join(f"<li class='defect'>{_esc(m)}</li>" for m in checks) + "</ul>")
        md.append("\n".join(f"- {m}" for m in checks) + "\n")
    else:
        h.append(f"<p>{clean}</p>")
        md.append(clean + "\n")
    if problems:
        h.append("<p class='missing'>Unreadable sections: " + _esc("; ".join(problems)) + "</p>")
        md.append("\nUnreadable sections: " + "; ".join(problems) + "\n")
    h.append("</section>" + CHECK_SCRIPT + "</body></html>")

    scrub = PathScrubber()
    html_path, md_path = out_dir / "report.html", out_dir / "report.md"
    for path, text, scrubber in (
        (html_path, "\n".join(h), scrub.for_html()),
        (md_path, "\n".join(md), scrub),
    ):
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(_scrub_outside_data(text, scrubber))
        os.replace(tmp, path)
    prov = dict(prov_rows)
    prov["format checks"] = "; ".join(checks) or "none"
    (out_dir / "provenance.json").write_text(scrub(json.dumps(prov, indent=1)))
    return html_path, md_path


_DATA_URI = re.compile(r"data:[\w/+.-]+;base64,[A-Za-z0-9+/=]+")


def _scrub_outside_data(text: str, scrub: PathScrubber) -> str:
    """``scrub`` applied to everything but embedded ``data:`` URIs (which must stay byte-exact)."""
    out, pos = [], 0
    for m in _DATA_URI.finditer(text):
        out += [scrub(text[pos : m.start()]), m.group(0)]
        pos = m.end()
    out.append(scrub(text[pos:]))
    return "".join(out)


def main(argv: list[str] | None = None) -> int:
    """``python -m workbench.report BUILD_DIR OUT_DIR [--quick]``."""
    p = argparse.ArgumentParser(prog="python -m workbench.report", description=__doc__.splitlines()[0])
    p.add_argument("build_dir")
    p.add_argument("out_dir")
    p.add_argument("--quick", action="store_true")
    a = p.parse_args(argv)
    html_path, md_path = build_report(
        a.build_dir, a.out_dir, quick=a.quick, command="make report" + (" QUICK=1" if a.quick else "")
    )
    sys.stdout.write(f"{html_path}\n{md_path}\n")
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    sys.exit(main())
