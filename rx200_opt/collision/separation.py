"""Separating-axis lower bounds on the checked pairs' distances, for many configurations in one call.

:class:`~rx200_opt.collision.CollisionChecker` asks coal, through Pinocchio, one configuration at a
time: four calls into C++, whose cost is mostly the calls themselves
(``benchmarks/results/collision.md`` times both paths). Batches (the optimiser's collision samples,
trajectory validation) screen their configurations here first, in one compiled call: the arm's
forward kinematics, then for every active pair of convex shapes (boxes and cylinders) a lower bound
on their distance. Only a configuration where some pair's bound does not clear the margin goes on to
coal, which keeps the last word; a configuration cleared here is one coal would clear too.

The bound: for any unit direction ``u`` the two shapes' extents along ``u`` are intervals, and the
gap between the intervals, ``|u . (c_b - c_a)| - r_a(u) - r_b(u)`` (centres ``c``, support radii
``r``: ``sum_i e_i |R_i . u|`` for a box of half sides ``e``, ``l |a . u| + rho sqrt(1 - (a . u)^2)``
for a cylinder of axis ``a``, half length ``l`` and radius ``rho``), is at most their distance, since
``|u . (x - y)| <= |x - y|``. The directions tried are the centres' difference (after a bounding
sphere test) and each shape's face normals (a box) or axis (a cylinder): exact for the board (a
large box, its normal), close for well separated pairs, and conservative everywhere. A cushion of
:data:`CUSHION` beyond the margin leaves coal's own tolerances out of the verdict.

No library does this: coal and Pinocchio check one configuration per call (Pinocchio's parallel
pool updates every static object's tree per configuration, slower here), and the screen needs only
these two shapes' support functions. It is compiled with numba (:mod:`rx200_opt._jit`).
"""

from __future__ import annotations

import math
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from rx200_opt._jit import kernel as _jit
from rx200_opt.chain import revolute_chain
from rx200_opt.errors import InputError

__all__ = ["CUSHION", "PairBounds"]

#: Clearance beyond the margin [m] a pair's bound must show to clear it without coal (coal's
#: distance tolerances are far below it).
CUSHION = 1e-5

#: Consecutive configurations of a batch screened together against the objects on the universe.
CHUNK = 16

_BOX, _CYLINDER, _OTHER = 0, 1, 2


@_jit(inline="always")
def _radius(kind: int, R: np.ndarray, e: np.ndarray, ux: float, uy: float, uz: float) -> float:
    """Half the extent along the unit direction u of a box (half sides e) or a cylinder (radius e0, half length e1)."""
    if kind == _BOX:
        return (
            e[0] * abs(R[0, 0] * ux + R[1, 0] * uy + R[2, 0] * uz)
            + e[1] * abs(R[0, 1] * ux + R[1, 1] * uy + R[2, 1] * uz)
            + e[2] * abs(R[0, 2] * ux + R[1, 2] * uy + R[2, 2] * uz)
        )
    c = R[0, 2] * ux + R[1, 2] * uy + R[2, 2] * uz
    return e[1] * abs(c) + e[0] * math.sqrt(max(0.0, 1.0 - c * c))


@_jit(inline="always")
def _gap(ka: int, Ra: np.ndarray, ea: np.ndarray, kb: int, Rb: np.ndarray, eb: np.ndarray,
         d: np.ndarray, ux: float, uy: float, uz: float) -> float:  # fmt: skip
    """The gap between the two objects' extents along the unit direction u (centres d apart)."""
    return abs(ux * d[0] + uy * d[1] + uz * d[2]) - _radius(ka, Ra, ea, ux, uy, uz) - _radius(kb, Rb, eb, ux, uy, uz)


@_jit(inline="always")
def _beyond_face(R: np.ndarray, e: np.ndarray, d: np.ndarray) -> tuple[float, int]:
    """How far, and beyond which face normal, the point d (from the box's centre) lies outside a box (half sides e)."""
    best, bi = -1e300, 0
    for i in range(3):
        v = abs(R[0, i] * d[0] + R[1, i] * d[1] + R[2, i] * d[2]) - e[i]
        if v > best:
            best, bi = v, i
    return best, bi


