"""The compiled core's checks: a configuration, a batch, a straight motion, a planner's walk.

Each kernel reads the world from the packed arrays ``F`` and ``I`` (:mod:`rx200_opt.collision.layout`,
built and shape-checked by :class:`rx200_opt.collision.compiled_world.CompiledWorld`):

1. forward kinematics in scalars (each joint's rotation from ``sin q`` and ``1 - cos q``,
   :mod:`rx200_opt.chain`, :mod:`rx200_opt.collision.trig`), then the moving objects' world placements;
2. a broadphase: the box around the moving objects' bounding spheres; a static object (the board,
   a block) whose own axis-aligned box or bounding sphere misses it has all its pairs clear;
3. each remaining pair by :func:`rx200_opt.collision.narrowphase.pair_state`.

A configuration's verdict is :data:`FREE`, :data:`NEAR` (some pair near the margin, none in
contact: coal decides) or :data:`HIT` (a pair in contact, or a joint outside its limits).

A straight motion's samples are certified by conservative advancement. Along ``q0 + u (q1 - q0)``
no point of a moving object lies farther than ``|u - u_m| v`` from where it is at the fraction
``u_m``, with ``v = sum_j |q1_j - q0_j| arm_j`` (its lever arms per joint, :data:`ARMS`). So a
sample at ``u_m`` whose pairs ``(a, b)`` are at least ``L_ab`` apart (a lower bound: the
separating-axis gap, or the distance algorithm's lower bound) vouches for every sample with
``|u - u_m| (v_a + v_b) < L_ab - margin - cushion``: checking one sample gives the radius (a
fraction of the motion) it vouches for. A run of samples is checked at its middle sample; the run's
samples within that radius are vouched for, and the rest (at most two runs, each at most half as
long) are checked the same way. Every sample is then either vouched for or checked, so the verdict
is the same as checking every sample, in far fewer checks. The first blocked sample is searched for
left runs first (depth first); any blocked sample (an edge's free-or-not verdict) in the order the
runs arise (breadth first: coarse to fine, so that a blocked stretch shows after few checks).
"""

from __future__ import annotations

import math

import numpy as np

from rx200_opt._jit import kernel
from rx200_opt.collision.layout import (
    AABB,
    ACTIVE,
    ARMS,
    H_CUSHION,
    H_LOWER,
    H_MARGIN,
    H_NJ,
    H_NMOVING,
    H_NPAIRS,
    H_NQ,
    H_NSELF,
    H_NSTATIC,
    H_STAMP,
    H_UPPER,
    J_AXIS,
    J_K,
    J_OP,
    J_OR,
    J_PARENT,
    J_POS,
    J_SIGN,
    JOINT,
    LOCAL_P,
    LOCAL_R,
    R_STAMP,
    RATE,
    RHO,
    WORLD_P,
    WORLD_R,
)  # fmt: skip
from rx200_opt.collision.narrowphase import distance_bounds, gap_bound, sphere_face_gap
from rx200_opt.collision.trig import sin_versin

__all__ = [
    "FREE",
    "HIT",
    "NEAR",
    "RUNS",
    "config_state",
    "config_verdict",
    "configs_state",
    "edge_first_blocked",
    "path_first_blocked",
    "rows_until_blocked",
    "walk_first_blocked",
]

#: Configuration verdicts, in increasing order of concern.
FREE, NEAR, HIT = 0, 2, 3

#: Slack on every sweep [m]: the samples lie on their segment up to rounding.
SWEEP_SLACK = 1e-12

#: Rows of the runs scratch array (RUNS, 2) of :func:`first_blocked`.
RUNS = 256
#: Room kept free in it for a depth-first descent (a run at least halves at each level).
DEPTH_ROOM = 66


