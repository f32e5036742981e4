"""The closed-loop 500 Hz simulator: continuous plant, sampled controller, sensor and environment.

One control update is one CasADi function of the whole loop — measurement, controller, zero-order hold
(with an optional one-sample computation delay), RK4 integration of the plant over the interval with the
environment wrench and contact — and a run is that function accumulated over time with
:meth:`casadi.Function.mapaccum`, in chunks (a progress bar shows them on long runs). Random inputs (sensor
noise, excitation) are drawn beforehand from generators seeded by the scenario, so a run is deterministic.

Timing (the rig convention of the equation key): row ``k`` of the result pairs the state and the
measurement at ``t_k = k / rate`` with the wrench applied over ``[t_k, t_(k+1))``.
"""

from __future__ import annotations

import csv
import hashlib
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from tqdm import tqdm

from workbench.core.compiled import TieredFunction, compile_function
from workbench.core.errors import BadInputError, UntrustworthyResultError
from workbench.core.file_checks import atomic_writer, write_npz_atomic
from workbench.model.controller import ControllerModel, zero_controller
from workbench.model.environment import ContactPlane, WrenchSource, contact_wrench
from workbench.model.plant import N_STATE, hermite, rk4_substep, state_derivative
from workbench.model.rigid_body import FlotorParams
from workbench.model.sensor import SKEW_OFFSETS_S, SensorModel

__all__ = [
    "Excitation",
    "InitialState",
    "Scenario",
    "SensorModel",
    "SimulationDivergedError",
    "SimulationResult",
    "Simulator",
    "build_step",
    "load_scenario",
    "simulate",
]

log = logging.getLogger(__name__)

#: Steps per mapaccum chunk: long enough to amortise the call, short enough for a live progress bar.
CHUNK_STEPS = 2500
#: Runs longer than this (steps) show a progress bar.
PROGRESS_MIN_STEPS = 50_000
#: Signals every simulation result file must hold (what ``workbench summary`` and the studies read).
RESULT_SIGNALS = ("t", "position", "attitude", "wrench_applied")
#: Metadata keys every simulation result file must hold.
RESULT_METADATA = ("rate_hz", "seed", "controller")


class SimulationDivergedError(UntrustworthyResultError, FloatingPointError):
    """A run produced non-finite signals (exit status 3); a ``FloatingPointError`` for older callers."""


@dataclass(frozen=True)
class InitialState:
    """Initial plant state: inertial position (m) and velocity (m/s), attitude, body rates (rad/s)."""

    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    attitude: np.ndarray = field(default_factory=lambda: np.array([1.0, 0, 0, 0]))
    omega_body: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        for name, n in (("position", 3), ("velocity", 3), ("attitude", 4), ("omega_body", 3)):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise ValueError(
                    f"InitialState: {name} must be {n} finite numbers, got {getattr(self, name)!r}"
                )
        qn = np.linalg.norm(self.attitude)
        if abs(qn - 1) > 1e-6:
            raise ValueError(f"InitialState: attitude must be a unit quaternion, |q| = {qn}")

    @property
    def vector(self) -> np.ndarray:
        """The 13-vector plant state."""
        q = np.asarray(self.attitude, dtype=float)
        return np.concatenate([self.position, self.velocity, q / np.linalg.norm(q), self.omega_body])


