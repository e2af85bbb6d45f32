"""The compiled collision core: its verdicts against coal's on a million configurations, and its speed at 30 blocks.

    python benchmarks/collision_compiled.py [--n 1000000] [--out benchmarks/results/collision_compiled.md]

Verdicts: half random configurations inside the limits, half near contact (bisected to coal's
free/colliding boundary and scattered by 2e-4 rad, ``rx200_opt.bench.contact_samples``), in a
30-block scene and a 12-block scene with a carried block; each compared with coal's verdict, one
configuration per call of coal alone (``CoalVerdicts``). Speed, at 30 blocks: the core's time per
configuration batched (one call for 20,000), single from Python (one call each), inside compiled
code (the batch kernel's time per row), an edge per sample it covers (certified free edges of
0.5 rad at 0.005 rad), against coal's single check.

Speed on the configurations a planner checks (beyond random ones, the planner's checks lie near
obstacles and certify stretches of motions): the configurations ``rrt_connect_compiled`` with
smoothing checks on the tuned problems (``split:tuned``, the nine benchmark scenes the planners were
developed on; never the held-out ones), seeds 0 and 1, each with the sweep radius and rates it was
checked with. They are recorded in a child process that runs the planner with numba disabled (its
kernels plain Python, so that the core's configuration check can be wrapped), then replayed here by
a compiled loop, each scene's configurations in one call; the replayed verdicts are compared with
the recorded ones.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from rx200_opt import Block, CollisionChecker, Robot, Scene
from rx200_opt.bench.contact_samples import coal_checker, near_contact, verdicts
from rx200_opt.bench.problems import checker_for, resolve, write_atomic
from rx200_opt.bench.provenance import capture, header
from rx200_opt.collision import compiled_checks as checks
from rx200_opt.collision.layout import H_NJ, H_NMOVING, RATE
from rx200_opt.errors import NoPathError
from rx200_opt.planning import plan

RESULTS = Path(__file__).resolve().parent / "results" / "collision_compiled.md"
MEASURES = ("benchmarks/collision_compiled.py", "rx200_opt/collision", "rx200_opt/bench/contact_samples.py",
            "rx200_opt/planning")  # fmt: skip
#: The problems and seeds whose planner checks are replayed (tuned problems only).
TUNED, SEEDS = "split:tuned", (0, 1)


def scene(n: int, seed: int) -> Scene:
    """n blocks at random within reach, clear of the base, some in the air (as on towers), seeded."""
    rng = np.random.default_rng(seed)
    blocks: list[Block] = []
    while len(blocks) < n:
        x, y = rng.uniform(-0.35, 0.35), rng.uniform(-0.15, 0.42)
        size = 0.025 if len(blocks) % 3 == 0 else 0.038
        z = size / 2 + (0.038 if len(blocks) % 5 == 1 else 0.0)
        if np.hypot(x, y) > 0.15:
            blocks.append(Block(f"b{len(blocks)}", (x, y, z), rng.uniform(-3, 3), size))
    return Scene(blocks)


def compare(checker: CollisionChecker, n: int, seed: int) -> dict:
    """Verdicts of the core and coal on n configurations (half random, half near contact)."""
    robot, rng = checker.robot, np.random.default_rng(seed)
    coal = coal_checker(checker)
    Q = np.vstack([robot.random_configurations(n // 2, rng=rng), near_contact(coal, n - n // 2, rng)])
    state = checker.compiled_world().states(Q)
    ref = verdicts(coal, Q)
    inside = np.all((Q >= robot.lower) & (Q <= robot.upper), axis=1)
    return {"n": len(Q), "free": int(ref.sum()), "near": int(np.sum(state == checks.NEAR)),
            "missed": int(np.sum((state == checks.FREE) & ~ref)),
            "false": int(np.sum((state == checks.HIT) & ref & inside)),
            "checker": int(np.sum(checker.are_free(Q) != ref))}  # fmt: skip


def per_call(fn, repeats: int) -> tuple[float, float]:
    """Medians over 5 rounds of the wall-clock and the thread's CPU time per call [s]."""
    wall, cpu = [], []
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(repeats):
            fn()
        wall.append((time.perf_counter() - t0) / repeats)
        cpu.append((time.thread_time() - c0) / repeats)
    return float(np.median(wall)), float(np.median(cpu))


