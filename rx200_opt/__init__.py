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
    ViewerError,
)
from rx200_opt.ik import IKSolution
from rx200_opt.planning import NoPathError, Path, PlanStats, plan
from rx200_opt.robot import Robot
from rx200_opt.scene import Block, Scene
from rx200_opt.timing import Limits, Trajectory, ValidationReport, Violation, time_path, validate

#: Names imported on first use (PEP 562): the task layer and the simulated worlds load their own
#: dependencies, so ``import rx200_opt`` stays fast for scripts that only plan and time.
_LAZY = {
    "Mover": "rx200_opt.tasks",
    "align": "rx200_opt.tasks",
    "pick": "rx200_opt.tasks",
    "place": "rx200_opt.tasks",
    "run_task": "rx200_opt.tasks",
    "tallest_tower": "rx200_opt.tasks",
    "Detector": "rx200_opt.world",
    "World": "rx200_opt.world",
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'rx200_opt' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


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
    "ViewerError",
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
