"""The compiled collision core's world: a checker's geometry as the two arrays its kernels read.

:class:`CompiledWorld` packs a Pinocchio model's revolute chain and a geometry model's boxes and
cylinders (the URDF's collision primitives, the carried block, the board, the blocks) with the
checked pairs into the arrays of :mod:`rx200_opt.collision.layout`, and answers through the kernels of
:mod:`rx200_opt.collision.compiled_checks`. It is the compiled side of
:class:`~rx200_opt.collision.CollisionChecker`: every verdict it gives (free, or in contact) is
coal's, and a configuration with a pair near the margin is reported as such for coal to decide.

The scene's changes reach it in place: a block moved, parked or picked up rewrites that object's
row (:meth:`CompiledWorld.set_object`), a pair switched on or off its flag
(:meth:`CompiledWorld.set_active`); only a geometry model that grew needs a new one.

Every query validates its arrays here, at the Python boundary (shape, dtype, finiteness), before a
kernel reads them: the kernels do no bounds checks.
"""

from __future__ import annotations

import math
from typing import Any

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from rx200_opt.chain import revolute_chain
from rx200_opt.collision import compiled_checks as checks
from rx200_opt.collision.layout import (
    AABB,
    ACTIVE,
    ARMS,
    BOX,
    CYLINDER,
    EXT,
    H_CUSHION,
    H_G,
    H_LOWER,
    H_MARGIN,
    H_NJ,
    H_NMOVING,
    H_NPAIRS,
    H_NQ,
    H_NSELF,
    H_NSTATIC,
    H_UPPER,
    HEAD,
    J_AXIS,
    J_K,
    J_OR,
    J_PARENT,
    J_POS,
    J_SIGN,
    JOINT,
    KIND,
    LOCAL_P,
    LOCAL_R,
    MAX_NQ,
    OTHER,
    RHO,
    WIDTH,
    WORLD_P,
    WORLD_R,
)  # fmt: skip
from rx200_opt.errors import InputError

__all__ = ["CUSHION", "CompiledWorld"]

#: Clearance [m] beyond (or short of) the margin a pair must show for the core to decide it
#: without coal (coal's distance tolerances are far below it).
CUSHION = 1e-5


def _shape(geometry: Any) -> tuple[int, tuple[float, float, float], float]:
    """A coal shape's kind, extents and bounding-sphere radius about its centre [m]."""
    if isinstance(geometry, coal.Box):
        ex, ey, ez = (float(x) for x in geometry.halfSide)
        return BOX, (ex, ey, ez), math.sqrt(ex * ex + ey * ey + ez * ez)
    if isinstance(geometry, coal.Cylinder):
        r, h = float(geometry.radius), float(geometry.halfLength)
        return CYLINDER, (r, h, 0.0), math.hypot(r, h)
    return OTHER, (0.0, 0.0, 0.0), math.inf


def _coordinate_axis(K: np.ndarray, axis: np.ndarray) -> tuple[int, float]:
    """``(k, sign)`` when a joint turns about coordinate axis ``k`` with no rotation in its placement, else ``(-1, 0)``.

    Exactly: ``K`` (3, 3, 3) is then ``(I, W, W^2)`` of the axis ``sign e_k``, so that turning two
    columns of the parent's rotation gives the same numbers as the product with ``K0 + s K1 + t K2``.
    """
    k = int(np.argmax(np.abs(axis)))
    sign = float(axis[k])
    unit = np.zeros(3)
    unit[k] = sign
    if abs(sign) != 1.0 or not np.array_equal(axis, unit):
        return -1, 0.0
    W = np.array([[0.0, -unit[2], unit[1]], [unit[2], 0.0, -unit[0]], [-unit[1], unit[0], 0.0]])
    if not (np.array_equal(K[0], np.eye(3)) and np.array_equal(K[1], W) and np.array_equal(K[2], W @ W)):
        return -1, 0.0
    return k, sign


def _half_extents(kind: int, ext: tuple[float, float, float], rho: float, R: np.ndarray) -> np.ndarray:
    """A shape's half extents [m] along the world axes (rotation ``R``): its support radius along each."""
    if kind == BOX:
        return np.abs(R) @ np.asarray(ext)
    if kind == CYLINDER:
        axis = np.abs(R[:, 2])  # the support radius along u: h |a . u| + r sqrt(1 - (a . u)^2)
        return ext[1] * axis + ext[0] * np.sqrt(np.maximum(0.0, 1.0 - axis * axis))
    return np.full(3, rho)


