"""Trajectory timing side by side: blended, TOPP-RA in the checked corridor and on the optimiser's path, the optimiser.

Each path (:mod:`timing_paths`: ``--set tuned``, the paths the optimiser was tuned on, or ``--set
heldout``, scenes no variant was measured on) is timed four ways in one run, with the same limits
and checker:

- (a) blended: ``time_path(method="blended")``, ruckig through the waypoints;
- (b) TOPP-RA in the checked corridor and (c) TOPP-RA on the optimiser's own path
  (:mod:`timing_references`; no jerk limit);
- (d) the optimiser: ``time_path(method="optimal")`` (the blended trajectory where the optimiser
  fails or is slower, and on single straight segments, where rest to rest is already time-optimal).

**Shaped motions apart.** A path of one straight segment is not optimised: (d) returns the blend.
Every figure of the optimiser (its ratios and its compute time) is given over the shaped motions
(more than one segment), the single segments apart.

**Compute time.** ``--rounds`` rounds, each timing every path once, round robin: *warm*, with the
path's own checker (built before, used by the earlier rounds), and *cold*, with a new checker of the
path's world built inside the timed call, as a task does when the scene changed. Each round's median
and 95th percentile over the shaped motions are listed, so the spread across rounds shows (no round
is picked); the headline is the median over paths of each path's median over rounds.

**The independent check** (:mod:`timing_check`): the URDF parsed by yourdfpy for the kinematics,
coal on shapes built from the URDF, finite differences for velocity, acceleration and jerk, and
``pinocchio.rnea`` for the torques; it shares no code with ``rx200_opt.timing`` or
``rx200_opt.collision``. (a) and (d) are checked against every limit, (b) and (c) (no jerk limit)
against the others.

Run: ``python benchmarks/timing.py`` (``rx200-opt bench timing``) writes ``benchmarks/results/timing.md``
and the swap-mission plots; ``--set heldout`` writes ``benchmarks/results/timing_heldout.md``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the helper modules beside this file

import timing_check
import timing_paths
import timing_references as refs

from rx200_opt import CollisionChecker, Limits, Robot, Scene, time_path, validate
from rx200_opt.bench.provenance import capture, header
from rx200_opt.errors import RX200Error
from rx200_opt.plot import plot_joints, plot_tool_path
from rx200_opt.timing import ACCELERATION_TIME, JERK_TIME

RESULTS = Path(__file__).resolve().parent / "results"
#: The code these figures depend on (``rx200-opt bench stale``).
MEASURES = (
    "benchmarks/timing.py", "benchmarks/timing_check.py", "benchmarks/timing_paths.py",
    "benchmarks/timing_references.py", "benchmarks/planning_scenes.py", "benchmarks/scenes",
    "rx200_opt/timing", "rx200_opt/collision",
    "rx200_opt/rnea.py", "rx200_opt/dynamics.py", "rx200_opt/planning", "rx200_opt/robot.py",
    "rx200_opt/bench/scenes.py", "rx200_opt/bench/sets", "rx200_opt/tasks", "rx200_opt/urdf",
)  # fmt: skip
METHODS = ("blended", "corridor", "own_path", "optimal")
LABELS = {"blended": "(a) blended", "corridor": "(b) TOPP-RA, corridor", "own_path": "(c) TOPP-RA, optimiser's path",
          "optimal": "(d) optimiser"}  # fmt: skip


@dataclass
class PathResult:
    """One path's trajectories, durations [s], verdicts of the independent check, compute times [s]."""

    motion: timing_paths.Motion
    world: timing_check.Check
    durations: dict[str, float] = field(default_factory=dict)
    verdicts: dict[str, timing_check.Verdict] = field(default_factory=dict)
    trajectories: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    times: dict[str, list[float]] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        return self.motion.label

    @property
    def shaped(self) -> bool:
        """More than one straight segment (a single one is not optimised)."""
        W = self.motion.W
        keep = np.concatenate(([True], np.abs(np.diff(W, axis=0)).max(axis=1) > 0))
        return int(keep.sum()) > 2

    def median_ms(self, key: str) -> float:
        v = self.times.get(key)
        return 1e3 * float(np.median(v)) if v else math.nan


