"""Compatibility names: the worlds live in :mod:`rx200_opt.sim`; ``World`` here is the kinematic one.

Kept so that lab scripts written against ``rx200_opt.world`` keep running; new code imports from
:mod:`rx200_opt.sim` (:class:`~rx200_opt.sim.KinematicWorld`, :class:`~rx200_opt.sim.MujocoWorld`).
"""

from rx200_opt.sim.base import (
    BlockState,
    Execution,
    Grasp,
    GripperGeometry,
    Settle,
    block_corners,
    closed_block_pose,
    footprints_overlap,
    point_in_footprint,
    wrap_quarter,
)
from rx200_opt.sim.detector import Detection, Detector
from rx200_opt.sim.kinematic import (
    COLUMN_TILT,
    CONTACT_TOLERANCE,
    GAP_SLACK,
    MIN_PAD_OVERLAP,
    PLAYBACK_RATE,
    RIDER_GAP,
    KinematicWorld,
)
from rx200_opt.sim.kinematic import KinematicWorld as World

__all__ = [
    "COLUMN_TILT",
    "CONTACT_TOLERANCE",
    "GAP_SLACK",
    "MIN_PAD_OVERLAP",
    "PLAYBACK_RATE",
    "RIDER_GAP",
    "BlockState",
    "Detection",
    "Detector",
    "Execution",
    "Grasp",
    "GripperGeometry",
    "KinematicWorld",
    "Settle",
    "World",
    "block_corners",
    "closed_block_pose",
    "footprints_overlap",
    "point_in_footprint",
    "wrap_quarter",
]
