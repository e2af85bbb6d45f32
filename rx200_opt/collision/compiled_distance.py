"""Compiled distances with closest points and joint gradients, for the trajectory optimiser's rows.

:meth:`~rx200_opt.collision.distances.Distances.clearances_at` with groups needs, per group and
pair, the pair's closest row among those the separating-axis bounds leave near, its distance, and
the gradient ``g = n^T (J_b(p_b) - J_a(p_a))`` of the distance in the joints (closest points ``p``,
unit normal ``n`` from ``a`` to ``b``). Here that whole search runs in one compiled call: the
forward kinematics of each row it computes, the distance of each listed pair by Gilbert, Johnson
and Keerthi's algorithm (GJK) on the shapes' support functions (boxes and cylinders: the URDF's
primitives, the blocks and the board), the branch and bound over the rows
(:func:`~rx200_opt.collision.distances.nearest_first`, the same rule) and the gradients from the
joints' world axes (a point ``p`` moved by joint ``i`` gets ``z_i x (p - o_i)`` per unit speed).

GJK keeps a simplex of differences of support points; the closest point of its hull to the origin
is the iterate ``v``, a difference of two points of the shapes (its barycentric weights give them),
so ``|v|`` bounds the distance from above and ``v . w / |v|`` (``w`` the difference's support point
against ``v``) from below. A distance is certified when the two bounds meet within
:data:`TOLERANCE`; a pair that touches or overlaps (the origin within the simplex, or an upper bound
below :data:`CONTACT`), does not converge within :data:`ITERATIONS` or has a shape without a support
function here is listed for coal instead (with an upper bound for the search's rule), so every
distance returned is coal's up to coal's own tolerance or comes from coal.

No library gives this in compiled code callable per row from a numba kernel: coal computes one pair
per call from Python (a few microseconds each, mostly the call).
"""

from __future__ import annotations

import math
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from rx200_opt._jit import kernel
from rx200_opt.chain import revolute_chain

__all__ = ["CONTACT", "ITERATIONS", "TOLERANCE", "RowWorld", "gjk_distance"]

#: Gap [m] between GJK's upper and lower bounds at which a distance is certified.
TOLERANCE = 1e-10
#: Upper bound [m] below which a pair counts as touching: coal computes it (its penetration depth).
CONTACT = 1e-6
#: GJK iterations before a pair is left to coal.
ITERATIONS = 64

_BOX, _CYLINDER, _OTHER = 0, 1, 2
#: The kernel's statuses of a pair: certified, listed for coal.
_CERTIFIED, _COAL = 0, 1


@kernel(inline="always")
def _support(kind: int, R: np.ndarray, p: np.ndarray, e: np.ndarray, ux: float, uy: float, uz: float,
             out: np.ndarray) -> None:  # fmt: skip
    """The point of a box (half sides e) or cylinder (radius e0, half length e1) at (R, p) farthest along u."""
    x, y, z = p[0], p[1], p[2]
    if kind == _BOX:
        for i in range(3):
            s = e[i] if R[0, i] * ux + R[1, i] * uy + R[2, i] * uz >= 0.0 else -e[i]
            x, y, z = x + s * R[0, i], y + s * R[1, i], z + s * R[2, i]
    else:
        ax, ay, az = R[0, 2], R[1, 2], R[2, 2]
        c = ax * ux + ay * uy + az * uz
        h = e[1] if c >= 0.0 else -e[1]
        x, y, z = x + h * ax, y + h * ay, z + h * az
        px, py, pz = ux - c * ax, uy - c * ay, uz - c * az
        c = px * ax + py * ay + pz * az  # again: u almost along the axis leaves rounding along it
        px, py, pz = px - c * ax, py - c * ay, pz - c * az
        n = math.sqrt(px * px + py * py + pz * pz)
        if n > 1e-12:
            r = e[0] / n
            x, y, z = x + r * px, y + r * py, z + r * pz
    out[0], out[1], out[2] = x, y, z


