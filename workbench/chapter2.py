"""Reproducing thesis Chapter 2 in simulation: identification of the flotor and the added-part configurations.

For each configuration of ``models/configurations/`` (Tables 2.2–2.7) the identification scenario
(``models/scenarios/identification_flotor.toml``: PID hover, filtered PRBS excitation, the calibrated
"thesis noise" sensor) is run with the configuration's composite body as the true plant, the excitation
amplitudes rescaled so that the motion stays within about 1 mm and 1 mrad (2.4.1), and the log is
identified by least squares, recursive least squares and physically consistent least squares. The
estimated changes against the flotor alone are laid beside the true (simulated) changes and the thesis's
own figures.

The noise-bias effect of Section 2.7 is reproduced by identifying the flotor alone from unfiltered poses:
the measured shrinkage is compared with Table 2.8 and with the prediction (2.21),
``E[theta'] = (A^T A + Sigma)^-1 A^T A theta``, where ``Sigma`` is the covariance of the regressor error.
``Sigma`` is computed two ways: from the sensor model alone (noise replicas added to the true poses:
the errors-in-variables assumption of (2.21)), and from the run itself (noisy minus true regressor), so that
the part of the discrepancy due to the feedback loop (the controller reacts to the same noise, so the
wrench is correlated with the regressor error, ``E[W^T y] != 0``) is visible.

"The thesis's noise level" is not given in the thesis; it is defined here as the white sensor noise
(position, m; attitude, rad) for which identification on unfiltered poses reproduces Table 2.8's
shrinkage of the mass (0.604 -> 0.360 kg) and of the trace of the inertia (2.638 -> 1.593 g m^2) under
this excitation (:func:`calibrate_noise`).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from workbench.identification import (
    IdentificationResult,
    consistent_least_squares,
    least_squares,
    motion_from_log,
    noise_bias_prediction,
    normal_equations,
    recursive_least_squares,
    stacked_regressor,
)
from workbench.log_format import IdentificationLog, log_from_arrays, log_from_signals, write_log
from workbench.rigid_body import FlotorParams
from workbench.units import CM, G_M2

__all__ = [
    "ACCEPTANCE",
    "TABLE_2_8",
    "ConfigurationStudy",
    "NoiseBiasStudy",
    "calibrate_noise",
    "design_excitation",
    "noise_bias_study",
    "peak_motion",
    "run_configuration",
    "run_study",
]

_LOG = logging.getLogger(__name__)
ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SCENARIO = ROOT / "models" / "scenarios" / "identification_flotor.toml"
DEFAULT_CONFIGURATIONS = ROOT / "models" / "configurations"
CONFIGURATION_ORDER = (
    "flotor_alone",
    "washer",
    "washer_steel_block",
    "washer_plate_56deg",
    "washer_plate_146deg",
    "washer_jr3",
)

#: Table 2.8 of the thesis ("Results For Flotor Parameter Identification Using Unfiltered Position Data"),
#: SI: mass kg, centre of mass m, inertia about the origin kg m^2; and Table 2.2 (the filtered estimate of
#: the same flotor) that it shrank from.
TABLE_2_8: dict[str, Any] = {
    "mass": 0.360,
    "com": np.zeros(3),
    "inertia": np.array([[0.532, -0.010, 0.021], [-0.010, 0.568, -0.013], [0.021, -0.013, 0.493]]) * G_M2,
    "mass_filtered": 0.604,
    "inertia_filtered": np.array([[0.781, 0.003, -0.007], [0.003, 0.819, -0.005], [-0.007, -0.005, 1.038]])
    * G_M2,
}
#: Shrinkage targets of the noise calibration: mass ratio and inertia-trace ratio of Table 2.8 / Table 2.2.
TARGET_MASS_RATIO = TABLE_2_8["mass"] / TABLE_2_8["mass_filtered"]
TARGET_TRACE_RATIO = float(np.trace(TABLE_2_8["inertia"]) / np.trace(TABLE_2_8["inertia_filtered"]))

#: Acceptance of issue #3: mass (relative), centre of mass (m, Euclidean), inertia entries (relative to the
#: entry's magnitude plus an absolute floor, kg m^2), RLS against LS (relative, see :func:`rls_vs_ls`).
ACCEPTANCE = {
    "mass_rel": 0.01,
    "com_m": 1e-3,
    "inertia_rel": 0.05,
    "inertia_abs": 0.02 * G_M2,
    "rls_rel": 0.01,
}
#: Limits of the excitation design (2.4.1): peak displacement (m) and angle (rad).
MOTION_LIMITS = (1.0e-3, 1.0e-3)


# -- simulation helpers -----------------------------------------------------------------------------------


def _simulate(scn: Any) -> Any:
    from workbench.simulate import simulate

    return simulate(scn, progress=False)


#: Start of the window in which peak motion is measured, s: the first control update of a run with a
#: computation delay applies no wrench, and the body's 2 ms fall and its recovery are not excitation.
PEAK_SKIP_S = 1.0


def peak_motion(signals: dict[str, np.ndarray], skip_s: float = PEAK_SKIP_S) -> tuple[float, float]:
    """Peak true displacement (m, largest axis) and rotation angle (rad, largest axis) after ``skip_s``."""
    from workbench.identification import _qlog

    k0 = int(np.searchsorted(np.asarray(signals["t"]), skip_s))
    p = np.asarray(signals["position"])[k0:]
    q = np.asarray(signals["attitude"])[k0:]
    return float(np.abs(p).max()), float(np.abs(_qlog(q)).max())


def design_excitation(scn: Any, limits: tuple[float, float] = MOTION_LIMITS) -> Any:
    """Choose the excitation amplitudes so that the peak motion stays within ``limits`` (m, rad).

    The closed loop is linear at these amplitudes. A force-only trial sets the force amplitude for a peak
    displacement of ``limits[0]``, a torque-only trial the torque amplitude for a peak angle of
    ``limits[1]``; then both are scaled by a common factor so that the combined motion also stays within
    both limits (forces rotate the body too, about the centre of mass off the origin).
    """
    if scn.excitation is None:
        raise ValueError(f"scenario {scn.name}: no [excitation] to design")
    exc = scn.excitation

    def peaks(force: float, torque: float) -> tuple[float, float]:
        trial = dataclasses.replace(
            scn, excitation=dataclasses.replace(exc, amplitude_force_N=force, amplitude_torque_Nm=torque)
        )
        return peak_motion(_simulate(trial).signals)

    force = exc.amplitude_force_N * limits[0] / peaks(exc.amplitude_force_N, 0.0)[0]
    torque = exc.amplitude_torque_Nm * limits[1] / peaks(0.0, exc.amplitude_torque_Nm)[1]
    pos, ang = peaks(force, torque)
    common = min(1.0, limits[0] / pos, limits[1] / ang)
    return dataclasses.replace(
        scn,
        excitation=dataclasses.replace(
            exc, amplitude_force_N=force * common, amplitude_torque_Nm=torque * common
        ),
    )


def _true_log(signals: dict[str, np.ndarray], source: str) -> IdentificationLog:
    """The log a perfect sensor would give: true poses at t_k with the applied wrench."""
    p, q, w = signals["position"], signals["attitude"], signals["wrench_applied"]
    cols: dict[str, Any] = {"t": signals["t"]}
    cols.update({c: p[:, j] for j, c in enumerate("xyz")})
    cols.update({c: q[:, j] for j, c in enumerate(("qw", "qx", "qy", "qz"))})
    cols.update({c: w[:, j] for j, c in enumerate(("fx", "fy", "fz", "tx", "ty", "tz"))})
    return log_from_arrays(cols, source=source)


def shrinkage(result: IdentificationResult, truth: FlotorParams) -> tuple[float, float]:
    """Mass ratio and inertia-trace ratio of an estimate to the truth."""
    return result.mass / truth.mass, float(np.trace(result.inertia) / np.trace(truth.inertia))


def calibrate_noise(
    scn: Any,
    target_mass_ratio: float = TARGET_MASS_RATIO,
    target_trace_ratio: float = TARGET_TRACE_RATIO,
    iterations: int = 6,
) -> tuple[Any, list[dict[str, float]]]:
    """Find the white sensor noise that reproduces Table 2.8's shrinkage on unfiltered poses.

    The bias (2.21) of a single parameter behaves like ``ratio = S / (S + c sigma^2)``, so each step
    rescales ``sigma`` by ``sqrt((1/target - 1) / (1/measured - 1))``: the position noise from the mass
    ratio, the attitude noise from the inertia-trace ratio. Returns the calibrated scenario and the
    iteration history.
    """
    history = []
    for _ in range(iterations):
        res = _simulate(scn)
        r = least_squares(
            motion_from_log(log_from_signals(res.signals), prefilter="none"),
            rate_hz=scn.rate_hz,
            check_excitation=False,
        )
        mass_ratio, trace_ratio = shrinkage(r, scn.flotor)
        history.append(
            {
                "position_noise_m": scn.sensor.position_noise_m,
                "attitude_noise_rad": scn.sensor.attitude_noise_rad,
                "mass_ratio": mass_ratio,
                "trace_ratio": trace_ratio,
            }
        )
        _LOG.info("calibration: %s", history[-1])

        def step(ratio: float, target: float) -> float:
            ratio = min(max(ratio, 1e-3), 0.999)
            return math.sqrt((1 / target - 1) / (1 / ratio - 1))

        sensor = dataclasses.replace(
            scn.sensor,
            position_noise_m=scn.sensor.position_noise_m * step(mass_ratio, target_mass_ratio),
            attitude_noise_rad=scn.sensor.attitude_noise_rad * step(trace_ratio, target_trace_ratio),
        )
        scn = dataclasses.replace(scn, sensor=sensor)
    return scn, history


# -- one configuration ------------------------------------------------------------------------------------


def rls_vs_ls(rls: IdentificationResult, ls: IdentificationResult) -> dict[str, float]:
    """Relative differences of RLS from LS: mass ``|dm|/m``, inertia ``|dJ|_F / |J|_F`` and first moment
    ``|d(m c)| / (m L)`` with ``L`` the identification's reference length (0.05 m)."""
    from workbench.identification import TORQUE_LENGTH_M

    d = rls.theta - ls.theta
    return {
        "mass": abs(d[0]) / ls.mass,
        "inertia": float(np.linalg.norm(rls.inertia - ls.inertia) / np.linalg.norm(ls.inertia)),
        "first_moment": float(np.linalg.norm(d[1:4]) / (ls.mass * TORQUE_LENGTH_M)),
    }


