"""Every butterfly's body and wing transforms for export (USD, glTF): the pose of kernels/poses.py, uncalled.

The render kernels cull and sort by level of detail; an export wants every instance, in a fixed order. One
thread per butterfly writes its three parts (body, left wing, right wing) as position + unit quaternion (x, y,
z, w) and, when ``matrices`` is set, as the 4x4 matrix, at rows ``first[i]``, ``first[i] + count[i]``,
``first[i] + 2 count[i]`` (its species' block of instances: all bodies, then all left wings, then all right
wings). A perched butterfly stands on its flower's head as the renderer draws it (kernels/perch.py: ``b.perch``,
``b.mode``, its species' ``lift`` and ``closed`` per butterfly).
"""

import warp as wp

from .perch import perch_flower, perched_matrices
from .poses import Butterflies, butterfly_pose
from .types import MODULE_OPTIONS

wp.set_module_options(MODULE_OPTIONS)


@wp.func
def write_part(row: int, m: wp.mat44, pos: wp.array(dtype=wp.vec3), rot: wp.array(dtype=wp.quat),
               matrices: wp.array(dtype=wp.mat44)):
    pos[row] = wp.vec3(m[0, 3], m[1, 3], m[2, 3])
    r = wp.mat33(m[0, 0], m[0, 1], m[0, 2], m[1, 0], m[1, 1], m[1, 2], m[2, 0], m[2, 1], m[2, 2])
    rot[row] = wp.normalize(wp.quat_from_matrix(r))
    if matrices:
        matrices[row] = m


@wp.kernel
def instance_transforms(b: Butterflies, first: wp.array(dtype=int), count: wp.array(dtype=int),
                        lift: wp.array(dtype=float), closed: wp.array(dtype=float),
                        pos: wp.array(dtype=wp.vec3), rot: wp.array(dtype=wp.quat), matrices: wp.array(dtype=wp.mat44)):
    """Body, left wing and right wing of butterfly i (see the module's docstring)."""
    i = wp.tid()
    body, left, right = butterfly_pose(b, i)
    if b.perch.count > 0:
        f = perch_flower(b.perch, b.pos[i], b.mode[i])
        if f >= 0:
            body, left, right = perched_matrices(b.perch, f, b.yaw[i], b.flap[i], closed[i], lift[i], b.root[i])
    r = first[i]
    c = count[i]
    write_part(r, body, pos, rot, matrices)
    write_part(r + c, left, pos, rot, matrices)
    write_part(r + 2 * c, right, pos, rot, matrices)
