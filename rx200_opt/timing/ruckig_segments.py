"""Ruckig's solver and its trajectories as constant-jerk segments: state-to-state and rest-to-rest.

:class:`SegmentSolver` holds the reusable ruckig solvers of one
:class:`~rx200_opt.timing.limits.Limits` (time-optimal, jerk-limited motions between two states,
phase-synchronised); :func:`ruckig_pieces` turns a ruckig trajectory into the constant-jerk
intervals of a :class:`~rx200_opt.timing.trajectory.Trajectory` (with the kernels of
:mod:`rx200_opt.timing.kernels`), :func:`rest_segment` times a straight segment rest to rest,
:func:`rest_chain` every segment of a path at once (with the solver: what a timing method starts
from, in one call), and :func:`joint_durations` gives joints' durations alone without building pieces.
Every timing method builds on these.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization
from ruckig import Trajectory as RuckigTrajectory

from rx200_opt._lazy import LazyModule
from rx200_opt.errors import TrajectoryError
from rx200_opt.timing.limits import Limits
from rx200_opt.timing.trajectory import Pieces, Trajectory

#: The compiled kernels (numba), imported when first used: ``import rx200_opt`` stays fast.
kernels = LazyModule("rx200_opt.timing.kernels")

__all__ = [
    "JointProblem",
    "RestChain",
    "SegmentSolver",
    "joint_durations",
    "rest_chain",
    "rest_segment",
    "ruckig_pieces",
    "standstill",
]

#: Ruckig's results that carry a trajectory.
_OK = (Result.Working, Result.Finished)

_SOLVERS = threading.local()


class SegmentSolver:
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
    def for_limits(cls, limits: Limits) -> SegmentSolver:
        """The solver of ``limits``, reused by the next call in this thread with the same object.

        Building one costs more than timing a short segment; :class:`~rx200_opt.timing.limits.Limits`
        are immutable, so a solver made for them stays right. One per thread, as ruckig's buffers are
        not shared.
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
        inp.current_position = q0 if isinstance(q0, list) else q0.tolist()
        inp.current_velocity = v0 if isinstance(v0, list) else v0.tolist()
        inp.target_position = q1 if isinstance(q1, list) else q1.tolist()
        inp.target_velocity = v1 if isinstance(v1, list) else v1.tolist()
        tr = self.scratch if out is None else out
        try:
            res = self.otg.calculate(inp, tr)
        except (RuntimeError, RuckigError):  # ruckig raises on inputs it rejects
            return None
        return tr if res in _OK else None

    def segment(
        self,
        q0: np.ndarray | list[float],
        v0: np.ndarray | list[float],
        q1: np.ndarray | list[float],
        v1: np.ndarray | list[float],
    ) -> Pieces | None:
        """The time-optimal state-to-state segment as constant-jerk intervals (:func:`ruckig_pieces`), or None if none.

        Solved into a trajectory of its own (not the scratch one), so the intervals stay valid.
        """
        tr = self.solve(q0, v0, q1, v1, out=RuckigTrajectory(self.n))
        return None if tr is None else ruckig_pieces(tr, self.n)


def ruckig_pieces(tr: RuckigTrajectory, n: int) -> Pieces:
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


def _intervals(R: np.ndarray, m: int, T: float, n: int) -> Pieces:
    """Constant-jerk intervals from per-joint phases (:func:`rx200_opt.timing.kernels.intervals`).

    ``R`` (n, 5 m) holds m phase durations, then the position, velocity, acceleration and jerk at
    each phase start; the last phase is the hold.
    """
    return kernels.intervals(np.ascontiguousarray(R, dtype=np.float64), m, float(T), n)


def standstill(W: np.ndarray, method: str, names: tuple[str, ...]) -> Trajectory:
    """The trajectory of a path that does not move: one interval of zero duration at ``W[0]`` [rad]."""
    n = W.shape[1]
    z = np.zeros((1, n))
    return Trajectory(np.zeros(2), W[:1], z, z, z, np.zeros(1, np.int64), W[:1], np.zeros(1), z, method, names)


def rest_segment(
    solver: SegmentSolver,
    q0: np.ndarray,
    q1: np.ndarray,
    minimum_duration: float | None = None,
    path_accel: float = np.inf,
) -> Pieces:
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
    return _on_line(_line_profile(solver, q0, q1, minimum_duration, path_accel), q0, q1)


def _on_line(tr: RuckigTrajectory, q0: np.ndarray, q1: np.ndarray) -> Pieces:
    """The constant-jerk intervals of the line from ``q0`` to ``q1`` [rad] along the 1-DOF profile ``tr`` of s(t)."""
    d = q1 - q0
    knots, S, SD, SDD, SJ = ruckig_pieces(tr, 1)
    return knots, q0 + S * d, SD * d, SDD * d, SJ * d


