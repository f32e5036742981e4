"""``workbench codegen CONFIG [--precision double|single] [--out DIR]``: generate the C of the 500 Hz loop.

Writes the generated sources, the Makefile and ``manifest.json`` to ``--out`` (default ``build/codegen``),
skipping generation when the manifest records the same model hash, then (unless ``--no-build``) builds the
static library with the system compiler and the project's warning flags. Prints the manifest's summary.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

__all__ = ["register"]

log = logging.getLogger(__name__)


def _codegen(args: argparse.Namespace) -> int:
    from workbench.codegen import CodegenError, build_library, build_models, generate, load_codegen_config

    cfg = load_codegen_config(args.config)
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
    if not args.no_build:
        try:
            lib = build_library(out, "lib", precision, build_dir=f"build-{precision}")
        except CodegenError as exc:
            print(f"workbench codegen: error: {exc}")
            return 1
        print(f"  static library {lib}")
    return 0


def register(subparsers: Any) -> None:
    """Add the ``codegen`` subcommand."""
    p = subparsers.add_parser("codegen", help="generate C for the 500 Hz loop (models/codegen.toml)")
    p.add_argument("config", help="code-generation configuration (TOML)")
    p.add_argument(
        "--precision", choices=("double", "single"), default=None, help="default: the configuration's"
    )
    p.add_argument(
        "--out", default=str(Path("build") / "codegen"), help="output directory (default build/codegen)"
    )
    p.add_argument("--force", action="store_true", help="regenerate even if the model is unchanged")
    p.add_argument("--no-build", action="store_true", help="only generate the sources")
    p.set_defaults(func=_codegen)
