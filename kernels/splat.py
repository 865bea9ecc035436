"""The far level drawn by Warp kernels into the frame GL drew ("splatting"), instead of by GL.

Far butterflies and flower parts are a few pixels wide: GL spends most of a large frame setting up their
sub-pixel triangles on the chip's few graphics units, while a kernel on the compute units rasterises them
quickly. After GL has drawn the near levels and the ground,
the colour and depth buffers are read (on CUDA into pixel-buffer objects mapped through CUDA-OpenGL interop, so
the frame stays on the GPU); then, for every far instance, a thread transforms the far template's triangles
(the same meshes the GL far level uses), and rasterises each with 4 coverage samples per pixel in the rotated-
grid pattern of 4x multisampling, depth-tested against GL's depth:

1. pass 0: the nearest splat depth per pixel (``atomic_min`` into ``zbuf``, which starts as GL's depth);
2. pass 1: the triangle that owns that depth blends its flat-shaded colour over the pixel with
   alpha = covered samples / 4 (sub-pixel triangles fade in as multisampling would show them).

Triangles are shaded flat as shaders/mesh.frag lights a surface (sun, sky and ground light, a wing's
translucency, haze), without shadows: far butterflies and flowers neither cast nor receive them. Images are GL's: bottom row first, window
depth in [0, 1]. The far instances and their mesh come in a
:class:`~warpfly.kernels.poses.Far` (the pose kernels wrote its index list). On the CPU launches are
sequential, so the frame is deterministic; on CUDA only exact depth ties between different triangles can race.
"""

import warp as wp

from .poses import Butterflies, Family, Far, Template, butterfly_pose
from .types import MODULE_OPTIONS

wp.set_module_options(MODULE_OPTIONS)

MAX_SPAN = wp.constant(96)  # a far triangle's bounding box is clamped to this many pixels per side


@wp.struct
class Raster:
    """The frame being composed and the camera that drew it."""

    color: wp.array3d(dtype=wp.uint8)  # (H, W, 3), GL's colour buffer, bottom row first
    depth: wp.array2d(dtype=float)  # (H, W), GL's window depth in [0, 1]
    zbuf: wp.array2d(dtype=float)  # (H, W), nearest splat depth; a copy of ``depth`` before pass 0
    view_proj: wp.mat44  # world -> clip (projection x view)
    width: int
    height: int
    # lit as shaders/mesh.frag lights a surface (warpfly/render/look.py), without shadows:
    # c = colour^2.2 * (mix(ground_light, sky_light, (1 + n.z) / 2) + sun max(n . light, 0)), hazed towards the
    # sky's colour with the distance from the eye, encoded (1 - exp(-exposure c))^(1/2.2)
    light: wp.vec3  # unit vector towards the sun
    sun: wp.vec3  # the sun's light (linear RGB)
    sky_light: wp.vec3
    ground_light: wp.vec3
    eye: wp.vec3  # the camera [cm]
    haze: wp.vec2  # 1 / haze distance [1/cm], distance where the haze is complete [cm]
    sky_zenith: wp.vec3  # linear RGB
    sky_horizon: wp.vec3
    glow: wp.vec2  # the sun's glow: strength, power
    exposure: float  # the frame's colour: (1 - exp(-exposure c))^(1/2.2)
    translucency: float  # a wing (template part 1 or 2 of a butterfly) also lets this share of the light on its
    # other side through: + translucency (mix(sky_light, ground_light, (1 + n.z) / 2) + sun max(-n . light, 0))


@wp.func
def to_screen(r: Raster, x: wp.vec3):
    """Window coordinates (pixels, y up; depth in [0, 1]) of a world point, and the clip w (> 0: in front)."""
    q = r.view_proj * wp.vec4(x[0], x[1], x[2], 1.0)
    w = q[3]
    inv = 1.0 / wp.where(w > 1.0e-6, w, 1.0e-6)
    return wp.vec3((q[0] * inv * 0.5 + 0.5) * float(r.width), (q[1] * inv * 0.5 + 0.5) * float(r.height),
                   q[2] * inv * 0.5 + 0.5), w


