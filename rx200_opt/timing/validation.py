"""The validator: exact limit checks, continuity and collision sampling of constant-jerk trajectories.

:func:`validate` checks a :class:`~rx200_opt.timing.trajectory.Trajectory` against its
:class:`~rx200_opt.timing.limits.Limits` and a collision checker; the blend search
(:mod:`rx200_opt.timing.blend`) runs the same checks segment by segment.
"""

from __future__ import annotations

import itertools
import math
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from rx200_opt._lazy import LazyModule
from rx200_opt.errors import InputError, TrajectoryCollisionError, TrajectoryError
from rx200_opt.robot import Robot
from rx200_opt.timing.limits import Limits
from rx200_opt.timing.trajectory import Trajectory

#: The compiled kernels (numba), imported when first used: ``import rx200_opt`` stays fast.
kernels = LazyModule("rx200_opt.timing.pieces")

if TYPE_CHECKING:
    from rx200_opt.collision import CollisionChecker

__all__ = [
    "CERTIFY_LEVELS",
    "CERTIFY_SLACK",
    "COLLISION_STEP",
    "CONTINUITY_TOLERANCE",
    "LIMIT_SAMPLE_PERIOD",
    "LIMIT_TOLERANCE",
    "ValidationReport",
    "Violation",
    "validate",
]

#: Sampling period of the limit checks in :func:`validate` [s].
LIMIT_SAMPLE_PERIOD = 1e-3

#: Longest segment the validation samples in time [s]: a longer one (limits slowed down a million
#: times) is refused with a TrajectoryError rather than sampled into gigabytes.
MAX_SAMPLED_DURATION = 1e4


def sample_grid(duration: float, period: float) -> np.ndarray:
    """Times ``0, period, 2 period, ...`` below ``duration`` [s]; TrajectoryError past MAX_SAMPLED_DURATION."""
    if not duration <= MAX_SAMPLED_DURATION:
        raise TrajectoryError(
            f"a segment lasting {duration:.4g} s is longer than {MAX_SAMPLED_DURATION:g} s, too long to sample every "
            f"{period:g} s; the limits are far too low (check Limits, e.g. Limits.default(robot).scaled(speed))"
        )
    return np.arange(0.0, duration, period)


#: Relative tolerance of the limit checks.
LIMIT_TOLERANCE = 1e-9

#: Tolerance of the continuity checks: jumps of position up to this many [rad], of velocity and
#: acceleration up to this fraction of their limits. Ruckig's time-synchronised profiles carry
#: rounding jumps of about 1e-9 rad between their phases; 1e-7 rad is 17 nm at the tool.
CONTINUITY_TOLERANCE = 1e-7

#: Largest joint motion between two collision samples in :func:`validate` [rad] (max over joints).
COLLISION_STEP = 0.005


