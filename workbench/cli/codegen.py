"""``workbench codegen CONFIG [--precision double|single] [--out DIR] [--params-from FILE.json] [--quick]``.

The C of the 500 Hz loop. ``CONFIG`` is a configuration file or the name of a built-in one (``codegen`` is
``models/codegen.toml``, ``codegen_pid`` the PID loop, ``codegen_contact_band`` the RCC loop with the
contact-band observer; see :func:`workbench.core.resources.resolve_model_file`); the paths inside it are
relative to the file. Writes the generated sources, the Makefile and ``manifest.json`` to ``--out``
(default ``build/codegen``), skipping generation when the manifest records the same model hash, and builds
the static library with the system compiler and the project's warning flags (:mod:`workbench.codegen`).
Then (the ``codegen`` stage of ``make report``) the study :func:`workbench.studies.codegen.run_stage`
checks and measures the generated code and writes ``OUT/section.json``.

The parameter file ``OUT/maglev_params_file.c`` (``const mlv_params mlv_params_file``, with ``params.json``
beside it) is written every run: the parameters of the configuration, or with ``--params-from`` the flotor
(mass, centre of mass, inertia) of a ``workbench identify --json`` result in their place. A missing field,
a non-finite value or a non-physical inertia is refused with the field named (exit 2).

``--quick`` (``make report QUICK=1``): 1,000 inputs, a 0.2 s loop, portable builds only, no ARM build.
``--no-section`` stops after the library build, ``--no-build`` after generation.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["register"]

log = logging.getLogger(__name__)

EXAMPLE = """\
examples:
  workbench codegen codegen --out build/codegen --no-section
  workbench identify run.csv --json > flotor.json
  workbench codegen codegen --out build/codegen --params-from flotor.json --no-section

Exit status: 0 done; 1 a build or check failed; 2 bad input (configuration, parameter file).
"""


def __getattr__(name: str) -> Any:
    # The stage moved to workbench.studies.codegen; imported on first use to keep the command quick to start.
    if name == "run_stage":
        from workbench.studies.codegen import run_stage

        return run_stage
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _progress(start: float, what: str) -> None:
    print(f"[{time.monotonic() - start:5.1f} s] {what}", file=sys.stderr, flush=True)


def _codegen(args: argparse.Namespace) -> int:
    from workbench.codegen import CodegenError, build_library, build_models, generate, load_codegen_config
    from workbench.codegen.configuration import read_params_file
    from workbench.core.errors import CheckFailedError
    from workbench.core.resources import resolve_model_file

    start = time.monotonic()
    config = resolve_model_file(args.config, pattern="codegen*")  # ResourceError: exit 2, names the built-ins
    cfg = load_codegen_config(config)  # the paths inside it are relative to the file
    precision = args.precision or cfg.precision
    _progress(start, f"building the symbolic models of {config.name} (about 10 s)")
    models = build_models(cfg)
    params, source = None, "the configuration"
    if args.params_from is not None:
        # BadInputError names the field
        params = read_params_file(args.params_from, models.params_default, models.param_fields)
        source = str(args.params_from)
    out = Path(args.out)
    _progress(start, f"generating C in {out}")
    man = generate(
        models,
        out,
        precision,
        avoid_stack=cfg.avoid_stack,
        limits=cfg.guard,
        force=args.force,
        params=params,
        params_source=source,
    )
    state = "generated" if man["regenerated"] else "up to date"
    print(
        f"{out}: {state} ({precision}, controller {man['controller']}, model hash {man['model_hash'][:12]})"
    )
    for name, f in man["functions"].items():
        ins = ", ".join(f"{i['name']}[{i['shape'][0]}x{i['shape'][1]}]" for i in f["inputs"])
        outs = ", ".join(f"{o['name']}[{o['shape'][0]}x{o['shape'][1]}]" for o in f["outputs"])
        print(f"  {name}({ins}) -> ({outs}); {f['n_instructions']} instructions")
    print(f"  parameter file {out / 'maglev_params_file.c'} (from {source})")
    if args.no_build:
        return 0
    try:
        _progress(start, "building the static library (about 30 s)")
        lib = build_library(out, "lib", precision, cc="gcc")
        print(f"  static library {lib}")
        if args.no_section:
            return 0
        from workbench.studies.codegen import run_stage

        _progress(start, "checking and measuring the generated code")
        cmd = f"workbench codegen {args.config} --out OUT" + (" --quick" if args.quick else "")
        sec = run_stage(cfg, models, out, man, args.quick, cmd)
    except CodegenError as exc:
        text = str(exc)
        log.error("%s", text)  # the tool's full output
        raise CheckFailedError(text.splitlines()[0] if text else "code generation failed") from None
    print(f"  report section {sec}")
    return 0


def register(subparsers: Any) -> None:
    """Add the ``codegen`` subcommand."""
    p = subparsers.add_parser(
        "codegen",
        help="generate C for the 500 Hz loop (models/codegen.toml)",
        description="Generate, build and check the C of the 500 Hz control loop; write its parameter file.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "config",
        help="code-generation configuration: a TOML file or a built-in name (codegen, codegen_pid, "
        "codegen_contact_band)",
    )
    p.add_argument(
        "--precision", choices=("double", "single"), default=None, help="default: the configuration's"
    )
    p.add_argument(
        "--out", default=str(Path("build") / "codegen"), help="output directory (default build/codegen)"
    )
    p.add_argument(
        "--params-from",
        type=Path,
        default=None,
        metavar="FILE.json",
        help="write the parameter file with the flotor of this identification result (workbench identify "
        "--json): mass, centre of mass, inertia",
    )
    p.add_argument("--force", action="store_true", help="regenerate even if the model is unchanged")
    p.add_argument("--no-build", action="store_true", help="only generate the sources")
    p.add_argument("--no-section", action="store_true", help="build the library, skip checks and section")
    p.add_argument("--quick", action="store_true", help="coarse checks (make report QUICK=1)")
    p.set_defaults(func=_codegen)