@kernel(inline="always")
def _triangle(W: np.ndarray, ia: int, ib: int, ic: int, keep: np.ndarray, lam: np.ndarray) -> tuple[float, int]:
    """The closest point to the origin of triangle ``W[ia], W[ib], W[ic]`` (ia < ib < ic): norm² and face size.

    By the triangle's Voronoi regions (vertex, edge or face; Ericson, *Real-Time Collision
    Detection*, 5.1.5); the face's vertices go to ``keep``, ascending, their weights to ``lam``.
    """
    ax, ay, az = W[ia, 0], W[ia, 1], W[ia, 2]
    abx, aby, abz = W[ib, 0] - ax, W[ib, 1] - ay, W[ib, 2] - az
    acx, acy, acz = W[ic, 0] - ax, W[ic, 1] - ay, W[ic, 2] - az
    d1 = -(abx * ax + aby * ay + abz * az)
    d2 = -(acx * ax + acy * ay + acz * az)
    if d1 <= 0.0 and d2 <= 0.0:
        return _weights1(W, ia, keep, lam)
    d3 = -(abx * W[ib, 0] + aby * W[ib, 1] + abz * W[ib, 2])
    d4 = -(acx * W[ib, 0] + acy * W[ib, 1] + acz * W[ib, 2])
    if d3 >= 0.0 and d4 <= d3:
        return _weights1(W, ib, keep, lam)
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        return _weights2(W, ia, ib, d1 / (d1 - d3), keep, lam)
    d5 = -(abx * W[ic, 0] + aby * W[ic, 1] + abz * W[ic, 2])
    d6 = -(acx * W[ic, 0] + acy * W[ic, 1] + acz * W[ic, 2])
    if d6 >= 0.0 and d5 <= d6:
        return _weights1(W, ic, keep, lam)
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        return _weights2(W, ia, ic, d2 / (d2 - d6), keep, lam)
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        return _weights2(W, ib, ic, (d4 - d3) / ((d4 - d3) + (d5 - d6)), keep, lam)
    den = va + vb + vc
    if den <= 0.0:
        return -1.0, 0
    v, w = vb / den, vc / den
    keep[0], keep[1], keep[2] = ia, ib, ic
    lam[0], lam[1], lam[2] = 1.0 - v - w, v, w
    x, y, z = ax + v * abx + w * acx, ay + v * aby + w * acy, az + v * abz + w * acz
    return x * x + y * y + z * z, 3


@kernel(inline="always")
def _weights1(W: np.ndarray, i: int, keep: np.ndarray, lam: np.ndarray) -> tuple[float, int]:
    """Vertex ``W[i]`` as the closest point: its norm² and one vertex."""
    keep[0], lam[0] = i, 1.0
    return W[i, 0] * W[i, 0] + W[i, 1] * W[i, 1] + W[i, 2] * W[i, 2], 1


@kernel(inline="always")
def _weights2(W: np.ndarray, i: int, j: int, t: float, keep: np.ndarray, lam: np.ndarray) -> tuple[float, int]:
    """The point ``(1 - t) W[i] + t W[j]`` (i < j) as the closest point: its norm² and two vertices."""
    keep[0], keep[1], lam[0], lam[1] = i, j, 1.0 - t, t
    x = W[i, 0] + t * (W[j, 0] - W[i, 0])
    y = W[i, 1] + t * (W[j, 1] - W[i, 1])
    z = W[i, 2] + t * (W[j, 2] - W[i, 2])
    return x * x + y * y + z * z, 2


