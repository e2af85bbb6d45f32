"""The project's RRT-Connect and RRT compiled whole: ``plan(..., planner="rrt_connect_compiled")``.

:class:`CompiledRRTConnect` and :class:`CompiledRRT` are :class:`~rx200_opt.planning.rrt.RRTConnect`
and :class:`~rx200_opt.planning.rrt.RRT` with their iterations in numba
(:mod:`rx200_opt.planning.compiled_kernels`) on the checker's compiled collision core
(:meth:`~rx200_opt.collision.CollisionChecker.compiled_world`): no Python call per check, and each
extend walk certified by intervals rather than checked sample by sample. Their smoothing (Algorithm
2, vertex reduction, partial shortcuts) runs on the same core.

The same seed gives the same path as the Python planners where the algorithm is shared: the samples
are drawn from the same numpy generator stream (numba's ``uniform`` and ``random`` draw as numpy's
do), the nodes and walks are formed by the same arithmetic, and a walk stops at the same sample (the
certified intervals decide exactly what checking every sample decides). They differ where:

- a sample's pair is within the core's cushion (1e-5 m) of the margin: coal decides it in the
  Python planners, the compiled ones count it as blocked;
- the check counts differ (a certified interval is one check, not one per sample), so a check
  budget stops them at other iterations;
- RRT with several goals, and Algorithm 2's random waypoint pairs, draw integers, which numba
  draws differently from numpy;
- the smoothing re-aims no goal (``better_goal``), merges straight runs of waypoints first, tries
  only partial shortcuts that gain at least :data:`MIN_GAIN` of the length, and checks every
  motion of its result it has not checked on the way, so that ``plan()`` need not check the path
  again (``CompiledRRTConnect.smooth_checked``, shared by both compiled planners).
"""

from __future__ import annotations

import math
import time
from types import ModuleType

import numpy as np

from rx200_opt.errors import InputError
from rx200_opt.planning.base import PlanningTimeout, Problem, Solution
from rx200_opt.planning.budget import Budget
from rx200_opt.planning.checking import MotionChecker
from rx200_opt.planning.rrt import RRT, RRTConnect

__all__ = ["CompiledRRT", "CompiledRRTConnect", "compiled_smooth"]

#: Iterations per kernel call: between calls the wall-clock limit is looked at.
ITERATIONS_PER_CALL = 256

#: A check budget too large to reach (no budget).
NO_LIMIT = 2**62

#: A partial shortcut is tried only when it would shorten the path by this fraction of its length
#: at least: checking a free motion costs far more than a blocked one, and the many shortcuts that
#: would cut off little cost most of the smoothing's checks for little length.
MIN_GAIN = 0.03

#: The partial shortcuts stop after this many attempts in a row that shortened nothing.
MAX_EMPTY = 15


def _kernels() -> ModuleType:
    """The kernels' module, imported on first use (numba loads with it, not with ``import rx200_opt``)."""
    from rx200_opt.planning import compiled_kernels

    return compiled_kernels


def world_of(problem: Problem):
    """The compiled world of the problem's checker (an InputError when the checker has none)."""
    get = getattr(problem.checker, "compiled_world", None)
    if get is None:
        raise InputError(
            "the compiled planners need a CollisionChecker (with compiled_world()); "
            f"got {type(problem.checker).__name__}"
        )
    world = get()
    if not world.supported:
        raise InputError("the checker's model has a joint or shape the compiled core does not know; use 'rrt_connect'")
    return world


class _Trees:
    """Up to two trees' nodes, parents and roots in arrays the kernels fill (grown between calls)."""

    def __init__(self, roots: list[np.ndarray], cap: int = 1024) -> None:
        nq = roots[0].shape[1]
        self.X = np.empty((len(roots), cap, nq))  # the kernels write every node before they read it
        self.par = np.empty((len(roots), cap), dtype=np.int64)
        self.root = np.empty((len(roots), cap), dtype=np.int64)
        self.count = np.empty(len(roots), dtype=np.int64)
        for t, r in enumerate(roots):
            self.X[t, : len(r)] = r
            self.par[t, : len(r)] = -1
            self.root[t, : len(r)] = np.arange(len(r))
            self.count[t] = len(r)

    def grow(self) -> None:
        """Twice the room for every tree."""
        self.X = np.concatenate([self.X, np.empty_like(self.X)], axis=1)
        self.par = np.concatenate([self.par, np.empty_like(self.par)], axis=1)
        self.root = np.concatenate([self.root, np.empty_like(self.root)], axis=1)

    def branch(self, t: int, i: int) -> np.ndarray:
        """Configurations from tree ``t``'s root down to node ``i``."""
        return _kernels().branch(self.X[t], self.par[t], i)


def _run(loop, args_before: tuple, trees: _Trees, args_after: tuple, settings: np.ndarray, motion: MotionChecker,
         budget: Budget, limit_at: int, iterations_at: int) -> np.ndarray:  # fmt: skip
    """Call a planner loop until it solves or its budget is spent; its state (outcome, iterations, checks, a, b).

    Raises:
        PlanningTimeout: The budget (checks or seconds) is spent.
    """
    kernels = _kernels()
    state = np.zeros(5, dtype=np.int64)
    settings[iterations_at] = ITERATIONS_PER_CALL
    while True:
        left = budget.checks_left()
        settings[limit_at] = NO_LIMIT if left == math.inf else left
        state[2] = 0
        t0 = time.perf_counter()
        loop(*args_before, trees.X, trees.par, trees.root, trees.count, *args_after, settings, state)
        motion.seconds += time.perf_counter() - t0
        motion.checks += int(state[2])
        motion.calls += 1
        if state[0] == kernels.SOLVED:
            return state
        if state[0] == kernels.FULL:
            trees.grow()
        if budget.spent():
            raise PlanningTimeout(nodes=int(trees.count.sum()), iterations=int(state[1]))


