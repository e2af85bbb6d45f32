"""Fingerprint of every deterministic result of the stack, compared against a committed baseline.

A refactor that changes no behaviour must leave every digest here unchanged. The run fingerprints:

- **ik**: analytic IK (every solution, and the batched solver) and numeric IK (``pose`` and
  ``position_approach``) over seeded reachable targets (the FK of configurations drawn uniformly in
  the limits);
- **plan**: ``plan()`` paths of the project's Python planners and OMPL's RRTConnect, named
  explicitly (``rrt``, ``rrt_connect``, ``ompl:RRTConnect``), over every problem of the packaged
  problem sets, seeds 0-2, on a check budget (so the seed alone decides the path) with every
  option pinned;
- **time_path**: the trajectories of every timing method over those paths (each distinct path once),
  sampled ``at_rate(100)``;
- **tasks**: ``run_task`` 1-5 in the kinematic world for seeds 0-2 and tasks 1-2 in the MuJoCo world
  for seed 0, every option pinned, with the synthetic detector (the oracle perception where the
  ``perception`` option exists): outcome and final block poses.

Each digest is the SHA-256 of a canonical byte string (float64 arrays little-endian with their
shape; other values as sorted JSON with ``repr`` floats). Wall-clock figures never enter a digest.

    python benchmarks/determinism.py                   # compare with the baseline, write the table
    python benchmarks/determinism.py --write-baseline  # record the baseline (on the untouched commit)
    python benchmarks/determinism.py --sections ik plan  # a part only (compares that part)

The exit status is 1 when a digest differs from the baseline. Writes
``benchmarks/results/determinism.md``; the baseline is ``benchmarks/results/determinism_baseline.json``.
"""

from __future__ import annotations

import argparse
import hashlib
import inspect
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rx200_opt.bench.problems import checker_for, load_set, shipped_sets
from rx200_opt.bench.provenance import capture, header
from rx200_opt.errors import RX200Error
from rx200_opt.robot import Robot

#: What the fingerprint depends on: the whole library.
MEASURES = ("benchmarks/determinism.py", "rx200_opt")
RESULTS = Path(__file__).resolve().parent / "results"
BASELINE = RESULTS / "determinism_baseline.json"
REPORT = RESULTS / "determinism.md"

#: The project's Python planners and OMPL's RRTConnect (deterministic on a check budget), by explicit name.
PLANNERS = ("rrt", "rrt_connect", "ompl:RRTConnect")
#: Each planner's own options, pinned at today's defaults.
PLANNER_OPTIONS: dict[str, dict[str, Any]] = {
    "rrt": {},
    "rrt_connect": {},
    "ompl:RRTConnect": {"simplify": False, "motions": "batched"},
}
SEEDS = (0, 1, 2)
#: Check budget per plan: the seed alone decides the path.
MAX_CHECKS = 50_000
#: Every plan() option, pinned at today's defaults.
PLAN_OPTIONS: dict[str, Any] = {
    "resolution": 0.005,
    "check_resolution": 0.005,
    "smooth": True,
    "maxiter": 50,
    "shorten": True,
    "shortcut_iterations": 60,
    "restarts": 0,
}
METHODS = ("optimal", "blended", "rest", "fixed")
RATE = 100.0
IK_SEED = 2024
IK_TARGETS = 10_000
NUMERIC_TARGETS = 500
#: run_task options, pinned (the detector's noise: 3 mm and 3 degrees, as benchmarks/tasks.py uses).
TASK_OPTIONS: dict[str, Any] = {
    "blocks": 4,
    "noise": (0.003, math.radians(3.0)),
    "budget": None,
    "align": None,
    "level": 1,
    "params": None,
    "limits": None,
    "record": False,
}
KINEMATIC_TASKS = ((1, 2, 3, 4, 5), SEEDS)
MUJOCO_TASKS = ((1, 2), (0,))
#: The perception the tasks run with where ``run_task`` has that option: the synthetic detector.
PERCEPTION = "oracle"


