"""The core: SI units, named tolerances, model-file reading, the compiled-function cache and the
built-in resources (models, proof files, C templates) found through the installed package.

Imports nothing from the rest of :mod:`workbench`.
"""

from workbench.core.compiled import (
    CompilerUnavailable,
    cache_dir,
    compile_function,
    compiler_available,
)
from workbench.core.model_files import (
    ModelFileError,
    get_bool,
    get_float,
    get_int,
    get_matrix,
    get_str,
    get_vector,
    read_toml,
    require_keys,
)

__all__ = [
    "CompilerUnavailable",
    "ModelFileError",
    "cache_dir",
    "compile_function",
    "compiler_available",
    "get_bool",
    "get_float",
    "get_int",
    "get_matrix",
    "get_str",
    "get_vector",
    "read_toml",
    "require_keys",
]
