"""The compiled planners' kernels: RRT-Connect and RRT loops, their extend walks, and the shortcut smoother.

Everything a planner iteration does runs here, on the compiled collision core's world (``F``,
``I``: :mod:`rx200_opt.collision.layout`): the uniform samples (numpy's generator, whose ``uniform`` and
``random`` numba draws from the same stream as numpy does), the nearest node (a scan, Euclidean in
joint space), the extend walks (:meth:`rx200_opt.planning.checking.MotionChecker.advance`: nodes
every ``step``, samples every ``resolution`` between them, the nodes up to the first blocked
sample; certified by intervals, :mod:`rx200_opt.collision.compiled_checks`), and the straight motions of the
pre-check and the smoother. A sample near the margin (coal would have to decide it) counts as
blocked here: the compiled planners are conservative there, and the paths they return are
re-checked by the checker. These kernels inline the core's, and numba renews its cache of them only
when this file changes: a change of the core's kernel sources (:data:`CORE_SOURCES`) comes with a
new :data:`CORE_DIGEST` here, and importing this module warns when the two disagree (numba may then
run compiled copies of these kernels built on the core's previous code).

A loop returns when it has a path, when its check budget is spent, after ``max_iterations``
iterations (the caller looks at the clock and calls again: the trees live in the caller's arrays)
or when a tree is about to outgrow its arrays (the caller grows them and calls again).
"""

from __future__ import annotations

import hashlib
import math
import warnings
from pathlib import Path

import numpy as np

from rx200_opt._jit import kernel
from rx200_opt.collision import compiled_checks
from rx200_opt.collision.compiled_checks import RUNS, first_blocked

__all__ = [
    "ADVANCED",
    "COLLINEAR",
    "CORE_DIGEST",
    "CORE_SOURCES",
    "FULL",
    "MEMO",
    "PAUSED",
    "REACHED",
    "SOLVED",
    "SPENT",
    "TRAPPED",
    "branch",
    "core_digest",
    "direct_goal",
    "edge_free",
    "edge_scratch",
    "rrt_connect_loop",
    "rrt_loop",
    "shortcut_path",
]

#: The core's kernel sources these kernels inline (in ``rx200_opt/collision``).
CORE_SOURCES = ("compiled_checks.py", "narrowphase.py", "trig.py", "layout.py")
#: :func:`core_digest` of the sources these kernels were last edited for.
CORE_DIGEST = "4b39b7f889d9"


def core_digest() -> str | None:
    """The SHA-256 (first 12 hex digits) of the core's kernel sources as installed (None: not readable)."""
    here = Path(compiled_checks.__file__).parent
    h = hashlib.sha256()
    try:
        for name in CORE_SOURCES:
            h.update((here / name).read_bytes())
    except OSError:
        return None
    return h.hexdigest()[:12]


_digest = core_digest()
if _digest is not None and _digest != CORE_DIGEST:
    warnings.warn(
        f"rx200_opt.planning.compiled_kernels: the collision core's kernel sources changed (digest {_digest}, this "
        f"module was edited for {CORE_DIGEST}); numba's cache of the compiled planners' kernels may hold copies built "
        "on the previous core: set CORE_DIGEST there to the new digest (the edit renews the cache), or delete the "
        "compiled_kernels *.nbi / *.nbc files in rx200_opt/planning/__pycache__",
        RuntimeWarning,
        stacklevel=2,
    )

#: Extend outcomes (report section II.C.2c).
TRAPPED, ADVANCED, REACHED = 0, 1, 2
#: Loop outcomes.
SOLVED, SPENT, PAUSED, FULL = 0, 1, 2, 3
#: Steps of a walk searched first, and how much longer each next stretch is (:func:`_walk`).
WALK_FIRST, WALK_GROWTH = 2, 2.0
#: Two motions are one straight line when their directions' cosine is within this of 1.
COLLINEAR = 1e-12


