"""4x4 transforms the pose kernels build instance matrices from (rotations about the axes, translations) and
their column-major rows (OpenGL's layout of pyrender's instance buffers)."""

import warp as wp

from .types import MODULE_OPTIONS

wp.set_module_options(MODULE_OPTIONS)


@wp.func
def write_cm(out: wp.array2d(dtype=float), r: int, m: wp.mat44):
    """Writes m column-major into row r."""
    for c in range(4):
        for k in range(4):
            out[r, c * 4 + k] = m[k, c]


@wp.func
def rot_x(a: float):
    c = wp.cos(a)
    s = wp.sin(a)
    return wp.mat44(1.0, 0.0, 0.0, 0.0, 0.0, c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0)


@wp.func
def rot_y(a: float):
    c = wp.cos(a)
    s = wp.sin(a)
    return wp.mat44(c, 0.0, s, 0.0, 0.0, 1.0, 0.0, 0.0, -s, 0.0, c, 0.0, 0.0, 0.0, 0.0, 1.0)


@wp.func
def rot_z(a: float):
    c = wp.cos(a)
    s = wp.sin(a)
    return wp.mat44(c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)


@wp.func
def translate(t: wp.vec3):
    return wp.mat44(1.0, 0.0, 0.0, t[0], 0.0, 1.0, 0.0, t[1], 0.0, 0.0, 1.0, t[2], 0.0, 0.0, 0.0, 1.0)
