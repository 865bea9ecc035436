"""Meshes generated in code (trimesh): butterflies per species, flowers of several kinds, the ground.

Butterfly parts are built in their own frames so that the kernels' angles apply directly (kernels/flight.py):
body frame x forward, y left, z up, origin at the centre of mass; each wing in its rest frame with the root at
the origin, the leading edge along the span axis (+y left wing, -y right wing) and the chord towards -x, so
that flapping is a rotation about x and feathering a rotation about the span (leading-edge) axis. Wings are
double-sided (every face twice, opposite windings). Colours are per-vertex; the wing patterns are functions of
the position on the wing (veins, bands, margins) evaluated on a fine grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from .species import Species

# Wing outline and pattern per species, by preset name; user species fall back to their flight type.
PALETTES = {
    "ageha": {"base": (0.98, 0.86, 0.25), "vein": (0.08, 0.07, 0.05), "margin": (0.08, 0.07, 0.05),
              "band": None, "spots": (0.25, 0.45, 0.85), "body": (0.12, 0.10, 0.06)},
    "monshiro": {"base": (0.97, 0.97, 0.93), "vein": (0.80, 0.80, 0.74), "margin": (0.25, 0.25, 0.25),
                 "band": None, "spots": (0.15, 0.15, 0.15), "body": (0.30, 0.30, 0.28)},
    "ruri_tateha": {"base": (0.12, 0.10, 0.13), "vein": (0.08, 0.07, 0.09), "margin": (0.20, 0.16, 0.14),
                    "band": (0.25, 0.55, 0.95), "spots": None, "body": (0.10, 0.08, 0.08)},
    "ichimonji_seseri": {"base": (0.52, 0.36, 0.18), "vein": (0.40, 0.27, 0.13), "margin": (0.35, 0.24, 0.12),
                         "band": None, "spots": (0.93, 0.90, 0.80), "body": (0.45, 0.32, 0.17)},
}
FALLBACK = {"fluttering": "ageha", "gliding": "ruri_tateha", "darting": "ichimonji_seseri"}


def palette_for(name: str, sp: Species) -> dict:
    return PALETTES.get(name) or PALETTES[FALLBACK[sp.flight_type]]


def _double_sided(vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray) -> trimesh.Trimesh:
    """Both windings, with the back faces on their own vertices so normals are not averaged away."""
    n = len(vertices)
    v = np.vstack([vertices, vertices])
    f = np.vstack([faces, faces[:, ::-1] + n])
    c = np.vstack([colors, colors])
    return trimesh.Trimesh(v, f, vertex_colors=(np.clip(c, 0, 1) * 255).astype(np.uint8), process=False)


def _wing_pattern(pal: dict, u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """RGB per point (u along the span, w along the chord, both in [0, 1]): base, radial veins, dark margin,
    optional band and spots."""
    col = np.tile(np.array(pal["base"], float), (u.size, 1))
    vein = (np.abs(np.sin(np.arctan2(w, u + 0.05) * 9.0)) < 0.12) & (u > 0.15)
    col[vein] = pal["vein"]
    margin = (u > 0.9) | (w > 0.9)
    col[margin] = pal["margin"]
    if pal["band"] is not None:
        band = (np.abs(u - 0.62) < 0.09) & (w < 0.92)
        col[band] = pal["band"]
    if pal["spots"] is not None:
        spot = ((u - 0.8) ** 2 + (w - 0.75) ** 2 < 0.006) | ((u - 0.45) ** 2 + (w - 0.9) ** 2 < 0.004)
        col[spot] = pal["spots"]
    return col


def wing_mesh(sp: Species, name: str, side: int, res: int = 13) -> trimesh.Trimesh:
    """One wing (forewing + hindwing as one surface) in its rest frame; side +1 left, -1 right.

    The outline spans the species' wing length l along the span axis; its chord (area / length on average)
    is shaped so that the wing's area is the species' one-wing area S (Table 2).
    """
    pal = palette_for(name, sp)
    l = sp.wing_length_cm
    mean_chord = sp.wing_area_cm2 / l
    s = np.linspace(0.0, 1.0, res)  # along the span, root to tip
    c = np.linspace(0.0, 1.0, res)  # along the chord, leading edge to trailing edge
    S, C = np.meshgrid(s, c, indexing="ij")
    # chord profile: broad near the root (hindwing), rounded tip; normalised to the mean chord
    prof = (0.55 + 0.9 * np.sin(np.pi * np.clip(S * 0.95 + 0.05, 0, 1)) ** 0.7) * (1.0 - 0.35 * S**3)
    prof *= mean_chord / np.mean(prof[:, 0])
    X = -C * prof  # chord towards -x from the leading edge
    X += 0.25 * l * S**2 * (1 - C) * 0.3  # swept-forward tip
    Y = side * S * l
    verts = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    if res > 2:
        col = _wing_pattern(pal, S.ravel(), C.ravel())
    else:  # one quad (far level): the pattern's mean colour
        fine = np.linspace(0.0, 1.0, 25)
        FS, FC = np.meshgrid(fine, fine, indexing="ij")
        col = np.tile(_wing_pattern(pal, FS.ravel(), FC.ravel()).mean(axis=0), (X.size, 1))
    faces = []
    for i in range(res - 1):
        for j in range(res - 1):
            a, b, cc, d = i * res + j, (i + 1) * res + j, (i + 1) * res + j + 1, i * res + j + 1
            faces += [[a, b, cc], [a, cc, d]] if side > 0 else [[a, cc, b], [a, d, cc]]
    return _double_sided(verts, np.array(faces), col)


LEVELS = ("high", "low", "far")  # levels of detail, nearest first (warpfly.render picks one per butterfly)
WING_RES = {"high": 13, "low": 5, "far": 2}  # grid points along span and chord of a wing (far: one quad)
BODY_COUNT = {"high": [8, 6], "low": [4, 3]}


def body_mesh(sp: Species, name: str, detail: str = "high") -> trimesh.Trimesh:
    """Thorax and abdomen as a stretched capsule along the body x axis, with two antennae (high detail)."""
    pal = palette_for(name, sp)
    l = sp.wing_length_cm
    if detail == "far":  # a stretched octahedron (8 triangles)
        v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
        v *= [0.55 * l, 0.09 * l, 0.09 * l]
        v[:, 0] -= 0.2 * l
        f = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
        return _colored(trimesh.Trimesh(v, f, process=False), pal["body"])
    body = trimesh.creation.capsule(height=0.9 * l, radius=0.09 * l, count=BODY_COUNT[detail])
    body.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
    body.apply_translation([-0.2 * l, 0, 0])
    parts = [body]
    for side in ((1, -1) if detail == "high" else ()):
        ant = trimesh.creation.cylinder(radius=0.012 * l, height=0.45 * l, sections=5)
        ant.apply_transform(trimesh.transformations.rotation_matrix(math.radians(60), [-side, 0, 0]) @
                            trimesh.transformations.rotation_matrix(math.radians(-30), [0, 1, 0]))
        ant.apply_translation([0.4 * l, side * 0.1 * l, 0.12 * l])
        parts.append(ant)
    m = trimesh.util.concatenate(parts)
    m.visual.vertex_colors = (np.array(pal["body"] + (1.0,)) * 255).astype(np.uint8)
    return m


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


def _colored(m: trimesh.Trimesh, rgb) -> trimesh.Trimesh:
    m.visual.vertex_colors = (np.array(tuple(rgb) + (1.0,)) * 255).astype(np.uint8)
    return m


def flower_mesh(kind: str, color) -> trimesh.Trimesh:
    """A flower head (petals and centre) in cm, centred on the origin; instances place it on the stem's top.

    Stems (:func:`stem_mesh`) have unit height and are scaled along z per instance, so heads stay unsquashed.
    """
    g = FLOWER_GEOMETRY[kind]
    parts = []
    centre = trimesh.creation.icosphere(subdivisions=1, radius=0.35 * g.head_radius)
    centre.apply_scale([1, 1, 0.6])
    parts.append(_colored(centre, CENTRE[kind]))
    if kind == "tulip":
        for k in range(g.petals):
            a = 2 * math.pi * k / g.petals
            p = trimesh.creation.icosphere(subdivisions=0, radius=g.head_radius * 0.55)
            p.apply_scale([0.6, 0.35, 1.3])
            p.apply_transform(trimesh.transformations.rotation_matrix(a, [0, 0, 1]))
            p.apply_translation([0.45 * g.head_radius * math.cos(a), 0.45 * g.head_radius * math.sin(a), 0.5 * g.head_radius])
            parts.append(_colored(p, color))
    else:
        for k in range(g.petals):
            a = 2 * math.pi * k / g.petals
            p = trimesh.creation.icosphere(subdivisions=0, radius=1.0)
            p.apply_scale([0.5 * g.head_radius, 0.16 * g.head_radius * (14 / g.petals) ** 0.5, 0.05 * g.head_radius])
            p.apply_translation([0.55 * g.head_radius, 0, 0])
            p.apply_transform(trimesh.transformations.rotation_matrix(a, [0, 0, 1]))
            parts.append(_colored(p, color))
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
    return _colored(stem, STEM)


def leaf_mesh() -> trimesh.Trimesh:
    """A leaf (placed per instance near the stem's foot)."""
    leaf = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    leaf.apply_scale([5.0, 1.6, 0.3])
    leaf.apply_translation([5.0, 0, 0])
    leaf.apply_transform(trimesh.transformations.rotation_matrix(math.radians(-25), [0, 1, 0]))
    return _colored(leaf, (0.25, 0.58, 0.18))


def ground_mesh(size_x: float, size_y: float, color, seed: int = 0) -> trimesh.Trimesh:
    """The ground plane z = 0 over the world, with a little colour variation (grass)."""
    n = 40
    xs = np.linspace(-size_x / 2, size_x / 2, n)
    ys = np.linspace(-size_y / 2, size_y / 2, n)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    verts = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    rng = np.random.default_rng(seed)
    col = np.clip(np.array(color)[None, :] * rng.uniform(0.85, 1.12, (X.size, 1)), 0, 1)
    faces = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1
            faces += [[a, b, c], [a, c, d]]
    return trimesh.Trimesh(verts, np.array(faces), vertex_colors=(col * 255).astype(np.uint8), process=False)
