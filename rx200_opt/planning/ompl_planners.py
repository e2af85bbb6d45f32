"""OMPL's geometric planners on the project's collision checker: ``plan(..., planner="ompl:NAME")``.

Any planner class of ``ompl.geometric`` (OMPL 2, nanobind bindings) is available by its class name:
``RRT``, ``RRTConnect``, ``RRTstar``, ``BITstar``, ``PRM``, ``KPIECE1``, ... The joint space is an
``ompl.base.RealVectorStateSpace`` bounded by the URDF limits, with the checker's ``is_free`` as the
state validity checker. Two OMPL pitfalls are handled here:

- OMPL's motion-check resolution is a *fraction of the space's maximum extent*, not radians; it is
  set to ``resolution / extent`` so that OMPL checks a motion every ``resolution`` rad of Euclidean
  joint-space distance, exactly like the project's planners.
- Anytime planners (RRT*, BIT*, PRM, ...) use their whole budget unless the objective has a cost
  threshold: pass ``cost_threshold`` [rad] to let them stop at a good-enough path, or they get the
  time limit.

OMPL's log output is switched off while it runs (and restored after), and no OMPL object outlives a
call, so Python exits without nanobind's "leaked instances" warnings.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator

import numpy as np

from rx200_opt.errors import InputError
from rx200_opt.planning.base import Planner, PlanningTimeout, Problem, Solution
from rx200_opt.planning.checking import MotionChecker, path_length

#: Planners that keep improving their path until the time limit or a cost threshold.
ANYTIME = frozenset({"RRTstar", "InformedRRTstar", "SORRTstar", "BITstar", "PRM", "PRMstar", "AORRTC"})

#: Roadmap planners whose ``solve`` runs two threads that both call the (Python) validity checker:
#: they deadlock with the bindings' GIL handling, so the query runs in Python (see ``_roadmap_solve``).
ROADMAP = frozenset({"PRM", "PRMstar"})

#: Planners whose ``getPlannerData`` leaves OMPL objects alive until exit (measured with OMPL 2.0.1:
#: BITstar's keeps its SpaceInformation, reported by nanobind as leaked); their node count is -1.
NO_PLANNER_DATA = frozenset({"BITstar"})


def _ompl():
    """Import OMPL late: ``import rx200_opt`` stays fast and works where OMPL is missing."""
    import ompl.base as ob
    import ompl.geometric as og
    import ompl.util as ou

    return ob, og, ou


def available_ompl_planners() -> list[str]:
    """Class names of every geometric planner the installed OMPL bindings expose."""
    ob, og, _ = _ompl()
    return sorted(n for n in dir(og) if isinstance(getattr(og, n), type) and issubclass(getattr(og, n), ob.Planner))


@contextlib.contextmanager
def quiet_ompl() -> Iterator[None]:
    """Silence OMPL's console log (it would print INFO lines and seed warnings) inside the block."""
    _, _, ou = _ompl()
    previous = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        yield
    finally:
        ou.setLogLevel(previous)


