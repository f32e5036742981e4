"""The quiet build: one line per stage, output and warnings into the stage's log and its counts, the report
stating them, no ignored error without Chromium, every recipe wrapped, BUILD= honoured."""

import io
import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from workbench.report import render as render_mod
from workbench.report.assemble import build_report
from workbench.report.lint import absolute_paths
from workbench.report.section import Section, write_section
from workbench.report.stage_log import PathScrubber, classify, read_record
from workbench.report.stage_runner import TAIL_LINES, run_stage
from workbench.report.validate import check_html

REPO = Path(__file__).resolve().parents[1]

STAGE = textwrap.dedent(
    """
    import logging, sys, warnings
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    for _ in range(25):
        warnings.warn("Solution may be inaccurate. Try another solver.", UserWarning)
    warnings.warn("an old name", DeprecationWarning)
    logging.getLogger("stage").warning("grid point %d skipped", 3)
    logging.getLogger("stage").info("written to %s", sys.argv[2])
    sys.stderr.write("cells:  50%|#####     | 2/4 [00:01<00:01]\\r")
    sys.stderr.write("cells:  75%|#######   | 3/4 [00:01<00:01]")
    sys.stderr.write("stage.py:9: RuntimeWarning: after a bar\\n")
    sys.stderr.write("cells: 100%|##########| 4/4 [00:02<00:00]\\n")
    for i in range(30):
        print("line", i)
    sys.exit(int(sys.argv[1]))
    """
)


def _stage(tmp_path, code=0):
    script = tmp_path / "stage.py"
    script.write_text(STAGE)
    return [sys.executable, str(script), str(code), str(tmp_path / "out")]


def test_one_line_per_stage_and_counts_in_the_record(tmp_path):
    out = io.StringIO()
    log = tmp_path / "logs" / "demo.log"
    assert run_stage("demo", log, _stage(tmp_path), tty=False, out=out) == 0
    lines = out.getvalue().splitlines()
    assert len(lines) == 1, lines
    assert re.fullmatch(
        r"  demo \.+ +\d+\.\d s  \(2 warnings, 1 logged warning, 25 inaccurate solves: see \S+demo\.log\)",
        lines[0],
    ), lines[0]
    rec = read_record(log.with_suffix(".json"))
    assert rec is not None and rec.exit_code == 0 and rec.name == "demo"
    assert rec.counts == {
        "python_warnings": 2,
        "logged_warnings": 1,
        "inaccurate_solves": 25,
        "solver_failures": 0,
        "tracebacks": 0,
    }
    assert rec.categories["DeprecationWarning"] == 1
    text = log.read_text()
    assert text.count("UserWarning: Solution may be inaccurate") == 20  # repeats past 20 counted, not written
    assert "further repeats" in text
    assert "line 29" in text and "cells: 100%" in text and "cells:  50%" not in text  # bar redraws dropped
    assert "\nstage.py:9: RuntimeWarning: after a bar\n" in text  # a message after an unended bar
    # the machine's directories are not in the log or the record
    roots = [str(tmp_path), str(Path.home())]
    assert absolute_paths(text, roots) == [], absolute_paths(text, roots)
    assert absolute_paths(log.with_suffix(".json").read_text(), roots) == []


def test_a_failing_stage_shows_its_tail_and_exit_code(tmp_path):
    out = io.StringIO()
    log = tmp_path / "logs" / "bad.log"
    assert run_stage("bad", log, _stage(tmp_path, 3), tty=False, out=out) == 3
    shown = out.getvalue().splitlines()
    assert "FAILED (exit 3" in shown[0]
    assert len(shown) == 1 + TAIL_LINES and shown[-2].endswith("line 29")
    assert read_record(log.with_suffix(".json")).exit_code == 3


