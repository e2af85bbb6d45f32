"""The controller's belief: no truth in the controller, blocks named and found again, obstacles, the self-filter."""

import math

import numpy as np
import pytest

from rx200_opt.collision import CollisionChecker
from rx200_opt.errors import InputError, TruthAccessError
from rx200_opt.scene import LARGE_BLOCK, SMALL_BLOCK, Block, Scene
from rx200_opt.sim import KinematicWorld, MujocoWorld
from rx200_opt.sim.judge import Judge
from rx200_opt.tasks.belief import CameraBelief
from rx200_opt.tasks.depth_obstacles import unexplained_obstacles
from rx200_opt.tasks.eyes import Observation, Sighting
from rx200_opt.tasks.missions import check_perception, judge_goal, judged
from rx200_opt.tasks.motion import Mover
from rx200_opt.tasks.plans import TASK_PLANS
from rx200_opt.tasks.self_filter import CameraModel, SelfFilter
from rx200_opt.tasks.state_machine import TaskRun

CONTROLLER = ("rx200_opt.tasks.state_machine", "rx200_opt.tasks.primitives", "rx200_opt.planning.rrt",
              "rx200_opt.dynamics", "rx200_opt.tasks.belief")  # fmt: skip
TRUTH = ("block_pose('b')", "block_states()", "visible_blocks()", "data", "model", "held", "tool_pose()")


def _as_if_from(module: str, expr: str, world) -> object:
    """Evaluate ``expr`` on ``world`` in a frame whose module is ``module`` (what the accessors check)."""
    return eval(f"world.{expr}", {"__name__": module, "world": world})


def test_truth_accessors_refuse_the_controller(robot):
    """A world that is not the oracle refuses the state machine, the planner and the compensation its state."""
    scene = Scene([Block("b", (0.1, 0.25, LARGE_BLOCK / 2))])
    world = MujocoWorld(CollisionChecker(robot, scene), oracle=False)
    for module in CONTROLLER:
        for expr in TRUTH:
            with pytest.raises(TruthAccessError, match="never reads the simulator's state"):
                _as_if_from(module, expr, world)
    # the judge, the recorder and the tests may read it
    assert Judge(world).truth()["b"].position[2] == pytest.approx(LARGE_BLOCK / 2, abs=1e-3)
    assert _as_if_from("tests.anything", "block_pose('b')", world).shape == (4, 4)


