"""Determinism: two QUICK=1 builds from scratch give the same numbers in every section. Each build runs in a
fresh copy of the checkout (its tracked and unignored files, as a clone of the working tree would have them,
at two different paths, sharing the virtual environment) with ``make -j2 BUILD=<tmp> QUICK=1 report``, so
edits made to the checkout meanwhile cannot tell the two apart.

What may differ, and only that (timings and what is computed from them):

1. a table column whose name contains ``time``, ``seconds``, ``elapsed``, ``wall``, ``speed``, ``load``,
   ``stamp``, ``date`` or ends in ``_at`` (``written_at``), or the unit ``ms``/``us``/``µs``/``ns``/``(s)``
   as a word (and a top-level key of ``section.json`` so named);
2. in a table whose caption names time or speed the same way, the numbers of every column but the first;
3. in text (summary, prose, captions, claims): a number followed by a unit of time (``s``, ``ms``, ``us``,
   ``µs``, ``ns``, ``min``, ``h``); and in a clause (text between ``.``/``;``/line breaks) that holds such a
   time or the words time, speed, faster, slower, budget or period, its factors (``12x``, ``x1.5``) and
   percentages; in a clause about the machine's load average, all its numbers;
4. the section that measures speed (key ``bench``): every number, not its labels and units;
5. a ``sha256`` cell whose row names a JSON file of the section (a certificate): instead of the hash, the two
   files are compared with the keys of rule 1 left out;
6. the build directory itself, written as ``<BUILD>`` before comparing; the report's provenance (time
   stamp), which is not a section and is not compared.

A difference is reported by section, block, row and column (or claim and field).
"""

import hashlib
import json
import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from workbench.report.lint import section_problems
from workbench.report.section import read_section

REPO = Path(__file__).resolve().parents[1]

TIMING_COLUMN = re.compile(
    r"time|seconds|elapsed|wall|speed|load|stamp|date|_at\b|(?<![A-Za-z])(?:ms|us|µs|ns)(?![A-Za-z])|\(s\)",
    re.I,
)
TIMING_TEXT = re.compile(r"\d[\d,]*(?:\.\d+)?(?:e[-+]?\d+)?\s*(?:ms|us|µs|ns|s|min|h)\b")
TIMING_WORDS = re.compile(r"<time>|\btime\b|\bspeed|\bfaster\b|\bslower\b|\bbudget\b|\bperiod\b", re.I)
FACTOR_OR_SHARE = re.compile(r"\d[\d,]*(?:\.\d+)?\s*(?:x\b|×|%)|\bx\d[\d,]*(?:\.\d+)?")
NUMBER = re.compile(r"\d[\d,]*(?:\.\d+)?(?:e[-+]?\d+)?")
CLAUSE = re.compile(r"(?<=[.;])\s+|\n")
#: Sections whose every value is a measured speed.
SPEED_SECTIONS = frozenset({"bench"})


def _mask(text, build: str, speed: bool = False):
    """A string with the build directory and timings masked (rule 3, or every number under rule 4); a number
    is returned as it is unless ``speed``."""
    if not isinstance(text, str):
        return "<number>" if speed and isinstance(text, int | float) else text
    text = text.replace(build, "<BUILD>")
    if speed:
        return NUMBER.sub("<number>", text)
    text = TIMING_TEXT.sub("<time>", text)
    pieces = CLAUSE.split(text)
    seps = CLAUSE.findall(text)
    out = []
    for i, clause in enumerate(pieces):
        if re.search(r"load average", clause, re.I):
            clause = NUMBER.sub("<load>", clause)
        elif TIMING_WORDS.search(clause):
            clause = FACTOR_OR_SHARE.sub("<ratio>", clause)
        out.append(clause + (seps[i] if i < len(seps) else ""))
    return "".join(out)


def _strip_timing_keys(x):
    if isinstance(x, dict):
        return {k: _strip_timing_keys(v) for k, v in x.items() if not TIMING_COLUMN.search(str(k))}
    if isinstance(x, list):
        return [_strip_timing_keys(v) for v in x]
    return x


