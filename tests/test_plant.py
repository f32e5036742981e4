"""The plant and its integrator: invariants of torque-free motion and the analytic free fall."""

import numpy as np
import pytest

from workbench.core.tolerances import CONSERVATION_REL, EXACT_REL
from workbench.model.quaternion import rotation_matrix
from workbench.model.rigid_body import load_flotor
from workbench.simulation.simulate import InitialState, Scenario, simulate


@pytest.fixture
def flotor(models_dir):
    return load_flotor(models_dir / "flotor.toml")


def invariants(flotor, sig):
    """Angular momentum about the centre of mass (inertial), linear momentum, kinetic energy."""
    m, c, Jc = flotor.mass, flotor.com, flotor.inertia_com
    H, P, E = [], [], []
    for v, q, w in zip(sig["velocity"], sig["attitude"], sig["omega_body"], strict=True):
        R = rotation_matrix(q)
        vc = v + R @ np.cross(w, c)
        H.append(R @ (Jc @ w))
        P.append(m * vc)
        E.append(0.5 * m * vc @ vc + 0.5 * w @ Jc @ w)
    return np.array(H), np.array(P), np.array(E)


def test_torque_free_tumbling_conserves_momentum_and_energy(flotor):
    # An asymmetric body tumbling near its intermediate axis: the hardest case for an integrator.
    ini = InitialState(velocity=np.array([0.01, -0.02, 0.005]), omega_body=np.array([0.3, 4.0, 0.2]))
    res = simulate(Scenario("tumble", 10.0, flotor, gravity_m_s2=0.0, initial=ini), compiled=False)
    H, P, E = invariants(flotor, res.signals)
    assert np.linalg.norm(H - H[0], axis=1).max() <= CONSERVATION_REL * np.linalg.norm(H[0])
    assert np.linalg.norm(P - P[0], axis=1).max() <= CONSERVATION_REL * np.linalg.norm(P[0])
    assert np.abs(E - E[0]).max() <= CONSERVATION_REL * E[0]
    # The motion really tumbles (the test is not trivially passed by a body at rest).
    assert np.ptp(res.signals["omega_body"][:, 1]) > 1.0
    assert np.abs(np.linalg.norm(res.signals["attitude"], axis=1) - 1).max() < 1e-14


def test_free_fall_matches_the_analytic_solution(flotor):
    p0, v0 = np.array([0.001, -0.002, 0.003]), np.array([0.05, 0.0, 0.2])
    res = simulate(
        Scenario("fall", 1.0, flotor, initial=InitialState(position=p0, velocity=v0)), compiled=False
    )
    t = res.t
    expected = p0 + v0 * t[:, None] + 0.5 * np.array([0, 0, -9.81]) * t[:, None] ** 2
    scale = np.abs(expected).max()
    np.testing.assert_allclose(res.signals["position"], expected, rtol=0, atol=1e2 * EXACT_REL * scale)
    np.testing.assert_allclose(res.signals["attitude"], np.tile([1, 0, 0, 0], (len(t), 1)), atol=1e-15)