class CompiledWorld:
    """A geometry model and its checked pairs, packed for the compiled kernels.

    Args:
        model: Pinocchio's model of the arm (every joint a one-degree-of-freedom revolute one, in
            order: joint ``j`` moves ``q[j - 1]``).
        geometry: The geometry model; its moving objects (on a joint other than the universe)
            first, ``n_moving`` of them.
        pairs: The checked pairs (P, 2), indices of ``geometry``'s objects.
        active: Which pairs are checked now (P,).
        margin: A pair closer than this collides [m].
        lower: Lower joint limits (nq,) [rad].
        upper: Upper joint limits (nq,) [rad].

    Attributes:
        supported: False when the model or a shape is one the kernels do not know (then every
            query answers :data:`~rx200_opt.collision.compiled_checks.NEAR`: coal decides).
        nq: Joints.
    """

    def __init__(self, model: pin.Model, geometry: pin.GeometryModel, pairs: np.ndarray, active: np.ndarray,
                 margin: float, lower: np.ndarray, upper: np.ndarray) -> None:  # fmt: skip
        chain = revolute_chain(model)
        self._model = model
        nj, G, nq = model.njoints, geometry.ngeoms, model.nq
        self.nq = nq
        joints = np.array([o.parentJoint for o in geometry.geometryObjects], dtype=np.int64)
        # the kernels' rows: the moving objects first (their world placements change with q)
        self._perm = np.concatenate([np.flatnonzero(joints != 0), np.flatnonzero(joints == 0)])
        self._row = np.empty(G, dtype=np.int64)
        self._row[self._perm] = np.arange(G)
        moving = int((joints != 0).sum())
        kinds_known = all(_shape(o.geometry)[0] != OTHER for o in geometry.geometryObjects)
        self.supported = bool(chain.supported and nq <= MAX_NQ and kinds_known)
        F = np.zeros((1 + nj + G, WIDTH))
        F[HEAD, [H_NJ, H_G, H_NQ, H_NMOVING, H_MARGIN, H_CUSHION]] = (nj, G, nq, moving, margin, CUSHION)
        F[HEAD, H_LOWER : H_LOWER + nq], F[HEAD, H_UPPER : H_UPPER + nq] = lower, upper
        for j in range(nj):
            F[1 + j, J_K : J_K + 27] = chain.K[j].ravel()
            F[1 + j, J_POS : J_POS + 3] = chain.placement[j]
            F[1 + j, J_PARENT] = chain.parent[j]
            F[1 + j, J_AXIS], F[1 + j, J_SIGN] = _coordinate_axis(chain.K[j], chain.axis[j])
        F[1, J_OR : J_OR + 9] = np.eye(3).ravel()  # the universe
        self.F = F
        self._base = 1 + nj
        for g, obj in enumerate(geometry.geometryObjects):
            self.set_object(g, obj)
        rows = self._row[np.asarray(pairs, dtype=np.int64).reshape(-1, 2)]
        self._order, self.I = self._pair_rows(rows, joints[self._perm], G)
        F[HEAD, H_NPAIRS] = len(self._order)
        self.set_active(active)
        self._check()

    @staticmethod
    def _pair_rows(pairs: np.ndarray, joints: np.ndarray, G: int) -> tuple[np.ndarray, np.ndarray]:
        """The pairs in the kernels' order (pairs of two moving objects, then by static object) and ``I``."""
        pairs = pairs.copy()
        swap = (joints[pairs[:, 0]] == 0) & (joints[pairs[:, 1]] != 0)
        pairs[swap] = pairs[swap][:, ::-1]  # the static object second
        static_b = joints[pairs[:, 1]] == 0
        order = np.lexsort((np.arange(len(pairs)), np.where(static_b, pairs[:, 1], -1)))
        rows = pairs[order]
        statics = np.unique(rows[static_b[order], 1])
        I = np.zeros((len(rows) + len(statics), 3), dtype=np.int64)
        I[: len(rows), :2] = rows
        n_self = int((~static_b).sum())
        for s, b in enumerate(statics.tolist()):
            idx = np.flatnonzero(rows[:, 1] == b)
            idx = idx[idx >= n_self]
            I[len(rows) + s] = (b, idx[0], idx[-1] + 1)
        return order, I

    def _finish_counts(self) -> None:
        n_pairs = len(self._order)
        self.F[HEAD, H_NSELF] = int(np.sum(self.I[:n_pairs, 1] < self.F[HEAD, H_NMOVING]))
        self.F[HEAD, H_NSTATIC] = len(self.I) - n_pairs

    def _check(self) -> None:
        """The arrays' shapes and dtypes, as the kernels read them (their one check)."""
        self._finish_counts()
        F, I = self.F, self.I
        nj, G = int(F[HEAD, H_NJ]), int(F[HEAD, H_G])
        n_pairs = int(F[HEAD, H_NPAIRS])
        ok = (
            F.dtype == np.float64 and F.flags.c_contiguous and F.shape == (1 + nj + G, WIDTH)
            and I.dtype == np.int64 and I.flags.c_contiguous and I.ndim == 2 and I.shape[1] == 3
            and I.shape[0] == n_pairs + int(F[HEAD, H_NSTATIC])
            and (I.shape[0] == 0 or (I[:n_pairs, :2].min(initial=0) >= 0 and I[:n_pairs, :2].max(initial=0) < G))
        )  # fmt: skip
        if not ok:
            raise RuntimeError("internal: the compiled world's arrays do not match their layout")

    def set_object(self, g: int, obj: pin.GeometryObject) -> None:
        """Write object ``g``'s shape, placement and lever arms from ``obj`` (its row only)."""
        F, o = self.F, self._base + int(self._row[g])
        kind, ext, rho = _shape(obj.geometry)
        M = obj.placement
        F[o, LOCAL_R : LOCAL_R + 9] = np.asarray(M.rotation).ravel()
        F[o, LOCAL_P : LOCAL_P + 3] = M.translation
        F[o, KIND], F[o, JOINT], F[o, EXT : EXT + 3], F[o, RHO] = kind, obj.parentJoint, ext, rho
        if obj.parentJoint == 0:
            F[o, WORLD_R : WORLD_R + 9] = F[o, LOCAL_R : LOCAL_R + 9]
            F[o, WORLD_P : WORLD_P + 3] = M.translation
            F[o, AABB : AABB + 3] = _half_extents(kind, ext, rho, np.asarray(M.rotation))
        else:
            F[o, ARMS : ARMS + self.nq] = self._arms(int(obj.parentJoint), float(np.linalg.norm(M.translation)) + rho)

    def _arms(self, joint: int, reach: float) -> np.ndarray:
        """Per joint, how far from its axis a point within ``reach`` [m] of joint ``joint``'s origin can be."""
        model = self._model
        out = np.zeros(self.nq)
        for j in model.supports[joint]:
            if j == 0:
                continue
            length, i = 0.0, joint
            while i != j:  # the offsets from joint j down to the object's joint
                length += float(np.linalg.norm(model.jointPlacements[i].translation))
                i = model.parents[i]
            out[model.joints[j].idx_q] = length + reach
        return out

    def set_active(self, active: npt.ArrayLike, enabled: npt.ArrayLike | None = None) -> None:
        """Which pairs (P,) (in the order given at construction) are checked, and which objects (G,) take part."""
        active = np.asarray(active, dtype=bool).reshape(-1)
        n_pairs = len(self._order)
        if active.shape != (n_pairs,):
            raise InputError(f"active must be one flag per pair ({n_pairs},), got shape {active.shape}")
        self.I[:n_pairs, 2] = active[self._order]
        G = int(self.F[HEAD, H_G])
        on = np.zeros(G, dtype=bool)
        rows = self.I[:n_pairs]
        on[rows[rows[:, 2] != 0, 0]] = True
        on[rows[rows[:, 2] != 0, 1]] = True
        if enabled is not None:
            on &= np.asarray(enabled, dtype=bool).reshape(G)[self._perm]
        self.F[self._base : self._base + G, ACTIVE] = on

    # ------------------------------------------------------------------ queries
    def _q(self, q: npt.ArrayLike, name: str = "q") -> np.ndarray:
        """One configuration (nq,) float64, finite, as the kernels read it."""
        if not (type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (self.nq,) and q.flags.c_contiguous):
            q = np.ascontiguousarray(q, dtype=np.float64)
            if q.shape != (self.nq,):
                raise InputError(f"{name} must be one configuration ({self.nq},) [rad], got shape {q.shape}")
        if not math.isfinite(sum(q.tolist())):
            raise InputError(f"{name} must be finite [rad], got {q.tolist()}")
        return q

    def state(self, q: npt.ArrayLike) -> int:
        """The verdict at ``q`` (nq,) [rad]: FREE, NEAR or HIT (:mod:`rx200_opt.collision.compiled_checks`)."""
        q = self._q(q)
        if not self.supported:
            return checks.NEAR
        return checks.config_verdict(self.F, self.I, q)

    def states(self, Q: npt.ArrayLike) -> np.ndarray:
        """The verdicts (S,) int8 at every row of ``Q`` (S, nq) [rad]."""
        Q = np.ascontiguousarray(Q, dtype=np.float64)
        if Q.ndim != 2 or Q.shape[1] != self.nq:
            raise InputError(f"Q must be configurations (S, {self.nq}) [rad], got shape {Q.shape}")
        if not np.isfinite(Q).all():
            raise InputError("Q must be finite [rad]; it holds NaN or inf")
        if not self.supported:
            return np.full(Q.shape[0], checks.NEAR, dtype=np.int8)
        return checks.configs_state(self.F, self.I, Q)

    def edge(self, q0: npt.ArrayLike, q1: npt.ArrayLike, n: int, first: int = 1,
             stop_at_any: bool = True) -> tuple[int, int, int]:  # fmt: skip
        """Samples ``first .. n`` of ``q0 + (k / n)(q1 - q0)``: the first blocked (``n + 1``: none), checks, verdict.

        With ``stop_at_any`` the blocked sample returned is one of them, not necessarily the first.
        """
        q0, q1 = self._q(q0, "q0"), self._q(q1, "q1")
        if not (isinstance(n, int) and 1 <= n < 2**40 and first in (0, 1)):
            raise InputError(f"n must be a whole number of samples >= 1 and first 0 or 1, got n={n!r}, first={first!r}")
        if not self.supported:
            return first, 0, checks.NEAR
        k, c, st = checks.edge_first_blocked(self.F, self.I, q0, q1, n, first, bool(stop_at_any))
        return int(k), int(c), int(st)

    def walk(self, q0: npt.ArrayLike, q1: npt.ArrayLike, step: float, resolution: float) -> tuple[int, int, int]:
        """How many nodes of the walk ``q0 -> q1`` (nodes every ``step``, samples every ``resolution`` [rad]) are free.

        As :meth:`rx200_opt.planning.checking.MotionChecker.advance`: the nodes up to the first
        blocked sample. Returns ``(nodes free, checks, the blocking verdict)``.
        """
        q0, q1 = self._q(q0, "q0"), self._q(q1, "q1")
        d = float(np.linalg.norm(q1 - q0))
        if d < 1e-12:
            return 0, 0, checks.FREE
        n = max(1, math.ceil(d / step - 1e-9))
        ps = max(1, math.ceil(step / resolution - 1e-9))
        if not self.supported:
            return 0, 0, checks.NEAR
        k, c, st = checks.walk_first_blocked(self.F, self.I, q0, q1, n, step / d, ps)
        return (int(k) - 1) // ps if k <= n * ps else n, int(c), int(st)

    def path_first_blocked(self, W: np.ndarray, counts: np.ndarray, seg: int = 0, k: int = 0) -> tuple[int, int, int]:
        """The first NEAR or HIT sample of the polyline ``W`` (m >= 2, nq) [rad] from sample ``k`` of segment ``seg``.

        Segment ``i`` has ``counts[i]`` samples (:func:`~rx200_opt.collision.compiled_checks.path_first_blocked`);
        sample 0 of segment 0 is ``W[0]``. Returns ``(segment, sample, verdict)``, segment ``m - 1``
        when every sample is free.
        """
        W = np.ascontiguousarray(W, dtype=np.float64)
        counts = np.ascontiguousarray(counts, dtype=np.int64)
        m = W.shape[0] if W.ndim == 2 else 0
        if not (W.ndim == 2 and W.shape[1] == self.nq and m >= 2 and counts.shape == (m - 1,)):
            raise InputError(f"W must be a polyline (m >= 2, {self.nq}) with counts (m - 1,), got shapes "
                             f"{W.shape} and {counts.shape}")  # fmt: skip
        if not np.isfinite(W).all() or counts.min() < 1:
            raise InputError("W must be finite [rad] and every segment must have at least one sample")
        if not (isinstance(seg, int) and isinstance(k, int) and 0 <= seg <= m - 2 and k >= 0):
            raise InputError(f"seg must be a segment of W and k >= 0, got seg={seg!r}, k={k!r}")
        if not self.supported:
            return seg, k, checks.NEAR
        s, j, state, _ = checks.path_first_blocked(self.F, self.I, W, counts, seg, k)
        return int(s), int(j), int(state)
