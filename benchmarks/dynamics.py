"""Dynamics benchmark: the servos' gravity sag and its compensation at rest, in MuJoCo; torques of the task motions.

Part 1, at rest. Over a grid of reachable top-down grasp and place poses (block centres on the board
and on stacks of up to three blocks, 38 mm blocks) and payloads 0, 50, 100 and 150 g, the MuJoCo arm
(the physics world's model builder, :func:`rx200_opt.sim.model.build_spec`, with the payload as a
rigid 38 mm box welded in the gripper at the tool point) is commanded and left to settle at rest;
the tool's position error is measured from the physics state against the wanted pose's forward
kinematics. Commands, side by side on the same poses:

- (a) the wanted pose itself (no compensation);
- (b) the report's fix: one constant offset on the third servo (the elbow) while a block is
  carried, tuned in MuJoCo on the swap mission's place poses with its block;
- (c) the project's model, :func:`rx200_opt.dynamics.compensate` (the URDF's inertials and the servo
  table's stiffness, never the simulator's state);

each in :func:`seeded` simulators (``--sims``, 20 by default) that differ from the model link by link
and joint by joint as a real arm does (:class:`Deviation`: masses, centres of mass, stiffness and
friction, so the dead bands too), and in the model itself ("matched", labelled so). (c) is shown
uncalibrated and calibrated on the swap mission's poses from the servos' reported positions
(:func:`calibration_pairs`). The arm starts at its command, at rest, and sags onto its resting pose
through the joints' friction, as after a motion. A plot of the error over the workspace, before (a)
and after (c), goes to ``benchmarks/results/dynamics_rest.png``.

Part 2, torques: every motion of tasks 1-5 in the kinematic world, timed with the kinematic limits
only and with the servos' torque limits and the carried load, checked on its own 1 ms grid.

Part 3, placements: tasks 1-4 in MuJoCo with the compensation on and off, against softer servos
(uncalibrated and calibrated) and with a lower guard threshold, the oracle detector without noise
(:data:`TASK_PERCEPTION`), so that the placement errors are the sag's.

Writes ``benchmarks/results/dynamics.md`` and prints the tables.

    python benchmarks/dynamics.py [--quick] [--parts rest,torques,tasks] [--seeds N] [--sims N]
"""

from __future__ import annotations

import argparse
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy.optimize import minimize_scalar

from rx200_opt import Robot, Scene, dynamics, ik, servos
from rx200_opt.bench.provenance import capture, header
from rx200_opt.errors import RX200Error
from rx200_opt.robot import FINGER_JOINTS, TOOL_FRAME
from rx200_opt.sim.model import GRIPPER_ACTUATOR, arm_indices, build_spec
from rx200_opt.sim.parameters import BLOCK_DENSITY, SimParameters

RESULTS = Path(__file__).resolve().parent / "results"

#: The payloads of the grid [kg].
PAYLOADS = (0.0, 0.05, 0.10, 0.15)

#: Side of the blocks of the grid's poses and of the payload box [m].
SIZE = 0.038

#: The arm's simulated servos and masses differ from the model's by up to this fraction, independently per
#: link and joint, in the seeded simulators.
SPREAD = 0.20

#: The range of each joint's friction in a seeded simulator, as a multiple of the servo table's (an estimate).
FRICTION_RANGE = (0.5, 2.0)


@dataclass(frozen=True)
class Deviation:
    """How a simulated arm differs from the model that compensates it.

    ``seed`` None with unit scales is the model itself ("matched"). With a seed, every link's mass
    (and inertia) is scaled by a factor drawn from 1 +- :data:`SPREAD` and its centre of mass moved by
    a point drawn in the ball of radius ``SPREAD * |com|`` around it, each joint's servo stiffness is
    scaled by 1 +- :data:`SPREAD` and its friction by a factor in :data:`FRICTION_RANGE` (so each
    joint's dead band, friction / stiffness, differs too), every draw independent. ``stiffness`` and
    ``mass`` scale every joint and link alike on top (the calibration's own form).
    """

    name: str
    seed: int | None = None
    stiffness: float = 1.0
    mass: float = 1.0

    def apply(self, m: mujoco.MjModel, vadr: np.ndarray, act: np.ndarray, skip: set[int]) -> None:
        """Change the compiled model ``m`` in place (bodies in ``skip``, the payload, keep their mass)."""
        bodies = [b for b in range(1, m.nbody) if m.body_mass[b] > 0 and b not in skip]
        k = np.full(len(act), self.stiffness)
        fr = np.ones(len(vadr))
        mass = np.full(len(bodies), self.mass)
        com = np.zeros((len(bodies), 3))
        if self.seed is not None:
            rng = np.random.default_rng([self.seed, 550])
            mass *= rng.uniform(1 - SPREAD, 1 + SPREAD, len(bodies))
            u = rng.normal(size=(len(bodies), 3))
            u *= (rng.uniform(0, 1, len(bodies)) ** (1 / 3) / np.linalg.norm(u, axis=1))[:, None]
            com = u * SPREAD * np.linalg.norm(m.body_ipos[bodies], axis=1)[:, None]
            k *= rng.uniform(1 - SPREAD, 1 + SPREAD, len(act))
            fr *= rng.uniform(*FRICTION_RANGE, len(vadr))
        m.body_mass[bodies] *= mass
        m.body_inertia[bodies] *= mass[:, None]
        m.body_ipos[bodies] += com
        m.actuator_gainprm[act, 0] *= k
        m.actuator_biasprm[act, 1] *= k
        m.dof_frictionloss[vadr] *= fr


