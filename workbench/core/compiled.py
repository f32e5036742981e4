"""Compile a CasADi function to a shared library with the system C compiler, cached by content hash.

CasADi's SX virtual machine costs a few nanoseconds per instruction; the same graph compiled by gcc runs
an order of magnitude faster. The generated C and the library go to a cache directory
(``$MAGLEV_WORKBENCH_CACHE``, default ``~/.cache/maglev-workbench``), named by the SHA-256 of the
function's serialisation and the compiler flags, so an unchanged model is never rebuilt. Writes are atomic
(build in a temporary name, then rename), so concurrent processes cannot load a half-written library.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

__all__ = ["CompilerUnavailable", "cache_dir", "compile_function", "compiler_available"]

log = logging.getLogger(__name__)

DEFAULT_FLAGS = ("-O2", "-fPIC", "-shared")


class CompilerUnavailable(RuntimeError):
    """No C compiler was found on PATH (set ``CC`` or install gcc)."""


def cache_dir() -> Path:
    """The directory holding compiled functions."""
    env = os.environ.get("MAGLEV_WORKBENCH_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "maglev-workbench"


def _compiler() -> str | None:
    for cand in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if cand and shutil.which(cand):
            return cand
    return None


def compiler_available() -> bool:
    """Whether a C compiler is available."""
    return _compiler() is not None


def compile_function(f: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS) -> ca.Function:
    """Return a compiled equivalent of ``f`` (same name, inputs and outputs), building it if needed.

    Raises
    ------
    CompilerUnavailable
        If no C compiler is on PATH.
    RuntimeError
        If compilation fails (the compiler's error output is included).
    """
    cc = _compiler()
    if cc is None:
        raise CompilerUnavailable("no C compiler on PATH (tried $CC, gcc, cc, clang)")
    key = hashlib.sha256((f.serialize() + "|".join(flags) + cc).encode()).hexdigest()[:24]
    root = cache_dir()
    root.mkdir(parents=True, exist_ok=True)
    lib = root / f"{f.name()}_{key}.so"
    if not lib.exists():
        with tempfile.TemporaryDirectory(dir=root) as tmp:
            cname = f"{f.name()}_{key}.c"
            gen = ca.CodeGenerator(cname, {"with_header": False, "casadi_real": "double"})
            gen.add(f)
            gen.generate(tmp + os.sep)
            out = Path(tmp) / lib.name
            cmd = [cc, *flags, str(Path(tmp) / cname), "-o", str(out), "-lm"]
            log.info("compiling %s: %s", f.name(), " ".join(cmd))
            res = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if res.returncode != 0:
                raise RuntimeError(f"compiling {f.name()} failed ({' '.join(cmd)}):\n{res.stderr}")
            os.replace(out, lib)
    return ca.external(f.name(), str(lib))
