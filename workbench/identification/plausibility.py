"""Is an identified parameter vector to be trusted? Residuals against the sensor noise, and physics.

A least-squares fit always returns numbers; whether they describe the body depends on whether the model
explains the data. The test used here is the residual test of system identification (Ljung, *System
Identification*, 2nd ed., Section 16.6, "model validation by residual analysis"): if the log holds
everything that acts on the body, the residuals of the fit are what the sensor noise makes of the regressor,
and their size can be predicted. A residual far above that prediction means that something the model does
not know is in the data: most often an external wrench that is not in the log (the hand shaking of
``models/scenarios/pid_hover.toml``), or a wrench in the wrong units.

Prediction
    Pose noise (white, standard deviation ``sigma_p`` per position axis and ``sigma_a`` per rotation-vector
    axis) goes through the same prefilter and the central second difference that produce the
    acceleration terms; the variance gain ``G`` of that linear path is computed exactly from its impulse
    response (:func:`noise_gain`). The acceleration noise ``sigma_p sqrt(G) / dt^2`` and angular
    acceleration noise ``sigma_a sqrt(G) / dt^2`` then enter the residuals through the identified
    parameters (first order): force rows ``m da + [dw'] x (m c)``, torque rows ``(m c) x da + J dw'``
    (:func:`predicted_residual_rms`), plus the rotated gravity ``m g x dphi`` (gain of the prefilter alone).
    A floor of :data:`MODEL_ERROR_REL` times each axis's wrench variation stands for what the noise does
    not explain in a noise-free simulation (differentiation error, interpolation).

Where the noise level comes from
    The log format carries no sensor description, so by default the noise is estimated from the log
    itself (:func:`estimate_sensor_noise`): poses are high-pass filtered above
    :data:`NOISE_BAND_FRACTION` of the Nyquist frequency, where the body's motion (band-limited by its
    inertia and the excitation) is negligible and white noise and quantisation remain; their RMS divided
    by the filter's noise gain is the noise level. A caller who knows the sensor (``workbench identify
    --noise``) passes it instead.

Two tests, both on each of the six axes
    * size: residual RMS over predicted RMS above :data:`RESIDUAL_NOISE_RATIO_MAX`;
    * whiteness in the sense that fits prefiltered residuals: the residual RMS below
      :data:`LOW_BAND_FRACTION` of the prefilter cutoff, over its prediction, above
      :data:`LOW_BAND_RATIO_MAX`. Noise reaches the acceleration terms through a second
      difference, so its residual is high-frequency; an unlogged wrench (a hand, a cable, contact) is
      low-frequency and shows here first.

Physics
    A non-finite estimate is never trustworthy; nor is one that is not physically consistent (its
    pseudo-inertia is not positive definite). A mass with too little inertia for any material
    (:data:`DENSITY_MAX_KG_M3`: a uniform ball of the densest element has the least inertia a body of
    that mass can have) is reported as a unit error: forces in mN give a mass a thousand times too large
    while the inertia grows only with the torque units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from workbench.core.units import GRAVITY
from workbench.identification.log_format import IdentificationLog
from workbench.identification.motion import FilterKind, Motion
from workbench.identification.prefilter import (
    DEFAULT_CUTOFF_HZ,
    butterworth_prefilter,
    elliptic_prefilter,
)
from workbench.identification.regressor import regressor_rows
from workbench.identification.result import IdentificationResult
from workbench.model.quaternion import batch_conjugate, batch_log, batch_multiply, batch_sign_continuous

__all__ = [
    "DENSITY_MAX_KG_M3",
    "LOW_BAND_FRACTION",
    "LOW_BAND_RATIO_MAX",
    "MODEL_ERROR_REL",
    "NOISE_BAND_FRACTION",
    "RESIDUAL_NOISE_RATIO_MAX",
    "UNIT_CHECK_MIN_SNR",
    "UNIT_MASS_RATIO_MAX",
    "PlausibilityReport",
    "SensorNoise",
    "assess_plausibility",
    "estimate_sensor_noise",
    "minimum_mass_inertia_trace",
    "noise_gain",
    "predicted_residual_rms",
    "unit_diagnosis",
]

# -- named limits (this module's; see the module docstring) -------------------------------------------------

#: Residual RMS may exceed its sensor-noise prediction by at most this factor (per axis, on the whole band
#: and on the low band). A correct simulated log gives 0.9-1.4 (the A/D skew and the differentiation error
#: account for the excess); an unlogged hand shaking of 0.3 N / 3 mN m gives 3 (force) to 15 (torque) on
#: the whole band and more on the low band.
RESIDUAL_NOISE_RATIO_MAX = 3.0
#: The same for the low band (the whiteness test). A correct simulated log fitted without the A/D-skew
#: correction gives up to 3.5 there (the skew's error is low-frequency), with it at most 1.2; the unlogged
#: hand shaking of pid_hover.toml gives 40-70.
LOW_BAND_RATIO_MAX = 6.0
#: The low band of the whiteness test: residuals below this fraction of the prefilter cutoff.
LOW_BAND_FRACTION = 0.25
#: Model-error floor of the prediction: this fraction of each axis's wrench standard deviation.
MODEL_ERROR_REL = 0.01
#: The noise estimate uses pose content above this fraction of the Nyquist frequency.
NOISE_BAND_FRACTION = 0.6
#: Order of the high-pass filter of the noise estimate.
NOISE_FILTER_ORDER = 8
#: Mass from the hover force over mass from the force changes against the acceleration changes: outside
#: [1/x, x] the units of the positions, time or forces disagree (mm give 1000, a correct log 0.95-1.05).
UNIT_MASS_RATIO_MAX = 3.0
#: The mass-ratio unit check needs motion this many times above the acceleration noise (RMS ratio).
UNIT_CHECK_MIN_SNR = 3.0
#: Densest element (osmium), kg/m^3: bounds how little inertia a body of a given mass can have.
DENSITY_MAX_KG_M3 = 22_590.0

_AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
_UNITS = ("N", "N", "N", "N m", "N m", "N m")


@dataclass(frozen=True)
class SensorNoise:
    """White pose noise, standard deviation per axis.

    Attributes
    ----------
    position_m : float
        Position noise, m.
    attitude_rad : float
        Attitude noise (rotation-vector components), rad.
    source : str
        Where the figures come from (``"estimated from the log"``, ``"given"``).
    """

    position_m: float
    attitude_rad: float
    source: str

    def __post_init__(self) -> None:
        for name in ("position_m", "attitude_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"SensorNoise: {name} must be a finite number >= 0, got {v!r}")


@dataclass(frozen=True)
class PlausibilityReport:
    """The plausibility of an estimate (see the module docstring).

    Attributes
    ----------
    noise : SensorNoise
        The noise level used.
    observed_rms, predicted_rms : ndarray, shape (6,)
        Residual RMS per axis (fx, fy, fz in N; tx, ty, tz in N m) and its noise prediction.
    observed_low_rms, predicted_low_rms : ndarray, shape (6,)
        The same below ``LOW_BAND_FRACTION`` of the prefilter cutoff.
    problems : list of str
        Why the estimate is not to be trusted; empty when it is.
    """

    noise: SensorNoise
    observed_rms: np.ndarray
    predicted_rms: np.ndarray
    observed_low_rms: np.ndarray
    predicted_low_rms: np.ndarray
    problems: list[str] = field(default_factory=list)

    @property
    def trustworthy(self) -> bool:
        """No problem found."""
        return not self.problems

    @property
    def ratios(self) -> np.ndarray:
        """Observed over predicted residual RMS per axis (whole band)."""
        return np.asarray(self.observed_rms / self.predicted_rms)

    @property
    def low_band_ratios(self) -> np.ndarray:
        """Observed over predicted residual RMS per axis below the low band edge."""
        return np.asarray(self.observed_low_rms / self.predicted_low_rms)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary (SI; units under ``"units"``)."""
        return {
            "trustworthy": self.trustworthy,
            "problems": list(self.problems),
            "sensor_noise": {
                "position_m": self.noise.position_m,
                "attitude_rad": self.noise.attitude_rad,
                "source": self.noise.source,
            },
            "residual_rms": dict(zip(_AXES, map(float, self.observed_rms), strict=True)),
            "predicted_residual_rms": dict(zip(_AXES, map(float, self.predicted_rms), strict=True)),
            "residual_to_noise_ratio": dict(zip(_AXES, map(float, self.ratios), strict=True)),
            "low_band_residual_to_noise_ratio": dict(
                zip(_AXES, map(float, self.low_band_ratios), strict=True)
            ),
            "ratio_limit": RESIDUAL_NOISE_RATIO_MAX,
            "low_band_ratio_limit": LOW_BAND_RATIO_MAX,
            "units": {
                "residual_rms": "N (fx, fy, fz), N m (tx, ty, tz)",
                "position_m": "m",
                "attitude_rad": "rad",
            },
        }


