"""The blended method: pass-through velocities at the interior waypoints, validated and reduced.

The arm passes through the interior waypoints of a path without stopping. Each segment between two
waypoints is ruckig's time-optimal state-to-state motion between the pass-through velocities at its
ends (:class:`~rx200_opt.timing.ruckig_segments.SegmentSolver`), and its duration depends only on
those two velocities. So the velocities are chosen for the shortest chain: dynamic programming over
a ladder of candidates per waypoint (:data:`BLEND_SCALES` times the waypoint's tangent), coordinate
descent over the full ladder, then a joint-by-joint refinement (:func:`pass_through_velocities`).
Such segments leave the straight joint-space lines the planner checked, so each one is validated
(:class:`~rx200_opt.timing.validation.SegmentCheck`: limits, joint range, torques, collisions with
the checker's margin); the waypoint nearer to each violation is slowed down round by round, first
across the failing segment, down to a stop, where the segment is the checked straight line again
(:func:`time_blended`). Why these constants: ``docs/timing.md``; their measured effect:
``benchmarks/results/timing.md``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from ruckig import Result, RuckigError
from ruckig import Trajectory as RuckigTrajectory

from rx200_opt.timing.limits import Limits
from rx200_opt.timing.ruckig_segments import RestChain, SegmentSolver, joint_durations, rest_chain, rest_segment
from rx200_opt.timing.sampling import continuity_violations
from rx200_opt.timing.torques import DYNAMIC_KINDS, time_scale
from rx200_opt.timing.trajectory import Trajectory
from rx200_opt.timing.validation import SegmentCheck, ValidationReport, check_pieces, finish_segments

__all__ = [
    "BLEND_ALONG",
    "BLEND_COARSE",
    "BLEND_REDUCTION",
    "BLEND_REDUCTIONS",
    "BLEND_SCALES",
    "pass_through_velocities",
    "time_blended",
]

#: Pass-through velocities tried at each interior waypoint by ``method="blended"``, as multiples of
#: the waypoint's tangent ``(q[i+1] - q[i-1]) / (T[i-1] + T[i])`` (``T``: the rest-to-rest durations
#: of the two adjacent segments; each joint clipped to its velocity limit). Ascending: index 0 is a
#: stop. The rungs above 1.5 let a path of many short collinear segments reach full speed; the
#: joint-by-joint refinement then moves individual joints off the ladder.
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
#: it where that is faster): the projection of a blend that mostly follows the other segment is all
#: but a stop, and half of the fastest motion keeps most of the blend's gain (``docs/timing.md``).
BLEND_ALONG = 0.5


def _vertex_candidates(W: np.ndarray, T_rest: np.ndarray, vmax: np.ndarray) -> list[np.ndarray]:
    """Pass-through velocity candidates per waypoint (:data:`BLEND_SCALES`); index 0 is a stop."""
    n = W.shape[1]
    cap = vmax * (1.0 - 1e-6)  # strictly inside the limit: ruckig needs a reachable target state
    tangent = (W[2:] - W[:-2]) / np.maximum(T_rest[:-1] + T_rest[1:], 1e-12)[:, None]  # (K-2, n)
    ladders = np.clip(np.asarray(BLEND_SCALES)[None, :, None] * tangent[:, None, :], -cap, cap)
    return [np.zeros((1, n)), *ladders, np.zeros((1, n))]


def _within_range(tr: RuckigTrajectory, lower: np.ndarray | None, upper: np.ndarray | None) -> bool:
    """Whether ruckig's position extrema of a segment lie in the joint range (always, without one)."""
    if lower is None or upper is None:
        return True
    ext = tr.position_extrema
    return all(lower[j] <= e.min and e.max <= upper[j] for j, e in enumerate(ext))


#: Waypoints closer than this to a joint limit [rad] make the blend search check ruckig's position
#: extrema (a blend overshoots its waypoints by much less at these limits).
_RANGE_MARGIN = 0.5


