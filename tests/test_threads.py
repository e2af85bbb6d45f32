"""Shared objects across threads: a Robot and a CollisionChecker give every thread the sequential answers."""

import sys
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from rx200_opt import Block, CollisionChecker, Robot, Scene, ik, plan, time_path


@pytest.fixture(scope="module")
def shared():
    """A robot and a checker on four blocks, and six grasp-to-grasp problems (start, goal, seed)."""
    robot = Robot()
    xy = [(-0.15, 0.20), (0.15, 0.20), (-0.05, 0.30), (0.10, 0.32)]
    scene = Scene([Block(f"b{i}", (x, y, 0.019), yaw=0.3 * i) for i, (x, y) in enumerate(xy)])
    checker = CollisionChecker(robot, scene)
    goals = [ik.top_down(robot, (x, y, 0.079), yaw=0.3 * i)[0].q for i, (x, y) in enumerate(xy)]
    pairs = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)]
    return robot, checker, [(goals[i], goals[j], seed) for seed, (i, j) in enumerate(pairs)]


def solve_all(robot, checker, problems):
    """Plan, time, FK and numeric-IK each problem; everything a lab script would ask of the shared objects."""
    out = []
    for a, b, seed in problems:
        path = plan(checker, a, b, seed=seed, time_limit=10.0)
        traj = time_path(path, checker=checker)
        _, Q, _, _ = traj.at_rate(50.0)
        T = robot.fk(Q)
        q_ik = ik.numeric(robot, robot.fk(b), q0=a, seed=seed).q
        out.append((path.waypoints, traj.duration, T, checker.are_free(Q), robot.jacobian(b), q_ik))
    # many short queries: the ones a race on shared scratch data would get wrong most often
    R = robot.random_configurations(1500, rng=7)
    out.append(([checker.is_free(q) for q in R], [robot.fk(q) for q in R]))
    # distances to 1e-6 m: coal's GJK starts from the previous query's result, so the last digits vary
    out.append(np.array([checker.distance(q) for q in R[:100]]))
    return out


def same(x, y):
    """Bit-identical results, but the distances (the last entry) to 1e-6 m."""
    exact = all(np.array_equal(np.asarray(u), np.asarray(v)) for a, b in zip(x[:-1], y[:-1], strict=True)
                for u, v in zip(a, b, strict=True))  # fmt: skip
    return exact and np.allclose(x[-1], y[-1], rtol=0.0, atol=1e-6)


def test_two_threads_on_shared_objects_get_the_sequential_results(shared):
    """Planning, timing, FK, Jacobians and numeric IK from 2 threads at once equal the sequential results."""
    robot, checker, problems = shared
    sequential = solve_all(robot, checker, problems)
    barrier = threading.Barrier(2)

    def worker(order):
        barrier.wait()  # both threads run at once
        got = solve_all(robot, checker, [problems[i] for i in order])
        return [got[order.index(i)] for i in range(len(problems))] + got[len(problems) :]

    forward, backward = list(range(len(problems))), list(reversed(range(len(problems))))
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)  # switch threads often: unguarded shared scratch data would be overwritten
    try:
        with ThreadPoolExecutor(2) as pool:
            results = list(pool.map(worker, [forward, backward]))
    finally:
        sys.setswitchinterval(interval)
    for r in results:
        assert same(r, sequential)
    assert same(solve_all(robot, checker, problems), sequential)  # and the owner thread's checker is intact


def test_exclusions_belong_to_the_calling_thread(shared):
    """A block excluded in one thread is still checked in another, and the exclusion ends with its block."""
    robot = shared[0]
    q, name = np.zeros(5), "at_the_wrist"
    checker = CollisionChecker(robot, Scene([Block(name, robot.fk(q, "wrist_link")[:3, 3])]))
    assert not checker.is_free(q)
    inside, seen = threading.Event(), {}

    def other():
        inside.wait()
        seen["free"] = checker.is_free(q)
        seen["excluded"] = checker.excluded

    t = threading.Thread(target=other)
    t.start()
    with checker.excluding(name):
        assert checker.is_free(q)
        inside.set()
        t.join()
    assert seen == {"free": False, "excluded": frozenset()}
    assert not checker.is_free(q)


def test_limits_are_read_only(shared):
    """robot.lower / upper / velocity and effort limits cannot be changed in place by a caller."""
    robot = shared[0]
    for arr in (robot.lower, robot.upper, robot.velocity_limit, robot.effort_limit):
        before = arr.copy()
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0.0
        assert np.array_equal(arr, before)
    assert np.array_equal(Robot().lower, robot.lower)
