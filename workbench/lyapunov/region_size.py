"""Size (area in 2-D, volume in n-D) of a sublevel set ``{V <= rho}``, in the state's units to the power n.

* Quadratic ``V = x^T P x`` with ``P`` positive definite: exact, the ellipsoid volume
  ``pi^(n/2) / Gamma(n/2 + 1) * rho^(n/2) / sqrt(det P)``.
* Any other ``V``: a Monte Carlo estimate with a seeded generator (``np.random.default_rng(seed)``) over a
  box that holds the set, with its Clopper-Pearson confidence interval (``scipy.stats.beta``). The box is
  found by root scans along many rays (the largest radius at which ``V(r u) <= rho``), enlarged by
  :data:`BOX_MARGIN`; its faces are then sampled and an estimate whose box face meets the set is refused
  (:class:`~workbench.core.errors.UntrustworthyResultError`), so the box never silently cuts the set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy.special import gammaln

from workbench.core.errors import BadInputError, UntrustworthyResultError
from workbench.lyapunov.polynomial import Polynomial

__all__ = ["BOX_MARGIN", "MC_CONFIDENCE", "MC_SAMPLES", "RegionSize", "ellipsoid_volume", "sublevel_size"]

#: Default number of Monte Carlo samples (relative half-width of the 95 % interval about 0.3 % at a fill
#: fraction of one half).
MC_SAMPLES = 400_000
#: Default two-sided confidence of the Monte Carlo (Clopper-Pearson) interval.
MC_CONFIDENCE = 0.95
#: The ray-scan box is enlarged by this factor (each half-width) before sampling.
BOX_MARGIN = 1.25
#: Number of rays of the extent scan (per dimension pair in 2-D; random directions otherwise).
_N_RAYS = 2048
#: Samples per box face in the check that the box holds the set.
_FACE_SAMPLES = 4096


@dataclass(frozen=True)
class RegionSize:
    """The size of ``{V <= rho}``.

    Attributes
    ----------
    value : float
        Area (n = 2) or volume, in the state's units to the power n.
    lower, upper : float
        Confidence interval (equal to ``value`` when exact).
    method : {"exact", "monte_carlo"}
        Ellipsoid formula or Monte Carlo.
    confidence : float
        Two-sided confidence of ``[lower, upper]`` (1.0 when exact).
    n_samples, n_inside : int
        Monte Carlo samples and how many fell in the set (0 when exact).
    box : tuple of (float, float)
        Sampling box per state (empty when exact).
    seed : int or None
        Seed of the sampling.
    """

    value: float
    lower: float
    upper: float
    method: Literal["exact", "monte_carlo"]
    confidence: float = 1.0
    n_samples: int = 0
    n_inside: int = 0
    box: tuple[tuple[float, float], ...] = ()
    seed: int | None = None


def ellipsoid_volume(p: npt.ArrayLike, rho: float) -> float:
    """Volume of ``{x : x^T P x <= rho}`` for positive definite ``P`` (units of x to the power n).

    Raises
    ------
    BadInputError
        If ``P`` is not square, symmetric positive definite, or ``rho < 0``.
    """
    mat = np.asarray(p, dtype=np.float64)
    if mat.ndim != 2 or mat.shape[0] != mat.shape[1]:
        raise BadInputError(f"ellipsoid_volume: P must be square, got shape {mat.shape}")
    if rho < 0:
        raise BadInputError(f"ellipsoid_volume: rho must be >= 0, got {rho!r}")
    n = mat.shape[0]
    sym = 0.5 * (mat + mat.T)
    sign, logdet = np.linalg.slogdet(sym)
    if sign <= 0 or float(np.linalg.eigvalsh(sym)[0]) <= 0:
        raise BadInputError("ellipsoid_volume: P is not positive definite")
    log_unit = 0.5 * n * math.log(math.pi) - float(gammaln(0.5 * n + 1.0))
    return math.exp(log_unit + 0.5 * n * math.log(rho) - 0.5 * logdet) if rho > 0 else 0.0


def _quadratic_matrix(v: Polynomial) -> npt.NDArray[np.float64] | None:
    """``P`` with ``V = x^T P x`` when ``V`` is a quadratic form, else None."""
    if v.is_zero() or v.min_degree != 2 or v.degree != 2:
        return None
    n = v.nvars
    p = np.zeros((n, n))
    for m, c in v.terms.items():
        idx = [i for i, k in enumerate(m) for _ in range(k)]
        i, j = idx
        if i == j:
            p[i, i] = float(c)
        else:
            p[i, j] = p[j, i] = float(c) / 2
    return p


def _directions(n: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
    if n == 1:
        return np.array([[1.0], [-1.0]])
    if n == 2:
        t = np.linspace(0.0, 2 * np.pi, _N_RAYS, endpoint=False)
        return np.column_stack([np.cos(t), np.sin(t)])
    u = rng.standard_normal((_N_RAYS * n, n))
    u = np.vstack([u, np.eye(n), -np.eye(n)])
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _ray_extent(v: Polynomial, rho: float, u: npt.NDArray[np.float64]) -> float:
    """Largest ``r`` with ``V(r u) <= rho`` along ray ``u`` (``inf`` if unbounded), from polynomial roots."""
    deg = v.degree
    coeffs = np.zeros(deg + 1)  # coeffs[k] multiplies r^k
    for m, c in v.terms.items():
        coeffs[sum(m)] += float(c) * float(np.prod(u ** np.array(m)))
    lead = coeffs[-1]
    if lead <= 0:
        return math.inf
    q = coeffs.copy()
    q[0] -= rho
    roots = np.roots(q[::-1])
    real = roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots))].real
    pos = real[real > 0]
    return float(pos.max()) if len(pos) else 0.0


def sublevel_size(
    V: Polynomial,
    rho: float,
    *,
    samples: int = MC_SAMPLES,
    seed: int = 0,
    confidence: float = MC_CONFIDENCE,
    box: npt.ArrayLike | None = None,
) -> RegionSize:
    """Area or volume of ``{V <= rho}``: exact for a quadratic form, otherwise Monte Carlo (module notes).

    Parameters
    ----------
    V : Polynomial
        The function (exact polynomial); ``{V <= rho}`` must be bounded.
    rho : float
        The level.
    samples : int
        Monte Carlo samples.
    seed : int
        Seed of ``np.random.default_rng``.
    confidence : float
        Two-sided confidence of the interval, in (0, 1).
    box : array_like, shape (n, 2), optional
        Sampling box ``[[lo, hi], ...]`` (units of x) known to hold the set; default from ray scans.

    Returns
    -------
    RegionSize

    Raises
    ------
    BadInputError
        On a bad level, sample count, confidence or box.
    UntrustworthyResultError
        If the set is unbounded along a scanned ray, or meets a face of the sampling box.
    """
    from scipy.stats import beta as beta_dist  # on use: ~2 s of CPU to import

    if not (math.isfinite(rho) and rho >= 0):
        raise BadInputError(f"sublevel_size: rho must be finite and >= 0, got {rho!r}")
    if not 0 < confidence < 1:
        raise BadInputError(f"sublevel_size: confidence must be in (0, 1), got {confidence!r}")
    if samples < 100:
        raise BadInputError(f"sublevel_size: samples must be >= 100, got {samples!r}")
    n = V.nvars
    pmat = _quadratic_matrix(V)
    if pmat is not None and float(np.linalg.eigvalsh(pmat)[0]) > 0:
        vol = ellipsoid_volume(pmat, rho)
        return RegionSize(vol, vol, vol, "exact")
    rng = np.random.default_rng(seed)
    if box is None:
        dirs = _directions(n, rng)
        ext = np.array([_ray_extent(V, rho, u) for u in dirs])
        if not np.all(np.isfinite(ext)):
            raise UntrustworthyResultError(
                f"sublevel_size: {{V <= {rho:g}}} is unbounded along a scanned ray"
            )
        pts = dirs * ext[:, None]
        lo_b = pts.min(axis=0)
        hi_b = pts.max(axis=0)
        half = 0.5 * (hi_b - lo_b)
        mid = 0.5 * (hi_b + lo_b)
        half = np.maximum(half * BOX_MARGIN, 1e-12)
        bx = np.column_stack([mid - half, mid + half])
    else:
        bx = np.asarray(box, dtype=np.float64)
        if bx.shape != (n, 2) or not np.all(bx[:, 1] > bx[:, 0]):
            raise BadInputError(
                f"sublevel_size: box must have shape ({n}, 2) with lo < hi, got {bx.tolist()}"
            )
    for i in range(n):
        for side in (0, 1):
            face = rng.uniform(bx[:, 0], bx[:, 1], size=(_FACE_SAMPLES, n))
            face[:, i] = bx[i, side]
            if np.any(V.evaluate(face) <= rho):
                raise UntrustworthyResultError(
                    f"sublevel_size: {{V <= {rho:g}}} meets the sampling box face x{i} = {bx[i, side]:g}"
                )
    widths = bx[:, 1] - bx[:, 0]
    box_vol = float(np.prod(widths))
    inside = 0
    chunk = 100_000
    done = 0
    while done < samples:
        k = min(chunk, samples - done)
        pts = rng.uniform(bx[:, 0], bx[:, 1], size=(k, n))
        inside += int(np.count_nonzero(V.evaluate(pts) <= rho))
        done += k
    alpha = 1.0 - confidence
    lo = float(beta_dist.ppf(alpha / 2, inside, samples - inside + 1)) if inside > 0 else 0.0
    hi = float(beta_dist.ppf(1 - alpha / 2, inside + 1, samples - inside)) if inside < samples else 1.0
    return RegionSize(
        value=box_vol * inside / samples,
        lower=box_vol * lo,
        upper=box_vol * hi,
        method="monte_carlo",
        confidence=confidence,
        n_samples=samples,
        n_inside=inside,
        box=tuple((float(a), float(b)) for a, b in bx),
        seed=seed,
    )