class OMPLPlanner(Planner):
    """An OMPL geometric planner by class name, on the project's checker.

    Args:
        name: OMPL class name (``"RRTConnect"``, ``"BITstar"``, ...).
        simplify: Run OMPL's own path simplification (``SimpleSetup.simplifySolution``) after the
            planner; ``plan()`` then smooths (if asked) the simplified path, and reports the
            planner's raw path length as ``raw_length``. Pass ``smooth=False`` to ``plan()`` for
            OMPL's simplification alone.
        simplify_time: Budget of the simplification [s]; None runs it until it stops improving
            (OMPL's ``simplifyMax``).
        cost_threshold: For anytime planners, a path length [rad] at which to stop early; None lets
            them use the whole time limit.
        range: The planner's maximum motion length [rad] (``setRange``), where it has one; None keeps
            OMPL's default (a fifth of the space's extent).
        batched_motions: Check each motion with the project's batched edge check (one checker call
            per motion) instead of OMPL's state-by-state discrete motion validator.
        settings: Other planner settings by their OMPL setter name without ``set``, e.g.
            ``{"GoalBias": 0.1}`` calls ``planner.setGoalBias(0.1)``.

    Raises:
        InputError: An unknown planner name (the message lists the available ones) or setting.
    """

    name = "ompl"

    def __init__(
        self,
        name: str,
        simplify: bool = False,
        simplify_time: float | None = None,
        cost_threshold: float | None = None,
        range: float | None = None,
        batched_motions: bool = False,
        settings: dict | None = None,
    ) -> None:
        available = available_ompl_planners()
        if name not in available:
            raise InputError(
                f"OMPL planner {name!r} is not in the installed OMPL bindings; available: {', '.join(available)}"
            )
        self.planner_class = name
        self.name = f"ompl:{name}"
        self.simplify = bool(simplify)
        self.simplify_time = None if simplify_time is None else self._positive("simplify_time", simplify_time, unit="s")
        self.cost_threshold = None if cost_threshold is None else self._positive("cost_threshold", cost_threshold)
        self.range = None if range is None else self._positive("range", range)
        self.batched_motions = bool(batched_motions)
        if settings is not None and not isinstance(settings, dict):
            raise InputError(f"settings must be a dict of OMPL setter names to values, got {type(settings).__name__}")
        self.settings = dict(settings or {})
        _, og, _ = _ompl()
        for key in self.settings:
            if not hasattr(getattr(og, name), f"set{key}"):
                raise InputError(f"OMPL {name} has no setting {key!r} (no method set{key})")

    def solve(self, problem: Problem, motion: MotionChecker, rng: np.random.Generator, deadline: float) -> Solution:
        """Run the OMPL planner until an exact solution or ``deadline`` (``time.perf_counter``)."""
        ob, og, ou = _ompl()
        with quiet_ompl():
            # OMPL seeds every RNG it creates from one seed generator: reseed it before building.
            ou.RNG.setSeed(int(rng.integers(1, 2**31 - 1)))
            result = self._solve(ob, og, problem, motion, deadline)
        # Raised here, not inside _solve: a traceback holding _solve's frame would keep its OMPL
        # objects alive (and reported as leaked at exit) for as long as the exception is kept.
        if isinstance(result, PlanningTimeout):
            raise result
        return result

    def _solve(self, ob, og, problem: Problem, motion: MotionChecker, deadline: float) -> Solution | PlanningTimeout:
        dim = len(problem.lower)
        space = ob.RealVectorStateSpace(dim)
        bounds = ob.RealVectorBounds(dim)
        for i in range(dim):
            bounds.setLow(i, float(problem.lower[i]))
            bounds.setHigh(i, float(problem.upper[i]))
        space.setBounds(bounds)
        si = ob.SpaceInformation(space)
        is_free = problem.checker.is_free

        # The callables capture only the project's objects, never an OMPL one (that would be a
        # reference cycle through the bindings, reported as leaked at exit).
        def valid(state) -> bool:
            motion.checks += 1
            motion.calls += 1
            return bool(is_free(np.array(state[0:dim])))

        si.setStateValidityChecker(valid)
        si.setStateValidityCheckingResolution(motion.resolution / si.getMaximumExtent())
        if self.batched_motions:
            si.setMotionValidator(_batched_validator(ob, si, motion, dim))
        si.setup()

        ss = og.SimpleSetup(si)
        start = si.allocState()
        for i in range(dim):
            start[i] = float(problem.start[i])
        ss.setStartState(start)
        goal = ob.GoalStates(si)
        for g in problem.goals:
            s = si.allocState()
            for i in range(dim):
                s[i] = float(g[i])
            goal.addState(s)
        ss.setGoal(goal)
        objective = ob.PathLengthOptimizationObjective(si)
        if self.cost_threshold is not None:
            objective.setCostThreshold(ob.Cost(self.cost_threshold))
        ss.setOptimizationObjective(objective)
        planner = getattr(og, self.planner_class)(si)
        if self.range is not None and hasattr(planner, "setRange"):
            planner.setRange(self.range)
        for key, value in self.settings.items():
            getattr(planner, f"set{key}")(value)
        ss.setPlanner(planner)

        if self.planner_class in ROADMAP:
            W, nodes = self._roadmap_solve(ob, si, ss, planner, problem, motion, deadline, dim)
            if W is None:
                return PlanningTimeout(nodes=nodes, iterations=0, reason="no roadmap path in time")
        else:
            remaining = deadline - time.perf_counter()
            # A timed termination condition avoids the monitor thread of ss.solve(seconds).
            ss.solve(ob.timedPlannerTerminationCondition(max(remaining, 1e-4)))
            nodes = -1  # unknown
            if self.planner_class not in NO_PLANNER_DATA:
                data = ob.PlannerData(si)
                planner.getPlannerData(data)
                nodes = data.numVertices()
            if not ss.haveExactSolutionPath():
                return PlanningTimeout(nodes=nodes, iterations=0, reason="OMPL found no exact solution in time")
            W = _waypoints(ss.getSolutionPath(), dim)
        simplified, simplify_time, checks0 = None, 0.0, motion.checks
        if self.simplify:
            t0 = time.perf_counter()
            path = og.PathGeometric(si)
            state = si.allocState()
            for w in W:
                for i in range(dim):
                    state[i] = float(w[i])
                path.append(state)  # copies the state
            simplifier = og.PathSimplifier(si)
            if self.simplify_time is None:
                simplifier.simplifyMax(path)  # until nothing improves
            else:
                simplifier.simplify(path, self.simplify_time)
            simplify_time = time.perf_counter() - t0
            simplified = _waypoints(path, dim)
        goal_index = int(np.argmin(np.linalg.norm(problem.goals - W[-1], axis=1)))
        return Solution(W, int(nodes), 0, goal_index, simplified, simplify_time, motion.checks - checks0)

    def _roadmap_solve(self, ob, si, ss, planner, problem: Problem, motion: MotionChecker, deadline: float, dim: int):
        """PRM-family planners: OMPL grows the roadmap, the query runs here.

        OMPL's ``PRM::solve`` checks for a solution in a second thread while it grows the roadmap,
        and the bindings keep the GIL during ``solve``: with a Python validity checker the two
        threads deadlock (seen: the growing thread waits for the roadmap mutex holding the GIL, the
        other holds the mutex and waits for the GIL). So the roadmap grows in single-threaded
        ``growRoadmap`` slices, and after each slice the start and goals are joined to their nearest
        milestones with the project's motion checks and the shortest roadmap path is found with
        scipy's Dijkstra. Like OMPL's PRM the search uses the whole time limit unless a
        ``cost_threshold`` is met; the best path found is returned.

        Returns:
            Waypoints (K, dim) or None, and the number of milestones.
        """
        ss.setup()
        best, best_len, slice_time = None, math.inf, 0.01
        while (remaining := deadline - time.perf_counter()) > 1e-4:
            planner.growRoadmap(min(slice_time, remaining))
            slice_time = min(2.0 * slice_time, 0.2)
            W = _roadmap_query(ob, si, planner, problem, motion, dim)
            if W is not None and path_length(W) < best_len:
                best, best_len = W, path_length(W)
            if best is not None and self.cost_threshold is not None and best_len <= self.cost_threshold:
                break
        return best, int(planner.milestoneCount())


