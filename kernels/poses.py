"""Instance transforms for rendering: the swarm state -> 4x4 matrices for every butterfly part at once.

Rows are written in the column-major order OpenGL reads (pyrender's instance buffers), 16 floats per instance,
so the output arrays are the GL buffers' contents as they are: on CUDA the kernel writes straight into the
mapped GL buffers (CUDA-OpenGL interop), on the CPU into host arrays copied with glBufferSubData. One launch per
mesh group (species); ``members`` lists the group's butterflies in instance order.
Frames follow kernels/flight.py: body R_z(yaw) R_y(-pitch); wing of side s: R_x(s phi) R_y(-beta) about its root.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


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


@wp.kernel
def butterfly_poses(
    # Data in:
    pos: wp.array(dtype=wp.vec3),
    yaw: wp.array(dtype=float),
    pitch: wp.array(dtype=float),
    flap: wp.array(dtype=float),
    feather: wp.array(dtype=float),
    members: wp.array(dtype=int),  # the butterflies of one mesh group (one species), in instance order
    root: wp.array(dtype=wp.vec3),  # wing root in the body frame, per butterfly [cm] (y: left wing's side)
    # Data out: the group's instance buffers, one row of 16 floats per instance
    body_out: wp.array2d(dtype=float),
    left_out: wp.array2d(dtype=float),
    right_out: wp.array2d(dtype=float),
):
    r = wp.tid()
    i = members[r]
    body = translate(pos[i]) * rot_z(yaw[i]) * rot_y(-pitch[i])
    rt = root[i]
    phi = flap[i]
    beta = feather[i]
    left = body * translate(wp.vec3(rt[0], rt[1], rt[2])) * rot_x(phi) * rot_y(-beta)
    right = body * translate(wp.vec3(rt[0], -rt[1], rt[2])) * rot_x(-phi) * rot_y(-beta)
    write_cm(body_out, r, body)
    write_cm(left_out, r, left)
    write_cm(right_out, r, right)
