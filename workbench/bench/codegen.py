"""Speed of the generated C step (``make bench``): C double and float against CasADi and NumPy, in one run.

Figures, all for one guarded control step of a configuration (default ``models/codegen.toml``: the RCC
law with its in-step observers):

* the generated C, double and single precision, timed in C (``bench_main.c``): the portable build
  (``-O2``, baseline x86-64) and the tuned one (:data:`workbench.codegen.TUNED_ARCH`). The steps run in
  chunks of 100; the figure is the fastest chunk's mean (the machine's own speed: a chunk is shorter than a
  scheduler time slice, so on a shared machine the fastest chunks ran undisturbed); the mean over all steps
  is reported beside it;
* the same step as a CasADi ``Function`` call from Python (NumPy arguments), and a NumPy implementation of
  it, timed in the same run; the ratios of those to the C step. For the PID configuration the NumPy step
  is written by hand (:func:`numpy_pid_step`); for any other controller it is the step's algorithm
  translated operation by operation into NumPy scalar arithmetic (:func:`numpy_step`), checked equal to
  the model before timing;
* the instruction count of one step under ``valgrind --tool=callgrind`` (only inside ``mlv_step``), which
  does not depend on the machine's load.

The target of issue #6 is a full step within 2 us, three orders of magnitude inside the 2 ms period of the
1993 loop. :func:`bench` also runs the long checks (ASan/UBSan, valgrind memcheck, clang, the Cortex-M4F
build) and records them in ``build/codegen/checks.json`` for the report section of ``workbench codegen``.
"""

from __future__ import annotations

import datetime
import json
import logging
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from workbench.codegen.codegen import (
    TUNED_ARCH,
    CodegenConfig,
    GeneratedModels,
    build_library,
    build_models,
    generate,
    load_codegen_config,
)
from workbench.core.resources import describe_path, models_dir

__all__ = ["CHECKS_RECORD", "bench", "long_checks", "measure_speed", "numpy_pid_step", "numpy_step"]

log = logging.getLogger(__name__)

MODELS = models_dir()
ROOT = Path.cwd()
#: Where :func:`bench` records the long checks (read by the ``codegen`` stage's report section).
CHECKS_RECORD = ROOT / "build" / "codegen" / "checks.json"
#: Steps timed per C run, calls timed per Python baseline (full and quick).
C_STEPS = 200_000
PY_CALLS = 2000
#: Steps run under callgrind (the count is per step).
CALLGRIND_STEPS = 1000


def _rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def numpy_pid_step(models: GeneratedModels, cfg: CodegenConfig) -> Any:
    """A NumPy implementation of the guarded PID step (reference-free set point: origin, identity).

    Returns ``step(state, position, attitude, wrench_prev, t) -> (wrench, currents, state_next, fault)``.
    """
    from workbench.simulation.pid import PIDGains
    from workbench.simulation.scenario import load_scenario

    scn = load_scenario(cfg.scenario)
    g, fl, lim = PIDGains(), scn.flotor, cfg.guard
    T = 1.0 / scn.rate_hz
    alpha = np.exp(-T / g.derivative_tau_s)
    kp = np.array([g.kp_position] * 3 + [g.kp_attitude] * 3)
    kd = np.array([g.kd_position] * 3 + [g.kd_attitude] * 3)
    ki = np.array([g.ki_position] * 3 + [g.ki_attitude] * 3)
    mc = fl.mass * fl.com
    Binv = models.actuation.inverse
    imax = models.actuation.current_limits
    cos2 = np.cos(lim.attitude_angle_rad / 2) ** 2
    tol = lim.quaternion_norm_tolerance

    def step(s: np.ndarray, p: np.ndarray, q: np.ndarray, w: np.ndarray, t: float) -> tuple[Any, ...]:
        nq2 = q @ q
        ok = (
            np.all(np.abs(p) <= lim.position_m)
            and (1 - tol) ** 2 <= nq2 <= (1 + tol) ** 2
            and q[0] * q[0] >= cos2 * nq2
            and np.all(np.abs(w[:3]) <= lim.force_N)
            and np.all(np.abs(w[3:]) <= lim.torque_Nm)
            and np.isfinite(t)
            and np.all(np.isfinite(s))
        )
        if not ok:
            return np.zeros(6), np.zeros(6), s, 1
        qn = q / np.sqrt(nq2)
        R = _rot(qn)
        sgn = 1.0 if qn[0] >= 0 else -1.0
        v = -sgn * qn[1:]  # vector part of conj(q) (x) identity, short way round
        s2 = v @ v
        sn = np.sqrt(s2)
        rv = (2 * np.arctan2(sn, sgn * qn[0]) / sn) * v if s2 >= 1e-10 else 2 / (sgn * qn[0]) * v
        e = np.concatenate([-R.T @ p, rv])
        e_prev = s[0:6] if s[18] > 0.5 else e  # no derivative kick at the first update
        d = alpha * s[6:12] + (1 - alpha) * (e - e_prev) / T
        i = s[12:18] + T * e
        gb = R.T @ np.array([0.0, 0.0, -scn.gravity_m_s2])
        u = kp * e + kd * d + ki * i + np.concatenate([-fl.mass * gb, -np.cross(mc, gb)])
        cur = np.clip(Binv @ u, -imax, imax)
        return u, cur, np.concatenate([e, d, i, [1.0]]), 0

    return step