def edge_scratch(nq: int) -> tuple[np.ndarray, np.ndarray]:
    """The scratch arrays :func:`edge_free` takes: ``S`` (4, nq) and the runs (RUNS, 2)."""
    return np.empty((4, nq)), np.empty((RUNS, 2), dtype=np.int64)


@kernel(inline="always")
def _norm(a: np.ndarray, b: np.ndarray) -> float:
    """``|b - a|`` [rad]."""
    s = 0.0
    for j in range(a.shape[0]):
        s += (b[j] - a[j]) * (b[j] - a[j])
    return math.sqrt(s)


@kernel(refcounts=False)
def edge_free(F: np.ndarray, I: np.ndarray, q0: np.ndarray, q1: np.ndarray, resolution: float,
              S: np.ndarray, stack: np.ndarray) -> tuple[bool, int]:  # fmt: skip
    """Whether the motion ``q0 -> q1`` is free at its samples every ``resolution`` [rad] (``q0`` excluded); checks made.

    The samples of :func:`rx200_opt.planning.checking.interpolate`; ``S`` (2, nq) and ``stack``
    (:data:`~rx200_opt.collision.compiled_checks.RUNS`, 2) are scratch.
    """
    n = max(1, math.ceil(_norm(q0, q1) / resolution - 1e-9))
    for j in range(q0.shape[0]):
        S[0, j] = q1[j] - q0[j]
    k, c, _ = first_blocked(F, I, 0, 1, n, q0, q1, S[0], n, 0.0, 1, True, S[1], stack)
    return k > n, c


@kernel
def direct_goal(F: np.ndarray, I: np.ndarray, start: np.ndarray, goals: np.ndarray,
                resolution: float) -> tuple[int, int]:  # fmt: skip
    """The first row of ``goals`` the straight motion from ``start`` reaches free (-1: none), and the checks made."""
    S = np.empty((4, start.shape[0]))
    stack = np.empty((RUNS, 2), dtype=np.int64)
    checks = 0
    for g in range(goals.shape[0]):
        ok, c = edge_free(F, I, start, goals[g], resolution, S, stack)
        checks += c
        if ok:
            return g, checks
    return -1, checks


@kernel
def branch(X: np.ndarray, par: np.ndarray, i: int) -> np.ndarray:
    """The configurations (k, nq) from a tree's root down to its node ``i`` (``X``, ``par``: that tree's)."""
    k, j = 0, i
    while j >= 0:
        k, j = k + 1, par[j]
    out = np.empty((k, X.shape[1]))
    j = i
    for r in range(k - 1, -1, -1):
        out[r] = X[j]
        j = par[j]
    return out


@kernel(inline="always")
def _walk(F: np.ndarray, I: np.ndarray, q0: np.ndarray, q1: np.ndarray, step: float, resolution: float,
          S: np.ndarray, stack: np.ndarray) -> tuple[int, int, int]:  # fmt: skip
    """The walk ``q0 -> q1``: its free nodes (before the step holding its first blocked sample), its nodes, checks.

    Only that step is searched for, not the sample within it (``first_blocked`` in walk mode), in
    stretches from the start: :data:`WALK_FIRST` steps, then each stretch :data:`WALK_GROWTH` times
    longer. A walk blocked near its start (most of them, in clutter) is so found after a few
    checks, where one search of the whole walk would check its middle first; the answer is the same.
    """
    d = _norm(q0, q1)
    if d < 1e-12:
        return 0, 0, 0
    n = max(1, math.ceil(d / step - 1e-9))
    ps = max(1, math.ceil(step / resolution - 1e-9))
    for j in range(q0.shape[0]):
        S[0, j] = q1[j] - q0[j]
    checks, lo, size = 0, 1, WALK_FIRST * ps
    while lo <= n * ps:
        hi = min(lo + size - 1, n * ps)
        k, c, _ = first_blocked(F, I, 1, lo, hi, q0, q1, S[0], n, step / d, ps, False, S[1], stack)
        checks += c
        if k <= hi:
            return (k - 1) // ps, n, checks
        lo, size = hi + 1, int(size * WALK_GROWTH)
    return n, n, checks