def _line_profile(
    solver: SegmentSolver,
    q0: np.ndarray,
    q1: np.ndarray,
    minimum_duration: float | None = None,
    path_accel: float = np.inf,
) -> RuckigTrajectory:
    """The 1-DOF ruckig profile s(t) of a straight rest-to-rest segment (see :func:`rest_segment`)."""
    ad = np.abs(q1 - q0)
    moving = ad > 0.0
    lim = solver.limits
    inp = solver.inp1  # shared with joint_durations: set every field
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


def _rest_profiles(solver: SegmentSolver, W: np.ndarray) -> list[RuckigTrajectory]:
    """The 1-DOF profiles of every straight segment of ``W`` (:func:`_line_profile`'s), their limits all at once."""
    ad = np.abs(np.diff(W, axis=0))
    moving = ad > 0.0
    d = np.where(moving, ad, 1.0)
    lim = solver.limits
    per = [np.min(np.where(moving, x / d, np.inf), axis=1).tolist() for x in (lim.velocity, lim.acceleration, lim.jerk)]
    inp, otg = solver.inp1, solver.otg1
    out = []
    for i, (v, a, j) in enumerate(zip(*per, strict=True)):
        inp.current_position, inp.target_position = [0.0], [1.0]
        inp.current_velocity, inp.target_velocity = [0.0], [0.0]
        inp.minimum_duration = None
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
        tr = RuckigTrajectory(1)
        try:
            res = otg.calculate(inp, tr)
        except (RuntimeError, RuckigError):
            res = None
        out.append(tr if res in _OK else _line_profile(solver, W[i], W[i + 1]))  # the latter raises its error
    return out


@dataclass(frozen=True)
class RestChain:
    """A path's straight segments, each timed rest to rest, and the solver that times the other motions.

    What every timing method starts from: the rest-to-rest motion along the lines the planner checked
    is what ``"rest"`` is made of and what the blend search falls back to segment by segment, and its
    durations scale the blends' pass-through velocities. One call (:func:`rest_chain`) gives all of it.

    Attributes:
        solver: The ruckig solver of the limits (:meth:`SegmentSolver.for_limits`).
        durations: Each segment's rest-to-rest duration (K-1,) [s].
        pieces: Each segment's rest-to-rest constant-jerk intervals (as :func:`rest_segment` gives them).
    """

    solver: SegmentSolver
    durations: np.ndarray
    pieces: tuple[Pieces, ...]


def rest_chain(limits: Limits, W: np.ndarray) -> RestChain:
    """Every straight segment of waypoints ``W`` (K, n) [rad], consecutive ones distinct, timed rest to rest.

    The same motions as :func:`rest_segment` on each segment (the same 1-DOF profiles), with the
    solver of ``limits`` for the state-to-state ones.

    Raises:
        TrajectoryError: Ruckig found no motion on a segment (it reports an error).
    """
    solver = SegmentSolver.for_limits(limits)
    profiles = _rest_profiles(solver, W)
    pieces = tuple(_on_line(tr, W[i], W[i + 1]) for i, tr in enumerate(profiles))
    return RestChain(solver, np.array([tr.duration for tr in profiles]), pieces)


#: One joint's 1-DOF problem for :func:`joint_durations`: ``(joint, q0, v0, q1, v1)`` [rad, rad/s].
JointProblem = tuple[int, float, float, float, float]


def joint_durations(solver: SegmentSolver, problems: Iterable[JointProblem]) -> list[float]:
    """Time-optimal durations [s] of joints alone, each from (q0, v0) to (q1, v1) at rest acceleration.

    One entry per problem (inf where ruckig finds no motion). A search step asks for all the
    durations it needs at once (a segment's joints, or one joint's trials on one side of a
    waypoint); the solver remembers every answer, so a problem asked again costs a lookup.
    """
    memo = solver.joint_memo
    tr = solver.scratch1
    out = []
    for key in problems:
        d = memo.get(key)
        if d is None:
            j, q0, v0, q1, v1 = key
            inp = solver.inp_joint[j]
            inp.current_position, inp.target_position = [q0], [q1]
            inp.current_velocity, inp.target_velocity = [v0], [v1]
            try:
                d = tr.duration if solver.otg1.calculate(inp, tr) in _OK else math.inf
            except (RuntimeError, RuckigError):  # ruckig raises on inputs it rejects
                d = math.inf
            memo[key] = d
        out.append(d)
    return out
