"""Dynamics on Pinocchio: gravity with a payload in the gripper, and the servos' gravity sag.

The report (section III) leaves two problems open: the tool droops when the arm carries a block, and
"a fixed offset may not be good enough always ... a better offset mechanism should be implemented, as a
function of the pose of the robot arm". This module is that mechanism.

Each arm joint is a position servo whose loop acts, below saturation, as a torsion spring of stiffness
``k`` (the servo table, :mod:`rx200_opt.servos`): commanded ``q_cmd``, the joint settles where the spring
torque holds gravity,

    k (q_cmd - q) = g(q, payload),

with ``g`` the generalized gravity torque of the arm and payload at the resting pose ``q``. So

- :func:`sag` solves that for ``q`` as a fixed point, ``q = q_cmd - g(q) / k`` (the deflected pose
  changes the torques), and returns the deflection ``q - q_cmd`` [rad];
- :func:`compensate` inverts it in closed form, ``q_cmd = q + g(q) / k``: the command whose resting pose
  is the wanted ``q``.

Only the project's model (the URDF's inertials and the servo table) enters; nothing reads a simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from rx200_opt import servos
from rx200_opt.errors import DynamicsError, InputError
from rx200_opt.robot import TOOL_FRAME, Robot, as_configurations

#: Standard gravity [m/s^2].
GRAVITY = 9.80665

#: Payload models kept per robot before the cache starts over.
_CACHE_SIZE = 64


@dataclass(frozen=True)
class Payload:
    """A rigid body held in the gripper.

    Attributes:
        mass: Mass [kg], >= 0.
        com: Its centre of mass in the tool frame ``ee_grasp`` (3,) [m].
        inertia: Its rotational inertia about the centre of mass, in the tool frame's axes (3, 3) [kg m^2].
    """

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        m = self.mass
        if isinstance(m, bool) or not isinstance(m, int | float) or not math.isfinite(m) or m < 0.0:
            raise InputError(f"payload mass must be a finite number >= 0 [kg], got {m!r}")
        com = np.asarray(self.com, dtype=float)
        inertia = np.asarray(self.inertia, dtype=float)
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise InputError(f"payload com must be 3 finite numbers [m], got {self.com!r}")
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)) or not np.allclose(inertia, inertia.T):
            raise InputError(f"payload inertia must be a finite symmetric 3x3 matrix [kg m^2], got {self.inertia!r}")
        if np.linalg.eigvalsh(inertia).min() < -1e-12:
            eig = np.linalg.eigvalsh(inertia)
            raise InputError(f"payload inertia must be positive semi-definite, got eigenvalues {eig}")
        object.__setattr__(self, "mass", float(m))
        object.__setattr__(self, "com", tuple(float(c) for c in com))
        object.__setattr__(self, "inertia", tuple(tuple(float(v) for v in row) for row in inertia))

    @classmethod
    def box(cls, size: float, density: float, com: npt.ArrayLike = (0.0, 0.0, 0.0)) -> Payload:
        """A solid cube of side ``size`` [m] and ``density`` [kg/m^3], centred at ``com`` in the tool frame."""
        for name, v in (("size", size), ("density", density)):
            if isinstance(v, bool) or not isinstance(v, int | float) or not (0.0 < float(v) < math.inf):
                raise InputError(f"payload {name} must be a finite number > 0, got {v!r}")
        mass = float(density) * float(size) ** 3
        i = mass * float(size) ** 2 / 6.0
        return cls(mass, tuple(np.asarray(com, dtype=float)), ((i, 0.0, 0.0), (0.0, i, 0.0), (0.0, 0.0, i)))

    @classmethod
    def of(cls, payload: Payload | float) -> Payload:
        """``payload`` itself, or a point mass of ``payload`` [kg] at the tool point."""
        if isinstance(payload, Payload):
            return payload
        return cls(payload)


def _key(payload: Payload) -> tuple:
    return (payload.mass, payload.com, payload.inertia)


def _payload_model(model: pin.Model, tool_id: int, key: tuple) -> pin.Model:
    mass, com, inertia = key
    out = pin.Model(model)
    if mass > 0.0:
        frame = model.frames[tool_id]
        placement = frame.placement * pin.SE3(np.eye(3), np.asarray(com))
        out.appendBodyToJoint(frame.parentJoint, pin.Inertia(mass, np.zeros(3), np.asarray(inertia)), placement)
    return out


def payload_model(robot: Robot, payload: Payload | float = 0.0) -> pin.Model:
    """The arm's Pinocchio model with ``payload`` fixed rigidly to the gripper (cached per payload).

    Args:
        robot: The arm.
        payload: A :class:`Payload` or a mass [kg] at the tool point.

    Returns:
        A new model (the robot's own is not changed); create a data object per thread to use it.
    """
    key = _key(Payload.of(payload))
    cache = robot.__dict__.setdefault("_payload_models", {})
    model = cache.get(key)
    if model is None:
        if len(cache) >= _CACHE_SIZE:
            cache.clear()
        model = cache[key] = _payload_model(robot.model, robot.frame_id(TOOL_FRAME), key)
    return model


def _one(robot: Robot, q: npt.ArrayLike, name: str) -> np.ndarray:
    Q, batch = as_configurations(q, robot.nq, name)
    if batch:
        raise InputError(f"{name} must be one configuration of shape ({robot.nq},), got {Q.shape}")
    return Q[0]


def gravity_torques(robot: Robot, q: npt.ArrayLike, payload: Payload | float = 0.0) -> np.ndarray:
    """Joint torques (5,) [N m] that hold ``q`` still against gravity, with ``payload`` in the gripper."""
    model = payload_model(robot, payload)
    return pin.computeGeneralizedGravity(model, model.createData(), _one(robot, q, "q")).copy()


def _stiffness(stiffness: npt.ArrayLike | None, nq: int) -> np.ndarray:
    if stiffness is None:
        return servos.stiffnesses()
    k = np.asarray(stiffness, dtype=float)
    if k.shape != (nq,) or not np.all(np.isfinite(k)) or np.any(k <= 0.0):
        raise InputError(f"stiffness must be {nq} finite numbers > 0 [N m/rad], got {stiffness!r}")
    return k


def _check_torques(robot: Robot, tau: np.ndarray, payload: Payload, limits: np.ndarray) -> None:
    over = np.abs(tau) > limits
    if np.any(over):
        j = int(np.argmax(np.abs(tau) / limits))
        raise DynamicsError(
            f"holding this pose with a {payload.mass:.3f} kg payload needs {abs(tau[j]):.3f} N m on "
            f"{robot.joint_names[j]}, above its servos' limit of {limits[j]:.3f} N m; lighten the payload "
            "or bring it closer to the shoulder",
            joint=robot.joint_names[j],
            value=float(abs(tau[j])),
            limit=float(limits[j]),
        )


def sag(
    robot: Robot,
    q_cmd: npt.ArrayLike,
    payload: Payload | float = 0.0,
    *,
    stiffness: npt.ArrayLike | None = None,
    tol: float = 1e-10,
    max_iter: int = 100,
) -> np.ndarray:
    """The joint deflection (5,) [rad] at which the servos settle when commanded ``q_cmd``.

    The arm rests at ``q_cmd + sag(...)``: the fixed point of ``q = q_cmd - g(q, payload) / k``.

    Args:
        robot: The arm.
        q_cmd: Commanded configuration (5,) [rad].
        payload: A :class:`Payload` or a mass [kg] at the tool point.
        stiffness: Joint stiffnesses (5,) [N m/rad]; the servo table's when omitted.
        tol: Convergence tolerance on the deflection [rad].
        max_iter: Iteration cap.

    Raises:
        InputError: A malformed configuration, payload or stiffness.
        DynamicsError: Holding the pose needs more torque than a joint's servos give, or the fixed
            point does not converge (a spring too soft for the load).
    """
    q_cmd = _one(robot, q_cmd, "q_cmd")
    p = Payload.of(payload)
    k = _stiffness(stiffness, robot.nq)
    model = payload_model(robot, p)
    data = model.createData()
    limits = servos.torque_limits()
    q = q_cmd.copy()
    step = math.inf
    for _ in range(max_iter):
        tau = pin.computeGeneralizedGravity(model, data, q)
        _check_torques(robot, tau, p, limits)
        q_next = q_cmd - tau / k
        step = float(np.max(np.abs(q_next - q)))
        q = q_next
        if step <= tol:
            return q - q_cmd
    raise DynamicsError(
        f"the sag fixed point did not converge in {max_iter} iterations (last step {step:.2e} rad, "
        f"tolerance {tol:.1e} rad): the stiffness is too low for the load",
        joint="",
        value=step,
        limit=float(tol),
    )


def compensate(
    robot: Robot,
    q: npt.ArrayLike,
    payload: Payload | float = 0.0,
    *,
    stiffness: npt.ArrayLike | None = None,
) -> np.ndarray:
    """The command (5,) [rad] whose resting pose, under gravity and ``payload``, is ``q``.

    ``q + g(q, payload) / k``: the servos' springs, commanded there, bend back onto ``q``.

    Raises:
        InputError: A malformed configuration, payload or stiffness.
        DynamicsError: The pose needs more torque than a joint's servos give, or the command falls
            outside a joint's position limits.
    """
    q = _one(robot, q, "q")
    p = Payload.of(payload)
    k = _stiffness(stiffness, robot.nq)
    tau = gravity_torques(robot, q, p)
    _check_torques(robot, tau, p, servos.torque_limits())
    q_cmd = q + tau / k
    outside = (q_cmd < robot.lower) | (q_cmd > robot.upper)
    if np.any(outside):
        j = int(np.flatnonzero(outside)[0])
        bound = robot.lower[j] if q_cmd[j] < robot.lower[j] else robot.upper[j]
        raise DynamicsError(
            f"the compensated command for {robot.joint_names[j]} is {q_cmd[j]:.4f} rad, outside its limit "
            f"{bound:.4f} rad; the pose is too close to the limit to hold with this load",
            joint=robot.joint_names[j],
            value=float(q_cmd[j]),
            limit=float(bound),
        )
    return q_cmd
