"""The planner contract: a validated :class:`Problem` in, a :class:`Solution` out, and their results.

A planner is a :class:`Planner` subclass: options in its constructor, one :meth:`Planner.solve` per
query. :func:`~rx200_opt.planning.plan` builds the :class:`Problem` (start and goal checked
against the joint limits and the checker; a tool-pose goal becomes the set of its analytic IK
solutions), hands it to ``solve`` with a :class:`~rx200_opt.planning.checking.MotionChecker` that
counts the collision checks, a seeded generator and a :class:`~rx200_opt.planning.budget.Budget`,
then smooths the :class:`Solution` and re-checks it densely before it returns a :class:`Path`
(its :class:`PlanStats` say what was done). The project's planners
(:class:`~rx200_opt.planning.rrt.RRT`, :class:`~rx200_opt.planning.rrt.RRTConnect`) and OMPL's
keep this contract, and so must a user's (:mod:`rx200_opt.planning.registry`).
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from rx200_opt.errors import IKError, InputError, PlanningCollisionError, PlanningError
from rx200_opt.inputs import as_configurations, as_pose, as_scalar
from rx200_opt.planning.budget import Budget
from rx200_opt.planning.checking import (
    MotionChecker,
    path_length,
)

if TYPE_CHECKING:
    from rx200_opt.collision import CollisionChecker

#: Slack on the joint limits for start and goal [rad]: float noise from IK or a CSV round trip.
LIMIT_TOLERANCE = 1e-9


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class PlanStats:
    """What one planning call did.

    Attributes:
        planner: Planner name as asked for (``"rrt_connect"``, ``"ompl:RRTConnect"``, ...).
        seed: The random seed.
        time: Wall time of the whole call [s]: validation, planning, smoothing, final re-check.
        plan_time: Time the planner took to its first (raw) path [s].
        smooth_time: Time spent smoothing [s] (OMPL's simplifier and/or the project's smoothing).
        collision_checks: Configurations handed to the checker, all phases together.
        plan_checks: Of those, the ones the planner asked for until its first path.
        nodes: Configurations in the planner's tree(s) or roadmap when it stopped.
        iterations: Planner iterations (samples drawn), where the planner reports them.
        raw_length: Joint-space length of the planner's path [rad].
        smoothed_length: Length of the returned path [rad] (equal to ``raw_length`` without smoothing).
        raw_waypoints: Waypoints of the planner's path.
        waypoints: Waypoints of the returned path.
        goal_index: Which of ``Problem.goals`` the returned path ends on (smoothing may re-aim it).
        resolution: Largest joint-space step between checked configurations [rad].
        solved: Whether a path was found (False only in a :class:`NoPathError`).
        paths: Planner solutions smoothed and compared (1 + the restarts that finished in time);
            ``plan_time`` is the time to the first.
        plan_check_time: Of ``plan_time``, the wall time spent inside the collision checker [s]
            (``plan_check_time / plan_checks`` is the cost per check; the rest is the planner's
            own work and, for OMPL, the calls across the bindings).
        max_checks: The check budget asked for (None: none).
        time_limit: The wall-clock limit [s] (``math.inf``: none).
        stopped_by: What ended planning: ``"planner"`` (a path, or an anytime planner's cost
            threshold), ``"checks"`` (the check budget: an anytime planner's usual end, or a
            failure) or ``"time"`` (the wall clock).
        deterministic: Whether the seed alone decided the result: nothing was cut short by the wall
            clock and the planner times none of its own phases (OMPL's PRM does; see
            :data:`rx200_opt.planning.ompl_planners.TIMED`).
    """

    planner: str
    seed: int
    time: float
    plan_time: float
    smooth_time: float
    collision_checks: int
    plan_checks: int
    nodes: int
    iterations: int
    raw_length: float
    smoothed_length: float
    raw_waypoints: int
    waypoints: int
    goal_index: int
    resolution: float
    solved: bool = True
    paths: int = 1
    plan_check_time: float = 0.0
    max_checks: int | None = None
    time_limit: float = math.inf
    stopped_by: str = "planner"
    deterministic: bool = True


@dataclass(frozen=True)
class Path:
    """A collision-free joint-space path, re-checked at ``stats.resolution`` or finer.

    Attributes:
        waypoints: Configurations (K, 5) [rad], the start first and a goal last; consecutive ones
            are joined by straight joint-space motions.
        stats: How it was found.
        raw: The planner's path before smoothing (K', 5) [rad].
    """

    waypoints: np.ndarray
    stats: PlanStats
    raw: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        for name in ("waypoints", "raw"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def start(self) -> np.ndarray:
        """First configuration (5,) [rad]."""
        return self.waypoints[0]

    @property
    def goal(self) -> np.ndarray:
        """Last configuration (5,) [rad]."""
        return self.waypoints[-1]

    @property
    def length(self) -> float:
        """Joint-space length [rad]."""
        return path_length(self.waypoints)

    def __len__(self) -> int:
        return len(self.waypoints)


# --------------------------------------------------------------------------- problem
@dataclass(frozen=True)
class Problem:
    """A validated planning query; build it with :meth:`Problem.build`.

    Attributes:
        checker: The collision checker every motion is checked against.
        start: Start configuration (5,) [rad], inside the limits and collision-free.
        goals: Goal configurations (m, 5) [rad], each inside the limits and collision-free; the
            planner may end on any of them.
        lower: Lower joint limits (5,) [rad], from the checker's robot model.
        upper: Upper joint limits (5,) [rad].
        goal_pose: The tool pose (4, 4) the goals solve, or None for a configuration goal.
    """

    checker: object
    start: np.ndarray
    goals: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    goal_pose: np.ndarray | None = None

    @classmethod
    def build(cls, checker: CollisionChecker, start: npt.ArrayLike, goal: npt.ArrayLike) -> Problem:
        """Validate ``start`` and ``goal`` against the robot's limits and the checker.

        Args:
            checker: A :class:`~rx200_opt.collision.CollisionChecker` (anything with ``robot``,
                ``is_free``, ``are_free`` and ``contacts``).
            start: Start configuration (5,) [rad].
            goal: A configuration (5,), a set of alternative configurations (m, 5) [rad], or a tool
                pose (4, 4) in the world frame, which becomes its analytic IK solutions.

        Raises:
            InputError: A wrong shape or a non-finite value, or a checker without the needed methods.
            PlanningError: Start or goal outside the joint limits (naming joint, value and bound),
                in collision (naming the colliding pair), or a pose with no IK solution (the IK reason).
        """
        for attr in ("robot", "is_free", "are_free", "contacts"):
            if not hasattr(checker, attr):
                raise InputError(
                    f"checker must be a CollisionChecker (with robot, is_free, are_free, contacts); "
                    f"{type(checker).__name__} has no {attr!r}"
                )
        robot = checker.robot
        lower, upper = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
        names = tuple(robot.joint_names)
        S, batch = as_configurations(start, len(lower), "start")
        if batch:
            raise InputError(f"start must be one configuration of shape ({len(lower)},), got {S.shape}")
        q_start = _within_limits(S[0], lower, upper, names, "start")
        _collision_free(checker, q_start, "start")

        goal_pose = None
        try:
            shape = np.shape(goal)
        except ValueError:  # a ragged nest of lists: as_configurations says what is wrong
            shape = None
        if shape == (4, 4):
            goal_pose, goals = _pose_goals(checker, robot, as_pose(goal, "goal"))
        else:
            G, _ = as_configurations(goal, len(lower), "goal")
            if len(G) == 0:
                raise InputError(f"goal must hold at least one configuration, got shape {G.shape}")
            if np.any(G < lower - LIMIT_TOLERANCE) or np.any(G > upper + LIMIT_TOLERANCE):
                for g in G:  # the first goal outside: its joint, value and bound named
                    _within_limits(g, lower, upper, names, "goal")
            goals = np.clip(G, lower, upper)
            free = np.asarray(checker.are_free(goals), dtype=bool)
            if not free.any():
                _collision_free(checker, goals[0], "goal")
            goals = goals[free]
        return cls(checker, q_start, _distinct(goals), lower, upper, goal_pose)


def _distinct(goals: np.ndarray) -> np.ndarray:
    """``goals`` without the rows equal (to 1e-12 rad) to an earlier one: the same goal twice only slows a tree down."""
    if len(goals) < 2:
        return goals
    seen: set[tuple[float, ...]] = set()
    keep = []
    for i, row in enumerate(map(tuple, np.round(goals, 12).tolist())):
        if row not in seen:
            seen.add(row)
            keep.append(i)
    return goals if len(keep) == len(goals) else goals[keep]


def _within_limits(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, names, what: str) -> np.ndarray:
    """``q`` clipped into the limits when within LIMIT_TOLERANCE of them; PlanningError otherwise."""
    below = q < lower - LIMIT_TOLERANCE
    above = q > upper + LIMIT_TOLERANCE
    if below.any() or above.any():
        j = int(np.argmax(below | above))
        side, bound = ("lower", lower[j]) if below[j] else ("upper", upper[j])
        raise PlanningError(
            f"{what} configuration is outside the joint limits: {names[j]} = {q[j]:.6f} rad is beyond its "
            f"{side} limit {bound:.6f} rad (limits from the URDF: [{lower[j]:.6f}, {upper[j]:.6f}]); "
            f"bring it inside the limits"
        )
    return np.clip(q, lower, upper)


def _collision_free(checker, q: np.ndarray, what: str) -> None:
    if not checker.is_free(q):
        pairs = checker.contacts(q)
        named = ", ".join(f"{a} - {b}" for a, b in pairs) or "(the checker reports no pair)"
        raise PlanningCollisionError(
            f"{what} configuration {np.round(q, 4).tolist()} rad is in collision: {named}; "
            f"choose a free {what} or exclude the grasped block from the checker"
        )


def _pose_goals(checker, robot, T) -> tuple[np.ndarray, np.ndarray]:
    """The collision-free analytic IK solutions of tool pose ``T`` (m, 5)."""
    from rx200_opt import ik  # the inverse kinematics; imported late so planning loads without it

    try:
        solutions = ik.analytic(robot, T)
    except IKError as exc:
        raise PlanningError(f"goal pose is unreachable: {type(exc).__name__}: {exc}") from exc
    Q = np.array([s.q for s in solutions], dtype=float).reshape(-1, robot.nq)
    Q = np.clip(Q, robot.lower, robot.upper)
    if len(Q) == 0:
        raise PlanningError("goal pose has no IK solution inside the joint limits")
    free = np.asarray(checker.are_free(Q), dtype=bool)
    if not free.any():
        detail = "; ".join(
            f"solution {i} {np.round(q, 3).tolist()}: "
            + (", ".join(f"{a} - {b}" for a, b in checker.contacts(q)) or "collides")
            for i, q in enumerate(Q)
        )
        raise PlanningCollisionError(
            f"every IK solution of the goal pose is in collision ({detail}); "
            "move the goal or exclude the grasped block from the checker"
        )
    return np.asarray(T, dtype=float).copy(), Q[free]


# --------------------------------------------------------------------------- planners
@dataclass(frozen=True)
class Solution:
    """What :meth:`Planner.solve` returns: a path from the problem's start to one of its goals.

    Attributes:
        waypoints: Configurations (K, 5) [rad], K >= 2: ``problem.start`` first and
            ``problem.goals[goal_index]`` last (each within 1e-6 rad; ``plan()`` puts them exactly),
            every straight motion between consecutive ones free (checked through the ``motion``
            given to ``solve``; ``plan()`` re-checks them densely and refuses a path in collision).
        nodes: Configurations in the planner's tree(s) or roadmap when it stopped (statistics).
        iterations: Iterations (samples drawn) it made (statistics).
        goal_index: Which of ``problem.goals`` the path ends on.
        simplified: The planner's own shortened path (OMPL's simplifier), or None.
        simplify_time: Seconds of that simplification [s], counted in ``plan()``'s ``smooth_time``.
        simplify_checks: Configurations the simplifier checked, not counted as the planner's.
        simplify_check_time: Seconds of those checks [s].
    """

    waypoints: np.ndarray
    nodes: int
    iterations: int
    goal_index: int
    simplified: np.ndarray | None = None
    simplify_time: float = 0.0
    simplify_checks: int = 0
    simplify_check_time: float = 0.0


class PlanningTimeout(Exception):  # noqa: N818 (a signal of the contract, turned into NoPathError by plan())
    """Raised by :meth:`Planner.solve` when its budget is spent without a path; carries its counters.

    Args:
        nodes: Configurations in the planner's tree(s) when it stopped.
        iterations: Iterations it made.
        reason: What ended it, for the error message (``"budget spent"`` by default).
    """

    def __init__(self, nodes: int, iterations: int, reason: str = "budget spent") -> None:
        self.nodes = int(nodes)
        self.iterations = int(iterations)
        self.reason = reason
        super().__init__(reason)


class Planner(abc.ABC):
    """A path planner: options in the constructor, one :meth:`solve` per query.

    Subclass it (or :class:`~rx200_opt.planning.rrt.RRT`, :class:`~rx200_opt.planning.rrt.RRTConnect`)
    and implement :meth:`solve`; give the class to :func:`~rx200_opt.planning.registry.register_planner`,
    declare it as an entry point, or pass ``"module:Class"`` to ``plan()``. The constructor's keyword
    arguments are the options ``plan()`` and sweep files pass on; check them there (with
    :meth:`positive_option` and :meth:`fraction_option`, say) so that a bad value is refused before
    anything runs.

    Attributes:
        name: A short name for messages.
        deterministic: Whether the result depends on the seed and the budget alone. A planner
            keeps it True by drawing every random number from the ``rng`` given to :meth:`solve`,
            checking every motion through ``motion`` (which counts the checks the budget is
            measured in) and asking ``budget.spent()`` before every iteration; False if it times
            some of its own phases by the wall clock.
    """

    name: str = "planner"
    #: Whether the planner's result depends on its seed and budget alone (False: it times some of
    #: its own phases by the wall clock, whatever the budget).
    deterministic: bool = True

    @abc.abstractmethod
    def solve(self, problem: Problem, motion: MotionChecker, rng: np.random.Generator, budget: Budget) -> Solution:
        """Find a path from ``problem.start`` to any of ``problem.goals``.

        Args:
            problem: The validated query: start (5,), goals (m, 5), joint limits [rad], the checker.
            motion: The motion checks to use (``edge_is_free``, ``advance``, ``first_collision``,
                ``are_free``); they count what they check.
            rng: The seeded random generator: the only source of randomness.
            budget: When to give up: ask ``budget.spent()`` before every iteration.

        Returns:
            The path (see :class:`Solution`).

        Raises:
            PlanningTimeout: No path within the budget. Any other exception that is not a library
                error (:class:`~rx200_opt.errors.RX200Error`) becomes a
                :class:`~rx200_opt.errors.PlannerPluginError` naming the planner.
        """

    def smooth(self, problem: Problem, motion: MotionChecker, waypoints: np.ndarray, rng: np.random.Generator,
               maxiter: int, shorten: bool, iterations: int) -> np.ndarray | None:  # fmt: skip
        """The planner's own smoothing of one of its paths, or None for ``plan()``'s (the default).

        Called by ``plan()`` when smoothing is asked for, with its settings (Algorithm 2's
        ``maxiter``, ``shorten``, the partial shortcuts' ``iterations``); the path returned must
        keep the start and end on the same goal. ``plan()`` re-checks it like any other path.
        """
        return None

    def smooth_checked(self, problem: Problem, motion: MotionChecker, waypoints: np.ndarray,
                       rng: np.random.Generator, maxiter: int, shorten: bool,
                       iterations: int) -> tuple[np.ndarray | None, float | None]:  # fmt: skip
        """:meth:`smooth`, and the resolution [rad] at which every sample of its path is checked already.

        None (the default): not checked. ``plan()`` skips its re-check of the path only for the
        planners of this package (a plugin's paths are always re-checked), and only when that
        resolution is at least as fine as the re-check's.
        """
        return self.smooth(problem, motion, waypoints, rng, maxiter, shorten, iterations), None

    @staticmethod
    def positive_option(name: str, value: float, unit: str = "rad") -> float:
        """A planner setting that must be a finite number > 0 (an InputError otherwise)."""
        return as_scalar(value, name, positive=True, unit=unit)

    @staticmethod
    def fraction_option(name: str, value: float) -> float:
        """A planner setting that is a probability in [0, 1] (an InputError otherwise)."""
        return as_scalar(value, name, nonnegative=True, maximum=1.0, hint="it is a probability")