@kernel(inline="always")
def _turn(F: np.ndarray, r: int, p: int, k: int, sn: float, c: float) -> None:
    """Joint row ``r``'s world rotation: its parent's (row ``p``) turned about coordinate axis ``k`` (sine, cosine).

    Columns ``i = k + 1``, ``l = k + 2`` (mod 3) become ``c R_i + s R_l`` and ``c R_l - s R_i``, column
    ``k`` stays: the terms of the product with ``K0 + s K1 + t K2`` that are not zero, summed alike.
    """
    i, m = (k + 1) % 3, (k + 2) % 3
    for a in range(3):
        ri, rm = F[p, J_OR + 3 * a + i], F[p, J_OR + 3 * a + m]
        F[r, J_OR + 3 * a + k] = F[p, J_OR + 3 * a + k]
        F[r, J_OR + 3 * a + i] = c * ri + sn * rm
        F[r, J_OR + 3 * a + m] = c * rm - sn * ri


@kernel(inline="always")
def place(F: np.ndarray, q: np.ndarray) -> None:
    """Forward kinematics at ``q`` and the moving objects' world centres (into ``F``; rotations: :func:`rotate`)."""
    nj = int(F[0, H_NJ])
    for j in range(1, nj):
        r, p = 1 + j, 1 + int(F[1 + j, J_PARENT])
        sn, t = sin_versin(q[j - 1])
        for a in range(3):
            F[r, J_OP + a] = F[p, J_OP + a] + (
                F[p, J_OR + 3 * a] * F[r, J_POS]
                + F[p, J_OR + 3 * a + 1] * F[r, J_POS + 1]
                + F[p, J_OR + 3 * a + 2] * F[r, J_POS + 2]
            )
        if F[r, J_AXIS] >= 0.0:
            _turn(F, r, p, int(F[r, J_AXIS]), F[r, J_SIGN] * sn, 1.0 - t)
            continue
        for b in range(3):
            m0 = F[r, J_K + b] + sn * F[r, J_K + 9 + b] + t * F[r, J_K + 18 + b]
            m1 = F[r, J_K + 3 + b] + sn * F[r, J_K + 12 + b] + t * F[r, J_K + 21 + b]
            m2 = F[r, J_K + 6 + b] + sn * F[r, J_K + 15 + b] + t * F[r, J_K + 24 + b]
            for a in range(3):
                F[r, J_OR + 3 * a + b] = (
                    F[p, J_OR + 3 * a] * m0 + F[p, J_OR + 3 * a + 1] * m1 + F[p, J_OR + 3 * a + 2] * m2
                )
    F[0, H_STAMP] += 1.0
    for g in range(int(F[0, H_NMOVING])):
        o = 1 + nj + g
        if F[o, ACTIVE] == 0.0:
            continue
        r = 1 + int(F[o, JOINT])
        for a in range(3):
            F[o, WORLD_P + a] = F[r, J_OP + a] + (
                F[r, J_OR + 3 * a] * F[o, LOCAL_P]
                + F[r, J_OR + 3 * a + 1] * F[o, LOCAL_P + 1]
                + F[r, J_OR + 3 * a + 2] * F[o, LOCAL_P + 2]
            )


@kernel(inline="always")
def rotate(F: np.ndarray, o: int) -> None:
    """Object row ``o``'s world rotation at the configuration placed last, unless computed already (or static)."""
    if F[o, JOINT] == 0.0 or F[o, R_STAMP] == F[0, H_STAMP]:
        return
    F[o, R_STAMP] = F[0, H_STAMP]
    r = 1 + int(F[o, JOINT])
    for a in range(3):
        for b in range(3):
            F[o, WORLD_R + 3 * a + b] = (
                F[r, J_OR + 3 * a] * F[o, LOCAL_R + b]
                + F[r, J_OR + 3 * a + 1] * F[o, LOCAL_R + 3 + b]
                + F[r, J_OR + 3 * a + 2] * F[o, LOCAL_R + 6 + b]
            )


