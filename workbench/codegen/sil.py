"""Software in the loop: input vectors of the generated functions and the checks of the C against the model.

Inputs: :func:`sil_step_inputs`, :func:`sil_observer_inputs` and :func:`sil_rls_inputs` draw random inputs
of ``maglev_step`` (near a closed-loop trajectory of the guarded symbolic step, :func:`reference_trajectory`,
and over the operating range), ``maglev_observer`` and ``maglev_rls``; :func:`reference_outputs` evaluates
the symbolic model on them (CasADi's virtual machine). Checks: double-precision C must agree with the
model to :data:`~workbench.core.tolerances.EXACT_REL` (:func:`double_error`), single-precision C must lie
within the derived rounding-error bound (:func:`single_check`, :mod:`workbench.codegen.rounding_error`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from workbench.codegen.models import (
    RLS_SINGLE_PRIOR,
    GeneratedModels,
    guarded_controller_model,
    rls_initial_sqrt,
)
from workbench.model.controller import STEP_INPUTS, ControllerModel

__all__ = [
    "SingleCheck",
    "api_records",
    "controller_states",
    "double_error",
    "random_step_inputs",
    "reference_outputs",
    "reference_trajectory",
    "rls_data",
    "sil_observer_inputs",
    "sil_rls_inputs",
    "sil_step_inputs",
    "single_check",
    "to_single",
]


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