def test_command_line_exit_code_and_usage(tmp_path):
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "workbench.report.stage_runner",
            "x",
            str(tmp_path / "x.log"),
            "--",
            *_stage(tmp_path, 4),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        check=False,
    )
    assert res.returncode == 4 and res.stdout.startswith("  x ..") and res.stderr == ""
    bad = subprocess.run(
        [sys.executable, "-m", "workbench.report.stage_runner", "x"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode == 2 and "usage" in bad.stderr


def test_progress_line_only_on_a_terminal(tmp_path):
    class Tty(io.StringIO):
        def isatty(self):
            return True

    slow = tmp_path / "slow.py"
    slow.write_text(
        "import sys, time\n"
        "for i in range(4):\n"
        "    sys.stderr.write(f'\\rcells: {i}/4 [00:00<00:00]'); sys.stderr.flush(); time.sleep(0.4)\n"
    )
    tty = Tty()
    assert run_stage("slow", tmp_path / "slow.log", [sys.executable, str(slow)], out=tty) == 0
    drawn = tty.getvalue()
    assert "\r\033[K" in drawn and re.search(r"\[#*-*\] +\d+% [0-3]/4", drawn), drawn
    assert drawn.endswith("\n") and drawn.count("\n") == 1  # the redraws never leave lines behind
    plain = io.StringIO()
    run_stage("slow", tmp_path / "slow.log", [sys.executable, str(slow)], out=plain)
    assert "\r" not in plain.getvalue()


def test_classification():
    assert classify("x.py:3: UserWarning: Solution may be inaccurate.")[0] == "inaccurate_solves"
    assert classify("cvxpy.error.SolverError: Solver 'CLARABEL' failed.")[0] == "solver_failures"
    assert classify("a/b.py:9: RuntimeWarning: overflow") == ("python_warnings", "RuntimeWarning")
    assert classify("WARNING workbench.x: grid point skipped")[0] == "logged_warnings"
    assert classify("2026-01-01 10:00:00,1 - distributed.worker - WARNING - slow")[0] == "logged_warnings"
    assert classify("Traceback (most recent call last):")[0] == "tracebacks"
    for quiet in ("0 inaccurate solves in this run", "the warning level is 3", "INFO all fine"):
        assert classify(quiet) is None, quiet


def test_scrubber_replaces_machine_directories(tmp_path):
    s = PathScrubber(cwd=tmp_path)
    assert s(f"{tmp_path}/build/x.log and {sys.prefix}/bin/python") == "build/x.log and <venv>/bin/python"


def test_report_states_the_counts(tmp_path):
    build = tmp_path / "build"
    cmd = f"python -m workbench.studies.atlas {build / 'atlas'}"  # an absolute build directory
    write_section(build / "atlas", Section("atlas", "Atlas", cmd, {"models/a.toml": "x"}, summary="ok"))
    log = build / "logs" / "atlas.log"
    assert run_stage("atlas", log, _stage(tmp_path), tty=False, out=io.StringIO()) == 0
    html_path, md_path = build_report(build, tmp_path / "out")
    text = html_path.read_text()
    sec = text[text.index("id='section-atlas'") : text.index("</section>", text.index("id='section-atlas'"))]
    assert "Build note:" in sec and "25 inaccurate solves" in sec  # stated at the top of the section
    summary = text[: text.index("id='how-to-read'")]
    assert "2 warnings, 1 logged warning, 25 inaccurate solves over all stages" in summary
    # the machine's directories are replaced by placeholders, escaped in the HTML
    assert check_html(text, html_path.parent) == []
    assert "&lt;tmp&gt;" in sec and str(tmp_path) not in text
    prov = json.loads((tmp_path / "out" / "provenance.json").read_text())
    assert (
        prov["build warnings (all stages)"]
        == "2 warnings, 1 logged warning, 25 inaccurate solves over all stages"
    )
    assert "25 inaccurate solves" in md_path.read_text()


def test_no_chromium_is_one_skip_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(render_mod, "find_chromium", lambda: None)
    page = tmp_path / "r.html"
    page.write_text("<html></html>")
    assert (
        render_mod.main(
            [str(page), str(tmp_path / "s.png"), "--pdf", str(tmp_path / "r.pdf"), "--if-available"]
        )
        == 0
    )
    assert capsys.readouterr().out == "report: no Chromium found; PDF and screenshot skipped\n"
    assert render_mod.main([str(page)]) == 3


def _dry_run(*args):
    res = subprocess.run(
        ["make", "-n", "-C", str(REPO), *args], capture_output=True, text=True, check=False, timeout=60
    )
    assert res.returncode == 0, res.stderr
    return res.stdout


@pytest.mark.skipif(subprocess.run(["which", "make"], capture_output=True).returncode != 0, reason="no make")
def test_every_stage_recipe_is_wrapped_and_build_is_honoured(tmp_path):
    out = _dry_run("-j2", f"BUILD={tmp_path}", "QUICK=1", "report")
    joined = out.replace("\\\n", " ")
    commands = [x.strip() for x in joined.splitlines() if "-m workbench" in x]
    stages = [c for c in commands if "workbench.report.stage_runner" in c]
    assert len(stages) >= 11, commands  # ten stage commands and the report
    for c in commands:
        if "workbench.report.stage_runner" in c:
            name, log = c.split("stage_runner ", 1)[1].split()[:2]
            assert log == f"{tmp_path}/quick/logs/{name}.log", c
        else:
            assert "workbench.report.render" in c and "--if-available" in c and "--pdf" in c, c
        for word in c.split():
            if word.startswith(("build/", "build\\")):
                pytest.fail(f"{c}: writes into build/ despite BUILD={tmp_path}")
    recipes = [x for x in (REPO / "Makefile").read_text().splitlines() if x.startswith("\t")]
    assert not [x for x in recipes if x.lstrip("\t@").startswith("-")]  # no recipe relies on an ignored error
