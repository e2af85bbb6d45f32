"""Time-optimal, jerk-limited timing of joint-space paths with ruckig, and a validator.

The ROB 550 report sets the accelerate time and moving time of every motion by hand and names as
future work (Sec. III) "assign them based on the length of the path and distribution of the
obstacles"; the Interbotix SDK commands every waypoint with moving_time 2.0 s and accel_time 0.3 s.
Here :func:`time_path` times a planner's waypoints under per-joint velocity, acceleration and jerk
limits (:class:`Limits`) with ruckig's time-optimal state-to-state solver, and :func:`validate`
proves the result: every :class:`Trajectory` that :func:`time_path` returns has passed it.

Three methods, all through the same code and the same :class:`Trajectory` representation:

* ``"rest"``: ruckig rest-to-rest on each segment with phase synchronisation. Every joint follows
  the same normalised profile, so the motion stays exactly on the straight joint-space segment the
  planner checked (deviation about 1e-16 rad).
* ``"blended"``: the arm passes through the interior waypoints without stopping. The pass-through
  velocities are chosen to minimise the total duration of the chain of ruckig state-to-state
  segments (Community ruckig has no offline intermediate waypoints): dynamic programming over a
  ladder of candidates per waypoint, then a joint-by-joint refinement. Such segments leave the
  straight line, so the result is validated (limits, joint range and collisions with the checker's
  margin); the waypoint nearer to each violation is slowed down round by round (first across the
  failing segment), waypoint by waypoint, down to a stop, where the segment is the checked straight
  line again.
* ``"fixed"``: the hand-set baseline of the Interbotix SDK: every waypoint is a rest-to-rest move of
  ``moving_time`` with velocity ramps of about ``accel_time``; a segment the limits cannot fit into
  ``moving_time`` takes the shortest time they allow instead.

A trajectory is stored exactly, as ruckig computes it: piecewise constant jerk. Interval ``k`` spans
``[knots[k], knots[k+1]]`` and holds ``q(t) = q_k + qd_k s + qdd_k s^2 / 2 + jerk_k s^3 / 6`` with
``s = t - knots[k]``.
"""

from __future__ import annotations

import csv
import itertools
import math
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt
from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization
from ruckig import Trajectory as RuckigTrajectory

from rx200_opt import pieces as kernels
from rx200_opt.errors import InputError, TrajectoryError
from rx200_opt.robot import JOINT_NAMES, Robot, as_configurations, as_scalar

if TYPE_CHECKING:
    from rx200_opt.collision import CollisionChecker

__all__ = [
    "ACCELERATION_TIME",
    "COLLISION_STEP",
    "CONTINUITY_TOLERANCE",
    "JERK_TIME",
    "LIMIT_SAMPLE_PERIOD",
    "LIMIT_TOLERANCE",
    "Limits",
    "Trajectory",
    "ValidationReport",
    "Violation",
    "time_path",
    "validate",
]

#: Default acceleration limit as a ramp time: a joint reaches its URDF velocity limit from rest in
#: this time [s]. It is the Interbotix SDK's own default accel_time, i.e. ramps the arm already runs.
ACCELERATION_TIME = 0.3

#: Default jerk limit as a ramp time: a joint reaches its acceleration limit from zero in this time
#: [s] (jerk = acceleration / JERK_TIME): a sixth of the acceleration ramp, the acceleration
#: changing at a 20 Hz rate, well inside the servos' position-loop bandwidth.
JERK_TIME = 0.05

#: Sampling period of the limit checks in :func:`validate` [s].
LIMIT_SAMPLE_PERIOD = 1e-3

#: Relative tolerance of the limit checks.
LIMIT_TOLERANCE = 1e-9

#: Tolerance of the continuity checks: jumps of position up to this many [rad], of velocity and
#: acceleration up to this fraction of their limits. Ruckig's time-synchronised profiles carry
#: rounding jumps of about 1e-9 rad between their phases; 1e-7 rad is 17 nm at the tool.
CONTINUITY_TOLERANCE = 1e-7

#: Largest joint motion between two collision samples in :func:`validate` [rad] (max over joints).
COLLISION_STEP = 0.005

#: The Interbotix SDK's default moving_time and accel_time per waypoint [s].
SDK_MOVING_TIME = 2.0
SDK_ACCEL_TIME = 0.3

#: Pass-through velocities tried at each interior waypoint by ``method="blended"``, as multiples of
#: the waypoint's tangent ``(q[i+1] - q[i-1]) / (T[i-1] + T[i])`` (``T``: the rest-to-rest durations
#: of the two adjacent segments; each joint clipped to its velocity limit). Ascending: index 0 is a
#: stop. The rungs above 1.5 let a path of many short collinear segments reach full speed; the
#: joint-by-joint refinement (:func:`_refine_joints`) then moves individual joints off the ladder.
BLEND_SCALES: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)

#: The rungs of :data:`BLEND_SCALES` the dynamic programme runs on (a stop and the tangent) before
#: the coordinate descent over all of them.
BLEND_COARSE: tuple[int, ...] = (0, 2)

#: A blend that fails validation is reduced one step per round: the part of its pass-through
#: velocity across the failing segment is scaled by BLEND_REDUCTION per round and then dropped,
#: then the part along the segment halves, and after BLEND_REDUCTIONS rounds the waypoint stops.
BLEND_REDUCTION = 0.7
BLEND_REDUCTIONS = 6

#: The velocity along a failing segment that a reduced blend keeps is at least this fraction of the
#: fastest motion along the segment within the velocity limits (and the blend's own component along
#: it where that is faster). On the planner benchmark's paths: 1.3 % shorter in total than keeping
#: the component alone, and the swap mission 0.836 of rest instead of 0.850 (0.3: 0.6 %, 0.843;
#: 0.7: 0.8 % longer, 0.830).
BLEND_ALONG = 0.5

#: Ruckig's results that carry a trajectory.
_OK = (Result.Working, Result.Finished)

Method = Literal["blended", "rest", "fixed"]
_METHODS = ("blended", "rest", "fixed")


# ----------------------------------------------------------------------------------------------
# Limits
# ----------------------------------------------------------------------------------------------


