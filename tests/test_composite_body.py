"""Composite bodies: shape inertias against Monte-Carlo integration, poses, and the thesis configurations."""

import logging
from pathlib import Path

import numpy as np
import pytest

from workbench.core.model_files import ModelFileError
from workbench.core.tolerances import (
    CONFIGURATION_INERTIA_ABS,
    CONFIGURATION_MASS_REL,
    EXACT_ABS,
    EXACT_REL,
    MONTE_CARLO_SIGMAS,
)
from workbench.model import composite_body as cb
from workbench.model.rigid_body import FlotorParams

log = logging.getLogger(__name__)

CONFIG_NAMES = (
    "flotor_alone",
    "washer",
    "washer_steel_block",
    "washer_plate_56deg",
    "washer_plate_146deg",
    "washer_jr3",
)


# ------------------------------------------------------------------------------ Monte-Carlo oracle


def _inside(shape, pts: np.ndarray) -> np.ndarray:
    """Membership written from the shape's definition (not from its inertia formulas)."""
    x, y, z = pts.T
    if isinstance(shape, cb.Box):
        return np.all(np.abs(pts) <= shape.sides / 2, axis=1)
    rho2 = x**2 + y**2
    if isinstance(shape, cb.Annulus):
        return (
            (rho2 <= shape.outer_radius**2)
            & (rho2 >= shape.inner_radius**2)
            & (np.abs(z) <= shape.thickness / 2)
        )
    return (rho2 <= shape.radius**2) & (np.abs(z) <= shape.height / 2)


def _half_extent(shape) -> np.ndarray:
    if isinstance(shape, cb.Box):
        return shape.sides / 2
    if isinstance(shape, cb.Annulus):
        return np.array([shape.outer_radius, shape.outer_radius, shape.thickness / 2])
    return np.array([shape.radius, shape.radius, shape.height / 2])


def monte_carlo_params(part: cb.Part, rng: np.random.Generator, n: int = 400_000):
    """Volume, com and inertia about the flotor origin by sampling the solid; also the standard errors."""
    h = _half_extent(part.shape)
    local = rng.uniform(-h, h, size=(n, 3))
    keep = _inside(part.shape, local)
    volume = np.prod(2 * h) * keep.mean()
    pts = local[keep] @ part.pose.rotation.T + part.pose.position  # into the flotor frame
    r2 = np.einsum("ij,ij->i", pts, pts)
    integrand = r2[:, None, None] * np.eye(3) - pts[:, :, None] * pts[:, None, :]
    m = part.mass
    J = m * integrand.mean(axis=0)
    J_se = m * integrand.std(axis=0) / np.sqrt(len(pts))
    com = pts.mean(axis=0)
    com_se = pts.std(axis=0) / np.sqrt(len(pts))
    return volume, com, com_se, J, J_se


def _random_pose(rng: np.random.Generator) -> cb.Pose:
    return cb.Pose.create(rng.uniform(-0.05, 0.05, 3), rng.uniform(-180, 180), rng.uniform(-1.5, 1.5, 3))


SHAPES = {
    "annulus": cb.Annulus.create(0.03, 0.012, 0.015),
    "box": cb.Box.create([0.05, 0.02, 0.01]),
    "cylinder": cb.SolidCylinder.create(0.015, 0.06),
}


@pytest.mark.parametrize("shape_name", list(SHAPES))
def test_shape_inertia_matches_monte_carlo_integration(shape_name, rng):
    shape = SHAPES[shape_name]
    part = cb.Part.create(shape_name, shape, _random_pose(rng), density=cb.ALUMINIUM_DENSITY)
    vol, com, com_se, J, J_se = monte_carlo_params(part, rng)
    p = part.params
    # Volume from the acceptance fraction (binomial standard error).
    box_vol = np.prod(2 * _half_extent(shape))
    frac = shape.volume / box_vol
    vol_se = box_vol * np.sqrt(frac * (1 - frac) / 400_000)
    assert abs(vol - shape.volume) <= MONTE_CARLO_SIGMAS * vol_se
    assert np.all(np.abs(com - p.com) <= MONTE_CARLO_SIGMAS * com_se + EXACT_ABS)
    assert np.all(np.abs(J - p.inertia) <= MONTE_CARLO_SIGMAS * J_se + EXACT_ABS)


