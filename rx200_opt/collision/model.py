"""The collision geometry model: the robot's primitives, the board, the blocks, the carried block, the pairs.

:class:`CollisionModel` builds one Pinocchio ``GeometryModel`` of coal shapes: the URDF's collision
primitives, one box for the carried block (on the ``ee_grasp`` frame's joint), the board as a slab
under z = 0 and one box per resting block, reused for blocks of its size. It follows a
:class:`~rx200_opt.scene.Scene`: :meth:`CollisionModel.sync` moves, parks or activates the block
objects and returns what changed (:class:`SceneChange`), which each verdict and distance backend
applies to its own data. Only a block of a size never seen before extends the model.

Pairs checked (the report, section II.C.1, skips adjacent links as :data:`ALLOWED_COLLISIONS` does):

- self-collision: every two robot links not in :data:`ALLOWED_COLLISIONS`;
- the board: every robot link except :data:`BOARD_LINK` (which stands on it);
- blocks: every robot link; blocks are not checked against each other (they rest on each other);
- the carried block: every robot link except those in :data:`CARRIED_ALLOWED` (the gripper it
  sits in and the fingers that hold it), the board and the resting blocks.

The objects that move with the joints (the links, then the carried block) lead the model, and the
pairs among them lead the pair list: a verdict backend can then hold the moving part as a small
model over that prefix.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from rx200_opt.errors import InputError, SceneError
from rx200_opt.robot import TOOL_FRAME, Robot
from rx200_opt.scene import LARGE_BLOCK, Scene

#: Robot link pairs never checked against each other, with the reason (like an SRDF's
#: ``disable_collisions``). Adjacent links touch at their joint by construction, and their
#: relative motion is bounded by the joint limits (the report does the same); links joined by
#: fixed joints are one rigid body. Every other pair of links is checked.
ALLOWED_COLLISIONS: tuple[tuple[str, str, str], ...] = (
    ("base_link", "shoulder_link", "adjacent: the waist joint"),
    ("shoulder_link", "upper_arm_link", "adjacent: the shoulder joint"),
    ("upper_arm_link", "forearm_link", "adjacent: the elbow joint"),
    ("forearm_link", "wrist_link", "adjacent: the wrist_angle joint"),
    ("wrist_link", "gripper_link", "adjacent: the wrist_rotate joint"),
    ("wrist_link", "left_finger_link", "adjacent: the wrist_rotate joint (the finger is fixed to the gripper)"),
    ("wrist_link", "right_finger_link", "adjacent: the wrist_rotate joint (the finger is fixed to the gripper)"),
    ("gripper_link", "left_finger_link", "rigid: fixed finger joint"),
    ("gripper_link", "right_finger_link", "rigid: fixed finger joint"),
    ("left_finger_link", "right_finger_link", "rigid: both fingers fixed to the gripper"),
)

#: Robot links the carried block is not checked against: the gripper it sits in and the fingers
#: that hold it.
CARRIED_ALLOWED: tuple[str, ...] = ("gripper_link", "left_finger_link", "right_finger_link")

#: The link that stands on the board and is therefore not checked against it.
BOARD_LINK = "base_link"

#: The board as an obstacle: a slab under z = 0 [m], far wider than the arm reaches (the table goes on
#: past the board's bounds, which only say where blocks may be).
TABLE = (4.0, 4.0, 1.0)

#: Where unused block objects wait [m]: far from everything, so a broadphase drops them at once.
PARKED = np.array([0.0, 0.0, -100.0])


def box(size: float) -> coal.Box:
    """A cube of edge ``size`` [m] with its local AABB computed (a fresh ``coal.Box`` has none yet)."""
    out = coal.Box(size, size, size)
    out.computeLocalAABB()
    return out


@dataclass
class Slot:
    """One box in the geometry model, reused for blocks of its size.

    Attributes:
        gid: Its geometry object's index.
        size: Edge length [m].
        carried: Whether it is the carried block's object.
        name: The block it holds now (None: parked).
        pose_key: The pose it was last placed at (to skip placing it again).
    """

    gid: int
    size: float
    carried: bool
    name: str | None = None
    pose_key: tuple[float, ...] | None = None


@dataclass(frozen=True)
class SceneChange:
    """What one :meth:`CollisionModel.sync` changed, for the backends to apply to their own data.

    Attributes:
        structural: The model grew (a block of a new size): every backend remakes its data, which
            then starts with every pair active and every object enabled.
        changed: Indices of the pairs whose activation flipped (against all active after a
            structural change); :attr:`CollisionModel.active` has the new flags.
        moved: Geometry objects placed anew (blocks moved, parked or assigned; the carried block).
        toggled: Geometry objects enabled or disabled (against all enabled after a structural change);
            :attr:`CollisionModel.enabled` has the new flags.
        carried_shape: The carried block's new box when its size changed, else None.
    """

    structural: bool
    changed: np.ndarray
    moved: list[int] = field(default_factory=list)
    toggled: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    carried_shape: coal.Box | None = None


def follow_activations(gd: pin.GeometryData, model: CollisionModel, change: SceneChange) -> None:
    """Set the pairs a change touched active or not in ``gd``, as ``model`` has them now."""
    active = model.active
    for k in change.changed.tolist():
        if active[k]:
            gd.activateCollisionPair(k)
        else:
            gd.deactivateCollisionPair(k)


def exclusion_names(scene: Scene, names: Iterable[str] | str) -> frozenset[str]:
    """Block names to leave out of the checks, each a resting or the carried block of ``scene``.

    Raises:
        InputError: A name that is not a string.
        SceneError: A name that is neither a resting nor the carried block.
    """
    try:
        out = frozenset([names] if isinstance(names, str) else names)
    except TypeError:
        raise InputError(f"names must be block names (str), got {names!r}") from None
    if not all(isinstance(n, str) for n in out):
        raise InputError(f"names must be block names (str), got {sorted(map(repr, out))}")
    carried = scene.carried
    known = set(scene.blocks) | ({carried.name} if carried is not None else set())
    unknown = sorted(n for n in out if n not in known)
    if unknown:
        raise SceneError(
            f"cannot exclude {', '.join(map(repr, unknown))}: not in the scene; "
            f"blocks: {', '.join(sorted(known)) or 'none'}"
        )
    return out


class CollisionModel:
    """The geometry model of a robot and a scene's blocks, following the scene.

    Args:
        robot: The robot model (its URDF's collision primitives are used).
        allowed: Robot link pairs never checked (see :data:`ALLOWED_COLLISIONS`).

    Attributes:
        robot: The robot.
        model: The robot's Pinocchio model.
        geometry: The Pinocchio geometry model (every backend reads it; only this class changes it).
        allowed_pairs: The allowed link pairs, as sets of two names.
        allowed_entries: The allowed entries as given (for a copy of the model).
        n_robot: Robot link objects (geometry indices ``0 .. n_robot - 1``).
        n_moving: Objects that move with the joints: the links and the carried block.
        board: The board's geometry index.
        carried: The carried block's slot.
        pairs: Every pair's geometry indices (P, 2), in the model's pair order.
        active: Which pairs are checked now (P,) bool (blocks in use, not excluded).
        enabled: Which objects take part now (G,) bool.
        geom_joint: Each object's parent joint (G,).
        supports: Per joint, which joint velocities move its body (njoints, nv) of 0/1.
        stamp: ``(id(scene), scene.version, excluded)`` at the last sync (None before the first).
    """

    def __init__(self, robot: Robot, allowed: Iterable[tuple[str, ...]] = ALLOWED_COLLISIONS) -> None:
        self.robot = robot
        self.model = robot.model
        self.slots: list[Slot] = []
        self.stamp: tuple[int, int, frozenset[str]] | None = None
        self._screen: tuple[tuple | None, Any] | None = None
        self._arms: tuple[tuple | None, np.ndarray] | None = None  # lever_arms() at a stamp
        gm = pin.buildGeomFromUrdfString(self.model, robot.urdf_text, pin.GeometryType.COLLISION)
        self.geometry = gm
        self.n_robot = gm.ngeoms
        link_of = [self.model.frames[g.parentFrame].name for g in gm.geometryObjects]
        self.names: list[str] = list(link_of)
        allowed_set = self._check_allowed(allowed, set(link_of))
        # self-collision: different links, not allowed
        for i in range(self.n_robot):
            for j in range(i + 1, self.n_robot):
                if link_of[i] != link_of[j] and frozenset((link_of[i], link_of[j])) not in allowed_set:
                    gm.addCollisionPair(pin.CollisionPair(i, j))
        self._add_carried_and_board(link_of)
        self.reindex()

    def _check_allowed(self, allowed: Iterable[tuple[str, ...]], links: set[str]) -> set[frozenset[str]]:
        """The allowed pairs as sets of names, every name a robot link (InputError otherwise)."""
        allowed_set: set[frozenset[str]] = set()
        try:
            allowed = list(allowed)
        except TypeError:
            raise InputError(f"allowed must be an iterable of (link, link, ...) tuples, got {allowed!r}") from None
        for entry in allowed:
            if not isinstance(entry, tuple | list) or len(entry) < 2:
                raise InputError(f"allowed-collision entry {entry!r} must be a tuple (link_a, link_b[, reason])")
            a, b = entry[0], entry[1]
            for name in (a, b):
                if name not in links:
                    raise InputError(
                        f"allowed-collision entry {entry!r}: {name!r} is not a robot link with collision "
                        f"geometry; those are: {', '.join(sorted(links))}"
                    )
            allowed_set.add(frozenset((a, b)))
        for name in (*CARRIED_ALLOWED, BOARD_LINK):
            if name not in links:
                raise InputError(f"the URDF has no link {name!r} with collision geometry, which the checker needs")
        self.allowed_pairs = frozenset(allowed_set)
        self.allowed_entries = tuple(tuple(e) for e in allowed)
        return allowed_set

    def _add_carried_and_board(self, link_of: list[str]) -> None:
        """The carried block's object right after the links (its pairs with them after theirs), then the board."""
        gm, model = self.geometry, self.model
        fid = self.robot.frame_id(TOOL_FRAME)
        self.tool_joint = model.frames[fid].parentJoint
        self.tool_placement = model.frames[fid].placement.copy()
        carried = pin.GeometryObject("carried", self.tool_joint, fid, pin.SE3(np.eye(3), PARKED), box(LARGE_BLOCK))
        self.carried = Slot(gm.addGeometryObject(carried), LARGE_BLOCK, carried=True)
        self.names.append("carried")
        for i in range(self.n_robot):
            if link_of[i] not in CARRIED_ALLOWED:
                gm.addCollisionPair(pin.CollisionPair(i, self.carried.gid))
        # A box, not coal.Halfspace: the broadphase ignores the margin for half-spaces.
        top = pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.5 * TABLE[2]]))
        self.board = gm.addGeometryObject(pin.GeometryObject("board", 0, 0, top, coal.Box(*TABLE)))
        self.names.append("board")
        for i in range(self.n_robot):
            if link_of[i] != BOARD_LINK:
                gm.addCollisionPair(pin.CollisionPair(i, self.board))
        # the carried block second in its pairs with the board and the blocks, as names are listed
        gm.addCollisionPair(pin.CollisionPair(self.board, self.carried.gid))
        self.n_moving = self.carried.gid + 1
        self.slots.append(self.carried)

    def _add_slot(self, size: float) -> Slot:
        """Append a resting-block box of edge ``size`` [m] and its pairs to the geometry model (parked)."""
        gm = self.geometry
        park = pin.SE3(np.eye(3), PARKED + np.array([0.0, 0.0, -(len(self.slots) * 1.0)]))
        obj = pin.GeometryObject(f"block_{len(self.slots)}", 0, 0, park, box(size))
        gid = gm.addGeometryObject(obj)
        self.names.append(obj.name)
        for i in range(self.n_robot):
            gm.addCollisionPair(pin.CollisionPair(i, gid))
        gm.addCollisionPair(pin.CollisionPair(gid, self.carried.gid))
        slot = Slot(gid, size, carried=False)
        self.slots.append(slot)
        return slot

    def reindex(self) -> None:
        """Remake the pair table, the joints of the objects and the supports after the model grew."""
        gm, model = self.geometry, self.model
        self.pairs = np.array([(p.first, p.second) for p in gm.collisionPairs], dtype=np.intp).reshape(-1, 2)
        self.geom_joint = np.array([g.parentJoint for g in gm.geometryObjects], dtype=np.intp)
        supports = np.zeros((model.njoints, model.nv))
        for j in range(model.njoints):
            for i in model.supports[j]:
                if i > 0:
                    v, nv = model.joints[i].idx_v, model.joints[i].nv
                    supports[j, v : v + nv] = 1.0
        self.supports = supports
        self.active = np.ones(len(self.pairs), dtype=bool)
        self.enabled = np.ones(gm.ngeoms, dtype=bool)
        among_moving = np.all(self.pairs < self.n_moving, axis=1)
        self.n_moving_pairs = len(among_moving) if among_moving.all() else int(np.argmin(among_moving))
        if among_moving[self.n_moving_pairs :].any():  # the construction order guarantees it
            raise RuntimeError("internal: the pairs among moving objects must lead the geometry model")

    # ------------------------------------------------------------------ following the scene
    def sync(self, scene: Scene, excluded: frozenset[str]) -> SceneChange | None:
        """Bring the block objects in line with ``scene`` and the exclusions; None when nothing changed."""
        stamp = (id(scene), scene.version, excluded)
        if stamp == self.stamp:
            self.stamp = stamp  # the same values, this exclusion object: the checker's identity test passes
            return None
        moved: list[int] = []
        structural = self._place_blocks(scene, moved)
        carried_shape = self._place_carried(scene, moved)
        if structural:
            self.reindex()
        active_geom = np.ones(self.geometry.ngeoms, dtype=bool)
        for slot in self.slots:
            active_geom[slot.gid] = slot.name is not None and slot.name not in excluded
        active = active_geom[self.pairs[:, 0]] & active_geom[self.pairs[:, 1]]
        changed = np.nonzero(active != self.active)[0]
        toggled = np.flatnonzero(active_geom != self.enabled)
        self.active, self.enabled = active, active_geom
        self.stamp = stamp
        return SceneChange(structural, changed, moved, toggled, carried_shape)

    def _place_blocks(self, scene: Scene, moved: list[int]) -> bool:
        """Park the slots of blocks gone or resized, place every block; whether the model grew."""
        structural = False
        by_name = {s.name: s for s in self.slots if s.name is not None and not s.carried}
        blocks = scene.blocks
        objects = self.geometry.geometryObjects
        for name, slot in by_name.items():
            block = blocks.get(name)
            if block is None or block.size != slot.size:
                slot.name, slot.pose_key = None, None
                objects[slot.gid].placement = pin.SE3(np.eye(3), PARKED)
                moved.append(slot.gid)
        for name, block in blocks.items():
            held = by_name.get(name)
            if held is None or held.name != name:
                held = next((s for s in self.slots if s.name is None and not s.carried and s.size == block.size), None)
                if held is None:
                    held = self._add_slot(block.size)
                    objects = self.geometry.geometryObjects
                    structural = True
                held.name = name
            key = (*block.position, block.yaw)
            if key != held.pose_key:
                held.pose_key = key
                objects[held.gid].placement = pin.SE3(block.pose)
                moved.append(held.gid)
        return structural

    def _place_carried(self, scene: Scene, moved: list[int]) -> coal.Box | None:
        """Give the carried object the carried block's size and grasp; its new box when the size changed."""
        carried, slot = scene.carried, self.carried
        slot.name = None if carried is None else carried.name
        if carried is None:
            return None
        shape = None
        if carried.size != slot.size:
            shape = box(carried.size)  # one carried object for every size: a new box
            self.geometry.geometryObjects[slot.gid].geometry = shape
            slot.size, slot.pose_key = carried.size, None
        T = self.tool_placement * pin.SE3(scene.T_grasp_carried)
        key = tuple(T.homogeneous.ravel())
        if key != slot.pose_key:
            slot.pose_key = key
            self.geometry.geometryObjects[slot.gid].placement = T
            moved.append(slot.gid)
        return shape

    # ------------------------------------------------------------------ names
    def display(self, gid: int) -> str:
        """The name of geometry object ``gid``: a link, ``"board"``, a block, or ``"NAME (carried)"``."""
        if gid < self.n_robot or gid == self.board:
            return self.names[gid]
        slot = next(s for s in self.slots if s.gid == gid)
        return f"{slot.name} (carried)" if slot.carried else str(slot.name)

    def pair_name(self, k: int) -> tuple[str, str]:
        """The two names of pair ``k``."""
        return self.display(int(self.pairs[k, 0])), self.display(int(self.pairs[k, 1]))

    def pair_names(self, pairs: object) -> list[tuple[str, str]]:
        """The names of pairs by index (validated as :meth:`pair_indices`)."""
        return [self.pair_name(int(k)) for k in self.pair_indices(pairs)]

    def active_pair_names(self) -> list[tuple[str, str]]:
        """Every pair of names checked now (robot links, ``"board"``, blocks), in model order."""
        return [self.pair_name(k) for k in np.flatnonzero(self.active).tolist()]

    def pair_indices(self, pairs: object) -> np.ndarray:
        """Pair indices (k,) into the model's pair list, validated (InputError naming the bad ones)."""
        try:
            arr = np.asarray(pairs)
        except (TypeError, ValueError) as exc:
            raise InputError(f"pairs must be pair indices (integers), got {pairs!r}") from exc
        if arr.size and arr.dtype.kind not in "iu":
            raise InputError(f"pairs must be pair indices (integers), got {pairs!r}")
        idx = arr.astype(np.intp).reshape(-1) if arr.size else np.zeros(0, dtype=np.intp)
        bad = (idx < 0) | (idx >= len(self.pairs))
        if bad.any():
            raise InputError(
                f"pairs index {int(idx[np.argmax(bad)])} is not a pair of this checker (0 to {len(self.pairs) - 1})"
            )
        return idx

    def lever_arms(self) -> np.ndarray:
        """Per joint, a bound [m] on how far from its axis any enabled moving shape's point can be (nv,).

        For a joint, the largest sum over the chain from it to a shape's joint of the joint offsets
        (the URDF's origins), plus the shape's farthest point from its own joint (its placement and
        its local bounding sphere). Computed once per :attr:`stamp` (until the scene, the carried
        block or the exclusions change); each call returns a copy of its own.
        """
        cached = self._arms
        if cached is None or cached[0] != self.stamp:
            cached = (self.stamp, self._lever_arms())
            self._arms = cached
        return cached[1].copy()

    def _lever_arms(self) -> np.ndarray:
        """:meth:`lever_arms` computed."""
        model, gm = self.model, self.geometry
        far: dict[int, float] = {}  # joint -> farthest point of its shapes from its origin
        for gid in np.flatnonzero(self.enabled[: self.n_moving]).tolist():
            g = gm.geometryObjects[gid]
            joint = int(g.parentJoint)
            if joint == 0:
                continue
            shape = g.geometry
            shape.computeLocalAABB()
            reach = (
                float(np.linalg.norm(g.placement.translation))
                + float(np.linalg.norm(g.placement.rotation @ shape.aabb_center))
                + float(shape.aabb_radius)
            )
            far[joint] = max(far.get(joint, 0.0), reach)
        out = np.zeros(model.nv)
        for j in range(1, model.njoints):
            best = 0.0
            for k, reach in far.items():
                if j not in model.supports[k]:
                    continue
                length, i = 0.0, k
                while i != j:  # the offsets from joint j down to joint k
                    length += float(np.linalg.norm(model.jointPlacements[i].translation))
                    i = model.parents[i]
                best = max(best, length + reach)
            v, nv = model.joints[j].idx_v, model.joints[j].nv
            out[v : v + nv] = best
        return out

    def screen(self) -> Any:
        """The separating-axis screen (:class:`~rx200_opt.collision.separation.PairBounds`) of the active pairs now.

        Made on first use (it compiles with numba) and again after each sync that changed something.
        """
        cached = self._screen
        if cached is None or cached[0] != self.stamp:  # a new geometry model comes with a new stamp too
            from rx200_opt.collision.separation import PairBounds  # numba, on first use

            cached = (self.stamp, PairBounds(self.model, self.geometry, self.pairs[self.active]))
            self._screen = cached
        return cached[1]
