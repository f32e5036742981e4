"""Report section "The simulated flotor": the model, the sensor and a PID flight of the built-in scenario.

``python -m workbench.studies.flotor RESULT.npz SCENARIO.toml OUT_DIR`` writes ``section.json`` and its
figure into ``OUT_DIR``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from workbench.core.model_files import read_toml
from workbench.core.resources import describe_path
from workbench.core.units import CM, G_M2
from workbench.model.environment import HandShaking
from workbench.model.sensor import SKEW_OFFSETS_S
from workbench.report.section import Block, Section, file_sha256, input_hashes, write_section
from workbench.simulation.scenario import load_scenario
from workbench.simulation.simulate import SimulationResult

__all__ = ["flotor_section"]


def _referenced_files(scenario_path: Path) -> tuple[Path | None, Path | None]:
    """The flotor file and the sensor-model file a scenario names (``None`` when it names none)."""
    t = read_toml(scenario_path)
    base = scenario_path.resolve().parent
    flotor = t.get("scenario", {}).get("flotor")
    sensor = t.get("sensor", {}).get("model") if isinstance(t.get("sensor"), dict) else None
    return (
        (base / flotor).resolve() if isinstance(flotor, str) else None,
        (base / sensor).resolve() if isinstance(sensor, str) else None,
    )


def _set_up_text(scn: Any, flotor_path: Path | None, sensor_path: Path | None) -> str:
    """The section's text: plant, integration, sensor effects and the flight, all from the scenario."""
    sen = scn.sensor
    effects = [
        f"white noise ({sen.position_noise_m * 1e6:.3g} um, {sen.attitude_noise_rad * 1e6:.3g} urad per axis)"
    ]
    if sen.position_quantum_m or sen.attitude_quantum_rad:
        effects.append(
            f"quantisation ({sen.position_quantum_m * 1e6:.3g} um, {sen.attitude_quantum_rad * 1e6:.3g} urad)"
        )
    else:
        effects.append("no quantisation")
    if sen.ad_skew:
        effects.append("the multiplexed A/D skew of Section 2.4.2")
    plant = f"{scn.flotor.name}" + (f" from {describe_path(flotor_path)}" if flotor_path else "")
    sensor = f" ({describe_path(sensor_path)})" if sensor_path else ""
    shaking = [e for e in scn.environment if isinstance(e, HandShaking)]
    flight = (
        "The baseline PID controller about the flotor frame (with gravity feedforward from its own model) "
        "holds the flotor"
        + (
            " while a hand shakes it "
            + " and ".join(f"between {e.start_s:g} s and {e.stop_s:g} s" for e in shaking)
            if shaking
            else ""
        )
        + "."
    )
    return (
        f"The plant is {plant}, integrated by RK4 in {scn.substeps} substeps between "
        f"{scn.rate_hz:g} Hz control updates with a zero-order hold"
        + (", one sample of computation delay" if scn.computation_delay else "")
        + f". The pose sensor{sensor} adds "
        + ", ".join(effects)
        + ".\n\n"
        + flight
    )