def _limit_vector(value: npt.ArrayLike, name: str, n: int, allow_inf: bool = False) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be {n} positive numbers, got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InputError(f"{name} must have shape ({n},) (one value per joint), got shape {arr.shape}")
    bad = np.isnan(arr) | (arr <= 0.0) | (np.isinf(arr) & (not allow_inf))
    if np.any(bad):
        i = int(np.argmax(bad))
        raise InputError(f"{name}[{i}] = {arr[i]} is not a positive finite limit; give a value > 0")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Limits:
    """Per-joint kinematic limits for timing and validation.

    Attributes:
        velocity: Maximum |joint velocity| (5,) [rad/s].
        acceleration: Maximum |joint acceleration| (5,) [rad/s^2].
        jerk: Maximum |joint jerk| (5,) [rad/s^3].
        lower: Lower joint position limits (5,) [rad], or None to take them from the robot.
        upper: Upper joint position limits (5,) [rad], or None to take them from the robot.
        joint_names: Joint names, in order, for per-joint overrides and messages.

    Raises:
        InputError: A limit that is not positive and finite, a wrong shape, or lower > upper.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    joint_names: tuple[str, ...] = field(default=JOINT_NAMES)

    def __post_init__(self) -> None:
        names = tuple(str(n) for n in self.joint_names)
        n = len(names)
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "velocity", _limit_vector(self.velocity, "velocity", n))
        object.__setattr__(self, "acceleration", _limit_vector(self.acceleration, "acceleration", n))
        object.__setattr__(self, "jerk", _limit_vector(self.jerk, "jerk", n))
        if (self.lower is None) != (self.upper is None):
            raise InputError("give both lower and upper position limits, or neither")
        if self.lower is not None:
            lo, _ = as_configurations(self.lower, n, "lower")
            hi, _ = as_configurations(self.upper, n, "upper")
            lo, hi = lo[0].copy(), hi[0].copy()
            if np.any(lo > hi):
                i = int(np.argmax(lo > hi))
                raise InputError(f"lower[{i}] = {lo[i]} rad is above upper[{i}] = {hi[i]} rad ({names[i]})")
            lo.setflags(write=False)
            hi.setflags(write=False)
            object.__setattr__(self, "lower", lo)
            object.__setattr__(self, "upper", hi)

    @classmethod
    def default(
        cls,
        robot: Robot,
        speed: float = 1.0,
        *,
        velocity: Mapping[str | int, float] | npt.ArrayLike | None = None,
        acceleration: Mapping[str | int, float] | npt.ArrayLike | None = None,
        jerk: Mapping[str | int, float] | npt.ArrayLike | None = None,
    ) -> Limits:
        """The default limits of a robot, optionally slowed down and overridden per joint.

        Velocity: the URDF's velocity limits (pi rad/s, shoulder 1 rad/s on the RX-200).
        Acceleration: velocity / :data:`ACCELERATION_TIME` (reach full speed in 0.3 s, the SDK's
        accel_time). Jerk: acceleration / :data:`JERK_TIME` (reach full acceleration in 0.1 s).
        Position limits: the URDF's.

        Args:
            robot: The robot whose URDF gives the limits.
            speed: Speed fraction in (0, 1], applied by :meth:`scaled` after the overrides.
            velocity: Overrides [rad/s]: a mapping from joint name (or index) to value, or a full (5,)
                array.
            acceleration: Overrides [rad/s^2], as ``velocity``.
            jerk: Overrides [rad/s^3], as ``velocity``.

        Returns:
            The limits.

        Raises:
            InputError: A bad speed fraction, joint name or limit value.
        """
        v = np.asarray(robot.velocity_limit, dtype=np.float64).copy()
        a = v / ACCELERATION_TIME
        j = a / JERK_TIME
        lim = cls(v, a, j, robot.lower, robot.upper, tuple(robot.joint_names))
        lim = lim.with_limits(velocity=velocity, acceleration=acceleration, jerk=jerk)
        return lim.scaled(speed)

    def scaled(self, speed: float) -> Limits:
        """These limits slowed down by a speed fraction (a pure time scaling).

        Velocity scales by ``speed``, acceleration by ``speed**2`` and jerk by ``speed**3``, so any
        trajectory within these limits, played ``1/speed`` times slower, is within the new ones.

        Args:
            speed: Fraction in (0, 1].

        Raises:
            InputError: ``speed`` not in (0, 1].
        """
        f = as_scalar(speed, "speed", positive=True, maximum=1.0, hint="a fraction of the limits")
        if f == 1.0:
            return self
        return Limits(
            self.velocity * f, self.acceleration * f**2, self.jerk * f**3, self.lower, self.upper, self.joint_names
        )

    def with_limits(
        self,
        *,
        velocity: Mapping[str | int, float] | npt.ArrayLike | None = None,
        acceleration: Mapping[str | int, float] | npt.ArrayLike | None = None,
        jerk: Mapping[str | int, float] | npt.ArrayLike | None = None,
    ) -> Limits:
        """A copy with some limits replaced, per joint (mapping name or index -> value) or whole.

        Raises:
            InputError: An unknown joint name or index, or a bad value.
        """
        return Limits(
            self._override(self.velocity, velocity, "velocity"),
            self._override(self.acceleration, acceleration, "acceleration"),
            self._override(self.jerk, jerk, "jerk"),
            self.lower,
            self.upper,
            self.joint_names,
        )

    def _override(self, base: np.ndarray, new: Any, name: str) -> np.ndarray:
        if new is None:
            return base
        if not isinstance(new, Mapping):
            return _limit_vector(new, name, len(self.joint_names))
        out = base.copy()
        for key, value in new.items():
            if isinstance(key, str):
                if key not in self.joint_names:
                    raise InputError(
                        f"{name} override for unknown joint {key!r}; joints: {', '.join(self.joint_names)}"
                    )
                i = self.joint_names.index(key)
            elif isinstance(key, int | np.integer) and 0 <= int(key) < len(out):
                i = int(key)
            else:
                raise InputError(f"{name} override key must be a joint name or index 0..{len(out) - 1}, got {key!r}")
            try:
                out[i] = float(value)
            except (TypeError, ValueError) as exc:
                raise InputError(f"{name} override for {self.joint_names[i]} must be a number, got {value!r}") from exc
        return _limit_vector(out, name, len(out))

    def __repr__(self) -> str:
        def fmt(x: np.ndarray | None) -> str:
            return "None" if x is None else "[" + ", ".join(f"{v:.4g}" for v in x) + "]"

        return (
            f"Limits(velocity={fmt(self.velocity)}, acceleration={fmt(self.acceleration)}, "
            f"jerk={fmt(self.jerk)}, lower={fmt(self.lower)}, upper={fmt(self.upper)})"
        )


# ----------------------------------------------------------------------------------------------
# Trajectory
# ----------------------------------------------------------------------------------------------


def _readonly(x: npt.ArrayLike, dtype: Any = np.float64) -> np.ndarray:
    arr = np.array(x, dtype=dtype)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed joint trajectory: piecewise constant jerk, exactly as ruckig computed it.

    Attributes:
        knots: Interval boundaries (M+1,) [s], from 0 to the duration, non-decreasing.
        position: Joint positions at the start of each interval (M, n) [rad].
        velocity: Joint velocities at the start of each interval (M, n) [rad/s].
        acceleration: Joint accelerations at the start of each interval (M, n) [rad/s^2].
        jerk: Constant joint jerk in each interval (M, n) [rad/s^3].
        segment: Index of the waypoint-to-waypoint segment each interval belongs to (M,).
        waypoints: The waypoints passed through (K, n) [rad].
        waypoint_times: When each waypoint is passed (K,) [s].
        waypoint_velocities: The velocity at each waypoint (K, n) [rad/s] (zero at the ends, and
            everywhere for ``rest`` and ``fixed``).
        method: How the trajectory was timed: "blended", "rest", "fixed" (or what a file said).
        joint_names: The joints, in order.

    Raises:
        InputError: Inconsistent shapes or non-finite values.
    """

    knots: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    segment: np.ndarray
    waypoints: np.ndarray
    waypoint_times: np.ndarray
    waypoint_velocities: np.ndarray
    method: str = "blended"
    joint_names: tuple[str, ...] = field(default=JOINT_NAMES)

    def __post_init__(self) -> None:
        for name in ("knots", "position", "velocity", "acceleration", "jerk", "waypoints", "waypoint_times",
                     "waypoint_velocities"):  # fmt: skip
            arr = _readonly(getattr(self, name))
            if not np.all(np.isfinite(arr)):
                raise InputError(f"trajectory {name} has non-finite values")
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "segment", _readonly(self.segment, np.int64))
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        n = len(self.joint_names)
        M = self.knots.shape[0] - 1
        if self.knots.ndim != 1 or M < 1:
            raise InputError(f"trajectory knots must be a vector of at least 2 times, got shape {self.knots.shape}")
        if np.any(np.diff(self.knots) < 0) or self.knots[0] != 0.0:
            raise InputError("trajectory knots must start at 0 and be non-decreasing")
        for name in ("position", "velocity", "acceleration", "jerk"):
            if getattr(self, name).shape != (M, n):
                raise InputError(f"trajectory {name} must have shape ({M}, {n}), got {getattr(self, name).shape}")
        if self.segment.shape != (M,):
            raise InputError(f"trajectory segment must have shape ({M},), got {self.segment.shape}")
        K = self.waypoints.shape[0]
        if self.waypoints.shape != (K, n) or self.waypoint_velocities.shape != (K, n) or K < 1:
            raise InputError(f"trajectory waypoints and waypoint_velocities must have shape (K, {n})")
        if self.waypoint_times.shape != (K,):
            raise InputError(f"trajectory waypoint_times must have shape ({K},), got {self.waypoint_times.shape}")

    @classmethod
    def _trusted(cls, *values: Any) -> Trajectory:
        """A trajectory from arrays this module computed (consistent by construction): no checks.

        The same object :meth:`__init__` makes (the fields in its order, read-only arrays), without
        the shape and finiteness checks that guard user data (about a tenth of the timing of a
        short path). Each array must be new (it is frozen in place, not copied).
        """
        traj = object.__new__(cls)
        for f, value in zip(_TRAJECTORY_FIELDS, values, strict=True):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(traj, f, value)
        return traj

    # -- queries ---------------------------------------------------------------------------------

    @property
    def duration(self) -> float:
        """Total duration [s]."""
        return float(self.knots[-1])

    @property
    def n_segments(self) -> int:
        """Number of waypoint-to-waypoint segments."""
        return max(len(self.waypoints) - 1, 0)

    @property
    def segment_durations(self) -> np.ndarray:
        """Duration of each waypoint-to-waypoint segment (K-1,) [s]."""
        return np.diff(self.waypoint_times)

    def _evaluate(self, t: npt.ArrayLike) -> tuple[np.ndarray, ...]:
        try:
            tt = np.asarray(t, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"t must be a time or array of times [s], got {t!r}") from exc
        if tt.ndim > 1:
            raise InputError(f"t must be a scalar or a 1-D array of times [s], got shape {tt.shape}")
        if not np.all(np.isfinite(tt)):
            raise InputError("t has non-finite values; give times in [s]")
        tc = np.clip(np.atleast_1d(tt), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.knots, tc, side="right") - 1, 0, len(self.knots) - 2)
        s = (tc - self.knots[k])[:, None]
        p0, v0, a0, j = self.position[k], self.velocity[k], self.acceleration[k], self.jerk[k]
        q = p0 + s * (v0 + s * (a0 / 2 + s * j / 6))
        qd = v0 + s * (a0 + s * j / 2)
        qdd = a0 + s * j
        j = j.copy()
        # Before the start and past the end the arm holds its initial / final configuration.
        held = (np.atleast_1d(tt) > self.duration) | (np.atleast_1d(tt) < 0.0)
        qd[held] = 0.0
        qdd[held] = 0.0
        j[held] = 0.0
        if tt.ndim == 0:
            return q[0], qd[0], qdd[0], j[0]
        return q, qd, qdd, j

    def sample(self, t: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities and accelerations at time(s) ``t``.

        Times are clamped to [0, duration]: before the start and after the end the arm holds its
        initial and final configuration at rest.

        Args:
            t: A time or a 1-D array of N times [s].

        Returns:
            ``(q, qd, qdd)``, each (n,) for a scalar ``t`` or (N, n) [rad, rad/s, rad/s^2].

        Raises:
            InputError: ``t`` not numeric, not finite or more than 1-D.
        """
        q, qd, qdd, _ = self._evaluate(t)
        return q, qd, qdd

    def sample_jerk(self, t: npt.ArrayLike) -> np.ndarray:
        """Joint jerk at time(s) ``t`` [rad/s^3] ((n,) or (N, n)); the right-hand value at knots."""
        return self._evaluate(t)[3]

    def at_rate(self, hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The trajectory sampled at a control rate, for streaming to the arm.

        Args:
            hz: Control rate [Hz], > 0.

        Returns:
            ``(times, Q, QD, QDD)``: times ``0, 1/hz, 2/hz, ...`` up to the first one at or past the
            end (N,) [s] (there the arm holds its final state), and the samples (N, n).

        Raises:
            InputError: ``hz`` not a positive finite number.
        """
        f = as_scalar(hz, "hz (the control rate)", positive=True, unit="Hz")
        n = math.ceil(self.duration * f - 1e-9)
        times = np.arange(n + 1, dtype=np.float64) / f
        q, qd, qdd = self.sample(times)
        return times, q, qd, qdd

    def segment_slice(self, i: int) -> slice:
        """The intervals (rows of ``position`` etc.) of waypoint-to-waypoint segment ``i``."""
        idx = np.flatnonzero(self.segment == i)
        if idx.size == 0:
            raise InputError(f"segment {i} does not exist; the trajectory has {self.n_segments} segments")
        return slice(int(idx[0]), int(idx[-1]) + 1)

    # -- files -------------------------------------------------------------------------------------

    def to_csv(self, path: str | Path) -> None:
        """Write the exact trajectory (its constant-jerk intervals) to a CSV file.

        Comment lines (``#``) hold the method, the joint names and the waypoints with their times
        and velocities; the table has one row per interval (``t``, ``segment``, then ``q_*``,
        ``qd_*``, ``qdd_*``, ``jerk_*`` per joint) and a last row at the end time with the final
        state. Numbers are written with 17 significant digits, so :meth:`from_csv` gives back the
        same trajectory bit for bit. For samples at a control rate use :meth:`at_rate`.
        """
        n = len(self.joint_names)
        qf, qdf, qddf, _ = self._evaluate(self.duration)
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            fh.write("# rx200-opt trajectory: piecewise constant jerk, SI units (rad, s)\n")
            w.writerow(["# method", self.method])
            w.writerow(["# joints", *self.joint_names])
            for k in range(len(self.waypoints)):
                w.writerow(
                    ["# waypoint", k, _f(self.waypoint_times[k]), *map(_f, self.waypoints[k]),
                     *map(_f, self.waypoint_velocities[k])]
                )  # fmt: skip
            header = ["t", "segment"]
            for kind in ("q", "qd", "qdd", "jerk"):
                header += [f"{kind}_{name}" for name in self.joint_names]
            w.writerow(header)
            for k in range(len(self.knots) - 1):
                w.writerow(
                    [_f(self.knots[k]), int(self.segment[k]), *map(_f, self.position[k]), *map(_f, self.velocity[k]),
                     *map(_f, self.acceleration[k]), *map(_f, self.jerk[k])]
                )  # fmt: skip
            w.writerow([_f(self.duration), -1, *map(_f, qf), *map(_f, qdf), *map(_f, qddf), *(["0"] * n)])

    @classmethod
    def from_csv(cls, path: str | Path) -> Trajectory:
        """Read a trajectory written by :meth:`to_csv`.

        Raises:
            InputError: The file is missing or not a trajectory file of this format.
        """
        try:
            with open(path, newline="") as fh:
                rows = list(csv.reader(fh))
        except OSError as exc:
            raise InputError(f"cannot read trajectory file {str(path)!r}: {exc}") from exc
        try:
            method = next(r[1] for r in rows if r and r[0] == "# method")
            names = tuple(next(r[1:] for r in rows if r and r[0] == "# joints"))
            n = len(names)
            wp = np.array([[float(x) for x in r[2:]] for r in rows if r and r[0] == "# waypoint"])
            start = next(i for i, r in enumerate(rows) if r and r[0] == "t")
            data = np.array([[float(x) for x in r] for r in rows[start + 1 :] if r])
            if wp.shape[1] != 1 + 2 * n or data.shape[1] != 2 + 4 * n or len(data) < 2:
                raise ValueError("wrong number of columns or rows")
        except (StopIteration, ValueError, IndexError) as exc:
            raise InputError(f"{str(path)!r} is not an rx200-opt trajectory CSV file: {exc}") from exc
        body = data[:-1]
        return cls(
            knots=data[:, 0],
            position=body[:, 2 : 2 + n],
            velocity=body[:, 2 + n : 2 + 2 * n],
            acceleration=body[:, 2 + 2 * n : 2 + 3 * n],
            jerk=body[:, 2 + 3 * n : 2 + 4 * n],
            segment=body[:, 1].astype(np.int64),
            waypoints=wp[:, 1 : 1 + n],
            waypoint_times=wp[:, 0],
            waypoint_velocities=wp[:, 1 + n :],
            method=method,
            joint_names=names,
        )

    def __repr__(self) -> str:
        return (
            f"Trajectory(method={self.method!r}, duration={self.duration:.4f} s, waypoints={len(self.waypoints)}, "
            f"intervals={len(self.knots) - 1})"
        )


#: The fields of :class:`Trajectory`, in order (for :meth:`Trajectory._trusted`).
_TRAJECTORY_FIELDS = tuple(f.name for f in fields(Trajectory))


def _f(x: float) -> str:
    return repr(float(x))


# ----------------------------------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Violation:
    """One run of consecutive samples that break the same bound on the same joint.

    Attributes:
        kind: "position", "velocity", "acceleration", "jerk", "continuity" or "collision".
        time: When the run starts [s].
        end_time: When it ends [s].
        joint: The joint's name ("" for a collision).
        value: The worst value in the run (for a continuity break: the jump; for a collision: the
            number of colliding samples).
        bound: The bound broken (the signed limit; 0 for a collision or a continuity break).
        detail: Free text: for a collision, the configuration and, if the checker tells, the
            colliding pairs; for a continuity break, the quantity that jumps.
    """

    kind: str
    time: float
    end_time: float
    joint: str
    value: float
    bound: float
    detail: str = ""

    def __str__(self) -> str:
        where = (
            f"t = {self.time:.4f} s" if self.end_time == self.time else f"t = {self.time:.4f}..{self.end_time:.4f} s"
        )
        if self.kind == "collision":
            return f"collision at {where} ({int(self.value)} samples) {self.detail}".rstrip()
        if self.kind == "continuity":
            return f"{self.detail} of {self.joint} jumps by {self.value:.3g} at {where}"
        return f"{self.kind} of {self.joint} = {self.value:.6g} beyond its limit {self.bound:.6g} at {where}"


@dataclass(frozen=True)
class ValidationReport:
    """What :func:`validate` found.

    Attributes:
        violations: Every violation found, ordered by time.
        n_limit_samples: Number of times at which limits were checked.
        n_collision_samples: Number of configurations collision-checked (0 without a checker).
    """

    violations: tuple[Violation, ...]
    n_limit_samples: int
    n_collision_samples: int

    @property
    def ok(self) -> bool:
        """True when nothing was violated."""
        return not self.violations

    def raise_if_invalid(self) -> None:
        """Raise :class:`TrajectoryError` listing the violations, if there are any."""
        if self.violations:
            shown = "; ".join(str(v) for v in self.violations[:8])
            more = f" (and {len(self.violations) - 8} more)" if len(self.violations) > 8 else ""
            raise TrajectoryError(
                f"trajectory is invalid: {len(self.violations)} violation(s): {shown}{more}. "
                "Lower the pass-through speeds (method='rest'), slow the limits down or re-plan."
            )

    def __str__(self) -> str:
        if self.ok:
            return f"valid ({self.n_limit_samples} limit samples, {self.n_collision_samples} collision samples)"
        return "\n".join(str(v) for v in self.violations)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Start and end (inclusive) indices of the runs of True in a boolean vector."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _eval_intervals(
    knots: np.ndarray,
    P: np.ndarray,
    V: np.ndarray,
    A: np.ndarray,
    J: np.ndarray,
    t: np.ndarray,
    position_only: bool = False,
) -> tuple[np.ndarray, ...]:
    # t >= 0 = knots[0] (every caller), so only the last interval needs clamping (t = T)
    k = np.searchsorted(knots, t, side="right") - 1
    np.minimum(k, len(knots) - 2, out=k)
    s = (t - knots[k])[:, None]
    q = P[k] + s * (V[k] + s * (A[k] / 2 + s * J[k] / 6))
    if position_only:
        return (q,)
    qd = V[k] + s * (A[k] + s * J[k] / 2)
    qdd = A[k] + s * J[k]
    return q, qd, qdd


