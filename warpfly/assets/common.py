"""What the meshes of :mod:`.butterflies`, :mod:`.flowers` and :mod:`.scenery` share: the shaders' vertex tags
(vertex colours' alpha, shaders/common.glsl) and the mesh helpers (double-sided faces, lathed solids, a uniform
colour)."""

from __future__ import annotations

import numpy as np
import trimesh

TAG_BUTTERFLY = 0  # vertex alpha (the shaders' tag) of butterfly parts drawn as sub-frame copies (0-63)
TAG_RIGID = 255  # ... of everything that neither sways nor is a butterfly (shaders/common.glsl)


def sway_tag(weight: float) -> int:
    """Vertex alpha (the shaders' tag) of a plant part that sways in the wind with ``weight`` in (0, 1]."""
    return int(round(255 * (1.0 - 0.5 * weight)))


def double_sided(vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray) -> trimesh.Trimesh:
    """Both windings, with the back faces on their own vertices so normals are not averaged away."""
    n = len(vertices)
    v = np.vstack([vertices, vertices])
    f = np.vstack([faces, faces[:, ::-1] + n])
    c = np.vstack([colors, colors])
    c = np.clip(c, 0, 1) * 255 if c.shape[1] == 3 else c
    if c.shape[1] == 3:
        c = np.column_stack([c, np.full(len(c), TAG_RIGID)])
    return trimesh.Trimesh(v, f, vertex_colors=np.round(c).astype(np.uint8), process=False)


def lathe(profile, sides: int) -> trimesh.Trimesh:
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


PLANT = sway_tag(1.0)  # flowers and grass sway fully


def colored(m: trimesh.Trimesh, rgb, tag: int = TAG_RIGID) -> trimesh.Trimesh:
    m.visual.vertex_colors = np.array([*(np.clip(np.asarray(rgb, float), 0, 1) * 255).round(), tag]).astype(np.uint8)
    return m


def vertex_colored(m: trimesh.Trimesh, rgb: np.ndarray, tag: int = TAG_RIGID) -> trimesh.Trimesh:
    """A copy of ``m`` (unprocessed) whose vertices carry the colours ``rgb`` (n, 3) in [0, 1] and the tag."""
    m = trimesh.Trimesh(m.vertices, m.faces, process=False)
    m.visual.vertex_colors = np.column_stack([np.clip(rgb, 0, 1) * 255, np.full(len(rgb), tag)]).round().astype(np.uint8)
    return m


def shaded(colors: np.ndarray, light) -> np.ndarray:
    """Vertex colours (n, 4) uint8 (encoded, the shaders take them to the 2.2) that show ``light`` (a share per
    vertex, (n,)) of the light the colours show; the tags kept."""
    out = np.array(colors, np.float64)
    out[:, :3] *= np.asarray(light, float)[:, None] ** (1 / 2.2)
    out = np.round(out).astype(np.uint8)
    out[:, 3] = np.asarray(colors)[:, 3]
    return out
