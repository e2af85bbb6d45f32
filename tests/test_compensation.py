"""The sag compensation in physics: the MuJoCo arm (the physics world's model) commanded by the project's model.

The compensation reads only the project's model (URDF inertials, servo table); these tests run it against
MuJoCo arms built by the physics world's model builder, one matched and one whose servos and masses differ.
"""

import mujoco
import numpy as np
import pytest

from rx200_opt import Robot, Scene, dynamics, ik, servos
from rx200_opt.robot import FINGER_JOINTS, TOOL_FRAME
from rx200_opt.sim.model import GRIPPER_ACTUATOR, arm_indices, build_spec
from rx200_opt.sim.parameters import SimParameters

ROBOT = Robot()
PAYLOAD = 0.15  # the working payload [kg], as a 38 mm box at the tool point
SIZE = 0.038


def _arm(stiffness_scale=1.0, mass_scale=1.0):
    spec = build_spec(ROBOT, Scene([]), SimParameters(stiffness_scale=stiffness_scale))
    body = spec.body(TOOL_FRAME).add_body(name="payload")
    g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[SIZE / 2] * 3, mass=PAYLOAD)
    g.contype = g.conaffinity = 0
    m = spec.compile()
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    m.body_mass[1:] *= mass_scale
    m.body_inertia[1:] *= mass_scale
    return m


def _rest(m, q_cmd, seconds=2.0):
    """Start at the command, at rest, and let the arm sag onto its resting pose: the tool position there."""
    d = mujoco.MjData(m)
    qadr, _, act = arm_indices(m)
    d.qpos[qadr] = q_cmd
    d.ctrl[act] = q_cmd
    for n in FINGER_JOINTS:
        d.qpos[m.jnt_qposadr[m.joint(n).id]] = ROBOT.opening / 2
    d.ctrl[m.actuator(GRIPPER_ACTUATOR).id] = ROBOT.opening / 2
    mujoco.mj_step(m, d, nstep=int(seconds / m.opt.timestep))
    return d.xpos[m.body(TOOL_FRAME).id].copy()


POSES = [ik.top_down(ROBOT, p, yaw=0.0)[0].q for p in ((0.0, 0.30, 0.019), (-0.2, 0.15, 0.057), (0.25, -0.05, 0.019))]
PAYLOAD_MODEL = dynamics.Payload.box(SIZE, PAYLOAD / SIZE**3)


def test_the_compensated_arm_rests_within_a_millimetre_of_the_wanted_pose():
    m = _arm()
    for q in POSES:
        want = ROBOT.fk(q)[:3, 3]
        sagged = np.linalg.norm(_rest(m, q) - want)
        compensated = np.linalg.norm(_rest(m, dynamics.compensate(ROBOT, q, PAYLOAD_MODEL)) - want)
        assert sagged > 0.01  # the servos' compliance droops the tool by centimetres
        assert compensated < 1e-3
        assert compensated < sagged / 10


def test_against_a_softer_heavier_arm_the_model_still_removes_most_of_the_sag():
    """The model's own stiffness and masses, a world 20 % softer and 20 % heavier: better, but no longer exact."""
    m = _arm(stiffness_scale=0.8, mass_scale=1.2)
    for q in POSES:
        want = ROBOT.fk(q)[:3, 3]
        sagged = np.linalg.norm(_rest(m, q) - want)
        compensated = np.linalg.norm(_rest(m, dynamics.compensate(ROBOT, q, PAYLOAD_MODEL)) - want)
        assert compensated < 0.5 * sagged
        assert compensated > 1e-3  # the model's 20 % errors show: nothing here reads the simulator


def test_the_dynamic_feed_forward_tracks_a_fast_motion_better():
    """Streamed at 100 Hz, commands that carry the motion's torque follow it closer than static ones."""
    from rx200_opt import time_path
    from rx200_opt.timing import Limits

    m = _arm()
    traj = time_path(np.array(POSES[:2]), Limits.default(ROBOT, payload=PAYLOAD_MODEL), method="rest")
    times, Q, QD, QDD = traj.at_rate(100.0)
    qadr, _, act = arm_indices(m)
    worst = {}
    for dynamic in (False, True):
        d = mujoco.MjData(m)
        d.qpos[qadr] = dynamics.compensate(ROBOT, Q[0], PAYLOAD_MODEL)
        d.qpos[qadr] = Q[0]
        err = 0.0
        for k in range(len(times)):
            extra = {"qd": QD[k], "qdd": QDD[k]} if dynamic else {}
            d.ctrl[act] = dynamics.compensate(ROBOT, Q[k], PAYLOAD_MODEL, **extra)
            mujoco.mj_step(m, d, nstep=5)
            if k + 1 < len(times):
                err = max(err, float(np.abs(d.qpos[qadr] - Q[k + 1]).max()))
        worst[dynamic] = err
    assert worst[True] < 0.5 * worst[False]


def test_a_payload_beyond_the_servos_at_a_pose_raises_naming_the_limit():
    q = ik.top_down(ROBOT, (0.0, 0.38, 0.019), yaw=0.0)[0].q
    limits = servos.torque_limits()
    with pytest.raises(dynamics.DynamicsError, match=r"kg payload needs .* N m on .* limit of") as err:
        dynamics.compensate(ROBOT, q, 2.0)
    assert err.value.value > err.value.limit == pytest.approx(limits[ROBOT.joint_names.index(err.value.joint)])
