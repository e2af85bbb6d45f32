"""Task benchmark: the report's tasks 1-5 in both worlds side by side, over seeds, levels and noise.

Each case (task, level, noise, seed) runs in the MuJoCo world (servo-driven joints streamed at 100 Hz,
2 ms physics, force-limited gripper, free blocks: the judge) and in the kinematic world, one after the
other in the same worker, so the two see the same scene and the same load. Reported per task, level,
noise and world: success, motion and planning time, placement error, drops and knock-overs, the servos'
tracking error and the simulation's speed against real time (simulated time / wall time spent stepping
the physics, one process per core). Every case that succeeds in the kinematic world and fails in MuJoCo
is listed with its reason.

Goals (issue 10): in MuJoCo with 3 mm / 3 deg noise, tasks 1-4 succeed on >= 95 % of seeds at levels 1-2
and >= 80 % at level 3; task 5 leaves a standing tower of 15 large blocks on >= 90 %; the simulation runs
>= 10x faster than real time.

With the camera (world ``mujoco-camera``, issue 24) the controller sees only the simulated camera
(:mod:`rx200_opt.tasks.belief`); the other MuJoCo worlds here run the oracle (the synthetic detector on
the simulator's truth, with the noise of the case), labelled so. Goals (issue 24) with the camera:
tasks 1-4 succeed on >= 95 % of seeds at levels 1-2 and >= 85 % at level 3; task 5 leaves a standing
tower of 15 on >= 90 %; placement error mean <= 2 mm; >= 10x real time with the camera's rendering and
detection counted (simulated time / processor time of the physics and of the perception). They are
measured on seeds never used while developing (``--seed-start``); the seeds used while developing
(:data:`DEV_SEEDS`) are reported apart.

Every finished case is appended to ``benchmarks/results/tasks_runs.jsonl`` (``--resume`` skips those
there), and the tables are written to ``benchmarks/results/tasks.md`` from all the cases in that file.

    python benchmarks/tasks.py [--seeds 20] [--blocks 6] [--jobs 2] [--tasks 1 2 3 4 5] [--levels 1 2 3]
                               [--noises 3mm none] [--worlds mujoco kinematic] [--resume]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rx200_opt.bench.provenance import Provenance, capture, header
from rx200_opt.sim.parameters import DEFAULT_PARAMETERS
from rx200_opt.tasks.missions import run_task
from rx200_opt.tasks.reach import lift_strategy, tallest_tower

#: The commit the runs are made on (every run record names it).
COMMIT = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                        cwd=Path(__file__).parent).stdout.strip() or "unknown"  # fmt: skip

NOISES = {"3mm": (0.003, math.radians(3.0)), "none": (0.0, 0.0)}
NOISE_LABEL = {"3mm": "3 mm, 3 deg", "none": "none"}
RESULTS = Path(__file__).resolve().parent / "results"
#: The worlds a case can run in: "mujoco-awake" is the MuJoCo world with sleeping off (every block
#: stepped at every step), to show what MuJoCo's sleeping of resting blocks changes.
WORLDS = ("mujoco", "kinematic", "mujoco-awake", "mujoco-camera")
#: The seeds used while developing the camera's belief (tests, trials): reported apart from fresh ones.
#: Seed 100 is among them: its first runs' failures at level 3 (on 518bd28) led to a fix of the state
#: machine (a block believed under another is taken after the one on it); so are 101-119, whose runs'
#: failures led to the fixes of the clipped faces, the side grasps' roll, the checked descents and
#: the boxed-in blocks. Seed 125 too: its task 5 run at level 1 (on 7ff5e1a) was studied frame by frame
#: for the detector's handling of a face the arm's mask cuts.
DEV_SEEDS = (*range(10), *range(100, 120), 125)

#: The code the figures depend on (the provenance header's ``measures``): the benchmark, the task
#: layer and state machine, the camera and detector, the worlds, the planner, the timing and the checks.
MEASURES = ("benchmarks/tasks.py", "rx200_opt/tasks", "rx200_opt/perception", "rx200_opt/sim", "rx200_opt/planning",
            "rx200_opt/timing", "rx200_opt/collision", "rx200_opt/dynamics.py", "rx200_opt/servos.py",
            "rx200_opt/ik.py", "rx200_opt/scene.py", "rx200_opt/robot.py")  # fmt: skip
#: The section of tasks.md that benchmarks/timing_tasks.py writes; kept when the tables are rewritten.
OPTIMISER_SECTION = "## Motion time with the trajectory optimiser (issue 12)"


def _goal5() -> int:
    lift = lift_strategy()
    return lift.blocks if lift is not None else tallest_tower().blocks


def one(job: tuple[int, int, str, int, int, str]) -> dict:
    """One case in one world; a crash is recorded as a failed run, not raised."""
    task, level, noise, seed, blocks, world = job
    base = {"task": task, "level": level, "noise": noise, "seed": seed, "world": world, "blocks": blocks}
    t0 = time.perf_counter()
    awake = DEFAULT_PARAMETERS.with_(sleep_tolerance=0.0)
    kind, params = ("mujoco", awake) if world == "mujoco-awake" else (world, None)
    kind, perception = ("mujoco", "camera") if world == "mujoco-camera" else (kind, "oracle")
    try:
        r = run_task(task, seed=seed, blocks=blocks, noise=NOISES[noise], world=kind, level=level, params=params,
                     perception=perception)  # fmt: skip
    except Exception as exc:
        return base | {"success": False, "crash": f"{type(exc).__name__}: {exc}", "wall": time.perf_counter() - t0,
                       "failures": [f"CRASH {type(exc).__name__}: {exc}"]}  # fmt: skip
    d = r.to_dict()
    return base | {
        "success": r.success,
        "handled": r.blocks_handled,
        "motion": r.motion_time,
        "planning": r.planning_time,
        "wall": r.wall_time,
        "sim_time": r.sim_time,
        "physics_wall": r.physics_wall_time,
        "err_mean": d["placement_error_mean"],
        "err_max": d["placement_error_max"],
        "dropped": list(r.dropped),
        "knocked": list(r.knocked_over),
        "tracking": r.max_tracking_error,
        "height": r.height,
        "goal": r.goal_height,
        "failures": [f.reason for f in r.failures],
        "final": d["final_blocks"],
        "perception": r.perception,
        "frames": r.frames,
        "perception_wall": r.perception_wall_time,
        "perception_cpu": r.perception_cpu_time,
        "det_err_mean": d["detection_error_mean"],
        "det_err_max": d["detection_error_max"],
        "commit": COMMIT,
    }


def _key(r: dict) -> tuple:
    return (r["task"], r["level"], r["noise"], r["seed"], r["world"])


def _pct(n: int, m: int) -> str:
    return f"{n}/{m} ({100 * n / m:.0f} %)" if m else "-"


def _med(xs) -> float:
    xs = [x for x in xs if x is not None and x == x]
    return float(np.median(xs)) if xs else float("nan")


def _why(r: dict) -> str:
    """Why a run failed: crash, dropped or knocked-over blocks, the last failure, or the judged state."""
    if r.get("crash"):
        return r["crash"][:200]
    parts = []
    if r.get("knocked"):
        parts.append("knocked over: " + ", ".join(r["knocked"]))
    if r.get("dropped"):
        parts.append("dropped: " + ", ".join(r["dropped"]))
    if r.get("task") in (2, 4, 5) and r.get("height") is not None:
        parts.append(f"stack height {r['height']}" + (f" of {r['goal']}" if r["task"] == 5 else ""))
    if r.get("failures"):
        parts.append("last failure: " + r["failures"][-1][:160])
    return "; ".join(parts) or "a block not at its place at the end"


def _sleep_section(runs: list[dict], by: dict) -> list[str]:
    """MuJoCo with sleeping (the default) against every block stepped, case by case."""
    pairs = [(by[(*_key(r)[:4], "mujoco")], r) for r in runs
             if r["world"] == "mujoco-awake" and (*_key(r)[:4], "mujoco") in by]  # fmt: skip
    if not pairs:
        return []
    same = sum(a["success"] == b["success"] and a.get("height") == b.get("height") for a, b in pairs)
    ok_a, ok_b = sum(a["success"] for a, _ in pairs), sum(b["success"] for _, b in pairs)
    err = [abs(a["err_mean"] - b["err_mean"]) * 1e3 for a, b in pairs
           if a.get("err_mean") is not None and b.get("err_mean") is not None]  # fmt: skip
    rt = [(a["sim_time"] / a["physics_wall"]) / (b["sim_time"] / b["physics_wall"]) for a, b in pairs
          if a.get("physics_wall") and b.get("physics_wall")]  # fmt: skip
    out = [
        "",
        f"MuJoCo's sleeping of resting blocks (the default, tolerance {DEFAULT_PARAMETERS.sleep_tolerance} m/s) "
        f"against every block stepped at every step (`sleep_tolerance=0`), on the same {len(pairs)} cases:",
        "",
        f"- success: {ok_a}/{len(pairs)} with sleeping, {ok_b}/{len(pairs)} without; the same outcome (success and "
        f"stack height) in {same}/{len(pairs)} cases",
        f"- placement error, difference of the run means: median {_med(err):.2f} mm, max {max(err, default=0):.2f} mm",
        f"- real-time factor with sleeping / without: median {_med(rt):.2f}x, min {min(rt, default=float('nan')):.2f}x",
    ]
    differ = [(a, b) for a, b in pairs if a["success"] != b["success"]]
    out += [f"- differs: task {a['task']}, level {a['level']}, noise {NOISE_LABEL[a['noise']]}, seed {a['seed']}: "
            f"with sleeping {'ok' if a['success'] else _why(a)}; without {'ok' if b['success'] else _why(b)}"
            for a, b in sorted(differ, key=lambda p: _key(p[0]))]  # fmt: skip
    return out


def camera_goals(runs: list[dict], goal5: int, fresh: bool, commit: str | None = None) -> list[str]:
    """Issue 24's goals against the MuJoCo runs with the camera, on fresh seeds or the development ones.

    With ``commit``, only the runs made on it (the code as it stands); otherwise every commit's.
    """
    cam = [r for r in runs if r["world"] == "mujoco-camera" and (r["seed"] in DEV_SEEDS) != fresh
           and (commit is None or r.get("commit") == commit)]  # fmt: skip
    if not cam:
        return []
    which = "seeds never used while developing" if fresh else f"the development seeds {', '.join(map(str, DEV_SEEDS))}"
    which += f", commit {commit} alone" if commit else ", every commit"
    out = ["", f"## Goals with the camera (issue 24), on {which}", "",
           "| goal | measured | target | met |", "|---|---|---|---|"]  # fmt: skip
    for level in (1, 2, 3):
        target = 0.85 if level == 3 else 0.95
        for task in (1, 2, 3, 4):
            rs = [r for r in cam if r["task"] == task and r["level"] == level]
            if rs:
                ok = sum(r["success"] for r in rs)
                out.append(f"| task {task}, level {level} | {_pct(ok, len(rs))} | >= {target:.0%} | "
                           f"{'yes' if ok >= target * len(rs) else 'no'} |")  # fmt: skip
    for level in (1, 2, 3):
        rs = [r for r in cam if r["task"] == 5 and r["level"] == level]
        if rs:
            ok = sum(r.get("height", 0) >= goal5 for r in rs)
            out.append(f"| task 5, level {level}: a standing tower of {goal5} | {_pct(ok, len(rs))} | >= 90% | "
                       f"{'yes' if ok >= 0.9 * len(rs) else 'no'} |")  # fmt: skip
    em = [r["err_mean"] for r in cam if r.get("err_mean") is not None]
    if em:
        out.append(f"| placement error, mean of the runs' means | {np.mean(em) * 1e3:.2f} mm | <= 2 mm | "
                   f"{'yes' if np.mean(em) <= 0.002 else 'no'} |")  # fmt: skip
    rt = [r["sim_time"] / (r["physics_wall"] + r["perception_cpu"]) for r in cam if r.get("physics_wall")]
    if rt:
        out.append(f"| real-time factor with the camera (median / min over runs) | {_med(rt):.1f}x / {min(rt):.1f}x "
                   f"| >= 10x | {'yes' if min(rt) >= 10 else 'median only' if _med(rt) >= 10 else 'no'} |")  # fmt: skip
    de = [r["det_err_mean"] for r in cam if r.get("det_err_mean") is not None]
    dx = [r["det_err_max"] for r in cam if r.get("det_err_max") is not None]
    fr = [r["frames"] for r in cam]
    pw = [r["perception_wall"] / max(r["frames"], 1) for r in cam]
    out.append("")
    for c in sorted({r.get("commit", "earlier") for r in cam}):
        rs = [r for r in cam if r.get("commit", "earlier") == c]
        seeds = sorted({r["seed"] for r in rs})
        out.append(f"- commit {c}: {_pct(sum(r['success'] for r in rs), len(rs))} of {len(rs)} runs succeed "
                   f"(seeds {seeds[0]}-{seeds[-1]})")  # fmt: skip
    out += ["", f"Detections judged against the physics: error mean {np.mean(de) * 1e3:.2f} mm over the runs, worst "
            f"{max(dx, default=float('nan')) * 1e3:.2f} mm; frames per run median {_med(fr):.0f}; wall time per frame "
            f"median {_med(pw):.2f} s (rendering included, on the loaded machine)."]  # fmt: skip
    return out


def goals(runs: list[dict], goal5: int) -> list[str]:
    """Issue 10's goals against the MuJoCo runs with 3 mm / 3 deg noise."""
    mj = [r for r in runs if r["world"] == "mujoco" and r["noise"] == "3mm"]
    if not mj:
        return []
    out = ["", "## Goals (MuJoCo, 3 mm / 3 deg noise)", "", "| goal | measured | target | met |", "|---|---|---|---|"]
    for level in (1, 2, 3):
        target = 0.80 if level == 3 else 0.95
        for task in (1, 2, 3, 4):
            rs = [r for r in mj if r["task"] == task and r["level"] == level]
            if rs:
                ok = sum(r["success"] for r in rs)
                out.append(f"| task {task}, level {level} | {_pct(ok, len(rs))} | >= {target:.0%} | "
                           f"{'yes' if ok >= target * len(rs) else 'no'} |")  # fmt: skip
    for level in (1, 2, 3):
        rs = [r for r in mj if r["task"] == 5 and r["level"] == level]
        if rs:
            ok = sum(r.get("height", 0) >= goal5 for r in rs)
            out.append(f"| task 5, level {level}: a standing tower of {goal5} | {_pct(ok, len(rs))} | >= 90% | "
                       f"{'yes' if ok >= 0.9 * len(rs) else 'no'} |")  # fmt: skip
    for tasks, name in (((1, 2, 3, 4), "tasks 1-4"), ((5,), "task 5")):
        rt = [r["sim_time"] / r["physics_wall"] for r in mj if r["task"] in tasks and r.get("physics_wall")]
        if rt:
            out.append(
                f"| real-time factor, {name} (median / min over runs) | {_med(rt):.1f}x / {min(rt):.1f}x | "
                f">= 10x | {'yes' if min(rt) >= 10 else 'median only' if _med(rt) >= 10 else 'no'} |"
            )
    return out