MATCHED = Deviation("matched: the model against itself")


def seeded(n: int) -> list[Deviation]:
    """``n`` seeded simulators that differ from the model link by link and joint by joint."""
    return [Deviation(f"seed {k}", seed=k) for k in range(n)]


#: The arm counts as at rest when every joint is slower than this [rad/s] ...
REST_SPEED = 1e-4
#: ... after at least this long [s]; it is given at most REST_LIMIT [s].
REST_MIN, REST_LIMIT = 0.3, 6.0


@dataclass
class ArmAtRest:
    """The MuJoCo arm of the physics world with a rigid payload in the gripper, settled at rest."""

    robot: Robot
    payload: float
    deviation: Deviation = MATCHED

    def __post_init__(self) -> None:
        spec = build_spec(self.robot, Scene([]), SimParameters())
        if self.payload > 0.0:
            body = spec.body(TOOL_FRAME).add_body(name="payload")
            g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[SIZE / 2] * 3, mass=self.payload)
            g.contype = g.conaffinity = 0
        self.model = m = spec.compile()
        # the sag itself, not where the fingers would touch the board: no contacts
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        self.qadr, self.vadr, self.act = arm_indices(m)
        payload = {m.body("payload").id} if self.payload > 0.0 else set()
        self.deviation.apply(m, self.vadr, self.act, payload)  # the payload as modelled (a weighed block)
        self.data = mujoco.MjData(m)
        self.grip = m.actuator(GRIPPER_ACTUATOR).id
        self.fingers = np.array([m.jnt_qposadr[m.joint(n).id] for n in FINGER_JOINTS])
        self.tool = m.body(TOOL_FRAME).id
        self.steps = 0

    def rest(self, q_cmd: np.ndarray, reset: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Command ``q_cmd`` and run until still: the tool position (3,) [m] and the joints (5,) [rad] at rest.

        With ``reset`` the arm starts at ``q_cmd`` at rest; else from where it is.
        """
        m, d = self.model, self.data
        if reset:
            mujoco.mj_resetData(m, d)
            d.qpos[self.qadr] = q_cmd
            d.qpos[self.fingers] = self.robot.opening / 2
            d.ctrl[self.grip] = self.robot.opening / 2
        d.ctrl[self.act] = q_cmd
        t, still, dt = 0.0, 0.0, m.opt.timestep
        while t < REST_LIMIT:
            mujoco.mj_step(m, d, nstep=10)
            t += 10 * dt
            self.steps += 10
            still = still + 10 * dt if np.abs(d.qvel[self.vadr]).max() < REST_SPEED else 0.0
            if t >= REST_MIN and still >= 0.1:
                break
        return d.xpos[self.tool].copy(), d.qpos[self.qadr].copy()


def grid_poses(robot: Robot, quick: bool) -> list[tuple[np.ndarray, np.ndarray]]:
    """Top-down tool poses over the board (block centres on the board and on 1-3 blocks): (position, q)."""
    step = 0.1 if quick else 0.05
    out = []
    for level in range(1 if quick else 4):
        z = SIZE / 2 + level * SIZE
        for x in np.arange(-0.30, 0.30 + 1e-9, step):
            for y in np.arange(-0.15, 0.40 + 1e-9, step):
                r = math.hypot(x, y)
                if not 0.10 <= r <= 0.40 or y < -0.15:
                    continue
                try:
                    q = ik.top_down(robot, (x, y, z), yaw=0.0)[0].q
                except RX200Error:
                    continue
                out.append((np.array([x, y, z]), q))
    return out


def swap_place_poses(robot: Robot) -> list[tuple[np.ndarray, np.ndarray]]:
    """The swap mission's grasp and place poses (each block's centre, top-down, its yaw)."""
    scene = Scene.packaged("swap")
    out = []
    for b in scene.blocks.values():
        p = np.asarray(b.position, dtype=float)
        q = ik.top_down(robot, tuple(p), yaw=float(b.yaw))[0].q
        out.append((p, q))
    return out


def tune_elbow_offset(robot: Robot, mass: float) -> float:
    """The report's constant: the elbow offset [rad] that minimises the mean tool error at rest in MuJoCo
    over the swap mission's poses, carrying its block (``mass``)."""
    arm = ArmAtRest(robot, mass)
    poses = swap_place_poses(robot)

    def err(c: float) -> float:
        e = []
        for p, q in poses:
            cmd = q.copy()
            cmd[2] += c
            e.append(np.linalg.norm(arm.rest(cmd)[0] - p))
        return float(np.mean(e))

    return float(minimize_scalar(err, bounds=(-0.4, 0.4), method="bounded", options={"xatol": 1e-5}).x)


def measured(q: np.ndarray) -> np.ndarray:
    """What the servos report: the joint positions in Present Position's register units of 2 pi / 4096 rad."""
    return np.round(q / servos.POSITION_UNIT) * servos.POSITION_UNIT


