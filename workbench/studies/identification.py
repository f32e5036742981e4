"""Reproducing thesis Chapter 2 in simulation: identification of the flotor and the added-part configurations.

For each configuration of ``models/configurations/`` (Tables 2.2–2.7) the identification experiment of
``models/scenarios/identification_flotor.toml`` (500 Hz, 14 s, PID hover, the calibrated "thesis noise"
sensor with the multiplexed A/D skew) is simulated with the configuration's composite body as the true
plant, and the log is identified by least squares (LS), recursive least squares (RLS, forgetting factor
0.9999) and physically consistent least squares, always with the thesis's prefilters (8th-order elliptic
at 42.5 Hz forwards and backwards for LS, causal 5th-order Butterworth at 42.5 Hz for RLS).

The experiment (what the rig could run; everything here is stated in the report section):

1. **Excitation spectrum.** A pseudo-random binary wrench band-passed to ``EXCITATION_BAND_HZ`` (25–42 Hz)
   instead of low-passed at 15 Hz. The thesis chose its prefilter cutoff, 42.5 Hz, "from the data", where
   the signal meets the noise (Figs 2.8, 2.9), so its signal reached about 42 Hz. Above the closed loop's
   bandwidth (about 10 Hz) the body moves like a free mass: a given acceleration needs ``omega^2`` times
   less displacement, and the PID's reaction, which acts at the flotor origin and so turns a body whose
   centre of mass is centimetres away, is small. Within 1 mm and 1 mrad (2.4.1) the accelerations are
   then ten to a hundred times those of a 15 Hz low-pass, and the bias (2.21) and scatter caused by the
   differentiated position noise shrink accordingly.
2. **Amplitudes per axis.** The closed loop is linear at these amplitudes, so its response to each of the
   six channels is measured once (short trial runs with an impulse on one channel, less a run without,
   :func:`closed_loop_responses`), the response to any excitation follows by convolution, and the six
   channel levels are chosen by :func:`workbench.simulation.excitation.design_amplitudes` to maximise their
   log-volume with the peak displacement, the peak angle and the peak coil current (chosen layout of
   ``models/actuation.toml``, 3 A) each within its limit, less the motion and current the sensor noise
   causes by itself.
3. **Two passes.** A short pilot run (``PILOT_DURATION_S``, force at the origin) gives a first estimate of
   the centre of mass; the 14 s identification run then applies the excitation force at that point
   (``Excitation.force_point_m``), so forces translate the body instead of turning it.
4. **Acquisition timing.** The A/D converter reads the six pose coordinates one after another, the last
   0.5 ms after the first (2.4.2). With 25–42 Hz motion that is a phase error of up to 0.13 rad, which
   biases the centre of mass by millimetres on the heavy configurations, so the identification resamples
   each coordinate at the sample instant from the known conversion timing (``sample_age_s`` of
   :func:`workbench.identification.motion_from_log`); the estimators themselves are unchanged. The result
   without this correction is reported beside it.

The PID of each configuration uses the true plant for its gravity feedforward, which starts the run in
equilibrium; on the rig the integrators reach the same equilibrium before logging begins.

The noise-bias effect of Section 2.7 (Table 2.8, in ``models/reference/table_2_8.toml``) is reproduced by
identifying the flotor alone from unfiltered poses under the thesis-like excitation the noise level was
calibrated with (the scenario's low-pass PRBS scaled to 1 mm / 1 mrad, :func:`design_thesis_excitation`):
the measured shrinkage is compared with Table 2.8 and with the prediction (2.21),
``E[theta'] = (A^T A + Sigma)^-1 A^T A theta``, where ``Sigma`` is the covariance of the regressor error,
computed from the sensor model alone (noise replicas on the true poses, the errors-in-variables assumption
of (2.21)) and from the run itself (noisy minus true regressor).

"The thesis's noise level" is not given in the thesis; it is defined as the white sensor noise (position,
m; attitude, rad) for which identification on unfiltered poses reproduces Table 2.8's shrinkage of the mass
(0.604 -> 0.360 kg) and of the trace of the inertia (2.638 -> 1.593 g m^2) under that thesis-like
excitation (:func:`calibrate_noise`; the calibrated values are in the scenario file).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.signal as sig

from workbench.core.model_files import (
    ModelFileError,
    get_matrix,
    get_str,
    get_vector,
    read_toml,
    require_keys,
)
from workbench.core.model_files import get_float as _get_float
from workbench.core.resources import models_dir
from workbench.core.units import CM, G_M2
from workbench.identification.identification import (
    DEFAULT_CUTOFF_HZ,
    FORGETTING_FACTOR,
    TORQUE_LENGTH_M,
    IdentificationResult,
    _qexp,
    _qlog,
    _qmul,
    consistent_least_squares,
    least_squares,
    motion_from_log,
    noise_bias_prediction,
    normal_equations,
    recursive_least_squares,
    stacked_regressor,
)
from workbench.identification.log_format import (
    IdentificationLog,
    log_from_arrays,
    log_from_signals,
    write_log,
)
from workbench.model.rigid_body import FlotorParams, load_flotor
from workbench.model.sensor import SKEW_OFFSETS_S
from workbench.simulation.excitation import ShapedExcitation, design_amplitudes, prbs_channels
from workbench.simulation.simulate import Excitation

__all__ = [
    "ACCEPTANCE",
    "EXCITATION_BAND_HZ",
    "MOTION_LIMITS",
    "PILOT_DURATION_S",
    "ClosedLoopResponses",
    "ConfigurationStudy",
    "NoiseBiasStudy",
    "ReferenceEstimate",
    "calibrate_noise",
    "channel_responses",
    "closed_loop_responses",
    "design_excitation",
    "design_thesis_excitation",
    "errors",
    "load_table_2_8",
    "noise_bias_study",
    "peak_motion",
    "rls_repeatability",
    "rls_vs_ls",
    "run_configuration",
    "run_study",
    "shrinkage",
    "with_plant",
]

_LOG = logging.getLogger(__name__)
MODELS = models_dir()
DEFAULT_SCENARIO = MODELS / "scenarios" / "identification_flotor.toml"
DEFAULT_CONFIGURATIONS = MODELS / "configurations"
DEFAULT_FLOTOR = MODELS / "flotor.toml"
DEFAULT_ACTUATION = MODELS / "actuation.toml"
DEFAULT_TABLE_2_8 = MODELS / "reference" / "table_2_8.toml"
CONFIGURATION_ORDER = (
    "flotor_alone",
    "washer",
    "washer_steel_block",
    "washer_plate_56deg",
    "washer_plate_146deg",
    "washer_jr3",
)

#: Acceptance of issue #3: mass (relative), centre of mass (m, Euclidean), inertia entries (relative to the
#: entry's magnitude plus an absolute floor, kg m^2), RLS against LS (relative, see :func:`rls_vs_ls`).
ACCEPTANCE = {
    "mass_rel": 0.01,
    "com_m": 1e-3,
    "inertia_rel": 0.05,
    "inertia_abs": 0.02 * G_M2,
    "rls_rel": 0.01,
}
#: Limits of the experiment (2.4.1): peak displacement (m) and angle (rad).
MOTION_LIMITS = (1.0e-3, 1.0e-3)
#: Band of the identification excitation, Hz: above the closed loop's bandwidth, below the prefilter cutoff.
EXCITATION_BAND_HZ = (25.0, 42.0)
#: Length of the pilot run that gives the centre of mass at which the excitation force then acts, s.
PILOT_DURATION_S = 4.0
#: Length of the impulse responses of the closed loop, s (its slowest mode, the integrators' ki/kp = 5/s,
#: has decayed to 5e-4 by then).
IMPULSE_RESPONSE_S = 1.5
#: Start of the window in which peak motion is measured, s: the first control update of a run with a
#: computation delay applies no wrench, and the body's 2 ms fall and its recovery are not excitation.
PEAK_SKIP_S = 1.0
#: Independent sensor-noise seeds of the RLS repeatability runs (default; the quick study uses two).
RLS_REPEAT_RUNS = 5
#: Extra sensor-noise seeds of each configuration's identification run (default study only).
SEED_SPREAD_RUNS = 3
#: Length of the noise-only trial run in the quick study, s (its peaks set the design's margins).
QUICK_NOISE_S = 4.0
#: Configuration of the study of what each step of the design contributes (the hardest one).
ABLATION_CONFIGURATION = "washer_steel_block"


# -- reference figures ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReferenceEstimate:
    """A published estimate: mass (kg), centre of mass (m, body frame), inertia about the origin (kg m^2)."""

    table: str
    source: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray


def load_table_2_8(path: str | Path = DEFAULT_TABLE_2_8) -> ReferenceEstimate:
    """Read Table 2.8 (unfiltered identification of the flotor) from ``models/reference/table_2_8.toml``.

    Raises
    ------
    ModelFileError
        Naming the file, the table and the field, for a missing, unknown or malformed entry.
    """
    doc = read_toml(path)
    require_keys(doc, path=path, name="", required=("table_2_8",))
    t = doc["table_2_8"]
    name = "table_2_8"
    require_keys(t, path=path, name=name, required=("table", "source", "mass_kg", "com_cm", "inertia_g_m2"))
    J = get_matrix(t, "inertia_g_m2", 3, 3, path=path, name=name) * G_M2
    if not np.allclose(J, J.T, rtol=0, atol=1e-15):
        raise ModelFileError(
            f"{path}: [{name}] inertia_g_m2: expected a symmetric 3x3 matrix, got {J / G_M2}"
        )
    return ReferenceEstimate(
        table=get_str(t, "table", path=path, name=name),
        source=get_str(t, "source", path=path, name=name),
        mass=_get_float(t, "mass_kg", path=path, name=name, positive=True),
        com=get_vector(t, "com_cm", 3, path=path, name=name) * CM,
        inertia=J,
    )


def shrinkage_targets(table_2_8: ReferenceEstimate, filtered: FlotorParams) -> tuple[float, float]:
    """Table 2.8 against Table 2.2: the mass ratio and the inertia-trace ratio of the unfiltered estimate."""
    return table_2_8.mass / filtered.mass, float(np.trace(table_2_8.inertia) / np.trace(filtered.inertia))


# -- simulation helpers -----------------------------------------------------------------------------------


#: Built closed loops kept for reuse (the excitation, the duration and the seeds are inputs of a built loop).
_LOOP_CACHE_SIZE = 6
_loops: dict[tuple[Any, ...], Any] = {}


def _loop_key(scn: Any) -> tuple[Any, ...]:
    """What :func:`workbench.simulation.simulate.build_step` bakes into the loop; runs with equal keys share it."""
    return (
        scn.flotor.theta.tobytes(),
        id(scn.controller),
        scn.sensor,
        scn.rate_hz,
        scn.substeps,
        scn.computation_delay,
        scn.gravity_m_s2,
        None if scn.contact is None else np.asarray(scn.contact.params).tobytes(),
    )


def _simulate(scn: Any) -> Any:
    """Simulate ``scn``, reusing an already built loop when only inputs (excitation, length, seeds) differ.

    Building the loop and its accumulated maps costs several times a 14 s run; the study makes dozens of
    runs of each configuration's loop. The cached :class:`~workbench.simulation.simulate.Simulator` keeps the
    controller object alive, so its ``id`` in the key cannot be reused.
    """
    from workbench.simulation.simulate import Simulator

    key = _loop_key(scn)
    sim = _loops.pop(key, None)
    if sim is None:
        sim = Simulator(scn)
        while len(_loops) >= _LOOP_CACHE_SIZE:
            _loops.pop(next(iter(_loops)))
    _loops[key] = sim  # most recently used last
    return sim.with_inputs(scn).run(progress=False)


_pid_cache: dict[tuple[bytes, float], Any] = {}


def peak_motion(signals: dict[str, np.ndarray], skip_s: float = PEAK_SKIP_S) -> tuple[float, float]:
    """Peak true displacement (m, largest axis) and rotation angle (rad, largest axis) after ``skip_s``."""
    k0 = int(np.searchsorted(np.asarray(signals["t"]), skip_s))
    p = np.asarray(signals["position"])[k0:]
    q = np.asarray(signals["attitude"])[k0:]
    return float(np.abs(p).max()), float(np.abs(_qlog(q)).max())


def _peak_currents(signals: dict[str, np.ndarray], actuation: Any, skip_s: float = PEAK_SKIP_S) -> np.ndarray:
    """Peak coil currents (A, per coil) of the applied wrench after ``skip_s``."""
    k0 = int(np.searchsorted(np.asarray(signals["t"]), skip_s))
    return np.asarray(np.abs(np.asarray(signals["wrench_applied"])[k0:] @ actuation.inverse.T).max(axis=0))


def with_plant(scn: Any, truth: FlotorParams, name: str) -> Any:
    """The scenario with ``truth`` as the plant and a PID (default gains) whose gravity feedforward uses it.

    Keeping the feedforward model equal to the plant starts every configuration in equilibrium; with the
    flotor-alone model, the added parts' weight and gravity torque would first sag the body by millimetres
    and tens of milliradians until the integrators caught up (on the rig, before logging starts).
    """
    from workbench.simulation.pid import PIDGains, pid_controller

    key = (truth.theta.tobytes(), float(scn.rate_hz))
    if key not in _pid_cache:  # one controller object per plant, so that its built loop is reused
        if len(_pid_cache) >= _LOOP_CACHE_SIZE:
            _pid_cache.clear()
        _pid_cache[key] = pid_controller(PIDGains(), truth, scn.rate_hz)
    return dataclasses.replace(scn, name=f"identification_{name}", flotor=truth, controller=_pid_cache[key])


def _true_log(signals: dict[str, np.ndarray], source: str) -> IdentificationLog:
    """The log a perfect sensor would give: true poses at t_k with the applied wrench."""
    p, q, w = signals["position"], signals["attitude"], signals["wrench_applied"]
    cols: dict[str, Any] = {"t": signals["t"]}
    cols.update({c: p[:, j] for j, c in enumerate("xyz")})
    cols.update({c: q[:, j] for j, c in enumerate(("qw", "qx", "qy", "qz"))})
    cols.update({c: w[:, j] for j, c in enumerate(("fx", "fy", "fz", "tx", "ty", "tz"))})
    return log_from_arrays(cols, source=source)


def _sample_age(scn: Any) -> tuple[float, ...] | None:
    """The sensor's acquisition timing, for the identification's resampling (None without A/D skew)."""
    return tuple(SKEW_OFFSETS_S) if scn.sensor.ad_skew else None


# -- the thesis-like excitation (noise calibration, Table 2.8) --------------------------------------------


def design_thesis_excitation(scn: Any, limits: tuple[float, float] = MOTION_LIMITS) -> Any:
    """Scale the scenario's low-pass PRBS so that the peak motion stays within ``limits`` (m, rad).

    A force-only trial sets the force level for a peak displacement of ``limits[0]``, a torque-only trial
    the torque level for a peak angle of ``limits[1]``; then both are scaled by a common factor so that the
    combined motion also stays within both limits (forces also turn a body whose centre of mass is off the
    origin). This is the excitation the noise level was calibrated with, and that of the first pass.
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


