"""The numbers that fix the shape of the torque-estimator dynamics, the atlas grids and one cell's parameters.

For ``J = lambda I`` the scaled error system (:mod:`workbench.studies.atlas.system`) depends on two numbers
only: the damping ratio ``zeta = kv / (2 sqrt(kp))`` (or ``r = kp / kv^2 = 1 / (4 zeta^2)``) and the torque
fraction ``sigma = |J tau0| / (kp/2)``. This module holds them, the closed-form boundaries they imply (local
stability :func:`critical_torque_fraction`, the runaway :func:`runaway_threshold`), the grids of the sweep,
the thesis's gains and :class:`CellSpec`, one physical parameter set realising a ``(zeta, sigma)`` cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "DAMPING_GRID",
    "QUICK_DAMPING_GRID",
    "QUICK_TORQUE_GRID",
    "THESIS_KP",
    "THESIS_KV",
    "THESIS_LAMBDA",
    "TORQUE_AXIS",
    "TORQUE_GRID",
    "CellSpec",
    "cell_spec",
    "critical_torque_fraction",
    "damping_ratio",
    "runaway_threshold",
    "stiffness_number",
]

#: Damping numbers of the atlas, ``zeta = kv / (2 sqrt(kp))``.
DAMPING_GRID: tuple[float, ...] = (0.1, 0.5, 1.0, 2.0, 4.0, 10.0, 100.0, 1000.0)
#: Torque fractions ``sigma = |J tau0| / (kp / 2)``.
TORQUE_GRID: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
#: The coarse grid of ``--quick``.
QUICK_DAMPING_GRID: tuple[float, ...] = (0.1, 1.0, 100.0)
QUICK_TORQUE_GRID: tuple[float, ...] = (0.1, 0.5, 0.9)
#: Thesis Section 3.5 orientation-observer gains (also models/observers.toml) and the inertia of its
#: small-angle remark ("all elements equal to 0.9 g m^2"), SI: kp kg^2 m^4 s^-2 (N m kg m^2; the thesis's
#: "N m" does not fit (3.28)), kv kg m^2 s^-1 (N m s), lambda kg m^2.
THESIS_KP = 0.16
THESIS_KV = 0.45
THESIS_LAMBDA = 0.9e-3
#: The torque direction ``n`` of the scaled system (``z``; rotational equivariance makes it general).
TORQUE_AXIS = np.array([0.0, 0.0, 1.0])


def damping_ratio(kp: float, kv: float) -> float:
    """Linearised damping ratio at zero torque, ``zeta = kv / (2 sqrt(kp))`` (independent of ``lambda``)."""
    if kp <= 0 or kv <= 0:
        raise ValueError(f"damping_ratio: gains must be > 0, got kp={kp!r}, kv={kv!r}")
    return kv / (2.0 * math.sqrt(kp))


def stiffness_number(kp: float, kv: float) -> float:
    """``r = kp / kv^2 = 1 / (4 zeta^2)``, the coefficient of the momentum equation in scaled time."""
    if kp <= 0 or kv <= 0:
        raise ValueError(f"stiffness_number: gains must be > 0, got kp={kp!r}, kv={kv!r}")
    return kp / kv**2


def critical_torque_fraction(r: float) -> float:
    """Closed-form local stability boundary: the equilibrium is stable iff ``sigma <
    sqrt(2/(1+sqrt(1+4r^2)))``.

    Derivation: the tangent linearisation is ``[[0, -r I], [M, -M]]`` with ``M = c I + sigma [n x]``, whose
    eigenvalues solve ``l^2 + mu l + r mu = 0`` for ``mu`` in ``{c, c +- i sigma} = {c, exp(+-i asin
    sigma)}``;
    a root ``l = i w`` needs ``w^4 = r^2 + w^2`` and ``sigma = 1/|w|``.
    """
    if r <= 0:
        raise ValueError(f"critical_torque_fraction: r must be > 0, got {r!r}")
    return math.sqrt(2.0 / (1.0 + math.sqrt(1.0 + 4.0 * r * r)))


@dataclass(frozen=True)
class CellSpec:
    """One atlas cell: the shape numbers and a physical parameter set realising them (SI).

    Attributes
    ----------
    zeta : float
        Damping number ``kv / (2 sqrt(kp))``.
    sigma : float
        Torque fraction ``|J tau0| / (kp/2)``, in [0, 1).
    kp, kv : float
        Observer gains as in (3.28): ``kp`` in kg^2 m^4 s^-2 (N m kg m^2; the thesis labels it N m),
        ``kv`` in kg m^2 s^-1 (N m s), so ``zeta`` and ``r`` are dimensionless.
    inertia : float
        ``lambda`` of ``J = lambda I``, kg m^2.
    label : str
        ``"grid"`` or ``"thesis"``.
    """

    zeta: float
    sigma: float
    kp: float
    kv: float
    inertia: float
    label: str = "grid"

    @property
    def r(self) -> float:
        """``kp / kv^2``."""
        return stiffness_number(self.kp, self.kv)

    @property
    def tau0(self) -> float:
        """Environment torque magnitude, N m: ``sigma kp / (2 lambda)``."""
        return self.sigma * self.kp / (2.0 * self.inertia)

    @property
    def time_scale(self) -> float:
        """Seconds per unit of scaled time, ``2 lambda / kv``."""
        return 2.0 * self.inertia / self.kv

    @property
    def key(self) -> str:
        """File-name stem of the cell."""
        return f"{self.label}_z{self.zeta:g}_s{self.sigma:g}".replace(".", "p")


def cell_spec(
    zeta: float, sigma: float, *, kp: float = THESIS_KP, inertia: float = THESIS_LAMBDA, label: str = "grid"
) -> CellSpec:
    """Validated :class:`CellSpec`; ``kv = 2 zeta sqrt(kp)`` realises ``zeta`` with the given ``kp``,
    ``lambda``."""
    for name, v in (("zeta", zeta), ("kp", kp), ("inertia", inertia)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"cell_spec: {name} must be > 0 and finite, got {v!r}")
    if not (0.0 <= sigma < 1.0):
        raise ValueError(f"cell_spec: torque fraction sigma must be in [0, 1), got {sigma!r}")
    return CellSpec(float(zeta), float(sigma), float(kp), 2.0 * zeta * math.sqrt(kp), float(inertia), label)


def runaway_threshold(r: float, sigma: float) -> float:
    """``sqrt(1/sigma^2 + 2 r)``: on the torque axis with ``e0 = 1``, a larger ``|m|`` provably runs away."""
    return math.sqrt(1 / max(sigma, 1e-12) ** 2 + 2 * r)
