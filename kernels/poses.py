"""Instance transforms for rendering: the swarm state -> 4x4 matrices for every butterfly part at once, with
frustum culling and level of detail.

Rows are written in the column-major order OpenGL reads (pyrender's instance buffers), 16 floats per instance,
so the output arrays are the GL buffers' contents as they are: on CUDA the kernel writes straight into the
mapped GL buffers (CUDA-OpenGL interop), on the CPU into host arrays copied with glBufferSubData. One launch per
family (a species group, or one static mesh); each visible instance takes the next free row (an atomic counter
per level) of the buffers of its level, and the draw of that level uses as many instances as the counter says.
Culled butterflies cost no vertex work. On the CPU the launch is sequential, so rows keep the family's order
(deterministic frames).

Buffers travel in structs: :class:`Parts` (one level's three instance buffers), :class:`Far` (how the far level
is drawn and its buffers), :class:`Family` (which instances, how they pick a level), :class:`Butterflies` (the
swarm state). An array field a launch does not use stays unset (a null array): its branch never runs.

Frames follow kernels/flight.py: body R_z(yaw) R_y(-pitch); wing of side s: R_x(s phi) R_y(-beta) about its root.

Motion blur: at the near levels each butterfly's parts take ``View.copies`` consecutive rows (or the wings
``View.copies_low`` / ``copies_high``, the body ``copies_body``, where set), its poses at that many instants
over the shutter (the exposure ``View.shutter`` [s] that ends at the state's time): the body moved back along
its velocity, its pitch where it was then (a prescribed pitch: the pitching curve at the
earlier beat phase, the offset held; a dynamic pitch, issue 14: back along its rate), the wings' flapping and
feathering angles where the beat phase was then (:func:`wing_angles_before`: the half
strokes before the current one taken as its mirror image, as they are in steady flapping). The shaders give
each pose its share of a pixel's samples. The far levels take the state's pose, one row.

Perched butterflies (where ``Butterflies.perch`` is set) stand on their flower's head (kernels/perch.py).
"""

import warp as wp

from .kinematics import BeatShape, beat_shape, feathering, flapping, pitching
from .perch import Perches, perch_flower, perched_matrices
from .transforms import rot_x, rot_y, rot_z, translate, write_cm
from .types import MODULE_OPTIONS, Mode

wp.set_module_options(MODULE_OPTIONS)


# ---------------------------------------------------------------------- what the kernels read and write
LOD_CULLED = wp.constant(-1)
FAR_NONE = wp.constant(-1)  # how the far level is drawn: not at all (a mesh without a far version),
FAR_INSTANCED = wp.constant(0)  # instanced like the near levels,
FAR_MERGED = wp.constant(1)  # as one merged mesh whose vertices the kernel writes,
FAR_SPLAT = wp.constant(2)  # or rasterised by kernels/splat.py into the frame GL drew


@wp.struct
class View:
    """This frame's camera for culling and level of detail, and the per-level instance counters."""

    planes: wp.array(dtype=wp.vec4)  # the frustum's six planes, inward normals: n.x + d >= 0 inside
    eye: wp.vec3  # [cm]
    focal_px: float  # pixels per unit of size / distance
    counts: wp.array(dtype=int)  # instances per level, every family's entries back to back, zeroed before
    shutter: float  # exposure per frame, ending at the state's time [s]
    copies: int  # sub-frame poses per butterfly at the near levels (1: the state's pose only), but where set:
    copies_low: int  # its wings' at the low level and ...
    copies_high: int  # ... at the high level (more than the body's: the wings sweep many pixels) ...
    copies_body: int  # ... and its body's at both
    gap_px: float  # > 0: a butterfly's wings take only as many of their copies (halving) as keep the wing tip's
    # steps between them under this on screen [px] (at least ``copies``)