@dataclass(frozen=True)
class Excitation:
    """Filtered pseudo-random binary wrench on all six axes (2.5.2), added to the applied wrench.

    ``force_point_m`` (body frame, m) is where the excitation force acts: the logged wrench about the
    origin then carries its moment ``r x f`` as well. At the origin (the default) a force on a body whose
    centre of mass is off the origin also turns it; at an estimate of the centre of mass (a first
    identification pass) it mostly translates the body, so larger forces fit the same attitude budget.
    """

    amplitude_force_N: float
    amplitude_torque_Nm: float
    cutoff_hz: float
    seed: int = 0
    force_point_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not (self.amplitude_force_N >= 0 and self.amplitude_torque_Nm >= 0 and self.cutoff_hz > 0):
            raise ValueError("Excitation: amplitudes must be >= 0 and cutoff_hz > 0")
        r = np.asarray(self.force_point_m, dtype=float)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise ValueError(
                f"Excitation: force_point_m must be 3 finite numbers (m), got {self.force_point_m!r}"
            )

    def samples(self, n: int, rate_hz: float) -> np.ndarray:
        """The excitation wrench (body frame, about the origin) for ``n`` updates, shape ``(n, 6)``."""
        from workbench.simulation.excitation import prbs_wrench  # the identification design of Chapter 2

        rng = np.random.default_rng(self.seed)
        w = np.asarray(
            prbs_wrench(rng, n, rate_hz, self.amplitude_force_N, self.amplitude_torque_Nm, self.cutoff_hz),
            dtype=float,
        ).copy()
        w[:, 3:] += np.cross(np.asarray(self.force_point_m, dtype=float), w[:, :3])
        return w


@dataclass(frozen=True)
class Scenario:
    """Everything that defines one simulation run (build from TOML with :func:`load_scenario`).

    Attributes
    ----------
    name : str
    duration_s : float
        Simulated time, s.
    flotor : FlotorParams
        The true plant.
    controller : ControllerModel
    rate_hz : float
        Control rate (500 Hz in the thesis).
    substeps : int
        RK4 substeps per control interval (besides the A/D-skew substeps).
    computation_delay : bool
        Apply each command one interval late.
    seed : int
        Seed of the sensor noise.
    gravity_m_s2 : float
        Magnitude of gravity along inertial -z (0 for free tumbling).
    initial : InitialState
    sensor : SensorModel
    environment : tuple of WrenchSource
        Open-loop environment wrenches (summed).
    contact : ContactPlane or None
    excitation : Excitation or None
    """

    name: str
    duration_s: float
    flotor: FlotorParams
    controller: ControllerModel = field(default_factory=zero_controller)
    rate_hz: float = 500.0
    substeps: int = 4
    computation_delay: bool = False
    seed: int = 0
    gravity_m_s2: float = 9.81
    initial: InitialState = field(default_factory=InitialState)
    sensor: SensorModel = field(default_factory=SensorModel)
    environment: tuple[WrenchSource, ...] = ()
    contact: ContactPlane | None = None
    excitation: Excitation | None = None

    def __post_init__(self) -> None:
        if not self.duration_s > 0:
            raise ValueError(f"Scenario {self.name}: duration_s must be > 0, got {self.duration_s}")
        if not self.rate_hz > 0:
            raise ValueError(f"Scenario {self.name}: rate_hz must be > 0, got {self.rate_hz}")
        if self.substeps < 1:
            raise ValueError(f"Scenario {self.name}: substeps must be >= 1, got {self.substeps}")
        if self.sensor.ad_skew and max(SKEW_OFFSETS_S) >= 1.0 / self.rate_hz:
            raise ValueError(
                f"Scenario {self.name}: the A/D skew window ({max(SKEW_OFFSETS_S) * 1e6:.0f} us) "
                f"must be shorter than the control interval"
            )

    @property
    def n_steps(self) -> int:
        """Number of control updates."""
        return round(self.duration_s * self.rate_hz)

    def substep_times(self) -> np.ndarray:
        """Substep boundaries within one control interval, s from its start."""
        T = 1.0 / self.rate_hz
        if not self.sensor.ad_skew:
            return np.linspace(0.0, T, self.substeps + 1)
        # The skew window is one substep of its own, sampled by dense output (see build_step).
        skew_start = T - max(SKEW_OFFSETS_S)
        return np.concatenate([np.linspace(0.0, skew_start, self.substeps + 1), [T]])


