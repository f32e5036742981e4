"""The report section ``engine``: the verification engine on published problems, beside Drake.

:func:`run_stage` measures everything in this run and writes ``OUT/section.json`` with two figures:

* the literature reference suite (:mod:`~workbench.studies.engine.suite`): exact level, ours, validated,
  time, Drake's level and time, the ratio, and any Drake level above the exact one;
* a thesis error system (the force estimator with its cross-term candidate) and the reversed Van der Pol
  V search, drawn with their certified sets (:mod:`~workbench.studies.engine.figures`), the search's area
  beside the limit cycle's (computed by the suite's own non-SOS method);
* the scaling family (:mod:`~workbench.studies.engine.scaling`) with the fitted growth per state of ours
  and of Drake where it finishes.

:func:`build_section` turns the measurements into the section (no solving), so it is testable with small
inputs. Paths in the section are relative (the inputs as the repository names them, figures by file name).
"""

from __future__ import annotations

import logging
import math
import os
import re
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

from workbench.report.section import Block, Section, file_sha256, input_hashes, write_section
from workbench.studies.engine.drake_peer import DRAKE_CAP_S, DrakeWorker, drake_available, drake_version
from workbench.studies.engine.figures import FigureResult, force_figure, system_file, vdp_search_figure
from workbench.studies.engine.scaling import (
    FULL_SIZES,
    QUICK_SIZES,
    ScalingRow,
    growth_per_state,
    measure_scaling,
    scaling_table,
)
from workbench.studies.engine.suite import (
    QUICK_PROBLEMS,
    SuiteRow,
    load_suite,
    measure_suite,
    suite_files,
    suite_table,
)

__all__ = [
    "KEY",
    "TITLE",
    "EngineMeasurements",
    "EngineSettings",
    "build_section",
    "engine_summary",
    "measure",
    "run_stage",
    "settings_for",
    "stage_inputs",
]

log = logging.getLogger(__name__)

#: A Drake level above the exact one by more than this (relative) is named as beyond solver tolerance.
MATERIAL_REL = 1e-6
#: Section key and title (its place in the report: ``workbench.report.assemble.SECTION_ORDER``).
KEY = "engine"
TITLE = "The verification engine on published problems"
#: Degree and iteration cap of the Van der Pol V search, full and quick.
VDP_DEGREE_FULL, VDP_ITERATIONS_FULL = 6, 12
VDP_DEGREE_QUICK, VDP_ITERATIONS_QUICK = 4, 4
#: Monte Carlo samples of the searched set's area with ``--quick`` (full: the engine's default).
QUICK_SIZE_SAMPLES = 60_000
#: Cap on one Drake solve of the scaling family with ``--quick``, s (full: ``DRAKE_CAP_S``).
QUICK_DRAKE_CAP_S = 5.0


@dataclass(frozen=True)
class EngineSettings:
    """What the stage measures.

    Attributes
    ----------
    quick : bool
    problems : tuple of str
        Suite problems (empty: all fixed-V problems).
    sizes : tuple of int
        State counts of the scaling family.
    vdp_degree, vdp_iterations : int
        Degree of the searched ``V`` and the most V-s iterations.
    size_samples : int or None
        Monte Carlo samples of the searched set's area (None: the engine's default).
    drake : bool
        Run Drake beside ours (when ``pydrake`` imports).
    drake_cap_s : float
        Cap on one Drake solve of the scaling family, s.
    """

    quick: bool
    problems: tuple[str, ...] = ()
    sizes: tuple[int, ...] = FULL_SIZES
    vdp_degree: int = VDP_DEGREE_FULL
    vdp_iterations: int = VDP_ITERATIONS_FULL
    size_samples: int | None = None
    drake: bool = True
    drake_cap_s: float = DRAKE_CAP_S


def settings_for(quick: bool) -> EngineSettings:
    """The full or the quick settings (module constants)."""
    if not quick:
        return EngineSettings(False)
    return EngineSettings(
        True,
        QUICK_PROBLEMS,
        QUICK_SIZES,
        VDP_DEGREE_QUICK,
        VDP_ITERATIONS_QUICK,
        QUICK_SIZE_SAMPLES,
        True,
        QUICK_DRAKE_CAP_S,
    )


@dataclass(frozen=True)
class EngineMeasurements:
    """Everything the section quotes, measured in one run (times in s)."""

    suite: tuple[SuiteRow, ...]
    suite_found: bool
    force: FigureResult
    vdp: FigureResult
    limit_cycle_area: float
    scaling: tuple[ScalingRow, ...]
    drake: str
    times: dict[str, float] = field(default_factory=dict)
    load: tuple[float, float] = (math.nan, math.nan)


