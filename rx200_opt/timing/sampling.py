"""Sampling of constant-jerk pieces and the limit and continuity checks at the samples.

Every timing method produces constant-jerk intervals: ``knots`` (M+1,) [s] from 0, and per interval
the position ``P`` [rad], velocity ``V`` [rad/s] and acceleration ``A`` [rad/s^2] at its start and its
jerk ``J`` [rad/s^3] (M, n), so that on ``[knots[k], knots[k+1]]``, with ``s = t - knots[k]``,

    q(t) = P_k + V_k s + A_k s^2 / 2 + J_k s^3 / 6.

This module evaluates such pieces (:func:`evaluate`), finds where their limits can be broken (the
knots and the closed-form stationary points of position and velocity, :func:`extremum_times`: a
cubic's extremes lie there, so checking them is exact), samples them in time
(:func:`sample_grid`) and in joint motion (:func:`collision_samples`, at most
:data:`COLLISION_STEP` of any joint's motion apart), and reports what breaks a bound as
:class:`Violation` runs. It is the shared base of the stage's checks: the validator
(:mod:`rx200_opt.timing.validation`, which also asks the collision checker about the collision
samples) and the torque checks (:mod:`rx200_opt.timing.torques`) sample and judge with these
functions, so each sees exactly the samples the others saw. Nothing here needs a collision checker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rx200_opt._lazy import LazyModule
from rx200_opt.errors import TrajectoryError
from rx200_opt.timing.limits import Limits
from rx200_opt.timing.trajectory import Trajectory

#: The compiled kernels (numba), imported when first used: ``import rx200_opt`` stays fast.
kernels = LazyModule("rx200_opt.timing.kernels")

__all__ = [
    "COLLISION_STEP",
    "CONTINUITY_TOLERANCE",
    "LIMIT_SAMPLE_PERIOD",
    "LIMIT_TOLERANCE",
    "MAX_SAMPLED_DURATION",
    "Violation",
    "collision_samples",
    "continuity_violations",
    "evaluate",
    "extremum_times",
    "grid_samples",
    "limit_violations",
    "runs",
    "sample_grid",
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


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Start and end (inclusive) indices of the runs of True in a boolean vector."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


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
    names = limits.joint_names
    q, qd, qdd = evaluate(knots, P, V, A, J, t)
    tol = LIMIT_TOLERANCE
    out: list[Violation] = []

    def scan(values: np.ndarray, times: np.ndarray, kind: str, bound: np.ndarray) -> None:
        over = np.abs(values) > bound * (1 + tol)
        if not over.any():
            return
        for jn in np.flatnonzero(over.any(axis=0)).tolist():
            b = bound[jn]
            for i0, i1 in runs(over[:, jn]):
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
        out += _range_violations(q, t, lower, upper, names, offset)
    return out


def _range_violations(
    q: np.ndarray, t: np.ndarray, lower: np.ndarray, upper: np.ndarray, names: tuple[str, ...], offset: float
) -> list[Violation]:
    """Runs of positions ``q`` (N, n) [rad] at times ``t`` (N,) [s] outside ``[lower, upper]``, beyond the tolerance."""
    tol = LIMIT_TOLERANCE
    out: list[Violation] = []
    tl, th = tol * np.maximum(1.0, np.abs(lower)), tol * np.maximum(1.0, np.abs(upper))
    below, above = q < lower - tl, q > upper + th
    for mask, bounds in ((below, lower), (above, upper)):
        if not mask.any():
            continue
        for jn in np.flatnonzero(mask.any(axis=0)).tolist():
            for i0, i1 in runs(mask[:, jn]):
                seg = q[i0 : i1 + 1, jn]
                w = int(np.argmax(np.abs(seg - bounds[jn])))
                out.append(
                    Violation("position", float(t[i0] + offset), float(t[i1] + offset), names[jn], float(seg[w]),
                              float(bounds[jn]))
                )  # fmt: skip
    return out


def continuity_violations(traj: Trajectory, limits: Limits) -> list[Violation]:
    """Jumps of position, velocity or acceleration at a trajectory's knots beyond :data:`CONTINUITY_TOLERANCE`."""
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
