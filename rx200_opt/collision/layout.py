"""The layout of the compiled collision core's two packed arrays (what each row and column holds).

The core's kernels take the world as two arrays, so that a call from Python unboxes two arguments
besides the query (each argument costs a fraction of a microsecond to unbox):

- ``F`` (float64, rows x :data:`WIDTH`): row :data:`HEAD` the parameters (counts, margin, joint
  limits), rows ``1 .. nj`` the joints (row ``1 + j`` for joint ``j``, the universe included), rows
  ``1 + nj .. 1 + nj + G`` the geometry objects (their shapes, placements on their joints, lever
  arms and, as scratch, their world placements at the configuration being checked);
- ``I`` (int64, rows x 3): the ``n_pairs`` checked pairs ``(a, b, active)`` (the pairs between two
  moving objects first, then each static object's pairs together), then one row per static object
  ``(object, first pair, end pair)``.

Rotations are stored row-major: ``R[r, c]`` at column ``3 r + c``.
"""

from __future__ import annotations

__all__ = [
    "AABB",
    "ACTIVE",
    "ARMS",
    "BOX",
    "CYLINDER",
    "EXT",
    "HEAD",
    "H_CUSHION",
    "H_G",
    "H_LOWER",
    "H_MARGIN",
    "H_NJ",
    "H_NMOVING",
    "H_NPAIRS",
    "H_NQ",
    "H_NSELF",
    "H_NSTATIC",
    "H_STAMP",
    "H_UPPER",
    "JOINT",
    "J_AXIS",
    "J_K",
    "J_OP",
    "J_OR",
    "J_PARENT",
    "J_POS",
    "J_SIGN",
    "KIND",
    "LOCAL_P",
    "LOCAL_R",
    "MAX_NQ",
    "OTHER",
    "RATE",
    "RHO",
    "R_STAMP",
    "WIDTH",
    "WORLD_P",
    "WORLD_R",
]

#: Columns of ``F``.
WIDTH = 48
#: Most joints the layout has room for (lever-arm columns).
MAX_NQ = 8

#: Shape kinds (column :data:`KIND` of an object's row).
BOX, CYLINDER, OTHER = 0, 1, 2

# --- the parameters' row
HEAD = 0
H_NJ, H_G, H_NQ, H_NPAIRS, H_NSELF, H_NSTATIC, H_MARGIN, H_CUSHION, H_NMOVING, H_STAMP = 0, 1, 2, 3, 4, 5, 6, 7, 8, 9
#: Joint limits: lower at ``H_LOWER + i``, upper at ``H_UPPER + i`` (i < MAX_NQ).
H_LOWER, H_UPPER = 16, 32

# --- a joint's row
#: ``(R, R W, R W^2)`` of :class:`rx200_opt.chain.RevoluteChain` (27 values, ``K[t, r, c]`` at ``9 t + 3 r + c``).
J_K = 0
#: The joint's origin in its parent's frame [m] (3).
J_POS = 27
#: The parent joint's index.
J_PARENT = 30
#: Which coordinate axis (0, 1, 2) the joint turns about, with no rotation in its placement, and
#: that axis' sign (column :data:`J_SIGN`, +-1): its rotation then turns two columns of its parent's;
#: -1 for any other joint (its rotation from the ``K`` terms).
J_AXIS, J_SIGN = 31, 44
#: Scratch: the joint's world rotation (9) and origin (3) at the configuration being checked.
J_OR, J_OP = 32, 41

# --- an object's row
LOCAL_R, LOCAL_P = 0, 9  # its placement on its joint (9 + 3)
KIND, JOINT = 12, 13  # shape kind, the joint it moves with (0: static)
EXT = 14  # a box's half sides (3), or a cylinder's (radius, half length, 0) [m]
RHO = 17  # its bounding sphere's radius about its centre [m]
ACTIVE = 18  # 1.0 when it takes part in the checks
WORLD_R, WORLD_P = 19, 28  # its world placement (scratch for moving objects) (9 + 3)
RATE = 31  # scratch: how far its points may move per unit fraction of the motion being certified [m]; 0 static
ARMS = 32  # per joint, how far from that joint's axis its points can be [m] (MAX_NQ)
R_STAMP = 40  # scratch: the configuration count (H_STAMP) its world rotation was computed at
AABB = 41  # a static object's world half extents along x, y, z [m] (3): its axis-aligned box about its centre