# --------------------------------------------------------------------------- digests
def _canonical(value: Any) -> Any:
    """A JSON-able form of ``value`` whose dump is a stable byte string."""
    if isinstance(value, np.ndarray):
        raw = np.ascontiguousarray(value, "<f8").tobytes()
        return {"shape": list(value.shape), "sha": hashlib.sha256(raw).hexdigest()}
    if hasattr(value, "segment_durations"):  # a Trajectory kept in another's stats
        return {"trajectory": _canonical(np.asarray(value.segment_durations, float))}
    if isinstance(value, float | np.floating):
        return repr(float(value))
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    return value if value is None or isinstance(value, str) else repr(value)


def digest(value: Any) -> str:
    """SHA-256 of the canonical form of ``value``."""
    return hashlib.sha256(json.dumps(_canonical(value), sort_keys=True).encode()).hexdigest()


class Fingerprint:
    """Digests by key, with a few readable numbers beside them."""

    def __init__(self) -> None:
        self.digests: dict[str, str] = {}
        self.numbers: dict[str, Any] = {}
        self.seconds: dict[str, float] = {}

    def add(self, key: str, value: Any) -> None:
        self.digests[key] = digest(value)

    def note(self, key: str, value: Any) -> None:
        self.numbers[key] = value


# --------------------------------------------------------------------------- ik
def fingerprint_ik(fp: Fingerprint, robot: Robot) -> None:
    """Analytic (single, batched) and numeric IK over seeded reachable targets."""
    from rx200_opt import ik

    rng = np.random.default_rng(IK_SEED)
    lower, upper = np.asarray(robot.lower), np.asarray(robot.upper)
    Q = rng.uniform(lower, upper, size=(IK_TARGETS, robot.nq))
    Ts = np.stack([robot.fk(q) for q in Q])
    solutions, failures = [], 0
    for T in Ts:
        try:
            found = ik.analytic(robot, T)
        except RX200Error as exc:
            failures += 1
            solutions.append(type(exc).__name__)
            continue
        solutions.append([np.array(s.q, float) for s in found])
    fp.add("ik/analytic", solutions)
    fp.note("ik/analytic failures", failures)
    Qb, ok = ik.analytic_batch(robot, Ts)
    fp.add("ik/analytic_batch", [np.asarray(Qb, float), np.asarray(ok, float)])
    fp.note("ik/analytic_batch solved", int(np.sum(ok)))
    for mode in ("pose", "position_approach"):
        out, total = [], 0.0
        for i, T in enumerate(Ts[:NUMERIC_TARGETS]):
            try:
                s = ik.numeric(robot, T, mode=mode, seed=i)
            except RX200Error as exc:
                out.append(type(exc).__name__)
                continue
            out.append(np.array(s.q, float))
            total += float(np.sum(s.q))
        fp.add(f"ik/numeric/{mode}", out)
        fp.note(f"ik/numeric/{mode} sum of q [rad]", round(total, 9))


# --------------------------------------------------------------------------- plan
def _problems() -> list:
    return [p for path in shipped_sets().values() for p in load_set(path)]