_UNARY = {
    ca.OP_NEG: "-{0}",
    ca.OP_SQ: "{0}*{0}",
    ca.OP_TWICE: "2.0*{0}",
    ca.OP_SQRT: "_np.sqrt({0})",
    ca.OP_SIN: "_np.sin({0})",
    ca.OP_COS: "_np.cos({0})",
    ca.OP_TAN: "_np.tan({0})",
    ca.OP_ASIN: "_np.arcsin({0})",
    ca.OP_ACOS: "_np.arccos({0})",
    ca.OP_ATAN: "_np.arctan({0})",
    ca.OP_EXP: "_np.exp({0})",
    ca.OP_LOG: "_np.log({0})",
    ca.OP_TANH: "_np.tanh({0})",
    ca.OP_FABS: "_np.abs({0})",
    ca.OP_INV: "1.0/{0}",
    ca.OP_NOT: "_F(not {0})",
    ca.OP_SIGN: "_np.sign({0})",
    ca.OP_ASSIGN: "{0}",
}
_BINARY = {
    ca.OP_ADD: "{0}+{1}",
    ca.OP_SUB: "{0}-{1}",
    ca.OP_MUL: "{0}*{1}",
    ca.OP_DIV: "{0}/{1}",
    ca.OP_ATAN2: "_np.arctan2({0},{1})",
    ca.OP_LT: "_F({0}<{1})",
    ca.OP_LE: "_F({0}<={1})",
    ca.OP_EQ: "_F({0}=={1})",
    ca.OP_NE: "_F({0}!={1})",
    ca.OP_AND: "_F(bool({0}) and bool({1}))",
    ca.OP_OR: "_F(bool({0}) or bool({1}))",
    ca.OP_IF_ELSE_ZERO: "({1} if {0} else _Z)",
    ca.OP_FMIN: "_np.fmin({0},{1})",
    ca.OP_FMAX: "_np.fmax({0},{1})",
    ca.OP_COPYSIGN: "_np.copysign({0},{1})",
    ca.OP_POW: "{0}**{1}",
    ca.OP_CONSTPOW: "{0}**{1}",
}


