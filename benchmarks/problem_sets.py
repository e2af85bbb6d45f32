"""Write the shipped problem sets of the planner benchmark and the sweeps (rx200_opt/bench/sets/).

    python benchmarks/problem_sets.py [--every 3]

- tuned split: today's nine benchmark scenes (benchmarks/scenes/*.json), 4 problems each (those the
  project's planners were developed and tuned on);
- held-out split: seeded clutter at levels 1-4 (seed 100, 4 problems each), and the motions tasks
  1-5 request in a run of seed 100 in the kinematic world (every ``--every``-th one).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import planning_scenes as ps

from rx200_opt import Scene
from rx200_opt.bench.problems import scene_problem_set, sets_dir, write_atomic
from rx200_opt.bench.scenes import clutter
from rx200_opt.bench.task_motions import record_task


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--every", type=int, default=3, help="keep every k-th task query (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=100, help="seed of the held-out clutter and task runs")
    args = parser.parse_args(argv)
    out = sets_dir()
    for path in sorted(ps.SCENES_DIR.glob("*.json")):
        data = scene_problem_set(path.stem, Scene.load(path), "tuned")
        write_atomic(out / f"{path.stem}.json", json.dumps(data, indent=1) + "\n")
        print("wrote", path.stem, len(data["problems"]), "problems")
    for level in (1, 2, 3, 4):
        name = f"clutter_{level}_{args.seed}"
        data = scene_problem_set(name, clutter(level, args.seed), "held_out")
        write_atomic(out / f"{name}.json", json.dumps(data, indent=1) + "\n")
        print("wrote", name, len(data["problems"]), "problems")
    for task in (1, 2, 3, 4, 5):
        data = record_task(task, args.seed, every=args.every)
        write_atomic(out / f"task_{task}.json", json.dumps(data, indent=1) + "\n")
        print("wrote", data["name"], len(data["scenes"]), "of", data["queries"], "queries; task succeeded:",
              data["success"])  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
