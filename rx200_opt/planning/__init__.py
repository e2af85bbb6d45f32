"""Joint-space path planning: the report's RRT, RRT-Connect, OMPL's planners, shortcut smoothing.

``plan(checker, start, goal, planner="rrt_connect", time_limit=1.0, seed=0)`` returns a
:class:`Path` whose ``waypoints`` (K, 5) [rad] run from ``start`` to a goal configuration (or an IK
solution of a goal pose), re-checked densely against ``checker``; ``path.stats`` has the figures.
"""

from rx200_opt.errors import NoPathError, PlanningError
from rx200_opt.planning.base import PLAN_OPTIONS, Path, Planner, PlanStats, Problem, make_planner, plan, planner_names
from rx200_opt.planning.checking import MotionChecker, path_length
from rx200_opt.planning.rrt import RRT, RRTConnect, Status
from rx200_opt.planning.smoothing import better_goal, partial_shortcut, reduce_vertices, shortcut, smooth

__all__ = [
    "PLAN_OPTIONS",
    "RRT",
    "MotionChecker",
    "NoPathError",
    "Path",
    "PlanStats",
    "Planner",
    "PlanningError",
    "Problem",
    "RRTConnect",
    "Status",
    "better_goal",
    "make_planner",
    "partial_shortcut",
    "path_length",
    "plan",
    "planner_names",
    "reduce_vertices",
    "shortcut",
    "smooth",
]
