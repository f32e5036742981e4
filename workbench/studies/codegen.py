"""Report section "Generated C for the 500 Hz loop" (the ``codegen`` stage of ``make report``).

``workbench codegen CONFIG`` generates and builds the C (:mod:`workbench.cli.codegen`), then
:func:`run_stage` checks and measures the generated code and writes ``OUT/section.json``:

* software in the loop: ``maglev_step`` on 10,000 random inputs (half near a closed-loop trajectory, half
  over the operating range), ``maglev_observer`` and ``maglev_rls`` likewise, in double (within
  :data:`~workbench.core.tolerances.EXACT_REL` of the model) and single precision (within the derived
  rounding-error bound, :mod:`workbench.codegen.rounding_error`), and the scenario's closed loop flown
  by the C (:mod:`workbench.codegen.sil`, :mod:`workbench.codegen.closed_loop`);
* speed: the C step (double, single; portable and tuned builds) against a CasADi call and a NumPy step
  in the same run, and callgrind's instruction count (:func:`workbench.codegen.timing.measure_speed`);
* sizes: C source per function and the Cortex-M4F build's text/data;
* on the target: the single-precision step through the C API on an emulated Cortex-M4F (QEMU
  ``mps2-an386``, bare metal), fed the same SIL inputs of ``maglev_step`` and compared with the model and
  the host single-precision build; instructions per step, stack, flash/RAM, the double-precision check
  (:func:`workbench.codegen.target.measure_target`, recorded in ``OUT/target.json``);
* the long checks (ASan/UBSan, valgrind memcheck, clang strict builds, the Cortex-M4F build) as last
  recorded by ``make bench`` (:data:`CHECKS_RECORD`), with their date, or a plain statement that this build
  did not run them and which command does. They are not run inside the stage: the sanitizer builds of the
  generated C alone take minutes on the two-core build machine, against a stage budget of seconds.

With ``quick`` (``make report QUICK=1``): 1,000 inputs, a 0.2 s loop, portable builds only, no ARM build
(the on-target figures are those of ``OUT/target.json`` when it was recorded for the same model).
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CHECKS_RECORD", "CLAIM", "CLAIM_THESIS", "STEP_TARGET_US", "TARGET_RECORD", "run_stage"]

log = logging.getLogger(__name__)

#: The thesis claim this stage measures (report claims table).
CLAIM = "Control at 500 Hz within a 2 ms budget"
CLAIM_THESIS = "500 Hz, 2 ms (Appendix D)"
#: Target for one full step on this machine (the generated C, double, portable build), us.
STEP_TARGET_US = 2.0
#: Where ``make bench`` (:func:`workbench.bench.codegen.bench`) records the long checks that this stage
#: reports (sanitizers, valgrind, clang, the Cortex-M4F build), relative to the working directory (``make``
#: runs both from the repository's top, so it is ``codegen/checks.json`` under the build directory).
CHECKS_RECORD = Path("build") / "codegen" / "checks.json"
#: :data:`CHECKS_RECORD` as the report names it: relative to the build directory, whatever the checkout.
_RECORD_NAME = "codegen/checks.json in the build directory"

#: What the long checks are, in the report's words.
_LONG_CHECKS = (
    "ASan+UBSan and valgrind memcheck on the SIL vectors of every function and the C API, clang strict "
    "builds in both precisions, the Cortex-M4F cross build"
)

#: The on-target record, relative to the stage's output directory.
TARGET_RECORD = "target.json"


def _sil(models: Any, cfg: Any, out: Path, man: dict[str, Any], quick: bool) -> dict[str, Any]:
    """Software-in-the-loop figures in double and single precision (see the module docstring)."""
    from workbench.codegen.build import build_library
    from workbench.codegen.c_library import CLibrary
    from workbench.codegen.closed_loop import run_closed_loop_c
    from workbench.codegen.sil import (
        double_error,
        reference_outputs,
        reference_trajectory,
        sil_observer_inputs,
        sil_rls_inputs,
        sil_step_inputs,
        single_check,
        to_single,
    )
    from workbench.model.rigid_body import load_flotor
    from workbench.simulation.scenario import load_scenario

    n = 1000 if quick else 10_000
    scn = replace(load_scenario(cfg.scenario), duration_s=0.2 if quick else 1.0)
    tr = reference_trajectory(models, scn)
    rng = np.random.default_rng(20240606)
    inputs = {
        "maglev_step": sil_step_inputs(models, tr, n, rng),
        "maglev_observer": sil_observer_inputs(models, tr, n, rng),
        "maglev_rls": sil_rls_inputs(models, load_flotor(cfg.observer_flotor).theta, n, rng),
    }
    funcs = {f.name(): f for f in models.functions}
    if "maglev_step_p" in funcs and models.params_default is not None:
        # The parametrised step at the default block: it must equal the compiled-in step's model.
        inputs["maglev_step_p"] = [*inputs["maglev_step"], np.tile(models.params_default, (n, 1))]
    libs = {p: CLibrary(build_library(out, "shared", p, cc="gcc"), man, p) for p in ("double", "single")}
    rows: list[dict[str, Any]] = []
    for name, ins in inputs.items():
        f = funcs[name]
        err = double_error(libs["double"].function(name).batch(ins), reference_outputs(f, ins))
        rows.append({"function": name, "precision": "double", "samples": n, "error": err})
        s_ins = to_single(ins)
        chk = single_check(f, libs["single"].function(name).batch(s_ins), s_ins)
        rows.append({"function": name, "precision": "single", "samples": n, "check": chk})
    loops = {p: run_closed_loop_c(scn, libs[p].controller()) for p in ("double", "single")}
    loop = {
        p: {
            "position_error_m": float(np.abs(r["position"] - tr["position"]).max()),
            "wrench_error_rel": float(
                np.abs(r["wrench_command"] - tr["wrench_command"]).max()
                / max(np.abs(tr["wrench_command"]).max(), 1e-300)
            ),
            "faults": int(r["fault"].sum()),
        }
        for p, r in loops.items()
    }
    return {
        "rows": rows,
        "loop": loop,
        "duration_s": scn.duration_s,
        "n": n,
        "step_inputs": inputs["maglev_step"],
    }


def _checks_record(man: dict[str, Any]) -> tuple[dict[str, Any] | None, str]:
    """The long checks last recorded by ``make bench`` (:data:`CHECKS_RECORD`) and a note naming their run."""
    if not CHECKS_RECORD.is_file():
        return None, "no record of them"
    try:
        rec = json.loads(CHECKS_RECORD.read_text())
    except json.JSONDecodeError as exc:
        return None, f"their record {_RECORD_NAME} is unreadable ({exc})"
    same = rec.get("model_hash") == man["model_hash"]
    note = f"{rec.get('command', '?')}, {rec.get('date', '?')}" + (
        "" if same else f"; for an earlier model (hash {str(rec.get('model_hash', ''))[:12]}), not this one"
    )
    return rec, note


def _target(
    models: Any, out: Path, man: dict[str, Any], inputs: list[np.ndarray], quick: bool
) -> tuple[dict[str, Any] | None, str]:
    """The on-target record (:func:`workbench.codegen.target.measure_target`) and a note on its origin.

    Measured now unless ``quick`` or a tool is missing; then the record already in ``out`` is used when it
    is for the same model.
    """
    from workbench.codegen.build import build_library
    from workbench.codegen.c_library import run_driver
    from workbench.codegen.sil import api_records, to_single
    from workbench.codegen.target import measure_target, missing_target_tools

    path = out / TARGET_RECORD
    missing = missing_target_tools()
    if not quick and not missing:
        s_ins = to_single(inputs)
        n_out = 12 + int(man["n_state"]) + sum(int(k) for _, k in man["signals"]) + 2
        host = run_driver(build_library(out, "driver", "single", cc="gcc"), "api", api_records(s_ins), n_out)
        return measure_target(out, models, inputs, host_out=host, record=path), "measured in this run"
    why = "quick run" if quick else f"{', '.join(missing)} not installed (make deps)"
    if path.is_file():
        try:
            rec = json.loads(path.read_text())
        except json.JSONDecodeError:
            rec = None
        if isinstance(rec, dict) and rec.get("model_hash") == man["model_hash"]:
            return (
                rec,
                f"not measured in this run ({why}): the record {TARGET_RECORD} of an earlier run, same model",
            )
        why += f"; {TARGET_RECORD} is for another model"
    return None, f"not run ({why})"


def _target_blocks(rec: dict[str, Any] | None, note: str) -> tuple[Any, ...]:
    """Report blocks of the on-target figures."""
    from workbench.report.section import Block

    if rec is None:
        return (Block("text", f"On the emulated Cortex-M4F (QEMU mps2-an386): {note}."),)
    ins, st, sz, dp, cal = (
        rec["instructions"],
        rec["stack"],
        rec["sizes"],
        rec["double_precision"],
        rec["calibration"],
    )
    cmp_m = rec["comparison"]["model"]
    static = st["static"]
    yes = {True: "yes", False: "NO"}
    rows = [
        (
            "instructions per mlv_step (mean / max / 99 %)",
            f"{ins['mean']:.0f} / {ins['max']:.0f} / {ins['p99']:.0f}",
            f"<= {ins['target_max']:,}",
            yes[ins["max"] <= ins["target_max"]],
        ),
        (
            "deepest stack of mlv_step: painted in the emulator",
            f"{st['painted_bytes']} B",
            f"<= {st['target_max']} B",
            yes[st["painted_bytes"] <= st["target_max"]],
        ),
        (
            "deepest stack: static (-fstack-usage; newlib frames from the disassembly)",
            f"{static['bytes']} B" if static["bytes"] is not None else "unbounded",
            f"<= {st['target_max']} B",
            yes[static["bytes"] is not None and static["bytes"] <= st["target_max"]],
        ),
        (
            "double-precision routines in the step (objects; reachable from mlv_step)",
            f"{sum(len(v) for v in dp['objects'].values())}; "
            f"{len(dp['reachable'])} of {dp['n_reachable']} functions",
            "none",
            yes[bool(dp["clean"])],
        ),
        (
            "outputs against the symbolic model",
            f"max |error| {cmp_m['max_error']:.2e}; {cmp_m['worst_ratio']:.3f} x bound",
            f"derived bound; {cmp_m['n_unbounded']} unbounded, {cmp_m['n_ambiguous']} ambiguous samples",
            yes[cmp_m["n_unbounded"] == 0 and cmp_m["worst_ratio"] <= 1],
        ),
    ]
    host = rec["comparison"].get("host")
    if host is not None:
        rows.append(
            (
                "outputs against the host single-precision build",
                f"max |difference| {host['max_difference']:.2e}; {100 * host['identical_fraction']:.1f} % "
                "bit-identical",
                "within the sum of both bounds; same fault flags",
                yes[host["worst_ratio"] <= 1 and host["faults_equal"]],
            )
        )
    rp = rec.get("runtime_params")
    if rp is not None:
        pc = rp.get("comparison", {}).get("model")
        rows.append(
            (
                "with the parameter block set at run time (mlv_set_params, defaults): instructions",
                f"{rp['instructions']['mean']:.0f} / {rp['instructions']['max']:.0f} "
                f"(+{rp['extra_mean']:.0f} mean); "
                f"stack {rp['painted_stack_bytes']} B"
                + (f"; {pc['worst_ratio']:.3f} x bound of the parametrised model" if pc else ""),
                f"<= {ins['target_max']:,}",
                yes[
                    rp["instructions"]["max"] <= ins["target_max"] and (pc is None or pc["worst_ratio"] <= 1)
                ],
            )
        )
    pr = sz["probe"]
    text = "\n\n".join(
        (
            f"On the emulated Cortex-M4F ({note}): {rec['board']}; the single-precision step through the C "
            f"API (mlv_step), bare metal with newlib and semihosting, fed {rec['samples']:,} SIL inputs of "
            f"maglev_step (build: {rec['flags']}).",
            "Instructions: SysTick under -icount, calibrated on the target against a loop of "
            f"{2 * (cal['n_long'] - cal['n_short']):,} instructions: {cal['instructions_per_tick']:.4f} "
            "instructions per tick (the board's 25 MHz clock implies "
            f"{cal['expected_instructions_per_tick']:.4f}), an empty measurement {cal['ticks_empty']} ticks. "
            "These are instructions, not cycles: loads, divisions and square roots take several cycles on a "
            "Cortex-M4.",
            f"Static stack: the deepest chain {' > '.join(static['path'])}.",
            "Flash and RAM of a firmware holding the step alone (size probe, --gc-sections): flash "
            f"{pr['flash']:,} B (of which the code reachable from mlv_step {sz['step_code']:,} B), RAM "
            f"{pr['ram']:,} B plus the stack (sizeof mlv_controller {rec['structs']['controller']} B, "
            f"mlv_output {rec['structs']['output']} B); the whole library (every generated function) has "
            f"text {sz['library']['total']['text']:,} B.",
        )
    )
    return (
        Block("text", text),
        Block("table", "On the emulated Cortex-M4F", ("figure", "measured", "target", "met"), tuple(rows)),
    )


def _parameter_cost_blocks(cost: dict[str, Any]) -> tuple[Any, ...]:
    """The cost of run-time parameters (mlv_set_params) against the compiled-in step, host callgrind."""
    from workbench.report.section import Block

    if not cost:
        return (Block("text", "Cost of run-time parameters: not measured (valgrind is not installed)."),)
    rows = tuple(
        (prec, f"{c['baked']:,.0f}", f"{c['parametrised']:,.0f}", f"{c['ratio']:.3f}")
        for prec, c in cost.items()
    )
    return (
        Block(
            "text",
            "Parameters at run time: the generated maglev_step_p takes the parameter block (RCC gains and "
            "remote centre, the law's flotor model, coil map, current and guard limits) as an input, so a "
            "firmware retunes it with mlv_set_params (checked: finite, in range, a physical inertia; a "
            "refused block changes nothing) without regenerating. Instructions per mlv_step on the host "
            "(valgrind --tool=callgrind, gcc -O2), both counts from the same build in this run:",
        ),
        Block(
            "table",
            "Compiled-in against run-time parameters",
            ("precision", "compiled-in", "run-time parameters", "ratio"),
            rows,
        ),
    )


def _configuration_files(cfg: Any) -> list[Path]:
    """The model files the stage reads: the configuration, its scenario, coil model, observer files, and
    every ``.toml`` file those name in turn (the scenario's flotor and control configuration, ...), in the
    order first met."""
    from workbench.core.model_files import read_toml

    found: list[Path] = []

    def visit(path: Path, depth: int) -> None:
        path = path.resolve()
        if path in found or not path.is_file():
            return
        found.append(path)
        if depth == 0:
            return

        def strings(x: Any) -> list[str]:
            if isinstance(x, str):
                return [x]
            if isinstance(x, dict):
                return [s for v in x.values() for s in strings(v)]
            if isinstance(x, list):
                return [s for v in x for s in strings(v)]
            return []

        for ref in strings(read_toml(path)):
            if ref.endswith(".toml"):
                visit(path.parent / ref, depth - 1)

    for p in (cfg.source, cfg.scenario, cfg.actuation, cfg.observer_config, cfg.observer_flotor):
        visit(Path(p), 3)
    return found


def _long_check_text(
    rec: dict[str, Any] | None, note: str, quick: bool
) -> tuple[tuple[tuple[str, str], ...], str]:
    """The long checks' table rows and the text above them (what ran, when, or why nothing did)."""
    if rec is not None:
        rows = tuple((k, v if isinstance(v, str) else json.dumps(v)) for k, v in rec["checks"].items())
        return rows, (
            f"Long checks of the C ({_LONG_CHECKS}), as last recorded by make bench in {_RECORD_NAME} "
            f"({note}); this stage does not run them."
        )
    return (), (
        f"Long checks of the C ({_LONG_CHECKS}): this build did not run them ({note}"
        + ("; a quick build skips them in any case" if quick else "")
        + "). The stage does not run them: the sanitizer builds of the generated C alone take minutes. "
        f"`make bench` runs them and records them in {_RECORD_NAME}, which this section then reports. "
        "cppcheck and clang -Weverything on the hand-written C run with the slow tests (`make test-slow`)."
    )


def _long_check_summary(rec: dict[str, Any] | None, note: str, quick: bool) -> str:
    """One line on the long checks for the section's summary."""
    if rec is None:
        return (
            "Long checks (sanitizers, valgrind, clang, Cortex-M4F build): not run in this build "
            "(`make bench` runs them)."
        )
    checks = rec["checks"]
    failed = [k for k, v in checks.items() if isinstance(v, str) and v.startswith("FAILED")]
    skipped = [k for k, v in checks.items() if isinstance(v, str) and v.startswith("skipped")]
    return (
        f"Long checks as recorded by make bench ({note}): {len(checks) - len(failed) - len(skipped)} of "
        f"{len(checks)} clean"
        + (f", FAILED: {', '.join(failed)}" if failed else "")
        + (f", skipped (tool missing): {', '.join(skipped)}" if skipped else "")
        + "."
    )


def run_stage(cfg: Any, models: Any, out: Path, man: dict[str, Any], quick: bool, command: str) -> Path:
    """Check and measure the generated code in ``out``; write ``out/section.json``; return its path.

    Parameters
    ----------
    cfg : CodegenConfig
        The configuration the code was generated from (:func:`workbench.codegen.load_codegen_config`).
    models : GeneratedModels
        Its models (:func:`workbench.codegen.build_models`).
    out : Path
        The directory :func:`workbench.codegen.generate` wrote; builds go below it.
    man : dict
        The manifest :func:`workbench.codegen.generate` returned.
    quick : bool
        Coarse checks (1,000 inputs, a 0.2 s loop, portable builds only, no ARM build).
    command : str
        The command line recorded in the section.
    """
    from workbench.codegen.build import arm_size
    from workbench.codegen.timing import measure_speed, parameter_cost
    from workbench.core.resources import describe_path
    from workbench.core.tolerances import EXACT_REL
    from workbench.report.section import Block, Claim, Section, input_hashes, write_section

    t0 = time.perf_counter()
    sil = _sil(models, cfg, out, man, quick)
    t_sil = time.perf_counter() - t0
    speed = measure_speed(models, cfg, out, quick=quick)
    param_cost = parameter_cost(out) if models.params_default is not None else {}
    arm: dict[str, Any] | None = None
    if not quick and shutil.which("arm-none-eabi-gcc"):
        arm = arm_size(out)
    target_rec, target_note = _target(models, out, man, sil["step_inputs"], quick)
    from workbench.codegen.package import EXPORTED_TARGET, write_package

    package_files = write_package(out)
    rec, rec_note = _checks_record(man)
    if arm is None and rec is not None and isinstance(rec["checks"].get("Cortex-M4F"), dict):
        arm = {**rec["checks"]["Cortex-M4F"], "from_record": True}

    ctrl = models.controller
    sig = ", ".join(f"{n} ({k})" for n, k in ctrl.signal_names)
    intro = "\n\n".join(
        (
            f"Configuration {describe_path(cfg.source)}: controller {ctrl.name} at {models.rate_hz:g} Hz, "
            f"state of {ctrl.n_state} numbers. One call of maglev_step takes the measured position and "
            "attitude and the wrench applied over the last interval. It returns the commanded wrench, the "
            f"six coil currents (clipped to their limits), the next state, fault bits and the signals {sig}.",
            "maglev_observer is the force/torque estimator alone; maglev_rls one recursive-least-squares "
            "update in square-root form. It carries a square root of the covariance because the covariance "
            "form has no finite single-precision error bound on some samples with the diffuse prior "
            "(S = lam I + A P A^T cancels).",
            "The functions are CasADi SX (RLS: MX calling SX rotations) after common-subexpression "
            "elimination, generated as C99 with caller-provided work memory, no allocation and no mutable "
            "global state; the C API is mlv_init/mlv_step/mlv_reset (maglev_controller.h).",
        )
    )
    funcs = man["functions"]
    size_rows = []
    for name, f in funcs.items():
        arm_text = arm["objects"].get(f"{name}.o", "") if arm and "objects" in arm else ""
        size_rows.append((name, f["n_instructions"], f["c_bytes"], arm_text, f["sz_w"]))
    size_cols = ("function", "operations", "C source bytes", "Cortex-M4F text bytes", "work reals")
    arm_text = (
        "Cortex-M4F (arm-none-eabi-gcc -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -O2, single "
        "precision, -Wdouble-promotion -Werror): "
        + (
            f"text {arm['text']} B, data {arm['data']} B, bss {arm['bss']} B, largest stack frame "
            f"{arm['max_stack_frame']} B" + (f" (from {rec_note})" if arm.get("from_record") else "")
            if arm
            else "not built in this run ("
            + ("quick run" if quick else "arm-none-eabi-gcc not installed; make deps installs it")
            + ")"
        )
        + "."
    )
    sil_rows = []
    ok_all = True
    for r in sil["rows"]:
        if r["precision"] == "double":
            ok = r["error"] <= EXACT_REL
            sil_rows.append(
                (
                    r["function"],
                    "double",
                    r["samples"],
                    f"{r['error']:.2e} (relative)",
                    f"{EXACT_REL:g}",
                    "yes" if ok else "NO",
                )
            )
        else:
            c = r["check"]
            ok = c.n_unbounded == 0 and c.worst_ratio <= 1
            sil_rows.append(
                (
                    r["function"],
                    "single",
                    r["samples"],
                    f"max |error| {c.max_error:.2e}; {c.worst_ratio:.3f} x bound",
                    f"derived bound; {c.n_unbounded} unbounded, {c.n_ambiguous} ambiguous samples",
                    "yes" if ok else "NO",
                )
            )
        ok_all &= ok
    loop = sil["loop"]
    ld, ls = loop["double"], loop["single"]
    loop_text = (
        f"Closed loop ({sil['duration_s']:g} s of {Path(cfg.scenario).name}) flown by the C step: double "
        f"position error {ld['position_error_m']:.2e} m, wrench {ld['wrench_error_rel']:.2e} relative; "
        f"single {ls['position_error_m']:.2e} m, {ls['wrench_error_rel']:.2e} relative; faults "
        f"{ld['faults']} / {ls['faults']}."
    )
    d = speed["c"]["double"]["min_us"]
    speed_rows = []
    for b, t in speed["c"].items():
        speed_rows.append(
            (
                b,
                speed["flags"][b],
                f"{t['min_us']:.3f}",
                f"{t['mean_us']:.3f}",
                f"{speed['callgrind'].get(b, float('nan')):.0f}",
                f"{speed['casadi_us'] / t['min_us']:.0f}",
                f"{speed['numpy_us'] / t['min_us']:.0f}",
            )
        )
    speed_text = (
        "One full step, all measured in this run: CasADi Function call from Python "
        f"{speed['casadi_us']:.1f} us, "
        f"NumPy step ({speed['numpy_kind']}) {speed['numpy_us']:.0f} us. C times are the fastest chunk of "
        "100 steps (the machine's own speed; the mean over all steps includes the time other processes held "
        "the core on this shared machine). Instructions: valgrind --tool=callgrind inside mlv_step. "
        f"Target: at most {STEP_TARGET_US:g} us per step (C double, portable build): "
        f"{'met' if d <= STEP_TARGET_US else 'NOT met'} ({d:.3f} us)."
    )
    best = min(t["min_us"] for t in speed["c"].values())
    met = d <= STEP_TARGET_US
    check_rows, check_text = _long_check_text(rec, rec_note, quick)
    period_us = 1e6 / models.rate_hz
    measured = (
        f"full step (RCC + observers + coil map) {d:.2f} us in C double (gcc -O2), {best:.2f} us tuned: "
        f"{100 * d / period_us:.3f} % of the {period_us / 1e3:g} ms period ({period_us / d:.0f}x inside); "
        f"target {STEP_TARGET_US:g} us {'met' if met else 'not met'} by the portable build"
    )
    claim = Claim(
        CLAIM,
        CLAIM_THESIS,
        measured,
        "confirmed" if d < 2000 and ok_all else "refuted",
        "" if ok_all else "a SIL comparison failed: the timing is of code that does not match the model",
    )
    blocks = (
        Block("text", intro),
        Block("table", "Generated code", size_cols, tuple(size_rows)),
        Block("text", arm_text),
        *_target_blocks(target_rec, target_note),
        Block(
            "text",
            "The generated folder is also a CMake package for a firmware project ("
            + ", ".join(package_files[:4])
            + f"): cmake --install gives lib/libmaglev.a, include/maglev/, lib/cmake/maglev/ (target "
            f"{EXPORTED_TARGET}, find_package(maglev CONFIG)) and lib/pkgconfig/maglev.pc; the toolchain "
            "file cross-builds it for a Cortex-M4F with hard float (single precision). The slow tests build "
            "a separate program against the installed package for the host and the Cortex-M4F and run both.",
        ),
        Block(
            "table",
            "Software in the loop against the symbolic model",
            ("function", "precision", "samples", "error", "criterion", "within"),
            tuple(sil_rows),
        ),
        Block("text", loop_text),
        *_parameter_cost_blocks(param_cost),
        Block(
            "table",
            "Speed of one step",
            (
                "build",
                "flags",
                "us/step",
                "us/step mean under load",
                "instructions",
                "CasADi / C",
                "NumPy / C",
            ),
            tuple(speed_rows),
        ),
        Block("text", speed_text),
        Block("text", check_text),
        *((Block("table", "Long checks", ("check", "result"), check_rows),) if check_rows else ()),
    )
    inputs = input_hashes(_configuration_files(cfg))
    n_sil = len(sil_rows)
    n_sil_ok = sum(r[-1] == "yes" for r in sil_rows)
    summary = "\n".join(
        (
            f"One full control step ({ctrl.name}: observers, law and coil map) takes {d:.2f} us in the "
            f"generated C (double, gcc -O2), {100 * d / period_us:.3f} % of the {period_us / 1e3:g} ms "
            f"period; target at most {STEP_TARGET_US:g} us: {'met' if met else 'NOT met'}.",
            f"Software in the loop: {n_sil_ok} of {n_sil} comparisons with the symbolic model within their "
            f"criterion ({sil['n']:,} inputs each, double and single precision).",
            _long_check_summary(rec, rec_note, quick),
        )
    )
    log.info("codegen stage: SIL %.1f s, total %.1f s", t_sil, time.perf_counter() - t0)
    return write_section(
        out,
        Section(
            "codegen",
            "Generated C for the 500 Hz loop (Appendix D)",
            command,
            inputs,
            blocks,
            (claim,),
            quick,
            summary,
        ),
    )