@dataclass(frozen=True)
class Violation:
    """One run of consecutive samples that break the same bound on the same joint.

    Attributes:
        kind: "position", "velocity", "acceleration", "jerk", "continuity", "collision", "torque"
            (a joint's servo torque, [N m]) or "column" (a carried column's horizontal acceleration
            [m/s^2], whose bound is what friction and the riders' footprint hold).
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
        if self.kind == "column":
            return (f"the carried column's riders accelerate sideways at {self.value:.4g} m/s^2, beyond the "
                    f"{self.bound:.4g} m/s^2 that holds them, at {where}")  # fmt: skip
        if self.kind == "torque":
            return (f"torque of {self.joint} = {self.value:.6g} N m beyond its servos' limit {self.bound:.6g} N m "
                    f"at {where}")  # fmt: skip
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
        """Raise :class:`TrajectoryError` listing the violations, if there are any.

        A trajectory with a collision among its violations raises :class:`TrajectoryCollisionError`
        (a :class:`TrajectoryError` and a :class:`~rx200_opt.errors.CollisionError`).
        """
        if self.violations:
            shown = "; ".join(str(v) for v in self.violations[:8])
            more = f" (and {len(self.violations) - 8} more)" if len(self.violations) > 8 else ""
            collides = any(v.kind == "collision" for v in self.violations)
            raise (TrajectoryCollisionError if collides else TrajectoryError)(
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
    certify: bool = False,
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
        certify: Also prove the motion between the collision samples free (:func:`_uncertified`,
            a project checker only), reporting what it cannot prove as collisions.

    Returns:
        The violations, the number of limit samples and the number of collision samples.
    """
    T = knots[-1]
    te = _extremum_times(knots, P, V, A, J)
    out: list[Violation] = []
    n_col = 0
    if checker is not None:
        segments = [(0, len(P))] if starts is None or len(starts) < 2 else list(itertools.pairwise((*starts, len(P))))
        parts = []  # segment by segment, as the blend search checked them
        for a, b in segments:
            k0 = knots[a]
            kl = knots[a : b + 1] - k0
            tl, Ql = _collision_samples(kl, P[a:b], V[a:b], A[a:b], J[a:b])
            parts.append((tl + k0, Ql))
        times = np.concatenate([p[0] for p in parts])
        Qc = np.vstack([p[1] for p in parts])
        free = np.ones(len(times), dtype=bool)
        todo = np.ones(len(times), dtype=bool)
        certify = certify and _certifies(checker)
        vouched = np.zeros(len(times), dtype=bool) if certify else None
        n_col = _probe_collisions(checker, Qc, free, todo, probe, vouched=vouched)
        if todo.any():  # stopped at a coarse level that collides
            return _collision_violations(times, Qc, free, checker, offset, details), len(te), n_col
        out += _collision_violations(times, Qc, free, checker, offset, details)
        if certify and not out:
            # one pass over the whole trajectory (a segment's last sample is the next one's first)
            keep = np.concatenate(([True], np.diff(times) > 0.0))
            for t0, t1, hits, why in _uncertified(checker, knots, P, V, A, J, times[keep], Qc[keep], vouched[keep]):
                out.append(Violation("collision", t0 + offset, t1 + offset, "", hits, 0.0, why))
    found = _limit_violations(knots, P, V, A, J, te, limits, lower, upper, offset)
    if not found and not sampled:
        return out, len(te), n_col
    t = np.unique(np.concatenate((sample_grid(T, LIMIT_SAMPLE_PERIOD), te)))
    return out + _limit_violations(knots, P, V, A, J, t, limits, lower, upper, offset), len(t), n_col


def _extremum_times(knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray) -> np.ndarray:
    """The knots and the interior stationary points of position and velocity, sorted (exact checks)."""
    return np.unique(np.concatenate((knots, _stationary_times(knots, P, V, A, J))))


def _collision_samples(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Collision sample times, at most :data:`COLLISION_STEP` of joint motion apart [s], and their configurations.

    The motion is measured along a dense grid that has the knots and every extremum among its
    times, so each joint is monotone between two grid times and the sum of the largest joint steps
    bounds every joint's motion (:func:`rx200_opt.timing.pieces.screen_segment`, whose limit verdict is
    not needed here); the kernel finds the extrema itself.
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
    vouched: np.ndarray | None = None,
) -> int:
    """Check the samples ``todo`` of ``Q`` coarse to fine, in place; returns how many were checked.

    Every ``strides[0]``-th sample first, then every ``strides[1]``-th of the rest, and so on, then
    (with ``full``) the rest; it stops after the first level that finds a collision. ``free`` gets
    the results, ``todo`` loses the checked samples. With ``configs``, the rows of ``Q`` are not
    filled in yet: ``configs(idx)`` computes the ones a level checks, which are stored in ``Q``.
    With ``vouched`` (for the certified check, :func:`_uncertified`), each sample is first checked
    with the margin plus :data:`CERTIFY_SLACK`, and ``vouched`` records which pass; only the others
    are checked at the margin.
    """
    n = 0
    twin = None if vouched is None else _TWINS.get(checker, float(checker.margin) + CERTIFY_SLACK)
    for stride in (*strides, 1) if full else strides:
        idx = np.flatnonzero(todo[::stride]) * stride
        if idx.size:
            if configs is not None:
                Q[idx] = configs(idx)
            if twin is None:
                res = _are_free(checker, Q[idx])
            else:
                # free at the margin plus the slack: free, and vouched for (only the others get the checker)
                res = _are_free(twin, Q[idx])
                vouched[idx] = res
                if not res.all():
                    res[~res] = _are_free(checker, Q[idx[~res]])
            free[idx] = res
            todo[idx] = False
            n += idx.size
            if not res.all():
                break
    return n


