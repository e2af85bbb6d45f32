"""The report's pick, align and place primitives (section II.D.1-2) in the simulated world.

* :func:`pick`: the desired manner (top-down) if the analytic IK reaches it, else the secondary
  manner (pitch tilted from pi/2 toward 0); a planned move to the pose straight above the block, a
  straight vertical descent (checked with the block left out), close, a straight lift.
* :func:`align`: the report's align step: release the block where it stands, rise, turn the gripper
  90 degrees, grasp again; the two closings centre the block along both horizontal axes.
* :func:`place`: a planned move to above the target, a guarded descent that stops at contact with
  what is below (the world's guard: in MuJoCo the report's rule, the elbow servo's effort rising by
  200 units of current above its value at the descent's start, the servos' goals pressing the block
  straight down past the expected contact (:func:`_press`); in the kinematic world a geometric
  contact query), release, a straight retreat.

The controller knows only what its belief says (:mod:`~rx200_opt.tasks.belief`): where it believes
the held block sits in the gripper (:attr:`Held.T_tool_block`) follows from the detection before the
pick and the fingers' centring, not from the simulation's truth; every grasp and release is told to
the belief. Each primitive returns what it did or raises a :class:`TaskError` naming
the step and the reason.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from rx200_opt import dynamics, ik
from rx200_opt.errors import CollisionError, IKError, RX200Error, TaskCollisionError, TaskError, task_error
from rx200_opt.sim.base import Grasp, PhysicalWorld, Settle, closed_block_pose
from rx200_opt.sim.detector import Detection
from rx200_opt.tasks.grasps import (
    APPROACH_CLEARANCE,
    ToolTarget,
    backed_off,
    grasp_targets,
    lowest_pad_point,
    place_targets,
)
from rx200_opt.tasks.motion import Motion, Mover

#: How far below the expected contact the guarded descent may go before it gives up [m].
GUARD_OVERTRAVEL = 0.02

#: A physical world's guarded press ends where its force would be this many times the one that trips
#: the guard (:func:`_press`); the guard fires on the way.
PRESS_MARGIN = 2.0

#: A grasp whose fingers stall at an opening this far from the detected block's size is refused [m]:
#: they closed on something else (another block, a block's corner).
WIDTH_TOLERANCE = 0.006

#: Height above the expected contact where the descent slows down to the guarded speed [m].
GUARD_START = 0.01

#: How far the tool backs out along the approach after setting a column down [m].
RETREAT_BACK = 0.06

#: Clearance between the fingertips and the block's top when the align step turns the gripper [m].
ALIGN_CLEARANCE = 0.01


@dataclass(frozen=True)
class Held:
    """A block in the gripper, as the controller believes it.

    Attributes:
        name: The block's name.
        size: Its side [m].
        color: Its colour.
        T_tool_block: Believed pose of the block in the tool frame (4, 4): the detection, moved by
            the fingers' centring.
        manner: How it was grasped (``"top-down"`` or ``"secondary"``).
        aligned: Whether the align step centred it along both axes.
        column: Blocks standing on it, lifted with it (task 5's small tower), bottom first.
    """

    name: str
    size: float
    color: str
    T_tool_block: np.ndarray
    manner: str
    aligned: bool = False
    column: tuple[str, ...] = ()


@dataclass(frozen=True)
class PickResult:
    """What :func:`pick` did.

    Attributes:
        held: The block now in the gripper.
        target: The grasp chosen (manner, pitch, poses, configurations).
        grasp: The world's grasp (how far the fingers slid and turned the block).
        motions: The motions played (approach, descend, lift).
    """

    held: Held
    target: ToolTarget
    grasp: Grasp
    motions: tuple[Motion, ...]


@dataclass(frozen=True)
class PlaceResult:
    """What :func:`place` did.

    Attributes:
        settle: Where the block came to rest (and whether it tipped).
        target: The place pose chosen.
        contact_height: Height of the tool when the guarded descent stopped [m].
        motions: The motions played (approach, guarded descent, retreat).
    """

    settle: Settle
    target: ToolTarget
    contact_height: float
    motions: tuple[Motion, ...]


def _pose(position: npt.ArrayLike, yaw: float) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:2, :2] = ((c, -s), (s, c))
    T[:3, 3] = position
    return T


def _step(step: str, exc: Exception) -> TaskError:
    """A TaskError naming ``step`` (once) and the reason; a contact stays a CollisionError (``task_error``)."""
    return task_error(step, exc)


def recover(mover: Mover, rise: float = 0.04) -> bool:
    """After a failure, lift the tool straight up until the planning checker finds the arm free.

    A collision stops the arm in contact or within the planner's margin, where no plan can start.
    The lift leaves every block out of the planning checks (the world still checks true contact).

    Returns:
        Whether the arm is free (with the margin) afterwards.
    """
    checker, world, belief = mover.checker, mover.world, mover.belief

    def free() -> bool:
        with checker.excluding(*belief.riders):
            return checker.is_free(world.q)

    if free():
        return True
    names = tuple(n for n in belief.scene.blocks if n not in belief.riders) + ((belief.held,) if belief.held else ())
    for _ in range(3):
        # blocks the fingers rest against (within the margin, or touching) are left out of the
        # playback's checks too: sliding up off a block is what a real gripper does
        touching = {n for pair in checker.contacts(world.q) for n in pair if n in belief.scene.blocks}
        T = mover.robot.fk(world.q)
        T[2, 3] += rise
        try:
            mover.line(T, "recover: lift", exclude=names, exclude_world=tuple(touching))
        except RX200Error:
            return False
        if free():
            return True
    return False


def _overtravel(T: np.ndarray, floor: float, gripper, margin: float) -> float:
    """How far below the place pose the guarded descent may go [m].

    :data:`GUARD_OVERTRAVEL`, or less: the finger pads must stay ``margin`` + 1 mm above the surface
    the block should land on (the fingers reach below a block's centre).
    """
    return float(max(0.0, min(GUARD_OVERTRAVEL, lowest_pad_point(T, gripper) - floor - margin - 0.001)))


def _press(mover: Mover, T_contact: np.ndarray, held: Held, label: str) -> Motion:
    """A physical world's guarded descent: down to the expected contact, then a press straight down.

    The tool goes down its straight line to ``T_contact`` (the expected contact) and stops there;
    beyond it the servos' goals move along :func:`rx200_opt.dynamics.press_offset` through the held
    block's believed centre, so that, once the support holds the arm, the servos' springs push the
    block straight down and nothing else, until the world's guard (the report's rule on the elbow's
    effort) fires. The goals end where the press would be :data:`PRESS_MARGIN` times the one the
    guard needs.

    A press whose goals go on down the tool's line instead (the joints' goals of a free tool
    moving down) pushes the block sideways and tips it about an edge while the elbow's effort builds
    up (the soft wrist servo turns the press into a moment): at the report's 200 units it needs
    about 10 N on the block, which moved it 1-3 mm in the fingers' grip, and where 10 N is more than
    the fingers' friction holds (2 x 5 N x friction 1) the fingers slid down off the block before the
    guard fired. Along the press offset the guard fires at 4-6 N.
    """
    # called only where mover.world.physical holds: a physical world has the servos' model
    world, robot = cast(PhysicalWorld, mover.world), mover.robot
    W = mover.line_waypoints(T_contact)
    q_c = W[-1]
    point = held.T_tool_block[:3, 3]
    k = world.model_stiffness
    unit = dynamics.press_offset(robot, q_c, 1.0, point=point, stiffness=k)
    elbow = list(robot.joint_names).index("elbow")
    per_newton = abs(float(unit[elbow] * k[elbow]))  # the elbow's torque per newton of press [N m/N]
    force = PRESS_MARGIN * world.guard_threshold / max(per_newton, 1e-3)
    q_end = np.clip(q_c + force * unit, robot.lower, robot.upper)
    return mover.guarded_path(np.vstack([W[1:], q_end]), label, world.contact_guard())


def _check_width(grasp: Grasp, size: float, world, step: str = "grasp", name: str | None = None) -> None:
    """Refuse a grasp whose fingers stalled far from the block's size (what the gripper servo can tell).

    In the kinematic world the width is the block's width across the fingers before they closed; in
    MuJoCo the opening where the fingers stalled. Either way the controller compares it with the
    detected size, not with the simulator's identity of the block.
    """
    if world.physical and abs(grasp.width - size) > WIDTH_TOLERANCE:
        world.release()
        raise TaskError(
            f"{step}: the fingers stalled at {grasp.width * 1e3:.1f} mm, not at the block's {size * 1e3:.0f} mm: "
            "they closed on something else"
        )
    if not world.physical and name is not None and grasp.block != name:
        raise TaskError(f"{step}: the fingers closed on {grasp.block!r}, not on {name!r}")


class NoGraspError(TaskError):
    """No reachable grasp of a block is free of collisions.

    Attributes:
        blockers: The other blocks of the planning scene the refused grasps ran into, most often first
            (a neighbour to move away before the block can be picked).
    """

    def __init__(self, message: str, blockers: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.blockers = blockers


#: Steps at which a grasp's straight descent (or advance) is checked before it is chosen [m].
DESCENT_STEP = 0.002

#: Clearance beyond the planning margin a checked line keeps from the blocks [m]: the timed line
#: runs between its waypoints in joint space, up to :data:`~rx200_opt.tasks.motion.LINE_TOLERANCE`
#: off the straight line, and is checked at every sample.
LINE_SLACK = 0.001


def grasp_choices(
    mover: Mover, block: Detection, carry_column: bool, pitch: float | None
) -> Iterator[tuple[ToolTarget, np.ndarray]]:
    """The grasps of ``block`` (the desired manner first) whose approach, line and grasp are free, lazily.

    Yields:
        A grasp target and the configuration the line to it starts from.

    Raises:
        NoGraspError: None is reachable, or every reachable one collides (naming what it collides with),
            raised when no grasp was yielded.
    """
    world, robot = mover.world, mover.robot
    targets = grasp_targets(robot, world.gripper, block.position, block.yaw, block.size, q0=world.q)
    if carry_column:
        targets = [t for t in targets if t.manner == "secondary"]
    if pitch is not None:
        targets = [t for t in targets if abs(t.pitch - pitch) < 1e-6]
    hits: Counter[str] = Counter()
    yielded = False
    for t in targets:
        q_pre = t.q_above
        if carry_column:
            # a column is approached along the gripper's own axis, not down along the column (whose
            # blocks stand off-centre by the placement errors)
            try:
                q_pre = backed_off(robot, t)
            except IKError:
                continue
        bad = line_contacts(mover, q_pre, t.T, t.q, block.name)
        if not bad:
            yielded = True
            yield t, q_pre
        hits.update(bad)
    if yielded:
        return
    why = "out of reach in both manners" if not targets else f"all {len(targets)} reachable grasps collide"
    blockers = tuple(n for n, _ in hits.most_common())
    raise NoGraspError(f"pick {block.name}: no grasp at {np.round(block.position, 4).tolist()} m ({why}"
                       + (f": with {', '.join(blockers)})" if blockers else ")"), blockers)  # fmt: skip


#: Grasps tried in turn when the line to one cannot be timed collision-free (the arm stays above it).
GRASP_TRIES = 3


def _reach_grasp(mover: Mover, block: Detection, carry_column: bool, pitch: float | None) -> ToolTarget:
    """Go to a free grasp of ``block`` and down (or along) the line to it; the next one when a line is refused.

    Raises:
        NoGraspError: No free grasp.
        TaskError: A move fails (the last tried grasp's reason).
    """
    world, step = mover.world, f"pick {block.name}"
    refused: TaskCollisionError | None = None
    for k, (chosen, q_start) in enumerate(grasp_choices(mover, block, carry_column, pitch)):
        if k == GRASP_TRIES:
            break
        mover.move_to(q_start, f"{step}: approach")
        try:
            mover.line(chosen.T, f"{step}: descend" if not carry_column else f"{step}: advance",
                       exclude=(block.name,), exclude_world=())  # fmt: skip
        except TaskCollisionError as exc:
            # refused by the planning checks before it was played: the arm is still above the grasp
            if not np.allclose(world.q, q_start):
                raise
            refused = exc
            continue
        return chosen
    assert refused is not None  # (grasp_choices raises when it yields nothing)
    raise refused


def line_contacts(mover: Mover, q_pre: np.ndarray, T_end: np.ndarray, q_end: np.ndarray, name: str) -> set[str]:
    """The blocks the arm meets at ``q_pre``, on the straight tool line to ``T_end`` and at ``q_end``.

    Block ``name`` (the one to grasp) counts only at ``q_pre``. The line is checked every
    :data:`DESCENT_STEP`, so that a grasp is refused before a descent that would be (the timed line
    is checked at every sample).
    """
    robot, checker, blocks = mover.robot, mover.checker, mover.belief.scene.blocks
    if not checker.is_free(q_pre):
        return {n for pair in checker.contacts(q_pre) for n in pair if n in blocks}
    T0, T1 = robot.fk(q_pre), T_end
    n = max(1, math.ceil(float(np.linalg.norm(T1[:3, 3] - T0[:3, 3])) / DESCENT_STEP))
    q = q_pre
    with checker.excluding(name):
        for k in range(1, n + 1):
            if k < n:
                T = T1.copy()
                T[:3, 3] = T0[:3, 3] + (k / n) * (T1[:3, 3] - T0[:3, 3])
                try:
                    q = min((x.q for x in ik.analytic(robot, T, q0=q)), key=lambda x: float(np.sum((x - q) ** 2)))
                except IKError:
                    return {name}  # (the line leaves the workspace: refused like a collision, named by the block)
            else:
                q = q_end
            near = _near_blocks(checker, q, blocks)
            if near:
                return near
    return set()


def _near_blocks(checker, q: np.ndarray, blocks) -> set[str]:
    """The blocks closer to the arm at ``q`` than the margin and :data:`LINE_SLACK` (the excluded left out)."""
    within = checker.margin + LINE_SLACK
    if checker.distance(q) >= within:
        return set()
    _, _, idx = checker.clearances(q, within)
    return {m for pair in checker.pair_names(idx) for m in pair if m in blocks and m not in checker.excluded}


def pick(
    mover: Mover, block: Detection, *, do_align: bool = False, carry_column: bool = False, pitch: float | None = None
) -> PickResult:
    """Pick a detected block with the report's grasp technique.

    Args:
        mover: The motion layer on the world.
        block: The block as detected (its name, size and noisy pose).
        do_align: Apply :func:`align` after closing (the report's align step).
        carry_column: Lift the blocks standing on it with it (the report's task 5 strategy: a small
            tower lifted by its bottom block). Only secondary-manner grasps are used: a top-down
            gripper would be inside the column.
        pitch: Use only grasps at this pitch [rad] (a column is set down at the pitch it was
            grasped at, so the plan fixes it).

    Returns:
        What was done, with the block held.

    Raises:
        TaskError: No reachable collision-free grasp, a move that cannot be planned or timed, a
            collision in the playback, or fingers that close on nothing / the wrong block. The
            message names the step.
    """
    world = mover.world
    if mover.belief.held is not None:
        raise TaskError(f"pick {block.name}: the gripper already holds {mover.belief.held!r}")
    start = len(mover.motions)
    step = f"pick {block.name}"
    try:
        chosen = _reach_grasp(mover, block, carry_column, pitch)
        grasp = world.grasp(carry_column=carry_column)
        _check_width(grasp, block.size, world, name=block.name)
        T_block, yaw = closed_block_pose(chosen.T, block.position, block.yaw)
        T_tb = np.linalg.inv(chosen.T) @ _pose(T_block, yaw)
        riders = mover.belief.grasped(block.name, T_tb, carry_column)
        held = Held(block.name, block.size, block.color, T_tb, chosen.manner, column=riders)
        if do_align:
            held = align(mover, held, chosen)
        mover.line(chosen.T_above, f"{step}: lift", exclude=(block.name,))
        if not recover(mover):  # the carried block may end within the margin of a neighbour
            raise TaskError(f"{step}: lift: the carried block stays within the margin of another block")
    except NoGraspError:
        raise
    except (RX200Error, CollisionError) as exc:
        raise _step(step, exc) from exc
    return PickResult(held, chosen, grasp, tuple(mover.motions[start:]))


def align(mover: Mover, held: Held, at: ToolTarget) -> Held:
    """The report's align step on a block just grasped at ``at`` (the gripper still closed on it).

    Release, rise until the fingertips clear the block's top by :data:`ALIGN_CLEARANCE`, turn the
    gripper 90 degrees about the approach, descend and close again: the first closing centred the
    block along one finger axis, the second along the other. Top-down grasps only (a tilted gripper
    turned 90 degrees would press on the block's top and bottom); a secondary-manner grasp is
    returned unchanged.

    When the wrist cannot turn (its range, or a neighbour beside the block at tight spacing), the
    gripper goes back down and closes again where it was: the block is held unaligned.

    Returns:
        The held block, believed centred on both axes (``aligned``), or on the finger axis only.

    Raises:
        TaskError: A step fails (a move, a collision).
    """
    if held.manner != "top-down":
        return held
    world, robot = mover.world, mover.robot
    step = f"align {held.name}"
    world.release()
    mover.belief.released(robot.fk(world.q))
    T_block = at.T @ held.T_tool_block  # where the controller believes it stands
    rise = T_block[2, 3] + held.size / 2 + ALIGN_CLEARANCE - lowest_pad_point(at.T, world.gripper)
    T_up = at.T.copy()
    T_up[2, 3] += rise
    mover.line(T_up, f"{step}: rise", exclude=(held.name,))
    q_up = world.q.copy()
    turned = None
    for dq in (math.pi / 2, -math.pi / 2):
        q = q_up.copy()
        q[4] += dq
        if not (robot.within_limits(q) and mover.checker.is_free(q)):
            continue
        # the turned grasp must be free too (a neighbour beside the block, at tight spacing)
        T_q = robot.fk(q)
        T_q[2, 3] -= rise
        try:
            q_low = min((x.q for x in ik.analytic(robot, T_q, q0=q)), key=lambda x: float(np.sum((x - q) ** 2)))
        except IKError:
            continue
        if not line_contacts(mover, q, T_q, q_low, held.name):
            turned = q
            break
    if turned is None:
        # no room to turn: close again where it was, unaligned (better than giving the block up)
        mover.line(at.T, f"{step}: back down (no room to turn)", exclude=(held.name,), exclude_world=())
        grasp = world.grasp()
        _check_width(grasp, held.size, world, step, name=held.name)
        mover.belief.grasped(held.name, held.T_tool_block, False)
        return held
    mover.joint_move(turned, f"{step}: turn", exclude=(held.name,))
    T_down = robot.fk(world.q)
    T_down[2, 3] -= rise
    mover.line(T_down, f"{step}: descend", exclude=(held.name,), exclude_world=())
    grasp = world.grasp()
    _check_width(grasp, held.size, world, step, name=held.name)
    p, yaw = closed_block_pose(T_down, T_block[:3, 3], math.atan2(T_block[1, 0], T_block[0, 0]))
    T_tb = np.linalg.inv(T_down) @ _pose(p, yaw)
    mover.belief.grasped(held.name, T_tb, False)
    return Held(held.name, held.size, held.color, T_tb, held.manner, aligned=True)


def _level(axis: np.ndarray) -> np.ndarray:
    # the approach direction on the board's plane: backing out along a tool axis the servos' sag has
    # tipped down would aim the fingers lower with every centimetre (a tower's top is near the reach's edge)
    flat = np.array([axis[0], axis[1], 0.0])
    n = float(np.linalg.norm(flat))
    return flat / n if n > 1e-6 else np.asarray(axis, dtype=float)


def _clearing_back(world, held: Held) -> float:
    # how far the tool must back out for the fingertips to clear the block's near face, with a margin [m]
    return world.gripper.pad_x[1] + held.size / 2 + 0.005


def _back_out_goal(mover: Mover, T: np.ndarray, shortest: float) -> np.ndarray:
    """The farthest reachable back-out goal from ``T``: :data:`RETREAT_BACK`, down to ``shortest`` [m].

    A tower's top near the arm's reach leaves no room behind the tool for the full distance; any
    distance that clears the fingertips will do.

    Raises:
        TaskError: Not even ``shortest`` is reachable on a straight line.
    """
    direction = _level(T[:3, 0])
    last: TaskError | None = None
    for d in np.linspace(max(RETREAT_BACK, shortest), shortest, 4):
        goal = T.copy()
        goal[:3, 3] -= direction * d
        try:
            mover.line_waypoints(goal)
        except TaskError as exc:
            last = exc
            continue
        return goal
    assert last is not None
    raise last


def place(
    mover: Mover,
    held: Held,
    position: npt.ArrayLike,
    *,
    yaw: float | None = None,
    support: tuple[str, ...] = (),
) -> PlaceResult:
    """Set the held block down with its centre at ``position`` (x, y and the expected height).

    The height is a rough reference, as in the report: the guarded descent goes down from the pose
    above until the world's contact query fires (or :data:`GUARD_OVERTRAVEL` below the expected
    height, which is a failure), then the gripper opens and the tool retreats straight up.

    Args:
        mover: The motion layer on the world.
        held: The block in the gripper, as the controller believes it.
        position: Wanted centre of the block (3,) [m].
        yaw: Wanted yaw of the block [rad] for a top-down placement; free when None.
        support: Names of the blocks it is set on (left out of the descent's planning checks).

    Returns:
        What was done; ``settle.tipped`` says whether the block fell.

    Raises:
        TaskError: No reachable place pose, a move, a collision, or no contact on the way down.
    """
    world = mover.world
    step = f"place {held.name}"
    if mover.belief.held != held.name:
        raise TaskError(f"{step}: the gripper holds {mover.belief.held!r}, not {held.name!r}")
    start = len(mover.motions)
    c = np.asarray(position, dtype=float)
    floor = c[2] - held.size / 2  # the surface the block is expected to land on
    chosen = _place_pose(mover, held, c, yaw, support, floor, step)
    riders = mover.belief.riders
    try:
        _approach_place(mover, chosen, riders, step)
        contact = _set_down(mover, chosen, held, support, c, floor, step)
        settle = world.release()
        mover.belief.released(mover.robot.fk(world.q))
        _retreat_from_place(mover, chosen, held, riders, step)
    except (RX200Error, CollisionError) as exc:
        raise _step(step, exc) from exc
    return PlaceResult(settle, chosen, contact, tuple(mover.motions[start:]))


def _place_pose(
    mover: Mover, held: Held, c: np.ndarray, yaw: float | None, support: tuple[str, ...], floor: float, step: str
) -> ToolTarget:
    """The first place pose for a block centre ``c`` [m] the arm reaches, with its descent and its way out.

    A carried column keeps the block's vertical axis vertical; the pose above must be free, and the
    pose itself free but for the held block, its support and the column.

    Raises:
        TaskError: No such pose (out of reach, or every reachable one collides).
    """
    world, robot, checker = mover.world, mover.robot, mover.checker
    targets = place_targets(robot, held.T_tool_block, c, yaw=yaw, q0=world.q, gripper=world.gripper, floor=floor)
    riders = mover.belief.riders
    if riders:
        # a carried column must stay the way up it stood: the block's vertical axis stays vertical
        targets = [t for t in targets if (t.T[:3, :3] @ held.T_tool_block[:3, :3])[2, 2] > 0.999]
    for t in targets:
        T_low = t.T.copy()
        if not world.physical:  # (a physical world presses along the servos' goals, past the contact pose)
            T_low[2, 3] -= _overtravel(t.T, floor, world.gripper, checker.margin)
        try:
            ik.analytic(robot, T_low, q0=t.q)
        except IKError:
            continue
        if world.physical and not riders and t.manner != "top-down":
            # set down from the side, the fingers must back out along the approach before rising
            # (see _retreat_from_place): a pose whose back-out point is out of reach would leave them round the block
            T_back = t.T.copy()
            T_back[:3, 3] -= _level(T_back[:3, 0]) * _clearing_back(world, held)
            try:
                ik.analytic(robot, T_back, q0=t.q)
            except IKError:
                continue
        with checker.excluding(*riders):
            if not checker.is_free(t.q_above):
                continue
        with checker.excluding(held.name, *support, *riders):
            if checker.is_free(t.q):
                return t
    why = "out of reach" if not targets else f"all {len(targets)} reachable place poses collide"
    raise TaskError(f"{step}: no place pose for a block centre at {np.round(c, 4).tolist()} m ({why})")


def _approach_place(mover: Mover, chosen: ToolTarget, riders: tuple[str, ...], step: str) -> None:
    """Go to the place pose's pose above: planned, or for a carried column by joint moves that keep it upright."""
    if riders:
        # A column stays upright only if the tool keeps its pitch and roll. The pitch of the
        # RX-200's tool is linear in its three parallel pitch joints, so a straight joint-space
        # move between two poses of the same pitch and roll keeps it (a planned path would not):
        # reach out to the target's pose above in the arm's current vertical plane, then turn
        # the waist alone.
        q_mid = chosen.q_above.copy()
        q_mid[0] = mover.world.q[0]
        mover.joint_move(q_mid, f"{step}: reach (column upright)")
        mover.joint_move(chosen.q_above, f"{step}: turn (column upright)")
    else:
        mover.move_to(chosen.q_above, f"{step}: approach")


def _set_down(
    mover: Mover, chosen: ToolTarget, held: Held, support: tuple[str, ...], c: np.ndarray, floor: float, step: str
) -> float:
    """The guarded descent onto the support; the tool's height at contact [m].

    Raises:
        TaskError: No contact down to the overtravel (or, in a physical world, the press's limit).
    """
    world, checker = mover.world, mover.checker
    over = 0.0 if world.physical else _overtravel(chosen.T, floor, world.gripper, checker.margin)
    # down at full speed to GUARD_START above the expected contact, then slowly to the overtravel,
    # both guarded: whichever touches first stops the arm
    T_start = chosen.T.copy()
    T_start[2, 3] += GUARD_START
    # (in a physical world the fast part is not guarded: the servos' lag while it accelerates moves
    # the elbow's effort as much as a light touch does; it ends GUARD_START above the expected contact)
    m = mover.line(
        T_start, f"{step}: descent", exclude=(held.name, *support), exclude_world=(),
        guard=None if world.physical else world.contact_guard(),
    )  # fmt: skip
    if not m.stopped and world.physical:
        m = _press(mover, chosen.T, held, f"{step}: guarded descent")
    elif not m.stopped:
        T_low = chosen.T.copy()
        T_low[2, 3] -= over
        m = mover.line(
            T_low,
            f"{step}: guarded descent",
            exclude=(held.name, *support),
            exclude_world=(),
            guard=world.contact_guard(),
            slow=True,
        )
    if not m.stopped:
        how = (f"{PRESS_MARGIN:g} times the press that trips the guard" if world.physical
               else f"{over * 1e3:.1f} mm below the expected height {c[2]:.4f} m")  # fmt: skip
        raise TaskError(f"guarded descent: no contact down to {how}")
    return float(mover.robot.fk(world.q)[2, 3])


def _retreat_from_place(mover: Mover, chosen: ToolTarget, held: Held, riders: tuple[str, ...], step: str) -> None:
    """After the release, get the fingers away from the block: back out where they are round it, then up."""
    world, robot = mover.world, mover.robot
    T_up = robot.fk(world.q)
    if riders:
        # fingers round the column's bottom block: back out along the approach, not up the column
        T_up[:3, 3] -= T_up[:3, 0] * RETREAT_BACK
        mover.line(T_up, f"{step}: retreat", exclude=(held.name, *riders), exclude_world=(held.name,))
        return
    if world.physical and chosen.manner != "top-down":
        # a block set down from the side has a finger under or beside it, along the approach:
        # rising straight up would drag it (and a tower under it) along; back out first
        T_up = _back_out_goal(mover, T_up, _clearing_back(world, held))
        mover.line(T_up, f"{step}: back out", exclude=(held.name,), exclude_world=(held.name,),
                   check=False, slow=True)  # fmt: skip
        T_up = robot.fk(world.q)
    T_up[2, 3] = max(T_up[2, 3], chosen.T_above[2, 3])
    # in a physical world the stop pose may have the fingers pressed past the model's clearance
    # (the block slides in the fingers under the press): the straight retreat is not refused for it
    mover.line(T_up, f"{step}: retreat", exclude=(held.name,), exclude_world=(held.name,),
               check=not world.physical)  # fmt: skip


__all__ = ["APPROACH_CLEARANCE", "Held", "PickResult", "PlaceResult", "align", "pick", "place", "recover"]
