"""The RCC controller step (500 Hz) with its velocity source, as a CasADi Function and a
:class:`~workbench.model.controller.ControllerModel`.

**Velocity sources** (:data:`VELOCITY_SOURCES`): ``true`` (the plant's velocities: the linear analysis,
and in simulation through the controller's ``plant_state`` input; never on a rig), ``differentiated``
(backward difference of the measured pose through a discrete Butterworth low-pass, ``scipy.signal``),
``observer`` (the uncorrected velocity observer of :mod:`workbench.estimation.observers`),
``output_corrected`` ((5.92)/(5.93)), ``input_corrected`` (the second observer of
:mod:`workbench.estimation.corrected_observers`) and ``contact_band`` (the steady-state Kalman observer of
:mod:`workbench.estimation.contact_band_observer`, designed for the controller's model and the configured
sensor noise; not in the linear analysis, see :data:`~workbench.control.configuration.STEP_VELOCITY_SOURCES`).
The observer is composed inside the controller step: the step first advances the observer over the last
interval with the measurement of ``t_(k-1)`` and ``wrench_prev`` (the wrench actually applied over
``[t_(k-1), t_k)``, including any excitation and delay), then reads its estimates at ``t_k``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from workbench.control.configuration import (
    OBSERVER_SOURCES,
    STEP_VELOCITY_SOURCES,
    RCCConfig,
    load_control_config,
    resolve_relative,
)
from workbench.control.law import N_PARAMS, law_expressions, unpack_params
from workbench.core.model_files import ModelFileError, get_str, require_keys
from workbench.estimation.contact_band_observer import (
    ContactBandDesign,
    _design_key,
    build_contact_band_update,
    contact_band_state,
    design_contact_band,
)
from workbench.estimation.observers import (
    EstimatorModel,
    all_finite,
    build_estimator_update,
    build_wrench_setter,
    cached_function,
    model_key,
    select,
    valid_attitude,
)
from workbench.estimation.observers import initial_state as observer_initial_state
from workbench.model.controller import PLANT_STATE_INPUT, STEP_INPUTS, STEP_OUTPUTS, ControllerModel
from workbench.model.plant import N_STATE
from workbench.model.quaternion import quat_conjugate, quat_log, quat_multiply, rotation_matrix
from workbench.model.rigid_body import FlotorParams
from workbench.model.sensor import SensorModel

__all__ = [
    "ATTITUDE_SINGULAR_Q0",
    "FLAG_NAMES",
    "build_rcc_step",
    "contact_band_design",
    "controller_from_table",
    "rcc_controller",
]

#: Controller flags: non-finite measurement (command held), coil current beyond its limit, |q_e0| < 0.1.
FLAG_NAMES = ("measurement_fault", "current_saturation", "attitude_singular")
#: |q_e0| below which the attitude law (which divides by q_e0) is flagged as near its singularity.
ATTITUDE_SINGULAR_Q0 = 0.1


def _observer_update(cfg: RCCConfig, source: str) -> tuple[ca.Function, np.ndarray]:
    """The observer's discrete update and its initial state (at rest at the reference pose).

    The update is built once per observer model in the process (the cache and keys of the offline runs,
    :func:`workbench.estimation.observers.cached_function`): building it costs far more than the rest of a
    controller, and the studies build controllers of one model with many gains."""
    emodel = EstimatorModel(cfg.model, cfg.observer)  # type: ignore[arg-type]
    x1 = np.asarray(observer_initial_state(emodel, cfg.position_ref, cfg.attitude_ref), dtype=float)
    if source == "input_corrected":
        from workbench.estimation.corrected_observers import build_corrected_update

        fun = cached_function(
            ("corrected_update", *model_key(emodel), None), lambda: build_corrected_update(emodel)
        )
        return fun, np.concatenate([x1, x1])
    fun = cached_function(
        ("estimator_update", *model_key(emodel), None), lambda: build_estimator_update(emodel)
    )
    return fun, x1


def contact_band_design(cfg: RCCConfig) -> ContactBandDesign:
    """The contact-band observer of a configuration: Kalman gains for the controller's model and the
    configuration's sensor noise and quantisation (``cfg.position_noise_m`` ...)."""
    if cfg.contact_band is None:
        raise ValueError(f"RCCConfig {cfg.name}: no contact-band configuration")
    sensor = SensorModel(
        position_noise_m=cfg.position_noise_m,
        attitude_noise_rad=cfg.attitude_noise_rad,
        position_quantum_m=cfg.position_quantum_m,
        attitude_quantum_rad=cfg.attitude_quantum_rad,
    )
    return design_contact_band(cfg.model, cfg.contact_band, sensor)


