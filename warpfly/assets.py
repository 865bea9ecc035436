"""Meshes generated in code (trimesh): butterflies per species, flowers of several kinds, the ground.

Butterfly parts are built in their own frames so that the kernels' angles apply directly (kernels/flight.py):
body frame x forward, y left, z up, origin at the centre of mass; each side's wings in their rest frame with the
root at the origin, the leading edge along the span axis (+y left wing, -y right wing) and the chord towards -x,
so that flapping is a rotation about x and feathering a rotation about the span (leading-edge) axis. A side's
forewing and hindwing are one part (they beat together), outlined per species and painted into a texture
(veins, bands, margins, spots, tails); wings are double-sided (every face twice, opposite windings). The far
level is vertex-coloured (the kernels of kernels/splat.py and the merged far level read vertex colours).

Vertex colours' alpha is the shaders' tag (shaders/common.glsl): butterfly parts, plants that sway, and
everything rigid. Plants and the meadow's scenery (trees, rocks, grass tufts, the grass texture) are here too.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import trimesh

from .species import Species

# Butterflies: each side's wings are a forewing over a hindwing (one part: they beat together), outlined per species
# in units of the wing length l (x towards the head, y out along the span from the root), painted into a
# texture; species fall back to the preset of their flight type.
OUTLINES = {
    "ageha": (  # Papilio xuthus: long forewing, hindwing with a tail
        [(0.00, 0.03), (0.07, 0.30), (0.09, 0.62), (0.07, 0.88), (0.02, 1.00), (-0.08, 0.99), (-0.20, 0.88),
         (-0.33, 0.72), (-0.44, 0.55), (-0.47, 0.40), (-0.40, 0.22), (-0.27, 0.08), (-0.12, 0.00)],
        [(-0.10, 0.02), (-0.12, 0.22), (-0.22, 0.42), (-0.36, 0.56), (-0.52, 0.62), (-0.66, 0.58), (-0.76, 0.52),
         (-0.84, 0.47), (-1.00, 0.50), (-1.06, 0.44), (-0.90, 0.37), (-0.86, 0.27), (-0.80, 0.16), (-0.68, 0.08),
         (-0.48, 0.03), (-0.28, 0.00)]),
    "monshiro": (  # Pieris rapae: rounded wings
        [(0.00, 0.03), (0.07, 0.35), (0.07, 0.70), (0.02, 0.92), (-0.08, 1.00), (-0.22, 0.98), (-0.36, 0.86),
         (-0.48, 0.66), (-0.52, 0.46), (-0.44, 0.24), (-0.28, 0.07), (-0.12, 0.00)],
        [(-0.12, 0.02), (-0.14, 0.24), (-0.24, 0.44), (-0.40, 0.56), (-0.58, 0.58), (-0.74, 0.50), (-0.84, 0.36),
         (-0.84, 0.20), (-0.72, 0.08), (-0.50, 0.02), (-0.30, 0.00)]),
    "ruri_tateha": (  # Kaniska canace: hooked apex, scalloped hindwing with a short point
        [(0.00, 0.03), (0.08, 0.35), (0.08, 0.70), (0.04, 0.92), (-0.04, 1.00), (-0.10, 0.96), (-0.16, 0.86),
         (-0.26, 0.82), (-0.34, 0.74), (-0.38, 0.62), (-0.48, 0.54), (-0.48, 0.40), (-0.40, 0.22), (-0.26, 0.07),
         (-0.12, 0.00)],
        [(-0.10, 0.02), (-0.12, 0.24), (-0.22, 0.44), (-0.36, 0.56), (-0.50, 0.60), (-0.58, 0.55), (-0.66, 0.58),
         (-0.74, 0.50), (-0.80, 0.47), (-0.92, 0.43), (-0.86, 0.32), (-0.87, 0.20), (-0.74, 0.08), (-0.52, 0.02),
         (-0.30, 0.00)]),
    "ichimonji_seseri": (  # Parnara guttata, a skipper: narrow pointed forewing, small hindwing
        [(0.00, 0.03), (0.06, 0.35), (0.06, 0.70), (0.03, 0.94), (-0.02, 1.00), (-0.10, 0.96), (-0.20, 0.80),
         (-0.28, 0.60), (-0.32, 0.42), (-0.28, 0.22), (-0.18, 0.06), (-0.08, 0.00)],
        [(-0.08, 0.02), (-0.10, 0.18), (-0.18, 0.32), (-0.30, 0.40), (-0.44, 0.40), (-0.54, 0.32), (-0.56, 0.20),
         (-0.48, 0.08), (-0.32, 0.02), (-0.18, 0.00)]),
}
# body: length and radius (in wing lengths), colour above and below
BODIES = {
    "ageha": (0.62, 0.055, (0.07, 0.06, 0.04), (0.80, 0.70, 0.35)),
    "monshiro": (0.72, 0.065, (0.16, 0.16, 0.16), (0.85, 0.85, 0.80)),
    "ruri_tateha": (0.70, 0.075, (0.09, 0.07, 0.07), (0.25, 0.22, 0.20)),
    "ichimonji_seseri": (0.85, 0.12, (0.33, 0.23, 0.11), (0.60, 0.47, 0.25)),
}
FALLBACK = {"fluttering": "ageha", "gliding": "ruri_tateha", "darting": "ichimonji_seseri"}
TEXTURE_PX = 256  # wing textures: texels along the span (and the chord)
TAG_BUTTERFLY = 0  # vertex alpha (the shaders' tag) of butterfly parts drawn as sub-frame copies (0-63)
TAG_RIGID = 255  # ... of everything that neither sways nor is a butterfly (shaders/common.glsl)


def sway_tag(weight: float) -> int:
    """Vertex alpha (the shaders' tag) of a plant part that sways in the wind with ``weight`` in (0, 1]."""
    return int(round(255 * (1.0 - 0.5 * weight)))


def preset_for(name: str, sp: Species) -> str:
    return name if name in OUTLINES else FALLBACK[sp.flight_type]


def _closed_spline(points, n: int) -> np.ndarray:
    """n points along the closed Catmull-Rom spline through ``points`` (a smooth outline)."""
    p = np.asarray(points, float)
    k = len(p)
    t = np.linspace(0, k, n, endpoint=False)
    i = np.floor(t).astype(int)
    u = (t - i)[:, None]
    p0, p1, p2, p3 = p[(i - 1) % k], p[i % k], p[(i + 1) % k], p[(i + 2) % k]
    return 0.5 * (2 * p1 + (p2 - p0) * u + (2 * p0 - 5 * p1 + 4 * p2 - p3) * u**2 + (3 * p1 - p0 - 3 * p2 + p3) * u**3)


def ear_clip(poly: np.ndarray) -> np.ndarray:
    """Triangles (indices into ``poly``) of a simple polygon (either orientation), by ear clipping."""
    idx = list(range(len(poly)))
    area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    if area < 0:
        idx.reverse()
    tris = []

    def cross(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    guard = 0
    while len(idx) > 3 and guard < 10 * len(poly):
        guard += 1
        for k in range(len(idx)):
            a, b, c = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            pa, pb, pc = poly[a], poly[b], poly[c]
            if cross(pa, pb, pc) <= 1e-12:
                continue  # reflex
            inside = False
            for j in idx:
                if j in (a, b, c):
                    continue
                q = poly[j]
                if cross(pa, pb, q) >= 0 and cross(pb, pc, q) >= 0 and cross(pc, pa, q) >= 0:
                    inside = True
                    break
            if not inside:
                tris.append((a, b, c))
                idx.pop(k)
                break
    tris.append(tuple(idx))
    return np.array(tris)


def _edge_distance(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest edge of a closed polygon."""
    px, py = pts[:, 0].astype(np.float32), pts[:, 1].astype(np.float32)
    best = np.full(len(pts), np.inf, np.float32)
    for (ax, ay), (bx, by) in zip(poly, np.roll(poly, -1, axis=0)):
        ex, ey = bx - ax, by - ay
        t = np.clip(((px - ax) * ex + (py - ay) * ey) / max(ex * ex + ey * ey, 1e-12), 0, 1)
        dx, dy = px - ax - t * ex, py - ay - t * ey
        np.minimum(best, dx * dx + dy * dy, out=best)
    return np.sqrt(best)


@dataclass(frozen=True)
class WingSet:
    """One species' wings of one side: the outlines (x, y in cm; fore, hind), the texture (H, W, 4) uint8 (row 0
    at the top: largest y), and the wing plane's extent the texture covers (x0, x1, y1) [cm]."""

    fore: np.ndarray
    hind: np.ndarray
    image: np.ndarray
    extent: tuple[float, float, float]

    def uv(self, xy: np.ndarray) -> np.ndarray:
        x0, x1, y1 = self.extent
        return np.column_stack([(xy[:, 0] - x0) / (x1 - x0), np.abs(xy[:, 1]) / y1])


def _paint(preset: str, x: np.ndarray, y: np.ndarray, fore: np.ndarray, hind: np.ndarray):
    """RGBA in [0, 1] of the wing plane at points (x, y) (units of the wing length): the species' pattern on the
    forewing over the hindwing, alpha 0 outside both."""
    from matplotlib.path import Path

    pts = np.column_stack([x, y])
    in_f = Path(fore).contains_points(pts)
    in_h = Path(hind).contains_points(pts) & ~in_f
    d_f, d_h = np.zeros(len(x)), np.zeros(len(x))
    d_f[in_f] = _edge_distance(fore, pts[in_f])
    d_h[in_h] = _edge_distance(hind, pts[in_h])
    r = np.hypot(x, y)  # from the root
    ang = np.arctan2(y, -x)  # 0: straight back, pi/2: out along the span
    col = np.zeros((len(x), 3))

    def spot(cx, cy, rad):
        return (x - cx) ** 2 + (y - cy) ** 2 < rad * rad

    def veins(sel, angles, width=0.011, start=0.12):
        v = np.zeros(len(x), bool)
        for a in angles:
            v |= np.abs(r * np.sin(ang - a)) < width
        return sel & v & (r > start)

    along = np.sin(np.arctan2(y - 0.45, x + 0.35) * 11.0)  # alternates along the margins (lunules, scallops)
    if preset == "ageha":
        col[:] = (0.98, 0.86, 0.36)
        col[veins(in_f, np.linspace(0.55, 1.55, 7)) | veins(in_h, np.linspace(0.25, 1.35, 6))] = (0.08, 0.07, 0.05)
        col[(in_f | in_h) & (r < 0.16)] = (0.10, 0.08, 0.05)
        bars = in_f & (x > -0.16) & (y > 0.1) & (y < 0.62) & (np.sin(y * 30.0) > 0.35)
        col[bars] = (0.08, 0.07, 0.05)
        col[in_f & (d_f < 0.13)] = (0.08, 0.07, 0.05)
        col[in_f & (d_f > 0.035) & (d_f < 0.075) & (along > 0.3)] = (0.98, 0.86, 0.36)  # yellow lunules
        col[in_h & (d_h < 0.16)] = (0.08, 0.07, 0.05)
        col[in_h & (d_h > 0.06) & (d_h < 0.11) & (along > 0.2)] = (0.35, 0.48, 0.90)  # blue scales
        col[in_h & (d_h < 0.04) & (along > 0.5)] = (0.98, 0.86, 0.36)
        col[in_h & (x < -0.9)] = (0.08, 0.07, 0.05)  # the tail
        col[in_h & spot(-0.78, 0.19, 0.065)] = (0.95, 0.42, 0.10)  # red-orange eyespot, black pupil
        col[in_h & spot(-0.78, 0.19, 0.028)] = (0.05, 0.05, 0.08)
    elif preset == "monshiro":
        col[:] = (0.97, 0.97, 0.93)
        col[in_h] = (0.97, 0.96, 0.86)
        dust = np.clip(1.0 - r / 0.28, 0, 1)[:, None]
        col = col * (1 - 0.55 * dust) + 0.55 * dust * np.array([0.35, 0.35, 0.33])
        col[veins(in_f, np.linspace(0.6, 1.5, 7), 0.006, 0.3)] = (0.82, 0.82, 0.76)
        col[in_f & (y > 0.72) & (d_f < 0.17) & (x > -0.4)] = (0.17, 0.17, 0.17)  # the dark tip
        col[in_f & (spot(-0.27, 0.60, 0.05) | spot(-0.42, 0.40, 0.04))] = (0.13, 0.13, 0.13)
        col[in_h & spot(-0.30, 0.52, 0.035)] = (0.20, 0.20, 0.20)
    elif preset == "ruri_tateha":
        col[:] = (0.11, 0.08, 0.11)
        outer_f = in_f & (d_f > 0.06) & (d_f < 0.14) & (r > 0.42) & ~((x > -0.02) & (y < 0.8))
        col[outer_f] = (0.30, 0.62, 0.96)  # the blue band ...
        col[in_h & (d_h > 0.06) & (d_h < 0.14) & (r > 0.36) & (x < -0.2)] = (0.30, 0.62, 0.96)  # ... across both
        col[in_f & spot(-0.06, 0.86, 0.04)] = (0.93, 0.93, 0.95)  # white spot near the apex
        col[(in_f | in_h) & (r < 0.2)] = (0.20, 0.16, 0.12)
        col[in_h & (d_h < 0.03) & (along > 0.4)] = (0.5, 0.45, 0.45)
    else:  # ichimonji_seseri
        col[:] = (0.47, 0.33, 0.16)
        col[(in_f | in_h) & (r < 0.22)] = (0.58, 0.44, 0.22)
        col[in_f & (d_f < 0.05)] = (0.33, 0.23, 0.11)
        col[in_h & (d_h < 0.05)] = (0.33, 0.23, 0.11)
        col[veins(in_f, np.linspace(0.7, 1.5, 6), 0.008) | veins(in_h, np.linspace(0.4, 1.2, 5), 0.008)] = (0.36, 0.25, 0.12)
        white = np.zeros(len(x), bool)
        for cx, cy in ((-0.08, 0.80), (-0.12, 0.72), (-0.16, 0.63), (-0.21, 0.55), (-0.13, 0.50), (-0.04, 0.84)):
            white |= spot(cx, cy, 0.028)
        for cx in (-0.22, -0.29, -0.36, -0.43):  # the straight row ("ichimonji") on the hindwing
            white |= in_h & spot(cx, 0.26, 0.024)
        col[white & (in_f | in_h)] = (0.93, 0.91, 0.84)
    alpha = (in_f | in_h).astype(float)
    return np.column_stack([np.clip(col, 0, 1), alpha])


@functools.cache
def _wing_image(preset: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float, float], float]:
    """A preset's outlines (fore, hind: 64 points each, units of the wing length), its texture (row 0 at the top),
    the wing plane's extent the texture covers (x0, x1, y1) and the outlines' area [l^2]."""
    from matplotlib.path import Path

    fore, hind = (_closed_spline(o, 64) for o in OUTLINES[preset])
    x0 = min(fore[:, 0].min(), hind[:, 0].min()) - 0.02
    x1 = max(fore[:, 0].max(), hind[:, 0].max()) + 0.02
    y1 = max(fore[:, 1].max(), hind[:, 1].max()) + 0.02
    n = TEXTURE_PX
    sx, sy = np.meshgrid(x0 + (np.arange(n) + 0.5) / n * (x1 - x0), ((np.arange(n) + 0.5) / n * y1)[::-1])
    rgba = _paint(preset, sx.ravel(), sy.ravel(), fore, hind).reshape(n, n, 4)
    pts = np.column_stack([sx.ravel(), sy.ravel()])
    inside = Path(fore).contains_points(pts) | Path(hind).contains_points(pts)
    area = inside.mean() * (x1 - x0) * y1
    return fore, hind, (rgba * 255).round().astype(np.uint8), (x0, x1, y1), area


def wing_set(preset: str, length_cm: float, area_cm2: float, side: int) -> WingSet:
    """The wings of a species preset, scaled to its wing length and (within limits) its area: the chord is stretched
    by (area / the outline's area) clamped to [0.8, 1.35], so every species keeps a recognisable shape."""
    fore, hind, image, (x0, x1, y1), natural = _wing_image(preset)
    k = float(np.clip(area_cm2 / (length_cm**2 * natural), 0.8, 1.35))
    scale = np.array([k * length_cm, side * length_cm])
    return WingSet(fore * scale, hind * scale, image, (x0 * k * length_cm, x1 * k * length_cm, y1 * length_cm))


def _double_sided(vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray) -> trimesh.Trimesh:
    """Both windings, with the back faces on their own vertices so normals are not averaged away."""
    n = len(vertices)
    v = np.vstack([vertices, vertices])
    f = np.vstack([faces, faces[:, ::-1] + n])
    c = np.vstack([colors, colors])
    c = np.clip(c, 0, 1) * 255 if c.shape[1] == 3 else c
    if c.shape[1] == 3:
        c = np.column_stack([c, np.full(len(c), TAG_RIGID)])
    return trimesh.Trimesh(v, f, vertex_colors=np.round(c).astype(np.uint8), process=False)


@dataclass(frozen=True)
class TexturedMesh:
    """A mesh with texture coordinates (``uv`` per vertex) into ``image`` (H, W, 4) uint8, row 0 at the top; its
    vertex colours' alpha is the shaders' tag."""

    mesh: trimesh.Trimesh
    uv: np.ndarray
    image: np.ndarray


LEVELS = ("high", "low", "far")  # levels of detail, nearest first (warpfly.render picks one per butterfly)
OUTLINE_POINTS = {"high": 28, "low": 10}  # points along each wing's outline
WING_RES = {"high": 13, "low": 5, "far": 2}  # wing_mesh's res per level (its callers: warpfly.export)
BODY_SIDES = {"high": 10, "low": 6}


def _outline(poly: np.ndarray, n: int) -> np.ndarray:
    """``n`` points of an outline (of 64), evenly spaced in index, from the one nearest the root."""
    start = int(np.argmin(np.hypot(poly[:, 0], poly[:, 1])))
    return np.roll(poly, -start, axis=0)[np.linspace(0, len(poly), n, endpoint=False).astype(int)]


def wings(sp: Species, name: str, side: int, level: str = "high"):
    """One side's forewing and hindwing (side +1 left, -1 right) in the wing's rest frame: root at the origin, span
    along +y (left) / -y (right), chord towards -x, double-sided, the hindwing a hair below the forewing.
    ``high`` and ``low``: a :class:`TexturedMesh` (the species' pattern); ``far``: a trimesh of one quad per wing
    in its mean colour."""
    ws = wing_set(preset_for(name, sp), sp.wing_length_cm, sp.wing_area_cm2, side)
    lift = 0.004 * sp.wing_length_cm
    if level == "far":  # one fan from the root over both wings' outer points, in the pattern's mean colour
        def angle(poly):
            return np.arctan2(np.abs(poly[:, 1]), -poly[:, 0])  # 0: straight back, pi/2: out along the span

        def farthest(poly):
            return poly[np.argmax(np.hypot(poly[:, 0], poly[:, 1]))]

        rim = [ws.fore[np.argmax(angle(ws.fore))], farthest(ws.fore), farthest(ws.hind), ws.hind[np.argmin(angle(ws.hind))]]
        v = np.vstack([[0.0, 0.0, 0.0], np.column_stack([np.array(rim), np.zeros(4)])])
        f = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4]])
        mean = ws.image[:, :, :3][ws.image[:, :, 3] > 127].mean(axis=0) / 255.0
        return _double_sided(v, _ccw_up(v, f), np.tile(mean, (5, 1)))
    n = OUTLINE_POINTS[level]
    verts, faces = [], []
    for poly, z in ((ws.fore, 0.0), (ws.hind, -lift)):
        pts = _outline(poly, n)
        tri = ear_clip(pts) + len(verts)
        verts += [[p[0], p[1], z] for p in pts]
        faces += tri.tolist()
    v = np.array(verts)
    f = _ccw_up(v, np.array(faces))
    colours = np.tile([255, 255, 255, TAG_BUTTERFLY], (len(v), 1))
    mesh = _double_sided(v, f, colours)
    return TexturedMesh(mesh, np.tile(ws.uv(v[:, :2]), (2, 1)), ws.image)