def _roadmap_query(ob, si, planner, problem: Problem, motion: MotionChecker, dim: int, k: int = 10):
    """Shortest path start -> any goal through the planner's roadmap, or None."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    data = ob.PlannerData(si)
    planner.getPlannerData(data)
    n = data.numVertices()
    if n == 0:
        return None
    V = np.array([data.getVertex(i).getState()[0:dim] for i in range(n)], dtype=float)
    rows, cols = [], []
    for i in range(n):
        for j in data.getEdges(i):
            rows.append(i)
            cols.append(int(j))
    del data
    ends = np.concatenate([problem.start[None], problem.goals])
    # join the start (node n) and each goal (nodes n+1...) to their k nearest milestones
    for e, q in enumerate(ends):
        near = np.argsort(np.linalg.norm(V - q, axis=1))[:k]
        for j in near:
            if motion.edge_is_free(q, V[j]):
                rows.append(n + e)
                cols.append(int(j))
    if not any(r == n for r in rows) or not any(r > n for r in rows):
        return None
    X = np.concatenate([V, ends])
    r, c = np.array(rows), np.array(cols)
    w = np.linalg.norm(X[r] - X[c], axis=1) + 1e-12
    graph = coo_matrix((w, (r, c)), shape=(len(X), len(X))).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=n, return_predecessors=True)
    g = int(np.argmin(dist[n + 1 :]))
    if not np.isfinite(dist[n + 1 + g]):
        return None
    chain, i = [], n + 1 + g
    while i != n:
        chain.append(i)
        i = int(pred[i])
    chain.append(n)
    return X[chain[::-1]]


def _waypoints(path, dim: int) -> np.ndarray:
    """An OMPL PathGeometric as numpy waypoints (K, dim); no OMPL state survives."""
    return np.array([path.getState(k)[0:dim] for k in range(path.getStateCount())], dtype=float)


def _batched_validator(ob, si, motion: MotionChecker, dim: int):
    """An OMPL MotionValidator that checks a whole motion in one batched checker call."""

    class BatchedMotionValidator(ob.MotionValidator):
        def checkMotion(self, s1, s2, *last_valid) -> bool:  # OMPL's name
            return motion.edge_is_free(np.array(s1[0:dim]), np.array(s2[0:dim]))

    return BatchedMotionValidator(si)
