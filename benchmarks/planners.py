"""Planner benchmark: the project's RRT and RRT-Connect beside OMPL's planners, same problems, same checker.

    rx200-opt bench planners [--runs N] [--time-limit T] [--planners ...] [--threads K]

Every planner x problem x run, interleaved per problem (so machine load hits all planners alike),
with a tqdm progress bar. Problems are grasp-to-grasp queries from the scenes in benchmarks/scenes/
(see planning_scenes.py). The project's planners smooth their paths (Algorithm 2 and further);
OMPL's planners run with OMPL's own simplifier (``simplify=True``), as OMPL's benchmark does, and are
timed to their first (raw) path like ours; anytime planners (RRT*, BIT*, PRM) use the whole budget.

Writes to benchmarks/results/:
- planners.md: per planner and scene, success rate, median and p95 planning time, collision checks,
  raw and smoothed length, and the issue's goals as measured ratios;
- planners_ompl/*.log (OMPL's benchmark log format, one experiment per problem) and planners.db
  (their SQLite database via ompl's readBenchmarkLog, which Planner Arena reads);
- planners.json (every run), planners_time.png and planners_length.png (box plots).
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import math
import pathlib
import platform
import socket
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import planning_scenes as ps
from tqdm import tqdm

from rx200_opt import CollisionChecker, NoPathError, PlanningError, Robot, Scene, plan
from rx200_opt.errors import InputError
from rx200_opt.planning.checking import DEFAULT_RESOLUTION
from rx200_opt.planning.ompl_planners import ANYTIME, available_ompl_planners

RESULTS = pathlib.Path(__file__).resolve().parent / "results"
PLANNERS = (
    "rrt",
    "rrt_connect",
    "rrt_connect[restarts=3]",
    "ompl:RRTConnect",
    "ompl:RRT",
    "ompl:RRTstar",
    "ompl:BITstar",
    "ompl:PRM",
    "ompl:KPIECE1",
    "ompl:LazyPRM",
)
#: OMPL's PlannerStatus values, in its enum order (the log's "status" enum).
STATUS = (
    "Unknown status",
    "Invalid start",
    "Invalid goal",
    "Unrecognized goal type",
    "Timeout",
    "Approximate solution",
    "Exact solution",
    "Crash",
    "Abort",
    "Infeasible",
)


def parse_spec(spec: str) -> tuple[str, dict]:
    """``"rrt_connect[restarts=3]"`` -> ("rrt_connect", {"restarts": 3}); values are Python literals."""
    import ast

    name, _, rest = spec.partition("[")
    opts = {}
    for item in filter(None, rest.rstrip("]").split(",")):
        key, _, value = item.partition("=")
        opts[key.strip()] = ast.literal_eval(value.strip())
    return name, opts


def options(planner: str) -> dict:
    """plan() options per planner: OMPL's simplifier for OMPL's planners, our smoothing for ours."""
    name, extra = parse_spec(planner)
    base = {"simplify": True, "smooth": False} if name.startswith("ompl:") else {}
    return base | extra


def run_one(checker, problem, planner: str, time_limit: float, seed: int) -> dict:
    rec = {"scene": problem.scene, "problem": problem.name, "planner": planner, "seed": seed}
    t0 = time.perf_counter()
    try:
        name = parse_spec(planner)[0]
        path = plan(checker, problem.start, problem.goals, name, time_limit, seed, **options(planner))
    except NoPathError as exc:
        s = exc.stats
        rec |= {"solved": False, "plan_time": s.plan_time, "smooth_time": 0.0, "time": s.time}
        rec |= {"plan_checks": s.plan_checks, "checks": s.collision_checks, "nodes": s.nodes}
        rec |= {"raw_length": math.nan, "length": math.nan, "raw_waypoints": 0, "waypoints": 0}
        return rec
    except PlanningError:
        # the planner's path failed plan()'s final dense re-check: a failure, at its wall time
        elapsed = time.perf_counter() - t0
        rec |= {"solved": False, "plan_time": elapsed, "smooth_time": 0.0, "time": elapsed}
        rec |= {"plan_checks": 0, "checks": 0, "nodes": 0, "rejected": True}
        rec |= {"raw_length": math.nan, "length": math.nan, "raw_waypoints": 0, "waypoints": 0}
        return rec
    s = path.stats
    rec |= {"solved": True, "plan_time": s.plan_time, "smooth_time": s.smooth_time, "time": s.time}
    rec |= {"plan_checks": s.plan_checks, "checks": s.collision_checks, "nodes": s.nodes}
    rec |= {"raw_length": s.raw_length, "length": s.smoothed_length}
    rec |= {"raw_waypoints": s.raw_waypoints, "waypoints": s.waypoints}
    return rec


# --------------------------------------------------------------------------- OMPL log + database
def cpu_info() -> str:
    with contextlib.suppress(OSError):
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def ompl_log_name(planner: str) -> str:
    name, opts = parse_spec(planner)
    suffix = "".join(f"_{k}{v}" for k, v in opts.items())
    return (f"geometric_{name[5:]}" if name.startswith("ompl:") else f"rx200_{name}") + suffix


LOG_PROPERTIES = (
    ("time", "REAL", lambda r: r["plan_time"]),
    ("solved", "BOOLEAN", lambda r: int(r["solved"])),
    ("status", "ENUM", lambda r: 6 if r["solved"] else 4),
    ("approximate solution", "BOOLEAN", lambda r: 0),
    ("correct solution", "BOOLEAN", lambda r: int(r["solved"])),
    ("solution length", "REAL", lambda r: r["raw_length"]),
    ("simplified solution length", "REAL", lambda r: r["length"]),
    ("simplification time", "REAL", lambda r: r["smooth_time"]),
    ("solution segments", "INTEGER", lambda r: max(r["raw_waypoints"] - 1, 0)),
    ("simplified solution segments", "INTEGER", lambda r: max(r["waypoints"] - 1, 0)),
    ("graph states", "INTEGER", lambda r: r["nodes"]),
    ("collision checks", "INTEGER", lambda r: r["checks"]),
    ("planner collision checks", "INTEGER", lambda r: r["plan_checks"]),
    ("total time", "REAL", lambda r: r["time"]),
)


def write_ompl_log(path: pathlib.Path, problem, records: list[dict], planners, args, started, total) -> None:
    """One experiment in OMPL's benchmark log format (read by ompl_benchmark_statistics.py)."""
    import ompl

    version = getattr(ompl, "__version__", None) or "2.0.1"
    lines = [
        f"OMPL version {version}",
        f"Experiment {problem.name.replace(' ', '_')}",
        "0 experiment properties",
        f"Running on {socket.gethostname()}",
        f"Starting at {started.strftime('%Y-%m-%d %H:%M:%S')}",
        "<<<|",
        f"rx200-opt planner benchmark: scene {problem.scene}, start {np.round(problem.start, 4).tolist()} rad,",
        f"{len(problem.goals)} goal configurations (top-down grasp IK solutions); "
        f"checker resolution {DEFAULT_RESOLUTION} rad",
        "|>>>",
        "<<<|",
        cpu_info(),
        "|>>>",
        f"{args.seed} is the random seed",
        f"{args.time_limit} seconds per run",
        "4096 MB per run",
        f"{args.runs} runs per planner",
        f"{total:.3f} seconds spent to collect the data",
        "1 enum types",
        "status|" + "|".join(STATUS),
        f"{len(planners)} planners",
    ]
    for planner in planners:
        runs = [r for r in records if r["planner"] == planner]
        lines += [ompl_log_name(planner), "0 common properties", f"{len(LOG_PROPERTIES)} properties for each run"]
        lines += [f"{name} {kind}" for name, kind, _ in LOG_PROPERTIES]
        lines.append(f"{len(runs)} runs")
        for r in runs:
            vals = []
            for _, _, get in LOG_PROPERTIES:
                v = get(r)
                vals.append("" if isinstance(v, float) and not math.isfinite(v) else f"{v}")
            lines.append("; ".join(vals) + "; ")
        lines.append(".")
    path.write_text("\n".join(lines) + "\n")


