"""The compiled core's verdicts at another margin than its world's, without a world of that margin.

The certified trajectory check (:mod:`rx200_opt.timing.validation`) asks whether samples are free
at the checker's margin plus a slack, for a few slacks. A checker built for each of those margins
costs milliseconds (its geometry model, coal's data and a compiled world), more than the queries
themselves. :func:`states_at` answers on the checker's own compiled world instead: a copy of its
packed parameters (:mod:`rx200_opt.collision.layout`) with the other margin, checked by
:func:`~rx200_opt.collision.compiled_configs_state`. FREE and HIT are provably coal's
verdicts at that margin (the narrow phase's cushion, :mod:`rx200_opt.collision.narrowphase`); NEAR
rows are left to coal at that margin, as the compiled backend leaves them
(:mod:`rx200_opt.collision.compiled_verdicts`).
"""

from __future__ import annotations

import math

import numpy as np

from rx200_opt.collision.compiled_checks import FREE, HIT, NEAR, configs_state
from rx200_opt.collision.compiled_world import CompiledWorld
from rx200_opt.collision.layout import H_MARGIN, HEAD
from rx200_opt.errors import InputError

__all__ = ["FREE", "HIT", "NEAR", "states_at"]


def states_at(world: CompiledWorld, Q: np.ndarray, margin: float) -> np.ndarray:
    """The verdicts (S,) int8 at every row of ``Q`` (S, nq) [rad] with ``margin`` [m] in place of the world's.

    :data:`FREE`, :data:`NEAR` or :data:`HIT` (those of :mod:`rx200_opt.collision.compiled_checks`);
    a row outside the joint limits is HIT. The world itself is not changed (its scene, flags and
    margin stay as they are). Every row is NEAR when the world is not one the kernels know.

    Raises:
        InputError: ``Q`` is not finite configurations (S, nq), or ``margin`` is not a finite
            distance >= 0.
    """
    Q = np.ascontiguousarray(Q, dtype=np.float64)
    if Q.ndim != 2 or Q.shape[1] != world.nq:
        raise InputError(f"Q must be configurations (S, {world.nq}) [rad], got shape {Q.shape}")
    if not np.isfinite(Q).all():
        raise InputError("Q must be finite [rad]; it holds NaN or inf")
    if not (isinstance(margin, float | int) and math.isfinite(margin) and margin >= 0.0):
        raise InputError(f"margin must be a finite distance >= 0 [m], got {margin!r}")
    if not world.supported:
        return np.full(Q.shape[0], NEAR, dtype=np.int8)
    F = world.F.copy()  # the world's rows, scratch placements included; only the margin differs
    F[HEAD, H_MARGIN] = float(margin)
    return configs_state(F, world.I, Q)
