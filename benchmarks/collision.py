"""Collision checking speed: the project's checker against the report's cylinder method, side by side.

For 0, 10, 30 and 100 blocks on the board, times microseconds per configuration over the same
random in-limit configurations:

- project, single: ``CollisionChecker.is_free`` in a loop (broadphase, stop at first collision);
- project, batched: ``CollisionChecker.are_free`` on the whole batch: one thread (a loop over the
  single-query manager without per-row validation) and two (Pinocchio's parallel pool);
- project, batches of 16: ``are_free`` on chunks of 16 rows, as the planners' motion checks call it;
- Pinocchio narrowphase: ``pin.computeCollisions`` over every pair (what the broadphase avoids);
- report, single / batched: the report's cylinders and eqs. 18-20 in numpy
  (:class:`rx200_opt.reference.ReportCylinderModel`).

Also the fraction of configurations found free and how often the report's verdict agrees.
Goals (issue 3): <= 15 us single and <= 8 us batched per configuration with 30 blocks.

Run: ``python benchmarks/collision.py`` (or ``rx200-opt bench collision``); writes
``benchmarks/results/collision.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from rx200_opt import Block, CollisionChecker, Robot, Scene
from rx200_opt.reference import ReportCylinderModel

RESULTS = Path(__file__).resolve().parent / "results" / "collision.md"


def random_scene(n: int, seed: int) -> Scene:
    """n large blocks at random on the board within the arm's reach, seeded."""
    rng = np.random.default_rng(seed)
    blocks = []
    while len(blocks) < n:
        x, y = rng.uniform(-0.4, 0.4), rng.uniform(-0.2, 0.45)
        if 0.16 < np.hypot(x, y) < 0.45:  # clear of the base, within reach
            blocks.append(Block(f"b{len(blocks)}", (x, y, 0.019), yaw=rng.uniform(-0.7, 0.7)))
    return Scene(blocks)


def per_config_us(fn, n: int, repeats: int) -> tuple[float, float]:
    """Best of `repeats` runs of fn(), divided by n configurations: (wall time, CPU time) [us].

    The best run is the one least disturbed by other processes; the CPU time (``process_time``,
    every thread of this process) leaves out the time the scheduler gave to other jobs on a shared
    machine, the wall time is what a caller waits.
    """
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.min(wall)) / n * 1e6, float(np.min(cpu)) / n * 1e6


def measure(robot: Robot, Q: np.ndarray, Qs: np.ndarray, n_blocks: int, args: argparse.Namespace) -> dict:
    """Every method's time per configuration on one random scene of n_blocks blocks."""
    scene = random_scene(n_blocks, args.seed + n_blocks)
    checker = CollisionChecker(robot, scene, n_threads=1)
    checker2 = CollisionChecker(robot, scene, n_threads=2)
    centres = np.array([b.position for b in scene.blocks.values()]).reshape(-1, 3)
    report = ReportCylinderModel(robot, (centres, 0.038), d_s=checker.margin)
    gm = checker.geometry_model
    gd = gm.createData()
    for req in gd.collisionRequests:
        req.security_margin = checker.margin
    data = robot.model.createData()

    def narrowphase() -> list[bool]:
        return [pin.computeCollisions(robot.model, data, gm, gd, q, True) for q in Q]

    timed = {
        "single": (lambda: [checker.is_free(q) for q in Q], len(Q), args.repeats),
        "batch1": (lambda: checker.are_free(Q), len(Q), args.repeats),
        "batch2": (lambda: checker2.are_free(Q), len(Q), args.repeats),
        "chunks": (lambda: [checker.are_free(Q[i : i + 16]) for i in range(0, len(Q), 16)], len(Q), args.repeats),
        "narrow": (narrowphase, len(Q), args.repeats),
        "rep_single": (lambda: [report.are_free(q[None]) for q in Qs], len(Qs), 3),
        "rep_batch": (lambda: report.are_free(Q), len(Q), 3),
    }
    out = {"blocks": n_blocks, "pairs": len(checker.checked_pairs())}
    for key, (fn, n, repeats) in timed.items():
        out[key], out[key + "_cpu"] = per_config_us(fn, n, repeats)
    free = checker.are_free(Q)
    single = np.array([checker.is_free(q) for q in Q])
    if not (np.array_equal(free, checker2.are_free(Q)) and np.array_equal(free, single)):
        raise RuntimeError("batched and single answers differ")
    if not np.array_equal(~free | ~checker.robot.within_limits(Q), np.array(narrowphase())):
        raise RuntimeError("broadphase and narrowphase answers differ")
    rfree = report.are_free(Q)
    out.update(free=free.mean(), rfree=rfree.mean(), agree=(free == rfree).mean())
    return out