def flotor_section(result_path: Path, scenario_path: Path, out_dir: Path) -> Section:
    """Build and write the section from a simulation result and its scenario."""
    out_dir.mkdir(parents=True, exist_ok=True)
    res = SimulationResult.from_npz(result_path)
    scn = load_scenario(scenario_path)
    s = res.signals
    t = s["t"]
    fig, ax = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    ax[0].plot(t, s["position"] * 1e3)
    ax[0].set_ylabel("position of o_F (mm)")
    ax[0].legend(["x", "y", "z"], loc="upper right")
    ang = 2 * s["attitude"][:, 1:] * np.sign(s["attitude"][:, :1])
    ax[1].plot(t, ang * 1e3)
    ax[1].set_ylabel("attitude, rotation vector (mrad)")
    ax[2].plot(t, s["wrench_env"][:, :3])
    ax[2].set_ylabel("environment force (N)")
    ax[2].set_xlabel("time (s)")
    fig.suptitle(f"PID flight of the simulated flotor ({scn.name}, seed {res.metadata['seed']})")
    fig.tight_layout()
    fig.savefig(out_dir / "pid_flight.png", dpi=90)
    plt.close(fig)

    f = scn.flotor
    sen = scn.sensor
    half = len(t) // 2
    rows: tuple[tuple[str, str], ...] = (
        ("mass", f"{f.mass:.4g} kg"),
        ("centre of mass", f"{np.round(f.com / CM, 3).tolist()} cm (body frame)"),
        ("inertia about o_F, diagonal", f"{np.round(np.diag(f.inertia) / G_M2, 4).tolist()} g m^2"),
        (
            "control rate",
            f"{scn.rate_hz:.0f} Hz, computation delay {'on' if scn.computation_delay else 'off'}",
        ),
        (
            "sensor noise",
            f"{sen.position_noise_m * 1e6:.3g} um, {sen.attitude_noise_rad * 1e6:.3g} urad (1 sigma)",
        ),
        ("quantisation", f"{sen.position_quantum_m * 1e6:.3g} um, {sen.attitude_quantum_rad * 1e6:.3g} urad"),
        (
            "A/D skew",
            f"{'on' if sen.ad_skew else 'off'}: coordinates read {max(SKEW_OFFSETS_S) * 1e6:.0f}"
            "..0 us before the sample instant",
        ),
        ("max |position| in the second half", f"{np.abs(s['position'][half:]).max() * 1e3:.4f} mm"),
    )
    act_path = scenario_path.resolve().parents[1] / "actuation.toml"
    flotor_path, sensor_path = _referenced_files(scenario_path)
    inputs = input_hashes(
        [scenario_path, *([flotor_path] if flotor_path else []), *([sensor_path] if sensor_path else [])]
    )
    # the simulation result lies in the build directory (the parent of out_dir): named relative to it
    try:
        result_name = str(result_path.resolve().relative_to(out_dir.resolve().parent))
    except ValueError:
        result_name = describe_path(result_path)
    inputs[result_name] = file_sha256(result_path)
    inputs.update(input_hashes([act_path] if act_path.is_file() else []))
    peak_currents = None
    if act_path.is_file():
        from workbench.model.actuation import load_actuation

        act = load_actuation(act_path)
        hover = act.currents(np.concatenate([[0, 0, f.mass * 9.81], np.cross(f.mass * f.com, [0, 0, 9.81])]))
        peak = np.abs(np.array([act.currents(w) for w in s["wrench_applied"]])).max(axis=0)
        peak_currents = peak
        rows += (
            ("coil map (six flat coils, 2.4.1)", f"condition number {act.condition_number:.3g}"),
            ("hover currents", f"{np.round(hover, 3).tolist()} A"),
            (
                "peak currents in this run",
                f"{np.round(peak, 3).tolist()} A (limits {act.current_limits.tolist()} A)",
            ),
        )
    text = _set_up_text(scn, flotor_path, sensor_path)
    shaking = [e for e in scn.environment if isinstance(e, HandShaking)]
    summary = (
        f"PID flight of the simulated flotor ({f.mass:.4g} kg, {f.name}) at {scn.rate_hz:g} Hz with the "
        f"sensor's noise{' and A/D skew' if sen.ad_skew else ''}"
        + "".join(f", shaken by hand {e.start_s:g}-{e.stop_s:g} s" for e in shaking)
        + f": largest |position| in the second half of the {float(t[-1]):.3g} s run "
        f"{float(np.abs(s['position'][half:]).max()) * 1e3:.3g} mm"
        + (
            f"; peak coil current {float(peak_currents.max()):.3g} A (limit "
            f"{float(np.max(act.current_limits)):g} A)."
            if peak_currents is not None
            else "."
        )
    )
    section = Section(
        key="flotor",
        title="The simulated flotor",
        command=f"workbench simulate {scenario_path} && python -m workbench.studies.flotor",
        inputs=inputs,
        summary=summary,
        blocks=(
            Block("text", text),
            Block("table", "Model and run", ("item", "value"), rows),
            Block(
                "figure", "PID flight: position, attitude and the environment force", path="pid_flight.png"
            ),
        ),
    )
    write_section(out_dir, section)
    return section


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    p = argparse.ArgumentParser(prog="python -m workbench.studies.flotor")
    p.add_argument("result")
    p.add_argument("scenario")
    p.add_argument("out_dir")
    a = p.parse_args(argv)
    flotor_section(Path(a.result), Path(a.scenario), Path(a.out_dir))
    return 0


if __name__ == "__main__":
    sys.exit(main())