def _direct(world, problem: Problem, motion: MotionChecker) -> int:
    """The goal the straight motion from the start reaches free (-1: none); its checks counted."""
    g, checks = _kernels().direct_goal(world.F, world.I, problem.start, problem.goals, motion.resolution)
    motion.checks += checks
    return g


def _room(problem: Problem, step: float) -> int:
    """Nodes one iteration can add to a tree at most (a walk across the whole joint box, twice)."""
    d = problem.upper - problem.lower
    return 2 * (math.ceil(math.sqrt(float(d.dot(d))) / step) + 2)


def compiled_smooth(motion: MotionChecker, world, waypoints: np.ndarray, rng: np.random.Generator, maxiter: int,
                    shorten: bool, iterations: int) -> tuple[np.ndarray, bool]:  # fmt: skip
    """Vertex reduction (``shorten``), Algorithm 2, partial shortcuts and reduction (``shorten``), on the compiled core.

    Returns:
        The path, and whether every sample of it every ``motion.resolution`` is free by the
        core's verdicts (each provably coal's; False: some motion was left NEAR or is blocked,
        the caller re-checks it with coal deciding).
    """
    kernels = _kernels()
    n, nq = waypoints.shape
    W = np.zeros((n + iterations + 2, nq))
    W[:n] = waypoints
    settings = np.array([motion.resolution, maxiter, float(shorten), iterations, MAX_EMPTY, 1e-3, MIN_GAIN])
    t0 = time.perf_counter()
    m, checks, checked = kernels.shortcut_path(world.F, world.I, rng, W, n, settings)
    motion.seconds += time.perf_counter() - t0
    motion.checks += int(checks)
    return W[:m].copy(), bool(checked)


class _CompiledSmoothing:
    """The compiled planners' smoothing: the shortcut smoother on the compiled core, for both loops."""

    def smooth(self, problem: Problem, motion: MotionChecker, waypoints: np.ndarray, rng: np.random.Generator,
               maxiter: int, shorten: bool, iterations: int) -> np.ndarray:  # fmt: skip
        """The compiled smoothing (:func:`compiled_smooth`)."""
        return compiled_smooth(motion, world_of(problem), waypoints, rng, maxiter, shorten, iterations)[0]

    def smooth_checked(self, problem: Problem, motion: MotionChecker, waypoints: np.ndarray,
                       rng: np.random.Generator, maxiter: int, shorten: bool,
                       iterations: int) -> tuple[np.ndarray, float | None]:  # fmt: skip
        """The compiled smoothing, and ``motion.resolution`` when it has checked every sample of the path."""
        W, checked = compiled_smooth(motion, world_of(problem), waypoints, rng, maxiter, shorten, iterations)
        return W, motion.resolution if checked else None


class CompiledRRTConnect(_CompiledSmoothing, RRTConnect):
    """:class:`~rx200_opt.planning.rrt.RRTConnect` (the same options), its loop compiled (module docstring)."""

    name = "rrt_connect_compiled"

    def _solve(self, problem: Problem, motion: MotionChecker, rng: np.random.Generator, budget: Budget) -> Solution:
        world, kernels = world_of(problem), _kernels()
        goals = problem.goals
        if self.direct:
            g = _direct(world, problem, motion)
            if g >= 0:
                return Solution(np.stack([problem.start, goals[g]]), nodes=1 + len(goals), iterations=0, goal_index=g)
        trees = _Trees([problem.start[None], goals])
        limits = np.stack([problem.lower, problem.upper])
        settings = np.array([self.step, self.reach, motion.resolution, 0.0, 0.0, _room(problem, self.step)])
        state = _run(
            kernels.rrt_connect_loop, (world.F, world.I, rng), trees, (limits,), settings, motion, budget, 4, 3
        )
        head = trees.branch(0, int(state[3]))
        tail = trees.branch(1, int(state[4]))[::-1]
        return Solution(np.concatenate([head, tail[1:]]), nodes=int(trees.count.sum()), iterations=int(state[1]),
                        goal_index=int(trees.root[1, int(state[4])]))  # fmt: skip


class CompiledRRT(_CompiledSmoothing, RRT):
    """:class:`~rx200_opt.planning.rrt.RRT` (the same options), its loop compiled (see the module docstring)."""

    name = "rrt_compiled"

    def solve(self, problem: Problem, motion: MotionChecker, rng: np.random.Generator, budget: Budget) -> Solution:
        """Grow the tree until a goal is reached or the budget is spent (checked before every iteration)."""
        world, kernels = world_of(problem), _kernels()
        goals = problem.goals
        if self.direct:
            g = _direct(world, problem, motion)
            if g >= 0:
                return Solution(np.stack([problem.start, goals[g]]), nodes=1, iterations=0, goal_index=g)
        trees = _Trees([problem.start[None]])
        limits = np.stack([problem.lower, problem.upper])
        settings = np.array([self.step, self.goal_bias, self.goal_tolerance, motion.resolution, 0.0, 0.0,
                             _room(problem, self.step)])  # fmt: skip
        state = _run(kernels.rrt_loop, (world.F, world.I, rng), trees, (limits, np.ascontiguousarray(goals)), settings,
                     motion, budget, 5, 4)  # fmt: skip
        node, g = int(state[3]), int(state[4])
        branch = trees.branch(0, node)
        if not np.array_equal(branch[-1], goals[g]):
            branch = np.concatenate([branch, goals[g][None]])
        return Solution(branch, nodes=int(trees.count[0]), iterations=int(state[1]), goal_index=g)
