"""Uniform cubic B-splines in joint space: bases, difference operators, and their exact constant-jerk intervals.

A uniform cubic B-spline with ``N`` spans of duration ``h`` [s] and control points ``P_0 .. P_{N+2}``
((N+3, n) [rad]) is, on span ``i`` (``t = (i + u) h``, ``u`` in [0, 1]),
``q(t) = b_0(u) P_i + b_1(u) P_{i+1} + b_2(u) P_{i+2} + b_3(u) P_{i+3}`` with the uniform basis
``b_0 = (1-u)^3/6``, ``b_1 = (3u^3 - 6u^2 + 4)/6``, ``b_2 = (-3u^3 + 3u^2 + 3u + 1)/6``, ``b_3 = u^3/6``.
Its derivatives are B-splines of the differences of the control points:

- velocity, a quadratic B-spline with control points ``(P_{k+1} - P_k) / h`` (N+2 of them): the curve
  lies in their convex hull, so bounding them bounds the velocity everywhere;
- acceleration, a linear B-spline (the polyline) through ``(P_k - 2 P_{k+1} + P_{k+2}) / h^2`` at the
  knots (N+1): bounding them bounds the acceleration exactly;
- jerk, constant on span ``i``: ``(-P_i + 3 P_{i+1} - 3 P_{i+2} + P_{i+3}) / h^3`` (N): exact.

Positions lie in the convex hull of the control points too. A cubic polynomial per span with
constant jerk is exactly the representation of :class:`~rx200_opt.timing.trajectory.Trajectory`
(piecewise constant jerk), so :func:`intervals` converts a spline to its intervals without loss.
Three equal control points at an end make it a rest (zero velocity and acceleration) there.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["basis", "difference", "intervals"]


def basis(u: np.ndarray) -> np.ndarray:
    """The uniform cubic B-spline basis at local parameters ``u`` (S,) in [0, 1]: (S, 4)."""
    u = np.asarray(u, dtype=np.float64)
    u2, u3 = u * u, u * u * u
    return (
        np.stack(((1.0 - u) ** 3, 3.0 * u3 - 6.0 * u2 + 4.0, -3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0, u3), axis=-1) / 6.0
    )


@lru_cache(maxsize=64)
def difference(order: int, count: int) -> np.ndarray:
    """The forward-difference operator of ``order`` on ``count`` points: (count - order, count), read-only."""
    D = np.eye(count)
    for _ in range(order):
        D = D[1:] - D[:-1]
    D.setflags(write=False)
    return D


def intervals(P: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    """The constant-jerk intervals of a uniform cubic B-spline.

    Args:
        P: Control points (N+3, n) [rad], N >= 1 spans.
        h: Span duration [s], > 0.

    Returns:
        ``(knots, Q, V, A, J)``: knots (N+1,) ``0, h, .., N h`` [s] and, per span, the position,
        velocity and acceleration at its start and its constant jerk (N, n), in the units of
        :class:`~rx200_opt.timing.trajectory.Trajectory`.
    """
    N = P.shape[0] - 3
    P0, P1, P2, P3 = P[:N], P[1 : N + 1], P[2 : N + 2], P[3 : N + 3]
    Q = (P0 + 4.0 * P1 + P2) / 6.0
    V = (P2 - P0) / (2.0 * h)
    A = (P0 - 2.0 * P1 + P2) / (h * h)
    J = (P3 - 3.0 * P2 + 3.0 * P1 - P0) / (h * h * h)
    knots = np.arange(N + 1, dtype=np.float64) * h
    knots[-1] = N * h
    return knots, Q, V, A, J
