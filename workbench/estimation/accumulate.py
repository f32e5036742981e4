"""Offline runs of a 500 Hz update over a log: the update accumulated over the rows in fixed-length chunks,
evaluated on CasADi's virtual machine until it has run often enough in the process, then compiled.

Maps of at most :data:`RUN_CHUNK_ROWS` rows, kept per update Function and length, serve logs of every length
(building a map costs in proportion to its length, about half an evaluation of it on the virtual machine);
the compiled update gives the virtual machine's numbers (:class:`workbench.core.compiled.TieredFunction`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from workbench.core.compiled import TieredFunction

__all__ = ["RUN_CHUNK_ROWS", "accumulate_rows"]

#: Rows per call of the accumulated map.
RUN_CHUNK_ROWS = 1000

#: The evaluation tiers of each update Function, by ``id`` (the entry keeps the Function alive, so its ``id``
#: is not reused).
_TIERS: dict[int, tuple[ca.Function, TieredFunction]] = {}
#: Accumulated maps, by the ``id`` of the Function they map and their length (the Functions are kept above).
_MAPS: dict[tuple[int, int], ca.Function] = {}


def _tiered(fun: ca.Function) -> TieredFunction:
    entry = _TIERS.get(id(fun))
    if entry is None or entry[0] is not fun:
        entry = (fun, TieredFunction(fun))
        _TIERS[id(fun)] = entry
    return entry[1]


def _map(f: ca.Function, name: str, n: int) -> ca.Function:
    key = (id(f), n)
    if key not in _MAPS:
        _MAPS[key] = f.mapaccum(f"{name}_run", n)
    return _MAPS[key]


def accumulate_rows(fun: ca.Function, x0: np.ndarray, inputs: list[np.ndarray]) -> list[np.ndarray]:
    """Run ``fun(state, *row)`` over the rows of ``inputs`` (arrays of shape ``(m, k_i)``), the state carried
    from row to row (the first output is the next state), starting at ``x0``.

    Returns each output with one row per input row: whole chunks of :data:`RUN_CHUNK_ROWS` rows, then one
    map of the remaining length (cached too: the studies' logs come in a few lengths).
    """
    m = inputs[0].shape[0]
    f = _tiered(fun).for_evaluations(m)
    parts: list[list[np.ndarray]] = [[] for _ in range(f.n_out())]
    x = np.asarray(x0, dtype=float)
    for j in range(0, m, RUN_CHUNK_ROWS):
        n = min(RUN_CHUNK_ROWS, m - j)
        res = _map(f, fun.name(), n)(x, *(np.asarray(a[j : j + n], dtype=float).T for a in inputs))
        for i, r in enumerate(res):
            parts[i].append(np.array(r).T)
        x = np.array(res[0])[:, n - 1]
    return [np.vstack(p) for p in parts]