def _file_digest(section_dir: Path, row: list) -> str | None:
    """Rule 5: the timing-free content of the JSON file a row names, or None if it names none."""
    for cell in row:
        if isinstance(cell, str) and re.fullmatch(r"[\w./-]+\.json(?:#.*)?", cell):
            path = section_dir / cell.split("#")[0]
            if path.is_file():
                content = json.dumps(_strip_timing_keys(json.loads(path.read_text())), sort_keys=True)
                return f"{path.name} without timings: {hashlib.sha256(content.encode()).hexdigest()[:16]}"
    return None


def _normal(d: dict, build: str, section_dir: Path | None = None) -> dict:
    """A section.json with its timing fields masked (module docstring)."""
    speed = d.get("key") in SPEED_SECTIONS
    out = {k: v for k, v in d.items() if not TIMING_COLUMN.search(k)}
    out["command"] = _mask(d.get("command", ""), build)
    out["summary"] = _mask(d.get("summary", ""), build, speed)
    out["inputs"] = {_mask(k, build): v for k, v in d.get("inputs", {}).items()}
    blocks = []
    for b in d.get("blocks", []):
        b = dict(b)
        b["text"] = _mask(b.get("text", ""), build, speed)
        cols = [str(c) for c in b.get("columns", [])]
        timing_table = b.get("kind") == "table" and bool(TIMING_COLUMN.search(b.get("text", "")))
        rows = []
        for r in b.get("rows", []):
            row = []
            for j, x in enumerate(r):
                name = cols[j] if j < len(cols) else ""
                if TIMING_COLUMN.search(name) or (timing_table and j > 0 and NUMBER.fullmatch(str(x))):
                    row.append("<time>")
                elif name == "sha256" and section_dir is not None and _file_digest(section_dir, r):
                    row.append(_file_digest(section_dir, r))
                else:
                    row.append(_mask(x, build, speed))
            rows.append(row)
        b["rows"] = rows
        blocks.append(b)
    out["blocks"] = blocks
    out["claims"] = [{k: _mask(v, build, speed) for k, v in c.items()} for c in d.get("claims", [])]
    return out


def _differences(a: dict, b: dict, name: str) -> list[str]:
    diffs = []
    for key in sorted(set(a) | set(b)):
        if key in ("blocks", "claims"):
            continue
        if a.get(key) != b.get(key):
            diffs.append(f"{name}: field {key!r}: {a.get(key)!r} != {b.get(key)!r}")
    ba, bb = a.get("blocks", []), b.get("blocks", [])
    if len(ba) != len(bb):
        diffs.append(f"{name}: {len(ba)} blocks != {len(bb)} blocks")
    for i, (x, y) in enumerate(zip(ba, bb, strict=False), 1):
        for field in ("kind", "text", "columns", "path"):
            if x.get(field) != y.get(field):
                diffs.append(f"{name}: block {i} {field}: {x.get(field)!r} != {y.get(field)!r}")
        rx, ry = x.get("rows", []), y.get("rows", [])
        if len(rx) != len(ry):
            diffs.append(f"{name}: block {i}: {len(rx)} rows != {len(ry)} rows")
        cols = x.get("columns", [])
        for r, (u, v) in enumerate(zip(rx, ry, strict=False), 1):
            for j, (p, q) in enumerate(zip(u, v, strict=False)):
                if p != q:
                    col = cols[j] if j < len(cols) else j
                    diffs.append(f"{name}: block {i}, row {r}, column {col!r}: {p!r} != {q!r}")
    ca, cb = a.get("claims", []), b.get("claims", [])
    if len(ca) != len(cb):
        diffs.append(f"{name}: {len(ca)} claims != {len(cb)} claims")
    for n, (x, y) in enumerate(zip(ca, cb, strict=False), 1):
        for field in sorted(set(x) | set(y)):
            if x.get(field) != y.get(field):
                diffs.append(
                    f"{name}: claim {n} ({x.get('claim')!r}) {field}: {x.get(field)!r} != {y.get(field)!r}"
                )
    return diffs


def compare_builds(a: Path, b: Path) -> list[str]:
    """Every difference between the section.json files of two build directories (timings masked)."""
    fa = {p.relative_to(a): p for p in a.rglob("section.json")}
    fb = {p.relative_to(b): p for p in b.rglob("section.json")}
    diffs = [f"{k}: only in the first build" for k in sorted(set(fa) - set(fb))]
    diffs += [f"{k}: only in the second build" for k in sorted(set(fb) - set(fa))]
    for rel in sorted(set(fa) & set(fb)):
        da = _normal(json.loads(fa[rel].read_text()), str(a), fa[rel].parent)
        db = _normal(json.loads(fb[rel].read_text()), str(b), fb[rel].parent)
        diffs += _differences(da, db, f"{da.get('key', rel)} ({rel})")
    return diffs