def _tower_lines(runs: list[dict], goal5: int) -> list[str]:
    """Task 5's standing tower heights in MuJoCo, per world, level and noise."""
    lines: list[str] = []
    t5 = [r for r in runs if r["task"] == 5 and r["world"] in ("mujoco", "mujoco-camera")]
    if t5:
        lines += [
            "",
            f"Task 5 in MuJoCo, standing tower heights (goal {goal5} large blocks; the report stacked 15):",
            "",
        ]
        for world, level, noise in sorted({(r["world"], r["level"], r["noise"]) for r in t5}):
            hs = [r.get("height", 0) for r in t5 if (r["world"], r["level"], r["noise"]) == (world, level, noise)]
            lines.append(f"- {world}, level {level}, noise {NOISE_LABEL[noise]}: min {min(hs)}, "
                         f"median {np.median(hs):.0f}, max {max(hs)}; {sum(h >= 15 for h in hs)}/{len(hs)} runs stand "
                         "15 or more")  # fmt: skip
    return lines


def table(runs: list[dict], goal5: int, header: str) -> str:
    """The markdown tables of every case in ``runs``."""
    cam = [r for r in runs if r["world"] == "mujoco-camera"]
    last = cam[-1].get("commit") if cam else None  # the code as it stands: the newest runs' commit
    lines = [header, *camera_goals(runs, goal5, True, last), *camera_goals(runs, goal5, True),
             *camera_goals(runs, goal5, False), *goals(runs, goal5), "", "## Every setting", ""]  # fmt: skip
    lines += [
        "| task | level | noise | world | success | motion [s] median | planning [s] median | placement error "
        "[mm] median of means / max | drops | knock-overs | tracking error [rad] median / max | real-time factor "
        "median / min |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    groups = sorted({(r["task"], r["level"], r["noise"]) for r in runs}, key=lambda g: (g[0], g[1], g[2] != "3mm"))
    for task, level, noise in groups:
        for world in WORLDS:
            rs = [r for r in runs if (r["task"], r["level"], r["noise"], r["world"]) == (task, level, noise, world)]
            if not rs:
                continue
            ok = sum(r["success"] for r in rs)
            em = [r.get("err_mean") for r in rs]
            ex = [r.get("err_max") for r in rs if r.get("err_max") is not None]
            rt = [r["sim_time"] / (r["physics_wall"] + r.get("perception_cpu", 0.0))
                  for r in rs if r.get("physics_wall")]  # fmt: skip
            tr = [r.get("tracking", 0.0) for r in rs if "tracking" in r]
            lines.append(
                f"| {task} | {level} | {NOISE_LABEL[noise]} | {world} | {_pct(ok, len(rs))} "
                f"| {_med([r.get('motion') for r in rs]):.1f} | {_med([r.get('planning') for r in rs]):.2f} "
                f"| {_med(em) * 1e3:.1f} / {max(ex, default=float('nan')) * 1e3:.1f} "
                f"| {sum(len(r.get('dropped', [])) for r in rs)} | {sum(len(r.get('knocked', [])) for r in rs)} "
                + (f"| {_med(tr):.3f} / {max(tr):.3f} " if world != "kinematic" and tr else "| - ")
                + (f"| {_med(rt):.0f}x / {min(rt):.0f}x |" if rt else "| - |")
            )
    lines += _tower_lines(runs, goal5)
    by = {_key(r): r for r in runs}
    split = [
        r for r in runs if r["world"] == "mujoco" and not r["success"]
        and by.get((r["task"], r["level"], r["noise"], r["seed"], "kinematic"), {}).get("success")
    ]  # fmt: skip
    lines += ["", f"Cases that succeed in the kinematic world and fail in MuJoCo ({len(split)}):", ""]
    lines += [f"- task {r['task']}, level {r['level']}, noise {NOISE_LABEL[r['noise']]}, seed {r['seed']}: {_why(r)}"
              for r in sorted(split, key=_key)] or ["- none"]  # fmt: skip
    other = [r for r in runs if not r["success"] and r not in split]
    if other:
        lines += ["", f"Other failed runs ({len(other)}):", ""]
        lines += [f"- {r['world']}: task {r['task']}, level {r['level']}, noise {NOISE_LABEL[r['noise']]}, "
                  f"seed {r['seed']}: {_why(r)}" for r in sorted(other, key=_key)]  # fmt: skip
    lines += _sleep_section(runs, by)
    reasons = Counter()
    for r in runs:
        for f in r.get("failures", []):
            reasons[(r["world"], f.split(" at ")[0].split(" (")[0][:100])] += 1
    if reasons:
        lines += ["", "Failures recovered from or not, by world and step (most common 20):", ""]
        lines += [f"- {w}: {h} ({c}x)" for (w, h), c in reasons.most_common(20)]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--seed-start", type=int, default=0, help="the first seed (fresh seeds: 100)")
    ap.add_argument("--blocks", type=int, default=6)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--tasks", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--levels", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--noises", nargs="+", default=["3mm", "none"], choices=list(NOISES))
    ap.add_argument("--worlds", nargs="+", default=["mujoco", "kinematic"], choices=list(WORLDS))
    ap.add_argument("--resume", action="store_true", help="skip the cases already in the runs file")
    ap.add_argument("--render", action="store_true", help="run nothing: write the tables of the runs file")
    ap.add_argument("--runs", type=Path, default=RESULTS / "tasks_runs.jsonl")
    ap.add_argument("--out", type=Path, default=RESULTS / "tasks.md")
    args = ap.parse_args()

    run = capture(MEASURES)
    t0 = time.perf_counter()
    goal5 = _goal5()
    done: dict[tuple, dict] = {}
    if (args.resume or args.render) and args.runs.exists():
        for line in args.runs.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                done[_key(r)] = r
    elif args.runs.exists():
        args.runs.unlink()
    # seed by seed over every (task, level), so that a run cut short has as many seeds in each; the
    # noise asked for first first; each case in both worlds
    jobs = [
        (task, level, noise, seed, goal5 if task == 5 else args.blocks, world)
        for noise in args.noises
        for task in args.tasks
        for level in args.levels
        for seed in range(args.seed_start, args.seed_start + args.seeds)
        for world in args.worlds
        if (task, level, noise, seed, world) not in done and not args.render
    ]
    jobs.sort(key=lambda j: (args.noises.index(j[2]), j[3], j[0] == 5, j[1], j[0], j[5]))
    args.runs.parent.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool, open(args.runs, "a") as fh:
        for k, r in enumerate(pool.map(one, jobs), 1):
            done[_key(r)] = r
            fh.write(json.dumps(r) + "\n")
            fh.flush()
            print(f"[{k}/{len(jobs)}] {r['world']:<9} task {r['task']} level {r['level']} noise {r['noise']} seed "
                  f"{r['seed']}: {'ok' if r['success'] else 'FAILED'} ({r['wall']:.1f} s)", flush=True)  # fmt: skip
            write_tables(args, run, done, goal5, k, len(jobs), time.perf_counter() - t0)  # partial tables as they go
    write_tables(args, run, done, goal5, len(jobs), len(jobs), time.perf_counter() - t0, echo=True)


def write_tables(
    args, run: Provenance, done: dict, goal5: int, finished: int, total: int, wall: float, echo: bool = False
) -> None:
    """Write the tables of every case in the runs file to ``args.out`` (the optimiser's section kept).

    The file begins with the provenance of this invocation (:mod:`rx200_opt.bench.provenance`).
    """
    load = os.getloadavg()
    commits = sorted({r.get("commit", "earlier") for r in done.values()})
    cmd = " ".join(["python benchmarks/tasks.py", *sys.argv[1:]])
    head = "\n".join(
        [
            "# Tasks 1-5 in the MuJoCo world and the kinematic world, side by side",
            "",
            f"`{cmd}` (this invocation: {finished} of {total} runs in {wall:.0f} s"
            + (", still running: the tables are partial" if finished < total else "")
            + f"; {len(done)} cases in the runs file, made on commits {', '.join(commits)}; 'earlier' are the "
            f"oracle's runs of the previous sessions); Python {platform.python_version()}, {platform.machine()}, "
            f"load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} on 2 cores shared with other work "
            f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}).",
            "",
            f"Tasks 1-4: {args.blocks} blocks per random scene; task 5: {goal5} large blocks (the height `rx200-opt "
            "reach` computes). Level 1: upright, centres >= 75 mm apart; 2: >= 50 mm, any yaw, sizes mixed; 3: as 2, "
            "a third of the blocks start stacked two high. Worlds: `mujoco` and `mujoco-awake` run the oracle (the "
            "synthetic detector on the simulator's truth; noise: its standard deviations on x, y and yaw, and with "
            "noise every pick uses the align step); `mujoco-camera` runs the controller on the camera alone (its "
            "belief; every pick aligns; the noise column does not apply, the camera has its sensor model); "
            f"`kinematic` the oracle in the kinematic world. Seeds {', '.join(map(str, DEV_SEEDS))} were used while "
            "developing the camera's belief and are reported apart. Success is judged on the world's state after "
            "every block came to rest. Placement error: distance in x, y of each placed block's centre from where "
            "the state machine put it. Tracking error: the largest joint error of the servos against the wanted "
            "trajectory at a control sample. Real-time factor: simulated time / processor time of the physics and "
            "the servo streaming (the thread's CPU time, on one core), plus, with the camera, the process's "
            "processor time of rendering, self-filtering and detecting the frames.",
        ]
    )
    text = header(run) + table(list(done.values()), goal5, head)
    if echo:
        print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    old = args.out.read_text() if args.out.exists() else ""
    if OPTIMISER_SECTION in old:  # benchmarks/timing_tasks.py's section stays
        text += "\n" + old[old.index(OPTIMISER_SECTION) :]
    args.out.write_text(text)


if __name__ == "__main__":
    main()
