"""Hardware benchmark: the Dynamixel driver over the emulated bus (the real dynamixel_sdk on a pseudo-terminal).

Three parts, each run on its own (``--part``) and kept as JSON beside the results file, so that they can run
in parallel and be merged (``--report`` writes ``benchmarks/results/hardware.md`` from what is there):

- ``stream``: a 60 s trajectory through joint waypoints (seeded, inside the limits, timed by ``time_path``)
  streamed at 100 Hz by ``DynamixelWorld.execute`` over the emulated bus, and by the direct MuJoCo world
  (``MujocoWorld.execute``, the same compensation) on the same trajectory: ticks on their deadline (the write
  and the read of a tick done before the next tick's deadline), the read+write cycle's median and p95, bus
  errors, and the tracking error of each (the largest and the RMS |measured - wanted| joint error at a
  control sample, one sample late, as both worlds define it).
- ``tasks``: tasks 1-4 at level 2 on seeds 0-9 and task 5 on seed 0, in the direct MuJoCo world and over the
  bus (``world="dynamixel"``, the emulator), side by side; success and placement errors of each.
- ``faults``: for each kind of fault, 1,000 injected while a stream plays: dropped replies and corrupted CRCs
  (each must be retried without the caller seeing it, or end in a typed error), and episodes of a servo that
  stops answering, an overload that turns a servo's torque off, and a low supply voltage (each a typed
  error). After every error the emulator's registers are checked by code that shares nothing with the driver:
  every servo's torque off, or its Goal Position the position the driver last read (held), never a goal of
  the stream after the error; a call that takes longer than :data:`HANG` is a hang. The run record is saved
  after every error and read back.

The emulator runs in this process, in wall-clock time, as a real arm would: the machine's load delays the
stream (the results header records it).

    python benchmarks/hardware.py --part stream|tasks|faults [--quick]
    python benchmarks/hardware.py --report
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from rx200_opt import CollisionChecker, Robot, Scene, time_path
from rx200_opt.bench.provenance import capture, header
from rx200_opt.errors import CommunicationError, HardwareError, RX200Error, ServoFaultError
from rx200_opt.hardware import DynamixelBus
from rx200_opt.hardware.arm import RX200Arm
from rx200_opt.hardware.emulator import Emulator
from rx200_opt.hardware.layout import ARM_IDS, to_radians
from rx200_opt.hardware.stream_record import StreamRecord
from rx200_opt.run_record import RunRecorder
from rx200_opt.sim.worlds import make_world
from rx200_opt.tasks.missions import run_task
from rx200_opt.tasks.options import TaskOptions

RESULTS = Path(__file__).resolve().parent / "results"
MEASURES = ("benchmarks/hardware.py", "rx200_opt/hardware", "rx200_opt/sim", "rx200_opt/tasks")

#: The adapter latency in the read timeout [s] (the SDK's default: the emulator shares a loaded machine).
LATENCY = 0.016

#: A call that takes longer than this is counted as a hang [s].
HANG = 5.0

#: The (task, seed) pairs run by hand while the dynamixel world was developed (reported apart from fresh ones).
DEVELOPMENT_SEEDS = ((1, 0), (2, 1))

#: The fault kinds and what each injects.
KINDS = ("drop", "crc", "silent", "overload", "voltage")


# --------------------------------------------------------------------------- stream
def long_trajectory(robot: Robot, seconds: float, seed: int):
    """A seeded trajectory through random waypoints in the middle of the joint ranges, about ``seconds`` long."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower, robot.upper
    mid, span = (lo + hi) / 2, (hi - lo) / 2
    W = [np.zeros(5)]
    traj = None
    while traj is None or traj.duration < seconds:
        W.append(
            np.clip(mid + rng.uniform(-0.35, 0.35, 5) * span, lo + 0.2, hi - 0.2) * np.array([1, 0.4, 0.5, 0.5, 1])
        )
        traj = time_path(np.array([*W, np.zeros(5)]), method="rest", robot=robot)
    return traj


