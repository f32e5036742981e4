"""Speed of the generated C step (``make bench``): C double and float against CasADi and NumPy, in one run.

Figures, all for one guarded control step of the default configuration (``models/codegen.toml``):

* the generated C, double and single precision, timed in C over 200,000 steps (``bench_main.c``, best of
  three runs);
* the same step as a CasADi ``Function`` called from Python (NumPy arguments), and a NumPy implementation
  of it (guard, PID law, coil map; checked equal to the model before timing); the ratios of those to the C
  step;
* the instruction count of one step under ``valgrind --tool=callgrind`` (only inside ``mlv_step``), which
  does not depend on the machine's load.

The target of issue #6 is a full step within 2 us, three orders of magnitude inside the 2 ms period of the
1993 loop. The NumPy baseline is written for the PID controller; for another controller it is skipped. The
RCC loop with observers (``models/codegen_rcc.toml``) is timed as well when the RCC module is present.
"""

from __future__ import annotations

import logging
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from workbench.codegen import (
    CodegenConfig,
    GeneratedModels,
    build_library,
    build_models,
    generate,
    load_codegen_config,
)

__all__ = ["bench", "numpy_pid_step"]

log = logging.getLogger(__name__)

MODELS = Path(__file__).resolve().parents[1] / "models"
#: Steps timed per C run.
C_STEPS = 200_000
#: Calls timed for the Python baselines.
PY_CALLS = 3000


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
    from workbench.pid import PIDGains
    from workbench.scenario import load_scenario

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


def _c_time(exe: Path) -> float:
    best = np.inf
    for _ in range(3):
        res = subprocess.run([str(exe), str(C_STEPS)], capture_output=True, text=True, check=True)
        m = re.match(r"([\d.]+) ns/step", res.stdout)
        if m is None or "faults 0" not in res.stdout:
            raise RuntimeError(f"{exe}: unexpected output {res.stdout!r}")
        best = min(best, float(m.group(1)) * 1e-3)
    return best


def _callgrind(exe: Path, tmp: Path) -> float:
    n = 2000
    out = tmp / "callgrind.out"
    subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={out}",
            "--toggle-collect=mlv_step",
            str(exe),
            str(n),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    for ln in out.read_text().splitlines():
        if ln.startswith(("summary:", "totals:")):
            return int(ln.split()[1]) / n
    raise RuntimeError(f"callgrind wrote no summary to {out}")


def bench() -> list[tuple[str, float, str]]:
    """Measured figures (see the module docstring)."""
    cfg = load_codegen_config(MODELS / "codegen.toml")
    models = build_models(cfg)
    rows: list[tuple[str, float, str]] = []
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        generate(models, tmp, "double", avoid_stack=cfg.avoid_stack, limits=cfg.guard)
        exe = {p: build_library(tmp, "bench", p, cc="gcc") for p in ("double", "single")}
        t_c = {p: _c_time(e) for p, e in exe.items()}
        rows += [
            ("codegen: C step, double", t_c["double"], "us"),
            ("codegen: C step, single", t_c["single"], "us"),
        ]
        x = models.controller.initial_state.copy()
        p, q, w = np.array([1e-4, -2e-4, 5e-5]), np.array([1.0, 1e-3, -5e-4, 2e-4]), np.zeros(6)
        step = models.step
        step(x, p, q, w, 0.0)
        t0 = time.perf_counter()
        for k in range(PY_CALLS):
            step(x, p, q, w, k * 0.002)
        t_ca = (time.perf_counter() - t0) / PY_CALLS * 1e6
        rows += [
            ("codegen: CasADi Function call from Python", t_ca, "us"),
            ("codegen: CasADi call / C double", t_ca / t_c["double"], "ratio"),
        ]
        if models.controller.name == "pid":
            npstep = numpy_pid_step(models, cfg)
            ref = [np.array(v).ravel() for v in step(x, p, q, w, 0.0)]
            mine = npstep(x, p, q, w, 0.0)
            if not (np.allclose(mine[0], ref[0], rtol=1e-9) and np.allclose(mine[1], ref[1], rtol=1e-9)):
                raise RuntimeError("bench_codegen: the NumPy step disagrees with the model; not timing it")
            t0 = time.perf_counter()
            for k in range(PY_CALLS):
                npstep(x, p, q, w, k * 0.002)
            t_np = (time.perf_counter() - t0) / PY_CALLS * 1e6
            rows += [
                ("codegen: NumPy step", t_np, "us"),
                ("codegen: NumPy / C double", t_np / t_c["double"], "ratio"),
            ]
        rows.append(("codegen: 2 ms budget / C double step", 2000.0 / t_c["double"], "ratio"))
        if shutil.which("valgrind"):
            rows += [
                (
                    "codegen: callgrind instructions per step, double",
                    _callgrind(exe["double"], tmp),
                    "instructions",
                ),
                (
                    "codegen: callgrind instructions per step, single",
                    _callgrind(exe["single"], tmp),
                    "instructions",
                ),
            ]
        else:
            log.warning("bench_codegen: valgrind not installed; no instruction count")
    rows += _bench_rcc()
    return rows


def _bench_rcc() -> list[tuple[str, float, str]]:
    """The RCC loop with observers (``models/codegen_rcc.toml``): C step times and instruction counts."""
    try:
        cfg = load_codegen_config(MODELS / "codegen_rcc.toml")
        models = build_models(cfg)
    except ImportError as exc:  # the RCC controller module is not installed
        log.warning("bench_codegen: RCC configuration unavailable (%s)", exc)
        return []
    rows: list[tuple[str, float, str]] = []
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        generate(models, tmp, "double", avoid_stack=cfg.avoid_stack, limits=cfg.guard)
        for p in ("double", "single"):
            exe = build_library(tmp, "bench", p, cc="gcc")
            rows.append((f"codegen: RCC + observers C step, {p}", _c_time(exe), "us"))
            if shutil.which("valgrind"):
                rows.append(
                    (
                        f"codegen: RCC + observers callgrind instructions per step, {p}",
                        _callgrind(exe, tmp),
                        "instructions",
                    )
                )
    return rows