def plan_all(fp: Fingerprint) -> list[tuple[str, Any, np.ndarray]]:
    """Plan every packaged problem with both planners and every seed; (world, checker, waypoints) of each path."""
    from rx200_opt.errors import NoPathError
    from rx200_opt.planning import plan

    paths = []
    for planner in PLANNERS:
        per_set: dict[str, list] = {}
        solved, length = 0, 0.0
        for p in _problems():
            per_planner = per_set.setdefault(p.set, [])
            checker = checker_for(p.world)
            for seed in SEEDS:
                key = f"{planner}/{p.name}/{seed}"
                try:
                    path = plan(checker, p.start_array, p.goals_array, planner=planner, time_limit=math.inf, seed=seed,
                                max_checks=MAX_CHECKS, **PLAN_OPTIONS, **PLANNER_OPTIONS[planner])  # fmt: skip
                except NoPathError as exc:
                    s = exc.stats
                    per_planner.append((key, "NoPathError", s.collision_checks, s.nodes, s.iterations))
                    continue
                except RX200Error as exc:
                    per_planner.append((key, type(exc).__name__))
                    continue
                s = path.stats
                per_planner.append((key, path.waypoints, path.raw, s.collision_checks, s.plan_checks, s.nodes,
                                    s.iterations, s.goal_index, s.stopped_by, s.deterministic))  # fmt: skip
                solved += 1
                length += path.length
                paths.append((p.world, checker, np.array(path.waypoints)))
        for name, rows in per_set.items():
            fp.add(f"plan/{planner}/{name}", rows)
        fp.note(f"plan/{planner} solved", solved)
        fp.note(f"plan/{planner} total smoothed length [rad]", round(length, 9))
    return paths


# --------------------------------------------------------------------------- time_path
def fingerprint_timing(fp: Fingerprint, paths: list[tuple[str, Any, np.ndarray]]) -> None:
    """Every method's trajectory over each distinct planned path, sampled at RATE."""
    from rx200_opt.timing import Limits, time_path

    distinct: dict[str, tuple[Any, np.ndarray]] = {}
    for world, checker, W in paths:
        distinct.setdefault(digest([W, world]), (checker, W))
    fp.note("time_path distinct paths", len(distinct))
    limits = None
    for method in METHODS:
        out, total = [], 0.0
        for key in distinct:
            checker, W = distinct[key]
            limits = limits or Limits.default(checker.robot)
            try:
                traj = time_path(W, limits, method=method, checker=checker)
            except RX200Error as exc:
                out.append((key, type(exc).__name__))
                continue
            t, q, qd, qdd = traj.at_rate(RATE)
            out.append((key, t, q, qd, qdd, dict(traj.stats or {})))
            total += traj.duration
        fp.add(f"time_path/{method}", out)
        fp.note(f"time_path/{method} total duration [s]", round(total, 9))


# --------------------------------------------------------------------------- tasks
#: The TaskResult fields of the baseline's outcome (``to_dict()`` at a88f4f5, without its wall and CPU
#: times): a task digest reads these alone, so fields TaskResult gains later (what the controller
#: perceived, the bus's counters, clocks) leave it unchanged while the outcome, the motions and the
#: final poses are still compared with the baseline.
TASK_FIELDS = (
    "blocks_handled", "budget", "compensation", "dropped", "failures", "final_blocks", "goal_height", "height",
    "knocked_over", "level", "max_torque_fraction", "max_tracking_error", "motion_time", "n_blocks",
    "placement_error_max", "placement_error_mean", "seed", "sim_time", "success", "task", "tipped", "world",
)  # fmt: skip


def _task_options() -> dict[str, Any]:
    from rx200_opt.tasks import run_task

    options = dict(TASK_OPTIONS)
    if "perception" in inspect.signature(run_task).parameters:
        options["perception"] = PERCEPTION
    return options


def fingerprint_tasks(fp: Fingerprint) -> None:
    """run_task in the kinematic world (tasks 1-5, seeds 0-2) and the MuJoCo world (tasks 1-2, seed 0)."""
    from rx200_opt.tasks import run_task

    options = _task_options()
    for world, (tasks, seeds) in (("kinematic", KINEMATIC_TASKS), ("mujoco", MUJOCO_TASKS)):
        for task in tasks:
            for seed in seeds:
                r = run_task(task, seed=seed, world=world, **options)
                d = {k: v for k, v in r.to_dict().items() if k in TASK_FIELDS}
                durations = [m.trajectory.duration for m in r.motions]
                fp.add(f"task/{world}/{task}/{seed}", [d, durations])
                fp.note(f"task/{world}/{task}/{seed}", f"success={r.success} handled={r.blocks_handled} "
                        f"failures={len(r.failures)} motion_time={r.motion_time:.6f} s")  # fmt: skip


