"""Planner benchmark: the project's RRT-Connect beside OMPL's planners, like for like, tuned and held-out apart.

    rx200-opt bench planners [--runs N] [--time-limit T] [--executor local|dask] [--workers N] [--resume]

Runs the sweep ``benchmarks/sweeps/planners.toml`` (every planner on the tuned and the held-out
problem sets, 10 runs each, a budget of collision checks; rx200_opt.bench) and adds the like-for-like comparison:

- time: the project's RRT-Connect over OMPL's RRTConnect (both through the same batched motion
  check, and OMPL through its own per-state validator), as a ratio of medians and as the median of
  per-problem ratios, each with a bootstrap 95 % interval; the cost per collision check on each side;
- length: the project's smoothed paths over the best OMPL anytime planner's simplified ones (RRT*,
  BIT*, PRM given the whole check budget), per problem, raw lengths beside.

Writes benchmarks/results/planners.md, planners_time.png and planners_length.png, and the sweep's
files under benchmarks/results/planners/ (OMPL logs, sweep.db, records.json, results.md).
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import sys
import tomllib

import numpy as np

from rx200_opt.bench import run_sweep
from rx200_opt.bench.ompl_log import cpu_info
from rx200_opt.bench.problems import SPLITS, write_atomic
from rx200_opt.bench.provenance import capture, header
from rx200_opt.bench.report import nondeterministic, tables
from rx200_opt.bench.stats import fmt_ci, median_ci, ratio_ci
from rx200_opt.bench.sweep import REFERENCE_CHECK_COST, config_name, from_dict

HERE = pathlib.Path(__file__).resolve().parent
RESULTS = HERE / "results"
SWEEP = HERE / "sweeps" / "planners.toml"
OWN, OWN_RESTARTS = "rrt_connect", "rrt_connect_restarts[restarts=3]"
OMPL_RC, OMPL_RC_PS = "ompl:RRTConnect", "ompl:RRTConnect_per_state[motions=per_state]"
ANYTIME = ("ompl:RRTstar", "ompl:BITstar", "ompl:PRM")
#: The code these figures depend on (``rx200-opt bench stale``).
MEASURES = ("benchmarks/planners.py", "benchmarks/sweeps/planners.toml", "rx200_opt/bench", "rx200_opt/planning",
            "rx200_opt/collision", "rx200_opt/scene.py", "rx200_opt/robot.py", "rx200_opt/urdf")  # fmt: skip


def times(recs, time_limit):
    """Planning times [s]; a failure counts at its time to the end of its check budget (records without a
    check budget, from before budgets, at the wall-clock limit)."""
    return [r["plan_time"] if r["solved"] or r.get("max_checks") else time_limit for r in recs]


def med(x) -> float:
    a = np.asarray([v for v in x if v is not None and math.isfinite(v)], float)
    return float(np.median(a)) if a.size else math.nan


def per_problem(recs, config, key, solved_only=True):
    out = {}
    for r in recs:
        if r["config"] == config and (r["solved"] or not solved_only):
            out.setdefault(r["problem"], []).append(r[key])
    return {p: med(v) for p, v in out.items()}


def time_lines(recs, tl, mine, theirs, name) -> list[str]:
    a = [r for r in recs if r["config"] == mine]
    b = [r for r in recs if r["config"] == theirs]
    if not a or not b:
        return []
    r, lo, hi = ratio_ci(times(a, tl), times(b, tl))
    pa = {p: med(times([x for x in a if x["problem"] == p], tl)) for p in {x["problem"] for x in a}}
    pb = {p: med(times([x for x in b if x["problem"] == p], tl)) for p in {x["problem"] for x in b}}
    ratios = [pa[p] / pb[p] for p in sorted(pa) if p in pb and pb[p] > 0]
    pm, plo, phi = median_ci(ratios)
    ma, mb = median_ci(times(a, tl)), median_ci(times(b, tl))
    ca, cb = [x["plan_checks"] for x in a], [x["plan_checks"] for x in b]
    cr, clo, chi = ratio_ci(ca, cb)
    return [
        f"- Planning time, `{mine}` / `{theirs}` ({name}): medians {fmt_ci(*ma, scale=1e3, digits=1)} ms and "
        f"{fmt_ci(*mb, scale=1e3, digits=1)} ms, ratio of medians **{fmt_ci(r, lo, hi)}**; median of the "
        f"{len(ratios)} per-problem ratios {fmt_ci(pm, plo, phi)}, worst {max(ratios, default=math.nan):.2f}. "
        f"Collision checks to the first path (the machine-independent figure): medians {med(ca):.0f} and "
        f"{med(cb):.0f}, ratio {fmt_ci(cr, clo, chi)}."
    ]


def cost_line(recs, config) -> str:
    rr = [r for r in recs if r["config"] == config]
    checks = sum(r["plan_checks"] for r in rr)
    if not checks:
        return f"| {config} | - | - | - | - |"
    inside = 1e6 * sum(r["plan_check_time"] for r in rr) / checks
    allin = 1e6 * sum(r["plan_time"] for r in rr) / checks
    share = 100.0 * sum(r["plan_check_time"] for r in rr) / max(sum(r["plan_time"] for r in rr), 1e-12)
    return f"| {config} | {med([r['plan_checks'] for r in rr]):.0f} | {inside:.2f} | {allin:.2f} | {share:.0f} % |"


def length_lines(recs, variant) -> list[str]:
    mine = per_problem(recs, variant, "length")
    mine_raw = per_problem(recs, variant, "raw_length")
    best, best_raw, who = {}, {}, {}
    for c in ANYTIME:
        for p, v in per_problem(recs, c, "length").items():
            if math.isfinite(v) and v < best.get(p, math.inf):
                best[p], who[p] = v, c
        for p, v in per_problem(recs, c, "raw_length").items():
            if math.isfinite(v) and v < best_raw.get(p, math.inf):
                best_raw[p] = v
    probs = sorted(p for p in mine if p in best and math.isfinite(mine[p]))
    ratios = [mine[p] / best[p] for p in probs]
    raw_ratios = [mine[p] / best_raw[p] for p in probs if p in best_raw]
    own_raw_ratios = [mine_raw[p] / best_raw[p] for p in probs if p in best_raw]
    m, lo, hi = median_ci(ratios)
    mr, lor, hir = median_ci(raw_ratios)
    tot = med([r["time"] for r in recs if r["config"] == variant and r["solved"]])
    count = {c: sum(1 for p in probs if who[p] == c) for c in ANYTIME}
    best_by = ", ".join(f"{c[5:]} {n}" for c, n in count.items())
    return [
        f"- Smoothed length of `{variant}` (median total time {1e3 * tot:.0f} ms) / the best OMPL anytime "
        f"planner's **simplified** path per problem ({len(probs)} problems; best: {best_by}): median "
        f"**{fmt_ci(m, lo, hi)}**, worst {max(ratios, default=math.nan):.2f}. Against their raw paths: median "
        f"{fmt_ci(mr, lor, hir)}. Raw over raw: {med(own_raw_ratios):.2f}."
    ]


def straight_free(problem) -> bool:
    """Whether a straight motion from the start to some goal is free (checked here, every 0.005 rad)."""
    from rx200_opt.bench.problems import checker_for
    from rx200_opt.planning.checking import MotionChecker

    motion = MotionChecker(checker_for(problem.world))
    return any(motion.edge_is_free(problem.start_array, g) for g in problem.goals_array)


def boxplots(records, configs, out: pathlib.Path) -> list[pathlib.Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    for key, label, fname, log in [
        ("plan_time", "planning time to the first path [s] (solved runs)", "planners_time.png", True),
        ("length", "returned path length [rad] (project: smoothed; OMPL: simplified)", "planners_length.png", False),
    ]:
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.6), sharey=True)
        for ax, split in zip(axes, SPLITS, strict=True):
            recs = [r for r in records if r["split"] == split]
            data = [[r[key] for r in recs if r["config"] == c and r["solved"]] or [math.nan] for c in configs]
            ax.boxplot(data, showfliers=True)
            ax.set_xticks(range(1, len(configs) + 1), [c.split("[")[0] for c in configs], rotation=30, ha="right")
            if log:
                ax.set_yscale("log")
            ax.grid(True, axis="y", alpha=0.3)
            ax.set_title(f"{split.replace('_', '-')} problems ({len({r['problem'] for r in recs})})")
        axes[0].set_ylabel(label)
        fig.tight_layout()
        fig.savefig(out / fname, dpi=100)
        plt.close(fig)
        files.append(out / fname)
    return files


def preamble(sw, res: dict, args: argparse.Namespace, configs: list[str]) -> list[str]:
    """The file's opening: the sweep, the budget, the workers, how the planners are compared."""
    records, tl = res["records"], sw.time_limit
    return [
        "# Planner benchmark",
        "",
        f"`rx200-opt bench planners` (sweep `{sw.path}`): {len(sw.problems)} problems "
        f"({sum(p.split == 'tuned' for p in sw.problems)} tuned, {sum(p.split == 'held_out' for p in sw.problems)} "
        f"held-out) x {len(configs)} planner configurations x {sw.runs} runs; budget {sw.max_checks} collision checks "
        f"per planning call (`time_limit = {tl}` s at the reference {1e6 * REFERENCE_CHECK_COST:g} us per check; "
        f"the wall-clock cap, {sw.cap_for(sw.max_checks):.0f} s, is only a safety net); "
        f"{res['elapsed']:.0f} s of this invocation ({res['ran']} cells run, {res['skipped']} resumed) on "
        f"{args.workers} {args.executor} worker(s), {cpu_info()}, {os.cpu_count()} cores (the load in the block "
        "above counts the sweep's own workers). Every motion "
        "is checked every 0.005 rad through the project's batched motion check, OMPL's planners included (a Python "
        "`MotionValidator`); `ompl:RRTConnect_per_state` is OMPL's own validator calling the checker "
        "state by state. OMPL's planners run end to end in OMPL (PRM answers its queries itself) and "
        "their paths go through OMPL's `PathSimplifier`; the project's are smoothed by its own smoothing.",
        "",
        "Tuned problems: the nine scenes the project's planners were developed and tuned on. Held-out: "
        "seeded clutter at levels 1-4 (seed 100) and the motions tasks 1-5 asked for in a run of seed 100 "
        "(some while carrying a block), which no tuning has seen. Brackets: bootstrap 95 % intervals.",
        "",
        "The budget is the same number of collision checks for every planner: the project's planners and OMPL's "
        "RRTConnect end on their own long before it; OMPL's anytime planners (RRT*, BIT*, PRM) spend all of it, "
        "so their paths do not depend on the machine's speed or load (PRM's do: it times its own roadmap phases). "
        "A budget in checks gives a planner with a higher cost per check (BIT*) more time than one second would.",
        "",
        *nondeterministic(records),
    ]