@kernel(inline="always")
def _pair(F: np.ndarray, a: int, b: int, margin: float, cushion: float, radius: float) -> tuple[int, float]:
    """One pair at the placed configuration: its verdict (FREE, NEAR, HIT) and the radius it lets stand.

    The radius (a fraction of the motion being certified, :data:`RATE`) is ``radius`` or less: how
    far from this sample the pair stays clear of the margin plus the cushion. A pair whose bounding
    spheres clear that is not looked at further, nor one whose first separating-axis bound
    (:func:`~rx200_opt.collision.narrowphase.sphere_face_gap`, ``a``'s sphere beyond a face of box
    ``b``) is enough: then ``a``'s world rotation is not needed (computed later, if at all), and
    the bound is the one :func:`~rx200_opt.collision.narrowphase.gap_bound` would return.
    """
    rate = F[a, RATE] + F[b, RATE]
    clear = margin + cushion
    dx, dy, dz = (
        F[b, WORLD_P] - F[a, WORLD_P],
        F[b, WORLD_P + 1] - F[a, WORLD_P + 1],
        F[b, WORLD_P + 2] - F[a, WORLD_P + 2],
    )
    reach = F[a, RHO] + F[b, RHO] + clear + radius * rate
    if dx * dx + dy * dy + dz * dz > reach * reach:
        return FREE, radius
    rotate(F, b)
    enough = clear + radius * rate
    lower = sphere_face_gap(F, a, b, dx, dy, dz)
    if not lower > enough:
        rotate(F, a)
        lower = gap_bound(F, a, b, enough)
    if not lower > clear:
        lower, upper = distance_bounds(F, a, b, margin - cushion, clear)
        if upper < margin - cushion:
            return HIT, 0.0
        if not lower > clear:
            return NEAR, 0.0
    if rate > 0.0:
        radius = min(radius, (lower - clear - SWEEP_SLACK) / rate)
    return FREE, max(radius, 0.0)


@kernel(inline="always")
def _in_limits(F: np.ndarray, q: np.ndarray) -> bool:
    """Whether every joint of ``q`` is within its limits."""
    for i in range(int(F[0, H_NQ])):
        if not F[0, H_LOWER + i] <= q[i] <= F[0, H_UPPER + i]:
            return False
    return True


@kernel(inline="always")
def _moving_box(F: np.ndarray, nj: int, reach: float, w: float) -> tuple[float, float, float, float, float, float]:
    """The box around the moving objects' bounding spheres, each widened by ``reach`` [m] and its sweep over ``w``."""
    x0 = y0 = z0 = 1e300
    x1 = y1 = z1 = -1e300
    for g in range(int(F[0, H_NMOVING])):
        o = 1 + nj + g
        if F[o, ACTIVE] == 0.0:
            continue
        r = F[o, RHO] + w * F[o, RATE] + reach
        x0, x1 = min(x0, F[o, WORLD_P] - r), max(x1, F[o, WORLD_P] + r)
        y0, y1 = min(y0, F[o, WORLD_P + 1] - r), max(y1, F[o, WORLD_P + 1] + r)
        z0, z1 = min(z0, F[o, WORLD_P + 2] - r), max(z1, F[o, WORLD_P + 2] + r)
    return x0, y0, z0, x1, y1, z1


