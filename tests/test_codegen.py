"""Generated C for the 500 Hz loop (issue #6): generation, strict compilation, SIL against the model."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest

from workbench.codegen import (
    FAULT_BITS,
    STEP_OUTPUTS,
    CLibrary,
    GuardLimits,
    api_records,
    arm_size,
    build_library,
    build_models,
    controller_states,
    generate,
    guarded_controller_model,
    load_codegen_config,
    random_step_inputs,
    reference_outputs,
    rls_update,
    run_closed_loop_c,
    run_driver,
)
from workbench.identification import RecursiveLeastSquares
from workbench.model_files import ModelFileError
from workbench.observers import EstimatorModel, load_observer_config, run_estimator
from workbench.rigid_body import load_flotor, regressor
from workbench.rounding_error import rounding_error_bound
from workbench.scenario import load_scenario
from workbench.simulate import Simulator
from workbench.tolerances import (
    CODEGEN_AMBIGUOUS_FRACTION_MAX,
    CODEGEN_SINGLE_CLOSED_LOOP_POSITION_ABS,
    EXACT_ABS,
    EXACT_REL,
    IDENTIFICATION_EXACT_REL,
)

MODELS = Path(__file__).resolve().parents[1] / "models"
CONFIG = MODELS / "codegen.toml"
N_RANDOM = 10_000

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None or shutil.which("make") is None,
    reason="gcc and make are needed to build the C",
)


@pytest.fixture(scope="module")
def models() -> Any:
    return build_models(load_codegen_config(CONFIG))


@pytest.fixture(scope="module")
def gen_dir(models: Any, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("codegen")
    return out, generate(models, out, "double")


@pytest.fixture(scope="module")
def libs(gen_dir: tuple[Path, dict[str, Any]]) -> dict[str, CLibrary]:
    if shutil.which("gcc") is None or shutil.which("make") is None:
        pytest.skip("gcc and make are needed to build the C")
    out, man = gen_dir
    return {p: CLibrary(build_library(out, "shared", p, cc="gcc"), man, p) for p in ("double", "single")}


@pytest.fixture(scope="module")
def trajectory(models: Any) -> dict[str, np.ndarray]:
    """One second of the configured scenario flown by the guarded symbolic step."""
    scn = replace(load_scenario(load_codegen_config(CONFIG).scenario), duration_s=1.0)
    gm = guarded_controller_model(models.controller, models.step)
    return Simulator(replace(scn, controller=gm), compiled=False).run().signals


@pytest.fixture(scope="module")
def step_inputs(models: Any, trajectory: dict[str, np.ndarray]) -> list[np.ndarray]:
    """Half the samples near the trajectory, half over the operating range (where currents saturate)."""
    X = controller_states(models.controller, trajectory)
    wp = np.vstack([np.zeros((1, 6)), trajectory["wrench_applied"][:-1]])
    rng = np.random.default_rng(20240606)
    near = random_step_inputs(
        X,
        N_RANDOM // 2,
        rng,
        around=(trajectory["position_measured"], trajectory["attitude_measured"], wp),
        position_m=1e-5,
        angle_rad=1e-4,
        force_N=0.1,
        torque_Nm=1e-3,
    )
    broad = random_step_inputs(X, N_RANDOM - N_RANDOM // 2, rng)
    return [np.vstack([a, b]) for a, b in zip(near, broad, strict=True)]


def _single(inputs: list[np.ndarray]) -> list[np.ndarray]:
    return [a.astype(np.float32).astype(float) for a in inputs]


def _check_double(out: list[np.ndarray], ref: list[np.ndarray], names: tuple[str, ...]) -> None:
    for o, r, name in zip(out, ref, names, strict=True):
        if r.size == 0:
            continue
        scale = np.abs(r).max(axis=1, keepdims=True)
        err = np.abs(o - r)
        assert np.all(err <= EXACT_REL * scale + EXACT_ABS), f"{name}: max error {err.max():.3g}"


def _check_single(
    f: ca.Function, out: list[np.ndarray], inputs: list[np.ndarray], bounded: bool = True
) -> float:
    """C float against the double model at the same (float-representable) inputs, within the derived bound.

    ``bounded``: every sample must have a finite bound (otherwise only the samples with one are checked).
    """
    ref = reference_outputs(f, inputs)
    eb = rounding_error_bound(f, inputs)
    assert eb.ambiguous.mean() <= CODEGEN_AMBIGUOUS_FRACTION_MAX
    if bounded:
        assert not eb.unbounded.any(), f"{f.name()}: {eb.unbounded.sum()} samples without a finite bound"
    ok = ~eb.ambiguous & ~eb.unbounded
    worst = 0.0
    for j, (o, r, b) in enumerate(zip(out, ref, eb.bounds, strict=True)):
        if r.size == 0:
            continue
        err = np.abs(o - r)[ok]
        assert np.all(err <= b[ok]), f"{f.name_out(j)}: error {err.max():.3g} beyond the bound"
        worst = max(worst, float((err / np.maximum(b[ok], 1e-300)).max()))
    return worst


# ------------------------------------------------------------------------------------------ configuration


def test_config_paths_and_limits(tmp_path: Path) -> None:
    cfg = load_codegen_config(CONFIG)
    assert cfg.scenario.is_file() and cfg.actuation.is_file()
    bad = tmp_path / "codegen.toml"
    text = CONFIG.read_text().replace('precision = "double"', 'precision = "half"')
    text = text.replace('"scenarios/', f'"{MODELS}/scenarios/').replace('"actuation', f'"{MODELS}/actuation')
    text = text.replace('"observers', f'"{MODELS}/observers').replace('"flotor', f'"{MODELS}/flotor')
    bad.write_text(text)
    with pytest.raises(ModelFileError, match=r"\[codegen\] precision.*double, single"):
        load_codegen_config(bad)
    bad.write_text(
        text.replace('"half"', '"double"').replace("force_limit_N = 200.0", "force_limit_N = -1.0")
    )
    with pytest.raises(ModelFileError, match=r"\[guard\] force_limit_N"):
        load_codegen_config(bad)
    with pytest.raises(ValueError, match="attitude_angle_rad"):
        GuardLimits(attitude_angle_rad=4.0)


# ----------------------------------------------------------------------------------- the symbolic model


def _call(step: ca.Function, x: Any, p: Any, q: Any, w: Any, t: float) -> dict[str, np.ndarray]:
    res = step(x, p, q, w, t)
    return {n: np.array(v, dtype=float).ravel() for n, v in zip(STEP_OUTPUTS, res, strict=True)}


def test_guard_faults_give_zero_currents_and_hold_the_state(models: Any) -> None:
    step, x0 = models.step, models.controller.initial_state
    x = x0 + 1e-4
    q = np.array([1.0, 0, 0, 0])
    ok = _call(step, x, [1e-4, 0, 0], q, np.zeros(6), 0.0)
    assert ok["fault"][0] == 0 and np.any(ok["currents"] != 0)
    cases = {
        "nonfinite_input": ([np.nan, 0, 0], q, np.zeros(6)),
        "range_input": ([0.02, 0, 0], q, np.zeros(6)),
    }
    for bit, (p, qq, w) in cases.items():
        r = _call(step, x, p, qq, w, 0.0)
        assert r["fault"][0] == FAULT_BITS[bit], bit
        assert np.all(r["currents"] == 0) and np.all(r["wrench"] == 0) and np.all(r["signals"] == 0)
        np.testing.assert_array_equal(r["state_next"], x)
    for qq in ([np.inf, 0, 0, 0], [0, 0, 0, 0], [1.2, 0, 0, 0], np.r_[np.cos(0.3), np.sin(0.3), 0, 0]):
        r = _call(step, x, [0, 0, 0], qq, np.zeros(6), 0.0)
        assert r["fault"][0] != 0 and np.all(r["currents"] == 0), qq
    r = _call(step, x, [0, 0, 0], q, [0, 0, 1e3, 0, 0, 0], 0.0)
    assert r["fault"][0] == FAULT_BITS["range_input"]
    bad_state = x.copy()
    bad_state[0] = np.nan
    r = _call(step, bad_state, [0, 0, 0], q, np.zeros(6), 0.0)
    assert r["fault"][0] == FAULT_BITS["state"] and np.all(r["currents"] == 0)
    np.testing.assert_array_equal(r["state_next"], x0)


def test_attitude_is_renormalised(models: Any) -> None:
    q = np.array([0.999, 0.02, -0.01, 0.03])
    q /= np.linalg.norm(q)
    x = models.controller.initial_state
    a = _call(models.step, x, [1e-4, 2e-4, 0], q, np.ones(6) * 0.1, 0.0)
    b = _call(models.step, x, [1e-4, 2e-4, 0], 1.05 * q, np.ones(6) * 0.1, 0.0)
    for k in STEP_OUTPUTS:
        np.testing.assert_allclose(b[k], a[k], rtol=EXACT_REL, atol=EXACT_ABS)


def test_currents_reproduce_the_wrench_unless_clipped(models: Any) -> None:
    r = _call(models.step, models.controller.initial_state, [2e-4, 0, 0], [1.0, 0, 0, 0], np.zeros(6), 0.0)
    assert r["saturated"][0] == 0
    np.testing.assert_allclose(models.actuation.wrench(r["currents"]), r["wrench"], rtol=1e-9, atol=1e-12)
    big = _call(models.step, models.controller.initial_state, [9e-3, 0, 0], [1.0, 0, 0, 0], np.zeros(6), 0.0)
    assert big["saturated"][0] == 1
    assert np.all(np.abs(big["currents"]) <= models.actuation.current_limits)


def _rls_data(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    theta = load_flotor(MODELS / "flotor.toml").theta
    ag = rng.standard_normal((n, 3)) * 3 + np.array([0, 0, 9.81])
    om = rng.standard_normal((n, 3)) * 2
    od = rng.standard_normal((n, 3)) * 50
    A = np.array(regressor.map(n)(ag.T, om.T, od.T)).reshape(6, n, 10).transpose(1, 0, 2)
    y = A @ theta + 1e-3 * rng.standard_normal((n, 6))
    return A, y, theta


def test_rls_update_is_the_identification_update() -> None:
    rng = np.random.default_rng(7)
    A, y, theta = _rls_data(300, rng)
    f = rls_update(0.9999, 6)
    rls = RecursiveLeastSquares(forgetting=0.9999)
    th, P = np.zeros(10), np.eye(10) * 1e6
    for k in range(A.shape[0]):
        ref = rls.update(A[k], y[k])
        th_c, P_c = f(th, P, A[k], y[k])
        th, P = np.array(th_c).ravel(), np.array(P_c)
        np.testing.assert_allclose(
            th, ref, rtol=IDENTIFICATION_EXACT_REL, atol=IDENTIFICATION_EXACT_REL * np.abs(ref).max()
        )
    np.testing.assert_allclose(
        P, rls._P, rtol=IDENTIFICATION_EXACT_REL, atol=IDENTIFICATION_EXACT_REL * np.abs(rls._P).max()
    )
    np.testing.assert_allclose(th, theta, rtol=0.05, atol=1e-4)


# ------------------------------------------------------------------------------------- generated sources


def test_manifest_and_regeneration(models: Any, tmp_path: Path) -> None:
    man = generate(models, tmp_path, "single")
    assert man["regenerated"] and man["precision"] == "single"
    disk = json.loads((tmp_path / "manifest.json").read_text())
    step = disk["functions"]["maglev_step"]
    assert [i["name"] for i in step["inputs"]] == ["state", "position", "attitude", "wrench_prev", "t"]
    assert [o["name"] for o in step["outputs"]] == list(STEP_OUTPUTS)
    assert step["inputs"][0]["shape"] == [models.controller.n_state, 1]
    assert set(disk["functions"]) == {"maglev_step", "maglev_observer", "maglev_rls"}
    assert all((tmp_path / f).is_file() for f in disk["files"])
    stamp = (tmp_path / "maglev_model.c").stat().st_mtime_ns
    again = generate(models, tmp_path, "single")
    assert not again["regenerated"] and again["model_hash"] == man["model_hash"]
    assert (tmp_path / "maglev_model.c").stat().st_mtime_ns == stamp
    other = generate(replace(models, rls=rls_update(0.999, 6)), tmp_path, "single")
    assert other["regenerated"] and other["model_hash"] != man["model_hash"]


def test_generated_code_has_no_mutable_global_state(gen_dir: tuple[Path, dict[str, Any]]) -> None:
    out, _ = gen_dir
    for name in ("maglev_model.c", "maglev_controller.c"):
        src = (out / name).read_text()
        # file-scope objects: every static/global definition must be const (functions are fine)
        for m in re.finditer(
            r"^(static\s+)?(?!typedef)([A-Za-z_][\w\s\*]*?)\b(\w+)\s*(\[[^\]]*\])*\s*=", src, re.M
        ):
            assert "const" in m.group(0), f"{name}: mutable file-scope object: {m.group(0)!r}"
        assert "malloc" not in src and "calloc" not in src
    assert "with_mem" in json.dumps(gen_dir[1]["options"]) and gen_dir[1]["options"]["with_mem"] is False


def _compile_strict(out: Path, cc: str, precision: str) -> None:
    build_library(out, "lib", precision, cc=cc, build_dir=f"strict-{cc}-{precision}")
    build_library(out, "example", precision, cc=cc, build_dir=f"strict-{cc}-{precision}")


@needs_cc
@pytest.mark.parametrize("precision", ["double", "single"])
def test_compiles_strictly_with_gcc(gen_dir: tuple[Path, dict[str, Any]], precision: str) -> None:
    _compile_strict(gen_dir[0], "gcc", precision)
    res = subprocess.run(
        [str(gen_dir[0] / f"strict-gcc-{precision}" / "example"), "200", "--free"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "faults 0" in res.stdout


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("clang") is None, reason="clang is not installed")
@pytest.mark.parametrize("precision", ["double", "single"])
def test_compiles_strictly_with_clang(gen_dir: tuple[Path, dict[str, Any]], precision: str) -> None:
    _compile_strict(gen_dir[0], "clang", precision)


def test_mismatched_precision_macros_do_not_compile(
    gen_dir: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    res = subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-fsyntax-only",
            "-Dcasadi_real=float",
            "-DMLV_DOUBLE",
            str(gen_dir[0] / "maglev_model.c"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode != 0 and "maglev_precision_check" in res.stderr


# --------------------------------------------------------------------------------------------------- SIL


def test_sil_step_double_and_single(
    models: Any, libs: dict[str, CLibrary], step_inputs: list[np.ndarray]
) -> None:
    f = libs["double"].function("maglev_step")
    _check_double(f.batch(step_inputs), reference_outputs(models.step, step_inputs), STEP_OUTPUTS)
    ins = _single(step_inputs)
    worst = _check_single(models.step, libs["single"].function("maglev_step").batch(ins), ins)
    assert 0 < worst <= 1


def test_sil_api_matches_the_generated_step(
    models: Any, libs: dict[str, CLibrary], step_inputs: list[np.ndarray]
) -> None:
    n = 500
    ref = reference_outputs(models.step, [a[:n] for a in step_inputs])
    c = libs["double"].controller()
    for k in range(n):
        c.state = step_inputs[0][k]
        r = c.step(step_inputs[1][k], step_inputs[2][k], step_inputs[3][k], float(step_inputs[4][k, 0]))
        np.testing.assert_array_equal(r["currents"], ref[1][k])
        np.testing.assert_array_equal(c.state, ref[2][k])
        assert r["fault"] == ref[4][k, 0] == r["rc"]


def _observer_inputs(models: Any, trajectory: dict[str, np.ndarray], n: int) -> list[np.ndarray]:
    cfg = load_codegen_config(CONFIG)
    est = EstimatorModel(load_flotor(cfg.observer_flotor), load_observer_config(cfg.observer_config))
    X = run_estimator(trajectory, est)["state"]
    rng = np.random.default_rng(11)
    rows = rng.integers(0, X.shape[0], n)
    P = trajectory["position_measured"][rows] + rng.uniform(-1e-5, 1e-5, (n, 3))
    Q = trajectory["attitude_measured"][rows] * rng.uniform(0.999, 1.001, (n, 1))
    W = trajectory["wrench_applied"][rows] + rng.uniform(-0.5, 0.5, (n, 6))
    return [X[rows], P, Q, W]


def test_sil_observer(models: Any, libs: dict[str, CLibrary], trajectory: dict[str, np.ndarray]) -> None:
    ins = _observer_inputs(models, trajectory, N_RANDOM)
    f = models.observer
    names = tuple(f.name_out())
    _check_double(libs["double"].function("maglev_observer").batch(ins), reference_outputs(f, ins), names)
    ins = _single(ins)
    assert _check_single(f, libs["single"].function("maglev_observer").batch(ins), ins) <= 1


def _rls_inputs(n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(5)
    A, y, _ = _rls_data(n + 200, rng)
    rls = RecursiveLeastSquares(forgetting=0.9999)
    Ps, ths = [], []
    for k in range(200):  # covariances along a real run
        rls.update(A[k], y[k])
        Ps.append(rls._P.ravel(order="F").copy())
        ths.append(rls.theta)
    idx = rng.integers(0, 200, n)
    return [np.array(ths)[idx], np.array(Ps)[idx], A[200:].transpose(0, 2, 1).reshape(n, 60), y[200:]]


def test_sil_rls(models: Any, libs: dict[str, CLibrary]) -> None:
    ins = _rls_inputs(2000)
    f = models.rls
    _check_double(
        libs["double"].function("maglev_rls").batch(ins), reference_outputs(f, ins), tuple(f.name_out())
    )
    # Single precision: the update of S = lam I + A P A^T cancels catastrophically once P is large (the
    # 1e6 prior), so on some samples no finite bound exists; where one does, the C respects it.
    ins = _single(ins)
    assert _check_single(f, libs["single"].function("maglev_rls").batch(ins), ins, bounded=False) <= 1
    assert rounding_error_bound(f, ins).unbounded.any()


def test_c_api_faults_are_safe_in_both_precisions(libs: dict[str, CLibrary]) -> None:
    q = np.array([1.0, 0, 0, 0])
    for prec, lib in libs.items():
        c = lib.controller()
        healthy = c.step([1e-4, 0, 0], q, None, 0.0)
        assert healthy["fault"] == 0, prec
        before = c.state
        for p, qq, w in (
            ([np.nan, 0, 0], q, None),
            ([0, 0, 0], [np.nan, 0, 0, 0], None),
            ([0, 0, 0], [0, 0, 0, 0], None),
            ([np.inf, 0, 0], q, None),
            ([0.5, 0, 0], q, None),
            ([0, 0, 0], q, [np.nan] * 6),
        ):
            r = c.step(p, qq, w, 0.002)
            assert r["fault"] != 0 and np.all(r["currents"] == 0) and np.all(r["wrench"] == 0), (
                prec,
                p,
                qq,
                w,
            )
            np.testing.assert_array_equal(c.state, before)
        assert c.step([1e-4, 0, 0], 2 * q, None, 0.004)["fault"] == FAULT_BITS["range_input"]
        assert c.step([1e-4, 0, 0], 1.05 * q, None, 0.004)["fault"] == 0


def test_two_instances_do_not_interfere(libs: dict[str, CLibrary], step_inputs: list[np.ndarray]) -> None:
    lib = libs["double"]
    a, b, solo = lib.controller(), lib.controller(), lib.controller()
    for k in range(200):
        ra = a.step(step_inputs[1][k], step_inputs[2][k], None, 0.002 * k)
        b.step(step_inputs[1][-k - 1], step_inputs[2][-k - 1], None, 0.002 * k)
        rs = solo.step(step_inputs[1][k], step_inputs[2][k], None, 0.002 * k)
        np.testing.assert_array_equal(ra["currents"], rs["currents"])
    np.testing.assert_array_equal(a.state, solo.state)
    assert not np.array_equal(a.state, b.state)


def test_closed_loop_with_the_c_step_reproduces_python(
    models: Any, libs: dict[str, CLibrary], trajectory: dict[str, np.ndarray]
) -> None:
    scn = replace(load_scenario(load_codegen_config(CONFIG).scenario), duration_s=1.0)
    tr = run_closed_loop_c(scn, libs["double"].controller())
    for k in ("position", "attitude", "wrench_command"):
        ref = trajectory[k]
        assert np.abs(tr[k] - ref).max() <= EXACT_REL * np.abs(ref).max() + EXACT_ABS, k
    assert tr["fault"].sum() == 0
    single = run_closed_loop_c(scn, libs["single"].controller())
    assert (
        np.abs(single["position"] - trajectory["position"]).max() <= CODEGEN_SINGLE_CLOSED_LOOP_POSITION_ABS
    )


# ------------------------------------------------------------------------- sanitizers, valgrind, cross


@pytest.mark.slow
@needs_cc
def test_sanitizers_run_the_same_vectors_clean(
    gen_dir: tuple[Path, dict[str, Any]],
    libs: dict[str, CLibrary],
    step_inputs: list[np.ndarray],
    models: Any,
    trajectory: dict[str, np.ndarray],
) -> None:
    out, _ = gen_dir
    for prec in ("double", "single"):
        drv = build_library(out, "driver", prec, cc="gcc", sanitize="address,undefined")
        ins = step_inputs if prec == "double" else _single(step_inputs)
        n_out = sum(models.step.nnz_out(i) for i in range(models.step.n_out()))
        got = run_driver(drv, "maglev_step", np.hstack(ins), n_out)
        want = np.hstack(libs[prec].function("maglev_step").batch(ins))
        np.testing.assert_array_equal(got, want)
        run_driver(drv, "api", api_records(ins), n_out)
        oins = _observer_inputs(models, trajectory, N_RANDOM)
        run_driver(
            drv,
            "maglev_observer",
            np.hstack(oins),
            sum(models.observer.nnz_out(i) for i in range(models.observer.n_out())),
        )
        rins = _rls_inputs(N_RANDOM)
        run_driver(drv, "maglev_rls", np.hstack(rins), 110)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_valgrind_memcheck_clean(
    gen_dir: tuple[Path, dict[str, Any]],
    step_inputs: list[np.ndarray],
    models: Any,
    trajectory: dict[str, np.ndarray],
) -> None:
    out, _ = gen_dir
    drv = build_library(out, "driver", "double", cc="gcc", build_dir="build-valgrind")
    vg = ["valgrind", "--error-exitcode=3", "--leak-check=full", "--errors-for-leak-kinds=all", "-q"]
    n_out = sum(models.step.nnz_out(i) for i in range(models.step.n_out()))
    run_driver(drv, "maglev_step", np.hstack(step_inputs), n_out, prefix=vg)
    run_driver(drv, "api", api_records(step_inputs), n_out, prefix=vg)
    oins = _observer_inputs(models, trajectory, N_RANDOM)
    run_driver(
        drv,
        "maglev_observer",
        np.hstack(oins),
        sum(models.observer.nnz_out(i) for i in range(models.observer.n_out())),
        prefix=vg,
    )
    run_driver(drv, "maglev_rls", np.hstack(_rls_inputs(N_RANDOM)), 110, prefix=vg)


@pytest.mark.slow
@pytest.mark.skipif(
    shutil.which("arm-none-eabi-gcc") is None,
    reason="arm-none-eabi-gcc is not installed (apt: gcc-arm-none-eabi)",
)
def test_cross_compiles_for_cortex_m4f_without_warnings(gen_dir: tuple[Path, dict[str, Any]]) -> None:
    size = arm_size(gen_dir[0])
    assert size["text"] > 0 and size["data"] == 0 and size["bss"] == 0


@pytest.mark.slow
@needs_cc
def test_rcc_configuration_generates_and_matches(tmp_path: Path) -> None:
    """The RCC loop of Chapter 6 with observers (models/codegen_rcc.toml): SIL on 2000 random inputs."""
    pytest.importorskip("workbench.control")
    m = build_models(load_codegen_config(MODELS / "codegen_rcc.toml"))
    man = generate(m, tmp_path, "double")
    scn = replace(load_scenario(load_codegen_config(MODELS / "codegen_rcc.toml").scenario), duration_s=0.5)
    tr = (
        Simulator(replace(scn, controller=guarded_controller_model(m.controller, m.step)), compiled=False)
        .run()
        .signals
    )
    wp = np.vstack([np.zeros((1, 6)), tr["wrench_applied"][:-1]])
    ins = random_step_inputs(
        controller_states(m.controller, tr),
        2000,
        np.random.default_rng(3),
        around=(tr["position_measured"], tr["attitude_measured"], wp),
        position_m=1e-5,
        angle_rad=1e-4,
        force_N=0.1,
        torque_Nm=1e-3,
    )
    lib = {p: CLibrary(build_library(tmp_path, "shared", p, cc="gcc"), man, p) for p in ("double", "single")}
    _check_double(
        lib["double"].function("maglev_step").batch(ins), reference_outputs(m.step, ins), STEP_OUTPUTS
    )
    s_ins = _single(ins)
    assert _check_single(m.step, lib["single"].function("maglev_step").batch(s_ins), s_ins) <= 1
    c_tr = run_closed_loop_c(scn, lib["double"].controller())
    assert (
        np.abs(c_tr["position"] - tr["position"]).max()
        <= EXACT_REL * np.abs(tr["position"]).max() + EXACT_ABS
    )
