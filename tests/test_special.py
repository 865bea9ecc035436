"""kernels/special.py: the flight substep's sine, cosine and atan2 polynomials against float64; the kernels'
fused multiply-adds."""

import numpy as np
import warp as wp
from warpfly.kernels.special import atan2, cos_pi, sin_pi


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


@wp.kernel
def _atan2(y: wp.array(dtype=float), x: wp.array(dtype=float), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = atan2(y[i], x[i])


def test_atan2_is_float32_accurate_in_every_quadrant(device):
    """The controller's atan2 (target bearing and elevation) within 6e-7 rad (2.5 float32 ulps at pi) of float64
    at the same float32 arguments, on directions all round the circle at radii from 1e-3 to 1e4, on the axes, and 0
    at the origin (planted: the octant fold dropped, or a coefficient of the polynomial rounded)."""
    ang = np.linspace(-np.pi, np.pi, 7201)
    rad = np.array([1e-3, 0.7, 1.0, 35.0, 1e4])
    y = (np.sin(ang)[:, None] * rad).ravel().astype(np.float32)
    x = (np.cos(ang)[:, None] * rad).ravel().astype(np.float32)
    axes = np.array([[0, 1], [1, 0], [0, -1], [-1, 0], [0, 0], [2, 2], [-2, 2], [3, -3]], np.float32)
    y, x = np.concatenate([y, axes[:, 0]]), np.concatenate([x, axes[:, 1]])
    out = wp.zeros(y.size, dtype=float, device=device)
    wp.launch(_atan2, y.size, inputs=[wp.array(y, dtype=float, device=device), wp.array(x, dtype=float, device=device),
                                      out], device=device)
    got, want = out.numpy().astype(np.float64), np.arctan2(y.astype(np.float64), x.astype(np.float64))
    err = np.abs(got - want)
    err = np.minimum(err, 2 * np.pi - err)  # -pi and pi are the same direction
    assert err.max() < 6e-7, (err.max(), y[err.argmax()], x[err.argmax()])
    assert got[-4] == 0.0  # atan2(0, 0)


def _multiply_add(a: wp.array(dtype=float), out: wp.array(dtype=float)):
    out[0] = a[0] * a[0] + a[1]


def test_kernels_fuse_multiply_adds_on_every_device(device):
    """Kernel modules compile with multiply-adds fused (kernels.types.MODULE_OPTIONS; CUDA's compiler fuses by
    default, clang only with -ffp-contract=fast since Warp's C++ has one operation per statement): with a = 1 +
    2^-12, a * a = 1 + 2^-11 + 2^-24 rounds to 1 + 2^-11 on its own, so a * a - (1 + 2^-11) is 2^-24 fused and 0
    not (planted: MODULE_OPTIONS without -ffp-contract=fast gives 0 on the CPU)."""
    from warpfly.kernels.types import MODULE_OPTIONS

    k = wp.kernel(_multiply_add, module="unique", module_options=MODULE_OPTIONS)
    out = wp.zeros(1, dtype=float, device=device)
    a = np.array([1 + 2.0 ** -12, -(1 + 2.0 ** -11)], np.float32)
    wp.launch(k, 1, inputs=[wp.array(a, dtype=float, device=device), out], device=device)
    assert out.numpy()[0] == np.float32(2.0 ** -24)
