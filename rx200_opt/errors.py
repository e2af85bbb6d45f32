"""The exceptions rx200-opt raises: one root, :class:`RX200Error`, and a subclass per kind of fault.

Every message says what was wrong, with the offending value, the bound it broke and what to do.
Catch :class:`RX200Error` to catch everything the library raises on purpose.
"""

from __future__ import annotations


class RX200Error(Exception):
    """Root of every error rx200-opt raises."""


class InputError(RX200Error, ValueError):
    """An argument has the wrong shape, type or a non-finite value."""


class FrameNotFoundError(RX200Error, KeyError):
    """A frame name that the robot model does not have.

    Attributes:
        name: The name asked for.
        valid: The frame names the model has.
    """

    def __init__(self, name: str, valid: list[str]) -> None:
        self.name = name
        self.valid = list(valid)
        super().__init__(f"frame {name!r} is not in the model; valid frames: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


class URDFError(RX200Error):
    """A URDF that cannot be loaded or lacks what rx200-opt needs."""


class IKError(RX200Error):
    """No inverse-kinematics solution; the subclass says why."""


class OutOfReachError(IKError):
    """The target (or its wrist centre) lies outside the arm's workspace.

    Attributes:
        distance: How far outside the workspace the target is [m].
    """

    def __init__(self, message: str, distance: float) -> None:
        self.distance = float(distance)
        super().__init__(message)


class OrientationError(IKError):
    """The orientation cannot be reached by a 5-DOF arm (approach axis off the arm's plane).

    Attributes:
        angle: The angle by which the target orientation misses the reachable set [rad].
    """

    def __init__(self, message: str, angle: float) -> None:
        self.angle = float(angle)
        super().__init__(message)


class JointLimitError(IKError):
    """Every solution breaks a joint limit.

    Attributes:
        joint: Name of the joint.
        value: The joint value the solution needs [rad].
        lower: The joint's lower limit [rad].
        upper: The joint's upper limit [rad].
    """

    def __init__(self, message: str, joint: str, value: float, lower: float, upper: float) -> None:
        self.joint = joint
        self.value = float(value)
        self.lower = float(lower)
        self.upper = float(upper)
        super().__init__(message)


class ConvergenceError(IKError):
    """The numeric IK did not reach its tolerance within its iterations and restarts."""


class SceneError(RX200Error):
    """A scene or scene file that is malformed or inconsistent."""


class CollisionError(RX200Error):
    """A configuration or motion that collides where it must not."""


class PlanningError(RX200Error):
    """No path: the start or goal is invalid, or no path was found within the time limit."""


class TrajectoryError(RX200Error):
    """A trajectory that breaks a limit or collides, or cannot be timed."""


class DynamicsError(RX200Error):
    """A pose or motion the servos cannot hold or follow.

    A torque above a servo's limit, or a compensated command outside the joint range.

    Attributes:
        joint: Name of the joint (empty where none applies).
        value: The offending value (a torque [N m] or a command [rad]).
        limit: The bound it broke, in the same unit.
    """

    def __init__(self, message: str, joint: str, value: float, limit: float) -> None:
        self.joint = joint
        self.value = float(value)
        self.limit = float(limit)
        super().__init__(message)


class TaskError(RX200Error):
    """A pick, place or task step that failed; the message names the step and the reason."""


class NoPathError(PlanningError):
    """A planner found no path within its time limit.

    Attributes:
        stats: The planner's statistics (a :class:`rx200_opt.planning.PlanStats`): time spent,
            collision checks, tree nodes, iterations.
    """

    def __init__(self, message: str, stats: object) -> None:
        self.stats = stats
        super().__init__(message)