@kernel(inline="always")
def _nearest(X: np.ndarray, n: int, q: np.ndarray) -> int:
    """The node of ``X[:n]`` nearest to ``q`` (the first on a tie)."""
    best, bi = math.inf, 0
    for i in range(n):
        s = 0.0
        for j in range(q.shape[0]):
            s += (X[i, j] - q[j]) * (X[i, j] - q[j])
        if s < best:
            best, bi = s, i
    return bi


@kernel(refcounts=False)
def _extend(F: np.ndarray, I: np.ndarray, X: np.ndarray, par: np.ndarray, root: np.ndarray, count: np.ndarray,
            t: int, target: np.ndarray, step: float, reach: float, resolution: float, S: np.ndarray,
            stack: np.ndarray) -> tuple[int, int, int]:  # fmt: skip
    """The report's ``extend_tree`` on tree ``t`` toward ``target``: (status, last node, checks made).

    As :func:`rx200_opt.planning.rrt.extend`: from the nearest node, at most ``reach`` toward the
    target, the free nodes of the walk appended as a chain.
    """
    nq = target.shape[0]
    near = _nearest(X[t], count[t], target)
    goal = S[3]
    d = _norm(X[t, near], target)
    for j in range(nq):
        goal[j] = X[t, near, j] + (reach / d) * (target[j] - X[t, near, j]) if d > reach else target[j]
    n_free, n, c = _walk(F, I, X[t, near], goal, step, resolution, S, stack)
    if n_free == 0:
        return TRAPPED, near, c
    d = _norm(X[t, near], goal)
    frac_step = step / d
    prev = near
    for i in range(n_free):
        k = count[t]
        f = min((i + 1) * frac_step, 1.0)
        for j in range(nq):
            X[t, k, j] = goal[j] if i == n - 1 else X[t, near, j] + f * (goal[j] - X[t, near, j])
        par[t, k], root[t, k] = prev, root[t, near]
        count[t] = k + 1
        prev = k
    return (REACHED if n_free == n else ADVANCED), prev, c


@kernel
def rrt_connect_loop(F: np.ndarray, I: np.ndarray, rng: np.random.Generator, X: np.ndarray, par: np.ndarray,
                     root: np.ndarray, count: np.ndarray, limits: np.ndarray, settings: np.ndarray,
                     state: np.ndarray) -> None:  # fmt: skip
    """RRT-Connect iterations (:class:`rx200_opt.planning.rrt.RRTConnect`'s loop) on trees 0 (start) and 1 (goals).

    Args:
        F: The compiled world's floats (:mod:`rx200_opt.collision.layout`).
        I: Its pairs.
        rng: The call's generator.
        X: The trees' nodes (2, capacity, nq) [rad].
        par: Each node's parent (2, capacity), -1 at a root.
        root: Each node's root (2, capacity).
        count: Nodes per tree (2,).
        limits: Lower and upper joint limits (2, nq) [rad].
        settings: ``(step, reach, resolution, max_iterations, check_limit, room)``: a tree within
            ``room`` nodes of its arrays' end stops the loop (FULL).
        state: ``(outcome, iterations, checks, start node, goal node)``, read and written: the
            iterations and checks so far, and on SOLVED the two nodes that joined.
    """
    step, reach, resolution = settings[0], settings[1], settings[2]
    cap, nq = X.shape[1], X.shape[2]
    S = np.empty((4, nq))
    stack = np.empty((RUNS, 2), dtype=np.int64)
    target = np.empty(nq)
    q_new = np.empty(nq)
    outcome, done = PAUSED, 0
    while True:
        if state[2] >= settings[4]:
            outcome = SPENT
            break
        if done >= settings[3]:
            break
        if count[0] + settings[5] > cap or count[1] + settings[5] > cap:
            outcome = FULL
            break
        done += 1
        state[1] += 1
        a = (state[1] - 1) % 2
        for j in range(nq):
            target[j] = rng.uniform(limits[0, j], limits[1, j])
        st, new, c = _extend(F, I, X, par, root, count, a, target, step, reach, resolution, S, stack)
        state[2] += c
        if st == TRAPPED:
            continue
        q_new[:] = X[a, new]
        st, other, c = _extend(F, I, X, par, root, count, 1 - a, q_new, step, math.inf, resolution, S, stack)
        state[2] += c
        if st == REACHED:
            outcome = SOLVED
            state[3], state[4] = (new, other) if a == 0 else (other, new)
            break
    state[0] = outcome


