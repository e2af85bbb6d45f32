"""The compiled planners like for like against OMPL's RRTConnect, on held-out problems whose straight line is blocked.

    python benchmarks/planners_compiled.py [--runs 10] [--set heldout|tuned|clutter300] [--out FILE]

Every configuration plans the same problems with the same seeds (``seed = run``), a budget of
collision checks (deterministic), every motion checked every 0.005 rad:

- ``rrt_connect_compiled`` (the project's RRT-Connect compiled whole, its walks certified by
  intervals on the compiled core) with and without the straight-line pre-check (``direct``), its
  ``reach`` swept;
- the Python ``rrt_connect`` (the reference, on the same core's verdicts);
- OMPL's RRTConnect given the project's fastest motion check through its callback (``motions =
  "compiled"``: one call of the compiled core per motion, the check the compiled planners use),
  with and without the same pre-check (``direct``), its ``range`` swept; and with OMPL's
  ``PathSimplifier`` (simplifyMax) for the length comparison.

Figures: the first path's time (``plan_time``) and checks, the time with smoothing (``plan_time +
smooth_time``; OMPL's simplifier is its smoothing), and the returned length. Intervals: a
bootstrap over problems with the runs resampled inside each drawn problem (2,000 draws). Ratios
are of medians over all runs. Every returned path is re-checked here every 0.002 rad by coal
alone (no compiled code): the count of failures is reported. Where the compiled planner's time goes:
the calling thread's CPU time of ``plan()``'s phases (validation, planner, smoothing, re-check),
each timed on its own (:func:`phase_split`).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from rx200_opt.bench.contact_samples import coal_checker
from rx200_opt.bench.problems import checker_for, resolve, write_atomic
from rx200_opt.bench.provenance import capture, header
from rx200_opt.errors import NoPathError
from rx200_opt.planning import plan
from rx200_opt.planning.base import Problem
from rx200_opt.planning.budget import Budget
from rx200_opt.planning.checking import MotionChecker
from rx200_opt.planning.registry import make_planner

RESULTS = Path(__file__).resolve().parent / "results" / "planners_compiled.md"
MEASURES = ("benchmarks/planners_compiled.py", "rx200_opt/planning", "rx200_opt/collision")
BUDGET = 200_000

#: (label, planner, options): the defaults first, then the sweeps.
CONFIGS: tuple[tuple[str, str, dict], ...] = (
    ("compiled, pre-check", "rrt_connect_compiled", {}),
    ("compiled, no pre-check", "rrt_connect_compiled", {"direct": False}),
    ("python, pre-check", "rrt_connect", {}),
    ("OMPL, pre-check", "ompl:RRTConnect", {"motions": "compiled", "direct": True}),
    ("OMPL, no pre-check", "ompl:RRTConnect", {"motions": "compiled"}),
    ("OMPL simplified, pre-check", "ompl:RRTConnect", {"motions": "compiled", "direct": True, "simplify": True}),
    *((f"compiled reach {r}", "rrt_connect_compiled", {"reach": r}) for r in (0.5, 2.0, math.inf)),
    *(
        (f"OMPL range {r}", "ompl:RRTConnect", {"motions": "compiled", "direct": True, "range": r})
        for r in (0.5, 1.0, 2.0)
    ),
)


#: The problem sets ``--set`` names: the held-out split (the headline, never developed on) and two
#: sets the planners are developed on: the tuned split, and clutter of another seed.
SETS = {
    "heldout": ("split:held_out",),
    "tuned": ("split:tuned",),
    "clutter300": tuple(f"clutter:{level}:300" for level in (1, 2, 3, 4)),
}


#: How the report names each set, and what it says of it.
WHAT = {"heldout": "held-out", "tuned": "tuned-split", "clutter300": "clutter (seed 300)"}
ABOUT = {
    "heldout": "held out: no tuning has seen them",
    "tuned": "the tuned split: the planners were developed on these",
    "clutter300": "clutter of seed 300: the planners were developed on these",
}
#: What the compiled planners' settings were developed on (never the held-out problems).
DEVELOPED_ON = (
    "Development: the compiled planners' walk stretches (`WALK_FIRST`, `WALK_GROWTH`) and smoothing (its "
    "budget, the merging of straight runs, the partial shortcuts' least gain `MIN_GAIN`) were chosen on the "
    "tuned split's blocked problems and clutter of seed 300 (`--set tuned`, `--set clutter300`), seeds 0 - 4, "
    "never on the held-out problems."
)


def blocked_problems(which: str = "heldout") -> list:
    """The problems of set ``which`` (:data:`SETS`) whose straight motion to every goal is blocked (coal alone)."""
    out = []
    for p in (p for spec in SETS[which] for p in resolve(spec)):
        motion = MotionChecker(coal_checker(checker_for(p.world)))
        if not any(motion.edge_is_free(p.start_array, g) for g in p.goals_array):
            out.append(p)
    return out


def cpu_first(problem, planner: str, options: dict, seed: int) -> float:
    """The thread's CPU time [s] of a plan() call to the first path (no smoothing, no simplifier)."""
    checker = checker_for(problem.world)
    kw = {k: v for k, v in options.items() if k != "simplify"}
    t0 = time.thread_time()
    try:
        plan(checker, problem.start_array, problem.goals_array, planner=planner, seed=seed, max_checks=BUDGET,
             time_limit=math.inf, smooth=False, **kw)  # fmt: skip
    except NoPathError:
        pass
    return time.thread_time() - t0


