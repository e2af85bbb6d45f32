"""OMPL's geometric planners on the project's collision checker: ``plan(..., planner="ompl:NAME")``.

Any planner class of ``ompl.geometric`` (OMPL 2, nanobind bindings) is available by its class name:
``RRT``, ``RRTConnect``, ``RRTstar``, ``BITstar``, ``PRM``, ``KPIECE1``, ... Each runs end to end in
OMPL (its own ``solve``, its own query, OMPL's ``PathSimplifier`` when asked). The joint space is an
``ompl.base.RealVectorStateSpace`` bounded by the URDF limits; states are checked by the checker's
``is_free`` and motions, by default, by the same batched motion check the project's planners use
(a Python subclass of ``ompl.base.MotionValidator``, which the OMPL 2 bindings allow through a
nanobind trampoline, calling :meth:`MotionChecker.edge_is_free`). OMPL pitfalls handled here:

- OMPL's motion-check resolution is a *fraction of the space's maximum extent*, not radians; it is
  set to ``resolution / extent`` so that OMPL's own validator (``motions="per_state"``) checks a
  motion every ``resolution`` rad of Euclidean joint-space distance, exactly like the project's.
- The bindings' ``MotionValidator`` trampoline forwards ``checkMotion(s1, s2, lastValid)`` to
  ``checkMotion(s1, s2)`` without filling ``lastValid``: planners that keep the valid part of a
  blocked motion (KPIECE1, BKPIECE1, LBKPIECE1, ...) then see a valid fraction of 0 and drop it,
  exactly as after a blocked first step. Their figures with ``motions="batched"`` are those of that
  variant; ``motions="per_state"`` gives them OMPL's own validator.
- Anytime planners (RRT*, BIT*, PRM, ...) use their whole budget unless the objective has a cost
  threshold: pass ``cost_threshold`` [rad] to let them stop at a good-enough path.
- Budgets: OMPL's ``solve`` gets one ``PlannerTerminationCondition``: OMPL's timed one for the
  wall-clock limit (or its never-terminating one without a limit), which the project's state and
  motion validators end with ``terminate()`` as soon as the call's check count reaches
  ``max_checks``. OMPL evaluates the condition at the top of each of its iterations, so the planner
  stops after the same check on every machine, and the condition costs no Python call per
  evaluation (a Python ``fn`` would be called by PRM's second thread too). OMPL seeds every random
  generator it creates from one seed generator, reseeded from the call's seed before anything is
  built: with a check budget, the same seed gives the same path (tested against two executors).
- PRM and PRM* are not deterministic whatever the budget (:data:`TIMED`): their roadmap alternates
  growing and expanding phases of fixed wall-clock length (0.4 s / 0.2 s in OMPL 2.0.1) and a
  second thread looks for solutions every millisecond; their results carry ``deterministic=False``.
- PRM's ``solve`` adds goal milestones from a second thread while the first grows the roadmap, and
  the bindings keep the GIL in ``solve``: with Python checks the two deadlock. Every goal is made a
  milestone first, in the calling thread, by zero-time ``solve`` calls (each adds one); the real
  ``solve`` then has no Python work left for the second thread.

OMPL's log output is switched off while it runs (and restored after), and no OMPL object outlives a
call, so Python exits without nanobind's "leaked instances" warnings.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator

import numpy as np

from rx200_opt.errors import InputError, PlanningError, RX200Error
from rx200_opt.planning.base import Planner, PlanningTimeout, Problem, Solution
from rx200_opt.planning.budget import Budget
from rx200_opt.planning.checking import MotionChecker
from rx200_opt.planning.compiled import world_of

#: Planners that keep improving their path until the time limit or a cost threshold.
ANYTIME = frozenset({"RRTstar", "InformedRRTstar", "SORRTstar", "BITstar", "PRM", "PRMstar", "AORRTC"})

#: Roadmap planners whose ``solve`` checks for a solution in a second thread. That thread adds goal
#: milestones (validity and motion checks in Python) while the first grows the roadmap holding the GIL,
#: which deadlocks; every goal is made a milestone first, in the calling thread (see ``_preload_goals``).
ROADMAP = frozenset({"PRM", "PRMstar"})

#: Planners that time their own phases by the wall clock, so no budget makes their results depend on
#: the seed alone (OMPL 2.0.1 sources: PRM's ``constructRoadmap`` alternates ``growRoadmap`` and
#: ``expandRoadmap`` on ``timedPlannerTerminationCondition`` and ``checkForSolution`` runs in a second
#: thread; SPARS, pRRT, pSBL, CForest and AnytimePathShortening time phases or run threads too).
TIMED = frozenset({"PRM", "PRMstar", "SPARS", "SPARStwo", "pRRT", "pSBL", "CForest", "AnytimePathShortening"})

#: How OMPL checks motions (``"compiled"``: one call of the compiled core per motion, as the compiled
#: planners check theirs, :func:`rx200_opt.planning.compiled_kernels.edge_free`, through a Python
#: ``MotionValidator``); ``"batched"`` through the project's batched motion check (a Python
#: ``MotionValidator`` calling :meth:`MotionChecker.edge_is_free`, like the project's planners),
#: ``"per_state"`` through OMPL's own ``DiscreteMotionValidator`` calling the checker state by state.
MOTIONS = ("batched", "per_state", "compiled")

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
        simplify: Run OMPL's own path simplification (``PathSimplifier``) after the planner;
            ``plan()`` then smooths (if asked) the simplified path, and reports the planner's raw
            path length as ``raw_length``. Pass ``smooth=False`` to ``plan()`` for OMPL's
            simplification alone.
        simplify_time: Budget of the simplification [s]; None runs it until it stops improving
            (OMPL's ``simplifyMax``).
        cost_threshold: For anytime planners, a path length [rad] at which to stop early; None lets
            them use the whole time limit.
        range: The planner's maximum motion length [rad] (``setRange``), where it has one; None keeps
            OMPL's default (a fifth of the space's extent).
        direct: Try the straight motion from the start to each goal first, through the same motion
            checks, as the project's planners do (OMPL's planners do not).
        motions: ``"batched"`` (default): every motion through the project's batched motion check,
            the one its own planners use; ``"per_state"``: OMPL's ``DiscreteMotionValidator``,
            one Python call per configuration (see :data:`MOTIONS`).
        batched_motions: Deprecated spelling of ``motions``: True is ``"batched"``, False
            ``"per_state"``.
        settings: Other planner settings by their OMPL setter name without ``set``, e.g.
            ``{"GoalBias": 0.1}`` calls ``planner.setGoalBias(0.1)``.

    Raises:
        InputError: An unknown planner name (the message lists the available ones), setting or
            motion mode.
    """

    name = "ompl"

    def __init__(
        self,
        name: str,
        simplify: bool = False,
        simplify_time: float | None = None,
        cost_threshold: float | None = None,
        range: float | None = None,
        motions: str = "batched",
        batched_motions: bool | None = None,
        direct: bool = False,
        settings: dict | None = None,
    ) -> None:
        available = available_ompl_planners()
        if name not in available:
            raise InputError(
                f"OMPL planner {name!r} is not in the installed OMPL bindings; available: {', '.join(available)}"
            )
        self.planner_class = name
        self.name = f"ompl:{name}"
        self.deterministic = name not in TIMED
        self.simplify = bool(simplify)
        self.simplify_time = (
            None if simplify_time is None else self.positive_option("simplify_time", simplify_time, unit="s")
        )
        self.cost_threshold = None if cost_threshold is None else self.positive_option("cost_threshold", cost_threshold)
        self.range = None if range is None else self.positive_option("range", range)
        if batched_motions is not None:
            motions = "batched" if batched_motions else "per_state"
        if motions not in MOTIONS:
            raise InputError(f"motions must be one of {', '.join(map(repr, MOTIONS))}, got {motions!r}")
        self.motions = motions
        self.direct = bool(direct)
        if settings is not None and not isinstance(settings, dict):
            raise InputError(f"settings must be a dict of OMPL setter names to values, got {type(settings).__name__}")
        self.settings = dict(settings or {})
        for key, value in self.settings.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise InputError(f"OMPL setting {key} must be finite, got {value!r}")
        _, og, _ = _ompl()
        for key in self.settings:
            if not hasattr(getattr(og, name), f"set{key}"):
                raise InputError(f"OMPL {name} has no setting {key!r} (no method set{key})")

    def solve(self, problem: Problem, motion: MotionChecker, rng: np.random.Generator, budget: Budget) -> Solution:
        """Run the OMPL planner until an exact solution (an anytime one: until the budget is spent)."""
        ob, og, ou = _ompl()
        edge = _edge_check(self.motions, problem, motion)
        if self.direct:
            for g, goal in enumerate(problem.goals):
                if edge(problem.start, goal):
                    return Solution(np.stack([problem.start, goal]), nodes=1, iterations=0, goal_index=g)
        with quiet_ompl():
            # OMPL seeds every RNG it creates from one seed generator: reseed it before building.
            ou.RNG.setSeed(int(rng.integers(1, 2**31 - 1)))
            try:
                result = self._solve(ob, og, problem, motion, budget)
            except (RuntimeError, TypeError, ValueError) as exc:  # OMPL's own failures, as the project's error
                result = PlanningError(f"OMPL {self.planner_class} failed: {type(exc).__name__}: {exc}")
        # Raised here, not inside _solve: a traceback holding _solve's frame would keep its OMPL
        # objects alive (and reported as leaked at exit) for as long as the exception is kept.
        if isinstance(result, PlanningTimeout | RX200Error):
            raise result
        return result

    def _solve(
        self, ob, og, problem: Problem, motion: MotionChecker, budget: Budget
    ) -> Solution | PlanningTimeout | RX200Error:
        """Set up, run and read OMPL; every failure is returned, not raised (see :meth:`solve`)."""
        dim = len(problem.lower)
        # The callables capture only the project's objects and ``stop``, a list that holds OMPL's
        # termination condition during ``solve`` alone (anything longer would be a reference cycle
        # through the bindings, reported as leaked at exit).
        stop: list = []
        si = self._space_information(ob, problem, motion, budget, stop)
        ss = _simple_setup(ob, og, si, problem, self.cost_threshold)
        planner = self._planner(og, si)
        if isinstance(planner, RX200Error):
            return planner
        ss.setPlanner(planner)
        if self.planner_class in ROADMAP:
            _preload_goals(ob, ss, len(problem.goals))
        exact = _run(ob, ss, budget, stop)
        if budget.checks_left() <= 0:
            budget.note_checks()
        elif budget.seconds_left() <= 0.0 and (self.planner_class in ANYTIME or not exact):
            budget.note_time()
        nodes = -1  # unknown
        if self.planner_class not in NO_PLANNER_DATA:
            data = ob.PlannerData(si)
            planner.getPlannerData(data)
            nodes = data.numVertices()
            del data
        if not exact:
            return PlanningTimeout(nodes=nodes, iterations=0, reason="OMPL found no exact solution")
        W = _waypoints(ss.getSolutionPath(), dim)
        checks0, seconds0 = motion.checks, motion.seconds
        simplified, simplify_time = self._simplified(og, si, W) if self.simplify else (None, 0.0)
        goal_index = int(np.argmin(np.linalg.norm(problem.goals - W[-1], axis=1)))
        return Solution(
            W,
            int(nodes),
            0,
            goal_index,
            simplified,
            simplify_time,
            motion.checks - checks0,
            motion.seconds - seconds0,
        )

    def _space_information(self, ob, problem: Problem, motion: MotionChecker, budget: Budget, stop: list):
        """The joint box as OMPL's state space, the project's validity checker and motion validator on it."""
        dim = len(problem.lower)
        space = ob.RealVectorStateSpace(dim)
        bounds = ob.RealVectorBounds(dim)
        for i in range(dim):
            bounds.setLow(i, float(problem.lower[i]))
            bounds.setHigh(i, float(problem.upper[i]))
        space.setBounds(bounds)
        si = ob.SpaceInformation(space)
        si.setStateValidityChecker(_state_checker(motion, problem.checker, dim, budget, stop))
        si.setStateValidityCheckingResolution(motion.resolution / si.getMaximumExtent())
        if self.motions != "per_state":
            edge = _edge_check(self.motions, problem, motion)
            si.setMotionValidator(_batched_validator(ob, si, motion, edge, dim, budget, stop))
        si.setup()
        return si

    def _planner(self, og, si):
        """The OMPL planner with its range and settings, or the InputError of a setting it rejects."""
        planner = getattr(og, self.planner_class)(si)
        if self.range is not None and hasattr(planner, "setRange"):
            planner.setRange(self.range)
        for key, value in self.settings.items():
            try:
                getattr(planner, f"set{key}")(value)
            except (TypeError, ValueError, RuntimeError) as exc:  # returned, not raised: see solve()
                return InputError(f"OMPL {self.planner_class} rejects setting {key} = {value!r}: {exc}")
        return planner

    def _simplified(self, og, si, W: np.ndarray) -> tuple[np.ndarray, float]:
        """OMPL's ``PathSimplifier`` on the waypoints ``W``: the simplified waypoints and its time [s]."""
        t0 = time.perf_counter()
        path = og.PathGeometric(si)
        state = si.allocState()
        for w in W:
            for i in range(W.shape[1]):
                state[i] = float(w[i])
            path.append(state)  # copies the state
        simplifier = og.PathSimplifier(si)
        if self.simplify_time is None:
            simplifier.simplifyMax(path)  # until nothing improves
        else:
            simplifier.simplify(path, self.simplify_time)
        simplify_time = time.perf_counter() - t0
        return _waypoints(path, W.shape[1]), simplify_time


