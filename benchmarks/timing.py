"""Trajectory timing: fixed (the SDK's hand-set times), rest, blended and TOPP-RA, side by side.

On the planner benchmark's problems (the scenes and grasp-to-grasp problems of
``benchmarks/planning_scenes.py``, planned with ``plan()``) and on the report's swap mission
(blocks at (-0.100, 0.225) m and (0.100, 0.225) m swapped through (0.250, 0.075) m), every path is
timed four ways on the same waypoints:

- fixed: ``time_path(method="fixed")``, moving_time 2.0 s and accel_time 0.3 s per waypoint (the
  Interbotix SDK's defaults, what the armlab starter code does);
- rest: ``time_path(method="rest")``, ruckig rest-to-rest, phase-synchronised;
- blended: ``time_path(method="blended")``, ruckig through the waypoints without stopping;
- TOPP-RA (``toppra``): velocity and acceleration limits (no jerk) along a cubic spline through the
  same waypoints, the time-optimal reference. It leaves the checked polyline: its largest
  deviation from it and whether its trajectory collides (dense check, the checker's margin) and
  breaks the velocity limit are reported.

Compute times: the timing alone (``validate_result=False``) and with the validation against the
checker that ``time_path`` always runs; per path the best of ``--repeats`` runs (the one least
disturbed on a shared machine), taken round robin over all paths and methods so that a burst of
load costs a path one run, not all of them; then median and 95th percentile over the paths. Every
returned trajectory is validated once more independently (``validate``): the violations column must
be zero.

Goals (issue 5): blended <= 0.85x rest and <= 0.35x fixed on the swap mission; within 1.25x of
TOPP-RA; <= 1 ms per path for the timing alone, <= 5 ms with validation; zero violations.

Run: ``python benchmarks/timing.py`` (or ``rx200-opt bench timing``); writes
``benchmarks/results/timing.md`` and the figures ``benchmarks/results/timing_swap_*.png``.
"""

from __future__ import annotations

import argparse
import itertools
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

import planning_scenes  # the planner benchmark's scenes and problems, reused as they are

from rx200_opt import CollisionChecker, Limits, Robot, Scene, ik, plan, time_path, validate
from rx200_opt.errors import PlanningError, TrajectoryError
from rx200_opt.plot import plot_joints, plot_tool_path
from rx200_opt.timing import COLLISION_STEP, JERK_TIME

RESULTS = Path(__file__).resolve().parent / "results"
#: The planner's final re-check every 0.0025 rad, finer than the validator's 0.005 rad samples: with
#: plan()'s default (0.01 rad) about one path in eight grazes an obstacle between its samples, which
#: the validation then finds and time_path refuses (as it must).
PLAN_OPTIONS = {"check_resolution": 0.0025}
METHODS = ("fixed", "rest", "blended")

#: The report's swap mission [m]: the two block places and the intermediate place.
SWAP_A, SWAP_B, SWAP_C = (-0.100, 0.225), (0.100, 0.225), (0.250, 0.075)
#: Pre-grasp height above the grasp (the tasks' approach clearance) and the lift-off height [m].
HOVER, LIFT = 0.06, 0.006


# ----------------------------------------------------------------------------------------------
# TOPP-RA reference
# ----------------------------------------------------------------------------------------------


def _toppra():
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("ERROR")
    logging.getLogger("toppra").setLevel(logging.ERROR)
    return ta, algo, constraint