@_jit(inline="always")
def _clears(ka: int, Ra: np.ndarray, ea: np.ndarray, rho_a: float, kb: int, Rb: np.ndarray, eb: np.ndarray,
            rho_b: float, d: np.ndarray, threshold: float) -> bool:  # fmt: skip
    """Whether some tried direction separates the two objects (centres d apart) by more than ``threshold``.

    First the face normal of each box that the other's centre lies farthest beyond (the separating
    face when there is one: the board's top, a block's side), then every face normal or axis, then
    the centres' difference.
    """
    if kb == _BOX:
        out, i = _beyond_face(Rb, eb, d)
        if out - rho_a > threshold:  # a's bounding sphere beyond b's face
            return True
        if _gap(ka, Ra, ea, kb, Rb, eb, d, Rb[0, i], Rb[1, i], Rb[2, i]) > threshold:
            return True
    if ka == _BOX:
        out, i = _beyond_face(Ra, ea, d)
        if out - rho_b > threshold:
            return True
        if _gap(ka, Ra, ea, kb, Rb, eb, d, Ra[0, i], Ra[1, i], Ra[2, i]) > threshold:
            return True
    for i in range(0 if ka == _BOX else 2, 3):  # a box's three face normals, a cylinder's axis
        if _gap(ka, Ra, ea, kb, Rb, eb, d, Ra[0, i], Ra[1, i], Ra[2, i]) > threshold:
            return True
    for i in range(0 if kb == _BOX else 2, 3):
        if _gap(ka, Ra, ea, kb, Rb, eb, d, Rb[0, i], Rb[1, i], Rb[2, i]) > threshold:
            return True
    n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    return n > 1e-12 and _gap(ka, Ra, ea, kb, Rb, eb, d, d[0] / n, d[1] / n, d[2] / n) > threshold


@_jit(inline="always")
def _lower_bound(ka: int, Ra: np.ndarray, ea: np.ndarray, rho_a: float, kb: int, Rb: np.ndarray, eb: np.ndarray,
                 rho_b: float, d: np.ndarray) -> float:  # fmt: skip
    """The largest gap [m] over every tried direction (and the bounding spheres'): at most the objects' distance."""
    n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    best = n - rho_a - rho_b
    for i in range(0 if ka == _BOX else 2, 3):
        best = max(best, _gap(ka, Ra, ea, kb, Rb, eb, d, Ra[0, i], Ra[1, i], Ra[2, i]))
    for i in range(0 if kb == _BOX else 2, 3):
        best = max(best, _gap(ka, Ra, ea, kb, Rb, eb, d, Rb[0, i], Rb[1, i], Rb[2, i]))
    if n > 1e-12:
        best = max(best, _gap(ka, Ra, ea, kb, Rb, eb, d, d[0] / n, d[1] / n, d[2] / n))
    return best