@kernel
def _goal_reached(F: np.ndarray, I: np.ndarray, X: np.ndarray, first: int, last: int, goals: np.ndarray,
                  tolerance: float, resolution: float, S: np.ndarray,
                  stack: np.ndarray) -> tuple[int, int, int]:  # fmt: skip
    """Among nodes ``first .. last - 1``, the nearest (node, goal) pair within ``tolerance`` whose motion is free.

    As :class:`rx200_opt.planning.rrt.RRT`: candidates by distance, nearest first; the motion onto
    the goal is checked unless the node is the goal. Returns ``(node, goal, checks)``, node -1 for none.
    """
    m = goals.shape[0]
    dist = np.empty((last - first) * m)
    for i in range(first, last):
        for g in range(m):
            dist[(i - first) * m + g] = _norm(X[i], goals[g])
    checks = 0
    for flat in np.argsort(dist, kind="mergesort"):
        if dist[flat] > tolerance:
            break
        i, g = first + flat // m, flat % m
        if dist[flat] == 0.0:
            return i, g, checks
        ok, c = edge_free(F, I, X[i], goals[g], resolution, S, stack)
        checks += c
        if ok:
            return i, g, checks
    return -1, -1, checks


@kernel
def rrt_loop(F: np.ndarray, I: np.ndarray, rng: np.random.Generator, X: np.ndarray, par: np.ndarray,
             root: np.ndarray, count: np.ndarray, limits: np.ndarray, goals: np.ndarray, settings: np.ndarray,
             state: np.ndarray) -> None:  # fmt: skip
    """The report's RRT iterations (:class:`rx200_opt.planning.rrt.RRT`) on tree 0.

    Args:
        F: The compiled world's floats (:mod:`rx200_opt.collision.layout`).
        I: Its pairs.
        rng: The call's generator.
        X: The tree's nodes (1, capacity, nq) [rad].
        par: Each node's parent (1, capacity), -1 at the root.
        root: Each node's root (1, capacity).
        count: Nodes in the tree (1,).
        limits: Lower and upper joint limits (2, nq) [rad].
        goals: The goal configurations (m, nq) [rad].
        settings: ``(step, goal_bias, goal_tolerance, resolution, max_iterations, check_limit, room)``.
        state: ``(outcome, iterations, checks, node, goal)``: on SOLVED the node the path leaves
            the tree from and the goal it ends on.
    """
    step, bias, tolerance, resolution = settings[0], settings[1], settings[2], settings[3]
    cap, nq, m = X.shape[1], X.shape[2], goals.shape[0]
    S = np.empty((4, nq))
    stack = np.empty((RUNS, 2), dtype=np.int64)
    target = np.empty(nq)
    outcome, done = PAUSED, 0
    while True:
        if state[2] >= settings[5]:
            outcome = SPENT
            break
        if done >= settings[4]:
            break
        if count[0] + settings[6] > cap:
            outcome = FULL
            break
        done += 1
        state[1] += 1
        if rng.random() < bias:
            target[:] = goals[0 if m == 1 else rng.integers(0, m)]
        else:
            for j in range(nq):
                target[j] = rng.uniform(limits[0, j], limits[1, j])
        before = count[0]
        st, _, c = _extend(F, I, X, par, root, count, 0, target, step, math.inf, resolution, S, stack)
        state[2] += c
        if st == TRAPPED:
            continue
        node, g, c = _goal_reached(F, I, X[0], before, count[0], goals, tolerance, resolution, S, stack)
        state[2] += c
        if node >= 0:
            outcome = SOLVED
            state[3], state[4] = node, g
            break
    state[0] = outcome


