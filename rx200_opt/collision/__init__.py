"""Collision checking of the RX-200 against itself, the board, the blocks and the carried block.

Pinocchio's ``GeometryModel`` holds coal shapes: the URDF's collision primitives, a box for the
carried block, the board as a slab under z = 0 and one box per block. The stage is in five parts:

- :mod:`~rx200_opt.collision.model`: the geometry model (:class:`CollisionModel`), which pairs are
  checked (:data:`ALLOWED_COLLISIONS`, :data:`CARRIED_ALLOWED`, :data:`BOARD_LINK`), following the scene;
- :mod:`~rx200_opt.collision.verdicts`: free or not, for a configuration, a batch or an edge
  (:class:`VerdictBackend`, coal's :class:`CoalVerdicts`), the order an edge's samples are checked in
  (:func:`bisection_order`), the named contacts;
- :mod:`~rx200_opt.collision.limits`: the joint-limit box the checker tests
  (:class:`~rx200_opt.collision.limits.JointLimits`);
- :mod:`~rx200_opt.collision.distances`: the closest pair, the pairs within a distance and their
  joint gradients (for the trajectory optimiser);
- :mod:`~rx200_opt.collision.separation`: the compiled separating-axis screen of many
  configurations at once, which batches and distances go through first;

and :class:`CollisionChecker` (:mod:`~rx200_opt.collision.checker`), the one object callers use.
The report (section II.C.1, eqs. 18-20) approximates links and blocks by cylinders and skips
adjacent links; :mod:`rx200_opt.report_cylinders` keeps its test for comparison. Here every pair that
can touch is checked, except the allowed ones, and a pair collides when its distance is below the
margin. The threads' semantics are in ``docs/collision.md``.
"""

from rx200_opt.collision.checker import SCREEN_FROM, CollisionChecker
from rx200_opt.collision.model import ALLOWED_COLLISIONS, BOARD_LINK, CARRIED_ALLOWED, CollisionModel, SceneChange
from rx200_opt.collision.verdicts import MAX_EDGE_SAMPLES, CoalVerdicts, NamedContacts, VerdictBackend, bisection_order

__all__ = [
    "ALLOWED_COLLISIONS",
    "BOARD_LINK",
    "CARRIED_ALLOWED",
    "MAX_EDGE_SAMPLES",
    "SCREEN_FROM",
    "CoalVerdicts",
    "CollisionChecker",
    "CollisionModel",
    "NamedContacts",
    "SceneChange",
    "VerdictBackend",
    "bisection_order",
]
