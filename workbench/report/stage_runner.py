"""Run one build stage quietly: its output into a log, one line on the console, warnings counted.

``python -m workbench.report.stage_runner NAME LOG -- CMD...`` runs ``CMD`` with standard output and error
into ``LOG`` (absolute paths of this machine replaced by ``.``, ``<venv>``, ``~`` ...), then prints one line::

      atlas .............. 74.2 s  (3 warnings, 1 inaccurate solve: see build/logs/atlas.log)

While the stage runs, and only when standard output is a terminal, a single updating line shows the elapsed
time and a bar: the stage's own progress when it prints a tqdm bar, else the share of the previous run's
time. Under ``make -j`` the runners take turns at that line (a lock file beside the logs), so bars never
interleave. On failure the last :data:`TAIL_LINES` lines of the log are printed and the runner exits with
the stage's code.

Beside ``LOG`` (same name, ``.json``) it writes what the report states per section: exit code, elapsed
seconds, and the counts of Python warnings (by category), logged warnings, inaccurate solves ("Solution may
be inaccurate") and solver failures, with a few examples of each. Python warnings are shown every time
(``PYTHONWARNINGS=always`` unless set), so the counts are counts; repeats beyond :data:`REPEATS_LOGGED` of one
message are counted but not written again.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO

from workbench.report.stage_log import (
    PY_WARNING,
    LogCounts,
    PathScrubber,
    StageRecord,
    classify,
    read_record,
    summary_phrase,
)

__all__ = ["main", "run_stage"]

#: Lines of the log shown when a stage fails.
TAIL_LINES = 20
#: How often one identical message is written to the log before further repeats are only counted.
REPEATS_LOGGED = 20
#: Width of the stage-name column of the one-line report (dots fill it).
NAME_WIDTH = 18
#: Seconds between redraws of the progress line.
TICK_S = 0.5

#: A line that starts with a tqdm bar not ended by a newline, and goes on with a message.
_BAR_PREFIX = re.compile(r"^.*?\d+/\d+ \[[^\]]*\](?P<rest>\S.*)$")
#: A tqdm-style bar: "torque atlas:  40%|####      | 12/30 [00:10<00:15, ...]".
_TQDM = re.compile(r"(?:(?P<pct>\d{1,3})%\|)?.*?\b(?P<n>\d+)/(?P<total>\d+)\s*\[")


def _line(name: str, elapsed: float, tail: str = "") -> str:
    dots = "." * max(2, NAME_WIDTH - len(name))
    return f"  {name} {dots} {elapsed:6.1f} s" + (f"  {tail}" if tail else "")


class _Progress:
    """The single updating console line (a terminal only); the lock lets one runner draw at a time."""

    def __init__(
        self, name: str, lock_path: Path, expected_s: float | None, enabled: bool, out: IO[str]
    ) -> None:
        self.name, self.expected_s, self.enabled, self.out = name, expected_s, enabled, out
        self.lock_path = lock_path
        self.start = time.monotonic()
        self.fraction: float | None = None
        self.detail = ""
        self._stop = threading.Event()
        self._lock_file: IO[str] | None = None
        self._drawn = False
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def __enter__(self) -> _Progress:
        if self.enabled:
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self.enabled:
            self._thread.join(timeout=2)
        if self._drawn:
            self.out.write("\r\033[K")
            self.out.flush()
        if self._lock_file is not None:
            self._lock_file.close()  # releases the lock

    def _have_lock(self) -> bool:
        if self._lock_file is not None:
            return True
        try:
            f = open(self.lock_path, "a")  # held open for as long as this runner draws
        except OSError:
            return True  # no lock possible: draw anyway (one stage at a time is the common case)
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            return False
        self._lock_file = f
        return True

    def _loop(self) -> None:
        while not self._stop.wait(TICK_S):
            if not self._have_lock():
                continue
            elapsed = time.monotonic() - self.start
            frac = self.fraction
            if frac is None and self.expected_s:
                frac = min(elapsed / self.expected_s, 0.99)
            bar = ""
            if frac is not None:
                filled = round(20 * frac)
                bar = "[" + "#" * filled + "-" * (20 - filled) + f"] {100 * frac:3.0f}%"
                bar += (
                    f" {self.detail}"
                    if self.detail
                    else (" (of last run's time)" if self.fraction is None else "")
                )
            self.out.write("\r\033[K" + _line(self.name, elapsed, bar))
            self.out.flush()
            self._drawn = True


def _segments(stream: IO[bytes]) -> Iterator[tuple[str, bool]]:
    r"""(text, is_progress) pieces of a byte stream: a piece ending in ``\r`` is a progress redraw."""
    buf = b""
    while True:
        chunk = stream.read1(65536) if hasattr(stream, "read1") else stream.read(65536)
        if not chunk:
            break
        buf += chunk
        while True:
            i_n, i_r = buf.find(b"\n"), buf.find(b"\r")
            cands = [i for i in (i_n, i_r) if i >= 0]
            if not cands:
                break
            i = min(cands)
            piece, sep, buf = buf[:i], buf[i : i + 1], buf[i + 1 :]
            if sep == b"\r" and buf.startswith(b"\n"):
                sep, buf = b"\n", buf[1:]  # a CRLF line end, not a redraw
            yield piece.decode("utf-8", "replace"), sep == b"\r"
    if buf:
        yield buf.decode("utf-8", "replace"), False


def _display_path(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return PathScrubber()(str(path))


def run_stage(
    name: str,
    log_path: str | Path,
    cmd: Sequence[str],
    *,
    tty: bool | None = None,
    out: IO[str] | None = None,
) -> int:
    """Run ``cmd`` as stage ``name`` with its output in ``log_path``; print the one-line report.

    Parameters
    ----------
    name : str
        Stage name shown on the console and recorded in the JSON.
    log_path : str or Path
        The log; its parent is created; the record goes beside it as ``.json``.
    cmd : sequence of str
        The stage command.
    tty : bool, optional
        Show the updating progress line (default: when standard output is a terminal).
    out : text stream, optional
        Where the one-line report goes (default standard output).

    Returns
    -------
    int
        The stage's exit code (127 when the command cannot be started).
    """
    out = sys.stdout if out is None else out
    log_path = Path(log_path)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    record_path = log_path.with_suffix(".json")
    previous = read_record(record_path)
    expected = previous.elapsed_s if previous is not None and previous.exit_code == 0 else None
    tty = out.isatty() if tty is None else tty
    scrub = PathScrubber()
    env = dict(os.environ)
    env.setdefault("PYTHONWARNINGS", "always")
    env.setdefault("PYTHONUNBUFFERED", "1")
    counts = LogCounts()
    repeats: Counter[str] = Counter()
    start = time.monotonic()
    code: int
    with (
        open(log_path, "w", encoding="utf-8", buffering=1) as log,
        _Progress(name, log_path.parent / ".progress.lock", expected, tty, out) as progress,
    ):
        log.write(f"$ {scrub(' '.join(cmd))}\n")
        try:
            proc = subprocess.Popen(list(cmd), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)
        except OSError as exc:
            log.write(f"cannot start the stage: {exc}\n")
            code = 127
        else:
            assert proc.stdout is not None
            try:
                after_warning = skip_source = False
                for text, is_progress in _segments(proc.stdout):
                    m = _TQDM.search(text)
                    if m and int(m.group("total")) > 0 and (is_progress or text.rstrip().endswith("]")):
                        progress.fraction = min(int(m.group("n")) / int(m.group("total")), 1.0)
                        progress.detail = f"{m.group('n')}/{m.group('total')}"
                    if is_progress:
                        continue  # a redraw of a bar: the console shows it, the log keeps the last one
                    bar = _BAR_PREFIX.match(text)
                    if bar:  # a bar not ended before the next message: the message is the line
                        text = bar.group("rest")
                    line = scrub(text)
                    if after_warning and line.startswith((" ", "\t")):
                        # the source line Python prints under a warning: part of that warning, not another
                        after_warning = False
                        if not skip_source:
                            log.write(line + "\n")
                        continue
                    kind = classify(line)
                    after_warning = kind is not None and PY_WARNING.match(line) is not None
                    skip_source = False
                    counts.add(line)
                    if kind is None:
                        log.write(line + "\n")
                        continue
                    key = re.sub(r"\d+(\.\d+)?", "#", line)
                    repeats[key] += 1
                    if repeats[key] <= REPEATS_LOGGED:
                        log.write(line + "\n")
                    else:
                        skip_source = True
                        if repeats[key] == REPEATS_LOGGED + 1:
                            log.write("[stage_runner: further repeats of this message are counted only]\n")
                code = proc.wait()
            except KeyboardInterrupt:
                proc.send_signal(signal.SIGINT)
                code = proc.wait()
        elapsed = time.monotonic() - start
        log.write(f"[stage_runner: exit {code} after {elapsed:.1f} s]\n")
    shown = _display_path(log_path)
    record = StageRecord(
        name,
        scrub(" ".join(cmd)),
        shown,
        code,
        elapsed,
        dict(counts.counts),
        dict(counts.categories),
        counts.examples,
    )
    tmp = record_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record.to_json(), indent=1))
    os.replace(tmp, record_path)
    phrase = summary_phrase(record.counts)
    if code == 0:
        out.write(_line(name, elapsed, f"({phrase}: see {shown})" if phrase else "") + "\n")
    else:
        out.write(
            _line(name, elapsed, f"FAILED (exit {code}{', ' + phrase if phrase else ''}; log {shown})") + "\n"
        )
        lines = log_path.read_text(encoding="utf-8", errors="replace").splitlines()
        out.write("".join(f"    | {x}\n" for x in lines[-TAIL_LINES:]))
    out.flush()
    return code


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m workbench.report.stage_runner NAME LOG -- CMD...``; exits with the stage's code."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 4 or args[2] != "--":
        sys.stderr.write("usage: python -m workbench.report.stage_runner NAME LOG -- CMD...\n")
        return 2
    name, log, cmd = args[0], args[1], args[3:]
    with contextlib.suppress(BrokenPipeError):
        return run_stage(name, log, cmd)
    return 1


if __name__ == "__main__":
    sys.exit(main())
