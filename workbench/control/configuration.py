"""RCC controller configurations (``models/control/*.toml``): differentiator, actuator limits, the
configuration itself and its reader :func:`load_control_config`."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from workbench.control.gains import RCCGains
from workbench.control.law import pack_params
from workbench.core.model_files import (
    ModelFileError,
    get_bool,
    get_float,
    get_int,
    get_str,
    get_vector,
    read_toml,
    require_keys,
)
from workbench.core.units import CM, GRAVITY
from workbench.estimation.contact_band_observer import ContactBandConfig, load_contact_band_config
from workbench.estimation.observers import EstimatorConfig, load_observer_config
from workbench.model.actuation import ActuationModel, load_actuation
from workbench.model.quaternion import rotation_matrix
from workbench.model.rigid_body import FlotorParams, load_flotor

__all__ = [
    "OBSERVER_SOURCES",
    "STEP_VELOCITY_SOURCES",
    "VELOCITY_SOURCES",
    "DifferentiatorConfig",
    "RCCConfig",
    "WrenchLimits",
    "load_control_config",
    "resolve_relative",
]

#: Where the controller's velocities come from (see :mod:`workbench.control.step`); the sources the linear
#: analysis (:mod:`workbench.control.linear_analysis`) and the RCC study cover.
VELOCITY_SOURCES = ("true", "differentiated", "observer", "output_corrected", "input_corrected")
#: Every velocity source of the controller step: :data:`VELOCITY_SOURCES` and ``contact_band`` (the
#: contact-band observer of :mod:`workbench.estimation.contact_band_observer`, a steady-state Kalman design;
#: simulated and generated as C, not in the linear analysis).
STEP_VELOCITY_SOURCES = (*VELOCITY_SOURCES, "contact_band")
#: The velocity sources that run an observer (they need ``RCCConfig.observer``).
OBSERVER_SOURCES = ("observer", "output_corrected", "input_corrected")


@dataclass(frozen=True)
class DifferentiatorConfig:
    """Backward difference of the pose through a discrete Butterworth low-pass (``scipy.signal.butter``).

    Attributes
    ----------
    order : int
        Filter order (>= 1).
    cutoff_hz : float
        Cut-off frequency, Hz (below Nyquist).
    """

    order: int = 2
    cutoff_hz: float = 100.0

    def __post_init__(self) -> None:
        if not (isinstance(self.order, int) and self.order >= 1):
            raise ValueError(f"differentiator: order must be an integer >= 1, got {self.order!r}")
        if not (np.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
            raise ValueError(f"differentiator: cutoff_hz must be > 0, got {self.cutoff_hz!r}")

    def state_space(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Discrete (A, B, C, D) of one channel at ``rate_hz``."""
        import scipy.signal  # on use: ~2 s of CPU to import

        if not self.cutoff_hz < rate_hz / 2:
            raise ValueError(
                f"differentiator: cutoff_hz {self.cutoff_hz} must be below the Nyquist frequency "
                f"{rate_hz / 2}"
            )
        z, p, k = scipy.signal.butter(self.order, self.cutoff_hz, fs=rate_hz, output="zpk")
        with warnings.catch_warnings():
            # zpk2ss passes through a transfer function whose tiny numerator terms scipy flags; the
            # realisation is checked against the filter's DC gain below.
            warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
            warnings.simplefilter("ignore", RuntimeWarning)
            A, B, C, D = scipy.signal.zpk2ss(z, p, k)
        dc = (C @ np.linalg.solve(np.eye(len(A)) - A, B) + D).item()
        if not abs(dc - 1) < 1e-9:
            raise ValueError(f"differentiator: filter realisation has DC gain {dc}, expected 1")
        return np.asarray(A), np.asarray(B), np.asarray(C), np.asarray(D)


@dataclass(frozen=True)
class WrenchLimits:
    """Actuator limits: coil currents through an :class:`ActuationModel`, or wrench magnitudes.

    Attributes
    ----------
    actuation : ActuationModel or None
        When given, limits are per-coil currents.
    force_N, torque_Nm : float
        Otherwise, limits on ``|f|`` (N) and ``|tau|`` (N m).
    """

    actuation: ActuationModel | None = None
    force_N: float = np.inf
    torque_Nm: float = np.inf

    def usage(self, wrench: np.ndarray) -> np.ndarray:
        """Fraction of each limit used by each wrench (rows): coils, or ``(|f|, |tau|)``."""
        W = np.atleast_2d(np.asarray(wrench, dtype=float))
        if self.actuation is not None:
            I = W @ self.actuation.inverse.T
            return np.abs(I) / self.actuation.current_limits
        return np.column_stack(
            [
                np.linalg.norm(W[:, :3], axis=1) / self.force_N,
                np.linalg.norm(W[:, 3:], axis=1) / self.torque_Nm,
            ]
        )

    @property
    def channel_names(self) -> tuple[str, ...]:
        """Names of the limited quantities."""
        if self.actuation is not None:
            return tuple(f"coil {c.name} current" for c in self.actuation.coils)
        return ("|force|", "|torque|")


