"""Instance transforms for rendering: the swarm state -> 4x4 matrices for every butterfly part at once, with
frustum culling and level of detail.

Rows are written in the column-major order OpenGL reads (pyrender's instance buffers), 16 floats per instance,
so the output arrays are the GL buffers' contents as they are: on CUDA the kernel writes straight into the
mapped GL buffers (CUDA-OpenGL interop), on the CPU into host arrays copied with glBufferSubData. One launch per
species group; each visible butterfly takes the next free row (an atomic counter per level) of the buffers of
its level, and the draw of that level uses as many instances as the counter says. Culled butterflies cost no
vertex work. On the CPU the launch is sequential, so rows keep the group's order (deterministic frames).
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


# ---------------------------------------------------------------------- culling and level of detail
LOD_CULLED = wp.constant(-1)
FAR_INSTANCED = wp.constant(0)  # how the far level is drawn: instanced like the near levels,
FAR_MERGED = wp.constant(1)  # as one merged mesh whose vertices the kernel writes,
FAR_SPLAT = wp.constant(2)  # or rasterised by kernels/splat.py into the frame GL drew


@wp.struct
class View:
    """This frame's camera for culling and level of detail, and the per-level instance counters."""

    planes: wp.array(dtype=wp.vec4)  # the frustum's six planes, inward normals: n.x + d >= 0 inside
    eye: wp.vec3  # [cm]
    focal_px: float  # pixels per unit of size / distance
    counts: wp.array(dtype=int)  # instances per level, every family's entries back to back, zeroed before


@wp.func
def view_level(c: wp.vec3, radius: float, view: View, size: float, px_high: float, px_low: float):
    """-1 when the bounding sphere (c, radius) lies outside the view frustum, else the level of detail from
    the projected size of ``size`` [cm] in pixels: 0 (high) at >= px_high, 1 (low) at >= px_low, 2 (far) below."""
    for k in range(6):
        pl = view.planes[k]
        if pl[0] * c[0] + pl[1] * c[1] + pl[2] * c[2] + pl[3] < -radius:
            return LOD_CULLED
    dist = wp.max(wp.length(c - view.eye), 1.0e-3)
    px = size * view.focal_px / dist
    if px >= px_high:
        return 0
    if px >= px_low:
        return 1
    return 2


@wp.func
def write_vertex(out: wp.array2d(dtype=float), r: int, m: wp.mat44, p: wp.vec3, n: wp.vec3):
    """Position and normal of a template vertex under m into row r of a merged mesh's vertex buffer."""
    q = wp.transform_point(m, p)
    u = wp.normalize(wp.transform_vector(m, n))
    for k in range(3):
        out[r, k] = q[k]
        out[r, 3 + k] = u[k]


@wp.func
def butterfly_matrices(p: wp.vec3, yaw: float, pitch: float, phi: float, beta: float, rt: wp.vec3):
    body = translate(p) * rot_z(yaw) * rot_y(-pitch)
    left = body * translate(wp.vec3(rt[0], rt[1], rt[2])) * rot_x(phi) * rot_y(-beta)
    right = body * translate(wp.vec3(rt[0], -rt[1], rt[2])) * rot_x(-phi) * rot_y(-beta)
    return body, left, right