@wp.struct
class Butterflies:
    """The swarm state the butterflies are posed from (warpfly.swarm's arrays, one entry per butterfly)."""

    pos: wp.array(dtype=wp.vec3)  # centre of mass [cm]
    yaw: wp.array(dtype=float)  # [rad]
    pitch: wp.array(dtype=float)  # [rad]
    flap: wp.array(dtype=float)  # flapping angle phi [rad]
    feather: wp.array(dtype=float)  # feathering angle beta [rad]
    root: wp.array(dtype=wp.vec3)  # the left wing's root in the body frame [cm] (the right one: y mirrored)
    # for the poses over the shutter (kernels/types.SwarmState)
    vel: wp.array(dtype=wp.vec3)  # [cm/s]
    phase: wp.array(dtype=float)  # beat phase in [0, 1)
    stroke_from: wp.array(dtype=float)  # the current half stroke's flapping angles [rad] ...
    stroke_to: wp.array(dtype=float)
    stroke_freq: wp.array(dtype=float)  # ... and beat frequency [Hz]
    held: wp.array(dtype=int)  # 1: wings held still
    mode: wp.array(dtype=int)  # flight mode (kernels/types.Mode)
    pitch_rate: wp.array(dtype=float)  # d pitch / dt [rad/s] (a dynamic pitch's state; 0 when prescribed)
    perch: Perches  # where perched butterflies stand (kernels/perch.py; unset: where the state has them)


@wp.struct
class Beat:
    """A species' wing-beat shape (kernels/kinematics.py; SpeciesParams' fields of the same meaning)."""

    downstroke: float  # share of the period in the downstroke
    cycloid: float  # flapping easing blend
    feather_lead: float  # [periods]
    feather_sharpness: float
    feather_up: float  # [rad]
    feather_down: float  # [rad]
    pitch_dynamic: int  # 0: the body pitch is offset + pitching(phase) (the paper's); 1: a state (its rate moves it)
    pitch_lag: float  # [periods]
    pitch_up: float  # [rad]
    pitch_down: float  # [rad]


@wp.struct
class Family:
    """Instances that share one placement and pick a level per frame: a species group or one static mesh."""

    members: wp.array(dtype=int)  # butterflies: the group's indices
    poses: wp.array(dtype=wp.mat44)  # static: the fixed instance transforms
    radius: float  # bounding sphere [cm] (static: about the mesh's origin, before the instance's scale)
    size: float  # the size whose projection picks the level [cm]
    px_high: float  # projected size [px] from which the high level is drawn ...
    px_low: float  # ... and the low level (below: far)
    count_at: int  # this family's first entry of View.counts (butterflies: high, low, far; static: near, far)
    cap_high: int  # butterflies: instances the high level holds (beyond: drawn at the low level) ...
    cap_low: int  # ... and the low level (beyond: the far level)
    beat: Beat  # butterflies: the species' wing beat
    perch_lift: float  # butterflies: the body's centre above what it stands on when perched [cm] ...
    perch_closed: float  # ... and the wings' folded angle the simulation holds them at [rad]


@wp.struct
class Parts:
    """One level's instance buffers, rows of 16 floats: body, left wing, right wing (a static mesh: ``body``)."""

    body: wp.array2d(dtype=float)
    left: wp.array2d(dtype=float)
    right: wp.array2d(dtype=float)


@wp.struct
class Template:
    """A far mesh as triangle soup, per vertex: position, normal, colour, part (0 body, 1 left, 2 right wing;
    0 for one-part meshes). The merged level reads positions, normals and parts; the splat all four."""

    pos: wp.array(dtype=wp.vec3)  # [cm]
    nrm: wp.array(dtype=wp.vec3)
    col: wp.array(dtype=wp.vec3)  # RGB in [0, 1]
    part: wp.array(dtype=int)


@wp.struct
class Far:
    """How a family's far level is drawn (``mode``) and the buffers of that way."""

    mode: int  # FAR_NONE, FAR_INSTANCED, FAR_MERGED or FAR_SPLAT
    parts: Parts  # FAR_INSTANCED: the instance buffers
    vertices: wp.array2d(dtype=float)  # FAR_MERGED: the merged mesh's vertex buffer, rows of 10 floats ...
    mesh: Template  # ... (position, normal, colour; colours left as they are) from this mesh; FAR_SPLAT too
    ids: wp.array(dtype=int)  # FAR_SPLAT: the far instances' indices, for kernels/splat.py


