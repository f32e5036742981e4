"""``workbench lyapunov ...`` (check, roa, find, validate) and ``workbench verify``: argument parsing and
printing; the work is done by :mod:`workbench.lyapunov` and :mod:`workbench.verification`."""

from __future__ import annotations

import argparse
import logging
import math
import re
import sys
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from workbench.core.errors import (
    EXIT_CHECK_FAILED,
    EXIT_OK,
    EXIT_UNTRUSTWORTHY,
    BadInputError,
    CheckFailedError,
    UntrustworthyResultError,
)
from workbench.core.json_io import dumps
from workbench.core.resources import builtin_names
from workbench.lyapunov.certificate_file import (
    SavedCertificate,
    certify_claim,
    check_certificate,
    claim_for_system,
    load_certificate,
    save_certificate,
)
from workbench.lyapunov.polynomial import polynomial_from_sx
from workbench.lyapunov.system_file import SYSTEM_MAX_DEGREE, SystemDefinition, load_system, resolve_system
from workbench.studies.verification import verify_section
from workbench.verification.builtin_systems import SYSTEM_NAMES, BuiltSystem, build_system
from workbench.verification.proof_runner import (
    PROOFS_DIR,
    ProofResult,
    discover_proof_files,
    load_result,
    polynomial_text,
    run_proof_file,
)
from workbench.verification.typed_candidate import check_typed_candidate

# The library names this module offered before they moved (to workbench.verification and
# workbench.studies.verification) stay importable from it.
__all__ = [
    "SYSTEM_NAMES",
    "BuiltSystem",
    "build_system",
    "check_typed_candidate",
    "parse_params",
    "register",
    "verify_section",
]

log = logging.getLogger(__name__)

DEFAULT_OUT = Path("build") / "proofs"
#: Relative back-offs below a validated level tried when the saved certificate must be re-solved.
SAVE_BACKOFFS = (0.0, 1e-6, 1e-4, 1e-3, 1e-2)

_SYSTEM_HELP = "a system file (TOML, see docs/system_files.md) or a built-in system: " + ", ".join(
    n.removeprefix("systems/") for n in builtin_names("systems")
)

_GROUP_HELP = """\
Lyapunov analysis of a polynomial system given as a system file (TOML; the format is in
docs/system_files.md) or as a built-in name. Built-in systems: the thesis's error systems
force, torque1d, torque3d, torque3d-printed (derived, except the printed one), and vdp
(time-reversed Van der Pol), cubic (x' = -x + x^3), degenerate (x' = -x^3 + x^5).

Expressions (candidates, shapes, domains) use the states, the file's helpers and parameters,
numbers, + - * / ^, parentheses and sqrt, sin, cos; they are read by a safe parser with
bounded work (length, nesting, exponent, degree and term limits; the message names the limit).

"proved" always means a certificate passed the solver-independent exact check; save it with
--save-certificate FILE and re-check it later, without a solver, with 'validate'.

Exit status: 0 the result is trustworthy (proved, or refuted by an exact counterexample);
1 a certificate or check that was asked for does not hold; 2 bad input (the message names
the file, table, key or text); 3 the command ran but could not decide (the solver failed or
was inaccurate, or no certificate validated): never reported as "refuted".

examples:
  workbench lyapunov check vdp --candidate "1.5*x1^2 - x1*x2 + x2^2"
  workbench lyapunov roa vdp --candidate "1.5*x1^2 - x1*x2 + x2^2" --plot vdp.png
  workbench lyapunov find cubic --degree 2 --domain "1 - x^2"
  workbench lyapunov validate vdp_roa.json
"""


# -- parameters -------------------------------------------------------------------------------------------
def _numbers(name: str, text: str) -> list[float]:
    try:
        vals = [float(t) for t in text.split(",")]
    except ValueError:
        raise BadInputError(f"--params {name}={text}: expected a number or comma-separated numbers") from None
    if not all(np.isfinite(vals)):
        raise BadInputError(f"--params {name}={text}: numbers must be finite")
    return vals


def parse_params(items: Sequence[str]) -> dict[str, list[float]]:
    """``["k=v", "tau0=0.01,0,0"]`` to a dict of number lists (``BadInputError`` naming the bad item)."""
    out: dict[str, list[float]] = {}
    for it in items:
        if "=" not in it:
            raise BadInputError(f"--params item {it!r}: expected NAME=VALUE")
        k, v = it.split("=", 1)
        k = k.strip()
        if not k.isidentifier():
            raise BadInputError(f"--params item {it!r}: {k!r} is not a name")
        if k in out:
            raise BadInputError(f"--params: {k} given twice")
        out[k] = _numbers(k, v.strip())
    return out


