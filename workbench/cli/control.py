"""``workbench control``: evaluate an RCC controller configuration before flight.

``workbench control check CONFIG`` loads a controller configuration, a file or the name of a built-in one
(``fig6_26`` for ``models/control/fig6_26.toml``, :func:`workbench.core.resources.resolve_model_file`; a
wrong name lists the built-ins), with :func:`workbench.control.load_control_config`. It linearises the
sampled closed loop at hover (500 Hz, the configured delay, the velocity source's discrete dynamics) and
prints its spectral radius, loop-at-a-time margins at the plant input and the actuator usage. Exit status 0
when the configuration is fit to fly, 1 when it is unstable or beyond the actuator limits (each problem is
printed, naming the gain or remote centre at fault), 2 on a malformed file or an unknown name.
``workbench simulate`` flies a scenario whose ``[controller]`` is ``type = "rcc"``
(:func:`workbench.control.controller_from_table`).
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["register"]


def _check(args: argparse.Namespace) -> int:
    from workbench.control import check_config, load_control_config
    from workbench.core.resources import resolve_model_file

    cfg = load_control_config(resolve_model_file(args.config, "control"))
    rep = check_config(cfg, sigmas=args.sigmas)
    for line in rep.lines:
        print(line)
    if rep.ok:
        print("result          OK: stable and within the actuator limits")
        return 0
    for p in rep.problems:
        print(f"workbench control check: refused: {p}", file=sys.stderr)
    print(f"result          REFUSED ({len(rep.problems)} problem(s))")
    return 1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``control`` subcommand to the ``workbench`` parser."""
    p = subparsers.add_parser("control", help="RCC controller configurations (check before flight)")
    sub = p.add_subparsers(dest="control_command", required=True)
    c = sub.add_parser("check", help="stability, margins and actuator limits of a configuration")
    c.add_argument(
        "config", help="controller configuration: a TOML file or a built-in name (models/control/NAME.toml)"
    )
    c.add_argument("--sigmas", type=float, default=3.0, help="noise peak factor for the current check")
    c.set_defaults(func=_check)