def _stationary_times(knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Times inside intervals where some joint's velocity or position is extremal (exact checks).

    Velocity extremum: ``a + j s = 0``; position extrema: ``v + a s + j s^2 / 2 = 0`` (both roots,
    or ``-v / a`` where the jerk is zero). Candidates that are not finite or not strictly inside
    their interval are dropped (NaN and inf fail the comparisons).
    """
    dt = np.diff(knots)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(A * A - 2.0 * J * V)
        S = np.stack((-A / J, (-A + sq) / J, (-A - sq) / J, -V / A))
        ok = (S > 0.0) & (S < dt)
    return (knots[:-1, None] + S)[ok]


def _check(
    knots: np.ndarray,
    P: np.ndarray,
    V: np.ndarray,
    A: np.ndarray,
    J: np.ndarray,
    limits: Limits,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
    checker: Any = None,
    offset: float = 0.0,
    probe: tuple[int, ...] = (),
    sampled: bool = False,
    details: bool = True,
    starts: list[int] | None = None,
) -> tuple[list[Violation], int, int]:
    """Limit and collision violations of constant-jerk intervals (local times, reported + offset).

    The limits are checked exactly first: per interval the jerk is constant, the acceleration
    linear, the velocity quadratic and the position cubic, so each one's extreme values lie at the
    interval's ends or at the interior stationary points :func:`_stationary_times` finds in closed
    form. Only when that finds a violation (or with ``sampled``) are the limits also sampled every
    :data:`LIMIT_SAMPLE_PERIOD`, to report each violation as the run of 1 ms samples it spans. The
    sampled check evaluates the same knots and stationary points plus the grid, so both find a
    violation exactly when the other does (``tests/test_timing.py`` checks it).

    Args:
        knots: Interval boundaries (M+1,) from 0 [s].
        P: Positions at the interval starts (M, n) [rad].
        V: Velocities there (M, n) [rad/s].
        A: Accelerations there (M, n) [rad/s^2].
        J: Jerk in each interval (M, n) [rad/s^3].
        limits: The kinematic limits.
        lower: Lower joint limits (n,) [rad], or None not to check the range.
        upper: Upper joint limits (n,) [rad], or None.
        checker: Collision checker, or None not to check collisions.
        offset: Added to every reported time [s].
        probe: Strides, descending (e.g. ``(16, 4)``): first check every ``probe[0]``-th collision
            sample, then every ``probe[1]``-th of the rest, and so on; at the first level with a
            collision stop there and report only what was found (for the blend search, which needs
            to know that a segment fails, not all of how). A free segment is always checked in full.
        sampled: Check the limits at the 1 ms samples (plus knots and extrema) even when the exact
            check finds nothing (the same verdict, at more cost).
        details: Describe collision violations: the configuration and the colliding pairs (``checker.contacts``).
        starts: First interval of each waypoint-to-waypoint segment: the collision samples are
            then spaced segment by segment, each segment's own ends included (the samples the
            blend search checks), rather than along the whole trajectory.

    Returns:
        The violations, the number of limit samples and the number of collision samples.
    """
    T = knots[-1]
    te = _extremum_times(knots, P, V, A, J)
    out: list[Violation] = []
    n_col = 0
    if checker is not None:
        if starts is None or len(starts) < 2:
            times, Qc = _collision_samples(knots, P, V, A, J, te)
        else:  # segment by segment, as the blend search checked them
            parts = []
            for a, b in itertools.pairwise((*starts, len(P))):
                k0 = knots[a]
                kl = knots[a : b + 1] - k0
                tl, Ql = _collision_samples(
                    kl, P[a:b], V[a:b], A[a:b], J[a:b], _extremum_times(kl, *(X[a:b] for X in (P, V, A, J)))
                )
                parts.append((tl + k0, Ql))
            times = np.concatenate([p[0] for p in parts])
            Qc = np.vstack([p[1] for p in parts])
        free = np.ones(len(times), dtype=bool)
        todo = np.ones(len(times), dtype=bool)
        n_col = _probe_collisions(checker, Qc, free, todo, probe)
        if todo.any():  # stopped at a coarse level that collides
            return _collision_violations(times, Qc, free, checker, offset, details), len(te), n_col
        out += _collision_violations(times, Qc, free, checker, offset, details)
    found = _limit_violations(knots, P, V, A, J, te, limits, lower, upper, offset)
    if not found and not sampled:
        return out, len(te), n_col
    t = np.unique(np.concatenate((np.arange(0.0, T, LIMIT_SAMPLE_PERIOD), te)))
    return out + _limit_violations(knots, P, V, A, J, t, limits, lower, upper, offset), len(t), n_col


def _extremum_times(knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray) -> np.ndarray:
    """The knots and the interior stationary points of position and velocity, sorted (exact checks)."""
    return np.unique(np.concatenate((knots, _stationary_times(knots, P, V, A, J))))


def _collision_samples(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray, te: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Collision sample times, at most :data:`COLLISION_STEP` of joint motion apart [s], and their configurations.

    The motion is measured along a dense grid that has the knots and every extremum among its
    times, so each joint is monotone between two grid times and the sum of the largest joint steps
    bounds every joint's motion (:func:`rx200_opt.pieces.screen_segment`, whose limit verdict is
    not needed here). ``te`` is accepted for symmetry with the exact limit check and not needed:
    the kernel finds the extrema itself.
    """
    _, times, k = kernels.screen_segment(
        knots, P, V, A, J, *_NO_LIMITS[P.shape[1]], False, LIMIT_TOLERANCE, COLLISION_STEP
    )
    return times, kernels.positions(knots, P, V, A, J, times, k)


