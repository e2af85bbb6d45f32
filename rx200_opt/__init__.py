"""rx200-opt: a motion stack for the Trossen/Interbotix ReactorX-200 (RX-200).

Pinocchio holds the model, coal checks collisions, the project's RRTs and OMPL plan, ruckig times
the paths. Every length is in [m], angle in [rad], time in [s]; the world frame is the ROB 550
report's board frame.
"""

from rx200_opt import dynamics, ik, servos
from rx200_opt.collision import CollisionChecker
from rx200_opt.errors import (
    BenchmarkError,
    CollisionError,
    ConvergenceError,
    DynamicsError,
    FrameNotFoundError,
    IKError,
    InputError,
    JointLimitError,
    OrientationError,
    OutOfReachError,
    PlanningCollisionError,
    PlanningError,
    RX200Error,
    SceneError,
    TaskCollisionError,
    TaskError,
    TrajectoryCollisionError,
    TrajectoryError,
    URDFError,
)
from rx200_opt.ik import IKSolution
from rx200_opt.planning import NoPathError, Path, PlanStats, plan
from rx200_opt.robot import Robot
from rx200_opt.scene import Block, Scene
from rx200_opt.tasks import Mover, align, pick, place, run_task, tallest_tower
from rx200_opt.timing import Limits, Trajectory, ValidationReport, Violation, time_path, validate
from rx200_opt.world import Detector, World

__all__ = [
    "BenchmarkError",
    "Block",
    "CollisionChecker",
    "CollisionError",
    "ConvergenceError",
    "Detector",
    "DynamicsError",
    "FrameNotFoundError",
    "IKError",
    "IKSolution",
    "InputError",
    "JointLimitError",
    "Limits",
    "Mover",
    "NoPathError",
    "OrientationError",
    "OutOfReachError",
    "Path",
    "PlanStats",
    "PlanningCollisionError",
    "PlanningError",
    "RX200Error",
    "Robot",
    "Scene",
    "SceneError",
    "TaskCollisionError",
    "TaskError",
    "Trajectory",
    "TrajectoryCollisionError",
    "TrajectoryError",
    "URDFError",
    "ValidationReport",
    "Violation",
    "World",
    "align",
    "dynamics",
    "ik",
    "pick",
    "place",
    "plan",
    "run_task",
    "servos",
    "tallest_tower",
    "time_path",
    "validate",
]