def speed(checker: CollisionChecker) -> dict:
    """Times per configuration [us] at this scene."""
    robot, world = checker.robot, checker.compiled_world()
    rng = np.random.default_rng(3)
    Q = robot.random_configurations(20_000, rng=rng)
    Qf = Q[checker.are_free(Q)]
    F, I = world.F, world.I
    batched = np.array(per_call(lambda: world.states(Qf), 3)) / len(Qf)
    inside = np.array(per_call(lambda: checks.configs_state(F, I, Qf), 3)) / len(Qf)
    q = Qf[0]
    single = per_call(lambda: checker.is_free(q), 20_000)
    kernel_single = per_call(lambda: checks.config_verdict(F, I, q), 20_000)
    coal = coal_checker(checker)
    coal_single = per_call(lambda: coal.is_free(q), 5000)
    edges, samples = [], 0
    for q0 in Qf[:400]:
        q1 = np.clip(q0 + rng.uniform(-0.3, 0.3, 5), robot.lower, robot.upper)
        n = max(1, int(np.ceil(np.linalg.norm(q1 - q0) / 0.005 - 1e-9)))
        k, _, _ = world.edge(q0, q1, n)
        if k > n:
            edges.append((q0, q1, n))
            samples += n
    edge = np.array(per_call(lambda: [world.edge(a, b, n) for a, b, n in edges], 3)) / max(samples, 1)
    return {"batched": batched, "inside": inside, "single": single, "kernel_single": kernel_single,
            "coal_single": coal_single, "edge": edge, "edges": len(edges)}  # fmt: skip


def record(out: Path) -> None:
    """Run the compiled planner with smoothing on the tuned problems, keeping every configuration check (numba off)."""
    if numba.config.DISABLE_JIT == 0:  # type: ignore[attr-defined]  # numba.config sets its options at run time
        raise RuntimeError("record() wraps the core's check: run it with NUMBA_DISABLE_JIT=1")
    kept: list[tuple] = []
    inner = checks.config_state

    def wrapped(F, I, q, w):
        state = inner(F, I, q, w)
        nj, nm = int(F[0, H_NJ]), int(F[0, H_NMOVING])
        kept.append((np.array(q), w, state[0], F[1 + nj : 1 + nj + nm, RATE].copy()))
        return state

    checks.config_state = wrapped  # first_blocked looks it up at each call, numba being off
    rows = []
    for i, p in enumerate(resolve(TUNED)):
        for seed in SEEDS:
            kept.clear()
            try:
                plan(checker_for(p.world), p.start_array, p.goals_array, planner="rrt_connect_compiled", seed=seed,
                     max_checks=200_000, time_limit=math.inf, smooth=True)  # fmt: skip
            except NoPathError:
                pass
            rows += [(i, *k) for k in kept]
    np.savez(out, P=np.array([r[0] for r in rows]), Q=np.array([r[1] for r in rows]),
             W=np.array([r[2] for r in rows]), S=np.array([r[3] for r in rows]),
             R=np.array([r[4] for r in rows]))  # fmt: skip


