"""The URDF rewrite that lets Pinocchio and MuJoCo read the same example-robot-data robot."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from robots.urdf_import import example_robot_data_urdf, prepare_urdf, valid_inertia
from workbench.errors import ModelError

moments = st.floats(min_value=-1e-3, max_value=1.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.tuples(moments, moments, moments), st.integers(min_value=0, max_value=2**32 - 1))
def test_valid_inertia_is_accepted_by_mujoco_rules(values: tuple, seed: int) -> None:
    rotation = Rotation.random(random_state=seed).as_matrix()
    inertia = rotation @ np.diag(values) @ rotation.T
    fixed = valid_inertia(inertia)
    principal = np.linalg.eigvalsh(fixed)
    assert np.all(principal >= 1e-9 * (1 - 1e-6))
    assert principal[0] + principal[1] >= principal[2] * (1 - 1e-9)
    np.testing.assert_allclose(fixed, fixed.T, atol=1e-15)
    if valid_inertia(fixed) is not fixed:
        np.testing.assert_allclose(valid_inertia(fixed), fixed, atol=1e-12)


def test_valid_inertia_leaves_a_valid_one_alone() -> None:
    inertia = np.diag([1.0, 2.0, 2.5])
    assert valid_inertia(inertia) is inertia


def test_anymal_rewrite_repairs_the_base_inertia_that_mujoco_rejects() -> None:
    path, dirs, _ = example_robot_data_urdf("anymal")
    with pytest.raises(ValueError, match="inertia must have positive eigenvalues"):
        mujoco.MjSpec.from_file(str(path)).compile()
    text, notes = prepare_urdf(path, dirs)
    assert any("inertia of link 'base'" in note for note in notes)
    assert any("visual meshes in formats MuJoCo cannot read were dropped" in n for n in notes)
    model = mujoco.MjSpec.from_string(text).compile()
    assert model.body("LF_FOOT").id > 0  # fixed links kept (fusestatic off)


def test_missing_mesh_is_a_model_error(tmp_path: Path) -> None:
    urdf = tmp_path / "r.urdf"
    urdf.write_text(
        '<robot name="r"><link name="a"><visual><geometry>'
        '<mesh filename="package://nowhere/a.stl"/></geometry></visual></link></robot>'
    )
    with pytest.raises(ModelError, match="mesh 'package://nowhere/a.stl' not found"):
        prepare_urdf(urdf, [tmp_path])


def test_not_a_urdf_is_a_model_error(tmp_path: Path) -> None:
    path = tmp_path / "m.xml"
    path.write_text("<mujoco/>")
    with pytest.raises(ModelError, match=r"root element is <mujoco>, not <robot> \(.*m.xml\)"):
        prepare_urdf(path, [])