def run_one(problem, planner: str, options: dict, seed: int) -> dict:
    """One planning call's figures, its path re-checked by coal alone every 0.002 rad."""
    checker = checker_for(problem.world)
    smooth = planner != "ompl:RRTConnect"  # OMPL's own simplifier is its smoothing (``simplify``)
    kw = dict(options)
    first = cpu_first(problem, planner, options, seed)
    t0, p0 = time.thread_time(), time.process_time()
    try:
        path = plan(checker, problem.start_array, problem.goals_array, planner=planner, seed=seed,
                    max_checks=BUDGET, time_limit=math.inf, smooth=smooth, **kw)  # fmt: skip
    except NoPathError as exc:
        s = exc.stats
        return {"solved": False, "plan": s.plan_time, "total": s.plan_time, "checks": s.plan_checks,
                "length": math.nan, "cpu_first": first, "cpu_total": time.thread_time() - t0}  # fmt: skip
    cpu_total, process_total = time.thread_time() - t0, time.process_time() - p0
    s = path.stats
    bad, between = fine_failure(checker, path.waypoints)
    return {"solved": True, "plan": s.plan_time, "total": s.plan_time + s.smooth_time, "checks": s.plan_checks,
            "length": path.length, "bad": bad, "between": between, "cpu_first": first,
            "cpu_total": cpu_total, "process_total": process_total}  # fmt: skip


def fine_failure(checker, waypoints: np.ndarray) -> tuple[bool, bool]:
    """Whether coal alone finds the path colliding every 0.002 rad, and if so whether every 0.005 rad sample is free.

    A path of the second kind collides only between the samples the planners check (0.005 rad
    apart): the resolution's limit, not a wrong verdict.
    """
    coal = coal_checker(checker)
    if MotionChecker(coal, 0.002).path_is_free(waypoints)[0]:
        return False, False
    return True, MotionChecker(coal, 0.005).path_is_free(waypoints)[0]


PHASES = (
    "validation (Problem.build)",
    "planner to the first path",
    "smoothing",
    "re-check of the smoothed path (none when the smoothing has checked it)",
)


def phase_split(problem, seed: int) -> list[float]:
    """The calling thread's CPU time [s] of plan()'s phases for ``rrt_connect_compiled``, each timed on its own.

    The phases ``plan()`` runs, called one by one through the public pieces: the problem's
    validation, the planner's ``solve`` (the pre-check and the compiled loop), its ``smooth`` and
    the re-check of the smoothed path; what is left of a ``plan()`` call (options, statistics,
    the result) is the whole call's time minus these.
    """
    checker = checker_for(problem.world)
    clock = time.thread_time
    t0 = clock()
    pb = Problem.build(checker, problem.start_array, problem.goals_array)
    t1 = clock()
    solver, motion = make_planner("rrt_connect_compiled"), MotionChecker(checker, 0.005)
    rng = np.random.default_rng(seed)
    sol = solver.solve(pb, motion, rng, Budget(motion, BUDGET))
    t2 = clock()
    W, checked_at = solver.smooth_checked(pb, motion, np.array(sol.waypoints), rng, 50, True, 60)
    t3 = clock()
    if checked_at is None:  # as plan(): a path the smoother checked at the re-check's resolution is not re-checked
        motion.path_is_free(W, 0.005)
    t4 = clock()
    return [t1 - t0, t2 - t1, t3 - t2, t4 - t3]


def nested_bootstrap(per_problem: list[list[float]], stat=np.median, draws: int = 2000, seed: int = 0):
    """``stat`` of every run pooled, and its 95 % interval: problems resampled, runs resampled inside each."""
    rng = np.random.default_rng(seed)
    pooled = np.concatenate([np.asarray(v, float) for v in per_problem])
    out = np.empty(draws)
    n = len(per_problem)
    for d in range(draws):
        pick = rng.integers(0, n, n)
        out[d] = stat(np.concatenate([rng.choice(per_problem[i], len(per_problem[i])) for i in pick]))
    lo, hi = np.percentile(out, [2.5, 97.5])
    return float(stat(pooled)), float(lo), float(hi)


