"""Fuzzing every public entry point for a long run: >= 10,000 hostile calls each, outcomes counted.

The cases are those of ``tests/fuzzing.py`` (the test suite runs a few dozen of them per entry
point through hypothesis): each call fuzzes one or two arguments of one entry point (NaN, inf,
huge and tiny numbers, wrong shapes, dtypes and types, empty inputs, out-of-range values,
malformed and truncated files) and keeps the others valid. Outcomes per entry point:

- ok: accepted (some hostile values are legal, e.g. -0.0 or a far but finite point);
- rejected: an RX200Error; for an argument check (InputError, URDFError, FrameNotFoundError) its
  message names the argument or the value, otherwise it is the outcome of a valid but hard request
  (an unreachable pose, no path within the time limit, a scene file the board does not take);
- unnamed: an argument check whose message names neither (a defect of the message);
- error: any other exception (a defect);
- state: after the call, a probe (valid calls on the shared robot, checker, scene, trajectory and
  limits) answers differently than before it (a defect);
- timeout: a call that took longer than ``--timeout`` seconds;
- crash: the worker process died (a segfault or an abort in a C++ library).

Each entry point runs in a worker process of its own (``--worker NAME``), so a crash ends only its
own run and is counted. Goal (issue 15): 0 errors, 0 crashes, 0 state changes over >= 10,000 calls
per entry point.

Run: ``python benchmarks/fuzz.py [--calls 10000] [--seed 0]`` (or ``rx200-opt bench fuzz``); writes
``benchmarks/results/fuzz.md``.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import platform
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))  # the shared cases

import fuzzing  # noqa: E402

from rx200_opt.bench.provenance import Provenance, capture, header  # noqa: E402

RESULTS = HERE / "results"
#: The code these figures depend on (``rx200-opt bench stale``): every public entry point is fuzzed.
MEASURES = ("benchmarks/fuzz.py", "tests/fuzzing.py", "rx200_opt")
KINDS = ("ok", "rejected", "unnamed", "error", "state", "timeout")
SHOWN = 5  # examples kept per defect kind and entry point


def worker(name: str, calls: int, seed: int, timeout: float) -> dict:
    """Run ``calls`` fuzzed calls of entry point ``name``; the counts, examples and time per call."""
    warnings.simplefilter("ignore")
    w = fuzzing.World.build()
    ep = next(e for e in fuzzing.entry_points(w) if e.name == name)
    rng = np.random.default_rng(seed)
    choose = fuzzing.rng_chooser(rng)
    counts: collections.Counter = collections.Counter()
    examples: dict[str, list[str]] = collections.defaultdict(list)

    def expired(*_):
        raise TimeoutError

    signal.signal(signal.SIGALRM, expired)
    before = w.probe()
    t0 = time.perf_counter()
    for _ in range(calls):
        signal.setitimer(signal.ITIMER_REAL, timeout)
        try:
            outcome = fuzzing.run_case(ep, w, choose, before)
        except TimeoutError:
            outcome = fuzzing.Outcome("timeout", "the call did not return in time")
            before = w.probe()
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        counts[outcome.kind] += 1
        if outcome.kind not in ("ok", "rejected") and len(examples[outcome.kind]) < SHOWN:
            examples[outcome.kind].append(outcome.detail)
        if outcome.kind == "state":
            before = w.probe()  # count each change once
    seconds = time.perf_counter() - t0
    w.files.close()
    return {"name": name, "counts": dict(counts), "examples": dict(examples), "seconds": seconds, "calls": calls}


def run_worker(name: str, calls: int, seed: int, timeout: float) -> dict:
    """One entry point's run in a fresh process; a process that dies is a crash."""
    cmd = [sys.executable, __file__, "--worker", name, "--calls", str(calls), "--seed", str(seed),
           "--timeout", str(timeout)]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        return {"name": name, "counts": {}, "examples": {"crash": [proc.stderr[-800:]]}, "seconds": 0.0,
                "calls": calls, "crash": proc.returncode}  # fmt: skip
    return json.loads(proc.stdout.strip().splitlines()[-1])


