"""``workbench codegen CONFIG [--precision double|single] [--out DIR] [--quick]``: the C of the 500 Hz loop.

``CONFIG`` is a configuration file or the name of a built-in one (``codegen`` is ``models/codegen.toml``,
``codegen_pid`` the PID loop; see :func:`workbench.core.resources.resolve_model_file`); the paths inside
it are relative to the file. Writes the generated sources, the Makefile and ``manifest.json`` to ``--out``
(default ``build/codegen``), skipping generation when the manifest records the same model hash, and builds
the static library with the system compiler and the project's warning flags (:mod:`workbench.codegen`).
Then (the ``codegen`` stage of ``make report``) the study :func:`workbench.studies.codegen.run_stage`
checks and measures the generated code and writes ``OUT/section.json``.

``--quick`` (``make report QUICK=1``): 1,000 inputs, a 0.2 s loop, portable builds only, no ARM build.
``--no-section`` stops after the library build, ``--no-build`` after generation.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["register"]


def __getattr__(name: str) -> Any:
    # The stage moved to workbench.studies.codegen; imported on first use to keep the command quick to start.
    if name == "run_stage":
        from workbench.studies.codegen import run_stage

        return run_stage
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _codegen(args: argparse.Namespace) -> int:
    from workbench.codegen import CodegenError, build_library, build_models, generate, load_codegen_config
    from workbench.core.resources import ResourceError, resolve_model_file
    from workbench.studies.codegen import run_stage

    try:
        config = resolve_model_file(args.config, pattern="codegen*")
    except ResourceError as exc:
        print(f"workbench codegen: error: {exc}", file=sys.stderr)
        return 2
    cfg = load_codegen_config(config)  # the paths inside it are relative to the file
    precision = args.precision or cfg.precision
    models = build_models(cfg)
    out = Path(args.out)
    man = generate(models, out, precision, avoid_stack=cfg.avoid_stack, limits=cfg.guard, force=args.force)
    state = "generated" if man["regenerated"] else "up to date"
    print(
        f"{out}: {state} ({precision}, controller {man['controller']}, model hash {man['model_hash'][:12]})"
    )
    for name, f in man["functions"].items():
        ins = ", ".join(f"{i['name']}[{i['shape'][0]}x{i['shape'][1]}]" for i in f["inputs"])
        outs = ", ".join(f"{o['name']}[{o['shape'][0]}x{o['shape'][1]}]" for o in f["outputs"])
        print(f"  {name}({ins}) -> ({outs}); {f['n_instructions']} instructions")
    if args.no_build:
        return 0
    try:
        lib = build_library(out, "lib", precision, cc="gcc")
        print(f"  static library {lib}")
        if args.no_section:
            return 0
        cmd = f"workbench codegen {args.config} --out {args.out}" + (" --quick" if args.quick else "")
        sec = run_stage(cfg, models, out, man, args.quick, cmd)
    except CodegenError as exc:
        print(f"workbench codegen: error: {exc}")
        return 1
    print(f"  report section {sec}")
    return 0


def register(subparsers: Any) -> None:
    """Add the ``codegen`` subcommand."""
    p = subparsers.add_parser("codegen", help="generate C for the 500 Hz loop (models/codegen.toml)")
    p.add_argument(
        "config",
        help="code-generation configuration: a TOML file or a built-in name (e.g. codegen, codegen_pid)",
    )
    p.add_argument(
        "--precision", choices=("double", "single"), default=None, help="default: the configuration's"
    )
    p.add_argument(
        "--out", default=str(Path("build") / "codegen"), help="output directory (default build/codegen)"
    )
    p.add_argument("--force", action="store_true", help="regenerate even if the model is unchanged")
    p.add_argument("--no-build", action="store_true", help="only generate the sources")
    p.add_argument("--no-section", action="store_true", help="build the library, skip checks and section")
    p.add_argument("--quick", action="store_true", help="coarse checks (make report QUICK=1)")
    p.set_defaults(func=_codegen)
