"""Tests of rx200_opt.timing: limits, the three timing methods, the trajectory and the validator."""

from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

import numpy as np
import pytest

from rx200_opt import Block, CollisionChecker, Limits, Scene, Trajectory, ik, plan, time_path, validate
from rx200_opt.errors import InputError, TrajectoryError
from rx200_opt.timing import ACCELERATION_TIME, COLLISION_STEP, JERK_TIME


class BoxChecker:
    """A fake checker: configurations inside any joint-space box (lo, hi) collide."""

    def __init__(self, robot, boxes=()):
        self.robot = robot
        self.boxes = [(np.asarray(lo, float), np.asarray(hi, float)) for lo, hi in boxes]
        self.calls = 0
        self.checked = 0

    def are_free(self, Q):
        Q = np.atleast_2d(Q)
        self.calls += 1
        self.checked += len(Q)
        free = np.ones(len(Q), bool)
        for lo, hi in self.boxes:
            free &= ~np.all((Q >= lo) & (Q <= hi), axis=1)
        return free


class CorridorChecker:
    """A fake checker whose free space is a thin tube around the given polyline (dist <= tube)."""

    def __init__(self, robot, W, tube=1e-6):
        self.robot = robot
        self.W = np.asarray(W, float)
        self.tube = tube

    def are_free(self, Q):
        Q = np.atleast_2d(Q)
        best = np.full(len(Q), np.inf)
        for a, b in zip(self.W[:-1], self.W[1:], strict=True):
            d = b - a
            u = np.clip((Q - a) @ d / (d @ d), 0.0, 1.0)
            best = np.minimum(best, np.linalg.norm(Q - (a + u[:, None] * d), axis=1))
        return best <= self.tube


@pytest.fixture(scope="module")
def limits(robot):
    return Limits.default(robot)


@pytest.fixture(scope="module")
def path(robot):
    """A smooth-ish 5-waypoint path inside the joint range, joints mostly moving one way."""
    return np.array(
        [
            [0.0, 0.0, 0.0, 0.0, 0.0],
            [0.4, -0.2, 0.3, 0.2, 0.3],
            [0.9, -0.3, 0.5, 0.1, 0.5],
            [1.4, -0.2, 0.4, -0.2, 0.6],
            [1.6, 0.1, 0.1, -0.4, 0.4],
        ]
    )


def segment_distance(q, a, b):
    d = b - a
    u = np.clip((q - a) @ d / (d @ d), 0.0, 1.0)
    return np.linalg.norm(q - (a + np.outer(u, d)), axis=1)


def blend_bulge(traj, path):
    """The configuration where the blend through waypoint 2 strays farthest off the polyline, and how far."""
    t = np.linspace(traj.waypoint_times[1], traj.waypoint_times[3], 400)
    q, _, _ = traj.sample(t)
    d = np.minimum(segment_distance(q, path[1], path[2]), segment_distance(q, path[2], path[3]))
    k = int(np.argmax(d))
    return q[k], float(d[k])


# ------------------------------------------------------------------ limits


def test_default_limits_come_from_the_urdf(robot, limits):
    """Default velocity = URDF limits; acceleration and jerk follow the documented ramp times."""
    np.testing.assert_array_equal(limits.velocity, robot.velocity_limit)
    np.testing.assert_allclose(limits.acceleration, robot.velocity_limit / ACCELERATION_TIME)
    np.testing.assert_allclose(limits.jerk, limits.acceleration / JERK_TIME)
    np.testing.assert_array_equal(limits.lower, robot.lower)
    np.testing.assert_array_equal(limits.upper, robot.upper)


def test_speed_fraction_is_a_time_scaling(robot, limits):
    """Limits.default(speed=f) scales velocity by f, acceleration by f^2 and jerk by f^3."""
    half = Limits.default(robot, speed=0.5)
    np.testing.assert_allclose(half.velocity, 0.5 * limits.velocity)
    np.testing.assert_allclose(half.acceleration, 0.25 * limits.acceleration)
    np.testing.assert_allclose(half.jerk, 0.125 * limits.jerk)