def errors(result: IdentificationResult, truth: FlotorParams) -> dict[str, Any]:
    """Errors of an estimate against the truth, and whether each meets :data:`ACCEPTANCE`."""
    dJ = result.inertia - truth.inertia
    bound = ACCEPTANCE["inertia_rel"] * np.abs(truth.inertia) + ACCEPTANCE["inertia_abs"]
    mass_rel = abs(result.mass - truth.mass) / truth.mass
    com_err = float(np.linalg.norm(result.com - truth.com))
    return {
        "mass_rel": mass_rel,
        "com_m": com_err,
        "inertia_abs_error": dJ.tolist(),
        "inertia_worst_fraction_of_bound": float(np.max(np.abs(dJ) / bound)),
        "mass_ok": bool(mass_rel <= ACCEPTANCE["mass_rel"]),
        "com_ok": bool(com_err <= ACCEPTANCE["com_m"]),
        "inertia_ok": bool(np.all(np.abs(dJ) <= bound)),
    }


@dataclass(frozen=True)
class ConfigurationStudy:
    """The identification of one configuration: truth, estimates, errors, motion and the thesis's figures."""

    name: str
    truth: FlotorParams
    ls: IdentificationResult
    rls: IdentificationResult
    consistent: IdentificationResult
    peak_position_m: float
    peak_angle_rad: float
    amplitude_force_N: float
    amplitude_torque_Nm: float
    thesis: Any = None
    log: IdentificationLog | None = None


