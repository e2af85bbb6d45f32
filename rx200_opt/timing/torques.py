"""The timing stage's dynamic checks: the servos' torques and a carried column's acceleration.

A :class:`~rx200_opt.timing.limits.Limits` that carries
:class:`~rx200_opt.dynamics.DynamicLimits` (as :meth:`~rx200_opt.timing.limits.Limits.default`
does, with the payload it is given) bounds more than the joints' kinematics: the torque each joint's
servos must give (rigid-body dynamics with the payload, rotor inertia, back-EMF, friction) stays
within their stall torque, and the riders of a carried column feel no more horizontal acceleration
than friction and their footprint hold (:class:`~rx200_opt.dynamics.Column`).

Unlike the kinematic limits these are not polynomial in time, so they are checked at samples:
every knot of each waypoint-to-waypoint segment (where the acceleration, linear in between, peaks)
and every :data:`DYNAMICS_SAMPLE_PERIOD` of it, segment by segment, so that
:func:`~rx200_opt.timing.validation.validate` sees exactly the samples
:func:`~rx200_opt.timing.path_timing.time_path` checked.

A segment that breaks them is slowed by a pure time scaling, ``q(s t)`` with ``s < 1``: the
torque at each point of the path is then ``static + s linear + s^2 quadratic``
(:meth:`~rx200_opt.dynamics.DynamicLimits.parts`) and the riders' acceleration ``s^2`` times
theirs, so :func:`time_scale` finds the largest ``s`` that holds at every sample, and the segment
is re-timed with the limits scaled by ``s`` (velocity ``s``, acceleration ``s^2``, jerk ``s^3``:
the jerk limits stay kept). Only the segments that need it are slowed.
"""

from __future__ import annotations

import numpy as np

from rx200_opt.dynamics import GRAVITY, DynamicLimits, check_torques
from rx200_opt.errors import TrajectoryError
from rx200_opt.timing.sampling import LIMIT_TOLERANCE, DynamicsSamples, grid_samples
from rx200_opt.timing.trajectory import Trajectory
from rx200_opt.timing.violations import Check, Violation, exceedances

__all__ = [
    "DYNAMICS_SAMPLE_PERIOD",
    "DYNAMIC_KINDS",
    "TORQUE_MARGIN",
    "TORQUE_SAMPLING_ALLOWANCE",
    "dynamic_violations",
    "segments_dynamic_violations",
    "time_scale",
    "torque_fractions",
]

#: Largest time between two samples of the torque and column checks, within a segment [s]
#: (every knot is a sample too). A ruckig segment's acceleration is linear between knots and its
#: extremes lie on them; between samples the torque changes with the pose and speed only, smoothly.
DYNAMICS_SAMPLE_PERIOD = 0.01

#: The sampled torque check holds each joint to this fraction below its limit, for what happens
#: between samples: the peak between two 10 ms samples exceeds theirs by less than this on blended
#: paths with a payload (the measurement: ``docs/dynamics.md``, "Torque-feasible timing").
TORQUE_SAMPLING_ALLOWANCE = 0.005

#: The violation kinds of the dynamic checks.
DYNAMIC_KINDS = ("torque", "column")

#: A slowed segment is timed to this fraction of the torque and column limits at its samples, so
#: that the samples of the re-timed segment (at other points of the path) pass too.
TORQUE_MARGIN = 0.99

#: Scale factors tried per round before the bisection of :func:`time_scale` (descending).
_SCAN = tuple(0.85**k for k in range(1, 40))