def _mentions(text: str, name: str) -> bool:
    return re.search(rf"(?<![\w]){re.escape(name)}(?![\w])", text) is not None


def _load(args: argparse.Namespace, texts: Sequence[str]) -> tuple[SystemDefinition, dict[str, float]]:
    """The system with the declared ``--params`` applied, and the other ones as expression constants."""
    path = resolve_system(args.system)
    params = parse_params(args.params or [])
    declared = load_system(path, max_degree=args.max_degree).parameter_names
    overrides = {k: v for k, v in params.items() if k in declared}
    system = load_system(path, overrides, max_degree=args.max_degree)
    constants: dict[str, float] = {}
    for k, v in params.items():
        if k in declared:
            continue
        if not any(_mentions(t, k) for t in texts):
            raise BadInputError(
                f"--params {k} is neither a parameter of {system.name} ({', '.join(declared) or 'none'}) nor "
                "used in the expressions given"
            )
        if len(v) != 1:
            raise BadInputError(f"--params {k}: an expression constant must be one number")
        constants[k] = v[0]
    return system, constants


def _candidate(
    system: SystemDefinition, text: str, constants: dict[str, float], what: str
) -> tuple[str, Any]:
    """A candidate given as an expression or as the name of one of the file's ``[[candidates]]``."""
    named = dict(system.candidates)
    if text in named and text not in system.symbols:
        text = named[text]
    return text, system.parse(text, what, constants)


def _states_json(system: SystemDefinition) -> list[dict[str, str]]:
    return [{"name": n, "unit": u} for n, u in zip(system.state_names, system.state_units, strict=True)]