def split_section(recs: list[dict], tl: float, straight: set[str], configs: list[str], split: str) -> list[str]:
    """One split's comparison: time and length ratios, all problems and those whose straight motion is blocked."""
    lines: list[str] = []
    n_all = len({r["problem"] for r in recs})
    n_straight = len({r["problem"] for r in recs} & straight)
    lines += ["", f"## {split.replace('_', '-')} problems ({n_all})", ""]
    lines += [f"All {n_all} problems ({n_straight} of them have a free straight motion from the start to a goal, "
              "which the project's planners try first and OMPL's do not):", ""]  # fmt: skip
    lines += time_lines(recs, tl, OWN, OMPL_RC, "same batched motion check")
    lines += time_lines(recs, tl, OWN, OMPL_RC_PS, "OMPL through its per-state validator")
    for v in (OWN, OWN_RESTARTS):
        lines += length_lines(recs, v)
    blocked = [r for r in recs if r["problem"] not in straight]
    if blocked and n_straight:
        lines += ["", f"The {n_all - n_straight} problems whose straight motion is blocked:", ""]
        lines += time_lines(blocked, tl, OWN, OMPL_RC, "same batched motion check")
        lines += time_lines(blocked, tl, OWN, OMPL_RC_PS, "OMPL through its per-state validator")
        for v in (OWN, OWN_RESTARTS):
            lines += length_lines(blocked, v)
    lines += [
        "",
        "Cost per collision check, per planner (configurations checked until the first path; time "
        "inside the checker per configuration; the planner's whole time per configuration; the checker's "
        "share of the planning time):",
        "",
        "| planner | checks (median) | in the checker [us] | planning time / checks [us] | checker share |",
        "|---|---|---|---|---|",
    ]
    lines += [cost_line(recs, c) for c in configs]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rx200-opt bench planners", description=__doc__.split("\n\n")[0])
    parser.add_argument("--sweep", type=pathlib.Path, default=SWEEP, help="the sweep file (default: %(default)s)")
    parser.add_argument("--runs", type=int, default=None, help="runs per planner and problem (default: the file's, 10)")
    parser.add_argument("--time-limit", type=float, default=None,
                        help="planning budget [s at the reference cost per check] (default: the file's)")  # fmt: skip
    parser.add_argument("--executor", choices=("local", "dask"), default="local")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--scheduler", default=None)
    parser.add_argument("--resume", action="store_true", help="keep the cells already in the output folder")
    parser.add_argument("--out", type=pathlib.Path, default=RESULTS, help="results folder (default: %(default)s)")
    args = parser.parse_args(argv)
    data = tomllib.loads(args.sweep.read_text())
    if args.runs is not None:
        data["sweep"]["runs"] = args.runs
    if args.time_limit is not None:
        data["sweep"]["time_limit"] = args.time_limit
    run = capture(MEASURES)
    sw = from_dict(data, str(args.sweep.relative_to(HERE.parent) if args.sweep.is_relative_to(HERE.parent)
                             else args.sweep))  # fmt: skip
    res = run_sweep(sw, args.executor, args.workers, args.scheduler, args.out / "planners", args.resume)
    records, tl = res["records"], sw.time_limit
    configs = [config_name(b.label, c) for b in sw.blocks for c in b.configs()]
    pngs = boxplots(records, configs, args.out)
    straight = {p.name for p in sw.problems if straight_free(p)}
    lines = preamble(sw, res, args, configs)
    for split in SPLITS:
        recs = [r for r in records if r["split"] == split]
        if recs:
            lines += split_section(recs, tl, straight, configs, split)
    lines += ["", "## All planners", *tables(records, configs, tl)]
    lines += [
        "",
        "Files: `planners/` (the sweep's `records.json`, `ompl/*.log` OMPL benchmark logs, `sweep.db` for "
        "Planner Arena, `results.md`), " + ", ".join(f"`{p.name}`" for p in pngs) + ".",
    ]
    text = header(run) + "\n".join(lines) + "\n"
    write_atomic(args.out / "planners.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
