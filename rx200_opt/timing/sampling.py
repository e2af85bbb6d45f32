"""Sampling of constant-jerk pieces and the limit and continuity checks at the samples.

Every timing method produces constant-jerk intervals: ``knots`` (M+1,) [s] from 0, and per interval
the position ``P`` [rad], velocity ``V`` [rad/s] and acceleration ``A`` [rad/s^2] at its start and its
jerk ``J`` [rad/s^3] (M, n), so that on ``[knots[k], knots[k+1]]``, with ``s = t - knots[k]``,

    q(t) = P_k + V_k s + A_k s^2 / 2 + J_k s^3 / 6.

This module evaluates such pieces (:func:`evaluate`), finds where their limits can be broken (the
knots and the closed-form stationary points of position and velocity, :func:`extremum_times`: a
cubic's extremes lie there, so checking them is exact), samples them in time
(:func:`sample_grid`) and in joint motion (:func:`collision_samples`, at most
:data:`COLLISION_STEP` of any joint's motion apart), and reports what breaks a kinematic bound as
:class:`~rx200_opt.timing.violations.Violation` runs. It is the shared base of the stage's checks:
the validator (:mod:`rx200_opt.timing.validation`, which also asks the collision checker about the
collision samples) and the torque checks (:mod:`rx200_opt.timing.torques`) sample and judge with
these functions, so each sees exactly the samples the others saw. :func:`sample_pieces` gives the
validator everything it samples of a trajectory in one call (:class:`PieceSamples`), the torque
samples included, which it hands to the torque checks. Nothing here needs a collision checker.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rx200_opt._lazy import LazyModule
from rx200_opt.errors import TrajectoryError
from rx200_opt.timing.limits import Limits
from rx200_opt.timing.trajectory import Trajectory
from rx200_opt.timing.violations import Check, Violation, exceedances

#: The compiled kernels (numba), imported when first used: ``import rx200_opt`` stays fast.
kernels = LazyModule("rx200_opt.timing.kernels")

__all__ = [
    "COLLISION_STEP",
    "CONTINUITY_TOLERANCE",
    "LIMIT_SAMPLE_PERIOD",
    "LIMIT_TOLERANCE",
    "MAX_SAMPLED_DURATION",
    "DynamicsSamples",
    "PieceSamples",
    "collision_samples",
    "continuity_violations",
    "evaluate",
    "exact_limit_violations",
    "extremum_times",
    "grid_samples",
    "interval_samples",
    "knot_jumps",
    "limit_violations",
    "sample_grid",
    "sample_pieces",
    "segment_samples",
    "stationary_times",
    "window_samples",
]

#: Sampling period of the limit checks that report violations as runs of samples [s].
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

#: Largest joint motion between two collision samples [rad] (max over joints).
COLLISION_STEP = 0.005


def evaluate(
    knots: np.ndarray,
    P: np.ndarray,
    V: np.ndarray,
    A: np.ndarray,
    J: np.ndarray,
    t: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position [rad], velocity [rad/s] and acceleration [rad/s^2] (N, n) of the pieces at times ``t`` (N,) [s].

    ``t`` must lie in ``[0, knots[-1]]``; ``t = knots[-1]`` evaluates the last interval at its end.
    """
    # t >= 0 = knots[0] (every caller), so only the last interval needs clamping (t = T)
    k = np.searchsorted(knots, t, side="right") - 1
    np.minimum(k, len(knots) - 2, out=k)
    s = (t - knots[k])[:, None]
    q = P[k] + s * (V[k] + s * (A[k] / 2 + s * J[k] / 6))
    qd = V[k] + s * (A[k] + s * J[k] / 2)
    qdd = A[k] + s * J[k]
    return q, qd, qdd