@kernel(inline="always")
def _length(W: np.ndarray, n: int) -> float:
    """Length [rad] of the polyline ``W[:n]``."""
    s = 0.0
    for i in range(n - 1):
        s += _norm(W[i], W[i + 1])
    return s


#: Slots of the smoother's table of checked motions (:func:`_edge_known`, a power of two): half of
#: them are filled at most, and motions met after that are checked again.
MEMO = 2048


@kernel(inline="always")
def _slot(memo: np.ndarray, key: int) -> int:
    """The table slot (in ``1 .. MEMO``) of the motion ``key``: where it is stored, or the empty one it would go to."""
    h = ((key >> 31) * 40503 + (key & 0x7FFFFFFF) * 9973) & (MEMO - 1)
    while memo[1 + h] != 0 and (memo[1 + h] >> 1) - 1 != key:
        h = (h + 1) & (MEMO - 1)
    return 1 + h


@kernel(inline="always")
def _edge_known(F: np.ndarray, I: np.ndarray, W: np.ndarray, ids: np.ndarray, a: int, b: int, resolution: float,
                S: np.ndarray, stack: np.ndarray, memo: np.ndarray) -> tuple[bool, int]:  # fmt: skip
    """:func:`edge_free` of ``W[a] -> W[b]``, unless that motion's verdict is remembered: (free, checks made).

    A waypoint keeps its identity (``ids``) while the smoother moves it about the array, so a
    motion checked once is not checked again: the same verdict, fewer checks. ``memo`` (``MEMO +
    1``,) holds the count of motions stored, then a hash table of them, each as ``2 (key + 1) +
    free`` (0: an empty slot).
    """
    key = ids[a] * 2**31 + ids[b]
    slot = _slot(memo, key)
    if memo[slot] != 0:
        return memo[slot] & 1 == 1, 0
    ok, c = edge_free(F, I, W[a], W[b], resolution, S, stack)
    if memo[0] < MEMO // 2:
        memo[0] += 1
        memo[slot] = 2 * (key + 1) + (1 if ok else 0)
    return ok, c


@kernel
def _collapse(W: np.ndarray, ids: np.ndarray, n: int) -> int:
    """Drop the waypoints of ``W[:n]`` (and ``ids``) that lie straight on between their neighbours: the new n.

    A walk's nodes lie on one line: dropping them changes no motion, and Algorithm 2's random
    pairs then fall on the path's corners.
    """
    if n < 3:
        return n
    m = 1
    for i in range(1, n - 1):
        nu, nv, dot = 0.0, 0.0, 0.0
        for j in range(W.shape[1]):
            u, v = W[i, j] - W[m - 1, j], W[i + 1, j] - W[i, j]
            nu, nv, dot = nu + u * u, nv + v * v, dot + u * v
        if not (nu > 0.0 and nv > 0.0 and dot >= (1.0 - COLLINEAR) * math.sqrt(nu * nv)):
            W[m], ids[m] = W[i], ids[i]
            m += 1
    W[m], ids[m] = W[n - 1], ids[n - 1]
    return m + 1


@kernel
def _certify(F: np.ndarray, I: np.ndarray, W: np.ndarray, ids: np.ndarray, n: int, resolution: float,
             S: np.ndarray, stack: np.ndarray, memo: np.ndarray) -> tuple[bool, int]:  # fmt: skip
    """Whether every motion of ``W[:n]`` is free at its samples every ``resolution`` (those not known checked)."""
    checks = 0
    for i in range(n - 1):
        ok, c = _edge_known(F, I, W, ids, i, i + 1, resolution, S, stack, memo)
        checks += c
        if not ok:
            return False, checks
    return True, checks