def shrinkage(result: IdentificationResult, truth: FlotorParams) -> tuple[float, float]:
    """Mass ratio and inertia-trace ratio of an estimate to the truth."""
    return result.mass / truth.mass, float(np.trace(result.inertia) / np.trace(truth.inertia))


def calibrate_noise(
    scn: Any,
    target_mass_ratio: float | None = None,
    target_trace_ratio: float | None = None,
    iterations: int = 6,
) -> tuple[Any, list[dict[str, float]]]:
    """Find the white sensor noise that reproduces Table 2.8's shrinkage on unfiltered poses.

    The bias (2.21) of a single parameter behaves like ``ratio = S / (S + c sigma^2)``, so each step
    rescales ``sigma`` by ``sqrt((1/target - 1) / (1/measured - 1))``: the position noise from the mass
    ratio, the attitude noise from the inertia-trace ratio. The targets default to Table 2.8 against
    Table 2.2. Returns the calibrated scenario and the iteration history.
    """
    if target_mass_ratio is None or target_trace_ratio is None:
        tm, tt = shrinkage_targets(load_table_2_8(), load_flotor(DEFAULT_FLOTOR))
        target_mass_ratio = tm if target_mass_ratio is None else target_mass_ratio
        target_trace_ratio = tt if target_trace_ratio is None else target_trace_ratio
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


# -- the closed loop's responses and the excitation design -------------------------------------------------


@dataclass(frozen=True)
class _ImpulseExcitation(Excitation):
    """One sample of ``magnitude`` (N or N m) on wrench channel ``channel`` at update ``at_sample``."""

    channel: int = 0
    at_sample: int = 0
    magnitude: float = 0.0

    def samples(self, n: int, rate_hz: float) -> np.ndarray:
        """The impulse, shape ``(n, 6)``."""
        w = np.zeros((n, 6))
        w[self.at_sample, self.channel] = self.magnitude
        return w


@dataclass(frozen=True)
class ClosedLoopResponses:
    """The closed loop's impulse responses, hover wrench and noise-driven motion, from trial runs.

    Attributes
    ----------
    impulse : ndarray, shape (L, 6, 12)
        Response to a one-sample unit wrench (1 N, 1 N m) on each channel (about the origin): true
        position (m, 3), rotation vector (rad, 3) and applied wrench (N, N m, 6; includes the impulse).
    hover_wrench : ndarray, shape (6,)
        Applied wrench at rest (the weight and its torque), N and N m.
    noise_peaks : ndarray, shape (12,)
        Peaks caused by the sensor noise alone, without excitation: position (m, 3), angle (rad, 3) and coil
        currents about their hover values (A, 6).
    """

    impulse: np.ndarray
    hover_wrench: np.ndarray
    noise_peaks: np.ndarray


def _outputs(signals: dict[str, np.ndarray]) -> np.ndarray:
    return np.hstack([signals["position"], _qlog(signals["attitude"]), signals["wrench_applied"]])


def closed_loop_responses(
    scn: Any, actuation: Any, response_s: float = IMPULSE_RESPONSE_S, noise_s: float | None = None
) -> ClosedLoopResponses:
    """Measure the closed loop's responses by trial runs of the scenario.

    Impulse responses: one run per channel with a single impulse, minus a run without, all with the same
    sensor-noise sequence, so that the noise-driven motion cancels (the loop is linear at these amplitudes;
    the scenario must have no quantisation). Noise-driven peaks: a run with the scenario's noise and no
    excitation, ``noise_s`` long (default the scenario's duration). The same built loop serves every run.
    """
    if scn.sensor.position_quantum_m > 0 or scn.sensor.attitude_quantum_rad > 0:
        raise ValueError(
            f"scenario {scn.name}: closed_loop_responses needs a linear loop; the sensor quantises "
            f"(position_quantum_m {scn.sensor.position_quantum_m}, attitude_quantum_rad "
            f"{scn.sensor.attitude_quantum_rad})"
        )
    rate = scn.rate_hz
    k0 = 50
    n_lag = round(response_s * rate)
    trial = dataclasses.replace(scn, duration_s=(k0 + n_lag) / rate)

    def run(channel: int, magnitude: float) -> np.ndarray:
        exc = _ImpulseExcitation(0.0, 0.0, 1.0, channel=channel, at_sample=k0, magnitude=magnitude)
        return _outputs(_simulate(dataclasses.replace(trial, excitation=exc)).signals)[k0 : k0 + n_lag]

    base = run(0, 0.0)
    H = np.zeros((n_lag, 6, 12))
    for j in range(6):
        unit = 1.0 if j < 3 else 0.01  # small enough to stay linear, large against rounding
        H[:, j, :] = (run(j, unit) - base) / unit
    noisy = dataclasses.replace(
        scn, excitation=None, duration_s=scn.duration_s if noise_s is None else noise_s
    )
    sg = _simulate(noisy).signals
    k1 = int(np.searchsorted(sg["t"], PEAK_SKIP_S))
    out = _outputs(sg)[k1:]
    hover = np.median(out[:, 6:], axis=0)  # the weight and its torque (the noise-driven part is zero-mean)
    currents = (out[:, 6:] - hover) @ actuation.inverse.T
    peaks = np.concatenate([np.abs(out[:, :6]).max(axis=0), np.abs(currents).max(axis=0)])
    return ClosedLoopResponses(H, hover, peaks)