class Checks:
    """The independent checks, one chain and torque model per finger opening."""

    def __init__(self) -> None:
        self._chains: dict[float, tuple[timing_check.Chain, timing_check.Torques]] = {}

    def of(self, checker: CollisionChecker) -> tuple[timing_check.Check, timing_check.Torques]:
        robot = checker.robot
        if robot.opening not in self._chains:
            chain = timing_check.Chain(robot.urdf_path, robot.opening)
            gap = chain.verify(np.random.default_rng(0))
            if gap > 1e-9:
                raise RuntimeError(f"the check's kinematics differ from yourdfpy's by {gap} m")
            self._chains[robot.opening] = (chain, timing_check.Torques(robot.urdf_path, robot.opening, chain.arm))
        chain, torques = self._chains[robot.opening]
        scene, out = checker.scene, set(checker.excluded)
        blocks = [(b.name, np.asarray(b.position), b.yaw, b.size) for b in scene.blocks.values() if b.name not in out]
        carried = None
        if scene.carried is not None and scene.carried.name not in out:
            carried = (scene.carried.size, scene.T_grasp_carried)
        return timing_check.Check(chain, blocks, carried, checker.margin), torques


def run_path(m: timing_paths.Motion, limits: Limits, checks: Checks) -> PathResult:
    """Time one path four ways and re-check every result independently."""
    world, torques = checks.of(m.checker)
    r = PathResult(m, world)

    def verdict(key: str, positions, T: float, jerk: bool) -> None:
        r.verdicts[key] = timing_check.check(positions, T, limits, world, torques, jerk)

    for meth in ("blended", "optimal"):
        try:
            traj = time_path(m.W, limits, meth, m.checker)
        except RX200Error as exc:
            r.failures.append(f"{meth}: {type(exc).__name__}: {exc}")
            continue
        r.trajectories[meth], r.durations[meth] = traj, traj.duration
        verdict(meth, lambda t, tr=traj: tr.sample(t)[0], traj.duration, True)
    opt = r.trajectories.get("optimal")
    if opt is not None:
        r.stats = {k: v for k, v in opt.stats.items() if k not in ("path_waypoints", "trace", "optimised")}
        shape = opt if opt.method == "optimal" else opt.stats.get("optimised")
        tr = refs.own_path_toppra(shape, limits) if shape is not None else None
        if tr is not None:
            r.durations["own_path"], r.stats["optimiser_duration"] = float(tr.duration), shape.duration
            verdict("own_path", tr, float(tr.duration), False)
    pw, info = refs.corridor_toppra(m.W, limits, m.checker)
    r.stats["corridor"] = info
    if pw is not None:
        r.durations["corridor"] = pw.duration
        verdict("corridor", pw.positions, pw.duration, False)
    d = r.durations
    print(f"  {r.label}: K={len(m.W)} " + " ".join(f"{k}={d[k]:.3f}s" for k in METHODS if k in d), flush=True)
    return r


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def measure(results: list[PathResult], limits: Limits, rounds: int) -> None:
    """Compute times, ``rounds`` rounds round robin over the paths: warm, cold, blended, TOPP-RA (c)."""
    for k in range(rounds):
        for r in results:
            m = r.motion
            if "optimal" not in r.trajectories:
                continue

            def cold(m=m) -> None:
                checker = CollisionChecker(m.checker.robot, m.checker.scene.copy(), margin=m.checker.margin)
                checker.set_excluded(m.checker.excluded)
                time_path(m.W, limits, "optimal", checker)

            def build(m=m) -> None:
                CollisionChecker(m.checker.robot, m.checker.scene.copy(), margin=m.checker.margin)

            r.times.setdefault("warm", []).append(_timed(lambda m=m: time_path(m.W, limits, "optimal", m.checker)))
            r.times.setdefault("cold", []).append(_timed(cold))
            r.times.setdefault("checker", []).append(_timed(build))
            r.times.setdefault("blended", []).append(_timed(lambda m=m: time_path(m.W, limits, "blended", m.checker)))
            shape = r.trajectories["optimal"]
            shape = shape if shape.method == "optimal" else shape.stats.get("optimised")
            if shape is not None:
                r.times.setdefault("toppra", []).append(_timed(lambda s=shape: refs.own_path_toppra(s, limits)))
        print(f"  round {k + 1} of {rounds}", flush=True)