def _finite(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def _emit_json(data: dict[str, Any]) -> None:
    print(dumps(data))


def _save(
    system: SystemDefinition, V: Any, rho: float | None, path: str, centred: bool = False
) -> tuple[str, float | None]:
    """Write a certificate of the sublevel claim at ``rho`` (or, for ``rho`` None or infinite, of the
    Lyapunov claim), backing off slightly below ``rho`` if the re-solved one does not validate.

    Raises
    ------
    UntrustworthyResultError
        No certificate validated (nothing is written).
    """
    if rho is None or not math.isfinite(rho):
        claim = claim_for_system(system, V, "lyapunov", centred=centred)
        saved, cert = certify_claim(claim)
        if not cert.proved:
            raise UntrustworthyResultError(
                f"--save-certificate {path}: the re-solved Lyapunov certificate did not validate "
                f"({cert.reason}); nothing written"
            )
        save_certificate(saved, path)
        return path, None
    last = ""
    vdeg = polynomial_from_sx(V if centred else system.centred(V), system.x, system.limits).degree
    for backoff in SAVE_BACKOFFS:
        level = rho * (1 - backoff)
        claim = claim_for_system(system, V, "sublevel", rho=level, centred=centred)
        for mdeg in (None, max(2, vdeg), max(2, vdeg) + 2):
            saved, cert = certify_claim(claim, multiplier_degree=mdeg)
            if cert.proved:
                save_certificate(saved, path)
                return path, level
            last = cert.reason
    raise UntrustworthyResultError(
        f"--save-certificate {path}: no certificate of V' < 0 on {{V <= rho}} validated at "
        f"rho = {rho:.6g} or up to 1% below ({last}); nothing written"
    )


def _check_out_path(path: str | None, flag: str) -> None:
    """Refuse an output path whose directory does not exist or which is a directory (before any work)."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise BadInputError(f"{flag} {p}: is a directory, expected a file name")
    if not p.parent.exists():
        raise BadInputError(f"{flag} {p}: the directory {p.parent} does not exist")


# -- check ------------------------------------------------------------------------------------------------
def _check(args: argparse.Namespace) -> int:
    from workbench.lyapunov.check import check_candidate

    _check_out_path(args.save_certificate, "--save-certificate")
    system, constants = _load(args, [args.candidate])
    text, V = _candidate(system, args.candidate, constants, "--candidate")
    res = check_candidate(
        V,
        system.f,
        system.x,
        system.domain,
        equilibrium=list(system.equilibrium),
        seed=args.seed,
        sample_radius=list(system.state_scales),
    )
    names = list(system.state_names)
    vp = polynomial_from_sx(V, system.x, system.limits)
    vdot = vp.lie_derivative(list(system.field_polynomials))
    verdict = res.status
    saved_to: str | None = None
    if args.save_certificate and verdict == "proved":
        saved_to, _ = _save(system, V, None, args.save_certificate)
    out: dict[str, Any] = {
        "system": system.name,
        "file": system.origin,
        "description": system.description,
        "states": _states_json(system),
        "parameters": {
            k: {"value": v, "unit": system.parameter_units[k]} for k, v in system.parameters.items()
        },
        "equilibrium": list(system.equilibrium),
        "domain": dict(system.domain_text) if system.domain is not None else "everywhere",
        "candidate": text,
        "V": polynomial_text(vp, names),
        "Vdot": polynomial_text(vdot, names),
        "verdict": verdict,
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
        "certificate_file": saved_to,
        "build_time_s": res.build_time_s,
        "solve_time_s": res.solve_time_s,
    }
    if args.json:
        _emit_json(out)
    else:
        dom = (
            "everywhere"
            if system.domain is None
            else "; ".join(
                [f"{g} >= 0" for g in system.domain_text.get("inequalities", ())]
                + [f"{h} = 0" for h in system.domain_text.get("equalities", ())]
            )
        )
        print(f"system      {system.name}: {system.description}")
        print(f"domain      {dom}; state {', '.join(names)}")
        print(f"V           {out['V']}")
        print(f"V'          {out['Vdot']}")
        for key, label in (
            ("positive_definite", "V > 0"),
            ("derivative_negative_definite", "V' < 0"),
            ("derivative_negative_semidefinite", "V' <= 0"),
        ):
            r = out[key]
            print(f"{label:<11} {r['status']}" + (f"  ({r['reason']})" if r["reason"] else ""))
        print(f"verdict     {verdict}")
        for cx in res.counterexamples:
            state = ", ".join(f"{n}={v:.6g}" for n, v in zip(names, cx.x, strict=True))
            print(
                f"counterexample ({cx.kind}, {'exact sign' if cx.exact else 'float'}): {state}; "
                f"V = {cx.V:.6g}, V' = {cx.Vdot:.6g}"
            )
        if saved_to:
            print(f"certificate {saved_to}")
        print(f"time        build {res.build_time_s:.3f} s, solve {res.solve_time_s:.3f} s")
    return EXIT_OK if verdict in ("proved", "refuted") else EXIT_UNTRUSTWORTHY


# -- roa --------------------------------------------------------------------------------------------------
def _centred_field(system: SystemDefinition) -> Any:
    fc = system.centred(system.f)
    from fractions import Fraction

    zero = [Fraction(0)] * system.nstates
    res = [
        float(p.substitute_shift(list(system.equilibrium)).evaluate_exact(zero))
        for p in system.field_polynomials
    ]
    if any(r != 0 for r in res):
        raise BadInputError(
            f"{system.origin}: roa needs an equilibrium at which the field vanishes exactly; at "
            f"{list(system.equilibrium)} the residual is {max(abs(r) for r in res):.3g} (rounding of an "
            "irrational equilibrium): use 'check', or parameters with an exact equilibrium"
        )
    return fc


def _witness(f: Any, x: Any, V: Any, scales: Sequence[float], seed: int) -> list[float] | None:
    """The sampled state with ``V' >= 0`` of least ``V`` (what bounds the level from above), if any."""
    vdot = ca.mtimes(ca.gradient(V, x).T, f)
    fun = ca.Function("witness", [x], [V, vdot])
    rng = np.random.default_rng(seed)
    n = x.numel()
    pts = rng.uniform(-1, 1, size=(20000, n)) * 4 * np.asarray(scales)
    vv, dd = (np.array(a).ravel() for a in fun.map(pts.shape[0])(pts.T))
    bad = (dd >= 0) & (np.linalg.norm(pts / np.asarray(scales), axis=1) > 1e-3)
    if not np.any(bad):
        return None
    k = int(np.argmin(np.where(bad, vv, np.inf)))
    return [float(v) for v in pts[k]]


def _roa(args: argparse.Namespace) -> int:
    _check_out_path(args.save_certificate, "--save-certificate")
    _check_out_path(args.plot, "--plot")
    if args.plot and Path(args.plot).suffix.lower() not in (".png", ".svg", ".pdf"):
        raise BadInputError(f"--plot {args.plot}: the image must end in .png, .svg or .pdf")
    if args.shape is not None and args.search is None:
        raise BadInputError(
            "--shape is the size measure of --search DEGREE; it does not apply to --candidate"
        )
    texts = [t for t in (args.candidate, args.shape) if t]
    system, constants = _load(args, texts)
    if args.plot and system.nstates < 2:
        raise BadInputError(f"--plot needs at least two states; {system.name} has {system.nstates}")
    domain_c = None
    if system.domain is not None:
        from workbench.lyapunov.domain import Domain

        if args.search is not None:
            raise BadInputError(
                f"{system.origin}: --search works on systems without a [domain] (this one has one); "
                "use --candidate"
            )
        dom = system.domain
        domain_c = Domain(
            tuple(system.centred(g) for g in dom.inequalities),
            tuple(system.centred(h) for h in dom.equalities),
        )
    x = system.x
    fc = _centred_field(system) if domain_c is None else system.centred(system.f)
    xs = list(system.equilibrium)
    out: dict[str, Any] = {
        "system": system.name,
        "file": system.origin,
        "states": _states_json(system),
        "equilibrium": xs,
    }
    if args.search is not None:
        try:
            from workbench.lyapunov.vs_iteration import enlarge_region
        except ImportError:
            raise CheckFailedError(
                "--search needs workbench.lyapunov.vs_iteration.enlarge_region, which this installation does "
                "not have yet; use --candidate"
            ) from None
        shape = system.centred(system.parse(args.shape, "--shape", constants)) if args.shape else None
        vs = enlarge_region(fc, x, args.search, shape=shape, seed=args.seed)
        validated = vs.status == "proved"
        Vc = vs.V
        rho = float(vs.rho)
        size = getattr(vs, "size", None)
        out.update(
            {
                "search_degree": args.search,
                "V": polynomial_text(vs.V_polynomial, list(system.state_names)) if vs.V_polynomial else None,
                "V_coordinates": "deviation from the equilibrium (x - x*)",
                "size": None
                if size is None
                else {k: _finite(v) if isinstance(v, float) else v for k, v in asdict(size).items()},
                "iterations": len(getattr(vs, "history", ())),
            }
        )
        reason = vs.reason
        method, path, solver_failed, unbounded = "vs-iteration", "vs-iteration", False, False
        n_solves, time_s = vs.n_solves, getattr(vs, "wall_time_s", vs.build_time_s + vs.solve_time_s)
    else:
        from workbench.lyapunov.attraction_region import region_of_attraction

        text, V = _candidate(system, args.candidate, constants, "--candidate")
        Vc = system.centred(V)
        vc0 = float(ca.DM(ca.substitute(Vc, x, ca.DM.zeros(system.nstates))))
        if vc0 != 0:
            raise BadInputError(f"--candidate: V at the equilibrium is {vc0:.6g}; a region needs V(x*) = 0")
        roa = region_of_attraction(fc, x, Vc, method=args.method, seed=args.seed, domain=domain_c)
        validated, rho, reason = roa.validated, float(roa.rho), roa.reason
        method, path = roa.method, str(getattr(roa, "path", roa.method))
        solver_failed, unbounded = getattr(roa, "solver_failed", False), getattr(roa, "unbounded", False)
        n_solves, time_s = roa.n_solves, getattr(roa, "wall_time_s", roa.build_time_s + roa.solve_time_s)
        out.update(
            {
                "candidate": text,
                "V": polynomial_text(polynomial_from_sx(V, x), list(system.state_names)),
                "rho_upper": _finite(roa.rho_upper),
                "rho_solver": _finite(roa.rho_solver),
            }
        )
    saved_to = saved_level = None
    if validated and args.save_certificate:
        saved_to, saved_level = _save(
            system, Vc, None if unbounded else rho, args.save_certificate, centred=True
        )
    plot = None
    if args.plot:
        from workbench.lyapunov.region_plot import plot_region

        Vx = ca.substitute(Vc, x, x - ca.DM(xs)) if Vc is not None else ca.sumsqr(x - ca.DM(xs))
        wit = _witness(system.f, x, Vx, system.state_scales, args.seed) if Vc is not None else None
        finite = validated and math.isfinite(rho)
        plot = plot_region(
            args.plot,
            system.f,
            x,
            Vx,
            rho if validated and math.isfinite(rho) else None,
            state_names=system.state_names,
            state_units=system.state_units,
            equilibrium=xs,
            counterexamples=[wit] if wit is not None else [],
            counterexample_label="sampled state with V' >= 0, least V",
            seed=args.seed,
            title=f"{system.name}: certified {{V <= {rho:.4g}}}"
            if finite
            else (f"{system.name}: V' < 0 everywhere" if validated else f"{system.name}: nothing certified"),
            half_widths=None if finite else list(system.state_scales),
        )
    status = "proved" if validated else "numerical"
    out.update(
        {
            "status": status,
            "rho": _finite(rho) if validated else None,
            "rho_unit": "units of V",
            "unbounded": bool(unbounded),
            "method": method,
            "path": path,
            "reason": reason,
            "solver_failed": bool(solver_failed),
            "n_solves": n_solves,
            "time_s": time_s,
            "certificate_file": saved_to,
            "certificate_rho": _finite(saved_level),
            "plot_file": str(plot.path) if plot else None,
        }
    )
    if args.json:
        _emit_json(out)
    else:
        print(f"system      {system.name}: {system.description}")
        print(f"V           {out['V']}" + ("  (in x - x*)" if args.search is not None and any(xs) else ""))
        if validated:
            level = "unbounded: V' < 0 everywhere" if unbounded else f"rho = {rho:.10g}"
            print(f"region      proved: {{V <= rho}} is in the region of attraction, {level}")
        else:
            what = "solver failure" if solver_failed else "not validated"
            print(f"region      numerical ({what}): {reason}")
        sz = out.get("size")
        if sz:
            what = "area" if system.nstates == 2 else ("length" if system.nstates == 1 else "volume")
            exact = sz.get("method") == "exact"
            band = "" if exact else f" in [{sz.get('lower', 0):.4g}, {sz.get('upper', 0):.4g}]"
            how = "exact" if exact else f"{sz.get('method')}, confidence {sz.get('confidence')}"
            print(f"size        {what} {sz.get('value', 0):.4g}{band} ({how})")
        if out.get("rho_upper") is not None:
            print(
                f"upper bound {out['rho_upper']:.6g} "
                "(V at a state with V' >= 0: sampled, or where a scanned ray meets V' = 0)"
            )
        print(f"method      {method} ({path}), {n_solves} SDP(s), {time_s:.3f} s")
        if saved_to:
            print(
                f"certificate {saved_to} (rho = {saved_level!r})"
                if saved_level
                else f"certificate {saved_to}"
            )
        if plot:
            print(f"plot        {plot.path}")
    return EXIT_OK if validated else EXIT_UNTRUSTWORTHY


# -- find -------------------------------------------------------------------------------------------------
def _find(args: argparse.Namespace) -> int:
    from workbench.lyapunov.domain import Domain
    from workbench.lyapunov.search import find_lyapunov

    _check_out_path(args.save_certificate, "--save-certificate")
    if args.degree < 2 or args.degree % 2:
        raise BadInputError(f"--degree {args.degree}: expected an even degree >= 2")
    system, constants = _load(args, list(args.domain or []))
    x = system.x
    extra = tuple(system.parse(t, f"--domain {t!r}", constants) for t in (args.domain or []))
    dom = system.domain
    ineq = (tuple(dom.inequalities) if dom else ()) + extra
    eqs = tuple(dom.equalities) if dom else ()
    domain_c = (
        Domain(tuple(system.centred(g) for g in ineq), tuple(system.centred(h) for h in eqs))
        if (ineq or eqs)
        else None
    )
    fc = _centred_field(system) if domain_c is None else system.centred(system.f)
    res = find_lyapunov(fc, x, args.degree, domain_c)
    names = list(system.state_names)
    saved_to = None
    if res.status == "proved" and args.save_certificate:
        if extra:
            raise BadInputError("--save-certificate with --domain: only the file's own domain can be saved")
        saved_to, _ = _save(system, res.V, None, args.save_certificate, centred=True)
    out = {
        "system": system.name,
        "file": system.origin,
        "states": _states_json(system),
        "equilibrium": list(system.equilibrium),
        "degree": args.degree,
        "domain": [f"{t} >= 0" for t in system.domain_text.get("inequalities", ())]
        + [f"{t} >= 0" for t in (args.domain or [])]
        + [f"{t} = 0" for t in system.domain_text.get("equalities", ())],
        "status": res.status,
        "verdict": res.verdict,
        "V": polynomial_text(res.V_polynomial, names) if res.V_polynomial is not None else None,
        "V_coordinates": "deviation from the equilibrium (x - x*)",
        "reason": res.reason,
        "certificate_file": saved_to,
        "build_time_s": res.build_time_s,
        "solve_time_s": res.solve_time_s,
    }
    if args.json:
        _emit_json(out)
    else:
        print(f"system      {system.name}: {system.description}")
        print(
            f"search      degree {args.degree}"
            + (f" on {'; '.join(out['domain'])}" if out["domain"] else " globally")
        )
        print(f"verdict     {res.status}: {res.verdict}" + (f" ({res.reason})" if res.reason else ""))
        if out["V"]:
            print(f"V           {out['V']}" + ("  (in x - x*)" if any(system.equilibrium) else ""))
        if saved_to:
            print(f"certificate {saved_to}")
        print(f"time        build {res.build_time_s:.3f} s, solve {res.solve_time_s:.3f} s")
    return EXIT_OK if res.status == "proved" else EXIT_UNTRUSTWORTHY


# -- validate ---------------------------------------------------------------------------------------------
def _validate(args: argparse.Namespace) -> int:
    saved: SavedCertificate = load_certificate(args.certificate)
    chk = check_certificate(saved)
    c = chk.claim
    out = {
        "certificate": args.certificate,
        "holds": chk.holds,
        "claim": c.text,
        "kind": c.kind,
        "system": c.system or {},
        "states": [{"name": n, "unit": u} for n, u in zip(c.state_names, c.state_units, strict=True)],
        "equilibrium": list(c.equilibrium),
        "rho": c.rho,
        "reason": chk.reason,
        "solver_used": False,
    }
    if args.json:
        _emit_json(out)
    else:
        sysname = (c.system or {}).get("name", "?")
        print(f"certificate {args.certificate}")
        print(
            f"system      {sysname} (as recorded in the file; the check is of the claim's own polynomials); "
            f"states {', '.join(c.state_names)}; equilibrium {list(c.equilibrium)}"
        )
        print(f"claim       {c.text}")
        print("check       exact re-expansion and rigorous Gram checks, no solver")
        print(f"verdict     {'holds' if chk.holds else 'does NOT hold: ' + chk.reason}")
    return EXIT_OK if chk.holds else EXIT_CHECK_FAILED


# -- verify -----------------------------------------------------------------------------------------------
def _verify(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    out = Path(args.out)
    try:
        files = discover_proof_files(args.proofs or ())
    except FileNotFoundError as exc:
        raise BadInputError(str(exc)) from None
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
    cmd = "workbench verify" + "".join(f" {p}" for p in (args.proofs or ())) + " --out OUT"
    section = verify_section(out, results, cmd)
    print(section)
    return 1 if failed else 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("system", help=_SYSTEM_HELP)
    p.add_argument(
        "--params",
        nargs="*",
        metavar="NAME=VALUE",
        help="override the file's parameters (a vector as a,b,c); other names are constants of the "
        "expressions",
    )
    p.add_argument(
        "--max-degree",
        type=int,
        default=SYSTEM_MAX_DEGREE,
        help=f"cap on the degree of the field and of every expression (default {SYSTEM_MAX_DEGREE})",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sampling (falsifier, plots)")
    p.add_argument("--json", action="store_true", help="print one strict JSON object (with units)")


def _sub(sub: Any, name: str, help_: str, description: str, example: str) -> argparse.ArgumentParser:
    return sub.add_parser(
        name,
        help=help_,
        description=description,
        epilog=f"example:\n  {example}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def register(subparsers: Any) -> None:
    """Add ``lyapunov`` (check, roa, find, validate) and ``verify`` to the ``workbench`` command."""
    p = subparsers.add_parser(
        "lyapunov",
        help="Lyapunov checks, regions of attraction and certificates for a polynomial system",
        description=_GROUP_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="lyapunov_command", required=True)
    c = _sub(
        sub,
        "check",
        "check a candidate V on a system",
        "Check that V is positive definite and V' negative definite (on the file's domain, about its\n"
        "equilibrium) by validated SOS certificates, and look for counterexamples. The candidate is an\n"
        "expression or the name of one of the file's [[candidates]]. Exit 0 proved or refuted, 3 undecided.",
        "workbench lyapunov check force --params a=100 \\\n"
        '      --candidate "0.5*(m*xdot_x^2 + 2*a*m*xdot_x*y_x + kp*y_x^2)"',
    )
    _common(c)
    c.add_argument(
        "--candidate", required=True, help="V as an expression in the states (or a candidate's name)"
    )
    c.add_argument("--save-certificate", metavar="FILE", help="write the certificate (JSON) when proved")
    c.set_defaults(func=_check)
    r = _sub(
        sub,
        "roa",
        "certify a region of attraction {V <= rho}",
        "Certify the largest level rho with {V <= rho} inside the region of attraction, for a given V\n"
        "(--candidate) or for a V searched by the V-s iteration (--search DEGREE, size measured by --shape,\n"
        "default |x - x*|^2). On a system with a [domain] the level is certified on it (S-procedure;\n"
        "--candidate only). Exit 0 proved, 3 not validated.",
        'workbench lyapunov roa vdp --candidate "1.5*x1^2 - x1*x2 + x2^2" \\\n'
        "      --plot vdp.png --save-certificate vdp.json",
    )
    _common(r)
    g = r.add_mutually_exclusive_group(required=True)
    g.add_argument("--candidate", help="V as an expression in the states (or a candidate's name)")
    g.add_argument(
        "--search", type=int, metavar="DEGREE", help="search V of this even degree (V-s iteration)"
    )
    r.add_argument(
        "--shape", help="shape function p(x) whose sublevel sets measure the region (with --search)"
    )
    r.add_argument(
        "--method", choices=("auto", "bisection", "multiplier"), default="auto", help="level search"
    )
    r.add_argument(
        "--plot", metavar="FILE", help="draw the region, V' = 0 and trajectories (.png, .svg, .pdf)"
    )
    r.add_argument("--save-certificate", metavar="FILE", help="write the certificate (JSON) when proved")
    r.set_defaults(func=_roa)
    f = _sub(
        sub,
        "find",
        "search a polynomial Lyapunov function",
        "Search V of an even degree with V >= eps|x - x*|^2 and V' <= -eps|x - x*|^2 on the file's domain,\n"
        "intersected with --domain inequalities g(x) >= 0 (e.g. a ball), by one validated SOS program.\n"
        "Exit 0 proved, 3 no certificate (numerical evidence only).",
        'workbench lyapunov find vdp --degree 2 --domain "1 - x1^2 - x2^2"',
    )
    _common(f)
    f.add_argument("--degree", type=int, required=True, help="even degree of V")
    f.add_argument("--domain", nargs="*", metavar="G", help="extra inequalities G >= 0 in the states")
    f.add_argument("--save-certificate", metavar="FILE", help="write the certificate (JSON) when proved")
    f.set_defaults(func=_find)
    v = _sub(
        sub,
        "validate",
        "re-check a saved certificate without a solver",
        "Re-check a certificate file written by --save-certificate: the SOS program is rebuilt from the\n"
        "claim's polynomials and every identity and Gram matrix is checked in exact arithmetic; nothing is\n"
        "solved. Exit 0 it holds, 1 it does not, 2 the file is malformed.",
        "workbench lyapunov validate vdp.json",
    )
    v.add_argument("certificate", help="certificate file (JSON)")
    v.add_argument("--json", action="store_true", help="print one strict JSON object")
    v.set_defaults(func=_validate)
    vp = subparsers.add_parser(
        "verify",
        help=f"run the proof files in {PROOFS_DIR.name}/ and write the proofs section",
        description="Run the proof files (proofs/*.py) with a progress bar, print a summary table and write\n"
        "the report section 'proofs' (DIR/section.json). Exit 1 if a proof file failed to run, 2 if a\n"
        "named proof does not exist.",
        epilog="example:\n  workbench verify torque3d_candidates --out build/proofs",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    vp.add_argument("proofs", nargs="*", help="proof names (file stems) or paths; default all")
    vp.add_argument("--out", default=str(DEFAULT_OUT), help=f"output directory (default {DEFAULT_OUT})")
    vp.set_defaults(func=_verify)
