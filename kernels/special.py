"""sin(pi v) and cos(pi v) for the beat-phase functions (kernels/kinematics.py): short polynomials on the bounded
argument v in [-1/2, 1/2] instead of libm's general routines (range reduction for any argument, a call each).

The flapping easing, the feathering curve and the body pitching take the sine or cosine of pi times a local
phase in [0, 1] (shifted by 1/2 into the polynomials' interval). Accuracy (tests/test_special.py): within
2.5e-7 of float64. The CPU and the precise CUDA kernel use them; the fast-math CUDA kernel takes the hardware's
wp.sin / wp.cos instead (kinematics.phase_functions(False)).
"""

import warp as wp

from .types import MODULE_OPTIONS

wp.set_module_options(MODULE_OPTIONS)


@wp.func
def sin_pi(v: float):
    """sin(pi v) for v in [-1/2, 1/2]: v times a polynomial of degree 5 in v^2 (a least-squares Chebyshev fit)."""
    z = v * v
    z2 = z * z
    return v * ((3.1415926535522978 - 5.167712768338649 * z) + (2.5501634534631155 - 0.5992538726892767 * z) * z2
                + (0.0820587991632606 - 0.00704296727292167 * z) * (z2 * z2))


@wp.func
def cos_pi(v: float):
    """cos(pi v) for v in [-1/2, 1/2]: a polynomial of degree 5 in v^2."""
    z = v * v
    z2 = z * z
    return ((0.9999999998457044 - 4.934802152346891 * z) + (4.058709712534128 - 1.3352188882816178 * z) * z2
            + (0.23497183496816526 - 0.0244562660725103 * z) * (z2 * z2))


@wp.func
def atan2(y: float, x: float):
    """atan2(y, x) [rad] in [-pi, pi]: atan on [0, 1] as t times a polynomial of degree 6 in t^2 (a least-squares
    fit weighted to the minimax error, 3.3e-7 rad), with the octant folded in; no libm call and, on CUDA, one
    division (libdevice's atan2f has its own, with a slow path). atan2(0, 0) = 0."""
    ax = wp.abs(x)
    ay = wp.abs(y)
    t = wp.min(ax, ay) / wp.max(wp.max(ax, ay), 1.0e-30)
    z = t * t
    r = t * (0.9999961115219389 + z * (-0.333173680222582 + z * (0.198078156334896 + z * (-0.13233343349122503 + z * (
        0.07962370859834796 + z * (-0.033604260665445224 + z * 0.006811808738035492))))))
    r = wp.where(ay > ax, 1.5707963267948966 - r, r)
    r = wp.where(x < 0.0, 3.141592653589793 - r, r)
    return wp.where(y < 0.0, -r, r)
