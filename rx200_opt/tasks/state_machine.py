"""The report's pick-and-place state machine (section II.D, Algorithms 3 and 4) and its loops.

Each loop detects, sorts, handles the first block not yet where it belongs and detects again; a
failure is recorded with its reason (:meth:`TaskRun.fail`) and the loop goes on until it is done,
the time budget is spent, or every remaining block has failed :data:`MAX_ATTEMPTS` times. The
tasks of :mod:`~rx200_opt.tasks.missions` are sequences of these loops.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from rx200_opt.errors import RX200Error
from rx200_opt.scene import LARGE_BLOCK, SMALL_BLOCK
from rx200_opt.sim.base import World
from rx200_opt.sim.detector import Detection
from rx200_opt.tasks.belief import Belief
from rx200_opt.tasks.motion import Mover
from rx200_opt.tasks.primitives import Held, NoGraspError, pick, place, recover
from rx200_opt.tasks.result import Failure
from rx200_opt.tasks.scenes import SLOT_REACH, drop_slots, slots_by_reach

#: Tries per block before the task gives up on it.
MAX_ATTEMPTS = 3

#: Blocks tried in turn to make room for a boxed-in block (:meth:`TaskRun.make_room`).
ROOM_TRIES = 4

#: Half-width of the corridor a tall tower blocks for the arm reaching past it [m]: the tower's
#: half-diagonal, the links' radius and the margin, rounded up.
SHADOW_CLEARANCE = 0.07

#: A block counts as at its place when its centre is this close in x and y [m].
PLACE_TOLERANCE = 0.015

#: A block counts as standing on another when its centre is this close to the other's in x and y [m]
#: (and its bottom at the other's top); wider than :data:`PLACE_TOLERANCE` since both detections are
#: noisy, and a block whose centre really overhangs its support tips over anyway.
STACK_TOLERANCE = 0.025


@dataclass
class TaskRun:
    """One task run's state: the world, the mover and what the state machine believes.

    Attributes:
        task: Task number (1-5).
        seed: Seed of the run.
        world: The world the run plays in (its :class:`~rx200_opt.sim.base.World` interface only).
        mover: Plans, times and plays the motions (its clocks are the run's time); its belief
            (:attr:`Mover.belief`) is what the state machine knows of the blocks.
        budget: Time budget, motion plus planning [s].
        align: Whether every pick uses the align step.
        failures: Every failure, in order.
        attempts: Failed attempts per block.
        handled: Pick-and-place operations that completed.
        targets: Where the state machine last put each block: centre (3,) [m].
        placed: The blocks at their places in the loop now running (never moved to make room).
    """

    task: int
    seed: int
    world: World
    mover: Mover
    budget: float
    align: bool
    failures: list[Failure] = field(default_factory=list)
    attempts: dict[str, int] = field(default_factory=dict)
    handled: int = 0
    targets: dict[str, np.ndarray] = field(default_factory=dict)
    placed: set[str] = field(default_factory=set)

    @property
    def belief(self) -> Belief:
        """What the state machine believes of the blocks (:mod:`~rx200_opt.tasks.belief`)."""
        return self.mover.belief

    @property
    def elapsed(self) -> float:
        """Task time so far: motion plus planning [s]."""
        return self.mover.motion_time + self.mover.planning_time

    def out_of_time(self) -> bool:
        """Whether the time budget is spent."""
        return self.elapsed >= self.budget

    def detect(self) -> dict[str, Detection]:
        """Look again: the believed resting blocks by name (the held ones left out)."""
        return self.belief.detect()

    def fail(self, block: str | None, exc: Exception) -> None:
        """Record a failure of ``block``'s step, let go of any block and get the arm clear."""
        text = str(exc)
        step = text.split(":", 1)[0] if ":" in text else "task"
        self.failures.append(Failure(self.elapsed, block, step, text))
        if self.world.recorder is not None:
            self.world.recorder.event("failure", self.world.clock, block=block, detail=text)
        if block is not None:
            self.attempts[block] = self.attempts.get(block, 0) + 1
        # whatever happened, do not keep holding a block, and get the arm clear for the next plan; a
        # block let go of here, or one that fell, is looked for again in the next frame
        if self.world.holding:
            self.world.release()
        self.belief.lost()
        recover(self.mover)

    def give_up(self, name: str) -> bool:
        """Whether block ``name`` has failed :data:`MAX_ATTEMPTS` times."""
        return self.attempts.get(name, 0) >= MAX_ATTEMPTS

    def move(
        self, d: Detection, xy: np.ndarray, z: float, support: tuple[str, ...] = (), yaw: float | None = 0.0
    ) -> bool:
        """Pick ``d`` and place its centre at (xy, z + size/2); True on success."""
        try:
            pr = pick(self.mover, d, do_align=self.align)
        except NoGraspError as exc:
            self.fail(d.name, exc)
            self.make_room(exc.blockers, (d.name, *support))
            return False
        except RX200Error as exc:
            self.fail(d.name, exc)
            return False
        try:
            self.belief.picked()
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
        self.belief.placed(d.name, c, 0.0 if yaw is None else float(yaw))
        self.belief.refresh()
        self.handled += 1
        return True

    def make_room(self, blockers: tuple[str, ...], keep: tuple[str, ...]) -> bool:
        """Move one of ``blockers`` that may move (none of ``keep``, :attr:`placed`, a stack) to a drop slot.

        A block boxed in by its neighbours at tight spacing has no free grasp; once one of the
        neighbours its grasps ran into is moved away, it may have one. A neighbour boxed in itself
        adds the blocks its own grasps ran into, up to :data:`ROOM_TRIES` tries in all.

        Returns:
            Whether a block was moved.
        """
        dets = self.detect()
        queue, tried = list(blockers), set(keep)
        while queue and len(tried) < len(keep) + ROOM_TRIES:
            name = queue.pop(0)
            if name in tried or not self._may_move(dets, name):
                continue
            tried.add(name)
            try:
                if self._move_to_slot(dets, name):
                    return True
            except NoGraspError as exc:
                self.fail(name, exc)
                queue += [n for n in exc.blockers if n not in tried]
        return False

    def _may_move(self, dets: dict[str, Detection], name: str) -> bool:
        """Whether block ``name`` may be moved to make room: believed, not at its place, not in a stack."""
        d = dets.get(name)
        return (d is not None and name not in self.placed and not self.give_up(name)
                and top_of_column(dets, d) is None and d.position[2] - d.size / 2 < 0.003)  # fmt: skip

    def _move_to_slot(self, dets: dict[str, Detection], name: str) -> bool:
        """Move block ``name`` to a free drop slot within reach, its size's side first (task 1's rule).

        Raises:
            NoGraspError: The block has no free grasp (the caller tries the blocks in its way).
        """
        side = 1 if dets[name].size > 0.5 * (LARGE_BLOCK + SMALL_BLOCK) else -1
        slots = [s for s in drop_slots(side, 16) + drop_slots(-side, 16) if float(np.hypot(*s)) <= SLOT_REACH]
        slot = next((s for s in slots if is_free(s, dets)), None)
        if slot is None:
            return False
        try:
            pr = pick(self.mover, dets[name], do_align=self.align)
        except NoGraspError:
            raise
        except RX200Error as exc:
            self.fail(name, exc)
            return False
        try:
            self.belief.picked()
            c = np.array([slot[0], slot[1], pr.held.size / 2])
            place(self.mover, pr.held, c, yaw=0.0)
        except RX200Error as exc:
            self.fail(name, exc)
            return False
        self.targets[name] = c
        self.belief.placed(name, c, 0.0)
        self.belief.refresh()
        self.handled += 1
        return True


def is_free(xy: np.ndarray, dets: dict[str, Detection], ignore: tuple[str, ...] = ()) -> bool:
    """Whether no detected block (but those in ``ignore``) stands within 0.05 m of ``xy``."""
    return all(np.linalg.norm(d.position[:2] - xy) > 0.05 for n, d in dets.items() if n not in ignore)


def move_aside(run: TaskRun, side_of: Callable[[Detection], int]) -> None:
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
        if run.belief.perception == "camera":
            # a block believed under another is taken after the one on it (the camera sees the lower
            # block of a stack beside the top one: the fingers must not close on both). The oracle
            # keeps its results of before, bit for bit: in MuJoCo it sees only the top.
            todo = [d for d in todo if top_of_column(dets, d) is None] or todo
        todo.sort(key=lambda d: float(np.hypot(*d.position[:2])))  # by distance, as the report
        d = todo[0]
        side = side_of(d)
        slots = drop_slots(side, 16)
        while used[side] < len(slots) and not is_free(slots[used[side]], dets):
            used[side] += 1
        if used[side] >= len(slots):
            run.fail(d.name, RX200Error(f"task {run.task}: no free drop slot left on side {side}"))
            continue
        if run.move(d, slots[used[side]], 0.0):
            used[side] += 1


def arrange(
    run: TaskRun,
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
        run.placed = set(placed)
        if chosen is None:
            return
        d, xy, z, support, yaw = chosen
        if run.give_up(d.name):
            return
        rider = top_of_column(dets, d)
        if rider is not None:
            # something stands on the block to move: clear the column from its top first
            slot = next((s for s in drop_slots(-1, 16) + drop_slots(1, 16) if is_free(s, dets)), None)
            if slot is None or run.give_up(rider.name):
                run.fail(rider.name, RX200Error(f"task {run.task}: cannot clear {rider.name} off {d.name}"))
                return
            run.move(rider, slot, 0.0)
            continue
        keep = (d.name, *placed)
        blocker = next((o for n, o in dets.items() if n not in keep and not is_free(xy, {n: o})), None)
        if blocker is not None:
            if run.give_up(blocker.name):
                return
            slot = next((s for s in drop_slots(-1, 16) + drop_slots(1, 16) if is_free(s, dets)), None)
            if slot is None:
                run.fail(blocker.name, RX200Error(f"task {run.task}: no free slot to clear {blocker.name} to"))
                return
            run.move(blocker, slot, 0.0)
            continue
        run.move(d, xy, z, support=support, yaw=yaw)


def in_shadow(xy: np.ndarray, tower: np.ndarray, clearance: float = SHADOW_CLEARANCE) -> bool:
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


def clear_shadows(run: TaskRun, towers: list[np.ndarray]) -> None:
    """Before tall towers rise, move every block they would hide from the arm to a drop slot."""
    while not run.out_of_time():
        dets = run.detect()
        shadowed = [
            d for d in dets.values() if any(in_shadow(d.position[:2], t) for t in towers) and not run.give_up(d.name)
        ]
        if not shadowed:
            return
        # nearest first; a block that failed goes behind the others (boxed in by neighbours at tight
        # spacing, it may be free once they are moved)
        d = min(shadowed, key=lambda d: (run.attempts.get(d.name, 0), float(np.hypot(*d.position[:2]))))
        slots = [s for s in drop_slots(-1, 16) + drop_slots(1, 16) if float(np.hypot(*s)) <= SLOT_REACH]
        slot = next((s for s in slots if is_free(s, dets)), None)
        if slot is None:
            run.fail(d.name, RX200Error(f"task {run.task}: no free drop slot to clear {d.name} to"))
            return
        run.move(d, slot, 0.0)


def unstack(run: TaskRun) -> None:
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
        slot = next((s for s in slots_by_reach() if is_free(s, dets)), None)
        if slot is None:
            run.fail(d.name, RX200Error(f"task {run.task}: no free drop slot to take {d.name} off its stack"))
            return
        run.move(d, slot, 0.0)


def lift_column(run: TaskRun, high: list[str], small: list[str], pitch: float) -> None:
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
        column = resting_on(dets, bottom)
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
            run.belief.placed(n, run.targets[n].copy(), dets[n].yaw)
            z += size
        run.belief.refresh()
        run.handled += 1
        return


def resting_on(dets: dict[str, Detection], d: Detection) -> list[Detection]:
    """The detected blocks standing on ``d`` (bottom at its top, centre over it)."""
    top = d.position[2] + d.size / 2
    return [
        o
        for o in dets.values()
        if o.name != d.name
        and abs(o.position[2] - o.size / 2 - top) < 0.003
        and np.linalg.norm(o.position[:2] - d.position[:2]) < STACK_TOLERANCE
    ]


def top_of_column(dets: dict[str, Detection], d: Detection) -> Detection | None:
    """The highest block of the column standing on ``d``, or None when nothing stands on it."""
    top = None
    on = resting_on(dets, d)
    while on:
        top = on[0]
        on = resting_on(dets, top)
    return top


def stack_height(dets: dict[str, Detection], xy: npt.ArrayLike) -> int:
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
