"""Runs the proof files (proofs/*.py) into a temporary directory; checks verdicts against known answers.

Known answers are derived independently here: the force estimator's poles -200 +- 100i (Hacksel 1993,
Section 3.5, m = 0.5 kg with kp = 25000 N/m, kv = 200 N s/m), the closed forms of the cross-term bounds, and
a direct simulation of the escape state of Theorem 2. Counterexamples are re-evaluated from the stored data.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from workbench.estimation.error_systems import (
    printed_torque_error_system_3d,
    torque_error_system_3d_hemisphere,
)
from workbench.report.section import read_section
from workbench.studies.verification import verify_section
from workbench.verification.proof_runner import (
    ProofResult,
    discover_proof_files,
    polynomial_from_json,
    reevaluate_counterexample,
    run_proof_file,
    state_polynomials,
)

KP_F, KV_F, M = 25000.0, 200.0, 0.5
KP_T, KV_T = 0.16, 0.45


class _Runs:
    """Runs each proof file at most once per module, on demand (only the tests that need it pay for it)."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.results: dict[str, ProofResult] = {}
        self.docs: dict[str, Any] = {}

    def __call__(self, *names: str) -> tuple[Path, dict[str, ProofResult], dict[str, Any]]:
        for n in names:
            if n not in self.results:
                (path,) = discover_proof_files([n])
                self.results[n] = run_proof_file(path, self.out)
                self.docs[n] = json.loads((self.out / f"{n}.json").read_text())
        return self.out, self.results, self.docs


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> _Runs:
    return _Runs(tmp_path_factory.mktemp("proofs"))


def _details(docs: dict[str, Any], proof: str, obligation: str) -> dict[str, Any]:
    return next(o for o in docs[proof]["obligations"] if o["name"] == obligation)["details"]


def _key(results: dict[str, ProofResult], proof: str, obligation: str) -> dict[str, Any]:
    return dict(next(o for o in results[proof].obligations if o.name == obligation).key_numbers)


@pytest.mark.slow
def test_force_estimator(runs: _Runs) -> None:
    _, res, docs = runs("force_estimator")
    r = res["force_estimator"]
    assert r.verdict_of("v1_positive_definite") == "proved"
    assert r.verdict_of("v1_derivative_semidefinite") == "proved"
    assert r.verdict_of("v1_not_strict") == "refuted"
    cx = _details(docs, "force_estimator", "v1_not_strict")["counterexample"]
    vd, ok = reevaluate_counterexample(cx)
    f0 = KP_F * 2.0**-10
    assert vd == 0 and ok and cx["kind"] == "Vdot_zero"
    assert Fraction(cx["state_exact"][0]) != Fraction(f0 / KP_F)  # off the equilibrium
    # The range: a_max = 4 kp kv / (kv^2 + 4 m kp), positivity bound sqrt(kp/m).
    k = _key(res, "force_estimator", "v2_admissible_range")
    a_max = 4 * KP_F * KV_F / (KV_F**2 + 4 * M * KP_F)
    assert r.verdict_of("v2_admissible_range") == "proved"
    assert k["a_max_Vdot"] == pytest.approx(a_max, rel=1e-12)
    assert k["a_min_Vdot"] == pytest.approx(0.0, abs=1e-9)
    assert k["a_bound_V_pd_derived"] == pytest.approx(math.sqrt(KP_F / M), rel=1e-12)
    assert r.verdict_of("v2_inside_1_2") == "proved" and r.verdict_of("v2_inside_49_50") == "proved"
    assert r.verdict_of("v2_three_axes") == "proved"
    assert r.verdict_of("v2_outside") == "refuted"
    vd, ok = reevaluate_counterexample(_details(docs, "force_estimator", "v2_outside")["counterexample"])
    assert vd > 0 and ok
    # Rates against the poles -200 +- 100i: the LMI comes within its bisection width, never above.
    rate = _key(res, "force_estimator", "exponential_rate")
    assert r.verdict_of("exponential_rate") == "proved"
    assert rate["true_rate_1_s"] == pytest.approx(200.0, rel=1e-12)
    assert 200.0 * (1 - 1e-6) <= rate["lmi_rate_1_s"] <= 200.0
    assert rate["v2_family_best_rate_1_s"] == pytest.approx(200.0, rel=1e-6)
    assert r.verdict_of("quadratic_search") == "proved"