def write_table(runs: list[dict], args: argparse.Namespace, run: Provenance, wall: float) -> Path:
    """Write (or, with ``--append``, add to) ``fuzz.md``; its provenance block opens the file or the section."""
    only = f" --only {' '.join(args.only)}" if args.only else ""
    head = (
        ["", f"## A further run (`{only.strip()} --append`)", "", *([args.note, ""] if args.note else [])]
        if args.append
        else ["# Fuzzing every public entry point", ""]
    )
    lines = [
        *head,
        f"`python benchmarks/fuzz.py --calls {args.calls} --seed {args.seed}{only}` on {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}; {wall / 60:.1f} min in all (the load is in "
        "the provenance block; the machine is shared: the time per call is only a guide). "
        "Cases from `tests/fuzzing.py`: each call makes one or two arguments hostile and keeps the others valid; "
        "each entry point runs in a process of its own. Outcomes as in the module docstring of "
        "`benchmarks/fuzz.py`: *rejected* counts RX200Errors (argument checks naming the argument or value, "
        "or the outcome of a valid but hard request), *unnamed* argument checks that name neither, *error* any "
        "other exception, *state* a call after which the probes on the shared objects answered differently.",
        "",
        "| entry point | calls | ok | rejected | unnamed | error | state | timeout | crash | ms per call |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    total: collections.Counter = collections.Counter()
    for r in runs:
        c = collections.Counter(r["counts"])
        crash = 1 if "crash" in r else 0
        total.update(c)
        total["crash"] += crash
        total["calls"] += r["calls"]
        per = 1e3 * r["seconds"] / max(r["calls"], 1)
        lines.append(
            f"| {r['name']} | {r['calls']} | " + " | ".join(str(c[k]) for k in KINDS) + f" | {crash} | {per:.2f} |"
        )
    lines.append(
        f"| **all** | {total['calls']} | " + " | ".join(str(total[k]) for k in KINDS) + f" | {total['crash']} | |"
    )
    defects = total["error"] + total["state"] + total["crash"]
    lines += [
        "",
        f"Goal: 0 exceptions other than RX200Error, 0 crashes, 0 state changes over >= 10,000 calls per entry point: "
        f"{'met' if defects == 0 and min(r['calls'] for r in runs) >= 10_000 else 'NOT met'} "
        f"({total['error']} errors, {total['crash']} crashes, {total['state']} state changes, {total['unnamed']} "
        f"unnamed rejections, {total['timeout']} timeouts).",
    ]
    shown = [(r["name"], k, e) for r in runs for k, ex in r["examples"].items() for e in ex]
    if shown:
        lines += ["", "Examples of every outcome other than ok and rejected (up to 5 per kind and entry point):", ""]
        lines += [f"- {name}, {kind}: `{text[:400]}`".replace("\n", " ") for name, kind, text in shown]
    out = args.out / "fuzz.md"
    if args.append and out.exists():
        # The file's first block (the first run's) stays the one `bench stale` reads.
        out.write_text(out.read_text() + "\n".join(lines[:3]) + "\n" + header(run) + "\n".join(lines[3:]) + "\n")
    else:
        out.write_text(header(run) + "\n".join(lines) + "\n")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--calls", type=int, default=10_000, help="fuzzed calls per entry point (default 10000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds one call may take (default 60)")
    parser.add_argument("--only", nargs="*", default=None, help="entry points whose name contains one of these")
    parser.add_argument("--jobs", type=int, default=1, help="entry points run at once (default 1)")
    parser.add_argument("--append", action="store_true", help="add the table to the existing fuzz.md")
    parser.add_argument("--note", default="", help="a sentence saying why the further run was made (with --append)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        sys.stderr = open(os.devnull, "w")
        os.dup2(sys.stderr.fileno(), 2)
        print(json.dumps(worker(args.worker, args.calls, args.seed, args.timeout)))
        return
    w = fuzzing.World.build()
    names = [e.name for e in fuzzing.entry_points(w) if not args.only or any(o in e.name for o in args.only)]
    w.files.close()
    run = capture(MEASURES)
    t0 = time.perf_counter()
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        runs = []
        for i, r in enumerate(pool.map(lambda n: run_worker(n, args.calls, args.seed, args.timeout), names)):
            runs.append(r)
            c = r["counts"]
            print(f"{names[i]:55s} {json.dumps(c)}{' CRASH' if 'crash' in r else ''}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    out = write_table(runs, args, run, time.perf_counter() - t0)
    print(f"written {out}")


if __name__ == "__main__":
    main()
