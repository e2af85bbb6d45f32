"""Tasks 1-5 of the report (section II.D.3-6, Algorithms 3 and 4) on random simulated scenes.

* Task 1 (Algorithm 3): blocks start in the positive half plane; small ones go to the left (x < 0)
  and large ones to the right (x > 0) of the arm, in the negative half plane (y < 0).
* Task 2: stack every block; as the report does, first move them all aside (task 1's loop with
  every block to the right), then stack them, large ones below.
* Task 3 (Algorithm 4): task 1 first, then line the blocks up by colour in rainbow order (red,
  orange, yellow, green, blue, violet), large and small ones in separate lines.
* Task 4 (Algorithm 4): task 1 first, then stack them in rainbow order, large and small apart.
* Task 5: the tallest tower of large blocks, at the place and up to the height
  :func:`~rx200_opt.tasks.reach.tallest_tower` computes.

Each loop follows the report's state machine: detect, sort, handle the first block not yet where it
belongs, re-detect; a failure is recorded with its reason and the loop goes on until the task is
done, the time budget is spent, or every remaining block has failed :data:`MAX_ATTEMPTS` times.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np
import numpy.typing as npt

from rx200_opt.errors import InputError, RX200Error
from rx200_opt.record import RunRecord, RunRecorder
from rx200_opt.robot import Robot, as_count, as_scalar
from rx200_opt.scene import LARGE_BLOCK, SMALL_BLOCK, Block, Scene
from rx200_opt.sim.base import World
from rx200_opt.sim.detector import Detection, Detector
from rx200_opt.tasks.motion import Motion, Mover
from rx200_opt.tasks.primitives import Held, pick, place, recover

#: Colours in rainbow order (tasks 3 and 4).
RAINBOW: tuple[str, ...] = ("red", "orange", "yellow", "green", "blue", "violet")

#: Time budget of each task: motion plus planning time [s] (the lab's competition gave minutes).
BUDGETS: dict[int, float] = {1: 240.0, 2: 480.0, 3: 480.0, 4: 480.0, 5: 600.0}

#: Tries per block before the task gives up on it.
MAX_ATTEMPTS = 3

#: Smallest distance between block centres in a random scene [m]: room for the fingers between them
#: (a finger's outer face is 0.038 m from the centre, a turned neighbour reaches 0.027 m toward it).
MIN_SPACING = 0.075

#: Annulus of the random start positions in the positive half plane: radius [m] and heading [rad].
START_RADIUS = (0.15, 0.35)
START_HEADING = (math.radians(20.0), math.radians(160.0))

#: Slot pitch of the drop grids, lines and spacing from the arm [m].
SLOT_PITCH = 0.07

#: Half-width of the corridor a tall tower blocks for the arm reaching past it [m]: the tower's
#: half-diagonal, the links' radius and the margin, rounded up.
SHADOW_CLEARANCE = 0.07

#: A block counts as at its place when its centre is this close in x and y [m].
PLACE_TOLERANCE = 0.015

#: A block counts as standing on another when its centre is this close to the other's in x and y [m]
#: (and its bottom at the other's top); wider than :data:`PLACE_TOLERANCE` since both detections are
#: noisy, and a block whose centre really overhangs its support tips over anyway.
STACK_TOLERANCE = 0.025


@dataclass(frozen=True)
class Failure:
    """One failed step of a task.

    Attributes:
        time: Task time (motion + planning) when it failed [s].
        block: The block being handled, or None.
        step: Which step failed, as the primitive named it.
        reason: Why.
    """

    time: float
    block: str | None
    step: str
    reason: str


@dataclass(frozen=True)
class TaskResult:
    """The outcome of one task run.

    Attributes:
        task: Task number (1-5).
        seed: Seed of the scene and the detector noise.
        n_blocks: Blocks in the scene.
        success: Whether every block ended where the task wants it (judged on the simulation's truth,
            not on the noisy detector), none tipped, within the budget.
        blocks_handled: Pick-and-place operations that completed.
        motion_time: Total played motion time [s].
        planning_time: Total computing time of the motions (IK, planning, timing) [s].
        failures: Every failure, in order, with its reason.
        tipped: Blocks that tipped over on release.
        height: Task 5: the tower's height in blocks (the tallest stack otherwise).
        goal_height: Task 5: the height asked for (the kinematic reach, or the blocks available).
        budget: The time budget [s].
        wall_time: Wall-clock time of the run [s].
        world: The world it ran in (``"mujoco"`` or ``"kinematic"``).
        level: The scene's difficulty (1-3, :func:`random_scene`).
        placement_error_mean: Mean distance in x and y of each placed block's centre from where the
            state machine last put it, at the end [m] (NaN when none was placed).
        placement_error_max: The largest such distance [m].
        dropped: Blocks that slipped out of the fingers before release.
        knocked_over: Blocks lying tilted more than 5 degrees at the end.
        max_tracking_error: Largest joint error of the servos against the wanted trajectory at a
            control sample [rad] (0 in the kinematic world).
        sim_time: Simulated time in all, motions, gripper and settling [s] (the motion time in the
            kinematic world).
        physics_wall_time: Processor time spent stepping the physics [s] (CPU time of the process).
        final_blocks: Every block at the end, from the world's state after it settled:
            ``{name, color, size, position: [x, y, z], rpy: [r, p, y]}``.
        max_torque_fraction: The peak of |servo torque| / limit over every joint and every motion
            played, from the project's model with the payload each motion carried (NaN when the
            motions were timed without torque limits, or none was played).
        compensation: Whether the MuJoCo world compensated the servos' sag (always False in the
            kinematic world, which has none).
        motions: Every motion played, in order (not in :meth:`to_dict`).
    """

    task: int
    seed: int
    n_blocks: int
    success: bool
    blocks_handled: int
    motion_time: float
    planning_time: float
    failures: tuple[Failure, ...]
    tipped: tuple[str, ...]
    height: int
    goal_height: int
    budget: float
    wall_time: float
    world: str = "kinematic"
    level: int = 1
    placement_error_mean: float = float("nan")
    placement_error_max: float = float("nan")
    dropped: tuple[str, ...] = ()
    knocked_over: tuple[str, ...] = ()
    max_tracking_error: float = 0.0
    sim_time: float = 0.0
    physics_wall_time: float = 0.0
    final_blocks: tuple[dict, ...] = ()
    max_torque_fraction: float = float("nan")
    compensation: bool = False
    motions: tuple[Motion, ...] = field(default=(), repr=False, compare=False)
    record: RunRecord | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict:
        """A JSON-ready dict (the CLI's ``--json``); the motions and the record are left out."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("motions", "record")}
        d["failures"] = [asdict(f) for f in self.failures]
        d["tipped"] = list(self.tipped)
        d["dropped"] = list(self.dropped)
        d["knocked_over"] = list(self.knocked_over)
        d["final_blocks"] = [dict(b) for b in self.final_blocks]
        for k in ("placement_error_mean", "placement_error_max", "max_torque_fraction"):
            if not math.isfinite(d[k]):
                d[k] = None
        return d


# --------------------------------------------------------------------------- scenes
#: Scene difficulty levels of :func:`random_scene` (the lab's competitions).
LEVELS: dict[int, str] = {
    1: "upright, centres at least 75 mm apart",
    2: "spacing down to 50 mm, any yaw, large and small mixed",
    3: "level 2, and some blocks start stacked two high",
}

#: Smallest distance between block centres at level 2 and 3 [m].
TIGHT_SPACING = 0.050


def random_scene(seed: int, n_blocks: int, task: int = 1, level: int = 1) -> Scene:
    """A random initial scene: ``n_blocks`` upright cubes in the positive half plane, seeded.

    Task 1 and 2 draw sizes and colours at random; tasks 3 and 4 use distinct (colour, size) pairs
    in rainbow order, alternating sizes; task 5 uses large blocks only. Centres keep
    :data:`MIN_SPACING` apart (level 1) or :data:`TIGHT_SPACING` (levels 2 and 3) in the annulus
    :data:`START_RADIUS` x :data:`START_HEADING`; at level 3 a third of the blocks (rounded down, at
    least one when there are two or more) start on top of another one, the smaller one above.

    Raises:
        InputError: ``task``, ``level`` or ``n_blocks`` out of range, or the blocks do not fit.
    """
    if not isinstance(task, int | np.integer) or isinstance(task, bool | np.bool_) or task not in BUDGETS:
        raise InputError(f"task must be one of {sorted(BUDGETS)}, got {task!r}")
    if not isinstance(level, int | np.integer) or isinstance(level, bool | np.bool_) or level not in LEVELS:
        raise InputError(
            f"level must be one of {sorted(LEVELS)} ({'; '.join(f'{k}: {v}' for k, v in LEVELS.items())}), "
            f"got {level!r}"
        )
    top = 12 if task in (3, 4) else 16
    if not isinstance(n_blocks, int | np.integer) or not 1 <= n_blocks <= top:
        raise InputError(f"task {task} takes 1 to {top} blocks, got {n_blocks!r}")
    rng = np.random.default_rng(seed)
    if task == 5:
        specs = [(RAINBOW[i % 6], LARGE_BLOCK) for i in range(n_blocks)]
    elif task in (3, 4):
        pairs = [(c, s) for c in RAINBOW for s in (LARGE_BLOCK, SMALL_BLOCK)]
        idx = rng.permutation(len(pairs))[:n_blocks]
        specs = [pairs[i] for i in sorted(idx)]
    else:
        specs = [
            (RAINBOW[int(rng.integers(6))], LARGE_BLOCK if rng.random() < 0.5 else SMALL_BLOCK) for _ in range(n_blocks)
        ]
    n_stacked = max(1, n_blocks // 3) if level == 3 and n_blocks >= 2 else 0
    spacing = MIN_SPACING if level == 1 else TIGHT_SPACING
    centres = _spaced_points(rng, n_blocks - n_stacked, spacing)
    scene = Scene()
    counts: dict[str, int] = {}
    names: list[tuple[str, float, float]] = []
    order = sorted(range(n_blocks), key=lambda i: -specs[i][1]) if n_stacked else range(n_blocks)
    for k, i in enumerate(order):
        color, size = specs[i]
        counts[color] = counts.get(color, 0) + 1
        label = "L" if size == LARGE_BLOCK else "S"
        yaw = float(rng.uniform(-math.pi / 4, math.pi / 4))
        name = f"{color}_{label}{counts[color]}"
        if k < len(centres):
            c = centres[k]
            scene.add_block(Block(name, (c[0], c[1], size / 2), yaw, size, color))
            names.append((name, size, yaw))
        else:
            # on top of a base block (the largest first), nearly centred
            base_name, base_size, _ = names[k - len(centres)]
            base = scene.block(base_name)
            off = rng.uniform(-0.003, 0.003, 2)
            scene.add_block(Block(name, (base.position[0] + off[0], base.position[1] + off[1], base_size + size / 2),
                                  yaw, size, color))  # fmt: skip
    return scene


def _spaced_points(rng: np.random.Generator, n: int, spacing: float = MIN_SPACING) -> list[np.ndarray]:
    """``n`` points of the start annulus at least ``spacing`` [m] apart.

    Random sequential placement, restarted when it jams.

    Raises:
        InputError: No arrangement found (too many blocks for the area).
    """
    for _ in range(50):
        pts: list[np.ndarray] = []
        for _ in range(4000):
            r = math.sqrt(rng.uniform(START_RADIUS[0] ** 2, START_RADIUS[1] ** 2))
            h = rng.uniform(*START_HEADING)
            p = np.array([r * math.cos(h), r * math.sin(h)])
            if all(np.linalg.norm(p - c) >= spacing for c in pts):
                pts.append(p)
                if len(pts) == n:
                    return pts
    raise InputError(f"{n} blocks do not fit {spacing} m apart in the start area; use fewer")


#: Drop slots farther than this from the waist axis are not used to clear a tower's shadow [m]: at
#: 0.41 m a large block has one reachable place pose left, beside the slot's neighbour.
SLOT_REACH = 0.40


def drop_slots(side: int, n: int) -> list[np.ndarray]:
    """Board places (x, y) [m] in the negative half plane, on the right (side=+1) or left (-1).

    Rows at y = -0.06 and -0.13 m, columns from x = 0.13 m outward every :data:`SLOT_PITCH`.
    """
    slots = []
    for k in range(n):
        col, row = divmod(k, 2)
        slots.append(np.array([side * (0.13 + SLOT_PITCH * col), (-0.06, -0.13)[row]]))
    return slots


# --------------------------------------------------------------------------- the state machine
@dataclass
class _Run:
    task: int
    seed: int
    world: World
    mover: Mover
    detector: Detector
    budget: float
    align: bool
    failures: list[Failure] = field(default_factory=list)
    attempts: dict[str, int] = field(default_factory=dict)
    handled: int = 0
    # the state machine's belief: the last detection of each block, or where it put it (its own
    # model); a block the camera stops seeing (covered by another) is believed where it was
    memory: dict[str, Detection] = field(default_factory=dict)
    # where the state machine last put each block: centre (3,) [m]
    targets: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def elapsed(self) -> float:
        return self.mover.motion_time + self.mover.planning_time

    def out_of_time(self) -> bool:
        return self.elapsed >= self.budget

    def detect(self) -> dict[str, Detection]:
        seen = {d.name: d for d in self.detector.detect(self.world)}
        self.memory.update(seen)
        held = {self.world.held, *self.world.riders}
        return {n: d for n, d in sorted(self.memory.items()) if n not in held}

    def fail(self, block: str | None, exc: Exception) -> None:
        text = str(exc)
        step = text.split(":", 1)[0] if ":" in text else "task"
        self.failures.append(Failure(self.elapsed, block, step, text))
        if self.world.recorder is not None:
            self.world.recorder.event("failure", self.world.clock, block=block, detail=text)
        if block is not None:
            self.attempts[block] = self.attempts.get(block, 0) + 1
        # whatever happened, do not keep holding a block, and get the arm clear for the next plan
        if self.world.held is not None:
            self.world.release()
        recover(self.mover)

    def give_up(self, name: str) -> bool:
        return self.attempts.get(name, 0) >= MAX_ATTEMPTS

    def move(
        self, d: Detection, xy: np.ndarray, z: float, support: tuple[str, ...] = (), yaw: float | None = 0.0
    ) -> bool:
        """Pick ``d`` and place its centre at (xy, z + size/2); True on success."""
        try:
            pr = pick(self.mover, d, do_align=self.align)
            held: Held = pr.held
            c = np.array([xy[0], xy[1], z + held.size / 2])
            pl = place(self.mover, held, c, yaw=yaw, support=support)
        except RX200Error as exc:
            self.fail(d.name, exc)
            return False
        self.targets[d.name] = c
        if not self.world.physical and pl.settle.tipped:
            # the kinematic world's rule says it fell; a physical world's camera shows it next round
            self.fail(d.name, RX200Error(f"release {d.name}: tipped over off {support or 'its support'}"))
            return False
        # believed where it was put (a camera above sees it again unless something covers it)
        self.memory[d.name] = Detection(d.name, d.color, d.size, c, 0.0 if yaw is None else float(yaw))
        self.handled += 1
        return True


def _free(xy: np.ndarray, dets: dict[str, Detection], ignore: tuple[str, ...] = ()) -> bool:
    """Whether no detected block (but those in ``ignore``) stands within 0.05 m of ``xy``."""
    return all(np.linalg.norm(d.position[:2] - xy) > 0.05 for n, d in dets.items() if n not in ignore)


def _aside(run: _Run, side_of: Callable[[Detection], int]) -> None:
    """Algorithm 3: move every block of the positive half plane to a drop slot of its side.

    Detect, sort by distance from the arm, move the first block still in the positive half plane
    to the next free slot, renew the slot, detect again.
    """
    used: dict[int, int] = {1: 0, -1: 0}
    while not run.out_of_time():
        dets = run.detect()
        todo = [d for d in dets.values() if d.position[1] > 0 and not run.give_up(d.name)]
        if not todo:
            return
        todo.sort(key=lambda d: float(np.hypot(*d.position[:2])))  # by distance, as the report
        d = todo[0]
        side = side_of(d)
        slots = drop_slots(side, 16)
        while used[side] < len(slots) and not _free(slots[used[side]], dets):
            used[side] += 1
        if used[side] >= len(slots):
            run.fail(d.name, RX200Error(f"task {run.task}: no free drop slot left on side {side}"))
            continue
        if run.move(d, slots[used[side]], 0.0):
            used[side] += 1


def _arrange(
    run: _Run,
    order: list[str],
    places: dict[str, tuple[np.ndarray, int]],
    stack: bool,
    yaws: dict[int, float] | None = None,
) -> None:
    """Algorithm 4: move the blocks, in ``order``, to their places in lines or stacks.

    ``places`` maps a block to (xy, group); the blocks of a group share a stack (``stack``) or
    stand in a line at their own xy; ``yaws`` gives a group's block yaw [rad] (0 by default). Each
    round detects, finds the first block of ``order`` not at
    its place (in a stack: not on the block below it, as detected), clears the spot if another
    block stands there, moves the block, and detects again.
    """
    while not run.out_of_time():
        dets = run.detect()
        chosen = None
        top_xy: dict[int, np.ndarray] = {}
        top_z: dict[int, float] = {}
        top_name: dict[int, str] = {}
        placed: list[str] = []
        for name in order:
            xy0, group = places[name]
            ref = top_xy.get(group, xy0) if stack else xy0
            z = top_z.get(group, 0.0) if stack else 0.0
            d = dets.get(name)
            if d is None:
                continue
            tol = STACK_TOLERANCE if stack else PLACE_TOLERANCE
            if np.linalg.norm(d.position[:2] - ref) <= tol and abs(d.position[2] - z - d.size / 2) < 0.003:
                if stack:
                    top_xy[group], top_z[group], top_name[group] = d.position[:2].copy(), z + d.size, name
                placed.append(name)
                continue
            support = (top_name[group],) if stack and group in top_name else ()
            # in a physical world each level goes on the column's axis, not on the detected top: placing
            # on the top lets every level's error add up, and a leaning tower falls
            target = np.asarray(xy0, dtype=float) if stack and run.world.physical else ref
            chosen = (d, target, z, support, (yaws or {}).get(group, 0.0))
            break
        if chosen is None:
            return
        d, xy, z, support, yaw = chosen
        if run.give_up(d.name):
            return
        rider = _top_of_column(dets, d)
        if rider is not None:
            # something stands on the block to move: clear the column from its top first
            slot = next((s for s in drop_slots(-1, 16) + drop_slots(1, 16) if _free(s, dets)), None)
            if slot is None or run.give_up(rider.name):
                run.fail(rider.name, RX200Error(f"task {run.task}: cannot clear {rider.name} off {d.name}"))
                return
            run.move(rider, slot, 0.0)
            continue
        keep = (d.name, *placed)
        blocker = next((o for n, o in dets.items() if n not in keep and not _free(xy, {n: o})), None)
        if blocker is not None:
            if run.give_up(blocker.name):
                return
            slot = next((s for s in drop_slots(-1, 16) + drop_slots(1, 16) if _free(s, dets)), None)
            if slot is None:
                run.fail(blocker.name, RX200Error(f"task {run.task}: no free slot to clear {blocker.name} to"))
                return
            run.move(blocker, slot, 0.0)
            continue
        run.move(d, xy, z, support=support, yaw=yaw)


def _in_shadow(xy: np.ndarray, tower: np.ndarray, clearance: float = SHADOW_CLEARANCE) -> bool:
    """Whether the arm reaching a block at ``xy`` would pass a tower standing at ``tower`` [m].

    The arm works in the vertical plane through the waist axis and its target: a tower closer to
    that plane than ``clearance``, and not behind the waist, is in the way of a block beyond it.
    """
    r_b, r_t = float(np.hypot(*xy)), float(np.hypot(*tower))
    if r_b < r_t - clearance:
        return False
    d_heading = math.atan2(xy[1], xy[0]) - math.atan2(tower[1], tower[0])
    d_heading = (d_heading + math.pi) % (2 * math.pi) - math.pi
    return abs(d_heading) < math.pi / 2 and r_t * abs(math.sin(d_heading)) < clearance


def _clear_shadows(run: _Run, towers: list[np.ndarray]) -> None:
    """Before tall towers rise, move every block they would hide from the arm to a drop slot."""
    while not run.out_of_time():
        dets = run.detect()
        shadowed = [
            d for d in dets.values() if any(_in_shadow(d.position[:2], t) for t in towers) and not run.give_up(d.name)
        ]
        if not shadowed:
            return
        # nearest first; a block that failed goes behind the others (boxed in by neighbours at tight
        # spacing, it may be free once they are moved)
        d = min(shadowed, key=lambda d: (run.attempts.get(d.name, 0), float(np.hypot(*d.position[:2]))))
        slots = [s for s in drop_slots(-1, 16) + drop_slots(1, 16) if float(np.hypot(*s)) <= SLOT_REACH]
        slot = next((s for s in slots if _free(s, dets)), None)
        if slot is None:
            run.fail(d.name, RX200Error(f"task {run.task}: no free drop slot to clear {d.name} to"))
            return
        run.move(d, slot, 0.0)


def _slots_by_reach() -> list[np.ndarray]:
    """Every drop slot of both sides, nearest the waist axis first (the far ones are out of reach)."""
    return sorted(drop_slots(-1, 16) + drop_slots(1, 16), key=lambda s: float(np.hypot(*s)))


def _unstack(run: _Run) -> None:
    """Move every block seen standing on another to a drop slot, so that the camera sees them all.

    A camera above the board sees only the top of a stack (a level-3 scene starts with some blocks
    two high); the task's plan needs every block.
    """
    while not run.out_of_time():
        dets = run.detect()
        on_top = [d for d in dets.values() if d.position[2] - d.size / 2 > 0.003 and not run.give_up(d.name)]
        if not on_top:
            return
        d = min(on_top, key=lambda d: float(np.hypot(*d.position[:2])))
        slot = next((s for s in _slots_by_reach() if _free(s, dets)), None)
        if slot is None:
            run.fail(d.name, RX200Error(f"task {run.task}: no free drop slot to take {d.name} off its stack"))
            return
        run.move(d, slot, 0.0)


def _lift_column(run: _Run, high: list[str], small: list[str], pitch: float) -> None:
    """Lift the small tower by its bottom block and set it on the high tower (the report's task 5).

    Tried up to :data:`MAX_ATTEMPTS` times; the column is grasped from the side at ``pitch`` [rad]
    and set down at the same pitch, on the detected top of the high tower.
    """
    while small and not run.out_of_time() and not run.give_up(small[0]):
        dets = run.detect()
        if any(n not in dets for n in (*high, *small)):
            return
        top, bottom = dets[high[-1]], dets[small[0]]
        if bottom.name in run.targets:
            # believed on the column's axis, as its riders are (each was set there): the camera's last
            # sight of it, before the next covered it, is off by the detector's noise, and a grasp
            # checked against riders believed elsewhere is refused for fingers in them
            t = run.targets[bottom.name]
            bottom = replace(bottom, position=np.array([t[0], t[1], bottom.position[2]]))
        column = _resting_on(dets, bottom)
        if not column or abs(bottom.position[2] - bottom.size / 2) > 0.003:
            return  # the small tower is not standing on the board as built: nothing to lift
        try:
            pr = pick(run.mover, bottom, carry_column=True, pitch=pitch)
            # in a physical world on the high tower's axis, where each of its levels was set (as for
            # single blocks): the detected top is off by the detector's noise, and a column set on
            # the wrong side of a noisy top overhangs it
            xy = run.targets[top.name][:2] if run.world.physical and top.name in run.targets else top.position[:2]
            pl = place(run.mover, pr.held, (xy[0], xy[1], top.position[2] + top.size / 2 + bottom.size / 2),
                       support=(top.name,))  # fmt: skip
        except RX200Error as exc:
            run.fail(bottom.name, exc)
            continue
        if not run.world.physical and pl.settle.tipped:
            run.fail(bottom.name, RX200Error(f"release {bottom.name}: the column tipped over off {top.name}"))
            continue
        # the column's blocks are now meant to stand on the high tower, one on another
        z = top.position[2] + top.size / 2
        for n in small:
            size = dets[n].size
            run.targets[n] = np.array([xy[0], xy[1], z + size / 2])
            run.memory[n] = Detection(n, dets[n].color, size, run.targets[n].copy(), dets[n].yaw)
            z += size
        run.handled += 1
        return


def _resting_on(dets: dict[str, Detection], d: Detection) -> list[Detection]:
    """The detected blocks standing on ``d`` (bottom at its top, centre over it)."""
    top = d.position[2] + d.size / 2
    return [
        o
        for o in dets.values()
        if o.name != d.name
        and abs(o.position[2] - o.size / 2 - top) < 0.003
        and np.linalg.norm(o.position[:2] - d.position[:2]) < STACK_TOLERANCE
    ]


def _top_of_column(dets: dict[str, Detection], d: Detection) -> Detection | None:
    """The highest block of the column standing on ``d``, or None when nothing stands on it."""
    top = None
    on = _resting_on(dets, d)
    while on:
        top = on[0]
        on = _resting_on(dets, top)
    return top


def _stack_height(dets: dict[str, Detection], xy: npt.ArrayLike) -> int:
    """Blocks in the stack standing at ``xy``: each on the board or on the one below, centred on it."""
    ref, z, n = np.asarray(xy, dtype=float), 0.0, 0
    while True:
        on = [
            d
            for d in dets.values()
            if np.linalg.norm(d.position[:2] - ref) <= STACK_TOLERANCE and abs(d.position[2] - z - d.size / 2) < 0.003
        ]
        if not on:
            return n
        d = on[0]
        ref, z, n = d.position[:2], z + d.size, n + 1


def _check_run_arguments(seed, noise, budget, align, robot, scene) -> tuple[int, tuple[float, float], float | None]:
    """run_task's arguments checked before anything runs (InputError naming the one at fault)."""
    seed = as_count(seed, "seed")
    try:
        sigmas = tuple(noise)
    except TypeError:
        raise InputError(f"noise must be (position sigma [m], yaw sigma [rad]), got {noise!r}") from None
    if len(sigmas) != 2:
        raise InputError(f"noise must be (position sigma [m], yaw sigma [rad]), got {noise!r}")
    noise = (
        as_scalar(sigmas[0], "noise: position sigma", nonnegative=True, unit="m"),
        as_scalar(sigmas[1], "noise: yaw sigma", nonnegative=True, unit="rad"),
    )
    if budget is not None:
        budget = as_scalar(budget, "budget", positive=True, unit="s")
    if align is not None and not isinstance(align, bool | np.bool_):
        raise InputError(f"align must be True, False or None, got {align!r}")
    if robot is not None and not isinstance(robot, Robot):
        raise InputError(f"robot must be a rx200_opt.Robot or None, got {type(robot).__name__}")
    if scene is not None and not isinstance(scene, Scene):
        raise InputError(f"scene must be a rx200_opt.Scene or None, got {type(scene).__name__}")
    return seed, noise, budget


def run_task(
    task: int,
    seed: int = 0,
    blocks: int = 4,
    noise: tuple[float, float] = (0.0, 0.0),
    budget: float | None = None,
    robot: Robot | None = None,
    scene: Scene | None = None,
    align: bool | None = None,
    world: str = "mujoco",
    level: int = 1,
    params=None,
    limits=None,
    record: bool = False,
) -> TaskResult:
    """Run task ``task`` on a random scene and report the outcome.

    Args:
        task: 1 to 5.
        seed: Seed of the scene, the detector noise and the planners.
        blocks: Number of blocks of the random scene.
        noise: Detector noise: (position sigma [m], yaw sigma [rad]).
        budget: Time budget (motion + planning) [s]; :data:`BUDGETS` when None.
        robot: The robot model (the packaged RX-200 when None).
        scene: A scene to use instead of a random one (it is modified).
        align: Use the align step on every pick; by default only with detector noise.
        world: ``"mujoco"`` (the physical world, the judge) or ``"kinematic"`` (the fast one).
        level: Scene difficulty, 1-3 (:data:`LEVELS`).
        params: The MuJoCo world's :class:`~rx200_opt.sim.parameters.SimParameters` (defaults when None).
        limits: The motions' :class:`~rx200_opt.timing.Limits` (:meth:`~rx200_opt.timing.Limits.default`,
            which keeps the servos' torques with the carried load, when None).
        record: Record the run for the viewer (:attr:`TaskResult.record`): every motion's samples,
            the blocks' poses, grasps, releases, collisions and failures.

    Returns:
        The result; failures are recorded in it, never raised. Success is judged on the world's state
        after the blocks came to rest (never on the detector): each block within the task's tolerance
        of its place, tilted under 5 degrees; a tower counts only the blocks standing in its column;
        task 1 by the report's rule (small blocks at x < 0, large at x > 0, all at y < 0, upright).

    Raises:
        InputError: A bad task number, block count, level, world, noise, or a scene with overlapping blocks.
    """
    from rx200_opt.collision import CollisionChecker

    t_wall = time.perf_counter()
    if not isinstance(task, int | np.integer) or isinstance(task, bool | np.bool_) or task not in BUDGETS:
        raise InputError(f"task must be one of {sorted(BUDGETS)}, got {task!r}")
    seed, noise, budget = _check_run_arguments(seed, noise, budget, align, robot, scene)
    from rx200_opt.sim import WORLDS

    if world not in WORLDS:
        raise InputError(f"world must be one of {', '.join(WORLDS)}, got {world!r}")
    kind = world
    robot = Robot() if robot is None else robot
    scene = random_scene(seed, blocks, task, level) if scene is None else scene
    checker = CollisionChecker(robot, scene)
    if kind == "mujoco":
        from rx200_opt.sim.mujoco_world import MujocoWorld
        from rx200_opt.sim.parameters import DEFAULT_PARAMETERS

        world = MujocoWorld(checker, params=DEFAULT_PARAMETERS if params is None else params)
    else:
        from rx200_opt.sim.kinematic import KinematicWorld

        world = KinematicWorld(checker)
    if record:
        world.recorder = RunRecorder(scene, world.q, world=kind)
    detector = Detector(noise[0], noise[1], seed=seed + 7919)
    if align is None:
        align = noise[0] > 0 or noise[1] > 0
    mover = Mover(world, limits=limits, seed=seed)
    run = _Run(task, seed, world, mover, detector, BUDGETS[task] if budget is None else budget, align)
    names = sorted(scene.blocks)
    goal_height = 0
    height = 0

    def truth() -> dict[str, Detection]:
        # the outcome is judged on the world's state once at rest, not on the noisy detector the loop uses
        _finish(world)
        return _truth(world)

    if task == 1:
        _aside(run, lambda d: 1 if d.size > 0.5 * (LARGE_BLOCK + SMALL_BLOCK) else -1)
        dets = truth()
        ok = all(
            d.position[1] < 0 and (d.position[0] > 0) == (d.size > 0.5 * (LARGE_BLOCK + SMALL_BLOCK))
            for d in dets.values()
        )
    elif task == 2:
        _aside(run, lambda d: 1)
        dets = run.detect()
        order = sorted(dets, key=lambda n: (-dets[n].size, n))
        base = np.array([-0.20, -0.06])
        _arrange(run, order, {n: (base, 0) for n in order}, stack=True)
        height = _stack_height(truth(), base)
        ok = height == len(names)
    elif task in (3, 4):
        _aside(run, lambda d: 1 if d.size > 0.5 * (LARGE_BLOCK + SMALL_BLOCK) else -1)
        dets = run.detect()
        large = sorted((n for n in dets if dets[n].size > 0.03), key=lambda n: RAINBOW.index(dets[n].color))
        small = sorted((n for n in dets if dets[n].size <= 0.03), key=lambda n: RAINBOW.index(dets[n].color))
        places: dict[str, tuple[np.ndarray, int]] = {}
        if task == 3:
            for i, n in enumerate(large):
                places[n] = (np.array([-0.175 + SLOT_PITCH * i, 0.30]), 0)
            for i, n in enumerate(small):
                places[n] = (np.array([-0.175 + SLOT_PITCH * i, 0.20]), 1)
        else:
            for n in large:
                places[n] = (np.array([0.10, 0.20]), 0)
            for n in small:
                places[n] = (np.array([-0.10, 0.20]), 1)
        order = large + small
        _arrange(run, order, places, stack=task == 4)
        dets = truth()
        if task == 3:
            ok = all(np.linalg.norm(dets[n].position[:2] - xy) <= PLACE_TOLERANCE for n, (xy, _) in places.items())
        else:
            heights = (_stack_height(dets, (0.10, 0.20)), _stack_height(dets, (-0.10, 0.20)))
            ok = heights == (len(large), len(small))
            height = max(heights)
    else:
        from rx200_opt.tasks.reach import lift_strategy, tallest_tower

        reach = tallest_tower(robot, LARGE_BLOCK)
        lift = lift_strategy(robot, LARGE_BLOCK) if len(names) > reach.blocks else None
        base = np.array(reach.position)
        towers = [base] if lift is None else [base, np.array(lift.small_position)]
        _unstack(run)
        _clear_shadows(run, towers)
        dets = run.detect()
        by_distance = sorted(dets, key=lambda n: float(np.linalg.norm(dets[n].position[:2] - base)))
        if lift is None:
            goal_height = min(reach.blocks, len(names))
            order = by_distance[:goal_height]
            _arrange(run, order, {n: (base, 0) for n in order}, stack=True)
        else:
            # the report's strategy: a high tower, a small tower apart, the small one lifted onto it
            goal_height = min(lift.blocks, len(names))
            small_n = goal_height - lift.high
            high, small = by_distance[: lift.high], by_distance[lift.high : lift.high + small_n]
            small_xy = np.array(lift.small_position)
            places = {n: (base, 0) for n in high} | {n: (small_xy, 1) for n in small}
            _arrange(run, high + small, places, stack=True, yaws={1: lift.small_yaw})
            _lift_column(run, high, small, lift.pitch)
        height = _stack_height(truth(), base)
        ok = height >= goal_height
    final = _truth(world)
    knocked = tuple(n for n, d in final.items() if not d.upright)
    ok = ok and not knocked
    errors = [float(np.linalg.norm(final[n].position[:2] - c[:2])) for n, c in run.targets.items() if n in final]
    success = bool(ok and (world.physical or not world.tipped) and run.elapsed <= run.budget)
    return TaskResult(
        task=task,
        seed=seed,
        n_blocks=len(names),
        success=success,
        blocks_handled=run.handled,
        motion_time=run.mover.motion_time,
        planning_time=run.mover.planning_time,
        failures=tuple(run.failures),
        tipped=tuple(world.tipped),
        height=height,
        goal_height=goal_height,
        budget=run.budget,
        wall_time=time.perf_counter() - t_wall,
        world=kind,
        level=level,
        placement_error_mean=float(np.mean(errors)) if errors else float("nan"),
        placement_error_max=float(np.max(errors)) if errors else float("nan"),
        dropped=tuple(getattr(world, "dropped", ())),
        knocked_over=knocked,
        max_tracking_error=float(getattr(world, "max_tracking_error", 0.0)),
        sim_time=float(getattr(world, "sim_time", world.clock)),
        physics_wall_time=float(getattr(world, "wall_time", 0.0)),
        final_blocks=tuple(_block_record(b) for b in sorted(world.block_states(), key=lambda b: b.name)),
        max_torque_fraction=_max_fraction(run.mover.motions),
        compensation=bool(getattr(getattr(world, "params", None), "compensation", False)),
        motions=tuple(run.mover.motions),
        record=_finish_record(world, task, seed, success, level),
    )


def _max_fraction(motions: list[Motion]) -> float:
    """The largest torque fraction of the motions (NaN when none has one)."""
    values = [m.torque_fraction for m in motions if math.isfinite(m.torque_fraction)]
    return float(max(values)) if values else float("nan")


def _finish_record(world: World, task: int, seed: int, success: bool, level: int) -> RunRecord | None:
    """The world's record with the blocks where they came to rest and what the run was."""
    rec = world.recorder
    if rec is None:
        return None
    rec.blocks_at(world.clock, {b.name: b.T for b in world.block_states()})
    rec.record.info.update({"task": task, "seed": seed, "level": level, "success": success})
    return rec.record


def _finish(world: World) -> None:
    """Open the gripper if it still holds a block, and let everything come to rest."""
    if world.held is not None:
        world.release()
    world.settle()


def _truth(world: World) -> dict[str, Detection]:
    """Every block as the world holds it (exact, tilted ones as they lie), as detections."""
    from rx200_opt.sim.base import wrap_quarter
    from rx200_opt.sim.detector import yaw_and_tilt

    out = {}
    for b in world.block_states():
        yaw, tilt = yaw_and_tilt(b.T[:3, :3])
        out[b.name] = Detection(b.name, b.color, b.size, b.T[:3, 3].copy(), wrap_quarter(yaw), tilt)
    return out


def _block_record(b) -> dict:
    """A block at the end, for the JSON: name, colour, size, position [m] and roll-pitch-yaw [rad]."""
    import pinocchio as pin

    rpy = pin.rpy.matrixToRpy(np.ascontiguousarray(b.T[:3, :3]))
    return {"name": b.name, "color": b.color, "size": float(b.size), "position": [float(v) for v in b.T[:3, 3]],
            "rpy": [float(v) for v in rpy]}  # fmt: skip
