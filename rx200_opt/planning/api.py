"""``plan()``: one planning call, from a start and a goal to a smoothed, re-checked :class:`Path`.

``plan(checker, start, goal, planner="rrt_connect", time_limit=None, seed=0, max_checks=None, **options)``
builds the problem (:meth:`~rx200_opt.planning.base.Problem.build`), makes the planner by name
(:func:`~rx200_opt.planning.registry.make_planner`), runs it, checks its answer against the
contract (:class:`~rx200_opt.planning.base.Solution`), smooths it (report Algorithm 2 and further
shortening) and re-checks the final path densely against the same checker. Whatever goes wrong
raises a :class:`~rx200_opt.errors.PlanningError` that names the joint, the colliding pair, the IK
reason or the planner; no path within the budget raises its subclass
:class:`~rx200_opt.errors.NoPathError` with the planner's statistics.

The budget (:mod:`rx200_opt.planning.budget`) is wall-clock seconds (``time_limit``, 1 s by default:
what lab scripts use), a number of collision checks (``max_checks``: the same seed then gives the
same result on any machine, however loaded), or both (whichever ends first; ``time_limit`` is then a
safety net, and ``path.stats.deterministic`` says whether it cut anything short).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from rx200_opt.errors import InputError, NoPathError, PlannerPluginError, PlanningError, RX200Error
from rx200_opt.planning import recording
from rx200_opt.planning.base import Path, Planner, PlanningTimeout, PlanStats, Problem, Solution
from rx200_opt.planning.budget import Budget, as_max_checks
from rx200_opt.planning.checking import MotionChecker, path_length
from rx200_opt.planning.options import PlanOptions
from rx200_opt.planning.registry import make_planner
from rx200_opt.planning.smoothing import smooth

if TYPE_CHECKING:
    from rx200_opt.collision import CollisionChecker

#: How far a planner's first and last waypoints may lie from the start and its goal [rad].
ENDPOINT_TOLERANCE = 1e-6


def plan(
    checker: CollisionChecker,
    start: npt.ArrayLike,
    goal: npt.ArrayLike,
    planner: str = "rrt_connect",
    time_limit: float | None = None,
    seed: int = 0,
    max_checks: int | None = None,
    **options: Any,
) -> Path:
    """Plan a collision-free joint-space path from ``start`` to ``goal``.

    Args:
        checker: The :class:`~rx200_opt.collision.CollisionChecker` of the robot and scene.
        start: Start configuration (5,) [rad].
        goal: Goal configuration (5,), alternatives (m, 5) [rad], or a tool pose (4, 4) whose
            analytic IK solutions are all goals.
        planner: ``"rrt"`` (the report's), ``"rrt_connect"`` (default), ``"ompl:NAME"`` for any
            OMPL geometric planner (``"ompl:RRTConnect"``, ``"ompl:BITstar"``, ...), a registered
            or installed planner's name, or ``"module:Class"`` (:mod:`rx200_opt.planning.registry`).
        time_limit: Wall-clock planning limit [s] (smoothing and the re-check come on top). None:
            1 s without ``max_checks``, no wall-clock limit with it. What a planner finds within a
            wall-clock limit depends on the machine's speed and load.
        seed: Random seed; with a ``max_checks`` budget (or a planner that ends on its own before
            ``time_limit``) the same seed gives the same path on every machine.
        max_checks: Budget of collision checks (configurations handed to the checker) for
            planning, restarts included; smoothing and the re-check come on top. The planner stops
            at the first iteration that starts with the budget spent, so the result depends only on
            the seed. Anytime planners (``ompl:RRTstar``, ``ompl:BITstar``, ...) use all of it.
        **options: ``plan()`` options (:class:`~rx200_opt.planning.options.PlanOptions`:
            ``resolution``, ``smooth``, ``maxiter``, ``shorten``, ``shortcut_iterations``,
            ``check_resolution``, ``restarts``) and the planner's own (``step``, ``goal_bias``, ... ;
            for OMPL ``simplify``, ``cost_threshold``, ``range``, ``motions``).

    Returns:
        The path, re-checked at ``check_resolution``; ``path.stats`` has the figures.

    Raises:
        InputError: Bad arguments.
        PlanningError: Invalid start or goal (see :meth:`Problem.build`), or a path that failed the
            final re-check.
        PlannerPluginError: A planner that does not load, is not a Planner, raised something else
            than a library error, or returned a path that is not an answer (naming it).
        NoPathError: No path within the budget; its ``stats`` has the planner's statistics
            (``stats.stopped_by`` says which limit ended it).
    """
    t0 = time.perf_counter()
    opts = PlanOptions.take(options)
    max_checks, time_limit, seed = _budget_arguments(time_limit, max_checks, seed)
    solver = make_planner(planner, **options)
    problem = Problem.build(checker, start, goal)
    recording.notify(problem, planner, time_limit, seed)
    motion = MotionChecker(checker, opts.resolution)
    call = _Call(planner, solver, problem, motion, np.random.default_rng(seed), opts, seed, t0)
    call.t_plan = time.perf_counter()
    call.budget = Budget(motion, max_checks, time_limit)
    call.limits = {"max_checks": max_checks, "time_limit": float(time_limit)}
    return call.run()


def _budget_arguments(time_limit: float | None, max_checks: int | None, seed: int) -> tuple[int | None, float, int]:
    """The budget and the seed, validated: (max_checks, time_limit [s], seed)."""
    max_checks = as_max_checks(max_checks)
    if time_limit is None:
        time_limit = 1.0 if max_checks is None else math.inf
    elif not (isinstance(time_limit, float) and time_limit == math.inf):  # inf: no wall-clock limit
        time_limit = Planner.positive_option("time_limit", time_limit, unit="s")
    elif max_checks is None:
        raise InputError(
            "time_limit = inf needs a check budget: without max_checks a planner that finds no path would never "
            "stop; pass max_checks=N, or a finite time_limit"
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    return max_checks, time_limit, int(seed)


@dataclass
class _Call:
    """The state of one ``plan()`` call: the planner, the problem, the checks and the budget."""

    planner: str
    solver: Planner
    problem: Problem
    motion: MotionChecker
    rng: np.random.Generator
    opts: PlanOptions
    seed: int
    t0: float
    t_plan: float = 0.0
    budget: Budget = field(default=None)  # type: ignore[assignment]
    limits: dict = field(default_factory=dict)

    def run(self) -> Path:
        """Plan, smooth, restart within the budget, and return the shortest path found."""
        sol = self._first()
        motion = self.motion
        plan_time = time.perf_counter() - self.t_plan - sol.simplify_time
        plan_checks = motion.checks - sol.simplify_checks
        plan_check_time = motion.seconds - sol.simplify_check_time
        t_smooth = time.perf_counter()
        raw, W = self._finish(sol)
        smooth_time = time.perf_counter() - t_smooth + sol.simplify_time
        # Restarts: more independent solutions within the budget, each smoothed; keep the shortest.
        paths = 1
        for _ in range(self.opts.restarts):
            if self.budget.spent():
                break
            try:
                more = self._solve()
            except PlanningTimeout:
                break
            paths += 1
            t_more = time.perf_counter()
            raw2, W2 = self._finish(more)
            smooth_time += time.perf_counter() - t_more + more.simplify_time
            if path_length(W2) < path_length(W):
                raw, W = raw2, W2
        stats = self._stats(
            plan_time=plan_time,
            smooth_time=smooth_time,
            collision_checks=motion.checks,
            plan_checks=plan_checks,
            nodes=sol.nodes,
            iterations=sol.iterations,
            raw_length=path_length(raw),
            smoothed_length=path_length(W),
            raw_waypoints=len(raw),
            waypoints=len(W),
            goal_index=int(np.argmin(np.linalg.norm(self.problem.goals - W[-1], axis=1))),
            paths=paths,
            plan_check_time=plan_check_time,
        )
        return Path(W, stats, raw)

    def _stats(self, **figures) -> PlanStats:
        return PlanStats(
            planner=self.planner,
            seed=self.seed,
            time=time.perf_counter() - self.t0,
            resolution=self.opts.resolution,
            **figures,
            **self.limits,
            stopped_by=self.budget.stopped_by,
            deterministic=self.budget.deterministic and self.solver.deterministic,
        )

    def _solve(self) -> Solution:
        """The planner's answer, checked against the contract; PlannerPluginError for what breaks it."""
        try:
            sol = self.solver.solve(self.problem, self.motion, self.rng, self.budget)
        except (PlanningTimeout, RX200Error):
            raise
        except Exception as exc:
            raise PlannerPluginError(
                f"planner {self.planner!r}: solve raised {type(exc).__name__}: {exc}; a planner raises "
                "PlanningTimeout when its budget is spent, and nothing else",
                self.planner,
            ) from exc
        return checked_solution(sol, self.problem, self.planner)

    def _first(self) -> Solution:
        """The first solution; NoPathError with the planner's statistics when the budget ends first."""
        try:
            return self._solve()
        except PlanningTimeout as exc:
            elapsed = time.perf_counter() - self.t_plan
            motion, budget = self.motion, self.budget
            stats = self._stats(plan_time=elapsed, smooth_time=0.0, collision_checks=motion.checks,
                                plan_checks=motion.checks, nodes=exc.nodes, iterations=exc.iterations,
                                raw_length=math.nan, smoothed_length=math.nan, raw_waypoints=0, waypoints=0,
                                goal_index=-1, solved=False, plan_check_time=motion.seconds)  # fmt: skip
            max_checks, time_limit = self.limits["max_checks"], self.limits["time_limit"]
            ended = (
                f"check budget of {max_checks} spent" if budget.stopped_by == "checks"
                else f"time limit {time_limit} s reached" if budget.stopped_by == "time" else exc.reason
            )  # fmt: skip
            raise NoPathError(
                f"{self.planner} found no path in {elapsed:.3f} s ({ended}; {exc.reason}): "
                f"{exc.nodes} nodes, {exc.iterations} iterations, {motion.checks} collision checks; "
                f"raise {'max_checks' if budget.stopped_by == 'checks' else 'time_limit'}, try another seed or "
                "planner, or clear the way",
                stats,
            ) from None

    def _finish(self, sol: Solution) -> tuple[np.ndarray, np.ndarray]:
        """Smooth one solution and re-check it densely: (raw, returned) waypoints.

        The re-check falls back from the smoothed path to the planner's own simplified path and then
        to its raw path; a path failing the re-check is never returned.

        Raises:
            PlanningError: Even the raw path fails the re-check (a PlannerPluginError for a planner
                not of the project, naming it).
        """
        problem, motion, opts = self.problem, self.motion, self.opts
        raw = np.array(sol.waypoints, dtype=float)
        # Start and goal exactly as validated, whatever rounding the planner did.
        raw[0], raw[-1] = problem.start, problem.goals[sol.goal_index]
        base = raw
        if sol.simplified is not None:
            base = np.array(sol.simplified, dtype=float)
            base[0], base[-1] = raw[0], raw[-1]
        own, checked_at = None, None
        if opts.smooth:
            own, checked_at = self.solver.smooth_checked(problem, motion, base, self.rng, opts.maxiter, opts.shorten,
                                                         opts.shortcut_iterations)  # fmt: skip
        smoothed = own if own is not None else smooth_path(motion, base, self.rng, opts, problem.goals)
        if own is not None and checked_at is not None and checked_at <= opts.check_resolution and self._own():
            return raw, smoothed  # every sample of it checked at the re-check's resolution already
        candidates = [smoothed] + ([base] if base is not smoothed else []) + ([raw] if raw is not base else [])
        refused: list[tuple[np.ndarray, int]] = []  # (path, its first segment in collision), in order
        for i, W in enumerate(candidates):
            ok, bad = motion.path_is_free(W, opts.check_resolution)
            if ok:
                return raw, W
            refused.append((W, bad))
            if i == 0 and opts.smooth and opts.check_resolution < motion.resolution:
                # A shortcut passed the coarse checks but not the final one: smooth again, checking every
                # shortcut at the final resolution (slower, so only on this rare path), before falling
                # back to the planner's unsmoothed path.
                fine = MotionChecker(motion.checker, opts.check_resolution)
                W = smooth_path(fine, base, self.rng, opts, problem.goals)
                if fine.path_is_free(W, opts.check_resolution)[0]:
                    return raw, W
        W, bad = refused[0]
        message = (
            f"{self.planner} returned a path whose segment {bad} ({np.round(W[bad], 4).tolist()} -> "
            f"{np.round(W[bad + 1], 4).tolist()} rad) collides when re-checked every {opts.check_resolution} rad; "
            "the path was discarded: plan with a finer resolution"
        )
        if self._own():
            raise PlanningError(message)  # the project's planners check at the resolution asked for
        raise PlannerPluginError(f"{message}, or check every motion through the MotionChecker given", self.planner)

    def _own(self) -> bool:
        """Whether the planner is one of this package's (not a plugin)."""
        return type(self.solver).__module__.startswith("rx200_opt.")