def _ccw_up(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Faces wound counter-clockwise seen from +z (their front faces up)."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    up = np.cross(b - a, c - a)[:, 2] >= 0
    return np.where(up[:, None], f, f[:, ::-1])


def wing_mesh(sp: Species, name: str, side: int, res: int = 13) -> trimesh.Trimesh:
    """One side's wings as one vertex-coloured trimesh (the pattern sampled at the vertices), for those who take
    meshes without textures; ``res``: 9 or more the high level, 3 or more the low level, else the far level."""
    level = "high" if res >= 9 else "low" if res > 2 else "far"
    w = wings(sp, name, side, level)
    if level == "far":
        return w
    img = w.image
    h, wd = img.shape[:2]
    px = np.clip((w.uv[:, 0] * wd).astype(int), 0, wd - 1)
    py = np.clip(((1.0 - w.uv[:, 1]) * h).astype(int), 0, h - 1)
    m = w.mesh.copy()
    m.visual.vertex_colors = np.column_stack([img[py, px, :3], np.full(len(px), TAG_RIGID)]).astype(np.uint8)
    return m


def _lathe(profile, sides: int) -> trimesh.Trimesh:
    """A closed surface of revolution about the x axis through (x, radius) points from the tail to the head."""
    prof = np.asarray(profile, float)
    a = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    rings = [np.column_stack([np.full(sides, x), r * np.cos(a), r * np.sin(a)]) for x, r in prof]
    v = np.vstack(rings + [[prof[0, 0] - 1e-4, 0, 0], [prof[-1, 0] + 1e-4, 0, 0]])
    n, k = len(prof), sides
    f = []
    for i in range(n - 1):
        for j in range(k):
            a0, a1 = i * k + j, i * k + (j + 1) % k
            b0, b1 = a0 + k, a1 + k
            f += [[a0, b0, b1], [a0, b1, a1]]
    tail, head = n * k, n * k + 1
    f += [[tail, (j + 1) % k, j] for j in range(k)]
    f += [[head, (n - 1) * k + j, (n - 1) * k + (j + 1) % k] for j in range(k)]
    m = trimesh.Trimesh(v, np.array(f), process=False)
    m.fix_normals()
    return m


def body_mesh(sp: Species, name: str, detail: str = "high") -> trimesh.Trimesh:
    """Abdomen, thorax and head along the body x axis (origin at the centre of mass), darker above than below,
    with two clubbed antennae (high detail); the far level is a stretched octahedron (8 triangles)."""
    preset = preset_for(name, sp)
    length, radius, top, belly = BODIES[preset]
    l = sp.wing_length_cm
    if detail == "far":
        v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
        r = max(radius, 0.09) * l  # (not thinner than a pixel's samples a few metres away)
        v *= [0.5 * length * l, r, r]
        v[:, 0] -= 0.25 * length * l
        f = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
        return _colored(trimesh.Trimesh(v, f, process=False), top)
    L, R = length * l, radius * l
    head_x = 0.2 * l
    profile = [(head_x - L, 0.25 * R), (head_x - 0.92 * L, 0.7 * R), (head_x - 0.7 * L, 0.95 * R),
               (head_x - 0.45 * L, 0.9 * R), (head_x - 0.32 * L, 0.75 * R), (head_x - 0.24 * L, 1.25 * R),
               (head_x - 0.12 * L, 1.3 * R), (head_x - 0.04 * L, 0.9 * R), (head_x, 1.05 * R),
               (head_x + 0.08 * L, 0.9 * R), (head_x + 0.12 * L, 0.2 * R)]
    parts = [_lathe(profile, BODY_SIDES[detail])]
    if detail == "high":
        for s in (1, -1):
            ant = trimesh.creation.cylinder(radius=0.012 * l, height=0.45 * l, sections=4)
            ant.apply_translation([0, 0, 0.225 * l])
            club = trimesh.creation.icosphere(subdivisions=0, radius=0.03 * l)
            club.apply_translation([0, 0, 0.45 * l])
            a = trimesh.util.concatenate([ant, club])
            a.apply_transform(trimesh.transformations.rotation_matrix(math.radians(25), [-s, 0, 0]) @
                              trimesh.transformations.rotation_matrix(math.radians(55), [0, 1, 0]))
            a.apply_translation([head_x + 0.05 * L, s * 0.3 * R, 0.5 * R])
            parts.append(a)
    m = trimesh.util.concatenate(parts)
    shade = np.clip(0.5 + 0.5 * m.vertices[:, 2] / max(R, 1e-6), 0, 1)[:, None]
    rgb = np.array(belly) * (1 - shade) + np.array(top) * shade
    m.visual.vertex_colors = np.column_stack([np.round(rgb * 255), np.full(len(rgb), TAG_BUTTERFLY)]).astype(np.uint8)
    return m


def butterfly_parts(sp: Species, name: str, level: str = "high") -> list[tuple[str, object]]:
    """A species' parts at one level of detail, each posed by the matrix of its name (kernels/poses.py
    ``butterfly_matrices``: "body", "left" and "right" wing, the wing's root frame): [(part, mesh)], the wings a
    :class:`TexturedMesh` at the high and low levels, else trimeshes."""
    return [("body", body_mesh(sp, name, level)), ("left", wings(sp, name, +1, level)),
            ("right", wings(sp, name, -1, level))]


# ------------------------------------------------------------------ flowers
FLOWER_KINDS = ("daisy", "tulip", "cosmos", "sunflower")
DEFAULT_COLORS = {
    "daisy": (0.97, 0.97, 0.95),
    "tulip": (0.90, 0.15, 0.20),
    "cosmos": (0.95, 0.45, 0.75),
    "sunflower": (1.00, 0.80, 0.10),
}
CENTRE = {"daisy": (1.0, 0.82, 0.1), "tulip": (0.35, 0.25, 0.05), "cosmos": (1.0, 0.85, 0.2), "sunflower": (0.35, 0.2, 0.08)}
STEM = (0.20, 0.50, 0.15)


@dataclass(frozen=True)
class FlowerGeometry:
    """Head radius [cm] per kind, for landing (the head sits at the stem's top, z = height)."""

    head_radius: float
    petals: int


FLOWER_GEOMETRY = {
    "daisy": FlowerGeometry(3.0, 14),
    "tulip": FlowerGeometry(2.5, 6),
    "cosmos": FlowerGeometry(4.0, 8),
    "sunflower": FlowerGeometry(7.0, 20),
}


PLANT = sway_tag(1.0)  # flowers and grass sway fully


def _colored(m: trimesh.Trimesh, rgb, tag: int = TAG_RIGID) -> trimesh.Trimesh:
    m.visual.vertex_colors = np.array([*(np.clip(np.asarray(rgb, float), 0, 1) * 255).round(), tag]).astype(np.uint8)
    return m


def flower_mesh(kind: str, color) -> trimesh.Trimesh:
    """A flower head (petals and centre) in cm, centred on the origin; instances place it on the stem's top.

    Stems (:func:`stem_mesh`) have unit height and are scaled along z per instance, so heads stay unsquashed.
    """
    g = FLOWER_GEOMETRY[kind]
    parts = []
    centre = trimesh.creation.icosphere(subdivisions=1, radius=0.35 * g.head_radius)
    centre.apply_scale([1, 1, 0.6])
    parts.append(_colored(centre, CENTRE[kind], PLANT))
    if kind == "tulip":
        for k in range(g.petals):
            a = 2 * math.pi * k / g.petals
            p = trimesh.creation.icosphere(subdivisions=0, radius=g.head_radius * 0.55)
            p.apply_scale([0.6, 0.35, 1.3])
            p.apply_transform(trimesh.transformations.rotation_matrix(a, [0, 0, 1]))
            p.apply_translation([0.45 * g.head_radius * math.cos(a), 0.45 * g.head_radius * math.sin(a), 0.5 * g.head_radius])
            parts.append(_colored(p, color, PLANT))
    else:
        for k in range(g.petals):
            a = 2 * math.pi * k / g.petals
            p = trimesh.creation.icosphere(subdivisions=0, radius=1.0)
            p.apply_scale([0.5 * g.head_radius, 0.16 * g.head_radius * (14 / g.petals) ** 0.5, 0.05 * g.head_radius])
            p.apply_translation([0.55 * g.head_radius, 0, 0])
            p.apply_transform(trimesh.transformations.rotation_matrix(a, [0, 0, 1]))
            parts.append(_colored(p, color, PLANT))
    return trimesh.util.concatenate(parts)


def flower_far_mesh(kind: str, color) -> trimesh.Trimesh:
    """A flower head seen from afar: a flat hexagon in the petal colour around the centre's colour, both sides
    (12 triangles; the far level of :func:`flower_mesh`)."""
    g = FLOWER_GEOMETRY[kind]
    a = np.linspace(0, 2 * np.pi, 7)[:-1]
    r = g.head_radius * (0.6 if kind == "tulip" else 1.0)
    z = 0.5 * g.head_radius if kind == "tulip" else 0.0
    v = np.vstack([[0, 0, z], np.column_stack([r * np.cos(a), r * np.sin(a), np.full(6, z)])])
    f = np.array([[0, 1 + k, 1 + (k + 1) % 6] for k in range(6)])
    c = np.vstack([CENTRE[kind], np.tile(color, (6, 1))])
    return _double_sided(v, f, c)


def stem_mesh(sections: int = 6) -> trimesh.Trimesh:
    """A stem of unit height (scaled along z per instance)."""
    stem = trimesh.creation.cylinder(radius=0.35, height=1.0, sections=sections)
    stem.apply_translation([0, 0, 0.5])
    return _colored(stem, STEM, PLANT if sections > 3 else TAG_RIGID)


def leaf_mesh() -> trimesh.Trimesh:
    """A leaf (placed per instance near the stem's foot)."""
    leaf = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    leaf.apply_scale([5.0, 1.6, 0.3])
    leaf.apply_translation([5.0, 0, 0])
    leaf.apply_transform(trimesh.transformations.rotation_matrix(math.radians(-25), [0, 1, 0]))
    return _colored(leaf, (0.25, 0.58, 0.18), PLANT)


# ------------------------------------------------------------------ the meadow's scenery
def _periodic_noise(n: int, rng: np.random.Generator, lo: float, hi: float) -> np.ndarray:
    """(n, n) tileable noise in [0, 1] of spatial frequencies lo..hi (cycles per tile), by filtering white noise in
    Fourier space (periodic by construction), equalised to a uniform histogram."""
    k = np.fft.fftfreq(n) * n
    kk = np.hypot(*np.meshgrid(k, k, indexing="ij"))
    band = np.exp(-0.5 * ((np.log(np.maximum(kk, 1e-3)) - np.log(np.sqrt(lo * hi))) / (0.5 * np.log(hi / lo) + 0.3)) ** 2)
    band[0, 0] = 0.0
    f = np.real(np.fft.ifft2(np.fft.fft2(rng.standard_normal((n, n))) * band))
    return (np.argsort(np.argsort(f.ravel())).reshape(n, n) + 0.5) / f.size


def ground_mesh(size_x: float, size_y: float, color, seed: int = 0) -> trimesh.Trimesh:
    """A ground plane z = 0 of ``size_x`` x ``size_y`` [cm] with a little colour variation (for exporters: the
    renderer draws the ground to the horizon with :func:`grass_texture`)."""
    n = 40
    xs = np.linspace(-size_x / 2, size_x / 2, n)
    ys = np.linspace(-size_y / 2, size_y / 2, n)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    verts = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    rng = np.random.default_rng(seed)
    col = np.clip(np.array(color)[None, :] * rng.uniform(0.85, 1.12, (X.size, 1)), 0, 1)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a, b = (i * n + j).ravel(), ((i + 1) * n + j).ravel()
    c, d = b + 1, a + 1
    faces = np.column_stack([a, b, c, a, c, d]).reshape(-1, 3)
    return trimesh.Trimesh(verts, faces, vertex_colors=(col * 255).astype(np.uint8), process=False)


def grass_texture(seed: int, n: int = 256) -> np.ndarray:
    """The ground's texture (n, n, 4) uint8, tileable: three noise fields the ground shader mixes at two scales:
    R fine blades and their shadows, G clumps, B patches (lush or dry); A unused (255)."""
    rng = np.random.default_rng(seed + 17)
    blades = _periodic_noise(n, rng, 40.0, 110.0)
    clumps = _periodic_noise(n, rng, 8.0, 24.0)
    patches = _periodic_noise(n, rng, 1.5, 4.0)
    img = np.stack([blades, clumps, patches, np.ones((n, n))], axis=-1)
    return (img * 255).round().astype(np.uint8)


def tuft_mesh(seed: int = 0) -> trimesh.Trimesh:
    """A tuft of grass: six curved blades 7-15 cm high from one foot, both sides, swaying (darker at the foot)."""
    rng = np.random.default_rng(seed)
    verts, faces, cols = [], [], []
    for _ in range(6):
        a = rng.uniform(0, 2 * np.pi)
        h = rng.uniform(7.0, 15.0)
        lean = rng.uniform(0.15, 0.5)
        w = rng.uniform(0.4, 0.7)
        d = np.array([math.cos(a), math.sin(a), 0.0])
        side = np.array([-d[1], d[0], 0.0])
        foot = d * rng.uniform(0.0, 1.2)
        base = len(verts)
        for k, t in enumerate((0.0, 0.55)):
            c = foot + d * lean * h * t * t + np.array([0, 0, h * t])
            half = 0.5 * w * (1.0 - t)
            verts += [c - side * half, c + side * half]
            g = 0.55 + 0.45 * t
            cols += [[0.22 * g, 0.42 * g, 0.12 * g]] * 2
        verts.append(foot + d * lean * h + np.array([0, 0, h]))  # the tip
        cols.append([0.24, 0.45, 0.13])
        faces += [[base, base + 2, base + 3], [base, base + 3, base + 1], [base + 2, base + 4, base + 3]]
    m = _double_sided(np.array(verts), np.array(faces), np.array(cols))
    m.visual.vertex_colors[:, 3] = PLANT
    return m


def _noise3(p: np.ndarray, seed: int) -> np.ndarray:
    """Smooth lattice noise in [-1, 1] at points (n, 3) (trilinear between hashed lattice values)."""
    rng = np.random.default_rng(seed)
    table = rng.uniform(-1, 1, 4096)
    perm = rng.permutation(4096)
    i = np.floor(p).astype(np.int64)
    f = p - i
    f = f * f * (3 - 2 * f)
    out = 0.0
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                h = perm[(perm[(perm[(i[:, 0] + dx) % 4096] + i[:, 1] + dy) % 4096] + i[:, 2] + dz) % 4096]
                w = (f[:, 0] if dx else 1 - f[:, 0]) * (f[:, 1] if dy else 1 - f[:, 1]) * (f[:, 2] if dz else 1 - f[:, 2])
                out = out + w * table[h]
    return out


def rock_mesh(radius: float, seed: int = 0) -> trimesh.Trimesh:
    """A boulder around a collision sphere of ``radius`` centred at the origin: a lumpy, faceted ball within about
    -10 / +6 % of the sphere, grey-brown with speckles and moss on its top."""
    m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    d = m.vertices
    bump = 0.07 * _noise3(d * 1.6 + 3.1, seed) + 0.035 * _noise3(d * 4.3, seed + 1)
    m.vertices = d * (radius * (0.97 + bump))[:, None]
    m = trimesh.Trimesh(m.vertices, m.faces, process=False)
    n = m.vertex_normals
    speck = 0.5 + 0.5 * _noise3(d * 9.0, seed + 2)
    base = np.array([0.50, 0.47, 0.42]) * (0.75 + 0.4 * speck[:, None])
    moss = np.clip((n[:, 2] - 0.55) * 3.0, 0, 1) * np.clip(0.5 + _noise3(d * 3.0, seed + 3), 0, 1)
    rgb = base * (1 - moss[:, None]) + np.array([0.28, 0.40, 0.15]) * moss[:, None]
    m.visual.vertex_colors = np.column_stack([np.clip(rgb, 0, 1) * 255, np.full(len(rgb), TAG_RIGID)]).round().astype(np.uint8)
    return m


def tree_mesh(radius: float, height: float, seed: int = 0, canopy: bool = True) -> trimesh.Trimesh:
    """A tree over a trunk obstacle (a cylinder of ``radius`` and ``height`` from the origin up): the bark-coloured
    trunk, flared at the foot and tapering, three branches, and a canopy of lumpy foliage clusters around its top
    (rigid trunk; the foliage sways a little)."""
    rng = np.random.default_rng(seed)
    rings = 12
    z = np.linspace(0.0, height, rings)
    r = radius * (1.0 + 0.45 * np.exp(-z / (0.6 * radius)) - 0.3 * z / height)
    trunk = _lathe(np.column_stack([z, r]), 18)
    trunk.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [0, 1, 0]))  # x axis -> z axis
    v = trunk.vertices
    bark = 0.5 + 0.5 * _noise3(np.column_stack([v[:, 0] * 0.4, v[:, 1] * 0.4, v[:, 2] * 0.03]), seed)
    rgb = np.array([0.33, 0.24, 0.16]) * (0.7 + 0.5 * bark[:, None])
    parts = [(trunk, rgb, TAG_RIGID)]
    if canopy:
        crown = max(3.5 * radius, 50.0)
        top = np.array([0.0, 0.0, height])
        for k in range(3):  # branches into the crown
            a = 2 * math.pi * k / 3 + rng.uniform(-0.4, 0.4)
            br = trimesh.creation.cylinder(radius=0.28 * radius, height=0.9 * crown, sections=8)
            br.apply_translation([0, 0, 0.45 * crown])
            br.apply_transform(trimesh.transformations.rotation_matrix(math.radians(50), [-math.sin(a), math.cos(a), 0]))
            br.apply_translation(top - [0, 0, 0.25 * height])
            parts.append((br, np.tile([0.30, 0.22, 0.15], (len(br.vertices), 1)), TAG_RIGID))
        centres = [top + [0, 0, 0.45 * crown]]
        for k in range(7):
            a = 2 * math.pi * k / 7 + rng.uniform(-0.3, 0.3)
            centres.append(top + [0.65 * crown * math.cos(a), 0.65 * crown * math.sin(a), rng.uniform(-0.1, 0.5) * crown])
        for j, c in enumerate(centres):
            blob = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
            d = blob.vertices
            s = crown * rng.uniform(0.5, 0.68) * (1.0 + 0.22 * _noise3(d * 2.2 + j, seed + 10 + j))
            blob = trimesh.Trimesh(d * s[:, None] + c, blob.faces, process=False)
            leaf = 0.5 + 0.5 * _noise3(blob.vertices * 0.09, seed + 30 + j)
            under = np.clip(0.6 + 0.4 * d[:, 2], 0.35, 1.0)[:, None]  # darker underneath and inside
            rgb = np.array([0.20, 0.38, 0.12]) * (0.65 + 0.6 * leaf[:, None]) * under
            parts.append((blob, rgb, sway_tag(0.12)))
    meshes = []
    for m, rgb, tag in parts:
        m = trimesh.Trimesh(m.vertices, m.faces, process=False)
        m.visual.vertex_colors = np.column_stack([np.clip(rgb, 0, 1) * 255, np.full(len(rgb), tag)]).round().astype(np.uint8)
        meshes.append(m)
    return trimesh.util.concatenate(meshes)
