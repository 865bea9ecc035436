"""sin(pi v) and cos(pi v) for the beat-phase functions (kernels/kinematics.py): short polynomials on the bounded
argument v in [-1/2, 1/2] instead of libm's general routines (range reduction for any argument, a call each).

The flapping easing, the feathering curve and the body pitching take the sine or cosine of pi times a local
phase in [0, 1] (shifted by 1/2 into the polynomials' interval). Accuracy (tests/test_special.py): within
2.5e-7 of float64 (float32 libm, after the float32 rounding of pi v, is within 1.1e-7).

Measured on the 2-core CPU (BENCHMARKS.md, fifth pass), one thread, same-process A/B: these three save ~2-3 %
of the substep. On CUDA with fast math the hardware's sine and cosine are cheaper: that kernel takes wp.sin and
wp.cos (kinematics.phase_functions(False); BENCHMARKS.md). Tried and not kept on the CPU: the same polynomials for the body and wing angles (sin and cos of pitch,
flapping and feathering angles, reflected into +-pi/2 without a branch) ran ~2 % slower than libm's sincosf;
x^k for the feathering plateau from the exponent bits and polynomials for log2 and exp2 ran 6 % slower than powf.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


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