def calibration_pairs(robot: Robot, deviation: Deviation) -> tuple[list, list, list]:
    """The calibration routine, on the poses (b)'s constant is tuned on: the swap mission's two block poses,
    once with the gripper empty and once holding the swap mission's block.

    At each, the arm (of the simulator ``deviation`` describes) is commanded the model's compensated pose
    and left to settle; the servos' reported positions (:func:`measured`) are kept with the command and
    the payload the model believes it holds. Returns ``(commands, reported positions, payloads)`` for
    :func:`rx200_opt.dynamics.calibrate`.
    """
    swap_mass = BLOCK_DENSITY * SIZE**3
    q_cmd, q_meas, loads = [], [], []
    for mass in (0.0, swap_mass):
        arm = ArmAtRest(robot, mass, deviation)
        payload = dynamics.Payload.box(SIZE, mass / SIZE**3) if mass > 0 else dynamics.Payload(0.0)
        for _, q in swap_place_poses(robot):
            cmd = dynamics.compensate(robot, q, payload)
            q_cmd.append(cmd)
            q_meas.append(measured(arm.rest(cmd)[1]))
            loads.append(payload)
    return q_cmd, q_meas, loads


def _payload(mass: float) -> dynamics.Payload:
    return dynamics.Payload.box(SIZE, mass / SIZE**3) if mass > 0 else dynamics.Payload(0.0)


def rest_errors(robot: Robot, arm: ArmAtRest, poses, cal, c_elbow: float, keys: str) -> dict[str, np.ndarray]:
    """Tool errors at rest [m] of each method in ``keys`` over the poses the model can hold with the payload.

    a: the wanted pose; b: the report's elbow offset while carrying; c: the model's compensation; k: the
    model calibrated (``cal``); d: c, then one correction by the joint error the servos report.
    """
    payload = _payload(arm.payload)
    errs: dict[str, list] = {k: [] for k in keys}
    held = []
    for i, (p, q) in enumerate(poses):
        try:
            q_c = dynamics.compensate(robot, q, payload)
            q_k = dynamics.compensate(robot, q, payload, stiffness=cal.stiffness)
        except RX200Error:
            continue  # beyond the servos or the joint range with this payload
        held.append(i)
        q_b = q.copy()
        if arm.payload > 0:
            q_b[2] += c_elbow
        q_rest = None
        for key, cmd in (("a", q), ("b", q_b), ("k", q_k), ("c", q_c)):
            if key in keys:
                tool, q_rest = arm.rest(cmd)
                errs[key].append(float(np.linalg.norm(tool - p)))
        if "d" in keys:  # after (c) settled: its reported joint error added once, from where it rests
            tool, _ = arm.rest(q_c + (q - measured(q_rest)), reset=False)
            errs["d"].append(float(np.linalg.norm(tool - p)))
    return {k: np.array(v) for k, v in errs.items()} | {"held": np.array(held, dtype=int)}


def rest_benchmark(robot: Robot, quick: bool, n_sims: int) -> dict:
    """The matched simulator at every payload, then ``n_sims`` seeded ones, each pose with a seeded payload."""
    poses = grid_poses(robot, quick)
    swap_mass = BLOCK_DENSITY * SIZE**3
    t0 = time.perf_counter()
    c_elbow = tune_elbow_offset(robot, swap_mass)
    cal = dynamics.calibrate(robot, *calibration_pairs(robot, MATCHED))
    matched = {mass: rest_errors(robot, ArmAtRest(robot, mass), poses, cal, c_elbow, "abckd") for mass in PAYLOADS}
    sims = {}
    for dev in seeded(n_sims):
        cal_k = dynamics.calibrate(robot, *calibration_pairs(robot, dev))
        pick = np.random.default_rng([dev.seed, 27]).integers(0, len(PAYLOADS), len(poses))
        parts = []
        for j, mass in enumerate(PAYLOADS):
            idx = np.flatnonzero(pick == j)
            sub = [poses[i] for i in idx]
            e = rest_errors(robot, ArmAtRest(robot, mass, dev), sub, cal_k, c_elbow, "abck")
            parts.append(e | {"held": idx[e["held"]]})
        sims[dev.name] = {k: np.concatenate([e[k] for e in parts]) for k in parts[0]} | {"cal": cal_k}
        print(f"  {dev.name}: calibrated p95 {np.percentile(sims[dev.name]['k'], 95) * 1e3:.2f} mm", flush=True)
    return {"poses": np.array([p for p, _ in poses]), "matched": matched, "sims": sims, "c_elbow": c_elbow,
            "swap_mass": swap_mass, "cal": cal, "seconds": time.perf_counter() - t0}  # fmt: skip


def check_geometry(robot: Robot) -> float:
    """Largest tool-position difference [m] between MuJoCo and Pinocchio with gravity off (the same arm)."""
    arm = ArmAtRest(robot, 0.0)
    arm.model.opt.gravity[:] = 0.0
    worst = 0.0
    for q in robot.random_configurations(50, 7) * 0.8:
        p, _ = arm.rest(q)
        worst = max(worst, float(np.linalg.norm(p - robot.fk(q)[:3, 3])))
    return worst