class _NoLimits(dict):
    """Infinite limits per joint count, for kernel calls that only want the collision samples."""

    def __missing__(self, n: int) -> tuple[np.ndarray, ...]:
        inf, minus_inf = np.full(n, np.inf), np.full(n, -np.inf)
        for x in (inf, minus_inf):  # read-only, like Limits' arrays: one compiled kernel variant
            x.setflags(write=False)
        self[n] = (inf, inf, inf, minus_inf, inf)
        return self[n]


_NO_LIMITS = _NoLimits()


def _probe_collisions(
    checker: Any,
    Q: np.ndarray,
    free: np.ndarray,
    todo: np.ndarray,
    strides: tuple[int, ...],
    full: bool = True,
    configs: Callable[[np.ndarray], np.ndarray] | None = None,
) -> int:
    """Check the samples ``todo`` of ``Q`` coarse to fine, in place; returns how many were checked.

    Every ``strides[0]``-th sample first, then every ``strides[1]``-th of the rest, and so on, then
    (with ``full``) the rest; it stops after the first level that finds a collision. ``free`` gets
    the results, ``todo`` loses the checked samples. With ``configs``, the rows of ``Q`` are not
    filled in yet: ``configs(idx)`` computes the ones a level checks, which are stored in ``Q``.
    """
    n = 0
    for stride in (*strides, 1) if full else strides:
        idx = np.flatnonzero(todo[::stride]) * stride
        if idx.size:
            if configs is not None:
                Q[idx] = configs(idx)
            res = _are_free(checker, Q[idx])
            free[idx] = res
            todo[idx] = False
            n += idx.size
            if not res.all():
                break
    return n


def _limit_violations(
    knots: np.ndarray,
    P: np.ndarray,
    V: np.ndarray,
    A: np.ndarray,
    J: np.ndarray,
    t: np.ndarray,
    limits: Limits,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
    offset: float,
) -> list[Violation]:
    """Limit violations at the sample times ``t`` (sorted, with every knot), runs merged."""
    names = limits.joint_names
    q, qd, qdd = _eval_intervals(knots, P, V, A, J, t)
    tol = LIMIT_TOLERANCE
    out: list[Violation] = []

    def scan(values: np.ndarray, times: np.ndarray, kind: str, bound: np.ndarray) -> None:
        over = np.abs(values) > bound * (1 + tol)
        if not over.any():
            return
        for jn in np.flatnonzero(over.any(axis=0)).tolist():
            b = bound[jn]
            for i0, i1 in _runs(over[:, jn]):
                seg = values[i0 : i1 + 1, jn]
                w = int(np.argmax(np.abs(seg)))
                out.append(
                    Violation(kind, float(times[i0] + offset), float(times[i1] + offset), names[jn], float(seg[w]),
                              float(math.copysign(b, seg[w])))
                )  # fmt: skip

    scan(qd, t, "velocity", limits.velocity)
    # acceleration is linear per interval: also check the left-hand values at the knots
    qdd_left = A + np.diff(knots)[:, None] * J
    scan(np.vstack((qdd, qdd_left)), np.concatenate((t, knots[1:])), "acceleration", limits.acceleration)
    # jerk is constant per interval: exact, no sampling needed
    scan(J, knots[:-1], "jerk", limits.jerk)
    if lower is not None and upper is not None:
        tl, th = tol * np.maximum(1.0, np.abs(lower)), tol * np.maximum(1.0, np.abs(upper))
        below, above = q < lower - tl, q > upper + th
        for mask, bounds in ((below, lower), (above, upper)):
            if not mask.any():
                continue
            for jn in np.flatnonzero(mask.any(axis=0)).tolist():
                for i0, i1 in _runs(mask[:, jn]):
                    seg = q[i0 : i1 + 1, jn]
                    w = int(np.argmax(np.abs(seg - bounds[jn])))
                    out.append(
                        Violation("position", float(t[i0] + offset), float(t[i1] + offset), names[jn], float(seg[w]),
                                  float(bounds[jn]))
                    )  # fmt: skip
    return out


def _are_free(checker: Any, Q: np.ndarray) -> np.ndarray:
    """``checker.are_free(Q)`` as a boolean vector; the checker's own failures as TrajectoryError."""
    if len(Q) == 0:
        return np.ones(0, dtype=bool)
    try:
        return np.asarray(checker.are_free(Q), dtype=bool)
    except Exception as exc:  # the checker's own errors say what is wrong with it
        raise TrajectoryError(f"the collision checker failed on the trajectory samples: {exc}") from exc


def _collision_violations(
    times: np.ndarray, Q: np.ndarray, free: np.ndarray, checker: Any, offset: float = 0.0, details: bool = True
) -> list[Violation]:
    out = []
    for i0, i1 in _runs(~free):
        w = (i0 + i1) // 2
        # without details (the blend search, which only needs where a segment collides) no text
        detail = "q = [" + ", ".join(f"{x:.4f}" for x in Q[w]) + "] rad" if details else ""
        contacts = getattr(checker, "contacts", None) if details else None
        if contacts is not None:
            try:
                pairs = contacts(Q[w])
                if pairs:
                    detail += ": " + ", ".join(f"{a}-{b}" for a, b in pairs)
            except Exception:  # the contact names are a courtesy only: never fail on them
                pass
        out.append(Violation("collision", float(times[i0] + offset), float(times[i1] + offset), "", i1 - i0 + 1, 0.0,
                             detail))  # fmt: skip
    return out


def _continuity_violations(traj: Trajectory, limits: Limits) -> list[Violation]:
    knots = traj.knots
    if len(knots) < 3:
        return []
    dt = np.diff(knots)[:-1, None]
    P, V, A, J = traj.position, traj.velocity, traj.acceleration, traj.jerk
    left = (
        P[:-1] + dt * (V[:-1] + dt * (A[:-1] / 2 + dt * J[:-1] / 6)),
        V[:-1] + dt * (A[:-1] + dt * J[:-1] / 2),
        A[:-1] + dt * J[:-1],
    )
    right = (P[1:], V[1:], A[1:])
    tol = CONTINUITY_TOLERANCE
    scales = (np.ones_like(limits.velocity), limits.velocity, limits.acceleration)
    out = []
    for what, lv, rv, sc in zip(("position", "velocity", "acceleration"), left, right, scales, strict=True):
        jump = np.abs(rv - lv)
        bad = jump > tol * sc
        for k, jn in np.argwhere(bad):
            t = float(knots[k + 1])
            out.append(Violation("continuity", t, t, limits.joint_names[jn], float(jump[k, jn]), 0.0, what))
    return out


def _position_bounds(limits: Limits, checker: Any) -> tuple[np.ndarray | None, np.ndarray | None]:
    if limits.lower is not None:
        return limits.lower, limits.upper
    robot = getattr(checker, "robot", None)
    if robot is not None:
        return np.asarray(robot.lower), np.asarray(robot.upper)
    return None, None


