"""The ``rx200-opt`` command line: the demo (the main job), tasks, reach, the viewer, benchmarks.

Each sub-command lives with the module that owns it; this file only parses and dispatches, so
``rx200-opt --help`` stays fast (the heavy imports happen inside the commands).
"""

from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

from rx200_opt.errors import RX200Error

BENCHMARKS = (
    "ik",
    "collision",
    "planners",
    "timing",
    "blend_search",
    "tasks",
    "sweep_scaling",
    "check_cost",
    "problem_sets",
    "fuzz",
    "dynamics",
    "viewer",
)


def _benchmarks_dir() -> Path:
    """The checkout's ``benchmarks/`` folder: below the working directory or beside the package."""
    for root in (Path.cwd(), Path(__file__).resolve().parent.parent):
        if (root / "benchmarks").is_dir():
            return root / "benchmarks"
    raise RX200Error(
        "the benchmarks are programs in the source checkout's benchmarks/ folder, which was not found "
        f"below {Path.cwd()} or beside the installed package; run from a checkout (pip install -e .)"
    )


def _run_benchmark(args: argparse.Namespace) -> int:
    if args.name == "sweep":
        return _run_sweep(args.rest)
    script = _benchmarks_dir() / f"{args.name}.py"
    sys.argv = [str(script), *args.rest]
    runpy.run_path(str(script), run_name="__main__")
    return 0