def with_plant(scn: Any, truth: FlotorParams, name: str) -> Any:
    """The scenario with ``truth`` as the plant and a PID (default gains) whose gravity feedforward uses it.

    Keeping the feedforward model equal to the plant starts every configuration in equilibrium; with the
    flotor-alone model, the added parts' weight and gravity torque would first sag the body by millimetres
    and tens of milliradians until the integrators caught up.
    """
    from workbench.pid import PIDGains, pid_controller

    return dataclasses.replace(
        scn,
        name=f"identification_{name}",
        flotor=truth,
        controller=pid_controller(PIDGains(), truth, scn.rate_hz),
    )


def run_configuration(scn: Any, truth: FlotorParams, name: str, thesis: Any = None) -> ConfigurationStudy:
    """Simulate the identification experiment with ``truth`` as the plant and identify it three ways."""
    scn = design_excitation(with_plant(scn, truth, name))
    res = _simulate(scn)
    log = log_from_signals(res.signals, source=f"simulation:{name}")
    pos, ang = peak_motion(res.signals)
    rate = scn.rate_hz
    ls = least_squares(motion_from_log(log, prefilter="elliptic"), rate_hz=rate, source=name)
    cons = consistent_least_squares(motion_from_log(log, prefilter="elliptic"), rate_hz=rate, source=name)
    rls, _ = recursive_least_squares(motion_from_log(log, prefilter="butterworth"), rate_hz=rate, source=name)
    study = ConfigurationStudy(
        name,
        truth,
        ls,
        rls,
        cons,
        pos,
        ang,
        scn.excitation.amplitude_force_N,
        scn.excitation.amplitude_torque_Nm,
        thesis,
        log,
    )
    return study