@wp.func
def edge(a: wp.vec3, b: wp.vec3, x: float, y: float):
    return (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])


@wp.func
def sample_offset(k: int):
    """Sample k of the 4x rotated grid inside a pixel (as GL's 4x multisampling places them)."""
    if k == 0:
        return wp.vec2(0.375, 0.125)
    if k == 1:
        return wp.vec2(0.875, 0.375)
    if k == 2:
        return wp.vec2(0.125, 0.625)
    return wp.vec2(0.625, 0.875)


@wp.func
def raster_triangle(r: Raster, a: wp.vec3, b: wp.vec3, c: wp.vec3, shade: wp.vec3, write: int):
    """Pass 0 (``write`` = 0): the triangle's depth into ``zbuf`` where it covers a sample and lies in front of
    GL's geometry; pass 1: blends ``shade`` (RGB in [0, 255]) where it owns the nearest depth."""
    area = edge(a, b, c[0], c[1])
    if area < 1.0e-12:
        return  # back face (clockwise on screen) or degenerate: culled, as pyrender's GL_BACK culling does
    inv_area = 1.0 / area
    x0 = wp.max(int(wp.floor(wp.min(wp.min(a[0], b[0]), c[0]))), 0)
    x1 = wp.min(int(wp.floor(wp.max(wp.max(a[0], b[0]), c[0]))), wp.min(r.width - 1, x0 + MAX_SPAN - 1))
    y0 = wp.max(int(wp.floor(wp.min(wp.min(a[1], b[1]), c[1]))), 0)
    y1 = wp.min(int(wp.floor(wp.max(wp.max(a[1], b[1]), c[1]))), wp.min(r.height - 1, y0 + MAX_SPAN - 1))
    for y in range(y0, y1 + 1):
        for x in range(x0, x1 + 1):
            cover = int(0)
            for k in range(4):
                o = sample_offset(k)
                sx = float(x) + o[0]
                sy = float(y) + o[1]
                w0 = edge(b, c, sx, sy) * inv_area
                w1 = edge(c, a, sx, sy) * inv_area
                w2 = edge(a, b, sx, sy) * inv_area
                if w0 >= 0.0 and w1 >= 0.0 and w2 >= 0.0:
                    cover += 1
            if cover == 0:
                continue
            cx = float(x) + 0.5
            cy = float(y) + 0.5
            z = (edge(b, c, cx, cy) * a[2] + edge(c, a, cx, cy) * b[2] + edge(a, b, cx, cy) * c[2]) * inv_area
            z = wp.clamp(z, wp.min(wp.min(a[2], b[2]), c[2]), wp.max(wp.max(a[2], b[2]), c[2]))
            if z >= r.depth[y, x]:
                continue  # behind what GL drew
            if write == 0:
                wp.atomic_min(r.zbuf, y, x, z)
            elif z <= r.zbuf[y, x]:
                alpha = float(cover) * 0.25
                for ch in range(3):
                    old = float(r.color[y, x, ch])
                    r.color[y, x, ch] = wp.uint8(int(old + (shade[ch] - old) * alpha + 0.5))


@wp.func
def sky(r: Raster, d: wp.vec3):
    """The sky's colour (linear) in direction d, as shaders/mesh.frag's sky()."""
    up = wp.clamp(d[2], 0.0, 1.0)
    c = r.sky_horizon + (r.sky_zenith - r.sky_horizon) * wp.sqrt(up)
    cs = wp.max(wp.dot(d, r.light), 0.0)
    c4 = cs * cs * cs * cs
    return c + r.sun * (r.glow[0] * wp.pow(cs, r.glow[1]) + 0.25 * r.glow[0] * c4)