def test_textbook_formulas_and_parallel_axis():
    m, a, b, c, d = 0.4, 0.02, 0.03, 0.12, 0.07
    box = cb.Part.create("b", cb.Box.create([a, b, c]), cb.Pose.create([0, 0, d], 0, [0, 0, 0]), mass=m)
    expected = np.diag(
        [m * (b**2 + c**2) / 12 + m * d**2, m * (a**2 + c**2) / 12 + m * d**2, m * (a**2 + b**2) / 12]
    )
    np.testing.assert_allclose(box.params.inertia, expected, rtol=EXACT_REL, atol=EXACT_ABS)
    # Thin-walled limit of the annulus: a hoop, Izz -> m R^2.
    R = 0.05
    hoop = cb.Annulus.create(R, R * (1 - 1e-9), 1e-9)
    assert hoop.centroidal_inertia(m)[2, 2] == pytest.approx(m * R**2, rel=1e-8)
    # A solid annulus (no hole) is the solid cylinder.
    np.testing.assert_allclose(
        cb.Annulus.create(0.02, 0.0, 0.05).centroidal_inertia(m),
        cb.SolidCylinder.create(0.02, 0.05).centroidal_inertia(m),
        rtol=EXACT_REL,
    )
    # Off-axis position: the products of inertia are -m x y etc.
    pos = np.array([0.01, -0.02, 0.03])
    pt = cb.Part.create("p", cb.Box.create([0.01] * 3), cb.Pose.create(pos, 0, [0, 0, 0]), mass=m)
    assert pt.params.inertia[0, 1] == pytest.approx(-m * pos[0] * pos[1], rel=EXACT_REL)  # cube: no own term
    assert pt.params.inertia[1, 2] == pytest.approx(-m * pos[1] * pos[2], rel=EXACT_REL)


def test_pose_rotation_conventions():
    box = cb.Box.create([0.1, 0.02, 0.01])
    J = box.centroidal_inertia(1.0)
    yawed = cb.Part.create("y", box, cb.Pose.create([0, 0, 0], 90.0, [0, 0, 0]), mass=1.0)
    # Long side along flotor y after a 90 deg yaw: Ixx and Iyy swap.
    np.testing.assert_allclose(
        np.diag(yawed.inertia_about_centroid), [J[1, 1], J[0, 0], J[2, 2]], rtol=EXACT_REL, atol=EXACT_ABS
    )
    # yaw and a rotation vector about z are the same rotation.
    a = 37.0
    p1 = cb.Pose.create([0, 0, 0], a, [0, 0, 0])
    p2 = cb.Pose.create([0, 0, 0], 0.0, [0, 0, np.radians(a)])
    np.testing.assert_allclose(p1.rotation, p2.rotation, atol=EXACT_ABS)
    # The rotation vector is applied first: local z -> flotor -y (about x by +90), then yaw 90: -y -> +x.
    p3 = cb.Pose.create([0, 0, 0], 90.0, [np.pi / 2, 0, 0])
    np.testing.assert_allclose(p3.rotation @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    # The product of inertia of a box yawed by phi: (I_u - I_v) sin(phi) cos(phi), I_u about the long side.
    phi = np.radians(56.0)
    part = cb.Part.create("p", box, cb.Pose.create([0, 0, 0], 56.0, [0, 0, 0]), mass=1.0)
    assert part.inertia_about_centroid[0, 1] == pytest.approx(
        (J[0, 0] - J[1, 1]) * np.sin(phi) * np.cos(phi), rel=1e-12
    )


def test_composite_is_the_sum_of_parts(rng):
    parts = [cb.Part.create(n, s, _random_pose(rng), density=cb.STEEL_DENSITY) for n, s in SHAPES.items()]
    total = cb.composite(parts)
    assert total.mass == pytest.approx(sum(p.mass for p in parts), rel=EXACT_REL)
    np.testing.assert_allclose(
        total.inertia, sum(p.params.inertia for p in parts), rtol=EXACT_REL, atol=EXACT_ABS
    )
    with pytest.raises(ValueError, match="no parts"):
        cb.composite([])


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: cb.Annulus.create(0.01, 0.02, 0.01), "inner_radius must be < outer_radius"),
        (lambda: cb.Annulus.create(0.02, -0.001, 0.01), "inner_radius"),
        (lambda: cb.Annulus.create(0.02, 0.01, 0.0), "thickness"),
        (lambda: cb.Box.create([0.1, -0.1, 0.1]), r"sides\[y\]"),
        (lambda: cb.Box.create([0.1, 0.1]), "sides must be 3"),
        (lambda: cb.SolidCylinder.create(float("nan"), 0.1), "radius"),
        (lambda: cb.SolidCylinder.create(0.1, 0.0), "height"),
        (lambda: cb.Pose.create([0, 0], 0, [0, 0, 0]), "position"),
        (lambda: cb.Pose.create([0, 0, 0], float("inf"), [0, 0, 0]), "yaw_deg"),
        (
            lambda: cb.Part.create("x", cb.Box.create([1, 1, 1]), cb.Pose.create([0, 0, 0], 0, [0, 0, 0])),
            "exactly one of mass",
        ),
        (
            lambda: cb.Part.create(
                "x", cb.Box.create([1, 1, 1]), cb.Pose.create([0, 0, 0], 0, [0, 0, 0]), density=-1.0
            ),
            "density",
        ),
    ],
)
def test_factories_reject_bad_input_naming_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


# --------------------------------------------------------------------------------- configurations


def _load(models_dir: Path, name: str) -> cb.Configuration:
    return cb.load_configuration(models_dir / "configurations" / f"{name}.toml")