def validate(
    traj: Trajectory,
    checker: CollisionChecker | None = None,
    limits: Limits | None = None,
    *,
    raise_on_violation: bool = False,
    sampled: bool = False,
) -> ValidationReport:
    """Check a trajectory against joint limits, kinematic limits, continuity and collisions.

    * Limits: position within the joint range, |velocity|, |acceleration| and |jerk| within
      ``limits``, with a relative tolerance of :data:`LIMIT_TOLERANCE` (1e-9), checked exactly at
      every knot and at every interior extremum of position and velocity (closed form per
      constant-jerk interval: no value in between can be worse). Where that finds a violation (or
      with ``sampled``) the limits are also sampled every :data:`LIMIT_SAMPLE_PERIOD` (1 ms), and
      each violation is reported as the run of samples it spans.
    * Continuity: position, velocity and acceleration agree on both sides of every knot (so also at
      every segment join) to :data:`CONTINUITY_TOLERANCE`: 1e-7 rad, and 1e-7 of the velocity and
      acceleration limits.
    * Collisions (with a checker): one batched ``checker.are_free`` call on samples at
      most :data:`COLLISION_STEP` (0.005 rad, max over joints) of joint motion apart, with the
      checker's own margin. The samples are spaced segment by segment (waypoint to waypoint, both
      ends included): exactly the configurations :func:`time_path`'s blend search checked, so
      what it returns passes here too (two different sample sets of the same density can
      disagree on a graze thinner than the spacing).

    Args:
        traj: The trajectory.
        checker: A collision checker (``are_free(Q) -> (N,) bool``), or None for limits only.
        limits: The limits; None for the robot defaults (:meth:`Limits.default`). Position limits
            come from ``limits.lower``/``upper`` or else from ``checker.robot``.
        raise_on_violation: Raise instead of returning a report with violations.
        sampled: Check the limits at every 1 ms sample even when the exact check (the knots and
            the closed-form extrema of every constant-jerk interval, which the samples include)
            finds nothing. Same verdict, more work; violations are always reported as runs of the
            1 ms samples.

    Returns:
        A :class:`ValidationReport` listing every violation (runs of samples merged).

    Raises:
        TrajectoryError: With ``raise_on_violation``, when anything is violated; or when the
            checker fails.
        InputError: A trajectory whose joints do not match the limits.
    """
    if not isinstance(traj, Trajectory):
        raise InputError(f"traj must be a Trajectory, got {type(traj).__name__}")
    if limits is None:
        limits = Limits.default(_robot_of(checker))
    if not isinstance(limits, Limits):
        raise InputError(f"limits must be a Limits, got {type(limits).__name__}")
    if len(limits.joint_names) != traj.position.shape[1]:
        raise InputError(f"limits have {len(limits.joint_names)} joints, the trajectory {traj.position.shape[1]}")
    lower, upper = _position_bounds(limits, checker)
    violations, n_lim, n_col = _check(
        traj.knots,
        traj.position,
        traj.velocity,
        traj.acceleration,
        traj.jerk,
        limits,
        lower,
        upper,
        checker,
        sampled=sampled,
        starts=np.flatnonzero(np.diff(traj.segment, prepend=traj.segment[0] - 1)).tolist(),
    )
    violations += _continuity_violations(traj, limits)
    violations.sort(key=lambda v: (v.time, v.kind, v.joint))
    report = ValidationReport(tuple(violations), n_lim, n_col)
    if raise_on_violation:
        report.raise_if_invalid()
    return report


# ----------------------------------------------------------------------------------------------
# Timing
# ----------------------------------------------------------------------------------------------


@lru_cache(maxsize=1)
def _packaged_robot() -> Robot:
    return Robot()


def _robot_of(checker: Any, robot: Robot | None = None) -> Robot:
    if robot is not None:
        return robot
    r = getattr(checker, "robot", None)
    return r if r is not None else _packaged_robot()


_SOLVERS = threading.local()


class _Ruckig:
    """One reusable ruckig solver for a (K, n) chain of state-to-state segments."""

    def __init__(self, limits: Limits) -> None:
        n = len(limits.joint_names)
        self.n = n
        self.otg = Ruckig(n)
        self.inp = InputParameter(n)
        self.inp.max_velocity = limits.velocity.tolist()
        self.inp.max_acceleration = limits.acceleration.tolist()
        self.inp.max_jerk = limits.jerk.tolist()
        self.inp.current_acceleration = [0.0] * n
        self.inp.target_acceleration = [0.0] * n
        self.inp.synchronization = Synchronization.Phase
        self.scratch = RuckigTrajectory(n)
        self.limits = limits
        # the 1-DOF problem of a straight rest-to-rest segment in its normalised coordinate
        self.otg1 = Ruckig(1)
        self.inp1 = InputParameter(1)
        self.scratch1 = RuckigTrajectory(1)
        # one 1-DOF input per joint, with its limits, for the joint-by-joint blend refinement
        self.inp_joint = []
        for j in range(n):
            ij = InputParameter(1)
            ij.max_velocity = [float(limits.velocity[j])]
            ij.max_acceleration = [float(limits.acceleration[j])]
            ij.max_jerk = [float(limits.jerk[j])]
            ij.current_acceleration = ij.target_acceleration = [0.0]
            self.inp_joint.append(ij)
        self.joint_memo: dict[tuple, float] = {}
        self.inp1.current_acceleration = self.inp1.target_acceleration = [0.0]

    @classmethod
    def for_limits(cls, limits: Limits) -> _Ruckig:
        """The solver of ``limits``, reused by the next call in this thread with the same object.

        Building one costs more than timing a short segment; :class:`Limits` are immutable, so a
        solver made for them stays right. One per thread, as ruckig's buffers are not shared.
        """
        cached = getattr(_SOLVERS, "last", None)
        if cached is not None and cached.limits is limits:
            cached.joint_memo.clear()  # its entries are right but would grow without bound
            return cached
        _SOLVERS.last = solver = cls(limits)
        return solver

    def solve(
        self,
        q0: np.ndarray | list[float],
        v0: np.ndarray | list[float],
        q1: np.ndarray | list[float],
        v1: np.ndarray | list[float],
        out: RuckigTrajectory | None = None,
    ) -> RuckigTrajectory | None:
        """The time-optimal state-to-state segment (zero boundary accelerations), or None if none."""
        inp = self.inp
        inp.current_position = q0 if type(q0) is list else q0.tolist()
        inp.current_velocity = v0 if type(v0) is list else v0.tolist()
        inp.target_position = q1 if type(q1) is list else q1.tolist()
        inp.target_velocity = v1 if type(v1) is list else v1.tolist()
        tr = self.scratch if out is None else out
        try:
            res = self.otg.calculate(inp, tr)
        except (RuntimeError, RuckigError):  # ruckig raises on inputs it rejects
            return None
        return tr if res in _OK else None


def _pieces(tr: RuckigTrajectory, n: int) -> tuple[np.ndarray, ...]:
    """A ruckig trajectory as constant-jerk intervals over the union of its joints' phase times.

    Each joint's profile is its brake (pre-)profile (2 phases), the main 7-phase profile and its
    accel (post-)profile (2 phases); after it ruckig holds the final acceleration (zero here). The
    brake and accel profiles are empty for the states timed here (velocities within the limits,
    zero accelerations), which is the fast path; the general layout is kept for the others.
    """
    rows = _main_rows(tr)
    if rows is not None:
        return _intervals(np.array(rows), 8, tr.duration, n)
    rows = []
    for prof in tr.profiles[0]:
        b, c = prof.brake, prof.accel
        p, v, a = prof.p, prof.v, prof.a
        rows.append(
            b.t + prof.t + c.t + [0.0] + b.p + p[:7] + c.p + [prof.pf] + b.v + v[:7] + c.v + [prof.vf]
            + b.a + a[:7] + c.a + [prof.af] + b.j + prof.j + c.j + [0.0]
        )  # fmt: skip
    return _intervals(np.array(rows), 12, tr.duration, n)


def _main_rows(tr: RuckigTrajectory) -> list[list[float]] | None:
    """Per joint the 7 phase durations and the hold, then p, v, a, j at each phase start.

    None when a joint has a brake or accel profile.
    """
    rows = []
    for prof in tr.profiles[0]:
        if prof.brake.duration != 0.0 or prof.accel.duration != 0.0:
            return None
        p, v, a = prof.p, prof.v, prof.a
        p[7], v[7], a[7] = prof.pf, prof.vf, prof.af  # the target state itself, not integrated
        rows.append([*prof.t, 0.0, *p, *v, *a, *prof.j, 0.0])
    return rows


def _pieces_many(trs: list[RuckigTrajectory], n: int) -> list[tuple[np.ndarray, ...]]:
    """:func:`_pieces` of several trajectories."""
    return [_pieces(tr, n) for tr in trs]


def _intervals(R: np.ndarray, m: int, T: float, n: int) -> tuple[np.ndarray, ...]:
    """Constant-jerk intervals from per-joint phases (:func:`rx200_opt.pieces.intervals`).

    ``R`` (n, 5 m) holds m phase durations, then the position, velocity, acceleration and jerk at
    each phase start; the last phase is the hold.
    """
    return kernels.intervals(np.ascontiguousarray(R, dtype=np.float64), m, float(T), n)


def _as_waypoints(path_or_waypoints: Any, n: int) -> np.ndarray:
    wp = getattr(path_or_waypoints, "waypoints", path_or_waypoints)
    W, _ = as_configurations(wp, n, "waypoints")
    if W.shape[0] < 2:
        raise InputError(f"a path needs at least 2 waypoints (start and goal), got {W.shape[0]}")
    return W


def _dedupe(W: np.ndarray) -> np.ndarray:
    keep = np.concatenate(([True], np.abs(np.diff(W, axis=0)).max(axis=1) > 1e-12))
    return W[keep]


def _vertex_candidates(W: np.ndarray, T_rest: np.ndarray, vmax: np.ndarray) -> list[np.ndarray]:
    """Pass-through velocity candidates per waypoint (:data:`BLEND_SCALES`); index 0 is a stop."""
    n = W.shape[1]
    cap = vmax * (1.0 - 1e-6)  # strictly inside the limit: ruckig needs a reachable target state
    tangent = (W[2:] - W[:-2]) / np.maximum(T_rest[:-1] + T_rest[1:], 1e-12)[:, None]  # (K-2, n)
    ladders = np.clip(np.asarray(BLEND_SCALES)[None, :, None] * tangent[:, None, :], -cap, cap)
    return [np.zeros((1, n)), *ladders, np.zeros((1, n))]


def _within_range(tr: RuckigTrajectory, lower: np.ndarray | None, upper: np.ndarray | None) -> bool:
    if lower is None:
        return True
    ext = tr.position_extrema
    return all(lower[j] <= e.min and e.max <= upper[j] for j, e in enumerate(ext))


#: The blend search screens the collision samples of a re-timed segment coarse to fine: every 32nd,
#: then every 8th, stopping at the first level that collides (a failing blend collides over a run
#: of samples); the rest only once every segment passed its screen. On the benchmark paths this
#: checks 11 % fewer configurations than (16, 4) and 25 % fewer than (8, 2), with the same result.
_PROBE = (32, 8)

#: Waypoints closer than this to a joint limit [rad] make the blend search check ruckig's position
#: extrema (a blend overshoots its waypoints by much less at these limits).
_RANGE_MARGIN = 0.5