def numpy_step(f: ca.Function) -> Any:
    """The algorithm of the SX function ``f`` as NumPy scalar arithmetic (one statement per operation).

    The generic NumPy baseline: the same operations as the generated C, in the same order, interpreted
    by Python with ``numpy.float64`` numbers (IEEE semantics: division by zero gives inf, as in C).
    Returns ``step(*inputs) -> list of output arrays`` (inputs flattened column-major).
    """
    g = f if f.is_a("SXFunction") else f.expand()
    lines = [f"def _step({', '.join(f'i{k}' for k in range(g.n_in()))}):"]
    lines += [f"    o{k} = _np.zeros({g.nnz_out(k)})" for k in range(g.n_out())]
    for k in range(g.n_instructions()):
        op, ins, o = g.instruction_id(k), g.instruction_input(k), g.instruction_output(k)
        if op == ca.OP_INPUT:
            lines.append(f"    w{o[0]} = _np.float64(i{ins[0]}[{ins[1]}])")
        elif op == ca.OP_OUTPUT:
            lines.append(f"    o{o[0]}[{o[1]}] = w{ins[0]}")
        elif op == ca.OP_CONST:
            c = float(g.instruction_constant(k))
            lines.append(
                f"    w{o[0]} = _np.float64({c!r})" if np.isfinite(c) else f"    w{o[0]} = _np.float64('{c}')"
            )
        elif op in _UNARY:
            lines.append(f"    w{o[0]} = " + _UNARY[op].format(f"w{ins[0]}"))
        elif op in _BINARY:
            lines.append(f"    w{o[0]} = " + _BINARY[op].format(f"w{ins[0]}", f"w{ins[1]}"))
        else:
            raise NotImplementedError(f"numpy_step: no NumPy form for CasADi operation {op}")
    lines.append(f"    return [{', '.join(f'o{k}' for k in range(g.n_out()))}]")
    env: dict[str, Any] = {"_np": np, "_F": np.float64, "_Z": np.float64(0.0)}
    exec(
        compile("\n".join(lines), "<numpy_step>", "exec"),
        env,
    )
    fn = env["_step"]

    def step(*args: Any) -> list[np.ndarray]:
        flat = [np.asarray(a, dtype=float).ravel(order="F") for a in args]
        with np.errstate(all="ignore"):
            return fn(*flat)

    return step


def _c_time(exe: Path, steps: int) -> tuple[float, float]:
    """(fastest-chunk, mean) time per step in us, best of three runs."""
    best, mean = np.inf, np.inf
    for _ in range(3):
        res = subprocess.run([str(exe), str(steps)], capture_output=True, text=True, check=True)
        m = re.match(r"([\d.]+) ns/step min ([\d.]+)", res.stdout)
        if m is None or "faults 0" not in res.stdout:
            raise RuntimeError(f"{exe}: unexpected output {res.stdout!r}")
        mean, best = min(mean, float(m.group(1)) * 1e-3), min(best, float(m.group(2)) * 1e-3)
    return best, mean


def _callgrind(exe: Path, tmp: Path) -> float:
    out = tmp / "callgrind.out"
    subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={out}",
            "--toggle-collect=mlv_step",
            str(exe),
            str(CALLGRIND_STEPS),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    for ln in out.read_text().splitlines():
        if ln.startswith(("summary:", "totals:")):
            return int(ln.split()[1]) / CALLGRIND_STEPS
    raise RuntimeError(f"callgrind wrote no summary to {out}")