def test_per_joint_override_changes_only_that_joint(robot, limits):
    """A name -> value override replaces one joint's limit and keeps the others."""
    lim = Limits.default(robot, velocity={"elbow": 0.5}, jerk={0: 7.0})
    assert lim.velocity[2] == 0.5 and lim.jerk[0] == 7.0
    np.testing.assert_array_equal(np.delete(lim.velocity, 2), np.delete(limits.velocity, 2))
    np.testing.assert_array_equal(lim.acceleration, limits.acceleration)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"speed": 0.0},
        {"speed": 1.5},
        {"speed": "fast"},
        {"velocity": {"elbow": -1.0}},
        {"velocity": {"elbw": 1.0}},
        {"velocity": {7: 1.0}},
        {"acceleration": [1.0, 2.0]},
        {"jerk": {"waist": float("nan")}},
    ],
)
def test_bad_limits_raise_input_error(robot, kwargs):
    """Non-positive, non-finite, misnamed or misshapen limits and bad speed fractions raise InputError."""
    with pytest.raises(InputError):
        Limits.default(robot, **kwargs)


def test_limits_constructor_validates():
    """Limits(...) rejects zero limits and lower > upper."""
    with pytest.raises(InputError):
        Limits(np.zeros(5), np.ones(5), np.ones(5))
    with pytest.raises(InputError):
        Limits(np.ones(5), np.ones(5), np.ones(5), lower=np.ones(5), upper=np.zeros(5))


# ------------------------------------------------------------------ methods


def test_rest_stays_on_the_polyline_and_holds_limits(robot, limits, path):
    """method='rest' stays on each straight segment (1e-9 rad), stops at every waypoint, is valid."""
    traj = time_path(path, limits, "rest", robot=robot)
    assert validate(traj, None, limits).ok
    for i in range(len(path) - 1):
        t = np.linspace(traj.waypoint_times[i], traj.waypoint_times[i + 1], 200)
        q, _, _ = traj.sample(t)
        assert segment_distance(q, path[i], path[i + 1]).max() < 1e-9
    q, qd, _ = traj.sample(traj.waypoint_times)
    np.testing.assert_allclose(q, path, atol=1e-12)
    np.testing.assert_allclose(qd, 0.0, atol=1e-12)


def test_rest_segments_are_time_optimal_for_the_limiting_joint(robot, limits):
    """A long waist-only move reaches the waist's velocity limit (the profile is not conservative)."""
    traj = time_path([[-1.5, 0, 0, 0, 0], [1.5, 0, 0, 0, 0]], limits, "rest", robot=robot)
    _, qd, _ = traj.sample(np.linspace(0, traj.duration, 2001))
    assert np.abs(qd[:, 0]).max() == pytest.approx(limits.velocity[0], rel=1e-9)


def test_blended_is_faster_than_rest_and_valid(robot, limits, path):
    """method='blended' passes the waypoints at their times, is faster than rest and valid."""
    rest = time_path(path, limits, "rest", robot=robot)
    blended = time_path(path, limits, "blended", robot=robot)
    assert blended.duration < 0.9 * rest.duration
    assert validate(blended, None, limits).ok
    q, qd, _ = blended.sample(blended.waypoint_times)
    np.testing.assert_allclose(q, path, atol=1e-9)
    np.testing.assert_allclose(qd, blended.waypoint_velocities, atol=1e-9)
    assert np.abs(blended.waypoint_velocities[1:-1]).max() > 0.1


def test_blended_is_never_slower_than_rest(robot, limits):
    """On random in-range paths blended takes at most the rest-to-rest time and stays valid."""
    rng = np.random.default_rng(5)
    for _ in range(6):
        W = np.clip(np.cumsum(rng.normal(0.0, 0.4, (6, 5)), axis=0), robot.lower + 0.1, robot.upper - 0.1)
        rest = time_path(W, limits, "rest", robot=robot)
        blended = time_path(W, limits, "blended", robot=robot)
        assert blended.duration <= rest.duration * (1 + 1e-12)
        assert validate(blended, None, limits).ok


def test_blended_on_a_subdivided_line_stays_close_to_one_segment(robot, limits):
    """Waypoints on one straight line: blending them costs little over timing the line at once."""
    a, b = np.array([-1.0, -0.5, 0.2, 0.3, -1.0]), np.array([1.0, 0.4, 0.8, -0.6, 1.0])
    W = a + np.linspace(0, 1, 6)[:, None] * (b - a)
    one = time_path([a, b], limits, "rest", robot=robot).duration
    blended = time_path(W, limits, "blended", robot=robot).duration
    rest = time_path(W, limits, "rest", robot=robot).duration
    assert blended < 1.15 * one < rest


