"""The collision checker: one object that validates, follows the scene, counts, and delegates.

:class:`CollisionChecker` is the public face of the collision stage. It checks its arguments and the
joint limits, keeps its :class:`~rx200_opt.collision.model.CollisionModel` in line with the scene and
the exclusions, counts the configurations it checks, gives each thread its own copy of the scratch
data, and hands the rest to its parts: the verdicts (free, collide, edges) to a verdict backend
(:class:`~rx200_opt.collision.compiled_verdicts.CompiledVerdicts` by default: the compiled core, with
coal for what it leaves undecided; :class:`~rx200_opt.collision.verdicts.CoalVerdicts` or any
:class:`~rx200_opt.collision.verdicts.VerdictBackend` through ``verdicts``), the named contacts to
:class:`~rx200_opt.collision.verdicts.NamedContacts`, and the distances to
:class:`~rx200_opt.collision.distances.Distances`.
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from rx200_opt.collision.distances import Distances, as_groups
from rx200_opt.collision.limits import JointLimits
from rx200_opt.collision.model import ALLOWED_COLLISIONS, CollisionModel, exclusion_names
from rx200_opt.collision.verdicts import (
    MAX_EDGE_SAMPLES,
    NamedContacts,
    VerdictBackend,
    as_path_samples,
    edge_samples,
)
from rx200_opt.errors import InputError
from rx200_opt.inputs import as_configurations, as_count, as_scalar
from rx200_opt.robot import Robot
from rx200_opt.scene import Scene

__all__ = ["MAX_EDGE_SAMPLES", "SCREEN_FROM", "CollisionChecker", "VerdictFactory", "compiled_verdicts"]

#: From this batch size on, ``are_free`` on one thread tests the joint limits in one numpy pass, not
#: per row, and has the verdict backend screen the rows before coal checks the rest (smaller batches,
#: such as the planners' first motion-check steps, cost more screened: the call's own overhead).
SCREEN_FROM = 32

#: Makes a verdict backend for a geometry model, a margin [m] and a number of threads.
VerdictFactory = Callable[[CollisionModel, float, int], VerdictBackend]

#: The calling thread's id (bound once: it is read on every query).
_thread_id = threading.get_ident

#: The dtype of a configuration the checks take without a copy (compared by identity: the cheap test).
_FLOAT64 = np.dtype(np.float64)


def _one(nq: int, q: npt.ArrayLike, name: str = "q") -> np.ndarray:
    """One configuration (nq,) as a float64 array (the common case: no copy), an InputError otherwise."""
    if (
        type(q) is np.ndarray
        and q.shape == (nq,)
        and q.dtype == np.float64
        and q.flags.c_contiguous
        and math.isfinite(sum(q.tolist()))  # NaN or inf anywhere makes the sum non-finite
    ):
        return q
    Q, batch = as_configurations(q, nq, name)
    if batch:
        raise InputError(f"{name} must be one configuration of shape ({nq},), got shape {Q.shape}")
    return Q[0]


def compiled_verdicts(model: CollisionModel, margin: float, n_threads: int) -> VerdictBackend:
    """The default verdict backend: :class:`~rx200_opt.collision.compiled_verdicts.CompiledVerdicts`."""
    from rx200_opt.collision.compiled_verdicts import CompiledVerdicts  # numba, on first use

    return CompiledVerdicts(model, margin, n_threads)


def _checked_arguments(
    robot: Robot, scene: Scene | None, margin: float, n_threads: int | None, verdicts: VerdictFactory | None
) -> tuple[Scene, float, int]:
    """The checker's arguments checked: the scene (a new empty one for None), the margin [m], the thread count."""
    if not isinstance(robot, Robot):
        raise InputError(f"robot must be a rx200_opt.Robot, got {type(robot).__name__}")
    scene = Scene() if scene is None else scene
    if not isinstance(scene, Scene):
        raise InputError(f"scene must be a rx200_opt.Scene, got {type(scene).__name__}")
    margin = as_scalar(margin, "margin", nonnegative=True, maximum=0.1, unit="m")
    n_threads = 1 if n_threads is None else as_count(n_threads, "n_threads", minimum=1, maximum=1024)
    if verdicts is not None and not callable(verdicts):
        raise InputError(f"verdicts must make a verdict backend from (model, margin, n_threads), got {verdicts!r}")
    return scene, margin, n_threads