def grid_samples(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray, period: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The knots and every ``period`` [s] from 0 (:func:`sample_grid`), sorted, and q, qd, qdd (N, n) there."""
    t = np.unique(np.concatenate((knots, sample_grid(knots[-1], period))))
    return (t, *evaluate(knots, P, V, A, J, t))


def stationary_times(knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray) -> np.ndarray:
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


def extremum_times(knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray) -> np.ndarray:
    """The knots and the interior stationary points of position and velocity, sorted (exact checks)."""
    return np.unique(np.concatenate((knots, stationary_times(knots, P, V, A, J))))


def collision_samples(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Collision sample times, at most :data:`COLLISION_STEP` of joint motion apart [s], and their configurations.

    The motion is measured along a dense grid that has the knots and every extremum among its
    times, so each joint is monotone between two grid times and the sum of the largest joint steps
    bounds every joint's motion (:func:`rx200_opt.timing.kernels.screen_segment`, whose limit verdict is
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


def window_samples(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray, a: float, b: float, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Collision samples of the part ``[a, b]`` [s] of constant-jerk intervals, ``step`` [rad] apart: times and q."""
    k0 = min(int(np.searchsorted(knots, a, side="right")) - 1, len(knots) - 2)
    k1 = max(int(np.searchsorted(knots, b, side="left")), k0 + 1)
    q, qd, qdd = evaluate(knots, P, V, A, J, np.array([a]))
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


def limit_violations(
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
    q, qd, qdd = evaluate(knots, P, V, A, J, t)
    tol = LIMIT_TOLERANCE
    # acceleration is linear per interval: also the left-hand values at the knots; jerk is constant
    # per interval: exact at the interval starts, no sampling needed
    qdd_all = np.vstack((qdd, A + np.diff(knots)[:, None] * J))
    names = limits.joint_names
    checks: list[Check] = [
        ("velocity", np.abs(qd) > limits.velocity * (1 + tol), qd, t, limits.velocity, True, names),
        ("acceleration", np.abs(qdd_all) > limits.acceleration * (1 + tol), qdd_all, np.concatenate((t, knots[1:])),
         limits.acceleration, True, names),
        ("jerk", np.abs(J) > limits.jerk * (1 + tol), J, knots[:-1], limits.jerk, True, names),
    ]  # fmt: skip
    if lower is not None and upper is not None:
        tl, th = tol * np.maximum(1.0, np.abs(lower)), tol * np.maximum(1.0, np.abs(upper))
        checks += [("position", q < lower - tl, q, t, lower, False, names),
                   ("position", q > upper + th, q, t, upper, False, names)]  # fmt: skip
    checks = [c for c in checks if c[1].any()]
    return exceedances(checks, offset) if checks else []


def continuity_violations(traj: Trajectory, limits: Limits) -> list[Violation]:
    """Jumps of position, velocity or acceleration at a trajectory's knots beyond :data:`CONTINUITY_TOLERANCE`."""
    return knot_jumps(traj.knots, traj.position, traj.velocity, traj.acceleration, traj.jerk, limits)


def knot_jumps(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray, limits: Limits
) -> list[Violation]:
    """:func:`continuity_violations` of constant-jerk intervals: each interval's end against the next one's start."""
    if len(knots) < 3:
        return []
    dt = np.diff(knots)[:-1, None]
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


def exact_limit_violations(
    knots: np.ndarray,
    P: np.ndarray,
    V: np.ndarray,
    A: np.ndarray,
    J: np.ndarray,
    limits: Limits,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
    offset: float = 0.0,
) -> list[Violation]:
    """:func:`limit_violations` at the knots and the interior extrema (:func:`extremum_times`): the exact check."""
    return limit_violations(knots, P, V, A, J, extremum_times(knots, P, V, A, J), limits, lower, upper, offset)


@dataclass(frozen=True)
class DynamicsSamples:
    """The samples of the torque and column checks, every waypoint-to-waypoint segment's own.

    Each segment is sampled at its knots and every ``period`` from its start, on its local
    intervals (:func:`grid_samples`), and the segments' samples are stacked in order.

    Attributes:
        segments: Each segment's first and end interval (``a``, ``b``: intervals ``a`` to ``b - 1``).
        sizes: Each segment's number of samples.
        q: Positions at the samples (N, n) [rad].
        qd: Velocities there (N, n) [rad/s].
        qdd: Accelerations there (N, n) [rad/s^2].
    """

    segments: list[tuple[int, int]]
    sizes: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


def segment_samples(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray, starts: list[int], period: float
) -> DynamicsSamples:
    """The samples of every segment (intervals ``starts[i]`` to ``starts[i+1]``) for the torque and column checks.

    When every segment is one interval (the optimiser's spans) they are evaluated all at once
    (:func:`interval_samples`: the same numbers); otherwise segment by segment.
    """
    segments = list(zip(starts, (*starts[1:], len(P)), strict=True))
    batch = interval_samples(knots, P, V, A, J, period) if len(starts) == len(P) else None
    if batch is not None:
        sizes, (Q, QD, QDD) = batch
    else:
        samples = []
        for a, b in segments:
            kl = knots[a : b + 1] - knots[a]
            samples.append(grid_samples(kl, P[a:b], V[a:b], A[a:b], J[a:b], period))
        sizes = np.array([len(x[0]) for x in samples])
        Q, QD, QDD = (np.vstack([x[i] for x in samples]) for i in (1, 2, 3))
    return DynamicsSamples(segments, sizes, Q, QD, QDD)


def interval_samples(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray, period: float
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]] | None:
    """:func:`grid_samples` of every interval as a segment of its own, in one evaluation: sizes (M,), (q, qd, qdd).

    An interval of duration ``d`` is sampled at ``i * period`` below ``d`` (the values
    ``sample_grid`` gives) and at ``d``, its local time ``s`` the sample itself: the same numbers
    as :func:`grid_samples` on the interval alone. None where a rounded grid value would pass ``d``
    (the caller then samples interval by interval).
    """
    d = np.diff(knots)
    if not np.all(d <= MAX_SAMPLED_DURATION):
        sample_grid(float(d.max()), period)  # raises the TrajectoryError naming it
    n_grid = np.maximum(np.ceil(d / period).astype(np.int64), 1)
    k = np.repeat(np.arange(len(d)), n_grid)
    i = np.arange(k.size) - np.repeat(np.cumsum(n_grid) - n_grid, n_grid)
    s = i * period
    last = np.cumsum(n_grid) - 1  # each interval's last grid sample: its end follows unless equal
    if np.any(s[last] > d):
        return None
    end = s[last] != d
    s = np.insert(s, last[end] + 1, d[end])
    k = np.insert(k, last[end] + 1, np.flatnonzero(end))
    sizes = n_grid + end
    s = s[:, None]
    q = P[k] + s * (V[k] + s * (A[k] / 2 + s * J[k] / 6))
    qd = V[k] + s * (A[k] + s * J[k] / 2)
    qdd = A[k] + s * J[k]
    return sizes, (q, qd, qdd)


@dataclass(frozen=True)
class PieceSamples:
    """What one pass over constant-jerk pieces gives the validator (:func:`sample_pieces`).

    The verdicts this module gives itself (the kinematic limits and the continuity) and the samples
    the other checks need: the collision samples for the collision checker and the torque samples
    for :mod:`rx200_opt.timing.torques`, so that neither samples the pieces again.

    Attributes:
        limit_violations: The kinematic limits' violations (times + the offset).
        n_limit_samples: The times at which the limits were checked.
        n_exact_samples: Of those, the knots and interior extrema (the exact check).
        collision_times: The collision samples [s] (None when not asked for), local times.
        collision_q: Their configurations (S, n) [rad].
        dynamics: The torque and column checks' samples (None when not asked for).
        continuity_violations: Jumps at the knots (empty when not asked for).
    """

    limit_violations: list[Violation]
    n_limit_samples: int
    n_exact_samples: int
    collision_times: np.ndarray | None
    collision_q: np.ndarray | None
    dynamics: DynamicsSamples | None
    continuity_violations: list[Violation]


def sample_pieces(
    knots: np.ndarray,
    P: np.ndarray,
    V: np.ndarray,
    A: np.ndarray,
    J: np.ndarray,
    limits: Limits,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
    *,
    offset: float = 0.0,
    starts: list[int] | None = None,
    collisions: bool = False,
    sampled: bool = False,
    dynamics_period: float | None = None,
    continuity: bool = False,
) -> PieceSamples:
    """Everything the validator samples of constant-jerk intervals, in one pass.

    The limits are checked exactly (:func:`exact_limit_violations`); only when that finds a
    violation (or with ``sampled``) also every :data:`LIMIT_SAMPLE_PERIOD`, to report each
    violation as the run of 1 ms samples it spans (the same verdict: the samples include the knots
    and extrema).

    Args:
        knots: Interval boundaries (M+1,) from 0 [s].
        P: Positions at the interval starts (M, n) [rad].
        V: Velocities there (M, n) [rad/s].
        A: Accelerations there (M, n) [rad/s^2].
        J: Jerk in each interval (M, n) [rad/s^3].
        limits: The kinematic limits.
        lower: Lower joint limits (n,) [rad], or None not to check the range.
        upper: Upper joint limits (n,) [rad], or None.
        offset: Added to the limit violations' times [s].
        starts: First interval of each waypoint-to-waypoint segment (None: one segment): the
            collision and torque samples are spaced segment by segment, each segment's ends included.
        collisions: Give the collision samples (:func:`collision_samples`, segment by segment).
        sampled: Sample the limits every 1 ms even when the exact check finds nothing.
        dynamics_period: Give the torque samples (:func:`segment_samples`) this far apart [s]; None not to.
        continuity: Check the continuity at the knots (:func:`knot_jumps`).
    """
    segments = [0] if starts is None else starts
    times = Q = None
    if collisions:
        times, Q = _segment_collision_samples(knots, P, V, A, J, segments)
    te = extremum_times(knots, P, V, A, J)
    t = te
    found = limit_violations(knots, P, V, A, J, te, limits, lower, upper, offset)
    if found or sampled:
        t = np.unique(np.concatenate((sample_grid(knots[-1], LIMIT_SAMPLE_PERIOD), te)))
        found = limit_violations(knots, P, V, A, J, t, limits, lower, upper, offset)
    dyn = segment_samples(knots, P, V, A, J, segments, dynamics_period) if dynamics_period is not None else None
    jumps = knot_jumps(knots, P, V, A, J, limits) if continuity else []
    return PieceSamples(found, len(t), len(te), times, Q, dyn, jumps)


def _segment_collision_samples(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray, starts: list[int]
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`collision_samples` of each segment (intervals ``starts[i]`` to ``starts[i+1]``), at the whole's times."""
    parts = []
    for a, b in zip(starts, (*starts[1:], len(P)), strict=True):
        k0 = knots[a]
        kl = knots[a : b + 1] - k0
        tl, Ql = collision_samples(kl, P[a:b], V[a:b], A[a:b], J[a:b])
        parts.append((tl + k0, Ql))
    return np.concatenate([p[0] for p in parts]), np.vstack([p[1] for p in parts])