def write_database(db: pathlib.Path, logs: list[pathlib.Path]) -> None:
    from ompl.tools import computeViews, readBenchmarkLog

    db.unlink(missing_ok=True)
    with contextlib.redirect_stdout(io.StringIO()):  # it prints a line per file and planner
        readBenchmarkLog(str(db), [str(p) for p in logs], "")
        computeViews(str(db), False)  # the best-configuration views, as ompl_benchmark_statistics.py does


# --------------------------------------------------------------------------- tables and plots
def med(x) -> float:
    x = np.asarray([v for v in x if np.isfinite(v)], float)
    return float(np.median(x)) if x.size else math.nan


def p95(x) -> float:
    x = np.asarray([v for v in x if np.isfinite(v)], float)
    return float(np.percentile(x, 95)) if x.size else math.nan


def row(planner: str, recs: list[dict], time_limit: float) -> str:
    ok = [r for r in recs if r["solved"]]
    # failures count at the time limit in the time statistics (they used it all)
    times = [r["plan_time"] if r["solved"] else time_limit for r in recs]
    return (
        f"| {planner} | {100.0 * len(ok) / max(len(recs), 1):.0f} % | "
        f"{1e3 * med(times):.1f} | {1e3 * p95(times):.1f} | "
        f"{med([r['plan_checks'] for r in recs]):.0f} | {med([r['raw_length'] for r in ok]):.2f} | "
        f"{med([r['length'] for r in ok]):.2f} | {1e3 * med([r['smooth_time'] for r in ok]):.1f} |"
    )


