"""The splat kernel (kernels/splat.py) on the CPU against an independent NumPy rasterisation and shading: which
pixels a far triangle covers (4 samples per pixel in 4x multisampling's rotated grid), the colour it blends in
(lit and hazed as shaders/mesh.frag, at the triangle's centroid), GL's depth hiding it, and nothing written
outside the frame."""

import numpy as np
import warp as wp

from warpfly.kernels.poses import Family, Far, Template
from warpfly.kernels.splat import Raster, splat_static

W, H = 24, 20
SAMPLES = [(0.375, 0.125), (0.875, 0.375), (0.125, 0.625), (0.625, 0.875)]  # GL's 4x rotated grid
BACKGROUND = np.array([40, 90, 160], np.uint8)
LOOK = dict(light=np.array([0.3, -0.5, 0.81]), sun=np.array([2.1, 1.9, 1.6]), sky_light=np.array([0.35, 0.45, 0.7]),
            ground_light=np.array([0.25, 0.2, 0.12]), sky_zenith=np.array([0.1, 0.25, 0.6]),
            sky_horizon=np.array([0.55, 0.6, 0.7]), glow=np.array([0.4, 8.0]), exposure=1.3, translucency=0.3)
LOOK["light"] = LOOK["light"] / np.linalg.norm(LOOK["light"])
EYE = np.array([12.0, -60.0, 30.0])
HAZE = np.array([1.0 / 150.0, 95.0])  # 1 / haze distance [1/cm], where the haze is complete [cm]
# world (x, y, z) -> window (x px, y px, depth z / 100): the window is the world's x-y plane
VIEW_PROJ = np.array([[2.0 / W, 0, 0, -1], [0, 2.0 / H, 0, -1], [0, 0, 0.02, -1], [0, 0, 0, 1]])

# counter-clockwise on screen (front faces); the first is tall and thin with its lowest vertex far to the right of
# its lowest row, the second crosses the frame's top edge; none shares a pixel with another
TRIANGLES = [  # (vertices [cm] = [px], colour, normal, part)
    ([[3.3, 9.2, 40.0], [9.6, 1.4, 40.0], [5.1, 17.7, 40.0]], [0.9, 0.5, 0.2], [0.3, -0.4, 0.87], 0),
    ([[13.2, 14.3, 25.0], [21.7, 15.1, 25.0], [17.4, 23.6, 25.0]], [0.2, 0.8, 0.4], [-0.2, -0.6, 0.77], 1),
    ([[12.4, 1.3, 70.0], [22.8, 2.2, 70.0], [14.1, 9.4, 70.0]], [0.6, 0.6, 0.9], [0.0, -0.9, 0.44], 0),
]
HIDDEN = (slice(3, 6), slice(14, 18))  # GL drew something nearer here (rows, columns): the third is hidden there


def coverage(v):
    """(H, W) samples of each pixel inside triangle v (window coordinates)."""
    (ax, ay), (bx, by), (cx, cy) = [p[:2] for p in v]
    cover = np.zeros((H, W), int)
    for ox, oy in SAMPLES:
        x, y = np.meshgrid(np.arange(W) + ox, np.arange(H) + oy)
        e0 = (cx - bx) * (y - by) - (cy - by) * (x - bx)
        e1 = (ax - cx) * (y - cy) - (ay - cy) * (x - cx)
        e2 = (bx - ax) * (y - ay) - (by - ay) * (x - ax)
        cover += (e0 >= 0) & (e1 >= 0) & (e2 >= 0)
    return cover


def shaded(col, nrm, centre, thin):
    """RGB in [0, 255] as shaders/mesh.frag lights and hazes a surface (float64)."""
    lk = LOOK
    n = np.asarray(nrm) / np.linalg.norm(nrm)
    a = 0.5 + 0.5 * n[2]
    nl = n @ lk["light"]
    lit = lk["ground_light"] * (1 - a) + lk["sky_light"] * a + lk["sun"] * max(nl, 0.0)
    lit = lit + thin * (lk["sky_light"] * (1 - a) + lk["ground_light"] * a + lk["sun"] * max(-nl, 0.0))
    c = np.asarray(col) ** 2.2 * lit
    to = centre - EYE
    dist = np.linalg.norm(to)
    d = to / dist
    s = np.clip((dist - 0.6 * HAZE[1]) / (0.4 * HAZE[1]), 0.0, 1.0)
    f = max(1.0 - np.exp(-dist * HAZE[0]), s * s * (3 - 2 * s))
    up = max(d[2], 0.0)
    sky = lk["sky_horizon"] + (lk["sky_zenith"] - lk["sky_horizon"]) * np.sqrt(up)
    cs = max(np.array([d[0], d[1], up]) @ lk["light"], 0.0)
    sky = sky + lk["sun"] * (lk["glow"][0] * cs ** lk["glow"][1] + 0.25 * lk["glow"][0] * cs ** 4)
    c = c + (sky - c) * f
    return (1.0 - np.exp(-lk["exposure"] * np.maximum(c, 0.0))) ** (1 / 2.2) * 255.0


