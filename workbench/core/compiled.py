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

__all__ = [
    "TIER_UP_EVALUATIONS",
    "TIER_UP_FLAGS",
    "CompilerUnavailable",
    "TieredFunction",
    "cache_dir",
    "compile_function",
    "compiler_available",
]

log = logging.getLogger(__name__)

DEFAULT_FLAGS = ("-O2", "-fPIC", "-shared")
#: Flags of a compile made only because a Function is evaluated often (:class:`TieredFunction`): gcc -O0
#: compiles CasADi's straight-line code about four times faster than -O2 (~0.1 ms per instruction against
#: ~0.4 ms) and runs it within a factor two of it, both far below the virtual machine's cost. Plain IEEE
#: double arithmetic at every level (no fused multiply-add on x86-64 without -march), so the numbers are the
#: virtual machine's.
TIER_UP_FLAGS = ("-O0", "-fPIC", "-shared")
#: Evaluations of one Function after which :class:`TieredFunction` compiles it: a -O0 compile costs about
#: 10^4 virtual-machine evaluations (~0.1 ms against ~10 ns per instruction, whatever the size of the
#: Function; measured on the closed-loop step, 5507 instructions, and the corrected observer, 8629).
TIER_UP_EVALUATIONS = 10_000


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


class TieredFunction:
    """A Function evaluated on CasADi's virtual machine until it has been evaluated often enough for a compile
    (:data:`TIER_UP_FLAGS`, cached like :func:`compile_function`) to cost less than it saves, then compiled.

    A just-in-time tier: callers that evaluate the same Function over many logs or runs ask
    :meth:`for_evaluations` for the Function to use next; the count is of this process.

    Parameters
    ----------
    f : casadi.Function
    threshold : int, optional
        Evaluations (this one included) from which the compiled Function is used (default
        :data:`TIER_UP_EVALUATIONS`, read when the tier is made).
    """

    def __init__(self, f: ca.Function, threshold: int | None = None) -> None:
        self.function = f
        self.threshold = int(TIER_UP_EVALUATIONS if threshold is None else threshold)
        self.vm_evaluations = 0
        self.compiled: ca.Function | None = None

    def compile(self, flags: tuple[str, ...] = TIER_UP_FLAGS) -> ca.Function:
        """The compiled Function (built, or loaded from the cache, on first use)."""
        if self.compiled is None:
            log.info("compiling %s (%d evaluations so far)", self.function.name(), self.vm_evaluations)
            self.compiled = compile_function(self.function, flags)
        return self.compiled

    def for_evaluations(self, n: int) -> ca.Function:
        """The Function to evaluate ``n`` more times: compiled once the count reaches the threshold and a
        compiler is present, else the original (whose count then grows by ``n``)."""
        if self.compiled is None:
            if self.vm_evaluations + n < self.threshold or not compiler_available():
                self.vm_evaluations += n
                return self.function
            self.compile()
        assert self.compiled is not None
        return self.compiled