@kernel(inline="always")
def _outside(W: np.ndarray, a: int, b: int, c: int, d: int) -> bool:
    """Whether the origin and ``W[d]`` lie strictly on opposite sides of the plane of ``W[a], W[b], W[c]``."""
    abx, aby, abz = W[b, 0] - W[a, 0], W[b, 1] - W[a, 1], W[b, 2] - W[a, 2]
    acx, acy, acz = W[c, 0] - W[a, 0], W[c, 1] - W[a, 1], W[c, 2] - W[a, 2]
    nx, ny, nz = aby * acz - abz * acy, abz * acx - abx * acz, abx * acy - aby * acx
    so = -(nx * W[a, 0] + ny * W[a, 1] + nz * W[a, 2])
    sd = nx * (W[d, 0] - W[a, 0]) + ny * (W[d, 1] - W[a, 1]) + nz * (W[d, 2] - W[a, 2])
    return so * sd < 0.0


@kernel(inline="always")
def _closest(W: np.ndarray, n: int, keep: np.ndarray, lam: np.ndarray, k2: np.ndarray,
             l2: np.ndarray) -> tuple[float, int]:  # fmt: skip
    """The hull of the simplex ``W[:n]``'s closest point to the origin: its squared norm and face.

    The face's vertices go to ``keep[:m]`` (ascending), their weights to ``lam[:m]``; returns
    ``(norm², m)``: m = 4 when the origin is inside the tetrahedron, 0 when none was found
    (degenerate). ``k2``, ``l2`` (4,) are scratch.
    """
    if n == 1:
        return _weights1(W, 0, keep, lam)
    if n == 2:
        ex, ey, ez = W[1, 0] - W[0, 0], W[1, 1] - W[0, 1], W[1, 2] - W[0, 2]
        ee = ex * ex + ey * ey + ez * ez
        t = -(W[0, 0] * ex + W[0, 1] * ey + W[0, 2] * ez) / ee if ee > 1e-300 else 0.0
        if t <= 0.0:
            return _weights1(W, 0, keep, lam)
        if t >= 1.0:
            return _weights1(W, 1, keep, lam)
        return _weights2(W, 0, 1, t, keep, lam)
    if n == 3:
        return _triangle(W, 0, 1, 2, keep, lam)
    best, bm = math.inf, -1
    for f in range(4):  # face f leaves out vertex f
        a, b, c = (1, 2, 3) if f == 0 else ((0, 2, 3) if f == 1 else ((0, 1, 3) if f == 2 else (0, 1, 2)))
        if not _outside(W, a, b, c, f):
            continue
        d2, m = _triangle(W, a, b, c, k2, l2)
        if m > 0 and d2 < best:
            best, bm = d2, m
            for i in range(m):
                keep[i], lam[i] = k2[i], l2[i]
    if bm < 0:
        return 0.0, 4
    return best, bm


def gjk_distance(ka: int, Ra: np.ndarray, pa: np.ndarray, ea: np.ndarray, kb: int, Rb: np.ndarray,
                 pb: np.ndarray, eb: np.ndarray) -> tuple[int, np.ndarray]:  # fmt: skip
    """Distance [m] of two convex shapes and their closest points: ``(status, (d, p_a (3), p_b (3)))``.

    The shapes: kind (0 a box of half sides e, 1 a cylinder of radius e0 and half length e1 along
    its z axis), world rotation R and centre p. The status is 0 when the distance is certified
    (GJK's bounds within :data:`TOLERANCE`), 1 when coal must decide (touching or overlapping, not
    converged): the distance is then an upper bound (0 where the shapes may overlap; inf unknown).
    """
    out = np.empty(7)
    f = np.ascontiguousarray
    status = _gjk_call(int(ka), f(Ra, dtype=float), f(pa, dtype=float), f(ea, dtype=float), int(kb),
                       f(Rb, dtype=float), f(pb, dtype=float), f(eb, dtype=float), out)  # fmt: skip
    return int(status), out


