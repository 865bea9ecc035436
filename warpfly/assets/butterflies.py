"""Butterfly meshes per species: wings (a side's forewing and hindwing, outlined and painted into a texture)
and the body, at the levels of detail the renderer picks from (see the package's docstring for the frames)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import trimesh

from ..species import Species
from .common import TAG_BUTTERFLY, TAG_RIGID, colored, double_sided, lathe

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
    in its mean colour (the pattern's linear light averaged over the wings, as pixels that each cover much of the
    wing average it)."""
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
        mean = mean_color(ws.image)
        return double_sided(v, _ccw_up(v, f), np.tile(mean, (5, 1)))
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
    mesh = double_sided(v, f, colours)
    return TexturedMesh(mesh, np.tile(ws.uv(v[:, :2]), (2, 1)), ws.image)


def mean_color(image: np.ndarray) -> np.ndarray:
    """The mean colour in [0, 1] of a wing texture (H, W, 4) uint8 over its wings (alpha > 127): the mean of the
    texels' linear values (``c ** 2.2``, as the shaders light them), encoded back."""
    rgb = image[:, :, :3][image[:, :, 3] > 127] / 255.0
    return (rgb**2.2).mean(axis=0) ** (1 / 2.2)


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
        return colored(trimesh.Trimesh(v, f, process=False), top)
    L, R = length * l, radius * l
    head_x = 0.2 * l
    profile = [(head_x - L, 0.25 * R), (head_x - 0.92 * L, 0.7 * R), (head_x - 0.7 * L, 0.95 * R),
               (head_x - 0.45 * L, 0.9 * R), (head_x - 0.32 * L, 0.75 * R), (head_x - 0.24 * L, 1.25 * R),
               (head_x - 0.12 * L, 1.3 * R), (head_x - 0.04 * L, 0.9 * R), (head_x, 1.05 * R),
               (head_x + 0.08 * L, 0.9 * R), (head_x + 0.12 * L, 0.2 * R)]
    parts = [lathe(profile, BODY_SIDES[detail])]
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