def channel_responses(
    responses: ClosedLoopResponses, channels: np.ndarray, force_point_m: Any, actuation: Any
) -> np.ndarray:
    """Responses to each excitation channel at unit level, by convolution with the impulse responses.

    Parameters
    ----------
    responses : ClosedLoopResponses
    channels : ndarray, shape (T, 6)
        Unit-level channel sequences (:func:`workbench.simulation.excitation.prbs_channels`).
    force_point_m : array-like, shape (3,)
        Where the force channels act (body frame, m): they then carry the moment ``r x f`` as well.
    actuation : ActuationModel
        Maps the applied wrench to coil currents.

    Returns
    -------
    ndarray, shape (T, 6, 12)
        Position (m, 3), angle (rad, 3) and coil current deviations (A, 6) per channel.
    """
    T = channels.shape[0]
    r = np.asarray(force_point_m, dtype=float)
    H = responses.impulse
    Hc = np.concatenate([H[:, :, :6], H[:, :, 6:] @ actuation.inverse.T], axis=2)
    R = np.zeros((T, 6, 12))
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1.0
        if j < 3:
            e[3:] = np.cross(r, e[:3])
        h = np.einsum("tki,k->ti", Hc, e)
        R[:, j, :] = sig.fftconvolve(channels[:, j : j + 1], h, axes=0)[:T]
    return R


def design_excitation(
    scn: Any,
    responses: ClosedLoopResponses,
    actuation: Any,
    force_point_m: Any = (0.0, 0.0, 0.0),
    band_hz: tuple[float, float] = EXCITATION_BAND_HZ,
    limits: tuple[float, float] = MOTION_LIMITS,
) -> ShapedExcitation:
    """The band-passed PRBS with six channel levels designed for this closed loop (module docstring, 2.).

    Each peak displacement (``limits[0]``, m), angle (``limits[1]``, rad) and coil current (the actuation's
    limit, A) is kept within its limit less what the sensor noise causes by itself. The sign sequences come
    from the seed of the scenario's ``[excitation]``; the force acts at ``force_point_m``.
    """
    if scn.excitation is None:
        raise ValueError(f"scenario {scn.name}: no [excitation] (its seed seeds the design)")
    low, high = band_hz
    rng = np.random.default_rng(scn.excitation.seed)
    channels = prbs_channels(rng, scn.n_steps, scn.rate_hz, high, low)
    R = channel_responses(responses, channels, force_point_m, actuation)
    lim = np.concatenate([[limits[0]] * 3, [limits[1]] * 3, actuation.current_limits])
    room = lim - responses.noise_peaks
    if np.any(room <= 0):
        raise ValueError(
            f"scenario {scn.name}: the sensor noise alone moves the body or drives the coils beyond the "
            f"limits (noise peaks {responses.noise_peaks.tolist()}, limits {lim.tolist()})"
        )
    hover_currents = actuation.currents(responses.hover_wrench)
    offsets = np.concatenate([np.zeros(6), hover_currents])
    levels = design_amplitudes(R, room, offsets)
    r = np.asarray(force_point_m, dtype=float)
    base = ShapedExcitation(
        1.0, 1.0, high, scn.excitation.seed, (float(r[0]), float(r[1]), float(r[2])), low_hz=low
    )
    return ShapedExcitation.with_amplitudes(base, levels)


# -- one configuration ------------------------------------------------------------------------------------


def rls_vs_ls(rls: IdentificationResult, ls: IdentificationResult) -> dict[str, float]:
    """Relative differences of RLS from LS: mass ``|dm|/m``, inertia ``|dJ|_F / |J|_F`` and first moment
    ``|d(m c)| / (m L)`` with ``L`` the identification's reference length (0.05 m); ``max`` of the three."""
    d = rls.theta - ls.theta
    out = {
        "mass": float(abs(d[0]) / ls.mass),
        "inertia": float(np.linalg.norm(rls.inertia - ls.inertia) / np.linalg.norm(ls.inertia)),
        "first_moment": float(np.linalg.norm(d[1:4]) / (ls.mass * TORQUE_LENGTH_M)),
    }
    out["max"] = max(out.values())
    return out


def errors(result: IdentificationResult, truth: FlotorParams) -> dict[str, Any]:
    """Errors of an estimate against the truth, and whether each meets :data:`ACCEPTANCE`."""
    dJ = result.inertia - truth.inertia
    bound = ACCEPTANCE["inertia_rel"] * np.abs(truth.inertia) + ACCEPTANCE["inertia_abs"]
    mass_rel = abs(result.mass - truth.mass) / truth.mass
    com_err = float(np.linalg.norm(result.com - truth.com))
    return {
        "mass_rel": float(mass_rel),
        "com_m": com_err,
        "inertia_abs_error": dJ.tolist(),
        "inertia_worst_fraction_of_bound": float(np.max(np.abs(dJ) / bound)),
        "mass_ok": bool(mass_rel <= ACCEPTANCE["mass_rel"]),
        "com_ok": bool(com_err <= ACCEPTANCE["com_m"]),
        "inertia_ok": bool(np.all(np.abs(dJ) <= bound)),
    }


def meets_acceptance(study: ConfigurationStudy, at_pilot: bool = False) -> bool:
    """Whether LS meets every criterion of :data:`ACCEPTANCE` and RLS is within 1 % of LS; with the
    equations about the origin (the thesis), or about the pilot's centre of mass (``at_pilot``)."""
    ls, rls = (study.ls_at_pilot, study.rls_at_pilot) if at_pilot else (study.ls, study.rls)
    e = errors(ls, study.truth)
    return bool(
        e["mass_ok"]
        and e["com_ok"]
        and e["inertia_ok"]
        and rls_vs_ls(rls, ls)["max"] <= ACCEPTANCE["rls_rel"]
    )


@dataclass(frozen=True)
class ConfigurationStudy:
    """The identification of one configuration: truth, estimates, the experiment and the thesis's figures.

    Attributes
    ----------
    ls, rls, consistent : IdentificationResult
        The three estimates of the 14 s run (with the acquisition-timing correction).
    ls_uncorrected : IdentificationResult
        LS of the same log without the timing correction.
    pilot : IdentificationResult
        LS of the pilot run; its centre of mass is ``excitation.force_point_m``.
    ls_at_pilot, rls_at_pilot : IdentificationResult
        LS and RLS of the same log with the equations written about the pilot's centre of mass
        (:func:`workbench.identification.about_point`), mapped back to the origin.
    excitation : ShapedExcitation
        The excitation of the 14 s run.
    peak_position_m, peak_angle_rad : float
        Peak true motion of the 14 s run after :data:`PEAK_SKIP_S`.
    peak_current_A : float
        Peak coil current of the 14 s run (the chosen actuation layout).
    rls_history : ndarray, shape (M, 10), or None
        RLS estimate after every sample, and ``rls_times`` (s) of those samples.
    responses : ClosedLoopResponses or None
        The closed loop's responses the excitation was designed from.
    """

    name: str
    truth: FlotorParams
    ls: IdentificationResult
    rls: IdentificationResult
    consistent: IdentificationResult
    ls_uncorrected: IdentificationResult
    pilot: IdentificationResult
    ls_at_pilot: IdentificationResult
    rls_at_pilot: IdentificationResult
    excitation: ShapedExcitation
    peak_position_m: float
    peak_angle_rad: float
    peak_current_A: float
    thesis: Any = None
    log: IdentificationLog | None = None
    rls_history: np.ndarray | None = None
    rls_times: np.ndarray | None = None
    responses: ClosedLoopResponses | None = None


def _identify_log(
    log: IdentificationLog, rate: float, name: str, age: Sequence[float] | None, history: bool
) -> tuple[IdentificationResult, IdentificationResult, IdentificationResult, np.ndarray | None, np.ndarray]:
    m_off = motion_from_log(log, prefilter="elliptic", sample_age_s=age)
    m_on = motion_from_log(log, prefilter="butterworth", sample_age_s=age)
    ls = least_squares(m_off, rate_hz=rate, source=name)
    cons = consistent_least_squares(m_off, rate_hz=rate, source=name)
    rls, hist = recursive_least_squares(m_on, rate_hz=rate, source=name, history=history)
    return ls, rls, cons, hist, m_on.index / rate


