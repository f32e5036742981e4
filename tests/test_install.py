"""The package installs as a wheel and works from an empty directory, with no checkout in sight.

Builds the wheel of this tree (``pip wheel``, not editable), installs it without dependencies into a fresh
virtual environment that borrows the test environment's third-party packages (but not its editable
``workbench``), and runs the documented commands from an empty temporary directory.
"""

from __future__ import annotations

import os
import shutil
import site
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

import workbench

ROOT = Path(workbench.__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _run(
    cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 600
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, str]]:
    if not (ROOT / "pyproject.toml").is_file():
        pytest.skip("not run from a source checkout")
    tmp = tmp_path_factory.mktemp("wheel")
    # A copy without build products: setuptools reuses a build/lib it finds, stale modules and all.
    src = tmp / "src"
    shutil.copytree(
        ROOT,
        src,
        symlinks=True,
        ignore=shutil.ignore_patterns(
            ".git", ".venv", "build", "*.egg-info", "__pycache__", ".*_cache", ".hypothesis"
        ),
    )
    res = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp), str(src)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    (wheel,) = tmp.glob("maglev_workbench-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    purelib = Path(
        subprocess.run(
            [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    # The wheel's files, unpacked as pip would (a wheel is a zip of the install tree; no pip in this venv).
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(purelib)
    # Third-party packages from the test environment; a .pth path line does not run that directory's own
    # .pth files, so its editable finder for the checkout is not installed.
    theirs = [p for p in {sysconfig.get_paths()["purelib"], *site.getsitepackages()} if Path(p).is_dir()]
    (purelib / "borrowed_dependencies.pth").write_text("\n".join(theirs) + "\n")
    ep = venv / "bin" / "workbench"
    ep.write_text(f"#!{py}\nimport sys\nfrom workbench.cli import main\nsys.exit(main())\n")
    ep.chmod(0o755)
    empty = tmp / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return venv, empty, env


def test_the_wheel_holds_the_built_in_files(installed: tuple[Path, Path, dict[str, str]]) -> None:
    venv, empty, env = installed
    res = _run(
        [
            str(venv / "bin" / "python"),
            "-c",
            "import workbench, workbench.core.resources as r; print(workbench.__file__); "
            "print(r.models_dir()); print(r.proofs_dir()); print(r.templates_dir())",
        ],
        empty,
        env,
    )
    assert res.returncode == 0, res.stderr
    lines = res.stdout.split()
    assert all(str(venv) in line for line in lines), lines  # the installed copy, not the checkout
    models, proofs, templates = (Path(x) for x in lines[1:])
    assert (models / "observers.toml").is_file() and (models / "scenarios" / "pid_hover.toml").is_file()
    assert not models.is_symlink() and (proofs / "force_estimator.py").is_file()
    assert (templates / "maglev_controller.c").is_file()
    package = Path(lines[0]).parent
    shipped = {p.relative_to(package) for p in package.rglob("*.py") if "builtin" not in p.parts}
    source = {
        p.relative_to(ROOT / "workbench")
        for p in (ROOT / "workbench").rglob("*.py")
        if "builtin" not in p.parts
    }
    assert shipped == source  # every module, and no stale one
    ours = {p.relative_to(ROOT / "models") for p in (ROOT / "models").rglob("*.toml")}
    assert {p.relative_to(models) for p in models.rglob("*.toml")} == ours


@pytest.mark.parametrize(
    ("args", "expect"),
    [
        (["--help"], "lyapunov"),
        (
            ["lyapunov", "check", "force", "--candidate", "0.5*kp*x_err_x^2 + 0.5*m*v_err_x^2"],
            "V > 0       proved",
        ),
        (["verify", "force_estimator", "--out", "proofs_out"], "0 proof file(s) failed"),
        (["simulate", "pid_hover", "--out", "sim/pid_hover", "--no-csv", "--no-progress"], "pid_hover.npz"),
        (["control", "check", "fig6_26"], "OK"),
    ],
)
def test_commands_work_from_an_empty_directory(
    installed: tuple[Path, Path, dict[str, str]], args: list[str], expect: str
) -> None:
    _, empty, env = installed
    res = _run(["workbench", *args], empty, env)
    assert res.returncode == 0, res.stdout + res.stderr
    assert expect in res.stdout, res.stdout + res.stderr
    assert "Traceback" not in res.stderr


def test_codegen_of_the_built_in_configuration(installed: tuple[Path, Path, dict[str, str]]) -> None:
    _, empty, env = installed
    res = _run(["workbench", "codegen", "codegen", "--out", "gen", "--quick"], empty, env, timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr
    assert (empty / "gen" / "section.json").is_file()


def test_a_wrong_built_in_name_lists_the_names(installed: tuple[Path, Path, dict[str, str]]) -> None:
    _, empty, env = installed
    res = _run(["workbench", "simulate", "pid_hoover"], empty, env)
    assert res.returncode == 2
    assert "built-in names" in res.stderr and "pid_hover" in res.stderr
    assert not list(empty.glob("build"))  # nothing written
