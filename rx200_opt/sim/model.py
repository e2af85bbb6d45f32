"""The MuJoCo model of the arm and the blocks, generated at run time from the URDF with ``mujoco.MjSpec``.

One source of geometry: MuJoCo compiles the project's ``urdf/rx200.urdf`` itself (every link kept,
``fusestatic="false"``, so ``ee_grasp`` and the finger links stay bodies), and this module adds only what
a URDF cannot say:

- the options of :class:`~rx200_opt.sim.parameters.SimParameters` (step, integrator, elliptic cone,
  impratio, no-slip iterations);
- each arm joint's servo from :mod:`rx200_opt.servos`: a position actuator with ``kp`` = the servo's
  stiffness and ``forcerange`` = +-its torque limit, and the joint's damping, armature and friction loss;
- the gripper: one force-limited position actuator on the opening (a fixed tendon, the sum of the two
  finger joints), the fingers tied by a stiff joint equality (mirrored in the URDF, so equal joint values);
- contacts: the arm's geoms collide with the blocks and the board, not with each other (self-collision
  is the planner's concern, and the URDF's primitives overlap at the joints); the finger pads and the
  blocks get the condim and friction of the parameter table;
- the board, a box under z = 0, and each block of the scene as a free body (a cube of the scene's
  size, mass from the density).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from rx200_opt import servos
from rx200_opt.robot import FINGER_JOINTS, JOINT_NAMES, Robot
from rx200_opt.scene import Scene
from rx200_opt.sim.parameters import SimParameters

#: Collision bits: arm geoms are of type ARM and meet only ENV geoms (blocks, board); blocks and the
#: board are ENV and meet ARM and ENV.
ARM, ENV = 2, 1

#: RGBA of the blocks' colours.
COLORS: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.1, 0.1, 1.0),
    "orange": (0.95, 0.5, 0.1, 1.0),
    "yellow": (0.95, 0.85, 0.1, 1.0),
    "green": (0.1, 0.7, 0.2, 1.0),
    "blue": (0.1, 0.3, 0.9, 1.0),
    "violet": (0.55, 0.2, 0.75, 1.0),
}

#: Prefix of the block bodies' names (``block:red_1``).
BLOCK_PREFIX = "block:"

#: Name of the gripper's actuator.
GRIPPER_ACTUATOR = "gripper"

#: Half the thickness of the board box under z = 0 [m].
BOARD_HALF_THICKNESS = 0.01


def _urdf_for_mujoco(urdf_text: str) -> str:
    """The URDF text with MuJoCo's compiler options inside ``<robot>``: every link kept as a body."""
    tag = '<mujoco><compiler fusestatic="false" discardvisual="true" balanceinertia="false"/></mujoco>'
    head, sep, rest = urdf_text.partition("<robot")
    close = rest.index(">") + 1
    return head + sep + rest[:close] + tag + rest[close:]


def _never_sleep(body, moving: bool = False) -> None:
    # MuJoCo's sleep policy belongs to a kinematic tree's movable root body
    for child in body.bodies:
        root = not moving and len(child.joints) > 0
        if root:
            child.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
        _never_sleep(child, moving or root)