def _per_thread(method: Callable) -> Callable:
    """Run ``method`` on the calling thread's checker: the checker itself in the thread that made it."""

    @functools.wraps(method)
    def wrapper(self: CollisionChecker, *args, **kwargs):
        return method(self if _thread_id() == self._owner else self._for_thread(), *args, **kwargs)

    return wrapper


class CollisionChecker:
    """Collision checks of RX-200 configurations in a :class:`~rx200_opt.scene.Scene`.

    The checker follows the scene: before each query it compares :attr:`Scene.version` with the one
    it last saw and moves, parks or activates its block objects. Only a block of a size never seen
    before extends the geometry model (and remakes the cheap per-query data).

    A checker may be shared by threads: each other thread queries its own copy of the scratch data
    (built on its first query), and exclusions and :attr:`n_checks` belong to the thread that made
    them (``docs/collision.md``, "Threads").

    Args:
        robot: The robot model (its URDF's collision primitives are used).
        scene: The scene to check against; a new empty :class:`Scene` when None.
        margin: Safety margin on every checked pair [m]: a pair closer than this collides.
        n_threads: Threads for batched queries (:meth:`are_free`, :meth:`edge_is_free`). One (the
            default) loops over the single-query broadphase and stops an edge at its first
            collision; more use Pinocchio's parallel pool, faster on idle cores.
        allowed: Robot link pairs never checked (see :data:`~rx200_opt.collision.model.ALLOWED_COLLISIONS`).
        verdicts: Makes the verdict backend from ``(model, margin, n_threads)``; None for
            :class:`~rx200_opt.collision.compiled_verdicts.CompiledVerdicts` (:func:`compiled_verdicts`),
            ``CoalVerdicts`` for coal alone.

    Attributes:
        robot: The robot.
        scene: The scene.
        margin: The safety margin [m].
        n_checks: Configurations checked so far (single, batched and edge samples); planners read
            it for statistics and may reset it.
        allowed_pairs: The allowed link pairs, as sets of two names.

    Example:
        >>> checker = CollisionChecker(Robot(), Scene.packaged("swap"))
        >>> checker.is_free(np.zeros(5))
        True
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene | None = None,
        margin: float = 0.005,
        n_threads: int | None = None,
        allowed: Iterable[tuple[str, ...]] = ALLOWED_COLLISIONS,
        verdicts: VerdictFactory | None = None,
    ) -> None:
        scene, margin, n_threads = _checked_arguments(robot, scene, margin, n_threads, verdicts)
        self.robot, self.scene, self.margin, self.n_threads = robot, scene, margin, n_threads
        self.n_checks = 0
        self._owner = threading.get_ident()
        self._local = threading.local()
        self._nq, self._shape = robot.nq, (robot.nq,)
        self._limits = JointLimits(robot)
        self._in_limits, self._rows_in_limits = self._limits.contains, self._limits.rows_within
        self._excluded: frozenset[str] = frozenset()
        self._model = CollisionModel(robot, allowed)
        self.allowed_pairs = self._model.allowed_pairs
        self._verdict_factory = verdicts
        self._verdicts: VerdictBackend = (compiled_verdicts if verdicts is None else verdicts)(
            self._model, margin, n_threads
        )
        self._contacts = NamedContacts(self._model, margin)
        self._distances = Distances(self._model)
        self._collides = self._verdicts.collides
        self._quick_free = getattr(self._verdicts, "quick_free", None)
        self._stamp: tuple[int, int, frozenset[str]] | None = None
        self._sync()

    def _for_thread(self) -> CollisionChecker:
        """The calling thread's own checker (built on its first query; see the class docstring)."""
        local = self._local
        checker = getattr(local, "checker", None)
        if checker is None:
            checker = CollisionChecker(self.robot, self.scene, self.margin, self.n_threads,
                                       self._model.allowed_entries, self._verdict_factory)  # fmt: skip
            local.checker = checker
        return checker

    def for_this_thread(self) -> CollisionChecker:
        """The checker the calling thread queries: this one in the thread that made it, else that thread's copy."""
        return self if _thread_id() == self._owner else self._for_thread()

    # ------------------------------------------------------------------ following the scene
    def _sync(self) -> None:
        """Bring the model, then every part, in line with the scene and the exclusions."""
        change = self._model.sync(self.scene, self._excluded)
        self._stamp = self._model.stamp
        if change is None:
            return
        self._verdicts.apply(change)
        self._contacts.apply(change)
        self._distances.apply(change)
        self._collides = self._verdicts.collides
        self._quick_free = getattr(self._verdicts, "quick_free", None)

    def _fresh(self) -> None:
        """Sync with the scene when it (or the exclusions) changed since the last query."""
        stamp = self._stamp
        scene = self.scene
        if stamp is None or stamp[1] != scene.version or stamp[0] != id(scene) or stamp[2] is not self._excluded:
            self._sync()

    @_per_thread
    @contextmanager
    def excluding(self, *names: str) -> Iterator[CollisionChecker]:
        """Leave the named blocks out of every check inside a ``with`` block.

        For the motion that grasps a block (``with checker.excluding("red_1"): ...``), or that lifts
        or sets down the carried one (its name excludes it from the board and the blocks).

        Raises:
            SceneError: A name that is neither a resting nor the carried block.
        """
        previous = self._excluded
        self.set_excluded((*previous, *names))
        try:
            yield self
        finally:
            self._excluded = previous

    @_per_thread
    def set_excluded(self, names: Iterable[str]) -> None:
        """Exclude the named blocks from every check until changed (an empty list includes all again).

        Raises:
            InputError: A name that is not a string.
            SceneError: A name that is neither a resting nor the carried block.
        """
        names = exclusion_names(self.scene, names)
        self._excluded = names

    @property
    @_per_thread
    def excluded(self) -> frozenset[str]:
        """Names of the blocks currently left out of the checks."""
        return self._excluded

    @_per_thread
    def exclude_as(self, other: CollisionChecker) -> None:
        """Leave out exactly the blocks ``other`` leaves out in the calling thread, until changed.

        For a checker made as a twin of ``other`` (the same scene, another margin): ``other``
        checked the names when it excluded them, so they are not checked again, and the twin
        follows the scene only when the exclusions change.
        """
        self._excluded = other.excluded

    # ------------------------------------------------------------------ verdicts
    def is_free(self, q: npt.ArrayLike) -> bool:
        """Whether configuration ``q`` (5,) [rad] is within the joint limits and collides with nothing.

        Checks self-collision, the board, the blocks and the carried block, each pair with the margin.
        """
        if _thread_id() != self._owner:
            return self._for_thread().is_free(q)
        if not (type(q) is np.ndarray and q.dtype is _FLOAT64 and q.shape == self._shape and q.flags.c_contiguous):
            q = _one(self._nq, q)
        self.n_checks += 1
        stamp, scene = self._stamp, self.scene  # as _fresh(), without its call
        if stamp is None or stamp[1] != scene.version or stamp[0] != id(scene) or stamp[2] is not self._excluded:
            self._sync()
        quick = self._quick_free
        if quick is not None:  # a backend that tests the limits itself: the Python test only where it says no
            free = quick(q)
            if free is not None:
                return free
            self._in_limits(q)  # an InputError for NaN or inf
            return False
        if not self._in_limits(q):
            return False
        return not self._collides(q)

    @_per_thread
    def are_free(self, Q: npt.ArrayLike) -> np.ndarray:
        """:meth:`is_free` for every row of ``Q`` (N, 5) [rad], batched; returns (N,) bool."""
        if not (type(Q) is np.ndarray and Q.dtype == np.float64 and Q.ndim == 2 and Q.shape[1] == self._nq):
            Q, _ = as_configurations(Q, self._nq, "Q")
        Q = np.ascontiguousarray(Q)
        n = Q.shape[0]
        self.n_checks += n
        self._fresh()
        if self.n_threads == 1 and n < SCREEN_FROM:
            # the limits test per row also rejects NaN (with an InputError) without a numpy pass
            in_limits, collides = self._in_limits, self._collides
            return np.fromiter((in_limits(q) and not collides(q) for q in Q), dtype=bool, count=n)
        ok = self._rows_in_limits(Q)
        idx = np.flatnonzero(ok)
        ok[idx] = ~self._verdicts.collide_rows(Q[idx])
        return ok

    @_per_thread
    def edge_is_free(self, q0: npt.ArrayLike, q1: npt.ArrayLike, resolution: float = 0.01) -> bool:
        """Whether the straight joint-space motion from ``q0`` to ``q1`` is free.

        Samples the segment so that no joint moves more than ``resolution`` [rad] between samples,
        both ends included, and checks them in one batch (the ends first, then the inside coarse to
        fine: :func:`~rx200_opt.collision.verdicts.bisection_order`).
        """
        q0, q1 = _one(self._nq, q0, "q0"), _one(self._nq, q1, "q1")
        resolution = as_scalar(resolution, "resolution", positive=True, unit="rad")
        self._sync()
        # joint limits form a box, so both ends inside means the whole segment is inside
        if not (self._in_limits(q0, "q0") and self._in_limits(q1, "q1")):
            self.n_checks += 1
            return False
        free, checked = self._verdicts.edge(edge_samples(q0, q1, resolution))
        self.n_checks += checked
        return free

    @_per_thread
    def first_colliding_sample(self, waypoints: npt.ArrayLike, counts: npt.ArrayLike) -> int | None:
        """The index of the first sample of a dense path check that is not free, or the sample count.

        The samples: ``waypoints[0]``, then ``counts[i]`` samples on segment ``i``,
        ``W[i] + (j / counts[i])(W[i + 1] - W[i])`` for ``j = 1 .. counts[i]`` (those of
        :func:`rx200_opt.planning.checking.path_samples`). The compiled backend certifies runs of
        them by intervals (the answer is that of checking each); None when the verdict backend has
        no such check (then check the samples with :meth:`are_free`).

        Raises:
            InputError: Waypoints not (m >= 2, 5) finite, or counts not (m - 1,) whole numbers >= 1.
        """
        W, counts = as_path_samples(waypoints, counts, self._nq)
        first = getattr(self._verdicts, "first_colliding_sample", None)
        if first is None:
            return None
        self._fresh()
        index = first(W, counts)
        if index is not None:
            self.n_checks += min(index + 1, 1 + int(counts.sum()))
        return index

    @_per_thread
    def contacts(self, q: npt.ArrayLike) -> list[tuple[str, str]]:
        """The named pairs in collision at ``q`` (closer than the margin), for error messages.

        A joint outside its limits is listed as ``(joint, "joint limit")``. Empty exactly when
        :meth:`is_free` is True.
        """
        q = _one(self._nq, q)
        self._sync()
        return self._limits.violations(q) + self._contacts.named(q)

    # ------------------------------------------------------------------ distances
    @_per_thread
    def may_be_within(self, Q: npt.ArrayLike, within: float) -> np.ndarray:
        """Which rows of ``Q`` (S, 5) [rad] may have a checked pair closer than ``within`` [m]; (S,) bool.

        A False row certainly has none (the separating-axis bounds of
        :mod:`rx200_opt.collision.separation` put every pair beyond ``within``); the True rows have
        one or may have (:meth:`clearances_at` tells them apart). Joint limits are not part of it.
        """
        Q, _ = as_configurations(Q, self._nq, "Q")
        within = as_scalar(within, "within", unit="m")
        self._fresh()
        return ~self._model.screen().certainly_free(Q, within)

    def distance(self, q: npt.ArrayLike) -> float:
        """Signed minimum distance [m] over every checked pair at ``q`` (negative: penetration).

        Joint limits are not part of it, nor the margin: ``q`` in limits is free exactly when this
        exceeds :attr:`margin` (up to coal's tolerance).
        """
        return self.closest(q)[0]

    @_per_thread
    def closest(self, q: npt.ArrayLike) -> tuple[float, tuple[str, str]]:
        """The signed minimum distance [m] at ``q`` and the pair of names it belongs to."""
        q = _one(self._nq, q)
        self._sync()
        d, k = self._distances.closest(q)
        return d, (("", "") if k < 0 else self._model.pair_name(k))

    @_per_thread
    def clearances(
        self, q: npt.ArrayLike, within: float, pairs: npt.ArrayLike | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The checked pairs closer than ``within`` at ``q``: signed distances and their joint gradients.

        See :mod:`rx200_opt.collision.distances` for the linearisation. Joint limits and the margin
        are not part of it.

        Args:
            q: Configuration (5,) [rad].
            within: Report the pairs whose signed distance is below this [m].
            pairs: Indices of the pairs to compute (into :meth:`checked_pairs`'s model order, as
                returned here; inactive ones are skipped); None for every active pair (screen with
                a broadphase check first: every pair's narrowphase is slow).

        Returns:
            ``(d, G, idx)``: distances (k,) [m], gradients (k, 5) [m/rad] and the pairs' indices
            (k,); :meth:`pair_names` names them.
        """
        q = _one(self._nq, q)
        within = as_scalar(within, "within", unit="m")
        self._sync()
        idx = None if pairs is None else self._model.pair_indices(pairs)
        return self._distances.clearances(q, within, idx)

    @_per_thread
    def clearances_at(
        self,
        Q: npt.ArrayLike,
        within: float,
        pairs: npt.ArrayLike | None = None,
        groups: npt.ArrayLike | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`clearances` at every row of ``Q`` (S, 5) [rad] in one call, the rows' results concatenated.

        The same results, with one validation and the gradients of every row at once. With every
        pair (``pairs`` None), coal computes at each row only the pairs the separating-axis bounds
        (:mod:`rx200_opt.collision.separation`) leave within ``within``: the same results.

        Args:
            Q: Configurations (S, 5) [rad].
            within: Report the pairs whose signed distance is below this [m].
            pairs: Pair indices to compute at every row (as :meth:`clearances`); None for every
                active pair.
            groups: A label (S,) of integers per row, or None. Given, only the closest row of each
                pair within a group is returned (the earliest on a tie): one linearised constraint
                per pair and span of a trajectory (rows found farther by their bounds are skipped:
                :func:`~rx200_opt.collision.distances.nearest_first`).

        Returns:
            ``(d, G, idx, row)``: distances (k,) [m], gradients (k, 5) [m/rad], the pairs' indices
            (k,) and the row of ``Q`` each belongs to (k,), ordered by row.
        """
        Q, _ = as_configurations(Q, self._nq, "Q")
        within = as_scalar(within, "within", unit="m")
        groups = as_groups(groups, Q.shape[0])
        self._sync()
        idx = None if pairs is None else self._model.pair_indices(pairs)
        return self._distances.clearances_at(Q, within, idx, groups)

    @_per_thread
    def lever_arms(self) -> np.ndarray:
        """Per joint, a bound [m] on how far from its axis any checked point it moves can be, in any configuration.

        The robot's collision shapes and the carried block (when checked): moving the joints by ``dq``
        changes no checked pair's distance by more than ``sum_j |dq_j| * lever_arms()[j]``.

        Returns:
            (5,) [m], in joint order.
        """
        self._sync()
        return self._model.lever_arms()  # computed once per scene, carried block and exclusions

    @_per_thread
    def pair_names(self, idx: npt.ArrayLike) -> list[tuple[str, str]]:
        """The names of pairs by index (as :meth:`clearances` returns them)."""
        self._sync()
        return self._model.pair_names(idx)

    @_per_thread
    def checked_pairs(self) -> list[tuple[str, str]]:
        """Every pair of names checked now (robot links, ``"board"``, blocks), in model order."""
        self._sync()
        return self._model.active_pair_names()

    def grasp_offset(self, q: npt.ArrayLike, name: str) -> np.ndarray:
        """Pose of resting block ``name`` in the ``ee_grasp`` frame at ``q`` (4, 4), for :meth:`Scene.attach`."""
        block = self.scene.block(name)
        T_world_grasp = self.robot.fk(_one(self._nq, q))
        return np.linalg.solve(T_world_grasp, block.pose)

    @_per_thread
    def compiled_world(self):
        """The compiled core's :class:`~rx200_opt.collision.compiled_world.CompiledWorld`, as the scene is now.

        What the compiled planners plan on; the scene's changes reach it in place.

        Raises:
            InputError: The checker's verdict backend is not the compiled one (``verdicts`` given).
        """
        self._fresh()
        world = getattr(self._verdicts, "world", None)
        if world is None:
            raise InputError("this checker's verdict backend has no compiled world; make it with the default verdicts")
        return world

    @property
    @_per_thread
    def collision_model(self) -> CollisionModel:
        """The geometry model as the scene is now: shapes, pairs and their activations (read, do not modify)."""
        self._sync()
        return self._model

    @property
    @_per_thread
    def geometry_model(self) -> pin.GeometryModel:
        """The Pinocchio geometry model (for visualisation; do not modify)."""
        self._sync()
        return self._model.geometry

    def __repr__(self) -> str:
        return (
            f"CollisionChecker({len(self.scene.blocks)} blocks, carried={self.scene.carried is not None}, "
            f"margin={self.margin} m, {int(self._model.active.sum())} pairs)"
        )