def _blend_levels(
    solver: _Ruckig,
    W: np.ndarray,
    cands: list[np.ndarray],
    T_rest: np.ndarray,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
) -> tuple[list[int], list[float], list[list[float] | None]]:
    """The pass-through candidates (indices into each ladder) giving the shortest chain.

    Returns the candidate index per waypoint, the durations of the chain's segments [s] and, per
    segment, each joint's own time-optimal duration there [s] (ruckig's independent minimum
    durations: the same numbers as a 1-DOF solve of that joint), or None for a segment at rest at
    both ends (not solved).

    A segment's duration depends only on the velocities at its two ends, so over a ladder the least
    total is found exactly by dynamic programming. It runs on the coarse rungs
    :data:`BLEND_COARSE` (a stop or the tangent: four ruckig calls per segment), then coordinate
    descent moves each waypoint to a neighbouring rung of the full ladder while that shortens its
    two segments, sweep after sweep until none does. On the planner benchmark's paths (with the
    collision reductions after it) this ends 0.03 % slower in total than a programme on the rungs
    (0, 1, 3) and 0.06 % faster than the full programme on all six, at about half the calls of
    the first and a quarter of the second.
    """
    K = len(W)
    inp, otg, tr = solver.inp, solver.otg, solver.scratch
    working, finished = Result.Working, Result.Finished
    memo: dict[tuple[int, int, int], float] = {}
    alone: dict[tuple[int, int, int], list[float]] = {}
    # Ruckig's position extrema cost more than a solve; ask only near the joint range. This is a
    # filter for the search; the validation afterwards checks the range exactly either way.
    near = _near_ranges(W, lower, upper)
    Wl = W.tolist()
    Cl = [c.tolist() for c in cands]

    at = [-1]  # the segment whose end positions are set in ``inp``

    def cost(i: int, a: int, b: int) -> float:
        key = (i, a, b)
        d = memo.get(key)
        if d is None:
            if a == 0 and b == 0:  # stop at both ends: the straight rest-to-rest segment
                d = float(T_rest[i])
            else:
                if at[0] != i:
                    inp.current_position, inp.target_position = Wl[i], Wl[i + 1]
                    at[0] = i
                inp.current_velocity, inp.target_velocity = Cl[i][a], Cl[i + 1][b]
                try:
                    res = otg.calculate(inp, tr)
                except (RuntimeError, RuckigError):  # ruckig raises on inputs it rejects
                    res = None
                good = (res is working or res is finished) and (not near[i] or _within_range(tr, lower, upper))
                d = tr.duration if good else math.inf
                if good:  # each joint's own time-optimal duration: the refinement's starting point
                    alone[key] = tr.independent_min_durations
            memo[key] = d
        return d

    rungs = [[k for k in BLEND_COARSE if k < len(c)] for c in cands]
    best: dict[int, float] = {0: 0.0}
    back: list[dict[int, int]] = []
    for i in range(K - 1):
        new: dict[int, float] = {}
        arg: dict[int, int] = {}
        for b in rungs[i + 1]:
            a_best, c_best = -1, math.inf
            for a, ca in best.items():  # the first of equal totals, as min() would
                c = ca + cost(i, a, b)
                if a_best < 0 or c < c_best:
                    a_best, c_best = a, c
            new[b], arg[b] = c_best, a_best
        back.append(arg)
        best = new
    levels = [0] * K
    for i in range(K - 2, -1, -1):
        levels[i] = back[i][levels[i + 1]]
    for _ in range(len(BLEND_SCALES)):  # coordinate descent over the full ladder, until nothing improves
        changed = False
        for k in range(1, K - 1):
            here = cost(k - 1, levels[k - 1], levels[k]) + cost(k, levels[k], levels[k + 1])
            for c in (levels[k] - 1, levels[k] + 1):
                if 0 <= c < len(cands[k]):
                    t = cost(k - 1, levels[k - 1], c) + cost(k, c, levels[k + 1])
                    if t < here - 1e-12:
                        here, levels[k], changed = t, c, True
        if not changed:
            break
    chain = [(i, levels[i], levels[i + 1]) for i in range(K - 1)]
    return levels, [cost(*key) for key in chain], [alone.get(key) for key in chain]


def _assemble(segments: list[tuple[np.ndarray, ...]], W: np.ndarray, VW: np.ndarray, method: str,
              names: tuple[str, ...]) -> Trajectory:  # fmt: skip
    durations = [k[-1] for k, *_ in segments]
    times = np.concatenate(((0.0,), np.cumsum(durations)))  # the running sum, as a loop adds them
    t0 = times[:-1].tolist()
    knots = np.concatenate([k[:-1] + t for (k, *_), t in zip(segments, t0, strict=True)] + [times[-1:]])
    counts = [len(p) for _, p, *_ in segments]
    return Trajectory._trusted(
        knots,
        *(np.concatenate([s[i] for s in segments]) for i in range(1, 5)),
        np.repeat(np.arange(len(segments)), counts),
        W,
        times,
        VW,
        method,
        names,
    )


def _standstill(W: np.ndarray, method: str, names: tuple[str, ...]) -> Trajectory:
    n = W.shape[1]
    z = np.zeros((1, n))
    return Trajectory(np.zeros(2), W[:1], z, z, z, np.zeros(1, np.int64), W[:1], np.zeros(1), z, method, names)


def time_path(
    path_or_waypoints: Any,
    limits: Limits | None = None,
    method: Method = "blended",
    checker: CollisionChecker | None = None,
    *,
    robot: Robot | None = None,
    moving_time: float = SDK_MOVING_TIME,
    accel_time: float = SDK_ACCEL_TIME,
    validate_result: bool = True,
) -> Trajectory:
    """Time a joint-space path: the fastest jerk-limited motion through its waypoints.

    Args:
        path_or_waypoints: The planner's ``Path`` (anything with ``.waypoints``) or a (K, n) array
            of waypoints [rad], K >= 2; the straight segments between them must be the checked ones.
            Consecutive duplicates are dropped.
        limits: Kinematic limits; None for :meth:`Limits.default` of the robot.
        method: "blended" (pass through the waypoints), "rest" (stop at each) or "fixed" (the SDK's
            hand-set moving_time / accel_time per waypoint). See the module docstring.
        checker: Collision checker for the blended corridor and the validation (with the checker's
            margin); None to check limits only.
        robot: The robot (for default limits and joint range) when there is no checker; default
            the packaged RX-200.
        moving_time: ``fixed`` only: time per waypoint [s] (SDK default 2.0 s).
        accel_time: ``fixed`` only: velocity ramp time per waypoint [s] (SDK default 0.3 s).
        validate_result: Validate before returning (default). Turn off only to time the timing
            itself; the result is then unchecked.

    Returns:
        The trajectory; it has passed :func:`validate` with ``checker`` and ``limits``.

    Raises:
        InputError: Bad waypoints (shape, non-finite, outside the joint range), method, limits or
            SDK times.
        TrajectoryError: Ruckig finds no trajectory, or even the rest-to-rest motion along the
            waypoints breaks a limit or collides (the path itself is invalid).
    """
    if method not in _METHODS:
        raise InputError(f"method must be one of {', '.join(_METHODS)}, got {method!r}")
    rob = _robot_of(checker, robot)
    if limits is None:
        limits = Limits.default(rob)
    if not isinstance(limits, Limits):
        raise InputError(f"limits must be a Limits (e.g. Limits.default(robot)), got {type(limits).__name__}")
    n = len(limits.joint_names)
    W = _as_waypoints(path_or_waypoints, n)
    lower, upper = _position_bounds(limits, checker)
    if lower is None:
        lower, upper = np.asarray(rob.lower), np.asarray(rob.upper)
    tol = LIMIT_TOLERANCE
    out_of_range = (W < lower - tol * np.maximum(1, np.abs(lower))) | (W > upper + tol * np.maximum(1, np.abs(upper)))
    if np.any(out_of_range):
        k, j = (int(x) for x in np.argwhere(out_of_range)[0])
        raise InputError(
            f"waypoint {k} has {limits.joint_names[j]} = {W[k, j]:.6f} rad outside its range "
            f"[{lower[j]:.6f}, {upper[j]:.6f}] rad; clamp or re-plan the path"
        )
    if method == "fixed":
        moving_time = as_scalar(moving_time, "moving_time", positive=True, unit="s")
        accel_time = as_scalar(accel_time, "accel_time", positive=True, unit="s")
        if accel_time > moving_time / 2:
            raise InputError(f"accel_time {accel_time} s must be at most half of moving_time {moving_time} s")
    W = _dedupe(W)
    names = limits.joint_names
    if len(W) == 1:
        traj = _standstill(W, method, names)
    else:
        solver = _Ruckig.for_limits(limits)
        if method == "fixed":
            traj = _time_fixed(solver, W, limits, float(moving_time), float(accel_time))
        elif method == "rest":
            traj = _time_rest(solver, W)
        else:
            # validated segment by segment inside, as it must re-time the segments that fail
            return _time_blended(solver, W, checker, limits, lower, upper, validate_result)
    if validate_result:
        validate(traj, checker, _with_bounds(limits, lower, upper), raise_on_violation=True)
    return traj


def _with_bounds(limits: Limits, lower: np.ndarray, upper: np.ndarray) -> Limits:
    if limits.lower is not None:
        return limits
    return Limits(limits.velocity, limits.acceleration, limits.jerk, lower, upper, limits.joint_names)


def _rest_segment(
    solver: _Ruckig, q0: np.ndarray, q1: np.ndarray, minimum_duration: float | None = None, path_accel: float = np.inf
) -> tuple[np.ndarray, ...]:
    """Rest-to-rest on the straight segment, phase-synchronised: as constant-jerk intervals.

    Phase synchronisation means every joint follows the same normalised profile ``s(t)`` from 0 to
    1, ``q(t) = q0 + s(t) (q1 - q0)``; ruckig solves that profile directly as a 1-DOF problem with
    the tightest joint's limits divided by its travel (``max_velocity = min_j v_j / |d_j|``, ...).
    This is the time-optimal straight motion and stays on the line to rounding, where ruckig's own
    5-DOF phase synchronisation falls back to time synchronisation (and leaves the line) whenever
    per-joint limits are not proportional to the travel, as in the ``fixed`` baseline.

    Args:
        solver: The solver (its limits are used).
        q0: Start configuration (n,) [rad].
        q1: End configuration (n,) [rad], different from ``q0``.
        minimum_duration: Lower bound on the duration [s] (``fixed``).
        path_accel: Cap on the normalised acceleration ``|s''|`` [1/s^2] (``fixed``).

    Raises:
        TrajectoryError: Ruckig found no motion (it reports an error).
    """
    d = q1 - q0
    tr = _line_profile(solver, q0, q1, minimum_duration, path_accel)
    knots, S, SD, SDD, SJ = _pieces(tr, 1)
    return knots, q0 + S * d, SD * d, SDD * d, SJ * d


