"""The published figures the identification study compares against: Table 2.8 (the unfiltered
identification of the flotor, ``models/reference/table_2_8.toml``) and its shrinkage against Table 2.2.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench.core.model_files import (
    ModelFileError,
    get_matrix,
    get_str,
    get_vector,
    read_toml,
    require_keys,
)
from workbench.core.model_files import get_float as _get_float
from workbench.core.units import CM, G_M2
from workbench.model.rigid_body import FlotorParams
from workbench.studies.identification.settings import DEFAULT_TABLE_2_8

__all__ = [
    "ReferenceEstimate",
    "load_table_2_8",
    "shrinkage_targets",
]


@dataclass(frozen=True)
class ReferenceEstimate:
    """A published estimate: mass (kg), centre of mass (m, body frame), inertia about the origin (kg m^2)."""

    table: str
    source: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray


def load_table_2_8(path: str | Path = DEFAULT_TABLE_2_8) -> ReferenceEstimate:
    """Read Table 2.8 (unfiltered identification of the flotor) from ``models/reference/table_2_8.toml``.

    Raises
    ------
    ModelFileError
        Naming the file, the table and the field, for a missing, unknown or malformed entry.
    """
    doc = read_toml(path)
    require_keys(doc, path=path, name="", required=("table_2_8",))
    t = doc["table_2_8"]
    name = "table_2_8"
    require_keys(t, path=path, name=name, required=("table", "source", "mass_kg", "com_cm", "inertia_g_m2"))
    J = get_matrix(t, "inertia_g_m2", 3, 3, path=path, name=name) * G_M2
    if not np.allclose(J, J.T, rtol=0, atol=1e-15):
        raise ModelFileError(
            f"{path}: [{name}] inertia_g_m2: expected a symmetric 3x3 matrix, got {J / G_M2}"
        )
    return ReferenceEstimate(
        table=get_str(t, "table", path=path, name=name),
        source=get_str(t, "source", path=path, name=name),
        mass=_get_float(t, "mass_kg", path=path, name=name, positive=True),
        com=get_vector(t, "com_cm", 3, path=path, name=name) * CM,
        inertia=J,
    )


def shrinkage_targets(table_2_8: ReferenceEstimate, filtered: FlotorParams) -> tuple[float, float]:
    """Table 2.8 against Table 2.2: the mass ratio and the inertia-trace ratio of the unfiltered estimate."""
    return table_2_8.mass / filtered.mass, float(np.trace(table_2_8.inertia) / np.trace(filtered.inertia))
