"""Sweep scaling: the default sweep on 1 and 2 workers, on the local and the Dask executor; identical results?

    rx200-opt bench sweep_scaling [--sweep benchmarks/sweeps/default.toml] [--workers 1 2]

Runs the sweep once per (executor, workers), each into a fresh folder, and compares every record on
the fields that do not measure the machine's speed (success, lengths, waypoints, collision checks,
nodes): cells that end before their time limit must agree exactly. Speed-ups are wall-clock ratios
against one worker of the same executor (worker start-up included). Writes
benchmarks/results/sweep_scaling.md with the machine's load before and after each run.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import sys
import tempfile
import time

from rx200_opt.bench import run_sweep
from rx200_opt.bench.ompl_log import cpu_info
from rx200_opt.bench.problems import write_atomic
from rx200_opt.bench.runner import DETERMINISTIC

HERE = pathlib.Path(__file__).resolve().parent


def key(r: dict) -> str:
    """Every field that does not measure the machine's speed."""
    return json.dumps([r[k] for k in ("cell_id", "seed", *DETERMINISTIC)])


def outcome(r: dict) -> str:
    """The outcome: the path's figures when solved, only the failure otherwise (a timed-out planner's
    node and check counts depend on how far it got in the time, not only on its seed)."""
    fields = DETERMINISTIC if r["solved"] else ("solved",)
    return json.dumps([r["cell_id"], r["seed"], *(r[k] for k in fields)])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="rx200-opt bench sweep_scaling", description=__doc__.split("\n\n")[0])
    parser.add_argument("--sweep", type=pathlib.Path, default=HERE / "sweeps" / "default.toml")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--executors", nargs="+", default=["local", "dask"])
    parser.add_argument("--out", type=pathlib.Path, default=HERE / "results" / "sweep_scaling.md")
    args = parser.parse_args(argv)
    runs = []
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="rx200_scaling_"))
    try:
        for ex in args.executors:
            for n in args.workers:
                before = os.getloadavg()
                t0 = time.perf_counter()
                res = run_sweep(args.sweep, ex, n, None, tmp / f"{ex}_{n}", progress=False)
                wall = time.perf_counter() - t0
                after = os.getloadavg()
                runs.append({"executor": ex, "workers": n, "wall": wall, "cells": res["elapsed"],
                             "records": res["records"], "before": before, "after": after})  # fmt: skip
                print(f"{ex} x{n}: {wall:.1f} s, load {before[0]:.2f} -> {after[0]:.2f}", file=sys.stderr)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    ref = runs[0]["records"]
    limit = ref[0]["time_limit"] if ref else 0.0
    lines = [
        "# Sweep scaling",
        "",
        f"`rx200-opt bench sweep_scaling --sweep {args.sweep.name}`: {len(ref)} cells, each (executor, workers) "
        f"run into a fresh folder, one after another, on {cpu_info()} with {os.cpu_count()} cores shared with "
        "other jobs (load averages over 1 minute before and after each run below).",
        "",
        "| executor | workers | wall time [s] | speed-up vs 1 worker | cells only [s] | speed-up | "
        "records identical to the first run | outcomes identical | load before / after |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        base = next(x for x in runs if x["executor"] == r["executor"] and x["workers"] == min(args.workers))
        same = sum(key(a) == key(b) for a, b in zip(ref, r["records"], strict=True))
        same_out = sum(outcome(a) == outcome(b) for a, b in zip(ref, r["records"], strict=True))
        lines.append(
            f"| {r['executor']} | {r['workers']} | {r['wall']:.1f} | {base['wall'] / r['wall']:.2f}x | "
            f"{r['cells']:.1f} | {base['cells'] / r['cells']:.2f}x | {same} / {len(ref)} | {same_out} / {len(ref)} | "
            f"{r['before'][0]:.2f} / {r['after'][0]:.2f} |"
        )
    timeouts = sum(not r["solved"] for r in ref)
    lines += [
        "",
        "Wall time: the whole `run_sweep` (worker start-up, cells, the OMPL logs, database, tables and "
        "plots); cells only: from starting the executor to the last cell (worker start-up included, "
        "the output files not).",
        "",
        f"Records: every field that does not measure speed (success, lengths, waypoints, checks, nodes). "
        f"Outcomes: the path's figures when solved, the failure alone when not ({timeouts} cells of the first "
        "run hit the time limit; a timed-out planner's counts depend on how far it got in the time).",
    ]
    differing = []
    for r in runs[1:]:
        for a, b in zip(ref, r["records"], strict=True):
            if outcome(a) != outcome(b):
                near = max(a["plan_time"], b["plan_time"]) > 0.5 * limit
                differing.append(f"{r['executor']} x{r['workers']}: {a['config']} {a['problem']} run {a['run']}"
                                 f"{' (near the time limit)' if near else ''}")  # fmt: skip
    if differing:
        lines += ["", "Outcomes that differ from the first run:", "", *[f"- {d}" for d in differing[:30]]]
    text = "\n".join(lines) + "\n"
    write_atomic(args.out, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