@dataclass(frozen=True)
class SimulationResult:
    """Signals of a run, one row per control update (timing: see :mod:`workbench.simulation.simulate`)."""

    scenario: str
    signals: dict[str, np.ndarray]
    metadata: dict[str, Any]

    @property
    def t(self) -> np.ndarray:
        """Sample times, s."""
        return self.signals["t"]

    def to_npz(self, path: str | Path) -> Path:
        """Write every signal and the metadata (as JSON) to an ``.npz`` file, atomically (a temporary file
        in the same directory, synced, then renamed: never a half-written result under the final name).

        Raises
        ------
        BadInputError
            The file system refused the write (disk full, permission), naming the path.
        """
        path = Path(path).with_suffix(".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, Any] = {"metadata": np.array(json.dumps(self.metadata)), **self.signals}
        return write_npz_atomic(path, arrays)

    def to_csv(self, path: str | Path) -> Path:
        """Write every signal as columns ``name`` or ``name_i`` to a CSV file with a header, atomically.

        Raises
        ------
        BadInputError
            The file system refused the write (disk full, permission), naming the path.
        """
        path = Path(path).with_suffix(".csv")
        path.parent.mkdir(parents=True, exist_ok=True)
        cols, header = [], []
        for name, v in self.signals.items():
            a = v.reshape(len(v), -1)
            cols.append(a)
            header += (
                [name] if a.shape[1] == 1 and v.ndim == 1 else [f"{name}_{i}" for i in range(a.shape[1])]
            )
        data = np.hstack(cols)
        with atomic_writer(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(data.tolist())
        return path

    @classmethod
    def from_npz(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`to_npz`.

        Raises
        ------
        BadInputError
            Naming the file and what is wrong: not an NPZ archive, pickled (object) arrays, no or malformed
            ``metadata``, a missing signal (:data:`RESULT_SIGNALS`) or metadata key
            (:data:`RESULT_METADATA`), signals of different lengths or non-numeric signals.
        """
        import zipfile

        path = Path(path)
        if not zipfile.is_zipfile(path):
            raise BadInputError(
                f"{path}: not an .npz (zip) archive; expected a result written by 'workbench simulate'"
            )
        try:
            with np.load(path, allow_pickle=False) as z:
                if not hasattr(z, "files"):
                    raise BadInputError(
                        f"{path}: not an .npz archive (a single array); expected a result "
                        "written by 'workbench simulate'"
                    )
                if "metadata" not in z.files:
                    raise BadInputError(
                        f"{path}: no 'metadata' entry; not a result written by 'workbench simulate'"
                    )
                meta_text = str(z["metadata"])
                signals = {k: z[k] for k in z.files if k != "metadata"}
        except BadInputError:
            raise
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
            raise BadInputError(f"{path}: not a readable .npz simulation result: {exc}") from None
        try:
            meta = json.loads(meta_text)
        except json.JSONDecodeError as exc:
            raise BadInputError(f"{path}: entry 'metadata' is not JSON: {exc}") from None
        if not isinstance(meta, dict):
            raise BadInputError(f"{path}: entry 'metadata' must be a JSON object")
        missing = [k for k in RESULT_SIGNALS if k not in signals]
        if missing:
            raise BadInputError(
                f"{path}: missing signal(s) {', '.join(missing)}; a simulation result holds "
                f"{', '.join(RESULT_SIGNALS)} and more"
            )
        missing = [k for k in RESULT_METADATA if k not in meta]
        if missing:
            raise BadInputError(f"{path}: metadata lacks {', '.join(missing)}")
        n = None
        for k, v in signals.items():
            if v.dtype.kind not in "fiub" or v.ndim == 0:
                raise BadInputError(
                    f"{path}: signal {k} is not a numeric array (dtype {v.dtype}, shape {v.shape})"
                )
            if n is None:
                n = v.shape[0]
            elif v.shape[0] != n:
                raise BadInputError(f"{path}: signal {k} has {v.shape[0]} rows, the first signal has {n}")
        if n is None or n < 2:
            raise BadInputError(f"{path}: the signals have {n or 0} rows; at least 2 are needed")
        return cls(str(meta.get("scenario", path.stem)), signals, meta)


STATE_SIGNALS = (("position", 3), ("velocity", 3), ("attitude", 4), ("omega_body", 3))


def build_step(scn: Scenario) -> tuple[ca.Function, list[tuple[str, int]]]:
    """The closed-loop update as one CasADi function, and the names of its signal rows.

    Inputs ``(xp, meas, xc, u_hold, u_prev, env, exc, noise, t)``: plant state (13), measurement at
    ``t_k`` (7), controller state, held command (6), wrench applied over the previous interval (6), the
    open-loop environment wrench for each substep (6 x n_sub, flattened column-wise), excitation (6),
    the standard-normal sensor noise for the next measurement (6) and ``t_k``. Outputs: the next values of
    the first five, then the signals column.
    """
    ts = scn.substep_times()
    n_sub = len(ts) - 1
    ctrl = scn.controller
    theta = ca.DM(scn.flotor.theta)
    gravity = ca.DM([0.0, 0.0, -scn.gravity_m_s2])
    contact = ca.DM(scn.contact.params) if scn.contact is not None else None

    xp = ca.SX.sym("xp", N_STATE)
    meas = ca.SX.sym("meas", 7)
    xc = ca.SX.sym("xc", ctrl.n_state)
    u_hold = ca.SX.sym("u_hold", 6)
    u_prev = ca.SX.sym("u_prev", 6)
    env = ca.SX.sym("env", 6 * n_sub)
    exc = ca.SX.sym("exc", 6)
    noise = ca.SX.sym("noise", 6)
    t = ca.SX.sym("t")

    ctrl_args = [xc, meas[0:3], meas[3:7], u_prev, t] + ([xp] if ctrl.uses_plant_state else [])
    u_cmd, xc_next, sig_ctrl = ctrl.step(*ctrl_args)
    u_applied = (u_hold if scn.computation_delay else u_cmd) + exc

    x = xp
    T = ts[-1]
    env_mean = ca.SX.zeros(6)
    for i in range(n_sub):
        h = float(ts[i + 1] - ts[i])
        w_env = env[6 * i : 6 * i + 6]
        x_start = x
        x, w_contact, f_start = rk4_substep(x, u_applied + w_env, theta, gravity, contact, h)
        env_mean += (h / T) * (w_env + w_contact)
    x_skew = None
    if scn.sensor.ad_skew:
        # The last substep spans the skew window: read each coordinate at its instant by dense output.
        w_last = u_applied + env[6 * (n_sub - 1) : 6 * n_sub]
        f_end = state_derivative(
            x, w_last + (0 if contact is None else contact_wrench(x, contact)), theta, gravity
        )
        x_skew = [hermite(x_start, f_start, x, f_end, h, h - off) for off in SKEW_OFFSETS_S]
    pos, att = scn.sensor.measure(x, x_skew, noise * ca.DM(scn.sensor.noise_std))
    meas_next = ca.vertcat(pos, att)

    names = [
        *STATE_SIGNALS,
        ("position_measured", 3),
        ("attitude_measured", 4),
        ("wrench_applied", 6),
        ("wrench_env", 6),
        ("wrench_command", 6),
    ]
    names += [(f"ctrl.{n}", k) for n, k in ctrl.signal_names]
    signals = ca.vertcat(xp, meas, u_applied, env_mean, u_cmd, sig_ctrl)
    step = ca.Function(
        "closed_loop_step",
        [xp, meas, xc, u_hold, u_prev, env, exc, noise, t],
        [x, meas_next, xc_next, u_cmd, u_applied, signals],
        ["xp", "meas", "xc", "u_hold", "u_prev", "env", "exc", "noise", "t"],
        ["xp_next", "meas_next", "xc_next", "u_hold_next", "u_prev_next", "signals"],
    )
    return step, names


def environment_samples(scn: Scenario, k0: int, n: int) -> np.ndarray:
    """Open-loop environment wrench per substep for updates ``k0 .. k0+n-1``, shape ``(6 n_sub, n)``."""
    ts = scn.substep_times()
    n_sub = len(ts) - 1
    T = 1.0 / scn.rate_hz
    tk = (k0 + np.arange(n)) * T
    out = np.zeros((n, n_sub, 6))
    for src in scn.environment:
        for i in range(n_sub):
            out[:, i, :] += src.mean_over(tk + ts[i], tk + ts[i + 1])
    return out.reshape(n, 6 * n_sub).T


def sensor_noise(scn: Scenario, seed: int | None = None) -> np.ndarray:
    """The standard-normal sensor-noise draws of a run, shape ``(n_steps + 1, 6)`` (row k: measurement k)."""
    seed = scn.seed if seed is None else seed
    return np.random.default_rng([seed, 0x5E5]).standard_normal((scn.n_steps + 1, 6))


def initial_measurement(scn: Scenario, x0: np.ndarray, noise0: np.ndarray) -> np.ndarray:
    """Measurement at t_0 (no skew: there is no earlier motion), with noise and quantisation."""
    xs = ca.SX.sym("x", N_STATE)
    ns = ca.SX.sym("n", 6)
    plain = SensorModel(
        scn.sensor.position_noise_m,
        scn.sensor.attitude_noise_rad,
        scn.sensor.position_quantum_m,
        scn.sensor.attitude_quantum_rad,
        ad_skew=False,
    )
    p, q = plain.measure(xs, None, ns * ca.DM(plain.noise_std))
    f = ca.Function("m0", [xs, ns], [ca.vertcat(p, q)])
    return np.array(f(x0, noise0)).ravel()


class _Loop:
    """One built closed loop shared by every :class:`Simulator` of the process with the same loop
    (:func:`_loop_key`): the step Function in its tiers (virtual machine until run often enough, then
    compiled; :class:`~workbench.core.compiled.TieredFunction`), its -O2 compile when one is asked for, and
    the accumulated maps per Function and chunk length."""

    def __init__(self, scn: Scenario) -> None:
        self.step, self.names = build_step(scn)
        self.step_hash = hashlib.sha256(self.step.serialize().encode()).hexdigest()[:16]
        self.tiers = TieredFunction(self.step)
        self.optimised: ca.Function | None = None
        self.chunks: dict[tuple[int, int], tuple[Any, Any, list[np.ndarray], list[np.ndarray]]] = {}

    def compiled_step(self) -> ca.Function:
        """The step compiled with the default (optimising) flags, built or loaded on first use."""
        if self.optimised is None:
            self.optimised = compile_function(self.step)
        return self.optimised


#: Built closed loops of this process, by :func:`_loop_key`, most recently used last. Building a loop and its
#: accumulated maps costs more than a short run; studies run the same loop with other inputs many times.
_LOOPS: dict[tuple[object, ...], _Loop] = {}
#: How many built loops :data:`_LOOPS` keeps.
LOOP_CACHE_SIZE = 8


def _shared_loop(scn: Scenario) -> _Loop:
    """The process's built loop for ``scn`` (built on first use; see :data:`_LOOPS`)."""
    key = _loop_key(scn)
    loop = _LOOPS.pop(key, None)
    if loop is None:
        loop = _Loop(scn)
        while len(_LOOPS) >= LOOP_CACHE_SIZE:
            _LOOPS.pop(next(iter(_LOOPS)))
    _LOOPS[key] = loop
    return loop


class Simulator:
    """A scenario's closed loop, built (and optionally compiled) once, run as often as needed.

    Building costs tens of milliseconds (the symbolic loop, the accumulated map, and a compile when asked
    for); :meth:`run` then costs only the evaluation. Simulators of the same loop (equal plant, controller,
    sensor, contact, rate, substeps, delay and gravity; see :meth:`with_inputs`) share one build within the
    process. Runs are evaluated through CasADi's zero-copy buffer interface on NumPy arrays.

    Parameters
    ----------
    scn : Scenario
    compiled : bool, optional
        Evaluate the loop as compiled C (:func:`workbench.core.compiled.compile_function`, cached) instead of
        CasADi's virtual machine; both give the same numbers to rounding. By default, compile (quickly,
        :class:`~workbench.core.compiled.TieredFunction`) once the loop's updates in this process, this run's
        included, reach :data:`~workbench.core.compiled.TIER_UP_EVALUATIONS` (one long run, or many short runs
        of the same loop) and a compiler is present; until then, run on the virtual machine.
    """

    def __init__(self, scn: Scenario, compiled: bool | None = None) -> None:
        self.scenario = scn
        self._loop = _shared_loop(scn)
        self.names = self._loop.names
        self.step_hash = self._loop.step_hash
        self._mode = compiled
        if compiled:
            self._loop.compiled_step()

    @property
    def compiled(self) -> bool:
        """Whether the next run is evaluated compiled (by default: once the loop has been compiled)."""
        return self._mode if self._mode is not None else self._loop.tiers.compiled is not None

    def with_inputs(self, scn: Scenario) -> Simulator:
        """A simulator for ``scn`` sharing this one's built loop, when only the loop's inputs differ.

        The loop is fixed by the plant, controller, sensor, contact, rate, substeps, delay and gravity;
        the duration, seed, initial state, open-loop environment and excitation are inputs of a run.
        Raises ``ValueError`` naming the first field that would change the loop.
        """
        mine, theirs = _loop_signature(self.scenario), _loop_signature(scn)
        for (name, a), (_, b) in zip(mine, theirs, strict=True):
            if a != b:
                raise ValueError(
                    f"Simulator.with_inputs: {name} differs, which changes the loop; build a new one"
                )
        other = object.__new__(Simulator)
        other.__dict__.update(self.__dict__)
        other.scenario = scn
        return other

    def _step_for(self, n_steps: int) -> tuple[ca.Function, bool]:
        """The step Function to run ``n_steps`` updates with, and whether it is compiled (see ``compiled`` of
        the class)."""
        loop = self._loop
        if self._mode is None:
            f = loop.tiers.for_evaluations(n_steps)
            return f, f is not loop.step
        return (loop.compiled_step(), True) if self._mode else (loop.step, False)

    def _chunk(self, step: ca.Function, n: int) -> tuple[Any, Any, list[np.ndarray], list[np.ndarray]]:
        """The accumulated map of ``step`` over ``n`` updates with its argument and result buffers."""
        chunks = self._loop.chunks
        if (id(step), n) not in chunks:
            f = step.mapaccum("run", n, 5)
            buf: Any
            buf, trigger = f.buffer()
            # CasADi is column-major: an (rows x cols) argument is a C-ordered (cols, rows) array.
            args: list[Any] = [np.zeros((f.size2_in(i), f.size1_in(i))) for i in range(f.n_in())]
            res: list[Any] = [np.zeros((f.size2_out(i), f.size1_out(i))) for i in range(f.n_out())]
            for i, a in enumerate(args):
                buf.set_arg(i, memoryview(a))
            for i, r in enumerate(res):
                buf.set_res(i, memoryview(r))
            chunks[(id(step), n)] = (buf, trigger, args, res)
        return chunks[(id(step), n)]

    def run(self, progress: bool | None = None, seed: int | None = None) -> SimulationResult:
        """Simulate and return the signals.

        Parameters
        ----------
        progress : bool, optional
            Show a progress bar; by default only for runs longer than ``PROGRESS_MIN_STEPS`` updates.
        seed : int, optional
            Override the scenario's sensor-noise seed (the loop is unchanged, so nothing is rebuilt).
        """
        scn = self.scenario
        seed = scn.seed if seed is None else seed
        N = scn.n_steps
        T = 1.0 / scn.rate_hz
        noise = sensor_noise(scn, seed)
        exc = scn.excitation.samples(N, scn.rate_hz) if scn.excitation is not None else np.zeros((N, 6))
        if exc.shape != (N, 6):
            raise ValueError(f"excitation: expected shape {(N, 6)}, got {exc.shape}")
        x0 = scn.initial.vector
        accum = [
            x0,
            initial_measurement(scn, x0, noise[0]),
            scn.controller.initial_state,
            np.zeros(6),
            np.zeros(6),
        ]
        data = np.empty((N, sum(k for _, k in self.names)))
        step, compiled = self._step_for(N)
        show = (N >= PROGRESS_MIN_STEPS) if progress is None else progress
        with tqdm(total=N, unit="step", disable=not show, desc=scn.name, leave=False) as bar:
            for k0 in range(0, N, CHUNK_STEPS):
                n = min(CHUNK_STEPS, N - k0)
                _, trigger, args, res = self._chunk(step, n)
                for i in range(5):
                    args[i][...] = accum[i]
                args[5][...] = environment_samples(scn, k0, n).T
                args[6][...] = exc[k0 : k0 + n]
                args[7][...] = noise[k0 + 1 : k0 + n + 1]
                args[8][:, 0] = (k0 + np.arange(n)) * T
                trigger()
                accum = [r[-1].copy() for r in res[:5]]
                data[k0 : k0 + n] = res[5]
                bar.update(n)
        if not np.all(np.isfinite(data)):
            bad = int(np.argmax(~np.all(np.isfinite(data), axis=1)))
            raise SimulationDivergedError(
                f"simulation {scn.name} diverged: non-finite signal at t = {bad * T:.4f} s"
            )
        signals: dict[str, np.ndarray] = {"t": np.arange(N) * T}
        col = 0
        for name, k in self.names:
            signals[name] = data[:, col : col + k].copy()
            col += k
        meta = {
            "scenario": scn.name,
            "seed": seed,
            "rate_hz": scn.rate_hz,
            "duration_s": scn.duration_s,
            "substeps": scn.substeps,
            "computation_delay": scn.computation_delay,
            "gravity_m_s2": scn.gravity_m_s2,
            "sensor": {
                "position_noise_m": scn.sensor.position_noise_m,
                "attitude_noise_rad": scn.sensor.attitude_noise_rad,
                "position_quantum_m": scn.sensor.position_quantum_m,
                "attitude_quantum_rad": scn.sensor.attitude_quantum_rad,
                "ad_skew": scn.sensor.ad_skew,
            },
            "flotor_theta": scn.flotor.theta.tolist(),
            "controller": scn.controller.name,
            "compiled": compiled,
            "step_hash": self.step_hash,
        }
        return SimulationResult(scn.name, signals, meta)


def _loop_key(scn: Scenario) -> tuple[object, ...]:
    """What :func:`build_step` bakes into the loop: :func:`_loop_signature`'s values with the controller's
    signal layout (equal keys build equal loops)."""
    ctrl = scn.controller
    return (
        *(v for _, v in _loop_signature(scn)),
        ctrl.uses_plant_state,
        tuple(ctrl.signal_names),
    )


def _loop_signature(scn: Scenario) -> tuple[tuple[str, object], ...]:
    """What fixes the closed-loop function (see :meth:`Simulator.with_inputs`)."""
    return (
        ("flotor", scn.flotor.theta.tobytes()),
        ("controller", hashlib.sha256(scn.controller.step.serialize().encode()).hexdigest()),
        ("controller state size", scn.controller.n_state),
        ("rate_hz", scn.rate_hz),
        ("substeps", scn.substeps),
        ("computation_delay", scn.computation_delay),
        ("gravity_m_s2", scn.gravity_m_s2),
        ("sensor", scn.sensor),
        ("contact", None if scn.contact is None else scn.contact.params.tobytes()),
    )


def simulate(scn: Scenario, progress: bool | None = None, compiled: bool | None = None) -> SimulationResult:
    """Build and run a scenario once (see :class:`Simulator` for repeated runs and the options)."""
    return Simulator(scn, compiled=compiled).run(progress=progress)


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file (see :mod:`workbench.simulation.scenario` for the format)."""
    from workbench.simulation.scenario import load_scenario as _load

    return _load(path)