def _py_time(fn: Any, args: tuple[Any, ...], calls: int) -> float:
    """Fastest of five batches, us per call (the same criterion as the C chunks)."""
    fn(*args)
    best = np.inf
    batch = max(calls // 5, 1)
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(batch):
            fn(*args)
        best = min(best, (time.perf_counter() - t0) / batch * 1e6)
    return best


def measure_speed(
    models: GeneratedModels, cfg: CodegenConfig, out_dir: Path, *, quick: bool = False
) -> dict[str, Any]:
    """Time the step of ``models`` (generated in ``out_dir``) in C, CasADi and NumPy; count instructions.

    Returns ``{"c": {build: {"min_us", "mean_us"}}, "casadi_us", "numpy_us", "numpy_kind", "callgrind":
    {build: instructions}, "flags": {build: flags}}`` with builds ``double``, ``single``, ``double tuned``,
    ``single tuned`` (not with ``quick``, which also times 10x fewer steps and calls); callgrind is missing
    without valgrind.
    """
    steps = C_STEPS // 10 if quick else C_STEPS
    calls = PY_CALLS // 10 if quick else PY_CALLS
    builds = {"double": ("double", ""), "single": ("single", "")}
    if not quick:  # the tuned builds compile the large generated files again
        builds |= {"double tuned": ("double", TUNED_ARCH), "single tuned": ("single", TUNED_ARCH)}
    res: dict[str, Any] = {"c": {}, "callgrind": {}, "flags": {}}
    have_vg = shutil.which("valgrind") is not None
    with tempfile.TemporaryDirectory() as tmpd:
        for name, (prec, arch) in builds.items():
            exe = build_library(out_dir, "bench", prec, cc="gcc", arch=arch)
            best, mean = _c_time(exe, steps)
            res["c"][name] = {"min_us": best, "mean_us": mean}
            res["flags"][name] = f"gcc -std=c99 -O2 {arch}".strip() + (
                " -DMLV_SINGLE" if prec == "single" else ""
            )
            if have_vg:
                res["callgrind"][name] = _callgrind(exe, Path(tmpd))
    if not have_vg:
        log.warning("bench_codegen: valgrind not installed; no instruction count")
    x = models.controller.initial_state.copy()
    args = (x, np.array([1e-4, -2e-4, 5e-5]), np.array([1.0, 1e-3, -5e-4, 2e-4]), np.zeros(6), 0.0)
    res["casadi_us"] = _py_time(models.step, args, calls)
    ref = [np.array(v).ravel() for v in models.step(*args)]
    if models.controller.name == "pid":
        npstep, kind = numpy_pid_step(models, cfg), "hand-written NumPy step"
    else:
        npstep, kind = numpy_step(models.step), "the step's operations in NumPy scalar arithmetic"
    mine = npstep(*args)
    if not (np.allclose(mine[0], ref[0], rtol=1e-9) and np.allclose(mine[1], ref[1], rtol=1e-9)):
        raise RuntimeError("bench_codegen: the NumPy step disagrees with the model; not timing it")
    res["numpy_us"] = _py_time(npstep, args, max(calls // 10, 20) if kind.startswith("the") else calls)
    res["numpy_kind"] = kind
    return res


def speed_rows(label: str, sp: dict[str, Any]) -> list[tuple[str, float, str]]:
    """Bench rows of :func:`measure_speed`'s result."""
    rows: list[tuple[str, float, str]] = []
    for b, t in sp["c"].items():
        rows.append((f"codegen {label}: C step, {b}", t["min_us"], "us"))
        rows.append((f"codegen {label}: C step, {b}, mean under load", t["mean_us"], "us"))
    d = sp["c"]["double"]["min_us"]
    rows += [
        (f"codegen {label}: CasADi Function call from Python", sp["casadi_us"], "us"),
        (f"codegen {label}: CasADi call / C double", sp["casadi_us"] / d, "ratio"),
        (f"codegen {label}: NumPy step ({sp['numpy_kind']})", sp["numpy_us"], "us"),
        (f"codegen {label}: NumPy / C double", sp["numpy_us"] / d, "ratio"),
        (f"codegen {label}: 2 ms budget / C double step", 2000.0 / d, "ratio"),
    ]
    for b, n in sp["callgrind"].items():
        rows.append((f"codegen {label}: callgrind instructions per step, {b}", n, "instructions"))
    return rows


def long_checks(models: GeneratedModels, cfg: CodegenConfig, out_dir: Path) -> dict[str, Any]:
    """ASan/UBSan and valgrind memcheck on SIL vectors, clang strict builds, the Cortex-M4F size.

    Returns a record (``{"date", "command", "checks": {name: result}}``); a check whose tool is missing is
    recorded as skipped with the reason.
    """
    from dataclasses import replace

    from workbench.codegen.codegen import (
        CodegenError,
        api_records,
        arm_size,
        reference_trajectory,
        run_driver,
        sil_observer_inputs,
        sil_rls_inputs,
        sil_step_inputs,
        to_single,
    )
    from workbench.model.rigid_body import load_flotor
    from workbench.simulation.scenario import load_scenario

    checks: dict[str, Any] = {}
    scn = replace(load_scenario(cfg.scenario), duration_s=1.0)
    tr = reference_trajectory(models, scn)
    n = 10_000
    rng = np.random.default_rng(20240606)
    ins = sil_step_inputs(models, tr, n, rng)
    oins = sil_observer_inputs(models, tr, n, rng)
    rins = sil_rls_inputs(models, load_flotor(cfg.observer_flotor).theta, n, rng)

    def n_out(f: ca.Function) -> int:
        return sum(f.nnz_out(i) for i in range(f.n_out()))

    def drive(drv: Path, prefix: list[str] | None, rows: int) -> None:
        for fn, data, f in (
            ("maglev_step", np.hstack([a[:rows] for a in ins]), models.step),
            ("api", api_records([a[:rows] for a in ins]), models.step),
            ("maglev_observer", np.hstack([a[:rows] for a in oins]), models.observer),
            ("maglev_rls", np.hstack([a[:rows] for a in rins]), models.rls),
        ):
            run_driver(drv, fn, data, n_out(f), prefix=prefix)

    for prec in ("double", "single"):
        try:
            drv = build_library(out_dir, "driver", prec, cc="gcc", sanitize="address,undefined")
            if prec == "single":
                ins, oins, rins = to_single(ins), to_single(oins), to_single(rins)
            drive(drv, None, n)
            checks[f"ASan+UBSan, {prec}"] = f"clean on {n} vectors per function and the C API"
        except CodegenError as exc:
            checks[f"ASan+UBSan, {prec}"] = f"FAILED: {str(exc)[:300]}"
    if shutil.which("valgrind"):
        vg = ["valgrind", "--error-exitcode=3", "--leak-check=full", "--errors-for-leak-kinds=all", "-q"]
        try:
            drive(build_library(out_dir, "driver", "double", cc="gcc"), vg, 2000)
            checks["valgrind memcheck, double"] = "clean on 2000 vectors per function and the C API"
        except CodegenError as exc:
            checks["valgrind memcheck, double"] = f"FAILED: {str(exc)[:300]}"
    else:
        checks["valgrind memcheck, double"] = "skipped: valgrind not installed"
    for prec in ("double", "single"):
        if shutil.which("clang") is None:
            checks[f"clang strict, {prec}"] = "skipped: clang not installed"
            continue
        try:
            build_library(out_dir, "example", prec, cc="clang")
            checks[f"clang strict, {prec}"] = "compiles without warnings (-Werror)"
        except CodegenError as exc:
            checks[f"clang strict, {prec}"] = f"FAILED: {str(exc)[:300]}"
    if shutil.which("arm-none-eabi-gcc"):
        try:
            checks["Cortex-M4F"] = arm_size(out_dir)
        except CodegenError as exc:
            checks["Cortex-M4F"] = f"FAILED: {str(exc)[:300]}"
    else:
        checks["Cortex-M4F"] = "skipped: arm-none-eabi-gcc not installed"
    return {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "command": "make bench (workbench.bench.codegen)",
        "config": describe_path(cfg.source),
        "controller": models.controller.name,
        "checks": checks,
    }


def bench() -> list[tuple[str, float, str]]:
    """Measured figures (see the module docstring); also records the long checks in :data:`CHECKS_RECORD`."""
    rows: list[tuple[str, float, str]] = []
    for label, path in (("RCC + observers", MODELS / "codegen.toml"), ("PID", MODELS / "codegen_pid.toml")):
        cfg = load_codegen_config(path)
        models = build_models(cfg)
        with tempfile.TemporaryDirectory() as tmpd:
            tmp = Path(tmpd)
            generate(models, tmp, "double", avoid_stack=cfg.avoid_stack, limits=cfg.guard)
            rows += speed_rows(label, measure_speed(models, cfg, tmp))
            if path.name == "codegen.toml":
                record = long_checks(models, cfg, tmp)
                record["model_hash"] = json.loads((tmp / "manifest.json").read_text())["model_hash"]
                CHECKS_RECORD.parent.mkdir(parents=True, exist_ok=True)
                tmpf = CHECKS_RECORD.with_suffix(".json.tmp")
                tmpf.write_text(json.dumps(record, indent=1) + "\n")
                tmpf.replace(CHECKS_RECORD)
                failed = [
                    k for k, v in record["checks"].items() if isinstance(v, str) and v.startswith("FAILED")
                ]
                rows.append(("codegen: long checks failed", float(len(failed)), "checks"))
    return rows