def build_spec(robot: Robot, scene: Scene, params: SimParameters) -> mujoco.MjSpec:
    """The MuJoCo specification of the arm (from ``robot.urdf_text``), the board and ``scene``'s blocks.

    Args:
        robot: The robot; its URDF text is compiled by MuJoCo.
        scene: The blocks (each a free body at its pose) and the board's bounds.
        params: The physics figures.

    Returns:
        The specification (``spec.compile()`` gives the model).
    """
    spec = mujoco.MjSpec.from_string(_urdf_for_mujoco(robot.urdf_text))
    opt = spec.option
    opt.timestep = params.timestep
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = params.impratio
    opt.noslip_iterations = params.noslip_iterations
    if params.sleep_tolerance > 0.0:
        opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        opt.sleep_tolerance = params.sleep_tolerance

    _never_sleep(spec.worldbody)  # the arm (the blocks come later): it is streamed commands all the time
    for g in spec.geoms:
        g.contype, g.conaffinity = ARM, ENV
    for link in ("left_finger_link", "right_finger_link"):
        for g in spec.body(link).geoms:
            g.condim = params.finger_condim
            g.friction = list(params.block_friction)
            g.solref = [params.contact_timeconst, 1.0]

    for s in servos.arm_servos(stiffness_scale=params.stiffness_scale):
        j = spec.joint(s.joint)
        j.damping = [s.damping, 0.0, 0.0]  # linear term (MuJoCo 4: polynomial damping coefficients)
        j.armature = s.armature
        j.frictionloss = s.frictionloss
        # MuJoCo's URDF import caps a joint's actuator force at the URDF effort; the servo's limit rules
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.actfrcrange = [-s.torque_limit, s.torque_limit]
        a = spec.add_actuator(name=s.joint, target=s.joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_position(kp=s.stiffness)
        a.ctrllimited = False  # the compensated command may lie a little past the wanted pose
        a.forcelimited = True
        a.forcerange = [-s.torque_limit, s.torque_limit]

    left, right = FINGER_JOINTS
    for name in FINGER_JOINTS:
        j = spec.joint(name)
        j.damping = [params.finger_damping, 0.0, 0.0]
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.actfrcrange = [-params.grip_force, params.grip_force]
    # the servo drives the opening (a tendon: the sum of the two finger joints), so each finger gets the
    # same force; the equality keeps them mirrored, stiff, as the gripper's linkage does
    t = spec.add_tendon(name=GRIPPER_ACTUATOR)
    t.wrap_joint(left, 1.0)
    t.wrap_joint(right, 1.0)
    a = spec.add_actuator(name=GRIPPER_ACTUATOR, target=GRIPPER_ACTUATOR, trntype=mujoco.mjtTrn.mjTRN_TENDON)
    a.set_to_position(kp=params.finger_stiffness)
    a.forcelimited = True
    a.forcerange = [-params.grip_force, params.grip_force]
    eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=right, name2=left)
    eq.objtype = mujoco.mjtObj.mjOBJ_JOINT
    eq.data[:5] = [0.0, 1.0, 0.0, 0.0, 0.0]  # right = left
    eq.solref = [2.5 * params.timestep, 1.0]  # as stiff as the step allows (MuJoCo: time constant >= 2 steps)

    b = scene.board
    board = spec.worldbody.add_geom(
        name="board",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[(b.x[1] - b.x[0]) / 2 + 0.2, (b.y[1] - b.y[0]) / 2 + 0.2, BOARD_HALF_THICKNESS],
        pos=[(b.x[0] + b.x[1]) / 2, (b.y[0] + b.y[1]) / 2, -BOARD_HALF_THICKNESS],
        rgba=[0.75, 0.7, 0.6, 1.0],
    )
    board.contype, board.conaffinity = ENV, ENV | ARM
    board.friction = list(params.board_friction)

    for name, blk in sorted(scene.blocks.items()):
        add_block(spec, name, blk.color, float(blk.size), blk.pose, params)
    return spec


def add_block(spec: mujoco.MjSpec, name: str, color: str, size: float, T: np.ndarray, params: SimParameters) -> None:
    """Add a block as a free body: a cube of side ``size`` [m] at pose ``T`` (4, 4), mass from the density."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).ravel())
    body = spec.worldbody.add_body(name=BLOCK_PREFIX + name, pos=list(T[:3, 3]), quat=list(quat))
    body.add_freejoint(name=BLOCK_PREFIX + name)
    g = body.add_geom(
        name=BLOCK_PREFIX + name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[size / 2] * 3,
        mass=params.block_density * size**3,
        rgba=list(COLORS.get(color, (0.6, 0.6, 0.6, 1.0))),
    )
    g.contype, g.conaffinity = ENV, ENV | ARM
    g.condim = params.block_condim
    g.friction = list(params.block_friction)
    g.solref = [params.contact_timeconst, 1.0]


def build_model(robot: Robot, scene: Scene, params: SimParameters) -> mujoco.MjModel:
    """The compiled MuJoCo model of :func:`build_spec`."""
    return build_spec(robot, scene, params).compile()


def arm_indices(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Addresses of the arm joints in ``qpos`` and ``qvel`` and the arm actuators' ids, in joint order."""
    jids = [model.joint(n).id for n in JOINT_NAMES]
    return (
        np.array([model.jnt_qposadr[j] for j in jids]),
        np.array([model.jnt_dofadr[j] for j in jids]),
        np.array([model.actuator(n).id for n in JOINT_NAMES]),
    )


def rest_pose_quat(yaw: float) -> np.ndarray:
    """The quaternion (w, x, y, z) of an upright block turned by ``yaw`` [rad]."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