#: Slack of the certified collision check's first level [m] (:func:`_uncertified`): a sample free at
#: the checker's margin plus this vouches for every configuration within this much motion of it.
CERTIFY_SLACK = 0.006

#: Refinement levels of the certified collision check: each halves the slack and the samples'
#: spacing; the deepest vouches for 0.05 mm (``CERTIFY_SLACK / 2**CERTIFY_LEVELS``).
CERTIFY_LEVELS = 7


class _Twins:
    """Per checker, twins with wider margins (same robot, scene, allowed pairs and exclusions), one per margin."""

    def __init__(self) -> None:
        self._twins: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def get(self, checker: Any, margin: float) -> Any:
        from rx200_opt.collision import CollisionChecker

        twins = self._twins.setdefault(checker, {})
        twin = twins.get(margin)
        if twin is None or twin.scene is not checker.scene:
            allowed = [tuple(sorted(p)) for p in checker.allowed_pairs]
            twin = CollisionChecker(checker.robot, checker.scene, margin=margin, allowed=allowed)
            twins[margin] = twin
        # the calling thread's copy (a checker's other threads query their own), with the same blocks
        # left out as the checker has in this thread (names already validated)
        local = twin if threading.get_ident() == twin._owner else twin._for_thread()
        local._excluded = checker.excluded
        return local


_TWINS = _Twins()


def _certifies(checker: Any) -> bool:
    """Whether the certified collision check applies: a project checker (with lever arms and twins)."""
    from rx200_opt.collision import CollisionChecker

    return isinstance(checker, CollisionChecker)


