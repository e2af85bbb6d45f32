"""The compiled core's pair test: certain clearance, certain contact, or a pair near the margin.

A pair of convex shapes (boxes and cylinders, the URDF's collision primitives, the blocks and the
board) at their world placements (the rows of the packed array ``F``,
:mod:`rx200_opt.collision.layout`) is one of:

- clear (:data:`CLEAR`): a separating-axis bound puts it more than ``threshold`` apart. For any
  unit direction ``u`` the gap between the shapes' extents along ``u``,
  ``|u . (c_b - c_a)| - r_a(u) - r_b(u)`` (support radii ``r``), is at most their distance; the
  directions tried are the face normals of the box a centre lies farthest beyond, every face normal
  and axis, and the centres' difference (as :mod:`rx200_opt.separation`);
- in contact (:data:`HIT`): two points, one of each shape, are closer than ``margin - cushion``.
  The points come from Gilbert's distance algorithm with a line search (Frank and Wolfe's method
  on the Minkowski difference ``A - B``): every iterate ``v`` is a difference of two points of the
  shapes, so ``|v|`` bounds the distance from above, and ``v . w / |v|`` (``w`` the difference's
  support point against ``v``) bounds it from below;
- near (:data:`NEAR`): neither bound decides within :data:`ITERATIONS` iterations, or the distance
  is within ``cushion`` of the margin. Coal decides these.

The cushion (1e-5 m, far above coal's distance tolerances) makes a clear or hit verdict coal's
verdict too: coal calls a pair in collision when its computed distance is below the margin.
"""

from __future__ import annotations

import math

import numpy as np

from rx200_opt._jit import kernel
from rx200_opt.collision.layout import BOX, EXT, KIND, RHO, WORLD_P, WORLD_R

__all__ = [
    "CLEAR",
    "HIT",
    "ITERATIONS",
    "NEAR",
    "clears",
    "distance_bounds",
    "gap_bound",
    "pair_state",
    "sphere_face_gap",
    "support_radius",
]

#: Pair verdicts, in increasing order of concern.
CLEAR, NEAR, HIT = 0, 1, 2

#: Iterations of the distance algorithm before a pair is left to coal.
ITERATIONS = 48


@kernel(inline="always")
def support_radius(F: np.ndarray, o: int, ux: float, uy: float, uz: float) -> float:
    """Half the extent [m] of object row ``o`` along the unit direction u (its world rotation)."""
    R = WORLD_R
    if F[o, KIND] == BOX:
        return (
            F[o, EXT] * abs(F[o, R] * ux + F[o, R + 3] * uy + F[o, R + 6] * uz)
            + F[o, EXT + 1] * abs(F[o, R + 1] * ux + F[o, R + 4] * uy + F[o, R + 7] * uz)
            + F[o, EXT + 2] * abs(F[o, R + 2] * ux + F[o, R + 5] * uy + F[o, R + 8] * uz)
        )
    c = F[o, R + 2] * ux + F[o, R + 5] * uy + F[o, R + 8] * uz
    return F[o, EXT + 1] * abs(c) + F[o, EXT] * math.sqrt(max(0.0, 1.0 - c * c))


@kernel(inline="always")
def _gap(F: np.ndarray, a: int, b: int, dx: float, dy: float, dz: float, ux: float, uy: float, uz: float) -> float:
    """The gap [m] between the two objects' extents along the unit direction u (centres d apart)."""
    return abs(ux * dx + uy * dy + uz * dz) - support_radius(F, a, ux, uy, uz) - support_radius(F, b, ux, uy, uz)


@kernel(inline="always")
def _axis_gaps(F: np.ndarray, a: int, b: int, dx: float, dy: float, dz: float, best: float,
               enough: float) -> float:  # fmt: skip
    """``best`` and the gaps along ``a``'s face normals (a box) or its axis (a cylinder), to one above ``enough``."""
    R = WORLD_R
    first = 0 if F[a, KIND] == BOX else 2  # a box's three face normals, a cylinder's axis
    for i in range(first, 3):
        best = max(best, _gap(F, a, b, dx, dy, dz, F[a, R + i], F[a, R + 3 + i], F[a, R + 6 + i]))
        if best > enough:
            return best
    return best


@kernel(inline="always")
def _beyond_face(F: np.ndarray, o: int, dx: float, dy: float, dz: float) -> tuple[float, int]:
    """How far the point d (from box ``o``'s centre) lies beyond its faces, and beyond which normal."""
    R = WORLD_R
    best, bi = -1e300, 0
    for i in range(3):
        v = abs(F[o, R + i] * dx + F[o, R + 3 + i] * dy + F[o, R + 6 + i] * dz) - F[o, EXT + i]
        if v > best:
            best, bi = v, i
    return best, bi


