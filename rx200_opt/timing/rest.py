"""The rest-to-rest methods: ``"rest"`` (time-optimal stops at every waypoint) and ``"fixed"`` (the SDK's times).

* ``"rest"``: ruckig rest-to-rest on each segment with phase synchronisation
  (:func:`~rx200_opt.timing.ruckig_segments.rest_chain`). Every joint follows the same
  normalised profile, so the motion stays on the straight joint-space segment the planner checked.
* ``"fixed"``: the hand-set baseline of the Interbotix SDK: every waypoint is a rest-to-rest move of
  ``moving_time`` (:data:`SDK_MOVING_TIME`) with velocity ramps of about ``accel_time``
  (:data:`SDK_ACCEL_TIME`); a segment the limits cannot fit into ``moving_time`` takes the shortest
  time they allow instead. The ROB 550 report sets these times by hand for every motion.

A segment that breaks the servos' torques (or a carried column's acceleration) is played slower by
a pure time scaling (:func:`_feasible`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from rx200_opt.dynamics import DynamicLimits
from rx200_opt.errors import TrajectoryError
from rx200_opt.timing.limits import Limits
from rx200_opt.timing.ruckig_segments import SegmentSolver, rest_chain, rest_segment
from rx200_opt.timing.torques import dynamic_violations, time_scale
from rx200_opt.timing.trajectory import Pieces, Trajectory

__all__ = ["SDK_ACCEL_TIME", "SDK_MOVING_TIME", "time_fixed", "time_rest"]

#: The Interbotix SDK's default moving_time and accel_time per waypoint [s].
SDK_MOVING_TIME = 2.0
SDK_ACCEL_TIME = 0.3


def time_rest(W: np.ndarray, limits: Limits) -> Trajectory:
    """Waypoints ``W`` (K, n) [rad], consecutive ones distinct, rest to rest within ``limits`` and their dynamics."""
    segs = list(rest_chain(limits, W).pieces)
    if limits.dynamics is not None:
        for i, seg in enumerate(segs):
            retime = functools.partial(_rest_at, limits, W[i], W[i + 1])
            segs[i], _ = _feasible(seg, limits.dynamics, limits.joint_names, retime)
    return Trajectory.from_segments(segs, W, np.zeros_like(W), "rest", limits.joint_names)


def time_fixed(W: np.ndarray, limits: Limits, moving_time: float, accel_time: float) -> Trajectory:
    """Waypoints ``W`` (K, n) [rad] timed as the SDK does: ``moving_time`` [s] each, ramps of ``accel_time`` [s]."""
    # The SDK's servo profile is a velocity trapezoid of moving_time with ramps of accel_time, the
    # same for every joint: in the normalised coordinate s (0 -> 1) a peak speed of
    # 1 / (moving_time - accel_time) reached in accel_time. Ruckig, given that acceleration (and the
    # joint limits) and moving_time as its minimum duration, produces that move with jerk-limited
    # corners, on the straight line; a segment the limits cannot fit in moving_time takes longer.
    solver = SegmentSolver.for_limits(limits)
    a_s = 1.0 / (accel_time * (moving_time - accel_time))
    segs = []
    for i in range(len(W) - 1):
        seg = rest_segment(solver, W[i], W[i + 1], moving_time, a_s)
        if limits.dynamics is not None:  # slowed as a whole: the same hand-set profile, played slower
            retime = functools.partial(_fixed_at, limits, W[i], W[i + 1], moving_time, a_s)
            seg, _ = _feasible(seg, limits.dynamics, limits.joint_names, retime)
        segs.append(seg)
    return Trajectory.from_segments(segs, W, np.zeros_like(W), "fixed", limits.joint_names)


def _rest_at(limits: Limits, q0: np.ndarray, q1: np.ndarray, s: float) -> Pieces:
    """The rest-to-rest segment from ``q0`` to ``q1`` played at time scale ``s`` (the limits scaled by it)."""
    return rest_segment(SegmentSolver(limits.scaled(s)), q0, q1)


def _fixed_at(limits: Limits, q0: np.ndarray, q1: np.ndarray, moving_time: float, a_s: float, s: float) -> Pieces:
    """The SDK's segment (``moving_time`` [s], path acceleration ``a_s`` [1/s^2]) played at time scale ``s``."""
    return rest_segment(SegmentSolver(limits.scaled(s)), q0, q1, moving_time / s, a_s * s * s)


def _feasible(
    pieces: Pieces,
    dyn: DynamicLimits,
    names: tuple[str, ...],
    retime: Callable[[float], Pieces],
) -> tuple[Pieces, float]:
    """A rest-to-rest segment within the dynamic limits, and the time scale that got it there.

    ``retime(s)`` must give the segment played at time scale ``s`` (the limits scaled by ``s``).

    Raises:
        DynamicsError: The path cannot be held at rest (see :func:`~rx200_opt.timing.torques.time_scale`).
        TrajectoryError: No scale found (does not happen for a path that can be held).
    """
    if not dynamic_violations(*pieces, dyn, names):
        return pieces, 1.0
    s = time_scale(*pieces, dyn)
    for _ in range(40):
        new = retime(s)
        if not dynamic_violations(*new, dyn, names):
            return new, s
        s *= 0.97
    raise TrajectoryError(f"slowing a segment to a time scale of {s:.3g} still breaks the servos' limits")
