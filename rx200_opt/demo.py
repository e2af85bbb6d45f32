"""The main job, ``rx200-opt demo``: kinematics on a few poses, then what the later modules add.

The demo prints a forward/inverse kinematics table on named poses of the RX-200 (report Table I and
eqs. 2-16), and writes what it computes to an output folder it names.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from rx200_opt.errors import RX200Error
from rx200_opt.robot import Robot

#: Named joint configurations for the kinematics table [rad].
POSES: dict[str, tuple[float, ...]] = {
    "zero": (0.0, 0.0, 0.0, 0.0, 0.0),
    "sleep-ish": (0.0, -1.1, 1.55, 0.5, 0.0),
    "reach left": (0.6, 0.3, -0.2, 0.9, 0.2),
    "reach right": (-0.8, 0.1, 0.2, 1.1, -0.4),
    "top-down": (0.3, 0.2, 0.4, 0.95, 0.0),
}


def kinematics_table(robot: Robot) -> list[dict]:
    """FK of each named pose and, when the IK module is there, the IK round-trip error.

    Returns:
        One row per pose: name, tool position [m], approach pitch [rad], IK error [m] (or None).
    """
    try:
        from rx200_opt import ik
    except ImportError:  # engineer K's module lands in parallel
        ik = None
    rows = []
    for name, q in POSES.items():
        q = np.asarray(q)
        T = robot.fk(q)
        row = {"pose": name, "position": T[:3, 3].copy(), "ik_error": None, "ik_time": None}
        approach = T[:3, 0]
        row["pitch"] = float(np.arcsin(np.clip(-approach[2], -1.0, 1.0)))
        if ik is not None:
            t0 = time.perf_counter()
            try:
                sols = ik.analytic(robot, T, q0=q)
                row["ik_error"] = float(np.linalg.norm(robot.fk(sols[0].q)[:3, 3] - T[:3, 3]))
            except RX200Error as exc:  # reported in the table, not raised
                row["ik_error"] = f"{type(exc).__name__}"
            row["ik_time"] = time.perf_counter() - t0
        rows.append(row)
    return rows


def _print_kinematics(rows: list[dict]) -> None:
    print("Kinematics (FK of named poses; IK round trip: |p(FK(IK(T))) - p(T)|)")
    print(f"  {'pose':<12} {'x [mm]':>8} {'y [mm]':>8} {'z [mm]':>8} {'pitch [deg]':>11} {'IK err [mm]':>12}")
    for r in rows:
        x, y, z = r["position"] * 1e3
        err = r["ik_error"]
        err_s = "n/a" if err is None else (err if isinstance(err, str) else f"{err * 1e3:.2e}")
        print(f"  {r['pose']:<12} {x:8.1f} {y:8.1f} {z:8.1f} {np.degrees(r['pitch']):11.1f} {err_s:>12}")


def run(args: argparse.Namespace) -> int:
    """Run the demo; ``args.out`` is the output folder, ``args.seed`` the random seed.

    Returns:
        The process exit code (0).
    """
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    robot = Robot()
    rows = kinematics_table(robot)
    _print_kinematics(rows)
    with open(out / "kinematics.csv", "w") as fh:
        fh.write("pose,x,y,z,pitch,ik_error\n")
        for r in rows:
            x, y, z = r["position"]
            fh.write(f"{r['pose']},{x:.6f},{y:.6f},{z:.6f},{r['pitch']:.6f},{r['ik_error']}\n")
    print(f"\nwrote {out.resolve()}")
    return 0