def tracking(traj, t: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    """Largest and RMS |measured - wanted at the measurement's own time| over the joints and samples [rad]."""
    want = np.asarray(traj.sample(np.clip(t, 0.0, traj.duration))[0]).reshape(len(t), -1)
    e = np.abs(q - want).max(axis=1)
    return float(e.max()), float(np.sqrt(np.mean(e**2)))


def bus_samples(rec: StreamRecord, n_cmd: int, n_state: int, n: int, rate: float):
    """The bus's readings at the direct world's instants: ticks 1..n of the stream, on the trajectory's clock.

    The direct world measures after each control period, at 1/rate .. n/rate; the bus reads at each tick,
    the reading of the tick that sends sample k (its time the instant the read reached the servos)
    describing the arm after the goal of the tick before. Its trajectory time is k/rate plus the time from
    that tick's Sync Write to the reading: a stream resumed after a host stall goes on with the sample after
    the last one sent, later on the wall clock. The reading before the stream and those of the hold after it
    are left out.

    Returns:
        Trajectory times [s], joint positions (m, 5) [rad], and each reading's time after its tick's write [s].
    """
    tc = np.array(rec.command_time[n_cmd:])
    ks = np.array(rec.command_sample[n_cmd:])
    ts = np.array(rec.state_time[n_state:])
    q = to_radians(np.array(rec.positions[n_state:])[:, [0, 1, 3, 4, 5]])
    tick = np.searchsorted(tc, ts, side="right") - 1  # the tick each reading belongs to (-1: before the stream)
    ok = tick >= 0
    after = ts[ok] - tc[tick[ok]]
    t = ks[tick[ok]] / rate + after
    keep = (ks[tick[ok]] >= 1) & (ks[tick[ok]] <= n)
    return t[keep], q[ok][keep], after[keep]


def stream_part(quick: bool) -> dict:
    robot = Robot()
    traj = long_trajectory(robot, 10.0 if quick else 60.0, seed=0)
    out = {"duration": traj.duration}
    direct = make_world("mujoco", CollisionChecker(robot, Scene([])))
    direct.recorder = RunRecorder(Scene([]), direct.q, world="mujoco", rate=100.0)
    t0 = time.perf_counter()
    direct.execute(traj, label="stream")
    wall = time.perf_counter() - t0
    m = direct.recorder.record.motions[-1]
    out["mujoco"] = dict(zip(("max", "rms"), tracking(traj, m.times + 1.0 / direct.rate, m.q), strict=True), wall=wall,
                         samples=len(m.times))  # fmt: skip
    bus = make_world("dynamixel", CollisionChecker(robot, Scene([])))
    rec = bus.arm.record
    n_cmd, n_state = len(rec.command_time), len(rec.state_time)
    t0 = time.perf_counter()
    bus.execute(traj, label="stream")
    wall = time.perf_counter() - t0
    t, q, after = bus_samples(rec, n_cmd, n_state, len(m.times), bus.rate)
    on_time = after < 1e-3
    c = np.concatenate(bus.cycle_times)
    out["dynamixel"] = dict(zip(("max", "rms"), tracking(traj, t, q), strict=True), wall=wall, samples=len(t),
                            ticks=len(c), missed=bus.deadline_misses, cycle_median=float(np.median(c)),
                            cycle_p95=float(np.percentile(c, 95)), bus_errors=bus.bus_errors,
                            watchdog_stops=bus.arm.watchdog_stops, emulator_waits=bus.emulator.counts["waits"],
                            emulator_late=bus.emulator.counts["late_wakeups"],
                            read_after_p99=float(np.percentile(after, 99)), on_time=int(on_time.sum()),
                            on_time_max=tracking(traj, t[on_time], q[on_time])[0])  # fmt: skip
    bus.close()
    return out


# --------------------------------------------------------------------------- tasks
def tasks_part(quick: bool, tasks: tuple[int, ...], perception: str, seeds: range) -> dict:
    seeds = range(1) if quick else seeds
    rows = []
    cases = [(t, s, 2) for s in seeds for t in tasks if t != 5] + ([(5, 0, 2)] if 5 in tasks and not quick else [])
    for task, seed, level in cases:
        for kind in ("mujoco", "dynamixel"):
            t0 = time.perf_counter()
            try:
                blocks = TaskOptions().scene_blocks(task)
                r = run_task(task, seed=seed, level=level, world=kind, blocks=blocks, perception=perception)
                row = {"success": bool(r.success), "placement": r.placement_error_mean, "motion": r.motion_time,
                       "misses": r.deadline_misses, "bus_errors": r.bus_errors, "cycle": r.cycle_time_median,
                       "failures": [f.reason for f in r.failures][:3]}  # fmt: skip
            except RX200Error as exc:
                row = {"success": False, "error": f"{type(exc).__name__}: {exc}"}
            row.update(task=task, seed=seed, world=kind, wall=time.perf_counter() - t0, perception=perception)
            rows.append(row)
            print(json.dumps(row), flush=True)
    return {"rows": rows}


# --------------------------------------------------------------------------- faults
def check_safe(em: Emulator, held: dict[int, int], before: dict[int, float] | None = None) -> bool:
    """The emulator's registers after an error: every arm servo torqued off, stopped by its watchdog, holding
    where it was read last, or (``before``: each servo's goal before the stream) holding the goal it had
    before the stream (a servo that stopped answering before it took any of the stream's goals)."""
    snap = em.snapshot()
    for i in ARM_IDS:
        s = snap[i]
        kept = before is not None and s["goal"] == before[i]
        if s["torque"] and s["watchdog"] >= 0 and abs(s["goal"] - held[i]) > 0.5 and not kept:
            return False
    return True


def fresh_arm(em: Emulator) -> RX200Arm:
    arm = RX200Arm(DynamixelBus(em.port, latency=LATENCY, retries=5), safe_state="hold").connect()
    arm.configure()
    arm.torque(True)
    return arm


def recover(em: Emulator, arm: RX200Arm) -> int:
    """:func:`recover_once` until it goes through (the loaded machine may time a read out); the tries it took."""
    for attempt in range(1, 6):
        try:
            recover_once(em, arm)
            return attempt
        except CommunicationError:
            time.sleep(0.1)
    raise RuntimeError("the emulator could not be set up again in 5 tries")


def recover_once(em: Emulator, arm: RX200Arm) -> None:
    """Undo the fault, reboot what stopped (``RX200Arm.reboot`` sets its RAM up again), torque on.

    The operator's part after a fault.
    """
    em.repair()
    time.sleep(0.02)
    snap = em.snapshot()
    for i in range(1, 8):
        if snap[i]["torque"] == 0 or snap[i]["watchdog"] < 0:
            arm.reboot(i)
    arm.torque(True)


def probabilistic(kind: str, target: int) -> dict:
    """Dropped replies or corrupted CRCs at 5 % of the replies during streams, until ``target`` were injected."""
    with Emulator(q0=np.zeros(5), hold=True, seed=1) as em:
        arm = fresh_arm(em)
        em.inject(f"{kind}=0.05")
        errors: dict[str, int] = {}
        unsafe = hangs = streams = 0
        while em.counts[kind] < target:
            Q = np.tile(arm.goals(), (100, 1))
            t0 = time.monotonic()
            try:
                arm.play(Q, settle=False)
            except HardwareError as exc:
                errors[type(exc).__name__] = errors.get(type(exc).__name__, 0) + 1
                unsafe += not check_safe(em, dict(zip(arm.last.ids, map(int, arm.last.position), strict=True)))
                em.inject("")
                recover(em, arm)
                em.inject(f"{kind}=0.05")
            hangs += time.monotonic() - t0 > HANG + 1.0
            streams += 1
        out = {"injected": em.counts[kind], "replies": em.counts["replies"], "retries": arm.bus.stats.retries,
               "typed_errors": errors, "unsafe": unsafe, "hangs": hangs, "streams": streams}  # fmt: skip
        arm.close()
    return out


def episodic(kind: str, target: int, seed: int = 0) -> dict:
    """``target`` episodes: a stream, a fault at a random tick, the typed error, the check, the recovery."""
    rng = np.random.default_rng(seed)
    errors: dict[str, int] = {}
    unsafe = hangs = untyped = missed = saved = 0
    with Emulator(q0=np.zeros(5), hold=True) as em, tempfile.TemporaryDirectory() as tmp:
        arm = fresh_arm(em)
        for k in range(target):
            servo = int(rng.choice(ARM_IDS))
            Q = np.tile(arm.goals(), (25, 1))
            before = {i: em.snapshot()[i]["goal"] for i in ARM_IDS}
            at = em.clock() + float(rng.uniform(0.03, 0.15))
            em.inject({"silent": f"silent={servo}@{at:.4f}", "overload": f"overload={servo}@{at:.4f}",
                       "voltage": f"voltage=8.0@{at:.4f}"}[kind])  # fmt: skip
            sweep = 0.1 * (1 - np.cos(np.linspace(0, np.pi, 25))) / 2  # the waist turning: later goals differ
            Q[:, 0] += sweep if Q[0, 0] < 0.5 else -sweep
            t0 = time.monotonic()
            try:
                arm.play(Q, settle=False)
                missed += 1
            except (CommunicationError, ServoFaultError) as exc:
                errors[type(exc).__name__] = errors.get(type(exc).__name__, 0) + 1
                held = dict(zip(arm.last.ids, map(int, arm.last.position), strict=True))
                time.sleep(0.15)  # the emulator takes the last packets; a servo cut off stops by its watchdog
                unsafe += not check_safe(em, held, before)
                path = Path(tmp) / f"run{k % 3}.npz"
                arm.record.save(path)
                back = StreamRecord.load(path)
                saved += len(back["state_time"]) == len(arm.record.state_time) and len(back["events"]) > 0
            except RX200Error:
                untyped += 1
            hangs += time.monotonic() - t0 > HANG
            recover(em, arm)
            arm.record = StreamRecord()  # one episode's record each (the file above holds it)
        arm.close()
    return {"episodes": target, "typed_errors": errors, "no_error": missed, "other_errors": untyped, "unsafe": unsafe,
            "hangs": hangs, "records_saved": saved, "records_check": "states and events read back"}  # fmt: skip


def faults_part(quick: bool, kinds: tuple[str, ...]) -> dict:
    n = 50 if quick else 1000
    out = {}
    for kind in kinds:
        t0 = time.perf_counter()
        out[kind] = probabilistic(kind, n) if kind in ("drop", "crc") else episodic(kind, n)
        out[kind]["wall"] = time.perf_counter() - t0
        out[kind]["commit"] = capture(MEASURES).commit
        print(kind, json.dumps(out[kind]), flush=True)
        if not quick:  # kept kind by kind: a long run that stops keeps what it measured
            old = _load("faults") or {}
            _save("faults", {**old, kind: out[kind], "_provenance": _provenance(capture(MEASURES))})
    return out


# --------------------------------------------------------------------------- report
def _provenance(run) -> dict:
    return {"date": run.date, "commit": run.commit, "command": run.command,
            "load": f"{' / '.join(f'{x:.2f}' for x in run.load)} at the start"}  # fmt: skip


def _save(name: str, data: dict) -> None:
    (RESULTS / f"hardware_{name}.json").write_text(json.dumps(data, indent=1, default=float))


def _load(part: str) -> dict | None:
    path = RESULTS / f"hardware_{part}.json"
    return json.loads(path.read_text()) if path.exists() else None


def stream_section(d: dict) -> list[str]:
    m, b = d["mujoco"], d["dynamixel"]
    on_time = 1 - b["missed"] / b["ticks"]
    ratio = b["max"] / m["max"]
    met = {True: "met", False: "**not met**"}
    return [
        "## A 100 Hz stream over the emulated bus", "",
        f"One seeded trajectory of {d['duration']:.1f} s through random waypoints (`long_trajectory`, seed 0), "
        "streamed by each world's `execute`, sag-compensated in both, the same servo table and gains. The error "
        "is |measured - wanted| at the instant of the measurement, largest over the joints: in the direct world "
        "after each control period (1/rate .. n/rate, the goal of the sample before held over it), over the bus "
        "at the reading of each of the ticks 1..n (the instant its read was sent, when the servos sample their "
        "registers; the goal of the tick before). The hold after the last sample is left out of both. Over the "
        "bus each goal is the pose of the instant it reaches the servos (`RX200Arm.goal_delay`, the Sync Write's "
        "0.39 ms on the wire); a real arm's USB adapter adds a latency the driver does not know, and the emulated "
        "servos follow the simulation's model exactly: the comparison favours the bus there. "
        "(Before the fixes in `docs/hardware.md` \"Tracking over the bus\", commit `3b3c0994ce55`, this part "
        "measured 0.0522 against 0.0165 rad, 3.17x, and an RMS 1.51x: the largest error was at the stream's "
        "start, from the sag the watchdog had left between motions, and every reading was stamped 2-3 ms after "
        "the servos sampled it.)", "",
        "| figure | over the bus | direct MuJoCo | goal |", "|---|---|---|---|",
        f"| ticks on their deadline | {on_time * 100:.2f} % of {b['ticks']} | - | >= 99.9 %: {met[on_time >= 0.999]} |",
        f"| read + write cycle, median / p95 | {b['cycle_median'] * 1e3:.2f} / {b['cycle_p95'] * 1e3:.2f} ms | - | "
        f"median <= 3 ms: {met[b['cycle_median'] <= 0.003]} |",
        f"| bus errors (retried) | {b['bus_errors']} | - | - |",
        f"| host stalls that fired the watchdog (the stream resumed) | {b.get('watchdog_stops', '-')} | - | - |",
        *([f"| the emulator's waits for the port that woke > 1 ms late (the machine's load) | {b['emulator_late']} "
           f"of {b['emulator_waits']} | - | - |"] if "emulator_late" in b else []),
        f"| largest tracking error | {b['max']:.4f} rad | {m['max']:.4f} rad | "
        f"within 10 %: {ratio:.3f}x, {met[ratio <= 1.10]} |",
        f"| RMS tracking error | {b['rms']:.4f} rad | {m['rms']:.4f} rad | {b['rms'] / m['rms']:.3f}x |",
        *([f"| largest tracking error, readings within 1 ms of their tick's write ({b['on_time']} of "
           f"{b['samples']}) | {b['on_time_max']:.4f} rad | {m['max']:.4f} rad | {b['on_time_max'] / m['max']:.3f}x |",
           f"| a reading's time after its tick's write, p99 | {b['read_after_p99'] * 1e3:.2f} ms | 0 | - |"]
          if "read_after_p99" in b else []),
        f"| wall time | {b['wall']:.1f} s | {m['wall']:.1f} s | - |", "",
    ]  # fmt: skip


def _ranges(seeds: list[int]) -> str:
    """Seeds as ranges: ``0-9``, ``0, 2-4``."""
    out, k = [], 0
    while k < len(seeds):
        j = k
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        out.append(f"{seeds[k]}" if j == k else f"{seeds[k]}-{seeds[j]}")
        k = j + 1
    return ", ".join(out) or "none"


def tasks_section(d: dict) -> list[str]:
    rows = d["rows"]
    out = ["## Tasks over the bus and in the direct MuJoCo world", "",
           "Level 2, 6 blocks, the same seeds side by side, the same perception in both worlds (the column "
           "says which: the oracle keeps the planning scene at each world's truth, which isolates the bus; the "
           "camera is the perception stage's MujocoCamera rendering each world's MuJoCo scene). "
           f"Seeds run for tasks 1-4: {_ranges(sorted({r['seed'] for r in rows if r['task'] != 5}))}; task 5: "
           f"{_ranges(sorted({r['seed'] for r in rows if r['task'] == 5}))}. Seeds used while developing the "
           "dynamixel world (run by hand then): "
           f"{', '.join(f'task {t} seed {s}' for t, s in DEVELOPMENT_SEEDS)}; the table's last column counts the "
           "fresh seeds apart.", "",
           "| task | perception | seeds | MuJoCo succeeded | bus succeeded | same outcome | "
           "placement mean (MuJoCo / bus) | late ticks over the bus | bus errors | fresh seeds: same outcome |",
           "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for task, how in sorted({(r["task"], r.get("perception", "oracle")) for r in rows}):
        mine = [r for r in rows if r["task"] == task and r.get("perception", "oracle") == how]
        m = {r["seed"]: r for r in mine if r["world"] == "mujoco"}
        b = {r["seed"]: r for r in mine if r["world"] == "dynamixel"}
        seeds = sorted(set(m) & set(b))
        same = sum(m[s]["success"] == b[s]["success"] for s in seeds)
        fresh = [s for s in seeds if (task, s) not in DEVELOPMENT_SEEDS]
        pm = np.nanmean([m[s].get("placement", math.nan) for s in seeds]) * 1e3
        pb = np.nanmean([b[s].get("placement", math.nan) for s in seeds]) * 1e3
        out.append(f"| {task} | {how} | {len(seeds)} | {sum(m[s]['success'] for s in seeds)} | "
                   f"{sum(b[s]['success'] for s in seeds)} | {same} | {pm:.1f} / {pb:.1f} mm | "
                   f"{sum(b[s].get('misses', 0) for s in seeds)} | "
                   f"{sum(b[s].get('bus_errors', 0) for s in seeds)} | "
                   f"{sum(m[s]['success'] == b[s]['success'] for s in fresh)} of {len(fresh)} |")  # fmt: skip
    fails = [r for r in rows if not r["success"]]
    if fails:
        out += ["", "Runs that failed:", ""]
        out += [f"- task {r['task']} seed {r['seed']} ({r['world']}): {r.get('error') or '; '.join(r['failures'])}"
                for r in fails]  # fmt: skip
    return [*out, ""]


def faults_section(d: dict) -> list[str]:
    out = ["## Injected faults", "",
           "Dropped replies and corrupted CRCs: 5 % of the status packets, in streams of 1 s, until the count was "
           "reached. Episodes: a 0.25 s stream, the fault at a random moment 30-150 ms in on a random arm servo "
           "(the supply for the voltage), the error, the check of the emulator's registers, the recovery (repair, "
           "reboot, set-up, torque on). Checked by `check_safe` on the emulator's registers 150 ms after the error (a "
           "servo that stopped answering cannot be told to hold: its bus watchdog, 100 ms, stops it, or, silent "
           "before the stream armed its watchdog, it keeps the goal it had before the stream).", "",
           "| fault | injected | retried unseen | typed errors | untyped | left unsafe | hangs | records saved | "
           "commit |",
           "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for kind in KINDS:
        r = d.get(kind)
        if r is None:
            continue
        typed = ", ".join(f"{k} {v}" for k, v in r["typed_errors"].items()) or "0"
        commit = f"`{r['commit'][:12]}`" if "commit" in r else "not recorded (before per-kind commits)"
        if kind in ("drop", "crc"):
            out.append(f"| {kind} | {r['injected']} of {r['replies']} replies | {r['retries']} retries | {typed} | 0 | "
                       f"{r['unsafe']} | {r['hangs']} | - | {commit} |")  # fmt: skip
        else:
            check = r.get("records_check", "with a command in them (an error in the reads before a stream's first "
                                            "command leaves none: an earlier check)")  # fmt: skip
            out.append(f"| {kind} | {r['episodes']} episodes | - | {typed} | {r['other_errors']} (no error: "
                       f"{r['no_error']}) | {r['unsafe']} | {r['hangs']} | "
                       f"{r['records_saved']} ({check}) | {commit} |")  # fmt: skip
    return [*out, ""]


def report() -> None:
    run = capture(MEASURES)
    body = ["# Hardware: the Dynamixel driver over the emulated bus", "",
            "The machine is shared by 8 engineers on 2 cores: the deadline and cycle-time figures depend on its load "
            "(recorded above and per part below) and need a re-run on a quiet machine; the success, safety and "
            "fault figures do not.", ""]  # fmt: skip
    tasks = [json.loads(p.read_text()) for p in sorted(RESULTS.glob("hardware_tasks_*.json")) if "quick" not in p.name]
    tasks.sort(key=lambda t: t["_provenance"]["date"])
    latest = {(r["task"], r["seed"], r["world"], r.get("perception", "oracle")): (k, r)  # a later run replaces
              for k, t in enumerate(tasks) for r in t["rows"]}  # fmt: skip
    used = sorted({k for k, _ in latest.values()})
    merged = {"rows": [r for _, r in latest.values()], "_runs": [tasks[k]["_provenance"] for k in used]}
    for part, section in (("stream", stream_section), ("tasks", tasks_section), ("faults", faults_section)):
        d = (merged if tasks else None) if part == "tasks" else _load(part)
        if d is None:
            continue
        body += section(d)
        for p in d.get("_runs", [d.get("_provenance")]):
            body.append(f"*Part `{part}` run at {p['date']} UTC, load {p['load']}, `{p['command']}`, commit "
                        f"`{p['commit'][:12]}`.*")  # fmt: skip
            body.append("")
        commits = {p["commit"] for p in d.get("_runs", [])}
        if len(commits) > 1:
            body += [f"**The task runs were made on {len(commits)} commits** (the goal asks for one).", ""]
    (RESULTS / "hardware.md").write_text(header(run) + "\n".join(body))
    print("\n".join(body))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", choices=("stream", "tasks", "faults"))
    ap.add_argument("--kinds", default=",".join(KINDS), help="faults part: the kinds to inject")
    ap.add_argument("--tasks", default="1,2,3,4,5", help="tasks part: the tasks to run (a file per set)")
    ap.add_argument(
        "--perception",
        choices=("oracle", "camera"),
        default="oracle",
        help="tasks part: what the controller sees the blocks with, in both worlds",
    )
    ap.add_argument("--seeds", default="0-9", help="tasks part: the seeds, FIRST-LAST")
    ap.add_argument("--quick", action="store_true", help="short runs (a 10 s stream, 2 seeds, 50 faults)")
    ap.add_argument("--report", action="store_true", help="write hardware.md from the parts' JSON files")
    args = ap.parse_args()
    if args.report:
        report()
        return
    run = capture(MEASURES)
    if args.part == "stream":
        data = stream_part(args.quick)
    elif args.part == "tasks":
        first, _, last = args.seeds.partition("-")
        seeds = range(int(first), int(last or first) + 1)
        data = tasks_part(args.quick, tuple(int(t) for t in args.tasks.split(",")), args.perception, seeds)
    else:
        data = faults_part(args.quick, tuple(args.kinds.split(",")))
        old = {} if args.quick else (_load("faults") or {})
        data = {**{k: v for k, v in old.items() if k in KINDS}, **data}
    end = capture(MEASURES)
    data["_provenance"] = _provenance(run)
    data["_provenance"]["load"] += f", {' / '.join(f'{x:.2f}' for x in end.load)} at the end"
    suffix = "_quick" if args.quick else ""
    if args.part == "tasks":
        suffix += "_" + args.tasks.replace(",", "") + f"_s{args.seeds}"
        suffix += "_camera" if args.perception == "camera" else ""
    _save(f"{args.part}{suffix}", data)


if __name__ == "__main__":
    main()
