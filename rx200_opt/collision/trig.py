"""A joint angle's sine and versine (``1 - cos``) in one compiled call, for the collision core's kinematics.

The compiled core forms each joint's rotation from ``sin q`` and ``1 - cos q``
(:mod:`rx200_opt.chain`); a collision check takes one pair per joint. libm computes the two as one
``sincos`` call with a general range reduction, which is a large share of a check's time; the joint
angles a check reads are small (within the joint limits, a few radians), where a short reduction
suffices:

- ``x = k pi/2 + r`` with ``k`` the nearest whole number to ``2 x / pi`` and ``|r| <= pi/4``, ``r``
  formed with ``pi/2`` split in two parts (Cody and Waite): the first has 33 significant bits, so
  ``k`` times it is exact for ``|k| < 2^20`` (``|x|`` below about 1.6e6 rad);
- ``sin r`` and ``1 - cos r`` by the degree-13 and degree-14 minimax polynomials of fdlibm's
  ``__kernel_sin`` and ``__kernel_cos`` (their published coefficients), within about one unit in
  the last place on ``|r| <= pi/4``;
- the quadrant ``k mod 4`` maps them to ``sin x`` and ``1 - cos x``.

The results differ from libm's by at most a few units in the last place (``2.2e-16`` on
``[-3.3, 3.3]``): far below the core's cushion (1e-5 m,
:mod:`rx200_opt.collision.narrowphase`), which already absorbs the rounding by which the core's
kinematics differ from Pinocchio's. No library offers a sine for numba beyond libm's.
"""

from __future__ import annotations

from rx200_opt._jit import kernel

__all__ = ["sin_versin"]

#: pi/2 in two parts: 33 significant bits, and the rest.
PIO2_HI = 1.57079632673412561417e00
PIO2_LO = 6.07710050650619224932e-11
#: 2/pi.
TWO_OVER_PI = 0.63661977236758134308

#: fdlibm's ``__kernel_sin`` coefficients: ``sin r = r + r^3 (S1 + z (S2 + ...))``, ``z = r^2``.
S1, S2, S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
S4, S5, S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
#: fdlibm's ``__kernel_cos`` coefficients: ``cos r = 1 - z / 2 + z^2 (C1 + z (C2 + ...))``.
C1, C2, C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
C4, C5, C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@kernel(inline="always")
def sin_versin(x: float) -> tuple[float, float]:
    """``(sin x, 1 - cos x)`` for an angle ``x`` [rad] (module docstring; ``|x|`` below about 1.6e6)."""
    k = round(x * TWO_OVER_PI)
    r = (x - k * PIO2_HI) - k * PIO2_LO
    z = r * r
    s = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))))
    h = 0.5 * z - z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))))  # 1 - cos r
    quadrant = int(k) & 3
    if quadrant == 0:
        return s, h
    if quadrant == 1:  # x = r + pi/2: sin x = cos r, 1 - cos x = 1 + sin r
        return 1.0 - h, 1.0 + s
    if quadrant == 2:
        return -s, 2.0 - h
    return h - 1.0, 1.0 - s