@kernel(inline="always")
def sphere_face_gap(F: np.ndarray, x: int, y: int, dx: float, dy: float, dz: float) -> float:
    """How far [m] object row ``x``'s bounding sphere lies beyond the face of box ``y`` its centre is farthest beyond.

    A lower bound on the pair's distance (``-1e300`` when ``y`` is not a box); ``d`` is the centres'
    difference ``y - x``. It reads ``y``'s world rotation only, not ``x``'s, and it is the first
    bound :func:`gap_bound` tries (the same value).
    """
    if F[y, KIND] != BOX:
        return -1e300
    out, _ = _beyond_face(F, y, dx, dy, dz)
    return max(-1e300, out - F[x, RHO])


@kernel(inline="always")
def _face_gaps(F: np.ndarray, x: int, y: int, dx: float, dy: float, dz: float, best: float,
               enough: float) -> float:  # fmt: skip
    """``best`` and, for a box ``y``, the gaps of ``x``'s sphere and extent beyond the face ``x``'s centre lies beyond.

    ``d`` is the centres' difference ``y - x``.
    """
    R = WORLD_R
    if F[y, KIND] != BOX:
        return best
    out, i = _beyond_face(F, y, dx, dy, dz)
    best = max(best, out - F[x, RHO])  # x's bounding sphere beyond y's face (as sphere_face_gap)
    if best > enough:
        return best
    return max(best, _gap(F, x, y, dx, dy, dz, F[y, R + i], F[y, R + 3 + i], F[y, R + 6 + i]))


@kernel(refcounts=False)
def gap_bound(F: np.ndarray, a: int, b: int, enough: float) -> float:
    """A lower bound [m] on the distance of object rows ``a`` and ``b``: the largest gap along the directions tried.

    The directions (module docstring) in a fixed order, stopping at the first whose gap exceeds
    ``enough``; the bound may be negative (the shapes' extents overlap along every direction tried).
    """
    P = WORLD_P
    dx, dy, dz = F[b, P] - F[a, P], F[b, P + 1] - F[a, P + 1], F[b, P + 2] - F[a, P + 2]
    best = _face_gaps(F, a, b, dx, dy, dz, -1e300, enough)
    if best > enough:
        return best
    best = _face_gaps(F, b, a, -dx, -dy, -dz, best, enough)
    if best > enough:
        return best
    best = _axis_gaps(F, a, b, dx, dy, dz, best, enough)
    if best > enough:
        return best
    best = _axis_gaps(F, b, a, dx, dy, dz, best, enough)
    if best > enough:
        return best
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if n > 1e-12:
        best = max(best, _gap(F, a, b, dx, dy, dz, dx / n, dy / n, dz / n))
    return best


@kernel(refcounts=False)
def clears(F: np.ndarray, a: int, b: int, threshold: float) -> bool:
    """Whether a tried direction separates objects rows ``a`` and ``b`` by more than ``threshold`` [m]."""
    return gap_bound(F, a, b, threshold) > threshold


@kernel(inline="always")
def _support(F: np.ndarray, o: int, ux: float, uy: float, uz: float) -> tuple[float, float, float]:
    """The point of object row ``o`` farthest along u (world frame) [m]."""
    R, P = WORLD_R, WORLD_P
    x, y, z = F[o, P], F[o, P + 1], F[o, P + 2]
    if F[o, KIND] == BOX:
        for i in range(3):
            cx, cy, cz = F[o, R + i], F[o, R + 3 + i], F[o, R + 6 + i]
            e = F[o, EXT + i] if cx * ux + cy * uy + cz * uz >= 0.0 else -F[o, EXT + i]
            x, y, z = x + e * cx, y + e * cy, z + e * cz
        return x, y, z
    ax, ay, az = F[o, R + 2], F[o, R + 5], F[o, R + 8]  # a cylinder's axis
    c = ax * ux + ay * uy + az * uz
    h = F[o, EXT + 1] if c >= 0.0 else -F[o, EXT + 1]
    x, y, z = x + h * ax, y + h * ay, z + h * az
    px, py, pz = ux - c * ax, uy - c * ay, uz - c * az
    n = math.sqrt(px * px + py * py + pz * pz)
    if n > 1e-12:
        r = F[o, EXT] / n
        x, y, z = x + r * px, y + r * py, z + r * pz
    return x, y, z


