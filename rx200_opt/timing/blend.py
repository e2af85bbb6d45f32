"""The blended method: pass-through velocities at the interior waypoints, validated and reduced.

Dynamic programming over a ladder of pass-through velocity candidates per waypoint
(:func:`_blend_levels`), a joint-by-joint refinement (:func:`_refine_joints`), then the validation
of every segment and the reduction of the blends that fail it (:func:`_time_blended`); see
:mod:`rx200_opt.timing.methods` for how it compares with the other methods.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from ruckig import Result, RuckigError
from ruckig import Trajectory as RuckigTrajectory

from rx200_opt._lazy import LazyModule
from rx200_opt.timing.limits import Limits, _with_bounds
from rx200_opt.timing.ruckig_segments import (
    _assemble,
    _joint_duration,
    _pieces,
    _rest_durations,
    _rest_segment,
    _Ruckig,
)
from rx200_opt.timing.torques import DYNAMIC_KINDS, _dynamic_violations, _time_scale
from rx200_opt.timing.trajectory import Trajectory
from rx200_opt.timing.validation import (
    COLLISION_STEP,
    LIMIT_TOLERANCE,
    ValidationReport,
    Violation,
    _check,
    _collision_violations,
    _continuity_violations,
    _extremum_times,
    _limit_violations,
    _probe_collisions,
)

#: The compiled kernels (numba), imported when first used: ``import rx200_opt`` stays fast.
kernels = LazyModule("rx200_opt.timing.pieces")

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

        One pass serves both (:func:`rx200_opt.timing.pieces.screen_segment`): the collision grid holds
        the knots and every extremum, so the limits are checked at their extreme values on it;
        only a segment that breaks a limit gets the exact report
        (:func:`~rx200_opt.timing.validation._limit_violations`), whose runs decide which waypoint
        slows down.
        """
        knots, P, V, A, J = self.pieces
        if checker is None:
            te = _extremum_times(knots, P, V, A, J)
            self.violations = _limit_violations(knots, P, V, A, J, te, limits, lower, upper, 0.0)
            if not self.violations:
                self.check_dynamics(limits)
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
        if self.check_dynamics(limits):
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

    def check_dynamics(self, limits: Limits) -> bool:
        """The torque and column checks (:mod:`rx200_opt.timing.torques`); whether they found violations."""
        if limits.dynamics is not None:
            self.violations = _dynamic_violations(*self.pieces, limits.dynamics, limits.joint_names)
        return bool(self.violations)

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

    # A segment at rest at both ends that breaks the dynamic limits (torques, a column's
    # acceleration) is played slower: time scale[i] (:mod:`rx200_opt.timing.torques`).
    scale = [1.0] * (K - 1)
    dyn = limits.dynamics

    def segment(i: int) -> _Segment:
        at_rest = stops(i) and stops(i + 1)
        key = (i, velocity(i).tobytes(), velocity(i + 1).tobytes(), scale[i] if at_rest else 1.0)
        seg = cache.get(key)
        if seg is None:
            if at_rest:
                sv = solver if scale[i] == 1.0 else _Ruckig(limits.scaled(scale[i]))
                pieces = _rest_segment(sv, W[i], W[i + 1])
            else:
                tr = solver.solve(W[i], velocity(i), W[i + 1], velocity(i + 1), out=RuckigTrajectory(n))
                if tr is None:  # ruckig found no motion for these velocities: stop at both ends
                    moving[i] = moving[i + 1] = False
                    return segment(i)
                pieces = _pieces(tr, n)
            seg = cache[key] = _Segment(pieces)
            if validate_result:
                seg.screen(bounded, lower, upper, checker)
            else:  # unchecked, but still within the servos' limits
                seg.check_dynamics(bounded)
        return seg

    while True:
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
        slowed = False
        for i in bad:
            viol = results[i].violations
            if dyn is not None and stops(i) and stops(i + 1) and all(v.kind in DYNAMIC_KINDS for v in viol):
                f = _time_scale(*results[i].pieces, dyn)
                scale[i] *= f if f < 1.0 else 0.97  # samples at other points of the path than last time
                slowed = True
        if not slow_these and not slowed:  # a failing segment already at rest at both ends: the path itself is bad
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
