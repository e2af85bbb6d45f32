"""The RX-200's servos: one table of the Dynamixel figures every physical model in rx200-opt uses.

The arm's joints are position-controlled ROBOTIS Dynamixels, as Interbotix's documentation of the
RX-200 assigns them (``[servos]``): XM430-W350 on the shoulder (two, in parallel) and the elbow,
XL430-W250 on the waist, the wrist and the gripper. This is the one table of which servo drives which
joint: the Dynamixel bus (:mod:`rx200_opt.hardware.layout`: IDs, model numbers checked at connect) takes
its models from :data:`JOINT_SERVOS` too. The MuJoCo world builds its actuators from this table, and the dynamics stage
(torque limits, gravity sag and its compensation) reads the same entries, so the two agree by
construction.

Sources, per figure (``[e-manual]`` is the ROBOTIS e-manual page of the servo, ``[spec]`` the
Interbotix RX-200 specification, ``[servos]`` its "Default Servo Configurations" table, the
``servos_rx200.csv`` of Interbotix's X-Series arm documentation (TrossenRobotics/interbotix_xsarms_docs:
ID 1 waist XL430-W250, IDs 2 and 3 shoulder and shoulder_shadow XM430-W350, ID 4 elbow XM430-W350,
IDs 5-7 wrist_angle, wrist_rotate and gripper XL430-W250, all at 1 Mbps), ``[estimate]`` a figure
derived here and stated as such):

=================== ============ ============ ===========================================================
figure              XM430-W350   XL430-W250   source
=================== ============ ============ ===========================================================
stall torque        4.1 N m      1.5 N m      [e-manual], at 12 V
stall current       2.3 A        1.4 A        [e-manual], at 12 V
no-load speed       46 rpm       61 rpm       [e-manual], at 12 V
gear ratio          353.5        258.5        [e-manual]
position P gain     800          640          [e-manual] defaults (register value; the gain is P / 128);
                                              the Interbotix SDK overrides none [spec]
position D gain     0            4000         [e-manual] defaults
current unit        2.69 mA      (none)       [e-manual]; the XL430 reports load, not current
stiffness           18.9 N m/rad 5.52 N m/rad [estimate]: the position loop's output is PWM, saturating
                                              at 885; full PWM (stall torque at rest) is reached at an
                                              error of 885 / (P / 128) position units of 2 pi / 4096 rad
                                              (0.217 rad for the XM430, 0.272 rad for the XL430)
damping             0.85         0.23         [estimate], N m s/rad: the motor's torque-speed slope, stall
                                              torque / no-load speed (back-EMF through the driven bridge);
                                              the XL430's position D term is not modelled
armature            0.0125       0.0067       [estimate]: reflected rotor inertia, a rotor of about
                    kg m^2       kg m^2       1e-7 kg m^2 times the gear ratio squared
friction loss       0.02 N m     0.01 N m     [estimate]: the gearbox's Coulomb friction at the output;
                                              it leaves a dead band of friction / stiffness around the
                                              commanded position (about 1 mrad and 2 mrad)
=================== ============ ============ ===========================================================

The stiffness is the least certain figure: with it a MuJoCo arm sags by centimetres under gravity, more
than a lab's arm is seen to. It is a parameter to state, not a fact; everything that depends on it takes
the table (or a changed copy of it, :func:`arm_servos` with ``stiffness_scale``) rather than a constant.

A joint driven by ``count`` servos in parallel (the shoulder's two) adds their torque, stiffness,
damping, armature and friction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from rx200_opt.errors import InputError

#: Dynamixel position resolution: one register unit of Goal/Present Position [rad].
POSITION_UNIT = 2.0 * math.pi / 4096.0

#: The PWM register value at 100 % duty (both models).
PWM_FULL = 885.0


@dataclass(frozen=True)
class ServoModel:
    """The figures of one Dynamixel model, for one servo (see the module's table for sources).

    Attributes:
        name: The ROBOTIS model name.
        stall_torque: Stall torque at 12 V [N m].
        stall_current: Stall current at 12 V [A].
        no_load_speed: No-load speed at 12 V [rad/s].
        gear_ratio: Gear reduction.
        p_gain: Default position P gain (register value; the loop's gain is p_gain / 128).
        d_gain: Default position D gain (register value).
        current_unit: One unit of the Present Current register [A]; 0 where the model has none.
        rotor_inertia: Rotor inertia at the motor side [kg m^2] (an estimate).
        friction: Coulomb friction at the output [N m] (an estimate).
    """

    name: str
    stall_torque: float
    stall_current: float
    no_load_speed: float
    gear_ratio: float
    p_gain: float
    d_gain: float
    current_unit: float
    rotor_inertia: float
    friction: float

    @property
    def saturation_error(self) -> float:
        """Position error at which the P loop reaches full PWM, i.e. the stall torque at rest [rad]."""
        return PWM_FULL / (self.p_gain / 128.0) * POSITION_UNIT

    @property
    def stiffness(self) -> float:
        """Static stiffness of the position loop below saturation [N m/rad] (an estimate)."""
        return self.stall_torque / self.saturation_error

    @property
    def damping(self) -> float:
        """Viscous damping of the motor's torque-speed line [N m s/rad] (an estimate)."""
        return self.stall_torque / self.no_load_speed

    @property
    def armature(self) -> float:
        """Reflected rotor inertia at the output [kg m^2] (an estimate)."""
        return self.rotor_inertia * self.gear_ratio**2

    @property
    def torque_per_amp(self) -> float:
        """Output torque per ampere of motor current, stall torque / stall current [N m/A]."""
        return self.stall_torque / self.stall_current


def _rpm(value: float) -> float:
    return value * 2.0 * math.pi / 60.0


#: The two Dynamixel models of the RX-200, by name.
SERVO_MODELS: dict[str, ServoModel] = {
    "XM430-W350": ServoModel(
        name="XM430-W350",
        stall_torque=4.1,
        stall_current=2.3,
        no_load_speed=_rpm(46.0),
        gear_ratio=353.5,
        p_gain=800.0,
        d_gain=0.0,
        current_unit=2.69e-3,
        rotor_inertia=1.0e-7,
        friction=0.02,
    ),
    "XL430-W250": ServoModel(
        name="XL430-W250",
        stall_torque=1.5,
        stall_current=1.4,
        no_load_speed=_rpm(61.0),
        gear_ratio=258.5,
        p_gain=640.0,
        d_gain=4000.0,
        current_unit=0.0,
        rotor_inertia=1.0e-7,
        friction=0.01,
    ),
}

#: Which servo drives each joint, and how many in parallel ([servos]).
JOINT_SERVOS: dict[str, tuple[str, int]] = {
    "waist": ("XL430-W250", 1),
    "shoulder": ("XM430-W350", 2),
    "elbow": ("XM430-W350", 1),
    "wrist_angle": ("XL430-W250", 1),
    "wrist_rotate": ("XL430-W250", 1),
    "gripper": ("XL430-W250", 1),
}

#: The arm's joints in the URDF's order (the gripper excluded).
ARM_JOINTS: tuple[str, ...] = ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")


@dataclass(frozen=True)
class JointServo:
    """The servo drive of one joint: ``count`` servos of one model in parallel.

    Attributes:
        joint: The URDF joint name.
        model: The servo model.
        count: Servos driving the joint in parallel.
        torque_limit: Largest torque the joint's servos give, the stall torque at 12 V [N m].
        stiffness: Static stiffness of the position loop [N m/rad] (an estimate, see the module).
        damping: Viscous damping [N m s/rad] (an estimate).
        armature: Reflected rotor inertia [kg m^2] (an estimate).
        frictionloss: Coulomb friction at the joint [N m] (an estimate).
        max_speed: No-load speed, an upper bound of the joint's speed [rad/s].
    """

    joint: str
    model: ServoModel
    count: int
    torque_limit: float
    stiffness: float
    damping: float
    armature: float
    frictionloss: float
    max_speed: float

    @property
    def torque_per_current_unit(self) -> float:
        """Joint torque per unit of one servo's Present Current register [N m]; 0 if it has none.

        With ``count`` servos sharing the load, each one's current carries 1/count of the torque.
        """
        return self.model.current_unit * self.model.torque_per_amp * self.count


def joint_servo(joint: str, *, stiffness_scale: float = 1.0) -> JointServo:
    """The servo drive of ``joint`` from the table.

    Args:
        joint: A joint name of :data:`JOINT_SERVOS`.
        stiffness_scale: Factor on the stiffness, to model a servo that differs from the table
            (e.g. 0.8 for a 20 % softer one).

    Raises:
        InputError: ``joint`` is not in the table, or ``stiffness_scale`` is not a finite positive number.
    """
    if not isinstance(joint, str) or joint not in JOINT_SERVOS:
        raise InputError(f"joint must be one of {', '.join(JOINT_SERVOS)}, got {joint!r}")
    if (
        isinstance(stiffness_scale, bool)
        or not isinstance(stiffness_scale, int | float)
        or not (0.0 < float(stiffness_scale) < math.inf)
    ):
        raise InputError(f"stiffness_scale must be a finite number > 0, got {stiffness_scale!r}")
    name, count = JOINT_SERVOS[joint]
    m = SERVO_MODELS[name]
    return JointServo(
        joint=joint,
        model=m,
        count=count,
        torque_limit=count * m.stall_torque,
        stiffness=count * m.stiffness * float(stiffness_scale),
        damping=count * m.damping,
        armature=count * m.armature,
        frictionloss=count * m.friction,
        max_speed=m.no_load_speed,
    )


def arm_servos(*, stiffness_scale: float = 1.0) -> tuple[JointServo, ...]:
    """The drives of the five arm joints, in the URDF's joint order."""
    if stiffness_scale == 1.0 and not isinstance(stiffness_scale, bool):
        return _table_arm_servos()
    return tuple(joint_servo(j, stiffness_scale=stiffness_scale) for j in ARM_JOINTS)


@lru_cache(maxsize=1)
def _table_arm_servos() -> tuple[JointServo, ...]:
    # The table's drives, built once: the servo streaming asks for them at every control sample.
    return tuple(joint_servo(j) for j in ARM_JOINTS)


def gripper_servo() -> JointServo:
    """The drive of the gripper (one XL430-W250)."""
    return joint_servo("gripper")


def torque_limits() -> np.ndarray:
    """The arm joints' torque limits (5,) [N m], in joint order: the stall torques at 12 V."""
    return np.array([s.torque_limit for s in arm_servos()])


def stiffnesses(*, stiffness_scale: float = 1.0) -> np.ndarray:
    """The arm joints' position-loop stiffnesses (5,) [N m/rad], in joint order (estimates)."""
    return np.array([s.stiffness for s in arm_servos(stiffness_scale=stiffness_scale)])
