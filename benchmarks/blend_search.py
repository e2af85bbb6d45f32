"""How much faster could a blended trajectory through the same waypoints be? A slow search, for reference.

``time_path(method="blended")`` picks pass-through velocities from a ladder, refines them joint by
joint and reduces the blends that collide, in about a millisecond. This program asks, for the timing
benchmark's paths that end farthest from TOPP-RA (``benchmarks/timing.py``), how far that is from
the fastest collision-free blend a slow search finds: Nelder-Mead (scipy) over every interior
pass-through velocity (5 per waypoint), from several starts (time_path's own velocities, the
limits-only blend's scaled by 0.3 and 0.6, and each waypoint's limits-only velocity scaled by 0.2,
0.4 and 0.6 with the others as time_path chose them). The objective is the chain's duration plus a
penalty per segment that breaks a limit or collides; every segment is checked by the validator's own
checks (limits exactly, collisions at 0.005 rad with the checker's margin), so the best result is a
valid trajectory. TOPP-RA does not pass through the waypoints (whether it collides on a path, the
table says); the search shows how near its duration any blend through them comes.

Run: ``python benchmarks/blend_search.py`` (about a minute per path); writes
``benchmarks/results/blend_search.md``.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, str(Path(__file__).resolve().parent))  # planning_scenes and the timing benchmark

import planning_scenes
import timing_paths
import timing_references

from rx200_opt import CollisionChecker, Limits, Robot, Scene, plan, time_path
from rx200_opt.bench.provenance import capture, header
from rx200_opt.errors import PlanningError
from rx200_opt.timing.ruckig_segments import SegmentSolver, rest_segment
from rx200_opt.timing.validation import check_pieces

RESULTS = Path(__file__).resolve().parent / "results" / "blend_search.md"


class ChainSearch:
    """Duration and validity of the blended chain through W for given interior pass-through velocities."""

    def __init__(self, W: np.ndarray, limits: Limits, checker: CollisionChecker) -> None:
        self.W, self.checker = W, checker
        robot = checker.robot
        self.lower, self.upper = robot.lower, robot.upper
        self.limits = limits.with_bounds(self.lower, self.upper)
        self.solver = SegmentSolver(limits)
        self.cap = limits.velocity * (1.0 - 1e-6)
        self.memo: dict[tuple, tuple[float, bool]] = {}

    def segment(self, i: int, v0: np.ndarray, v1: np.ndarray) -> tuple[float, bool]:
        key = (i, v0.tobytes(), v1.tobytes())
        if key not in self.memo:
            W, s = self.W, self.solver
            if not v0.any() and not v1.any():
                pieces = rest_segment(s, W[i], W[i + 1])
            else:
                found = s.segment(W[i], v0, W[i + 1], v1)
                if found is None:
                    self.memo[key] = (np.inf, False)
                    return self.memo[key]
                pieces = found
            viol, _, _ = check_pieces(*pieces, self.limits, self.lower, self.upper, self.checker, details=False)
            self.memo[key] = (float(pieces[0][-1]), not viol)
        return self.memo[key]

    def velocities(self, x: np.ndarray) -> np.ndarray:
        K, n = self.W.shape
        V = np.zeros((K, n))
        V[1:-1] = np.clip(x.reshape(K - 2, n), -self.cap, self.cap)
        return V

    def total(self, x: np.ndarray) -> tuple[float, int]:
        V = self.velocities(x)
        t, bad = 0.0, 0
        for i in range(len(self.W) - 1):
            d, ok = self.segment(i, V[i], V[i + 1])
            t += d if np.isfinite(d) else 10.0
            bad += not ok
        return t, bad


def search(W: np.ndarray, limits: Limits, checker: CollisionChecker, evaluations: int) -> tuple[float, int, int]:
    """The fastest valid blend found: (duration [s], starts, segments timed and checked)."""
    chain = ChainSearch(W, limits, checker)
    own = time_path(W, limits, "blended", checker)
    free = time_path(W, limits, "blended", robot=checker.robot)
    starts = [own.waypoint_velocities, free.waypoint_velocities * 0.3, free.waypoint_velocities * 0.6]
    for s in (0.2, 0.4, 0.6):
        for k in range(1, len(W) - 1):
            V = own.waypoint_velocities.copy()
            V[k] = free.waypoint_velocities[k] * s
            starts.append(V)

    def objective(x: np.ndarray) -> float:
        t, bad = chain.total(x)
        return t + 10.0 * bad

    best = own.duration
    for V in starts:
        r = minimize(objective, V[1:-1].ravel(), method="Nelder-Mead",
                     options={"maxfev": evaluations, "xatol": 1e-4, "fatol": 1e-5})  # fmt: skip
        t, bad = chain.total(r.x)
        if bad == 0:
            best = min(best, t)
    return best, len(starts), len(chain.memo)


#: The code these figures depend on (``rx200-opt bench stale``).
MEASURES = (
    "benchmarks/blend_search.py",
    "benchmarks/timing_paths.py",
    "benchmarks/timing_references.py",
    "rx200_opt/timing",
    "rx200_opt/planning",
    "rx200_opt/collision",
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--paths", type=int, default=3, help="how many of the paths farthest from TOPP-RA")
    ap.add_argument("--evaluations", type=int, default=1500, help="Nelder-Mead evaluations per start")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)

    run = capture(MEASURES)
    robot = Robot()
    limits = Limits.default(robot)
    rows = []
    for f in sorted(planning_scenes.SCENES_DIR.glob("*.json")):
        scene = Scene.load(f)
        checker = CollisionChecker(robot, scene)
        for k, prob in enumerate(planning_scenes.problems(f.stem, scene, robot, checker, n=4)):
            try:  # the timing benchmark's corpus: the same problems, seeds and planner options
                path = plan(checker, prob.start, prob.goals, seed=args.seed + k, **timing_paths.PLAN_OPTIONS)
            except PlanningError:
                continue
            W = np.asarray(path.waypoints)
            pw, info = timing_references.corridor_toppra(W, limits, checker)
            if pw is None:
                continue
            topp = SimpleNamespace(duration=pw.duration, collides=info.get("collides", False))
            blended = time_path(W, limits, "blended", checker).duration
            rows.append((blended / topp.duration, prob.name, W, checker, topp, blended))
    rows.sort(key=lambda r: -r[0])
    lines = [
        "# Blend search: the fastest collision-free blend through the same waypoints (slow, for reference)",
        "",
        f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}. "
        f"Produced by `python benchmarks/blend_search.py`: the {args.paths} timing-benchmark paths farthest from "
        f"TOPP-RA, Nelder-Mead over every interior pass-through velocity ({args.evaluations} evaluations per start).",
        "",
        "| path | K | TOPP-RA [s] | TOPP-RA collides | time_path blended [s] | / TOPP-RA | best found [s] "
        "| / TOPP-RA | starts | segments checked | search [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for ratio, name, W, checker, topp, blended in rows[: args.paths]:
        t0 = time.perf_counter()
        best, n_starts, n_segments = search(W, limits, checker, args.evaluations)
        dt = time.perf_counter() - t0
        lines.append(
            f"| {name} | {len(W)} | {topp.duration:.3f} | {'yes' if topp.collides else 'no'} | {blended:.3f} "
            f"| {ratio:.3f} | {best:.3f} | {best / topp.duration:.3f} | {n_starts} | {n_segments} | {dt:.0f} |"
        )
        print(lines[-1], flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(header(run) + "\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