@dataclass(frozen=True)
class RCCConfig:
    """An RCC controller configuration (``models/control/*.toml``; read with :func:`load_control_config`).

    Attributes
    ----------
    name : str
    model : FlotorParams
        The controller's own (identified) model, used by the law and the observers.
    remote_centre : ndarray (3,)
        ``r_R`` in the body frame, m.
    gains : RCCGains
    velocity_source : str
        One of :data:`STEP_VELOCITY_SOURCES`.
    position_ref : ndarray (3,)
        Reference position of the flotor origin, m (the remote-centre reference is ``p_ref + R_ref r_R``).
    attitude_ref : ndarray (4,)
    rate_hz : float
    computation_delay : bool
        One sample of delay between measurement and command (the analysis assumes the same).
    differentiator : DifferentiatorConfig
    observer : EstimatorConfig or None
        Required for the observer sources.
    contact_band : ContactBandConfig or None
        Required for the ``contact_band`` source (the ``[contact_band]`` table of the observer file); its
        Kalman gains are designed for ``model`` and the sensor noise and quantisation below.
    limits : WrenchLimits
    saturate_currents : bool
        Clip each coil current at its limit (the amplifier's saturation) before applying the command:
        ``wrench = B clip(B^-1 wrench_law)``. Needs ``limits.actuation``. The linear analysis is at hover,
        inside the limits, where this has no effect.
    design_deflection_m, design_rotation_rad : float
        Static excursions the controller must hold within the actuator limits (``check``).
    plant : FlotorParams
        The plant the check linearises (default: the model).
    position_noise_m, attitude_noise_rad, position_quantum_m, attitude_quantum_rad : float
        Sensor noise and quantisation used by the check (noise figures of the simulated sensor).
    gravity_m_s2 : float
    substeps : int
        RK4 substeps of the plant in the sampled analysis.
    """

    name: str
    model: FlotorParams
    remote_centre: np.ndarray
    gains: RCCGains
    velocity_source: str = "output_corrected"
    position_ref: np.ndarray = field(default_factory=lambda: np.zeros(3))
    attitude_ref: np.ndarray = field(default_factory=lambda: np.array([1.0, 0, 0, 0]))
    rate_hz: float = 500.0
    computation_delay: bool = True
    differentiator: DifferentiatorConfig = field(default_factory=DifferentiatorConfig)
    observer: EstimatorConfig | None = None
    contact_band: ContactBandConfig | None = None
    limits: WrenchLimits = field(default_factory=WrenchLimits)
    saturate_currents: bool = False
    design_deflection_m: float = 1e-3
    design_rotation_rad: float = 0.01
    plant: FlotorParams | None = None
    position_noise_m: float = 1e-6
    attitude_noise_rad: float = 1e-5
    position_quantum_m: float = 3.05e-7
    attitude_quantum_rad: float = 3.05e-6
    gravity_m_s2: float = GRAVITY
    substeps: int = 4

    def __post_init__(self) -> None:
        src = f"RCCConfig {self.name}"
        if self.velocity_source not in STEP_VELOCITY_SOURCES:
            raise ValueError(
                f"{src}: velocity_source must be one of {STEP_VELOCITY_SOURCES}, got {self.velocity_source!r}"
            )
        if self.velocity_source == "contact_band" and self.contact_band is None:
            raise ValueError(f"{src}: velocity_source 'contact_band' needs a contact-band configuration")
        if self.contact_band is not None and abs(self.contact_band.rate_hz - self.rate_hz) > 1e-9:
            raise ValueError(
                f"{src}: the contact-band observer runs at {self.contact_band.rate_hz} Hz but the controller "
                f"at {self.rate_hz} Hz"
            )
        if self.velocity_source in OBSERVER_SOURCES and self.observer is None:
            raise ValueError(
                f"{src}: velocity_source {self.velocity_source!r} needs an observer configuration"
            )
        r = np.asarray(self.remote_centre, dtype=float)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise ValueError(f"{src}: remote centre must be 3 finite numbers (m), got {self.remote_centre!r}")
        if abs(np.linalg.norm(self.attitude_ref) - 1) > 1e-6:
            raise ValueError(f"{src}: attitude_ref must be a unit quaternion, got {self.attitude_ref!r}")
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"{src}: rate_hz must be > 0, got {self.rate_hz!r}")
        if self.observer is not None and abs(self.observer.rate_hz - self.rate_hz) > 1e-9:
            raise ValueError(
                f"{src}: the observer runs at {self.observer.rate_hz} Hz but the controller at "
                f"{self.rate_hz} Hz"
            )
        if self.substeps < 1:
            raise ValueError(f"{src}: substeps must be >= 1, got {self.substeps}")
        if self.saturate_currents and self.limits.actuation is None:
            raise ValueError(f"{src}: saturate_currents needs coil current limits (limits.actuation)")

    @property
    def true_plant(self) -> FlotorParams:
        """The plant of the analysis (the model unless a plant was given)."""
        return self.model if self.plant is None else self.plant

    @property
    def remote_centre_ref(self) -> np.ndarray:
        """Reference position of the remote centre, inertial m."""
        return (
            np.asarray(self.position_ref)
            + np.asarray(rotation_matrix(self.attitude_ref)) @ self.remote_centre
        )

    @property
    def params(self) -> np.ndarray:
        """The law parameters (:func:`pack_params`)."""
        return pack_params(self.remote_centre, self.gains)

    def with_changes(self, **changes: Any) -> RCCConfig:
        """A validated copy with fields replaced."""
        return replace(self, **changes)