# ---------------------------------------------------------------------- culling and level of detail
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
def write_merged(far: Far, slot: int, m0: wp.mat44, m1: wp.mat44, m2: wp.mat44):
    """Instance ``slot`` of the merged far mesh: every template vertex under the matrix of its part."""
    t = far.mesh
    nv = t.pos.shape[0]
    for j in range(nv):
        m = m0
        if t.part[j] == 1:
            m = m1
        elif t.part[j] == 2:
            m = m2
        write_vertex(far.vertices, slot * nv + j, m, t.pos[j], t.nrm[j])


@wp.func
def write_parts(out: Parts, slot: int, body: wp.mat44, left: wp.mat44, right: wp.mat44):
    write_cm(out.body, slot, body)
    write_cm(out.left, slot, left)
    write_cm(out.right, slot, right)


@wp.func
def butterfly_matrices(p: wp.vec3, yaw: float, pitch: float, phi: float, beta: float, rt: wp.vec3):
    body = translate(p) * rot_z(yaw) * rot_y(-pitch)
    left = body * translate(wp.vec3(rt[0], rt[1], rt[2])) * rot_x(phi) * rot_y(-beta)
    right = body * translate(wp.vec3(rt[0], -rt[1], rt[2])) * rot_x(-phi) * rot_y(-beta)
    return body, left, right


@wp.func
def butterfly_pose(b: Butterflies, i: int):
    """Body, left wing and right wing matrices of butterfly i."""
    return butterfly_matrices(b.pos[i], b.yaw[i], b.pitch[i], b.flap[i], b.feather[i], b.root[i])


@wp.func
def shape_of(beat: Beat):
    """A species' beat shape in the form the phase functions take it (kernels/kinematics.py), once per launch."""
    return beat_shape(beat.cycloid, beat.feather_lead, beat.feather_sharpness, beat.feather_up, beat.feather_down,
                      beat.pitch_lag, beat.pitch_up, beat.pitch_down)


@wp.func
def wing_angles_before(b: Butterflies, i: int, beat: Beat, sh: BeatShape, dt: float):
    """The flapping and feathering angles and the body pitch [rad] butterfly i had ``dt`` [s] before its state:
    the beat phase went back by f dt, through the half strokes before the current one as its mirror image
    (a0 <-> a1), and a prescribed pitch with it (eq. of Fig. 9 c: the pitching curve there, the offset held); a
    dynamic pitch back along its rate; held wings (and perched butterflies) had the angles they have."""
    f = b.stroke_freq[i]
    pitch = b.pitch[i] - b.pitch_rate[i] * dt
    if b.held[i] != 0 or b.mode[i] == int(Mode.PERCHED) or f <= 0.0 or dt <= 0.0:
        return b.flap[i], b.feather[i], pitch
    d = beat.downstroke
    tau = b.phase[i]
    a0 = b.stroke_from[i]
    a1 = b.stroke_to[i]
    down = tau < d
    share = wp.where(down, d, 1.0 - d)
    u = wp.where(down, tau / d, (tau - d) / (1.0 - d))
    back = f * dt  # periods
    for _ in range(8):
        du = back / share
        if du <= u:
            u -= du
            break
        back -= u * share
        down = not down  # into the half stroke before, run the other way
        share = wp.where(down, d, 1.0 - d)
        u = 1.0
        t = a0
        a0 = a1
        a1 = t
    u = wp.clamp(u, 0.0, 1.0)
    phi, rate = flapping(a0, a1, u, 0.0, sh)
    tau_then = wp.where(down, u * d, d + u * (1.0 - d))
    beta = feathering(tau_then, d, 1.0 / d, 1.0 / (1.0 - d), sh)
    if beat.pitch_dynamic == 0:
        pitch = b.pitch[i] + (pitching(tau_then, sh) - pitching(tau, sh))
    return phi, beta, pitch


