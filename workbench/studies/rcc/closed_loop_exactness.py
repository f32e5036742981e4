"""The exactness of the RCC law: the composed closed loop is (6.95), checked at random states, and an
environment wrench enters as predicted.
"""

from __future__ import annotations

import numpy as np

from workbench.control import RCCGains, closed_loop_residual, environment_forcing, pack_params
from workbench.model.quaternion import random_unit_quaternions
from workbench.studies.rcc.settings import study_setup

__all__ = [
    "exactness",
]


def exactness(n: int = 20, seed: int = 0) -> dict[str, float]:
    """Largest residual of (6.95) over random states, without and with an environment wrench.

    Returns the residuals (1/s^2) and the scale of the terms (``Kp1 |e|``) for a relative figure.
    """
    plant, _, _ = study_setup()
    rng = np.random.default_rng(seed)
    f = closed_loop_residual()
    gains = RCCGains.from_stiffness(plant, [4000, 3000, 5000], [0.2, 0.05, 0.3], 0.7, 0.9)
    worst = {"no_env": 0.0, "env_vs_predicted": 0.0, "scale": 0.0}
    for _ in range(n):
        r = rng.normal(0, 0.05, 3)
        q_ref = random_unit_quaternions(rng, 1)[0]
        q = random_unit_quaternions(rng, 1)[0]
        x = np.concatenate([rng.normal(0, 0.01, 3), rng.normal(0, 0.1, 3), q, rng.normal(0, 2, 3)])
        prm = pack_params(r, gains)
        pref = rng.normal(0, 0.01, 3)
        g = [0, 0, -9.81]
        r1, r2 = (
            np.array(v).ravel() for v in f(plant.theta, plant.theta, prm, x, np.zeros(6), pref, q_ref, g)
        )
        we = rng.normal(0, 1, 6) * np.array([1, 1, 1, 0.01, 0.01, 0.01])
        s1, s2 = (np.array(v).ravel() for v in f(plant.theta, plant.theta, prm, x, we, pref, q_ref, g))
        f1, f2 = environment_forcing(plant.theta, we, q, q_ref, r)
        worst["no_env"] = max(worst["no_env"], np.abs(r1).max(), np.abs(r2).max())
        worst["env_vs_predicted"] = max(
            worst["env_vs_predicted"], np.abs(s1 - f1).max(), np.abs(s2 - f2).max()
        )
        worst["scale"] = max(worst["scale"], float(np.abs(gains.kp1 @ x[0:3]).max()))
    return {k: float(v) for k, v in worst.items()}