@kernel(refcounts=False)
def _pairs(F: np.ndarray, I: np.ndarray, w: float) -> tuple[int, float]:
    """Every active pair at the placed configuration (:func:`_pair`): the verdict (to the first HIT) and the radius.

    The radius is at most ``w``, and meaningful for a FREE verdict only.
    """
    nj = int(F[0, H_NJ])
    margin, cushion = F[0, H_MARGIN], F[0, H_CUSHION]
    base = 1 + nj
    state, radius = FREE, w
    for k in range(int(F[0, H_NSELF])):
        if I[k, 2] != 0:
            st, radius = _pair(F, base + I[k, 0], base + I[k, 1], margin, cushion, radius)
            if st == HIT:
                return HIT, 0.0
            state = max(state, st)
    x0, y0, z0, x1, y1, z1 = _moving_box(F, nj, margin + cushion, radius)
    n_pairs = int(F[0, H_NPAIRS])
    for s in range(int(F[0, H_NSTATIC])):
        row = n_pairs + s
        o = base + I[row, 0]
        if F[o, ACTIVE] == 0.0:
            continue
        cx, cy, cz = F[o, WORLD_P], F[o, WORLD_P + 1], F[o, WORLD_P + 2]
        ex, ey, ez = max(x0 - cx, 0.0, cx - x1), max(y0 - cy, 0.0, cy - y1), max(z0 - cz, 0.0, cz - z1)
        # its own axis-aligned box misses (the board's top under a raised arm), or its bounding sphere
        # does: both tests made, one branch taken
        outside = (ex > F[o, AABB]) | (ey > F[o, AABB + 1]) | (ez > F[o, AABB + 2])
        if outside | (ex * ex + ey * ey + ez * ez > F[o, RHO] * F[o, RHO]):
            continue
        for k in range(I[row, 1], I[row, 2]):
            if I[k, 2] != 0:
                st, radius = _pair(F, base + I[k, 0], o, margin, cushion, radius)
                if st == HIT:
                    return HIT, 0.0
                state = max(state, st)
    return state, radius


@kernel(refcounts=False)
def config_state(F: np.ndarray, I: np.ndarray, q: np.ndarray, w: float) -> tuple[int, float]:
    """The verdict at ``q`` (FREE, NEAR or HIT) and, FREE, the radius up to ``w`` it vouches for (module docstring)."""
    if not _in_limits(F, q):
        return HIT, 0.0
    place(F, q)
    return _pairs(F, I, w)


