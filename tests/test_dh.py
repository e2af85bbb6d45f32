"""The report's DH table (Table I) against the URDF model: Pinocchio, yourdfpy and the derived DH table."""

import io
import math

import numpy as np
import pytest
import yourdfpy

from rx200_opt import dh, ik
from rx200_opt.errors import InputError


@pytest.fixture(scope="module")
def configs(robot):
    return robot.random_configurations(1000, rng=np.random.default_rng(2024))


@pytest.fixture(scope="module")
def urdf_fk(robot, configs):
    """yourdfpy FK of ee_grasp for every configuration (an independent URDF parser)."""
    model = yourdfpy.URDF.load(io.BytesIO(robot.urdf_text.encode()), build_scene_graph=True, load_meshes=False)
    out = []
    for q in configs:
        model.update_cfg(dict(zip(robot.joint_names, q, strict=True)))
        out.append(model.get_transform("ee_grasp", "world"))
    return np.array(out)


def test_urdf_table_equals_pinocchio_and_yourdfpy(robot, configs, urdf_fk):
    """The derived DH table's FK equals Pinocchio's and yourdfpy's to 1e-9 m (and 1e-9 rad) on 1000 configurations."""
    table = dh.urdf_table(robot)
    T_dh = table.fk(configs)
    T_pin = robot.fk(configs)
    assert np.abs(T_dh[:, :3, 3] - T_pin[:, :3, 3]).max() < 1e-9
    assert np.abs(T_dh[:, :3, :3] - T_pin[:, :3, :3]).max() < 1e-9
    assert np.abs(urdf_fk[:, :3, 3] - T_pin[:, :3, 3]).max() < 1e-9
    assert np.abs(urdf_fk[:, :3, :3] - T_pin[:, :3, :3]).max() < 1e-9


def test_report_table_differs_only_by_d1_and_the_signs(robot, configs):
    """With the sign map, the literal Table I gives the URDF's tool pose 0.66 mm lower, same orientation."""
    report = dh.report_table()
    T_rep = report.fk(dh.report_theta(configs))
    T_pin = robot.fk(configs)
    shift = ik.parameters(robot).shoulder_height - dh.REPORT_TABLE_MM[0][2] * 1e-3
    assert shift == pytest.approx(0.00066, abs=1e-12)
    np.testing.assert_allclose(
        T_rep[:, :3, 3] - T_pin[:, :3, 3], np.tile((0.0, 0.0, -shift), (len(configs), 1)), atol=1e-9
    )
    assert np.abs(T_rep[:, :3, :3] - T_pin[:, :3, :3]).max() < 1e-9
    # without the sign map the literal table is wrong wherever elbow or wrist_angle is non-zero
    T_raw = report.fk(configs)
    assert np.abs(T_raw[:, :3, 3] - T_pin[:, :3, 3]).max() > 0.05
    # and the tool transform assumed for the report's frame 6 is the one derived from the model
    np.testing.assert_allclose(report.tool, dh.urdf_table(robot).tool, atol=1e-12)


def test_every_frame_of_the_report_chain_is_lowered_by_the_d1_difference(robot):
    """Intermediate frames: the report's frame 4 origin (wrist) is the URDF's wrist_link origin 0.66 mm lower."""
    report = dh.report_table()
    for q in robot.random_configurations(50, rng=9):
        wrist = report.fk(dh.report_theta(q), frame=4)[:3, 3]
        np.testing.assert_allclose(wrist, robot.fk(q, frame="wrist_link")[:3, 3] - (0, 0, 0.00066), atol=1e-9)
        elbow = dh.urdf_table(robot).fk(q, frame=3)[:3, 3]
        np.testing.assert_allclose(elbow, robot.fk(q, frame="elbow_link")[:3, 3], atol=1e-9)


def test_report_table_is_verbatim():
    """Table I as printed: a (0, 200, 50, 200, 0, 0) mm, d1 = 103.91 mm, d6 = 172 mm, alpha_3 = pi."""
    a = [row[0] for row in dh.REPORT_TABLE_MM]
    d = [row[2] for row in dh.REPORT_TABLE_MM]
    assert a == [0, 200, 50, 200, 0, 0] and d == [103.91, 0, 0, 0, 0, 172]
    assert dh.REPORT_TABLE_MM[2][1] == math.pi and dh.REPORT_TABLE_MM[2][4] is None
    assert "103.91" in dh.report_table().as_markdown()


def test_eq1_link_transform_is_a_rigid_motion():
    """Eq. 1 (with the standard -s_theta c_alpha entry) is a rotation with the DH translation."""
    rng = np.random.default_rng(1)
    for theta, d, a, alpha in rng.uniform(-3, 3, size=(50, 4)):
        T = dh.dh_transform(theta, d, a, alpha)
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
        assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
        np.testing.assert_allclose(T[:3, 3], (a * math.cos(theta), a * math.sin(theta), d), atol=1e-12)


def test_bad_input(robot):
    """Malformed joint values and frame numbers raise InputError."""
    table = dh.urdf_table(robot)
    with pytest.raises(InputError):
        table.fk(np.zeros(4))
    with pytest.raises(InputError):
        table.fk(np.zeros(5), frame=9)


def test_bad_scalars_and_units(robot):
    """Non-numeric DH parameters, fractional or negative frame numbers and unknown units raise InputError."""
    table = dh.report_table()
    with pytest.raises(InputError, match=r"theta must be a finite number \[rad\]"):
        dh.dh_transform("0", 0.0, 0.0, 0.0)
    with pytest.raises(InputError, match=r"d must be a finite number \[m\], got nan"):
        dh.dh_transform(0.0, math.nan, 0.0, 0.0)
    with pytest.raises(InputError, match="frame must be an integer >= 0"):
        table.fk(np.zeros(5), frame=-1)
    with pytest.raises(InputError, match="frame must be an integer >= 0"):
        table.fk(np.zeros(5), frame=2.5)
    with pytest.raises(InputError, match="unit must be 'mm' or 'm'"):
        table.as_markdown("cm")
    with pytest.raises(InputError, match="robot must be"):
        dh.urdf_table("rx200")
