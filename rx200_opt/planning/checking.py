"""Straight joint-space motions checked against a collision checker, densely and in batches.

Every planner of :mod:`rx200_opt.planning` sees the world only through :class:`MotionChecker`: it
interpolates a straight segment ``q0 -> q1`` so that consecutive checked configurations are at most
``resolution`` [rad] apart (Euclidean norm in joint space, so no joint moves more than that between
two checks), hands the whole batch to the checker's ``are_free`` and counts every configuration it
asked about. Checks stop at the first collision by growing the batch geometrically (one planner step
first, then twice as many, ...), so a blocked motion costs little and a free one takes few calls.
"""

from __future__ import annotations

import itertools
import math
import time
from typing import TYPE_CHECKING

import numpy as np

from rx200_opt.collision import bisection_order
from rx200_opt.errors import InputError
from rx200_opt.inputs import as_configurations, as_scalar

if TYPE_CHECKING:
    from rx200_opt.collision import CollisionChecker

#: The resolution of every motion check [rad]: the largest (Euclidean) joint-space step between two
#: checked configurations. The issue asks for 0.01 rad or finer; 0.005 rad matches the trajectory
#: validator's sampling (``rx200_opt.timing.COLLISION_STEP``), so the planners, the final re-check
#: and ``time_path`` look at equally dense samples. The coarse-to-fine checks reject most colliding
#: motions at their first, coarse samples, so the finer step costs little where it matters.
DEFAULT_RESOLUTION = 0.005

#: The resolution of the final re-check of every returned path [rad]: the planners' own.
CHECK_RESOLUTION = DEFAULT_RESOLUTION

#: Finest resolution a motion check takes [rad]: a full turn of a joint is then 6 million samples.
MIN_RESOLUTION = 1e-6


def as_resolution(value: object, name: str = "resolution") -> float:
    """A motion-check resolution [rad]: a finite number >= MIN_RESOLUTION (an InputError otherwise)."""
    out = as_scalar(value, name, positive=True, unit="rad")
    if out < MIN_RESOLUTION:
        raise InputError(
            f"{name} must be at least {MIN_RESOLUTION:g} rad (finer checks would take millions of samples per "
            f"motion), got {out!r}"
        )
    return out


def sample_count(q0: np.ndarray, q1: np.ndarray, resolution: float) -> int:
    """How many samples :func:`interpolate` puts on the segment ``q0 -> q1`` (``q0`` excluded)."""
    d = q1 - q0
    return max(1, math.ceil(math.sqrt(float(d.dot(d))) / resolution - 1e-9))  # np.linalg.norm's own arithmetic


def batched_count(n: int, bad: int, first_chunk: int) -> int:
    """How many of ``n`` samples :meth:`MotionChecker.first_collision` hands over when ``bad`` is the first not free.

    Batches of ``first_chunk``, twice, four times as many, ... up to the one holding ``bad``
    (``bad == n``: all).
    """
    end, chunk = 0, max(1, int(first_chunk))
    while end < n and end <= bad:
        end, chunk = min(n, end + chunk), 2 * chunk
    return end


def interpolate(q0: np.ndarray, q1: np.ndarray, resolution: float, include_start: bool = False) -> np.ndarray:
    """Configurations along the straight segment ``q0 -> q1`` at most ``resolution`` apart.

    Args:
        q0: Segment start (5,) [rad].
        q1: Segment end (5,) [rad].
        resolution: Largest Euclidean joint-space step between consecutive samples [rad].
        include_start: Whether ``q0`` itself is the first sample.

    Returns:
        Samples (n, 5) ending exactly at ``q1`` (n >= 1).
    """
    n = sample_count(q0, q1, resolution)
    t = np.arange(0 if include_start else 1, n + 1) / n
    return q0 + t[:, None] * (q1 - q0)


def path_samples(waypoints: np.ndarray, resolution: float) -> np.ndarray:
    """Every configuration a dense check of the polyline ``waypoints`` visits, start included."""
    parts = [waypoints[:1]]
    for a, b in itertools.pairwise(waypoints):
        parts.append(interpolate(a, b, resolution))
    return np.concatenate(parts)