def test_torque_1dof(runs: _Runs) -> None:
    _, res, docs = runs("torque_1dof")
    r = res["torque_1dof"]
    for ob in (
        "equilibrium",
        "convex_on_strip",
        "positive_definite_on_strip",
        "positive_definite_tau0_zero_sos",
        "derivative_semidefinite_on_strip",
        "region_4_52",
    ):
        assert r.verdict_of(ob) == "proved", ob
    assert _key(res, "torque_1dof", "equilibrium")["phi_eq_rad"] == pytest.approx(
        2 * math.asin(0.6), rel=1e-12
    )
    cx = _details(docs, "torque_1dof", "derivative_not_strict")["counterexample"]
    vd, ok = reevaluate_counterexample(cx)
    assert r.verdict_of("derivative_not_strict") == "refuted" and vd == 0 and ok
    # Region (4.52), J = 1, tau0 = 0.3 kp: rho = kp cos(phi_eq/2) - tau0 (pi - phi_eq).
    phi_eq, tau0 = 2 * math.asin(0.6), 0.3 * KP_T
    assert _key(res, "torque_1dof", "region_4_52")["rho"] == pytest.approx(
        KP_T * 0.8 - tau0 * (math.pi - phi_eq)
    )
    # Global claim refuted: from the escape state the velocity error grows without bound.
    assert r.verdict_of("global_convergence") == "refuted"
    w0 = _key(res, "torque_1dof", "global_convergence")["escape_w0_rad_s"]

    def f(_t: float, y: np.ndarray) -> list[float]:
        s = math.sin(y[0] / 2)
        return [y[1] - KV_T * s, tau0 - KP_T / 2 * s]

    sol = solve_ivp(f, (0.0, 200.0), [0.0, w0], rtol=1e-9, atol=1e-12)
    assert sol.y[1, -1] > w0 + 0.02 * 200 * 0.5  # grows at least at the certified rate (0.024 1/s^2) in part


def test_salcudean_no_torque(runs: _Runs) -> None:
    _, res, docs = runs("salcudean_no_torque")
    r = res["salcudean_no_torque"]
    for ob in (
        "v1_semidefinite",
        "v2_admissible_range",
        "v2_positive_definite",
        "v2_derivative_negative",
        "no_switching_region",
    ):
        assert r.verdict_of(ob) == "proved", ob
    k = _key(res, "salcudean_no_torque", "v2_admissible_range")
    assert k["a_max_e0_1"] == pytest.approx(4 * KP_T * KV_T / (KV_T**2 + 4 * KP_T), rel=1e-12)
    assert k["a_max_e0_half"] == pytest.approx(4 * KP_T * KV_T / (0.5 * KV_T**2 + 4 * KP_T), rel=1e-12)
    assert r.verdict_of("v2_outside") == "refuted"
    for cx in _details(docs, "salcudean_no_torque", "v2_outside")["counterexamples"].values():
        vd, ok = reevaluate_counterexample(cx)
        assert vd > 0 and ok
    assert r.verdict_of("v3_lower_hemisphere") == "numerical"


@pytest.mark.parametrize("cand", ["v4", "v5", "v6"])
@pytest.mark.parametrize("system", ["derived", "printed"])
@pytest.mark.parametrize("level", ["", "_small"])
def test_torque3d_candidates_refuted(runs: _Runs, cand: str, system: str, level: str) -> None:
    _, res, docs = runs("torque3d_candidates")
    tag = f"{cand}_{system}{level}"
    assert res["torque3d_candidates"].verdict_of(tag) == "refuted"
    cx = _details(docs, "torque3d_candidates", tag)["counterexample"]
    vd, ok = reevaluate_counterexample(cx)
    state = [Fraction(s) for s in cx["state_exact"]]
    assert vd > 0 and ok and state[3] > 0
    assert sum(v * v for v in state[3:]) == 1
    # The stored f is the error system as built now (not a stale copy).
    e_eq = (0.3, 0.2, -0.1) if level == "" else (0.03, 0.02, -0.01)
    tau0 = [KP_T / 2 * v for v in e_eq]
    sys = (
        torque_error_system_3d_hemisphere(np.eye(3), KP_T, KV_T, tau0)
        if system == "derived"
        else printed_torque_error_system_3d(None, KP_T, KV_T, tau0, equation="4.60", hemisphere=True)
    )
    fresh = state_polynomials(sys.f, sys.states)
    stored = [polynomial_from_json(fi) for fi in cx["f"]]
    assert all((a - b).is_zero() for a, b in zip(fresh, stored, strict=True))
    assert res["torque3d_candidates"].verdict_of("tau0_zero_semidefinite") == "proved"


@pytest.mark.slow
def test_example_and_section(runs: _Runs) -> None:
    out, res, _ = runs(*(p.stem for p in discover_proof_files(())))
    assert res["example_custom_candidate"].verdict_of("force_v2_typed") == "proved"
    path = verify_section(out, res, "workbench verify")
    sec = read_section(path)
    claims = {c.claim: c for c in sec.claims}
    force = claims["Force estimator globally exponentially stable (cross-term V2)"]
    assert force.thesis == "Section 4.2, (4.38)-(4.41)" and force.verdict == "confirmed"
    one = claims["One-degree-of-freedom torque estimator converges (Theorem 2)"]
    assert one.thesis == "Section 4.3.1" and one.verdict == "refuted"
    # the section's inputs are what the stage reads: every proof file and the gains (its certificates are
    # outputs)
    assert set(sec.inputs) == {f"proofs/{n}.py" for n in res} | {"models/observers.toml"}
