"""Render the HTML report in headless Chromium: check that every figure loaded and no section is empty, take a
screenshot, print it to PDF (no header or footer) and count the PDF's pages (poppler's ``pdfinfo``).

``python -m workbench.report.render REPORT.html [SCREENSHOT.png] [--pdf REPORT.pdf] [--if-available]``
prints one line (the stage runner's format) and exits 0 when the page passes, 1 when a figure failed to load,
a section is empty or the PDF could not be made, and 3 when no Chromium is installed (``make deps``). With
``--if-available`` a machine without Chromium gets one line, ``report: no Chromium found; PDF and screenshot
skipped``, and exit 0, so ``make report`` needs no ignored error. Beside the PDF, ``<name>.pdf.json`` records
its page count and size.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path

__all__ = [
    "PdfInfo",
    "RenderCheck",
    "find_chromium",
    "pdf_info",
    "pdf_pages_png",
    "print_pdf",
    "render",
]

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
SKIP_LINE = "report: no Chromium found; PDF and screenshot skipped"


def find_chromium() -> str | None:
    """Path of a Chromium-family browser, or None."""
    for b in BROWSERS:
        path = shutil.which(b)
        if path:
            return path
    return None


@dataclass(frozen=True)
class RenderCheck:
    """What the browser saw: figures loaded out of total, and sections with no content."""

    figures_loaded: int
    figures_total: int
    empty_sections: tuple[str, ...]
    section_ids: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """Every figure loaded and every section has content."""
        return self.figures_loaded == self.figures_total and not self.empty_sections


@dataclass(frozen=True)
class PdfInfo:
    """A PDF's page count and size (from ``pdfinfo``)."""

    pages: int
    page_size: str
    bytes: int


class _Sections(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.ids: list[str] = []
        self.content: dict[str, int] = {}
        self._cur: str | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "section":
            self._cur = dict(attrs).get("id") or f"section{len(self.ids)}"
            self.ids.append(self._cur)
            self.content[self._cur] = 0
        elif self._cur is not None and tag in ("p", "table", "img", "figure", "ul", "ol"):
            self.content[self._cur] += 1

    def handle_endtag(self, tag: str) -> None:
        if tag == "section":
            self._cur = None


def _run(browser: str, args: list[str], timeout: float) -> str:
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            browser,
            "--headless=new",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-dev-shm-usage",
            f"--user-data-dir={profile}",
            "--virtual-time-budget=10000",
            *args,
        ]
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
        if res.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({res.returncode}): {res.stderr[-2000:]}")
        return res.stdout


def _browser() -> str:
    browser = find_chromium()
    if browser is None:
        raise FileNotFoundError("no Chromium found (tried " + ", ".join(BROWSERS) + "); run make deps")
    return browser


def render(
    html_path: str | Path,
    screenshot: str | Path | None = None,
    timeout: float = 120.0,
    pdf: str | Path | None = None,
) -> RenderCheck:
    """Load the page in headless Chromium and inspect the DOM after the load event; optionally take a
    screenshot and print the page to ``pdf`` (no header or footer), in the same browser run when the browser
    can (one launch costs seconds), else in runs of their own.

    Raises ``FileNotFoundError`` if no browser is installed, ``RuntimeError`` if a requested file was not
    written.
    """
    browser = _browser()
    url = Path(html_path).resolve().as_uri()
    extra: list[str] = []
    shot = None if screenshot is None else Path(screenshot).resolve()
    pdf_path = None if pdf is None else Path(pdf).resolve()
    for target in (shot, pdf_path):
        if target is not None:
            target.parent.mkdir(parents=True, exist_ok=True)
            target.unlink(missing_ok=True)
    if shot is not None:
        extra += [f"--screenshot={shot}", "--window-size=1200,4000"]
    if pdf_path is not None:
        extra += [f"--print-to-pdf={pdf_path}", "--no-pdf-header-footer"]
    dom = _run(browser, ["--dump-dom", *extra, url], timeout)
    if shot is not None and not shot.is_file():
        _run(browser, [f"--screenshot={shot}", "--window-size=1200,4000", url], timeout)
    if pdf_path is not None and not _is_pdf(pdf_path):
        print_pdf(html_path, pdf_path, timeout)
    if shot is not None and not shot.is_file():
        raise RuntimeError(f"Chromium wrote no screenshot to {shot}")
    m = re.search(r'data-figures-loaded="(\d+)/(\d+)"', dom)
    loaded, total = (int(m.group(1)), int(m.group(2))) if m else (0, -1)
    parser = _Sections()
    parser.feed(dom)
    empty = tuple(i for i in parser.ids if parser.content[i] == 0)
    return RenderCheck(loaded, total, empty, tuple(parser.ids))


