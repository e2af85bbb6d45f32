"""Sweep scaling: sweeps on 1 and 2 workers, on the local and the Dask executor; identical results?

    rx200-opt bench sweep_scaling [--sweeps default.toml limits.toml] [--workers 1 2] [--repeat 3]

Runs each sweep once per (executor, workers), each into a fresh folder, ``--repeat`` times in turn,
and compares every record with the first run's (the local executor on one worker) on every field that
does not measure the machine's speed (success, lengths, waypoints, collision checks, nodes, what
stopped the planner, the deterministic flag).

- ``default.toml``: cells that end by their planner (the speed-ups are measured on it);
- ``limits.toml``: cells that spend their whole check budget, and cells the wall-clock cap cuts short.

A cell's budget of collision checks is deterministic, so every cell that ended by its planner or its
budget must agree exactly on every executor; a cell the cap cut (or of a planner that times its own
phases) is flagged ``deterministic: false`` by the sweep, and the tables count how many of those
still agree. Speed-ups are wall-clock ratios against **one worker of the local executor** in the same
repetition (worker start-up and the output files included; this process imports the plotting and
OMPL modules first, so that no run pays for them); the medians over the repetitions are the figures
to quote. Writes ``benchmarks/results/sweep_scaling.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import statistics
import sys
import tempfile
import time

from rx200_opt.bench import run_sweep
from rx200_opt.bench.cell_runner import DETERMINISTIC
from rx200_opt.bench.ompl_log import cpu_info
from rx200_opt.bench.problems import write_atomic
from rx200_opt.bench.provenance import capture, header, load_average

HERE = pathlib.Path(__file__).resolve().parent
#: The code these figures depend on (``rx200-opt bench stale``).
MEASURES = ("benchmarks/sweep_scaling.py", "benchmarks/sweeps", "rx200_opt/bench", "rx200_opt/planning",
            "rx200_opt/collision")  # fmt: skip
ENDINGS = (("planner", "ended by the planner"), ("checks", "spent the check budget"), ("time", "cut by the cap"))


def key(r: dict) -> str:
    """Every field that does not measure the machine's speed."""
    return json.dumps([r[k] for k in ("cell_id", "seed", "deterministic", *DETERMINISTIC)])


