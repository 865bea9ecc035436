"""Flower meshes of several kinds (head, centre, stem, leaves; a far level), and the kinds' default colours and
geometry (the scene's flowers take them)."""

from __future__ import annotations

import functools
import math

import numpy as np
import trimesh

from .common import PLANT, TAG_RIGID, colored, double_sided, shaded
from .flower_kinds import DEFAULT_COLORS, FLOWER_GEOMETRY, FLOWER_KINDS, FlowerGeometry  # noqa: F401 (re-exported)

CENTRE = {"daisy": (1.0, 0.82, 0.1), "tulip": (0.35, 0.25, 0.05), "cosmos": (1.0, 0.85, 0.2), "sunflower": (0.35, 0.2, 0.08)}
STEM = (0.20, 0.50, 0.15)
PETAL_RIM = 12  # points on the outline of a petal and of a head's centre (0: 12-point icospheres, as before issue 30)
SMOOTH_PETALS = True  # heads shaded with their vertex normals (False: faceted, as before issue 30)
FOOT_LIGHT = 0.45  # a stem's foot gets this share of the light (contact shading; 1: none, as before issue 30) ...
FOOT_T = 0.06  # ... rising to all of it at this share of the stem's height


def ellipsoid(axes, thin: int = 2, rim: int | None = None) -> trimesh.Trimesh:
    """An ellipsoid of semi-axes ``axes`` (x, y, z) [cm] about the origin, its outline across its ``thin`` axis (2:
    z, 1: y) of ``rim`` points (default PETAL_RIM, a multiple of 3), with a ring of rim / 3 on either side and a pole
    (10 rim / 3 triangles), its vertex normals the surface's own (the gradient of |p / axes|^2). ``rim`` = 0: a
    12-point icosphere scaled to ``axes`` (its vertex normals the mean of its faces')."""
    axes = np.asarray(axes, float)
    rim = PETAL_RIM if rim is None else rim
    if rim == 0:
        m = trimesh.creation.icosphere(subdivisions=0, radius=1.0)
        return trimesh.Trimesh(m.vertices * axes, m.faces, process=False)
    ring = max(rim // 3, 3)
    lat = math.radians(53.0)  # the rings at 0.6 of the outline's size, where a thin ellipsoid's surface turns
    t = 2 * np.pi * np.arange(rim) / rim
    a = 2 * np.pi * np.arange(ring) / ring
    inner = np.column_stack([math.cos(lat) * np.cos(a), math.cos(lat) * np.sin(a), np.full(ring, math.sin(lat))])
    u = np.vstack([[0.0, 0.0, 1.0], inner, np.column_stack([np.cos(t), np.sin(t), np.zeros(rim)]),
                   inner * [1, 1, -1], [0.0, 0.0, -1.0]])
    rim_at = 1 + ring + np.arange(rim)
    top = _cap(0, 1 + np.arange(ring), rim_at)
    bottom = _cap(len(u) - 1, 1 + ring + rim + np.arange(ring), rim_at)[:, ::-1]
    turn = np.eye(3) if thin == 2 else np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # local z -> +y, y -> -z
    local = axes @ np.abs(turn.T) if thin != 2 else axes
    normals = u / local
    return trimesh.Trimesh((u * local) @ turn, np.vstack([top, bottom]),
                           vertex_normals=(normals / np.linalg.norm(normals, axis=1, keepdims=True)) @ turn, process=False)


def _cap(pole: int, ring: np.ndarray, rim: np.ndarray) -> np.ndarray:
    """One side's faces (wound for +z): a fan from ``pole`` to ``ring``, and the band from ``ring`` (at every
    rim / ring-th rim angle) to ``rim``."""
    n, step = len(ring), len(rim) // len(ring)
    f = []
    for k in range(n):
        r0, r1, at = ring[k], ring[(k + 1) % n], rim[(step * k + np.arange(step + 1)) % len(rim)]
        f += [[pole, r0, r1]] + [[r0, at[j], at[j + 1]] for j in range(step - 1)]
        f += [[r0, at[step - 1], r1], [r1, at[step - 1], at[step]]]
    return np.array(f)


def flower_mesh(kind: str, color) -> trimesh.Trimesh:
    """A flower head (petals and centre) in cm, centred on the origin; instances place it on the stem's top.

    Stems (:func:`stem_mesh`) have unit height and are scaled along z per instance, so heads stay unsquashed.
    Petals and the centre are ellipsoids (:func:`ellipsoid`: outlines of PETAL_RIM points, vertex normals the
    surface's own), shaded smooth (``metadata["smooth"]``, SMOOTH_PETALS: the renderer takes the vertex normals, not
    the faces' own).
    """
    g = FLOWER_GEOMETRY[kind]
    parts = []
    if PETAL_RIM:
        centre = ellipsoid(np.array([0.35, 0.35, 0.21]) * g.head_radius)
    else:
        centre = trimesh.creation.icosphere(subdivisions=1, radius=0.35 * g.head_radius)
        centre.apply_scale([1, 1, 0.6])
    parts.append(colored(centre, CENTRE[kind], PLANT))
    if kind == "tulip":
        for k in range(g.petals):
            a = 2 * math.pi * k / g.petals
            p = ellipsoid(np.array([0.6, 0.35, 1.3]) * 0.55 * g.head_radius, thin=1)
            p.apply_transform(trimesh.transformations.rotation_matrix(a, [0, 0, 1]))
            p.apply_translation([0.45 * g.head_radius * math.cos(a), 0.45 * g.head_radius * math.sin(a), 0.5 * g.head_radius])
            parts.append(colored(p, color, PLANT))
    else:
        for k in range(g.petals):
            a = 2 * math.pi * k / g.petals
            p = ellipsoid([0.5 * g.head_radius, 0.16 * g.head_radius * (14 / g.petals) ** 0.5, 0.05 * g.head_radius])
            p.apply_translation([0.55 * g.head_radius, 0, 0])
            p.apply_transform(trimesh.transformations.rotation_matrix(a, [0, 0, 1]))
            parts.append(colored(p, color, PLANT))
    head = trimesh.util.concatenate(parts)
    head.metadata["smooth"] = SMOOTH_PETALS
    return head


@functools.cache
def head_top(kind: str) -> float:
    """The height of a head's highest point above its origin [cm] (a tulip's petal tips, a daisy's centre): where
    a perched butterfly stands."""
    return float(flower_mesh(kind, DEFAULT_COLORS[kind]).vertices[:, 2].max())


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
    return double_sided(v, f, c)


def stem_mesh(sections: int = 6, bow_cm: float = 0.0, rings: int = 1) -> trimesh.Trimesh:
    """A stem of unit height (scaled along z per instance), bowed ``bow_cm`` [cm] along +x at its middle
    (4 t (1 - t) of it at height t; the instance's scale leaves it in cm), in ``rings`` segments; with FOOT_LIGHT
    under 1, a ring more at FOOT_T and its foot's colour darker: FOOT_LIGHT of the light there (contact shading)."""
    if bow_cm == 0.0 and rings == 1 and FOOT_LIGHT >= 1.0:
        stem = trimesh.creation.cylinder(radius=0.35, height=1.0, sections=sections)
        stem.apply_translation([0, 0, 0.5])
        return colored(stem, STEM, PLANT if sections > 3 else TAG_RIGID)
    t = np.linspace(0.0, 1.0, rings + 1)
    if FOOT_LIGHT < 1.0:
        t = np.concatenate([[0.0, FOOT_T], t[1:]])
    rings = len(t) - 1
    a = 2 * np.pi * np.arange(sections) / sections
    r = 0.35 * (1.0 - 0.2 * t)  # a little thinner towards the head
    x = bow_cm * 4.0 * t * (1.0 - t)
    v = np.vstack([np.column_stack([x[k] + r[k] * np.cos(a), r[k] * np.sin(a), np.full(sections, t[k])])
                   for k in range(rings + 1)] + [[[x[0], 0.0, 0.0], [x[-1], 0.0, 1.0]]])
    f = []
    for k in range(rings):
        for j in range(sections):
            a0, a1 = k * sections + j, k * sections + (j + 1) % sections
            f += [[a0, a1, a1 + sections], [a0, a1 + sections, a0 + sections]]
    foot, tip = len(v) - 2, len(v) - 1
    f += [[foot, (j + 1) % sections, j] for j in range(sections)]
    f += [[tip, rings * sections + j, rings * sections + (j + 1) % sections] for j in range(sections)]
    m = colored(trimesh.Trimesh(v, np.array(f), process=False), STEM, PLANT if sections > 3 else TAG_RIGID)
    m.visual.vertex_colors = shaded(np.asarray(m.visual.vertex_colors), np.where(v[:, 2] == 0.0, FOOT_LIGHT, 1.0))
    return m


def leaf_mesh() -> trimesh.Trimesh:
    """A leaf (placed per instance near the stem's foot)."""
    leaf = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    leaf.apply_scale([5.0, 1.6, 0.3])
    leaf.apply_translation([5.0, 0, 0])
    leaf.apply_transform(trimesh.transformations.rotation_matrix(math.radians(-25), [0, 1, 0]))
    return colored(leaf, (0.25, 0.58, 0.18), PLANT)
