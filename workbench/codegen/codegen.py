"""Generated C for the 500 Hz loop: CasADi code generation, manifest, build and software-in-the-loop helpers.

From a :class:`~workbench.model.controller.ControllerModel` and the coil actuation map this module builds three
named :class:`casadi.Function`\\ s and generates C for them with :class:`casadi.CodeGenerator`:

* ``maglev_step`` -- one guarded control step ``(state, position, attitude, wrench_prev, t) -> (wrench,
  currents, state_next, signals, fault, saturated)``: the controller's step composed with
  ``currents_from_wrench`` behind an input guard (see :func:`guarded_step`);
* ``maglev_observer`` -- the force/torque estimators alone
  (:func:`workbench.estimation.observers.build_estimator_update`);
* ``maglev_rls`` -- one recursive-least-squares update of the inertial parameters (:func:`rls_update`),
  the update of :class:`workbench.identification.RecursiveLeastSquares` in square-root form (it carries a
  square root of the covariance, so single precision is safe).

All three are generated after common-subexpression elimination (exact; ``[codegen] cse``).

The generated functions take their work memory from the caller (CasADi's ``arg/res/iw/w`` convention, no
``with_mem`` static pool) and keep no state between calls; the handwritten C API in ``templates/``
(``maglev_controller.h``: a struct holding one instance, ``mlv_init``/``mlv_step``/``mlv_reset``) wraps them.
Two post-processing edits make CasADi's output pass ``-std=c99 -Wall -Wextra -Werror -pedantic`` in both
precisions: ``(void)`` casts for the parameters CasADi leaves unused, and its two inline literals
``(2.*x)``/``(1./x)`` written in ``casadi_real``, and the math functions called through ``MLV_M(sqrt)``
(``sqrtf`` in single precision), so single precision does no double arithmetic (the ARM build checks it
with ``-Wdouble-promotion``).

Output layout (``build/codegen/`` by default): one ``.c``/``.h`` pair per generated function
(``maglev_step.c`` ..., each with its own symbol prefix, so they compile in parallel; ``maglev_model.h``
includes them all), a ``Makefile`` building a static library (and a shared one for SIL, sanitizer builds,
an ARM cross build, a tuned build with ``ARCH=``), and ``manifest.json`` (inputs, outputs, sizes, options,
the SHA-256 of the models), so an unchanged model is not regenerated.

Speed (issue #6: a full step within 2 us): the step is generated from SX after common-subexpression
elimination (for the RCC loop with observers it removes a quarter of the operations, mostly the CF4
stages of the torque observer that share an interpolated attitude), and built with ``-O2``; ``make
ARCH=-march=x86-64-v3`` (:data:`TUNED_ARCH`) saves another ~20 % of the instructions with the same results.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import logging
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from workbench.core.model_files import ModelFileError, get_bool, get_float, get_str, read_toml, require_keys
from workbench.core.resources import templates_dir
from workbench.core.tolerances import QUATERNION_NORM_REJECT
from workbench.model.actuation import ActuationModel, load_actuation
from workbench.model.controller import STEP_INPUTS, ControllerModel

__all__ = [
    "API_INPUTS",
    "API_OUTPUTS",
    "FAULT_BITS",
    "FUNCTION_NAMES",
    "PRECISIONS",
    "RLS_SINGLE_PRIOR",
    "STEP_OUTPUTS",
    "TUNED_ARCH",
    "CFunction",
    "CLibrary",
    "CodegenConfig",
    "CodegenError",
    "ControllerInstance",
    "GeneratedModels",
    "GuardLimits",
    "SingleCheck",
    "api_records",
    "arm_size",
    "build_library",
    "build_models",
    "controller_states",
    "double_error",
    "generate",
    "guarded_controller_model",
    "guarded_step",
    "load_codegen_config",
    "random_step_inputs",
    "reference_outputs",
    "reference_trajectory",
    "rls_data",
    "rls_initial_sqrt",
    "rls_update",
    "run_closed_loop_c",
    "run_driver",
    "sil_observer_inputs",
    "sil_rls_inputs",
    "sil_step_inputs",
    "single_check",
    "to_single",
]

log = logging.getLogger(__name__)

_CASADI_VERSION: str = getattr(ca, "__version__", "unknown")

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
#: Record layout of the C API as seen by :meth:`ControllerInstance.step` and the SIL driver's ``api`` mode.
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
#: Target flags of the tuned x86-64 build (``make ARCH=...``): the x86-64-v3 level (AVX2; any x86-64 CPU
#: since 2013-2015). VEX three-operand arithmetic saves the register copies of SSE2 code; with
#: ``-ffp-contract=off`` the results are the same numbers as the baseline build. (Not ``-march=native``:
#: valgrind cannot run the AVX-512 code it may emit, so the instruction count would be lost.)
TUNED_ARCH = "-march=x86-64-v3"
#: Version of this generator's output format (part of the model hash).
GENERATOR_VERSION = 2


class CodegenError(RuntimeError):
    """Code generation or a build failed (the message names the step and includes the tool's output)."""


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


# ----------------------------------------------------------------------------------------- symbolic models


def _all(conds: list[Any]) -> Any:
    out: Any = ca.SX(1)
    for c in conds:
        out = ca.logic_and(out, c)
    return out


def _bounded(v: Any, limit: float) -> Any:
    """1 where every entry of ``v`` has magnitude <= ``limit`` (0 for NaN: comparisons with NaN are false)."""
    return _all([ca.fabs(v[i]) <= limit for i in range(v.numel())])


def _finite(v: Any) -> Any:
    return _all([ca.fabs(v[i]) < FINITE_LIMIT for i in range(v.numel())])


def _as_sx(f: ca.Function) -> ca.Function:
    """An SX form of ``f`` (code generation and the rounding analysis work on SX)."""
    return f if f.is_a("SXFunction") else f.expand()


def guarded_step(
    controller: ControllerModel,
    actuation: ActuationModel,
    limits: GuardLimits,
    name: str = "maglev_step",
) -> ca.Function:
    """The controller's step behind an input guard, composed with the coil actuation map.

    ``(state, position, attitude, wrench_prev, t) -> (wrench, currents, state_next, signals, fault,
    saturated)``.

    * The attitude is renormalised before the controller sees it.
    * Input fault (bits of :data:`FAULT_BITS`): a non-finite position, attitude, applied wrench or ``t``
      (bit 1); a position coordinate, rotation angle, quaternion norm or wrench component beyond ``limits``
      (bit 2); a non-finite controller state (bit 8). The controller is then evaluated on safe nominal
      values (zero position, identity attitude, zero wrench; the initial state for a bad state), so no
      NaN enters the arithmetic.
    * Output fault: a non-finite wrench, current, next state or signal (bit 4).
    * On any fault: zero wrench, zero currents, zero signals, and the state is held (reset to the
      controller's initial state if it was not finite).
    * Otherwise ``currents = B^-1 wrench`` clipped to the coils' current limits, ``saturated`` = 1 when
      clipped.
    """
    step = _as_sx(controller.step)
    n, m = controller.n_state, int(step.size1_out(2))
    x0 = ca.DM(controller.initial_state)
    s = ca.SX.sym("state", n)
    p = ca.SX.sym("position", 3)
    q = ca.SX.sym("attitude", 4)
    w = ca.SX.sym("wrench_prev", 6)
    t = ca.SX.sym("t", 1)

    finite_in = _all([_finite(p), _finite(q), _finite(w), _finite(t)])
    nq2 = ca.sumsqr(q)
    tol = limits.quaternion_norm_tolerance
    q_norm_ok = ca.logic_and(nq2 >= (1 - tol) ** 2, nq2 <= (1 + tol) ** 2)
    # |q0| / |q| >= cos(angle/2), squared to avoid the square root (q and -q are the same attitude).
    cos_half = float(np.cos(limits.attitude_angle_rad / 2))
    angle_ok = q[0] * q[0] >= cos_half**2 * nq2
    range_ok = _all(
        [
            _bounded(p, limits.position_m),
            q_norm_ok,
            angle_ok,
            _bounded(w[0:3], limits.force_N),
            _bounded(w[3:6], limits.torque_Nm),
        ]
    )
    in_ok = ca.logic_and(finite_in, range_ok)
    state_ok = _finite(s)
    use = ca.logic_and(in_ok, state_ok)
    q_norm = ca.sqrt(ca.if_else(use, nq2, 1))
    p_use = ca.if_else(use, p, ca.DM.zeros(3))
    q_use = ca.if_else(use, q / q_norm, ca.DM([1, 0, 0, 0]))
    w_use = ca.if_else(use, w, ca.DM.zeros(6))
    t_use = ca.if_else(finite_in, t, 0)
    s_use = ca.if_else(state_ok, s, x0)

    u, s_next, sig = step(s_use, p_use, q_use, w_use, t_use)
    cfw = _as_sx(actuation.currents_from_wrench)
    i_raw = cfw(u)
    out_ok = _all([_finite(u), _finite(i_raw), _finite(s_next), _finite(sig) if m else ca.SX(1)])
    good = ca.logic_and(use, out_ok)
    i_max = ca.DM(actuation.current_limits)
    i_clip = ca.fmin(ca.fmax(i_raw, -i_max), i_max)
    clipped = ca.logic_not(_all([ca.fabs(i_raw[j]) <= actuation.current_limits[j] for j in range(6)]))
    fault = (
        FAULT_BITS["nonfinite_input"] * ca.logic_not(finite_in)
        + FAULT_BITS["range_input"] * ca.logic_and(finite_in, ca.logic_not(range_ok))
        + FAULT_BITS["nonfinite_output"] * ca.logic_and(use, ca.logic_not(out_ok))
        + FAULT_BITS["state"] * ca.logic_not(state_ok)
    )
    held = ca.if_else(state_ok, s, x0)
    return ca.Function(
        name,
        [s, p, q, w, t],
        [
            ca.if_else(good, u, ca.DM.zeros(6)),
            ca.if_else(good, i_clip, ca.DM.zeros(6)),
            ca.if_else(good, s_next, held),
            ca.if_else(good, sig, ca.DM.zeros(m)) if m else ca.SX(0, 1),
            fault,
            ca.logic_and(good, clipped),
        ],
        list(STEP_INPUTS),
        list(STEP_OUTPUTS),
    )


def guarded_controller_model(controller: ControllerModel, step: ca.Function) -> ControllerModel:
    """The guarded step (:func:`guarded_step`) as a :class:`ControllerModel` for the simulator.

    Its signals are the controller's, then ``currents`` (6), ``fault`` (1) and ``saturated`` (1).
    """
    s, p, q, w, t = (ca.SX.sym(n, step.size1_in(i)) for i, n in enumerate(STEP_INPUTS))
    u, i, x, sig, fault, sat = step(s, p, q, w, t)
    fname = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", controller.name)).strip("_") or "controller"
    f = ca.Function(
        f"{fname}_guarded",
        [s, p, q, w, t],
        [u, x, ca.vertcat(sig, i, fault, sat)],
        list(STEP_INPUTS),
        ["wrench", "state_next", "signals"],
    )
    names = (*controller.signal_names, ("currents", 6), ("fault", 1), ("saturated", 1))
    return ControllerModel.create(f"{controller.name}_guarded", f, controller.initial_state, names)


def rls_update(forgetting: float, rows: int = 6, name: str = "maglev_rls") -> ca.Function:
    """One recursive-least-squares update in square-root (array) form.

    ``(theta[10], covariance_sqrt[10x10], A[rows x 10], y[rows]) -> (theta_next, covariance_sqrt_next)``.
    ``theta`` is SI (kg, kg m, kg m^2 as in :attr:`workbench.model.rigid_body.FlotorParams.theta`);
    ``covariance_sqrt`` is a square root ``F`` (any square matrix with ``F F^T = P``) of the covariance
    ``P`` of the *scaled* parameters (kg, kg L, kg L^2 with :data:`workbench.identification.TORQUE_LENGTH_M`)
    that :class:`workbench.identification.RecursiveLeastSquares` stores; start from
    :func:`rls_initial_sqrt`. ``A`` and ``y`` are one block of weighted regressor rows and wrench, SI.

    In exact arithmetic this is the class's update (``S = lam I + A P A^T``, ``K = P A^T S^-1``, ``theta +=
    K (y - A theta)``, ``P = (P - K A P) / lam``). It is computed without forming ``P`` or ``S``
    (the array algorithm of Sayed and Kailath, 1994): Givens rotations from the right reduce the pre-array
    to a lower block-triangular post-array::

        [ sqrt(lam) I   A F ]  Theta  =  [ X  0 ]      X X^T = S,   G = P A^T X^-T,
        [     0          F  ]            [ G  Y ]      Y Y^T = P - P A^T S^-1 A P,

    so ``K = G X^-1`` (one forward substitution with the triangular ``X``) and ``F_next = Y / sqrt(lam)``.
    Rotations are orthogonal, so rounding errors are not amplified by the conditioning of ``S`` (the
    covariance form is: with the 1e6 prior, ``S = lam I + A P A^T`` cancels catastrophically in single
    precision). No comparison or sign choice occurs: the pivot ``X_ii >= sqrt(lam)`` is positive, so every
    rotation is well defined and the same operations run for every input. In single precision start from
    the prior :data:`RLS_SINGLE_PRIOR` (the diffuse 1e6 prior of the class is too wide for the first
    update, see there); the double-precision update reproduces the class with any prior.

    The result is an MX function calling small SX functions (pre-array, one rotation per pivot row,
    post-array): the generated C loops over calls instead of unrolling 60 rotations, which keeps it small
    and quick to compile. Its expansion (``f.expand()``, used by the rounding-error bound) performs the
    same operations in the same order.
    """
    from workbench.identification.identification import _PARAM_SCALE  # the class's scaling, not a copy of it

    if not 0 < forgetting <= 1:
        raise ValueError(f"rls_update: forgetting factor must lie in (0, 1], got {forgetting!r}")
    if rows < 1:
        raise ValueError(f"rls_update: rows must be >= 1, got {rows!r}")
    n = 10
    N = rows + n
    root = float(np.sqrt(forgetting))
    scale = ca.DM(_PARAM_SCALE)
    # Pre-array columns rows..rows+n-1 ([A F; F]) and the residual, in scaled parameters.
    th_s, F_s, A_s, y_s = (
        ca.SX.sym("theta", n),
        ca.SX.sym("F", n, n),
        ca.SX.sym("A", rows, n),
        ca.SX.sym("y", rows),
    )
    As = A_s @ ca.diag(scale)
    pre = ca.Function(
        f"{name}_pre",
        [th_s, F_s, A_s, y_s],
        [ca.vertcat(As @ F_s, F_s), y_s - As @ (th_s / scale)],
        ["theta", "F", "A", "y"],
        ["columns", "residual"],
    )
    # Rotation of columns (ci, cj) zeroing cj[i] against the pivot ci[i] > 0. Entries above i are zero in
    # both columns (they stay zero: c 0 + s 0 = 0).
    rot = []
    for i in range(rows):
        ci, cj = ca.SX.sym("ci", N), ca.SX.sym("cj", N)
        rho = ca.sqrt(ci[i] * ci[i] + cj[i] * cj[i])
        c, s = ci[i] / rho, cj[i] / rho
        ni = ca.vertcat(ci[:i], rho, c * ci[i + 1 :] + s * cj[i + 1 :])
        nj = ca.vertcat(cj[:i], 0, c * cj[i + 1 :] - s * ci[i + 1 :])
        rot.append(ca.Function(f"{name}_rot{i}", [ci, cj], [ni, nj], ["ci", "cj"], ["ci_next", "cj_next"]))
    # Post-array: K = G X^-1 by forward substitution, theta update, F_next.
    C = ca.SX.sym("post", N, N)
    e = ca.SX.sym("residual", rows)
    th2 = ca.SX.sym("theta", n)
    z: list[Any] = []
    for i in range(rows):  # X z = e, X = C[0:rows, 0:rows] lower triangular
        z.append((e[i] - sum((C[i, k] * z[k] for k in range(i)), ca.SX(0))) / C[i, i])
    th_next = (th2 / scale + C[rows:, 0:rows] @ ca.vertcat(*z)) * scale
    post = ca.Function(
        f"{name}_post",
        [C, e, th2],
        [th_next, C[rows:, rows:] / root],
        ["post", "residual", "theta"],
        ["theta_next", "F_next"],
    )

    theta = ca.MX.sym("theta", n)
    F = ca.MX.sym("covariance_sqrt", n, n)
    A = ca.MX.sym("A", rows, n)
    y = ca.MX.sym("y", rows)
    right, res = pre(theta, F, A, y)
    cols = [ca.MX(ca.DM([root if k == j else 0.0 for k in range(N)])) for j in range(rows)]
    cols += [right[:, j] for j in range(n)]
    for i in range(rows):
        for j in range(rows, N):
            cols[i], cols[j] = rot[i](cols[i], cols[j])
    th_next_mx, F_next = post(ca.horzcat(*cols), res, theta)
    return ca.Function(
        name,
        [theta, F, A, y],
        [th_next_mx, F_next],
        ["theta", "covariance_sqrt", "A", "y"],
        ["theta_next", "covariance_sqrt_next"],
    )


#: Prior covariance ``p0`` (``P = p0 I``, scaled parameters) for the RLS in single precision. The class's
#: diffuse 1e6 prior leaves the *first* update without a finite single-precision error bound on about 1.6 %
#: of random regressor blocks (``X`` spans 1e5 in magnitude and its smallest pivot drowns in the rounding
#: of the largest entries); with ``p0 <= 1e3`` none of 20,000 lacks one, and with 1e2 the bound is below
#: 1 % of the parameters. 1e2 (prior standard deviation 10 in kg, kg L, kg L^2, far above any parameter of
#: the flotor, whose scaled values are below 1) is still uninformative after a few samples.
RLS_SINGLE_PRIOR = 1e2


def rls_initial_sqrt(initial_covariance: float = 1e6) -> np.ndarray:
    """The square root ``sqrt(p0) I`` of the prior ``P = p0 I`` of :class:`RecursiveLeastSquares` (10x10)."""
    if not (np.isfinite(initial_covariance) and initial_covariance > 0):
        raise ValueError(f"rls_initial_sqrt: initial_covariance must be > 0, got {initial_covariance!r}")
    return np.eye(10) * float(np.sqrt(initial_covariance))


def _renamed(f: ca.Function, name: str, cse: bool = False) -> ca.Function:
    """``f`` as an SX function called ``name`` (the C symbol), same inputs and outputs.

    ``cse``: merge repeated subexpressions (CasADi's common-subexpression elimination, CasADi >= 3.6).
    Only operations with the same operands are merged, so every output is the same floating-point
    number as before, computed once; e.g. the observer's CF4 stages at the same time share the rotation
    and inertia of the interpolated attitude.
    """
    g = _as_sx(f)
    ins = g.sx_in()
    outs: Any = g(*ins)
    outs = list(outs) if isinstance(outs, list | tuple) else [outs]
    opts = {"cse": True} if cse else {}
    return ca.Function(name, ins, outs, g.name_in(), g.name_out(), opts)


@dataclass(frozen=True)
class GeneratedModels:
    """The three functions that are generated, and what they were built from."""

    step: ca.Function
    observer: ca.Function
    rls: ca.Function
    controller: ControllerModel
    actuation: ActuationModel
    rate_hz: float
    estimator: Any = None

    @property
    def functions(self) -> tuple[ca.Function, ...]:
        """In :data:`FUNCTION_NAMES` order."""
        return (self.step, self.observer, self.rls)

    def model_hash(self, precision: str, options: dict[str, Any]) -> str:
        """SHA-256 of everything the output depends on: the functions, options, templates and versions."""
        h = hashlib.sha256()
        for f in self.functions:
            h.update(f.serialize().encode())
        h.update(json.dumps({"precision": precision, "options": options, "rate_hz": self.rate_hz}).encode())
        h.update(f"casadi {_CASADI_VERSION} generator {GENERATOR_VERSION}".encode())
        for name in TEMPLATE_FILES:
            h.update(_template(name).encode())
        h.update(json.dumps([list(x) for x in self.controller.signal_names]).encode())
        h.update(np.asarray(self.controller.initial_state, dtype=float).tobytes())
        return h.hexdigest()


def build_models(cfg: CodegenConfig) -> GeneratedModels:
    """Build the generated functions from a configuration.

    The step is whatever the scenario's controller composes (e.g. the RCC law with its in-step observers),
    behind :func:`guarded_step`. With ``cfg.cse`` each function is passed through CasADi's
    common-subexpression elimination (:func:`_renamed`), which leaves every output bit-identical.
    """
    from workbench.estimation.observers import EstimatorModel, build_estimator_update, load_observer_config
    from workbench.model.rigid_body import load_flotor
    from workbench.simulation.scenario import load_scenario

    scn = load_scenario(cfg.scenario)
    act = load_actuation(cfg.actuation)
    ctrl = scn.controller
    step = _renamed(guarded_step(ctrl, act, cfg.guard), "maglev_step", cse=cfg.cse)
    est = EstimatorModel(load_flotor(cfg.observer_flotor), load_observer_config(cfg.observer_config))
    observer = _renamed(build_estimator_update(est), "maglev_observer", cse=cfg.cse)
    rls = rls_update(cfg.forgetting, cfg.rls_rows)  # MX calling SX rotations (see rls_update)
    return GeneratedModels(step, observer, rls, ctrl, act, scn.rate_hz, est)


# ------------------------------------------------------------------------------------------ generation


def _template(name: str) -> str:
    return (templates_dir() / name).read_text()


_UNUSED = re.compile(
    r"^(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
    r"casadi_real\* w, int mem\) \{)$",
    re.M,
)
_RELEASE = re.compile(r"^(CASADI_SYMBOL_EXPORT void \w+_release\(int mem\) \{)$", re.M)


_MATH = re.compile(
    r"(?<![\w.])(sqrt|sin|cos|tan|asin|acos|atan|atan2|exp|log|pow|fabs|floor|ceil|fmod|fmin|fmax|copysign|"
    r"erf|tanh|sinh|cosh|asinh|acosh|atanh|log1p|expm1|hypot|cbrt|round|trunc)\("
)


def _real_header(precision: str) -> str:
    """``maglev_real.h``: precision selection (``MLV_SINGLE``/``MLV_DOUBLE``) and the math-function map."""
    default = "MLV_SINGLE" if precision == "single" else "MLV_DOUBLE"
    return f"""/* maglev_real.h -- generated by workbench.codegen: the precision of the generated code.
 * Build with -DMLV_SINGLE (casadi_real = float, float math functions) or -DMLV_DOUBLE; default {default}.
 * MLV_M(sqrt) is sqrtf in single precision, so no double arithmetic is left (C99 has no portable
 * alternative: <tgmath.h> of newlib needs complex long double functions). */
#ifndef MAGLEV_REAL_H
#define MAGLEV_REAL_H
#if !defined(MLV_SINGLE) && !defined(MLV_DOUBLE)
#define {default}
#endif
#if defined(MLV_SINGLE) && defined(MLV_DOUBLE)
#error "define only one of MLV_SINGLE and MLV_DOUBLE"
#endif
#ifndef casadi_real
#ifdef MLV_SINGLE
#define casadi_real float
#else
#define casadi_real double
#endif
#endif
#ifdef MLV_SINGLE
#define MLV_M(fn) fn##f
#else
#define MLV_M(fn) fn
#endif
#endif /* MAGLEV_REAL_H */
"""


def _postprocess(src: str) -> str:
    """Make CasADi's C (one generated function) pass the project's warning flags in both precisions.

    See the module docstring.
    """
    src, n_f = _UNUSED.subn(r"\1\n  (void)arg; (void)res; (void)iw; (void)w; (void)mem;", src)
    src, n_r = _RELEASE.subn(r"\1\n  (void)mem;", src)
    if n_f < 1 or n_r != 1:
        raise CodegenError(
            f"post-processing CasADi {_CASADI_VERSION} output: expected >= 1 function body and 1 release "
            f"function, found {n_f} and {n_r} (the generated code's layout changed; update "
            "workbench.codegen._postprocess)"
        )
    src = src.replace("(2.*", "((casadi_real)2*").replace("(1./", "((casadi_real)1/")
    src = _MATH.sub(lambda m: f"MLV_M({m.group(1)})(", src)
    # A mismatch of casadi_real and MLV_SINGLE (e.g. -Dcasadi_real=float alone) is a compile error.
    check = (
        "\n/* casadi_real must match the math functions chosen by MLV_SINGLE / MLV_DOUBLE. */\n"
        "typedef char maglev_precision_check[\n"
        "  sizeof(MLV_M(sqrt)((casadi_real)1)) == sizeof(casadi_real) ? 1 : -1];\n"
    )
    marker = "/* Add prefix to internal symbols */"
    if marker not in src:
        raise CodegenError(f"post-processing: marker {marker!r} not found in the generated code")
    return src.replace(marker, check + "\n" + marker, 1)


def _c_list(values: Any) -> str:
    return "{" + ", ".join(f"{float(v):.17g}" for v in np.asarray(values, dtype=float).ravel()) + "}"


def _config_header(models: GeneratedModels, limits: GuardLimits) -> str:
    ctrl = models.controller
    lines = [
        "/* maglev_config.h -- generated by workbench.codegen: sizes, signal layout and limits. */",
        "#ifndef MAGLEV_CONFIG_H",
        "#define MAGLEV_CONFIG_H",
        "",
        '#include "maglev_model.h"',
        "",
        f'#define MLV_CONTROLLER_NAME "{ctrl.name}"',
        f"#define MLV_RATE_HZ {models.rate_hz:.17g}",
        f"#define MLV_N_STATE {ctrl.n_state}",
        f"#define MLV_N_SIGNALS {int(models.step.size1_out(3))}",
        f"#define MLV_INITIAL_STATE {_c_list(ctrl.initial_state)}",
        "/* Input guard (values are documentation: the limits are compiled into maglev_step). */",
        f"#define MLV_LIMIT_POSITION_M {limits.position_m:.17g}",
        f"#define MLV_LIMIT_ATTITUDE_ANGLE_RAD {limits.attitude_angle_rad:.17g}",
        f"#define MLV_LIMIT_QUATERNION_NORM_TOL {limits.quaternion_norm_tolerance:.17g}",
        f"#define MLV_LIMIT_FORCE_N {limits.force_N:.17g}",
        f"#define MLV_LIMIT_TORQUE_NM {limits.torque_Nm:.17g}",
        f"#define MLV_CURRENT_LIMITS_A {_c_list(models.actuation.current_limits)}",
        "/* Signals: offset and length of each named block in mlv_output.signals. */",
    ]
    off = 0
    for name, k in ctrl.signal_names:
        macro = re.sub(r"[^A-Za-z0-9]", "_", name).upper()
        lines += [f"#define MLV_SIGNAL_{macro} {off}", f"#define MLV_SIGNAL_{macro}_LEN {k}"]
        off += k
    lines += ["", "#endif /* MAGLEV_CONFIG_H */", ""]
    return "\n".join(lines)


def _io(f: ca.Function) -> dict[str, Any]:
    return {
        "inputs": [{"name": f.name_in(i), "shape": [f.size1_in(i), f.size2_in(i)]} for i in range(f.n_in())],
        "outputs": [
            {"name": f.name_out(i), "shape": [f.size1_out(i), f.size2_out(i)]} for i in range(f.n_out())
        ],
        "sz_arg": int(f.sz_arg()),
        "sz_res": int(f.sz_res()),
        "sz_iw": int(f.sz_iw()),
        "sz_w": int(f.sz_w()),
        "n_instructions": int(_as_sx(f).n_instructions()),  # SX operations (an MX function expanded)
    }


def generate(
    models: GeneratedModels,
    out_dir: str | Path,
    precision: str = "double",
    *,
    avoid_stack: bool = False,
    limits: GuardLimits | None = None,
    force: bool = False,
) -> dict[str, Any]:
    """Write the C sources, the Makefile and ``manifest.json`` to ``out_dir``; return the manifest.

    Nothing is rewritten when ``manifest.json`` already records the same model hash and every listed
    file is present (``manifest["regenerated"]`` says which happened), unless ``force``.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"generate: precision must be one of {tuple(PRECISIONS)}, got {precision!r}")
    limits = limits if limits is not None else GuardLimits()
    out = Path(out_dir)
    options: dict[str, Any] = {
        "with_header": True,
        "casadi_real": PRECISIONS[precision],
        "casadi_int": "int",
        "with_mem": False,
        "include_math": False,
        "avoid_stack": bool(avoid_stack),
        "verbose": False,
    }
    guard = {k: getattr(limits, k) for k in GuardLimits.__dataclass_fields__}
    digest = models.model_hash(precision, {**options, "guard": guard})
    manifest_path = out / "manifest.json"
    names = [f.name() for f in models.functions]
    files = [
        *[f"{n}.{ext}" for n in names for ext in ("c", "h")],
        "maglev_model.h",
        "maglev_real.h",
        "maglev_config.h",
        *TEMPLATE_FILES,
    ]
    if not force and manifest_path.is_file():
        old = json.loads(manifest_path.read_text())
        if old.get("model_hash") == digest and all((out / f).is_file() for f in old.get("files", [])):
            log.info("codegen: %s is up to date (model hash %s)", out, digest[:12])
            return {**old, "regenerated": False}
    out.mkdir(parents=True, exist_ok=True)
    texts: dict[str, str] = {}
    with tempfile.TemporaryDirectory(dir=out) as tmp:
        # One source file per function (own symbol prefix): they compile in parallel (make -j).
        for f in models.functions:
            gen = ca.CodeGenerator(f"{f.name()}.c", {**options, "prefix": f"{f.name()}_"})
            gen.add_include("maglev_real.h", True)
            gen.add_include("math.h")
            gen.add(f)
            gen.generate(tmp + os.sep)
            texts[f"{f.name()}.c"] = _postprocess((Path(tmp) / f"{f.name()}.c").read_text())
            texts[f"{f.name()}.h"] = '#include "maglev_real.h"\n' + (Path(tmp) / f"{f.name()}.h").read_text()
        texts["maglev_model.h"] = (
            "/* maglev_model.h -- generated by workbench.codegen: the generated functions. */\n"
            "#ifndef MAGLEV_MODEL_H\n#define MAGLEV_MODEL_H\n"
            + "".join(f'#include "{n}.h"\n' for n in names)
            + "#endif /* MAGLEV_MODEL_H */\n"
        )
        texts["maglev_real.h"] = _real_header(precision)
        texts["maglev_config.h"] = _config_header(models, limits)
        for name in TEMPLATE_FILES:
            text = _template(name)
            if name == "Makefile":
                text = text.replace("@PRECISION@", precision).replace("@GENERATED@", " ".join(names))
            texts[name] = text
        for name, text in texts.items():
            (Path(tmp) / (name + ".new")).write_text(text)
            os.replace(Path(tmp) / (name + ".new"), out / name)
    manifest = {
        "generator": f"workbench.codegen {GENERATOR_VERSION}",
        "casadi_version": _CASADI_VERSION,
        "model_hash": digest,
        "precision": precision,
        "casadi_real": PRECISIONS[precision],
        "options": options,
        "guard": guard,
        "controller": models.controller.name,
        "rate_hz": models.rate_hz,
        "n_state": models.controller.n_state,
        "initial_state": np.asarray(models.controller.initial_state, dtype=float).tolist(),
        "signals": [[n, k] for n, k in models.controller.signal_names],
        "fault_bits": {**FAULT_BITS, "internal": 16},
        "current_limits_A": models.actuation.current_limits.tolist(),
        "functions": {f.name(): {**_io(f), "c_bytes": len(texts[f"{f.name()}.c"])} for f in models.functions},
        "files": files,
    }
    tmpm = manifest_path.with_suffix(".json.tmp")
    tmpm.write_text(json.dumps(manifest, indent=2) + "\n")
    os.replace(tmpm, manifest_path)
    log.info("codegen: wrote %s (model hash %s)", out, digest[:12])
    return {**manifest, "regenerated": True}


# ----------------------------------------------------------------------------------------------- building


def _run(cmd: list[str], cwd: Path | None = None, what: str = "") -> subprocess.CompletedProcess[str]:
    log.info("%s: %s", what or "run", " ".join(cmd))
    res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise CodegenError(
            f"{what or cmd[0]} failed (exit {res.returncode}): {' '.join(cmd)}\n{res.stdout}\n{res.stderr}"
        )
    return res


def build_library(
    out_dir: str | Path,
    target: str = "shared",
    precision: str = "double",
    *,
    cc: str | None = None,
    sanitize: str | None = None,
    build_dir: str | None = None,
    arch: str = "",
) -> Path:
    """Build ``target`` (``lib``, ``shared``, ``example``, ``bench``, ``driver``) with the generated Makefile.

    Returns the path of the built file. ``cc`` defaults to ``$CC`` or gcc; ``sanitize`` is a
    ``-fsanitize=`` list (e.g. ``"address,undefined"``); ``arch`` extra target flags (the Makefile's
    ``ARCH``, e.g. :data:`TUNED_ARCH`); ``build_dir`` (relative to ``out_dir``) defaults to
    ``build-<precision>-<cc>[-<arch>][-san]``.
    """
    out = Path(out_dir)
    if shutil.which("make") is None:
        raise CodegenError("build_library: 'make' is not on PATH")
    cc = cc or os.environ.get("CC") or "gcc"
    if shutil.which(cc) is None:
        raise CodegenError(f"build_library: C compiler {cc!r} is not on PATH")
    if build_dir is None:
        tag = re.sub(r"[^A-Za-z0-9]+", "_", arch).strip("_")
        build_dir = (
            f"build-{precision}-{Path(cc).name}" + (f"-{tag}" if tag else "") + ("-san" if sanitize else "")
        )
    products = {
        "lib": "libmaglev.a",
        "shared": "libmaglev.so",
        "example": "example",
        "bench": "bench",
        "driver": "sil_driver",
    }
    if target not in products:
        raise ValueError(f"build_library: target must be one of {tuple(products)}, got {target!r}")
    cmd = ["make", "-s", _jobs(), target, f"PRECISION={precision}", f"CC={cc}", f"BUILD={build_dir}"]
    if sanitize:
        cmd.append(f"SANITIZE={sanitize}")
    if arch:
        cmd.append(f"ARCH={arch}")
    _run(cmd, cwd=out, what=f"building {target} ({precision}, {cc})")
    return out / build_dir / products[target]


def _jobs() -> str:
    """``-jN`` for make: the generated functions are separate files (at most four objects)."""
    return f"-j{max(1, min(4, os.cpu_count() or 1))}"


def arm_size(out_dir: str | Path) -> dict[str, Any]:
    """Cross-compile the library for a Cortex-M4F (single precision) and return its sizes in bytes.

    ``text``, ``data``, ``bss`` (totals), ``max_stack_frame`` (largest frame of any function, from
    ``-fstack-usage``) and ``objects`` (``{object file: text bytes}``).
    """
    out = Path(out_dir)
    res = _run(["make", "-s", _jobs(), "arm"], cwd=out, what="cross-compiling for Cortex-M4F")
    lines = [ln.split() for ln in res.stdout.splitlines()]
    total = [ln for ln in lines if ln and ln[-1] == "(TOTALS)"]
    if not total:
        raise CodegenError(f"arm-none-eabi-size printed no totals:\n{res.stdout}")
    objects = {
        ln[5].split("(ex ")[0].strip(): int(ln[0])
        for ln in lines
        if len(ln) >= 6 and ln[0].isdigit() and ln[-1] != "(TOTALS)"
    }
    text, data, bss = (int(v) for v in total[0][:3])
    stack = 0
    for su in (out / "build-arm").glob("*.su"):
        for ln in su.read_text().splitlines():
            parts = ln.split("\t")
            if len(parts) >= 2 and parts[1].isdigit():
                stack = max(stack, int(parts[1]))
    return {"text": text, "data": data, "bss": bss, "max_stack_frame": stack, "objects": objects}


# ---------------------------------------------------------------------------------------- ctypes (SIL)


class CFunction:
    """A generated function of a loaded library, called with NumPy arrays (CasADi's C calling convention).

    The work arrays are sized from the function's own ``*_work``; inputs are column-major as in CasADi.
    """

    def __init__(self, lib: ctypes.CDLL, name: str, real: type[ctypes._SimpleCData]) -> None:
        self.name = name
        self._real = real
        self._dtype = np.float64 if real is ctypes.c_double else np.float32
        f = getattr(lib, name)
        it = ctypes.c_int
        f.restype = it
        self._f = f
        for suffix, res in (("n_in", it), ("n_out", it)):
            getattr(lib, f"{name}_{suffix}").restype = res
        sp_in, sp_out = getattr(lib, f"{name}_sparsity_in"), getattr(lib, f"{name}_sparsity_out")
        for sp in (sp_in, sp_out):
            sp.restype = ctypes.POINTER(it)
            sp.argtypes = [it]
        self.n_in = int(getattr(lib, f"{name}_n_in")())
        self.n_out = int(getattr(lib, f"{name}_n_out")())
        self.nnz_in = [self._nnz(sp_in(i)) for i in range(self.n_in)]
        self.nnz_out = [self._nnz(sp_out(i)) for i in range(self.n_out)]
        sz = [it() for _ in range(4)]
        getattr(lib, f"{name}_work")(*[ctypes.byref(s) for s in sz])
        n_arg, n_res, n_iw, n_w = (max(int(s.value), 1) for s in sz)
        self._in = [np.zeros(n, dtype=self._dtype) for n in self.nnz_in]
        self._out = [np.zeros(n, dtype=self._dtype) for n in self.nnz_out]
        P = ctypes.POINTER(real)
        self._arg = (P * n_arg)(*[a.ctypes.data_as(P) for a in self._in])
        self._res = (P * n_res)(*[r.ctypes.data_as(P) for r in self._out])
        self._iw = (it * n_iw)()
        self._w = (real * n_w)()

    @staticmethod
    def _nnz(sp: Any) -> int:
        nrow, ncol = sp[0], sp[1]
        return int(nrow * ncol) if sp[2] == 1 else int(sp[2 + ncol])

    def __call__(self, *args: Any) -> list[np.ndarray]:
        """Evaluate once; each argument is flattened column-major (Fortran order)."""
        if len(args) != self.n_in:
            raise ValueError(f"{self.name}: expected {self.n_in} inputs, got {len(args)}")
        for buf, a in zip(self._in, args, strict=True):
            buf[:] = np.asarray(a, dtype=float).ravel(order="F")
        rc = self._f(self._arg, self._res, self._iw, self._w, 0)
        if rc != 0:
            raise CodegenError(f"{self.name} returned {rc}")
        return [r.astype(float) for r in self._out]

    def batch(self, inputs: list[np.ndarray]) -> list[np.ndarray]:
        """Evaluate on rows: ``inputs[i]`` has shape ``(N, nnz_in[i])``; returns ``(N, nnz_out[j])``."""
        n = inputs[0].shape[0]
        outs = [np.zeros((n, k)) for k in self.nnz_out]
        for r in range(n):
            res = self(*(a[r] for a in inputs))
            for o, v in zip(outs, res, strict=True):
                o[r] = v
        return outs


class ControllerInstance:
    """One ``mlv_controller`` of the handwritten C API, in memory owned by Python."""

    def __init__(self, lib: CLibrary) -> None:
        self._lib = lib
        self._mem = ctypes.create_string_buffer(int(lib.api.mlv_controller_size()))
        self._out = ctypes.create_string_buffer(int(lib.api.mlv_output_size()))
        rc = lib.api.mlv_init(self._mem)
        if rc != 0:
            raise CodegenError(f"mlv_init returned {rc}")

    def reset(self) -> None:
        """``mlv_reset``."""
        self._lib.api.mlv_reset(self._mem)

    @property
    def state(self) -> np.ndarray:
        """The controller state (a copy)."""
        buf = np.zeros(self._lib.n_state, dtype=self._lib.dtype)
        self._lib.api.mlv_get_state(self._mem, buf.ctypes.data_as(ctypes.c_void_p))
        return buf.astype(float)

    @state.setter
    def state(self, x: Any) -> None:
        buf = np.ascontiguousarray(np.asarray(x, dtype=float), dtype=self._lib.dtype)
        if buf.shape != (self._lib.n_state,):
            raise ValueError(f"state: expected {self._lib.n_state} numbers, got shape {buf.shape}")
        self._lib.api.mlv_set_state(self._mem, buf.ctypes.data_as(ctypes.c_void_p))

    def step(self, position: Any, attitude: Any, wrench_prev: Any | None, t: float) -> dict[str, Any]:
        """``mlv_step``: returns wrench, currents, signals (arrays), fault, saturated (ints), rc."""
        lib = self._lib
        p = np.ascontiguousarray(position, dtype=lib.dtype)
        q = np.ascontiguousarray(attitude, dtype=lib.dtype)
        vp = ctypes.c_void_p
        w = None if wrench_prev is None else np.ascontiguousarray(wrench_prev, dtype=lib.dtype)
        rc = lib.api.mlv_step(
            self._mem,
            p.ctypes.data_as(vp),
            q.ctypes.data_as(vp),
            None if w is None else w.ctypes.data_as(vp),
            lib.real(t),
            self._out,
        )
        raw = self._out.raw
        isz = np.dtype(lib.dtype).itemsize
        nsig = max(lib.n_signals, 1)
        vals = np.frombuffer(raw, dtype=lib.dtype, count=12 + nsig).astype(float)
        ints = np.frombuffer(raw, dtype=np.intc, count=2, offset=(12 + nsig) * isz)
        return {
            "wrench": vals[0:6],
            "currents": vals[6:12],
            "signals": vals[12 : 12 + lib.n_signals],
            "fault": int(ints[0]),
            "saturated": int(ints[1]),
            "rc": int(rc),
        }


class CLibrary:
    """A shared build of the generated code (``libmaglev.so``), loaded with ctypes.

    Parameters
    ----------
    path : path of the library.
    manifest : the manifest of the generated sources (for sizes).
    precision : ``"double"`` or ``"single"`` (how the library was compiled).
    """

    def __init__(self, path: str | Path, manifest: dict[str, Any], precision: str) -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"CLibrary: precision must be one of {tuple(PRECISIONS)}, got {precision!r}")
        self.path = Path(path)
        self.api = ctypes.CDLL(str(self.path))
        self.real: type[ctypes._SimpleCData] = ctypes.c_double if precision == "double" else ctypes.c_float
        self.dtype = np.float64 if precision == "double" else np.float32
        rs = self.api.maglev_step__casadi_real_size
        rs.restype = ctypes.c_int
        if int(rs()) != ctypes.sizeof(self.real):
            raise CodegenError(
                f"{self.path}: compiled with sizeof(casadi_real) = {rs()}, loaded as {precision}"
            )
        self.n_state = int(manifest["n_state"])
        self.n_signals = int(sum(k for _, k in manifest["signals"]))
        for name in ("mlv_controller_size", "mlv_output_size"):
            getattr(self.api, name).restype = ctypes.c_size_t
        self.api.mlv_init.restype = ctypes.c_int
        self.api.mlv_step.restype = ctypes.c_int
        self.api.mlv_step.argtypes = [ctypes.c_void_p] * 4 + [self.real, ctypes.c_void_p]
        self._functions: dict[str, CFunction] = {}

    def function(self, name: str) -> CFunction:
        """A generated function by name (one of :data:`FUNCTION_NAMES`)."""
        if name not in self._functions:
            self._functions[name] = CFunction(self.api, name, self.real)
        return self._functions[name]

    def controller(self) -> ControllerInstance:
        """A new, initialised controller instance."""
        return ControllerInstance(self)


def run_driver(
    driver: Path, function: str, records: np.ndarray, n_out: int, *, prefix: list[str] | None = None
) -> np.ndarray:
    """Run records (N x n_in doubles) through the SIL driver executable; return the N x n_out outputs.

    ``prefix`` runs the driver under another program (e.g. ``["valgrind", "--error-exitcode=3"]``). The
    driver's exit status must be 0 (a sanitizer error makes it non-zero); :class:`CodegenError` otherwise.
    """
    records = np.ascontiguousarray(records, dtype="<f8")
    with tempfile.TemporaryDirectory() as tmp:
        fin, fout = Path(tmp) / "in.bin", Path(tmp) / "out.bin"
        records.tofile(fin)
        cmd = [*(prefix or []), str(driver), function, str(fin), str(fout), str(records.shape[0])]
        env = {
            **os.environ,
            "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0",
            "UBSAN_OPTIONS": "print_stacktrace=1",
        }
        res = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env)
        if res.returncode != 0:
            raise CodegenError(f"{' '.join(cmd)} failed (exit {res.returncode}):\n{res.stdout}\n{res.stderr}")
        out = np.fromfile(fout, dtype="<f8")
    if out.size != records.shape[0] * n_out:
        raise CodegenError(f"sil driver wrote {out.size} numbers, expected {records.shape[0]} x {n_out}")
    return out.reshape(records.shape[0], n_out)


# ------------------------------------------------------------------------------------- SIL input vectors


def controller_states(controller: ControllerModel, signals: dict[str, np.ndarray]) -> np.ndarray:
    """The controller's state before each update along a simulated run, ``(N, n_state)``.

    Re-runs the step on the run's measurements (``position_measured``, ``attitude_measured``) with the
    wrench applied over the previous interval (``wrench_applied`` one row earlier, zero at the start).
    """
    P = np.asarray(signals["position_measured"], dtype=float)
    Q = np.asarray(signals["attitude_measured"], dtype=float)
    W = np.asarray(signals["wrench_applied"], dtype=float)
    t = np.asarray(signals["t"], dtype=float)
    n = P.shape[0]
    W_prev = np.vstack([np.zeros((1, 6)), W[:-1]])
    step = controller.step
    s, p, q, w, tt = (ca.SX.sym(nm, step.size1_in(i)) for i, nm in enumerate(STEP_INPUTS))
    f = ca.Function("state_update", [s, ca.vertcat(p, q, w, tt)], [step(s, p, q, w, tt)[1]])
    X = np.array(f.mapaccum(n)(controller.initial_state, np.hstack([P, Q, W_prev, t[:, None]]).T)).T
    return np.vstack([controller.initial_state[None, :], X[:-1]])


def random_step_inputs(
    states: np.ndarray,
    n: int,
    rng: np.random.Generator,
    *,
    around: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    position_m: float = 1e-3,
    angle_rad: float = 0.02,
    force_N: float = 5.0,
    torque_Nm: float = 0.1,
) -> list[np.ndarray]:
    """``n`` random inputs of the step, as ``(n, k)`` arrays ``[state, position, attitude, wrench_prev, t]``.

    States are random rows of ``states`` (e.g. from :func:`controller_states`). Without ``around``,
    positions are uniform within ``+-position_m``, attitudes random rotations of up to ``angle_rad`` and
    applied forces and torques uniform within ``+-force_N``, ``+-torque_Nm``. With ``around = (positions,
    attitudes, wrenches)`` (rows matching ``states``: the measurement and previous wrench of the same
    update), the same perturbations are applied to that row's values instead, which keeps the controller
    near its trajectory. The quaternion norm is scaled by 0.97..1.03 (to exercise the renormalisation);
    ``t`` is uniform in [0, 20) s.
    """
    from workbench.model.quaternion import batch_exp, batch_multiply

    rows = rng.integers(0, states.shape[0], n)
    S = states[rows]
    P = rng.uniform(-position_m, position_m, (n, 3))
    axis = rng.standard_normal((n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    phi = axis * rng.uniform(0, angle_rad, (n, 1))
    Q = batch_exp(phi)
    W = np.hstack([rng.uniform(-force_N, force_N, (n, 3)), rng.uniform(-torque_Nm, torque_Nm, (n, 3))])
    if around is not None:
        P = P + around[0][rows]
        Q = batch_multiply(Q, around[1][rows])
        W = W + around[2][rows]
    Q *= rng.uniform(0.97, 1.03, (n, 1))
    T = rng.uniform(0, 20, (n, 1))
    return [S, P, Q, W, T]


def api_records(inputs: list[np.ndarray]) -> np.ndarray:
    """Rows ``state, position, attitude, wrench_prev, t`` for the SIL driver's ``api`` mode."""
    return np.hstack(inputs)


def reference_outputs(f: ca.Function, inputs: list[np.ndarray]) -> list[np.ndarray]:
    """``f`` (the symbolic model, CasADi's virtual machine) on rows of inputs: ``(N, nnz_out)`` arrays.

    Rows hold each input's entries in column-major order (as the C code stores them), for dense inputs.
    """
    n = inputs[0].shape[0]
    args = []
    for i, a in enumerate(inputs):
        r, c = f.size1_in(i), f.size2_in(i)
        args.append(np.transpose(np.asarray(a, dtype=float).reshape(n, c, r), (2, 0, 1)).reshape(r, n * c))
    res = f.map(n)(*args)
    res = list(res) if isinstance(res, list | tuple) else [res]
    outs = []
    for j, m in enumerate(res):
        r, c = f.size1_out(j), f.size2_out(j)
        outs.append(np.transpose(np.array(m, dtype=float).reshape(r, n, c), (1, 2, 0)).reshape(n, r * c))
    return outs


# ------------------------------------------------------------------------------------------ SIL checks


def reference_trajectory(models: GeneratedModels, scenario: Any) -> dict[str, np.ndarray]:
    """The scenario flown by the guarded symbolic step (CasADi's virtual machine): the SIL reference."""
    from dataclasses import replace

    from workbench.simulation.simulate import Simulator

    gm = guarded_controller_model(models.controller, models.step)
    return Simulator(replace(scenario, controller=gm), compiled=False).run().signals


def sil_step_inputs(
    models: GeneratedModels, trajectory: dict[str, np.ndarray], n: int, rng: np.random.Generator
) -> list[np.ndarray]:
    """``n`` step inputs: half near the trajectory (small perturbations of its measurements, wrenches and
    states), half over the operating range (where currents saturate), see :func:`random_step_inputs`."""
    X = controller_states(models.controller, trajectory)
    wp = np.vstack([np.zeros((1, 6)), trajectory["wrench_applied"][:-1]])
    near = random_step_inputs(
        X,
        n // 2,
        rng,
        around=(trajectory["position_measured"], trajectory["attitude_measured"], wp),
        position_m=1e-5,
        angle_rad=1e-4,
        force_N=0.1,
        torque_Nm=1e-3,
    )
    broad = random_step_inputs(X, n - n // 2, rng)
    return [np.vstack([a, b]) for a, b in zip(near, broad, strict=True)]


def sil_observer_inputs(
    models: GeneratedModels, trajectory: dict[str, np.ndarray], n: int, rng: np.random.Generator
) -> list[np.ndarray]:
    """``n`` inputs of ``maglev_observer``: estimator states along the trajectory, perturbed measurements."""
    from workbench.estimation.observers import run_estimator

    if models.estimator is None:
        raise ValueError("sil_observer_inputs: the models carry no estimator (build them with build_models)")
    X = run_estimator(trajectory, models.estimator)["state"]
    rows = rng.integers(0, X.shape[0], n)
    P = trajectory["position_measured"][rows] + rng.uniform(-1e-5, 1e-5, (n, 3))
    Q = trajectory["attitude_measured"][rows] * rng.uniform(0.999, 1.001, (n, 1))
    W = trajectory["wrench_applied"][rows] + rng.uniform(-0.5, 0.5, (n, 6))
    return [X[rows], P, Q, W]


def rls_data(
    n: int, theta: np.ndarray, rng: np.random.Generator, noise: float = 1e-3
) -> tuple[np.ndarray, np.ndarray]:
    """Random regressor blocks ``A`` (n x 6 x 10) and wrenches ``y = A theta + noise`` (n x 6), SI.

    Gravity-dominated accelerations (3 m/s^2 rms about 1 g), angular velocities 2 rad/s rms and
    accelerations 50 rad/s^2 rms: the excitation of an identification run.
    """
    from workbench.model.rigid_body import regressor

    ag = rng.standard_normal((n, 3)) * 3 + np.array([0, 0, 9.81])
    om = rng.standard_normal((n, 3)) * 2
    od = rng.standard_normal((n, 3)) * 50
    A = np.array(regressor.map(n)(ag.T, om.T, od.T)).reshape(6, n, 10).transpose(1, 0, 2)
    return A, A @ theta + noise * rng.standard_normal((n, 6))


def sil_rls_inputs(
    models: GeneratedModels,
    theta: np.ndarray,
    n: int,
    rng: np.random.Generator,
    initial_covariance: float = RLS_SINGLE_PRIOR,
) -> list[np.ndarray]:
    """``n`` inputs of ``maglev_rls``: estimates and covariance roots along a 200-update run from the prior
    ``initial_covariance`` (default :data:`RLS_SINGLE_PRIOR`), each with a fresh regressor block."""
    warm = 200
    A, y = rls_data(warm + n, theta, rng)
    th, F = np.zeros(10), rls_initial_sqrt(initial_covariance)
    ths, Fs = [], []
    for k in range(warm):
        ths.append(th)
        Fs.append(F.ravel(order="F"))
        a, b = models.rls(th, F, A[k], y[k])
        th, F = np.array(a).ravel(), np.array(b)
    idx = rng.integers(0, warm, n)
    return [np.array(ths)[idx], np.array(Fs)[idx], A[warm:].transpose(0, 2, 1).reshape(n, 60), y[warm:]]


def to_single(inputs: list[np.ndarray]) -> list[np.ndarray]:
    """Inputs rounded to single precision (so the float C and the double reference see the same numbers)."""
    return [a.astype(np.float32).astype(float) for a in inputs]


def double_error(out: list[np.ndarray], ref: list[np.ndarray]) -> float:
    """Largest error of double-precision C outputs, relative to each sample's largest output magnitude.

    Per output and sample ``|c - ref| / (max |ref| + EXACT_ABS / EXACT_REL)``: the SIL criterion is that
    this is at most :data:`~workbench.core.tolerances.EXACT_REL`.
    """
    from workbench.core.tolerances import EXACT_ABS, EXACT_REL

    worst = 0.0
    for o, r in zip(out, ref, strict=True):
        if r.size == 0:
            continue
        scale = np.abs(r).max(axis=1, keepdims=True) + EXACT_ABS / EXACT_REL
        worst = max(worst, float((np.abs(o - r) / scale).max()))
    return worst


@dataclass(frozen=True)
class SingleCheck:
    """Single-precision C against the double model, within the derived rounding-error bound.

    Attributes
    ----------
    worst_ratio : float
        Largest ``|c - ref| / bound`` over the bounded samples (<= 1: every error within its bound).
    max_error : float
        Largest absolute error over the bounded samples (units of the outputs).
    n_samples, n_unbounded, n_ambiguous : int
        Samples; those without a finite bound; those with an ambiguous comparison (excluded).
    """

    worst_ratio: float
    max_error: float
    n_samples: int
    n_unbounded: int
    n_ambiguous: int


def single_check(f: ca.Function, out: list[np.ndarray], inputs: list[np.ndarray]) -> SingleCheck:
    """Compare float C outputs of ``f`` at (float-representable) ``inputs`` with the double model."""
    from workbench.codegen.rounding_error import rounding_error_bound

    ref = reference_outputs(f, inputs)
    eb = rounding_error_bound(f, inputs)
    ok = ~eb.ambiguous & ~eb.unbounded
    worst, emax = 0.0, 0.0
    for o, r, b in zip(out, ref, eb.bounds, strict=True):
        if r.size == 0 or not ok.any():
            continue
        err = np.abs(o - r)[ok]
        emax = max(emax, float(err.max()))
        worst = max(worst, float((err / np.maximum(b[ok], 1e-300)).max()))
    return SingleCheck(worst, emax, int(ok.size), int(eb.unbounded.sum()), int(eb.ambiguous.sum()))


# --------------------------------------------------------------------------------- closed loop with C


def _command_controller() -> ControllerModel:
    """A controller whose state is the command: lets the simulator's plant fly a command computed outside."""
    s = ca.SX.sym("state", 6)
    p, q, w, t = (
        ca.SX.sym("position", 3),
        ca.SX.sym("attitude", 4),
        ca.SX.sym("wrench_prev", 6),
        ca.SX.sym("t"),
    )
    f = ca.Function(
        "external_command",
        [s, p, q, w, t],
        [s, s, ca.SX(0, 1)],
        list(STEP_INPUTS),
        ["wrench", "state_next", "signals"],
    )
    return ControllerModel.create("external_command", f, np.zeros(6), ())


def run_closed_loop_c(
    scn: Any, instance: ControllerInstance, seed: int | None = None
) -> dict[str, np.ndarray]:
    """The scenario's closed loop with the compiled C step (``instance``) as the controller.

    Same plant, sensor (with the same noise draws), environment and excitation as
    :meth:`workbench.simulation.simulate.Simulator.run`; one C step per update. Returns ``position``, ``velocity``,
    ``attitude``, ``omega_body``, ``wrench_command``, ``currents`` and ``fault``, one row per update.
    """
    from dataclasses import replace

    from workbench.simulation.simulate import (
        build_step,
        environment_samples,
        initial_measurement,
        sensor_noise,
    )

    scn_c = replace(scn, controller=_command_controller())
    step, names = build_step(scn_c)
    seed = scn.seed if seed is None else seed
    N = scn.n_steps
    T = 1.0 / scn.rate_hz
    noise = sensor_noise(scn, seed)
    exc = scn.excitation.samples(N, scn.rate_hz) if scn.excitation is not None else np.zeros((N, 6))
    env = environment_samples(scn, 0, N).T
    xp = scn.initial.vector
    meas = initial_measurement(scn, xp, noise[0])
    u_hold, u_prev = np.zeros(6), np.zeros(6)
    instance.reset()
    out: dict[str, list[np.ndarray]] = {
        k: []
        for k in ("position", "velocity", "attitude", "omega_body", "wrench_command", "currents", "fault")
    }
    for k in range(N):
        r = instance.step(meas[0:3], meas[3:7], u_prev, k * T)
        out["position"].append(xp[0:3])
        out["velocity"].append(xp[3:6])
        out["attitude"].append(xp[6:10])
        out["omega_body"].append(xp[10:13])
        out["wrench_command"].append(r["wrench"])
        out["currents"].append(r["currents"])
        out["fault"].append(np.array([r["fault"]]))
        res = step(xp, meas, r["wrench"], u_hold, u_prev, env[k], exc[k], noise[k + 1], k * T)
        xp, meas = np.array(res[0]).ravel(), np.array(res[1]).ravel()
        u_hold, u_prev = np.array(res[3]).ravel(), np.array(res[4]).ravel()
    del names
    return {k: np.array(v) for k, v in out.items()}