def _window(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray, a: float, b: float, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Collision samples of the part ``[a, b]`` [s] of constant-jerk intervals, ``step`` [rad] apart: times and q."""
    k0 = min(int(np.searchsorted(knots, a, side="right")) - 1, len(knots) - 2)
    k1 = max(int(np.searchsorted(knots, b, side="left")), k0 + 1)
    q, qd, qdd = _eval_intervals(knots, P, V, A, J, np.array([a]))
    kw = np.concatenate(([0.0], knots[k0 + 1 : k1] - a, [b - a]))
    pieces = [
        kw,
        np.vstack((q, P[k0 + 1 : k1])),
        np.vstack((qd, V[k0 + 1 : k1])),
        np.vstack((qdd, A[k0 + 1 : k1])),
        np.ascontiguousarray(J[k0:k1]),
    ]
    for X in pieces[1:]:  # read-only, like a Trajectory's: the kernels' one compiled variant
        X.setflags(write=False)
    _, t, k = kernels.screen_segment(*pieces, *_NO_LIMITS[P.shape[1]], False, LIMIT_TOLERANCE, step)
    return t + a, kernels.positions(*pieces, t, k)


def _uncertified(
    checker: Any,
    knots: np.ndarray,
    P: np.ndarray,
    V: np.ndarray,
    A: np.ndarray,
    J: np.ndarray,
    times: np.ndarray,
    Q: np.ndarray,
    vouched: np.ndarray | None = None,
) -> list[tuple[float, float, int, str]]:
    """Where free collision samples do not prove the motion between them free: ``(start, end, hits, why)``.

    The samples ``times`` [s] (configurations ``Q``, every one free at the checker's margin) are at
    most :data:`COLLISION_STEP` of motion of any joint apart (:func:`_collision_samples`), so between
    two of them no checked point moves, and no checked pair's distance changes, by more than
    ``step * sum(lever_arms)`` (:meth:`~rx200_opt.collision.CollisionChecker.lever_arms`). A sample
    free at the margin plus a slack (a twin checker with that margin) vouches for every
    configuration within the slack of motion of it; an interval whose two ends vouch for half its
    motion bound each is free throughout. The others are sampled again, more finely, their new
    samples checked at the margin (a collision there is returned with its count of colliding
    samples, ``hits``), and vouched for with half the slack, :data:`CERTIFY_LEVELS` times; what is
    left (a motion within ``CERTIFY_SLACK / 2**CERTIFY_LEVELS`` of the margin) is returned with
    ``hits`` 0.

    Args:
        checker: The collision checker (a :class:`~rx200_opt.collision.CollisionChecker`; any other
            checker gets no certificate: nothing is returned).
        knots: Interval boundaries (M+1,) from 0 [s].
        P: Positions at the interval starts (M, n) [rad].
        V: Velocities there (M, n) [rad/s].
        A: Accelerations there (M, n) [rad/s^2].
        J: Jerk in each interval (M, n) [rad/s^3].
        times: The collision samples (S,) [s], both ends included.
        Q: Their configurations (S, n) [rad].
        vouched: Whether each sample is free at the margin plus :data:`CERTIFY_SLACK` (None: checked here).
    """
    if len(times) < 2 or not _certifies(checker):
        return []
    reach = float(np.sum(checker.lever_arms()))
    margin = float(checker.margin)
    slack = CERTIFY_SLACK
    if COLLISION_STEP * reach > 2.0 * slack:  # the samples are too far apart for the first slack: resample
        times, Q = _window(knots, P, V, A, J, float(times[0]), float(times[-1]), 2.0 * slack / reach)
        vouched = None
    windows = [(times, Q)]
    out: list[tuple[float, float, int, str]] = []
    for level in range(CERTIFY_LEVELS + 1):
        if vouched is None:
            vouched = _are_free(_TWINS.get(checker, margin + slack), np.vstack([w[1] for w in windows]))
        runs: list[tuple[float, float]] = []
        base = 0
        for t, _ in windows:
            m = len(t)
            bad = ~(vouched[base : base + m - 1] & vouched[base + 1 : base + m])  # intervals not vouched for
            runs += [(float(t[i0]), float(t[i1 + 1])) for i0, i1 in _runs(bad)]
            base += m
        vouched = None
        if not runs:
            return out
        if level == CERTIFY_LEVELS:
            why = f"not provably clear of the margin between the samples (within {slack * 1e3:.3f} mm of it)"
            return out + [(a, b, 0, why) for a, b in runs]
        slack *= 0.5
        windows = [_window(knots, P, V, A, J, a, b, 2.0 * slack / reach) for a, b in runs]
        # each new sample checked with the next level's twin first (free at the margin plus the
        # slack is free at the margin): only the samples it does not vouch for get the checker
        Qw = np.vstack([w[1] for w in windows])
        vouched = _are_free(_TWINS.get(checker, margin + slack), Qw)
        interior = np.ones(len(Qw), dtype=bool)
        ends = np.cumsum([len(w[0]) for w in windows])
        interior[ends - 1] = False
        interior[np.concatenate(([0], ends[:-1]))] = False
        free = vouched[interior]
        if not free.all():
            free[~free] = _are_free(checker, Qw[interior][~free])
        if not free.all():
            vouched = None  # windows are dropped below: the twin is asked again for those left
            base = 0
            keep = []
            for w in windows:
                m = len(w[0]) - 2
                hit = ~free[base : base + m]
                if hit.any():
                    t = w[0][1:-1][hit]
                    out.append((float(t[0]), float(t[-1]), int(hit.sum()), "between the samples"))
                else:
                    keep.append(w)
                base += m
            windows = keep
            if not windows:
                return out
    return out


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
    payload: Any = None,
    certify: bool = False,
) -> ValidationReport:
    """Check a trajectory against joint limits, kinematic limits, torques, continuity and collisions.

    * Limits: position within the joint range, |velocity|, |acceleration| and |jerk| within
      ``limits``, with a relative tolerance of :data:`LIMIT_TOLERANCE` (1e-9), checked exactly at
      every knot and at every interior extremum of position and velocity (closed form per
      constant-jerk interval: no value in between can be worse). Where that finds a violation (or
      with ``sampled``) the limits are also sampled every :data:`LIMIT_SAMPLE_PERIOD` (1 ms), and
      each violation is reported as the run of samples it spans.
    * Continuity: position, velocity and acceleration agree on both sides of every knot (so also at
      every segment join) to :data:`CONTINUITY_TOLERANCE`: 1e-7 rad, and 1e-7 of the velocity and
      acceleration limits.
    * Torques (when ``limits.dynamics`` is set, as :meth:`~rx200_opt.timing.limits.Limits.default`
      sets it): each joint's servo torque with the payload, and a carried column's acceleration,
      within their limits at every knot of each segment and every
      :data:`~rx200_opt.timing.torques.DYNAMICS_SAMPLE_PERIOD` (10 ms) of it
      (:mod:`rx200_opt.timing.torques`).
    * Collisions (with a checker): one batched ``checker.are_free`` call on samples at
      most :data:`COLLISION_STEP` (0.005 rad, max over joints) of joint motion apart, with the
      checker's own margin. The samples are spaced segment by segment (waypoint to waypoint, both
      ends included): exactly the configurations :func:`~rx200_opt.timing.methods.time_path`'s blend search checked, so
      what it returns passes here too (two different sample sets of the same density can
      disagree on a graze thinner than the spacing).
    * With ``certify`` (and a :class:`~rx200_opt.collision.CollisionChecker`), the motion between
      the samples is proven free as well: a sample at least :data:`CERTIFY_SLACK` (6 mm) beyond
      the margin vouches for every configuration within that much motion of any checked point
      (:meth:`~rx200_opt.collision.CollisionChecker.lever_arms` bound it), and the intervals no
      sample vouches for are sampled again finer, halving the slack, :data:`CERTIFY_LEVELS`
      times. A collision found between the samples, or a motion within 0.05 mm of the margin
      that cannot be proven clear of it, is a collision violation.

    Args:
        traj: The trajectory.
        checker: A collision checker (``are_free(Q) -> (N,) bool``), or None for limits only.
        limits: The limits; None for the robot defaults
            (:meth:`~rx200_opt.timing.limits.Limits.default`). Position limits come from
            ``limits.lower``/``upper`` or else from ``checker.robot``.
        raise_on_violation: Raise instead of returning a report with violations.
        sampled: Check the limits at every 1 ms sample even when the exact check (the knots and
            the closed-form extrema of every constant-jerk interval, which the samples include)
            finds nothing. Same verdict, more work; violations are always reported as runs of the
            1 ms samples.
        payload: The body in the gripper (a :class:`~rx200_opt.dynamics.Payload` or a mass [kg]),
            replacing the payload of ``limits`` (:meth:`~rx200_opt.timing.limits.Limits.with_payload`);
            None keeps ``limits`` as they are.
        certify: Prove the motion between the collision samples free too (above).

    Returns:
        A :class:`ValidationReport` listing every violation (runs of samples merged).

    Raises:
        TrajectoryError: With ``raise_on_violation``, when anything is violated; or when the
            checker fails.
        InputError: A trajectory whose joints do not match the limits.
    """
    if not isinstance(traj, Trajectory):
        raise InputError(f"traj must be a Trajectory, got {type(traj).__name__}")
    for flag, value in (("sampled", sampled), ("raise_on_violation", raise_on_violation), ("certify", certify)):
        if not isinstance(value, bool | np.bool_):
            raise InputError(f"{flag} must be True or False, got {value!r}")
    if checker is not None and not callable(getattr(checker, "are_free", None)):
        raise InputError(f"checker must be a CollisionChecker (with are_free) or None, got {type(checker).__name__}")
    if limits is None:
        limits = Limits.default(_robot_of(checker))
    if not isinstance(limits, Limits):
        raise InputError(f"limits must be a Limits, got {type(limits).__name__}")
    if len(limits.joint_names) != traj.position.shape[1]:
        raise InputError(f"limits have {len(limits.joint_names)} joints, the trajectory {traj.position.shape[1]}")
    if payload is not None:
        limits = limits.with_payload(payload, robot=_robot_of(checker))
    lower, upper = _position_bounds(limits, checker)
    starts = np.flatnonzero(np.diff(traj.segment, prepend=traj.segment[0] - 1)).tolist()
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
        starts=starts,
        certify=bool(certify),
    )
    if limits.dynamics is not None:
        from rx200_opt.timing.torques import _segments_dynamic_violations  # it builds on this module

        pieces = (traj.knots, traj.position, traj.velocity, traj.acceleration, traj.jerk)
        violations += _segments_dynamic_violations(*pieces, starts, limits.dynamics, limits.joint_names)
    violations += _continuity_violations(traj, limits)
    violations.sort(key=lambda v: (v.time, v.kind, v.joint))
    report = ValidationReport(tuple(violations), n_lim, n_col)
    if raise_on_violation:
        report.raise_if_invalid()
    return report


@lru_cache(maxsize=1)
def _packaged_robot() -> Robot:
    return Robot()


def _robot_of(checker: Any, robot: Robot | None = None) -> Robot:
    if robot is not None:
        return robot
    r = getattr(checker, "robot", None)
    return r if r is not None else _packaged_robot()
