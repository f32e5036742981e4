"""Building the generated C with its Makefile: the static, shared and test builds, and the Cortex-M4F size.

:func:`build_library` runs the generated ``Makefile`` (see :mod:`workbench.codegen.generate`) for one
target and precision with the system compiler and the project's warning flags (``-std=c99 -O2 -Wall
-Wextra -Werror -pedantic``), optionally with sanitizers or extra target flags; :func:`arm_size`
cross-compiles the single-precision library for a Cortex-M4F and reads its sizes.

Speed (issue #6: a full step within 2 us): the step is generated from SX after common-subexpression
elimination (for the RCC loop with observers it removes a quarter of the operations, mostly the CF4
stages of the torque observer that share an interpolated attitude), and built with ``-O2``; ``make
ARCH=-march=x86-64-v3`` (:data:`TUNED_ARCH`) saves another ~20 % of the instructions with the same results
(measured by :func:`workbench.codegen.timing.measure_speed`).
"""

from __future__ import annotations

import logging
import os
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

from workbench.codegen.configuration import CodegenError

__all__ = ["TUNED_ARCH", "arm_size", "build_library"]

log = logging.getLogger(__name__)

#: Target flags of the tuned x86-64 build (``make ARCH=...``): the x86-64-v3 level (AVX2; any x86-64 CPU
#: since 2013-2015). VEX three-operand arithmetic saves the register copies of SSE2 code; with
#: ``-ffp-contract=off`` the results are the same numbers as the baseline build. (Not ``-march=native``:
#: valgrind cannot run the AVX-512 code it may emit, so the instruction count would be lost.)
TUNED_ARCH = "-march=x86-64-v3"


def _run(cmd: list[str], cwd: Path | None = None, what: str = "") -> subprocess.CompletedProcess[str]:
    log.info("%s: %s", what or "run", " ".join(cmd))
    res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise CodegenError(
            f"{what or cmd[0]} failed (exit {res.returncode}): {' '.join(cmd)}\n{res.stdout}\n{res.stderr}"
        )
    return res


def build_library(
    out_dir: str | Path,
    target: str = "shared",
    precision: str = "double",
    *,
    cc: str | None = None,
    sanitize: str | None = None,
    build_dir: str | None = None,
    arch: str = "",
) -> Path:
    """Build ``target`` (``lib``, ``shared``, ``example``, ``bench``, ``driver``) with the generated Makefile.

    Returns the path of the built file. ``cc`` defaults to ``$CC`` or gcc; ``sanitize`` is a
    ``-fsanitize=`` list (e.g. ``"address,undefined"``); ``arch`` extra target flags (the Makefile's
    ``ARCH``, e.g. :data:`TUNED_ARCH`); ``build_dir`` (relative to ``out_dir``) defaults to
    ``build-<precision>-<cc>[-<arch>][-san]``.
    """
    out = Path(out_dir)
    if shutil.which("make") is None:
        raise CodegenError("build_library: 'make' is not on PATH")
    cc = cc or os.environ.get("CC") or "gcc"
    if shutil.which(cc) is None:
        raise CodegenError(f"build_library: C compiler {cc!r} is not on PATH")
    if build_dir is None:
        tag = re.sub(r"[^A-Za-z0-9]+", "_", arch).strip("_")
        build_dir = (
            f"build-{precision}-{Path(cc).name}" + (f"-{tag}" if tag else "") + ("-san" if sanitize else "")
        )
    products = {
        "lib": "libmaglev.a",
        "shared": "libmaglev.so",
        "example": "example",
        "bench": "bench",
        "driver": "sil_driver",
    }
    if target not in products:
        raise ValueError(f"build_library: target must be one of {tuple(products)}, got {target!r}")
    cmd = ["make", "-s", _jobs(), target, f"PRECISION={precision}", f"CC={cc}", f"BUILD={build_dir}"]
    if sanitize:
        cmd.append(f"SANITIZE={sanitize}")
    if arch:
        cmd.append(f"ARCH={arch}")
    _run(cmd, cwd=out, what=f"building {target} ({precision}, {cc})")
    return out / build_dir / products[target]


def _jobs() -> str:
    """``-jN`` for make: the generated functions are separate files (at most four objects)."""
    return f"-j{max(1, min(4, os.cpu_count() or 1))}"


def arm_size(out_dir: str | Path) -> dict[str, Any]:
    """Cross-compile the library for a Cortex-M4F (single precision) and return its sizes in bytes.

    ``text``, ``data``, ``bss`` (totals), ``max_stack_frame`` (largest frame of any function, from
    ``-fstack-usage``) and ``objects`` (``{object file: text bytes}``).
    """
    out = Path(out_dir)
    res = _run(["make", "-s", _jobs(), "arm"], cwd=out, what="cross-compiling for Cortex-M4F")
    lines = [ln.split() for ln in res.stdout.splitlines()]
    total = [ln for ln in lines if ln and ln[-1] == "(TOTALS)"]
    if not total:
        raise CodegenError(f"arm-none-eabi-size printed no totals:\n{res.stdout}")
    objects = {
        ln[5].split("(ex ")[0].strip(): int(ln[0])
        for ln in lines
        if len(ln) >= 6 and ln[0].isdigit() and ln[-1] != "(TOTALS)"
    }
    text, data, bss = (int(v) for v in total[0][:3])
    stack = 0
    for su in (out / "build-arm").glob("*.su"):
        for ln in su.read_text().splitlines():
            parts = ln.split("\t")
            if len(parts) >= 2 and parts[1].isdigit():
                stack = max(stack, int(parts[1]))
    return {"text": text, "data": data, "bss": bss, "max_stack_frame": stack, "objects": objects}