def _samples(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sample times of one segment (its knots and every :data:`DYNAMICS_SAMPLE_PERIOD`) and q, qd, qdd there."""
    return grid_samples(knots, P, V, A, J, DYNAMICS_SAMPLE_PERIOD)


def dynamic_violations(
    knots: np.ndarray,
    P: np.ndarray,
    V: np.ndarray,
    A: np.ndarray,
    J: np.ndarray,
    dyn: DynamicLimits,
    names: tuple[str, ...],
    offset: float = 0.0,
) -> list[Violation]:
    """Torque [N m] and column [m/s^2] violations of one segment's constant-jerk intervals (times + ``offset``).

    The segment is sampled at its knots and every :data:`DYNAMICS_SAMPLE_PERIOD` from its start;
    ``names`` are the joints' names for the violations.
    """
    t, Q, QD, QDD = _samples(knots, P, V, A, J)
    tau = dyn.torques(Q, QD, QDD)
    limit = _sampled_limit(dyn)
    checks: list[Check] = [("torque", np.abs(tau) > limit * (1.0 + LIMIT_TOLERANCE), tau, t, limit, True, names)]
    if dyn.column is not None:
        a_h, bound = dyn.column_excess(dyn.rider_acceleration(Q, QD, QDD))
        bad = a_h > bound * (1.0 + LIMIT_TOLERANCE)
        checks.append(("column", bad[:, None], a_h[:, None], t, bound[:, None], False, ("",)))
    checks = [c for c in checks if c[1].any()]
    return exceedances(checks, offset) if checks else []


def segments_dynamic_violations(
    knots: np.ndarray,
    P: np.ndarray,
    V: np.ndarray,
    A: np.ndarray,
    J: np.ndarray,
    samples: DynamicsSamples,
    dyn: DynamicLimits,
    names: tuple[str, ...],
) -> list[Violation]:
    """:func:`dynamic_violations` of every segment, judged at once on their samples.

    ``samples`` are every segment's own (its knots and its grid, from its start, on its local
    intervals: :func:`~rx200_opt.timing.sampling.segment_samples` with
    :data:`DYNAMICS_SAMPLE_PERIOD`, as :func:`dynamic_violations` samples a segment); the torques
    of all of them are computed at once, and only a segment with a sample over a limit is reported
    (by :func:`dynamic_violations` itself). For a trajectory of many short segments (the
    optimiser's spans) the per-segment calls cost more than the torques.
    """
    Q, QD, QDD = samples.q, samples.qd, samples.qdd
    tau = dyn.torques(Q, QD, QDD)
    bad = np.any(np.abs(tau) > _sampled_limit(dyn) * (1.0 + LIMIT_TOLERANCE), axis=1)
    if dyn.column is not None:
        a_h, bound = dyn.column_excess(dyn.rider_acceleration(Q, QD, QDD))
        bad |= a_h > bound * (1.0 + LIMIT_TOLERANCE)
    if not bad.any():
        return []
    out: list[Violation] = []
    ends = np.cumsum(samples.sizes)
    for (a, b), e, m in zip(samples.segments, ends, samples.sizes, strict=True):
        if bad[e - m : e].any():
            kl = knots[a : b + 1] - knots[a]
            out += dynamic_violations(kl, P[a:b], V[a:b], A[a:b], J[a:b], dyn, names, offset=float(knots[a]))
    return out


def _sampled_limit(dyn: DynamicLimits) -> np.ndarray:
    """The torque limits (5,) [N m] the sampled check holds the joints to (:data:`TORQUE_SAMPLING_ALLOWANCE`)."""
    return dyn.torque_limit * (1.0 - TORQUE_SAMPLING_ALLOWANCE)


def time_scale(
    knots: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray, J: np.ndarray, dyn: DynamicLimits
) -> float:
    """The largest time scale ``s`` in (0, 1] at which this segment keeps :data:`TORQUE_MARGIN` of its limits.

    Raises:
        DynamicsError: The path itself cannot be held at some sample (the static torque, gravity
            and friction with the payload, is above a servo's limit): no slowing helps.
    """
    _, Q, QD, QDD = _samples(knots, P, V, A, J)
    S0, S1, S2 = dyn.parts(Q, QD, QDD)
    limit = _sampled_limit(dyn)
    static = np.abs(S0).max(axis=0)
    if np.any(static > limit):
        check_torques(dyn.robot, S0[int(np.argmax((np.abs(S0) / limit).max(axis=1)))], dyn.payload, limit)
    # the margin, except on a joint whose static torque alone already uses it
    L = np.where(static < limit * TORQUE_MARGIN, limit * TORQUE_MARGIN, limit)
    column = dyn.column
    if column is not None:
        R = dyn.rider_acceleration(Q, QD, QDD)
        a_h, a_z = np.hypot(R[:, 0], R[:, 1]), R[:, 2]
        ratio = column.ratio * TORQUE_MARGIN
    g = GRAVITY

    def ok(s: float) -> bool:
        if np.any(np.abs(S0 + s * S1 + (s * s) * S2) > L):
            return False
        if column is not None and np.any(s * s * a_h > ratio * np.maximum(g + s * s * a_z, 0.0)):
            return False
        return True

    if ok(1.0):
        return 1.0
    hi = 1.0
    for s in _SCAN:
        if ok(s):
            lo = s
            break
        hi = s
    else:
        raise TrajectoryError(f"no time scale down to {_SCAN[-1]:.2g} keeps this segment within the servos' limits")
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def torque_fractions(traj: Trajectory, dyn: DynamicLimits) -> np.ndarray:
    """The peak |torque| / limit of each joint (5,) over a trajectory, at the samples the checks use.

    Args:
        traj: A :class:`~rx200_opt.timing.trajectory.Trajectory`.
        dyn: The servos and payload (e.g. ``limits.dynamics``).
    """
    starts = np.flatnonzero(np.diff(traj.segment, prepend=traj.segment[0] - 1)).tolist()
    peak = np.zeros(len(dyn.torque_limit))
    for a, b in zip(starts, (*starts[1:], len(traj.position)), strict=True):
        k0 = traj.knots[a]
        pieces = (traj.knots[a : b + 1] - k0, traj.position[a:b], traj.velocity[a:b], traj.acceleration[a:b],
                  traj.jerk[a:b])  # fmt: skip
        _, Q, QD, QDD = _samples(*pieces)
        peak = np.maximum(peak, np.abs(dyn.torques(Q, QD, QDD)).max(axis=0))
    return peak / dyn.torque_limit