def _load1() -> float:
    try:
        return float(os.getloadavg()[0])
    except OSError:
        return math.nan


def measure(settings: EngineSettings, out_dir: Path, root: str | Path = ".") -> EngineMeasurements:
    """Run the suite, draw the two figures into ``out_dir`` and run the scaling family."""
    load0 = _load1()
    times: dict[str, float] = {}
    have_drake = settings.drake and drake_available()
    t0 = time.perf_counter()
    lit = load_suite(root)
    rows = measure_suite(lit, settings.problems, with_drake=have_drake) if lit is not None else []
    area = float(lit.van_der_pol_limit_cycle_area()) if lit is not None else math.nan
    times["suite"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    force = force_figure(out_dir)
    vdp = vdp_search_figure(
        out_dir, settings.vdp_degree, iterations=settings.vdp_iterations, size_samples=settings.size_samples
    )
    times["figures"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if have_drake:
        with DrakeWorker(settings.drake_cap_s) as worker:
            scaling = measure_scaling(settings.sizes, worker)
    else:
        scaling = measure_scaling(settings.sizes, None)
    times["scaling"] = time.perf_counter() - t0
    version = drake_version() if have_drake else ""
    drake = f"Drake {version}" if version else ("Drake (version unknown)" if have_drake else "")
    return EngineMeasurements(
        tuple(rows), lit is not None, force, vdp, area, tuple(scaling), drake, times, (load0, _load1())
    )


def _fmt(v: float, spec: str = ".4g") -> str:
    return format(v, spec) if math.isfinite(v) else "-"


def _suite_text(m: EngineMeasurements) -> str:
    if not m.suite_found:
        return (
            "The literature reference suite (tests/lyapunov_reference/literature.py) is not in this "
            "installation: the stage runs it from a checkout of the source tree."
        )
    rows = m.suite
    ok = [r for r in rows if r.validated]
    fr = [r.ours / r.exact for r in ok if r.exact > 0]
    above_ours = [r.problem for r in ok if r.ours > r.exact * (1 + r.agreement)]
    paths = sorted({re.sub(r"\s+[-+.\de]+$", "", r.path.split(" (")[0]) for r in ok})
    parts = [
        f"Published region-of-attraction problems with a fixed V, each with an exact largest level "
        f"computed without SOS by two independent methods (root scans along rays and Lagrange points) that "
        f"agree to {rows[0].agreement:g} relative (problems, sources and methods in "
        f"tests/lyapunov_reference/literature.py)."
        if rows
        else "No suite problem was selected.",
    ]
    if rows:
        parts.append(
            "Ours is the default region_of_attraction call (it chooses its path: "
            f"{', '.join(paths) or '-'}), "
            f"timed warm and including the exact, solver-independent validation of its certificate. "
            f"{len(ok)} of {len(rows)} levels are proved (validated certificates); ours / exact lies in "
            f"[{_fmt(min(fr), '.6f')}, {_fmt(max(fr), '.6f')}]"
            + (
                f"; above the exact level on {', '.join(above_ours)}."
                if above_ours
                else ", never above the exact level."
            )
            if fr
            else f"{len(ok)} of {len(rows)} levels are proved."
        )
    ratios = [r.ratio for r in rows if math.isfinite(r.ratio)]
    if ratios:
        above = [r.problem for r in rows if r.drake_above_exact]
        material = [
            f"{r.problem} (+{(r.drake - r.exact) / r.exact:.2g})"
            for r in rows
            if r.drake_above_exact and r.drake > r.exact * (1 + MATERIAL_REL)
        ]
        worst = max(rows, key=lambda r: r.ratio if math.isfinite(r.ratio) else -1.0)
        parts.append(
            f"{m.drake} RegionOfAttraction with Clarabel ran on the same system and V in the same process "
            f"(warm, no validation of its own). Time ours / Drake: median {statistics.median(ratios):.2f}, "
            f"largest {max(ratios):.2f} ({worst.problem}). Drake's level is above the exact one (by more "
            f"than the exact methods' agreement) on {len(above)} of {len(ratios)} problems"
            + (f": {', '.join(above)}." if above else ".")
            + (
                f" By more than {MATERIAL_REL:g} relative (beyond solver tolerance): "
                f"{', '.join(material) if material else 'none'}."
                if above
                else ""
            )
        )
    elif rows:
        parts.append(f"Drake's columns are empty: {rows[0].drake_note}.")
    return "\n\n".join(parts)


def engine_summary(m: EngineMeasurements) -> str:
    """The section's key result in a few lines: levels proved on the reference suite and how close to the
    exact ones, the time against Drake, and the Van der Pol certified fraction (all from ``m``)."""
    lines: list[str] = []
    rows = m.suite
    if not m.suite_found:
        lines.append("The literature reference suite is not in this installation; it was not run.")
    elif rows:
        ok = [r for r in rows if r.validated]
        fr = [r.ours / r.exact for r in ok if r.exact > 0]
        line = f"Reference suite: {len(ok)} of {len(rows)} published region-of-attraction levels proved"
        if fr:
            above = [r.problem for r in ok if r.ours > r.exact * (1 + r.agreement)]
            line += f", ours / exact level in [{_fmt(min(fr), '.6f')}, {_fmt(max(fr), '.6f')}]" + (
                f", above the exact level on {', '.join(above)}" if above else ", never above it"
            )
        lines.append(line + ".")
        ratios = [r.ratio for r in rows if math.isfinite(r.ratio)]
        lines.append(
            f"Time ours / {m.drake or 'Drake'}, same process: median {statistics.median(ratios):.2f}."
            if ratios
            else f"No comparison with Drake: {rows[0].drake_note}."
        )
    v = m.vdp
    if v.validated and v.size is not None and math.isfinite(m.limit_cycle_area):
        lines.append(
            f"Reversed Van der Pol: the V of degree {v.path.rsplit(' ', 1)[-1]} found by the V-s iteration "
            f"certifies {100 * v.size.value / m.limit_cycle_area:.1f} % of the area inside the limit cycle."
        )
    return "\n".join(lines)


def _figure_texts(m: EngineMeasurements) -> tuple[str, str, str]:
    f = m.force
    if f.validated and f.unbounded:
        force = (
            f"Force estimator error system (thesis Section 3.4, models/systems/force.toml) with the "
            f"cross-term candidate V2 of Section 4.2: proved that V' < 0 everywhere ({f.path}; "
            f"{f.time_s:.3f} s), so every level set is certified; the level drawn, V = {f.rho_drawn:.4g}, is "
            f"the largest inside the box of the states' scales. {f.converged} of {f.trajectories} simulated "
            "trajectories reach the equilibrium."
        )
    elif f.validated:
        force = (
            f"Force estimator error system with V2: proved {{V <= {f.rho:.6g}}} ({f.path}; "
            f"{f.time_s:.3f} s); "
            f"{f.converged} of {f.trajectories} simulated trajectories reach the equilibrium."
        )
    else:
        force = (
            f"Force estimator error system with V2: no level validated ({f.path}); numerical evidence only."
        )
    v = m.vdp
    frac = (
        v.size.value / m.limit_cycle_area
        if v.size is not None and math.isfinite(m.limit_cycle_area)
        else math.nan
    )
    if v.validated and v.size is not None:
        how = (
            "exact"
            if v.size.method == "exact"
            else (f"Monte Carlo, {v.size.confidence:.0%} interval [{v.size.lower:.4g}, {v.size.upper:.4g}]")
        )
        vdp = (
            f"Reversed Van der Pol (models/systems/vdp.toml), V of degree {v.path.rsplit(' ', 1)[-1]} "
            f"searched by the V-s iteration: proved {{V <= {v.rho:.6g}}} with area {v.size.value:.4g} "
            f"({how}), "
            f"{_fmt(100 * frac, '.1f')} % of the area inside the limit cycle ({_fmt(m.limit_cycle_area)}, "
            f"integrated in this run); {v.accepted} of {v.iterations} iterates validated, {v.time_s:.1f} s. "
            f"{v.converged} of {v.trajectories} simulated trajectories reach the equilibrium."
        )
    else:
        vdp = f"Reversed Van der Pol V search ({v.path}): no iterate validated; nothing is claimed."
    return force, vdp, _fmt(frac, ".4f")


def _scaling_text(m: EngineMeasurements) -> str:
    rows = m.scaling
    if not rows:
        return "No scaling sizes were measured."
    ns = [r.n for r in rows]
    g_ours = growth_per_state(ns, [r.time_ours for r in rows])
    done = [r for r in rows if math.isfinite(r.time_drake)]
    stopped = [r for r in rows if r.time_drake == math.inf]
    g_drake = growth_per_state([r.n for r in done], [r.time_drake for r in done])
    text = (
        f"A chain of n/2 oscillators with softening cubic coupling (n states, V from the linearisation; "
        f"workbench/studies/engine/scaling.py). Fitted growth of the time per added state (exp of the slope "
        f"of log time against n): ours x{_fmt(g_ours, '.2f')} over n = {ns[0]}..{ns[-1]} "
        f"({sum(r.validated for r in rows)} of {len(rows)} levels proved; largest n in "
        f"{rows[-1].time_ours:.3f} s)"
    )
    if len(done) >= 2:
        text += f"; Drake x{_fmt(g_drake, '.2f')} over n = {', '.join(str(r.n) for r in done)}"
    elif done:
        text += f"; Drake finished n = {done[0].n} only ({done[0].time_drake:.4f} s), too few sizes to fit"
    if stopped:
        text += f"; Drake stopped at n = {stopped[0].n} ({stopped[0].drake_note})"
    untried = [r for r in rows if r.drake_note.startswith("not tried:")]
    if untried:
        text += f"; Drake not tried at n = {untried[0].n} ({untried[0].drake_note[len('not tried: ') :]})"
    if done or stopped or untried:
        text += ". Drake runs each size once, as the first call in a child process."
    else:
        text += f"; Drake not run ({rows[0].drake_note})."
    return text


def build_section(
    m: EngineMeasurements, settings: EngineSettings, command: str, inputs: dict[str, str]
) -> Section:
    """The section for the measurements (figures already in the stage's directory)."""
    cols, rows = suite_table(m.suite)
    force_text, vdp_text, frac = _figure_texts(m)
    scols, srows = scaling_table(m.scaling)
    v = m.vdp
    search_row = (
        v.path,
        _fmt(v.rho, ".6g"),
        "yes" if v.validated else "no",
        _fmt(v.size.value) if v.size is not None else "-",
        (f"[{v.size.lower:.4g}, {v.size.upper:.4g}]" if v.size is not None else "-"),
        _fmt(m.limit_cycle_area),
        frac,
        f"{v.accepted} / {v.iterations}",
        f"{v.time_s:.2f}",
    )
    intro = (
        "The engine's default calls on problems from the literature and on a thesis error system, beside "
        "Drake where it is installed. A level is called proved only when its certificate passed the "
        "solver-independent check (exact validation of the SOS Gram matrices); anything else is numerical "
        "evidence. Every number below was measured in this run"
        + (
            " with the quick settings (fewer problems, a smaller V search, fewer sizes)"
            if settings.quick
            else ""
        )
        + f". Stage time: suite {m.times.get('suite', math.nan):.1f} s, figures "
        f"{m.times.get('figures', math.nan):.1f} s, scaling {m.times.get('scaling', math.nan):.1f} s; "
        f"1-minute load average {_fmt(m.load[0], '.2f')} at the start and {_fmt(m.load[1], '.2f')} at "
        "the end "
        f"on {os.cpu_count()} cores, so absolute times are noisy and the ratios (same process) carry the "
        "comparison."
    )
    blocks = (
        Block("text", intro),
        Block("text", _suite_text(m)),
        Block("table", "Reference suite: levels (units of V) and times (s), ours beside Drake", cols, rows),
        Block("figure", force_text, path=m.force.file),
        Block("figure", vdp_text, path=m.vdp.file),
        Block(
            "table",
            "Van der Pol V search: certified set and the area inside the limit cycle",
            (
                "search",
                "level",
                "validated",
                "area",
                "area interval",
                "limit cycle area",
                "fraction",
                "iterates validated",
                "time (s)",
            ),
            (search_row,),
        ),
        Block("text", _scaling_text(m)),
        Block("table", "Scaling family: default region_of_attraction and Drake per size", scols, srows),
    )
    return Section(
        KEY, TITLE, command, inputs=inputs, blocks=blocks, quick=settings.quick, summary=engine_summary(m)
    )


def stage_inputs(root: str | Path = ".") -> dict[str, str]:
    """The files the stage reads, each named as the repository names it, with its hash: the two built-in
    systems and the suite's sources (``tests/...`` relative to ``root``; "missing" outside a checkout)."""
    inputs = input_hashes([system_file("force"), system_file("vdp")])
    for p in suite_files(root):
        label = f"tests/lyapunov_reference/{p.name}"
        inputs[label] = file_sha256(p) if p.is_file() else "missing"
    return inputs


def _command(out_dir: Path, quick: bool) -> str:
    try:
        shown = (
            str(out_dir.resolve().relative_to(Path.cwd().resolve()))
            if out_dir.is_absolute()
            else str(out_dir)
        )
    except ValueError:
        shown = "OUT"
    return f"python -m workbench.studies.engine {shown}" + (" --quick" if quick else "")


def run_stage(
    out_dir: str | Path,
    quick: bool = False,
    *,
    root: str | Path = ".",
    settings: EngineSettings | None = None,
) -> Path:
    """Measure (:func:`measure`) and write ``out_dir/section.json``; returns its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    st = settings if settings is not None else settings_for(quick)
    m = measure(st, out, root)
    section = build_section(m, st, _command(out, st.quick), stage_inputs(root))
    return write_section(out, section)
