"""Joint limits as the collision checker tests them: one configuration, a batch, and the joints outside.

The limits are the URDF's (:attr:`rx200_opt.robot.Robot.lower`, :attr:`~rx200_opt.robot.Robot.upper`)
and form a box in joint space: a configuration is inside when every joint is, bounds included. A
NaN or inf entry is never inside; the tests raise the :class:`~rx200_opt.errors.InputError` of
:func:`~rx200_opt.inputs.as_configurations` for it (the configuration cannot be judged).
"""

from __future__ import annotations

import math

import numpy as np

from rx200_opt.inputs import as_configurations
from rx200_opt.robot import Robot


class JointLimits:
    """The joint-limit box of a robot, tested for one configuration or many.

    Args:
        robot: The robot whose URDF limits are tested.

    Attributes:
        lower: Lower limits (nq,) [rad].
        upper: Upper limits (nq,) [rad].
    """

    def __init__(self, robot: Robot) -> None:
        self.lower, self.upper = robot.lower, robot.upper
        self._nq = robot.nq
        self._names = list(robot.joint_names)
        self._lower, self._upper = robot.lower.tolist(), robot.upper.tolist()
        self._bounds = list(zip(self._lower, self._upper, strict=True))

    def contains(self, q: np.ndarray, name: str = "q") -> bool:
        """Whether configuration ``q`` (nq,) float64 [rad] is inside the limits (InputError for NaN or inf)."""
        # A Python loop over 5 floats beats numpy's per-call overhead; the (lower, upper) pairs are zipped once.
        for (lo, hi), x in zip(self._bounds, q.tolist(), strict=True):
            if not lo <= x <= hi:
                if not math.isfinite(x):
                    as_configurations(q, self._nq, name)  # raises the InputError naming the bad entry
                return False
        return True

    def rows_within(self, Q: np.ndarray) -> np.ndarray:
        """Which rows of ``Q`` (N, nq) [rad] are inside the limits, in one numpy pass (InputError for NaN or inf)."""
        if not np.all(np.isfinite(Q)):
            as_configurations(Q, self._nq, "Q")  # raises, naming the entry
        return np.all((Q >= self.lower) & (Q <= self.upper), axis=1)

    def violations(self, q: np.ndarray) -> list[tuple[str, str]]:
        """``(joint, "joint limit")`` for every joint of ``q`` (nq,) [rad] outside its limits, in joint order."""
        return [
            (name, "joint limit")
            for name, lo, x, hi in zip(self._names, self._lower, q.tolist(), self._upper, strict=True)
            if not lo <= x <= hi
        ]
