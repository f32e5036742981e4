"""The report section ``proofs`` of ``workbench verify``: verdict and time tables, notes, thesis claims.

:func:`verify_section` writes ``out_dir/section.json`` from the results of the proof files
(:mod:`workbench.verification.proof_runner`): one row per obligation with its key numbers and the SHA-256 of
its certificate file, the build/solve/wall times per proof (s), the proofs' notes, and the verdicts on the
thesis's claims (Section 4.2: the force estimator; Section 4.3.1: Theorem 2).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from workbench.core.resources import ResourceError, proofs_dir
from workbench.report.section import Block, Claim, Section, file_sha256, input_hashes, write_section
from workbench.verification.proof_runner import OBSERVERS_TOML, ProofResult

__all__ = ["CLAIM_1DOF", "CLAIM_FORCE", "verify_section"]

#: The claims of the thesis the section decides: (claim, where in the thesis).
CLAIM_FORCE = ("Force estimator globally exponentially stable (cross-term V2)", "Section 4.2, (4.38)-(4.41)")
CLAIM_1DOF = ("One-degree-of-freedom torque estimator converges (Theorem 2)", "Section 4.3.1")


def _short(keys: Mapping[str, Any], limit: int = 3) -> str:
    items = []
    for k, v in list(keys.items())[:limit]:
        items.append(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}")
    return "; ".join(items)


def _claims(results: Mapping[str, ProofResult]) -> list[Claim]:
    claims = []
    fr = results.get("force_estimator")
    if fr is None:
        claims.append(
            Claim(*CLAIM_FORCE, "", "not testable here", "proofs/force_estimator.py has not been run")
        )
    else:
        ob = {o.name: o for o in fr.obligations}
        need = [n for n in ob if n.startswith("v2_inside")] + ["v2_admissible_range", "v2_three_axes"]
        verdicts = [ob[n].verdict for n in need if n in ob]
        rng = ob.get("v2_admissible_range")
        rate = ob.get("exponential_rate")
        measured = (
            f"V2 > 0 and V2' < 0 exactly for 0 < a < "
            f"{rng.key_numbers.get('a_max_Vdot', float('nan')):.6g} 1/s "
            f"(= 4 kp kv/(kv^2 + 4 m kp)); V2 > 0 iff a^2 < kp/m"
            if rng
            else "range not computed"
        )
        if rate:
            measured += (
                f"; LMI rate {rate.key_numbers.get('lmi_rate_1_s', 0.0):.6g} 1/s vs eigenvalues "
                f"{rate.key_numbers.get('true_rate_1_s', 0.0):.6g} 1/s"
            )
        if verdicts and all(v == "proved" for v in verdicts):
            claims.append(
                Claim(
                    *CLAIM_FORCE,
                    measured,
                    "confirmed",
                    "V2 certified (engine SOS, exact validation) inside the derived range; refuted "
                    "just outside; the garbled bound after (4.41) is 4 kp kv/(kv^2 + 4 m kp)",
                )
            )
        elif "refuted" in verdicts:
            claims.append(Claim(*CLAIM_FORCE, measured, "refuted", "a V2 inside the range was refuted"))
        else:
            claims.append(
                Claim(*CLAIM_FORCE, measured, "partly confirmed", "some obligations only numerical")
            )
    tr = results.get("torque_1dof")
    if tr is None:
        claims.append(Claim(*CLAIM_1DOF, "", "not testable here", "proofs/torque_1dof.py has not been run"))
    else:
        ob = {o.name: o for o in tr.obligations}
        local = [
            "equilibrium",
            "convex_on_strip",
            "positive_definite_on_strip",
            "derivative_semidefinite_on_strip",
            "region_4_52",
        ]
        local_ok = all(ob.get(n) is not None and ob[n].verdict == "proved" for n in local)
        glob = ob.get("global_convergence")
        region = ob.get("region_4_52")
        measured = (
            f"V (4.45) convex and positive definite on the strip, V' = -(kv/2) cos(phi/2) phi'^2, region "
            f"(4.52) rho = {region.key_numbers.get('rho', float('nan')):.6g}"
            if region
            else ""
        )
        if glob is not None and glob.verdict == "refuted":
            w0 = glob.key_numbers.get("escape_w0_rad_s", 0.0)
            measured += f"; running solution from (phi, w) = (0, {w0:g} rad/s)"
            claims.append(
                Claim(
                    *CLAIM_1DOF,
                    measured,
                    "refuted",
                    "the global claim fails: an exact escape certificate gives a trajectory whose "
                    "velocity error grows without bound; "
                    + (
                        "the Lyapunov ingredients and the region of attraction (4.52) are proved"
                        if local_ok
                        else "some local ingredients not proved"
                    ),
                )
            )
        elif local_ok and glob is not None and glob.verdict == "proved":
            claims.append(Claim(*CLAIM_1DOF, measured, "confirmed", "all obligations proved"))
        elif local_ok:
            claims.append(
                Claim(
                    *CLAIM_1DOF,
                    measured,
                    "partly confirmed",
                    "local part proved; the global part only numerical",
                )
            )
        else:
            claims.append(Claim(*CLAIM_1DOF, measured, "partly confirmed", "some obligations not proved"))
    return claims


def _proof_files(results: Mapping[str, ProofResult]) -> list[Path]:
    """The built-in proof files (``proofs/<name>.py``) behind the results, those that exist, sorted."""
    try:
        root = proofs_dir()
    except ResourceError:
        return []
    return [root / f"{n}.py" for n in sorted(results) if (root / f"{n}.py").is_file()]


def _summary(results: Mapping[str, ProofResult], claims: tuple[Claim, ...]) -> str:
    """The section's key result: obligations per verdict and the verdicts on the thesis's claims."""
    obligations = [o for r in results.values() for o in r.obligations]
    counts = {v: sum(o.verdict == v for o in obligations) for v in ("proved", "refuted", "numerical", "open")}
    words = {
        "proved": "proved (certificate passed the solver-independent check)",
        "refuted": "refuted (exact counterexample)",
        "numerical": "numerical evidence only",
        "open": "open",
    }
    head = (
        f"{len(obligations)} obligations in {len(results)} proof file{'s' if len(results) != 1 else ''}: "
        + ", ".join(f"{n} {words[v]}" for v, n in counts.items() if n)
        + "."
    )
    return "\n".join([head, *(f"{c.claim}: {c.verdict}." for c in claims)])


def verify_section(out_dir: Path, results: Mapping[str, ProofResult], command: str) -> Path:
    """Write the report section ``proofs`` (``out_dir/section.json``) for the given results.

    Parameters
    ----------
    out_dir : Path
        The directory holding the certificates ``<proof>.json``; the section is written there.
    results : mapping
        Proof name to its :class:`~workbench.verification.proof_runner.ProofResult`.
    command : str
        The command line recorded in the section.

    Returns
    -------
    Path
        The section file.
    """
    out_dir = Path(out_dir)
    rows = []
    for name in sorted(results):
        r = results[name]
        cert = out_dir / f"{name}.json"
        digest = file_sha256(cert) if cert.is_file() else "missing"
        for o in r.obligations:
            rows.append((name, o.name, o.verdict, _short(o.key_numbers), o.certificate, digest))
    times = tuple(
        (n, f"{r.build_time_s:.3f}", f"{r.solve_time_s:.3f}", f"{r.wall_time_s:.3f}")
        for n, r in sorted(results.items())
    )
    notes = [f"{n}: {t}" for n, r in sorted(results.items()) for t in r.notes]
    claims = tuple(_claims(results))
    text = (
        "Each obligation of Chapter 4 is a proof file in proofs/. 'proved' means a certificate passed a "
        "check that "
        "trusts no solver (exact validation of SOS Gram matrices, exact polynomial identities, exact "
        "rational "
        "pivots); 'refuted' means a stored state with exact rational coordinates at which the condition "
        "fails in "
        "exact arithmetic; 'numerical' is evidence only. Certificates are the JSON files listed "
        "(SHA-256, first "
        "16 hex digits). sgn(e0) is handled on the hemisphere e0 >= 0 with sgn = +1 (polynomial); e0 < "
        "0 follows "
        "by the symmetry q -> -q."
    )
    section = Section(
        "proofs",
        "Stability proofs (Chapter 4)",
        command,
        inputs=input_hashes([*_proof_files(results), OBSERVERS_TOML]),
        summary=_summary(results, claims),
        blocks=(
            Block("text", text),
            Block(
                "table",
                "Verdict per obligation",
                ("proof", "obligation", "verdict", "key numbers", "certificate", "sha256"),
                tuple(rows),
            ),
            Block("table", "Time per proof (s)", ("proof", "build", "solve", "wall"), times),
            Block("text", "\n\n".join(notes)),
        ),
        claims=claims,
    )
    return write_section(out_dir, section)