@pytest.mark.parametrize("name", CONFIG_NAMES)
def test_configurations_load_and_total_is_base_plus_parts(models_dir, name):
    c = _load(models_dir, name)
    assert c.thesis.table.startswith("2.")
    added_mass = sum(p.mass for p in c.parts)
    assert c.total.mass == pytest.approx(c.base.mass + added_mass, rel=EXACT_REL)
    expected_J = c.base.inertia + sum((p.params.inertia for p in c.parts), np.zeros((3, 3)))
    np.testing.assert_allclose(c.total.inertia, expected_J, rtol=EXACT_REL, atol=EXACT_ABS)
    # Table 2.2 is the base of every configuration.
    assert c.base.mass == pytest.approx(0.604)
    for p in c.parts:  # stored materials are what the comments say
        if p.density is not None:
            assert p.density in (cb.ALUMINIUM_DENSITY, cb.STEEL_DENSITY)


@pytest.mark.parametrize("name", CONFIG_NAMES[1:])
def test_configuration_reproduces_thesis_calculated_change(models_dir, name):
    c = _load(models_dir, name)
    thesis = c.thesis_change()
    assert thesis is not None
    m, com, J = c.computed_change()
    tm, tcom, tJ = thesis
    log.info(
        "%s: mass %.4f vs %.4f kg; com %s vs %s cm; inertia diff %s g m^2",
        name,
        m,
        tm,
        np.round(com * 100, 2),
        np.round(tcom * 100, 2),
        np.round((J - tJ) * 1e3, 4).tolist(),
    )
    assert abs(m - tm) <= CONFIGURATION_MASS_REL * tm
    assert np.all(np.abs(np.diag(J - tJ)) <= CONFIGURATION_INERTIA_ABS)
    assert np.all(np.abs(J - tJ) <= CONFIGURATION_INERTIA_ABS)


def test_thesis_plate_tables_are_a_90_degree_rotation_of_each_other(models_dir):
    """Tables 2.5 and 2.6's calculated changes (as stored) differ by a 90 deg turn about z, and so do ours."""
    c56, c146 = _load(models_dir, "washer_plate_56deg"), _load(models_dir, "washer_plate_146deg")
    Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    t56, t146 = c56.thesis_change(), c146.thesis_change()
    assert t56 is not None and t146 is not None
    np.testing.assert_allclose(Rz @ t56[2] @ Rz.T, t146[2], atol=EXACT_ABS)
    np.testing.assert_allclose(Rz @ t56[1], t146[1], atol=EXACT_ABS)
    _, com56, J56 = c56.computed_change()
    _, com146, J146 = c146.computed_change()
    # The TOML files store the swapped coordinates, so the parts agree to rounding.
    np.testing.assert_allclose(Rz @ J56 @ Rz.T, J146, atol=EXACT_ABS)
    np.testing.assert_allclose(Rz @ com56, com146, atol=EXACT_ABS)


def test_thesis_jr3_calculated_values_fit_no_body(models_dir):
    """Table 2.7's calculated com and inertia cannot both belong to the added 0.4 kg (see washer_jr3.toml)."""
    c = _load(models_dir, "washer_jr3")
    thesis = c.thesis_change()
    assert thesis is not None
    m, com_thesis_conv, J = thesis
    com_added = com_thesis_conv * (c.base.mass + m) / m  # undo the thesis's convention
    with pytest.raises(ValueError, match="positive definite"):
        FlotorParams.create(m, com_added, J)
    # The JR3 part that reproduces the inertia has an implausible density (documented in the TOML).
    jr3 = next(p for p in c.parts if p.name == "JR3 sensor")
    assert jr3.effective_density > 19_300  # denser than tungsten


def test_configuration_file_errors_name_file_table_and_field(tmp_path, models_dir):
    src = (models_dir / "configurations" / "washer.toml").read_text()
    base = (models_dir / "flotor.toml").read_text()
    (tmp_path / "flotor.toml").write_text(base)
    sub = tmp_path / "configurations"
    sub.mkdir()

    def write(text: str) -> Path:
        p = sub / "bad.toml"
        p.write_text(text)
        return p

    cases = [
        (src.replace('shape = "annulus"', 'shape = "sphere"'), r"\[part 1\] shape: expected one of"),
        (src.replace("inner_radius_cm = 0.6463", "inner_radius_cm = 3.0"), "inner_radius must be <"),
        (src.replace('material = "aluminium"', 'material = "wood"'), r"\[part 1\] material"),
        (src.replace('material = "aluminium"', "mass_kg = 0.1\ndensity_kg_m3 = 2700"), "exactly one of"),
        (src.replace("thickness_cm = 1.4939\n", ""), r"\[part 1\] is missing thickness_cm"),
        (src.replace('calculated = "change"', 'calculated = "maybe"'), r"\[thesis\] calculated"),
        (src.replace("[0.000, 0.124, 0.000]", "[0.001, 0.124, 0.000]"), "symmetric"),
        (src.replace('base = "../flotor.toml"', 'base = "../nothere.toml"'), "nothere.toml: file not found"),
        (src.replace("position_cm = [0.0, 0.0, 3.5386]", "position_cm = [0.0, 3.5386]"), "position_cm"),
    ]
    for text, pattern in cases:
        path = write(text)
        with pytest.raises(ModelFileError, match=pattern):
            cb.load_configuration(path)