def _f(x, nd: int = 3) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def _ratio(a: float, b: float) -> float:
    return a / b if b else math.nan


def _cell(r: PathResult, key: str) -> str:
    v = r.verdicts.get(key)
    if key not in r.durations or v is None:
        return "-"
    flags = v.flags()
    return _f(r.durations[key]) + (f" ({', '.join(flags)})" if flags else "")


def path_table(rs: list[PathResult]) -> list[str]:
    """Every path: its segments, the four durations with the check's flags, the ratios."""
    heads = " | ".join(f"{LABELS[k]} [s]" for k in METHODS)
    lines = [f"| path | K | {heads} | (d)/(a) | optimiser/(c) | shaped |", "|---|---|" + "---|" * (len(METHODS) + 3)]
    for r in rs:
        d = r.durations
        da = _ratio(d.get("optimal", math.nan), d.get("blended", math.nan))
        dc = _ratio(r.stats.get("optimiser_duration", math.nan), d.get("own_path", math.nan))
        cells = " | ".join(_cell(r, k) for k in METHODS)
        lines.append(
            f"| {r.label} | {len(r.motion.W)} | {cells} | {_f(da)} | {_f(dc)} | {'yes' if r.shaped else 'no'} |"
        )
    return lines


def _sum(rs: list[PathResult], key: str) -> float:
    return float(sum(r.durations.get(key, math.nan) for r in rs))


def totals_table(groups: dict[str, list[PathResult]]) -> list[str]:
    """Per group: totals of each method, (d)/(a), optimiser/(c) over the shaped paths, no-slower count."""
    lines = ["| paths | n | shaped | " + " | ".join(f"{LABELS[k]} [s]" for k in METHODS)
             + " | (d)/(a) | optimiser/(c), shaped | (d) no slower than (a) |",
             "|---|---|---|" + "---|" * (len(METHODS) + 3)]  # fmt: skip
    for name, rs in groups.items():
        own = [r for r in rs if "own_path" in r.durations]
        oc = _ratio(sum(r.stats["optimiser_duration"] for r in own), _sum(own, "own_path"))
        nos = sum(r.durations.get("optimal", math.inf) <= r.durations.get("blended", 0) + 1e-9 for r in rs)
        cells = " | ".join(_f(_sum(own if k == "own_path" else rs, k)) for k in METHODS)
        da = _f(_ratio(_sum(rs, "optimal"), _sum(rs, "blended")))
        lines.append(
            f"| {name} | {len(rs)} | {sum(r.shaped for r in rs)} | {cells} | {da} | {_f(oc)} | {nos}/{len(rs)} |"
        )
    return lines


def _round_stats(rs: list[PathResult], key: str) -> tuple[list[float], list[float]]:
    """Each round's median and p95 over the paths [ms]."""
    n = min((len(r.times.get(key, [])) for r in rs), default=0)
    med = [1e3 * float(np.median([r.times[key][k] for r in rs])) for k in range(n)]
    p95 = [1e3 * float(np.percentile([r.times[key][k] for r in rs], 95)) for k in range(n)]
    return med, p95


def compute_rows(results: list[PathResult]) -> list[tuple[str, list[PathResult], str]]:
    shaped = [r for r in results if r.shaped and r.times]
    single = [r for r in results if not r.shaped and r.times]
    return [("(d) optimiser, shaped motions, warm", shaped, "warm"),
            ("(d) optimiser, shaped motions, cold (new checker in the call)", shaped, "cold"),
            ("(d) on single straight segments, warm", single, "warm"),
            ("(d) on single straight segments, cold", single, "cold"),
            ("a new checker of the path's world, alone", shaped + single, "checker"),
            ("(a) blended, every path", shaped + single, "blended"),
            ("(c) TOPP-RA on the optimiser's path (the machine's speed gauge)", shaped, "toppra")]  # fmt: skip