def run_configuration(
    scn: Any,
    truth: FlotorParams,
    name: str,
    thesis: Any = None,
    *,
    actuation: Any,
    pilot_s: float = PILOT_DURATION_S,
    band_hz: tuple[float, float] = EXCITATION_BAND_HZ,
    history: bool = False,
    noise_s: float | None = None,
) -> ConfigurationStudy:
    """Simulate the two-pass identification experiment with ``truth`` as the plant and identify it.

    Pilot: ``pilot_s`` long (own noise and excitation seeds), force at the origin, LS gives the centre of
    mass. Identification run: the scenario's length, force at that point. Both use
    :func:`design_excitation` on responses measured by :func:`closed_loop_responses` (its noise-only run
    ``noise_s`` long, default the scenario's duration).
    """
    scn = with_plant(scn, truth, name)
    rate = scn.rate_hz
    age = _sample_age(scn)
    responses = closed_loop_responses(scn, actuation, noise_s=noise_s)

    assert scn.excitation is not None
    pilot_scn = dataclasses.replace(
        scn,
        duration_s=pilot_s,
        seed=scn.seed + 1,
        excitation=dataclasses.replace(scn.excitation, seed=scn.excitation.seed + 1),
    )
    pilot_scn = dataclasses.replace(pilot_scn, excitation=design_excitation(pilot_scn, responses, actuation))
    pilot_log = log_from_signals(_simulate(pilot_scn).signals, source=f"simulation:{name} (pilot)")
    pilot = least_squares(
        motion_from_log(pilot_log, sample_age_s=age), rate_hz=rate, source=f"{name} (pilot)"
    )

    exc = design_excitation(scn, responses, actuation, force_point_m=pilot.com, band_hz=band_hz)
    res = _simulate(dataclasses.replace(scn, excitation=exc))
    log = log_from_signals(res.signals, source=f"simulation:{name}")
    ls, rls, cons, hist, times = _identify_log(log, rate, name, age, history)
    ls_raw = least_squares(motion_from_log(log, prefilter="elliptic"), rate_hz=rate, source=name)
    ls_c = least_squares(
        motion_from_log(log, prefilter="elliptic", sample_age_s=age),
        rate_hz=rate,
        source=name,
        reference_point_m=pilot.com,
    )
    rls_c, _ = recursive_least_squares(
        motion_from_log(log, prefilter="butterworth", sample_age_s=age),
        rate_hz=rate,
        source=name,
        reference_point_m=pilot.com,
    )
    pos, ang = peak_motion(res.signals)
    return ConfigurationStudy(
        name=name,
        truth=truth,
        ls=ls,
        rls=rls,
        consistent=cons,
        ls_uncorrected=ls_raw,
        pilot=pilot,
        ls_at_pilot=ls_c,
        rls_at_pilot=rls_c,
        excitation=exc,
        peak_position_m=pos,
        peak_angle_rad=ang,
        peak_current_A=float(_peak_currents(res.signals, actuation).max()),
        thesis=thesis,
        log=log,
        rls_history=hist,
        rls_times=times if history else None,
        responses=responses,
    )


# -- what each step contributes (one configuration) ---------------------------------------------------------


def ablation(
    scn: Any, truth: FlotorParams, name: str, final: ConfigurationStudy, actuation: Any
) -> list[dict[str, Any]]:
    """LS errors of ``name`` under the first pass's experiment and with each step of this one added."""
    scn = with_plant(scn, truth, name)
    rate = scn.rate_hz
    age = _sample_age(scn)
    rows: list[dict[str, Any]] = []

    def add(label: str, result: IdentificationResult, signals: dict[str, np.ndarray] | None, s: Any) -> None:
        e = errors(result, truth)
        row = {"label": label, **{k: e[k] for k in ("mass_rel", "com_m", "inertia_worst_fraction_of_bound")}}
        if signals is not None:
            row["peak_position_m"], row["peak_angle_rad"] = peak_motion(signals)
            row["peak_current_A"] = float(_peak_currents(signals, actuation).max())
        else:
            row.update(
                peak_position_m=s.peak_position_m,
                peak_angle_rad=s.peak_angle_rad,
                peak_current_A=s.peak_current_A,
            )
        rows.append(row)

    thesis_like = design_thesis_excitation(scn)
    sg = _simulate(thesis_like).signals
    lg = log_from_signals(sg, source=f"simulation:{name} (first pass)")
    add(
        "first pass: PRBS low-passed at 15 Hz, force at the origin, common scaling, no timing correction",
        least_squares(motion_from_log(lg), rate_hz=rate, check_excitation=False),
        sg,
        None,
    )
    responses = final.responses if final.responses is not None else closed_loop_responses(scn, actuation)
    sg = _simulate(dataclasses.replace(scn, excitation=design_excitation(scn, responses, actuation))).signals
    lg = log_from_signals(sg, source=f"simulation:{name} (band-pass at the origin)")
    add(
        f"band-pass {EXCITATION_BAND_HZ[0]:g}-{EXCITATION_BAND_HZ[1]:g} Hz, levels per axis, force at the "
        "origin, no timing correction",
        least_squares(motion_from_log(lg), rate_hz=rate, check_excitation=False),
        sg,
        None,
    )
    add(
        "... the same log with the acquisition-timing correction (one pass)",
        least_squares(motion_from_log(lg, sample_age_s=age), rate_hz=rate, check_excitation=False),
        sg,
        None,
    )
    add("final: force at the pilot's centre of mass, no timing correction", final.ls_uncorrected, None, final)
    add("final: force at the pilot's centre of mass, timing correction (the study)", final.ls, None, final)
    return rows


def seed_spread(scn: Any, study: ConfigurationStudy, seeds: Sequence[int]) -> dict[str, Any]:
    """LS errors of ``study``'s experiment (same design) repeated with other sensor-noise seeds, with the
    equations about the origin (``"origin"``) and about the pilot's centre of mass (``"at_pilot"``): the
    worst centre-of-mass error (m), inertia entry (fraction of its bound) and mass error (relative), and how
    many of the runs meet the LS criteria."""
    s_scn = dataclasses.replace(with_plant(scn, study.truth, study.name), excitation=study.excitation)
    age = _sample_age(s_scn)
    rows: dict[str, list[dict[str, Any]]] = {"origin": [], "at_pilot": []}
    for seed in seeds:
        sg = _simulate(dataclasses.replace(s_scn, seed=int(seed))).signals
        m = motion_from_log(log_from_signals(sg, source=f"seed {seed}"), sample_age_s=age)
        rows["origin"].append(errors(least_squares(m, rate_hz=s_scn.rate_hz), study.truth))
        ls_c = least_squares(m, rate_hz=s_scn.rate_hz, reference_point_m=study.pilot.com)
        rows["at_pilot"].append(errors(ls_c, study.truth))
    out: dict[str, Any] = {"seeds": [int(x) for x in seeds]}
    for k, rs in rows.items():
        out[k] = {
            "worst_mass_rel": max(r["mass_rel"] for r in rs),
            "worst_com_m": max(r["com_m"] for r in rs),
            "worst_inertia_fraction_of_bound": max(r["inertia_worst_fraction_of_bound"] for r in rs),
            "n_meeting_ls_criteria": sum(bool(r["mass_ok"] and r["com_ok"] and r["inertia_ok"]) for r in rs),
        }
    return out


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
    for _ in range(replicas):
        p = res.signals["position"] + rng.normal(0.0, sen.position_noise_m, res.signals["position"].shape)
        if sen.position_quantum_m > 0:
            p = sen.position_quantum_m * np.floor(p / sen.position_quantum_m + 0.5)
        rot = rng.normal(0.0, sen.attitude_noise_rad, (p.shape[0], 3))
        if sen.attitude_quantum_rad > 0:
            # quantisation of the measured rotation vector, modelled as independent uniform error
            rot = rot + rng.uniform(-0.5, 0.5, rot.shape) * sen.attitude_quantum_rad
        q = _qmul(res.signals["attitude"], _qexp(rot))
        sg = dict(res.signals)
        sg["position_measured"], sg["attitude_measured"] = p, q
        A_rep, _ = stacked_regressor(motion_from_log(log_from_signals(sg), prefilter="none"))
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


def _ratios(theta: np.ndarray, truth: FlotorParams) -> tuple[float, float]:
    J = np.array(
        [[theta[4], theta[5], theta[6]], [theta[5], theta[7], theta[8]], [theta[6], theta[8], theta[9]]]
    )
    return float(theta[0] / truth.mass), float(np.trace(J) / np.trace(truth.inertia))


# -- RLS repeatability (Section 2.5.4) ---------------------------------------------------------------------


def rls_repeatability(scn: Any, seeds: Sequence[int], age: Sequence[float] | None) -> dict[str, Any]:
    """RLS (and LS) on runs that differ only in the sensor-noise seed: the largest relative deviation of an
    RLS estimate from the mean of the RLS estimates (mass, inertia Frobenius norm, first moment over
    ``m L``), and the largest RLS-against-LS difference."""
    from workbench.simulation.simulate import Simulator

    sim = Simulator(scn)
    thetas, diffs = [], []
    for s in seeds:
        log = log_from_signals(sim.run(progress=False, seed=int(s)).signals, source=f"seed {s}")
        ls = least_squares(motion_from_log(log, sample_age_s=age), rate_hz=scn.rate_hz)
        rls, _ = recursive_least_squares(
            motion_from_log(log, prefilter="butterworth", sample_age_s=age), rate_hz=scn.rate_hz
        )
        thetas.append(rls.theta)
        diffs.append(rls_vs_ls(rls, ls)["max"])
    th = np.array(thetas)
    mean = th.mean(axis=0)

    def J(t: np.ndarray) -> np.ndarray:
        return np.array([[t[4], t[5], t[6]], [t[5], t[7], t[8]], [t[6], t[8], t[9]]])

    dev = {
        "mass": float(np.max(np.abs(th[:, 0] - mean[0])) / mean[0]),
        "inertia": float(max(np.linalg.norm(J(t) - J(mean)) for t in th) / np.linalg.norm(J(mean))),
        "first_moment": float(
            np.max(np.linalg.norm(th[:, 1:4] - mean[1:4], axis=1)) / (mean[0] * TORQUE_LENGTH_M)
        ),
    }
    return {
        "seeds": [int(s) for s in seeds],
        "deviation_from_mean": dev,
        "max_deviation": max(dev.values()),
        "rls_vs_ls_max": float(max(diffs)),
    }


