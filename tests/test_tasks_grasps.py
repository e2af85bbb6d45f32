"""Where the tool goes to grasp a block and to set it down upright (rx200_opt.tasks.grasps)."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rx200_opt import ik
from rx200_opt.scene import LARGE_BLOCK
from rx200_opt.sim import GripperGeometry
from rx200_opt.tasks.grasps import (
    APPROACH_CLEARANCES,
    FINGER_CLEARANCE,
    MAX_FINGER_TILT,
    SQUARE_TOLERANCE,
    backed_off,
    grasp_targets,
    lowest_pad_point,
    pad_corners,
    place_targets,
    square_roll,
    upright_orientations,
)


@pytest.fixture(scope="module")
def gripper(robot):
    return GripperGeometry.from_robot(robot)


def test_the_pads_box_spans_the_opening_across_the_fingers(gripper):
    """The 8 pad corners span the pads along the approach and exactly the opening across the fingers."""
    P = pad_corners(gripper)
    assert P.shape == (8, 3)
    np.testing.assert_allclose(P.min(axis=0), (gripper.pad_x[0], -gripper.opening / 2, -gripper.pad_half_z))
    np.testing.assert_allclose(P.max(axis=0), (gripper.pad_x[1], gripper.opening / 2, gripper.pad_half_z))


def test_the_lowest_pad_point_moves_with_the_tool_and_not_with_its_yaw_when_straight_down(gripper):
    """Raising the tool raises the lowest pad point as much; turning a vertical tool about z does not move it."""
    T = ik.pose(0.0, 0.25, 0.10, math.pi / 2)
    low = lowest_pad_point(T, gripper)
    assert low == pytest.approx(0.10 - gripper.pad_x[1])
    up = T.copy()
    up[2, 3] += 0.03
    assert lowest_pad_point(up, gripper) == pytest.approx(low + 0.03)
    for roll in np.linspace(-math.pi, math.pi, 7):
        assert lowest_pad_point(ik.pose(0.0, 0.25, 0.10, math.pi / 2, roll), gripper) == pytest.approx(low)


@pytest.mark.parametrize("seed", range(4))
def test_every_upright_orientation_sets_the_block_on_a_face(seed):
    """For any hold of the block, each (pitch, roll) returned turns one of its axes vertical; pitches in [0, pi/2]."""
    R_tb = Rotation.random(random_state=seed).as_matrix()
    pairs = upright_orientations(R_tb)
    assert pairs and [p for p, _ in pairs] == sorted((p for p, _ in pairs), reverse=True)
    for pitch, roll in pairs:
        assert -1e-9 <= pitch <= math.pi / 2 + 1e-9
        R_world_block = ik.pose(0.0, 0.25, 0.05, pitch, roll)[:3, :3] @ R_tb
        assert np.abs(R_world_block[2, :]).max() == pytest.approx(1.0, abs=1e-9)


def test_a_block_held_square_can_go_down_top_down_four_ways():
    """A block held face-aligned from above has the four top-down rolls among its upright orientations."""
    R_tb = ik.pose(0.0, 0.25, 0.05, math.pi / 2)[:3, :3].T  # the block square to the world, tool straight down
    top = [r for p, r in upright_orientations(R_tb) if abs(p - math.pi / 2) < 1e-6]
    assert sorted(np.round(np.mod(top, 2 * math.pi), 6)) == pytest.approx([0, math.pi / 2, math.pi, 3 * math.pi / 2])


def test_grasp_targets_reach_their_pose_with_the_pose_above_straight_over_it(robot, gripper):
    """Each target's q reaches its T; its pose above is T raised by one of the approach clearances; top-down first."""
    targets = grasp_targets(robot, gripper, (0.10, 0.22, LARGE_BLOCK / 2), 0.3, LARGE_BLOCK)
    assert targets and targets[0].manner == "top-down"
    manners = [t.manner for t in targets]
    assert manners == sorted(manners, key=lambda m: m != "top-down")
    for t in targets:
        np.testing.assert_allclose(robot.fk(t.q), t.T, atol=1e-9)
        np.testing.assert_allclose(robot.fk(t.q_above), t.T_above, atol=1e-9)
        rise = t.T_above[:3, 3] - t.T[:3, 3]
        assert (
            rise[:2] == pytest.approx([0, 0], abs=1e-12) and min(abs(rise[2] - c) for c in APPROACH_CLEARANCES) < 1e-12
        )
        assert lowest_pad_point(t.T, gripper) >= -1e-9  # never into the board