def test_blended_blends_are_reduced_to_a_stop_when_they_leave_the_corridor(robot, limits, path):
    """With free space only a thin tube around the polyline, every blend is reduced to a stop."""
    checker = CorridorChecker(robot, path)
    traj = time_path(path, limits, "blended", checker)
    rest = time_path(path, limits, "rest", robot=robot)
    np.testing.assert_array_equal(traj.waypoint_velocities, 0.0)
    assert traj.duration == pytest.approx(rest.duration, rel=1e-12)
    assert validate(traj, checker, limits).ok


def test_blended_keeps_the_blends_that_stay_free(robot, limits, path):
    """An obstacle next to one blend stops only there; the other waypoints keep their speed."""
    free = time_path(path, limits, "blended", robot=robot)
    # the blended motion through waypoint 2 bulges off the polyline; put a box on the bulge
    q_bulge, off = blend_bulge(free, path)
    assert off > 1e-3
    box = BoxChecker(robot, [(q_bulge - 2e-4, q_bulge + 2e-4)])
    assert box.are_free(path).all()
    traj = time_path(path, limits, "blended", box)
    assert validate(traj, box, limits).ok
    assert free.duration <= traj.duration
    assert np.abs(traj.waypoint_velocities[1:-1]).max() > 0.0


def test_fixed_takes_moving_time_per_waypoint(robot, limits, path):
    """method='fixed' takes moving_time per segment when the limits allow it, and is valid."""
    traj = time_path(path, limits, "fixed", robot=robot, moving_time=2.0, accel_time=0.3)
    np.testing.assert_allclose(traj.segment_durations, 2.0, rtol=1e-9)
    assert validate(traj, None, limits).ok
    q, _, _ = traj.sample(np.linspace(0, traj.duration, 500))
    seg = np.minimum.reduce([segment_distance(q, path[i], path[i + 1]) for i in range(len(path) - 1)])
    assert seg.max() < 1e-9
    slow = time_path(path, limits, "fixed", robot=robot, moving_time=0.2, accel_time=0.05)
    assert np.all(slow.segment_durations >= 0.2 - 1e-12)
    assert slow.duration == pytest.approx(time_path(path, limits, "rest", robot=robot).duration, rel=1e-9)


def test_path_objects_and_duplicates_are_accepted(robot, limits, path):
    """A Path-like object with .waypoints works; consecutive duplicate waypoints are dropped."""

    class P:
        waypoints = np.repeat(path, 2, axis=0)

    traj = time_path(P(), limits, "rest", robot=robot)
    assert len(traj.waypoints) == len(path)
    still = time_path([path[0], path[0]], limits, "blended", robot=robot)
    assert still.duration == 0.0
    np.testing.assert_array_equal(still.sample(1.0)[0], path[0])


def test_real_checker_and_planner(robot, limits):
    """A planned path in the swap scene, timed with the real checker, validates collision-free."""
    checker = CollisionChecker(robot, Scene.packaged("swap"))
    start = ik.top_down(robot, (-0.10, 0.225, 0.10), 0.0)[0].q
    goal = ik.top_down(robot, (0.25, 0.075, 0.10), 0.0)[0].q
    p = plan(checker, start, goal, seed=1, time_limit=2.0)
    for method in ("rest", "blended", "fixed"):
        traj = time_path(p, limits, method, checker)
        report = validate(traj, checker, limits)
        assert report.ok and report.n_collision_samples > 1


# ------------------------------------------------------------------ trajectory


def test_samples_are_consistent_derivatives(robot, limits, path):
    """qd and qdd from sample() are the time derivatives of q (central differences)."""
    traj = time_path(path, limits, "blended", robot=robot)
    t = np.linspace(0.01, traj.duration - 0.01, 300)
    h = 1e-6
    q1, _, _ = traj.sample(t - h)
    _, qd, qdd = traj.sample(t)
    q3, _, _ = traj.sample(t + h)
    np.testing.assert_allclose((q3 - q1) / (2 * h), qd, atol=1e-6)
    qd1, qd3 = traj.sample(t - h)[1], traj.sample(t + h)[1]
    np.testing.assert_allclose((qd3 - qd1) / (2 * h), qdd, atol=1e-3)