@wp.func
def sub_frame_dt(shutter: float, k: int, n: int):
    """How long before the state's time pose k of n over the shutter [s] was (earliest first; one pose: now)."""
    if n <= 1:
        return 0.0
    return shutter * (1.0 - (float(k) + 0.5) / float(n))


@wp.func
def or_copies(n: int, fallback: int):
    """A View's count of copies, where 0 (unset) means ``fallback``."""
    return wp.where(n > 0, n, fallback)


@wp.func
def pose_before(b: Butterflies, i: int, beat: Beat, sh: BeatShape, dt: float):
    """Body, left and right wing matrices of butterfly i ``dt`` [s] before its state (``sh``: ``beat``'s shape)."""
    phi, beta, pitch = wing_angles_before(b, i, beat, sh, dt)
    return butterfly_matrices(b.pos[i] - b.vel[i] * dt, b.yaw[i], pitch, phi, beta, b.root[i])


@wp.func
def pose_of(b: Butterflies, i: int, fam: Family, sh: BeatShape, dt: float, f: int):
    """Butterfly i's matrices ``dt`` [s] before its state; perched on flower ``f`` >= 0: standing on its head."""
    if f >= 0:
        return perched_matrices(b.perch, f, b.yaw[i], b.flap[i], fam.perch_closed, fam.perch_lift, b.root[i])
    return pose_before(b, i, fam.beat, sh, dt)


@wp.func
def wing_copies(b: Butterflies, i: int, beat: Beat, sh: BeatShape, view: View, n: int, span: float):
    """How many of its ``n`` wing copies butterfly i takes: ``n`` without ``view.gap_px``, else the fewest of
    copies, 2 copies, 4 copies ... n that keep the steps of its left wing's tip (``span`` [cm] out along the wing)
    between them under gap_px on screen, its path over the shutter measured at n poses."""
    if view.gap_px <= 0.0 or n <= view.copies:
        return n
    travel = float(0.0)
    prev = wp.vec3(0.0)
    for k in range(n):
        body, left, right = pose_before(b, i, beat, sh, sub_frame_dt(view.shutter, k, n))
        tip = wp.transform_point(left, wp.vec3(0.0, span, 0.0))
        if k > 0:
            travel += wp.length(tip - prev)
        prev = tip
    px = travel * view.focal_px / wp.max(wp.length(b.pos[i] - view.eye), 1.0e-3)
    m = wp.max(view.copies, 1)
    for _ in range(8):
        if m < n and float(m) * view.gap_px < px:
            m *= 2
    return wp.min(m, n)


@wp.func
def write_used(out: wp.array2d(dtype=float), r: int, m: wp.mat44, used: int):
    """A wing copy's matrix into row r with the butterfly's count of copies in its bottom row (an affine matrix
    has 0 there; the vertex shaders read it and put it back): shaders/common.glsl ``instance_pose``."""
    write_cm(out, r, m)
    out[r, 3] = float(used)


@wp.func
def write_copies(out: Parts, slot: int, b: Butterflies, i: int, fam: Family, sh: BeatShape, view: View, n: int,
                 span: float, f: int):
    """Butterfly i's wings at ``n`` poses over the shutter ``view.shutter`` into rows slot * n ... (with
    ``view.gap_px``: at as few as :func:`wing_copies` says, the rows after them marked unused) and its body at
    ``view.copies_body`` poses into rows slot * copies_body ... (earliest first); perched on flower ``f``: all
    of them standing on it."""
    used = wing_copies(b, i, fam.beat, sh, view, n, span)
    for k in range(n):
        if k < used:
            body, left, right = pose_of(b, i, fam, sh, sub_frame_dt(view.shutter, k, used), f)
            if n > 1:
                write_used(out.left, slot * n + k, left, used)
                write_used(out.right, slot * n + k, right, used)
            else:
                write_cm(out.left, slot * n + k, left)
                write_cm(out.right, slot * n + k, right)
        else:
            for c in range(16):
                out.left[slot * n + k, c] = 0.0
                out.right[slot * n + k, c] = 0.0
            out.left[slot * n + k, 3] = float(used)
            out.right[slot * n + k, 3] = float(used)
    nb = or_copies(view.copies_body, view.copies)
    for k in range(nb):
        body, left, right = pose_of(b, i, fam, sh, sub_frame_dt(view.shutter, k, nb), f)
        write_cm(out.body, slot * nb + k, body)


