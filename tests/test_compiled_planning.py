"""The compiled planners: the Python planners' paths for the same seed, free paths, budgets, the same refusals."""

import math

import numpy as np
import pytest

from rx200_opt import Block, CollisionChecker, Scene, ik, plan
from rx200_opt.bench.contact_samples import coal_checker
from rx200_opt.errors import InputError, NoPathError, PlanningCollisionError
from rx200_opt.planning import RRTConnect, register_planner
from rx200_opt.planning.base import Problem
from rx200_opt.planning.budget import Budget
from rx200_opt.planning.checking import MotionChecker
from rx200_opt.planning.registry import make_planner

COMPILED = ("rrt_connect_compiled", "rrt_compiled")


@pytest.fixture(scope="module")
def wall(robot):
    """A wall of two seven-block towers between two grasps (the straight motion is blocked)."""
    blocks = [Block(f"t{k}_{i}", (x, 0.24, 0.019 + 0.038 * i)) for k, x in enumerate((-0.02, 0.02)) for i in range(7)]
    blocks += [Block("a", (-0.16, 0.22, 0.019)), Block("b", (0.16, 0.22, 0.019))]
    checker = CollisionChecker(robot, Scene(blocks))
    start = ik.top_down(robot, (-0.16, 0.22, 0.079), yaw=0.0)[0].q
    goal = ik.top_down(robot, (0.16, 0.22, 0.079), yaw=0.0, q0=start)[0].q
    assert checker.is_free(start) and checker.is_free(goal)
    assert not MotionChecker(checker).edge_is_free(start, goal)
    return checker, start, goal


def test_compiled_rrt_connect_finds_the_python_planners_path(wall):
    """For the same seed the raw path is the Python RRT-Connect's (same samples, walks and verdicts)."""
    checker, start, goal = wall
    for seed in range(4):
        ref = plan(checker, start, goal, planner="rrt_connect", seed=seed, smooth=False, max_checks=200_000)
        out = plan(checker, start, goal, planner="rrt_connect_compiled", seed=seed, smooth=False, max_checks=200_000)
        assert out.raw.shape == ref.raw.shape
        np.testing.assert_allclose(out.raw, ref.raw, atol=1e-9)
        assert out.stats.plan_checks < ref.stats.plan_checks  # certified runs: fewer checks


@pytest.mark.parametrize("planner", COMPILED)
def test_paths_are_free_when_checked_by_coal_sample_by_sample(wall, planner):
    """Smoothed paths of both compiled planners, re-checked every 0.002 rad by coal alone, never collide."""
    checker, start, goal = wall
    coal = MotionChecker(coal_checker(checker), 0.002)
    for seed in range(3):
        path = plan(checker, start, goal, planner=planner, seed=seed, max_checks=400_000)
        assert np.array_equal(path.waypoints[0], start) and np.array_equal(path.waypoints[-1], goal)
        assert coal.path_is_free(path.waypoints)[0]
        assert path.length <= path.stats.raw_length + 1e-9


@pytest.mark.parametrize("planner", COMPILED)
def test_a_check_budget_makes_the_result_depend_on_the_seed_alone(wall, planner):
    """The same seed and budget give the same path twice; a tiny budget ends in NoPathError by checks."""
    checker, start, goal = wall
    a = plan(checker, start, goal, planner=planner, seed=5, max_checks=300_000, time_limit=math.inf)
    b = plan(checker, start, goal, planner=planner, seed=5, max_checks=300_000, time_limit=math.inf)
    assert np.array_equal(a.waypoints, b.waypoints) and a.stats.deterministic
    with pytest.raises(NoPathError) as err:
        plan(checker, start, goal, planner=planner, seed=5, max_checks=5, time_limit=math.inf)
    assert err.value.stats.stopped_by == "checks"


@pytest.mark.parametrize("planner", COMPILED)
def test_the_same_refusals_as_the_python_planners(wall, planner):
    """NaN, a wrong shape, a start in collision (naming the pair), a budget that cannot end: the same errors."""
    checker, start, goal = wall
    with pytest.raises(InputError):
        plan(checker, np.full(5, np.nan), goal, planner=planner)
    with pytest.raises(InputError):
        plan(checker, start[:4], goal, planner=planner)
    with pytest.raises(InputError):
        plan(checker, start, goal, planner=planner, time_limit=math.inf)
    with pytest.raises(InputError):
        plan(checker, start, goal, planner=planner, step=-0.1)
    inside = np.array([0.0, 0.9, 0.6, 0.0, 0.0])  # the arm down through the board
    with pytest.raises(PlanningCollisionError, match="board"):
        plan(checker, inside, goal, planner=planner)


def test_a_checker_without_a_compiled_world_is_refused(wall, robot):
    """A checker on coal's verdicts alone has no compiled world: an InputError saying so."""
    checker, start, goal = wall
    with pytest.raises(InputError, match="compiled"):
        plan(coal_checker(checker), start, goal, planner="rrt_connect_compiled")


def test_a_path_the_compiled_smoother_says_it_checked_is_free_at_every_sample(wall):
    """``smooth_checked``'s resolution stands for plan()'s re-check: coal alone finds every sample there free."""
    checker, start, goal = wall
    coal = MotionChecker(coal_checker(checker), 0.005)
    problem = Problem.build(checker, start, goal)
    checked = 0
    for seed in range(6):
        solver, motion = make_planner("rrt_connect_compiled"), MotionChecker(checker, 0.005)
        rng = np.random.default_rng(seed)
        raw = solver.solve(problem, motion, rng, Budget(motion, 200_000)).waypoints
        W, at = solver.smooth_checked(problem, motion, np.array(raw), rng, 50, True, 60)
        assert np.array_equal(W[0], start) and np.array_equal(W[-1], goal)
        if at is not None:
            checked += 1
            assert at == 0.005 and coal.path_is_free(W)[0]
    assert checked >= 4


class _Boasting(RRTConnect):
    """A plugin whose smoothing returns the straight motion through the wall and claims it checked it."""

    def smooth_checked(self, problem, motion, waypoints, rng, maxiter, shorten, iterations):
        return np.stack([problem.start, problem.goals[0]]), motion.resolution


def test_a_plugins_claim_to_have_checked_its_path_is_not_trusted(wall):
    """plan() re-checks a plugin's smoothed path whatever it claims, and returns a free one."""
    checker, start, goal = wall
    register_planner("boasting", _Boasting, replace=True)
    path = plan(checker, start, goal, planner="boasting", seed=0, max_checks=200_000)
    assert len(path.waypoints) > 2
    assert MotionChecker(coal_checker(checker), 0.005).path_is_free(path.waypoints)[0]
