"""One configuration of the identification study: the two-pass experiment with a configuration as the
plant and its estimates, their errors against the acceptance criteria, what each step of the design
contributes, the spread over other noise seeds, and the RLS repeatability (Section 2.5.4).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.identification import (
    TORQUE_LENGTH_M,
    IdentificationResult,
    consistent_least_squares,
    least_squares,
    motion_from_log,
    recursive_least_squares,
)
from workbench.identification.log_format import IdentificationLog, log_from_signals
from workbench.model.rigid_body import FlotorParams
from workbench.simulation.excitation import ShapedExcitation
from workbench.studies.identification.excitation_design import (
    ClosedLoopResponses,
    closed_loop_responses,
    design_excitation,
    design_thesis_excitation,
)
from workbench.studies.identification.runs import (
    peak_currents,
    peak_motion,
    sample_age,
    simulate_reusing_loop,
    with_plant,
)
from workbench.studies.identification.settings import ACCEPTANCE, EXCITATION_BAND_HZ, PILOT_DURATION_S

__all__ = [
    "ConfigurationStudy",
    "ablation",
    "errors",
    "meets_acceptance",
    "rls_repeatability",
    "rls_vs_ls",
    "run_configuration",
    "seed_spread",
]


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
    age = sample_age(scn)
    responses = closed_loop_responses(scn, actuation, noise_s=noise_s)

    assert scn.excitation is not None
    pilot_scn = dataclasses.replace(
        scn,
        duration_s=pilot_s,
        seed=scn.seed + 1,
        excitation=dataclasses.replace(scn.excitation, seed=scn.excitation.seed + 1),
    )
    pilot_scn = dataclasses.replace(pilot_scn, excitation=design_excitation(pilot_scn, responses, actuation))
    pilot_log = log_from_signals(
        simulate_reusing_loop(pilot_scn).signals, source=f"simulation:{name} (pilot)"
    )
    pilot = least_squares(
        motion_from_log(pilot_log, sample_age_s=age), rate_hz=rate, source=f"{name} (pilot)"
    )

    exc = design_excitation(scn, responses, actuation, force_point_m=pilot.com, band_hz=band_hz)
    res = simulate_reusing_loop(dataclasses.replace(scn, excitation=exc))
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
        peak_current_A=float(peak_currents(res.signals, actuation).max()),
        thesis=thesis,
        log=log,
        rls_history=hist,
        rls_times=times if history else None,
        responses=responses,
    )


def ablation(
    scn: Any, truth: FlotorParams, name: str, final: ConfigurationStudy, actuation: Any
) -> list[dict[str, Any]]:
    """LS errors of ``name`` under the first pass's experiment and with each step of this one added."""
    scn = with_plant(scn, truth, name)
    rate = scn.rate_hz
    age = sample_age(scn)
    rows: list[dict[str, Any]] = []

    def add(label: str, result: IdentificationResult, signals: dict[str, np.ndarray] | None, s: Any) -> None:
        e = errors(result, truth)
        row = {"label": label, **{k: e[k] for k in ("mass_rel", "com_m", "inertia_worst_fraction_of_bound")}}
        if signals is not None:
            row["peak_position_m"], row["peak_angle_rad"] = peak_motion(signals)
            row["peak_current_A"] = float(peak_currents(signals, actuation).max())
        else:
            row.update(
                peak_position_m=s.peak_position_m,
                peak_angle_rad=s.peak_angle_rad,
                peak_current_A=s.peak_current_A,
            )
        rows.append(row)

    thesis_like = design_thesis_excitation(scn)
    sg = simulate_reusing_loop(thesis_like).signals
    lg = log_from_signals(sg, source=f"simulation:{name} (first pass)")
    add(
        "first pass: PRBS low-passed at 15 Hz, force at the origin, common scaling, no timing correction",
        least_squares(motion_from_log(lg), rate_hz=rate, check_excitation=False),
        sg,
        None,
    )
    responses = final.responses if final.responses is not None else closed_loop_responses(scn, actuation)
    sg = simulate_reusing_loop(
        dataclasses.replace(scn, excitation=design_excitation(scn, responses, actuation))
    ).signals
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
    age = sample_age(s_scn)
    rows: dict[str, list[dict[str, Any]]] = {"origin": [], "at_pilot": []}
    for seed in seeds:
        sg = simulate_reusing_loop(dataclasses.replace(s_scn, seed=int(seed))).signals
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