def polyline_distance(Q: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Euclidean joint-space distance of each configuration from the polyline W [rad]."""
    best = np.full(len(Q), np.inf)
    for a, b in itertools.pairwise(W):
        d = b - a
        u = np.clip((Q - a) @ d / (d @ d), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(Q - (a + u[:, None] * d), axis=1))
    return best


@dataclass
class ToppResult:
    duration: float = math.nan
    compute: float = math.nan
    deviation: float = math.nan
    collides: bool = False
    over_velocity: float = math.nan
    failed: bool = False


def time_toppra(W: np.ndarray, limits: Limits, checker: CollisionChecker) -> ToppResult:
    """TOPP-RA on a cubic spline through W (velocity and acceleration limits), and its checks."""
    ta, algo, constraint = _toppra()
    t0 = time.perf_counter()
    try:
        ss = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))))
        path = ta.SplineInterpolator(ss / ss[-1], W)
        vel = constraint.JointVelocityConstraint(np.column_stack((-limits.velocity, limits.velocity)))
        acc = constraint.JointAccelerationConstraint(np.column_stack((-limits.acceleration, limits.acceleration)))
        traj = algo.TOPPRA([vel, acc], path, parametrizer="ParametrizeConstAccel").compute_trajectory(0, 0)
    except Exception:  # toppra raises assorted errors on paths it cannot parametrise
        return ToppResult(failed=True)
    compute = time.perf_counter() - t0
    if traj is None:
        return ToppResult(failed=True, compute=compute)
    T = float(traj.duration)
    # dense samples, thinned to at most COLLISION_STEP of joint motion apart, as validate() does
    t = np.linspace(0.0, T, max(2, int(T / 1e-4)))
    Q, QD = traj(t), traj(t, 1)
    s = np.concatenate(([0.0], np.cumsum(np.abs(np.diff(Q, axis=0)).max(axis=1))))
    keep = np.unique(np.searchsorted(s, np.arange(0.0, s[-1], 0.99 * COLLISION_STEP)))
    Qc = np.vstack((Q[keep], Q[-1]))
    return ToppResult(
        duration=T,
        compute=compute,
        deviation=float(polyline_distance(Q, W).max()),
        collides=not bool(checker.are_free(Qc).all()),
        over_velocity=float(np.max(np.abs(QD) / limits.velocity) - 1.0),
    )


# ----------------------------------------------------------------------------------------------
# One path, four ways
# ----------------------------------------------------------------------------------------------


@dataclass
class PathResult:
    label: str
    n_waypoints: int
    durations: dict[str, float] = field(default_factory=dict)
    timing_ms: dict[str, float] = field(default_factory=dict)
    validated_ms: dict[str, float] = field(default_factory=dict)
    checker_ms: dict[str, float] = field(default_factory=dict)
    samples: dict[str, int] = field(default_factory=dict)
    violations: int = 0
    failures: list[str] = field(default_factory=list)
    topp: ToppResult | None = None
    trajectories: dict = field(default_factory=dict)
    W: np.ndarray | None = None
    limits: Limits | None = None
    checker: CollisionChecker | None = None


class CountingChecker:
    """The checker, counting the configurations and the time spent in its batched calls."""

    def __init__(self, checker: CollisionChecker) -> None:
        self._checker = checker
        self.n = 0
        self.seconds = 0.0

    def __getattr__(self, name: str):
        return getattr(self._checker, name)

    def are_free(self, Q):
        t0 = time.perf_counter()
        out = self._checker.are_free(Q)
        self.seconds += time.perf_counter() - t0
        self.n += len(Q)
        return out


def run_path(label: str, W: np.ndarray, limits: Limits, checker: CollisionChecker, repeats: int) -> PathResult:
    """Time W with every method, validate, run TOPP-RA; the compute times come later (:func:`measure`)."""
    res = PathResult(label, len(W))
    res.W, res.limits = W, limits
    # a checker of its own on a copy of the scene as it is now: the swap mission moves blocks on
    res.checker = CollisionChecker(checker.robot, checker.scene.copy(), margin=checker.margin)
    for m in METHODS:
        try:
            traj = time_path(W, limits, m, checker)
        except TrajectoryError as exc:
            res.failures.append(f"{m}: {exc}")
            continue
        res.trajectories[m] = traj
        res.durations[m] = traj.duration
        res.violations += len(validate(traj, checker, limits).violations)
    res.topp = time_toppra(W, limits, checker)
    return res


def measure(results: list[PathResult], repeats: int) -> None:
    """Compute times [ms] of every path and method, timing alone and with validation: the best of ``repeats``.

    The runs go round robin over all paths and methods, ``repeats`` rounds, so a burst of load from
    another process on the shared machine costs each path at most one of its runs, not all of them;
    the best run per path is the one least disturbed.
    """
    jobs = [(r, m) for r in results for m in METHODS if m in r.durations]
    best = {(id(r), m, v): math.inf for r, m in jobs for v in ("alone", "validated", "checks")}
    for _ in range(repeats):
        for r, m in jobs:
            for v in (False, True):
                t0 = time.perf_counter()
                time_path(r.W, r.limits, m, r.checker, validate_result=v)
                key = (id(r), m, "validated" if v else "alone")
                best[key] = min(best[key], time.perf_counter() - t0)
            # the share of the collision checks, in a run of its own (the counting adds a little)
            counting = CountingChecker(r.checker)
            time_path(r.W, r.limits, m, counting)
            best[id(r), m, "checks"] = min(best[id(r), m, "checks"], counting.seconds)
            r.samples[m] = counting.n
    for r, m in jobs:
        r.timing_ms[m] = best[id(r), m, "alone"] * 1e3
        r.validated_ms[m] = best[id(r), m, "validated"] * 1e3
        r.checker_ms[m] = best[id(r), m, "checks"] * 1e3


# ----------------------------------------------------------------------------------------------
# The corpus: the planner benchmark's problems
# ----------------------------------------------------------------------------------------------


def corpus(robot: Robot, limits: Limits, repeats: int, per_scene: int, seed: int) -> tuple[list[PathResult], list]:
    out, skipped = [], []
    for f in sorted(planning_scenes.SCENES_DIR.glob("*.json")):
        scene = Scene.load(f)
        checker = CollisionChecker(robot, scene)
        for k, prob in enumerate(planning_scenes.problems(f.stem, scene, robot, checker, n=per_scene)):
            try:
                path = plan(checker, prob.start, prob.goals, seed=seed + k, time_limit=1.0, **PLAN_OPTIONS)
            except PlanningError as exc:
                print(f"  {prob.name}: no path ({type(exc).__name__}); skipped", flush=True)
                skipped.append(prob.name)
                continue
            r = run_path(prob.name, np.asarray(path.waypoints), limits, checker, repeats)
            r.trajectories.clear()
            out.append(r)
            print(f"  {prob.name}: K={r.n_waypoints} " + " ".join(f"{m}={d:.3f}s" for m, d in r.durations.items())
                  + f" topp={r.topp.duration:.3f}s", flush=True)  # fmt: skip
    return out, skipped


# ----------------------------------------------------------------------------------------------
# The report's swap mission
# ----------------------------------------------------------------------------------------------


def _grasp(robot: Robot, xy: tuple[float, float], z: float, q0: np.ndarray | None) -> np.ndarray:
    return np.asarray(ik.top_down(robot, (xy[0], xy[1], z), 0.0, q0)[0].q)


def swap_mission(robot: Robot, limits: Limits, repeats: int, seed: int):
    """The swap of the report's Fig. 3, as seven motions, each timed four ways.

    red_1 at A and blue_1 at B: home -> pick red at A, carry red A -> C, -> pick blue at B, carry
    blue B -> A, -> pick red at C, carry red C -> B, -> home. A motion is the vertical move from the
    grasp (or lift-off) pose up to the pre-grasp pose HOVER above it, the planned free-space move to
    the next pre-grasp pose and the vertical move down; an empty gripper goes down to the grasp, a
    carried block to LIFT above its place (the last millimetres, the release and the grasp itself
    are the tasks' guarded moves, not timed here). The carried block is attached to the gripper.
    """
    scene = Scene.packaged("swap")
    checker = CollisionChecker(robot, scene)
    zc = scene.blocks["red_1"].position[2]
    home = np.zeros(robot.nq)
    steps = [  # (label, block carried or None, from place, to place)
        ("home -> pick red at A", None, None, SWAP_A),
        ("carry red A -> C", "red_1", SWAP_A, SWAP_C),
        ("C -> pick blue at B", None, SWAP_C, SWAP_B),
        ("carry blue B -> A", "blue_1", SWAP_B, SWAP_A),
        ("A -> pick red at C", None, SWAP_A, SWAP_C),
        ("carry red C -> B", "red_1", SWAP_C, SWAP_B),
        ("B -> home", None, SWAP_B, None),
    ]
    q = home
    results = []
    for k, (label, carried, src, dst) in enumerate(steps):
        z0 = zc + LIFT if carried else zc
        if carried:
            scene.attach(carried)
        W = [q] if src is None else [_grasp(robot, src, z0, q), _grasp(robot, src, zc + HOVER, q)]
        goal_hover = home if dst is None else _grasp(robot, dst, zc + HOVER, W[-1])
        path = plan(checker, W[-1], goal_hover, seed=seed + k, time_limit=1.0, **PLAN_OPTIONS)
        W += list(path.waypoints[1:])
        if dst is not None:
            W.append(_grasp(robot, dst, z0, W[-1]))
        W = np.array(W)
        r = run_path(label, W, limits, checker, repeats)
        results.append(r)
        print(f"  {label}: K={r.n_waypoints} " + " ".join(f"{m}={d:.3f}s" for m, d in r.durations.items())
              + f" topp={r.topp.duration:.3f}s", flush=True)  # fmt: skip
        if carried:
            scene.detach(position=(dst[0], dst[1], zc), yaw=0.0)
        q = W[-1] if not carried else _grasp(robot, dst, zc, W[-1])
    return results, scene


# ----------------------------------------------------------------------------------------------
# Report
# ----------------------------------------------------------------------------------------------


def _fmt(x: float, nd: int = 3) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def totals(results: list[PathResult]) -> dict[str, float]:
    ok = [r for r in results if len(r.durations) == len(METHODS) and r.topp and not r.topp.failed]
    t = {m: sum(r.durations[m] for r in ok) for m in METHODS}
    t["toppra"] = sum(r.topp.duration for r in ok)
    t["n"] = len(ok)
    return t


def path_table(results: list[PathResult]) -> list[str]:
    lines = [
        "| path | K | fixed [s] | rest [s] | blended [s] | TOPP-RA [s] | blended/rest | blended/TOPP-RA "
        "| TOPP-RA dev. [rad] | TOPP-RA collides | violations |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        d, tp = r.durations, r.topp
        br = d.get("blended", math.nan) / d.get("rest", math.nan)
        bt = d.get("blended", math.nan) / tp.duration if tp and not tp.failed else math.nan
        cells = [_fmt(d.get(m)) for m in METHODS] + [_fmt(tp.duration), _fmt(br), _fmt(bt), _fmt(tp.deviation)]
        lines.append(
            f"| {r.label} | {r.n_waypoints} | {' | '.join(cells)} | {'yes' if tp.collides else 'no'} | {r.violations} |"
        )
    return lines


def speed_table(results: list[PathResult]) -> list[str]:
    lines = [
        "| method | timing alone, median [ms] | p95 [ms] | with validation, median [ms] | p95 [ms] "
        "| of which collision checks, median [ms] | configurations checked, median |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in METHODS:
        a = np.array([r.timing_ms[m] for r in results if m in r.timing_ms])
        b = np.array([r.validated_ms[m] for r in results if m in r.validated_ms])
        c = np.array([r.checker_ms[m] for r in results if m in r.checker_ms])
        n = np.array([r.samples[m] for r in results if m in r.samples])
        if len(a):
            lines.append(
                f"| {m} | {np.median(a):.3f} | {np.percentile(a, 95):.3f} | {np.median(b):.3f} "
                f"| {np.percentile(b, 95):.3f} | {np.median(c):.3f} | {np.median(n):.0f} |"
            )
    tp = np.array([r.topp.compute * 1e3 for r in results if r.topp and not r.topp.failed])
    if len(tp):
        lines.append(f"| TOPP-RA (no validation) | {np.median(tp):.3f} | {np.percentile(tp, 95):.3f} | — | — | — | — |")
    return lines


def sensitivity(robot: Robot, swap_paths: list[np.ndarray]) -> list[str]:
    """Swap-mission totals for other jerk limits (limits only: no collision re-check)."""
    lines = [
        "| jerk ramp time [s] | fixed [s] | rest [s] | blended [s] | blended/rest | blended/fixed |",
        "|---|---|---|---|---|---|",
    ]
    base = Limits.default(robot)
    for jt in (0.1, JERK_TIME, 0.02):
        lim = base.with_limits(jerk=base.acceleration / jt)
        d = {m: sum(time_path(W, lim, m, robot=robot).duration for W in swap_paths) for m in METHODS}
        lines.append(
            f"| {jt:g}{' (default)' if jt == JERK_TIME else ''} | {d['fixed']:.3f} | {d['rest']:.3f} "
            f"| {d['blended']:.3f} | {d['blended'] / d['rest']:.3f} | {d['blended'] / d['fixed']:.3f} |"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=15, help="rounds of compute-time runs (the best per path counts)")
    ap.add_argument("--per-scene", type=int, default=4, help="problems per planner-benchmark scene")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=RESULTS / "timing.md")
    args = ap.parse_args(argv)
    robot = Robot()
    limits = Limits.default(robot)
    _toppra()
    load0 = os.getloadavg()[0]

    print("swap mission:", flush=True)
    swap, _ = swap_mission(robot, limits, args.repeats, args.seed)
    print("planner benchmark problems:", flush=True)
    probs, skipped = corpus(robot, limits, args.repeats, args.per_scene, args.seed)
    print(f"compute times: {args.repeats} rounds over all paths and methods", flush=True)
    measure(swap + probs, args.repeats)

    ts, tc = totals(swap), totals(probs)
    everything = swap + probs
    violations = sum(r.violations for r in everything)
    failures = [f"{r.label}: {f}" for r in everything for f in r.failures]
    n_traj = sum(len(r.durations) for r in everything)
    # blended / TOPP-RA per path (swap motions and corpus paths), and whether TOPP-RA's own trajectory collides
    per_path = [(r.durations["blended"] / r.topp.duration, r.label, r.topp.collides) for r in everything
                if "blended" in r.durations and r.topp and not r.topp.failed]  # fmt: skip
    free_paths = [x for x in per_path if not x[2]]
    worst_free = max(free_paths) if free_paths else (math.nan, "", False)
    above = sorted((x for x in per_path if x[0] > 1.25), reverse=True)

    def med(results: list[PathResult], what: str) -> float:
        vals = [getattr(r, what)["blended"] for r in results if "blended" in getattr(r, what)]
        return float(np.median(vals)) if vals else math.nan

    topp_coll = sum(1 for r in everything if r.topp and r.topp.collides)
    topp_n = sum(1 for r in everything if r.topp and not r.topp.failed)

    def goal(ok: bool) -> str:
        return "met" if ok else "**not met**"

    g = [
        ("blended / rest, swap mission", ts["blended"] / ts["rest"], 0.85),
        ("blended / fixed, swap mission", ts["blended"] / ts["fixed"], 0.35),
        ("blended / TOPP-RA, swap mission", ts["blended"] / ts["toppra"], 1.25),
        ("blended / TOPP-RA, corpus total", tc["blended"] / tc["toppra"], 1.25),
        (
            f"blended / TOPP-RA, worst of the {len(free_paths)} paths on which TOPP-RA's trajectory is "
            f"collision-free ({worst_free[1]})",
            worst_free[0],
            1.25,
        ),
        ("blended timing alone, median per motion, swap [ms]", med(swap, "timing_ms"), 1.0),
        ("blended timing alone, median per path, corpus [ms]", med(probs, "timing_ms"), 1.0),
        ("blended with validation, median per motion, swap [ms]", med(swap, "validated_ms"), 5.0),
        ("blended with validation, median per path, corpus [ms]", med(probs, "validated_ms"), 5.0),
        ("violations over all returned trajectories", violations, 0),
    ]
    md = [
        "# Trajectory timing benchmark (issue 5)",
        "",
        f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
        f"compute times per path: best of {args.repeats} runs, taken round robin over all paths and methods, "
        f"then median / p95 over paths; "
        f"load average (1 min) {load0:.2f} at the start, "
        f"{os.getloadavg()[0]:.2f} at the end (a shared 2-core machine: compute times are only comparable within "
        f"this run). Limits: `Limits.default(robot)` = {limits!r}.",
        "Produced by `python benchmarks/timing.py`; every number below comes from this one run.",
        "",
        "## Goals",
        "",
        "| goal | measured | target | |",
        "|---|---|---|---|",
    ]
    for name, val, bound in g:
        md.append(f"| {name} | {_fmt(float(val))} | <= {bound:g} | {goal(val <= bound)} |")
    md += [
        "",
        f"Trajectories returned and re-validated: {n_traj}; violations: {violations}; timing failures (raised, "
        f"nothing returned): {len(failures)}. TOPP-RA collides on {topp_coll} of {topp_n} paths; its largest "
        f"deviation from the checked polyline is {_fmt(max(r.topp.deviation for r in everything if r.topp))} rad "
        f"and it exceeds the velocity limit by up to "
        f"{100 * max(r.topp.over_velocity for r in everything if r.topp and not r.topp.failed):.3f} %.",
        "",
        f"Per path (all {len(per_path)}), blended / TOPP-RA: median {np.median([x[0] for x in per_path]):.3f}, "
        f"worst {max(per_path)[0]:.3f} ({max(per_path)[1]}). Above 1.25: "
        + (
            ", ".join(f"{name} {x:.3f} (TOPP-RA {'collides' if c else 'collision-free'})" for x, name, c in above)
            or "none"
        )
        + ". TOPP-RA leaves the waypoints, so on a path whose corridor it cuts its duration is out of reach of any "
        "trajectory through them: `benchmarks/results/blend_search.md` has the fastest collision-free blends a slow "
        "search finds there.",
        "",
        "## Swap mission (report Fig. 3: (-100, 225) and (100, 225) mm swapped through (250, 75) mm)",
        "",
        f"Totals over {ts['n']} motions: fixed {ts['fixed']:.3f} s, rest {ts['rest']:.3f} s, blended "
        f"{ts['blended']:.3f} s, TOPP-RA {ts['toppra']:.3f} s.",
        "",
        *path_table(swap),
        "",
        "Compute time per motion:",
        "",
        *speed_table(swap),
        "",
        "Sensitivity to the jerk limit (same waypoints, limits only):",
        "",
        *sensitivity(robot, [r_.trajectories["rest"].waypoints for r_ in swap if "rest" in r_.trajectories]),
        "",
        "![swap tool path](timing_swap_tool.png)",
        "",
        "![swap carry motion, joints](timing_swap_joints.png)",
        "",
        "## Planner benchmark problems",
        "",
        f"Problems: {len(probs) + len(skipped)}, of which {len(skipped)} without a path from plan() (skipped: "
        f"{', '.join(skipped) or 'none'}).",
        "",
        f"Totals over {tc['n']} paths: fixed {tc['fixed']:.3f} s, rest {tc['rest']:.3f} s, blended "
        f"{tc['blended']:.3f} s, TOPP-RA {tc['toppra']:.3f} s (blended/rest {tc['blended'] / tc['rest']:.3f}).",
        "",
        "Compute time per path:",
        "",
        *speed_table(probs),
        "",
        *path_table(probs),
    ]
    if failures:
        md += ["", "## Timing failures", "", *[f"- {f}" for f in failures]]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(md) + "\n")
    blended = [r.trajectories["blended"] for r in swap if "blended" in r.trajectories]
    plot_tool_path(blended, robot, Scene.packaged("swap"), args.out.parent / "timing_swap_tool.png",
                   title="swap mission, blended: tool path")  # fmt: skip
    carry = swap[1].trajectories.get("blended")
    if carry is not None:
        plot_joints(carry, limits, args.out.parent / "timing_swap_joints.png", title=f"{swap[1].label}, blended")
    print("\n".join(md))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