HEADER = (
    "| planner | success | median time [ms] | p95 time [ms] | collision checks | raw length [rad] | "
    "smoothed length [rad] | smoothing time [ms] |\n|---|---|---|---|---|---|---|---|"
)


def goals(records: list[dict], planners, time_limit: float) -> list[str]:
    out = []
    own = [r for r in records if r["planner"] == "rrt_connect"]
    omp = [r for r in records if r["planner"] == "ompl:RRTConnect"]
    if own:
        ok = [r for r in own if r["solved"] and r["plan_time"] <= 1.0]
        out.append(
            f"- Project RRT-Connect solved **{len(ok)} / {len(own)}** runs "
            f"({100.0 * len(ok) / len(own):.1f} %) within 1 s (goal: 100 %)."
        )
    if own and omp:
        t_own = med([r["plan_time"] if r["solved"] else time_limit for r in own])
        t_omp = med([r["plan_time"] if r["solved"] else time_limit for r in omp])
        per = []
        for prob in sorted({r["problem"] for r in own}):
            a = med([r["plan_time"] for r in own if r["problem"] == prob and r["solved"]])
            b = med([r["plan_time"] for r in omp if r["problem"] == prob and r["solved"]])
            if math.isfinite(a) and math.isfinite(b):
                per.append(a / b)
        c_own, c_omp = med([r["plan_checks"] for r in own]), med([r["plan_checks"] for r in omp])
        out.append(
            f"- Median planning time: project RRT-Connect {1e3 * t_own:.1f} ms, OMPL RRTConnect "
            f"{1e3 * t_omp:.1f} ms: ratio **{t_own / t_omp:.2f}** (goal: <= 1; median of per-problem "
            f"ratios {med(per):.2f}). Collision checks: {c_own:.0f} vs {c_omp:.0f} (ratio {c_own / c_omp:.2f})."
        )
    anytime = [p for p in planners if p.startswith("ompl:") and p[5:] in ANYTIME]
    for variant in [p for p in planners if parse_spec(p)[0] == "rrt_connect"]:
        if anytime:
            out.append(length_goal(records, variant, anytime, time_limit))
    return out


