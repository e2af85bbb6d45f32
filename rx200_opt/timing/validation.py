"""The validator: a trajectory checked against its limits, torques, continuity and collisions.

:func:`validate` proves a :class:`~rx200_opt.timing.trajectory.Trajectory` (constant-jerk
intervals) within its :class:`~rx200_opt.timing.limits.Limits`: the kinematic limits exactly at
every knot and interior extremum, the servos' torques and a carried column's acceleration at
samples (:mod:`rx200_opt.timing.torques`), the continuity of position, velocity and acceleration
at every knot, and freedom from collision at samples at most
:data:`~rx200_opt.timing.sampling.COLLISION_STEP` of joint motion apart (and, with ``certify``,
between them). :class:`SegmentCheck` runs the same checks on one waypoint-to-waypoint segment at a
time, coarse to fine, for the blend search (:mod:`rx200_opt.timing.blend`), so what the search
accepted passes :func:`validate` on the same samples. The collision checker is asked here, and only
here, about the samples (:func:`are_free`, coarse to fine by :func:`probe_collisions`; the report
names the colliding pairs with the checker's ``contacts``, which this module hands to
:func:`~rx200_opt.timing.violations.collisions`): the sampling itself
(:mod:`rx200_opt.timing.sampling`, which gives :func:`validate` every sample in one call) needs no
checker, and the torque checks get their samples from it through :func:`validate`.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

from rx200_opt._lazy import LazyModule
from rx200_opt.collision import CoalVerdicts, CollisionChecker
from rx200_opt.errors import InputError, TrajectoryCollisionError, TrajectoryError
from rx200_opt.robot import Robot
from rx200_opt.timing import sampling
from rx200_opt.timing.limits import Limits
from rx200_opt.timing.sampling import (
    LIMIT_TOLERANCE,
    PieceSamples,
    exact_limit_violations,
    sample_pieces,
    window_samples,
)
from rx200_opt.timing.torques import DYNAMICS_SAMPLE_PERIOD, dynamic_violations, segments_dynamic_violations
from rx200_opt.timing.trajectory import Pieces, Trajectory
from rx200_opt.timing.violations import Violation, collisions, runs

#: The compiled kernels (numba), imported when first used: ``import rx200_opt`` stays fast.
kernels = LazyModule("rx200_opt.timing.kernels")
#: The compiled collision core's verdicts at a wider margin, imported when first used (numba).
compiled_margin = LazyModule("rx200_opt.collision.compiled_margin")

__all__ = [
    "CERTIFY_LEVELS",
    "CERTIFY_SLACK",
    "SCREEN_STRIDES",
    "SegmentCheck",
    "ValidationReport",
    "are_free",
    "check_pieces",
    "collision_violations",
    "finish_segments",
    "probe_collisions",
    "validate",
]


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


#: Slack of the certified collision check's first level [m] (:func:`validate` with ``certify``): a sample free at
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
        """``checker`` at ``margin`` [m] for the calling thread: :class:`WiderMargin`, its twin where it needs one."""
        return WiderMargin(checker, margin, self)

    def twin(self, checker: Any, margin: float) -> Any:
        """The twin of ``checker`` with ``margin`` [m], for the calling thread (made on first use)."""
        twins = self._twins.setdefault(checker, {})
        twin = twins.get(margin)
        if twin is None or twin.scene is not checker.scene:
            allowed = [tuple(sorted(p)) for p in checker.allowed_pairs]
            # coal's verdicts alone: the twin decides only the samples the core leaves near (its
            # verdicts are the compiled backend's, which are coal's), so no compiled world is built
            twin = CollisionChecker(checker.robot, checker.scene, margin=margin, allowed=allowed, verdicts=CoalVerdicts)
            twins[margin] = twin
        # the calling thread's copy (a checker's other threads query their own), with the same blocks
        # left out as the checker has in this thread
        twin.exclude_as(checker)
        return twin.for_this_thread()


class WiderMargin:
    """Whether samples are free at a margin wider than the checker's, as a twin checker of that margin would say.

    The checker's own compiled world decides each sample at the wider margin
    (:func:`~rx200_opt.collision.compiled_margin.states_at`: FREE and HIT are coal's verdicts
    there); only the samples it leaves NEAR go to a twin checker of that margin, made the first
    time one is needed. So the verdicts are the twin's, without building one for most trajectories.

    Args:
        checker: The project checker (its compiled world, as the scene is now).
        margin: The wider margin [m].
        twins: Where the twins are kept (None: the module's store, shared by every check).
    """

    def __init__(self, checker: Any, margin: float, twins: _Twins | None = None) -> None:
        self.checker, self.margin = checker, margin
        self._twins = _TWINS if twins is None else twins

    def are_free(self, Q: np.ndarray) -> np.ndarray:
        """Which rows of ``Q`` (S, n) [rad] are free at the wider margin (the joint limits included)."""
        try:
            world = self.checker.compiled_world()
        except InputError:  # a checker with another verdict backend: its twin decides every row
            return are_free(self._twins.twin(self.checker, self.margin), Q)
        state = compiled_margin.states_at(world, Q, self.margin)
        free = state == compiled_margin.FREE
        near = np.flatnonzero(state == compiled_margin.NEAR)
        if near.size:
            free[near] = are_free(self._twins.twin(self.checker, self.margin), Q[near])
        return free


_TWINS = _Twins()


def _certifies(checker: Any) -> bool:
    """Whether the certified collision check applies: a project checker (with lever arms and twins)."""
    return isinstance(checker, CollisionChecker)


def are_free(checker: Any, Q: np.ndarray) -> np.ndarray:
    """``checker.are_free(Q)`` as a boolean vector; the checker's own failures as TrajectoryError."""
    if len(Q) == 0:
        return np.ones(0, dtype=bool)
    try:
        return np.asarray(checker.are_free(Q), dtype=bool)
    except Exception as exc:  # the checker's own errors say what is wrong with it
        raise TrajectoryError(f"the collision checker failed on the trajectory samples: {exc}") from exc


def probe_collisions(
    checker: Any,
    Q: np.ndarray,
    free: np.ndarray,
    todo: np.ndarray,
    strides: tuple[int, ...],
    full: bool = True,
    lazy: tuple[Pieces, np.ndarray, np.ndarray] | None = None,
    vouched: np.ndarray | None = None,
    twin: Any = None,
) -> int:
    """Check the samples ``todo`` of ``Q`` coarse to fine, in place; returns how many were checked.

    Every ``strides[0]``-th sample first, then every ``strides[1]``-th of the rest, and so on, then
    (with ``full``) the rest; it stops after the first level that finds a collision. ``free`` gets
    the results, ``todo`` loses the checked samples. With ``lazy = (pieces, times, k)`` (the
    constant-jerk pieces, the samples' times [s] and intervals) the rows of ``Q`` are not filled in
    yet: the configurations a level checks are computed and stored in ``Q``, so a segment that
    fails at a coarse level never pays for its fine samples' configurations. With ``vouched`` and
    ``twin`` (for the certified check: a checker with a wider margin), each sample is first checked
    with the twin, and ``vouched`` records which pass; only the others are checked with ``checker``.
    """
    n = 0
    for stride in (*strides, 1) if full else strides:
        idx = np.flatnonzero(todo[::stride]) * stride
        if idx.size:
            if lazy is not None:
                pieces, times, k = lazy
                Q[idx] = kernels.positions(*pieces, times[idx], k[idx])
            if twin is None or vouched is None:
                res = are_free(checker, Q[idx])
            else:
                # free at the margin plus the slack: free, and vouched for (only the others get the checker)
                res = are_free(twin, Q[idx])
                vouched[idx] = res
                if not res.all():
                    res[~res] = are_free(checker, Q[idx[~res]])
            free[idx] = res
            todo[idx] = False
            n += idx.size
            if not res.all():
                break
    return n


def collision_violations(
    times: np.ndarray, Q: np.ndarray, free: np.ndarray, checker: Any, offset: float = 0.0, details: bool = True
) -> list[Violation]:
    """The runs of colliding samples (``free`` False) as violations, described at their middle sample.

    With ``details``, by the configuration there and the colliding pairs the checker names
    (``checker.contacts``); without (the blend search, which only needs where a segment collides) no text.
    """
    if free.all():
        return []
    contacts = getattr(checker, "contacts", None) if details else None
    return collisions(times, free, offset, Q if details else None, contacts)


def check_pieces(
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
    interval's ends or at the interior stationary points
    (:func:`~rx200_opt.timing.sampling.stationary_times`, in closed form). Only when that finds a
    violation (or with ``sampled``) are the limits also sampled every
    :data:`~rx200_opt.timing.sampling.LIMIT_SAMPLE_PERIOD`, to report each violation as the run of
    1 ms samples it spans. The sampled check evaluates the same knots and stationary points plus
    the grid, so both find a violation exactly when the other does (``tests/test_timing.py`` checks it).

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
        certify: Also prove the motion between the collision samples free (a project checker
            only, as :func:`validate` describes), reporting what it cannot prove as collisions.

    Returns:
        The violations, the number of limit samples and the number of collision samples.
    """
    samples = sample_pieces(knots, P, V, A, J, limits, lower, upper, offset=offset, starts=starts,
                            collisions=checker is not None, sampled=sampled)  # fmt: skip
    return _checked(samples, (knots, P, V, A, J), checker, offset, probe, details, certify)


def _checked(
    samples: PieceSamples,
    pieces: Pieces,
    checker: Any,
    offset: float,
    probe: tuple[int, ...],
    details: bool,
    certify: bool,
) -> tuple[list[Violation], int, int]:
    """:func:`check_pieces`'s verdict from its samples: the collisions (asked of the checker here), then the limits."""
    if checker is None:
        return samples.limit_violations, samples.n_limit_samples, 0
    out, n_col, stopped = _collision_check(pieces, samples, checker, offset, probe, details, certify)
    if stopped:  # at a coarse level that collides: the limits are not reported
        return out, samples.n_exact_samples, n_col
    return out + samples.limit_violations, samples.n_limit_samples, n_col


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
    most :data:`~rx200_opt.timing.sampling.COLLISION_STEP` of motion of any joint apart
    (:func:`~rx200_opt.timing.sampling.collision_samples`), so between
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
    if sampling.COLLISION_STEP * reach > 2.0 * slack:  # the samples are too far apart for the first slack: resample
        times, Q = window_samples(knots, P, V, A, J, float(times[0]), float(times[-1]), 2.0 * slack / reach)
        vouched = None
    windows = [(times, Q)]
    out: list[tuple[float, float, int, str]] = []
    for level in range(CERTIFY_LEVELS + 1):
        if vouched is None:
            vouched = are_free(_TWINS.get(checker, margin + slack), np.vstack([w[1] for w in windows]))
        unproven = _unvouched(windows, vouched)
        vouched = None
        if not unproven:
            return out
        if level == CERTIFY_LEVELS:
            why = f"not provably clear of the margin between the samples (within {slack * 1e3:.3f} mm of it)"
            return out + [(a, b, 0, why) for a, b in unproven]
        slack *= 0.5
        windows = [window_samples(knots, P, V, A, J, a, b, 2.0 * slack / reach) for a, b in unproven]
        # each new sample checked with the next level's twin first (free at the margin plus the
        # slack is free at the margin): only the samples it does not vouch for get the checker
        Qw = np.vstack([w[1] for w in windows])
        vouched = are_free(_TWINS.get(checker, margin + slack), Qw)
        free = _interiors_free(checker, windows, Qw, vouched)
        if not free.all():
            vouched = None  # windows are dropped below: the twin is asked again for those left
            windows, hits = _drop_hits(windows, free)
            out += hits
            if not windows:
                return out
    return out


def _collision_check(
    pieces: Pieces,
    samples: PieceSamples,
    checker: Any,
    offset: float,
    probe: tuple[int, ...],
    details: bool,
    certify: bool,
) -> tuple[list[Violation], int, bool]:
    """The collision part of :func:`check_pieces`: violations, samples checked, whether a coarse level stopped it."""
    knots, P, V, A, J = pieces
    times, Qc = samples.collision_times, samples.collision_q
    assert times is not None and Qc is not None  # sampled with collisions
    free = np.ones(len(times), dtype=bool)
    todo = np.ones(len(times), dtype=bool)
    certify = certify and _certifies(checker)
    vouched = np.zeros(len(times), dtype=bool) if certify else None
    twin = _TWINS.get(checker, float(checker.margin) + CERTIFY_SLACK) if certify else None
    n_col = probe_collisions(checker, Qc, free, todo, probe, vouched=vouched, twin=twin)
    if todo.any():  # stopped at a coarse level that collides
        return collision_violations(times, Qc, free, checker, offset, details), n_col, True
    out = collision_violations(times, Qc, free, checker, offset, details)
    if vouched is not None and not out:  # certified (vouched is kept only then)
        # one pass over the whole trajectory (a segment's last sample is the next one's first)
        keep = np.concatenate(([True], np.diff(times) > 0.0))
        for t0, t1, hits, why in _uncertified(checker, knots, P, V, A, J, times[keep], Qc[keep], vouched[keep]):
            out.append(Violation("collision", t0 + offset, t1 + offset, "", hits, 0.0, why))
    return out, n_col, False


def _unvouched(windows: list[tuple[np.ndarray, np.ndarray]], vouched: np.ndarray) -> list[tuple[float, float]]:
    """The intervals [s] between consecutive samples of the windows whose ends are not both vouched for."""
    unproven: list[tuple[float, float]] = []
    base = 0
    for t, _ in windows:
        m = len(t)
        bad = ~(vouched[base : base + m - 1] & vouched[base + 1 : base + m])  # intervals not vouched for
        unproven += [(float(t[i0]), float(t[i1 + 1])) for i0, i1 in runs(bad)]
        base += m
    return unproven


def _interiors_free(
    checker: Any, windows: list[tuple[np.ndarray, np.ndarray]], Qw: np.ndarray, vouched: np.ndarray
) -> np.ndarray:
    """Whether each window's interior samples (``Qw``, every window's rows in turn) are free at the margin.

    A sample the twin vouched for is free; the others are asked of ``checker`` itself.
    """
    interior = np.ones(len(Qw), dtype=bool)
    ends = np.cumsum([len(w[0]) for w in windows])
    interior[ends - 1] = False
    interior[np.concatenate(([0], ends[:-1]))] = False
    free = vouched[interior]
    if not free.all():
        free[~free] = are_free(checker, Qw[interior][~free])
    return free


def _drop_hits(
    windows: list[tuple[np.ndarray, np.ndarray]], free: np.ndarray
) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[tuple[float, float, int, str]]]:
    """The windows whose interiors are free, and a collision ``(start, end, hits, why)`` for each of the others."""
    base = 0
    keep = []
    hits = []
    for w in windows:
        m = len(w[0]) - 2
        hit = ~free[base : base + m]
        if hit.any():
            t = w[0][1:-1][hit]
            hits.append((float(t[0]), float(t[-1]), int(hit.sum()), "between the samples"))
        else:
            keep.append(w)
        base += m
    return keep, hits


#: The strides of :class:`SegmentCheck`'s coarse collision levels: every 32nd sample, then every
#: 8th, stopping at the first level that collides (a failing blend collides over a run of samples);
#: the rest only once every segment passed its screen. Coarser or finer strides check more
#: configurations for the same verdict (``benchmarks/results/timing.md`` measures the search).
SCREEN_STRIDES = (32, 8)


class SegmentCheck:
    """One timed waypoint-to-waypoint segment and how far it has been validated, coarse to fine.

    :meth:`screen` checks the limits exactly, the torques and the coarse collision levels
    :data:`SCREEN_STRIDES`; :meth:`finish` the remaining collision samples. Together they check
    exactly the samples :func:`validate` checks on the segment. ``violations`` holds what failed
    (collisions without details: the blend search needs where, not which pairs).

    Attributes:
        pieces: The segment's constant-jerk intervals ``(knots, P, V, A, J)``, local times from 0 [s].
        violations: What the checks so far found.
        times: The collision samples' times [s] (None until a screen with a checker).
    """

    def __init__(self, pieces: Pieces) -> None:
        for X in pieces[1:]:  # read-only, like a Trajectory's: one compiled kernel variant serves both
            X.setflags(write=False)
        self.pieces = pieces
        self.violations: list[Violation] = []
        self.times: np.ndarray | None = None

    @classmethod
    def screened(
        cls, pieces: Pieces, limits: Limits, lower: np.ndarray, upper: np.ndarray, checker: Any,
        validate: bool = True,
    ) -> SegmentCheck:  # fmt: skip
        """The check of a segment after its :meth:`screen`; without ``validate``, after its dynamic checks only.

        The blend search's unvalidated timing (the optimiser's seed) keeps the servos' limits but
        checks neither the kinematic limits (ruckig keeps them) nor collisions.
        """
        seg = cls(pieces)
        if validate:
            seg.screen(limits, lower, upper, checker)
        else:
            seg.check_dynamics(limits)
        return seg

    def screen(self, limits: Limits, lower: np.ndarray, upper: np.ndarray, checker: Any) -> None:
        """The exact limit check, the dynamic checks and the coarse collision levels :data:`SCREEN_STRIDES`.

        One pass serves the limits and the collision samples
        (:func:`rx200_opt.timing.kernels.screen_segment`): the collision grid holds the knots and
        every extremum, so the limits are checked at their extreme values on it; only a segment
        that breaks a limit gets the exact report
        (:func:`~rx200_opt.timing.sampling.exact_limit_violations`), whose runs tell where it fails.

        Args:
            limits: The limits, with the joint range.
            lower: Lower joint limits (n,) [rad].
            upper: Upper joint limits (n,) [rad].
            checker: The collision checker, or None for the limits and torques only.
        """
        knots, P, V, A, J = self.pieces
        if checker is None:
            self.violations = exact_limit_violations(knots, P, V, A, J, limits, lower, upper)
            if not self.violations:
                self.check_dynamics(limits)
            return
        breaks, times, self.k = kernels.screen_segment(
            knots, P, V, A, J, limits.velocity, limits.acceleration, limits.jerk, lower, upper, True,
            LIMIT_TOLERANCE, sampling.COLLISION_STEP,
        )  # fmt: skip
        if breaks:
            self.violations = exact_limit_violations(knots, P, V, A, J, limits, lower, upper)
            if self.violations:
                return
        if self.check_dynamics(limits):
            return
        # The configurations are computed only where a level checks them (each one on its own:
        # the same numbers as all at once), so a blend that fails or is reduced again never pays
        # for its fine samples' configurations either.
        self.times = times
        self.Q = np.full((len(times), P.shape[1]), np.nan)
        self.free = np.ones(len(times), dtype=bool)
        self.todo = np.ones(len(times), dtype=bool)
        lazy = (self.pieces, times, self.k)
        probe_collisions(checker, self.Q, self.free, self.todo, SCREEN_STRIDES, full=False, lazy=lazy)
        self._collect(checker, times)

    def check_dynamics(self, limits: Limits) -> bool:
        """The torque and column checks (:mod:`rx200_opt.timing.torques`); whether they found violations."""
        if limits.dynamics is not None:
            self.violations = dynamic_violations(*self.pieces, limits.dynamics, limits.joint_names)
        return bool(self.violations)

    def finish(self, checker: Any) -> None:
        """Check the remaining collision samples (after a passed :meth:`screen`)."""
        times = self.times
        if times is not None and self.todo.any():
            probe_collisions(checker, self.Q, self.free, self.todo, (), lazy=(self.pieces, times, self.k))
            self._collect(checker, times)

    def _collect(self, checker: Any, times: np.ndarray) -> None:
        """The collisions found so far, as violations (without details)."""
        if not self.free.all():
            self.violations = collision_violations(times, self.Q, self.free, checker, details=False)


def finish_segments(checks: list[SegmentCheck], checker: Any) -> list[int]:
    """:meth:`SegmentCheck.finish` every screened segment; the indices of those that fail."""
    for check in checks:
        check.finish(checker)
    return [i for i, check in enumerate(checks) if check.violations]


def _checked_limits(
    traj: Trajectory, checker: Any, limits: Limits | None, payload: Any, flags: dict[str, Any]
) -> Limits:
    """:func:`validate`'s arguments checked (InputError naming the bad one), and the limits it checks against."""
    if not isinstance(traj, Trajectory):
        raise InputError(f"traj must be a Trajectory, got {type(traj).__name__}")
    for flag, value in flags.items():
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
    return limits


def _robot_of(checker: Any) -> Robot:
    """The checker's robot, else the packaged RX-200 (:meth:`~rx200_opt.robot.Robot.packaged`)."""
    r = getattr(checker, "robot", None)
    return r if r is not None else Robot.packaged()


def _position_bounds(limits: Limits, checker: Any) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The joint range [rad] to check: the limits' own, else the checker's robot's, else none (None, None)."""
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
      ``limits``, with a relative tolerance of :data:`~rx200_opt.timing.sampling.LIMIT_TOLERANCE`
      (1e-9), checked exactly at every knot and at every interior extremum of position and velocity (closed form per
      constant-jerk interval: no value in between can be worse). Where that finds a violation (or
      with ``sampled``) the limits are also sampled every
      :data:`~rx200_opt.timing.sampling.LIMIT_SAMPLE_PERIOD` (1 ms), and
      each violation is reported as the run of samples it spans.
    * Continuity: position, velocity and acceleration agree on both sides of every knot (so also at
      every segment join) to :data:`~rx200_opt.timing.sampling.CONTINUITY_TOLERANCE`: 1e-7 rad,
      and 1e-7 of the velocity and acceleration limits.
    * Torques (when ``limits.dynamics`` is set, as :meth:`~rx200_opt.timing.limits.Limits.default`
      sets it): each joint's servo torque with the payload, and a carried column's acceleration,
      within their limits at every knot of each segment and every
      :data:`~rx200_opt.timing.torques.DYNAMICS_SAMPLE_PERIOD` (10 ms) of it
      (:mod:`rx200_opt.timing.torques`).
    * Collisions (with a checker): one batched ``checker.are_free`` call on samples at
      most :data:`~rx200_opt.timing.sampling.COLLISION_STEP` (0.005 rad, max over joints) of
      joint motion apart, with the checker's own margin. The samples are spaced segment by segment
      (waypoint to waypoint, both ends included): exactly the configurations
      :func:`~rx200_opt.timing.path_timing.time_path`'s blend search checked, so what it returns
      passes here too (two different sample sets of the same density can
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
    flags = {"sampled": sampled, "raise_on_violation": raise_on_violation, "certify": certify}
    limits = _checked_limits(traj, checker, limits, payload, flags)
    lower, upper = _position_bounds(limits, checker)
    starts = np.flatnonzero(np.diff(traj.segment, prepend=traj.segment[0] - 1)).tolist()
    pieces = (traj.knots, traj.position, traj.velocity, traj.acceleration, traj.jerk)
    dyn = limits.dynamics
    # one pass samples everything checked below: the collision samples for the checker and the
    # torque samples for the torque checks, which do not sample again
    samples = sample_pieces(*pieces, limits, lower, upper, starts=starts, collisions=checker is not None,
                            sampled=sampled, continuity=True,
                            dynamics_period=DYNAMICS_SAMPLE_PERIOD if dyn is not None else None)  # fmt: skip
    violations, n_lim, n_col = _checked(samples, pieces, checker, 0.0, (), True, bool(certify))
    if dyn is not None and samples.dynamics is not None:
        violations += segments_dynamic_violations(*pieces, samples.dynamics, dyn, limits.joint_names)
    violations += samples.continuity_violations
    violations.sort(key=lambda v: (v.time, v.kind, v.joint))
    report = ValidationReport(tuple(violations), n_lim, n_col)
    if raise_on_violation:
        report.raise_if_invalid()
    return report
