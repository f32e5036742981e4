"""Render the HTML report in headless Chromium: check that every figure loaded and no section is empty.

``python -m workbench.report.render REPORT.html [SCREENSHOT.png]`` exits 0 when the page passes, 1 when a
figure failed to load or a section is empty, and 3 when no Chromium is installed (``make deps``).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path

__all__ = ["RenderCheck", "find_chromium", "render"]

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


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


class _Sections(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.ids: list[str] = []
        self.content: dict[str, int] = {}
        self._cur: str | None = None
        self._depth = 0

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "section":
            self._cur = dict(attrs).get("id") or f"section{len(self.ids)}"
            self.ids.append(self._cur)
            self.content[self._cur] = 0
            self._depth = 0
        elif self._cur is not None and tag in ("p", "table", "img", "figure"):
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


def render(
    html_path: str | Path, screenshot: str | Path | None = None, timeout: float = 120.0
) -> RenderCheck:
    """Load the page in headless Chromium and inspect the DOM after the load event.

    Raises ``FileNotFoundError`` if no browser is installed.
    """
    browser = find_chromium()
    if browser is None:
        raise FileNotFoundError("no Chromium found (tried " + ", ".join(BROWSERS) + "); run make deps")
    url = Path(html_path).resolve().as_uri()
    dom = _run(browser, ["--dump-dom", url], timeout)
    m = re.search(r'data-figures-loaded="(\d+)/(\d+)"', dom)
    loaded, total = (int(m.group(1)), int(m.group(2))) if m else (0, -1)
    parser = _Sections()
    parser.feed(dom)
    empty = tuple(i for i in parser.ids if parser.content[i] == 0)
    if screenshot is not None:
        Path(screenshot).parent.mkdir(parents=True, exist_ok=True)
        _run(browser, [f"--screenshot={Path(screenshot).resolve()}", "--window-size=1200,4000", url], timeout)
    return RenderCheck(loaded, total, empty, tuple(parser.ids))


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (see the module docstring)."""
    args = sys.argv[1:] if argv is None else argv
    if not args:
        sys.stderr.write("usage: python -m workbench.report.render REPORT.html [SCREENSHOT.png]\n")
        return 2
    try:
        check = render(args[0], args[1] if len(args) > 1 else None)
    except FileNotFoundError as exc:
        sys.stderr.write(f"report_render: {exc}\n")
        return 3
    sys.stdout.write(
        f"figures loaded {check.figures_loaded}/{check.figures_total}; "
        f"empty sections: {', '.join(check.empty_sections) or 'none'}\n"
    )
    return 0 if check.ok else 1


if __name__ == "__main__":
    sys.exit(main())