def resolve_relative(path: Path, ref: str) -> Path:
    """``ref`` (a file named in the file ``path``) resolved against the directory of ``path``."""
    return (path.parent / ref).resolve()


#: Largest magnitude of a stiffness entry in [gains] (N/m or N m/rad): far above any flotor's (the thesis uses
#: up to 8000 N/m), low enough that the closed loop's linear algebra stays well conditioned.
GAIN_ENTRY_MAX = 1e8


def _gain_entry(t: dict[str, Any], key: str, path: Path) -> np.ndarray:
    v = t.get(key)
    if isinstance(v, list) and len(v) == 3 and all(isinstance(r, list) for r in v):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ModelFileError(f"{path}: [gains] {key}: expected 3 rows of 3 numbers, got {v!r}") from None
        if a.shape != (3, 3) or not np.all(np.isfinite(a)):
            raise ModelFileError(f"{path}: [gains] {key}: expected 3 rows of 3 finite numbers, got {v!r}")
    else:
        a = get_vector(t, key, 3, path=path, name="gains")
    if np.abs(a).max() > GAIN_ENTRY_MAX:
        # beyond any physical stiffness: the linear analysis would only meet an ill-conditioned system
        raise ModelFileError(
            f"{path}: [gains] {key}: entries must be at most {GAIN_ENTRY_MAX:g} in magnitude, "
            f"got {repr(v)[:120]}"
        )
    return a


