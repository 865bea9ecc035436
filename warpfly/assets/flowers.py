"""Flower meshes of several kinds (head, centre, stem, leaves; a far level), and the kinds' default colours and
geometry (the scene's flowers take them)."""

from __future__ import annotations

import functools
import math

import numpy as np
import trimesh

from .common import PLANT, TAG_RIGID, colored, double_sided
from .flower_kinds import DEFAULT_COLORS, FLOWER_GEOMETRY, FLOWER_KINDS, FlowerGeometry  # noqa: F401 (re-exported)

CENTRE = {"daisy": (1.0, 0.82, 0.1), "tulip": (0.35, 0.25, 0.05), "cosmos": (1.0, 0.85, 0.2), "sunflower": (0.35, 0.2, 0.08)}
STEM = (0.20, 0.50, 0.15)
PETAL_SUBDIVISIONS = 0  # icosphere subdivisions of a petal
SMOOTH_PETALS = True  # heads shaded with their vertex normals (False: faceted, as before issue 30)


def flower_mesh(kind: str, color) -> trimesh.Trimesh:
    """A flower head (petals and centre) in cm, centred on the origin; instances place it on the stem's top.

    Stems (:func:`stem_mesh`) have unit height and are scaled along z per instance, so heads stay unsquashed.
    Petals are squashed icospheres, shaded smooth (``metadata["smooth"]``, SMOOTH_PETALS: the renderer takes the
    vertex normals, the average of the faces' around each vertex, not the faces' own).
    """
    g = FLOWER_GEOMETRY[kind]
    parts = []
    centre = trimesh.creation.icosphere(subdivisions=1, radius=0.35 * g.head_radius)
    centre.apply_scale([1, 1, 0.6])
    parts.append(colored(centre, CENTRE[kind], PLANT))
    if kind == "tulip":
        for k in range(g.petals):
            a = 2 * math.pi * k / g.petals
            p = trimesh.creation.icosphere(subdivisions=PETAL_SUBDIVISIONS, radius=g.head_radius * 0.55)
            p.apply_scale([0.6, 0.35, 1.3])
            p.apply_transform(trimesh.transformations.rotation_matrix(a, [0, 0, 1]))
            p.apply_translation([0.45 * g.head_radius * math.cos(a), 0.45 * g.head_radius * math.sin(a), 0.5 * g.head_radius])
            parts.append(colored(p, color, PLANT))
    else:
        for k in range(g.petals):
            a = 2 * math.pi * k / g.petals
            p = trimesh.creation.icosphere(subdivisions=PETAL_SUBDIVISIONS, radius=1.0)
            p.apply_scale([0.5 * g.head_radius, 0.16 * g.head_radius * (14 / g.petals) ** 0.5, 0.05 * g.head_radius])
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
    (4 t (1 - t) of it at height t; the instance's scale leaves it in cm), in ``rings`` segments."""
    if bow_cm == 0.0 and rings == 1:
        stem = trimesh.creation.cylinder(radius=0.35, height=1.0, sections=sections)
        stem.apply_translation([0, 0, 0.5])
        return colored(stem, STEM, PLANT if sections > 3 else TAG_RIGID)
    t = np.linspace(0.0, 1.0, rings + 1)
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
    return colored(trimesh.Trimesh(v, np.array(f), process=False), STEM, PLANT if sections > 3 else TAG_RIGID)


def leaf_mesh() -> trimesh.Trimesh:
    """A leaf (placed per instance near the stem's foot)."""
    leaf = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    leaf.apply_scale([5.0, 1.6, 0.3])
    leaf.apply_translation([5.0, 0, 0])
    leaf.apply_transform(trimesh.transformations.rotation_matrix(math.radians(-25), [0, 1, 0]))
    return colored(leaf, (0.25, 0.58, 0.18), PLANT)
