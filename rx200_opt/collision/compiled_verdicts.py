"""The compiled verdict backend: the checker's verdicts from the compiled core, coal's where it cannot decide.

:class:`CompiledVerdicts` is the checker's default :class:`~rx200_opt.collision.verdicts.VerdictBackend`.
A configuration goes to the compiled core (:mod:`rx200_opt.collision.compiled_checks`, one call for a
configuration or a batch): free and in contact are decided there, each provably coal's verdict (a
separating-axis bound clear of the margin by a cushion, or two points of the shapes closer than the
margin by it); a configuration with a pair within the cushion of the margin, or one the core's
bounds leave undecided, goes to coal (:class:`~rx200_opt.collision.verdicts.CoalVerdicts`). So every
verdict is coal's, and an edge stops at the same sample as coal's would, after the same count.

Why hand-written: coal and Pinocchio decide one configuration per call from Python (a few
microseconds of call overhead), and no library compiles the checks of this arm's primitives
(boxes and cylinders on a revolute chain) into one call, or into a planner's loop. The compiled
planners (:mod:`rx200_opt.planning.compiled`) read the same world (:attr:`CompiledVerdicts.world`).

With ``n_threads > 1`` batches and edges go to coal's parallel pool, as before.
"""

from __future__ import annotations

import numpy as np

from rx200_opt.collision import compiled_checks as checks
from rx200_opt.collision.compiled_world import CompiledWorld
from rx200_opt.collision.model import CollisionModel, SceneChange
from rx200_opt.collision.verdicts import CoalVerdicts

__all__ = ["CompiledVerdicts"]


class CompiledVerdicts:
    """Verdicts from the compiled core, coal's for what it leaves undecided (see the module docstring).

    Args:
        model: The geometry model it checks (synced by the checker before every query).
        margin: Safety margin on every pair [m].
        n_threads: Threads of coal's parallel pool for batches and edges (1: the compiled core).

    Attributes:
        world: The compiled world, in step with ``model`` (:meth:`apply`).
        coal: The coal backend that decides what the core cannot.
    """

    def __init__(self, model: CollisionModel, margin: float, n_threads: int = 1) -> None:
        self.model = model
        self.margin = margin
        self.n_threads = n_threads
        self.coal = CoalVerdicts(model, margin, n_threads)
        self.world = self._build()
        self.collides = self._make_collides()
        self.quick_free = self._make_quick_free()

    def _build(self) -> CompiledWorld:
        m = self.model
        world = CompiledWorld(m.model, m.geometry, m.pairs, m.active, self.margin, m.robot.lower, m.robot.upper)
        world.set_active(m.active, m.enabled)
        return world

    def _make_collides(self):
        """One in-limit configuration's verdict: the core's, coal's when it is NEAR."""
        world, coal_collides = self.world, self.coal.collides
        verdict, F, I, near, hit = checks.config_verdict, world.F, world.I, checks.NEAR, checks.HIT

        if not world.supported:
            return coal_collides

        def collides(q: np.ndarray) -> bool:
            state = verdict(F, I, q)
            return coal_collides(q) if state == near else state == hit

        return collides

    def _make_quick_free(self):
        """Whether any configuration is free, limits included: True or False, None where the core says HIT.

        The core tests the joint limits first (a NaN fails them), so FREE and NEAR (coal decides)
        are verdicts of configurations inside the limits; HIT is a contact, a joint outside its
        limits or a value that is not finite, which the checker tells apart. None when the core
        does not know the model.
        """
        world, coal_collides = self.world, self.coal.collides
        verdict, F, I, free, near = checks.config_verdict, world.F, world.I, checks.FREE, checks.NEAR

        if not world.supported:
            return None

        def quick_free(q: np.ndarray) -> bool | None:
            state = verdict(F, I, q)
            if state == free:
                return True
            return (not coal_collides(q)) if state == near else None

        return quick_free

    def apply(self, change: SceneChange) -> None:
        """Follow a change of the model: coal's data, and the compiled world's rows and flags in place."""
        self.coal.apply(change)
        m = self.model
        if change.structural:
            self.world = self._build()
        else:
            moved = set(change.moved)
            if change.carried_shape is not None:
                moved.add(m.carried.gid)
            for gid in sorted(moved):
                self.world.set_object(gid, m.geometry.geometryObjects[gid])
            self.world.set_active(m.active, m.enabled)
        self.collides = self._make_collides()
        self.quick_free = self._make_quick_free()

    def collide_rows(self, Q: np.ndarray) -> np.ndarray:
        """Which rows of ``Q`` (N, 5) collide: the core's verdicts, coal's for the rows it leaves."""
        if self.n_threads > 1 or not self.world.supported:
            return self.coal.collide_rows(Q)
        if Q.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        state = checks.configs_state(self.world.F, self.world.I, np.ascontiguousarray(Q, dtype=np.float64))
        hit = state == checks.HIT
        near = np.flatnonzero(state == checks.NEAR)
        if near.size:
            collides = self.coal.collides
            hit[near] = np.fromiter((collides(q) for q in Q[near]), dtype=bool, count=near.size)
        return hit

    def edge(self, Q: np.ndarray) -> tuple[bool, int]:
        """Whether every row of ``Q`` (N, 5) is free, and how many were checked (in order, to the first collision)."""
        if self.n_threads > 1 or not self.world.supported:
            return self.coal.edge(Q)
        Q = np.ascontiguousarray(Q, dtype=np.float64)
        F, I, collides = self.world.F, self.world.I, self.coal.collides
        start = 0
        while start < Q.shape[0]:
            k, state = checks.rows_until_blocked(F, I, Q, start)
            if k == Q.shape[0]:
                return True, k
            if state == checks.HIT or collides(Q[k]):
                return False, k + 1
            start = k + 1
        return True, Q.shape[0]

    def first_colliding_sample(self, W: np.ndarray, counts: np.ndarray) -> int | None:
        """The index of the first colliding sample of the polyline ``W`` (m >= 2, 5), or the sample count.

        The samples are those of a dense check (``W[0]``, then segment ``i``'s ``counts[i]``
        samples, :meth:`~rx200_opt.collision.compiled_world.CompiledWorld.path_first_blocked`),
        certified by intervals on the core; coal decides each sample the core leaves NEAR, so the
        answer is that of checking every sample. None: this backend checks samples one by one
        (``n_threads > 1``, or a model the core does not know).
        """
        if self.n_threads > 1 or not self.world.supported:
            return None
        offsets = np.concatenate(([1], 1 + np.cumsum(counts)))  # the index of each segment's sample 1
        last = W.shape[0] - 1
        seg = k = 0
        while True:
            seg, k, state = self.world.path_first_blocked(W, counts, seg, k)
            if seg == last:
                return int(offsets[-1])
            index = 0 if seg == k == 0 else int(offsets[seg]) + k - 1
            if state == checks.HIT:
                return index
            q = W[seg] + (k / int(counts[seg])) * (W[seg + 1] - W[seg])  # as interpolate() forms it
            if self.coal.collides(q):
                return index
            k += 1
