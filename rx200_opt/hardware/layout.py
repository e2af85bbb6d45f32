"""The RX-200 on its Dynamixel bus: which servo is which, and radians to position ticks.

IDs and drive modes from Interbotix's ``rx200.yaml`` and ``modes.yaml`` (the interbotix_xs_sdk
configuration of the arm); the model of each servo from the servo table of the whole project,
:data:`rx200_opt.servos.JOINT_SERVOS` (Interbotix's documented servos of the RX-200, its sources there):

=============== == ============ ========== ============ =============================================
joint           ID model        drive mode secondary ID notes
=============== == ============ ========== ============ =============================================
waist           1  XL430-W250   normal     -
shoulder        2  XM430-W350   normal     -            drives the shoulder with its shadow
shoulder_shadow 3  XM430-W350   reverse    2            mounted mirrored; follows ID 2's goals
elbow           4  XM430-W350   reverse    -
wrist_angle     5  XL430-W250   reverse    -
wrist_rotate    6  XL430-W250   normal     -
gripper         7  XL430-W250   normal     -            PWM mode (the XL430 has no current mode)
=============== == ============ ========== ============ =============================================

Baud rate 1 Mbps, Return Delay Time 0. The model numbers (1020 XM430-W350, 1060 XL430-W250) are checked
at connect: an arm whose servos differ from the table is refused with the servo named.

Positions: 2048 ticks is 0 rad and a turn is 4096 ticks (Interbotix's convention); a servo with the
reverse drive mode counts the other way round, so that on every joint positive ticks are the URDF's
positive direction. A homing offset (per joint, in ticks, written to the servo's Homing Offset
register) moves the servo's zero onto the joint's: the servo adds it to what it reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rx200_opt import servos
from rx200_opt.hardware.control_table import MODEL_NAMES

#: Position ticks per radian.
TICKS_PER_RAD = 4096.0 / (2.0 * math.pi)

#: The tick value of 0 rad.
CENTER_TICK = 2048

#: The RX-200's bus speed [bit/s].
DEFAULT_BAUD = 1_000_000

#: The gripper's linkage as a rack: finger travel per radian of the gripper servo [m/rad]
#: (an estimate: the horn's radius; full travel 10-37 mm over about 110 degrees).
GRIPPER_HORN_RADIUS = 0.014

#: The finger position (the inner face from the centre line) at 0 rad of the gripper servo [m].
GRIPPER_CENTER = 0.0235


#: The Goal PWM the driver grips with by default: Interbotix's default gripper pressure (0.5 between its
#: 150 and 350 PWM limits).
GRIP_PWM = 250


#: Interbotix's home pose of the RX-200 (every joint at 0) [rad].
HOME_POSE: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

#: Interbotix's sleep pose of the RX-200 (``rx200.yaml``: the arm folded on its rest) [rad].
SLEEP_POSE: tuple[float, ...] = (0.0, -1.88, 1.5, 0.8, 0.0)


@dataclass(frozen=True)
class ServoSpec:
    """One servo of the arm's bus.

    Attributes:
        joint: The joint it drives (``shoulder_shadow`` for the second shoulder servo, ``gripper``).
        id: Its bus ID.
        model: Its model number (1020 XM430-W350, 1060 XL430-W250).
        reverse: Whether its Drive Mode is reverse.
        secondary_id: The ID whose writes it also takes (its Secondary ID), or None.
    """

    joint: str
    id: int
    model: int
    reverse: bool = False
    secondary_id: int | None = None

    @property
    def drive_mode(self) -> int:
        """The Drive Mode register value (bit 0 reverse; velocity-based profiles)."""
        return 1 if self.reverse else 0


#: The model number of each model name.
MODEL_NUMBERS: dict[str, int] = {name: number for number, name in MODEL_NAMES.items()}


def joint_model(joint: str) -> int:
    """The model number of the servo on ``joint`` (``shoulder_shadow`` is a shoulder servo), from the servo table."""
    return MODEL_NUMBERS[servos.JOINT_SERVOS["shoulder" if joint == "shoulder_shadow" else joint][0]]


#: The seven servos, in ID order.
SERVOS: tuple[ServoSpec, ...] = (
    ServoSpec("waist", 1, joint_model("waist")),
    ServoSpec("shoulder", 2, joint_model("shoulder")),
    ServoSpec("shoulder_shadow", 3, joint_model("shoulder_shadow"), reverse=True, secondary_id=2),
    ServoSpec("elbow", 4, joint_model("elbow"), reverse=True),
    ServoSpec("wrist_angle", 5, joint_model("wrist_angle"), reverse=True),
    ServoSpec("wrist_rotate", 6, joint_model("wrist_rotate")),
    ServoSpec("gripper", 7, joint_model("gripper")),
)

#: The servo of each arm joint (the shadow excluded), in the URDF's joint order.
ARM_IDS: tuple[int, ...] = (1, 2, 4, 5, 6)

#: The gripper's ID.
GRIPPER_ID = 7

#: Every ID on the bus.
ALL_IDS: tuple[int, ...] = tuple(s.id for s in SERVOS)

#: The spec of each ID.
BY_ID: dict[int, ServoSpec] = {s.id: s for s in SERVOS}


def to_ticks(q: npt.ArrayLike) -> np.ndarray:
    """Joint angles [rad] as Goal Position ticks (integers), 2048 at 0 rad, 4096 per turn."""
    return np.rint(np.asarray(q, dtype=float) * TICKS_PER_RAD + CENTER_TICK).astype(np.int64)


def to_radians(ticks: npt.ArrayLike) -> np.ndarray:
    """Present Position ticks as joint angles [rad]."""
    return (np.asarray(ticks, dtype=float) - CENTER_TICK) / TICKS_PER_RAD


def finger_to_radians(finger: float) -> float:
    """The gripper servo's angle [rad] for a finger position (inner face to centre line) [m]."""
    return (float(finger) - GRIPPER_CENTER) / GRIPPER_HORN_RADIUS


def radians_to_finger(angle: float) -> float:
    """The finger position [m] at a gripper servo angle [rad]."""
    return GRIPPER_CENTER + GRIPPER_HORN_RADIUS * float(angle)