def length_goal(records: list[dict], variant: str, anytime: list[str], time_limit: float) -> str:
    """Goal 3: smoothed length of ``variant`` over the best anytime OMPL planner's, per problem."""

    def best(prob: str, key: str) -> float:
        vals = [
            med([r[key] for r in records if r["planner"] == p and r["problem"] == prob and r["solved"]])
            for p in anytime
        ]
        vals = [v for v in vals if math.isfinite(v)]
        return min(vals) if vals else math.nan

    own = [r for r in records if r["planner"] == variant]
    raw_ratio, simp_ratio = [], []
    for prob in sorted({r["problem"] for r in own}):
        mine = med([r["length"] for r in own if r["problem"] == prob and r["solved"]])
        raw_ratio.append(mine / best(prob, "raw_length"))
        simp_ratio.append(mine / best(prob, "length"))
    raw_ratio = [x for x in raw_ratio if math.isfinite(x)]
    simp_ratio = [x for x in simp_ratio if math.isfinite(x)]
    tot = med([r["time"] for r in own if r["solved"]])
    names = ", ".join(p[5:] for p in anytime)
    return (
        f"- Smoothed length of `{variant}` (median total time {1e3 * tot:.0f} ms) / best OMPL anytime "
        f"planner ({names}, {time_limit} s) per problem: median **{med(raw_ratio):.2f}**, worst "
        f"{max(raw_ratio, default=math.nan):.2f} against their paths as planned (goal: <= 1.15); median "
        f"**{med(simp_ratio):.2f}**, worst {max(simp_ratio, default=math.nan):.2f} against their paths "
        "after OMPL's simplifier."
    )


