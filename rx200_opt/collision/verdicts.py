"""Collision verdicts: whether configurations, batches and edges are free, and the named contacts.

A verdict backend answers for configurations already inside the joint limits (the
:class:`~rx200_opt.collision.CollisionChecker` facade validates, tests the limits and counts the
checks). :class:`VerdictBackend` is the contract; :class:`CoalVerdicts` is the default, on coal
through Pinocchio:

- one configuration, a batch or an edge on one thread: two Pinocchio broadphase managers over coal's
  naive manager (sweep-and-prune from :data:`NAIVE_UP_TO` static objects on). The *moving* one holds
  the robot links and the carried block and is updated per configuration; the *static* one holds
  the board and the resting blocks, their AABBs widened by the margin, and is updated only when the
  scene or the exclusions change. A query updates the placements and the moving manager, checks it
  against itself (self-collision, carried block against the links) and against the static
  manager, both through Pinocchio's callback and pair list, and stops at the first collision;
- a batch (of :data:`~rx200_opt.collision.checker.SCREEN_FROM` or more configurations) on one
  thread is screened first in one
  compiled call (:mod:`rx200_opt.collision.separation`: the arm's forward kinematics and
  separating-axis lower bounds on every active pair's distance); coal checks only the
  configurations the screen does not clear, so the verdicts are coal's;
- with ``n_threads > 1`` batches and edges go to Pinocchio's ``computeCollisionsInParallel`` over a
  pool of tree broadphase managers (one dynamic AABB tree per joint subtree);
- named contacts: every pair, narrowphase (for diagnostics and error messages).

A pair collides when its distance is below the margin (coal's ``security_margin``). The broadphase
culls no such pair, also none whose boxes do not overlap but are closer than the margin: Pinocchio
widens both AABBs of a moving pair by half of coal's ``break_distance`` + margin, and the static
objects' AABBs by the whole of it. Figures: ``benchmarks/results/collision.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache
from typing import Protocol

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from rx200_opt.collision.model import CollisionModel, SceneChange, follow_activations
from rx200_opt.errors import InputError
from rx200_opt.inputs import as_configurations

#: Up to this many static objects (board and block boxes) coal's naive broadphase manager is used,
#: beyond it sweep-and-prune (the crossover measured in benchmarks/results/collision.md).
NAIVE_UP_TO = 48

#: Most samples :meth:`~rx200_opt.collision.CollisionChecker.edge_is_free` checks on one edge (a
#: finer resolution is refused).
MAX_EDGE_SAMPLES = 10_000_000


def bisection_order(n: int) -> np.ndarray:
    """A permutation of ``range(n)`` from coarse to fine: 1-based indices with more trailing zero bits first.

    The order in which the samples of a motion are checked, so that a blocked motion shows its
    collision early. For n = 7 it is 3, 1, 5, 0, 2, 4, 6: the middle, then the quarter points, then
    the rest, and the last sample (the motion's end) early when n is a power of two.
    """
    k = np.arange(1, n + 1)
    lowbit = k & -k
    return np.argsort(-lowbit, kind="stable")


@lru_cache(maxsize=256)
def edge_order(n: int) -> np.ndarray:
    """The order an edge's n >= 2 samples are checked in: both ends, then the inside by :func:`bisection_order`.

    The result is cached and read-only (shared by every caller).
    """
    out = np.concatenate(([0, n - 1], 1 + bisection_order(n - 2))).astype(np.intp)
    out.flags.writeable = False
    return out


def edge_samples(q0: np.ndarray, q1: np.ndarray, resolution: float) -> np.ndarray:
    """The samples (n, nq) of the straight motion from ``q0`` to ``q1`` [rad], in :func:`edge_order`.

    No joint moves more than ``resolution`` [rad] between neighbouring samples; both ends are
    included (n >= 2). ``q0`` and ``q1`` are finite (inside the joint limits).

    Raises:
        InputError: The edge would take :data:`MAX_EDGE_SAMPLES` samples or more.
    """
    steps = float(np.max(np.abs(q1 - q0))) / resolution  # finite ends: finite, maybe inf
    if not steps < MAX_EDGE_SAMPLES:
        raise InputError(
            f"resolution = {resolution!r} rad would check {steps:.3g} samples on this edge (at most "
            f"{MAX_EDGE_SAMPLES}); give a coarser resolution (0.01 rad is the planners' default)"
        )
    n = max(2, math.ceil(steps) + 1)
    t = np.linspace(0.0, 1.0, n)[edge_order(n)]
    return q0[None, :] + t[:, None] * (q1 - q0)[None, :]


def as_path_samples(waypoints: npt.ArrayLike, counts: npt.ArrayLike, nq: int) -> tuple[np.ndarray, np.ndarray]:
    """A dense path check's waypoints (m, nq) [rad] and per-segment sample counts (m - 1,), validated.

    Returns:
        The waypoints as a C-contiguous float64 array and the counts as int64.

    Raises:
        InputError: Waypoints not (m >= 2, nq) finite, or counts not (m - 1,) whole numbers >= 1.
    """
    W, _ = as_configurations(waypoints, nq, "waypoints")
    counts = np.asarray(counts)
    if len(W) < 2 or counts.shape != (len(W) - 1,) or counts.dtype.kind not in "iu" or counts.min() < 1:
        raise InputError(
            f"waypoints must be (m >= 2, {nq}) with counts (m - 1,) whole numbers >= 1, got shapes "
            f"{W.shape} and {counts.shape}"
        )
    return np.ascontiguousarray(W), counts.astype(np.int64)


class VerdictBackend(Protocol):
    """What the checker asks of a verdict backend; every configuration given is inside the joint limits.

    A backend reads :class:`~rx200_opt.collision.model.CollisionModel` (shapes, placements, pairs
    and their activations) and keeps whatever data of its own it needs, brought up to date by
    :meth:`apply` after every change of the model. Its verdicts must be coal's with the model's
    margin (or provably the same), as :class:`CoalVerdicts` gives them.
    """

    collides: Callable[[np.ndarray], bool]
    """Whether one configuration (5,) [rad] collides (an attribute: the hot path calls it directly)."""

    def apply(self, change: SceneChange) -> None:
        """Bring the backend's data in line with the model after :meth:`CollisionModel.sync` changed it."""
        ...

    def collide_rows(self, Q: np.ndarray) -> np.ndarray:
        """Which rows of ``Q`` (N, 5) [rad] collide, (N,) bool.

        The checker asks short batches on one thread row by row through :attr:`collides`.
        """
        ...

    def edge(self, Q: np.ndarray) -> tuple[bool, int]:
        """Whether every row of ``Q`` (N, 5) [rad] is free, and how many rows were checked.

        The rows are an edge's samples in the order to check them; the checker counts the checked ones.
        """
        ...


class CoalVerdicts:
    """The default verdict backend: coal through Pinocchio's broadphase managers (see the module docstring).

    Args:
        model: The geometry model it checks (synced by the checker before every query).
        margin: Safety margin on every pair [m].
        n_threads: Threads of Pinocchio's parallel pool for batches and edges (1: the managers).
    """

    def __init__(self, model: CollisionModel, margin: float, n_threads: int = 1) -> None:
        self.model = model
        self.margin = margin
        self.n_threads = n_threads
        self._data = model.model.createData()
        self.rebuild()

    def rebuild(self) -> None:
        """Remake the geometry data, the two managers and the pool for the model as it is now."""
        m, model = self.model, self.model.model
        gm = m.geometry
        self.gd = gm.createData()
        for req in self.gd.collisionRequests:
            req.security_margin = self.margin
        # The moving manager's model is the prefix of the full one: the same shapes and indices (the
        # callback maps them to the full model's pairs) and the pairs among the moving objects, so
        # the full GeometryData serves both (placements, requests and active flags are read by index).
        dyn = pin.GeometryModel()
        for gid in range(m.n_moving):
            dyn.addGeometryObject(gm.geometryObjects[gid])
        for a, b in m.pairs[: m.n_moving_pairs]:
            dyn.addCollisionPair(pin.CollisionPair(int(a), int(b)))
        self.gm_moving = dyn
        # The static manager sees the full model with every moving object disabled; its AABBs are
        # widened by a whole margin in _refresh_static (Pinocchio would give them none: it inflates an
        # object only for pairs whose two objects it holds).
        static = gm.copy()
        for gid in range(m.n_moving):
            static.geometryObjects[gid].disableCollision = True
        self.gm_static = static
        # Pinocchio widens each of a pair's two AABBs by half of (break_distance + security_margin); the
        # moving side may get less, so the static side takes the whole of it.
        self._widen = max((r.break_distance + r.security_margin for r in self.gd.collisionRequests), default=0.0)
        pin.updateGeometryPlacements(model, self._data, gm, self.gd, pin.neutral(model))
        n_static = gm.ngeoms - m.n_moving
        manager = (
            pin.BroadPhaseManager_NaiveCollisionManager
            if n_static <= NAIVE_UP_TO
            else pin.BroadPhaseManager_SSaPCollisionManager
        )
        self._bp_moving = manager(model, dyn, self.gd)
        self._bp_static = manager(model, static, self.gd)
        # one collision object per geometry object, by index (no filter); the vector is never resized
        self._static_objects = list(self._bp_static.getCollisionObjects())
        # collide(callback) skips the long overload resolution of pin.computeCollisions
        self._callback = pin.CollisionCallBackDefault(gm, self.gd, True)
        self.collides = self._make_collides()
        self._static_stale = True
        self.pool = pin.TreeBroadPhaseManagerPool_DynamicAABBTreeCollisionManager(model, gm, self.n_threads)
        # placements must be valid before the pool copies this data into its managers
        self.pool.update(self.gd)

    def _make_collides(self) -> Callable[[np.ndarray], bool]:
        """The broadphase check of one in-limit configuration, its callees bound once.

        Four calls into C++: the placements, the moving manager's update, its self-check (robot
        links among themselves and with the carried block) and its check against the static manager
        (board and resting blocks), both through Pinocchio's callback and its pair list (the allowed
        pairs, the activations), stopping at the first collision.
        """
        place, model, data, gm, gd = (
            pin.updateGeometryPlacements,
            self.model.model,
            self._data,
            self.model.geometry,
            self.gd,
        )
        bp, static, callback = self._bp_moving, self._bp_static, self._callback
        update, collide = bp.update, bp.collide

        def collides(q: np.ndarray) -> bool:
            place(model, data, gm, gd, q)
            update(False)
            return collide(callback) or collide(static, callback)

        return collides

    def _refresh_static(self) -> None:
        """Re-register, re-place and re-sort the static manager's objects, their AABBs widened by the margin."""
        m = self.model
        pin.updateGeometryPlacements(m.model, self._data, m.geometry, self.gd)  # static objects: no q needed
        bp = self._bp_static
        bp.update(False)
        objects, widen = self._static_objects, self._widen
        for gid in np.flatnonzero(m.enabled[m.n_moving :]) + m.n_moving:
            objects[gid].getAABB().expand(widen)
        bp.getManager().update()  # re-sort on the widened boxes
        self._static_stale = False

    def apply(self, change: SceneChange) -> None:
        """Follow a change of the model: data, activations, the managers' objects, the pool."""
        m = self.model
        if change.structural:
            self.rebuild()
        elif change.carried_shape is not None:
            self.gm_moving.geometryObjects[m.carried.gid].geometry = change.carried_shape
        for k in change.changed.tolist():
            if m.active[k]:
                self.gd.activateCollisionPair(k)
            else:
                self.gd.deactivateCollisionPair(k)
        # inactive objects leave the managers (Pinocchio's update (un)registers them on the flag)
        for gid in change.toggled.tolist():
            gm = self.gm_moving if gid < m.n_moving else self.gm_static
            gm.geometryObjects[gid].disableCollision = not m.enabled[gid]
        changed = change.structural or change.changed.size > 0
        if changed or any(gid >= m.n_moving for gid in change.moved):
            self._static_stale = True
        if self._static_stale:
            self._refresh_static()
        if changed:
            self.pool.update(self.gd)
        if change.moved and not change.structural:
            self.pool.sync(m.geometry, change.moved)
        carried = m.carried.gid
        if changed or carried in change.moved:
            # the pool's own models: no carried box in its trees while none is carried (sync copies the flag)
            for pool_gm in self.pool.getGeometryModels():
                pool_gm.geometryObjects[carried].disableCollision = not m.enabled[carried]

    def collide_rows(self, Q: np.ndarray) -> np.ndarray:
        """Which rows of ``Q`` (N, 5) collide: on one thread the screen first, coal for the rows it leaves."""
        n = Q.shape[0]
        if n == 0:
            return np.zeros(0, dtype=bool)
        if self.n_threads > 1:
            hit = pin.computeCollisionsInParallel(self.n_threads, self.pool, np.asfortranarray(Q.T), True, False)
            return np.asarray(hit, dtype=bool)
        collides = self.collides
        hit = np.zeros(n, dtype=bool)
        idx = np.flatnonzero(~self.model.screen().certainly_free(Q, self.margin))
        hit[idx] = np.fromiter((collides(q) for q in Q[idx]), dtype=bool, count=idx.size)
        return hit

    def edge(self, Q: np.ndarray) -> tuple[bool, int]:
        """Whether every row of ``Q`` (N, 5) is free, and how many rows were checked.

        On one thread the rows in order, stopping at the first collision; with a pool all of them.
        """
        n = Q.shape[0]
        if self.n_threads > 1:
            hit = pin.computeCollisionsInParallel(self.n_threads, self.pool, np.asfortranarray(Q.T), True, True)
            return not bool(np.any(hit)), n
        collides = self.collides
        for k, q in enumerate(Q):
            if collides(q):
                return False, k + 1
        return True, n


class NamedContacts:
    """The pairs in collision at a configuration, narrowphase over every active pair (for error messages).

    Args:
        model: The geometry model (synced by the checker before every query).
        margin: Safety margin on every pair [m]: a pair closer than this is in contact.
    """

    def __init__(self, model: CollisionModel, margin: float) -> None:
        self.model = model
        self.margin = margin
        self._data = model.model.createData()
        self.rebuild()

    def rebuild(self) -> None:
        """Remake the geometry data for the model as it is now (every pair active)."""
        self._gd = self.model.geometry.createData()
        for req in self._gd.collisionRequests:
            req.security_margin = self.margin

    def apply(self, change: SceneChange) -> None:
        """Follow a change of the model: new data when it grew, the pairs' activations."""
        if change.structural:
            self.rebuild()
        follow_activations(self._gd, self.model, change)

    def contacts(self, q: np.ndarray) -> list[int]:
        """The active pairs in collision at ``q`` (closer than the margin), in model order."""
        m, gd = self.model, self._gd
        pin.computeCollisions(m.model, self._data, m.geometry, gd, q, False)
        results = gd.collisionResults
        return [int(k) for k in np.nonzero(m.active)[0] if results[int(k)].isCollision()]

    def named(self, q: np.ndarray) -> list[tuple[str, str]]:
        """The names of the pairs in collision at ``q``, each pair of names once, in model order."""
        out: list[tuple[str, str]] = []
        for k in self.contacts(q):
            pair = self.model.pair_name(k)
            if pair not in out:
                out.append(pair)
        return out