def _simple_setup(ob, og, si, problem: Problem, cost_threshold: float | None):
    """OMPL's SimpleSetup of the query: the start, every goal, path length as the objective."""
    dim = len(problem.lower)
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
    if cost_threshold is not None:
        objective.setCostThreshold(ob.Cost(cost_threshold))
    ss.setOptimizationObjective(objective)
    return ss


def _run(ob, ss, budget: Budget, stop: list) -> bool:
    """Solve until OMPL stops, the budget's checks are spent or its seconds run out; whether exactly."""
    # A timed termination condition avoids the monitor thread of ss.solve(seconds); the
    # validators end it when the check budget is spent.
    seconds = budget.seconds_left()
    ptc = (
        ob.plannerNonTerminatingCondition() if seconds == math.inf
        else ob.timedPlannerTerminationCondition(max(seconds, 1e-4))
    )  # fmt: skip
    stop.append(ptc)
    if budget.checks_left() <= 0:
        ptc.terminate()
    try:
        ss.solve(ptc)
    finally:
        stop.clear()
        del ptc
    return ss.haveExactSolutionPath()


def _preload_goals(ob, ss, n_goals: int) -> None:
    """Make every goal a PRM milestone in this thread, before the real ``solve``.

    Each ``solve`` call of OMPL's PRM adds one goal milestone in the calling thread; with a
    terminating condition already true, its solution-checking thread stops at once and the roadmap
    does not grow. After ``n_goals`` such calls the solution thread of the real ``solve`` only
    searches the graph (no Python), so it cannot deadlock with the roadmap thread over the GIL.
    """
    ss.setup()
    for _ in range(n_goals):
        ss.solve(ob.timedPlannerTerminationCondition(0.0))
    ss.getProblemDefinition().clearSolutionPaths()