def _contact_band_wrench_setter(design: ContactBandDesign) -> ca.Function:
    """``(state, wrench) -> state_set``: the contact-band state with its stored applied force and torque
    replaced as its update would store them (with the attitude it stored, ``q_last``); a non-finite wrench
    keeps the stored ones (the update's hold)."""
    from workbench.estimation.contact_band_observer import _layout

    layout = _layout(design)
    n = sum(k for _, k in layout)
    x, w = ca.SX.sym("state", n), ca.SX.sym("wrench", 6)
    parts, i = {}, 0
    for name, k in layout:
        parts[name] = x[i : i + k]
        i += k
    R = rotation_matrix(parts["q_last"])
    com = ca.DM(design.flotor.com)
    g = ca.DM([0.0, 0.0, -design.config.gravity_m_s2])
    ok = all_finite(w)
    parts["force_prev"] = select(ok, ca.mtimes(R, w[0:3]) + design.flotor.mass * g, parts["force_prev"])
    t_new = ca.mtimes(R, w[3:6] - ca.cross(com, w[0:3]))
    parts["torque_prev"] = select(ok, t_new, parts["torque_prev"])
    return ca.Function(
        "contact_band_set_wrench",
        [x, w],
        [ca.vertcat(*[parts[name] for name, _ in layout])],
        ["state", "wrench"],
        ["state_set"],
    )


def _source_state_size(cfg: RCCConfig, source: str) -> int:
    if source == "true":
        return 0
    if source == "differentiated":
        return 7 + 6 * cfg.differentiator.order
    if source == "contact_band":
        return len(contact_band_state(contact_band_design(cfg), cfg.position_ref, cfg.attitude_ref)) + 7
    return int(_observer_update(cfg, source)[0].size1_in(0)) + 7


