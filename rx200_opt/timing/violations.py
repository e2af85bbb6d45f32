"""What the timing stage's checks report: runs of samples that break a bound, as :class:`Violation`.

Every check of the stage (the kinematic limits and the continuity in
:mod:`rx200_opt.timing.sampling`, the torques in :mod:`rx200_opt.timing.torques`, the collisions in
:mod:`rx200_opt.timing.validation`) finds, per sample, whether a bound is broken; this module turns
those masks into violations, one per run of consecutive samples, described at the run's worst
sample. A check hands all its masks over in one call (:func:`exceedances`, :func:`collisions`), so
that a step of the blend search that fails reaches this module once, however many runs it reports.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Check", "Violation", "collisions", "exceedances", "runs"]


@dataclass(frozen=True)
class Violation:
    """One run of consecutive samples that break the same bound on the same joint.

    Attributes:
        kind: "position", "velocity", "acceleration", "jerk", "continuity", "collision", "torque"
            (a joint's servo torque, [N m]) or "column" (a carried column's horizontal acceleration
            [m/s^2], whose bound is what friction and the riders' footprint hold).
        time: When the run starts [s].
        end_time: When it ends [s].
        joint: The joint's name ("" for a collision).
        value: The worst value in the run (for a continuity break: the jump; for a collision: the
            number of colliding samples).
        bound: The bound broken (the signed limit; 0 for a collision or a continuity break).
        detail: Free text: for a collision, the configuration and, if the checker tells, the
            colliding pairs; for a continuity break, the quantity that jumps.
    """

    kind: str
    time: float
    end_time: float
    joint: str
    value: float
    bound: float
    detail: str = ""

    def __str__(self) -> str:
        where = (
            f"t = {self.time:.4f} s" if self.end_time == self.time else f"t = {self.time:.4f}..{self.end_time:.4f} s"
        )
        if self.kind == "collision":
            return f"collision at {where} ({int(self.value)} samples) {self.detail}".rstrip()
        if self.kind == "continuity":
            return f"{self.detail} of {self.joint} jumps by {self.value:.3g} at {where}"
        if self.kind == "column":
            return (f"the carried column's riders accelerate sideways at {self.value:.4g} m/s^2, beyond the "
                    f"{self.bound:.4g} m/s^2 that holds them, at {where}")  # fmt: skip
        if self.kind == "torque":
            return (f"torque of {self.joint} = {self.value:.6g} N m beyond its servos' limit {self.bound:.6g} N m "
                    f"at {where}")  # fmt: skip
        return f"{self.kind} of {self.joint} = {self.value:.6g} beyond its limit {self.bound:.6g} at {where}"


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Start and end (inclusive) indices of the runs of True in a boolean vector."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


#: One check of samples against a bound, for :func:`exceedances`: ``(kind, over, values, times,
#: bound, magnitude, names)``. ``over`` (N, m) marks the samples beyond the bound, ``values``
#: (N, m) are the checked quantity at the ``times`` (N,) [s], ``names`` (m,) name its columns (the
#: joints; "" for none); with ``magnitude`` the bound (m,) limits ``|value|`` (a run's worst sample
#: is its largest magnitude, reported with the signed limit), else ``bound`` (m,) or (N, m) is the
#: value not to pass (the worst sample is the farthest past it).
Check = tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool, Sequence[str]]


def exceedances(checks: Iterable[Check], offset: float = 0.0) -> list[Violation]:
    """Every run of each check's ``over`` samples, per column, as a violation (times + ``offset`` [s]).

    The checks in turn, the columns of each in order, the runs of each in time.
    """
    out: list[Violation] = []
    for kind, over, values, times, bound, magnitude, names in checks:
        for jn in np.flatnonzero(over.any(axis=0)).tolist():
            for i0, i1 in runs(over[:, jn]):
                seg = values[i0 : i1 + 1, jn]
                if magnitude:
                    w = int(np.argmax(np.abs(seg)))
                    b = float(math.copysign(bound[jn], seg[w]))
                else:
                    edge = bound[i0 : i1 + 1, jn] if bound.ndim == 2 else bound[jn]
                    w = int(np.argmax(np.abs(seg - edge)))
                    b = float(edge[w] if bound.ndim == 2 else edge)
                out.append(Violation(kind, float(times[i0] + offset), float(times[i1] + offset), names[jn],
                                     float(seg[w]), b))  # fmt: skip
    return out


def collisions(
    times: np.ndarray,
    free: np.ndarray,
    offset: float = 0.0,
    Q: np.ndarray | None = None,
    contacts: Callable[[np.ndarray], Sequence[tuple[str, str]]] | None = None,
) -> list[Violation]:
    """The runs of colliding samples (``free`` False) at ``times`` [s] (+ ``offset``) as collision violations.

    Each counts its colliding samples. With ``Q`` (the samples' configurations [rad]) its detail
    gives the run's middle configuration and, with ``contacts`` (the collision checker's: a
    configuration's colliding pairs), the pairs colliding there; the names are a courtesy of the
    report, so a failure to name them is ignored. The blend search, which only needs where a
    segment collides, passes neither.
    """
    out = []
    for i0, i1 in runs(~free):
        w = (i0 + i1) // 2
        detail = "q = [" + ", ".join(f"{x:.4f}" for x in Q[w]) + "] rad" if Q is not None else ""
        if Q is not None and contacts is not None:
            try:
                pairs = contacts(Q[w])
                if pairs:
                    detail += ": " + ", ".join(f"{a}-{b}" for a, b in pairs)
            except Exception:  # the contact names are a courtesy only: never fail on them
                pass
        out.append(Violation("collision", float(times[i0] + offset), float(times[i1] + offset), "", i1 - i0 + 1, 0.0,
                             detail))  # fmt: skip
    return out
