"""The tallest tower the RX-200's kinematics allow for a block size, and where on the board.

The report stacked 15 large blocks in task 5 (section III). Here the question is put to the model:
for a tower at a place on the board, the n-th block can be set down if a place pose of
:func:`~rx200_opt.tasks.grasps.place_targets` (top-down, or from the side with the block turned a
quarter) and the pose :data:`~rx200_opt.tasks.grasps.APPROACH_CLEARANCE` above it are reachable, and
neither collides with the tower below while carrying the block. The tower's height at a place is
the first level that fails, minus one; :func:`tallest_tower` searches the places.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rx200_opt.errors import IKError, InputError, TaskError
from rx200_opt.robot import Robot
from rx200_opt.scene import LARGE_BLOCK, Block, Scene
from rx200_opt.tasks.grasps import grasp_targets, place_targets
from rx200_opt.world import GripperGeometry

#: Radii of the tower places searched [m], straight ahead of the robot (+y).
SEARCH_RADII = tuple(np.round(np.arange(0.10, 0.40 + 1e-9, 0.01), 3))

#: Headings of the tower places searched [rad] (the board frame's +y is pi/2).
SEARCH_HEADINGS = (math.pi / 2, math.pi / 4, 3 * math.pi / 4)

#: Levels beyond which the search stops (a bound, not a result) [blocks].
MAX_LEVELS = 40


@dataclass(frozen=True)
class Reach:
    """The tallest tower at the best place found.

    Attributes:
        blocks: Number of blocks of the tower.
        position: Centre of the tower on the board (x, y) [m].
        height: Height of its top [m].
        size: Block side [m].
        manners: Manner of each level's placement, bottom first (``"top-down"`` or ``"secondary"``).
        by_radius: Tower height [blocks] at each searched radius along the best heading.
    """

    blocks: int
    position: tuple[float, float]
    height: float
    size: float
    manners: tuple[str, ...]
    by_radius: tuple[tuple[float, int], ...]


def held_top_down(robot: Robot, size: float) -> np.ndarray:
    """Pose (4, 4) of a block in the tool frame after a top-down pick from the board.

    The grasp of :func:`~rx200_opt.tasks.grasps.grasp_targets`: centred between the fingers, the
    grasp point at the block's centre or higher (a small block is held a little below its centre so
    that the fingertips clear the board).

    Raises:
        TaskError: No top-down grasp of such a block is reachable at the probe place.
    """
    probe = (0.0, 0.25, size / 2)
    targets = [
        t for t in grasp_targets(robot, GripperGeometry.from_robot(robot), probe, 0.0, size) if t.manner == "top-down"
    ]
    if not targets:
        raise TaskError(f"no top-down grasp of a {size} m block at {probe} m to measure the held pose")
    T_block = np.eye(4)
    T_block[:3, 3] = probe
    return np.linalg.inv(targets[0].T) @ T_block


def tower_height_at(
    robot: Robot, xy: npt.ArrayLike, size: float = LARGE_BLOCK, checker_margin: float = 0.005
) -> tuple[int, tuple[str, ...]]:
    """How many blocks can be stacked at ``xy`` [m], and each level's placement manner.

    Args:
        robot: The robot model.
        xy: Tower centre on the board (2,) [m].
        size: Block side [m].
        checker_margin: Safety margin of the collision checks [m].
    """
    from rx200_opt.collision import CollisionChecker

    x, y = (float(v) for v in xy)
    scene = Scene()
    checker = CollisionChecker(robot, scene, margin=checker_margin)
    T_tb = held_top_down(robot, size)
    gripper = GripperGeometry.from_robot(robot)
    scene.add_block(Block("held", (0.0, 0.3, size / 2), size=size))
    scene.attach("held", T_tb)
    manners: list[str] = []
    q_ref = np.zeros(robot.nq)
    for level in range(MAX_LEVELS):
        centre = (x, y, (level + 0.5) * size)
        placed = False
        targets = place_targets(robot, T_tb, centre, yaw=0.0, q0=q_ref, gripper=gripper, floor=level * size)
        for t in targets:
            if not checker.is_free(t.q_above):
                continue
            below = (f"tower_{level - 1}",) if level else ()
            with checker.excluding("held", *below):
                if not checker.is_free(t.q):
                    continue
            manners.append(t.manner)
            placed = True
            break
        if not placed:
            break
        scene.add_block(Block(f"tower_{level}", centre, size=size))
    return len(manners), tuple(manners)


def tallest_tower(robot: Robot | None = None, size: float = LARGE_BLOCK) -> Reach:
    """The tallest tower of blocks of side ``size`` [m] the arm can build, and where.

    Searches :data:`SEARCH_RADII` along :data:`SEARCH_HEADINGS` and returns the middle of the longest
    run of radii that reach the greatest height (room on both sides for placement errors). The
    result is cached per robot model and size.

    Raises:
        InputError: A size that is not in (0, 0.2] m.
    """
    try:
        size = float(size)
    except (TypeError, ValueError) as exc:
        raise InputError(f"size must be a block side in metres, got {size!r}") from exc
    if not (math.isfinite(size) and 0.0 < size <= 0.2):
        raise InputError(f"size must be in (0, 0.2] m, got {size}")
    robot = Robot() if robot is None else robot
    key = (robot.urdf_text, size)
    if key not in _CACHE:
        _CACHE[key] = _search(robot, size)
    return _CACHE[key]


_CACHE: dict[tuple[str, float], Reach] = {}


def _search(robot: Robot, size: float) -> Reach:
    """The search of :func:`tallest_tower`: every heading and radius, the middle of the best run."""
    profiles = []
    for heading in SEARCH_HEADINGS:
        profile = []
        for r in SEARCH_RADII:
            xy = (r * math.cos(heading), r * math.sin(heading))
            try:
                n, manners = tower_height_at(robot, xy, size)
            except IKError:
                n, manners = 0, ()
            profile.append((float(r), n, manners))
        profiles.append((heading, profile))
    n_best = max(n for _, prof in profiles for _, n, _ in prof)
    # the heading with the longest run of radii at the best height; the middle of that run, so the
    # tower has room on both sides for the detector's errors
    runs = []
    for heading, prof in profiles:
        k = 0
        while k < len(prof):
            if prof[k][1] == n_best:
                j = k
                while j + 1 < len(prof) and prof[j + 1][1] == n_best:
                    j += 1
                runs.append((j - k, heading, prof, (k + j) // 2))
                k = j + 1
            else:
                k += 1
    _, heading, prof, mid = max(runs, key=lambda item: item[0])
    r, n, manners = prof[mid]
    xy = (r * math.cos(heading), r * math.sin(heading))
    return Reach(n, (float(xy[0]), float(xy[1])), n * size, size, manners, tuple((rr, nn) for rr, nn, _ in prof))