@kernel
def _reduce(F: np.ndarray, I: np.ndarray, W: np.ndarray, ids: np.ndarray, n: int, resolution: float, S: np.ndarray,
            stack: np.ndarray, memo: np.ndarray) -> tuple[int, int]:  # fmt: skip
    """:func:`rx200_opt.planning.smoothing.reduce_vertices` in place on ``W[:n]`` (and ``ids``): (new n, checks)."""
    if n < 3:
        return n, 0
    keep = np.empty(n, dtype=np.int64)
    keep[0], m, i, checks = 0, 1, 0, 0
    while i < n - 1:
        for j in range(n - 1, i, -1):
            ok = j == i + 1
            if not ok:
                ok, c = _edge_known(F, I, W, ids, i, j, resolution, S, stack, memo)
                checks += c
            if ok:
                keep[m] = j
                m += 1
                i = j
                break
    for k in range(m):
        W[k] = W[keep[k]]
        ids[k] = ids[keep[k]]
    return m, checks


@kernel
def _shortcut(F: np.ndarray, I: np.ndarray, rng: np.random.Generator, W: np.ndarray, ids: np.ndarray, n: int,
              maxiter: int, resolution: float, S: np.ndarray, stack: np.ndarray,
              memo: np.ndarray) -> tuple[int, int]:  # fmt: skip
    """The report's Algorithm 2 (:func:`rx200_opt.planning.smoothing.shortcut`) in place on ``W[:n]``: (new n, checks).

    The random waypoint pairs come from numba's ``integers``, which draws differently from numpy's.
    """
    checks = 0
    for _ in range(maxiter):
        if n < 3:
            break
        p1, p2 = int(rng.integers(0, n)), int(rng.integers(0, n))
        a, b = min(p1, p2), max(p1, p2)
        if b - a < 2:
            continue
        ok, c = _edge_known(F, I, W, ids, a, b, resolution, S, stack, memo)
        checks += c
        if ok:
            for k in range(b, n):
                W[a + 1 + k - b] = W[k]
                ids[a + 1 + k - b] = ids[k]
            n -= b - a - 1
    return n, checks


@kernel(inline="always")
def _point_on(W: np.ndarray, cum: np.ndarray, n: int, s: float, out: np.ndarray) -> int:
    """The point at arc length ``s`` of ``W[:n]`` into ``out``; its segment."""
    i: int = min(max(int(np.searchsorted(cum[:n], s, side="right")) - 1, 0), n - 2)
    f = (s - cum[i]) / max(cum[i + 1] - cum[i], 1e-12)
    for j in range(W.shape[1]):
        out[j] = W[i, j] + f * (W[i + 1, j] - W[i, j])
    return i


