"""The emulator's arm: the project's MuJoCo model of the RX-200 and the blocks, driven by the servos' registers.

The model is :func:`rx200_opt.sim.model.build_model`'s (the URDF, the servo table's actuators, the
gripper, the blocks). Each arm joint's position actuator takes its goal and its gain from the servos on
the joint: every servo with its torque on in position mode pulls towards its own goal with its share of
the joint's stiffness (the servo table's, scaled by its Position P Gain against the table's default), so
the joint goes to the gain-weighted mean of their goals (the shoulder's two servos agree when both are
configured as Interbotix configures them, and fight when not); a servo with its torque off adds nothing.
The gripper in PWM mode pushes the fingers with a force proportional to its Goal PWM, up to
:data:`GRIP_FORCE_PER_PWM` per unit, positive PWM opening them.
"""

from __future__ import annotations

import mujoco
import numpy as np

from rx200_opt import servos
from rx200_opt.hardware.layout import GRIP_PWM
from rx200_opt.robot import FINGER_JOINTS, JOINT_NAMES, Robot
from rx200_opt.scene import Scene
from rx200_opt.sim.model import GRIPPER_ACTUATOR, arm_indices, build_model
from rx200_opt.sim.parameters import SimParameters

#: The emulated gripper's force at each finger at full PWM (885) [N]: calibrated so that the driver's
#: grip (:data:`GRIP_PWM`) presses with the simulation's grip force (an estimate; the linkage's real
#: ratio is not published).
GRIP_FORCE_PER_PWM = 5.0 / GRIP_PWM


class ArmPhysics:
    """The MuJoCo arm, stepped to a given time, its actuators set from servo goals.

    Args:
        robot: The robot (its URDF is the model's).
        scene: The blocks.
        params: The physics figures of the simulation.
        q0: The arm's configuration at the start (5,) [rad].
        opening: The finger opening at the start [m].

    Attributes:
        model, data: MuJoCo's model and state.
        time: Simulated time [s].
    """

    def __init__(self, robot: Robot, scene: Scene, params: SimParameters, q0: np.ndarray, opening: float) -> None:
        self.model = build_model(robot, scene, params)
        self.data = mujoco.MjData(self.model)
        self.qadr, self.vadr, self.act = arm_indices(self.model)
        m = self.model
        self.grip_act = m.actuator(GRIPPER_ACTUATOR).id
        self.finger_q = np.array([m.jnt_qposadr[m.joint(n).id] for n in FINGER_JOINTS])
        self.finger_v = np.array([m.jnt_dofadr[m.joint(n).id] for n in FINGER_JOINTS])
        finger = m.joint(FINGER_JOINTS[0]).id
        self.finger_range = tuple(float(v) for v in m.jnt_range[finger])
        self.stiffness = np.array([s.stiffness for s in servos.arm_servos(stiffness_scale=params.stiffness_scale)])
        self.torque_limit = servos.torque_limits()
        self.table_p = np.array([servos.joint_servo(j).model.p_gain for j in JOINT_NAMES])
        self.grip_force_max = 885 * GRIP_FORCE_PER_PWM
        self.data.qpos[self.qadr] = q0
        self.data.qpos[self.finger_q] = opening / 2
        self.data.ctrl[self.act] = q0
        self.data.ctrl[self.grip_act] = opening
        self.set_gripper(0.0)
        mujoco.mj_forward(self.model, self.data)
        self.time = 0.0

    def step_to(self, t: float, max_steps: int = 100, exact: bool = False) -> int:
        """Step the physics towards time ``t`` [s], at most ``max_steps`` whole steps; returns the steps taken.

        Whole steps of the model's timestep up to ``t``; with ``exact``, one shorter step after them ends
        at ``t`` itself, so that a packet's goal takes effect, and a position is sampled, at the instant the
        packet arrived (as on a servo, whose loop runs at a far higher rate than the physics step).
        """
        dt = self.model.opt.timestep
        n = min(int((t - self.time) / dt), max_steps)
        if n > 0:
            mujoco.mj_step(self.model, self.data, nstep=n)
            self.time += n * dt
        rest = t - self.time
        if exact and n < max_steps and 1e-6 < rest < dt:
            self.model.opt.timestep = rest
            try:
                mujoco.mj_step(self.model, self.data)
            finally:
                self.model.opt.timestep = dt
            self.time = t
        return max(n, 0)

    def skip_to(self, t: float) -> None:
        """Let the clock jump to ``t`` [s] without stepping (the host was not served in between)."""
        self.time = max(self.time, t)

    def drive_joint(self, j: int, goals: list[float], p_gains: list[float]) -> None:
        """Set joint ``j``'s actuator from the goals [rad] and P gains of its servos with torque on."""
        share = self.stiffness[j] / _servo_count(j)
        k = np.array(p_gains, dtype=float) / self.table_p[j] * share
        a = self.act[j]
        total = float(k.sum())
        frac = len(goals) / _servo_count(j)
        self.model.actuator_gainprm[a, 0] = total
        self.model.actuator_biasprm[a, 1] = -total
        self.model.actuator_forcerange[a] = (-self.torque_limit[j] * frac, self.torque_limit[j] * frac)
        self.data.ctrl[a] = float(np.dot(k, goals) / total) if total > 0 else self.data.qpos[self.qadr[j]]

    def set_gripper(self, pwm: float) -> None:
        """Push the fingers with Goal PWM ``pwm`` (positive opens, 0 lets them go)."""
        f = min(abs(pwm), 885.0) * GRIP_FORCE_PER_PWM
        a = self.grip_act
        lo, hi = self.finger_range
        self.model.actuator_forcerange[a] = (-f, f)
        self.data.ctrl[a] = 2 * (hi if pwm > 0 else lo)

    def joints(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The arm joints' positions [rad], velocities [rad/s] and actuator torques [N m], (5,) each."""
        d = self.data
        return d.qpos[self.qadr].copy(), d.qvel[self.vadr].copy(), d.actuator_force[self.act].copy()

    def finger(self) -> tuple[float, float, float]:
        """One finger's position [m], velocity [m/s] and the gripper actuator's force [N]."""
        d = self.data
        return float(d.qpos[self.finger_q[0]]), float(d.qvel[self.finger_v[0]]), float(d.actuator_force[self.grip_act])


def _servo_count(j: int) -> int:
    return servos.joint_servo(JOINT_NAMES[j]).count