def load_control_config(path: str | Path) -> RCCConfig:
    """Read an RCC configuration (format: ``models/control/README`` in :mod:`workbench.cli.control`).

    Tables: ``[controller]`` (name, model, remote_centre_cm, velocity_source, position_ref_m, attitude_ref,
    rate_hz, computation_delay, observers), ``[gains]`` (position_stiffness_N_m, position_damping_ratio,
    attitude_stiffness_Nm_rad, attitude_damping_ratio; stiffnesses as 3 numbers or 3 rows of 3),
    ``[differentiator]`` (order, cutoff_hz), ``[limits]`` (actuation or force_N/torque_Nm,
    saturate_currents, design_deflection_m, design_rotation_rad), ``[analysis]`` (plant, noise and
    quantisation, substeps).
    Errors name the file, table and field.
    """
    path = Path(path)
    doc = read_toml(path)
    require_keys(
        doc,
        path=path,
        name="",
        required=("controller", "gains"),
        optional=("differentiator", "limits", "analysis"),
    )
    c = doc["controller"]
    require_keys(
        c,
        path=path,
        name="controller",
        required=("name", "model", "remote_centre_cm", "velocity_source"),
        optional=(
            "type",
            "description",
            "position_ref_m",
            "attitude_ref",
            "rate_hz",
            "computation_delay",
            "observers",
            "gravity_m_s2",
        ),
    )
    if "type" in c:
        get_str(c, "type", path=path, name="controller", choices=("rcc",))
    model = load_flotor(resolve_relative(path, get_str(c, "model", path=path, name="controller")))
    source = get_str(c, "velocity_source", path=path, name="controller", choices=STEP_VELOCITY_SOURCES)
    rate = get_float(c, "rate_hz", path=path, name="controller", default=500.0, positive=True)
    observer = None
    contact_band = None
    if "observers" in c:
        obs_path = resolve_relative(path, get_str(c, "observers", path=path, name="controller"))
        observer = load_observer_config(obs_path)
        if source == "contact_band":
            contact_band = load_contact_band_config(obs_path)
    elif source in (*OBSERVER_SOURCES, "contact_band"):
        raise ModelFileError(
            f"{path}: [controller] observers: missing (velocity_source {source!r} needs an observer file)"
        )
    q_ref = get_vector(c, "attitude_ref", 4, path=path, name="controller", default=(1, 0, 0, 0))
    if abs(np.linalg.norm(q_ref) - 1) > 1e-6:
        raise ModelFileError(
            f"{path}: [controller] attitude_ref: expected a unit quaternion, got {q_ref.tolist()}"
        )

    g = doc["gains"]
    require_keys(
        g,
        path=path,
        name="gains",
        required=("position_stiffness_N_m", "attitude_stiffness_Nm_rad"),
        optional=("position_damping_ratio", "attitude_damping_ratio", "rule"),
    )
    try:
        gains = RCCGains.from_stiffness(
            model,
            _gain_entry(g, "position_stiffness_N_m", path),
            _gain_entry(g, "attitude_stiffness_Nm_rad", path),
            get_float(g, "position_damping_ratio", path=path, name="gains", default=0.7, positive=True),
            get_float(g, "attitude_damping_ratio", path=path, name="gains", default=0.7, positive=True),
            source=f"{path}: [gains]",
        )
    except ModelFileError:
        raise
    except ValueError as exc:
        raise ModelFileError(str(exc)) from None

    d = doc.get("differentiator", {})
    require_keys(d, path=path, name="differentiator", required=(), optional=("order", "cutoff_hz"))
    try:
        diff = DifferentiatorConfig(
            get_int(d, "order", path=path, name="differentiator", default=2, minimum=1),
            get_float(d, "cutoff_hz", path=path, name="differentiator", default=100.0, positive=True),
        )
        diff.state_space(rate)
    except ModelFileError:
        raise
    except ValueError as exc:
        raise ModelFileError(f"{path}: [differentiator] {exc}") from None

    lim = doc.get("limits", {})
    require_keys(
        lim,
        path=path,
        name="limits",
        required=(),
        optional=(
            "actuation",
            "force_N",
            "torque_Nm",
            "design_deflection_m",
            "design_rotation_rad",
            "saturate_currents",
        ),
    )
    if "actuation" in lim and ("force_N" in lim or "torque_Nm" in lim):
        raise ModelFileError(f"{path}: [limits]: give either actuation or force_N/torque_Nm, not both")
    if "actuation" in lim:
        limits = WrenchLimits(
            actuation=load_actuation(
                resolve_relative(path, get_str(lim, "actuation", path=path, name="limits"))
            )
        )
    else:
        limits = WrenchLimits(
            force_N=get_float(lim, "force_N", path=path, name="limits", default=np.inf, positive=True),
            torque_Nm=get_float(lim, "torque_Nm", path=path, name="limits", default=np.inf, positive=True),
        )

    an = doc.get("analysis", {})
    keys = ("position_noise_m", "attitude_noise_rad", "position_quantum_m", "attitude_quantum_rad")
    require_keys(an, path=path, name="analysis", required=(), optional=("plant", "substeps", *keys))
    plant = (
        load_flotor(resolve_relative(path, get_str(an, "plant", path=path, name="analysis")))
        if "plant" in an
        else None
    )
    defaults = {
        "position_noise_m": 1e-6,
        "attitude_noise_rad": 1e-5,
        "position_quantum_m": 3.05e-7,
        "attitude_quantum_rad": 3.05e-6,
    }
    noise = {
        k: get_float(an, k, path=path, name="analysis", default=defaults[k], nonnegative=True) for k in keys
    }
    try:
        return RCCConfig(
            name=get_str(c, "name", path=path, name="controller"),
            model=model,
            remote_centre=get_vector(c, "remote_centre_cm", 3, path=path, name="controller") * CM,
            gains=gains,
            velocity_source=source,
            position_ref=get_vector(c, "position_ref_m", 3, path=path, name="controller", default=(0, 0, 0)),
            attitude_ref=q_ref,
            rate_hz=rate,
            computation_delay=get_bool(c, "computation_delay", path=path, name="controller", default=True),
            differentiator=diff,
            observer=observer,
            contact_band=contact_band,
            limits=limits,
            design_deflection_m=get_float(
                lim, "design_deflection_m", path=path, name="limits", default=1e-3, nonnegative=True
            ),
            saturate_currents=get_bool(lim, "saturate_currents", path=path, name="limits", default=False),
            design_rotation_rad=get_float(
                lim, "design_rotation_rad", path=path, name="limits", default=0.01, nonnegative=True
            ),
            plant=plant,
            gravity_m_s2=get_float(
                c, "gravity_m_s2", path=path, name="controller", default=GRAVITY, nonnegative=True
            ),
            substeps=get_int(an, "substeps", path=path, name="analysis", default=4, minimum=1),
            **noise,
        )
    except ModelFileError:
        raise
    except ValueError as exc:
        raise ModelFileError(f"{path}: {exc}") from None