@numba.njit(nogil=True, error_model="numpy")
def replay(F: np.ndarray, I: np.ndarray, Q: np.ndarray, W: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The core's verdict at each row of ``Q`` with its sweep radius ``W`` and the moving objects' rates ``R``."""
    nj, nm = int(F[0, H_NJ]), int(F[0, H_NMOVING])
    out = np.empty(Q.shape[0], dtype=np.int8)
    for s in range(Q.shape[0]):
        for g in range(nm):
            F[1 + nj + g, RATE] = R[s, g]
        out[s] = checks.config_state(F, I, Q[s], W[s])[0]
    return out


def planner_speed() -> dict:
    """CPU time per configuration [us] on the planner's recorded checks, and their verdicts' shares."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "checks.npz"
        env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
        subprocess.run([sys.executable, __file__, "--record", str(path)], env=env, check=True)
        data = dict(np.load(path))
    problems = resolve(TUNED)
    parts, blocks = [], []
    for i in np.unique(data["P"]):
        m = data["P"] == i
        checker = checker_for(problems[int(i)].world)
        blocks.append(len(checker.scene.blocks))
        parts.append((checker.compiled_world(), *(np.ascontiguousarray(data[k][m]) for k in "QWRS")))
    w0 = parts[0]
    replay(w0[0].F, w0[0].I, w0[1][:2], w0[2][:2], w0[3][:2])  # compile before timing
    mismatched, times = 0, []
    for rnd in range(5):
        c0 = time.thread_time()
        for world, Q, W, R, S in parts:
            state = replay(world.F, world.I, Q, W, R)
            if rnd == 0:
                mismatched += int(np.sum(state != S))
        times.append(time.thread_time() - c0)
    S, n = data["S"], len(data["S"])
    return {"n": n, "cpu": float(np.median(times)) / n, "mismatched": mismatched, "problems": len(parts),
            "free": float(np.mean(S == checks.FREE)), "near": float(np.mean(S == checks.NEAR)),
            "hit": float(np.mean(S == checks.HIT)), "swept": float(np.mean(data["W"] > 0)),
            "blocks": f"{min(blocks)}-{max(blocks)}"}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=1_000_000, help="configurations compared, over both scenes")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--record", type=Path, help=argparse.SUPPRESS)  # the child process of planner_speed()
    args = parser.parse_args(argv)
    if args.record is not None:
        record(args.record)
        return 0
    run = capture(MEASURES)
    robot = Robot()
    c30 = CollisionChecker(robot, scene(30, 30))
    carried = scene(12, 12)
    carried.add_block(Block("held", (0.0, 0.2, 0.019)))
    carried.attach("held", np.eye(4))
    c12 = CollisionChecker(robot, carried)
    c30.compiled_world().states(robot.random_configurations(4))  # compile (cached) before timing
    rows = [("30 blocks", compare(c30, args.n // 2, 1)), ("12 blocks, one carried", compare(c12, args.n // 2, 2))]
    sp = speed(c30)
    pv = planner_speed()
    us = 1e6
    md = ["# The compiled collision core: verdicts against coal, speed", "",
          "| scene | configurations | free (coal) | left to coal (near) | core FREE, coal collides | "
          "core HIT, coal free | checker (are_free) differs from coal |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, r in rows:
        md.append(f"| {name} | {r['n']} | {r['free']} | {r['near']} ({100 * r['near'] / r['n']:.2f} %) | "
                  f"{r['missed']} | {r['false']} | {r['checker']} |")  # fmt: skip
    md += ["", "Half of each scene's configurations are random, half near contact (within a few 2e-4 rad of "
           "coal's boundary): the near ones are where the core leaves pairs to coal.", "",
           "Speed at 30 blocks, free configurations (goals: batched <= 0.3 us, single from Python <= 1 us, "
           "inside compiled code <= 0.5 us, an edge <= 0.1 us per sample):", "",
           "| check | wall-clock us per configuration | CPU us per configuration |", "|---|---|---|",
           *(f"| {what} | {sp[key][0] * us:.3f} | {sp[key][1] * us:.3f} |" for what, key in (
               ("batched (`states`, 20,000 in one call)", "batched"),
               ("inside compiled code (the batch kernel's time per row)", "inside"),
               ("single from Python (`checker.is_free`)", "single"),
               ("single, the kernel called directly", "kernel_single"),
               ("coal alone, single (`CoalVerdicts`)", "coal_single"),
               (f"an edge, per sample it covers ({sp['edges']} free edges)", "edge"))), "",
           f"On the configurations the planner checks (tuned problems: `{TUNED}`, {pv['problems']} problems, "
           f"seeds {SEEDS[0]}-{SEEDS[-1]}; `rrt_connect_compiled` with smoothing; {pv['n']} checks, "
           f"{100 * pv['free']:.1f} % free, {100 * pv['near']:.2f} % near, {100 * pv['hit']:.1f} % hit, "
           f"{100 * pv['swept']:.0f} % certifying a stretch of a motion; {pv['blocks']} blocks a scene):", "",
           "| check | CPU us per configuration |", "|---|---|",
           f"| inside compiled code, planner-visited (replayed; verdicts differing from the recorded ones: "
           f"{pv['mismatched']}) | {pv['cpu'] * us:.3f} |", "",
           "Measured on a machine shared by several engineers' jobs: the load above; a quiet re-run will give "
           "lower times."]  # fmt: skip
    write_atomic(args.out, header(run) + "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