def _line_profile(
    solver: _Ruckig, q0: np.ndarray, q1: np.ndarray, minimum_duration: float | None = None, path_accel: float = np.inf
) -> RuckigTrajectory:
    """The 1-DOF ruckig profile s(t) of a straight rest-to-rest segment (see :func:`_rest_segment`)."""
    ad = np.abs(q1 - q0)
    moving = ad > 0.0
    lim = solver.limits
    inp = solver.inp1  # shared with _joint_duration: set every field
    inp.current_position, inp.target_position = [0.0], [1.0]
    inp.current_velocity, inp.target_velocity = [0.0], [0.0]
    inp.max_velocity = [float(np.min(lim.velocity[moving] / ad[moving]))]
    inp.max_acceleration = [float(min(np.min(lim.acceleration[moving] / ad[moving]), path_accel))]
    inp.max_jerk = [float(np.min(lim.jerk[moving] / ad[moving]))]
    inp.minimum_duration = minimum_duration
    tr = RuckigTrajectory(1)
    try:
        res = solver.otg1.calculate(inp, tr)
    except (RuntimeError, RuckigError) as exc:
        res = exc
    if res not in _OK:
        raise TrajectoryError(
            f"ruckig found no rest-to-rest motion from {np.round(q0, 6).tolist()} to {np.round(q1, 6).tolist()} "
            f"rad with {lim!r} ({res}); check the limits"
        )
    return tr


def _rest_duration(solver: _Ruckig, q0: np.ndarray, q1: np.ndarray) -> float:
    """Duration of the straight rest-to-rest segment [s]."""
    return float(_line_profile(solver, q0, q1).duration)


def _rest_durations(solver: _Ruckig, W: np.ndarray) -> np.ndarray:
    """:func:`_rest_duration` of every segment of ``W`` (K-1,) [s]: the 1-DOF limits all at once."""
    ad = np.abs(np.diff(W, axis=0))
    moving = ad > 0.0
    d = np.where(moving, ad, 1.0)
    lim = solver.limits
    per = [np.min(np.where(moving, x / d, np.inf), axis=1).tolist() for x in (lim.velocity, lim.acceleration, lim.jerk)]
    inp, otg, tr = solver.inp1, solver.otg1, solver.scratch1
    inp.current_position, inp.target_position = [0.0], [1.0]
    inp.current_velocity, inp.target_velocity = [0.0], [0.0]
    inp.minimum_duration = None
    out = []
    for i, (v, a, j) in enumerate(zip(*per, strict=True)):
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
        try:
            res = otg.calculate(inp, tr)
        except (RuntimeError, RuckigError):
            res = None
        if res not in _OK:
            return np.array([_rest_duration(solver, W[i], W[i + 1]) for i in range(len(W) - 1)])  # its error
        out.append(tr.duration)
    return np.array(out)


def _time_rest(solver: _Ruckig, W: np.ndarray) -> Trajectory:
    segs = [_rest_segment(solver, W[i], W[i + 1]) for i in range(len(W) - 1)]
    return _assemble(segs, W, np.zeros_like(W), "rest", solver.limits.joint_names)


def _time_fixed(solver: _Ruckig, W: np.ndarray, limits: Limits, moving_time: float, accel_time: float) -> Trajectory:
    # The SDK's servo profile is a velocity trapezoid of moving_time with ramps of accel_time, the
    # same for every joint: in the normalised coordinate s (0 -> 1) a peak speed of
    # 1 / (moving_time - accel_time) reached in accel_time. Ruckig, given that acceleration (and the
    # joint limits) and moving_time as its minimum duration, produces that move with jerk-limited
    # corners, on the straight line; a segment the limits cannot fit in moving_time takes longer.
    a_s = 1.0 / (accel_time * (moving_time - accel_time))
    segs = [_rest_segment(solver, W[i], W[i + 1], moving_time, a_s) for i in range(len(W) - 1)]
    return _assemble(segs, W, np.zeros_like(W), "fixed", limits.joint_names)


def _joint_duration(solver: _Ruckig, j: int, q0: float, v0: float, q1: float, v1: float) -> float:
    """Time-optimal duration of joint ``j`` alone from (q0, v0) to (q1, v1), at rest acceleration [s]."""
    key = (j, q0, v0, q1, v1)
    memo = solver.joint_memo
    d = memo.get(key)
    if d is not None:
        return d
    inp = solver.inp_joint[j]
    inp.current_position, inp.target_position = [q0], [q1]
    inp.current_velocity, inp.target_velocity = [v0], [v1]
    tr = solver.scratch1
    try:
        d = tr.duration if solver.otg1.calculate(inp, tr) in _OK else math.inf
    except (RuntimeError, RuckigError):  # ruckig raises on inputs it rejects
        d = math.inf
    memo[key] = d
    return d


def _refine_joints(
    solver: _Ruckig,
    W: np.ndarray,
    V: np.ndarray,
    T_rest: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    durations: list[float] | None = None,
    alone: list[list[float] | None] | None = None,
) -> np.ndarray:
    """Improve the pass-through velocities joint by joint (coordinate descent).

    A time-synchronised segment lasts at least as long as its slowest joint takes alone, so only the
    joints that are the slowest in one of a waypoint's two segments can shorten them. For those, one
    at a time, other velocities at the waypoint are tried (the current one scaled by 0.75, 1.25 and
    1.5, and the mean velocities of the incoming and of the outgoing rest-to-rest segment, once and
    twice; zero, half the current one and the tangent once and twice were tried too, won a few
    times and lost 0.3 % in total on the planner benchmark's paths, at a third more 1-DOF calls),
    screened by two 1-DOF ruckig calls each (the joint alone), and the
    three best of them re-timed with all joints together: a change is kept only if the two
    segments get shorter, so the chain never gets slower. One sweep over the waypoints (a second
    one gains less than 0.1 % on the benchmark paths).

    On the benchmark's swap mission (limits only) this takes the ladder's 0.868 of rest-to-rest to
    0.837; a Nelder-Mead search over all pass-through velocities, a thousand times slower, 0.817.
    """
    K, n = W.shape
    # plain Python floats: these loops are many small steps, where numpy calls cost more than work
    cap = (solver.limits.velocity * (1.0 - 1e-6)).tolist()
    Wl, Vl = W.tolist(), V.tolist()
    Tl = T_rest.tolist()
    D = [list(alone[i]) if alone is not None and alone[i] is not None
         else [_joint_duration(solver, j, Wl[i][j], Vl[i][j], Wl[i + 1][j], Vl[i + 1][j]) for j in range(n)]
         for i in range(K - 1)]  # fmt: skip
    near = _near_ranges(W, lower, upper)

    def true_duration(i: int, v0: list[float], v1: list[float]) -> float:
        if not any(v0) and not any(v1):
            return Tl[i]
        tr = solver.solve(Wl[i], v0, Wl[i + 1], v1)
        if tr is None or (near[i] and not _within_range(tr, lower, upper)):
            return math.inf
        return tr.duration

    S = [true_duration(i, Vl[i], Vl[i + 1]) for i in range(K - 1)] if durations is None else list(durations)
    for k in range(1, K - 1):
        qa, qk, qb = Wl[k - 1], Wl[k], Wl[k + 1]
        for _step in range(n):
            improved = False
            Da, Db = D[k - 1], D[k]
            for j in {Da.index(max(Da)), Db.index(max(Db))}:
                other_a = max(Da[:j] + Da[j + 1 :])
                other_b = max(Db[:j] + Db[j + 1 :])
                here = max(other_a, Da[j]) + max(other_b, Db[j])
                if other_a + other_b >= here - 1e-9:  # the other joints already take this long
                    continue
                b_first = Db[j] - other_b > Da[j] - other_a
                v_in = (qk[j] - qa[j]) / Tl[k - 1]
                v_out = (qb[j] - qk[j]) / Tl[k]
                vk = Vl[k][j]
                trials = {vk * 0.75, vk * 1.25, vk * 1.5, v_in, 2 * v_in, v_out, 2 * v_out}
                screened = []
                for v in trials:
                    v = min(max(v, -cap[j]), cap[j])
                    if v == vk:
                        continue
                    # the side where joint j is more of a bottleneck first: if that one alone
                    # already rules the trial out, the other side's call is skipped
                    if b_first:
                        tb = _joint_duration(solver, j, qk[j], v, qb[j], Vl[k + 1][j])
                        if other_a + max(other_b, tb) >= here - 1e-9:
                            continue
                        ta = _joint_duration(solver, j, qa[j], Vl[k - 1][j], qk[j], v)
                    else:
                        ta = _joint_duration(solver, j, qa[j], Vl[k - 1][j], qk[j], v)
                        if max(other_a, ta) + other_b >= here - 1e-9:
                            continue
                        tb = _joint_duration(solver, j, qk[j], v, qb[j], Vl[k + 1][j])
                    t = max(other_a, ta) + max(other_b, tb)
                    if t < here - 1e-9:
                        screened.append((t, v, ta, tb))
                # the joints' own durations screen the trials; all joints together decide
                # a synchronised segment takes at least as long as each of its joints alone: the
                # screened bound t and, once sa is known, sa + max(other_b, tb) skip hopeless calls
                budget = S[k - 1] + S[k] - 1e-9
                for t, v, ta, tb in sorted(screened)[:3]:
                    if t >= budget:
                        break
                    vnew = [*Vl[k][:j], v, *Vl[k][j + 1 :]]
                    sa = true_duration(k - 1, Vl[k - 1], vnew)
                    if sa + max(other_b, tb) >= budget:
                        continue
                    sb = true_duration(k, vnew, Vl[k + 1])
                    if sa + sb < budget:
                        Vl[k], Da[j], Db[j], S[k - 1], S[k] = vnew, ta, tb, sa, sb
                        improved = True
                        break
            if not improved:
                break
    return np.array(Vl)