def _blend_levels(
    solver: SegmentSolver,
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
    two segments, sweep after sweep until none does: nearly the full programme's chain at a
    fraction of its ruckig calls.
    """
    K = len(W)
    cost, alone = _segment_costs(solver, W, cands, T_rest, lower, upper)
    rungs = [[k for k in BLEND_COARSE if k < len(c)] for c in cands]
    levels = _shortest_chain(rungs, cost, K)
    _descend(levels, cands, cost)
    chain = [(i, levels[i], levels[i + 1]) for i in range(K - 1)]
    return levels, [cost(*key) for key in chain], [alone.get(key) for key in chain]


def _segment_costs(
    solver: SegmentSolver,
    W: np.ndarray,
    cands: list[np.ndarray],
    T_rest: np.ndarray,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
) -> tuple[Any, dict[tuple[int, int, int], list[float]]]:
    """``cost(i, a, b)``: segment i's duration [s] from candidate a to b (inf where ruckig finds none), memoised.

    Also the joints' own durations of every segment solved (filled as ``cost`` is called).
    """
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

    return cost, alone


def _shortest_chain(rungs: list[list[int]], cost: Any, K: int) -> list[int]:
    """The rung per waypoint of the least total duration over ``rungs`` (dynamic programming)."""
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
    return levels


def _descend(levels: list[int], cands: list[np.ndarray], cost: Any) -> None:
    """Coordinate descent over the full ladder, in place: each waypoint to a neighbouring rung while that is faster."""
    K = len(levels)
    for _ in range(len(BLEND_SCALES)):  # until nothing improves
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


def _refine_joints(
    solver: SegmentSolver,
    W: np.ndarray,
    V: np.ndarray,
    T_rest: np.ndarray,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
    durations: list[float] | None = None,
    alone: list[list[float] | None] | None = None,
) -> np.ndarray:
    """Improve the pass-through velocities joint by joint (coordinate descent).

    A time-synchronised segment lasts at least as long as its slowest joint takes alone, so only the
    joints that are the slowest in one of a waypoint's two segments can shorten them. For those, one
    at a time, other velocities at the waypoint are tried (the current one scaled by 0.75, 1.25 and
    1.5, and the mean velocities of the incoming and of the outgoing rest-to-rest segment, once and
    twice), screened by two 1-DOF ruckig calls each (the joint alone), and the three best of them
    re-timed with all joints together: a change is kept only if the two segments get shorter, so
    the chain never gets slower. One sweep over the waypoints.
    """
    K, n = W.shape
    ref = _JointRefinement(solver, W, V, T_rest, lower, upper, durations, alone)
    for k in range(1, K - 1):
        for _step in range(n):
            if not ref.improve(k):
                break
    return np.array(ref.Vl)


#: A screened trial of the refinement: (bound on the two segments' duration [s], the joint's velocity
#: [rad/s], its own durations before and after the waypoint [s]).
_Trial = tuple[float, float, float, float]


class _JointRefinement:
    """The state of :func:`_refine_joints`: velocities, each joint's own and each segment's durations."""

    def __init__(
        self,
        solver: SegmentSolver,
        W: np.ndarray,
        V: np.ndarray,
        T_rest: np.ndarray,
        lower: np.ndarray | None,
        upper: np.ndarray | None,
        durations: list[float] | None,
        alone: list[list[float] | None] | None,
    ) -> None:
        K, n = W.shape
        self.solver, self.lower, self.upper = solver, lower, upper
        # plain Python floats: these loops are many small steps, where numpy calls cost more than work
        self.cap = (solver.limits.velocity * (1.0 - 1e-6)).tolist()
        self.Wl, self.Vl = W.tolist(), V.tolist()
        self.Tl = T_rest.tolist()
        Wl, Vl = self.Wl, self.Vl
        own = alone if alone is not None else [None] * (K - 1)
        # the joints' own durations of every segment not given, in one call into the solver
        missing = [i for i in range(K - 1) if own[i] is None]
        found = iter(joint_durations(solver, [(j, Wl[i][j], Vl[i][j], Wl[i + 1][j], Vl[i + 1][j])
                                              for i in missing for j in range(n)]))  # fmt: skip
        self.D = [list(d) if (d := own[i]) is not None else [next(found) for _ in range(n)] for i in range(K - 1)]
        self.near = _near_ranges(W, lower, upper)
        self.S = (
            [self.true_duration(i, Vl[i], Vl[i + 1]) for i in range(K - 1)] if durations is None else list(durations)
        )

    def true_duration(self, i: int, v0: list[float], v1: list[float]) -> float:
        """Segment i's duration [s] with all joints between these velocities (inf where it leaves the range)."""
        if not any(v0) and not any(v1):
            return self.Tl[i]
        tr = self.solver.solve(self.Wl[i], v0, self.Wl[i + 1], v1)
        if tr is None or (self.near[i] and not _within_range(tr, self.lower, self.upper)):
            return math.inf
        return tr.duration

    def improve(self, k: int) -> bool:
        """One pass over waypoint k's bottleneck joints; whether a velocity changed."""
        improved = False
        Da, Db = self.D[k - 1], self.D[k]
        for j in {Da.index(max(Da)), Db.index(max(Db))}:
            other_a = max(Da[:j] + Da[j + 1 :])
            other_b = max(Db[:j] + Db[j + 1 :])
            here = max(other_a, Da[j]) + max(other_b, Db[j])
            if other_a + other_b >= here - 1e-9:  # the other joints already take this long
                continue
            screened = self._screen(k, j, other_a, other_b, here)
            if self._accept(k, j, screened, other_b):
                improved = True
        return improved

    def _screen(self, k: int, j: int, other_a: float, other_b: float, here: float) -> list[_Trial]:
        """Joint j's trial velocities at waypoint k that its own durations say could shorten the two segments.

        Each as ``(bound on the two segments' duration, velocity, joint's durations before and after)``.
        """
        solver, Wl, Vl, Tl = self.solver, self.Wl, self.Vl, self.Tl
        Da, Db = self.D[k - 1], self.D[k]
        qa, qk, qb = Wl[k - 1], Wl[k], Wl[k + 1]
        cap = self.cap
        b_first = Db[j] - other_b > Da[j] - other_a
        v_in = (qk[j] - qa[j]) / Tl[k - 1]
        v_out = (qb[j] - qk[j]) / Tl[k]
        vk = Vl[k][j]
        trials = {vk * 0.75, vk * 1.25, vk * 1.5, v_in, 2 * v_in, v_out, 2 * v_out}
        vs = [v for v in (min(max(v, -cap[j]), cap[j]) for v in trials) if v != vk]
        # the side where joint j is more of a bottleneck first, every trial in one call; the other
        # side only for the trials that side alone does not already rule out, in a second call
        into_a = [(j, qa[j], Vl[k - 1][j], qk[j], v) for v in vs]
        out_of_b = [(j, qk[j], v, qb[j], Vl[k + 1][j]) for v in vs]
        if b_first:
            tbs = joint_durations(solver, out_of_b)
            keep = [i for i, tb in enumerate(tbs) if other_a + max(other_b, tb) < here - 1e-9]
            tas = joint_durations(solver, [into_a[i] for i in keep])
            pairs = [(i, ta, tbs[i]) for i, ta in zip(keep, tas, strict=True)]
        else:
            tas_all = joint_durations(solver, into_a)
            keep = [i for i, ta in enumerate(tas_all) if max(other_a, ta) + other_b < here - 1e-9]
            tbs_kept = joint_durations(solver, [out_of_b[i] for i in keep])
            pairs = [(i, tas_all[i], tb) for i, tb in zip(keep, tbs_kept, strict=True)]
        screened: list[_Trial] = []
        for i, ta, tb in pairs:
            t = max(other_a, ta) + max(other_b, tb)
            if t < here - 1e-9:
                screened.append((t, vs[i], ta, tb))
        return screened

    def _accept(self, k: int, j: int, screened: list[_Trial], other_b: float) -> bool:
        """Re-time the three best screened trials with all joints; keep the first that shortens the segments."""
        Vl, S = self.Vl, self.S
        Da, Db = self.D[k - 1], self.D[k]
        # the joints' own durations screen the trials; all joints together decide
        # a synchronised segment takes at least as long as each of its joints alone: the
        # screened bound t and, once sa is known, sa + max(other_b, tb) skip hopeless calls
        budget = S[k - 1] + S[k] - 1e-9
        for t, v, ta, tb in sorted(screened)[:3]:
            if t >= budget:
                break
            vnew = [*Vl[k][:j], v, *Vl[k][j + 1 :]]
            sa = self.true_duration(k - 1, Vl[k - 1], vnew)
            if sa + max(other_b, tb) >= budget:
                continue
            sb = self.true_duration(k, vnew, Vl[k + 1])
            if sa + sb < budget:
                Vl[k], Da[j], Db[j], S[k - 1], S[k] = vnew, ta, tb, sa, sb
                return True
        return False


def _near_ranges(W: np.ndarray, lower: np.ndarray | None, upper: np.ndarray | None) -> list[bool]:
    """Whether each segment's waypoints come within _RANGE_MARGIN of a joint limit (K-1,)."""
    if lower is None:
        return [False] * (len(W) - 1)
    lo, hi = np.minimum(W[:-1], W[1:]), np.maximum(W[:-1], W[1:])
    return np.any(np.minimum(lo - lower, upper - hi) < _RANGE_MARGIN, axis=1).tolist()


def pass_through_velocities(
    solver: SegmentSolver,
    W: np.ndarray,
    T_rest: np.ndarray,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
    refine: bool = True,
) -> np.ndarray:
    """The blend search's pass-through velocities (K, n) [rad/s], zero at both ends.

    The ladder's shortest chain (:func:`_blend_levels`), then, with ``refine`` and an interior
    waypoint, the joint-by-joint refinement (:func:`_refine_joints`). ``T_rest`` are the segments'
    rest-to-rest durations (K-1,) [s] (:func:`~rx200_opt.timing.ruckig_segments.rest_chain`). Limits
    only: the validation comes after (:func:`time_blended`).
    """
    K = len(W)
    cands = _vertex_candidates(W, T_rest, solver.limits.velocity)
    levels, durations, alone = _blend_levels(solver, W, cands, T_rest, lower, upper)
    V0 = np.array([cands[k][levels[k]] for k in range(K)])
    if refine and K > 2:
        V0 = _refine_joints(solver, W, V0, T_rest, lower, upper, durations, alone)
    return V0


def time_blended(
    W: np.ndarray,
    checker: Any,
    limits: Limits,
    lower: np.ndarray,
    upper: np.ndarray,
    validate_result: bool,
    refine: bool = True,
) -> Trajectory:
    """The blended timing of waypoints ``W`` (K, n) [rad]: pass-through velocities, validated and reduced.

    Args:
        W: The waypoints, consecutive ones distinct (K >= 2).
        checker: The collision checker, or None for the limits only.
        limits: The limits (their dynamics included).
        lower: Lower joint limits (n,) [rad].
        upper: Upper joint limits (n,) [rad].
        validate_result: Validate every segment (and reduce the blends that fail); without it only
            the dynamic limits are kept (the optimiser's seed).
        refine: Run the joint-by-joint refinement.

    Raises:
        TrajectoryError: A segment fails even at rest at both ends (the path itself is invalid).
    """
    # one call into the solver's module gives the solver and every segment at rest (the blends'
    # scale and the fallback); the search then calls it once per motion it times
    chain = rest_chain(limits, W)
    V0 = pass_through_velocities(chain.solver, W, chain.durations, lower, upper, refine)
    search = _Reduction(chain, W, V0, checker, limits, lower, upper, validate_result)
    results = search.run()
    VW = np.array([search.velocity(k) for k in range(len(W))])
    traj = Trajectory.from_segments([r.pieces for r in results], W, VW, "blended", limits.joint_names)
    if validate_result:
        # The segments were validated one by one (the same checks validate() runs); what remains
        # is continuity across the joins and knots.
        cont = continuity_violations(traj, search.bounded)
        if cont:
            ValidationReport(tuple(cont), 0, 0).raise_if_invalid()
    return traj


class _Reduction:
    """The blend search's validation rounds: time the segments, check them, reduce the blends that fail.

    A blend that fails is reduced waypoint by waypoint, one step per round: first the part of the
    pass-through velocity across the failing segment (which takes the motion off its straight line)
    shrinks by :data:`BLEND_REDUCTION` per round and goes, then the part along it halves, then the
    waypoint stops (after :data:`BLEND_REDUCTIONS` rounds). Each version of a segment (keyed by its
    end velocities) is timed and checked once: its limits exactly at once, its collision samples
    first only at the coarse levels (a screen, which a failing blend rarely passes), and in full
    only once every segment has passed the screen, so blends that are reduced again never pay for
    their fine samples. A segment at rest at both ends that breaks the dynamic limits (torques, a
    column's acceleration) is played slower by a time scale (:mod:`rx200_opt.timing.torques`).
    """

    def __init__(
        self,
        chain: RestChain,
        W: np.ndarray,
        V0: np.ndarray,
        checker: Any,
        limits: Limits,
        lower: np.ndarray,
        upper: np.ndarray,
        validate_result: bool,
    ) -> None:
        K, n = W.shape
        self.K, self.n = K, n
        self.solver, self.W, self.V0, self.T_rest = chain.solver, W, V0, chain.durations
        self.rest = chain.pieces
        self.checker, self.limits, self.lower, self.upper = checker, limits, lower, upper
        self.validate_result = validate_result
        self.moving = np.any(V0 != 0.0, axis=1).tolist()
        self.bounded = limits.with_bounds(lower, upper)
        self.reductions = [0] * K
        self.along: list[np.ndarray | None] = [None] * K
        self.cap = limits.velocity * (1.0 - 1e-6)
        self.timed: dict[tuple, float] = {}
        self.cache: dict[tuple, SegmentCheck] = {}
        self.scale = [1.0] * (K - 1)
        self.dyn = limits.dynamics

    def stops(self, k: int) -> bool:
        """Whether waypoint k is passed at rest (a stop, or reduced all the way)."""
        return not self.moving[k] or self.reductions[k] >= BLEND_REDUCTIONS

    def velocity(self, k: int) -> np.ndarray:
        """The pass-through velocity at waypoint k after its reductions (n,) [rad/s]."""
        r = self.reductions[k]
        if self.stops(k):
            return np.zeros(self.n)
        V0k = self.V0[k]
        a = self.along[k]
        if r == 0 or a is None:
            return V0k
        if r < BLEND_REDUCTIONS - 2:
            v = a + (V0k - a) * BLEND_REDUCTION**r
        else:
            v = a if r == BLEND_REDUCTIONS - 2 else 0.5 * a
        # the part along a segment can exceed a joint's limit where the full velocity did not
        return np.clip(v, -self.cap, self.cap)

    def blame(self, k: int, i: int) -> None:
        """Reduce the blend at waypoint k one step for a failure of segment i."""
        W, V0 = self.W, self.V0
        if self.along[k] is None:  # the velocity along the failing segment i the blend shrinks towards
            d = W[i + 1] - W[i]
            u = d / np.linalg.norm(d)
            # at least BLEND_ALONG of the fastest motion along it within the velocity limits: the
            # projection of a blend that mostly follows the other segment is all but a stop
            fastest = float(np.min(self.limits.velocity / np.maximum(np.abs(u), 1e-12)))
            self.along[k] = u * max(float(V0[k] @ u), BLEND_ALONG * fastest)
        self.reductions[k] += 1
        # A reduced blend can take its two segments longer than a stop would (a velocity along one
        # segment that the other must brake and turn round): such a step is skipped.
        a, b, z = self.velocity(k - 1), self.velocity(k + 1), np.zeros(self.n)
        stop = None
        while not self.stops(k):
            v = self.velocity(k)
            if stop is None:
                stop = self.duration(k - 1, a, z) + self.duration(k, z, b)
            if self.duration(k - 1, a, v) + self.duration(k, v, b) < stop:
                break
            self.reductions[k] += 1

    def duration(self, i: int, v0: np.ndarray, v1: np.ndarray) -> float:
        """The duration [s] of segment i between these velocities (limits only), each pair once."""
        if not v0.any() and not v1.any():
            return float(self.T_rest[i])
        key = (i, v0.tobytes(), v1.tobytes())
        d = self.timed.get(key)
        if d is None:
            tr = self.solver.solve(self.W[i], v0, self.W[i + 1], v1)
            d = self.timed[key] = tr.duration if tr is not None else math.inf
        return d

    def segment(self, i: int) -> SegmentCheck:
        """Segment i between the current velocities, timed and screened (each version once)."""
        W, scale = self.W, self.scale
        at_rest = self.stops(i) and self.stops(i + 1)
        key = (i, self.velocity(i).tobytes(), self.velocity(i + 1).tobytes(), scale[i] if at_rest else 1.0)
        seg = self.cache.get(key)
        if seg is None:
            if at_rest and scale[i] == 1.0:
                pieces = self.rest[i]
            elif at_rest:  # slowed for the servos' torques: the limits scaled
                pieces = rest_segment(SegmentSolver(self.limits.scaled(scale[i])), W[i], W[i + 1])
            else:
                found = self.solver.segment(W[i], self.velocity(i), W[i + 1], self.velocity(i + 1))
                if found is None:  # ruckig found no motion for these velocities: stop at both ends
                    self.moving[i] = self.moving[i + 1] = False
                    return self.segment(i)
                pieces = found
            # unvalidated (the optimiser's seed): still within the servos' limits
            seg = self.cache[key] = SegmentCheck.screened(
                pieces, self.bounded, self.lower, self.upper, self.checker, self.validate_result
            )
        return seg

    def run(self) -> list[SegmentCheck]:
        """Round after round until every segment passes: the segments of the result."""
        K = self.K
        while True:
            results = [self.segment(i) for i in range(K - 1)]
            bad = [i for i, r in enumerate(results) if r.violations]
            if not bad and self.validate_result:
                bad = finish_segments(results, self.checker)
            if not bad:
                return results
            self.reduce(results, bad)

    def reduce(self, results: list[SegmentCheck], bad: list[int]) -> None:
        """One round's reductions for the failing segments ``bad``; raises where the path itself fails."""
        K = self.K
        # Slow down the waypoint each violation lies nearer to (in time along its segment), or the
        # other end if that one already stops.
        slow_these: dict[int, int] = {}
        for i in bad:
            T_i = results[i].pieces[0][-1]
            for v in results[i].violations:
                near, far = (i, i + 1) if 0.5 * (v.time + v.end_time) < 0.5 * T_i else (i + 1, i)
                for k in (near, far):
                    if 0 < k < K - 1 and not self.stops(k):
                        slow_these.setdefault(k, i)
                        break
        for k, i in slow_these.items():
            self.blame(k, i)
        slowed = False
        for i in bad:
            viol = results[i].violations
            if (
                self.dyn is not None
                and self.stops(i)
                and self.stops(i + 1)
                and all(v.kind in DYNAMIC_KINDS for v in viol)
            ):
                f = time_scale(*results[i].pieces, self.dyn)
                self.scale[i] *= f if f < 1.0 else 0.97  # samples at other points of the path than last time
                slowed = True
        if not slow_these and not slowed:  # a failing segment already at rest at both ends: the path itself is bad
            i = bad[0]  # the full report of that segment, naming the colliding pairs
            offset = sum(r.pieces[0][-1] for r in results[:i])
            viol, n_lim, n_col = check_pieces(
                *results[i].pieces, self.bounded, self.lower, self.upper, self.checker, offset=offset
            )
            ValidationReport(tuple(viol or results[i].violations), n_lim, n_col).raise_if_invalid()
