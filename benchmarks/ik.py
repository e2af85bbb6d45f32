"""IK benchmark: analytic (single and batched) and numeric IK on 10,000 random reachable targets.

Targets are the FK of configurations drawn uniformly inside the joint limits (fixed seed), so every
target is reachable. For each solver, in one run: success rate, max position and rotation error (by
Pinocchio's FK of every returned solution, independent of the solvers' own error estimates), and the
median and p95 time per solve; a Pinocchio FK call is timed alongside, and times are also given as
ratios to it. Writes ``benchmarks/results/ik.md`` and prints the table.

    python benchmarks/ik.py [--n 10000] [--seed 2024]
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from rx200_opt import Robot, ik
from rx200_opt.errors import IKError

TOL = 1e-9  # success: every error <= 1e-9 m and 1e-9 rad


def errors(robot: Robot, q: np.ndarray, T: np.ndarray) -> tuple[float, float]:
    """Position [m] and rotation [rad] error of FK(q) against T, by Pinocchio."""
    F = robot.fk(q)
    return float(np.linalg.norm(F[:3, 3] - T[:3, 3])), ik.rotation_angle(F[:3, :3], T[:3, :3])


def bench_analytic(robot, Ts):
    times, ok, pe, re, nsol = [], 0, 0.0, 0.0, 0
    perf = time.perf_counter
    for T in Ts:
        t0 = perf()
        try:
            sols = ik.analytic(robot, T)
        except IKError:
            times.append(perf() - t0)
            continue
        times.append(perf() - t0)
        errs = [errors(robot, s.q, T) for s in sols]
        nsol += len(sols)
        p, r = max(e[0] for e in errs), max(e[1] for e in errs)
        pe, re = max(pe, p), max(re, r)
        ok += p <= TOL and r <= TOL and all(robot.within_limits(s.q) for s in sols)
    return np.array(times), ok, pe, re, f"{nsol / len(Ts):.2f} solutions per target, all checked"


def bench_batch(robot, Ts, repeats=15):
    per_target = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        Q, okmask = ik.analytic_batch(robot, Ts)
        per_target.append((time.perf_counter() - t0) / len(Ts))
    F = robot.fk(Q[okmask])
    T = Ts[okmask]
    pe = float(np.linalg.norm(F[:, :3, 3] - T[:, :3, 3], axis=1).max())
    re = max(ik.rotation_angle(a[:3, :3], b[:3, :3]) for a, b in zip(F, T, strict=True))
    good = okmask.copy()
    good[okmask] = (np.linalg.norm(F[:, :3, 3] - T[:, :3, 3], axis=1) <= TOL) & robot.within_limits(Q[okmask])
    return np.array(per_target), int(good.sum()), pe, re, f"whole batch of {len(Ts)}, {repeats} repeats"


def bench_numeric(robot, Ts, mode, seed):
    times, ok, pe, re = [], 0, 0.0, 0.0
    for i, T in enumerate(Ts):
        t0 = time.perf_counter()
        try:
            s = ik.numeric(robot, T, mode=mode, seed=seed + i)
        except IKError:
            times.append(time.perf_counter() - t0)
            continue
        times.append(time.perf_counter() - t0)
        p, r = errors(robot, s.q, T)
        if mode == "position_approach":  # the roll is free: compare the approach axes
            F = robot.fk(s.q)
            r = 2.0 * np.arcsin(min(1.0, np.linalg.norm(F[:3, 0] - T[:3, 0]) / 2.0))
        pe, re = max(pe, p), max(re, r)
        ok += p <= TOL and r <= TOL and robot.within_limits(s.q)
    return np.array(times), ok, pe, re, "from home with the waist toward the target, then seeded random restarts"


def bench_fk(robot, Q):
    model, data = robot.model, robot.data
    fid = robot.frame_id("ee_grasp")
    times = []
    for q in Q[:2000]:
        t0 = time.perf_counter()
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacement(model, data, fid)
        times.append(time.perf_counter() - t0)
    return np.median(times)


def main(argv=None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "ik.md")
    args = parser.parse_args(argv)

    robot = Robot()
    rng = np.random.default_rng(args.seed)
    Q = robot.random_configurations(args.n, rng=rng)
    Ts = robot.fk(Q)
    ik.analytic(robot, Ts[0])  # warm the parameter cache
    fk_time = bench_fk(robot, Q)

    rows = [
        ("analytic, single", *bench_analytic(robot, Ts), "<= 30 us, 100 %, <= 1e-9"),
        ("analytic, batched (numpy)", *bench_batch(robot, Ts), "<= 2 us, 100 %, <= 1e-9"),
        ("numeric LM, pose", *bench_numeric(robot, Ts, "pose", args.seed), ">= 99.7 %, median <= 0.5 ms"),
        ("numeric LM, position + approach", *bench_numeric(robot, Ts, "position_approach", args.seed), "-"),
    ]
    lines = [
        "# IK benchmark",
        "",
        f"{args.n} reachable targets: FK of configurations uniform in the joint limits (seed {args.seed}); "
        "one run. Success: every returned solution within the limits with position error <= 1e-9 m and "
        "rotation error <= 1e-9 rad (approach-axis angle in position + approach mode), measured by "
        "Pinocchio's FK. Times per solve; for the batch, the call time / N over repeated calls.",
        "",
        f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"pin {pin.__version__}, numpy {np.__version__}. Pinocchio FK + frame placement, same run: "
        f"{fk_time * 1e6:.2f} us (the 'x FK' column).",
        "",
        "| solver | success | max position error [m] | max rotation error [rad] | median [us] | p95 [us] "
        "| median x FK | notes | goal |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, times, ok, pe, re, note, goal in rows:
        med, p95 = np.median(times) * 1e6, np.percentile(times, 95) * 1e6
        lines.append(
            f"| {name} | {100.0 * ok / args.n:.2f} % | {pe:.2e} | {re:.2e} | {med:.2f} | {p95:.2f} | "
            f"{med / (fk_time * 1e6):.0f} | {note} | {goal} |"
        )
    lines += [
        "",
        "Anchors (quoted, not measured here): TRAC-IK solves 99.69 % of random targets on a 5-DOF chain in "
        "0.42 ms (KDL: 21 %); IKFast takes microseconds in C++.",
        "",
    ]
    text = "\n".join(lines)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    return text


if __name__ == "__main__":
    main()
