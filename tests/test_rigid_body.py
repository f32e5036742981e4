"""The flotor model: parameters, Newton–Euler about the origin and the regressor, against oracles."""

import numpy as np
import pytest

from workbench.core.model_files import ModelFileError
from workbench.core.tolerances import EXACT_REL
from workbench.model import rigid_body as rb
from workbench.model.quaternion import skew


def random_params(rng: np.random.Generator) -> rb.FlotorParams:
    """A physically valid random body: inertia about the centre of mass from random principal moments."""
    moments = rng.uniform(0.8e-3, 1.2e-3, 3)  # any draw meets the triangle inequalities
    A = rng.standard_normal((3, 3))
    U, _ = np.linalg.qr(A)
    Jc = U @ np.diag(moments) @ U.T
    m = rng.uniform(0.3, 1.5)
    c = rng.uniform(-0.02, 0.02, 3)
    cx = skew(c)
    return rb.FlotorParams.create(m, c, Jc - m * cx @ cx)


def oracle_wrench(p: rb.FlotorParams, a_minus_g, w, wd):
    """Newton–Euler about the centre of mass, then the wrench moved to the flotor origin."""
    c = p.com
    a_c = a_minus_g + np.cross(wd, c) + np.cross(w, np.cross(w, c))  # acceleration of the centre of mass
    f = p.mass * a_c
    Jc = p.inertia_com
    tau_c = Jc @ wd + np.cross(w, Jc @ w)
    return np.concatenate([f, tau_c + np.cross(c, f)])


def test_regressor_matches_newton_euler_about_the_centre_of_mass(rng):
    for _ in range(20):
        p = random_params(rng)
        a_g, w, wd = rng.standard_normal(3) * 10, rng.standard_normal(3) * 5, rng.standard_normal(3) * 50
        A = np.array(rb.regressor(a_g, w, wd))
        assert A.shape == (6, 10)
        expected = oracle_wrench(p, a_g, w, wd)
        np.testing.assert_allclose(A @ p.theta, expected, rtol=EXACT_REL * 100, atol=EXACT_REL * 100)
        np.testing.assert_allclose(
            np.array(rb.inverse_dynamics(p.theta, a_g, w, wd)).ravel(),
            expected,
            rtol=EXACT_REL * 100,
            atol=EXACT_REL * 100,
        )


def test_regressor_is_reachable_with_named_io():
    assert rb.regressor.name() == "regressor"
    assert rb.regressor.name_in() == ["a_minus_g", "omega", "omega_dot"]
    assert rb.regressor.name_out() == ["A"]
    assert rb.regressor.size_out(0) == (6, 10)


def test_forward_dynamics_inverts_inverse_dynamics(rng):
    for _ in range(20):
        p = random_params(rng)
        w, wrench, g = rng.standard_normal(3) * 3, rng.standard_normal(6), rng.standard_normal(3) * 9.81
        a, wd = (np.array(v).ravel() for v in rb.forward_dynamics(p.theta, wrench, w, g))
        back = oracle_wrench(p, a - g, w, wd)
        np.testing.assert_allclose(back, wrench, rtol=1e-10, atol=1e-12)


def test_theta_roundtrip_and_composite_sum(rng):
    p, q = random_params(rng), random_params(rng)
    np.testing.assert_allclose(rb.FlotorParams.from_theta(p.theta).theta, p.theta, rtol=EXACT_REL)
    s = p + q
    assert s.mass == pytest.approx(p.mass + q.mass)
    np.testing.assert_allclose(s.mass * s.com, p.mass * p.com + q.mass * q.com, atol=1e-15)
    np.testing.assert_allclose(s.inertia, p.inertia + q.inertia, atol=1e-15)


def test_thesis_bodies_load_and_are_physical(models_dir):
    flotor = rb.load_flotor(models_dir / "flotor.toml")
    assert flotor.mass == pytest.approx(0.604)
    np.testing.assert_allclose(flotor.com, [-0.0004, 0.0003, -0.0011])
    sim = rb.load_flotor(models_dir / "simulation_flotor.toml")
    # (3.35) with the signs read from the OCR is positive definite.
    assert np.linalg.eigvalsh(sim.inertia_com).min() > 0


@pytest.mark.parametrize(
    ("mass", "com", "inertia", "match"),
    [
        (-1.0, [0, 0, 0], np.eye(3) * 1e-3, "mass must be > 0"),
        (1.0, [0, 0, 0], np.diag([1e-3, 1e-3, -1e-3]), "positive definite"),
        (1.0, [0, 0, 0], np.diag([1e-3, 1e-3, 3e-3]), "triangle inequality"),
        (1.0, [0, 0, 0], [[1e-3, 1e-4, 0], [0, 1e-3, 0], [0, 0, 1e-3]], "symmetric"),
        (1.0, [0, 0], np.eye(3) * 1e-3, "centre of mass"),
    ],
)
def test_invalid_parameters_are_rejected_naming_the_condition(mass, com, inertia, match):
    with pytest.raises(ValueError, match=match):
        rb.FlotorParams.create(mass, com, inertia)


def test_inertia_about_origin_must_be_consistent_with_com():
    # Positive definite about the origin, but not about the centre of mass 10 cm away.
    with pytest.raises(ValueError, match="centre of mass must be positive definite"):
        rb.FlotorParams.create(1.0, [0.1, 0, 0], np.eye(3) * 1e-3)


def test_bad_files_name_file_and_field(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[flotor]\nmass_kg = -0.5\ncom_cm = [0,0,0]\ninertia_g_m2 = [[1,0,0],[0,1,0],[0,0,1]]\n")
    with pytest.raises(ModelFileError, match=r"bad.toml.*mass must be > 0"):
        rb.load_flotor(bad)
    bad.write_text("[flotor]\nmass_kg = 0.5\ncom_cm = [0,0]\ninertia_g_m2 = [[1,0,0],[0,1,0],[0,0,1]]\n")
    with pytest.raises(ModelFileError, match=r"\[flotor\] com_cm: expected a list of 3"):
        rb.load_flotor(bad)
    bad.write_text(
        "[flotor]\nmass_kg = 0.5\nmass_g = 1\ncom_cm = [0,0,0]\ninertia_g_m2 = [[1,0,0],[0,1,0],[0,0,1]]\n"
    )
    with pytest.raises(ModelFileError, match=r"unknown key.*mass_g"):
        rb.load_flotor(bad)
    bad.write_text("[flotor\nmass_kg = 0.5\n")
    with pytest.raises(ModelFileError, match="malformed TOML"):
        rb.load_flotor(bad)