def sweep_parser() -> argparse.ArgumentParser:
    """The parser of ``rx200-opt bench sweep``."""
    p = argparse.ArgumentParser(
        prog="rx200-opt bench sweep",
        description="Run a parameter sweep of planners from a TOML file (see docs/planning.md): every planner "
        "x parameter values x problem x run, each with its own seed from the sweep's and a deterministic budget "
        "of collision checks (time_limit at the reference cost per check, or max_checks), so the results are the "
        "same on any executor; write OMPL's benchmark log and database, a markdown table and plots per parameter "
        "to --out.",
    )
    p.add_argument("sweep", type=Path, help="the sweep file (TOML)")
    p.add_argument("--executor", choices=("local", "dask"), default="local", help="where cells run (default: local)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (local pool or Dask LocalCluster)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="a running Dask scheduler, tcp://HOST:PORT (with --executor dask)")  # fmt: skip
    p.add_argument("--out", type=Path, default=None, help="output folder (default: sweep_NAME)")
    p.add_argument("--resume", action="store_true", help="skip the cells already in --out")
    return p


def _run_sweep(argv: list[str]) -> int:
    from rx200_opt.bench.run import main as sweep_main

    return sweep_main(sweep_parser().parse_args(argv))


def task_arguments(n: int, args: argparse.Namespace) -> dict:
    """The keyword arguments of ``run_task`` for task ``n`` from the task options (of ``task`` and ``view``)."""
    import math

    from rx200_opt.tasks.reach import tallest_tower

    if args.noise < 0 or not math.isfinite(args.noise):
        raise RX200Error(f"--noise must be a standard deviation >= 0 [m], got {args.noise}")
    yaw_sigma = args.yaw_noise if args.yaw_noise is not None else args.noise * math.radians(3.0) / 0.003
    blocks = args.blocks
    if blocks is None:
        if n == 5:
            from rx200_opt.tasks.reach import lift_strategy

            lift = lift_strategy()
            blocks = lift.blocks if lift is not None else tallest_tower().blocks
        else:
            blocks = 6
    if args.rate is not None and not (args.rate > 0 and math.isfinite(args.rate)):
        raise RX200Error(f"--rate must be a control rate > 0 [Hz], got {args.rate}")
    params = None
    if args.world == "mujoco" and (args.rate is not None or args.no_compensation):
        from rx200_opt.sim.parameters import DEFAULT_PARAMETERS

        params = DEFAULT_PARAMETERS
        if args.rate is not None:
            params = params.with_(control_rate=args.rate)
        if args.no_compensation:
            params = params.with_(compensation=False)
    return {"seed": args.seed, "blocks": blocks, "noise": (args.noise, yaw_sigma), "budget": args.budget,
            "world": args.world, "level": args.level, "params": params}  # fmt: skip


def _run_task(args: argparse.Namespace) -> int:
    import json
    import math

    from rx200_opt.tasks.missions import run_task

    result = run_task(args.n, **task_arguments(args.n, args))
    if args.json:
        print(json.dumps(result.to_dict()))
    else:
        status = "succeeded" if result.success else "FAILED"
        print(f"task {result.task} (seed {result.seed}, {result.n_blocks} blocks, level {result.level}, "
              f"{result.world} world): {status}")  # fmt: skip
        print(f"  blocks handled  {result.blocks_handled}")
        print(f"  motion time     {result.motion_time:.2f} s (budget {result.budget:.0f} s)")
        print(f"  planning time   {result.planning_time:.3f} s")
        if result.task in (2, 4, 5):
            goal = f" of {result.goal_height}" if result.task == 5 else ""
            print(f"  stack height    {result.height}{goal} blocks")
        if math.isfinite(result.placement_error_mean):
            print(f"  placement error {result.placement_error_mean * 1e3:.1f} mm mean, "
                  f"{result.placement_error_max * 1e3:.1f} mm max")  # fmt: skip
        if result.world == "mujoco":
            print(f"  physics         {result.sim_time:.1f} s simulated in {result.physics_wall_time:.1f} s, "
                  f"max tracking error {result.max_tracking_error:.3f} rad, "
                  f"sag compensation {'on' if result.compensation else 'off'}")  # fmt: skip
        if math.isfinite(result.max_torque_fraction):
            print(f"  peak torque     {result.max_torque_fraction * 100:.0f} % of a servo's limit")
        for what, names in (
            ("tipped", result.tipped),
            ("dropped", result.dropped),
            ("knocked over", result.knocked_over),
        ):
            if names:
                print(f"  {what:<15} {', '.join(names)}")
        for f in result.failures:
            print(f"  failure at {f.time:7.2f} s: {f.reason}")
    return 0 if result.success else 1


def _run_reach(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from rx200_opt.scene import LARGE_BLOCK
    from rx200_opt.tasks.reach import BLOCK_DENSITY, PAYLOAD, lift_capacity, lift_strategy, tallest_tower

    r = tallest_tower(size=LARGE_BLOCK if args.size is None else args.size)
    lift = lift_strategy(size=r.size)
    if args.json:
        out = {"blocks": r.blocks, "position": list(r.position), "height": r.height, "size": r.size,
               "manners": list(r.manners), "lift": None}  # fmt: skip
        if lift is not None:
            out["lift"] = {"blocks": lift.blocks, "height": lift.height, "high": lift.high, "small": lift.small,
                           "small_position": list(lift.small_position), "pitch": lift.pitch}  # fmt: skip
        print(json.dumps(out))
        return 0
    print(f"tallest tower of {r.size * 1e3:.0f} mm blocks: {r.blocks} blocks, {r.height:.3f} m high, "
          f"at ({r.position[0]:.3f}, {r.position[1]:.3f}) m")  # fmt: skip
    n_top = sum(m == "top-down" for m in r.manners)
    print(f"  levels 1-{n_top} placed top-down, {n_top + 1}-{r.blocks} from the side (pitch 0)" if n_top < r.blocks
          else "  every level placed top-down")  # fmt: skip
    print("  height by radius along the best heading: "
          + ", ".join(f"{rr:.2f} m: {n}" for rr, n in r.by_radius if n))  # fmt: skip
    if lift is not None:
        print(f"with the report's strategy (a small tower lifted onto the high one): {lift.blocks} blocks, "
              f"{lift.height:.3f} m: a high tower of {lift.high}, then a tower of {lift.small} built at "
              f"({lift.small_position[0]:.3f}, {lift.small_position[1]:.3f}) m, grasped by its bottom block at "
              f"{np.degrees(lift.pitch):.0f} deg pitch and set on it")  # fmt: skip
        mass = BLOCK_DENSITY * r.size**3
        print(f"  (a tower of {lift_capacity(r.size)}: the {PAYLOAD * 1e3:.0f} g working payload over "
              f"{mass * 1e3:.0f} g per block, at an assumed {BLOCK_DENSITY:.0f} kg/m^3)")  # fmt: skip
    else:
        print("the report's strategy (a small tower lifted onto the high one) gains nothing here")
    print("(the report stacked 15 large blocks in task 5)")
    return 0


def add_task_options(p: argparse.ArgumentParser) -> None:
    """The options of a task run, shared by ``task`` and ``view --task``: seed, blocks, noise, world, ..."""
    p.add_argument(
        "--seed", type=int, default=0, help="seed of the scene, the noise and the planners (default: %(default)s)"
    )
    p.add_argument("--blocks", type=int, default=None, metavar="K",
                   help="blocks in the random scene (default: 6; task 5: the height `reach` computes)")  # fmt: skip
    p.add_argument("--noise", type=float, default=0.0, metavar="SIGMA",
                   help="detector position noise, standard deviation [m] (e.g. 0.003); the yaw noise is "
                   "SIGMA scaled by 3 deg / 3 mm (default: %(default)s)")  # fmt: skip
    p.add_argument("--yaw-noise", type=float, default=None, metavar="RAD",
                   help="detector yaw noise, standard deviation [rad] (overrides the scaled default)")  # fmt: skip
    p.add_argument("--budget", type=float, default=None, help="time budget, motion + planning [s] (default: per task)")
    p.add_argument("--world", choices=("mujoco", "kinematic"), default="mujoco",
                   help="mujoco: servo-driven arm, force-limited gripper and free blocks in physics, the judge; "
                   "kinematic: the arm follows trajectories exactly, blocks move by rule "
                   "(default: %(default)s)")  # fmt: skip
    p.add_argument("--level", type=int, default=1,
                   help="scene difficulty: 1 upright, 75 mm apart; 2 down to 50 mm apart, any yaw, sizes mixed; "
                   "3 as 2 with some blocks stacked two high (default: %(default)s)")  # fmt: skip
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="control rate the trajectories are streamed at in MuJoCo [Hz] (default: 100)")  # fmt: skip
    p.add_argument("--no-compensation", action="store_true",
                   help="in MuJoCo, stream the wanted poses as they are, without compensating the servos' sag "
                   "(rx200_opt.dynamics.compensate), to compare")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    parser = argparse.ArgumentParser(
        prog="rx200-opt",
        description="Motion stack for the ReactorX-200: kinematics, collision checks, planning and "
        "time-optimal trajectories, on a simulated block world.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    demo = sub.add_parser(
        "demo",
        help="the main job: kinematics, the report's swap mission and task 1, with tables, CSV and plots",
        description="Run the demo on the packaged default scene and write trajectories (CSV) and plots "
        "(PNG) to an output folder.",
    )
    demo.add_argument("--out", type=Path, default=Path("rx200_out"), help="output folder (default: %(default)s)")
    demo.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    demo.set_defaults(func=lambda a: __import__("rx200_opt.demo", fromlist=["run"]).run(a))

    task = sub.add_parser(
        "task",
        help="run one of the report's tasks 1-5 on a random simulated scene",
        description="Run task N of the ROB 550 report in the simulated block world. 1: small blocks to the "
        "left, large to the right, in the negative half plane (Algorithm 3). 2: stack them all. 3: line them "
        "up in rainbow order, large and small apart (Algorithm 4). 4: stack them in rainbow order. 5: the "
        "tallest tower of large blocks the kinematics allow (see `rx200-opt reach`). Prints a summary, or "
        "one JSON object with --json. Exit code 0 when the task succeeded, 1 when not.",
    )
    task.add_argument("n", type=int, choices=range(1, 6), metavar="N", help="task number, 1 to 5")
    add_task_options(task)
    task.add_argument("--json", action="store_true", help="print one JSON object (success, blocks_handled, "
                      "motion_time, planning_time, failures, ...) instead of the summary")  # fmt: skip
    task.set_defaults(func=_run_task)

    reach = sub.add_parser(
        "reach",
        help="the tallest tower the RX-200's kinematics allow for a block size, and where",
        description="Search tower places on the board for the most blocks that can be set down one on "
        "another (each level reachable top-down or from the side, with the pose above it, without "
        "touching the tower), and print the height, the place and how each level is placed; then the "
        "height with the report's task 5 strategy (a small tower, as heavy as the payload allows, lifted "
        "by its bottom block onto the high one).",
    )
    reach.add_argument("--size", type=float, default=None, help="block side [m] (default: the large block, 0.038)")
    reach.add_argument("--json", action="store_true", help="print one JSON object")
    reach.set_defaults(func=_run_reach)

    view = sub.add_parser(
        "view",
        help="the 3-D viewer in the browser: a scene, a trajectory, a saved run, or a task run; or an offline page",
        description="Serve a 3-D view of the arm, the board and the blocks on http://HOST:PORT, with a timeline "
        "(play, pause, speed, slider; the motions and the events to jump to; a collision's pair highlighted). "
        "SCENE_OR_RUN is an armlab scene (.json), a trajectory (.csv, shown over --scene), or a run record (.npz, "
        "from --save); --task N runs a task first (with the options of `rx200-opt task`). With --export the "
        "replay is written as one self-contained HTML page (no server, no network) instead of served.",
    )
    view.add_argument("source", nargs="?", default=None, metavar="SCENE_OR_RUN",
                      help="scene .json, trajectory .csv or run record .npz (default: the swap scene)")  # fmt: skip
    view.add_argument("--task", type=int, choices=range(1, 6), default=None, metavar="N",
                      help="run task N (1-5) and show it, with the task options below")  # fmt: skip
    add_task_options(view)
    view.add_argument("--scene", type=Path, default=None, help="scene .json to show a trajectory .csv over")
    view.add_argument("--port", type=int, default=8080, help="port to serve on, 0 for any free one (default: 8080)")
    view.add_argument("--host", default="127.0.0.1", help="address to serve on (default: 127.0.0.1, this machine)")
    view.add_argument("--export", type=Path, default=None, metavar="FILE.html",
                      help="write an offline replay page and exit instead of serving")  # fmt: skip
    view.add_argument("--save", type=Path, default=None, metavar="FILE.npz", help="save the task run's record")
    view.add_argument("--margin", action="store_true", help="show the collision margin around the links")
    view.add_argument("--no-browser", action="store_true", help="do not open a web browser")
    view.set_defaults(func=lambda a: __import__("rx200_opt.viewer.command", fromlist=["run"]).run(a))

    bench = sub.add_parser(
        "bench",
        help="run a benchmark program of benchmarks/ (ik, collision, planners, timing, blend_search, tasks)",
        description="Run benchmarks/NAME.py from the source checkout; it prints its tables and writes them "
        "under benchmarks/results/. Options after NAME go to the program (try NAME --help).",
    )
    bench.add_argument("name", choices=(*BENCHMARKS, "sweep"), help="a benchmark program, or 'sweep SWEEP.toml'")
    bench.add_argument("rest", nargs=argparse.REMAINDER, help="options for the benchmark program")
    bench.set_defaults(func=_run_benchmark)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``rx200-opt`` script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except RX200Error as exc:
        print(f"rx200-opt {args.command}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