def test_no_grasp_target_for_a_block_out_of_reach(robot, gripper):
    """A block 0.6 m out has no grasp target (an empty list, not an error)."""
    assert grasp_targets(robot, gripper, (0.0, 0.60, LARGE_BLOCK / 2), 0.0, LARGE_BLOCK) == []


def test_place_targets_put_the_block_centre_where_asked_above_the_floor(robot, gripper):
    """Every place target puts the held block's centre at the wanted point, the pads clear of the floor."""
    T_grasp = grasp_targets(robot, gripper, (0.10, 0.22, LARGE_BLOCK / 2), 0.0, LARGE_BLOCK)[0].T
    T_tb = np.linalg.inv(T_grasp) @ np.array(
        [[1, 0, 0, 0.10], [0, 1, 0, 0.22], [0, 0, 1, LARGE_BLOCK / 2], [0, 0, 0, 1]]
    )
    centre = np.array([-0.15, 0.20, LARGE_BLOCK / 2])
    targets = place_targets(robot, T_tb, centre, yaw=0.2, gripper=gripper, floor=0.0)
    assert targets and targets[0].manner == "top-down"
    for t in targets:
        np.testing.assert_allclose((t.T @ T_tb)[:3, 3], centre, atol=1e-9)
        assert lowest_pad_point(t.T, gripper) >= FINGER_CLEARANCE / 2 - 1e-12


def test_backing_off_moves_the_tool_back_along_its_approach(robot, gripper):
    """backed_off's configuration puts the tool the distance back along its own x axis, same orientation."""
    t = grasp_targets(robot, gripper, (0.0, 0.25, LARGE_BLOCK / 2), 0.0, LARGE_BLOCK)[0]
    T = robot.fk(backed_off(robot, t, 0.03))
    np.testing.assert_allclose(T[:3, :3], t.T[:3, :3], atol=1e-9)
    np.testing.assert_allclose(T[:3, 3], t.T[:3, 3] - 0.03 * t.T[:3, 0], atol=1e-9)


@pytest.mark.parametrize("yaw", [0.0, 0.3, -0.6, 0.78])
def test_side_grasps_close_the_fingers_square_on_the_cube_whatever_its_yaw(robot, gripper, yaw):
    """Every secondary-manner grasp's finger axis is square to the cube's faces and close to horizontal.

    Fingers closed at another angle meet the cube's edges and stall at up to its diagonal.
    """
    targets = [t for t in grasp_targets(robot, gripper, (0.05, 0.33, LARGE_BLOCK / 2), yaw, LARGE_BLOCK)
               if t.manner == "secondary"]  # fmt: skip
    assert targets
    for t in targets:
        f = t.T[:3, 1]  # the finger axis
        off = (math.atan2(f[1], f[0]) - yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4
        tilt = math.asin(abs(f[2]))
        assert tilt <= MAX_FINGER_TILT + 1e-9
        assert abs(off) < 1e-6 or (abs(off) <= SQUARE_TOLERANCE + 1e-9 and tilt < 1e-9)


def test_square_roll_refuses_a_roll_that_would_tilt_the_fingers():
    """A low side grasp of a cube far from square to the heading has no roll; near square it keeps roll 0."""
    assert square_roll(math.radians(85.0), 0.0, 0.3) is not None
    assert square_roll(math.radians(10.0), 0.0, 0.5) is None
    assert square_roll(math.radians(10.0), 0.0, math.radians(3.0)) == 0.0