def test_sample_shapes_and_clamping(robot, limits, path):
    """Scalar t gives (5,), arrays (N,5); outside [0, T] the arm holds the ends at rest."""
    traj = time_path(path, limits, "rest", robot=robot)
    q, qd, qdd = traj.sample(0.5)
    assert q.shape == qd.shape == qdd.shape == (5,)
    q, _, _ = traj.sample([0.0, 0.1])
    assert q.shape == (2, 5)
    q, qd, qdd = traj.sample([-1.0, traj.duration + 1.0])
    np.testing.assert_allclose(q, path[[0, -1]], atol=1e-12)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)
    for bad in (np.nan, [[0.1]], "soon"):
        with pytest.raises(InputError):
            traj.sample(bad)


def test_at_rate_samples_the_trajectory(robot, limits, path):
    """at_rate(hz) samples every 1/hz s from 0 through the end, equal to sample() there."""
    traj = time_path(path, limits, "blended", robot=robot)
    times, Q, QD, _ = traj.at_rate(100.0)
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-12)
    assert times[0] == 0.0 and times[-1] >= traj.duration > times[-2]
    q, qd, _ = traj.sample(times)
    np.testing.assert_array_equal(Q, q)
    np.testing.assert_array_equal(QD, qd)
    np.testing.assert_allclose(Q[-1], path[-1], atol=1e-12)
    for bad in (0.0, -5.0, np.inf, "fast"):
        with pytest.raises(InputError):
            traj.at_rate(bad)


def test_csv_round_trip_is_exact(robot, limits, path, tmp_path):
    """to_csv then from_csv gives back the same trajectory, bit for bit."""
    traj = time_path(path, limits, "blended", robot=robot)
    f = tmp_path / "traj.csv"
    traj.to_csv(f)
    back = Trajectory.from_csv(f)
    for name in ("knots", "position", "velocity", "acceleration", "jerk", "segment", "waypoints",
                 "waypoint_times", "waypoint_velocities"):  # fmt: skip
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    assert back.method == traj.method and back.joint_names == traj.joint_names
    assert validate(back, None, limits).ok


def test_from_csv_rejects_other_files(tmp_path):
    """from_csv on a missing or foreign file raises InputError."""
    with pytest.raises(InputError):
        Trajectory.from_csv(tmp_path / "missing.csv")
    f = tmp_path / "other.csv"
    f.write_text("a,b\n1,2\n")
    with pytest.raises(InputError):
        Trajectory.from_csv(f)


# ------------------------------------------------------------------ validator


def test_validator_catches_limit_violations(robot, limits, path):
    """A trajectory timed for full speed breaks half-speed limits: reported per joint, raisable."""
    traj = time_path(path, limits, "blended", robot=robot)
    slow = limits.scaled(0.5)
    report = validate(traj, None, slow)
    kinds = {v.kind for v in report.violations}
    assert {"velocity", "acceleration", "jerk"} <= kinds
    v = next(v for v in report.violations if v.kind == "velocity")
    j = slow.joint_names.index(v.joint)
    assert abs(v.value) > slow.velocity[j] and abs(v.bound) == slow.velocity[j]
    assert 0.0 <= v.time <= v.end_time <= traj.duration
    with pytest.raises(TrajectoryError, match="beyond its limit"):
        validate(traj, None, slow, raise_on_violation=True)


def test_validator_catches_a_tiny_overshoot(robot, limits):
    """A velocity 1e-6 above its limit is caught (tolerance 1e-9 relative); 1e-12 above is not."""
    traj = time_path([[-1.5, 0, 0, 0, 0], [1.5, 0, 0, 0, 0]], limits, "rest", robot=robot)
    for scale, ok in ((1 - 1e-6, False), (1 - 1e-12, True)):
        lim = limits.with_limits(velocity={"waist": limits.velocity[0] * scale})
        assert validate(traj, None, lim).ok is ok


def test_validator_catches_position_limit(robot, limits, path):
    """Narrowed joint ranges are reported as position violations."""
    traj = time_path(path, limits, "rest", robot=robot)
    lim = Limits(limits.velocity, limits.acceleration, limits.jerk, limits.lower, np.full(5, 1.0))
    report = validate(traj, None, lim)
    pos = [v for v in report.violations if v.kind == "position"]
    assert pos and all(v.joint == "waist" and v.value > 1.0 for v in pos)


def test_validator_catches_collisions_at_the_right_time(robot, limits, path):
    """A joint-space box on the path is reported as a collision when the trajectory is inside it."""
    traj = time_path(path, limits, "rest", robot=robot)
    tm = 0.5 * (traj.waypoint_times[2] + traj.waypoint_times[3])
    qm = traj.sample(tm)[0]
    checker = BoxChecker(robot, [(qm - 0.01, qm + 0.01)])
    report = validate(traj, checker, limits)
    col = [v for v in report.violations if v.kind == "collision"]
    assert len(col) == 1 and col[0].time <= tm <= col[0].end_time
    assert checker.calls == 1  # one batched call


