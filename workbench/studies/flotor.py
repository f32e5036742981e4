"""Report section "The simulated flotor": the model, the sensor and a PID flight of the built-in scenario.

``python -m workbench.studies.flotor RESULT.npz SCENARIO.toml OUT_DIR`` writes ``section.json`` and its
figure into ``OUT_DIR``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from workbench.core.units import CM, G_M2
from workbench.model.sensor import SKEW_OFFSETS_S
from workbench.report.section import Block, Section, input_hashes, write_section
from workbench.simulation.scenario import load_scenario
from workbench.simulation.simulate import SimulationResult

__all__ = ["flotor_section"]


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
    inputs = input_hashes([scenario_path, result_path, *([act_path] if act_path.is_file() else [])])
    if act_path.is_file():
        from workbench.model.actuation import load_actuation

        act = load_actuation(act_path)
        hover = act.currents(np.concatenate([[0, 0, f.mass * 9.81], np.cross(f.mass * f.com, [0, 0, 9.81])]))
        peak = np.abs(np.array([act.currents(w) for w in s["wrench_applied"]])).max(axis=0)
        rows += (
            ("coil map (six flat coils, 2.4.1)", f"condition number {act.condition_number:.3g}"),
            ("hover currents", f"{np.round(hover, 3).tolist()} A"),
            (
                "peak currents in this run",
                f"{np.round(peak, 3).tolist()} A (limits {act.current_limits.tolist()} A)",
            ),
        )
    text = (
        "The plant is the Table 2.2 flotor, integrated by RK4 between 500 Hz control updates with a "
        "zero-order hold; the pose sensor adds white noise, 16-bit quantisation and the multiplexed A/D "
        "skew of Section 2.4.2. The baseline PID controller about the flotor frame (with gravity "
        "feedforward from its own model) holds the flotor while a hand shakes it between 4 s and 7 s."
    )
    section = Section(
        key="flotor",
        title="The simulated flotor",
        command=f"workbench simulate {scenario_path} && python -m workbench.studies.flotor",
        inputs=inputs,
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
