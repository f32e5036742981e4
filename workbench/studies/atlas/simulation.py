"""Simulation evidence of the torque atlas: vectorised RK4 of the switched scaled system from sampled states.

:func:`rk4_step` advances a batch of states (columns) of the scaled error system with the thesis's sign
switch ``s = sgn(e0)`` (optionally on a body turning at a constant scaled rate); :func:`simulate_batch`
classifies each sampled initial state (:func:`sample_initial_states`) as converged (entered a certified set
:class:`CertifiedSets`, or near an unstable equilibrium), escaped or undecided within the horizon. This is
evidence, not proof: the proofs are the certified sets themselves.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from workbench.core.tolerances import ATLAS_CONVERGED_DISTANCE
from workbench.studies.atlas.kernels import rk4_batch
from workbench.studies.atlas.numbers import TORQUE_AXIS, runaway_threshold

__all__ = [
    "SAMPLE_M_RADIUS",
    "SAMPLE_SEED",
    "CertifiedSets",
    "SimulationResult",
    "rk4_step",
    "sample_initial_states",
    "simulate_batch",
]

#: Seed of the sampled initial states (the same samples in every cell: common random numbers).
SAMPLE_SEED = 1993
#: Sampled initial states: |m| <= SAMPLE_M_RADIUS (scaled momentum error, m = mu / kv), attitude uniform.
SAMPLE_M_RADIUS = 1.0


def _rhs(X: np.ndarray, r: float, sigma: float, omega: np.ndarray | None) -> np.ndarray:
    """Rates of the switched scaled system (``s = sgn(e0)``) at the columns of ``X``."""
    m, e0, e = X[0:3], X[3], X[4:7]
    s = np.where(e0 >= 0, 1.0, -1.0)
    es = e * s
    u = m - es
    out = np.empty_like(X)
    out[0:3] = -r * es
    out[2] += r * sigma
    out[3] = -np.sum(e * u, axis=0)
    cr0 = e[1] * u[2] - e[2] * u[1]
    cr1 = e[2] * u[0] - e[0] * u[2]
    cr2 = e[0] * u[1] - e[1] * u[0]
    out[4] = e0 * u[0] + cr0
    out[5] = e0 * u[1] + cr1
    out[6] = e0 * u[2] + cr2
    if omega is not None:
        out[4] -= e[1] * omega[2] - e[2] * omega[1]
        out[5] -= e[2] * omega[0] - e[0] * omega[2]
        out[6] -= e[0] * omega[1] - e[1] * omega[0]
    return out


def rk4_step(X: np.ndarray, r: float, sigma: float, dt: float, omega: np.ndarray | None = None) -> np.ndarray:
    """One classical RK4 step of the switched scaled error system for a batch of states.

    The sign ``s = sgn(e0)`` is evaluated at each stage (no event location) and the quaternion is not
    renormalised (the callers do it).

    Parameters
    ----------
    X : numpy.ndarray
        ``(7, n)`` states ``(m, e0, e)`` in scaled units, torque along ``z``.
    r, sigma : float
        ``kp / kv^2`` and the torque fraction.
    dt : float
        Step in scaled time (``t = (2 lambda / kv) t~``).
    omega : numpy.ndarray, optional
        Constant body rate in scaled units ``(2 lambda / kv) omega`` (adds ``-e x omega`` to ``e'``).

    Returns
    -------
    numpy.ndarray
        The ``(7, n)`` states after the step.
    """
    k1 = _rhs(X, r, sigma, omega)
    k2 = _rhs(X + 0.5 * dt * k1, r, sigma, omega)
    k3 = _rhs(X + 0.5 * dt * k2, r, sigma, omega)
    k4 = _rhs(X + dt * k3, r, sigma, omega)
    return X + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def sample_initial_states(n: int, seed: int = SAMPLE_SEED, m_radius: float = SAMPLE_M_RADIUS) -> np.ndarray:
    """``(7, n)`` initial states: ``m`` uniform in the ball ``|m| <= m_radius``, ``q`` uniform on ``S^3``."""
    rng = np.random.default_rng(seed)
    q = rng.standard_normal((4, n))
    q /= np.linalg.norm(q, axis=0)
    m = rng.standard_normal((3, n))
    m *= m_radius * rng.uniform(0, 1, n) ** (1 / 3) / np.linalg.norm(m, axis=0)
    return np.concatenate([m, q])


@dataclass(frozen=True)
class CertifiedSets:
    """Sets proved to lie in the region of attraction, used as the simulation's convergence test."""

    sigma: float
    ellipsoids: tuple[tuple[np.ndarray, float], ...] = ()
    capture: tuple[tuple[float, float], ...] = ()

    def contains(self, X: np.ndarray) -> np.ndarray:
        """Boolean mask of states (columns of ``X``, any sign of ``q``) inside some certified set."""
        s = np.where(X[3] >= 0, 1.0, -1.0)
        m = X[0:3]
        e = X[4:7] * s
        inside = np.zeros(X.shape[1], dtype=bool)
        if self.ellipsoids:
            z = np.concatenate([m - self.sigma * TORQUE_AXIS[:, None], e - self.sigma * TORQUE_AXIS[:, None]])
            for P, rho in self.ellipsoids:
                inside |= np.einsum("in,ij,jn->n", z, P, z) < rho
        if self.capture:
            mn = np.linalg.norm(m, axis=0)
            un = np.linalg.norm(m - e, axis=0)
            for R, d in self.capture:
                inside |= (mn < R) & (un < d)
        return inside


@dataclass(frozen=True)
class SimulationResult:
    """Classification of sampled initial states (simulation evidence).

    Attributes
    ----------
    n : int
    converged, escaped, undecided : int
        Entered a certified set / reached ``|m| > escape_radius`` / neither within the horizon.
    converged_fraction : float
    criterion : str
    horizon_scaled : float
    dt_scaled : float
    wall_time_s : float
    """

    n: int
    converged: int
    escaped: int
    undecided: int
    converged_fraction: float
    criterion: str
    horizon_scaled: float
    dt_scaled: float
    wall_time_s: float


def simulate_batch(
    r: float,
    sigma: float,
    X0: np.ndarray,
    sets: CertifiedSets | None,
    *,
    max_steps: int,
    dt: float | None = None,
    escape_radius: float | None = None,
    omega: np.ndarray | None = None,
) -> SimulationResult:
    """Vectorised RK4 of the switched scaled system from the columns of ``X0``; classify each state.

    With ``sets`` (a stable cell), a state counts as converged when it enters a certified region of
    attraction; without (an unstable equilibrium), when it ends within ``ATLAS_CONVERGED_DISTANCE`` of the
    equilibrium. ``|m| > escape_radius`` (default ``max(3, 1.2 x runaway_threshold)``, beyond which states
    on the axis
    provably run away) counts as escaped (evidence off the axis). Resolved states
    leave the batch. The sign switch of ``e0`` is evaluated at each RK4 stage (no event location).
    """
    t0 = time.perf_counter()
    if dt is None:
        dt = min(0.05, 0.25 / math.sqrt(r))
    esc = escape_radius if escape_radius is not None else max(3.0, 1.2 * runaway_threshold(r, sigma))
    dt = min(dt, 0.6 / (2 * esc))
    X = X0.copy()
    n = X.shape[1]
    conv = esc_n = 0
    steps_done = 0
    check_every = 10
    for k0 in range(0, max_steps, check_every):
        n_block = min(check_every, max_steps - k0)
        # the compiled kernel does the numpy steps bit for bit (kernels module notes)
        Y = rk4_batch(X, r, sigma, dt, n_block, omega)
        if Y is None:
            for _ in range(n_block):
                X = rk4_step(X, r, sigma, dt, omega)
        else:
            X = Y
        steps_done = k0 + n_block
        if steps_done % check_every == 0:
            X[3:7] /= np.linalg.norm(X[3:7], axis=0)
            keep = np.ones(X.shape[1], dtype=bool)
            if sets is not None:
                c = sets.contains(X)
                conv += int(np.sum(c))
                keep &= ~c
            e_mask = np.linalg.norm(X[0:3], axis=0) > esc
            e_mask &= keep
            esc_n += int(np.sum(e_mask))
            keep &= ~e_mask
            X = X[:, keep]
            if X.shape[1] == 0:
                break
    if sets is None and X.shape[1]:
        s = np.where(X[3] >= 0, 1.0, -1.0)
        d = np.sqrt(
            np.sum((X[0:3] - sigma * TORQUE_AXIS[:, None]) ** 2, axis=0)
            + np.sum((X[4:7] * s[None, :] - sigma * TORQUE_AXIS[:, None]) ** 2, axis=0)
        )
        near = d < ATLAS_CONVERGED_DISTANCE
        conv += int(np.sum(near))
        X = X[:, ~near]
    undecided = int(X.shape[1])
    crit = (
        "entered a certified region of attraction"
        if sets is not None
        else f"within {ATLAS_CONVERGED_DISTANCE:g} of the (unstable) equilibrium at the horizon"
    )
    return SimulationResult(
        n, conv, esc_n, undecided, conv / n, crit, steps_done * dt, dt, time.perf_counter() - t0
    )