# -- the whole study and its report ---------------------------------------------------------------------

_COLUMNS = ("", "mass kg", "c_x cm", "c_y cm", "c_z cm", "J11", "J12", "J13", "J22", "J23", "J33")
_J_INDEX = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _row(label: str, mass: float, com: Any, inertia: Any) -> tuple[str, ...]:
    """One table row in the thesis's units: kg, cm, g m^2 (upper triangle of the inertia)."""
    c = np.asarray(com, dtype=float) / CM
    J = np.asarray(inertia, dtype=float) / G_M2
    return (
        label,
        f"{mass:.4f}",
        *(f"{x:.2f}" for x in c),
        *(f"{J[i, j]:.3f}" for i, j in _J_INDEX),
    )


def _est_row(label: str, r: IdentificationResult) -> tuple[str, ...]:
    return _row(label, r.mass, r.com, r.inertia)


def _configuration_block(s: ConfigurationStudy, base: ConfigurationStudy | None, cfg: Any) -> Any:
    """A table laid out like Tables 2.2–2.7: the workbench's figures and the thesis's beside them."""
    from workbench.report.section import Block

    th = cfg.thesis
    rows = [
        _est_row("workbench: estimated values (LS)", s.ls),
        _est_row("workbench: estimated values (RLS)", s.rls),
        _row("workbench: true values (simulated plant)", s.truth.mass, s.truth.com, s.truth.inertia),
    ]
    if base is not None:
        rows.append(
            _row(
                "workbench: estimated change (LS minus flotor-alone LS)",
                s.ls.mass - base.ls.mass,
                s.ls.com - base.ls.com,
                s.ls.inertia - base.ls.inertia,
            )
        )
        m_a, c_a, J_a = cfg.computed_change()
        rows.append(_row("workbench: calculated change (the parts as modelled)", m_a, c_a, J_a))
    rows.append(
        _row(
            f"thesis: estimated values (Table {th.table})",
            th.mass_estimated,
            th.com_estimated,
            th.inertia_estimated,
        )
    )
    if base is not None:
        b = cfg.base
        rows.append(
            _row(
                "thesis: estimated change (estimated minus Table 2.2)",
                th.mass_estimated - b.mass,
                th.com_estimated - b.com,
                th.inertia_estimated - b.inertia,
            )
        )
    if th.calculated_kind == "change":
        rows.append(
            _row("thesis: calculated change", th.mass_calculated, th.com_calculated, th.inertia_calculated)
        )
    elif th.calculated_kind == "total":
        rows.append(
            _row(
                "thesis: calculated values (approx.)",
                th.mass_calculated,
                th.com_calculated,
                th.inertia_calculated,
            )
        )
    caption = (
        f"{s.name}, like thesis Table {th.table} ({th.source.split(': ', 1)[-1]}). Units kg, cm, g m^2 "
        "(inertia about the flotor origin). Changes of the centre of mass: the workbench's estimated "
        "change is the difference of the estimated centres of mass, the calculated ones are m_a c_a / m "
        "with the flotor's centre of mass at the origin, as in the thesis (Section 2.6)."
    )
    if s.name == "flotor_alone":
        caption += (
            " The simulated flotor is the Table 2.2 estimate (models/flotor.toml), so its true values "
            "equal the thesis's by construction."
        )
    if th.notes:
        caption += f" Thesis reading notes: {th.notes}"
    return Block("table", caption, _COLUMNS, tuple(rows))


def _acceptance_rows(studies: Sequence[ConfigurationStudy]) -> tuple[tuple[Any, ...], ...]:
    rows = []
    for s in studies:
        e, er, eu = errors(s.ls, s.truth), errors(s.rls, s.truth), errors(s.ls_uncorrected, s.truth)
        ep = errors(s.ls_at_pilot, s.truth)
        d = rls_vs_ls(s.rls, s.ls)
        rows.append(
            (
                s.name,
                f"{100 * e['mass_rel']:.3f}",
                f"{1e3 * e['com_m']:.3f}",
                f"{100 * e['inertia_worst_fraction_of_bound']:.0f}",
                f"{100 * d['max']:.3f}",
                f"{1e3 * er['com_m']:.3f} / {100 * er['inertia_worst_fraction_of_bound']:.0f}",
                f"{1e3 * eu['com_m']:.3f} / {100 * eu['inertia_worst_fraction_of_bound']:.0f}",
                f"{1e3 * ep['com_m']:.3f} / {100 * ep['inertia_worst_fraction_of_bound']:.0f} / "
                f"{100 * rls_vs_ls(s.rls_at_pilot, s.ls_at_pilot)['max']:.3f}",
                f"{1e3 * float(np.linalg.norm(s.pilot.com - s.truth.com)):.2f}",
                f"{1e3 * s.peak_position_m:.2f} / {1e3 * s.peak_angle_rad:.2f}",
                f"{s.peak_current_A:.2f}",
                ("meets" if meets_acceptance(s) else "MISSES")
                + " / "
                + ("meets" if meets_acceptance(s, at_pilot=True) else "MISSES"),
            )
        )
    return tuple(rows)


_ACCEPTANCE_COLUMNS = (
    "configuration",
    "mass error %",
    "com error mm",
    "worst inertia entry, % of bound",
    "RLS vs LS %",
    "RLS vs truth: com mm / inertia % of bound",
    "LS without timing correction: com mm / inertia % of bound",
    "equations about the pilot's com: LS com mm / inertia % of bound / RLS vs LS %",
    "pilot com error mm",
    "peak motion mm / mrad",
    "peak coil current A",
    "acceptance: about o_F / about the pilot's com",
)


def _excitation_rows(studies: Sequence[ConfigurationStudy]) -> tuple[tuple[Any, ...], ...]:
    rows = []
    for s in studies:
        a = s.excitation.axis_amplitudes
        rows.append(
            (
                s.name,
                " ".join(f"{x / CM:.2f}" for x in s.excitation.force_point_m),
                *(f"{x:.3f}" for x in a[:3]),
                *(f"{1e3 * x:.2f}" for x in a[3:]),
            )
        )
    return tuple(rows)


def _thesis_accuracy(cfgs: Sequence[Any]) -> dict[str, Any]:
    """Deviations of the thesis's estimated changes (estimated minus Table 2.2) from its calculated changes:
    mass and diagonal inertia entries of Tables 2.3–2.7."""
    devs: list[tuple[str, str, float]] = []
    for cfg in cfgs:
        calc = cfg.thesis_change()
        if calc is None:
            continue
        th, b = cfg.thesis, cfg.base
        m_c, _, J_c = calc
        devs.append((th.table, "mass", (th.mass_estimated - b.mass - m_c) / m_c))
        for i, n in enumerate(("J11", "J22", "J33")):
            dJ = th.inertia_estimated[i, i] - b.inertia[i, i]
            devs.append((th.table, n, (dJ - J_c[i, i]) / J_c[i, i]))
    a = np.abs([d for _, _, d in devs])
    return {
        "entries": [{"table": t, "entry": n, "relative_deviation": float(d)} for t, n, d in devs],
        "median": float(np.median(a)) if a.size else math.nan,
        "max": float(a.max()) if a.size else math.nan,
        "fraction_within_15pct": float(np.mean(a <= 0.15)) if a.size else math.nan,
    }


def _workbench_change_accuracy(studies: Sequence[ConfigurationStudy]) -> float:
    """Largest relative deviation of the LS estimated change from the true change (mass, diagonal inertia)."""
    base = studies[0]
    worst = 0.0
    for s in studies[1:]:
        dm_true = s.truth.mass - base.truth.mass
        worst = max(worst, abs((s.ls.mass - base.ls.mass) - dm_true) / dm_true)
        for i in range(3):
            dJ_true = s.truth.inertia[i, i] - base.truth.inertia[i, i]
            dJ_est = s.ls.inertia[i, i] - base.ls.inertia[i, i]
            worst = max(worst, abs(dJ_est - dJ_true) / abs(dJ_true))
    return float(worst)