@kernel
def _gjk_call(ka: int, Ra: np.ndarray, pa: np.ndarray, ea: np.ndarray, kb: int, Rb: np.ndarray,
              pb: np.ndarray, eb: np.ndarray, out: np.ndarray) -> int:  # fmt: skip
    """:func:`_gjk` with its own scratch (:func:`gjk_distance`'s compiled part)."""
    guess = np.array((pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]))
    return _gjk(ka, Ra, pa, ea, kb, Rb, pb, eb, guess, out, _scratch())


@kernel
def _scratch() -> tuple:
    """The GJK's work arrays: simplex points of each shape and their differences, weights, indices."""
    return (np.empty((4, 3)), np.empty((4, 3)), np.empty((4, 3)), np.empty(4, dtype=np.int64), np.empty(4),
            np.empty(3), np.empty(3), np.empty(4, dtype=np.int64), np.empty(4))  # fmt: skip


@kernel(inline="always")
def _gjk(ka: int, Ra: np.ndarray, pa: np.ndarray, ea: np.ndarray, kb: int, Rb: np.ndarray, pb: np.ndarray,
         eb: np.ndarray, guess: np.ndarray, out: np.ndarray, scratch: tuple) -> int:  # fmt: skip
    """:func:`gjk_distance` into ``out`` (7,), with :func:`_scratch`'s arrays.

    The first support points are taken along ``guess`` (3,), a direction of ``a - b``: the pair's
    last closest points' difference at a nearby configuration takes GJK there in an iteration or two.
    """
    SA, SB, W, keep, lam, sa, sb, k2, l2 = scratch
    vx, vy, vz = guess[0], guess[1], guess[2]
    n, upper, lower, status = 0, math.inf, 0.0, -1
    for _ in range(ITERATIONS):
        vn = math.sqrt(vx * vx + vy * vy + vz * vz)
        if vn < CONTACT:
            out[0] = 0.0
            return _COAL
        _support(ka, Ra, pa, ea, -vx / vn, -vy / vn, -vz / vn, sa)
        _support(kb, Rb, pb, eb, vx / vn, vy / vn, vz / vn, sb)
        if n > 0:
            upper = vn
            lower = (vx * (sa[0] - sb[0]) + vy * (sa[1] - sb[1]) + vz * (sa[2] - sb[2])) / vn
            if upper - lower <= TOLERANCE:
                status = _CERTIFIED
                break
        for c in range(3):
            SA[n, c], SB[n, c], W[n, c] = sa[c], sb[c], sa[c] - sb[c]
        n += 1
        d2, m = _closest(W, n, keep, lam, k2, l2)
        if m == 0 or m == 4 or d2 >= upper * upper:  # overlap, or no progress (rounding): coal decides
            out[0] = 0.0 if m == 4 else upper
            return _COAL
        for i in range(m):  # keep[i] >= i: the kept vertices move down in order
            for c in range(3):
                SA[i, c], SB[i, c], W[i, c] = SA[keep[i], c], SB[keep[i], c], W[keep[i], c]
        n = m
        vx, vy, vz = 0.0, 0.0, 0.0
        for i in range(m):
            vx, vy, vz = vx + lam[i] * W[i, 0], vy + lam[i] * W[i, 1], vz + lam[i] * W[i, 2]
    if status != _CERTIFIED:
        out[0] = upper
        return _COAL
    for c in range(3):
        out[1 + c] = 0.0
        out[4 + c] = 0.0
        for i in range(n):
            out[1 + c] += lam[i] * SA[i, c]
            out[4 + c] += lam[i] * SB[i, c]
    dx, dy, dz = out[4] - out[1], out[5] - out[2], out[6] - out[3]
    out[0] = math.sqrt(dx * dx + dy * dy + dz * dz)
    if out[0] < CONTACT:
        out[0] = 0.0
        return _COAL
    return _CERTIFIED