def expected():
    img = np.broadcast_to(BACKGROUND, (H, W, 3)).astype(float)
    for v, col, nrm, part in TRIANGLES:
        v = np.asarray(v)
        cover = coverage(v)
        if v[0, 2] == 70.0:
            cover[HIDDEN] = 0
        rgb = shaded(col, nrm, v.mean(axis=0), LOOK["translucency"] if part else 0.0)
        alpha = cover[..., None] / 4.0
        img = np.where(cover[..., None] > 0, np.floor(img + (rgb - img) * alpha + 0.5), img)
    return img


def splat():
    """The frame the kernel composes (passes 0 and 1) over BACKGROUND, and its guard row: one row past the top of the
    frame in the same buffers, which nothing may write."""
    color = np.zeros((H + 1, W, 3), np.uint8)
    color[:] = BACKGROUND
    depth = np.ones((H + 1, W), np.float32)  # GL drew nothing (the far plane) ...
    depth[HIDDEN] = 0.5  # ... but here, in front of the third triangle (0.7) and behind the others
    buf = [wp.array(color, dtype=wp.uint8, device="cpu"), wp.array(depth, dtype=float, device="cpu"),
           wp.array(depth, dtype=float, device="cpu")]
    r = Raster()
    r.color, r.depth, r.zbuf = buf[0][:H], buf[1][:H], buf[2][:H]
    r.view_proj = wp.mat44(*VIEW_PROJ.ravel())
    r.width, r.height = W, H
    for name in ("light", "sun", "sky_light", "ground_light", "sky_zenith", "sky_horizon"):
        setattr(r, name, wp.vec3(*LOOK[name]))
    r.glow, r.haze, r.eye = wp.vec2(*LOOK["glow"]), wp.vec2(*HAZE), wp.vec3(*EYE)
    r.exposure, r.translucency = LOOK["exposure"], LOOK["translucency"]
    t = Template()
    t.pos = wp.array([p for v, *_ in TRIANGLES for p in v], dtype=wp.vec3, device="cpu")
    t.nrm = wp.array([n for _, _, n, _ in TRIANGLES for _ in range(3)], dtype=wp.vec3, device="cpu")
    t.col = wp.array([c for _, c, _, _ in TRIANGLES for _ in range(3)], dtype=wp.vec3, device="cpu")
    t.part = wp.array([p for *_, p in TRIANGLES for _ in range(3)], dtype=int, device="cpu")
    fam = Family()
    fam.poses = wp.array([np.eye(4)], dtype=wp.mat44, device="cpu")
    far = Far()
    far.mesh, far.ids = t, wp.array([0], dtype=int, device="cpu")
    for write in (0, 1):
        wp.launch(splat_static, 1, inputs=[fam, far, r, write], device="cpu")
    out = buf[0].numpy()
    return out[:H].astype(float), out[H], buf[2].numpy()[H]


def test_the_splat_covers_and_shades_far_triangles_as_numpy_does():
    """Every pixel's colour within 1 of the NumPy frame: each triangle's covered samples (its rows from its lowest
    vertex's y, wherever that vertex's x lies), its colour lit and hazed at its centroid (each inside the haze's ramp,
    between 60 % and all of its end; a wing part lets light through), hidden where GL's
    depth is nearer (planted: the box's rows from b's x, the haze ramp from the haze distance, the centroid
    pa - pb + pc: each fails)."""
    got, _, _ = splat()
    want = expected()
    assert (coverage(np.asarray(TRIANGLES[0][0])) > 0).sum() > 20  # the cases reach what they test
    assert 0.6 * HAZE[1] < np.linalg.norm(np.mean(TRIANGLES[0][0], axis=0) - EYE) < HAZE[1]
    bad = np.argwhere(np.abs(got - want).max(axis=2) > 1)
    assert not len(bad), f"{len(bad)} pixels differ, first (row, col) {bad[0]}: {got[tuple(bad[0])]} != {want[tuple(bad[0])]}"
    assert (got != BACKGROUND).any(axis=2).sum() == (np.abs(want - BACKGROUND).max(axis=2) > 0).sum()


def test_a_triangle_across_the_frames_edge_writes_nothing_past_it():
    """The second triangle reaches 3.6 px above the frame: its rows stop at the frame's last (planted: the clamp at
    height instead of height - 1 blends it into the row past the frame, and its depth into zbuf's)."""
    _, guard, zguard = splat()
    np.testing.assert_array_equal(guard, np.broadcast_to(BACKGROUND, (W, 3)))
    np.testing.assert_array_equal(zguard, np.ones(W, np.float32))