def dead_band_at_tool(robot: Robot, poses) -> float:
    """The largest tool displacement [m] the friction dead bands (friction / stiffness) allow, over the poses."""
    band = np.array([s.frictionloss / s.stiffness for s in servos.arm_servos()])
    worst = 0.0
    for _, q in poses:
        J = robot.jacobian(q)[:3]
        worst = max(worst, float(np.abs(J).dot(band).max()), float(np.linalg.norm(np.abs(J) @ band)))
    return worst


def plot_rest(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xy = res["poses"]
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.2), constrained_layout=True)
    fig.suptitle("Tool error at rest in MuJoCo, block centres on the board (top-down)")
    first = next(iter(res["sims"]))
    panels = ((res["matched"][PAYLOADS[-1]], "a", "matched, 150 g: no compensation"),
              (res["matched"][PAYLOADS[-1]], "c", "matched, 150 g: the model's compensation"),
              (res["sims"][first], "k", f"simulator {first} (payloads seeded):\nthe model calibrated"))  # fmt: skip
    vmax = float(res["matched"][PAYLOADS[-1]]["a"].max() * 1e3)
    for ax, (row, key, title) in zip(axes, panels, strict=True):
        held = row["held"]
        level0 = np.abs(xy[held, 2] - SIZE / 2) < 1e-9
        e = row[key][level0] * 1e3
        sc = ax.scatter(xy[held][level0, 0], xy[held][level0, 1], c=e, s=90, cmap="viridis", vmin=0.0,
                        vmax=vmax if key == "a" else max(float(e.max()), 1e-3), marker="s")  # fmt: skip
        fig.colorbar(sc, ax=ax, label="tool error at rest [mm]")
        ax.set_title(f"{title} (max {e.max():.2f} mm)")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal")
        ax.plot(0, 0, "k+", ms=12)
    fig.savefig(path, dpi=110)
    plt.close(fig)


METHODS = {"a": "(a) none", "b": "(b) elbow offset", "c": "(c) model, uncalibrated", "k": "(c) model, calibrated",
           "d": "(d) model + one measured correction"}  # fmt: skip


