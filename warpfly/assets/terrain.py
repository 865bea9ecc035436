"""The land around the meadow: flat where butterflies fly, gentle hills rising beyond, and a tree line on them.

The height profile (polar about the world's centre, r [cm] and angle a):

    h(r, a) = 0                                                       for r <= R0
    h(r, a) = H (1 - exp(-(r - R0) / L))^2 (1 + 0.35 sin(3a + p1) + 0.2 sin(5a + p2) + 0.1 sin(11a + p3))   beyond

with R0 = FLAT_MARGIN x half the world box's diagonal (the whole flown area and its corners are flat), L = the
world's larger side, H = HILL_HEIGHT x L, and the phases p1..p3 drawn from the seed. The modulation lies in
[0.35, 1.65], so along every direction the land only rises.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

from .common import vertex_colored

FLAT_MARGIN = 1.1  # the flat disc's radius in half-diagonals of the world box
HILL_HEIGHT = 0.3  # the hills' height scale in units of the world's larger side
RAMP = 1.0  # the hills' rise length in units of the world's larger side
SECTORS = 64  # the mesh's angular resolution
RINGS = 16  # rings between the flat disc's edge and the mesh's outer edge (denser near the edge)
TREE_BAND = (2.4, 3.3)  # the tree line's distance beyond the flat disc [ramp lengths]
TREES = 300  # trees tried along the band (a share stays: woods and gaps)
TRUNKS = True  # the tree line's trees stand on trunks
BARK = (0.27, 0.20, 0.14)  # their colour
BURIED = 15.0  # a trunk's foot below the ground at its centre [cm] (on a slope the ground stays over it)
REACH = 1.2  # the ground's radius in far planes (past the sky dome from anywhere in the world)


def profile(world_size_cm, seed: int):
    """(R0, L, H, phases) of the land around a world of that size [cm]."""
    sx, sy = float(world_size_cm[0]), float(world_size_cm[1])
    side = max(sx, sy)
    phases = np.random.default_rng(seed + 41).uniform(0.0, 2.0 * math.pi, 3)
    return FLAT_MARGIN * 0.5 * math.hypot(sx, sy), RAMP * side, HILL_HEIGHT * side, phases


def height(x, y, world_size_cm, seed: int) -> np.ndarray:
    """The land's height [cm] at world points (x, y) [cm] (the module's profile)."""
    r0, ramp, top, p = profile(world_size_cm, seed)
    r, a = np.hypot(x, y), np.arctan2(y, x)
    mod = 1.0 + 0.35 * np.sin(3 * a + p[0]) + 0.2 * np.sin(5 * a + p[1]) + 0.1 * np.sin(11 * a + p[2])
    rise = 1.0 - np.exp(-np.maximum(r - r0, 0.0) / ramp)
    return np.where(r <= r0, 0.0, top * rise * rise * mod)


def land(world_size_cm, zfar_cm: float, seed: int) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """The ground (:func:`terrain_mesh` out to REACH far planes) and the tree line (:func:`tree_line_mesh`) around
    a world of that size, as the renderer draws them for a camera seeing ``zfar_cm`` far and the exports write
    them."""
    return terrain_mesh(world_size_cm, REACH * zfar_cm, seed), tree_line_mesh(world_size_cm, seed)


def terrain_mesh(world_size_cm, radius_cm: float, seed: int) -> trimesh.Trimesh:
    """The ground out to ``radius_cm`` around the world's centre: a flat disc of radius R0 (a fan), then RINGS rings
    out to the edge with the heights of :func:`height`; normals up (exactly) on the flat disc."""
    r0 = profile(world_size_cm, seed)[0]
    t = np.arange(1, RINGS + 1) / RINGS
    radii = np.concatenate([[r0], r0 + (radius_cm - r0) * t * t])
    a = np.arange(SECTORS) * (2 * math.pi / SECTORS)
    X = radii[:, None] * np.cos(a)[None, :]
    Y = radii[:, None] * np.sin(a)[None, :]
    Z = height(X, Y, world_size_cm, seed)
    Z[:1] = 0.0  # the flat disc's rim (its edge by construction, not by a rounded radius)
    verts = np.vstack([[0.0, 0.0, 0.0], np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])])
    ring = lambda i, j: 1 + i * SECTORS + j % SECTORS  # noqa: E731
    faces = [[0, ring(0, j), ring(0, j + 1)] for j in range(SECTORS)]
    for i in range(len(radii) - 1):
        for j in range(SECTORS):
            faces += [[ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)], [ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]]
    m = trimesh.Trimesh(verts, np.array(faces), process=False)
    normals = np.array(m.vertex_normals)
    flat = np.hypot(verts[:, 0], verts[:, 1]) <= r0 + 1e-6
    normals[flat] = (0.0, 0.0, 1.0)
    m.vertex_normals = normals
    m.metadata["smooth"] = True  # (exports: shaded with these normals)
    return m


def tree_line_trees(world_size_cm, seed: int) -> list[tuple]:
    """The tree line's trees in a band TREE_BAND beyond the flat disc (woods and gaps along it): per tree (x, y,
    the ground's height there [cm], its size [cm], a conifer?, its green's value)."""
    r0, ramp, _, _ = profile(world_size_cm, seed)
    rng = np.random.default_rng(seed + 43)
    a = rng.uniform(0.0, 2 * math.pi, TREES)
    r = r0 + ramp * rng.uniform(*TREE_BAND, TREES)
    woods = 0.5 + 0.5 * np.sin(4 * a + rng.uniform(0, 2 * math.pi)) * np.sin(7 * a + rng.uniform(0, 2 * math.pi))
    keep = rng.uniform(0, 1, TREES) < 0.25 + 0.75 * woods
    out = []
    for ai, ri in zip(a[keep], r[keep]):
        x, y = ri * math.cos(ai), ri * math.sin(ai)
        z = float(height(np.array([x]), np.array([y]), world_size_cm, seed)[0])
        size = rng.uniform(0.6, 1.3) * 0.2 * ramp
        conifer = rng.uniform() < 0.4
        out.append((x, y, z, size, conifer, rng.uniform(0.7, 1.15)))
    return out


def tree_line_mesh(world_size_cm, seed: int) -> trimesh.Trimesh:
    """The tree line (:func:`tree_line_trees`) standing on :func:`height`: round crowns and conifers in dark greens,
    each on a trunk (TRUNKS: an open three-sided prism from below the ground into the crown), one rigid
    vertex-coloured mesh (world coordinates), shaded smooth."""
    parts = []
    for x, y, ground, size, conifer, g in tree_line_trees(world_size_cm, seed):
        if conifer:
            crown = trimesh.creation.cone(radius=0.22 * size, height=size, sections=6)
            crown.apply_translation([0, 0, 0.2 * size])
        else:
            crown = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
            crown.vertices *= np.array([0.3, 0.3, 0.42]) * size
            crown.apply_translation([0, 0, 0.62 * size])
        crown.apply_translation([x, y, ground])
        shade = np.clip(0.75 + 0.35 * (crown.vertices[:, 2] - ground) / size, 0.6, 1.1)[:, None]
        parts.append(vertex_colored(crown, np.array([0.16, 0.30, 0.11]) * g * shade))
        if TRUNKS:
            top = BURIED + (0.35 if conifer else 0.4) * size  # from below the ground into the crown
            ring = 0.04 * size * np.column_stack([np.cos(np.arange(3) * 2 * math.pi / 3),
                                                   np.sin(np.arange(3) * 2 * math.pi / 3), np.zeros(3)])
            v = np.vstack([ring, ring + [0.0, 0.0, top]]) + [x, y, ground - BURIED]
            f = np.array([[j, (j + 1) % 3, 3 + (j + 1) % 3] for j in range(3)] + [[j, 3 + (j + 1) % 3, 3 + j] for j in range(3)])
            parts.append(vertex_colored(trimesh.Trimesh(v, f, process=False), np.tile(BARK, (6, 1))))
    line = trimesh.util.concatenate(parts)
    line.metadata["smooth"] = True  # (render/instances.py soup: shaded with vertex normals)
    return line