@kernel
def configs_state(F: np.ndarray, I: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """The verdict (S,) int8 of every row of ``Q`` (S, nq) [rad]: FREE, NEAR or HIT."""
    out = np.empty(Q.shape[0], dtype=np.int8)
    for s in range(Q.shape[0]):
        out[s] = config_state(F, I, Q[s], 0.0)[0]
    return out


@kernel(inline="always")
def _set_rates(F: np.ndarray, dq: np.ndarray) -> None:
    """Each moving object's sweep rate [m per unit fraction] along the motion ``dq`` (nq,) [rad]."""
    nj, nq = int(F[0, H_NJ]), int(F[0, H_NQ])
    for g in range(int(F[0, H_NMOVING])):
        o = 1 + nj + g
        s = 0.0
        for j in range(nq):
            s += abs(dq[j]) * F[o, ARMS + j]
        F[o, RATE] = s


@kernel(inline="always")
def _walk_u(k: int, c: float, ps: int) -> float:
    """Where sample ``k`` (1-based) of a walk lies, as a fraction (nodes every ``c`` of it, ``ps`` samples a step)."""
    s, i = (k - 1) // ps, (k - 1) % ps + 1
    fs = min((s + 1) * c, 1.0)
    fp = min(s * c, 1.0)
    return fp + (i / ps) * (fs - fp)


@kernel(inline="always")
def _sample(mode: int, k: int, q0: np.ndarray, q1: np.ndarray, dq: np.ndarray, n: int, c: float, ps: int,
            q: np.ndarray) -> float:  # fmt: skip
    """Sample ``k`` of a straight motion (mode 0: ``q0 + (k / n) dq``) or a walk (mode 1) into ``q``; its fraction.

    A walk (:meth:`rx200_opt.planning.checking.MotionChecker.advance`) has ``n`` nodes at fractions
    ``min(i c, 1)`` of ``q0 -> q1`` (the last exactly ``q1``) and ``ps`` samples per step, the step's
    node last; the samples are formed as there.
    """
    nq = q.shape[0]
    if mode == 0:
        t = k / n
        for j in range(nq):
            q[j] = q0[j] + t * dq[j]
        return t
    s, i = (k - 1) // ps, (k - 1) % ps + 1
    fs = min((s + 1) * c, 1.0)
    if i == ps:
        for j in range(nq):
            q[j] = q1[j] if s == n - 1 else q0[j] + fs * dq[j]
        return fs
    fp = min(s * c, 1.0)
    sub = i / ps
    for j in range(nq):
        a = q0[j] + fp * dq[j] if s > 0 else q0[j]
        b = q1[j] if s == n - 1 else q0[j] + fs * dq[j]
        q[j] = a + sub * (b - a)
    return fp + sub * (fs - fp)


@kernel(inline="always")
def _fraction(mode: int, k: int, n: int, c: float, ps: int) -> float:
    """Where sample ``k`` lies along its motion or walk, as a fraction."""
    return k / n if mode == 0 else _walk_u(k, c, ps)


@kernel(inline="always")
def _index_near(mode: int, u: float, n: int, c: float, ps: int) -> float:
    """About the (real) sample index at fraction ``u``: exact up to rounding (the caller corrects it)."""
    if mode == 0:
        return u * n
    last = (n - 1) * c  # the walk's last node before the end: its steps are uniform up to there
    if u <= last:
        return u * ps / c
    return (n - 1) * ps + (u - last) / max(1.0 - last, 1e-300) * ps


@kernel(inline="always")
def _vouched(mode: int, lo: int, m: int, hi: int, um: float, radius: float, n: int, c: float,
             ps: int) -> tuple[int, int]:  # fmt: skip
    """The samples ``a .. b`` of ``lo .. hi`` (around ``m`` at fraction ``um``) within ``radius`` of it."""
    a = min(max(math.ceil(_index_near(mode, um - radius, n, c, ps)), lo), m)
    while a > lo and um - _fraction(mode, a - 1, n, c, ps) <= radius:
        a -= 1
    while a < m and um - _fraction(mode, a, n, c, ps) > radius:
        a += 1
    b = max(min(math.floor(_index_near(mode, um + radius, n, c, ps)), hi), m)
    while b < hi and _fraction(mode, b + 1, n, c, ps) - um <= radius:
        b += 1
    while b > m and _fraction(mode, b, n, c, ps) - um > radius:
        b -= 1
    return a, b


@kernel(refcounts=False)
def first_blocked(F: np.ndarray, I: np.ndarray, mode: int, lo0: int, hi0: int, q0: np.ndarray, q1: np.ndarray,
                  dq: np.ndarray, n: int, c: float, ps: int, stop_at_any: bool, q: np.ndarray,
                  runs: np.ndarray) -> tuple[int, int, int]:  # fmt: skip
    """The first blocked sample in ``lo0 .. hi0`` (``hi0 + 1``: none), the checks made and its verdict.

    Runs of samples are checked at their middle and vouched for around it (module docstring), left
    runs first; with ``stop_at_any`` the first blocked sample found is returned (some blocked sample,
    not necessarily the first), the runs taken breadth first while ``runs`` (:data:`RUNS`, 2) has
    room for it. A walk (mode 1) is searched for the step that holds its first blocked sample (its
    free nodes are what counts): the first sample of that step is returned. ``dq`` is ``q1 - q0``,
    ``q`` (nq,) scratch.
    """
    _set_rates(F, dq)
    cap = runs.shape[0]
    first, state, checks = hi0 + 1, FREE, 0
    head, count = 0, 1
    runs[0, 0], runs[0, 1] = lo0, hi0
    while count > 0:
        if stop_at_any and count < cap - DEPTH_ROOM:
            slot, head = head, (head + 1) % cap  # the oldest run
        else:
            slot = (head + count - 1) % cap  # the newest
        count -= 1
        lo, hi = runs[slot, 0], min(runs[slot, 1], first - 1)
        if lo > hi:
            continue
        m = (lo + hi) // 2
        um = _sample(mode, m, q0, q1, dq, n, c, ps, q)
        w = 0.0
        if lo < hi:
            w = max(um - _fraction(mode, lo, n, c, ps), _fraction(mode, hi, n, c, ps) - um)
        st, radius = config_state(F, I, q, w)
        checks += 1
        if st != FREE:
            first, state = (m if mode == 0 else ((m - 1) // ps) * ps + 1), st
            if stop_at_any:
                break
            a = b = first
        else:
            a, b = _vouched(mode, lo, m, hi, um, radius, n, c, ps)
            if b < hi:
                slot = (head + count) % cap
                runs[slot, 0], runs[slot, 1] = b + 1, hi
                count += 1
        if a > lo:
            slot = (head + count) % cap
            runs[slot, 0], runs[slot, 1] = lo, a - 1
            count += 1
    return first, checks, state


@kernel
def edge_first_blocked(F: np.ndarray, I: np.ndarray, q0: np.ndarray, q1: np.ndarray, n: int, lo: int,
                       stop_at_any: bool) -> tuple[int, int, int]:  # fmt: skip
    """:func:`first_blocked` over samples ``lo .. n`` of ``q0 + (k / n)(q1 - q0)``."""
    nq = q0.shape[0]
    dq = q1 - q0
    return first_blocked(F, I, 0, lo, n, q0, q1, dq, n, 0.0, 1, stop_at_any, np.empty(nq),
                         np.empty((RUNS, 2), dtype=np.int64))  # fmt: skip


@kernel
def walk_first_blocked(F: np.ndarray, I: np.ndarray, q0: np.ndarray, q1: np.ndarray, n: int, c: float,
                       ps: int) -> tuple[int, int, int]:  # fmt: skip
    """The first sample of the walk's step holding its first blocked sample (:func:`first_blocked`), checks, verdict."""
    nq = q0.shape[0]
    dq = q1 - q0
    return first_blocked(F, I, 1, 1, n * ps, q0, q1, dq, n, c, ps, False, np.empty(nq),
                         np.empty((RUNS, 2), dtype=np.int64))  # fmt: skip


@kernel(refcounts=False)
def config_verdict(F: np.ndarray, I: np.ndarray, q: np.ndarray) -> int:
    """The verdict at one configuration ``q`` (nq,) [rad]: FREE, NEAR or HIT."""
    return config_state(F, I, q, 0.0)[0]


@kernel(refcounts=False)
def rows_until_blocked(F: np.ndarray, I: np.ndarray, Q: np.ndarray, start: int) -> tuple[int, int]:
    """The first row of ``Q`` from ``start`` on that is NEAR or HIT, and its verdict (``Q.shape[0]``, FREE: none)."""
    for s in range(start, Q.shape[0]):
        state = config_state(F, I, Q[s], 0.0)[0]
        if state != FREE:
            return s, state
    return Q.shape[0], FREE


@kernel
def path_first_blocked(F: np.ndarray, I: np.ndarray, W: np.ndarray, counts: np.ndarray, seg: int,
                       k: int) -> tuple[int, int, int, int]:  # fmt: skip
    """The first NEAR or HIT sample of the polyline ``W`` (m, nq) from sample ``k`` of segment ``seg`` on.

    Segment ``i`` has the samples ``1 .. counts[i]`` of ``W[i] + (j / counts[i])(W[i + 1] - W[i])``
    (those of :func:`rx200_opt.planning.checking.interpolate`); sample 0 of segment 0 is ``W[0]``.
    Each segment's samples are certified by intervals (:func:`first_blocked`), in order. Returns
    ``(segment, sample, verdict, checks)``, ``(m - 1, 0, FREE, checks)`` when every sample is free.
    """
    nq = W.shape[1]
    q, dq = np.empty(nq), np.empty(nq)
    runs = np.empty((RUNS, 2), dtype=np.int64)
    checks = 0
    for i in range(seg, W.shape[0] - 1):
        for j in range(nq):
            dq[j] = W[i + 1, j] - W[i, j]
        lo, n = (k if i == seg else 1), counts[i]
        if lo > n:
            continue
        first, c, state = first_blocked(F, I, 0, lo, n, W[i], W[i + 1], dq, n, 0.0, 1, False, q, runs)
        checks += c
        if first <= n:
            return i, first, state, checks
    return W.shape[0] - 1, 0, FREE, checks