# --------------------------------------------------------------------------- run, compare, report
SECTIONS = ("ik", "plan", "time_path", "tasks")


def run(sections: tuple[str, ...]) -> Fingerprint:
    fp = Fingerprint()
    robot = Robot()

    def timed(name: str, fn: Callable[[], Any]) -> Any:
        t0 = time.perf_counter()
        out = fn()
        fp.seconds[name] = time.perf_counter() - t0
        print(f"{name}: {fp.seconds[name]:.1f} s", file=sys.stderr)
        return out

    if "ik" in sections:
        timed("ik", lambda: fingerprint_ik(fp, robot))
    if "plan" in sections or "time_path" in sections:
        paths = timed("plan", lambda: plan_all(fp))
        if "time_path" in sections:
            timed("time_path", lambda: fingerprint_timing(fp, paths))
    if "tasks" in sections:
        timed("tasks", lambda: fingerprint_tasks(fp))
    return fp


def compare(fp: Fingerprint, baseline: dict) -> tuple[list[str], list[str], list[str]]:
    """Keys (same, changed, missing from the run) against the baseline, over the keys this run made."""
    base = baseline["digests"]
    same = [k for k in fp.digests if base.get(k) == fp.digests[k]]
    changed = [k for k in fp.digests if k in base and base[k] != fp.digests[k]]
    new = [k for k in fp.digests if k not in base]
    return same, changed, new


def report(fp: Fingerprint, provenance, baseline: str, verdict: list[str]) -> str:
    lines = [
        header(provenance) + "# Determinism fingerprint",
        "",
        f"Baseline: commit {baseline}. Section times below are wall-clock (the machine's load is in the header).",
        "",
        *verdict,
        "",
        "| key | SHA-256 |",
        "|---|---|",
        *(f"| {k} | `{v}` |" for k, v in sorted(fp.digests.items())),
        "",
        "| readable number | value |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in sorted(fp.numbers.items())),
        "",
        "Seconds per section: " + ", ".join(f"{k} {v:.0f} s" for k, v in fp.seconds.items()),
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    ap.add_argument("--write-baseline", action="store_true", help="record this run as the baseline")
    ap.add_argument("--baseline", type=Path, default=BASELINE)
    ap.add_argument("--out", type=Path, default=REPORT)
    args = ap.parse_args(argv)
    provenance = capture(MEASURES)
    fp = run(tuple(args.sections))
    if args.write_baseline:
        record = {"commit": provenance.commit, "date": provenance.date, "command": provenance.command}
        args.baseline.write_text(json.dumps({**record, "digests": fp.digests, "numbers": fp.numbers}, indent=1) + "\n")
        verdict = [f"Baseline written to `{args.baseline.name}`: {len(fp.digests)} digests."]
        base_commit = provenance.short
        status = 0
    else:
        baseline = json.loads(args.baseline.read_text())
        base_commit = str(baseline.get("commit", "unknown"))[:10]
        same, changed, new = compare(fp, baseline)
        verdict = [f"**{'NO CHANGE' if not changed and not new else 'CHANGED'}**: {len(same)} of {len(fp.digests)} "
                   f"digests equal the baseline's."]  # fmt: skip
        verdict += [f"- changed: `{k}`" for k in changed] + [f"- not in the baseline: `{k}`" for k in new]
        for k in changed:
            if k in baseline.get("numbers", {}) or any(n.startswith(k) for n in fp.numbers):
                for n in sorted(x for x in fp.numbers if x.startswith(k)):
                    verdict.append(f"  - {n}: {baseline.get('numbers', {}).get(n)} -> {fp.numbers[n]}")
        status = 1 if changed else 0
    print("\n".join(verdict))
    args.out.write_text(report(fp, provenance, base_commit, verdict))
    return status


if __name__ == "__main__":
    raise SystemExit(main())