def boxplots(records: list[dict], planners, out_dir: pathlib.Path) -> list[pathlib.Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    for key, label, fname, log in [
        ("plan_time", "planning time [s] (solved runs)", "planners_time.png", True),
        ("length", "returned path length [rad] (smoothed / OMPL-simplified)", "planners_length.png", False),
    ]:
        data = [[r[key] for r in records if r["planner"] == p and r["solved"]] for p in planners]
        fig, ax = plt.subplots(figsize=(10, 4.5))
        ax.boxplot([d if d else [math.nan] for d in data], showfliers=True)
        ax.set_xticks(range(1, len(planners) + 1), planners, rotation=30, ha="right")
        if log:
            ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.grid(True, axis="y", alpha=0.3)
        ax.set_title(f"rx200-opt planner benchmark ({len({r['problem'] for r in records})} problems)")
        fig.tight_layout()
        fig.savefig(out_dir / fname, dpi=110)
        plt.close(fig)
        files.append(out_dir / fname)
    return files


# --------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rx200-opt bench planners", description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=2, help="runs per planner and problem (default: %(default)s)")
    parser.add_argument("--time-limit", type=float, default=1.0, help="planning budget [s] (default: %(default)s)")
    parser.add_argument("--planners", nargs="+", default=list(PLANNERS), help="planner names for plan()")
    parser.add_argument("--scenes", nargs="+", default=None, help="scene names in benchmarks/scenes (default: all)")
    parser.add_argument("--random", type=int, nargs="*", default=[1, 2, 3], help="seeds of random scenes")
    parser.add_argument("--problems", type=int, default=4, help="problems per scene (default: %(default)s)")
    parser.add_argument("--threads", type=int, default=None, help="checker threads (default: the checker's)")
    parser.add_argument("--seed", type=int, default=0, help="first seed; run k uses seed + k")
    parser.add_argument("--out", type=pathlib.Path, default=RESULTS, help="output folder")
    args = parser.parse_args(argv)
    if args.runs < 1 or not args.time_limit > 0:
        parser.error("--runs must be >= 1 and --time-limit > 0")

    ompl_names = set(available_ompl_planners())
    planners, skipped = [], []
    for p in args.planners:
        if p.startswith("ompl:") and parse_spec(p)[0][5:] not in ompl_names:
            skipped.append(p)
        else:
            planners.append(p)
    for p in skipped:
        print(f"note: {p} is not in the installed OMPL's Python bindings; skipped", file=sys.stderr)

    ps.SCENES_DIR.mkdir(parents=True, exist_ok=True)
    for k in args.random:  # random scenes by seed, written so that the files document the run
        path = ps.SCENES_DIR / f"random_{k}.json"
        if not path.exists():
            ps.random_scene(k).save(path)
    if not any(ps.SCENES_DIR.glob("*.json")):
        ps.write_scenes(args.random)
    names = args.scenes or sorted(
        p.stem
        for p in ps.SCENES_DIR.glob("*.json")
        if not p.stem.startswith("random_") or int(p.stem.split("_")[1]) in args.random
    )
    robot = Robot()
    jobs = []
    for name in names:
        scene = Scene.load(ps.SCENES_DIR / f"{name}.json")
        kw = {} if args.threads is None else {"n_threads": args.threads}
        checker = CollisionChecker(robot, scene, **kw)
        for prob in ps.problems(name, scene, robot, checker, args.problems):
            jobs.append((checker, prob))
    if not jobs:
        print("no problems: every grasp collides", file=sys.stderr)
        return 1

    args.out.mkdir(parents=True, exist_ok=True)
    log_dir = args.out / "planners_ompl"
    log_dir.mkdir(exist_ok=True)
    for old in log_dir.glob("*.log"):
        old.unlink()
    records: list[dict] = []
    logs = []
    t_all = time.perf_counter()
    started = datetime.datetime.now(datetime.UTC)
    with tqdm(total=len(jobs) * args.runs * len(planners), unit="plan", desc="planners") as bar:
        for checker, prob in jobs:
            t0 = time.perf_counter()
            mine = []
            for run in range(args.runs):
                for planner in planners:
                    bar.set_postfix_str(f"{prob.name} {planner}"[:48])
                    try:
                        mine.append(run_one(checker, prob, planner, args.time_limit, args.seed + run))
                    except InputError as exc:
                        print(f"\n{planner}: {exc}", file=sys.stderr)
                        return 2
                    bar.update()
            records += mine
            log = log_dir / f"{prob.name.replace(':', '__').replace('->', '_to_')}.log"
            write_ompl_log(log, prob, mine, planners, args, started, time.perf_counter() - t0)
            logs.append(log)
    total = time.perf_counter() - t_all
    write_database(args.out / "planners.db", logs)
    (args.out / "planners.json").write_text(json.dumps(records, indent=1) + "\n")
    pngs = boxplots(records, planners, args.out)

    threads = jobs[0][0].n_threads
    lines = [
        "# Planner benchmark",
        "",
        f"`rx200-opt bench planners --runs {args.runs} --time-limit {args.time_limit}`: {len(jobs)} problems "
        f"(grasp to grasp, top-down IK) in {len(names)} scenes x {len(planners)} planners x {args.runs} runs, "
        f"{total:.0f} s in all, {started.strftime('%Y-%m-%d %H:%M')} UTC on {cpu_info()} "
        f"({socket.gethostname()}); collision checker: margin {jobs[0][0].margin} m, {threads} thread(s); "
        f"every motion checked every {DEFAULT_RESOLUTION} rad "
        "(Euclidean joint-space step, OMPL's resolution set to match).",
        "",
        "Time is the planner's time to its first path (failures count at the time limit); our smoothing "
        "and OMPL's simplifier come on top (last column). Lengths are medians over solved runs; "
        "'smoothed' is the returned path: project planners after Algorithm 2 and further shortening, "
        "OMPL planners after OMPL's simplifier. Collision checks are the planner's own.",
        "",
        "## Goals (issue 4), measured in this run",
        "",
        *goals(records, planners, args.time_limit),
    ]
    if skipped:
        lines.append(f"- Not run: {', '.join(skipped)} (not exposed by the installed OMPL's Python bindings).")
    lines += ["", "## All problems", "", HEADER]
    lines += [row(p, [r for r in records if r["planner"] == p], args.time_limit) for p in planners]
    for name in names:
        recs = [r for r in records if r["scene"] == name]
        if not recs:
            continue
        n_prob = len({r["problem"] for r in recs})
        lines += ["", f"## {name} ({n_prob} problems)", "", HEADER]
        lines += [row(p, [r for r in recs if r["planner"] == p], args.time_limit) for p in planners]
    lines += [
        "",
        "Files: `planners_ompl/*.log` (OMPL benchmark logs), `planners.db` (their SQLite database for "
        "Planner Arena / ompl_benchmark_statistics.py), `planners.json` (every run), "
        + ", ".join(f"`{p.name}`" for p in pngs)
        + ".",
    ]
    text = "\n".join(lines) + "\n"
    (args.out / "planners.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