class TruthEyes:
    """Synthetic eyes for the tests: nameless sightings of the judge's visible blocks, no depth."""

    kind = "test"

    def __init__(self, judge: Judge) -> None:
        self.judge, self.frames, self.wall_time = judge, 0, 0.0

    def look(self, q, carried=()) -> Observation:
        self.frames += 1
        out = []
        for b in self.judge.visible_blocks():
            yaw = math.atan2(b.T[1, 0], b.T[0, 0])
            out.append(
                Sighting(b.color, float(b.size), b.T[:3, 3].copy(), (yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4)
            )
        return Observation(out)


def test_a_task_on_the_belief_reads_no_truth(robot):
    """Task 1 in MuJoCo on a belief built from sightings alone succeeds, with no truth read and its own names."""
    scene = Scene([Block("red_L1", (0.12, 0.22, LARGE_BLOCK / 2), 0.3, LARGE_BLOCK, "red"),
                   Block("blue_S1", (-0.1, 0.25, SMALL_BLOCK / 2), -0.2, SMALL_BLOCK, "blue")])  # fmt: skip
    world = MujocoWorld(CollisionChecker(robot, scene), oracle=False)
    judge = Judge(world)
    p = world.params
    belief = CameraBelief(robot, world, TruthEyes(judge), scene.board, p.block_density, p.block_friction[0])
    run = TaskRun(1, 0, world, Mover(world, seed=0, belief=belief), 240.0, True)
    goal = TASK_PLANS[1](run, robot, 2)
    assert judge_goal(goal, judged(world, judge), judge).ok, run.failures
    assert not [f for f in run.failures if "simulator's state" in f.reason]
    names = {b["name"] for b in belief.believed_blocks()}
    assert names == {"red-38mm-1", "blue-25mm-1"}
    # the motions were timed with the believed blocks' masses (the compensation was given the same load)
    masses = {round(p.block_density * s**3, 6) for s in (LARGE_BLOCK, SMALL_BLOCK)}
    assert {round(m.payload, 6) for m in run.mover.motions} == {0.0} | masses


class ScriptedEyes:
    """Eyes that give the observations of a script, one per look."""

    frames, wall_time = 0, 0.0

    def __init__(self, script) -> None:
        self.script = list(script)

    def look(self, q, carried=()):
        self.frames += 1
        return self.script.pop(0)


class Seen(Observation):
    """An observation whose camera sees past every point (an empty board where nothing was sighted)."""

    def __init__(self, sightings, sees=True):
        super().__init__(sightings)
        self.sees = sees

    def sees_past(self, point, tol=0.01):
        return self.sees


def _red(x, y, yaw=0.1):
    return Sighting("red", LARGE_BLOCK, np.array([x, y, LARGE_BLOCK / 2]), yaw)


def test_blocks_keep_their_names_are_lost_and_found_again(robot):
    """A block moved a little keeps its name; one gone from where it was is lost, and found by its looks."""
    blue = Sighting("blue", SMALL_BLOCK, np.array([-0.1, 0.25, SMALL_BLOCK / 2]), 0.0)
    script = [Seen([_red(0.1, 0.2), blue]), Seen([_red(0.11, 0.205), blue]), Seen([_red(0.2, -0.1), blue]),
              Seen([blue], sees=None), Seen([blue])]  # fmt: skip
    world = KinematicWorld(CollisionChecker(robot, Scene()))
    belief = CameraBelief(robot, world, ScriptedEyes(script), None, 600.0, 0.5)
    first = belief.detect()
    assert set(first) == {"red-38mm-1", "blue-25mm-1"}
    belief.refresh()
    assert belief.detect()["red-38mm-1"].position[:2] == pytest.approx((0.11, 0.205))
    belief.refresh()  # knocked 0.33 m away: lost where it was, found again where it lies
    assert belief.detect()["red-38mm-1"].position[:2] == pytest.approx((0.2, -0.1))
    assert any("found red-38mm-1 again" in line for line in belief.log)
    belief.refresh()  # not sighted, but the camera cannot see there (the arm): still believed
    assert "red-38mm-1" in belief.detect()
    belief.refresh()  # not sighted where the camera sees the board: lost
    assert set(belief.detect()) == {"blue-25mm-1"}
    assert any("lost red-38mm-1" in line for line in belief.log)


def test_unexplained_depth_becomes_obstacles_that_cover_it():
    """Points of something no believed block explains are covered by cubes on the board; a believed block's are not."""
    rng = np.random.default_rng(0)
    box = rng.uniform((0.18, 0.17, 0.0), (0.22, 0.23, 0.03), (3000, 3))  # 40 x 60 x 30 mm, unexplained
    block = rng.uniform((-0.119, 0.181, 0.0), (-0.081, 0.219, 0.038), (3000, 3))  # the believed block
    board = rng.normal(0.0, 0.002, (3000, 3)) + np.array([0.0, 0.1, 0.0])
    cubes = unexplained_obstacles(np.vstack([box, block, board]), [(np.array([-0.1, 0.2, 0.019]), 0.0, 0.038)],
                                  ((-0.5, 0.5), (-0.25, 0.5)))  # fmt: skip
    assert cubes and all(c.position[0] > 0.1 for c in cubes)
    covered = np.zeros(len(box), dtype=bool)
    for c in cubes:
        d = box - c.position
        cs, sn = math.cos(c.yaw), math.sin(c.yaw)
        lx, ly = d[:, 0] * cs + d[:, 1] * sn, -d[:, 0] * sn + d[:, 1] * cs
        covered |= (np.abs(lx) <= c.size / 2) & (np.abs(ly) <= c.size / 2) & (np.abs(d[:, 2]) <= c.size / 2)
        assert c.position[2] == pytest.approx(c.size / 2, abs=1e-9) or c.position[2] > c.size / 2
    assert covered[box[:, 2] > 0.012].all()


def _overhead(shape=(720, 1280)) -> CameraModel:
    """A pinhole camera 1 m over (0, 0.1), looking straight down (OpenCV's axes: x right, y toward -y)."""
    K = np.array([[912.0, 0.0, 639.5], [0.0, 912.0, 359.5], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = -T[:3, :3] @ np.array([0.0, 0.1, 1.0])
    return CameraModel(K, T, shape)


def test_self_filter_masks_the_arm_and_its_block_not_the_board(robot):
    """The arm's links and the carried block project into the mask; the board away from the arm does not."""
    cam = _overhead()
    q = np.array([0.4, -0.3, 0.5, 0.9, 0.0])
    T_block = robot.fk(q)
    mask = SelfFilter(robot).mask(q, cam, [(LARGE_BLOCK, T_block)])
    names = ("shoulder_link", "upper_arm_link", "forearm_link", "gripper_link")
    points = [robot.fk(q, frame=n)[:3, 3] for n in names] + [T_block[:3, 3]]
    uv, _ = cam.project(np.array(points))
    assert all(mask[round(v), round(u)] for u, v in uv)
    uv, _ = cam.project(np.array([[-0.35, -0.15, 0.0], [0.35, 0.45, 0.0]]))
    assert not any(mask[round(v), round(u)] for u, v in uv)
    assert 0.01 < mask.mean() < 0.3


def test_perception_is_the_camera_in_mujoco_and_the_oracle_elsewhere():
    """The kinematic world has no camera; an unknown perception is refused with the names."""
    assert check_perception(None, "kinematic") == "oracle"
    assert check_perception("oracle", "mujoco") == "oracle"
    with pytest.raises(InputError, match="no camera"):
        check_perception("camera", "kinematic")
    with pytest.raises(InputError, match="camera, oracle"):
        check_perception("eyes", "mujoco")


def test_self_filter_covers_the_arm_the_camera_renders(robot):
    """In a rendered frame, the self-filter's mask (calibrated camera, measured joints) covers the arm's pixels."""
    from rx200_opt.perception import MujocoCamera, calibrate
    from rx200_opt.tasks.eyes import camera_model

    q = np.array([0.5, -0.2, 0.4, 0.8, 0.3])
    world = MujocoWorld(CollisionChecker(robot, Scene()), q=q, oracle=False)
    camera = MujocoCamera(world.model, world.data, seed=1)
    try:
        frame = camera.read()
        seg = camera.segmentation()
    finally:
        camera.close()
    cam = camera_model(frame, calibrate(frame))
    mask = SelfFilter(robot).mask(world.measured_q(), cam)
    m = world.model
    arm_px = np.isin(seg, [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0])  # no blocks: every body's the arm
    assert arm_px.sum() > 2000
    assert mask[arm_px].mean() > 0.99
    assert mask.mean() < 4 * arm_px.mean()  # a margin, not the whole image


def test_a_task_with_the_camera_succeeds_on_what_it_sees():
    """Task 1 in MuJoCo with the camera (the default): done from frames alone, its detections within 2 mm."""
    from rx200_opt.tasks.missions import run_task

    r = run_task(1, seed=5, blocks=2, world="mujoco")
    assert r.perception == "camera" and r.success, r.failures
    again = run_task(1, seed=5, blocks=2, world="mujoco")  # the camera's noise is seeded too
    assert again.final_blocks == r.final_blocks and again.believed_blocks == r.believed_blocks
    assert r.frames >= 5 and r.detection_error_max < 0.002
    assert {b["name"] for b in r.believed_blocks}.isdisjoint(b["name"] for b in r.final_blocks)
    d = r.to_dict()
    assert {"perception", "believed_blocks", "detection_error_mean", "frames", "perception_wall_time"} <= set(d)


def test_believed_blocks_rest_on_the_board_or_on_each_other(robot):
    """Heights a few mm off (depth noise, sag) are set to resting: on the board, or on the block under it."""
    low = Sighting("red", LARGE_BLOCK, np.array([0.1, 0.2, LARGE_BLOCK / 2 + 0.004]), 0.0)
    high = Sighting("blue", SMALL_BLOCK, np.array([0.102, 0.199, LARGE_BLOCK + SMALL_BLOCK / 2 - 0.006]), 0.0, 1)
    world = KinematicWorld(CollisionChecker(robot, Scene()))
    belief = CameraBelief(robot, world, ScriptedEyes([Seen([low, high])]), None, 600.0, 0.5)
    dets = belief.detect()
    assert dets["red-38mm-1"].position[2] == pytest.approx(LARGE_BLOCK / 2)
    assert dets["blue-25mm-1"].position[2] == pytest.approx(LARGE_BLOCK + SMALL_BLOCK / 2)


def test_a_misread_colour_is_the_same_block_and_the_most_seen_colour_wins(robot):
    """A sighting on a believed block in another colour is that block; its colour is the one seen most."""
    orange = Sighting("orange", LARGE_BLOCK, np.array([0.1, 0.2, LARGE_BLOCK / 2]), 0.0)
    misread = Sighting("yellow", LARGE_BLOCK, np.array([0.102, 0.201, LARGE_BLOCK / 2]), 0.0)
    script = [Seen([orange]), Seen([misread]), Seen([orange]), Seen([misread]), Seen([misread])]
    world = KinematicWorld(CollisionChecker(robot, Scene()))
    belief = CameraBelief(robot, world, ScriptedEyes(script), None, 600.0, 0.5)
    belief.detect()
    for _ in range(3):
        belief.refresh()
        assert set(belief.detect()) == {"orange-38mm-1"} and belief.detect()["orange-38mm-1"].color == "orange"
    belief.refresh()  # yellow three times, orange twice
    assert belief.detect()["orange-38mm-1"].color == "yellow"


def test_a_second_detection_of_a_believed_block_adds_no_block(robot):
    """Two sightings of one block (one colour misread) make one believed block: blocks do not interpenetrate."""
    orange = Sighting("orange", LARGE_BLOCK, np.array([0.13, -0.13, LARGE_BLOCK / 2]), 0.0)
    twin = Sighting("yellow", LARGE_BLOCK, np.array([0.1304, -0.1302, LARGE_BLOCK / 2]), 0.0)
    world = KinematicWorld(CollisionChecker(robot, Scene()))
    belief = CameraBelief(robot, world, ScriptedEyes([Seen([orange]), Seen([orange, twin])]), None, 600.0, 0.5)
    belief.detect()
    belief.refresh()
    assert set(belief.detect()) == {"orange-38mm-1"}
    assert any("second detection" in line for line in belief.log)


def _face(x, y, side=LARGE_BLOCK, top=LARGE_BLOCK):
    """A detection-like top face: a square of ``side`` [m] centred at (x, y), its top at ``top`` [m]."""
    from types import SimpleNamespace

    h = side / 2
    return SimpleNamespace(corners=np.array([[x - h, y - h], [x + h, y - h], [x + h, y + h], [x - h, y + h]]),
                           top=top, size=side, position=np.array([x, y, top - h]))  # fmt: skip


def test_a_face_beside_the_arms_mask_is_clipped_and_one_away_from_it_is_not():
    """A face within a few mm of the self-filter's mask may be cut by it; one 1 cm away, or without a mask, is whole."""
    from rx200_opt.tasks.eyes import CLIP_MARGIN, clipped

    cam = _overhead()
    mask = np.zeros(cam.shape, dtype=bool)
    # the mask covers the board from x = 0.05 m on (the camera's image x follows the world's x)
    uv, _ = cam.project(np.array([[0.05, 0.1, LARGE_BLOCK]]))
    mask[:, math.ceil(float(uv[0, 0])) :] = True
    edge = 0.05 - LARGE_BLOCK / 2
    assert clipped(_face(edge - CLIP_MARGIN / 2, 0.1), cam, mask)  # its side 2 mm from the mask
    assert not clipped(_face(edge - 0.01, 0.1), cam, mask)
    assert not clipped(_face(edge - CLIP_MARGIN / 2, 0.1), cam, np.zeros_like(mask))


def test_a_face_beside_something_higher_is_clipped_and_one_beside_the_board_is_not():
    """Something standing higher than a face right beside it in the image may hide part of it; the board does not."""
    from rx200_opt.tasks.eyes import clipped

    cam = _overhead()
    no_mask = np.zeros(cam.shape, dtype=bool)
    depth = np.ones(cam.shape, dtype=np.float32)  # the board, 1 m under the camera
    uv, _ = cam.project(np.array([[0.05, 0.1, SMALL_BLOCK], [0.07, 0.1, SMALL_BLOCK]]))
    depth[:, math.ceil(float(uv[0, 0])) : math.ceil(float(uv[1, 0]))] = 1.0 - 0.08  # a wall 80 mm high
    edge = 0.05 - SMALL_BLOCK / 2
    assert clipped(_face(edge - 0.002, 0.1, SMALL_BLOCK, SMALL_BLOCK), cam, no_mask, depth)
    assert not clipped(_face(edge - 0.02, 0.1, SMALL_BLOCK, SMALL_BLOCK), cam, no_mask, depth)
    assert not clipped(_face(edge - 0.002, 0.1, SMALL_BLOCK, SMALL_BLOCK), cam, no_mask, np.ones_like(depth))


def test_a_small_face_floating_beside_the_mask_is_part_of_a_larger_one_and_one_standing_on_something_is_not():
    """A small face 13 mm up (at a large top) beside the mask is a part; on the board or on a block it is a block."""
    from rx200_opt.tasks.eyes import part_of_larger

    cam = _overhead()
    mask = np.zeros(cam.shape, dtype=bool)
    uv, _ = cam.project(np.array([[0.05, 0.1, LARGE_BLOCK]]))
    mask[:, math.ceil(float(uv[0, 0])) :] = True
    depth = np.ones(cam.shape, dtype=np.float32)
    x = 0.05 - SMALL_BLOCK / 2 - 0.002
    floating = _face(x, 0.1, SMALL_BLOCK, LARGE_BLOCK)
    assert part_of_larger(floating, [floating], cam, mask, depth)
    assert not part_of_larger(floating, [floating], cam, np.zeros_like(mask), depth)
    on_board = _face(x, 0.1, SMALL_BLOCK, SMALL_BLOCK)
    assert not part_of_larger(on_board, [on_board], cam, mask, depth)
    below = _face(x, 0.1, LARGE_BLOCK, LARGE_BLOCK)
    on_block = _face(x, 0.1, SMALL_BLOCK, LARGE_BLOCK + SMALL_BLOCK)
    assert not part_of_larger(on_block, [on_block, below], cam, mask, depth)
    assert not part_of_larger(below, [on_block, below], cam, mask, depth)  # a large face is never a part