# -- noise bias (Section 2.7) ------------------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseBiasStudy:
    """Identification on unfiltered poses against Table 2.8 and the prediction (2.21)."""

    truth: FlotorParams
    unfiltered: IdentificationResult
    filtered: IdentificationResult
    unbiased_theta: np.ndarray
    predicted_model: np.ndarray
    predicted_empirical: np.ndarray
    cross_terms: dict[str, float]


def noise_bias_study(scn: Any, replicas: int = 4) -> NoiseBiasStudy:
    """Section 2.7: shrinkage of the unfiltered estimate, measured and predicted by (2.21).

    ``unbiased_theta`` is least squares on the true poses of the same run (the estimator ``theta-hat`` of
    (2.21)); ``predicted_model`` uses ``Sigma`` from ``replicas`` independent sensor-noise sequences added
    to the true poses (noise independent of the wrench, as (2.21) assumes); ``predicted_empirical`` uses
    ``Sigma = W^T W`` of the run's own regressor error ``W``. ``cross_terms`` gives the sizes of the terms
    (2.21) drops, relative to ``|A^T A theta|``: ``W^T y`` (correlation of the error with the wrench
    through the feedback loop) and ``A^T W`` (finite-sample correlation).
    """
    res = _simulate(scn)
    rate = scn.rate_hz
    log = log_from_signals(res.signals, source="simulation:noise_bias")
    true_log = _true_log(res.signals, "simulation:noise_bias (true poses)")
    m_noisy = motion_from_log(log, prefilter="none")
    m_true = motion_from_log(true_log, prefilter="none")
    unfiltered = least_squares(m_noisy, rate_hz=rate, check_excitation=False)
    filtered = least_squares(motion_from_log(log, prefilter="elliptic"), rate_hz=rate)
    AtA, Aty = normal_equations(m_true)
    theta_hat = np.linalg.solve(AtA, Aty)

    A_true, y = stacked_regressor(m_true)
    A_noisy, _ = stacked_regressor(m_noisy)
    W = A_noisy - A_true
    predicted_empirical = noise_bias_prediction(AtA, W.T @ W, theta_hat)

    # Sensor-model replicas: the scenario's noise and quantisation on the true poses, open loop.
    rng = np.random.default_rng(scn.seed + 1000)
    sigma = np.zeros((10, 10))
    sen = scn.sensor
    from workbench.identification import _qexp, _qmul

    for _ in range(replicas):
        p = res.signals["position"] + rng.normal(0.0, sen.position_noise_m, res.signals["position"].shape)
        if sen.position_quantum_m > 0:
            p = sen.position_quantum_m * np.floor(p / sen.position_quantum_m + 0.5)
        rot = rng.normal(0.0, sen.attitude_noise_rad, (p.shape[0], 3))
        if sen.attitude_quantum_rad > 0:
            # quantisation of the measured rotation vector, modelled as independent uniform error
            rot = rot + rng.uniform(-0.5, 0.5, rot.shape) * sen.attitude_quantum_rad
        q = _qmul(res.signals["attitude"], _qexp(rot))
        sig = dict(res.signals)
        sig["position_measured"], sig["attitude_measured"] = p, q
        A_rep, _ = stacked_regressor(motion_from_log(log_from_signals(sig), prefilter="none"))
        Wr = A_rep - A_true
        sigma += Wr.T @ Wr / replicas
    predicted_model = noise_bias_prediction(AtA, sigma, theta_hat)
    scale = float(np.linalg.norm(AtA @ theta_hat))
    cross = {
        "W^T y": float(np.linalg.norm(W.T @ y) / scale),
        "A^T W theta": float(np.linalg.norm((A_true.T @ W + W.T @ A_true) @ theta_hat) / scale),
        "W^T W theta": float(np.linalg.norm(W.T @ W @ theta_hat) / scale),
    }
    return NoiseBiasStudy(
        scn.flotor, unfiltered, filtered, theta_hat, predicted_model, predicted_empirical, cross
    )


