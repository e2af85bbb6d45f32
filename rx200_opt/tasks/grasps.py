"""Where the tool goes to grasp a block and to set it down upright (report section II.D.1-2).

The report's grasp technique: the desired manner is top-down (the gripper straight down); when the
analytic IK cannot reach it, the secondary manner tilts the pitch from pi/2 toward 0 until it can.
Either way the tool first goes to a pre-grasp pose straight above the grasp and descends vertically
("orthogonal to the board"), then lifts straight up.

A 5-DOF arm reaches the orientations ``Rz(heading) Ry(pitch) Rx(roll)`` of :func:`rx200_opt.ik.pose`.
A block held in the gripper lands upright only if one of its axes ends vertical; for a block axis
``v`` in the tool frame, ``Ry(pitch) Rx(roll) v = e_z`` needs ``sin(pitch) = -v_x`` and then fixes the
roll, so a block grasped at pitch ``p`` can be set down at pitch ``p``, ``pi/2 - p`` or 0 (a top-down
pick can be placed top-down or from the side): :func:`upright_orientations`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rx200_opt import ik
from rx200_opt.errors import IKError
from rx200_opt.robot import Robot
from rx200_opt.sim.base import GripperGeometry, wrap_quarter

#: Height of the pre-grasp and pre-place poses above the grasp or place pose [m]: the first of these
#: that the arm reaches (near the top of its workspace the wrist_angle limit allows less).
APPROACH_CLEARANCES = (0.06, 0.045, 0.035)
APPROACH_CLEARANCE = APPROACH_CLEARANCES[0]

#: Smallest height of the finger pads above the surface a block stands on [m].
FINGER_CLEARANCE = 0.007

#: Steps of the secondary manner's pitch, from just below pi/2 down to 0 [rad].
SECONDARY_PITCHES = tuple(np.radians(np.arange(85.0, -0.1, -5.0)))

#: Steepest tilt of the finger axis from the horizontal in a secondary-manner grasp [rad]: the pads
#: must press on two vertical faces of the cube, not on its edges.
MAX_FINGER_TILT = np.radians(10.0)

#: A cube this close to square with the fingers at roll 0 is squared by their closing [rad] (its width
#: across them is then within 3.3 mm of its side, and the pads turn it): a low side grasp, whose roll
#: would tilt the finger axis most, keeps roll 0.
SQUARE_TOLERANCE = np.radians(5.0)


@dataclass(frozen=True)
class ToolTarget:
    """A grasp or place: the tool pose, the pose straight above it and their IK solutions.

    Attributes:
        manner: ``"top-down"`` or ``"secondary"`` (the report's desired and secondary manners).
        pitch: Approach pitch below the horizontal [rad] (pi/2 = straight down).
        T: Tool pose (4, 4) at the grasp or place.
        T_above: Tool pose (4, 4) straight above ``T``, by the first of :data:`APPROACH_CLEARANCES`
            that is reachable.
        q: Configuration (5,) at ``T`` [rad].
        q_above: Configuration (5,) at ``T_above`` [rad], on the same IK branch.
    """

    manner: str
    pitch: float
    T: np.ndarray
    T_above: np.ndarray
    q: np.ndarray
    q_above: np.ndarray


def pad_corners(gripper: GripperGeometry) -> np.ndarray:
    """The 8 corners (8, 3) of the box spanned by the finger pads' inner faces, in the tool frame [m]."""
    xs, ys, zs = gripper.pad_x, (-gripper.opening / 2, gripper.opening / 2), (-gripper.pad_half_z, gripper.pad_half_z)
    return np.array([[x, y, z] for x in xs for y in ys for z in zs])


def lowest_pad_point(T_tool: np.ndarray, gripper: GripperGeometry) -> float:
    """Height of the lowest point of the finger pads at tool pose ``T_tool`` [m]."""
    return float((pad_corners(gripper) @ T_tool[:3, :3].T + T_tool[:3, 3])[:, 2].min())


def _raised(T: np.ndarray, dz: float) -> np.ndarray:
    out = T.copy()
    out[2, 3] += dz
    return out


def _branch(robot: Robot, T: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """The IK solution at ``T`` nearest to ``q_ref`` (the same branch, for a straight vertical move)."""
    sols = ik.analytic(robot, T, q0=q_ref)
    return min((s.q for s in sols), key=lambda q: float(np.sum((q - q_ref) ** 2)))


def _above(robot: Robot, T: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pose straight above ``T`` by the first reachable of :data:`APPROACH_CLEARANCES`, and its IK.

    Raises:
        IKError: None of them is reachable on the branch of ``q``.
    """
    errors: list[IKError] = []
    for dz in APPROACH_CLEARANCES:
        T_up = _raised(T, dz)
        try:
            return T_up, _branch(robot, T_up, q)
        except IKError as exc:
            errors.append(exc)
    raise errors[-1]  # the highest clearance's reason


def _lift_to_clear(T: np.ndarray, gripper: GripperGeometry, floor: float) -> np.ndarray:
    """``T`` raised until the finger pads stay :data:`FINGER_CLEARANCE` above ``floor`` [m]."""
    gap = lowest_pad_point(T, gripper) - (floor + FINGER_CLEARANCE)
    return _raised(T, -gap) if gap < 0 else T


def grasp_targets(
    robot: Robot,
    gripper: GripperGeometry,
    position: npt.ArrayLike,
    yaw: float,
    size: float,
    q0: npt.ArrayLike | None = None,
) -> list[ToolTarget]:
    """Tool targets to grasp an upright cube, the desired manner first, then the secondary ones.

    Args:
        robot: The robot model.
        gripper: The finger geometry.
        position: The cube's centre (3,) in the world frame [m].
        yaw: The cube's yaw [rad].
        size: The cube's side [m].
        q0: Configuration to stay close to [rad].

    Returns:
        Every reachable target; top-down ones first (the report's "desired manner"), then the
        secondary manner by decreasing pitch. Empty if the block is out of reach.
    """
    p = np.asarray(position, dtype=float)
    floor = p[2] - size / 2
    q_ref = np.zeros(robot.nq) if q0 is None else np.asarray(q0, dtype=float)
    out: list[ToolTarget] = []
    try:
        T0 = ik.pose(p[0], p[1], p[2], math.pi / 2)
        z = _lift_to_clear(T0, gripper, floor)[2, 3]
        for s in ik.top_down(robot, (p[0], p[1], z), yaw, q0=q_ref):
            T = robot.fk(s.q)
            try:
                T_above, q_above = _above(robot, T, s.q)
            except IKError:
                continue
            out.append(ToolTarget("top-down", math.pi / 2, T, T_above, s.q, q_above))
    except IKError:
        pass
    for pitch in SECONDARY_PITCHES:
        roll = square_roll(float(pitch), math.atan2(p[1], p[0]), yaw)
        if roll is None:
            continue
        for r in (roll, roll + math.pi):
            T = _lift_to_clear(ik.pose(p[0], p[1], p[2], pitch, r), gripper, floor)
            try:
                q = _branch(robot, T, q_ref)
                T_above, q_above = _above(robot, T, q)
            except IKError:
                continue
            out.append(ToolTarget("secondary", float(pitch), T, T_above, q, q_above))
    return out


def square_roll(pitch: float, heading: float, yaw: float) -> float | None:
    """The roll [rad] of a tool at ``pitch`` and ``heading`` whose fingers close square on a cube of ``yaw``.

    A 5-DOF arm's tool points along its heading (:func:`rx200_opt.ik.pose`); at roll 0 the finger axis
    (tool y) is horizontal and square to the heading. Rolling by ``r`` turns the finger axis's horizontal
    direction by ``atan2(cos r, sin r sin(pitch)) - pi/2`` and tilts it by ``asin(sin r cos(pitch))``, so
    the roll ``atan(-tan(d) / sin(pitch))`` turns it by ``d``, the cube's yaw from the fingers' (modulo a
    quarter turn). Fingers closed at another angle meet the cube's edges, and stall at up to the
    diagonal's width.

    Returns:
        The roll in (-pi/2, pi/2); 0 when that one tilts the finger axis more than :data:`MAX_FINGER_TILT`
        and the cube is within :data:`SQUARE_TOLERANCE` of square at roll 0; None when neither holds.
    """
    d = wrap_quarter(float(yaw) - float(heading))
    s = math.sin(pitch)
    roll = math.atan(-math.tan(d) / s) if s > 1e-6 else math.copysign(math.pi / 2, -d)
    if abs(math.asin(math.sin(roll) * math.cos(pitch))) <= MAX_FINGER_TILT:
        return roll
    return 0.0 if abs(d) <= SQUARE_TOLERANCE else None


def backed_off(robot: Robot, t: ToolTarget, distance: float = APPROACH_CLEARANCE) -> np.ndarray:
    """The configuration (5,) [rad] with the tool ``distance`` [m] back along its approach from ``t``.

    The approach of a side grasp of a column: along the gripper's own axis, on the branch of ``t.q``.

    Raises:
        IKError: Not reachable.
    """
    T = t.T.copy()
    T[:3, 3] -= T[:3, 0] * distance
    return _branch(robot, T, t.q)


def upright_orientations(R_tool_block: np.ndarray) -> list[tuple[float, float]]:
    """The (pitch, roll) pairs [rad] of :func:`rx200_opt.ik.pose` that set a held block down upright.

    For each block axis ``v`` (a column of ``R_tool_block``, either sign), ``Ry(pitch) Rx(roll) v = e_z``
    needs ``sin(pitch) = -v_x`` and ``roll = pi/2 - atan2(v_z, v_y)``; at pitch pi/2 the roll is free
    and the four face-aligned rolls are returned. Only pitches in [0, pi/2] (approach from above or
    from the side) are kept, highest first.

    Args:
        R_tool_block: Rotation of the block in the tool frame (3, 3).
    """
    found: dict[tuple[float, float], None] = {}
    for k in range(3):
        for sign in (1.0, -1.0):
            v = sign * R_tool_block[:, k]
            s = -v[0]
            if s < -1e-9:
                continue
            pitch = math.asin(min(1.0, s))
            if abs(pitch - math.pi / 2) < 1e-6:
                # roll free: put a block face along the finger axis, four ways
                for j in range(4):
                    found.setdefault((round(math.pi / 2, 9), round(j * math.pi / 2, 9)), None)
                continue
            roll = math.pi / 2 - math.atan2(v[2], v[1])
            roll = (roll + math.pi) % (2 * math.pi) - math.pi
            found.setdefault((round(pitch, 9), round(roll, 9)), None)
    return sorted(found, key=lambda pr: (-pr[0], abs(pr[1])))


def place_targets(
    robot: Robot,
    T_tool_block: np.ndarray,
    centre: npt.ArrayLike,
    yaw: float | None = None,
    q0: npt.ArrayLike | None = None,
    gripper: GripperGeometry | None = None,
    floor: float | None = None,
) -> list[ToolTarget]:
    """Tool targets that put a held block's centre at ``centre`` upright, top-down first.

    Args:
        robot: The robot model.
        T_tool_block: Pose (4, 4) of the held block in the tool frame (as the controller believes it).
        centre: Where the block's centre should end (3,) in the world frame [m].
        yaw: Wanted block yaw [rad] for top-down placements (any of its four symmetric values); the
            roll closest to the current wrist when None.
        q0: Configuration to stay close to [rad].
        gripper: The finger geometry; with ``floor``, targets whose finger pads would reach below
            ``floor`` + :data:`FINGER_CLEARANCE` / 2 are dropped (a side placement with the fingers one
            above the other would push the lower finger into the support).
        floor: Height of the surface the block lands on [m].

    Returns:
        The reachable targets, highest pitch first; empty when none is reachable.
    """
    c = np.asarray(centre, dtype=float)
    q_ref = np.zeros(robot.nq) if q0 is None else np.asarray(q0, dtype=float)
    R_tb, p_tb = T_tool_block[:3, :3], T_tool_block[:3, 3]
    candidates = upright_orientations(R_tb)
    if yaw is not None:
        # At pitch pi/2 the tool x axis points down, so a roll r turns the block by -r about the
        # vertical: yaw(r) = yaw(0) - r, and the four rolls yaw(0) - yaw + j pi/2 give the wanted yaw.
        R0 = ik.pose(c[0], c[1], c[2], math.pi / 2, 0.0)[:3, :3] @ R_tb
        base = math.atan2(R0[1, 0], R0[0, 0]) - float(yaw)
        side = [pr for pr in candidates if abs(pr[0] - math.pi / 2) >= 1e-6]
        candidates = [(math.pi / 2, base + j * math.pi / 2) for j in range(4)] + side
    out: list[tuple[float, float, ToolTarget]] = []
    for pitch, roll in candidates:
        p_tool = c.copy()
        for _ in range(4):  # the heading depends on the tool point, which depends on the heading
            T = ik.pose(p_tool[0], p_tool[1], p_tool[2], pitch, roll)
            p_tool = c - T[:3, :3] @ p_tb
        T = ik.pose(p_tool[0], p_tool[1], p_tool[2], pitch, roll)
        if gripper is not None and floor is not None and lowest_pad_point(T, gripper) < floor + FINGER_CLEARANCE / 2:
            continue
        try:
            q = _branch(robot, T, q_ref)
            T_above, q_above = _above(robot, T, q)
        except IKError:
            continue
        manner = "top-down" if abs(pitch - math.pi / 2) < 1e-6 else "secondary"
        target = ToolTarget(manner, float(pitch), T, T_above, q, q_above)
        out.append((-pitch, float(np.sum((q - q_ref) ** 2)), target))
    out.sort(key=lambda item: item[:2])
    return [t for _, _, t in out]
