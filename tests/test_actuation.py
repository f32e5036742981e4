"""Coil actuation map: invertibility, round trips, single-coil wrenches and layout validation."""

from pathlib import Path

import numpy as np
import pytest

from workbench.core.model_files import ModelFileError
from workbench.core.tolerances import ACTUATION_CONDITION_MAX, EXACT_ABS, EXACT_REL
from workbench.model import actuation as act


@pytest.fixture
def model(models_dir: Path) -> act.ActuationModel:
    return act.load_actuation(models_dir / "actuation.toml")


def test_layout_is_invertible_and_well_conditioned(model):
    assert model.matrix.shape == (6, 6)
    assert np.linalg.matrix_rank(model.matrix) == 6
    assert 1.0 <= model.condition_number < ACTUATION_CONDITION_MAX
    np.testing.assert_allclose(model.matrix @ model.inverse, np.eye(6), atol=1e-12)


def test_round_trip_numpy_and_casadi(model, rng):
    for _ in range(10):
        w = rng.standard_normal(6) * np.array([5, 5, 5, 0.3, 0.3, 0.3])
        i = model.currents(w)
        np.testing.assert_allclose(model.wrench(i), w, rtol=EXACT_REL, atol=1e-12)
        i_ca = np.array(model.currents_from_wrench(wrench=w)["currents"]).ravel()
        np.testing.assert_allclose(i_ca, i, rtol=1e-10, atol=1e-12)
        w_ca = np.array(model.wrench_from_currents(currents=i)["wrench"]).ravel()
        np.testing.assert_allclose(w_ca, w, rtol=1e-10, atol=1e-12)
    assert model.currents_from_wrench.name_in() == ["wrench"]
    assert model.currents_from_wrench.name_out() == ["currents"]


def test_single_coil_wrench_is_r_cross_n_k(model):
    """Column j of B from the component formula of the moment of a force (not np.cross)."""
    for j, coil in enumerate(model.coils):
        i = np.zeros(6)
        i[j] = 1.5
        w = model.wrench(i)
        (rx, ry, rz), (fx, fy, fz) = coil.position, coil.force_constant * 1.5 * coil.normal
        tau = np.array([ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx])
        np.testing.assert_allclose(w[:3], [fx, fy, fz], rtol=EXACT_REL, atol=EXACT_ABS)
        np.testing.assert_allclose(w[3:], tau, rtol=EXACT_REL, atol=EXACT_ABS)


def test_file_layout_is_the_documented_one(model):
    """Three horizontal coils push along z and three vertical coils tangentially, all at 6.5 cm, 2 N/A."""
    for coil in model.coils[:3]:
        np.testing.assert_allclose(coil.normal, [0, 0, 1], atol=EXACT_ABS)
    for coil in model.coils[3:]:
        assert abs(coil.normal[2]) <= EXACT_ABS
        assert abs(coil.normal @ coil.position) <= 1e-8  # tangential: normal orthogonal to the radius
    for coil in model.coils:
        assert np.hypot(*coil.position[:2]) == pytest.approx(0.065, rel=1e-6)
        assert coil.force_constant == 2.0
        assert coil.current_limit == 3.0
    # Hovering the Table 2.2 flotor takes equal currents in the horizontal coils only.
    i = model.currents([0, 0, 0.604 * 9.81, 0, 0, 0])
    np.testing.assert_allclose(i[:3], 0.604 * 9.81 / 6.0, rtol=1e-9)
    np.testing.assert_allclose(i[3:], 0.0, atol=1e-12)


def test_saturation_check(model):
    lim = model.current_limits
    inside = model.wrench(0.9 * lim * np.array([1, -1, 1, -1, 1, -1]))
    outside = model.wrench(np.array([0, 0, 0, 0, 1.1 * lim[4], 0]))
    assert not model.saturates(inside)
    assert model.saturates(outside)


def _coils(model, replace=None):
    coils = list(model.coils)
    for j, c in (replace or {}).items():
        coils[j] = c
    return coils


def test_singular_layout_is_rejected_naming_the_coils(model):
    c = model.coils
    # Turn C6 into a copy of C4's direction and position: C4 and C6 then cancel.
    dup = act.Coil.create("C6", c[3].position, c[3].normal, 2.0, 3.0)
    with pytest.raises(ValueError, match=r"singular.*coils C4, C6 "):
        act.ActuationModel.create(_coils(model, {5: dup}))
    # All normals vertical: no horizontal force at all.
    vertical = [act.Coil.create(k.name, k.position, [0, 0, 1], 2.0, 3.0) for k in c]
    with pytest.raises(ValueError, match="singular"):
        act.ActuationModel.create(vertical)


def test_bad_coil_input_is_rejected():
    with pytest.raises(ValueError, match="unit vector"):
        act.Coil.create("C1", [0, 0, 0], [0, 0, 2], 2.0, 3.0)
    with pytest.raises(ValueError, match="force_constant"):
        act.Coil.create("C1", [0, 0, 0], [0, 0, 1], 0.0, 3.0)
    with pytest.raises(ValueError, match="current_limit"):
        act.Coil.create("C1", [0, 0, 0], [0, 0, 1], 2.0, -1.0)
    with pytest.raises(ValueError, match="expected 6 coils"):
        act.ActuationModel.create([act.Coil.create("C1", [0, 0, 0], [0, 0, 1], 2.0, 3.0)])


def test_file_errors_name_file_table_and_field(tmp_path, models_dir):
    src = (models_dir / "actuation.toml").read_text()
    cases = [
        (src.replace("normal = [1.0, 0.0, 0.0]", "normal = [0.0, 0.0, 1.0]"), "singular"),
        (src.replace("normal = [1.0, 0.0, 0.0]", "normal = [1.0, 0.0]"), r"\[coil 6\] normal"),
        (src.replace("normal = [1.0, 0.0, 0.0]", "normal = [1.0, 1.0, 0.0]"), r"\[coil 6\] C6: normal"),
        (src.replace("force_constant_N_per_A = 2.0", "force_constant_N_per_A = -2.0"), "force_constant"),
        (src.replace('name = "C3"', 'name = "C3"\ncolour = "red"'), r"\[coil 3\] has unknown key"),
        (src.replace('name = "C2"', 'name = "C1"'), "unique"),
    ]
    for j, (text, pattern) in enumerate(cases):
        p = tmp_path / f"bad{j}.toml"
        p.write_text(text)
        with pytest.raises(ModelFileError, match=pattern):
            act.load_actuation(p)
