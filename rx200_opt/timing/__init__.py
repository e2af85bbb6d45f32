"""Time-optimal, jerk-limited timing of joint-space paths with ruckig, and a validator.

The ROB 550 report sets the accelerate time and moving time of every motion by hand and names as
future work (Sec. III) "assign them based on the length of the path and distribution of the
obstacles"; the Interbotix SDK commands every waypoint with moving_time 2.0 s and accel_time 0.3 s.
Here :func:`time_path` times a planner's waypoints under per-joint velocity, acceleration and jerk
limits (:class:`Limits`) with ruckig's time-optimal state-to-state solver, and :func:`validate`
proves the result: every :class:`Trajectory` that :func:`time_path` returns has passed it.

A path goes one way through the modules, from the entry to its method's module and down to the
shared pieces, entering none of them more than twice on its way (a search, once more per step):

- :mod:`~rx200_opt.timing.path_timing`: :func:`time_path`, the entry (inputs, limits, the method);
- the methods: :mod:`~rx200_opt.timing.optimal` (``"optimal"``: the trajectory optimiser, B-spline
  control points and duration by SQP, collision-aware, with :mod:`~rx200_opt.timing.bspline`),
  :mod:`~rx200_opt.timing.blend` (``"blended"``: the blend search) and
  :mod:`~rx200_opt.timing.rest` (``"rest"`` and ``"fixed"``);
- :mod:`~rx200_opt.timing.validation`: :func:`validate`, the segment checks of the blend search and
  the collision checks at the samples;
- :mod:`~rx200_opt.timing.torques`: the servos' torques and a carried column's acceleration, sampled;
- :mod:`~rx200_opt.timing.sampling`: the sampling of constant-jerk pieces and the limit and
  continuity checks at the samples;
- :mod:`~rx200_opt.timing.ruckig_segments`: ruckig's solver and its trajectories as constant-jerk
  segments (a path's segments at rest and the solver in one call);
- the data and the kernels: :mod:`~rx200_opt.timing.limits` (:class:`Limits`),
  :mod:`~rx200_opt.timing.trajectory` (:class:`Trajectory`) and :mod:`~rx200_opt.timing.kernels`
  (the compiled kernels of constant-jerk pieces).
"""

from rx200_opt.timing.blend import BLEND_ALONG as BLEND_ALONG
from rx200_opt.timing.blend import BLEND_COARSE as BLEND_COARSE
from rx200_opt.timing.blend import BLEND_REDUCTION as BLEND_REDUCTION
from rx200_opt.timing.blend import BLEND_REDUCTIONS as BLEND_REDUCTIONS
from rx200_opt.timing.blend import BLEND_SCALES as BLEND_SCALES
from rx200_opt.timing.limits import ACCELERATION_TIME, JERK_TIME, Limits
from rx200_opt.timing.optimal import KeepToolTilt as KeepToolTilt
from rx200_opt.timing.optimal import LinearisedConstraint as LinearisedConstraint
from rx200_opt.timing.optimal import OptimiserError as OptimiserError
from rx200_opt.timing.optimal import StraightToolLine as StraightToolLine
from rx200_opt.timing.path_timing import Method as Method
from rx200_opt.timing.path_timing import time_path
from rx200_opt.timing.rest import SDK_ACCEL_TIME as SDK_ACCEL_TIME
from rx200_opt.timing.rest import SDK_MOVING_TIME as SDK_MOVING_TIME
from rx200_opt.timing.sampling import (
    COLLISION_STEP,
    CONTINUITY_TOLERANCE,
    LIMIT_SAMPLE_PERIOD,
    LIMIT_TOLERANCE,
)
from rx200_opt.timing.trajectory import Trajectory
from rx200_opt.timing.validation import ValidationReport, validate
from rx200_opt.timing.violations import Violation

# The names imported ``as`` themselves are re-exported (PEP 484's explicit re-export) without joining
# ``__all__``, which keeps the names ``from rx200_opt.timing import *`` has always given.
__all__ = [
    "ACCELERATION_TIME",
    "COLLISION_STEP",
    "CONTINUITY_TOLERANCE",
    "JERK_TIME",
    "LIMIT_SAMPLE_PERIOD",
    "LIMIT_TOLERANCE",
    "Limits",
    "Trajectory",
    "ValidationReport",
    "Violation",
    "time_path",
    "validate",
]