def path_length(waypoints: np.ndarray) -> float:
    """Length of a joint-space polyline (K, n): the sum of Euclidean segment lengths [rad].

    Raises:
        InputError: Not a numeric 2-D array.
    """
    if not (type(waypoints) is np.ndarray and waypoints.ndim == 2):
        try:
            waypoints = np.asarray(waypoints, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"waypoints must be a numeric (K, 5) array [rad], got {waypoints!r}") from exc
        if waypoints.ndim != 2:
            raise InputError(f"waypoints must have shape (K, 5), got {waypoints.shape}")
    if len(waypoints) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())


class MotionChecker:
    """Counting, batched motion checks on top of a collision checker.

    Args:
        checker: Any object with ``are_free(Q (N, 5)) -> (N,) bool`` (the project's
            :class:`~rx200_opt.collision.CollisionChecker`).
        resolution: Largest joint-space step between checked configurations [rad].

    Attributes:
        checks: Number of configurations handed to the checker so far.
        calls: Number of batched calls made.
        seconds: Wall time spent inside the checker's ``are_free`` (or, for OMPL's per-state
            checks, ``is_free``) so far [s]: the cost per check is ``seconds / checks``.

    Raises:
        InputError: A checker without ``are_free``, or a resolution that is not a finite number > 0.

    :meth:`edge_is_free`, :meth:`advance` and :meth:`first_collision` are the planners' inner loop:
    they take float arrays already validated (by :meth:`Problem.build` or :meth:`as_path`).
    """

    def __init__(self, checker: CollisionChecker, resolution: float = DEFAULT_RESOLUTION) -> None:
        if not callable(getattr(checker, "are_free", None)):
            raise InputError(f"checker must have are_free(Q) (a CollisionChecker), got {type(checker).__name__}")
        self.checker = checker
        self.resolution = as_resolution(resolution)
        self.checks = 0
        self.calls = 0
        self.seconds = 0.0
        robot = getattr(checker, "robot", None)
        #: Joint limits (5,) [rad] of the checker's robot, None when it has none.
        self.lower = None if robot is None else np.asarray(robot.lower, float)
        self.upper = None if robot is None else np.asarray(robot.upper, float)

    @property
    def nq(self) -> int:
        """Number of joints of the checker's robot (5 when it has none)."""
        return 5 if self.lower is None else len(self.lower)

    def as_path(self, waypoints: np.ndarray, name: str = "waypoints") -> np.ndarray:
        """``waypoints`` validated as a joint-space polyline (K, nq) [rad], K >= 1.

        Raises:
            InputError: A wrong shape, an empty path or a non-finite value.
        """
        W, _ = as_configurations(waypoints, self.nq, name)
        if len(W) == 0:
            raise InputError(f"{name} must hold at least one configuration, got shape {W.shape}")
        return W

    def are_free(self, Q: np.ndarray) -> np.ndarray:
        """Collision-free flags (N,) of configurations (N, 5), counted."""
        self.checks += len(Q)
        self.calls += 1
        t0 = time.perf_counter()
        free = self.checker.are_free(Q)
        self.seconds += time.perf_counter() - t0
        return np.asarray(free, dtype=bool)

    def first_collision(self, samples: np.ndarray, first_chunk: int = 16) -> int:
        """Index of the first colliding row of ``samples``, or ``len(samples)`` when all are free.

        The rows are checked in batches of ``first_chunk``, then twice, four times as many, ...:
        at most twice the work of a one-by-one scan, in a logarithmic number of calls.
        """
        n = len(samples)
        i, chunk = 0, max(1, int(first_chunk))
        while i < n:
            j = min(n, i + chunk)
            free = self.are_free(samples[i:j])
            if not free.all():
                return i + int(np.argmin(free))
            i, chunk = j, 2 * chunk
        return n

    def edge_is_free(self, q0: np.ndarray, q1: np.ndarray) -> bool:
        """Whether the straight motion ``q0 -> q1`` is free (``q0`` itself is assumed checked).

        The samples go to the checker coarse to fine (bisection order): a blocked motion is
        usually found after a few coarse samples, a free one costs the same as in order.
        """
        samples = interpolate(q0, q1, self.resolution)
        return self.first_collision(samples[bisection_order(len(samples))], first_chunk=8) == len(samples)

    def advance(self, q0: np.ndarray, q1: np.ndarray, step: float) -> np.ndarray:
        """Extend from ``q0`` toward ``q1`` in steps of ``step`` [rad] until reached or trapped.

        This is the report's ``extend_tree`` (section II.C.2c) run to its end: each step of length
        ``step`` is *Advanced* when the motion to it is free, the walk stops *Trapped* at the first
        step whose motion collides, and it has *Reached* ``q1`` when the last node is ``q1``. The
        nodes are checked first (coarse, in growing batches, up to the first colliding one), then
        the motions into the free ones densely, so the far, blocked part of a long walk costs only
        its nodes.

        Args:
            q0: Start of the walk (5,), already known to be free [rad].
            q1: Target (5,) [rad].
            step: Node spacing along the walk [rad].

        Returns:
            The free nodes (k, 5) in order, each ``step`` apart and the last possibly ``q1``; empty
            when the first step is already blocked.
        """
        delta = q1 - q0
        d = float(np.linalg.norm(delta))
        if d < 1e-12:
            return np.empty((0, q0.shape[0]))
        n_nodes = max(1, math.ceil(d / step - 1e-9))
        frac = np.minimum(np.arange(1, n_nodes + 1) * (step / d), 1.0)
        nodes = q0 + frac[:, None] * delta
        nodes[-1] = q1  # exactly, so that callers can test for Reached by equality
        # Coarse first: the nodes themselves, in growing batches, up to the first one that collides.
        n_free = self.first_collision(nodes, first_chunk=4)
        if n_free == 0:
            return nodes[:0]
        # Then the motions into the free nodes, densely (the nodes are checked already); the last,
        # shorter step gets as many samples as the others, which only makes it finer.
        per_step = max(1, math.ceil(step / self.resolution - 1e-9))
        if per_step > 1:
            sub = np.arange(1, per_step) / per_step
            ends = nodes[:n_free]
            starts = np.concatenate([q0[None], ends[:-1]])
            samples = (starts[:, None, :] + sub[None, :, None] * (ends - starts)[:, None, :]).reshape(-1, q0.shape[0])
            n_free = min(n_free, self.first_collision(samples, first_chunk=4 * (per_step - 1)) // (per_step - 1))
        return nodes[:n_free]

    def path_is_free(self, waypoints: np.ndarray, resolution: float | None = None) -> tuple[bool, int]:
        """Dense check of a whole polyline, start included.

        Returns:
            Whether every sample is free, and the index of the first colliding segment (or -1).
        """
        res = self.resolution if resolution is None else as_scalar(resolution, "resolution", positive=True, unit="rad")
        waypoints = self.as_path(waypoints)
        certified = self._certified_path_check(waypoints, res)
        if certified is not None:
            return certified
        samples = [waypoints[:1]]
        seg_of = [np.array([0])]
        for i, (a, b) in enumerate(itertools.pairwise(waypoints)):
            s = interpolate(a, b, res)
            samples.append(s)
            seg_of.append(np.full(len(s), i))
        all_samples = np.concatenate(samples)
        bad = self.first_collision(all_samples, first_chunk=256)
        if bad == len(all_samples):
            return True, -1
        return False, int(np.concatenate(seg_of)[bad])

    def _certified_path_check(self, waypoints: np.ndarray, resolution: float) -> tuple[bool, int] | None:
        """:meth:`path_is_free` through the checker's ``first_colliding_sample`` (None: it has none).

        The same verdict as checking every sample, counted as :meth:`first_collision` counts the
        samples it hands over (in batches of 256, 512, ...), so the statistics stay those of a
        sample-by-sample check.
        """
        first = getattr(self.checker, "first_colliding_sample", None)
        if first is None or len(waypoints) < 2:
            return None
        counts = np.array([max(1, math.ceil(math.sqrt(float(d.dot(d))) / resolution - 1e-9))
                           for d in np.diff(waypoints, axis=0)], dtype=np.int64)  # fmt: skip  # as sample_count
        t0 = time.perf_counter()
        bad = first(waypoints, counts)
        if bad is None:
            return None
        self.seconds += time.perf_counter() - t0
        total = 1 + int(counts.sum())
        self.checks += batched_count(total, bad, 256)
        self.calls += 1
        if bad == total:
            return True, -1
        return False, 0 if bad == 0 else int(np.searchsorted(np.cumsum(counts), bad, side="left"))
