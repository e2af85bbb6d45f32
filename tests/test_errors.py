"""One error per cause (rx200_opt.errors): every class exported, a contact a CollisionError wherever found."""

import inspect

import numpy as np
import pytest

import rx200_opt
from rx200_opt import (
    Block,
    CollisionChecker,
    CollisionError,
    PlanningError,
    RX200Error,
    Scene,
    TaskCollisionError,
    TaskError,
    TrajectoryError,
    errors,
    plan,
    time_path,
    validate,
)


def test_every_error_class_is_exported_at_the_top_level():
    """Each RX200Error subclass in errors.py is importable from rx200_opt and listed in __all__."""
    classes = [c for c in vars(errors).values() if inspect.isclass(c) and issubclass(c, RX200Error)]
    assert len(classes) >= 15
    for c in classes:
        assert getattr(rx200_opt, c.__name__) is c and c.__name__ in rx200_opt.__all__


@pytest.fixture(scope="module")
def blocked(robot):
    """A block at the wrist of the home configuration, and that configuration."""
    q = np.zeros(5)
    p = robot.fk(q, "wrist_link")[:3, 3]
    return CollisionChecker(robot, Scene([Block("b", p)])), q


def test_a_start_in_collision_is_a_collision_and_a_planning_error(blocked):
    checker, q = blocked
    free = np.array([1.0, 0.0, 0.0, 0.0, 0.0])
    assert checker.is_free(free) and not checker.is_free(q)
    with pytest.raises(CollisionError, match=r"start configuration .* is in collision: .*b") as info:
        plan(checker, q, free)
    assert isinstance(info.value, PlanningError)


def test_a_colliding_trajectory_is_a_collision_and_a_trajectory_error(blocked):
    checker, _ = blocked
    a, b = np.array([-1.0, 0, 0, 0, 0]), np.array([1.0, 0, 0, 0, 0])  # sweeps through the block at waist 0
    traj = time_path([a, b])
    assert not validate(traj, checker).ok
    with pytest.raises(CollisionError, match="collision at t =") as info:
        time_path([a, b], checker=checker)
    assert isinstance(info.value, TrajectoryError)
    # a limit violation alone stays a plain TrajectoryError
    with pytest.raises(TrajectoryError) as info:
        validate(traj, None, rx200_opt.Limits.default(checker.robot).scaled(0.5), raise_on_violation=True)
    assert not isinstance(info.value, CollisionError)


def test_task_error_keeps_a_contact_a_collision():
    """task_error: the step is named once; a contact stays a CollisionError, other causes a plain TaskError."""
    contact = errors.task_error("pick b", CollisionError("the gripper touches b"))
    assert isinstance(contact, TaskCollisionError) and isinstance(contact, TaskError)
    assert str(contact) == "pick b: CollisionError: the gripper touches b"
    other = errors.task_error("pick b", PlanningError("no path"))
    assert type(other) is TaskError and str(other) == "pick b: PlanningError: no path"
    again = errors.task_error("pick b", other)
    assert str(again) == str(other)