# -- the whole study and its report ---------------------------------------------------------------------


def _fmt_matrix(J: np.ndarray) -> list[str]:
    return [" ".join(f"{x:8.3f}" for x in row) for row in J / G_M2]


def _fmt_vec(c: np.ndarray) -> str:
    return " ".join(f"{x:7.3f}" for x in np.asarray(c) / CM)


def _config_table(s: ConfigurationStudy, base: ConfigurationStudy | None) -> list[str]:
    lines = [f"### {s.name}" + (f" (thesis Table {s.thesis.table})" if s.thesis is not None else ""), ""]
    lines.append(
        f"Excitation: force {s.amplitude_force_N:.3g} N, torque {s.amplitude_torque_Nm:.3g} N m; peak motion "
        f"{s.peak_position_m * 1e3:.2f} mm, {s.peak_angle_rad * 1e3:.2f} mrad. Condition number of A^T A: "
        f"{s.ls.condition_number:.3g} (SI), {s.ls.condition_number_scaled:.3g} (scaled)."
    )
    lines.append("")
    lines.append("```")
    lines.append(f"{'':28s}{'mass kg':>9s}   {'com cm':^23s}   inertia about o_F, g m^2")
    rows: list[tuple[str, float, np.ndarray, np.ndarray]] = [
        ("true (simulated)", s.truth.mass, s.truth.com, s.truth.inertia),
        ("estimated LS", s.ls.mass, s.ls.com, s.ls.inertia),
        ("estimated RLS", s.rls.mass, s.rls.com, s.rls.inertia),
        ("estimated consistent", s.consistent.mass, s.consistent.com, s.consistent.inertia),
    ]
    if base is not None:
        rows.append(
            (
                "estimated change (LS)",
                s.ls.mass - base.ls.mass,
                s.ls.com - base.ls.com,
                s.ls.inertia - base.ls.inertia,
            )
        )
        rows.append(
            (
                "true change",
                s.truth.mass - base.truth.mass,
                s.truth.com - base.truth.com,
                s.truth.inertia - base.truth.inertia,
            )
        )
    th = s.thesis
    if th is not None:
        rows.append(("thesis estimated values", th.mass_estimated, th.com_estimated, th.inertia_estimated))
        if th.calculated_kind != "none":
            rows.append(
                (
                    f"thesis calculated ({th.calculated_kind})",
                    th.mass_calculated,
                    th.com_calculated,
                    th.inertia_calculated,
                )
            )
    for label, m, c, J in rows:
        Jl = _fmt_matrix(np.asarray(J))
        lines.append(f"{label:28s}{m:9.4f}   {_fmt_vec(c)}   {Jl[0]}")
        lines.append(f"{'':28s}{'':9s}   {'':23s}   {Jl[1]}")
        lines.append(f"{'':28s}{'':9s}   {'':23s}   {Jl[2]}")
    lines.append("```")
    e = errors(s.ls, s.truth)
    d = rls_vs_ls(s.rls, s.ls)
    lines.append("")
    lines.append(
        f"LS against the truth: mass {100 * e['mass_rel']:.3f} %, centre of mass {e['com_m'] * 1e3:.3f} mm, "
        f"worst inertia entry at {100 * e['inertia_worst_fraction_of_bound']:.0f} % of its bound "
        f"(5 % + 0.02 g m^2). RLS against LS: mass {100 * d['mass']:.3f} %, "
        f"inertia {100 * d['inertia']:.3f} %, "
        f"first moment {100 * d['first_moment']:.3f} %. Unconstrained LS physically consistent: "
        f"{s.consistent.unconstrained_consistent}."
    )
    lines.append("")
    return lines