@wp.kernel
def butterfly_instances(
    # Data in:
    pos: wp.array(dtype=wp.vec3),
    yaw: wp.array(dtype=float),
    pitch: wp.array(dtype=float),
    flap: wp.array(dtype=float),
    feather: wp.array(dtype=float),
    members: wp.array(dtype=int),  # the butterflies of one species group
    root: wp.array(dtype=wp.vec3),
    wing_length: float,  # [cm], the projected size that picks the level
    radius: float,  # bounding sphere around the centre of mass [cm]
    view: View,
    px_high: float,
    px_low: float,
    count_at: int,  # this group's 3 entries of view.counts (high, low, far)
    # The far level's template (body and both wings as triangle-soup vertices; part 0 body, 1 left, 2 right)
    t_pos: wp.array(dtype=wp.vec3),
    t_nrm: wp.array(dtype=wp.vec3),
    t_part: wp.array(dtype=int),
    # Data out: body / left wing / right wing instance buffers of the high and low meshes; the far mesh's
    # vertex buffer (10 floats per vertex: position, normal, colour; the colours are left as they are)
    b0: wp.array2d(dtype=float), l0: wp.array2d(dtype=float), r0: wp.array2d(dtype=float),
    b1: wp.array2d(dtype=float), l1: wp.array2d(dtype=float), r1: wp.array2d(dtype=float),
    b2: wp.array2d(dtype=float), l2: wp.array2d(dtype=float), r2: wp.array2d(dtype=float),
    far_out: wp.array2d(dtype=float),
    far_ids: wp.array(dtype=int),  # splatted far level: the far butterflies' indices
    far_mode: int,  # the far level: FAR_INSTANCED (b2, l2, r2), FAR_MERGED (far_out) or FAR_SPLAT (far_ids)
    count_only: int,  # 1: only count the instances per level (to map just the buffers that will be written)
):
    """Frustum culling and level of detail for one species group: every visible butterfly's three matrices go
    to the next free row of its level's instance buffers; a far butterfly's template vertices into the far
    level's merged, non-instanced mesh (``FAR_MERGED``), or its index into the list kernels/splat.py draws
    (``FAR_SPLAT``). ``view.counts`` says how many instances each level has."""
    i = members[wp.tid()]
    p = pos[i]
    level = view_level(p, radius, view, wing_length, px_high, px_low)
    if level < 0:
        return
    slot = wp.atomic_add(view.counts, count_at + level, 1)
    if count_only != 0:
        return
    if level == 2 and far_mode == FAR_SPLAT:
        far_ids[slot] = i
        return
    body, left, right = butterfly_matrices(p, yaw[i], pitch[i], flap[i], feather[i], root[i])
    if level == 0:
        write_cm(b0, slot, body)
        write_cm(l0, slot, left)
        write_cm(r0, slot, right)
    elif level == 1:
        write_cm(b1, slot, body)
        write_cm(l1, slot, left)
        write_cm(r1, slot, right)
    elif far_mode == FAR_INSTANCED:
        write_cm(b2, slot, body)
        write_cm(l2, slot, left)
        write_cm(r2, slot, right)
    else:
        nv = t_pos.shape[0]
        for j in range(nv):
            m = body
            if t_part[j] == 1:
                m = left
            elif t_part[j] == 2:
                m = right
            write_vertex(far_out, slot * nv + j, m, t_pos[j], t_nrm[j])


@wp.kernel
def static_instances(
    poses: wp.array(dtype=wp.mat44),  # fixed instance transforms (flowers: stems, leaves, heads)
    radius: float,  # bounding sphere of the mesh about its origin, before the instance's scale [cm]
    size: float,  # the projected size that picks the level [cm]
    view: View,
    px_high: float,
    px_low: float,
    count_at: int,  # this mesh's 2 entries of view.counts (near, far)
    near_out: wp.array2d(dtype=float),  # levels 0 and 1: instance buffer
    t_pos: wp.array(dtype=wp.vec3),  # level 2 merged: the far mesh's template vertices (triangle soup) ...
    t_nrm: wp.array(dtype=wp.vec3),
    far_out: wp.array2d(dtype=float),  # ... written into its vertex buffer; instanced: its instance buffer
    far_ids: wp.array(dtype=int),  # splatted: the far instances' indices
    has_far: int,
    far_mode: int,  # FAR_INSTANCED, FAR_MERGED or FAR_SPLAT
    count_only: int,  # 1: only count the instances per level
):
    """Culling and two levels (near: 0-1, far: 2) for static instances; a mesh without a far version is not
    drawn at the far level (leaves)."""
    m = poses[wp.tid()]
    c = wp.vec3(m[0, 3], m[1, 3], m[2, 3])
    s = wp.max(wp.max(wp.length(wp.vec3(m[0, 0], m[1, 0], m[2, 0])), wp.length(wp.vec3(m[0, 1], m[1, 1], m[2, 1]))),
               wp.length(wp.vec3(m[0, 2], m[1, 2], m[2, 2])))
    level = view_level(c, radius * s, view, size, px_high, px_low)
    if level < 0:
        return
    if count_only != 0:
        if level < 2:
            wp.atomic_add(view.counts, count_at, 1)
        elif has_far != 0:
            wp.atomic_add(view.counts, count_at + 1, 1)
        return
    if level < 2:
        write_cm(near_out, wp.atomic_add(view.counts, count_at, 1), m)
    elif has_far != 0 and far_mode == FAR_INSTANCED:
        write_cm(far_out, wp.atomic_add(view.counts, count_at + 1, 1), m)
    elif has_far != 0 and far_mode == FAR_SPLAT:
        far_ids[wp.atomic_add(view.counts, count_at + 1, 1)] = wp.tid()
    elif has_far != 0:
        slot = wp.atomic_add(view.counts, count_at + 1, 1)
        nv = t_pos.shape[0]
        for j in range(nv):
            write_vertex(far_out, slot * nv + j, m, t_pos[j], t_nrm[j])