def test_collision_samples_are_dense_enough(robot, limits, path):
    """Consecutive collision samples are at most COLLISION_STEP of joint motion apart."""
    traj = time_path(path, limits, "blended", robot=robot)

    class Recorder(BoxChecker):
        def are_free(self, Q):
            self.Q = np.array(Q)
            return super().are_free(Q)

    rec = Recorder(robot)
    validate(traj, rec, limits)
    gaps = np.abs(np.diff(rec.Q, axis=0)).max(axis=1)
    assert gaps.max() <= COLLISION_STEP
    np.testing.assert_allclose(rec.Q[[0, -1]], path[[0, -1]], atol=1e-12)


def test_validator_catches_discontinuities(robot, limits, path):
    """A position jump injected at one interval is reported as a continuity violation there."""
    traj = time_path(path, limits, "rest", robot=robot)
    P = traj.position.copy()
    k = len(P) // 2
    P[k, 1] += 1e-6
    broken = replace(traj, position=P)
    report = validate(broken, None, limits)
    cont = [v for v in report.violations if v.kind == "continuity"]
    assert cont and cont[0].joint == "shoulder" and cont[0].time == pytest.approx(traj.knots[k])


def test_time_path_never_returns_an_invalid_trajectory(robot, limits, path):
    """A path whose waypoint is in an obstacle raises TrajectoryError for every method."""
    checker = BoxChecker(robot, [(path[2] - 0.01, path[2] + 0.01)])
    for method in ("rest", "blended", "fixed"):
        with pytest.raises(TrajectoryError, match="collision"):
            time_path(path, limits, method, checker)


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "waypoints",
    [
        np.zeros((1, 5)),
        np.zeros((3, 4)),
        [[0, 0, 0, 0, 0], [np.nan, 0, 0, 0, 0]],
        [[0, 0, 0, 0, 0], [0, 0, 3.0, 0, 0]],  # elbow beyond its range
        "path",
    ],
)
def test_bad_waypoints_raise(robot, limits, waypoints):
    """Too few, misshapen, non-finite or out-of-range waypoints raise InputError."""
    with pytest.raises(InputError):
        time_path(waypoints, limits, "rest", robot=robot)


def test_bad_arguments_raise(robot, limits, path):
    """An unknown method, a non-Limits limits or bad SDK times raise InputError."""
    with pytest.raises(InputError, match="method"):
        time_path(path, limits, "smooth", robot=robot)
    with pytest.raises(InputError, match="Limits"):
        time_path(path, {"velocity": 1.0}, "rest", robot=robot)
    with pytest.raises(InputError):
        time_path(path, limits, "fixed", robot=robot, moving_time=-1.0)
    with pytest.raises(InputError):
        time_path(path, limits, "fixed", robot=robot, moving_time=1.0, accel_time=0.8)
    with pytest.raises(InputError):
        validate("trajectory", None, limits)


def test_exact_limit_check_agrees_with_the_1ms_samples(robot, limits, path):
    """The closed-form limit check and the 1 ms sampled one give the same verdict and report."""
    rng = np.random.default_rng(3)
    traj = time_path(path, limits, "blended", robot=robot)
    _, qd, qdd = traj.sample(np.linspace(0.0, traj.duration, 4001))
    peak_v, peak_a = np.abs(qd).max(axis=0), np.abs(qdd).max(axis=0)
    verdicts = []
    for k in range(16):
        # one limit at the trajectory's own peak (from 0.25 ms samples) times 1 -+ 1e-4, the rest loose
        vel, acc = 1.01 * peak_v, 1.01 * peak_a
        j = k % 5
        f = rng.uniform(0.9999, 1.0001)
        if k % 2:
            vel[j] = peak_v[j] * f
        else:
            acc[j] = peak_a[j] * f
        lim = limits.with_limits(velocity=np.maximum(vel, 1e-3), acceleration=np.maximum(acc, 1e-3))
        exact, sampled = validate(traj, None, lim), validate(traj, None, lim, sampled=True)
        assert exact.ok == sampled.ok
        assert exact.violations == sampled.violations
        verdicts.append(exact.ok)
    assert any(verdicts) and not all(verdicts)  # both verdicts occurred
    assert validate(traj, None, limits, sampled=True).n_limit_samples >= traj.duration / 1e-3