def compute_table(results: list[PathResult]) -> list[str]:
    """Median and p95 over paths of each path's median over rounds; every round's median; their spread."""
    lines = [
        "| what | paths | median [ms] | p95 [ms] | max [ms] | each round's median [ms] | "
        "spread of the rounds' medians [ms] | each round's p95 [ms] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for what, rs, key in compute_rows(results):
        v = np.array([r.median_ms(key) for r in rs if r.times.get(key)])
        if not len(v):
            continue
        med, p95 = _round_stats([r for r in rs if r.times.get(key)], key)
        lines.append(f"| {what} | {len(v)} | {np.median(v):.1f} | {np.percentile(v, 95):.1f} | {v.max():.1f} | "
                     f"{', '.join(f'{x:.1f}' for x in med)} | {min(med):.1f}-{max(med):.1f} | "
                     f"{', '.join(f'{x:.1f}' for x in p95)} |")  # fmt: skip
    return lines


def goals(groups: dict[str, list[PathResult]], main: list[str]) -> list[tuple[str, float, str, bool | None]]:
    """The issue-12 goals over ``main`` groups (the corpus-like ones) and all paths."""
    every = [r for rs in groups.values() for r in rs]
    base = [r for g in main for r in groups[g]]
    ratio = _ratio(_sum(base, "optimal"), _sum(base, "blended"))
    no_slower = sum(r.durations.get("optimal", math.inf) <= r.durations.get("blended", 0) + 1e-9 for r in every)
    own = [r for r in every if "own_path" in r.durations]
    per = [(r.stats["optimiser_duration"] / r.durations["own_path"], r.label) for r in own]
    worst = max(per, default=(math.nan, "-"))
    own_total = _ratio(sum(r.stats["optimiser_duration"] for r in own), _sum(own, "own_path"))
    bad_d = [r for r in every if "optimal" in r.verdicts and not r.verdicts["optimal"].ok]
    shaped = [r for r in every if r.shaped and r.times]
    warm = np.array([r.median_ms("warm") for r in shaped])
    cold = np.array([r.median_ms("cold") for r in shaped])
    n = len(every)
    out = [(f"(d)/(a) total over the {' and '.join(main)} paths", ratio, "<= 0.85", ratio <= 0.85),
           (f"paths where (d) is no slower than (a), of {n}", no_slower / n, ">= 0.90", no_slower >= 0.9 * n),
           (f"optimiser / (c), total over the {len(own)} shaped paths", own_total, "<= 1.10", own_total <= 1.10),
           (f"optimiser / (c), worst path ({worst[1]})", worst[0], "<= 1.10", worst[0] <= 1.10),
           (f"shaped paths with optimiser / (c) above 1.10, of {len(own)}", sum(p > 1.10 for p, _ in per), "0",
            all(p <= 1.10 for p, _ in per)),
           (f"(d) failing the independent check, of {n}", len(bad_d), "0", not bad_d)]  # fmt: skip
    for what, v in (("warm", warm), ("cold", cold)):
        if len(v):
            med, p95 = float(np.median(v)), float(np.percentile(v, 95))
            out += [(f"(d) compute time per shaped motion, {what}, median [ms]", med, "<= 50", med <= 50),
                    (f"(d) compute time per shaped motion, {what}, p95 [ms]", p95, "<= 200", p95 <= 200)]  # fmt: skip
    return out


def certification(results: list[PathResult], limits: Limits) -> list[str]:
    """validate() against validate(certify=True) on every path's (a) and (d), and the verdicts of the check."""
    rows = []
    for r in results:
        for key in ("blended", "optimal"):
            traj = r.trajectories.get(key)
            if traj is not None:
                rows.append((key, r, validate(traj, r.motion.checker, limits).ok,
                             validate(traj, r.motion.checker, limits, certify=True).ok))  # fmt: skip
    md = ["| trajectories | n | passing validate() | passing certify=True | within the margin by the independent "
          "check | of those, certify=True rejects |", "|---|---|---|---|---|---|"]  # fmt: skip
    for key in ("blended", "optimal"):
        sel = [x for x in rows if x[0] == key]
        coll = [x for x in sel if not x[1].verdicts[key].free]
        md.append(f"| {LABELS[key]} | {len(sel)} | {sum(x[2] for x in sel)} | {sum(x[3] for x in sel)} | "
                  f"{len(coll)} | {sum(not x[3] for x in coll)} |")  # fmt: skip
    return md


def sensitivity(robot: Robot, swap: list[PathResult]) -> list[str]:
    """Swap-mission totals of (a) and (d) for other acceleration and jerk ramp times (with the checker)."""
    lines = ["| acceleration ramp [s] | jerk ramp [s] | (a) blended [s] | (d) optimiser [s] | (d)/(a) |",
             "|---|---|---|---|---|"]  # fmt: skip
    v = np.asarray(robot.velocity_limit, dtype=float)
    for at, jt in ((ACCELERATION_TIME, JERK_TIME), (0.2, JERK_TIME), (0.45, JERK_TIME),
                   (ACCELERATION_TIME, 0.02), (ACCELERATION_TIME, 0.1)):  # fmt: skip
        lim = Limits.default(robot).with_limits(acceleration=v / at, jerk=v / at / jt)
        a = sum(time_path(r.motion.W, lim, "blended", r.motion.checker).duration for r in swap)
        d = sum(time_path(r.motion.W, lim, "optimal", r.motion.checker).duration for r in swap)
        tag = " (default)" if (at, jt) == (ACCELERATION_TIME, JERK_TIME) else ""
        lines.append(f"| {at:g}{tag} | {jt:g} | {a:.3f} | {d:.3f} | {d / a:.3f} |")
    return lines


def check_failures(results: list[PathResult]) -> list[str]:
    """One line per trajectory the independent check fails, with what failed."""
    out = []
    for r in results:
        for key in METHODS:
            v = r.verdicts.get(key)
            if v is not None and not v.ok:
                out.append(f"- {r.label}, {LABELS[key]}: {', '.join(v.flags())}")
    return out or ["- none"]


def _intro(args: argparse.Namespace, limits: Limits, skipped: list[str]) -> list[str]:
    which = ("the paths the optimiser was tuned on (every variant was chosen on them: its figures here flatter "
             "it)" if args.set == "tuned" else
             f"held-out paths: scenes and task runs of seed {args.seed} that no variant of the optimiser was "
             "measured on")  # fmt: skip
    return [
        f"Paths: {which}; see `benchmarks/timing_paths.py`. Every path is listed; totals and worst cases include "
        f"all of them. Problems without a path from plan() (not timed): {', '.join(skipped) or 'none'}.",
        "",
        f"Limits: `Limits.default(robot)` = {limits!r}: velocity from the URDF; acceleration = velocity / "
        f"{ACCELERATION_TIME} s and jerk = acceleration / {JERK_TIME} s are **estimates** (the SDK's default "
        "accel_time, a ramp a sixth of it). Torques without a payload, as the limits carry them.",
        "",
        "Single straight segments are not optimised ((d) returns the blend, rest to rest is time-optimal there): "
        "the optimiser's ratios and compute times are over the shaped motions, the single segments apart. The "
        "independent check (`benchmarks/timing_check.py`) shares no code with `rx200_opt.timing` or "
        f"`rx200_opt.collision`: positions every {timing_check.PERIOD * 1e3:g} ms (collisions until no joint moves "
        f"more than {timing_check.STEP} rad between samples), the URDF by yourdfpy, coal on shapes built from the "
        "URDF, finite differences for velocity, acceleration and jerk, `pinocchio.rnea` for the torques. The "
        "machine is shared: compute times compare only within this run (the load is in the header).",
    ]


def report(args, limits, groups, results, skipped, robot) -> list[str]:
    """The results file's body."""
    main = ["planner corpus"] if args.set == "tuned" else ["clutter", "towers"]
    g = goals(groups, main)
    md = ["# Trajectory timing: " + ("the tuned paths" if args.set == "tuned" else "held-out paths"), "",
          *_intro(args, limits, skipped), "", "## Goals", "", "| goal | measured | target | |", "|---|---|---|---|",
          *[f"| {n} | {v if isinstance(v, int) else _f(float(v))} | {t} | "
            f"{'' if ok is None else 'met' if ok else '**not met**'} |" for n, v, t, ok in g],
          "", "## Totals", "", *totals_table({**groups, "all": results}), "",
          "## Compute time per motion", "",
          f"{args.rounds} rounds; per path the median over the rounds, then the median, p95 and max over the paths; "
          "each round's own median and p95 over the paths beside them. Wall clock (`time.perf_counter`), "
          "validation included.", "", *compute_table(results), "",
          "## Independent check", "", "Trajectories it fails (the references (b) and (c) included):", "",
          *check_failures(results), "",
          "## Variants rejected because of a path", "",
          "From the record of the optimiser's development (`docs/timing.md`): every path named is one of the tuned "
          "set, which is why the held-out set exists.", "",
          "| variant | what it did | on which path |", "|---|---|---|",
          *[f"| {a} | {b} | {c} |" for a, b, c in timing_paths.REJECTED]]  # fmt: skip
    if args.set == "tuned":
        md += ["", "## Certified validation", "", *certification(results, limits), "",
               "## Sensitivity to the acceleration and jerk estimates (swap mission)", "",
               *sensitivity(robot, groups["swap mission"])]  # fmt: skip
    for name, rs in groups.items():
        md += ["", f"## {name}", "", *path_table(rs)]
    fails = [f"- {r.label}: {f}" for r in results for f in r.failures]
    return md + (["", "## Timing failures (nothing returned)", "", *fails] if fails else [])


def plots(groups: dict[str, list[PathResult]], limits: Limits, robot: Robot, out: Path) -> None:
    swap = groups.get("swap mission", [])
    opt = [r.trajectories["optimal"] for r in swap if "optimal" in r.trajectories]
    if opt:
        plot_tool_path(opt, robot, Scene.packaged("swap"), out / "timing_swap_tool.png",
                       title="swap mission, optimiser: tool path")  # fmt: skip
    if len(swap) > 1 and "optimal" in swap[1].trajectories:
        carry = swap[1].trajectories["optimal"]
        plot_joints(carry, limits, out / "timing_swap_joints.png", title=f"{swap[1].label}, {carry.method}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--set", choices=("tuned", "heldout"), default="tuned", help="which paths (default: tuned)")
    ap.add_argument("--rounds", type=int, default=10, help="compute-time rounds over every path (default: 10)")
    ap.add_argument("--per-scene", type=int, default=4, help="problems per scene (default: 4)")
    ap.add_argument(
        "--seed",
        type=int,
        default=None,
        help="planner seed (tuned, default 0) or held-out scene seed (default timing_paths.HELD_OUT_SEED)",
    )
    ap.add_argument("--out", type=Path, default=None, help="results file (default: results/timing[_heldout].md)")
    args = ap.parse_args(argv)
    if args.seed is None:
        args.seed = 0 if args.set == "tuned" else timing_paths.HELD_OUT_SEED
    out = args.out or RESULTS / ("timing.md" if args.set == "tuned" else "timing_heldout.md")
    run = capture(MEASURES)
    robot = Robot()
    limits = Limits.default(robot)
    refs.toppra_modules()
    make = timing_paths.tuned if args.set == "tuned" else timing_paths.held_out
    motions, skipped = make(robot, args.per_scene, args.seed)
    checks = Checks()
    groups = {name: [run_path(m, limits, checks) for m in ms] for name, ms in motions.items()}
    results = [r for rs in groups.values() for r in rs]
    print(f"compute times: {args.rounds} rounds", flush=True)
    measure(results, limits, args.rounds)
    md = report(args, limits, groups, results, skipped, robot)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(header(run) + "\n".join(md) + "\n")
    if args.set == "tuned":
        plots(groups, limits, robot, out.parent)
    print("\n".join(md))
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
