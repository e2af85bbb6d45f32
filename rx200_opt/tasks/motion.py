"""Motions of the primitives: planned free-space moves and straight vertical lines, timed and played.

Every free-space move goes through :func:`rx200_opt.planning.plan` and :func:`rx200_opt.timing.time_path`;
the vertical approach, descent and lift of the report's grasp technique (section II.D.1) are straight
Cartesian lines turned into joint waypoints by the analytic IK, timed the same way. Everything is
validated against the planning checker (with its margin) before the world plays it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from rx200_opt import ik
from rx200_opt.errors import CollisionError, IKError, PlanningError, TaskError, TrajectoryError, task_error
from rx200_opt.planning import plan
from rx200_opt.planning.budget import as_max_checks
from rx200_opt.sim.base import SimulatedWorld, World, carried_load
from rx200_opt.sim.detector import Detector
from rx200_opt.sim.parameters import DEFAULT_PARAMETERS
from rx200_opt.tasks.belief import Belief, OracleBelief
from rx200_opt.timing import Limits, Method, Trajectory, time_path
from rx200_opt.timing.torques import torque_fractions

#: Largest distance of the tool from the straight line, between line waypoints [m].
LINE_TOLERANCE = 0.0005

#: Speed scale of the guarded descent (a fraction of every velocity, acceleration and jerk limit).
GUARDED_SPEED = 0.25

#: Collision checks a planned move may spend (:class:`Mover`'s default budget): about 1 s of planning
#: at the sweeps' reference cost per check (:data:`rx200_opt.bench.sweep.REFERENCE_CHECK_COST`),
#: counted instead of timed so that a task's outcome does not depend on the load of the machine.
MOVE_CHECKS = 300_000


@dataclass(frozen=True)
class Motion:
    """One motion the world played.

    Attributes:
        label: What it was (e.g. ``"pick red_1: descend"``).
        kind: ``"plan"`` (planner + timing) or ``"line"`` (straight tool line + timing).
        trajectory: The timed trajectory.
        planning_time: Computing time: IK, planning and timing, as the thread's CPU time [s] (so that a
            task's time budget and its outcome do not depend on the load of the machine).
        motion_time: Time the world played it [s] (shorter than the trajectory when a guard stopped it).
        stopped: Whether a guard stopped it.
        payload: Mass the controller believed it carried: the held block and its column [kg].
        torque_fraction: The peak over the joints of |servo torque| / limit along it, from the
            project's model with that payload (:func:`rx200_opt.timing.torques.torque_fractions`); NaN
            when the limits carry no dynamics.
        load: The believed payload and column (:meth:`Mover.load`), whether or not the timing used them.
    """

    label: str
    kind: str
    trajectory: Trajectory
    planning_time: float
    motion_time: float
    stopped: bool
    payload: float = 0.0
    torque_fraction: float = float("nan")
    load: tuple = field(default=(None, None), repr=False, compare=False)


class Mover:
    """Plans, times and plays motions in a world (:class:`~rx200_opt.sim.World`: kinematic or MuJoCo).

    Args:
        world: The world the motions play in (:class:`~rx200_opt.sim.World`).
        limits: Kinematic limits; :meth:`Limits.default` of the robot when None.
        planner: Planner name for :func:`~rx200_opt.planning.plan`; ``"rrt_connect_compiled"`` by
            default (the project's RRT-Connect compiled on the checker's compiled core,
            :mod:`rx200_opt.planning.compiled`).
        time_limit: Wall-clock planning limit per move [s]; None (default): none beside ``max_checks``.
        max_checks: Budget of collision checks per planned move (:func:`~rx200_opt.planning.plan`),
            so that a task's outcome depends on its seed only, not on the machine's speed or load;
            :data:`MOVE_CHECKS` by default, None for the wall-clock ``time_limit`` alone (1 s when
            that is None too).
        seed: Seed of the planners' seeds (each move draws the next one).
        method: Timing method of :func:`~rx200_opt.timing.time_path` for the planned moves
            (``"optimal"`` by default: the trajectory optimiser where it is faster, blended where
            not). Straight tool lines are timed ``"blended"`` through their line points when it is
            ``"optimal"`` (the optimiser would reshape them).
        belief: What the controller believes of the blocks (:mod:`~rx200_opt.tasks.belief`): its
            checker is the planning checker, its held block and riders the load. None: the oracle
            (:class:`~rx200_opt.tasks.belief.OracleBelief`, the world's truth-kept scene).

    Attributes:
        motions: Every motion played, in order.

    When the limits carry the servos' torque limits (:meth:`Limits.default` does), every motion is
    timed with the load the controller believes it carries (:meth:`load`): the held block where the
    planning scene holds it in the gripper, and a column's riders, whose acceleration limit then
    applies too (:class:`~rx200_opt.dynamics.Column`).

    While the world carries a column (:attr:`World.riders`), its riders are left out of the planning
    checker (the planning scene has one carried block); every timed motion is then checked with
    :meth:`World.rider_contacts` (riders against the board and the other blocks, true contact) before
    it is played, and raises :class:`~rx200_opt.errors.CollisionError` without moving anything; the
    playback checks the riders against the arm, sample by sample. A guarded motion is checked to its
    end, so a hit past the point where the guard would stop it is still refused (conservative).
    """

    def __init__(
        self,
        world: World,
        limits: Limits | None = None,
        planner: str = "rrt_connect_compiled",
        time_limit: float | None = None,
        max_checks: int | None = None,
        seed: int = 0,
        method: Method = "optimal",
        belief: Belief | None = None,
    ) -> None:
        self.world = world
        self.planner = planner
        self.time_limit = time_limit
        self.seed = seed
        self.method: Method = method
        self.motions: list[Motion] = []
        if belief is None:  # the oracle reads the world's truth: every world make_world makes has it
            truth = cast(SimulatedWorld, world)
            belief = OracleBelief(truth, Detector(), truth)
        self.belief: Belief = belief
        self.checker = belief.checker
        self.robot = world.robot
        self.limits: Limits = Limits.default(self.robot) if limits is None else limits
        self._rng = np.random.default_rng(seed)
        self.max_checks = as_max_checks(max_checks)  # a bad budget is refused here, before anything moves
        if self.max_checks is None and self.time_limit is None:
            self.max_checks = MOVE_CHECKS

    @property
    def planning_time(self) -> float:
        """Total computing time of the motions so far [s]."""
        return float(sum(m.planning_time for m in self.motions))

    @property
    def motion_time(self) -> float:
        """Total played time of the motions so far [s]."""
        return float(sum(m.motion_time for m in self.motions))

    def load(self):
        """The payload and column (:func:`~rx200_opt.sim.base.carried_load`) the controller believes it carries."""
        p = getattr(self.world, "params", DEFAULT_PARAMETERS)
        return carried_load(self.robot, self.belief.scene, tuple(self.belief.riders), self.world.q, p.block_density,
                            p.block_friction[0])  # fmt: skip

    def _loaded(self, limits: Limits) -> Limits:
        """``limits`` with the load carried now, if they check torques."""
        if limits.dynamics is None:
            return limits
        return limits.with_payload(*self.load())

    def _time(self, waypoints: np.ndarray, limits: Limits, line: bool = False) -> Trajectory:
        """Time ``waypoints`` with :attr:`method`; if that fails validation, rest-to-rest on the same path.

        Rest-to-rest stays on the checked straight segments, so it is the fallback when a blended
        corridor does not validate. The limits get the load carried now (:meth:`load`).
        """
        limits = self._loaded(limits)
        method = "blended" if line and self.method == "optimal" else self.method
        try:
            return time_path(waypoints, limits, method=method, checker=self.checker)
        except TrajectoryError:
            if method == "rest":
                raise
        return time_path(waypoints, limits, method="rest", checker=self.checker)

    def _play(
        self,
        label: str,
        kind: str,
        traj: Trajectory,
        planning_time: float,
        exclude_world: Iterable[str],
        guard: Callable[[np.ndarray], bool] | None,
    ) -> Motion:
        exclude_world = tuple(exclude_world)
        if self.belief.riders:
            # the planning checker holds one carried block, so the column's riders are checked here,
            # before anything moves, on the samples the playback will check (the same true-contact test)
            t0 = time.thread_time()
            n = max(2, int(np.ceil(traj.duration * self.world.rate)) + 1)
            ts = np.linspace(0.0, traj.duration, n)
            hit = self.world.rider_contacts(np.asarray(traj.sample(ts)[0]).reshape(n, -1), exclude_world)
            planning_time += time.thread_time() - t0
            if hit is not None:
                i, a, b = hit
                raise CollisionError(
                    f"{label}: the planned motion carries the column into a collision: {a!r} touches {b!r} "
                    f"at t = {ts[i]:.3f} s of {traj.duration:.3f} s (nothing moved); plan the column around it"
                )
        load = self.load()
        dyn = None if self.limits.dynamics is None else self.limits.with_payload(*load).dynamics
        fraction = float("nan") if dyn is None else float(torque_fractions(traj, dyn).max())
        ex = self.world.execute(traj, exclude=exclude_world, guard=guard, label=label, kind=kind)
        m = Motion(label, kind, traj, planning_time, ex.duration, ex.stopped, load[0].mass, fraction, load)
        self.motions.append(m)
        return m

    def move_to(self, q_goal: np.ndarray, label: str, exclude: Iterable[str] = ()) -> Motion:
        """Plan a free-space move from the arm's configuration to ``q_goal``, time it and play it.

        Args:
            q_goal: Goal configuration (5,) [rad].
            label: What the move is, for messages.
            exclude: Blocks left out of the planning checks and the playback.

        Raises:
            TaskError: No path, or the path cannot be timed; the message names the move.
        """
        exclude = tuple(exclude)
        t0 = time.thread_time()
        try:
            with self.checker.excluding(*exclude, *self.belief.riders):
                if np.allclose(self.world.q, q_goal, atol=1e-9):
                    waypoints = np.array([self.world.q, q_goal])
                else:
                    seed = int(self._rng.integers(2**31 - 1))
                    path = plan(self.checker, self.world.q, q_goal, planner=self.planner, time_limit=self.time_limit,
                                seed=seed, max_checks=self.max_checks)  # fmt: skip
                    waypoints = path.waypoints
                traj = self._time(waypoints, self.limits)
        except (PlanningError, TrajectoryError) as exc:
            raise task_error(label, exc) from exc
        return self._play(label, "plan", traj, time.thread_time() - t0, exclude, None)

    def line_waypoints(self, T_goal: np.ndarray) -> np.ndarray:
        """Joint waypoints (K, 5) [rad] that keep the tool on the straight line to ``T_goal``.

        The line keeps the current orientation; its points are solved by the analytic IK on the
        branch nearest the previous point, and the line is split until every joint-space segment's
        midpoint lies within :data:`LINE_TOLERANCE` of the line.

        Raises:
            TaskError: A point of the line is out of reach.
        """
        robot = self.robot
        q_start = self.world.q.copy()
        T0 = robot.fk(q_start)
        p0, p1 = T0[:3, 3], np.asarray(T_goal, dtype=float)[:3, 3]

        def solve(s: float, q_ref: np.ndarray) -> np.ndarray:
            T = T0.copy()
            T[:3, 3] = p0 + s * (p1 - p0)
            sols = ik.analytic(robot, T, q0=q_ref)
            return min((x.q for x in sols), key=lambda q: float(np.sum((q - q_ref) ** 2)))

        def off_line(q: np.ndarray) -> float:
            p = robot.fk(q)[:3, 3]
            d = p1 - p0
            s = np.clip((p - p0) @ d / max(d @ d, 1e-18), 0.0, 1.0)
            return float(np.linalg.norm(p - (p0 + s * d)))

        try:
            q_end = solve(1.0, q_start)
            points = [(0.0, q_start), (1.0, q_end)]
            k = 0
            while k < len(points) - 1 and len(points) < 200:
                (s_a, q_a), (s_b, q_b) = points[k], points[k + 1]
                if off_line(0.5 * (q_a + q_b)) > LINE_TOLERANCE:
                    s_m = 0.5 * (s_a + s_b)
                    points.insert(k + 1, (s_m, solve(s_m, q_a)))
                else:
                    k += 1
        except IKError as exc:
            raise TaskError(f"the straight line to {np.round(p1, 4).tolist()} m leaves the workspace: {exc}") from exc
        return np.array([q for _, q in points])

    def line(
        self,
        T_goal: np.ndarray,
        label: str,
        exclude: Iterable[str] = (),
        exclude_world: Iterable[str] | None = None,
        guard: Callable[[np.ndarray], bool] | None = None,
        slow: bool = False,
        check: bool = True,
    ) -> Motion:
        """Move the tool on a straight line to ``T_goal``'s position (orientation kept), and play it.

        Args:
            T_goal: Goal tool pose (4, 4); only its position is used [m].
            label: What the move is, for messages.
            exclude: Blocks left out of the planning checks.
            exclude_world: Blocks left out of the playback checks (``exclude`` when None).
            guard: Stop condition of a guarded move, checked at every playback sample.
            slow: Run at :data:`GUARDED_SPEED` of the limits (the guarded part of a descent).
            check: Validate the trajectory against the planning checker; False only for a physical
                world's guarded descent, whose goal goes on below the support it stops on.

        Raises:
            TaskError: The line leaves the workspace or cannot be timed collision-free.
        """
        exclude = tuple(exclude)
        t0 = time.thread_time()
        try:
            waypoints = self.line_waypoints(T_goal)
            limits = self.limits.scaled(GUARDED_SPEED) if slow else self.limits
            if check:
                with self.checker.excluding(*exclude, *self.belief.riders):
                    traj = self._time(waypoints, limits, line=True)
            else:
                traj = time_path(waypoints, limits, method="rest")
        except TaskError as exc:
            raise task_error(label, exc) from exc
        except TrajectoryError as exc:
            raise task_error(label, exc) from exc
        world_ex = exclude if exclude_world is None else tuple(exclude_world)
        return self._play(label, "line", traj, time.thread_time() - t0, world_ex, guard)

    def guarded_path(
        self, waypoints: np.ndarray, label: str, guard: Callable[[np.ndarray], bool], exclude_world: Iterable[str] = ()
    ) -> Motion:
        """Play joint waypoints (K, 5) [rad] from the arm's configuration, slowly, until ``guard`` holds.

        For a physical world's guarded press (:func:`rx200_opt.tasks.primitives.place`): the goals
        go on past the support the arm stops on, so the path is not checked against the planning
        scene. Timed rest to rest through each waypoint at :data:`GUARDED_SPEED` of the limits.

        Raises:
            TaskError: The path cannot be timed.
        """
        t0 = time.thread_time()
        W = np.vstack([self.world.q, np.asarray(waypoints, dtype=float)])
        try:
            traj = time_path(W, self.limits.scaled(GUARDED_SPEED), method="rest")
        except TrajectoryError as exc:
            raise task_error(label, exc) from exc
        return self._play(label, "line", traj, time.thread_time() - t0, tuple(exclude_world), guard)

    def joint_move(self, q_goal: np.ndarray, label: str, exclude: Iterable[str] = ()) -> Motion:
        """A straight joint-space move to ``q_goal`` (no planner: for short, known-free moves).

        Raises:
            TaskError: The move cannot be timed collision-free.
        """
        exclude = tuple(exclude)
        t0 = time.thread_time()
        try:
            with self.checker.excluding(*exclude, *self.belief.riders):
                traj = time_path(
                    np.array([self.world.q, q_goal]), self._loaded(self.limits), method=self.method,
                    checker=self.checker,
                )  # fmt: skip
        except TrajectoryError as exc:
            raise task_error(label, exc) from exc
        return self._play(label, "line", traj, time.thread_time() - t0, exclude, None)