def test_reduced_blends_stay_within_the_velocity_limit(robot, limits):
    """A blend reduced to its part along a segment is clipped to the limits: no ruckig error escapes."""
    W = np.array(
        [
            [-1.643, 0.0, -0.101, -0.943, 0.0],
            [-1.109, 0.0, 0.09, -1.695, 0.0],
            [0.121, 0.0, -0.25, -1.354, 0.0],
            [0.796, 0.0, -0.321, -1.059, 0.0],
        ]
    )
    traj = time_path(W, limits, "blended", CorridorChecker(robot, W))
    assert validate(traj, CorridorChecker(robot, W), limits).ok
    assert np.all(np.abs(traj.waypoint_velocities) <= limits.velocity)


class RecordingChecker(BoxChecker):
    """A BoxChecker that keeps every configuration it was asked about."""

    def __init__(self, robot, boxes=()):
        super().__init__(robot, boxes)
        self.seen = []

    def are_free(self, Q):
        self.seen.append(np.array(Q, float))
        return super().are_free(Q)


def test_validate_checks_the_configurations_time_path_checked(robot, limits, path):
    """validate() samples the same configurations the blend search checked (to rounding)."""
    free = time_path(path, limits, "blended", robot=robot)
    q_bulge, off = blend_bulge(free, path)
    h = min(0.5 * off, COLLISION_STEP)
    box = [(q_bulge - h, q_bulge + h)]  # on the bulge of one blend, off the polyline: that blend is reduced
    search = RecordingChecker(robot, box)
    traj = time_path(path, limits, "blended", search)
    again = RecordingChecker(robot, box)
    assert validate(traj, again, limits).ok
    seen, checked = np.vstack(search.seen), np.vstack(again.seen)
    assert len(seen) > len(checked)  # the search also checked the blends it gave up
    nearest = np.array([np.abs(seen - q).max(axis=1).min() for q in checked])
    assert nearest.max() < 1e-9


def test_screened_segment_checks_each_sample_configuration_once(robot, limits, path):
    """The blend search's screen and finish check each collision sample of a segment exactly once."""
    from rx200_opt.timing.sampling import collision_samples
    from rx200_opt.timing.validation import SegmentCheck

    traj = time_path(path, limits, "blended", robot=robot)
    sl = traj.segment_slice(1)
    knots = traj.knots[sl.start : sl.stop + 1] - traj.knots[sl.start]
    pieces = (knots, *(X[sl] for X in (traj.position, traj.velocity, traj.acceleration, traj.jerk)))
    seg = SegmentCheck(pieces)
    rec = RecordingChecker(robot)
    seg.screen(limits, robot.lower, robot.upper, rec)
    assert len(rec.seen) >= 1 and sum(map(len, rec.seen)) < len(seg.times)  # the screen is coarse
    seg.finish(rec)
    times, Q = collision_samples(*pieces)
    seen = np.vstack(rec.seen)
    assert np.array_equal(seg.times, times) and np.array_equal(seg.Q, Q)  # computed lazily, same numbers
    assert len(seen) == len(Q) and np.array_equal(np.unique(seen, axis=0), np.unique(Q, axis=0))


class SlabChecker:
    """Obstacles hugging segment 0 of W: collides within ``radius`` of its line (but not on it) over u in [0, 0.9]."""

    def __init__(self, robot, W, radius=0.05, tube=1e-6):
        self.robot = robot
        self.a, self.d = np.asarray(W[0], float), np.asarray(W[1], float) - np.asarray(W[0], float)
        self.radius, self.tube = radius, tube

    def are_free(self, Q):
        Q = np.atleast_2d(Q)
        u = (Q - self.a) @ self.d / (self.d @ self.d)
        dist = np.linalg.norm(Q - (self.a + u[:, None] * self.d), axis=1)
        return ~((dist > self.tube) & (dist < self.radius) & (u >= 0.0) & (u <= 0.9))