@kernel(inline="always")
def _place(q: np.ndarray, parent: np.ndarray, K: np.ndarray, jp: np.ndarray, oR: np.ndarray, op: np.ndarray,
           M: np.ndarray) -> None:  # fmt: skip
    """The joints' world rotations ``oR`` and origins ``op`` at ``q`` (row 0, the universe, as set); M scratch."""
    for j in range(1, parent.shape[0]):
        sn, t = math.sin(q[j - 1]), 1.0 - math.cos(q[j - 1])
        par = parent[j]
        for a in range(3):
            for b in range(3):
                M[a, b] = K[j, 0, a, b] + sn * K[j, 1, a, b] + t * K[j, 2, a, b]
        for a in range(3):
            op[j, a] = op[par, a] + oR[par, a, 0] * jp[j, 0] + oR[par, a, 1] * jp[j, 1] + oR[par, a, 2] * jp[j, 2]
            for b in range(3):
                oR[j, a, b] = oR[par, a, 0] * M[0, b] + oR[par, a, 1] * M[1, b] + oR[par, a, 2] * M[2, b]


@kernel(inline="always")
def _object(g: int, gjoint: np.ndarray, gR: np.ndarray, gp: np.ndarray, oR: np.ndarray, op: np.ndarray,
            R: np.ndarray, p: np.ndarray) -> None:  # fmt: skip
    """Object ``g``'s world rotation and position at the joints' frames ``oR``, ``op``."""
    j = gjoint[g]
    for a in range(3):
        p[a] = op[j, a] + oR[j, a, 0] * gp[g, 0] + oR[j, a, 1] * gp[g, 1] + oR[j, a, 2] * gp[g, 2]
        for b in range(3):
            R[a, b] = oR[j, a, 0] * gR[g, 0, b] + oR[j, a, 1] * gR[g, 1, b] + oR[j, a, 2] * gR[g, 2, b]


@kernel(inline="always")
def _gradient(joint: int, x: np.ndarray, n: np.ndarray, sign: float, parent: np.ndarray, axis: np.ndarray,
              oR: np.ndarray, op: np.ndarray, g: np.ndarray) -> None:  # fmt: skip
    """Add ``sign n . (z_i x (x - o_i))`` to ``g[i - 1]`` for every joint ``i`` moving the point x (on ``joint``)."""
    j = joint
    while j > 0:
        z0 = oR[j, 0, 0] * axis[j, 0] + oR[j, 0, 1] * axis[j, 1] + oR[j, 0, 2] * axis[j, 2]
        z1 = oR[j, 1, 0] * axis[j, 0] + oR[j, 1, 1] * axis[j, 1] + oR[j, 1, 2] * axis[j, 2]
        z2 = oR[j, 2, 0] * axis[j, 0] + oR[j, 2, 1] * axis[j, 1] + oR[j, 2, 2] * axis[j, 2]
        r0, r1, r2 = x[0] - op[j, 0], x[1] - op[j, 1], x[2] - op[j, 2]
        g[j - 1] += sign * (n[0] * (z1 * r2 - z2 * r1) + n[1] * (z2 * r0 - z0 * r2) + n[2] * (z0 * r1 - z1 * r0))
        j = parent[j]


@kernel(inline="always")
def _row_starts(rows: np.ndarray, S: int) -> np.ndarray:
    """Where each row's entries start in ``rows`` (sorted): ``start[s] .. start[s + 1]`` (S + 1,)."""
    start = np.zeros(S + 1, dtype=np.int64)
    for r in rows:
        start[r + 1] += 1
    for s in range(S):
        start[s + 1] += start[s]
    return start


