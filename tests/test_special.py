"""kernels/special.py: the flight substep's sine and cosine polynomials against float64."""

import numpy as np
import warp as wp
from warpfly.kernels.special import cos_pi, sin_pi


@wp.kernel
def _eval(v: wp.array(dtype=float), out: wp.array(dtype=wp.vec2)):
    i = wp.tid()
    out[i] = wp.vec2(sin_pi(v[i]), cos_pi(v[i]))


def test_sines_and_cosines_are_float32_accurate(device):
    """On a dense grid of v in [-1/2, 1/2] every value lies within 2.5e-7 of float64 at the same float32
    argument; sin_pi is odd and cos_pi even."""
    v = np.linspace(-0.5, 0.5, 20001).astype(np.float32)
    out = wp.zeros(v.size, dtype=wp.vec2, device=device)
    wp.launch(_eval, v.size, inputs=[wp.array(v, dtype=float, device=device), out], device=device)
    o = out.numpy().astype(np.float64)
    v64 = v.astype(np.float64)
    np.testing.assert_allclose(o[:, 0], np.sin(np.pi * v64), rtol=0, atol=2.5e-7)
    np.testing.assert_allclose(o[:, 1], np.cos(np.pi * v64), rtol=0, atol=2.5e-7)
    np.testing.assert_array_equal(o[::-1, 0], -o[:, 0])
    np.testing.assert_array_equal(o[::-1, 1], o[:, 1])