@kernel(inline="always")
def _point_to_box(F: np.ndarray, o: int, x: float, y: float, z: float) -> tuple[float, float, float]:
    """The point of box row ``o`` closest to the world point (x, y, z)."""
    R, P = WORLD_R, WORLD_P
    dx, dy, dz = x - F[o, P], y - F[o, P + 1], z - F[o, P + 2]
    cx, cy, cz = F[o, P], F[o, P + 1], F[o, P + 2]
    for i in range(3):
        ax, ay, az = F[o, R + i], F[o, R + 3 + i], F[o, R + 6 + i]
        t = min(F[o, EXT + i], max(-F[o, EXT + i], ax * dx + ay * dy + az * dz))
        cx, cy, cz = cx + t * ax, cy + t * ay, cz + t * az
    return cx, cy, cz


@kernel(inline="always")
def _near_points(F: np.ndarray, a: int, b: int) -> tuple[float, float, float]:
    """A short difference ``p - q`` (p in row ``a``, q in row ``b``): the start of :func:`distance_bounds`.

    For each box of the pair, the other shape's point farthest toward it (along the face normal its
    centre lies farthest beyond, and along the centres' difference) and that point's closest point
    in the box: exact for a shape's corner or cap facing a box's face (a link over the board).
    """
    P = WORLD_P
    bx, by, bz = F[a, P] - F[b, P], F[a, P + 1] - F[b, P + 1], F[a, P + 2] - F[b, P + 2]
    best = bx * bx + by * by + bz * bz
    for side in range(2):
        x, y = (a, b) if side == 0 else (b, a)  # x's point against box y
        if F[y, KIND] != BOX:
            continue
        dx, dy, dz = F[x, P] - F[y, P], F[x, P + 1] - F[y, P + 1], F[x, P + 2] - F[y, P + 2]
        _, i = _beyond_face(F, y, dx, dy, dz)
        nx, ny, nz = F[y, WORLD_R + i], F[y, WORLD_R + 3 + i], F[y, WORLD_R + 6 + i]
        if nx * dx + ny * dy + nz * dz < 0.0:
            nx, ny, nz = -nx, -ny, -nz
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        for k in range(2):
            if k == 1:
                if n < 1e-12:
                    break
                nx, ny, nz = dx / n, dy / n, dz / n
            px, py, pz = _support(F, x, -nx, -ny, -nz)
            cx, cy, cz = _point_to_box(F, y, px, py, pz)
            vx, vy, vz = (px - cx, py - cy, pz - cz) if side == 0 else (cx - px, cy - py, cz - pz)
            d2 = vx * vx + vy * vy + vz * vz
            if d2 < best:
                best, bx, by, bz = d2, vx, vy, vz
    return bx, by, bz


@kernel(refcounts=False)
def distance_bounds(F: np.ndarray, a: int, b: int, below: float, above: float) -> tuple[float, float]:
    """Lower and upper bounds [m] on the distance of object rows ``a`` and ``b``.

    Iterates from :func:`_near_points` until the upper bound falls below ``below``, the lower bound
    rises above ``above``, the two meet (1e-9 m) or :data:`ITERATIONS` pass. The lower bound is 0
    while the shapes may overlap.
    """
    vx, vy, vz = _near_points(F, a, b)
    lower = 0.0
    for _ in range(ITERATIONS):
        vn = math.sqrt(vx * vx + vy * vy + vz * vz)
        if vn < below or vn < 1e-12:
            return lower, vn
        ux, uy, uz = vx / vn, vy / vn, vz / vn
        sax, say, saz = _support(F, a, -ux, -uy, -uz)
        sbx, sby, sbz = _support(F, b, ux, uy, uz)
        wx, wy, wz = sax - sbx, say - sby, saz - sbz
        lower = max(lower, ux * wx + uy * wy + uz * wz)
        if lower > above or vn - lower < 1e-9:
            return lower, vn
        ex, ey, ez = wx - vx, wy - vy, wz - vz
        ee = ex * ex + ey * ey + ez * ez
        if ee < 1e-24:
            return lower, vn
        t = min(1.0, max(0.0, -(vx * ex + vy * ey + vz * ez) / ee))
        vx, vy, vz = vx + t * ex, vy + t * ey, vz + t * ez
    return lower, math.sqrt(vx * vx + vy * vy + vz * vz)


@kernel(refcounts=False)
def pair_state(F: np.ndarray, a: int, b: int, margin: float, cushion: float) -> int:
    """:data:`CLEAR`, :data:`NEAR` or :data:`HIT` for object rows ``a`` and ``b`` at ``margin`` [m]."""
    if clears(F, a, b, margin + cushion):
        return CLEAR
    lower, upper = distance_bounds(F, a, b, margin - cushion, margin + cushion)
    if upper < margin - cushion:
        return HIT
    if lower > margin + cushion:
        return CLEAR
    return NEAR