def _near_ranges(W: np.ndarray, lower: np.ndarray | None, upper: np.ndarray | None) -> list[bool]:
    """Whether each segment's waypoints come within _RANGE_MARGIN of a joint limit (K-1,)."""
    if lower is None:
        return [False] * (len(W) - 1)
    lo, hi = np.minimum(W[:-1], W[1:]), np.maximum(W[:-1], W[1:])
    return np.any(np.minimum(lo - lower, upper - hi) < _RANGE_MARGIN, axis=1).tolist()


class _Segment:
    """One timed segment in the blend search and how far it has been validated."""

    def __init__(self, pieces: tuple[np.ndarray, ...]) -> None:
        for X in pieces[1:]:  # read-only, like a Trajectory's: one compiled kernel variant serves both
            X.setflags(write=False)
        self.pieces = pieces
        self.violations: list[Violation] = []
        self.times: np.ndarray | None = None

    def screen(self, limits: Limits, lower: np.ndarray, upper: np.ndarray, checker: Any) -> None:
        """The exact limit check and the coarse collision levels :data:`_PROBE`.

        One pass serves both (:func:`rx200_opt.pieces.screen_segment`): the collision grid holds
        the knots and every extremum, so the limits are checked at their extreme values on it;
        only a segment that breaks a limit gets the exact report (:func:`_limit_violations`),
        whose runs decide which waypoint slows down.
        """
        knots, P, V, A, J = self.pieces
        if checker is None:
            te = _extremum_times(knots, P, V, A, J)
            self.violations = _limit_violations(knots, P, V, A, J, te, limits, lower, upper, 0.0)
            return
        breaks, times, self.k = kernels.screen_segment(
            knots, P, V, A, J, limits.velocity, limits.acceleration, limits.jerk, lower, upper, True,
            LIMIT_TOLERANCE, COLLISION_STEP,
        )  # fmt: skip
        if breaks:
            te = _extremum_times(knots, P, V, A, J)
            self.violations = _limit_violations(knots, P, V, A, J, te, limits, lower, upper, 0.0)
            if self.violations:
                return
        # The configurations are computed only where a level checks them (each one on its own:
        # the same numbers as all at once), so a blend that fails or is reduced again never pays
        # for its fine samples' configurations either.
        self.times = times
        self.Q = np.full((len(times), P.shape[1]), np.nan)
        self.free = np.ones(len(times), dtype=bool)
        self.todo = np.ones(len(times), dtype=bool)
        _probe_collisions(checker, self.Q, self.free, self.todo, _PROBE, full=False, configs=self._configs)
        self._collect(checker)

    def _configs(self, idx: np.ndarray) -> np.ndarray:
        knots, P, V, A, J = self.pieces
        return kernels.positions(knots, P, V, A, J, self.times[idx], self.k[idx])

    def finish(self, checker: Any) -> None:
        """Check the remaining collision samples (after a passed :meth:`screen`)."""
        if self.times is not None and self.todo.any():
            _probe_collisions(checker, self.Q, self.free, self.todo, (), configs=self._configs)
            self._collect(checker)

    def _collect(self, checker: Any) -> None:
        if not self.free.all():
            self.violations = _collision_violations(self.times, self.Q, self.free, checker, details=False)


def _time_blended(
    solver: _Ruckig,
    W: np.ndarray,
    checker: Any,
    limits: Limits,
    lower: np.ndarray,
    upper: np.ndarray,
    validate_result: bool,
    refine: bool = True,
) -> Trajectory:
    K, n = W.shape
    names = limits.joint_names
    T_rest = _rest_durations(solver, W)
    cands = _vertex_candidates(W, T_rest, limits.velocity)
    levels, durations, alone = _blend_levels(solver, W, cands, T_rest, lower, upper)
    V0 = np.array([cands[k][levels[k]] for k in range(K)])
    if refine and K > 2:
        V0 = _refine_joints(solver, W, V0, T_rest, lower, upper, durations, alone)
    moving = np.any(V0 != 0.0, axis=1).tolist()
    bounded = _with_bounds(limits, lower, upper)

    # A blend that fails is reduced waypoint by waypoint, one step per round: first the part of
    # the pass-through velocity across the failing segment (which takes the motion off its straight
    # line) shrinks by BLEND_REDUCTION per round and goes, then the part along it halves, then the
    # waypoint stops (after BLEND_REDUCTIONS rounds).
    reductions = [0] * K
    along: list[np.ndarray | None] = [None] * K
    cap = limits.velocity * (1.0 - 1e-6)

    def stops(k: int) -> bool:
        return not moving[k] or reductions[k] >= BLEND_REDUCTIONS

    def velocity(k: int) -> np.ndarray:
        r = reductions[k]
        if stops(k):
            return np.zeros(n)
        if r == 0 or along[k] is None:
            return V0[k]
        a = along[k]
        if r < BLEND_REDUCTIONS - 2:
            v = a + (V0[k] - a) * BLEND_REDUCTION**r
        else:
            v = a if r == BLEND_REDUCTIONS - 2 else 0.5 * a
        # the part along a segment can exceed a joint's limit where the full velocity did not
        return np.clip(v, -cap, cap)

    def blame(k: int, i: int) -> None:
        if along[k] is None:  # the velocity along the failing segment i the blend shrinks towards
            d = W[i + 1] - W[i]
            u = d / np.linalg.norm(d)
            # at least BLEND_ALONG of the fastest motion along it within the velocity limits: the
            # projection of a blend that mostly follows the other segment is all but a stop
            fastest = float(np.min(limits.velocity / np.maximum(np.abs(u), 1e-12)))
            along[k] = u * max(float(V0[k] @ u), BLEND_ALONG * fastest)
        reductions[k] += 1
        # A reduced blend can take its two segments longer than a stop would (a velocity along one
        # segment that the other must brake and turn round): such a step is skipped.
        a, b, z = velocity(k - 1), velocity(k + 1), np.zeros(n)
        stop = None
        while not stops(k):
            v = velocity(k)
            if stop is None:
                stop = duration(k - 1, a, z) + duration(k, z, b)
            if duration(k - 1, a, v) + duration(k, v, b) < stop:
                break
            reductions[k] += 1

    timed: dict[tuple, float] = {}

    def duration(i: int, v0: np.ndarray, v1: np.ndarray) -> float:
        """The duration [s] of segment i between these velocities (limits only), each pair once."""
        if not v0.any() and not v1.any():
            return float(T_rest[i])
        key = (i, v0.tobytes(), v1.tobytes())
        d = timed.get(key)
        if d is None:
            tr = solver.solve(W[i], v0, W[i + 1], v1)
            d = timed[key] = tr.duration if tr is not None else math.inf
        return d

    # Each version of a segment (keyed by its end velocities) is timed and checked once. Its limits
    # are checked exactly at once; its collision samples first only at the coarse levels _PROBE
    # (a screen, which a failing blend rarely passes), and in full only once every segment has
    # passed the screen: blends that are reduced again never pay for their fine samples.
    cache: dict[tuple, _Segment] = {}

    def segment(i: int) -> _Segment:
        key = (i, velocity(i).tobytes(), velocity(i + 1).tobytes())
        seg = cache.get(key)
        if seg is None:
            if stops(i) and stops(i + 1):
                pieces = _rest_segment(solver, W[i], W[i + 1])
            else:
                tr = solver.solve(W[i], velocity(i), W[i + 1], velocity(i + 1), out=RuckigTrajectory(n))
                if tr is None:  # ruckig found no motion for these velocities: stop at both ends
                    moving[i] = moving[i + 1] = False
                    return segment(i)
                pieces = _pieces(tr, n)
            seg = cache[key] = _Segment(pieces)
            if validate_result:
                seg.screen(bounded, lower, upper, checker)
        return seg

    def prefetch() -> None:
        """Time each round's new blended segments in one batch (:func:`_pieces_many`, the same numbers)."""
        keys = {i: (i, velocity(i).tobytes(), velocity(i + 1).tobytes()) for i in range(K - 1)}
        batch = [i for i in range(K - 1) if keys[i] not in cache and not (stops(i) and stops(i + 1))]
        if len(batch) < 2:  # nothing to share: segment() times it alone
            return
        trs = [solver.solve(W[i], velocity(i), W[i + 1], velocity(i + 1), out=RuckigTrajectory(n)) for i in batch]
        if any(tr is None for tr in trs):  # segment() stops the waypoints of the failing one
            return
        for i, pieces in zip(batch, _pieces_many(trs, n), strict=True):
            seg = cache[keys[i]] = _Segment(pieces)
            if validate_result:
                seg.screen(bounded, lower, upper, checker)

    while True:
        prefetch()
        results = [segment(i) for i in range(K - 1)]
        bad = [i for i, r in enumerate(results) if r.violations]
        if not bad and validate_result:
            for r in results:
                r.finish(checker)
            bad = [i for i, r in enumerate(results) if r.violations]
        if not bad:
            break
        # Slow down the waypoint each violation lies nearer to (in time along its segment), or the
        # other end if that one already stops.
        slow_these: dict[int, int] = {}
        for i in bad:
            T_i = results[i].pieces[0][-1]
            for v in results[i].violations:
                near, far = (i, i + 1) if 0.5 * (v.time + v.end_time) < 0.5 * T_i else (i + 1, i)
                for k in (near, far):
                    if 0 < k < K - 1 and not stops(k):
                        slow_these.setdefault(k, i)
                        break
        for k, i in slow_these.items():
            blame(k, i)
        if not slow_these:  # a failing segment already at rest at both ends: the path itself is bad
            i = bad[0]  # the full report of that segment, naming the colliding pairs
            viol, n_lim, n_col = _check(
                *results[i].pieces, bounded, lower, upper, checker, offset=sum(r.pieces[0][-1] for r in results[:i])
            )
            ValidationReport(tuple(viol or results[i].violations), n_lim, n_col).raise_if_invalid()
    VW = np.array([velocity(k) for k in range(K)])
    traj = _assemble([r.pieces for r in results], W, VW, "blended", names)
    if validate_result:
        # The segments were validated one by one above (the same checks validate() runs); what
        # remains is continuity across the joins and knots.
        cont = _continuity_violations(traj, bounded)
        if cont:
            ValidationReport(tuple(cont), 0, 0).raise_if_invalid()
    return traj
