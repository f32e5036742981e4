"""``workbench lyapunov check`` and ``workbench verify``: typed Lyapunov candidates and the proof files.

``workbench lyapunov check SYSTEM --candidate EXPR [--params k=v ...] [--json]`` parses ``EXPR`` (safely, by
:func:`workbench.lyapunov.parse_expression`; never ``eval``) in the named states of a built-in error system,
checks it with :func:`workbench.verification.check_typed_candidate` and prints the verdict, ``V'`` and any
counterexample. Systems (all DERIVED by :mod:`workbench.estimation.error_systems` unless named ``printed``;
built by :mod:`workbench.verification.builtin_systems`):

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

``workbench verify [PROOF ...] [--out DIR]`` runs the proof files
(:mod:`workbench.verification.proof_runner`) with a progress bar, prints a summary table and writes the
report section ``proofs`` (``DIR/section.json``, :func:`workbench.studies.verification.verify_section`);
exit status 1 if a proof file failed to run, 2 if a named proof does not exist (the message lists those
that do).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from workbench.studies.verification import verify_section
from workbench.verification.builtin_systems import SYSTEM_NAMES, BuiltSystem, build_system
from workbench.verification.proof_runner import (
    PROOFS_DIR,
    ProofResult,
    discover_proof_files,
    load_result,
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