def build_rcc_step(
    cfg: RCCConfig, source: str | None = None, true_velocity: bool = False, model_input: bool = False
) -> tuple[ca.Function, np.ndarray, tuple[tuple[str, int], ...]]:
    """The controller step with the law parameters as an input.

    Returns ``(step, x0, signal_names)``; ``step(state, position, attitude, wrench_prev, t, velocity,
    omega_body, params) -> (wrench, state_next, signals)``. ``velocity``/``omega_body`` (true plant
    velocities) are used only by the ``true`` source (pass anything otherwise); ``params`` as
    :func:`pack_params`. State: ``[started (1), source state]``. With ``model_input`` the law's model (the
    10 inertial parameters ``theta`` of :attr:`~workbench.model.rigid_body.FlotorParams.theta`, SI) is a
    ninth input ``theta`` instead of the configuration's model (the observers keep the configuration's).
    """
    source = cfg.velocity_source if source is None else source
    if source not in STEP_VELOCITY_SOURCES:
        raise ValueError(f"velocity source must be one of {STEP_VELOCITY_SOURCES}, got {source!r}")
    if source == "true" and not true_velocity:
        raise ValueError(
            "velocity source 'true' needs the plant state: use build_rcc_step(true_velocity=True)"
        )
    T = 1.0 / cfg.rate_hz
    model = cfg.model
    ns = _source_state_size(cfg, source)
    s = ca.SX.sym("state", 1 + ns)
    p, q = ca.SX.sym("position", 3), ca.SX.sym("attitude", 4)
    w_prev, t = ca.SX.sym("wrench_prev", 6), ca.SX.sym("t", 1)
    v_true, w_true = ca.SX.sym("velocity", 3), ca.SX.sym("omega_body", 3)
    prm = ca.SX.sym("params", N_PARAMS)
    theta_in = ca.SX.sym("theta", 10)
    started = s[0]
    st = s[1:]
    ok = ca.logic_and(all_finite(p, q), valid_attitude(q))
    # A comparison, not ``1 - started``: if_else takes any non-zero condition as true, so a started flag
    # off 1 by rounding (e.g. in an equilibrium search) must not re-select the first-update branch.
    first = started < 0.5
    extra_sig: list[Any] = []
    extra_names: list[tuple[str, int]] = []

    if source == "true":
        p_u, q_u = select(ok, p, ca.DM.zeros(3)), select(ok, q, ca.DM([1, 0, 0, 0]))
        v, w = v_true, w_true
        st_next = ca.SX(0, 1)
    elif source == "differentiated":
        A, B, C, D = cfg.differentiator.state_space(cfg.rate_hz)
        n = cfg.differentiator.order
        p_prev, q_prev = st[0:3], st[3:7]
        p_u, q_u = select(ok, p, p_prev), select(ok, q, q_prev)
        # On the first update there is no earlier pose: start from rest instead of a spurious jump.
        p_prev = select(first, p_u, p_prev)
        q_prev = select(first, q_u, q_prev)
        raw = ca.vertcat((p_u - p_prev) / T, quat_log(quat_multiply(quat_conjugate(q_prev), q_u)) / T)
        xf = st[7:]
        outs, nxt = [], []
        for j in range(6):
            xj = xf[j * n : (j + 1) * n]
            outs.append(ca.mtimes(ca.DM(C), xj) + ca.DM(D) * raw[j])
            nxt.append(ca.mtimes(ca.DM(A), xj) + ca.DM(B) * raw[j])
        y = ca.vertcat(*outs)
        v, w = y[0:3], y[3:6]
        st_next = ca.vertcat(p_u, q_u, *nxt)
    elif source == "contact_band":
        design = contact_band_design(cfg)
        upd = cached_function(_design_key(design), lambda: build_contact_band_update(design))
        set_w = _contact_band_wrench_setter(design)
        n_o = int(upd.size1_in(0))
        xo = st[0:n_o]
        p_prev, q_prev = st[n_o : n_o + 3], st[n_o + 3 : n_o + 7]
        # As for the other observers: the stored state is at t_(k-1) with the wrench then unknown; set the
        # one applied over the last interval, then one update predicts to t_k and corrects.
        x_in = select(first, xo, set_w(xo, w_prev))
        now = upd(state=x_in, position=p, attitude=q, wrench=w_prev)
        p_u, q_u = select(ok, p, p_prev), select(ok, q, q_prev)
        v, w = now["velocity"], now["omega_body"]
        st_next = ca.vertcat(now["state_next"], p_u, q_u)
        extra_sig = [now["wrench_est"], now["flags"]]
        extra_names = [("wrench_est", 6), ("observer_flags", 4)]
    else:
        upd, _ = _observer_update(cfg, source)
        emodel = EstimatorModel(cfg.model, cfg.observer)  # type: ignore[arg-type]
        set_w = build_wrench_setter(emodel, corrected=source == "input_corrected")
        n_o = int(upd.size1_in(0))
        xo = st[0:n_o]
        p_prev, q_prev = st[n_o : n_o + 3], st[n_o + 3 : n_o + 7]
        # The stored observer state is at t_(k-1) with the wrench then unknown; set the one applied over the
        # last interval (the start state already holds its own), then one update integrates to t_k.
        x_in = select(first, xo, set_w(xo, w_prev))
        now = upd(state=x_in, position=p, attitude=q, wrench=w_prev)
        p_u, q_u = select(ok, p, p_prev), select(ok, q, q_prev)
        if source == "observer":
            v, w = now["velocity"], now["omega_body"]
        elif source == "output_corrected":
            v, w = now["velocity_corrected"], now["omega_body_corrected"]
        else:
            v, w = now["velocity_input_corrected"], now["omega_body_input_corrected"]
        st_next = ca.vertcat(now["state_next"], p_u, q_u)
        extra_sig = [now["wrench_est"], now["flags"]]
        extra_names = [("wrench_est", 6), ("observer_flags", 4)]

    q_n = q_u / ca.norm_2(q_u)
    r_R, K = unpack_params(prm)
    g = ca.DM([0.0, 0.0, -cfg.gravity_m_s2])
    R_ref = rotation_matrix(ca.DM(cfg.attitude_ref))
    pR_ref = ca.DM(cfg.position_ref) + ca.mtimes(R_ref, r_R)
    theta = theta_in if model_input else ca.DM(model.theta)
    o = law_expressions(theta, r_R, p_u, v, q_n, w, pR_ref, ca.DM(cfg.attitude_ref), K, g)
    wrench = select(ok, o["wrench"], w_prev)
    if cfg.limits.actuation is not None:
        cur = ca.mtimes(ca.DM(cfg.limits.actuation.inverse), wrench)
        lim = ca.DM(cfg.limits.actuation.current_limits)
        sat = ca.mmax(ca.fabs(cur) / lim) > 1
        if cfg.saturate_currents:
            wrench = ca.mtimes(ca.DM(cfg.limits.actuation.matrix), ca.fmin(ca.fmax(cur, -lim), lim))
    else:
        sat = ca.logic_or(
            ca.norm_2(wrench[0:3]) > cfg.limits.force_N, ca.norm_2(wrench[3:6]) > cfg.limits.torque_Nm
        )
    flags = ca.vertcat(1 - ok, sat, ca.fabs(o["q0"]) < ATTITUDE_SINGULAR_Q0)
    signals = ca.vertcat(o["wrench"], o["e"], o["b"], v, w, *extra_sig, flags)
    names = (
        ("wrench_rcc", 6),
        ("remote_centre_error", 3),
        ("attitude_error", 3),
        ("velocity", 3),
        ("omega_body", 3),
        *extra_names,
        ("flags", 3),
    )
    step = ca.Function(
        f"rcc_{source}",
        [s, p, q, w_prev, t, v_true, w_true, prm, *([theta_in] if model_input else [])],
        [wrench, ca.vertcat(1, st_next), signals],
        [*STEP_INPUTS, "velocity", "omega_body", "params", *(["theta"] if model_input else [])],
        list(STEP_OUTPUTS),
    )
    x0 = np.zeros(1 + ns)
    if source == "differentiated":
        x0[1:8] = np.concatenate([cfg.position_ref, cfg.attitude_ref])
    elif source == "contact_band":
        xc = contact_band_state(contact_band_design(cfg), cfg.position_ref, cfg.attitude_ref)
        x0[1:] = np.concatenate([xc, cfg.position_ref, cfg.attitude_ref])
    elif source in OBSERVER_SOURCES:
        x0[1:] = np.concatenate([_observer_update(cfg, source)[1], cfg.position_ref, cfg.attitude_ref])
    return step, x0, names