@kernel(inline="always")
def _pair_at(k: int, world: tuple, oR: np.ndarray, op: np.ndarray, Ra: np.ndarray, pa_: np.ndarray,
             Rb: np.ndarray, pb_: np.ndarray, last: np.ndarray, out: np.ndarray, scratch: tuple) -> int:  # fmt: skip
    """Pair ``k``'s distance and closest points at the joints' frames (:func:`gjk_distance`'s status).

    ``last[k]`` (P, 3) is the pair's last certified ``p_a - p_b`` (zeros before), GJK's start; updated.
    """
    gjoint, gR, gp, kind, ext, pa, pb = world
    a, b = pa[k], pb[k]
    if kind[a] == _OTHER or kind[b] == _OTHER:
        out[0] = math.inf  # no bound known here
        return _COAL
    _object(a, gjoint, gR, gp, oR, op, Ra, pa_)
    _object(b, gjoint, gR, gp, oR, op, Rb, pb_)
    guess = last[k]
    if guess[0] == 0.0 and guess[1] == 0.0 and guess[2] == 0.0:
        for c in range(3):
            guess[c] = pa_[c] - pb_[c]
    status = _gjk(kind[a], Ra, pa_, ext[a], kind[b], Rb, pb_, ext[b], guess, out, scratch)
    if status == _CERTIFIED:
        for c in range(3):
            guess[c] = out[1 + c] - out[4 + c]
    return status


@kernel
def _closest_rows(Q: np.ndarray, chain: tuple, world: tuple, rows: np.ndarray, pairs: np.ndarray,
                  bounds: np.ndarray, keys: np.ndarray, nkeys: int, within: float,
                  cushion: float) -> tuple:  # fmt: skip
    """Per key its closest certified row (-1: none), distance and gradient; the (row, pair) entries for coal.

    The arrays of :func:`_search`, made here: it runs without reference counting.
    """
    parent = chain[0]
    S, nq = Q.shape[0], Q.shape[1]
    frames = (np.zeros((parent.shape[0], 3, 3)), np.zeros((parent.shape[0], 3)), np.empty((3, 3)))
    for i in range(3):
        frames[0][0, i, i] = 1.0
    work = (np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty(3), np.empty(7), np.empty(3))
    best = (np.full(nkeys, -1), np.full(nkeys, math.inf), np.zeros((nkeys, nq)), np.full(nkeys, math.inf))
    coal_e = np.empty(rows.shape[0], dtype=np.int64)
    entries = (rows, pairs, bounds, keys, np.argsort(bounds, kind="mergesort"), _row_starts(rows, S))
    nc = _search(Q, chain, world, entries, within, cushion, frames, work, best, np.zeros(S, dtype=np.bool_),
                 coal_e, _scratch(), np.zeros((world[5].shape[0], 3)))  # fmt: skip
    return best[0], best[1], best[2], coal_e[:nc].copy()


@kernel(refcounts=False)
def _search(Q: np.ndarray, chain: tuple, world: tuple, entries: tuple, within: float, cushion: float,
            frames: tuple, work: tuple, best: tuple, done: np.ndarray, coal_e: np.ndarray, scratch: tuple,
            last: np.ndarray) -> int:  # fmt: skip
    """The branch and bound of :func:`_closest_rows` into its arrays; how many entries went to coal."""
    parent, K, jp, axis = chain
    gjoint, pa, pb = world[0], world[5], world[6]
    rows, pairs, bounds, keys, order, start = entries
    oR, op, M = frames
    Ra, Rb, xa, xb, out, n = work
    krow, kd, kgrad, skip = best
    nc = 0
    for c in order:
        s = rows[c]
        if done[s] or bounds[c] - cushion > skip[keys[c]]:
            continue
        done[s] = True
        _place(Q[s], parent, K, jp, oR, op, M)
        for e in range(start[s], start[s + 1]):
            k, key = pairs[e], keys[e]
            if bounds[e] - cushion > skip[key]:
                continue  # farther than its key's closest row so far: it cannot be the closest
            status = _pair_at(k, world, oR, op, Ra, xa, Rb, xb, last, out, scratch)
            d = out[0]
            if d < within:
                skip[key] = min(skip[key], d)
            if status != _CERTIFIED:
                coal_e[nc] = e
                nc += 1
                continue
            if d >= within or d > kd[key] or (d == kd[key] and krow[key] < s):
                continue
            krow[key], kd[key] = s, d
            for i in range(3):
                n[i] = (out[4 + i] - out[1 + i]) / d
            g = kgrad[key]
            g[:] = 0.0
            _gradient(gjoint[pb[k]], out[4:7], n, 1.0, parent, axis, oR, op, g)
            _gradient(gjoint[pa[k]], out[1:4], n, -1.0, parent, axis, oR, op, g)
    return nc


