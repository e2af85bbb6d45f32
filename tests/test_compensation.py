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


def _rest(m, q_cmd, seconds=2.0, d=None):
    """Start at the command, at rest, and let the arm sag onto its resting pose: the tool position there."""
    d = mujoco.MjData(m) if d is None else d
    mujoco.mj_resetData(m, d)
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


def test_calibrated_from_the_encoders_the_model_compensates_a_mismatched_arm():
    """Fitted to Present Position at two poses, the model brings a 20 % softer, heavier arm within 1.5 mm elsewhere."""
    m = _arm(stiffness_scale=0.8, mass_scale=1.2)
    d = mujoco.MjData(m)
    qadr, _, _ = arm_indices(m)
    calib = [ik.top_down(ROBOT, p, yaw=0.0)[0].q for p in ((0.15, 0.2, 0.019), (-0.1, 0.3, 0.05))]
    q_meas = []
    for q in calib:
        _rest(m, q, d=d)
        q_meas.append(np.round(d.qpos[qadr] / servos.POSITION_UNIT) * servos.POSITION_UNIT)  # the register
    cal = dynamics.calibrate(ROBOT, calib, q_meas, PAYLOAD_MODEL)
    for q in POSES:
        want = ROBOT.fk(q)[:3, 3]
        plain = np.linalg.norm(_rest(m, dynamics.compensate(ROBOT, q, PAYLOAD_MODEL)) - want)
        calibrated = np.linalg.norm(_rest(m, dynamics.compensate(ROBOT, q, PAYLOAD_MODEL, stiffness=cal.stiffness))
                                    - want)  # fmt: skip
        assert calibrated < 1.5e-3 and calibrated < plain / 5


def test_the_guarded_press_sets_the_block_down_where_it_was_meant_to_go():
    """The report's 200-unit rule on the elbow, in MuJoCo: the press pushes the block straight down, so it lands
    within 2 mm of its target, and the guard fires before the fingers slide down the block (the tool stops
    within 2 mm of the contact height: it stopped 10 mm lower, the block slipping out, at (0.10, 0.20))."""
    from rx200_opt.collision import CollisionChecker
    from rx200_opt.scene import LARGE_BLOCK, Block
    from rx200_opt.sim import MujocoWorld
    from rx200_opt.sim.detector import Detector
    from rx200_opt.tasks.motion import Mover
    from rx200_opt.tasks.primitives import pick, place

    w = MujocoWorld(CollisionChecker(ROBOT, Scene([Block("b", (-0.15, 0.2, LARGE_BLOCK / 2), 0.0)])))
    assert w.params.guard_units == 200.0
    mover = Mover(w, seed=0)
    for target in ((0.10, 0.20), (0.0, 0.32)):
        d = {x.name: x for x in Detector().detect(w)}["b"]
        res = place(mover, pick(mover, d).held, (*target, LARGE_BLOCK / 2))
        assert res.motions[-2].stopped  # the guarded descent ended on the guard
        assert abs(res.contact_height - res.target.T[2, 3]) < 0.002
        assert np.linalg.norm(w.block_pose("b")[:2, 3] - target) < 0.002


@pytest.mark.parametrize("bad", [(1.0, 2.0), "abcde", (1.0, 1.0, 1.0, 1.0, float("nan")), (0.0, 1.0, 1.0, 1.0, 1.0)])
def test_a_bad_model_stiffness_for_the_world_is_rejected(bad):
    from rx200_opt.errors import InputError

    with pytest.raises(InputError, match="model_stiffness"):
        SimParameters(model_stiffness=bad)