def checked_solution(sol: object, problem: Problem, planner: str) -> Solution:
    """``sol`` if it keeps the :class:`~rx200_opt.planning.base.Solution` contract for ``problem``.

    Raises:
        PlannerPluginError: Not a Solution, waypoints not (K >= 2, n) finite numbers, a goal index
            out of range, or a path that does not run from the start to that goal (naming ``planner``).
    """

    def refuse(what: str) -> PlannerPluginError:
        return PlannerPluginError(f"planner {planner!r} returned {what}; see rx200_opt.planning.Solution", planner)

    if not isinstance(sol, Solution):
        raise refuse(f"a {type(sol).__name__}, not a Solution")
    try:
        W = np.asarray(sol.waypoints, dtype=np.float64)
    except (TypeError, ValueError):
        raise refuse("waypoints that are not numbers") from None
    n = problem.start.shape[0]
    if W.ndim != 2 or W.shape[0] < 2 or W.shape[1] != n or not np.all(np.isfinite(W)):
        raise refuse(f"waypoints of shape {W.shape} (or with NaN / inf), not finite (K >= 2, {n})")
    g = sol.goal_index
    if isinstance(g, bool) or not isinstance(g, int | np.integer) or not 0 <= g < len(problem.goals):
        raise refuse(f"goal_index {g!r}, not one of the problem's {len(problem.goals)} goals")
    if np.max(np.abs(W[0] - problem.start)) > ENDPOINT_TOLERANCE:
        raise refuse(f"a path that starts at {np.round(W[0], 4).tolist()}, not at the start")
    if np.max(np.abs(W[-1] - problem.goals[g])) > ENDPOINT_TOLERANCE:
        raise refuse(f"a path that ends at {np.round(W[-1], 4).tolist()}, not at goal {g}")
    return sol


def smooth_path(
    motion: MotionChecker, raw: np.ndarray, rng: np.random.Generator, opts: PlanOptions, goals: np.ndarray | None
) -> np.ndarray:
    """The smoothing ``plan()`` applies (``raw`` itself when ``opts.smooth`` is False)."""
    if not opts.smooth:
        return raw
    return smooth(motion, raw, rng, maxiter=opts.maxiter, shorten=opts.shorten,
                  iterations=opts.shortcut_iterations, goals=goals)  # fmt: skip