class RowWorld:
    """A geometry model's shapes, placements and pairs as the compiled search reads them.

    Args:
        model: Pinocchio's model of the arm.
        geometry: The geometry model, its objects' shapes and placements as they are now.
        pairs: Every pair's geometry indices (P, 2), the model's pair order (normal from the first to
            the second).

    Attributes:
        supported: False when the arm has a joint other than a one-degree-of-freedom revolute one
            (then the search must not be used).
    """

    def __init__(self, model: pin.Model, geometry: pin.GeometryModel, pairs: np.ndarray) -> None:
        chain = revolute_chain(model)
        self.supported = chain.supported
        self._chain = (chain.parent, chain.K, chain.placement, chain.axis)
        objects = geometry.geometryObjects
        G = len(objects)
        kind, ext = np.full(G, _OTHER, dtype=np.int64), np.zeros((G, 3))
        for g, o in enumerate(objects):
            shape: Any = o.geometry
            if isinstance(shape, coal.Box):
                kind[g], ext[g] = _BOX, np.asarray(shape.halfSide, dtype=np.float64)
            elif isinstance(shape, coal.Cylinder):
                kind[g], ext[g] = _CYLINDER, (float(shape.radius), float(shape.halfLength), 0.0)
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        self._world = (
            np.array([o.parentJoint for o in objects], dtype=np.int64),
            np.array([o.placement.rotation for o in objects], dtype=np.float64).reshape(G, 3, 3),
            np.array([o.placement.translation for o in objects], dtype=np.float64).reshape(G, 3),
            kind, ext, np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1]),
        )  # fmt: skip

    def closest_rows(self, Q: np.ndarray, rows: np.ndarray, pairs: np.ndarray, bounds: np.ndarray,
                     keys: np.ndarray, within: float, cushion: float) -> tuple[np.ndarray, ...]:  # fmt: skip
        """Per key (a group and pair) the closest row of its listed entries, by branch and bound.

        Args:
            Q: Configurations (S, nq) [rad].
            rows: Each listed entry's row of ``Q`` (k,), ascending.
            pairs: Each entry's pair (k,), an index into the pairs.
            bounds: Each entry's lower bound on its distance (k,) [m].
            keys: Each entry's key (k,) integers: entries of one key compete for one closest row.
            within: Only distances below this [m] are kept.
            cushion: An entry is skipped when its bound exceeds its key's closest distance so far
                by more than this [m] (coal's tolerance far below it).

        Returns:
            ``(row, pair, d, G, coal)``: the certified closest rows by key (k',) with their pairs,
            distances [m] and gradients (k', nq) [m/rad]; and the entries (indices into ``rows``)
            that coal must compute (touching, overlapping or unconverged pairs), whose keys may
            have a closer row among them.
        """
        ukeys, dense = np.unique(keys, return_inverse=True)
        Q = np.ascontiguousarray(Q, dtype=np.float64)
        krow, kd, kgrad, coal_e = _closest_rows(
            Q, self._chain, self._world, np.ascontiguousarray(rows, dtype=np.int64),
            np.ascontiguousarray(pairs, dtype=np.int64), np.ascontiguousarray(bounds, dtype=np.float64),
            dense.astype(np.int64), len(ukeys), float(within), float(cushion),
        )  # fmt: skip
        got = np.flatnonzero(krow >= 0)
        pair_of_key = np.empty(len(ukeys), dtype=np.intp)
        pair_of_key[dense] = pairs
        return krow[got], pair_of_key[got], kd[got], kgrad[got], coal_e
