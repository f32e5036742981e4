"""``workbench lyapunov check`` and ``workbench verify``: typed Lyapunov candidates and the proof files.

``workbench lyapunov check SYSTEM --candidate EXPR [--params k=v ...] [--json]`` parses ``EXPR`` (safely, by
:func:`workbench.lyapunov.parse_expression`; never ``eval``) in the named states of a built-in error system,
checks it with :func:`workbench.lyapunov.check_candidate` and prints the verdict, ``V'`` and any
counterexample. Systems (all DERIVED by :mod:`workbench.estimation.error_systems` unless named ``printed``):

* ``force``: states ``x_err_x``, ``v_err_x`` (or ``_y``, ``_z`` with a 3-vector ``f0``); helpers ``xdot_x``
  (the rate of ``x_err``) and ``y_x = x_err - f0/kp`` (4.39); parameters ``m`` (kg), ``kp`` (N/m), ``kv``
  (N s/m), ``f0`` (N; one number or ``fx,fy,fz``).
* ``torque1d``: states ``phi``, ``w``; parameters ``J``, ``kp``, ``kv``, ``tau0``. The candidate may use
  ``sin``/``cos`` of multiples of ``phi/2``; it is recast in ``s = sin(phi/2)``, ``c = cos(phi/2)`` on the
  strip ``c >= 0``, ``s^2 + c^2 = 1`` (so ``phi`` may not appear outside sin/cos).
* ``torque3d`` / ``torque3d-printed``: states ``mu_x, mu_y, mu_z, e0, e_x, e_y, e_z`` on the hemisphere
  ``e0 >= 0`` (``sgn(e0) = +1``) of the unit sphere; helpers ``Om_x, Om_y, Om_z`` (``J^-1 (mu - kv e)``);
  parameters ``J`` (one number: ``J I``, kg m^2; the printed (4.60) needs 1), ``kp``, ``kv``, ``tau0``
  (``tx,ty,tz``).

Other ``--params`` names are constants of the expression (e.g. a cross-term ``a``). Exit status 0 when the
check ran (whatever the verdict), 2 on bad input.

``workbench verify [PROOF ...] [--out DIR]`` runs the proof files (:mod:`workbench.verification.proof_runner`) with a
progress bar, prints a summary table and writes the report section ``proofs`` (``DIR/section.json``); exit
status 1 if a proof file failed to run.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from workbench.lyapunov import Domain, check_candidate, half_angle_substitution, parse_expression
from workbench.verification.proof_runner import (
    PROOFS_DIR,
    ProofResult,
    discover_proof_files,
    equilibrium_list,
    load_result,
    polynomial_text,
    run_proof_file,
    state_polynomials,
    thesis_gains,
)

__all__ = [
    "SYSTEM_NAMES",
    "BuiltSystem",
    "build_system",
    "check_typed_candidate",
    "register",
    "verify_section",
]

log = logging.getLogger(__name__)

SYSTEM_NAMES = ("force", "torque1d", "torque3d", "torque3d-printed")
DEFAULT_OUT = Path("build") / "proofs"
CLAIM_FORCE = ("Force estimator globally exponentially stable (cross-term V2)", "Section 4.2, (4.38)-(4.41)")
CLAIM_1DOF = ("One-degree-of-freedom torque estimator converges (Theorem 2)", "Section 4.3.1")


@dataclass(frozen=True, eq=False)
class BuiltSystem:
    """A system ready for :func:`check_candidate` and the symbols a typed candidate may use.

    Attributes
    ----------
    name, description : str
    x : casadi.SX
        Analysis state (for ``torque1d`` the recast ``(s, c, w)``).
    f : casadi.SX
        Vector field in ``x``.
    state_names : tuple of str
        Names of ``x``.
    symbols : dict
        Names usable in a candidate: the typed states, helpers and numeric parameters.
    domain : Domain or None
    equilibrium : list of float
        In ``x``.
    params : dict
        The parameter values used.
    recast : tuple or None
        ``(phi, s, c)`` for the half-angle recast of ``torque1d``.
    sample_radius : list of float
        Falsifier box half-widths in ``x``.
    """

    name: str
    description: str
    x: Any
    f: Any
    state_names: tuple[str, ...]
    symbols: dict[str, Any]
    domain: Domain | None
    equilibrium: list[float]
    params: dict[str, Any]
    recast: tuple[Any, Any, Any] | None
    sample_radius: list[float]


def _numbers(name: str, text: str) -> list[float]:
    try:
        vals = [float(t) for t in text.split(",")]
    except ValueError:
        raise ValueError(f"--params {name}={text}: expected a number or comma-separated numbers") from None
    if not all(np.isfinite(vals)):
        raise ValueError(f"--params {name}={text}: numbers must be finite")
    return vals


def parse_params(items: Sequence[str]) -> dict[str, list[float]]:
    """``["k=v", "tau0=0.01,0,0"]`` to a dict of number lists (``ValueError`` naming the bad item)."""
    out: dict[str, list[float]] = {}
    for it in items:
        if "=" not in it:
            raise ValueError(f"--params item {it!r}: expected NAME=VALUE")
        k, v = it.split("=", 1)
        k = k.strip()
        if not k.isidentifier():
            raise ValueError(f"--params item {it!r}: {k!r} is not a name")
        if k in out:
            raise ValueError(f"--params: {k} given twice")
        out[k] = _numbers(k, v.strip())
    return out


def _scalar(params: dict[str, list[float]], key: str, default: float) -> float:
    v = params.get(key, [default])
    if len(v) != 1:
        raise ValueError(f"--params {key}: expected one number, got {len(v)}")
    return v[0]


def _vec3(params: dict[str, list[float]], key: str) -> list[float]:
    v = params.get(key, [0.0, 0.0, 0.0])
    if len(v) != 3:
        raise ValueError(f"--params {key}: expected three numbers tx,ty,tz, got {len(v)}")
    return v


def build_system(name: str, params: Mapping[str, Sequence[float]] | None = None) -> BuiltSystem:
    """Build a named error system (see the module notes); unknown names raise ``ValueError``."""
    from workbench.estimation.error_systems import (
        force_error_system,
        printed_torque_error_system_3d,
        torque_error_system_1d,
        torque_error_system_3d_hemisphere,
    )

    p = {k: list(v) for k, v in (params or {}).items()}
    gains = thesis_gains()
    if name == "force":
        known = {"m", "kp", "kv", "f0"}
        m, kp, kv = (
            _scalar(p, "m", 0.5),
            _scalar(p, "kp", gains["kp_force"]),
            _scalar(p, "kv", gains["kv_force"]),
        )
        f0 = p.get("f0", [0.0])
        if len(f0) not in (1, 3):
            raise ValueError(f"--params f0: expected 1 or 3 numbers, got {len(f0)}")
        sys_ = force_error_system(m, kp, kv, f0)
        n = len(f0)
        axes = ("x", "y", "z")[:n]
        sym: dict[str, Any] = {nm: sys_.states[i] for i, nm in enumerate(sys_.state_names)}
        for i, a in enumerate(axes):
            sym[f"xdot_{a}"] = sys_.f[i]
            sym[f"y_{a}"] = sys_.states[i] - f0[i] / kp
        eq = equilibrium_list(sys_)
        vals = {"m": m, "kp": kp, "kv": kv}
        sym.update(vals)
        radius = [max(1e-3, 4 * abs(v)) for v in eq]
        built = BuiltSystem(
            name,
            sys_.description,
            sys_.states,
            sys_.f,
            sys_.state_names,
            sym,
            None,
            eq,
            {**vals, "f0": f0},
            None,
            radius,
        )
    elif name == "torque1d":
        known = {"J", "kp", "kv", "tau0"}
        J, kp = _scalar(p, "J", 1.0), _scalar(p, "kp", gains["kp_torque"])
        kv, tau0 = _scalar(p, "kv", gains["kv_torque"]), _scalar(p, "tau0", 0.0)
        if abs(J * tau0) >= kp / 2:
            raise ValueError(f"torque1d: |J tau0| = {abs(J * tau0):g} must be < kp/2 = {kp / 2:g} (3.31)")
        sys_ = torque_error_system_1d(J, kp, kv, tau0)
        phi, w = sys_.states[0], sys_.states[1]
        s, c = ca.SX.sym("s"), ca.SX.sym("c")
        f_sc, circle = half_angle_substitution(sys_.f, phi, s, c)
        x = ca.vertcat(s, c, w)
        field = ca.vertcat(c / 2 * f_sc[0], -s / 2 * f_sc[0], f_sc[1])
        lam = 2 * J * tau0 / kp
        eq = [lam, float(np.sqrt(1 - lam * lam)), kv / J * lam]
        vals = {"J": J, "kp": kp, "kv": kv, "tau0": tau0}
        sym = {"phi": phi, "w": w, **vals}
        built = BuiltSystem(
            name,
            sys_.description,
            x,
            field,
            ("s", "c", "w"),
            sym,
            Domain(inequalities=(c,), equalities=(circle,)),
            eq,
            vals,
            (phi, s, c),
            [1.0, 1.0, 1.0],
        )
    elif name in ("torque3d", "torque3d-printed"):
        known = {"J", "kp", "kv", "tau0"}
        J = _scalar(p, "J", 1.0)
        kp, kv = _scalar(p, "kp", gains["kp_torque"]), _scalar(p, "kv", gains["kv_torque"])
        tau3 = _vec3(p, "tau0")
        if name == "torque3d":
            sys_ = torque_error_system_3d_hemisphere(J * np.eye(3), kp, kv, tau3)
        else:
            if J != 1.0:
                raise ValueError("torque3d-printed is (4.60), the unit sphere: J must be 1")
            sys_ = printed_torque_error_system_3d(None, kp, kv, tau3, equation="4.60", hemisphere=True)
        e_eq = 2 / kp * J * np.asarray(tau3)
        if float(e_eq @ e_eq) >= 1:
            raise ValueError(f"{name}: |(2/kp) J tau0| = {np.linalg.norm(e_eq):g} must be < 1 (3.31)")
        x = sys_.states
        sym = {nm: x[i] for i, nm in enumerate(sys_.state_names)}
        om = ca.SX(sys_.aux["w_rel"])
        sym.update({"Om_x": om[0], "Om_y": om[1], "Om_z": om[2]})
        vals = {"J": J, "kp": kp, "kv": kv}
        sym.update(vals)
        e0, e = x[3], x[4:7]
        eq = equilibrium_list(sys_)
        built = BuiltSystem(
            name,
            sys_.description,
            x,
            sys_.f,
            sys_.state_names,
            sym,
            Domain(inequalities=(e0,), equalities=(e0**2 + ca.dot(e, e) - 1,)),
            eq,
            {**vals, "tau0": tau3},
            None,
            [0.3] * 7,
        )
    else:
        raise ValueError(f"unknown system {name!r} (known: {', '.join(SYSTEM_NAMES)})")
    extra = {k: v for k, v in p.items() if k not in known}
    for k, v in extra.items():
        if k in built.symbols:
            raise ValueError(f"--params {k}: clashes with a state or helper of system {name}")
        if len(v) != 1:
            raise ValueError(f"--params {k}: an expression constant must be one number")
        built.symbols[k] = v[0]
    return built


def check_typed_candidate(
    system: str, candidate: str, params: Mapping[str, Sequence[float]] | None = None, seed: int = 0
) -> dict[str, Any]:
    """Parse and check a typed candidate; returns a JSON-ready dict (verdicts, ``V'``, counterexamples).

    Raises
    ------
    ValueError
        Unknown system or parameter, a syntax error or unknown symbol in the candidate, a candidate that is
        not polynomial in the analysis state (e.g. ``phi`` outside sin/cos for ``torque1d``), or a parameter
        constant that the candidate does not use.
    """
    b = build_system(system, params)
    V = parse_expression(candidate, b.symbols)
    for k in params or {}:
        if k not in b.params and not _mentions(candidate, k):
            raise ValueError(
                f"--params {k} is neither a parameter of {system} ({', '.join(b.params)}) nor used "
                "in the candidate"
            )
    if b.recast is not None:
        phi, s, c = b.recast
        V, _ = half_angle_substitution(V, phi, s, c)
        if ca.depends_on(V, phi):
            raise ValueError(
                "the candidate contains phi outside sin/cos of multiples of phi/2: it is not a polynomial "
                "in (s, c, w) after the half-angle recast (see proofs/torque_1dof.py for such a V)"
            )
    res = check_candidate(
        V, b.f, b.x, b.domain, equilibrium=b.equilibrium, seed=seed, sample_radius=b.sample_radius
    )
    names = list(b.state_names)
    vp = state_polynomials([V], b.x)[0]
    vdot = vp.lie_derivative(state_polynomials(b.f, b.x))
    return {
        "system": system,
        "description": b.description,
        "candidate": candidate,
        "params": b.params,
        "analysis_state": names,
        "domain": "strip c >= 0 of s^2 + c^2 = 1 (s = sin(phi/2), c = cos(phi/2))"
        if system == "torque1d"
        else (
            "hemisphere e0 >= 0 of the unit sphere, sgn(e0) = +1" if b.domain is not None else "everywhere"
        ),
        "equilibrium": b.equilibrium,
        "V": polynomial_text(vp, names),
        "Vdot": polynomial_text(vdot, names),
        "verdict": res.status,
        "positive_definite": {"status": res.positive_definite.status, "reason": res.positive_definite.reason},
        "derivative_negative_definite": {
            "status": res.derivative_negative_definite.status,
            "reason": res.derivative_negative_definite.reason,
        },
        "derivative_negative_semidefinite": {
            "status": res.derivative_negative_semidefinite.status,
            "reason": res.derivative_negative_semidefinite.reason,
        },
        "counterexamples": [asdict(cx) for cx in res.counterexamples],
        "build_time_s": res.build_time_s,
        "solve_time_s": res.solve_time_s,
    }


def _mentions(text: str, name: str) -> bool:
    import io
    import tokenize

    try:
        return any(
            t.type == tokenize.NAME and t.string == name
            for t in tokenize.generate_tokens(io.StringIO(text).readline)
        )
    except (tokenize.TokenError, SyntaxError):
        return False


def _check(args: argparse.Namespace) -> int:
    try:
        out = check_typed_candidate(
            args.system, args.candidate, parse_params(args.params or []), seed=args.seed
        )
    except ValueError as exc:
        print(f"workbench: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(out, indent=1, default=float))
        return 0
    print(f"system      {out['system']}: {out['description']}")
    print(f"domain      {out['domain']}; state {', '.join(out['analysis_state'])}")
    print(f"V           {out['V']}")
    print(f"V'          {out['Vdot']}")
    for key, label in (
        ("positive_definite", "V > 0"),
        ("derivative_negative_definite", "V' < 0"),
        ("derivative_negative_semidefinite", "V' <= 0"),
    ):
        r = out[key]
        print(f"{label:<11} {r['status']}" + (f"  ({r['reason']})" if r["reason"] else ""))
    print(f"verdict     {out['verdict']}")
    for cx in out["counterexamples"]:
        state = ", ".join(f"{n}={v:.6g}" for n, v in zip(out["analysis_state"], cx["x"], strict=True))
        print(
            f"counterexample ({cx['kind']}, {'exact sign' if cx['exact'] else 'float'}): {state}; "
            f"V = {cx['V']:.6g}, V' = {cx['Vdot']:.6g}"
        )
    print(f"time        build {out['build_time_s']:.3f} s, solve {out['solve_time_s']:.3f} s")
    return 0


# -- verify ------------------------------------------------------------------------------------------------
def _short(keys: Mapping[str, Any], limit: int = 3) -> str:
    items = []
    for k, v in list(keys.items())[:limit]:
        items.append(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}")
    return "; ".join(items)


def _claims(results: Mapping[str, ProofResult]) -> list[Any]:
    from workbench.report.section import Claim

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


def verify_section(out_dir: Path, results: Mapping[str, ProofResult], command: str) -> Path:
    """Write the report section ``proofs`` (``out_dir/section.json``) for the given results."""
    from workbench.report.section import Block, Section, file_sha256, write_section

    out_dir = Path(out_dir)
    rows, inputs = [], {}
    for name in sorted(results):
        r = results[name]
        cert = out_dir / f"{name}.json"
        digest = file_sha256(cert) if cert.is_file() else "missing"
        inputs[cert.name] = digest
        for o in r.obligations:
            rows.append((name, o.name, o.verdict, _short(o.key_numbers), o.certificate, digest))
    times = tuple(
        (n, f"{r.build_time_s:.3f}", f"{r.solve_time_s:.3f}", f"{r.wall_time_s:.3f}")
        for n, r in sorted(results.items())
    )
    notes = [f"{n}: {t}" for n, r in sorted(results.items()) for t in r.notes]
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
        inputs=inputs,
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
        claims=tuple(_claims(results)),
    )
    return write_section(out_dir, section)


def _verify(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    out = Path(args.out)
    try:
        files = discover_proof_files(args.proofs or ())
    except FileNotFoundError as exc:
        print(f"workbench: error: {exc}", file=sys.stderr)
        return 2
    results: dict[str, ProofResult] = {}
    failed: list[str] = []
    bar = tqdm(files, desc="proofs", unit="proof", file=sys.stderr, disable=None)
    for path in bar:
        bar.set_postfix_str(path.stem)
        try:
            results[path.stem] = run_proof_file(path, out)
        except Exception as exc:  # a broken proof file must not hide the others' results
            log.exception("proof %s failed", path.stem)
            failed.append(f"{path.stem}: {type(exc).__name__}: {exc}")
    # Keep the section complete: earlier certificates of proofs not run now are included (marked by file).
    for path in discover_proof_files(()):
        cert = out / f"{path.stem}.json"
        if path.stem not in results and path.stem not in {f.split(":")[0] for f in failed} and cert.is_file():
            try:
                results[path.stem] = load_result(cert)
            except ValueError as exc:
                log.warning("ignoring %s: %s", cert, exc)
    width = max((len(f"{r.name}.{o.name}") for r in results.values() for o in r.obligations), default=20)
    print(f"{'obligation':<{width}}  {'verdict':<10} {'build s':>8} {'solve s':>8} {'wall s':>8}")
    for r in results.values():
        for o in r.obligations:
            print(
                f"{r.name + '.' + o.name:<{width}}  {o.verdict:<10} {o.build_time_s:8.3f} "
                f"{o.solve_time_s:8.3f} "
                f"{o.wall_time_s:8.3f}"
            )
    counts = {
        v: sum(o.verdict == v for r in results.values() for o in r.obligations)
        for v in ("proved", "refuted", "numerical", "open")
    }
    print(
        "summary: "
        + ", ".join(f"{v} {n}" for v, n in counts.items())
        + f"; {len(failed)} proof file(s) failed"
    )
    for f in failed:
        print(f"FAILED {f}")
    cmd = "workbench verify" + "".join(f" {p}" for p in (args.proofs or ())) + f" --out {args.out}"
    section = verify_section(out, results, cmd)
    print(section)
    return 1 if failed else 0


def register(subparsers: Any) -> None:
    """Add ``lyapunov`` (with ``check``) and ``verify`` to the ``workbench`` command."""
    p = subparsers.add_parser(
        "lyapunov",
        help="check a typed Lyapunov candidate on a built-in error system",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="lyapunov_command", required=True)
    c = sub.add_parser("check", help="check CANDIDATE on SYSTEM")
    c.add_argument("system", choices=SYSTEM_NAMES, help="error system")
    c.add_argument(
        "--candidate", required=True, help="the candidate V as an expression in the system's states"
    )
    c.add_argument(
        "--params", nargs="*", metavar="NAME=VALUE", help="system parameters and expression constants"
    )
    c.add_argument("--seed", type=int, default=0, help="falsifier seed")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(func=_check)
    v = subparsers.add_parser(
        "verify", help=f"run the proof files in {PROOFS_DIR.name}/ and write the proofs section"
    )
    v.add_argument("proofs", nargs="*", help="proof names (file stems) or paths; default all")
    v.add_argument("--out", default=str(DEFAULT_OUT), help=f"output directory (default {DEFAULT_OUT})")
    v.set_defaults(func=_verify)