@kernel
def _partial(F: np.ndarray, I: np.ndarray, rng: np.random.Generator, W: np.ndarray, ids: np.ndarray, n: int,
             iterations: int, max_empty: int, snap: float, gain: float, resolution: float, S: np.ndarray,
             stack: np.ndarray, memo: np.ndarray, fresh: int) -> tuple[int, int]:  # fmt: skip
    """:func:`rx200_opt.planning.smoothing.partial_shortcut` in place on ``W[:n]`` (same draws): (new n, checks).

    A shortcut is tried only when it would shorten the path by at least ``gain`` of its length
    (0: by anything). The points it tries get new identities, ``fresh`` and up (:func:`_edge_known`).
    """
    nq = W.shape[1]
    cum = np.empty(W.shape[0])
    P1, P2 = np.empty(nq), np.empty(nq)
    new = np.empty_like(W)
    new_ids = np.empty_like(ids)
    empty = checks = 0
    for _ in range(iterations):
        if n < 3 or empty >= max_empty:
            break
        cum[0] = 0.0
        for i in range(n - 1):
            cum[i + 1] = cum[i] + _norm(W[i], W[i + 1])
        u1, u2 = rng.uniform(0.0, cum[n - 1]), rng.uniform(0.0, cum[n - 1])
        s1, s2 = min(u1, u2), max(u1, u2)
        i1, i2 = _point_on(W, cum, n, s1, P1), _point_on(W, cum, n, s2, P2)
        if i1 == i2:
            empty += 1
            continue
        m = i1 + 1
        new[:m], new_ids[:m] = W[:m], ids[:m]
        if s1 - cum[i1] >= snap:
            new[m], new_ids[m] = P1, fresh
            m += 1
        if cum[i2 + 1] - s2 >= snap:
            new[m], new_ids[m] = P2, fresh + 1
            m += 1
        new[m : m + n - i2 - 1], new_ids[m : m + n - i2 - 1] = W[i2 + 1 : n], ids[i2 + 1 : n]
        m += n - i2 - 1
        if _length(new, m) >= (1.0 - gain) * cum[n - 1] - 1e-9:
            empty += 1
            continue
        head = i1 + (1 if s1 - cum[i1] >= snap else 0)
        ok, c = _edge_known(F, I, new, new_ids, head, head + 1, resolution, S, stack, memo)
        checks += c
        fresh += 2
        if ok:
            W[:m], ids[:m] = new[:m], new_ids[:m]
            n, empty = m, 0
        else:
            empty += 1
    return n, checks


@kernel
def shortcut_path(F: np.ndarray, I: np.ndarray, rng: np.random.Generator, W: np.ndarray, n: int,
                  settings: np.ndarray) -> tuple[int, int, bool]:  # fmt: skip
    """:func:`rx200_opt.planning.smoothing.smooth`, in place on ``W[:n]``: (new n, checks, every motion checked).

    Straight runs of waypoints merged first (:func:`_collapse`), then (``shorten``) vertex
    reduction, Algorithm 2, and (``shorten``) partial shortcuts and reduction, without the goal
    re-aiming. After the reduction, Algorithm 2's random pairs are mostly motions the reduction
    found blocked (remembered, so not checked again); before it, most of the checks of its free
    pairs went on motions the reduction would replace. Last, every
    motion of the result not checked on the way (pieces of earlier motions, walks merged) is
    checked at ``resolution``: the third value says whether all are free there (then every
    sample of the path every ``resolution`` is, by the core's verdicts).

    Args:
        F: The compiled world's floats (:mod:`rx200_opt.collision.layout`).
        I: Its pairs.
        rng: The call's generator.
        n: Waypoints in ``W``.
        W: The path in its first ``n`` rows; at least ``n + iterations + 2`` rows (partial
            shortcuts may add a point each).
        settings: ``(resolution, maxiter, shorten, iterations, max_empty, snap, gain)``
            (``gain``: :func:`_partial`).
    """
    resolution = settings[0]
    S = np.empty((4, W.shape[1]))
    stack = np.empty((RUNS, 2), dtype=np.int64)
    ids = np.arange(W.shape[0])
    memo = np.zeros(MEMO + 1, dtype=np.int64)
    n0 = n
    n, checks = _collapse(W, ids, n), 0
    if settings[2] != 0.0:
        n, checks = _reduce(F, I, W, ids, n, resolution, S, stack, memo)
    n, c = _shortcut(F, I, rng, W, ids, n, int(settings[1]), resolution, S, stack, memo)
    checks += c
    if settings[2] != 0.0:
        n, c = _partial(F, I, rng, W, ids, n, int(settings[3]), int(settings[4]), settings[5], settings[6],
                        resolution, S, stack, memo, n0)  # fmt: skip
        checks += c
        n, c = _reduce(F, I, W, ids, n, resolution, S, stack, memo)
        checks += c
    ok, c = _certify(F, I, W, ids, n, resolution, S, stack, memo)
    return n, checks + c, ok