def _is_pdf(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[:5] == b"%PDF-"


def pdf_info(pdf: str | Path) -> PdfInfo:
    """Page count and page size of a PDF from poppler's ``pdfinfo``.

    Raises ``FileNotFoundError`` when ``pdfinfo`` is not installed (``make deps``), ``RuntimeError`` when it
    cannot read the file.
    """
    tool = shutil.which("pdfinfo")
    if tool is None:
        raise FileNotFoundError("pdfinfo not found (poppler-utils; run make deps)")
    res = subprocess.run([tool, str(pdf)], capture_output=True, text=True, check=False, timeout=60)
    if res.returncode != 0:
        raise RuntimeError(f"pdfinfo {pdf}: {res.stderr.strip()}")
    fields = dict(
        (k.strip(), v.strip()) for k, _, v in (line.partition(":") for line in res.stdout.splitlines())
    )
    return PdfInfo(int(fields["Pages"]), fields.get("Page size", "?"), Path(pdf).stat().st_size)


def print_pdf(html_path: str | Path, pdf: str | Path, timeout: float = 180.0) -> Path:
    """Print the page to ``pdf`` with headless Chromium (no header or footer); returns the path.

    Raises ``FileNotFoundError`` if no browser is installed, ``RuntimeError`` if it wrote no PDF.
    """
    browser = _browser()
    pdf = Path(pdf).resolve()
    pdf.parent.mkdir(parents=True, exist_ok=True)
    pdf.unlink(missing_ok=True)
    url = Path(html_path).resolve().as_uri()
    _run(browser, [f"--print-to-pdf={pdf}", "--no-pdf-header-footer", url], timeout)
    if not _is_pdf(pdf):
        raise RuntimeError(f"Chromium wrote no PDF to {pdf}")
    return pdf


def pdf_pages_png(
    pdf: str | Path, out_prefix: str | Path, first: int = 1, last: int = 2, dpi: int = 60
) -> list[Path]:
    """Pages ``first``..``last`` of a PDF as PNG files ``<out_prefix>-<n>.png`` (poppler's ``pdftoppm``).

    Raises ``FileNotFoundError`` when ``pdftoppm`` is not installed.
    """
    tool = shutil.which("pdftoppm")
    if tool is None:
        raise FileNotFoundError("pdftoppm not found (poppler-utils; run make deps)")
    prefix = Path(out_prefix)
    prefix.parent.mkdir(parents=True, exist_ok=True)
    cmd = [tool, "-png", "-r", str(dpi), "-f", str(first), "-l", str(last), str(pdf), str(prefix)]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=120)
    if res.returncode != 0:
        raise RuntimeError(f"pdftoppm {pdf}: {res.stderr.strip()}")
    return sorted(prefix.parent.glob(prefix.name + "-*.png"))


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(
        prog="python -m workbench.report.render", description=__doc__.splitlines()[0]
    )
    ap.add_argument("html")
    ap.add_argument("screenshot", nargs="?", default=None)
    ap.add_argument("--pdf", default=None, help="print the page to this PDF file")
    ap.add_argument("--if-available", action="store_true", help="without Chromium: one skip line, exit 0")
    a = ap.parse_args(argv)
    start = time.monotonic()
    if find_chromium() is None:
        if a.if_available:
            sys.stdout.write(SKIP_LINE + "\n")
            return 0
        sys.stderr.write(
            "report_render: no Chromium found (tried " + ", ".join(BROWSERS) + "); run make deps\n"
        )
        return 3
    try:
        check = render(a.html, a.screenshot, pdf=a.pdf)
        pages = ""
        if a.pdf:
            pdf = Path(a.pdf)
            try:
                info = pdf_info(pdf)
                pages = f", PDF {info.pages} pages"
                side = {"pages": info.pages, "page_size": info.page_size, "bytes": info.bytes}
            except FileNotFoundError:
                pages, side = ", PDF written (no pdfinfo to count its pages)", {"bytes": pdf.stat().st_size}
            pdf.with_name(pdf.name + ".json").write_text(json.dumps(side, indent=1))
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        sys.stdout.write(f"  render: FAILED: {exc}\n")
        return 1
    elapsed = time.monotonic() - start
    empty = ", ".join(check.empty_sections) or "none"
    name = "render"
    sys.stdout.write(
        f"  {name} {'.' * (18 - len(name))} {elapsed:6.1f} s  (figures loaded {check.figures_loaded}/"
        f"{check.figures_total}; empty sections: {empty}{pages})\n"
    )
    return 0 if check.ok else 1


if __name__ == "__main__":
    sys.exit(main())
