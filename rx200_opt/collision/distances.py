"""Collision distances: the closest pair, the pairs within a distance and their joint gradients.

For diagnostics (:meth:`Distances.closest`) and for the trajectory optimiser, which linearises each
near pair's signed distance in the joints: ``d(q + dq) ~ d + g . dq`` with
``g = n^T (J_b(p_b) - J_a(p_a))``, coal's closest points ``p_a``, ``p_b`` and normal ``n`` (from
``a`` to ``b``) and Pinocchio's world-aligned point Jacobians of the joints carrying them (the board
and the resting blocks do not move). Joint limits and the margin are not part of any distance.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np
import pinocchio as pin

from rx200_opt.collision.model import CollisionModel, SceneChange, follow_activations
from rx200_opt.errors import InputError

#: One result of :meth:`Distances.clearances_at` while it computes: (row, pair, distance, normal,
#: closest point 1, closest point 2, index of its row's Jacobians).
_Found = tuple[int, int, float, list[float], list[float], list[float], int]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (k, 3) arrays (the products ``np.cross`` forms, without its axis handling)."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=1)


def nearest_first(listed: dict[int, list[int]], rows: np.ndarray, keys: list[int], bounds: np.ndarray,
                  best: dict[int, int], found: list[_Found]) -> Iterator[tuple[int, list[int]]]:  # fmt: skip
    """The rows to compute with their pairs, by branch and bound on the pairs' lower bounds.

    The listed (row, pair) entries in order of their bound, nearest first; an entry's row is
    computed (every pair listed there) unless it is done or the entry's bound exceeds, by more than
    coal's tolerance, the distance of its pair's closest row in its group so far (``best`` by the
    entry's key into ``found``, which the caller fills as the rows are computed): such a row is
    farther for that pair. Each group's closest row per pair is then the same as with every row
    computed.
    """
    from rx200_opt.collision.separation import CUSHION

    done: set[int] = set()
    row_l, bound_l = rows.tolist(), bounds.tolist()
    for c in np.argsort(bounds, kind="stable").tolist():
        s = row_l[c]
        if s in done:
            continue
        i = best.get(keys[c])
        if i is not None and bound_l[c] - CUSHION > found[i][2]:
            continue
        done.add(s)
        yield s, listed[s]


def as_groups(groups: object, n: int) -> np.ndarray | None:
    """Row labels for :meth:`Distances.clearances_at`: None, or (n,) integers (InputError otherwise)."""
    if groups is None:
        return None
    groups = np.asarray(groups)
    if groups.shape != (n,) or groups.dtype.kind not in "iu":
        raise InputError(f"groups must be ({n},) integers, one per row of Q; got {groups.shape} of {groups.dtype}")
    return groups


class Distances:
    """Signed distances of a :class:`~rx200_opt.collision.model.CollisionModel`'s active pairs, by coal.

    Args:
        model: The geometry model (synced by the checker before every query).
    """

    def __init__(self, model: CollisionModel) -> None:
        self.model = model
        self._data = model.model.createData()
        self.rebuild()

    def rebuild(self) -> None:
        """Remake the geometry data for the model as it is now (every pair active)."""
        self._gd = self.model.geometry.createData()
        # clearances_at's geometry data, made on first use: (data, per pair whether its second object moves)
        self._rows_data: tuple[pin.GeometryData, list[bool]] | None = None
        # the compiled search's world at a stamp of the model (None: not supported)
        self._world: tuple[tuple, Any] | None = None

    def apply(self, change: SceneChange) -> None:
        """Follow a change of the model: new data when it grew, the pairs' activations."""
        if change.structural:
            self.rebuild()
        follow_activations(self._gd, self.model, change)

    def closest(self, q: np.ndarray) -> tuple[float, int]:
        """The smallest signed distance [m] over the active pairs at ``q`` and its pair (-1: none active)."""
        m, gd = self.model, self._gd
        pin.computeDistances(m.model, self._data, m.geometry, gd, q)
        best, pair = math.inf, -1
        results = gd.distanceResults
        for k in np.nonzero(m.active)[0]:
            d = results[int(k)].min_distance
            if d < best:
                best, pair = d, int(k)
        return float(best), pair

    def clearances(
        self, q: np.ndarray, within: float, idx: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pairs (all active ones, or the active ones of ``idx``) closer than ``within`` at ``q``.

        Returns:
            ``(d, G, idx)``: distances (k,) [m], gradients (k, 5) [m/rad] and pair indices (k,).
        """
        m, data, gd = self.model, self._data, self._gd
        model, gm = m.model, m.geometry
        if idx is None:
            pin.computeDistances(model, data, gm, gd, q)
            results = gd.distanceResults
            idx = np.flatnonzero(m.active)
            res = [results[int(k)] for k in idx]
        else:
            idx = idx[m.active[idx]]
            pin.updateGeometryPlacements(model, data, gm, gd, q)
            res = [pin.computeDistance(gm, gd, int(k)) for k in idx]
        d = np.fromiter((r.min_distance for r in res), dtype=np.float64, count=len(res))
        near = np.flatnonzero(d < within)
        G = np.zeros((near.size, model.nv))
        if near.size:
            pin.computeJointJacobians(model, data, q)
            for i, r_i in enumerate(near.tolist()):
                G[i] = self._gradient(res[r_i], *m.pairs[idx[r_i]].tolist())
        return d[near], G, idx[near]

    def _gradient(self, r: Any, a: int, b: int) -> np.ndarray:
        """``n . (v_b - v_a)`` per unit joint speed for result ``r`` of pair (a, b), after computeJointJacobians.

        A point's velocity is ``v_p = v_o + w x (p - o)`` and ``n . (w x r) = (r x n) . w``, so a
        body's part is ``(n, r x n) . J`` (J: 6 x nq, world-aligned).
        """
        model, data, geoms = self.model.model, self._data, self.model.geometry.geometryObjects
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        nx, ny, nz = r.normal.tolist()
        g = None
        for joint, p, sign in ((geoms[b].parentJoint, r.getNearestPoint2(), 1.0),
                               (geoms[a].parentJoint, r.getNearestPoint1(), -1.0)):  # fmt: skip
            if joint == 0:
                continue  # the board and resting blocks do not move
            J = pin.getJointJacobian(model, data, joint, frame)
            ox, oy, oz = data.oMi[joint].translation.tolist()
            rx, ry, rz = p[0] - ox, p[1] - oy, p[2] - oz
            w6 = np.array((nx, ny, nz, ry * nz - rz * ny, rz * nx - rx * nz, rx * ny - ry * nx))
            part = w6 @ J
            g = sign * part if g is None else g + sign * part
        return np.zeros(model.nv) if g is None else g

    # ------------------------------------------------------------------ many rows at once
    def clearances_at(
        self, Q: np.ndarray, within: float, idx: np.ndarray | None, groups: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`clearances` at every row of ``Q`` (S, 5), the rows' results concatenated (see the checker)."""
        m = self.model
        every = idx is None
        idx = np.flatnonzero(m.active) if idx is None else idx[m.active[idx]]
        nq = m.model.nq
        empty = (np.zeros(0), np.zeros((0, nq)), np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp))
        if idx.size == 0 or Q.shape[0] == 0:
            return empty
        if every and groups is not None:
            world = self._row_world()
            if world is not None:
                return self._compiled_rows(world, Q, within, idx, groups)
        found: list[_Found] = []
        best: dict[int, int] = {}  # with groups, each (group, pair)'s result so far, by key group * pairs + pair
        n_pairs = len(m.pairs)
        key_of = [g * n_pairs for g in groups.tolist()] if groups is not None else None
        if every:
            plan = self._screened_plan(Q, within, idx, groups, best, found)
        else:
            listed = idx.tolist()
            plan = [(s, listed) for s in range(Q.shape[0])]
        J = self._compute_rows(plan, Q, within, key_of, best, found)
        if not found:
            return empty
        return self._assemble(found, J, groups is not None)

    def _row_world(self) -> Any:
        """The compiled search's world (:class:`~rx200_opt.collision.compiled_distance.RowWorld`); None: unsupported.

        Made on first use (it compiles with numba) and again after each change of the model.
        """
        m = self.model
        stamp = (m.stamp, id(m.geometry), m.geometry.ngeoms)
        if self._world is None or self._world[0] != stamp:
            from rx200_opt.collision.compiled_distance import RowWorld  # numba, on first use

            world = RowWorld(m.model, m.geometry, m.pairs)
            self._world = (stamp, world if world.supported else None)
        return self._world[1]

    def _compiled_rows(self, world: Any, Q: np.ndarray, within: float, idx: np.ndarray,
                       groups: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """:meth:`clearances_at` with groups and every pair by the compiled search, coal for what it leaves.

        The rows the separating-axis bounds list, each group's closest row per pair by the same branch
        and bound as :func:`nearest_first`, with distances, closest points and gradients from
        compiled code where its distance is certified; coal computes the entries it is not (pairs
        touching or overlapping), and keeps a closer one. Ordered by row, then pair.
        """
        from rx200_opt.collision.separation import CUSHION

        rows_f, k_f, bound_f = self.model.screen().uncleared(Q, within)
        pairs = idx[k_f]
        keys = groups[rows_f] * len(self.model.pairs) + pairs
        row, pair, d, G, coal_e = world.closest_rows(Q, rows_f, pairs, bound_f, keys, within, CUSHION)
        if coal_e.size:
            row, pair, d, G = self._coal_entries(Q, within, groups, rows_f[coal_e], pairs[coal_e], (row, pair, d, G))
        order = np.lexsort((pair, row))
        return d[order], G[order], pair[order].astype(np.intp), row[order].astype(np.intp)

    def _coal_entries(self, Q: np.ndarray, within: float, groups: np.ndarray, rows: np.ndarray, pairs: np.ndarray,
                      kept: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:  # fmt: skip
        """``kept`` (row, pair, d, G by group and pair) with coal's entries at ``rows``, ``pairs`` where closer."""
        m = self.model
        model, data, gm = m.model, self._data, m.geometry
        gd, _ = self._rows_gd()
        n_pairs = len(m.pairs)
        row_l, pair_l, d_l, G_l = (list(a) for a in kept)
        at = {int(groups[r]) * n_pairs + int(k): i for i, (r, k) in enumerate(zip(row_l, pair_l, strict=True))}
        for s, k in zip(rows.tolist(), pairs.tolist(), strict=True):
            pin.updateGeometryPlacements(model, data, gm, gd, Q[s])
            r = pin.computeDistance(gm, gd, k)
            dc = r.min_distance
            key = int(groups[s]) * n_pairs + k
            i = at.get(key)
            if dc >= within or (i is not None and (d_l[i] < dc or (d_l[i] == dc and row_l[i] < s))):
                continue
            pin.computeJointJacobians(model, data, Q[s])
            entry = (s, k, dc, self._gradient(r, *m.pairs[k].tolist()))
            if i is None:
                at[key] = len(d_l)
                for lst, v in zip((row_l, pair_l, d_l, G_l), entry, strict=True):
                    lst.append(v)
            else:
                row_l[i], pair_l[i], d_l[i], G_l[i] = entry
        nq = model.nq
        return (np.asarray(row_l, dtype=np.intp), np.asarray(pair_l, dtype=np.intp), np.asarray(d_l, dtype=float),
                np.asarray(G_l, dtype=float).reshape(-1, nq))  # fmt: skip

    def _screened_plan(self, Q: np.ndarray, within: float, idx: np.ndarray, groups: np.ndarray | None,
                       best: dict[int, int], found: list[_Found]) -> Iterable[tuple[int, list[int]]]:  # fmt: skip
        """Per row, the active pairs the separating-axis bounds leave within ``within``; nearest first with groups."""
        rows_f, k_f, bound_f = self.model.screen().uncleared(Q, within)
        todo = np.flatnonzero(np.bincount(rows_f, minlength=Q.shape[0]))
        cuts = [*np.searchsorted(rows_f, todo).tolist(), rows_f.size]
        flagged = idx[k_f]
        listed_pairs = flagged.tolist()
        listed = {int(s): listed_pairs[cuts[i] : cuts[i + 1]] for i, s in enumerate(todo.tolist())}
        if groups is None:
            return listed.items()
        keys = (groups[rows_f] * len(self.model.pairs) + flagged).tolist()
        return nearest_first(listed, rows_f, keys, bound_f, best, found)

    def _rows_gd(self) -> tuple[pin.GeometryData, list[bool]]:
        """clearances_at's own geometry data and, per pair, whether its second object moves.

        Each row's pairs are computed one by one on it (``computeDistance``, whatever its active
        pairs), so coal computes only them with no activation to switch between rows; a static
        second object's closest point adds nothing to the gradient and is not read.
        """
        if self._rows_data is None:
            m = self.model
            self._rows_data = (m.geometry.createData(), (m.geom_joint[m.pairs[:, 1]] != 0).tolist())
        return self._rows_data

    def _compute_rows(
        self,
        plan: Iterable[tuple[int, list[int]]],
        Q: np.ndarray,
        within: float,
        key_of: list[int] | None,
        best: dict[int, int],
        found: list[_Found],
    ) -> list[np.ndarray]:
        """Compute each planned row's pairs, keeping those closer than ``within`` in ``found``; the rows' Jacobians."""
        m = self.model
        model, data, gm = m.model, self._data, m.geometry
        place, distance, jacobians = pin.updateGeometryPlacements, pin.computeDistance, pin.computeJointJacobians
        gd, moving = self._rows_gd()
        J: list[np.ndarray] = []
        still = [0.0, 0.0, 0.0]
        for s, ks in plan:
            q = Q[s]
            place(model, data, gm, gd, q)
            jac = -1
            for k in ks:
                r = distance(gm, gd, k)
                d = r.min_distance
                if d >= within:
                    continue
                i = len(found)
                if key_of is not None:
                    i = best.setdefault(key_of[s] + k, i)
                    if i < len(found):
                        kept = found[i]
                        if kept[2] < d or (kept[2] == d and kept[0] < s):
                            continue  # a row of this group is closer for this pair (or as close and earlier)
                if jac < 0:
                    jac = len(J)
                    J.append(np.array(jacobians(model, data, q)))
                # copies: the next row overwrites the results
                entry = (s, k, d, r.normal.tolist(), r.getNearestPoint1().tolist(),
                         r.getNearestPoint2().tolist() if moving[k] else still, jac)  # fmt: skip
                if i == len(found):
                    found.append(entry)
                else:
                    found[i] = entry
        return J

    def _assemble(
        self, found: list[_Found], J: list[np.ndarray], grouped: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The results ordered by row with their gradients: summed from each joint's world Jacobian column.

        For a point ``p`` on a body, the velocity joint ``i`` gives it is ``v_i + w_i x p`` with
        ``(v_i, w_i)`` column ``i`` of the world Jacobian where ``i`` supports the body.
        """
        m = self.model
        rows, pair_of, dist, normals, p1, p2, jac_of = zip(*found, strict=True)
        row = np.asarray(rows, dtype=np.intp)
        by_row = np.argsort(row, kind="stable") if grouped else slice(None)
        row = row[by_row]
        pair = np.asarray(pair_of, dtype=np.intp)[by_row]
        n = np.asarray(normals)[by_row]
        Jr = np.asarray(J)[np.asarray(jac_of)[by_row]]  # (k, 6, nq)
        Jv, Jw = Jr[:, :3], Jr[:, 3:]
        nv = np.einsum("ki,kij->kj", n, Jv)
        ga = nv + np.einsum("ki,kij->kj", _cross(np.asarray(p1)[by_row], n), Jw)
        gb = nv + np.einsum("ki,kij->kj", _cross(np.asarray(p2)[by_row], n), Jw)
        a, b = m.pairs[pair, 0], m.pairs[pair, 1]
        G = m.supports[m.geom_joint[b]] * gb - m.supports[m.geom_joint[a]] * ga
        return np.asarray(dist)[by_row], G, pair, row