def test_comparison_masks_timings_and_names_the_cell(tmp_path):
    def sec(d, secs, value):
        d.mkdir(parents=True)
        (d / "section.json").write_text(
            json.dumps(
                {
                    "key": "k",
                    "title": "T",
                    "command": f"python -m x {d}",
                    "blocks": [
                        {"kind": "text", "text": f"ran in {secs} s; 3 of 4 pass"},
                        {
                            "kind": "table",
                            "columns": ["case", "solve time (s)", "error (m)"],
                            "rows": [["a", secs, value]],
                        },
                    ],
                    "claims": [],
                }
            )
        )

    sec(tmp_path / "a" / "k", 1.5, 0.25)
    sec(tmp_path / "b" / "k", 9.5, 0.25)
    assert compare_builds(tmp_path / "a", tmp_path / "b") == []
    sec(tmp_path / "c" / "k", 2.5, 0.26)
    diffs = compare_builds(tmp_path / "a", tmp_path / "c")
    assert diffs == ["k (k/section.json): block 2, row 1, column 'error (m)': 0.25 != 0.26"]


def fresh_copy(dest: Path) -> Path:
    """The checkout's tracked and unignored files copied to ``dest`` (times kept, so make sees the virtual
    environment as up to date), with ``.venv`` linked to the checkout's."""
    res = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"],
        cwd=REPO,
        capture_output=True,
        check=False,
        timeout=60,
    )
    if res.returncode != 0:
        pytest.skip("not a git checkout: cannot make a fresh copy")
    for rel in filter(None, res.stdout.decode().split("\0")):
        src = REPO / rel
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            target.symlink_to(os.readlink(src))
        elif src.is_file():
            shutil.copy2(src, target)
    (dest / ".venv").symlink_to(REPO / ".venv")
    return dest


@pytest.mark.slow
@pytest.mark.build
def test_two_quick_builds_give_the_same_sections(tmp_path):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    times = []
    for run in ("a", "b"):
        clone = fresh_copy(tmp_path / f"clone_{run}")
        start = time.monotonic()
        res = subprocess.run(
            ["make", "-C", str(clone), "-j2", f"BUILD={tmp_path / run}", "QUICK=1", "report"],
            capture_output=True,
            text=True,
            env=env,
            check=False,
            timeout=3600,
        )
        times.append(time.monotonic() - start)
        (tmp_path / f"make_{run}.out").write_text(res.stdout + res.stderr)
        print(f"--- build {run}: {times[-1]:.0f} s\n{res.stdout}{res.stderr}")  # the stage runner's lines
        assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    diffs = compare_builds(tmp_path / "a" / "quick", tmp_path / "b" / "quick")
    assert diffs == [], "\n".join(diffs[:50])
    # built into an absolute temporary directory, no section names it (commands say OUT)
    leaks = [
        p
        for path in sorted((tmp_path / "a").rglob("section.json"))
        for p in section_problems(read_section(path))
        if "absolute path" in p
    ]
    assert leaks == []


@pytest.mark.slow
def test_a_fresh_copy_builds_from_itself(tmp_path):
    """The copy imports its own package (not the checkout's editable install) and make finds nothing to
    reinstall: the dry run of its QUICK build names only the stages."""
    clone = fresh_copy(tmp_path / "clone")
    res = subprocess.run(
        [
            ".venv/bin/python",
            "-c",
            "import workbench, workbench.core.resources as r; print(workbench.__file__); "
            "print(r.models_dir())",
        ],
        cwd=clone,
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    pkg, models = res.stdout.split()
    assert Path(pkg).resolve().is_relative_to(clone.resolve()), pkg
    assert Path(models).resolve() == (clone / "models").resolve(), models
    dry = subprocess.run(
        ["make", "-n", "-C", str(clone), f"BUILD={tmp_path / 'b'}", "QUICK=1", "report"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert dry.returncode == 0 and "pip install" not in dry.stdout, dry.stdout[:2000]
