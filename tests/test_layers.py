"""The package's layers import downward only (walked from the source's AST, as python-control's
``kwargs_test.py`` walks its package), and the flat-layout names still import, with a warning."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import workbench
from workbench import _compat

PACKAGE = Path(workbench.__file__).resolve().parent

#: Library layers by rank: a module may import only from its own layer and from layers of a lower rank (two
#: layers of one rank are independent of each other, so no cycle can form between them).
RANK = {
    "core": 0,
    "model": 1,
    "lyapunov": 1,
    "report": 1,
    "estimation": 2,
    "identification": 2,
    "control": 3,
    "simulation": 4,
    "codegen": 5,
    "verification": 5,
}
#: On top: never imported by the library, and not by each other except as listed.
TOP = {"studies": {"studies"}, "cli": {"cli", "studies"}, "bench": {"bench", "studies"}}


def _layer(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "workbench":
        return None
    return parts[1] if len(parts) > 1 else ""


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: relative import"
            mod = node.module or ""
            if mod == "workbench":
                out += [(node.lineno, f"workbench.{a.name}") for a in node.names]
            else:
                out.append((node.lineno, mod))
    return out


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "builtin" not in p.relative_to(PACKAGE).parts)


def _violations() -> list[str]:
    bad = []
    for path in _modules():
        rel = path.relative_to(PACKAGE)
        own = rel.parts[0] if len(rel.parts) > 1 else ""
        for line, mod in _imports(path):
            target = _layer(mod)
            if target is None or target in ("", own) or target.startswith("_"):
                continue
            where = f"workbench/{rel}:{line} imports {mod}"
            if target in _compat.MOVED:
                bad.append(f"{where} (a deprecated flat-layout name)")
            elif own in RANK:
                if target not in RANK:
                    bad.append(f"{where}: the library ({own}) imports the top layer {target}")
                elif RANK[target] > RANK[own]:
                    bad.append(f"{where}: {own} (rank {RANK[own]}) imports upward into {target}")
                elif RANK[target] == RANK[own]:
                    bad.append(f"{where}: {own} imports its sibling layer {target} (rank {RANK[own]})")
            elif own in TOP and target in TOP and target not in TOP[own]:
                bad.append(f"{where}: {own} imports {target}")
    return bad


def test_every_module_belongs_to_a_layer() -> None:
    top_level = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    assert top_level == set(RANK) | set(TOP)
    loose = {p.name for p in PACKAGE.glob("*.py")}
    assert loose == {"__init__.py", "__main__.py", "_compat.py"}


def test_layers_import_downward_only() -> None:
    assert _violations() == []


def test_walker_catches_an_upward_import(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The walker itself: a model module importing a study must be reported.
    fake = tmp_path / "workbench"
    (fake / "model").mkdir(parents=True)
    (fake / "studies").mkdir()
    for d in (fake, fake / "model", fake / "studies"):
        (d / "__init__.py").write_text("")
    (fake / "model" / "bad.py").write_text(
        "from workbench.studies import rcc\n"
        "import workbench.cli.entry_point\n"
        "from workbench.lyapunov import sos\n"
        "from workbench.estimation.observers import run_estimator\n"
        "from workbench.core.units import GRAVITY\n"
    )
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    found = _violations()
    assert len(found) == 4, found
    assert all("model" in v for v in found) and sum("top layer" in v for v in found) == 2
    assert any("sibling layer lyapunov" in v for v in found) and any(
        "upward into estimation" in v for v in found
    )


def test_subpackages_have_docstrings_and_facades() -> None:
    for name in [*RANK, *TOP]:
        mod = importlib.import_module(f"workbench.{name}")
        assert mod.__doc__ and len(mod.__doc__.strip()) > 40, name
        assert isinstance(getattr(mod, "__all__", None), list) and mod.__all__, name
        if name in RANK:  # library facades re-export real objects
            missing = [n for n in mod.__all__ if not hasattr(mod, n)]
            assert missing == [], (name, missing)


def test_no_module_is_huge() -> None:
    # One concept a module: no module over 800 lines.
    sizes = {str(p.relative_to(PACKAGE)): len(p.read_text().splitlines()) for p in _modules()}
    assert {k: v for k, v in sizes.items() if v > 800} == {}


@pytest.mark.parametrize("old", sorted(_compat.MOVED))
def test_flat_names_still_import_with_a_warning(old: str) -> None:
    sys.modules.pop(f"workbench.{old}", None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(f"workbench.{old}")
    new = importlib.import_module(f"workbench.{_compat.MOVED[old]}")
    assert mod is new  # the same object: classes and functions keep their identity
    assert any(
        issubclass(w.category, DeprecationWarning) and _compat.MOVED[old] in str(w.message) for w in caught
    )


def test_named_old_paths_keep_working() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from workbench.observers import load_observer_config  # type: ignore[import-not-found]
        from workbench.quaternion import quat_multiply  # type: ignore[import-not-found]
        from workbench.rigid_body import regressor as old_regressor  # type: ignore[import-not-found]

        from workbench.model.rigid_body import regressor
    from workbench.estimation.observers import load_observer_config as new_loader
    from workbench.model.quaternion import quat_multiply as new_qmul

    assert old_regressor is regressor and quat_multiply is new_qmul and load_observer_config is new_loader


def test_a_script_sees_the_deprecation_without_asking() -> None:
    # Python's default filters show a DeprecationWarning only when it is attributed to __main__: the warning
    # must name the importing line, not the import system.
    res = subprocess.run(
        [sys.executable, "-c", "import workbench.quaternion"], capture_output=True, text=True, timeout=120
    )
    assert (
        res.returncode == 0
        and "DeprecationWarning" in res.stderr
        and "workbench.model.quaternion" in res.stderr
    )


def test_an_old_name_without_a_command_line_fails_cleanly() -> None:
    res = subprocess.run(
        [sys.executable, "-m", "workbench.chapter2"], capture_output=True, text=True, timeout=120, check=False
    )
    assert res.returncode != 0 and "has no command line of its own" in res.stderr
    assert "Traceback" not in res.stderr


def test_old_python_m_entry_point_runs() -> None:
    res = subprocess.run(
        [sys.executable, "-W", "always::DeprecationWarning", "-m", "workbench.rcc_study", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    assert "OUT_DIR" in res.stdout or "out" in res.stdout.lower()
    assert "workbench.studies.rcc" in res.stderr and "DeprecationWarning" in res.stderr
