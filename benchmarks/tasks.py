"""Task benchmark: the report's tasks 1-5 over many seeds, without and with detector noise.

For each task and each noise setting (none; 3 mm position and 3 degrees yaw, standard deviations),
runs ``run_task`` on ``--seeds`` random scenes and reports the success rate, the motion time and the
planning time (mean and worst), the failures per run and, for task 5, the tower height against the
kinematic limit ``tallest_tower`` computes. Tasks 1-4 use ``--blocks`` blocks; task 5 as many large
blocks as that limit. Goals: tasks 1-4 succeed on 100 % of seeds without noise and >= 95 % with
noise; task 5 reaches the computed height. Writes ``benchmarks/results/tasks.md`` and prints it.

    python benchmarks/tasks.py [--seeds 20] [--blocks 6] [--jobs 2] [--tasks 1 2 3 4 5]
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rx200_opt.tasks.missions import run_task
from rx200_opt.tasks.reach import lift_strategy, tallest_tower

NOISES = {"none": (0.0, 0.0), "3 mm, 3 deg": (0.003, math.radians(3.0))}


def one(job: tuple[int, int, int, str]) -> dict:
    task, seed, blocks, noise = job
    try:
        r = run_task(task, seed=seed, blocks=blocks, noise=NOISES[noise])
    except Exception as exc:  # a crash is a result too: recorded, not fatal to the whole run
        reason = f"CRASH {type(exc).__name__}: {exc}"
        return {"task": task, "seed": seed, "noise": noise, "success": False, "handled": 0, "motion": 0.0,
                "planning": 0.0, "wall": 0.0, "failures": [reason], "height": 0, "goal": 0}  # fmt: skip
    return {
        "task": task,
        "seed": seed,
        "noise": noise,
        "success": r.success,
        "handled": r.blocks_handled,
        "motion": r.motion_time,
        "planning": r.planning_time,
        "wall": r.wall_time,
        "failures": [f.reason for f in r.failures],
        "height": r.height,
        "goal": r.goal_height,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--blocks", type=int, default=6)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--tasks", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "tasks.md")
    args = ap.parse_args()

    t0 = time.perf_counter()
    reach = tallest_tower()
    lift = lift_strategy()
    goal5 = lift.blocks if lift is not None else reach.blocks
    jobs = [
        (task, seed, goal5 if task == 5 else args.blocks, noise)
        for task in args.tasks
        for noise in NOISES
        for seed in range(args.seeds)
    ]
    results = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for k, r in enumerate(pool.map(one, jobs), 1):
            results.append(r)
            print(f"[{k}/{len(jobs)}] task {r['task']} seed {r['seed']} noise {r['noise']}: "
                  f"{'ok' if r['success'] else 'FAILED'} ({r['wall']:.1f} s)", flush=True)  # fmt: skip
    wall = time.perf_counter() - t0

    lines = [
        "# Tasks 1-5 in the simulated block world",
        "",
        f"`python benchmarks/tasks.py --seeds {args.seeds} --blocks {args.blocks}`; {platform.python_version()}, "
        f"{platform.machine()}, {args.jobs} worker processes, {wall:.0f} s in all.",
        "",
        f"Tasks 1-4: {args.blocks} blocks per random scene (seeds 0-{args.seeds - 1}). Task 5: {goal5} large "
        f"blocks, the height `rx200-opt reach` computes: {reach.blocks} by single placements at "
        f"({reach.position[0]:.3f}, {reach.position[1]:.3f}) m"
        + (
            f", {lift.blocks} with the report's strategy ({lift.high} + a lifted tower of {lift.small}). "
            if lift is not None
            else ". "
        )
        + "Noise: the detector's standard deviations on x, y and yaw; with noise every pick uses the align step. "
        "Motion time: the played trajectories; planning time: IK, planning and timing of every motion.",
        "",
        "| task | noise | success | motion time [s] mean / max | planning time [s] mean / max "
        "| failures per run | blocks handled per run | wall per run [s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for task in args.tasks:
        for noise in NOISES:
            rs = [r for r in results if r["task"] == task and r["noise"] == noise]
            if not rs:
                continue
            succ = sum(r["success"] for r in rs)
            mt = np.array([r["motion"] for r in rs])
            pt = np.array([r["planning"] for r in rs])
            fails = np.mean([len(r["failures"]) for r in rs])
            handled = np.mean([r["handled"] for r in rs])
            wall_run = np.mean([r["wall"] for r in rs])
            rate = f"{succ}/{len(rs)} ({100 * succ / len(rs):.0f} %)"
            lines.append(
                f"| {task} | {noise} | {rate} | {mt.mean():.1f} / {mt.max():.1f} "
                f"| {pt.mean():.2f} / {pt.max():.2f} | {fails:.2f} | {handled:.1f} | {wall_run:.1f} |"
            )
    t5 = [r for r in results if r["task"] == 5]
    if t5:
        lines += [
            "",
            f"Task 5 tower heights (goal {goal5} blocks; the report stacked 15):",
            "",
        ]
        for noise in NOISES:
            hs = [r["height"] for r in t5 if r["noise"] == noise]
            if hs:
                lines.append(
                    f"- {noise}: min {min(hs)}, mean {np.mean(hs):.2f}, max {max(hs)}; "
                    f"{sum(h >= goal5 for h in hs)}/{len(hs)} runs reach {goal5}"
                )
    reasons = Counter()
    for r in results:
        for f in r["failures"]:
            # the step and the kind of error, without the numbers
            head = f.split(" at ")[0].split(" (")[0][:110]
            reasons[(r["task"], r["noise"], head)] += 1
    if reasons:
        lines += ["", "Failures (recovered from or not), by task, noise and step:", ""]
        lines += [f"- task {t}, {n}: {h} ({c}x)" for (t, n, h), c in reasons.most_common(25)]
    failed = [r for r in results if not r["success"]]
    if failed:
        lines += ["", "Runs that failed:", ""]
        for r in failed:
            last = r["failures"][-1][:200] if r["failures"] else "not done"
            lines.append(f"- task {r['task']}, seed {r['seed']}, noise {r['noise']}: {last}")
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)


if __name__ == "__main__":
    main()