@wp.func
def shade(r: Raster, base: wp.vec3, n: wp.vec3, x: wp.vec3, thin: float):
    """RGB in [0, 255] of a surface of colour ``base`` and normal n at x, lit and hazed as the shaders do; ``thin``
    of the light on its other side comes through it (a wing's translucency, else 0)."""
    lin = wp.vec3(wp.pow(base[0], 2.2), wp.pow(base[1], 2.2), wp.pow(base[2], 2.2))
    a = 0.5 + 0.5 * n[2]
    nl = wp.dot(n, r.light)
    lit = r.ground_light + (r.sky_light - r.ground_light) * a + r.sun * wp.max(nl, 0.0)
    lit += (r.sky_light + (r.ground_light - r.sky_light) * a + r.sun * wp.max(-nl, 0.0)) * thin
    c = wp.cw_mul(lin, lit)
    to = x - r.eye
    dist = wp.length(to)
    d = to / wp.max(dist, 1.0e-6)
    f = 1.0 - wp.exp(-dist * r.haze[0])
    e0 = 0.6 * r.haze[1]
    s = wp.clamp((dist - e0) / wp.max(r.haze[1] - e0, 1.0e-6), 0.0, 1.0)
    f = wp.max(f, s * s * (3.0 - 2.0 * s))
    h = sky(r, wp.vec3(d[0], d[1], wp.max(d[2], 0.0)))
    c = c + (h - c) * f
    g = 1.0 / 2.2
    k = -r.exposure
    return wp.vec3(wp.pow(1.0 - wp.exp(k * wp.max(c[0], 0.0)), g), wp.pow(1.0 - wp.exp(k * wp.max(c[1], 0.0)), g),
                   wp.pow(1.0 - wp.exp(k * wp.max(c[2], 0.0)), g)) * 255.0


@wp.func
def splat_mesh(r: Raster, m0: wp.mat44, m1: wp.mat44, m2: wp.mat44, t: Template, write: int):
    """Every triangle of a far template (triangle soup; ``t.part`` picks m0 / m1 / m2 per vertex: a butterfly's
    wings, translucent, are parts 1 and 2)."""
    for k in range(t.pos.shape[0] // 3):
        j = 3 * k
        m = m0
        thin = float(0.0)
        if t.part[j] == 1:
            m = m1
            thin = r.translucency
        elif t.part[j] == 2:
            m = m2
            thin = r.translucency
        pa = wp.transform_point(m, t.pos[j])
        pb = wp.transform_point(m, t.pos[j + 1])
        pc = wp.transform_point(m, t.pos[j + 2])
        a, wa = to_screen(r, pa)
        b, wb = to_screen(r, pb)
        c, wc = to_screen(r, pc)
        if wa <= 0.0 or wb <= 0.0 or wc <= 0.0:
            continue  # (far instances lie in front of the camera; this guards the projection)
        rgb = wp.vec3(0.0)
        if write != 0:
            n = wp.normalize(wp.transform_vector(m, t.nrm[j]))
            base = (t.col[j] + t.col[j + 1] + t.col[j + 2]) * (1.0 / 3.0)  # GL interpolates vertex colours
            rgb = shade(r, base, n, (pa + pb + pc) * (1.0 / 3.0), thin)
        raster_triangle(r, a, b, c, rgb, write)


@wp.kernel
def splat_butterflies(b: Butterflies, far: Far, r: Raster, write: int):
    """One far butterfly per thread (``far.ids``, written by kernels/poses.butterfly_instances)."""
    body, left, right = butterfly_pose(b, far.ids[wp.tid()])
    splat_mesh(r, body, left, right, far.mesh, write)


@wp.kernel
def splat_static(fam: Family, far: Far, r: Raster, write: int):
    """One far static instance per thread (``far.ids``, written by kernels/poses.static_instances)."""
    m = fam.poses[far.ids[wp.tid()]]
    splat_mesh(r, m, m, m, far.mesh, write)