def test_a_reduced_blend_keeps_moving_along_its_tight_segment(robot, limits):
    """A short tight segment into a waypoint, a long free one out: the blend is reduced to a velocity
    along the tight segment of at least BLEND_ALONG of the fastest motion along it (more than the
    component along it of the blend that mostly follows the long segment)."""
    from rx200_opt.timing import BLEND_ALONG

    W = np.array([np.zeros(5), [0.1, 0, 0, 0, 0], [1.3, 0, 0.6, 0, 0]])
    checker = SlabChecker(robot, W)
    free = time_path(W, limits, "blended", robot=robot)
    assert not validate(free, checker, limits).ok  # the unreduced blend bulges into the slab
    traj = time_path(W, limits, "blended", checker)
    assert validate(traj, checker, limits).ok
    v = traj.waypoint_velocities[1]
    assert np.allclose(v[1:], 0.0, atol=1e-12)  # along segment 0 (the waist) only
    assert v[0] >= BLEND_ALONG * limits.velocity[0] * (1 - 1e-6) > free.waypoint_velocities[1][0]
    assert traj.duration < time_path(W, limits, "rest", robot=robot).duration


def test_a_reduced_blend_is_never_slower_than_a_stop(robot, limits):
    """Where moving on along the tight segment would make the turn into the other one slower than
    stopping (a perpendicular long segment), the reduction skips to a slower blend or a stop."""
    W = np.array([np.zeros(5), [0.1, 0, 0, 0, 0], [0.1, 0, 1.0, 0, 0]])
    checker = SlabChecker(robot, W)
    traj = time_path(W, limits, "blended", checker)
    assert validate(traj, checker, limits).ok
    assert traj.duration <= time_path(W, limits, "rest", robot=robot).duration * (1 + 1e-12)


def test_certified_validation_leaves_out_the_blocks_the_checker_excludes(robot):
    """A motion through a block the checker leaves out (the one being grasped) is certified free, in any thread.

    The certificate asks twin checkers with wider margins; they must leave out the same blocks, or
    the samples beside the block could never be vouched for and the motion would be refused.
    """
    qm = np.array([0.0, 0.0, 0.3, 0.6, 0.0])
    p = robot.fk(qm)[:3, 3]
    sweep = np.array([0.35, 0, 0, 0, 0])
    limits = Limits.default(robot)
    traj = time_path(np.array([qm - sweep, qm + sweep]), limits, "rest")
    hit = CollisionChecker(robot, Scene([Block("b", (p[0], p[1] - 0.01, p[2] + 0.06), size=0.01)]))
    assert not validate(traj, hit, limits, certify=True).ok
    with hit.excluding("b"):
        assert validate(traj, hit, limits, certify=True).ok
        with ThreadPoolExecutor(1) as pool:  # another thread's queries keep every block
            assert not pool.submit(validate, traj, hit, limits, certify=True).result().ok
    assert not validate(traj, hit, limits, certify=True).ok


def test_certified_validation_finds_a_collision_between_the_samples(robot, monkeypatch):
    """validate(certify=True) proves the motion between the collision samples free, or reports where it is not.

    A waist sweep whose gripper passes through a 1 cm block only for |waist| < 0.1 rad: with the
    collision samples 0.25 rad apart they straddle it and the sampled check passes; the certified
    one finds the collision between them. With the block out of the way both pass, and at the
    validator's own spacing both find it.
    """
    from rx200_opt.timing import sampling

    qm = np.array([0.0, 0.0, 0.3, 0.6, 0.0])
    p = robot.fk(qm)[:3, 3]
    sweep = np.array([0.35, 0, 0, 0, 0])
    W = np.array([qm - sweep, qm + sweep])
    limits = Limits.default(robot)
    traj = time_path(W, limits, "rest")
    hit = CollisionChecker(robot, Scene([Block("b", (p[0], p[1] - 0.01, p[2] + 0.06), size=0.01)]))
    away = CollisionChecker(robot, Scene([Block("b", (p[0], p[1] - 0.01, p[2] + 0.2), size=0.01)]))
    assert not validate(traj, hit, limits).ok and not validate(traj, hit, limits, certify=True).ok
    assert validate(traj, away, limits, certify=True).ok
    monkeypatch.setattr(sampling, "COLLISION_STEP", 0.25)
    assert validate(traj, hit, limits).ok  # the samples straddle the block
    report = validate(traj, hit, limits, certify=True)
    (v,) = report.violations
    assert v.kind == "collision" and v.value > 0 and "between the samples" in v.detail
    q = traj.sample(0.5 * (v.time + v.end_time))[0]
    assert abs(q[0]) < 0.1 and not hit.is_free(q)
    assert validate(traj, away, limits, certify=True).ok