def matched_table(res: dict) -> list[str]:
    lines = ["| payload [g] | poses held | " + " | ".join(f"{METHODS[k]}: median / max [mm]" for k in "abckd") + " |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for mass, row in res["matched"].items():
        cells = [f"{np.median(row[k]) * 1e3:.2f} / {row[k].max() * 1e3:.2f}" for k in "abckd"]
        lines.append(f"| {mass * 1e3:.0f} | {len(row['held'])} | " + " | ".join(cells) + " |")
    return lines


def seeded_summary(res: dict) -> tuple[list[str], dict[str, float]]:
    """Pooled over every seeded simulator and pose: median, p95, worst per method; the goals' figures."""
    pooled = {k: np.concatenate([s[k] for s in res["sims"].values()]) for k in "abck"}
    p95 = {k: float(np.percentile(v, 95)) for k, v in pooled.items()}
    lines = [
        "| method | median [mm] | p95 [mm] | worst [mm] | (a)'s p95 / this p95 | median over poses of (a) / this |",
        "|---|---|---|---|---|---|",
    ]
    for k, v in pooled.items():
        per_pose = np.median(pooled["a"] / np.maximum(v, 1e-9))
        lines.append(f"| {METHODS[k]} | {np.median(v) * 1e3:.2f} | {p95[k] * 1e3:.2f} | {v.max() * 1e3:.2f} | "
                     f"{p95['a'] / p95[k]:.1f}x | {per_pose:.1f}x |")  # fmt: skip
    goals = {"p95": p95["k"], "ratio": p95["a"] / p95["k"], "n": len(pooled["a"])}
    return lines, goals


def per_simulator_table(res: dict) -> list[str]:
    lines = ["| simulator | poses held | (a) p95 [mm] | (c) uncalibrated p95 | (c) calibrated: p95 / worst | "
             "fitted compliance scale per joint | fit residual [mrad] |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, s in res["sims"].items():
        cal = s["cal"]
        lines.append(f"| {name} | {len(s['held'])} | {np.percentile(s['a'], 95) * 1e3:.2f} | "
                     f"{np.percentile(s['c'], 95) * 1e3:.2f} | {np.percentile(s['k'], 95) * 1e3:.2f} / "
                     f"{s['k'].max() * 1e3:.2f} | " + ", ".join(f"{x:.2f}" for x in cal.scale)
                     + f" | {cal.residual * 1e3:.2f} |")  # fmt: skip
    return lines


def dense_check(robot: Robot, motion, period: float = 1e-3) -> tuple[np.ndarray, float]:
    """Peak |torque| / limit per joint (5,) and the column's peak a_h / bound over a motion, every ``period``.

    Independent of the timing stage's own samples (knots and every 10 ms per segment): a 1 ms grid over the
    whole trajectory, with the payload and column the controller believed it carried.
    """
    payload, column = motion.load
    dyn = dynamics.DynamicLimits.of(robot, payload, column)
    traj = motion.trajectory
    t = np.append(np.arange(0.0, traj.duration, period), traj.duration)
    Q, QD, QDD = traj.sample(t)[:3]
    frac = np.abs(dyn.torques(Q, QD, QDD)).max(axis=0) / dyn.torque_limit
    col = 0.0
    if column is not None:
        a_h, bound = dyn.column_excess(dyn.rider_acceleration(Q, QD, QDD))
        col = float(np.max(a_h / np.maximum(bound, 1e-12)))
    return frac, col


def torque_benchmark(robot: Robot, tasks: tuple[int, ...], seeds: tuple[int, ...]) -> dict:
    """Tasks run twice in the kinematic world, timed without and with the servos' torque limits (same seeds)."""
    from rx200_opt.tasks.missions import run_task
    from rx200_opt.timing import Limits

    out: dict = {}
    for task in tasks:
        for seed in seeds:
            for aware in (False, True):
                limits = Limits.default(robot) if aware else Limits.default(robot, payload=None)
                r = run_task(task, seed=seed, robot=robot, world="kinematic", limits=limits,
                             blocks=task5_blocks() if task == 5 else 4)  # fmt: skip
                fr = np.zeros(5)
                col, over, n_col, carrying = 0.0, 0, 0, 0
                for m in r.motions:
                    f, c = dense_check(robot, m)
                    fr = np.maximum(fr, f)
                    over += bool(f.max() > 1.0 or c > 1.0)
                    carrying += m.payload > 0
                    if m.load[1] is not None:
                        n_col += 1
                        col = max(col, c)
                if aware:
                    out[(task, seed, "heavy")] = heavy_retiming(robot, r.motions)
                out[(task, seed, aware)] = {
                    "success": r.success, "motion_time": r.motion_time, "fractions": fr, "column": col,
                    "over": over, "motions": len(r.motions), "carrying": carrying, "column_motions": n_col,
                    "max_torque_fraction": r.max_torque_fraction,
                }  # fmt: skip
    return out


def task5_blocks() -> int:
    """Task 5's block count as the command line picks it: the report's strategy (a lifted column) where it applies."""
    from rx200_opt.tasks.reach import lift_strategy, tallest_tower

    lift = lift_strategy()
    return lift.blocks if lift is not None else tallest_tower().blocks


#: The working payload the carrying motions are re-timed with [kg] (the RX-200's specification).
HEAVY = 0.15


def heavy_retiming(robot: Robot, motions) -> dict:
    """The run's carrying motions re-timed (limits only, no collision checks) with the 150 g working payload.

    Each motion's own path (its waypoints, blended as the tasks time them) is timed twice, with the kinematic
    limits only and with the torque limits for a 150 g box at the tool point; both are then checked on a
    1 ms grid with that payload.
    """
    from rx200_opt import time_path
    from rx200_opt.timing import Limits

    free, held = Limits.default(robot, payload=None), Limits.default(robot, payload=HEAVY)
    payload = dynamics.Payload.box(SIZE, HEAVY / SIZE**3)
    held = held.with_payload(payload)
    dyn = held.dynamics
    t_free = t_held = 0.0
    fr = {False: np.zeros(5), True: np.zeros(5)}
    over = {False: 0, True: 0}
    n = 0
    for m in motions:
        if m.payload <= 0.0 or len(m.trajectory.waypoints) < 2:
            continue
        W = m.trajectory.stats.get("path_waypoints", m.trajectory.waypoints)
        a = time_path(W, free, method="blended")
        b = time_path(W, held, method="blended")
        n += 1
        t_free += a.duration
        t_held += b.duration
        for key, tr in ((False, a), (True, b)):
            t = np.append(np.arange(0.0, tr.duration, 1e-3), tr.duration)
            Q, QD, QDD = tr.sample(t)[:3]
            f = np.abs(dyn.torques(Q, QD, QDD)).max(axis=0) / dyn.torque_limit
            fr[key] = np.maximum(fr[key], f)
            over[key] += bool(f.max() > 1.0)
    return {"n": n, "t_free": t_free, "t_held": t_held, "fractions": fr, "over": over}


def torque_tables(res: dict, tasks, seeds) -> list[str]:
    names = ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")
    lines = [
        "| task | timing | runs ok | motions (carrying) | motions over a limit | peak |torque| / limit: "
        + ", ".join(names)
        + " | column riders: peak a_h / limit | motion time [s], median |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for task in tasks:
        for aware in (False, True):
            rows = [res[(task, s, aware)] for s in seeds]
            fr = np.max([r["fractions"] for r in rows], axis=0)
            cols = [r["column"] for r in rows if r["column_motions"]]
            label = "torque limits" if aware else "kinematic only"
            lines.append(
                f"| {task} | {label} | {sum(r['success'] for r in rows)}/{len(rows)} | "
                f"{sum(r['motions'] for r in rows)} ({sum(r['carrying'] for r in rows)}) | "
                f"{sum(r['over'] for r in rows)} | "
                + ", ".join(f"{x:.2f}" for x in fr)
                + " | "
                + (f"{max(cols):.2f}" if cols else "-")
                + f" | {np.median([r['motion_time'] for r in rows]):.2f} |"
            )
        ratios = [res[(task, s, True)]["motion_time"] / res[(task, s, False)]["motion_time"] for s in seeds]
        lines.append(f"| {task} | cost | | | | | | {np.median(ratios):.3f}x median ({min(ratios):.3f}-"
                     f"{max(ratios):.3f}x) |")  # fmt: skip
    lines += [
        "",
        f"The same runs' carrying motions re-timed with the working payload, {HEAVY * 1e3:.0f} g "
        f"(a {SIZE * 1e3:.0f} mm "
        "box at the tool point), each on its own path with the blended method, limits only (no collision "
        "checks), checked on a 1 ms grid with that payload:",
        "",
        "| task | carrying motions | timing | motions over a limit | peak |torque| / limit: "
        + ", ".join(names)
        + " | their motion time [s] |",
        "|---|---|---|---|---|---|",
    ]
    for task in tasks:
        hs = [res[(task, s, "heavy")] for s in seeds]
        n = sum(h["n"] for h in hs)
        for aware in (False, True):
            fr = np.max([h["fractions"][aware] for h in hs], axis=0)
            t = sum(h["t_held" if aware else "t_free"] for h in hs)
            lines.append(f"| {task} | {n} | {'torque limits' if aware else 'kinematic only'} | "
                         f"{sum(h['over'][aware] for h in hs)} | " + ", ".join(f"{x:.2f}" for x in fr)
                         + f" | {t:.2f} |")  # fmt: skip
        t0, t1 = sum(h["t_free"] for h in hs), sum(h["t_held"] for h in hs)
        lines.append(f"| {task} | | cost | | | {t1 / max(t0, 1e-12):.3f}x |")
    return lines


#: The MuJoCo task runs side by side: (name, compensation, servo stiffness scale of the simulated arm, guard units
#: or None for the report's 200, whether the model is calibrated on the simulated arm first).
TASK_WORLDS = (("compensation on", True, 1.0, None, False), ("compensation off", False, 1.0, None, False),
               ("on, servos 20 % softer than the model", True, 0.8, None, False),
               ("on, servos 20 % softer, model calibrated on them", True, 0.8, None, True),
               ("on, guard at 50 current units (not the report's 200)", True, 1.0, 50.0, False))  # fmt: skip

#: What the placement table keeps of a task run.
RUN_FIELDS = ("success", "placement_error_mean", "placement_error_max", "dropped", "knocked_over",
              "max_tracking_error", "max_torque_fraction", "motion_time")  # fmt: skip


#: What the controller sees the blocks with in the placement runs: the oracle detector without noise, so that
#: the placement errors are the sag's and the compensation's alone (the camera, the default in MuJoCo, adds its
#: own: ``benchmarks/results/tasks.md``).
TASK_PERCEPTION = "oracle"


def _task_run(task: int, seed: int, params: SimParameters) -> dict:
    from rx200_opt.tasks.missions import run_task

    r = run_task(task, seed=seed, world="mujoco", params=params, perception=TASK_PERCEPTION)
    return {f: getattr(r, f) for f in RUN_FIELDS}


def task_benchmark(tasks: tuple[int, ...], seeds: tuple[int, ...], jobs: int = 1) -> dict:
    """Tasks in MuJoCo (level 1, no detector noise), with the compensation on and off, same seeds.

    The calibrated world's model is fitted first by the calibration routine (:func:`calibration_pairs`) on an
    arm with that world's servos.
    """
    from concurrent.futures import ProcessPoolExecutor
    from types import SimpleNamespace

    robot = Robot()
    out, cases = {}, []
    for name, comp, ks, guard, calibrated in TASK_WORLDS:
        params = SimParameters(compensation=comp, stiffness_scale=ks)
        if guard is not None:
            params = params.with_(guard_units=guard)
        if calibrated:
            cal = dynamics.calibrate(robot, *calibration_pairs(robot, Deviation("uniform", stiffness=ks)))
            params = params.with_(model_stiffness=tuple(cal.stiffness))
        cases += [(name, task, seed, params) for task in tasks for seed in seeds]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {(n, t, s): pool.submit(_task_run, t, s, p) for n, t, s, p in cases}
        for key, f in futures.items():
            out[key] = SimpleNamespace(**f.result())
    return out


def task_tables(res: dict, tasks, seeds) -> list[str]:
    lines = [
        "| world | task | success | placement error mean / max [mm] (mean over runs of the run's mean; max of maxes) "
        "| dropped | knocked over | max tracking error [rad] | peak torque / limit | motion time [s], median |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, *_ in TASK_WORLDS:
        means, maxes = [], []
        for task in tasks:
            rs = [res[(name, task, s)] for s in seeds]
            m = [r.placement_error_mean for r in rs if math.isfinite(r.placement_error_mean)]
            x = [r.placement_error_max for r in rs if math.isfinite(r.placement_error_max)]
            means += m
            maxes += x
            lines.append(
                f"| {name} | {task} | {sum(r.success for r in rs)}/{len(rs)} | "
                f"{np.mean(m) * 1e3:.2f} / {np.max(x) * 1e3:.2f} | {sum(len(r.dropped) for r in rs)} | "
                f"{sum(len(r.knocked_over) for r in rs)} | {max(r.max_tracking_error for r in rs):.3f} | "
                f"{np.nanmax([r.max_torque_fraction for r in rs]):.2f} | {np.median([r.motion_time for r in rs]):.2f} |"
            )
        lines.append(f"| {name} | all | | **{np.mean(means) * 1e3:.2f}** / {np.max(maxes) * 1e3:.2f} | | | | | |")
    return lines


def torque_section(robot: Robot, quick: bool) -> list[str]:
    """The torques of the task motions in the kinematic world (see the section's text)."""
    tasks, seeds = (1, 2, 3, 4, 5), tuple(range(2 if quick else 5))
    t0 = time.perf_counter()
    res = torque_benchmark(robot, tasks, seeds)
    return [
        "",
        "## Torques of the task motions",
        "",
        f"Tasks {', '.join(map(str, tasks))}, seeds {', '.join(map(str, seeds))}, in the kinematic world (the "
        "same motions as in MuJoCo, deterministic and fast), each run twice: timed with the kinematic limits "
        "only, and with the servos' torque limits and the carried load (the default). Every motion is checked "
        "here on its own 1 ms grid (not the timing stage's samples), with the payload and column the "
        "controller believed it carried: a motion is over a limit where a joint's torque exceeds its servos' "
        "stall torque, or a column's riders accelerate beyond what holds them (`dynamics.Column`). Torque: "
        "rigid body with the payload, rotor inertia, back-EMF (torque-speed line) and friction, from the "
        "servo table.",
        "",
        *torque_tables(res, tasks, seeds),
        "",
        part_time(t0),
    ]


def task_section(args: argparse.Namespace) -> list[str]:
    """Placement errors of tasks 1-4 in MuJoCo, the compensation on and off (see the section's text)."""
    tasks = (1, 2, 3, 4)
    seeds = tuple(range(args.seeds if args.seeds is not None else 2 if args.quick else 5))
    t0 = time.perf_counter()
    res = task_benchmark(tasks, seeds, args.jobs)
    return [
        "",
        "## Placement errors in MuJoCo, compensation on and off",
        "",
        f"Tasks {', '.join(map(str, tasks))}, seeds {', '.join(map(str, seeds))}, level 1, the oracle detector "
        "without noise (the sag's and the compensation's errors apart from the camera's), in the MuJoCo world "
        f"(`run_task(world='mujoco', perception='{TASK_PERCEPTION}')`), side by side on the same seeds: the "
        "compensation on (default), off (`--no-compensation`), on against simulated servos 20 % softer than the "
        "model it uses, the same with the model calibrated on those servos first (the rest part's "
        "calibration routine, `SimParameters(model_stiffness=dynamics.calibrate(...).stiffness)`; the "
        "routine's own motions are not in the task's time), and on with the guarded place stopping at 50 "
        "units of the elbow's current above its start instead of the report's 200 "
        "(`SimParameters(guard_units=50)`). Every row but the last keeps the report's 200-unit rule; the "
        "guarded descent presses the block straight down past the expected contact "
        "(`dynamics.press_offset`). Placement error: the distance in x, y of each placed block's centre "
        "from where the state machine put it, at the end (the task's own figure). Motion time: the played "
        f"motions' total, median over the seeds. {args.jobs} process(es).",
        "",
        *task_tables(res, tasks, seeds),
        "",
        part_time(t0),
    ]


MEASURES = ("benchmarks/dynamics.py", "rx200_opt/dynamics.py", "rx200_opt/servos.py", "rx200_opt/sim",
            "rx200_opt/urdf", "rx200_opt/ik.py", "rx200_opt/robot.py", "rx200_opt/tasks",
            "rx200_opt/timing")  # fmt: skip
"""The code these figures depend on (``rx200-opt bench stale``)."""


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a coarse grid, fewer seeds (a smoke run)")
    ap.add_argument("--parts", default="rest,torques,tasks", help="comma-separated: rest, torques, tasks")
    ap.add_argument("--seeds", type=int, default=None, help="seeds of the MuJoCo task part (default 5; 2 quick)")
    ap.add_argument("--jobs", type=int, default=1, help="processes for the MuJoCo task part")
    ap.add_argument("--sims", type=int, default=20, help="seeded simulators of the rest part (default 20)")
    ap.add_argument("--out", type=Path, default=RESULTS / "dynamics.md", help="results file")
    args = ap.parse_args(argv)
    run = capture(MEASURES)
    parts = set(args.parts.split(","))
    robot = Robot()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    out = ["# Dynamics: gravity sag and its compensation, torques of the task motions", "",
           f"MuJoCo {mujoco.__version__}. Sections this run produced: {', '.join(sorted(parts))}; a section "
           "another run produced says so."]  # fmt: skip
    if "rest" in parts:
        out += rest_section(robot, args.quick, args.sims, args.out.parent)
    if "torques" in parts:
        out += torque_section(robot, args.quick)
    if "tasks" in parts:
        out += task_section(args)
    text = header(run) + merge_sections(args.out, "\n".join(out))
    args.out.write_text(text)
    print(text)


def merge_sections(path: Path, new: str) -> str:
    """``new``, with the ``## `` sections of the existing file that this run did not produce kept (a partial run)."""
    if not path.exists():
        return new

    def sections(text: str) -> tuple[str, dict[str, str]]:
        head, *parts = text.split("\n## ")
        return head, {p.split("\n", 1)[0]: "## " + p for p in parts}

    _, old = sections(path.read_text())
    head, fresh = sections(new)
    kept = "*Kept from an earlier run of this program: not re-run at the commit above.*"
    old = {k: v if kept in v else v.replace("\n", f"\n\n{kept}\n", 1) for k, v in old.items()}
    order = ["At rest, in MuJoCo", "Torques of the task motions", "Placement errors in MuJoCo, compensation on and off"]
    merged = {**{k: v for k, v in old.items() if k in order}, **fresh}
    body = [merged[k].rstrip("\n") for k in order if k in merged]
    return head.rstrip("\n") + "\n\n" + "\n\n".join(body) + "\n"


def rest_section(robot: Robot, quick: bool, n_sims: int, out_dir: Path = RESULTS) -> list[str]:
    geo = check_geometry(robot)
    res = rest_benchmark(robot, quick, n_sims)
    poses = grid_poses(robot, quick)
    band = dead_band_at_tool(robot, poses)
    plot_rest(res, out_dir / "dynamics_rest.png")
    summary, g = seeded_summary(res)
    met = {True: "met", False: "**not met**"}
    return [
        "", "## At rest, in MuJoCo", "",
        f"{len(poses)} top-down poses (block centres at x, y every {0.1 if quick else 0.05:.2f} m, 0.10-0.40 m "
        f"from the waist axis, on the board{'' if quick else ' and on 1-3 blocks'}); payloads "
        f"{', '.join(f'{m * 1e3:.0f}' for m in PAYLOADS)} g as a rigid {SIZE * 1e3:.0f} mm box at the tool point. "
        "A pose counts where the project's model can hold it with the payload (else `compensate` raises, and "
        "the pose is left out for every method). The arm starts at its command at rest and sags onto its "
        f"resting pose; at rest: every joint under {REST_SPEED:g} rad/s for 0.1 s. The tool position is read "
        f"from MuJoCo's `ee_grasp` body (with gravity off, MuJoCo and Pinocchio agree on it to {geo * 1e3:.1e} "
        "mm). Contacts are off (the sag, not the fingertips on the board).",
        "",
        f"Methods: (a) the wanted pose; (b) the report's fixed offset on the elbow while a block is carried, "
        f"{res['c_elbow']:+.4f} rad, tuned in the matched simulator on the swap mission's two block poses with "
        f"its {res['swap_mass'] * 1e3:.0f} g block; (c) the project's model as pure feed-forward "
        "(`dynamics.compensate`: the URDF's inertials, the servo table's stiffness), uncalibrated, and "
        "calibrated by a routine a lab script can run (`calibration_pairs`): at the swap mission's two block "
        "poses, empty and holding its block, command the compensated pose, let it settle, read the servos' "
        "Present Position (register units of 2 pi / 4096 rad); `dynamics.calibrate` fits one compliance scale "
        "per joint to those 4 readings, and the calibrated model commands every pose, nothing else measured; "
        "(d) (matched only) (c), then the joint error the servos report added to the command once.",
        "", "### Goals (seeded simulators, calibrated model)", "",
        "| goal | measured | target | |", "|---|---|---|---|",
        f"| p95 tool error after calibration, over {g['n']} (simulator, pose) cases | {g['p95'] * 1e3:.2f} mm "
        f"| <= 3 mm | {met[g['p95'] <= 3e-3]} |",
        f"| (a)'s p95 / the calibrated model's p95 | {g['ratio']:.1f}x | >= 5x | {met[g['ratio'] >= 5]} |",
        "", f"### {n_sims} seeded simulators that differ from the model as a real arm does", "",
        f"Each simulator (seed k) draws, independently: every link's mass and inertia x U({1 - SPREAD:.1f}, "
        f"{1 + SPREAD:.1f}) and its centre of mass moved by up to {SPREAD:.0%} of its distance from the link's "
        f"origin; every joint's servo stiffness x U({1 - SPREAD:.1f}, {1 + SPREAD:.1f}); every joint's friction "
        f"x U{FRICTION_RANGE} of the servo table's estimate, so each joint's dead band (friction / stiffness, "
        "within which the servo holds any position) differs too. The payload is as modelled (a weighed block). "
        "Each pose gets one payload of the four, drawn per simulator; the calibration is fitted per simulator.",
        "", "Pooled over every simulator and pose:", "", *summary,
        "", "Per simulator:", "", *per_simulator_table(res),
        "", "### Matched: the model against itself", "",
        "The simulator built from the same URDF and servo table as the model (nothing differs): what is left "
        "is the model's own approximations and the friction's dead band.", "", *matched_table(res),
        "",
        f"The joints' friction leaves a dead band of friction / stiffness (1-2 mrad per joint with the table's "
        f"figures) in which the arm rests anywhere: at these poses up to {band * 1e3:.2f} mm at the tool in the "
        "matched simulator, more where a seeded simulator's friction is higher. That bounds every method's "
        "accuracy at rest, the model's included.",
        "", "![tool error at rest over the workspace, before and after](dynamics_rest.png)", "",
        part_time(time.perf_counter() - res["seconds"]),
    ]  # fmt: skip


def part_time(t0: float) -> str:
    load = os.getloadavg()
    return (f"Run time of this part: {time.perf_counter() - t0:.0f} s; load average {load[0]:.2f} / {load[1]:.2f} / "
            f"{load[2]:.2f} at its end (the 2-core machine is shared by other jobs).")  # fmt: skip


if __name__ == "__main__":
    main()
