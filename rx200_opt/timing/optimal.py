"""The trajectory optimiser: collision-aware, time-optimal, jerk-limited B-spline trajectories by SQP.

:func:`optimise` shapes and times a path together. The decision variables are the control points
of a uniform cubic B-spline (:mod:`rx200_opt.timing.bspline`) with ``N`` spans and its span
duration ``h`` (the duration is ``N h``); three equal control points at each end make the start and
the goal rests. Each iteration solves one quadratic programme (sequential convex programming):

- objective: the duration ``N h``, a small smoothness term (the squared second differences of the
  control points, relative to the seed's) and a proximal term that keeps the step small;
- joint range: bounds on the control points (the curve lies in their convex hull);
- velocity ``|P_{k+1} - P_k| <= v h`` (linear in ``(P, h)``, the hull of the velocity curve);
  acceleration ``|Delta^2 P| <= a h^2`` and jerk ``|Delta^3 P| <= j h^3`` (exact at the knots), with
  ``h^2`` and ``h^3`` replaced by their tangents at the current ``h``. Both are convex, so the
  tangents lie below them: every solution of the programme is within the true limits (an inner
  convex approximation), and the limits hold without a line search;
- collisions: the signed distances of the pairs within :data:`ACTIVATION` of each other at the
  current iterate, at each pair's closest sample in each span (coal, through
  :meth:`~rx200_opt.collision.CollisionChecker.clearances_at`, by branch and bound), with
  their gradients from Pinocchio's Jacobians, linearised at samples along the spline
  (``d + g . (q(P) - q_k) >= margin + BUFFER``), softened by one shared slack with a large weight
  so that the programme is always feasible;
- task constraints (:class:`KeepToolTilt`, :class:`StraightToolLine`) and any other
  :class:`LinearisedConstraint` (the hook for torque limits with a payload): rows linear in the
  variables, re-linearised every iteration;
- a trust region on the control points; a step that collides is tried at half its length before
  it is rejected.

The seed is the planner's path timed through its waypoints (the blend search's timing; the caller
gives it without collision checks, which the optimiser makes itself), fitted by least squares.
Each new iterate takes the shortest span its control points allow (the programme's own ``h`` is
longer where the tangents lie below ``h^2`` and ``h^3``). An iterate counts as
collision-free when every sample along it clears the margin; the fastest such iterate is rescaled
in time so that the spline meets the limits exactly (its velocity's true maximum per span, not the
hull's bound; the programme's solver tolerance aside), converted exactly to a
:class:`~rx200_opt.timing.trajectory.Trajectory` (piecewise constant jerk) and validated with
``certify=True`` (the motion between the validator's samples proven free too). Where validation
finds it colliding between the optimiser's samples, the iterations go on from it with finer
samples (:data:`REPAIR_ITERATIONS`), and the fastest free iterates are tried in turn. Whatever fails
raises :class:`OptimiserError`; the caller (:func:`~rx200_opt.timing.path_timing.time_path`) then
falls back to the blended timing and says so in the trajectory's ``stats``.

The quadratic programmes are solved with PIQP's sparse proximal interior-point solver
(``docs/timing.md`` says why).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from rx200_opt.errors import InputError, TrajectoryError
from rx200_opt.robot import Robot
from rx200_opt.timing import bspline
from rx200_opt.timing.blend import time_blended
from rx200_opt.timing.limits import Limits
from rx200_opt.timing.torques import DYNAMIC_KINDS, time_scale
from rx200_opt.timing.trajectory import Trajectory
from rx200_opt.timing.validation import validate

if TYPE_CHECKING:
    from rx200_opt.collision import CollisionChecker

__all__ = [
    "ACTIVATION",
    "BUFFER",
    "MAX_ITERATIONS",
    "SPAN_TIME",
    "KeepToolTilt",
    "LinearisedConstraint",
    "OptimiserError",
    "SplineIterate",
    "StraightToolLine",
    "optimise",
    "tilt_axes",
    "time_optimal",
]

#: Span duration of the seed spline [s]: the seed's duration over this gives the number of spans.
SPAN_TIME = 0.06
#: Fewest and most spans.
MIN_SPANS, MAX_SPANS = 6, 32
#: Pairs closer than this [m] at a sample enter the programme as linearised distance constraints.
ACTIVATION = 0.03
#: Clearance asked for beyond the checker's margin at the samples [m] (samples are coarser than
#: the validation's, and the distances are linearised).
BUFFER = 0.0015
#: Largest joint motion between two collision samples along the spline [rad] (the validation
#: samples at 0.005 rad).
SAMPLE_STEP = 0.012
#: Velocity rows used to at least this fraction of their bound at the iterate enter the programme
#: at first (the others join when the solution breaks them); every acceleration and jerk row enters.
LIMIT_SCREEN = 0.3
#: Programmes solved per iteration at most (the first, then again with the limit rows it broke).
LIMIT_SOLVES = 4
#: Trust region on the control points per iteration [rad], and its bounds.
TRUST_REGION, MIN_TRUST_REGION = 0.25, 0.01
#: On a step that collides, try half of it before rejecting it.
LINE_SEARCH = True
#: Factor on the trust region after a rejected step.
REJECT_SHRINK = 0.5
#: Iterations at most.
MAX_ITERATIONS = 6
#: Stop when an iteration changes the duration by less than this fraction.
TOLERANCE = 5e-3
#: Weight of the smoothness term, relative to the seed's duration.
SMOOTHNESS = 0.002
#: Weight of the proximal term [s / rad^2].
PROXIMAL = 0.02
#: Tolerance of the quadratic programmes (PIQP's absolute tolerance; the limits are made exact
#: afterwards by a time scaling, the collisions are checked).
QP_TOLERANCE = 1e-7
#: Whether PIQP also checks the duality gap (off: the primal and dual residuals decide, in fewer
#: interior-point iterations; ``docs/timing.md``).
QP_GAP = False
#: Free iterates tried, fastest first, until one passes validation.
VALIDATION_TRIES = 3
#: Iterations more from the fastest free iterate when validation finds it colliding between the
#: samples, with samples this fraction of SAMPLE_STEP apart (finer than the validation's) and
#: this trust region [rad].
REPAIR_ITERATIONS, REPAIR_STEP, REPAIR_TRUST_REGION = 2, 1.0 / 3.0, 0.0625
#: Weight of the collision slack [s / m].
SLACK_WEIGHT = 1e3


class OptimiserError(TrajectoryError):
    """The optimiser found no valid trajectory (:func:`~rx200_opt.timing.path_timing.time_path` then falls back).

    Attributes:
        stats: The optimiser's statistics up to the failure (iterations, programmes solved).
        kind: The kind of the validation violation an iterate failed on ("collision", "torque", ...),
            or None.
    """

    def __init__(self, message: str, stats: dict[str, Any] | None = None, kind: str | None = None) -> None:
        super().__init__(message)
        self.stats = dict(stats or {})
        self.kind = kind


@dataclass
class SplineIterate:
    """The current iterate of the optimiser, for constraints to linearise at.

    The variables ``x`` of the programme are the free control points ``P[3:N]`` (row by row, the
    joints of one control point together) and then ``h``: ``x = (P_3, .., P_{N-1}, h)``.

    Attributes:
        P: All control points (N+3, n) [rad] (the first and last three fixed: the rests).
        h: Span duration [s].
        robot: The robot.
    """

    P: np.ndarray
    h: float
    robot: Robot

    @property
    def N(self) -> int:
        """Number of spans."""
        return self.P.shape[0] - 3

    @property
    def n_variables(self) -> int:
        """Number of variables of the programme: the free control points and ``h``."""
        return (self.N - 3) * self.P.shape[1] + 1

    def sample_times(self, step: float) -> tuple[np.ndarray, np.ndarray]:
        """Samples along the spline, no joint moving more than ``step`` between two: spans (S,) and local u (S,).

        On a span, dq/du is a quadratic B-spline of its three control-point differences (weights
        summing to one), so a joint moves at most ``max |P_k+1 - P_k|`` per unit of u there; each
        span gets that over ``step`` samples, evenly in u (a tighter bound than the spread of the
        span's four control points, so fewer samples).
        """
        P, N = self.P, self.N
        dP = np.abs(np.diff(P, axis=0)).max(axis=1)  # (N+2,)
        rate = np.maximum(np.maximum(dP[:-2], dP[1:-1]), dP[2:])  # (N,): |dq/du| on each span, at most
        counts = np.maximum(1, np.ceil(rate / step).astype(int))
        spans = np.repeat(np.arange(N), counts)
        start = np.repeat(np.cumsum(counts) - counts, counts)
        u = (np.arange(spans.size) - start) / np.repeat(counts, counts)
        spans = np.append(spans, N - 1)
        u = np.append(u, 1.0)
        return spans, u

    def positions(self, spans: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Configurations (S, n) [rad] at the samples."""
        B = bspline.basis(u)
        idx = spans[:, None] + np.arange(4)[None, :]
        return np.einsum("sr,srj->sj", B, self.P[idx])

    def position_map(self, spans: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``q = M x + c`` at the samples: M (S, n, n_variables) and c (S, n) (no dependence on h)."""
        N, n = self.N, self.P.shape[1]
        S = len(spans)
        B = bspline.basis(u)  # (S, 4)
        k = spans[:, None] + np.arange(4)[None, :]  # control point of each basis function
        free = (k >= 3) & (k <= N - 1)
        c = np.einsum("sr,srj->sj", np.where(free, 0.0, B), self.P[k])
        M = np.zeros((S, n, self.n_variables))
        s_idx, r_idx = np.nonzero(free)
        cols = (k[s_idx, r_idx] - 3) * n
        for j in range(n):
            M[s_idx, j, cols + j] = B[s_idx, r_idx]
        return M, c


class LinearisedConstraint(Protocol):
    """A constraint the optimiser re-linearises at each iterate: rows ``lo <= A x <= hi``.

    ``x`` is the programme's variable vector (:class:`SplineIterate`); the rows must hold at the
    solution, and the optimiser checks :meth:`satisfied` on the final trajectory (a constraint that
    fails there makes the optimiser fail, hence fall back). Torque limits with a payload fit here:
    linearise ``tau(q, qd, qdd)`` at samples, with ``qd = D1 P / h`` and ``qdd = D2 P / h^2``.
    """

    def rows(self, it: SplineIterate) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A (r, n_variables), lo (r,), hi (r,))`` at the iterate."""
        ...

    def holds(self, it: SplineIterate) -> bool:
        """Whether the iterate itself satisfies the constraint (only such iterates can be returned)."""
        ...

    def satisfied(self, traj: Trajectory) -> str | None:
        """None if the trajectory satisfies the constraint, else what is wrong."""
        ...


def tilt_axes(robot: Robot) -> tuple[np.ndarray, int]:
    """The joint weights whose sum is the tool's pitch (the parallel pitch axes), and the roll joint."""
    # shoulder, elbow and wrist_angle turn about one horizontal axis (the waist turns it): the
    # tool's pitch is their signed sum; wrist_rotate turns about the tool's own axis
    q = np.zeros(robot.nq)
    J = robot.jacobian(q)[3:]  # angular rows, world frame
    y = J[:, 1] / np.linalg.norm(J[:, 1])
    weights = np.array([0.0] + [float(np.sign(J[:, k] @ y)) for k in range(1, robot.nq - 1)] + [0.0])
    return weights, robot.nq - 1


@dataclass(frozen=True)
class KeepToolTilt:
    """Keep the tool's pitch and roll (its tilt in the world) while carrying: only the yaw may change.

    On the RX-200 the tool's orientation is ``Rz(waist) Ry(pitch) Rx(wrist_rotate)`` with the pitch
    the signed sum of shoulder, elbow and wrist_angle: the pitch is linear in the joints, and so is
    the roll away from a vertical tool axis. So the constraint is linear in the control points and,
    by the convex hull, holds exactly along the whole spline: the pitch sum of every control point
    equals the start's, and (unless the tool points straight up or down, where wrist_rotate only
    yaws the tool) wrist_rotate stays put.

    Attributes:
        tolerance: Largest change of pitch (and roll) allowed [rad].
    """

    tolerance: float = 1e-9

    def _parts(self, it: SplineIterate) -> tuple[np.ndarray, float, bool]:
        w, _ = tilt_axes(it.robot)
        pitch0 = float(w @ it.P[0])
        vertical = abs(math.cos(pitch0)) < 1e-6
        return w, pitch0, vertical

    def rows(self, it: SplineIterate) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Equalities on every free control point: its pitch sum (and roll) is the start's."""
        w, pitch0, vertical = self._parts(it)
        n, F = it.P.shape[1], it.N - 3
        rows = []
        for m in range(F):
            a = np.zeros(it.n_variables)
            a[m * n : (m + 1) * n] = w
            rows.append((a, pitch0))
            if not vertical:
                a = np.zeros(it.n_variables)
                a[m * n + n - 1] = 1.0
                rows.append((a, float(it.P[0, -1])))
        A = np.array([r[0] for r in rows]).reshape(-1, it.n_variables)
        b = np.array([r[1] for r in rows])
        return A, b - self.tolerance / 2, b + self.tolerance / 2

    def holds(self, it: SplineIterate) -> bool:
        """Whether every control point has the start's pitch (and roll)."""
        A, lo, hi = self.rows(it)
        x = np.concatenate((it.P[3 : it.N].reshape(-1), [it.h]))
        v = A @ x
        return bool(np.all((v >= lo - 1e-7) & (v <= hi + 1e-7)))

    def project(self, P: np.ndarray, robot: Robot) -> np.ndarray:
        """The control points moved the shortest way onto the constraint (the ends stay)."""
        w, _ = tilt_axes(robot)
        pitch0 = float(w @ P[0])
        out = P.copy()
        out[3:-3] += np.outer(pitch0 - out[3:-3] @ w, w / (w @ w))
        if abs(math.cos(pitch0)) >= 1e-6:
            out[3:-3, -1] = P[0, -1]
        return out

    def check_ends(self, robot: Robot, q0: np.ndarray, q1: np.ndarray) -> None:
        """Raise InputError when the goal's tilt differs from the start's (no such motion exists)."""
        w, _ = tilt_axes(robot)
        p0, p1 = float(w @ q0), float(w @ q1)
        if abs(p0 - p1) > 1e-6 or (abs(math.cos(p0)) >= 1e-6 and abs(q0[-1] - q1[-1]) > 1e-6):
            raise InputError(
                f"KeepToolTilt: the goal's tool pitch {p1:.6f} rad (roll {q1[-1]:.6f}) differs from the start's "
                f"{p0:.6f} rad (roll {q0[-1]:.6f}); carry to a goal of the same tilt or drop the constraint"
            )

    def satisfied(self, traj: Trajectory) -> str | None:
        """Always None: linear in the control points, the constraint holds along the whole curve."""
        return None


@dataclass(frozen=True)
class StraightToolLine:
    """Keep the tool point (``ee_grasp``) within ``tolerance`` of the segment from its start to its goal.

    Linearised at samples along the spline with the tool's position Jacobian: the two components of
    the tool's offset from the line across it stay within 0.7 ``tolerance`` at the samples; the
    final trajectory is checked at 1 ms (:meth:`satisfied`).

    Attributes:
        tolerance: Largest distance of the tool from the line [m].
    """

    tolerance: float = 0.0005

    def rows(self, it: SplineIterate) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The tool's offset across the line, linearised at samples, within 0.7 ``tolerance``."""
        robot = it.robot
        p0 = robot.fk(it.P[0])[:3, 3]
        p1 = robot.fk(it.P[-1])[:3, 3]
        d = p1 - p0
        d = d / max(np.linalg.norm(d), 1e-12)
        e1 = np.cross(d, [0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.cross(d, [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(d, e1)
        E = np.stack((e1, e2))
        spans, u = it.sample_times(4 * SAMPLE_STEP)
        Q = it.positions(spans, u)
        M, c = it.position_map(spans, u)
        A, lo, hi = [], [], []
        tol = 0.7 * self.tolerance
        for s in range(len(spans)):
            T = robot.fk(Q[s])
            Jp = robot.jacobian(Q[s])[:3]
            # e . (p + Jp (q(x) - q_s) - p0) within +-tol
            off = E @ (T[:3, 3] - p0) - E @ Jp @ Q[s]
            G = E @ Jp  # (2, n)
            row = G @ M[s]
            const = off + G @ c[s]
            A.append(row)
            lo.append(-tol - const)
            hi.append(tol - const)
        return np.vstack(A), np.concatenate(lo), np.concatenate(hi)

    def holds(self, it: SplineIterate) -> bool:
        """Whether the tool stays within the tolerance of the line at the iterate's samples."""
        spans, u = it.sample_times(SAMPLE_STEP)
        p = it.robot.fk(it.positions(spans, u)).reshape(-1, 4, 4)[:, :3, 3]
        p0, p1 = it.robot.fk(it.P[0])[:3, 3], it.robot.fk(it.P[-1])[:3, 3]
        d = p1 - p0
        s = np.clip((p - p0) @ d / max(d @ d, 1e-18), 0.0, 1.0)
        return bool(np.linalg.norm(p - (p0 + s[:, None] * d), axis=1).max() <= self.tolerance)

    def deviation(self, robot: Robot, traj: Trajectory) -> float:
        """Largest distance of the tool from the line over 1 ms samples [m]."""
        t = np.linspace(0.0, traj.duration, max(2, math.ceil(traj.duration / 1e-3) + 1))
        Q = traj.sample(t)[0]
        p = robot.fk(Q).reshape(-1, 4, 4)[:, :3, 3]
        p0, p1 = p[0], p[-1]
        d = p1 - p0
        s = np.clip((p - p0) @ d / max(d @ d, 1e-18), 0.0, 1.0)
        return float(np.linalg.norm(p - (p0 + s[:, None] * d), axis=1).max())

    def satisfied(self, traj: Trajectory) -> str | None:
        """Always None here: :func:`optimise` checks :meth:`deviation` with the robot."""
        return None


# ------------------------------------------------------------------------------------------------
# the programme
# ------------------------------------------------------------------------------------------------


def _fit(seed: Trajectory, N: int) -> np.ndarray:
    """Control points (N+3, n) of the spline closest (least squares) to the seed, rests at both ends."""
    T = seed.duration
    h = T / N
    t = np.linspace(0.0, T, 6 * N + 1)
    Q = seed.sample(t)[0]
    spans = np.minimum((t / h).astype(int), N - 1)
    u = t / h - spans
    B = np.zeros((len(t), N + 3))
    b = bspline.basis(u)
    for r in range(4):
        np.add.at(B, (np.arange(len(t)), spans + r), b[:, r])
    q0, q1 = seed.waypoints[0], seed.waypoints[-1]
    rhs = Q - B[:, :3].sum(axis=1)[:, None] * q0 - B[:, N:].sum(axis=1)[:, None] * q1
    X, *_ = np.linalg.lstsq(B[:, 3:N], rhs, rcond=None)
    return np.vstack((np.tile(q0, (3, 1)), X, np.tile(q1, (3, 1))))


@dataclass(frozen=True)
class _LimitPattern:
    """The limit rows' sparsity for ``N`` spans and ``n`` joints (the same for every path of that size)."""

    rows: np.ndarray
    cols: np.ndarray
    vals: np.ndarray  # the entries on the control points (the h column's are set per programme)
    h: np.ndarray  # the entries in the h column
    h_row: np.ndarray  # the row of each of those
    order: np.ndarray  # each row's order of difference (1, 2, 3)
    joint: np.ndarray  # each row's joint
    n_rows: int


@functools.lru_cache(maxsize=64)
def _limit_pattern(N: int, n: int) -> _LimitPattern:
    """Rows ``+-(DS[k] . x_j) - alpha_j h`` of orders 1-3, by order, sign (+ then -), joint and difference ``k``."""
    F = N - 3
    nx = F * n + 1
    S = np.zeros((N + 3, F))
    S[3:N] = np.eye(F)
    rows, cols, vals, hcol_joint, order_of = [], [], [], [], []
    base = 0
    for order in (1, 2, 3):
        DS = bspline.difference(order, N + 3) @ S
        DS = DS[np.abs(DS).sum(axis=1) > 0]  # rows that involve a free point
        r = DS.shape[0]
        k, m = np.nonzero(DS)  # (row of DS, free point)
        for sign, off in ((1.0, 0), (-1.0, n)):
            for j in range(n):
                row0 = base + (off + j) * r
                rows.append(row0 + k)
                cols.append(m * n + j)
                vals.append(sign * DS[k, m])
                hcol_joint.append(np.full(k.size, -1))
                rows.append(row0 + np.arange(r))
                cols.append(np.full(r, nx - 1))
                vals.append(np.zeros(r))
                hcol_joint.append(np.full(r, j))
                order_of.append(np.full(r, order * 10 + j))
        base += 2 * r * n
    rows_a, cols_a = np.concatenate(rows), np.concatenate(cols)
    idx = np.lexsort((cols_a, rows_a))
    hj = np.concatenate(hcol_joint)[idx]
    h = np.flatnonzero(hj >= 0)
    code = np.concatenate(order_of)  # order * 10 + joint, per row
    out = _LimitPattern(rows_a[idx], cols_a[idx], np.concatenate(vals)[idx], h, rows_a[idx][h], code // 10,
                        code % 10, base)  # fmt: skip
    for a in (out.rows, out.cols, out.vals, out.h, out.h_row, out.order, out.joint):
        a.setflags(write=False)
    return out


class _Programme:
    """The fixed parts of the quadratic programme for ``N`` spans and ``n`` joints."""

    def __init__(self, N: int, n: int, q0: np.ndarray, q1: np.ndarray, limits: Limits, smooth_scale: float,
                 T_seed: float) -> None:  # fmt: skip
        self.N, self.n = N, n
        F = N - 3
        self.F = F
        self.nx = F * n + 1
        # selection of the free points in the full sequence, and the fixed part
        S = np.zeros((N + 3, F))
        S[3:N] = np.eye(F)
        self.S = S
        self.fixed = np.zeros((N + 3, n))
        self.fixed[:3] = q0
        self.fixed[N:] = q1
        self.limits = limits
        #: Limit rows the last programme included (screened, or broken by a solution), or None.
        self.limit_use: np.ndarray | None = None
        # difference operators on the free part: rows that involve a free point
        self.D = {}
        for order in (1, 2, 3):
            D = bspline.difference(order, N + 3)
            DS = D @ S
            keep = np.abs(DS).sum(axis=1) > 0
            self.D[order] = (DS[keep], D[keep] @ self.fixed)  # (r, F), (r, n)
        # smoothness: sum over joints of |D2 P_j|^2, scaled
        D2S, _ = self.D[2]
        w = SMOOTHNESS * T_seed / max(smooth_scale, 1e-9)
        Hs = 2.0 * w * (D2S.T @ D2S)
        self.w_smooth = w
        H = np.zeros((self.nx, self.nx))
        H[: F * n, : F * n] = np.kron(Hs, np.eye(n))
        self.H_smooth = H
        D2full = bspline.difference(2, N + 3) @ self.fixed
        # linear term of the smoothness from the fixed points: 2 w (D2 S)^T (D2 fixed)
        g = 2.0 * w * (D2S.T @ (D2full[np.abs(bspline.difference(2, N + 3) @ S).sum(axis=1) > 0]))
        self.g_smooth = np.concatenate((g.reshape(-1), [0.0]))

    def _limit_pattern(self) -> None:
        """The fixed sparsity of the limit rows (CSR), and which entries hold ``-alpha_j`` (the h column)."""
        pattern = _limit_pattern(self.N, self.n)
        #: Row and column of each entry of the limit rows (a fixed pattern; values from limit_rows).
        self.lim_rows, self.lim_cols = pattern.rows, pattern.cols
        self._lim_vals, self._lim_h, self._lim_h_row = pattern.vals, pattern.h, pattern.h_row
        self._lim_order, self._lim_joint = pattern.order, pattern.joint
        self.n_limit_rows = pattern.n_rows
        # the fixed points' part, per row (sign applied): rows by order, sign, joint, difference
        self._lim_rhs_c = np.concatenate(
            [np.concatenate((Dc.T.reshape(-1), -Dc.T.reshape(-1))) for _, Dc in (self.D[o] for o in (1, 2, 3))]
        )

    def limit_rows(self, h_k: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows ``C x <= d`` of the velocity, acceleration and jerk limits, tangents at ``h_k``.

        Row ``(k, j)`` of order ``o``: ``+-(DS[k] . x_j + Dc[k, j]) - alpha_j h <= beta_j`` with
        ``alpha, beta = (v, 0)``, ``(2 a h_k, -a h_k^2)``, ``(3 j h_k^2, -2 j h_k^3)``.

        Returns:
            ``(values, d, bound)``: the entries of ``C`` in its fixed pattern (:attr:`lim_rows`,
            :attr:`lim_cols`), the rows' right-hand sides and each row's bound at ``h_k``.
        """
        if not hasattr(self, "lim_rows"):
            self._limit_pattern()
        lim = self.limits
        L = np.stack((lim.velocity, lim.acceleration, lim.jerk))  # (3, n)
        alpha_o = np.stack((L[0], 2.0 * L[1] * h_k, 3.0 * L[2] * h_k**2))
        beta_o = np.stack((np.zeros(self.n), -L[1] * h_k**2, -2.0 * L[2] * h_k**3))
        o, j = self._lim_order - 1, self._lim_joint
        alpha, beta = alpha_o[o, j], beta_o[o, j]  # per row
        vals = self._lim_vals.copy()
        vals[self._lim_h] = -alpha[self._lim_h_row]
        return vals, beta - self._lim_rhs_c, alpha * h_k + beta

    def limit_apply(self, vals: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``C x`` for the limit rows with entries ``vals`` (from :meth:`limit_rows`)."""
        return np.bincount(self.lim_rows, weights=vals * x[self.lim_cols], minlength=self.n_limit_rows)

    def hessian(self, slack: bool) -> Any:
        """The objective's Hessian (scipy CSC): smoothness and proximal terms, with a slack column or not."""
        cache = self.__dict__.setdefault("_hessians", {})
        if slack not in cache:
            from scipy import sparse

            nx = self.nx + (1 if slack else 0)
            H = np.zeros((nx, nx))
            H[: self.nx, : self.nx] = self.H_smooth
            H[np.arange(self.nx - 1), np.arange(self.nx - 1)] += 2.0 * PROXIMAL
            cache[slack] = sparse.csc_matrix(H)
        return cache[slack]


def _exact_time_scale(P: np.ndarray, h: float, limits: Limits, velocity: float | None = None) -> float:
    """The smallest span duration >= 0 at which the control points meet every limit exactly.

    ``velocity``: the velocity's part [s] when given (:func:`_tight_time_scale`), else the control
    points' bound ``max |P_{k+1} - P_k| / v``.
    """
    if velocity is None:
        velocity = float(np.max(np.abs(np.diff(P, axis=0)).max(axis=0) / limits.velocity))
    r = velocity
    for order, L, p in ((2, limits.acceleration, 2.0), (3, limits.jerk, 3.0)):
        Dk = np.abs(np.diff(P, n=order, axis=0)).max(axis=0)
        r = max(r, float(np.max(Dk / L)) ** (1.0 / p))
    return max(r, 1e-6)


def _tight_time_scale(P: np.ndarray, limits: Limits) -> float:
    """The smallest span duration at which the spline itself meets every limit: its velocity's true maximum.

    :func:`_exact_time_scale` bounds the velocity by its control points (the hull); on span ``i``
    the velocity times ``h`` is the quadratic ``(1-u)^2/2 d_i + (1/2 + u - u^2) d_{i+1} + u^2/2 d_{i+2}``
    of the control-point differences ``d``, largest at a span's end or where its derivative
    ``(d_{i+1} - d_i) + u (d_i - 2 d_{i+1} + d_{i+2})`` vanishes inside. The acceleration (at the
    knots) and the jerk (per span) bounds are exact already.
    """
    d = np.diff(P, axis=0)  # (N+2, n)
    d0, d1, d2 = d[:-2], d[1:-1], d[2:]
    curv = d0 - 2.0 * d1 + d2
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(np.abs(curv) > 1e-15, (d0 - d1) / curv, 0.0)
    u = np.clip(u, 0.0, 1.0)
    inner = 0.5 * (1.0 - u) ** 2 * d0 + (0.5 + u - u * u) * d1 + 0.5 * u * u * d2
    vmax = np.maximum(np.maximum(np.abs(0.5 * (d0 + d1)), np.abs(0.5 * (d1 + d2))), np.abs(inner)).max(axis=0)
    return _exact_time_scale(P, 0.0, limits, velocity=float(np.max(vmax / limits.velocity)))


@dataclass
class _Collisions:
    """The collision samples of one iterate: rows of the programme and the smallest clearance."""

    rows: np.ndarray
    rhs: np.ndarray
    min_clearance: float


def _collision_rows(it: SplineIterate, checker: Any, margin: float, step: float) -> _Collisions:
    """Linearised distance rows at the samples of an iterate, and whether the samples are free.

    One :meth:`~rx200_opt.collision.CollisionChecker.clearances_at` call gives each pair's closest
    sample in each span, exactly: coal computes only the samples and pairs that the separating-axis
    bounds do not put beyond the activation distance, and of those only the ones a branch and bound
    on the bounds cannot rule out. Their smallest distance is the iterate's smallest clearance at
    the samples (the control points stay within the joint limits, so the spline does). The rows
    are built for every result at once, one per pair and span.
    """
    if checker is None:
        return _Collisions(np.zeros((0, it.n_variables)), np.zeros(0), math.inf)
    spans, u = it.sample_times(step)
    Q = it.positions(spans, u)
    d, G, _, smp = checker.clearances_at(Q, _activation(margin), groups=spans)
    if d.size == 0:
        return _Collisions(np.zeros((0, it.n_variables)), np.zeros(0), math.inf)
    worst = float(np.min(d))
    # a pair clear of the margin may not come closer than margin + BUFFER (or than it is now, if
    # it is inside that buffer already); a pair inside the margin is pushed out to margin + BUFFER:
    # d + g . (q(x) - q) >= target  <=>  -g . (M x) <= d - target - g . (q - c), q = M x + c
    target = np.where(d >= margin, np.minimum(margin + BUFFER, d), margin + BUFFER)
    sp, uu = spans[smp], u[smp]
    B = bspline.basis(uu)  # (k, 4): the weights of control points sp .. sp + 3
    n, N = it.P.shape[1], it.N
    ctrl = sp[:, None] + np.arange(4)[None, :]
    free = (ctrl >= 3) & (ctrl <= N - 1)
    q = Q[smp]
    c = np.einsum("kr,krj->kj", np.where(free, 0.0, B), it.P[ctrl])  # the fixed control points' part
    b = d - target - np.einsum("kj,kj->k", G, q - c)
    k_idx, r_idx = np.nonzero(free)
    A = np.zeros((d.size, it.n_variables))
    cols = (ctrl[k_idx, r_idx] - 3)[:, None] * n + np.arange(n)[None, :]
    A[k_idx[:, None], cols] = -B[k_idx, r_idx][:, None] * G[k_idx]
    live = np.abs(A).sum(axis=1) > 1e-9  # not on the fixed control points only
    return _Collisions(A[live], b[live], worst)


def _activation(margin: float) -> float:
    """The distance [m] within which a pair enters the programme: :data:`ACTIVATION`, and beyond a wide margin."""
    return max(ACTIVATION, margin + BUFFER + 0.5 * ACTIVATION)


def _csc(vals: np.ndarray, rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> Any:
    """The scipy CSC matrix of distinct entries ``(rows, cols) = vals``, built from its columns' order directly."""
    from scipy import sparse

    idx = np.lexsort((rows, cols))
    indptr = np.searchsorted(cols[idx], np.arange(shape[1] + 1))
    return sparse.csc_matrix((vals[idx], rows[idx].astype(np.int32), indptr.astype(np.int32)), shape=shape)


def _solve(H: Any, g: np.ndarray, G: Any, lo: np.ndarray, hi: np.ndarray, A: Any, b: np.ndarray | None,
           lb: np.ndarray, ub: np.ndarray) -> np.ndarray | None:  # fmt: skip
    """Minimise ``x^T H x / 2 + g^T x`` s.t. ``lo <= G x <= hi``, ``A x = b``, ``lb <= x <= ub`` (PIQP, sparse).

    ``H``, ``G`` and ``A`` (or None) are scipy CSC. Returns None when PIQP reports no solution.
    """
    import piqp  # on first use: ``import rx200_opt`` loads no scipy

    solver = piqp.SparseSolver()
    solver.settings.verbose = False
    solver.settings.eps_abs = QP_TOLERANCE
    solver.settings.eps_rel = 0.1 * QP_TOLERANCE
    solver.settings.kkt_solver = piqp.KKTSolver.sparse_multistage
    solver.settings.check_duality_gap = QP_GAP
    solver.setup(H, g, A, b, G, lo, hi, lb, ub)
    if solver.solve() != piqp.PIQP_SOLVED:
        return None
    return np.array(solver.result.x)


def _step(
    prog: _Programme,
    it: SplineIterate,
    col: _Collisions,
    cuts: list[tuple[np.ndarray, np.ndarray]],
    constraints: Sequence[Any],
    limits: Limits,
    lower: np.ndarray,
    upper: np.ndarray,
    trust: float,
    stats: dict[str, Any],
) -> np.ndarray | None:
    """One programme at the iterate: the solution ``x`` (free control points, h, slack), or None."""
    P, h, N = it.P, it.h, it.N
    x_k = np.concatenate((P[3:N].reshape(-1), [h]))
    vals, d_lim, scale = prog.limit_rows(h)
    # every acceleration and jerk row enters (the solutions broke them most: their second and third
    # differences change sign within a trust region), and the velocity rows used to at least
    # LIMIT_SCREEN of their bound here; rows the solution breaks join and the programme is solved
    # again. A solution that meets every row is the full programme's optimum, so the screen changes
    # only how many programmes are solved
    use = ((prog.limit_apply(vals, x_k) - d_lim) / scale >= LIMIT_SCREEN - 1.0) | (prog._lim_order >= 2)
    if prog.limit_use is not None:
        use |= prog.limit_use  # the rows an earlier programme needed (it saves most second solves)
    col_rows = [col.rows, *(c[0] for c in cuts)]
    col_rhs = [col.rhs, *(c[1] for c in cuts)]
    nc = sum(r.shape[0] for r in col_rows)
    nxp = prog.nx + (1 if nc else 0)  # one shared slack relaxes every collision row
    rows = _other_rows(it, col_rows, col_rhs, nc, nxp, constraints)
    H = prog.hessian(bool(nc))
    g = np.zeros(nxp)
    g[: prog.nx] = prog.g_smooth
    g[prog.nx - 1] += N  # the duration N h
    g[: prog.nx - 1] -= 2.0 * PROXIMAL * x_k[:-1]
    lb = np.concatenate((np.maximum(lower, P[3:N] - trust).reshape(-1), [0.5 * h]))
    ub = np.concatenate((np.minimum(upper, P[3:N] + trust).reshape(-1), [4.0 * h]))
    if nc:
        g[-1] = SLACK_WEIGHT
        lb = np.append(lb, 0.0)
        ub = np.append(ub, np.inf)
    return _solve_screened(prog, (vals, d_lim, scale), use, rows, (H, g, lb, ub), nxp, stats)


def _other_rows(
    it: SplineIterate,
    col_rows: list[np.ndarray],
    col_rhs: list[np.ndarray],
    nc: int,
    nxp: int,
    constraints: Sequence[Any],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any, np.ndarray | None]:
    """The rows besides the limit rows: collision rows (with the slack) and task constraints.

    Returns the inequality rows ``E`` (dense), their bounds ``E_lo``, ``E_hi``, and the equality
    rows ``A_eq`` (scipy CSC) and ``b_eq`` (None, None without any).
    """
    from scipy import sparse

    extra, extra_lo, extra_hi = [], [], []
    if nc:
        extra.append(np.hstack((np.vstack(col_rows), -np.ones((nc, 1)))))
        extra_lo.append(np.full(nc, -np.inf))
        extra_hi.append(np.concatenate(col_rhs))
    for con in constraints:
        A_c, lo_c, hi_c = con.rows(it)
        extra.append(np.hstack((A_c, np.zeros((A_c.shape[0], nxp - A_c.shape[1])))))
        extra_lo.append(lo_c)
        extra_hi.append(hi_c)
    E = np.vstack(extra) if extra else np.zeros((0, nxp))
    E_lo = np.concatenate(extra_lo) if extra else np.zeros(0)
    E_hi = np.concatenate(extra_hi) if extra else np.zeros(0)
    eq = E_lo == E_hi
    A_eq, b_eq = (sparse.csc_matrix(E[eq]), E_hi[eq]) if eq.any() else (None, None)
    return E[~eq], E_lo[~eq], E_hi[~eq], A_eq, b_eq


def _solve_screened(
    prog: _Programme,
    limit_rows: tuple[np.ndarray, np.ndarray, np.ndarray],
    use: np.ndarray,
    rows: tuple[np.ndarray, np.ndarray, np.ndarray, Any, np.ndarray | None],
    objective: tuple[Any, np.ndarray, np.ndarray, np.ndarray],
    nxp: int,
    stats: dict[str, Any],
) -> np.ndarray | None:
    """Solve with the screened limit rows ``use``, again with the rows a solution breaks (:data:`LIMIT_SOLVES`)."""
    vals, d_lim, scale = limit_rows
    E, E_lo, E_hi, A_eq, b_eq = rows
    H, g, lb, ub = objective
    er, ec = np.nonzero(E)
    x = None
    for _ in range(LIMIT_SOLVES):
        nu = int(use.sum())
        row_of = np.cumsum(use) - 1  # the used limit rows, renumbered
        sel = use[prog.lim_rows]
        G = _csc(
            np.concatenate((vals[sel], E[er, ec])),
            np.concatenate((row_of[prog.lim_rows[sel]], nu + er)),
            np.concatenate((prog.lim_cols[sel], ec)),
            (nu + E.shape[0], nxp),
        )
        lo_all = np.concatenate((np.full(nu, -np.inf), E_lo))
        hi_all = np.concatenate((d_lim[use], E_hi))
        x = _solve(H, g, G, lo_all, hi_all, A_eq, b_eq, lb, ub)
        stats["qp_solves"] = stats.get("qp_solves", 0) + 1
        if x is None:
            return None
        broken = (prog.limit_apply(vals, x[: prog.nx]) - d_lim) > 1e-9 * scale
        if not (broken & ~use).any():
            break
        use |= broken
    prog.limit_use = use
    return x


def optimise(
    seed: Trajectory,
    limits: Limits,
    checker: CollisionChecker | None,
    lower: np.ndarray,
    upper: np.ndarray,
    constraints: Sequence[Any] = (),
    robot: Robot | None = None,
) -> Trajectory:
    """The fastest collision-free jerk-limited B-spline trajectory near the seed's path.

    Args:
        seed: The seed: the planner's path timed (it starts and ends at rest at the path's ends),
            collision-checked or not; its waypoints are the path's.
        limits: The kinematic limits.
        checker: The collision checker, with the batched distance query
            :meth:`~rx200_opt.collision.CollisionChecker.clearances_at` (its ``groups``).
        lower: Lower joint limits (n,) [rad].
        upper: Upper joint limits (n,) [rad].
        constraints: Task constraints (:class:`KeepToolTilt`, :class:`StraightToolLine`, any
            :class:`LinearisedConstraint`).
        robot: The robot (default: the checker's).

    Returns:
        A trajectory that :func:`~rx200_opt.timing.validation.validate` accepted with ``checker``
        and ``limits``; its ``stats`` tell the iterations, the seed's duration and more.

    Raises:
        OptimiserError: No valid trajectory was found (the reason in the message).
    """
    if checker is not None and not hasattr(checker, "clearances_at"):
        raise OptimiserError("the checker has no batched distance query (clearances_at)")
    if robot is None:
        robot = checker.robot if checker is not None else Robot()
    run = _Iterations(seed, limits, checker, lower, upper, constraints, robot)
    run.iterate(MAX_ITERATIONS)
    if run.frees and REPAIR_ITERATIONS:
        run.repair()
    return run.result()


class _Iterations:
    """The optimiser's state: the iterate, its collision rows, the trust region and the free iterates so far.

    :meth:`iterate` runs the sequential programme; :meth:`repair` goes on from the fastest free
    iterate with finer samples where validation found it colliding between the samples;
    :meth:`result` validates the fastest free iterates in turn.
    """

    def __init__(
        self,
        seed: Trajectory,
        limits: Limits,
        checker: Any,
        lower: np.ndarray,
        upper: np.ndarray,
        constraints: Sequence[Any],
        robot: Robot,
    ) -> None:
        self.limits, self.checker, self.lower, self.upper = limits, checker, lower, upper
        self.constraints, self.robot = constraints, robot
        W = seed.waypoints
        q0, q1 = W[0], W[-1]
        self.n = n = W.shape[1]
        for con in constraints:
            if isinstance(con, KeepToolTilt):
                con.check_ends(robot, q0, q1)
        T_seed = seed.duration
        self.N = N = int(np.clip(math.ceil(T_seed / SPAN_TIME), MIN_SPANS, MAX_SPANS))
        P = _fit(seed, N)
        for con in constraints:
            if isinstance(con, KeepToolTilt):
                P = con.project(P, robot)
        P = np.clip(P, lower, upper)
        h = max(T_seed / N, _exact_time_scale(P, 0.0, limits))
        smooth0 = float(np.sum(np.diff(P, n=2, axis=0) ** 2))
        self.prog = _Programme(N, n, q0, q1, limits, smooth0, T_seed)
        self.margin = float(checker.margin) if checker is not None else 0.0
        self.trust = TRUST_REGION
        self.frees: list[tuple[float, np.ndarray, float]] = []  # (duration, P, h) of the free iterates
        self.stats: dict[str, Any] = {"spans": N, "seed_duration": T_seed, "iterations": 0, "qp_failures": 0}
        self.step = SAMPLE_STEP
        self.P, self.h = P, h
        self.col, self.free = self.probe(P, h)
        if self.free:
            self.frees.append((N * h, P.copy(), h))
        self.validation = _Validations(self.frees, seed, limits, checker, lower, upper, self.stats)
        self.cuts: list[tuple[np.ndarray, np.ndarray]] = []  # rows linearised at rejected iterates
        self.keep_cuts: list[tuple[np.ndarray, np.ndarray]] = []

    def probe(self, P: np.ndarray, h: float) -> tuple[_Collisions, bool]:
        """The collision rows of the iterate ``(P, h)`` and whether it is free (and meets the constraints)."""
        col = _collision_rows(SplineIterate(P, h, self.robot), self.checker, self.margin, self.step)
        free = col.min_clearance >= self.margin and all(
            con.holds(SplineIterate(P, h, self.robot)) for con in self.constraints
        )
        return col, free

    def iterate(self, budget: int) -> None:
        """At most ``budget`` iterations: fewer when converged or the trust region is spent."""
        N, n, prog, stats = self.N, self.n, self.prog, self.stats
        for _ in range(budget):
            stats["iterations"] += 1
            it = SplineIterate(self.P, self.h, self.robot)
            x = _step(prog, it, self.col, self.cuts, self.constraints, self.limits, self.lower, self.upper, self.trust,
                      stats)  # fmt: skip
            if x is None:
                stats["qp_failures"] += 1
                self.trust *= 0.5
                if self.trust < MIN_TRUST_REGION:
                    break
                continue
            P_new = self.P.copy()
            P_new[3:N] = np.clip(x[: prog.F * n].reshape(prog.F, n), self.lower, self.upper)
            h_qp = float(x[prog.F * n])
            # the new shape at the shortest span its control points allow: the programme's own h is
            # longer where its tangents of h^2 and h^3 lie below them (the inner approximation)
            h_new = _exact_time_scale(P_new, 0.0, self.limits)
            if self._converged_at(h_new, h_qp):
                stats["converged"] = "predicted"
                break
            if not self._take(P_new, h_new):
                break

    def _converged_at(self, h_new: float, h_qp: float) -> bool:
        """Whether the programme's best step from the current free iterate, the fastest so far, changes little.

        That is: it shortens the duration by less than the tolerance (rescaled), and the iterate
        passes validation (the end would validate it first); else the iterations go on.
        """
        h = self.h
        fastest = self.free and self.N * h <= min(f[0] for f in self.frees)
        if fastest and 0.0 <= h - h_new < TOLERANCE * h and h_new <= h_qp * (1.0 + 1e-9):
            return self.validation.attempt(len(self.frees) - 1) is not None
        return False

    def _take(self, P_new: np.ndarray, h_new: float) -> bool:
        """Accept or reject the step to ``(P_new, h_new)``; False when the iterations stop."""
        N = self.N
        col_new, free_new = self.probe(P_new, h_new)
        T, T_new = N * self.h, N * h_new
        self.stats.setdefault("trace", []).append((round(T_new, 4), free_new, round(self.trust, 3)))
        if self.free and not free_new and LINE_SEARCH:
            P_new, h_new, col_new, free_new, T_new = self._half_step(P_new, col_new, T, (h_new, free_new, T_new))
        if free_new or not self.free:
            # accepted: a free iterate, or any while none has been free yet
            self.P, self.h, self.col, self.free = P_new, h_new, col_new, free_new
            self.cuts = self.keep_cuts
            self.keep_cuts = []
            if self.free:
                self.frees.append((T_new, self.P.copy(), self.h))
            # converged when the step changed the duration by less than the tolerance (either way:
            # a programme whose optimum is the iterate returns it, up to its solver's tolerance); a
            # free step that lengthened it more (it traded duration for clearance) goes on
            if self.free and abs(T - T_new) < TOLERANCE * T:
                return False
            self.trust = min(TRUST_REGION, 1.5 * self.trust)
            return True
        # rejected: it collides where the linearisation at this iterate did not see; its own
        # linearisation joins the programme as cuts and the step shrinks
        if col_new.rows.shape[0] and not LINE_SEARCH:
            self.cuts.append((col_new.rows, col_new.rhs))
        self.trust *= REJECT_SHRINK
        return self.trust >= MIN_TRUST_REGION

    def _half_step(
        self, P_new: np.ndarray, col_new: _Collisions, T: float, new: tuple[float, bool, float]
    ) -> tuple[np.ndarray, float, _Collisions, bool, float]:
        """A step that collides: half of it (within the same linearised limits), checked, instead if free and faster.

        The colliding step's rows join the programme as cuts. Returns the step taken: ``(P, h,
        collision rows, free, duration)``.
        """
        h_new, free_new, T_new = new
        if col_new.rows.shape[0]:
            self.cuts.append((col_new.rows, col_new.rhs))
        P_half = 0.5 * (self.P + P_new)
        h_half = _exact_time_scale(P_half, 0.0, self.limits)
        col_half, free_half = self.probe(P_half, h_half)
        self.stats["trace"].append((round(self.N * h_half, 4), free_half, round(0.5 * self.trust, 3)))
        if free_half and self.N * h_half < T:
            self.trust /= 1.5  # unchanged after the growth that follows
            self.keep_cuts = self.cuts
            return P_half, h_half, col_half, True, self.N * h_half
        return P_new, h_new, col_new, free_new, T_new

    def repair(self) -> None:
        """Where the fastest free iterate collides between the samples: more iterations from it, finer samples.

        Validation found it colliding; the iterations go on from it with samples
        :data:`REPAIR_STEP` of :data:`SAMPLE_STEP` apart (finer than the validation's) and the trust
        region :data:`REPAIR_TRUST_REGION`, :data:`REPAIR_ITERATIONS` times at most.
        """
        frees = self.frees
        best = min(range(len(frees)), key=lambda i: frees[i][0])
        if self.validation.attempt(best) is None and self.validation.failed_on_collision(best):
            self.stats["repaired"] = True
            _, P, h = frees[best]
            self.P, self.h, self.step = P.copy(), h, SAMPLE_STEP * REPAIR_STEP
            self.col, self.free = self.probe(self.P, h)
            self.cuts, self.keep_cuts, self.trust = [], [], REPAIR_TRUST_REGION
            self.iterate(REPAIR_ITERATIONS)

    def result(self) -> Trajectory:
        """The fastest free iterate that passes validation (at most :data:`VALIDATION_TRIES` tried), checked."""
        frees, stats, validation = self.frees, self.stats, self.validation
        if not frees:
            raise OptimiserError(f"no collision-free iterate in {stats['iterations']} iterations", stats)
        order = sorted(range(len(frees)), key=lambda i: frees[i][0])
        traj = None
        for k, i in enumerate(order[:VALIDATION_TRIES]):
            if k:
                stats["validation_retries"] = k
            traj = validation.attempt(i)
            if traj is not None:
                break
        if traj is None:
            raise validation.first_error(order[:VALIDATION_TRIES])
        for con in self.constraints:
            if isinstance(con, StraightToolLine):
                dev = con.deviation(self.robot, traj)
                if dev > con.tolerance:
                    raise OptimiserError(f"the tool leaves its straight line by {dev * 1e3:.3f} mm", stats)
            else:
                msg = con.satisfied(traj)
                if msg:
                    raise OptimiserError(msg, stats)
        return traj


class _Validations:
    """The free iterates' validations, each made at most once (when the optimiser converges, and at the end)."""

    def __init__(self, frees: list[tuple[float, np.ndarray, float]], seed: Trajectory, limits: Limits, checker: Any,
                 lower: np.ndarray, upper: np.ndarray, stats: dict[str, Any]) -> None:  # fmt: skip
        self.frees, self.stats = frees, stats
        self.args = (seed, limits, checker, lower, upper)
        self.done: dict[int, Trajectory | OptimiserError] = {}

    def attempt(self, i: int) -> Trajectory | None:
        """The validated trajectory of free iterate ``i``, or None when it fails validation."""
        if i not in self.done:
            _, P, h = self.frees[i]
            try:
                self.done[i] = _validated(P, h, *self.args, self.stats)
            except OptimiserError as exc:
                self.done[i] = exc
        out = self.done[i]
        return out if isinstance(out, Trajectory) else None

    def failed_on_collision(self, i: int) -> bool:
        """Whether free iterate ``i`` failed validation on a collision (between the optimiser's samples)."""
        out = self.done.get(i)
        return isinstance(out, OptimiserError) and out.kind == "collision"

    def first_error(self, tried: list[int]) -> OptimiserError:
        """The first validation error among the iterates tried (in order)."""
        return next(e for i in tried if isinstance(e := self.done[i], OptimiserError))


def _validated(P: np.ndarray, h: float, seed: Trajectory, limits: Limits, checker: Any, lower: np.ndarray,
               upper: np.ndarray, stats: dict[str, Any]) -> Trajectory:  # fmt: skip
    """The iterate's trajectory, its time scaled to the limits and the torques, validated (or OptimiserError)."""
    h = _tight_time_scale(P, limits) * (1.0 + 1e-12)
    traj = _to_trajectory(P, h, seed, stats)
    dyn = getattr(limits, "dynamics", None)
    if dyn is not None:
        # the servos' torques (and a carried column's acceleration): the spline played slower by a
        # pure time scaling s (its span h / s) scales the dynamic torque by s^2 and the back-EMF by s
        s = time_scale(traj.knots, traj.position, traj.velocity, traj.acceleration, traj.jerk, dyn)
        if s < 1.0:
            h /= s
            stats["torque_time_scale"] = s
            traj = _to_trajectory(P, h, seed, stats)
    # certified: the motion between the validation's samples is proven free too (a graze thinner
    # than the samples' spacing would pass a sampled check)
    report = validate(traj, checker, limits.with_bounds(lower, upper), certify=True)
    for _ in range(20):
        if report.ok or any(v.kind not in DYNAMIC_KINDS for v in report.violations):
            break
        h /= 0.97  # the samples of the slowed spline fall elsewhere: a little slower again
        traj = _to_trajectory(P, h, seed, stats)
        report = validate(traj, checker, limits.with_bounds(lower, upper), certify=True)
    if not report.ok:
        v = report.violations[0]
        raise OptimiserError(f"the iterate fails validation: {v}", stats, v.kind)
    return traj


def _to_trajectory(P: np.ndarray, h: float, seed: Trajectory, stats: dict[str, Any]) -> Trajectory:
    knots, Q, V, A, J = bspline.intervals(P, h)
    N = len(Q)
    Q[0] = P[0]  # the rests exactly (the basis sums to one up to rounding)
    V[0] = 0.0
    A[0] = 0.0
    K = np.vstack((Q, P[-1]))
    VW = np.vstack((V, np.zeros((1, P.shape[1]))))
    stats = {**stats, "duration": float(knots[-1]), "path_waypoints": seed.waypoints}
    return Trajectory.unchecked(
        knots, Q, V, A, J, np.arange(N, dtype=np.int64), K, knots.copy(), VW, "optimal", seed.joint_names, stats
    )


def time_optimal(
    W: np.ndarray,
    checker: CollisionChecker | None,
    limits: Limits,
    lower: np.ndarray,
    upper: np.ndarray,
    constraints: tuple[Any, ...],
    robot: Robot,
) -> Trajectory:
    """The optimiser seeded from the blended timing of the path; the validated blended one where it loses.

    The seed is the blend search without its collision checks (its limits and torques kept): the
    optimiser makes its own trajectory collision-free, and a seed needs no validation. The
    optimiser's trajectory is returned where it is valid and no slower than that seed. Only
    otherwise is the validated blended trajectory computed, and the faster valid one returned,
    with ``stats`` saying which and why. (The validated blended trajectory is usually the slower
    one: its collision checks reduce blends, where the optimiser reshapes the path instead.)

    Args:
        W: The path's waypoints, consecutive ones distinct (K, n) [rad].
        checker: The collision checker.
        limits: The limits.
        lower: Lower joint limits (n,) [rad].
        upper: Upper joint limits (n,) [rad].
        constraints: Task constraints (:class:`KeepToolTilt`, :class:`StraightToolLine`, ...).
        robot: The robot.
    """
    if len(W) == 2 and not constraints:
        # one straight segment: every joint's own time-optimal rest-to-rest motion bounds any motion
        # between the two rests, and ruckig's synchronised one takes exactly the slowest joint's time
        blended = time_blended(W, checker, limits, lower, upper, True)
        return blended.as_fallback("optimal", "one straight segment: the rest-to-rest motion is already time-optimal")
    seed = time_blended(W, checker, limits, lower, upper, False)
    stats: dict[str, Any] = {}
    traj: Trajectory | None = None
    try:
        traj = optimise(seed, limits, checker, lower, upper, constraints, robot)
    except OptimiserError as exc:
        stats.update(exc.stats)
        reason = str(exc)
    else:
        stats.update(traj.stats)
        if traj.duration <= seed.duration or constraints:
            return traj.with_stats(stats)
    blended = time_blended(W, checker, limits, lower, upper, True)
    if traj is not None:
        if traj.duration <= blended.duration:
            return traj.with_stats({**stats, "blended_duration": blended.duration})
        reason = (
            f"the optimiser's trajectory ({traj.duration:.4f} s) is slower than the blended one "
            f"({blended.duration:.4f} s)"
        )
        stats["optimised"] = traj  # valid, but slower: kept for comparisons
    return blended.as_fallback("optimal", reason, stats)
