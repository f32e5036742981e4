"""The configuration of the C generator (``models/codegen.toml``) and the fixed facts of its output.

:func:`load_codegen_config` reads what to generate into a :class:`CodegenConfig` (the scenario whose
controller is generated, the actuation, observer and RLS models, the precision and the input-guard limits,
:class:`GuardLimits`). The constants name the interface every other module of :mod:`workbench.codegen`
shares: the precisions, the inputs, outputs and fault bits of the generated step, the names of the
generated functions, the hand-written template files copied beside them (read with :func:`template_text`)
and the generator's version, which enter the model hash.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from workbench.core.model_files import ModelFileError, get_bool, get_float, get_str, read_toml, require_keys
from workbench.core.resources import templates_dir
from workbench.core.tolerances import QUATERNION_NORM_REJECT
from workbench.model.controller import STEP_INPUTS

__all__ = [
    "API_INPUTS",
    "API_OUTPUTS",
    "CASADI_VERSION",
    "FAULT_BITS",
    "FINITE_LIMIT",
    "FUNCTION_NAMES",
    "GENERATOR_VERSION",
    "PRECISIONS",
    "STEP_OUTPUTS",
    "TEMPLATE_FILES",
    "CodegenConfig",
    "CodegenError",
    "GuardLimits",
    "load_codegen_config",
    "template_text",
]

#: The CasADi version that generates the C (recorded in the manifest and the model hash).
CASADI_VERSION: str = getattr(ca, "__version__", "unknown")

#: Supported precisions and their ``casadi_real``.
PRECISIONS = {"double": "double", "single": "float"}
#: Outputs of the generated ``maglev_step``.
STEP_OUTPUTS = ("wrench", "currents", "state_next", "signals", "fault", "saturated")
#: Fault bits of ``maglev_step`` (the C API adds 16 = the generated function reported an error).
FAULT_BITS = {"nonfinite_input": 1, "range_input": 2, "nonfinite_output": 4, "state": 8}
#: Magnitudes at or above this count as non-finite (a comparison with NaN is false). Representable in
#: single precision, unlike the 1e300 a double-only guard could use.
FINITE_LIMIT = 1e30
#: Names of the generated functions (the C API and the SIL driver refer to them).
FUNCTION_NAMES = ("maglev_step", "maglev_observer", "maglev_rls")
#: Record layout of the C API as seen by :meth:`~workbench.codegen.c_library.ControllerInstance.step` and
#: the SIL driver's ``api`` mode.
API_INPUTS = STEP_INPUTS
API_OUTPUTS = STEP_OUTPUTS
#: Files copied from ``workbench/codegen/templates`` into the output directory.
TEMPLATE_FILES = (
    "maglev_controller.h",
    "maglev_controller.c",
    "example_main.c",
    "bench_main.c",
    "sil_driver.c",
    "Makefile",
)
#: Version of this generator's output format (part of the model hash).
GENERATOR_VERSION = 2


class CodegenError(RuntimeError):
    """Code generation or a build failed (the message names the step and includes the tool's output)."""


def template_text(name: str) -> str:
    """The text of template file ``name`` (one of :data:`TEMPLATE_FILES`) in ``workbench/codegen/templates``.

    The directory is found through the installed package (:func:`workbench.core.resources.templates_dir`).
    """
    return (templates_dir() / name).read_text()


# -------------------------------------------------------------------------------------------- configuration


@dataclass(frozen=True)
class GuardLimits:
    """Limits of the input guard of the generated step.

    Attributes
    ----------
    position_m : float
        Largest accepted magnitude of each measured position coordinate, m.
    attitude_angle_rad : float
        Largest accepted rotation angle of the measured attitude from the identity, rad.
    quaternion_norm_tolerance : float
        Accepted deviation of the measured quaternion's norm from 1 (it is then renormalised).
    force_N : float
        Largest accepted magnitude of each applied force component, N.
    torque_Nm : float
        Largest accepted magnitude of each applied torque component, N m.
    """

    position_m: float = 0.01
    attitude_angle_rad: float = 0.5
    quaternion_norm_tolerance: float = QUATERNION_NORM_REJECT
    force_N: float = 200.0
    torque_Nm: float = 20.0

    def __post_init__(self) -> None:
        for name in ("position_m", "attitude_angle_rad", "force_N", "torque_Nm"):
            v = getattr(self, name)
            if not (np.isfinite(v) and 0 < v < FINITE_LIMIT):
                raise ValueError(f"GuardLimits: {name} must be a finite number > 0, got {v!r}")
        if not self.attitude_angle_rad < np.pi:
            raise ValueError(f"GuardLimits: attitude_angle_rad must be < pi, got {self.attitude_angle_rad!r}")
        if not 0 < self.quaternion_norm_tolerance < 1:
            raise ValueError(
                "GuardLimits: quaternion_norm_tolerance must lie in (0, 1), "
                f"got {self.quaternion_norm_tolerance!r}"
            )


@dataclass(frozen=True)
class CodegenConfig:
    """What to generate: read from ``models/codegen.toml`` by :func:`load_codegen_config`.

    Attributes
    ----------
    source : Path
        The configuration file.
    scenario : Path
        Scenario whose controller (and rate) is generated; also the closed loop of the SIL check.
    actuation : Path
        Coil actuation file (``currents_from_wrench`` and the per-coil current limits).
    observer_config : Path
        Observer gains and options (``observers.toml``) of ``maglev_observer``.
    observer_flotor : Path
        The observer's body model (``flotor.toml``).
    forgetting : float
        RLS forgetting factor in (0, 1].
    rls_rows : int
        Regressor rows per RLS update (6: one wrench sample).
    precision : str
        Default precision of the generated code, ``"double"`` or ``"single"``.
    avoid_stack : bool
        Keep CasADi's intermediates in the caller's work array ``w`` instead of stack locals.
    cse : bool
        Merge repeated subexpressions before generating (exact: see :func:`build_models`).
    guard : GuardLimits
    """

    source: Path
    scenario: Path
    actuation: Path
    observer_config: Path
    observer_flotor: Path
    forgetting: float = 0.9999
    rls_rows: int = 6
    precision: str = "double"
    avoid_stack: bool = False
    cse: bool = True
    guard: GuardLimits = field(default_factory=GuardLimits)


def _path_ref(t: dict[str, Any], key: str, path: Path, name: str) -> Path:
    ref = get_str(t, key, path=path, name=name)
    target = (path.parent / ref).resolve()
    if not target.is_file():
        raise ModelFileError(f"{path}: [{name}] {key}: file {target} not found")
    return target


def load_codegen_config(path: str | Path) -> CodegenConfig:
    """Read a code-generation configuration (``models/codegen.toml``); paths are relative to the file.

    Tables: ``[controller] scenario``, ``[actuation] file``, ``[observer] config, model``, ``[rls]
    forgetting, rows``, ``[codegen] precision, avoid_stack, cse``, ``[guard]`` (the :class:`GuardLimits`
    fields with units in their names).
    """
    path = Path(path)
    doc = read_toml(path)
    require_keys(
        doc,
        path=path,
        name="",
        required=("controller", "actuation", "observer"),
        optional=("rls", "codegen", "guard"),
    )
    require_keys(doc["controller"], path=path, name="controller", required=("scenario",))
    require_keys(doc["actuation"], path=path, name="actuation", required=("file",))
    require_keys(doc["observer"], path=path, name="observer", required=("config", "model"))
    rls = doc.get("rls", {})
    require_keys(rls, path=path, name="rls", required=(), optional=("forgetting", "rows"))
    cg = doc.get("codegen", {})
    require_keys(cg, path=path, name="codegen", required=(), optional=("precision", "avoid_stack", "cse"))
    gd = doc.get("guard", {})
    keys = {
        "position_m": "position_limit_m",
        "attitude_angle_rad": "attitude_angle_limit_rad",
        "quaternion_norm_tolerance": "quaternion_norm_tolerance",
        "force_N": "force_limit_N",
        "torque_Nm": "torque_limit_Nm",
    }
    require_keys(gd, path=path, name="guard", required=(), optional=tuple(keys.values()))
    defaults = GuardLimits()
    try:
        guard = GuardLimits(
            **{
                f: get_float(gd, k, path=path, name="guard", default=getattr(defaults, f), positive=True)
                for f, k in keys.items()
            }
        )
    except ValueError as exc:
        raise ModelFileError(f"{path}: [guard] {exc}") from None
    forgetting = get_float(rls, "forgetting", path=path, name="rls", default=0.9999, positive=True)
    if forgetting > 1:
        raise ModelFileError(f"{path}: [rls] forgetting: expected a number in (0, 1], got {forgetting!r}")
    rows = rls.get("rows", 6)
    if isinstance(rows, bool) or not isinstance(rows, int) or rows < 1:
        raise ModelFileError(f"{path}: [rls] rows: expected an integer >= 1, got {rows!r}")
    return CodegenConfig(
        source=path.resolve(),
        scenario=_path_ref(doc["controller"], "scenario", path, "controller"),
        actuation=_path_ref(doc["actuation"], "file", path, "actuation"),
        observer_config=_path_ref(doc["observer"], "config", path, "observer"),
        observer_flotor=_path_ref(doc["observer"], "model", path, "observer"),
        forgetting=forgetting,
        rls_rows=rows,
        precision=get_str(cg, "precision", path=path, name="codegen", default="double", choices=PRECISIONS),
        avoid_stack=get_bool(cg, "avoid_stack", path=path, name="codegen", default=False),
        cse=get_bool(cg, "cse", path=path, name="codegen", default=True),
        guard=guard,
    )