def plot(rows: list[dict], path: Path) -> None:
    """Time per configuration against the number of blocks, one line per method (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    blocks = [r["blocks"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for key, label, style in [
        ("single", "project, single", "o-"),
        ("batch1", "project, batched (1 thread)", "s-"),
        ("batch2", "project, batched (2 threads)", "^-"),
        ("narrow", "pin narrowphase, all pairs", "x--"),
        ("rep_single", "report cylinders, single (numpy)", "o:"),
        ("rep_batch", "report cylinders, batched (numpy)", "s:"),
    ]:
        ax.plot(blocks, [r[key] for r in rows], style, label=label)
    ax.axhline(15, color="grey", lw=0.8)
    ax.axhline(8, color="grey", lw=0.8, ls="--")
    ax.set_yscale("log")
    ax.set_xlabel("blocks on the board")
    ax.set_ylabel("time per configuration [us]")
    ax.set_title("Collision checking, RX-200 (goals: 15 us single, 8 us batched at 30 blocks)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="configurations per scene (default 2000)")
    parser.add_argument("--n-single", type=int, default=300, help="configurations for the report's single loop")
    parser.add_argument("--repeats", type=int, default=15, help="runs per project cell; the best is kept")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)

    load0 = f"{os.getloadavg()[0]:.2f}"
    robot = Robot()
    Q = robot.random_configurations(args.n, rng=args.seed)
    Qs = Q[: args.n_single]
    rows = []
    for n_blocks in (0, 10, 30, 100):
        r = measure(robot, Q, Qs, n_blocks, args)
        rows.append(r)
        print(
            f"{n_blocks:4d} blocks: single {r['single']:6.1f} us, batched {r['batch1']:5.1f} us (1 thread) "
            f"{r['batch2']:5.1f} us (2), narrowphase {r['narrow']:6.1f} us, report {r['rep_single']:7.1f} / "
            f"{r['rep_batch']:6.1f} us; free {r['free']:.1%}, report free {r['rfree']:.1%}"
        )
    margin = CollisionChecker(robot).margin

    at30 = next(r for r in rows if r["blocks"] == 30)
    cols = ["single", "batch1", "batch2", "chunks", "narrow", "rep_single", "rep_batch"]
    header = (
        "| blocks | pairs | project single | project batched, 1 thread | project batched, 2 threads (pool) "
        "| batches of 16, 1 thread | pin narrowphase, all pairs | report single (numpy) | report batched (numpy) |"
    )
    rule = "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"

    def table(suffix: str) -> list[str]:
        out = [header, rule]
        for r in rows:
            cells = " | ".join(f"{r[c + suffix]:.1f}" for c in cols)
            out.append(f"| {r['blocks']} | {r['pairs']} | {cells} |")
        return out

    single_cpu, batch_cpu, batch2_wall = at30["single_cpu"], at30["batch1_cpu"], at30["batch2"]
    best_batch = min(batch_cpu, batch2_wall)
    lines = [
        "# Collision checking: project checker vs the report's cylinder method",
        "",
        f"`python benchmarks/collision.py --n {args.n} --seed {args.seed}` on {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}, pin {pin.__version__}; one run, "
        f"{args.n} random in-limit configurations (the report's single loop: {args.n_single}), "
        f"best of {args.repeats} runs (the report's: 3). Load average before / after: {load0} / "
        f"{os.getloadavg()[0]:.2f}: other jobs share the machine, so the CPU time this process used is "
        f"given beside the wall time. Microseconds per configuration. Margin {margin} m on every pair "
        "(the report's d_s).",
        "",
        "CPU time per configuration (all threads of this process; for the 2-thread pool that is the sum "
        "over both threads, see the wall time for what a caller waits):",
        "",
        *table("_cpu"),
        "",
        "Wall time per configuration:",
        "",
        *table(""),
        "",
        "| blocks | free (project) | free (report) | verdicts agree |",
        "|---:|---:|---:|---:|",
        *(f"| {r['blocks']} | {r['free']:.1%} | {r['rfree']:.1%} | {r['agree']:.1%} |" for r in rows),
        "",
        "Ratios at 30 blocks, CPU time (higher = the project is faster): "
        f"report single / project single = {at30['rep_single_cpu'] / single_cpu:.0f}x, "
        f"report batched / project batched = {at30['rep_batch_cpu'] / batch_cpu:.0f}x, "
        f"narrowphase / broadphase single = {at30['narrow_cpu'] / single_cpu:.1f}x.",
        "",
        f"Goals with 30 blocks: single <= 15 us: {single_cpu:.1f} us CPU, {at30['single']:.1f} us wall "
        f"({'met' if single_cpu <= 15 else 'NOT met'} in CPU time, "
        f"{'met' if at30['single'] <= 15 else 'not met'} in wall time); batched <= 8 us: "
        f"{batch_cpu:.1f} us CPU on one thread, {batch2_wall:.1f} us wall on two "
        f"({'met' if best_batch <= 8 else 'NOT met'}).",
        "",
        "The report's model is coarser: bounding cylinders around boxes and blocks (radius half the "
        "block's face diagonal), no self-collision between adjacent links, the board as a height test; "
        "it calls more configurations in collision, so its 'free' share is lower.",
        "",
    ]
    lines += ["![time per configuration against blocks](collision.png)", ""]
    text = "\n".join(lines)
    plot(rows, args.out.with_suffix(".png"))
    print()
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