def _state_checker(motion: MotionChecker, checker, dim: int, budget: Budget, stop: list):
    """OMPL's state validity callable: the checker's ``is_free``, counted and timed.

    It ends ``stop[0]`` (OMPL's termination condition) when the check budget is spent.
    """
    is_free, clock = checker.is_free, time.perf_counter
    limit = budget.check_limit

    def valid(state) -> bool:
        q = np.array(state[0:dim])
        t0 = clock()
        ok = is_free(q)
        motion.seconds += clock() - t0
        motion.checks += 1
        motion.calls += 1
        if limit is not None and motion.checks >= limit and stop:
            stop[0].terminate()
        return bool(ok)

    return valid


def _waypoints(path, dim: int) -> np.ndarray:
    """An OMPL PathGeometric as numpy waypoints (K, dim); no OMPL state survives."""
    return np.array([path.getState(k)[0:dim] for k in range(path.getStateCount())], dtype=float)


def _edge_check(motions: str, problem: Problem, motion: MotionChecker) -> Callable[[np.ndarray, np.ndarray], bool]:
    """Whether a motion is free, counted on ``motion``: the compiled core's certified check, or the batched one."""
    if motions != "compiled":
        return motion.edge_is_free
    world = world_of(problem)  # an InputError for a checker without one
    F, I, resolution = world.F, world.I, motion.resolution
    from rx200_opt.planning.compiled_kernels import edge_free, edge_scratch  # numba, on first use

    S, stack = edge_scratch(world.nq)

    clock, free_edge = time.perf_counter, edge_free

    def edge(q0: np.ndarray, q1: np.ndarray) -> bool:
        t0 = clock()
        free, checks = free_edge(F, I, q0, q1, resolution, S, stack)
        motion.seconds += clock() - t0
        motion.checks += checks
        motion.calls += 1
        return bool(free)

    return edge


def _batched_validator(ob, si, motion: MotionChecker, edge: Callable[[np.ndarray, np.ndarray], bool], dim: int,
                       budget: Budget, stop: list):  # fmt: skip
    """An OMPL MotionValidator that checks a whole motion in one call of ``edge``.

    It ends ``stop[0]`` (OMPL's termination condition) when the check budget is spent.
    """
    limit = budget.check_limit

    class BatchedMotionValidator(ob.MotionValidator):
        def checkMotion(self, s1, s2) -> bool:  # OMPL's name
            free = edge(np.array(s1[0:dim]), np.array(s2[0:dim]))
            if limit is not None and motion.checks >= limit and stop:
                stop[0].terminate()
            return free

    return BatchedMotionValidator(si)