# -- the noise path -----------------------------------------------------------------------------------------


def _prefilter_impulse(prefilter: FilterKind, rate_hz: float, cutoff_hz: float, length: int) -> np.ndarray:
    """Impulse response of the pose prefilter, centred (zero-phase) or causal, ``length`` samples."""
    import scipy.signal as sig  # on use: ~2 s of CPU to import

    x = np.zeros(length)
    if prefilter == "elliptic":
        x[length // 2] = 1.0
        return np.asarray(sig.sosfiltfilt(elliptic_prefilter(rate_hz, cutoff_hz), x))
    x[0] = 1.0
    if prefilter == "butterworth":
        return np.asarray(sig.sosfilt(butterworth_prefilter(rate_hz, cutoff_hz), x))
    return x


def _impulse_length(rate_hz: float, cutoff_hz: float) -> int:
    return int(min(8192, max(256, 40 * math.ceil(rate_hz / cutoff_hz))))


def noise_gain(
    prefilter: FilterKind,
    rate_hz: float,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    *,
    differences: int = 2,
    band_hz: float | None = None,
) -> float:
    """Variance gain of white noise through the prefilter and ``differences`` backward differences
    (unscaled: divide the output standard deviation by ``dt^differences`` yourself), optionally followed
    by a zero-phase low-pass at ``band_hz``.

    Parameters
    ----------
    prefilter : {"elliptic", "butterworth", "none"}
        The pose prefilter of the fit.
    rate_hz, cutoff_hz : float
        Sample rate and prefilter cutoff, Hz.
    differences : int
        2 for accelerations (central second difference), 0 for the pose itself.
    band_hz : float, optional
        Low-pass the result at this frequency (Hz; the low band of the whiteness test).

    Returns
    -------
    float
        ``sum h_k^2`` of the path's impulse response (output variance per unit input variance).
    """
    import scipy.signal as sig  # on use: ~2 s of CPU to import

    h = _prefilter_impulse(prefilter, rate_hz, cutoff_hz, _impulse_length(rate_hz, cutoff_hz))
    for _ in range(differences):
        h = np.diff(h, prepend=0.0)
    if band_hz is not None:
        h = np.asarray(sig.sosfiltfilt(_low_band_filter(rate_hz, band_hz), np.pad(h, h.size)))
    return float(np.sum(h**2))


def _low_band_filter(rate_hz: float, band_hz: float) -> np.ndarray:
    import scipy.signal as sig  # on use: ~2 s of CPU to import

    return np.asarray(sig.butter(4, band_hz, fs=rate_hz, output="sos"))


def estimate_sensor_noise(log: IdentificationLog) -> SensorNoise:
    """The pose noise of a log, from its content above ``NOISE_BAND_FRACTION`` of the Nyquist frequency.

    The body's motion is negligible there (see the module docstring); the RMS of each high-passed
    coordinate over the filter's noise gain is its noise standard deviation. The figures returned are
    the RMS over the three position axes (m) and the three rotation-vector axes (rad).
    """
    import scipy.signal as sig  # on use: ~2 s of CPU to import

    rate = log.rate_hz
    sos = np.asarray(
        sig.butter(
            NOISE_FILTER_ORDER, NOISE_BAND_FRACTION * rate / 2, btype="highpass", fs=rate, output="sos"
        )
    )
    q = batch_sign_continuous(np.array(log.attitude, dtype=float))
    phi = batch_log(batch_multiply(batch_conjugate(q[log.n_samples // 2])[None, :], q))
    pad = 3 * (2 * sos.shape[0] + 1)
    if log.n_samples <= 2 * pad + 8:
        return SensorNoise(0.0, 0.0, "log too short to estimate the noise")
    impulse = np.zeros(4 * pad + 64)
    impulse[impulse.size // 2] = 1.0
    gain = float(np.sum(sig.sosfiltfilt(sos, impulse) ** 2))
    out = []
    for x in (np.asarray(log.position, dtype=float), phi):
        hp = sig.sosfiltfilt(sos, x - x.mean(axis=0), axis=0)[pad:-pad]
        out.append(float(np.sqrt(np.mean(hp**2) / gain)))
    return SensorNoise(
        out[0], out[1], f"estimated from the log (pose content above {NOISE_BAND_FRACTION * rate / 2:.0f} Hz)"
    )


def _cross_rows(v: np.ndarray) -> np.ndarray:
    """Row sums of squares of the skew matrix ``[v x]``: ``(v_y^2 + v_z^2, ...)``."""
    v2 = v**2
    return np.array([v2[1] + v2[2], v2[0] + v2[2], v2[0] + v2[1]])


def predicted_residual_rms(
    theta: np.ndarray,
    noise: SensorNoise,
    *,
    prefilter: FilterKind,
    rate_hz: float,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    band_hz: float | None = None,
) -> np.ndarray:
    """Residual RMS per axis that the sensor noise alone gives a fit of ``theta`` (see the module
    docstring), N (fx, fy, fz) and N m (tx, ty, tz); without the model-error floor."""
    th = np.asarray(theta, dtype=float)
    m, h = th[0], th[1:4]
    J = np.array([[th[4], th[5], th[6]], [th[5], th[7], th[8]], [th[6], th[8], th[9]]])
    dt = 1.0 / rate_hz
    g2 = noise_gain(prefilter, rate_hz, cutoff_hz, differences=2, band_hz=band_hz)
    g0 = noise_gain(prefilter, rate_hz, cutoff_hz, differences=0, band_hz=band_hz)
    var_a = noise.position_m**2 * g2 / dt**4  # acceleration noise per axis, (m/s^2)^2
    var_w = noise.attitude_rad**2 * g2 / dt**4  # angular acceleration noise per axis, (rad/s^2)^2
    var_phi = noise.attitude_rad**2 * g0  # attitude noise after the prefilter, rad^2
    cross_h = _cross_rows(h)
    force = m**2 * var_a + cross_h * var_w + (m * GRAVITY) ** 2 * var_phi
    torque = cross_h * var_a + np.sum(J**2, axis=1) * var_w + cross_h * GRAVITY**2 * var_phi
    return np.sqrt(np.concatenate([force, torque]))


def residual_series(motion: Motion, theta: np.ndarray) -> np.ndarray:
    """Unweighted residuals ``wrench - A theta`` per sample, shape (M, 6), N and N m."""
    A = regressor_rows(motion.a_minus_g, motion.omega, motion.omega_dot)
    return np.asarray(motion.wrench - A @ np.asarray(theta, dtype=float))


def minimum_mass_inertia_trace(mass_kg: float) -> float:
    """The least trace of the inertia about the centre of mass a body of ``mass_kg`` can have (kg m^2):
    that of a uniform ball of density ``DENSITY_MAX_KG_M3``, ``(6/5) m R^2``."""
    radius = (3 * mass_kg / (4 * math.pi * DENSITY_MAX_KG_M3)) ** (1 / 3)
    return 1.2 * mass_kg * radius**2


def unit_diagnosis(
    log: IdentificationLog,
    motion: Motion,
    *,
    prefilter: FilterKind,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    noise: SensorNoise | None = None,
) -> str | None:
    """A unit check that needs no fit: the mass that holds the body up against gravity (mean force along the
    mean of ``a - g``) against the mass that relates the force changes to the acceleration changes.

    Positions in mm (or time in a wrong unit, or forces and positions scaled differently) make the two
    disagree by the unit's factor, while a wrench in the wrong unit alone scales both (the density test of
    :func:`assess_plausibility` catches that). Used as a diagnosis when a fit is refused (poor excitation,
    implausible residuals), so that wrong units are named as such.

    Returns
    -------
    str or None
        The reason, when the ratio lies outside ``[1 / UNIT_MASS_RATIO_MAX, UNIT_MASS_RATIO_MAX]`` and the
        motion is ``UNIT_CHECK_MIN_SNR`` times above the acceleration noise; else ``None``.
    """
    u = np.asarray(motion.a_minus_g, dtype=float)
    f = np.asarray(motion.wrench[:, :3], dtype=float)
    if u.shape[0] < 2 or not (np.all(np.isfinite(u)) and np.all(np.isfinite(f))):
        return None
    ubar, fbar = u.mean(axis=0), f.mean(axis=0)
    du, df = u - ubar, f - fbar
    s_uu = float(np.sum(du * du))
    if not (ubar @ ubar > 0 and s_uu > 0):
        return None
    noise = estimate_sensor_noise(log) if noise is None else noise
    g2 = noise_gain(prefilter, log.rate_hz, cutoff_hz, differences=2)
    acc_noise_var = 3 * noise.position_m**2 * g2 * log.rate_hz**4
    if s_uu / u.shape[0] < UNIT_CHECK_MIN_SNR**2 * acc_noise_var:
        return None
    m_static = float(fbar @ ubar / (ubar @ ubar))
    m_dynamic = float(np.sum(df * du) / s_uu)
    if m_static <= 0 or m_dynamic <= 0:
        ratio = math.inf
    else:
        ratio = max(m_static / m_dynamic, m_dynamic / m_static)
    if ratio <= UNIT_MASS_RATIO_MAX:
        return None
    return (
        "the units look inconsistent: the mean force against gravity implies a mass of "
        f"{m_static:.4g} kg, the force changes against the measured accelerations {m_dynamic:.4g} kg "
        f"(ratio {m_static / m_dynamic:.3g} where 1 is expected; limit {UNIT_MASS_RATIO_MAX:g}): are the "
        "positions in m, the time in s and the forces in N? (positions in mm give 1000)"
    )


def _physics_problems(r: IdentificationResult) -> list[str]:
    th = r.theta
    if not (np.all(np.isfinite(th)) and np.all(np.isfinite(r.std_error))):
        return ["the estimate or its standard errors are not finite numbers (overflow in the fit)"]
    problems: list[str] = []
    m = r.mass
    if m > 0:
        c = th[1:4] / m
        tr_com = float(np.trace(r.inertia) - 2 * m * c @ c)
        need = minimum_mass_inertia_trace(m)
        if tr_com < need:
            problems.append(
                f"mass {m:.6g} kg with an inertia trace of {tr_com * 1e3:.4g} g m^2 about its centre of mass "
                f"is impossible for any material (it needs at least {need * 1e3:.4g} g m^2 even at "
                f"{DENSITY_MAX_KG_M3 / 1e3:.1f} g/cm^3): check the log's units (forces N, torques N m, "
                "positions m, time s; forces in mN give a mass 1000 times too large)"
            )
    if r.solver_status and r.solver_status != "optimal":
        problems.append(
            f"the consistent least-squares solver (Clarabel) reports {r.solver_status!r}, not an accurate "
            "optimum"
        )
    if not r.physically_consistent:
        problems.append(
            f"the estimate is not physically consistent (mass {m:.6g} kg; its pseudo-inertia is not positive "
            "definite: no mass distribution has these parameters)"
        )
    return problems


def assess_plausibility(
    log: IdentificationLog,
    motion: Motion,
    result: IdentificationResult,
    *,
    prefilter: FilterKind,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    noise: SensorNoise | None = None,
) -> PlausibilityReport:
    """Test an estimate against the log's sensor noise and against physics (see the module docstring).

    Parameters
    ----------
    log : IdentificationLog
        The log the fit used.
    motion : Motion
        The motion terms the fit used (same prefilter and cutoff).
    result : IdentificationResult
        The estimate.
    prefilter : {"elliptic", "butterworth", "none"}
        The prefilter of the fit.
    cutoff_hz : float
        Its cutoff, Hz.
    noise : SensorNoise, optional
        The sensor's noise; estimated from the log (:func:`estimate_sensor_noise`) when omitted.

    Returns
    -------
    PlausibilityReport
        ``problems`` lists every reason not to trust the estimate (empty: trustworthy).
    """
    import scipy.signal as sig  # on use: ~2 s of CPU to import

    noise = estimate_sensor_noise(log) if noise is None else noise
    nan6 = np.full(6, math.nan)
    physics = _physics_problems(result)
    if not np.all(np.isfinite(result.theta)):
        return PlausibilityReport(noise, nan6, nan6, nan6, nan6, physics)
    rate = log.rate_hz
    with np.errstate(over="ignore", invalid="ignore"):
        e = residual_series(motion, result.theta)
        floor = MODEL_ERROR_REL * np.std(motion.wrench, axis=0)
        pred = np.hypot(
            predicted_residual_rms(
                result.theta, noise, prefilter=prefilter, rate_hz=rate, cutoff_hz=cutoff_hz
            ),
            floor,
        )
        band = LOW_BAND_FRACTION * cutoff_hz
        pred_low = np.hypot(
            predicted_residual_rms(
                result.theta, noise, prefilter=prefilter, rate_hz=rate, cutoff_hz=cutoff_hz, band_hz=band
            ),
            floor,
        )
        obs = np.sqrt(np.mean(e**2, axis=0))
        e_low = sig.sosfiltfilt(_low_band_filter(rate, band), e, axis=0)
        obs_low = np.sqrt(np.mean(e_low**2, axis=0))
    problems = list(physics)
    if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(pred))):
        problems.append("the residuals are not finite numbers (overflow in the fit)")
        return PlausibilityReport(noise, obs, pred, obs_low, pred_low, problems)
    for label, rows in (("force", slice(0, 3)), ("torque", slice(3, 6))):
        for what, o, p, limit in (
            ("residual", obs, pred, RESIDUAL_NOISE_RATIO_MAX),
            ("low-frequency residual", obs_low, pred_low, LOW_BAND_RATIO_MAX),
        ):
            ratio = o[rows] / p[rows]
            worst = int(np.argmax(ratio))
            if ratio[worst] > limit:
                i = rows.start + worst
                problems.append(
                    f"{label} {what} {ratio[worst]:.3g} times the noise prediction ({_AXES[i]} "
                    f"{o[i]:.3g} {_UNITS[i]} RMS against {p[i]:.3g} {_UNITS[i]} predicted from sensor "
                    f"noise {noise.position_m * 1e6:.3g} um and {noise.attitude_rad * 1e6:.3g} urad, "
                    f"{noise.source}; "
                    f"limit {limit:g}): is an external wrench missing from the log, or are the units wrong?"
                )
                break
    if problems and prefilter == "none" and not physics:
        problems.append(
            "without a prefilter the sensor noise in the differentiated poses biases least squares (errors "
            "in the regressor, thesis Table 2.8): use the elliptic or Butterworth prefilter"
        )
    if problems:
        units = unit_diagnosis(log, motion, prefilter=prefilter, cutoff_hz=cutoff_hz, noise=noise)
        if units:
            problems.insert(0, units)
    return PlausibilityReport(noise, obs, pred, obs_low, pred_low, problems)