def _figures(out: Path, studies: Sequence[ConfigurationStudy], rate: float) -> list[Any]:
    """Fig 2.7 (RLS convergence), Figs 2.8 and 2.9 (filtered and unfiltered acceleration, spectrum)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from workbench.report.section import Block

    blocks = []
    for s in studies:
        if s.rls_history is None or s.rls_times is None:
            continue
        step = max(1, s.rls_history.shape[0] // 1500)  # a line of 1500 points shows the convergence
        h, t = s.rls_history[::step], s.rls_times[::step]
        fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        names = ("J11", "J12", "J13", "J22", "J23", "J33")
        for k, n in enumerate(names):
            (line,) = ax[0].plot(t, h[:, 4 + k] / G_M2, label=n)
            ax[0].axhline(s.ls.theta[4 + k] / G_M2, ls=":", color=line.get_color())
        ax[0].set_ylabel("inertia about o_F (g m^2)")
        ax[0].legend(ncol=6, fontsize=8, loc="upper right")
        J_all = np.concatenate([s.ls.theta[4:], s.truth.theta[4:]]) / G_M2
        pad = 0.3 * (J_all.max() - J_all.min()) + 0.1
        ax[0].set_ylim(J_all.min() - pad, J_all.max() + pad)
        ax[1].plot(t, h[:, 0], color="k")
        ax[1].axhline(s.ls.mass, ls=":", color="k")
        ax[1].set_ylim(s.truth.mass * 0.97, s.truth.mass * 1.03)
        ax[1].set_ylabel("mass (kg)")
        com = h[:, 1:4] / np.maximum(h[:, :1], 1e-9)
        for k, n in enumerate("xyz"):
            (line,) = ax[2].plot(t, com[:, k] / CM, label=f"c_{n}")
            ax[2].axhline(s.ls.com[k] / CM, ls=":", color=line.get_color())
        c_all = np.concatenate([s.ls.com, s.truth.com]) / CM
        ax[2].set_ylim(c_all.min() - 0.5, c_all.max() + 0.5)
        ax[2].set_ylabel("centre of mass (cm)")
        ax[2].legend(ncol=3, fontsize=8, loc="upper right")
        ax[2].set_xlabel("time (s)")
        fig.suptitle(f"RLS estimates (forgetting factor {FORGETTING_FACTOR}), {s.name}; dotted: LS")
        fig.tight_layout()
        path = f"rls_convergence_{s.name}.png"
        fig.savefig(out / path, dpi=72)
        plt.close(fig)
        blocks.append(
            Block(
                "figure",
                f"Like Fig 2.7: RLS parameter estimates against time for {s.name} (causal Butterworth "
                "prefilter); dotted lines are the LS values. Ends within "
                f"{100 * rls_vs_ls(s.rls, s.ls)['max']:.2f} % of LS.",
                path=path,
            )
        )

    s0 = studies[0]
    if s0.log is not None:
        raw = motion_from_log(s0.log, prefilter="none", sample_age_s=None)
        filt = motion_from_log(s0.log, prefilter="elliptic", sample_age_s=None)
        t = raw.index / rate
        win = (t >= 5.0) & (t < 5.2)
        fig, ax = plt.subplots(figsize=(9, 4))
        ax.plot(t[win], raw.a_minus_g[win, 0], lw=0.8, label="unfiltered positions")
        ax.plot(t[win], filt.a_minus_g[win, 0], lw=1.6, label=f"elliptic prefilter, {DEFAULT_CUTOFF_HZ} Hz")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("acceleration x, body frame (m/s^2)")
        ax.legend(loc="upper right")
        fig.tight_layout()
        fig.savefig(out / "acceleration.png", dpi=72)
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(9, 4))
        for m, label in ((raw, "unfiltered positions"), (filt, "elliptic prefilter")):
            f, P = sig.welch(m.a_minus_g[:, 0], fs=rate, nperseg=1024)
            ax.semilogy(f, P, label=label)
        ax.axvline(DEFAULT_CUTOFF_HZ, color="k", ls=":", label=f"cutoff {DEFAULT_CUTOFF_HZ} Hz")
        ax.axvspan(*EXCITATION_BAND_HZ, color="0.9", label="excitation band")
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("PSD of acceleration x ((m/s^2)^2/Hz)")
        ax.legend(loc="lower left")
        fig.tight_layout()
        fig.savefig(out / "acceleration_spectrum.png", dpi=72)
        plt.close(fig)
        blocks += [
            Block(
                "figure",
                f"Like Fig 2.8: acceleration of the origin (body x) of {s0.name} from the identification "
                "log, by central differences of the unfiltered and of the prefiltered positions (0.2 s).",
                path="acceleration.png",
            ),
            Block(
                "figure",
                "Like Fig 2.9: power spectrum of the same accelerations (Welch). The white position noise "
                "appears with slope f^4; the signal fills the excitation band below the prefilter cutoff.",
                path="acceleration_spectrum.png",
            ),
        ]
    return blocks


def _bias_blocks(
    b: NoiseBiasStudy, t28: ReferenceEstimate, t22: FlotorParams, study_flotor: ConfigurationStudy | None
) -> tuple[list[Any], dict[str, Any]]:
    from workbench.report.section import Block

    target = shrinkage_targets(t28, t22)
    d: dict[str, Any] = {
        "target_table_2_8": dict(zip(("mass_ratio", "trace_ratio"), target, strict=True)),
        "measured_unfiltered": dict(
            zip(("mass_ratio", "trace_ratio"), _ratios(b.unfiltered.theta, b.truth), strict=True)
        ),
        "predicted_2_21_sensor_model": dict(
            zip(("mass_ratio", "trace_ratio"), _ratios(b.predicted_model, b.truth), strict=True)
        ),
        "predicted_2_21_empirical_sigma": dict(
            zip(("mass_ratio", "trace_ratio"), _ratios(b.predicted_empirical, b.truth), strict=True)
        ),
        "measured_filtered": dict(
            zip(("mass_ratio", "trace_ratio"), _ratios(b.filtered.theta, b.truth), strict=True)
        ),
        "unfiltered_diagonal_ratio": (np.diag(b.unfiltered.inertia) / np.diag(b.truth.inertia)).tolist(),
        "table_2_8_diagonal_ratio": (np.diag(t28.inertia) / np.diag(t22.inertia)).tolist(),
        "unfiltered_com_m": b.unfiltered.com.tolist(),
        "cross_terms_relative": b.cross_terms,
    }
    if study_flotor is not None and study_flotor.log is not None:
        r = least_squares(
            motion_from_log(study_flotor.log, prefilter="none"),
            rate_hz=study_flotor.log.rate_hz,
            check_excitation=False,
        )
        d["measured_unfiltered_study_excitation"] = dict(
            zip(("mass_ratio", "trace_ratio"), _ratios(r.theta, study_flotor.truth), strict=True)
        )
    u = b.unfiltered
    est = Block(
        "table",
        "Like Table 2.8: the flotor alone identified from unfiltered positions (thesis-like excitation: "
        "the scenario's PRBS low-passed at 15 Hz, scaled to 1 mm / 1 mrad), beside the thesis's Table 2.8 "
        "(models/reference/table_2_8.toml) and Table 2.2 (models/flotor.toml). Units kg, cm, g m^2.",
        _COLUMNS,
        (
            _row("workbench: true values (simulated plant)", b.truth.mass, b.truth.com, b.truth.inertia),
            _est_row("workbench: unfiltered LS", u),
            _est_row("workbench: filtered LS (elliptic, 42.5 Hz)", b.filtered),
            _row(f"thesis: Table {t28.table} (unfiltered)", t28.mass, t28.com, t28.inertia),
            _row("thesis: Table 2.2 (filtered)", t22.mass, t22.com, t22.inertia),
        ),
    )
    labels = (
        ("target_table_2_8", "thesis, Table 2.8 / Table 2.2"),
        ("measured_unfiltered", "measured, unfiltered poses"),
        ("predicted_2_21_sensor_model", "predicted by (2.21), Sigma from the sensor model"),
        ("predicted_2_21_empirical_sigma", "predicted by (2.21), Sigma = W^T W of this run"),
        ("measured_filtered", "measured, filtered poses (elliptic 42.5 Hz)"),
        (
            "measured_unfiltered_study_excitation",
            "measured, unfiltered poses, the study's 25-42 Hz excitation",
        ),
    )
    rows = tuple(
        (label, f"{d[k]['mass_ratio']:.3f}", f"{d[k]['trace_ratio']:.3f}") for k, label in labels if k in d
    )
    ratios = Block(
        "table",
        "The bias (2.21): shrinkage of the estimate (estimate / truth). Terms (2.21) neglects, relative to "
        "|A^T A theta|: "
        + ", ".join(f"{k} {v:.3g}" for k, v in b.cross_terms.items())
        + ". Diagonal inertia ratios measured "
        + ", ".join(f"{x:.3f}" for x in d["unfiltered_diagonal_ratio"])
        + "; Table 2.8 / 2.2: "
        + ", ".join(f"{x:.3f}" for x in d["table_2_8_diagonal_ratio"])
        + " (one attitude-noise level cannot reproduce the thesis's stronger shrinkage of J33).",
        ("", "mass ratio", "trace-of-inertia ratio"),
        rows,
    )
    return [est, ratios], d


def _claims(
    studies: Sequence[ConfigurationStudy],
    cfgs: Sequence[Any],
    bias: dict[str, Any],
    repeat: dict[str, Any],
) -> tuple[Any, ...]:
    from workbench.report.section import Claim

    acc = _thesis_accuracy(cfgs)
    ent = acc["entries"]
    mass_max = max((abs(e["relative_deviation"]) for e in ent if e["entry"] == "mass"), default=math.nan)
    inertia_dev = [abs(e["relative_deviation"]) for e in ent if e["entry"] != "mass"]
    inertia_median = float(np.median(inertia_dev)) if inertia_dev else math.nan
    beyond = ", ".join(
        f"Table {e['table']} {e['entry']} {100 * e['relative_deviation']:+.0f} %"
        for e in ent
        if abs(e["relative_deviation"]) > 0.15
    )
    worst_bound = max(errors(s.ls, s.truth)["inertia_worst_fraction_of_bound"] for s in studies)
    change = _workbench_change_accuracy(studies) if len(studies) > 1 else math.nan
    claims = [
        Claim(
            "Identification accuracy about 15%",
            "within about 15% (Section 2.8, Chapter 7)",
            "thesis's own tables: estimated minus calculated change (mass, diagonal inertia, Tables "
            f"2.3-2.7) median {100 * acc['median']:.0f} %, max {100 * acc['max']:.0f} %, "
            f"{100 * acc['fraction_within_15pct']:.0f} % of entries within 15 %; workbench in simulation: "
            f"changes within {100 * change:.1f} %, every inertia entry within {100 * worst_bound:.0f} % of "
            "the 5 % + 0.02 g m^2 bound",
            "partly confirmed",
            f"In the thesis's own tables every mass change is within {100 * mass_max:.0f} % of the "
            "calculated one and the diagonal inertia changes have a median deviation of "
            f"{100 * inertia_median:.0f} %; beyond 15 %: {beyond} (Table 2.7's calculated values are marked "
            "approximate: the JR3 of assumed uniform density). In simulation the same estimator is far "
            "more accurate, so the 15 % is not a limit of the method; the rig's own error sources "
            "(force/current model, field non-uniformity, measured part positions, Section 2.8) are not "
            "modelled here and cannot be tested.",
        )
    ]
    meas = bias["measured_unfiltered"]
    pred = bias["predicted_2_21_sensor_model"]
    tgt = bias["target_table_2_8"]
    close = (
        abs(meas["mass_ratio"] - tgt["mass_ratio"]) <= 0.03
        and abs(pred["mass_ratio"] - meas["mass_ratio"]) <= 0.05
    )
    claims.append(
        Claim(
            "Unfiltered positions shrink the estimates (Table 2.8)",
            "mass 0.604 -> 0.360 kg",
            f"mass ratio {meas['mass_ratio']:.3f} (thesis {tgt['mass_ratio']:.3f}), inertia-trace ratio "
            f"{meas['trace_ratio']:.3f} (thesis {tgt['trace_ratio']:.3f}); (2.21) with the sensor model "
            f"predicts {pred['mass_ratio']:.3f} and {pred['trace_ratio']:.3f}",
            "confirmed" if close else "partly confirmed",
            "Unfiltered differences shrink every estimate towards zero as (2.21) predicts from the sensor "
            "noise alone. The sizes match Table 2.8 by construction (the noise level is calibrated to "
            "them), so the independent evidence is (2.21)'s prediction; the thesis's stronger shrinkage of "
            "J33 is not reproduced by one attitude-noise level.",
        )
    )
    rls_max = max(rls_vs_ls(s.rls, s.ls)["max"] for s in studies)
    ok = repeat["max_deviation"] <= 0.01 and rls_max <= 0.01
    claims.append(
        Claim(
            "RLS repeatable to within 1% (forgetting factor 0.9999)",
            "within 1% (Section 2.5.4)",
            f"RLS over {len(repeat['seeds'])} noise seeds (flotor alone): largest deviation from their mean "
            f"{100 * repeat['max_deviation']:.2f} %; RLS against LS, every configuration: at most "
            f"{100 * rls_max:.2f} %",
            "confirmed" if ok else "refuted",
            "Deviations are relative (mass; Frobenius norm of the inertia; first moment over m x 5 cm). "
            "The thesis's Fig 2.7 shows its online estimates within 5 % of LS; in simulation, with the "
            "same forgetting factor and the causal Butterworth prefilter, they agree to the stated figure.",
        )
    )
    return tuple(claims)


def _write_model(path: Path, s: ConfigurationStudy) -> None:
    best = s.ls if s.ls.physically_consistent else s.consistent
    params = best.params(name=f"{s.name} (identified, {best.method})")
    path.write_text(
        f"# Identified from a simulated 14 s identification log ({best.method}); true plant: {s.name}.\n"
        f"# Written by workbench.studies.identification; not a source file.\n" + params.to_toml()
    )


def _markdown(section: Any) -> str:
    lines = [f"# {section.title}", "", f"Command: `{section.command}`", ""]
    for b in section.blocks:
        if b.kind == "text":
            lines += [b.text, ""]
        elif b.kind == "table":
            lines += [f"*{b.text}*", "", "| " + " | ".join(b.columns) + " |", "|" + "---|" * len(b.columns)]
            lines += ["| " + " | ".join(str(x) for x in r) + " |" for r in b.rows]
            lines.append("")
        else:
            lines += [f"![{b.text}]({b.path})", ""]
    lines += ["## Claims", "", "| claim | thesis | measured | verdict | reason |", "|---|---|---|---|---|"]
    lines += [f"| {c.claim} | {c.thesis} | {c.measured} | {c.verdict} | {c.reason} |" for c in section.claims]
    return "\n".join(lines) + "\n"


def run_study(
    out_dir: str | Path,
    scenario_path: str | Path = DEFAULT_SCENARIO,
    configurations_dir: str | Path = DEFAULT_CONFIGURATIONS,
    names: Sequence[str] = CONFIGURATION_ORDER,
    *,
    quick: bool = False,
    actuation_path: str | Path = DEFAULT_ACTUATION,
    table_2_8_path: str | Path = DEFAULT_TABLE_2_8,
) -> dict[str, Any]:
    """Run the Chapter 2 reproduction and write its report section, models and summary under ``out_dir``.

    Writes ``section.json`` (key ``identification``, :func:`workbench.report.section.write_section`) with
    its figures, ``<name>.toml`` (identified model per configuration), ``<name>.npz`` (the identification
    log, in the documented format of :mod:`workbench.identification.log_format`), ``summary.md`` and ``summary.json``.
    Returns the JSON summary.

    ``quick`` (``make report QUICK=1``; the section is marked quick): the noise-only trial run that sets
    the design's margins lasts :data:`QUICK_NOISE_S` instead of the full 14 s, two noise seeds for the RLS
    repeatability instead of :data:`RLS_REPEAT_RUNS`, two noise replicas for (2.21) instead of four, no
    step-by-step study of the design and no repeats with other noise seeds (:data:`SEED_SPREAD_RUNS`);
    every configuration still gets its pilot and its full 14 s identification run.
    """
    from workbench.model.actuation import load_actuation
    from workbench.model.composite_body import load_configuration
    from workbench.report.section import Block, Section, file_sha256, write_section
    from workbench.simulation.simulate import load_scenario

    t_start = time.perf_counter()
    names = tuple(names)
    if not names or names[0] != "flotor_alone":
        raise ValueError(f"run_study: the first configuration must be flotor_alone (the base), got {names!r}")
    ctrl = read_toml(scenario_path).get("controller", {})
    if ctrl != {"type": "pid"}:
        raise ValueError(
            f'{scenario_path}: [controller] must be exactly type = "pid" (the study rebuilds the default PID '
            f"for each configuration's plant), got {ctrl!r}"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scn = load_scenario(scenario_path)
    actuation = load_actuation(actuation_path)
    t28 = load_table_2_8(table_2_8_path)
    pilot_s = PILOT_DURATION_S
    noise_s = QUICK_NOISE_S if quick else None
    cfgs = [load_configuration(Path(configurations_dir) / f"{n}.toml") for n in names]
    t22 = cfgs[0].base

    studies: list[ConfigurationStudy] = []
    for name, cfg in zip(names, cfgs, strict=True):
        s = run_configuration(
            scn,
            cfg.total,
            name,
            cfg.thesis,
            actuation=actuation,
            pilot_s=pilot_s,
            history=name in ("flotor_alone", ABLATION_CONFIGURATION),
            noise_s=noise_s,
        )
        _LOG.info("%s: LS errors %s, RLS vs LS %s", name, errors(s.ls, s.truth), rls_vs_ls(s.rls, s.ls))
        studies.append(s)
        _write_model(out / f"{name}.toml", s)
        if s.log is not None:
            write_log(out / f"{name}.npz", s.log)

    bias = noise_bias_study(
        design_thesis_excitation(with_plant(scn, cfgs[0].total, names[0])), replicas=2 if quick else 4
    )
    bias_blocks, bias_dict = _bias_blocks(bias, t28, t22, studies[0])
    base_scn = with_plant(scn, studies[0].truth, names[0])
    repeat = rls_repeatability(
        dataclasses.replace(base_scn, excitation=studies[0].excitation),
        [scn.seed + 100 + k for k in range(2 if quick else RLS_REPEAT_RUNS)],
        _sample_age(scn),
    )
    spread: dict[str, dict[str, Any]] = {}
    if not quick:
        for s in studies:
            spread[s.name] = seed_spread(scn, s, [scn.seed + 200 + k for k in range(SEED_SPREAD_RUNS)])
    abl: list[dict[str, Any]] = []
    if not quick and ABLATION_CONFIGURATION in names:
        k = names.index(ABLATION_CONFIGURATION)
        abl = ablation(scn, cfgs[k].total, ABLATION_CONFIGURATION, studies[k], actuation)

    sen = scn.sensor
    n_meet = sum(meets_acceptance(s) for s in studies)
    n_meet_c = sum(meets_acceptance(s, at_pilot=True) for s in studies)
    blocks: list[Any] = []
    if quick:
        blocks.append(
            Block(
                "text",
                "QUICK RUN (make report QUICK=1): the noise-only trial run that sets the design's margins "
                f"lasts {QUICK_NOISE_S:g} s instead of {scn.duration_s:g} s, RLS repeatability over 2 noise "
                f"seeds instead of {RLS_REPEAT_RUNS}, 2 noise replicas for (2.21) instead of 4, no "
                "step-by-step study of the design and no repeats with other noise seeds. Every "
                f"configuration still has its pilot and its full {scn.duration_s:g} s identification run.",
            )
        )
    blocks.append(
        Block(
            "text",
            "Each configuration of Tables 2.2-2.7 is the true plant of a simulated identification "
            f"experiment ({scn.duration_s:g} s at {scn.rate_hz:g} Hz, PID hover) with the thesis's noise "
            f"level: white sensor noise {sen.position_noise_m * 1e6:.2f} um and "
            f"{sen.attitude_noise_rad * 1e6:.2f} urad per axis, calibrated so that unfiltered "
            "identification reproduces Table 2.8, and the multiplexed A/D skew of Section 2.4.2 "
            "(coordinates read 0.5 ms to 0 ms before the sample instant). Estimators as in the thesis: LS "
            "after an 8th-order elliptic prefilter at 42.5 Hz run forwards and backwards, RLS with "
            "forgetting factor 0.9999 after a causal 5th-order Butterworth at 42.5 Hz, and LS constrained "
            "to a physically consistent body (Wensing, Kim, Slotine 2017).\n\nThe experiment, as the rig "
            "could run it: (1) the pseudo-random binary wrench is band-passed to "
            f"{EXCITATION_BAND_HZ[0]:g}-{EXCITATION_BAND_HZ[1]:g} Hz instead of low-passed at 15 Hz: the "
            "thesis's 42.5 Hz cutoff marks where its signal met the noise (Figs 2.8, 2.9), and above the "
            "closed loop's bandwidth the body moves like a free mass, so the accelerations within the 1 mm "
            "/ 1 mrad of Section 2.4.1 are tens of times larger and the noise bias (2.21) and scatter "
            "correspondingly smaller; (2) the six channel levels maximise their log-volume with the peak "
            "displacement (1 mm), angle (1 mrad) and coil current (3 A, the chosen coil layout of "
            "models/actuation.toml) within their limits less what the sensor noise causes by itself, from "
            "the closed loop's impulse responses measured by short trial runs; (3) a pilot run of "
            f"{pilot_s:g} s with the force at the origin gives the centre of mass, and the 14 s run applies "
            "the excitation force there, so it translates the body instead of turning it; (4) the "
            "identification resamples each pose coordinate at the sample instant from the known A/D "
            "conversion timing (the estimators are unchanged; without this the 0.5 ms skew biases the "
            "heavy configurations' centre of mass by millimetres, see the column 'without timing "
            "correction'). Identifying the added part against the base flotor's estimate would not change "
            "anything: with the base's wrench subtracted the regression has the same regressor and gives "
            "exactly the difference of the two estimates. The PID's gravity feedforward uses each plant, "
            "which starts the runs in equilibrium as the rig's integrators would before logging. (5) The "
            "same log is also identified with the Newton-Euler equations written about the pilot's centre "
            "of mass instead of the origin: the same regressor (2.10) about another body point, the same "
            "prefilters and estimators, the parameters mapped back to the origin by the parallel-axis "
            "theorem. Least squares then weighs the equations differently: the torque rows no longer carry "
            "m (c - o_F) x a, through which the differentiated position noise enters the torque equations "
            f"of a body whose centre of mass is centimetres from the origin.\n\nResult: {n_meet} of "
            f"{len(studies)} configurations meet every criterion of issue #3 (mass within 1 %, centre of "
            "mass within 1 mm, every inertia entry within 5 % of its magnitude plus 0.02 g m^2, RLS within "
            f"1 % of LS) with the equations about the origin as in the thesis, {n_meet_c} of {len(studies)} "
            "with them about the pilot's centre of mass.",
        )
    )
    blocks.append(
        Block(
            "table",
            "Acceptance of issue #3 per configuration (LS against the simulated truth; RLS against LS is "
            "the largest of the mass, inertia and first-moment differences, relative). Peak motion and "
            "current: true motion after the first second, coil currents of the chosen layout (limit 3 A).",
            _ACCEPTANCE_COLUMNS,
            _acceptance_rows(studies),
        )
    )
    blocks.append(
        Block(
            "table",
            "The designed excitation per configuration: point where the force acts (the pilot's centre of "
            "mass) and the channel levels before filtering.",
            ("configuration", "force point cm", "fx N", "fy N", "fz N", "tx mN m", "ty mN m", "tz mN m"),
            _excitation_rows(studies),
        )
    )
    if abl:
        blocks.append(
            Block(
                "table",
                f"What each step contributes, {ABLATION_CONFIGURATION} (LS, same noise and length). The "
                "first row is the first pass's experiment.",
                (
                    "experiment",
                    "mass error %",
                    "com error mm",
                    "worst inertia entry, % of bound",
                    "peak mm / mrad",
                    "peak current A",
                ),
                tuple(
                    (
                        r["label"],
                        f"{100 * r['mass_rel']:.3f}",
                        f"{1e3 * r['com_m']:.3f}",
                        f"{100 * r['inertia_worst_fraction_of_bound']:.0f}",
                        f"{1e3 * r['peak_position_m']:.2f} / {1e3 * r['peak_angle_rad']:.2f}",
                        f"{r['peak_current_A']:.2f}",
                    )
                    for r in abl
                ),
            )
        )
    if spread:
        blocks.append(
            Block(
                "table",
                f"The same experiment (same designed excitation) with {SEED_SPREAD_RUNS} other sensor-noise "
                "seeds: the worst LS errors over those runs and how many meet the LS criteria, with the "
                "equations about the origin (the thesis) and about the pilot's centre of mass.",
                (
                    "configuration",
                    "about o_F: worst mass % / com mm / inertia % of bound",
                    "runs meeting",
                    "about the pilot's com: worst mass % / com mm / inertia % of bound",
                    "runs meeting",
                ),
                tuple(
                    (
                        k,
                        *(
                            x
                            for f in ("origin", "at_pilot")
                            for x in (
                                f"{100 * v[f]['worst_mass_rel']:.3f} / {1e3 * v[f]['worst_com_m']:.3f} / "
                                f"{100 * v[f]['worst_inertia_fraction_of_bound']:.0f}",
                                f"{v[f]['n_meeting_ls_criteria']} of {len(v['seeds'])}",
                            )
                        ),
                    )
                    for k, v in spread.items()
                ),
            )
        )
    base = studies[0]
    for s, cfg in zip(studies, cfgs, strict=True):
        blocks.append(_configuration_block(s, None if s is base else base, cfg))
    blocks += bias_blocks
    blocks.append(
        Block(
            "text",
            "RLS repeatability (Section 2.5.4): the flotor-alone experiment repeated with "
            f"{len(repeat['seeds'])} independent sensor-noise seeds; largest deviation of an RLS estimate "
            f"from their mean: mass {100 * repeat['deviation_from_mean']['mass']:.3f} %, inertia "
            f"{100 * repeat['deviation_from_mean']['inertia']:.3f} %, first moment "
            f"{100 * repeat['deviation_from_mean']['first_moment']:.3f} %; RLS against LS at most "
            f"{100 * repeat['rls_vs_ls_max']:.3f} %.",
        )
    )
    blocks += _figures(out, studies, scn.rate_hz)
    claims = _claims(studies, cfgs, bias_dict, repeat)
    wall = time.perf_counter() - t_start
    blocks.append(Block("text", f"Wall time of this stage: {wall:.1f} s{' (quick)' if quick else ''}."))

    inputs = {str(Path(scenario_path)): file_sha256(scenario_path)}
    for cfg in cfgs:
        inputs[str(cfg.path)] = file_sha256(cfg.path)
    for p in (DEFAULT_FLOTOR, actuation_path, table_2_8_path):
        inputs[str(p)] = file_sha256(p)
    section = Section(
        key="identification",
        title="Inertial parameter identification (Chapter 2)",
        command=f"python -m workbench identify --study {out}{' --quick' if quick else ''}",
        inputs=inputs,
        blocks=tuple(blocks),
        claims=claims,
        quick=quick,
    )
    write_section(out, section)

    summary: dict[str, Any] = {
        "scenario": str(scenario_path),
        "quick": quick,
        "wall_time_s": wall,
        "sensor": {
            "position_noise_m": sen.position_noise_m,
            "attitude_noise_rad": sen.attitude_noise_rad,
            "position_quantum_m": sen.position_quantum_m,
            "attitude_quantum_rad": sen.attitude_quantum_rad,
            "ad_skew": sen.ad_skew,
        },
        "acceptance": ACCEPTANCE,
        "excitation_band_hz": list(EXCITATION_BAND_HZ),
        "pilot_duration_s": pilot_s,
        "configurations": {},
        "noise_bias": bias_dict,
        "rls_repeatability": repeat,
        "ablation": abl,
        "seed_spread": spread,
        "claims": [dataclasses.asdict(c) for c in claims],
    }
    for s in studies:
        summary["configurations"][s.name] = {
            "truth": {"mass": s.truth.mass, "com": s.truth.com.tolist(), "inertia": s.truth.inertia.tolist()},
            "ls": s.ls.to_dict(),
            "rls": s.rls.to_dict(),
            "consistent": s.consistent.to_dict(),
            "pilot_ls": s.pilot.to_dict(),
            "errors_ls": errors(s.ls, s.truth),
            "errors_rls": errors(s.rls, s.truth),
            "errors_consistent": errors(s.consistent, s.truth),
            "errors_ls_without_timing_correction": errors(s.ls_uncorrected, s.truth),
            "rls_vs_ls": rls_vs_ls(s.rls, s.ls),
            "meets_acceptance": meets_acceptance(s),
            "at_pilot_com": {
                "point_m": s.pilot.com.tolist(),
                "ls": s.ls_at_pilot.to_dict(),
                "errors_ls": errors(s.ls_at_pilot, s.truth),
                "errors_rls": errors(s.rls_at_pilot, s.truth),
                "rls_vs_ls": rls_vs_ls(s.rls_at_pilot, s.ls_at_pilot),
                "meets_acceptance": meets_acceptance(s, at_pilot=True),
            },
            "peak_position_m": s.peak_position_m,
            "peak_angle_rad": s.peak_angle_rad,
            "peak_current_A": s.peak_current_A,
            "excitation": {
                "band_hz": [s.excitation.low_hz, s.excitation.cutoff_hz],
                "force_point_m": list(s.excitation.force_point_m),
                "levels": s.excitation.axis_amplitudes.tolist(),
                "seed": s.excitation.seed,
            },
        }
    (out / "summary.md").write_text(_markdown(section))
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    _LOG.info(
        "identification study: %d of %d configurations meet the acceptance, %.1f s",
        n_meet,
        len(studies),
        wall,
    )
    return summary
