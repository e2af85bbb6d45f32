"""A timed joint trajectory, stored exactly as ruckig computes it, with sampling and CSV files.

A trajectory is stored exactly, as ruckig computes it: piecewise constant jerk. Interval ``k`` spans
``[knots[k], knots[k+1]]`` [s] and holds ``q(t) = q_k + qd_k s + qdd_k s^2 / 2 + jerk_k s^3 / 6``
[rad] with ``s = t - knots[k]``, so sampling it at any rate (the servos' control loop) is exact,
not an interpolation of samples.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import numpy.typing as npt

from rx200_opt.errors import InputError
from rx200_opt.inputs import as_scalar
from rx200_opt.robot import JOINT_NAMES

#: Most samples :meth:`Trajectory.at_rate` returns (8 GB of samples; a finer rate is refused).
MAX_SAMPLES = 50_000_000

__all__ = ["Pieces", "Trajectory"]

#: Constant-jerk pieces ``(knots, P, V, A, J)``: knots (M+1,) [s] from 0; per interval the position
#: [rad], velocity [rad/s] and acceleration [rad/s^2] at its start and its jerk [rad/s^3], (M, n) each.
#: A trajectory's intervals, or one segment's with local times (what the timing methods build).
Pieces = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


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
        method: How the trajectory was timed: "optimal", "blended", "rest", "fixed" (or what a file
            said). An ``optimal`` trajectory's waypoints are its B-spline's knots (one segment per
            span), not the planner's.
        joint_names: The joints, in order.
        stats: What the timing method reports (read-only; not written to CSV files): for
            ``method="optimal"`` the optimiser's iterations and durations, and, when it fell back
            to the blended timing, ``"fallback"`` with the reason (the trajectory's ``method`` is
            then ``"blended"``).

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
    stats: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("knots", "position", "velocity", "acceleration", "jerk", "waypoints", "waypoint_times",
                     "waypoint_velocities"):  # fmt: skip
            arr = _readonly(getattr(self, name))
            if not np.all(np.isfinite(arr)):
                raise InputError(f"trajectory {name} has non-finite values")
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "segment", _readonly(self.segment, np.int64))
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        object.__setattr__(self, "stats", MappingProxyType(dict(self.stats)))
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
    def unchecked(cls, *values: Any) -> Trajectory:
        """A trajectory from arrays the timing stage computed (consistent by construction): no checks.

        The same object :meth:`__init__` makes (the fields in its order, read-only arrays), without
        the shape and finiteness checks that guard user data, which would cost a noticeable part of
        the timing of a short path. Each array must be new (it is frozen in place, not copied).
        For the timing stage's own results; anything else builds a trajectory with ``Trajectory(...)``.
        """
        traj = object.__new__(cls)
        if len(values) < len(_TRAJECTORY_FIELDS):  # the stats are optional
            values = (*values, {})
        for f, value in zip(_TRAJECTORY_FIELDS, values, strict=True):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(traj, f, value)
        object.__setattr__(traj, "stats", MappingProxyType(dict(traj.stats)))
        return traj

    @classmethod
    def from_segments(
        cls,
        segments: list[Pieces],
        waypoints: np.ndarray,
        waypoint_velocities: np.ndarray,
        method: str,
        joint_names: tuple[str, ...],
    ) -> Trajectory:
        """The trajectory of consecutive segments' constant-jerk pieces, each with local times from 0 (unchecked).

        Args:
            segments: Per waypoint-to-waypoint segment, ``(knots, P, V, A, J)`` (as :meth:`unchecked`
                takes them: new arrays, computed by the timing stage).
            waypoints: The waypoints (K, n) [rad].
            waypoint_velocities: The velocities at the waypoints (K, n) [rad/s].
            method: The timing method's name.
            joint_names: The joints' names.
        """
        durations = [k[-1] for k, *_ in segments]
        times = np.concatenate(((0.0,), np.cumsum(durations)))  # the running sum, as a loop adds them
        t0 = times[:-1].tolist()
        knots = np.concatenate([k[:-1] + t for (k, *_), t in zip(segments, t0, strict=True)] + [times[-1:]])
        counts = [len(p) for _, p, *_ in segments]
        return cls.unchecked(
            knots,
            *(np.concatenate([s[i] for s in segments]) for i in range(1, 5)),
            np.repeat(np.arange(len(segments)), counts),
            waypoints,
            times,
            waypoint_velocities,
            method,
            joint_names,
        )

    def with_stats(self, stats: Mapping[str, Any]) -> Trajectory:
        """The same trajectory (sharing its read-only arrays) with ``stats`` in place of its own."""
        return Trajectory.unchecked(*(getattr(self, f) for f in _TRAJECTORY_FIELDS if f != "stats"), stats)

    def as_fallback(self, requested: str, reason: str, stats: Mapping[str, Any] | None = None) -> Trajectory:
        """The same trajectory, returned in place of one timed by the method ``requested``, which gave none better.

        Its :attr:`stats` say so: ``stats``, then its own duration [s] as ``"<method>_duration"``
        (e.g. ``"blended_duration"``), ``"requested"`` and ``"fallback"`` (``reason``). One call, so
        that the method falling back reads the trajectory once.
        """
        own = {f"{self.method}_duration": self.duration, "requested": requested, "fallback": reason}
        return self.with_stats({**(stats or {}), **own})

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
        if n > MAX_SAMPLES:
            raise InputError(
                f"hz (the control rate) = {hz!r} Hz gives {n:.3g} samples over {self.duration:.3f} s (at most "
                f"{MAX_SAMPLES}); give a control rate the arm can follow (e.g. 100 Hz)"
            )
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
        if not isinstance(path, str | Path):
            raise InputError(f"path must be a file path (str or pathlib.Path), got {type(path).__name__}")
        try:
            with open(path, newline="", encoding="utf-8") as fh:
                rows = list(csv.reader(fh))
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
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


#: The fields of :class:`Trajectory`, in order (for :meth:`Trajectory.unchecked`).
_TRAJECTORY_FIELDS = tuple(f.name for f in fields(Trajectory))


def _f(x: float) -> str:
    return repr(float(x))