@wp.kernel
def butterfly_instances(b: Butterflies, fam: Family, view: View, high: Parts, low: Parts, far: Far,
                        count_only: int):
    """Frustum culling and level of detail for one species group (one thread per member): every visible
    butterfly's three matrices go to the next free row of its level's instance buffers (the near levels: its
    poses over the shutter); a far butterfly's template vertices into the far level's merged,
    non-instanced mesh (``FAR_MERGED``), or its index into the list kernels/splat.py draws (``FAR_SPLAT``).
    ``view.counts`` says how many instances each level has; with ``count_only`` != 0 nothing else is written
    (to map just the buffers that will be written)."""
    i = fam.members[wp.tid()]
    f = int(-1)  # the flower it stands on (perched), its body drawn on the head's top
    c = b.pos[i]
    if b.perch.count > 0:
        f = perch_flower(b.perch, c, b.mode[i])
        if f >= 0:
            c = wp.transform_point(b.perch.frame[f], wp.vec3(0.0, 0.0, fam.perch_lift))
    level = view_level(c, fam.radius, view, fam.size, fam.px_high, fam.px_low)
    if level < 0 or (level == 2 and far.mode == FAR_NONE):
        return
    slot = wp.atomic_add(view.counts, fam.count_at + level, 1)
    # a full level (its counter then exceeds its capacity; the draw takes the capacity) passes the butterfly on
    if level == 0 and slot >= fam.cap_high:
        level = 1
        slot = wp.atomic_add(view.counts, fam.count_at + 1, 1)
    if level == 1 and slot >= fam.cap_low:
        level = 2
        if far.mode == FAR_NONE:
            return
        slot = wp.atomic_add(view.counts, fam.count_at + 2, 1)
    if count_only != 0:
        return
    if level == 2 and far.mode == FAR_SPLAT:
        far.ids[slot] = i
        return
    sh = shape_of(fam.beat)
    if level == 0:
        write_copies(high, slot, b, i, fam, sh, view, or_copies(view.copies_high, view.copies), fam.size, f)
        return
    if level == 1:
        write_copies(low, slot, b, i, fam, sh, view, or_copies(view.copies_low, view.copies), fam.size, f)
        return
    body, left, right = pose_of(b, i, fam, sh, 0.0, f)
    if far.mode == FAR_INSTANCED:
        write_parts(far.parts, slot, body, left, right)
    else:
        write_merged(far, slot, body, left, right)


@wp.kernel
def static_instances(fam: Family, view: View, near: wp.array2d(dtype=float), far: Far, count_only: int):
    """Culling and two levels (near: 0-1, into the instance buffer ``near``; far: 2) for static instances (one
    thread per pose); a mesh without a far version (``FAR_NONE``) is not drawn at the far level (leaves)."""
    m = fam.poses[wp.tid()]
    c = wp.vec3(m[0, 3], m[1, 3], m[2, 3])
    s = wp.max(wp.max(wp.length(wp.vec3(m[0, 0], m[1, 0], m[2, 0])), wp.length(wp.vec3(m[0, 1], m[1, 1], m[2, 1]))),
               wp.length(wp.vec3(m[0, 2], m[1, 2], m[2, 2])))
    level = view_level(c, fam.radius * s, view, fam.size, fam.px_high, fam.px_low)
    if level < 0 or (level == 2 and far.mode == FAR_NONE):
        return
    k = int(0)
    if level == 2:
        k = 1
    slot = wp.atomic_add(view.counts, fam.count_at + k, 1)
    if count_only != 0:
        return
    if k == 0:
        write_cm(near, slot, m)
    elif far.mode == FAR_INSTANCED:
        write_cm(far.parts.body, slot, m)
    elif far.mode == FAR_SPLAT:
        far.ids[slot] = wp.tid()
    else:
        write_merged(far, slot, m, m, m)