@_jit(inline="always")
def _place_chunk(Q: np.ndarray, c0: int, c1: int, parent: np.ndarray, K: np.ndarray, jp: np.ndarray,
                 gjoint: np.ndarray, gR: np.ndarray, gp: np.ndarray, oR: np.ndarray, op: np.ndarray, M: np.ndarray,
                 WR: np.ndarray, WP: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:  # fmt: skip
    """The moving objects' placements (WR, WP rows 0..) at samples c0..c1 of Q, and their centres' box (lo, hi)."""
    nj, G = parent.shape[0], gjoint.shape[0]
    for s in range(c0, c1):
        r = s - c0
        for j in range(1, nj):
            # oM_j = oM_parent * placement_j * Rot(axis_j, q_j), with placement_j's rotation times
            # Rodrigues' formula precomputed: R_j Rot = K0 + sin q K1 + (1 - cos q) K2
            q = Q[s, j - 1]
            sn, t = math.sin(q), 1.0 - math.cos(q)
            par = parent[j]
            for a in range(3):
                for b in range(3):
                    M[a, b] = K[j, 0, a, b] + sn * K[j, 1, a, b] + t * K[j, 2, a, b]
            for a in range(3):
                op[j, a] = op[par, a] + oR[par, a, 0] * jp[j, 0] + oR[par, a, 1] * jp[j, 1] + oR[par, a, 2] * jp[j, 2]
                for b in range(3):
                    oR[j, a, b] = oR[par, a, 0] * M[0, b] + oR[par, a, 1] * M[1, b] + oR[par, a, 2] * M[2, b]
        for g in range(G):
            jg = gjoint[g]
            if jg == 0:
                continue
            for a in range(3):
                for b in range(3):
                    WR[r, g, a, b] = (
                        oR[jg, a, 0] * gR[g, 0, b] + oR[jg, a, 1] * gR[g, 1, b] + oR[jg, a, 2] * gR[g, 2, b]
                    )
                WP[r, g, a] = op[jg, a] + oR[jg, a, 0] * gp[g, 0] + oR[jg, a, 1] * gp[g, 1] + oR[jg, a, 2] * gp[g, 2]
    for g in range(G):
        if gjoint[g] != 0:
            for a in range(3):
                lo[g, a], hi[g, a] = WP[0, g, a], WP[0, g, a]
                for r in range(1, c1 - c0):
                    v = WP[r, g, a]
                    lo[g, a] = min(lo[g, a], v)
                    hi[g, a] = max(hi[g, a], v)


@_jit(inline="always")
def _live_pairs(gjoint: np.ndarray, gp: np.ndarray, rho: np.ndarray, pa: np.ndarray, pb: np.ndarray,
                lo: np.ndarray, hi: np.ndarray, threshold: float, live: np.ndarray) -> int:  # fmt: skip
    """The pairs not cleared for the whole chunk (into ``live``), how many.

    A pair with an object on the universe whose other object's centres over the chunk (their
    bounding box) stay beyond both bounding spheres is clear at every sample of the chunk.
    """
    m = 0
    for k in range(pa.shape[0]):
        a, b = pa[k], pb[k]
        if gjoint[b] == 0 and gjoint[a] != 0:
            dd = 0.0
            for i in range(3):
                v = max(lo[a, i] - gp[b, i], 0.0, gp[b, i] - hi[a, i])
                dd += v * v
            reach = rho[a] + rho[b] + threshold
            if dd > reach * reach:
                continue
        live[m] = k
        m += 1
    return m


@_jit(inline="always")
def _frames(nj: int, G: int, chunk: int, gjoint: np.ndarray, gR: np.ndarray,
            gp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The kernels' frames: the joints' (oR, op; the universe's set) and the objects' at a chunk's samples.

    WR, WP: every object's placement per chunk row; the objects on the universe once, in row 0.
    """
    oR = np.zeros((nj, 3, 3))
    for i in range(3):
        oR[0, i, i] = 1.0
    WR = np.empty((chunk, G, 3, 3))
    WP = np.empty((chunk, G, 3))
    for g in range(G):
        if gjoint[g] == 0:
            WR[0, g] = gR[g]
            WP[0, g] = gp[g]
    return oR, np.zeros((nj, 3)), WR, WP


@_jit
def _certainly_free(Q: np.ndarray, parent: np.ndarray, K: np.ndarray, jp: np.ndarray,
                    gjoint: np.ndarray, gR: np.ndarray, gp: np.ndarray, kind: np.ndarray, ext: np.ndarray,
                    rho: np.ndarray, pa: np.ndarray, pb: np.ndarray, threshold: float,
                    chunk: int) -> np.ndarray:  # fmt: skip
    """Which samples (S,) every pair clears by more than ``threshold``."""
    S, nj, G, P = Q.shape[0], parent.shape[0], gjoint.shape[0], pa.shape[0]
    out = np.zeros(S, dtype=np.bool_)
    oR, op, WR, WP = _frames(nj, G, chunk, gjoint, gR, gp)
    M = np.zeros((3, 3))
    lo = np.empty((G, 3))
    hi = np.empty((G, 3))
    live = np.empty(P, dtype=np.int64)
    d = np.empty(3)
    for c0 in range(0, S, chunk):
        c1 = min(S, c0 + chunk)
        _place_chunk(Q, c0, c1, parent, K, jp, gjoint, gR, gp, oR, op, M, WR, WP, lo, hi)
        m = _live_pairs(gjoint, gp, rho, pa, pb, lo, hi, threshold, live)
        for s in range(c0, c1):
            r = s - c0
            free = True
            for i in range(m):
                k = live[i]
                a, b = pa[k], pb[k]
                ra = r if gjoint[a] != 0 else 0
                rb = r if gjoint[b] != 0 else 0
                for i3 in range(3):
                    d[i3] = WP[rb, b, i3] - WP[ra, a, i3]
                reach = rho[a] + rho[b] + threshold
                if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > reach * reach:
                    continue
                if (
                    kind[a] == _OTHER
                    or kind[b] == _OTHER
                    or not _clears(kind[a], WR[ra, a], ext[a], rho[a], kind[b], WR[rb, b], ext[b], rho[b], d, threshold)
                ):
                    free = False
                    break
            out[s] = free
    return out


@_jit
def _uncleared(Q: np.ndarray, parent: np.ndarray, K: np.ndarray, jp: np.ndarray,
               gjoint: np.ndarray, gR: np.ndarray, gp: np.ndarray, kind: np.ndarray, ext: np.ndarray,
               rho: np.ndarray, pa: np.ndarray, pb: np.ndarray, threshold: float,
               chunk: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Per sample, the pairs whose bound does not clear ``threshold``: ``(count (S,), pairs, bounds)``.

    The arrays of :func:`_uncleared_into`, which runs without reference counting (its slices of
    the placements then cost nothing); made again, twice as long, when the listed pairs overflow.
    """
    S, nj, G, P = Q.shape[0], parent.shape[0], gjoint.shape[0], pa.shape[0]
    oR, op, WR, WP = _frames(nj, G, chunk, gjoint, gR, gp)
    work = (np.zeros((3, 3)), np.empty((G, 3)), np.empty((G, 3)), np.empty(P, dtype=np.int64), np.empty(3))
    size = max(16, 4 * S)
    while True:
        count = np.zeros(S, dtype=np.int64)
        found = np.empty(size, dtype=np.int64)
        bounds = np.empty(size)
        nf = _uncleared_into(Q, parent, K, jp, gjoint, gR, gp, kind, ext, rho, pa, pb, threshold, chunk,
                             (oR, op, WR, WP), work, count, found, bounds)  # fmt: skip
        if nf >= 0:
            return count, found[:nf].copy(), bounds[:nf].copy()
        size *= 2


@_jit(refcounts=False)
def _uncleared_into(Q: np.ndarray, parent: np.ndarray, K: np.ndarray, jp: np.ndarray,
                    gjoint: np.ndarray, gR: np.ndarray, gp: np.ndarray, kind: np.ndarray, ext: np.ndarray,
                    rho: np.ndarray, pa: np.ndarray, pb: np.ndarray, threshold: float, chunk: int,
                    frames: tuple, work: tuple, count: np.ndarray, found: np.ndarray,
                    bounds: np.ndarray) -> int:  # fmt: skip
    """:func:`_uncleared`'s listing into its arrays: how many pairs were listed (-1: ``found`` is too short).

    The same placements and tests as :func:`_certainly_free`, every pair of every sample listed
    with its best bound [m] (:func:`_lower_bound`; -inf for a shape without one). The pair test is
    written out in both kernels: as a helper of its own, numba's inlining made the screen twice as
    slow.
    """
    S = Q.shape[0]
    oR, op, WR, WP = frames
    M, lo, hi, live, d = work
    nf = 0
    for c0 in range(0, S, chunk):
        c1 = min(S, c0 + chunk)
        _place_chunk(Q, c0, c1, parent, K, jp, gjoint, gR, gp, oR, op, M, WR, WP, lo, hi)
        m = _live_pairs(gjoint, gp, rho, pa, pb, lo, hi, threshold, live)
        for s in range(c0, c1):
            r = s - c0
            for i in range(m):
                k = live[i]
                a, b = pa[k], pb[k]
                ra = r if gjoint[a] != 0 else 0
                rb = r if gjoint[b] != 0 else 0
                for i3 in range(3):
                    d[i3] = WP[rb, b, i3] - WP[ra, a, i3]
                reach = rho[a] + rho[b] + threshold
                if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > reach * reach:
                    continue
                known = kind[a] != _OTHER and kind[b] != _OTHER
                if known and _clears(kind[a], WR[ra, a], ext[a], rho[a], kind[b], WR[rb, b], ext[b], rho[b], d,
                                     threshold):  # fmt: skip
                    continue
                if nf == found.shape[0]:
                    return -1
                found[nf] = k
                bounds[nf] = (
                    _lower_bound(kind[a], WR[ra, a], ext[a], rho[a], kind[b], WR[rb, b], ext[b], rho[b], d)
                    if known
                    else -math.inf
                )
                nf += 1
                count[s] += 1
    return nf


class PairBounds:
    """The screen of one geometry model's active pairs (see the module docstring).

    Args:
        model: Pinocchio's model of the arm; every joint a one-degree-of-freedom revolute one.
        geometry: The geometry model (its objects' shapes, joints and placements as they are now).
        pairs: The pairs to bound (P, 2), indices of ``geometry``'s objects.

    Attributes:
        supported: False when the model has a joint other than a revolute one (then nothing is
            cleared and every configuration goes to coal).
    """

    def __init__(self, model: pin.Model, geometry: pin.GeometryModel, pairs: np.ndarray) -> None:
        chain = revolute_chain(model)
        self.supported = chain.supported
        self._parent, self._jp, self._K = chain.parent, chain.placement, chain.K
        objects = geometry.geometryObjects
        G = len(objects)
        self._gjoint = np.array([o.parentJoint for o in objects], dtype=np.int64)
        self._gR = np.array([o.placement.rotation for o in objects], dtype=np.float64).reshape(G, 3, 3)
        self._gp = np.array([o.placement.translation for o in objects], dtype=np.float64).reshape(G, 3)
        self._kind = np.full(G, _OTHER, dtype=np.int64)
        self._ext = np.zeros((G, 3))
        self._rho = np.full(G, math.inf)  # no bounding sphere known: never cleared by one
        for g, o in enumerate(objects):
            shape: Any = o.geometry
            if isinstance(shape, coal.Box):
                e = np.asarray(shape.halfSide, dtype=np.float64)
                self._kind[g], self._ext[g], self._rho[g] = _BOX, e, float(np.linalg.norm(e))
            elif isinstance(shape, coal.Cylinder):
                r, h = float(shape.radius), float(shape.halfLength)
                self._kind[g], self._ext[g], self._rho[g] = _CYLINDER, (r, h, 0.0), math.hypot(r, h)
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2).copy()
        # the object on the universe second in its pairs (the kernel's chunks screen such pairs)
        swap = (self._gjoint[pairs[:, 0]] == 0) & (self._gjoint[pairs[:, 1]] != 0)
        pairs[swap] = pairs[swap][:, ::-1]
        self._pa = np.ascontiguousarray(pairs[:, 0])
        self._pb = np.ascontiguousarray(pairs[:, 1])

    def _args(self, Q: np.ndarray, threshold: float) -> tuple:
        nq = self._parent.shape[0] - 1
        if not (Q.ndim == 2 and Q.shape[1] == nq and np.isfinite(Q).all()):
            raise InputError(f"Q must be finite configurations (S, {nq}) [rad], got shape {Q.shape}")
        return (
            np.ascontiguousarray(Q, dtype=np.float64), self._parent, self._K, self._jp,
            self._gjoint, self._gR, self._gp, self._kind, self._ext, self._rho, self._pa, self._pb,
            float(threshold) + CUSHION, CHUNK,
        )  # fmt: skip

    def certainly_free(self, Q: np.ndarray, margin: float) -> np.ndarray:
        """Which configurations (S, nq) [rad] every pair's bound clears by more than ``margin`` + :data:`CUSHION`.

        The rest (False) are unknown here: coal decides them.
        """
        if not self.supported or Q.shape[0] == 0:
            return np.zeros(Q.shape[0], dtype=bool)
        return _certainly_free(*self._args(Q, margin))

    def uncleared(self, Q: np.ndarray, within: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pairs at each configuration of ``Q`` (S, nq) [rad] whose bound does not clear ``within`` + CUSHION.

        Every pair closer than ``within`` is among them (and some farther ones): the pairs coal has
        to compute for the distances below ``within``. With each, the best of its bounds: no more
        than its distance (coal's, up to coal's tolerance, far below :data:`CUSHION`), so a pair
        whose bound at one configuration exceeds its distance at another is farther at the first.

        Returns:
            ``(row, pair, bound)``: the configuration (k,), the pair (k,), an index into ``pairs``,
            and the bound (k,) [m] (-inf where there is none); by row. Every pair at every row,
            without bounds, when the model is not supported.
        """
        S, P = Q.shape[0], self._pa.shape[0]
        if not self.supported:
            return np.repeat(np.arange(S), P), np.tile(np.arange(P), S), np.full(S * P, -math.inf)
        if S == 0:
            return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros(0)
        count, pairs, bounds = _uncleared(*self._args(Q, within))
        return np.repeat(np.arange(S), count), pairs, bounds
