"""Trajectory timing side by side: blended, TOPP-RA in the checked corridor and on the optimiser's path, the optimiser.

Paths (every one reported, none dropped from a total or a worst case):

- the planner corpus: the scenes and grasp-to-grasp problems of ``benchmarks/planning_scenes.py``,
  planned with ``plan(..., check_resolution=0.0025)``;
- the report's swap mission (blocks at (-0.100, 0.225) m and (0.100, 0.225) m swapped through
  (0.250, 0.075) m): seven motions, each lift, planned transfer, descent, the carried block attached;
- the motions the tasks request: the free-space moves recorded from task runs
  (``rx200_opt/bench/sets/task_*.json``, each in the world of its moment), planned here.

Each path is timed four ways, in one run, with the same limits and checker:

- (a) blended: ``time_path(method="blended")``, ruckig through the waypoints;
- (b) TOPP-RA in the corridor (``toppra``, velocity and acceleration limits, no jerk) along the
  checked polyline with its corners rounded by quadratic blends as far as the collision checks
  allow: from blends reaching the segments' midpoints, the corner nearest to a collision is rounded
  half as far, until the trajectory is free; a corner that cannot be rounded is a stop;
- (c) TOPP-RA (velocity and acceleration) on the optimiser's own path (its B-spline as a clamped
  cubic spline through its knots, the same curve): the time-optimal parameterisation of that shape
  without the jerk limit;
- (d) the optimiser: ``time_path(method="optimal")`` (the blended trajectory where the optimiser
  fails or is slower: counted as fallbacks).

Every trajectory, the references' too, is re-checked by this file's own check, not by the producer's
``validate()``: positions every 0.5 ms (and in between until no joint moves more than 0.0025 rad
between two samples, half the validator's 0.005 rad), collisions there with a checker built here,
the joint range there, velocities and accelerations by central finite differences of those
positions against the limits (tolerances 1e-4 and 1 % of the limits: a finite difference of the
acceleration across a jerk switch is off by up to a third of the jerk step times 0.5 ms, 0.7 % of
the limit).

Compute times: per path the median of ``--repeats`` runs (>= 10), taken round robin over paths and
methods; then median and 95th percentile over paths; the load average is stated.

Run: ``python benchmarks/timing.py`` (or ``rx200-opt bench timing``); writes
``benchmarks/results/timing.md`` and ``benchmarks/results/timing_swap_*.png``.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # planning_scenes, beside this file

import planning_scenes

from rx200_opt import CollisionChecker, Limits, Robot, Scene, ik, plan, time_path, validate
from rx200_opt.errors import PlanningError, RX200Error
from rx200_opt.plot import plot_joints, plot_tool_path
from rx200_opt.timing import ACCELERATION_TIME, JERK_TIME, Trajectory

RESULTS = Path(__file__).resolve().parent / "results"
PLAN_OPTIONS = {"check_resolution": 0.0025}
#: The independent check: sample period [s], largest joint step between collision samples [rad]
#: (half the validator's COLLISION_STEP), tolerances of the finite-difference limit checks.
CHECK_PERIOD, CHECK_STEP = 5e-4, 0.0025
VELOCITY_TOLERANCE, ACCELERATION_TOLERANCE = 1e-4, 0.01
METHODS = ("blended", "corridor", "own_path", "optimal")
LABELS = {
    "blended": "(a) blended",
    "corridor": "(b) TOPP-RA, corridor",
    "own_path": "(c) TOPP-RA, optimiser's path",
    "optimal": "(d) optimiser",
}
SWAP_A, SWAP_B, SWAP_C = (-0.100, 0.225), (0.100, 0.225), (0.250, 0.075)
HOVER, LIFT = 0.06, 0.006


def _toppra():
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("ERROR")
    logging.getLogger("toppra").setLevel(logging.ERROR)
    return ta, algo, constraint


# ----------------------------------------------------------------------------------------------
# the independent check
# ----------------------------------------------------------------------------------------------


@dataclass
class Check:
    collisions: int = 0
    out_of_range: int = 0
    velocity: float = 0.0  # largest |qd| / limit, by finite differences
    acceleration: float = 0.0  # largest |qdd| / limit
    samples: int = 0

    @property
    def free(self) -> bool:
        return self.collisions == 0 and self.out_of_range == 0

    @property
    def within_limits(self) -> bool:
        return self.velocity <= 1 + VELOCITY_TOLERANCE and self.acceleration <= 1 + ACCELERATION_TOLERANCE

    @property
    def ok(self) -> bool:
        return self.free and self.within_limits


def independent_check(positions, T: float, limits: Limits, checker: CollisionChecker) -> Check:
    """Re-check a trajectory given as ``positions(t) -> (N, 5)`` over [0, T], without validate()."""
    n = max(2, math.ceil(T / CHECK_PERIOD) + 1)
    t = np.linspace(0.0, T, n)
    dt = t[1] - t[0]
    Q = positions(t)
    V = (Q[2:] - Q[:-2]) / (2 * dt)
    A = (Q[2:] - 2 * Q[1:-1] + Q[:-2]) / dt**2
    # collision samples: the grid, refined where a joint moves more than CHECK_STEP between two
    tc, Qc = t, Q
    for _ in range(12):
        gap = np.abs(np.diff(Qc, axis=0)).max(axis=1) > CHECK_STEP
        if not gap.any():
            break
        k = np.flatnonzero(gap)
        tm = 0.5 * (tc[k] + tc[k + 1])
        tc = np.sort(np.concatenate((tc, tm)))
        Qc = positions(tc)
    lo, hi = checker.robot.lower, checker.robot.upper
    return Check(
        collisions=int((~checker.are_free(Qc)).sum()),
        out_of_range=int(np.any((Qc < lo - 1e-9) | (Qc > hi + 1e-9), axis=1).sum()),
        velocity=float(np.max(np.abs(V) / limits.velocity)) if len(V) else 0.0,
        acceleration=float(np.max(np.abs(A) / limits.acceleration)) if len(A) else 0.0,
        samples=len(tc),
    )


# ----------------------------------------------------------------------------------------------
# TOPP-RA references
# ----------------------------------------------------------------------------------------------


def _topp(path, limits: Limits, gridpoints: np.ndarray | None = None):
    """TOPP-RA with velocity and acceleration limits along a toppra path, rest to rest (None if it fails)."""
    _, algo, constraint = _toppra()
    vel = constraint.JointVelocityConstraint(np.column_stack((-limits.velocity, limits.velocity)))
    acc = constraint.JointAccelerationConstraint(np.column_stack((-limits.acceleration, limits.acceleration)))
    kw = {} if gridpoints is None else {"gridpoints": gridpoints}
    try:
        return algo.TOPPRA([vel, acc], path, parametrizer="ParametrizeConstAccel", **kw).compute_trajectory(0, 0)
    except Exception:  # toppra raises assorted errors on paths it cannot parametrise
        return None


def _rounded_pieces(W: np.ndarray, f: np.ndarray) -> list[np.ndarray]:
    """The polyline W with each interior corner k rounded by a quadratic blend over a fraction f[k] of
    its two segments, as dense points; split into pieces at the corners with f = 0 (stops)."""
    pieces, cur = [], [W[0]]
    K = len(W)
    for k in range(1, K):
        a = W[k - 1] + (f[k - 1] if k - 1 > 0 else 0.0) * (W[k] - W[k - 1])
        if k == K - 1 or f[k] == 0.0:
            b = W[k]
        else:
            b = W[k] - f[k] * (W[k] - W[k - 1])
        m = max(2, math.ceil(np.abs(b - a).max() / 0.01) + 1)
        cur += list(a + np.linspace(0.0, 1.0, m)[1:, None] * (b - a))
        if k == K - 1:
            break
        if f[k] == 0.0:
            pieces.append(np.array(cur))
            cur = [W[k]]
            continue
        c = W[k] + f[k] * (W[k + 1] - W[k])
        m = max(25, math.ceil(np.abs(c - b).max() / 0.002) + 1)  # a small blend is sharp: many points
        u = np.linspace(0.0, 1.0, m)[1:, None]
        cur += list((1 - u) ** 2 * b + 2 * u * (1 - u) * W[k] + u**2 * c)
    pieces.append(np.array(cur))
    return pieces


@dataclass
class Piecewise:
    """TOPP-RA trajectories played one after another (stops between them)."""

    trajs: list
    durations: list[float]

    @property
    def duration(self) -> float:
        return float(sum(self.durations))

    def positions(self, t: np.ndarray) -> np.ndarray:
        out = np.empty((len(t), 5))
        starts = np.concatenate(([0.0], np.cumsum(self.durations)))
        for i, tr in enumerate(self.trajs):
            sel = (t >= starts[i]) & ((t < starts[i + 1]) | (i == len(self.trajs) - 1))
            out[sel] = tr(np.clip(t[sel] - starts[i], 0.0, self.durations[i]))
        return out


def corridor_toppra(W: np.ndarray, limits: Limits, checker: CollisionChecker) -> tuple[Piecewise | None, dict]:
    """(b): TOPP-RA along the checked polyline, corners rounded as far as the collision checks allow."""
    ta, _, _ = _toppra()
    K = len(W)
    f = np.full(K, 0.5)
    f[0] = f[-1] = 0.0
    rounds = 0

    def build(f):
        trajs, durs = [], []
        for pts in _rounded_pieces(W, f):
            s = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))))
            keep = np.concatenate(([True], np.diff(s) > 1e-12))
            ss = s[keep] / s[keep][-1]
            # the grid at the dense points (the blends' curvature starts and ends there), at most 1000
            grid = ss[np.unique(np.linspace(0, len(ss) - 1, min(len(ss), 1000)).astype(int))]
            tr = _topp(ta.SplineInterpolator(ss, pts[keep]), limits, grid)
            if tr is None:
                return None
            trajs.append(tr)
            durs.append(float(tr.duration))
        return Piecewise(trajs, durs)

    while True:
        rounds += 1
        pw = build(f)
        if pw is None:
            return None, {"rounds": rounds}
        T = pw.duration
        t = np.linspace(0.0, T, max(2, math.ceil(T / 2e-3)))
        Q = pw.positions(t)
        bad = np.flatnonzero(~checker.are_free(Q))
        if bad.size == 0 or rounds > 40:
            return pw, {"rounds": rounds, "stops": int((f[1:-1] == 0).sum()), "collides": bool(bad.size)}
        # the corner nearest (in joint space) to the first collision is rounded half as far
        q = Q[bad[0]]
        k = 1 + int(np.argmin(np.linalg.norm(W[1:-1] - q, axis=1))) if K > 2 else None
        if k is None or f[k] == 0.0:
            # a collision on a straight part (the spline's wiggle at a stop): stop at every corner
            if np.all(f[1:-1] == 0.0):
                return pw, {"rounds": rounds, "stops": K - 2, "collides": True}
            f[1:-1] = np.where(f[1:-1] < 0.05, 0.0, f[1:-1] / 2)
            continue
        f[k] = 0.0 if f[k] < 0.05 else f[k] / 2


def own_path_toppra(traj: Trajectory, limits: Limits):
    """(c): TOPP-RA on the optimiser's path: its shape, re-parameterised by joint-space arc length.

    The spline's own time parameter has a zero derivative at both rests, where TOPP-RA's path
    parameterisation is singular (its discretisation then exceeded the acceleration limit by 2 %);
    by arc length the path is regular: points every 0.005 rad of arc, a cubic spline through them,
    the TOPP-RA grid at those points (at most 1000).
    """
    ta, _, _ = _toppra()
    t = np.linspace(0.0, traj.duration, max(200, math.ceil(traj.duration / 1e-3)))
    Q = traj.sample(t)[0]
    s = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))))
    pick = np.unique(np.searchsorted(s, np.linspace(0.0, s[-1], max(20, math.ceil(s[-1] / 0.005) + 1))))
    pick = np.unique(np.concatenate((pick[pick < len(s)], [len(s) - 1])))
    ss, P = s[pick] / s[-1], Q[pick]
    keep = np.concatenate(([True], np.diff(ss) > 1e-9))
    ss, P = ss[keep], P[keep]
    grid = ss[np.unique(np.linspace(0, len(ss) - 1, min(len(ss), 1000)).astype(int))]
    return _topp(ta.SplineInterpolator(ss, P), limits, grid)


# ----------------------------------------------------------------------------------------------
# one path
# ----------------------------------------------------------------------------------------------


@dataclass
class PathResult:
    label: str
    group: str
    W: np.ndarray
    checker: CollisionChecker
    durations: dict[str, float] = field(default_factory=dict)
    checks: dict[str, Check] = field(default_factory=dict)
    compute_ms: dict[str, float] = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    corridor: dict = field(default_factory=dict)
    trajectories: dict = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)
    verify: CollisionChecker | None = None


def run_path(label: str, group: str, W: np.ndarray, limits: Limits, checker: CollisionChecker) -> PathResult:
    """Time W four ways and re-check every result independently."""
    own = CollisionChecker(checker.robot, checker.scene.copy(), margin=checker.margin)  # the scene as it is now
    for name in checker.excluded:
        own.set_excluded((*own.excluded, name))
    verify = CollisionChecker(checker.robot, checker.scene.copy(), margin=checker.margin)
    verify.set_excluded(own.excluded)
    r = PathResult(label, group, W, own, verify=verify)
    for m in ("blended", "optimal"):
        try:
            traj = time_path(W, limits, m, own)
        except RX200Error as exc:
            r.failures.append(f"{m}: {type(exc).__name__}: {exc}")
            continue
        r.trajectories[m] = traj
        r.durations[m] = traj.duration
        r.checks[m] = independent_check(lambda t, tr=traj: tr.sample(t)[0], traj.duration, limits, verify)
    opt = r.trajectories.get("optimal")
    if opt is not None:
        r.stats = {k: v for k, v in opt.stats.items() if k not in ("path_waypoints", "trace", "optimised")}
        shape = opt if opt.method == "optimal" else opt.stats.get("optimised")
        if shape is not None:
            tr = own_path_toppra(shape, limits)
            if tr is not None:
                r.durations["own_path"] = float(tr.duration)
                r.checks["own_path"] = independent_check(tr, float(tr.duration), limits, verify)
                r.stats["optimiser_duration"] = shape.duration
    pw, info = corridor_toppra(W, limits, own)
    r.corridor = info
    if pw is not None:
        r.durations["corridor"] = pw.duration
        r.checks["corridor"] = independent_check(pw.positions, pw.duration, limits, verify)
    return r


def measure(results: list[PathResult], limits: Limits, repeats: int) -> None:
    """Compute times [ms]: per path the median of ``repeats`` runs, round robin over paths and methods."""
    runs: dict[tuple[int, str], list[float]] = {}
    for _ in range(repeats):
        for i, r in enumerate(results):
            for m in ("blended", "optimal"):
                if m in r.trajectories:
                    t0, c0 = time.perf_counter(), time.process_time()
                    time_path(r.W, limits, m, r.checker)
                    runs.setdefault((i, m), []).append(time.perf_counter() - t0)
                    runs.setdefault((i, m + "_cpu"), []).append(time.process_time() - c0)
            opt = r.trajectories.get("optimal")
            shape = None if opt is None else (opt if opt.method == "optimal" else opt.stats.get("optimised"))
            if shape is not None:
                t0 = time.perf_counter()
                own_path_toppra(shape, limits)
                runs.setdefault((i, "own_path"), []).append(time.perf_counter() - t0)
    for (i, m), v in runs.items():
        results[i].compute_ms[m] = 1e3 * float(np.median(v))


def certification(results: list[PathResult], limits: Limits, repeats: int = 5) -> list[str]:
    """validate() against validate(certify=True) on every path's (a), (d) and rest-to-rest trajectories.

    CPU time per call (median of ``repeats``), verdicts, and whether the benchmark's own check finds
    the trajectory colliding: a certified check must reject every trajectory that one finds
    colliding (it proves the motion free, the benchmark's check only samples it more finely).
    """
    rows = []
    for r in results:
        for m in ("rest", "blended", "optimal"):
            traj = r.trajectories.get(m)
            if traj is None and m == "rest":
                try:
                    traj = time_path(r.W, limits, "rest", r.checker)
                except RX200Error:
                    continue
                r.trajectories["rest"] = traj
                r.checks["rest"] = independent_check(lambda t, tr=traj: tr.sample(t)[0], traj.duration, limits,
                                                     r.verify)  # fmt: skip
            if traj is None:
                continue
            cpu: dict[bool, list[float]] = {False: [], True: []}
            ok = {}
            for _ in range(repeats):
                for cert in (False, True):
                    c0 = time.process_time()
                    ok[cert] = validate(traj, r.checker, limits, certify=cert).ok
                    cpu[cert].append(time.process_time() - c0)
            rows.append((m, r, ok, {k: 1e3 * float(np.median(v)) for k, v in cpu.items()}))
    md = [
        "| trajectories | n | validate() CPU median [ms] | certify=True CPU median [ms] | ratio of medians | "
        "passing validate() | passing certify=True | colliding by the benchmark's check | of those, certify=True "
        "rejects |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for m, label in (("rest", "rest to rest (the planner's straight segments)"), ("blended", "(a) blended"),
                     ("optimal", "(d) optimiser")):  # fmt: skip
        sel = [x for x in rows if x[0] == m]
        if not sel:
            continue
        a = np.median([x[3][False] for x in sel])
        b = np.median([x[3][True] for x in sel])
        coll = [x for x in sel if not x[1].checks[m].free]
        md.append(
            f"| {label} | {len(sel)} | {a:.2f} | {b:.2f} | {b / a:.2f} | {sum(x[2][False] for x in sel)} | "
            f"{sum(x[2][True] for x in sel)} | {len(coll)} | {sum(not x[2][True] for x in coll)} |"
        )
    refused = [f"{x[1].label} ({x[0]})" for x in rows if x[2][False] and not x[2][True]]
    md += ["", f"Passing validate() but not certify=True: {', '.join(refused) or 'none'}."]
    return md


# ----------------------------------------------------------------------------------------------
# the paths
# ----------------------------------------------------------------------------------------------


def corpus(robot: Robot, limits: Limits, per_scene: int, seed: int) -> tuple[list[PathResult], list[str]]:
    out, skipped = [], []
    for f in sorted(planning_scenes.SCENES_DIR.glob("*.json")):
        scene = Scene.load(f)
        checker = CollisionChecker(robot, scene)
        for k, prob in enumerate(planning_scenes.problems(f.stem, scene, robot, checker, n=per_scene)):
            try:
                path = plan(checker, prob.start, prob.goals, seed=seed + k, time_limit=1.0, **PLAN_OPTIONS)
            except PlanningError as exc:
                skipped.append(f"{prob.name} ({type(exc).__name__})")
                continue
            out.append(_report(run_path(prob.name, "corpus", np.asarray(path.waypoints), limits, checker)))
    return out, skipped


def task_motions(limits: Limits, seed: int) -> tuple[list[PathResult], list[str]]:
    from rx200_opt.bench.problems import checker_for, load_set, shipped_sets

    out, skipped = [], []
    sets = shipped_sets()
    for name in sorted(n for n in sets if n.startswith("task_")):
        for k, prob in enumerate(load_set(sets[name])):
            checker = checker_for(prob.world)
            try:
                path = plan(checker, prob.start_array, prob.goals_array, seed=seed + k, time_limit=1.0, **PLAN_OPTIONS)
            except PlanningError as exc:
                skipped.append(f"{prob.name} ({type(exc).__name__})")
                continue
            out.append(_report(run_path(prob.name, "tasks", np.asarray(path.waypoints), limits, checker)))
    return out, skipped


def _grasp(robot: Robot, xy, z: float, q0) -> np.ndarray:
    return np.asarray(ik.top_down(robot, (xy[0], xy[1], z), 0.0, q0)[0].q)


def swap_mission(robot: Robot, limits: Limits, seed: int) -> list[PathResult]:
    """The swap of the report's Fig. 3 as seven motions: lift, planned transfer, descent each."""
    scene = Scene.packaged("swap")
    checker = CollisionChecker(robot, scene)
    zc = scene.blocks["red_1"].position[2]
    home = np.zeros(robot.nq)
    steps = [
        ("home -> pick red at A", None, None, SWAP_A),
        ("carry red A -> C", "red_1", SWAP_A, SWAP_C),
        ("C -> pick blue at B", None, SWAP_C, SWAP_B),
        ("carry blue B -> A", "blue_1", SWAP_B, SWAP_A),
        ("A -> pick red at C", None, SWAP_A, SWAP_C),
        ("carry red C -> B", "red_1", SWAP_C, SWAP_B),
        ("B -> home", None, SWAP_B, None),
    ]
    q = home
    out = []
    for k, (label, carried, src, dst) in enumerate(steps):
        z0 = zc + LIFT if carried else zc
        if carried:
            scene.attach(carried)
        W = [q] if src is None else [_grasp(robot, src, z0, q), _grasp(robot, src, zc + HOVER, q)]
        goal = home if dst is None else _grasp(robot, dst, zc + HOVER, W[-1])
        path = plan(checker, W[-1], goal, seed=seed + k, time_limit=1.0, **PLAN_OPTIONS)
        W += list(path.waypoints[1:])
        if dst is not None:
            W.append(_grasp(robot, dst, z0, W[-1]))
        out.append(_report(run_path(label, "swap", np.array(W), limits, checker)))
        if carried:
            scene.detach(position=(dst[0], dst[1], zc), yaw=0.0)
        q = W[-1] if not carried else _grasp(robot, dst, zc, W[-1])
    return out


def _report(r: PathResult) -> PathResult:
    d = r.durations
    print(f"  {r.label}: K={len(r.W)} " + " ".join(f"{m}={d[m]:.3f}s" for m in METHODS if m in d)
          + (f" fallback: {r.stats['fallback'][:60]}" if "fallback" in r.stats else ""), flush=True)  # fmt: skip
    return r


# ----------------------------------------------------------------------------------------------
# tables
# ----------------------------------------------------------------------------------------------


def _f(x, nd: int = 3) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def _mark(r: PathResult, m: str) -> str:
    c = r.checks.get(m)
    if m not in r.durations or c is None:
        return "—"
    flags = []
    if c.collisions:
        flags.append("collides")
    if c.out_of_range:
        flags.append("range")
    if not c.within_limits:
        flags.append(f"v {c.velocity:.4f} a {c.acceleration:.3f}")
    return _f(r.durations[m]) + (f" ({', '.join(flags)})" if flags else "")


def path_table(results: list[PathResult]) -> list[str]:
    lines = [
        "| path | K | " + " | ".join(f"{LABELS[m]} [s]" for m in METHODS) + " | (d)/(a) | (d)/(c) | fallback |",
        "|---|---|" + "---|" * (len(METHODS) + 3),
    ]
    for r in results:
        d = r.durations
        da = d.get("optimal", math.nan) / d.get("blended", math.nan)
        dc = r.stats.get("optimiser_duration", math.nan) / d.get("own_path", math.nan)
        fb = r.stats.get("fallback", "")
        fb = "slower" if "slower" in fb else "one segment" if "straight segment" in fb else fb[:50]
        cells = " | ".join(_mark(r, m) for m in METHODS)
        lines.append(f"| {r.label} | {len(r.W)} | {cells} | {_f(da)} | {_f(dc)} | {fb} |")
    return lines


def totals(results: list[PathResult]) -> dict[str, float]:
    return {m: float(sum(r.durations.get(m, math.nan) for r in results)) for m in METHODS}


def group_table(groups: dict[str, list[PathResult]]) -> list[str]:
    lines = [
        "| paths | n | " + " | ".join(f"{LABELS[m]} [s]" for m in METHODS) + " | (d)/(a) | (d)/(b) | optimiser/(c) "
        "| (d) no slower than (a) | fallbacks |",
        "|---|---|" + "---|" * (len(METHODS) + 5),
    ]
    for name, rs in groups.items():
        t = totals(rs)
        own = [r for r in rs if "own_path" in r.durations]
        t["own_path"] = sum(r.durations["own_path"] for r in own) if own else math.nan
        oc = sum(r.stats["optimiser_duration"] for r in own) / t["own_path"] if own else math.nan
        nos = sum(r.durations.get("optimal", math.inf) <= r.durations.get("blended", 0) + 1e-9 for r in rs)
        fb = sum("fallback" in r.stats for r in rs)
        lines.append(
            f"| {name} | {len(rs)} | " + " | ".join(_f(t[m]) for m in METHODS)
            + f" | {_f(t['optimal'] / t['blended'])} | {_f(t['optimal'] / t['corridor'])} | {_f(oc)} "
            f"| {nos}/{len(rs)} | {fb} |"
        )  # fmt: skip
    return lines


def speed_table(results: list[PathResult]) -> list[str]:
    lines = [
        "| method | paths | wall median [ms] | wall p95 [ms] | wall max [ms] | CPU median [ms] | CPU p95 [ms] |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, what in (("blended", "(a) blended, with validation"), ("optimal", "(d) optimiser, with validation"),
                    ("own_path", "(c) TOPP-RA on the optimiser's path")):  # fmt: skip
        v = np.array([r.compute_ms[m] for r in results if m in r.compute_ms])
        c = np.array([r.compute_ms[m + "_cpu"] for r in results if m + "_cpu" in r.compute_ms])
        cpu = f"{np.median(c):.1f} | {np.percentile(c, 95):.1f}" if len(c) else "— | —"
        if len(v):
            wall = f"{np.median(v):.1f} | {np.percentile(v, 95):.1f} | {v.max():.1f}"
            lines.append(f"| {what} | {len(v)} | {wall} | {cpu} |")
    return lines


def sensitivity(robot: Robot, swap: list[PathResult]) -> list[str]:
    """Swap-mission totals of (a) and (d) for other acceleration and jerk ramp times (with the checker)."""
    lines = [
        "| acceleration ramp [s] | jerk ramp [s] | (a) blended [s] | (d) optimiser [s] | (d)/(a) | fallbacks |",
        "|---|---|---|---|---|---|",
    ]
    v = np.asarray(robot.velocity_limit, dtype=float)
    for at, jt in ((ACCELERATION_TIME, JERK_TIME), (0.2, JERK_TIME), (0.45, JERK_TIME),
                   (ACCELERATION_TIME, 0.02), (ACCELERATION_TIME, 0.1)):  # fmt: skip
        lim = Limits.default(robot).with_limits(acceleration=v / at, jerk=v / at / jt)
        a = d = 0.0
        fb = 0
        for r in swap:
            a += time_path(r.W, lim, "blended", r.checker).duration
            tr = time_path(r.W, lim, "optimal", r.checker)
            d += tr.duration
            fb += "fallback" in tr.stats
        tag = " (default)" if (at, jt) == (ACCELERATION_TIME, JERK_TIME) else ""
        lines.append(f"| {at:g}{tag} | {jt:g} | {a:.3f} | {d:.3f} | {d / a:.3f} | {fb} |")
    return lines


def _options(args: argparse.Namespace) -> str:
    """The command line's options that differ from the defaults, as they would be typed."""
    defaults = {"repeats": 10, "per_scene": 4, "seed": 0}
    out = [f" --{k.replace('_', '-')} {getattr(args, k)}" for k, v in defaults.items() if getattr(args, k) != v]
    if args.out != RESULTS / "timing.md":
        root = RESULTS.parent.parent
        out.append(f" --out {args.out.relative_to(root) if args.out.is_relative_to(root) else args.out}")
    return "".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=10, help="compute-time runs per path and method (>= 10)")
    ap.add_argument("--per-scene", type=int, default=4, help="problems per planner-benchmark scene")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=RESULTS / "timing.md")
    args = ap.parse_args(argv)
    robot = Robot()
    limits = Limits.default(robot)
    _toppra()
    load0 = os.getloadavg()
    t_start = time.time()
    print("swap mission:", flush=True)
    swap = swap_mission(robot, limits, args.seed)
    print("planner corpus:", flush=True)
    probs, skipped = corpus(robot, limits, args.per_scene, args.seed)
    print("task motions:", flush=True)
    tasks, skipped_t = task_motions(limits, args.seed)
    everything = swap + probs + tasks
    print(f"compute times: {args.repeats} rounds", flush=True)
    load1 = os.getloadavg()
    measure(everything, limits, args.repeats)
    load2 = os.getloadavg()
    print("sensitivity:", flush=True)
    sens = sensitivity(robot, swap)
    print("certified validation:", flush=True)
    cert = certification(everything, limits)

    tc = totals(probs)
    n_all = len(everything)
    no_slower = sum(r.durations.get("optimal", math.inf) <= r.durations.get("blended", 0) + 1e-9 for r in everything)
    own = [r for r in everything if "own_path" in r.durations]
    own_ratio = sum(r.stats["optimiser_duration"] for r in own) / sum(r.durations["own_path"] for r in own)
    own_worst = max(((r.stats["optimiser_duration"] / r.durations["own_path"], r.label) for r in own), default=(0, ""))
    over_c = sum(r.stats["optimiser_duration"] / r.durations["own_path"] > 1.10 for r in own)
    checked = [(r, m) for r in everything for m in ("blended", "optimal") if m in r.checks]
    bad = [(r.label, m) for r, m in checked if not r.checks[m].ok]
    bad_d = [b for b in bad if b[1] == "optimal"]
    opt_ms = np.array([r.compute_ms["optimal"] for r in everything if "optimal" in r.compute_ms])
    opt_cpu = np.array([r.compute_ms["optimal_cpu"] for r in everything if "optimal_cpu" in r.compute_ms])
    fallbacks = [r for r in everything if "fallback" in r.stats]
    fb_slower = sum("slower" in r.stats["fallback"] for r in fallbacks)
    fb_single = sum("straight segment" in r.stats["fallback"] for r in fallbacks)

    def goal(ok: bool) -> str:
        return "met" if ok else "**not met**"

    ratio = tc["optimal"] / tc["blended"]
    med, p95 = float(np.median(opt_ms)), float(np.percentile(opt_ms, 95))
    g = [
        ("(d)/(a) total over the planner corpus", ratio, "<= 0.85", ratio <= 0.85),
        (f"paths where (d) is no slower than (a), of {n_all}", no_slower / n_all, ">= 0.90", no_slower >= 0.9 * n_all),
        (f"optimiser / (c), total over the {len(own)} paths it shaped", own_ratio, "<= 1.10", own_ratio <= 1.10),
        (f"optimiser / (c), worst path ({own_worst[1]})", own_worst[0], "<= 1.10", own_worst[0] <= 1.10),
        (f"paths with optimiser / (c) above 1.10, of {len(own)}", over_c, "0", over_c == 0),
        (f"(d) failing the independent check, of {n_all} (its fallbacks to (a) included)", len(bad_d), "0",
         not bad_d),
        (f"(a) failing the independent check, of {n_all} (the reference; reported, below)", len(bad) - len(bad_d),
         "reported", None),
        ("(d) compute time per motion, wall clock, median [ms]", med, "<= 50", med <= 50),
        ("(d) compute time per motion, wall clock, p95 [ms]", p95, "<= 200", p95 <= 200),
        ("(d) compute time per motion, CPU, median [ms]", float(np.median(opt_cpu)), "<= 50", np.median(opt_cpu) <= 50),
        ("(d) compute time per motion, CPU, p95 [ms]", float(np.percentile(opt_cpu, 95)), "<= 200",
         np.percentile(opt_cpu, 95) <= 200),
        (f"fallbacks to blended, of {n_all}", len(fallbacks), "counted", None),
    ]  # fmt: skip
    ref_bad = {
        m: [r.label for r in everything if m in r.checks and not r.checks[m].ok] for m in ("corridor", "own_path")
    }
    md = [
        "# Trajectory timing benchmark (issue 12)",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}. Load average (1, 5, 15 min): {load0[0]:.2f} / {load0[1]:.2f} / {load0[2]:.2f} "
        f"at the start, {load1[0]:.2f} / {load1[1]:.2f} / {load1[2]:.2f} before and {load2[0]:.2f} / {load2[1]:.2f} / "
        f"{load2[2]:.2f} after the compute-time rounds (on 2 cores; other sessions' runs count in the load: compute "
        f"times are comparable only within this run). Run time {time.time() - t_start:.0f} s.",
        f"Limits: `Limits.default(robot)` = {limits!r}: velocity from the URDF (the servos' Velocity_Limit register, "
        f"3.14 rad/s; shoulder 1 rad/s as published); acceleration = velocity / {ACCELERATION_TIME} s and jerk = "
        f"acceleration / {JERK_TIME} s are **estimates** (the SDK's default accel_time, a ramp a sixth of it): see the "
        "sensitivity table. Torques (no payload) are checked by `validate()` as the defaults do.",
        f"Produced by `python benchmarks/timing.py{_options(args)}` (planner problems, swap-mission and task "
        f"plans from seed {args.seed}); every number below comes from this one run. Every path is listed; "
        "totals and worst cases include all of them. Each trajectory is re-checked by the benchmark's own check "
        f"(positions every {CHECK_PERIOD * 1e3:g} ms, collisions where no joint moves more than {CHECK_STEP} rad "
        "between samples with a checker built here, velocities and accelerations by finite differences), not by "
        "`validate()`.",
        "",
        "## Goals",
        "",
        "| goal | measured | target | |",
        "|---|---|---|---|",
        *[
            f"| {name} | {v if isinstance(v, int) else _f(float(v))} | {tgt} | {'' if ok is None else goal(ok)} |"
            for name, v, tgt, ok in g
        ],
        "",
        f"Fallbacks: {len(fallbacks)} of {n_all} paths returned the blended trajectory: {fb_single} single straight "
        f"segments (rest to rest is time-optimal there: not optimised), {fb_slower} where the optimiser's own "
        f"trajectory was slower, {len(fallbacks) - fb_slower - fb_single} where it found no valid one. "
        f"Independent check failures of (a)/(d): {', '.join(f'{a} {b}' for a, b in bad) or 'none'}. "
        f"References failing it (marked in the tables): (b) {len(ref_bad['corridor'])}, "
        f"(c) {len(ref_bad['own_path'])}.",
        "",
        "## Totals",
        "",
        *group_table({"planner corpus": probs, "swap mission": swap, "task motions": tasks, "all": everything}),
        "",
        "(c) is summed over the paths the optimiser shaped (not the single straight segments). "
        "(b) and (c) have no jerk limit; (b) stays in the corridor of the checked segments (rounded corners "
        "re-checked, stops where no rounding is free) and (c) follows the optimiser's own shape. `optimiser/(c)` "
        "compares the optimiser's own trajectory (also where a slower one was replaced by blended) with (c).",
        "",
        "## Compute time per motion",
        "",
        f"Per path the median of {args.repeats} runs (round robin over paths and methods), then over the {n_all} "
        "paths (the single straight segments included: there the optimal method costs the blended timing). "
        "Wall clock as a caller sees it at the load stated above, and the process's CPU time (`time.process_time`), "
        "which other processes' load inflates less:",
        "",
        *speed_table(everything),
        "",
        "## Sensitivity to the acceleration and jerk estimates (swap mission, with the checker)",
        "",
        *sens,
        "",
        "## Certified validation (`validate(..., certify=True)`)",
        "",
        "The validator samples collisions every 0.005 rad of joint motion; a graze thinner than that passes it. "
        "`certify=True` proves the motion between the samples free (a sample 6 mm beyond the margin vouches for "
        "every configuration within 6 mm of motion of any checked point, `CollisionChecker.lever_arms` bounding "
        "that motion; the rest is sampled again finer, 7 times). The optimiser validates its result this way; "
        "`blended` and `rest` validate by samples as the planner checks its path. Every path's trajectories, "
        "validated both ways in this run:",
        "",
        *cert,
        "",
        "## Swap mission (report Fig. 3)",
        "",
        *path_table(swap),
        "",
        "![swap tool path](timing_swap_tool.png)",
        "",
        "![swap carry motion, joints](timing_swap_joints.png)",
        "",
        "## Planner corpus",
        "",
        f"Problems without a path from plan() (not timed): {', '.join(skipped) or 'none'}.",
        "",
        *path_table(probs),
        "",
        "## Task motions",
        "",
        f"Recorded task queries without a path from plan(): {', '.join(skipped_t) or 'none'}.",
        "",
        *path_table(tasks),
    ]
    failures = [f"{r.label}: {f}" for r in everything for f in r.failures]
    if failures:
        md += ["", "## Timing failures (nothing returned)", "", *[f"- {f}" for f in failures]]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(md) + "\n")
    opt = [r.trajectories["optimal"] for r in swap if "optimal" in r.trajectories]
    plot_tool_path(opt, robot, Scene.packaged("swap"), args.out.parent / "timing_swap_tool.png",
                   title="swap mission, optimiser: tool path")  # fmt: skip
    carry = swap[1].trajectories.get("optimal")
    if carry is not None:
        plot_joints(carry, limits, args.out.parent / "timing_swap_joints.png", title=f"{swap[1].label}, {carry.method}")
    print("\n".join(md))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
