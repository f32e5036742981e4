"""The module names of the flat layout (before the layers), kept importable with a ``DeprecationWarning``.

``import workbench.quaternion`` (or ``workbench.observers``, ``workbench.rigid_body``, ...) returns the module
at its new home, the very same object, so classes and functions keep their identity; ``python -m
workbench.rcc_study`` runs the new module's code. A finder on ``sys.meta_path`` answers only for the names
in :data:`MOVED` and leaves every other import alone.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import warnings
from collections.abc import Sequence
from types import CodeType, ModuleType

__all__ = ["MOVED", "install"]

#: Old module (under ``workbench.``) -> its home now. Modules that became a package of the same name
#: (``control``, ``codegen``, ``identification``, ``report``, ``bench``, ``cli``) need no entry.
MOVED: dict[str, str] = {
    "units": "core.units",
    "tolerances": "core.tolerances",
    "model_files": "core.model_files",
    "compiled": "core.compiled",
    "quaternion": "model.quaternion",
    "rigid_body": "model.rigid_body",
    "composite_body": "model.composite_body",
    "actuation": "model.actuation",
    "sensor": "model.sensor",
    "environment": "model.environment",
    "plant": "model.plant",
    "controller": "model.controller",
    "observers": "estimation.observers",
    "corrected_observers": "estimation.corrected_observers",
    "contact_band_observer": "estimation.contact_band_observer",
    "baselines": "estimation.baselines",
    "error_systems": "estimation.error_systems",
    "log_format": "identification.log_format",
    "pid": "simulation.pid",
    "simulate": "simulation.simulate",
    "excitation": "simulation.excitation",
    "scenario": "simulation.scenario",
    "rounding_error": "codegen.rounding_error",
    "proof_runner": "verification.proof_runner",
    "report_section": "report.section",
    "report_render": "report.render",
    "chapter2": "studies.identification",
    "estimator_study": "studies.estimators",
    "rcc_study": "studies.rcc",
    "flotor_study": "studies.flotor",
    "torque_atlas": "studies.atlas",
    "multilink_observer": "studies.multilink_observer",
    "cli_identify": "cli.identify",
    "cli_control": "cli.control",
    "cli_codegen": "cli.codegen",
    "cli_lyapunov": "cli.lyapunov",
    "bench_atlas": "bench.atlas",
    "bench_codegen": "bench.codegen",
    "bench_control": "bench.control",
    "bench_identification": "bench.identification",
    "bench_observers": "bench.observers",
    "bench_proofs": "bench.proofs",
    "bench_simulate": "bench.simulate",
    # split into several modules; its public names are the package's
    "lyapunov.analysis": "lyapunov",
}


def _warn(old: str, new: str, *, command: bool = False) -> None:
    # stacklevel 3 names the importing line (the import system's own frames are skipped), so the default
    # filters show the warning to a script that uses an old name.
    what = (
        f"python -m {old} is deprecated and will be removed; run python -m {new}"
        if command
        else (f"{old} is deprecated and will be removed; import {new} instead")
    )
    if command and not sys.warnoptions:
        # ``python -m`` has no importing line of the user's: show the warning unless filters were given.
        with warnings.catch_warnings():
            warnings.simplefilter("default", DeprecationWarning)
            warnings.warn(what, DeprecationWarning, stacklevel=3)
    else:
        warnings.warn(what, DeprecationWarning, stacklevel=3)


class _AliasLoader(importlib.abc.Loader):
    """Loads an old name as the module at its new home (``sys.modules`` then holds that same object)."""

    def __init__(self, old: str, new: str) -> None:
        self.old, self.new = old, new

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return None

    def exec_module(self, module: ModuleType) -> None:
        _warn(self.old, self.new)
        # The import system returns whatever sys.modules holds under the name after exec_module.
        sys.modules[self.old] = importlib.import_module(self.new)

    # runpy (``python -m workbench.<old>``) asks the loader for the code to run as __main__.
    def _target(self) -> tuple[importlib.abc.InspectLoader, str]:
        spec = importlib.util.find_spec(self.new)
        if spec is None or spec.loader is None:  # pragma: no cover - the table names existing modules
            raise ImportError(f"{self.new} not found")
        name = self.new
        if spec.submodule_search_locations is not None:  # a package: run its __main__
            name = f"{self.new}.__main__"
            spec = importlib.util.find_spec(name)
            if spec is None or spec.loader is None:
                raise ImportError(f"{self.old} (now {self.new}) has no command line of its own")
        loader = spec.loader
        if not isinstance(loader, importlib.abc.InspectLoader):  # pragma: no cover - source files only
            raise ImportError(f"{name}: cannot be run with python -m")
        return loader, name

    def get_code(self, fullname: str) -> CodeType | None:
        _warn(self.old, self.new, command=True)
        loader, name = self._target()
        return loader.get_code(name)

    def is_package(self, fullname: str) -> bool:
        return False


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if not fullname.startswith("workbench."):
            return None
        new = MOVED.get(fullname.removeprefix("workbench."))
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(fullname, f"workbench.{new}"))


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.append(_AliasFinder())