def _write_model(path: Path, s: ConfigurationStudy) -> None:
    best = s.ls if s.ls.physically_consistent else s.consistent
    params = best.params(name=f"{s.name} (identified, {best.method})")
    path.write_text(
        f"# Identified from a simulated 14 s identification log ({best.method}); true plant: {s.name}.\n"
        f"# Written by workbench.chapter2; not a source file.\n" + params.to_toml()
    )


def run_study(
    out_dir: str | Path,
    scenario_path: str | Path = DEFAULT_SCENARIO,
    configurations_dir: str | Path = DEFAULT_CONFIGURATIONS,
    names: Sequence[str] = CONFIGURATION_ORDER,
) -> dict[str, Any]:
    """Run the Chapter 2 reproduction and write the identified models and a summary under ``out_dir``.

    Writes ``<name>.toml`` (identified model per configuration), ``<name>.csv`` (the identification
    log, in the documented format), ``summary.md`` (tables like Tables 2.2–2.8) and ``summary.json``.
    Returns the JSON summary.
    """
    from workbench.composite_body import load_configuration
    from workbench.model_files import read_toml
    from workbench.simulate import load_scenario

    ctrl = read_toml(scenario_path).get("controller", {})
    if ctrl != {"type": "pid"}:
        raise ValueError(
            f'{scenario_path}: [controller] must be exactly type = "pid" (the study rebuilds the default PID '
            f"for each configuration's plant), got {ctrl!r}"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scn = load_scenario(scenario_path)
    studies: list[ConfigurationStudy] = []
    for name in names:
        cfg = load_configuration(Path(configurations_dir) / f"{name}.toml")
        s = run_configuration(scn, cfg.total, name, cfg.thesis)
        studies.append(s)
        _write_model(out / f"{name}.toml", s)
        if s.log is not None:
            write_log(out / f"{name}.csv", s.log)
    bias = noise_bias_study(design_excitation(with_plant(scn, studies[0].truth, names[0])))

    summary: dict[str, Any] = {
        "scenario": str(scenario_path),
        "sensor": {
            "position_noise_m": scn.sensor.position_noise_m,
            "attitude_noise_rad": scn.sensor.attitude_noise_rad,
            "position_quantum_m": scn.sensor.position_quantum_m,
            "attitude_quantum_rad": scn.sensor.attitude_quantum_rad,
            "ad_skew": scn.sensor.ad_skew,
        },
        "acceptance": ACCEPTANCE,
        "configurations": {},
    }
    lines = [
        "# Chapter 2 reproduction: inertial parameter identification in simulation",
        "",
        f"Scenario `{scenario_path}`: {scn.duration_s:g} s at {scn.rate_hz:g} Hz, PID hover with a "
        f"filtered PRBS wrench; sensor noise {scn.sensor.position_noise_m * 1e6:.2f} um and "
        f"{scn.sensor.attitude_noise_rad * 1e6:.2f} urad (white, per axis), quantisation "
        f"{scn.sensor.position_quantum_m:.3g} m and {scn.sensor.attitude_quantum_rad:.3g} rad, A/D skew "
        f"{'on' if scn.sensor.ad_skew else 'off'}. Units below: kg, cm, g m^2 (as the thesis).",
        "",
    ]
    base = studies[0]
    for s in studies:
        lines += _config_table(s, None if s is base else base)
        summary["configurations"][s.name] = {
            "truth": {"mass": s.truth.mass, "com": s.truth.com.tolist(), "inertia": s.truth.inertia.tolist()},
            "ls": s.ls.to_dict(),
            "rls": s.rls.to_dict(),
            "consistent": s.consistent.to_dict(),
            "errors_ls": errors(s.ls, s.truth),
            "errors_rls": errors(s.rls, s.truth),
            "rls_vs_ls": rls_vs_ls(s.rls, s.ls),
            "peak_position_m": s.peak_position_m,
            "peak_angle_rad": s.peak_angle_rad,
            "excitation": {"force_N": s.amplitude_force_N, "torque_Nm": s.amplitude_torque_Nm},
        }
    lines += _bias_section(bias)
    summary["noise_bias"] = _bias_dict(bias)
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _ratios(theta: np.ndarray, truth: FlotorParams) -> tuple[float, float]:
    J = np.array(
        [[theta[4], theta[5], theta[6]], [theta[5], theta[7], theta[8]], [theta[6], theta[8], theta[9]]]
    )
    return float(theta[0] / truth.mass), float(np.trace(J) / np.trace(truth.inertia))


def _bias_dict(b: NoiseBiasStudy) -> dict[str, Any]:
    out: dict[str, Any] = {
        "target_table_2_8": {"mass_ratio": TARGET_MASS_RATIO, "trace_ratio": TARGET_TRACE_RATIO},
        "measured_unfiltered": dict(
            zip(("mass_ratio", "trace_ratio"), _ratios(b.unfiltered.theta, b.truth), strict=True)
        ),
        "measured_filtered": dict(
            zip(("mass_ratio", "trace_ratio"), _ratios(b.filtered.theta, b.truth), strict=True)
        ),
        "predicted_2_21_sensor_model": dict(
            zip(("mass_ratio", "trace_ratio"), _ratios(b.predicted_model, b.truth), strict=True)
        ),
        "predicted_2_21_empirical_sigma": dict(
            zip(("mass_ratio", "trace_ratio"), _ratios(b.predicted_empirical, b.truth), strict=True)
        ),
        "unfiltered_diagonal_ratio": (np.diag(b.unfiltered.inertia) / np.diag(b.truth.inertia)).tolist(),
        "table_2_8_diagonal_ratio": (
            np.diag(TABLE_2_8["inertia"]) / np.diag(TABLE_2_8["inertia_filtered"])
        ).tolist(),
        "unfiltered_com_m": b.unfiltered.com.tolist(),
        "cross_terms_relative": b.cross_terms,
    }
    return out


def _bias_section(b: NoiseBiasStudy) -> list[str]:
    d = _bias_dict(b)
    u = b.unfiltered
    lines = [
        "## Noise bias without filtering (Section 2.7, Table 2.8)",
        "",
        "```",
        f"{'':34s}{'mass kg':>9s}   {'com cm':^23s}   inertia about o_F, g m^2",
    ]
    for label, m, c, J in (
        ("true (simulated)", b.truth.mass, b.truth.com, b.truth.inertia),
        ("unfiltered LS (simulated)", u.mass, u.com, u.inertia),
        ("thesis Table 2.8 (unfiltered)", TABLE_2_8["mass"], TABLE_2_8["com"], TABLE_2_8["inertia"]),
        (
            "thesis Table 2.2 (filtered)",
            TABLE_2_8["mass_filtered"],
            np.array([-0.04, 0.03, -0.11]) * CM,
            TABLE_2_8["inertia_filtered"],
        ),
    ):
        Jl = _fmt_matrix(np.asarray(J))
        lines.append(f"{label:34s}{m:9.4f}   {_fmt_vec(c)}   {Jl[0]}")
        lines.append(f"{'':34s}{'':9s}   {'':23s}   {Jl[1]}")
        lines.append(f"{'':34s}{'':9s}   {'':23s}   {Jl[2]}")
    lines.append("```")
    lines.append("")
    lines.append("| shrinkage (estimate / truth) | mass | trace of inertia |")
    lines.append("|---|---|---|")
    for key, label in (
        ("target_table_2_8", "thesis, Table 2.8 / Table 2.2"),
        ("measured_unfiltered", "measured, unfiltered poses"),
        ("predicted_2_21_sensor_model", "predicted by (2.21), Sigma from the sensor model"),
        ("predicted_2_21_empirical_sigma", "predicted by (2.21), Sigma = W^T W of this run"),
        ("measured_filtered", "measured, filtered poses (elliptic 42.5 Hz)"),
    ):
        lines.append(f"| {label} | {d[key]['mass_ratio']:.3f} | {d[key]['trace_ratio']:.3f} |")
    lines.append("")
    ct = d["cross_terms_relative"]
    lines.append(
        "Terms that (2.21) neglects, relative to |A^T A theta|: "
        + ", ".join(f"{k} {v:.3g}" for k, v in ct.items())
        + ". Diagonal inertia ratios measured "
        + ", ".join(f"{x:.3f}" for x in d["unfiltered_diagonal_ratio"])
        + "; Table 2.8 / 2.2: "
        + ", ".join(f"{x:.3f}" for x in d["table_2_8_diagonal_ratio"])
        + " (a single attitude-noise level cannot reproduce the thesis's stronger shrinkage of J33)."
    )
    lines.append("")
    return lines