def warm() -> None:
    """Import the plots', the statistics' and OMPL's modules: no timed run pays for them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot
    import scipy.stats  # noqa: F401

    from rx200_opt.planning.ompl_planners import available_ompl_planners

    available_ompl_planners()


def run_matrix(sweep: pathlib.Path, args: argparse.Namespace, tmp: pathlib.Path) -> list[dict]:
    """Every (repetition, executor, workers) run of one sweep, the local executor on one worker first."""
    order = sorted(((ex, n) for ex in args.executors for n in args.workers),
                   key=lambda x: (x != ("local", min(args.workers)), x))  # fmt: skip
    runs = []
    for rep in range(args.repeat):
        for ex, n in order:
            before = load_average()
            t0 = time.perf_counter()
            folder = tmp / f"{sweep.stem}_{rep}_{ex}_{n}"
            res = run_sweep(sweep, ex, n, None, folder, progress=False)
            runs.append({"rep": rep, "executor": ex, "workers": n, "wall": time.perf_counter() - t0,
                         "cells": res["elapsed"], "records": res["records"], "before": before,
                         "after": load_average()})  # fmt: skip
            shutil.rmtree(folder, ignore_errors=True)
            print(f"{sweep.stem} run {rep + 1}: {ex} x{n}: {runs[-1]['wall']:.1f} s", file=sys.stderr)
    return runs


def run_table(runs: list[dict], base_workers: int) -> tuple[list[str], dict[str, list[tuple[float, float]]]]:
    """One row per run: wall and cells-only times, speed-ups against one local worker, identical records."""
    ref = runs[0]["records"]
    lines = [
        "| run | executor | workers | wall time [s] | speed-up vs 1 local worker | cells only [s] | speed-up | "
        "records identical to the first run | load before / after |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    speedups: dict[str, list[tuple[float, float]]] = {}
    for r in runs:
        base = next(
            x for x in runs if x["rep"] == r["rep"] and x["executor"] == "local" and x["workers"] == base_workers
        )
        same = sum(key(a) == key(b) for a, b in zip(ref, r["records"], strict=True))
        sp, sp_cells = base["wall"] / r["wall"], base["cells"] / r["cells"]
        speedups.setdefault(f"{r['executor']} x{r['workers']}", []).append((sp, sp_cells))
        lines.append(f"| {r['rep'] + 1} | {r['executor']} | {r['workers']} | {r['wall']:.1f} | {sp:.2f}x | "
                     f"{r['cells']:.1f} | {sp_cells:.2f}x | {same} / {len(ref)} | "
                     f"{r['before'][0]:.2f} / {r['after'][0]:.2f} |")  # fmt: skip
    return lines, speedups


def endings_table(runs: list[dict]) -> list[str]:
    """By how each cell ended in the first run: cells, identical in every run, non-deterministic flags."""
    ref = runs[0]["records"]
    lines = ["| cells that, in the first run, ... | cells | identical in every other run | flagged non-deterministic |",
             "|---|---|---|---|"]  # fmt: skip
    for stop, what in ENDINGS:
        idx = [i for i, r in enumerate(ref) if r["stopped_by"] == stop]
        same = sum(all(key(ref[i]) == key(r["records"][i]) for r in runs[1:]) for i in idx)
        flagged = sum(not ref[i]["deterministic"] for i in idx)
        lines.append(f"| {what} | {len(idx)} | {same} / {len(idx)} | {flagged} |")
    return lines


def speedup_table(speedups: dict[str, list[tuple[float, float]]], repeat: int) -> list[str]:
    lines = [f"Medians over the {repeat} repetitions (range in brackets), one local worker as the base:", "",
             "| executor, workers | speed-up (wall) | speed-up (cells only) |", "|---|---|---|"]  # fmt: skip
    for name, values in speedups.items():
        w, c = [v[0] for v in values], [v[1] for v in values]
        lines.append(f"| {name} | {statistics.median(w):.2f}x ({min(w):.2f}-{max(w):.2f}) | "
                     f"{statistics.median(c):.2f}x ({min(c):.2f}-{max(c):.2f}) |")  # fmt: skip
    return lines


def differing(runs: list[dict]) -> list[str]:
    ref = runs[0]["records"]
    return [f"- run {r['rep'] + 1} {r['executor']} x{r['workers']}: {a['config']} {a['problem']} run {a['run']} "
            f"(stopped by {a['stopped_by']} / {b['stopped_by']}"
            f"{'' if a['deterministic'] and b['deterministic'] else ', flagged non-deterministic'})"
            for r in runs[1:] for a, b in zip(ref, r["records"], strict=True) if key(a) != key(b)]  # fmt: skip


def sweep_section(sweep: pathlib.Path, runs: list[dict], args: argparse.Namespace) -> list[str]:
    ref = runs[0]["records"]
    rows, speedups = run_table(runs, min(args.workers))
    diff = differing(runs)
    budgets = ", ".join(str(b) for b in sorted({r["max_checks"] for r in ref}))
    caps = ", ".join(f"{c:g}" for c in sorted({r["wall_clock_cap"] for r in ref}))
    return [f"## `{sweep.name}`: {len(ref)} cells", "",
            f"Budgets of {budgets} collision checks per cell; wall-clock cap {caps} s.", "",
            *endings_table(runs), "", *rows, "",
            *speedup_table(speedups, args.repeat), "",
            *([f"Records that differ from the first run ({len(diff)}; the first 30):", "", *diff[:30]] if diff
              else ["No record differs from the first run's."])]  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="rx200-opt bench sweep_scaling", description=__doc__.split("\n\n")[0])
    parser.add_argument("--sweeps", type=pathlib.Path, nargs="+",
                        default=[HERE / "sweeps" / "default.toml", HERE / "sweeps" / "limits.toml"])  # fmt: skip
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--executors", nargs="+", default=["local", "dask"])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", type=pathlib.Path, default=HERE / "results" / "sweep_scaling.md")
    args = parser.parse_args(argv)
    if "local" not in args.executors:
        parser.error("the speed-ups are against the local executor: keep 'local' in --executors")
    run = capture(MEASURES)
    warm()
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="rx200_scaling_"))
    try:
        results = {s: run_matrix(s, args, tmp) for s in args.sweeps}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    lines = ["# Sweep scaling", "",
             f"Each sweep on {' and '.join(map(str, args.workers))} worker(s) of the {' and '.join(args.executors)} "
             f"executor(s), each run into a fresh folder, one after another, {args.repeat} repetitions, on "
             f"{cpu_info()} (the load averages over 1 minute before and after each run are in the tables). Wall "
             "time: the whole `run_sweep` (worker start-up, cells, the OMPL logs, database, tables and plots); "
             "cells only: from starting the executor to the last cell. Records: every field that does not measure "
             "speed. Every speed-up is against one worker of the local executor in the same repetition."]  # fmt: skip
    for sweep, runs in results.items():
        lines += ["", *sweep_section(sweep, runs, args)]
    text = header(run) + "\n".join(lines) + "\n"
    write_atomic(args.out, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