def nested_ratio(a: list[list[float]], b: list[list[float]], draws: int = 2000, seed: int = 0):
    """Median of ``a`` over median of ``b`` (the same problems), with the nested bootstrap's interval."""
    rng = np.random.default_rng(seed)
    n = len(a)
    out = np.empty(draws)
    for d in range(draws):
        pick = rng.integers(0, n, n)
        xa = np.concatenate([rng.choice(a[i], len(a[i])) for i in pick])
        xb = np.concatenate([rng.choice(b[i], len(b[i])) for i in pick])
        out[d] = np.median(xa) / np.median(xb)
    lo, hi = np.percentile(out, [2.5, 97.5])
    return float(np.median(np.concatenate(a)) / np.median(np.concatenate(b))), float(lo), float(hi)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--set", choices=tuple(SETS), default="heldout",
                        help="the problems (default: %(default)s; 'tuned', 'clutter300': development)")  # fmt: skip
    args = parser.parse_args(argv)
    run = capture(MEASURES)
    problems = blocked_problems(args.set)
    for p in problems[:1]:  # compile (cached) before anything is timed
        run_one(p, "rrt_connect_compiled", {}, 0)
        run_one(p, "ompl:RRTConnect", {"motions": "compiled", "direct": True}, 0)
    res: dict[str, list[list[dict]]] = {label: [] for label, _, _ in CONFIGS}
    split = []
    for p in problems:
        for label, planner, options in CONFIGS:
            res[label].append([run_one(p, planner, options, seed) for seed in range(args.runs)])
        split += [phase_split(p, seed) for seed in range(args.runs)]
        print(p.name, flush=True)
    md = report(res, problems, args.runs, args.set) + split_report(np.array(split), res)
    write_atomic(args.out, header(run) + "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


def split_report(split: np.ndarray, res) -> list[str]:
    """Where the compiled planner's plan() time goes: CPU medians of its phases."""
    total = np.median([r["cpu_total"] for runs in res["compiled, pre-check"] for r in runs if r["solved"]])
    md = ["", "Where the time goes: `rrt_connect_compiled` with the pre-check, the calling thread's CPU time of "
          "plan()'s phases, each timed on its own (`phase_split`), medians and 95th percentiles over every run:", "",
          "| phase | CPU [ms] median | p95 |", "|---|---|---|"]  # fmt: skip
    for i, name in enumerate(PHASES):
        md.append(f"| {name} | {np.median(split[:, i]) * 1e3:.3f} | {np.percentile(split[:, i], 95) * 1e3:.3f} |")
    md.append(f"| the whole plan() call with smoothing (table above) | {total * 1e3:.3f} | |")
    runs = [r for rs in res["compiled, pre-check"] for r in rs if r["solved"]]
    ratio = sum(r["process_total"] for r in runs) / sum(r["cpu_total"] for r in runs)
    md += [
        "",
        f"The process's CPU time over the calling thread's, summed over those plan() calls: {ratio:.3f} (no "
        "other thread works for them). The CPU columns exceed the wall-clock ones because they cover the whole "
        "plan() call (validation, smoothing, re-check, result), the wall-clock ones the planner's phase only.",
    ]
    return md


def figure(res, label: str, key: str) -> list[list[float]]:
    """Per problem, the runs' ``key`` (failures only for times to the first path and checks)."""
    keep = ("plan", "checks", "cpu_first")
    return [[r[key] for r in runs if r["solved"] or key in keep] or [math.nan] for runs in res[label]]


#: The ratios reported: (numerator, denominator, figure, what it says).
RATIOS = [("compiled, pre-check", "OMPL, pre-check", "cpu_first", "first-path CPU time of plan(), both with the "
          "pre-check"),
         ("compiled, no pre-check", "OMPL, no pre-check", "cpu_first", "first-path CPU time of plan(), neither"),
         ("compiled, pre-check", "OMPL simplified, pre-check", "cpu_total", "CPU time of plan() with smoothing "
          "over OMPL's with its simplifier"),
         ("compiled, pre-check", "python, pre-check", "cpu_first", "first-path CPU time, compiled over Python"),
         ("compiled, pre-check", "OMPL, pre-check", "plan", "first-path time, both with the pre-check"),
         ("compiled, no pre-check", "OMPL, no pre-check", "plan", "first-path time, neither with it"),
         ("compiled, pre-check", "OMPL, pre-check", "checks", "checks to the first path, both with the pre-check"),
         ("compiled, no pre-check", "OMPL, no pre-check", "checks", "checks to the first path, neither"),
         ("compiled, pre-check", "python, pre-check", "plan", "first-path time, compiled over Python"),
         ("compiled, pre-check", "OMPL simplified, pre-check", "length", "smoothed length over OMPL's simplified"),
         ("compiled, pre-check", "OMPL simplified, pre-check", "total", "time with smoothing over OMPL's with its "
          "simplifier")]  # fmt: skip


def report(res, problems, runs: int, which: str = "heldout") -> list[str]:
    """The results file's body."""
    ms = 1e3
    md = ["# The compiled planners against OMPL's RRTConnect, like for like", "",
          f"{len(problems)} {WHAT[which]} problems whose straight line is blocked, {runs} runs each "
          f"(seeds 0 - {runs - 1}), a budget of {BUDGET} checks, motions checked every 0.005 rad; brackets: 95 % "
          "intervals of a bootstrap over problems with the runs resampled inside each. Every configuration's paths "
          "re-checked every 0.002 rad by coal alone; a path failing there is checked again every 0.005 rad (the "
          "planners' resolution) by coal alone: one free at every such sample collides only between them (the "
          "resolution's limit, not a wrong verdict), the count in brackets.", "",
          "Wall-clock times are `plan_time` (first path) and `plan_time + smooth_time`; on a loaded machine the "
          "scheduler's waits dominate them, so CPU times are given too: the calling thread's CPU time of a whole "
          "`plan()` call (validation and the final re-check included) to the first path (no smoothing) and with "
          "smoothing.", "",
          "| configuration | solved | first path, wall [ms] median | p95 | with smoothing, wall [ms] median | p95 | "
          "first path, CPU [ms] median | p95 | with smoothing, CPU [ms] median | p95 | checks to the first path | "
          "length [rad] | paths failing coal's re-check (of them free at every 0.005 rad sample) |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for label, _, _ in CONFIGS:
        flat = [r for runs_ in res[label] for r in runs_]
        solved = sum(r["solved"] for r in flat)
        plan_t = np.array([r["plan"] for r in flat]) * ms
        tot = np.array([r["total"] for r in flat if r["solved"]]) * ms
        m, lo, hi = nested_bootstrap(figure(res, label, "plan"))
        mt, lot, hit = nested_bootstrap(figure(res, label, "total"))
        checks = np.median([r["checks"] for r in flat])
        length = np.nanmedian([r["length"] for r in flat])
        bad = sum(r.get("bad", False) for r in flat)
        between = sum(r.get("between", False) for r in flat)
        cf, clo, chi = nested_bootstrap(figure(res, label, "cpu_first"))
        ct, ctlo, cthi = nested_bootstrap(figure(res, label, "cpu_total"))
        cpu_f = np.array([r["cpu_first"] for r in flat]) * ms
        cpu_t = np.array([r["cpu_total"] for r in flat if r["solved"]]) * ms
        md.append(f"| {label} | {solved}/{len(flat)} | {m * ms:.3f} [{lo * ms:.3f}, {hi * ms:.3f}] | "
                  f"{np.percentile(plan_t, 95):.3f} | {mt * ms:.3f} [{lot * ms:.3f}, {hit * ms:.3f}] | "
                  f"{np.percentile(tot, 95):.3f} | {cf * ms:.3f} [{clo * ms:.3f}, {chi * ms:.3f}] | "
                  f"{np.percentile(cpu_f, 95):.3f} | {ct * ms:.3f} [{ctlo * ms:.3f}, {cthi * ms:.3f}] | "
                  f"{np.percentile(cpu_t, 95):.3f} | {checks:.0f} | {length:.3f} | {bad} ({between}) |")  # fmt: skip
    md += ["", "Ratios (median over median, the nested bootstrap's interval):", ""]
    for a, b, key, what in RATIOS:
        r, lo, hi = nested_ratio(figure(res, a, key), figure(res, b, key))
        md.append(f"- {what} (`{a}` / `{b}`): **{r:.3f}** [{lo:.3f}, {hi:.3f}]")
    best_own = min((lbl for lbl, p, _ in CONFIGS if p == "rrt_connect_compiled"),
                   key=lambda lbl: np.median(np.concatenate(figure(res, lbl, "plan"))))  # fmt: skip
    best_ompl = min((lbl for lbl, p, o in CONFIGS if p.startswith("ompl") and not o.get("simplify")),
                    key=lambda lbl: np.median(np.concatenate(figure(res, lbl, "plan"))))  # fmt: skip
    r, lo, hi = nested_ratio(figure(res, best_own, "plan"), figure(res, best_ompl, "plan"))
    md.append(f"- best of each sweep, first-path time (`{best_own}` / `{best_ompl}`): **{r:.3f}** [{lo:.3f}, {hi:.3f}]")
    md += ["", "Problems: " + ", ".join(f"`{p.name}`" for p in problems) + f" ({ABOUT[which]}).", "", DEVELOPED_ON]
    return md


if __name__ == "__main__":
    sys.exit(main())
