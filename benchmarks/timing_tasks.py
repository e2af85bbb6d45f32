"""Tasks 1-5 with the tasks' timing method before (blended) and after (optimal): motion time, same seeds.

Each task runs twice per seed in the kinematic world: once with the task runner's ``Mover`` timing
its planned moves ``"blended"`` (before) and once ``"optimal"`` (after, the default), everything else
the same. It also counts the planned moves by how many waypoints ``plan()`` returned: the optimiser
only reshapes paths of more than one straight segment.

Run: ``python benchmarks/timing_tasks.py [--seeds 3]``; prints a Markdown table (its figures are in
``benchmarks/results/tasks.md``).
"""

from __future__ import annotations

import argparse
import collections
import os

from rx200_opt.tasks import missions, motion


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--world", default="kinematic")
    args = ap.parse_args(argv)
    original_mover, original_time_path = missions.Mover, motion.time_path
    kinds: collections.Counter = collections.Counter()

    def counting_time_path(W, limits=None, method="blended", checker=None, **kw):
        tr = original_time_path(W, limits, method, checker, **kw)
        if method == "optimal":
            K = len(getattr(W, "waypoints", W))
            kinds["one straight segment" if K == 2 else f"{K} waypoints, returned {tr.method}"] += 1
        else:
            kinds[f"{method} (lines, joint moves)"] += 1
        return tr

    motion.time_path = counting_time_path
    load0 = os.getloadavg()
    rows = []
    try:
        for task in (1, 2, 3, 4, 5):
            for seed in range(args.seeds):
                out = {}
                for method in ("blended", "optimal"):
                    missions.Mover = lambda *a, m=method, **k: original_mover(*a, method=m, **k)
                    r = missions.run_task(task, seed=seed, world=args.world)
                    out[method] = (r.success, r.motion_time, r.planning_time)
                rows.append((task, out))
                print(task, seed, out, flush=True)
    finally:
        missions.Mover, motion.time_path = original_mover, original_time_path
    print(f"\nload average {load0[0]:.2f} at the start, {os.getloadavg()[0]:.2f} at the end; world {args.world}\n")
    print("| task | runs | success before | after | motion time before [s] | after [s] | after/before "
          "| planning time before [s] | after [s] |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for task in (1, 2, 3, 4, 5):
        rs = [o for t, o in rows if t == task]
        b, a = (sum(o[m][1] for o in rs) for m in ("blended", "optimal"))
        pb, pa = (sum(o[m][2] for o in rs) for m in ("blended", "optimal"))
        sb, sa = (sum(o[m][0] for o in rs) for m in ("blended", "optimal"))
        print(f"| {task} | {len(rs)} | {sb}/{len(rs)} | {sa}/{len(rs)} | {b:.1f} | {a:.1f} | {a / b:.3f} "
              f"| {pb:.2f} | {pa:.2f} |")  # fmt: skip
    print("\nmoves timed, by kind (both runs):", dict(kinds))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
