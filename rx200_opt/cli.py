"""The ``rx200-opt`` command line: the demo (the main job), tasks, reach, benchmarks.

Each sub-command lives with the module that owns it; this file only parses and dispatches, so
``rx200-opt --help`` stays fast (the heavy imports happen inside the commands).
"""

from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

from rx200_opt.errors import RX200Error

BENCHMARKS = ("ik", "collision", "planners", "timing", "tasks")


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
    script = _benchmarks_dir() / f"{args.name}.py"
    sys.argv = [str(script), *args.rest]
    runpy.run_path(str(script), run_name="__main__")
    return 0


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

    bench = sub.add_parser(
        "bench",
        help="run a benchmark program of benchmarks/ (ik, collision, planners, timing, tasks)",
        description="Run benchmarks/NAME.py from the source checkout; it prints its tables and writes them "
        "under benchmarks/results/. Options after NAME go to the program (try NAME --help).",
    )
    bench.add_argument("name", choices=BENCHMARKS)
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
