"""Run one of the report's tasks, record it, and watch it in the browser, or write an offline page.

    python examples/watch_a_task.py 1 --world kinematic --blocks 3     # serves http://127.0.0.1:8080
    python examples/watch_a_task.py 2 --export task2.html              # one self-contained page instead

When the run had a failure, the viewer opens at its time (a collision's pair is highlighted).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rx200_opt import RX200Error, run_task
from rx200_opt.viewer import Replay, Viewer, export_html


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("task", type=int, help="task number, 1 to 5")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--blocks", type=int, default=3)
    ap.add_argument("--world", choices=("mujoco", "kinematic"), default="mujoco")
    ap.add_argument("--export", type=Path, default=None, help="write this .html page instead of serving")
    ap.add_argument("--port", type=int, default=8080)
    args = ap.parse_args(argv)
    try:
        result = run_task(args.task, seed=args.seed, blocks=args.blocks, world=args.world, record=True)
        print(f"task {args.task}: {'succeeded' if result.success else 'FAILED'}, {len(result.motions)} motions, "
              f"{result.motion_time:.1f} s of motion")  # fmt: skip
        if args.export is not None:
            print(f"wrote {export_html(Replay.from_record(result.record), args.export)}")
        else:
            with Viewer(port=args.port) as viewer:
                viewer.add_run(result)
                trouble = [e for e in result.record.events if e.kind in ("collision", "failure")]
                if trouble:
                    viewer.set_time(trouble[0].time)
                print(f"open {viewer.url}; the page's 'Close viewer' button or Ctrl-C ends it")
                viewer.open()
                viewer.wait()
    except RX200Error as exc:
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    return 0 if result.success else 1


if __name__ == "__main__":
    sys.exit(main())