def rcc_controller(cfg: RCCConfig) -> ControllerModel:
    """The RCC :class:`~workbench.model.controller.ControllerModel` of a configuration.

    Signals: ``wrench_rcc`` (6), ``remote_centre_error`` (3, m), ``attitude_error`` (3, b), ``velocity``
    (3, m/s, the source's), ``omega_body`` (3, rad/s), for observer sources ``wrench_est`` (6, estimated
    environment wrench, body frame about the origin) and ``observer_flags`` (4), then ``flags``
    (:data:`FLAG_NAMES`). The ``true`` source reads the simulator's plant state (the step's sixth input
    ``plant_state``, :data:`workbench.model.controller.PLANT_STATE_INPUT`): an idealised, simulation-only
    controller (pose still measured, velocities true).
    """
    true = cfg.velocity_source == "true"
    step, x0, names = build_rcc_step(cfg, true_velocity=true)
    s = ca.SX.sym("state", step.size1_in(0))
    p, q = ca.SX.sym("position", 3), ca.SX.sym("attitude", 4)
    w, t = ca.SX.sym("wrench_prev", 6), ca.SX.sym("t", 1)
    ins = [s, p, q, w, t]
    if true:
        xp = ca.SX.sym(PLANT_STATE_INPUT, N_STATE)
        out = step(s, p, q, w, t, xp[3:6], xp[10:13], ca.DM(cfg.params))
        ins.append(xp)
    else:
        out = step(s, p, q, w, t, ca.DM.zeros(3), ca.DM.zeros(3), ca.DM(cfg.params))
    in_names = [*STEP_INPUTS, PLANT_STATE_INPUT] if true else list(STEP_INPUTS)
    f = ca.Function(f"rcc_{cfg.name}", ins, list(out), in_names, list(STEP_OUTPUTS))
    return ControllerModel.create(f"rcc:{cfg.name}", f, x0, names)


def controller_from_table(
    table: dict[str, Any], path: str | Path, plant: FlotorParams, rate: float
) -> ControllerModel:
    """A scenario's ``[controller] type = "rcc"`` table: ``config = "<path to models/control/*.toml>"``.

    The configuration's rate must equal the scenario's. ``plant`` is unused by the controller (it has its
    own model) and is accepted for the scenario-loader interface.
    """
    path = Path(path)
    require_keys(table, path=path, name="controller", required=("type", "config"))
    get_str(table, "type", path=path, name="controller", choices=("rcc",))
    cfg = load_control_config(resolve_relative(path, get_str(table, "config", path=path, name="controller")))
    if abs(cfg.rate_hz - rate) > 1e-9:
        raise ModelFileError(
            f"{path}: [controller] config: the RCC configuration runs at {cfg.rate_hz} Hz, the scenario "
            f"at {rate} Hz"
        )
    try:
        return rcc_controller(cfg)
    except ValueError as exc:
        raise ModelFileError(f"{path}: [controller] {exc}") from None
